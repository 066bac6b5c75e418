"""The suite score, probability of improvement, performance profiles and cross-partner tables."""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from hrc_bench.cards import load_card
from hrc_bench.evaluation.scoring import summarize
from hrc_bench.leaderboard import suite
from hrc_bench.results.schema import Results, load_results

SUBMISSIONS = Path(__file__).resolve().parent.parent / "leaderboards" / "submissions"


def card(
    task: str = "HRC/A-v0",
    random: Any = 0.0,
    expert: Any = 1.0,
    humans: tuple[str, ...] = ("h",),
    secondary: tuple[str, ...] = (),
) -> Any:
    """The attributes of a TaskCard that the suite reads."""
    table = {"random": random, "expert": expert}
    return SimpleNamespace(
        id=task,
        primary_metric="score",
        normalization=table,
        normalization_for=lambda task_id=None: table,
        secondary_metrics=secondary,
        evaluation_humans=lambda task_id=None: humans,
        humans_for=lambda task_id: (("trainer-1", "trainer-2"), humans),
    )


def results(
    method: str,
    task: str,
    runs: list[float] | dict[str, list[float]],
    budget: str = "full",
    suite_name: str | None = None,
    trained: bool = True,
    policy: str = "p",
    **metrics: float,
) -> Results:
    """A results file whose run i scores ``runs[i]`` (a mean of two episodes at ±1), or per human."""
    per_human = runs if isinstance(runs, dict) else {"h": runs}
    records = []
    for human, values in per_human.items():
        for seed, value in enumerate(values):
            for k, offset in enumerate((-1.0, 1.0)):
                records.append(
                    {"task": task, "policy": policy, "train_seed": seed if trained else None,
                     "eval_seed": 100 + (0 if trained else seed), "human": human, "episode": k,
                     "score": value + offset, "success": value > 0, **metrics}
                )  # fmt: skip
    meta = {"method": method, "task": task, "budget": budget, "hyperparameters": {}}
    submission = {"name": method} if suite_name is None else {"name": method, "suite": suite_name}
    return Results(Path(f"{method}.json"), meta, tuple(records), submission)


def test_run_scores_are_normalised_with_the_card_anchors() -> None:
    scores = suite.run_scores(results("m", "HRC/A-v0", [2.0, 7.0, 12.0]), card(random=2.0, expert=12.0))
    np.testing.assert_allclose(scores, [0.0, 0.5, 1.0])
    with pytest.raises(ValueError, match="no measured"):
        suite.run_scores(results("m", "HRC/A-v0", [1.0]), card(random="uniform-random"))


def test_suite_iqm_pools_ragged_tasks() -> None:
    # 3 runs on A, 5 on B; pooled 0..7, so IQM = mean of the middle 4 = 3.5, mean = 3.5.
    files = {
        "HRC/A-v0": [results("m", "HRC/A-v0", [0, 1, 2])],
        "HRC/B-v0": [results("m", "HRC/B-v0", [3, 4, 5, 6, 7])],
    }
    cards = {"HRC/A-v0": card("HRC/A-v0"), "HRC/B-v0": card("HRC/B-v0")}
    (row,) = suite.suite_table(files, cards, n_resamples=500)
    assert (row.entry, row.budget, row.tasks, row.n_runs, row.complete) == (
        "m",
        "full",
        ("HRC/A-v0", "HRC/B-v0"),
        8,
        True,
    )
    assert row.iqm == pytest.approx(3.5) and row.mean == pytest.approx(3.5)
    assert row.task_iqm == pytest.approx({"HRC/A-v0": 1.0, "HRC/B-v0": 5.0})
    assert row.iqm_ci[0] <= row.iqm <= row.iqm_ci[1] and row.iqm_ci[0] < row.iqm_ci[1]
    assert row.mean_ci[0] <= row.mean <= row.mean_ci[1]
    again = suite.suite_table(files, cards, n_resamples=500)[0]
    assert (again.iqm_ci, again.mean_ci) == (row.iqm_ci, row.mean_ci)
    strata = [np.arange(3.0), np.arange(5.0)]
    assert not np.array_equal(
        suite.stratified_resamples(strata, 50, 0), suite.stratified_resamples(strata, 50, 1)
    )


def test_bootstrap_resamples_stay_within_tasks() -> None:
    resampled = suite.stratified_resamples(
        [np.array([10.0, 11.0, 12.0]), np.array([20.0, 21.0])], 300, seed=0
    )
    assert resampled.shape == (300, 5)
    assert set(np.unique(resampled[:, :3])) <= {10.0, 11.0, 12.0}
    assert set(np.unique(resampled[:, 3:])) <= {20.0, 21.0}
    # Tasks whose runs agree give every resample the same pool, so the CI is a point, though
    # resampling the pool without strata would vary: IQM of 0,0,0,0,0,1,1,1 is 0.25.
    row = suite.suite_row("m", "full", {"a": np.ones(3), "b": np.zeros(5)}, ["a", "b"], n_resamples=300)
    assert row.iqm == pytest.approx(0.25) and row.iqm_ci == (pytest.approx(0.25), pytest.approx(0.25))
    row = suite.suite_row("m", "full", {"a": np.full(3, 0.4), "b": np.full(4, 0.4)}, ["a", "b"])
    assert row.iqm_ci == pytest.approx((0.4, 0.4)) and row.mean_ci == pytest.approx((0.4, 0.4))


