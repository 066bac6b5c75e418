"""The gesture supervisor: its schedule, its recogniser's statistics, its profiles."""

from __future__ import annotations

import numpy as np
import pytest

from hrc_bench.cards import load_card
from hrc_bench.cobot_pick_place.human import (
    FIST,
    NONE,
    PALM,
    GestureRecogniser,
    GestureSupervisor,
    GestureSupervisorProfile,
)
from hrc_bench.cobot_pick_place.profiles import GESTURE_NAMES, GESTURE_SUPERVISORS, get_gesture_profile
from hrc_bench.humans.profiles import profile_names

GRIP = (0.0, 0.0, 0.15)


@pytest.mark.parametrize("rate", [0.05, 0.1, 0.2])
def test_misclassification_rate_matches_the_profile(rate):
    recogniser = GestureRecogniser(misclassification=rate)
    recogniser.reset(np.random.default_rng(0))
    n = 40_000
    readings = [recogniser.read(PALM if i % 2 else FIST) for i in range(n)]
    wrong = sum(r != (PALM if i % 2 else FIST) for i, r in enumerate(readings))
    assert abs(wrong / n - rate) < 4 * np.sqrt(rate * (1 - rate) / n)  # within 4 standard errors
    assert set(readings) == {PALM, FIST}  # a misread hand state is the other state
    assert all(recogniser.read(NONE) == NONE for _ in range(1000))  # no hand is never a hand


@pytest.mark.parametrize("latency", [0, 1, 2, 5])
def test_latency_is_exactly_k_steps(latency):
    recogniser = GestureRecogniser(latency=latency)
    recogniser.reset(np.random.default_rng(0))
    frames = [NONE, PALM, PALM, FIST, NONE, PALM, NONE, FIST, FIST, NONE, NONE, NONE, NONE, NONE]
    readings = [recogniser.read(f) for f in frames]
    assert readings == ([NONE] * latency + frames)[: len(frames)]


def test_schedule_of_one_intrusion():
    profile = GestureSupervisorProfile(
        name="t", first_entry=(3, 3), gap=(5, 5), dwell=(4, 4), approach_steps=2, leave_steps=2
    )
    person = GestureSupervisor(profile)
    person.reset(np.random.default_rng(0))
    shown, hands = [], []
    for _ in range(20):
        hand, gesture = person.step(GRIP, robot_stopped=False)
        shown.append(gesture)
        hands.append(hand)
    # 3 steps away; the palm while entering (2) and near (4, the arrival included); the fist
    # while leaving (2); then 5 steps away, and the next intrusion.
    expected = [NONE] * 3 + [PALM] * 5 + [FIST] * 2 + [NONE] * 5 + [PALM] * 5
    assert shown == expected
    assert person.intrusions == 2
    hover = hands[4]
    assert (
        profile.clearance[0] <= hover[0] - GRIP[0] <= profile.clearance[1]
    )  # toward the person, clear of the gripper
    assert all(hands[i] is None for i in range(3)) and hands[4] == hands[7]


def test_the_person_keeps_showing_the_fist_until_the_robot_resumes():
    profile = GestureSupervisorProfile(
        name="t", first_entry=(0, 0), dwell=(1, 1), approach_steps=1, leave_steps=1
    )
    person = GestureSupervisor(profile)
    person.reset(np.random.default_rng(0))
    gestures = [person.step(GRIP, robot_stopped=True)[1] for _ in range(8)]
    assert gestures == [PALM, FIST] + [FIST] * 6  # the robot never resumed: the fist stays up
    assert person.step(GRIP, robot_stopped=False) == (None, NONE)


def test_same_generator_same_person():
    def run(seed):
        person = GestureSupervisor(get_gesture_profile("busy"))
        person.reset(np.random.default_rng(seed))
        return [(person.step(GRIP, False), person.recognised()) for _ in range(200)]

    assert run(1) == run(1) and run(1) != run(2)


def test_recogniser_noise_does_not_depend_on_the_robot():
    """Common random numbers: whatever the robot does, the recogniser misreads the same frames."""
    flips = []
    for stopped in (False, True):  # a robot that resumes at once, and one that never does
        noisy = GestureSupervisorProfile(
            name="t", first_entry=(2, 2), gap=(3, 9), misclassification=0.2, latency=0
        )
        person = GestureSupervisor(noisy)
        person.reset(np.random.default_rng(5))
        seen = {}
        for t in range(300):
            _, gesture = person.step(GRIP, robot_stopped=stopped)
            if gesture != NONE:
                seen[t] = person.recognised() != gesture
        flips.append(seen)
    both = set(flips[0]) & set(flips[1])
    assert len(both) > 10 and all(flips[0][t] == flips[1][t] for t in both)


def test_named_profiles_resolve_and_cover_the_card():
    for name in GESTURE_NAMES:
        assert get_gesture_profile(name).name == name
    assert profile_names("gesture_supervisor") == GESTURE_NAMES
    card = load_card("HRC/CobotPickPlace-v0")
    for name in (*card.train_humans, *card.test_humans, card.demonstrator):
        get_gesture_profile(name)
    assert card.human_kind == "gesture_supervisor"
    calm, busy = get_gesture_profile("calm"), get_gesture_profile("busy")
    assert calm.misclassification < busy.misclassification and calm.gap[0] > busy.gap[1]
    assert set(GESTURE_SUPERVISORS) >= {"calm", "busy"}


@pytest.mark.parametrize(
    ("name", "field", "value"),
    [
        ("misread-0.1", "misclassification", 0.1),
        ("latency-3", "latency", 3),
        ("every-7", "gap", (7, 7)),
        ("dwell-9", "dwell", (9, 9)),
    ],
)
def test_parameterised_profiles(name, field, value):
    profile = get_gesture_profile(name)
    assert getattr(profile, field) == value
    base = get_gesture_profile("calm")
    assert profile.approach_steps == base.approach_steps


def test_profile_errors_are_one_line():
    with pytest.raises(
        ValueError, match=r"unknown human profile 'grumpy' for the gesture supervisor; known profiles: calm"
    ) as e:
        get_gesture_profile("grumpy")
    assert "\n" not in str(e.value)
    with pytest.raises(TypeError, match="GestureSupervisorProfile"):
        get_gesture_profile(3)
    with pytest.raises(ValueError, match=r"misclassification must be a probability in \[0, 0.5\), got 0.7"):
        GestureSupervisorProfile(name="x", misclassification=0.7)
    with pytest.raises(ValueError, match=r"'x': dwell must be a \(min, max\) pair"):
        GestureSupervisorProfile(name="x", dwell=(5, 2))
    with pytest.raises(ValueError, match=r"latency must be an integer in \[0, 80\] \(steps\)"):
        GestureSupervisorProfile(name="x", latency=-1)
