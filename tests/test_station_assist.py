"""The StationAssist env contract, its demonstrations and the study's Algorithm 1 labelling."""

from __future__ import annotations

import hashlib
import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import hrc_bench  # noqa: F401
from hrc_bench.evaluation.protocol import run_episode
from hrc_bench.station_assist import datasets as sd
from hrc_bench.station_assist.env import StationAssistEnv, route_clearance
from hrc_bench.station_assist.expert import HoldPolicy, StationOracle
from hrc_bench.station_assist.human import OUT_OF_RANGE, assembler_profile_names, get_assembler_profile
from hrc_bench.station_assist.render import StationRenderer, chassis_view
from hrc_bench.training.datasets import DatasetMissingError

SMALL = "HRC/StationAssistSmall-v0"
TASKS = ["HRC/StationAssist-v0", SMALL]


def rollout(env, seed, steps=300, policy_seed=0):
    """A trace of everything a step returns, images as digests (random actions, as a policy would)."""
    rng = np.random.default_rng(policy_seed)
    obs, info = env.reset(seed=seed)
    trace = [hashlib.sha256(obs.tobytes()).hexdigest()]
    for _ in range(steps):
        obs, r, te, tr, info = env.step(np.int64(rng.integers(env.action_space.n)))
        trace.append((hashlib.sha256(obs.tobytes()).hexdigest(), r, te, tr, str(info)))
        if te or tr:
            obs, info = env.reset()
            trace.append(hashlib.sha256(obs.tobytes()).hexdigest())
    return trace


@pytest.mark.parametrize("task", TASKS)
def test_check_env(task):
    env = gym.make(task, render_mode="rgb_array")
    check_env(env.unwrapped, skip_render_check=False)
    assert env.spec.max_episode_steps == 5400
    obs, _ = env.reset(seed=0)
    assert np.array_equal(env.render(), obs)


def test_spaces_match_the_study():
    env = gym.make("HRC/StationAssist-v0")
    assert env.observation_space.shape == (300, 800, 3) and env.observation_space.dtype == np.uint8
    assert env.action_space == gym.spaces.Discrete(5)  # hold, or move to one of K = 4 stations
    assert gym.make(SMALL).observation_space.shape == (48, 128, 3)


@pytest.mark.parametrize("human", ["steady", "hasty"])
def test_same_seed_bit_identical_images_included(human):
    a = rollout(gym.make(SMALL, human=human), seed=7)
    b = rollout(gym.make(SMALL, human=human), seed=7)
    assert a == b
    assert a != rollout(gym.make(SMALL, human=human), seed=8)


def test_full_resolution_bit_identical():
    assert rollout(gym.make("HRC/StationAssist-v0"), seed=3, steps=40) == rollout(
        gym.make("HRC/StationAssist-v0"), seed=3, steps=40
    )


def test_the_renderers_cached_layers_draw_what_a_fresh_renderer_draws():
    """The background and the robot layer are cached between frames; a frame must not depend on it."""
    env = gym.make(SMALL, human="reachy")
    obs, _ = env.reset(seed=5)
    u, oracle, moved = env.unwrapped, StationOracle(), 0
    for k in range(400):
        before = u.pose.copy()
        obs, *_ = env.step(oracle(obs, env=u))
        moved += not np.array_equal(before, u.pose)
        p = u.person
        state = (chassis_view(u.pose), p.installed, p.on_tray, u._hands(), p.held, k)
        fresh = StationRenderer(u.renderer.width, u.renderer.height)
        fresh.set_lighting(u.renderer.gain)
        assert np.array_equal(u.renderer.render(*state), fresh.render(*state)), f"step {k}"
    assert 20 < moved < 380  # frames with the chassis moving and holding still were both compared


def test_pickle_roundtrip_continues_identically():
    env = gym.make(SMALL, human="reachy")
    env.reset(seed=3)
    for _ in range(30):
        env.step(np.int64(1))
    clone = pickle.loads(pickle.dumps(env))
    for a in [1, 1, 0, 2, 2, 3]:
        x, y = env.step(np.int64(a)), clone.step(np.int64(a))
        assert np.array_equal(x[0], y[0]) and x[1:4] == y[1:4]


