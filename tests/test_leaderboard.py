"""Results files and leaderboards: validation errors a user can act on, and generated tables."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import gymnasium as gym
import pytest

from hrc_bench.cards import load_card
from hrc_bench.evaluation.protocol import episodes, package_versions, results_file
from hrc_bench.io import atomic_write_json, atomic_write_text
from hrc_bench.leaderboard.tables import build_leaderboard, score_files, slug
from hrc_bench.results.schema import ResultsError, load_results, parse_results

TASK = "HRC/LetterAssembly-v0"
CARD = load_card(TASK)


PRODUCTS = tuple(gym.make(TASK).unwrapped.products)
PLAN = list(episodes(CARD, products=PRODUCTS))
"""The protocol's evaluation episodes of one run."""


def make_records(
    policy: str, train_seeds: list[int | None], score: float, episodes: int | None = None
) -> list[dict[str, Any]]:
    """Records of exactly the protocol's episodes (the first ``episodes`` of them, if given), each with an
    action log, as `hrc-bench validate` wants them; train seed s scores ``score + s``."""
    records = []
    for train_seed in train_seeds:
        ret = score + (train_seed or 0)
        for ep in PLAN if episodes is None else PLAN[:episodes]:
            records.append(
                {
                    "task": TASK,
                    "task_version": CARD.version,
                    "protocol_revision": CARD.revision,
                    "policy": policy,
                    "train_seed": train_seed,
                    "eval_seed": ep.eval_seed,
                    "human": ep.human,
                    "episode": ep.episode,
                    "product": ep.product,
                    "return": ret,
                    "length": 7,
                    "success": ret >= CARD.primary_max,
                    "rejections": 1,
                    "human_fetches": 0,
                    "invalid_offers": 0,
                    "actions": [0, 1, 2, 3, 4, 5, 6],
                }
            )
    return records


def make_results(method: str, budget: str, records: list[dict[str, Any]], **meta: Any) -> dict[str, Any]:
    seeds = sorted({r["train_seed"] for r in records if r["train_seed"] is not None})
    return {
        "schema": "hrc-bench/results/1",
        "meta": {
            "method": method,
            "task": TASK,
            "budget": budget,
            "train_seeds": seeds,
            "hyperparameters": {"lr": 1e-3},
            "packages": package_versions(),
            "commit": "abc123",
            "command": f"python baselines/{method.lower()}.py",
            "hardware": "test",
            "wall_time_s": 1.5,
            "created": "2026-12-13T14:00:00Z",
            **meta,
        },
        "records": records,
        "submission": {"name": method, "authors": ["A. Person"], "url": "https://example.org"},
    }


@pytest.fixture
def submissions(tmp_path: Path) -> Path:
    folder = tmp_path / "submissions"
    atomic_write_json(folder / "dqn.json", make_results("DQN", "full", make_records("dqn", [0, 1, 2], 1.0)))
    atomic_write_json(
        folder / "dqfd.json", make_results("DQfD", "full", make_records("dqfd", [0, 1, 2], 4.0))
    )
    atomic_write_json(
        folder / "dqfd_smoke.json", make_results("DQfD", "smoke", make_records("dqfd", [0], 2.5))
    )
    random = make_results("random", "none", make_records("uniform-random", [None], -20.0))
    atomic_write_json(folder / "random.json", random)
    return folder


def csv_rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def test_slug_is_the_snake_case_name_without_version() -> None:
    assert slug("HRC/LetterAssembly-v0") == "letter_assembly"
    assert slug("HRC/CobotPickPlace-v12") == "cobot_pick_place"
    assert slug("HRC/LetterAssemblyAmbiguous-v0") == "letter_assembly_ambiguous"


