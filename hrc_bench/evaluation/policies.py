"""Built-in reference policies: the random policy (the normalization's 0) and each task's scripted
expert (its 1), found by the card's ``[task] expert``; each task's expert lives in its package.

A policy maps an observation to an action: ``policy(obs) -> action``. A *privileged*
policy (``privileged = True``) also reads the env's internal state, as a scripted expert or
a human demonstrator does (they know the product they intend); the protocol passes it the
unwrapped env as ``policy(obs, env=...)``. ``reset(seed)`` is called at each episode start.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np


class Policy(Protocol):
    def __call__(self, obs: Any) -> Any: ...


class RandomPolicy:
    """Uniformly random actions from a seeded generator (the 0 of the normalized score)."""

    privileged = False
    method = "Random policy"

    def __init__(self, action_space: Any, seed: int = 0) -> None:
        self.action_space = action_space
        self.rng = np.random.default_rng(seed)

    def reset(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)

    def __call__(self, obs: Any, env: Any = None) -> Any:
        if hasattr(self.action_space, "n"):
            return np.int64(self.rng.integers(self.action_space.n))
        low, high = self.action_space.low, self.action_space.high
        return self.rng.uniform(low, high).astype(self.action_space.dtype)


BUILTIN = ("random", "expert")


def builtin_policy(name: str, env: Any) -> Any:
    """A built-in policy by name, for ``hrc-bench evaluate --policy builtin:NAME``.

    ``expert`` is the task card's ``[task] expert`` (``"module:callable"``), found from the env's id:
    ``env`` must come from ``gym.make``.
    """
    if name == "random":
        return RandomPolicy(env.action_space)
    if name == "expert":
        from hrc_bench.cards import load_card
        from hrc_bench.registration import load_callable

        spec = getattr(env, "spec", None)
        if spec is None:
            raise ValueError(
                "builtin:expert needs an env made by gymnasium.make: its id names the task card, "
                "whose [task] expert is the policy"
            )
        return load_callable(load_card(spec.id).expert)()
    raise ValueError(f"unknown built-in policy {name!r}; known: {', '.join(BUILTIN)}")
