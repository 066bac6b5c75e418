"""The CobotPickPlace offline baselines' driver (``baselines/cql_sac.py`` parses its arguments and calls
it): CQL-SAC, SAC offline and behaviour cloning on a dataset tier, pick and place trained apart
with an evaluation per epoch, checkpoints and resume, the chained policy under the protocol, the
results file. The run folders and results files are ``baselines/cql_sac.py``'s docstring's."""

from __future__ import annotations

import json
import shutil
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.logger import KVWriter, Logger

from hrc_bench.evaluation.seeding import epoch_seed
from hrc_bench.training import run_log
from hrc_bench.training.checkpoints import commit_checkpoint, recover

METHODS = {"cql_sac": "CQL-SAC", "sac": "SAC offline", "bc": "Behaviour cloning"}
SUB_TASKS = ("pick", "place")
CURVE_SEED = 2000
"""Curve episode ``i`` resets with ``episode_seed(CURVE_SEED, i)``; the protocol's eval seeds are 1000-1002."""

Policy = Callable[[np.ndarray], np.ndarray]


def placing(obs: np.ndarray) -> bool:
    """The block is picked: the desired object position (13-15) has switched to the target (10-12)."""
    o = np.asarray(obs)
    # np.allclose(rtol=0, atol=1e-6) at a tenth of its cost (it is asked on every step of the chain)
    return bool(np.all(np.abs(o[13:16] - o[10:13]) <= 1e-6))


class ChainedPolicy:
    """The pick policy until the block is picked (:func:`placing`), then the place policy."""

    def __init__(self, pick: Policy, place: Policy) -> None:
        self.pick, self.place = pick, place

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.place(obs) if placing(obs) else self.pick(obs)


class EpochLog(KVWriter):
    """Keeps what the SB3 logger dumped last (an epoch's mean training losses), for the curve."""

    def __init__(self) -> None:
        self.values: dict[str, float] = {}

    def write(self, key_values: dict[str, Any], key_excluded: dict[str, Any], step: int = 0) -> None:
        self.values = {k: float(v) for k, v in key_values.items() if k.startswith("train/")}


def curve_point(
    policy: Policy, task: str, phase: str, humans: tuple[str, ...], episodes: int
) -> dict[str, float]:
    """Success share and mean return of ``policy`` on the curve episodes of one sub-task."""
    from hrc_bench.evaluation.protocol import episode_seed, run_episode

    envs: dict[str, gym.Env] = {}
    success, returns = [], []
    for i in range(episodes):
        human = humans[i % len(humans)]
        if human not in envs:
            envs[human] = gym.make(task, phase=phase, human=human)
        ep = run_episode(envs[human], policy, episode_seed(CURVE_SEED, i))
        success.append(bool(ep.info["is_success"]))
        returns.append(ep.ret)
    for env in envs.values():
        env.close()
    return {"eval_success": float(np.mean(success)), "eval_return": float(np.mean(returns))}


def selection_key(point: dict[str, float]) -> tuple[float, float]:
    """What ranks the curve points: success share, plus the chain's where it was measured; then return.

    The place sub-task's and the chain's success shares count alike, as the protocol's TSR counts
    the place and the chain conditions alike; the tie-break is the sub-task's mean return.
    """
    return round(point["eval_success"] + point.get("chain_success", 0.0), 9), point["eval_return"]


