"""Replay verification: re-run every recorded episode from its seed and action log.

The envs are deterministic from a reset seed, so an episode record's ``actions`` (see
:func:`hrc_bench.evaluation.protocol.action_log`) replayed from ``episode_seed(eval_seed, episode)`` with
the record's human profile, condition and the env kwargs the task card lets it carry
(:func:`hrc_bench.results.submissions.check_records` runs first) must give back exactly the recorded
return, length, success and every task metric the env reports in its last ``info``. A
submission whose numbers were edited fails here.

:func:`verify_results` checks one results file; :func:`write_stamp` records a pass as a small
stamp file keyed by the submission's SHA-256, which the leaderboard's "verified" column reads
(replaying every submission on every build would be too slow for StationAssist's images).
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from collections.abc import Callable, Collection
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from hrc_bench.cards import TaskCard, load_card
from hrc_bench.evaluation.scoring import REQUIRED_KEYS
from hrc_bench.evaluation.seeding import episode_seed
from hrc_bench.io import atomic_write_json
from hrc_bench.results.schema import REPLAY_KEYS, Results

STAMP_SCHEMA = "hrc-bench/verified/1"
REL_TOL = 1e-9
"""Relative tolerance on replayed floats: JSON round-trips doubles exactly; this only absorbs
summation-order noise in a metric, never an edited number."""


@dataclass
class Report:
    """What :func:`verify_results` found."""

    path: Path
    records: int = 0
    steps: int = 0
    seconds: float = 0.0
    mismatches: list[str] = field(default_factory=list)
    unchecked: set[str] = field(default_factory=set)
    """Record metrics the env's last info does not hold (computed outside the env): not replayable."""
    missing_actions: int = 0
    replayed: int = 0
    """Records replayed: all of them, unless :func:`verify_results` was given ``only``."""

    @property
    def ok(self) -> bool:
        return not self.mismatches and self.missing_actions == 0 and self.records > 0

    def summary(self) -> str:
        name = self.path.name
        if self.missing_actions:
            return (
                f"{name}: NOT VERIFIED: {self.missing_actions} of {self.records} records have no action log "
                "(re-evaluate with `hrc-bench evaluate`, which records one)"
            )
        if self.mismatches:
            return f"{name}: FAILED: {len(self.mismatches)} mismatches; first: {self.mismatches[0]}"
        rate = self.steps / self.seconds if self.seconds > 0 else math.inf
        extra = (
            f"; not replayable (computed outside the env): {', '.join(sorted(self.unchecked))}"
            if self.unchecked
            else ""
        )
        episodes = (
            f"{self.records}" if self.replayed == self.records else f"{self.replayed} of {self.records}"
        )
        return (
            f"{name}: verified: {episodes} episodes, {self.steps:,} steps replayed in {self.seconds:.1f} s "
            f"({rate:,.0f} steps/s){extra}"
        )


def _same(recorded: Any, replayed: Any) -> bool:
    if isinstance(recorded, bool) or isinstance(replayed, bool | np.bool_):
        return bool(recorded) == bool(replayed)
    if recorded is None or replayed is None:
        return recorded is None and replayed is None
    if isinstance(recorded, str) or isinstance(replayed, str):
        return recorded == replayed
    try:
        a, b = float(recorded), float(replayed)
    except (TypeError, ValueError):
        return False
    return a == b or math.isclose(a, b, rel_tol=REL_TOL, abs_tol=1e-12)


def _actions(record: dict[str, Any]) -> list[Any]:
    """The logged actions as the env gets them: ints, or arrays of the logged dtype."""
    dtype = record.get("action_dtype")
    if dtype is None:
        return record["actions"]  # already ints
    return list(np.asarray(record["actions"], dtype=dtype))


def replay(
    env: gym.Env, record: dict[str, Any], card: TaskCard, seed: int | None = None
) -> tuple[float, int, dict[str, Any], bool]:
    """Replay one record's actions from its reset seed: (return, length, last info, episode over)."""
    options = card.episode_options(record.get(card.condition))
    if seed is None:
        seed = episode_seed(record["eval_seed"], record["episode"])
    env.reset(seed=seed, options=options)
    ret, length, over = 0.0, 0, False
    info: dict[str, Any] = {}
    step = env.step
    for a in _actions(record):
        _, reward, terminated, truncated, info = step(a)
        ret += float(reward)
        length += 1
        if terminated or truncated:
            over = True
            break
    return ret, length, info, over


def spot_check(results: Results, at_most: int | None = None) -> list[int]:
    """The indices of one record per run, eval seed, person and condition: the first of each.

    With ``at_most``, no more than that many: the first record of each run and condition comes
    first, then the others evenly spread over the file. A spot check replays these (CI does, for
    the published files); a stamp needs them all.
    """
    if at_most is not None and at_most < 1:
        raise ValueError(f"at_most must be a positive number of records, got {at_most}")
    card = load_card(results.task)
    seen: dict[tuple[Any, ...], int] = {}
    strata: dict[tuple[Any, ...], int] = {}
    for i, r in enumerate(results.records):
        run = (r["policy"], r["train_seed"], r.get(card.condition))
        strata.setdefault(run, i)
        seen.setdefault((*run, r["eval_seed"], r["human"]), i)
    chosen = sorted(seen.values())
    if at_most is None or len(chosen) <= at_most:
        return chosen
    first = sorted(strata.values())
    if len(first) >= at_most:
        return [first[k] for k in np.linspace(0, len(first) - 1, at_most).round().astype(int)]
    taken = set(first)
    rest = [i for i in chosen if i not in taken]
    spread = np.linspace(0, len(rest) - 1, at_most - len(first)).round().astype(int)
    return sorted(first + [rest[k] for k in spread])


