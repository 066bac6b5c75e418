"""Scores from episode records: IQM, stratified-bootstrap CIs, normalization, improvement probability.

The metric functions are small and pure, over arrays of a stated shape, following rliable
(Agarwal et al., 2021, "Deep RL at the Edge of the Statistical Precipice"): a score matrix has
shape ``(n_runs, n_tasks)``, one row per independent run (a train seed), one column per task.

:func:`summarize` turns per-episode records into one :class:`Summary` per policy (or per policy
and human profile). The unit of aggregation is a *run*: one train seed of one policy, scored
as the mean of the task's primary metric over that run's episodes. Episodes of one run are not
independent samples of the method, runs are, so every CI resamples runs.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy import stats

if TYPE_CHECKING:
    from hrc_bench.cards import TaskCard

REQUIRED_KEYS: tuple[str, ...] = (
    "task",
    "task_version",
    "protocol_revision",
    "policy",
    "train_seed",
    "eval_seed",
    "human",
    "episode",
    "return",
    "length",
    "success",
)
"""Keys every episode record has; any other key is a task metric."""

N_RESAMPLES = 2000
"""Bootstrap resamples of every confidence interval the project reports (tables, comparisons, suite)."""

Statistic = Callable[[np.ndarray], Any]
"""A function of a ``(n_runs, n_tasks)`` score matrix to a float, e.g. :func:`iqm` or :func:`mean`."""


def _runs_last(x: np.ndarray) -> np.ndarray:
    # (..., n_runs, n_tasks) -> (..., n_runs * n_tasks); a 1-D or 2-D array -> flat
    x = np.asarray(x, dtype=float)
    return x.ravel() if x.ndim <= 2 else x.reshape(*x.shape[:-2], -1)


def iqm(x: np.ndarray) -> Any:
    """Interquartile mean (``scipy.stats.trim_mean(x, 0.25)``) of a 1-D array or a score matrix.

    A 1-D or ``(n_runs, n_tasks)`` array gives a float over all its entries; a stack of
    shape ``(..., n_runs, n_tasks)`` gives one value per leading index (the last two axes are
    reduced), which is how :func:`stratified_bootstrap_ci` uses it with ``vectorized=True``.
    """
    value = stats.trim_mean(_runs_last(x), 0.25, axis=-1)
    return float(value) if np.ndim(value) == 0 else value


def mean(x: np.ndarray) -> Any:
    """Mean over all runs and tasks; reduces the last two axes like :func:`iqm`."""
    value = np.mean(_runs_last(x), axis=-1)
    return float(value) if np.ndim(value) == 0 else value


def normalized(x: float | np.ndarray, random: float, expert: float) -> float | np.ndarray:
    """``(x - random) / (expert - random)``: 0 is the random policy's score, 1 the expert's."""
    if expert == random:
        raise ValueError(f"normalization anchors must differ, got random = expert = {random}")
    return (x - random) / (expert - random)


def _as_matrix(scores: np.ndarray) -> np.ndarray:
    scores = np.asarray(scores, dtype=float)
    if scores.ndim == 1:  # one task
        scores = scores[:, None]
    if scores.ndim != 2 or scores.shape[0] == 0:
        raise ValueError(f"scores must have shape (n_runs, n_tasks) with n_runs >= 1, got {scores.shape}")
    return scores


def stratified_bootstrap_ci(
    scores: np.ndarray,
    statistic: Statistic,
    n_resamples: int = N_RESAMPLES,
    confidence: float = 0.95,
    seed: int = 0,
    *,
    vectorized: bool = False,
) -> tuple[float, float]:
    """Percentile CI of ``statistic(scores)`` by rliable's stratified bootstrap.

    Each resample draws ``n_runs`` runs with replacement independently within each task
    (column), so every task keeps its number of runs. ``scores`` has shape
    ``(n_runs, n_tasks)`` (a 1-D array is one task). Deterministic for a ``seed``; with one
    run the interval collapses to the point estimate. With ``vectorized`` the statistic is
    called once on all resamples, shape ``(n_resamples, n_runs, n_tasks)``, and returns
    ``(n_resamples,)`` values (as :func:`iqm` and :func:`mean` do); the result is the same.
    """
    scores = _as_matrix(scores)
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    n_runs, n_tasks = scores.shape
    if n_runs == 1:
        point = float(statistic(scores))
        return point, point
    rng = np.random.default_rng(seed)
    rows = rng.integers(0, n_runs, size=(n_resamples, n_runs, n_tasks))
    resampled = np.take_along_axis(scores[None, :, :], rows, axis=1)
    if vectorized:
        values = np.asarray(statistic(resampled), dtype=float)
        if values.shape != (n_resamples,):
            raise ValueError(f"a vectorized statistic must return shape ({n_resamples},), got {values.shape}")
    else:
        values = np.array([statistic(r) for r in resampled], dtype=float)
    alpha = 1.0 - confidence
    lo, hi = np.percentile(values, [100 * alpha / 2, 100 * (1 - alpha / 2)])
    return float(lo), float(hi)


def paired_difference(
    a: Sequence[float] | np.ndarray,
    b: Sequence[float] | np.ndarray,
    n_resamples: int = N_RESAMPLES,
    seed: int = 0,
) -> dict[str, Any]:
    """Mean of the paired differences ``a - b`` (one pair per run), its 95% bootstrap CI, and relative change.

    ``relative`` is ``(mean(a) - mean(b)) / mean(b)`` (``None`` when ``mean(b)`` is 0), as the
    study reports "+30% efficacy". Pairs are resampled together (a paired bootstrap).
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.shape != b.shape or a.ndim != 1 or a.size == 0:
        raise ValueError(
            f"a and b must be 1-D arrays of the same, non-zero length, got {a.shape} and {b.shape}"
        )
    diff = a - b
    lo, hi = stratified_bootstrap_ci(diff, mean, n_resamples=n_resamples, seed=seed, vectorized=True)
    base = float(b.mean())
    return {
        "n": int(a.size),
        "mean": float(diff.mean()),
        "ci": [lo, hi],
        "relative": None if base == 0 else float(diff.mean() / base),
        "with": a.tolist(),
        "without": b.tolist(),
    }


