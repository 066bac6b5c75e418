"""HRC/LetterAssembly-v0's training column in the leaderboard: episodes to convergence."""

from __future__ import annotations

import numpy as np

from hrc_bench.leaderboard.tables import TrainingColumn
from hrc_bench.results.schema import Results, is_int


def convergence(results: Results) -> str:
    """Median episodes to convergence over seeds, and how many converged, from
    ``training.episodes_to_convergence`` (train seed -> episode or null); "-" if absent."""
    values = (results.training or {}).get("episodes_to_convergence")
    if not isinstance(values, dict) or not values:
        return "-"
    done = sorted(v for v in values.values() if is_int(v))
    if not done:
        return f"never (0/{len(values)})"
    return f"{float(np.median(done)):g} ({len(done)}/{len(values)})"


TRAINING_COLUMN = TrainingColumn(
    key="episodes_to_convergence",
    header="episodes to convergence (converged seeds)",
    cell=convergence,
    note=" Episodes to convergence: the first training episode after which the greedy policy scores "
    "{card.primary_max:g} on every product with the oracle, median over the seeds that converged.",
)
