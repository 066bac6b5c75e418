"""StationAssist's sitting demonstration: D1's demonstrator goes on past D1, the card's size, storage, errors."""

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
    assert cfg.all_names == ("D1", "D2", "D3", "D4", sd.SITTING) and cfg.sitting_extends == "D1"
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
