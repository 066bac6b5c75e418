"""TD3 runs of WarehouseCollect: stages, best-stage selection, resume, Setup II, results files."""

from __future__ import annotations

import json

import pytest

import hrc_bench  # noqa: F401
from hrc_bench.cards import load_card
from hrc_bench.results.schema import load_results
from hrc_bench.warehouse_collect import driver as stage_runs

TASK = "HRC/WarehouseCollect-v0"
TINY = {"steps": 200, "stage_steps": 100, "help_stages": 1, "runs": 1}


def test_quality_classes_follow_the_study():
    assert stage_runs.quality(7.0, [[], []]) == "very good"
    assert stage_runs.quality(7.0, [["stuck_at_wall"], []]) == "good"
    assert stage_runs.quality(6.1, [[]]) == "good"
    assert stage_runs.quality(5.7, [[]]) == "bad"
    assert stage_runs.quality(2.9, [[]]) == "very bad"


def test_better_stage_has_more_boxes_then_fewer_steps():
    a = {"total_success": 6.0, "steps": 150.0}
    assert stage_runs.better(a, None)
    assert stage_runs.better({"total_success": 7.0, "steps": 190.0}, a)
    assert stage_runs.better({"total_success": 6.0, "steps": 120.0}, a)
    assert not stage_runs.better({"total_success": 6.0, "steps": 150.0}, a)


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs")
    path = stage_runs.run_setup_i(TASK, [0], "smoke", out, progress=False, override=TINY)
    return out, path


def test_setup_i_writes_a_valid_results_file(finished):
    _, path = finished
    results = load_results(path)
    card = load_card(TASK)
    assert len(results.records) == 7 * 3  # the final test: 3 episodes in each scene
    assert {r["scene"] for r in results.records} == set(range(7))  # the held-out scenes
    assert {r["human"] for r in results.records} == {"none"}
    data = json.loads(path.read_text())
    run = data["training"]["runs"]["0"]
    assert len(run["stages"]) == 2 and run["best_stage"] in (1, 2)
    assert run["quality"] in stage_runs.QUALITY and len(run["problems"]) == 7
    assert set(data["training"]["quality_classes"]) == set(stage_runs.QUALITY)
    best = max(run["stages"], key=lambda s: (s["total_success"], -s["steps"]))
    assert run["best"]["total_success"] == best["total_success"]
    assert all(
        0 <= r["total_success"] <= 7 and 1 <= r["steps"] <= card.max_episode_steps for r in results.records
    )
    times = data["training"]["time"]  # trained in one go: all its training is this attempt's
    assert times["seeds"]["0"] == {
        "status": "trained",
        "train_time_total_s": run["train_wall_time_s"],
        "train_time_this_attempt_s": run["train_wall_time_s"],
        "resumed_from": [],
    }
    assert times["train_time_total_s"] == data["meta"]["wall_time_s"]
    assert times["wall_time_this_attempt_s"] >= times["train_time_this_attempt_s"]


def test_setup_i_resumes_after_a_crash(tmp_path, monkeypatch, capsys):
    calls = []
    real = stage_runs.validate

    def crash_on_second(model, env, watch=False):
        calls.append(watch)
        if len(calls) == 2:
            raise KeyboardInterrupt  # killed during the second stage
        return real(model, env, watch)

    monkeypatch.setattr(stage_runs, "validate", crash_on_second)
    with pytest.raises(KeyboardInterrupt):
        stage_runs.run_setup_i(TASK, [0], "smoke", tmp_path, progress=False, override=TINY)
    state = json.loads(
        (tmp_path / "td3/warehouse_collect/smoke/run0/setup_i/checkpoint/state.json").read_text()
    )
    assert state["stage"] == 1
    monkeypatch.setattr(stage_runs, "validate", real)
    capsys.readouterr()
    path = stage_runs.run_setup_i(TASK, [0], "smoke", tmp_path, progress=False, override=TINY)
    ckpt = tmp_path / "td3/warehouse_collect/smoke/run0/setup_i/checkpoint"
    assert capsys.readouterr().err == f"td3 run 0 setup I: resumed from {ckpt} at stage 1 of 2\n"
    data = json.loads(path.read_text())
    run = data["training"]["runs"]["0"]
    assert [s["stage"] for s in run["stages"]] == [1, 2]  # stage 1 kept, only stage 2 trained again
    seed = data["training"]["time"]["seeds"]["0"]
    assert seed["status"] == "resumed"
    assert seed["resumed_from"] == [
        {"checkpoint": str(ckpt), "stage": 1, "train_time_s": round(state["wall_time_s"], 3)}
    ]
    assert seed["train_time_total_s"] == run["train_wall_time_s"] == data["meta"]["wall_time_s"]
    assert 0 < seed["train_time_this_attempt_s"] < seed["train_time_total_s"]

    again = stage_runs.run_setup_i(TASK, [0], "smoke", tmp_path, progress=False, override=TINY)
    assert capsys.readouterr().err == (
        f"td3 run 0 setup I: finished earlier, reusing its results ({ckpt.parent / 'summary.json'})\n"
    )
    reused = json.loads(again.read_text())["training"]["time"]
    assert reused["seeds"]["0"] == {**seed, "status": "reused", "train_time_this_attempt_s": 0.0}


