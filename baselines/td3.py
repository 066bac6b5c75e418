"""TD3 on HRC/WarehouseCollect-v0, the Hu-bot study's Setup I: validation stages, best-stage selection.

    python baselines/td3.py --task HRC/WarehouseCollect-v0 [--seeds 0-9] [--budget smoke|full] [--out DIR]
        [--train-only]

Each run learns alone for the budget's steps, validated after every stage by one episode from
each start pose; its best stage is inspected (quality class, behaviour problems) and goes
through the protocol's final test. Writes run folders under DIR/td3/warehouse_collect/<budget>/
and the results file DIR/submissions/td3_warehouse_collect_<budget>.json. A killed run, started
again with the same command, resumes from its last stage. With --train-only it writes the run
folders only (no inspection, no results file); the same command without it, with every run,
reuses them and writes the results file. Then run baselines/td3_human.py for Setup II on the
imperfect runs.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from hrc_bench.training.arguments import EXIT_USAGE, UsageError, add_run_arguments, parse_seeds


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="HRC/WarehouseCollect-v0", help="task id")
    parser.add_argument(
        "--seeds", default=None, help="runs' train seeds, e.g. 0-9 (default: the budget's runs)"
    )
    add_run_arguments(parser)
    args = parser.parse_args(argv)

    from hrc_bench.cards import CardError
    from hrc_bench.warehouse_collect.driver import run_setup_i

    try:
        seeds = None if args.seeds is None else parse_seeds(args.seeds)
        path = run_setup_i(
            args.task,
            seeds,
            args.budget,
            Path(args.out),
            not args.no_progress,
            args.publish,
            write_results=not args.train_only,
        )
    except (UsageError, CardError, ValueError, FileNotFoundError) as e:
        print(f"{Path(__file__).name}: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    if path is not None:
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
