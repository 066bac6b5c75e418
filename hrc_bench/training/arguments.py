"""What every baseline script and the ``hrc-bench`` command share: seeds, the run options, usage errors.

Bad input is a :class:`UsageError`: printed as one line, exit status :data:`EXIT_USAGE`.
"""

from __future__ import annotations

import argparse

from hrc_bench.cards import BUDGET_TIERS

EXIT_USAGE = 2


class UsageError(Exception):
    """Bad input from the user: printed as one line, exit status 2."""


def parse_seeds(text: str) -> list[int]:
    """``"0-4"`` -> [0, 1, 2, 3, 4]; ``"0,2,5"`` -> [0, 2, 5]."""
    seeds: list[int] = []
    try:
        for part in text.split(","):
            if "-" in part.strip()[1:]:
                lo, hi = part.split("-", 1)
                if int(hi) < int(lo):
                    raise ValueError
                seeds.extend(range(int(lo), int(hi) + 1))
            else:
                seeds.append(int(part))
    except ValueError:
        raise UsageError(f"--seeds must look like '0-4' or '0,2,5', got {text!r}") from None
    if len(set(seeds)) != len(seeds) or any(s < 0 for s in seeds):
        raise UsageError(f"--seeds must be distinct non-negative integers, got {text!r}")
    return seeds


def add_run_arguments(parser: argparse.ArgumentParser, out_help: str = "output folder") -> None:
    """The options every baseline script shares: --budget, --out, --publish, --train-only, --no-progress."""
    parser.add_argument(
        "--budget", default="smoke", choices=BUDGET_TIERS, help="budget tier of the task card"
    )
    parser.add_argument("--out", default="runs", help=out_help)
    parser.add_argument(
        "--publish", action="store_true", help="also copy the results to leaderboards/submissions"
    )
    parser.add_argument(
        "--train-only",
        action="store_true",
        help="train and evaluate these seeds into their run folders, write no results file; "
        "the same command without it, with every seed, merges them",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
