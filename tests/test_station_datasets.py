"""StationAssist's sitting demonstrations: D1's demonstrator goes on past D1; the sitting split between two
people; the card's size, storage, errors."""

from __future__ import annotations

import numpy as np
import pytest

import hrc_bench  # noqa: F401
from hrc_bench.cards import load_card
from hrc_bench.station_assist import datasets as sd
from hrc_bench.training.datasets import DatasetMissingError

SMALL = "HRC/StationAssistSmall-v0"


def test_sitting_is_d1s_demonstrator_going_on_deterministically():
    """At 4 vehicles: the same twice, and its first 3 vehicles are D1, image for image and label for label."""
    cfg = sd.config(SMALL)
    assert cfg.all_names == ("D1", "D2", "D3", "D4", sd.SITTING, sd.SITTING2) and cfg.sitting_extends == "D1"
    first, again = sd.record(SMALL, sd.SITTING, rounds=4), sd.record(SMALL, sd.SITTING, rounds=4)
    d1 = sd.record(SMALL, "D1")
    for key in sd.Demonstration.ARRAYS:
        assert np.array_equal(getattr(first, key), getattr(again, key)), key
    assert first.meta == again.meta
    n = len(d1.times)
    for key in ("images", "times", "truth", "poses", "labels"):
        assert np.array_equal(getattr(first, key)[:n], getattr(d1, key)), key
    for key in ("move_times", "stop_times", "stop_poses"):
        assert np.array_equal(getattr(first, key)[: len(getattr(d1, key))], getattr(d1, key)), key
    m = first.meta
    assert (m["name"], m["demonstrator"], m["seed"], m["rounds"], m["extends"]) == (
        sd.SITTING,
        "steady",
        301,
        4,
        "D1",
    )
    assert m["station_offsets"][:3] == d1.meta["station_offsets"]
    assert len(set(map(tuple, m["station_offsets"]))) == 4  # the 4th vehicle has its own jitter
    assert sum(m["round_images"]) == len(first.times) > n == sum(m["round_images"][:3])
    assert m["completed"] and m["label_error"] < 0.02
    assert "extends" not in d1.meta and "duration_s" not in d1.meta  # D1..D4 as they were


def test_duration_is_images_over_the_sample_rate():
    times = np.arange(0.0, 10.0, 0.5)  # 20 images at 2 Hz: the next would be at 10 s
    demo = sd.Demonstration(
        images=np.zeros((20, 1, 1, 3), np.uint8),
        times=times,
        truth=np.zeros(20, np.int64),
        poses=np.zeros((20, 6)),
        move_times=np.zeros(0),
        stop_times=np.zeros(0),
        stop_poses=np.zeros((0, 6)),
        labels=np.zeros(20, np.int64),
        meta={"sample_hz": 2},
    )
    assert sd.duration_s(demo) == 10.0 == len(times) / 2


def test_cli_builds_the_sitting_at_the_cards_size(capsys):
    """`datasets build --tier sitting`: the card's 8 vehicles, 3,605 images in 1,802.5 s (7 take 1,574 s),
    the count of whole vehicles nearest 30 minutes; stored beside D1..D4 and verified."""
    from hrc_bench.cli import main

    rounds = load_card(SMALL).budget("sitting")["demonstration_rounds"]
    assert rounds == sd.config(SMALL).sitting_rounds == 8
    assert main(["datasets", "build", "--task", SMALL, "--tier", sd.SITTING]) == 0
    out = capsys.readouterr().out
    assert (
        "sitting: steady's 8 vehicles from D1's seeds on (the first 3 are D1's), 3605 images, 1802.5 s" in out
    )
    path = sd.dataset_path(SMALL, sd.SITTING)
    assert path.name == "sitting-v2.npz" and path.parent == sd.dataset_path(SMALL, "D1").parent
    demo = sd.load(SMALL, sd.SITTING)
    assert len(demo.times) == 3605 and sd.duration_s(demo) == demo.meta["duration_s"] == 1802.5
    spans = np.cumsum(demo.meta["round_images"]) / demo.meta["sample_hz"]  # seconds after each vehicle
    assert spans[6] == 1574.0
    assert int(np.argmin(np.abs(spans - 30 * 60))) + 1 == rounds
    assert main(["datasets", "verify", "--task", SMALL, "--tier", sd.SITTING]) == 0
    assert "sitting: 3605 images, identical to a fresh recording" in capsys.readouterr().out


def test_missing_sitting_names_its_build_command():
    with pytest.raises(DatasetMissingError) as error:
        sd.load(SMALL, sd.SITTING)
    message = str(error.value)
    assert (
        "build it with `hrc-bench datasets build --task HRC/StationAssistSmall-v0 --tier sitting`" in message
    )
    assert "\n" not in message


