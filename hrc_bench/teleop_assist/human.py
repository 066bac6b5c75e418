"""The scripted teleop partner of HRC/TeleopAssist-v0: a (novice) operator at a master device.

The TQC study's operators move a master device whose position is the robot's Cartesian
command ``x_m1``; they watch the robot on a screen. The model (:class:`TeleopPartner`) moves
its hand in *submovements*, the way people make aimed movements:

1. **reaction**: at the start of an episode the hand rests for a reaction time drawn from
   ``reaction_time`` (mean, sd; s);
2. **submovement**: the partner looks at the robot, sees the error from the gripper to where
   it believes the goal is, and moves the hand by that error times an amplitude gain drawn
   from N(1 + ``overshoot``, ``amplitude_sd``) (gains above 1 overshoot) along a minimum-jerk
   profile ``10 s^3 - 15 s^4 + 6 s^5`` whose peak speed is ``peak_speed`` (m/s): a
   movement of ``D`` m lasts ``1.875 D / peak_speed`` s (at least two steps);
3. **dwell**: it rests for ``dwell`` s (looking, re-planning), then makes a *corrective*
   submovement if the error it sees is above ``tolerance`` (m), else holds the hand there
   and keeps watching.

Where the partner believes the goal is carries a perception bias drawn per episode, N(0,
``perception_bias``) per axis (m; x is depth on the screen, the hardest to judge). Each
corrective look removes the share ``skill`` of what is left of it: an expert (skill near 1)
sees the goal right after the first look, a novice keeps misjudging it. On the hand's path
the command carries Gaussian noise of std ``noise`` (m, per axis, independent each step) and
a tremor of amplitude ``tremor`` (m) at ``tremor_hz`` (random phase per axis), and reaches
the robot's side after a communication latency of exactly ``latency`` steps (the first
commands repeat the start position). Commands stay in the 30 x 30 x 20 cm workspace.

Pick-and-place runs the same submovements through sub-goals: above the cube (5 cm), down to
it with the gripper open, close the gripper for ``grasp_time`` s, then carry to the target
with it closed. When the partner sees the cube not come up with a lifted gripper, it opens
and starts again from above the cube. Two things seen side by side are judged against each
other: while the gripper goes to the cube, and while the held cube goes to the target cube,
the misjudgement of where the sub-goal is shrinks with the square of their distance, in full
from ``CLOSE_RANGE`` (17 cm) on. (Reaching a ball in free space has no such cue.)

**Calibration.** The held-out novices (``hesitant-novice``, ``shaky-novice``, ``hasty-novice``,
``lost-novice``; :data:`hrc_bench.teleop_assist.profiles.TELEOP_PARTNERS`) are tuned, mainly
through their depth misjudgement, skill, peak speed and dwell, until two partners of one profile
in ``control="human_human"`` land near the study's human-human numbers; ``CLOSE_RANGE`` is the
one parameter set for pick-and-place. The measurements are in
``tests/test_teleop_partner.py``'s calibration tests.

All randomness comes from the generator passed to :meth:`TeleopPartner.reset` (the env
derives it from the reset seed on the human stream): the noise and tremor on one child
stream (drawn ahead, so they are the same whatever the robot does), the reaction time, the
perception bias and the submovement gains on the other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from hrc_bench.humans.ranges import expected, in_range, short_repr

Vec3 = tuple[float, float, float]

DT = 0.1
"""Seconds per step (the env's 10 Hz control)."""
WORKSPACE = ((-0.15, 0.15), (-0.15, 0.15), (0.0, 0.20))
"""The workspace box (m, task frame: origin on the table at the workspace's centre, z up)."""
HOVER = 0.05
"""Pick-and-place: height (m) above the cube of the approach sub-goal."""
CLOSE_RANGE = 0.17
"""Pick-and-place: two things seen side by side closer than this (m), the gripper and the cube or
the held cube and the target, are judged against each other: the misjudgement of where the
sub-goal is is scaled by ``(distance / CLOSE_RANGE) ** 2``."""
EPISODE_TIME = 30.0
"""Seconds of the longest TeleopAssist episode (pick-and-place): no delay in a profile is longer."""
EPISODE_STEPS = round(EPISODE_TIME / DT)
"""Steps of the longest episode (300): the longest latency."""
WORKSPACE_SIZE = 0.30
"""The workspace's largest extent (m): the most that noise, tremor, misjudgement and tolerance
can be (larger ones would only pin the commands to its walls)."""
MAX_PEAK_SPEED = 3.0
"""Metres per second: faster than a hand moves."""
MAX_TREMOR_HZ = 5.0
"""The 10 Hz control's Nyquist frequency: a faster tremor is seen as a slower one."""
NOISE_BLOCK = 320
"""Steps of noise drawn at a time (ahead of need)."""

_TWO_PI = 2.0 * math.pi
_sin = math.sin
_sqrt = math.sqrt


@dataclass(frozen=True)
class TeleopPartnerProfile:
    """Parameters of a teleop partner (see the module docstring for what each does)."""

    name: str = "intermediate"
    reaction_time: tuple[float, float] = (0.6, 0.15)
    """Mean and sd (s) of the rest before the first movement; each in [0, 30] (``EPISODE_TIME``)."""
    peak_speed: float = 0.12
    """Peak speed (m/s) of a submovement's minimum-jerk profile; in (0, 3] (``MAX_PEAK_SPEED``)."""
    overshoot: float = 0.1
    """Mean amplitude gain of a submovement minus 1 (0.1: 10% past the perceived goal); in (-1, 2)."""
    amplitude_sd: float = 0.1
    """Sd of the amplitude gain; in [0, 1]."""
    dwell: float = 0.5
    """Rest (s) between submovements; in [0, 30]."""
    tolerance: float = 0.02
    """Perceived error (m) under which the partner holds still; in (0, 0.3] (``WORKSPACE_SIZE``)."""
    perception_bias: tuple[float, float, float] = (0.02, 0.01, 0.01)
    """Sd (m) per axis (x depth, y, z) of the per-episode error in where the goal is believed to be;
    each in [0, 0.3]."""
    skill: float = 0.5
    """Share of the remaining perception bias that each corrective look removes, in [0, 1]."""
    noise: float = 0.003
    """Sd (m) of the Gaussian noise on each command, per axis; in [0, 0.3]."""
    tremor: float = 0.002
    """Amplitude (m) of the tremor, per axis; in [0, 0.3]."""
    tremor_hz: float = 3.0
    """Frequency (Hz) of the tremor; in (0, 5] (``MAX_TREMOR_HZ``)."""
    latency: int = 1
    """Steps between the partner's command and its arrival at the robot's side; an integer in
    [0, 300] (``EPISODE_STEPS``)."""
    grasp_time: float = 0.8
    """Pick-and-place: seconds the partner holds still with the gripper closing; in [0, 30]."""

    def __post_init__(self) -> None:
        t, size = EPISODE_TIME, WORKSPACE_SIZE
        rt, bias = self.reaction_time, self.perception_bias
        checks = (
            (
                "reaction_time",
                isinstance(rt, (tuple, list)) and len(rt) == 2 and all(in_range(v, 0.0, t) for v in rt),
                f"a (mean, sd) pair of seconds in [0, {t:g}]",
            ),
            ("peak_speed", in_range(self.peak_speed, 0.0, MAX_PEAK_SPEED, open_low=True), expected(0.0, MAX_PEAK_SPEED, open_low=True, unit="m/s")),
            ("overshoot", in_range(self.overshoot, -1.0, 2.0, open_low=True, open_high=True), "in (-1, 2)"),
            ("amplitude_sd", in_range(self.amplitude_sd, 0.0, 1.0), expected(0.0, 1.0)),
            ("dwell", in_range(self.dwell, 0.0, t), expected(0.0, t, unit="s")),
            ("tolerance", in_range(self.tolerance, 0.0, size, open_low=True), expected(0.0, size, open_low=True, unit="m")),
            (
                "perception_bias",
                isinstance(bias, (tuple, list)) and len(bias) == 3 and all(in_range(v, 0.0, size) for v in bias),
                f"three sds in [0, {size:g}] (m)",
            ),
            ("skill", in_range(self.skill, 0.0, 1.0), "in [0, 1]"),
            ("noise", in_range(self.noise, 0.0, size), expected(0.0, size, unit="m")),
            ("tremor", in_range(self.tremor, 0.0, size), expected(0.0, size, unit="m")),
            ("tremor_hz", in_range(self.tremor_hz, 0.0, MAX_TREMOR_HZ, open_low=True), expected(0.0, MAX_TREMOR_HZ, open_low=True, unit="Hz")),
            ("latency", in_range(self.latency, 0, EPISODE_STEPS, integer=True), expected(0, EPISODE_STEPS, integer=True, unit="steps")),
            ("grasp_time", in_range(self.grasp_time, 0.0, t), expected(0.0, t, unit="s")),
        )  # fmt: skip
        for field_name, ok, wanted in checks:
            if not ok:
                raise ValueError(
                    f"teleop partner profile {short_repr(self.name)}: {field_name} must be {wanted}, "
                    f"got {short_repr(getattr(self, field_name))}"
                )

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))


