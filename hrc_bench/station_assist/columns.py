"""HRC/StationAssist-v0's training column in the leaderboard: the study's accuracy table."""

from __future__ import annotations

from hrc_bench.leaderboard.tables import TrainingColumn
from hrc_bench.results.schema import Results, is_number


def accuracy_table(results: Results) -> str:
    """Test (validation) accuracy in %, from ``training.accuracy_table``; "-" if absent or not numbers."""
    table = (results.training or {}).get("accuracy_table")
    if not isinstance(table, dict) or not all(
        is_number(table.get(k)) for k in ("test_pct", "validation_pct")
    ):
        return "-"
    return f"{table['test_pct']:.2f} ({table['validation_pct']:.2f})"


TRAINING_COLUMN = TrainingColumn(
    key="accuracy_table",
    header="test % (validation %)",
    cell=accuracy_table,
    note=" Test % (validation %): the classifier's accuracy on the held-out test (validation) "
    "demonstration against Algorithm 1's labels, mean over the train seeds (the study's Table II).",
)
