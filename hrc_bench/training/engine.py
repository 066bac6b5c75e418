"""Run a plan of commands on Ray: a local instance by default, an existing cluster by its address.

The main job (``make smoke``, ``make full``) and sweeps are plans of :class:`Job`: dataset builds,
one training run per (method, task, seed, budget), a merge per (method, task) that writes its
results file, the reference policies. Each job is one Ray task that runs the job's command in a
subprocess, with the resources it asks for (``num_cpus``, ``num_gpus``); the jobs it comes
``after`` are passed to it as object references, so Ray starts it once they are done, on any
node with a free CPU. A job whose node is lost is retried elsewhere (``max_retries``); a failed
job's dependents are skipped and the rest of the plan goes on (like ``make -k``). The scripts
resume from their checkpoints, so running the plan again redoes only what did not finish.

Files. Every node runs its jobs in the driver's working directory, by its absolute path, and
writes the jobs' files there (``--out``, the logs, the datasets): the plan's folder must be on
storage every node mounts at the same path (one machine, or a shared file system such as NFS).
Before a job runs, its node checks that it sees the plan's token file and fails the job in one
line if not, so no file is left on a node the driver cannot read. Each job's command gets
``HRC_BENCH_RAY_NODE_ID`` (the Ray node id it runs on), which the baselines record in each
run folder's ``config.json``.

``address=None`` starts a local Ray instance for the plan, bound to 127.0.0.1 with no dashboard,
and stops it afterwards; ``"auto"`` or ``"HOST:PORT"`` joins an existing cluster
(``ray start --head``), which is left running.
"""

from __future__ import annotations

import os
import secrets
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hrc_bench.training.run_log import (
    RAY_NODE_ID_VARIABLE as NODE_ID_ENV,  # the job's Ray node id, for its config.json
)

__all__ = [
    "NODE_ID_ENV",
    "Job",
    "JobError",
    "JobResult",
    "check_plan",
    "plan_listing",
    "run_plan",
    "split",
    "spread",
    "summary_table",
]

MAX_RETRIES = 3
"""Times a job is started again after its node (or worker process) is lost."""


class JobError(ValueError):
    """A plan that cannot run: a repeated name, an unknown or circular dependency, a bad value."""


@dataclass(frozen=True)
class Job:
    """One command of a plan."""

    name: str
    argv: tuple[str, ...]
    after: tuple[str, ...] = ()
    """Names of the jobs that must succeed before this one starts."""
    cost: float = 1.0
    """Estimated seconds, only used to submit the longest chains first."""
    num_cpus: float = 1.0
    num_gpus: float = 0.0


@dataclass
class JobResult:
    name: str
    status: str  # "ok", "failed" (exit code in returncode, or error), or "skipped" (a dependency failed)
    seconds: float = 0.0
    returncode: int | None = None
    log: Path | None = None
    blocked_by: list[str] = field(default_factory=list)
    node_id: str | None = None
    attempts: int = 1
    error: str = ""
    """Why a job failed without an exit code (its node lost on every try, its files out of reach)."""
    tail: str = ""
    """The last lines of a failed job's log."""


def check_plan(jobs: Sequence[Job]) -> dict[str, float]:
    """Check a plan; return each job's priority: its cost plus the costliest chain after it."""
    by_name: dict[str, Job] = {}
    for job in jobs:
        if job.name in by_name:
            raise JobError(f"job {job.name!r} is defined twice")
        if not job.name or "/" in job.name or job.name.startswith("."):
            raise JobError(f"job name {job.name!r} must be a non-empty file name (it names the job's log)")
        if job.num_cpus < 0 or job.num_gpus < 0:
            raise JobError(
                f"job {job.name!r} asks for negative resources ({job.num_cpus} CPUs, {job.num_gpus} GPUs)"
            )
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


def submission_order(jobs: Sequence[Job]) -> list[Job]:
    """The jobs in an order Ray can take them: each after what it needs, the longest chains first."""
    priority = check_plan(jobs)
    done: set[str] = set()
    order: list[Job] = []
    waiting = sorted(jobs, key=lambda j: -priority[j.name])
    while waiting:
        ready = next(j for j in waiting if all(d in done for d in j.after))
        waiting.remove(ready)
        done.add(ready.name)
        order.append(ready)
    return order


def tail(path: Path, lines: int = 15) -> str:
    """The last non-empty ``lines`` of a log (progress bars' carriage returns made line ends)."""
    try:
        text = path.read_text(errors="replace").replace("\r", "\n")
    except OSError:
        return ""
    kept = [line for line in text.splitlines() if line.strip()]
    return "\n".join(kept[-lines:])


