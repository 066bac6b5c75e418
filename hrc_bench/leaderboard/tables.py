"""The leaderboard tables generated from validated results files (:mod:`hrc_bench.results`).

:func:`build_leaderboard` turns ``leaderboards/submissions/*.json`` into one markdown and one
CSV table per task, the suite table and the static page; those are generated, never edited by
hand. :func:`score_files` and :func:`compare_files` print the same numbers for any files.
"""

from __future__ import annotations

import csv
import io
import re
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from hrc_bench.cards import HEADLINE_TIER, TABLE_ORDER, UNTRAINED, CardError, TaskCard, load_card, slug
from hrc_bench.evaluation.scoring import (
    N_RESAMPLES,
    Summary,
    anchors,
    numeric_column,
    render_table,
    summarize,
    table_rows,
)
from hrc_bench.io import atomic_write_text
from hrc_bench.leaderboard.suite import SMOKE_NOTE, generated_comment
from hrc_bench.registration import load_object
from hrc_bench.results.schema import Results, ResultsError, is_number, load_results
from hrc_bench.results.submissions import SubmissionsError

BOOTSTRAP_SEED = 0


def _summaries(results: Results, card: TaskCard | None, group_by: Sequence[str]) -> list[Summary]:
    """Summaries of one file, labelled with its method, budget and file name."""
    out = summarize(results.records, card, group_by, N_RESAMPLES, BOOTSTRAP_SEED)
    policies = {s.get("policy") for s in out}
    method = results.meta["method"]
    return [
        replace(
            s,
            method=method if len(policies) == 1 else f"{method} ({s.get('policy')})",
            budget=results.meta["budget"],
            source=results.path.name,
        )
        for s in out
    ]


TIER_SECTIONS = (
    (
        HEADLINE_TIER,
        "Headline: after one sitting (`sitting` budget)",
        "What a method reaches with the interaction one person gives in about 30 minutes at the study's "
        "pace (the task card derives the budget from the study).",
    ),
    ("full", "Asymptote (`full` budget)", "The same methods with the full training budget: the ceiling."),
    ("smoke", "Pipeline check (`smoke` budget)", SMOKE_NOTE),
)


def _ranked(summaries: Iterable[Summary]) -> list[Summary]:
    return sorted(
        summaries, key=lambda s: (TABLE_ORDER.get(s.budget, len(TABLE_ORDER)), -s.iqm, s.method, s.source)
    )


def tier_sections(ranked: Sequence[Summary]) -> list[tuple[str, str, list[Summary]]]:
    """(title, note, rows) per budget tier, headline first: each tier's rows with the untrained
    reference policies beside them, ranked by IQM; the sitting section is there even while empty."""
    references = [s for s in ranked if s.budget == UNTRAINED]
    sections = []
    for tier, title, note in TIER_SECTIONS:
        rows = [s for s in ranked if s.budget == tier]
        if not rows and tier != HEADLINE_TIER:
            continue
        if not rows:
            note = "No method has results at the `sitting` budget yet; the reference policies alone."
        sections.append((title, note, sorted(rows + references, key=lambda s: (-s.iqm, s.method, s.source))))
    return sections


def _csv_cell(text: str) -> str:
    # A spreadsheet would run a cell that starts like a formula: keep it text.
    return "'" + text if text[:1] in ("=", "+", "-", "@", "\t", "\r") and not _looks_numeric(text) else text


