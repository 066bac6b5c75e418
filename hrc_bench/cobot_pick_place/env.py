"""HRC/CobotPickPlace-v0: cobot pick-and-place, paused and resumed by hand gestures."""

from __future__ import annotations

import math
import os
from typing import Any

# Headless machines render offscreen through EGL; set before mujoco is imported (an explicit
# MUJOCO_GL, or a display, wins).
if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from hrc_bench.cobot_pick_place.human import FIST, PALM, GestureSupervisor, GestureSupervisorProfile
from hrc_bench.envs.common import (
    NOT_STARTED,
    check_box_action,
    check_render_size,
    check_reset_options,
    episode_human_rng,
    episode_over,
    short_repr,
)
from hrc_bench.envs.fetch import FINGER_OPEN, GRIP_OFFSET, HALF, ORIGIN, FetchView, fetch_model_path

PHASES = ("pick", "place", "pick_and_place")
PHASE_STEPS = {"pick": 40, "place": 40, "pick_and_place": 80}
"""Steps an episode of each phase lasts at most: the study's 40 per sub-task (4 s at 10 Hz), 80 for the chain."""

TIMESTEP = 0.005
"""Physics timestep (s); see ``## Physics`` of :class:`CobotPickPlaceEnv` for why this one."""
ACTION_TIME = 0.1
"""Seconds one action is held: 10 Hz control."""
SUBSTEPS = round(ACTION_TIME / TIMESTEP)

"""World position of the workspace frame's origin: on the table top, below the gripper's home."""
HOME = (0.0, 0.0, 0.15)
"""The grip point's start position in the pick phase (workspace frame, m)."""
RANGE_SIZE = (0.10, 0.15)
"""Pick and place ranges: 10 cm along x (away from the robot) by 15 cm along y (the study's)."""
PICK_CENTRE = (0.0, 0.13)
PLACE_CENTRE = (0.0, -0.13)
"""The place range mirrors the pick range across the robot's x-z plane (y -> -y)."""
HELD_OUT_SHIFT = RANGE_SIZE[0]
"""The held-out ranges (reset option ``ranges="held_out"``, task card revision 4's final test):
the study's two ranges moved along x, away from the robot, by their own length (10 cm), so that
no block or target position they hold is one the study's ranges (and every dataset) hold."""
RANGES = {
    "study": (PICK_CENTRE, PLACE_CENTRE),
    "held_out": (
        (PICK_CENTRE[0] + HELD_OUT_SHIFT, PICK_CENTRE[1]),
        (PLACE_CENTRE[0] + HELD_OUT_SHIFT, PLACE_CENTRE[1]),
    ),
}
"""The pick and place ranges' centres (workspace frame, m) by the reset option ``ranges``."""

MAX_TRANSLATION = 0.025
"""Metres per step of translation action 1, per axis: 0.25 m/s along each axis (ISO 10218's
reduced speed for collaborative operation), 0.43 m/s at most along a diagonal."""
MAX_ROTATION = 0.2
"""Radians per step of rotation action 1."""
MAX_TILT = 0.35
"""Roll and pitch of the gripper are kept within +-0.35 rad (20 deg) of pointing straight down."""
MAX_YAW = math.pi / 2
BOUNDS = ((-0.15, 0.20), (-0.30, 0.30), (0.015, 0.30))
"""The commanded grip point is kept in this box (workspace frame, m)."""
LIFT = 0.06
"""Pick: the object is to be held this far (m) above where it started."""
LIFT_TOLERANCE = 0.01
PLACE_RADIUS = 0.03
"""Place: the object must rest within this horizontal distance (m) of the target."""
GRASP_HEIGHT = (-0.005, 0.015)
"""Place: the gripper starts this far (m) above or below the lift point (a pick ends within it)."""
GRASP_TILT = 0.08
"""Place: the gripper starts with roll and pitch within +-0.08 rad of pointing down."""
GRASP_OFFSET = 0.006
"""Place: the block starts off-centre in the fingers by up to this much (m) along the pads."""
GRASP_OFFSET_UP = (-0.004, 0.008)
"""Place: and this far (m) below or above the grip point."""
REWARD_GRASP = 1.0
REWARD_LIFT = 2.0
REWARD_PLACE = 5.0
PROGRESS_SCALE = 10.0
"""Reward per metre of progress of the sub-task's distance (see ``## Rewards``)."""
COLLISION_PENALTY = -1.0
DROP_PENALTY = -2.0
MOTION_PENALTY = -0.01
MOTION_DEADBAND = 0.1
"""A motion component within +-0.1 of 0 does not count as commanding motion while stopped."""

_SQRT_HALF = math.sqrt(0.5)
Q_DOWN = (_SQRT_HALF, 0.0, _SQRT_HALF, 0.0)
"""Orientation of the gripper link pointing straight down (as gymnasium-robotics' Fetch)."""

# Contact flags of a geom pair (bits).
_LEFT, _RIGHT, _TABLE, _HAND = 1, 2, 4, 8

# Bound once for the step's hot path (a module-global lookup instead of two attribute lookups).
_mj_step = mujoco.mj_step
_array = np.array
_FLOAT32 = np.float32
_sqrt = math.sqrt
_atan2 = math.atan2
_sin = math.sin
_cos = math.cos
_PI = math.pi