def test_setup_ii_with_and_without_help(finished):
    out, _ = finished
    with_help, without = stage_runs.run_setup_ii(
        TASK, [0], "smoke", out, helpers=("casual",), progress=False, override=TINY, all_runs=True
    )
    a, b = json.loads(with_help.read_text()), json.loads(without.read_text())
    assert (
        a["meta"]["method"] == stage_runs.METHODS["td3_help"]
        and b["meta"]["method"] == stage_runs.METHODS["td3_no_help"]
    )
    assert len(load_results(with_help).records) == len(load_results(without).records) == 21
    comparison = a["training"]["comparison"]
    assert comparison["runs"] == [0] and comparison["helpers"] == {"0": "casual"}
    assert comparison["total_success"]["n"] == 1 and len(comparison["steps"]["ci"]) == 2
    run = a["training"]["runs"]["0"]
    assert run["helper"] == "casual" and "human_steps" in run["stages"][0]


def test_a_run_of_an_older_protocol_revision_is_evaluated_again(finished_copy, capsys):
    """A finished Setup I whose final test is another revision's is re-tested from its best model, not retrained."""
    out = finished_copy
    done = out / "td3/warehouse_collect/smoke/run0/setup_i/summary.json"
    summary = json.loads(done.read_text())
    card = load_card(TASK)
    stale = {
        **summary,
        "records": [{**r, "protocol_revision": card.revision - 1} for r in summary["records"]],
    }
    done.write_text(json.dumps(stale))
    capsys.readouterr()
    path = stage_runs.run_setup_i(TASK, [0], "smoke", out, progress=False, override=TINY)
    assert (
        f"td3 run 0 setup I: its final test re-run under protocol revision {card.revision} (was {card.revision - 1})"
        in (capsys.readouterr().err)
    )
    again = json.loads(done.read_text())
    assert again["records"] == summary["records"]  # the same model and protocol: the same episodes
    assert again["stages"] == summary["stages"]  # nothing trained again
    assert [r["to_revision"] for r in again["reevaluated"]] == [card.revision]
    assert {r["protocol_revision"] for r in load_results(path).records} == {card.revision}
    stage_runs.run_setup_i(TASK, [0], "smoke", out, progress=False, override=TINY)
    assert "re-run" not in capsys.readouterr().err  # current now: reused as it is
    assert len(json.loads(done.read_text())["reevaluated"]) == 1


def test_setup_ii_needs_setup_i(tmp_path):
    with pytest.raises(FileNotFoundError, match="run Setup I first"):
        stage_runs.run_setup_ii(TASK, [0], "smoke", tmp_path, progress=False, override=TINY)


def test_budget_errors():
    card = load_card(TASK)
    with pytest.raises(ValueError, match="steps must be at least stage_steps"):
        stage_runs.resolve_budget(card, "smoke", {"steps": 10, "stage_steps": 100})


@pytest.fixture
def finished_copy(finished, tmp_path):
    """A fresh output folder holding only the finished Setup I run."""
    import shutil

    out, _ = finished
    run = "td3/warehouse_collect/smoke/run0/setup_i"
    shutil.copytree(out / run, tmp_path / run)
    return tmp_path