def train_phase(
    algo: str,
    task: str,
    hp: dict[str, Any],
    budget: dict[str, int],
    tier: str,
    phase: str,
    seed: int,
    folder: Path,
    progress: bool = True,
    pick: Policy | None = None,
    budget_name: str = "full",
) -> tuple[Policy, dict[str, Any]]:
    """Train one sub-policy offline (resuming from its checkpoint); return it and its summary.

    It trains on the datasets of the card's budget ``budget_name`` (``sitting``: its own; ``smoke``
    and ``full``: the full ones), for ``budget``'s gradient steps.

    With ``pick`` (the trained pick sub-policy) and a budget's ``chain_eval_episodes``, each place
    epoch is also scored on that many chain episodes (``pick`` then this place sub-policy), and the
    epoch kept is the one whose two success shares add up highest (:func:`selection_key`).
    """
    import torch
    from tqdm.auto import tqdm

    from hrc_bench.algos.cql_sac import CQLSAC, make_cql_sac
    from hrc_bench.algos.offline import (
        BehaviourCloning,
        fill_replay_buffer,
        load_offline_data,
        train_offline,
        transitions_from_minari,
    )
    from hrc_bench.cards import load_card
    from hrc_bench.cobot_pick_place import datasets as cobot_datasets
    from hrc_bench.evaluation.protocol import sb3_policy
    from hrc_bench.io import atomic_write_csv, atomic_write_json

    torch.set_num_threads(1)  # small networks: one thread is fastest, and the budget is set for one core
    env = gym.make(task, phase=phase)
    suffix = ".pt" if algo == "bc" else ".zip"
    done_file, ckpt = folder / "done.json", recover(folder / "checkpoint")

    def trained() -> Policy:
        if algo == "bc":
            return BehaviourCloning.load(folder / "model.pt", env.observation_space, env.action_space)
        return sb3_policy(CQLSAC.load(folder / "model.zip", device="cpu"))

    label = f"{algo} seed {seed} {phase}"
    if done_file.exists():
        run_log.reused(label, done_file)
        return trained(), json.loads(done_file.read_text())

    total, epoch, n_eval = budget[f"{phase}_gradient_steps"], budget["epoch_steps"], budget["eval_episodes"]
    n_chain = int(budget.get("chain_eval_episodes", 0)) if phase == "place" and pick is not None else 0
    if algo == "bc":
        total = min(total, hp["bc"]["gradient_steps"])
    humans = load_card(task).humans_for(task)[0]
    dataset = cobot_datasets.load(task, tier, phase, budget_name)
    resuming = (ckpt / "progress.json").exists()
    state: dict[str, Any] = (
        json.loads((ckpt / "progress.json").read_text())
        if resuming
        else {"gradient_steps": 0, "curve": [], "resumed_from": []}
    )
    if resuming:
        done = state["gradient_steps"]
        point = run_log.resumed(
            label,
            ckpt,
            f"gradient step {done} of {total} (epoch {len(state['curve'])})",
            state.get("wall_time_s", 0.0),
            gradient_steps=done,
            epoch=len(state["curve"]),
        )
        state.setdefault("resumed_from", []).append(point)  # older checkpoints lack the list
    log = EpochLog()
    learner: Any
    if algo == "bc":
        bc_hp = hp["bc"]
        transitions = transitions_from_minari(dataset, env)
        buffer = ReplayBuffer(
            len(transitions.observations), env.observation_space, env.action_space, device="cpu", n_envs=1
        )
        fill_replay_buffer(buffer, transitions)
        if resuming:
            learner = BehaviourCloning.load(ckpt / "model.pt", env.observation_space, env.action_space)
        else:
            learner = BehaviourCloning(
                env.observation_space,
                env.action_space,
                bc_hp["net_arch"],
                bc_hp["loss"],
                seed=seed,
                normalize=bc_hp.get("normalize", True),
            )
        act: Policy = learner
    else:
        if resuming:
            learner = CQLSAC.load(ckpt / "model.zip", env=env, device="cpu")
        else:
            learner = make_cql_sac(hp, env, seed, cql=algo == "cql_sac", device="cpu", buffer_size=1)
        load_offline_data(learner, dataset)  # the same transitions, in the same order, as before a kill
        learner.set_logger(Logger(folder=None, output_formats=[log]))
        act = sb3_policy(learner)
    start = time.perf_counter()
    elapsed = float(state.get("wall_time_s", 0.0))
    bar = tqdm(
        total=total,
        initial=state["gradient_steps"],
        desc=f"{algo} seed {seed} {phase}",
        unit="step",
        disable=not progress,
        leave=False,
    )
    while state["gradient_steps"] < total:
        done = state["gradient_steps"]
        chunk = min(epoch, total - done)
        if algo == "bc":
            losses = learner.fit(
                buffer, chunk, bc_hp["batch_size"], bc_hp["learning_rate"], seed=epoch_seed(seed, done)
            )
            train = {"train/bc_loss": float(np.mean(losses))}
        else:
            train_offline(learner, chunk, epoch_length=chunk, total_gradient_steps=total)
            train = dict(log.values)
        state["gradient_steps"] = done + chunk
        point = curve_point(act, task, phase, humans, n_eval)
        if n_chain:
            assert pick is not None
            chain = curve_point(ChainedPolicy(pick, act), task, "pick_and_place", humans, n_chain)
            point |= {"chain_success": chain["eval_success"], "chain_return": chain["eval_return"]}
        state["wall_time_s"] = round(elapsed + time.perf_counter() - start, 3)
        state["curve"].append(
            {"epoch": len(state["curve"]) + 1, "gradient_steps": done + chunk, **point, **train,
             "wall_time_s": state["wall_time_s"]}
        )  # fmt: skip
        best = state.get("best")
        improved = best is None or selection_key(point) > selection_key(best)
        if improved:  # the sub-policy kept: the best point so far (successes, return; earlier on a tie)
            state["best"] = {"epoch": len(state["curve"]), "gradient_steps": done + chunk, **point}

        def write(new: Path, improved: bool = improved) -> None:
            learner.save(new / f"model{suffix}")
            if improved:
                shutil.copyfile(new / f"model{suffix}", new / f"best{suffix}")

        commit_checkpoint(ckpt, write, state, keep=[f"best{suffix}"])  # whole, or the last one kept
        atomic_write_csv(folder / "curve.csv", state["curve"])
        bar.set_postfix(success=f"{point['eval_success']:.2f}", ret=f"{point['eval_return']:.2f}")
        bar.update(chunk)
    bar.close()
    shutil.copyfile(ckpt / f"best{suffix}", folder / f"model{suffix}")
    act = trained()
    summary = {
        "phase": phase,
        "dataset": dataset.id,
        "gradient_steps": state["gradient_steps"],
        "selected": state["best"],
        "train_wall_time_s": state.get("wall_time_s", 0.0),
        "resumed_from": state["resumed_from"],
        "curve": state["curve"],
    }
    atomic_write_json(done_file, summary)
    shutil.rmtree(ckpt, ignore_errors=True)
    env.close()
    return act, summary


