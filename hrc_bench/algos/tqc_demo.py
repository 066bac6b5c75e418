"""TQC + HER with demonstrations and a Q-filtered behaviour-cloning term (Nair et al. 2018).

"Overcoming Exploration in Reinforcement Learning with Demonstrations" (Nair, McGrew,
Andrychowicz, Zaremba, Abbeel; ICRA 2018) cuts the cost of sparse-reward Fetch pick-and-place
by an order of magnitude with three additions to an off-policy learner with HER:

1. the demonstrations are in the replay buffer, relabelled by HER like the agent's own episodes;
2. every gradient step adds a behaviour-cloning loss on a batch of demonstration transitions,
   ``||pi(s) - a_demo||^2``;
3. the **Q-filter**: that loss is kept only where the critic rates the demonstrated action above
   the policy's, ``Q(s, a_demo) > Q(s, pi(s))``, so the agent can outgrow a suboptimal
   demonstrator.

:class:`DemoTQC` adds them to sb3-contrib's TQC (whose critic is a set of quantile nets: ``Q`` is
their mean). Each of its gradient steps is TQC's own (critic, actor, entropy coefficient, target
nets) followed by one actor step on ``demo_weight`` times the filtered cloning loss. The
demonstrations are given once, as whole episodes, with :meth:`DemoTQC.add_demonstrations`; they
are saved with the model.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
import torch as th
from sb3_contrib import TQC


class DemoEpisode(NamedTuple):
    """One demonstrated episode of a goal env, ``T`` transitions; observations are dicts of ``(T, ...)`` arrays."""

    observations: dict[str, np.ndarray]
    next_observations: dict[str, np.ndarray]
    actions: np.ndarray  # (T, action_dim), in the env's action space
    rewards: np.ndarray  # (T,)
    terminations: np.ndarray  # (T,) bool
    truncations: np.ndarray  # (T,) bool; the last transition ends the episode one way or the other


class DemoTQC(TQC):
    """TQC (+ HER) with demonstrations in the buffer and a Q-filtered behaviour-cloning actor loss.

    :param demo_weight: weight of the cloning loss (Nair et al.'s lambda_2 over lambda_1).
    :param demo_batch_size: demonstration transitions per cloning step.
    :param q_filter: keep the cloning loss only where ``Q(s, a_demo) > Q(s, pi(s))``.
    """

    def __init__(
        self,
        *args: Any,
        demo_weight: float = 1.0,
        demo_batch_size: int = 128,
        q_filter: bool = True,
        **kwargs: Any,
    ) -> None:
        if not (demo_weight >= 0 and np.isfinite(demo_weight)):
            raise ValueError(f"demo_weight must be a non-negative number, got {demo_weight!r}")
        if not (isinstance(demo_batch_size, int) and demo_batch_size >= 1):
            raise ValueError(f"demo_batch_size must be a positive integer, got {demo_batch_size!r}")
        self.demo_weight = float(demo_weight)
        self.demo_batch_size = demo_batch_size
        self.q_filter = bool(q_filter)
        self.demo_observations: dict[str, np.ndarray] | None = None
        self.demo_actions: np.ndarray | None = None  # scaled to [-1, 1], as the buffer stores them
        super().__init__(*args, **kwargs)
        # the cloning batches' own stream, from the model's seed; saved with the model, so a resumed
        # run goes on with it
        self.demo_rng = np.random.default_rng(self.seed)

    def add_demonstrations(self, episodes: Sequence[DemoEpisode]) -> int:
        """Put whole demonstrated episodes in the replay buffer and keep their transitions for cloning.

        The buffer (a ``HerReplayBuffer`` for a goal env) relabels them as it does the agent's
        episodes. Call before training, on a model with one env. Returns the transitions added.
        """
        if not episodes:
            raise ValueError("add_demonstrations needs at least one episode")
        assert self.replay_buffer is not None
        observations: dict[str, list[np.ndarray]] = {}
        actions = []
        for ep in episodes:
            n = len(ep.actions)
            if not (ep.terminations[-1] or ep.truncations[-1]):
                raise ValueError("a demonstrated episode must end with a termination or a truncation")
            scaled = self.policy.scale_action(np.asarray(ep.actions, dtype=np.float32))
            for t in range(n):
                self.replay_buffer.add(
                    {k: v[t : t + 1] for k, v in ep.observations.items()},  # type: ignore[arg-type]
                    {k: v[t : t + 1] for k, v in ep.next_observations.items()},  # type: ignore[arg-type]
                    scaled[t : t + 1],
                    np.asarray(ep.rewards[t : t + 1], dtype=np.float32),
                    np.asarray([bool(ep.terminations[t] or ep.truncations[t])]),
                    [{"TimeLimit.truncated": bool(ep.truncations[t] and not ep.terminations[t])}],
                )
            for k, v in ep.observations.items():
                observations.setdefault(k, []).append(np.asarray(v, dtype=np.float32))
            actions.append(scaled)
        kept = {k: np.concatenate(v) for k, v in observations.items()}
        if self.demo_observations is not None:
            assert self.demo_actions is not None
            kept = {k: np.concatenate([self.demo_observations[k], v]) for k, v in kept.items()}
            actions.insert(0, self.demo_actions)
        self.demo_observations, self.demo_actions = kept, np.concatenate(actions).astype(np.float32)
        return sum(len(ep.actions) for ep in episodes)

    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        bc_losses, passed = [], []
        for _ in range(gradient_steps):
            super().train(1, batch_size)
            if self.demo_actions is not None and self.demo_weight > 0:
                loss, fraction = self.cloning_step()
                bc_losses.append(loss)
                passed.append(fraction)
        if bc_losses:
            self.logger.record("train/bc_loss", float(np.mean(bc_losses)))
            self.logger.record("train/q_filter_pass", float(np.mean(passed)))

    def cloning_step(self) -> tuple[float, float]:
        """One actor step on the Q-filtered cloning loss; (the loss, the fraction the filter kept)."""
        assert self.demo_observations is not None and self.demo_actions is not None
        n = len(self.demo_actions)
        idx = self.demo_rng.integers(0, n, size=min(self.demo_batch_size, n))
        obs = {k: th.as_tensor(v[idx], device=self.device) for k, v in self.demo_observations.items()}
        demo = th.as_tensor(self.demo_actions[idx], device=self.device)
        self.policy.set_training_mode(True)
        pi = self.actor(obs, deterministic=True)
        if self.q_filter:
            with th.no_grad():
                q_demo = self.critic(obs, demo).mean(dim=(1, 2))
                q_pi = self.critic(obs, pi.detach()).mean(dim=(1, 2))
                keep = (q_demo > q_pi).float()
        else:
            keep = th.ones(len(idx), device=self.device)
        cloning = ((pi - demo) ** 2).sum(dim=1)
        loss = self.demo_weight * (keep * cloning).mean()
        if keep.sum() > 0:
            self.actor.optimizer.zero_grad()
            loss.backward()
            self.actor.optimizer.step()
        return float(loss.item()), float(keep.mean().item())
