"""CobotPickPlace's offline datasets (Minari): expert, noisy and mixed tiers of the pick and place sub-tasks.

``hrc-bench datasets build --task HRC/CobotPickPlace-v0`` writes, under Minari's datasets root
(``MINARI_DATASETS_PATH``, default ``~/.minari/datasets``), one dataset per sub-task and tier,
``hrc-bench/cobot-pick-place/<phase>-<tier>-v0``, since the study trains pick and place
separately (a chained policy is two policies):

- ``expert``: the scripted controller (:class:`~hrc_bench.evaluation.policies.ScriptedPickPlace`);
- ``noisy``: the same with Gaussian action noise (the card's ``noise_std``, clipped to [-1, 1]);
- ``mixed``: expert, noisy and failed episodes in turn; a failed episode is drawn with the
  card's ``failed_noise_std`` and kept only if it fails (new seeds are drawn until one does).

The card's ``[datasets]`` table sets the sizes, noise and seeds. Episode ``k`` is collected
with the card's train person ``k mod len(train)`` (never a held-out test person), so the data
has stop gestures in it; its reset seed is ``first_seed + 10,000 x (3 x phase + tier) + j``,
``j`` counting the episodes drawn for that dataset (disjoint from every evaluation episode's
seed, which are hashed 32-bit integers). A build is deterministic: two builds are identical.

Each dataset carries a *dataset card* (episodes, steps, success share, mean/min/max return,
per source) in its Minari metadata (``metadata["hrc_bench"]``), printed by the build, with the
task id, the data version, the build settings it was made with and the protocol revision it was
built under. :func:`load` refuses a dataset built for another env version, data version or build
settings (the card's ``[datasets]``), with a one-line error naming the rebuild command. The data
has a version of its own (the id's ``-vN``, :data:`DATA_VERSION`) because a protocol revision
that changes only the evaluation (revision 4: the held-out ranges) leaves every recording as it
was: such a revision keeps the datasets users have built. Datasets are built in a temporary folder and moved into place, so a crash
never leaves a half-written one. ``infos["is_success"]`` holds the env's success flag per step,
and each episode's Minari metadata its ``source`` (expert, noisy, failed), ``human`` and ``success``.

The ``sitting`` budget trains on datasets of its own, what one person records in about 30
minutes: ``hrc-bench/cobot-pick-place/<phase>-<tier>-sitting-v0``, built per tier with
:func:`build_sitting` (``--budget sitting`` of the build command). Its pick and place datasets
hold the card's ``[protocol.budgets.sitting]`` ``<tier>_episodes`` pairs, the count of pairs
(pick episode k, place episode k) whose env steps, the mixed tier's discarded draws included,
fit in its ``sitting_steps`` (:func:`sitting_pairs`); the build records one pair more and refuses
a card whose count is not that. Seeds and people are the full datasets', so a sitting dataset's
first episodes are the full one's. ``smoke`` and ``full`` train on the full datasets.
"""

from __future__ import annotations

import tomllib
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from hrc_bench.cards import BUDGET_TIERS, SITTING, TaskCard, load_card, slug
from hrc_bench.cobot_pick_place.expert import ScriptedPickPlace
from hrc_bench.evaluation.protocol import run_episode
from hrc_bench.evaluation.seeding import NOISE_STREAM
from hrc_bench.training.datasets import (
    DatasetMissingError,
    check_same_episodes,
    create_from_buffers,
    datasets_root,
    staged_build,
)

FORMAT = "hrc-bench/cobot-offline/2"
"""The dataset card's format (2: ``data_version``, and datasets checked by it, not by protocol revision)."""
DATA_VERSION = 0
"""The datasets' own version, the id's ``-vN``: bumped when a build with the same card settings
records other episodes (the env's dynamics, the scripted controller, the people's simulation).
v0 since protocol revision 1; revisions 2 to 4 changed the evaluation only."""
PHASES = ("pick", "place")
TIERS = ("expert", "noisy", "mixed")
SOURCES = {"expert": ("expert",), "noisy": ("noisy",), "mixed": ("expert", "noisy", "failed")}
"""Where each tier's episodes come from, in turn."""
SEED_BLOCK = 10_000
MAX_FAILED_TRIES = 100