def test_a_sitting_of_other_than_the_cards_vehicles_is_refused():
    """A recording left from before the card's demonstration_rounds changed: rebuild, in one line."""
    sd.save(sd.record(SMALL, sd.SITTING, rounds=1), sd.dataset_path(SMALL, sd.SITTING))
    with pytest.raises(
        ValueError, match=r"has 1 vehicles, the task card's sitting budget 8; rebuild"
    ) as error:
        sd.load(SMALL, sd.SITTING)
    assert "--tier sitting --overwrite`" in str(error.value) and "\n" not in str(error.value)


@pytest.mark.parametrize("rounds", [0, sd.MAX_ROUNDS + 1])
def test_bad_rounds_clear_error(rounds):
    with pytest.raises(ValueError, match=rf"a demonstration is 1 to 100 vehicles, got rounds={rounds}"):
        sd.record(SMALL, sd.SITTING, rounds=rounds)


def test_sitting2_is_the_sittings_first_half_then_the_second_persons():
    """At 4 vehicles: steady's first 2 (the sitting's, image for image), then 2 by `bumpers-first` from
    seed 305's rounds, whose first move goes to their first sub-assembly's station (the front bumper's, 3);
    the same twice."""
    cfg = sd.config(SMALL)
    assert cfg.sitting2 == ("bumpers-first", 305) and cfg.sitting_names == (sd.SITTING, sd.SITTING2)
    pair, again = sd.record(SMALL, sd.SITTING2, rounds=4), sd.record(SMALL, sd.SITTING2, rounds=4)
    for key in sd.Demonstration.ARRAYS:
        assert np.array_equal(getattr(pair, key), getattr(again, key)), key
    sitting = sd.record(SMALL, sd.SITTING, rounds=2)
    n = len(sitting.times)
    assert sum(pair.meta["round_images"][:2]) == n < len(pair.times)
    for key in ("images", "times", "truth", "poses"):
        assert np.array_equal(getattr(pair, key)[:n], getattr(sitting, key)), key
    m = pair.meta
    assert m["demonstrators"] == ["steady", "steady", "bumpers-first", "bumpers-first"]
    assert m["seeds"] == [30100, 30101, 30500, 30501] and m["demonstrator"] == "steady and bumpers-first"
    assert m["station_offsets"][:2] == sitting.meta["station_offsets"]
    assert len(set(map(tuple, m["station_offsets"]))) == 4 and m["completed"] and m["label_error"] < 0.02
    first_move = pair.truth[n:][pair.truth[n:] != 0][0]
    assert (
        first_move == 3 and sitting.truth[sitting.truth != 0][0] == 1
    )  # the bumper first; steady's left wheels


def test_cli_builds_sitting2_within_the_sittings_limit(capsys):
    """`datasets build --tier sitting2`: 8 vehicles, 3,552 images in 1,776 s, the card's human minutes for
    it and within the tier's limit; verified."""
    from hrc_bench.cli import main

    assert main(["datasets", "build", "--task", SMALL, "--tier", sd.SITTING2]) == 0
    out = capsys.readouterr().out
    assert (
        "sitting2: steady's first 4 vehicles of the sitting, then bumpers-first's 4 from their own seeds"
        in out
    )
    demo = sd.load(SMALL, sd.SITTING2)
    assert len(demo.times) == 3552 and sd.duration_s(demo) == demo.meta["duration_s"] == 1776.0
    card = load_card(SMALL)
    minutes = card.human_minutes_for("sitting", "cnn-sitting2")
    assert minutes == round(demo.meta["duration_s"] / 60, 2) <= card.human_minutes_for("sitting", "limit")
    assert main(["datasets", "verify", "--task", SMALL, "--tier", sd.SITTING2]) == 0
    assert "sitting2: 3552 images, identical to a fresh recording" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("value", "match"),
    [
        ({"demonstrator": "nobody", "seed": 305}, "nobody"),
        ({"demonstrator": "quick", "seed": 301}, "seed must be a positive integer none of"),
        ({"demonstrator": "quick", "seed": True}, "seed must be a positive integer none of"),
        ({"demonstrator": "quick"}, r"sitting2 must be \{ demonstrator = NAME, seed = N \}"),
        ("quick", r"sitting2 must be \{ demonstrator = NAME, seed = N \}"),
    ],
)
def test_bad_sitting2_one_line_error(value, match):
    with pytest.raises(ValueError, match=match) as error:
        sd._sitting2(value, "card.toml", 8, (301, 302, 303, 304))
    assert "\n" not in str(error.value)
