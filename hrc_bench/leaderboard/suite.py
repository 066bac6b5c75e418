"""The suite-wide score over tasks, probability of improvement, performance profiles, cross-partner tables.

Following rliable (Agarwal et al., 2021), the unit is a *run*: one train seed of a method (one
eval seed for untrained policies), scored by the mean of its task's primary metric over its
episodes and normalised with the task card's ``[normalization]`` anchors, ``(x - random) /
(expert - random)``. A suite *entry* is ``submission.suite`` of a results file if it has one,
else ``meta.method``; one entry on several tasks is one row, and each budget is its own row.
Tasks whose card has no anchors yet are left out of the suite score.

Runs per task differ (3 to 10), so the scores of an entry are a ragged ``{task: (n_runs_k,)}``
mapping rather than rliable's ``(n_runs, n_tasks)`` matrix; the stratified bootstrap here
resamples runs within each task independently. Everything is pure: the caller reads the files
and writes the output.
"""

from __future__ import annotations

import io
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from hrc_bench.cards import TABLE_ORDER
from hrc_bench.evaluation.scoring import (
    N_RESAMPLES,
    anchors,
    iqm,
    is_metric,
    mean,
    normalized,
    performance_profile,
    probability_of_improvement,
    render_table,
    run_key,
)
from hrc_bench.io import atomic_write_bytes

if TYPE_CHECKING:
    from hrc_bench.cards import TaskCard
    from hrc_bench.results.schema import Results

CONFIDENCE = 0.95
HUMAN_METRIC_WORDS = (
    "takeover", "wait", "safety", "violation", "effort", "intervention", "gesture", "rejection", "human",
)  # fmt: skip
"""A secondary metric whose name contains one of these (any case) is about human effort or safety."""

Scores = Mapping[str, np.ndarray]
"""One entry's normalised run scores: task id -> ``(n_runs_k,)``."""


# -- runs and entries --------------------------------------------------------------------------------


def entry_name(results: Results, card: TaskCard | None = None) -> str:
    """The suite entry of a results file: ``submission.suite`` if set, else the task card's
    ``[suite] entries`` name for its method (the reference baselines, random, expert), else
    ``meta.method``."""
    suite = (results.submission or {}).get("suite")
    if isinstance(suite, str) and suite:
        return suite
    method = results.meta["method"]
    return getattr(card, "suite_entries", {}).get(method, method)


def _policies(results: Results) -> list[str]:
    return sorted({r["policy"] for r in results.records})


def _label(name: str, policy: str, policies: Sequence[str]) -> str:
    # As on the task leaderboards: a file with several policies gives one row per policy.
    return name if len(policies) == 1 else f"{name} ({policy})"


def _runs(records: Sequence[Mapping[str, Any]], policy: str | None = None) -> list[list[Mapping[str, Any]]]:
    """The episodes of each run (see :func:`hrc_bench.evaluation.scoring.summarize`), in run-key order."""
    runs: dict[tuple[str, str, int], list[Mapping[str, Any]]] = {}
    for r in records:
        if policy is None or r["policy"] == policy:
            runs.setdefault(run_key(r), []).append(r)
    return [runs[k] for k in sorted(runs)]


def _run_means(runs: Sequence[Sequence[Mapping[str, Any]]], metric: str) -> np.ndarray:
    return np.array([np.mean([float(r[metric]) for r in rs]) for rs in runs], dtype=float)


def run_scores(results: Results, card: TaskCard, policy: str | None = None) -> np.ndarray:
    """Normalised score of each run of a results file, ``(n_runs,)``, in run-key order.

    ``policy`` picks one policy of a file that holds several (``None``: the file must hold one).
    Raises ``ValueError`` if the card has no normalization anchors.
    """
    span = anchors(card, results.task)
    if span is None:
        raise ValueError(
            f"{results.task} has no measured [normalization] anchors; its runs cannot be normalised"
        )
    policies = _policies(results)
    if policy is None and len(policies) > 1:
        raise ValueError(f"{results.path} holds policies {policies}; pass policy= to score one of them")
    primary = card.primary_metric
    for i, r in enumerate(results.records):
        if not is_metric(r.get(primary)):
            raise ValueError(f"{results.path}: records[{i}] has no numeric primary metric {primary!r}")
    return np.asarray(normalized(_run_means(_runs(results.records, policy), primary), *span), dtype=float)


