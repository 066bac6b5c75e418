"""Train and evaluate DQfD (or, with --algo dqn, the study's DQN comparison) under a task's protocol.

    python baselines/dqfd.py --task HRC/LetterAssembly-v0 --seeds 0-4 [--budget smoke|full] [--out DIR]
        [--train-only]

Writes one run folder per seed (config, exact command, commit, the host it ran on, checkpoints,
model, training curve, evaluation records) and a results file
DIR/submissions/<algo>_<task>_<budget>.json. A killed run, started again with the same command,
resumes from its last checkpoint. With --train-only it writes the run folders only; the same
command without it, with every seed, reuses them and writes the results file.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from hrc_bench.training.arguments import EXIT_USAGE, UsageError, add_run_arguments, parse_seeds


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", required=True, help="task id, e.g. HRC/LetterAssembly-v0")
    parser.add_argument("--algo", default="dqfd", choices=["dqfd", "dqn"], help="dqn: no demonstrations")
    parser.add_argument("--seeds", default="0-4", help="train seeds, e.g. 0-4 or 0,2")
    parser.add_argument("--human", default=None, help="training human profile (default: the card's first)")
    add_run_arguments(parser)
    args = parser.parse_args(argv)

    from hrc_bench.cards import CardError
    from hrc_bench.letter_assembly.driver import train_and_evaluate
    from hrc_bench.training.datasets import DatasetMissingError

    try:
        seeds = parse_seeds(args.seeds)
        path = train_and_evaluate(
            algo=args.algo,
            task=args.task,
            seeds=seeds,
            budget=args.budget,
            out=Path(args.out),
            human=args.human,
            progress=not args.no_progress,
            publish=args.publish,
            write_results=not args.train_only,
        )
    except (UsageError, CardError, DatasetMissingError, ValueError) as e:
        print(f"{Path(__file__).name}: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    if path is not None:
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
