"""DQfD: the replay buffer's n-step data and priorities, the losses, pre-training, the episode schedule."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import configure
from stable_baselines3.common.utils import set_random_seed

import hrc_bench  # noqa: F401  (registers the tasks)
from hrc_bench.algos.dqfd import (
    Demonstrations,
    DemoReplayBuffer,
    DQfD,
    SequenceQExtractor,
    StudyEpsilonSchedule,
    flush_denormals,
    large_margin_loss,
    train_episodes,
)

ENV_ID = "HRC/LetterAssembly-v0"
POLICY_KWARGS = {"features_extractor_class": SequenceQExtractor, "net_arch": [64]}


def expert_block(env: gym.Env) -> int:
    """The first free block with the letter the person needs next."""
    u = env.unwrapped
    needed = u._product[len(u._assembly)]
    return next(
        i for i, (b, used) in enumerate(zip(u.blocks, u._used, strict=True)) if b == needed and not used
    )


def expert_demonstrations() -> Demonstrations:
    """One expert episode per product, as in the study's teaching phase."""
    env = gym.make(ENV_ID)
    rows: list[tuple] = []
    for product in env.unwrapped.products:
        obs, _ = env.reset(seed=0, options={"product": product})
        done = False
        while not done:
            action = expert_block(env)
            next_obs, reward, terminated, truncated, _ = env.step(action)
            rows.append((obs, action, reward, next_obs, terminated, truncated))
            obs, done = next_obs, terminated or truncated
    return Demonstrations(*(np.array(column) for column in zip(*rows, strict=True)))


def greedy_return(model: DQfD, product: str) -> float:
    env = gym.make(ENV_ID)
    obs, _ = env.reset(seed=0, options={"product": product})
    total, done = 0.0, False
    while not done:
        action, _ = model.predict(obs, deterministic=True)
        obs, reward, terminated, truncated, _ = env.step(int(action))
        total, done = total + float(reward), terminated or truncated
    return total


def q_values(model: DQfD, observations: np.ndarray) -> np.ndarray:
    with th.no_grad():
        return model.q_net(th.as_tensor(observations)).numpy()


@pytest.fixture(scope="module")
def demos() -> Demonstrations:
    return expert_demonstrations()


@pytest.fixture(scope="module")
def pretrained(demos: Demonstrations) -> DQfD:
    # Twice the default learning rate for half the study's 2000 steps, to keep the test short.
    model = DQfD(
        "MlpPolicy",
        gym.make(ENV_ID),
        policy_kwargs=POLICY_KWARGS,
        demonstrations=demos,
        learning_rate=1e-3,
        seed=0,
    )
    model.pretrain(1000)  # before learn(): pretrain sets up the logger itself
    return model


# -- schedule --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("episode", "eps"),
    [(0, 1.0), (30, 1.0 - 0.5 / 150 * 30), (49, 1.0 - 0.5 / 150 * 49), (50, 0.0), (149, 0.0)],
)
def test_study_epsilon_schedule(episode: int, eps: float) -> None:
    assert StudyEpsilonSchedule(150)(episode) == pytest.approx(eps)


def test_epsilon_schedule_floors_at_eps_min_without_forced_greedy() -> None:
    schedule = StudyEpsilonSchedule(100, zero_at_episode=None)
    assert schedule(50) == pytest.approx(0.75)
    assert schedule(100) == pytest.approx(0.5)
    assert schedule(1000) == pytest.approx(0.5)


# -- replay buffer ---------------------------------------------------------------------------------------


def tiny_buffer(buffer_size: int) -> DemoReplayBuffer:
    """Observations are scalar ids, so where n-step data comes from can be read off."""
    space = spaces.Box(-np.inf, np.inf, (1,), np.float32)
    return DemoReplayBuffer(buffer_size, space, spaces.Discrete(3), device="cpu", n_step=3, gamma=0.5)