def run_seed(
    algo: str, task: str, tier: str, seed: int, budget: str, run_dir: Path, progress: bool = True
) -> dict[str, Any]:
    """Train both sub-policies of one seed, chain them, evaluate under the protocol (or reuse a finished run)."""
    from hrc_bench.cards import load_card
    from hrc_bench.cobot_pick_place import datasets as cobot_datasets
    from hrc_bench.evaluation.protocol import evaluate, git_commit
    from hrc_bench.io import atomic_write_json
    from hrc_bench.training.hyperparams import load_hyperparams

    done_file = run_dir / "eval.json"
    card = load_card(task)
    hp = load_hyperparams("cql_sac", task)
    values = card.budget(budget).values
    if done_file.exists():
        label = f"{algo} seed {seed}"
        run_log.reused(label, done_file)
        summary = dict(json.loads(done_file.read_text()))
        was = run_log.stale_revisions(summary["records"], card.revision)
        if was:  # finished under an older protocol revision: test its sub-policies again
            pick, _ = train_phase(algo, task, hp, values, tier, "pick", seed, run_dir / "pick", False)
            place, _ = train_phase(algo, task, hp, values, tier, "place", seed, run_dir / "place", False)
            summary["records"] = evaluate(
                ChainedPolicy(pick, place),
                card.evaluated_at(budget),
                policy_id=algo,
                train_seed=seed,
                progress=progress,
            )
            run_log.retested(label, summary, was, card.revision, git_commit())
            atomic_write_json(done_file, summary)
        return summary
    datasets = {phase: cobot_datasets.load(task, tier, phase, budget) for phase in SUB_TASKS}
    config = {
        "algo": algo,
        "task": task,
        "dataset": tier,
        "seed": seed,
        "budget": budget,
        "budget_values": values,
        "hyperparameters": hp["bc"] if algo == "bc" else {k: v for k, v in hp.items() if k != "bc"},
        "cql": algo == "cql_sac",
        "datasets": {phase: {"id": d.id, "card": cobot_datasets.card_of(d)} for phase, d in datasets.items()},
        "command": " ".join([Path(sys.executable).name, *sys.argv]),
        "commit": git_commit(),
        "node": run_log.node(),
    }
    atomic_write_json(run_dir / "config.json", config)
    policies: dict[str, Policy] = {}
    phases: dict[str, dict[str, Any]] = {}
    this_attempt = 0.0  # training time of this attempt: a sub-task finished earlier adds 0
    for phase in SUB_TASKS:  # pick first: the place epochs are also scored chained after it
        reused = (run_dir / phase / "done.json").exists()
        policies[phase], phases[phase] = train_phase(
            algo, task, hp, values, tier, phase, seed, run_dir / phase, progress, policies.get("pick"), budget
        )
        if not reused:
            done = phases[phase]
            this_attempt += run_log.this_attempt_s(done["train_wall_time_s"], done.get("resumed_from", []))
    chained = ChainedPolicy(policies["pick"], policies["place"])
    # a tier may evaluate fewer episodes than the protocol (smoke's episodes_per_condition)
    records = evaluate(chained, card.evaluated_at(budget), policy_id=algo, train_seed=seed, progress=progress)
    summary = {
        "records": records,
        "phases": phases,
        "train_wall_time_s": round(sum(p["train_wall_time_s"] for p in phases.values()), 3),
        "resumed_from": [
            {"phase": p, **point} for p in SUB_TASKS for point in phases[p].get("resumed_from", [])
        ],
        "train_time_this_attempt_s": round(this_attempt, 3),  # of the attempt that finished the seed
    }
    atomic_write_json(done_file, summary)
    return summary


