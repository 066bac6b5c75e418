"""The main job's plan (baselines/run_all.py): its jobs, their dependencies, the seeds as jobs."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from hrc_bench.training.engine import JobError, check_plan

ROOT = Path(__file__).resolve().parent.parent


def _run_all():
    sys.path.insert(0, str(ROOT / "baselines"))
    try:
        import run_all  # baselines/run_all.py
    finally:
        sys.path.pop(0)
    return run_all


@pytest.mark.parametrize("budget", ["smoke", "sitting", "full"])
def test_the_main_job_plan_runs_every_baseline_script_after_its_data(budget):
    run_all = _run_all()
    jobs = run_all.plan(budget, "runs/x", publish=budget == "full")
    check_plan(jobs)
    by_name = {j.name: j for j in jobs}
    scripts = {Path(a).name for j in jobs for a in j.argv if a.startswith("baselines/")}
    assert {
        "dqfd.py",
        "td3.py",
        "td3_human.py",
        "cnn.py",
        "cql_sac.py",
        "tqc_her.py",
        "anchors.py",
    } <= scripts
    for job in jobs:  # every script exists, and trains on datasets only after building them
        for arg in job.argv:
            if arg.startswith("baselines/"):
                assert (ROOT / arg).is_file(), arg
    assert "letter-data" in by_name["dqfd-letter"].after
    assert "cobot-data" in by_name["cql-sac-cobot"].after
    assert "td3-warehouse" in by_name["td3-help-warehouse"].after
    assert all(
        ("--publish" in j.argv) == (budget == "full") for j in jobs if "baselines/anchors.py" in j.argv
    )


def test_the_sitting_plan_trains_every_method_on_the_tiers_data_and_compares_the_studies():
    run_all = _run_all()
    jobs = run_all.plan("sitting", "runs/x", publish=False)
    by_name = {j.name: j for j in jobs}
    trained = [j for j in jobs if any(a.startswith("baselines/") and "anchors" not in a for a in j.argv)]
    trained = [j for j in trained if "--reference" not in j.argv]
    assert all(j.argv[j.argv.index("--budget") + 1] == "sitting" for j in trained)
    assert {"dqfd-letter", "dqn-letter", "td3-warehouse", "td3-help-warehouse", "cnn-sitting-station",
            "cql-sac-cobot", "sac-cobot", "bc-cobot", "tqc-her-teleop", "tqc-her-pick-teleop",
            "tqc-her-plain-pick-teleop"} <= set(by_name)  # fmt: skip
    for name in ("station-data", "cobot-data"):  # the sitting's own recordings
        argv = by_name[name].argv
        assert argv[argv.index("--budget") + 1] == "sitting"
    assert (
        by_name["cnn-sitting2-station"].argv[by_name["cnn-sitting2-station"].argv.index("--train") + 1]
        == "sitting2"
    )
    assert set(by_name["compare-station"].after) == {"cnn-sitting2-station", "cnn-sitting-station"}
    compare = by_name["compare-letter"]
    assert set(compare.after) == {"dqfd-letter", "dqn-letter"}
    assert compare.argv[2:4] == ("runs/x/submissions/dqfd_letter_assembly_sitting.json",
                                 "runs/x/submissions/dqn_letter_assembly_sitting.json")  # fmt: skip


@pytest.mark.parametrize("budget", ["smoke", "sitting", "full"])
def test_pick_and_place_trains_plain_tqc_her_beside_demotqc_where_its_rows_are_published(budget):
    run_all = _run_all()
    jobs = {j.name: j for j in run_all.plan(budget, "runs/x", publish=False)}
    plain = [j for j in jobs.values() if "tqc_her_plain" in j.argv]
    if budget == "smoke":  # smoke checks the pipeline: DemoTQC's only
        assert not plain
        return
    assert {j.name for j in plain} == {f"tqc-her-plain-pick-teleop-s{k}" for k in range(5)} | {
        "tqc-her-plain-pick-teleop"
    }
    merge = jobs["tqc-her-plain-pick-teleop"].argv
    assert merge[merge.index("--mode") + 1] == "pick_and_place"
    assert merge[merge.index("--algo") + 1] == "tqc_her_plain"
    assert merge[merge.index("--budget") + 1] == budget
    assert all("--train-only" in jobs[f"tqc-her-plain-pick-teleop-s{k}"].argv for k in range(5))


def test_only_runs_the_named_jobs_and_what_they_need():
    run_all = _run_all()
    jobs = run_all.select(run_all.plan("smoke", "runs/x", False), ["td3-help-warehouse"])
    assert [j.name for j in jobs] == [
        "td3-warehouse-s0", "td3-warehouse-s1", "td3-warehouse",
        "td3-help-warehouse-s0", "td3-help-warehouse-s1", "td3-help-warehouse",
    ]  # fmt: skip
    with pytest.raises(JobError, match="unknown job"):
        run_all.select(run_all.plan("smoke", "runs/x", False), ["nope"])


def test_each_seed_of_a_baseline_is_a_job_and_a_merge_writes_the_results_file():
    run_all = _run_all()
    jobs = {j.name: j for j in run_all.plan("smoke", "runs/x", publish=True)}
    seeds = [jobs[f"dqfd-letter-s{k}"] for k in range(3)]
    for k, job in enumerate(seeds):
        argv = list(job.argv)
        assert argv[argv.index("--seeds") + 1] == str(k) and "--train-only" in argv
        assert "--publish" not in argv and argv[argv.index("--out") + 1] == "runs/x"
        assert job.after == ("letter-data",)
    merge = jobs["dqfd-letter"]
    assert set(merge.after) == {"letter-data", "dqfd-letter-s0", "dqfd-letter-s1", "dqfd-letter-s2"}
    argv = list(merge.argv)
    assert argv[argv.index("--seeds") + 1] == "0,1,2" and "--publish" in argv and "--train-only" not in argv
    # Setup II's run k continues Setup I's run k: it waits for that seed only
    assert jobs["td3-help-warehouse-s1"].after == ("td3-warehouse-s1",)
    assert {"td3-warehouse", "td3-help-warehouse-s0", "td3-help-warehouse-s1"} <= set(
        jobs["td3-help-warehouse"].after
    )
    assert "cql-sac-cobot-s0" not in jobs  # one seed at smoke: the job itself


def test_the_address_and_the_local_size_are_one_or_the_other(capsys):
    run_all = _run_all()
    assert run_all.main(["--address", "127.0.0.1:1", "--jobs", "2", "--only", "anchors-letter"]) == 2
    assert "--jobs sizes a local Ray instance" in capsys.readouterr().err


def test_an_address_where_no_cluster_answers_is_one_line_at_once(tmp_path, capsys):
    """Not Ray's minutes of retries and warnings: the address is tried first, and nothing runs."""
    import socket

    with socket.socket() as s:  # a loopback port nothing listens on once closed
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    run_all = _run_all()
    out = tmp_path / "runs"
    argv = ["--address", f"127.0.0.1:{port}", "--only", "anchors-letter", "--out", str(out), "--no-progress"]
    assert run_all.main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"cannot reach a Ray cluster at '127.0.0.1:{port}' (" in err
    assert "ray start --head" in err
    assert not (out / "submissions").exists()
