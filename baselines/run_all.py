"""Train and evaluate every reference baseline of the suite at one budget, on Ray.

    python baselines/run_all.py [--budget smoke|sitting|full] [--jobs N | --address HOST:PORT|auto]
                                [--out DIR] [--publish] [--only NAME ...] [--list]

This is the main job behind ``make smoke`` and ``make full``: the dataset builds, the baselines
of the five tasks and their reference policies, as one plan of jobs with their dependencies
(``--budget sitting``: the headline tier's, :func:`sitting_plan`). A baseline with several seeds
is one job per seed (``dqfd-letter-s0``: ``--train-only``, into its run folder) and a merge
(``dqfd-letter``: the same script with every seed, which reuses them and writes the results
file), so the seeds spread over the CPUs and nodes. The plan runs on Ray (:mod:`hrc_bench.training.engine`):
by default a local instance of ``--jobs`` CPUs (one per core) started for the run and stopped
after it; ``--address`` runs it on an existing cluster (``ray start --head``), whose nodes must
see this folder at the same path. Each job uses one CPU and writes DIR/logs/<job>.log; a line is
printed as each starts (and on which node) and ends, with a failed job's last log lines. Every
script resumes from its checkpoints, so after a crash or Ctrl-C the same command redoes only what
did not finish. ``--only`` runs the named jobs and what they need. Exits 1 if a job failed. The
leaderboard is built afterwards (``hrc-bench leaderboard build``).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from hrc_bench.cards import BUDGET_TIERS
from hrc_bench.training.arguments import parse_seeds
from hrc_bench.training.engine import Job, JobError, plan_listing, run_plan, summary_table
from hrc_bench.training.sweep import per_seed

LETTER = "HRC/LetterAssembly-v0"
WAREHOUSE = "HRC/WarehouseCollect-v0"
STATION_SMALL = "HRC/StationAssistSmall-v0"
COBOT = "HRC/CobotPickPlace-v0"
TELEOP = "HRC/TeleopAssist-v0"


def _cli() -> str:
    here = Path(sys.executable).parent / "hrc-bench"
    return str(here) if here.exists() else "hrc-bench"


def split_seeds(jobs: list[Job], out: str, budget: str) -> list[Job]:
    """Every job of ``jobs`` that trains several seeds, split by :func:`per_seed`; dependents of a
    per-seed baseline (TD3 + help after TD3) wait for that seed only, then their own merge."""
    from hrc_bench.cards import load_card

    warehouse = load_card(WAREHOUSE)
    runs = list(warehouse.train_seeds[: warehouse.budget(budget)["runs"]])
    split: list[Job] = []
    for job in jobs:
        argv = list(job.argv)
        trains = any(a.startswith("baselines/") and a != "baselines/anchors.py" for a in argv)
        if not trains or "--reference" in argv or "--references-only" in argv:
            split.append(job)
            continue
        seeds: str | list[int] | None = argv[argv.index("--seeds") + 1] if "--seeds" in argv else None
        if seeds is None and ("baselines/td3.py" in argv or "baselines/td3_human.py" in argv):
            seeds = runs
        if seeds is None:
            split.append(job)
            continue
        parts = per_seed(job, parse_seeds(seeds) if isinstance(seeds, str) else seeds, out)
        if "baselines/td3_human.py" in argv and len(parts) > 1:  # run k continues Setup I's run k
            parts = [
                Job(p.name, p.argv, tuple(f"{d}-s{p.name.rsplit('-s', 1)[1]}" for d in p.after), p.cost)
                if p is not parts[-1]
                else p
                for p in parts
            ]
        split.extend(parts)
    return split


def plan(budget: str, out: str, publish: bool) -> list[Job]:
    """The jobs of ``budget``, the seeds of each baseline as jobs of their own (:func:`split_seeds`)."""
    return split_seeds(whole_plan(budget, out, publish), out, budget)


def whole_plan(budget: str, out: str, publish: bool) -> list[Job]:
    """The jobs of ``budget``, in the order of the README; costs are seconds measured on 2 cores."""
    if budget == "sitting":
        return sitting_plan(out, publish)
    py = sys.executable
    cli = _cli()
    pub = ("--publish",) if publish else ()
    o = ("--out", out, *pub)

    def script(name: str, *args: str) -> tuple[str, ...]:
        return (py, f"baselines/{name}.py", *args, *o)

    if budget == "smoke":
        letter_seeds, seeds = "0-2", "0"
        # each job's seconds in a run of the smoke plan on 2 idle cores, two jobs side by side
        # (2026-12-22, 36303db; the CNN then at 12 epochs, 183 s); a baseline's cost is its seeds'
        # and its merge's together
        cost = {"dqfd": 145, "dqn": 85, "td3": 150, "td3_help": 135, "cnn": 130, "cql": 75, "tqc": 40}
        cost["tqc_pick"] = 85
    else:
        letter_seeds, seeds = "0-4", "0-4"
        # TD3's: the study's 21 runs
        cost = {"dqfd": 3000, "dqn": 2000, "td3": 63000, "td3_help": 16800, "cnn": 4000, "cql": 8000}
        cost["tqc"] = 2000
        cost["tqc_pick"] = (
            5 * 2000
        )  # 25,000 DemoTQC steps (five side by side on 2 cores: 64 min each), and evaluation, per seed
        cost["tqc_plain"] = 5 * 2000  # plain TQC + HER at the same entry and steps, no demonstrations
    b = ("--budget", budget)
    jobs = [
        Job("letter-data", (cli, "datasets", "build", "--task", LETTER), cost=5),
        Job(
            "dqfd-letter",
            script("dqfd", "--task", LETTER, "--seeds", letter_seeds, *b),
            ("letter-data",),
            cost["dqfd"],
        ),
        Job(
            "dqn-letter",
            script("dqfd", "--algo", "dqn", "--task", LETTER, "--seeds", letter_seeds, *b),
            ("letter-data",),
            cost["dqn"],
        ),
        Job("anchors-letter", script("anchors", "--task", LETTER), cost=5),
        Job("td3-warehouse", script("td3", "--task", WAREHOUSE, *b), cost=cost["td3"]),
        Job(
            "td3-help-warehouse",
            script("td3_human", "--task", WAREHOUSE, *b),
            ("td3-warehouse",),
            cost["td3_help"],
        ),
        Job("anchors-warehouse", script("anchors", "--task", WAREHOUSE), cost=10),
        Job("station-data", (cli, "datasets", "build", "--task", STATION_SMALL), cost=60),
        Job(
            "references-station",
            script("cnn", "--task", STATION_SMALL, "--reference", "hold", "random", "oracle"),
            cost=135,
        ),
    ]
    split = ("--val", "D3", "--test", "D4", *b)
    if budget == "smoke":
        jobs.append(
            Job(
                "cnn-d1-station",
                script("cnn", "--task", STATION_SMALL, "--train", "D1", *split, "--seeds", seeds),
                ("station-data",),
                cost["cnn"],
            )
        )
    else:
        for train in (["D1"], ["D1", "D2"]):
            tag = "".join(train).lower()
            jobs.append(
                Job(
                    f"cnn-{tag}-station",
                    script("cnn", "--task", STATION_SMALL, "--train", *train, *split),
                    ("station-data",),
                    cost["cnn"],
                )
            )
    # smoke trains on the mixed tier only, so builds only that one (both sub-tasks)
    tiers = ("--tier", "mixed") if budget == "smoke" else ()
    jobs.append(
        Job("cobot-data", (cli, "datasets", "build", "--task", COBOT, *tiers), cost=45 if tiers else 115)
    )
    algos = ["cql_sac"] if budget == "smoke" else ["cql_sac", "sac", "bc"]
    for algo in algos:
        jobs.append(
            Job(
                f"{algo.replace('_', '-')}-cobot",
                script(
                    "cql_sac", "--algo", algo, "--task", COBOT, "--dataset", "mixed", "--seeds", seeds, *b
                ),
                ("cobot-data",),
                cost["cql"],
            )
        )
    jobs.append(
        Job(
            "tqc-her-teleop",
            script("tqc_her", "--task", TELEOP, "--mode", "reach", "--seeds", seeds, *b),
            cost=cost["tqc"],
        )
    )
    # pick-and-place: DemoTQC, and the operator references (human_human, human, random agent)
    jobs.append(
        Job(
            "tqc-her-pick-teleop",
            script("tqc_her", "--task", TELEOP, "--mode", "pick_and_place", "--seeds", seeds, *b),
            cost=cost["tqc_pick"],
        )
    )
    if budget == "full":  # plain TQC + HER: what the demonstrations bring (its rows beside DemoTQC's)
        jobs.append(
            Job(
                "tqc-her-plain-pick-teleop",
                script("tqc_her", "--task", TELEOP, "--mode", "pick_and_place", "--algo", "tqc_her_plain",
                       "--seeds", seeds, *b),
                cost=cost["tqc_plain"],
            )
        )  # fmt: skip
    # Every task's table holds its reference policies (random and scripted), smoke included.
    jobs.append(Job("anchors-cobot", script("anchors", "--task", COBOT), cost=55))
    if budget == "full":
        jobs += [
            Job("plot-letter", (py, "baselines/plot_letter_assembly.py", "--runs", out, "--out", "docs/letter_assembly_training.png"), ("dqfd-letter", "dqn-letter"), 5),
            Job("plot-warehouse", (py, "baselines/plot_warehouse_collect.py", "--runs", out, "--out", "docs/warehouse_collect_training.png"), ("td3-help-warehouse",), 5),
            Job(
                "compare-cobot",
                (cli, "compare", "leaderboards/submissions/cql_sac_mixed_cobot_pick_place_full.json",
                 "leaderboards/submissions/sac_mixed_cobot_pick_place_full.json", "--out", "leaderboards/cobot_pick_place_cql_vs_sac.json"),
                ("cql-sac-cobot", "sac-cobot"), 5,
            ),
            Job("plot-cobot", (py, "baselines/plot_cobot_pick_place.py", "--results", "leaderboards/submissions", "--out", "docs/cobot_pick_place_training.png"), ("cql-sac-cobot", "sac-cobot", "bc-cobot"), 5),
        ]  # fmt: skip
    return jobs


def sitting_plan(out: str, publish: bool) -> list[Job]:
    """The ``sitting`` tier's jobs: every reference and comparison method, 5 seeds (the study's 21 runs
    for TD3, 10 seeds for CobotPickPlace's and StationAssist's methods), on the tier's own datasets,
    then each study's paired comparison (``hrc-bench compare``).

    The untrained reference policies are the same at every tier (``anchors.py``, the CNN's
    ``--reference``); TeleopAssist's operator references come with the TQC + HER job. Costs are
    seconds of one core: measured where a sitting run was made (LetterAssembly's, TeleopAssist's),
    else estimated from the ``full`` runs' times.
    """
    py, cli = sys.executable, _cli()
    pub = ("--publish",) if publish else ()
    o = ("--out", out, *pub)
    b = ("--budget", "sitting")

    def script(name: str, *args: str) -> tuple[str, ...]:
        return (py, f"baselines/{name}.py", *args, *b, *o)

    def data(task: str, *args: str) -> tuple[str, ...]:
        return (cli, "datasets", "build", "--task", task, *args)

    # hrc-bench compare writes the paired difference of two results files beside the tables
    sub = f"{out}/submissions" if not publish else "leaderboards/submissions"

    def compare(name: str, a: str, b_: str, after: tuple[str, ...]) -> Job:
        return Job(
            name,
            (cli, "compare", f"{sub}/{a}_sitting.json", f"{sub}/{b_}_sitting.json",
             "--out", f"{out}/compare/{name.removeprefix('compare-')}_sitting.json"),
            after, 5,
        )  # fmt: skip

    return [
        Job("letter-data", data(LETTER), cost=20),
        Job("dqfd-letter", script("dqfd", "--task", LETTER, "--seeds", "0-4"), ("letter-data",), 260),
        Job("dqn-letter", script("dqfd", "--algo", "dqn", "--task", LETTER, "--seeds", "0-4"), ("letter-data",), 35),
        Job("anchors-letter", (py, "baselines/anchors.py", "--task", LETTER, *o), cost=5),
        Job("td3-warehouse", script("td3", "--task", WAREHOUSE), cost=63000),  # the study's 21 runs
        Job("td3-help-warehouse", script("td3_human", "--task", WAREHOUSE), ("td3-warehouse",), 13650),
        Job("anchors-warehouse", (py, "baselines/anchors.py", "--task", WAREHOUSE, *o), cost=10),
        Job("station-data", data(STATION_SMALL, "--budget", "sitting"), cost=60),
        Job("station-val-test", data(STATION_SMALL, "--tier", "D3"), cost=20),
        Job("station-test", data(STATION_SMALL, "--tier", "D4"), cost=20),
        Job(
            "cnn-sitting-station",
            script("cnn", "--task", STATION_SMALL, "--val", "D3", "--test", "D4", "--seeds", "0-9"),
            ("station-data", "station-val-test", "station-test"), 21000,  # measured: 35 min a seed
        ),
        # the sitting split between two people: the study's Table II question at the same human time;
        # 10 seeds, as at 5 the paired CI crossed 0 (+0.01 [-0.03, +0.07]) and issue 24 asks 10 then
        Job(
            "cnn-sitting2-station",
            script("cnn", "--task", STATION_SMALL, "--train", "sitting2", "--val", "D3", "--test", "D4", "--seeds", "0-9"),
            ("station-data", "station-val-test", "station-test"), 21000,
        ),
        Job("cobot-data", data(COBOT, "--budget", "sitting"), cost=400),
        # CobotPickPlace's three methods at 10 seeds: at 5, CQL-SAC minus behaviour cloning's paired
        # CI crossed 0 (+0.09 [-0.01, +0.22], revision 4), and issue 24 asks 10 where a study's
        # comparison does; SAC offline too, as a comparison pairs the same seeds
        *(
            Job(f"{algo.replace('_', '-')}-cobot",
                script("cql_sac", "--algo", algo, "--task", COBOT, "--dataset", "mixed", "--seeds", "0-9"),
                ("cobot-data",), cost)
            for algo, cost in (("cql_sac", 42000), ("sac", 36000), ("bc", 6000))
        ),
        Job("anchors-cobot", (py, "baselines/anchors.py", "--task", COBOT, *o), cost=60),
        Job("tqc-her-teleop", script("tqc_her", "--task", TELEOP, "--mode", "reach", "--seeds", "0-4"), cost=1100),
        Job("tqc-her-pick-teleop", script("tqc_her", "--task", TELEOP, "--mode", "pick_and_place", "--seeds", "0-4"), cost=5 * 4000),
        Job("tqc-her-plain-pick-teleop", script("tqc_her", "--task", TELEOP, "--mode", "pick_and_place", "--algo", "tqc_her_plain", "--seeds", "0-4"), cost=5 * 1500),  # measured: 50 min a seed, five on 2 cores, with its evaluation
        compare("compare-letter", "dqfd_letter_assembly", "dqn_letter_assembly", ("dqfd-letter", "dqn-letter")),
        compare("compare-warehouse", "td3_help_warehouse_collect", "td3_no_help_warehouse_collect", ("td3-help-warehouse",)),
        compare("compare-station", "cnn_sitting2_station_assist_small", "cnn_sitting_station_assist_small", ("cnn-sitting2-station", "cnn-sitting-station")),
        compare("compare-cobot", "cql_sac_mixed_cobot_pick_place", "sac_mixed_cobot_pick_place", ("cql-sac-cobot", "sac-cobot")),
    ]  # fmt: skip


def select(jobs: list[Job], only: list[str]) -> list[Job]:
    """The named jobs and every job they need."""
    by_name = {j.name: j for j in jobs}
    unknown = [n for n in only if n not in by_name]
    if unknown:
        raise JobError(f"unknown job(s) {', '.join(unknown)}; the jobs are: {', '.join(by_name)}")
    keep: set[str] = set()
    stack = list(only)
    while stack:
        name = stack.pop()
        if name not in keep:
            keep.add(name)
            stack.extend(by_name[name].after)
    return [j for j in jobs if j.name in keep]


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budget", default="smoke", choices=BUDGET_TIERS)
    parser.add_argument(
        "--jobs", type=int, default=None, help="CPUs of the local Ray instance (default: one per core)"
    )
    parser.add_argument(
        "--address",
        default=None,
        help="run on this Ray cluster (HOST:PORT, or auto) instead of a local instance",
    )
    parser.add_argument("--out", default=None, help="run folder (default: runs/<budget>)")
    parser.add_argument("--publish", action="store_true", help="also copy results to leaderboards/")
    parser.add_argument(
        "--only", nargs="+", default=None, metavar="NAME", help="these jobs and what they need"
    )
    parser.add_argument("--list", action="store_true", help="print the plan and exit")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    out = args.out or f"runs/{args.budget}"
    try:
        jobs = plan(args.budget, out, args.publish)
        if args.only:
            jobs = select(jobs, args.only)
        if args.list:
            print(plan_listing(jobs))
            return 0
        if args.address is not None and args.jobs is not None:
            raise JobError("--jobs sizes a local Ray instance; a cluster (--address) has its own CPUs")
        workers = None if args.address is not None else (args.jobs if args.jobs is not None else _cores())
        at = f"{workers} at a time" if workers else f"on the Ray cluster at {args.address}"
        print(f"{len(jobs)} jobs at the {args.budget} budget, {at}; logs in {out}/logs/")
        start = time.perf_counter()
        results = run_plan(
            jobs,
            workers=workers,
            address=args.address,
            log_dir=Path(out) / "logs",
            # one thread per job: the jobs already fill the cores; progress bars in the logs
            # update every 10 s rather than many times a second
            env={"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "TQDM_MININTERVAL": "10"},
            progress=not args.no_progress,
        )
    except JobError as e:
        print(f"run_all.py: error: {e}", file=sys.stderr)
        return 2
    print(summary_table(results))
    failed = [r.name for r in results.values() if r.status != "ok"]
    print(f"{len(results) - len(failed)} of {len(results)} jobs ok in {time.perf_counter() - start:.0f} s")
    if failed:
        print(f"not done: {', '.join(failed)}; the same command resumes them", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