def test_setup_ii_resumes_after_a_crash(finished_copy, monkeypatch, capsys):
    out = finished_copy
    calls = []
    real = stage_runs.validate

    def crash_on_second(model, env, watch=False):
        if not watch:
            calls.append(1)
            if len(calls) == 2:
                raise KeyboardInterrupt  # killed during II-a's second help stage
        return real(model, env, watch)

    budget = {**TINY, "help_stages": 2}
    monkeypatch.setattr(stage_runs, "validate", crash_on_second)
    with pytest.raises(KeyboardInterrupt):
        stage_runs.run_setup_ii(
            TASK, [0], "smoke", out, helpers=("oracle",), progress=False, override=budget, all_runs=True
        )
    state = json.loads((out / "td3/warehouse_collect/smoke/run0/setup_iia/checkpoint/state.json").read_text())
    assert state["stage"] == 1 and state["helper"] == "oracle"
    monkeypatch.setattr(stage_runs, "validate", real)
    capsys.readouterr()
    with_help, without = stage_runs.run_setup_ii(
        TASK, [0], "smoke", out, helpers=("oracle",), progress=False, override=budget, all_runs=True
    )
    ckpt = out / "td3/warehouse_collect/smoke/run0/setup_iia/checkpoint"
    assert capsys.readouterr().err == f"td3 run 0 setup II-a: resumed from {ckpt} at stage 1 of 2\n"
    run = json.loads(with_help.read_text())["training"]["runs"]["0"]
    assert [s["stage"] for s in run["stages"]] == [1, 2]  # stage 1 kept, only stage 2 trained again
    a = json.loads(with_help.read_text())["training"]["time"]["seeds"]["0"]
    b = json.loads(without.read_text())["training"]["time"]["seeds"]["0"]
    assert a["status"] == "resumed" and a["resumed_from"][0]["stage"] == 1
    assert b["status"] == "trained" and b["train_time_this_attempt_s"] == b["train_time_total_s"]


def test_a_run_leaves_nothing_in_the_temporary_folder(tmp_path, monkeypatch):
    """SB3's default logger makes an empty SB3-<date> folder under /tmp for every learn(); runs set their own."""
    import tempfile

    scratch = tmp_path / "tmp"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    monkeypatch.delenv("SB3_LOGDIR", raising=False)  # the conftest's, which SB3 would use instead
    stage_runs.run_setup_i(TASK, [0], "smoke", tmp_path / "runs", progress=False, override=TINY)
    assert not list(scratch.glob("SB3-*"))


def test_a_tier_with_the_same_setup_i_copies_it_rather_than_training_again(
    finished_copy, capsys, monkeypatch
):
    """Setup I at a tier whose steps, stage steps and hyperparameters equal another tier's finished one is that run, copied.

    ``sitting`` and ``full`` train the same Setup I (they differ in Setup II's stages): a run finished
    at one is not trained again at the other. A tier that trains differently trains.
    """
    out = finished_copy
    smoke = out / "td3/warehouse_collect/smoke/run0/setup_i"
    summary = json.loads((smoke / "summary.json").read_text())
    monkeypatch.setattr(stage_runs, "_stage_loop", lambda *a, **k: pytest.fail("trained again"))
    capsys.readouterr()
    path = stage_runs.run_setup_i(TASK, [0], "sitting", out, progress=False, override=TINY)
    assert "the smoke tier's Setup I trains the same" in capsys.readouterr().err
    copied = out / "td3/warehouse_collect/sitting/run0/setup_i"
    again = json.loads((copied / "summary.json").read_text())
    assert again["copied_from"]["tier"] == "smoke"
    assert {k: v for k, v in again.items() if k != "copied_from"} == summary
    assert (copied / "best/model.zip").read_bytes() == (smoke / "best/model.zip").read_bytes()
    assert not (out / "td3/warehouse_collect/sitting/run0/setup_i.copying").exists()
    data = json.loads(path.read_text())
    assert data["training"]["runs"]["0"]["copied_from"]["tier"] == "smoke"
    assert [r["total_success"] for r in load_results(path).records] == [
        r["total_success"] for r in summary["records"]
    ]
    # another stage size is another training: not copied
    with pytest.raises(pytest.fail.Exception, match="trained again"):
        stage_runs.run_setup_i(TASK, [0], "full", out, progress=False, override={**TINY, "stage_steps": 50})
