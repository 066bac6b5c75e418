"""The README's Python examples run as written, and the results it quotes are the leaderboards'."""

from __future__ import annotations

import csv
import json
import re
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

README = Path(__file__).resolve().parent.parent / "README.md"
BLOCKS = re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), flags=re.S)


def _section(task: str) -> str:
    """The README's section on ``task`` (from its ``### task`` heading to the next), whitespace folded."""
    return " ".join(README.read_text(encoding="utf-8").split(f"### {task}")[1].split("###")[0].split())


def test_readme_has_python_examples():
    assert BLOCKS


@pytest.mark.parametrize("code", BLOCKS, ids=[f"block{i}" for i in range(len(BLOCKS))])
def test_readme_python_block_runs(code):
    exec(compile(code, str(README), "exec"), {"__name__": "readme"})


def _leaderboard_rows() -> list[dict[str, str]]:
    rows: list[dict[str, str]] = []
    for path in sorted((README.parent / "leaderboards").glob("*.csv")):
        with path.open(encoding="utf-8", newline="") as f:
            rows += list(csv.DictReader(f))
    return rows


def test_readme_confidence_intervals_are_leaderboard_rows():
    """Each 'mean [95% CI low, high]' the README quotes is a generated leaderboard row's, not typed."""
    quoted = re.findall(
        r"(\d\.\d{2,3}) \[95% CI (\d\.\d{2,3}), (\d\.\d{2,3})\]", README.read_text(encoding="utf-8")
    )
    assert quoted
    keys = ("mean", "mean_ci_low", "mean_ci_high")
    rows = {tuple(f"{float(r[k]):.{n}f}" for k in keys) for r in _leaderboard_rows() for n in (2, 3)}
    assert [q for q in quoted if q not in rows] == []


def test_readme_cobot_figures_are_the_results_files():
    """The CobotPickPlace paragraph's revision-3 TSR of each method is its archived file's mean success
    (3 decimals: 0.946 is not the target's 0.95), and it names the archive."""
    text = _section("HRC/CobotPickPlace-v0")
    archive = "leaderboards/archive/cobot_pick_place_revision3"
    assert f"`{archive}/`" in text

    def tsr(name: str) -> str:
        data = json.loads((README.parent / archive / f"{name}.json").read_text(encoding="utf-8"))
        return f"{np.mean([r['success'] for r in data['records']]):.3f}"

    assert f"CQL-SAC's TSR was {tsr('cql_sac_mixed_cobot_pick_place_full')} (pick" in text
    assert f"above SAC offline ({tsr('sac_mixed_cobot_pick_place_full')})" in text
    assert f"behaviour cloning ({tsr('bc_mixed_cobot_pick_place_full')})" in text
    assert f"the scripted controller's {tsr('expert_cobot_pick_place')}:" in text


def test_readme_cobot_full_figures_are_the_published_files():
    """The CobotPickPlace paragraph's `full` TSRs at the current revision are the published files'."""
    text = _section("HRC/CobotPickPlace-v0")
    files = README.parent / "leaderboards" / "submissions"

    def records(name: str) -> list[dict]:
        return json.loads((files / f"{name}_mixed_cobot_pick_place_full.json").read_text(encoding="utf-8"))[
            "records"
        ]

    def tsr(rows: list[dict], phase: str | None = None, n: int = 3) -> str:
        return f"{np.mean([r['success'] for r in rows if phase in (None, r['phase'])]):.{n}f}"

    cql = records("cql_sac")
    assert f"At revision {cql[0]['protocol_revision']}'s test and the `full` budget" in text
    assert (
        f"CQL-SAC's TSR is {tsr(cql)} (pick {tsr(cql, 'pick', 2)}, place {tsr(cql, 'place', 2)}, "
        f"the chain {tsr(cql, 'pick_and_place', 2)})"
    ) in text
    assert (
        f"against SAC offline's {tsr(records('sac'))} and behaviour cloning's {tsr(records('bc'))};" in text
    )


