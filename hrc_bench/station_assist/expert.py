"""HRC/StationAssist-v0's reference policies: the oracle that knows the person's plan (the
normalization's 1) and the robot that always holds."""

from __future__ import annotations

from typing import Any

import numpy as np


class HoldPolicy:
    """Always holds: the robot never moves (a reference row: the person waits forever)."""

    privileged = False

    def __init__(self, env: Any = None) -> None:
        pass

    def reset(self, seed: int) -> None:
        pass

    def __call__(self, obs: Any, env: Any = None) -> np.int64:
        return np.int64(0)


class StationOracle:
    """Knows the person's plan (a privileged reference policy): brings the chassis to the next
    station as soon as the person's hands are clear, and holds while a hand is near or on its way."""

    privileged = True

    def __init__(self, env: Any = None) -> None:
        pass

    def reset(self, seed: int) -> None:
        pass

    def __call__(self, obs: Any, env: Any = None) -> np.int64:
        person = env.person
        if person.phase == "done" or person.engaged or env.hazard():
            return np.int64(0)
        return np.int64(0 if env.at_station() == person.needed_station else person.needed_station)
