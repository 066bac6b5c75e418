"""Env speed as the physics share of the step time (for MuJoCo tasks).

For each env step, the same number of raw ``mj_step`` calls is timed on a copy of the env's
own state (the state before the step, with the controls and mocap targets the env set):
``share = raw physics time / env step time``. 1.0 means the env adds nothing on top of the
physics; what it adds (observations, rewards, the human simulator, wrappers) lowers it.
Both are timed in the same loop, interleaved, so machine load affects them alike.
"""

from __future__ import annotations

import time
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np


def _substeps(env: Any) -> int:
    for name in ("n_substeps", "frame_skip"):
        if hasattr(env, name):
            return int(getattr(env, name))
    raise AttributeError(
        f"{type(env).__name__} has no n_substeps or frame_skip: how many mj_step per env step?"
    )


def physics_share(
    env: gym.Env, steps: int = 2000, seed: int = 0, episode_steps: int | None = None, loop: bool = False
) -> dict[str, Any]:
    """Time ``steps`` env steps with uniform random actions against raw ``mj_step`` on copies of the state.

    The raw physics is one ``mj_step(model, data, nstep)`` call per env step (what the env itself
    calls), or with ``loop`` ``nstep`` separate calls (each with its Python call overhead).
    """
    u = env.unwrapped
    model, data = u.model, u.data  # type: ignore[attr-defined]
    nstep = _substeps(u)
    scratch = mujoco.MjData(model)
    rng = np.random.default_rng(seed)
    space: Any = env.action_space
    actions = rng.uniform(space.low, space.high, size=(steps, *space.shape)).astype(space.dtype)
    env.reset(seed=seed)
    t_env = t_raw = 0.0
    clock = time.perf_counter
    length = 0
    for a in actions:
        mujoco.mj_copyData(scratch, model, data)  # the state before the step
        t0 = clock()
        _, _, terminated, truncated, _ = env.step(a)
        t_env += clock() - t0
        scratch.ctrl[:] = data.ctrl  # what the env commanded for this step
        scratch.mocap_pos[:] = data.mocap_pos
        scratch.mocap_quat[:] = data.mocap_quat
        if loop:
            t0 = clock()
            for _ in range(nstep):
                mujoco.mj_step(model, scratch)
            t_raw += clock() - t0
        else:
            t0 = clock()
            mujoco.mj_step(model, scratch, nstep)
            t_raw += clock() - t0
        length += 1
        if terminated or truncated or (episode_steps is not None and length >= episode_steps):
            env.reset()
            length = 0
    return {
        "share": t_raw / t_env,
        "env_steps_per_s": steps / t_env,
        "raw_steps_per_s": steps / t_raw,
        "substeps": nstep,
        "steps": steps,
    }
