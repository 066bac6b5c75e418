"""gymnasium-robotics' Fetch model, the robot both Fetch tasks build on (CobotPickPlace, TeleopAssist):
where its MJCF is, and the facts of its gripper and of the block both tasks hand it."""

from __future__ import annotations

import importlib.util
from pathlib import Path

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
