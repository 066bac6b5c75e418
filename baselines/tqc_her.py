"""Train TQC + HER alone on HRC/TeleopAssist-v0, evaluate it beside the held-out operators, and the references.

    python baselines/tqc_her.py --task HRC/TeleopAssist-v0 --mode reach|pick_and_place --seeds 0-4
        [--algo tqc_her|tqc_her_plain] [--budget smoke|sitting|full] [--out DIR] [--publish]
        [--references-only | --train-only]

Trains sb3-contrib's TQC with SB3's HerReplayBuffer (future strategy, 4 sampled goals) under
control="agent" for the task card's budget, then evaluates each seed under the card's protocol
with the policy as the agent in the Kalman fusion (human_agent) and alone (agent), and once the
references human_human, human and random. Writes one run folder per seed (config, exact
command, commit, the host it ran on, checkpoints with the HER buffer, curve.csv, model,
evaluation records) under DIR/tqc_her/<task>/<budget>/ and one results file per mode under
DIR/submissions/. A killed run, started again with the same command, resumes from its last
checkpoint; a finished seed is reused. With --train-only only the seeds' run folders are written
(no references, no results file); the same command without it, with every seed, reuses them and
writes the results files. --algo tqc_her_plain trains the same settings without the
demonstrations (pick-and-place, whose entry has them): the row that shows what they bring, in
DIR/tqc_her_plain/ and its own two results files (the references are tqc_her's).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from hrc_bench.training.arguments import EXIT_USAGE, UsageError, add_run_arguments, parse_seeds


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="HRC/TeleopAssist-v0", help="task id")
    parser.add_argument(
        "--mode",
        default=None,
        choices=["reach", "pick_and_place"],
        help="the teleop task (default: the task id's; pick_and_place runs HRC/TeleopAssistPickPlace-v0)",
    )
    parser.add_argument("--seeds", default="0-4", help="train seeds, e.g. 0-4 or 0,2")
    parser.add_argument(
        "--algo",
        default="tqc_her",
        choices=["tqc_her", "tqc_her_plain"],
        help="tqc_her (default; DemoTQC where the entry has demonstrations), or tqc_her_plain: the same without them",
    )
    parser.add_argument(
        "--references-only",
        action="store_true",
        help="train nothing: evaluate and write only the references (human_human, human, random)",
    )
    add_run_arguments(parser)
    args = parser.parse_args(argv)

    from hrc_bench.cards import CardError
    from hrc_bench.teleop_assist.driver import train_and_evaluate

    try:
        if args.references_only and args.train_only:
            raise UsageError(
                "--references-only writes only the references' results files, --train-only no results "
                "file at all: pass one of them"
            )
        paths = train_and_evaluate(
            task=args.task,
            teleop_task=args.mode,
            seeds=[] if args.references_only else parse_seeds(args.seeds),
            budget=args.budget,
            out=Path(args.out),
            progress=not args.no_progress,
            publish=args.publish,
            write_results=not args.train_only,
            algo=args.algo,
        )
    except (UsageError, CardError, ValueError, FileNotFoundError) as e:
        print(f"{Path(__file__).name}: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("interrupted; run the same command again to resume from the last checkpoint", file=sys.stderr)
        return 130
    for path in paths:
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
