"""TeleopAssist's reference runs: TQC + HER trained alone, evaluated in every control mode.

The TQC study trains its agent alone (goal-conditioned, sparse reward, hindsight experience
replay), then puts it beside novices: the agent's and the operator's commands fused by the
Kalman filter. A run here does the same for one teleop task (``reach`` or ``pick_and_place``):

- **train** sb3-contrib's TQC with SB3's ``HerReplayBuffer`` under ``control="agent"`` for the
  card's budget of environment steps (hyperparameters in ``baselines/hyperparams/tqc_her.toml``);
- **evaluate** under the card's protocol (eval seeds x held-out test partners x episodes, the
  same reset seeds in every mode: common random numbers) in ``human_agent`` (the policy is the
  agent in the fusion) and ``agent`` (the policy alone); and, once per budget, the references
  that need no training: ``human_human`` (two partners of the profile), ``human`` (the partner
  alone) and ``random`` (the uniform random policy as the agent in ``human_agent``, the card's
  normalization 0).

Why not :func:`hrc_bench.evaluation.protocol.evaluate`: it makes each env as ``gym.make(env_id, human=...)``
and keeps only the last step's ``info``, while the modes are env kwargs (the env takes no reset
options, so they cannot be the card's condition) and the study's agent weight is a mean over
the episode. :func:`evaluate_mode` runs the protocol's own episode plan
(:func:`hrc_bench.evaluation.protocol.episodes`) and writes records of the same shape, with ``control``
and these metrics per episode: ``success``, ``operation_time`` (s), ``mean_agent_weight`` (the
agent's weight averaged over the episode's steps, from the env's info), ``dtw_score`` (the operator's commands against the expert guidance
from the same reset seed, :func:`hrc_bench.teleop_assist.dtw.training_score`; ``None`` without an operator)
and ``operator_effort`` (m of operator commands), plus the action log and ``env_kwargs``
(``control``) that ``hrc-bench verify`` replays; ``dtw_score`` is computed outside the env, so
verify reports it as not replayable.

A run writes under ``OUT/tqc_her/<task>/<budget>/``: ``seed<k>/config.json`` (resolved
hyperparameters, budget, the exact command, the commit, where it ran:
:func:`hrc_bench.training.run_log.node`), ``seed<k>/checkpoint/`` (model, HER replay buffer and progress
every ``checkpoint_steps``; a killed run started again with the same command resumes there,
reseeded from the step reached, and says so on stderr:
``tqc_her seed 0: resumed from .../seed0/checkpoint at step 800 of 1200``), ``seed<k>/curve.csv``
(one row per checkpoint), ``seed<k>/model.zip`` (the evaluated model: the last, or where the entry
has ``validation_every`` and ``validation_episodes``, the one that did best alone in the run's
validation episodes, :func:`validation_success`, every that many steps and at the end; the checkpoint keeps it as
``best_model.zip``, the last goes to ``seed<k>/last_model.zip``), ``seed<k>/eval.json`` (a finished seed: reused,
``tqc_her seed 0: finished earlier, reusing its results``), and ``references/<mode>.json``; the
results files go to ``OUT/submissions/`` (with ``write_results=False``, the scripts'
``--train-only``, neither the references nor any results file: the seeds' folders only).

The trained modes' results files: ``meta.wall_time_s`` is the training time summed over the
seeds and every attempt (evaluation not included; ``training.runs.<k>.resumed_at`` lists the
steps each resume started from); ``training.time`` adds the wall time of the command that wrote
the file, this attempt's training and each seed's resume points (:mod:`hrc_bench.training.run_log`).
"""

from __future__ import annotations

import dataclasses
import shutil
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from hrc_bench.cards import CardError, TaskCard, load_card, slug
from hrc_bench.evaluation.protocol import (
    action_log,
    episode_record,
    episodes,
    eval_humans,
    git_commit,
    logged,
    results_file,
    sb3_policy,
)
from hrc_bench.evaluation.seeding import DEMO_SALT, VALIDATION_SALT, derived_seed, resumed_seed
from hrc_bench.io import atomic_write_csv, atomic_write_json
from hrc_bench.teleop_assist.dtw import training_score
from hrc_bench.training import run_log
from hrc_bench.training.checkpoints import recover, save_checkpoint
from hrc_bench.training.hyperparams import load_hyperparams

