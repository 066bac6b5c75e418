"""CQL-SAC, offline training and behaviour cloning: the penalty, the target, the buffer, learning, resuming.

The algorithms are tested on a 1-D point-reaching task written here (``PointReach``) and on
Pendulum-v1, not on HRC/CobotPickPlace-v0: what is asserted is the algorithms' behaviour.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3 import SAC
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.logger import Logger

from hrc_bench.algos.cql_sac import CQLSAC, CQLActions, cql_penalty, make_cql_sac
from hrc_bench.algos.offline import (
    BehaviourCloning,
    Demonstrations,
    ObservationNormalizer,
    fill_replay_buffer,
    fine_tune,
    load_offline_data,
    observation_statistics,
    train_offline,
    transitions_from_episodes,
    transitions_from_minari,
)
from hrc_bench.training.hyperparams import load_hyperparams

th.set_num_threads(1)
SMALL = {"net_arch": [64, 64]}  # small networks keep the learning tests to seconds on one core
EVAL_SEEDS = range(1000, 1030)


class PointReach(gym.Env):
    """A point on a line reaches a goal: observation ``(x, goal)`` in [-1, 1]^2, action a step in [-0.5, 0.5].

    Reward ``-|x' - goal|`` per step; terminates within 0.05 of the goal. The action bounds are not
    [-1, 1] on purpose, so the buffer's action scaling is exercised.
    """

    def __init__(self) -> None:
        self.observation_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.action_space = spaces.Box(-0.5, 0.5, (1,), np.float32)
        self.x = self.goal = 0.0

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.x, self.goal = (float(v) for v in self.np_random.uniform(-1.0, 1.0, 2))
        return self._obs(), {}

    def _obs(self) -> np.ndarray:
        return np.array([self.x, self.goal], np.float32)

    def step(self, action):
        self.x = float(np.clip(self.x + float(np.clip(action, -0.5, 0.5)[0]), -1.0, 1.0))
        distance = abs(self.x - self.goal)
        return self._obs(), -distance, distance < 0.05, False, {}


class Episode:
    """An episode as Minari gives it: T + 1 observations, T of the rest."""

    def __init__(self, observations, actions, rewards, terminations, truncations) -> None:
        self.observations, self.actions, self.rewards = observations, actions, rewards
        self.terminations, self.truncations = terminations, truncations


def make_env() -> gym.Env:
    return gym.wrappers.TimeLimit(PointReach(), max_episode_steps=20)


def expert(obs: np.ndarray) -> np.ndarray:
    return np.clip([obs[1] - obs[0]], -0.5, 0.5).astype(np.float32)


def rollout(
    env: gym.Env, policy, seed: int, noise: float = 0.0, rng: np.random.Generator | None = None
) -> Episode:
    obs, _ = env.reset(seed=seed)
    rows: dict[str, list] = {
        "observations": [obs],
        "actions": [],
        "rewards": [],
        "terminations": [],
        "truncations": [],
    }
    done = False
    while not done:
        action = policy(obs)
        if noise:
            assert rng is not None
            action = np.clip(action + rng.normal(0.0, noise, 1), -0.5, 0.5).astype(np.float32)
        obs, reward, terminated, truncated, _ = env.step(action)
        for key, value in zip(rows, (obs, action, reward, terminated, truncated), strict=True):
            rows[key].append(value)
        done = terminated or truncated
    return Episode(*(np.array(v) for v in rows.values()))


def mean_return(env: gym.Env, policy) -> float:
    return float(np.mean([rollout(env, policy, s).rewards.sum() for s in EVAL_SEEDS]))


def dataset(episodes: int, noise: float, seed: int = 0) -> list[Episode]:
    env, rng = make_env(), np.random.default_rng(seed)
    return [rollout(env, expert, i, noise, rng) for i in range(episodes)]


def model_on(env: gym.Env, **kwargs) -> CQLSAC:
    settings = {"seed": 0, "device": "cpu", "policy_kwargs": SMALL, **kwargs}
    return CQLSAC("MlpPolicy", env, **settings)


def recorded(model: CQLSAC) -> dict[str, float]:
    """What train() recorded, captured before the logger dumps it."""
    return dict(model.logger.name_to_value)


def set_logger(model: CQLSAC) -> None:
    model.set_logger(Logger(folder=None, output_formats=[]))


# ---- the networks, the settings, the learning rates --------------------------------------------


def test_defaults_are_the_study_settings():
    model = CQLSAC("MlpPolicy", "Pendulum-v1", seed=0, device="cpu", buffer_size=10)
    hidden = [m.out_features for m in model.actor.latent_pi if isinstance(m, th.nn.Linear)]
    assert hidden == [256, 256, 256]
    assert len(model.critic.q_networks) == 2
    for q_net in model.critic.q_networks:
        assert [m.out_features for m in q_net if isinstance(m, th.nn.Linear)] == [256, 256, 256, 1]
    assert (model.cql_alpha, model.cql_temperature, model.cql_n_actions) == (1.0, 1.0, 10)
    assert (model.gamma, model.tau, model.batch_size) == (0.99, 0.005, 32)
    assert model.ent_coef_optimizer is not None  # automatic entropy tuning
    assert math.isclose(float(th.exp(model.log_ent_coef.detach())), 0.2, rel_tol=1e-6)
    assert model.backup_entropy


def lrs(model: CQLSAC) -> tuple[float, float, float]:
    assert model.ent_coef_optimizer is not None
    return tuple(  # type: ignore[return-value]
        opt.param_groups[0]["lr"]
        for opt in (model.actor.optimizer, model.critic.optimizer, model.ent_coef_optimizer)
    )


def test_each_optimiser_has_its_own_learning_rate(tmp_path: Path):
    env = make_env()
    model = model_on(env)
    assert lrs(model) == (1e-4, 3e-4, 1e-4)
    load_offline_data(model, transitions_from_episodes(dataset(3, 0.1)))
    train_offline(model, 3)
    assert lrs(model) == (1e-4, 3e-4, 1e-4)  # train() sets each from its own schedule, not one for all
    model.save(tmp_path / "model.zip")
    assert lrs(CQLSAC.load(tmp_path / "model.zip", env=env, device="cpu")) == (1e-4, 3e-4, 1e-4)

    scheduled = model_on(env, policy_lr=lambda p: 1e-3 * p, critic_lr=2e-3, ent_coef_lr=lambda p: 5e-4)
    load_offline_data(scheduled, transitions_from_episodes(dataset(3, 0.1)))
    train_offline(
        scheduled, 2, epoch_length=1, total_gradient_steps=4
    )  # the 2nd epoch starts at progress 3/4
    assert lrs(scheduled) == pytest.approx((0.75e-3, 2e-3, 5e-4))


def test_hyperparameter_file_builds_the_study_model():
    hp = load_hyperparams("cql_sac", "HRC/CobotPickPlace-v0")
    model = make_cql_sac(hp, gym.make("Pendulum-v1"), seed=0, device="cpu", buffer_size=10)
    assert lrs(model) == (1e-4, 3e-4, 1e-4)
    assert (model.cql_alpha, model.cql_temperature, model.cql_n_actions, model.batch_size) == (
        1.0,
        1.0,
        10,
        32,
    )
    assert model.policy_kwargs["net_arch"] == [256, 256, 256]
    sac = make_cql_sac(hp, gym.make("Pendulum-v1"), seed=0, cql=False, device="cpu", buffer_size=10)
    assert sac.cql_alpha == 0.0
    assert set(hp["bc"]) >= {"loss", "gradient_steps", "learning_rate", "batch_size"}


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="cql_n_actions >= 1"):
        CQLSAC("MlpPolicy", "Pendulum-v1", cql_n_actions=0, buffer_size=10)


# ---- the penalty and the target, against direct computations ---------------------------------


def numpy_q(q_net: th.nn.Sequential, obs: np.ndarray, action: np.ndarray) -> float:
    """Q(s, a) of one critic by hand: the MLP's affine maps and ReLUs in float64."""
    x = np.concatenate([obs, action]).astype(np.float64)
    linears = [m for m in q_net if isinstance(m, th.nn.Linear)]
    for i, layer in enumerate(linears):
        x = layer.weight.detach().double().numpy() @ x + layer.bias.detach().double().numpy()
        if i < len(linears) - 1:
            x = np.maximum(x, 0.0)
    return float(x[0])


