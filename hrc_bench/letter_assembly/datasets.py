"""Demonstrations and offline data as Minari datasets, built deterministically from the envs.

``hrc-bench datasets build --task HRC/LetterAssembly-v0`` writes, under Minari's datasets
root (``MINARI_DATASETS_PATH``, default ``~/.minari/datasets``):

- ``hrc-bench/letter-assembly/expert-v0``: the study's teaching phase, one demonstration per
  product by a demonstrator who always hands over the right part;
- ``hrc-bench/letter-assembly/non-expert-v0``: the same products demonstrated by a person who
  picks a wrong free block 20% of the time (the study's "non-expert demonstrator").

Nothing is downloaded: a missing dataset raises :class:`DatasetMissingError` naming the
command that builds it. A dataset is built in a temporary folder and moved into place, so a
crash never leaves a half-written one.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from hrc_bench.cards import load_card, slug
from hrc_bench.evaluation.protocol import run_episode
from hrc_bench.letter_assembly.expert import ExpertPolicy, NoisyDemonstrator
from hrc_bench.training.datasets import (
    DatasetMissingError,
    check_same_episodes,
    create_from_buffers,
    datasets_root,
    staged_build,
)

DEMO_SEED = 20240  # demonstrations use their own seeds, disjoint from train and eval seeds


@dataclass(frozen=True)
class Tier:
    """A demonstration tier: who demonstrates, and how often they err."""

    name: str
    error_rate: float
    description: str


TIERS = {
    "expert": Tier("expert", 0.0, "an expert demonstrator who always hands over the part the person needs"),
    "non-expert": Tier(
        "non-expert", 0.2, "a non-expert demonstrator who picks a wrong free block 20% of the time"
    ),
}


def dataset_id(task_id: str, tier: str) -> str:
    """The Minari id of a task's demonstration tier, e.g. ``hrc-bench/letter-assembly/expert-v0``."""
    if tier not in TIERS:
        raise ValueError(f"unknown dataset tier {tier!r}; known tiers: {', '.join(TIERS)}")
    return f"hrc-bench/{slug(task_id).replace('_', '-')}/{tier}-v0"


def _episode_buffers(task_id: str, tier: str) -> list[Any]:
    from minari.data_collector import EpisodeBuffer

    card = load_card(task_id)
    env = gym.make(task_id, human=card.demonstrator)
    products = list(env.unwrapped.products)  # type: ignore[attr-defined]
    n = card.budget("full")["demonstrations"]
    demonstrator: Any = (
        ExpertPolicy() if TIERS[tier].error_rate == 0 else NoisyDemonstrator(TIERS[tier].error_rate)
    )
    buffers = []
    for i in range(n):
        seed = DEMO_SEED + i
        product = products[i % len(products)]
        ep = run_episode(env, demonstrator, seed, {"product": product})
        buffers.append(
            EpisodeBuffer(
                id=i,
                seed=seed,
                options={"product": product},
                observations=np.stack(ep.observations),
                actions=np.asarray(ep.actions, np.int64),
                rewards=ep.rewards,
                terminations=ep.terminations,
                truncations=ep.truncations,
            )
        )
    env.close()
    return buffers


def build(task_id: str, tier: str = "expert", overwrite: bool = False) -> Path:
    """Build one demonstration dataset; return its folder. Refuses to overwrite unless asked."""
    did = dataset_id(task_id, tier)
    root = datasets_root()
    target = root / did
    if target.exists() and not overwrite:
        raise FileExistsError(f"dataset {did} already exists at {target}; pass --overwrite to rebuild it")
    with staged_build(did, target):
        env = gym.make(task_id)
        create_from_buffers(
            dataset_id=did,
            buffer=_episode_buffers(task_id, tier),
            env=env,
            eval_env=env,
            algorithm_name=f"hrc_bench.letter_assembly.datasets ({TIERS[tier].description})",
            author="hrc-bench",
            code_permalink="hrc_bench/letter_assembly/datasets.py",
            description=f"Teaching-phase demonstrations for {task_id}: {TIERS[tier].description}.",
            requirements=[],
        )
        env.close()
    return target


def load(task_id: str, tier: str = "expert") -> Any:
    """The Minari dataset of a task's tier; a missing one raises :class:`DatasetMissingError`."""
    import minari

    did = dataset_id(task_id, tier)
    if not (datasets_root() / did / "data").exists():
        raise DatasetMissingError(
            f"dataset {did} is not built under {datasets_root()}; build it with "
            f"`hrc-bench datasets build --task {task_id}`"
        )
    return minari.load_dataset(did)


def demonstrations(task_id: str, tier: str = "expert", limit: int | None = None) -> dict[str, np.ndarray]:
    """The first ``limit`` episodes of a tier as flat transition arrays (for ``DQfD.add_demonstrations``)."""
    dataset = load(task_id, tier)
    keys = ("observations", "actions", "rewards", "next_observations", "terminations", "truncations")
    parts: dict[str, list[np.ndarray]] = {k: [] for k in keys}
    for i, ep in enumerate(dataset.iterate_episodes()):
        if limit is not None and i >= limit:
            break
        parts["observations"].append(ep.observations[:-1])
        parts["next_observations"].append(ep.observations[1:])
        parts["actions"].append(ep.actions)
        parts["rewards"].append(ep.rewards)
        parts["terminations"].append(ep.terminations)
        parts["truncations"].append(ep.truncations)
    return {k: np.concatenate(v) for k, v in parts.items()}


def verify(task_id: str, tier: str = "expert") -> int:
    """Check a stored dataset equals a fresh deterministic build; return the number of episodes."""
    stored = list(load(task_id, tier).iterate_episodes())
    rebuild = f"hrc-bench datasets build --task {task_id} --tier {tier}"
    return check_same_episodes(dataset_id(task_id, tier), stored, _episode_buffers(task_id, tier), rebuild)


def cli(action: str, task_id: str, which: str, overwrite: bool, budget: str = "full") -> None:
    """``hrc-bench datasets build|verify --task HRC/LetterAssembly...`` (``--tier``: a tier or all).

    LetterAssembly's sitting has full's demonstrations (3): one set of datasets serves every budget.
    """
    tiers = list(TIERS) if which == "all" else [which]
    for tier in tiers:
        if action == "build":
            try:
                path = build(task_id, tier, overwrite=overwrite)
            except FileExistsError:
                did = dataset_id(task_id, tier)
                print(f"{did}: already built at {datasets_root() / did} (--overwrite rebuilds it)")
                continue
            print(f"built {dataset_id(task_id, tier)} at {path}")
        else:
            print(
                f"{dataset_id(task_id, tier)}: {verify(task_id, tier)} episodes, identical to a fresh build"
            )
