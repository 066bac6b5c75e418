"""baselines/cql_sac.py at the smoke budget, as a user runs it: CQL-SAC, SAC offline and BC; resume; errors."""

from __future__ import annotations

import importlib.util
import json
import socket
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import pytest
import torch as th

import hrc_bench  # noqa: F401
from hrc_bench.cards import load_card
from hrc_bench.cobot_pick_place import datasets as cobot_datasets
from hrc_bench.cobot_pick_place import driver
from hrc_bench.cobot_pick_place.expert import ScriptedPickPlace
from hrc_bench.leaderboard.tables import build_leaderboard
from hrc_bench.results.schema import load_results
from hrc_bench.training.hyperparams import load_hyperparams

ROOT = Path(__file__).resolve().parents[1]
TASK = "HRC/CobotPickPlace-v0"


def script() -> ModuleType:
    spec = importlib.util.spec_from_file_location("cql_sac_script", ROOT / "baselines" / "cql_sac.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def small_datasets(episodes: int = 12) -> None:
    for phase in ("pick", "place"):
        cobot_datasets.build(TASK, "mixed", phase, episodes=episodes)


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "baselines/cql_sac.py", *args],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=600,
        check=False,
    )


@pytest.mark.expensive
@pytest.mark.parametrize(("algo", "method"), [("cql_sac", "CQL-SAC (mixed data)")])
def test_smoke_budget_writes_results_and_a_leaderboard_row(tmp_path, monkeypatch, algo, method):
    """The whole script under the protocol, for the SB3 learner (CQL-SAC; SAC offline is the same
    code with the penalty off, and behaviour cloning's phases go through the same script functions,
    both trained in the tests below; that BC imitates the expert is in tests/test_cql_sac.py): first
    --train-only (the seed's folder, no results file), then again without it (reused, merged)."""
    small_datasets()
    monkeypatch.setenv("HRC_BENCH_RAY_NODE_ID", "node-5")  # the subprocess inherits it
    card = load_card(TASK)
    out = tmp_path / "runs"
    base = out / algo / "cobot_pick_place" / "mixed" / "smoke"
    run_dir = base / "seed0"
    args = ("--algo", algo, "--dataset", "mixed", "--seeds", "0", "--out", str(out), "--no-progress")
    trained = run(*args, "--train-only")
    assert trained.returncode == 0, trained.stderr
    assert trained.stdout.splitlines()[-1] == (
        f"{algo}: trained seed(s) 0 into {base}; no results file (--train-only): "
        "run again without it, with every seed, to write it"
    )
    assert not (out / "submissions").exists() and (run_dir / "eval.json").exists()
    finished = (run_dir / "eval.json").stat().st_mtime_ns
    done = run(*args)  # the finished run is reused: neither trained nor evaluated again
    assert done.returncode == 0, done.stderr
    assert f"{algo} seed 0: finished earlier, reusing its results ({run_dir / 'eval.json'})" in done.stderr
    assert "TSR pick" in done.stdout
    path = out / "submissions" / f"{algo}_mixed_cobot_pick_place_smoke.json"
    results = load_results(path)  # validates it
    assert results.meta["method"] == method and results.meta["budget"] == "smoke"
    at_smoke = card.evaluated_at("smoke")  # smoke evaluates fewer episodes per condition
    assert at_smoke.episodes_per_product < card.episodes_per_product
    per_condition = len(card.eval_seeds) * len(card.test_humans) * at_smoke.episodes_per_product
    assert len(results.records) == 3 * per_condition
    assert {r["phase"] for r in results.records} == {"pick", "place", "pick_and_place"}
    assert {r["human"] for r in results.records} == set(card.test_humans)
    curves = (results.training or {})["curves"]["0"]
    assert [row["gradient_steps"] for row in curves["pick"]] == [150, 300]  # an evaluation per epoch
    assert {"eval_success", "eval_return"} <= set(curves["place"][0])
    header = (run_dir / "pick" / "curve.csv").read_text().splitlines()[0]
    assert header.startswith("epoch,gradient_steps,eval_success,eval_return")
    config = json.loads((run_dir / "config.json").read_text())
    assert config["datasets"]["place"]["card"]["episodes"] == 12 and "commit" in config
    assert config["node"] == {"host": socket.gethostname(), "ray_node_id": "node-5"}
    assert not (run_dir / "pick" / "checkpoint").exists()  # removed once the phase is done
    merged = json.loads(path.read_text())["records"]
    assert merged == json.loads((run_dir / "eval.json").read_text())["records"]
    times = (results.training or {})["time"]
    assert times["seeds"]["0"]["status"] == "reused" and times["train_time_this_attempt_s"] == 0.0
    assert times["train_time_total_s"] == results.meta["wall_time_s"] > 0
    assert (run_dir / "eval.json").stat().st_mtime_ns == finished
    paths = build_leaderboard(out / "submissions", tmp_path / "leaderboards")
    table = next(p for p in paths if p.suffix == ".md").read_text()
    assert method in table
    # A seed finished under an older protocol revision: its sub-policies are tested again, not retrained.
    summary = json.loads((run_dir / "eval.json").read_text())
    stale = [{**r, "protocol_revision": card.revision - 1} for r in summary["records"]]
    (run_dir / "eval.json").write_text(json.dumps({**summary, "records": stale}))
    again = run(*args)
    assert again.returncode == 0, again.stderr
    assert (
        f"{algo} seed 0: its final test re-run under protocol revision {card.revision} (was {card.revision - 1})"
        in again.stderr
    )
    retested = json.loads((run_dir / "eval.json").read_text())
    assert retested["records"] == summary["records"]  # the same sub-policies and protocol: the same episodes
    assert retested["phases"] == summary["phases"]  # nothing trained again
    assert [r["to_revision"] for r in retested["reevaluated"]] == [card.revision]
    assert "re-run" not in run(*args).stderr  # current now: reused as it is