def reference_difference(
    a: np.ndarray,
    b: Sequence[float] | np.ndarray,
    strata: Sequence[Any] | None = None,
    n_resamples: int = N_RESAMPLES,
    seed: int = 0,
) -> dict[str, Any]:
    """A trained policy's mean minus an untrained reference's on the same episodes, with its 95% CI.

    ``a`` has shape ``(n_seeds, n_episodes)``: each train seed's score on each episode; ``b`` has
    shape ``(n_episodes,)``: the reference (which has no train seed) on the same episodes, column
    for column (the same reset seeds: common random numbers). The difference is
    ``mean(a) - mean(b)``. Each resample draws the train seeds with replacement and, independently,
    the episodes with replacement within each stratum (``strata``: one label per episode, e.g. its
    human profile; default one stratum), the same episodes for ``a`` and ``b`` (a two-level paired
    bootstrap: both the seeds' spread and the episodes' count in the interval). ``with`` is each
    seed's mean, ``without`` the reference's mean once per seed, as :func:`paired_difference` gives.
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.ndim != 2 or b.ndim != 1 or a.shape[0] == 0 or a.shape[1] == 0 or a.shape[1] != b.size:
        raise ValueError(
            f"a must have shape (n_seeds, n_episodes) and b (n_episodes,), both non-empty, "
            f"got {a.shape} and {b.shape}"
        )
    given = np.zeros(b.size, dtype=int) if strata is None else np.asarray(strata)
    if given.shape != b.shape:
        raise ValueError(f"strata must give one label per episode ({b.size}), got {given.shape}")
    labels = np.unique(given, return_inverse=True)[1]
    n_seeds, n_episodes = a.shape
    rng = np.random.default_rng(seed)
    episodes = np.empty((n_resamples, n_episodes), dtype=int)
    for label in np.unique(labels):
        where = np.flatnonzero(labels == label)
        episodes[:, where] = rng.choice(where, size=(n_resamples, where.size))
    seeds = rng.integers(0, n_seeds, size=(n_resamples, n_seeds))
    values = np.empty(n_resamples)
    for start in range(0, n_resamples, 250):  # a block at a time: seeds x block x episodes stays small
        block = slice(start, start + 250)
        per_seed = a[:, episodes[block]].mean(axis=-1)  # (n_seeds, block)
        drawn = np.take_along_axis(per_seed, seeds[block].T, axis=0).mean(axis=0)
        values[block] = drawn - b[episodes[block]].mean(axis=-1)
    lo, hi = np.percentile(values, [2.5, 97.5])
    base = float(b.mean())
    diff = float(a.mean() - base)
    return {
        "n": int(n_seeds),
        "episodes": int(n_episodes),
        "mean": diff,
        "ci": [float(lo), float(hi)],
        "relative": None if base == 0 else diff / base,
        "with": a.mean(axis=1).tolist(),
        "without": [base] * n_seeds,
    }


def probability_of_improvement(x: np.ndarray, y: np.ndarray) -> float:
    """rliable's P(X > Y): mean over tasks of ``P(x > y) + 0.5 P(x = y)`` for a random run of each.

    ``x`` has shape ``(n_runs_x, n_tasks)``, ``y`` ``(n_runs_y, n_tasks)`` (1-D: one task). Per
    task this is the Mann-Whitney U statistic of x over y divided by ``n_runs_x * n_runs_y``.
    """
    x, y = _as_matrix(x), _as_matrix(y)
    if x.shape[1] != y.shape[1]:
        raise ValueError(f"x and y must score the same tasks, got {x.shape[1]} and {y.shape[1]} columns")
    greater = (x[:, None, :] > y[None, :, :]).mean(axis=(0, 1))
    equal = (x[:, None, :] == y[None, :, :]).mean(axis=(0, 1))
    return float(np.mean(greater + 0.5 * equal))


def performance_profile(scores: np.ndarray, taus: Sequence[float] | np.ndarray) -> np.ndarray:
    """Fraction of runs with score > tau, for each tau, averaged over tasks; shape ``(len(taus),)``."""
    scores = _as_matrix(scores)
    taus = np.asarray(taus, dtype=float)
    return (scores[None, :, :] > taus[:, None, None]).mean(axis=(1, 2))


@dataclass(frozen=True)
class Summary:
    """The scores of one group of episode records (a policy, or a policy and a human profile).

    Run-level statistics (mean, IQM, their CIs) are over per-run scores; ``success_rate`` and
    ``secondary`` are means over runs of per-run means, so every run weighs the same.
    """

    task: str
    group: tuple[tuple[str, Any], ...]
    """The ``group_by`` keys and their values, e.g. ``(("policy", "dqfd"), ("human", "oracle"))``."""
    method: str
    """Display name; the policy id unless the caller replaces it (e.g. with ``meta.method``)."""
    primary_metric: str
    protocol_revision: int
    n_runs: int
    """Train seeds, or eval seeds for policies that are not trained."""
    n_episodes: int
    mean: float
    mean_ci: tuple[float, float]
    iqm: float
    iqm_ci: tuple[float, float]
    success_rate: float
    secondary: tuple[tuple[str, float], ...]
    """Mean of each secondary metric that every record of the group has, in card order."""
    normalized_mean: float | None = None
    normalized_iqm: float | None = None
    normalized_iqm_ci: tuple[float, float] | None = None
    budget: str = ""
    source: str = ""
    """The results file the records came from, if any."""

    def get(self, key: str) -> Any:
        """The value of a ``group_by`` key (``"policy"``, ``"human"``, ...), or None."""
        return dict(self.group).get(key)


def anchors(card: TaskCard | None, task: str | None = None) -> tuple[float, float] | None:
    """The card's ``(random, expert)`` normalization scores, or None until both are measured numbers.

    ``task`` names the card's task or one of its variants (a variant may have anchors of its own).
    """
    if card is None:
        return None
    table = card.normalization_for(task)
    values: list[Any] = [table.get(k) for k in ("random", "expert")]
    random, expert = values
    # Until measured, an anchor names the policy that will measure it (e.g. "uniform-random").
    if not all(
        isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in (random, expert)
    ):
        return None
    return None if random == expert else (float(random), float(expert))


def is_metric(value: Any) -> bool:
    """Whether a record's value is a finite number: a bool is an int, so success-like metrics average
    to rates; numpy scalars count too."""
    return isinstance(value, numbers.Real | np.bool_) and math.isfinite(value)


def _secondary_names(records: Sequence[Mapping[str, Any]], card: TaskCard | None, primary: str) -> list[str]:
    if card is not None:
        names = list(card.secondary_metrics)
    else:  # the task metrics of the records, then length
        names = [k for k in records[0] if k not in REQUIRED_KEYS] + ["length"]
    return [n for n in names if n not in ("success", primary) and all(is_metric(r.get(n)) for r in records)]


def run_key(record: Mapping[str, Any]) -> tuple[str, str, int]:
    """The run a record belongs to: its policy and train seed; an untrained policy has no train
    seed, so each eval seed is an independent run of it."""
    if record["train_seed"] is None:
        return (record["policy"], "eval_seed", record["eval_seed"])
    return (record["policy"], "train_seed", record["train_seed"])


def _summarize_group(
    records: list[Mapping[str, Any]],
    group: tuple[tuple[str, Any], ...],
    card: TaskCard | None,
    n_resamples: int,
    seed: int,
) -> Summary:
    primary = card.primary_metric if card is not None else "return"
    for i, r in enumerate(records):
        if not is_metric(r.get(primary)):
            raise ValueError(f"record {i} of group {dict(group)} has no numeric primary metric {primary!r}")
    runs: dict[tuple[str, str, int], list[Mapping[str, Any]]] = {}
    for r in records:
        runs.setdefault(run_key(r), []).append(r)
    run_records = [runs[k] for k in sorted(runs)]

    def per_run(metric: str) -> np.ndarray:
        return np.array([np.mean([float(r[metric]) for r in rs]) for rs in run_records])

    scores = per_run(primary)
    iqm_value = iqm(scores)
    iqm_ci = stratified_bootstrap_ci(scores, iqm, n_resamples, seed=seed, vectorized=True)
    summary = Summary(
        task=records[0]["task"],
        group=group,
        method=str(dict(group).get("policy", records[0]["policy"])),
        primary_metric=primary,
        protocol_revision=records[0]["protocol_revision"],
        n_runs=len(run_records),
        n_episodes=len(records),
        mean=mean(scores),
        mean_ci=stratified_bootstrap_ci(scores, mean, n_resamples, seed=seed, vectorized=True),
        iqm=iqm_value,
        iqm_ci=iqm_ci,
        success_rate=float(np.mean(per_run("success"))),
        secondary=tuple((m, float(np.mean(per_run(m)))) for m in _secondary_names(records, card, primary)),
    )
    span = anchors(card, records[0]["task"])
    if span is None:
        return summary
    # Normalization is affine, so it commutes with the (symmetric) mean and IQM and maps CI ends.
    lo, hi = sorted(float(normalized(v, *span)) for v in iqm_ci)
    return replace(
        summary,
        normalized_mean=float(normalized(summary.mean, *span)),
        normalized_iqm=float(normalized(iqm_value, *span)),
        normalized_iqm_ci=(lo, hi),
    )


def summarize(
    records: Iterable[Mapping[str, Any]],
    card: TaskCard | None = None,
    group_by: Sequence[str] = ("policy",),
    n_resamples: int = N_RESAMPLES,
    seed: int = 0,
) -> list[Summary]:
    """One :class:`Summary` per distinct value of the ``group_by`` keys, in sorted group order.

    ``records`` are episode records of one task, version and protocol revision (scores across
    protocols are not comparable). ``card`` gives the primary metric, the secondary metrics
    and the normalization anchors; without one the primary metric is ``return``, the secondary
    metrics are the records' task metrics and ``length``, and there is no normalized score.
    ``group_by=("policy", "human")`` gives the per-human-profile breakdown.
    """
    records = list(records)
    if not records:
        raise ValueError("no episode records to summarize")
    for key in ("task", "task_version", "protocol_revision"):
        values = sorted({r[key] for r in records})
        if len(values) > 1:
            raise ValueError(f"records mix {key} values {values}; summarize one task protocol at a time")
    if (
        card is not None
        and records[0]["task"] != card.id
        and not any(v.id == records[0]["task"] for v in card.variants)
    ):
        raise ValueError(f"records are of {records[0]['task']!r} but the card is of {card.id!r}")
    groups: dict[tuple[Any, ...], list[Mapping[str, Any]]] = {}
    for r in records:
        groups.setdefault(tuple(r[k] for k in group_by), []).append(r)
    return [
        _summarize_group(groups[values], tuple(zip(group_by, values, strict=True)), card, n_resamples, seed)
        for values in sorted(groups, key=lambda vs: tuple(str(v) for v in vs))
    ]


def _fmt(x: float | None) -> str:
    return "-" if x is None else f"{x:.2f}"


def _fmt_ci(x: float, ci: tuple[float, float]) -> str:
    return f"{x:.2f} [{ci[0]:.2f}, {ci[1]:.2f}]"


def table_rows(summaries: Sequence[Summary]) -> tuple[list[str], list[list[str]]]:
    """The header and the formatted cells of :func:`format_table`, for callers that add columns."""
    extra_keys = [k for k, _ in summaries[0].group if k != "policy"] if summaries else []
    secondary: list[str] = []
    for s in summaries:
        secondary += [m for m, _ in s.secondary if m not in secondary]
    primary = summaries[0].primary_metric if summaries else "return"
    header = [
        "method",
        *extra_keys,
        "budget",
        "runs",
        "episodes",
        f"mean {primary} [95% CI]",
        f"IQM {primary} [95% CI]",
        "normalized IQM",
        "success",
        *secondary,
    ]
    rows = []
    for s in summaries:
        values = dict(s.secondary)
        rows.append(
            [
                s.method,
                *(str(s.get(k)) for k in extra_keys),
                s.budget or "-",
                str(s.n_runs),
                str(s.n_episodes),
                _fmt_ci(s.mean, s.mean_ci),
                _fmt_ci(s.iqm, s.iqm_ci),
                _fmt(s.normalized_iqm),
                _fmt(s.success_rate),
                *(_fmt(values.get(m)) for m in secondary),
            ]
        )
    return header, rows


def numeric_column(cells: Sequence[str]) -> bool:
    """Whether a column holds numbers ("-" where missing), so a markdown table right-aligns it."""

    def number(cell: str) -> bool:
        try:
            float(cell.split(" ", 1)[0])
        except ValueError:
            return False
        return True

    return any(map(number, cells)) and all(number(c) or c == "-" for c in cells)


_MD_ESCAPES = str.maketrans({"&": "&amp;", "<": "&lt;", ">": "&gt;", "|": "\\|", "\\": "\\\\"})


def md_cell(cell: str) -> str:
    """A table cell's text made inert in markdown: no HTML, no links or images, no broken rows.

    A cell that is one code span (a file name, like ```x.json```) is kept as code: inside it
    nothing is interpreted, so only line breaks and pipes are escaped.
    """
    cell = "".join(c if c.isprintable() else " " for c in cell)
    if len(cell) > 2 and cell[0] == cell[-1] == "`" and "`" not in cell[1:-1]:
        return cell.replace("|", "\\|")
    return cell.replace("`", "'").translate(_MD_ESCAPES).replace("](", "\\](")


def render_table(header: list[str], rows: list[list[str]], markdown: bool = True) -> str:
    """A GitHub-markdown pipe table, or plain text with aligned columns."""
    if markdown:

        def line(cells: list[str]) -> str:
            return "| " + " | ".join(map(md_cell, cells)) + " |"

        columns = list(zip(*rows, strict=True)) if rows else [() for _ in header]
        rule = "|" + "|".join("---:" if numeric_column(c) else "---" for c in columns) + "|"
        return "\n".join([line(header), rule, *(line(r) for r in rows)])
    widths = [max(len(c) for c in column) for column in zip(header, *rows, strict=True)]
    return "\n".join(
        "  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in [header, *rows]
    )


def format_table(summaries: Sequence[Summary], markdown: bool = True) -> str:
    """A readable table of summaries, one row each, numbers to 2 decimals, in the given order.

    Columns: method (and any ``group_by`` key besides policy, e.g. human), budget, runs,
    episodes, mean [95% CI], IQM [95% CI], normalized IQM, success rate, secondary metrics.
    """
    return render_table(*table_rows(summaries), markdown=markdown)
