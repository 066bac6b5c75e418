"""The noisy joystick helper: its parameters do what they say, measured over many steps."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import hrc_bench
from hrc_bench.evaluation.protocol import run_episode
from hrc_bench.humans.profiles import profile_names
from hrc_bench.warehouse_collect.human import (
    JoystickHelper,
    JoystickHelperProfile,
    steer_to,
    sticks_to_action,
)
from hrc_bench.warehouse_collect.profiles import HELPER_NAMES, get_helper_profile

TASK = "HRC/WarehouseCollect-v0"
STOP = np.array([0.5, 0.5], dtype=np.float32)  # both wheels stopped: the robot makes no progress


def stalled_episode(human: str | JoystickHelperProfile, seed: int = 0, steps: int = 200):
    """A robot that never moves, with ``human`` watching: the info of each step."""
    env = gym.make(TASK, human=human)
    env.reset(seed=seed, options={"start": 0})
    infos = []
    for _ in range(steps):
        *_, terminated, truncated, info = env.step(STOP)
        infos.append(info)
        if terminated or truncated:
            break
    return infos


def first_takeover(infos) -> int:
    return next(i for i, info in enumerate(infos) if info["human"]["takeover"])


@pytest.mark.parametrize("patience", [3, 8, 14])
def test_patience_is_the_detection_threshold(patience):
    # Reset observes the start; each stopped step is one more without progress. The person acts
    # on the step after `patience` stalled steps.
    infos = stalled_episode(f"patience-{patience}")
    assert first_takeover(infos) == patience


@pytest.mark.parametrize("delay", [0, 2, 5])
def test_reaction_delay(delay):
    base = first_takeover(stalled_episode("oracle"))
    assert first_takeover(stalled_episode(f"slow-{delay}")) == base + delay


def test_oracle_helper_rescues_a_robot_that_does_nothing():
    infos = stalled_episode("oracle")
    assert infos[-1]["total_success"] == 7 and infos[-1]["is_success"]
    assert infos[-1]["human"]["takeovers"] >= 1
    taken = [i for i in infos if i["human"]["takeover"]]
    assert infos[-1]["human"]["takeover_steps"] == len(taken)
    for info in taken:
        action = info["human"]["action"]
        assert len(action) == 2 and all(0.0 <= a <= 1.0 for a in action)
        assert info["human"]["problem"] in (
            "slow_rotations",
            "stuck_at_wall",
            "always_straight",
            "always_rotating",
            "useless_rotations",
        )
    assert all(
        i["human"]["action"] is None and i["human"]["problem"] == ""
        for i in infos
        if not i["human"]["takeover"]
    )


def test_takeover_command_replaces_the_policys():
    """While the person holds the sticks, what the policy sends does not matter."""
    runs = []
    for policy_action in (STOP, np.array([0.0, 1.0], dtype=np.float32)):
        env = gym.make(TASK, human="oracle")
        env.reset(seed=0, options={"start": 0})
        for _ in range(3):  # reach the takeover with the robot stopped
            env.step(STOP)
        out = [env.step(policy_action)[0].tobytes() for _ in range(5)]
        runs.append(out)
    assert runs[0] == runs[1]


def _command_noise(noise: float, n: int = 4000) -> np.ndarray:
    """Stick errors of a noisy helper against the noiseless command, on states where no clipping occurs."""
    noisy = JoystickHelper(JoystickHelperProfile(name="n", stick_noise=noise, deadzone=0.0))
    clean = JoystickHelper(JoystickHelperProfile(name="c", deadzone=0.0))
    noisy.reset(np.random.default_rng(1))
    clean.reset(np.random.default_rng(1))
    rng = np.random.default_rng(0)
    errors = []
    obs = [0.0] * 14
    for _ in range(n):
        # The box about 0.9 rad to the left: turn on the spot, sticks near (-0.7, 0.7), inside [-1, 1].
        pose = (0.0, 0.0, float(rng.uniform(-1.0, -0.8)))
        box = (1.0, 0.0, 0.05)
        noisy.target = clean.target = box
        noisy.target_dist = clean.target_dist = 1.0
        a = np.array(noisy._command(pose, box, obs))
        b = np.array(clean._command(pose, box, obs))
        if (np.abs(a) < 1).all():
            errors.append(a - b)
    return np.array(errors)


@pytest.mark.parametrize("noise", [0.05, 0.2])
def test_stick_noise_has_the_profiles_standard_deviation(noise):
    # Only the unclipped draws are kept, which trims the tails: allow a few percent below.
    errors = _command_noise(noise)
    assert len(errors) > 1000
    assert errors.mean() == pytest.approx(0.0, abs=0.02)
    assert errors.std() == pytest.approx(noise, rel=0.12)


@pytest.mark.parametrize("lag", [0.1, 0.3])
def test_lag_repeats_the_last_command_at_its_rate(lag):
    helper = JoystickHelper(
        JoystickHelperProfile(name="l", lag=lag, stick_noise=0.1, max_takeover=10**6, patience=1)
    )
    helper.reset(np.random.default_rng(0))
    rng = np.random.default_rng(1)
    boxes = [(1.0, 0.0, 0.05)]
    obs = [0.0] * 14
    helper.observe((0.0, 0.0, 0.0), boxes)
    helper.observe((0.0, 0.0, 0.0), boxes)  # no progress: takes over on the next act
    commands = []
    for _ in range(5000):
        pose = (0.0, 0.0, float(rng.uniform(-0.3, 0.3)))
        commands.append(helper.act(pose, boxes, obs))
    assert all(c is not None for c in commands)
    repeats = np.mean([commands[i] == commands[i - 1] for i in range(1, len(commands))])
    assert repeats == pytest.approx(lag, abs=0.025)


def test_release_on_sight_hands_back_sooner_than_on_approach():
    def steps_per_takeover(release: str) -> float:
        infos = stalled_episode(JoystickHelperProfile(name=release, patience=3, release=release))
        return infos[-1]["human"]["takeover_steps"] / max(1, infos[-1]["human"]["takeovers"])

    assert steps_per_takeover("sight") < steps_per_takeover("approach")


def test_skill_and_noise_slow_the_rescue():
    def steps_to_collect(human: str) -> float:
        lengths = []
        for seed in range(3):
            infos = stalled_episode(human, seed=seed)
            lengths.append(len(infos) if infos[-1]["is_success"] else 400)
        return float(np.mean(lengths))

    assert steps_to_collect("oracle") < steps_to_collect("distracted-novice")


def test_steering_and_stick_mapping():
    assert sticks_to_action(0.0, 0.0) == (0.5, 0.5)  # released sticks: wheels stopped
    assert sticks_to_action(-1.0, 1.0) == (0.0, 1.0)
    left, right = steer_to((0.0, 0.0, 0.0), (1.0, 0.0), front_blocked=False)
    assert left == right == 1.0  # dead ahead: full speed
    left, right = steer_to((0.0, 0.0, 0.0), (0.0, 1.0), front_blocked=False)
    assert left < 0 < right  # to the left: turn on the spot, counter-clockwise
    left, right = steer_to((0.0, 0.0, math.pi / 2), (0.2, 1.0), front_blocked=False)
    assert 0 < right < left  # slightly to the right: curve right


def test_profiles_named_and_split():
    names = profile_names("joystick_helper")
    assert names == HELPER_NAMES and "oracle" in names and "distracted-novice" in names
    expert, novice = get_helper_profile("attentive-expert"), get_helper_profile("distracted-novice")
    assert (
        expert.patience < novice.patience
        and expert.stick_noise < novice.stick_noise
        and expert.skill > novice.skill
    )
    assert get_helper_profile("noisy-0.3").stick_noise == 0.3 and get_helper_profile("laggy-0.2").lag == 0.2
    assert get_helper_profile("slow-3").reaction_delay == 3
    card = hrc_bench.cards.load_card(TASK)
    assert card.human_kind == "joystick_helper" and not set(card.train_humans) & set(card.test_humans)
    for name in card.train_humans + card.test_humans:
        get_helper_profile(name)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"patience": 0}, r"patience must be an integer in \[1, 200\] \(steps\), got 0"),
        ({"lag": 1.0}, r"lag must be a probability in \[0, 1\)"),
        ({"release": "never"}, "release must be one of"),
        ({"skill": 0.0}, "skill"),
    ],
)
def test_bad_profile_parameters(kwargs, message):
    with pytest.raises(ValueError, match=message):
        JoystickHelperProfile(name="x", **kwargs)


def test_helper_randomness_comes_from_the_seed():
    a = [i["human"]["action"] for i in stalled_episode("distracted-novice", seed=5)]
    b = [i["human"]["action"] for i in stalled_episode("distracted-novice", seed=5)]
    c = [i["human"]["action"] for i in stalled_episode("distracted-novice", seed=6)]
    assert a == b and a != c


def test_helper_does_not_change_the_world_stream():
    """The same seed gives the same start pose with or without a helper (separate streams)."""
    for seed in range(10):
        plain = gym.make(TASK).reset(seed=seed)[1]["start"]
        helped = gym.make(TASK, human="casual").reset(seed=seed)[1]["start"]
        assert plain == helped


def test_scripted_rollouts_need_no_help():
    from hrc_bench.warehouse_collect.expert import ScriptedCollector

    env = gym.make(TASK, human="oracle")
    ep = run_episode(env, ScriptedCollector(), seed=0, options={"start": 3})
    assert ep.info["total_success"] == 7 and ep.info["human"]["takeovers"] == 0
