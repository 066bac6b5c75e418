"""HRC/WarehouseCollect-v0's named joystick-helper profiles: :data:`NAMES`, what the task card may name, and :func:`get`, which resolves any
name of the documented forms (a one-line ``ValueError`` otherwise).
"""

from __future__ import annotations

import re
from typing import Any

from hrc_bench.humans.profiles import Patterns, parameters
from hrc_bench.humans.ranges import short_repr

HELPERS: dict[str, dict[str, Any]] = {
    # The scripted ideal: sees a problem after 3 stalled steps, reacts at once, steady hands.
    "oracle": {"patience": 3},
    "attentive-expert": {"patience": 4, "stick_noise": 0.03, "skill": 0.95},
    "careful": {"patience": 6, "reaction_delay": 1, "stick_noise": 0.05, "lag": 0.05, "skill": 0.9},
    "casual": {
        "patience": 8,
        "reaction_delay": 2,
        "stick_noise": 0.1,
        "lag": 0.1,
        "release": "sight",
        "skill": 0.8,
    },
    "hesitant": {
        "patience": 10,
        "reaction_delay": 3,
        "stick_noise": 0.1,
        "lag": 0.2,
        "release": "sight",
        "skill": 0.7,
    },
    "distracted-novice": {
        "patience": 14,
        "reaction_delay": 4,
        "stick_noise": 0.25,
        "lag": 0.3,
        "release": "sight",
        "skill": 0.5,
    },
}
"""Named joystick-helper profiles, from an attentive expert to a distracted novice."""

HELPER_NAMES: tuple[str, ...] = (*HELPERS, "noisy-0.1", "noisy-0.3", "laggy-0.2", "slow-3", "patience-8")

_HELPER_PATTERNS: Patterns = [
    # Each pattern varies one parameter of the oracle, with an explicit value.
    (re.compile(r"noisy-(\d+(?:\.\d+)?)"), lambda m: {"stick_noise": float(m[1])}),
    (re.compile(r"laggy-(0(?:\.\d+)?)"), lambda m: {"lag": float(m[1])}),
    (re.compile(r"slow-(\d+)"), lambda m: {"reaction_delay": int(m[1])}),
    (re.compile(r"patience-([1-9]\d*)"), lambda m: {"patience": int(m[1])}),
]


def get_helper_profile(human: str | Any) -> Any:
    """Resolve a joystick-helper profile name (or pass a profile through).

    Names: the entries of :data:`HELPERS`, or ``noisy-S`` (stick noise S), ``laggy-P`` (repeats
    its last command with probability P), ``slow-K`` (K steps of reaction delay),
    ``patience-K`` (K stalled steps before it takes over) applied to the oracle.
    """
    from hrc_bench.warehouse_collect.human import JoystickHelperProfile

    if isinstance(human, JoystickHelperProfile):
        return human
    if not isinstance(human, str):
        raise TypeError(
            f"human must be a profile name or a JoystickHelperProfile, got {type(human).__name__}"
        )
    if human in HELPERS:
        return JoystickHelperProfile(name=human, **HELPERS[human])
    params = parameters(human, _HELPER_PATTERNS)
    if params is not None:
        return JoystickHelperProfile(name=human, **{**HELPERS["oracle"], **params})
    raise ValueError(
        f"unknown human profile {short_repr(human)} for the joystick helper; known profiles: {', '.join(HELPER_NAMES)} "
        "(or noisy-S, laggy-P, slow-K, patience-K)"
    )


NAMES = HELPER_NAMES
get = get_helper_profile
