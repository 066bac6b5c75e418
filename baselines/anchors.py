"""Evaluate the two normalization anchors (uniform random policy, scripted expert) under a task's protocol.

    python baselines/anchors.py --task HRC/LetterAssembly-v0 [--out DIR] [--publish]

The expert is the task's scripted one (LetterAssembly: follows the oracle; WarehouseCollect:
drives to the nearest box).

Writes DIR/submissions/{random,expert}_<task>.json, results files the leaderboard reads.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import gymnasium as gym

import hrc_bench  # noqa: F401
from hrc_bench.cards import CardError, load_card, slug
from hrc_bench.evaluation.policies import builtin_policy
from hrc_bench.evaluation.protocol import evaluate, results_file
from hrc_bench.io import atomic_write_json


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", required=True)
    parser.add_argument("--out", default="runs")
    parser.add_argument(
        "--publish", action="store_true", help="also copy the results to leaderboards/submissions"
    )
    args = parser.parse_args(argv)
    try:
        card = load_card(args.task)
    except CardError as e:
        print(f"{Path(__file__).name}: error: {e}", file=sys.stderr)
        return 2
    env = gym.make(args.task)
    for name in ("random", "expert"):
        start = time.perf_counter()
        policy = builtin_policy(name, env)
        method = policy.method
        records = evaluate(policy, card, policy_id=name, env_id=args.task, progress=True)
        results = results_file(
            records,
            method=method,
            task=args.task,
            budget="none",
            train_seeds=[],
            wall_time_s=time.perf_counter() - start,
        )
        file_name = f"{name}_{slug(args.task)}.json"
        path = atomic_write_json(Path(args.out) / "submissions" / file_name, results)
        if args.publish:
            atomic_write_json(Path("leaderboards") / "submissions" / file_name, results)
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
