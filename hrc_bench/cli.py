"""The ``hrc-bench`` command: list, describe, evaluate, train, datasets, anchors, dtw-score, score,
compare, validate, submit, verify, leaderboard.

Every command has ``--help``; bad input ends with one line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hrc_bench.cards import BUDGET_TIERS, BUDGETS, UNTRAINED
from hrc_bench.training.arguments import EXIT_USAGE, UsageError, parse_seeds

# -- commands ------------------------------------------------------------------------------------------------


def cmd_list(args: argparse.Namespace) -> None:
    from hrc_bench.cards import all_cards

    for card in all_cards().values():
        print(f"{card.id:<34} {card.summary}")
        for v in card.variants:
            print(f"  {v.id:<32} {v.summary}")


def cmd_describe(args: argparse.Namespace) -> None:
    import gymnasium as gym

    from hrc_bench.cards import load_card

    card = load_card(args.task)
    env = gym.make(args.task)
    print(f"{args.task}  (task card {Path(card.path).name}, protocol revision {card.revision})")
    print(f"  {card.summary}")
    print(f"  study: {card.study}")
    print(f"  observation: {env.observation_space}")
    print(f"  action: {env.action_space}")
    print(f"  max_episode_steps: {card.max_episode_steps}")
    kwargs = env.spec.kwargs if env.spec else {}
    print(f"  kwargs: {_plain(kwargs) if kwargs else 'none (the env defaults)'}")
    train_humans, test_humans = card.humans_for(args.task)
    print(f"  humans: train {', '.join(train_humans)}; held-out test {', '.join(test_humans)}")
    print(f"  setting: {card.setting}; primary metric {card.primary_metric} (max {card.primary_max:g})")
    print(
        f"  train seeds {_plain(list(card.train_seeds))}; eval seeds {_plain(list(card.eval_seeds))}; "
        f"{card.episodes_per_product} episodes per {card.condition}"
        + (f" ({_plain(list(card.conditions))})" if card.conditions else "")
    )
    if card.eval_humans is not None:
        print(f"  evaluated with humans {', '.join(card.eval_humans)}")
    if card.reset_options:
        print(f"  every evaluation episode also resets with: {_plain(card.reset_options)}")
    if card.record_kwargs:
        print(f"  records may carry env kwargs: {_plain(card.record_kwargs)}")
    for name, budget in card.budgets.items():
        print(f"  budget {name}: {_plain(budget.values)}")
    print(f"  normalization: {_plain(card.normalization_for(args.task))}")
    print(f"  study's numbers: {_plain(card.reference)}")


def _plain(value: Any) -> str:
    """A card value as a person reads it: ``a = 1, b = [x, y]``, not a Python repr."""
    if isinstance(value, dict):
        return ", ".join(f"{k} = {_plain(v)}" for k, v in value.items())
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_plain(v) for v in value) + "]"
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def load_policy(spec: str, env: Any, algo: str | None) -> Any:
    """``builtin:NAME``, an SB3 model file (``--algo``), or ``module:callable`` mapping obs -> action."""
    from hrc_bench.evaluation.policies import builtin_policy
    from hrc_bench.evaluation.protocol import sb3_policy

    if spec.startswith("builtin:"):
        return builtin_policy(spec.split(":", 1)[1], env)
    if spec.endswith(".pt"):  # a task's own network: its card's [task] model_policy loads it
        from hrc_bench.cards import load_card
        from hrc_bench.registration import load_callable

        card = load_card(env.spec.id)
        if not card.model_policy:
            raise UsageError(
                f"--policy {spec}: {card.id} has no .pt model format (its card names no model_policy); "
                "give a stable-baselines3 .zip, builtin:NAME or module:callable"
            )
        if not Path(spec).is_file():
            raise UsageError(f"--policy {spec}: no such model file")
        return load_callable(card.model_policy)(spec)
    if spec.endswith(".zip"):
        if not Path(spec).is_file():
            raise UsageError(f"--policy {spec}: no such model file")
        if algo is None:  # a task whose models need its own loader (TeleopAssist's TQC + HER)
            from hrc_bench.cards import load_card
            from hrc_bench.registration import load_callable

            card = load_card(env.spec.id)
            if card.model_policy:
                try:
                    return load_callable(card.model_policy)(spec)
                except ValueError as e:
                    raise UsageError(f"--policy {spec}: {e}") from None
        import torch

        from hrc_bench.algos import model_class

        torch.set_num_threads(1)  # the baselines' networks are small: one thread is fastest
        return sb3_policy(_sb3_class(algo or "dqfd", model_class).load(spec, device="cpu"))
    if ":" in spec:
        module, name = spec.split(":", 1)
        if "" not in sys.path and str(Path.cwd()) not in sys.path:
            sys.path.insert(0, str(Path.cwd()))  # a module in the current folder, as `python -m` finds it
        try:
            obj = getattr(importlib.import_module(module), name)
        except (ImportError, AttributeError) as e:
            raise UsageError(f"--policy {spec}: cannot import it ({e})") from None
        return obj(env) if isinstance(obj, type) else obj
    raise UsageError(
        f"--policy must be builtin:random|builtin:expert, a model .zip, or module:callable; got {spec!r}"
    )


def _method_name(spec: str, limit: int = 80) -> str:
    """The default ``--method``: the policy as given, or for a long path its last parts that fit
    the results file's ``meta.method`` (at most ``limit`` characters), after ``.../``."""
    if len(spec) <= limit:
        return spec
    parts = Path(spec).parts
    name = parts[-1][-(limit - 4) :]
    for part in reversed(parts[:-1]):
        if len(part) + 1 + len(name) > limit - 4:
            break
        name = f"{part}/{name}"
    return f".../{name}"


