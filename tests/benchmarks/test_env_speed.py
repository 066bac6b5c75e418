"""Env speed as ratios against CartPole-v1 measured in the same run (never absolute times).

Run with ``pytest tests/benchmarks --benchmark-enable``; without it (the default addopts
disable pytest-benchmark) each benchmark function runs once and the ratio is still checked
from a short timing of its own.
"""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np
import pytest

import hrc_bench  # noqa: F401

STEPS = 20_000
N_VEC = 1024
VEC_STEPS = 300


def _timed_steps(env: gym.Env, actions: np.ndarray) -> float:
    env.reset(seed=0)
    start = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
    return len(actions) / (time.perf_counter() - start)


def steps_per_second(make, steps: int, n_actions: int, repeats: int = 3) -> float:
    """Best of ``repeats``: single-env steps per second with random actions (resetting at episode end)."""
    env = make()
    actions = np.random.default_rng(0).integers(n_actions, size=steps)
    return max(_timed_steps(env, actions) for _ in range(repeats))


def paired_steps_per_second(
    make_ref, n_ref: int, make, n: int, steps: int, repeats: int = 5
) -> tuple[float, float]:
    """Best-of-``repeats`` steps per second of a reference env and ours, timed alternately.

    Alternating the two puts both under the same machine load, so a shared machine that slows
    down part-way through a run moves both numbers, not their ratio.
    """
    ref_env, env = make_ref(), make()
    rng = np.random.default_rng(0)
    ref_actions, actions = rng.integers(n_ref, size=steps), rng.integers(n, size=steps)
    ref_best = best = 0.0
    for _ in range(repeats):
        ref_best = max(ref_best, _timed_steps(ref_env, ref_actions))
        best = max(best, _timed_steps(env, actions))
    return ref_best, best


def vector_steps_per_second(venv, steps: int, n_actions: int, repeats: int = 3) -> float:
    actions = np.random.default_rng(0).integers(n_actions, size=(steps, venv.num_envs))
    best = 0.0
    for _ in range(repeats):
        venv.reset(seed=0)
        start = time.perf_counter()
        for a in actions:
            venv.step(a)
        best = max(best, steps * venv.num_envs / (time.perf_counter() - start))
    return best


def test_single_env_at_least_cartpole(benchmark):
    cartpole, ours = benchmark.pedantic(
        paired_steps_per_second,
        args=(lambda: gym.make("CartPole-v1"), 2, lambda: gym.make("HRC/LetterAssembly-v0"), 15, STEPS),
        rounds=1,
        iterations=1,
    )
    ratio = ours / cartpole
    benchmark.extra_info.update(cartpole_steps_per_s=cartpole, steps_per_s=ours, ratio=ratio)
    print(f"\nLetterAssembly {ours:,.0f} steps/s, CartPole-v1 {cartpole:,.0f} steps/s: ratio {ratio:.2f}")
    assert ratio >= 1.0


@pytest.mark.parametrize("task", ["HRC/LetterAssembly-v0"])
def test_vector_env_speedup(benchmark, task):
    single = steps_per_second(lambda: gym.make(task), STEPS, 15)
    venv = gym.make_vec(task, num_envs=N_VEC, vectorization_mode="vector_entry_point")
    ours = benchmark.pedantic(vector_steps_per_second, args=(venv, VEC_STEPS, 15), rounds=1, iterations=1)
    speedup = ours / single
    benchmark.extra_info.update(single_steps_per_s=single, vector_steps_per_s=ours, speedup=speedup)
    print(f"\n{N_VEC} envs: {ours:,.0f} steps/s vs single {single:,.0f}: {speedup:.1f}x")
    assert speedup >= 20.0