def min_jerk(s: float) -> float:
    """The minimum-jerk position profile at normalised time ``s`` in [0, 1] (0 to 1)."""
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


def _clip(p: Vec3) -> Vec3:
    (x0, x1), (y0, y1), (z0, z1) = WORKSPACE
    x, y, z = p
    return (
        x0 if x < x0 else x1 if x > x1 else x,
        y0 if y < y0 else y1 if y > y1 else y,
        z0 if z < z0 else z1 if z > z1 else z,
    )


class TeleopPartner:
    """A scripted operator commanding the robot's position through a master device.

    The env calls :meth:`reset` at each episode start with the robot's start position, then
    :meth:`step` once per env step with what the partner sees (the gripper's position, the
    object's, the goal); it returns the command that arrives at the robot's side this step
    (position in m, and a gripper command in [-1, 1]: -1 open, 1 closed).
    """

    def __init__(self, profile: TeleopPartnerProfile, task: str = "reach") -> None:
        if task not in ("reach", "pick_and_place"):
            raise ValueError(f"unknown task {task!r}; the teleop partner knows reach, pick_and_place")
        self.profile = profile
        self.task = task
        self.reset(np.random.default_rng(0), (0.0, 0.0, 0.2))

    def reset(self, rng: np.random.Generator, start: Vec3) -> None:
        p = self.profile
        noise_rng, plan_rng = rng.spawn(2)
        self._noise_rng, self._plan_rng = noise_rng, plan_rng
        self._noise: list[list[float]] = []
        self._phases = noise_rng.uniform(0.0, _TWO_PI, 3).tolist()
        self._omega = _TWO_PI * p.tremor_hz * DT
        self.bias: list[float] = [
            float(v) for v in plan_rng.normal(0.0, 1.0, 3) * np.array(p.perception_bias)
        ]
        rt = max(0.0, float(plan_rng.normal(p.reaction_time[0], p.reaction_time[1])))
        self.reaction_steps = round(rt / DT)
        self.hand: Vec3 = (float(start[0]), float(start[1]), float(start[2]))
        self.t = 0
        self._wait = self.reaction_steps
        self._move: tuple[Vec3, Vec3, int] | None = None  # start, end, duration in steps
        self._move_step = 0
        self.submovements = 0
        self.grip = -1.0 if self.task == "pick_and_place" else 1.0
        self.phase = "approach" if self.task == "pick_and_place" else "reach"
        self._grasp_steps = 0
        self._queue: list[tuple[float, float, float, float]] = [(*self.hand, self.grip)] * p.latency
        self.command: tuple[float, float, float, float] = (*self.hand, self.grip)
        """The command that arrived at the robot's side in the last step."""
        self.issued: tuple[float, float, float, float] = self.command
        """The command the partner issued in the last step (before the latency)."""
        self.path_length = 0.0
        """Length (m) of the partner's issued position commands so far: their effort."""

    # -- what the partner aims at ----------------------------------------------------------------
    def _subgoal(self, ee: Vec3, obj: Vec3, goal: Vec3) -> Vec3:
        """The position the partner wants the gripper at now (pick-and-place: by phase)."""
        if self.task == "reach":
            return goal
        phase = self.phase
        if phase == "carry":
            lifted = obj[2] > 0.035
            if not lifted and ee[2] > obj[2] + 0.03:  # it sees the cube left behind: start again
                self.phase, self.grip = "approach", -1.0
                phase = "approach"
            else:
                return goal
        if phase == "approach":
            return (obj[0], obj[1], obj[2] + HOVER)
        return obj  # descend: the grip point at the cube's centre

    def _arrived(self) -> None:
        """The partner believes the gripper is at the sub-goal: the next phase (pick-and-place)."""
        if self.phase == "approach":
            self.phase = "descend"
        elif self.phase == "descend":
            self.phase, self.grip = "grasp", 1.0
            self._grasp_steps = round(self.profile.grasp_time / DT)

    def _plan(self, ee: Vec3, obj: Vec3, goal: Vec3) -> None:
        """Look at the robot: start a (corrective) submovement, or hold, or move on to the next phase."""
        p = self.profile
        if self.phase == "grasp":
            self._grasp_steps -= 1
            if self._grasp_steps <= 0:
                self.phase = "carry"
            return
        tx, ty, tz = self._subgoal(ee, obj, goal)
        b = self.bias
        if self.task == "pick_and_place":
            # Two things seen side by side are judged against each other: the gripper and the cube
            # (approach, descend), the held cube and the target cube (carry). The misjudgement
            # shrinks with the square of their distance, in full from CLOSE_RANGE on.
            a = obj if self.phase == "carry" else ee
            c = goal if self.phase == "carry" else obj
            dx, dy, dz = c[0] - a[0], c[1] - a[1], c[2] - a[2]
            k = min(1.0, (dx * dx + dy * dy + dz * dz) / (CLOSE_RANGE * CLOSE_RANGE))
            b = [b[0] * k, b[1] * k, b[2] * k]
        ex, ey, ez = tx + b[0] - ee[0], ty + b[1] - ee[1], tz + b[2] - ee[2]
        if _sqrt(ex * ex + ey * ey + ez * ez) > p.tolerance:
            gain = float(self._plan_rng.normal(1.0 + p.overshoot, p.amplitude_sd))
            hx, hy, hz = self.hand
            end = _clip((hx + gain * ex, hy + gain * ey, hz + gain * ez))
            length = _sqrt((end[0] - hx) ** 2 + (end[1] - hy) ** 2 + (end[2] - hz) ** 2)
            n = max(2, math.ceil(1.875 * length / p.peak_speed / DT))
            self._move, self._move_step = (self.hand, end, n), 0
            self.submovements += 1
        elif self.task == "pick_and_place":
            self._arrived()

    def step(self, ee: Vec3, obj: Vec3, goal: Vec3) -> tuple[float, float, float, float]:
        """Advance one step: see the robot, move the hand; return the command arriving now."""
        p = self.profile
        self.t += 1
        if self._wait > 0:
            self._wait -= 1
        else:
            if self._move is None:
                self._plan(ee, obj, goal)
            if self._move is not None:
                (sx, sy, sz), (ex, ey, ez), n = self._move
                self._move_step += 1
                s = min_jerk(self._move_step / n)
                self.hand = (sx + (ex - sx) * s, sy + (ey - sy) * s, sz + (ez - sz) * s)
                if self._move_step >= n:
                    self._move = None
                    self._wait = round(p.dwell / DT)
                    k = 1.0 - p.skill  # the look after a submovement corrects the misjudgement
                    self.bias = [self.bias[0] * k, self.bias[1] * k, self.bias[2] * k]
        # What the hand commands: its path, plus noise and tremor.
        i = self.t - 1
        if i >= len(self._noise):
            self._noise += (self._noise_rng.normal(0.0, 1.0, (NOISE_BLOCK, 3)) * p.noise).tolist()
        nx, ny, nz = self._noise[i]
        w, ph, a = self._omega * self.t, self._phases, p.tremor
        hx, hy, hz = self.hand
        x, y, z = _clip(
            (hx + nx + a * _sin(w + ph[0]), hy + ny + a * _sin(w + ph[1]), hz + nz + a * _sin(w + ph[2]))
        )
        last = self.issued
        self.path_length += _sqrt((x - last[0]) ** 2 + (y - last[1]) ** 2 + (z - last[2]) ** 2)
        issued = self.issued = (x, y, z, self.grip)
        if self._queue:
            self._queue.append(issued)
            issued = self._queue.pop(0)
        self.command = issued
        return issued
