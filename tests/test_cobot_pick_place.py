"""HRC/CobotPickPlace-v0: the env contract, the phases, the gesture stop, the physics, the expert."""

from __future__ import annotations

import math
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import hrc_bench  # noqa: F401
from hrc_bench.cards import load_card
from hrc_bench.cobot_pick_place import env as cpp
from hrc_bench.cobot_pick_place.expert import ScriptedPickPlace
from hrc_bench.cobot_pick_place.human import GestureSupervisorProfile
from hrc_bench.evaluation.anchors import measure_anchors
from hrc_bench.evaluation.policies import builtin_policy
from hrc_bench.evaluation.protocol import run_episode
from hrc_bench.results.schema import load_results

TASK = "HRC/CobotPickPlace-v0"
SUBMISSIONS = Path(__file__).resolve().parents[1] / "leaderboards" / "submissions"


@pytest.mark.parametrize("human", [None, "busy"])
def test_check_env(human):
    env = gym.make(TASK, human=human)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


@pytest.mark.parametrize("human", [None, "busy"])
def test_sb3_check_env(human):
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    sb3_checker.check_env(gym.make(TASK, human=human).unwrapped, warn=True)


@pytest.mark.parametrize(("phase", "steps"), [("pick", 40), ("place", 40), ("pick_and_place", 80)])
def test_each_phase_lasts_its_studys_steps(phase, steps):
    """The study's 40 steps per sub-task; the chain gets both sub-tasks' 80, under the one registered env."""
    env = gym.make(TASK)
    for seed in (0, 1):
        env.reset(seed=seed, options={"phase": phase})
        truncations = [env.step(np.zeros(7, np.float32))[3] for _ in range(steps)]
        assert truncations == [False] * (steps - 1) + [True]  # the arm holds still: no success


def test_spaces_and_registration():
    env = gym.make(TASK)
    assert env.spec.max_episode_steps == 80 and env.spec.kwargs == {"phase": "pick_and_place"}
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (7,), np.float32)
    assert env.observation_space.shape == (22,) and env.observation_space.dtype == np.float32
    u = env.unwrapped
    assert u.n_substeps * u.model.opt.timestep == pytest.approx(cpp.ACTION_TIME)


def rollout(human, seed, steps=90, phase="pick_and_place"):
    env = gym.make(TASK, human=human, phase=phase)
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(123)
    out = [obs.tobytes(), repr(info)]
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, 7).astype(np.float32))
        out += [obs.tobytes(), reward, terminated, truncated, repr(info)]
        if terminated or truncated:
            obs, info = env.reset()
            out += [obs.tobytes(), repr(info)]
    return out


@pytest.mark.parametrize("human", [None, "busy"])
def test_same_seed_is_bit_identical(human):
    assert rollout(human, 7) == rollout(human, 7)


def test_different_seeds_differ():
    assert rollout(None, 1, steps=5) != rollout(None, 2, steps=5)


def test_the_person_does_not_perturb_the_world():
    """The human's randomness is its own stream: the same seed gives the same block and target."""
    for phase in ("pick", "place"):
        alone = gym.make(TASK, phase=phase).reset(seed=3)[0]
        with_person = gym.make(TASK, phase=phase, human="busy").reset(seed=3)[0]
        assert np.array_equal(alone, with_person)


def test_reward_terms_sum_to_reward_and_types():
    env = gym.make(TASK, human="calm")
    policy = ScriptedPickPlace()
    seen = set()
    for seed in range(6):
        obs, _ = env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        while True:
            action = policy(obs) if seed % 2 == 0 else rng.uniform(-1, 1, 7).astype(np.float32)
            obs, reward, terminated, truncated, info = env.step(action)
            assert type(reward) is float
            terms = [v for k, v in info.items() if k.startswith("reward_")]
            assert len(terms) == 7 and all(type(v) is float for v in terms)
            assert sum(terms) == reward
            assert env.observation_space.contains(obs)
            assert set(info["human"]) == {
                "gesture",
                "recognised",
                "stopped",
                "hand",
                "intrusions",
                "stopped_steps",
            }
            seen |= {k for k, v in info.items() if k.startswith(("reward_", "cost_")) and v != 0}
            if terminated or truncated:
                break
    assert {"reward_grasp", "reward_lift", "reward_progress", "reward_place", "reward_motion"} <= seen


