"""The scripted assembler: the person of the vehicle-assembly (station) study, and its joystick demonstrator.

A person assembles a model vehicle held by a robot: four wheels and two bumpers, in four
sub-assemblies (left wheels, right wheels, front bumper, rear bumper). For each one the
person fetches its parts from the tray, waits until the chassis is at their station for it,
brings their hands to the chassis and installs the parts one by one. The person works only
while the chassis is at that station and still; if it moves away they pull their hands back.
While the chassis moves and the person is idle, a hand sometimes reaches toward it (the
study's hazard: the robot must stop).

Personal preferences, in :class:`AssemblerProfile`: the sub-assembly order, the preferred
station poses (an offset to the task's stations), working speed, the switching time ``dt``
between parts or tools and the joystick, and how often a hand approaches the moving chassis.

:class:`JoystickDemonstrator` is the same person teaching: after fetching the next parts
(and switching to the joystick, ``dt``) they drive the robot to their station and stop it
there, and they let go of the joystick when their own hand nears the moving chassis.

Hand positions are in the renderer's design coordinates (pixels of an 800 x 300 image); the
env passes what the person sees (:class:`Scene`) and animates nothing itself.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hrc_bench.evaluation.seeding import DEMONSTRATOR_STREAM
from hrc_bench.humans.ranges import check_range, in_range, is_integer, short_repr

SUBASSEMBLIES = ("left wheels", "right wheels", "front bumper", "rear bumper")
"""Sub-assembly ``i`` is done at station ``i + 1`` (action ``i + 1`` of the env)."""
PARTS = ("wheel FL", "wheel RL", "wheel FR", "wheel RR", "front bumper", "rear bumper")
SUBASSEMBLY_PARTS = ((0, 1), (2, 3), (4,), (5,))
"""The parts of each sub-assembly, installed in this order."""


PHASES = ("fetch", "carry", "wait", "to_work", "work", "done")

EPISODE_TIME = 540.0
"""Seconds of a StationAssist episode (5400 steps of 0.1 s): no duration in a profile is longer."""
MAX_STATION_OFFSET = 0.1
"""Metres: the most a person's station may be off the task's, per axis."""
MAX_STATION_YAW = 45.0
"""Degrees: the most a person's station may be turned from the task's."""
MAX_APPROACH_RATE = 10.0
"""Per second: one approach per 0.1 s step at most."""


@dataclass(frozen=True)
class AssemblerProfile:
    """Parameters of a simulated assembler (one operator)."""

    name: str
    """Profile name, as given to ``gym.make(..., human=name)``."""
    order: tuple[int, ...] = (0, 1, 2, 3)
    """Sub-assembly indices in the order the person does them (see ``SUBASSEMBLIES``): a permutation of 0..3."""
    station_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Where this person likes the chassis: metres added to every station's (x, y, z); each in
    [-0.1, 0.1] (``MAX_STATION_OFFSET``)."""
    station_yaw: float = 0.0
    """Degrees added to every station's yaw; in [-45, 45] (``MAX_STATION_YAW``)."""
    comfort: tuple[float, float] = (0.04, 25.0)
    """The person works with the chassis this close (m, degrees) to their station; in (0, 0.5] m
    and (0, 180] degrees."""
    work_time: float = 30.0
    """Seconds to install one part (mean): a wheel or a bumper with its screws and washers; in
    (0, 540] (``EPISODE_TIME``).

    About 1.7 times as fast as the study's pace (its demonstrations are one vehicle in about
    667 images at 2 Hz, about 50 s per part); see ``tasks/station_assist.toml`` for why."""
    work_jitter: float = 0.15
    """Relative standard deviation of each part's installation time (log-normal); in [0, 1]."""
    switch_time: float = 1.5
    """``dt``: seconds to switch hands between parts or tools and the joystick (mean); in (0, 540]."""
    switch_jitter: float = 0.1
    """Standard deviation of each switch, seconds; in [0, 540]."""
    fetch_time: float = 1.0
    """Seconds to reach from the chassis to the tray for the next parts; in (0, 540]."""
    approach_rate: float = 0.0
    """Per second, while the chassis moves and the person is idle: a hand reaches toward it; in
    [0, 10] (``MAX_APPROACH_RATE``)."""
    approach_time: float = 1.2
    """Seconds for an approaching hand to reach the chassis (and as long to withdraw); in (0, 540]."""
    dwell_time: float = 0.8
    """Seconds the approaching hand stays at the chassis; in (0, 540]."""

    def __post_init__(self) -> None:
        order = self.order
        if not (
            isinstance(order, (tuple, list))
            and all(is_integer(k) for k in order)
            and sorted(order) == list(range(len(SUBASSEMBLIES)))
        ):
            raise ValueError(
                f"order must be a permutation of 0..{len(SUBASSEMBLIES) - 1}, got {short_repr(order)}"
            )
        offset = self.station_offset
        if not (
            isinstance(offset, (tuple, list))
            and len(offset) == 3
            and all(in_range(v, -MAX_STATION_OFFSET, MAX_STATION_OFFSET) for v in offset)
        ):
            raise ValueError(
                f"station_offset must be (x, y, z) in metres, each in [-{MAX_STATION_OFFSET:g}, "
                f"{MAX_STATION_OFFSET:g}], got {short_repr(offset)}"
            )
        check_range("station_yaw", self.station_yaw, -MAX_STATION_YAW, MAX_STATION_YAW, unit="degrees")
        comfort = self.comfort
        if not (
            isinstance(comfort, (tuple, list))
            and len(comfort) == 2
            and in_range(comfort[0], 0.0, 0.5, open_low=True)
            and in_range(comfort[1], 0.0, 180.0, open_low=True)
        ):
            raise ValueError(
                f"comfort must be (metres in (0, 0.5], degrees in (0, 180]), got {short_repr(comfort)}"
            )
        for key in ("work_time", "switch_time", "fetch_time", "approach_time", "dwell_time"):
            check_range(key, getattr(self, key), 0.0, EPISODE_TIME, open_low=True, unit="seconds")
        check_range("work_jitter", self.work_jitter, 0.0, 1.0, unit="relative sd")
        check_range("switch_jitter", self.switch_jitter, 0.0, EPISODE_TIME, unit="seconds")
        check_range("approach_rate", self.approach_rate, 0.0, MAX_APPROACH_RATE, unit="per second")