def hand_penalty(
    model: CQLSAC, obs: np.ndarray, data_actions: np.ndarray, sampled: CQLActions, critic: int
) -> float:
    """CQL(H) version 3 for one critic, term by term: T log sum exp((Q - log density) / T), minus Q(s, a_data)."""
    q_net, n, temp = model.critic.q_networks[critic], model.cql_n_actions, model.cql_temperature
    action_dim = data_actions.shape[1]
    lse, data = [], []
    for b in range(len(obs)):
        terms = []
        for j in range(n):
            row = b * n + j
            terms.append(numpy_q(q_net, obs[b], sampled.random[row].numpy()) - action_dim * math.log(0.5))
            terms.append(
                numpy_q(q_net, obs[b], sampled.next_policy[row].numpy())
                - float(sampled.next_policy_log_prob[b, j])
            )
            terms.append(
                numpy_q(q_net, obs[b], sampled.policy[row].numpy()) - float(sampled.policy_log_prob[b, j])
            )
        lse.append(temp * math.log(sum(math.exp(t / temp) for t in terms)))
        data.append(numpy_q(q_net, obs[b], data_actions[b]))
    return float(np.mean(lse) - np.mean(data))


def fixed_weights(model: CQLSAC, seed: int = 0) -> None:
    rng = np.random.default_rng(seed)
    with th.no_grad():
        for p in model.critic.parameters():
            p.copy_(th.as_tensor(rng.normal(0.0, 0.5, p.shape), dtype=p.dtype))


