"""TeleopAssist's TQC + HER baseline: the script at the smoke budget, its results files, resuming."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from hrc_bench.cards import load_card
from hrc_bench.evaluation.scoring import REQUIRED_KEYS
from hrc_bench.leaderboard.tables import build_leaderboard
from hrc_bench.results.schema import load_results

ROOT = Path(__file__).resolve().parents[1]
TASK = "HRC/TeleopAssist-v0"
STEMS = ("tqc_her", "tqc_her_agent", "human_human", "human", "random")
CONTROLS = {
    "tqc_her": "human_agent",
    "tqc_her_agent": "agent",
    "human_human": "human_human",
    "human": "human",
    "random": "human_agent",
}


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "baselines/tqc_her.py", *args],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=600,
        check=False,
    )


def test_smoke_run_writes_results_for_every_mode_and_reuses_a_finished_seed(tmp_path, monkeypatch, capsys):
    """--train-only trains and evaluates the seed into its folder, nothing else; the same command
    without it reuses the seed and writes every mode's results file."""
    monkeypatch.setenv("HRC_BENCH_RAY_NODE_ID", "node-1")  # the subprocesses inherit it
    args = ("--task", TASK, "--mode", "reach", "--seeds", "0", "--budget", "smoke", "--out", str(tmp_path))
    base = tmp_path / "tqc_her" / "teleop_assist" / "smoke"
    run_dir = base / "seed0"
    first = run(*args, "--no-progress", "--train-only")
    assert first.returncode == 0, first.stderr
    assert first.stdout.splitlines()[-1] == (
        f"tqc_her: trained seed(s) 0 into {base}; no results file (--train-only): "
        "run again without it, with every seed, to write it"
    )
    assert not (tmp_path / "submissions").exists() and not (base / "references").exists()
    config = json.loads((run_dir / "config.json").read_text())
    assert config["hyperparameters"]["n_sampled_goal"] == 4 and config["commit"]
    assert config["node"] == {"host": socket.gethostname(), "ray_node_id": "node-1"}
    assert (run_dir / "curve.csv").read_text().startswith("steps,wall_time_s")
    assert not (run_dir / "checkpoint").exists()  # removed once the seed is trained

    finished = (run_dir / "eval.json").stat().st_mtime_ns
    second = run(*args, "--no-progress")
    assert second.returncode == 0, second.stderr
    assert (run_dir / "eval.json").stat().st_mtime_ns == finished  # reused, not retrained
    assert f"tqc_her seed 0: finished earlier, reusing its results ({run_dir / 'eval.json'})" in second.stderr
    submissions = tmp_path / "submissions"
    for stem in STEMS:
        results = load_results(submissions / f"{stem}_teleop_assist_smoke.json")  # validates the schema
        assert results.meta["budget"] == "smoke" and results.meta["task"] == TASK
        assert len(results.records) == 12  # 3 eval seeds x 4 test partners x 1 episode (smoke)
        assert {r["control"] for r in results.records} == {CONTROLS[stem]}
        for r in results.records:
            assert 0 < r["operation_time"] <= 13.0 and 0.0 <= r["mean_agent_weight"] <= 1.0
            assert (r["dtw_score"] is None) == (stem == "tqc_her_agent")
            assert r["dtw_score"] is None or 0.0 <= r["dtw_score"] <= 100.0
    agent = load_results(submissions / "tqc_her_agent_teleop_assist_smoke.json")
    assert {r["mean_agent_weight"] for r in agent.records} == {1.0} and agent.meta["train_seeds"] == [0]
    human = load_results(submissions / "human_teleop_assist_smoke.json")
    assert {r["mean_agent_weight"] for r in human.records} == {0.0} and human.records[0]["train_seed"] is None
    # The leaderboard accepts them under the card's protocol (eval seeds, held-out partners).
    assert build_leaderboard(submissions, tmp_path / "leaderboard")
    times = json.loads((submissions / "tqc_her_teleop_assist_smoke.json").read_text())["training"]["time"]
    assert times["seeds"]["0"]["status"] == "reused" and times["train_time_this_attempt_s"] == 0.0
    assert times["train_time_total_s"] == agent.meta["wall_time_s"]
    assert len([line for line in second.stdout.splitlines() if "[smoke]" in line]) == len(STEMS)

    # `hrc-bench evaluate` runs a saved model (the card's model_policy) to the same episodes.
    from hrc_bench.cli import main as cli

    out = tmp_path / "evaluated.json"
    model = str(run_dir / "model.zip")
    assert (
        cli(
            [
                "evaluate",
                "--task",
                TASK,
                "--policy",
                model,
                "--train-seed",
                "0",
                "--budget",
                "smoke",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    driver = json.loads((run_dir / "eval.json").read_text())["records"]["human_agent"]
    key = [k for k in REQUIRED_KEYS if k != "policy"]  # the policy id: the driver's algo, the CLI's method
    key += ["operation_time", "mean_agent_weight", "operator_effort"]
    assert [[r[k] for k in key] for r in load_results(out).records] == [[r[k] for k in key] for r in driver]
    fake = tmp_path / "fake.zip"
    fake.write_text("not a model")
    capsys.readouterr()
    assert cli(["evaluate", "--task", TASK, "--policy", str(fake), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert (
        err
        == f"hrc-bench evaluate: error: --policy {fake}: {fake}: not a stable-baselines3 model file (File is not a zip file)"
    )

    # A seed and references finished under an older protocol revision: tested again from the
    # saved model, not retrained; every results file is of the card's revision.
    card = load_card(TASK)
    done = run_dir / "eval.json"
    summary = json.loads(done.read_text())
    stale = {
        m: [{**r, "protocol_revision": card.revision - 1} for r in rs] for m, rs in summary["records"].items()
    }
    done.write_text(json.dumps({**summary, "records": stale}))
    ref = base / "references" / "human.json"
    ref.write_text(
        json.dumps([{**r, "protocol_revision": card.revision - 1} for r in json.loads(ref.read_text())])
    )
    third = run(*args, "--no-progress")
    assert third.returncode == 0, third.stderr
    assert (
        f"tqc_her seed 0: its final test re-run under protocol revision {card.revision} (was {card.revision - 1})"
        in third.stderr
    )
    assert f"human: its records are of protocol revision {card.revision - 1}" in third.stderr
    again = json.loads(done.read_text())
    assert again["records"] == summary["records"]  # the same model and protocol: the same episodes
    assert [r["to_revision"] for r in again["reevaluated"]] == [card.revision]
    assert (
        json.loads(ref.read_text())
        == json.loads((submissions / "human_teleop_assist_smoke.json").read_text())["records"]
    )
    for stem in STEMS:
        records = load_results(submissions / f"{stem}_teleop_assist_smoke.json").records
        assert {r["protocol_revision"] for r in records} == {card.revision}


def test_references_only_trains_nothing_and_writes_the_reference_modes(tmp_path):
    result = run(
        "--mode",
        "pick_and_place",
        "--references-only",
        "--budget",
        "smoke",
        "--out",
        str(tmp_path),
        "--no-progress",
    )
    assert result.returncode == 0, result.stderr
    written = sorted(p.name for p in (tmp_path / "submissions").iterdir())
    assert written == sorted(
        f"{stem}_teleop_assist_pick_place_smoke.json" for stem in ("human_human", "human", "random")
    )
    assert not (tmp_path / "tqc_her" / "teleop_assist_pick_place" / "smoke" / "seed0").exists()
    human_human = load_results(tmp_path / "submissions" / "human_human_teleop_assist_pick_place_smoke.json")
    assert {r["control"] for r in human_human.records} == {"human_human"} and len(human_human.records) == 12
    assert all(0 < r["operation_time"] <= 30.0 for r in human_human.records)
    assert any(r["success"] for r in human_human.records)  # the calibrated novices do complete it


def test_a_killed_run_continues_from_its_checkpoint(tmp_path, capsys):
    from stable_baselines3.common.callbacks import BaseCallback

    from hrc_bench.teleop_assist import driver as teleop_runs

    class Kill(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps >= 1000:
                raise KeyboardInterrupt  # as a Ctrl-C or a kill between checkpoints
            return True

    card, env_id, _ = teleop_runs.env_id_for(TASK, "reach")
    values = {"steps": 1200, "checkpoint_steps": 400, "episodes_per_condition": 1}
    run_dir = tmp_path / "seed0"
    with pytest.raises(KeyboardInterrupt):
        teleop_runs.train(card, env_id, 0, values, run_dir, progress=False, callback=Kill())
    state = json.loads((run_dir / "checkpoint" / "progress.json").read_text())
    assert state["steps"] == 800  # the last checkpoint before the kill

    capsys.readouterr()
    model, state = teleop_runs.train(card, env_id, 0, values, run_dir, progress=False)
    ckpt = run_dir / "checkpoint"
    assert capsys.readouterr().err == f"tqc_her seed 0: resumed from {ckpt} at step 800 of 1200\n"
    assert state["resumed_at"] == [800] and model.num_timesteps == 1200
    (point,) = state["resumed_from"]
    assert point["checkpoint"] == str(ckpt) and point["steps"] == 800
    assert 0 < point["train_time_s"] <= state["wall_time_s"]  # the 800 steps before the kill, of all 1200
    assert [row["steps"] for row in state["curve"]] == [400, 800, 1200]
    assert model.replay_buffer.size() == 1200  # the HER buffer came back with the checkpoint
    assert (run_dir / "curve.csv").read_text().count("\n") == 4


def test_the_run_keeps_the_model_that_validated_best_and_a_resumed_run_keeps_it_too(tmp_path, monkeypatch):
    """With validation_every / validation_episodes, every that many steps the model is validated
    alone, and at the end; the run's model is the best so far (a tie goes to the later one), kept in each
    checkpoint, so a killed run resumes with it; the last model is kept beside it."""
    from stable_baselines3.common.callbacks import BaseCallback

    from hrc_bench.teleop_assist import driver as teleop_runs

    card, env_id, _ = teleop_runs.env_id_for(TASK, "reach")
    hp = {**teleop_runs.hyperparameters(env_id), "validation_every": 300, "validation_episodes": 3}
    monkeypatch.setattr(teleop_runs, "hyperparameters", lambda *_a, **_k: dict(hp))
    scores = iter([0.2, 0.6, 0.4, 0.6, 0.5])  # best at 600, tied at 1200 (the later wins)
    validated: list[int] = []

    def validation(policy, env, seed, episodes):
        assert (env, seed, episodes) == (env_id, 0, 3)
        validated.append(1)
        return next(scores)

    monkeypatch.setattr(teleop_runs, "validation_success", validation)

    class Kill(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps >= 1000:
                raise KeyboardInterrupt
            return True

    values = {"steps": 1400, "checkpoint_steps": 400, "episodes_per_condition": 1}
    run_dir = tmp_path / "seed0"
    with pytest.raises(KeyboardInterrupt):
        teleop_runs.train(card, env_id, 0, values, run_dir, progress=False, callback=Kill())
    ckpt = run_dir / "checkpoint"
    state = json.loads((ckpt / "progress.json").read_text())
    # checkpoints at 300 (validation), 400, 600 (validation), 800, 900 (validation); killed before 1000
    assert state["steps"] == 900 and state["best"] == {"steps": 600, "success": 0.6}
    assert [v["steps"] for v in state["validation"]] == [300, 600, 900]
    best_then = teleop_runs.load_model(env_id, ckpt / "best_model.zip", policy=False)
    assert best_then.num_timesteps == 600

    model, state = teleop_runs.train(card, env_id, 0, values, run_dir, progress=False)
    assert [v["steps"] for v in state["validation"]] == [300, 600, 900, 1200, 1400]  # and the end
    assert [v["success"] for v in state["validation"]] == [0.2, 0.6, 0.4, 0.6, 0.5]
    assert state["best"] == {"steps": 1200, "success": 0.6} and len(validated) == 5
    assert model.num_timesteps == 1200  # the best model, not the last
    last = teleop_runs.load_model(env_id, run_dir / "last_model.zip", policy=False)
    assert last.num_timesteps == 1400
    rows = (run_dir / "curve.csv").read_text().splitlines()
    assert rows[0].startswith("steps,wall_time_s,validation_success")
    assert [r.split(",")[0] for r in rows[1:]] == ["300", "400", "600", "800", "900", "1200", "1400"]


def test_validation_is_the_policy_alone_on_its_own_episodes():
    """validation_success: the share of successes alone in episodes reset from the run's validation
    seeds, none of them a protocol episode's; the plan needs both keys, positive."""
    from hrc_bench.evaluation.protocol import episode_seed
    from hrc_bench.evaluation.seeding import VALIDATION_SALT, derived_seed
    from hrc_bench.teleop_assist import driver as teleop_runs
    from hrc_bench.teleop_assist.expert import ScriptedTeleopGuidance

    assert teleop_runs.validation_success(ScriptedTeleopGuidance(), TASK, 0, 4) == 1.0

    class Still:
        def __call__(self, obs):
            import numpy as np

            return np.zeros(4, dtype=np.float32)

    assert teleop_runs.validation_success(Still(), TASK, 0, 4) < 1.0  # the ball is rarely under the start
    card, _, _ = teleop_runs.env_id_for(TASK, "reach")
    protocol = {episode_seed(e, i) for e in card.eval_seeds for i in range(1000)}
    assert not protocol & {derived_seed(s, VALIDATION_SALT, i) for s in card.train_seeds for i in range(100)}
    assert teleop_runs.validation_plan({}) is None
    assert teleop_runs.validation_plan({"validation_every": 2500, "validation_episodes": 20}) == (2500, 20)
    with pytest.raises(ValueError, match="validation_every and validation_episodes must both be positive"):
        teleop_runs.validation_plan({"validation_every": 2500})
    with pytest.raises(ValueError, match=r"must both be positive integers, got 2500\.0 and 20"):
        teleop_runs.validation_plan({"validation_every": 2500.0, "validation_episodes": 20})


def test_bad_input_is_one_line_and_exit_2(tmp_path):
    both = run("--references-only", "--train-only", "--out", str(tmp_path))
    assert both.returncode == 2 and "pass one of them" in both.stderr and both.stderr.count("\n") == 1
    bad = run("--task", "HRC/LetterAssembly-v0", "--out", str(tmp_path))
    assert bad.returncode == 2 and "not a TeleopAssist task" in bad.stderr and bad.stderr.count("\n") == 1
    bad = run("--task", "HRC/TeleopAssistPickPlace-v0", "--mode", "reach", "--out", str(tmp_path))
    assert bad.returncode == 2 and "is the pick_and_place task" in bad.stderr
    bad = run("--mode", "reach", "--algo", "tqc_her_plain", "--out", str(tmp_path))
    assert bad.returncode == 2 and "entry has none: run tqc_her" in bad.stderr and bad.stderr.count("\n") == 1
    assert not (tmp_path / "tqc_her_plain").exists()


def test_the_plain_variant_is_sb3_contribs_tqc_with_no_demonstrations_and_its_own_files(tmp_path):
    """tqc_her_plain: tqc_her's pick-and-place settings less the demonstration keys, trained by
    sb3-contrib's TQC itself (no DemoTQC, nothing in the buffer before the first step), written as
    its own two results files with its own method and policy id, and no references."""
    from sb3_contrib import TQC

    from hrc_bench.algos.tqc_demo import DemoTQC
    from hrc_bench.teleop_assist import driver as teleop_runs

    env_id = "HRC/TeleopAssistPickPlace-v0"
    hp = teleop_runs.hyperparameters(env_id, "tqc_her_plain")
    full = teleop_runs.hyperparameters(env_id)
    assert full["demonstrations"] > 0 and set(full) - set(hp) == set(teleop_runs.DEMONSTRATION_KEYS)
    assert all(hp[k] == full[k] for k in hp)
    assert teleop_runs.model_class(hp) is TQC and teleop_runs.model_class(full) is DemoTQC
    paths = teleop_runs.train_and_evaluate(
        env_id,
        "pick_and_place",
        [0],
        budget="smoke",
        out=tmp_path,
        progress=False,
        override={"steps": 350, "checkpoint_steps": 350},
        algo="tqc_her_plain",
    )
    assert sorted(p.name for p in paths) == [
        "tqc_her_plain_agent_teleop_assist_pick_place_smoke.json",
        "tqc_her_plain_teleop_assist_pick_place_smoke.json",
    ]
    run_dir = tmp_path / "tqc_her_plain" / "teleop_assist_pick_place" / "smoke" / "seed0"
    config = json.loads((run_dir / "config.json").read_text())
    assert config["algo"] == "tqc_her_plain" and config["demonstrations"] == 0
    assert not set(config["hyperparameters"]) & set(teleop_runs.DEMONSTRATION_KEYS)
    assert "demonstration_transitions" not in json.loads((run_dir / "train.json").read_text())
    model = teleop_runs.load_model(env_id, run_dir / "model.zip", policy=False, algo="tqc_her_plain")
    assert type(model) is TQC and model.num_timesteps == 350
    for path in paths:
        results = load_results(path)
        assert results.meta["method"].startswith("Plain TQC + HER ")
        assert {r["policy"] for r in results.records} == {"tqc_her_plain"}
        assert results.meta["train_seeds"] == [0]
        assert json.loads(path.read_text())["training"]["human_minutes"] == 0.0


@pytest.mark.expensive
def test_tqc_her_learns_reach_alone(tmp_path):
    """4,000 steps (3,000 of them with gradient steps) reach the ball from nearly every start.

    33 s on this 2-core CPU (up to 100 s with other jobs on both cores). Two seeds of the same
    settings reach 100% at 4,000 steps, one was at 54% at 3,000 (see tasks/teleop_assist.toml).
    """
    import gymnasium as gym
    import numpy as np

    from hrc_bench.evaluation.protocol import episode_seed, run_episode, sb3_policy
    from hrc_bench.teleop_assist import driver as teleop_runs

    card, env_id, _ = teleop_runs.env_id_for(TASK, "reach")
    values = {"steps": 4000, "checkpoint_steps": 4000, "episodes_per_condition": 1}
    model, _ = teleop_runs.train(card, env_id, 0, values, tmp_path, progress=False)
    env = gym.make(env_id, control="agent")
    policy = sb3_policy(model)
    success = [run_episode(env, policy, episode_seed(1000, i)).info["is_success"] for i in range(30)]
    assert np.mean(success) >= 0.9
