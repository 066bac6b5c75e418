"""Named human profiles per human kind, and their train / held-out test split.

Names follow the simulated-teacher pattern: ``oracle`` is perfect; suffixes give explicit
rates (``mistake-0.1`` errs in 10% of responses, ``impatient-2`` fetches the part after two
rejections in a row, ``prefers-robotics-0.8`` chooses ROBOTICS 80% of the time,
``changes-word-2`` wants the rest of another product once 2 parts are assembled). Any name
of those forms is accepted; the named sets below are what task cards refer to. Each number
must be in its parameter's range, stated in the profile dataclass's docstring (a one-line
``ValueError`` says which range otherwise).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import Any

from hrc_bench.humans.oracle_acceptor import OracleAcceptorProfile
from hrc_bench.humans.ranges import short_repr

_Patterns = list[tuple[re.Pattern[str], Callable[[re.Match[str]], dict[str, Any]]]]


def _parameters(human: str, patterns: _Patterns) -> dict[str, Any] | None:
    """The parameters a profile name of one of the ``patterns`` sets, or ``None`` when none matches."""
    for pattern, params in patterns:
        match = pattern.fullmatch(human)
        if match:
            try:
                return params(match)
            except ValueError:  # an integer of thousands of digits: Python refuses to read it
                raise ValueError(f"human profile {short_repr(human)}: the number is too long") from None
    return None


KINDS = ("oracle_acceptor", "joystick_helper")

NAMED: dict[str, tuple[str, ...]] = {
    "oracle_acceptor": (
        "oracle",
        "mistake-0.05",
        "mistake-0.1",
        "mistake-0.2",
        "impatient-2",
        "impatient-3",
        "prefers-robotics",
        "prefers-infotech-0.8",
        "changes-word-2",
        "changes-word-4",
    ),
}

_PATTERNS: dict[str, _Patterns] = {
    "oracle_acceptor": [
        (re.compile(r"oracle"), lambda m: {}),
        (re.compile(r"mistake-(0(?:\.\d+)?|1(?:\.0+)?)"), lambda m: {"mistake_rate": float(m[1])}),
        (re.compile(r"impatient-([1-9]\d*)"), lambda m: {"impatience": int(m[1])}),
        (
            re.compile(r"prefers-([a-z]+)(?:-(0(?:\.\d+)?|1(?:\.0+)?))?"),
            lambda m: {"preferred_product": m[1].upper(), "preference": float(m[2] or 0.8)},
        ),
        (re.compile(r"changes-word-([1-9]\d*)"), lambda m: {"changes_word_at": int(m[1])}),
    ],
}

Profile = OracleAcceptorProfile


def profile_names(kind: str = "oracle_acceptor") -> tuple[str, ...]:
    """The named profiles of a human kind."""
    if kind not in NAMED:
        raise ValueError(f"unknown human kind {kind!r}; known kinds: {', '.join(KINDS)}")
    return NAMED[kind]


def get_profile(human: str | Profile, kind: str = "oracle_acceptor") -> Profile:
    """Resolve a profile name (or pass a profile through) for a human kind.

    Raises a one-line ``ValueError`` listing the known profiles when the name is unknown.
    """
    if isinstance(human, OracleAcceptorProfile):
        return human
    if not isinstance(human, str):
        raise TypeError(
            f"human must be a profile name or an OracleAcceptorProfile, got {type(human).__name__}"
        )
    params = _parameters(human, _PATTERNS[kind])
    if params is not None:
        return OracleAcceptorProfile(name=human, **params)
    raise ValueError(
        f"unknown human profile {short_repr(human)} for {kind}; known profiles: {', '.join(profile_names(kind))} "
        "(or mistake-P, impatient-K, prefers-WORD[-P], changes-word-K)"
    )


# -- joystick helpers (HRC/WarehouseCollect-v0) -----------------------------------------------

HELPERS: dict[str, dict[str, Any]] = {
    # The scripted ideal: sees a problem after 3 stalled steps, reacts at once, steady hands.
    "oracle": {"patience": 3},
    "attentive-expert": {"patience": 4, "stick_noise": 0.03, "skill": 0.95},
    "careful": {"patience": 6, "reaction_delay": 1, "stick_noise": 0.05, "lag": 0.05, "skill": 0.9},
    "casual": {
        "patience": 8,
        "reaction_delay": 2,
        "stick_noise": 0.1,
        "lag": 0.1,
        "release": "sight",
        "skill": 0.8,
    },
    "hesitant": {
        "patience": 10,
        "reaction_delay": 3,
        "stick_noise": 0.1,
        "lag": 0.2,
        "release": "sight",
        "skill": 0.7,
    },
    "distracted-novice": {
        "patience": 14,
        "reaction_delay": 4,
        "stick_noise": 0.25,
        "lag": 0.3,
        "release": "sight",
        "skill": 0.5,
    },
}
"""Named joystick-helper profiles, from an attentive expert to a distracted novice."""

HELPER_NAMES: tuple[str, ...] = (*HELPERS, "noisy-0.1", "noisy-0.3", "laggy-0.2", "slow-3", "patience-8")

_HELPER_PATTERNS: _Patterns = [
    # Each pattern varies one parameter of the oracle, with an explicit value.
    (re.compile(r"noisy-(\d+(?:\.\d+)?)"), lambda m: {"stick_noise": float(m[1])}),
    (re.compile(r"laggy-(0(?:\.\d+)?)"), lambda m: {"lag": float(m[1])}),
    (re.compile(r"slow-(\d+)"), lambda m: {"reaction_delay": int(m[1])}),
    (re.compile(r"patience-([1-9]\d*)"), lambda m: {"patience": int(m[1])}),
]


def get_helper_profile(human: str | Any) -> Any:
    """Resolve a joystick-helper profile name (or pass a profile through).

    Names: the entries of :data:`HELPERS`, or ``noisy-S`` (stick noise S), ``laggy-P`` (repeats
    its last command with probability P), ``slow-K`` (K steps of reaction delay),
    ``patience-K`` (K stalled steps before it takes over) applied to the oracle.
    """
    from hrc_bench.humans.joystick_helper import JoystickHelperProfile

    if isinstance(human, JoystickHelperProfile):
        return human
    if not isinstance(human, str):
        raise TypeError(
            f"human must be a profile name or a JoystickHelperProfile, got {type(human).__name__}"
        )
    if human in HELPERS:
        return JoystickHelperProfile(name=human, **HELPERS[human])
    params = _parameters(human, _HELPER_PATTERNS)
    if params is not None:
        return JoystickHelperProfile(name=human, **{**HELPERS["oracle"], **params})
    raise ValueError(
        f"unknown human profile {short_repr(human)} for the joystick helper; known profiles: {', '.join(HELPER_NAMES)} "
        "(or noisy-S, laggy-P, slow-K, patience-K)"
    )


NAMED["joystick_helper"] = HELPER_NAMES


# -- gesture supervisors (HRC/CobotPickPlace-v0) ----------------------------------------------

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

_GESTURE_PATTERNS: _Patterns = [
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
    from hrc_bench.humans.gesture_supervisor import GestureSupervisorProfile

    if isinstance(human, GestureSupervisorProfile):
        return human
    if not isinstance(human, str):
        raise TypeError(
            f"human must be a profile name or a GestureSupervisorProfile, got {type(human).__name__}"
        )
    if human in GESTURE_SUPERVISORS:
        return GestureSupervisorProfile(name=human, **GESTURE_SUPERVISORS[human])
    params = _parameters(human, _GESTURE_PATTERNS)
    if params is not None:
        return GestureSupervisorProfile(name=human, **params)
    raise ValueError(
        f"unknown human profile {short_repr(human)} for the gesture supervisor; known profiles: {', '.join(GESTURE_NAMES)} "
        "(or misread-P, latency-K, every-K, dwell-K)"
    )


NAMED["gesture_supervisor"] = GESTURE_NAMES


# -- teleop partners (HRC/TeleopAssist-v0) -----------------------------------------------------

TELEOP_PARTNERS: dict[str, dict[str, Any]] = {
    # Calibrated: see hrc_bench.humans.teleop_partner and tasks/teleop_assist.toml. From an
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

_TELEOP_PATTERNS: _Patterns = [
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
    from hrc_bench.humans.teleop_partner import TeleopPartnerProfile

    if isinstance(human, TeleopPartnerProfile):
        return human
    if not isinstance(human, str):
        raise TypeError(f"human must be a profile name or a TeleopPartnerProfile, got {type(human).__name__}")
    if human in TELEOP_PARTNERS:
        return TeleopPartnerProfile(name=human, **TELEOP_PARTNERS[human])
    params = _parameters(human, _TELEOP_PATTERNS)
    if params is not None:
        return TeleopPartnerProfile(name=human, **params)
    raise ValueError(
        f"unknown human profile {short_repr(human)} for the teleop partner; known profiles: {', '.join(TELEOP_NAMES)} "
        "(or latency-K, noisy-S, tremor-A, skill-S)"
    )


NAMED["teleop_partner"] = TELEOP_NAMES
