"""Record the human time of a reference baseline's results file written before the drivers recorded it.

    python baselines/record_human_time.py leaderboards/submissions/*.json [--check]

Each reference driver now writes ``training.human_minutes``: the minutes of a person's time its
training used, at the study's pace, as its task card derives them for each reference method and
tier (``[protocol.human_minutes]``). A file written before that has no such field, and its tables
say "not recorded". The minutes depend on the task, the tier and the method only (the
demonstrations, datasets, helped stages or episodes that tier gives that method), never on how
the run went, so this script adds the card's value to such a file, with
``training.human_minutes_recorded`` saying by what, at which commit and when; the records and
every other field are kept as they were. Files that already have the field, untrained reference
policies, and methods the card gives no minutes for (a CobotPickPlace method trained on another
dataset tier than the reference ``mixed``) are left alone and said so. A changed file must be
verified again (``hrc-bench verify --stamp``): its stamp is of its old bytes.

``--check`` writes nothing and exits 1 if any file would change.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from hrc_bench.cards import load_card
from hrc_bench.evaluation.protocol import git_commit
from hrc_bench.io import atomic_write_json
from hrc_bench.results.schema import ResultsError, load_results


def card_minutes(data: dict[str, Any]) -> tuple[float | None, str]:
    """The card's human minutes for a results file's (single) trained method, and why if none."""
    policies = sorted({r["policy"] for r in data["records"]})
    if all(r["train_seed"] is None for r in data["records"]):
        return None, "untrained reference policy"
    if len(policies) != 1:
        return None, f"more than one policy ({', '.join(policies)})"
    dataset = data["meta"].get("hyperparameters", {}).get("dataset")
    if dataset is not None and dataset != "mixed":
        return None, f"dataset tier {dataset!r}: the card's minutes are the mixed tier's"
    minutes = load_card(data["meta"]["task"]).human_minutes_for(data["meta"]["budget"], policies[0])
    if minutes is None:
        return None, f"the card gives no minutes for {policies[0]!r} at {data['meta']['budget']!r}"
    return minutes, ""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("files", nargs="+", type=Path)
    parser.add_argument("--check", action="store_true", help="write nothing; exit 1 if a file would change")
    args = parser.parse_args(argv)
    changed = 0
    for path in args.files:
        try:
            load_results(path)  # a file that does not parse is reported, not rewritten
        except ResultsError as e:
            print(f"{path}: skipped: {e}", file=sys.stderr)
            continue
        data = json.loads(path.read_text())
        training = data.setdefault("training", {})
        if "human_minutes" in training:
            print(f"{path.name}: already records {training['human_minutes']:g} human minutes")
            continue
        minutes, why = card_minutes(data)
        if minutes is None:
            print(f"{path.name}: left alone ({why})")
            continue
        changed += 1
        if args.check:
            print(f"{path.name}: would record {minutes:g} human minutes")
            continue
        training["human_minutes"] = minutes
        training["human_minutes_recorded"] = {
            "by": "baselines/record_human_time.py (the task card's [protocol.human_minutes])",
            "commit": git_commit(),
            "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        }
        atomic_write_json(path, data)
        print(f"{path.name}: recorded {minutes:g} human minutes; verify it again (hrc-bench verify --stamp)")
    return 1 if args.check and changed else 0


if __name__ == "__main__":
    sys.exit(main())
