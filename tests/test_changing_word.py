"""LetterAssembly's `changes-word-K` partners: once K parts are assembled, they want the rest of another product.

The held-out partners with room above the reference (issue 24): what they want next is not in the
observation (the parts assembled), only in their rejections, so a policy that maps the assembly to
the next part cannot follow them, while the oracle's expert can.
"""

from __future__ import annotations

from collections import Counter

import gymnasium as gym
import numpy as np
import pytest

import hrc_bench  # noqa: F401
from hrc_bench.letter_assembly.human import OracleAcceptor
from hrc_bench.letter_assembly.profiles import get_profile

TASK = "HRC/LetterAssembly-v0"


def test_profile_names_parse_and_bad_ones_are_refused() -> None:
    assert get_profile("changes-word-2").changes_word_at == 2
    with pytest.raises(ValueError, match=r"^changes_word_at must be an integer in \[1, 49\]"):
        get_profile("changes-word-50")
    with pytest.raises(ValueError, match="unknown human profile 'changes-word-0'"):
        get_profile("changes-word-0")


def _spell(env: gym.Env, seed: int, follow_person: bool) -> tuple[str, list[str], float, dict]:
    """One episode offering either what the person needs (the expert) or the next letter of the first product."""
    inner = env.unwrapped
    _, info = env.reset(seed=seed)
    product, responses, ret, done = info["product"], [], 0.0, False
    while not done:
        position = len(inner.word)
        letter = inner.needed_letter if follow_person else product[position]
        free = inner.free_blocks(letter) or inner.free_blocks()
        _, reward, terminated, truncated, step_info = env.step(free[0])
        responses.append(step_info["human"]["response"])
        ret += float(reward)
        done = terminated or truncated
    return product, responses, ret, step_info


@pytest.mark.parametrize("k", [1, 2, 4])
def test_the_expert_follows_every_change(k: int) -> None:
    env = gym.make(TASK, human=f"changes-word-{k}")
    changed = Counter()
    for seed in range(30):
        product, _, ret, info = _spell(env, seed, follow_person=True)
        assert ret == 7.0 and info["correct"] and info["is_success"]
        assert info["word"][:k] == product[:k]
        changed[product, info["word"] != product] += 1
    # ROBOTICS's rest can always be swapped for another product's with the 15 blocks; INFOTECH's never
    # (its one I is used); MACHINES's at 1 and 2 parts, not at 4 (its one C is used).
    assert {p for (p, c) in changed if c} == ({"ROBOTICS"} if k == 4 else {"ROBOTICS", "MACHINES"})
    assert not any(c for (p, c) in changed if p == "INFOTECH")


def test_a_policy_of_the_assembly_alone_is_rejected_after_the_change() -> None:
    """Spelling the first product: accepted up to K parts, then rejected (without end, as the assembly stays)."""
    env = gym.make(TASK, human="changes-word-2")
    for seed in range(20):
        product, responses, ret, info = _spell(env, seed, follow_person=False)
        if info["human"]["product"] == product:
            assert ret == 7.0
            continue
        assert responses[0] == "accept" and set(responses[1:]) == {"reject"}
        assert len(responses) == 50 and ret == 1.0 - 49.0  # truncated at the episode's 50 steps


def test_both_policies_meet_the_same_changed_word() -> None:
    """The new word is drawn at reset, so it does not depend on what the robot offers."""
    env = gym.make(TASK, human="changes-word-1")
    for seed in range(20):
        a = _spell(env, seed, follow_person=True)[3]["human"]["product"]
        b = _spell(env, seed, follow_person=False)[3]["human"]["product"]
        assert a == b


def test_the_vector_env_changes_words_by_the_same_rule() -> None:
    """Offering the first product's letters in the vector env: rejected from the 3rd part where ROBOTICS or
    MACHINES changed (always, at 2 parts), never in INFOTECH's episodes."""
    n = 64
    vec = gym.make_vec(TASK, num_envs=n, vectorization_mode="vector_entry_point", human="changes-word-2")
    single = gym.make(TASK).unwrapped
    obs, _ = vec.reset(seed=3)
    first = [single.blocks[int(np.argmax(o[0]))] for o in obs]
    product = {"R": "ROBOTICS", "M": "MACHINES", "I": "INFOTECH"}
    words = [product[f] for f in first]
    rejected_at: list[list[int]] = [[] for _ in range(n)]
    for step in range(3):
        position = np.argmax(obs.sum(axis=2) == 0, axis=1)  # the first empty row: parts assembled
        actions = np.array([single.blocks.index(words[i][position[i]]) for i in range(n)])
        obs, rewards, *_ = vec.step(actions)
        for i in np.flatnonzero(rewards < 0):
            rejected_at[i].append(step)
    for i, word in enumerate(words):
        assert rejected_at[i] == ([] if word == "INFOTECH" else [1, 2]), (i, word, rejected_at[i])


def test_changed_word_only_where_the_free_blocks_spell_it() -> None:
    human = OracleAcceptor(get_profile("changes-word-2"))
    products = ("ROBOTICS", "MACHINES", "INFOTECH")
    assert human.changed_word("ROBOTICS", products, "ABCEFHIMNOSTX", 0.0) == "ROCHINES"
    assert human.changed_word("ROBOTICS", products, "ABCEFHIMNOSTX", 0.99) == "ROFOTECH"
    assert human.changed_word("INFOTECH", products, "ABCEFHMOORSTX", 0.5) is None  # no second I, no second N
    assert human.changed_word("RO", ("RO", "MA"), "ABC", 0.5) is None  # nothing left to change
