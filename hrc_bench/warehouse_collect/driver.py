"""WarehouseCollect's reference runs: TD3 in validation stages, then with and without a human helper.

The Hu-bot study's protocol (Section 4.3), as the task card sets it:

- **Setup I** (``setup_i``): TD3 learns alone for ``steps`` environment steps; after every stage
  of ``stage_steps`` the policy is validated by one deterministic episode from each of the 7
  training start poses (the env's ``starts``). The best stage (most boxes, then fewest steps) is kept.
- The best stage is inspected: its quality class (``very good`` 7 boxes and no behaviour
  problem, ``good`` at least 6, ``bad`` at least 3, ``very bad`` fewer), with behaviour problems
  named by a watching helper that only watches (``detect_problems``). Runs that are not *very
  good* are **imperfect**.
- **Setup II-a** (``setup_ii(with_help=True)``): an imperfect run continues from its best stage
  for ``help_stages`` stages with a joystick helper in the loop (:class:`~hrc_bench.algos.human_td3.HumanTD3`).
  **Setup II-b** continues the same run for the same budget without the helper (plain TD3 with
  its Setup I settings and replay buffer): the control.
- **Final test** (the protocol's ``evaluate``): the best policy of each run, 3 episodes from
  each of the card's ``conditions``, the robot alone: since revision 5 the 7 held-out scenes
  (held-out start poses with held-out box layouts; since revision 6 smaller boxes), none of which any run trains or validates in.

A run writes under ``OUT/td3/warehouse_collect/<budget>/run<k>/``: ``setup_i/`` (``config.json``:
the run's seed, budget, hyperparameters, the exact command, the commit and where it ran,
:func:`hrc_bench.training.run_log.node`; ``checkpoint/`` every stage, ``best/`` the best stage's model
and buffer, ``summary.json``: the stages, the best one and the final test's records) and
``setup_iia/`` / ``setup_iib/`` alike. A killed run started again with the same command resumes
from its last stage (reseeded from the stage reached) and says so on stderr
(``td3 run 0 setup I: resumed from .../run0/setup_i/checkpoint at stage 3 of 6``); a finished setup
is reused (``td3 run 0 setup I: finished earlier, reusing its results``), its final test run
again from its best model if its records are an older protocol revision's (noted in the summary's
``reevaluated``). Each setup's summary keeps its resume points (``resumed_from``).

The results files' times: ``meta.wall_time_s`` is the training time (the stages' learning and
validation) summed over the runs and every attempt, the final test not included;
``training.time`` adds the wall time of the command that wrote the file
(``wall_time_this_attempt_s``), this attempt's training and each run's resume points
(:mod:`hrc_bench.training.run_log`). With ``write_results=False`` (the scripts' ``--train-only``) the
setups train and test their runs' folders and no results file is written; Setup II of run ``k``
then needs only Setup I's run ``k``.
"""

from __future__ import annotations

import shutil
import sys
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from hrc_bench.cards import TaskCard, load_card, slug
from hrc_bench.evaluation.protocol import evaluate, git_commit, results_file, sb3_policy, sb3_predict
from hrc_bench.evaluation.seeding import resumed_seed
from hrc_bench.io import atomic_write_json
from hrc_bench.training import run_log
from hrc_bench.training.checkpoints import recover, save_checkpoint
from hrc_bench.training.hyperparams import load_hyperparams
from hrc_bench.warehouse_collect.columns import QUALITY

METHODS = {
    "td3": "TD3 (Setup I)",
    "td3_help": "TD3 + human help (Setup II-a)",
    "td3_no_help": "TD3 continued without help (Setup II-b)",
}
WATCHER_PATIENCE = 8
"""Steps without progress after which the inspecting person names a behaviour problem (as the
``casual`` helper, the first held-out test profile, would take over)."""


class NothingToHelp(ValueError):
    """Setup II was asked for, but every Setup I run is very good (``--all-runs`` continues them anyway)."""