ALGO = "tqc_her"
PLAIN = "tqc_her_plain"
"""TQC + HER with tqc_her's settings but no demonstrations: the row that shows what they bring."""
ALGOS = (ALGO, PLAIN)
DEMONSTRATION_KEYS = ("demonstrations", "demo_weight", "demo_batch_size", "q_filter")
"""The hyperparameters that only DemoTQC's demonstrations use: the plain variant has none of them."""
TELEOP_TASKS = ("reach", "pick_and_place")
"""The teleop tasks (``--mode`` of baselines/tqc_her.py; the env's ``task`` kwarg)."""
METHODS = {
    "human_agent": "TQC + HER with the operator (human-agent, Kalman fusion)",
    "agent": "TQC + HER alone (agent)",
    "human_human": "Two operators (human-human, Kalman fusion)",
    "human": "Operator alone (human)",
    "random": "Random agent with the operator (human-agent)",
}
"""Results-file method per evaluation mode."""
PLAIN_METHODS = {
    "human_agent": "Plain TQC + HER with the operator (human-agent, Kalman fusion)",
    "agent": "Plain TQC + HER alone (agent)",
}
"""The plain variant's (no demonstrations) results-file methods; it writes no references (tqc_her's are the same)."""
PLAIN_FILES = {"human_agent": PLAIN, "agent": f"{PLAIN}_agent"}
FILES = {
    "human_agent": "tqc_her",
    "agent": "tqc_her_agent",
    "human_human": "human_human",
    "human": "human",
    "random": "random",
}
"""Results-file stem per evaluation mode: ``OUT/submissions/<stem>_<task>_<budget>.json``."""
REFERENCES = ("human_human", "human", "random")
"""Modes that do not depend on the trained policy: evaluated once per budget."""
START = (0.0, 0.0, 0.20)  # the env's start of every command (task frame, m)


class _Zero:
    """The action of a mode without an agent (``human``, ``human_human``): ignored by the env."""

    def __call__(self, obs: Any) -> Any:
        return np.zeros(4, dtype=np.float32)


# -- tasks, budgets, seeds -----------------------------------------------------------------------
def env_id_for(task: str, teleop_task: str | None) -> tuple[TaskCard, str, str]:
    """(card, env id, teleop task) of ``--task`` and ``--mode``: pick_and_place is the variant id."""
    card = load_card(task)
    ids = {card.id: card.kwargs.get("task", "reach")}
    ids.update({v.id: v.kwargs.get("task", ids[card.id]) for v in card.variants})
    if task not in ids or card.human_kind != "teleop_partner":
        raise CardError(f"{task!r} is not a TeleopAssist task; TQC + HER runs on {', '.join(ids)}")
    if teleop_task is None:
        return card.for_id(task), task, ids[task]
    if teleop_task not in TELEOP_TASKS:
        raise ValueError(f"--mode must be one of {', '.join(TELEOP_TASKS)}, got {teleop_task!r}")
    if task != card.id and ids[task] != teleop_task:
        raise ValueError(f"{task} is the {ids[task]} task; --mode {teleop_task} is {card.id}'s")
    env_id = next(i for i, t in ids.items() if t == teleop_task)
    return card.for_id(env_id), env_id, teleop_task  # the card as that id is evaluated (its revision)


def resolve_budget(
    card: TaskCard, budget: str, teleop_task: str, override: dict[str, int] | None = None
) -> dict[str, int]:
    """``steps``, ``checkpoint_steps`` and ``episodes_per_condition`` of one tier for one teleop task.

    A tier may also cap the demonstrations DemoTQC records (``<task>_demonstrations``: smoke's few
    check the pipeline without a hundred scripted episodes); ``demonstrations`` in the values.
    """
    tier = card.budget(budget)
    values = {
        "steps": tier[f"{teleop_task}_steps"],
        "checkpoint_steps": tier["checkpoint_steps"],
        "episodes_per_condition": tier.values.get("episodes_per_condition", card.episodes_per_product),
    }
    if f"{teleop_task}_demonstrations" in tier.values:
        values["demonstrations"] = tier.values[f"{teleop_task}_demonstrations"]
    values.update(override or {})
    if values["steps"] < 1 or values["checkpoint_steps"] < 1 or values["episodes_per_condition"] < 1:
        raise ValueError(f"budget {budget!r} of {card.id}: every value must be >= 1, got {values}")
    return values


def hyperparameters(env_id: str, algo: str = ALGO) -> dict[str, Any]:
    """tqc_her's entry for ``env_id``; for tqc_her_plain the same without its demonstration keys."""
    if algo not in ALGOS:
        raise ValueError(f"the TQC + HER algo must be one of {', '.join(ALGOS)}, got {algo!r}")
    hp = load_hyperparams(ALGO, env_id)
    if algo == PLAIN:
        if not hp.get("demonstrations", 0):
            raise ValueError(
                f"{PLAIN} is {ALGO} without demonstrations, and {env_id}'s {ALGO} entry has none: run {ALGO}"
            )
        hp = {k: v for k, v in hp.items() if k not in DEMONSTRATION_KEYS}
    return hp


