"""HRC/TeleopAssist-v0: shared-control teleoperation; operator and agent commands fused by a Kalman filter."""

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

from hrc_bench.envs.common import (
    NOT_STARTED,
    check_box_action,
    check_range,
    check_render_size,
    check_reset_options,
    episode_human_rng,
    episode_over,
    short_repr,
)
from hrc_bench.envs.fetch import FINGER_OPEN, GRIP_OFFSET, HALF, ORIGIN, FetchView, fetch_model_path
from hrc_bench.teleop_assist.fusion import ConsensusRule, KalmanFusion, PerformanceRule
from hrc_bench.teleop_assist.human import WORKSPACE, TeleopPartner, TeleopPartnerProfile

TASKS = ("reach", "pick_and_place")
CONTROLS = ("agent", "human", "human_agent", "human_human")
REWARD_TYPES = ("sparse", "dense")

TIMESTEP = 0.005
"""Physics timestep (s); see ``## Physics`` of :class:`TeleopAssistEnv` for why this one."""
ACTION_TIME = 0.1
"""Seconds one step is held: 10 Hz control."""
SUBSTEPS = round(ACTION_TIME / TIMESTEP)

TIME_LIMITS = {"reach": 13.0, "pick_and_place": 30.0}
"""The study's time limits (s): 130 and 300 steps at 10 Hz."""
MAX_TIME_LIMIT = 3600.0
"""The longest ``time_limit`` the env takes (s): an hour of teleoperation."""
THRESHOLD = 0.05
"""Success distance (m): the gripper from the ball's centre (reach), the cube from the target."""

"""World position of the task frame's origin: on the table top at the workspace's centre."""
START = (0.0, 0.0, 0.20)
"""The grip point's start: 20 cm above the table, over the workspace's centre (task frame, m)."""
BALL_RADIUS = 0.02
BALL_HEIGHTS = {
    "table": (BALL_RADIUS, BALL_RADIUS),
    "raised": (BALL_RADIUS + THRESHOLD, START[2] - THRESHOLD),
}
"""Reach: the ball centre's height range (m) by the reset option ``ball``. ``"table"`` (the default,
the study's and every training episode's): resting on the table. ``"raised"`` (the task card's
final test from revision 2): held up, uniform from the success distance above the resting height
(so no raised ball is within reach of a point that touches a resting one straight above it) to
the success distance below the gripper's start (so no episode starts in reach of it vertically)."""
MAX_STEP = 0.025
"""Metres per step of agent action 1, per axis (0.25 m/s)."""
LIFT_CLEARANCE = 0.01
"""Pick-and-place: the cube counts as lifted when its centre is this far above resting (m)."""
TARGET_HEIGHT = (HALF + 0.06, 0.17)
"""Range of the target's centre height (m): it is in the air, so a cube within 5 cm of it is lifted."""

_LEFT, _RIGHT = 1, 2

_mj_step = mujoco.mj_step
_array = np.array
_FLOAT32 = np.float32
_sqrt = math.sqrt
(_X0, _X1), (_Y0, _Y1), (_Z0, _Z1) = WORKSPACE


def build_model(task: str = "reach", timestep: float = TIMESTEP) -> mujoco.MjModel:
    """gymnasium-robotics' Fetch pick-and-place model with the task's ball or cube and target.

    Reach: the cube is removed and a red ball (a site: the gripper passes through it, as the
    study's marker) marks the goal. Pick-and-place: Fetch's own cube, and its target site
    coloured green. The weld that holds the gripper to its mocap body gets no offset, as
    Fetch's ``reset_mocap_welds`` does.
    """
    spec = mujoco.MjSpec.from_file(str(fetch_model_path()))
    spec.option.timestep = timestep
    weld = spec.equalities[0]
    weld.data = [0.0] * 6 + [1.0, 0.0, 0.0, 0.0, 1.0]
    if task == "reach":
        spec.delete(spec.body("object0"))
        spec.worldbody.add_site(
            name="ball", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[BALL_RADIUS, 0, 0],
            pos=[ORIGIN[0], ORIGIN[1], ORIGIN[2] + BALL_RADIUS], rgba=[0.9, 0.1, 0.1, 1.0],
        )  # fmt: skip
    spec.site("target0").rgba = [0.1, 0.8, 0.2, 0.35]
    return spec.compile()


