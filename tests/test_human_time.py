"""The cost of a run in a person's time: the cards' `[protocol.human_minutes]`, the files' `training.human_minutes`.

A tier is defined by the person's time it allows: the cards derive each reference method's minutes
from the study's pace, the drivers write them, `validate` refuses a file that claims more than its
tier allows, and the tables show them beside the compute time.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from hrc_bench.cards import BUDGET_TIERS, CardError, load_card, parse_card
from hrc_bench.cli import main
from hrc_bench.evaluation.protocol import results_file
from hrc_bench.io import atomic_write_json
from hrc_bench.leaderboard.tables import cost_columns
from hrc_bench.results.schema import ResultsError, load_results
from hrc_bench.results.submissions import validate

ROOT = Path(__file__).resolve().parent.parent
PUBLISHED = ROOT / "leaderboards" / "submissions"
DQN_SITTING = PUBLISHED / "dqn_letter_assembly_sitting.json"
RANDOM = PUBLISHED / "random_letter_assembly.json"


def test_letter_assembly_minutes_follow_the_cards_pace() -> None:
    """30 s a demonstration, an episode at its 50 offers of 10 s; DQN has no teaching."""
    card = load_card("HRC/LetterAssembly-v0")
    for tier in BUDGET_TIERS:
        b = card.budget(tier)
        episodes_s = b["episodes"] * 50 * 10
        assert card.human_minutes_for(tier, "dqfd") == round((b["demonstrations"] * 30 + episodes_s) / 60, 2)
        assert card.human_minutes_for(tier, "dqn") == round(episodes_s / 60, 2)


def test_warehouse_collect_minutes_are_the_helped_stages_at_400_ms() -> None:
    card = load_card("HRC/WarehouseCollect-v0")
    for tier in BUDGET_TIERS:
        b = card.budget(tier)
        assert card.human_minutes_for(tier, "td3_help") == round(
            b["help_stages"] * b["stage_steps"] * 0.4 / 60, 2
        )
        assert card.human_minutes_for(tier, "td3") == card.human_minutes_for(tier, "td3_no_help") == 0


@pytest.mark.parametrize("task", ["HRC/LetterAssembly-v0", "HRC/WarehouseCollect-v0", "HRC/CobotPickPlace-v0",
                                  "HRC/StationAssist-v0", "HRC/TeleopAssist-v0"])  # fmt: skip
def test_every_reference_method_fits_its_sitting(task: str) -> None:
    """The sitting allows about 30 minutes, and every reference method's sitting training fits in it."""
    card = load_card(task)
    limit = card.human_minutes_limit("sitting")
    assert limit is not None and 30 <= limit < 31
    minutes = {k: v for k, v in card.human_minutes["sitting"].items() if k != "limit"}
    assert minutes and all(0 <= v <= limit for v in minutes.values())
    assert set(card.human_minutes) == set(BUDGET_TIERS)


def test_a_card_with_bad_minutes_is_refused() -> None:
    data = _card_data("letter_assembly")
    data["protocol"]["human_minutes"]["sitting"]["dqn"] = -1
    with pytest.raises(CardError, match=r"human_minutes\]\.sitting: values must be non-negative minutes"):
        parse_card(data, "letter_assembly.toml")
    data = _card_data("letter_assembly")
    data["protocol"]["human_minutes"]["weekend"] = {"dqn": 1}
    with pytest.raises(CardError, match="'weekend' is not a budget of the card"):
        parse_card(data, "letter_assembly.toml")


def _card_data(name: str) -> dict[str, Any]:
    import tomllib

    return tomllib.loads((ROOT / "tasks" / f"{name}.toml").read_text())


def _with(tmp_path: Path, source: Path, **training: Any) -> Path:
    data = json.loads(source.read_text())
    data.setdefault("training", {}).update(training)
    return atomic_write_json(tmp_path / source.name, data)


@pytest.mark.parametrize("claim", [30.5, 600])
def test_a_sitting_file_claiming_more_than_the_sitting_is_refused(tmp_path: Path, claim: float) -> None:
    path = _with(tmp_path, DQN_SITTING, human_minutes=claim)
    with pytest.raises(ResultsError) as e:
        validate(path, require_actions=False)
    message = str(e.value)
    assert "\n" not in message and path.name in message
    assert f"training.human_minutes is {claim:g}" in message and "allows at most 30 minutes" in message


