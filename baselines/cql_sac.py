"""Train the pick and place sub-policies offline (CQL-SAC, SAC offline or BC), chain them, evaluate.

    python baselines/cql_sac.py --task HRC/CobotPickPlace-v0 --dataset mixed --seeds 0-4 \\
        [--budget smoke|sitting|full] [--algo cql_sac|sac|bc] [--out DIR] [--publish] [--train-only]

The study's method: each sub-task (pick, place) is learned from its own offline dataset
(``hrc-bench datasets build --task HRC/CobotPickPlace-v0`` builds them) for the budget's
gradient steps, in epochs of ``epoch_steps``; after every epoch the sub-policy is evaluated on
``eval_episodes`` episodes of its sub-task (the learning curves: success and return per epoch,
beside the epoch's mean training losses). ``--algo sac`` is the same learner without the CQL
penalty, ``--algo bc`` behaviour cloning on the same data for as many gradient steps (at most
its ``gradient_steps`` in baselines/hyperparams/cql_sac.toml). ``--budget sitting`` trains on the
sitting's datasets (what one person records in about 30 minutes; ``hrc-bench datasets build
--task HRC/CobotPickPlace-v0 --tier mixed --budget sitting`` builds them) for full's gradient
steps, and its results file says which (``training.datasets``: each sub-task's id, episodes and steps);
``smoke`` and ``full`` train on the full datasets.

The sub-policy kept is the epoch with the best curve success, then return (the earlier on a
tie). For place, a budget's ``chain_eval_episodes`` also scores each epoch on that many chain
episodes (``pick_and_place``: the trained pick sub-policy, then this epoch's place one), and the
epoch kept is the one whose place and chain success shares add up highest: the protocol's TSR
counts the chain as much as the place sub-task, and a place sub-policy must work from the grasps
the learned pick leaves.

The curve episodes are the same for every epoch, seed and method: reset seeds
``episode_seed(CURVE_SEED, i)`` (disjoint from the protocol's eval seeds), with the card's train
people in turn, never the held-out test ones, so nothing about them is seen before the final test.

Chaining: the pick policy acts until the observation's desired object position (entries 13-15)
equals the target (entries 10-12), which the env switches to once the block is picked (held at
its lift height); the place policy acts from then on. The rule reads only the observation, so the
chained policy is the policy of every phase: pick, place and pick_and_place, the protocol's three
conditions, evaluated with the held-out test people.

Run folders: DIR/<algo>/cobot_pick_place/<dataset>/<budget>/seed<k>/ with ``config.json``
(resolved hyperparameters, budget, datasets and their cards, the exact command, the commit, where
it ran: ``node``, :func:`hrc_bench.training.run_log.node`),
per sub-task ``<phase>/checkpoint/`` (SB3 ``save`` of the model, or BC's weights, and
``progress.json`` with the gradient steps done and the curve, after every epoch),
``<phase>/curve.csv``, then ``<phase>/model.zip`` (BC: ``model.pt``) and ``<phase>/done.json``
(curve, gradient steps, time) once the sub-task is trained, and ``eval.json`` (the protocol's
records, which marks the seed done: a finished run is reused, not retrained; its records from an
older protocol revision are made again from its saved sub-policies, noted as ``reevaluated`` in
``eval.json``). A killed run
started again with the same command resumes from its last epoch, with the weights an
uninterrupted run would have (each epoch is reseeded from the seed and the gradient steps done).
It says so on stderr, once per sub-task:
``cql_sac seed 0 place: resumed from .../seed0/place/checkpoint at gradient step 2000 of 6000 (epoch 2)``,
and ``cql_sac seed 0 pick: finished earlier, reusing its results (.../seed0/pick/done.json)`` for
a part an earlier attempt finished.

Results file: DIR/submissions/<algo>_<dataset>_cobot_pick_place_<budget>.json. Its times:
``meta.wall_time_s`` is the training time (epochs and their curve episodes) summed over the seeds,
both sub-tasks and every attempt, the final evaluation not included; ``training.elapsed_s`` is
the wall time of the command that wrote the file (this attempt); ``training.time`` says both per
seed, with this attempt's training and the resume points (:mod:`hrc_bench.training.run_log`; each point
names its ``phase``). ``--train-only`` writes the seeds' run folders only, no results file; the
same command without it, with every seed, reuses them and writes it.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from hrc_bench.cobot_pick_place.driver import METHODS, run
from hrc_bench.training.arguments import EXIT_USAGE, UsageError, add_run_arguments, parse_seeds


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="HRC/CobotPickPlace-v0", help="task id")
    parser.add_argument("--dataset", default="mixed", help="dataset tier: expert, noisy or mixed")
    parser.add_argument(
        "--algo", default="cql_sac", choices=list(METHODS), help="sac: no CQL penalty; bc: cloning"
    )
    parser.add_argument("--seeds", default="0-4", help="train seeds, e.g. 0-4 or 0,2")
    add_run_arguments(parser)
    args = parser.parse_args(argv)

    from hrc_bench.cards import CardError, load_card
    from hrc_bench.training.datasets import DatasetMissingError

    try:
        seeds = parse_seeds(args.seeds)
        if load_card(args.task).package != "hrc_bench.cobot_pick_place":
            raise UsageError(f"--task {args.task}: this baseline is for HRC/CobotPickPlace-v0")
        path = run(
            args.algo,
            args.task,
            args.dataset,
            seeds,
            args.budget,
            Path(args.out),
            not args.no_progress,
            args.publish,
            write_results=not args.train_only,
        )
    except (UsageError, CardError, DatasetMissingError, ValueError) as e:
        print(f"{Path(__file__).name}: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    if path is not None:
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
