"""Run a policy under a task card's evaluation protocol and produce per-episode records.

``evaluate(policy, card)`` is the only place where evaluation episodes are run: every
score, table and leaderboard row is computed from the records it returns.

Each evaluation episode is identified by ``(eval_seed, episode)``; its reset seed is derived
from that pair only, so every policy and every human profile meets the same worlds and the
same human noise (common random numbers).
"""

from __future__ import annotations

import contextlib
import platform
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from tqdm.auto import tqdm

import hrc_bench
from hrc_bench.cards import TaskCard, load_card
from hrc_bench.evaluation.seeding import episode_seed
from hrc_bench.results.schema import SCHEMA

__all__ = ["episode_seed"]  # re-exported: its home is hrc_bench.evaluation.seeding


@dataclass(frozen=True)
class EvalEpisode:
    """One evaluation episode of a protocol: which seed, person and condition (product, start...)."""

    eval_seed: int
    episode: int
    human: str
    product: Any
    """The value of the card's ``condition`` reset option (``None``: the task has none)."""

    @property
    def reset_seed(self) -> int:
        return episode_seed(self.eval_seed, self.episode)


def episodes(
    card: TaskCard,
    humans: tuple[str, ...] | None = None,
    products: tuple[Any, ...] | None = None,
) -> Iterator[EvalEpisode]:
    """The protocol's evaluation episodes: every eval seed x human x condition x repeat.

    ``humans`` defaults to the card's evaluation humans; ``products`` to the card's condition
    values (the products, the start poses, ...).
    """
    humans = eval_humans(card) if humans is None else humans
    if products is None:
        products = conditions(card)
    # Tasks with conditions evaluate each equally often; others have one unnamed condition.
    plan: tuple[Any, ...] = products or (None,)
    for eval_seed in card.eval_seeds:
        i = 0
        for human in humans:
            for product in plan:
                for _ in range(card.episodes_per_product):
                    yield EvalEpisode(eval_seed, i, human, product)
                    i += 1


def eval_humans(card: TaskCard, env_id: str | None = None) -> tuple[str, ...]:
    """Who is present in evaluation episodes: the card's ``eval_humans``, else its test profiles."""
    return card.evaluation_humans(env_id)


def conditions(card: TaskCard) -> tuple[Any, ...]:
    """The values of the card's condition option, each evaluated equally often."""
    if card.conditions is not None:
        return card.conditions
    return tuple(card.kwargs.get(card.condition + "s", ()))


def sb3_policy(model: Any) -> Callable[[Any], Any]:
    """Adapt a stable-baselines3 model to ``policy(obs) -> action``: ``model.predict(obs,
    deterministic=True)``'s action, computed the same way (:func:`sb3_predict`) at less cost."""

    def act(obs: Any) -> Any:
        return sb3_predict(model.policy, obs)

    return act


def sb3_predict(policy: Any, obs: Any) -> Any:
    """SB3's ``BasePolicy.predict(obs, deterministic=True)``, action only, without its per-call cost.

    SB3 puts the policy in evaluation mode on every call, walking all its modules (a third of the
    time of a small policy's step on one core); here it is done only when the policy is in training
    mode, as it is after a ``learn`` in between. The rest is SB3's own steps, so the action is the
    same, to the bit (``tests/test_protocol.py`` compares them for DQN, SAC, TD3 and TQC).
    """
    import torch
    from gymnasium import spaces

    if policy.training:
        policy.set_training_mode(False)
    tensor, vectorized = policy.obs_to_tensor(obs)
    with torch.no_grad():
        actions = policy._predict(tensor, deterministic=True)
    actions = actions.cpu().numpy().reshape((-1, *policy.action_space.shape))
    if isinstance(policy.action_space, spaces.Box):
        if policy.squash_output:
            actions = policy.unscale_action(actions)
        else:
            actions = np.clip(actions, policy.action_space.low, policy.action_space.high)
    return actions if vectorized else actions.squeeze(axis=0)


@dataclass
class Episode:
    """One rolled-out episode: its return and length, the last info, and the trajectory."""

    ret: float
    length: int
    info: dict[str, Any]
    actions: list[Any]  # ints for discrete actions, float arrays otherwise
    observations: list[Any]  # length + 1: the reset observation, then one per step
    rewards: list[float]
    terminations: list[bool]
    truncations: list[bool]