def test_cql_penalty_matches_a_hand_computation():
    env = gym.make("Pendulum-v1")
    model = CQLSAC(
        "MlpPolicy", env, seed=0, device="cpu", buffer_size=10, cql_n_actions=3, cql_temperature=0.5,
        policy_kwargs={"net_arch": [8, 8]},
    )  # fmt: skip
    fixed_weights(model)
    rng = np.random.default_rng(1)
    obs = rng.uniform(-1, 1, (4, 3)).astype(np.float32)
    next_obs = rng.uniform(-1, 1, (4, 3)).astype(np.float32)
    actions = rng.uniform(-1, 1, (4, 1)).astype(np.float32)
    sampled = model.sample_cql_actions(th.as_tensor(obs), th.as_tensor(next_obs))
    assert sampled.random.shape == (12, 1) and sampled.policy_log_prob.shape == (4, 3)
    assert float(sampled.random.abs().max()) <= 1.0

    q_data, penalties = model.critic_values(th.as_tensor(obs), th.as_tensor(actions), sampled)
    for i in range(2):
        assert penalties[i].item() == pytest.approx(hand_penalty(model, obs, actions, sampled, i), rel=1e-5)
        assert q_data[i][:, 0].tolist() == pytest.approx(
            [numpy_q(model.critic.q_networks[i], o, a) for o, a in zip(obs, actions, strict=True)], rel=1e-5
        )
    # The policy samples are drawn at s and at s': at different states, different actions.
    assert not th.allclose(sampled.policy, sampled.next_policy)


def test_cql_penalty_is_the_log_sum_exp_gap():
    # Q equal to the log densities everywhere: each importance term is 0, so the penalty is
    # T log(3N) - mean Q(s, a_data).
    n, temp = 4, 2.0
    log_prob = th.full((2, n), -0.3)
    sampled = CQLActions(th.zeros(2 * n, 3), th.zeros(2 * n, 3), log_prob, th.zeros(2 * n, 3), log_prob)
    q_random = th.full((2, n), 3 * math.log(0.5))
    q_data = th.tensor([[1.0], [2.0]])
    value = cql_penalty(q_data, q_random, log_prob.clone(), log_prob.clone(), sampled, temp)
    assert float(value) == pytest.approx(temp * math.log(3 * n) - 1.5)


def test_train_records_the_penalty_of_its_batch(monkeypatch):
    env = make_env()
    # Raw observations: the hand computation reads them as the critics would without normalisation.
    model = model_on(env, cql_alpha=2.0, cql_n_actions=2, batch_size=3, normalize_observations=False)
    ep = Episode(
        np.array([[0.1, 0.5], [0.3, 0.5]], np.float32), np.array([[0.2]]), np.array([-0.2]), [False], [True]
    )
    load_offline_data(model, transitions_from_episodes([ep]))  # one transition: every batch row is it
    rng = np.random.default_rng(2)
    sampled = CQLActions(
        th.as_tensor(rng.uniform(-1, 1, (6, 1)), dtype=th.float32),
        th.as_tensor(rng.uniform(-1, 1, (6, 1)), dtype=th.float32),
        th.as_tensor(rng.normal(size=(3, 2)), dtype=th.float32),
        th.as_tensor(rng.uniform(-1, 1, (6, 1)), dtype=th.float32),
        th.as_tensor(rng.normal(size=(3, 2)), dtype=th.float32),
    )
    monkeypatch.setattr(model, "sample_cql_actions", lambda obs, next_obs: sampled)
    obs, stored_action = (
        np.repeat(ep.observations[:1], 3, axis=0),
        np.full((3, 1), 0.4),
    )  # 0.2 scaled by 1/0.5
    expected = [hand_penalty(model, obs, stored_action, sampled, i) for i in range(2)]
    set_logger(model)
    model.train(gradient_steps=1, batch_size=3)
    logged = recorded(model)
    assert logged["train/cql_penalty"] == pytest.approx(np.mean(expected), rel=1e-5)
    assert logged["train/critic_loss"] - logged["train/td_loss"] == pytest.approx(
        2.0 * sum(expected), rel=1e-4
    )


