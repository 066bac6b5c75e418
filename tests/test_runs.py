"""Baseline runs: convergence metric, run folders, resume after a crash, clear errors."""

from __future__ import annotations

import functools
import importlib.util
import json
import socket
from pathlib import Path
from types import ModuleType

import pytest

import hrc_bench  # noqa: F401
from hrc_bench.algos import model_class
from hrc_bench.letter_assembly import datasets
from hrc_bench.letter_assembly import driver as runs
from hrc_bench.letter_assembly.datasets import DatasetMissingError
from hrc_bench.training.hyperparams import load_hyperparams

TASK = "HRC/LetterAssembly-v0"
TINY = {"pretrain_steps": 30, "episodes": 4, "demonstrations": 3}
ROOT = Path(__file__).resolve().parents[1]


def dqfd_script() -> ModuleType:
    """baselines/dqfd.py, imported as a module."""
    spec = importlib.util.spec_from_file_location("dqfd_script", ROOT / "baselines" / "dqfd.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_episodes_to_convergence():
    f = runs.episodes_to_convergence
    assert f([[7, 7, 7]] * 4, 7) == 0
    assert f([[1, 7, 7], [7, 7, 7], [3, 7, 7], [7, 7, 7], [7, 7, 7]], 7) == 3
    assert f([[7, 7, 7], [7, 7, 6]], 7) is None


def test_hyperparameters_have_no_silent_default():
    assert load_hyperparams("dqfd", TASK)["margin"] == 0.8
    with pytest.raises(ValueError, match=r"dqfd.toml has no hyperparameters for 'HRC/Nope-v0'"):
        load_hyperparams("dqfd", "HRC/Nope-v0")
    with pytest.raises(ValueError, match=r"unknown algorithm 'ppo'"):
        model_class("ppo")


def test_missing_dataset_says_how_to_build_it(tmp_path):
    with pytest.raises(DatasetMissingError, match=r"hrc-bench datasets build --task HRC/LetterAssembly-v0"):
        runs.train_and_evaluate("dqfd", TASK, [0], out=tmp_path, progress=False, override=TINY)


def test_run_resumes_after_a_crash(tmp_path, monkeypatch, capsys):
    """Killed after its checkpoint at episode 2, the run resumes there (as a --train-only job: no results
    file), says so, and the call that merges it reuses it; the times add up."""
    datasets.build(TASK, "expert")
    monkeypatch.setattr(runs, "CHECKPOINT_EVERY", 2)
    import hrc_bench.algos.dqfd as dqfd

    real = dqfd.train_episodes
    calls = []

    def crashing(model, episodes, *args, **kwargs):
        calls.append(episodes)
        if len(calls) == 3:
            raise RuntimeError("simulated crash")
        return real(model, episodes, *args, **kwargs)

    monkeypatch.setattr(dqfd, "train_episodes", crashing)
    with pytest.raises(RuntimeError, match="simulated crash"):
        runs.train_and_evaluate("dqfd", TASK, [0], out=tmp_path, progress=False, override=TINY)
    seed_dir = tmp_path / "dqfd" / "letter_assembly" / "smoke" / "seed0"
    progress = json.loads((seed_dir / "checkpoint" / "progress.json").read_text())
    assert progress["episodes"] == 2 and len(progress["returns"]) == 2
    assert json.loads((seed_dir / "config.json").read_text())["budget_values"]["episodes"] == 4

    calls.clear()
    monkeypatch.setattr(dqfd, "train_episodes", real)
    # Resumed by baselines/dqfd.py --train-only (the main job's per-seed job, here at TINY's budget):
    # the seed's folder is finished, no results file is written, even with --publish.
    monkeypatch.setattr(runs, "train_and_evaluate", functools.partial(runs.train_and_evaluate, override=TINY))
    monkeypatch.setenv("HRC_BENCH_RAY_NODE_ID", "node-7")
    monkeypatch.chdir(tmp_path)  # --publish would write leaderboards/ here
    script = ["--task", TASK, "--seeds", "0", "--out", str(tmp_path), "--no-progress"]
    capsys.readouterr()
    assert dqfd_script().main([*script, "--train-only", "--publish"]) == 0
    ckpt = seed_dir / "checkpoint"
    out, err = capsys.readouterr()
    assert f"dqfd seed 0: resumed from {ckpt} at episode 2 of 4\n" in err
    assert out == (
        f"dqfd: trained seed(s) 0 into {seed_dir.parent}; no results file (--train-only): "
        "run again without it, with every seed, to write it\n"
    )
    assert not (tmp_path / "submissions").exists() and not (tmp_path / "leaderboards").exists()
    config = json.loads((seed_dir / "config.json").read_text())
    assert config["node"] == {"host": socket.gethostname(), "ray_node_id": "node-7"}
    curve = json.loads((seed_dir / "curve.json").read_text())
    assert len(curve["returns"]) == 4 and len(curve["epsilon"]) == 4 and len(curve["greedy"]) == 5
    assert curve["returns"][:2] == progress["returns"]
    assert not (seed_dir / "checkpoint").exists() and (seed_dir / "model.zip").exists()

    # The same command without it merges: the finished seed is reused, the results file written.
    assert dqfd_script().main(script) == 0
    out, err = capsys.readouterr()
    assert err == f"dqfd seed 0: finished earlier, reusing its results ({seed_dir / 'eval.json'})\n"
    path = tmp_path / "submissions" / "dqfd_letter_assembly_smoke.json"
    assert out.endswith(f"wrote {path}\n")
    results = json.loads(path.read_text())
    assert results["meta"]["method"] == "DQfD" and results["meta"]["train_seeds"] == [0]
    assert {r["train_seed"] for r in results["records"]} == {0}
    assert results["records"] == json.loads((seed_dir / "eval.json").read_text())["records"]
    assert "0" in results["training"]["episodes_to_convergence"]
    times = results["training"]["time"]
    assert times["seeds"]["0"] == {
        "status": "reused",
        "train_time_total_s": curve["train_wall_time_s"],
        "train_time_this_attempt_s": 0.0,
        "resumed_from": [  # the attempts that trained it: the crashed one, then the resumed one
            {"checkpoint": str(ckpt), "episode": 2, "train_time_s": round(progress["wall_time_s"], 3)}
        ],
    }
    assert 0 < progress["wall_time_s"] < curve["train_wall_time_s"]  # the first 2 episodes came before
    assert times["train_time_total_s"] == results["meta"]["wall_time_s"] == curve["train_wall_time_s"]
    assert times["train_time_this_attempt_s"] == 0.0
    assert times["wall_time_this_attempt_s"] == results["training"]["elapsed_s"]

    from hrc_bench.results.schema import load_results

    load_results(path)