# -- validation and inspection -----------------------------------------------------------------
def validate(model: Any, env: gym.Env, watch: bool = False) -> dict[str, Any]:
    """One deterministic episode from each start pose; the stage's metrics (and problems, if ``watch``)."""
    from hrc_bench.warehouse_collect.human import JoystickHelper, JoystickHelperProfile

    u = env.unwrapped
    boxes, steps, problems = [], [], []
    for start in range(len(u.starts)):  # type: ignore[attr-defined]
        obs, _ = env.reset(seed=start, options={"start": start})
        watcher = JoystickHelper(JoystickHelperProfile(name="watcher", patience=WATCHER_PATIENCE))
        watcher.reset(np.random.default_rng(start))
        watcher.observe(u.robot_pose(), u.remaining_boxes())  # type: ignore[attr-defined]
        seen: set[str] = set()
        while True:
            action = sb3_predict(model.policy, obs)
            if watch and watcher.act(u.robot_pose(), u.remaining_boxes(), u.last_observation) is not None:  # type: ignore[attr-defined]
                seen.add(watcher.problem)
                watcher._release()  # it only watches: note the problem, let the policy go on
            obs, _, terminated, truncated, info = env.step(action)
            watcher.observe(u.robot_pose(), u.remaining_boxes())  # type: ignore[attr-defined]
            if terminated or truncated:
                break
        boxes.append(int(info["total_success"]))
        steps.append(int(info["steps"]))
        problems.append(sorted(seen))
    result: dict[str, Any] = {
        "total_success": float(np.mean(boxes)),
        "steps": float(np.mean(steps)),
        "boxes": boxes,
        "episode_steps": steps,
    }
    if watch:
        result["problems"] = problems
    return result


def better(a: dict[str, Any], b: dict[str, Any] | None) -> bool:
    """Is stage ``a`` better than ``b``: more boxes, then fewer steps."""
    return b is None or (a["total_success"], -a["steps"]) > (b["total_success"], -b["steps"])


def quality(total_success: float, problems: list[list[str]]) -> str:
    """The study's quality class of a run from its best stage (Section 5.1)."""
    if total_success >= 7 and not any(problems):
        return "very good"
    if total_success >= 6:
        return "good"
    if total_success >= 3:
        return "bad"
    return "very bad"


# -- checkpoints -------------------------------------------------------------------------------
def _save(model: Any, folder: Path, state: dict[str, Any]) -> None:
    """Model, replay buffer, then ``state.json``: a folder with ``state.json`` is complete."""
    save_checkpoint(model, folder, state, "state.json")


def _load_state(folder: Path) -> dict[str, Any] | None:
    import json

    path = recover(folder, "state.json") / "state.json"
    return json.loads(path.read_text()) if path.exists() else None


def _note_resume(label: str, checkpoint: Path, state: dict[str, Any], n_stages: int) -> None:
    """Say where a resumed setup goes on from, and keep that point in its state."""
    point = run_log.resumed(
        label, checkpoint, f"stage {state['stage']} of {n_stages}", state["wall_time_s"], stage=state["stage"]
    )
    state.setdefault("resumed_from", []).append(point)  # older checkpoints lack the list


def _write_config(
    folder: Path,
    card: TaskCard,
    method: str,
    seed: int,
    budget: dict[str, int],
    hp: dict[str, Any],
    **extra: Any,
) -> None:
    """A setup's ``config.json``: what it trains, with which command and commit, and where it runs."""
    atomic_write_json(
        folder / "config.json",
        {
            "algo": method,
            "task": card.id,
            "seed": seed,
            "budget_values": budget,
            **extra,
            "hyperparameters": hp,
            "command": " ".join([Path(sys.executable).name, *sys.argv]),
            "commit": git_commit(),
            "node": run_log.node(),
        },
    )


def _threads() -> None:
    import torch

    torch.set_num_threads(1)  # small networks: one thread is fastest, and runs can go side by side


def _make_td3(hp: dict[str, Any], env: gym.Env, seed: int, cls: Any = None, **overrides: Any) -> Any:
    from stable_baselines3 import TD3
    from stable_baselines3.common.noise import NormalActionNoise

    cls = cls or TD3
    kwargs = {k: v for k, v in hp.items() if k not in ("exploration_noise", "net_arch")}
    kwargs["policy_kwargs"] = {"net_arch": list(hp["net_arch"])}
    kwargs["action_noise"] = NormalActionNoise(np.zeros(2), np.full(2, float(hp["exploration_noise"])))
    kwargs.update(overrides)
    return cls("MlpPolicy", env, seed=seed, verbose=0, device="cpu", **kwargs)