def check_action(action: Any) -> list[float]:
    """The 4 values of an action, clipped to [-1, 1], or a one-line error (see :func:`check_box_action`)."""
    return check_box_action(action, -1.0, 1.0, 4, "dx, dy, dz, grip")


def _clip(x: float, y: float, z: float) -> tuple[float, float, float]:
    return (
        _X0 if x < _X0 else _X1 if x > _X1 else x,
        _Y0 if y < _Y0 else _Y1 if y > _Y1 else y,
        _Z0 if z < _Z0 else _Z1 if z > _Z1 else z,
    )


def _partners(human: Any, control: str) -> tuple[TeleopPartnerProfile, ...]:
    from hrc_bench.teleop_assist.profiles import get_teleop_profile

    if control == "agent":
        return ()
    names = ["novice"] if human is None or (isinstance(human, str) and human == "none") else human
    if isinstance(names, (str, TeleopPartnerProfile)):
        names = [names]
    if not isinstance(names, (list, tuple)):
        raise TypeError(
            f"human must be a teleop partner profile name, a TeleopPartnerProfile, or a list of them, "
            f"got {short_repr(human)} of type {type(human).__name__}"
        )
    names = list(names)
    need = 2 if control == "human_human" else 1
    if len(names) == 1:
        names = names * need
    if len(names) != need:
        raise ValueError(
            f"control={control!r} takes {need} partner profile(s), got {len(names)}: pass human=NAME "
            + ("or human=(NAME, NAME)" if need == 2 else "")
        )
    return tuple(get_teleop_profile(n) for n in names)


