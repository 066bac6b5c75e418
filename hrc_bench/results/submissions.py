"""Submitting to a leaderboard: reading untrusted results files, validating them, writing submissions.

A submission is data, never code: JSON only (nothing is unpickled or imported from it),
at most :data:`MAX_BYTES` and :data:`MAX_DEPTH` levels deep, with every string escaped
where it is shown (:func:`hrc_bench.leaderboard.tables.md_text`, the page's ``html.escape``) and a
file name made from a safe slug. :func:`validate` is what ``hrc-bench validate`` (and CI, on
``leaderboards/submissions/``) runs; each refusal is one line naming the file and what was
expected.
"""

from __future__ import annotations

import json
import re
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any
from urllib.parse import urlparse

import gymnasium as gym
import numpy as np

import hrc_bench
from hrc_bench.cards import CardError, TaskCard, load_card, slug
from hrc_bench.evaluation.protocol import episodes, eval_humans
from hrc_bench.io import atomic_write_json
from hrc_bench.results.schema import MAX_NAME, Results, ResultsError, is_number, parse_results, shown

MAX_BYTES = 32 * 1024 * 1024
"""Largest results file accepted (the biggest published one, with action logs, is a few MB)."""
MAX_DEPTH = 12
"""Deepest JSON nesting accepted (a results file needs 5: file, records, record, actions, action)."""
MIN_TRAIN_SEEDS = {"full": 3, "sitting": 5, "smoke": 1}
"""Fewest train seeds a trained method's results may have, by budget (rliable: at least 3 runs; the
headline ``sitting`` tier 5, so that its confidence intervals can separate methods)."""
MATCHED_PACKAGES = ("hrc-bench", "gymnasium")
"""Packages whose major.minor version must match this checkout's (the envs' dynamics and API)."""


class SubmissionsError(ResultsError):
    """Some submissions fail validation: ``errors`` has one line per failing file."""

    def __init__(self, errors: Sequence[str], total: int) -> None:
        self.errors = list(errors)
        super().__init__(
            f"{len(self.errors)} of {total} submissions fail validation, so no table was written; "
            f"first: {self.errors[0]}"
        )


def check_protocol(results: Results, card: TaskCard) -> None:
    """A leaderboard entry follows the card's evaluation protocol: revision, eval seeds, test humans."""
    name = results.path
    revision = results.records[0]["protocol_revision"]
    if revision != card.revision:
        raise ResultsError(
            f"{name}: records are of protocol revision {revision} but {card.id} is at revision "
            f"{card.revision}; re-evaluate under the current protocol or move the file out of submissions"
        )
    humans = card.evaluation_humans()
    seeds = card.evaluated_at(results.meta.get("budget", "")).eval_seeds  # a tier may evaluate fewer
    wanted = {(e, h) for e in seeds for h in humans}
    covered: dict[tuple[str, Any], set[tuple[int, str]]] = {}
    for i, r in enumerate(results.records):
        if (r["eval_seed"], r["human"]) not in wanted:
            raise ResultsError(
                f"{name}: records[{i}] is of eval_seed {r['eval_seed']} and human {r['human']!r}; "
                f"the protocol evaluates on eval_seeds {list(seeds)} and {'evaluation' if card.eval_humans else 'test'} humans "
                f"{list(humans)}"
            )
        covered.setdefault((r["policy"], r["train_seed"]), set()).add((r["eval_seed"], r["human"]))
    for (policy, train_seed), pairs in sorted(covered.items(), key=str):
        if pairs != wanted:
            e, h = sorted(wanted - pairs)[0]
            raise ResultsError(
                f"{name}: policy {policy!r} train_seed {train_seed} has no episodes on eval_seed {e} with "
                f"human {h!r}; a leaderboard run is evaluated on every eval seed and evaluation human"
            )
    check_human_minutes(results, card)


def check_human_minutes(results: Results, card: TaskCard) -> None:
    """``training.human_minutes``, where a file records it, is minutes within its tier's limit.

    A tier is defined by the person's time it allows (the card's ``[protocol.human_minutes]``): a
    file cannot claim the ``sitting`` tier for training that took a person longer.
    """
    if "human_minutes" not in (results.training or {}):
        return
    value = (results.training or {})["human_minutes"]
    budget = results.meta["budget"]
    limit = card.human_minutes_limit(budget)
    if not is_number(value) or value < 0:
        raise ResultsError(
            f"{results.path}: training.human_minutes must be a non-negative number of minutes, got {shown(value)}"
        )
    if limit is not None and value > limit:
        raise ResultsError(
            f"{results.path}: training.human_minutes is {value:g} but the {budget!r} budget of {card.id} allows "
            f"at most {limit:g} minutes of a person's time; file it under a larger budget"
        )