def test_entries_budgets_coverage_and_order() -> None:
    cards = {
        "HRC/A-v0": card("HRC/A-v0"),
        "HRC/B-v0": card("HRC/B-v0"),
        "HRC/C-v0": card("HRC/C-v0", random="tbd"),
    }
    files = {
        # One suite entry under two method names; the same method at another budget is another row.
        "HRC/A-v0": [results("x-a", "HRC/A-v0", [0.5, 0.5, 0.5], suite_name="X"),
                     results("x-a", "HRC/A-v0", [0.1, 0.1, 0.1], budget="smoke", suite_name="X"),
                     results("best", "HRC/A-v0", [0.9, 0.9, 0.9])],
        "HRC/B-v0": [results("x-b", "HRC/B-v0", [0.5, 0.5, 0.5], suite_name="X")],
        "HRC/C-v0": [results("x-c", "HRC/C-v0", [9.0, 9.0, 9.0], suite_name="X")],  # no anchors: left out
    }  # fmt: skip
    rows = suite.suite_table(files, cards, n_resamples=100)
    assert [(r.entry, r.budget, r.complete) for r in rows] == [
        ("X", "full", True), ("best", "full", False), ("X", "smoke", False),
    ]  # fmt: skip
    assert rows[0].tasks == ("HRC/A-v0", "HRC/B-v0") and rows[0].n_runs == 6
    header, cells = suite.suite_header_rows(rows, ["HRC/A-v0", "HRC/B-v0"])
    assert header[:3] == ["entry", "budget", "tasks"] and header[-2:] == ["HRC/A-v0", "HRC/B-v0"]
    assert cells[1][2] == "1/2" and cells[1][-2:] == ["0.90", "-"]
    assert cells[0][4] == "0.50 [0.50, 0.50]"
    markdown = suite.suite_markdown(rows, cards)
    assert "Left out until their card's [normalization] anchors are measured: `HRC/C-v0`" in markdown
    assert "| X | full | 2/2 |" in markdown


def test_the_same_entry_twice_on_a_task_is_an_error() -> None:
    files = {
        "HRC/A-v0": [
            results("a", "HRC/A-v0", [1.0], suite_name="X"),
            results("b", "HRC/A-v0", [1.0], suite_name="X"),
        ]
    }
    with pytest.raises(ValueError, match=r"already given by a\.json"):
        suite.suite_table(files, {"HRC/A-v0": card()})


def test_probability_of_improvement() -> None:
    m = suite.improvement_matrix({"a": {"t": np.array([1.0, 2.0, 3.0])}, "b": {"t": np.zeros(3)}})
    assert m == {("a", "b"): 1.0, ("b", "a"): 0.0}
    assert suite.improvement_matrix({"a": {"t": np.ones(3)}, "b": {"t": np.ones(4)}})["a", "b"] == 0.5
    # a > b: 1 beats 0; 2 beats 0 and ties 2, 2; 3 beats all: (1 + 2 + 3) / 9.
    m = suite.improvement_matrix(
        {"a": {"t": np.array([1.0, 2.0, 3.0])}, "b": {"t": np.array([2.0, 2.0, 0.0])}}
    )
    assert m["a", "b"] == pytest.approx(2 / 3) and m["a", "b"] + m["b", "a"] == pytest.approx(1.0)
    # Only shared tasks count; no shared task, no entry.
    m = suite.improvement_matrix(
        {"a": {"t1": np.zeros(2), "t2": np.ones(3)}, "b": {"t2": np.zeros(5)}, "c": {"t3": np.ones(2)}}
    )
    assert m["a", "b"] == 1.0 and ("a", "c") not in m and ("c", "b") not in m
    header, cells = suite.improvement_header_rows(m, ["a", "b", "c"])
    assert header == ["P(row > column)", "a", "b", "c"] and cells[0] == ["a", "-", "1.00", "-"]


def test_performance_profile() -> None:
    profiles = suite.profile(
        {"m": {"t1": np.array([0.0, 0.5, 1.0]), "t2": np.array([0.2, 0.4])}}, [-1.0, 0.3, 2.0]
    )
    # At 0.3: 2 of 3 runs of t1, 1 of 2 of t2, averaged over the tasks.
    np.testing.assert_allclose(profiles["m"], [1.0, (2 / 3 + 1 / 2) / 2, 0.0])


