"""Re-evaluate a published baseline from its saved models, adding the action logs ``verify`` replays.

    python baselines/reevaluate.py leaderboards/submissions/dqfd_letter_assembly_full.json [...] [--runs runs/full]

For each run (policy, train seed) of the results file, the run's saved model is loaded from the
run folder the baseline script wrote (``--runs``: its ``--out``), evaluated again under the
protocol (:func:`hrc_bench.evaluation.protocol.evaluate`, which now records every episode's actions), and
the new records must reproduce the file's on every recorded field: the envs and policies are
deterministic, so this is a check, not an approximation. Only then is the file rewritten with
the new records (metadata and training results kept; ``training.reevaluated`` says when and
how). A mismatch stops with the first differing field and writes nothing.

Untrained reference policies (random, expert, hold, oracle) are rebuilt by name. TeleopAssist's
files come from ``baselines/tqc_her.py``, which re-evaluates a finished seed from its
``model.zip`` when its ``eval.json`` is removed.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import gymnasium as gym

from hrc_bench.cards import load_card, slug

MODEL_PATHS = {
    # policy id -> (model path under RUNS/<algo>/<task>/<budget>/, loader)
    "dqfd": ("dqfd/{task}/{budget}/seed{seed}/model.zip", "dqfd"),
    "dqn": ("dqn/{task}/{budget}/seed{seed}/model.zip", "dqn"),
    "td3": ("td3/{task}/{budget}/run{seed}/setup_i/best/model.zip", "td3"),
    "td3_help": ("td3/{task}/{budget}/run{seed}/setup_iia/best/model.zip", "td3_help"),
    "td3_no_help": ("td3/{task}/{budget}/run{seed}/setup_iib/best/model.zip", "td3"),
    "cnn-d1": ("cnn/{task}/d1/{budget}/seed{seed}/model.pt", "cnn"),
    "cnn-d1d2": ("cnn/{task}/d1d2/{budget}/seed{seed}/model.pt", "cnn"),
}
COMPARED_SKIP = ("actions", "action_dtype")


def _policy(policy_id: str, train_seed: int | None, task: str, budget: str, runs: Path) -> Any:
    env = gym.make(task)
    if train_seed is None:
        from hrc_bench.evaluation.policies import RandomPolicy, builtin_policy
        from hrc_bench.station_assist.expert import HoldPolicy, StationOracle

        if policy_id == "random":
            return RandomPolicy(env.action_space)
        if policy_id in ("hold", "oracle") and load_card(task).package == "hrc_bench.station_assist":
            return HoldPolicy() if policy_id == "hold" else StationOracle()
        return builtin_policy(policy_id.removeprefix("builtin:"), env)
    if policy_id not in MODEL_PATHS:
        raise SystemExit(f"reevaluate: no saved-model location known for policy {policy_id!r}")
    pattern, kind = MODEL_PATHS[policy_id]
    path = runs / pattern.format(task=slug(task), budget=budget, seed=train_seed)
    if not path.is_file():
        raise SystemExit(f"reevaluate: {path}: no saved model for {policy_id} train seed {train_seed}")
    if kind == "cnn":
        from hrc_bench.station_assist.cnn import CNNPolicy, load_model

        return CNNPolicy(load_model(path))
    import torch

    from hrc_bench.algos import model_class
    from hrc_bench.evaluation.protocol import sb3_policy

    torch.set_num_threads(1)
    return sb3_policy(model_class(kind).load(path, device="cpu"))


def _same(old: dict[str, Any], new: dict[str, Any]) -> str | None:
    for key, value in old.items():
        if key in COMPARED_SKIP:
            continue
        if key not in new or new[key] != value:
            return f"{key}: published {value!r}, re-evaluated {new.get(key)!r}"
    return None


def reevaluate(path: Path, runs: Path) -> Path:
    from hrc_bench.cards import load_card
    from hrc_bench.evaluation.protocol import evaluate, git_commit
    from hrc_bench.io import atomic_write_json
    from hrc_bench.results.submissions import read

    results = read(path)
    data = json.loads(path.read_text(encoding="utf-8"))
    task, budget = results.task, results.meta["budget"]
    card = load_card(task)
    start = time.perf_counter()
    runs_of: dict[tuple[str, Any], list[dict[str, Any]]] = {}
    for r in data["records"]:
        runs_of.setdefault((r["policy"], r["train_seed"]), []).append(r)
    new_records = []
    for (policy_id, train_seed), old in runs_of.items():
        policy = _policy(policy_id, train_seed, task, budget, runs)
        new = evaluate(policy, card, policy_id=policy_id, train_seed=train_seed, env_id=task)
        key = lambda r: (r["eval_seed"], r["human"], r["episode"])  # noqa: E731
        by_key = {key(r): r for r in new}
        for r in old:
            if key(r) not in by_key:
                raise SystemExit(f"reevaluate: {path.name}: episode {key(r)} is not in the protocol now")
            diff = _same(r, by_key[key(r)])
            if diff is not None:
                raise SystemExit(
                    f"reevaluate: {path.name}: {policy_id} seed {train_seed} episode {key(r)} differs: {diff}"
                )
        new_records += [by_key[key(r)] for r in old]
        print(f"  {policy_id} seed {train_seed}: {len(old)} episodes reproduced exactly")
    data["records"] = new_records
    data.setdefault("training", {})["reevaluated"] = {
        "command": " ".join([Path(sys.executable).name, *sys.argv]),
        "commit": git_commit(),
        "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "wall_time_s": round(time.perf_counter() - start, 3),
        "note": "records re-evaluated from the saved models; every published field reproduced, action logs added",
    }
    return atomic_write_json(path, data)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("files", nargs="+", type=Path)
    parser.add_argument(
        "--runs", type=Path, default=Path("runs/full"), help="the run folder (baselines' --out)"
    )
    args = parser.parse_args(argv)
    for path in args.files:
        print(f"{path}:")
        print(f"  wrote {reevaluate(path, args.runs)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
