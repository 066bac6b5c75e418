"""The noisy joystick helper of HRC/WarehouseCollect-v0 (the Hu-bot study's human-helper).

A person watches the robot (the third-person view of the arena and the robot's first-person
camera, reduced to state: the robot's pose, the boxes still there, the robot's observation)
and takes over with a two-stick gamepad when the robot misbehaves. The left stick drives the
left wheel and the right stick the right wheel; a released stick gives speed 0. While a stick
is moved the person's command replaces the policy's; as soon as both are released the policy
is back in control.

When to take over. The person tracks *progress* toward the nearest remaining box: getting
closer to it than ever (by ``progress_eps``), or turning toward it further than ever (the
heading error 0.1 rad below its best), or approaching a box. A robot turning to its next box
makes progress; one spinning in circles, stuck at a wall or driving past the boxes does not. After ``patience`` such steps in a row (the
detection threshold) the person has seen a problem, names it the way the study does
(``stuck_at_wall``, ``always_rotating``, ``useless_rotations``, ``slow_rotations``,
``always_straight``) and grabs the joystick ``reaction_delay`` steps later.

How they steer. Toward the nearest remaining box: rotate on the spot while the box is far off
the heading, then drive forward, steering in proportion to the heading error (the person's
estimate of the heading error is off by Gaussian noise of ``(1 - skill) * 0.5`` rad, and the
gain is scaled by ``skill``). When something is right in front of the robot and it is not
closing on the box, the person backs off first (``backoff_steps`` steps in reverse).

Motor noise. Each stick value gets Gaussian noise of standard deviation ``stick_noise`` and is
clipped to [-1, 1]; a value within ``deadzone`` of the centre reads as released (0). With
probability ``lag`` the person repeats their previous command instead of a new one (a slow
hand).

When they let go (``release``): ``"approach"`` keeps control until a box is approached;
``"sight"`` lets go as soon as the box is in the robot's view and roughly ahead (the
policy can finish the approach). Either way the person lets go after ``max_takeover``
steps.

All randomness comes from the generator passed to :meth:`JoystickHelper.reset`, which the env
derives from its reset seed on the human stream.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np

from hrc_bench.humans.ranges import expected, in_range, short_repr

PROBLEMS = ("stuck_at_wall", "always_rotating", "useless_rotations", "slow_rotations", "always_straight")
"""The study's behaviour problems (its Table 1), as the helper names them."""

RELEASE_RULES = ("approach", "sight")
EPISODE_STEPS = 200
"""Steps of a WarehouseCollect episode (its registered time limit): no count of steps in a
profile is longer."""
TURN_PROGRESS = 0.1
"""Radians the heading error to the nearest box must shrink below its best to count as progress."""


@dataclass(frozen=True)
class JoystickHelperProfile:
    """Parameters of a joystick helper (see the module docstring for what each does)."""

    name: str = "oracle"
    patience: int = 4
    """Detection threshold: steps without progress before the person sees a problem. An integer in [1, 200]."""
    reaction_delay: int = 0
    """Steps between seeing the problem and the first stick command. An integer in [0, 200]."""
    stick_noise: float = 0.0
    """Standard deviation of the Gaussian noise on each stick value (sticks range over [-1, 1]).
    In [0, 1]: more is noise alone once the stick is clipped."""
    lag: float = 0.0
    """Probability of repeating the previous command instead of issuing a new one. In [0, 1)."""
    release: str = "approach"
    """``"approach"``: let go when a box is approached; ``"sight"``: when the box is in view ahead."""
    skill: float = 1.0
    """1 steers like the scripted controller; lower misjudges headings and steers more timidly. In (0, 1]."""
    max_takeover: int = 40
    """The person lets go after this many steps of one takeover at the latest. An integer >= 1
    (more than the episode's 200 steps: only the release rule lets go)."""
    progress_eps: float = 0.01
    """Metres the nearest-box distance must shrink in a step to count as progress. In [0, 2] (the arena)."""
    deadzone: float = 0.05
    """Stick values within this of the centre read as released. In [0, 1)."""
    backoff_steps: int = 2
    """Steps the person reverses when something is right in front of the robot. An integer in [0, 200]."""

    def __post_init__(self) -> None:
        steps = EPISODE_STEPS
        checks = (
            ("patience", in_range(self.patience, 1, steps, integer=True), expected(1, steps, integer=True, unit="steps")),
            ("reaction_delay", in_range(self.reaction_delay, 0, steps, integer=True), expected(0, steps, integer=True, unit="steps")),
            ("stick_noise", in_range(self.stick_noise, 0.0, 1.0), expected(0.0, 1.0)),
            ("lag", in_range(self.lag, 0.0, 1.0, open_high=True), "a probability in [0, 1)"),
            ("release", self.release in RELEASE_RULES, f"one of {RELEASE_RULES}"),
            ("skill", in_range(self.skill, 0.0, 1.0, open_low=True), expected(0.0, 1.0, open_low=True)),
            ("max_takeover", in_range(self.max_takeover, 1, integer=True), expected(1, integer=True, unit="steps")),
            ("progress_eps", in_range(self.progress_eps, 0.0, 2.0), expected(0.0, 2.0, unit="m")),
            ("deadzone", in_range(self.deadzone, 0.0, 1.0, open_high=True), expected(0.0, 1.0, open_high=True)),
            ("backoff_steps", in_range(self.backoff_steps, 0, steps, integer=True), expected(0, steps, integer=True, unit="steps")),
        )  # fmt: skip
        for field_name, ok, wanted in checks:
            if not ok:
                raise ValueError(
                    f"helper profile {short_repr(self.name)}: {field_name} must be {wanted}, "
                    f"got {short_repr(getattr(self, field_name))}"
                )


