"""Sweeps: a grid of tasks x methods x seeds x budgets as one plan on the engine (:mod:`hrc_bench.training.engine`).

    hrc-bench sweep [GRID.toml] [--tasks ...] [--methods ...] [--seeds 0-2] [--budgets smoke ...]
                    [--out DIR] [--address HOST:PORT | --jobs N] [--list]

A method is a reference baseline by name (``dqfd``, ``dqn``, ``td3``, ``td3_help``, ``cnn``,
``cql_sac``, ``sac``, ``bc``, ``tqc_her``: the scripts in ``baselines/``, each seed one job and a
merge that writes the results file), a policy ``module:callable`` (obs -> action, evaluated
under each task's protocol by ``hrc-bench evaluate``), or a training script ``script:PATH``,
run as ``python PATH --task T --seeds S --budget B --out DIR``, which writes its results files to
``DIR/submissions``. The plan ends with the leaderboard tables of what it ran
(``DIR/leaderboard``). A grid file holds the same keys: ``tasks``, ``methods``, ``seeds`` (``"0-2"``
or a list) and ``budgets``; the command line overrides it.
"""

from __future__ import annotations

import re
import sys
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hrc_bench.cards import slug
from hrc_bench.training.engine import Job, JobError

LETTER = "HRC/LetterAssembly-v0"
WAREHOUSE = "HRC/WarehouseCollect-v0"
COBOT = "HRC/CobotPickPlace-v0"
STATION = ("HRC/StationAssistSmall-v0", "HRC/StationAssist-v0")
TELEOP = ("HRC/TeleopAssist-v0", "HRC/TeleopAssistPickPlace-v0")

BASELINES: dict[str, tuple[str, tuple[str, ...], tuple[str, ...]]] = {
    # method: (script, its arguments, the tasks it runs on)
    "dqfd": ("dqfd.py", (), (LETTER,)),
    "dqn": ("dqfd.py", ("--algo", "dqn"), (LETTER,)),
    "td3": ("td3.py", (), (WAREHOUSE,)),
    "td3_help": ("td3_human.py", (), (WAREHOUSE,)),
    "cnn": ("cnn.py", ("--train", "D1", "--val", "D3", "--test", "D4"), STATION),
    "cql_sac": ("cql_sac.py", ("--algo", "cql_sac", "--dataset", "mixed"), (COBOT,)),
    "sac": ("cql_sac.py", ("--algo", "sac", "--dataset", "mixed"), (COBOT,)),
    "bc": ("cql_sac.py", ("--algo", "bc", "--dataset", "mixed"), (COBOT,)),
    "tqc_her": ("tqc_her.py", (), TELEOP),
}
"""The reference baselines a sweep runs by name."""

DATA = {LETTER: (), COBOT: ("--tier", "mixed"), STATION[0]: (), STATION[1]: ()}
"""The tasks whose baselines train on datasets, built first (``hrc-bench datasets build``)."""


@dataclass(frozen=True)
class Grid:
    tasks: tuple[str, ...]
    methods: tuple[str, ...]
    seeds: tuple[int, ...]
    budgets: tuple[str, ...]


def _seeds(value: Any, where: str) -> tuple[int, ...]:
    from hrc_bench.training.arguments import parse_seeds

    if isinstance(value, str):
        return tuple(parse_seeds(value))
    if (
        isinstance(value, list)
        and value
        and all(isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in value)
    ):
        return tuple(value)
    raise JobError(f'{where}: seeds must be a range like "0-2" or a list of integers >= 0, got {value!r}')


def load_grid(path: str | Path | None = None, **override: Any) -> Grid:
    """A grid from a TOML file and/or keyword values (``None`` values are not given)."""
    from hrc_bench.cards import BUDGET_TIERS, all_cards

    table: dict[str, Any] = {}
    where = "the command line"
    if path is not None:
        where = str(path)
        try:
            table = tomllib.loads(Path(path).read_text(encoding="utf-8"))
        except (OSError, tomllib.TOMLDecodeError) as e:
            raise JobError(f"cannot read the grid file {path}: {e}") from e
        unknown = set(table) - {"tasks", "methods", "seeds", "budgets"}
        if unknown:
            raise JobError(
                f"{path}: unknown key(s) {', '.join(sorted(unknown))}; a grid has tasks, methods, seeds, budgets"
            )
    table.update({k: v for k, v in override.items() if v is not None})
    for key in ("tasks", "methods"):
        value = table.get(key)
        if not isinstance(value, list | tuple) or not value or not all(isinstance(v, str) for v in value):
            raise JobError(f"{where}: {key} must be a non-empty list of names, got {value!r}")
    ids = {c.id for c in all_cards().values()} | {v.id for c in all_cards().values() for v in c.variants}
    for task in table["tasks"]:
        if task not in ids:
            raise JobError(f"unknown task {task!r}; the tasks are {', '.join(sorted(ids))}")
    for method in table["methods"]:
        if method not in BASELINES and not re.fullmatch(r"(script:.+|[\w.]+:[\w.]+)", method):
            raise JobError(
                f"unknown method {method!r}: expected a baseline ({', '.join(BASELINES)}), "
                "a policy module:callable or a training script script:PATH"
            )
    budgets = table.get("budgets", ["smoke"])
    if isinstance(budgets, str):
        budgets = [budgets]
    for b in budgets:
        if b not in BUDGET_TIERS:
            raise JobError(f"unknown budget {b!r}; the tiers are {', '.join(BUDGET_TIERS)}")
    return Grid(
        tuple(table["tasks"]), tuple(table["methods"]), _seeds(table.get("seeds", "0"), where), tuple(budgets)
    )