def test_reward_terms_sum_to_reward_and_costs():
    seen, costs = set(), 0.0
    for policy, human in ((StationOracle(), "hasty"), (None, "hasty")):
        env = gym.make(SMALL, human=human)
        obs, info = env.reset(seed=1)
        rng = np.random.default_rng(0)
        for _ in range(2400):
            a = policy(obs, env=env.unwrapped) if policy else np.int64(rng.integers(5))
            obs, r, te, tr, info = env.step(a)
            terms = {k: v for k, v in info.items() if k.startswith("reward_")}
            assert set(terms) == {"reward_station", "reward_waiting", "reward_safety"}
            assert sum(terms.values()) == r and isinstance(r, float)
            seen |= {k for k, v in terms.items() if v}
            costs += info["cost_safety"]
            assert info["cost_safety"] == float(terms["reward_safety"] != 0)
            if te or tr:
                break
    assert seen == {"reward_station", "reward_waiting", "reward_safety"} and costs > 0


@pytest.mark.parametrize("human", ["slow", "hasty", "short", "brisk", "languid", "restless", "bumpers-first"])
def test_oracle_assembles_safely(human):
    env = gym.make(SMALL, human=human)
    ep = run_episode(env, StationOracle(), seed=5)
    assert ep.terminations[-1] and ep.info["is_success"]
    assert ep.info["parts_installed"] == 6 and ep.info["subassemblies_done"] == 4
    # `brisk` and `restless` fetch their parts faster than the chassis travels between stations, so
    # even the oracle's person waits for it at times (19 and 15 s here, against at most 10 s)
    waiting = 25.0 if human in OUT_OF_RANGE else 10.0
    assert ep.info["safety_violations"] == 0 and ep.info["waiting_time"] < waiting


@pytest.mark.parametrize("human", assembler_profile_names())
def test_every_route_keeps_clear_of_the_resting_hands(human):
    """No route passes a resting hand within the warn distance plus the hand's tremor (3 px).

    Otherwise whether the moment calls for holding flickers with the tremor: a policy that holds
    there waits for ever (revision 1's `short` came within 59 px).
    """
    closest = route_clearance(get_assembler_profile(human))
    assert closest > StationAssistEnv.warn_distance + 3.0


def test_always_hold_never_moves_and_the_person_waits():
    env = gym.make(SMALL)
    ep = run_episode(env, HoldPolicy(), seed=0)
    assert ep.truncations[-1] and not ep.info["is_success"] and ep.length == 5400
    assert ep.info["pose"] == [-0.28, 0.08, 0.05, 0.0, 0.0, 0.0] and ep.info["waiting_time"] > 200


def test_moving_while_the_person_works_is_a_violation():
    env = gym.make(SMALL)
    obs, info = env.reset(seed=0)
    oracle = StationOracle()
    while info["human"]["phase"] != "work":
        obs, r, te, tr, info = env.step(oracle(obs, env=env.unwrapped))
    obs, r, te, tr, info = env.step(np.int64(2))  # drive off with the person's hands on the chassis
    assert info["cost_safety"] == 1.0 and r <= -5.0 and info["safety_violations"] == 1
    assert info["human"]["phase"] == "wait"  # the person pulls back
    while True:  # the oracle finishes the vehicle, but the episode is no success
        obs, r, te, tr, info = env.step(oracle(obs, env=env.unwrapped))
        if te or tr:
            break
    assert te and info["parts_installed"] == 6 and not info["is_success"]


def test_hand_near_the_moving_chassis_calls_for_holding():
    env = gym.make(SMALL, human="reachy")
    env.reset(seed=2)
    rng = np.random.default_rng(0)
    for _ in range(2400):
        _, _, te, tr, info = env.step(np.int64(rng.integers(1, 5)))  # always moving somewhere
        if info["human"]["approach"] in ("reach", "dwell"):
            assert info["behaviour"] == 0
        if info["hand_distance"] < env.unwrapped.warn_distance:
            assert info["behaviour"] == 0
        if te or tr:
            break


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"human": "grumpy"}, r"unknown assembler profile 'grumpy'; known profiles: steady"),
        ({"resolution": [800]}, r"resolution must be \[width, height\]"),
        ({"resolution": [8, 3]}, r"at least \[16, 6\]"),
        ({"robot_speed": 0}, r"robot_speed must be a number > 0 \(m/s\), got 0"),
    ],
)
def test_bad_kwargs_clear_error(kwargs, match):
    with pytest.raises(ValueError, match=match):
        gym.make(SMALL, **kwargs)