def wrap(angle: float) -> float:
    """An angle in (-pi, pi]."""
    return math.atan2(math.sin(angle), math.cos(angle))


def box_distance(x: float, y: float, box: tuple[float, float, float]) -> float:
    """Distance from a point to the footprint of an axis-aligned box ``(cx, cy, half_size)``."""
    dx = max(abs(x - box[0]) - box[2], 0.0)
    dy = max(abs(y - box[1]) - box[2], 0.0)
    return math.hypot(dx, dy)


def steer_to(
    pose: tuple[float, float, float],
    target: tuple[float, float],
    front_blocked: bool,
    gain: float = 1.0,
    heading_error: float = 0.0,
) -> tuple[float, float]:
    """Stick values (left, right) in [-1, 1] that drive a differential-drive robot to ``target``."""
    x, y, yaw = pose
    err = wrap(math.atan2(target[1] - y, target[0] - x) - yaw + heading_error)
    if abs(err) > 0.6:  # turn on the spot toward the box
        turn = math.copysign(min(1.0, 0.35 + 0.4 * abs(err)) * max(gain, 0.3), err)
        return -turn, turn
    if front_blocked:  # something close ahead that is not the box: back off
        return -0.7, -0.7
    steer = max(-0.6, min(0.6, 1.6 * gain * err))
    return max(-1.0, min(1.0, 1.0 - steer)), max(-1.0, min(1.0, 1.0 + steer))


def sticks_to_action(left: float, right: float) -> tuple[float, float]:
    """Map stick values in [-1, 1] to the env's action range [0, 1] (0 -> 0.5: wheel stopped)."""
    return (left + 1.0) * 0.5, (right + 1.0) * 0.5


Pose = tuple[float, float, float]
Box = tuple[float, float, float]


