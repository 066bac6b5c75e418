"""What the envs share: the human's random stream and the one-line checks of their input.

Every registered env refuses bad input the same way, in one line that names the argument:
``TypeError`` for a value of the wrong kind (a string or an object for an action, a non-dict
of reset options), ``ValueError`` for one of the right kind out of its range (a wrong shape,
NaN or infinity, an unknown option, a negative noise), and ``RuntimeError`` for ``step``
called when there is no episode to step (before the first ``reset``, or after the env itself
ended it by termination or truncation; gymnasium's ``TimeLimit`` is a wrapper outside the
env and does not count).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from hrc_bench.evaluation.seeding import HUMAN_STREAM
from hrc_bench.humans.ranges import check_range, short_repr

__all__ = [
    "NOT_STARTED",
    "RENDER_SIZES",
    "check_box_action",
    "check_discrete_action",
    "check_range",
    "check_render_size",
    "check_reset_options",
    "episode_human_rng",
    "episode_over",
    "human_rng",
    "offscreen_renderer",
    "short_repr",
]

# Salt of the human's random stream: derived from the same seed as the world's, but separate,
# so policies evaluated on one seed face the same person (common random numbers).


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
            f"action must be an integer{' ' + kind if kind else ''} in [0, {n}){note}, got {short_repr(action)} "
            f"of type {type(action).__name__}" + (f" with shape {shape}" if shape is not None else "")
        )
    if not 0 <= index < n:
        raise ValueError(f"action must be {'a ' + kind + ' ' if kind else ''}in [0, {n}){note}, got {index}")
    return index


_REAL_KINDS = frozenset("iuf")  # numpy dtype kinds of real numbers: signed, unsigned, floating


def check_box_action(action: Any, low: float, high: float, n: int, meaning: str) -> list[float]:
    """The ``n`` values of a ``Box(low, high, (n,))`` action as floats clipped to the bounds, or a one-line error.

    Taken: whatever numpy reads as an array of shape ``(n,)`` of real numbers (a list, a tuple,
    an array of a float or integer dtype); finite values outside the bounds are clipped.
    Refused: strings, objects, complex numbers and booleans with ``TypeError`` (numpy would read
    ``True`` as 1, but a boolean is no command); another shape, or NaN or infinity, with
    ``ValueError``. ``meaning`` names the values (``"dx, dy, dz, grip"``). The envs call this off
    their fast path (a float array of the right shape within the bounds), so it may be slow.
    """
    what = f"{n} numbers in [{low:g}, {high:g}]: {meaning}"
    try:
        a = np.asarray(action)
    except (TypeError, ValueError, OverflowError):  # ragged nested sequences
        raise ValueError(
            f"action must be an array of shape ({n},), {what}; got {short_repr(action)}"
        ) from None
    if a.dtype.kind not in _REAL_KINDS:
        kind = f"dtype {a.dtype}" if isinstance(action, np.ndarray) else f"type {type(action).__name__}"
        raise TypeError(f"action must be {what}; got {short_repr(action)} of {kind}")
    if a.shape != (n,):
        raise ValueError(f"action must have shape ({n},), {what}; got shape {a.shape}")
    values = a.astype(np.float64).tolist()
    if not all(-math.inf < v < math.inf for v in values):  # False for NaN too
        raise ValueError(f"action must be finite, {what}; got {values}")
    return [low if v < low else high if v > high else v for v in values]


def check_reset_options(options: Any, known: tuple[str, ...]) -> dict[str, Any]:
    """The reset options as a dict, or a one-line error naming the unknown ones and those the env takes."""
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise TypeError(
            f"options must be a dict or None, got {short_repr(options)} of type {type(options).__name__}"
        )
    unknown = [k for k in options if k not in known]
    if unknown:
        takes = ", ".join(repr(k) for k in known) if known else "none"
        raise ValueError(
            f"unknown reset options {short_repr(sorted(unknown, key=repr))}; the env takes {takes}"
        )
    return dict(options)


NOT_STARTED = "not started"
"""The state of an env before its first ``reset``, for :func:`episode_over`."""


def episode_over(state: str) -> RuntimeError:
    """The error of a ``step`` with no episode to step: ``state`` is ``NOT_STARTED``, ``"terminated"`` or ``"truncated"``."""
    if state == NOT_STARTED:
        return RuntimeError("step() called before reset(); call reset() to start an episode")
    return RuntimeError(f"step() called after the episode ended ({state}); call reset() to start a new one")


RENDER_SIZES = (16, 480)
"""Rendered image sizes the MuJoCo envs take (pixels): their models' offscreen buffer is 640 x 480."""


def check_render_size(render_size: Any) -> int:
    """The rendered image size, or a one-line error stating the range."""
    check_range("render_size", render_size, *RENDER_SIZES, integer=True, unit="pixels")
    return int(render_size)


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