# -- training ------------------------------------------------------------------------------------
def _train_env(env_id: str, hp: dict[str, Any]) -> gym.Env:
    return gym.make(
        env_id,
        control="agent",
        reward_type=hp["reward_type"],
        terminate_on_success=hp["terminate_on_success"],
    )


def model_class(hp: dict[str, Any]) -> Any:
    """TQC, or :class:`~hrc_bench.algos.tqc_demo.DemoTQC` where the hyperparameters give demonstrations."""
    if hp.get("demonstrations", 0):
        from hrc_bench.algos.tqc_demo import DemoTQC

        return DemoTQC
    from sb3_contrib import TQC

    return TQC


def demonstrations(env_id: str, hp: dict[str, Any], n: int, seed: int) -> list[Any]:
    """``n`` successful episodes of the scripted guidance (control="agent", the training env's reward).

    Episode ``i`` is reset from ``derived_seed(seed, DEMO_SALT, j)``, ``j`` counting the episodes
    drawn; a failed one is drawn again, up to ``3 n`` draws (a one-line error if fewer succeed).
    """
    from hrc_bench.algos.tqc_demo import DemoEpisode
    from hrc_bench.teleop_assist.expert import ScriptedTeleopGuidance

    env, guide = _train_env(env_id, hp), ScriptedTeleopGuidance()
    out: list[DemoEpisode] = []
    for j in range(3 * n):
        if len(out) == n:
            break
        obs, _ = env.reset(seed=derived_seed(seed, DEMO_SALT, j))
        rows: list[tuple[Any, ...]] = []
        done, info = False, dict[str, Any]()
        while not done:
            action = guide(obs)
            nxt, reward, terminated, truncated, info = env.step(action)
            rows.append((obs, nxt, action, reward, terminated, truncated))
            obs, done = nxt, terminated or truncated
        if info.get("is_success"):

            def stack(i: int, rows: list[tuple[Any, ...]] = rows) -> dict[str, np.ndarray]:
                return {k: np.stack([r[i][k] for r in rows]) for k in rows[0][i]}

            out.append(
                DemoEpisode(
                    stack(0),
                    stack(1),
                    np.stack([r[2] for r in rows]),
                    np.array([r[3] for r in rows], dtype=np.float32),
                    np.array([r[4] for r in rows]),
                    np.array([r[5] for r in rows]),
                )
            )
    env.close()
    if len(out) < n:
        raise RuntimeError(
            f"the scripted guidance succeeded in {len(out)} of {3 * n} episodes on {env_id}; {n} needed"
        )
    return out


def demonstration_count(hp: dict[str, Any], values: dict[str, int]) -> int:
    """Episodes DemoTQC records: the hyperparameters', capped by the budget's (0: plain TQC)."""
    n = int(hp.get("demonstrations", 0))
    return min(n, int(values["demonstrations"])) if n and "demonstrations" in values else n


def buffer_size(hp: dict[str, Any], env: gym.Env, steps: int, demos: int) -> int:
    """The HER buffer's size: the whole budget and the demonstrations (capped by the hyperparameters')."""
    demo_steps = demos * int(getattr(env.spec, "max_episode_steps", None) or 1000)
    return min(int(hp["buffer_size"]), steps + demo_steps)


def make_model(hp: dict[str, Any], env: gym.Env, steps: int, seed: int, demos: int | None = None) -> Any:
    """TQC (or DemoTQC) with a HER replay buffer; the buffer holds the whole budget and the demonstrations.

    ``demos``: the demonstration episodes it will hold (default the hyperparameters').
    """
    from stable_baselines3 import HerReplayBuffer

    cls = model_class(hp)
    extra: dict[str, Any] = {}
    demos = int(hp.get("demonstrations", 0)) if demos is None else demos
    if hp.get("demonstrations", 0):
        extra = {k: hp[k] for k in ("demo_weight", "demo_batch_size", "q_filter")}
    return cls(
        "MultiInputPolicy",
        env,
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs={
            "goal_selection_strategy": hp["goal_selection_strategy"],
            "n_sampled_goal": hp["n_sampled_goal"],
        },
        buffer_size=buffer_size(hp, env, steps, demos),
        learning_rate=hp["learning_rate"],
        learning_starts=hp["learning_starts"],
        batch_size=hp["batch_size"],
        tau=hp["tau"],
        gamma=hp["gamma"],
        train_freq=hp["train_freq"],
        gradient_steps=hp["gradient_steps"],
        ent_coef=hp["ent_coef"],
        top_quantiles_to_drop_per_net=hp["top_quantiles_to_drop_per_net"],
        policy_kwargs={
            "net_arch": list(hp["net_arch"]),
            "n_critics": hp["n_critics"],
            "n_quantiles": hp["n_quantiles"],
        },
        seed=seed,
        device="cpu",
        verbose=0,
        **extra,
    )


