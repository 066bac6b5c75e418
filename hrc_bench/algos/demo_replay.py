"""The replay buffer of DQfD: permanent demonstrations, prioritized sampling, 1-step and n-step targets.

Rows ``[0, n_demos)`` hold the demonstrations and are never overwritten; the agent's
transitions fill the rest as a ring. Each sample carries both the 1-step and the n-step
data of a transition (the n-step return stops at episode ends and at the newest agent
transition), whether it is a demonstration, and its importance-sampling weight.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.vec_env import VecNormalize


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