def test_readme_station_assist_figures_are_the_results_files():
    """The StationAssist paragraph's accuracies and closed-loop figures are the published CNN results'.

    Its `full` figures are protocol revision 3's (the files archived with it, which it names); its
    revision-4 sentence is the published `sitting` file's.
    """
    text = _section("HRC/StationAssist-v0")
    archive = "leaderboards/archive/station_assist_small_revision3"
    assert f"`{archive}/`" in text
    slowest, to_best, weights = {}, {}, set()
    for tag, train in (("d1", "D1"), ("d1d2", "D1+D2")):
        data = json.loads((README.parent / archive / f"cnn_{tag}_station_assist_small_full.json").read_text())
        table, records = data["training"]["accuracy_table"], data["records"]
        success = 100 * sum(r["success"] for r in records) / len(records)
        violations = sum(r["safety_violations"] for r in records)
        assert (
            f"trained on {train}: test {table['test_pct']:.2f}% (validation {table['validation_pct']:.2f}%), "
            f"closed-loop success {success:.1f}% over {len(records)} episodes with {violations} safety "
            f"violation{'' if violations == 1 else 's'}"
        ) in text
        assert f"revision {records[0]['protocol_revision']};" in text
        slowest[train] = round(max(data["training"]["train_wall_time_s"].values()))
        to_best[train] = round(max(data["training"]["train_to_best_s"].values()))
        weights.add(data["meta"]["hyperparameters"]["hazard_weight"])
    assert f"at most {slowest['D1']} s per seed on D1 and {slowest['D1+D2']} s on D1+D2" in text
    assert (
        f"after at most {to_best['D1']} s of training per seed on D1 and {to_best['D1+D2']} s on D1+D2"
        in text
    )
    (weight,) = weights
    assert f"weigh {weight:g} times as much in the loss" in text
    sitting = json.loads(
        (
            README.parent / "leaderboards" / "submissions" / "cnn_sitting_station_assist_small_sitting.json"
        ).read_text()
    )
    records = sitting["records"]
    assert f"At protocol revision {records[0]['protocol_revision']}" in text
    for people in (("slow", "hasty", "short"), ("brisk", "languid", "restless")):
        mine = [r for r in records if r["human"] in people]
        names = ", ".join(f"`{p}`" for p in people[:-1]) + f" and `{people[-1]}`"
        assert f"{sum(r['success'] for r in mine)} of {len(mine)} episodes with {names}" in text
    violations = sum(r["safety_violations"] for r in records)
    assert f"{violations} safety violation{'' if violations == 1 else 's'} in all" in text
    counts = set()
    for tag in ("d1", "d1d2"):  # the full rows at revision 4: the same two counts, quoted once
        full = json.loads(
            (
                README.parent / "leaderboards" / "submissions" / f"cnn_{tag}_station_assist_small_full.json"
            ).read_text()
        )["records"]
        assert {r["protocol_revision"] for r in full} == {sitting["records"][0]["protocol_revision"]}
        counts.add(
            tuple(
                (
                    sum(r["success"] for r in full if r["human"] in people),
                    sum(r["human"] in people for r in full),
                )
                for people in (("slow", "hasty", "short"), ("brisk", "languid", "restless"))
            )
        )
    ((first, second),) = counts
    assert (
        f"each succeeds in {first[0]} of {first[1]} episodes with the first three and in {second[0]} of {second[1]} with the other three"
        in text
    )


def test_readme_station_assist_sitting_behaviour_is_the_results_files():
    """What the StationAssist paragraphs say the sitting CNNs do with the three out-of-range
    assemblers (the action each episode takes most, sub-assemblies done, vehicles assembled) is
    counted from the published files' records, not typed."""
    text = _section("HRC/StationAssist-v0")
    outside = ("brisk", "languid", "restless")

    def records(tag: str) -> list[dict]:
        path = README.parent / "leaderboards" / "submissions" / f"cnn_{tag}_station_assist_small_sitting.json"
        return [r for r in json.loads(path.read_text())["records"] if r["human"] in outside]

    one = records("sitting")
    modal = Counter(
        Counter(r["actions"]).most_common(1)[0][0] for r in one
    )  # 0 hold, 1 left wheels, 3 front bumper
    assert set(modal) <= {0, 1, 3}
    assert f"none of those {len(one)} episodes gets one sub-assembly done" in text and not any(
        r["subassemblies_done"] for r in one
    )
    assert (
        f"In {modal[0]} of them the CNN mostly holds the chassis still; in the others it keeps it at the "
        f"left wheels' station ({modal[1]}) or the front bumper's ({modal[3]})"
    ) in text
    two = records("sitting2")
    done = sum(r["subassemblies_done"] for r in two) / len(two)
    assert f"gets {done:.1f} of the 4 sub-assemblies done with `brisk`, `languid` and `restless`" in text
    assert f"assembles {sum(r['success'] for r in two)} of their {len(two)} vehicles" in text