@dataclass(frozen=True)
class DatasetsConfig:
    """The card's ``[datasets]`` table."""

    phases: tuple[str, ...]
    tiers: tuple[str, ...]
    episodes: int
    """Episodes per dataset."""
    noise_std: float
    """Std of the noisy tier's Gaussian action noise (action units, actions in [-1, 1])."""
    failed_noise_std: float
    """Std of the noise of the episodes drawn for the mixed tier's failed ones."""
    first_seed: int
    humans: tuple[str, ...]
    """The card's train people, one per episode in turn."""


def config(task_id: str) -> DatasetsConfig:
    card = load_card(task_id)
    table = tomllib.loads(Path(card.path).read_text(encoding="utf-8")).get("datasets")
    if not isinstance(table, dict):
        raise ValueError(f"{card.path} has no [datasets] table; {task_id} has no offline datasets")
    return DatasetsConfig(
        tuple(table["phases"]),
        tuple(table["tiers"]),
        int(table["episodes"]),
        float(table["noise_std"]),
        float(table["failed_noise_std"]),
        int(table["first_seed"]),
        card.humans_for(task_id)[0],
    )


@dataclass(frozen=True)
class SittingConfig:
    """The card's ``[protocol.budgets.sitting]`` datasets: what one person records in a sitting."""

    steps: int
    """Env steps one sitting holds, the mixed tier's discarded draws included (``sitting_steps``; 10 Hz)."""
    episodes: dict[str, int]
    """Pairs (pick episode k, place episode k) per tier (``<tier>_episodes``): each dataset's episodes."""


def sitting_config(task_id: str) -> SittingConfig:
    values = load_card(task_id).budget(SITTING).values
    tiers = config(task_id).tiers
    missing = [key for key in ("sitting_steps", *(f"{t}_episodes" for t in tiers)) if key not in values]
    if missing:
        raise ValueError(
            f"{task_id}'s [protocol.budgets.sitting] lacks {', '.join(missing)}; "
            "add them to the task card (the sitting's env steps and its pairs per tier)"
        )
    return SittingConfig(int(values["sitting_steps"]), {t: int(values[f"{t}_episodes"]) for t in tiers})


def sitting_pairs(pick_steps: Sequence[int], place_steps: Sequence[int], limit: int) -> int:
    """How many pairs (pick episode k, place episode k), in turn, fit in ``limit`` env steps.

    ``pick_steps[k]`` and ``place_steps[k]`` are the env steps episode ``k`` took to record, its
    discarded draws included. The sitting rule: a count ``n`` is right when ``n`` pairs fit and
    ``n + 1`` do not, so the sequences must hold one pair more than fits (else ``len`` is returned).
    """
    total = 0
    for k, (pick, place) in enumerate(zip(pick_steps, place_steps, strict=True)):
        total += pick + place
        if total > limit:
            return k
    return len(pick_steps)


def datasets_of(budget: str) -> str:
    """Whose datasets a training budget trains on: ``sitting`` its own, ``smoke`` and ``full`` the full ones."""
    if budget not in BUDGET_TIERS:
        raise ValueError(f"unknown budget {budget!r}; known budgets: {', '.join(BUDGET_TIERS)}")
    return SITTING if budget == SITTING else "full"


def dataset_id(task_id: str, tier: str, phase: str, budget: str = "full") -> str:
    """The Minari id of a sub-task's tier for a budget, e.g. ``hrc-bench/cobot-pick-place/pick-mixed-v0``
    (``smoke`` and ``full``) or ``hrc-bench/cobot-pick-place/pick-mixed-sitting-v0`` (``sitting``)."""
    if tier not in TIERS:
        raise ValueError(f"unknown dataset tier {tier!r}; known tiers: {', '.join(TIERS)}")
    if phase not in PHASES:
        raise ValueError(f"unknown sub-task {phase!r} for the datasets; known: {', '.join(PHASES)}")
    part = "-sitting" if datasets_of(budget) == SITTING else ""
    return f"hrc-bench/{slug(task_id).replace('_', '-')}/{phase}-{tier}{part}-v{DATA_VERSION}"


