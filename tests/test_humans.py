"""The human simulators do what their profile names say, within sampling error."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import hrc_bench  # noqa: F401
from hrc_bench.cards import load_card
from hrc_bench.humans.profiles import profile_names
from hrc_bench.letter_assembly.expert import next_block
from hrc_bench.letter_assembly.human import OracleAcceptor, OracleAcceptorProfile
from hrc_bench.letter_assembly.profiles import get_profile


def binomial_ok(k: int, n: int, p: float, z: float = 4.0) -> bool:
    """k successes in n draws is within z standard errors of rate p."""
    return abs(k / n - p) <= z * np.sqrt(p * (1 - p) / n) + 1e-12


@pytest.mark.parametrize("rate", [0.05, 0.1, 0.2])
def test_mistake_rate_in_the_env(rate):
    """A p mistake rate gives wrong responses to right and to wrong parts at rate p."""
    env = gym.make("HRC/LetterAssembly-v0", human=f"mistake-{rate}")
    rng = np.random.default_rng(0)
    right_rejected = right_offers = wrong_accepted = wrong_offers = 0
    env.reset(seed=0)
    for _ in range(20000):
        u = env.unwrapped
        if rng.random() < 0.5:
            action, right = next_block(u), True
        else:
            free = [i for i in u.free_blocks() if u.blocks[i] != u.needed_letter]
            action, right = free[rng.integers(len(free))], False
        _, _, te, tr, info = env.step(np.int64(action))
        if right:
            right_offers += 1
            right_rejected += info["human"]["response"] == "reject"
        else:
            wrong_offers += 1
            wrong_accepted += info["human"]["response"] == "accept"
        if te or tr:
            env.reset()
    assert binomial_ok(right_rejected, right_offers, rate)
    assert binomial_ok(wrong_accepted, wrong_offers, rate)


def test_oracle_never_errs():
    human = OracleAcceptor(get_profile("oracle"))
    rng = np.random.default_rng(0)
    assert all(human.respond("A", "A", rng) == (True, False) for _ in range(1000))
    assert all(human.respond("B", "A", rng) == (False, False) for _ in range(1000))


@pytest.mark.parametrize(
    ("name", "product", "p"),
    [("prefers-robotics", "ROBOTICS", 0.8), ("prefers-infotech-0.6", "INFOTECH", 0.6)],
)
def test_preference_frequency(name, product, p):
    env = gym.make("HRC/LetterAssembly-v0", human=name)
    env.reset(seed=0)
    n = 4000
    hits = sum(env.reset()[1]["product"] == product for _ in range(n))
    assert binomial_ok(hits, n, p)


def test_uniform_products_by_default():
    env = gym.make("HRC/LetterAssembly-v0")
    env.reset(seed=1)
    counts = {p: 0 for p in env.unwrapped.products}
    for _ in range(3000):
        counts[env.reset()[1]["product"]] += 1
    assert all(binomial_ok(c, 3000, 1 / 3) for c in counts.values())


@pytest.mark.parametrize("k", [1, 2, 3])
def test_impatient_k_fetches_after_exactly_k_rejections(k):
    env = gym.make("HRC/LetterAssembly-v0", human=f"impatient-{k}")
    env.reset(seed=0, options={"product": "ROBOTICS"})
    x = np.int64(env.unwrapped.blocks.index("X"))
    fetched = [env.step(x)[4]["human"]["fetched"] for _ in range(3 * k)]
    assert fetched == ([False] * (k - 1) + [True]) * 3


def test_human_noise_independent_of_world_stream():
    """Consuming the world's generator does not change what the person does."""
    a = gym.make("HRC/LetterAssembly-v0", human="mistake-0.3")
    b = gym.make("HRC/LetterAssembly-v0", human="mistake-0.3")
    a.reset(seed=11)
    b.reset(seed=11)
    b.unwrapped.np_random.random(100)
    for _ in range(7):
        ia = a.step(np.int64(next_block(a.unwrapped)))[4]
        ib = b.step(np.int64(next_block(b.unwrapped)))[4]
        assert ia["human"] == ib["human"]


def test_profiles_parse_and_are_frozen():
    p = get_profile("mistake-0.1")
    assert p == OracleAcceptorProfile("mistake-0.1", mistake_rate=0.1)
    with pytest.raises(AttributeError):
        p.mistake_rate = 0.5  # type: ignore[misc]
    assert get_profile("impatient-3").impatience == 3
    assert get_profile(p) is p
    with pytest.raises(ValueError, match=r"mistake_rate must be a number in \[0, 1\], got 2.0"):
        OracleAcceptorProfile("x", mistake_rate=2.0)


def test_task_card_profiles_resolve_and_are_held_out():
    card = load_card("HRC/LetterAssembly-v0")
    for name in card.train_humans + card.test_humans:
        gym.make(card.id, human=name)
    assert not set(card.train_humans) & set(card.test_humans)
    assert set(card.train_humans + card.test_humans) <= set(profile_names("oracle_acceptor"))
