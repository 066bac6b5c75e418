"""StationAssist camera speed as a ratio to MuJoCo's offscreen renderer at the same resolution, same run.

Run with ``pytest tests/benchmarks --benchmark-enable``; without it (the default addopts disable
pytest-benchmark) each benchmark runs once and the ratio is still checked. MuJoCo renders a
small scene of the same kind (table, tray, a box for the chassis, two hands) through
``mujoco.Renderer`` (``MUJOCO_GL=egl`` unless set); ours renders the frames of a real
oracle rollout, in which the robot holds still for most frames (its layer is then cached).
Both rates are the best of three timed runs.
Only the ratio is asserted, never an absolute time.
"""

from __future__ import annotations

import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym
import numpy as np
import pytest

import hrc_bench  # noqa: F401
from hrc_bench.station_assist.expert import StationOracle
from hrc_bench.station_assist.render import StationRenderer, chassis_view

SCENE = """
<mujoco>
  <visual><global offwidth="800" offheight="300"/></visual>
  <worldbody>
    <light pos="0 0 2"/>
    <geom type="box" size="0.6 0.3 0.02" rgba="0.6 0.55 0.5 1"/>
    <geom type="box" pos="0.45 0.1 0.03" size="0.1 0.12 0.01" rgba="0.7 0.7 0.75 1"/>
    <body name="chassis" pos="0 0 0.15">
      <freejoint/>
      <geom type="box" size="0.08 0.04 0.02" rgba="0.2 0.35 0.7 1"/>
    </body>
    <geom type="sphere" pos="-0.1 -0.25 0.05" size="0.02" rgba="0.9 0.7 0.6 1"/>
    <geom type="sphere" pos="0.1 -0.25 0.05" size="0.02" rgba="0.9 0.7 0.6 1"/>
  </worldbody>
</mujoco>
"""


def mujoco_fps(width: int, height: int, frames: int = 12, repeats: int = 3) -> float:
    """MuJoCo's offscreen frames/s, the best of ``repeats`` timed runs (as ``our_fps``)."""
    mujoco = pytest.importorskip("mujoco")
    model = mujoco.MjModel.from_xml_string(SCENE)
    data = mujoco.MjData(model)
    try:
        renderer = mujoco.Renderer(model, height=height, width=width)
    except Exception as e:  # no GL context on this machine
        pytest.skip(f"mujoco.Renderer unavailable ({type(e).__name__}: {e})")
    mujoco.mj_forward(model, data)
    renderer.update_scene(data)
    renderer.render()  # warm up
    best = 0.0
    for _ in range(repeats):
        start = time.perf_counter()
        for i in range(frames):
            data.qpos[0] = 0.01 * i  # something moves, as in a rollout
            mujoco.mj_forward(model, data)
            renderer.update_scene(data)
            renderer.render()
        best = max(best, frames / (time.perf_counter() - start))
    renderer.close()
    return best


def rollout_states(steps: int = 600) -> list[tuple]:
    """Scene states of an oracle rollout: what the camera sees, frame by frame."""
    env = gym.make("HRC/StationAssistSmall-v0", human="reachy")
    obs, _ = env.reset(seed=0)
    u = env.unwrapped
    oracle, states = StationOracle(), []
    for i in range(steps):
        obs, _, terminated, truncated, _ = env.step(oracle(obs, env=u))
        p = u.person
        states.append(
            (u.pose.copy(), p.installed.copy(), p.on_tray.copy(), u._hands(), [list(h) for h in p.held], i)
        )
        if terminated or truncated:
            obs, _ = env.reset()
    return states


def our_fps(width: int, height: int, states: list[tuple], repeats: int = 3) -> float:
    renderer = StationRenderer(width, height)
    best = 0.0
    for _ in range(repeats):
        start = time.perf_counter()
        for pose, installed, on_tray, hands, held, i in states:
            renderer.render(chassis_view(pose), installed, on_tray, hands, held, i)
        best = max(best, len(states) / (time.perf_counter() - start))
    return best


def test_small_render_at_least_50x_mujoco(benchmark):
    states = rollout_states()
    reference = mujoco_fps(128, 48)
    ours = benchmark.pedantic(our_fps, args=(128, 48, states), rounds=1, iterations=1)
    ratio = ours / reference
    benchmark.extra_info.update(mujoco_fps=reference, fps=ours, ratio=ratio)
    print(
        f"\n128 x 48: ours {ours:,.0f} frames/s, MuJoCo offscreen {reference:,.1f} frames/s: ratio {ratio:.0f}"
    )
    assert ratio >= 50.0


def test_default_resolution_ratio_reported(benchmark):
    states = rollout_states(200)
    reference = mujoco_fps(800, 300, frames=6, repeats=1)
    ours = benchmark.pedantic(our_fps, args=(800, 300, states, 1), rounds=1, iterations=1)
    ratio = ours / reference
    benchmark.extra_info.update(mujoco_fps=reference, fps=ours, ratio=ratio)
    print(
        f"\n800 x 300: ours {ours:,.0f} frames/s, MuJoCo offscreen {reference:,.1f} frames/s: ratio {ratio:.1f}"
    )
    assert ratio >= 1.0  # reported; the requirement is on the small configuration
    assert np.isfinite(ratio)