def test_without_cql_nothing_is_sampled_and_the_loss_is_sac_td(monkeypatch):
    model = model_on(make_env(), cql_alpha=0.0)
    load_offline_data(model, transitions_from_episodes(dataset(2, 0.1)))

    def refuse(*args):
        raise AssertionError("cql_alpha=0 must not sample CQL actions")

    monkeypatch.setattr(model, "sample_cql_actions", refuse)
    set_logger(model)
    model.train(gradient_steps=2, batch_size=8)
    logged = recorded(model)
    assert "train/cql_penalty" not in logged
    assert logged["train/critic_loss"] == logged["train/td_loss"]


def test_backup_entropy_false_leaves_the_entropy_out_of_the_target():
    env = gym.make("Pendulum-v1")
    model = CQLSAC("MlpPolicy", env, seed=0, device="cpu", buffer_size=10, policy_kwargs={"net_arch": [16]})
    rng = np.random.default_rng(3)
    rewards = th.as_tensor(rng.normal(size=(5, 1)), dtype=th.float32)
    next_obs = th.as_tensor(rng.uniform(-1, 1, (5, 3)), dtype=th.float32)
    dones = th.tensor([[0.0], [1.0], [0.0], [0.0], [1.0]])
    ent_coef = th.tensor(0.7)

    def target(backup_entropy: bool) -> th.Tensor:
        model.backup_entropy = backup_entropy
        th.manual_seed(5)
        return model.td_target(rewards, next_obs, dones, ent_coef)

    th.manual_seed(5)  # the same a' ~ pi(.|s') as td_target draws
    with th.no_grad():
        next_actions, log_prob = model.actor.action_log_prob(next_obs)
        q1, q2 = model.critic_target(next_obs, next_actions)
    min_q = th.minimum(q1, q2)
    bootstrap = (1 - dones) * 0.99
    assert th.allclose(target(False), rewards + bootstrap * min_q)
    assert th.allclose(target(True), rewards + bootstrap * (min_q - 0.7 * log_prob.reshape(-1, 1)))
    assert th.equal(target(False)[dones[:, 0] == 1], rewards[dones[:, 0] == 1])  # terminals: reward only


def test_reward_scale_and_bias_transform_the_reward_in_the_target_only():
    env = gym.make("Pendulum-v1")
    model = CQLSAC("MlpPolicy", env, seed=0, device="cpu", buffer_size=10, policy_kwargs={"net_arch": [16]})
    rewards = th.tensor([[0.5], [-1.0], [2.0]])
    next_obs = th.as_tensor(np.random.default_rng(4).uniform(-1, 1, (3, 3)), dtype=th.float32)
    dones = th.tensor([[0.0], [1.0], [1.0]])

    def target(scale: float, bias: float) -> th.Tensor:
        model.reward_scale, model.reward_bias = scale, bias
        th.manual_seed(5)
        return model.td_target(rewards, next_obs, dones, th.tensor(0.1))

    plain = target(1.0, 0.0)
    assert th.allclose(target(10.0, -1.0) - plain, 9.0 * rewards - 1.0)  # the bootstrap is the same
    assert th.equal(target(10.0, -1.0)[1:], 10.0 * rewards[1:] - 1.0)  # terminals: r' alone
    assert th.equal(rewards, th.tensor([[0.5], [-1.0], [2.0]]))  # the batch itself is untouched
    made = CQLSAC("MlpPolicy", env, reward_scale=10.0, reward_bias=-1.0, buffer_size=10, device="cpu")
    assert (made.reward_scale, made.reward_bias) == (10.0, -1.0)


@pytest.mark.parametrize("ent_coef", [0.0, 0.5])
def test_backup_entropy_reaches_train(ent_coef: float):
    data = transitions_from_episodes(dataset(3, 0.1))
    critics = []
    for backup_entropy in (True, False):
        model = model_on(make_env(), ent_coef=ent_coef, backup_entropy=backup_entropy)
        load_offline_data(model, data)
        train_offline(model, 2)
        critics.append(th.cat([p.flatten() for p in model.critic.parameters()]))
    # with no entropy bonus the flag changes nothing; with one, it changes the critics' update
    assert th.equal(*critics) == (ent_coef == 0.0)


