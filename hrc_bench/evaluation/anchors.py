"""Normalization anchors: the mean primary metric of the random policy (0) and the scripted expert (1).

They are measured under the task's own protocol by ``hrc-bench anchors TASK --write``, which
writes them into the task card; a test re-measures them (the protocol is deterministic).
"""

from __future__ import annotations

import re
from pathlib import Path

import gymnasium as gym
import numpy as np

from hrc_bench.cards import CardError, TaskCard
from hrc_bench.evaluation.policies import builtin_policy
from hrc_bench.evaluation.protocol import evaluate
from hrc_bench.io import atomic_write_text

ANCHORS = ("random", "expert")


def measure_anchors(card: TaskCard, env_id: str | None = None) -> dict[str, float]:
    """Mean primary metric of each anchor policy over the protocol's evaluation episodes.

    ``env_id``: the card's task (default) or one of its variants.
    """
    env_id = env_id or card.id
    env = gym.make(env_id)
    values = {}
    for name in ANCHORS:
        records = evaluate(builtin_policy(name, env), card, policy_id=f"builtin:{name}", env_id=env_id)
        values[name] = round(float(np.mean([r[card.primary_metric] for r in records])), 6)
    env.close()
    return values


def write_anchors(card: TaskCard, values: dict[str, float], env_id: str | None = None) -> None:
    """Replace the ``random = ...`` and ``expert = ...`` lines of the card's [normalization] table.

    For a variant (``env_id``), the ``[variants.normalization]`` table of its ``[[variants]]`` entry.
    """
    path = Path(card.path)
    text = path.read_text(encoding="utf-8")
    start, header = 0, r"\[normalization\]"
    if env_id is not None and env_id != card.id:
        entry = re.search(rf'^\[\[variants\]\]\nid = "{re.escape(env_id)}"', text, flags=re.M)
        if entry is None:
            raise CardError(f"{path}: has no [[variants]] entry whose first line is id = {env_id!r}")
        start, header = entry.end(), r"\[variants\.normalization\]"
    match = re.compile(rf"^{header}\n(.*?)(?=^\[|\Z)", flags=re.S | re.M).search(text, start)
    if match is None or (start and re.search(r"^\[\[variants\]\]", text[start : match.start()], flags=re.M)):
        where = "[normalization]" if not start else f"[variants.normalization] table for {env_id}"
        raise CardError(f"{path}: has no {where} to write the anchors into")
    table = match.group(1)
    for name, value in values.items():
        table, n = re.subn(rf"^{name}\s*=.*$", f"{name} = {value}", table, flags=re.M)
        if n != 1:
            raise CardError(f"{path}: [normalization] must have exactly one line '{name} = ...'")
    atomic_write_text(path, text[: match.start(1)] + table + text[match.end(1) :])
