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
from typing import Any, TypeVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import DQN
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, RolloutReturn, Schedule, TrainFreq
from stable_baselines3.common.utils import configure_logger, polyak_update
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.dqn.policies import DQNPolicy
from torch import nn
from torch.nn import functional as F
from tqdm.auto import tqdm

from hrc_bench.algos.demo_replay import Demonstrations, DemoReplayBuffer, DemoReplaySamples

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
