"""The main job's runner (hrc_bench.jobs) and its plan (baselines/run_all.py)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from hrc_bench.jobs import Job, JobError, check_plan, run_jobs, summary_table

ROOT = Path(__file__).resolve().parent.parent


def _py(code: str) -> tuple[str, ...]:
    return (sys.executable, "-c", code)


def _stamp(path: Path, name: str, seconds: float = 0.0) -> tuple[str, ...]:
    """A job that appends ``start name`` and, ``seconds`` later, ``end name`` to ``path``."""
    return _py(
        "import sys, time\n"
        f"open({str(path)!r}, 'a').write('start {name}\\n')\n"
        f"time.sleep({seconds})\n"
        f"open({str(path)!r}, 'a').write('end {name}\\n')\n"
        f"print('hello from {name}')"
    )


def _stamp_when_started(path: Path, name: str, other: str) -> tuple[str, ...]:
    """A job that appends ``start name``, waits until job ``other`` has written its start (at most
    60 s), then appends ``end name``: it ends before ``other`` starts only if the two never ran
    side by side, however slowly the machine starts processes."""
    return _py(
        "import time\n"
        f"open({str(path)!r}, 'a').write('start {name}\\n')\n"
        "deadline = time.monotonic() + 60\n"
        f"while 'start {other}' not in open({str(path)!r}).read() and time.monotonic() < deadline:\n"
        "    time.sleep(0.01)\n"
        f"open({str(path)!r}, 'a').write('end {name}\\n')\n"
    )


def test_jobs_wait_for_what_they_need_and_fill_the_workers(tmp_path):
    order = tmp_path / "order.txt"
    jobs = [
        Job("data", _stamp_when_started(order, "data", "other")),
        Job("train", _stamp(order, "train"), after=("data",)),
        Job("other", _stamp(order, "other")),
    ]
    results = run_jobs(jobs, workers=2, log_dir=tmp_path / "logs", progress=False, echo=lambda s: None)
    assert [r.status for r in results.values()] == ["ok", "ok", "ok"]
    events = order.read_text().split("\n")
    assert events.index("start train") > events.index("end data")
    # two workers: the independent job ran beside the dataset build, not after it
    assert events.index("start other") < events.index("end data")
    assert "hello from train" in (tmp_path / "logs" / "train.log").read_text()


def test_the_longest_chain_starts_first(tmp_path):
    order = tmp_path / "order.txt"
    jobs = [
        Job("short", _stamp(order, "short"), cost=1),
        Job("head", _stamp(order, "head"), cost=1),
        Job("long", _stamp(order, "long"), after=("head",), cost=100),
    ]
    run_jobs(jobs, workers=1, log_dir=tmp_path / "logs", progress=False, echo=lambda s: None)
    starts = [e.split()[1] for e in order.read_text().split("\n") if e.startswith("start")]
    assert starts == ["head", "long", "short"]


def test_a_failed_job_skips_what_needs_it_and_the_rest_goes_on(tmp_path):
    lines: list[str] = []
    jobs = [
        Job("broken", _py("import sys; print('the dataset is missing'); sys.exit(3)")),
        Job("needs-it", _py("print('never')"), after=("broken",)),
        Job("then-this", _py("print('never')"), after=("needs-it",)),
        Job("independent", _py("print('fine')")),
    ]
    results = run_jobs(jobs, workers=1, log_dir=tmp_path / "logs", progress=False, echo=lines.append)
    assert results["broken"].status == "failed" and results["broken"].returncode == 3
    assert results["needs-it"].status == "skipped" and results["needs-it"].blocked_by == ["broken"]
    assert results["then-this"].status == "skipped"
    assert results["independent"].status == "ok"
    assert any("the dataset is missing" in line for line in lines)  # the failed job's log tail is shown
    table = summary_table(results)
    assert "failed" in table and "skipped" in table and str(tmp_path / "logs" / "broken.log") in table


@pytest.mark.parametrize(
    ("jobs", "message"),
    [
        ([Job("a", ("x",)), Job("a", ("y",))], "defined twice"),
        ([Job("a", ("x",), after=("b",))], "not a job of the plan"),
        ([Job("a", ("x",), after=("b",)), Job("b", ("y",), after=("a",))], "depends on itself"),
    ],
)
def test_a_broken_plan_is_refused_before_anything_runs(jobs, message):
    with pytest.raises(JobError, match=message):
        check_plan(jobs)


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
            "cql-sac-cobot", "sac-cobot", "bc-cobot", "tqc-her-teleop"} <= set(by_name)  # fmt: skip
    for name in ("station-data", "cobot-data"):  # the sitting's own recordings
        argv = by_name[name].argv
        assert argv[argv.index("--budget") + 1] == "sitting"
    compare = by_name["compare-letter"]
    assert set(compare.after) == {"dqfd-letter", "dqn-letter"}
    assert compare.argv[2:4] == ("runs/x/submissions/dqfd_letter_assembly_sitting.json",
                                 "runs/x/submissions/dqn_letter_assembly_sitting.json")  # fmt: skip


def test_only_runs_the_named_jobs_and_what_they_need():
    run_all = _run_all()
    jobs = run_all.select(run_all.plan("smoke", "runs/x", False), ["td3-help-warehouse"])
    assert [j.name for j in jobs] == ["td3-warehouse", "td3-help-warehouse"]
    with pytest.raises(JobError, match="unknown job"):
        run_all.select(run_all.plan("smoke", "runs/x", False), ["nope"])