def run_episode(env: gym.Env, policy: Any, seed: int, options: dict[str, Any] | None = None) -> Episode:
    """Roll out one episode of ``policy`` from ``reset(seed=seed, options=options)``."""
    if hasattr(policy, "reset"):
        policy.reset(seed)
    privileged = getattr(policy, "privileged", False)
    obs, info = env.reset(seed=seed, options=options)
    ep = Episode(0.0, 0, info, [], [obs], [], [], [])
    while True:
        action = policy(obs, env=env.unwrapped) if privileged else policy(obs)
        ep.actions.append(logged(action))
        obs, reward, terminated, truncated, ep.info = env.step(action)
        ep.observations.append(obs)
        ep.rewards.append(float(reward))
        ep.terminations.append(bool(terminated))
        ep.truncations.append(bool(truncated))
        ep.ret += float(reward)
        ep.length += 1
        if terminated or truncated:
            return ep


def evaluate(
    policy: Any,
    card: TaskCard | str,
    *,
    policy_id: str,
    train_seed: int | None = None,
    humans: tuple[str, ...] | None = None,
    env_id: str | None = None,
    progress: bool = False,
    rollout: Callable[[str, list[EvalEpisode]], list[Rolled]] | None = None,
) -> list[dict[str, Any]]:
    """Evaluate ``policy`` under the protocol; return one flat record per episode.

    ``rollout(env_id, plan)``, if given, runs the plan's episodes instead of this process (what
    ``hrc-bench evaluate --address`` spreads over a Ray cluster, :func:`rollouts` on each part):
    each episode is reset from its own seed, so the records do not depend on where it ran.

    ``humans`` defaults to the card's evaluation humans (its held-out test profiles unless it
    names ``eval_humans``); ``env_id`` to the card's task. A policy with ``batched = True``
    and an ``act_batch`` method has all the episodes run side by side and acts on a batch of
    observations per step (a network's forward pass then serves every episode at once). The
    records are those of one by one as long as ``act_batch`` gives each observation the action
    the policy gives it alone (the CNN's argmax does; a network's float actions may differ in
    their last bits with the batch size, so such policies stay one by one).
    """
    card = load_card(card) if isinstance(card, str) else card
    env_id = env_id or card.id
    card = card.for_id(env_id)  # a variant's own revision and reset options
    probe = gym.make(env_id)
    # A variant may have its own products.
    products = getattr(probe.unwrapped, card.condition + "s", None) if card.conditions is None else None
    probe.close()
    humans = eval_humans(card, env_id) if humans is None else humans
    plan = list(episodes(card, humans, None if products is None else tuple(products)))
    if rollout is not None:
        rolled = rollout(env_id, plan)
    else:
        rolled = rollouts(env_id, plan, policy, card, progress=progress, policy_id=policy_id)
    if len(rolled) != len(plan):
        raise RuntimeError(f"the rollout returned {len(rolled)} episodes for a plan of {len(plan)}")
    records = []
    for ep, (ret, length, info, actions) in zip(plan, rolled, strict=True):
        record = episode_record(
            card, env_id, ep, policy_id, train_seed, ret, length, info.get("is_success", False)
        )
        for metric in (card.primary_metric, *card.secondary_metrics):
            if metric not in record and metric in info:
                record[metric] = info[metric]
        record.update(action_log(actions))
        records.append(record)
    return records


Rolled = tuple[float, int, dict[str, Any], list[Any]]
"""One episode's return, length, last info and actions."""


def rollouts(
    env_id: str, plan: list[EvalEpisode], policy: Any, card: TaskCard, *, progress: bool, policy_id: str
) -> list[Rolled]:
    """The plan's episodes with ``policy``: side by side for a batched policy, else one by one."""
    if getattr(policy, "batched", False):
        return _run_lockstep(env_id, plan, policy, card, progress=progress, policy_id=policy_id)
    return _run_one_by_one(env_id, plan, policy, card, progress=progress, policy_id=policy_id)


