"""TQC + HER training speed on TeleopAssist's pick-and-place: the chosen settings beside the zoo's.

The rl-baselines3-zoo's FetchPickAndPlace entry (3 x 512 nets, 2 critics, batch 1024) and the
settings ``baselines/hyperparams/tqc_her.toml`` gives ``HRC/TeleopAssistPickPlace-v0`` (DemoTQC:
3 x 256 nets, 2 critics, batch 256, and the behaviour-cloning term on a batch of 128
demonstration transitions) are each timed in the same run, on one torch thread: training steps
per second (an env step and a gradient step each), after ``learning_starts``, the best of 2 rounds
taken in turn. The issue's budget (2 hours a seed, 25,000 steps) needs the chosen settings; the
zoo's would take days. On the 2-core development machine, beside five trainings (2026-12-25), the
chosen settings made 7.5 to 7.8 times as many steps per second as the zoo's (8.2 to 9.7 against
1.1 to 1.3; at batch 512, beside two trainings, 4.2 to 5.5 times). The assertion is a ratio, never
an absolute time.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

import hrc_bench  # noqa: F401
from hrc_bench.teleop_assist import driver as teleop_runs
from hrc_bench.training.hyperparams import load_hyperparams

TASK = "HRC/TeleopAssistPickPlace-v0"
STARTS = 300  # random steps first (one episode: HER samples whole ones; the chosen settings' own), not timed
DEMOS = 2  # demonstration episodes in the chosen settings' buffer (the BC term needs some)
FLOOR = 2.5  # the chosen settings' steps/s over the zoo's may not fall below this
ZOO = {"net_arch": [512, 512, 512], "n_critics": 2, "batch_size": 1024, "demonstrations": 0}


def model(settings: dict[str, Any]) -> Any:
    hp = {**load_hyperparams("tqc_her", TASK), **settings, "learning_starts": STARTS}
    env = teleop_runs._train_env(TASK, hp)
    demos = int(hp.get("demonstrations", 0)) and DEMOS
    built = teleop_runs.make_model(hp, env, 5000, seed=0, demos=demos)
    if demos:
        built.add_demonstrations(teleop_runs.demonstrations(TASK, hp, demos, seed=0))
    built.learn(STARTS + 1)  # past learning_starts: the first gradient step's set-up is not timed
    return built


def steps_per_second(built: Any, steps: int) -> float:
    start = time.perf_counter()
    built.learn(steps, reset_num_timesteps=False)
    return steps / (time.perf_counter() - start)


def rates() -> dict[str, float]:
    import torch

    torch.set_num_threads(1)
    models = {"chosen": model({}), "zoo": model(ZOO)}
    steps = {"chosen": 12, "zoo": 4}
    best = dict.fromkeys(models, 0.0)
    for _ in range(2):
        for name, built in models.items():
            best[name] = max(best[name], steps_per_second(built, steps[name]))
    return {
        "chosen_steps_per_s": best["chosen"],
        "zoo_steps_per_s": best["zoo"],
        "ratio": best["chosen"] / best["zoo"],
    }


def test_the_chosen_settings_train_several_times_faster_than_the_zoos(benchmark):
    measured = benchmark.pedantic(rates, rounds=1, iterations=1)
    benchmark.extra_info.update(measured)
    print(
        f"\nTQC + HER on {TASK}: chosen {measured['chosen_steps_per_s']:.2f} steps/s, "
        f"zoo {measured['zoo_steps_per_s']:.2f} steps/s ({measured['ratio']:.1f} x)"
    )
    assert np.isfinite(measured["ratio"]) and measured["ratio"] >= FLOOR