# ---- filling the replay buffer ------------------------------------------------------------------


def numbered_episodes() -> list[Episode]:
    """Three episodes whose observations number (episode, step): 10 k + t."""
    eps = []
    for k, (length, end) in enumerate([(3, "terminated"), (2, "truncated"), (2, "unfinished")]):
        obs = np.array([[10.0 * k + t, 0.0] for t in range(length + 1)], np.float32)
        terminations = [end == "terminated" and t == length - 1 for t in range(length)]
        truncations = [end == "truncated" and t == length - 1 for t in range(length)]
        eps.append(
            Episode(
                obs, np.full((length, 1), 0.25), np.arange(length, dtype=float), terminations, truncations
            )
        )
    return eps


def test_buffer_filling_respects_episode_boundaries():
    buffer = ReplayBuffer(20, spaces.Box(-50, 50, (2,)), PointReach().action_space, device="cpu")
    n = fill_replay_buffer(buffer, transitions_from_episodes(numbered_episodes()))
    assert n == buffer.size() == 7
    obs, next_obs = buffer.observations[:n, 0, 0], buffer.next_observations[:n, 0, 0]
    assert (next_obs - obs).tolist() == [1.0] * 7  # no transition from one episode's end to the next's start
    assert obs.tolist() == [0, 1, 2, 10, 11, 20, 21]
    samples = buffer._get_samples(np.arange(n))
    # terminated: no bootstrap; truncated, or recorded unfinished: bootstrap
    assert samples.dones[:, 0].tolist() == [0, 0, 1, 0, 0, 0, 0]
    assert buffer.dones[:n, 0].tolist() == [0, 0, 1, 0, 1, 0, 1]  # ...but each episode's end is marked
    assert samples.actions[:, 0].tolist() == [0.5] * 7  # 0.25 in [-0.5, 0.5] is 0.5 in SB3's [-1, 1]
    assert samples.rewards[:, 0].tolist() == [0, 1, 2, 0, 1, 0, 1]


def test_buffer_without_timeout_handling_stores_only_terminals_as_done():
    buffer = ReplayBuffer(
        20,
        spaces.Box(-50, 50, (2,)),
        PointReach().action_space,
        device="cpu",
        handle_timeout_termination=False,
    )
    fill_replay_buffer(buffer, transitions_from_episodes(numbered_episodes()))
    assert buffer._get_samples(np.arange(7)).dones[:, 0].tolist() == [0, 0, 1, 0, 0, 0, 0]


def test_from_arrays_and_errors():
    model = model_on(make_env(), buffer_size=5)
    t = transitions_from_episodes(numbered_episodes()[:1])
    obs = np.clip(t.observations, -1, 1)
    arrays = {**t._asdict(), "observations": obs, "next_observations": obs}
    assert load_offline_data(model, arrays, extra_capacity=4) == 3
    assert model.replay_buffer.buffer_size == 7 and model.replay_buffer.pos == 3
    with pytest.raises(ValueError, match="empty"):
        transitions_from_episodes([])
    with pytest.raises(ValueError, match="T \\+ 1 observations"):
        transitions_from_episodes([Episode(np.zeros((2, 2)), np.zeros((2, 1)), [0, 0], [0, 0], [0, 0])])
    with pytest.raises(ValueError, match="lack"):
        load_offline_data(model, {"observations": obs})
    small = ReplayBuffer(2, model.observation_space, model.action_space, device="cpu")
    with pytest.raises(ValueError, match="raise buffer_size"):
        fill_replay_buffer(small, arrays)
    pendulum = ReplayBuffer(10, gym.make("Pendulum-v1").observation_space, model.action_space, device="cpu")
    with pytest.raises(ValueError, match="use data built for this env"):
        fill_replay_buffer(pendulum, arrays)
    with pytest.raises(ValueError, match="buffer is empty"):
        train_offline(model_on(make_env(), buffer_size=5), 1)


# ---- Minari -----------------------------------------------------------------------------------


def minari_dataset(episodes: list[Episode], name: str = "test/point-reach/expert-v0"):
    import minari
    from minari.data_collector import EpisodeBuffer

    env = make_env()
    buffers = [
        EpisodeBuffer(
            id=i,
            observations=ep.observations,
            actions=ep.actions,
            rewards=list(ep.rewards),
            terminations=list(ep.terminations),
            truncations=list(ep.truncations),
        )
        for i, ep in enumerate(episodes)
    ]
    with warnings.catch_warnings():
        # PointReach is not registered, so Minari stores no env spec and says so
        warnings.filterwarnings(
            "ignore", message=r"(`eval_env` is set to None|env_spec is None)", category=UserWarning
        )
        return minari.create_dataset_from_buffers(
            dataset_id=name,
            buffer=buffers,
            observation_space=env.observation_space,
            action_space=env.action_space,
            algorithm_name="scripted expert",
            author="hrc-bench tests",
            author_email="tests@example.org",
            code_permalink="tests/test_cql_sac.py",
            description="point reaching by a noisy expert",
        )