def tiny_demos() -> Demonstrations:
    # Episode A: rows 0-1, terminated. Episode B: rows 2-5, truncated. Observation ids 0-5, next = id + 0.5.
    ids = np.arange(6, dtype=np.float32).reshape(-1, 1)
    return Demonstrations(
        observations=ids,
        actions=np.array([0, 1, 2, 0, 1, 2]),
        rewards=np.array([1.0, 2.0, 1.0, 2.0, 4.0, 8.0]),
        next_observations=ids + 0.5,
        terminations=np.array([False, True, False, False, False, False]),
        truncations=np.array([False, False, False, False, False, True]),
    )


def add_agent(
    buffer: DemoReplayBuffer, obs_id: float, reward: float, done: bool, truncated: bool = False
) -> None:
    obs = np.array([[obs_id]], np.float32)
    info = {"TimeLimit.truncated": truncated}
    buffer.add(obs, obs + 0.5, np.array([0]), np.array([reward]), np.array([done]), [info])


def test_nstep_data_by_hand_stops_at_episode_ends_and_the_newest_transition() -> None:
    buffer = tiny_buffer(10)  # 6 demonstration rows, a ring of 4 agent rows
    buffer.add_demonstrations(tiny_demos())
    # Agent episode C (ids 10-12, terminated), then D (ids 20-21, still running): D1 overwrites C0.
    for obs_id, reward, done in [
        (10, -1, False),
        (11, -1, False),
        (12, 1, True),
        (20, 5, False),
        (21, 6, False),
    ]:
        add_agent(buffer, obs_id, reward, done)
    rows = np.array([0, 1, 2, 4, 7, 9, 6])  # A0, A1, B0, B2, C1, D0, D1 (row 6 is D1, the newest)
    s = buffer.gather(rows)
    col = lambda t: t.numpy().ravel()  # noqa: E731
    assert col(s.observations).tolist() == [0, 1, 2, 4, 11, 20, 21]
    # gamma = 0.5, n = 3. A0: 1 + .5*2 (A ends); B0: 1 + .5*2 + .25*4; B2: 4 + .5*8 (truncated);
    # C1: -1 + .5*1 (C ends); D0: 5 + .5*6, wrapping round the ring and stopping at the newest; D1: 6.
    np.testing.assert_allclose(col(s.nstep_returns), [2.0, 2.0, 3.0, 8.0, -0.5, 8.0, 6.0])
    np.testing.assert_allclose(col(s.nstep_discounts), [0.25, 0.5, 0.125, 0.25, 0.25, 0.25, 0.5])
    np.testing.assert_allclose(col(s.nstep_next_observations), [1.5, 1.5, 4.5, 5.5, 12.5, 21.5, 21.5])
    # Terminations end the bootstrap; truncations and the running episode do not.
    assert col(s.nstep_dones).tolist() == [1, 1, 0, 0, 1, 0, 0]
    np.testing.assert_allclose(col(s.rewards), [1, 2, 1, 4, -1, 5, 6])
    np.testing.assert_allclose(col(s.next_observations), col(s.observations) + 0.5)
    assert col(s.dones).tolist() == [0, 1, 0, 0, 0, 0, 0]
    assert col(s.is_demo).tolist() == [1, 1, 1, 1, 0, 0, 0]


def test_demonstrations_survive_overfilling_with_agent_data() -> None:
    buffer = tiny_buffer(10)
    buffer.add_demonstrations(tiny_demos())
    for t in range(100):
        add_agent(buffer, 100 + t, 0.0, done=t % 7 == 6)
    assert buffer.size() == 10 and buffer.n_demos == 6
    s = buffer.gather(np.arange(10))
    assert s.observations.numpy().ravel()[:6].tolist() == [0, 1, 2, 3, 4, 5]
    assert (s.observations.numpy().ravel()[6:] >= 196).all()  # the newest four agent transitions
    set_random_seed(0)  # the buffer draws from the global generator, as SB3 buffers do
    demo_only = buffer.sample(256, demo_only=True)
    assert demo_only.is_demo.numpy().all() and (demo_only.observations.numpy() < 6).all()


