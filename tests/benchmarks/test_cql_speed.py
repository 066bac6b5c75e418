"""The cost of the CQL penalty: CQL-SAC's gradient steps/s over plain SAC's, measured in the same run.

Both train on the same replay buffer with the study's networks (actor and twin critics of
3 x 256) and batch (32), at HRC/CobotPickPlace-v0's sizes (22 observations, 7 actions), on one
CPU thread. Plain SAC is stable-baselines3's ``SAC``; ``CQLSAC(cql_alpha=0)`` is measured too, to
show the subclass costs nothing without the penalty. The penalty values ``3 x 10`` sampled actions
per state with both critics and draws ``2 x 10`` policy actions per state, so a step does several
times the work. The assertions are loose bounds on the ratios, never on absolute times.
"""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import SAC
from stable_baselines3.common.logger import Logger

from hrc_bench.algos.cql_sac import CQLSAC
from hrc_bench.algos.offline import Demonstrations, load_offline_data

OBS_DIM, ACT_DIM = 22, 7  # HRC/CobotPickPlace-v0's state and action, as in the study
STEPS = 40  # gradient steps per timed block
REPEATS = 5  # blocks per model, interleaved; the best block counts (the least disturbed)


class SpacesOnly(gym.Env):
    """An env with the task's spaces that is never stepped: offline training only needs the spaces."""

    observation_space = spaces.Box(-np.inf, np.inf, (OBS_DIM,), np.float32)
    action_space = spaces.Box(-1.0, 1.0, (ACT_DIM,), np.float32)


def offline_data(n: int = 2000) -> Demonstrations:
    rng = np.random.default_rng(0)
    return Demonstrations(
        observations=rng.normal(size=(n, OBS_DIM)).astype(np.float32),
        actions=rng.uniform(-1, 1, (n, ACT_DIM)),
        rewards=rng.normal(size=n),
        next_observations=rng.normal(size=(n, OBS_DIM)).astype(np.float32),
        terminations=rng.random(n) < 0.02,
        truncations=np.zeros(n, bool),
    )


def models() -> dict[str, SAC]:
    env, data = SpacesOnly(), offline_data()
    settings = {"seed": 0, "device": "cpu", "batch_size": 32, "learning_starts": 0}
    arch = {"net_arch": [256, 256, 256]}
    built: dict[str, SAC] = {
        "sac": SAC("MlpPolicy", env, policy_kwargs=arch, **settings),  # type: ignore[arg-type]
        "cql_alpha0": CQLSAC("MlpPolicy", env, cql_alpha=0.0, **settings),  # type: ignore[arg-type]
        "cql": CQLSAC("MlpPolicy", env, **settings),  # type: ignore[arg-type]
    }
    for model in built.values():
        load_offline_data(model, data)
        model.set_logger(Logger(folder=None, output_formats=[]))
    return built


def rates() -> dict[str, float]:
    """Best gradient steps/s of each model over interleaved blocks, so all see the same machine load."""
    th.set_num_threads(1)
    built = models()
    best = dict.fromkeys(built, 0.0)
    for model in built.values():
        model.train(gradient_steps=5, batch_size=32)  # warm-up: allocations, first-call overheads
    for _ in range(REPEATS):
        for name, model in built.items():
            start = time.perf_counter()
            model.train(gradient_steps=STEPS, batch_size=32)
            best[name] = max(best[name], STEPS / (time.perf_counter() - start))
    return best


def test_cql_penalty_cost(benchmark):
    measured = benchmark.pedantic(rates, rounds=1, iterations=1)
    ratio = measured["cql"] / measured["sac"]
    overhead = measured["cql_alpha0"] / measured["sac"]
    benchmark.extra_info.update(measured, cql_over_sac=ratio, cql_alpha0_over_sac=overhead)
    print(
        f"\ngradient steps/s (batch 32, 3 x 256, one thread): CQL-SAC {measured['cql']:.1f}, "
        f"SAC {measured['sac']:.1f} -> CQL/SAC = {ratio:.3f}; CQLSAC(cql_alpha=0)/SAC = {overhead:.3f}"
    )
    assert 0.02 < ratio < 0.9  # the penalty costs something, but not two orders of magnitude
    assert 0.6 < overhead < 1.5  # without the penalty the subclass is SAC's step
