"""What the envs share: the human's random stream and the discrete-action check."""

from __future__ import annotations

from typing import Any

import numpy as np

# Salt of the human's random stream: derived from the same seed as the world's, but separate,
# so policies evaluated on one seed face the same person (common random numbers).
HUMAN_STREAM = 0x48524332


def human_rng(seed: int, salt: int = HUMAN_STREAM) -> np.random.Generator:
    """The human's generator for an episode seed (a separate stream from ``env.np_random``)."""
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(salt,))))


def episode_human_rng(
    env: Any, seed: int | None, current: np.random.Generator | None, salt: int = HUMAN_STREAM
) -> np.random.Generator:
    """The human's generator at a reset (call after ``super().reset(seed=seed)``).

    A seeded reset derives it from the seed; the first unseeded reset follows the entropy
    gymnasium drew for the world; later unseeded resets keep the running one (``current``).
    """
    if seed is not None:
        return human_rng(seed, salt)
    if current is None:
        world_seed = env.np_random_seed
        return human_rng(world_seed if world_seed >= 0 else int(env.np_random.integers(2**63)), salt)
    return current


_PLAIN_INTS = frozenset((int, np.int64, np.int32))  # the usual action types, checked first (fast path)


def check_discrete_action(action: Any, n: int, kind: str = "", note: str = "") -> int:
    """The index of a ``Discrete(n)`` action, or a one-line error saying what was expected.

    ``kind`` names the index ("block index"), ``note`` explains the values (" (0 hold, ...)").
    """
    if type(action) in _PLAIN_INTS or (
        isinstance(action, (int, np.integer)) and not isinstance(action, (bool, np.bool_))
    ):
        index = int(action)
    elif (
        isinstance(action, np.ndarray)
        and action.shape in ((), (1,))
        and np.issubdtype(action.dtype, np.integer)
    ):
        index = int(action.reshape(()))
    else:
        shape = getattr(action, "shape", None)
        raise TypeError(
            f"action must be an integer{' ' + kind if kind else ''} in [0, {n}){note}, got {action!r} "
            f"of type {type(action).__name__}" + (f" with shape {shape}" if shape is not None else "")
        )
    if not 0 <= index < n:
        raise ValueError(f"action must be {'a ' + kind + ' ' if kind else ''}in [0, {n}){note}, got {index}")
    return index


def offscreen_renderer(model: Any, height: int, width: int) -> Any:
    """A ``mujoco.Renderer``, or a one-line error saying how to render on a machine without a display."""
    import mujoco

    try:
        return mujoco.Renderer(model, height, width)
    except mujoco.FatalError as e:
        raise RuntimeError(
            f"MuJoCo could not render offscreen ({e}); on a machine without a display set "
            "MUJOCO_GL=egl (or osmesa) before anything imports mujoco"
        ) from None