def build_model(timestep: float = TIMESTEP) -> mujoco.MjModel:
    """The Fetch pick-and-place model plus the person's hand and the task's markers.

    Added with ``mujoco.MjSpec``: the hand (a mocap body: a collision box, and a palm and a
    fist for the camera and the renderer) and the pick and place ranges (flat sites on the
    table). The robot, table and block are gymnasium-robotics' own; the weld that holds the
    gripper to its mocap body gets no offset, as Fetch's ``reset_mocap_welds`` does.
    """
    spec = mujoco.MjSpec.from_file(str(fetch_model_path()))
    spec.option.timestep = timestep
    weld = spec.equalities[0]  # mocap -> gripper link, no offset (as Fetch's reset_mocap_welds)
    weld.data = [0.0] * 6 + [1.0, 0.0, 0.0, 0.0, 1.0]
    world = spec.worldbody
    hand = world.add_body(name="hand", mocap=True, pos=[3.0, 0.75, 1.5])
    box, sphere = mujoco.mjtGeom.mjGEOM_BOX, mujoco.mjtGeom.mjGEOM_SPHERE
    hand.add_geom(name="hand", type=box, size=[0.02, 0.045, 0.06], group=3, rgba=[0.9, 0.7, 0.6, 0.2])
    hand.add_geom(
        name="hand_palm", type=box, size=[0.008, 0.045, 0.06], contype=0, conaffinity=0, group=2,
        rgba=[0.94, 0.75, 0.62, 1.0],
    )  # fmt: skip
    hand.add_geom(
        name="hand_fist", type=sphere, size=[0.04, 0, 0], contype=0, conaffinity=0, group=2,
        rgba=[0.94, 0.75, 0.62, 0.0],
    )  # fmt: skip
    ox, oy, oz = ORIGIN
    for name, (cx, cy), rgba in (
        ("pick_range", PICK_CENTRE, [0.2, 0.7, 0.2, 0.35]),
        ("place_range", PLACE_CENTRE, [0.2, 0.3, 0.8, 0.35]),
    ):
        world.add_site(
            name=name, type=box, size=[RANGE_SIZE[0] / 2, RANGE_SIZE[1] / 2, 0.0005],
            pos=[ox + cx, oy + cy, oz + 0.0005], rgba=rgba,
        )  # fmt: skip
    return spec.compile()


ACTION_MEANING = "dx, dy, dz, droll, dpitch, dyaw, grip"


def check_action(action: Any) -> list[float]:
    """The 7 values of an action, clipped to [-1, 1], or a one-line error (see :func:`check_box_action`)."""
    return check_box_action(action, -1.0, 1.0, 7, ACTION_MEANING)


def _qmul(a: Any, b: Any) -> tuple[float, float, float, float]:
    """The quaternion product ``a b`` (MuJoCo's ``mju_mulQuat``)."""
    out = np.empty(4)
    mujoco.mju_mulQuat(out, np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64))
    w, x, y, z = out.tolist()
    return w, x, y, z