def verify_results(
    results: Results | str | Path,
    progress: Callable[[int, int], None] | None = None,
    only: Collection[int] | None = None,
) -> Report:
    """Replay every record of a results file (or the indices in ``only``); the report lists each difference."""
    from hrc_bench.results.submissions import check_records, read

    if not isinstance(results, Results):
        results = read(results)  # untrusted input: size and depth limits first
    card = load_card(results.task)
    check_records(results, card)  # what a record may claim: its env kwargs, length and actions
    report = Report(results.path, records=len(results.records))
    chosen = None if only is None else set(only)
    envs: dict[str, gym.Env | str] = {}
    keys = []
    for r in results.records:  # the envs and seeds first: setting up is not replaying
        # Only the keywords the card allows, with the values it lists (check_records saw to it).
        given = r.get("env_kwargs") or {}
        kwargs = {k: given[k] for k in card.record_kwargs if k in given}
        key = json.dumps([r["human"], kwargs], sort_keys=True)
        if key not in envs:
            try:
                envs[key] = gym.make(r["task"], human=r["human"], **kwargs)
            except (ValueError, TypeError) as e:  # e.g. a profile string out of its range
                envs[key] = f"the env cannot be made ({type(e).__name__}: {e})"
        keys.append(key)
    seeds = [episode_seed(r["eval_seed"], r["episode"]) for r in results.records]
    skip = {*REQUIRED_KEYS, *REPLAY_KEYS, card.condition}
    metric_keys: dict[tuple[str, ...], list[str]] = {}  # records share their keys: sort them out once
    primary = card.primary_metric
    start = time.perf_counter()
    for i, r in enumerate(results.records):
        if progress is not None:
            progress(i, len(results.records))
        if chosen is not None and i not in chosen:
            continue
        if "actions" not in r:
            report.missing_actions += 1
            continue
        report.replayed += 1
        where = f"records[{i}] (eval_seed {r['eval_seed']}, human {r['human']!r}, episode {r['episode']})"
        env = envs[keys[i]]
        if isinstance(env, str):
            report.mismatches.append(f"{where}: {env}")
            continue
        try:
            ret, length, info, over = replay(env, r, card, seeds[i])
        except Exception as e:  # a hostile record must not stop the check of the others
            first = str(e).splitlines()[0] if str(e) else ""
            report.mismatches.append(f"{where}: the replay raised {type(e).__name__}: {first}")
            continue
        report.steps += length
        bad: list[str] = []
        if not over:
            bad.append(f"the episode is not over after its {length} logged actions")
        if not (ret == r["return"] or _same(r["return"], ret)):
            bad.append(f"return is {r['return']!r} in the file but {ret!r} on replay")
        if length != r["length"]:
            bad.append(f"length is {r['length']!r} in the file but {length!r} on replay")
        success = bool(info.get("is_success", False))
        if success is not r["success"]:
            bad.append(f"success is {r['success']!r} in the file but {success!r} on replay")
        names = metric_keys.get(tuple(r))
        if names is None:
            names = metric_keys[tuple(r)] = [k for k in r if k not in skip]
        kwargs = r.get("env_kwargs") or {}
        for key_ in names:
            if key_ in kwargs:  # an env argument the replay was made with, e.g. TeleopAssist's control
                value = kwargs[key_]
            elif key_ in info:
                value = info[key_]
            else:
                report.unchecked.add(key_)
                if key_ == primary:
                    bad.append(f"the primary metric {primary!r} is not in the env's info")
                continue
            if not _same(r[key_], value):
                bad.append(f"{key_} is {r[key_]!r} in the file but {value!r} on replay")
        if bad:
            report.mismatches += [f"{where}: {b}" for b in bad]
    report.seconds = time.perf_counter() - start
    for made in envs.values():
        if not isinstance(made, str):
            made.close()
    return report


def digest(path: str | Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def stamp_path(submission: str | Path, stamps_dir: str | Path | None = None) -> Path:
    submission = Path(submission)
    folder = Path(stamps_dir) if stamps_dir is not None else submission.parent.parent / "verified"
    return folder / f"{submission.stem}.json"


def write_stamp(report: Report, stamps_dir: str | Path | None = None) -> Path:
    """Record a passed verification of this exact file (its SHA-256) for the leaderboard.

    Only a file that also passes the whole of :func:`hrc_bench.results.submissions.validate` gets one.
    """
    from hrc_bench.results.submissions import validate

    if not report.ok:
        raise ValueError(f"{report.path}: only a verified file gets a stamp ({report.summary()})")
    if report.replayed != report.records:
        raise ValueError(
            f"{report.path}: only a full replay gets a stamp ({report.replayed} of {report.records} records replayed)"
        )
    validate(report.path)
    return atomic_write_json(
        stamp_path(report.path, stamps_dir),
        {
            "schema": STAMP_SCHEMA,
            "file": report.path.name,
            "sha256": digest(report.path),
            "episodes": report.records,
            "steps": report.steps,
            "unchecked": sorted(report.unchecked),
        },
    )


def is_verified(submission: str | Path, stamps_dir: str | Path | None = None) -> bool:
    """True when a stamp records a passed replay of exactly this file's bytes."""
    path = stamp_path(submission, stamps_dir)
    try:
        stamp = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return (
        isinstance(stamp, dict)
        and stamp.get("schema") == STAMP_SCHEMA
        and stamp.get("sha256") == digest(submission)
    )
