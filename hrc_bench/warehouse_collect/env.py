"""HRC/WarehouseCollect-v0: a mobile robot collects 7 boxes; a human helper may take over."""

from __future__ import annotations

import math
import os
from pathlib import Path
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
    check_render_size,
    check_reset_options,
    episode_over,
    human_rng,
    offscreen_renderer,
    short_repr,
)
from hrc_bench.warehouse_collect.human import JoystickHelper, JoystickHelperProfile

ASSET = Path(__file__).resolve().parent / "warehouse_collect.xml"

BOXES: tuple[tuple[float, float, float], ...] = (
    (0.60, 0.60, 0.050),
    (-0.60, 0.65, 0.040),
    (0.05, 0.25, 0.060),
    (-0.70, -0.20, 0.045),
    (0.70, -0.10, 0.055),
    (-0.25, -0.70, 0.035),
    (0.45, -0.65, 0.070),
)
"""The 7 boxes: centre x, y and half-size (m); cubes, so the height is twice the half-size."""

STARTS: tuple[tuple[float, float, float], ...] = (
    (0.00, -0.30, 90.0),
    (-0.80, 0.20, -30.0),
    (0.80, 0.30, 180.0),
    (-0.30, 0.80, 0.0),
    (0.05, -0.85, 135.0),
    (-0.80, -0.80, 45.0),
    (0.80, 0.85, -120.0),
)
"""The 7 training start poses (indices 0..6): x, y (m) and heading (degrees from +x, counter-clockwise).

Setup I and II train and validate from these, as the study does."""

HELD_OUT_STARTS: tuple[tuple[float, float, float], ...] = (
    (-0.35, 0.20, 20.0),
    (0.40, 0.40, -115.0),
    (0.25, 0.70, -105.0),
    (0.40, -0.30, -170.0),
    (0.75, -0.80, 80.0),
    (0.70, -0.50, -50.0),
    (-0.50, -0.65, -5.0),
)
"""The 7 held-out start poses (indices 7..13), the final test's (task card revision 4): no run
trains or validates from them. Derived by :func:`derive_held_out_starts` (a test re-derives them)
before any run from them, never chosen by a result."""

ALL_STARTS = STARTS + HELD_OUT_STARTS
"""Every start pose, by index: the 7 training poses, then the 7 held-out ones."""


def derive_held_out_starts(
    seed: int = 2027, n: int = 7, limit: float = 0.85, box_margin: float = 0.10, start_gap: float = 0.30
) -> tuple[tuple[float, float, float], ...]:
    """The rule ``HELD_OUT_STARTS`` come from: poses drawn uniformly from one seeded stream.

    x and y uniform in [-limit, limit] m (the training poses' extent), rounded to 5 cm; the heading
    uniform in [-180, 180) degrees, rounded to 5 degrees. A pose is kept when the robot clears every
    box by ``box_margin`` (beyond the box's half-diagonal and the robot's radius) and is at least
    ``start_gap`` from every training pose and every pose kept before it; the first ``n`` kept.
    """
    rng = np.random.default_rng(seed)
    kept: list[tuple[float, float, float]] = []
    while len(kept) < n:
        x, y = (round(float(v) / 0.05) * 0.05 for v in rng.uniform(-limit, limit, 2))
        yaw = round(float(rng.uniform(-180.0, 180.0)) / 5.0) * 5.0
        yaw = yaw - 360.0 if yaw >= 180.0 else yaw
        if any(
            math.hypot(x - bx, y - by) < h * math.sqrt(2) + ROBOT_RADIUS + box_margin for bx, by, h in BOXES
        ):
            continue
        if any(math.hypot(x - sx, y - sy) < start_gap for sx, sy, _ in STARTS + tuple(kept)):
            continue
        kept.append((round(x, 2), round(y, 2), float(yaw)))
    return tuple(kept)


HELD_OUT_HALF_SIZES = (0.018, 0.034)
"""The held-out boxes' half-sizes (m), revision 6: every box smaller than any of the study's.

The study's 7 boxes span half-sizes 0.035..0.070 m, a factor of 2; the held-out sizes are the
factor-2 range just below it, 0.0175..0.035 m, in whole millimetres: 18..34 mm."""