def test_minari_round_trip(tmp_path: Path):
    import minari

    episodes = dataset(4, 0.2)
    minari_dataset(episodes)
    loaded = minari.load_dataset("test/point-reach/expert-v0")
    assert Path(loaded.storage.data_path).is_relative_to(tmp_path)  # the test's own datasets folder
    model = model_on(make_env())
    n = load_offline_data(model, loaded)
    direct = transitions_from_episodes(episodes)
    assert n == len(direct.observations) == loaded.total_steps
    buffer = model.replay_buffer
    np.testing.assert_allclose(buffer.observations[:n, 0], direct.observations)
    np.testing.assert_allclose(buffer.next_observations[:n, 0], direct.next_observations)
    np.testing.assert_allclose(buffer.actions[:n, 0], 2 * direct.actions, rtol=1e-6)
    np.testing.assert_allclose(buffer.rewards[:n, 0], direct.rewards, rtol=1e-6)
    assert load_offline_data(model_on(make_env()), loaded, limit=2) == sum(
        len(e.actions) for e in episodes[:2]
    )

    with pytest.raises(ValueError, match=r"observation space .* does not match the env's"):
        transitions_from_minari(loaded, gym.make("Pendulum-v1"))
    empty = type("Empty", (), {"total_episodes": 0, "total_steps": 0, "id": "test/empty-v0"})()
    with pytest.raises(ValueError, match="dataset test/empty-v0 is empty"):
        transitions_from_minari(empty, model)


def test_minari_dataset_of_another_env_is_refused():
    import minari
    from minari.data_collector import EpisodeBuffer

    env = gym.make("Pendulum-v1")
    obs, _ = env.reset(seed=0)
    observations, actions = [obs], []
    for _ in range(5):
        actions.append(env.action_space.sample())
        observations.append(env.step(actions[-1])[0])
    episode = EpisodeBuffer(
        id=0, observations=np.array(observations), actions=np.array(actions), rewards=[0.0] * 5,
        terminations=[False] * 5, truncations=[False] * 4 + [True],
    )  # fmt: skip
    minari.create_dataset_from_buffers(
        "test/pendulum/random-v0", [episode], env=env, eval_env=env, algorithm_name="random", author="hrc-bench tests",
        author_email="tests@example.org", code_permalink="tests/test_cql_sac.py", description="random steps",
    )  # fmt: skip
    loaded = minari.load_dataset("test/pendulum/random-v0")
    assert load_offline_data(model_on(env, buffer_size=10), loaded) == 5
    # The same spaces, but another registered env (as another version of a task would be): refused.
    gym.register(
        "hrc-test/PendulumCopy-v0", entry_point="gymnasium.envs.classic_control.pendulum:PendulumEnv"
    )
    try:
        with pytest.raises(ValueError, match="built for Pendulum-v1, not hrc-test/PendulumCopy-v0"):
            load_offline_data(model_on(gym.make("hrc-test/PendulumCopy-v0"), buffer_size=10), loaded)
    finally:
        gym.registry.pop("hrc-test/PendulumCopy-v0")


# ---- what the algorithms learn ----------------------------------------------------------------


def q_gap(model: CQLSAC, obs: np.ndarray, data_actions: np.ndarray) -> float:
    """Mean Q of the dataset actions minus mean Q of uniform random actions, at the same states."""
    with th.no_grad():
        o = th.as_tensor(obs)
        q_data = th.cat(model.critic(o, th.as_tensor(data_actions)), dim=1).mean()
        uniform = th.as_tensor(np.random.default_rng(9).uniform(-1, 1, data_actions.shape), dtype=th.float32)
        q_ood = th.cat(model.critic(o, uniform), dim=1).mean()
    return float(q_data - q_ood)


