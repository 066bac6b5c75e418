"""HRC/WarehouseCollect-v0's scripted collector (the normalization's 1)."""

from __future__ import annotations

from typing import Any

import numpy as np


class ScriptedCollector:
    """WarehouseCollect's scripted controller (the 1): drives to the nearest remaining box.

    It knows where the boxes are (privileged), turns on the spot toward the nearest one, drives
    to it steering in proportion to the heading error, and backs off from walls it bumps into:
    the joystick helper's steering without its noise, all the time.
    """

    privileged = True
    method = "Scripted controller (drives to the nearest box)"

    def __init__(self) -> None:
        from hrc_bench.warehouse_collect.human import JoystickHelper, JoystickHelperProfile

        self.helper = JoystickHelper(JoystickHelperProfile(name="scripted"))

    def reset(self, seed: int) -> None:
        self.helper.reset(np.random.default_rng(seed))

    def __call__(self, obs: Any, env: Any = None) -> Any:
        pose = env.robot_pose()
        boxes = env.remaining_boxes()
        if not boxes:
            return np.array([0.5, 0.5], dtype=np.float32)
        self.helper.observe(pose, boxes)
        left, right = self.helper.command(pose, boxes, env.last_observation)
        return np.array([(left + 1) / 2, (right + 1) / 2], dtype=np.float32)
