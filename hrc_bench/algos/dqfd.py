"""DQfD, deep Q-learning from demonstrations (Hester et al. 2018), as a stable-baselines3 DQN.

The loss is J = J_DQ + lambda_nstep J_n + lambda_margin J_E + l2_coef J_L2: a double-Q 1-step
Huber TD loss, the same with an n-step return, a large-margin supervised loss on demonstration
transitions only, and L2 on the network weights. Demonstrations stay in the replay buffer for
good; sampling is proportionally prioritized with a bonus for demonstrations. ``pretrain``
updates on demonstrations alone before any interaction.

Without demonstrations the margin loss never fires, so ``DQfD(..., demonstrations=None)`` with
no ``pretrain`` is the study's plain (double, n-step) DQN baseline with the same schedule.

The study's run on HRC/LetterAssembly-v0 (the defaults are tuned for it)::

    model = DQfD(
        "MlpPolicy", gym.make("HRC/LetterAssembly-v0"), seed=0, demonstrations=demos,
        policy_kwargs={"features_extractor_class": SequenceQExtractor, "net_arch": [64]},
        episode_epsilon=StudyEpsilonSchedule(total_episodes=150),
    )
    model.pretrain(2000)
    train_episodes(model, 150)
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from itertools import pairwise
from typing import Any, NamedTuple, TypeVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import DQN
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, RolloutReturn, Schedule, TrainFreq
from stable_baselines3.common.utils import configure_logger, polyak_update
from stable_baselines3.common.vec_env import VecEnv, VecNormalize
from stable_baselines3.dqn.policies import DQNPolicy
from torch import nn
from torch.nn import functional as F
from tqdm.auto import tqdm

__all__ = [
    "DQfD",
    "DemoReplayBuffer",
    "DemoReplaySamples",
    "Demonstrations",
    "SequenceQExtractor",
    "StudyEpsilonSchedule",
    "large_margin_loss",
    "train_episodes",
]

SelfDQfD = TypeVar("SelfDQfD", bound="DQfD")


class SequenceQExtractor(BaseFeaturesExtractor):
    """The study's Q-network body: 1-D convolutions along the assembly, an LSTM, a dense layer.

    Input ``(batch, LT, NA)``: one one-hot row per assembly position. The convolutions run along
    the LT positions with the NA blocks as input channels; the LSTM reads their output position by
    position, and its output at the last position goes through Linear + ReLU to ``features_dim``.
    Conv, linear and LSTM weight matrices are Xavier-uniform, biases zero.

    :param observation_space: a ``Box`` of shape ``(LT, NA)``
    :param features_dim: number of output features
    :param conv_channels: output channels of each convolution, in order
    :param kernel_size: convolution width, in positions (odd keeps the length LT)
    :param lstm_hidden: LSTM hidden size
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        features_dim: int = 128,
        conv_channels: Sequence[int] = (64, 64),
        kernel_size: int = 3,
        lstm_hidden: int = 64,
    ) -> None:
        if not isinstance(observation_space, spaces.Box) or len(observation_space.shape) != 2:
            raise ValueError(
                f"SequenceQExtractor needs a Box observation of shape (LT, NA), got {observation_space}; "
                "use it with HRC/LetterAssembly-v0 or another one-hot sequence observation"
            )
        super().__init__(observation_space, features_dim)
        channels = [observation_space.shape[1], *conv_channels]
        layers: list[nn.Module] = []
        for c_in, c_out in pairwise(channels):
            layers += [nn.Conv1d(c_in, c_out, kernel_size, padding=kernel_size // 2), nn.ReLU()]
        self.conv = nn.Sequential(*layers)
        self.lstm = nn.LSTM(channels[-1], lstm_hidden, batch_first=True)
        self.head = nn.Sequential(nn.Linear(lstm_hidden, features_dim), nn.ReLU())
        for param in self.parameters():
            if param.dim() >= 2:
                nn.init.xavier_uniform_(param)
            else:
                nn.init.zeros_(param)

    def forward(self, observations: th.Tensor) -> th.Tensor:
        x = self.conv(observations.transpose(1, 2))  # (batch, channels, LT)
        out, _ = self.lstm(x.transpose(1, 2))  # (batch, LT, hidden)
        return self.head(out[:, -1])


class Demonstrations(NamedTuple):
    """Demonstration transitions: whole episodes concatenated in order, leading axis = transition.

    An episode ends at a transition whose ``terminations`` or ``truncations`` is True.
    """

    observations: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    next_observations: np.ndarray
    terminations: np.ndarray
    truncations: np.ndarray


class DemoReplaySamples(NamedTuple):
    """A prioritized batch of ``B`` transitions with their 1-step and n-step targets' data."""

    observations: th.Tensor
    actions: th.Tensor  # (B, 1)
    rewards: th.Tensor  # (B, 1), the 1-step reward
    next_observations: th.Tensor
    dones: th.Tensor  # (B, 1), 1 where the episode terminated (not truncated) after this step
    nstep_returns: th.Tensor  # (B, 1), sum_{j<k} gamma^j r_{t+j}
    nstep_next_observations: th.Tensor  # the observation k steps on
    nstep_dones: th.Tensor  # (B, 1), 1 where the episode terminated within those k steps
    nstep_discounts: th.Tensor  # (B, 1), gamma^k, k <= n the steps before the episode's end
    is_demo: th.Tensor  # (B, 1), 1.0 for a demonstration transition
    weights: th.Tensor  # (B, 1), importance-sampling weights in (0, 1]
    indices: np.ndarray  # (B,), storage indices, for ``update_priorities``


class DemoReplayBuffer(ReplayBuffer):
    """A replay buffer that keeps demonstrations for good and samples by priority.

    Storage rows ``[0, n_demos)`` hold demonstrations, never overwritten; the rest is a ring
    of agent transitions. Transition ``i`` is drawn with probability ``p_i^alpha / sum_j p_j^alpha``,
    ``p_i = |TD error| + eps (+ demo_eps for demonstrations)``, new ones at the largest priority yet;
    importance weights ``(N P(i))^-beta`` are divided by their largest possible value. The n-step
    data is computed at sampling time and stops at the episode's end and at the newest agent
    transition (whose successor is not stored yet). One env only, no ``optimize_memory_usage``.

    :param n_step: steps of the n-step return
    :param gamma: discount factor of the n-step return
    :param alpha: priority exponent (0: uniform sampling)
    :param beta: importance-sampling exponent (1: full correction)
    :param eps: priority added to every |TD error|, so no transition starves
    :param demo_eps: extra priority of demonstration transitions
    """

    def __init__(
        self,
        buffer_size: int,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        device: th.device | str = "auto",
        n_envs: int = 1,
        optimize_memory_usage: bool = False,
        handle_timeout_termination: bool = True,
        *,
        n_step: int = 10,
        gamma: float = 0.99,
        alpha: float = 0.4,
        beta: float = 0.6,
        eps: float = 1e-3,
        demo_eps: float = 1.0,
    ) -> None:
        if n_envs != 1 or optimize_memory_usage:
            raise ValueError(
                f"DemoReplayBuffer supports one env without optimize_memory_usage, got n_envs={n_envs}, "
                f"optimize_memory_usage={optimize_memory_usage}; train on a single env"
            )
        if n_step < 1 or eps <= 0 or demo_eps < 0 or alpha < 0 or beta < 0:
            raise ValueError(
                f"need n_step >= 1, eps > 0 and demo_eps, alpha, beta >= 0, got n_step={n_step}, eps={eps}, "
                f"demo_eps={demo_eps}, alpha={alpha}, beta={beta}"
            )
        super().__init__(
            buffer_size,
            observation_space,
            action_space,
            device,
            handle_timeout_termination=handle_timeout_termination,
        )
        self.n_step, self.gamma = n_step, gamma
        self.alpha, self.beta, self.eps, self.demo_eps = alpha, beta, eps, demo_eps
        self.n_demos = 0
        self.priorities = np.zeros(self.buffer_size, np.float64)
        self._max_priority = 1.0

    # ``pos`` and ``full`` describe the agent ring only, which starts at row ``n_demos``.
    @property
    def agent_capacity(self) -> int:
        """Rows left for agent transitions."""
        return self.buffer_size - self.n_demos

    @property
    def n_agent(self) -> int:
        """Agent transitions stored."""
        return self.agent_capacity if self.full else self.pos

    def size(self) -> int:
        return self.n_demos + self.n_agent

    def reset(self) -> None:
        """Forget everything, demonstrations included."""
        super().reset()
        self.n_demos = 0
        self.priorities[:] = 0.0
        self._max_priority = 1.0

    def add(
        self,
        obs: np.ndarray,
        next_obs: np.ndarray,
        action: np.ndarray,
        reward: np.ndarray,
        done: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        i = self.n_demos + self.pos
        self.observations[i] = np.asarray(obs).reshape(1, *self.obs_shape)
        self.next_observations[i] = np.asarray(next_obs).reshape(1, *self.obs_shape)
        self.actions[i] = np.asarray(action).reshape(1, self.action_dim)
        self.rewards[i] = np.asarray(reward)
        self.dones[i] = np.asarray(done)
        if self.handle_timeout_termination:
            self.timeouts[i] = [info.get("TimeLimit.truncated", False) for info in infos]
        self.priorities[i] = self._max_priority
        self.pos += 1
        if self.pos == self.agent_capacity:
            self.full, self.pos = True, 0

    def add_demonstrations(self, demos: Demonstrations) -> None:
        """Store demonstration transitions for good; call before the agent's first transition."""
        if self.n_agent > 0:
            raise ValueError(
                f"add demonstrations before any agent transition (the buffer holds {self.n_agent}); "
                "call add_demonstrations before learn(), or on a new model"
            )
        obs = np.asarray(demos.observations, dtype=self.observations.dtype)
        n = len(obs)
        arrays = [np.asarray(a) for a in demos[1:]]
        shapes_ok = obs.shape[1:] == self.obs_shape and arrays[2].shape[1:] == self.obs_shape
        if n == 0 or not shapes_ok or any(len(a) != n for a in arrays):
            raise ValueError(
                f"demonstrations must be n >= 1 transitions with observations of shape (n, {self.obs_shape}) "
                f"and n actions, rewards, next observations, terminations, truncations; got lengths "
                f"{[n, *map(len, arrays)]} and observation shapes {obs.shape}, {arrays[2].shape}"
            )
        if self.n_demos + n >= self.buffer_size:
            raise ValueError(
                f"buffer_size={self.buffer_size} must exceed the demonstrations ({self.n_demos + n}) "
                "to leave room for the agent; raise buffer_size"
            )
        terminated = arrays[3].astype(bool).reshape(n)
        truncated = arrays[4].astype(bool).reshape(n).copy()
        # An unfinished last episode is cut there, so no n-step return runs past the demonstrations.
        truncated[-1] |= not terminated[-1]
        rows = slice(self.n_demos, self.n_demos + n)
        self.observations[rows, 0] = obs
        self.actions[rows, 0] = arrays[0].reshape(n, self.action_dim)
        self.rewards[rows, 0] = arrays[1].reshape(n)
        self.next_observations[rows, 0] = arrays[2]
        self.dones[rows, 0] = terminated | truncated
        if self.handle_timeout_termination:
            self.timeouts[rows, 0] = truncated & ~terminated
        self.priorities[rows] = self._max_priority + self.demo_eps
        self.n_demos += n

    def sample(  # type: ignore[override]
        self, batch_size: int, env: VecNormalize | None = None, *, demo_only: bool = False
    ) -> DemoReplaySamples:
        """Draw ``batch_size`` transitions by priority (from the demonstrations only if ``demo_only``)."""
        high = self.n_demos if demo_only else self.size()
        if high == 0:
            what = "no demonstrations; call add_demonstrations first" if demo_only else "the buffer is empty"
            raise ValueError(f"cannot sample: {what}")
        scaled = self.priorities[:high] ** self.alpha
        probs = scaled / scaled.sum()
        # The global generator, as SB3's buffers use: DQfD(seed=...) seeds it.
        indices = np.random.choice(high, size=batch_size, p=probs)  # noqa: NPY002
        # Divided by the weight of the least likely transition, so weights only ever scale steps down.
        weights = (probs[indices] / probs.min()) ** -self.beta
        return self.gather(indices, weights.astype(np.float32), env)

    def _advance(self, indices: np.ndarray, k: np.ndarray) -> np.ndarray:
        """Storage row ``k`` steps after ``indices``: demonstrations are contiguous, agent data a ring."""
        ring = self.n_demos + (indices - self.n_demos + k) % max(self.agent_capacity, 1)
        # Past the last demonstration row is masked out anyway (it ends an episode); clip to stay in range.
        return np.where(indices < self.n_demos, np.minimum(indices + k, max(self.n_demos - 1, 0)), ring)

    def gather(
        self, indices: np.ndarray, weights: np.ndarray | None = None, env: VecNormalize | None = None
    ) -> DemoReplaySamples:
        """The samples at storage rows ``indices`` (weights 1 unless given), n-step data included."""
        indices = np.asarray(indices, dtype=np.int64)
        weights = np.ones(len(indices), np.float32) if weights is None else weights
        steps = np.arange(self.n_step)
        seq = self._advance(indices[:, None], steps[None, :])  # (B, n)
        ends = self.dones[seq, 0] > 0
        if self.n_agent > 0:
            ends |= seq == self.n_demos + (self.pos - 1) % self.agent_capacity
        last_step = np.where(ends.any(axis=1), ends.argmax(axis=1), self.n_step - 1)
        within = steps[None, :] <= last_step[:, None]
        discounts = (self.gamma**steps).astype(np.float32)
        rewards = self._normalize_reward(self.rewards[seq, 0], env)
        last = seq[np.arange(len(indices)), last_step]

        def terminated(rows: np.ndarray) -> np.ndarray:  # timeouts stay 0 unless handle_timeout_termination
            return (self.dones[rows, 0] * (1.0 - self.timeouts[rows, 0])).reshape(-1, 1)

        t = self.to_torch
        return DemoReplaySamples(
            observations=t(self._normalize_obs(self.observations[indices, 0], env)),  # type: ignore[arg-type]
            actions=t(self.actions[indices, 0]),
            rewards=t(self._normalize_reward(self.rewards[indices, 0].reshape(-1, 1), env)),
            next_observations=t(self._normalize_obs(self.next_observations[indices, 0], env)),  # type: ignore[arg-type]
            dones=t(terminated(indices)),
            nstep_returns=t((rewards * discounts * within).sum(axis=1, keepdims=True, dtype=np.float32)),
            nstep_next_observations=t(self._normalize_obs(self.next_observations[last, 0], env)),  # type: ignore[arg-type]
            nstep_dones=t(terminated(last)),
            nstep_discounts=t((self.gamma ** (last_step + 1.0)).astype(np.float32).reshape(-1, 1)),
            is_demo=t((indices < self.n_demos).astype(np.float32).reshape(-1, 1)),
            weights=t(weights.reshape(-1, 1)),
            indices=indices,
        )

    def update_priorities(self, indices: np.ndarray, td_errors: np.ndarray) -> None:
        """Set the priorities of sampled rows from their new TD errors."""
        priorities = np.abs(np.asarray(td_errors, np.float64)).reshape(-1) + self.eps
        priorities += self.demo_eps * (indices < self.n_demos)
        self.priorities[indices] = priorities
        self._max_priority = max(self._max_priority, float(priorities.max()))


@dataclass(frozen=True)
class StudyEpsilonSchedule:
    """The study's exploration rate per episode: ``max(eps_max - zeta e, eps_min)``, then greedy.

    ``e`` is the number of completed episodes and ``zeta = (eps_max - eps_min) / total_episodes``;
    from ``e = zero_at_episode`` on the rate is 0 (``None``: never forced to 0).
    """

    total_episodes: int
    """Episodes of the whole run, which set the slope."""
    eps_max: float = 1.0
    """Rate in the first episode."""
    eps_min: float = 0.5
    """Floor of the linear decay."""
    zero_at_episode: int | None = 50
    """First episode that is fully greedy."""

    def __post_init__(self) -> None:
        if self.total_episodes < 1 or not 0.0 <= self.eps_min <= self.eps_max <= 1.0:
            raise ValueError(
                f"need total_episodes >= 1 and 0 <= eps_min <= eps_max <= 1, got total_episodes="
                f"{self.total_episodes}, eps_min={self.eps_min}, eps_max={self.eps_max}"
            )

    def __call__(self, episode: int) -> float:
        if self.zero_at_episode is not None and episode >= self.zero_at_episode:
            return 0.0
        zeta = (self.eps_max - self.eps_min) / self.total_episodes
        return max(self.eps_max - zeta * episode, self.eps_min)


@contextmanager
def flush_denormals() -> Iterator[None]:
    """Treat subnormal floats as zero on this thread for the duration, then restore the mode.

    Backpropagating through saturated LSTM gates yields subnormal gradients, which slowed a
    150-episode CPU run up to 8x as training went on (13 -> 110 ms a step); flushing them changes
    nothing a float32 network can resolve.
    """
    was_on = float(th.tensor(1e-38) / 10) == 0.0  # torch has no getter: probe with a subnormal result
    th.set_flush_denormal(True)
    try:
        yield
    finally:
        if not was_on:
            th.set_flush_denormal(False)


def large_margin_loss(q: th.Tensor, expert_actions: th.Tensor, margin: float) -> th.Tensor:
    """``max_a [Q(s, a) + l(a_E, a)] - Q(s, a_E)`` with ``l = margin`` for ``a != a_E``, else 0.

    ``q`` is ``(B, A)``, ``expert_actions`` ``(B, 1)`` integers; returns ``(B, 1)``, zero once the
    demonstrated action leads every other by at least ``margin``.
    """
    margins = th.full_like(q, margin).scatter(1, expert_actions, 0.0)
    return (q + margins).max(dim=1, keepdim=True).values - q.gather(1, expert_actions)


class DQfD(DQN):
    """Deep Q-learning from demonstrations (Hester et al. 2018) on top of SB3's DQN.

    Takes DQN's arguments (DQN's own ``n_steps`` aside: the n-step loss is ``n_step`` here) with
    defaults suited to small discrete tasks such as HRC/LetterAssembly-v0, and:

    :param n_step: steps of the n-step return of the n-step TD loss
    :param margin: margin of the large-margin loss, in Q units (rewards are +-1 per step here)
    :param lambda_nstep: weight of the n-step TD loss
    :param lambda_margin: weight of the large-margin loss
    :param l2_coef: weight of the sum of squared network parameters, added to the loss
    :param per_alpha: priority exponent of prioritized replay
    :param per_beta: importance-sampling exponent
    :param per_eps: priority added to every |TD error|
    :param per_demo_eps: extra priority of demonstration transitions
    :param pretrain_target_update_interval: gradient steps between target syncs in ``pretrain``
    :param episode_epsilon: exploration rate as a function of the number of completed episodes
        (e.g. ``StudyEpsilonSchedule(150)``); ``None`` keeps DQN's step-based linear schedule
    :param demonstrations: demonstration transitions to store at construction (see ``add_demonstrations``)
    """

    replay_buffer: DemoReplayBuffer  # type: ignore[assignment]

    def __init__(
        self,
        policy: str | type[DQNPolicy],
        env: GymEnv | str,
        learning_rate: float | Schedule = 5e-4,
        buffer_size: int = 20_000,
        learning_starts: int = 0,
        batch_size: int = 64,
        tau: float = 1.0,
        gamma: float = 0.9,
        train_freq: int | tuple[int, str] = 1,
        gradient_steps: int = 1,
        replay_buffer_class: type[DemoReplayBuffer] = DemoReplayBuffer,
        replay_buffer_kwargs: dict[str, Any] | None = None,
        target_update_interval: int = 200,
        exploration_fraction: float = 0.1,
        exploration_initial_eps: float = 1.0,
        exploration_final_eps: float = 0.05,
        max_grad_norm: float = 10,
        n_step: int = 10,
        margin: float = 0.8,
        lambda_nstep: float = 1.0,
        lambda_margin: float = 1.0,
        l2_coef: float = 1e-5,
        per_alpha: float = 0.4,
        per_beta: float = 0.6,
        per_eps: float = 1e-3,
        per_demo_eps: float = 1.0,
        pretrain_target_update_interval: int = 200,
        episode_epsilon: Callable[[int], float] | None = None,
        demonstrations: Demonstrations | None = None,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
    ) -> None:
        if not issubclass(replay_buffer_class, DemoReplayBuffer):
            raise TypeError(f"DQfD needs a DemoReplayBuffer (sub)class, got {replay_buffer_class.__name__}")
        super().__init__(
            policy,
            env,
            learning_rate=learning_rate,
            buffer_size=buffer_size,
            learning_starts=learning_starts,
            batch_size=batch_size,
            tau=tau,
            gamma=gamma,
            train_freq=train_freq,
            gradient_steps=gradient_steps,
            replay_buffer_class=replay_buffer_class,
            replay_buffer_kwargs=replay_buffer_kwargs,
            target_update_interval=target_update_interval,
            exploration_fraction=exploration_fraction,
            exploration_initial_eps=exploration_initial_eps,
            exploration_final_eps=exploration_final_eps,
            max_grad_norm=max_grad_norm,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            policy_kwargs=policy_kwargs,
            verbose=verbose,
            seed=seed,
            device=device,
            _init_setup_model=False,
        )
        self.n_step = n_step
        self.margin = margin
        self.lambda_nstep = lambda_nstep
        self.lambda_margin = lambda_margin
        self.l2_coef = l2_coef
        self.per_alpha = per_alpha
        self.per_beta = per_beta
        self.per_eps = per_eps
        self.per_demo_eps = per_demo_eps
        self.pretrain_target_update_interval = pretrain_target_update_interval
        self.episode_epsilon = episode_epsilon
        self._pretraining = False
        self._max_episodes: int | None = None
        self._episodes_at_learn_start = 0
        if _init_setup_model:
            self._setup_model()
            if demonstrations is not None:
                self.add_demonstrations(*demonstrations)

    def _setup_model(self) -> None:
        # Built here rather than by the base class, so the PER settings come from this model's attributes.
        if self.replay_buffer is None:
            self.replay_buffer = self.replay_buffer_class(  # type: ignore[misc]
                self.buffer_size,
                self.observation_space,
                self.action_space,
                device=self.device,
                n_envs=self.n_envs,
                n_step=self.n_step,
                gamma=self.gamma,
                alpha=self.per_alpha,
                beta=self.per_beta,
                eps=self.per_eps,
                demo_eps=self.per_demo_eps,
                **self.replay_buffer_kwargs,
            )
        super()._setup_model()

    @property
    def completed_episodes(self) -> int:
        """Episodes completed since the step count was last reset (by ``learn(reset_num_timesteps=True)``)."""
        return self._episode_num

    def add_demonstrations(
        self,
        observations: np.ndarray,
        actions: np.ndarray,
        rewards: np.ndarray,
        next_observations: np.ndarray,
        terminations: np.ndarray,
        truncations: np.ndarray,
    ) -> None:
        """Store demonstration transitions for good: whole episodes, concatenated in order.

        An episode ends where ``terminations`` or ``truncations`` is True. Call before ``learn``.
        """
        demos = Demonstrations(observations, actions, rewards, next_observations, terminations, truncations)
        self.replay_buffer.add_demonstrations(demos)

    def pretrain(self, steps: int, progress_bar: bool = False) -> None:
        """Run ``steps`` gradient updates on the demonstrations alone, syncing the target network
        every ``pretrain_target_update_interval`` updates and once at the end."""
        if self.replay_buffer.n_demos == 0:
            raise ValueError(
                "pretrain() needs demonstrations: pass DQfD(demonstrations=...) or call add_demonstrations"
            )
        if not hasattr(self, "_logger"):
            # train() records to the logger, which learn() would otherwise set up first.
            self._logger = configure_logger(self.verbose, self.tensorboard_log, "DQfD_pretrain")
        done = 0
        self._pretraining = True
        try:
            with tqdm(total=steps, desc="pretrain", disable=not progress_bar) as bar:
                while done < steps:
                    chunk = min(self.pretrain_target_update_interval, steps - done)
                    self.train(gradient_steps=chunk, batch_size=self.batch_size)
                    done += chunk
                    polyak_update(self.q_net.parameters(), self.q_net_target.parameters(), self.tau)
                    polyak_update(self.batch_norm_stats, self.batch_norm_stats_target, 1.0)
                    bar.update(chunk)
                    self.logger.record("pretrain/steps", done)
                    self.logger.dump(step=self._n_updates)
        finally:
            self._pretraining = False

    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        with flush_denormals():
            self._train(gradient_steps, batch_size)

    def _train(self, gradient_steps: int, batch_size: int) -> None:
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)
        names = ("loss", "td_loss", "nstep_loss", "margin_loss", "l2_loss", "demo_fraction")
        logs: dict[str, list[float]] = {name: [] for name in names}
        for _ in range(gradient_steps):
            batch = self.replay_buffer.sample(
                batch_size, self._vec_normalize_env, demo_only=self._pretraining
            )
            with th.no_grad():
                next_obs = th.cat([batch.next_observations, batch.nstep_next_observations])
                # Double Q: the online network picks the next action, the target network values it.
                best = self.q_net(next_obs).argmax(dim=1, keepdim=True)
                next_q_1, next_q_n = self.q_net_target(next_obs).gather(1, best).split(len(batch.indices))
                target_1 = batch.rewards + (1.0 - batch.dones) * self.gamma * next_q_1
                target_n = batch.nstep_returns + (1.0 - batch.nstep_dones) * batch.nstep_discounts * next_q_n
            q = self.q_net(batch.observations)
            actions = batch.actions.long()
            q_taken = q.gather(1, actions)
            td = F.smooth_l1_loss(q_taken, target_1, reduction="none")
            nstep = F.smooth_l1_loss(q_taken, target_n, reduction="none")
            large_margin = large_margin_loss(q, actions, self.margin) * batch.is_demo
            per_sample = td + self.lambda_nstep * nstep + self.lambda_margin * large_margin
            l2 = self.l2_coef * sum(
                (p.pow(2).sum() for p in self.q_net.parameters()), th.zeros((), device=q.device)
            )
            loss = (batch.weights * per_sample).mean() + l2

            self.policy.optimizer.zero_grad()
            loss.backward()
            th.nn.utils.clip_grad_norm_(self.policy.parameters(), self.max_grad_norm)
            self.policy.optimizer.step()
            self.replay_buffer.update_priorities(batch.indices, (q_taken - target_1).detach().cpu().numpy())

            terms = (loss, td.mean(), nstep.mean(), large_margin.mean(), l2, batch.is_demo.mean())
            for name, value in zip(names, terms, strict=True):
                logs[name].append(value.item())
        self._n_updates += gradient_steps
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        for name, values in logs.items():
            self.logger.record(f"train/{name}", float(np.mean(values)))

    def _sample_action(
        self, learning_starts: int, action_noise: Any = None, n_envs: int = 1
    ) -> tuple[np.ndarray, np.ndarray]:
        # Set right before the action, when the episode count already includes an episode that just ended.
        if self.episode_epsilon is not None:
            self.exploration_rate = float(self.episode_epsilon(self._episode_num))
        return super()._sample_action(learning_starts, action_noise, n_envs)

    def _on_step(self) -> None:
        super()._on_step()
        if self.episode_epsilon is not None:
            self.exploration_rate = float(self.episode_epsilon(self._episode_num))
            self.logger.record("rollout/exploration_rate", self.exploration_rate)

    def learn(
        self: SelfDQfD,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str = "DQfD",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
        max_episodes: int | None = None,
    ) -> SelfDQfD:
        """DQN's ``learn``; with ``max_episodes`` it also stops once that many episodes have ended in
        this call (exactly with ``train_freq`` 1 step or in episodes), after training on their last step."""
        self._max_episodes = max_episodes
        try:
            return super().learn(
                total_timesteps, callback, log_interval, tb_log_name, reset_num_timesteps, progress_bar
            )
        finally:
            self._max_episodes = None

    def _setup_learn(
        self,
        total_timesteps: int,
        callback: MaybeCallback = None,
        reset_num_timesteps: bool = True,
        tb_log_name: str = "run",
        progress_bar: bool = False,
    ) -> tuple[int, BaseCallback]:
        result = super()._setup_learn(
            total_timesteps, callback, reset_num_timesteps, tb_log_name, progress_bar
        )
        self._episodes_at_learn_start = self._episode_num
        return result

    def collect_rollouts(
        self,
        env: VecEnv,
        callback: BaseCallback,
        train_freq: TrainFreq,
        replay_buffer: ReplayBuffer,
        action_noise: Any = None,
        learning_starts: int = 0,
        log_interval: int | None = None,
    ) -> RolloutReturn:
        # Stopped here, before a step, not by a callback: SB3 drops the transition of a step a callback stops.
        if (
            self._max_episodes is not None
            and self._episode_num - self._episodes_at_learn_start >= self._max_episodes
        ):
            return RolloutReturn(0, 0, continue_training=False)
        return super().collect_rollouts(
            env, callback, train_freq, replay_buffer, action_noise, learning_starts, log_interval
        )


def train_episodes(
    model: DQfD,
    episodes: int,
    callback: MaybeCallback = None,
    progress_bar: bool = False,
    log_interval: int = 4,
    max_episode_steps: int | None = None,
) -> DQfD:
    """Continue ``model.learn`` for exactly ``episodes`` more episodes, keeping step and episode counts.

    ``max_episode_steps`` bounds the steps (for the progress bar); by default the env's time limit.
    """
    if episodes < 0:
        raise ValueError(f"episodes must be >= 0, got {episodes}")
    if max_episode_steps is None:
        assert model.env is not None, "train_episodes needs the model's env"
        spec = model.env.get_attr("spec", indices=[0])[0]
        max_episode_steps = getattr(spec, "max_episode_steps", None)
        if max_episode_steps is None:
            raise ValueError(
                "the env has no time limit; pass max_episode_steps to bound the episodes' length"
            )
    return model.learn(
        total_timesteps=episodes * max_episode_steps,
        callback=callback,
        log_interval=log_interval,
        reset_num_timesteps=False,
        progress_bar=progress_bar,
        max_episodes=episodes,
    )
