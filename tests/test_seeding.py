"""The project's seeds and salts keep their values: published results replay from them to the bit."""

from __future__ import annotations

import numpy as np
import pytest

from hrc_bench.envs.common import human_rng
from hrc_bench.evaluation import seeding
from hrc_bench.evaluation.seeding import (
    DEMO_SALT,
    DEMONSTRATOR_STREAM,
    SALTS,
    STATION_HUMAN_STREAM,
    VALIDATION_SALT,
    derived_seed,
    episode_seed,
    epoch_seed,
    resumed_seed,
)


def test_the_derived_seeds_are_the_literal_values_the_published_runs_used() -> None:
    assert derived_seed(0, 0) == 2968811710
    assert derived_seed(0, 0, below=2**31) == 821328062  # modulo 2**31, not a shift or another dtype
    assert episode_seed(1000, 0) == 2989689681 and episode_seed(1000, 119) == 368086002
    assert epoch_seed(None, 0) == epoch_seed(0, 0) == 2968811710 and epoch_seed(3, 5000) == 3424711209
    assert resumed_seed(4, 20000) == 1590153169
    assert derived_seed(2, DEMO_SALT, 7) == 4230405390
    assert derived_seed(2, VALIDATION_SALT, 7) == 2084517918


@pytest.mark.parametrize("words", [(0, 0), (1000, 7), (4, 20_000), (2, 77_000, 3), (2**31 - 1, 2**20)])
def test_derived_seed_is_seed_sequences_first_word(words: tuple[int, ...]) -> None:
    raw = int(np.random.SeedSequence(list(words)).generate_state(1)[0])
    assert derived_seed(*words) == raw and derived_seed(*words, below=2**31) == raw % (2**31)
    assert 0 <= derived_seed(*words) < 2**32


def test_the_streams_draw_what_they_drew() -> None:
    assert human_rng(1000).random() == 0.19802049063862537
    assert human_rng(1000, STATION_HUMAN_STREAM).random() == 0.21092750959540685
    assert np.random.default_rng([5, DEMONSTRATOR_STREAM]).random() == 0.8408893324524787


def test_every_salt_is_listed_once_with_its_own_value() -> None:
    assert SALTS == {
        "HUMAN_STREAM": 0x48524332,
        "STATION_HUMAN_STREAM": 0x53544153,
        "DEMONSTRATOR_STREAM": 0x44454D4F,
        "NOISE_STREAM": 0x4E4F4953,
        "JITTER_STREAM": 0x4A495454,
        "DEMO_SALT": 77_000,
        "VALIDATION_SALT": 78_000,
    }
    assert len(set(SALTS.values())) == len(SALTS)
    assert all(getattr(seeding, name) == value for name, value in SALTS.items())