@pytest.mark.parametrize(
    ("action", "error", "match"),
    [
        (5, ValueError, r"action must be in \[0, 5\) \(0 hold, k move to station k\), got 5"),
        (-1, ValueError, r"got -1"),
        (1.0, TypeError, r"integer in \[0, 5\).*of type float"),
        (np.array([1, 2]), TypeError, r"with shape \(2,\)"),
        (True, TypeError, r"of type bool"),
    ],
)
def test_bad_action_clear_error(action, error, match):
    env = gym.make(SMALL).unwrapped
    env.reset(seed=0)
    with pytest.raises(error, match=match) as e:
        env.step(action)
    assert "\n" not in str(e.value)


def test_bad_start_option():
    with pytest.raises(ValueError, match=r"option start must be one of \['home', 'random'\]"):
        gym.make(SMALL).reset(seed=0, options={"start": "moon"})


# -- Algorithm 1 and the demonstrations --------------------------------------------------------------------


def test_labelling_reproduces_a_known_error_rate():
    """A constructed series at 2 Hz: switch time 1.5 s, labelled with dt = 1.0 s and 1.5 s.

    Moves start 1.5 s after the person takes the parts (the truth turns "moving" then), so
    dt = 1.0 labels the first image of each such window "stop": 1 wrong image per move.
    """
    times = np.arange(0, 60, 0.5)
    picks = np.array([5.0, 20.0, 35.0, 50.0])
    moves = picks + 1.5
    stops = moves + 3.0
    stations = np.array([1, 2, 3, 4])
    truth = np.zeros(len(times), np.int64)
    for p, s, k in zip(picks, stops, stations, strict=True):
        truth[(times >= p) & (times < s)] = k
    exact = sd.label_images(times, moves, stops, stations, dt=1.5)
    assert np.array_equal(exact, truth)
    early = sd.label_images(times, moves, stops, stations, dt=1.0)
    assert sd.label_error(early, truth) == pytest.approx(4 / 120)
    late = sd.label_images(times, moves, stops, stations, dt=2.5)
    assert sd.label_error(late, truth) == pytest.approx(8 / 120)  # two early images per move


def test_labelling_short_stop_is_not_a_station():
    """A hand-near stop on the way: images before it are "moving to" the station reached after it."""
    times = np.arange(0, 30, 0.5)
    moves, stops = np.array([2.0, 6.0]), np.array([4.0, 9.0])
    poses = np.array([[0.0, 0.0, 0.1, 0, 0, 90.0], [0.05, 0.0, 0.10, 0, 0, 0]])
    stations = sd.stop_stations(moves, stops, poses)
    assert stations.tolist() == [0, 2]  # held 2 s < MIN_HOLD: not a station
    labels = sd.label_images(times, moves, stops, stations, dt=0.0)
    assert set(labels[(times >= 2.0) & (times < 4.0)]) == {2} and set(labels[(times >= 6) & (times < 9)]) == {
        2
    }
    assert set(labels[(times >= 4.0) & (times < 6.0)]) == {0}


def test_hazard_images_are_the_stop_images_of_a_stop_at_no_station(hazard_series):
    """Images held at the 2 s stop on the way (the series of the test above), from the series alone."""
    demo = hazard_series
    times = demo.times
    mask = sd.hazard_images(demo)
    # held from 4 s; from 5 s (the move at 6 s minus dt) the labels say "moving to 2" again
    assert times[mask].tolist() == [4.5]
    assert not mask[times >= 9.0].any()  # the station stop is no hazard
    d1 = sd.record(SMALL, "D1")
    hazard = sd.hazard_images(d1)
    assert 0 < hazard.sum() < 0.05 * len(hazard) and (d1.labels[hazard] == 0).all()
    assert np.mean(d1.truth[hazard] == 0) > 0.9  # the ground truth holds there too


