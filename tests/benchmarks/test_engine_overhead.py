"""Ray's overhead on the main job: the engine (:mod:`hrc_bench.training.engine`) beside the runner it replaced.

The reference is the subprocess runner the main job used before Ray (``hrc_bench/jobs.py`` until
commit 7430dce), reduced to its scheduling: at most ``workers`` jobs at a time, each started once
its dependencies succeeded, the costliest chain first, polled every 0.2 s. Both run the same plan
on 2 CPUs in the same run, the engine starting and stopping its own local Ray instance (both
counted).

The plan is ``baselines/run_all.py``'s smoke plan: its 25 jobs and their dependencies, each job
replaced by a CPU-bound loop of its planned cost scaled down (10 job-seconds in all, about 6 s on
2 cores), so the benchmark is short. Ray's cost is nearly all fixed: starting a local instance
(about 8 s beside two trainings, ``ray.init``'s share) and stopping it; its per-job cost is under
0.01 s. Against a plan this short the ratio is large, hence the loose ceiling: it guards against a
per-job cost creeping in. ``HRC_BENCH_OVERHEAD_PLAN=smoke`` runs the real commands instead
(``make smoke``'s jobs, twice each way: about 45 minutes on 2 idle cores), the measurement the
issue's 5% is about; the figures are in the issue's note. Each way runs twice, in the order
reference, engine, engine, reference: the machine's speed drifted by more than 5% within an hour
(the same jobs took 512 s and 603 s), which one run each way cannot tell from the engine's cost.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import hrc_bench  # noqa: F401
from hrc_bench.training.engine import Job, check_plan, run_plan

ROOT = Path(__file__).resolve().parents[2]
WORKERS = 2
SCALE_S = 10.0  # job-seconds of the scaled plan in all
CEILING = {"scaled": 3.5, "smoke": 1.05}  # the engine's wall time over the reference's


def reference_runner(
    jobs: Sequence[Job], log_dir: Path, env: dict[str, str]
) -> tuple[dict[str, str], dict[str, float]]:
    """The pre-Ray runner's scheduling: each job's status ("ok", "failed", "skipped"), and the
    seconds each job that ran took (to the 0.2 s poll that saw it end)."""
    priority = check_plan(jobs)
    log_dir.mkdir(parents=True, exist_ok=True)
    status: dict[str, str] = {}
    running: dict[str, subprocess.Popen[bytes]] = {}
    began: dict[str, float] = {}
    seconds: dict[str, float] = {}
    pending = list(jobs)
    while pending or running:
        for job in list(pending):
            if any(status.get(d, "ok") != "ok" for d in job.after if d in status):
                pending.remove(job)
                status[job.name] = "skipped"
        ready = sorted(
            (j for j in pending if all(status.get(d) == "ok" for d in j.after)),
            key=lambda j: -priority[j.name],
        )
        while ready and len(running) < WORKERS:
            job = ready.pop(0)
            pending.remove(job)
            began[job.name] = time.perf_counter()
            with (log_dir / f"{job.name}.log").open("wb") as out:
                running[job.name] = subprocess.Popen(
                    list(job.argv), stdout=out, stderr=subprocess.STDOUT, env={**os.environ, **env}, cwd=ROOT
                )
        for name, proc in list(running.items()):
            code = proc.poll()
            if code is not None:
                del running[name]
                seconds[name] = time.perf_counter() - began[name]
                status[name] = "ok" if code == 0 else "failed"
        if running:
            time.sleep(0.2)
    return status, seconds


def smoke_plan(out: str) -> list[Job]:
    sys.path.insert(0, str(ROOT / "baselines"))
    try:
        import run_all  # baselines/run_all.py
    finally:
        sys.path.pop(0)
    return run_all.plan("smoke", out, publish=False)


def scaled(jobs: Sequence[Job]) -> list[Job]:
    """The same plan, each job a CPU-bound loop of its cost scaled to :data:`SCALE_S` in all."""
    total = sum(j.cost for j in jobs)
    loop = (
        "import sys, time\nt = time.process_time()\nwhile time.process_time() - t < float(sys.argv[1]): pass"
    )
    return [
        Job(j.name, (sys.executable, "-c", loop, f"{SCALE_S * j.cost / total:.3f}"), j.after, j.cost)
        for j in jobs
    ]


class RayAccount(threading.Thread):
    """CPU-seconds of Ray's own processes (its daemons and workers, not the jobs they start),
    read from ``/proc`` every few seconds while the engine runs a plan (the last ones are missed)."""

    def __init__(self, every_s: float = 2.0) -> None:
        super().__init__(daemon=True)
        self.every_s, self.stopped = every_s, threading.Event()
        self.own: dict[int, float] = {}  # pid: its own CPU-s (its children, the jobs, excluded)
        self.tick = os.sysconf("SC_CLK_TCK")

    def sample(self) -> None:
        if not os.path.isdir("/proc"):  # Linux only: elsewhere Ray's own CPU is not counted (0)
            return
        for pid in (int(p) for p in os.listdir("/proc") if p.isdigit() and int(p) != os.getpid()):
            try:
                cmd = Path(f"/proc/{pid}/cmdline").read_bytes()
                fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if b"site-packages/ray/" in cmd or cmd.startswith(b"ray::"):
                self.own[pid] = (int(fields[11]) + int(fields[12])) / self.tick

    def run(self) -> None:
        while not self.stopped.wait(self.every_s):
            self.sample()

    def stop(self) -> None:
        self.stopped.set()
        self.join()


ORDER = ("reference", "engine", "engine", "reference")  # ABBA: a drift in the machine's speed cancels


def measure(kind: str) -> dict[str, Any]:
    walls = {"reference": 0.0, "engine": 0.0}
    cpu = {"ray": 0.0, "engine_driver": 0.0, "reference_driver": 0.0}
    job_s = {"reference": 0.0, "engine": 0.0}  # the sum of the jobs' own wall times
    each: list[float] = []  # each run's wall time, in ORDER
    with tempfile.TemporaryDirectory() as tmp:
        for k, runner in enumerate(ORDER):
            out = Path(tmp) / f"{k}-{runner}"
            jobs = smoke_plan(str(out / "runs"))
            if kind == "scaled":
                jobs = scaled(jobs)
            env = {"MINARI_DATASETS_PATH": str(out / "minari"), "OMP_NUM_THREADS": "1"}
            start, driver = time.perf_counter(), time.process_time()
            if runner == "reference":
                status, seconds = reference_runner(jobs, out / "logs", env)
                job_s[runner] += sum(seconds.values())
            else:
                account = RayAccount()
                account.start()
                cwd = os.getcwd()
                os.chdir(ROOT)  # the jobs' relative paths, as the reference's cwd
                try:
                    results = run_plan(
                        jobs,
                        log_dir=out / "logs",
                        workers=WORKERS,
                        env=env,
                        progress=False,
                        echo=lambda s: None,
                    )
                finally:
                    os.chdir(cwd)
                    account.stop()
                cpu["ray"] += sum(account.own.values())
                status = {n: r.status for n, r in results.items()}
                job_s[runner] += sum(r.seconds for r in results.values())
            each.append(time.perf_counter() - start)
            walls[runner] += each[-1]
            cpu[f"{runner}_driver"] += time.process_time() - driver
            failed = sorted(n for n, s in status.items() if s != "ok")
            assert not failed, f"{runner}: {failed} did not succeed (logs in {out / 'logs'})"
    return {
        "jobs": float(len(jobs)),
        "reference_s": walls["reference"],
        "engine_s": walls["engine"],
        "ratio": walls["engine"] / walls["reference"],
        "runs_s": each,
        **{f"{k}_cpu_s": v for k, v in cpu.items()},
        **{f"{k}_jobs_s": v for k, v in job_s.items()},
    }


def test_the_engine_runs_the_smoke_plan_about_as_fast_as_the_runner_it_replaced(benchmark):
    kind = os.environ.get("HRC_BENCH_OVERHEAD_PLAN", "scaled")
    assert kind in CEILING, f"HRC_BENCH_OVERHEAD_PLAN must be one of {sorted(CEILING)}, got {kind!r}"
    measured = benchmark.pedantic(measure, args=(kind,), rounds=1, iterations=1)
    benchmark.extra_info.update(measured, plan=kind)
    print(
        f"\n{kind} smoke plan, {measured['jobs']:.0f} jobs on {WORKERS} CPUs, each way twice ({', '.join(ORDER)}): "
        f"reference runner {measured['reference_s']:.1f} s, Ray engine {measured['engine_s']:.1f} s "
        f"({100 * (measured['ratio'] - 1):+.1f}%); each run: "
        + ", ".join(f"{runner} {s:.1f} s" for runner, s in zip(ORDER, measured["runs_s"], strict=True))
        + "\n"
        f"the jobs' own wall times summed: {measured['reference_jobs_s']:.1f} s and {measured['engine_jobs_s']:.1f} s; "
        f"CPU-seconds of Ray's own processes {measured['ray_cpu_s']:.1f} (sampled every 2 s), "
        f"of the driver {measured['reference_driver_cpu_s']:.1f} and {measured['engine_driver_cpu_s']:.1f}"
    )
    assert measured["ratio"] <= CEILING[kind]