def test_build_writes_markdown_and_csv_ranked_by_iqm(submissions: Path, tmp_path: Path) -> None:
    out = tmp_path / "boards"
    paths = build_leaderboard(submissions, out)
    assert paths[:2] == [out / "letter_assembly.md", out / "letter_assembly.csv"]
    assert set(paths[2:]) == {
        out / "suite.md",
        out / "index.html",
        out / "plots" / "performance_profiles.png",
    }
    rows = csv_rows(out / "letter_assembly.csv")
    assert [(r["method"], r["budget"], r["submission"]) for r in rows] == [  # by tier, then IQM
        ("DQfD", "full", "dqfd.json"),
        ("DQN", "full", "dqn.json"),
        ("DQfD", "smoke", "dqfd_smoke.json"),
        ("random", "none", "random.json"),
    ]
    dqfd = rows[0]
    assert (dqfd["runs"], dqfd["episodes"], dqfd["mean"], dqfd["iqm"]) == (
        "3",
        str(3 * len(PLAN)),
        "5.0000",
        "5.0000",
    )
    assert (dqfd["rejections"], dqfd["success_rate"]) == ("1.0000", "0.0000")
    assert rows[3]["runs"] == "3"  # an untrained policy: one run per eval seed
    assert float(dqfd["normalized_iqm"]) > float(rows[3]["normalized_iqm"])

    md = (out / "letter_assembly.md").read_text()
    head = md.splitlines()[:6]
    assert "Generated by `hrc-bench leaderboard build`" in head[0] and "Do not edit by hand" in head[0]
    assert "from submissions/*.json" in head[0]  # the folder it was built from, not the published one
    assert "their numbers are not results" in md  # a smoke row is in it
    assert "their numbers are not results" in (out / "suite.md").read_text()
    assert f"Protocol revision {CARD.revision}" in md and "2000 resamples" in md

    def section(title: str, end: str) -> list[str]:
        text = md[md.index(title) : md.index(end)]
        return [
            line.split(" | ")[0] for line in text.splitlines() if line.startswith("| ") and "---" not in line
        ][1:]

    # One table per tier, the headline sitting first (here empty: the references alone), each with the
    # untrained references beside its rows, by IQM.
    assert (
        md.index("## Headline: after one sitting") < md.index("## Asymptote") < md.index("## Pipeline check")
    )
    assert section("## Headline", "## Asymptote") == ["| random"]
    assert section("## Asymptote", "## Pipeline check") == ["| DQfD", "| DQN", "| random"]
    assert section("## Pipeline check", "## By human profile") == ["| DQfD", "| random"]
    for human in CARD.test_humans:
        assert f"### `{human}`" in md
    assert "`dqfd_smoke.json`" in md


def test_build_is_deterministic(submissions: Path, tmp_path: Path) -> None:
    first = [p.read_bytes() for p in build_leaderboard(submissions, tmp_path / "a")]
    second = [p.read_bytes() for p in build_leaderboard(submissions, tmp_path / "b")]
    assert first == second


def test_build_names_a_malformed_submission(submissions: Path, tmp_path: Path) -> None:
    atomic_write_text(submissions / "broken.json", '{"schema": ')
    with pytest.raises(ResultsError, match=r"broken\.json: not valid JSON"):
        build_leaderboard(submissions, tmp_path / "out")


def test_build_refuses_two_rows_of_one_method_and_budget(submissions: Path, tmp_path: Path) -> None:
    atomic_write_json(
        submissions / "dqn_again.json", make_results("DQN", "full", make_records("dqn", [0, 1, 2], 1.5))
    )
    with pytest.raises(
        ResultsError, match=r"dqn_again\.json: method 'DQN' at budget 'full' is already submitted"
    ):
        build_leaderboard(submissions, tmp_path / "out")


def test_build_refuses_records_off_the_protocol(tmp_path: Path) -> None:
    records = make_records("dqn", [0], 1.0)
    records[0]["human"] = CARD.train_humans[0]
    atomic_write_json(tmp_path / "s" / "train_human.json", make_results("DQN", "full", records))
    with pytest.raises(ResultsError, match=r"train_human\.json: records\[0\] is of eval_seed .* test humans"):
        build_leaderboard(tmp_path / "s", tmp_path / "out")


def test_build_refuses_a_run_missing_part_of_the_protocol(tmp_path: Path) -> None:
    records = [r for r in make_records("dqn", [0], 1.0) if r["eval_seed"] != CARD.eval_seeds[-1]]
    atomic_write_json(tmp_path / "s" / "partial.json", make_results("DQN", "full", records))
    with pytest.raises(
        ResultsError, match=rf"partial\.json: .* no episodes on eval_seed {CARD.eval_seeds[-1]}"
    ):
        build_leaderboard(tmp_path / "s", tmp_path / "out")


def test_build_refuses_an_old_protocol_revision(tmp_path: Path) -> None:
    records = [{**r, "protocol_revision": CARD.revision - 1} for r in make_records("dqn", [0], 1.0)]
    atomic_write_json(tmp_path / "s" / "old.json", make_results("DQN", "full", records))
    with pytest.raises(ResultsError, match=r"old\.json: records are of protocol revision"):
        build_leaderboard(tmp_path / "s", tmp_path / "out")


def test_load_results_reads_what_protocol_results_file_writes(tmp_path: Path) -> None:
    records = make_records("dqfd", [0, 1], 4.0)
    records[0]["product"] = None  # tasks without products record a null product
    data = results_file(records, method="DQfD", task=TASK, budget="smoke", train_seeds=[0, 1])
    atomic_write_json(tmp_path / "r.json", data)
    results = load_results(tmp_path / "r.json")
    assert results.meta["method"] == "DQfD" and len(results.records) == len(records)
    assert results.submission is None


