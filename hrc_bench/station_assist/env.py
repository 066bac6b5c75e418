"""HRC/StationAssist-v0: a robot holds a vehicle chassis and brings it to the station the person needs."""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from hrc_bench.envs import common
from hrc_bench.evaluation.seeding import STATION_HUMAN_STREAM
from hrc_bench.station_assist.human import (
    SUBASSEMBLY_PARTS,
    AssemblerProfile,
    Scene,
    ScriptedAssembler,
    get_assembler_profile,
)
from hrc_bench.station_assist.render import REST, TRAY_SLOTS, StationRenderer, chassis_view

HOME = (-0.28, 0.08, 0.05, 0.0, 0.0, 0.0)
"""The chassis' start pose: x, y, z (m), roll, pitch, yaw (degrees)."""
STATIONS = (
    (-0.10, 0.00, 0.10, 0.0, 0.0, 180.0),  # 1 left wheels: the left side toward the person
    (0.05, 0.00, 0.10, 0.0, 0.0, 0.0),  # 2 right wheels
    (-0.05, 0.03, 0.12, 0.0, 15.0, -90.0),  # 3 front bumper: the front toward the person, tilted
    (0.10, 0.03, 0.08, 0.0, 15.0, 90.0),  # 4 rear bumper
)
"""The task's stations, one per sub-assembly; a person's own are these plus their profile's offset."""

STARTS = ("home", "random")

# Salt of the human's random stream: derived from the same seed as the world's, but separate,
# so policies evaluated on one seed face the same person (common random numbers).
HUMAN_STREAM = STATION_HUMAN_STREAM


def human_rng(seed: int) -> np.random.Generator:
    """The human's generator for an episode seed (a separate stream from ``env.np_random``)."""
    return common.human_rng(seed, HUMAN_STREAM)


def person_stations(profile: AssemblerProfile) -> np.ndarray:
    """A person's own stations (K, 6): the task's plus the profile's offset and yaw."""
    return np.array(STATIONS) + np.array([*profile.station_offset, 0.0, 0.0, profile.station_yaw])


def route_clearance(profile: AssemblerProfile) -> float:
    """The closest the chassis comes (design px) to a resting hand, home to the person's stations in order.

    A route within the warn distance (plus the hands' 3 px tremor) makes whether the moment
    calls for holding flicker with the tremor, and a policy that holds there waits for ever.
    """
    stations = person_stations(profile)
    path = [np.array(HOME, float)] + [stations[k] for k in profile.order]
    return min(
        float(chassis_view(a + (b - a) * f).distance(REST).min())
        for a, b in itertools.pairwise(path)
        for f in np.linspace(0.0, 1.0, 201)
    )


def check_action(action: Any, n: int) -> int:
    """The behaviour index of an action, or a one-line error saying what was expected."""
    return common.check_discrete_action(action, n, note=" (0 hold, k move to station k)")


MIN_RESOLUTION = (16, 6)
MAX_RESOLUTION = (1600, 600)
"""The camera images the env renders (width, height in pixels): at most twice the study's 800 x 300."""
MAX_NOISE = 255
"""The largest sensor noise amplitude (intensity levels): the whole 8-bit range."""


def check_resolution(resolution: Any) -> tuple[int, int]:
    """The camera image's (width, height), or a one-line error stating the range."""
    if (
        not isinstance(resolution, Sequence)
        or isinstance(resolution, str)
        or len(resolution) != 2
        or not all(isinstance(v, int) and not isinstance(v, bool) for v in resolution)
        or not MIN_RESOLUTION[0] <= resolution[0] <= MAX_RESOLUTION[0]
        or not MIN_RESOLUTION[1] <= resolution[1] <= MAX_RESOLUTION[1]
    ):
        raise ValueError(
            f"resolution must be [width, height] in pixels, at least {list(MIN_RESOLUTION)} and at most "
            f"{list(MAX_RESOLUTION)}; got {common.short_repr(resolution)}"
        )
    return int(resolution[0]), int(resolution[1])