def _depth(value: Any, limit: int) -> int:
    """Nesting depth of parsed JSON, iteratively (a hostile file cannot exhaust the stack here)."""
    deepest, stack = 0, [(value, 1)]
    while stack:
        v, d = stack.pop()
        if isinstance(v, dict | list):
            deepest = max(deepest, d)
            if deepest > limit:
                return deepest
            stack.extend((c, d + 1) for c in (v.values() if isinstance(v, dict) else v))
    return deepest


def read(path: str | Path) -> Results:
    """Read an untrusted results file: size, JSON, depth, then the schema (:func:`parse_results`)."""
    path = Path(path)
    try:
        size = path.stat().st_size
    except FileNotFoundError:
        raise ResultsError(f"{path}: no such results file") from None
    if size > MAX_BYTES:
        raise ResultsError(f"{path}: {size:,} bytes; a results file may have at most {MAX_BYTES:,}")
    if path.suffix != ".json":
        raise ResultsError(f"{path}: a results file is a .json file")
    try:
        data = json.loads(path.read_bytes().decode("utf-8"))
    except UnicodeDecodeError:
        raise ResultsError(f"{path}: not UTF-8 text; a results file is JSON") from None
    except json.JSONDecodeError as e:
        raise ResultsError(f"{path}: not valid JSON (line {e.lineno} column {e.colno}: {e.msg})") from None
    except RecursionError:
        raise ResultsError(f"{path}: JSON nested too deeply; at most {MAX_DEPTH} levels") from None
    except ValueError as e:  # e.g. an integer of more than 4,300 digits
        raise ResultsError(f"{path}: not valid JSON ({str(e).splitlines()[0][:120]})") from None
    depth = _depth(data, MAX_DEPTH)
    if depth > MAX_DEPTH:
        raise ResultsError(f"{path}: JSON nested {depth}+ levels deep; at most {MAX_DEPTH}")
    return parse_results(data, path)


def _major_minor(version: str) -> str:
    return ".".join(version.split(".")[:2])


def _current_version(task: str) -> int:
    """The newest registered version of ``task``'s env name."""
    name = task.rsplit("-v", 1)[0]
    versions = [int(i.rsplit("-v", 1)[1]) for i in gym.registry if i.rsplit("-v", 1)[0] == name and "-v" in i]
    return max(versions) if versions else -1


def _installed_versions() -> dict[str, str]:
    from importlib import metadata

    return {"hrc-bench": hrc_bench.__version__, "gymnasium": metadata.version("gymnasium")}


def _plan(card: TaskCard, task: str, budget: str) -> Counter[tuple[Any, ...]]:
    """The protocol's episodes of one run: (eval_seed, episode, human, condition) -> 1.

    At ``budget`` (see :meth:`~hrc_bench.cards.TaskCard.evaluated_at`).
    """
    probe = gym.make(task)
    products = getattr(probe.unwrapped, card.condition + "s", None) if card.conditions is None else None
    probe.close()
    card = card.evaluated_at(budget)
    plan = episodes(card, eval_humans(card, task), None if products is None else tuple(products))
    return Counter((e.eval_seed, e.episode, e.human, e.product) for e in plan)


def _where(results: Results, i: int) -> str:
    r = results.records[i]
    return f"{results.path}: records[{i}] (eval_seed {r['eval_seed']}, human {r['human']!r}, episode {r['episode']})"


