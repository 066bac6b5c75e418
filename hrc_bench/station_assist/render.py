"""The StationAssist camera: a numpy renderer of the shared workspace (deterministic, no OpenGL).

The scene is laid out in *design pixels* of an 800 x 300 image (the study's camera frame) and
rasterized at any resolution by testing pixel centres against shapes: the table and the
parts tray (cached, redrawn only when a part leaves the tray), the robot arm, the chassis at
its pose with the parts installed so far, and the person's forearms, hands and held parts.
Shapes are inflated by a third of a pixel so small ones stay visible at low resolutions.
Sensor noise comes from a fixed bank of noise frames, picked per frame by the caller's
(seeded) generator, so images are bit-identical on every machine.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

DESIGN_W, DESIGN_H = 800.0, 300.0

REST = np.array([[300.0, 272.0], [500.0, 272.0]])
"""Where the left and right hand rest (the joystick is off camera beside the right hand)."""
SHOULDERS = np.array([[255.0, 380.0], [545.0, 380.0]])
ROBOT_BASE = np.array([400.0, -30.0])
TRAY = (615.0, 28.0, 792.0, 236.0)  # x0, y0, x1, y1
TRAY_SLOTS = np.array(
    [[655.0, 68.0], [705.0, 68.0], [655.0, 122.0], [705.0, 122.0], [720.0, 170.0], [720.0, 212.0]]
)
"""Tray slot of each part: wheels FL, RL (top row), FR, RR (second row), front and rear bumper."""

# Chassis geometry in its own frame (design pixels at scale 1; +x is the front, +y the left side).
BODY = (75.0, 34.0)  # half length, half width
CABIN = ((22.0, 0.0), (20.0, 26.0))
PART_CENTERS = np.array(
    [[48.0, 44.0], [-48.0, 44.0], [48.0, -44.0], [-48.0, -44.0], [82.0, 0.0], [-82.0, 0.0]]
)
PART_HALF = np.array([[16.0, 8.0]] * 4 + [[6.0, 34.0]] * 2)

COLORS = {
    "table": (150, 140, 124),
    "wall": (88, 94, 104),
    "tray": (186, 188, 194),
    "tray_rim": (120, 122, 130),
    "arm": (112, 112, 120),
    "gripper": (66, 66, 72),
    "body": (40, 92, 172),
    "cabin": (24, 54, 110),
    "wheel": (34, 34, 38),
    "rim_left": (236, 206, 44),  # left wheels have yellow rims, right wheels cyan: the sets differ
    "rim_right": (60, 204, 224),
    "front": (204, 46, 40),
    "rear": (236, 162, 38),
    "skin": (226, 182, 150),
    "forearm": (70, 110, 90),  # sleeves
}
PART_COLORS = ("wheel", "wheel", "wheel", "wheel", "front", "rear")
RIMS = ("rim_left", "rim_left", "rim_right", "rim_right")


@dataclass(frozen=True)
class ChassisView:
    """Where the chassis appears: its centre and its scaled front (+x) and left (+y) axes, design px."""

    center: np.ndarray
    xaxis: np.ndarray
    yaxis: np.ndarray

    def point(self, local: np.ndarray) -> np.ndarray:
        """Image position(s) of chassis-frame point(s) ``local`` (..., 2)."""
        return self.center + local[..., :1] * self.xaxis + local[..., 1:2] * self.yaxis

    def mounts(self) -> np.ndarray:
        """(6, 2): where each part sits on the chassis."""
        return self.point(PART_CENTERS)

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Distance (design px) of image points (n, 2) to the chassis body with its parts' extent."""
        d = points - self.center
        sx, sy = np.linalg.norm(self.xaxis), np.linalg.norm(self.yaxis)
        lx = np.abs(d @ self.xaxis) / sx - (BODY[0] + 12.0) * sx
        ly = np.abs(d @ self.yaxis) / sy - (BODY[1] + 16.0) * sy
        return np.hypot(np.maximum(lx, 0.0), np.maximum(ly, 0.0))


def chassis_view(pose: np.ndarray) -> ChassisView:
    """The camera's view of a chassis pose (x, y, z in m; roll, pitch, yaw in degrees).

    A fixed camera above the person's side of the table: x to the right, y away from the
    person (up in the image), z up (up in the image and larger); roll and pitch foreshorten
    the chassis' width and length, yaw turns it in the image.
    """
    x, y, z, roll, pitch, yaw = (float(v) for v in pose)
    center = np.array([400.0 + 900.0 * x, 150.0 - 450.0 * y - 350.0 * z])
    scale = 0.8 + 2.0 * z
    c, s = np.cos(np.radians(yaw)), np.sin(np.radians(yaw))
    xaxis = scale * np.cos(np.radians(pitch)) * np.array([c, -s])
    yaxis = scale * np.cos(np.radians(roll)) * np.array([-s, -c])
    return ChassisView(center, xaxis, yaxis)


