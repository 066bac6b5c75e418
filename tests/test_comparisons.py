"""The study comparisons in each task's tables: the card's `[[comparisons]]`, paired by train seed."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

from hrc_bench.cards import CardError, load_card, parse_card
from hrc_bench.io import atomic_write_json
from hrc_bench.leaderboard.tables import compare_files, comparison_rows, format_comparison
from hrc_bench.results.schema import ResultsError, load_results

ROOT = Path(__file__).resolve().parent.parent
PUBLISHED = ROOT / "leaderboards" / "submissions"
LETTER = "HRC/LetterAssembly-v0"


def _files(*names: str):
    return [load_results(PUBLISHED / n) for n in names]


def test_every_card_comparison_names_two_of_its_reference_stems() -> None:
    for path in sorted((ROOT / "tasks").glob("*.toml")):
        card = load_card(tomllib.loads(path.read_text())["task"]["id"])
        assert card.comparisons, path.name
        for c in card.comparisons:
            assert c.a != c.b and c.question
            assert any(PUBLISHED.glob(f"{c.a}_*.json")) and any(PUBLISHED.glob(f"{c.b}_*.json")), (
                path.name,
                c,
            )


def test_a_comparison_row_is_what_hrc_bench_compare_gives() -> None:
    card = load_card(LETTER)
    a, b = "dqfd_letter_assembly_full.json", "dqn_letter_assembly_full.json"
    header, rows = comparison_rows(_files(a, b), card)
    assert header[4] == "a - b return [95% CI]"
    (row,) = rows
    report = compare_files(PUBLISHED / a, PUBLISHED / b)
    lo, hi = report["ci"]
    assert row[1] == "full" and row[4] == f"{report['mean']:+.2f} [{lo:+.2f}, {hi:+.2f}]"
    assert row[5] == f"{report['probability_of_improvement']:.2f}" and row[6] == "5"
    assert row[7] == ("yes, a" if lo > 0 else "yes, b" if hi < 0 else "no")


def test_the_same_method_on_both_sides_is_not_separated(tmp_path: Path) -> None:
    card = load_card(LETTER)
    source = PUBLISHED / "dqfd_letter_assembly_full.json"
    twin = atomic_write_json(tmp_path / "dqn_letter_assembly_full.json", json.loads(source.read_text()))
    _, rows = comparison_rows([load_results(source), load_results(twin)], card)
    assert rows[0][4:] == ["+0.00 [+0.00, +0.00]", "0.50", "5", "no"]


def test_other_seeds_are_said_in_the_row(tmp_path: Path) -> None:
    card = load_card(LETTER)
    source = PUBLISHED / "dqfd_letter_assembly_full.json"
    data = json.loads(source.read_text())
    data["records"] = [r for r in data["records"] if r["train_seed"] != 4]
    data["meta"]["train_seeds"] = [0, 1, 2, 3]
    fewer = atomic_write_json(tmp_path / "dqn_letter_assembly_full.json", data)
    _, rows = comparison_rows([load_results(source), load_results(fewer)], card)
    assert rows[0][4].startswith("not comparable: ") and "compare needs the same seeds" in rows[0][4]
    assert rows[0][5:] == ["-", "-", "-"]


def test_a_comparison_without_its_fields_is_refused() -> None:
    data = tomllib.loads((ROOT / "tasks" / "letter_assembly.toml").read_text())
    del data["comparisons"][0]["question"]
    with pytest.raises(CardError, match=r"\[\[comparisons\]\] #0"):
        parse_card(data, "letter_assembly.toml")


TELEOP_A = PUBLISHED / "tqc_her_teleop_assist_full.json"
TELEOP_B = PUBLISHED / "human_human_teleop_assist_full.json"


def test_a_trained_policy_against_an_untrained_reference_pairs_the_same_episodes() -> None:
    """TQC + HER's seeds against two operators (no train seed): the difference of the means, with
    a CI from seeds and episodes both resampled, the same episodes on both sides."""
    a, b = load_results(TELEOP_A), load_results(TELEOP_B)
    report = compare_files(TELEOP_A, TELEOP_B)
    assert report["reference"] and report["train_seeds"] == a.meta["train_seeds"]
    assert report["episodes"] == len(b.records) == len(a.records) // len(a.meta["train_seeds"])
    expected = np.mean([r["success"] for r in a.records]) - np.mean([r["success"] for r in b.records])
    assert report["mean"] == pytest.approx(expected, abs=1e-12)
    lo, hi = report["ci"]
    assert lo <= report["mean"] <= hi and lo < hi
    assert "against the untrained reference b on the same 120 episodes" in format_comparison(report)


def test_a_reference_against_itself_as_a_trained_seed_differs_by_nothing(tmp_path: Path) -> None:
    """One seed's records, written once as a trained policy and once as a reference: 0 [0, 0]."""
    data = json.loads(TELEOP_A.read_text())
    seed0 = [r for r in data["records"] if r["train_seed"] == 0]
    one = atomic_write_json(
        tmp_path / "a.json", {**data, "records": seed0, "meta": {**data["meta"], "train_seeds": [0]}}
    )
    ref = json.loads(TELEOP_B.read_text())
    ref["records"] = [{**r, "train_seed": None, "policy": "human_human"} for r in seed0]
    ref["records"] = [
        {**r, "control": "human_human", "env_kwargs": {"control": "human_human"}} for r in ref["records"]
    ]
    reference = atomic_write_json(tmp_path / "b.json", ref)
    report = compare_files(one, reference)
    assert report["mean"] == 0.0 and report["ci"] == [0.0, 0.0]


def test_a_reference_on_other_episodes_or_as_a_is_refused(tmp_path: Path) -> None:
    ref = json.loads(TELEOP_B.read_text())
    ref["records"] = ref["records"][:-1]
    fewer = atomic_write_json(tmp_path / "human_human_teleop_assist_full.json", ref)
    with pytest.raises(
        ResultsError, match=r"train seed 0's episodes .* are not .*; compare a trained policy"
    ):
        compare_files(TELEOP_A, fewer)
    with pytest.raises(
        ResultsError, match=r"records without a train seed; compare needs a trained policy as a"
    ):
        compare_files(TELEOP_B, TELEOP_A)