def suite_tasks(cards: Mapping[str, TaskCard]) -> tuple[list[str], list[str]]:
    """(scored, left out): the task ids with normalization anchors, and those without, sorted."""
    scored = sorted(t for t, c in cards.items() if anchors(c, t) is not None)
    return scored, sorted(t for t in cards if t not in scored)


def suite_scores(
    files_by_task: Mapping[str, Sequence[Results]], cards: Mapping[str, TaskCard]
) -> dict[tuple[str, str], dict[str, np.ndarray]]:
    """Normalised run scores by (entry, budget), then task id, over the tasks with anchors.

    Raises ``ValueError`` when two files of one task give the same (entry, budget).
    """
    scored, _ = suite_tasks(cards)
    out: dict[tuple[str, str], dict[str, np.ndarray]] = {}
    source: dict[tuple[str, str, str], str] = {}
    for task in sorted(files_by_task):
        if task not in cards:
            raise ValueError(f"no task card given for {task!r}; pass cards[{task!r}] = load_card({task!r})")
        if task not in scored:
            continue
        for results in files_by_task[task]:
            policies = _policies(results)
            for policy in policies:
                key = (_label(entry_name(results, cards[task]), policy, policies), results.meta["budget"])
                if (*key, task) in source:
                    raise ValueError(
                        f"{results.path}: entry {key[0]!r} at budget {key[1]!r} on {task} is already given by "
                        f"{source[(*key, task)]}; set distinct submission.suite names"
                    )
                source[(*key, task)] = results.path.name
                out.setdefault(key, {})[task] = run_scores(results, cards[task], policy)
    return out


# -- the suite score ---------------------------------------------------------------------------------


def stratified_resamples(strata: Sequence[np.ndarray], n_resamples: int, seed: int = 0) -> np.ndarray:
    """Bootstrap resamples of ragged strata, pooled: shape ``(n_resamples, sum of n_k)``.

    Each resample draws ``n_k`` runs with replacement within each stratum ``k``, independently,
    so every stratum (task) keeps its number of runs. Deterministic for a ``seed``.
    """
    rng = np.random.default_rng(seed)
    parts = []
    for s in strata:
        s = np.asarray(s, dtype=float)
        parts.append(s[rng.integers(0, s.size, size=(n_resamples, s.size))])
    return np.concatenate(parts, axis=1)


def _percentile_ci(values: np.ndarray, confidence: float = CONFIDENCE) -> tuple[float, float]:
    alpha = 1.0 - confidence
    lo, hi = np.percentile(values, [100 * alpha / 2, 100 * (1 - alpha / 2)])
    return float(lo), float(hi)


@dataclass(frozen=True)
class SuiteRow:
    """One entry at one budget, scored over the tasks it covers."""

    entry: str
    budget: str
    tasks: tuple[str, ...]
    """Covered task ids (with anchors), sorted."""
    task_iqm: dict[str, float]
    """Normalised IQM over the runs of each covered task."""
    iqm: float
    """IQM of the pooled normalised run scores of all covered tasks (a task weighs by its runs)."""
    iqm_ci: tuple[float, float]
    mean: float
    mean_ci: tuple[float, float]
    n_runs: int
    complete: bool
    """Whether the entry covers every task that has anchors."""
    scores: dict[str, np.ndarray] = field(default_factory=dict, compare=False, repr=False)
    """The normalised run scores per task, for :func:`improvement_matrix` and :func:`profile`."""

    @property
    def label(self) -> str:
        """``"entry [budget]"``: the key of this row in :func:`improvement_matrix` and :func:`profile`."""
        return f"{self.entry} [{self.budget}]"


