"""Every seed the project derives and every random stream's salt, in one place.

Results replay to the bit, so these formulas and values never change: ``tests/test_seeding.py``
holds them as literals. A new random stream takes a new salt here, never a value already used
(the same number used by another mechanism would still be another stream, but one table keeps
them apart at a glance). numpy only: every layer may import this module.
"""

from __future__ import annotations

import numpy as np


def derived_seed(*words: int, below: int | None = None) -> int:
    """``SeedSequence(words).generate_state(1)[0]``, a 32-bit integer; modulo ``below`` where given.

    ``below=2**31`` keeps a seed in the range SB3's ``set_random_seed`` and torch take; the value is
    reduced modulo, as the published runs were seeded (``(0, 0)`` gives 2968811710, 821328062 below
    2**31).
    """
    value = int(np.random.SeedSequence(list(words)).generate_state(1)[0])
    return value if below is None else value % below


def episode_seed(eval_seed: int, episode: int) -> int:
    """The reset seed of evaluation episode ``episode`` under ``eval_seed`` (a 32-bit integer)."""
    return derived_seed(eval_seed, episode)


def epoch_seed(seed: int | None, updates: int) -> int:
    """The sampling seed of an offline training epoch that starts after ``updates`` gradient steps
    (``seed`` ``None`` counts as 0), so a resumed run draws the batches an uninterrupted one does."""
    return derived_seed(0 if seed is None else seed, updates)


def resumed_seed(seed: int, steps: int) -> int:
    """The random seed of an online run's training from ``steps`` on (a resumed run is reseeded there)."""
    return derived_seed(seed, steps, below=2**31)


HUMAN_STREAM = 0x48524332
"""An env's human simulator: ``SeedSequence(reset seed, spawn_key=(salt,))`` (``envs.common.human_rng``)."""
STATION_HUMAN_STREAM = 0x53544153
"""StationAssist's assembler: the same mechanism as HUMAN_STREAM, its own value."""
DEMONSTRATOR_STREAM = 0x44454D4F
"""A demonstrator's noise: ``default_rng([episode seed, salt])`` (LetterAssembly's, StationAssist's)."""
NOISE_STREAM = 0x4E4F4953
"""CobotPickPlace datasets' action noise: ``default_rng([reset seed, salt])``."""
JITTER_STREAM = 0x4A495454
"""StationAssist datasets' station jitter: ``default_rng([round seed, salt])``."""
DEMO_SALT = 77_000
"""TeleopAssist DemoTQC's demonstrations: episode ``j`` resets from ``derived_seed(seed, DEMO_SALT, j)``."""
VALIDATION_SALT = 78_000
"""TeleopAssist TQC + HER's validation: episode ``i`` resets from ``derived_seed(seed, VALIDATION_SALT, i)``."""

SALTS = {
    "HUMAN_STREAM": HUMAN_STREAM,
    "STATION_HUMAN_STREAM": STATION_HUMAN_STREAM,
    "DEMONSTRATOR_STREAM": DEMONSTRATOR_STREAM,
    "NOISE_STREAM": NOISE_STREAM,
    "JITTER_STREAM": JITTER_STREAM,
    "DEMO_SALT": DEMO_SALT,
    "VALIDATION_SALT": VALIDATION_SALT,
}
"""Every salt by name: each value once."""