def test_score_files_prints_a_table_per_task(submissions: Path) -> None:
    text = score_files([submissions / "dqn.json", submissions / "dqfd.json"], by_human=True)
    assert text.startswith(f"{TASK} (protocol revision {CARD.revision}")
    overall = text.split("by human profile")[0]
    assert overall.index("DQfD") < overall.index("DQN")
    assert all(human in text for human in CARD.test_humans)
    with pytest.raises(ResultsError, match="no results files"):
        score_files([])


def valid() -> dict[str, Any]:
    return make_results("DQN", "full", make_records("dqn", [0], 1.0, episodes=9))


def with_record(**changes: Any) -> dict[str, Any]:
    data = valid()
    data["records"][3] = {**data["records"][3], **changes}
    return data


def without_return() -> dict[str, Any]:
    data = valid()
    del data["records"][3]["return"]
    return data


MALFORMED: dict[str, tuple[Any, str]] = {
    # name: (file content (str: raw text), what the message must say)
    "invalid_json": (
        '{"schema": "hrc-bench/results/1",\n "meta": {}\n "records": []}',
        r"not valid JSON \(line 3",
    ),
    "wrong_schema": (
        {**valid(), "schema": "foo"},
        r"not a hrc-bench results file \(schema is 'foo', expected",
    ),
    "no_schema": ({"meta": {}, "records": []}, "not a hrc-bench results file"),
    "top_level_list": ([], "top level is a list; expected a JSON object"),
    "missing_return": (without_return(), r"records\[3\] has no 'return'; every episode record needs task, "),
    "wrong_type": (with_record(success="yes"), r"records\[3\]\['success'\] is 'yes'; expected true or false"),
    "bool_seed": (with_record(eval_seed=True), r"records\[3\]\['eval_seed'\] is True; expected an integer"),
    "nan_return": (json.dumps(with_record(**{"return": float("nan")})), r"records\[3\]\['return'\] is nan"),
    "foreign_task": (
        with_record(task="HRC/CobotPickPlace-v0"),
        r"records\[3\] is of task 'HRC/CobotPickPlace-v0'",
    ),
    "empty_records": ({**valid(), "records": []}, "'records' is empty; expected a non-empty list"),
    "bad_budget": ({**valid(), "meta": {**valid()["meta"], "budget": "huge"}}, r"meta\['budget'\] is 'huge'"),
    "no_method": (
        {**valid(), "meta": {"task": TASK}},
        "meta has no 'method'; results metadata needs method, task",
    ),
    "unknown_key": ({**valid(), "recrods": []}, "unknown top-level key 'recrods'"),
    "nested_metric": (
        with_record(trace=[1, 2]),
        r"records\[3\]\['trace'\] is \[1, 2\]; task metrics must be",
    ),
    "duplicate": ({**valid(), "records": valid()["records"] * 2}, r"repeats records\[0\]"),
    "unlisted_seed": (with_record(train_seed=9), r"train_seed 9, which is not in meta.train_seeds"),
}


@pytest.mark.parametrize("case", sorted(MALFORMED))
def test_malformed_results_raise_a_results_error_naming_the_file(case: str, tmp_path: Path) -> None:
    content, message = MALFORMED[case]
    path = tmp_path / f"{case}.json"
    atomic_write_text(path, content if isinstance(content, str) else json.dumps(content))
    with pytest.raises(ResultsError, match=message) as error:
        load_results(path)
    assert str(error.value).startswith(f"{path}: ")
    assert "\n" not in str(error.value)


def test_a_missing_results_file_is_a_results_error(tmp_path: Path) -> None:
    with pytest.raises(ResultsError, match=r"nowhere\.json: no such results file"):
        load_results(tmp_path / "nowhere.json")
    with pytest.raises(ResultsError, match="no such submissions folder"):
        build_leaderboard(tmp_path / "none", tmp_path / "out")


def test_parse_results_accepts_a_valid_file() -> None:
    results = parse_results(valid(), "x.json")
    assert results.task == TASK and results.submission == valid()["submission"]


