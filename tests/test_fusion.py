"""The Kalman fusion of two commands, its performance rules, and the DTW training score."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from hrc_bench.teleop_assist.dtw import (
    PASS_SCORE,
    cost_matrix,
    dtw_distance,
    dtw_distance_loop,
    passes,
    training_score,
)
from hrc_bench.teleop_assist.fusion import ConsensusRule, KalmanFusion, PerformanceRule

A, B = (0.1, 0.0, 0.05), (-0.1, 0.04, 0.15)


def settle(fusion: KalmanFusion, x1, x2, r1, r2, steps=200):
    for _ in range(steps):
        out = fusion.update(x1, x2, r1, r2)
    return np.array(out)


def test_equal_noise_averages():
    fusion = KalmanFusion()
    fused = settle(fusion, A, B, 1e-4, 1e-4)
    assert fused == pytest.approx((np.array(A) + np.array(B)) / 2, abs=1e-9)
    assert fusion.gain_1 == pytest.approx(fusion.gain_2) and fusion.weight_2 == pytest.approx(0.5)


def test_a_far_noisier_source_loses_its_weight():
    fusion = KalmanFusion()
    fused = settle(fusion, A, B, 1e-4, 1e2)
    assert fusion.weight_2 < 1e-5 and fusion.gain_2[0] < 1e-5
    assert fused == pytest.approx(A, abs=1e-4)
    fused = settle(fusion, A, B, 1e2, 1e-4)
    assert fusion.weight_2 > 1 - 1e-5 and fused == pytest.approx(B, abs=1e-4)


@pytest.mark.parametrize(("r1", "r2"), [(1e-4, 1e-4), (4e-4, 1e-4), (1e-5, 3e-3)])
def test_gain_blocks_match_the_matrix_kalman_filter(r1, r2):
    """G1, G2 are the columns of K = P^- H' (H P^- H' + R)^-1; the update is (I - KH) X^- + K Z."""
    dt, q = 0.1, 4.0
    fusion = KalmanFusion(dt=dt, accel_noise=q)
    F = np.array([[1, dt], [0, 1]])
    Q = q * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
    H = np.array([[1.0, 0.0], [1.0, 0.0]])
    R = np.diag([r1, r2])
    P = np.diag([fusion.initial_variance, fusion.initial_variance / dt**2])
    X = np.zeros((2, 3))  # per axis: position, velocity
    rng = np.random.default_rng(0)
    for _ in range(30):
        z1, z2 = rng.normal(0, 0.05, 3), rng.normal(0, 0.05, 3)
        Xp, Pm = F @ X, F @ P @ F.T + Q
        K = Pm @ H.T @ np.linalg.inv(H @ Pm @ H.T + R)
        G = K @ H
        X = (np.eye(2) - G) @ Xp + np.outer(K[:, 0], z1) + np.outer(K[:, 1], z2)
        P = (np.eye(2) - G) @ Pm
        fused = fusion.update(tuple(z1), tuple(z2), r1, r2)
        assert fusion.gain_1 == pytest.approx(K[:, 0], rel=1e-9)
        assert fusion.gain_2 == pytest.approx(K[:, 1], rel=1e-9)
        assert np.array(fused) == pytest.approx(X[0], abs=1e-12)
    assert fusion.gain_1[0] / fusion.gain_2[0] == pytest.approx(r2 / r1)


def test_performance_rule_gives_the_agent_authority_over_a_novice_and_back():
    rule, fusion = PerformanceRule(), KalmanFusion()
    agent = (0.0, 0.0, 0.1)
    weights = []
    # 3 s of an operator 8 cm off the guidance, then 9 s of one who follows it to within 5 mm.
    for t in range(120):
        off = 0.08 if t < 30 else 0.005
        operator = (agent[0] + off, agent[1], agent[2])
        r1, r2 = rule.variances(operator, agent)
        fusion.update(operator, agent, r1, r2)
        weights.append(fusion.weight_2)
        assert fusion.weight_2 == pytest.approx(r1 / (r1 + r2))
    assert weights[29] > 0.9  # far from expert level: the agent dominates
    assert weights[-1] < 0.55  # the gap closed: authority back to (about) equal
    assert all(a >= b - 1e-12 for a, b in itertools.pairwise(weights[30:]))  # it moves steadily
    assert rule.deviation == pytest.approx(0.005**2, rel=0.1)


def test_consensus_rule_is_symmetric_and_discounts_the_outlier():
    rule = ConsensusRule()
    fused = (0.0, 0.0, 0.1)
    r1, r2 = rule.variances((0.02, 0, 0.1), (-0.02, 0, 0.1), fused)
    assert r1 == r2
    for _ in range(20):
        r1, r2 = rule.variances((0.01, 0, 0.1), (0.1, 0, 0.1), fused)
    assert r2 > 10 * r1


def test_fusion_errors_are_one_line():
    for make in (
        lambda: KalmanFusion(dt=0),
        lambda: PerformanceRule(horizon=-1),
        lambda: ConsensusRule(floor=0),
    ):
        with pytest.raises(ValueError, match="> 0") as e:
            make()
        assert "\n" not in str(e.value)
    with pytest.raises(ValueError, match=r"command variances must be > 0, got r1=0"):
        KalmanFusion().update(A, B, 0.0, 1.0)


# -- DTW --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("seed", range(6))
def test_dtw_matches_the_direct_double_loop(seed):
    rng = np.random.default_rng(seed)
    m, n = rng.integers(1, 40, 2)
    a, b = rng.normal(size=(m, 3)), rng.normal(size=(n, 3))
    assert dtw_distance(a, b) == pytest.approx(dtw_distance_loop(a, b), rel=1e-12)
    assert dtw_distance(a, b) == pytest.approx(dtw_distance(b, a), rel=1e-12)


def test_dtw_on_hand_computed_sequences():
    assert dtw_distance([0, 1, 2], [0, 1, 2]) == 0.0
    assert dtw_distance([0, 1, 2], [0, 0, 1, 1, 2]) == 0.0  # a slower copy warps onto it
    # d = |a_i - b_j|; the best path (0,0) (1,1) (2,1): 1 + 0 + 1.
    assert dtw_distance([1, 2, 3], [0, 2]) == 2.0
    assert cost_matrix([[0, 0]], [[3, 4]]).tolist() == [[5.0]]


def test_dtw_is_vectorised_fast_enough_for_whole_episodes():
    import time

    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(300, 3)), rng.normal(size=(300, 3))

    def seconds(fn) -> float:
        start = time.perf_counter()
        fn(a, b)
        return time.perf_counter() - start

    # Best of 5, the two timed alternately: one run of 16 ms is easily preempted on a machine the
    # other test processes share, and alternating puts both under the same load (about 3.5x apart).
    vectorised = loop = float("inf")
    for _ in range(5):
        vectorised = min(vectorised, seconds(dtw_distance))
        loop = min(loop, seconds(dtw_distance_loop))
    assert vectorised < loop / 2


def test_training_score():
    line = np.linspace((0, 0, 0.2), (0.1, 0.1, 0.02), 20)
    assert training_score(line, line) == 100.0
    slower = np.linspace((0, 0, 0.2), (0.1, 0.1, 0.02), 45)
    assert training_score(slower, line) > 95  # the same path at another pace
    across = 0.03 * np.array([1, -1, 0]) / np.sqrt(2)  # 3 cm off the path all along, at right angles
    assert training_score(line + across, line) == pytest.approx(70)
    assert training_score(line + np.array([0.2, 0, 0]), line) == 0.0
    assert passes(PASS_SCORE) and not passes(59.9)
    with pytest.raises(ValueError, match=r"operator must be a non-empty \(T, D\) array"):
        training_score([], line)
    with pytest.raises(ValueError, match="points of one dimension"):
        dtw_distance(np.zeros((3, 2)), np.zeros((3, 3)))


def test_training_score_ranks_the_partners():
    """An expert operator passes against the agent's guidance; a held-out novice does not."""
    import gymnasium as gym

    import hrc_bench  # noqa: F401
    from hrc_bench.evaluation.protocol import run_episode
    from hrc_bench.teleop_assist.expert import ScriptedTeleopGuidance

    def trajectory(control, human, seed):
        env = gym.make("HRC/TeleopAssist-v0", control=control, human=human)
        ep = run_episode(env, ScriptedTeleopGuidance(), seed=seed)
        return np.array([o["observation"][13:16] for o in ep.observations])

    for seed in range(3):
        guidance = trajectory("agent", None, seed)
        expert = training_score(trajectory("human", "expert", seed), guidance)
        novice = training_score(trajectory("human", "lost-novice", seed), guidance)
        assert expert >= PASS_SCORE > novice
