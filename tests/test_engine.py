"""The Ray engine (hrc_bench.training.engine): a plan's jobs as Ray tasks, on a local instance or a cluster.

Every address is 127.0.0.1: the local instance and the test cluster bind loopback only
(:func:`hrc_bench.training.engine.loopback_only`), and each node a test starts is stopped by its handle.
"""

from __future__ import annotations

import json
import os
import sys
import threading
import time
from pathlib import Path

import pytest

from hrc_bench.training.engine import (
    NODE_ID_ENV,
    Job,
    JobError,
    check_plan,
    loopback_only,
    run_plan,
    summary_table,
)

pytest.importorskip("ray")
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
    120 s), then appends ``end name``: it ends before ``other`` starts only if the two never ran
    side by side, however slowly the machine starts processes."""
    return _py(
        "import time\n"
        f"open({str(path)!r}, 'a').write('start {name}\\n')\n"
        "deadline = time.monotonic() + 120\n"
        f"while 'start {other}' not in open({str(path)!r}).read() and time.monotonic() < deadline:\n"
        "    time.sleep(0.01)\n"
        f"open({str(path)!r}, 'a').write('end {name}\\n')\n"
    )


@pytest.fixture(scope="module")
def local_ray():
    """One local instance of 2 CPUs for the module's plans (run_plan uses an instance it finds)."""
    loopback_only()
    import ray

    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


def test_jobs_wait_for_what_they_need_and_fill_the_cpus(tmp_path, local_ray):
    order = tmp_path / "order.txt"
    jobs = [
        Job("data", _stamp_when_started(order, "data", "other")),
        Job("train", _stamp(order, "train"), after=("data",)),
        Job("other", _stamp(order, "other")),
    ]
    results = run_plan(jobs, log_dir=tmp_path / "logs", progress=False, echo=lambda s: None)
    assert [r.status for r in results.values()] == ["ok", "ok", "ok"]
    events = order.read_text().split("\n")
    assert events.index("start train") > events.index("end data")
    # two CPUs: the independent job ran beside the dataset build, not after it
    assert events.index("start other") < events.index("end data")
    assert "hello from train" in (tmp_path / "logs" / "train.log").read_text()
    assert local_ray.is_initialized()  # an instance the caller started is left running


def test_a_job_asking_for_every_cpu_runs_alone(tmp_path, local_ray):
    order = tmp_path / "order.txt"
    jobs = [Job(n, _stamp(order, n, 0.5), num_cpus=2) for n in ("a", "b")]
    run_plan(jobs, log_dir=tmp_path / "logs", progress=False, echo=lambda s: None)
    events = order.read_text().split()
    assert events in (
        ["start", "a", "end", "a", "start", "b", "end", "b"],
        ["start", "b", "end", "b", "start", "a", "end", "a"],
    )


def test_a_failed_job_skips_what_needs_it_and_the_rest_goes_on(tmp_path, local_ray):
    lines: list[str] = []
    jobs = [
        Job("broken", _py("import sys; print('the dataset is missing'); sys.exit(3)")),
        Job("needs-it", _py("print('never')"), after=("broken",)),
        Job("then-this", _py("print('never')"), after=("needs-it",)),
        Job("independent", _py(f"import os; print(os.environ[{NODE_ID_ENV!r}])")),
    ]
    results = run_plan(jobs, log_dir=tmp_path / "logs", progress=False, echo=lines.append)
    assert results["broken"].status == "failed" and results["broken"].returncode == 3
    assert results["needs-it"].status == "skipped" and results["needs-it"].blocked_by == ["broken"]
    assert results["then-this"].status == "skipped" and results["then-this"].blocked_by == ["needs-it"]
    assert results["independent"].status == "ok"
    assert any("the dataset is missing" in line for line in lines)  # the failed job's log tail is shown
    assert any(line.endswith("jobs") and "Ray: the Ray cluster at 127.0.0.1:" in line for line in lines)
    node = results["independent"].node_id
    assert node and node in (tmp_path / "logs" / "independent.log").read_text()  # the job saw its node id
    table = summary_table(results)
    assert "failed" in table and "skipped" in table and str(tmp_path / "logs" / "broken.log") in table


def test_a_node_that_cannot_see_the_plans_folder_fails_its_jobs_in_one_line(tmp_path, local_ray, monkeypatch):
    from hrc_bench.training import engine

    original = engine.execute

    def elsewhere(job, cwd, log_dir, env, token, *deps):  # as on a node without the shared folder
        return original(job, cwd, log_dir, env, (token[0], "another plan's token"), *deps)

    monkeypatch.setattr(engine, "execute", elsewhere)
    results = run_plan(
        [Job("a", _py("print(1)"))], log_dir=tmp_path / "logs", progress=False, echo=lambda s: None
    )
    assert results["a"].status == "failed"
    assert "does not see the plan's folder" in results["a"].error and "same path" in results["a"].error


