"""The WarehouseCollect figure, like the Hu-bot study's Fig. 4 and 6, from the runs' own files.

    python baselines/plot_warehouse_collect.py --runs runs/full [--budget full] --out docs/warehouse_collect_training.png

Left: Setup I validation metrics over the stages (median and quartiles across runs),
total_success and steps. Right: the imperfect runs' final test with (Setup II-a) and without
(Setup II-b) the human helper, one line per run.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np


def load(runs: Path, budget: str) -> tuple[list[dict], list[tuple[dict, dict]]]:
    base = runs / "td3" / "warehouse_collect" / budget
    setup_i, pairs = [], []
    for run in sorted(base.glob("run*"), key=lambda p: int(p.name[3:])):
        first = run / "setup_i" / "summary.json"
        if first.exists():
            setup_i.append(json.loads(first.read_text()))
        a, b = run / "setup_iia" / "summary.json", run / "setup_iib" / "summary.json"
        if a.exists() and b.exists():
            pairs.append((json.loads(a.read_text()), json.loads(b.read_text())))
    if not setup_i:
        raise FileNotFoundError(
            f"no finished Setup I runs under {base}; run baselines/td3.py --budget {budget} first"
        )
    return setup_i, pairs


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", default="runs/full", help="the --out folder of td3.py and td3_human.py")
    parser.add_argument("--budget", default="full", choices=["smoke", "full"])
    parser.add_argument("--out", default="docs/warehouse_collect_training.png")
    args = parser.parse_args(argv)
    try:
        setup_i, pairs = load(Path(args.runs), args.budget)
    except FileNotFoundError as e:
        print(f"{Path(__file__).name}: error: {e}", file=sys.stderr)
        return 2

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 4, figsize=(16, 3.8))
    n_stages = min(len(r["stages"]) for r in setup_i)
    stages = np.arange(1, n_stages + 1)
    for ax, metric, top in ((axes[0], "total_success", 7), (axes[1], "steps", 200)):
        values = np.array([[s[metric] for s in r["stages"][:n_stages]] for r in setup_i])
        q1, med, q3 = np.percentile(values, [25, 50, 75], axis=0)
        ax.fill_between(stages, q1, q3, alpha=0.3, label="quartiles")
        ax.plot(stages, med, label=f"median of {len(setup_i)} runs")
        ax.axhline(top, ls=":", c="gray")
        ax.set_xlabel("validation stage (1,000 steps)")
        ax.set_ylabel(metric)
        ax.set_title(f"Setup I: {metric}")
        ax.legend(loc="lower right" if metric == "total_success" else "upper right", fontsize=8)
    for ax, metric in ((axes[2], "total_success"), (axes[3], "steps")):
        if not pairs:
            ax.text(0.5, 0.5, "no Setup II runs", ha="center", va="center", transform=ax.transAxes)
            ax.set_axis_off()
            continue
        with_help = [np.mean([r[metric] for r in a["records"]]) for a, _ in pairs]
        without = [np.mean([r[metric] for r in b["records"]]) for _, b in pairs]
        for w, wo in zip(with_help, without, strict=True):
            ax.plot([0, 1], [wo, w], c="gray", alpha=0.6, marker="o")
        ax.boxplot([without, with_help], positions=[0, 1], widths=0.3)
        ax.set_xticks([0, 1], ["without help\n(II-b)", "with help\n(II-a)"])
        ax.set_ylabel(f"final test {metric}")
        ax.set_title(f"Setup II, {len(pairs)} imperfect runs")
    fig.suptitle(
        f"HRC/WarehouseCollect-v0, TD3, budget {args.budget} (from baselines/td3.py and td3_human.py)"
    )
    fig.tight_layout()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp.png")
    fig.savefig(tmp, dpi=110)
    tmp.replace(out)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
