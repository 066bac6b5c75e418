"""HRC/TeleopAssist-v0's named teleop-partner profiles: :data:`NAMES`, what the task card may name, and :func:`get`, which resolves any
name of the documented forms (a one-line ``ValueError`` otherwise).
"""

from __future__ import annotations

import re
from typing import Any

from hrc_bench.humans.profiles import Patterns, parameters
from hrc_bench.humans.ranges import short_repr

TELEOP_PARTNERS: dict[str, dict[str, Any]] = {
    # Calibrated: see hrc_bench.teleop_assist.human and tasks/teleop_assist.toml. From an
    # expert (quick, accurate, sees the goal right after one look) to novices who misjudge depth.
    "expert": {
        "reaction_time": (0.3, 0.05),
        "peak_speed": 0.25,
        "overshoot": 0.02,
        "amplitude_sd": 0.04,
        "dwell": 0.2,
        "tolerance": 0.01,
        "perception_bias": (0.005, 0.003, 0.003),
        "skill": 0.95,
        "noise": 0.001,
        "tremor": 0.0005,
        "latency": 0,
    },
    "skilled": {
        "reaction_time": (0.4, 0.1),
        "peak_speed": 0.18,
        "overshoot": 0.05,
        "amplitude_sd": 0.06,
        "dwell": 0.3,
        "tolerance": 0.015,
        "perception_bias": (0.012, 0.006, 0.006),
        "skill": 0.8,
        "noise": 0.002,
        "tremor": 0.001,
        "latency": 1,
    },
    "intermediate": {},
    "novice": {
        "reaction_time": (0.9, 0.3),
        "peak_speed": 0.07,
        "overshoot": 0.2,
        "amplitude_sd": 0.2,
        "dwell": 0.9,
        "tolerance": 0.03,
        "perception_bias": (0.06, 0.03, 0.03),
        "skill": 0.2,
        "noise": 0.006,
        "tremor": 0.004,
        "latency": 2,
    },
    # The held-out novices (the card's test set): calibrated so that two of them in
    # control="human_human" reach about the study's 44% reach success in 13 s, successes
    # taking about 8 s (see tasks/teleop_assist.toml). They misjudge the ball's depth on the
    # screen by 10-20 cm (sd) and hardly learn from looking again (skill 0.02-0.06).
    "hesitant-novice": {
        "reaction_time": (1.4, 0.4),
        "peak_speed": 0.04,
        "overshoot": 0.05,
        "amplitude_sd": 0.15,
        "dwell": 1.4,
        "tolerance": 0.03,
        "perception_bias": (0.11, 0.05, 0.04),
        "skill": 0.05,
        "noise": 0.004,
        "tremor": 0.003,
        "latency": 2,
    },
    "shaky-novice": {
        "reaction_time": (0.9, 0.3),
        "peak_speed": 0.055,
        "overshoot": 0.15,
        "amplitude_sd": 0.2,
        "dwell": 1.0,
        "tolerance": 0.03,
        "perception_bias": (0.10, 0.05, 0.04),
        "skill": 0.06,
        "noise": 0.012,
        "tremor": 0.008,
        "latency": 2,
    },
    "hasty-novice": {
        "reaction_time": (0.6, 0.2),
        "peak_speed": 0.08,
        "overshoot": 0.35,
        "amplitude_sd": 0.3,
        "dwell": 0.8,
        "tolerance": 0.035,
        "perception_bias": (0.13, 0.06, 0.05),
        "skill": 0.04,
        "noise": 0.006,
        "tremor": 0.004,
        "latency": 3,
    },
    "lost-novice": {
        "reaction_time": (1.2, 0.4),
        "peak_speed": 0.05,
        "overshoot": 0.25,
        "amplitude_sd": 0.25,
        "dwell": 1.1,
        "tolerance": 0.03,
        "perception_bias": (0.20, 0.10, 0.07),
        "skill": 0.02,
        "noise": 0.008,
        "tremor": 0.005,
        "latency": 3,
    },
}
"""Named teleop-partner profiles, from an expert to novices (``intermediate`` is the profile's defaults)."""

TELEOP_NAMES: tuple[str, ...] = (*TELEOP_PARTNERS, "latency-3", "noisy-0.01", "tremor-0.005", "skill-0.2")

_TELEOP_PATTERNS: Patterns = [
    # Each pattern varies one parameter of the intermediate operator, with an explicit value.
    (re.compile(r"latency-(\d+)"), lambda m: {"latency": int(m[1])}),
    (re.compile(r"noisy-(\d+(?:\.\d+)?)"), lambda m: {"noise": float(m[1])}),
    (re.compile(r"tremor-(\d+(?:\.\d+)?)"), lambda m: {"tremor": float(m[1])}),
    (re.compile(r"skill-(0(?:\.\d+)?|1(?:\.0+)?)"), lambda m: {"skill": float(m[1])}),
]


def get_teleop_profile(human: str | Any) -> Any:
    """Resolve a teleop-partner profile name (or pass a profile through).

    Names: the entries of :data:`TELEOP_PARTNERS`, or ``latency-K`` (K steps of communication
    latency), ``noisy-S`` (command noise sd S m), ``tremor-A`` (tremor amplitude A m),
    ``skill-S`` (skill S in [0, 1]) applied to the intermediate operator.
    """
    from hrc_bench.teleop_assist.human import TeleopPartnerProfile

    if isinstance(human, TeleopPartnerProfile):
        return human
    if not isinstance(human, str):
        raise TypeError(f"human must be a profile name or a TeleopPartnerProfile, got {type(human).__name__}")
    if human in TELEOP_PARTNERS:
        return TeleopPartnerProfile(name=human, **TELEOP_PARTNERS[human])
    params = parameters(human, _TELEOP_PATTERNS)
    if params is not None:
        return TeleopPartnerProfile(name=human, **params)
    raise ValueError(
        f"unknown human profile {short_repr(human)} for the teleop partner; known profiles: {', '.join(TELEOP_NAMES)} "
        "(or latency-K, noisy-S, tremor-A, skill-S)"
    )


NAMES = TELEOP_NAMES
get = get_teleop_profile