def validation_plan(hp: dict[str, Any]) -> tuple[int, int] | None:
    """(every, episodes) of the entry's model selection (``validation_every`` env steps,
    ``validation_episodes``), or ``None`` where it has none (the last model is the run's)."""
    every, n = hp.get("validation_every", 0), hp.get("validation_episodes", 0)
    if not every and not n:
        return None
    if not all(isinstance(v, int) and not isinstance(v, bool) for v in (every, n)) or every < 1 or n < 1:
        raise ValueError(
            f"validation_every and validation_episodes must both be positive integers, got {every} and {n}"
        )
    return every, n


def validation_success(policy: Any, env_id: str, seed: int, episodes: int) -> float:
    """The policy's success alone (``control="agent"``) in the run's validation episodes: episode
    ``i`` reset from ``derived_seed(seed, VALIDATION_SALT, i)``, the same episodes at every
    validation, none of the protocol's (no eval seed, no test partner)."""
    env = gym.make(env_id, control="agent")
    wins = 0
    for i in range(episodes):
        _, _, info, _ = _rollout(env, policy, derived_seed(seed, VALIDATION_SALT, i))
        wins += bool(info["is_success"])
    env.close()
    return wins / episodes


def _capture() -> Any:
    """An SB3 logger output that keeps the last values of ``train/`` and ``rollout/``."""
    from stable_baselines3.common.logger import KVWriter

    class Capture(KVWriter):
        def __init__(self) -> None:
            self.values: dict[str, float] = {}

        def write(self, key_values: dict[str, Any], key_excluded: dict[str, Any], step: int = 0) -> None:
            for k, v in key_values.items():
                if k.startswith(("train/", "rollout/")) and isinstance(v, int | float | np.floating):
                    self.values[k] = float(v)

    return Capture()


def _callbacks(bar: Any, extra: Any) -> Any:
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList

    class Progress(BaseCallback):
        def _on_step(self) -> bool:
            bar.update(1)
            return True

    return CallbackList([Progress(), *([] if extra is None else [extra])])


def train(
    card: TaskCard,
    env_id: str,
    seed: int,
    values: dict[str, int],
    run_dir: Path,
    progress: bool = True,
    callback: Any = None,
    algo: str = ALGO,
) -> tuple[Any, dict[str, Any]]:
    """Train one seed to ``values["steps"]``, resuming from its checkpoint; (model, progress state).

    ``callback``: an extra SB3 callback (tests stop a run with it, as a kill would). ``algo``:
    tqc_her, or tqc_her_plain (the same without demonstrations).
    """
    import torch
    from stable_baselines3.common.logger import Logger
    from tqdm.auto import tqdm

    torch.set_num_threads(1)  # small networks: one thread is fastest, and runs can go side by side
    hp = hyperparameters(env_id, algo)
    TQC = model_class(hp)
    steps, every = values["steps"], values["checkpoint_steps"]
    demos = demonstration_count(hp, values)
    env = _train_env(env_id, hp)
    atomic_write_json(
        run_dir / "config.json",
        {
            "algo": algo,
            "task": env_id,
            "seed": seed,
            "budget_values": values,
            "hyperparameters": hp,
            "buffer_size": buffer_size(hp, env, steps, demos),
            "demonstrations": demos,
            "command": " ".join([Path(sys.executable).name, *sys.argv]),
            "commit": git_commit(),
            "node": run_log.node(),
        },
    )
    ckpt = recover(run_dir / "checkpoint")
    capture = _capture()
    if (ckpt / "progress.json").exists():
        import json

        state = json.loads((ckpt / "progress.json").read_text())
        model = TQC.load(ckpt / "model.zip", env=env, device="cpu")
        with warnings.catch_warnings():
            # HER ends the episode the checkpoint cut off (SB3 warns of it); the env is reset on resume.
            warnings.filterwarnings("ignore", "The last trajectory in the replay buffer will be truncated")
            model.load_replay_buffer(ckpt / "buffer.pkl")
        model.set_random_seed(resumed_seed(seed, state["steps"]))
        state["resumed_at"].append(state["steps"])
        point = run_log.resumed(
            f"{algo} seed {seed}",
            ckpt,
            f"step {state['steps']} of {steps}",
            state["wall_time_s"],
            steps=state["steps"],
        )
        state.setdefault("resumed_from", []).append(point)  # older checkpoints lack the list
    else:
        model = make_model(hp, env, steps, resumed_seed(seed, 0), demos)
        state = {"steps": 0, "wall_time_s": 0.0, "resumed_at": [], "resumed_from": [], "curve": []}
        if demos:  # the scripted guidance's episodes, in the buffer before any step
            start = time.perf_counter()
            episodes = demonstrations(env_id, hp, demos, seed)
            state["demonstration_transitions"] = model.add_demonstrations(episodes)
            state["wall_time_s"] += time.perf_counter() - start  # recording them is training time
    model.set_logger(Logger(folder=None, output_formats=[capture]))
    bar = tqdm(
        total=steps,
        initial=state["steps"],
        desc=f"{algo} {env_id} seed {seed}",
        unit="step",
        disable=not progress,
        leave=False,
    )
    callbacks = _callbacks(bar, callback)
    plan = validation_plan(hp)
    state.setdefault("validation", [])
    while state["steps"] < steps:
        start = time.perf_counter()
        chunk = min(every - state["steps"] % every, steps - state["steps"])
        if plan is not None:  # a validation point also ends a chunk
            chunk = min(chunk, plan[0] - state["steps"] % plan[0])
        model.learn(chunk, reset_num_timesteps=False, callback=callbacks, progress_bar=False)
        state["steps"] = int(model.num_timesteps)
        best = False
        # validated every plan[0] steps and at the end (a budget need not be a multiple of it)
        if plan is not None and (state["steps"] % plan[0] == 0 or state["steps"] >= steps):
            success = validation_success(sb3_policy(model), env_id, seed, plan[1])
            state["validation"].append({"steps": state["steps"], "success": success})
            # the best so far; a tie goes to the later (longer-trained) model
            best = state.get("best") is None or success >= state["best"]["success"]
            if best:
                state["best"] = {"steps": state["steps"], "success": success}
        state["wall_time_s"] += time.perf_counter() - start  # validating is training time
        row = {"steps": state["steps"], "wall_time_s": round(state["wall_time_s"], 3)}
        if state["validation"] and state["validation"][-1]["steps"] == state["steps"]:
            row["validation_success"] = state["validation"][-1]["success"]
        state["curve"].append({**row, **{k: round(v, 6) for k, v in sorted(capture.values.items())}})
        save_checkpoint(model, ckpt, state, best=best)
        atomic_write_csv(run_dir / "curve.csv", state["curve"])
        bar.set_postfix(success=f"{capture.values.get('rollout/success_rate', 0.0):.2f}")
    bar.close()
    if state.get("best") is not None:  # the run's model is the one that validated best
        model.save(run_dir / "last_model.zip")
        model = model_class(hp).load(ckpt / "best_model.zip", env=env, device="cpu")
    env.close()
    return model, state


