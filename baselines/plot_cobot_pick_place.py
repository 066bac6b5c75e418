"""The CobotPickPlace learning curves, like the CQL/SAC study's Fig. 9-12, from the results files.

    python baselines/plot_cobot_pick_place.py --results leaderboards/submissions --budget full \\
        --out docs/cobot_pick_place_training.png

One column per sub-task (pick, place). Rows: evaluation success (the 16 curve episodes after each
epoch) and evaluation return, the chain's curve success (place only: the epoch's place sub-policy
after the trained pick one, where the budget scores it), then the training side: the critics' mean Q of the dataset actions
and the epoch's mean critic loss (BC: its loss). One line per method (CQL-SAC, SAC offline,
behaviour cloning): the mean over train seeds, the band their min and max; a dot marks each seed's
kept epoch (the best curve point by the script's selection rule, which the protocol then evaluates).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from hrc_bench.cobot_pick_place.driver import METHODS, selection_key  # the rule that kept each epoch

FILES = METHODS  # algo -> method name, as in the results files
ROWS = (
    ("eval_success", "evaluation success"),
    ("eval_return", "evaluation return"),
    ("chain_success", "chain curve success"),
    ("train/q_data", "Q of dataset actions"),
    ("train/critic_loss", "training loss"),
)


def load(folder: Path, tier: str, budget: str) -> dict[str, dict[str, dict[str, list[dict]]]]:
    """``{method: {seed: {phase: curve}}}`` from ``<algo>_<tier>_cobot_pick_place_<budget>.json``."""
    found = {}
    for algo, method in FILES.items():
        path = folder / f"{algo}_{tier}_cobot_pick_place_{budget}.json"
        if path.exists():
            found[method] = json.loads(path.read_text())["training"]["curves"]
    if not found:
        raise FileNotFoundError(
            f"no CobotPickPlace results for tier {tier!r}, budget {budget!r} under {folder}; "
            f"run baselines/cql_sac.py --budget {budget} first"
        )
    return found


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", default="leaderboards/submissions", help="folder of the results files")
    parser.add_argument("--dataset", default="mixed", help="dataset tier")
    parser.add_argument("--budget", default="full", choices=["smoke", "full"])
    parser.add_argument("--out", default="docs/cobot_pick_place_training.png")
    args = parser.parse_args(argv)
    try:
        curves = load(Path(args.results), args.dataset, args.budget)
    except FileNotFoundError as e:
        print(f"{Path(__file__).name}: error: {e}", file=sys.stderr)
        return 2

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(ROWS), 2, figsize=(11, 2.6 * len(ROWS)), sharex="col", squeeze=False)
    for col, phase in enumerate(("pick", "place")):
        for method, seeds in curves.items():
            runs = [seeds[s][phase] for s in sorted(seeds, key=int)]
            n = min(len(r) for r in runs)
            steps = np.array([row["gradient_steps"] for row in runs[0][:n]]) / 1000
            for row, (key, label) in enumerate(ROWS):
                source = (
                    "train/bc_loss" if key == "train/critic_loss" and method == "Behaviour cloning" else key
                )
                if source not in runs[0][0]:
                    continue
                values = np.array([[r[source] for r in run[:n]] for run in runs], dtype=float)
                ax = axes[row][col]
                (line,) = ax.plot(steps, values.mean(axis=0), label=method)
                ax.fill_between(
                    steps, values.min(axis=0), values.max(axis=0), alpha=0.2, color=line.get_color()
                )
                if key == "eval_success":
                    best = [max(range(n), key=lambda i, r=run: selection_key(r[i])) for run in runs]
                    ax.plot(
                        steps[best], values[np.arange(len(runs)), best], "o", color=line.get_color(), ms=4
                    )
                ax.set_ylabel(label)
                if key == "train/critic_loss":
                    ax.set_yscale("log")
        for row, (_, label) in enumerate(ROWS):
            ax = axes[row][col]
            if not ax.lines:  # the chain is scored for place epochs only (after the trained pick)
                ax.text(
                    0.5,
                    0.5,
                    f"not scored for {phase} epochs",
                    ha="center",
                    va="center",
                    transform=ax.transAxes,
                )
                ax.set_yticks([])
                ax.set_ylabel(label)
        axes[0][col].set_title(f"{phase} ({args.dataset} data, {args.budget} budget)")
        axes[-1][col].set_xlabel("gradient steps (thousands)")
    axes[0][0].legend(fontsize=8)
    fig.tight_layout()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out.with_suffix(".tmp.png"), dpi=110)
    out.with_suffix(".tmp.png").replace(out)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