def suite_row(
    entry: str,
    budget: str,
    scores: Scores,
    all_tasks: Sequence[str],
    n_resamples: int = N_RESAMPLES,
    seed: int = 0,
) -> SuiteRow:
    """The :class:`SuiteRow` of one entry's normalised run scores; CIs by stratified bootstrap over tasks."""
    tasks = tuple(sorted(scores))
    if not tasks:
        raise ValueError(f"entry {entry!r} at budget {budget!r} has no scored task")
    strata = [np.asarray(scores[t], dtype=float) for t in tasks]
    pooled = np.concatenate(strata)
    # One set of resamples for both statistics; (n, N, 1) makes scoring's statistics reduce per resample.
    resampled = stratified_resamples(strata, n_resamples, seed)[:, :, None]
    return SuiteRow(
        entry=entry,
        budget=budget,
        tasks=tasks,
        task_iqm={t: float(iqm(s)) for t, s in zip(tasks, strata, strict=True)},
        iqm=float(iqm(pooled)),
        iqm_ci=_percentile_ci(iqm(resampled)),
        mean=float(mean(pooled)),
        mean_ci=_percentile_ci(mean(resampled)),
        n_runs=int(pooled.size),
        complete=set(all_tasks) <= set(tasks),
        scores={t: s for t, s in zip(tasks, strata, strict=True)},
    )


def suite_table(
    files_by_task: Mapping[str, Sequence[Results]],
    cards: Mapping[str, TaskCard],
    n_resamples: int = N_RESAMPLES,
    seed: int = 0,
) -> list[SuiteRow]:
    """One :class:`SuiteRow` per (entry, budget): complete rows first, then by suite IQM, highest first.

    ``files_by_task`` maps a task id (a variant id is its own task) to its results files,
    ``cards`` each task id to its card (``load_card(task_id)``); the suite's tasks are those of
    ``cards`` with anchors. Files are taken as valid (``build_leaderboard`` checks the protocol).
    Every row is bootstrapped with its own ``default_rng(seed)``, so it does not depend on the others.
    """
    scored, _ = suite_tasks(cards)
    rows = [
        suite_row(entry, budget, scores, scored, n_resamples, seed)
        for (entry, budget), scores in suite_scores(files_by_task, cards).items()
    ]
    return sorted(
        rows, key=lambda r: (TABLE_ORDER.get(r.budget, len(TABLE_ORDER)), not r.complete, -r.iqm, r.entry)
    )


def improvement_matrix(rows_scores: Mapping[str, Scores]) -> dict[tuple[str, str], float]:
    """P(A > B) for each ordered pair of entries that share a task, rliable's probability of improvement.

    The mean over the tasks both cover of ``P(x > y) + 0.5 P(x = y)`` for a random run of each.
    Pairs without a shared task, and an entry with itself, are absent.
    """
    out = {}
    for a, sa in rows_scores.items():
        for b, sb in rows_scores.items():
            shared = sorted(set(sa) & set(sb))
            if a != b and shared:
                out[a, b] = float(np.mean([probability_of_improvement(sa[t], sb[t]) for t in shared]))
    return out


def profile(
    scores_by_entry: Mapping[str, Scores], taus: Sequence[float] | np.ndarray
) -> dict[str, np.ndarray]:
    """Performance profile of each entry: fraction of runs with normalised score > tau, averaged over tasks.

    rliable's score distribution, for ragged tasks: each covered task weighs the same. Shape
    ``(len(taus),)`` per entry.
    """
    return {
        entry: np.mean([performance_profile(s, taus) for s in scores.values()], axis=0)
        for entry, scores in scores_by_entry.items()
    }


def write_profile_png(
    path: str | Path, profiles: Mapping[str, np.ndarray], taus: Sequence[float] | np.ndarray
) -> Path:
    """Plot :func:`profile` curves to a PNG, atomically; the bytes are the same for the same input."""
    try:
        from matplotlib.figure import Figure
    except ImportError:
        raise ImportError(
            "write_profile_png needs matplotlib, which hrc-bench's core does not install; "
            "run `pip install 'hrc-bench[baselines]'` (or `pip install matplotlib`)"
        ) from None
    fig = Figure(figsize=(6, 4), dpi=100)  # no pyplot: no global backend or figure state
    ax = fig.add_subplot()
    for entry, values in profiles.items():
        ax.plot(taus, values, label=entry, drawstyle="steps-post")
    ax.set_xlabel(r"normalised score $\tau$ (0 = random, 1 = expert)")
    ax.set_ylabel(r"fraction of runs with score > $\tau$")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    if profiles:  # beside the axes: a suite has many entries
        ax.legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.02, 1.0), frameon=False)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", bbox_inches="tight", metadata={"Software": None})
    return atomic_write_bytes(path, buffer.getvalue())