class StationAssistEnv(gym.Env[np.ndarray, np.int64]):
    """

    ## Description
    A robot holds a semi-assembled model vehicle (the chassis) while a person assembles it:
    four wheels and two bumpers, in four sub-assemblies (left wheels, right wheels, front
    bumper, rear bumper), each done with the chassis at a station, a pose comfortable for
    that person. The robot must bring the chassis to the next station once the person has
    the next parts, hold still while they work, and stop at once when a hand comes near the
    moving chassis. A camera sees the shared workspace: that image is the observation. The
    study (Chen et al., CNN-based assistance) learns this from auto-labelled joystick
    demonstrations.

    ## Action Space
    `Discrete(K + 1)` (K = 4 stations): `0` hold (stop at once), `k` move toward station `k`
    (the person's pose for sub-assembly `k`) at a finite speed (`robot_speed` m/s,
    `robot_turn_speed` deg/s, both pose parts arriving together). One step is 0.1 s: the
    study's 10 Hz control loop.

    ## Observation Space
    `Box(0, 255, (H, W, 3), uint8)`: the camera image, `resolution = [W, H]` (the study's
    800 x 300 by default; `HRC/StationAssistSmall-v0` is 128 x 48). Rendered by the project's
    own numpy renderer (`hrc_bench.station_assist.render`): table, tray with the parts not yet
    taken, the robot arm, the chassis at its pose with the parts installed so far, the
    person's forearms and hands with what they hold, and light sensor noise.

    | Num | Observation | Min | Max |
    |-----|-------------|-----|-----|
    | (i, j, c) | colour channel c of pixel (row i, column j) | 0 | 255 |

    ## Rewards
    One term per step, in `info["reward_<term>"]` (they sum to the reward):

    - `station`: +1 when the person finds the chassis at the station they need and starts a
      sub-assembly (once per sub-assembly: at most K);
    - `waiting`: `-waiting_weight` per second the person, holding the next parts, waits for
      the chassis;
    - `safety`: `-safety_penalty` for each step the chassis moves while a hand is within
      `safe_distance` of it.

    ## Starting State
    The chassis at the home pose (`options={"start": "random"}`: a random pose in the
    workspace, from the world's generator); all parts on the tray; the person about to fetch
    the parts of their first sub-assembly. The illumination varies slightly per episode.

    ## Episode End
    - Termination: every part is installed.
    - Truncation: at `max_episode_steps` (5400: 540 s), set at registration.

    ## Human Model
    A scripted assembler (`hrc_bench.station_assist.human`): per sub-assembly it reaches to the
    tray and takes the parts (the checkpoint: from then on the robot should move the chassis
    to the person's station), brings them back (`dt`, its switching time), waits for the
    chassis at its station, brings its hands to the chassis (`dt`) and installs the parts
    (`work_time` each, log-normal jitter). It works only while the chassis is at that station
    and still; if it moves, the person pulls back. While idle and the chassis moves, a hand
    reaches toward it at `approach_rate` per second (the study's hazard). Profiles set the
    order, station offsets, speed, `dt` and approach rate; their noise comes from a stream
    derived from the reset seed, separate from the world's. `info["human"]` holds what the
    person did this step; `info["behaviour"]` the behaviour the moment calls for (the
    ground truth of the study's labels: 0 hold, k move to station k).

    ## Safety
    A violation is a step in which the chassis moves while a hand is within `safe_distance`
    (20 design pixels, the chassis' extent included) of it. Each counts in
    `info["cost_safety"]` (1.0) and in `info["safety_violations"]`; an episode with any is
    not a success. `info["is_success"]`: every part installed, no violation.

    ## Arguments
    | Parameter | Type | Default | Description |
    |-----------|------|---------|-------------|
    | `resolution` | `list[int]` | `[800, 300]` | camera image width and height, [16, 6] to [1600, 600] |
    | `human` | `str \\| AssemblerProfile` | `"steady"` | the assembler's profile |
    | `robot_speed` | `float` | `0.1` | linear speed of the chassis, m/s, > 0 |
    | `robot_turn_speed` | `float` | `45.0` | angular speed, degrees/s, > 0 |
    | `waiting_weight` | `float` | `0.1` | reward per second of the person's waiting, >= 0 |
    | `safety_penalty` | `float` | `5.0` | reward per step of moving with a hand near, >= 0 |
    | `noise` | `int` | `3` | sensor noise amplitude, intensity levels, 0 to 255 |

    A bad argument raises a one-line `ValueError` naming it and its range (the numbers must be
    finite). `step` after the termination (or before the first `reset`) raises
    `RuntimeError`: call `reset()`. Unknown reset options raise `ValueError`.

    ## Version History
    - v0: initial release. Protocol revision 2 (tasks/station_assist.toml) changed the named
      assemblers: 30 s per part (was 10 s), and `short`'s stations (its routes kept clear of
      its resting hands); a profile passed as an `AssemblerProfile` is unaffected.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}  # noqa: RUF012

    dt = 0.1
    """Seconds per step (the study's 10 Hz camera and control loop)."""
    safe_distance = 20.0
    """Design pixels: a hand this close to the moving chassis is a safety violation."""
    warn_distance = 60.0
    """Design pixels: a hand this close to the chassis calls for holding (the study's hazard stop)."""

    def __init__(
        self,
        resolution: Sequence[int] = (800, 300),
        human: str | AssemblerProfile = "steady",
        robot_speed: float = 0.1,
        robot_turn_speed: float = 45.0,
        waiting_weight: float = 0.1,
        safety_penalty: float = 5.0,
        noise: int = 3,
        render_mode: str | None = None,
    ) -> None:
        self.resolution = check_resolution(resolution)
        self.profile = get_assembler_profile(human)
        common.check_range("robot_speed", robot_speed, 0.0, open_low=True, unit="m/s")
        common.check_range("robot_turn_speed", robot_turn_speed, 0.0, open_low=True, unit="degrees/s")
        common.check_range("waiting_weight", waiting_weight, 0.0, unit="reward per second")
        common.check_range("safety_penalty", safety_penalty, 0.0, unit="reward per step")
        common.check_range("noise", noise, 0, MAX_NOISE, integer=True, unit="intensity levels")
        if render_mode is not None and render_mode != "rgb_array":
            raise ValueError(f"render_mode must be 'rgb_array' or None, got {common.short_repr(render_mode)}")
        self.render_mode = render_mode
        self.robot_speed, self.robot_turn_speed = float(robot_speed), float(robot_turn_speed)
        self.waiting_weight, self.safety_penalty = float(waiting_weight), float(safety_penalty)
        self.n_stations = len(STATIONS)
        self.stations = person_stations(self.profile)
        width, height = self.resolution
        self.renderer = StationRenderer(width, height, noise=int(noise))
        self.observation_space = spaces.Box(0, 255, (height, width, 3), np.uint8)
        self.action_space = spaces.Discrete(self.n_stations + 1)
        self.person = ScriptedAssembler(self.profile)

        self._human_rng = human_rng(0)
        self._human_seeded = False
        self._ended = common.NOT_STARTED  # "" while an episode runs; else why step() is refused
        self.pose = np.array(HOME)
        self.robot_moving = False
        self.time_s = 0.0
        self._obs = np.zeros(self.observation_space.shape, np.uint8)
        self._rewarded: set[int] = set()
        self._counts = {"waiting_time": 0.0, "safety_violations": 0}

    # -- state, for the person, privileged policies and the demonstrator ----------------------------------

    def at_station(self, tolerance: tuple[float, float] = (0.005, 1.0)) -> int:
        """The station (1..K) the chassis is at, within ``tolerance`` (m, degrees); 0 if none."""
        d = np.abs(self.stations - self.pose)
        close = (np.linalg.norm(d[:, :3], axis=1) < tolerance[0]) & (d[:, 3:].max(axis=1) < tolerance[1])
        hits = np.flatnonzero(close)
        return int(hits[0]) + 1 if len(hits) else 0

    def hand_distance(self) -> float:
        """Design pixels from the nearer hand to the chassis."""
        return float(chassis_view(self.pose).distance(self._hands()).min())

    def hands_near_chassis(self, distance: float) -> bool:
        return self.hand_distance() < distance

    def hazard(self) -> bool:
        """A hand is near the chassis or on its way to it: the robot must hold."""
        return self.person.approach in ("reach", "dwell") or self.hands_near_chassis(self.warn_distance)

    def behaviour(self) -> int:
        """What the moment calls for (the labels' ground truth): 0 hold, k move to station k."""
        person = self.person
        if not person.ready or self.hazard():
            return 0
        return 0 if self.at_station() == person.needed_station else person.needed_station

    def _hands(self) -> np.ndarray:
        return np.array([h.pos for h in self.person.hands])

    def _scene(self, moving: bool) -> Scene:
        view = chassis_view(self.pose)
        station = self.at_station(self.profile.comfort)
        return Scene(REST, TRAY_SLOTS, view.mounts(), view.center, station, moving)

    def _render_obs(self) -> np.ndarray:
        p = self.person
        return self.renderer.render(
            chassis_view(self.pose),
            p.installed,
            p.on_tray,
            self._hands(),
            p.held,
            int(self.np_random.integers(len(self.renderer.noise))),
        )

    # -- gymnasium API ------------------------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        options = common.check_reset_options(options, ("start",))
        start = options.get("start", "home")
        if not isinstance(start, str) or start not in STARTS:
            raise ValueError(f"option start must be one of {list(STARTS)}, got {common.short_repr(start)}")
        super().reset(seed=seed)
        self._human_rng = common.episode_human_rng(
            self, seed, self._human_rng if self._human_seeded else None, HUMAN_STREAM
        )
        self._human_seeded = True
        if start == "home":
            self.pose = np.array(HOME)
        else:
            lo, hi = np.array([-0.3, 0.0, 0.05, 0, 0, -90]), np.array([0.15, 0.08, 0.12, 0, 15, 180])
            self.pose = self.np_random.uniform(lo, hi)
        self.renderer.set_lighting(float(self.np_random.uniform(0.94, 1.06)))
        self.robot_moving = False
        self.time_s = 0.0
        self._rewarded = set()
        self._counts = {"waiting_time": 0.0, "safety_violations": 0}
        self.person.reset(self._human_rng, self._scene(False))
        self._obs = self._render_obs()
        self._ended = ""
        return self._obs.copy(), self._info({"phase": self.person.phase}, False, False, False)

    def _move(self, station: int) -> bool:
        """Move toward ``station`` for one step; return whether the chassis moved."""
        delta = self.stations[station - 1] - self.pose
        need = max(
            float(np.linalg.norm(delta[:3])) / self.robot_speed,
            float(np.abs(delta[3:]).max()) / self.robot_turn_speed,
        )
        if need == 0.0:
            return False
        self.pose = (
            self.stations[station - 1].copy() if need <= self.dt else self.pose + delta * (self.dt / need)
        )
        return True

    def step(self, action: Any):
        if self._ended:
            raise common.episode_over(self._ended)
        k = check_action(action, self.n_stations + 1)
        was_moving = self.robot_moving
        moved = self._move(k) if k > 0 else False
        self.robot_moving = moved
        self.time_s += self.dt
        person = self.person
        human = person.step(self._scene(moved), self._human_rng, self.dt)
        violation = moved and self.hands_near_chassis(self.safe_distance)

        station = 0.0
        if human["started_work"] and human["subassembly"] not in self._rewarded:
            self._rewarded.add(human["subassembly"])
            station = 1.0
        waiting = -self.waiting_weight * self.dt if human["waiting"] else 0.0
        safety = -self.safety_penalty if violation else 0.0
        self._counts["waiting_time"] += self.dt if human["waiting"] else 0.0
        self._counts["safety_violations"] += int(violation)
        terminated = person.phase == "done"
        if terminated:
            self._ended = "terminated"
        self._obs = self._render_obs()
        info = self._info(human, moved and not was_moving, was_moving and not moved, violation)
        info.update(reward_station=station, reward_waiting=waiting, reward_safety=safety)
        return self._obs.copy(), station + waiting + safety, terminated, False, info

    def _info(self, human: dict[str, Any], started: bool, stopped: bool, violation: bool) -> dict[str, Any]:
        person = self.person
        done = person.phase == "done"
        return {
            "human": human,
            "behaviour": self.behaviour(),
            "pose": [float(v) for v in self.pose],
            "at_station": self.at_station(),
            "robot_moving": self.robot_moving,
            "robot_started": started,
            "robot_stopped": stopped,
            "time_s": round(self.time_s, 6),
            "cost_safety": float(violation),
            "hand_distance": self.hand_distance(),
            "parts_installed": int(person.installed.sum()),
            "subassemblies_done": sum(all(person.installed[list(p)]) for p in SUBASSEMBLY_PARTS),
            "waiting_time": round(self._counts["waiting_time"], 6),
            "safety_violations": self._counts["safety_violations"],
            "is_success": done and self._counts["safety_violations"] == 0,
        }

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        return self._obs.copy()
