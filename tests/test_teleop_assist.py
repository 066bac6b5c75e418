"""HRC/TeleopAssist-v0: the env contract, the control modes, HER, the physics, the expert guidance."""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import hrc_bench  # noqa: F401
from hrc_bench.cards import load_card
from hrc_bench.evaluation.anchors import measure_anchors
from hrc_bench.evaluation.policies import builtin_policy
from hrc_bench.evaluation.protocol import episode_seed, run_episode
from hrc_bench.teleop_assist import env as ta
from hrc_bench.teleop_assist.expert import ScriptedTeleopGuidance

TASK = "HRC/TeleopAssist-v0"
PICK = "HRC/TeleopAssistPickPlace-v0"


@pytest.mark.parametrize(
    ("task", "control"),
    [("reach", "agent"), ("reach", "human_agent"), ("reach", "human_human"), ("pick_and_place", "human")],
)
def test_check_env(task, control):
    env = gym.make(TASK, task=task, control=control)
    check_env(env.unwrapped, skip_render_check=True)
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    sb3_checker.check_env(gym.make(TASK, task=task, control=control).unwrapped, warn=True)


def test_spaces_and_registration():
    env = gym.make(TASK)
    assert env.spec.max_episode_steps == 300
    assert env.spec.kwargs == {"task": "reach", "control": "human_agent"}
    assert gym.make(PICK).unwrapped.task == "pick_and_place"
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (4,), np.float32)
    space = env.observation_space
    assert set(space.spaces) == {"observation", "achieved_goal", "desired_goal"}
    assert space["observation"].shape == (16,) and space["desired_goal"].shape == (3,)
    u = env.unwrapped
    assert u.n_substeps * u.model.opt.timestep == pytest.approx(ta.ACTION_TIME)
    assert gym.make(TASK).unwrapped.max_steps == 130 and gym.make(PICK).unwrapped.max_steps == 300


def rollout(seed, steps=60, **kwargs):
    env = gym.make(TASK, **kwargs)
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(123)
    out = [repr(obs), repr(info)]
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, 4).astype(np.float32))
        out += [repr(obs), reward, terminated, truncated, repr(info)]
        if terminated or truncated:
            obs, info = env.reset()
            out += [repr(obs), repr(info)]
    return out


@pytest.mark.parametrize(
    "kwargs",
    [{"control": "human_agent"}, {"control": "human_human"}, {"control": "human", "task": "pick_and_place"}],
)
def test_same_seed_is_bit_identical(kwargs):
    np.set_printoptions(floatmode="unique")
    assert rollout(7, **kwargs) == rollout(7, **kwargs)
    assert rollout(1, steps=5, **kwargs) != rollout(2, steps=5, **kwargs)


def test_the_partner_does_not_perturb_the_world():
    for task in ta.TASKS:
        goals = [gym.make(TASK, task=task, control=c).reset(seed=3)[0] for c in ta.CONTROLS]
        for obs in goals[1:]:
            assert all(np.array_equal(obs[k], goals[0][k]) for k in obs)


@pytest.mark.parametrize("reward_type", ta.REWARD_TYPES)
@pytest.mark.parametrize("task", ta.TASKS)
def test_reward_is_the_vectorised_compute_reward(task, reward_type):
    env = gym.make(TASK, task=task, control="human_agent", reward_type=reward_type)
    policy = ScriptedTeleopGuidance()
    achieved, desired, rewards = [], [], []
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        while True:
            action = policy(obs) if seed != 1 else rng.uniform(-1, 1, 4).astype(np.float32)
            obs, reward, terminated, truncated, info = env.step(action)
            assert type(reward) is float and info["reward_goal"] == reward
            assert env.observation_space.contains(obs)
            achieved.append(obs["achieved_goal"])
            desired.append(obs["desired_goal"])
            rewards.append(reward)
            if terminated or truncated:
                break
    batch = env.unwrapped.compute_reward(np.array(achieved), np.array(desired), [{}] * len(rewards))
    assert batch.shape == (len(rewards),)
    assert np.allclose(batch, rewards, atol=1e-5 if reward_type == "dense" else 0)
    if reward_type == "sparse":
        assert set(rewards) == {-1.0, 0.0}