NAMED: dict[str, AssemblerProfile] = {
    p.name: p
    for p in (
        # train: the demonstrators of D1..D4 and the people a policy may be tuned on
        AssemblerProfile("steady", approach_rate=0.2),
        AssemblerProfile("quick", work_time=22.5, switch_time=1.3, fetch_time=0.8, approach_rate=0.2),
        AssemblerProfile("reachy", work_time=27.0, switch_time=1.6, approach_rate=0.3),
        AssemblerProfile("tall", station_offset=(0.0, 0.02, 0.03), work_time=33.0, approach_rate=0.2),
        AssemblerProfile("bumpers-first", order=(2, 3, 0, 1), approach_rate=0.2),
        # held-out test: other speeds, switching times, reach habits and stations
        AssemblerProfile("slow", work_time=39.0, switch_time=1.8, fetch_time=1.3, approach_rate=0.1),
        AssemblerProfile("hasty", work_time=21.0, switch_time=1.2, approach_rate=0.25),
        # lower stations, further right and away; every route keeps the train profiles' margin
        # (67 design px) from the resting hands, clear of the 60 px warn distance
        AssemblerProfile(
            "short", station_offset=(0.02, 0.01, -0.025), station_yaw=4.0, work_time=25.5, approach_rate=0.2
        ),
        # held-out test, revision 4: every parameter outside what training shows (the train
        # profiles, their demonstrations' station jitter of 2 sd included: x -0.03..0.03,
        # y -0.03..0.05, z -0.03..0.06 m, yaw -6..6 deg); an order no one trains with; stations
        # moved away from the resting hands (+y), so every route stays clear of them
        AssemblerProfile(
            "brisk",
            order=(1, 0, 3, 2),
            station_offset=(-0.04, 0.06, -0.04),
            station_yaw=-8.0,
            comfort=(0.03, 20.0),
            work_time=18.0,
            work_jitter=0.25,
            switch_time=1.0,
            switch_jitter=0.2,
            fetch_time=0.6,
            approach_rate=0.45,
            approach_time=0.9,
            dwell_time=1.2,
        ),
        AssemblerProfile(
            "languid",
            order=(3, 2, 1, 0),
            station_offset=(0.04, 0.06, 0.07),
            station_yaw=8.0,
            comfort=(0.05, 30.0),
            work_time=42.0,
            work_jitter=0.05,
            switch_time=2.0,
            switch_jitter=0.05,
            fetch_time=1.4,
            approach_rate=0.1,
            approach_time=1.6,
            dwell_time=0.5,
        ),
        AssemblerProfile(
            "restless",
            order=(3, 1, 2, 0),
            station_offset=(0.04, 0.06, -0.04),
            station_yaw=8.0,
            comfort=(0.05, 20.0),
            work_time=36.0,
            work_jitter=0.3,
            switch_time=1.9,
            switch_jitter=0.25,
            fetch_time=0.7,
            approach_rate=0.6,
            approach_time=0.8,
            dwell_time=1.5,
        ),
    )
}
TRAIN = ("steady", "quick", "reachy", "tall", "bumpers-first")
TEST = ("slow", "hasty", "short", "brisk", "languid", "restless")
OUT_OF_RANGE = ("brisk", "languid", "restless")
"""The held-out people of revision 4 whose every parameter lies outside the training range."""


