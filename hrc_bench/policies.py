"""Built-in reference policies: the normalization anchors and the demonstrators.

A policy maps an observation to an action: ``policy(obs) -> action``. A *privileged*
policy (``privileged = True``) also reads the env's internal state, as a scripted expert or
a human demonstrator does (they know the product they intend); the protocol passes it the
unwrapped env as ``policy(obs, env=...)``. ``reset(seed)`` is called at each episode start.
"""

from __future__ import annotations

import math
from typing import Any, Protocol

import numpy as np

from hrc_bench.evaluation.seeding import DEMONSTRATOR_STREAM


class Policy(Protocol):
    def __call__(self, obs: Any) -> Any: ...


def next_block(env: Any) -> int:
    """The first unused block with the letter the person needs next (LetterAssembly)."""
    blocks = env.free_blocks(env.needed_letter)
    if not blocks:
        raise RuntimeError(f"no free block {env.needed_letter!r} is left; the episode is at a dead end")
    return blocks[0]


class RandomPolicy:
    """Uniformly random actions from a seeded generator (the 0 of the normalized score)."""

    privileged = False
    method = "Random policy"

    def __init__(self, action_space: Any, seed: int = 0) -> None:
        self.action_space = action_space
        self.rng = np.random.default_rng(seed)

    def reset(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)

    def __call__(self, obs: Any, env: Any = None) -> Any:
        if hasattr(self.action_space, "n"):
            return np.int64(self.rng.integers(self.action_space.n))
        low, high = self.action_space.low, self.action_space.high
        return self.rng.uniform(low, high).astype(self.action_space.dtype)


class ExpertPolicy:
    """The scripted expert that follows the oracle: always offers the part the person needs (the 1)."""

    privileged = True
    method = "Scripted expert (follows the oracle)"

    def reset(self, seed: int) -> None:
        pass

    def __call__(self, obs: Any, env: Any = None) -> Any:
        return np.int64(next_block(env))


class NoisyDemonstrator:
    """A non-expert demonstrator: the expert, but with probability ``error_rate`` a random free block."""

    privileged = True

    def __init__(self, error_rate: float = 0.2, seed: int = 0) -> None:
        if not 0.0 <= error_rate <= 1.0:
            raise ValueError(f"error_rate must be in [0, 1], got {error_rate}")
        self.error_rate = error_rate
        self.rng = np.random.default_rng([seed, DEMONSTRATOR_STREAM])

    def reset(self, seed: int) -> None:
        self.rng = np.random.default_rng([seed, DEMONSTRATOR_STREAM])

    def __call__(self, obs: Any, env: Any = None) -> Any:
        if self.rng.random() < self.error_rate:
            free = env.free_blocks()
            return np.int64(free[self.rng.integers(len(free))])
        return np.int64(next_block(env))


class ScriptedCollector:
    """WarehouseCollect's scripted controller (the 1): drives to the nearest remaining box.

    It knows where the boxes are (privileged), turns on the spot toward the nearest one, drives
    to it steering in proportion to the heading error, and backs off from walls it bumps into:
    the joystick helper's steering without its noise, all the time.
    """

    privileged = True
    method = "Scripted controller (drives to the nearest box)"

    def __init__(self) -> None:
        from hrc_bench.humans.joystick_helper import JoystickHelper, JoystickHelperProfile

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


BUILTIN = ("random", "expert")


def builtin_policy(name: str, env: Any) -> Any:
    """A built-in policy by name, for ``hrc-bench evaluate --policy builtin:NAME``.

    ``expert`` is the task card's ``[task] expert`` (``"module:callable"``), found from the env's id:
    ``env`` must come from ``gym.make``.
    """
    if name == "random":
        return RandomPolicy(env.action_space)
    if name == "expert":
        from hrc_bench.cards import load_card
        from hrc_bench.registration import load_callable

        spec = getattr(env, "spec", None)
        if spec is None:
            raise ValueError(
                "builtin:expert needs an env made by gymnasium.make: its id names the task card, "
                "whose [task] expert is the policy"
            )
        return load_callable(load_card(spec.id).expert)()
    raise ValueError(f"unknown built-in policy {name!r}; known: {', '.join(BUILTIN)}")