def derive_held_out_layouts(
    seed: int = 2029,
    wall_clearance: float = 0.05,
    start_margin: float = 0.10,
    half_sizes: tuple[float, float] = HELD_OUT_HALF_SIZES,
) -> tuple[tuple[tuple[float, float, float], ...], ...]:
    """The rule ``HELD_OUT_LAYOUTS`` come from: one layout of 7 boxes per held-out start pose, from one seeded stream.

    Each box's half-size is drawn first, uniform over the whole millimetres of ``half_sizes``
    (outside the study's range: every held-out box is smaller than the study's smallest), then its
    centre x, y uniform in [-lim, lim] m with ``lim = 1 - wall_clearance - half_size`` (the box
    inside the walls' inner faces, ``wall_clearance`` from them), rounded to 5 cm; the centre is
    redrawn until it clears the scene's start pose as the start rule does (its half-diagonal, the
    robot's radius and ``start_margin``) and leaves the robot's width (2 x ``ROBOT_RADIUS``) beyond
    the half-diagonals to every box placed before it, so the robot fits between any two. Layout
    ``k`` goes with held-out start ``k`` (scene ``k``); the boxes of layout 0, then of layout 1, ...
    from one stream. Revision 5's rule was the same with the study's sizes (seed 2028).
    """
    rng = np.random.default_rng(seed)
    root2 = math.sqrt(2)
    lo, hi = (round(v * 1000) for v in half_sizes)
    layouts = []
    for sx, sy, _ in HELD_OUT_STARTS:
        placed: list[tuple[float, float, float]] = []
        for _ in BOXES:
            h = int(rng.integers(lo, hi + 1)) / 1000
            lim = 1.0 - wall_clearance - h
            while True:
                x, y = (round(float(v) / 0.05) * 0.05 for v in rng.uniform(-lim, lim, 2))
                if abs(x) > lim or abs(y) > lim:
                    continue
                if math.hypot(x - sx, y - sy) < h * root2 + ROBOT_RADIUS + start_margin:
                    continue
                if any(
                    math.hypot(x - bx, y - by) < (h + bh) * root2 + 2 * ROBOT_RADIUS for bx, by, bh in placed
                ):
                    continue
                placed.append((round(x, 2), round(y, 2), h))
                break
        layouts.append(tuple(placed))
    return tuple(layouts)


HELD_OUT_LAYOUTS: tuple[tuple[tuple[float, float, float], ...], ...] = (
    (
        (-0.85, -0.15, 0.022),
        (0.45, 0.05, 0.031),
        (-0.15, -0.50, 0.026),
        (0.10, -0.10, 0.022),
        (0.40, -0.25, 0.019),
        (-0.80, -0.90, 0.019),
        (0.30, 0.75, 0.028),
    ),
    (
        (0.45, -0.20, 0.020),
        (-0.65, 0.05, 0.033),
        (-0.90, 0.65, 0.020),
        (0.75, -0.50, 0.029),
        (0.05, 0.20, 0.034),
        (0.35, -0.85, 0.024),
        (-0.05, -0.25, 0.029),
    ),
    (
        (-0.55, 0.10, 0.030),
        (-0.10, 0.15, 0.021),
        (0.85, 0.55, 0.031),
        (0.90, -0.25, 0.020),
        (-0.45, -0.30, 0.019),
        (0.30, -0.35, 0.024),
        (-0.85, 0.90, 0.020),
    ),
    (
        (0.20, -0.15, 0.025),
        (-0.10, -0.80, 0.032),
        (-0.55, 0.75, 0.032),
        (-0.35, -0.05, 0.029),
        (-0.15, 0.25, 0.032),
        (-0.10, -0.15, 0.023),
        (0.15, 0.70, 0.022),
    ),
    (
        (-0.05, 0.45, 0.031),
        (0.10, -0.05, 0.023),
        (0.90, 0.40, 0.024),
        (0.80, 0.00, 0.029),
        (0.70, -0.30, 0.028),
        (-0.40, -0.35, 0.023),
        (-0.45, 0.90, 0.033),
    ),
    (
        (-0.45, 0.30, 0.030),
        (0.35, 0.90, 0.034),
        (-0.90, -0.90, 0.025),
        (-0.15, -0.05, 0.033),
        (0.40, -0.75, 0.034),
        (-0.45, -0.70, 0.032),
        (0.80, 0.80, 0.032),
    ),
    (
        (-0.10, 0.05, 0.022),
        (-0.40, -0.10, 0.028),
        (-0.85, -0.25, 0.026),
        (0.80, 0.20, 0.018),
        (-0.55, 0.25, 0.026),
        (0.75, -0.50, 0.027),
        (0.25, -0.70, 0.020),
    ),
)
"""The final test's 7 box layouts (task card revision 6), layout ``k`` with held-out start ``k``:
scene ``k``, the ``scene`` reset option. 7 boxes anywhere on the floor, each smaller than the
study's smallest (half-sizes 18..34 mm, ``HELD_OUT_HALF_SIZES``; the study's are 35..70 mm), 21 of
the 49 outside the study's layout's extent (|x|, |y| <= 0.70 m). Derived by
:func:`derive_held_out_layouts` (a test re-derives them) before any run from them, never chosen by
a result."""