def build_command(task_id: str, tier: str, budget: str = "full") -> str:
    """The command that builds a budget's datasets (the full ones: every tier)."""
    if datasets_of(budget) == SITTING:
        return f"hrc-bench datasets build --task {task_id} --tier {tier} --budget {SITTING}"
    return f"hrc-bench datasets build --task {task_id}"


class NoisyController:
    """The scripted controller plus Gaussian action noise of std ``std``, clipped to [-1, 1]."""

    privileged = False

    def __init__(self, std: float) -> None:
        self.std = std
        self.expert = ScriptedPickPlace()
        self.rng = np.random.default_rng()

    def reset(self, seed: int) -> None:
        self.rng = np.random.default_rng([seed, NOISE_STREAM])

    def __call__(self, obs: Any) -> np.ndarray:
        action = self.expert(obs)
        if self.std == 0:
            return action
        noise = self.std * self.rng.standard_normal(action.shape)
        return np.clip(action + noise, -1.0, 1.0).astype(np.float32)


def _record(
    task_id: str, tier: str, phase: str, episodes: int | None = None
) -> tuple[list[Any], list[dict[str, Any]]]:
    """The episodes of one dataset as Minari buffers, and each one's source, person, seed, outcome
    and ``drawn_steps`` (the env steps it took, the draws the mixed tier discarded included)."""
    from minari.data_collector import EpisodeBuffer

    cfg = config(task_id)
    n = cfg.episodes if episodes is None else episodes
    base = cfg.first_seed + SEED_BLOCK * (len(TIERS) * PHASES.index(phase) + TIERS.index(tier))
    controllers = {
        "expert": NoisyController(0.0),
        "noisy": NoisyController(cfg.noise_std),
        "failed": NoisyController(cfg.failed_noise_std),
    }
    envs: dict[str, gym.Env] = {}
    buffers, about = [], []
    drawn = 0
    for k in range(n):
        source = SOURCES[tier][k % len(SOURCES[tier])]
        human = cfg.humans[k % len(cfg.humans)]
        if human not in envs:
            envs[human] = gym.make(task_id, phase=phase, human=human)
        drawn_steps = 0
        for _ in range(MAX_FAILED_TRIES):
            seed = base + drawn
            drawn += 1
            ep = run_episode(envs[human], controllers[source], seed)
            drawn_steps += ep.length
            if source != "failed" or not ep.info["is_success"]:
                break
        else:
            raise RuntimeError(
                f"{MAX_FAILED_TRIES} episodes in a row succeeded with noise {cfg.failed_noise_std}; "
                "raise failed_noise_std in the card's [datasets] table"
            )
        if drawn > SEED_BLOCK:
            raise ValueError(
                f"{dataset_id(task_id, tier, phase)} drew over {SEED_BLOCK} seeds; use fewer episodes"
            )
        success = bool(ep.info["is_success"])
        buffers.append(
            EpisodeBuffer(
                id=k,
                seed=seed,
                options={"phase": phase},
                observations=np.stack(ep.observations),
                actions=np.stack(ep.actions).astype(np.float32),
                rewards=ep.rewards,
                terminations=ep.terminations,
                truncations=ep.truncations,
                infos={"is_success": np.array([False] * ep.length + [success])},
            )
        )
        about.append(
            {"source": source, "human": human, "seed": seed, "success": success, "return": ep.ret,
             "drawn_steps": drawn_steps}
        )  # fmt: skip
    for env in envs.values():
        env.close()
    return buffers, about


def _stats(rows: list[dict[str, Any]], steps: int) -> dict[str, Any]:
    returns = np.array([r["return"] for r in rows], dtype=np.float64)
    return {
        "episodes": len(rows),
        "steps": steps,
        "success": round(float(np.mean([r["success"] for r in rows])), 6),
        "return_mean": round(float(returns.mean()), 6),
        "return_min": round(float(returns.min()), 6),
        "return_max": round(float(returns.max()), 6),
    }


