"""HRC/WarehouseCollect-v0's training column in the leaderboard: runs per quality class of the study."""

from __future__ import annotations

from hrc_bench.leaderboard.tables import TrainingColumn
from hrc_bench.results.schema import Results

QUALITY = ("very good", "good", "bad", "very bad")
"""The study's quality classes of a run's best validation stage, best first."""


def quality_classes(results: Results) -> str:
    """Runs per quality class, from ``training.quality_classes``; "-" if absent."""
    values = (results.training or {}).get("quality_classes")
    if not isinstance(values, dict) or not values:
        return "-"
    return " / ".join(str(values.get(q, 0)) for q in QUALITY)


TRAINING_COLUMN = TrainingColumn(
    key="quality_classes",
    header="runs " + " / ".join(QUALITY),
    cell=quality_classes,
    note=" Runs by the study's quality class of their best validation stage: very good = all 7 boxes "
    "from every start and no behaviour problem, good = at least 6, bad = at least 3, very bad = fewer.",
)