def _sb3_class(algo: str, builtin: Any) -> Any:
    """A model class by name: the baselines' (dqfd, dqn, td3, td3_help) or any SB3 / sb3-contrib one."""
    from hrc_bench.algos import ALGOS

    if algo in ALGOS:
        return builtin(algo)
    for module in ("stable_baselines3", "sb3_contrib"):
        try:
            cls = getattr(importlib.import_module(module), algo.upper(), None)
        except ImportError:
            continue
        if cls is not None:
            return cls
    raise UsageError(
        f"--algo {algo!r} is not a baseline ({', '.join(ALGOS)}) nor a stable-baselines3 or sb3-contrib "
        "algorithm (sac, td3, ppo, tqc, ...)"
    )


def evaluate_part(
    part: list[Any], spec: str, algo: str | None, env_id: str, card: Any, policy_id: str, cwd: str
) -> list[Any]:
    """One part of a protocol's episodes on a Ray node (``hrc-bench evaluate --address``)."""
    import gymnasium as gym

    from hrc_bench.evaluation.protocol import rollouts

    os.chdir(cwd)  # a model's relative path, a module:callable next to the driver's folder
    if cwd not in sys.path:
        sys.path.insert(0, cwd)
    policy = load_policy(spec, gym.make(env_id), algo)
    return rollouts(env_id, part, policy, card, progress=False, policy_id=policy_id)


