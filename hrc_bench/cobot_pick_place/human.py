"""The gesture supervisor of HRC/CobotPickPlace-v0: a person who pauses the cobot by hand gestures.

The study's person stands across the table from the robot. From time to time they reach into
the shared workspace (to check a part, to point, to work there) and show the robot an open
palm: *stop*. When they withdraw they show a fist: *resume*. A camera and a hand-state
recogniser (MediaPipe in the study) turn what the camera sees into the robot's stop signal.

The person (:class:`GestureSupervisor`), one intrusion at a time:

1. **away**: no hand in view for a number of steps drawn uniformly from ``first_entry``
   (before the first intrusion of an episode) or ``gap`` (between intrusions);
2. **entering**: the hand moves in a straight line from the person's side of the table to a
   hover point over ``approach_steps`` steps, showing an open palm from the first of them. The
   hover point is where the person sees the gripper when they start, moved toward the person
   by a distance drawn from ``clearance`` (and up to 5 cm sideways and 8 cm up): they keep
   their hand out of the gripper's way, as long as the gripper stays where it was;
3. **near**: the hand stays at the hover point showing the palm for ``dwell`` steps (drawn);
4. **leaving**: the hand withdraws over ``leave_steps`` steps showing a fist; if the robot is
   still stopped when it is out, the person keeps showing the fist at the table's edge until
   the robot resumes (they see it standing still).

The recogniser (:class:`GestureRecogniser`) reads the hand state of each camera frame: with
probability ``misclassification`` it reads the other state (palm as fist, fist as palm); a
frame with no hand reads as no hand (detecting a hand is reliable, its state less so). Its
reading of a frame arrives ``latency`` steps after the frame. The robot's controller latches
it: a palm stops the arm, a fist releases it, no hand changes nothing.

Positions are in the task's workspace frame (metres; origin on the table top below the
gripper's home position, x away from the robot toward the person, z up). All randomness
comes from the generator passed to :meth:`GestureSupervisor.reset`, which the env derives
from its reset seed on the human stream: the intrusion schedule and the recogniser's noise
each get their own child stream, so the recogniser misreads the same frames whatever the
robot does.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from hrc_bench.humans.ranges import expected, in_range, short_repr

GESTURES = ("none", "palm", "fist")
"""What the camera can see of the hand: no hand, an open palm (stop), a fist (resume)."""

NONE, PALM, FIST = GESTURES
STATES = ("away", "entering", "near", "leaving")

ENTRY_X = 0.45
"""Workspace x (m) of the person's side, where the hand enters and leaves (the table ends at 0.23)."""
ENTRY_RISE = 0.10
"""The hand enters and leaves this much higher (m) than its hover point."""
MAX_X = 0.30
"""The hover point is never further than this toward the person (m)."""
EPISODE_STEPS = 80
"""Steps of the longest CobotPickPlace episode (``pick_and_place``): no count of steps in a
profile is longer."""
MAX_CLEARANCE = 0.5
"""The farthest hover point from the gripper (m): beyond the table's edge."""


@dataclass(frozen=True)
class GestureSupervisorProfile:
    """Parameters of a gesture supervisor (see the module docstring for what each does)."""

    name: str = "calm"
    first_entry: tuple[int, int] = (5, 60)
    """Steps (inclusive range, drawn uniformly) before the hand first enters in an episode;
    integers, 0 <= min <= max <= 80 (``EPISODE_STEPS``)."""
    gap: tuple[int, int] = (40, 80)
    """Steps between the hand leaving and entering again; integers, 1 <= min <= max <= 80."""
    dwell: tuple[int, int] = (2, 5)
    """Steps the hand stays at its hover point showing the palm; integers, 1 <= min <= max <= 80."""
    approach_steps: int = 3
    """Steps the hand takes to reach its hover point (palm shown from the first); in [1, 80]."""
    leave_steps: int = 2
    """Steps the hand takes to withdraw (fist shown); in [1, 80]."""
    clearance: tuple[float, float] = (0.15, 0.25)
    """Distance (m) from the gripper toward the person of the hover point, drawn uniformly;
    0 < min <= max <= 0.5 (``MAX_CLEARANCE``)."""
    misclassification: float = 0.0
    """Probability that the recogniser reads a visible hand's state wrongly (palm <-> fist); in [0, 0.5)."""
    latency: int = 1
    """Steps between a camera frame and the recogniser's reading of it; an integer in [0, 80]."""

    def __post_init__(self) -> None:
        steps = EPISODE_STEPS

        def pair(r: Any, low: float, high: float, integer: bool = True) -> bool:
            return (
                isinstance(r, (tuple, list))
                and len(r) == 2
                and all(in_range(v, low, high, integer=integer) for v in r)
                and r[0] <= r[1]
            )

        def ints(low: int) -> str:
            return f"a (min, max) pair of integers, {low} <= min <= max <= {steps} (steps)"

        checks = (
            ("first_entry", pair(self.first_entry, 0, steps), ints(0)),
            ("gap", pair(self.gap, 1, steps), ints(1)),
            ("dwell", pair(self.dwell, 1, steps), ints(1)),
            ("approach_steps", in_range(self.approach_steps, 1, steps, integer=True), expected(1, steps, integer=True, unit="steps")),
            ("leave_steps", in_range(self.leave_steps, 1, steps, integer=True), expected(1, steps, integer=True, unit="steps")),
            (
                "clearance",
                pair(self.clearance, 0.0, MAX_CLEARANCE, integer=False) and self.clearance[0] > 0,
                f"a (min, max) pair of distances, 0 < min <= max <= {MAX_CLEARANCE:g} (m)",
            ),
            ("misclassification", in_range(self.misclassification, 0.0, 0.5, open_high=True), "a probability in [0, 0.5)"),
            ("latency", in_range(self.latency, 0, steps, integer=True), expected(0, steps, integer=True, unit="steps")),
        )  # fmt: skip
        for field_name, ok, wanted in checks:
            if not ok:
                raise ValueError(
                    f"gesture profile {short_repr(self.name)}: {field_name} must be {wanted}, "
                    f"got {short_repr(getattr(self, field_name))}"
                )