def test_adding_demonstrations_after_agent_data_is_refused() -> None:
    buffer = tiny_buffer(10)
    add_agent(buffer, 0, 0.0, done=False)
    with pytest.raises(ValueError, match="before any agent transition"):
        buffer.add_demonstrations(tiny_demos())


def test_prioritized_sampling_favours_large_td_errors_and_demonstrations() -> None:
    buffer = tiny_buffer(40)
    buffer.add_demonstrations(tiny_demos())
    for t in range(20):
        add_agent(buffer, 10 + t, 0.0, done=False)
    agent_rows = np.arange(6, 26)
    td = np.full(20, 0.01)
    td[3] = 100.0  # row 9
    buffer.update_priorities(agent_rows, td)
    buffer.update_priorities(np.arange(6), np.full(6, 0.01))  # same TD error, plus the demonstration bonus
    set_random_seed(0)  # the buffer draws from the global generator, as SB3 buffers do
    s = buffer.sample(20_000)
    counts = np.bincount(s.indices, minlength=26)
    priorities = np.r_[np.full(6, 1.011), np.full(20, 0.011)]
    priorities[9] = 100.001
    expected = priorities**0.4 / (priorities**0.4).sum()
    np.testing.assert_allclose(counts / 20_000, expected, atol=0.01)
    assert counts[9] > 30 * np.delete(counts[6:], 3).mean()
    assert counts[:6].mean() > 3 * np.delete(counts[6:], 3).mean()
    # The most frequent transition gets the smallest importance weight; none exceeds 1.
    weights = s.weights.numpy().ravel()
    assert weights.max() <= 1.0
    assert weights[s.indices == 9].max() < weights[s.indices != 9].min()


# -- losses and pre-training -----------------------------------------------------------------------------


def test_flush_denormals_restores_the_mode() -> None:
    def flushing() -> bool:
        return float(th.tensor(1e-38) / 10) == 0.0

    assert not flushing()
    with flush_denormals():
        assert flushing()
    assert not flushing()


def test_large_margin_loss_by_hand() -> None:
    q = th.tensor([[1.0, 2.0, 0.0], [3.0, 2.0, 0.0], [0.0, 0.5, 0.0]])
    loss = large_margin_loss(q, th.tensor([[0], [0], [1]]), margin=0.8)
    # max(1, 2 + .8, .8) - 1; max(3, 2.8, .8) - 3; max(.8, .5, .8) - .5
    np.testing.assert_allclose(loss.numpy().ravel(), [1.8, 0.0, 0.3], rtol=1e-6)


def margin_gaps(model: DQfD, demos: Demonstrations) -> np.ndarray:
    """Q(s, a_E) - max over the other actions of Q(s, a), per demonstration state."""
    q = q_values(model, demos.observations)
    rows = np.arange(len(q))
    q_expert = q[rows, demos.actions].copy()
    q[rows, demos.actions] = -np.inf
    return q_expert - q.max(axis=1)


def test_pretraining_separates_demonstrated_actions_by_the_margin(
    pretrained: DQfD, demos: Demonstrations
) -> None:
    untrained = DQfD("MlpPolicy", gym.make(ENV_ID), policy_kwargs=POLICY_KWARGS, seed=0)
    assert margin_gaps(untrained, demos).min() < 0.1
    assert margin_gaps(pretrained, demos).min() >= 0.7 * pretrained.margin


def test_pretraining_alone_spells_every_product(pretrained: DQfD) -> None:
    env = gym.make(ENV_ID)
    assert [greedy_return(pretrained, p) for p in env.unwrapped.products] == [7.0, 7.0, 7.0]