@pytest.mark.parametrize(
    ("action", "message"),
    [
        (np.zeros(3), r"shape \(4,\).*got shape \(3,\)"),
        (np.zeros((1, 4)), r"got shape \(1, 4\)"),
        (np.array([np.nan, 0, 0, 0]), "finite"),
        (np.array([0, 0, np.inf, 0], dtype=np.float32), "finite"),
        ("up", "4 numbers"),
        (np.array(["a"] * 4), "of dtype <U1"),
        (np.zeros(4, dtype=object), "of dtype object"),
        (np.zeros(4, dtype=complex), "of dtype complex128"),
        (np.ones(4, dtype=bool), "of dtype bool"),
    ],
)
@pytest.mark.parametrize("control", ["agent", "human"])
def test_bad_actions_raise_one_line_errors(action, message, control):
    env = gym.make(TASK, control=control)
    env.reset(seed=0)
    error = TypeError if "dtype" in message or isinstance(action, str) else ValueError  # wrong kind, or value
    with pytest.raises(error, match=message) as e:
        env.unwrapped.step(action)
    assert "\n" not in str(e.value)


def test_out_of_range_actions_are_clipped():
    a, b = gym.make(TASK, control="agent"), gym.make(TASK, control="agent")
    a.reset(seed=3)
    b.reset(seed=3)
    oa = a.step(np.array([3, -2, 1.5, 9], dtype=np.float32))[0]
    ob = b.step(np.array([1, -1, 1, 1], dtype=np.float32))[0]
    assert all(np.array_equal(oa[k], ob[k]) for k in oa)


def test_unknown_arguments_are_clear_errors():
    for kwargs, match in (
        ({"task": "stack"}, r"unknown task 'stack'; the tasks are reach, pick_and_place"),
        ({"control": "auto"}, r"unknown control 'auto'; the controls are agent, human, human_agent"),
        ({"reward_type": "shaped"}, r"unknown reward_type 'shaped'"),
        ({"control": "human", "human": "sleepy"}, r"unknown human profile 'sleepy'.*known profiles: expert"),
        ({"control": "human_human", "human": ["novice"] * 3}, r"takes 2 partner profile\(s\), got 3"),
        ({"time_limit": -1}, r"time_limit must be a number in \(0, 3600\] \(seconds, or None\), got -1"),
    ):
        with pytest.raises(ValueError, match=match) as e:
            gym.make(TASK, **kwargs)
        assert "\n" not in str(e.value)
    with pytest.raises(ValueError, match="unknown reset options"):
        gym.make(TASK).reset(seed=0, options={"task": "reach"})


def test_starting_state():
    env = gym.make(PICK, control="agent")
    for seed in range(10):
        obs, _ = env.reset(seed=seed)
        o = obs["observation"]
        assert o[0:3] == pytest.approx(ta.START, abs=3e-3) and o[13:16] == pytest.approx(ta.START)
        assert np.abs(o[3:5]).max() <= 0.12 and o[5] == pytest.approx(ta.HALF, abs=1e-3)
        goal = obs["desired_goal"]
        assert np.abs(goal[:2]).max() <= 0.15 and ta.TARGET_HEIGHT[0] <= goal[2] <= ta.TARGET_HEIGHT[1]
        assert o[12] > 0.09 and np.array_equal(obs["achieved_goal"], o[3:6])
    reach = gym.make(TASK, control="agent")
    obs, _ = reach.reset(seed=0)
    assert np.array_equal(obs["observation"][3:6], obs["desired_goal"]) and obs["observation"][12] < 0.01
    assert obs["desired_goal"][2] == pytest.approx(ta.BALL_RADIUS)


