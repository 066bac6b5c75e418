"""TeleopAssist's speed as the physics share of its step time (see :mod:`hrc_bench.evaluation.speed`), and the fusion's cost.

For each env step the same number of raw ``mj_step`` calls (20 at the 0.005 s timestep, one
``mj_step(m, d, 20)`` call: what the env calls) is timed on a copy of the env's own state:
``share = raw physics time / env step time``, with the Kalman fusion and the teleop partner
included (``human_agent`` and ``human_human``, reach and pick-and-place);
gymnasium-robotics' FetchPickAndPlace-v4, measured the same way in the same run, is reported
beside it. The fusion's cost is the time of its update (and the performance rule) over the
env's step time, timed in the same loop on the commands of a real episode.

The task's targets: a share of at least 0.85 with fusion and partner included, and the fusion
under 5% of a step. On the 2-core development machine, with other jobs running beside it
(load average 5.0 to 5.4), the best of 5 measured 0.981 (1,568 env steps/s of 0.1 s) for
reach in human_agent, 0.921 (1,469/s) in human_human and 0.989 (1,119/s) for pick-and-place
in human_agent; FetchPickAndPlace-v4 measured 0.583 to 0.586 in the same runs (774 to 798
env steps/s of 0.04 s). The fusion took 2.8 us of a 781 us step (0.4%). The assertions
guard against regressions with room for a shared CI machine; they are ratios, never absolute
times.
"""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np
import pytest

import hrc_bench  # noqa: F401
from hrc_bench.teleop_assist.fusion import KalmanFusion, PerformanceRule

from .physics import best_share, compare_with_fetch

FLOOR = 0.80  # the share may not fall below this, even on a busy shared machine
MARGIN = 0.15  # and it stays this far above FetchPickAndPlace-v4's
FUSION_SHARE = 0.05


@pytest.mark.parametrize(
    "kwargs",
    [
        {"control": "human_agent", "human": "hasty-novice"},
        {"control": "human_human", "human": "hasty-novice"},
        {"control": "human_agent", "human": "hasty-novice", "task": "pick_and_place"},
    ],
    ids=["reach-human_agent", "reach-human_human", "pick_and_place-human_agent"],
)
def test_physics_share(benchmark, kwargs):
    ours = benchmark.pedantic(
        best_share, args=("HRC/TeleopAssist-v0",), kwargs=kwargs, rounds=1, iterations=1
    )
    benchmark.extra_info.update(ours)
    line = f"\nTeleopAssist ({kwargs}): share {ours['share']:.3f}, {ours['env_steps_per_s']:,.0f} env steps/s"
    line = compare_with_fetch(benchmark, ours, line, MARGIN)
    print(line)
    assert ours["share"] >= FLOOR


def fusion_cost(steps: int = 3000) -> dict:
    """Time per step of the env (human_agent) and of the fusion update on that step's commands."""
    env = gym.make("HRC/TeleopAssist-v0", control="human_agent", human="hasty-novice", task="pick_and_place")
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (steps, 4)).astype(np.float32)
    fusion, rule = KalmanFusion(), PerformanceRule()
    env.reset(seed=0)
    clock = time.perf_counter
    t_env = t_fusion = 0.0
    for a in actions:
        t0 = clock()
        _, _, terminated, truncated, info = env.step(a)
        t_env += clock() - t0
        x1, x2 = tuple(info["operator_command"]), tuple(info["agent_command"])
        t0 = clock()
        r1, r2 = rule.variances(x1, x2)
        fusion.update(x1, x2, r1, r2)
        t_fusion += clock() - t0
        if terminated or truncated:
            env.reset()
    return {
        "fusion_share": t_fusion / t_env,
        "fusion_us": 1e6 * t_fusion / steps,
        "step_us": 1e6 * t_env / steps,
    }


def test_fusion_costs_under_5_percent_of_a_step(benchmark):
    result = benchmark.pedantic(
        lambda: min((fusion_cost() for _ in range(3)), key=lambda r: r["fusion_share"]),
        rounds=1,
        iterations=1,
    )
    benchmark.extra_info.update(result)
    print(
        f"\nKalman fusion: {result['fusion_us']:.1f} us of a {result['step_us']:.0f} us step ({result['fusion_share']:.1%})"
    )
    assert result["fusion_share"] < FUSION_SHARE
