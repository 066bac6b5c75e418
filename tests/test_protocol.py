"""protocol.evaluate: the plan of episodes, records, common random numbers."""

from __future__ import annotations

import json

import gymnasium
import numpy as np
import pytest

import hrc_bench
from hrc_bench.cards import load_card
from hrc_bench.evaluation import protocol
from hrc_bench.evaluation.policies import RandomPolicy
from hrc_bench.evaluation.scoring import REQUIRED_KEYS
from hrc_bench.letter_assembly.expert import ExpertPolicy

REQUIRED = set(REQUIRED_KEYS)  # what scoring and the leaderboard need of every record


def test_plan_covers_seeds_humans_products():
    card = load_card("HRC/LetterAssembly-v0")
    plan = list(protocol.episodes(card))
    n = len(card.eval_seeds) * len(card.test_humans) * 3 * card.episodes_per_product
    assert len(plan) == n
    assert len({(e.eval_seed, e.episode) for e in plan}) == n
    assert len({e.reset_seed for e in plan}) == n


def test_expert_records():
    card = load_card("HRC/LetterAssembly-v0")
    records = protocol.evaluate(ExpertPolicy(), card, policy_id="expert")
    assert all(set(r) >= REQUIRED for r in records)
    json.dumps(records, allow_nan=False)
    by_human = {h: [r for r in records if r["human"] == h] for h in card.test_humans}
    assert all(r["return"] == 7 and r["success"] for r in by_human["impatient-2"])
    # a person who errs 10% of the time rejects some right parts
    assert 0 < np.mean([r["rejections"] for r in by_human["mistake-0.1"]]) < 2


def test_evaluation_is_reproducible_and_uses_common_random_numbers():
    card = load_card("HRC/LetterAssembly-v0")
    env_space = __import__("gymnasium").make(card.id).action_space
    r1 = protocol.evaluate(RandomPolicy(env_space), card, policy_id="random")
    r2 = protocol.evaluate(RandomPolicy(env_space), card, policy_id="random")
    assert r1 == r2
    # the person's mistakes depend on the seed only, not on the policy: the expert meets the same
    # mistakes in the same episodes whichever policy ran before
    e1 = protocol.evaluate(ExpertPolicy(), card, policy_id="expert", humans=("mistake-0.1",))
    e2 = protocol.evaluate(ExpertPolicy(), card, policy_id="expert", humans=("mistake-0.1",))
    assert [r["return"] for r in e1] == [r["return"] for r in e2]


def test_variant_evaluates_its_own_products():
    card = load_card("HRC/LetterAssemblyAmbiguous-v0")
    records = protocol.evaluate(
        ExpertPolicy(), card, policy_id="expert", env_id="HRC/LetterAssemblyAmbiguous-v0"
    )
    assert {r["product"] for r in records} == {"PAINTERS", "PAINTING", "PARTINGS"}
    assert all(r["task"] == "HRC/LetterAssemblyAmbiguous-v0" for r in records)


def test_results_file_metadata():
    res = protocol.results_file([], method="m", task="HRC/LetterAssembly-v0", budget="smoke", train_seeds=[0])
    assert res["schema"] == "hrc-bench/results/1"  # the format's name: a literal, as users write it
    assert {"method", "packages", "commit", "command", "hardware", "wall_time_s", "created"} <= set(
        res["meta"]
    )
    assert res["meta"]["packages"]["hrc-bench"] == hrc_bench.__version__
    assert res["meta"]["hardware"] == protocol.hardware()


@pytest.mark.parametrize(
    ("flags", "level"),
    [("fpu avx avx2 avx512f avx512bw", "AVX-512"), ("fpu avx avx2 fma", "AVX2"), ("fpu avx", "AVX")],
)
def test_hardware_names_the_cpu_and_its_vector_level(flags, level):
    """The vector level decides training's floating point: a file says which it was made with."""
    cpuinfo = f"processor\t: 0\nmodel name\t: Some CPU 9000\nflags\t\t: {flags}\n\nprocessor\t: 1\nmodel name\t: other\n"
    described = protocol.hardware(cpuinfo).split(", ")
    assert described[1:] == [f"{protocol._cpus()} CPUs", "Some CPU 9000", level]


def test_hardware_without_cpuinfo_names_the_machine_and_its_cpus():
    assert protocol.hardware("").split(", ")[1:] == [f"{protocol._cpus()} CPUs"]


class _UnevenEnv(gymnasium.Env):
    """Episodes of 2 to 9 steps, drawn from the reset seed; the reward depends on the action."""

    observation_space = gymnasium.spaces.Box(0.0, 1.0, (2,), np.float32)
    action_space = gymnasium.spaces.Discrete(3)
    products = ("A", "B", "C")

    def __init__(self, human: str = "x") -> None:
        self.human = human

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t, self.limit = 0, int(self.np_random.integers(2, 10))
        return self._obs(), {}

    def _obs(self):
        return self.np_random.random(2).astype(np.float32)

    def step(self, action):
        self.t += 1
        done = self.t >= self.limit
        return self._obs(), float(action) * 0.5, done, False, {"is_success": done and action == 2}


gymnasium.register("Test/Uneven-v0", entry_point=_UnevenEnv)


class _ObsHashPolicy:
    """A deterministic policy of the observation alone, one by one or on a batch."""

    def __init__(self, n: int, batched: bool) -> None:
        self.n, self.batched, self.batches = n, batched, []

    def __call__(self, obs):
        return int(np.asarray(obs, dtype=np.float64).sum() * 7.3) % self.n

    def act_batch(self, observations):
        self.batches.append(len(observations))
        return [self(o) for o in observations]


