"""HRC/CobotPickPlace-v0's scripted pick and place (the normalization's 1, the datasets' expert)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np


class ScriptedPickPlace:
    """CobotPickPlace's scripted expert (the 1): picks the block and places it on the target.

    It reads only the observation (its 22 values say everything it needs), so it acts the
    same in every phase and after a drop it picks the block up again. Without the block in
    its fingers it opens the gripper, turns to the block's yaw, moves above the block (fingertips
    1 cm clear of its top), descends around it and closes; holding the block in the pick
    sub-task it lifts it to the desired position; in the place sub-task it carries it toward
    the target, lowering it as it closes in (never higher than 5 cm above the table), and
    opens the gripper when the block rests on the target. While the arm is held for a stop
    gesture (observation 21) it commands no motion and keeps the gripper as it is.
    """

    privileged = False
    method = "Scripted pick-and-place controller"

    STEP = 0.025  # m per unit translation action (the env's MAX_TRANSLATION)
    TURN = 0.2  # rad per unit rotation action (the env's MAX_ROTATION)

    def reset(self, seed: int) -> None:
        pass

    def __call__(self, obs: Any, env: Any = None) -> Any:
        o = np.asarray(obs, dtype=np.float64).tolist()
        gx, gy, gz = o[0:3]
        rx, ry, rz = o[7:10]
        tx, ty, tz = o[10:13]
        dx, dy, dz = o[13:16]
        yaw, opening, paused = o[19], o[20], o[21]
        ox, oy, oz = gx + rx, gy + ry, gz + rz
        # The block is held when the fingers are closed on its 5 cm and it is between them.
        held = 0.035 < opening < 0.056 and math.hypot(rx, ry) < 0.02 and abs(rz) < 0.02
        if paused:
            return np.array([0, 0, 0, 0, 0, 0, 1.0 if opening < 0.056 else -1.0], dtype=np.float32)
        placing = abs(dx - tx) + abs(dy - ty) + abs(dz - tz) < 1e-6  # the desired position is the target
        grip, turn = 1.0, 0.0
        if not held:
            off = math.hypot(rx, ry)
            if placing and math.hypot(ox - tx, oy - ty) < 0.03 and oz < 0.03:  # released on the target
                goal, grip = (gx, gy, gz + self.STEP), -1.0
            elif off > 0.012:  # above the block, fingertips clear of its top
                goal, grip, turn = (ox, oy, oz + 0.055), -1.0, yaw
            elif off > 0.006 or abs(yaw) > 0.05 or gz - oz > 0.006:  # down around it
                goal, grip, turn = (ox, oy, oz), -1.0, yaw
            else:  # close
                goal = (gx, gy, gz)
        elif not placing:  # lift it to the desired position
            goal = (gx + dx - ox, gy + dy - oy, gz + dz - oz)
        else:
            off = math.hypot(tx - ox, ty - oy)
            if off > 0.005 or oz > tz + 0.005:  # carry it there, lowering it on the way
                goal = (gx + tx - ox, gy + ty - oy, gz + tz + 0.002 + min(0.05, off) - oz)
            else:  # release it
                goal, grip = (gx, gy, gz), -1.0
        s, r = self.STEP, self.TURN
        action = [(goal[0] - gx) / s, (goal[1] - gy) / s, (goal[2] - gz) / s, 0.0, 0.0, turn / r, grip]
        return np.clip(np.array(action, dtype=np.float32), -1.0, 1.0)
