"""The LetterAssembly env contract: check_env, determinism, reward terms, episode logic, bad input."""

from __future__ import annotations

import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import hrc_bench
from hrc_bench.letter_assembly.expert import ExpertPolicy, next_block

TASKS = ["HRC/LetterAssembly-v0", "HRC/LetterAssemblyAmbiguous-v0"]


def rollout(env, seed, steps=200, policy_seed=0):
    rng = np.random.default_rng(policy_seed)
    trace = []
    obs, info = env.reset(seed=seed)
    trace.append(obs.tobytes())
    for _ in range(steps):
        obs, r, te, tr, info = env.step(np.int64(rng.integers(env.action_space.n)))
        trace.append((obs.tobytes(), r, te, tr, info["human"]["response"], info["human"]["mistake"]))
        if te or tr:
            obs, info = env.reset()
            trace.append(obs.tobytes())
    return trace


@pytest.mark.parametrize("task", TASKS)
def test_check_env(task):
    env = gym.make(task)
    check_env(env.unwrapped, skip_render_check=False)
    assert env.spec.max_episode_steps == 50


@pytest.mark.parametrize("task", TASKS)
@pytest.mark.parametrize("human", ["oracle", "mistake-0.2", "impatient-2"])
def test_same_seed_bit_identical(task, human):
    a = rollout(gym.make(task, human=human), seed=7)
    b = rollout(gym.make(task, human=human), seed=7)
    assert a == b
    assert a != rollout(gym.make(task, human=human), seed=8)


def test_pickle_roundtrip_continues_identically():
    env = gym.make("HRC/LetterAssembly-v0", human="mistake-0.2")
    env.reset(seed=3)
    env.step(np.int64(0))
    clone = pickle.loads(pickle.dumps(env))
    for a in [1, 2, 3, 4, 5]:
        x, y = env.step(np.int64(a)), clone.step(np.int64(a))
        assert np.array_equal(x[0], y[0]) and x[1:4] == y[1:4]


def test_registration_idempotent_and_module_prefix():
    ids = hrc_bench.register_tasks()
    assert hrc_bench.register_tasks() == ids
    assert "HRC/LetterAssembly-v0" in ids and "HRC/LetterAssemblyAmbiguous-v0" in ids
    assert gym.make("hrc_bench:HRC/LetterAssembly-v0").unwrapped.blocks == "ABCEFHIMNOORSTX"


def test_spaces_match_the_study():
    env = gym.make("HRC/LetterAssembly-v0")
    assert env.observation_space.shape == (8, 15)
    assert env.action_space == gym.spaces.Discrete(15)
    obs, info = env.reset(seed=0)
    assert obs.sum() == 1.0 and obs[0].sum() == 1.0 and info["word"] == info["product"][0]


@pytest.mark.parametrize("product", ["ROBOTICS", "MACHINES", "INFOTECH"])
def test_expert_scores_seven(product):
    env = gym.make("HRC/LetterAssembly-v0")
    obs, _ = env.reset(seed=0, options={"product": product})
    total, expert = 0.0, ExpertPolicy()
    for _ in range(7):
        obs, r, te, tr, info = env.step(expert(obs, env=env.unwrapped))
        total += r
    assert te and not tr and total == 7.0
    assert info["is_success"] and info["word"] == product
    assert obs.sum() == 8 and (obs.sum(axis=1) == 1).all()


def test_reward_terms_sum_to_reward():
    env = gym.make("HRC/LetterAssembly-v0", human="mistake-0.2")
    env.reset(seed=1)
    rng = np.random.default_rng(0)
    seen = set()
    for _ in range(500):
        _, r, te, tr, info = env.step(np.int64(rng.integers(15)))
        terms = {k: v for k, v in info.items() if k.startswith("reward_")}
        assert set(terms) == {"reward_accept", "reward_reject", "reward_invalid"}
        assert sum(terms.values()) == r
        seen |= {k for k, v in terms.items() if v}
        if te or tr:
            env.reset()
    assert seen == {"reward_accept", "reward_reject", "reward_invalid"}