def load_model(env_id: str, path: str | Path, policy: bool = True, algo: str = ALGO) -> Any:
    """A trained TQC + HER model (SB3 needs an env to rebuild the HER buffer); ``policy``: as ``obs -> action``.

    ``algo``: the one that trained it (tqc_her_plain's is sb3-contrib's TQC itself).
    """
    import torch

    torch.set_num_threads(1)
    cls = model_class(hyperparameters(env_id, algo))
    model = cls.load(path, env=gym.make(env_id, control="agent"), device="cpu")
    return sb3_policy(model) if policy else model


def model_policy(path: str | Path) -> Any:
    """The policy (``obs -> action``) of a saved TQC + HER model of either teleop task: what
    ``hrc-bench evaluate --policy model.zip`` runs (the card's ``[task] model_policy``).

    DemoTQC where the file holds its demonstration settings (pick-and-place's ``tqc_her``), else
    sb3-contrib's TQC (reach's, and ``tqc_her_plain``'s); SB3 needs an env to rebuild the HER
    buffer, and both teleop tasks have the same spaces.
    """
    import json
    import zipfile

    import torch

    path = Path(path)
    if path.suffix != ".zip" or not path.is_file():
        raise ValueError(f"{path}: not a saved TQC + HER model (a model.zip file)")
    try:
        with zipfile.ZipFile(path) as z:
            data = json.loads(z.read("data"))
    except (zipfile.BadZipFile, KeyError, ValueError) as e:
        raise ValueError(f"{path}: not a stable-baselines3 model file ({e})") from None
    from sb3_contrib import TQC

    from hrc_bench.algos.tqc_demo import DemoTQC

    cls: type[TQC] = DemoTQC if "demo_weight" in data else TQC
    torch.set_num_threads(1)
    env = gym.make("HRC/TeleopAssist-v0", control="agent")
    return sb3_policy(cls.load(path, env=env, device="cpu"))