def cmd_evaluate(args: argparse.Namespace) -> None:
    from dataclasses import replace

    import gymnasium as gym

    from hrc_bench.cards import load_card
    from hrc_bench.evaluation.protocol import evaluate, results_file
    from hrc_bench.io import atomic_write_json
    from hrc_bench.results.submissions import MIN_TRAIN_SEEDS

    card = load_card(args.task).evaluated_at(args.budget)  # a tier may evaluate fewer episodes
    limit = card.human_minutes_limit(args.budget)
    if args.human_minutes is not None and not (
        0 <= args.human_minutes <= (limit if limit is not None else 1e6)  # nan and inf fail too
    ):
        raise UsageError(
            f"--human-minutes {args.human_minutes:g}: expected minutes from 0 to "
            f"{1e6 if limit is None else limit:g} at budget {args.budget!r} (the card's limit)"
        )
    env = gym.make(args.task)
    seeds: list[int | None]
    if args.train_seeds is not None:
        seeds = list(parse_seeds(args.train_seeds))
    else:
        seeds = [args.train_seed] * len(args.policy)
    if len(seeds) != len(args.policy):
        raise UsageError(
            f"--train-seeds names {len(seeds)} seeds for {len(args.policy)} --policy values; give one per policy"
        )
    if args.train_seeds is None and len(args.policy) > 1:
        raise UsageError("several --policy values need --train-seeds, one seed per policy (e.g. 0-2)")
    trained = {s for s in seeds if s is not None}
    fewest = MIN_TRAIN_SEEDS.get(args.budget, 0)
    if trained and len(trained) < fewest:  # a warning: a local look at fewer seeds is fine
        print(
            f"note: {len(trained)} train seed(s) at budget {args.budget!r}; `hrc-bench submit` needs at "
            f"least {fewest} (--policy and --train-seeds, one per seed)",
            file=sys.stderr,
        )
    method = args.method or _method_name(args.policy[0])
    start = time.perf_counter()
    records = []
    for spec, seed in zip(args.policy, seeds, strict=True):
        policy = load_policy(spec, env, args.algo)  # here too: a bad spec fails before any node works
        rollout = None
        if args.address is not None:
            from hrc_bench.training import engine

            def rollout(env_id: str, plan: list[Any], spec: str = spec) -> list[Any]:
                address = None if args.address == "local" else args.address
                return engine.spread(
                    evaluate_part, plan, spec, args.algo, env_id, card, method, os.getcwd(), address=address
                )

        records += evaluate(
            policy, card, policy_id=method, train_seed=seed, env_id=args.task, progress=True, rollout=rollout
        )
    results = results_file(
        records,
        method=method,
        task=args.task,
        budget=args.budget,
        train_seeds=[s for s in seeds if s is not None],
        wall_time_s=time.perf_counter() - start,
        human_minutes=args.human_minutes,
    )
    if args.out:
        atomic_write_json(args.out, results)
        print(f"wrote {len(records)} episode records to {args.out}")
    from hrc_bench.evaluation.scoring import format_table, summarize

    print(format_table([replace(s, budget=args.budget) for s in summarize(records, card)]))


def cmd_validate(args: argparse.Namespace) -> None:
    from hrc_bench.results.schema import ResultsError
    from hrc_bench.results.submissions import validate

    failed = []
    for path in args.files:
        try:
            results = validate(path, require_actions=not args.no_actions)
        except ResultsError as e:
            print(f"invalid: {e}", file=sys.stderr)
            failed.append(path)
            continue
        print(f"valid: {path} ({results.task}, {results.meta['method']!r}, {len(results.records)} episodes)")
    if failed:
        raise UsageError(f"{len(failed)} of {len(args.files)} files are invalid")


def cmd_submit(args: argparse.Namespace) -> None:
    from hrc_bench.results.submissions import submit

    path = submit(
        args.results,
        name=args.name,
        authors=args.authors,
        url=args.url,
        suite=args.suite,
        out_dir=args.out,
        overwrite=args.overwrite,
    )
    print(f"wrote {path}")
    print(
        f"next: `hrc-bench verify {path} --stamp`, `hrc-bench leaderboard build`, then open a pull request "
        f"adding {path} (and its stamp)"
    )


def cmd_verify(args: argparse.Namespace) -> None:
    from tqdm.auto import tqdm

    from hrc_bench.results.schema import ResultsError
    from hrc_bench.results.submissions import validate
    from hrc_bench.results.verify import verify_results, write_stamp

    failed = 0
    for path in args.files:
        bars: list[Any] = []

        def progress(i: int, n: int, name: str = Path(path).name, bars: list[Any] = bars) -> None:
            if not bars:
                bars.append(tqdm(total=n, desc=f"verify {name}", unit="ep", leave=False, disable=None))
            bars[0].update(i + 1 - bars[0].n)

        try:
            if args.stamp:  # a stamp is for the leaderboard, which takes only what validates
                validate(path)
            report = verify_results(path, progress=progress)
        except ResultsError as e:  # refused before any replay; the other files are still checked
            print(f"FAILED: {e}")
            failed += 1
            continue
        finally:
            for bar in bars:
                bar.close()
        print(report.summary())
        if report.ok and args.stamp:
            print(f"  stamp: {write_stamp(report)}")
        failed += not report.ok
    if failed:
        raise UsageError(f"{failed} of {len(args.files)} files failed verification")