def check_records(results: Results, card: TaskCard | None = None) -> None:
    """What each record may claim under its task's protocol and env, or a :class:`ResultsError` (one line).

    Its ``env_kwargs`` only the card's ``[protocol.record_kwargs]``, each one of the values listed
    there (and equal to the record's own field of that name, if it has one); its ``length`` at
    most the registered episode limit; every logged action one of the env's action space (an
    integer index of a ``Discrete`` space; a ``Box`` action of its shape, logged with a float
    dtype; finite values outside the box are clipped by the env, as on replay). :func:`validate` and ``hrc-bench verify`` both run it, so a replay
    builds its envs from the protocol alone.
    """
    task = results.task
    if task not in gym.registry:
        raise ResultsError(
            f"{results.path}: task {task!r} is not a registered hrc-bench task; see `hrc-bench list`"
        )
    if card is None:
        try:
            card = load_card(task)
        except CardError as e:
            raise ResultsError(f"{results.path}: {e}") from None
    limit = gym.spec(task).max_episode_steps
    probe = gym.make(task)
    space = probe.action_space
    probe.close()
    allowed = card.record_kwargs
    if not isinstance(space, gym.spaces.Discrete | gym.spaces.Box):
        raise ResultsError(f"{results.path}: {task}'s action space {space} cannot be checked here")
    for i, r in enumerate(results.records):
        kwargs = r.get("env_kwargs") or {}
        for key, value in kwargs.items():
            if key not in allowed:
                expected = (
                    f"the protocol allows only {', '.join(sorted(allowed))}"
                    if allowed
                    else "the protocol allows none"
                )
                raise ResultsError(
                    f"{_where(results, i)}: env_kwargs has {shown(key)}; {expected} ({card.path})"
                )
            if value not in allowed[key]:
                raise ResultsError(
                    f"{_where(results, i)}: env_kwargs[{key!r}] is {shown(value)}; the protocol evaluates "
                    f"{', '.join(map(repr, allowed[key]))}"
                )
            if key in r and r[key] != value:
                raise ResultsError(
                    f"{_where(results, i)}: {key} is {shown(r[key])} but env_kwargs[{key!r}] is {shown(value)}; they must agree"
                )
        if not 1 <= r["length"] <= (limit or r["length"]):
            raise ResultsError(
                f"{_where(results, i)}: length {r['length']} is outside 1 to {limit}, {task}'s registered "
                "episode limit (max_episode_steps)"
            )
        if "actions" in r:
            _check_actions(results, i, space)


def _check_actions(results: Results, i: int, space: gym.Space[Any]) -> None:
    """The logged actions of ``records[i]`` are actions of ``space`` (see :func:`check_records`)."""
    r, task = results.records[i], results.task
    if isinstance(space, gym.spaces.Discrete):
        if "action_dtype" in r:
            raise ResultsError(
                f"{_where(results, i)}: action_dtype {r['action_dtype']!r} on {task}, whose actions are "
                f"integers in [0, {space.n}); drop action_dtype"
            )
        bad = next((a for a in r["actions"] if not 0 <= a - space.start < space.n), None)
        if bad is not None:
            raise ResultsError(
                f"{_where(results, i)}: action {bad} is outside {task}'s action space "
                f"[{space.start}, {space.start + space.n})"
            )
        return
    assert isinstance(space, gym.spaces.Box)  # check_records takes no other
    if r.get("action_dtype") not in ("float32", "float64"):
        raise ResultsError(
            f"{_where(results, i)}: action_dtype is {r.get('action_dtype')!r}; {task}'s actions are "
            "arrays logged as float32 or float64"
        )
    if not r["actions"]:
        return
    actions = np.asarray(r["actions"], dtype=np.float64)
    if actions.shape[1:] != space.shape:
        raise ResultsError(
            f"{_where(results, i)}: actions of shape {actions.shape[1:]}; {task}'s actions have shape {space.shape}"
        )
    # Finite values outside the box are actions too: every continuous env clips them, as a replay does.


