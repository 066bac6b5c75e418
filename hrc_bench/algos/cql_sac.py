"""CQL-SAC: Soft Actor-Critic with the Conservative Q-Learning penalty (Kumar et al. 2020), as an SB3 SAC.

Each critic's loss is SAC's TD loss plus ``cql_alpha`` times the CQL(H) penalty, "version 3"
of the reference code (importance-sampled, non-Lagrange)::

    penalty_i = T E_s[ log sum_j exp(c_ij / T) ] - E_(s,a)~D[ Q_i(s, a) ]

where for each dataset state ``s`` the ``3 N`` values ``c_ij`` are ``Q_i(s, a) - log p(a)`` for
``N`` actions drawn uniformly on ``[-1, 1]^d`` (``log p = d log 0.5``), ``N`` policy actions
``a ~ pi(.|s)`` and ``N`` policy actions ``a ~ pi(.|s')`` (``log p`` the policy's log density;
both are valued at ``s``, as in the reference code). ``T`` is the temperature. The log-sum-exp
leaves out the constant ``-log 3N`` of the importance-sampling estimate, as the reference code
does: it shifts the penalty's value, not its gradient. Actions are SB3's, scaled to ``[-1, 1]``.

The study's settings (HRC/CobotPickPlace-v0's CQL/SAC paper) are the defaults: actor and twin
critics of 3 x 256, ``cql_alpha`` 1, temperature 1, 10 sampled actions, automatic entropy tuning
(from 0.2), gamma 0.99, tau 0.005, learning rates 1e-4 (policy, entropy) and 3e-4 (critics),
batch 32. With ``cql_alpha=0`` it is plain SAC (the "SAC offline" baseline when trained by
:func:`hrc_bench.algos.offline.train_offline`).

    model = CQLSAC("MlpPolicy", env, seed=0)
    fill_from_minari(model, dataset)
    train_offline(model, gradient_steps=500_000)
"""

from __future__ import annotations

import math
from typing import Any, ClassVar, NamedTuple

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import SAC
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, Schedule
from stable_baselines3.common.utils import FloatSchedule, polyak_update, update_learning_rate
from stable_baselines3.sac.policies import MlpPolicy, SACPolicy
from torch.nn import functional as F

from hrc_bench.algos.offline import NormalizedFlatten

__all__ = ["CQLSAC", "CQLActions", "cql_penalty", "make_cql_sac"]

STUDY_NET_ARCH = [256, 256, 256]  # actor and each critic: 3 hidden layers of 256


class CQLActions(NamedTuple):
    """The actions the CQL penalty values at each of ``B`` dataset states, ``N`` per kind, rows ``b * N + j``."""

    random: th.Tensor  # (B N, d), uniform on [-1, 1]^d
    policy: th.Tensor  # (B N, d), a ~ pi(.|s)
    policy_log_prob: th.Tensor  # (B, N), log pi(a|s) of ``policy``
    next_policy: th.Tensor  # (B N, d), a ~ pi(.|s')
    next_policy_log_prob: th.Tensor  # (B, N), log pi(a|s') of ``next_policy``


def cql_penalty(
    q_data: th.Tensor,
    q_random: th.Tensor,
    q_policy: th.Tensor,
    q_next_policy: th.Tensor,
    actions: CQLActions,
    temperature: float = 1.0,
) -> th.Tensor:
    """One critic's CQL(H) penalty, version 3 (a scalar; see the module docstring).

    ``q_data`` is ``(B, 1)``, Q of the dataset actions; ``q_random``, ``q_policy`` and
    ``q_next_policy`` are ``(B, N)``, Q at the dataset state of the sampled actions in ``actions``.
    """
    action_dim = actions.random.shape[-1]
    log_uniform = action_dim * math.log(0.5)  # density of the uniform distribution on [-1, 1]^d
    importance = th.cat(
        [
            q_random - log_uniform,
            q_next_policy - actions.next_policy_log_prob,
            q_policy - actions.policy_log_prob,
        ],
        dim=1,
    )
    logsumexp = temperature * th.logsumexp(importance / temperature, dim=1)
    return logsumexp.mean() - q_data.mean()