def run(
    algo: str,
    task: str,
    tier: str,
    seeds: list[int],
    budget: str,
    out: Path,
    progress: bool = True,
    publish: bool = False,
    write_results: bool = True,
) -> Path | None:
    """Train and evaluate ``algo`` on every seed; write and return the results file.

    ``write_results=False`` (``--train-only``): the seeds' run folders only, no results file; ``None``.
    """
    import torch
    from tqdm.auto import tqdm

    from hrc_bench.cards import load_card, slug
    from hrc_bench.cobot_pick_place import datasets as cobot_datasets
    from hrc_bench.evaluation.protocol import results_file
    from hrc_bench.io import atomic_write_json
    from hrc_bench.training.hyperparams import load_hyperparams

    torch.set_num_threads(1)  # small networks: one thread is fastest, and the budget is set for one core
    card = load_card(task)
    card.budget(budget)
    hp = load_hyperparams("cql_sac", task)
    datasets = {phase: cobot_datasets.load(task, tier, phase, budget) for phase in SUB_TASKS}  # fail early
    base = out / algo / slug(task) / tier / budget
    start = time.perf_counter()
    per_seed, times = {}, {}
    for seed in tqdm(seeds, desc=f"{algo} {task} [{tier}, {budget}]", unit="seed", disable=not progress):
        reused = (base / f"seed{seed}" / "eval.json").exists()
        per_seed[seed] = run_seed(algo, task, tier, seed, budget, base / f"seed{seed}", progress)
        s = per_seed[seed]
        times[seed] = run_log.seed_time(
            s["train_wall_time_s"], s.get("resumed_from", []), reused, s.get("train_time_this_attempt_s")
        )
    if not write_results:
        run_log.trained_only(algo, seeds, base)
        return None
    elapsed = time.perf_counter() - start  # this command's wall time (kept as training.elapsed_s)
    records = [r for s in seeds for r in per_seed[s]["records"]]
    training = {
        "gradient_steps": {p: per_seed[seeds[0]]["phases"][p]["gradient_steps"] for p in SUB_TASKS},
        "curves": {str(s): {p: per_seed[s]["phases"][p]["curve"] for p in SUB_TASKS} for s in seeds},
        "chaining": "pick policy until observation 13-15 (desired object position) equals 10-12 (target)",
        "elapsed_s": round(elapsed, 3),
        "time": run_log.time_block(times, elapsed),
    }
    if cobot_datasets.datasets_of(budget) == cobot_datasets.SITTING:  # smoke's and full's files are as before
        training["datasets"] = {  # steps_drawn: the env steps the person was there for (discarded draws too)
            p: {"id": d.id, "episodes": d.total_episodes, **cobot_datasets.card_of(d)["sitting"]}
            for p, d in datasets.items()
        }
    results = results_file(
        records,
        method=f"{METHODS[algo]} ({tier} data)",
        task=task,
        budget=budget,
        train_seeds=seeds,
        hyperparameters={
            **(hp["bc"] if algo == "bc" else {k: v for k, v in hp.items() if k != "bc"}),
            "cql": algo == "cql_sac",
            "dataset": tier,
            "train_humans": list(card.humans_for(task)[0]),  # the datasets' people and the curve episodes'
            "budget": card.budget(budget).values,
        },
        wall_time_s=sum(per_seed[s]["train_wall_time_s"] for s in seeds),
        training=training,
        # the card's minutes are the reference datasets' (the mixed tier's recording); others unrecorded
        human_minutes=card.human_minutes_for(budget, algo) if tier == "mixed" else None,
    )
    name = f"{algo}_{tier}_{slug(task)}_{budget}.json"
    path = atomic_write_json(out / "submissions" / name, results)
    if publish:
        atomic_write_json(Path("leaderboards") / "submissions" / name, results)
    tsr = {
        phase: float(np.mean([r["success"] for r in records if r[card.condition] == phase]))
        for phase in card.conditions or ()
    }
    print(
        f"{algo} on {task} [{tier} data, {budget}], seeds {seeds}: TSR "
        + ", ".join(f"{p} {v:.3f}" for p, v in tsr.items())
        + f" over {len(records)} episodes; training {results['meta']['wall_time_s']:.0f} s"
    )
    return path


def train_command(
    algo: str, task: str, seeds: list[int] | None, budget: str, out: Path, human: str | None, progress: bool
) -> list[Path]:
    """``hrc-bench train``'s entry for the task (the card's ``[task] driver``): CQL-SAC, SAC offline
    or behaviour cloning on the ``mixed`` datasets (baselines/cql_sac.py), on every seed (default 0-4).
    The datasets' people are the card's; ``human`` is refused."""
    if algo not in METHODS:
        raise ValueError(f"{task} trains {', '.join(METHODS)} (baselines/cql_sac.py); got --algo {algo}")
    if human is not None:
        raise ValueError(f"{task} learns offline from its datasets' people; --human is not an option here")
    path = run(algo, task, "mixed", seeds if seeds is not None else list(range(5)), budget, out, progress)
    return [] if path is None else [path]
