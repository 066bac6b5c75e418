"""Run a set of commands that depend on one another, several at a time, each into its own log.

The main job (``make smoke``, ``make full``) is a dozen scripts: dataset builds, the baselines
of five tasks, their reference policies. Most are independent, and each uses one core, so on a
machine with ``n`` cores they go ``n`` at a time. A job starts when the jobs it comes ``after``
have succeeded; among the ready ones, the one heading the longest remaining chain (by the
``cost`` estimates) starts first. A failed job's dependents are skipped, the other jobs go on
(like ``make -k``), and :func:`run_jobs` reports every job's outcome. The scripts resume from
their checkpoints, so running the plan again redoes only what did not finish.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

__all__ = ["Job", "JobError", "JobResult", "check_plan", "run_jobs", "summary_table"]


class JobError(ValueError):
    """A plan that cannot run: a repeated name, an unknown or circular dependency."""


@dataclass(frozen=True)
class Job:
    """One command of a plan."""

    name: str
    argv: tuple[str, ...]
    after: tuple[str, ...] = ()
    """Names of the jobs that must succeed before this one starts."""
    cost: float = 1.0
    """Estimated seconds, only used to start the longest chains first."""


@dataclass
class JobResult:
    name: str
    status: str  # "ok", "failed" (exit code in returncode), or "skipped" (a dependency failed)
    seconds: float = 0.0
    returncode: int | None = None
    log: Path | None = None
    blocked_by: list[str] = field(default_factory=list)


def check_plan(jobs: Sequence[Job]) -> dict[str, float]:
    """Check a plan; return each job's priority: its cost plus the costliest chain after it."""
    by_name: dict[str, Job] = {}
    for job in jobs:
        if job.name in by_name:
            raise JobError(f"job {job.name!r} is defined twice")
        by_name[job.name] = job
    for job in jobs:
        for dep in job.after:
            if dep not in by_name:
                raise JobError(f"job {job.name!r} comes after {dep!r}, which is not a job of the plan")
    children: dict[str, list[str]] = {name: [] for name in by_name}
    for job in jobs:
        for dep in job.after:
            children[dep].append(job.name)
    priority: dict[str, float] = {}
    visiting: set[str] = set()

    def chain(name: str) -> float:
        if name in priority:
            return priority[name]
        if name in visiting:
            raise JobError(f"job {name!r} depends on itself through {sorted(visiting)}")
        visiting.add(name)
        value = by_name[name].cost + max((chain(c) for c in children[name]), default=0.0)
        visiting.discard(name)
        priority[name] = value
        return value

    for name in by_name:
        chain(name)
    return priority


def _tail(path: Path, lines: int = 15) -> str:
    text = path.read_text(errors="replace").replace("\r", "\n")
    kept = [line for line in text.splitlines() if line.strip()]
    return "\n".join(kept[-lines:])


def run_jobs(
    jobs: Sequence[Job],
    *,
    workers: int,
    log_dir: str | Path,
    env: dict[str, str] | None = None,
    echo: Callable[[str], None] | None = None,
    progress: bool = True,
    poll_s: float = 0.2,
) -> dict[str, JobResult]:
    """Run ``jobs``, at most ``workers`` at a time; each one's output goes to ``log_dir/<name>.log``.

    ``env`` is added to the children's environment. ``echo`` receives a line when a job starts,
    ends or is skipped (and a failed job's last log lines). Returns every job's result, in the
    plan's order.
    """
    from tqdm.auto import tqdm

    if workers < 1:
        raise JobError(f"workers must be at least 1, got {workers}")
    priority = check_plan(jobs)
    log_dir = Path(log_dir)
    log_dir.mkdir(parents=True, exist_ok=True)
    child_env = {**os.environ, **(env or {})}
    results: dict[str, JobResult] = {}
    running: dict[str, tuple[subprocess.Popen[bytes], float, IO[bytes]]] = {}
    pending = list(jobs)
    # The bar (jobs done, and how long each running one has run) only on a terminal: in a log
    # its redraws would bury the start and end lines.
    bar = tqdm(
        total=len(jobs),
        desc="jobs",
        unit="job",
        disable=not (progress and sys.stderr.isatty()),
        file=sys.stderr,
    )
    write = echo or bar.write
    began = time.perf_counter()
    shown = ""

    def say(line: str) -> None:  # each line stamped with the time since the plan began
        minutes, seconds = divmod(int(time.perf_counter() - began), 60)
        write(f"[{minutes:02d}:{seconds:02d}] {line}")

    def ready(job: Job) -> bool:
        return all(dep in results and results[dep].status == "ok" for dep in job.after)

    def blocked(job: Job) -> list[str]:
        return [d for d in job.after if d in results and results[d].status != "ok"]

    try:
        while pending or running:
            for job in list(pending):  # skip what can no longer run
                failed = blocked(job)
                if failed:
                    pending.remove(job)
                    results[job.name] = JobResult(job.name, "skipped", blocked_by=failed)
                    say(f"skip  {job.name} (after failed {', '.join(failed)})")
                    bar.update()
            startable = sorted((j for j in pending if ready(j)), key=lambda j: -priority[j.name])
            while startable and len(running) < workers:
                job = startable.pop(0)
                pending.remove(job)
                log = log_dir / f"{job.name}.log"
                out: IO[bytes] = log.open("wb")
                out.write(f"$ {' '.join(job.argv)}\n".encode())
                out.flush()
                proc = subprocess.Popen(list(job.argv), stdout=out, stderr=subprocess.STDOUT, env=child_env)
                running[job.name] = (proc, time.perf_counter(), out)
                say(f"start {job.name}")
            for name, (proc, start, stream) in list(running.items()):
                code = proc.poll()
                if code is None:
                    continue
                stream.close()
                del running[name]
                seconds = time.perf_counter() - start
                log = log_dir / f"{name}.log"
                status = "ok" if code == 0 else "failed"
                results[name] = JobResult(name, status, seconds, code, log)
                if status == "ok":
                    say(f"done  {name} in {seconds:.0f} s")
                else:
                    say(f"FAIL  {name} (exit {code}) after {seconds:.0f} s; the end of {log}:")
                    say(_tail(log))
                bar.update()
            if running:
                now = time.perf_counter()
                postfix = ", ".join(f"{n} {now - s:.0f}s" for n, (_, s, _) in running.items())
                if postfix != shown:  # redraw once a second, not every poll
                    bar.set_postfix_str(postfix, refresh=True)
                    shown = postfix
                time.sleep(poll_s)
    finally:
        for proc, _, stream in running.values():  # interrupted: stop the children too
            proc.terminate()
            proc.wait()
            stream.close()
        bar.close()
    return {job.name: results[job.name] for job in jobs}


def summary_table(results: dict[str, JobResult]) -> str:
    """A plain-text table of the jobs' outcomes and times."""
    width = max(len(n) for n in results)
    lines = [f"{'job':<{width}}  {'status':<7}  {'seconds':>7}  log"]
    for r in results.values():
        seconds = f"{r.seconds:.0f}" if r.status != "skipped" else "-"
        lines.append(f"{r.name:<{width}}  {r.status:<7}  {seconds:>7}  {r.log or ''}")
    return "\n".join(lines)
