"""The study comparisons in each task's tables: the card's `[[comparisons]]`, paired by train seed."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import pytest

from hrc_bench.cards import CardError, load_card, parse_card
from hrc_bench.io import atomic_write_json
from hrc_bench.leaderboard import compare_files, comparison_rows, load_results

ROOT = Path(__file__).resolve().parent.parent
PUBLISHED = ROOT / "leaderboards" / "submissions"
COBOT = "HRC/CobotPickPlace-v0"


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
    card = load_card(COBOT)
    a, b = "cql_sac_mixed_cobot_pick_place_full.json", "sac_mixed_cobot_pick_place_full.json"
    header, rows = comparison_rows(_files(a, b), card)
    assert header[4] == "a - b success [95% CI]"
    (row,) = rows  # the second comparison (CQL-SAC minus BC) needs BC's file
    report = compare_files(PUBLISHED / a, PUBLISHED / b)
    lo, hi = report["ci"]
    assert row[1] == "full" and row[4] == f"{report['mean']:+.2f} [{lo:+.2f}, {hi:+.2f}]"
    assert row[5] == f"{report['probability_of_improvement']:.2f}" and row[6] == "5"
    assert row[7] == ("yes, a" if lo > 0 else "yes, b" if hi < 0 else "no")


def test_the_same_method_on_both_sides_is_not_separated(tmp_path: Path) -> None:
    card = load_card(COBOT)
    source = PUBLISHED / "cql_sac_mixed_cobot_pick_place_full.json"
    twin = atomic_write_json(
        tmp_path / "sac_mixed_cobot_pick_place_full.json", json.loads(source.read_text())
    )
    _, rows = comparison_rows([load_results(source), load_results(twin)], card)
    assert rows[0][4:] == ["+0.00 [+0.00, +0.00]", "0.50", "5", "no"]


def test_other_seeds_are_said_in_the_row(tmp_path: Path) -> None:
    card = load_card(COBOT)
    source = PUBLISHED / "cql_sac_mixed_cobot_pick_place_full.json"
    data = json.loads(source.read_text())
    data["records"] = [r for r in data["records"] if r["train_seed"] != 4]
    data["meta"]["train_seeds"] = [0, 1, 2, 3]
    fewer = atomic_write_json(tmp_path / "sac_mixed_cobot_pick_place_full.json", data)
    _, rows = comparison_rows([load_results(source), load_results(fewer)], card)
    assert rows[0][4].startswith("not comparable: ") and "compare needs the same seeds" in rows[0][4]
    assert rows[0][5:] == ["-", "-", "-"]


def test_a_comparison_without_its_fields_is_refused() -> None:
    data = tomllib.loads((ROOT / "tasks" / "letter_assembly.toml").read_text())
    del data["comparisons"][0]["question"]
    with pytest.raises(CardError, match=r"\[\[comparisons\]\] #0"):
        parse_card(data, "letter_assembly.toml")