class JoystickHelper:
    """Watches the robot and takes over with a noisy joystick; see the module docstring.

    The env calls :meth:`observe` after reset and after every step with the robot's pose and the
    boxes left, and :meth:`act` before every step with the observation the policy acts on.
    """

    def __init__(self, profile: JoystickHelperProfile) -> None:
        self.profile = profile
        self.rng = np.random.default_rng(0)
        self.reset(self.rng)

    def reset(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.stalled = 0  # steps in a row without progress
        self.countdown = -1  # >= 0: steps until the person's hand is on the sticks
        self.active = False
        self.takeover_steps = 0  # of the current takeover
        self.backoff = 0
        self.problem = ""
        self.last_sticks = (0.0, 0.0)
        self.best_dist = math.inf  # nearest-box distance to beat for progress
        self.best_err = math.inf  # heading error (rad) to the nearest box to beat
        self.n_boxes = -1
        self.start_boxes = 0  # boxes left when the current takeover began
        self.target: Box | None = None
        self.target_dist = math.inf
        self.last_pose: Pose | None = None
        self.motion: deque[tuple[float, float]] = deque(maxlen=max(self.profile.patience, 8))
        self.takeovers = 0  # this episode
        self.total_takeover_steps = 0

    # -- perception -------------------------------------------------------------------------
    def observe(self, pose: Pose, boxes: list[Box], nearest: tuple[Box | None, float] | None = None) -> None:
        """Track progress with the state after a step: the nearest box and whether it got closer.

        ``nearest`` (the nearest box and its distance) saves the search when the caller knows it.
        """
        x, y = pose[0], pose[1]
        if self.last_pose is not None:
            lx, ly, lyaw = self.last_pose
            self.motion.append((wrap(pose[2] - lyaw), math.hypot(x - lx, y - ly)))
        self.last_pose = pose
        if not boxes:
            self.target = None
            return
        target: Box
        if nearest is not None and nearest[0] is not None:
            target, best = nearest[0], nearest[1]
        else:
            best, target = math.inf, boxes[0]
            for box in boxes:
                dist = box_distance(x, y, box)
                if dist < best:
                    best, target = dist, box
        self.target, self.target_dist = target, best
        err = abs(wrap(math.atan2(target[1] - y, target[0] - x) - pose[2]))
        if len(boxes) != self.n_boxes:  # a box was approached (or the episode began): progress
            self.n_boxes = len(boxes)
            self.stalled = 0
            self.best_dist, self.best_err = best, err
            return
        progress = False
        if best < self.best_dist - self.profile.progress_eps:  # closer to the nearest box
            self.best_dist, progress = best, True
        if err < self.best_err - TURN_PROGRESS:  # turned toward it further than ever
            self.best_err, progress = err, True
        self.stalled = 0 if progress else self.stalled + 1

    def _classify(self, obs: list[float]) -> str:
        """Name what the robot has been doing over the stalled steps, in the study's terms."""
        recent = list(self.motion)[-self.profile.patience :] or [(0.0, 0.0)]
        turn = sum(abs(t) for t, _ in recent) / len(recent)
        move = sum(m for _, m in recent) / len(recent)
        if max(obs[:8]) > 0.5 and move < 0.01:
            return "stuck_at_wall"
        if turn > 0.35:
            return "always_rotating" if obs[8] == 0 else "useless_rotations"
        if move < 0.01:
            return "slow_rotations"
        return "always_straight"

    # -- decision -----------------------------------------------------------------------------
    def act(self, pose: Pose, boxes: list[Box], obs: list[float]) -> tuple[float, float] | None:
        """The person's command for this step in the env's action range, or ``None`` (no takeover)."""
        if not self.active:
            if self.countdown < 0:
                if self.stalled < self.profile.patience or self.target is None:
                    return None  # the common case: nothing to do
                self.problem = self._classify(obs)
                self.countdown = self.profile.reaction_delay
            if self.countdown > 0:
                self.countdown -= 1
                return None
            self.countdown = -1
            self.active = True
            self.takeovers += 1
            self.takeover_steps = 0
            self.start_boxes = len(boxes)
        target = self.target
        if target is None or self._should_release(pose, target, obs, len(boxes)):
            self._release()
            return None
        self.takeover_steps += 1
        self.total_takeover_steps += 1
        p = self.profile
        if p.lag > 0 and self.takeover_steps > 1 and self.rng.random() < p.lag:
            sticks = self.last_sticks
        else:
            sticks = self._command(pose, target, obs)
        self.last_sticks = sticks
        return sticks_to_action(*sticks)

    def command(self, pose: Pose, boxes: list[Box], obs: list[float]) -> tuple[float, float]:
        """Stick values toward the nearest box (after :meth:`observe`), without deciding to take over."""
        assert self.target is not None, "observe() a state with boxes left first"
        return self._command(pose, self.target, obs)

    def _command(self, pose: Pose, target: Box, obs: list[float]) -> tuple[float, float]:
        p = self.profile
        front = max(obs[0], obs[1], obs[2], obs[3], obs[4])
        heading_noise = (1.0 - p.skill) * 0.5 * float(self.rng.standard_normal()) if p.skill < 1 else 0.0
        close_to_box = self.target_dist < 0.2
        if self.backoff > 0:
            self.backoff -= 1
            left, right = -0.7, -0.7
        elif front > 0.6 and not close_to_box:
            self.backoff = p.backoff_steps - 1
            left, right = -0.7, -0.7
        else:
            left, right = steer_to(
                pose, (target[0], target[1]), front > 0.8 and not close_to_box, p.skill, heading_noise
            )
        if p.stick_noise > 0:
            left += p.stick_noise * float(self.rng.standard_normal())
            right += p.stick_noise * float(self.rng.standard_normal())
        left = min(1.0, max(-1.0, left))
        right = min(1.0, max(-1.0, right))
        if abs(left) < p.deadzone:
            left = 0.0
        if abs(right) < p.deadzone:
            right = 0.0
        return left, right

    def _should_release(self, pose: Pose, target: Box, obs: list[float], n_boxes: int) -> bool:
        p = self.profile
        if self.takeover_steps >= p.max_takeover:
            return True
        if p.release == "approach":
            return n_boxes < self.start_boxes
        if self.backoff > 0 or obs[8] == 0:
            return False
        err = wrap(math.atan2(target[1] - pose[1], target[0] - pose[0]) - pose[2])
        return abs(err) < 0.25

    def _release(self) -> None:
        self.active = False
        self.countdown = -1
        self.stalled = 0
        self.best_dist = self.target_dist
        self.best_err = math.inf
        self.takeover_steps = 0
        self.backoff = 0
        self.last_sticks = (0.0, 0.0)

    def info(self, action: tuple[float, float] | None) -> dict[str, Any]:
        """``info["human"]``: plain values describing this step."""
        took_over = action is not None
        return {
            "takeover": took_over,
            "action": [action[0], action[1]] if took_over else None,  # type: ignore[index]
            "problem": self.problem if took_over else "",
            "takeovers": self.takeovers,
            "takeover_steps": self.total_takeover_steps,
        }