def test_raised_balls_are_held_up_between_the_success_distances_and_only_in_reach():
    """Revision 2's final test: the same x, y as on the table, the height uniform in 7 to 15 cm."""
    env = gym.make(TASK, control="agent")
    heights = []
    for seed in range(200):
        table, _ = env.reset(seed=seed)
        raised, _ = env.reset(seed=seed, options={"ball": "raised"})
        assert np.array_equal(table["desired_goal"][:2], raised["desired_goal"][:2])
        assert table["desired_goal"][2] == pytest.approx(ta.BALL_RADIUS)
        assert np.array_equal(raised["observation"][3:6], raised["desired_goal"])
        heights.append(float(raised["desired_goal"][2]))
        again, _ = env.reset(seed=seed, options={"ball": "raised"})
        assert np.array_equal(again["desired_goal"], raised["desired_goal"])
    low, high = ta.BALL_RADIUS + ta.THRESHOLD, ta.START[2] - ta.THRESHOLD
    assert (low, high) == pytest.approx((0.07, 0.15)) and ta.BALL_HEIGHTS["raised"] == (low, high)
    assert low <= min(heights) and max(heights) <= high
    # uniform: each quarter of the range holds about a quarter of the balls (binomial sd ~6 of 200)
    quarters = np.histogram(heights, bins=4, range=(low, high))[0]
    assert quarters.min() >= 25, quarters
    assert env.reset(seed=3, options={"ball": "table"})[0]["desired_goal"][2] == pytest.approx(ta.BALL_RADIUS)
    for bad, message in [
        ({"ball": "floating"}, r"option ball must be one of 'table', 'raised', got 'floating'"),
        ({"ball": 1}, r"option ball must be one of 'table', 'raised', got 1"),
    ]:
        with pytest.raises(ValueError, match=message):
            env.reset(seed=0, options=bad)
    with pytest.raises(ValueError, match=r"unknown reset options \['ball'\]; the env takes none"):
        gym.make(PICK).reset(seed=0, options={"ball": "raised"})


def test_the_scripted_guidance_reaches_every_raised_ball():
    card = load_card(TASK)
    env = gym.make(TASK, control="agent")
    expert = builtin_policy("expert", env)
    options = card.episode_options(None)
    assert options == {"ball": "raised"}
    episodes = [run_episode(env, expert, seed=episode_seed(1000, i), options=options) for i in range(20)]
    assert all(ep.info["is_success"] for ep in episodes)


def test_time_limits_and_success_termination():
    for env_id, steps in ((TASK, 130), (PICK, 300)):
        env = gym.make(env_id, control="human", human="lost-novice")
        ep = run_episode(env, lambda obs: np.zeros(4, np.float32), seed=episode_seed(1000, 8))
        assert ep.length <= steps and (ep.info["is_success"] or ep.truncations[-1])
        if not ep.info["is_success"]:
            assert ep.length == steps and ep.info["operation_time"] == pytest.approx(steps * ta.ACTION_TIME)
    env = gym.make(TASK, control="agent", terminate_on_success=False, time_limit=3.0)
    ep = run_episode(env, ScriptedTeleopGuidance(), seed=0)
    assert ep.length == 30 and ep.truncations[-1] and ep.info["is_success"]
    assert ep.info["operation_time"] < 1.5  # the time of the first success


def test_control_modes():
    zeros, ones = np.zeros(4, np.float32), np.ones(4, np.float32)
    # human and human_human ignore the action; agent ignores the partner.
    for control in ("human", "human_human"):
        a, b = gym.make(TASK, control=control), gym.make(TASK, control=control)
        a.reset(seed=5)
        b.reset(seed=5)
        for _ in range(20):
            oa, *_, ia = a.step(zeros)
            ob, *_, ib = b.step(ones)
        assert all(np.array_equal(oa[k], ob[k]) for k in oa) and ia["agent_weight"] == ib["agent_weight"]
    a, b = (
        gym.make(TASK, control="agent", human="expert"),
        gym.make(TASK, control="agent", human="lost-novice"),
    )
    a.reset(seed=5)
    b.reset(seed=5)
    oa, *_, info = a.step(ones)
    assert all(np.array_equal(oa[k], v) for k, v in b.step(ones)[0].items())
    assert info["agent_weight"] == 1.0 and info["G1"] == [0.0, 0.0] and info["operator_command"] is None
    assert info["fused_command"] == pytest.approx([0.025, 0.025, ta.START[2]])  # z clipped at the top
    env = gym.make(TASK, control="human_agent", human="hasty-novice")
    obs, _ = env.reset(seed=1)
    expert = ScriptedTeleopGuidance()
    for _ in range(6):
        obs, _r, _te, _tr, info = env.step(expert(obs))
    assert set(info) >= {"fused_command", "operator_command", "agent_command", "G1", "G2", "agent_weight"}
    g1, g2, w = info["G1"], info["G2"], info["agent_weight"]
    assert w == pytest.approx(g2[0] / (g1[0] + g2[0])) and 0.5 < w < 1.0  # the agent leads the novice
    assert info["operator_effort"] > 0 and info["human"]["phase"] == "reach"