# -- evaluation ----------------------------------------------------------------------------------
def _rollout(
    env: gym.Env, policy: Any, seed: int, options: dict[str, Any] | None = None
) -> tuple[float, int, dict[str, Any], dict[str, Any]]:
    """One episode (reset with ``options``): return, length, last info, and per-step series (weights, operator, fused)."""
    if hasattr(policy, "reset"):
        policy.reset(seed)
    obs, info = env.reset(seed=seed, options=options)
    ret, length = 0.0, 0
    weights: list[float] = []
    operator: list[list[float]] = []
    fused: list[list[float]] = [list(START)]
    actions: list[Any] = []
    while True:
        action = policy(obs)
        actions.append(logged(action))
        obs, reward, terminated, truncated, info = env.step(action)
        ret += float(reward)
        length += 1
        weights.append(float(info["agent_weight"]))
        if info["operator_command"] is not None:
            operator.append(info["operator_command"])
        fused.append(info["fused_command"])
        if terminated or truncated:
            return (
                ret,
                length,
                info,
                {"weights": weights, "operator": operator, "fused": fused, "actions": actions},
            )


def guidance_trajectory(
    env_id: str,
    seed: int,
    guidance: Any = None,
    env: gym.Env | None = None,
    options: dict[str, Any] | None = None,
) -> np.ndarray:
    """The agent's guidance from reset seed ``seed``: its commands alone (``control="agent"``), from the start.

    ``guidance``: a policy ``obs -> action``; default the scripted expert guidance. ``options``: the
    episode's reset options (the card's ``reset_options``, as the episode it scores had).
    """
    from hrc_bench.teleop_assist.expert import ScriptedTeleopGuidance

    own = env is None
    env = gym.make(env_id, control="agent") if env is None else env
    _, _, _, series = _rollout(env, ScriptedTeleopGuidance() if guidance is None else guidance, seed, options)
    if own:
        env.close()
    return np.asarray(series["fused"], dtype=np.float64)


def evaluate_mode(
    policy: Any,
    card: TaskCard,
    env_id: str,
    control: str,
    *,
    policy_id: str,
    train_seed: int | None = None,
    episodes_per_condition: int | None = None,
    progress: bool = False,
    guidance_cache: dict[int, np.ndarray] | None = None,
) -> list[dict[str, Any]]:
    """The protocol's episodes of ``policy`` under ``control``; one flat record per episode (see module)."""
    from tqdm.auto import tqdm

    card = card.for_id(env_id)  # a variant's own revision and reset options
    plan_card = card
    if episodes_per_condition is not None:
        plan_card = dataclasses.replace(card, episodes_per_product=episodes_per_condition)
    plan = list(episodes(plan_card, eval_humans(card, env_id)))
    cache = {} if guidance_cache is None else guidance_cache
    envs: dict[str, gym.Env] = {}
    guide_env: gym.Env | None = None
    records = []
    for ep in tqdm(plan, desc=f"evaluate {policy_id} ({control})", disable=not progress, unit="ep"):
        if ep.human not in envs:
            envs[ep.human] = gym.make(env_id, control=control, human=ep.human)
        options = card.episode_options(ep.product)
        ret, length, info, series = _rollout(envs[ep.human], policy, ep.reset_seed, options)
        dtw = None
        if series["operator"]:
            if ep.reset_seed not in cache:
                guide_env = guide_env or gym.make(env_id, control="agent")
                cache[ep.reset_seed] = guidance_trajectory(
                    env_id, ep.reset_seed, env=guide_env, options=options
                )
            dtw = round(training_score([START, *series["operator"]], cache[ep.reset_seed]), 6)
        records.append(
            episode_record(card, env_id, ep, policy_id, train_seed, ret, length, info["is_success"])
            | {
                "control": control,
                "operation_time": float(info["operation_time"]),
                "mean_agent_weight": float(info["mean_agent_weight"]),
                "dtw_score": dtw,
                "operator_effort": float(info["operator_effort"]),
                "env_kwargs": {"control": control},
                **action_log(series["actions"]),
            }
        )
    for env in [*envs.values(), *([] if guide_env is None else [guide_env])]:
        env.close()
    return records


def dtw_score(
    env_id: str, human: str, seed: int, control: str = "human", guidance: Any = None
) -> dict[str, Any]:
    """Score one operator episode against the guidance from the same reset seed (the study's training score).

    ``control="human"`` is the study's training phase: the operator alone, the agent only showing
    its guidance. Returns the score (0..100), the DTW distance (m) and both trajectories' lengths.
    """
    from hrc_bench.teleop_assist.dtw import dtw_distance

    if control not in ("human", "human_agent", "human_human"):
        raise ValueError(
            f"control must be human, human_agent or human_human (with an operator), got {control!r}"
        )
    env = gym.make(env_id, control=control, human=human)
    agent: Any = _Zero()
    if control == "human_agent":
        from hrc_bench.teleop_assist.expert import ScriptedTeleopGuidance

        agent = ScriptedTeleopGuidance() if guidance is None else guidance
    _, _, info, series = _rollout(env, agent, seed)
    env.close()
    operator = np.asarray([START, *series["operator"]])
    guide = guidance_trajectory(env_id, seed, guidance)
    return {
        "score": training_score(operator, guide),
        "distance_m": dtw_distance(operator, guide),
        "operator_points": len(operator),
        "guidance_points": len(guide),
        "success": bool(info["is_success"]),
        "operation_time": float(info["operation_time"]),
    }