def test_profile_png_is_deterministic(tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    taus = np.linspace(0, 1, 11)
    profiles = suite.profile({"m": {"t": np.array([0.2, 0.8])}, "n": {"t": np.array([0.5])}}, taus)
    first = suite.write_profile_png(tmp_path / "a.png", profiles, taus).read_bytes()
    assert (
        first.startswith(b"\x89PNG")
        and suite.write_profile_png(tmp_path / "b.png", profiles, taus).read_bytes() == first
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.png", "b.png"]  # no temporary file left


def test_cross_partner_worst_case_and_human_metrics() -> None:
    c = card(humans=("calm", "hasty", "slow"), secondary=("waiting_time", "dtw_score", "Takeovers", "length"))
    good = results(
        "good",
        "HRC/A-v0",
        {"calm": [0.9, 0.7], "hasty": [0.7, 0.5], "slow": [0.8, 0.8]},
        waiting_time=2.0,
        Takeovers=1.0,
    )
    bad = results(
        "bad",
        "HRC/A-v0",
        {"calm": [0.5, 0.5], "hasty": [0.75, 0.75], "slow": [1.0, 0.0]},
        trained=False,
        waiting_time=4.0,
        Takeovers=0.0,
    )
    header, rows = suite.cross_partner([bad, good], c)
    assert header == [
        "method",
        "budget",
        "calm",
        "hasty",
        "slow",
        "worst case",
        "trained with",
        "success",
        "waiting_time",
        "Takeovers",
    ]
    assert rows[0] == [
        "good",
        "full",
        "0.80",
        "0.60",
        "0.80",
        "0.60 (hasty)",
        "not recorded",
        "1.00",
        "2.00",
        "1.00",
    ]
    # Untrained: one run per eval seed; slow = (1 + 0) / 2 = 0.5 ties calm, the first column wins.
    assert rows[1][:7] == ["bad", "full", "0.50", "0.75", "0.50", "0.50 (calm)", "-"]
    assert rows[1][7] == "0.83"  # success: the run at eval seed 101 fails with slow


def test_training_humans_read_from_the_file() -> None:
    r = results("m", "HRC/A-v0", [1.0])
    r.meta["hyperparameters"]["human"] = "oracle"
    assert suite.training_humans(r, card()) == "oracle"
    r = Results(
        r.path,
        {**r.meta, "hyperparameters": {}},
        r.records,
        training={"runs": {"0": {"helper": "casual"}, "1": {"helper": None}}},
    )
    assert suite.training_humans(r, card()) == "casual"
    stated = Results(r.path, r.meta, r.records, training={"trained_with": "no one (TD3 alone)"})
    assert suite.training_humans(stated, card()) == "no one (TD3 alone)"  # the driver's own words first


def test_real_submissions() -> None:
    files: dict[str, list[Results]] = {}
    for path in sorted(SUBMISSIONS.glob("*.json")):
        r = load_results(path)
        files.setdefault(r.task, []).append(r)
    cards = {task: load_card(task) for task in files}  # a variant id loads its parent's card
    rows = suite.suite_table(files, cards)  # no time limit: wall times flake on a shared machine
    assert rows and all(math.isfinite(v) for r in rows for v in (r.iqm, *r.iqm_ci, r.mean, *r.mean_ci))
    assert all(r.iqm_ci[0] <= r.iqm + 1e-12 and r.iqm <= r.iqm_ci[1] + 1e-12 for r in rows)
    # A task's normalised IQM is the leaderboard's normalised IQM of that file.
    dqfd = next(
        r
        for r in rows
        if r.entry == cards["HRC/LetterAssembly-v0"].suite_entries["DQfD"] and r.budget == "full"
    )
    # The card's [suite] entries gather the reference baselines of every task that has one
    # (TeleopAssist's pick-and-place has only its references: its TQC + HER is not trained here).
    baselines = {
        t
        for t, fs in files.items()
        if any(
            cards[t].suite_entries.get(f.meta["method"]) == dqfd.entry and f.meta["budget"] == "full"
            for f in fs
        )
    }
    assert set(dqfd.tasks) == baselines and len(baselines) >= 4
    assert dqfd.complete == (baselines == set(files))
    task = "HRC/LetterAssembly-v0"
    (summary,) = summarize(
        next(f for f in files[task] if f.meta["method"] == "DQfD" and f.meta["budget"] == "full").records,
        cards[task],
    )
    assert dqfd.task_iqm[task] == pytest.approx(summary.normalized_iqm)
    for task, task_files in files.items():
        header, cells = suite.cross_partner(task_files, cards[task])
        humans = list(cards[task].evaluation_humans(task))
        assert header[2 : 2 + len(humans)] == humans and len(cells) == len(task_files)