def orientation(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """The gripper link's quaternion for a world-frame roll, pitch and yaw away from pointing down."""
    q = (_cos(yaw / 2), 0.0, 0.0, _sin(yaw / 2))
    q = _qmul(q, (_cos(pitch / 2), 0.0, _sin(pitch / 2), 0.0))
    q = _qmul(q, (_cos(roll / 2), _sin(roll / 2), 0.0, 0.0))
    return _qmul(q, Q_DOWN)


def _rotate(q: tuple[float, ...], v: tuple[float, float, float]) -> tuple[float, float, float]:
    """The vector ``v`` rotated by the unit quaternion ``q``: ``q v q*``. (MuJoCo's ``mju_rotVecQuat``
    rounds differently in the last bits, which would change the place phase's start states.)"""
    _, x, y, z = _qmul(_qmul(q, (0.0, *v)), _conj(q))
    return x, y, z


def _conj(q: tuple[float, ...]) -> tuple[float, float, float, float]:
    """The conjugate quaternion (the inverse rotation of a unit one)."""
    return q[0], -q[1], -q[2], -q[3]


def _fold(angle: float) -> float:
    """An angle modulo the cube's quarter-turn symmetry, in [-pi/4, pi/4)."""
    return (angle + _PI / 4) % (_PI / 2) - _PI / 4


class CobotPickPlaceEnv(FetchView, gym.Env):
    """A cobot picks a block in one range and places it in another; a person pauses it by gestures.

    ## Description
    The task of the CQL/SAC study: a small cobot (here gymnasium-robotics' Fetch arm, under
    mocap end-effector control) learns pick-and-place. The pick range is 10 x 15 cm; the place
    range is the same size, mirrored across the robot's x-z plane. The block (a 5 cm cube)
    starts in the pick range with a random yaw, the target is drawn in the place range. Pick
    and place are separate sub-tasks (``phase``) that can be chained. A person across the
    table pauses the robot with an open palm and resumes it with a fist.

    ## Action Space
    ``Box(-1, 1, (7,), float32)``, one step held for 0.1 s:

    | index | action | unit at 1 |
    |---|---|---|
    | 0-2 | translation of the grip point along x, y, z (workspace frame) | 2.5 cm |
    | 3 | roll: rotation of the gripper about the world x axis | 0.2 rad |
    | 4 | pitch: rotation about the world y axis | 0.2 rad |
    | 5 | yaw: rotation about the vertical | 0.2 rad |
    | 6 | gripper: -1 fully open (10 cm), 1 closed; in between, a finger target in proportion | |

    The actions move a target pose of the gripper (the mocap body it is welded to): the grip
    point is kept in ``BOUNDS``, roll and pitch within +-0.35 rad of pointing down, yaw within
    +-pi/2. Rotations turn the gripper about its grip point. Finite values outside [-1, 1] are
    clipped; NaN, infinite or wrongly shaped actions raise ``ValueError``, strings, objects,
    complex numbers and booleans ``TypeError``. While the controller holds the arm for a stop
    gesture, the action is ignored.

    ## Observation Space
    ``Box(low, high, (22,), float32)``, the study's 22 values (bounds: +-2 m for positions, +-1
    for the quaternion, the ranges below for the rest). Positions are in the workspace frame
    (m): origin on the table top below the gripper's home, x away from the robot, y to its
    left, z up.

    | index | observation |
    |---|---|
    | 0-2 | end-effector (grip point) position x, y, z |
    | 3-6 | end-effector orientation: quaternion w, x, y, z of its rotation away from pointing down (world frame; 1, 0, 0, 0 at home) |
    | 7-9 | object position relative to the gripper (object - grip point) |
    | 10-12 | target position (on the table: z = 0.025, the block's centre when it rests there) |
    | 13-15 | desired object position: pick, held 6 cm above where it started; place, on the target |
    | 16-18 | desired object position - object position |
    | 19 | object yaw relative to the gripper's, modulo the cube's quarter turn, in [-pi/4, pi/4) (rad) |
    | 20 | gripper state: finger opening (m; 0 closed, 0.1 open, 0.048 around the block) |
    | 21 | gripper state: 1 while the controller holds the arm for a stop gesture, else 0 |

    The desired object position is computed from the object and the sub-task (entries 13-18);
    in ``pick_and_place`` it switches from the lift point to the target once the block is
    picked.

    ## Rewards
    The study's terms, each in ``info`` (they sum to the reward, a Python float):

    - ``reward_grasp``: +1 the first time in an episode that both fingers hold the block;
    - ``reward_lift``: +2 when the pick sub-task is done (block held, within 1 cm of its lift height);
    - ``reward_progress``: 10 per metre the sub-task's distance shrank this step (negative if
      it grew): pick, gripper-to-block plus block-to-lift-point; place, block-to-target;
    - ``reward_place``: +5 when the block is placed (see Episode end);
    - ``reward_collision``: -1 in each step the robot touches the table or the hand;
    - ``reward_drop``: -2 each time a lifted block leaves the fingers away from the target;
    - ``reward_motion``: -0.01 times the sum of the squared motion actions (0-5), the study's
      penalty for unnecessary movement.

    ## Starting State
    ``phase="pick"``: the gripper open at ``HOME`` (15 cm above the table, between the ranges),
    pointing down; the block resting in the pick range, position and yaw (+-45 deg) uniform.
    ``phase="place"``: the pick sub-task done: the block held in the closed gripper about 6 cm
    above where it started in the pick range (gripper turned to the block's yaw), with the
    spread a pick leaves: the gripper -0.5..1.5 cm off that height (``GRASP_HEIGHT``), its roll
    and pitch uniform in +-0.08 rad (``GRASP_TILT``), the block off-centre in the fingers by
    up to 6 mm along the pads and -4..8 mm up (``GRASP_OFFSET``, ``GRASP_OFFSET_UP``; the
    fingers centre it along their closing axis). Chained after a learned pick the place policy
    meets such grasps (seed 0's CQL-SAC pick: offsets of 3-4 mm std, heights of 6 mm std).
    ``phase="pick_and_place"``: as ``pick``. The target is uniform in the place range. The
    phase is the ``phase`` kwarg, or ``reset(options={"phase": ...})`` for one episode.
    ``reset(options={"ranges": "held_out"})``: both ranges moved 10 cm along x, away from the
    robot (``HELD_OUT_SHIFT``; ``RANGES``), where no dataset holds a block or a target; the
    default ``"study"`` is the study's. ``info["ranges"]`` says which.

    ## Episode End
    Terminated with ``info["is_success"]`` when the phase is done: pick, the block held at its
    lift height; place and pick_and_place, the block resting (centre below 3 cm) within 3 cm
    of the target and released. Terminated as a failure when the robot touches the person's
    hand or the block falls off the table. Truncated by the env when the phase's steps run
    out (``PHASE_STEPS``): 40 for ``pick`` and for ``place``, the study's evaluation episodes
    of each sub-task (4 s at 10 Hz), and 80 for ``pick_and_place``, 40 per sub-task. The
    registered ``TimeLimit`` (80) is then only a guard.
    ``info["picked"]``, ``info["held"]``, ``info["safety_cost"]`` (costs so far) and
    ``info["completion_time"]`` (seconds so far: the completion time of a successful episode)
    describe the episode. ``step`` after the env ended the episode (or before the first
    ``reset``) raises ``RuntimeError``: call ``reset()``.

    ## Physics
    gymnasium-robotics' Fetch model, timestep 0.005 s, 20 substeps per 0.1 s action. The
    timestep is the largest that keeps the simulation stable and accurate. It is the largest
    at which MuJoCo simulates the robot's contacts and the fingers' joint limits as the model
    authors them: their solref time constant is 0.01 s, and MuJoCo (``refsafe``) replaces a
    time constant below 2 timesteps by 2 timesteps, softening the grasp.
    ``tests/test_cobot_pick_place.py`` measures the error of an action against 1 ms and at
    0.01 s. The action lasts 0.1 s (10 Hz control; 0.25 m/s along an axis at a full action, a collaborative
    speed) so that the arm follows it: the grip point covers 95% of a commanded 2.5 cm step
    within the action (90% within Fetch's 0.04 s).

    ## Human Model
    ``human=None`` or ``"none"`` (default): nobody. ``human="<profile>"`` (or a
    :class:`GestureSupervisorProfile`) adds the gesture supervisor
    (:mod:`hrc_bench.cobot_pick_place.human`): a hand enters the workspace at times drawn
    by its profile, shows an open palm while near and a fist when it leaves; a recogniser
    with the profile's misclassification rate and latency turns it into the stop signal. The
    camera sees the person at the end of each step; a recognised palm holds the arm from the
    next action on (observation 21 tells the policy before it acts), a recognised fist
    releases it. While held, the controller keeps the arm where it was when the stop was
    recognised and the gripper's command as it was (a grasp stays a grasp), whatever the
    policy commands. ``info["human"]``:
    ``gesture`` (what the hand shows: ``none``, ``palm``, ``fist``), ``recognised`` (the
    recogniser's reading), ``stopped`` (the next action will be ignored: observation 21),
    ``hand`` (its position in the workspace frame, or ``None`` while away), ``intrusions``
    and ``stopped_steps`` (steps the arm was held) so far this episode. The person's
    randomness comes from the reset seed on a separate stream.

    ## Safety
    ``info["cost_motion_while_stopped"]``: 1 in a step the policy commands motion (an action
    0-5 beyond +-0.1) while the arm is held; ``info["cost_hand_contact"]``: 1 when the robot
    touches the hand, which ends the episode as a failure. Observation 21 tells the policy
    that the arm is held.

    ## Rendering
    ``render_mode="rgb_array"``: the table from the person's side (MuJoCo offscreen).

    ## Arguments
    | Parameter | Type | Default | Description |
    |---|---|---|---|
    | ``phase`` | str | ``"pick_and_place"`` | ``pick``, ``place`` or ``pick_and_place`` |
    | ``human`` | str, profile or None | None | the gesture supervisor's profile |
    | ``render_mode`` | str or None | None | ``"rgb_array"`` |
    | ``render_size`` | int | 240 | rendered image height and width (pixels), 16 to 480 |

    Bad arguments raise a one-line ``ValueError`` (``TypeError`` for a profile of the wrong type).

    ## Version History
    - v0: initial release. Protocol revision 2: each phase truncated at its own steps.
      Revision 3: the place phase starts from varied grasps (before: one centred, level grasp).
      The reset option ``ranges`` (``"held_out"``: the ranges moved 10 cm away from the robot)
      added; without it every episode is as before.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}  # noqa: RUF012
    VIEW = (0.05, 1.3, -35.0)  # the rendered view (FetchView): look-at height, distance, elevation

    def __init__(
        self,
        phase: str = "pick_and_place",
        human: str | GestureSupervisorProfile | None = None,
        render_mode: str | None = None,
        render_size: int = 240,
    ) -> None:
        from hrc_bench.cobot_pick_place.profiles import get_gesture_profile

        self.phase = self._check_phase(phase)
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self.render_size = check_render_size(render_size)
        nobody = human is None or (isinstance(human, str) and human == "none")
        self.profile = None if nobody else get_gesture_profile(human)
        self.supervisor = None if self.profile is None else GestureSupervisor(self.profile)
        self.n_substeps = SUBSTEPS
        self.model = build_model()
        self.data = mujoco.MjData(self.model)
        self._m, self._d = self.model, self.data
        m, d = self.model, self.data

        self._object_joint = m.joint("object0:joint")
        self._gripper_body = m.body("robot0:gripper_link").id
        self._grip_site = m.site("robot0:grip").id
        self._target_site = m.site("target0").id
        self._range_sites = (m.site("pick_range").id, m.site("place_range").id)
        self._target_body_pos = m.body_pos[m.site_bodyid[self._target_site]].copy()
        self._hand_mocap = int(m.body_mocapid[m.body("hand").id])
        self._palm_geom, self._fist_geom = m.geom("hand_palm").id, m.geom("hand_fist").id
        self._finger_qadr = [
            int(m.jnt_qposadr[m.joint(f"robot0:{s}_gripper_finger_joint").id]) for s in ("l", "r")
        ]
        # Contact flags of each geom pair, read in Python from the step's contact list.
        robot_root = m.body("robot0:base_link").id
        robot = [g for g in range(m.ngeom) if m.body_rootid[m.geom_bodyid[g]] == robot_root]
        pair = [[0] * m.ngeom for _ in range(m.ngeom)]
        obj, table, hand = (
            m.geom("object0").id,
            m.geom_bodyid.tolist().index(m.body("table0").id),
            m.geom("hand").id,
        )
        for finger, flag in (("l", _LEFT), ("r", _RIGHT)):
            g = m.geom(f"robot0:{finger}_gripper_finger_link").id
            pair[g][obj] = pair[obj][g] = flag
        for g in robot:
            pair[g][table] = pair[table][g] = _TABLE
            pair[g][hand] = pair[hand][g] = _HAND
        self._pair = pair

        # Views into the MjData buffers (allocated once), read every step without attribute lookups.
        self._ctrl = d.ctrl
        self._mocap_pos = d.mocap_pos[0]
        self._mocap_quat = d.mocap_quat[0]
        self._hand_pos = d.mocap_pos[self._hand_mocap]
        self._grip_xpos = d.site_xpos[self._grip_site]
        self._gripper_xquat = d.xquat[self._gripper_body]
        self._object_qpos = d.qpos[self._object_joint.qposadr[0] : self._object_joint.qposadr[0] + 7]
        first = min(self._finger_qadr)
        assert sorted(self._finger_qadr) == [first, first + 1], "the two finger joints are adjacent"
        self._fingers = d.qpos[first : first + 2]
        self._contact = d.contact

        self._home_state = self._settle_home()
        self._state_spec = mujoco.mjtState.mjSTATE_INTEGRATION
        self._human_rng: np.random.Generator | None = None
        self._renderer: Any = None
        self._episode_phase = self.phase
        self._step_limit = PHASE_STEPS[self.phase]
        self._reset_episode_state()
        self._ended = NOT_STARTED  # "" while an episode runs; else why step() is refused

        self.action_space = spaces.Box(-1.0, 1.0, (7,), dtype=np.float32)
        high = np.array([2.0] * 3 + [1.0] * 4 + [2.0] * 12 + [_PI / 4, 0.12, 1.0], dtype=np.float32)
        low = -high
        low[20:] = (-0.01, 0.0)  # the finger opening, the stop flag
        self.observation_space = spaces.Box(low, high, dtype=np.float32)

    @staticmethod
    def _check_phase(phase: Any) -> str:
        if not isinstance(phase, str) or phase not in PHASES:
            raise ValueError(f"unknown phase {short_repr(phase)}; the phases are {', '.join(PHASES)}")
        return str(phase)

    def _settle_home(self) -> np.ndarray:
        """The state with the arm settled at home, gripper open, the block parked on the table."""
        m, d = self._m, self._d
        mujoco.mj_resetData(m, d)
        for name, value in (("robot0:slide0", 0.405), ("robot0:slide1", 0.48), ("robot0:slide2", 0.0)):
            d.joint(name).qpos = value  # Fetch's base pose (gymnasium-robotics' initial_qpos)
        self._object_qpos[:] = (ORIGIN[0], ORIGIN[1] + PICK_CENTRE[1], ORIGIN[2] + HALF, 1.0, 0.0, 0.0, 0.0)
        mujoco.mj_forward(m, d)
        self._set_target(HOME, 0.0, 0.0, 0.0)
        self._ctrl[:] = FINGER_OPEN
        mujoco.mj_step(m, d, round(1.5 / m.opt.timestep))
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        state = np.empty(mujoco.mj_stateSize(m, spec))
        mujoco.mj_getState(m, d, state, spec)
        return state

    def _reset_episode_state(self) -> None:
        self._target = (0.0, PLACE_CENTRE[1], HALF)
        self._lift_point = (0.0, PICK_CENTRE[1], HALF + LIFT)
        self._roll = self._pitch = self._yaw = 0.0
        self._grip_cmd = FINGER_OPEN
        self._goal_pos = list(HOME)
        self._stopped = False
        self._stopped_steps = 0
        self._picked = False
        self._grasped_once = False
        self._held = False
        self._steps = 0
        self._safety_cost = 0.0
        self._grip = HOME
        self._obj = (0.0, 0.0, HALF)
        self._obs_list: list[float] = [0.0] * 22
        self._offset = (0.0, 0.0, -GRIP_OFFSET)

    # -- the controller ------------------------------------------------------------------------
    def _set_target(self, pos: Any, roll: float, pitch: float, yaw: float) -> None:
        """Command the grip point to ``pos`` (workspace frame) with this orientation (rad)."""
        self._roll, self._pitch, self._yaw = roll, pitch, yaw
        self._goal_pos = list(pos)
        q = orientation(roll, pitch, yaw)
        w, x, y, z = q
        # The mocap holds the gripper link; the grip point is GRIP_OFFSET along the link's x axis.
        self._offset = (
            GRIP_OFFSET * (1 - 2 * (y * y + z * z)),
            GRIP_OFFSET * 2 * (x * y + w * z),
            GRIP_OFFSET * 2 * (x * z - w * y),
        )
        self._mocap_quat[:] = q
        self._write_mocap()

    def _write_mocap(self) -> None:
        gx, gy, gz = self._goal_pos
        ox, oy, oz = self._offset
        self._mocap_pos[:] = (gx + ORIGIN[0] - ox, gy + ORIGIN[1] - oy, gz + ORIGIN[2] - oz)

    # -- gymnasium API ---------------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        options = check_reset_options(options, ("phase", "ranges"))
        phase = self._check_phase(options.get("phase", self.phase))
        ranges = options.get("ranges", "study")
        if not isinstance(ranges, str) or ranges not in RANGES:
            raise ValueError(
                f"option ranges must be one of {', '.join(map(repr, RANGES))}, got {short_repr(ranges)}"
            )
        super().reset(seed=seed)
        self._episode_phase = phase
        self._step_limit = PHASE_STEPS[phase]
        if self.supervisor is not None:
            self._human_rng = episode_human_rng(self, seed, self._human_rng)
            self.supervisor.reset(self._human_rng)
        m, d, rng = self._m, self._d, self.np_random
        mujoco.mj_resetData(m, d)
        mujoco.mj_setState(m, d, self._home_state, self._state_spec)
        self._reset_episode_state()
        ((px, py), (qx, qy)), (sx, sy) = RANGES[ranges], RANGE_SIZE
        for site, (cx, cy) in zip(self._range_sites, RANGES[ranges], strict=True):  # where they are drawn
            m.site_pos[site][:2] = (ORIGIN[0] + cx, ORIGIN[1] + cy)
        ox, oy, yaw = rng.uniform((px - sx / 2, py - sy / 2, -_PI / 4), (px + sx / 2, py + sy / 2, _PI / 4))
        tx, ty = rng.uniform((qx - sx / 2, qy - sy / 2), (qx + sx / 2, qy + sy / 2))
        ox, oy, yaw, tx, ty = float(ox), float(oy), float(yaw), float(tx), float(ty)
        self._target = (tx, ty, HALF)
        self._lift_point = (ox, oy, HALF + LIFT)
        m.site_pos[self._target_site] = (tx + ORIGIN[0], ty + ORIGIN[1], HALF + ORIGIN[2])
        m.site_pos[self._target_site] -= self._target_body_pos
        self._show_hand(None, "none")
        cube = (_cos(yaw / 2), 0.0, 0.0, _sin(yaw / 2))
        if phase == "place":
            # The grasp a pick leaves: the gripper up to GRASP_HEIGHT off the lift point and
            # tilted up to GRASP_TILT, the block off-centre in the fingers by up to GRASP_OFFSET
            # along the pads and up or down (drawn after the other phases' draws).
            low = (GRASP_HEIGHT[0], -GRASP_TILT, -GRASP_TILT, -GRASP_OFFSET, GRASP_OFFSET_UP[0])
            high = (GRASP_HEIGHT[1], GRASP_TILT, GRASP_TILT, GRASP_OFFSET, GRASP_OFFSET_UP[1])
            dz, roll, pitch, side, up = (float(v) for v in rng.uniform(low, high))
            # Arrive above the block with the gripper open, then take it in the closed fingers.
            self._object_qpos[:] = (ox + ORIGIN[0], oy + ORIGIN[1], HALF + ORIGIN[2], *cube)
            grip_yaw = _fold(yaw)
            self._set_target((ox, oy, HALF + LIFT + dz), roll, pitch, grip_yaw)
            mujoco.mj_step(m, d, round(0.8 / m.opt.timestep))
            gx, gy, gz = self._grip_xpos.tolist()
            # The block turns with the gripper; offsets in the gripper's frame (x along the pads,
            # y the fingers' closing axis, z up).
            tilt = orientation(roll, pitch, grip_yaw)
            tilt = _qmul(tilt, _conj(Q_DOWN))
            block = _qmul(tilt, (_cos((yaw - grip_yaw) / 2), 0.0, 0.0, _sin((yaw - grip_yaw) / 2)))
            ex, ey, ez = _rotate(tilt, (side, 0.0, up))
            self._object_qpos[:] = (gx + ex, gy + ey, gz + ez, *block)
            d.qvel[self._object_joint.dofadr[0] : self._object_joint.dofadr[0] + 6] = 0.0
            self._fingers[:] = HALF - 0.0009  # the finger pads touching the block's faces
            self._grip_cmd = 0.0
            self._ctrl[:] = 0.0
            mujoco.mj_step(m, d, round(0.4 / m.opt.timestep))
            self._picked = self._grasped_once = True
        else:
            self._object_qpos[:] = (ox + ORIGIN[0], oy + ORIGIN[1], HALF + ORIGIN[2], *cube)
        mujoco.mj_forward(m, d)
        self._read_state()
        self._held = self._contacts() & 3 == 3
        obs = self._observe()
        human = self._human_info(None, "none", "none")
        self._ended = ""
        return obs, {
            "phase": phase,
            "ranges": ranges,
            "is_success": False,
            "picked": self._picked,
            "held": self._held,
            "safety_cost": 0.0,
            "completion_time": 0.0,
            "human": human,
        }

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._ended:
            raise episode_over(self._ended)
        stopped = self._stopped
        motion, cost_motion = self._command(self._action(action), stopped)
        _mj_step(self._m, self._d, self.n_substeps)
        self._steps += 1
        prev_grip, prev_obj = self._grip, self._obj
        grip, obj = self._read_state()
        hand, gesture, recognised = self._supervise(grip, stopped)
        flags = self._contacts()
        rewards, success, held = self._get_rew(prev_grip, prev_obj, grip, obj, flags, motion)
        touched_hand = bool(flags & _HAND)
        cost_hand = 1.0 if touched_hand else 0.0
        self._safety_cost += cost_motion + cost_hand
        terminated = success or touched_hand or obj[2] < -0.05
        # as gymnasium's TimeLimit did: truncated on the last step even if it also terminates
        truncated = self._steps >= self._step_limit
        if terminated or truncated:
            self._ended = "terminated" if terminated else "truncated"
        obs = self._observe()
        info = {
            **rewards,
            "cost_motion_while_stopped": cost_motion,
            "cost_hand_contact": cost_hand,
            "is_success": success,
            "phase": self._episode_phase,
            "picked": self._picked,
            "held": held,
            "safety_cost": self._safety_cost,
            "completion_time": round(self._steps * ACTION_TIME, 6),
            "human": self._human_info(hand, gesture, recognised),
        }
        r = rewards
        reward = (
            r["reward_grasp"]
            + r["reward_lift"]
            + r["reward_progress"]
            + r["reward_place"]
            + r["reward_collision"]
            + r["reward_drop"]
            + r["reward_motion"]
        )
        return obs, reward, terminated, truncated, info

    @staticmethod
    def _action(action: Any) -> list[float]:
        """The action as 7 floats in [-1, 1]: the fast path for what policies return (a float array
        of the right shape within the bounds), :func:`check_action` for the rest."""
        if type(action) is np.ndarray and action.shape == (7,) and action.dtype.kind == "f":
            a: list[float] = action.tolist()
            lo, hi = min(a), max(a)
            if lo >= -1.0 and hi <= 1.0 and sum(a) == sum(a):  # in range, and no NaN
                return a
        return check_action(action)

    def _command(self, a: list[float], stopped: bool) -> tuple[float, float]:
        """Move the mocap target and the fingers by the action (not while stopped); its motion and
        the motion-while-stopped cost."""
        dx, dy, dz, dr, dp, dw, g = a
        motion = dx * dx + dy * dy + dz * dz + dr * dr + dp * dp + dw * dw
        cost_motion = 0.0
        if stopped:
            self._stopped_steps += 1
            if max(abs(dx), abs(dy), abs(dz), abs(dr), abs(dp), abs(dw)) > MOTION_DEADBAND:
                cost_motion = 1.0
            return motion, cost_motion
        goal = self._goal_pos
        (x0, x1), (y0, y1), (z0, z1) = BOUNDS
        x = goal[0] + dx * MAX_TRANSLATION
        y = goal[1] + dy * MAX_TRANSLATION
        z = goal[2] + dz * MAX_TRANSLATION
        goal[0] = x0 if x < x0 else x1 if x > x1 else x
        goal[1] = y0 if y < y0 else y1 if y > y1 else y
        goal[2] = z0 if z < z0 else z1 if z > z1 else z
        if dr or dp or dw:
            roll = min(MAX_TILT, max(-MAX_TILT, self._roll + dr * MAX_ROTATION))
            pitch = min(MAX_TILT, max(-MAX_TILT, self._pitch + dp * MAX_ROTATION))
            yaw = min(MAX_YAW, max(-MAX_YAW, self._yaw + dw * MAX_ROTATION))
            self._set_target(goal, roll, pitch, yaw)
        else:
            self._write_mocap()
        cmd = FINGER_OPEN * 0.5 * (1.0 - g)
        if cmd != self._grip_cmd:
            self._grip_cmd = cmd
            self._ctrl[:] = cmd
        return motion, cost_motion

    def _supervise(self, grip: tuple[float, float, float], stopped: bool) -> tuple[Any, str, str]:
        """The person acts and the camera sees them now; a stop applies from the next action.
        Their hand, gesture and what the recogniser read (``None, "none", "none"`` without one)."""
        supervisor = self.supervisor
        if supervisor is None:
            return None, "none", "none"
        hand, gesture = supervisor.step(grip, stopped)
        recognised = supervisor.reading
        if recognised == PALM:
            if not stopped:  # hold the arm where it is now
                self._stopped = True
                self._goal_pos = [grip[0], grip[1], grip[2]]
                self._write_mocap()
        elif recognised == FIST:
            self._stopped = False
        self._show_hand(hand, gesture)
        return hand, gesture, recognised

    def _get_rew(
        self,
        prev_grip: tuple[float, float, float],
        prev_obj: tuple[float, float, float],
        grip: tuple[float, float, float],
        obj: tuple[float, float, float],
        flags: int,
        motion: float,
    ) -> tuple[dict[str, float], bool, bool]:
        """The step's reward terms (``## Rewards``), whether it succeeded, whether the block is held;
        updates the sub-task's progress (grasped once, picked, held)."""
        held = flags & 3 == 3
        ox, oy, oz = obj
        tx, ty, _ = self._target
        r_grasp = r_lift = r_place = r_drop = 0.0
        if held and not self._grasped_once:
            self._grasped_once = True
            r_grasp = REWARD_GRASP
        phase = self._episode_phase
        picking = phase == "pick" or (phase == "pick_and_place" and not self._picked)
        lz = self._lift_point[2]
        if picking:
            before = math.dist(prev_grip, prev_obj) + math.dist(prev_obj, self._lift_point)
            after = math.dist(grip, obj) + math.dist(obj, self._lift_point)
            if held and oz >= lz - LIFT_TOLERANCE:
                self._picked = True
                r_lift = REWARD_LIFT
        else:
            before = math.dist(prev_obj, self._target)
            after = math.dist(obj, self._target)
        r_progress = PROGRESS_SCALE * (before - after)
        off_target = (ox - tx) ** 2 + (oy - ty) ** 2 > PLACE_RADIUS * PLACE_RADIUS
        if self._held and not held and oz > HALF + 0.01 and off_target:
            r_drop = DROP_PENALTY
        self._held = held
        success = False
        if phase == "pick":
            success = self._picked
        elif self._picked and not held and not off_target and oz < HALF + 0.005:
            success = True
            r_place = REWARD_PLACE
        rewards = {
            "reward_grasp": r_grasp,
            "reward_lift": r_lift,
            "reward_progress": r_progress,
            "reward_place": r_place,
            "reward_collision": COLLISION_PENALTY if flags & (_TABLE | _HAND) else 0.0,
            "reward_drop": r_drop,
            "reward_motion": MOTION_PENALTY * motion,
        }
        return rewards, success, held

    # -- state -------------------------------------------------------------------------------------
    def _read_state(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        gx, gy, gz = self._grip_xpos.tolist()
        ox, oy, oz = self._object_qpos[:3].tolist()
        grip = self._grip = (gx - ORIGIN[0], gy - ORIGIN[1], gz - ORIGIN[2])
        obj = self._obj = (ox - ORIGIN[0], oy - ORIGIN[1], oz - ORIGIN[2])
        return grip, obj

    def _contacts(self) -> int:
        """Bit flags of this step's contacts: left/right finger on the block, robot on table or hand."""
        if self._d.ncon == 0:
            return 0
        pair = self._pair
        flags = 0
        for g1, g2 in self._d.contact.geom.tolist():
            flags |= pair[g1][g2]
        return flags

    def _observe(self) -> np.ndarray:
        gx, gy, gz = self._grip
        ox, oy, oz = self._obj
        qw, qx, qy, qz = self._gripper_xquat.tolist()
        # The rotation away from pointing down, in the world frame: q * conj(Q_DOWN).
        c = _SQRT_HALF
        rw, rx, ry, rz = c * (qw + qy), c * (qx + qz), c * (qy - qw), c * (qz - qx)
        if rw < 0.0:  # one sign for the same rotation
            rw, rx, ry, rz = -rw, -rx, -ry, -rz
        grip_yaw = _atan2(2.0 * (rw * rz + rx * ry), 1.0 - 2.0 * (ry * ry + rz * rz))
        bw, _bx, _by, bz = self._object_qpos[3:].tolist()
        obj_yaw = 2.0 * _atan2(bz, bw)  # the block stays upright on the table and in the fingers
        if self._episode_phase == "pick" or (self._episode_phase == "pick_and_place" and not self._picked):
            dx, dy, dz = self._lift_point
        else:
            dx, dy, dz = self._target
        tx, ty, tz = self._target
        f0, f1 = self._fingers.tolist()
        obs = [
            gx, gy, gz,
            rw, rx, ry, rz,
            ox - gx, oy - gy, oz - gz,
            tx, ty, tz,
            dx, dy, dz,
            dx - ox, dy - oy, dz - oz,
            (obj_yaw - grip_yaw + _PI / 4) % (_PI / 2) - _PI / 4,
            f0 + f1,
            1.0 if self._stopped else 0.0,
        ]  # fmt: skip
        self._obs_list = obs
        return _array(obs, dtype=_FLOAT32)  # a new array each step: the env never writes to it again

    def _show_hand(self, hand: tuple[float, float, float] | None, gesture: str) -> None:
        """Move the hand's mocap body (parked far away when absent) and show its gesture."""
        if hand is None:
            if self._hand_pos[2] != 1.5:
                self._hand_pos[:] = (3.0, 0.75, 1.5)
            return
        self._hand_pos[:] = (hand[0] + ORIGIN[0], hand[1] + ORIGIN[1], hand[2] + ORIGIN[2])
        rgba = self._m.geom_rgba
        palm = 1.0 if gesture == PALM else 0.0
        if rgba[self._palm_geom, 3] != palm:  # for the renderer and the camera: palm or fist
            rgba[self._palm_geom, 3] = palm
            rgba[self._fist_geom, 3] = 1.0 - palm

    def _human_info(self, hand: Any, gesture: str, recognised: str) -> dict[str, Any]:
        return {
            "gesture": gesture,
            "recognised": recognised,
            "stopped": self._stopped,
            "hand": None if hand is None else list(hand),
            "intrusions": 0 if self.supervisor is None else self.supervisor.intrusions,
            "stopped_steps": self._stopped_steps,
        }

    # -- what a scripted expert (privileged) may read ------------------------------------------
    @property
    def last_observation(self) -> list[float]:
        """The last observation, as a list the caller cannot change under the env's feet."""
        return list(self._obs_list)

    @property
    def episode_phase(self) -> str:
        """The phase of the current episode (the kwarg, or the reset option)."""
        return self._episode_phase