# -- runs and results files -------------------------------------------------------------------
def seed_run(
    card: TaskCard,
    env_id: str,
    seed: int,
    values: dict[str, int],
    run_dir: Path,
    progress: bool = True,
    guidance_cache: dict[int, np.ndarray] | None = None,
    algo: str = ALGO,
) -> dict[str, Any]:
    """Train (or resume) one seed, evaluate it in human_agent and agent; a finished seed is reused."""
    import json

    label = f"{algo} seed {seed}"
    done = run_dir / "eval.json"

    def final_test(policy: Any) -> dict[str, list[dict[str, Any]]]:
        """The protocol's episodes of the trained policy beside the test partners and alone."""
        return {
            mode: evaluate_mode(
                policy,
                card,
                env_id,
                mode,
                policy_id=algo,
                train_seed=seed,
                episodes_per_condition=values["episodes_per_condition"],
                progress=progress,
                guidance_cache=guidance_cache,
            )
            for mode in ("human_agent", "agent")
        }

    if done.exists():
        run_log.reused(label, done)
        summary = json.loads(done.read_text())
        was = run_log.stale_revisions([r for m in summary["records"].values() for r in m], card.revision)
        if was:  # the card's evaluation changed since: tested again from the saved model, not retrained
            summary["records"] = final_test(load_model(env_id, run_dir / "model.zip", algo=algo))
            run_log.retested(label, summary, was, card.revision, git_commit())
            atomic_write_json(done, summary)
        return dict(summary)
    if (run_dir / "model.zip").exists() and not (run_dir / "checkpoint").exists():
        model = load_model(
            env_id, run_dir / "model.zip", policy=False, algo=algo
        )  # trained, killed in evaluation
        state = json.loads((run_dir / "train.json").read_text())
        point = run_log.resumed(
            label,
            run_dir / "model.zip",
            f"evaluation (trained {state['steps']} steps)",
            state["wall_time_s"],
            steps=state["steps"],
        )
        state.setdefault("resumed_from", []).append(point)
    else:
        model, state = train(card, env_id, seed, values, run_dir, progress, algo=algo)
        model.save(run_dir / "model.zip")
        atomic_write_json(run_dir / "train.json", state)
        shutil.rmtree(run_dir / "checkpoint", ignore_errors=True)
    records = final_test(sb3_policy(model))
    summary = {
        "seed": seed,
        "records": records,
        "train_wall_time_s": round(state["wall_time_s"], 3),
        "resumed_at": state["resumed_at"],
        "resumed_from": state.get("resumed_from", []),
        "curve": state["curve"],
    }
    if state.get("best") is not None:  # the model evaluated is the one that validated best
        summary["validation"] = state["validation"]
        summary["best"] = state["best"]
    atomic_write_json(done, summary)
    return summary


def reference_run(
    card: TaskCard,
    env_id: str,
    mode: str,
    values: dict[str, int],
    folder: Path,
    progress: bool = True,
    guidance_cache: dict[int, np.ndarray] | None = None,
) -> list[dict[str, Any]]:
    """Records of a reference mode (human_human, human, random), evaluated once and reused."""
    import json

    from hrc_bench.evaluation.policies import RandomPolicy

    path = folder / f"{mode}.json"
    if path.exists():
        kept = list(json.loads(path.read_text()))
        was = run_log.stale_revisions(kept, card.revision)
        if not was:
            return kept
        run_log.say(
            f"{mode}: its records are of protocol revision {', '.join(was)}; evaluating again under {card.revision}"
        )
    if mode == "random":
        policy: Any = RandomPolicy(gym.make(env_id).action_space)
        control, policy_id = "human_agent", "builtin:random"
    else:
        policy, control, policy_id = _Zero(), mode, mode
    records = evaluate_mode(
        policy,
        card,
        env_id,
        control,
        policy_id=policy_id,
        episodes_per_condition=values["episodes_per_condition"],
        progress=progress,
        guidance_cache=guidance_cache,
    )
    atomic_write_json(path, records)
    return records


def _rate(records: list[dict[str, Any]], key: str) -> float:
    return float(np.mean([r[key] for r in records]))


