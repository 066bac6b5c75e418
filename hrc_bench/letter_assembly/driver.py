"""Reference-baseline runs: train, checkpoint, resume, evaluate under the protocol, write results.

A run of one algorithm on one task at one budget writes, under ``OUT/<algo>/<task>/<budget>/``:

- ``seed<k>/config.json``: resolved hyperparameters, budget, the exact command, the commit, and
  where it ran (``node``: host and Ray node id, :func:`hrc_bench.training.run_log.node`);
- ``seed<k>/checkpoint/``: model, replay buffer and progress, every few episodes (atomically);
  a killed run started again with the same command resumes from there (reseeded from the
  episode reached, so it is reproducible, but its later episodes differ from an uninterrupted run's)
  and says so on stderr (``dqfd seed 2: resumed from .../seed2/checkpoint at episode 150 of 300``);
- ``seed<k>/model.zip``, ``seed<k>/curve.json`` (per-episode training return, epsilon and
  greedy return per product), ``seed<k>/eval.json`` (the protocol's episode records and the
  resume points; a finished seed is reused, ``dqfd seed 2: finished earlier, reusing its results``);

and a results file for all seeds, ``OUT/submissions/<algo>_<task>_<budget>.json`` (none with
``write_results=False``: the seeds' folders only, for a later call with every seed to merge).
Its times: ``meta.wall_time_s`` is the training time summed over the seeds and every attempt
(each seed's ``curve.train_wall_time_s``, evaluation not included); ``training.elapsed_s`` is the
wall time of the command that wrote the file (this attempt: training, evaluation, reused seeds
read back); ``training.time`` says the same per seed, with this attempt's share and the resume points
(:mod:`hrc_bench.training.run_log`).
"""

from __future__ import annotations

import json
import shutil
import sys
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from hrc_bench.algos import model_class
from hrc_bench.cards import TaskCard, load_card, slug
from hrc_bench.evaluation.protocol import evaluate, git_commit, results_file, run_episode, sb3_policy
from hrc_bench.io import atomic_write_json
from hrc_bench.training import run_log
from hrc_bench.training.checkpoints import recover, save_checkpoint
from hrc_bench.training.hyperparams import load_hyperparams

METHOD_NAMES = {"dqfd": "DQfD", "dqn": "DQN"}
CHECKPOINT_EVERY = 10  # episodes


def greedy_returns(model: Any, env: gym.Env, products: tuple[str, ...]) -> list[float]:
    """Return of the greedy policy on each product with the env's (oracle) person."""
    policy = sb3_policy(model)
    return [run_episode(env, policy, seed=0, options={"product": p}).ret for p in products]


def episodes_to_convergence(greedy: list[list[float]], target: float) -> int | None:
    """First training episode after which the greedy policy scores ``target`` on every product, to the end.

    ``greedy[e]`` is measured after ``e`` training episodes (``greedy[0]`` right after pre-training).
    ``None`` if the last measurement is not perfect.
    """
    converged = None
    for e in range(len(greedy) - 1, -1, -1):
        if min(greedy[e]) >= target:
            converged = e
        else:
            break
    return converged


def _make_model(algo: str, hp: dict[str, Any], env: gym.Env, episodes: int, seed: int) -> Any:
    from hrc_bench.algos.dqfd import SequenceQExtractor, StudyEpsilonSchedule

    hp = dict(hp)
    extractor = hp.pop("features_extractor_kwargs", {})
    net_arch = hp.pop("net_arch", None)
    epsilon = dict(hp.pop("epsilon", {}))
    if "zero_at_fraction" in epsilon:
        # The study forces epsilon to 0 at episode 50 of 150; a budget tier keeps that fraction.
        epsilon["zero_at_episode"] = round(epsilon.pop("zero_at_fraction") * episodes)
    hp.pop("demonstrations_tier", None)
    hp.pop("pretrain", None)
    return model_class(algo)(
        "MlpPolicy",
        env,
        policy_kwargs={
            "features_extractor_class": SequenceQExtractor,
            "features_extractor_kwargs": extractor,
            **({} if net_arch is None else {"net_arch": list(net_arch)}),
        },
        episode_epsilon=StudyEpsilonSchedule(total_episodes=episodes, **epsilon),
        seed=seed,
        device="cpu",
        **hp,
    )