class TeleopAssistEnv(FetchView, gym.Env):
    """A robot arm teleoperated in shared control: an operator's and an agent's commands fused by a Kalman filter.

    ## Description
    The task of the TQC study: a (novice) operator and an agent each command the robot's
    Cartesian position; a Kalman filter fuses the two commands, weighting each by its recent
    performance, before they reach the robot. Here the robot is gymnasium-robotics' Fetch arm
    under mocap position control, in a 30 x 30 x 20 cm workspace on its table; the gripper
    starts 20 cm above the table at the workspace's centre, pointing down. ``task="reach"``:
    bring the gripper (closed) within 5 cm of a red ball on the table within 13 s.
    ``task="pick_and_place"``: grasp the red 5 cm cube and hold it, lifted in the fingers,
    within 5 cm of the green target (in the air) within 30 s. The operator is the scripted
    teleop partner (:mod:`hrc_bench.teleop_assist.human`); ``control`` chooses who commands.

    ## Action Space
    ``Box(-1, 1, (4,), float32)``, one step held for 0.1 s: the agent's command as a
    displacement of the commanded position (the fused command the robot follows) by
    ``action[:3] * 2.5 cm`` per axis (task frame: x away from the robot, y to its left, z up),
    and ``action[3]`` the gripper (-1 open, 1 closed; in between, a finger target in
    proportion; ignored in reach, where the gripper stays closed). Commands stay in the
    workspace. Finite values outside [-1, 1] are clipped; NaN, infinite or wrongly shaped
    actions raise ``ValueError``, strings, objects, complex numbers and booleans ``TypeError``.
    With ``control="human"`` or ``"human_human"`` the action is ignored (but still checked).

    ## Observation Space
    ``Dict`` with ``observation`` ``Box(-2, 2, (16,), float32)``, ``achieved_goal`` and
    ``desired_goal`` ``Box(-2, 2, (3,), float32)``, the goal-conditioned layout of
    gymnasium-robotics (SB3's ``HerReplayBuffer`` works on it as it is). Positions in the task
    frame (m): origin on the table top at the workspace's centre.

    | index | observation |
    |---|---|
    | 0-2 | grip point position x, y, z |
    | 3-5 | object position: the ball's centre (reach) or the cube's (pick-and-place) |
    | 6-8 | object - grip point |
    | 9-11 | grip point velocity over the last step (m/s) |
    | 12 | finger opening (m; 0 closed, 0.1 open, 0.05 around the cube) |
    | 13-15 | the commanded position: the (fused) command the robot is following |

    ``achieved_goal``: the grip point (reach) or the cube's centre (pick-and-place);
    ``desired_goal``: the ball's centre or the target's.

    ## Rewards
    ``reward_type="sparse"`` (the study's): ``-1`` while the achieved goal is farther than 5 cm
    from the desired goal, else 0; ``"dense"``: minus the distance (m). One term,
    ``info["reward_goal"]``, equal to the reward (a Python float).
    :meth:`compute_reward` computes the same for arrays of goals (vectorised, for HER).

    ## Starting State
    The arm settled with the grip point at ``START``, gripper closed (reach) or open. Reach:
    the ball uniform on the table in the workspace (x, y in +-0.15 m).
    ``reset(options={"ball": "raised"})`` (reach only; the task card's final test from revision
    2): the ball held up in the air instead, its centre's height uniform in 7 to 15 cm
    (:data:`BALL_HEIGHTS`), x and y as on the table; the default ``"table"`` is the study's.
    Pick-and-place: the cube resting on the table (axis-aligned) with x, y uniform in +-0.12 m,
    the target with x, y uniform in +-0.15 m and height 0.085 to 0.17 m; it takes no reset options.

    ## Episode End
    Terminated with ``info["is_success"]`` on success (``terminate_on_success=False``
    keeps going, for HER-style training): reach, the grip point within 5 cm of the ball's
    centre; pick-and-place, the cube's centre within 5 cm of the target's, in both fingers
    and lifted (1 cm above resting). Pick-and-place also ends, as a failure, if the cube falls
    off the table. Truncated at the study's time limit (``time_limit``, 13 s = 130 steps for
    reach, 30 s = 300 for pick-and-place): this env owns its time limit, since the two tasks
    of one id have different ones (the registered ``TimeLimit``, 300 steps, is the longer).
    ``info["operation_time"]`` is the study's operation time: seconds to success, or the time
    so far (the time limit for a failed episode). ``step`` after the env ended the episode
    (or before the first ``reset``) raises ``RuntimeError``: call ``reset()``.

    ## Shared Control
    Each step: the agent's command ``x_m2`` (its action applied to the commanded position),
    the operator's ``x_m1`` (the partner's hand, ``latency`` steps late); the fused command
    goes to the robot's mocap target (:mod:`hrc_bench.teleop_assist.fusion`, constant-velocity Kalman
    filter, ``G1``, ``G2`` its gain blocks). ``control``:

    - ``agent``: the agent alone (training); ``x_m2`` is the command;
    - ``human``: the partner alone; the action is ignored;
    - ``human_agent``: partner and agent fused; the variances follow the performance rule
      (:class:`~hrc_bench.teleop_assist.fusion.PerformanceRule`: the operator's recent mean squared
      deviation from the agent's command, so a novice far from the expert leaves the agent
      most of the weight, and gets it back as they get closer);
    - ``human_human``: two partners fused, each measured against the fused command
      (:class:`~hrc_bench.teleop_assist.fusion.ConsensusRule`); the action is ignored.

    The gripper command is fused with the same weights. ``info``: ``fused_command`` (m),
    ``operator_command`` and ``agent_command`` (the second partner's in human_human; ``None``
    when absent), ``G1`` and ``G2`` ((position, velocity) gains), ``agent_weight``
    (``G2[0] / (G1[0] + G2[0])``: 1 in agent, 0 in human), ``mean_agent_weight`` (its mean over
    the episode's steps so far: the study's "average weights"), ``operator_effort`` (path length
    of the operator's commands so far, m), ``distance`` (achieved to desired goal, m).

    ## Physics
    gymnasium-robotics' Fetch model, timestep 0.005 s, 20 substeps per 0.1 s step: the
    largest timestep that keeps the simulation stable and accurate. The fingers' joint
    limits and the contacts have a solref time constant of 0.01 s, and MuJoCo (``refsafe``)
    replaces a time constant below 2 timesteps by 2 timesteps, softening the grasp above
    0.005 s. ``tests/test_teleop_assist.py`` measures the error of a step against 1 ms and at
    0.01 s. 10 Hz control at 0.25 m/s per axis lets the arm follow a full step within it.

    ## Human Model
    ``human``: a teleop-partner profile name or :class:`TeleopPartnerProfile` (default
    ``novice``), or two for ``human_human`` (one name: two partners of that profile, each
    with its own noise). The partner sees the gripper, the object and the goal each step and
    moves its hand (see the module :mod:`hrc_bench.teleop_assist.human`). Its randomness
    comes from the reset seed on a separate stream from the world's. ``info["human"]``:
    ``phase`` (the partner's sub-goal), ``grip`` (its gripper command), ``submovements`` so
    far, ``reaction_steps``, and for the second partner ``partner_effort``.

    ## Safety
    No safety costs: the workspace box bounds every command.

    ## Rendering
    ``render_mode="rgb_array"``: the workspace from the operator's side (MuJoCo offscreen).

    ## Arguments
    | Parameter | Type | Default | Description |
    |---|---|---|---|
    | ``task`` | str | ``"reach"`` | ``reach`` or ``pick_and_place`` |
    | ``control`` | str | ``"agent"`` | ``agent``, ``human``, ``human_agent`` or ``human_human`` |
    | ``human`` | str, profile, pair or None | None (``novice``) | the teleop partner(s) |
    | ``reward_type`` | str | ``"sparse"`` | ``sparse`` or ``dense`` |
    | ``time_limit`` | float or None | None | seconds in (0, 3600]; None: the study's (13 s, 30 s) |
    | ``terminate_on_success`` | bool | True | end the episode at success |
    | ``render_mode`` | str or None | None | ``"rgb_array"`` |
    | ``render_size`` | int | 240 | rendered image height and width (pixels), 16 to 480 |

    Bad arguments raise a one-line ``ValueError`` (``TypeError`` for a value of the wrong type).

    ## Version History
    - v0: initial release.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}  # noqa: RUF012
    VIEW = (0.08, 1.1, -30.0)  # the rendered view (FetchView): look-at height, distance, elevation

    def __init__(
        self,
        task: str = "reach",
        control: str = "agent",
        human: Any = None,
        reward_type: str = "sparse",
        time_limit: float | None = None,
        terminate_on_success: bool = True,
        render_mode: str | None = None,
        render_size: int = 240,
    ) -> None:
        for name, value, known in (
            ("task", task, TASKS),
            ("control", control, CONTROLS),
            ("reward_type", reward_type, REWARD_TYPES),
        ):
            if not isinstance(value, str) or value not in known:
                raise ValueError(f"unknown {name} {short_repr(value)}; the {name}s are {', '.join(known)}")
        if render_mode is not None and render_mode != "rgb_array":
            raise ValueError(f"render_mode must be None or 'rgb_array', got {short_repr(render_mode)}")
        if time_limit is not None:
            check_range("time_limit", time_limit, 0.0, MAX_TIME_LIMIT, open_low=True, unit="seconds, or None")
        if not isinstance(terminate_on_success, (bool, np.bool_)):
            raise TypeError(
                f"terminate_on_success must be True or False, got {short_repr(terminate_on_success)}"
            )
        self.task, self.control, self.reward_type = task, control, reward_type
        self.time_limit = TIME_LIMITS[task] if time_limit is None else float(time_limit)
        self.max_steps = max(1, round(self.time_limit / ACTION_TIME))
        self.terminate_on_success = bool(terminate_on_success)
        self.render_mode, self.render_size = render_mode, check_render_size(render_size)
        self.profiles = _partners(human, control)
        self.partners = [TeleopPartner(p, task) for p in self.profiles]
        self.fusion = KalmanFusion(dt=ACTION_TIME)
        self.performance = PerformanceRule(dt=ACTION_TIME)
        self.consensus = ConsensusRule(dt=ACTION_TIME)
        self._dense = reward_type == "dense"
        self._reach = task == "reach"

        self.n_substeps = SUBSTEPS
        self.model = build_model(task)
        self.data = mujoco.MjData(self.model)
        m, d = self._m, self._d = self.model, self.data
        self._mocap_pos = d.mocap_pos[0]
        self._grip_xpos = d.site_xpos[m.site("robot0:grip").id]
        self._ctrl = d.ctrl
        fingers = [int(m.jnt_qposadr[m.joint(f"robot0:{s}_gripper_finger_joint").id]) for s in ("l", "r")]
        self._fingers = d.qpos[min(fingers) : min(fingers) + 2]
        if self._reach:
            self._marker = m.site("ball").id
            self._cube_qpos = None
            self._pair: list[list[int]] = []
        else:
            self._marker = m.site("target0").id
            joint = m.joint("object0:joint")
            self._cube_qpos = d.qpos[joint.qposadr[0] : joint.qposadr[0] + 7]
            self._cube_dof = int(joint.dofadr[0])
            obj = m.geom("object0").id
            pair = [[0] * m.ngeom for _ in range(m.ngeom)]
            for finger, flag in (("l", _LEFT), ("r", _RIGHT)):
                g = m.geom(f"robot0:{finger}_gripper_finger_link").id
                pair[g][obj] = pair[obj][g] = flag
            self._pair = pair
        self._marker_body_pos = m.body_pos[m.site_bodyid[self._marker]].copy()
        self._state_spec = mujoco.mjtState.mjSTATE_INTEGRATION
        self._home_state = self._settle_home()
        self._human_rng: np.random.Generator | None = None
        self._renderer: Any = None
        self._reset_episode_state()
        self._ended = NOT_STARTED  # "" while an episode runs; else why step() is refused

        self.action_space = spaces.Box(-1.0, 1.0, (4,), dtype=np.float32)
        goal = spaces.Box(-2.0, 2.0, (3,), dtype=np.float32)
        self.observation_space = spaces.Dict(
            {
                "observation": spaces.Box(-2.0, 2.0, (16,), dtype=np.float32),
                "achieved_goal": goal,
                "desired_goal": goal,
            }
        )

    def _settle_home(self) -> np.ndarray:
        m, d = self._m, self._d
        mujoco.mj_resetData(m, d)
        for name, value in (("robot0:slide0", 0.405), ("robot0:slide1", 0.48), ("robot0:slide2", 0.0)):
            d.joint(name).qpos = value  # Fetch's base pose (gymnasium-robotics' initial_qpos)
        if self._cube_qpos is not None:
            self._cube_qpos[:] = (ORIGIN[0] + 0.1, ORIGIN[1], ORIGIN[2] + HALF, 1.0, 0.0, 0.0, 0.0)
        d.mocap_quat[0] = (math.sqrt(0.5), 0.0, math.sqrt(0.5), 0.0)  # pointing down
        self._write_mocap(START)
        self._ctrl[:] = 0.0 if self._reach else FINGER_OPEN
        mujoco.mj_forward(m, d)
        mujoco.mj_step(m, d, round(1.5 / m.opt.timestep))
        state = np.empty(mujoco.mj_stateSize(m, self._state_spec))
        mujoco.mj_getState(m, d, state, self._state_spec)
        return state

    def _write_mocap(self, pos: tuple[float, float, float]) -> None:
        # The mocap holds the gripper link; pointing down, the grip point is GRIP_OFFSET below it.
        self._mocap_pos[:] = (pos[0] + ORIGIN[0], pos[1] + ORIGIN[1], pos[2] + ORIGIN[2] + GRIP_OFFSET)

    def _reset_episode_state(self) -> None:
        self._cmd = START
        self._grip_cmd = 1.0 if self._reach else -1.0
        self._grip = START
        self._obj = START
        self._goal = START
        self._vel = (0.0, 0.0, 0.0)
        self._steps = 0
        self._weight_sum = 0.0
        self._success_time: float | None = None
        self._agent_cmd: tuple[float, float, float] | None = None
        self._operator_cmd: tuple[float, float, float] | None = None

    # -- gymnasium API ---------------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        options = check_reset_options(options, ("ball",) if self._reach else ())
        ball = options.get("ball", "table")
        if not isinstance(ball, str) or ball not in BALL_HEIGHTS:
            raise ValueError(
                f"option ball must be one of {', '.join(map(repr, BALL_HEIGHTS))}, got {short_repr(ball)}"
            )
        super().reset(seed=seed)
        m, d, rng = self._m, self._d, self.np_random
        mujoco.mj_resetData(m, d)
        mujoco.mj_setState(m, d, self._home_state, self._state_spec)
        self._reset_episode_state()
        if self._reach:
            bx, by = (float(v) for v in rng.uniform(-0.15, 0.15, 2))
            low, high = BALL_HEIGHTS[ball]
            goal = (bx, by, BALL_RADIUS if low == high else float(rng.uniform(low, high)))
        else:
            cx, cy = (float(v) for v in rng.uniform(-0.12, 0.12, 2))
            tx, ty = (float(v) for v in rng.uniform(-0.15, 0.15, 2))
            tz = float(rng.uniform(*TARGET_HEIGHT))
            goal = (tx, ty, tz)
            assert self._cube_qpos is not None
            self._cube_qpos[:] = (cx + ORIGIN[0], cy + ORIGIN[1], HALF + ORIGIN[2], 1.0, 0.0, 0.0, 0.0)
            d.qvel[self._cube_dof : self._cube_dof + 6] = 0.0
        self._goal = goal
        m.site_pos[self._marker] = (goal[0] + ORIGIN[0], goal[1] + ORIGIN[1], goal[2] + ORIGIN[2])
        m.site_pos[self._marker] -= self._marker_body_pos
        mujoco.mj_forward(m, d)
        self._read_state()
        self._vel = (0.0, 0.0, 0.0)
        if self.partners:
            self._human_rng = episode_human_rng(self, seed, self._human_rng)
            streams = self._human_rng.spawn(len(self.partners))
            for partner, stream in zip(self.partners, streams, strict=True):
                partner.reset(stream, START)
        self.fusion.reset(START)
        self.performance.reset()
        self.consensus.reset()
        self._weight = 1.0 if self.control == "agent" else 0.0 if self.control == "human" else 0.5
        obs = self._observe()
        info = {
            "is_success": False,
            "operation_time": 0.0,
            "distance": self._distance(),
            "fused_command": list(START),
            "operator_effort": 0.0,
            "agent_weight": self._weight,
            "mean_agent_weight": self._weight,
        }
        self._ended = ""
        return obs, info

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        if self._ended:
            raise episode_over(self._ended)
        control = self.control
        if control in ("agent", "human_agent"):
            # the fast path: what policies return (a float array of the right shape, within the bounds)
            if type(action) is np.ndarray and action.shape == (4,) and action.dtype.kind == "f":
                a = action.tolist()
                if not (min(a) >= -1.0 and max(a) <= 1.0 and sum(a) == sum(a)):  # out of range, or NaN
                    a = check_action(action)
            else:
                a = check_action(action)
            cx, cy, cz = self._cmd
            agent = _clip(cx + a[0] * MAX_STEP, cy + a[1] * MAX_STEP, cz + a[2] * MAX_STEP)
            agent_grip = a[3]
        else:
            check_action(action)  # ignored, but it must still be an action
            agent, agent_grip = self._cmd, 0.0
        grip, obj, goal = self._grip, self._obj, self._goal
        fusion = self.fusion
        if control == "agent":
            cmd, g_cmd = agent, agent_grip
            g1, g2, weight = (0.0, 0.0), (1.0, 0.0), 1.0
            operator = None
        else:
            p1 = self.partners[0].step(grip, obj, goal)
            operator = (p1[0], p1[1], p1[2])
            if control == "human":
                cmd, g_cmd = operator, p1[3]
                g1, g2, weight = (1.0, 0.0), (0.0, 0.0), 0.0
            else:
                if control == "human_agent":
                    r1, r2 = self.performance.variances(operator, agent)
                else:
                    p2 = self.partners[1].step(grip, obj, goal)
                    agent, agent_grip = (p2[0], p2[1], p2[2]), p2[3]
                    r1, r2 = self.consensus.variances(operator, agent, self._cmd)
                fx, fy, fz = fusion.update(operator, agent, r1, r2)
                cmd = _clip(fx, fy, fz)
                g1, g2 = fusion.gain_1, fusion.gain_2
                weight = r1 / (r1 + r2)  # = G2[0] / (G1[0] + G2[0])
                g_cmd = weight * agent_grip + (1.0 - weight) * p1[3]
        self._cmd, self._weight = cmd, weight
        self._weight_sum += weight
        self._write_mocap(cmd)
        if not self._reach and g_cmd != self._grip_cmd:
            self._grip_cmd = g_cmd
            self._ctrl[:] = FINGER_OPEN * 0.5 * (1.0 - g_cmd)
        _mj_step(self._m, self._d, self.n_substeps)
        self._steps += 1
        prev = grip
        grip, obj = self._read_state()
        self._vel = (
            (grip[0] - prev[0]) / ACTION_TIME,
            (grip[1] - prev[1]) / ACTION_TIME,
            (grip[2] - prev[2]) / ACTION_TIME,
        )
        distance = self._distance()
        reached = distance < THRESHOLD
        terminated = False
        if self._reach:
            success = reached
        else:
            success = reached and obj[2] > HALF + LIFT_CLEARANCE and self._held()
            terminated = obj[2] < -0.05
        time = self._steps * ACTION_TIME
        if success and self._success_time is None:
            self._success_time = time
        if success and self.terminate_on_success:
            terminated = True
        truncated = self._steps >= self.max_steps and not terminated
        if terminated or truncated:
            self._ended = "terminated" if terminated else "truncated"
        reward = -distance if self._dense else (0.0 if reached else -1.0)
        partners = self.partners
        human: dict[str, Any] = {}
        if partners:
            p = partners[0]
            human = {
                "phase": p.phase,
                "grip": p.command[3],
                "submovements": p.submovements,
                "reaction_steps": p.reaction_steps,
            }
            if len(partners) == 2:
                human["partner_effort"] = partners[1].path_length
        info = {
            "reward_goal": reward,
            "is_success": success,
            "operation_time": round(time if self._success_time is None else self._success_time, 6),
            "distance": distance,
            "fused_command": [cmd[0], cmd[1], cmd[2]],
            "operator_command": None if operator is None else [operator[0], operator[1], operator[2]],
            "agent_command": None if control == "human" else [agent[0], agent[1], agent[2]],
            "G1": [g1[0], g1[1]],
            "G2": [g2[0], g2[1]],
            "agent_weight": weight,
            "mean_agent_weight": self._weight_sum / self._steps,
            "operator_effort": partners[0].path_length if partners else 0.0,
            "human": human,
        }
        return self._observe(), reward, terminated, truncated, info

    def compute_reward(self, achieved_goal: Any, desired_goal: Any, info: Any) -> Any:
        """The reward for arrays of goals (last axis 3), as ``step`` computes it (for HER relabelling)."""
        diff = np.asarray(achieved_goal, dtype=np.float64) - np.asarray(desired_goal, dtype=np.float64)
        distance = np.sqrt(np.sum(diff * diff, axis=-1))
        if self._dense:
            return (-distance).astype(np.float32)
        return -(distance >= THRESHOLD).astype(np.float32)

    # -- state -------------------------------------------------------------------------------------
    def _read_state(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        gx, gy, gz = self._grip_xpos.tolist()
        grip = self._grip = (gx - ORIGIN[0], gy - ORIGIN[1], gz - ORIGIN[2])
        if self._cube_qpos is None:
            self._obj = self._goal
        else:
            ox, oy, oz = self._cube_qpos[:3].tolist()
            self._obj = (ox - ORIGIN[0], oy - ORIGIN[1], oz - ORIGIN[2])
        return grip, self._obj

    def _distance(self) -> float:
        a = self._grip if self._reach else self._obj
        g = self._goal
        return _sqrt((a[0] - g[0]) ** 2 + (a[1] - g[1]) ** 2 + (a[2] - g[2]) ** 2)

    def _held(self) -> bool:
        """Both fingers touch the cube."""
        d = self._d
        if d.ncon == 0:
            return False
        pair = self._pair
        flags = 0
        for g1, g2 in d.contact.geom.tolist():
            flags |= pair[g1][g2]
        return flags == 3

    def _observe(self) -> dict[str, np.ndarray]:
        gx, gy, gz = self._grip
        ox, oy, oz = self._obj
        vx, vy, vz = self._vel
        cx, cy, cz = self._cmd
        f0, f1 = self._fingers.tolist()
        obs = [gx, gy, gz, ox, oy, oz, ox - gx, oy - gy, oz - gz, vx, vy, vz, f0 + f1, cx, cy, cz]
        achieved = self._grip if self._reach else self._obj
        return {
            "observation": _array(obs, dtype=_FLOAT32),
            "achieved_goal": _array(achieved, dtype=_FLOAT32),
            "desired_goal": _array(self._goal, dtype=_FLOAT32),
        }

    # -- what a scripted expert (privileged) may read ------------------------------------------
    @property
    def teleop_task(self) -> str:
        """``reach`` or ``pick_and_place``."""
        return self.task

    @property
    def agent_weight(self) -> float:
        """The agent's share of the fused command in the last step."""
        return self._weight