def cmd_train(args: argparse.Namespace) -> None:
    from hrc_bench.cards import all_cards, load_card
    from hrc_bench.registration import load_callable

    card = load_card(args.task)
    if not card.driver:
        raise UsageError(
            f"{args.task} has no `hrc-bench train` driver (its card names none; its baseline script trains it); "
            "tasks with one: " + ", ".join(c.id for c in all_cards().values() if c.driver)
        )
    seeds = parse_seeds(args.seeds) if args.seeds else None
    try:
        paths = load_callable(card.driver)(
            args.algo, args.task, seeds, args.budget, Path(args.out), args.human, not args.no_progress
        )
    except ValueError as e:
        raise UsageError(str(e)) from None
    for path in paths:
        print(f"wrote {path}")


def cmd_datasets(args: argparse.Namespace) -> None:
    from hrc_bench.cards import load_card
    from hrc_bench.registration import load_callable

    card = load_card(args.task)
    if not card.datasets:
        raise UsageError(
            f"{args.task} has no demonstration datasets (its card names none); tasks with them: "
            + ", ".join(c.id for c in _cards_with_datasets())
        )
    load_callable(card.datasets)(args.action, args.task, args.tier, args.overwrite, args.budget)


def _cards_with_datasets() -> list[Any]:
    from hrc_bench.cards import all_cards

    return [c for c in all_cards().values() if c.datasets]


def cmd_dtw_score(args: argparse.Namespace) -> None:
    from hrc_bench.cards import load_card

    card = load_card(args.task)
    if card.human_kind != "teleop_partner":
        raise UsageError(f"dtw-score scores TeleopAssist operators; {args.task} has no teleop partner")
    from hrc_bench.teleop_assist.driver import dtw_score

    guidance = None
    if args.guidance != "builtin:expert":
        if not args.guidance.endswith(".zip"):
            raise UsageError(f"--guidance must be builtin:expert or a TQC model .zip, got {args.guidance!r}")
        if not Path(args.guidance).is_file():
            raise UsageError(f"--guidance {args.guidance}: no such model file")
        from hrc_bench.teleop_assist.driver import load_model

        guidance = load_model(args.task, args.guidance)
    result = dtw_score(args.task, args.human, args.seed, args.control, guidance)
    verdict = "passes" if result["score"] >= args.pass_score else "does not pass"
    print(
        f"{args.task} seed {args.seed}, operator {args.human} (control={args.control}) against "
        f"{args.guidance}: DTW distance {result['distance_m']:.3f} m over {result['operator_points']} and "
        f"{result['guidance_points']} points; score {result['score']:.1f} / 100 ({verdict} at {args.pass_score:g})"
    )


def cmd_anchors(args: argparse.Namespace) -> None:
    from hrc_bench.cards import load_card
    from hrc_bench.evaluation.anchors import measure_anchors, write_anchors

    card = load_card(args.task)
    values = measure_anchors(card, args.task)
    for name, value in values.items():
        print(f"{args.task} {name}: {value:.4f}")
    if args.write:
        write_anchors(card, values, args.task)
        print(f"wrote the anchors into {card.path}")


def cmd_score(args: argparse.Namespace) -> None:
    from hrc_bench.leaderboard.tables import score_files

    print(score_files(args.files, by_human=args.by_human))