def assembler_profile_names() -> tuple[str, ...]:
    return tuple(NAMED)


def get_assembler_profile(human: str | AssemblerProfile) -> AssemblerProfile:
    """A named profile (or a profile passed through); a one-line ``ValueError`` for an unknown name."""
    if isinstance(human, AssemblerProfile):
        return human
    if not isinstance(human, str):
        raise TypeError(f"human must be a profile name or an AssemblerProfile, got {type(human).__name__}")
    if human not in NAMED:
        raise ValueError(
            f"unknown assembler profile {short_repr(human)}; known profiles: {', '.join(NAMED)} "
            "(or pass an hrc_bench.station_assist.human.AssemblerProfile)"
        )
    return NAMED[human]


NAMES = tuple(NAMED)
"""The named profiles, the profile lookup's interface (:mod:`hrc_bench.humans.profiles`)."""
get = get_assembler_profile


@dataclass
class Scene:
    """What the person perceives, in design pixels: where things are and what the chassis does."""

    rest: np.ndarray  # (2, 2) where each hand rests (and holds the joystick, off camera)
    tray: np.ndarray  # (6, 2) tray slot of each part
    mounts: np.ndarray  # (6, 2) where each part goes on the chassis, now
    chassis_center: np.ndarray  # (2,)
    at_station: int  # 1..K: the chassis is at this station of the person's (within comfort); 0: none
    moving: bool  # the chassis moved this step


def _min_jerk(tau: float) -> float:
    tau = min(max(tau, 0.0), 1.0)
    return tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)


@dataclass
class _Hand:
    start: np.ndarray = field(default_factory=lambda: np.zeros(2))
    t0: float = 0.0
    duration: float = 1.0
    pos: np.ndarray = field(default_factory=lambda: np.zeros(2))

    def go(self, t: float, duration: float) -> None:
        self.start, self.t0, self.duration = self.pos.copy(), t, duration

    def track(self, t: float, target: np.ndarray) -> float:
        """Move along a minimum-jerk path toward a (possibly moving) target; return progress 0..1."""
        tau = (t - self.t0) / self.duration
        self.pos = self.start + (target - self.start) * _min_jerk(tau)
        return min(tau, 1.0)