@pytest.mark.parametrize("claim", [-1, "25", None, True])
def test_human_minutes_must_be_minutes(tmp_path: Path, claim: Any) -> None:
    path = _with(tmp_path, DQN_SITTING, human_minutes=claim)
    with pytest.raises(
        ResultsError, match=r"training\.human_minutes must be a non-negative number of minutes"
    ):
        validate(path, require_actions=False)


@pytest.mark.parametrize("claim", [0, 25, 30])
def test_a_claim_within_the_tier_validates(tmp_path: Path, claim: float) -> None:
    validate(_with(tmp_path, DQN_SITTING, human_minutes=claim), require_actions=False)


def test_the_tables_show_human_and_compute_minutes(tmp_path: Path) -> None:
    with_minutes = load_results(_with(tmp_path / "a", DQN_SITTING, human_minutes=25.0))
    data = json.loads(DQN_SITTING.read_text())
    data["training"].pop("human_minutes", None)
    without = load_results(atomic_write_json(tmp_path / "b" / "dqn_without.json", data))
    untrained = load_results(RANDOM)
    (human_title, human), (compute_title, compute) = cost_columns([with_minutes, without, untrained])
    assert (human_title, compute_title) == ("human time (min)", "compute (min)")
    assert human == {DQN_SITTING.name: "25.0", "dqn_without.json": "not recorded", RANDOM.name: "-"}
    assert compute[DQN_SITTING.name] == f"{with_minutes.meta['wall_time_s'] / 60:.1f}"
    assert compute[RANDOM.name] == "-"


def test_results_file_records_rounded_minutes() -> None:
    kwargs: dict[str, Any] = {
        "method": "m",
        "task": "HRC/LetterAssembly-v0",
        "budget": "sitting",
        "train_seeds": [0],
    }
    assert results_file([], human_minutes=26.666666, **kwargs)["training"]["human_minutes"] == 26.67
    assert "human_minutes" not in results_file([], **kwargs)["training"]


def test_the_published_trained_files_record_their_minutes() -> None:
    """Every published trained file records the card's minutes for its method and tier."""
    for path in sorted(PUBLISHED.glob("*.json")):
        results = load_results(path)
        if all(r["train_seed"] is None for r in results.records):
            continue
        policy = results.records[0]["policy"]
        expected = load_card(results.task).human_minutes_for(results.meta["budget"], policy)
        assert (results.training or {}).get("human_minutes") == expected, path.name


def test_record_human_time_adds_the_cards_minutes_once(tmp_path: Path) -> None:
    data = json.loads(DQN_SITTING.read_text())
    data["training"].pop("human_minutes", None)
    data["training"].pop("human_minutes_recorded", None)
    path = atomic_write_json(tmp_path / DQN_SITTING.name, data)
    shutil.copy(RANDOM, tmp_path / RANDOM.name)
    script = [sys.executable, str(ROOT / "baselines" / "record_human_time.py")]
    files = [str(path), str(tmp_path / RANDOM.name)]
    check = subprocess.run([*script, *files, "--check"], capture_output=True, text=True, cwd=ROOT)
    assert check.returncode == 1 and "would record 25 human minutes" in check.stdout
    assert json.loads(path.read_text()) == data  # --check writes nothing
    done = subprocess.run([*script, *files], capture_output=True, text=True, cwd=ROOT, check=True)
    assert (
        "recorded 25 human minutes" in done.stdout
        and "left alone (untrained reference policy)" in done.stdout
    )
    written = json.loads(path.read_text())
    assert written["training"]["human_minutes"] == 25.0
    assert written["records"] == data["records"] and written["meta"] == data["meta"]
    again = subprocess.run([*script, *files, "--check"], capture_output=True, text=True, cwd=ROOT)
    assert again.returncode == 0 and "already records 25 human minutes" in again.stdout


@pytest.mark.parametrize("claim", ["45", "-1", "nan"])
def test_evaluate_refuses_minutes_outside_the_tier(claim: str, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["evaluate", "--task", "HRC/LetterAssembly-v0", "--policy", "builtin:random", "--train-seed", "0",
            "--budget", "sitting", f"--human-minutes={claim}"]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert (
        err
        == f"hrc-bench evaluate: error: --human-minutes {float(claim):g}: expected minutes from 0 to 30 at "
        "budget 'sitting' (the card's limit)"
    )
