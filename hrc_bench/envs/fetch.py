"""gymnasium-robotics' Fetch model, the robot both Fetch tasks build on (CobotPickPlace, TeleopAssist):
where its MJCF is, and the facts of its gripper and of the block both tasks hand it."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from hrc_bench.envs.common import offscreen_renderer

ORIGIN = (1.32, 0.75, 0.4)
"""The workspace frame's origin in the Fetch model's world frame (m): on the table, before the robot."""

FINGER_OPEN = 0.05
"""Finger joint target (m) of a fully open gripper; 0 is closed."""

HALF = 0.025
"""Half the edge of the cubic object (a 5 x 5 cm block, as the study's larger one)."""
GRIP_OFFSET = 0.02
"""The grip point (site ``robot0:grip``) is 2 cm from the welded gripper link along its axis."""


def fetch_model_path() -> Path:
    """gymnasium-robotics' Fetch pick-and-place model (``pick_and_place.xml``), or a one-line error."""
    spec = importlib.util.find_spec("gymnasium_robotics")  # found without importing it (slow, noisy)
    if spec is None or not spec.submodule_search_locations:
        raise ImportError(
            "HRC/CobotPickPlace-v0 and HRC/TeleopAssist-v0 build on gymnasium-robotics' Fetch model: "
            "pip install 'gymnasium-robotics>=1.4,<1.5'"
        )
    path = (
        Path(next(iter(spec.submodule_search_locations))) / "envs" / "assets" / "fetch" / "pick_and_place.xml"
    )
    if not path.is_file():
        raise ImportError(f"gymnasium-robotics has no Fetch model at {path}; install gymnasium-robotics 1.4")
    return path


class FetchView:
    """``render()`` and ``close()`` of the Fetch tasks: the table seen from across it, offscreen, at
    ``render_size`` pixels square. A task sets ``VIEW``: the look-at point's height above
    :data:`ORIGIN`, the camera's distance (m) and elevation (degrees)."""

    VIEW: tuple[float, float, float]
    render_mode: str | None
    render_size: int
    _m: Any
    _d: Any
    _renderer: Any = None
    _camera: Any = None

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn("render() called without render_mode; make the env with render_mode='rgb_array'")
            return None
        if self._renderer is None:
            import mujoco

            size = self.render_size
            self._renderer = offscreen_renderer(self._m, size, size)
            height, distance, elevation = self.VIEW
            cam = mujoco.MjvCamera()
            cam.lookat[:] = (ORIGIN[0], ORIGIN[1], ORIGIN[2] + height)
            cam.distance, cam.azimuth, cam.elevation = distance, 180.0, elevation
            self._camera = cam
        self._renderer.update_scene(self._d, camera=self._camera)
        result: np.ndarray = self._renderer.render()
        return result

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
        self._renderer = None