@pytest.mark.parametrize("algo", ["sac", "bc"])
def test_a_killed_phase_resumes_to_the_weights_of_an_uninterrupted_run(tmp_path, monkeypatch, capsys, algo):
    small_datasets(6)
    hp = load_hyperparams("cql_sac", TASK)
    budget = {"pick_gradient_steps": 60, "epoch_steps": 20, "eval_episodes": 1}
    _, straight = driver.train_phase(
        algo, TASK, hp, budget, "mixed", "pick", 3, tmp_path / "a", progress=False
    )

    real = driver.curve_point
    calls = []

    def killed_in_epoch_two(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt  # after epoch 1's checkpoint, before epoch 2's
        return real(*args, **kwargs)

    monkeypatch.setattr(driver, "curve_point", killed_in_epoch_two)
    with pytest.raises(KeyboardInterrupt):
        driver.train_phase(algo, TASK, hp, budget, "mixed", "pick", 3, tmp_path / "b", progress=False)
    progress = json.loads((tmp_path / "b" / "checkpoint" / "progress.json").read_text())
    assert progress["gradient_steps"] == 20
    monkeypatch.setattr(driver, "curve_point", real)
    capsys.readouterr()
    _, resumed = driver.train_phase(
        algo, TASK, hp, budget, "mixed", "pick", 3, tmp_path / "b", progress=False
    )
    ckpt = tmp_path / "b" / "checkpoint"
    line = f"{algo} seed 3 pick: resumed from {ckpt} at gradient step 20 of 60 (epoch 1)\n"
    assert capsys.readouterr().err == line
    assert resumed["resumed_from"] == [
        {"checkpoint": str(ckpt), "gradient_steps": 20, "epoch": 1, "train_time_s": progress["wall_time_s"]}
    ]
    assert straight["resumed_from"] == [] and resumed["train_wall_time_s"] >= progress["wall_time_s"]

    def strip(curve):
        return [{k: v for k, v in row.items() if k != "wall_time_s"} for row in curve]

    assert strip(resumed["curve"]) == strip(straight["curve"]) and len(resumed["curve"]) == 3
    if algo == "bc":
        a = th.load(tmp_path / "a" / "model.pt", weights_only=True)
        b = th.load(tmp_path / "b" / "model.pt", weights_only=True)
        pairs = zip(a["state_dict"].values(), b["state_dict"].values(), strict=True)
    else:
        from hrc_bench.algos.cql_sac import CQLSAC

        a_model = CQLSAC.load(tmp_path / "a" / "model.zip", device="cpu")
        b_model = CQLSAC.load(tmp_path / "b" / "model.zip", device="cpu")
        pairs = zip(a_model.policy.state_dict().values(), b_model.policy.state_dict().values(), strict=True)
    assert all(th.equal(x, y) for x, y in pairs)


@pytest.mark.parametrize("algo", ["sac", "bc"])
def test_the_sub_policy_kept_is_the_best_curve_epoch_not_the_last(tmp_path, monkeypatch, algo):
    small_datasets(6)
    hp = load_hyperparams("cql_sac", TASK)
    scores = iter([0.25, 0.75, 0.5])  # epoch 2 is the best

    def scripted_curve(*args, **kwargs):
        return {"eval_success": next(scores), "eval_return": 1.0}

    monkeypatch.setattr(driver, "curve_point", scripted_curve)
    budget = {"pick_gradient_steps": 60, "epoch_steps": 20, "eval_episodes": 1}
    _, summary = driver.train_phase(
        algo, TASK, hp, budget, "mixed", "pick", 3, tmp_path / "a", progress=False
    )
    assert summary["selected"]["epoch"] == 2 and summary["selected"]["gradient_steps"] == 40
    assert [row["eval_success"] for row in summary["curve"]] == [0.25, 0.75, 0.5]
    # The kept weights are those after epoch 2: a run of two epochs ends with the same ones.
    two_epochs = {**budget, "pick_gradient_steps": 40}
    scores = iter([0.25, 0.75])
    driver.train_phase(algo, TASK, hp, two_epochs, "mixed", "pick", 3, tmp_path / "b", progress=False)
    if algo == "bc":
        a = th.load(tmp_path / "a" / "model.pt", weights_only=True)["state_dict"]
        b = th.load(tmp_path / "b" / "model.pt", weights_only=True)["state_dict"]
    else:
        from hrc_bench.algos.cql_sac import CQLSAC

        a = CQLSAC.load(tmp_path / "a" / "model.zip", device="cpu").policy.state_dict()
        b = CQLSAC.load(tmp_path / "b" / "model.zip", device="cpu").policy.state_dict()
    assert all(th.equal(x, y) for x, y in zip(a.values(), b.values(), strict=True))


def test_the_place_epoch_kept_counts_the_chain_curve_as_much_as_the_place_curve(tmp_path, monkeypatch):
    small_datasets(6)
    hp = load_hyperparams("cql_sac", TASK)
    place = iter([1.0, 0.5, 0.75])  # on place alone, epoch 1 is the best
    chain = iter([0.25, 1.0, 0.5])  # with the chain: 1.25, 1.5, 1.25, so epoch 2
    seen = []

    def scripted_curve(policy, task, phase, humans, episodes):
        seen.append((phase, episodes, isinstance(policy, driver.ChainedPolicy)))
        return {"eval_success": next(chain if phase == "pick_and_place" else place), "eval_return": 1.0}

    monkeypatch.setattr(driver, "curve_point", scripted_curve)
    budget = {"place_gradient_steps": 60, "epoch_steps": 20, "eval_episodes": 2, "chain_eval_episodes": 3}
    pick = ScriptedPickPlace()
    _, summary = driver.train_phase(
        "bc", TASK, hp, budget, "mixed", "place", 3, tmp_path / "a", False, pick=pick
    )
    assert summary["selected"]["epoch"] == 2 and summary["selected"]["chain_success"] == 1.0
    assert seen == [("place", 2, False), ("pick_and_place", 3, True)] * 3
    assert [row["chain_success"] for row in summary["curve"]] == [0.25, 1.0, 0.5]

    # Without a pick sub-policy (or for pick itself) the chain is not scored: place success alone.
    place, seen[:] = iter([1.0, 0.5, 0.75]), []
    _, alone = driver.train_phase("bc", TASK, hp, budget, "mixed", "place", 3, tmp_path / "b", False)
    assert alone["selected"]["epoch"] == 1 and seen == [("place", 2, False)] * 3


def test_chaining_switches_to_the_place_policy_once_the_block_is_picked():
    import gymnasium as gym

    from hrc_bench.cobot_pick_place.expert import ScriptedPickPlace

    expert = ScriptedPickPlace()
    used: list[str] = []

    def sub_policy(name: str):
        def act(obs):
            used.append(name)
            return expert(obs)

        return act

    chained = driver.ChainedPolicy(sub_policy("pick"), sub_policy("place"))
    env = gym.make(TASK, phase="pick_and_place")
    obs, _ = env.reset(seed=5)
    picked_at = None
    for t in range(40):
        obs, _, terminated, truncated, info = env.step(chained(obs))
        if info["picked"] and picked_at is None:
            picked_at = t
        if terminated or truncated:
            break
    assert info["is_success"] and picked_at is not None
    assert used == ["pick"] * (picked_at + 1) + ["place"] * (len(used) - picked_at - 1)
    assert driver.placing(gym.make(TASK, phase="place").reset(seed=0)[0])
    assert not driver.placing(gym.make(TASK, phase="pick").reset(seed=0)[0])


def test_bad_input_is_one_line(capsys):
    module = script()
    assert module.main(["--dataset", "great", "--seeds", "0"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "unknown dataset tier 'great'" in err
    assert module.main(["--dataset", "mixed", "--seeds", "0"]) == 2  # not built in this test's folder
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"build it with `hrc-bench datasets build --task {TASK}`" in err
    assert module.main(["--task", "HRC/LetterAssembly-v0"]) == 2
    assert "this baseline is for HRC/CobotPickPlace-v0" in capsys.readouterr().err


def test_plot_script_draws_the_curves_of_the_results_files_and_names_a_missing_one(tmp_path, capsys):
    spec = importlib.util.spec_from_file_location(
        "plot_cobot", ROOT / "baselines" / "plot_cobot_pick_place.py"
    )
    assert spec is not None and spec.loader is not None
    plot = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(plot)
    assert plot.main(["--results", str(tmp_path), "--out", str(tmp_path / "x.png")]) == 2
    assert "run baselines/cql_sac.py --budget full first" in capsys.readouterr().err

    def curve(scale: float) -> list[dict[str, float]]:
        return [
            {"gradient_steps": 1000 * (i + 1), "eval_success": min(1.0, scale * i), "eval_return": i,
             "train/q_data": 2.0 * i, "train/critic_loss": 1.0 + i, "train/bc_loss": 0.5}
            for i in range(4)
        ]  # fmt: skip

    for algo in ("cql_sac", "bc"):
        curves = {str(s): {p: curve(0.2 + 0.1 * s) for p in ("pick", "place")} for s in (0, 1)}
        for s in curves:  # the place epochs scored on chain episodes too, as at the full budget
            curves[s]["place"] = [{**row, "chain_success": 0.5} for row in curves[s]["place"]]
        (tmp_path / f"{algo}_mixed_cobot_pick_place_full.json").write_text(
            json.dumps({"training": {"curves": curves}})
        )
    assert plot.main(["--results", str(tmp_path), "--out", str(tmp_path / "fig.png")]) == 0
    assert (tmp_path / "fig.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def small_sitting_datasets(monkeypatch: pytest.MonkeyPatch, pairs: int = 6) -> None:
    """Sitting datasets of ``pairs`` pairs: here the card's count is taken as the rule's
    (test_cobot_datasets checks the rule), since only which datasets are read matters."""
    small = cobot_datasets.SittingConfig(10**6, {"expert": pairs, "noisy": pairs, "mixed": pairs})
    monkeypatch.setattr(cobot_datasets, "sitting_config", lambda task: small)
    monkeypatch.setattr(cobot_datasets, "sitting_pairs", lambda pick, place, limit: len(pick) - 1)
    cobot_datasets.build_sitting(TASK, "mixed")


def test_the_sitting_budget_trains_on_the_sitting_datasets_and_says_so(tmp_path, monkeypatch):
    import dataclasses

    from hrc_bench import cards
    from hrc_bench.cards import Budget

    small_datasets(4)  # the full datasets, which sitting must not read
    small_sitting_datasets(monkeypatch)
    hp = load_hyperparams("cql_sac", TASK)
    budget = {"pick_gradient_steps": 20, "epoch_steps": 20, "eval_episodes": 1}
    args = ("bc", TASK, hp, budget, "mixed", "pick", 3)
    _, sitting = driver.train_phase(*args, tmp_path / "a", False, budget_name="sitting")
    _, full = driver.train_phase(*args, tmp_path / "b", False)
    assert sitting["dataset"] == "hrc-bench/cobot-pick-place/pick-mixed-sitting-v0"
    assert full["dataset"] == "hrc-bench/cobot-pick-place/pick-mixed-v0"

    # The whole run at a tiny sitting budget (one evaluation episode per seed, person and condition).
    real = load_card(TASK)
    tiny = {**real.budget("sitting").values, **budget, "place_gradient_steps": 20, "chain_eval_episodes": 1}
    card = dataclasses.replace(
        real, episodes_per_product=1, budgets={**real.budgets, "sitting": Budget("sitting", tiny)}
    )
    monkeypatch.setattr(cards, "load_card", lambda task: card)
    path = driver.run("bc", TASK, "mixed", [0], "sitting", tmp_path / "runs", progress=False)
    results = load_results(path)
    assert path.name == "bc_mixed_cobot_pick_place_sitting.json" and results.meta["budget"] == "sitting"
    datasets = (results.training or {})["datasets"]
    assert {p: (d["id"], d["episodes"]) for p, d in datasets.items()} == {
        "pick": ("hrc-bench/cobot-pick-place/pick-mixed-sitting-v0", 6),
        "place": ("hrc-bench/cobot-pick-place/place-mixed-sitting-v0", 6),
    }
    assert (
        datasets["pick"]["steps_drawn"] >= cobot_datasets.load(TASK, "mixed", "pick", "sitting").total_steps
    )
    config = json.loads(
        (
            tmp_path / "runs" / "bc" / "cobot_pick_place" / "mixed" / "sitting" / "seed0" / "config.json"
        ).read_text()
    )
    assert config["datasets"]["place"]["id"] == "hrc-bench/cobot-pick-place/place-mixed-sitting-v0"


def test_a_missing_sitting_dataset_is_one_line_naming_its_build_command(capsys):
    small_datasets(3)  # the full ones are there; the sitting ones are not
    module = script()
    assert module.main(["--budget", "sitting", "--dataset", "mixed", "--seeds", "0"]) == 2
    err = capsys.readouterr().err
    assert (
        err.count("\n") == 1
        and "dataset hrc-bench/cobot-pick-place/pick-mixed-sitting-v0 is not built" in err
    )
    assert f"build it with `hrc-bench datasets build --task {TASK} --tier mixed --budget sitting`" in err
