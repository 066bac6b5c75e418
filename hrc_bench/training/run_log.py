"""What a baseline run says about itself: the line a resumed or reused seed prints, its time fields, where it ran.

Every baseline driver trains seed after seed, each resumable from its own checkpoint, so one
results file can come from several attempts (commands started again after a kill). A seed that
continues from a checkpoint prints one line to stderr, and so does one that an earlier attempt
finished::

    dqfd seed 2: resumed from runs/full/dqfd/letter_assembly/full/seed2/checkpoint at episode 150 of 300
    dqfd seed 2: finished earlier, reusing its results (runs/full/dqfd/letter_assembly/full/seed2/eval.json)

Each resume point (:func:`resumed`) is kept in the checkpoint's state and then in the seed's
summary, so the list covers every attempt. The results file's ``training.time`` block
(:func:`time_block`) says which wall time covers what:

| Key | Covers |
| --- | --- |
| ``wall_time_this_attempt_s`` | the command that wrote the file: the training it did, the evaluation, reading back finished seeds |
| ``train_time_total_s`` | training, summed over seeds and over every attempt; equals ``meta.wall_time_s`` |
| ``train_time_this_attempt_s`` | the training this command did (a reused seed adds 0) |
| ``seeds.<k>.status`` | ``trained`` (from scratch in this attempt), ``resumed`` (from a checkpoint) or ``reused`` (finished earlier) |
| ``seeds.<k>.train_time_total_s`` | the seed's training over every attempt (its ``train_wall_time_s``) |
| ``seeds.<k>.train_time_this_attempt_s`` | the seed's training in this command |
| ``seeds.<k>.resumed_from`` | every resume point, oldest first: ``checkpoint`` (path), the point reached (``episode``, ``stage``, ``steps``, ``gradient_steps`` or ``epoch``) and ``train_time_s`` (its training time until then) |

Training times count what the driver times as training (learning steps and the validation
between them, not building the model or the final evaluation), in seconds of wall time.

Each seed's ``config.json`` also says where it ran (:func:`node`), and a driver asked for no
results file (a script's ``--train-only``, one job of the main job's engine per seed) ends with
one line saying what it trained (:func:`trained_only`); the same command without it, with every
seed, reuses them and writes the results file.
"""

from __future__ import annotations

import os
import socket
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

__all__ = [
    "RAY_NODE_ID_VARIABLE",
    "node",
    "resumed",
    "reused",
    "say",
    "seed_time",
    "this_attempt_s",
    "time_block",
    "trained_only",
]

RAY_NODE_ID_VARIABLE = "HRC_BENCH_RAY_NODE_ID"
"""The environment variable the main job's engine sets to the Ray node id a job runs on."""


def node() -> dict[str, str | None]:
    """Where this process runs, for a run folder's ``config.json``: ``host`` and ``ray_node_id``.

    ``host`` is the machine's name (:func:`socket.gethostname`); ``ray_node_id`` is
    ``HRC_BENCH_RAY_NODE_ID``, which the main job's engine (``hrc_bench/training/engine.py``) sets to the
    Ray node id the job ran on: ``None`` outside the engine.
    """
    return {"host": socket.gethostname(), "ray_node_id": os.environ.get(RAY_NODE_ID_VARIABLE)}


def say(line: str) -> None:
    """One line to stderr, above any progress bar."""
    from tqdm.auto import tqdm

    tqdm.write(line, file=sys.stderr)


def resumed(label: str, checkpoint: Path | str, at: str, train_time_s: float, **point: Any) -> dict[str, Any]:
    """Say that ``label`` resumed from ``checkpoint``; return the resume point to keep with the run.

    ``at``: where, in words (``"episode 150 of 300"``); ``point``: the same as numbers
    (``episode=150``); ``train_time_s``: the training time (s) the checkpoint had reached.
    """
    say(f"{label}: resumed from {checkpoint} at {at}")
    return {"checkpoint": str(checkpoint), **point, "train_time_s": round(float(train_time_s), 3)}


def reused(label: str, path: Path | str) -> None:
    """Say that ``label`` was finished by an earlier attempt and its results at ``path`` are reused."""
    say(f"{label}: finished earlier, reusing its results ({path})")


def stale_revisions(records: Sequence[Mapping[str, Any]], revision: int) -> list[str]:
    """A finished seed's final-test records' protocol revisions, as text, when any is not ``revision``; else ``[]``.

    A task card's revision changes when its evaluation does (held-out people or start poses, say);
    a seed finished under an older one is tested again from its saved model, not retrained.
    """
    was = {r.get("protocol_revision") for r in records}
    return [] if was == {revision} else sorted(map(str, was))


def retested(
    label: str, summary: dict[str, Any], was: Sequence[str], revision: int, commit: str | None
) -> None:
    """Note in a seed's ``summary`` (and say) that its final test was run again under ``revision``."""
    summary.setdefault("reevaluated", []).append(
        {"from_revision": list(was), "to_revision": revision, "commit": commit}
    )
    say(f"{label}: its final test re-run under protocol revision {revision} (was {', '.join(was)})")


def trained_only(label: str, seeds: Sequence[int], folder: Path | str) -> None:
    """Say (on stdout, a command's last line) that ``label`` trained ``seeds`` into ``folder`` and wrote no results file."""
    print(
        f"{label}: trained seed(s) {', '.join(str(s) for s in seeds)} into {folder}; no results file "
        "(--train-only): run again without it, with every seed, to write it"
    )


def this_attempt_s(total_s: float, resumed_from: Sequence[Mapping[str, Any]]) -> float:
    """Training time of the attempt that finished a seed: all of it, or what followed its last resume."""
    before = float(resumed_from[-1]["train_time_s"]) if resumed_from else 0.0
    return round(max(0.0, float(total_s) - before), 3)


def seed_time(
    total_s: float,
    resumed_from: Sequence[Mapping[str, Any]],
    reused: bool,
    this_attempt: float | None = None,
) -> dict[str, Any]:
    """One seed's entry of ``training.time.seeds``.

    ``reused``: an earlier attempt finished the seed (this one trained it for 0 s).
    ``this_attempt``: this attempt's training time (s) where :func:`this_attempt_s` cannot tell
    it (a seed trained in parts, some of them reused).
    """
    if reused:
        status, this = "reused", 0.0
    else:
        status = "resumed" if resumed_from else "trained"
        this = this_attempt_s(total_s, resumed_from) if this_attempt is None else this_attempt
    return {
        "status": status,
        "train_time_total_s": round(float(total_s), 3),
        "train_time_this_attempt_s": round(float(this), 3),
        "resumed_from": [dict(p) for p in resumed_from],
    }


def time_block(seeds: Mapping[Any, Mapping[str, Any]], wall_time_this_attempt_s: float) -> dict[str, Any]:
    """The results file's ``training.time``: this command's wall time, training times, per seed.

    ``seeds``: train seed -> :func:`seed_time` entry.
    """
    return {
        "wall_time_this_attempt_s": round(float(wall_time_this_attempt_s), 3),
        "train_time_total_s": round(sum(s["train_time_total_s"] for s in seeds.values()), 3),
        "train_time_this_attempt_s": round(sum(s["train_time_this_attempt_s"] for s in seeds.values()), 3),
        "seeds": {str(k): dict(v) for k, v in seeds.items()},
    }