def _stage_loop(
    model: Any,
    folder: Path,
    state: dict[str, Any],
    n_stages: int,
    stage_steps: int,
    val_env: gym.Env,
    desc: str,
    progress: bool,
    extra: Any = None,
) -> dict[str, Any]:
    """Learn stage after stage, validating after each and keeping the best; checkpoint every stage."""
    from stable_baselines3.common.logger import Logger
    from tqdm.auto import tqdm

    bar = tqdm(
        total=n_stages, initial=state["stage"], desc=desc, unit="stage", disable=not progress, leave=False
    )
    if not model._custom_logger:
        # records in memory, no folder: SB3's default logger makes an empty one under /tmp per run
        model.set_logger(Logger(folder=None, output_formats=[]))
    while state["stage"] < n_stages:
        start = time.perf_counter()
        model.learn(stage_steps, reset_num_timesteps=False, progress_bar=False)
        stage = validate(model, val_env)
        stage["stage"] = state["stage"] + 1
        if extra is not None:
            stage.update(extra(model))
        state["stages"].append(stage)
        state["stage"] += 1
        state["wall_time_s"] += time.perf_counter() - start
        if better(stage, state["best"]):
            state["best"] = stage
            _save(model, folder / "best", {"stage": stage["stage"]})
        _save(model, folder / "checkpoint", state)
        bar.set_postfix(boxes=f"{stage['total_success']:.1f}", best=f"{state['best']['total_success']:.1f}")
        bar.update(1)
    bar.close()
    return state


def setup_i(
    card: TaskCard, seed: int, budget: dict[str, int], run_dir: Path, progress: bool = True
) -> dict[str, Any]:
    """Setup I for one run: TD3 alone, validated every stage; returns the run's summary (resumable)."""
    from stable_baselines3 import TD3

    _threads()
    folder = run_dir / "setup_i"
    label = f"td3 run {seed} setup I"
    done = folder / "summary.json"
    if not done.exists() and not (folder / "checkpoint").exists():
        _copy_same_setup_i(card, seed, budget, run_dir, label)
    if done.exists():
        run_log.reused(label, done)
        return _current(card, done, TD3, "td3", label)
    hp = load_hyperparams("td3", card.id)
    _write_config(folder, card, "td3", seed, budget, hp)
    n_stages = budget["steps"] // budget["stage_steps"]
    env, val_env = gym.make(card.id), gym.make(card.id)
    state = _load_state(folder / "checkpoint")
    if state is None:
        state = {"stage": 0, "stages": [], "best": None, "wall_time_s": 0.0, "resumed_from": []}
        model = _make_td3(hp, env, resumed_seed(seed, 0))
    else:  # resume from the last complete stage
        model = TD3.load(folder / "checkpoint" / "model.zip", env=env, device="cpu")
        model.load_replay_buffer(folder / "checkpoint" / "buffer.pkl")
        model.set_random_seed(resumed_seed(seed, state["stage"]))
        _note_resume(label, folder / "checkpoint", state, n_stages)
    _stage_loop(
        model, folder, state, n_stages, budget["stage_steps"], val_env, f"run {seed} setup I", progress
    )
    best = TD3.load(folder / "best" / "model.zip", device="cpu")
    summary = {
        "seed": seed,
        "stages": state["stages"],
        "best_stage": state["best"]["stage"],
        "best": state["best"],
        "train_wall_time_s": round(state["wall_time_s"], 3),
        "resumed_from": state["resumed_from"],
        "records": evaluate(sb3_policy(best), card, policy_id="td3", train_seed=seed),
    }
    atomic_write_json(done, summary)
    shutil.rmtree(folder / "checkpoint", ignore_errors=True)
    return summary


SETUP_I_BUDGET = ("steps", "stage_steps")
"""The budget values Setup I trains by: two tiers equal in these (and in the hyperparameters) train
the same Setup I, seed for seed (``sitting`` and ``full`` differ only in Setup II's stages)."""