@pytest.mark.parametrize(
    ("jobs", "message"),
    [
        ([Job("a", ("x",)), Job("a", ("y",))], "defined twice"),
        ([Job("a", ("x",), after=("b",))], "not a job of the plan"),
        ([Job("a", ("x",), after=("b",)), Job("b", ("y",), after=("a",))], "depends on itself"),
        ([Job("a/b", ("x",))], "must be a non-empty file name"),
        ([Job("a", ("x",), num_cpus=-1)], "negative resources"),
    ],
)
def test_a_broken_plan_is_refused_before_anything_runs(jobs, message):
    with pytest.raises(JobError, match=message):
        check_plan(jobs)


def test_workers_and_an_address_are_one_or_the_other(tmp_path):
    with pytest.raises(JobError, match="one or the other"):
        run_plan([Job("a", ("x",))], log_dir=tmp_path, address="auto", workers=2)


# -- a cluster of three nodes on this machine ---------------------------------------------------


@pytest.fixture
def cluster(monkeypatch):
    """A head with no CPUs and two worker nodes of one CPU each, all on 127.0.0.1."""
    loopback_only()
    monkeypatch.setenv("RAY_worker_niceness", "0")  # as a local instance's jobs (Ray's default is 15)
    import ray
    from ray.cluster_utils import Cluster

    if ray.is_initialized():  # the module's local instance: this test's driver joins the cluster
        ray.shutdown()
    c = Cluster(
        initialize_head=True,
        head_node_args={"num_cpus": 0, "node_ip_address": "127.0.0.1", "include_dashboard": False},
    )
    workers = [c.add_node(num_cpus=1, node_ip_address="127.0.0.1") for _ in range(2)]
    c.wait_for_nodes()
    assert c.address.startswith("127.0.0.1:")
    removed: list = []
    try:
        yield c, workers, removed
    finally:
        if ray.is_initialized():
            ray.shutdown()
        for node in workers:
            if node not in removed:
                c.remove_node(node)
        c.remove_node(c.head_node)


def test_a_lost_worker_nodes_job_is_retried_on_the_other_and_the_plan_completes(tmp_path, cluster):
    c, workers, removed = cluster
    logs = tmp_path / "logs"
    out = tmp_path / "out.txt"
    jobs = [
        Job("long", _py(f"import time; time.sleep(12); open({str(out)!r}, 'a').write('long done\\n')")),
        Job("after", _py(f"open({str(out)!r}, 'a').write('after\\n')"), after=("long",)),
    ]
    lost: list[str] = []

    def remove_the_node_running_long() -> None:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            started = logs / ".long.started"
            if started.exists() and started.read_text().split():
                node_id = started.read_text().split()[-1]
                node = next(n for n in workers if n.node_id == node_id)
                time.sleep(1.0)  # the job's process is running
                c.remove_node(node, allow_graceful=False)
                removed.append(node)
                lost.append(node_id)
                return
            time.sleep(0.1)

    thread = threading.Thread(target=remove_the_node_running_long)
    thread.start()
    try:
        results = run_plan(jobs, log_dir=logs, address=c.address, progress=False, echo=lambda s: None)
    finally:
        thread.join()
    assert lost, "the job never started"
    assert results["long"].status == "ok" and results["long"].attempts == 2
    assert results["long"].node_id != lost[0]  # it finished on the node that was left
    assert results["after"].status == "ok"
    assert out.read_text() == "long done\nafter\n"  # the killed try never finished beside the retry