def train_seed(
    algo: str,
    card: TaskCard,
    task: str,
    seed: int,
    budget: str,
    run_dir: Path,
    human: str,
    progress: bool,
    override: dict[str, int] | None = None,
) -> dict[str, Any]:
    """Train one seed (resuming from its checkpoint), evaluate it, return its summary.

    The summary (``eval.json``): ``records``, ``curve`` and ``resumed_from`` (the resume points of
    every attempt, :func:`hrc_bench.training.run_log.resumed`). A resumed or reused seed says so on stderr.
    """
    import torch
    from tqdm.auto import tqdm

    from hrc_bench.algos.dqfd import train_episodes
    from hrc_bench.letter_assembly import datasets

    torch.set_num_threads(1)  # the study's setting: one core; also makes runs faster for this small net
    label = f"{algo} seed {seed}"
    done_file = run_dir / "eval.json"
    if done_file.exists():
        run_log.reused(label, done_file)
        return json.loads(done_file.read_text())

    hp = load_hyperparams(algo, task)
    budget_values = {**card.budget(budget).values, **(override or {})}
    episodes = budget_values["episodes"]
    config = {
        "algo": algo,
        "task": task,
        "seed": seed,
        "budget": budget,
        "budget_values": budget_values,
        "human": human,
        "hyperparameters": hp,
        "command": " ".join([Path(sys.executable).name, *sys.argv]),
        "commit": git_commit(),
        "node": run_log.node(),
    }
    atomic_write_json(run_dir / "config.json", config)

    env = gym.make(task, human=human)
    greedy_env = gym.make(task, human="oracle")
    products = tuple(env.unwrapped.products)  # type: ignore[attr-defined]
    ckpt = recover(run_dir / "checkpoint")
    start = time.perf_counter()
    cls = model_class(algo)
    from stable_baselines3.common.logger import configure

    if (ckpt / "progress.json").exists():
        progress_state = json.loads((ckpt / "progress.json").read_text())
        model = cls.load(ckpt / "model.zip", env=env, device="cpu")
        model.set_logger(configure(str(run_dir / "logs"), ["csv"]))
        model.load_replay_buffer(ckpt / "buffer.pkl")
        # Reseed from the point reached, so a resumed run is reproducible (though not the same
        # episodes as a run that was never interrupted: the env's generator state is not saved).
        model.set_random_seed(seed * 100_003 + progress_state["episodes"])
        elapsed = progress_state["wall_time_s"]
        done = progress_state["episodes"]
        point = run_log.resumed(label, ckpt, f"episode {done} of {episodes}", elapsed, episode=done)
        progress_state.setdefault("resumed_from", []).append(point)  # older checkpoints lack the list
    else:
        model = _make_model(algo, hp, env, episodes, seed)
        # Training metrics (train/loss, train/margin_loss, ...) go to the run folder, not SB3's temp dirs.
        model.set_logger(configure(str(run_dir / "logs"), ["csv"]))
        progress_state = {
            "episodes": 0,
            "returns": [],
            "epsilon": [],
            "greedy": [],
            "wall_time_s": 0.0,
            "resumed_from": [],
        }
        if algo == "dqfd":
            demos = datasets.demonstrations(
                task, hp.get("demonstrations_tier", "expert"), budget_values["demonstrations"]
            )
            model.add_demonstrations(**demos)
            model.pretrain(budget_values["pretrain_steps"])
        progress_state["greedy"].append(greedy_returns(model, greedy_env, products))
        elapsed = 0.0
    bar = tqdm(
        total=episodes,
        initial=progress_state["episodes"],
        desc=f"{algo} seed {seed}",
        unit="ep",
        disable=not progress,
        leave=False,
    )
    while progress_state["episodes"] < episodes:
        chunk = min(CHECKPOINT_EVERY, episodes - progress_state["episodes"])
        for _ in range(chunk):
            progress_state["epsilon"].append(float(model.episode_epsilon(model.completed_episodes)))
            train_episodes(model, 1)
            progress_state["returns"].append(float(model.ep_info_buffer[-1]["r"]))
            progress_state["greedy"].append(greedy_returns(model, greedy_env, products))
            progress_state["episodes"] += 1
            bar.update(1)
        progress_state["wall_time_s"] = elapsed + time.perf_counter() - start
        save_checkpoint(model, ckpt, progress_state)
    bar.close()
    wall = elapsed + time.perf_counter() - start

    model.save(run_dir / "model.zip")
    curve = {
        "returns": progress_state["returns"],
        "epsilon": progress_state["epsilon"],
        "greedy": progress_state["greedy"],
        "episodes_to_convergence": episodes_to_convergence(progress_state["greedy"], card.primary_max),
        "train_wall_time_s": round(wall, 3),
    }
    atomic_write_json(run_dir / "curve.json", curve)
    records = evaluate(sb3_policy(model), card, policy_id=algo, train_seed=seed, env_id=task)
    summary = {"records": records, "curve": curve, "resumed_from": progress_state["resumed_from"]}
    atomic_write_json(done_file, summary)
    shutil.rmtree(ckpt, ignore_errors=True)
    return summary