def test_demonstration_series_and_label_error():
    demo = sd.record(SMALL, "D1")
    assert demo.meta["completed"] and demo.images.shape[1:] == (48, 128, 3) and demo.images.dtype == np.uint8
    assert np.allclose(np.diff(demo.times)[:5], 0.5)  # 2 Hz
    assert len(demo.move_times) == len(demo.stop_times) == len(demo.stop_poses)
    assert (demo.stop_times > demo.move_times).all()
    stations = sd.stop_stations(demo.move_times, demo.stop_times, demo.stop_poses)
    assert (stations > 0).sum() == 4 * demo.meta["rounds"]  # one station stop per sub-assembly
    assert demo.meta["label_error"] < 0.02  # the study's 1 to 2% at a good dt
    sweep = sd.dt_sweep([demo], (0.0, 1.5, 3.0))
    assert sweep[1.5] < sweep[0.0] and sweep[1.5] < sweep[3.0]


def test_build_stores_lossless_and_verifies(tmp_path):
    sd.build(SMALL, ["D2"])
    path = sd.dataset_path(SMALL, "D2")
    assert path.suffix == ".npz" and str(path).startswith(str(sd.datasets_root()))
    stored, fresh = sd.load(SMALL, "D2"), sd.record(SMALL, "D2")
    assert np.array_equal(stored.images, fresh.images) and np.array_equal(stored.labels, fresh.labels)
    assert sd.verify(SMALL, "D2") == len(fresh.times)
    with pytest.raises(FileExistsError, match="pass --overwrite"):
        sd.build(SMALL, ["D2"])


def test_missing_demonstration_names_the_build_command():
    with pytest.raises(
        DatasetMissingError,
        match=r"build it with `hrc-bench datasets build --task HRC/StationAssistSmall-v0`",
    ):
        sd.load(SMALL, "D1")
    with pytest.raises(ValueError, match=r"unknown demonstration 'D9'.*known: D1, D2, D3, D4"):
        sd.dataset_path(SMALL, "D9")


def test_cli_builds_and_reports(capsys):
    from hrc_bench.cli import main

    assert main(["datasets", "build", "--task", SMALL, "--tier", "D3"]) == 0
    out = capsys.readouterr().out
    assert "built HRC/StationAssistSmall-v0 D3" in out and "dt sweep" in out and "hazard stops" in out
    assert main(["datasets", "verify", "--task", SMALL, "--tier", "D3"]) == 0
    assert main(["datasets", "build", "--task", SMALL, "--tier", "D7"]) == 2
    assert "unknown demonstration 'D7'" in capsys.readouterr().err


def test_station_jitter_is_per_vehicle_deterministic_and_keeps_routes_clear():
    from dataclasses import replace

    cfg = sd.config(SMALL)
    assert cfg.station_jitter != (0.0, 0.0)
    profiles = [sd.round_profile(cfg, i, r) for i in range(len(cfg.names)) for r in range(cfg.rounds)]
    assert profiles == [sd.round_profile(cfg, i, r) for i in range(len(cfg.names)) for r in range(cfg.rounds)]
    poses = {(*p.station_offset, p.station_yaw) for p in profiles}
    assert len(poses) == len(profiles)  # every vehicle at its own stations
    base = get_assembler_profile(cfg.demonstrators[0]).station_offset
    shifts = np.array([np.subtract(p.station_offset, base) for p in profiles[: cfg.rounds]])
    assert 0 < np.abs(shifts).max() < 5 * cfg.station_jitter[0]
    assert all(route_clearance(p) > StationAssistEnv.warn_distance + 3.0 for p in profiles)
    still = replace(cfg, station_jitter=(0.0, 0.0))
    assert sd.round_profile(still, 0, 1) == get_assembler_profile(cfg.demonstrators[0])


@pytest.mark.parametrize("value", [[0.01], [-0.01, 3.0], ["a", 3.0], 0.01, [True, 1.0]])
def test_bad_station_jitter_clear_error(value):
    with pytest.raises(
        ValueError, match=r"station_jitter must be \[metres, degrees\], two non-negative numbers"
    ):
        sd._jitter(value, "tasks/station_assist.toml")