def test_margin_loss_ignores_agent_transitions() -> None:
    # No demonstrations: the plain double, n-step DQN of the comparison.
    model = DQfD("MlpPolicy", gym.make(ENV_ID), policy_kwargs=POLICY_KWARGS, seed=0)
    model.learn(64)
    model.set_logger(configure(None, []))
    model.train(gradient_steps=4, batch_size=32)
    logged = model.logger.name_to_value
    assert logged["train/margin_loss"] == 0.0 and logged["train/demo_fraction"] == 0.0
    assert (
        logged["train/td_loss"] > 0.0 and logged["train/nstep_loss"] > 0.0 and logged["train/l2_loss"] > 0.0
    )
    with pytest.raises(ValueError, match="needs demonstrations"):
        model.pretrain(1)


def test_same_seed_same_network(demos: Demonstrations) -> None:
    def pretrained_q(seed: int) -> np.ndarray:
        model = DQfD(
            "MlpPolicy", gym.make(ENV_ID), policy_kwargs=POLICY_KWARGS, demonstrations=demos, seed=seed
        )
        model.pretrain(20)
        return q_values(model, demos.observations)

    np.testing.assert_array_equal(pretrained_q(3), pretrained_q(3))
    assert not np.array_equal(pretrained_q(3), pretrained_q(4))


def test_save_load_round_trip(pretrained: DQfD, demos: Demonstrations, tmp_path: Path) -> None:
    pretrained.save(tmp_path / "dqfd.zip")
    loaded = DQfD.load(tmp_path / "dqfd.zip", env=gym.make(ENV_ID))
    np.testing.assert_array_equal(
        q_values(loaded, demos.observations), q_values(pretrained, demos.observations)
    )
    actions, _ = loaded.predict(demos.observations, deterministic=True)
    np.testing.assert_array_equal(actions, demos.actions)
    assert (loaded.margin, loaded.n_step, loaded.l2_coef) == (pretrained.margin, pretrained.n_step, 1e-5)
    assert loaded.replay_buffer.n_demos == 0  # demonstrations go with save_replay_buffer, not the zip
    pretrained.save_replay_buffer(tmp_path / "buffer.pkl")
    loaded.load_replay_buffer(tmp_path / "buffer.pkl")
    assert loaded.replay_buffer.n_demos == len(demos.actions)


# -- learning --------------------------------------------------------------------------------------------


class RecordExploration(BaseCallback):
    """(episodes completed before this step's action, exploration rate it used), per step."""

    def __init__(self) -> None:
        super().__init__()
        self.seen: list[tuple[int, float]] = []

    def _on_step(self) -> bool:
        self.seen.append((self.model._episode_num, self.model.exploration_rate))
        return True


def test_learn_with_demonstrations_follows_the_episode_schedule(
    demos: Demonstrations, tmp_path: Path
) -> None:
    schedule = StudyEpsilonSchedule(total_episodes=8, zero_at_episode=3)
    model = DQfD(
        "MlpPolicy",
        gym.make(ENV_ID),
        policy_kwargs=POLICY_KWARGS,
        demonstrations=demos,
        episode_epsilon=schedule,
        seed=1,
    )
    model.pretrain(50)
    model.set_logger(configure(str(tmp_path), ["csv"]))
    record = RecordExploration()
    train_episodes(model, 4, callback=record, log_interval=1)
    train_episodes(model, 1)  # continues the episode count
    assert model.completed_episodes == 5
    # Exact stop: every step was stored and counted, none of a sixth episode was taken.
    assert model.replay_buffer.n_agent == model.num_timesteps
    assert model.replay_buffer.n_demos == len(demos.actions)
    assert [episode for episode, _ in record.seen] == sorted(episode for episode, _ in record.seen)
    assert {episode for episode, _ in record.seen} == {0, 1, 2, 3}
    for episode, eps in record.seen:
        assert eps == pytest.approx(schedule(episode))
    assert model.exploration_rate == 0.0
    columns = (tmp_path / "progress.csv").read_text().splitlines()[0].split(",")
    for key in ("train/loss", "train/td_loss", "train/nstep_loss", "train/margin_loss", "train/l2_loss"):
        assert key in columns