def train_and_evaluate(
    task: str,
    teleop_task: str | None,
    seeds: list[int],
    budget: str = "smoke",
    out: Path = Path("runs"),
    progress: bool = True,
    publish: bool = False,
    override: dict[str, int] | None = None,
    write_results: bool = True,
    algo: str = ALGO,
) -> list[Path]:
    """Every seed and every reference; write and return the results files (one per mode).

    With no ``seeds`` only the references (human_human, human, random) are evaluated and written.
    ``algo="tqc_her_plain"``: the same without demonstrations, written as its own two files (the
    references are tqc_her's).
    ``write_results=False``: the seeds are trained and evaluated into their folders, nothing else
    (no references, no results file); returns ``[]``.
    """
    from tqdm.auto import tqdm

    card, env_id, teleop_task = env_id_for(task, teleop_task)
    hp = hyperparameters(env_id, algo)  # fail before any work on a missing entry
    values = resolve_budget(card, budget, teleop_task, override)
    if algo == PLAIN and not seeds:
        raise ValueError(f"{PLAIN} writes no references ({ALGO}'s are the same): give it seeds")
    base = Path(out) / algo / slug(env_id) / budget
    start = time.perf_counter()
    cache: dict[int, np.ndarray] = {}
    reused = {s for s in seeds if (base / f"seed{s}" / "eval.json").exists()}
    summaries = [
        seed_run(card, env_id, s, values, base / f"seed{s}", progress, cache, algo)
        for s in tqdm(seeds, desc=f"{algo} {env_id} [{budget}]", unit="seed", disable=not progress)
    ]
    if not write_results:
        run_log.trained_only(algo, seeds, base)
        return []
    modes = REFERENCES if algo == ALGO else ()
    references = {
        m: reference_run(card, env_id, m, values, base / "references", progress, cache) for m in modes
    }
    config = {**hp, "budget": values, "teleop_task": teleop_task}
    # the resume points go to training.time, with the times they explain
    runs = {
        str(s["seed"]): {k: v for k, v in s.items() if k not in ("records", "resumed_from")}
        for s in summaries
    }
    trained = {m: [r for s in summaries for r in s["records"][m]] for m in ("human_agent", "agent") if seeds}
    wall = sum(s["train_wall_time_s"] for s in summaries)
    times = {
        s["seed"]: run_log.seed_time(s["train_wall_time_s"], s.get("resumed_from", []), s["seed"] in reused)
        for s in summaries
    }
    time_block = run_log.time_block(times, time.perf_counter() - start)  # training and every evaluation
    paths = []
    for mode in (*trained, *modes):
        is_trained = mode in trained
        records = trained[mode] if is_trained else references[mode]
        results = results_file(
            records,
            method=(PLAIN_METHODS if algo == PLAIN else METHODS)[mode],
            task=env_id,
            budget=budget,
            train_seeds=seeds if is_trained else [],
            hyperparameters=config if is_trained else {"control": records[0]["control"]},
            wall_time_s=wall if is_trained else None,
            training={
                "runs": runs,
                "time": time_block,
                "trained_with": "no one (the agent alone, control=agent)",
            }
            if is_trained
            else {},
            human_minutes=card.human_minutes_for(budget, algo) if is_trained else None,
        )
        name = f"{(PLAIN_FILES if algo == PLAIN else FILES)[mode]}_{slug(env_id)}_{budget}.json"
        paths.append(atomic_write_json(Path(out) / "submissions" / name, results))
        if publish:
            atomic_write_json(Path("leaderboards") / "submissions" / name, results)
        ok = [r["operation_time"] for r in records if r["success"]]
        timing = f"operation time of successes {np.mean(ok):.1f} s" if ok else "no success to time"
        print(
            f"{env_id} [{budget}] {mode:<11}: success {_rate(records, 'success'):.1%}, {timing}, agent weight "
            f"{_rate(records, 'mean_agent_weight'):.2f} ({len(records)} episodes)"
        )
    return paths


def train_command(
    algo: str, task: str, seeds: list[int] | None, budget: str, out: Path, human: str | None, progress: bool
) -> list[Path]:
    """``hrc-bench train``'s entry for the task (the card's ``[task] driver``): TQC + HER (or plain TQC
    + HER) alone on the task's mode, every seed (default 0-4), evaluated in every control mode
    (baselines/tqc_her.py). The operators are the card's; ``human`` is refused."""
    if algo not in ALGOS:
        raise ValueError(f"{task} trains {', '.join(ALGOS)} (baselines/tqc_her.py); got --algo {algo}")
    if human is not None:
        raise ValueError(
            f"{task} trains its agent alone and evaluates it with the card's operators; --human is not an option here"
        )
    seeds = seeds if seeds is not None else list(range(5))
    return train_and_evaluate(task, None, seeds, budget, out, progress, algo=algo)
