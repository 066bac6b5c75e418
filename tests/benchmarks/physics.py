"""Shared by the physics-share benchmarks: the best of a few measurements, and the Fetch reference.

gymnasium-robotics' FetchPickAndPlace-v4 is measured once per test session (the same run as
every task's share) and reused by each benchmark, rather than once per benchmark.
"""

from __future__ import annotations

import functools
from typing import Any

import gymnasium as gym

from hrc_bench.evaluation.speed import physics_share

STEPS = 1000
REPEATS = 3  # the figures in the benchmarks' docstrings were measured as the best of 5 runs of 2,000 steps


def best_share(env_id: str, repeats: int = REPEATS, loop: bool = False, **kwargs: Any) -> dict:
    """The best of ``repeats`` measurements (the one least disturbed by the rest of the machine)."""
    env = gym.make(env_id, **kwargs)
    runs = [physics_share(env, STEPS, seed=i, loop=loop) for i in range(repeats)]
    env.close()
    return max(runs, key=lambda r: r["share"])


@functools.cache
def fetch_reference() -> dict | None:
    """FetchPickAndPlace-v4's share, best of 2; None without gymnasium-robotics."""
    try:
        import gymnasium_robotics
    except ImportError:
        return None
    gym.register_envs(gymnasium_robotics)
    return best_share("FetchPickAndPlace-v4", repeats=2)


def compare_with_fetch(benchmark: Any, ours: dict, line: str, margin: float) -> str:
    """Record and print Fetch's share beside ours; ours must be ``margin`` above it."""
    fetch = fetch_reference()
    if fetch is None:
        return line + "; gymnasium-robotics not installed: no FetchPickAndPlace-v4 reference"
    benchmark.extra_info.update(fetch_share=fetch["share"], fetch_steps_per_s=fetch["env_steps_per_s"])
    line += f"; FetchPickAndPlace-v4: share {fetch['share']:.3f}, {fetch['env_steps_per_s']:,.0f} env steps/s"
    assert ours["share"] > fetch["share"] + margin
    return line