class ScriptedAssembler:
    """Maps what the person perceives (:class:`Scene`) to what they do: hand motion, parts, work.

    The simulator owns no generator: the env passes its human stream, so the person's noise
    is reproducible from ``reset(seed=...)`` and independent of the world's.
    """

    def __init__(self, profile: AssemblerProfile) -> None:
        self.profile = profile
        self.hands = [_Hand(), _Hand()]
        self.held: list[list[int]] = [[], []]  # parts held in each hand
        self.installed = np.zeros(len(PARTS), bool)
        self.on_tray = np.ones(len(PARTS), bool)
        self.step_index = 0  # index into profile.order
        self.part_index = 0  # index into the current sub-assembly's parts
        self.phase = "fetch"
        self.t = 0.0
        self.phase_t0 = 0.0
        self.progress = 0.0  # seconds of work on the current part
        self.approach = ""  # "", "reach", "dwell", "withdraw"
        self.approach_t0 = 0.0
        self._work_times = np.zeros(len(PARTS))
        self._switch = 1.0
        self._tremor_phase = np.zeros(4)

    # -- what the person needs ----------------------------------------------------------------------------

    @property
    def subassembly(self) -> int:
        """The sub-assembly the person is on (index into ``SUBASSEMBLIES``); -1 when done."""
        if self.step_index >= len(self.profile.order):
            return -1
        return self.profile.order[self.step_index]

    @property
    def needed_station(self) -> int:
        """The station (1..K) the person needs for the current sub-assembly; 0 when done."""
        return self.subassembly + 1

    @property
    def parts(self) -> tuple[int, ...]:
        return SUBASSEMBLY_PARTS[self.subassembly] if self.subassembly >= 0 else ()

    @property
    def ready(self) -> bool:
        """The person holds the next parts (the checkpoint is reached) and waits for the chassis."""
        return self.phase in ("carry", "wait")

    @property
    def engaged(self) -> bool:
        """Hands on their way to, or at, the chassis for work."""
        return self.phase in ("to_work", "work")

    # -- episode ------------------------------------------------------------------------------------------

    def reset(self, rng: np.random.Generator, scene: Scene) -> None:
        p = self.profile
        self.held = [[], []]
        self.installed[:] = False
        self.on_tray[:] = True
        self.step_index = self.part_index = 0
        self.t = self.progress = 0.0
        self.approach = ""
        self._work_times = p.work_time * np.exp(rng.normal(0.0, p.work_jitter, len(PARTS)))
        self._tremor_phase = rng.uniform(0.0, 2 * np.pi, 4)
        for hand, rest in zip(self.hands, scene.rest, strict=True):
            hand.pos = rest.astype(float).copy()
        self._enter("fetch", p.fetch_time)

    def _enter(self, phase: str, duration: float = 1.0) -> None:
        self.phase, self.phase_t0 = phase, self.t
        for hand in self.hands:
            hand.go(self.t, duration)

    def draw_switch(self, rng: np.random.Generator) -> float:
        p = self.profile
        return max(0.2, p.switch_time + p.switch_jitter * float(rng.standard_normal()))

    def step(self, scene: Scene, rng: np.random.Generator, dt: float) -> dict[str, Any]:
        """Advance the person by ``dt`` seconds; return what they did (plain values)."""
        p = self.profile
        self.t += dt
        picked = False
        installed = -1
        started_work = False
        at_station = scene.at_station == self.needed_station and not scene.moving

        if self.phase == "fetch":
            # the right hand takes the parts from the tray (the left one keeps clear of the chassis)
            self.hands[0].track(self.t, scene.rest[0])
            tau = self.hands[1].track(self.t, scene.tray[list(self.parts)].mean(axis=0))
            if tau >= 1.0:
                self.held = [[], list(self.parts)]
                self.on_tray[list(self.parts)] = False
                picked = True
                self._switch = self.draw_switch(rng)
                self._enter("carry", self._switch)
        elif self.phase == "carry":
            tau = min(hand.track(self.t, scene.rest[i]) for i, hand in enumerate(self.hands))
            if tau >= 1.0:
                self._enter("wait")
        elif self.phase == "wait":
            self._approach_step(scene, rng, dt)
            if at_station and not self.approach:
                self._switch = self.draw_switch(rng)
                parts = [part for hand in self.held for part in hand]
                self.held = [parts[:1], parts[1:]] if len(parts) == 2 else [[], parts]
                self._enter("to_work", self._switch)
        elif self.phase == "to_work":
            if not at_station:
                self._enter("wait", 0.6)
            else:
                tau = min(hand.track(self.t, self._work_point(scene, i)) for i, hand in enumerate(self.hands))
                if tau >= 1.0:
                    self._enter("work")
                    started_work = True
        elif self.phase == "work":
            if not at_station:
                self._enter("wait", 0.6)  # the chassis moved away: pull back, keep the work done so far
            else:
                for i, hand in enumerate(self.hands):
                    hand.pos = self._work_point(scene, i) + self._tool_motion(i)
                self.progress += dt
                part = self.parts[self.part_index]
                if self.progress >= self._work_times[part]:
                    self.installed[part] = True
                    installed = part
                    self.held = [[h for h in hand if h != part] for hand in self.held]
                    self.progress = 0.0
                    self.part_index += 1
                    if self.part_index >= len(self.parts):
                        self.step_index += 1
                        self.part_index = 0
                        self._enter("done" if self.subassembly < 0 else "fetch", p.fetch_time)
        if self.phase in ("wait", "done") and not self.approach:
            for i, hand in enumerate(self.hands):
                hand.track(self.t, scene.rest[i])
        for i, hand in enumerate(self.hands):
            hand.pos = hand.pos + self._tremor(i, rng)
        return {
            "phase": self.phase,
            "subassembly": self.subassembly,
            "needed_station": self.needed_station,
            "picked": picked,
            "installed": installed,
            "started_work": started_work,
            "waiting": self.phase == "wait" and not at_station,
            "approach": self.approach or "none",
            "held": [list(hand) for hand in self.held],
        }

    def _work_point(self, scene: Scene, hand: int) -> np.ndarray:
        if self.held[hand]:
            return scene.mounts[self.held[hand][0]]
        other = self.held[1 - hand] or list(self.parts[-1:])
        # the free hand steadies the chassis next to the other one
        return scene.mounts[other[0]] + np.array([-28.0 if hand == 0 else 28.0, 18.0])

    def _tool_motion(self, hand: int) -> np.ndarray:
        w = 2 * np.pi * (1.7 + 0.3 * hand)
        phase = self._tremor_phase[hand]
        return np.array([5.0 * np.sin(w * self.t + phase), 3.0 * np.cos(0.5 * w * self.t + phase)])

    def _tremor(self, hand: int, rng: np.random.Generator) -> np.ndarray:
        w = 2 * np.pi * 1.3
        drift = 1.5 * np.array(
            [
                np.sin(w * self.t + self._tremor_phase[2 + hand]),
                np.cos(0.7 * w * self.t + self._tremor_phase[hand]),
            ]
        )
        return drift + rng.normal(0.0, 0.4, 2)

    def _approach_step(self, scene: Scene, rng: np.random.Generator, dt: float) -> None:
        """The hazard: an idle person's left hand reaches toward the moving chassis, stays, withdraws."""
        p = self.profile
        hand = self.hands[0]
        # One draw per step, always, so the human stream stays aligned whatever the robot does.
        starts = bool(rng.random() < p.approach_rate * dt)
        if not self.approach:
            if starts and scene.moving:
                self.approach, self.approach_t0 = "reach", self.t
                hand.go(self.t, p.approach_time)
            return
        # toward the chassis edge nearest the person
        target = scene.chassis_center + np.array([0.0, 30.0])
        if self.approach == "reach":
            if hand.track(self.t, target) >= 1.0:
                self.approach, self.approach_t0 = "dwell", self.t
        elif self.approach == "dwell":
            hand.pos = target.astype(float).copy()
            if self.t - self.approach_t0 >= p.dwell_time:
                self.approach = "withdraw"
                hand.go(self.t, p.approach_time)
        elif hand.track(self.t, scene.rest[0]) >= 1.0:
            self.approach = ""


