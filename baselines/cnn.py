"""Train the study's CNN on auto-labelled StationAssist demonstrations and run it as the controller.

    python baselines/cnn.py --task HRC/StationAssistSmall-v0 --train D1 [D2] --val D3 --test D4 \\
        [--budget smoke|full] [--seeds 0-2] [--out DIR] [--publish] [--train-only]
    python baselines/cnn.py --task HRC/StationAssistSmall-v0 --budget sitting [--train sitting2] [--seeds 0-4] [--out DIR]
    python baselines/cnn.py --task HRC/StationAssistSmall-v0 --reference hold random oracle [--out DIR] [--publish]

Reports validation and test accuracy like the study's Table II (against Algorithm 1's labels,
and against the simulator's ground truth), then evaluates the trained CNN in closed loop at
10 Hz under the task card's protocol (held-out assemblers: success, waiting time, safety
violations). One run folder per seed, DIR/cnn/<task>/<d1|d1d2...>/<budget>/seed<k>/ (config,
exact command, commit, the host it ran on, per-epoch checkpoint, model, evaluation); a killed
run started again with the same command resumes from its checkpoint and says so on stderr
(``cnn d1 seed 0: resumed from .../seed0/checkpoint.pt at epoch 40 of 100``; the resume points
are kept beside it in ``resumed_from.json`` until the seed is done), and a finished seed is reused
(``cnn d1 seed 0: finished earlier, reusing its results``). Results file:
DIR/submissions/cnn_<d1|d1d2>_<task>_<budget>.json; its ``meta.wall_time_s`` is the training time
summed over the seeds and every attempt (``training.train_wall_time_s`` per seed; the closed-loop
evaluation not included), and ``training.time`` adds the wall time of the command that wrote it,
this attempt's training and the resume points (:mod:`hrc_bench.training.run_log`). ``--reference`` evaluates
the reference policies instead (always hold, uniform random, the oracle that knows the person's
plan; their ``meta.wall_time_s`` is the evaluation's). ``--train-only`` writes the seeds' run
folders only, no results file; the same command without it, with every seed, reuses them and
writes it. The demonstrations must be built first: ``hrc-bench datasets build --task TASK``.

At ``--budget sitting`` the CNN trains on the sitting demonstration instead (what one person records
in about 30 minutes, :data:`hrc_bench.station_assist.datasets.SITTING`; its first vehicles are D1's), with
full's epochs, and validates and tests as at full. The tier is defined by that recording, so it is
the training set whether or not ``--train sitting`` is given; any other ``--train`` is refused, as
is ``--train sitting`` at smoke or full (its results would be filed under a tier it does not meet).
The results file says so: ``training.trained_with`` names the recording, its demonstrator, images
and simulated duration, and ``training.demonstration`` holds them
(DIR/submissions/cnn_sitting_<task>_sitting.json). ``--train sitting2`` trains on the sitting split
between two people instead (:data:`hrc_bench.station_assist.datasets.SITTING2`: the sitting's first
half, then ``[datasets] sitting2``'s person; the study's Table II question at the same human time),
DIR/submissions/cnn_sitting2_<task>_sitting.json.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from hrc_bench.station_assist.driver import run_cnn, run_references
from hrc_bench.training.arguments import EXIT_USAGE, UsageError, add_run_arguments


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", required=True, help="HRC/StationAssistSmall-v0 or HRC/StationAssist-v0")
    parser.add_argument(
        "--train",
        nargs="+",
        default=None,
        help="training demonstrations, e.g. D1 D2 (default: D1; at --budget sitting the sitting demonstration, or sitting2)",
    )
    parser.add_argument("--val", default="D3", help="validation demonstration")
    parser.add_argument("--test", default="D4", help="test demonstration")
    parser.add_argument("--seeds", default=None, help="train seeds, e.g. 0-2 (default: the card's)")
    parser.add_argument(
        "--reference",
        nargs="+",
        default=None,
        metavar="POLICY",
        help="evaluate reference policies: hold random oracle",
    )
    parser.add_argument(
        "--threads",
        type=int,
        default=None,
        help="torch CPU threads (default: the hyperparameters' 1, bit-identical run to run on one machine)",
    )
    add_run_arguments(parser)
    args = parser.parse_args(argv)

    from hrc_bench.cards import CardError, load_card
    from hrc_bench.training.datasets import DatasetMissingError

    try:
        if load_card(args.task).package != "hrc_bench.station_assist":
            raise UsageError(
                f"the CNN baseline is for HRC/StationAssist-v0 and its variants, got {args.task!r}"
            )
        if args.reference and args.train_only:
            raise UsageError(
                "--reference trains nothing and writes the references' results files; --train-only "
                "trains and writes none: pass one of them"
            )
        if args.reference:
            paths = run_references(args)
        else:
            path = run_cnn(args, write_results=not args.train_only)
            paths = [] if path is None else [path]
    except (UsageError, CardError, DatasetMissingError, ValueError) as e:
        print(f"{Path(__file__).name}: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    for path in paths:
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