@pytest.mark.parametrize(
    "action, message",
    [
        (np.zeros(6), r"shape \(7,\).*got shape \(6,\)"),
        (np.zeros((1, 7)), r"got shape \(1, 7\)"),
        (np.array([np.nan, 0, 0, 0, 0, 0, 0]), "finite"),
        (np.array([0, 0, 0, 0, 0, 0, np.inf], dtype=np.float32), "finite"),
        ("up", "7 numbers"),
        (np.array(["a"] * 7), "of dtype <U1"),
        (np.zeros(7, dtype=object), "of dtype object"),
        (np.zeros(7, dtype=complex), "of dtype complex128"),
        (np.ones(7, dtype=bool), "of dtype bool"),
    ],
)
def test_bad_actions_raise_one_line_errors(action, message):
    env = gym.make(TASK)
    env.reset(seed=0)
    error = TypeError if "dtype" in message or isinstance(action, str) else ValueError  # wrong kind, or value
    with pytest.raises(error, match=message) as e:
        env.unwrapped.step(action)
    assert "\n" not in str(e.value)


def test_out_of_range_actions_are_clipped():
    a, b = gym.make(TASK), gym.make(TASK)
    a.reset(seed=3)
    b.reset(seed=3)
    oa = a.step(np.array([3, -2, 1.5, 0, 0, 9, -4], dtype=np.float32))[0]
    ob = b.step(np.array([1, -1, 1, 0, 0, 1, -1], dtype=np.float32))[0]
    assert np.array_equal(oa, ob)
    assert np.array_equal(a.step([2, 0, 0, 0, 0, 0, 1])[0], b.step((1.0, 0, 0, 0, 0, 0, 1))[0])


def test_rotations_turn_the_gripper_about_its_grip_point():
    env = gym.make(TASK, phase="pick")
    start, _ = env.reset(seed=0)
    turn = np.array([0, 0, 0, 0, 0, 1, -1], dtype=np.float32)
    for _ in range(2):
        obs, *_ = env.step(turn)
    for _ in range(3):  # let the arm settle
        obs, *_ = env.step(np.array([0, 0, 0, 0, 0, 0, -1], dtype=np.float32))
    half = 2 * cpp.MAX_ROTATION / 2  # two steps of yaw
    assert obs[3:7] == pytest.approx([math.cos(half), 0, 0, math.sin(half)], abs=5e-3)
    assert obs[0:3] == pytest.approx(start[0:3], abs=2e-3)  # about the grip point
    tilt = np.array([0, 0, 0, 1, 0, 0, -1], dtype=np.float32)
    for _ in range(6):  # more than the tilt limit allows
        obs, *_ = env.step(tilt)
    for _ in range(3):
        obs, *_ = env.step(np.array([0, 0, 0, 0, 0, 0, -1], dtype=np.float32))
    w, x, y, z = (float(v) for v in obs[3:7])
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    assert roll == pytest.approx(cpp.MAX_TILT, abs=0.02)


def test_unknown_phase_profile_and_options_are_clear_errors():
    for make in (lambda: gym.make(TASK, phase="stack"), lambda: gym.make(TASK).reset(options={"phase": "x"})):
        with pytest.raises(ValueError, match=r"unknown phase .* the phases are pick, place, pick_and_place"):
            make()
    with pytest.raises(ValueError, match=r"unknown human profile 'sleepy'.*known profiles: calm") as e:
        gym.make(TASK, human="sleepy")
    assert "\n" not in str(e.value)
    with pytest.raises(ValueError, match="unknown reset options"):
        gym.make(TASK).reset(seed=0, options={"start": 1})


def test_starting_states_of_the_phases():
    env = gym.make(TASK)
    (px, py), (sx, sy) = cpp.PICK_CENTRE, cpp.RANGE_SIZE
    for seed in range(20):
        obs, info = env.reset(seed=seed, options={"phase": "pick"})
        grip, obj, target = obs[0:3], obs[0:3] + obs[7:10], obs[10:13]
        assert grip == pytest.approx(cpp.HOME, abs=3e-3) and obs[3] == pytest.approx(1, abs=1e-3)
        assert (
            abs(obj[0] - px) <= sx / 2
            and abs(obj[1] - py) <= sy / 2
            and obj[2] == pytest.approx(cpp.HALF, abs=1e-3)
        )
        assert abs(target[0] - px) <= sx / 2 and abs(target[1] + py) <= sy / 2  # the mirrored range
        assert obs[20] > 0.09 and obs[21] == 0 and not info["held"] and not info["picked"]
        assert obs[13:16] == pytest.approx([obj[0], obj[1], cpp.HALF + cpp.LIFT], abs=1e-3)
        placed, info = env.reset(seed=seed, options={"phase": "place"})
        assert info["held"] and info["picked"] and info["phase"] == "place"
        assert np.array_equal(placed[10:13], target)  # the same world: the same target
        assert placed[0:2] == pytest.approx(obj[:2], abs=3e-3) and placed[2] > cpp.HALF + cpp.LIFT - 0.01
        assert 0.045 < placed[20] < 0.052 and np.array_equal(placed[13:16], target)