class StationRenderer:
    """Rasterizes the workspace at ``width`` x ``height``; ``render`` returns a new uint8 (H, W, 3) image."""

    def __init__(self, width: int, height: int, noise: int = 3, noise_frames: int = 8) -> None:
        if not (isinstance(width, int) and isinstance(height, int) and width >= 16 and height >= 6):
            raise ValueError(
                f"resolution must be two integers (width, height), at least (16, 6); got {(width, height)}"
            )
        self.width, self.height = width, height
        self.sx, self.sy = width / DESIGN_W, height / DESIGN_H
        self.x = (np.arange(width, dtype=np.float32) + 0.5) / self.sx  # design x of each pixel column
        self.y = (np.arange(height, dtype=np.float32) + 0.5) / self.sy
        self.pad = 0.33 / min(self.sx, self.sy)
        bank = np.random.default_rng(0x5EED).integers(-noise, noise + 1, (noise_frames, height, width, 3))
        self.noise = bank.astype(np.int16)
        self.gain = 1.0
        self._colors = {k: np.array(v, np.uint8) for k, v in COLORS.items()}
        self._tray_state: tuple[bool, ...] | None = None
        self._background = np.zeros((height, width, 3), np.uint8)
        self._robot = self._background
        self._robot_key: tuple[bytes, ...] | None = None
        self._robot_over: np.ndarray | None = None

    def set_lighting(self, gain: float) -> None:
        """Scale every colour by ``gain`` (an episode's illumination)."""
        self.gain = float(gain)
        self._colors = {
            k: np.clip(np.array(v) * self.gain, 0, 255).astype(np.uint8) for k, v in COLORS.items()
        }
        self._tray_state = None

    # -- primitives (design coordinates) ------------------------------------------------------------------

    def _window(self, x0: float, y0: float, x1: float, y1: float) -> tuple[int, int, int, int] | None:
        j0 = max(int(x0 * self.sx), 0)
        j1 = min(int(x1 * self.sx) + 2, self.width)
        i0 = max(int(y0 * self.sy), 0)
        i1 = min(int(y1 * self.sy) + 2, self.height)
        return None if j0 >= j1 or i0 >= i1 else (i0, i1, j0, j1)

    def rect(
        self, img: np.ndarray, center: np.ndarray, axis: np.ndarray, hx: float, hy: float, color: str
    ) -> None:
        """A rectangle with half sizes ``hx`` along unit vector ``axis`` and ``hy`` across it."""
        hx, hy = hx + self.pad, hy + self.pad
        cx, cy, ax, ay = float(center[0]), float(center[1]), float(axis[0]), float(axis[1])
        ex, ey = abs(ax) * hx + abs(ay) * hy, abs(ay) * hx + abs(ax) * hy
        w = self._window(cx - ex, cy - ey, cx + ex, cy + ey)
        if w is None:
            return
        i0, i1, j0, j1 = w
        dx = self.x[None, j0:j1] - np.float32(cx)
        dy = self.y[i0:i1, None] - np.float32(cy)
        along = dx * np.float32(ax) + dy * np.float32(ay)
        across = dy * np.float32(ax) - dx * np.float32(ay)
        mask = (np.abs(along) <= hx) & (np.abs(across) <= hy)
        img[i0:i1, j0:j1][mask] = self._colors[color]

    def disc(self, img: np.ndarray, center: np.ndarray, r: float, color: str) -> None:
        r = r + self.pad
        cx, cy = float(center[0]), float(center[1])
        w = self._window(cx - r, cy - r, cx + r, cy + r)
        if w is None:
            return
        i0, i1, j0, j1 = w
        dx = self.x[None, j0:j1] - np.float32(cx)
        dy = self.y[i0:i1, None] - np.float32(cy)
        img[i0:i1, j0:j1][dx * dx + dy * dy <= r * r] = self._colors[color]

    def segment(self, img: np.ndarray, p: np.ndarray, q: np.ndarray, half_width: float, color: str) -> None:
        d = q - p
        length = float(np.hypot(*d))
        if length > 1e-9:
            self.rect(img, (p + q) / 2, d / length, length / 2, half_width, color)

    def box(self, img: np.ndarray, x0: float, y0: float, x1: float, y1: float, color: str) -> None:
        w = self._window(x0, y0, x1, y1)
        if w is not None:
            i0, i1, j0, j1 = w
            cols = (self.x[j0:j1] >= x0) & (self.x[j0:j1] <= x1)
            rows = (self.y[i0:i1] >= y0) & (self.y[i0:i1] <= y1)
            img[i0:i1, j0:j1][rows[:, None] & cols[None, :]] = self._colors[color]

    # -- the scene ----------------------------------------------------------------------------------------

    def _tray_part(self, img: np.ndarray, part: int, at: np.ndarray) -> None:
        if part < 4:
            self.disc(img, at, 16.0, "wheel")
            self.disc(img, at, 10.0, RIMS[part])
        else:
            self.rect(img, at, np.array([1.0, 0.0]), 38.0, 7.0, PART_COLORS[part])

    def background(self, on_tray: np.ndarray) -> np.ndarray:
        """Table, wall and tray with the parts still on it (cached per tray state)."""
        state = tuple(bool(v) for v in on_tray)
        if state != self._tray_state:
            img = np.empty((self.height, self.width, 3), np.uint8)
            img[:] = self._colors["table"]
            shade = np.clip(1.0 - 0.12 * (self.y / DESIGN_H), 0, 1)[:, None, None]  # lighter far side
            img[:] = (img * shade).astype(np.uint8)
            self.box(img, 0.0, 0.0, DESIGN_W, 14.0, "wall")
            self.box(img, *TRAY, "tray_rim")
            x0, y0, x1, y1 = TRAY
            self.box(img, x0 + 6, y0 + 6, x1 - 6, y1 - 6, "tray")
            for part, present in enumerate(state):
                if present:
                    self._tray_part(img, part, TRAY_SLOTS[part])
            self._background, self._tray_state = img, state
        return self._background

    def robot_layer(self, view: ChassisView, installed: np.ndarray, on_tray: np.ndarray) -> np.ndarray:
        """Background, robot arm and the chassis with its installed parts (cached per view and parts).

        The robot holds still for most frames of an episode while the person works, so this layer
        is redrawn only when the chassis moves or a part is installed or taken; the person's arms
        and hands, drawn on top, are redrawn every frame.
        """
        background = self.background(on_tray)
        key = (view.center.tobytes(), view.xaxis.tobytes(), view.yaxis.tobytes(), installed.tobytes())
        if key == self._robot_key and background is self._robot_over:
            return self._robot
        img = background.copy()
        c = view.center
        self.segment(img, ROBOT_BASE, c, 11.0, "arm")
        sx, sy = float(np.hypot(*view.xaxis)), float(np.hypot(*view.yaxis))
        ux = view.xaxis / sx
        self.rect(img, c, ux, BODY[0] * sx, BODY[1] * sy, "body")
        (cx, cy), (hx, hy) = CABIN
        self.rect(img, view.point(np.array([cx, cy])), ux, hx * sx, hy * sy, "cabin")
        for part in (int(i) for i in np.flatnonzero(installed)):
            px, py = PART_HALF[part]
            at = view.point(PART_CENTERS[part])
            self.rect(img, at, ux, px * sx, py * sy, PART_COLORS[part])
            if part < 4:
                self.rect(img, at, ux, 10.0 * sx, 4.0 * sy, RIMS[part])
        self.rect(img, c, ux, 10.0 * sx, 10.0 * sy, "gripper")
        self._robot, self._robot_key, self._robot_over = img, key, background
        return img

    def render(
        self,
        view: ChassisView,
        installed: np.ndarray,
        on_tray: np.ndarray,
        hands: np.ndarray,
        held: list[list[int]],
        noise_index: int,
    ) -> np.ndarray:
        img = self.robot_layer(view, installed, on_tray).copy()
        for i in range(2):
            self.segment(img, SHOULDERS[i], hands[i], 13.0, "forearm")
        for i in range(2):
            self.disc(img, hands[i], 17.0, "skin")
            for k, part in enumerate(held[i]):
                dx = 0.0 if len(held[i]) == 1 else 18.0 * (2 * k - 1)
                self._tray_part(img, part, hands[i] + np.array([dx, -14.0]))
        noisy = img.astype(np.int16)
        noisy += self.noise[noise_index % len(self.noise)]
        np.clip(noisy, 0, 255, out=noisy)
        return noisy.astype(np.uint8)