# -- tables ------------------------------------------------------------------------------------------


def _fmt(x: float | None) -> str:
    """2 decimals, as the task tables; "-" for none. Anchors have 6 decimals, so smaller is noise."""
    if x is None or not math.isfinite(x):
        return "-"
    return f"{round(x, 2) + 0.0:.2f}"  # + 0.0: no "-0.00"


def _fmt_ci(x: float, ci: tuple[float, float]) -> str:
    return f"{_fmt(x)} [{_fmt(ci[0])}, {_fmt(ci[1])}]"


def suite_header_rows(rows: Sequence[SuiteRow], tasks: Sequence[str]) -> tuple[list[str], list[list[str]]]:
    """Header and display cells of the suite table, one column per task id of ``tasks``."""
    header = ["entry", "budget", "tasks", "runs", "suite IQM [95% CI]", "suite mean [95% CI]", *tasks]
    cells = [
        [
            r.entry,
            r.budget,
            f"{len(r.tasks)}/{len(tasks)}",
            str(r.n_runs),
            _fmt_ci(r.iqm, r.iqm_ci),
            _fmt_ci(r.mean, r.mean_ci),
            *(_fmt(r.task_iqm.get(t)) for t in tasks),
        ]
        for r in rows
    ]
    return header, cells


def improvement_header_rows(
    matrix: Mapping[tuple[str, str], float], entries: Sequence[str]
) -> tuple[list[str], list[list[str]]]:
    """Header and cells of the P(row > column) table; "-" where two entries share no task."""
    cells = [[a, *(_fmt(matrix.get((a, b))) for b in entries)] for a in entries]
    return ["P(row > column)", *entries], cells


SMOKE_NOTE = (
    "> **Rows at the `smoke` budget check the pipeline end to end; their numbers are not results.** "
    "The published tables are in `leaderboards/` of the repository."
)


def generated_comment(source: str) -> str:
    """The first line of every generated table: what made it, from which files, and not to edit it."""
    return (
        f"<!-- Generated by `hrc-bench leaderboard build` from {source}/*.json. "
        "Do not edit by hand: add or fix a submission and rebuild. -->"
    )


def suite_markdown(
    rows: Sequence[SuiteRow],
    cards: Mapping[str, TaskCard],
    n_resamples: int = N_RESAMPLES,
    source: str = "leaderboards/submissions",
) -> str:
    """The suite page: how the score is made, which tasks it leaves out, and the suite table."""
    scored, left_out = suite_tasks(cards)
    lines = [
        generated_comment(source),
        "# Leaderboard: the suite",
        "",
        *([SMOKE_NOTE, ""] if any(r.budget == "smoke" for r in rows) else []),
        "- A run (one train seed; one eval seed for untrained policies) is scored by its mean primary metric "
        "and normalised with its task card's anchors: 0 = random policy, 1 = expert.",
        "- Suite IQM and mean are over the pooled normalised runs of every task an entry covers, with 95% "
        f"stratified-bootstrap CIs (runs resampled within each task, {n_resamples} resamples).",
        "- An entry is a submission's `suite` name, else its method; each budget is its own row. The headline "
        "`sitting` rows come first, then the `full` asymptote; within each, rows that cover every task "
        "first, then by suite IQM, highest first.",
        f"- Tasks: {', '.join(f'`{t}`' for t in scored) or 'none'}."
        + (
            f" Left out until their card's [normalization] anchors are measured: "
            f"{', '.join(f'`{t}`' for t in left_out)}."
            if left_out
            else ""
        ),
        "",
        render_table(*suite_header_rows(rows, scored)),
    ]
    return "\n".join(lines) + "\n"