@pytest.mark.expensive
def test_a_smoke_plan_spreads_a_baselines_seeds_over_both_worker_nodes(tmp_path, cluster):
    """LetterAssembly's datasets, DQfD's three seeds and their merge, as ``make smoke`` splits them:
    two seeds start at once, one on each worker node's single CPU, the third on the first freed."""
    sys.path.insert(0, str(ROOT / "baselines"))
    try:
        import run_all  # baselines/run_all.py
    finally:
        sys.path.pop(0)
    c, workers, _ = cluster
    out = tmp_path / "runs"
    whole = run_all.select(run_all.whole_plan("smoke", str(out), publish=False), ["dqfd-letter"])
    jobs = run_all.split_seeds(whole, str(out), "smoke")
    assert [j.name for j in jobs] == [
        "letter-data",
        "dqfd-letter-s0",
        "dqfd-letter-s1",
        "dqfd-letter-s2",
        "dqfd-letter",
    ]
    env = {"MINARI_DATASETS_PATH": os.environ["MINARI_DATASETS_PATH"], "OMP_NUM_THREADS": "1"}
    results = run_plan(
        jobs, log_dir=out / "logs", address=c.address, env=env, progress=False, echo=lambda s: None
    )
    assert all(r.status == "ok" for r in results.values()), summary_table(results)
    folder = out / "dqfd" / "letter_assembly" / "smoke"
    ran_on = [
        json.loads((folder / f"seed{k}" / "config.json").read_text())["node"]["ray_node_id"] for k in range(3)
    ]
    assert set(ran_on) == {
        n.node_id for n in workers
    }  # both worker nodes trained seeds (the head has no CPU)
    merged = json.loads((out / "submissions" / "dqfd_letter_assembly_smoke.json").read_text())
    assert sorted({r["train_seed"] for r in merged["records"]}) == [0, 1, 2]
    assert (
        "reusing its results" in (out / "logs" / "dqfd-letter.log").read_text()
    )  # the merge trained nothing


def test_evaluate_on_ray_writes_the_records_of_a_run_in_one_process(tmp_path, local_ray):
    from hrc_bench.cli import main

    here, spread = tmp_path / "here.json", tmp_path / "spread.json"
    task = ["evaluate", "--task", "HRC/LetterAssembly-v0", "--policy", "builtin:random", "--budget", "none"]
    assert main([*task, "--out", str(here)]) == 0
    assert main([*task, "--out", str(spread), "--address", "local"]) == 0
    a, b = json.loads(here.read_text()), json.loads(spread.read_text())
    assert len(a["records"]) > 8  # spread over 8 Ray tasks (4 per CPU)
    assert json.dumps(a["records"]) == json.dumps(b["records"])  # byte for byte, in the same order
    assert {k for k in a["meta"] if a["meta"][k] != b["meta"][k]} <= {"wall_time_s", "created", "command"}


def test_a_sweep_runs_its_grid_and_ends_with_the_tables(tmp_path, local_ray, capsys):
    from hrc_bench.cli import main

    out = tmp_path / "sweep"
    grid = tmp_path / "grid.toml"
    grid.write_text('tasks = ["HRC/LetterAssembly-v0"]\nmethods = ["builtin:random"]\nseeds = "0"\n')
    assert (
        main(
            [
                "sweep",
                str(grid),
                "--methods",
                "builtin:random",
                "builtin:expert",
                "--out",
                str(out),
                "--no-progress",
            ]
        )
        == 0
    )
    written = sorted(p.name for p in (out / "submissions").iterdir())
    assert written == ["builtin_expert_letter_assembly.json", "builtin_random_letter_assembly.json"]
    table = (out / "leaderboard" / "letter_assembly.md").read_text()
    assert "builtin:random" in table and "builtin:expert" in table
    assert f"tables in {out}/leaderboard/" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("text", "args", "message"),
    [
        ('tasks = ["HRC/LetterAssembly-v0"]\nmethods = ["dqfd"]\nrepeats = 3\n', [], "unknown key"),
        ('tasks = ["HRC/LetterAssembly-v0"]\nmethods = ["dqfd"]\nseeds = [-1]\n', [], "seeds must be"),
        ('tasks = ["HRC/LetterAssembly-v0"]\n', [], "methods must be a non-empty list"),
        ('tasks = ["HRC/LetterAssembly-v0"]\nmethods = ["ppo"]\n', [], "unknown method 'ppo'"),
        ('tasks = ["HRC/LetterAssembly-v0"]\nmethods = ["td3"]\n', [], "runs on HRC/WarehouseCollect-v0"),
        ('tasks = ["HRC/WarehouseCollect-v0"]\nmethods = ["td3_help"]\n', [], "put td3 in the grid"),
        (
            'tasks = ["HRC/LetterAssembly-v0"]\nmethods = ["dqfd"]\n',
            ["--budgets", "huge"],
            "invalid choice|unknown budget",
        ),
    ],
)
def test_a_bad_grid_is_refused_in_one_line(tmp_path, capsys, text, args, message):
    import re

    from hrc_bench.cli import main

    grid = tmp_path / "grid.toml"
    grid.write_text(text)
    try:
        code = main(["sweep", str(grid), *args, "--list"])
    except SystemExit as e:  # argparse's own refusal
        code = e.code
    assert code == 2
    assert re.search(message, capsys.readouterr().err)