def _options(card: TaskCard, ep: EvalEpisode) -> dict[str, Any] | None:
    return card.episode_options(ep.product)


def _run_one_by_one(
    env_id: str, plan: list[EvalEpisode], policy: Any, card: TaskCard, *, progress: bool, policy_id: str
) -> list[Rolled]:
    envs: dict[str, gym.Env] = {}
    rolled = []
    for ep in tqdm(plan, desc=f"evaluate {policy_id}", disable=None if progress else True, unit="ep"):
        if ep.human not in envs:
            envs[ep.human] = gym.make(env_id, human=ep.human)
        episode = run_episode(envs[ep.human], policy, ep.reset_seed, _options(card, ep))
        rolled.append((episode.ret, episode.length, episode.info, episode.actions))
    for env in envs.values():
        env.close()
    return rolled


def _run_lockstep(
    env_id: str, plan: list[EvalEpisode], policy: Any, card: TaskCard, *, progress: bool, policy_id: str
) -> list[Rolled]:
    """All episodes of the plan side by side, one env each; the policy acts on all at once.

    For a policy with ``batched = True``: ``policy.act_batch(observations)`` maps a stacked
    batch of observations to one action each, and is stateless (no ``reset``). Each episode
    meets exactly what it would one by one: its own env, reset seed and actions.
    """
    envs = [gym.make(env_id, human=ep.human) for ep in plan]
    obs = [
        env.reset(seed=ep.reset_seed, options=_options(card, ep))[0]
        for env, ep in zip(envs, plan, strict=True)
    ]
    rets = [0.0] * len(plan)
    infos: list[dict[str, Any]] = [{} for _ in plan]
    actions: list[list[Any]] = [[] for _ in plan]
    active = list(range(len(plan)))
    bar = tqdm(total=len(plan), desc=f"evaluate {policy_id}", disable=None if progress else True, unit="ep")
    while active:
        chosen = policy.act_batch(np.stack([obs[i] for i in active]))
        still = []
        for i, action in zip(active, chosen, strict=True):
            actions[i].append(logged(action))
            obs[i], reward, terminated, truncated, infos[i] = envs[i].step(action)
            rets[i] += float(reward)
            if terminated or truncated:
                envs[i].close()
                bar.update()
            else:
                still.append(i)
        active = still
    bar.close()
    return [(rets[i], len(actions[i]), infos[i], actions[i]) for i in range(len(plan))]


def episode_record(
    card: TaskCard,
    env_id: str,
    ep: EvalEpisode,
    policy_id: str,
    train_seed: int | None,
    ret: float,
    length: int,
    success: Any,
) -> dict[str, Any]:
    """The keys every episode record has (``scoring.REQUIRED_KEYS`` and the condition); metrics follow."""
    return {
        "task": env_id,
        "task_version": card.version,
        "protocol_revision": card.revision,
        "policy": policy_id,
        "train_seed": train_seed,
        "eval_seed": ep.eval_seed,
        "human": ep.human,
        "episode": ep.episode,
        card.condition: ep.product,
        "return": ret,
        "length": length,
        "success": bool(success),
    }


def logged(action: Any) -> Any:
    """An action as an episode keeps it: an int for a discrete action, else a copy of the array."""
    a = np.asarray(action)
    return int(a) if a.ndim == 0 and a.dtype.kind in "iub" else a.copy()


def action_log(actions: list[Any]) -> dict[str, Any]:
    """The record fields that let ``hrc-bench verify`` replay an episode: its actions, as JSON.

    Discrete actions are a list of ints; array actions a list of lists of numbers, with their
    dtype in ``action_dtype`` (replayed as that dtype, so float32 arithmetic in an env gives
    the same bits; float32 values are exact as JSON doubles).
    """
    if all(isinstance(a, int) for a in actions):
        return {"actions": list(actions)}
    arrays = [np.asarray(a) for a in actions]
    return {"actions": [a.tolist() for a in arrays], "action_dtype": str(arrays[0].dtype)}