def _die_with_parent() -> None:  # pragma: no cover - runs in the child between fork and exec
    """Linux: the job's process is killed when the Ray worker running it dies (a lost node, a
    stopped plan), so a retry never runs beside an orphan writing the same run folder."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def execute(
    job: Job,
    cwd: str,
    log_dir: str,
    env: Mapping[str, str],
    token: tuple[str, str],
    *deps: JobResult,
) -> JobResult:
    """Run one job's command (the body of its Ray task); never raises for the job's own failure."""
    import ray

    blocked = [d.name for d in deps if d.status != "ok"]
    if blocked:
        return JobResult(job.name, "skipped", blocked_by=blocked)
    node = ray.get_runtime_context().get_node_id()
    token_path, token_value = token
    try:
        seen = Path(token_path).read_text()
    except OSError:
        seen = ""
    if seen != token_value:
        return JobResult(
            job.name,
            "failed",
            node_id=node,
            error=(
                f"node {node[:12]} does not see the plan's folder {cwd}: the engine runs every job in the "
                "driver's folder, which must be on storage every node mounts at the same path"
            ),
        )
    log = Path(log_dir) / f"{job.name}.log"
    with (Path(log_dir) / f".{job.name}.started").open("a") as started:  # the driver's view: one line a try
        started.write(f"{time.time()} {node}\n")
    start = time.perf_counter()
    with log.open("ab") as out:
        out.write(f"$ {' '.join(job.argv)}\n".encode())
        out.flush()
        proc = subprocess.Popen(
            list(job.argv),
            cwd=cwd,
            stdout=out,
            stderr=subprocess.STDOUT,
            env={**os.environ, **env, NODE_ID_ENV: node},
            preexec_fn=_die_with_parent if sys.platform.startswith("linux") else None,
        )
        try:
            code = proc.wait()
        finally:
            if proc.poll() is None:  # the task was cancelled: stop the job with it
                proc.kill()
                proc.wait()
    seconds = time.perf_counter() - start
    status = "ok" if code == 0 else "failed"
    return JobResult(job.name, status, seconds, code, log, node_id=node, tail="" if code == 0 else tail(log))


def loopback_only() -> None:
    """Make Ray, imported after this, bind every address to 127.0.0.1 (a local instance).

    Ray turns 127.0.0.1 into the machine's interface address, unless clusters are off (its
    setting for single-machine platforms): a local instance then sends nothing off loopback.
    """
    if "ray" in sys.modules and os.environ.get("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER") != "0":
        import ray._private.ray_constants as constants

        constants.ENABLE_RAY_CLUSTER = False
    os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"


def unreachable(address: str, timeout: float = 5.0) -> str | None:
    """Why a ``HOST:PORT`` Ray address does not answer (a TCP connection to it fails), else None.

    Other forms (``auto``, ``ray://...``) are left to Ray, which says so at once.
    """
    host, sep, port = address.rpartition(":")
    if not sep or "://" in address or not port.isdigit():
        return None
    try:
        with socket.create_connection((host, int(port)), timeout=timeout):
            return None
    except OSError as e:
        return e.strerror or type(e).__name__
    except OverflowError as e:  # a port above 65535
        return str(e)


def connect(address: str | None, workers: int | None) -> tuple[str, str]:
    """Start (``address`` None) or join a Ray instance: (its address, "started", "joined" or "in use").

    "in use": this process was already connected (``ray.init`` before), and stays so.
    """
    if address is None or address.rpartition(":")[0] in ("127.0.0.1", "localhost"):
        loopback_only()  # else Ray turns 127.0.0.1 into the interface address
    if address is None:
        # Ray runs its workers at niceness 15; the plan's jobs are the work, not a background
        # chore: at 0 they share the machine as the runner's subprocesses always did.
        os.environ.setdefault("RAY_worker_niceness", "0")
        # Its log monitor looks for new log files ten times a second, for a driver that reads
        # none (log_to_driver off): once in 5 s cuts its idle cost from 0.7 to 0.24 CPU-s a minute.
        os.environ.setdefault("RAY_LOG_MONITOR_MANY_FILES_THRESHOLD", "0")
        os.environ.setdefault("LOG_NAME_UPDATE_INTERVAL_S", "5")
    import ray

    if ray.is_initialized():
        return str(ray.get_runtime_context().gcs_address), "in use"
    quiet = {"log_to_driver": False, "configure_logging": True, "logging_level": "ERROR"}
    if address is None:
        if workers is not None and workers < 1:
            raise JobError(f"workers must be at least 1, got {workers}")
        cpus = workers if workers is not None else (os.cpu_count() or 1)
        info = ray.init(
            address="local",
            num_cpus=cpus,
            include_dashboard=False,
            _node_ip_address="127.0.0.1",
            **quiet,  # type: ignore[arg-type]
        )
        return str(info.address_info["gcs_address"]), "started"  # type: ignore[attr-defined]
    why = unreachable(address)
    if why:  # Ray itself would retry for minutes, printing warnings
        raise JobError(
            f"cannot reach a Ray cluster at {address!r} ({why}); start one with `ray start --head`, "
            "or give the address `ray status` prints on its head node"
        )
    try:
        info = ray.init(address=address, **quiet)  # type: ignore[arg-type]
    except (ConnectionError, ValueError, RuntimeError) as e:
        raise JobError(
            f"cannot reach a Ray cluster at {address!r} ({e}); start one with `ray start --head`"
        ) from e
    return str(info.address_info["gcs_address"]), "joined"  # type: ignore[attr-defined]


def _started(log_dir: Path, jobs: Sequence[Job]) -> tuple[dict[str, tuple[float, str]], dict[str, int]]:
    """(when and on which node each started job last started, how many times it started)."""
    running: dict[str, tuple[float, str]] = {}
    attempts: dict[str, int] = {}
    for job in jobs:
        try:
            lines = (log_dir / f".{job.name}.started").read_text().split()
        except OSError:
            continue
        if len(lines) >= 2:
            running[job.name] = (float(lines[-2]), lines[-1])
            attempts[job.name] = len(lines) // 2
    return running, attempts


def run_plan(
    jobs: Sequence[Job],
    *,
    log_dir: str | Path,
    address: str | None = None,
    workers: int | None = None,
    env: Mapping[str, str] | None = None,
    echo: Callable[[str], None] | None = None,
    progress: bool = True,
    max_retries: int = MAX_RETRIES,
) -> dict[str, JobResult]:
    """Run ``jobs`` on Ray; each one's output goes to ``log_dir/<name>.log``.

    ``address``: None starts a local instance of ``workers`` CPUs (default: the machine's) for
    the plan and stops it afterwards; "auto" or "HOST:PORT" uses that cluster. ``env`` is added to
    the jobs' environment. ``echo`` receives a line when a job starts, ends or is skipped (and a
    failed job's last log lines). Returns every job's result, in the plan's order.
    """
    from tqdm.auto import tqdm

    order = submission_order(jobs)
    if address is not None and workers is not None:
        raise JobError(
            "workers is the size of a local instance; a cluster has its own (give one or the other)"
        )
    log_dir = Path(log_dir).resolve()
    log_dir.mkdir(parents=True, exist_ok=True)
    for job in jobs:  # this plan's logs and starts only (a retried job's tries go one after the other)
        (log_dir / f".{job.name}.started").unlink(missing_ok=True)
        (log_dir / f"{job.name}.log").write_bytes(b"")
    token = (str(log_dir / ".engine-token"), secrets.token_hex(16))
    Path(token[0]).write_text(token[1])
    bar = tqdm(
        total=len(jobs),
        desc="jobs",
        unit="job",
        disable=not (progress and sys.stderr.isatty()),
        file=sys.stderr,
    )
    write = echo or bar.write
    began = time.perf_counter()

    def say(line: str) -> None:  # each line stamped with the time since the plan began
        minutes, seconds = divmod(int(time.perf_counter() - began), 60)
        write(f"[{minutes:02d}:{seconds:02d}] {line}")

    in_use, how = connect(address, workers)
    import ray

    where = "a local Ray instance" if how == "started" else "the Ray cluster"
    cpus = ray.cluster_resources().get("CPU", 0)
    say(f"Ray: {where} at {in_use} ({len(ray.nodes())} node(s), {cpus:g} CPUs); {len(jobs)} jobs")
    results: dict[str, JobResult] = {}
    refs: dict[str, Any] = {}
    try:
        task = ray.remote(execute)
        cwd = str(Path.cwd())
        for job in order:
            refs[job.name] = task.options(
                num_cpus=job.num_cpus,
                num_gpus=job.num_gpus,
                max_retries=max_retries,
                retry_exceptions=False,
                name=job.name,
            ).remote(job, cwd, str(log_dir), dict(env or {}), token, *(refs[d] for d in job.after))
        by_ref = {ref: name for name, ref in refs.items()}
        pending = list(refs.values())
        announced: set[str] = set()
        shown = ""
        while pending:
            done, pending = ray.wait(pending, num_returns=1, timeout=1.0)
            running, attempts = _started(log_dir, jobs)
            for name, (_, node) in running.items():
                if name not in announced and name not in results:
                    announced.add(name)
                    say(f"start {name} on node {node[:12]}")
            for ref in done:
                name = by_ref[ref]
                try:
                    result: JobResult = ray.get(ref)
                except ray.exceptions.RayError as e:  # its node lost on every try, or a dependency's
                    job = next(j for j in jobs if j.name == name)
                    failed = [d for d in job.after if d in results and results[d].status != "ok"]
                    if failed:
                        result = JobResult(name, "skipped", blocked_by=failed)
                    else:
                        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
                        result = JobResult(name, "failed", error=f"{type(e).__name__}: {first}")
                result.attempts = max(attempts.get(name, 1), 1)
                results[name] = result
                bar.update()
                if result.status == "ok":
                    again = f", attempt {result.attempts}" if result.attempts > 1 else ""
                    say(f"done  {name} in {result.seconds:.0f} s{again}")
                elif result.status == "skipped":
                    say(f"skip  {name} (after failed {', '.join(result.blocked_by)})")
                elif result.error:
                    say(f"FAIL  {name}: {result.error}")
                else:
                    say(
                        f"FAIL  {name} (exit {result.returncode}) after {result.seconds:.0f} s; the end of {result.log}:"
                    )
                    say(result.tail)
            now = time.time()
            live = sorted(((now - t, n) for n, (t, _) in running.items() if n not in results), reverse=True)
            postfix = f"{len(live)} running" + (f", longest {live[0][1]} {live[0][0]:.0f}s" if live else "")
            if postfix != shown:
                bar.set_postfix_str(postfix, refresh=True)
                shown = postfix
    except KeyboardInterrupt:
        for ref in refs.values():
            ray.cancel(ref, force=True)
        raise
    finally:
        bar.close()
        if how != "in use":
            ray.shutdown()  # stops the instance it started; leaves a joined cluster running
        Path(token[0]).unlink(missing_ok=True)
    return {job.name: results[job.name] for job in jobs}


def spread(
    fn: Callable[..., list[Any]],
    items: Sequence[Any],
    *args: Any,
    address: str | None = None,
    workers: int | None = None,
    parts_per_cpu: int = 4,
) -> list[Any]:
    """``fn(items, *args)`` on Ray: ``items`` in contiguous parts (``parts_per_cpu`` per CPU of the
    instance), each part one Ray task of one CPU; the parts' lists joined in ``items``' order.

    ``address`` and ``workers`` as :func:`run_plan`'s. ``fn`` must be importable on every node (a
    module-level function of an installed package).
    """
    _, how = connect(address, workers)
    import ray

    try:
        cpus = max(1, int(ray.cluster_resources().get("CPU", 1)))
        parts = split(items, parts_per_cpu * cpus)
        print(f"{len(items)} items in {len(parts)} Ray tasks over {cpus} CPUs", file=sys.stderr)
        task = ray.remote(num_cpus=1, max_retries=MAX_RETRIES)(fn)
        shared = [ray.put(a) for a in args]
        done = ray.get([task.remote(part, *shared) for part in parts])
        return [x for part in done for x in part]
    finally:
        if how != "in use":
            ray.shutdown()


def split(items: Sequence[Any], parts: int) -> list[list[Any]]:
    """``items`` in at most ``parts`` contiguous runs of near-equal length, in order."""
    parts = max(1, min(parts, len(items)))
    size, extra = divmod(len(items), parts)
    out, start = [], 0
    for i in range(parts):
        end = start + size + (1 if i < extra else 0)
        out.append(list(items[start:end]))
        start = end
    return out


def plan_listing(jobs: Sequence[Job]) -> str:
    """One line per job: its name, its command and what it comes after (``--list``)."""
    return "\n".join(
        f"{job.name}: {' '.join(job.argv)}" + (f"  (after {', '.join(job.after)})" if job.after else "")
        for job in jobs
    )


def summary_table(results: Mapping[str, JobResult]) -> str:
    """A plain-text table of the jobs' outcomes, times and nodes."""
    width = max(len(n) for n in results)
    lines = [f"{'job':<{width}}  {'status':<7}  {'seconds':>7}  {'node':<12}  log"]
    for r in results.values():
        seconds = f"{r.seconds:.0f}" if r.status != "skipped" else "-"
        node = (r.node_id or "")[:12]
        lines.append(f"{r.name:<{width}}  {r.status:<7}  {seconds:>7}  {node:<12}  {r.log or ''}")
    return "\n".join(lines)