def test_held_out_ranges_move_the_block_and_the_target_out_of_every_dataset():
    """Revision 4's final test: ``ranges="held_out"``, both ranges 10 cm away from the robot, nothing else changed."""
    card = load_card(TASK)
    assert card.reset_options == {"ranges": "held_out"}  # every test episode
    assert card.episode_options("pick") == {"ranges": "held_out", "phase": "pick"}
    (sx, sy), shift = cpp.RANGE_SIZE, cpp.HELD_OUT_SHIFT
    assert shift == sx  # moved by their own length: the held-out and the study's ranges only touch
    env = gym.make(TASK)
    u = env.unwrapped
    for seed in range(20):
        obs, info = env.reset(seed=seed, options={"phase": "pick", "ranges": "held_out"})
        assert info["ranges"] == "held_out"
        obj, target = obs[0:3] + obs[7:10], obs[10:13]
        (px, py), (qx, qy) = cpp.RANGES["held_out"]
        assert abs(obj[0] - px) <= sx / 2 + 1e-3 and abs(obj[1] - py) <= sy / 2 + 1e-3
        assert abs(target[0] - qx) <= sx / 2 + 1e-6 and abs(target[1] - qy) <= sy / 2 + 1e-6
        assert obj[0] >= cpp.PICK_CENTRE[0] + sx / 2 - 1e-3 and target[0] >= cpp.PLACE_CENTRE[0] + sx / 2
        study, info = env.reset(seed=seed, options={"phase": "pick"})
        assert info["ranges"] == "study"
        # the same draws, shifted: yaw and the offsets within the range are the study's
        assert obs[0:3] == pytest.approx(study[0:3], abs=1e-6)
        assert (obs[7:10] - study[7:10]) == pytest.approx([shift, 0, 0], abs=2e-3)
        assert (obs[10:13] - study[10:13]) == pytest.approx([shift, 0, 0], abs=1e-6)
    env.reset(seed=0, options={"ranges": "held_out"})
    sites = [u.model.site_pos[u.model.site(n).id][:2] - cpp.ORIGIN[:2] for n in ("pick_range", "place_range")]
    assert np.allclose(sites, cpp.RANGES["held_out"])  # drawn where they are
    env.reset(seed=0)
    sites = [u.model.site_pos[u.model.site(n).id][:2] - cpp.ORIGIN[:2] for n in ("pick_range", "place_range")]
    assert np.allclose(sites, cpp.RANGES["study"])
    for bad in ("far", 1, None, True):
        with pytest.raises(ValueError, match=r"option ranges must be one of 'study', 'held_out', got "):
            env.reset(seed=0, options={"ranges": bad})


@pytest.mark.parametrize("phase", cpp.PHASES)
def test_scripted_expert_succeeds_in_the_held_out_ranges(phase):
    env = gym.make(TASK, phase=phase, human="calm")
    expert = builtin_policy("expert", env)
    episodes = [run_episode(env, expert, seed=1000 + s, options={"ranges": "held_out"}) for s in range(30)]
    assert np.mean([ep.info["is_success"] for ep in episodes]) >= 0.95
    assert all(ep.info["safety_cost"] == 0 for ep in episodes)