def same_setup_i(card: TaskCard, seed: int, budget: dict[str, int], run_dir: Path) -> Path | None:
    """Another tier's finished Setup I of this run that trained exactly as this one would, or ``None``.

    Looked for beside this tier's folder (``OUT/td3/<task>/<tier>/run<k>/setup_i``): the same task,
    seed and hyperparameters, and the same :data:`SETUP_I_BUDGET` values.
    """
    import json

    here = run_dir.parent
    hp = json.loads(json.dumps(load_hyperparams("td3", card.id)))  # as a config.json holds them
    if not here.parent.is_dir():
        return None
    for tier in sorted(p for p in here.parent.iterdir() if p.is_dir() and p.name != here.name):
        src = tier / run_dir.name / "setup_i"
        if not (src / "summary.json").is_file() or not (src / "best" / "model.zip").is_file():
            continue
        try:
            config = json.loads((src / "config.json").read_text())
        except (OSError, ValueError):
            continue
        values = config.get("budget_values") or {}
        if (
            config.get("task") == card.id
            and config.get("seed") == seed
            and config.get("hyperparameters") == hp
            and all(values.get(k) == budget[k] for k in SETUP_I_BUDGET)
        ):
            return src
    return None


def _copy_same_setup_i(card: TaskCard, seed: int, budget: dict[str, int], run_dir: Path, label: str) -> None:
    """Copy another tier's identical finished Setup I into this run's folder (atomically), if there is one."""
    import json

    src = same_setup_i(card, seed, budget, run_dir)
    if src is None:
        return
    folder = run_dir / "setup_i"
    tmp = run_dir / "setup_i.copying"
    shutil.rmtree(tmp, ignore_errors=True)
    shutil.copytree(src, tmp, ignore=shutil.ignore_patterns("checkpoint"))
    summary = json.loads((tmp / "summary.json").read_text())
    summary["copied_from"] = {"tier": src.parent.parent.name, "path": str(src)}
    atomic_write_json(tmp / "summary.json", summary)
    shutil.rmtree(folder, ignore_errors=True)  # a config.json alone: nothing trained yet
    tmp.rename(folder)
    run_log.say(
        f"{label}: the {src.parent.parent.name} tier's Setup I trains the same (steps, stage steps and "
        f"hyperparameters equal), copied from {src}"
    )


def _current(card: TaskCard, done: Path, cls: Any, method: str, label: str) -> dict[str, Any]:
    """A finished setup's summary, its final test re-run from its best model if the card's protocol changed.

    The final test's records carry the protocol revision they were made under; a summary from an
    older revision (revision 4 moved the test to held-out start poses, revision 5 to held-out
    scenes, revision 6 made their boxes smaller, and none changed anything that trains) is tested again under the current card (:func:`hrc_bench.training.run_log.stale_revisions`).
    """
    import json

    summary = dict(json.loads(done.read_text()))
    was = run_log.stale_revisions(summary["records"], card.revision)
    if was:
        best = cls.load(done.parent / "best" / "model.zip", device="cpu")
        summary["records"] = evaluate(sb3_policy(best), card, policy_id=method, train_seed=summary["seed"])
        run_log.retested(label, summary, was, card.revision, git_commit())
        atomic_write_json(done, summary)
    return summary


def inspect(card: TaskCard, run_dir: Path) -> dict[str, Any]:
    """The inspection of a finished Setup I run's best stage: behaviour problems and quality class.

    Recomputed from the saved best model each time (a few episodes), so it always reflects the
    current watcher.
    """
    from stable_baselines3 import TD3

    best = TD3.load(run_dir / "setup_i" / "best" / "model.zip", device="cpu")
    result = validate(best, gym.make(card.id), watch=True)
    return {
        "problems": result["problems"],
        "quality": quality(result["total_success"], result["problems"]),
        "inspected_total_success": result["total_success"],
    }