def scripts_dir() -> Path:
    here = Path(__file__).resolve().parents[2] / "baselines"
    if not (here / "dqfd.py").is_file():
        raise JobError(
            f"the reference baselines' scripts are not at {here}: sweep them from a clone of the repository"
        )
    return here


def per_seed(job: Job, seeds: Sequence[int], out: str) -> list[Job]:
    """``job`` (a baseline script with ``--seeds``) as one ``--train-only`` job per seed and a merge.

    The merge, named as ``job``, is ``job``'s own command with every seed: it reuses the trained
    seeds and writes the results file. One seed: ``job`` alone.
    """
    listed = list(seeds)
    if len(listed) < 2:
        return [job]
    argv = list(job.argv)
    for flag in ("--seeds", "--out"):
        if flag in argv:
            del argv[argv.index(flag) : argv.index(flag) + 2]
    if "--publish" in argv:
        argv.remove("--publish")
    runs = [
        Job(
            f"{job.name}-s{k}",
            (*argv, "--seeds", str(k), "--train-only", "--out", out),
            job.after,
            job.cost / len(listed),
        )
        for k in listed
    ]
    spec = ",".join(str(k) for k in listed)
    merge = list(job.argv)
    if "--seeds" in merge:
        merge[merge.index("--seeds") + 1] = spec
    else:
        merge += ["--seeds", spec]
    return [*runs, Job(job.name, tuple(merge), (*job.after, *(r.name for r in runs)), 5)]


def _name(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "-", text).strip("-")


def grid_jobs(grid: Grid, out: str) -> list[Job]:
    """The plan of a grid: datasets, each (method, task, budget)'s seeds and merge, the tables."""
    py = sys.executable
    cli = str(Path(py).parent / "hrc-bench") if (Path(py).parent / "hrc-bench").exists() else "hrc-bench"
    jobs: list[Job] = []
    data: dict[str, str] = {}
    seeds = ",".join(str(s) for s in grid.seeds)
    for budget in grid.budgets:
        for task in grid.tasks:
            for method in grid.methods:
                tag = f"{_name(method)}-{slug(task)}-{budget}"
                if method in BASELINES:
                    script, extra, tasks = BASELINES[method]
                    if task not in tasks:
                        raise JobError(f"method {method!r} runs on {', '.join(tasks)}, not {task}")
                    after: tuple[str, ...] = ()
                    if task in DATA:
                        if task not in data:
                            data[task] = f"data-{slug(task)}"
                            jobs.append(
                                Job(
                                    data[task],
                                    (cli, "datasets", "build", "--task", task, *DATA[task]),
                                    cost=60,
                                )
                            )
                        after = (data[task],)
                    if method == "td3_help":
                        after = (f"td3-{slug(task)}-{budget}",)
                        if "td3" not in grid.methods:
                            raise JobError("td3_help continues td3's runs: put td3 in the grid's methods too")
                    argv = (
                        py,
                        str(scripts_dir() / script),
                        *extra,
                        "--task",
                        task,
                        "--seeds",
                        seeds,
                        "--budget",
                        budget,
                        "--out",
                        out,
                    )
                    parts = per_seed(Job(tag, argv, after, 60.0 * len(grid.seeds)), grid.seeds, out)
                    if method == "td3_help" and len(parts) > 1:  # run k continues Setup I's run k
                        parts = [
                            p
                            if p is parts[-1]
                            else Job(p.name, p.argv, (f"{after[0]}-s{p.name.rsplit('-s', 1)[1]}",), p.cost)
                            for p in parts
                        ]
                    jobs.extend(parts)
                elif method.startswith("script:"):
                    path = method.split(":", 1)[1]
                    argv = (py, path, "--task", task, "--seeds", seeds, "--budget", budget, "--out", out)
                    jobs.append(Job(tag, argv, cost=60.0 * len(grid.seeds)))
                else:  # a policy module:callable, not trained: evaluated once per task
                    if budget != grid.budgets[0]:
                        continue
                    tag = f"{_name(method)}-{slug(task)}"
                    stem = re.sub(r"[^a-z0-9]+", "_", method.lower()).strip("_")  # a submission's file name
                    path = f"{out}/submissions/{stem}_{slug(task)}.json"
                    argv = (
                        cli,
                        "evaluate",
                        "--task",
                        task,
                        "--policy",
                        method,
                        "--budget",
                        "none",
                        "--out",
                        path,
                    )
                    jobs.append(Job(tag, argv, cost=30))
    table = (
        cli,
        "leaderboard",
        "build",
        "--submissions",
        f"{out}/submissions",
        "--out",
        f"{out}/leaderboard",
        "--summary",
    )
    jobs.append(Job("leaderboard", table, tuple(j.name for j in jobs if not j.name.startswith("data-")), 5))
    return jobs
