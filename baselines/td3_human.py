"""TD3 with and without a human helper on the imperfect runs of Setup I (the Hu-bot study's Setup II).

    python baselines/td3_human.py --task HRC/WarehouseCollect-v0 [--seeds 0-9] [--budget smoke|full]
        [--helpers casual,hesitant] [--out DIR] [--train-only]

Every run that Setup I (baselines/td3.py, same --out and --budget) left imperfect continues
from its best stage twice, for the budget's help stages: Setup II-a with a joystick helper in
the loop (HumanTD3: the helper's actions in a 200-step buffer, human reward 0.1, no exploration
noise), run k helped by the card's held-out test helper number k mod 3 (or of --helpers); and
Setup II-b, plain TD3 for the same budget, the control. Writes DIR/submissions/td3_help_*.json and
td3_no_help_*.json, and prints the paired difference (with minus without help) with its
bootstrap CI. Resumable like td3.py. With --train-only it writes the run folders only (no
results files, no paired difference), and needs only Setup I's runs of --seeds; the same command
without it, with every run, reuses them and writes the results files.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from hrc_bench.training.arguments import EXIT_USAGE, UsageError, add_run_arguments, parse_seeds


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="HRC/WarehouseCollect-v0", help="task id")
    parser.add_argument("--seeds", default=None, help="runs' train seeds (default: the budget's runs)")
    parser.add_argument(
        "--helpers", default=None, help="comma-separated helper profiles (default: the card's test helpers)"
    )
    parser.add_argument(
        "--all-runs", action="store_true", help="continue every run, not only the imperfect ones"
    )
    add_run_arguments(parser, "output folder (the one td3.py wrote)")
    args = parser.parse_args(argv)

    from hrc_bench.cards import CardError
    from hrc_bench.warehouse_collect.driver import NothingToHelp, run_setup_ii

    try:
        seeds = None if args.seeds is None else parse_seeds(args.seeds)
        helpers = (
            None if args.helpers is None else tuple(h.strip() for h in args.helpers.split(",") if h.strip())
        )
        if helpers is not None:
            from hrc_bench.warehouse_collect.profiles import get_helper_profile

            for h in helpers:
                get_helper_profile(h)  # fail before any work on an unknown profile
        paths = run_setup_ii(
            args.task,
            seeds,
            args.budget,
            Path(args.out),
            helpers,
            not args.no_progress,
            args.publish,
            all_runs=args.all_runs,
            write_results=not args.train_only,
        )
    except NothingToHelp as e:
        print(f"{Path(__file__).name}: {e} (pass --all-runs to continue them anyway)")
        return 0
    except (UsageError, CardError, ValueError, FileNotFoundError) as e:
        print(f"{Path(__file__).name}: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    for p in paths:
        print(f"wrote {p}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