def setup_ii(
    card: TaskCard,
    seed: int,
    budget: dict[str, int],
    run_dir: Path,
    with_help: bool,
    helper: str,
    progress: bool = True,
) -> dict[str, Any]:
    """Setup II-a (``with_help``) or II-b for one imperfect run, from its Setup I best stage."""
    from stable_baselines3 import TD3

    from hrc_bench.algos.human_td3 import HumanTD3

    _threads()
    folder = run_dir / ("setup_iia" if with_help else "setup_iib")
    label = f"td3 run {seed} setup {'II-a' if with_help else 'II-b'}"
    done = folder / "summary.json"
    if done.exists():
        run_log.reused(label, done)
        return _current(
            card, done, HumanTD3 if with_help else TD3, "td3_help" if with_help else "td3_no_help", label
        )
    best_i = run_dir / "setup_i" / "best"
    if not (best_i / "state.json").exists():
        raise FileNotFoundError(
            f"{best_i} has no best stage; run Setup I (baselines/td3.py) for this run first"
        )
    hp = load_hyperparams("td3", card.id)
    method = "td3_help" if with_help else "td3_no_help"
    _write_config(folder, card, method, seed, budget, hp, helper=helper if with_help else None)
    env = gym.make(card.id, human=helper) if with_help else gym.make(card.id)
    val_env = gym.make(card.id)
    stage_seed = resumed_seed(seed, 10_000 + (1 if with_help else 2))
    state = _load_state(folder / "checkpoint")
    cls = HumanTD3 if with_help else TD3
    if state is None:
        state = {
            "stage": 0,
            "stages": [],
            "best": None,
            "wall_time_s": 0.0,
            "helper": helper if with_help else None,
            "resumed_from": [],
        }
        if with_help:
            model = _make_td3(
                hp, env, stage_seed, cls=HumanTD3, **HumanTD3.help_settings(card.max_episode_steps)
            )
            model.set_parameters(str(best_i / "model.zip"), exact_match=True, device="cpu")
        else:
            model = TD3.load(best_i / "model.zip", env=env, device="cpu")
            model.load_replay_buffer(best_i / "buffer.pkl")
            model.set_random_seed(stage_seed)
    else:
        model = cls.load(folder / "checkpoint" / "model.zip", env=env, device="cpu")
        model.load_replay_buffer(folder / "checkpoint" / "buffer.pkl")
        model.set_random_seed(resumed_seed(seed, 20_000 + state["stage"]))
        _note_resume(label, folder / "checkpoint", state, budget["help_stages"])

    def effort(m: Any) -> dict[str, Any]:
        return {"human_steps": int(getattr(m, "human_steps", 0))}

    label = "II-a (help)" if with_help else "II-b (no help)"
    _stage_loop(
        model,
        folder,
        state,
        budget["help_stages"],
        budget["stage_steps"],
        val_env,
        f"run {seed} setup {label}",
        progress,
        effort if with_help else None,
    )
    best = cls.load(folder / "best" / "model.zip", device="cpu")
    summary = {
        "seed": seed,
        "helper": helper if with_help else None,
        "stages": state["stages"],
        "best_stage": state["best"]["stage"],
        "best": state["best"],
        "train_wall_time_s": round(state["wall_time_s"], 3),
        "resumed_from": state["resumed_from"],
        "records": evaluate(sb3_policy(best), card, policy_id=method, train_seed=seed),
    }
    atomic_write_json(done, summary)
    shutil.rmtree(folder / "checkpoint", ignore_errors=True)
    return summary


# -- the baseline scripts' entry points -------------------------------------------------------
def resolve_budget(card: TaskCard, budget: str, override: dict[str, int] | None = None) -> dict[str, int]:
    values = {**card.budget(budget).values, **(override or {})}
    for key in ("steps", "stage_steps", "help_stages", "runs"):
        if key not in values:
            raise ValueError(f"budget {budget!r} of {card.id} has no {key!r}")
    if values["steps"] < values["stage_steps"] or values["stage_steps"] < 1:
        raise ValueError(f"budget {budget!r}: steps must be at least stage_steps (>= 1), got {values}")
    return values


def _base(out: Path, budget: str, card: TaskCard) -> Path:
    return Path(out) / "td3" / slug(card.id) / budget