def _looks_numeric(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _csv(summaries: Sequence[Summary], verified: dict[str, bool] | None = None) -> str:
    secondary: list[str] = []
    for s in summaries:
        secondary += [m for m, _ in s.secondary if m not in secondary]
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(
        ["method", "budget", "runs", "episodes", "mean", "mean_ci_low", "mean_ci_high", "iqm", "iqm_ci_low",
         "iqm_ci_high", "normalized_iqm", "success_rate", *secondary, "verified", "submission"]
    )  # fmt: skip

    def num(x: float | None) -> str:
        return "" if x is None else f"{x:.4f}"

    for s in summaries:
        values = dict(s.secondary)
        writer.writerow(
            [_csv_cell(s.method), s.budget, s.n_runs, s.n_episodes, num(s.mean), *map(num, s.mean_ci),
             num(s.iqm), *map(num, s.iqm_ci), num(s.normalized_iqm), num(s.success_rate),
             *(num(values.get(m)) for m in secondary), "yes" if (verified or {}).get(s.source) else "no",
             _csv_cell(s.source)]
        )  # fmt: skip
    return buffer.getvalue()


@dataclass(frozen=True)
class TrainingColumn:
    """A task's training-time column, registered in its card as ``[task] training_column``:
    the key its results files carry in ``training``, the column's header, its cell for a results
    file (``"-"`` where the file has none), and the note under the table (``{card}`` formats it)."""

    key: str
    header: str
    cell: Callable[[Results], str]
    note: str


def training_column(files: Sequence[Results], card: TaskCard) -> tuple[str, dict[str, str]] | None:
    """The header and per-file cells of the task's training column, if any of the files carries its key."""
    if not card.training_column:
        return None
    column = load_object(card.training_column)
    if not isinstance(column, TrainingColumn):
        raise TypeError(f"{card.training_column} is not a TrainingColumn")
    if any(column.key in (r.training or {}) for r in files):
        return column.header, {r.path.name: column.cell(r) for r in files}
    return None


Column = tuple[str, dict[str, str]]
"""A table column beside the scores: its header and its cell per results file name."""


def _trained(results: Results) -> bool:
    return any(r["train_seed"] is not None for r in results.records)


def human_minutes(results: Results) -> float | None:
    """The minutes of a person's time the file's training used (``training.human_minutes``), or ``None``."""
    value = (results.training or {}).get("human_minutes")
    return float(value) if isinstance(value, int | float) and is_number(value) else None


def cost_columns(files: Sequence[Results]) -> list[Column]:
    """What each trained row cost: the person's minutes and the computer's (``meta.wall_time_s``).

    "-" for an untrained reference policy, "not recorded" for a trained one whose file does not say.
    """

    def minutes(results: Results, value: float | None) -> str:
        if not _trained(results):
            return "-"
        return "not recorded" if value is None else f"{value:.1f}"

    def compute(results: Results) -> float | None:
        wall = results.meta.get("wall_time_s")
        return wall / 60 if isinstance(wall, int | float) and is_number(wall) else None

    return [
        ("human time (min)", {r.path.name: minutes(r, human_minutes(r)) for r in files}),
        ("compute (min)", {r.path.name: minutes(r, compute(r)) for r in files}),
    ]


def _cells(
    summaries: Sequence[Summary],
    columns: Sequence[Column] = (),
    verified: dict[str, bool] | None = None,
) -> tuple[list[str], list[list[str]]]:
    """The table's header and cells, with the given columns and the verified column if given."""
    header, rows = table_rows(summaries)
    for title, cells in columns:
        header = [*header, title]
        rows = [[*row, cells.get(s.source, "-")] for row, s in zip(rows, summaries, strict=True)]
    if verified is not None:
        header = [*header, "verified"]
        rows = [
            [*row, "yes" if verified.get(s.source) else "no"] for row, s in zip(rows, summaries, strict=True)
        ]
    return header, rows


def _with_source(
    summaries: Sequence[Summary],
    markdown: bool,
    columns: Sequence[Column] = (),
    verified: dict[str, bool] | None = None,
) -> str:
    header, rows = _cells(summaries, columns, verified)
    rows = [[*row, f"`{s.source}`" if markdown else s.source] for row, s in zip(rows, summaries, strict=True)]
    return render_table([*header, "submission"], rows, markdown=markdown)


def _markdown(
    task: str,
    card: TaskCard,
    overall: list[Summary],
    by_human: list[Summary],
    columns: Sequence[Column],
    verified: dict[str, bool] | None = None,
    source: str = "leaderboards/submissions",
    comparisons: tuple[list[str], list[list[str]]] | None = None,
) -> str:
    span = anchors(card, task)
    norm = (
        f"0 = random policy ({span[0]:g}), 1 = expert ({span[1]:g})"
        if span
        else "not available until the task card's [normalization] anchors are measured"
    )
    lines = [
        generated_comment(source),
        f"# Leaderboard: {task}",
        "",
        f"- Protocol revision {card.revision}: eval seeds {list(card.eval_seeds)}, "
        + (
            f"test humans {', '.join(f'`{h}`' for h in card.test_humans)}."
            if card.eval_humans is None
            else f"evaluated with humans {', '.join(f'`{h}`' for h in card.eval_humans)} "
            f"(training helpers: held-out test profiles {', '.join(f'`{h}`' for h in card.test_humans)})."
        ),
        f"- Primary metric `{card.primary_metric}` (max {card.primary_max:g}). A run is one train seed "
        "(one eval seed for untrained policies) scored by its mean over episodes; mean and IQM are over "
        "runs, "
        f"with 95% stratified-bootstrap CIs ({N_RESAMPLES} resamples, seed {BOOTSTRAP_SEED}).",
        f"- Normalized IQM: {norm}.",
        "- One table per budget tier, the headline `sitting` first, then the `full` asymptote; the "
        "untrained reference policies are in each. Rows sorted by IQM, highest first."
        + "".join(_column_note(title, card) for title, _ in columns).format(card=card),
        "- Verified: `hrc-bench verify` replayed every recorded episode's actions from its seed and got "
        "back every recorded number (a stamp in `leaderboards/verified/` for this file's exact bytes).",
    ]
    for title, note, rows in tier_sections(overall):
        lines += [
            "",
            f"## {title}",
            "",
            note,
            "",
            _with_source(rows, markdown=True, columns=columns, verified=verified),
        ]
    if comparisons and comparisons[1]:
        lines += ["", "## Study comparisons", "", COMPARISON_NOTE, "", render_table(*comparisons)]
    lines += [
        "",
        "## By human profile",
    ]
    order = {h: i for i, h in enumerate(card.evaluation_humans())}
    for human in sorted({s.get("human") for s in by_human}, key=lambda h: (order.get(h, len(order)), h)):
        # The section names the human, so its table drops the human column.
        rows = [replace(s, group=s.group[:1]) for s in by_human if s.get("human") == human]
        lines += ["", f"### `{human}`", "", _with_source(_ranked(rows), markdown=True)]
    return "\n".join(lines) + "\n"


def headline(task: str, card: TaskCard, ranked: Sequence[Summary]) -> str:
    """One line of a task's table: each row's method (budget) and primary-metric IQM, normalized if it can be."""

    def cell(s: Summary) -> str:
        value = s.iqm if s.normalized_iqm is None else s.normalized_iqm
        score = f"{value:.2f}".replace("-0.00", "0.00")
        return f"{s.method} ({s.budget}) {score}"

    kind = (
        "normalized IQM"
        if any(s.normalized_iqm is not None for s in ranked)
        else f"IQM {card.primary_metric}"
    )
    return f"{task} [{kind}]: " + "; ".join(cell(s) for s in ranked)


def source_label(submissions_dir: Path, out_dir: Path) -> str:
    """The submissions folder as the tables name it, the same from any working directory: relative to
    the checkout this package is in where it is inside it, else to the folder above ``out_dir`` (so a
    copied tree names itself the same way)."""
    for base in (Path(__file__).resolve().parents[2], out_dir.parent):
        try:
            return submissions_dir.resolve().relative_to(base.resolve()).as_posix()
        except ValueError:
            continue
    return submissions_dir.as_posix()


TRAINING_NOTES = {
    "human time (min)": " Human time: the minutes of a person's time the training used, at the study's "
    "pace (the file's `training.human_minutes`; the reference methods' are derived in the task card's "
    "`[protocol.human_minutes]`, and a file at a tier may record at most the card's limit for it). "
    "Compute: the training's wall time in minutes, summed over the seeds (`meta.wall_time_s`, on the "
    "file's `meta.hardware`).",
}


def _column_note(title: str, card: TaskCard) -> str:
    """The note under the table for a column beside the scores: the task's training column's own, or a shared one's."""
    if card.training_column:
        column = load_object(card.training_column)
        if column.header == title:
            return str(column.note)
    return TRAINING_NOTES.get(title, "")


def _card(results: Results) -> TaskCard:
    try:
        return load_card(results.task)
    except CardError as e:
        raise ResultsError(f"{results.path}: {e}") from None


SUBMISSION_FILE = re.compile(r"[a-z0-9][a-z0-9_]{0,95}\.json")
"""What a file in ``leaderboards/submissions/`` may be called (``hrc-bench submit`` names them so)."""


def _plots(task_slug: str, out_dir: Path) -> list[tuple[str, str]]:
    """Copy the task's figures from docs/ next to the page (it links nothing outside its folder)."""
    import shutil

    docs = Path(__file__).resolve().parents[2] / "docs"
    images = []
    for png in sorted(docs.glob(f"{task_slug}_*.png")) + sorted(docs.glob(f"{task_slug}.png")):
        target = out_dir / "plots" / png.name
        if not target.exists() or target.read_bytes() != png.read_bytes():
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(png, target)
        images.append((f"plots/{png.name}", png.stem.replace("_", " ")))
    return images


def _html_table(
    title: str,
    summaries: Sequence[Summary],
    columns: Sequence[Column],
    verified: dict[str, bool] | None,
    out_dir: Path,
    submissions_dir: Path,
) -> Any:
    from hrc_bench.leaderboard.page import Table

    header, rows = _cells(summaries, columns, verified)
    rows = [[*row, s.source] for row, s in zip(rows, summaries, strict=True)]
    prefix = _relative(submissions_dir, out_dir)
    links = [f"{prefix}/{s.source}" if prefix else None for s in summaries]
    cells = list(zip(*rows, strict=True)) if rows else []
    numeric = [bool(rows) and numeric_column(c) for c in cells] or None
    return Table(title, [*header, "submission"], rows, numeric=numeric, links=links)


def _relative(target: Path, start: Path) -> str | None:
    """``target`` relative to ``start`` when it is inside it (the page links only inside its folder)."""
    try:
        return target.resolve().relative_to(start.resolve()).as_posix()
    except ValueError:
        return None


def build_leaderboard(
    submissions_dir: str | Path = "leaderboards/submissions",
    out_dir: str | Path = "leaderboards",
    stamps_dir: str | Path | None = None,
    headlines: list[str] | None = None,
) -> list[Path]:
    """Write ``<out_dir>/<slug>.md`` and ``<slug>.csv`` per task, the suite table and ``index.html``.

    Every submission goes through the whole of :func:`hrc_bench.results.submissions.validate` first; if any
    fails, nothing is written and :class:`SubmissionsError` lists each failing file with its reason. One row per (method, budget), sorted by
    primary-metric IQM, highest first; "verified" where ``stamps_dir`` (default: ``verified/``
    beside the submissions folder) holds a passed replay of the file's exact bytes. The output
    is deterministic (fixed bootstrap seed).
    """
    from hrc_bench.leaderboard import suite
    from hrc_bench.leaderboard.page import Section, Table, write_page
    from hrc_bench.results.submissions import validate
    from hrc_bench.results.verify import is_verified

    submissions_dir, out_dir = Path(submissions_dir), Path(out_dir)
    if not submissions_dir.is_dir():
        raise ResultsError(f"{submissions_dir}: no such submissions folder")
    stamps = Path(stamps_dir) if stamps_dir is not None else submissions_dir.parent / "verified"
    by_task: dict[str, list[Results]] = {}
    verified: dict[str, bool] = {}
    errors: list[str] = []
    paths = sorted(submissions_dir.glob("*.json"))
    for path in paths:  # all of validate on every file: only what validates is published
        if not SUBMISSION_FILE.fullmatch(path.name):
            errors.append(
                f"{path}: a submission file name is lowercase letters, digits and underscores ending in "
                ".json (`hrc-bench submit` names it)"
            )
            continue
        try:
            results = validate(path)
        except ResultsError as e:
            errors.append(str(e))
            continue
        by_task.setdefault(results.task, []).append(results)
        verified[path.name] = is_verified(path, stamps)
    if errors:
        raise SubmissionsError(errors, len(paths))
    source = source_label(submissions_dir, out_dir)
    written = []
    sections = []
    cards: dict[str, TaskCard] = {}
    for task in sorted(by_task):
        files = by_task[task]
        card = cards[task] = _card(files[0])
        overall, by_human = [], []
        column = training_column(files, card)
        columns = [*([column] if column else []), *cost_columns(files)]
        seen: dict[tuple[str, str], str] = {}
        for results in files:
            rows = _summaries(results, card, ("policy",))
            for s in rows:
                if (s.method, s.budget) in seen:
                    raise ResultsError(
                        f"{results.path}: method {s.method!r} at budget {s.budget!r} is already submitted "
                        f"by {seen[s.method, s.budget]}; the leaderboard has one row per (method, budget)"
                    )
                seen[s.method, s.budget] = results.path.name
            overall += rows
            by_human += _summaries(results, card, ("policy", "human"))
        if headlines is not None:
            headlines.append(headline(task, card, _ranked(overall)))
        out = out_dir / slug(task)  # a variant id gets its own tables, under its parent's protocol
        compared = comparison_rows(files, card)
        markdown = _markdown(task, card, _ranked(overall), by_human, columns, verified, source, compared)
        header, cross = suite.cross_partner(files, card)
        markdown += "\n## Across partners\n\n" + CROSS_NOTE + "\n\n" + render_table(header, cross) + "\n"
        written.append(atomic_write_text(out.with_suffix(".md"), markdown))
        written.append(atomic_write_text(out.with_suffix(".csv"), _csv(_ranked(overall), verified)))
        tables = [
            *(
                _html_table(title, rows, columns, verified, out_dir, submissions_dir)
                for title, _, rows in tier_sections(_ranked(overall))
            ),
            *(
                [Table("Study comparisons", compared[0], compared[1], note=COMPARISON_NOTE)]
                if compared[1]
                else []
            ),
            Table(
                "Across partners",
                header,
                cross,
                numeric=[bool(cross) and numeric_column(c) for c in zip(*cross, strict=True)] or None,
                note=CROSS_NOTE,
            ),
        ]
        sections.append(
            Section(
                id=slug(task),
                title=task,
                intro=f"{card.summary} Primary metric {card.primary_metric} (max {card.primary_max:g}); protocol "
                f"revision {card.revision}.",
                tables=tables,
                images=_plots(slug(task), out_dir),
            )
        )
    suite_rows = suite.suite_table(by_task, cards, N_RESAMPLES, BOOTSTRAP_SEED)
    labels = [r.label for r in suite_rows]
    p_header, p_rows = suite.improvement_header_rows(
        suite.improvement_matrix({r.label: r.scores for r in suite_rows}), labels
    )
    suite_md = suite.suite_markdown(suite_rows, cards, N_RESAMPLES, source)
    suite_md += "\n## Probability of improvement\n\n" + render_table(p_header, p_rows) + "\n"
    images: list[tuple[str, str]] = []
    try:
        taus = np.linspace(-0.5, 1.5, 81)
        profiles = suite.profile({r.label: r.scores for r in suite_rows}, taus)
        written.append(
            suite.write_profile_png(out_dir / "plots" / "performance_profiles.png", profiles, taus)
        )
        images.append(("plots/performance_profiles.png", "performance profiles"))
        suite_md += "\n## Performance profiles\n\n![performance profiles](plots/performance_profiles.png)\n"
    except ImportError:  # matplotlib is in the baselines extra; the tables do not need it
        pass
    written.append(atomic_write_text(out_dir / "suite.md", suite_md))
    s_header, s_rows = suite.suite_header_rows(suite_rows, sorted(by_task))
    sections.insert(
        0,
        Section(
            id="suite",
            title="Suite",
            intro=SUITE_NOTE,
            tables=[
                Table(
                    "Suite-wide score",
                    s_header,
                    s_rows,
                    numeric=[numeric_column(c) for c in zip(*s_rows, strict=True)] if s_rows else None,
                ),
                Table("Probability of improvement, P(row > column)", p_header, p_rows),
            ],
            images=images,
        ),
    )
    n_files = sum(len(f) for f in by_task.values())
    written.append(
        write_page(out_dir / "index.html", sections, generated=f"{n_files} submissions, {len(by_task)} tasks")
    )
    return written


CROSS_NOTE = (
    "Trained with the task's training human profiles, evaluated on each held-out profile: the mean "
    "primary metric per profile over runs, and the worst case."
)
SUITE_NOTE = (
    "Per-task normalised scores (0 = random policy, 1 = scripted expert, the task cards' anchors); "
    "suite IQM and mean over all runs of the tasks an entry covers, with 95% stratified-bootstrap CIs "
    "(runs resampled within each task)."
)


def score_files(paths: Iterable[str | Path], by_human: bool = False, markdown: bool = False) -> str:
    """The score tables of results files, one section per task, for ``hrc-bench score``.

    Unlike :func:`build_leaderboard` this scores whatever the records hold (any seeds, humans,
    protocol revision). With ``by_human`` a per-human-profile table follows each task's table.
    """
    by_task: dict[str, list[Results]] = {}
    for path in paths:
        results = load_results(path)
        by_task.setdefault(results.task, []).append(results)
    if not by_task:
        raise ResultsError("no results files given; expected one or more results .json files")
    sections = []
    for task in sorted(by_task):
        files = by_task[task]
        card: TaskCard | None
        try:
            card = load_card(task)
            note = f"primary metric {card.primary_metric}"
        except CardError:
            card, note = None, "no task card: scoring 'return', no normalized score"
        revisions = sorted({r.records[0]["protocol_revision"] for r in files})
        title = f"{task} (protocol revision {', '.join(map(str, revisions))}; {note})"
        parts = [
            title,
            _with_source(_ranked(s for r in files for s in _summaries(r, card, ("policy",))), markdown),
        ]
        if by_human:
            rows = [s for r in files for s in _summaries(r, card, ("policy", "human"))]
            rows.sort(key=lambda s: (str(s.get("human")), -s.iqm, s.method, s.budget, s.source))
            parts += ["", f"{task} by human profile", _with_source(rows, markdown)]
        sections.append("\n".join(parts))
    return "\n\n".join(sections)


def compare_files(a_path: str | Path, b_path: str | Path) -> dict[str, Any]:
    """The primary metric of results ``a`` minus ``b``, paired by train seed, with its 95% bootstrap CI.

    Both files must be for the same task and train seeds (e.g. two methods trained on the same
    data and evaluated under the same protocol). Each train seed's score is the mean of its
    records' primary metric; the seeds' differences are resampled together (a paired bootstrap,
    :func:`~hrc_bench.evaluation.scoring.paired_difference`). Where ``b`` is an untrained reference (no train
    seed: e.g. two operators without an agent), ``a``'s seeds are compared with it on the same
    episodes, seeds and episodes both resampled (:func:`~hrc_bench.evaluation.scoring.reference_difference`).
    With a task card that varies a condition, each condition is compared as well, under
    ``"conditions"``.
    """
    return compare_results(load_results(a_path), load_results(b_path))


def _episode_key(r: dict[str, Any], condition: str | None) -> tuple[Any, ...]:
    return (r["eval_seed"], r["human"], r["episode"], None if condition is None else r.get(condition))


def compare_results(a: Results, b: Results) -> dict[str, Any]:
    """:func:`compare_files` of two results already read."""
    from hrc_bench.evaluation.scoring import (
        paired_difference,
        probability_of_improvement,
        reference_difference,
    )

    if a.task != b.task:
        raise ResultsError(
            f"{b.path}: task {b.task}, but {a.path} is for {a.task}; compare results of one task"
        )
    card = load_card(a.task)
    primary = card.primary_metric
    trained = {results.path: {r["train_seed"] is not None for r in results.records} for results in (a, b)}
    for results in (a, b):
        if trained[results.path] == {True, False}:
            raise ResultsError(
                f"{results.path}: some records have a train seed and some not; one kind per file"
            )
    reference = trained[b.path] == {False}
    if trained[a.path] == {False}:
        raise ResultsError(
            f"{a.path}: records without a train seed; compare needs a trained policy as a "
            f"(and a trained policy or an untrained reference as b), paired by seed"
        )

    def per_seed(results: Results, keep: Callable[[dict[str, Any]], bool]) -> dict[int, float]:
        seeds: dict[int, list[float]] = {}
        for r in results.records:
            if keep(r):
                seeds.setdefault(int(r["train_seed"]), []).append(float(r[primary]))
        return {s: float(np.mean(v)) for s, v in sorted(seeds.items())}

    def difference(keep: Callable[[dict[str, Any]], bool]) -> dict[str, Any]:
        x, y = per_seed(a, keep), per_seed(b, keep)
        if sorted(x) != sorted(y):
            raise ResultsError(
                f"{b.path}: train seeds {sorted(y)}, but {a.path} has {sorted(x)}; compare needs the same seeds"
            )
        seeds = sorted(x)
        out = paired_difference([x[s] for s in seeds], [y[s] for s in seeds])
        out["train_seeds"] = seeds
        out["probability_of_improvement"] = probability_of_improvement(
            np.array([x[s] for s in seeds]), np.array([y[s] for s in seeds])
        )
        return out

    def against_reference(keep: Callable[[dict[str, Any]], bool]) -> dict[str, Any]:
        ref = {_episode_key(r, card.condition): r for r in b.records if keep(r)}
        if len(ref) != len([r for r in b.records if keep(r)]):
            raise ResultsError(
                f"{b.path}: an episode is recorded twice; a reference has one record per episode"
            )
        by_seed: dict[int, dict[tuple[Any, ...], float]] = {}
        for r in a.records:
            if keep(r):
                by_seed.setdefault(int(r["train_seed"]), {})[_episode_key(r, card.condition)] = float(
                    r[primary]
                )
        keys = sorted(ref, key=repr)
        for s, episodes in by_seed.items():
            if sorted(episodes, key=repr) != keys:
                raise ResultsError(
                    f"{a.path}: train seed {s}'s episodes (eval seed, human, episode) are not {b.path}'s; "
                    "compare a trained policy with a reference on the same episodes"
                )
        seeds = sorted(by_seed)
        scores = np.array([[by_seed[s][k] for k in keys] for s in seeds])
        base = np.array([float(ref[k][primary]) for k in keys])
        out = reference_difference(scores, base, strata=[k[1] for k in keys])
        out["train_seeds"] = seeds
        out["reference"] = True
        out["probability_of_improvement"] = probability_of_improvement(
            scores.mean(axis=1), np.array([base.mean()])
        )
        return out

    compute = against_reference if reference else difference
    report: dict[str, Any] = {
        "task": a.task,
        "metric": primary,
        "a": a.meta["method"],
        "b": b.meta["method"],
        **compute(lambda r: True),
    }
    if card.condition is not None:
        key = card.condition

        def of(condition: Any) -> Callable[[dict[str, Any]], bool]:
            return lambda r: r.get(key) == condition

        report["conditions"] = {c: compute(of(c)) for c in card.conditions or ()}
    return report


def comparison_rows(files: Sequence[Results], card: TaskCard) -> tuple[list[str], list[list[str]]]:
    """The task card's study comparisons (``[[comparisons]]``) at each tier where both results files exist.

    One row per (comparison, tier), tiers in table order: a minus b in the primary metric, paired by
    train seed, with its 95% bootstrap CI; P(a > b); and whether the CI separates them. A pair that
    cannot be compared (other train seeds) says why in its row.
    """
    by_name = {r.path.name: r for r in files}
    header = ["question", "budget", "a", "b", f"a - b {card.primary_metric} [95% CI]", "P(a > b)", "seeds",
              "separated"]  # fmt: skip
    rows = []
    for c in card.comparisons:
        for tier in sorted(TABLE_ORDER, key=TABLE_ORDER.__getitem__):
            a, b = by_name.get(f"{c.a}_{tier}.json"), by_name.get(f"{c.b}_{tier}.json")
            if a is None or b is None:
                continue
            try:
                d = compare_results(a, b)
            except ResultsError as e:
                rows.append(
                    [
                        c.question,
                        tier,
                        a.meta["method"],
                        b.meta["method"],
                        f"not comparable: {e}",
                        "-",
                        "-",
                        "-",
                    ]
                )
                continue
            lo, hi = d["ci"]
            separated = "yes, a" if lo > 0 else "yes, b" if hi < 0 else "no"
            rows.append([c.question, tier, a.meta["method"], b.meta["method"],
                         f"{d['mean']:+.2f} [{lo:+.2f}, {hi:+.2f}]", f"{d['probability_of_improvement']:.2f}",
                         str(len(d["train_seeds"])), separated])  # fmt: skip
    return header, rows


COMPARISON_NOTE = (
    "The study's questions (the task card's `[[comparisons]]`), at each budget both methods have a row: "
    "the primary metric of a minus b, each train seed's mean paired with the same seed's, with its 95% "
    f"paired-bootstrap CI ({N_RESAMPLES} resamples) and the probability of improvement P(a > b); "
    "where b is an untrained reference (no train seed), a's seeds against it on the same episodes, "
    "seeds and episodes both resampled; "
    "separated where the CI excludes 0 (`hrc-bench compare A B` gives the same, per condition too)."
)


def format_comparison(report: dict[str, Any]) -> str:
    """One line per comparison of :func:`compare_files`: the mean difference, its CI and P(a > b)."""

    def line(label: str, d: dict[str, Any]) -> str:
        lo, hi = d["ci"]
        return (
            f"{label}: {d['mean']:+.3f} [95% CI {lo:+.3f}, {hi:+.3f}] "
            f"(a {np.mean(d['with']):.3f}, b {np.mean(d['without']):.3f}; P(a > b) {d['probability_of_improvement']:.2f})"
        )

    paired = (
        f"a's train seeds {report['train_seeds']} against the untrained reference b on the same "
        f"{report['episodes']} episodes"
        if report.get("reference")
        else f"paired over train seeds {report['train_seeds']}"
    )
    lines = [
        f"{report['task']}: {report['metric']} of a = {report['a']} minus b = {report['b']}, {paired}",
        line("all episodes", report),
    ]
    lines += [line(c, d) for c, d in report.get("conditions", {}).items()]
    return "\n".join(lines)
