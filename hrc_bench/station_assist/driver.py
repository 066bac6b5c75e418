"""The StationAssist CNN baseline's driver (``baselines/cnn.py`` parses its arguments and calls it):
train a seed on the auto-labelled demonstrations with checkpoints and resume, report the study's
accuracy table, evaluate the CNN in closed loop under the protocol, write the results file; the
reference policies' rows. The run folders and results files are ``baselines/cnn.py``'s docstring's."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from hrc_bench.training import run_log
from hrc_bench.training.arguments import UsageError, parse_seeds

REFERENCES = {
    "hold": "Always hold (the robot never moves)",
    "random": "Random policy",
    "oracle": "Oracle that knows the person's plan",
}


def _accuracies(model: Any, demos: dict[str, Any], split: dict[str, list[str]]) -> dict[str, float]:
    from hrc_bench.station_assist.cnn import predict

    out = {}
    for role, names in split.items():
        images = np.concatenate([demos[n].images for n in names])
        pred = predict(model, images)
        out[role] = float(np.mean(pred == np.concatenate([demos[n].labels for n in names])))
        out[f"{role}_truth"] = float(np.mean(pred == np.concatenate([demos[n].truth for n in names])))
    return out


def train_seed(
    task: str,
    card: Any,
    seed: int,
    budget: str,
    hp: dict[str, Any],
    split: dict[str, list[str]],
    demos: dict[str, Any],
    run_dir: Path,
    tag: str,
    progress: bool,
    weights: np.ndarray | None = None,
) -> dict[str, Any]:
    """Train one seed (resuming from its checkpoint), measure accuracy, evaluate in closed loop.

    ``weights``: the training images' loss weights (:func:`hazard_weights`), ``None`` for the plain mean.
    """
    import torch
    from tqdm.auto import tqdm

    from hrc_bench.evaluation.protocol import evaluate, git_commit
    from hrc_bench.io import atomic_write_json
    from hrc_bench.station_assist.cnn import CNNConfig, CNNPolicy, save_model, train

    def closed_loop(model: Any) -> tuple[list[dict[str, Any]], float]:
        """The protocol's closed-loop episodes and their wall time (s); a tier may evaluate fewer
        episodes than the protocol (smoke's eval_seeds)."""
        start = time.perf_counter()
        records = evaluate(
            CNNPolicy(model),
            card.evaluated_at(budget),
            policy_id=f"cnn-{tag}",
            train_seed=seed,
            env_id=task,
            progress=progress,
        )
        return records, round(time.perf_counter() - start, 3)

    label = f"cnn {tag} seed {seed}"
    done = run_dir / "eval.json"
    if done.exists():
        run_log.reused(label, done)
        summary = json.loads(done.read_text())
        was = run_log.stale_revisions(summary["records"], card.revision)
        if was:  # the card's evaluation changed since: the closed loop again, from the saved model
            from hrc_bench.station_assist.cnn import load_model

            summary["records"], summary["eval_wall_time_s"] = closed_loop(load_model(run_dir / "model.pt"))
            run_log.retested(label, summary, was, card.revision, git_commit())
            atomic_write_json(done, summary)
        return dict(summary)
    torch.set_num_threads(int(hp.get("threads", 1)))
    values = card.budget(budget).values
    config = CNNConfig(
        lr=hp["lr"],
        lr_decay=hp["lr_decay"],
        batch_size=hp["batch_size"],
        epochs=values["epochs"],
        validate_every=values["validate_every"],
        seed=seed,
    )
    atomic_write_json(
        run_dir / "config.json",
        {
            "algo": "cnn",
            "task": task,
            "seed": seed,
            "budget": budget,
            "budget_values": values,
            "split": split,
            "hyperparameters": hp,
            "command": " ".join([Path(sys.executable).name, *sys.argv]),
            "commit": git_commit(),
            "node": run_log.node(),
        },
    )
    images = np.concatenate([demos[n].images for n in split["train"]])
    labels = np.concatenate([demos[n].labels for n in split["train"]])
    val = split["validation"]
    resumed_from = resume_points(label, run_dir / "checkpoint.pt", config.epochs)
    bar = tqdm(
        total=config.epochs, desc=f"cnn {tag} seed {seed}", unit="epoch", disable=not progress, leave=False
    )

    def report(epoch: int, epochs: int, stats: dict[str, float]) -> None:
        bar.n = epoch
        bar.set_postfix(loss=f"{stats['loss']:.3f}", best_val=f"{stats['best_val']:.3f}")
        bar.refresh()

    model, history = train(
        images,
        labels,
        np.concatenate([demos[n].images for n in val]),
        np.concatenate([demos[n].labels for n in val]),
        card_classes(task),
        config,
        checkpoint=run_dir / "checkpoint.pt",
        progress=report,
        weights=weights,
    )
    bar.close()
    save_model(model, run_dir / "model.pt")
    accuracy = _accuracies(model, demos, split)
    records, eval_wall_time_s = closed_loop(model)
    summary = {
        "records": records,
        "accuracy": accuracy,
        "train_wall_time_s": round(history["wall_time_s"], 3),
        "resumed_from": resumed_from,
        "eval_wall_time_s": eval_wall_time_s,
        "best_iteration": history["best_iteration"],
        "best_wall_time_s": round(history["best_wall_time_s"], 3),
        "iterations": history["iteration"],
        "history": history["history"],
    }
    atomic_write_json(done, summary)
    (run_dir / "checkpoint.pt").unlink(missing_ok=True)
    (run_dir / RESUMES).unlink(missing_ok=True)
    return summary


RESUMES = "resumed_from.json"
"""Beside a seed's ``checkpoint.pt``: its resume points (the checkpoint is :func:`hrc_bench.station_assist.cnn.train`'s)."""


def resume_points(label: str, checkpoint: Path, epochs: int) -> list[dict[str, Any]]:
    """The resume points of the seed whose checkpoint this is, with this attempt's if it resumes."""
    import torch

    from hrc_bench.io import atomic_write_json

    sidecar = checkpoint.parent / RESUMES
    if not checkpoint.exists():
        sidecar.unlink(missing_ok=True)  # a fresh start: nothing resumed
        return []
    saved = torch.load(checkpoint, weights_only=False)
    points = json.loads(sidecar.read_text()) if sidecar.exists() else []
    at = f"epoch {saved['epoch']} of {epochs}"
    points.append(run_log.resumed(label, checkpoint, at, saved["wall_time_s"], epoch=saved["epoch"]))
    atomic_write_json(sidecar, points)
    return list(points)


def hazard_weights(demos: list[Any], weight: float) -> np.ndarray | None:
    """Per-image loss weights: ``weight`` for the images of hazard stops, 1 for the others.

    A hazard stop (the demonstrator let go of the joystick for a hand reaching toward the
    moving chassis) is read from the time series (:func:`hrc_bench.station_assist.datasets.hazard_images`).
    ``weight`` 1 (the study) gives ``None``, the plain mean.
    """
    from hrc_bench.station_assist.datasets import hazard_images

    if not (weight > 0 and np.isfinite(weight)):
        raise ValueError(f"hazard_weight must be a positive number, got {weight!r}")
    if weight == 1.0:
        return None
    mask = np.concatenate([hazard_images(d) for d in demos])
    return np.where(mask, np.float32(weight), np.float32(1.0))


def sitting_block(demo: Any) -> dict[str, Any]:
    """``training.demonstration`` at the sitting budget: which recording trained the CNN, and its size."""
    from hrc_bench.station_assist.datasets import duration_s

    m = demo.meta
    split = {"demonstrators": m["demonstrators"], "seeds": m["seeds"]} if "demonstrators" in m else {}
    return {
        **split,
        "name": m["name"],
        "demonstrator": m["demonstrator"],
        "vehicles": m["rounds"],
        "extends": m["extends"],
        "images": len(demo.times),
        "duration_s": duration_s(demo),
    }


def card_classes(task: str) -> int:
    import gymnasium as gym

    env = gym.make(task)
    n = int(env.action_space.n)  # type: ignore[attr-defined]
    env.close()
    return n


def training_split(
    cfg: Any, budget: str, train: list[str] | None, val: str, test: str
) -> dict[str, list[str]]:
    """The demonstrations each role uses (``cfg``: :func:`hrc_bench.station_assist.datasets.config`).

    At ``sitting`` a sitting demonstration trains (``train``: ``None`` for the sitting one, or just
    one of ``cfg.sitting_names``); at smoke and full ``train`` (default D1), never a sitting one.
    Raises :class:`UsageError` for a split that overlaps, a sitting one's first vehicles being
    ``cfg.sitting_extends``'s.
    """
    from hrc_bench.station_assist.datasets import SITTING

    sittings = tuple(cfg.sitting_names)
    if budget == "sitting":
        if train is None:
            train = [SITTING]
        elif len(train) != 1 or train[0] not in sittings:
            raise UsageError(
                f"--budget sitting trains on one sitting demonstration ({' or '.join(sittings)}), got --train "
                f"{' '.join(train)}; drop --train, or train on D1..D4 at --budget smoke or full"
            )
    elif train is None:
        train = ["D1"]
    elif set(sittings) & set(train):
        raise UsageError(
            f"the sitting demonstrations are the sitting budget's training sets, got one at --budget {budget}; "
            f"train on it with --budget sitting"
        )
    names = [*train, val, test]
    if len(set(names)) != len(names):
        raise UsageError(f"--train, --val and --test must be different demonstrations, got {names}")
    if set(sittings) & {val, test}:
        raise UsageError(f"the sitting demonstrations train only; validate and test on D1..D4, got {names}")
    if set(sittings) & set(train) and cfg.sitting_extends in (val, test):
        raise UsageError(
            f"the sitting demonstration's first {cfg.rounds} vehicles are {cfg.sitting_extends}'s: "
            f"validate and test on other demonstrations (default --val D3 --test D4), got {names}"
        )
    return {"train": train, "validation": [val], "test": [test]}


def trained_with(demos: dict[str, Any], train: list[str]) -> str:
    """``training.trained_with``: the training demonstrations and their demonstrators."""
    from hrc_bench.station_assist.datasets import SITTING, SITTING2, duration_s, pair_summary

    if train == [SITTING2]:
        return f"the sitting split between two people ({pair_summary(demos[SITTING2])})"
    if train == [SITTING]:
        d = demos[SITTING]
        return (
            f"the sitting demonstration ({d.meta['demonstrator']}: {d.meta['rounds']} vehicles from "
            f"{d.meta['extends']}'s on, {len(d.times)} images, {duration_s(d):g} s)"
        )
    return "demonstrations " + ", ".join(f"{n} ({demos[n].meta['demonstrator']})" for n in train)


def run_cnn(args: argparse.Namespace, write_results: bool = True) -> Path | None:
    """Train and evaluate every seed; write and return the results file (``write_results=False``: ``None``)."""
    from tqdm.auto import tqdm

    from hrc_bench.cards import load_card, slug
    from hrc_bench.evaluation.protocol import results_file
    from hrc_bench.io import atomic_write_json
    from hrc_bench.station_assist import datasets as station_datasets
    from hrc_bench.training.hyperparams import load_hyperparams

    card = load_card(args.task)
    card.budget(args.budget)
    hp = load_hyperparams("cnn", args.task)
    if args.threads is not None:
        if args.threads < 1:
            raise UsageError(f"--threads must be a positive number of torch CPU threads, got {args.threads}")
        hp["threads"] = args.threads
    seeds = parse_seeds(args.seeds) if args.seeds else list(card.train_seeds)
    cfg = station_datasets.config(args.task)
    split = training_split(cfg, args.budget, args.train, args.val, args.test)
    train_names = split["train"]
    names = [*train_names, args.val, args.test]
    demos = {n: station_datasets.load(args.task, n) for n in names}
    tag = "".join(n.lower() for n in train_names)
    base = Path(args.out) / "cnn" / slug(args.task) / tag / args.budget
    weights = hazard_weights([demos[n] for n in train_names], float(hp.get("hazard_weight", 1.0)))
    if weights is not None:
        print(
            f"hazard-stop images: {int(np.sum(weights != 1.0))} of {len(weights)} training images weigh "
            f"{hp['hazard_weight']:g}x in the loss"
        )
    start = time.perf_counter()
    per_seed, times = {}, {}
    for seed in tqdm(
        seeds, desc=f"cnn {tag} {args.task} [{args.budget}]", unit="seed", disable=args.no_progress
    ):
        reused = (base / f"seed{seed}" / "eval.json").exists()
        per_seed[seed] = train_seed(
            args.task,
            card,
            seed,
            args.budget,
            hp,
            split,
            demos,
            base / f"seed{seed}",
            tag,
            not args.no_progress,
            weights,
        )
        s = per_seed[seed]
        times[seed] = run_log.seed_time(s["train_wall_time_s"], s.get("resumed_from", []), reused)
    if not write_results:
        run_log.trained_only(f"cnn {tag}", seeds, base)
        return None
    elapsed = time.perf_counter() - start
    records = [r for s in seeds for r in per_seed[s]["records"]]
    acc = {str(s): per_seed[s]["accuracy"] for s in seeds}

    def mean(key: str) -> float:
        return round(100 * float(np.mean([a[key] for a in acc.values()])), 2)

    label_errors = {
        n: round(100 * station_datasets.label_error(demos[n].labels, demos[n].truth), 2) for n in names
    }
    table = {
        "train": "+".join(train_names),
        "validation": args.val,
        "test": args.test,
        "train_images": int(sum(len(demos[n].labels) for n in train_names)),
        "validation_pct": mean("validation"),
        "test_pct": mean("test"),
        "validation_truth_pct": mean("validation_truth"),
        "test_truth_pct": mean("test_truth"),
        "seeds": len(seeds),
    }
    results = results_file(
        records,
        method=f"CNN (train {'+'.join(train_names)}, validate {args.val})",
        task=args.task,
        budget=args.budget,
        train_seeds=seeds,
        hyperparameters={**hp, "budget": card.budget(args.budget).values, "split": split, "dt": cfg.dt},
        wall_time_s=sum(per_seed[s]["train_wall_time_s"] for s in seeds),
        training={
            "accuracy_table": table,
            "accuracy": acc,
            "label_error_pct": label_errors,
            "dt": cfg.dt,
            "train_wall_time_s": {str(s): per_seed[s]["train_wall_time_s"] for s in seeds},
            "best_iteration": {str(s): per_seed[s]["best_iteration"] for s in seeds},
            "train_to_best_s": {str(s): per_seed[s].get("best_wall_time_s") for s in seeds},
            "study": {k: v for k, v in card.reference.items() if k != "source"},
            "trained_with": trained_with(demos, train_names),
            "time": run_log.time_block(times, elapsed),
        },
        human_minutes=card.human_minutes_for(args.budget, f"cnn-{tag}"),
    )
    if args.budget == "sitting":  # smoke's and full's files stay as they were
        results["training"]["demonstration"] = sitting_block(demos[train_names[0]])
    name = f"cnn_{tag}_{slug(args.task)}_{args.budget}.json"
    path = atomic_write_json(Path(args.out) / "submissions" / name, results)
    if args.publish:
        atomic_write_json(Path("leaderboards") / "submissions" / name, results)
    success = np.mean([r["success"] for r in records])
    print(
        f"{'train':<8} {'val':<4} {'test':<4} {'images':>6} {'val %':>7} {'test %':>7}  (vs ground truth: val, test)"
    )
    print(
        f"{table['train']:<8} {args.val:<4} {args.test:<4} {table['train_images']:>6} {table['validation_pct']:>7.2f} "
        f"{table['test_pct']:>7.2f}  ({table['validation_truth_pct']:.2f}, {table['test_truth_pct']:.2f})"
    )
    print(
        f"closed loop on {len(records)} episodes: success {100 * success:.1f}%, mean waiting time "
        f"{np.mean([r['waiting_time'] for r in records]):.1f} s, safety violations "
        f"{sum(r['safety_violations'] for r in records)}; training "
        f"{np.mean([per_seed[s]['train_wall_time_s'] for s in seeds]):.0f} s per seed"
    )
    return path


def run_references(args: argparse.Namespace) -> list[Path]:
    import gymnasium as gym

    from hrc_bench.cards import load_card, slug
    from hrc_bench.evaluation.policies import RandomPolicy
    from hrc_bench.evaluation.protocol import evaluate, results_file
    from hrc_bench.io import atomic_write_json
    from hrc_bench.station_assist.expert import HoldPolicy, StationOracle

    card = load_card(args.task)
    paths = []
    for name in args.reference:
        if name not in REFERENCES:
            raise UsageError(f"unknown reference policy {name!r}; known: {', '.join(REFERENCES)}")
        policy: Any = {"hold": HoldPolicy, "oracle": StationOracle}.get(name)
        policy = RandomPolicy(gym.make(args.task).action_space) if policy is None else policy()
        start = time.perf_counter()
        records = evaluate(policy, card, policy_id=name, env_id=args.task, progress=not args.no_progress)
        results = results_file(
            records,
            method=REFERENCES[name],
            task=args.task,
            budget="none",
            train_seeds=[],
            wall_time_s=time.perf_counter() - start,
        )
        file_name = f"{name}_{slug(args.task)}.json"
        paths.append(atomic_write_json(Path(args.out) / "submissions" / file_name, results))
        if args.publish:
            atomic_write_json(Path("leaderboards") / "submissions" / file_name, results)
        print(
            f"{name}: success {100 * np.mean([r['success'] for r in records]):.1f}%, mean waiting time "
            f"{np.mean([r['waiting_time'] for r in records]):.1f} s, safety violations "
            f"{sum(r['safety_violations'] for r in records)} over {len(records)} episodes"
        )
    return paths


def train_command(
    algo: str, task: str, seeds: list[int] | None, budget: str, out: Path, human: str | None, progress: bool
) -> list[Path]:
    """``hrc-bench train``'s entry for the task (the card's ``[task] driver``): the study's CNN on the
    budget's training demonstrations (D1; at sitting the sitting recording), validated on D3, tested on
    D4, then in closed loop (baselines/cnn.py, which also takes --train, --val, --test and --threads)."""

    if algo != "cnn":
        raise ValueError(f"{task} trains cnn (baselines/cnn.py); got --algo {algo}")
    if human is not None:
        raise ValueError(f"{task} trains on its recorded demonstrations; --human is not an option here")
    args = argparse.Namespace(
        task=task,
        train=None,
        val="D3",
        test="D4",
        seeds=None if seeds is None else ",".join(map(str, seeds)),
        reference=None,
        threads=None,
        budget=budget,
        out=str(out),
        publish=False,
        train_only=False,
        no_progress=not progress,
    )
    path = run_cnn(args)
    return [] if path is None else [path]
