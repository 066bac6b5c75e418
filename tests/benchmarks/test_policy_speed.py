"""How fast the protocol asks a stable-baselines3 model for its action (:func:`hrc_bench.evaluation.protocol.sb3_policy`).

Every SB3 baseline's evaluation (DQfD, TD3, CQL-SAC, TQC + HER) calls the policy once per env step.
SB3's ``model.predict`` puts the policy in evaluation mode on each call, walking all its modules;
``sb3_policy`` does so only when the mode changed and computes the same action, to the bit
(``tests/test_protocol.py``). Both are timed here in the same run, on CobotPickPlace's SAC policy
(SB3's default 2 x 256 nets, the CQL-SAC baseline's): calls per second, the best of 5 rounds taken
in turn, as a ratio. On the 2-core development machine the adapter made 1.3 to 1.9 times as many calls per second
(2026-12-22, beside two training runs). The assertion guards the gain with room for a busy machine.
"""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np

import hrc_bench  # noqa: F401
from hrc_bench.evaluation.protocol import sb3_policy

CALLS = 500
ROUNDS = 5
FLOOR = 1.2  # the adapter's calls/s over predict's may not fall below this


def seconds(act, observations) -> float:
    start = time.perf_counter()
    for obs in observations:
        act(obs)
    return time.perf_counter() - start


def rates() -> dict[str, float]:
    """Calls per second of each, the best of ``ROUNDS`` rounds taken in turn (one, then the other),
    so a busy spell of the machine slows both."""
    import torch
    from stable_baselines3 import SAC

    torch.set_num_threads(1)
    env = gym.make("HRC/CobotPickPlace-v0")
    model = SAC("MlpPolicy", env, seed=0, device="cpu")
    env.observation_space.seed(0)
    observations = [env.observation_space.sample() for _ in range(CALLS)]
    acts = {"predict": lambda o: model.predict(o, deterministic=True)[0], "sb3_policy": sb3_policy(model)}
    best = dict.fromkeys(acts, float("inf"))
    for _ in range(ROUNDS):
        for name, act in acts.items():
            best[name] = min(best[name], seconds(act, observations))
    env.close()
    predict, ours = CALLS / best["predict"], CALLS / best["sb3_policy"]
    return {"predict_calls_per_s": predict, "sb3_policy_calls_per_s": ours, "ratio": ours / predict}


def test_the_sb3_adapter_outpaces_predict(benchmark):
    measured = benchmark.pedantic(rates, rounds=1, iterations=1)
    benchmark.extra_info.update(measured)
    print(
        f"\nSAC policy on CobotPickPlace: model.predict {measured['predict_calls_per_s']:,.0f} calls/s, "
        f"sb3_policy {measured['sb3_policy_calls_per_s']:,.0f} calls/s ({measured['ratio']:.2f} x)"
    )
    assert np.isfinite(measured["ratio"]) and measured["ratio"] >= FLOOR
