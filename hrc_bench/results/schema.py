"""The results file: its schema, and the checks every file passes before anything reads it.

A results file (``hrc-bench/results/1``) is one method's metadata plus its episode records::

    {"schema": "hrc-bench/results/1",
     "meta": {"method", "task", "budget", "train_seeds", "hyperparameters", "packages",
              "commit", "command", "hardware", "wall_time_s", "created"},
     "records": [episode records...],
     "training": {...},                              # optional, free-form
     "submission": {"name", "authors", "url"}}       # optional, for leaderboards/submissions/

:func:`load_results` reads and validates one (:class:`ResultsError` names the file and what is
wrong); :mod:`hrc_bench.results.submissions` adds the task card's protocol and reads untrusted
files; :mod:`hrc_bench.results.verify` replays them.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Any

from hrc_bench.cards import BUDGETS
from hrc_bench.evaluation.scoring import REQUIRED_KEYS

SCHEMA = "hrc-bench/results/1"
"""The format's name and version, a results file's ``schema``."""
MAX_STRING_METRIC = 64
"""Longest string a task metric may hold (e.g. a product word); longer ones belong in ``training``."""
MAX_NAME = 80
"""Longest name: ``meta.method``, a record's ``policy`` and ``human``, the submission's name, authors and
suite (``hrc-bench submit`` has the same limit), and any key of an object."""
MAX_TEXT = 1000
"""Longest string anywhere else in a results file (``meta.command``, notes in ``training``)."""
MAX_URL = 300
"""Longest ``submission.url``."""
MAX_INT = 2**63
"""Largest magnitude of an integer anywhere in a results file."""


class ResultsError(ValueError):
    """A results file is unreadable or breaks the schema; the message names the file."""


@dataclass(frozen=True)
class Results:
    """A validated results file."""

    path: Path
    meta: dict[str, Any]
    records: tuple[dict[str, Any], ...]
    submission: dict[str, Any] | None = None
    training: dict[str, Any] | None = None

    @property
    def task(self) -> str:
        return self.meta["task"]


_RECORD_TYPES: dict[str, tuple[str, Any]] = {
    # key: (what the message says, predicate)
    "task": ("a string", lambda v: isinstance(v, str)),
    "task_version": ("an integer", lambda v: is_int(v)),
    "protocol_revision": ("an integer", lambda v: is_int(v)),
    "policy": (f"a string of 1 to {MAX_NAME} characters", lambda v: _is_name(v)),
    "train_seed": ("an integer or null", lambda v: v is None or is_int(v)),
    "eval_seed": ("an integer", lambda v: is_int(v)),
    "human": (f"a string of 1 to {MAX_NAME} characters", lambda v: _is_name(v)),
    "episode": ("a non-negative integer", lambda v: is_int(v) and v >= 0),
    "return": ("a finite number", lambda v: is_number(v)),
    "length": ("a non-negative integer", lambda v: is_int(v) and v >= 0),
    "success": ("true or false", lambda v: isinstance(v, bool)),
}

_META_TYPES: dict[str, tuple[str, Any]] = {
    "method": (f"a string of 1 to {MAX_NAME} printable characters", lambda v: _is_name(v)),
    "task": ("a task id string like 'HRC/LetterAssembly-v0'", lambda v: _task_version(v) is not None),
    "budget": (" or ".join(repr(b) for b in BUDGETS), lambda v: v in BUDGETS),
    "train_seeds": ("a list of integers", lambda v: isinstance(v, list) and all(is_int(s) for s in v)),
    "hyperparameters": ("an object", lambda v: isinstance(v, dict)),
    "packages": (
        "an object of package name to version string",
        lambda v: isinstance(v, dict) and all(isinstance(s, str) for s in v.values()),
    ),
    "commit": ("a string, or null outside a git checkout", lambda v: v is None or isinstance(v, str)),
    "command": ("a string", lambda v: isinstance(v, str)),
    "hardware": ("a string", lambda v: isinstance(v, str)),
    "wall_time_s": ("a non-negative number, or null", lambda v: v is None or (is_number(v) and v >= 0)),
    "created": ("an ISO 8601 time like '2026-12-13T14:00:00Z'", lambda v: _is_iso_time(v)),
}

_TOP_LEVEL = ("schema", "meta", "records", "training", "submission")


def is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_name(v: Any) -> bool:
    """A non-empty string of at most :data:`MAX_NAME` printable characters."""
    return isinstance(v, str) and 0 < len(v) <= MAX_NAME and v.isprintable()


def _check_values(value: Any, where: str) -> None:
    """Every number under ``value`` finite (and integers within :data:`MAX_INT`), every string and key
    within its length limit; iterative, so a hostile file cannot exhaust the stack."""
    stack: list[tuple[Any, str]] = [(value, where)]
    while stack:
        v, at = stack.pop()
        if isinstance(v, dict):
            for k, x in v.items():
                if len(str(k)) > MAX_NAME:
                    raise ResultsError(
                        f"{at} has a key of {len(str(k)):,} characters ({str(k)[:40]!r}...); keys hold at most "
                        f"{MAX_NAME}"
                    )
                stack.append((x, f"{at}[{k!r}]"))
        elif isinstance(v, list):
            stack.extend((x, f"{at}[{i}]") for i, x in enumerate(v))
        elif isinstance(v, str):
            if len(v) > MAX_TEXT:
                raise ResultsError(
                    f"{at} is a string of {len(v):,} characters; a results file's strings hold at most {MAX_TEXT:,}"
                )
        elif isinstance(v, float):
            if not math.isfinite(v):
                raise ResultsError(f"{at} is {v!r}; every number in a results file is finite")
        elif isinstance(v, int) and not isinstance(v, bool) and abs(v) > MAX_INT:
            raise ResultsError(f"{at} is an integer of {len(str(v))} digits; integers are within +-2**63")


def is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _is_iso_time(v: Any) -> bool:
    try:
        datetime.fromisoformat(v)
    except (TypeError, ValueError):
        return False
    return True


def _task_version(task: Any) -> int | None:
    match = re.fullmatch(r"HRC/\w+-v(\d+)", task) if isinstance(task, str) else None
    return int(match.group(1)) if match else None


def _check_record(r: Any, i: int, task: str, name: str) -> None:
    where = f"{name}: records[{i}]"
    if not isinstance(r, dict):
        raise ResultsError(f"{where} is {_kind(r)}; every episode record is a JSON object")
    for key, (expected, ok) in _RECORD_TYPES.items():
        if key not in r:
            raise ResultsError(
                f"{where} has no {key!r}; every episode record needs {', '.join(REQUIRED_KEYS)}"
            )
        if not ok(r[key]):
            raise ResultsError(f"{where}[{key!r}] is {shown(r[key])}; expected {expected}")
    if r["task"] != task:
        raise ResultsError(
            f"{where} is of task {r['task']!r} but meta.task is {task!r}; a results file holds one task"
        )
    if r["task_version"] != _task_version(task):
        raise ResultsError(
            f"{where} has task_version {r['task_version']} but the task id {task!r} is version "
            f"{_task_version(task)}"
        )
    _check_replay_fields(r, where)
    for key, value in r.items():
        if key in _RECORD_TYPES or key in REPLAY_KEYS:
            continue
        if isinstance(value, str):
            if len(value) > MAX_STRING_METRIC:
                raise ResultsError(
                    f"{where}[{key!r}] is a string of {len(value)} characters; "
                    f"task metrics hold at most {MAX_STRING_METRIC}"
                )
        elif not (value is None or isinstance(value, bool) or is_number(value)):
            raise ResultsError(
                f"{where}[{key!r}] is {value!r}; task metrics must be finite numbers, bools, short strings "
                "or null"
            )


REPLAY_KEYS = ("actions", "action_dtype", "env_kwargs")
"""Optional record keys that let ``hrc-bench verify`` replay the episode (see :mod:`hrc_bench.results.verify`)."""
ACTION_DTYPES = ("float32", "float64", "int64", "int32")
MAX_ACTION_SIZE = 64
"""Most numbers one logged action may hold."""


def _check_replay_fields(r: dict[str, Any], where: str) -> None:
    """The action log has one action per step, each an int or a flat list of finite numbers."""
    if "action_dtype" in r and r["action_dtype"] not in ACTION_DTYPES:
        raise ResultsError(
            f"{where}['action_dtype'] is {r['action_dtype']!r}; expected one of {', '.join(ACTION_DTYPES)}"
        )
    if "env_kwargs" in r:
        kwargs = r["env_kwargs"]
        if not isinstance(kwargs, dict) or not all(
            isinstance(k, str) and len(k) <= MAX_NAME and (isinstance(v, str | bool) or is_number(v))
            for k, v in kwargs.items()
        ):
            raise ResultsError(
                f"{where}['env_kwargs'] is {shown(kwargs)}; expected an object of names to numbers, bools or strings"
            )
    if "actions" not in r:
        return
    actions = r["actions"]
    if not isinstance(actions, list) or len(actions) != r["length"]:
        got = f"a list of {len(actions)}" if isinstance(actions, list) else _kind(actions)
        raise ResultsError(
            f"{where}['actions'] is {got}; expected a list of {r['length']} actions (its length)"
        )
    if not actions:
        return
    if "action_dtype" not in r:
        if not all(is_int(a) for a in actions):
            bad = next(a for a in actions if not is_int(a))
            raise ResultsError(
                f"{where}['actions'] holds {bad!r}; without 'action_dtype' every action is an integer"
            )
        return
    size = len(actions[0]) if isinstance(actions[0], list) else -1
    for a in actions:
        if not (
            isinstance(a, list) and len(a) == size and 0 < size <= MAX_ACTION_SIZE and all(map(is_number, a))
        ):
            raise ResultsError(
                f"{where}['actions'] holds {str(a)[:80]}; expected lists of the same 1 to {MAX_ACTION_SIZE} "
                "finite numbers"
            )


def shown(v: Any, limit: int = 100) -> str:
    """``repr(v)``, cut to ``limit`` characters with its full length, so an error stays one short line."""
    text = repr(v)
    return text if len(text) <= limit else f"{text[:limit]}... ({len(text):,} characters)"


def _kind(v: Any) -> str:
    kinds = {dict: "an object", list: "a list", str: "a string", bool: "a boolean", type(None): "null"}
    return kinds.get(type(v), "a number" if isinstance(v, int | float) else type(v).__name__)


def _check_meta(meta: Any, name: str) -> None:
    if not isinstance(meta, dict):
        raise ResultsError(
            f"{name}: 'meta' is {_kind(meta)}; expected an object with {', '.join(_META_TYPES)}"
        )
    for key, (expected, ok) in _META_TYPES.items():
        if key not in meta:
            raise ResultsError(
                f"{name}: meta has no {key!r}; results metadata needs {', '.join(_META_TYPES)}"
            )
        if not ok(meta[key]):
            raise ResultsError(f"{name}: meta[{key!r}] is {shown(meta[key])}; expected {expected}")


def _check_submission(sub: Any, name: str) -> None:
    if not isinstance(sub, dict):
        raise ResultsError(
            f"{name}: 'submission' is {_kind(sub)}; expected an object with name, authors, url"
        )
    for key in ("name", "suite"):
        if key in sub and not _is_name(sub[key]):
            raise ResultsError(
                f"{name}: submission[{key!r}] is {str(sub[key])[:100]!r}; expected 1 to {MAX_NAME} printable characters"
            )
    if "url" in sub and not (isinstance(sub["url"], str) and len(sub["url"]) <= MAX_URL):
        raise ResultsError(
            f"{name}: submission['url'] is {str(sub['url'])[:100]!r}; expected an address of at most {MAX_URL} characters"
        )
    authors = sub.get("authors", "")
    if not (
        (isinstance(authors, str) and len(authors) <= MAX_NAME)
        or (isinstance(authors, list) and all(_is_name(a) for a in authors))
    ):
        raise ResultsError(
            f"{name}: submission['authors'] is {str(authors)[:100]!r}; expected a string or list of strings "
            f"of at most {MAX_NAME} characters each"
        )


def parse_results(data: Any, path: str | Path = "<results>") -> Results:
    """Validate the parsed JSON of a results file; raises :class:`ResultsError`."""
    name = str(path)
    if not isinstance(data, dict):
        raise ResultsError(
            f"{name}: top level is {_kind(data)}; expected a JSON object with 'schema', 'meta' and 'records'"
        )
    if data.get("schema") != SCHEMA:
        found = f"schema is {data['schema']!r}" if "schema" in data else "it has no 'schema'"
        raise ResultsError(f"{name}: not a hrc-bench results file ({found}, expected {SCHEMA!r})")
    unknown = sorted(set(data) - set(_TOP_LEVEL))
    if unknown:
        raise ResultsError(
            f"{name}: unknown top-level key {unknown[0]!r}; a results file has {', '.join(_TOP_LEVEL)}"
        )
    if "meta" not in data:
        raise ResultsError(f"{name}: it has no 'meta'; expected an object with {', '.join(_META_TYPES)}")
    _check_meta(data["meta"], name)
    for part in ("meta", "training", "submission"):  # records are checked field by field below
        if part in data:
            _check_values(data[part], f"{name}: {part}")
    meta = data["meta"]
    records = data.get("records")
    if not isinstance(records, list) or not records:
        what = "empty" if records == [] else f"{_kind(records)}" if "records" in data else "missing"
        raise ResultsError(f"{name}: 'records' is {what}; expected a non-empty list of episode records")
    seen: dict[tuple[Any, ...], int] = {}
    for i, r in enumerate(records):
        _check_record(r, i, meta["task"], name)
        if r["protocol_revision"] != records[0]["protocol_revision"]:
            raise ResultsError(
                f"{name}: records[{i}] has protocol_revision {r['protocol_revision']} but records[0] has "
                f"{records[0]['protocol_revision']}; a results file holds one protocol revision"
            )
        if r["train_seed"] is not None and r["train_seed"] not in meta["train_seeds"]:
            raise ResultsError(
                f"{name}: records[{i}] has train_seed {r['train_seed']}, which is not in meta.train_seeds "
                f"{meta['train_seeds']}"
            )
        key = tuple(r[k] for k in ("policy", "train_seed", "eval_seed", "human", "episode"))
        if key in seen:
            raise ResultsError(
                f"{name}: records[{i}] repeats records[{seen[key]}] (same policy, train_seed, eval_seed, "
                "human and episode); each episode is recorded once"
            )
        seen[key] = i
    if "training" in data and not isinstance(data["training"], dict):
        raise ResultsError(f"{name}: 'training' is {_kind(data['training'])}; expected an object")
    if "submission" in data:
        _check_submission(data["submission"], name)
    return Results(Path(path), dict(meta), tuple(records), data.get("submission"), data.get("training"))


def load_results(path: str | Path) -> Results:
    """Read and validate one results file; raises :class:`ResultsError` naming the file."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ResultsError(f"{path}: no such results file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise ResultsError(f"{path}: cannot be read ({e})") from None
    try:
        data = json.loads(text)  # NaN and Infinity parse here and are rejected as non-finite below
    except json.JSONDecodeError as e:
        raise ResultsError(f"{path}: not valid JSON (line {e.lineno} column {e.colno}: {e.msg})") from None
    return parse_results(data, path)