def test_fused_command_weights_the_two_commands():
    """One step of human_agent: the fused command is (1 - G) prediction + G1 x_m1 + G2 x_m2."""
    env = gym.make(TASK, control="human_agent", human="shaky-novice")
    obs, _ = env.reset(seed=2)
    expert = ScriptedTeleopGuidance()
    for _ in range(8):
        prediction = env.unwrapped.fusion.predict()
        obs, _r, _te, _tr, info = env.step(expert(obs))
        g1, g2 = info["G1"][0], info["G2"][0]
        x1, x2 = np.array(info["operator_command"]), np.array(info["agent_command"])
        fused = (1 - g1 - g2) * np.array(prediction) + g1 * x1 + g2 * x2
        assert np.allclose(info["fused_command"], np.clip(fused, -0.15, 0.2), atol=1e-12)


@pytest.mark.parametrize("env_id", [TASK, PICK])
def test_expert_guidance_succeeds_alone_and_with_the_test_partners(env_id):
    card = load_card(TASK)
    env = gym.make(env_id, control="agent")
    expert = builtin_policy("expert", env)
    assert isinstance(expert, ScriptedTeleopGuidance)
    alone = [run_episode(env, expert, seed=episode_seed(1000, i)) for i in range(10)]
    assert all(ep.info["is_success"] for ep in alone)
    for partner in card.test_humans:
        env = gym.make(env_id, control="human_agent", human=partner)
        episodes = [run_episode(env, expert, seed=episode_seed(1000, i)) for i in range(5)]
        assert np.mean([ep.info["is_success"] for ep in episodes]) >= 0.8


def test_human_agent_beats_human_human_on_reach():
    """The study's result, with the scripted guidance as the agent: >= 90% success, >= 50% less time."""
    card = load_card(TASK)
    times = {}
    for control in ("human_agent", "human_human"):
        success, time = [], []
        for partner in card.test_humans:
            env = gym.make(TASK, control=control, human=partner)
            for i in range(6):
                ep = run_episode(env, ScriptedTeleopGuidance(), seed=episode_seed(1000, i))
                success.append(ep.info["is_success"])
                time.append(ep.info["operation_time"])
                if control == "human_agent":
                    weights = ep.info["agent_weight"]
                    assert 0.6 < weights < 0.99
        times[control] = (np.mean(success), np.mean(time))
    assert times["human_agent"][0] >= 0.9 and times["human_human"][0] < 0.75
    assert times["human_agent"][1] <= 0.5 * times["human_human"][1]


def test_random_policy_is_far_from_the_expert():
    # A random walk of 2.5 cm steps in a 30 x 30 x 20 cm box often passes within 5 cm of the ball.
    env = gym.make(TASK, control="agent")
    random = builtin_policy("random", env)
    assert np.mean([run_episode(env, random, seed=s).info["is_success"] for s in range(10)]) <= 0.7
    env = gym.make(PICK, control="agent")
    assert not any(run_episode(env, random, seed=s).info["is_success"] for s in range(3))


@pytest.mark.expensive
@pytest.mark.parametrize("env_id", [TASK, PICK])
def test_anchors_in_the_card_match_a_fresh_measurement(env_id):
    card = load_card(TASK)
    assert measure_anchors(card, env_id) == {
        k: card.normalization_for(env_id)[k] for k in ("random", "expert")
    }


def test_her_replay_buffer_trains_without_an_adapter():
    sb3 = pytest.importorskip("stable_baselines3")
    from stable_baselines3.her.her_replay_buffer import HerReplayBuffer

    # HER samples only finished episodes: short ones (3 s) that run to the time limit, as in training.
    env = gym.make(TASK, control="agent", time_limit=3.0, terminate_on_success=False)
    model = sb3.SAC(
        "MultiInputPolicy",
        env,
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs={"n_sampled_goal": 4, "goal_selection_strategy": "future"},
        learning_starts=100,
        batch_size=32,
        policy_kwargs={"net_arch": [32, 32]},
        seed=0,
        device="cpu",
    )
    model.learn(total_timesteps=300)
    assert model.replay_buffer.size() > 0 and model.num_timesteps == 300 and model._n_updates > 0


# -- physics ---------------------------------------------------------------------------------------
SIG = mujoco.mjtState.mjSTATE_INTEGRATION