def train_and_evaluate(
    algo: str,
    task: str,
    seeds: list[int],
    budget: str = "smoke",
    out: Path = Path("runs"),
    human: str | None = None,
    progress: bool = True,
    publish: bool = False,
    override: dict[str, int] | None = None,
    write_results: bool = True,
) -> Path | None:
    """Train and evaluate ``algo`` on every seed; write and return the results file.

    The results file's time fields are the module docstring's (``meta.wall_time_s``,
    ``training.elapsed_s``, ``training.time``). ``write_results=False`` (``--train-only``): the
    seeds' run folders only, no results file (nor ``publish``); returns ``None``.
    """
    from tqdm.auto import tqdm

    card = load_card(task)
    model_class(algo)
    load_hyperparams(algo, task)  # fail before any work on a missing entry
    card.budget(budget)
    human = human or card.humans_for(task)[0][0]
    base = Path(out) / algo / slug(task) / budget
    start = time.perf_counter()
    per_seed, times = {}, {}
    for seed in tqdm(seeds, desc=f"{algo} {task} [{budget}]", unit="seed", disable=not progress):
        reused = (base / f"seed{seed}" / "eval.json").exists()
        per_seed[seed] = train_seed(
            algo, card, task, seed, budget, base / f"seed{seed}", human, progress, override
        )
        times[seed] = run_log.seed_time(
            per_seed[seed]["curve"]["train_wall_time_s"], per_seed[seed].get("resumed_from", []), reused
        )
    if not write_results:
        run_log.trained_only(algo, seeds, base)
        return None
    elapsed = time.perf_counter() - start  # this command's wall time (kept as training.elapsed_s)
    records = [r for s in seeds for r in per_seed[s]["records"]]
    convergence = {str(s): per_seed[s]["curve"]["episodes_to_convergence"] for s in seeds}
    results = results_file(
        records,
        method=METHOD_NAMES[algo],
        task=task,
        budget=budget,
        train_seeds=seeds,
        hyperparameters={
            **load_hyperparams(algo, task),
            "budget": {**card.budget(budget).values, **(override or {})},
            "human": human,
        },
        wall_time_s=sum(per_seed[s]["curve"]["train_wall_time_s"] for s in seeds),
        training={
            "episodes_to_convergence": convergence,
            "curves": {str(s): per_seed[s]["curve"] for s in seeds},
            "elapsed_s": round(elapsed, 3),
            "time": run_log.time_block(times, elapsed),
        },
        human_minutes=card.human_minutes_for(budget, algo),
    )
    name = f"{algo}_{slug(task)}_{budget}.json"
    path = atomic_write_json(Path(out) / "submissions" / name, results)
    if publish:
        atomic_write_json(Path("leaderboards") / "submissions" / name, results)
    returns = np.array([r["return"] for r in records])
    print(
        f"{algo} on {task} [{budget}], seeds {seeds}: mean return {returns.mean():.2f} over {len(records)} "
        f"episodes; episodes to convergence per seed {convergence}"
    )
    return path


TRAINS = ("dqfd", "dqn")
"""The algorithms ``hrc-bench train`` runs on this task (the card's ``[task] driver``)."""


def train_command(
    algo: str, task: str, seeds: list[int] | None, budget: str, out: Path, human: str | None, progress: bool
) -> list[Path]:
    """``hrc-bench train``'s entry for the task: DQfD or DQN on every seed (default 0-4); the results files."""
    if algo not in TRAINS:
        raise ValueError(f"{task} trains {', '.join(TRAINS)} (baselines/dqfd.py); got --algo {algo}")
    path = train_and_evaluate(
        algo=algo,
        task=task,
        seeds=seeds if seeds is not None else list(range(5)),
        budget=budget,
        out=out,
        human=human,
        progress=progress,
    )
    return [] if path is None else [path]