def test_penalty_lowers_q_of_out_of_distribution_actions():
    # Random states, actions concentrated in [0.2, 0.25] (0.4 to 0.5 in SB3's scale), random rewards.
    rng = np.random.default_rng(0)
    n = 400
    obs = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
    data = Demonstrations(
        observations=obs,
        actions=rng.uniform(0.2, 0.25, (n, 1)),
        rewards=rng.uniform(-1, 0, n),
        next_observations=rng.uniform(-1, 1, (n, 2)).astype(np.float32),
        terminations=rng.random(n) < 0.05,
        truncations=np.zeros(n, bool),
    )
    gaps = {}
    for alpha in (0.0, 1.0):
        model = model_on(make_env(), cql_alpha=alpha, critic_lr=1e-3)
        load_offline_data(model, data)
        train_offline(model, 400)
        gaps[alpha] = q_gap(model, obs, model.replay_buffer.actions[:n, 0])
    assert gaps[1.0] > 1.0  # conservative: dataset actions valued well above unseen ones
    assert gaps[1.0] > gaps[0.0] + 1.0


def test_offline_cql_beats_random_and_bc_imitates_the_expert():
    env = make_env()
    env.action_space.seed(0)
    random_return = mean_return(env, lambda obs: env.action_space.sample())
    expert_return = mean_return(env, expert)

    def normalized(policy) -> float:
        return (mean_return(env, policy) - random_return) / (expert_return - random_return)

    model = model_on(env)
    load_offline_data(model, transitions_from_episodes(dataset(100, noise=0.2)))
    train_offline(model, 1500, epoch_length=500)
    assert normalized(lambda obs: model.predict(obs, deterministic=True)[0]) > 0.8

    expert_data = model_on(env)
    load_offline_data(expert_data, transitions_from_episodes(dataset(100, noise=0.0)))
    held_out = np.stack([o for ep in dataset(10, 0.0, seed=1) for o in ep.observations[:-1]])
    held_out[:, 0] += 0.01  # states off the demonstrated ones
    for loss in ("mse", "nll"):
        bc = BehaviourCloning(env.observation_space, env.action_space, net_arch=(64, 64), loss=loss)
        bc.fit(expert_data.replay_buffer, 1500, batch_size=64)
        errors = np.abs(bc.predict(held_out)[0] - np.stack([expert(o) for o in held_out]))
        assert errors.mean() < 0.03, loss  # actions span [-0.5, 0.5]
        assert normalized(bc) > 0.9, loss


def test_plain_sac_trains_offline_by_the_same_loop():
    env = make_env()
    sac = SAC("MlpPolicy", env, seed=0, device="cpu", batch_size=32, policy_kwargs=SMALL)
    load_offline_data(sac, transitions_from_episodes(dataset(5, 0.2)))
    train_offline(sac, 20, epoch_length=10)
    assert sac._n_updates == 20 and sac.num_timesteps == 0  # gradient steps, no env step


def test_bc_save_and_load(tmp_path: Path):
    env = make_env()
    bc = BehaviourCloning(env.observation_space, env.action_space, net_arch=(16,), loss="nll")
    model = model_on(env)
    load_offline_data(model, transitions_from_episodes(dataset(3, 0.0)))
    bc.fit(model.replay_buffer, 10, batch_size=8)
    bc.save(tmp_path / "bc.pt")
    again = BehaviourCloning.load(tmp_path / "bc.pt", env.observation_space, env.action_space)
    obs = np.array([0.3, -0.2], np.float32)
    assert again(obs).shape == (1,) and np.array_equal(again(obs), bc(obs))
    assert env.action_space.contains(bc(obs))


def normalizer_statistics(module: th.nn.Module) -> list[tuple[np.ndarray, np.ndarray]]:
    return [
        (m.mean.numpy().copy(), m.std.numpy().copy())
        for m in module.modules()
        if isinstance(m, ObservationNormalizer)
    ]