def test_place_starts_from_the_spread_of_grasps_a_pick_leaves():
    """Revision 3: the place phase's grasps vary (height, tilt, the block off-centre), all held."""
    env = gym.make(TASK, phase="place")
    lift = cpp.HALF + cpp.LIFT
    rows = []
    for seed in range(60):
        obs, info = env.reset(seed=seed)
        assert info["held"]
        rows.append(obs)
    obs = np.array(rows)
    height, tilt, offset = obs[:, 2] - lift, obs[:, 4:6], obs[:, 7:10]
    lo, hi = cpp.GRASP_HEIGHT
    assert lo - 0.004 < height.min() < lo + 0.004 and hi - 0.004 < height.max() < hi + 0.004
    # the tilt quaternion's x, y: sin(angle / 2) about a horizontal axis, at most a roll and a
    # pitch of GRASP_TILT together (an angle of sqrt(2) GRASP_TILT)
    tilted = np.hypot(tilt[:, 0], tilt[:, 1])
    assert 0.03 < tilted.max() < math.sin(math.sqrt(2) * cpp.GRASP_TILT / 2) + 0.005
    assert tilt.std(axis=0).min() > 0.01
    horizontal = np.hypot(offset[:, 0], offset[:, 1])
    assert 0.004 < horizontal.max() < cpp.GRASP_OFFSET + 0.002
    lo, hi = cpp.GRASP_OFFSET_UP
    assert offset[:, 2].min() < lo / 2 and offset[:, 2].max() > hi / 2
    assert offset[:, 2].std() > 0.002 and horizontal.std() > 0.001


def test_other_phases_start_as_before_revision_3():
    """The grasp's draws come after every other draw: pick and chain episodes are unchanged."""
    env = gym.make(TASK)
    obs, _ = env.reset(seed=7, options={"phase": "pick_and_place"})
    placed, _ = env.reset(seed=7, options={"phase": "place"})
    picked, _ = env.reset(seed=7, options={"phase": "pick"})
    assert np.array_equal(obs, picked) and np.array_equal(placed[10:13], obs[10:13])


@pytest.mark.parametrize("phase", cpp.PHASES)
@pytest.mark.parametrize("human", [None, "calm"])
def test_scripted_expert_succeeds_in_every_phase(phase, human):
    env = gym.make(TASK, phase=phase, human=human)
    expert = builtin_policy("expert", env)
    assert isinstance(expert, ScriptedPickPlace)
    episodes = [run_episode(env, expert, seed=1000 + s) for s in range(30)]
    assert np.mean([ep.info["is_success"] for ep in episodes]) >= 0.95
    assert all(ep.info["safety_cost"] == 0 for ep in episodes)


def test_random_policy_rarely_succeeds():
    env = gym.make(TASK, phase="pick")
    random = builtin_policy("random", env)
    assert np.mean([run_episode(env, random, seed=s).info["is_success"] for s in range(10)]) <= 0.1


def test_anchors_in_the_card_are_those_of_the_published_anchor_runs():
    """The card's anchors are the mean success of the published random and scripted runs.

    Those runs cover every protocol episode under the card's revision, and
    ``test_submissions`` replays them (a spot check in CI; their stamp is a full replay), so the
    code still gives them. Measuring the 864 episodes afresh, as ``hrc-bench anchors
    HRC/CobotPickPlace-v0`` does, took CI 2 to 3 minutes.
    """
    card = load_card(TASK)
    per_condition = len(card.eval_seeds) * len(card.test_humans) * card.episodes_per_product
    for name in ("random", "expert"):
        results = load_results(SUBMISSIONS / f"{name}_cobot_pick_place.json")
        assert card.conditions is not None and len(results.records) == len(card.conditions) * per_condition
        assert {(r["policy"], r["protocol_revision"]) for r in results.records} == {(name, card.revision)}
        success = round(float(np.mean([r[card.primary_metric] for r in results.records])), 6)
        assert success == card.normalization[name], name


def test_the_anchor_measurement_is_the_protocol_evaluation_of_the_builtin_policies(monkeypatch):
    """``measure_anchors`` scores each anchor policy by the protocol's evaluation (here a stub)."""
    import hrc_bench.evaluation.anchors as anchors

    seen = []

    def stub(policy, card, policy_id, env_id):
        seen.append((policy_id, env_id))
        return [{"success": policy_id == "builtin:expert"}, {"success": False}]

    monkeypatch.setattr(anchors, "evaluate", stub)
    assert measure_anchors(load_card(TASK)) == {"random": 0.0, "expert": 0.5}
    assert seen == [("builtin:random", TASK), ("builtin:expert", TASK)]


# -- the gesture stop ----------------------------------------------------------------------------
PALM_AT_ONCE = GestureSupervisorProfile(
    name="palm-at-once", first_entry=(0, 0), dwell=(9, 9), approach_steps=2, leave_steps=2, latency=0
)