def cmd_sweep(args: argparse.Namespace) -> int:
    from hrc_bench.training.engine import plan_listing, run_plan, summary_table
    from hrc_bench.training.sweep import grid_jobs, load_grid

    grid = load_grid(
        args.grid,
        tasks=args.tasks,
        methods=args.methods,
        seeds=args.seeds,
        budgets=args.budgets,
    )
    jobs = grid_jobs(grid, args.out)
    if args.list:
        print(plan_listing(jobs))
        return 0
    if args.address is not None and args.jobs is not None:
        raise UsageError("--jobs sizes a local Ray instance; a cluster (--address) has its own CPUs")
    print(
        f"sweep: {len(grid.tasks)} task(s) x {len(grid.methods)} method(s) x {len(grid.seeds)} seed(s) x "
        f"{len(grid.budgets)} budget(s): {len(jobs)} jobs; logs in {args.out}/logs/"
    )
    results = run_plan(
        jobs,
        log_dir=Path(args.out) / "logs",
        address=args.address,
        workers=args.jobs,
        env={"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "TQDM_MININTERVAL": "10"},
        progress=not args.no_progress,
    )
    print(summary_table(results))
    failed = [r.name for r in results.values() if r.status != "ok"]
    if failed:
        print(f"not done: {', '.join(failed)}; the same command resumes them", file=sys.stderr)
        return 1
    print(f"tables in {args.out}/leaderboard/")
    return 0


def cmd_compare(args: argparse.Namespace) -> None:
    from hrc_bench.io import atomic_write_json
    from hrc_bench.leaderboard.tables import compare_files, format_comparison

    report = compare_files(args.a, args.b)
    print(format_comparison(report))
    if args.out:
        atomic_write_json(Path(args.out), report)
        print(f"wrote {args.out}")


def cmd_leaderboard(args: argparse.Namespace) -> None:
    from hrc_bench.leaderboard.tables import build_leaderboard
    from hrc_bench.results.submissions import SubmissionsError

    headlines: list[str] = []
    try:
        paths = build_leaderboard(args.submissions, args.out, headlines=headlines)
    except SubmissionsError as e:
        for line in e.errors:
            print(f"invalid: {line}", file=sys.stderr)
        raise UsageError(
            f"{len(e.errors)} submission(s) fail `hrc-bench validate`; no table was written"
        ) from None
    if args.summary:
        print(
            f"wrote {len(paths)} files: tables {Path(args.out) / '*.md'} (and .csv), page {Path(args.out) / 'index.html'}"
        )
        if any("(smoke)" in line for line in headlines):
            print(SMOKE_SUMMARY)
        for line in headlines:
            print(f"  {line}")
    else:
        for p in paths:
            print(f"wrote {p}")
    if args.print:
        for p in paths:
            if p.suffix == ".md":
                print()
                print(p.read_text(encoding="utf-8"))


SMOKE_SUMMARY = "smoke checks the pipeline end to end: its numbers are not results (the published tables are in leaderboards/)"


# -- parser --------------------------------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    from hrc_bench import __version__

    parser = argparse.ArgumentParser(
        prog="hrc-bench", description=" ".join(__doc__.split("\n\n")[0].split()).replace("``", "")
    )
    parser.add_argument("--version", action="version", version=f"hrc-bench {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("list", help="list the registered tasks")
    p.set_defaults(func=cmd_list)

    p = sub.add_parser("describe", help="print a task's spaces, humans and protocol")
    p.add_argument("task")
    p.set_defaults(func=cmd_describe)

    p = sub.add_parser(
        "sweep",
        help="run a grid of tasks x methods x seeds x budgets on Ray, then build its leaderboard tables",
        description=" ".join(
            (importlib.import_module("hrc_bench.training.sweep").__doc__ or "").split("\n\n")[2].split()
        ).replace("``", "`"),
    )
    p.add_argument("grid", nargs="?", default=None, help="a grid file (TOML: tasks, methods, seeds, budgets)")
    p.add_argument("--tasks", nargs="+", default=None, metavar="TASK", help="task ids")
    p.add_argument(
        "--methods", nargs="+", default=None, metavar="METHOD", help="baselines, module:callable, script:PATH"
    )
    p.add_argument("--seeds", default=None, help="train seeds, e.g. 0-2 (default 0)")
    p.add_argument("--budgets", nargs="+", default=None, metavar="TIER", help="budget tiers (default smoke)")
    p.add_argument("--out", default="runs/sweep", help="output folder (default runs/sweep)")
    p.add_argument(
        "--address", default=None, help="a Ray cluster (HOST:PORT or auto); default a local instance"
    )
    p.add_argument(
        "--jobs", type=int, default=None, help="CPUs of the local instance (default: one per core)"
    )
    p.add_argument("--list", action="store_true", help="print the plan and exit")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("evaluate", help="evaluate a policy under a task's protocol and write a results file")
    p.add_argument("--task", required=True)
    p.add_argument(
        "--address",
        default=None,
        help="spread the episodes over this Ray cluster (HOST:PORT, auto; local: a local instance); "
        "the records are those of a run in this process for a policy whose actions depend only on its "
        "episode (its reset(seed) and observations): each part loads the policy afresh, so one that "
        "carries state from episode to episode gives other records",
    )
    p.add_argument(
        "--policy",
        required=True,
        nargs="+",
        help="builtin:random, builtin:expert, MODEL.zip, CNN.pt, or module:callable (obs -> action); "
        "one per train seed",
    )
    p.add_argument(
        "--algo",
        default=None,
        help="class of a MODEL.zip: dqfd, dqn, td3, td3_help, or any stable-baselines3 / sb3-contrib "
        "algorithm (sac, ppo, tqc, ...); default dqfd",
    )
    p.add_argument("--method", default=None, help="method name for the results file (default: the policy)")
    p.add_argument("--train-seed", type=int, default=None, help="train seed of a single --policy")
    p.add_argument("--train-seeds", default=None, help="train seeds of the --policy values, e.g. 0-2")
    p.add_argument(
        "--budget",
        default=UNTRAINED,
        choices=BUDGETS,
        help="the task card's budget tier the policy was trained at (none: not trained)",
    )
    p.add_argument(
        "--human-minutes",
        type=float,
        default=None,
        help="minutes of a person's time the training used (training.human_minutes), at most the "
        "card's limit for --budget (its [protocol.human_minutes]; sitting: about 30)",
    )
    p.add_argument("--out", default=None, help="results file to write (JSON)")
    p.set_defaults(func=cmd_evaluate)

    p = sub.add_parser("train", help="train and evaluate a reference baseline (as baselines/*.py do)")
    p.add_argument(
        "--algo",
        required=True,
        help="the task's reference method, as its driver names it: dqfd or dqn (LetterAssembly), td3 (WarehouseCollect's "
        "Setup I) or td3_help (its Setup II-a and II-b, after td3), cnn (StationAssist), cql_sac, sac or bc "
        "(CobotPickPlace), tqc_her or tqc_her_plain (TeleopAssist)",
    )
    p.add_argument("--task", required=True)
    p.add_argument("--seeds", default=None, help="train seeds (default: 0-4; td3: the budget's runs)")
    p.add_argument("--budget", default="smoke", choices=BUDGET_TIERS)
    p.add_argument(
        "--human",
        default=None,
        help="training human profile (default: the card's first train profile; td3_help: its test helpers in turn)",
    )
    p.add_argument("--out", default="runs")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=cmd_train)

    p = sub.add_parser("datasets", help="build or verify a task's demonstration datasets (Minari)")
    p.add_argument("action", choices=["build", "verify"])
    p.add_argument("--task", required=True)
    p.add_argument(
        "--tier",
        default="all",
        help="expert, non-expert, or all (default); StationAssist: D1..D4, sitting, sitting2 or all; CobotPickPlace: expert, noisy, mixed or all",
    )
    p.add_argument(
        "--budget",
        default="full",
        choices=("full", "sitting"),
        help="full: the datasets smoke and full train on; sitting: what one person records in a sitting "
        "(CobotPickPlace's sitting datasets, StationAssist's sitting demonstrations; LetterAssembly's are full's)",
    )
    p.add_argument("--overwrite", action="store_true", help="rebuild datasets that exist")
    p.set_defaults(func=cmd_datasets)

    p = sub.add_parser(
        "dtw-score", help="score an operator's trajectory against the agent's guidance (TeleopAssist, DTW)"
    )
    p.add_argument(
        "--task", default="HRC/TeleopAssist-v0", help="HRC/TeleopAssist-v0 or its PickPlace variant"
    )
    p.add_argument("--human", required=True, help="teleop-partner profile of the operator, e.g. shaky-novice")
    p.add_argument(
        "--seed", type=int, required=True, help="reset seed of the episode (the same for the guidance)"
    )
    p.add_argument(
        "--control",
        default="human",
        choices=["human", "human_agent", "human_human"],
        help="who commands in the operator's episode (default human: the study's training, the agent only guides)",
    )
    p.add_argument(
        "--guidance",
        default="builtin:expert",
        help="builtin:expert (default) or a TQC model .zip (baselines/tqc_her.py)",
    )
    p.add_argument("--pass-score", type=float, default=60.0, help="the pass mark (the study's 60)")
    p.set_defaults(func=cmd_dtw_score)

    p = sub.add_parser("anchors", help="measure the normalization anchors (random and expert) of a task")
    p.add_argument("task")
    p.add_argument("--write", action="store_true", help="write them into the task card")
    p.set_defaults(func=cmd_anchors)

    p = sub.add_parser("score", help="mean and IQM with 95%% bootstrap CIs from results files")
    p.add_argument("files", nargs="+")
    p.add_argument("--by-human", action="store_true", help="also break down by human profile")
    p.set_defaults(func=cmd_score)

    p = sub.add_parser(
        "compare",
        help="primary metric of results A minus B, paired by train seed (or by episode against an untrained "
        "reference), with a 95%% bootstrap CI",
    )
    p.add_argument("a", help="results file A, a trained policy (e.g. CQL-SAC)")
    p.add_argument(
        "b",
        help="results file B, same task: the same train seeds (e.g. SAC offline), or an untrained reference "
        "evaluated on the same episodes (e.g. TeleopAssist's two operators)",
    )
    p.add_argument("--out", default=None, help="also write the comparison as JSON")
    p.set_defaults(func=cmd_compare)

    p = sub.add_parser("validate", help="check results or submission files against the schema and protocol")
    p.add_argument("files", nargs="+")
    p.add_argument(
        "--no-actions", action="store_true", help="accept records without action logs (not verifiable)"
    )
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("submit", help="validate a results file and add it to leaderboards/submissions/")
    p.add_argument("results")
    p.add_argument("--name", required=True, help="the method's name on the leaderboard")
    p.add_argument("--authors", required=True)
    p.add_argument("--url", required=True, help="paper or code, https://...")
    p.add_argument("--suite", default=None, help="the entry it counts under in the suite-wide table")
    p.add_argument("--out", default="leaderboards/submissions")
    p.add_argument("--overwrite", action="store_true")
    p.set_defaults(func=cmd_submit)

    p = sub.add_parser("verify", help="replay the recorded action logs and check every recorded number")
    p.add_argument("files", nargs="+")
    p.add_argument(
        "--stamp",
        action="store_true",
        help="record each pass in leaderboards/verified/ (the leaderboard's verified column); a stamp also needs `validate` to pass",
    )
    p.set_defaults(func=cmd_verify)

    p = sub.add_parser("leaderboard", help="regenerate the leaderboard tables from submissions")
    p.add_argument("action", choices=["build"])
    p.add_argument("--submissions", default="leaderboards/submissions")
    p.add_argument("--out", default="leaderboards")
    p.add_argument("--print", action="store_true", help="print the tables after writing them")
    p.add_argument(
        "--summary",
        action="store_true",
        help="print one line per task (each row's method, budget and headline score) and where the tables are",
    )
    p.set_defaults(func=cmd_leaderboard)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    from hrc_bench.cards import CardError

    user_errors: tuple[type[BaseException], ...] = (UsageError, CardError, FileNotFoundError, FileExistsError)
    try:
        from hrc_bench.results.schema import ResultsError

        user_errors += (ResultsError,)
    except ImportError:
        pass
    try:
        code = args.func(args)
    except user_errors as e:
        print(f"hrc-bench {args.command}: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except ValueError as e:
        # Env and profile construction report bad kwargs or names as ValueError with one line.
        print(f"hrc-bench {args.command}: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("interrupted; runs resume from their last checkpoint", file=sys.stderr)
        return 130
    return code if isinstance(code, int) else 0


if __name__ == "__main__":
    sys.exit(main())