def dataset_card(
    task_id: str,
    tier: str,
    phase: str,
    buffers: list[Any],
    about: list[dict[str, Any]],
    card: TaskCard,
    sitting: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """What a dataset holds and how it was made (stored as ``metadata["hrc_bench"]``).

    A sitting dataset's also says ``budget`` and ``sitting`` (the env steps this dataset and the
    tier's pair took to record, and the sitting's limit).
    """
    lengths = [len(b.rewards) for b in buffers]
    by_source = {}
    for source in SOURCES[tier]:
        rows = [i for i, a in enumerate(about) if a["source"] == source]
        by_source[source] = _stats([about[i] for i in rows], sum(lengths[i] for i in rows))
    own = {} if sitting is None else {"budget": SITTING, "sitting": sitting}
    return {
        "format": FORMAT,
        **own,
        "task": task_id,
        "data_version": DATA_VERSION,
        "protocol_revision": card.revision,  # the revision it was built under, for the record
        "phase": phase,
        "tier": tier,
        **_stats(about, sum(lengths)),
        "sources": by_source,
        "build": {**build_settings(task_id), "episodes": len(buffers)},
        "seeds": [min(a["seed"] for a in about), max(a["seed"] for a in about)],
    }


def format_card(did: str, info: dict[str, Any]) -> str:
    """The dataset card in two lines, as the build prints it."""
    parts = ", ".join(
        f"{s['episodes']} {name} (success {s['success']:.3f})" for name, s in info["sources"].items()
    )
    return (
        f"{did}: {info['episodes']} episodes [{parts}], {info['steps']} steps; success {info['success']:.3f}; "
        f"return mean {info['return_mean']:.2f}, min {info['return_min']:.2f}, max {info['return_max']:.2f}"
    )


def _state(task_id: str, did: str, phase: str) -> str | None:
    """``None`` if no dataset ``did`` is built, ``""`` if a current one is, else why it is stale
    (what :func:`check_built_for` refuses)."""
    if not (datasets_root() / did).exists():
        return None
    import minari

    return stale_reason(minari.load_dataset(did), task_id, phase) or ""


def _targets(task_id: str, tier: str, budget: str, phases: Sequence[str], overwrite: bool) -> list[Path]:
    """Where the datasets of ``phases`` go. ``FileExistsError`` if every one is built and current
    (``--overwrite`` rebuilds them); a stale one is rebuilt, saying why."""
    dids = [dataset_id(task_id, tier, phase, budget) for phase in phases]
    states = [_state(task_id, did, phase) for did, phase in zip(dids, phases, strict=True)]
    if not overwrite and all(state == "" for state in states):
        raise FileExistsError(
            f"dataset {', '.join(dids)} already built under {datasets_root()}; pass --overwrite to rebuild"
        )
    for did, state in zip(dids, states, strict=True):
        if state:
            print(f"{did}: stale, rebuilding it ({state})")
    return [datasets_root() / did for did in dids]


def build(task_id: str, tier: str, phase: str, overwrite: bool = False, episodes: int | None = None) -> Path:
    """Build one full dataset (``episodes`` overrides the card's count, e.g. for tests); return its folder."""
    (target,) = _targets(task_id, tier, "full", [phase], overwrite)
    buffers, about = _record(task_id, tier, phase, episodes)
    return _write(task_id, tier, phase, buffers, about, target)


def build_sitting(task_id: str, tier: str, overwrite: bool = False) -> list[Path]:
    """Build a tier's sitting datasets, pick and place; return their folders.

    Raises ``ValueError`` unless the card's ``<tier>_episodes`` is the count of pairs that fit in
    ``sitting_steps`` (:func:`sitting_pairs`; one pair more is recorded to check it does not fit).
    """
    sitting = sitting_config(task_id)
    n = sitting.episodes[tier]
    targets = _targets(task_id, tier, SITTING, PHASES, overwrite)
    # Recorded a dataset at a time: each episode's seed and person are set by its index alone,
    # so this is the sitting's pick k, place k, pick k + 1, ... in another order.
    recorded = {phase: _record(task_id, tier, phase, n + 1) for phase in PHASES}
    drawn = {phase: [a["drawn_steps"] for a in about] for phase, (_, about) in recorded.items()}
    fits = sitting_pairs(drawn["pick"], drawn["place"], sitting.steps)
    steps = sum(drawn["pick"][:n]) + sum(drawn["place"][:n])
    if fits != n:
        more = "at least " if fits > n else ""
        raise ValueError(
            f"{task_id}'s sitting {tier}_episodes = {n} is not the sitting rule's count: {more}{fits} pairs "
            f"of the build fit in sitting_steps = {sitting.steps} ({n} take {steps} steps); "
            f"set {tier}_episodes = {fits} in the card's [protocol.budgets.sitting]"
        )
    paths = []
    for phase, target in zip(PHASES, targets, strict=True):
        buffers, about = recorded[phase]
        record = {
            "steps_drawn": sum(drawn[phase][:n]),
            "pairs_steps_drawn": steps,
            "sitting_steps": sitting.steps,
        }
        paths.append(_write(task_id, tier, phase, buffers[:n], about[:n], target, record))
    return paths


def _write(
    task_id: str,
    tier: str,
    phase: str,
    buffers: list[Any],
    about: list[dict[str, Any]],
    target: Path,
    sitting: dict[str, Any] | None = None,
) -> Path:
    card = load_card(task_id)
    did = dataset_id(task_id, tier, phase, "full" if sitting is None else SITTING)
    with staged_build(did, target):
        env = gym.make(task_id, phase=phase)  # its spec (id, version, phase) is stored with the data
        dataset = create_from_buffers(
            dataset_id=did,
            buffer=buffers,
            env=env,
            eval_env=env,
            algorithm_name=f"hrc_bench.cobot_pick_place.datasets ({tier}: {', '.join(SOURCES[tier])})",
            author="hrc-bench",
            code_permalink="hrc_bench/cobot_pick_place/datasets.py",
            description=f"The {phase} sub-task of {task_id}, {tier} tier: episodes of {', '.join(SOURCES[tier])} "
            "controllers with the card's train people.",
            requirements=[],
        )
        dataset.storage.update_metadata(
            {"hrc_bench": dataset_card(task_id, tier, phase, buffers, about, card, sitting)}
        )
        dataset.storage.update_episode_metadata(
            [{"source": a["source"], "human": a["human"], "success": a["success"]} for a in about]
        )
        env.close()
    return target


def card_of(dataset: Any) -> dict[str, Any]:
    """The dataset card stored with a dataset (empty if it has none)."""
    info = dataset.storage.metadata.get("hrc_bench")
    return info if isinstance(info, dict) else {}


def build_settings(task_id: str) -> dict[str, Any]:
    """The card's ``[datasets]`` settings a recording depends on (its sizes aside), as stored in a
    dataset card's ``build`` (JSON types: lists, not tuples)."""
    cfg = asdict(config(task_id))
    return {
        k: list(v) if isinstance(v, tuple) else v
        for k, v in cfg.items()
        if k not in ("phases", "tiers", "episodes")
    }


def stale_reason(dataset: Any, task_id: str, phase: str) -> str | None:
    """Why ``dataset`` is not one this hrc-bench trains ``task_id``'s ``phase`` on (``None``: it is):
    built for another env version or sub-task, at another data version (:data:`DATA_VERSION`) or
    with other ``[datasets]`` settings than the card's.

    The protocol revision is not checked: a revision that changes the evaluation only keeps the
    data (a revision that changes a recording changes the card's settings or the data version).
    """
    info = card_of(dataset)
    spec = dataset.env_spec
    built_for = None if spec is None else spec.id
    built_phase = None if spec is None else spec.kwargs.get("phase")
    if (built_for, built_phase) != (task_id, phase):
        return f"dataset {dataset.id} was built for {built_for} ({built_phase}), not {task_id} ({phase})"
    if info.get("format") != FORMAT or info.get("data_version") != DATA_VERSION:
        return (
            f"dataset {dataset.id} has dataset card format {info.get('format')!r}, data version "
            f"{info.get('data_version')!r}; this hrc-bench reads {FORMAT!r}, data version {DATA_VERSION}"
        )
    built = {k: v for k, v in dict(info.get("build") or {}).items() if k != "episodes"}
    wanted = build_settings(task_id)
    if built != wanted:
        differ = sorted(k for k in built.keys() | wanted.keys() if built.get(k) != wanted.get(k))
        said = ", ".join(f"{k} {built.get(k)!r} (the card: {wanted.get(k)!r})" for k in differ)
        return f"dataset {dataset.id} was built with other [datasets] settings: {said}"
    return None


def check_built_for(dataset: Any, task_id: str, phase: str) -> None:
    """Raise ``ValueError`` naming :func:`stale_reason` and the command that rebuilds it, unless
    ``dataset`` is current for ``task_id``'s ``phase``."""
    reason = stale_reason(dataset, task_id, phase)
    if reason is not None:
        raise ValueError(f"{reason}; rebuild it with `hrc-bench datasets build --task {task_id} --overwrite`")


def load(task_id: str, tier: str, phase: str, budget: str = "full") -> Any:
    """The Minari dataset a budget trains a sub-task's tier on (:func:`datasets_of`), checked
    against the env version, the data version and the card's settings (:func:`check_built_for`).

    A missing one raises :class:`DatasetMissingError`, a stale one ``ValueError``; both name the
    command that builds it.
    """
    import minari

    did = dataset_id(task_id, tier, phase, budget)
    if not (datasets_root() / did / "data").exists():
        raise DatasetMissingError(
            f"dataset {did} is not built under {datasets_root()}; build it with "
            f"`{build_command(task_id, tier, budget)}`"
        )
    dataset = minari.load_dataset(did)
    check_built_for(dataset, task_id, phase)
    return dataset


def verify(task_id: str, tier: str, phase: str, budget: str = "full") -> int:
    """Check a stored dataset equals a fresh deterministic build; return the number of episodes."""
    dataset = load(task_id, tier, phase, budget)
    did = dataset_id(task_id, tier, phase, budget)
    sitting = datasets_of(budget) == SITTING
    episodes = sitting_config(task_id).episodes[tier] if sitting else config(task_id).episodes
    if dataset.total_episodes != episodes:
        rebuild = build_command(task_id, tier, budget)
        raise ValueError(
            f"dataset {did} has {dataset.total_episodes} episodes, the card's build {episodes}; "
            f"rebuild it with `{rebuild} --overwrite`"
        )
    fresh, _ = _record(task_id, tier, phase, episodes)
    stored = list(dataset.iterate_episodes())
    return check_same_episodes(did, stored, fresh, build_command(task_id, tier, budget))


def cli(action: str, task_id: str, which: str, overwrite: bool, budget: str = "full") -> None:
    """``hrc-bench datasets build|verify --task HRC/CobotPickPlace-v0`` (``--tier``: a tier, both
    sub-tasks, or all; ``--budget sitting``: the sitting's datasets of the tier, or of every tier)."""
    cfg = config(task_id)
    tiers = list(cfg.tiers) if which == "all" else [which]
    for tier in tiers:
        dataset_id(task_id, tier, cfg.phases[0], budget)  # validates the tier and budget before any work
    sitting = datasets_of(budget) == SITTING
    for tier in tiers:
        if sitting and action == "build":  # a tier's pick and place datasets are built together
            try:
                paths = build_sitting(task_id, tier, overwrite=overwrite)
                for phase, path in zip(PHASES, paths, strict=True):
                    print(f"built {dataset_id(task_id, tier, phase, budget)} at {path}")
            except FileExistsError:
                print(
                    f"the {tier} sitting datasets: already built under {datasets_root()} (--overwrite rebuilds both)"
                )
        for phase in cfg.phases:
            did = dataset_id(task_id, tier, phase, budget)
            if action == "verify":
                print(f"{did}: {verify(task_id, tier, phase, budget)} episodes, identical to a fresh build")
                continue
            if sitting:
                print("  " + format_card(did, card_of(load(task_id, tier, phase, budget))))
                continue
            try:
                path = build(task_id, tier, phase, overwrite=overwrite)
                print(f"built {did} at {path}")
            except FileExistsError:
                print(f"{did}: already built at {datasets_root() / did} (--overwrite rebuilds it)")
            print("  " + format_card(did, card_of(load(task_id, tier, phase))))