def test_a_batched_policy_gives_the_records_of_one_by_one():
    card = load_card("HRC/LetterAssembly-v0")
    plan = dict(card=card, policy_id="hash", env_id="Test/Uneven-v0")
    one_by_one = protocol.evaluate(_ObsHashPolicy(3, batched=False), **plan)
    batched = _ObsHashPolicy(3, batched=True)
    side_by_side = protocol.evaluate(batched, **plan)
    assert side_by_side == one_by_one
    lengths = [r["length"] for r in one_by_one]
    assert len(set(lengths)) > 3 and len({r["return"] for r in one_by_one}) > 3
    # every episode was in the first batch, and each later batch holds the episodes still running
    assert batched.batches == [sum(1 for x in lengths if x > t) for t in range(max(lengths))]


def test_results_name_the_commit_and_say_when_the_tree_differs_from_it(tmp_path):
    import subprocess

    def git(*args):
        subprocess.run(["git", *args], cwd=tmp_path, check=True, capture_output=True)

    assert protocol.git_commit(tmp_path) is None  # not a checkout
    git("init", "-q")
    (tmp_path / "a.py").write_text("x = 1\n")
    git("add", "a.py")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "a")
    head = subprocess.run(
        ["git", "rev-parse", "HEAD"], cwd=tmp_path, capture_output=True, text=True, check=True
    ).stdout.strip()
    assert protocol.git_commit(tmp_path) == head
    (tmp_path / "untracked.txt").write_text("runs and logs do not count\n")
    assert protocol.git_commit(tmp_path) == head
    (tmp_path / "leaderboards").mkdir()
    (tmp_path / "leaderboards" / "r.json").write_text("{}\n")
    git("add", "leaderboards/r.json")
    assert protocol.git_commit(tmp_path) == head  # a published results file does not count
    (tmp_path / "a.py").write_text("x = 2\n")
    assert protocol.git_commit(tmp_path) == f"{head}-dirty"


@pytest.mark.parametrize("algo", ["dqn", "sac", "td3", "tqc"])
def test_the_sb3_adapter_acts_as_predict_to_the_bit_and_leaves_the_policy_in_eval_mode(algo):
    """``sb3_policy``'s action is ``model.predict(obs, deterministic=True)``'s, for a single and a batch
    of observations, Box and Discrete actions, flat and dict (goal) observations, and after training."""
    from sb3_contrib import TQC
    from stable_baselines3 import DQN, SAC, TD3

    env = {
        "dqn": lambda: gymnasium.make("CartPole-v1"),
        "sac": lambda: gymnasium.make("Pendulum-v1"),
        "td3": lambda: gymnasium.make("Pendulum-v1"),
        "tqc": lambda: gymnasium.make("HRC/TeleopAssist-v0", control="agent"),
    }[algo]()
    cls = {"dqn": DQN, "sac": SAC, "td3": TD3, "tqc": TQC}[algo]
    policy = "MultiInputPolicy" if algo == "tqc" else "MlpPolicy"
    model = cls(policy, env, policy_kwargs={"net_arch": [16, 16]}, seed=3, device="cpu")
    act = protocol.sb3_policy(model)
    space = env.observation_space
    space.seed(5)
    for _ in range(20):
        model.policy.set_training_mode(True)  # as a learn() in between leaves it
        obs = space.sample()
        ours = act(obs)
        assert not model.policy.training
        theirs, _ = model.predict(obs, deterministic=True)
        assert isinstance(ours, np.ndarray) and ours.dtype == theirs.dtype and ours.shape == theirs.shape
        assert np.array_equal(ours, theirs)
    batch = [space.sample() for _ in range(4)]
    stacked = {k: np.stack([b[k] for b in batch]) for k in batch[0]} if algo == "tqc" else np.stack(batch)
    assert np.array_equal(act(stacked), model.predict(stacked, deterministic=True)[0])


def test_the_cards_fixed_reset_options_reach_every_evaluation_episode_and_its_replay():
    """CobotPickPlace's ``reset_options`` (the held-out ranges): evaluation resets with them, and
    ``verify``'s replay does the same from the card alone (records do not carry them)."""
    import dataclasses

    from hrc_bench.results.verify import replay

    card = load_card("HRC/CobotPickPlace-v0")
    assert card.reset_options == {"ranges": "held_out"}
    card = dataclasses.replace(card, eval_seeds=(1000,), episodes_per_product=1, test_humans=("careful",))
    env = gymnasium.make(card.id, human="careful")
    expert = hrc_bench.evaluation.policies.builtin_policy("expert", env)
    records = protocol.evaluate(expert, card, policy_id="builtin:expert", humans=("careful",))
    assert [r["phase"] for r in records] == ["pick", "place", "pick_and_place"] and "ranges" not in records[0]
    for r in records:  # the expert's actions replayed in the held-out ranges give the recorded episode
        ret, length, _, over = replay(env, r, card)
        assert over and length == r["length"] and ret == pytest.approx(r["return"], abs=1e-9)
    study = dataclasses.replace(card, reset_options={})  # the same actions in the study's ranges
    for r in records:
        ret, length, _, _ = replay(env, r, study)
        assert (ret, length) != (pytest.approx(r["return"], abs=1e-9), r["length"])