def _write(
    out: Path,
    method: str,
    card: TaskCard,
    budget: str,
    summaries: list[dict[str, Any]],
    values: dict[str, int],
    extra: dict[str, Any],
    publish: bool,
    reused: set[int],
    start: float,
) -> Path:
    """Write one results file; ``reused``: the runs an earlier attempt finished; ``start``: the command's start."""
    records = [r for s in summaries for r in s["records"]]
    times = {
        s["seed"]: run_log.seed_time(s["train_wall_time_s"], s.get("resumed_from", []), s["seed"] in reused)
        for s in summaries
    }
    results = results_file(
        records,
        method=METHODS[method],
        task=card.id,
        budget=budget,
        train_seeds=[s["seed"] for s in summaries],
        hyperparameters={**load_hyperparams("td3", card.id), "budget": values},
        wall_time_s=sum(s["train_wall_time_s"] for s in summaries),
        training={
            "runs": {  # the resume points go to training.time, with the times they explain
                str(s["seed"]): {k: v for k, v in s.items() if k not in ("records", "resumed_from")}
                for s in summaries
            },
            **extra,
            "time": run_log.time_block(times, time.perf_counter() - start),
        },
        human_minutes=card.human_minutes_for(budget, method),
    )
    name = f"{method}_{slug(card.id)}_{budget}.json"
    path = atomic_write_json(Path(out) / "submissions" / name, results)
    if publish:
        atomic_write_json(Path("leaderboards") / "submissions" / name, results)
    return path


def run_setup_i(
    task: str,
    seeds: list[int] | None,
    budget: str = "smoke",
    out: Path = Path("runs"),
    progress: bool = True,
    publish: bool = False,
    override: dict[str, int] | None = None,
    write_results: bool = True,
) -> Path | None:
    """Setup I for every run (``seeds`` default: the first ``runs`` train seeds of the card).

    Returns the results file; ``write_results=False``: the runs' folders only, ``None``.
    """
    from tqdm.auto import tqdm

    card = load_card(task)
    values = resolve_budget(card, budget, override)
    seeds = list(card.train_seeds[: values["runs"]]) if seeds is None else seeds
    base = _base(out, budget, card)
    start = time.perf_counter()
    atomic_write_json(
        base / "config.json",
        {"command": " ".join(sys.argv), "commit": git_commit(), "budget": values, "node": run_log.node()},
    )
    reused = {s for s in seeds if (base / f"run{s}" / "setup_i" / "summary.json").exists()}
    if not write_results:  # the inspection is the results file's (recomputed whenever it is written)
        for s in tqdm(seeds, desc=f"TD3 Setup I {task} [{budget}]", unit="run", disable=not progress):
            setup_i(card, s, values, base / f"run{s}", progress)
        run_log.trained_only("td3", seeds, base)
        return None
    summaries = [
        {**setup_i(card, s, values, base / f"run{s}", progress), **inspect(card, base / f"run{s}")}
        for s in tqdm(seeds, desc=f"TD3 Setup I {task} [{budget}]", unit="run", disable=not progress)
    ]
    reused |= {s["seed"] for s in summaries if "copied_from" in s}  # finished earlier, at another tier
    classes = {q: sum(s["quality"] == q for s in summaries) for q in QUALITY}
    path = _write(
        out,
        "td3",
        card,
        budget,
        summaries,
        values,
        {"quality_classes": classes, "trained_with": "no one (TD3 alone)"},
        publish,
        reused,
        start,
    )
    boxes = np.array([r["total_success"] for r in (r for s in summaries for r in s["records"])])
    print(
        f"TD3 Setup I on {task} [{budget}], runs {seeds}: final test mean total_success {boxes.mean():.2f}; "
        f"quality classes {classes}; imperfect runs "
        f"{[s['seed'] for s in summaries if s['quality'] != 'very good']}"
    )
    return path


