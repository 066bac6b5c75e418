"""The study's figure from real runs: return per training episode, DQfD (pre-trained) vs DQN, with epsilon.

    python baselines/plot_letter_assembly.py --runs runs/full --budget full --out docs/letter_assembly_training.png

Reads every ``seed*/curve.json`` of ``RUNS/{dqfd,dqn}/letter_assembly/BUDGET/``; plots the mean
over seeds with the min-max spread of (top) the training-episode return and (bottom) the
greedy policy's worst return over the three products after each episode.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np


def load_curves(runs: Path, algo: str, budget: str) -> dict[str, np.ndarray]:
    files = sorted((runs / algo / "letter_assembly" / budget).glob("seed*/curve.json"))
    if not files:
        raise FileNotFoundError(
            f"no {algo} curves under {runs / algo / 'letter_assembly' / budget}; run baselines/dqfd.py first"
        )
    curves = [json.loads(f.read_text()) for f in files]
    return {
        "returns": np.array([c["returns"] for c in curves]),
        "epsilon": np.array(curves[0]["epsilon"]),
        "greedy_min": np.array([[min(g) for g in c["greedy"][1:]] for c in curves]),
        "seeds": np.array(len(files)),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", default="runs/full")
    parser.add_argument("--budget", default="full")
    parser.add_argument("--out", default="docs/letter_assembly_training.png")
    args = parser.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    try:
        data = {algo: load_curves(Path(args.runs), algo, args.budget) for algo in ("dqfd", "dqn")}
    except FileNotFoundError as e:
        print(f"{Path(__file__).name}: error: {e}", file=sys.stderr)
        return 2
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    styles = {
        "dqfd": ("tab:red", "DQfD, pre-trained on 3 demonstrations"),
        "dqn": ("tab:blue", "DQN, no pre-training"),
    }
    for algo, d in data.items():
        color, label = styles[algo]
        x = np.arange(1, d["returns"].shape[1] + 1)
        for ax, key in ((top, "returns"), (bottom, "greedy_min")):
            y = d[key]
            ax.plot(x, y.mean(axis=0), color=color, label=f"{label} (mean of {int(d['seeds'])} seeds)")
            ax.fill_between(x, y.min(axis=0), y.max(axis=0), color=color, alpha=0.2, linewidth=0)
    eps_ax = top.twinx()
    eps = data["dqfd"]["epsilon"]
    eps_ax.plot(np.arange(1, len(eps) + 1), eps, color="0.4", linestyle="--", label="epsilon")
    eps_ax.set_ylabel("epsilon")
    eps_ax.set_ylim(-0.05, 1.05)
    top.set_ylabel("return of the training episode")
    top.axhline(7, color="0.6", linewidth=0.8)
    bottom.set_ylabel("greedy return, worst product")
    bottom.axhline(7, color="0.6", linewidth=0.8)
    bottom.set_xlabel("training episode")
    lines = top.get_legend_handles_labels()
    extra = eps_ax.get_legend_handles_labels()
    top.legend(lines[0] + extra[0], lines[1] + extra[1], loc="center right", fontsize=8)
    top.set_title(f"HRC/LetterAssembly-v0, {args.budget} budget: shaded = min-max over seeds")
    fig.tight_layout()
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
