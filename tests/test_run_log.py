"""What a resumed or reused run says (hrc_bench.training.run_log), and its time fields on hand-computed inputs."""

from __future__ import annotations

from pathlib import Path

from hrc_bench.training import run_log


def test_resume_line_names_run_checkpoint_and_point(capsys):
    point = run_log.resumed(
        "dqfd seed 2", Path("runs/x/seed2/checkpoint"), "episode 150 of 300", 52.12345, episode=150
    )
    assert (
        capsys.readouterr().err == "dqfd seed 2: resumed from runs/x/seed2/checkpoint at episode 150 of 300\n"
    )
    assert point == {"checkpoint": "runs/x/seed2/checkpoint", "episode": 150, "train_time_s": 52.123}


def test_reuse_line(capsys):
    run_log.reused("dqfd seed 2", "runs/x/seed2/eval.json")
    assert (
        capsys.readouterr().err
        == "dqfd seed 2: finished earlier, reusing its results (runs/x/seed2/eval.json)\n"
    )


def test_this_attempt_is_what_followed_the_last_resume():
    assert run_log.this_attempt_s(10.0, []) == 10.0
    points = [{"train_time_s": 3.0}, {"train_time_s": 7.5}]
    assert run_log.this_attempt_s(10.0, points) == 2.5


def test_seed_time_status_and_shares():
    points = [{"checkpoint": "c", "episode": 4, "train_time_s": 6.0}]
    assert run_log.seed_time(10.0, [], reused=False) == {
        "status": "trained",
        "train_time_total_s": 10.0,
        "train_time_this_attempt_s": 10.0,
        "resumed_from": [],
    }
    assert run_log.seed_time(10.0, points, reused=False)["train_time_this_attempt_s"] == 4.0
    assert run_log.seed_time(10.0, points, reused=False)["status"] == "resumed"
    reused = run_log.seed_time(10.0, points, reused=True)
    assert reused["status"] == "reused" and reused["train_time_this_attempt_s"] == 0.0
    assert reused["resumed_from"] == points  # the points of earlier attempts stay on record
    assert run_log.seed_time(10.0, [], reused=False, this_attempt=1.5)["train_time_this_attempt_s"] == 1.5


def test_time_block_sums_the_seeds():
    seeds = {0: run_log.seed_time(10.0, [], False), 1: run_log.seed_time(5.0, [{"train_time_s": 1.0}], False)}
    block = run_log.time_block(seeds, 20.25)
    assert block["wall_time_this_attempt_s"] == 20.25
    assert block["train_time_total_s"] == 15.0 and block["train_time_this_attempt_s"] == 14.0
    assert set(block["seeds"]) == {"0", "1"} and block["seeds"]["1"]["status"] == "resumed"


def test_every_time_key_is_documented():
    block = run_log.time_block({0: run_log.seed_time(1.0, [{"train_time_s": 0.5}], False)}, 2.0)
    keys = {*block, *block["seeds"]["0"], "train_time_s", "checkpoint"} - {"seeds"}
    page = (Path(__file__).resolve().parents[1] / "docs" / "index.md").read_text(encoding="utf-8")
    for key in sorted(keys):
        assert f"`training.time.{key}`" in page or f"`{key}`" in page or f".<k>.{key}`" in page, key
        assert f"``{key}``" in run_log.__doc__ or f".{key}``" in run_log.__doc__, key