def git_commit(cwd: str | Path | None = None) -> str | None:
    """The checkout's commit (of this package's by default), with ``-dirty`` when tracked files differ from it.

    The published results under ``leaderboards/`` do not count: publishing one file must not mark the next.

    ``None`` outside a git checkout.
    """
    where = Path(__file__).resolve().parent if cwd is None else Path(cwd)
    try:
        # Generous timeouts: on a loaded machine git can take seconds, and a known commit must not
        # come out as None.
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"], capture_output=True, text=True, timeout=30, cwd=where, check=False
        )
        commit = out.stdout.strip()
        if not commit or out.returncode != 0:
            return None
    except (OSError, subprocess.SubprocessError):
        return None
    try:
        changed = subprocess.run(
            ["git", "diff", "--quiet", "HEAD", "--", ":(top)", ":(top,exclude)leaderboards"],
            capture_output=True,
            timeout=60,
            cwd=where,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return f"{commit}-dirty"  # the tree could not be compared: it is not claimed to be clean
    return f"{commit}-dirty" if changed.returncode != 0 else commit


def package_versions() -> dict[str, str]:
    versions = {"hrc-bench": hrc_bench.__version__, "python": platform.python_version()}
    for name in ("gymnasium", "numpy", "torch", "stable-baselines3", "minari", "scipy"):
        with contextlib.suppress(metadata.PackageNotFoundError):
            versions[name] = metadata.version(name)
    return versions


def results_file(
    records: list[dict[str, Any]],
    *,
    method: str,
    task: str,
    budget: str,
    train_seeds: list[int],
    hyperparameters: dict[str, Any] | None = None,
    wall_time_s: float | None = None,
    training: dict[str, Any] | None = None,
    human_minutes: float | None = None,
) -> dict[str, Any]:
    """A results file (metadata plus episode records), as ``hrc-bench score`` and leaderboards read it.

    ``wall_time_s`` (``meta.wall_time_s``, s) is what the records cost: a trained baseline gives
    its training time summed over seeds and over every attempt (evaluation not included; the
    same as ``training.time.train_time_total_s``, see :mod:`hrc_bench.training.run_log`), ``hrc-bench
    evaluate`` and the reference policies the evaluation's wall time. ``human_minutes``
    (``training.human_minutes``) is the person's time the training used, at the study's pace (a
    reference method's is its task card's ``[protocol.human_minutes]``); ``None`` leaves it out.
    """
    training = dict(training or {})
    if human_minutes is not None:
        training["human_minutes"] = round(float(human_minutes), 2)
    return {
        "schema": SCHEMA,
        "meta": {
            "method": method,
            "task": task,
            "budget": budget,
            "train_seeds": list(train_seeds),
            "hyperparameters": hyperparameters or {},
            "packages": package_versions(),
            "commit": git_commit(),
            "command": " ".join(sys.argv),
            "hardware": hardware(),
            "wall_time_s": None if wall_time_s is None else round(wall_time_s, 3),
            "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        },
        "records": records,
        "training": training,
    }


def hardware(cpuinfo: str | None = None) -> str:
    """The machine a file was made on: architecture, CPUs, and on Linux the CPU's model and vector
    level, e.g. ``x86_64, 2 CPUs, AMD EPYC, AVX2``.

    Training's floating point depends on the vector level (numpy and torch pick their kernels by
    it), so the same seed can train other weights on an AVX-512 machine than on an AVX2 one; the
    level in the file says which. ``cpuinfo``: ``/proc/cpuinfo``'s text (read when None; absent
    off Linux).
    """
    text = cpuinfo
    if text is None:
        with contextlib.suppress(OSError):
            text = Path("/proc/cpuinfo").read_text(errors="replace")
    parts = [f"{platform.machine()} {platform.processor() or ''}".strip(), f"{_cpus()} CPUs"]
    fields: dict[str, str] = {}
    for line in (text or "").splitlines():
        key, sep, value = line.partition(":")
        if sep and key.strip() not in fields:
            fields[key.strip()] = value.strip()
    if fields.get("model name"):
        parts.append(fields["model name"])
    flags = set(fields.get("flags", "").split())
    vector = (("avx512f", "AVX-512"), ("avx2", "AVX2"), ("avx", "AVX"))
    levels = [name for flag, name in vector if flag in flags]
    parts += levels[:1]  # the highest
    return ", ".join(parts)


def _cpus() -> int:
    import os

    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
