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
from hrc_bench.io import atomic_write_text
from hrc_bench.policies import builtin_policy
from hrc_bench.protocol import evaluate

ANCHORS = ("random", "expert")


def measure_anchors(card: TaskCard) -> dict[str, float]:
    """Mean primary metric of each anchor policy over the protocol's evaluation episodes."""
    env = gym.make(card.id)
    values = {}
    for name in ANCHORS:
        records = evaluate(builtin_policy(name, env), card, policy_id=f"builtin:{name}")
        values[name] = round(float(np.mean([r[card.primary_metric] for r in records])), 6)
    env.close()
    return values


def write_anchors(card: TaskCard, values: dict[str, float]) -> None:
    """Replace the ``random = ...`` and ``expert = ...`` lines of the card's [normalization] table."""
    path = Path(card.path)
    text = path.read_text(encoding="utf-8")
    match = re.search(r"^\[normalization\]\n(.*?)(?=^\[|\Z)", text, flags=re.S | re.M)
    if match is None:
        raise CardError(f"{path}: has no [normalization] table to write the anchors into")
    table = match.group(1)
    for name, value in values.items():
        table, n = re.subn(rf"^{name}\s*=.*$", f"{name} = {value}", table, flags=re.M)
        if n != 1:
            raise CardError(f"{path}: [normalization] must have exactly one line '{name} = ...'")
    atomic_write_text(path, text[: match.start(1)] + table + text[match.end(1) :])
