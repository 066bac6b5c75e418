"""HRC/TeleopAssist-v0's scripted guidance (the normalization's 1, the demonstrations' expert)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np


class ScriptedTeleopGuidance:
    """TeleopAssist's scripted expert (the 1), the agent's guidance: straight to the goal, or pick and place.

    It reads only the observation. Its action moves the commanded position (observation
    13-15) toward a sub-goal at up to 2.5 cm per step along each axis. Reach (the object is the
    goal): the ball's centre, gripper closed. Pick-and-place: with the cube not between its
    fingers it opens the gripper, moves 5 cm above the cube, descends to it and closes when
    the grip point is within 5 mm of the cube's centre; holding it, it carries it to the
    target with the gripper closed.
    """

    privileged = False
    method = "Scripted expert guidance (straight to the goal)"

    STEP = 0.025  # m per unit action (the env's MAX_STEP)

    def reset(self, seed: int) -> None:
        pass

    def __call__(self, obs: Any, env: Any = None) -> Any:
        o = np.asarray(obs["observation"], dtype=np.float64).tolist()
        target = np.asarray(obs["desired_goal"], dtype=np.float64).tolist()
        gx, gy, gz = o[0:3]
        ox, oy, oz = o[3:6]
        rx, ry, rz = o[6:9]
        opening = o[12]
        cmd = o[13:16]
        grip = 1.0
        if abs(ox - target[0]) + abs(oy - target[1]) + abs(oz - target[2]) < 1e-6:  # reach: the ball
            goal = target
        else:
            held = 0.035 < opening < 0.056 and math.hypot(rx, ry) < 0.02 and abs(rz) < 0.02
            if held:
                goal = target
            elif math.hypot(rx, ry) > 0.01:  # above the cube, fingers open
                goal, grip = [ox, oy, oz + 0.05], -1.0
            elif gz - oz > 0.005:  # down around it
                goal, grip = [ox, oy, oz], -1.0
            else:  # close
                goal = [gx, gy, gz]
        s = self.STEP
        action = [(goal[0] - cmd[0]) / s, (goal[1] - cmd[1]) / s, (goal[2] - cmd[2]) / s, grip]
        return np.clip(np.array(action, dtype=np.float32), -1.0, 1.0)