def test_episodes_to_convergence_column(tmp_path: Path) -> None:
    folder = tmp_path / "submissions"
    data = make_results("DQfD", "full", make_records("dqfd", [0, 1, 2], 4.0))
    data["training"] = {"episodes_to_convergence": {"0": 40, "1": 60, "2": None}}
    atomic_write_json(folder / "dqfd.json", data)
    atomic_write_json(folder / "dqn.json", make_results("DQN", "full", make_records("dqn", [0, 1, 2], 1.0)))
    md = next(p for p in build_leaderboard(folder, tmp_path / "out") if p.suffix == ".md").read_text()
    assert "episodes to convergence (converged seeds)" in md
    dqfd_row = next(line for line in md.splitlines() if line.startswith("| DQfD"))
    assert "| 50 (2/3) |" in dqfd_row
    dqn_row = next(line for line in md.splitlines() if line.startswith("| DQN"))
    assert "| - |" in dqn_row


def test_accuracy_column_shows_the_classifiers_test_and_validation_accuracy(
    tmp_path: Path, monkeypatch
) -> None:
    """StationAssist's column (its card's ``training_column``), here on LetterAssembly's files."""
    import dataclasses

    import hrc_bench.leaderboard.tables as tables

    station = load_card("HRC/StationAssist-v0").training_column
    monkeypatch.setattr(
        tables, "load_card", lambda task: dataclasses.replace(load_card(task), training_column=station)
    )
    folder = tmp_path / "submissions"
    data = make_results("CNN", "full", make_records("cnn", [0, 1, 2], 4.0))
    data["training"] = {"accuracy_table": {"test_pct": 98.71, "validation_pct": 99.68}}
    atomic_write_json(folder / "cnn.json", data)
    bad = make_results("Half", "full", make_records("half", [0, 1, 2], 2.0))
    bad["training"] = {"accuracy_table": {"test_pct": "high"}}  # not a number: no cell, no crash
    atomic_write_json(folder / "half.json", bad)
    atomic_write_json(
        folder / "hold.json", make_results("Hold", "full", make_records("hold", [0, 1, 2], 1.0))
    )
    md = next(p for p in build_leaderboard(folder, tmp_path / "out") if p.suffix == ".md").read_text()
    assert "test % (validation %)" in md and "Algorithm 1's labels" in md

    def row(method: str) -> str:  # the first table's: the leaderboard itself
        return next(line for line in md.splitlines() if line.startswith(f"| {method} |"))

    assert "| 98.71 (99.68) |" in row("CNN")
    assert "| - |" in row("Half") and "| - |" in row("Hold")


def test_committed_leaderboard_is_what_the_submissions_generate(tmp_path: Path) -> None:
    """leaderboards/*.md and *.csv are generated, never edited: rebuilding gives the same bytes."""
    root = Path(__file__).resolve().parent.parent / "leaderboards"
    import shutil

    out = (
        tmp_path / "leaderboards"
    )  # the same layout: the page links to the submissions, the tables name them
    shutil.copytree(root / "submissions", out / "submissions")
    if (root / "verified").is_dir():
        shutil.copytree(root / "verified", out / "verified")
    written = build_leaderboard(out / "submissions", out)
    assert written
    for path in written:
        name = path.relative_to(out)
        assert path.read_bytes() == (root / name).read_bytes(), (
            f"{name} differs: run hrc-bench leaderboard build"
        )


def test_compare_pairs_train_seeds_and_gives_the_bootstrap_ci_of_the_difference(tmp_path: Path) -> None:
    from hrc_bench.leaderboard.tables import compare_files, format_comparison

    primary = CARD.primary_metric
    a_records = make_records("dqfd", [0, 1, 2], 4.0)
    for r in a_records:  # seed differences over b: +2, +3, +4
        r[primary] = float(r["train_seed"]) * 2 + 4.0
    b_records = make_records("dqn", [0, 1, 2], 0.0)
    for r in b_records:
        r[primary] = float(r["train_seed"]) + 2.0
    atomic_write_json(tmp_path / "a.json", make_results("DQfD", "full", a_records))
    atomic_write_json(tmp_path / "b.json", make_results("DQN", "full", b_records))
    report = compare_files(tmp_path / "a.json", tmp_path / "b.json")
    assert report["train_seeds"] == [0, 1, 2] and report["mean"] == pytest.approx(3.0)
    lo, hi = report["ci"]
    assert 2.0 <= lo < 3.0 < hi <= 4.0  # resampled seeds' mean differences lie within [2, 4]
    assert report["probability_of_improvement"] == pytest.approx(1.0 - 1 / 18)  # one tie (4 vs 4) of 9 pairs
    text = format_comparison(report)
    assert "DQfD" in text and "+3.000" in text

    atomic_write_json(tmp_path / "c.json", make_results("DQN", "full", make_records("dqn", [0, 1], 0.0)))
    with pytest.raises(ResultsError, match=r"train seeds \[0, 1\], but .* has \[0, 1, 2\]"):
        compare_files(tmp_path / "a.json", tmp_path / "c.json")