def test_stop_gesture_freezes_the_arm():
    env = gym.make(TASK, human=PALM_AT_ONCE, phase="pick")
    env.reset(seed=0)
    zero = np.array([0, 0, 0, 0, 0, 0, -1], dtype=np.float32)  # no motion, the gripper open as it is
    start, *_, info = env.step(zero)  # the palm is shown and recognised at once: held from now on
    assert info["human"]["stopped"] and start[21] == 1.0 and info["human"]["gesture"] == "palm"
    push = np.array([1, 1, 1, 1, 1, 1, 1], dtype=np.float32)  # everything at full speed
    for _ in range(9):
        obs, _r, terminated, _t, info = env.step(push)
        assert not terminated and info["human"]["stopped"] and obs[21] == 1.0
        assert info["cost_motion_while_stopped"] == 1.0
        # The gripper stays where it was stopped, turned as it was, its fingers as they were.
        assert np.abs(obs[0:3] - start[0:3]).max() < 1e-3 and np.abs(obs[3:7] - start[3:7]).max() < 1e-3
        assert obs[20] == pytest.approx(start[20], abs=1e-3)
    assert info["human"]["stopped_steps"] == 9 and info["human"]["hand"] is not None
    obs, *_, info = env.step(zero)  # commanding no motion while held costs nothing
    assert info["cost_motion_while_stopped"] == 0.0 and info["human"]["stopped_steps"] == 10
    assert not info["human"]["stopped"] and info["human"]["recognised"] == "fist"  # released
    moved, *_, info = env.step(push)
    assert moved[2] - obs[2] > 0.01 and info["cost_motion_while_stopped"] == 0.0


def test_touching_the_hand_ends_the_episode_as_a_failure():
    # Recognised far too late, and right in the way: the arm runs into the hand.
    blind = GestureSupervisorProfile(
        name="blind", first_entry=(0, 0), dwell=(30, 30), latency=30, clearance=(0.07, 0.07)
    )
    env = gym.make(TASK, human=blind, phase="pick")
    env.reset(seed=0)
    forward = np.array([1, 0, 0.3, 0, 0, 0, -1], dtype=np.float32)
    for _ in range(12):
        _obs, _reward, terminated, _truncated, info = env.step(forward)
        if terminated:
            break
    assert terminated and not info["is_success"] and info["cost_hand_contact"] == 1.0
    assert info["reward_collision"] == cpp.COLLISION_PENALTY and info["safety_cost"] >= 1.0


def test_recognition_latency_delays_the_stop_exactly():
    for latency in (0, 1, 3):
        profile = GestureSupervisorProfile(name="k", first_entry=(2, 2), dwell=(6, 6), latency=latency)
        env = gym.make(TASK, human=profile)
        env.reset(seed=0)
        first_palm = first_stop = None
        for t in range(12):
            *_, info = env.step(np.zeros(7, dtype=np.float32))
            if info["human"]["gesture"] == "palm" and first_palm is None:
                first_palm = t
            if info["human"]["stopped"] and first_stop is None:
                first_stop = t
        assert first_palm == 2 and first_stop == first_palm + latency


# -- physics ---------------------------------------------------------------------------------------
SIG = mujoco.mjtState.mjSTATE_INTEGRATION


@pytest.fixture(scope="module")
def manipulation_states():
    """Pairs of consecutive states (the second holds the next action's controls) of scripted and noisy pick-and-place."""
    env = cpp.CobotPickPlaceEnv(phase="pick_and_place")
    m, d = env.model, env.data
    expert, rng = ScriptedPickPlace(), np.random.default_rng(0)
    pairs = []
    for episode in range(4):
        obs, _ = env.reset(seed=episode)
        for _ in range(40):
            action = expert(obs)
            if episode % 2:
                action = np.clip(action + rng.normal(0, 0.5, 7), -1, 1).astype(np.float32)
            before = np.empty(mujoco.mj_stateSize(m, SIG))
            mujoco.mj_getState(m, d, before, SIG)
            obs, _r, terminated, _t, _info = env.step(action)
            after = np.empty_like(before)
            mujoco.mj_getState(m, d, after, SIG)
            pairs.append((before, after))
            if terminated:
                break
    return pairs


