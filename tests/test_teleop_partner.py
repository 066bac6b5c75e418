"""The teleop partner: the statistics its parameters promise, its profiles, its calibration."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import hrc_bench  # noqa: F401
from hrc_bench.cards import load_card
from hrc_bench.evaluation.protocol import episode_seed, run_episode
from hrc_bench.humans.profiles import profile_names
from hrc_bench.teleop_assist.human import DT, TeleopPartner, TeleopPartnerProfile, min_jerk
from hrc_bench.teleop_assist.profiles import TELEOP_NAMES, TELEOP_PARTNERS, get_teleop_profile

START = (0.0, 0.0, 0.2)
BALL = (0.1, -0.05, 0.02)
STILL = {"noise": 0.0, "tremor": 0.0, "perception_bias": (0.0, 0.0, 0.0), "amplitude_sd": 0.0}


def commands(profile: TeleopPartnerProfile, steps: int, seed: int = 0, ee=START) -> np.ndarray:
    """The partner's arriving commands while the robot stays at ``ee`` (open loop)."""
    partner = TeleopPartner(profile)
    partner.reset(np.random.default_rng(seed), START)
    return np.array([partner.step(ee, BALL, BALL) for _ in range(steps)])


@pytest.mark.parametrize("latency", [0, 1, 3, 6])
def test_latency_is_exactly_k_steps(latency):
    base = TeleopPartnerProfile(name="t", latency=0)
    late = TeleopPartnerProfile(name="t", latency=latency)
    now, delayed = commands(base, 40), commands(late, 40)
    assert np.array_equal(delayed[latency:], now[: 40 - latency])
    assert np.array_equal(delayed[:latency, :3], np.tile(START, (latency, 1)))  # the start, repeated


@pytest.mark.parametrize("noise", [0.002, 0.01])
def test_command_noise_has_the_profile_sd(noise):
    # A partner who rests the whole episode (30 s): its commands are the start plus the noise.
    resting = TeleopPartnerProfile(name="t", reaction_time=(30.0, 0.0), noise=noise, tremor=0.0, latency=0)
    c = np.concatenate([commands(resting, 300, seed=s) for s in range(14)])[:, :3] - np.array(START)
    c = c[:, :2]  # z sits at the workspace's top: clipped
    assert abs(c.std() / noise - 1) < 0.05 and abs(c.mean()) < 4 * noise / math.sqrt(c.size)


def test_tremor_has_the_profile_amplitude_and_frequency():
    shaky = TeleopPartnerProfile(
        name="t", reaction_time=(30.0, 0.0), noise=0.0, tremor=0.004, tremor_hz=2.0, latency=0
    )
    x = commands(shaky, 300)[:, 0]  # resting the whole episode
    assert np.abs(x).max() == pytest.approx(0.004, rel=0.02)
    spectrum = np.abs(np.fft.rfft(x))
    assert np.fft.rfftfreq(300, DT)[spectrum.argmax()] == pytest.approx(2.0)


@pytest.mark.parametrize(("mean", "sd"), [(0.5, 0.0), (1.2, 0.0), (0.8, 0.3)])
def test_reaction_time(mean, sd):
    profile = TeleopPartnerProfile(name="t", reaction_time=(mean, sd), latency=0, **STILL)
    first_moves = []
    for seed in range(200 if sd else 3):
        c = commands(profile, 60, seed=seed)
        first_moves.append(int(np.argmax(np.abs(c[:, :3] - START).max(axis=1) > 0)))  # 0-based step
    # The hand rests for round(reaction / 0.1 s) steps and moves in the next one.
    if sd == 0:
        assert set(first_moves) == {round(mean / DT)}
    else:
        assert np.mean(first_moves) * DT == pytest.approx(mean, abs=0.05)
        assert np.std(first_moves) * DT == pytest.approx(sd, abs=0.05)


def test_submovement_is_minimum_jerk_with_the_profile_peak_speed_and_overshoot():
    profile = TeleopPartnerProfile(name="t", reaction_time=(0.0, 0.0), overshoot=0.2, latency=0, **STILL)
    c = commands(profile, 60)[:, :3]
    error = np.array(BALL) - np.array(START)
    end = np.array(START) + 1.2 * error  # 20% past the ball
    end[2] = max(end[2], 0.0)  # the workspace floor
    n = math.ceil(1.875 * np.linalg.norm(end - START) / profile.peak_speed / DT)
    assert c[n - 1] == pytest.approx(end, abs=1e-12)  # the first submovement ends there
    s = np.arange(1, n + 1) / n
    assert np.allclose(c[:n], START + np.outer([min_jerk(v) for v in s], end - START), atol=1e-12)
    speed = np.linalg.norm(np.diff(c[:n], axis=0), axis=1).max() / DT
    assert speed == pytest.approx(profile.peak_speed, rel=0.1)
    assert min_jerk(0.0) == 0 and min_jerk(1.0) == 1 and min_jerk(0.5) == 0.5