def test_rejection_and_invalid_offer():
    env = gym.make("HRC/LetterAssembly-v0")
    env.reset(seed=0, options={"product": "ROBOTICS"})
    u = env.unwrapped
    r_block = u.blocks.index("R")
    _, r, _, _, info = env.step(np.int64(r_block))  # R is already placed by the person
    assert r == -1 and info["reward_invalid"] == -1 and info["human"]["response"] == "none"
    _, r, _, _, info = env.step(np.int64(u.blocks.index("X")))
    assert r == -1 and info["reward_reject"] == -1 and info["human"]["response"] == "reject"
    assert info["rejections"] == 1 and info["word"] == "R"
    # either O block is the right part: same-letter blocks are interchangeable
    second_o = u.blocks.rindex("O")
    _, r, _, _, info = env.step(np.int64(second_o))
    assert r == 1 and info["word"] == "RO"


def test_impatient_person_fetches_the_part():
    env = gym.make("HRC/LetterAssembly-v0", human="impatient-2")
    env.reset(seed=0, options={"product": "MACHINES"})
    x = np.int64(env.unwrapped.blocks.index("X"))
    _, _, _, _, info = env.step(x)
    assert not info["human"]["fetched"] and info["word"] == "M"
    _, r, _, _, info = env.step(x)
    assert info["human"]["fetched"] and info["human_fetches"] == 1 and info["word"] == "MA" and r == -1


def test_time_limit_truncates():
    env = gym.make("HRC/LetterAssembly-v0")
    env.reset(seed=0)
    x = np.int64(env.unwrapped.blocks.index("X"))
    for _t in range(50):
        _, _, te, tr, _ = env.step(x)
        assert not te
    assert tr


def test_custom_products_and_derived_blocks():
    env = gym.make("HRC/LetterAssembly-v0", products=["CAT", "ACT"], blocks="")
    assert env.unwrapped.blocks == "ACT" and env.observation_space.shape == (3, 3)
    check_env(env.unwrapped)


def test_ambiguous_variant_shares_prefixes():
    env = gym.make("HRC/LetterAssemblyAmbiguous-v0")
    products = env.unwrapped.products
    assert len({p[:2] for p in products}) == 1


def test_dead_end_after_mistaken_acceptance_terminates():
    env = gym.make("HRC/LetterAssembly-v0", products=["ABA"], blocks="AAB", human="mistake-1.0")
    env.reset(seed=0)
    # the person wrongly accepts the second A where B belongs; no A is left for the last letter
    _, r, te, _, info = env.step(np.int64(1))
    assert r == 1 and info["human"]["mistake"] and info["word"] == "AA"
    assert te and info["dead_end"] and not info["correct"] and not info["is_success"]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"human": "grumpy"}, r"unknown human profile 'grumpy'.*known profiles: oracle"),
        ({"products": ["ROBOTICS", "ZEBRA"]}, r"cannot spell product 'ZEBRA': missing .*'Z'"),
        ({"products": ["robotics"]}, r"upper-case word"),
        ({"products": "ROBOTICS"}, r"non-empty list of words"),
        ({"human": "prefers-zebra"}, r"prefers 'ZEBRA', which is not one of the task's products"),
        ({"human": "mistake-1.5"}, r"unknown human profile"),
    ],
)
def test_bad_kwargs_clear_error(kwargs, match):
    with pytest.raises(ValueError, match=match):
        gym.make("HRC/LetterAssembly-v0", **kwargs)


@pytest.mark.parametrize(
    ("action", "error", "match"),
    [
        (15, ValueError, r"block index in \[0, 15\), got 15"),
        (-1, ValueError, r"block index in \[0, 15\), got -1"),
        (1.5, TypeError, r"integer block index in \[0, 15\), got 1.5 of type float"),
        (np.array([1, 2]), TypeError, r"with shape \(2,\)"),
        (np.float32("nan"), TypeError, r"integer block index"),
        (True, TypeError, r"integer block index"),
        ("3", TypeError, r"of type str"),
    ],
)
def test_bad_action_clear_error(action, error, match):
    env = gym.make("HRC/LetterAssembly-v0").unwrapped  # unwrapped: the env's own check, not the checker's
    env.reset(seed=0)
    with pytest.raises(error, match=match):
        env.step(action)


def test_bad_reset_product_option():
    env = gym.make("HRC/LetterAssembly-v0")
    with pytest.raises(ValueError, match=r"option product must be one of"):
        env.reset(seed=0, options={"product": "ZEBRA"})


