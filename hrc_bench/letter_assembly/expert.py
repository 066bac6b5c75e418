"""HRC/LetterAssembly-v0's scripted expert (the normalization's 1) and the non-expert demonstrator."""

from __future__ import annotations

from typing import Any

import numpy as np

from hrc_bench.evaluation.seeding import DEMONSTRATOR_STREAM


def next_block(env: Any) -> int:
    """The first unused block with the letter the person needs next (LetterAssembly)."""
    blocks = env.free_blocks(env.needed_letter)
    if not blocks:
        raise RuntimeError(f"no free block {env.needed_letter!r} is left; the episode is at a dead end")
    return blocks[0]


class ExpertPolicy:
    """The scripted expert that follows the oracle: always offers the part the person needs (the 1)."""

    privileged = True
    method = "Scripted expert (follows the oracle)"

    def reset(self, seed: int) -> None:
        pass

    def __call__(self, obs: Any, env: Any = None) -> Any:
        return np.int64(next_block(env))


class NoisyDemonstrator:
    """A non-expert demonstrator: the expert, but with probability ``error_rate`` a random free block."""

    privileged = True

    def __init__(self, error_rate: float = 0.2, seed: int = 0) -> None:
        if not 0.0 <= error_rate <= 1.0:
            raise ValueError(f"error_rate must be in [0, 1], got {error_rate}")
        self.error_rate = error_rate
        self.rng = np.random.default_rng([seed, DEMONSTRATOR_STREAM])

    def reset(self, seed: int) -> None:
        self.rng = np.random.default_rng([seed, DEMONSTRATOR_STREAM])

    def __call__(self, obs: Any, env: Any = None) -> Any:
        if self.rng.random() < self.error_rate:
            free = env.free_blocks()
            return np.int64(free[self.rng.integers(len(free))])
        return np.int64(next_block(env))