class CQLSAC(SAC):
    """SAC with the CQL(H) penalty on each critic, separate learning rates, an optional entropy-free backup.

    Takes SAC's arguments (``learning_rate`` aside: each optimiser has its own) with the study's
    values as defaults, and:

    :param policy_lr: learning rate of the actor (float or schedule of the progress remaining)
    :param critic_lr: learning rate of the critics
    :param ent_coef_lr: learning rate of the entropy coefficient (with ``ent_coef="auto..."``)
    :param cql_alpha: weight of the CQL penalty in each critic's loss; 0 gives plain SAC
    :param cql_temperature: temperature ``T`` of the log-sum-exp
    :param cql_n_actions: actions ``N`` sampled per state and kind (uniform, pi(s), pi(s'))
    :param backup_entropy: keep ``- ent_coef log pi(a'|s')`` in the TD target (SAC's backup);
        False leaves it out: ``r + gamma (1 - done) min_i Q'_i(s', a')``
    :param normalize_observations: actor and critics read observations standardised by the offline
        data's mean and std (:class:`~hrc_bench.algos.offline.NormalizedFlatten`; set by
        ``load_offline_data``, saved with the model); not in the study
    :param reward_scale: the TD target uses ``reward_scale * r + reward_bias`` (the env's reward,
        and every return reported, is unchanged); not in the study
    :param reward_bias: see ``reward_scale``. The penalty raises the Q of dataset actions by about
        ``cql_alpha`` per Bellman step where the policy is not the data's: a chain that goes on
        collects it at every step, one that terminates (a success) does not; a bias of
        ``-cql_alpha`` offsets it

    ``policy_kwargs`` default to ``net_arch=[256, 256, 256]`` for the actor and both critics;
    ``learning_starts`` to 0, since offline the buffer is full before the first update.
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {"MlpPolicy": MlpPolicy}

    def __init__(
        self,
        policy: str | type[SACPolicy],
        env: GymEnv | str,
        policy_lr: float | Schedule = 1e-4,
        critic_lr: float | Schedule = 3e-4,
        ent_coef_lr: float | Schedule = 1e-4,
        buffer_size: int = 1_000_000,
        learning_starts: int = 0,
        batch_size: int = 32,
        tau: float = 0.005,
        gamma: float = 0.99,
        train_freq: int | tuple[int, str] = 1,
        gradient_steps: int = 1,
        action_noise: ActionNoise | None = None,
        replay_buffer_class: type[ReplayBuffer] | None = None,
        replay_buffer_kwargs: dict[str, Any] | None = None,
        ent_coef: str | float = "auto_0.2",
        target_update_interval: int = 1,
        target_entropy: str | float = "auto",
        cql_alpha: float = 1.0,
        cql_temperature: float = 1.0,
        cql_n_actions: int = 10,
        backup_entropy: bool = True,
        normalize_observations: bool = True,
        reward_scale: float = 1.0,
        reward_bias: float = 0.0,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
    ) -> None:
        if cql_alpha < 0 or cql_temperature <= 0 or cql_n_actions < 1:
            raise ValueError(
                f"need cql_alpha >= 0, cql_temperature > 0 and cql_n_actions >= 1, got cql_alpha={cql_alpha}, "
                f"cql_temperature={cql_temperature}, cql_n_actions={cql_n_actions}"
            )
        policy_kwargs = {"net_arch": list(STUDY_NET_ARCH), **(policy_kwargs or {})}
        if normalize_observations:
            policy_kwargs.setdefault("features_extractor_class", NormalizedFlatten)
        super().__init__(
            policy,
            env,
            learning_rate=critic_lr,  # what SB3 builds every optimiser with; _setup_model sets each one's own
            buffer_size=buffer_size,
            learning_starts=learning_starts,
            batch_size=batch_size,
            tau=tau,
            gamma=gamma,
            train_freq=train_freq,
            gradient_steps=gradient_steps,
            action_noise=action_noise,
            replay_buffer_class=replay_buffer_class,
            replay_buffer_kwargs=replay_buffer_kwargs,
            ent_coef=ent_coef,
            target_update_interval=target_update_interval,
            target_entropy=target_entropy,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            policy_kwargs=policy_kwargs,
            verbose=verbose,
            seed=seed,
            device=device,
            _init_setup_model=False,
        )
        self.policy_lr_schedule = FloatSchedule(policy_lr)
        self.critic_lr_schedule = FloatSchedule(critic_lr)
        self.ent_coef_lr_schedule = FloatSchedule(ent_coef_lr)
        self.cql_alpha = cql_alpha
        self.cql_temperature = cql_temperature
        self.cql_n_actions = cql_n_actions
        self.backup_entropy = backup_entropy
        self.normalize_observations = normalize_observations
        self.reward_scale = float(reward_scale)
        self.reward_bias = float(reward_bias)
        if _init_setup_model:
            self._setup_model()

    def _setup_model(self) -> None:
        if not isinstance(self.observation_space, spaces.Box):
            raise TypeError(
                f"CQLSAC needs a Box observation space, got {self.observation_space}; "
                "flatten Dict observations first (gymnasium.wrappers.FlattenObservation)"
            )
        super()._setup_model()
        for _, optimizer, schedule in self._optimizers():
            update_learning_rate(optimizer, schedule(1.0))

    def _optimizers(self) -> list[tuple[str, th.optim.Optimizer, Schedule]]:
        """Each optimiser, named, with its learning-rate schedule: actor, critics, entropy coefficient."""
        found: list[tuple[str, th.optim.Optimizer, Schedule]] = [
            ("policy", self.actor.optimizer, self.policy_lr_schedule),
            ("critic", self.critic.optimizer, self.critic_lr_schedule),
        ]
        if self.ent_coef_optimizer is not None:  # only when the coefficient is learned
            found.append(("ent_coef", self.ent_coef_optimizer, self.ent_coef_lr_schedule))
        return found

    def _update_learning_rate(self, optimizers: list[th.optim.Optimizer] | th.optim.Optimizer) -> None:
        """Set every optimiser's rate from its own schedule (SB3 would give all of ``optimizers`` one)."""
        progress = self._current_progress_remaining
        for name, optimizer, schedule in self._optimizers():
            update_learning_rate(optimizer, schedule(progress))
            self.logger.record(f"train/{name}_lr", schedule(progress))

    def sample_cql_actions(self, observations: th.Tensor, next_observations: th.Tensor) -> CQLActions:
        """Draw the penalty's ``N`` uniform and ``N`` + ``N`` policy actions per state (no gradient)."""
        n = self.cql_n_actions
        batch = observations.shape[0]
        action_dim = self.actor.action_dist.action_dim
        with th.no_grad():
            random = th.empty(batch * n, action_dim, device=self.device).uniform_(-1, 1)
            # One actor pass for the states and the next states (each row draws its own action).
            states = th.cat([observations, next_observations]).repeat_interleave(n, dim=0)
            actions, log_prob = self.actor.action_log_prob(states)
        policy, next_policy = actions.split(batch * n)
        policy_log_prob, next_log_prob = log_prob.view(2, batch, n)
        return CQLActions(random, policy, policy_log_prob, next_policy, next_log_prob)

    def critic_values(
        self, observations: th.Tensor, actions: th.Tensor, cql_actions: CQLActions | None
    ) -> tuple[list[th.Tensor], list[th.Tensor]]:
        """Each critic's Q of the dataset actions ``(B, 1)`` and, with ``cql_actions``, its CQL penalty.

        One forward pass per critic values the dataset actions and the ``3 N`` sampled ones together.
        """
        if cql_actions is None:
            return list(self.critic(observations, actions)), []
        batch, n = observations.shape[0], self.cql_n_actions
        repeated = observations.repeat_interleave(n, dim=0)
        all_obs = th.cat([observations, repeated, repeated, repeated])
        all_actions = th.cat([actions, cql_actions.random, cql_actions.policy, cql_actions.next_policy])
        q_data, penalties = [], []
        for q in self.critic(all_obs, all_actions):
            data, sampled = q[:batch], q[batch:].view(3, batch, n)
            q_data.append(data)
            penalties.append(
                cql_penalty(data, sampled[0], sampled[1], sampled[2], cql_actions, self.cql_temperature)
            )
        return q_data, penalties

    def td_target(
        self,
        rewards: th.Tensor,
        next_observations: th.Tensor,
        dones: th.Tensor,
        ent_coef: th.Tensor,
        discounts: th.Tensor | float | None = None,
    ) -> th.Tensor:
        """``r' + gamma (1 - done) (min_i Q'_i(s', a') [- ent_coef log pi(a'|s')])``, ``a' ~ pi(.|s')``.

        ``r' = reward_scale * r + reward_bias``.

        The entropy term is there only with ``backup_entropy``; ``dones`` is 1 only where the
        episode terminated (a truncated transition bootstraps).
        """
        with th.no_grad():
            next_actions, next_log_prob = self.actor.action_log_prob(next_observations)
            next_q = th.cat(self.critic_target(next_observations, next_actions), dim=1)
            next_q, _ = th.min(next_q, dim=1, keepdim=True)
            if self.backup_entropy:
                next_q = next_q - ent_coef * next_log_prob.reshape(-1, 1)
            gamma = self.gamma if discounts is None else discounts
            rewards = self.reward_scale * rewards + self.reward_bias
            return rewards + (1 - dones) * gamma * next_q

    def train(self, gradient_steps: int, batch_size: int = 32) -> None:
        self.policy.set_training_mode(True)
        self._update_learning_rate([optimizer for _, optimizer, _ in self._optimizers()])
        names = ("critic_loss", "td_loss", "cql_penalty", "q_data", "actor_loss", "ent_coef", "ent_coef_loss")
        logs: dict[str, list[float]] = {name: [] for name in names}
        use_cql = self.cql_alpha > 0
        for gradient_step in range(gradient_steps):
            data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)  # type: ignore[union-attr]
            if self.use_sde:
                self.actor.reset_noise()

            # Entropy coefficient, as SAC: log_ent_coef alone follows this loss.
            actions_pi, log_prob = self.actor.action_log_prob(data.observations)
            log_prob = log_prob.reshape(-1, 1)
            if self.ent_coef_optimizer is not None and self.log_ent_coef is not None:
                ent_coef = th.exp(self.log_ent_coef.detach())
                assert isinstance(self.target_entropy, float)
                ent_coef_loss = -(self.log_ent_coef * (log_prob + self.target_entropy).detach()).mean()
                self.ent_coef_optimizer.zero_grad()
                ent_coef_loss.backward()
                self.ent_coef_optimizer.step()
                logs["ent_coef_loss"].append(ent_coef_loss.item())
            else:
                ent_coef = self.ent_coef_tensor
            logs["ent_coef"].append(ent_coef.item())

            # Critics: TD loss plus cql_alpha times each critic's penalty.
            target = self.td_target(
                data.rewards, data.next_observations, data.dones, ent_coef, data.discounts
            )
            cql_actions = (
                self.sample_cql_actions(data.observations, data.next_observations) if use_cql else None
            )
            q_data, penalties = self.critic_values(data.observations, data.actions, cql_actions)
            td_loss = 0.5 * sum(F.mse_loss(q, target) for q in q_data)
            critic_loss = td_loss + self.cql_alpha * sum(penalties) if use_cql else td_loss
            assert isinstance(critic_loss, th.Tensor) and isinstance(td_loss, th.Tensor)
            self.critic.optimizer.zero_grad()
            critic_loss.backward()
            self.critic.optimizer.step()
            logs["critic_loss"].append(critic_loss.item())
            logs["td_loss"].append(td_loss.item())
            logs["q_data"].append(th.cat(q_data, dim=1).mean().item())
            if use_cql:
                logs["cql_penalty"].append(th.stack(penalties).mean().item())

            # Actor, on the critics just updated (as SAC).
            min_q_pi, _ = th.min(
                th.cat(self.critic(data.observations, actions_pi), dim=1), dim=1, keepdim=True
            )
            actor_loss = (ent_coef * log_prob - min_q_pi).mean()
            self.actor.optimizer.zero_grad()
            actor_loss.backward()
            self.actor.optimizer.step()
            logs["actor_loss"].append(actor_loss.item())

            if gradient_step % self.target_update_interval == 0:
                polyak_update(self.critic.parameters(), self.critic_target.parameters(), self.tau)
                polyak_update(self.batch_norm_stats, self.batch_norm_stats_target, 1.0)

        self._n_updates += gradient_steps
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        for name, values in logs.items():
            if values:
                self.logger.record(f"train/{name}", float(np.mean(values)))


def make_cql_sac(
    hyperparams: dict[str, Any], env: gym.Env | GymEnv, seed: int, cql: bool = True, **kwargs: Any
) -> CQLSAC:
    """A :class:`CQLSAC` from a ``baselines/hyperparams/cql_sac.toml`` entry; ``cql=False`` gives SAC offline.

    ``net_arch`` goes to the policy; the ``bc`` table (behaviour cloning's settings) is left out;
    ``kwargs`` override the file.
    """
    hp = {k: v for k, v in hyperparams.items() if k != "bc"}
    net_arch = hp.pop("net_arch", STUDY_NET_ARCH)
    if not cql:
        hp["cql_alpha"] = 0.0
    hp.update(kwargs)
    policy_kwargs = {"net_arch": list(net_arch), **hp.pop("policy_kwargs", {})}
    return CQLSAC("MlpPolicy", env, seed=seed, policy_kwargs=policy_kwargs, **hp)