def human_metrics(card: TaskCard) -> list[str]:
    """The card's secondary metrics about human effort or safety (see :data:`HUMAN_METRIC_WORDS`)."""
    return [m for m in card.secondary_metrics if any(w in m.lower() for w in HUMAN_METRIC_WORDS)]


def training_humans(results: Results, card: TaskCard) -> str:
    """Who a method trained with, as its file states; "not recorded" if it does not, "-" if untrained.

    Read from ``training.trained_with`` (a driver's own words, e.g. "no one (TD3 alone)"), else
    ``meta.hyperparameters`` ``human`` or ``train_humans``, else from the ``helper`` of each run in
    ``training.runs`` ("none" if all are null).
    """
    stated = (results.training or {}).get("trained_with")
    if isinstance(stated, str) and stated:
        return stated
    hp = results.meta.get("hyperparameters", {})
    if isinstance(hp.get("train_humans"), list):
        return ", ".join(map(str, hp["train_humans"]))
    if isinstance(hp.get("human"), str):
        return hp["human"]
    runs = (results.training or {}).get("runs")
    runs = [r for r in runs.values() if isinstance(r, dict)] if isinstance(runs, dict) else []
    if any("helper" in r for r in runs):  # null: that run trained without a helper
        named = list(dict.fromkeys(r["helper"] for r in runs if isinstance(r.get("helper"), str)))
        return ", ".join(named) or "none"
    if all(r["train_seed"] is None for r in results.records):
        return "-"
    return "not recorded"


def cross_partner(files: Sequence[Results], card: TaskCard) -> tuple[list[str], list[list[str]]]:
    """Header and cells of a task's cross-partner table: each method's score with each evaluation human.

    One row per (method, budget); a column per evaluation human (card order, then any other in
    the records) holds the mean over runs of the run's mean primary metric with that human;
    "worst case" is the lowest of them and its human (higher is better). Then who it trained
    with, its success rate and the human effort / safety metrics, means over runs. Rows are
    sorted by worst case, highest first.
    """
    if not files:
        return [], []
    task = files[0].task
    humans = list(card.evaluation_humans(task))
    humans += sorted({r["human"] for f in files for r in f.records} - set(humans))
    metrics = [
        m for m in human_metrics(card) if any(all(is_metric(r.get(m)) for r in f.records) for f in files)
    ]
    primary = card.primary_metric
    rows: list[tuple[float, list[str]]] = []
    seen: dict[tuple[str, str], str] = {}
    for results in files:
        policies = _policies(results)
        for policy in policies:
            method = _label(results.meta["method"], policy, policies)
            budget = results.meta["budget"]
            if (method, budget) in seen:
                raise ValueError(
                    f"{results.path}: method {method!r} at budget {budget!r} is already given by "
                    f"{seen[method, budget]}; the table has one row per (method, budget)"
                )
            seen[method, budget] = results.path.name
            records = [r for r in results.records if r["policy"] == policy]
            by_human: dict[str, float] = {}
            for h in humans:
                runs = _runs([r for r in records if r["human"] == h])
                if runs:
                    by_human[h] = float(np.mean(_run_means(runs, primary)))
            worst = min(by_human, key=by_human.__getitem__)  # the first in column order on a tie
            runs = _runs(records)

            def over_runs(metric: str, runs: list[list[Mapping[str, Any]]] = runs) -> str:
                if not all(is_metric(r.get(metric)) for rs in runs for r in rs):
                    return "-"
                return _fmt(float(np.mean(_run_means(runs, metric))))

            cells = [
                method,
                budget,
                *(_fmt(by_human.get(h)) for h in humans),
                f"{_fmt(by_human[worst])} ({worst})",
                training_humans(results, card),
                over_runs("success"),
                *map(over_runs, metrics),
            ]
            rows.append((by_human[worst], cells))
    rows.sort(key=lambda x: (-x[0], x[1][0], x[1][1]))
    header = ["method", "budget", *humans, "worst case", "trained with", "success", *metrics]
    return header, [cells for _, cells in rows]