def test_corrective_looks_remove_the_skill_share_of_the_misjudgement():
    profile = TeleopPartnerProfile(name="t", perception_bias=(0.05, 0.03, 0.02), skill=0.4)
    partner = TeleopPartner(profile)
    partner.reset(np.random.default_rng(3), START)
    first = list(partner.bias)
    while partner.submovements < 3:
        partner.step(START, BALL, BALL)
    while partner._move is not None:  # the third submovement finishes
        partner.step(START, BALL, BALL)
    assert partner.bias == pytest.approx([b * 0.6**3 for b in first])


def test_partner_holds_within_its_tolerance_and_reaches_in_closed_loop():
    env = gym.make("HRC/TeleopAssist-v0", control="human", human="expert")
    episodes = [run_episode(env, lambda obs: np.zeros(4, np.float32), seed=s) for s in range(10)]
    assert all(ep.info["is_success"] for ep in episodes)
    assert np.mean([ep.info["operation_time"] for ep in episodes]) < 3.0
    assert all(ep.info["operator_effort"] > 0.15 for ep in episodes)  # at least the way down


def test_same_generator_same_partner_and_streams():
    def run(seed):
        return commands(get_teleop_profile("shaky-novice"), 100, seed=seed).tolist()

    assert run(1) == run(1) and run(1) != run(2)


def test_named_profiles_resolve_and_cover_the_card():
    for name in TELEOP_NAMES:
        assert get_teleop_profile(name).name == name
    assert profile_names("teleop_partner") == TELEOP_NAMES
    card = load_card("HRC/TeleopAssist-v0")
    assert card.human_kind == "teleop_partner"
    for name in (*card.train_humans, *card.test_humans, card.demonstrator):
        get_teleop_profile(name)
    expert, novice = get_teleop_profile("expert"), get_teleop_profile("novice")
    assert expert.peak_speed > novice.peak_speed and expert.skill > novice.skill
    assert max(expert.perception_bias) < min(novice.perception_bias) and expert.latency < novice.latency
    assert set(TELEOP_PARTNERS) >= set(card.test_humans)


@pytest.mark.parametrize(
    ("name", "field", "value"),
    [
        ("latency-4", "latency", 4),
        ("noisy-0.02", "noise", 0.02),
        ("tremor-0.01", "tremor", 0.01),
        ("skill-0.3", "skill", 0.3),
    ],
)
def test_parameterised_profiles(name, field, value):
    profile = get_teleop_profile(name)
    assert getattr(profile, field) == value
    assert profile.peak_speed == TeleopPartnerProfile().peak_speed


def test_profile_errors_are_one_line():
    with pytest.raises(
        ValueError, match=r"unknown human profile 'grumpy' for the teleop partner; known profiles: expert"
    ) as e:
        get_teleop_profile("grumpy")
    assert "\n" not in str(e.value)
    with pytest.raises(TypeError, match="TeleopPartnerProfile"):
        get_teleop_profile(3)
    with pytest.raises(ValueError, match=r"'x': skill must be in \[0, 1\], got 1.5"):
        TeleopPartnerProfile(name="x", skill=1.5)
    with pytest.raises(ValueError, match=r"latency must be an integer in \[0, 300\] \(steps\)"):
        TeleopPartnerProfile(name="x", latency=1.5)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="unknown task 'stack'"):
        TeleopPartner(TeleopPartnerProfile(), task="stack")


def human_human_episodes(env_id: str, seeds: int) -> tuple[list[bool], list[float]]:
    """Success of each episode, and the operation time of the successful ones, of two held-out novices
    of each test profile in ``control="human_human"`` (reset seeds ``episode_seed(1000, i)``)."""
    success, times = [], []
    for partner in load_card("HRC/TeleopAssist-v0").test_humans:
        env = gym.make(env_id, control="human_human", human=partner)
        for i in range(seeds):
            ep = run_episode(env, lambda obs: np.zeros(4, np.float32), seed=episode_seed(1000, i))
            success.append(ep.info["is_success"])
            if ep.info["is_success"]:
                times.append(ep.info["operation_time"])
    return success, times