def validate(path: str | Path, require_actions: bool = True) -> Results:
    """Everything a leaderboard needs of a results file, or a :class:`ResultsError` (one line).

    Schema, protocol revision, current task version, exactly the protocol's eval seeds, human
    profiles and episodes for every run, enough train seeds, matching package versions, no
    duplicated episode, and (``require_actions``) an action log on every record for ``verify``.
    """
    results = read(path)
    name, task, meta = results.path, results.task, results.meta
    if task not in gym.registry:
        raise ResultsError(f"{name}: task {task!r} is not a registered hrc-bench task; see `hrc-bench list`")
    current = _current_version(task)
    if int(task.rsplit("-v", 1)[1]) != current:
        raise ResultsError(
            f"{name}: task {task} is not the current version (v{current}); re-evaluate on the current one"
        )
    try:
        card = load_card(task)
    except CardError as e:
        raise ResultsError(f"{name}: {e}") from None
    check_protocol(results, card)
    check_records(results, card)
    installed = _installed_versions()
    for package in MATCHED_PACKAGES:
        theirs = meta["packages"].get(package)
        if theirs is None or _major_minor(theirs) != _major_minor(installed[package]):
            raise ResultsError(
                f"{name}: made with {package} {theirs or '(not recorded)'}, this checkout has "
                f"{installed[package]}; re-evaluate with matching versions ({package} {_major_minor(installed[package])}.x)"
            )
    plan = _plan(card, task, meta["budget"])
    runs: dict[tuple[str, Any], Counter[tuple[Any, ...]]] = {}
    for r in results.records:
        key = (r["eval_seed"], r["episode"], r["human"], r.get(card.condition))
        runs.setdefault((r["policy"], r["train_seed"]), Counter())[key] += 1
    for (policy, train_seed), got in sorted(runs.items(), key=str):
        if got != plan:
            extra, missing = got - plan, plan - got
            what = (
                f"has episode {sorted(extra, key=str)[0]} twice or outside the protocol"
                if extra
                else f"lacks {sum(missing.values())} of the protocol's {sum(plan.values())} episodes, "
                f"e.g. {sorted(missing, key=str)[0]}"
            )
            raise ResultsError(
                f"{name}: policy {policy!r} train_seed {train_seed} {what} (eval_seed, episode, human, "
                f"{card.condition}); evaluate with `hrc-bench evaluate`, which runs exactly the protocol"
            )
    trained = sorted({s for _, s in runs if s is not None})
    fewest = MIN_TRAIN_SEEDS.get(meta["budget"], 0)
    if any(s is not None for _, s in runs) and len(trained) < fewest:
        raise ResultsError(
            f"{name}: {len(trained)} train seed(s) at budget {meta['budget']!r}; at least {fewest} are needed"
        )
    if require_actions:
        lacking = sum("actions" not in r for r in results.records)
        if lacking:
            raise ResultsError(
                f"{name}: {lacking} of {len(results.records)} records have no action log ('actions'); "
                "`hrc-bench evaluate` records one, and `hrc-bench verify` needs it"
            )
    return results


def safe_name(text: str) -> str:
    """A file-name slug: lowercase ASCII letters, digits and single underscores, at most 48 characters."""
    s = re.sub(r"[^a-z0-9]+", "_", text.lower()).strip("_")[:48].strip("_")
    if not s:
        raise ResultsError(f"--name {text!r} has no letters or digits to name the submission file with")
    return s


def _check_url(url: str) -> str:
    parsed = urlparse(url)
    if parsed.scheme not in ("https", "http") or not parsed.netloc or any(c in url for c in "\"'<> \n\t"):
        raise ResultsError(f"--url must be an http(s) address like https://example.org/paper, got {url!r}")
    return url


def _check_text(flag: str, text: str) -> str:
    if not text.strip() or len(text) > MAX_NAME or any(ord(c) < 32 for c in text):
        raise ResultsError(f"{flag} must be 1 to {MAX_NAME} printable characters, got {text[:100]!r}")
    return text


def submit(
    results_path: str | Path,
    *,
    name: str,
    authors: str,
    url: str,
    suite: str | None = None,
    out_dir: str | Path = "leaderboards/submissions",
    overwrite: bool = False,
) -> Path:
    """Validate a results file and write it as ``<out_dir>/<name>_<task>_<budget>.json``."""
    results = validate(results_path)
    submission = {
        "name": _check_text("--name", name),
        "authors": _check_text("--authors", authors),
        "url": _check_url(url),
    }
    if suite is not None:
        submission["suite"] = _check_text("--suite", suite)
    data = json.loads(Path(results_path).read_text(encoding="utf-8"))
    data["submission"] = submission
    data["meta"]["method"] = submission["name"]
    target = Path(out_dir) / f"{safe_name(name)}_{slug(results.task)}_{results.meta['budget']}.json"
    if target.exists() and not overwrite:
        raise ResultsError(f"{target} exists; pass --overwrite to replace it, or choose another --name")
    parse_results(data, target)  # what is written is still a valid results file
    return atomic_write_json(target, data)