def test_observation_statistics_come_from_the_data_and_are_saved_with_the_model(tmp_path: Path):
    env = make_env()
    data = transitions_from_episodes(dataset(5, 0.2))
    obs = np.asarray(data.observations, dtype=np.float64)
    mean, std = observation_statistics(data.observations)
    assert np.allclose(mean, obs.mean(0), atol=1e-6) and np.allclose(std, obs.std(0), atol=1e-6)
    constant = observation_statistics(np.array([[1.0, 2.0], [3.0, 2.0]]))
    assert np.array_equal(constant[0], [2.0, 2.0]) and np.array_equal(constant[1], [1.0, 1.0])  # only centred

    model = model_on(env)
    assert all(np.all(m == 0) and np.all(s == 1) for m, s in normalizer_statistics(model.policy))
    load_offline_data(model, data)
    stats = normalizer_statistics(model.policy)
    assert len(stats) == 3  # actor, critics, target critics
    assert all(np.array_equal(m, mean) and np.array_equal(s, std) for m, s in stats)
    train_offline(model, 10)
    model.save(tmp_path / "model.zip")
    loaded = CQLSAC.load(tmp_path / "model.zip", device="cpu")  # no data: the statistics come from the file
    assert all(
        np.array_equal(m, mean) and np.array_equal(s, std) for m, s in normalizer_statistics(loaded.policy)
    )
    probe = np.array([[0.3, -0.2], [-0.9, 0.5]], np.float32)
    assert np.array_equal(
        loaded.predict(probe, deterministic=True)[0], model.predict(probe, deterministic=True)[0]
    )
    # The network reads (obs - mean) / std: shifting the data's statistics shifts what it sees.
    features = model.actor.extract_features(th.as_tensor(probe), model.actor.features_extractor)
    assert th.allclose(features, (th.as_tensor(probe) - th.as_tensor(mean)) / th.as_tensor(std))
    assert not normalizer_statistics(model_on(env, normalize_observations=False).policy)

    bc = BehaviourCloning(env.observation_space, env.action_space, net_arch=(16,))
    assert model.replay_buffer is not None
    bc.fit(model.replay_buffer, 5, batch_size=8)
    assert all(
        np.array_equal(m, mean) and np.array_equal(s, std) for m, s in normalizer_statistics(bc.network)
    )
    bc.save(tmp_path / "bc.pt")
    again = BehaviourCloning.load(tmp_path / "bc.pt", env.observation_space, env.action_space)
    assert all(
        np.array_equal(m, mean) and np.array_equal(s, std) for m, s in normalizer_statistics(again.network)
    )


# ---- resuming and fine-tuning -----------------------------------------------------------------


def state(model: CQLSAC) -> list[th.Tensor]:
    assert model.ent_coef_optimizer is not None and model.log_ent_coef is not None
    adam = [t for opt in (model.actor.optimizer, model.critic.optimizer, model.ent_coef_optimizer)
            for s in opt.state_dict()["state"].values() for t in s.values()]  # fmt: skip
    return [*model.policy.state_dict().values(), model.log_ent_coef.detach(), *adam]


def test_save_load_continue_equals_an_uninterrupted_run(tmp_path: Path):
    env = make_env()
    data = transitions_from_episodes(dataset(10, 0.2))
    straight = model_on(env, seed=3)
    load_offline_data(straight, data)
    train_offline(straight, 60, epoch_length=20)

    first = model_on(env, seed=3)
    load_offline_data(first, data)
    train_offline(first, 40, epoch_length=20)
    first.save(tmp_path / "model.zip")
    first.save_replay_buffer(tmp_path / "buffer.pkl")
    del first
    th.manual_seed(123)  # whatever happened to the generators in between
    np.random.seed(123)  # noqa: NPY002
    resumed = CQLSAC.load(tmp_path / "model.zip", env=env, device="cpu")
    resumed.load_replay_buffer(tmp_path / "buffer.pkl")
    train_offline(resumed, 20, epoch_length=20)

    assert resumed._n_updates == straight._n_updates == 60
    ours, theirs = state(resumed), state(straight)
    assert len(ours) == len(theirs) and all(th.equal(a, b) for a, b in zip(ours, theirs, strict=True))


def test_on_epoch_runs_after_every_epoch_and_can_stop():
    model = model_on(make_env())
    load_offline_data(model, transitions_from_episodes(dataset(3, 0.2)))
    seen: list[int] = []
    train_offline(model, 50, epoch_length=20, on_epoch=lambda m, steps: seen.append(steps) or len(seen) < 2)
    assert seen == [20, 40] and model._n_updates == 40


def test_fine_tune_goes_on_online_from_the_offline_buffer():
    model = model_on(make_env())
    n = load_offline_data(model, transitions_from_episodes(dataset(5, 0.2)), extra_capacity=100)
    train_offline(model, 10)
    fine_tune(model, 30)
    assert model.num_timesteps == 30
    assert model.replay_buffer.size() == n + 30  # offline data kept, online data appended
    assert model._n_updates == 10 + 30  # trained from the first online step on


def test_offline_training_leaves_nothing_in_the_temporary_folder(tmp_path: Path, monkeypatch):
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    monkeypatch.delenv("SB3_LOGDIR", raising=False)  # the conftest's, which SB3 would use instead
    sac = SAC("MlpPolicy", make_env(), seed=0, device="cpu", batch_size=32, policy_kwargs=SMALL)
    load_offline_data(sac, transitions_from_episodes(dataset(2, 0.2)))
    train_offline(sac, 5, epoch_length=5)
    assert sac._n_updates == 5 and not list(tmp_path.glob("SB3-*"))