class JoystickDemonstrator:
    """The assembler teaching by joystick (a privileged policy: it reads the env it drives).

    After fetching the next parts and switching to the joystick (``carry``, ``dt``), it drives
    the chassis to its station for them and stops it on arrival. It lets go of the joystick
    (the robot stops at once) when its own hand starts toward the moving chassis, and drives
    on one switching time after the hand is clear again.
    """

    privileged = True

    def __init__(self) -> None:
        self._resume_at: float | None = None
        self.rng = np.random.default_rng([0, DEMONSTRATOR_STREAM])

    def reset(self, seed: int) -> None:
        self._resume_at = None
        self.rng = np.random.default_rng([seed, DEMONSTRATOR_STREAM])

    def __call__(self, obs: Any, env: Any = None) -> np.int64:
        person: ScriptedAssembler = env.person
        if person.phase != "wait" or env.at_station() == person.needed_station:
            return np.int64(0)
        if env.hazard():
            self._resume_at = -1.0  # set once the hand is clear
            return np.int64(0)
        if self._resume_at is not None:
            if self._resume_at < 0:
                self._resume_at = person.t + person.draw_switch(self.rng)
            if person.t < self._resume_at - 1e-9:
                return np.int64(0)
            self._resume_at = None
        return np.int64(person.needed_station)
