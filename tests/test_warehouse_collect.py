"""HRC/WarehouseCollect-v0: the env contract, the physics, the camera features, the rewards."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import hrc_bench  # noqa: F401
from hrc_bench.cards import load_card
from hrc_bench.evaluation.policies import RandomPolicy
from hrc_bench.evaluation.protocol import run_episode
from hrc_bench.warehouse_collect import env as wc
from hrc_bench.warehouse_collect.expert import ScriptedCollector

TASK = "HRC/WarehouseCollect-v0"


@pytest.mark.parametrize("human", [None, "casual"])
def test_check_env(human):
    env = gym.make(TASK, human=human)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_render_gives_top_and_first_person_views():
    env = gym.make(TASK, render_mode="rgb_array", render_size=64)
    env.reset(seed=0)
    frame = env.render()
    env.close()
    assert frame.shape == (64, 64 + 64 * 4 // 3, 3) and frame.dtype == np.uint8
    assert frame.std() > 10  # not a blank image


def test_camera_image_needs_no_opengl():
    env = gym.make(TASK)
    env.reset(seed=0, options={"start": 0})  # facing box 2
    img = env.unwrapped.camera_image(scale=2)
    green = (img == [26, 190, 50]).all(axis=-1)
    assert img.shape == (round(0.75 * 2 * wc.CAMERA_COLUMNS), 2 * wc.CAMERA_COLUMNS, 3) and green.any()


def rollout(human, seed, steps=120):
    env = gym.make(TASK, human=human)
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(123)
    out = [obs.tobytes(), repr(info)]
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(rng.uniform(0, 1, 2).astype(np.float32))
        out += [obs.tobytes(), reward, terminated, truncated, repr(info)]
        if terminated or truncated:
            obs, info = env.reset()
            out.append(obs.tobytes())
    return out


@pytest.mark.parametrize("human", [None, "distracted-novice"])
def test_same_seed_is_bit_identical(human):
    assert rollout(human, 7) == rollout(human, 7)


def test_different_seeds_differ():
    assert rollout(None, 1) != rollout(None, 2)


def test_reward_terms_sum_to_reward_and_types():
    env = gym.make(TASK)
    env.reset(seed=0)
    policy = ScriptedCollector()
    policy.reset(0)
    seen_approach = False
    for _ in range(200):
        obs, reward, terminated, _truncated, info = env.step(policy(obs := None, env=env.unwrapped))
        assert type(reward) is float
        terms = [v for k, v in info.items() if k.startswith("reward_")]
        assert math.isclose(sum(terms), reward, abs_tol=1e-12)
        assert env.observation_space.contains(obs)
        seen_approach |= info["reward_approach"] > 0
        if terminated:
            break
    assert terminated and info["is_success"] and info["total_success"] == 7 and seen_approach


def test_green_reward_is_the_green_share_and_none_visible_costs():
    env = gym.make(TASK)
    obs, _ = env.reset(seed=0, options={"start": 0})
    obs, reward, *_, info = env.step(np.array([0.5, 0.5], dtype=np.float32))
    assert (
        obs[8] > 0 and info["reward_green"] == pytest.approx(float(obs[8])) and info["reward_no_green"] == 0
    )
    for _ in range(30):  # spin until no box is in view
        obs, reward, *_, info = env.step(np.array([0.0, 1.0], dtype=np.float32))
        if obs[8] == 0:
            break
    assert obs[8] == 0 and reward == pytest.approx(-0.1) and info["reward_no_green"] == -0.1


def test_observation_layout():
    env = gym.make(TASK)
    obs, _ = env.reset(seed=0, options={"start": 0})  # box 2 straight ahead, 0.5 m away
    assert obs.shape == (14,) and obs.dtype == np.float32
    assert (obs[:8] == 0).all()  # nothing within 0.2 m
    green, gray, gx, gy = obs[8], obs[9], obs[10], obs[11]
    assert 0 < green < 0.5 and gray > 0 and 0.35 < gx < 0.65 and gy > 0
    for _ in range(40):  # drive through box 2 (approached: removed) to the north wall
        obs, *_ = env.step(np.array([1.0, 1.0], dtype=np.float32))
    assert (
        obs[:5].max() > 0.5 and (obs[5:8] == 0).all()
    )  # the front sensors see the wall, the back ones nothing
    assert obs[9] > 0.5  # the wall fills the view


def test_approached_box_is_removed():
    env = gym.make(TASK)
    env.reset(seed=0, options={"start": 0})
    for _ in range(20):
        obs, _reward, _terminated, _truncated, info = env.step(np.array([1.0, 1.0], dtype=np.float32))
        if info["total_success"]:
            break
    assert info["total_success"] == 1 and info["reward_approach"] == 100.0
    u = env.unwrapped
    assert len(u.remaining_boxes()) == 6 and wc.BOXES[2] not in u.remaining_boxes()
    assert (u.ray_classes() != wc.GREEN).all() or obs[8] < 0.05  # the removed box is out of view


@pytest.mark.parametrize(
    "action, message",
    [
        (np.array([0.5]), r"shape \(2,\).*got shape \(1,\)"),
        (np.array([[0.5, 0.5]]), r"got shape \(1, 2\)"),
        (np.array([np.nan, 0.5]), "finite"),
        (np.array([0.5, np.inf]), "finite"),
        ("fast", "wheel speeds"),
        (np.array(["a"] * 2), "of dtype <U1"),
        (np.zeros(2, dtype=object), "of dtype object"),
        (np.zeros(2, dtype=complex), "of dtype complex128"),
        (np.ones(2, dtype=bool), "of dtype bool"),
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
    oa = a.step(np.array([2.0, -1.0], dtype=np.float32))[0]
    ob = b.step(np.array([1.0, 0.0], dtype=np.float32))[0]
    assert np.array_equal(oa, ob)
    assert np.array_equal(a.step([1.5, 0.2])[0], b.step((1.0, 0.2))[0])  # lists and tuples too


def test_start_poses():
    env = gym.make(TASK)
    assert (
        len(wc.ALL_STARTS) == 14
        and wc.ALL_STARTS[:7] == wc.STARTS
        and wc.ALL_STARTS[7:] == wc.HELD_OUT_STARTS
    )
    for k, (x, y, yaw) in enumerate(wc.ALL_STARTS):
        assert env.reset(seed=0, options={"start": k})[1]["start"] == k
        px, py, pyaw = env.unwrapped.robot_pose()
        assert (px, py) == pytest.approx((x, y)) and math.cos(pyaw - math.radians(yaw)) == pytest.approx(1)
    starts = {gym.make(TASK).reset(seed=s)[1]["start"] for s in range(60)}
    assert starts == set(range(7))  # sampled from the seed, among the training poses only
    assert gym.make(TASK, start=4).reset(seed=0)[1]["start"] == 4
    assert gym.make(TASK, start=11).reset(seed=0)[1]["start"] == 11
    assert env.unwrapped.starts == wc.STARTS  # what validation loops over
    with pytest.raises(ValueError, match=r"0\.\.13"):
        env.reset(seed=0, options={"start": 14})
    with pytest.raises(ValueError, match=r"0\.\.13"):
        gym.make(TASK, start=14)
    with pytest.raises(ValueError, match="start"):
        gym.make(TASK, start=-1)
    with pytest.raises(ValueError, match="unknown reset options"):
        env.reset(seed=0, options={"product": "X"})


def test_unknown_human_profile_is_a_clear_error():
    with pytest.raises(ValueError, match=r"unknown human profile .sleepy.*known profiles: oracle") as e:
        gym.make(TASK, human="sleepy")
    assert "\n" not in str(e.value)


def test_model_matches_the_constants():
    root = ET.parse(wc.ASSET).getroot()
    for i, (x, y, s) in enumerate(wc.BOXES):
        body = root.find(f".//body[@name='box{i}']")
        assert [float(v) for v in body.get("pos").split()] == pytest.approx([x, y, s])
        assert [float(v) for v in body.find("geom").get("size").split()] == pytest.approx([s, s, s])
    m = mujoco.MjModel.from_xml_path(str(wc.ASSET))
    assert m.opt.timestep == 0.02 and m.nsensor == 8
    assert all(m.sensor_type[i] == mujoco.mjtSensor.mjSENS_RANGEFINDER for i in range(8))
    assert m.sensor_cutoff[:8] == pytest.approx(wc.IR_RANGE)
    assert m.opt.timestep * wc.SUBSTEPS == pytest.approx(0.4)  # the study's 400 ms action


def _pose_errors(dt: float, states, ref_dt: float = 0.001) -> tuple[np.ndarray, float]:
    """End-pose error of one 400 ms action at ``dt`` against the same action at ``ref_dt``."""
    m = mujoco.MjModel.from_xml_path(str(wc.ASSET))
    sig = mujoco.mjtState.mjSTATE_INTEGRATION
    errors, hop = [], 0.0

    def run(step: float, state, ctrl):
        m.opt.timestep = step
        d = mujoco.MjData(m)
        mujoco.mj_setState(m, d, state, sig)
        d.ctrl[:2] = ctrl
        top = 0.0
        for _ in range(round(0.4 / step)):
            mujoco.mj_step(m, d)
            top = max(top, d.qpos[2])
        return d.qpos[:2].copy(), top

    for state, ctrl in states:
        ref, _ = run(ref_dt, state, ctrl)
        got, top = run(dt, state, ctrl)
        errors.append(np.linalg.norm(got - ref))
        hop = max(hop, top)
    return np.array(errors), hop


@pytest.fixture(scope="module")
def driving_states():
    """States met while driving randomly around the arena, wall and box contacts included."""
    m = mujoco.MjModel.from_xml_path(str(wc.ASSET))
    m.opt.timestep = 0.001
    d = mujoco.MjData(m)
    d.qpos[:2] = [-0.3, 0.3]
    mujoco.mj_forward(m, d)
    rng = np.random.default_rng(0)
    sig = mujoco.mjtState.mjSTATE_INTEGRATION
    states = []
    for _ in range(60):
        d.ctrl[:2] = rng.uniform(-wc.WHEEL_SPEED, wc.WHEEL_SPEED, 2) if rng.random() < 0.5 else wc.WHEEL_SPEED
        mujoco.mj_step(m, d, 400)
        state = np.empty(mujoco.mj_stateSize(m, sig))
        mujoco.mj_getState(m, d, state, sig)
        states.append((state, rng.uniform(-wc.WHEEL_SPEED, wc.WHEEL_SPEED, 2)))
    return states


def test_timestep_is_the_largest_accurate_one(driving_states):
    """0.02 s: mean end-pose error of an action under 2.5 mm, no lift-off; 0.04 s: over twice that.

    Measured (2026-12, against 0.5 ms), over states from random driving (wall and
    box contacts included), one 400 ms action at 0.02 s ends a mean 1.9 mm (p99 4.6 mm) from the
    same action simulated at 0.5 ms, without the chassis lifting off: 3% of the 61 mm a full-speed
    action covers. At 0.04 s the error is 3.2 times larger (6.0 mm, p99 15 mm); 0.01 s would cut it
    to 0.6 mm at twice the cost.
    """
    errors, hop = _pose_errors(0.02, driving_states)
    coarse, _ = _pose_errors(0.04, driving_states)
    assert errors.mean() < 2.5e-3 and np.percentile(errors, 99) < 1e-2 and hop < 5e-3
    assert coarse.mean() > 2 * errors.mean() and coarse.mean() > 4e-3


def test_held_out_starts_come_from_their_rule_and_are_new_poses():
    """The held-out poses (revision 4's final test, revision 5's scenes' poses) are the rule's output, clear of the boxes and away from every training pose."""
    assert wc.derive_held_out_starts() == wc.HELD_OUT_STARTS
    for x, y, yaw in wc.HELD_OUT_STARTS:
        assert -180.0 <= yaw < 180.0 and max(abs(x), abs(y)) <= 0.85
        assert all(math.hypot(x - sx, y - sy) >= 0.3 - 1e-9 for sx, sy, _ in wc.STARTS)
        assert all(math.hypot(x - bx, y - by) > h * math.sqrt(2) + wc.ROBOT_RADIUS for bx, by, h in wc.BOXES)
    # A pose is not approached at its start: no box counts before the first step.
    env = gym.make(TASK)
    for k in range(7, 14):
        assert env.reset(seed=0, options={"start": k})[1]["total_success"] == 0
        assert env.step([0.5, 0.5])[4]["total_success"] == 0


def test_held_out_scenes_come_from_their_rule_and_move_the_boxes():
    """The final test's scenes: held-out pose 7 + k with layout k, the rule's, inside the walls, passable, smaller boxes."""
    assert wc.derive_held_out_layouts() == wc.HELD_OUT_LAYOUTS
    card = load_card(TASK)
    assert card.condition == "scene" and list(card.conditions) == list(range(7))  # every scene, only them
    smallest = min(h for _, _, h in wc.BOXES)
    assert (
        wc.HELD_OUT_HALF_SIZES == (0.018, 0.034) and smallest == 0.035
    )  # the factor 2 below the study's 35..70 mm
    outside = 0
    drawn = set()
    for k, layout in enumerate(wc.HELD_OUT_LAYOUTS):
        assert len(layout) == len(wc.BOXES)
        for _, _, h in layout:  # every box smaller than the study's smallest, in whole millimetres
            assert (
                0.018 <= h <= 0.034 and h < smallest and round(h * 1000) == pytest.approx(h * 1000, abs=1e-9)
            )
            drawn.add(h)
        sx, sy, _ = wc.HELD_OUT_STARTS[k]
        for i, (x, y, h) in enumerate(layout):
            assert max(abs(x), abs(y)) <= 1.0 - 0.05 - h + 1e-9  # 5 cm inside the walls' faces
            assert math.hypot(x - sx, y - sy) >= h * math.sqrt(2) + wc.ROBOT_RADIUS + 0.10 - 1e-9
            for bx, by, bh in layout[:i]:  # the robot fits between any two boxes
                assert math.hypot(x - bx, y - by) >= (h + bh) * math.sqrt(2) + 2 * wc.ROBOT_RADIUS - 1e-9
            outside += max(abs(x), abs(y)) > 0.70
        assert layout != wc.BOXES
    assert outside == 21  # of 49: outside the study's layout's extent (the card says so)
    assert len(drawn) >= 10  # the sizes are spread over the range, not one size
    env = gym.make(TASK)
    u = env.unwrapped
    for k, layout in enumerate(wc.HELD_OUT_LAYOUTS):
        _, info = env.reset(seed=0, options={"scene": k})
        assert info["scene"] == k and info["start"] == 7 + k and info["total_success"] == 0
        assert u.remaining_boxes() == list(layout)
        px, py, _ = u.robot_pose()
        assert (px, py) == pytest.approx(wc.HELD_OUT_STARTS[k][:2])
        mocap = [tuple(np.round(u.data.mocap_pos[i], 3)) for i in u._box_mocap]
        assert mocap == [(x, y, h) for x, y, h in layout]
        for g, (_, _, h) in zip(u._box_geoms, layout, strict=True):  # the cubes are the scene's sizes
            assert list(u.model.geom_size[g]) == [h, h, h] and list(u.model.geom_aabb[g][3:]) == [h, h, h]
        assert env.step([0.5, 0.5])[4]["total_success"] == 0
    # A start after a scene puts the study's boxes back.
    assert env.reset(seed=0, options={"start": 0})[1]["scene"] is None
    assert u.remaining_boxes() == list(wc.BOXES)
    fresh = gym.make(TASK).unwrapped.model  # with the study's sizes and bounds exactly as compiled
    for g in u._box_geoms:
        for field in ("geom_size", "geom_rbound", "geom_aabb"):
            assert np.array_equal(getattr(u.model, field)[g], getattr(fresh, field)[g]), field
    for bad in (7, -1, True, 1.0, "0"):
        with pytest.raises(ValueError, match=r"scene must be a held-out scene index in 0\.\.6"):
            env.reset(seed=0, options={"scene": bad})
    with pytest.raises(ValueError, match="not both"):
        env.reset(seed=0, options={"scene": 0, "start": 7})


def test_an_episode_does_not_depend_on_the_scenes_before_it():
    """Resizing the boxes for a scene and back leaves nothing behind: the same episode on a fresh env and on a used one."""
    env = gym.make(TASK)
    scripted = ScriptedCollector()
    fresh_scene = run_episode(gym.make(TASK), scripted, seed=3, options={"scene": 4})
    fresh_start = run_episode(gym.make(TASK), scripted, seed=3, options={"start": 2})
    run_episode(env, scripted, seed=1, options={"scene": 6})
    for fresh, options in ((fresh_start, {"start": 2}), (fresh_scene, {"scene": 4})):
        used = run_episode(env, scripted, seed=3, options=options)
        assert np.array_equal(np.array(used.observations), np.array(fresh.observations))
        assert used.rewards == fresh.rewards and used.info["total_success"] == fresh.info["total_success"]
        run_episode(env, scripted, seed=1, options={"scene": 0})


def test_scripted_collector_and_random_policy_anchor_the_task():
    """The scripted collector finds all 7 boxes from every start, in about 93 of the 200 steps.

    That length calibrated ``WHEEL_SPEED`` to the study's difficulty. Measured at the full budget
    (2026-12, 10 runs each): at 8.5 rad/s TD3 collected all 7 boxes in 72 steps, too easy a task for
    the human helper to fix anything; at 3.4 rad/s (132 scripted steps) TD3 averaged 5.7 boxes; at
    5.1 rad/s, 6.6 boxes. The study's TD3: 6.7 boxes in 180 steps.
    """
    env = gym.make(TASK)
    scripted, random = ScriptedCollector(), RandomPolicy(env.action_space)
    lengths = []
    for start in range(7):
        ep = run_episode(env, scripted, seed=start, options={"start": start})
        assert ep.info["total_success"] == 7
        lengths.append(ep.length)
    # The wheel speed is calibrated with this (the docstring): 93 of 200 steps.
    assert 88 <= np.mean(lengths) <= 98
    for start in range(7, 14):  # and from every held-out pose: the normalization's 1 is reachable
        assert run_episode(env, scripted, seed=start, options={"start": start}).info["total_success"] == 7
    for scene in range(7):  # and in every held-out scene, the final test's
        assert run_episode(env, scripted, seed=scene, options={"scene": scene}).info["total_success"] == 7
    boxes = [
        run_episode(env, random, seed=s, options={"start": s % 7}).info["total_success"] for s in range(5)
    ]
    assert np.mean(boxes) < 3


def test_camera_rays_see_what_the_full_geometry_shows():
    """The camera rays classify every ray as the solid walls and the floor would.

    They are cast against the walls' inner faces (planes cut to the walls' height) and the boxes
    only, not the floor: a ray that reaches the floor first passes under the faces and hits
    nothing, which is the floor's class. Checked along episodes that approach boxes, so rays
    also pass where removed boxes stood.
    """
    env = gym.make(TASK, human="oracle")
    u = env.unwrapped
    m, d = u.model, u.data
    walls = {m.geom(n).id for n in ("wall_north", "wall_south", "wall_east", "wall_west")}
    boxes = {m.geom(f"box{i}").id for i in range(7)}
    assert m.geom("floor").group[0] == 2  # rendered, not ray-cast by the camera
    solid = np.array([1, 0, 1, 0, 0, 0], dtype=np.uint8)  # boxes (0), floor and solid walls (2)
    rng = np.random.default_rng(0)
    geomid = np.zeros(1, dtype=np.int32)
    checked, seen, removed = 0, set(), 0
    for start in (2, 5):
        env.reset(seed=start, options={"start": start})
        for step in range(200):
            # one step in three straight ahead, the others random (the helper steers to boxes on a stall)
            action = rng.uniform(0, 1, 2) if step % 3 else np.array([0.9, 0.9])
            *_, terminated, _, info = env.step(action.astype(np.float32))
            if step % 4:
                continue
            classes = u.ray_classes()
            for k, vec in enumerate(u._ray_vec3):
                mujoco.mj_ray(m, d, u._cam_pos, vec, solid, 1, -1, geomid)
                g = int(geomid[0])
                expected = wc.GREEN if g in boxes else wc.GRAY if g in walls else 0
                assert classes[k] == expected, f"ray {k} at step {step}: {classes[k]} != {expected}"
                seen.add(expected)
                checked += 1
            removed = info["total_success"]
            if terminated:
                break
    assert checked >= 80 * wc.CAMERA_COLUMNS * (len(wc.CAMERA_ROW_EDGES) - 1)
    assert seen == {0, wc.GREEN, wc.GRAY} and removed >= 1
