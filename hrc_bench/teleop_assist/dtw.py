"""Dynamic time warping and the TQC study's training score (HRC/TeleopAssist-v0).

The study trains novices against the agent's *guidance trajectory* and shows them, after each
session, a 0..100 score of how similar their motion was to it: 60 passes. Similarity is by
dynamic time warping: with ``d_ij`` the Euclidean distance between point ``i`` of one
trajectory and point ``j`` of the other, the cumulative cost is

    D(i, j) = d_ij + min(D(i-1, j), D(i, j-1), D(i-1, j-1)),    D(1, 1) = d_11,

and ``D(M, N)`` is the distance of an ``M``-point and an ``N``-point trajectory.

:func:`dtw_distance` computes it one anti-diagonal at a time (all cells with ``i + j = k``
depend only on the two diagonals before), so the ``M N`` cells take ``M + N - 1`` numpy
operations. :func:`training_score` turns it into the score: ``D(M, N) / max(M, N)`` (m; the
mean distance between matched points for trajectories of one length matched one to one, and
at least it otherwise; it does not grow with the trajectories' length), mapped linearly from
100 at 0 m to 0 at ``zero_at`` (10 cm by default). A score of 60 is a mean matched distance
of 4 cm, under the 5 cm the reaching task accepts as arrived.
"""

from __future__ import annotations

from typing import Any

import numpy as np

PASS_SCORE = 60.0
"""The study's pass mark: a novice scoring 60 has the skills for the test phase."""
ZERO_AT = 0.10
"""``D(M, N) / max(M, N)`` (m) that scores 0."""


def _as_trajectory(x: Any, name: str) -> np.ndarray:
    a = np.asarray(x, dtype=np.float64)
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2 or a.shape[0] == 0:
        raise ValueError(f"{name} must be a non-empty (T, D) array of points, got shape {np.shape(x)}")
    if not np.isfinite(a).all():
        raise ValueError(f"{name} must hold finite numbers only")
    return a


def cost_matrix(a: Any, b: Any) -> np.ndarray:
    """The (M, N) matrix of Euclidean distances ``d_ij`` between the points of two trajectories."""
    x, y = _as_trajectory(a, "a"), _as_trajectory(b, "b")
    if x.shape[1] != y.shape[1]:
        raise ValueError(f"trajectories must have points of one dimension, got {x.shape[1]} and {y.shape[1]}")
    diff = x[:, None, :] - y[None, :, :]
    return np.sqrt(np.einsum("ijk,ijk->ij", diff, diff))


def dtw_distance(a: Any, b: Any) -> float:
    """``D(M, N)`` of two trajectories (arrays of shape (M, D) and (N, D), or 1-D sequences)."""
    d = cost_matrix(a, b)
    m, n = d.shape
    # prev2 / prev1 hold D on diagonals k-2 and k-1, row i at index i + 1; index 0 and the rows
    # off a diagonal stay inf, so the cells outside the matrix never win the min.
    prev2 = np.full(m + 1, np.inf)
    prev1 = np.full(m + 1, np.inf)
    prev1[1] = d[0, 0]
    for k in range(1, m + n - 1):
        i = np.arange(max(0, k - n + 1), min(m - 1, k) + 1)
        cur = np.full(m + 1, np.inf)
        # D(i-1, j) = prev1[i], D(i, j-1) = prev1[i + 1], D(i-1, j-1) = prev2[i].
        cur[i + 1] = d[i, k - i] + np.minimum(np.minimum(prev1[i], prev1[i + 1]), prev2[i])
        prev2, prev1 = prev1, cur
    return float(prev1[m])


def dtw_distance_loop(a: Any, b: Any) -> float:
    """``D(M, N)`` by the direct O(M N) double loop of the definition (the reference for tests)."""
    d = cost_matrix(a, b).tolist()
    m, n = len(d), len(d[0])
    big = float("inf")
    acc = [[big] * n for _ in range(m)]
    for i in range(m):
        for j in range(n):
            if i == 0 and j == 0:
                best = 0.0
            else:
                best = min(
                    acc[i - 1][j] if i > 0 else big,
                    acc[i][j - 1] if j > 0 else big,
                    acc[i - 1][j - 1] if i > 0 and j > 0 else big,
                )
            acc[i][j] = d[i][j] + best
    return acc[m - 1][n - 1]


def training_score(operator: Any, guidance: Any, zero_at: float = ZERO_AT) -> float:
    """The study's 0..100 training score of an operator trajectory against the guidance trajectory.

    ``100 * (1 - (D(M, N) / max(M, N)) / zero_at)``, clipped to [0, 100]; 60 (``PASS_SCORE``)
    passes. Trajectories are (T, 3) positions (m), e.g. the operator's commands and the
    agent's commands from the same start, sampled at the same rate.
    """
    if not zero_at > 0:
        raise ValueError(f"zero_at must be a distance > 0 (m), got {zero_at}")
    x, y = _as_trajectory(operator, "operator"), _as_trajectory(guidance, "guidance")
    per_step = dtw_distance(x, y) / max(len(x), len(y))
    return float(min(100.0, max(0.0, 100.0 * (1.0 - per_step / zero_at))))


def passes(score: float) -> bool:
    """Whether a training score passes (the study's 60)."""
    return score >= PASS_SCORE