SUBSTEPS = 20
"""Physics steps per action: 20 x 0.02 s = the study's 400 ms action."""
WHEEL_SPEED = 5.1
"""Wheel speed (rad/s) of action 1; 0.03 m wheels, so about 0.15 m/s of travel.

Calibrated to the study's difficulty (TD3 at the full budget near the study's 6.7 boxes; the
measurements are in ``tests/test_warehouse_collect.py``'s anchor test)."""
IR_RANGE = 0.2
"""Infrared sensors see up to 0.2 m; the reading is 1 - distance / 0.2, and 0 when nothing is near."""
_IR_SCALE = 1.0 / IR_RANGE
ROBOT_RADIUS = 0.09
APPROACH_DISTANCE = 0.02
"""A box counts as approached when it is within 2 cm of the robot's bounding circle."""
CAMERA_COLUMNS = 8
CAMERA_ROW_EDGES = (0.0, 0.08, 0.18, 0.33, 0.58, 1.0)
"""The camera's rays: ``CAMERA_COLUMNS`` evenly spaced columns times one row per band between
these edges (image v from the top, 0..1). Bands are narrow near the top of the image, where far
boxes appear small, and wide at the bottom, where the floor is near; each ray stands for its
cell's area, so the features estimate the proportions of the whole image without bias."""
CAMERA_CUTOFF = 4.0
APPROACH_REWARD = 100.0
NO_GREEN_REWARD = -0.1

GREEN, GRAY = 1, 2

# Bound once for the step's hot path (a module-global lookup instead of two attribute lookups).
_mj_step = mujoco.mj_step
_multi_ray = mujoco.mj_multiRay
_dot = np.dot
_take = np.take
_array = np.array
_atan2 = math.atan2
_FLOAT32 = np.float32


def check_action(action: Any) -> tuple[float, float]:
    """The two wheel commands of an action, clipped to [0, 1], or a one-line error (see :func:`check_box_action`)."""
    left, right = check_box_action(action, 0.0, 1.0, 2, "left and right wheel speeds")
    return left, right