def test_fixing_the_product_keeps_human_stream():
    """Forcing the product draws the choice anyway, so the noise that follows is the same."""
    a = gym.make("HRC/LetterAssembly-v0", human="mistake-0.5")
    b = gym.make("HRC/LetterAssembly-v0", human="mistake-0.5")
    a.reset(seed=5)
    b.reset(seed=5, options={"product": "MACHINES"})
    ma = [a.step(np.int64(next_block(a.unwrapped)))[4]["human"]["mistake"] for _ in range(3)]
    mb = [b.step(np.int64(next_block(b.unwrapped)))[4]["human"]["mistake"] for _ in range(3)]
    assert ma == mb


def test_vector_env_expert_scores_seven_and_autoresets():
    venv = gym.make_vec("HRC/LetterAssembly-v0", num_envs=64, vectorization_mode="vector_entry_point")
    obs, _ = venv.reset(seed=0)
    assert obs.shape == (64, 8, 15) and (obs.sum(axis=(1, 2)) == 1).all()
    # the expert in the vector env: read each env's needed letter from its state
    returns = np.zeros(64)
    for _ in range(7):
        u = venv.unwrapped
        needed = u._product_letters[u._product, u._length]
        match = (~u._used) & (u._block_letter[None, :] == needed[:, None])
        obs, r, te, tr, _ = venv.step(match.argmax(axis=1))
        returns += r
    assert (returns == 7).all() and te.all() and not tr.any()
    obs, r, te, tr, _ = venv.step(np.zeros(64, np.int64))  # next-step autoreset
    assert (r == 0).all() and (obs.sum(axis=(1, 2)) == 1).all()


def test_vector_env_rejects_bad_actions():
    venv = gym.make_vec("HRC/LetterAssembly-v0", num_envs=4, vectorization_mode="vector_entry_point")
    venv.reset(seed=0)
    with pytest.raises(ValueError, match=r"integer array of shape \(4,\)"):
        venv.step(np.zeros(3, np.int64))
    with pytest.raises(ValueError, match=r"integer array"):
        venv.step(np.full(4, np.nan))
    with pytest.raises(ValueError, match=r"block indices in \[0, 15\)"):
        venv.step(np.full(4, 99))


def test_vector_env_truncates_at_time_limit():
    venv = gym.make_vec("HRC/LetterAssembly-v0", num_envs=3, vectorization_mode="vector_entry_point")
    venv.reset(seed=0)
    x = np.full(3, "ABCEFHIMNOORSTX".index("X"))
    for _ in range(49):
        _, _, te, tr, _ = venv.step(x)
        assert not tr.any() and not te.any()
    _, _, te, tr, _ = venv.step(x)
    assert tr.all()


def test_vector_env_dead_end_and_impatience():
    venv = gym.make_vec(
        "HRC/LetterAssembly-v0",
        num_envs=2,
        vectorization_mode="vector_entry_point",
        products=["ABA"],
        blocks="AAB",
        human="mistake-1.0",
    )
    venv.reset(seed=0)
    _, r, te, _, _ = venv.step(np.array([1, 1]))
    assert (r == 1).all() and te.all()
    venv = gym.make_vec(
        "HRC/LetterAssembly-v0", num_envs=2, vectorization_mode="vector_entry_point", human="impatient-2"
    )
    venv.reset(seed=0)
    x = np.full(2, "ABCEFHIMNOORSTX".index("X"))
    venv.step(x)
    obs, r, _, _, _ = venv.step(x)
    assert (r == -1).all() and (obs.sum(axis=(1, 2)) == 2).all()


def test_vector_env_mistake_rate():
    venv = gym.make_vec(
        "HRC/LetterAssembly-v0", num_envs=2000, vectorization_mode="vector_entry_point", human="mistake-0.1"
    )
    venv.reset(seed=0)
    u = venv.unwrapped
    needed = u._product_letters[u._product, u._length]
    match = (~u._used) & (u._block_letter[None, :] == needed[:, None])
    _, r, _, _, _ = venv.step(match.argmax(axis=1))
    rejected = (r == -1).mean()
    assert abs(rejected - 0.1) < 4 * np.sqrt(0.09 / 2000)