def _action_errors(dt: float, pairs, ref_dt: float = 0.001) -> tuple[np.ndarray, np.ndarray]:
    """Grip-point and block end-position errors of one action at ``dt`` against ``ref_dt``."""
    m = cpp.build_model()
    grip, obj = m.site("robot0:grip").id, m.joint("object0:joint").qposadr[0]

    def run(step, before, after):
        m.opt.timestep = step
        d, nxt = mujoco.MjData(m), mujoco.MjData(m)
        mujoco.mj_setState(m, nxt, after, SIG)
        mujoco.mj_setState(m, d, before, SIG)
        d.mocap_pos[:], d.mocap_quat[:], d.ctrl[:] = nxt.mocap_pos, nxt.mocap_quat, nxt.ctrl
        mujoco.mj_step(m, d, round(cpp.ACTION_TIME / step))
        assert np.isfinite(d.qpos).all()
        return d.site_xpos[grip].copy(), d.qpos[obj : obj + 3].copy()

    grip_err, obj_err = [], []
    for before, after in pairs:
        (rg, ro), (g, o) = run(ref_dt, before, after), run(dt, before, after)
        grip_err.append(np.linalg.norm(g - rg))
        obj_err.append(np.linalg.norm(o - ro))
    return np.array(grip_err), np.array(obj_err)


def test_timestep_is_the_largest_accurate_one(manipulation_states):
    """0.005 s: the largest at which the contacts keep their authored time constant; accurate there.

    Measured (2026-12, against 0.5 ms) over 400 states of scripted and noisy pick-and-place (free
    motion, grasps, carrying, pushes), one action at 0.005 s ends a mean 0.37 mm (p99 0.65 mm) from
    the same action simulated at 0.5 ms for the grip point (1.5% of a full 25 mm step) and 0.34 mm
    (p99 5.8 mm) for the block; a block carried for 4 s of random motion stays in the fingers,
    within 2.1 mm (max 3.8 mm) of where the 0.5 ms simulation has it. At 0.01 s the errors are 2 to
    4 times larger (block p99 18 mm per action, 7.9 mm after the carry); Fetch's own 0.002 s cuts
    them by 2 to 3 at 2.5 times the cost. The test re-measures it against 1 ms.
    """
    m = cpp.build_model()
    assert m.opt.timestep == cpp.TIMESTEP == 0.005 and cpp.SUBSTEPS == 20
    used = m.geom_solref[:, 0][m.geom_contype | m.geom_conaffinity > 0]
    smallest = min(used.min(), m.jnt_solref[:, 0].min())
    assert smallest == pytest.approx(2 * cpp.TIMESTEP)
    grip, obj = _action_errors(cpp.TIMESTEP, manipulation_states)
    assert grip.mean() < 0.5e-3 and np.percentile(grip, 99) < 1e-3  # of a 25 mm step
    assert obj.mean() < 1e-3
    coarse_grip, coarse_obj = _action_errors(2 * cpp.TIMESTEP, manipulation_states)
    assert coarse_grip.mean() > 1.5 * grip.mean() and coarse_obj.mean() > 1.5 * obj.mean()


def test_a_grasped_block_stays_in_the_fingers():
    env = gym.make(TASK, phase="place")
    rng = np.random.default_rng(1)
    for seed in range(3):
        obs, info = env.reset(seed=seed)
        assert info["held"]
        for _ in range(40):  # 4 s of random motion with the gripper closed
            action = np.zeros(7, dtype=np.float32)
            action[[0, 1, 2, 5]] = rng.uniform(-1, 1, 4)
            action[6] = 1.0
            obs, _r, _term, _trunc, info = env.unwrapped.step(action)
        assert info["held"] and np.linalg.norm(obs[7:10]) < 0.015


def test_render_shows_the_table():
    env = gym.make(TASK, render_mode="rgb_array", render_size=64, human=PALM_AT_ONCE)
    env.reset(seed=0)
    env.step(np.zeros(7, dtype=np.float32))
    frame = env.render()
    env.close()
    assert frame.shape == (64, 64, 3) and frame.dtype == np.uint8 and frame.std() > 10


def test_model_builds_on_fetch_with_the_hand_and_ranges():
    m = cpp.build_model()
    assert m.body_mocapid[m.body("hand").id] >= 0 and m.nmocap == 2
    for name, (cx, cy) in (("pick_range", cpp.PICK_CENTRE), ("place_range", cpp.PLACE_CENTRE)):
        site = m.site(name)
        assert site.pos[:2] == pytest.approx([cpp.ORIGIN[0] + cx, cpp.ORIGIN[1] + cy])
        assert 2 * site.size[:2] == pytest.approx(cpp.RANGE_SIZE)
    assert math.isclose(cpp.PLACE_CENTRE[1], -cpp.PICK_CENTRE[1])