def step_pairs(task: str, episodes: int = 4) -> list[tuple[np.ndarray, np.ndarray]]:
    """Pairs of consecutive states (the second holds the step's controls) of scripted and noisy episodes."""
    env = ta.TeleopAssistEnv(task=task, control="agent")
    m, d = env.model, env.data
    expert, rng = ScriptedTeleopGuidance(), np.random.default_rng(0)
    pairs = []
    for episode in range(episodes):
        obs, _ = env.reset(seed=episode)
        for _ in range(25):
            action = expert(obs)
            if episode % 2:
                action = np.clip(action + rng.normal(0, 0.5, 4), -1, 1).astype(np.float32)
            before = np.empty(mujoco.mj_stateSize(m, SIG))
            mujoco.mj_getState(m, d, before, SIG)
            obs, _r, terminated, _t, _info = env.step(action)
            after = np.empty_like(before)
            mujoco.mj_getState(m, d, after, SIG)
            pairs.append((before, after))
            if terminated:
                break
    return pairs


def step_errors(task: str, dt: float, pairs, ref_dt: float = 0.001) -> tuple[np.ndarray, np.ndarray]:
    """Grip-point and cube end-position errors (m) of one step at ``dt`` against ``ref_dt``."""
    m = ta.build_model(task)
    grip = m.site("robot0:grip").id
    cube = m.joint("object0:joint").qposadr[0] if task == "pick_and_place" else None

    def run(step, before, after):
        m.opt.timestep = step
        d, nxt = mujoco.MjData(m), mujoco.MjData(m)
        mujoco.mj_setState(m, nxt, after, SIG)
        mujoco.mj_setState(m, d, before, SIG)
        d.mocap_pos[:], d.mocap_quat[:], d.ctrl[:] = nxt.mocap_pos, nxt.mocap_quat, nxt.ctrl
        mujoco.mj_step(m, d, round(ta.ACTION_TIME / step))
        assert np.isfinite(d.qpos).all()
        return d.site_xpos[grip].copy(), None if cube is None else d.qpos[cube : cube + 3].copy()

    grip_err, cube_err = [], []
    for before, after in pairs:
        (rg, rc), (g, c) = run(ref_dt, before, after), run(dt, before, after)
        grip_err.append(np.linalg.norm(g - rg))
        if c is not None:
            cube_err.append(np.linalg.norm(c - rc))
    return np.array(grip_err), np.array(cube_err)


def test_timestep_is_the_largest_accurate_one():
    """0.005 s: the largest at which the contacts keep their authored time constant; accurate there.

    Measured (2026-12) against 1 ms over scripted and noisy reach and pick-and-place steps (free motion, descents, grasps, carrying): at
    0.005 s one step ends a mean 0.36 mm (p99 0.61 mm) from the 1 ms simulation for the grip point
    (1.5% of a full 25 mm step; reach 0.43 mm) and 0.09 mm (p99 0.9 mm) for the cube. At 0.01 s the
    errors are 2.3 to 3 times larger (grip 0.84 mm, cube p99 3.0 mm); Fetch's own 0.002 s cuts them
    by 3 to 4 at 2.5 times the cost.
    """
    m = ta.build_model("pick_and_place")
    assert m.opt.timestep == ta.TIMESTEP == 0.005 and ta.SUBSTEPS == 20
    used = m.geom_solref[:, 0][m.geom_contype | m.geom_conaffinity > 0]
    assert min(used.min(), m.jnt_solref[:, 0].min()) == pytest.approx(2 * ta.TIMESTEP)
    pairs = step_pairs("pick_and_place")
    grip, cube = step_errors("pick_and_place", ta.TIMESTEP, pairs)
    assert grip.mean() < 0.5e-3 and np.percentile(grip, 99) < 1.5e-3  # of a 25 mm step
    assert cube.mean() < 1e-3
    coarse_grip, coarse_cube = step_errors("pick_and_place", 2 * ta.TIMESTEP, pairs)
    assert coarse_grip.mean() > 1.5 * grip.mean() and coarse_cube.mean() > 1.5 * cube.mean()
    reach_grip, _ = step_errors("reach", ta.TIMESTEP, step_pairs("reach", episodes=2))
    assert reach_grip.mean() < 0.5e-3


def test_render_shows_the_table():
    env = gym.make(PICK, render_mode="rgb_array", render_size=64)
    env.reset(seed=0)
    frame = env.render()
    env.close()
    assert frame.shape == (64, 64, 3) and frame.dtype == np.uint8 and frame.std() > 10