def test_human_human_calibration_lands_near_the_study():
    """Two held-out novices per pair reach the ball about as often and as fast as the study's pairs.

    The study: 44.0 +- 27.2% success, 8.0 +- 3.5 s. Here 20 seeds per profile, with room for their
    sampling error. The full calibration (2026-12), as measured:

    **Calibration** (reach). The held-out novices (``hesitant-novice``, ``shaky-novice``,
    ``hasty-novice``, ``lost-novice``; :data:`hrc_bench.teleop_assist.profiles.TELEOP_PARTNERS`)
    were tuned, mainly through their depth misjudgement, skill, peak speed and dwell, until two
    partners of one profile in ``control="human_human"`` land near the study's human-human reaching
    (44.0 +- 27.2% success in 13 s, 8.0 +- 3.5 s). Measured over 50 episodes per profile (reset
    seeds ``episode_seed(1000, i)``, i < 50): success 44%, 64%, 48%, 30% (mean 46.5%, sd 12% across
    profiles); time of the successful episodes 9.4 +- 1.0, 7.3 +- 1.3, 5.4 +- 1.2, 8.6 +- 1.3 s (7.5
    +- 1.9 s over all). The study's 8.0 s is read as the time of successful trials: counting
    failures at 13 s as its definition says, a 56% failure rate alone would make the mean at least
    7.3 s (ours is 10.5 s). Alone (``control="human"``) they succeed in 36% (30, 52, 40, 20%), in
    7.5 +- 1.9 s; with the scripted expert guidance (``human_agent``) in 100%, in 0.85 s, the
    agent's weight averaging 0.84 (the study: 96.0 +- 8.4%, more than 80% less time, weights 0.74 to
    0.95).
    """
    success, times = human_human_episodes("HRC/TeleopAssist-v0", 20)
    assert 0.30 <= np.mean(success) <= 0.60
    assert 6.0 <= np.mean(times) <= 10.0


def test_pick_and_place_judges_the_cube_against_the_gripper_up_close():
    """Near the cube the misjudgement shrinks with the square of the distance; reaching keeps it whole."""
    from hrc_bench.teleop_assist.human import CLOSE_RANGE

    profile = TeleopPartnerProfile(name="t", **STILL, overshoot=0.0)
    cube = (0.0, 0.0, 0.025)

    def aimed_y(task: str, distance: float) -> float:
        """The y the first submovement ends at, with a 4 cm misjudgement in y, the gripper ``distance`` off in x."""
        partner = TeleopPartner(profile, task)
        partner.reset(np.random.default_rng(0), START)
        partner.bias, partner._wait = [0.0, 0.04, 0.0], 0
        partner.step((cube[0] - distance, cube[1], cube[2]), cube, cube)
        assert partner._move is not None
        return partner._move[1][1]

    assert aimed_y("pick_and_place", CLOSE_RANGE / 2) == pytest.approx(0.04 * 0.25)
    assert aimed_y("pick_and_place", CLOSE_RANGE / 4) == pytest.approx(0.04 / 16)
    assert aimed_y("pick_and_place", 1.5 * CLOSE_RANGE) == pytest.approx(0.04)  # in full from CLOSE_RANGE on
    assert aimed_y("reach", CLOSE_RANGE / 2) == pytest.approx(0.04)  # no such cue in free space


def test_human_human_pick_and_place_calibration_lands_near_the_study():
    """Two held-out novices complete pick-and-place a little more often than they reach (the study).

    Here 12 seeds per profile, with room for their error. The full calibration (2026-12), as measured:

    **Calibration** (pick-and-place, the same profiles; ``CLOSE_RANGE`` is the one parameter set for
    it). The study: human-human success "not affected by the task complexity and even a little
    higher than in the reaching task", in 19.5 +- 2.8 s. Over 50 episodes per profile (seeds as
    above) in ``human_human``: success 42%, 70%, 76%, 22% (mean 52.5%, against 46.5% reaching),
    successful episodes 26.2 +- 2.9, 22.1 +- 4.0, 21.4 +- 4.9, 25.1 +- 2.8 s (23.0 +- 4.5 s over
    all: 3.5 s slower than the study's, as these novices' speeds are set by the reaching
    calibration); alone (``human``) 51.5%, in 22.9 +- 4.4 s. Without the close-range judgement they
    completed 1% (their 10-20 cm misjudgement is too coarse for a 5 cm cube); a range of 15 cm gives
    46.5% in 22.8 s, 20 cm 61% in 22.5 s, 30 cm 77.5% in 20.4 s (20 episodes per profile).
    """
    success, times = human_human_episodes("HRC/TeleopAssistPickPlace-v0", 12)
    assert 0.35 <= np.mean(success) <= 0.75
    assert 17.0 <= np.mean(times) <= 27.0
