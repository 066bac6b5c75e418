"""Scoring metrics on tiny hand-computed inputs, and per-run aggregation of episode records."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest
from scipy import stats

from hrc_bench.cards import load_card
from hrc_bench.evaluation.scoring import (
    format_table,
    iqm,
    mean,
    normalized,
    paired_difference,
    performance_profile,
    probability_of_improvement,
    reference_difference,
    stratified_bootstrap_ci,
    summarize,
)

TASK = "HRC/LetterAssembly-v0"


# --- IQM -------------------------------------------------------------------------------------


def test_iqm_is_the_mean_of_the_middle_half() -> None:
    assert iqm(np.arange(1, 9)) == 4.5  # mean of 3, 4, 5, 6
    assert iqm(np.arange(1, 11)) == 5.5  # 2 cut from each end: mean of 3..8


def test_iqm_ignores_outliers_that_the_mean_follows() -> None:
    x = np.array([1, 2, 3, 4, 5, 6, 7, 100])
    assert iqm(x) == 4.5
    assert mean(x) == 16.0


def test_iqm_of_a_score_matrix_is_over_all_entries_and_stacks_reduce_the_last_two_axes() -> None:
    matrix = np.arange(1, 9).reshape(4, 2)
    assert iqm(matrix) == 4.5
    stack = np.stack([matrix, matrix + 10])
    np.testing.assert_array_equal(iqm(stack), [4.5, 14.5])
    np.testing.assert_array_equal(mean(stack), [4.5, 14.5])


# --- probability of improvement ---------------------------------------------------------------


def test_probability_of_improvement_when_every_run_is_better_or_worse() -> None:
    x, y = np.array([[5.0], [6.0]]), np.array([[1.0], [2.0], [3.0]])
    assert probability_of_improvement(x, y) == 1.0
    assert probability_of_improvement(y, x) == 0.0


def test_probability_of_improvement_of_identical_scores_is_one_half() -> None:
    x = np.array([[1.0, 4.0], [2.0, 4.0], [3.0, 4.0]])
    assert probability_of_improvement(x, x) == 0.5


def test_probability_of_improvement_on_a_hand_computed_mixed_case() -> None:
    # Task 0: pairs (3,1) 1, (3,3) 0.5, (3,5) 0, (4,1) 1, (4,3) 1, (4,5) 0 -> 3.5 / 6 = 7/12.
    # Task 1: every x beats every y -> 1. Mean over tasks: (7/12 + 1) / 2 = 19/24.
    x = np.array([[3.0, 10.0], [4.0, 11.0]])
    y = np.array([[1.0, 0.0], [3.0, 1.0], [5.0, 2.0]])
    assert probability_of_improvement(x, y) == pytest.approx(19 / 24)
    u = stats.mannwhitneyu(x[:, 0], y[:, 0]).statistic
    assert probability_of_improvement(x[:, 0], y[:, 0]) == pytest.approx(u / (2 * 3))


def test_probability_of_improvement_needs_the_same_tasks() -> None:
    with pytest.raises(ValueError, match="same tasks"):
        probability_of_improvement(np.zeros((2, 2)), np.zeros((2, 3)))


# --- stratified bootstrap ---------------------------------------------------------------------


def test_bootstrap_ci_contains_the_point_estimate() -> None:
    scores = np.array([[1.0], [2.0], [4.0], [5.0], [7.0], [8.0]])
    for statistic in (mean, iqm):
        lo, hi = stratified_bootstrap_ci(scores, statistic)
        assert lo <= statistic(scores) <= hi
        assert lo < hi


def test_bootstrap_ci_is_deterministic_for_a_seed() -> None:
    scores = np.random.default_rng(1).normal(size=(7, 3))

    def ci(seed: int) -> tuple[float, float]:
        return stratified_bootstrap_ci(scores, iqm, seed=seed, vectorized=True)

    assert ci(3) == ci(3)
    assert ci(3) != ci(4)


def test_bootstrap_ci_shrinks_with_more_runs() -> None:
    # The same spread of scores over 40 times as many runs: the CI narrows by about sqrt(40).
    few = np.array([[1.0], [2.0], [4.0], [5.0], [7.0], [8.0]])
    many = np.tile(few, (40, 1))
    width = [np.diff(stratified_bootstrap_ci(s, mean))[0] for s in (few, many)]
    assert width[1] < width[0] / 4


def test_bootstrap_ci_collapses_for_constant_input_and_a_single_run() -> None:
    lo, hi = stratified_bootstrap_ci(np.full((6, 2), 0.1), iqm)
    assert lo == hi == pytest.approx(0.1)
    assert stratified_bootstrap_ci(np.array([[3.0, 5.0]]), mean) == (4.0, 4.0)


def test_bootstrap_resamples_runs_within_each_task() -> None:
    # Task 0 scores 0 and task 1 scores 10 in every run: a stratified resample never moves a
    # score to the other task, so any statistic of task 1 alone stays 10.
    scores = np.column_stack([np.zeros(5), np.full(5, 10.0)])
    assert stratified_bootstrap_ci(scores, lambda s: float(np.mean(s[:, 1]))) == (10.0, 10.0)


def test_vectorized_bootstrap_gives_the_same_interval() -> None:
    scores = np.random.default_rng(2).normal(size=(6, 2))
    for statistic in (mean, iqm):
        loop = stratified_bootstrap_ci(scores, statistic, seed=5)
        vectorized = stratified_bootstrap_ci(scores, statistic, seed=5, vectorized=True)
        assert vectorized == pytest.approx(loop)


# --- normalization and profiles ---------------------------------------------------------------


def test_normalized_maps_the_random_anchor_to_zero_and_the_expert_to_one() -> None:
    assert normalized(-27.5, random=-27.5, expert=7.0) == 0.0
    assert normalized(7.0, random=-27.5, expert=7.0) == 1.0
    np.testing.assert_allclose(normalized(np.array([0.0, 5.0, 10.0]), 0.0, 10.0), [0.0, 0.5, 1.0])
    with pytest.raises(ValueError, match="differ"):
        normalized(1.0, 2.0, 2.0)


def test_performance_profile_is_the_fraction_of_runs_above_each_threshold() -> None:
    scores = np.array([[1.0], [2.0], [3.0], [4.0]])
    np.testing.assert_array_equal(performance_profile(scores, [0.0, 2.0, 4.0]), [1.0, 0.5, 0.0])


# --- summarize --------------------------------------------------------------------------------


def record(
    policy: str, train_seed: int | None, ret: float, success: bool = True, **extra: Any
) -> dict[str, Any]:
    """A minimal valid episode record of the LetterAssembly task."""
    return {
        "task": TASK,
        "task_version": 0,
        "protocol_revision": 1,
        "policy": policy,
        "train_seed": train_seed,
        "eval_seed": extra.pop("eval_seed", 1000),
        "human": extra.pop("human", "mistake-0.1"),
        "episode": 0,
        "return": ret,
        "length": 7,
        "success": success,
        **extra,
    }


def test_summarize_scores_each_run_by_its_mean_and_weighs_runs_equally() -> None:
    # Run 0: one episode of return 0 (mean 0). Run 1: three episodes of return 4 (mean 4).
    # Over runs the mean is 2; over episodes it would be 3.
    records = [record("dqfd", 0, 0.0, success=False, rejections=2)] + [
        record("dqfd", 1, 4.0, rejections=0) for _ in range(3)
    ]
    (s,) = summarize(records)
    assert (s.n_runs, s.n_episodes) == (2, 4)
    assert s.mean == 2.0 and s.iqm == 2.0
    assert s.mean_ci[0] >= 0.0 and s.mean_ci[1] <= 4.0
    assert s.success_rate == 0.5
    assert dict(s.secondary) == {"rejections": 1.0, "length": 7.0}
    assert s.normalized_iqm is None


def test_summarize_groups_by_policy_in_sorted_order() -> None:
    records = [record("dqn", 0, 1.0), record("dqn", 1, 3.0), record("dqfd", 0, 7.0), record("dqfd", 1, 7.0)]
    summaries = summarize(records)
    assert [(s.method, s.mean, s.mean_ci) for s in summaries] == [
        ("dqfd", 7.0, (7.0, 7.0)),
        ("dqn", 2.0, summaries[1].mean_ci),
    ]


def test_runs_of_different_policies_stay_apart_when_grouping_by_human() -> None:
    records = [record("dqfd", 0, 6.0), record("dqn", 0, 2.0)]
    (s,) = summarize(records, group_by=("human",))
    assert (s.n_runs, s.mean) == (2, 4.0)


def test_summarize_counts_each_eval_seed_of_an_untrained_policy_as_a_run() -> None:
    records = [record("random", None, r, eval_seed=e) for e, r in [(1000, 1.0), (1000, 3.0), (1001, 5.0)]]
    (s,) = summarize(records)
    assert s.n_runs == 2
    assert s.mean == 3.5  # runs score 2 and 5


def test_summarize_breaks_down_by_human_profile() -> None:
    records = [
        record("dqfd", 0, 6.0, human="impatient-2"),
        record("dqfd", 0, 2.0, human="mistake-0.1"),
        record("dqfd", 1, 4.0, human="mistake-0.1"),
    ]
    by_human = summarize(records, group_by=("policy", "human"))
    assert [(s.get("human"), s.n_runs, s.mean) for s in by_human] == [
        ("impatient-2", 1, 6.0),
        ("mistake-0.1", 2, 3.0),
    ]
    assert "impatient-2" in format_table(by_human)


def test_summarize_uses_the_cards_metrics_and_anchors() -> None:
    card = dataclasses.replace(load_card(TASK), normalization={"random": 0.0, "expert": 10.0})
    records = [record("dqfd", s, r, rejections=1, human_fetches=0) for s, r in [(0, 4.0), (1, 6.0)]]
    (s,) = summarize(records, card)
    assert s.primary_metric == card.primary_metric == "return"
    assert [m for m, _ in s.secondary] == [
        m for m in card.secondary_metrics if m in ("rejections", "human_fetches", "length")
    ]
    assert s.normalized_iqm == pytest.approx(0.5)
    assert s.normalized_iqm_ci == pytest.approx(tuple(v / 10 for v in s.iqm_ci))


def test_summarize_without_measured_anchors_has_no_normalized_score() -> None:
    card = dataclasses.replace(load_card(TASK), normalization={"random": "uniform-random", "expert": 7.0})
    (s,) = summarize([record("dqfd", 0, 4.0)], card)
    assert s.normalized_iqm is None and s.normalized_mean is None
    assert " - " in format_table([s])


def test_summarize_refuses_records_of_different_protocol_revisions() -> None:
    records = [record("dqfd", 0, 1.0), {**record("dqfd", 1, 1.0), "protocol_revision": 2}]
    with pytest.raises(ValueError, match="protocol_revision"):
        summarize(records)
    with pytest.raises(ValueError, match="no episode records"):
        summarize([])


def test_format_table_prints_two_decimals_with_cis() -> None:
    records = [record("dqfd", 0, 4.0), record("dqfd", 1, 6.0)]
    table = format_table(summarize(records))
    header, rule, row = table.splitlines()
    assert header.startswith(
        "| method | budget | runs | episodes | mean return [95% CI] | IQM return [95% CI]"
    )
    assert rule.startswith("|---|")
    assert row == "| dqfd | - | 2 | 2 | 5.00 [4.00, 6.00] | 5.00 [4.00, 6.00] | - | 1.00 | 7.00 |"
    plain = format_table(summarize(records), markdown=False)
    assert "|" not in plain and "5.00 [4.00, 6.00]" in plain


def test_reference_difference_is_the_difference_of_means_on_the_same_episodes() -> None:
    a = np.array([[1.0, 0.0, 1.0, 1.0], [1.0, 1.0, 0.0, 1.0]])
    b = np.array([0.0, 0.0, 1.0, 0.0])
    d = reference_difference(a, b, strata=["x", "y", "x", "y"])
    assert d["mean"] == pytest.approx(0.75 - 0.25) and d["n"] == 2 and d["episodes"] == 4
    assert d["with"] == [0.75, 0.75] and d["without"] == [0.25, 0.25] and d["relative"] == pytest.approx(2.0)
    lo, hi = d["ci"]
    assert lo <= d["mean"] <= hi
    assert reference_difference(a, b, seed=3) == reference_difference(a, b, seed=3)
    same = reference_difference(np.tile(b, (3, 1)), b)
    assert same["mean"] == 0.0 and same["ci"] == [0.0, 0.0]  # the same episodes on both sides


def test_reference_difference_covers_the_true_difference_at_its_level() -> None:
    """Simulated seeds and episodes (a shared episode effect, as common random numbers give): the
    95% interval holds the true difference in 90% to 99% of 200 fixed-seed datasets, where an
    interval over the seeds alone (the reference's own episode noise left out) holds it far less."""
    rng = np.random.default_rng(0)
    seeds, episodes, truth = 5, 120, 0.3
    two_level = seeds_only = 0
    for t in range(200):
        shared = rng.normal(0.0, 1.0, episodes)
        b = shared + rng.normal(0.0, 0.5, episodes)
        a = truth + rng.normal(0.0, 0.05, (seeds, 1)) + shared + rng.normal(0.0, 0.5, (seeds, episodes))
        lo, hi = reference_difference(a, b, strata=np.arange(episodes) % 4, n_resamples=1000, seed=t)["ci"]
        two_level += lo <= truth <= hi
        lo, hi = paired_difference(a.mean(axis=1), np.full(seeds, b.mean()), n_resamples=1000, seed=t)["ci"]
        seeds_only += lo <= truth <= hi
    assert 0.90 <= two_level / 200 <= 0.99
    assert seeds_only / 200 < 0.8


def test_reference_difference_refuses_shapes_that_do_not_pair() -> None:
    with pytest.raises(ValueError, match=r"a must have shape \(n_seeds, n_episodes\)"):
        reference_difference(np.ones((2, 3)), np.ones(4))
    with pytest.raises(ValueError, match="strata must give one label per episode"):
        reference_difference(np.ones((2, 3)), np.ones(3), strata=[0, 1])
