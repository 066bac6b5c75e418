"""``hrc-bench verify``'s replay speed as a ratio to the env's own steps/s, measured in the same run.

The reference steps the same env through the same episodes (reset from each record's seed, then
its logged actions, converted once) with nothing else; verify adds reading the record and
checking every recorded number (building the envs and deriving the reset seeds come first, as
setup). The task's target: at least 0.90; on the idle 2-core development machine verify
measured 1.06 on WarehouseCollect (3,852 steps/s) and 1.02 on LetterAssembly (182,245 steps/s),
whose 25-step episodes make the per-record checks show most. The two take turns, five rounds or
more (short passes go on longer), and the median of the rounds' ratios is asserted: measured one
after the other, a shared machine's load changing between them moved the ratio from 0.71 to 1.30
with nothing changed. Only the ratio is asserted, with room for a shared CI machine, never an
absolute time.
"""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np
import pytest

import hrc_bench  # noqa: F401
from hrc_bench.cards import load_card
from hrc_bench.evaluation.policies import RandomPolicy
from hrc_bench.evaluation.protocol import episode_seed, evaluate, results_file
from hrc_bench.io import atomic_write_json
from hrc_bench.results.submissions import read
from hrc_bench.results.verify import verify_results

TARGET = 0.90
FLOOR = 0.75  # a busy shared CI machine may not reach the target; below this is a regression
ROUNDS = 5  # at least, each; short passes go on until each side has had MIN_SECONDS
MIN_SECONDS = 4.0


def env_pass(results):
    """The env alone: a callable that steps the same resets and actions once and returns steps/s."""
    card = load_card(results.task)
    envs = {h: gym.make(results.task, human=h) for h in {r["human"] for r in results.records}}
    plan = []
    for r in results.records:
        dtype = r.get("action_dtype")
        actions = r["actions"] if dtype is None else list(np.asarray(r["actions"], dtype))
        condition = r.get(card.condition)
        plan.append((envs[r["human"]], episode_seed(r["eval_seed"], r["episode"]), condition, actions))

    def once() -> float:
        steps, start = 0, time.perf_counter()
        for env, seed, condition, actions in plan:
            env.reset(seed=seed, options=None if condition is None else {card.condition: condition})
            for a in actions:
                _, _, terminated, truncated, _ = env.step(a)
                steps += 1
                if terminated or truncated:
                    break
        return steps / (time.perf_counter() - start)

    return once


@pytest.mark.parametrize("task", ["HRC/WarehouseCollect-v0", "HRC/LetterAssembly-v0"])
def test_verify_replays_at_env_speed(benchmark, tmp_path, task):
    env = gym.make(task)
    records = evaluate(RandomPolicy(env.action_space), load_card(task), policy_id="random")
    path = atomic_write_json(
        tmp_path / "r.json", results_file(records, method="random", task=task, budget="none", train_seeds=[])
    )
    results = read(path)
    reference_pass = env_pass(results)

    def verify_pass() -> float:
        report = verify_results(results)
        assert report.ok, report.summary()
        return report.steps / report.seconds

    def interleaved() -> tuple[list[float], list[float]]:
        """Each side's rate per round, the two taking turns, so that a shared machine's load falls on both."""
        rates: tuple[list[float], list[float]] = ([], [])
        start = time.perf_counter()
        while len(rates[0]) < ROUNDS or time.perf_counter() - start < 2 * MIN_SECONDS:
            rates[0].append(verify_pass())
            rates[1].append(reference_pass())
        return rates

    ours_all, reference_all = benchmark.pedantic(interleaved, rounds=1, iterations=1)
    ours, reference = max(ours_all), max(reference_all)
    ratio = float(np.median(np.divide(ours_all, reference_all)))  # each round's pair, side by side in time
    benchmark.extra_info.update(verify_steps_per_s=ours, env_steps_per_s=reference, ratio=ratio)
    print(
        f"\n{task}: verify {ours:,.0f} steps/s, env alone {reference:,.0f} steps/s (best of {len(ours_all)} each);"
        f" median ratio {ratio:.2f}"
    )
    assert ratio >= FLOOR