def run_setup_ii(
    task: str,
    seeds: list[int] | None,
    budget: str = "smoke",
    out: Path = Path("runs"),
    helpers: tuple[str, ...] | None = None,
    progress: bool = True,
    publish: bool = False,
    override: dict[str, int] | None = None,
    all_runs: bool = False,
    write_results: bool = True,
) -> tuple[Path, ...]:
    """Setup II-a and II-b for the imperfect runs of a finished Setup I; the paired comparison.

    Needs Setup I's runs of ``seeds`` only. Returns II-a's and II-b's results files;
    ``write_results=False``: the runs' folders only, no results file nor comparison, ``()``.
    """
    import json

    from tqdm.auto import tqdm

    from hrc_bench.evaluation.scoring import paired_difference

    card = load_card(task)
    values = resolve_budget(card, budget, override)
    seeds = list(card.train_seeds[: values["runs"]]) if seeds is None else seeds
    helpers = helpers or card.test_humans
    base = _base(out, budget, card)
    start = time.perf_counter()
    firsts = {}
    for s in seeds:
        path = base / f"run{s}" / "setup_i" / "summary.json"
        if not path.exists():
            raise FileNotFoundError(
                f"{path} is missing: run Setup I first (python baselines/td3.py --task {task} --budget {budget})"
            )
        firsts[s] = {**json.loads(path.read_text()), **inspect(card, base / f"run{s}")}
    imperfect = [s for s in seeds if all_runs or firsts[s]["quality"] != "very good"]
    if not imperfect:
        raise NothingToHelp(f"no imperfect run among {seeds}: every one is 'very good'; nothing to help")
    reused_a = {s for s in imperfect if (base / f"run{s}" / "setup_iia" / "summary.json").exists()}
    reused_b = {s for s in imperfect if (base / f"run{s}" / "setup_iib" / "summary.json").exists()}
    with_help, without = [], []
    for s in tqdm(imperfect, desc=f"TD3 Setup II {task} [{budget}]", unit="run", disable=not progress):
        helper = helpers[s % len(helpers)]  # by seed: the same helper however the runs are split
        with_help.append(setup_ii(card, s, values, base / f"run{s}", True, helper, progress))
        without.append(setup_ii(card, s, values, base / f"run{s}", False, helper, progress))
    if not write_results:
        run_log.trained_only("td3 setup II", imperfect, base)
        return ()

    def per_run(summaries: list[dict[str, Any]], metric: str) -> np.ndarray:
        return np.array([np.mean([r[metric] for r in s["records"]]) for s in summaries])

    comparison: dict[str, Any] = {
        "runs": imperfect,
        "helpers": {str(s["seed"]): s["helper"] for s in with_help},
        "total_success": paired_difference(
            per_run(with_help, "total_success"), per_run(without, "total_success")
        ),
        "steps": paired_difference(per_run(with_help, "steps"), per_run(without, "steps")),
        "improved_runs": int(
            sum(
                (a, -b) > (c, -d)
                for a, b, c, d in zip(
                    per_run(with_help, "total_success"),
                    per_run(with_help, "steps"),
                    per_run(without, "total_success"),
                    per_run(without, "steps"),
                    strict=True,
                )
            )
        ),
    }
    extra = {"comparison": comparison, "setup_i_quality": {str(s): firsts[s]["quality"] for s in imperfect}}
    pa = _write(out, "td3_help", card, budget, with_help, values, extra, publish, reused_a, start)
    pb = _write(out, "td3_no_help", card, budget, without, values, extra, publish, reused_b, start)
    ts, st = comparison["total_success"], comparison["steps"]

    def rel(x: float | None) -> str:
        return "n/a" if x is None else f"{x:+.0%}"

    print(
        f"Setup II on {len(imperfect)} imperfect runs {imperfect}: total_success with - without help "
        f"{ts['mean']:+.2f} [95% CI {ts['ci'][0]:+.2f}, {ts['ci'][1]:+.2f}] ({rel(ts['relative'])}); steps "
        f"{st['mean']:+.1f} [{st['ci'][0]:+.1f}, {st['ci'][1]:+.1f}] ({rel(st['relative'])}); "
        f"improved {comparison['improved_runs']} of {len(imperfect)}"
    )
    return pa, pb


TRAINS = ("td3", "td3_help")
"""The algorithms ``hrc-bench train`` runs on this task (the card's ``[task] driver``)."""


def train_command(
    algo: str, task: str, seeds: list[int] | None, budget: str, out: Path, human: str | None, progress: bool
) -> list[Path]:
    """``hrc-bench train``'s entry for the task: td3 is Setup I (baselines/td3.py); td3_help is Setup
    II-a and II-b after it (baselines/td3_human.py), helped by ``human`` or the card's test helpers in turn."""
    if algo not in TRAINS:
        raise ValueError(
            f"{task} trains {', '.join(TRAINS)} (baselines/td3.py, baselines/td3_human.py); got --algo {algo}"
        )
    if algo == "td3":
        path = run_setup_i(task, seeds, budget, out, progress)
        return [] if path is None else [path]
    helpers = (human,) if human else None
    return list(run_setup_ii(task, seeds, budget, out, helpers, progress))