class WarehouseCollectEnv(gym.Env):
    """A two-wheeled robot must find and approach 7 green boxes in a walled 2 x 2 m arena.

    ## Description
    The task of the Hu-bot study: a Robobo robot (5 infrared proximity sensors at the front, 3 at
    the back, a phone camera tilted down to see the floor and the walls) learns with TD3 to
    collect boxes; a person watching may take over with a joystick when it misbehaves. An
    approached box is removed from the arena. An episode starts from one of 7 fixed start poses.

    ## Action Space
    ``Box(0, 1, (2,), float32)``: the speeds of the left and right wheels, held for 400 ms (one
    step). 0 is full speed backwards, 0.5 stopped, 1 full speed forwards (5.1 rad/s, about
    0.15 m/s; the study's -3..3). Finite values outside [0, 1] are clipped; NaN, infinite or
    wrongly shaped actions raise ``ValueError``, strings, objects, complex numbers and booleans
    ``TypeError``.

    ## Observation Space
    ``Box(0, 1, (14,), float32)``, in the study's order:

    | index | observation |
    |---|---|
    | 0-4 | front infrared proximity: centre, left (30 deg), right (30 deg), far left (60 deg), far right (60 deg) |
    | 5-7 | back infrared proximity: centre, left, right |
    | 8 | proportion of green pixels (boxes) in the camera image |
    | 9 | proportion of gray pixels (walls) |
    | 10, 11 | mean x and mean y of the green pixels (0..1 from the image's left and top; 0 if none) |
    | 12, 13 | mean x and mean y of the gray pixels |

    A proximity reading is ``1 - distance / 0.2 m``, and 0 when nothing is within 0.2 m. The
    camera features come from 40 rays (8 columns x 5 rows) cast from the phone camera (50 deg
    vertical field of view, pitched 25 deg down, so its view spans from the horizon to 50 deg
    below it) with ``mujoco.mj_multiRay`` and classified by the geom they hit: no OpenGL,
    bit-identical on every machine. The rays are cast against the boxes and the walls' inner
    faces only (planes cut to the walls' height); a ray that would stop on the floor passes
    under the faces and hits nothing, the floor's class. Sensor readings and camera rays use
    the state of the step's last physics substep (a 20 ms sensor latency).

    ## Rewards
    The study's, each term in ``info``: ``reward_approach`` +100 per box approached this step;
    ``reward_green`` the proportion of green pixels when any green is visible; ``reward_no_green``
    -0.1 when none is.

    ## Starting State
    One of 14 start poses: ``start=k`` (kwarg) or ``reset(options={"start": k})`` picks one,
    0..6 the training poses (``STARTS``), 7..13 the held-out poses (``HELD_OUT_STARTS``, the task
    card's final test at revision 4); ``None`` samples a training pose uniformly from the seed.
    The 7 boxes are in the study's layout (``BOXES``). ``reset(options={"scene": k})``, k in 0..6,
    is held-out scene k, the final test's since revision 5: held-out pose ``7 + k`` with held-out
    box layout k (``HELD_OUT_LAYOUTS``: 7 boxes elsewhere on the floor, each smaller than the
    study's smallest, since revision 6); ``info["scene"]`` is k (``None`` for a ``start``),
    ``info["start"]`` the pose. All 7 boxes are in place.

    ## Episode End
    Terminated when all 7 boxes are approached (``info["is_success"]``). Truncated at 200 steps by
    the registered ``TimeLimit`` (the env itself never truncates). ``info["total_success"]`` is
    the number of boxes approached so far (the study's efficacy) and ``info["steps"]`` the step
    count (its efficiency); ``info["takeovers"]`` and ``info["takeover_steps"]`` the helper's
    effort so far this episode (0 without a helper). ``step`` after the episode's termination
    (or before the first ``reset``) raises ``RuntimeError``: call ``reset()``.

    ## Physics
    MuJoCo model ``warehouse_collect.xml`` (beside this module), timestep 0.02 s, 20 substeps
    per action: the largest timestep that keeps the simulation stable and accurate
    (``tests/test_warehouse_collect.py`` measures the error of an action against 1 ms and at
    0.04 s). The wheels are velocity servos with a torque limit, so the robot accelerates like
    a small robot rather than instantly.

    ## Human Model
    ``human=None`` or ``"none"`` (default): the robot acts alone. ``human="<profile>"`` (or a
    :class:`JoystickHelperProfile`) adds the noisy joystick helper (:mod:`hrc_bench.warehouse_collect.human`):
    it watches the robot, takes over when it sees no progress toward the boxes, and steers
    toward the nearest remaining box or away from a wall. While it has the sticks its command
    replaces the policy's. ``info["human"]``: ``takeover`` (bool), ``action`` (its command in the
    policy's action range, or ``None``), ``problem`` (what it saw, in the study's terms),
    ``takeovers`` and ``takeover_steps`` so far this episode. The helper's randomness comes from
    the reset seed on a separate stream.

    ## Safety
    The robot can bump into the walls and the boxes; contacts are physical. There is no safety
    cost term.

    ## Rendering
    ``render_mode="rgb_array"``: the top view of the arena (MuJoCo offscreen) beside the robot's
    first-person camera view. ``camera_image()`` gives the low-resolution classified image the
    camera features are computed from (no OpenGL needed).

    ## Arguments
    | Parameter | Type | Default | Description |
    |-----------|------|---------|-------------|
    | `start` | `int \\| None` | `None` | the start pose index (0..6 training, 7..13 held out); `None`: a training pose drawn uniformly from the reset seed |
    | `human` | `str \\| JoystickHelperProfile \\| None` | `None` | the joystick helper's profile; `None` or `"none"`: no helper |
    | `render_mode` | `str \\| None` | `None` | `"rgb_array"`: the top view beside the camera view |
    | `render_size` | `int` | `240` | the rendered view's height in pixels (16..480) |

    ## Version History
    - v0: initial release. Task card revision 4 added the held-out start poses 7..13 (the final
      test's); revision 5 the held-out scenes 0..6 (the reset option ``scene``: a held-out pose
      with a held-out box layout, the final test's); revision 6 made the scenes' boxes smaller
      than the study's (half-sizes 18..34 mm). Poses 0..6 in the study's layout, and everything
      else, are unchanged.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 2.5}  # noqa: RUF012

    def __init__(
        self,
        start: int | None = None,
        human: str | JoystickHelperProfile | None = None,
        render_mode: str | None = None,
        render_size: int = 240,
    ) -> None:
        from hrc_bench.warehouse_collect.profiles import get_helper_profile

        if start is not None and (
            isinstance(start, bool) or not isinstance(start, int) or not 0 <= start < len(ALL_STARTS)
        ):
            raise ValueError(
                f"start must be None or a start pose index in 0..{len(ALL_STARTS) - 1}, got {short_repr(start)}"
            )
        if render_mode is not None and render_mode != "rgb_array":
            raise ValueError(f"render_mode must be None or 'rgb_array', got {short_repr(render_mode)}")
        self.start = start
        self.starts = STARTS  # the training poses: what validation and a random start use
        self.held_out_starts = HELD_OUT_STARTS
        self.n_substeps = SUBSTEPS
        self.render_mode = render_mode
        self.render_size = check_render_size(render_size)
        self.model = mujoco.MjModel.from_xml_path(str(ASSET))
        self.data = mujoco.MjData(self.model)
        self._m, self._d = self.model, self.data
        nobody = human is None or (isinstance(human, str) and human == "none")
        self.profile = None if nobody else get_helper_profile(human)
        self.helper = None if self.profile is None else JoystickHelper(self.profile)

        m = self.model
        self._robot = m.body("robot").id
        self._cam = m.camera("robot").id
        self._box_bodies = [m.body(f"box{i}").id for i in range(len(BOXES))]
        self._box_mocap = [int(m.body_mocapid[b]) for b in self._box_bodies]
        self._box_geoms = [m.geom(f"box{i}").id for i in range(len(BOXES))]
        # Geom id -> class for the camera rays; index -1 (no hit) reads the last entry (0: nothing).
        self._geom_class = np.zeros(m.ngeom + 1, dtype=np.intp)
        self._geom_class[self._box_geoms] = GREEN
        for name in ("face_north", "face_south", "face_east", "face_west"):
            self._geom_class[m.geom(name).id] = GRAY
        self._class_onehot = np.eye(3)[self._geom_class]  # geom id (or -1) -> one-hot class
        w, edges = CAMERA_COLUMNS, np.asarray(CAMERA_ROW_EDGES)
        h = len(edges) - 1
        tan_y = math.tan(math.radians(float(m.cam_fovy[self._cam])) / 2)
        tan_x = tan_y * 4 / 3  # a 4:3 image
        u = (np.arange(w) + 0.5) / w  # 0..1 from the image's left
        v = (edges[:-1] + edges[1:]) / 2  # 0..1 from the image's top
        uu, vv = np.meshgrid(u, v)
        self._px = uu.ravel().copy()
        self._py = vv.ravel().copy()
        area = np.repeat(np.diff(edges), w) / w  # each ray's share of the image; sums to 1
        dirs = np.stack([(2 * self._px - 1) * tan_x, (1 - 2 * self._py) * tan_y, -np.ones(w * h)], axis=1)
        self._ray_dirs = dirs / np.linalg.norm(dirs, axis=1, keepdims=True)  # camera frame
        self._nray = w * h
        self._ray_xy1_t = np.stack([area, area * self._px, area * self._py])  # (3, n_rays)
        self._ray_onehot = np.empty((w * h, 3))
        self._stats = np.empty((3, 3))  # [area, area * x, area * y] x [nothing, green, gray]
        self._ray_vec3 = np.empty((self._nray, 3))
        self._ray_vec = self._ray_vec3.reshape(-1)  # a view: the flat layout mj_multiRay reads
        self._ray_geom = np.empty(self._nray, dtype=np.int32)
        self._ray_dist = np.empty(self._nray)
        self._geomgroup = np.array([1, 0, 0, 0, 1, 0], dtype=np.uint8)  # the boxes and the walls' faces
        # Views into the MjData buffers (allocated once), read every step without attribute lookups.
        self._ctrl = self.data.ctrl
        self._qpos7 = self.data.qpos[:7]
        self._sensordata = self.data.sensordata
        self._cam_pos = self.data.cam_xpos[self._cam]
        self._cam_rot_t = self.data.cam_xmat[self._cam].reshape(3, 3).T  # columns: the camera axes
        self._obs = np.zeros(14, dtype=np.float32)
        # mj_multiRay's arguments, bound once: the buffers it reads and writes are fixed.
        self._ray_args = (
            self._m,
            self._d,
            self._cam_pos,
            self._ray_vec,
            self._geomgroup,
            1,
            -1,
            self._ray_geom,
            self._ray_dist,
            None,
            self._nray,
            CAMERA_CUTOFF,
        )
        self._remaining: list[int] = []
        self._remaining_boxes: list[tuple[float, float, float]] = []
        self._pose = (0.0, 0.0, 0.0)
        self._green = 0.0
        self._nearest: tuple[tuple[float, float, float] | None, float] = (None, math.inf)
        self._obs_list: list[float] = [0.0] * 14
        self._steps = 0
        self._start_index = 0
        self._scene: int | None = None
        self._boxes = BOXES
        self._ended = NOT_STARTED  # "" while an episode runs; else why step() is refused
        self._renderer: Any = None
        self._fp_renderer: Any = None

        self.action_space = spaces.Box(0.0, 1.0, (2,), dtype=np.float32)
        self.observation_space = spaces.Box(0.0, 1.0, (14,), dtype=np.float32)

    # -- the helper's view (what a person watching could perceive) ---------------------------
    def robot_pose(self) -> tuple[float, float, float]:
        """The robot's x, y (m) and heading (rad) at the last observation."""
        return self._pose

    def remaining_boxes(self) -> list[tuple[float, float, float]]:
        """The boxes still in the arena: centre x, y and half-size."""
        return list(self._remaining_boxes)

    @property
    def last_observation(self) -> list[float]:
        """The last observation, as a list the caller cannot change under the helper's feet."""
        return list(self._obs_list)

    # -- gymnasium API ----------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        options = check_reset_options(options, ("start", "scene"))
        super().reset(seed=seed)
        scene = options.get("scene")
        if scene is not None and "start" in options:
            raise ValueError(
                f"give option scene or option start, not both (scene {short_repr(scene)} has its own start pose)"
            )
        if scene is not None and (
            isinstance(scene, bool)
            or not isinstance(scene, (int, np.integer))
            or not 0 <= scene < len(HELD_OUT_LAYOUTS)
        ):
            raise ValueError(
                f"option scene must be a held-out scene index in 0..{len(HELD_OUT_LAYOUTS) - 1}, got {short_repr(scene)}"
            )
        start = options.get("start", self.start) if scene is None else len(STARTS) + int(scene)
        self._scene = None if scene is None else int(scene)
        self._boxes = BOXES if scene is None else HELD_OUT_LAYOUTS[int(scene)]
        if start is None:
            start = int(self.np_random.integers(len(STARTS)))
        elif (
            isinstance(start, bool)
            or not isinstance(start, (int, np.integer))
            or not 0 <= start < len(ALL_STARTS)
        ):
            raise ValueError(
                f"option start must be a start pose index in 0..{len(ALL_STARTS) - 1}, got {short_repr(start)}"
            )
        self._start_index = int(start)
        if self.helper is not None:
            # The human's stream: derived from the same seed, separate from the world's.
            self.helper.reset(
                human_rng(int(self.np_random.integers(2**31))) if seed is None else human_rng(seed)
            )
        m, d = self._m, self._d
        mujoco.mj_resetData(m, d)
        x, y, yaw = ALL_STARTS[self._start_index]
        half = math.radians(yaw) / 2
        d.qpos[:7] = (x, y, 0.0, math.cos(half), 0.0, 0.0, math.sin(half))
        boxes = self._boxes
        for i, mocap in enumerate(self._box_mocap):
            h = boxes[i][2]
            d.mocap_pos[mocap] = (boxes[i][0], boxes[i][1], h)
            g = self._box_geoms[i]
            m.geom_group[g] = 0
            if m.geom_size[g, 0] != h:  # a scene's box sizes (or the study's back): the cube and its bounds
                m.geom_size[g] = h
                m.geom_rbound[g] = math.sqrt(h * h + h * h + h * h)  # as MuJoCo compiles it
                m.geom_aabb[g] = (0.0, 0.0, 0.0, h, h, h)
        mujoco.mj_forward(m, d)
        self._remaining = list(range(len(boxes)))
        self._remaining_boxes = list(boxes)
        self._steps = 0
        self._pose = self._read_pose()
        obs = self._observe()
        if self.helper is not None:
            self.helper.observe(self._pose, self._remaining_boxes)
        self._ended = ""
        return obs, {
            "start": self._start_index,
            "scene": self._scene,
            "total_success": 0,
            "steps": 0,
            "is_success": False,
            "takeovers": 0,
            "takeover_steps": 0,
            "human": {"takeover": False, "action": None, "problem": "", "takeovers": 0, "takeover_steps": 0},
        }

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._ended:
            raise episode_over(self._ended)
        # the fast path: what policies return (a float array of the right shape, within the bounds)
        if type(action) is np.ndarray and action.shape == (2,) and action.dtype.kind == "f":
            left, right = action.tolist()
            if not (0.0 <= left <= 1.0 and 0.0 <= right <= 1.0):  # out of range, or NaN
                left, right = check_action(action)
        else:
            left, right = check_action(action)
        helper = self.helper
        human_action = None
        if helper is not None:
            human_action = helper.act(self._pose, self._remaining_boxes, self._obs_list)
            if human_action is not None:
                left, right = human_action
        ctrl = self._ctrl
        ctrl[0] = (2.0 * left - 1.0) * WHEEL_SPEED
        ctrl[1] = (2.0 * right - 1.0) * WHEEL_SPEED
        _mj_step(self._m, self._d, SUBSTEPS)
        self._steps += 1
        x, y, _, qw, _, _, qz = self._qpos7.tolist()  # _read_pose, inlined on the hot path
        pose = self._pose = (x, y, 2.0 * _atan2(qz, qw))
        approached = self._approach(x, y)
        obs = self._observe()
        green = self._green
        r_green = green if green > 0.0 else 0.0
        r_none = NO_GREEN_REWARD if green == 0.0 else 0.0
        r_approach = APPROACH_REWARD * approached
        done = not self._remaining
        if done:
            self._ended = "terminated"
        if helper is not None:
            helper.observe(pose, self._remaining_boxes, self._nearest)
            human = helper.info(human_action)
        else:
            human = {"takeover": False, "action": None, "problem": "", "takeovers": 0, "takeover_steps": 0}
        info = {
            "reward_approach": r_approach,
            "reward_green": r_green,
            "reward_no_green": r_none,
            "total_success": len(BOXES) - len(self._remaining),
            "steps": self._steps,
            "is_success": done,
            "takeovers": human["takeovers"],  # the human effort so far, as protocol metrics
            "takeover_steps": human["takeover_steps"],
            "human": human,
        }
        return obs, r_approach + r_green + r_none, done, False, info

    def _read_pose(self) -> tuple[float, float, float]:
        """x, y and heading from the free joint (the robot stays level on the flat floor)."""
        x, y, _, qw, _, _, qz = self._qpos7.tolist()
        return x, y, 2.0 * math.atan2(qz, qw)

    def _approach(self, x: float, y: float) -> int:
        """Remove the boxes the robot is now close to; return how many. Also finds the nearest box left."""
        reach = ROBOT_RADIUS + APPROACH_DISTANCE
        gone = []
        best, nearest = math.inf, None
        boxes = self._boxes
        for i in self._remaining:
            cx, cy, s = boxes[i]
            dx = abs(x - cx) - s
            dy = abs(y - cy) - s
            dist = math.hypot(dx if dx > 0.0 else 0.0, dy if dy > 0.0 else 0.0)
            if dist < reach:
                gone.append(i)
            elif dist < best:
                best, nearest = dist, boxes[i]
        self._nearest = (nearest, best)
        if gone:
            for i in gone:
                self._d.mocap_pos[self._box_mocap[i]] = (
                    10.0 + 2.0 * i,
                    10.0,
                    boxes[i][2],
                )  # out of the arena
                self._m.geom_group[self._box_geoms[i]] = 5  # and out of the camera rays at once
            self._remaining = [i for i in self._remaining if i not in gone]
            self._remaining_boxes = [boxes[i] for i in self._remaining]
        return len(gone)

    def _observe(self) -> np.ndarray:
        # The step's hot path: few Python operations, no temporary arrays but the returned one.
        self._cast_rays()
        # One (n_rays, 3) lookup and one product give, per class, its share of the image and
        # the share-weighted sums of its rays' x and y image coordinates.
        _take(self._class_onehot, self._ray_geom, axis=0, out=self._ray_onehot)
        (_, g, w), (_, sgx, swx), (_, sgy, swy) = _dot(
            self._ray_xy1_t, self._ray_onehot, out=self._stats
        ).tolist()
        self._green = g
        a0, a1, a2, a3, a4, a5, a6, a7 = self._sensordata.tolist()  # the 8 rangefinders
        obs = [
            1.0 - a0 * _IR_SCALE if a0 < IR_RANGE else 0.0,
            1.0 - a1 * _IR_SCALE if a1 < IR_RANGE else 0.0,
            1.0 - a2 * _IR_SCALE if a2 < IR_RANGE else 0.0,
            1.0 - a3 * _IR_SCALE if a3 < IR_RANGE else 0.0,
            1.0 - a4 * _IR_SCALE if a4 < IR_RANGE else 0.0,
            1.0 - a5 * _IR_SCALE if a5 < IR_RANGE else 0.0,
            1.0 - a6 * _IR_SCALE if a6 < IR_RANGE else 0.0,
            1.0 - a7 * _IR_SCALE if a7 < IR_RANGE else 0.0,
            g,
            w,
            sgx / g if g else 0.0,
            sgy / g if g else 0.0,
            swx / w if w else 0.0,
            swy / w if w else 0.0,
        ]
        self._obs_list = obs  # what the helper reads (the caller may change the array it gets)
        self._obs = _array(obs, dtype=_FLOAT32)
        return self._obs  # a new array each step: the env never writes to it again

    def _cast_rays(self) -> np.ndarray:
        """Id of the geom each camera ray hits (-1: none), rays in row-major image order."""
        _dot(self._ray_dirs, self._cam_rot_t, out=self._ray_vec3)
        _multi_ray(*self._ray_args)
        return self._ray_geom

    def ray_classes(self) -> np.ndarray:
        """What each camera ray sees: 0 floor or nothing, 1 a green box, 2 a gray wall (row-major)."""
        return self._geom_class[self._cast_rays()]

    # -- rendering ----------------------------------------------------------------------------
    def camera_image(self, scale: int = 8) -> np.ndarray:
        """The classified camera image the features come from, as RGB.

        Each ray fills its cell of the 4:3 image: ``scale`` pixels wide, and as tall as its row's
        band (``CAMERA_ROW_EDGES``) of an image ``0.75 * CAMERA_COLUMNS * scale`` pixels high.
        """
        w, rows = CAMERA_COLUMNS, len(CAMERA_ROW_EDGES) - 1
        palette = np.array([[215, 210, 200], [26, 190, 50], [128, 128, 128]], dtype=np.uint8)
        img = palette[self.ray_classes().reshape(rows, w)]
        height = round(0.75 * w * scale)
        bounds = np.round(np.asarray(CAMERA_ROW_EDGES) * height).astype(int)
        return np.repeat(np.repeat(img, np.diff(bounds), axis=0), scale, axis=1)

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn("render() called without render_mode; make the env with render_mode='rgb_array'")
            return None
        size = self.render_size
        if self._renderer is None:
            self._renderer = offscreen_renderer(self._m, size, size)
            self._fp_renderer = offscreen_renderer(self._m, size, size * 4 // 3)
            self._scene_option = mujoco.MjvOption()
            self._scene_option.flags[mujoco.mjtVisFlag.mjVIS_RANGEFINDER] = False
        self._renderer.update_scene(self._d, camera="top", scene_option=self._scene_option)
        top = self._renderer.render()
        self._fp_renderer.update_scene(self._d, camera="robot", scene_option=self._scene_option)
        first_person = self._fp_renderer.render()
        return np.concatenate([top, first_person], axis=1)

    def close(self) -> None:
        for r in (self._renderer, self._fp_renderer):
            if r is not None:
                r.close()
        self._renderer = self._fp_renderer = None