class GestureRecogniser:
    """Hand-state recognition with a misclassification rate and a latency (in steps)."""

    def __init__(self, misclassification: float = 0.0, latency: int = 0) -> None:
        self.misclassification = misclassification
        self.latency = latency
        self.rng = np.random.default_rng(0)
        self.reset(self.rng)

    def reset(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self._frames: list[str] = [NONE] * self.latency  # frames seen, not yet read (oldest first)

    def read(self, gesture: str) -> str:
        """See this step's frame; return the reading of the frame ``latency`` steps ago."""
        frames = self._frames
        if frames:
            frames.append(gesture)
            gesture = frames.pop(0)
        p = self.misclassification
        if p > 0.0:
            flip = self.rng.random() < p  # drawn every step: the same frames are misread whatever happens
            if flip and gesture != NONE:
                return FIST if gesture == PALM else PALM
        return gesture


class GestureSupervisor:
    """The person who pauses the robot with gestures; see the module docstring.

    The env calls :meth:`step` once per env step, before the robot acts, with the gripper's
    position and whether the robot's controller is holding the arm; it returns the hand's
    position (``None`` while it is away) and the gesture it shows. :meth:`recognised` is the
    recogniser's reading of the camera for this step.
    """

    def __init__(self, profile: GestureSupervisorProfile) -> None:
        self.profile = profile
        self.recogniser = GestureRecogniser(profile.misclassification, profile.latency)
        self.reset(np.random.default_rng(0))

    def reset(self, rng: np.random.Generator) -> None:
        schedule, recognition = rng.spawn(2)
        self.rng = schedule
        self.recogniser.reset(recognition)
        p = self.profile
        self.state = "away"
        self.countdown = int(schedule.integers(p.first_entry[0], p.first_entry[1] + 1))
        self.step_in_state = 0
        self.hand: tuple[float, float, float] | None = None
        self.gesture = NONE
        self.reading = NONE
        self.intrusions = 0
        self._entry = (ENTRY_X, 0.0, 0.0)
        self._hover = (ENTRY_X, 0.0, 0.0)

    def step(self, grip: tuple[float, float, float], robot_stopped: bool) -> tuple[Any, str]:
        """Advance the person one step; return (hand position or ``None``, gesture shown)."""
        state = self.state
        if state == "away":
            if self.countdown > 0:
                self.countdown -= 1
                self.reading = self.recogniser.read(NONE)
                return None, NONE
            self._enter(grip)
            state = "entering"
        p = self.profile
        self.step_in_state += 1
        if state == "entering":
            self.hand = _lerp(self._entry, self._hover, self.step_in_state / p.approach_steps)
            self.gesture = PALM
            if self.step_in_state >= p.approach_steps:
                self._switch("near", int(self.rng.integers(p.dwell[0], p.dwell[1] + 1)))
        elif state == "near":
            if self.step_in_state >= self.countdown:
                self._switch("leaving", 0)
                self.step_in_state = 1
                self.hand = _lerp(self._hover, self._entry, 1 / p.leave_steps)
                self.gesture = FIST
        else:  # leaving
            self.hand = _lerp(self._hover, self._entry, min(1.0, self.step_in_state / p.leave_steps))
            self.gesture = FIST
            if self.step_in_state > p.leave_steps and not robot_stopped:  # out, and the robot moves
                self._switch("away", int(self.rng.integers(p.gap[0], p.gap[1] + 1)) - 1)
                self.hand, self.gesture = None, NONE
        self.reading = self.recogniser.read(self.gesture)
        return self.hand, self.gesture

    def _enter(self, grip: tuple[float, float, float]) -> None:
        p, rng = self.profile, self.rng
        gap = float(rng.uniform(p.clearance[0], p.clearance[1]))
        side = float(rng.uniform(-0.05, 0.05))
        rise = float(rng.uniform(0.0, 0.08))
        hover = (min(MAX_X, grip[0] + gap), grip[1] + side, grip[2] + rise)
        self._hover = hover
        self._entry = (ENTRY_X, hover[1], hover[2] + ENTRY_RISE)
        self.state = "entering"
        self.step_in_state = 0
        self.intrusions += 1

    def _switch(self, state: str, countdown: int) -> None:
        self.state = state
        self.countdown = countdown
        self.step_in_state = 0

    def recognised(self) -> str:
        """The recogniser's reading for this step: ``"palm"``, ``"fist"`` or ``"none"``."""
        return self.reading


def _lerp(
    a: tuple[float, float, float], b: tuple[float, float, float], t: float
) -> tuple[float, float, float]:
    return (a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t, a[2] + (b[2] - a[2]) * t)
