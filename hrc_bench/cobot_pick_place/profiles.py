"""HRC/CobotPickPlace-v0's named gesture-supervisor profiles: :data:`NAMES`, what the task card may name, and :func:`get`, which resolves any
name of the documented forms (a one-line ``ValueError`` otherwise).
"""

from __future__ import annotations

import re
from typing import Any

from hrc_bench.humans.profiles import Patterns, parameters
from hrc_bench.humans.ranges import short_repr

GESTURE_SUPERVISORS: dict[str, dict[str, Any]] = {
    # Rare, clear gestures: about one intrusion per 40-step episode at most, well clear of the gripper.
    "calm": {},
    "steady": {"first_entry": (10, 40), "gap": (25, 50), "dwell": (3, 8), "misclassification": 0.02},
    "careful": {
        "first_entry": (8, 30),
        "gap": (20, 40),
        "dwell": (4, 10),
        "approach_steps": 4,
        "leave_steps": 3,
        "misclassification": 0.03,
        "clearance": (0.18, 0.28),
    },
    "distracted": {
        "first_entry": (5, 30),
        "gap": (15, 35),
        "dwell": (6, 14),
        "misclassification": 0.05,
        "clearance": (0.12, 0.22),
    },
    "hurried": {
        "first_entry": (3, 20),
        "gap": (10, 25),
        "dwell": (2, 4),
        "approach_steps": 2,
        "misclassification": 0.05,
        "latency": 2,
        "clearance": (0.10, 0.20),
    },
    # Frequent intrusions close to the gripper, noisy and slow recognition.
    "busy": {
        "first_entry": (2, 10),
        "gap": (6, 14),
        "dwell": (2, 6),
        "approach_steps": 2,
        "misclassification": 0.15,
        "latency": 2,
        "clearance": (0.08, 0.16),
    },
}
"""Named gesture-supervisor profiles, from calm (rare, clear gestures) to busy."""

GESTURE_NAMES: tuple[str, ...] = (
    *GESTURE_SUPERVISORS,
    "misread-0.05",
    "misread-0.1",
    "latency-2",
    "every-10",
)

_GESTURE_PATTERNS: Patterns = [
    # Each pattern varies one parameter of the calm person, with an explicit value.
    (re.compile(r"misread-(0(?:\.\d+)?)"), lambda m: {"misclassification": float(m[1])}),
    (re.compile(r"latency-(\d+)"), lambda m: {"latency": int(m[1])}),
    (
        re.compile(r"every-([1-9]\d*)"),
        lambda m: {"first_entry": (int(m[1]), int(m[1])), "gap": (int(m[1]), int(m[1]))},
    ),
    (re.compile(r"dwell-([1-9]\d*)"), lambda m: {"dwell": (int(m[1]), int(m[1]))}),
]


def get_gesture_profile(human: str | Any) -> Any:
    """Resolve a gesture-supervisor profile name (or pass a profile through).

    Names: the entries of :data:`GESTURE_SUPERVISORS`, or ``misread-P`` (the recogniser misreads
    the hand state with probability P), ``latency-K`` (K steps of recognition latency),
    ``every-K`` (the hand enters K steps after the start and K steps after each withdrawal),
    ``dwell-K`` (the palm stays K steps) applied to the calm person.
    """
    from hrc_bench.cobot_pick_place.human import GestureSupervisorProfile

    if isinstance(human, GestureSupervisorProfile):
        return human
    if not isinstance(human, str):
        raise TypeError(
            f"human must be a profile name or a GestureSupervisorProfile, got {type(human).__name__}"
        )
    if human in GESTURE_SUPERVISORS:
        return GestureSupervisorProfile(name=human, **GESTURE_SUPERVISORS[human])
    params = parameters(human, _GESTURE_PATTERNS)
    if params is not None:
        return GestureSupervisorProfile(name=human, **params)
    raise ValueError(
        f"unknown human profile {short_repr(human)} for the gesture supervisor; known profiles: {', '.join(GESTURE_NAMES)} "
        "(or misread-P, latency-K, every-K, dwell-K)"
    )


NAMES = GESTURE_NAMES
get = get_gesture_profile
