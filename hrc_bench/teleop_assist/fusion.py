"""Kalman fusion of two Cartesian position commands (HRC/TeleopAssist-v0's shared control).

The TQC study fuses the operator's command ``x_m1`` and the agent's ``x_m2`` with a Kalman
filter before they go to the robot. Per axis, the state is the fused command
``X = [position, velocity]`` under a constant-velocity model (white acceleration noise of
spectral density ``accel_noise``, (m/s^2)^2 s); the observation is ``Z = [x_m1, x_m2]`` with
``H = [[1, 0], [1, 0]]`` and ``R = diag(r1, r2)`` (m^2). One update gives

    X(k) = (I - G(k)) X^-(k) + G1(k) x_m1(k) + G2(k) x_m2(k),    G(k) = K(k) H = [G1 + G2, 0],

where ``X^-`` is the prediction and ``G1``, ``G2`` (the two columns of the Kalman gain ``K``,
each a (position, velocity) pair) are the *gain blocks* of the two commands. Both measure the
same position, so ``G1 / G2 = r2 / r1``: a command's weight falls as its variance grows, and
the *agent's weight* ``G2[0] / (G1[0] + G2[0]) = r1 / (r1 + r2)``. The three axes share one
covariance (their variances are equal), so a step costs a handful of float operations.

The variances follow the study's performance rule (:class:`PerformanceRule`): the operator's
variance is a floor plus their recent mean squared deviation from the agent's guidance, the
agent's is fixed. An operator far from the expert's commands gets a large variance and the
agent dominates; as the gap narrows the operator's variance falls toward the floor and
authority moves back to them (to ``agent_variance / (floor + agent_variance)`` of the
measurement weight). Two human partners (:class:`ConsensusRule`) are each measured against
the previous fused command instead, as neither is the expert.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

Vec3 = tuple[float, float, float]


class KalmanFusion:
    """Fuses two position commands per axis with a constant-velocity Kalman filter; see the module docstring."""

    def __init__(self, dt: float = 0.1, accel_noise: float = 4.0, initial_variance: float = 1e-4) -> None:
        if not (dt > 0 and accel_noise > 0 and initial_variance > 0):
            raise ValueError(
                f"KalmanFusion needs dt, accel_noise and initial_variance > 0, got {dt}, {accel_noise}, {initial_variance}"
            )
        self.dt = dt
        self.accel_noise = accel_noise
        self.initial_variance = initial_variance
        q = accel_noise
        self._q = (q * dt**3 / 3.0, q * dt**2 / 2.0, q * dt)  # Q of white acceleration: q00, q01, q11
        self.reset((0.0, 0.0, 0.0))

    def reset(self, position: Vec3, velocity: Vec3 = (0.0, 0.0, 0.0)) -> None:
        """Start from a known command (the robot's start), with a small initial uncertainty."""
        self.position = [float(v) for v in position]
        self.velocity = [float(v) for v in velocity]
        v0 = self.initial_variance
        self._p = [v0, 0.0, v0 / self.dt**2]  # covariance p00, p01 (= p10), p11
        self.gain_1: tuple[float, float] = (0.0, 0.0)
        """G1: (position, velocity) gain of command 1, the operator's (1 and 1/s)."""
        self.gain_2: tuple[float, float] = (0.0, 0.0)
        """G2: the same for command 2, the agent's (or the second partner's)."""

    @property
    def weight_2(self) -> float:
        """Command 2's share of the position gain, ``G2[0] / (G1[0] + G2[0])`` (the agent's weight)."""
        total = self.gain_1[0] + self.gain_2[0]
        return self.gain_2[0] / total if total > 0 else 0.5

    def predict(self) -> Vec3:
        """The predicted command ``X^-`` position of the next step (without changing the filter)."""
        dt = self.dt
        p, v = self.position, self.velocity
        return (p[0] + dt * v[0], p[1] + dt * v[1], p[2] + dt * v[2])

    def update(self, x1: Vec3, x2: Vec3, r1: float, r2: float) -> Vec3:
        """One step: predict, then fuse commands ``x1`` and ``x2`` (m) of variances ``r1``, ``r2`` (m^2)."""
        if not (r1 > 0 and r2 > 0):
            raise ValueError(f"command variances must be > 0, got r1={r1}, r2={r2}")
        dt = self.dt
        p00, p01, p11 = self._p
        q00, q01, q11 = self._q
        # Predict: P^- = F P F' + Q, F = [[1, dt], [0, 1]].
        m00 = p00 + 2.0 * dt * p01 + dt * dt * p11 + q00
        m01 = p01 + dt * p11 + q01
        m11 = p11 + q11
        # K = P^- H' S^-1 with S = H P^- H' + R: both columns are (m00, m01) scaled by r2 and r1.
        det = m00 * (r1 + r2) + r1 * r2
        k1p, k1v = m00 * r2 / det, m01 * r2 / det
        k2p, k2v = m00 * r1 / det, m01 * r1 / det
        self.gain_1, self.gain_2 = (k1p, k1v), (k2p, k2v)
        g0, g1 = k1p + k2p, k1v + k2v  # G = K H = [[g0, 0], [g1, 0]]
        self._p = [(1.0 - g0) * m00, (1.0 - g0) * m01, m11 - g1 * m01]
        pos, vel = self.position, self.velocity
        for i in range(3):
            pred_p = pos[i] + dt * vel[i]
            innov1 = x1[i] - pred_p
            innov2 = x2[i] - pred_p
            pos[i] = pred_p + k1p * innov1 + k2p * innov2
            vel[i] = vel[i] + k1v * innov1 + k2v * innov2
        return (pos[0], pos[1], pos[2])


@dataclass
class PerformanceRule:
    """The operator's and the agent's command variances from the operator's recent performance.

    Performance is the operator's mean squared deviation from the agent's guidance (m^2),
    an exponential moving average over ``horizon`` seconds. The operator's variance is
    ``operator_floor`` plus it; the agent's is ``agent_variance``. At equal variances (an
    operator who commands what the expert would) the weights are equal; with the defaults, an
    operator 5 cm off the guidance leaves the agent about 0.9 of the weight.
    """

    dt: float = 0.1
    horizon: float = 1.0
    """Time constant (s) of the deviation's moving average."""
    operator_floor: float = 4e-4
    """The operator's variance when they follow the guidance exactly (m^2; (2 cm)^2)."""
    agent_variance: float = 4e-4
    """The agent's (the expert's) variance (m^2)."""
    deviation: float = 0.0
    """The current mean squared deviation (m^2)."""

    def __post_init__(self) -> None:
        if not (self.dt > 0 and self.horizon > 0 and self.operator_floor > 0 and self.agent_variance > 0):
            raise ValueError(
                f"PerformanceRule needs dt, horizon, operator_floor and agent_variance > 0, got {self}"
            )
        self._alpha = 1.0 - math.exp(-self.dt / self.horizon)

    def reset(self) -> None:
        self.deviation = 0.0

    def variances(self, operator: Vec3, guidance: Vec3) -> tuple[float, float]:
        """(operator variance, agent variance) after seeing this step's two commands."""
        d2 = (
            (operator[0] - guidance[0]) ** 2
            + (operator[1] - guidance[1]) ** 2
            + (operator[2] - guidance[2]) ** 2
        )
        self.deviation += self._alpha * (d2 - self.deviation)
        return self.operator_floor + self.deviation, self.agent_variance


@dataclass
class ConsensusRule:
    """Two partners' variances: each one's recent mean squared deviation from the fused command.

    Neither partner is the expert, so each is measured against the command the two of them
    produced the step before; a partner who pulls away from the joint command loses weight.
    Equal partners get equal weights on average.
    """

    dt: float = 0.1
    horizon: float = 1.0
    floor: float = 4e-4
    """Each partner's variance when they command the fused command exactly (m^2)."""

    def __post_init__(self) -> None:
        if not (self.dt > 0 and self.horizon > 0 and self.floor > 0):
            raise ValueError(f"ConsensusRule needs dt, horizon and floor > 0, got {self}")
        self._alpha = 1.0 - math.exp(-self.dt / self.horizon)
        self.reset()

    def reset(self) -> None:
        self.deviation_1 = 0.0
        self.deviation_2 = 0.0

    def variances(self, x1: Vec3, x2: Vec3, fused: Vec3) -> tuple[float, float]:
        a = self._alpha
        d1 = (x1[0] - fused[0]) ** 2 + (x1[1] - fused[1]) ** 2 + (x1[2] - fused[2]) ** 2
        d2 = (x2[0] - fused[0]) ** 2 + (x2[1] - fused[1]) ** 2 + (x2[2] - fused[2]) ** 2
        self.deviation_1 += a * (d1 - self.deviation_1)
        self.deviation_2 += a * (d2 - self.deviation_2)
        return self.floor + self.deviation_1, self.floor + self.deviation_2
