"""Offline RL on SB3 models: a replay buffer filled from a Minari dataset, gradient steps without an env, BC.

- :func:`transitions_from_minari` / :func:`transitions_from_episodes`: episodes to flat transitions,
  never across an episode's end; checks the dataset's spaces (and env id) against the env's.
- :func:`fill_replay_buffer` / :func:`load_offline_data`: write them into an SB3 ``ReplayBuffer`` as
  SB3 would have stored them (actions scaled to ``[-1, 1]``; a terminated transition is a
  terminal, a truncated one bootstraps).
- :func:`train_offline`: ``model.train`` for a number of gradient steps, in epochs, never stepping
  the env; reseeded at every epoch from ``(seed, gradient steps done)``, so a run saved at an epoch's
  end (``model.save`` + ``model.save_replay_buffer``), loaded and continued has the same weights as
  one never interrupted. :func:`fine_tune` then goes on online through SB3's ``learn``.
- :class:`ObservationNormalizer` / :class:`NormalizedFlatten`: observations standardised by the
  offline data's mean and std (:func:`observation_statistics`), which :func:`load_offline_data`
  sets once the buffer is filled; they are buffers of the network, so a saved model normalises
  as it was trained. Grasping needs millimetre precision on inputs of centimetre scale.
- :class:`BehaviourCloning`: an MLP fit to the dataset actions (MSE or Gaussian max-likelihood),
  usable as ``policy(obs) -> action``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any, Literal, Protocol

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.utils import configure_logger, set_random_seed
from stable_baselines3.common.vec_env import VecEnv
from torch import nn
from tqdm.auto import tqdm

from hrc_bench.algos.demo_replay import Demonstrations
from hrc_bench.evaluation.seeding import epoch_seed

__all__ = [
    "BehaviourCloning",
    "Demonstrations",
    "NormalizedFlatten",
    "ObservationNormalizer",
    "check_spaces",
    "fill_replay_buffer",
    "fine_tune",
    "load_offline_data",
    "observation_statistics",
    "set_observation_statistics",
    "train_offline",
    "transitions_from_episodes",
    "transitions_from_minari",
]


class Episode(Protocol):
    """What an episode offers (Minari's ``EpisodeData`` and ``EpisodeBuffer`` do): ``T + 1`` observations."""

    observations: Any
    actions: Any
    rewards: Any
    terminations: Any
    truncations: Any


def check_spaces(
    observation_space: spaces.Space, action_space: spaces.Space, env: gym.Env | Any, what: str = "the dataset"
) -> None:
    """Raise ``ValueError`` unless ``env`` (an env or an SB3 model) has these observation and action spaces."""
    for kind, ours in (("observation", observation_space), ("action", action_space)):
        theirs = getattr(env, f"{kind}_space")
        if ours != theirs:
            raise ValueError(
                f"{what}'s {kind} space {ours} does not match the env's {theirs}; "
                "use a dataset built for this env (and env version)"
            )


def transitions_from_episodes(episodes: Iterable[Episode], limit: int | None = None) -> Demonstrations:
    """Flat transitions of (the first ``limit``) episodes, concatenated in order, none across two episodes.

    Episode ``k`` of length ``T`` gives ``T`` transitions ``(o_t, a_t, r_t, o_t+1, term_t, trunc_t)``
    from its ``T + 1`` observations; its last one ends it (terminated or truncated).
    """
    columns: dict[str, list[np.ndarray]] = {f: [] for f in Demonstrations._fields}
    for k, ep in enumerate(episodes):
        if limit is not None and k >= limit:
            break
        if isinstance(ep.observations, dict):
            raise TypeError(
                f"episode {k} has Dict observations; offline training needs Box observations "
                "(build the dataset with gymnasium.wrappers.FlattenObservation)"
            )
        obs = np.asarray(ep.observations)
        length = len(ep.actions)
        lengths = [len(ep.rewards), len(ep.terminations), len(ep.truncations)]
        if length == 0 or len(obs) != length + 1 or any(n != length for n in lengths):
            raise ValueError(
                f"episode {k} must have T >= 1 actions, rewards, terminations and truncations and T + 1 "
                f"observations; got {length} actions, {len(obs)} observations and lengths {lengths}"
            )
        columns["observations"].append(obs[:-1])
        columns["next_observations"].append(obs[1:])
        columns["actions"].append(np.asarray(ep.actions))
        columns["rewards"].append(np.asarray(ep.rewards, dtype=np.float32))
        terminations = np.asarray(ep.terminations, dtype=bool)
        truncations = np.asarray(ep.truncations, dtype=bool).copy()
        # An episode recorded unfinished still ends at its last step: it bootstraps, as a truncation.
        truncations[-1] |= not terminations[-1]
        columns["terminations"].append(terminations)
        columns["truncations"].append(truncations)
    if not columns["observations"]:
        raise ValueError("no episodes to learn from: the dataset is empty (or limit=0)")
    return Demonstrations(**{f: np.concatenate(v) for f, v in columns.items()})


def _env_id(env: gym.Env | Any) -> str | None:
    """The registered id of an env, of a vectorized env's first env, or of a model's env (None if unknown)."""
    if isinstance(env, BaseAlgorithm):
        env = env.get_env()
    if env is None:
        return None
    spec = env.get_attr("spec", indices=[0])[0] if isinstance(env, VecEnv) else getattr(env, "spec", None)
    return None if spec is None else spec.id


def transitions_from_minari(dataset: Any, env: gym.Env | Any, limit: int | None = None) -> Demonstrations:
    """The transitions of a Minari dataset, after checking it against ``env`` (an env or a model).

    Its spaces must be ``env``'s, and where both the dataset and ``env`` name a registered env,
    the same one (version included: a new version may change the dynamics, not the spaces).
    """
    if dataset.total_episodes == 0 or dataset.total_steps == 0:
        raise ValueError(f"dataset {dataset.id} is empty ({dataset.total_episodes} episodes); rebuild it")
    built_for = None if dataset.env_spec is None else dataset.env_spec.id
    ours = _env_id(env)
    if built_for is not None and ours is not None and built_for != ours:
        raise ValueError(
            f"dataset {dataset.id} was built for {built_for}, not {ours}; use (or build) a dataset for {ours}"
        )
    check_spaces(dataset.observation_space, dataset.action_space, env, f"dataset {dataset.id}")
    return transitions_from_episodes(dataset.iterate_episodes(), limit)


def observation_statistics(observations: np.ndarray, min_std: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Per-entry mean and std ``(obs_dim,)`` of ``(n, obs_dim)`` observations, as float32.

    An entry that never varies (std below ``min_std``) gets std 1: it is only centred.
    """
    obs = np.asarray(observations, dtype=np.float64).reshape(len(observations), -1)
    mean, std = obs.mean(axis=0), obs.std(axis=0)
    return mean.astype(np.float32), np.where(std < min_std, 1.0, std).astype(np.float32)


class ObservationNormalizer(nn.Module):
    """``clip((obs - mean) / std, -clip, clip)`` on flat observations; the identity until statistics are set.

    ``mean`` and ``std`` are buffers: they are saved and loaded with the network's state.
    """

    mean: th.Tensor
    std: th.Tensor

    def __init__(self, obs_dim: int, clip: float = 10.0) -> None:
        super().__init__()
        self.clip = clip
        self.register_buffer("mean", th.zeros(obs_dim))
        self.register_buffer("std", th.ones(obs_dim))

    def set_statistics(self, mean: np.ndarray, std: np.ndarray) -> None:
        if mean.shape != self.mean.shape or std.shape != self.std.shape or np.any(std <= 0):
            raise ValueError(
                f"need a mean and a positive std of shape {tuple(self.mean.shape)}, got {mean.shape} and {std.shape}"
            )
        self.mean.copy_(th.as_tensor(mean))
        self.std.copy_(th.as_tensor(std))

    def forward(self, observations: th.Tensor) -> th.Tensor:
        return ((observations - self.mean) / self.std).clamp(-self.clip, self.clip)


class NormalizedFlatten(BaseFeaturesExtractor):
    """SB3's ``FlattenExtractor`` followed by an :class:`ObservationNormalizer` (for ``features_extractor_class``)."""

    def __init__(self, observation_space: spaces.Space, clip: float = 10.0) -> None:
        assert observation_space.shape is not None
        n = int(np.prod(observation_space.shape))
        super().__init__(observation_space, features_dim=n)
        self.flatten = nn.Flatten()
        self.normalizer = ObservationNormalizer(n, clip)

    def forward(self, observations: th.Tensor) -> th.Tensor:
        return self.normalizer(self.flatten(observations))


def set_observation_statistics(module: nn.Module, mean: np.ndarray, std: np.ndarray) -> int:
    """Set the statistics of every :class:`ObservationNormalizer` in ``module``; returns how many."""
    normalizers = [m for m in module.modules() if isinstance(m, ObservationNormalizer)]
    for normalizer in normalizers:
        normalizer.set_statistics(mean, std)
    return len(normalizers)


def _as_transitions(data: Demonstrations | dict[str, np.ndarray] | Sequence[np.ndarray]) -> Demonstrations:
    if isinstance(data, Demonstrations):
        return data
    if isinstance(data, dict):
        missing = set(Demonstrations._fields) - set(data)
        if missing:
            raise ValueError(
                f"transition arrays lack {sorted(missing)}; need {', '.join(Demonstrations._fields)}"
            )
        return Demonstrations(**{f: data[f] for f in Demonstrations._fields})
    return Demonstrations(*data)


def scale_actions(actions: np.ndarray, action_space: spaces.Box) -> np.ndarray:
    """Env actions to SB3's stored scale ``[-1, 1]`` (clipped there, as a tanh policy's are)."""
    low, high = action_space.low, action_space.high
    return np.clip(2.0 * (actions - low) / (high - low) - 1.0, -1.0, 1.0)


def fill_replay_buffer(
    buffer: ReplayBuffer, transitions: Demonstrations | dict[str, np.ndarray], offset: int = 0
) -> int:
    """Write transitions into ``buffer`` from row ``offset`` as SB3's off-policy algorithms store theirs.

    Box actions are scaled to ``[-1, 1]``. A terminated transition is a terminal (``dones`` 1, no
    bootstrap); a truncated one bootstraps (``timeouts`` 1, or ``dones`` 0 without
    ``handle_timeout_termination``). Rows after the last are left for online data. Returns the
    number of transitions stored.
    """
    t = _as_transitions(transitions)
    if buffer.n_envs != 1 or buffer.optimize_memory_usage:
        raise ValueError(
            f"offline data needs a buffer for one env without optimize_memory_usage, got n_envs={buffer.n_envs}, "
            f"optimize_memory_usage={buffer.optimize_memory_usage}"
        )
    n = len(t.observations)
    lengths = [len(a) for a in t]
    if n == 0 or any(m != n for m in lengths):
        raise ValueError(
            f"need n >= 1 transitions in every array ({', '.join(Demonstrations._fields)}), got lengths {lengths}"
        )
    obs, next_obs = np.asarray(t.observations), np.asarray(t.next_observations)
    actions = np.asarray(t.actions, dtype=np.float64).reshape(n, -1)
    if (
        obs.shape[1:] != buffer.obs_shape
        or next_obs.shape[1:] != buffer.obs_shape
        or actions.shape[1] != buffer.action_dim
    ):
        raise ValueError(
            f"transitions have observations {obs.shape[1:]} and actions ({actions.shape[1]},), the buffer "
            f"{buffer.obs_shape} and ({buffer.action_dim},); use data built for this env"
        )
    if offset + n > buffer.buffer_size:
        raise ValueError(
            f"{n} transitions do not fit a buffer of {buffer.buffer_size} from row {offset}; raise buffer_size"
        )
    if isinstance(buffer.action_space, spaces.Box):
        actions = scale_actions(actions, buffer.action_space)
    terminated = np.asarray(t.terminations, dtype=bool).reshape(n)
    truncated = np.asarray(t.truncations, dtype=bool).reshape(n) & ~terminated
    rows = slice(offset, offset + n)
    buffer.observations[rows, 0] = obs
    buffer.next_observations[rows, 0] = next_obs
    buffer.actions[rows, 0] = actions
    buffer.rewards[rows, 0] = np.asarray(t.rewards, dtype=np.float32).reshape(n)
    if buffer.handle_timeout_termination:
        buffer.dones[rows, 0] = terminated | truncated
        buffer.timeouts[rows, 0] = truncated
    else:
        buffer.dones[rows, 0] = terminated
    buffer.pos = (offset + n) % buffer.buffer_size
    buffer.full = buffer.full or offset + n == buffer.buffer_size
    return n


def load_offline_data(
    model: OffPolicyAlgorithm,
    data: Any,
    extra_capacity: int = 0,
    limit: int | None = None,
) -> int:
    """Give ``model`` a fresh replay buffer holding ``data``: a Minari dataset or transition arrays.

    The buffer holds the data plus ``extra_capacity`` rows for online fine-tuning (after which
    new transitions overwrite the oldest). A dataset's spaces must match the model's. Where the
    policy normalises observations (:class:`NormalizedFlatten`, in the actor, the critics and the
    target critics alike), their statistics are set from the data's observations. Returns the
    number of transitions stored.
    """
    if hasattr(data, "iterate_episodes"):
        transitions = transitions_from_minari(data, model, limit)
    else:
        transitions = _as_transitions(data)
        if limit is not None:
            raise ValueError(
                "limit counts episodes; it applies to a Minari dataset, not to transition arrays"
            )
    n = len(transitions.observations)
    if n == 0:
        raise ValueError("no transitions to learn from: the data is empty")
    model.buffer_size = n + extra_capacity
    model.replay_buffer = ReplayBuffer(
        model.buffer_size,
        model.observation_space,
        model.action_space,
        device=model.device,
        n_envs=1,
        handle_timeout_termination=True,
    )
    stored = fill_replay_buffer(model.replay_buffer, transitions)
    set_observation_statistics(model.policy, *observation_statistics(transitions.observations))
    return stored


def train_offline(
    model: OffPolicyAlgorithm,
    gradient_steps: int,
    buffer: ReplayBuffer | None = None,
    batch_size: int | None = None,
    epoch_length: int = 1000,
    on_epoch: Callable[[OffPolicyAlgorithm, int], bool | None] | None = None,
    total_gradient_steps: int | None = None,
    progress_bar: bool = False,
) -> OffPolicyAlgorithm:
    """Run ``gradient_steps`` updates of ``model.train`` on its replay buffer (or ``buffer``); no env step.

    Updates run in epochs of ``epoch_length`` (the last one may be shorter); before each the
    global generators (numpy, torch, random) are reseeded from ``(model.seed, gradient steps done)``,
    which makes a run resumed from an epoch's end identical to an uninterrupted one. After each epoch
    the logger dumps and ``on_epoch(model, gradient steps done)`` runs (e.g. an evaluation); it stops
    training by returning False. Learning-rate schedules see the progress
    ``1 - done / total_gradient_steps`` (default: the steps done at the start plus ``gradient_steps``).
    """
    if gradient_steps < 0 or epoch_length < 1:
        raise ValueError(
            f"need gradient_steps >= 0 and epoch_length >= 1, got {gradient_steps}, {epoch_length}"
        )
    if buffer is not None:
        model.replay_buffer = buffer
    if model.replay_buffer is None or model.replay_buffer.size() == 0:
        raise ValueError("the replay buffer is empty; fill it first with load_offline_data(model, dataset)")
    if not hasattr(model, "_logger"):
        # train() records to the logger, which learn() would otherwise set up first. Without
        # tensorboard it keeps the records in memory: SB3's default would make an empty folder
        # under /tmp for every run.
        if model.tensorboard_log is None:
            model.set_logger(Logger(folder=None, output_formats=[]))
        else:
            model.set_logger(configure_logger(model.verbose, model.tensorboard_log, "offline"))
    batch_size = model.batch_size if batch_size is None else batch_size
    start = model._n_updates
    total = start + gradient_steps if total_gradient_steps is None else total_gradient_steps
    done = 0
    with tqdm(total=gradient_steps, desc="offline", unit="step", disable=not progress_bar) as bar:
        while done < gradient_steps:
            chunk = min(epoch_length, gradient_steps - done)
            set_random_seed(epoch_seed(model.seed, model._n_updates), using_cuda=model.device.type == "cuda")
            model._current_progress_remaining = max(0.0, 1.0 - model._n_updates / max(total, 1))
            model.train(gradient_steps=chunk, batch_size=batch_size)
            done += chunk
            bar.update(chunk)
            model.logger.record("offline/gradient_steps", model._n_updates)
            model.logger.dump(step=model._n_updates)
            if on_epoch is not None and on_epoch(model, model._n_updates) is False:
                break
    return model


def fine_tune(model: OffPolicyAlgorithm, total_timesteps: int, **learn_kwargs: Any) -> OffPolicyAlgorithm:
    """Go on online with SB3's ``learn`` from the offline data in the buffer: training starts at once."""
    if model.env is None:
        raise ValueError("fine_tune needs the model's env: pass env= to the model or model.set_env(env)")
    model.learning_starts = 0
    learn_kwargs.setdefault("reset_num_timesteps", False)
    return model.learn(total_timesteps, **learn_kwargs)


class _BCNetwork(nn.Module):
    """Observation -> action scaled to ``[-1, 1]`` (tanh), and with ``gaussian`` a log std per action."""

    def __init__(
        self, obs_dim: int, act_dim: int, net_arch: Sequence[int], gaussian: bool, normalize: bool
    ) -> None:
        super().__init__()
        self.normalizer = ObservationNormalizer(obs_dim) if normalize else nn.Identity()
        layers: list[nn.Module] = []
        for n_in, n_out in zip((obs_dim, *net_arch), net_arch, strict=False):
            layers += [nn.Linear(n_in, n_out), nn.ReLU()]
        self.body = nn.Sequential(*layers)
        last = net_arch[-1] if net_arch else obs_dim
        self.mean = nn.Linear(last, act_dim)
        self.log_std = nn.Linear(last, act_dim) if gaussian else None

    def forward(self, observations: th.Tensor) -> tuple[th.Tensor, th.Tensor | None]:
        features = self.body(self.normalizer(observations.flatten(1)))
        log_std = None if self.log_std is None else self.log_std(features).clamp(-5.0, 2.0)
        return th.tanh(self.mean(features)), log_std


class BehaviourCloning:
    """An MLP policy fit to dataset actions: ``policy(obs) -> action`` in the env's units (deterministic).

    The network predicts actions scaled to ``[-1, 1]`` through a tanh; ``loss="mse"`` fits them by
    mean squared error, ``loss="nll"`` fits a diagonal Gaussian around them by maximum likelihood
    (its mean is the action). It trains on the same replay buffer as the offline RL agents; with
    ``normalize`` its input is standardised by the buffer's observation statistics, set at the
    first :meth:`fit` and saved with the weights.

    :param observation_space: a Box
    :param action_space: a bounded Box
    :param net_arch: hidden layer sizes (ReLU)
    :param loss: ``"mse"`` or ``"nll"``
    :param normalize: standardise observations by the training data's mean and std
    :param seed: seeds the initial weights (the global generators are untouched)
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        net_arch: Sequence[int] = (256, 256, 256),
        loss: Literal["mse", "nll"] = "mse",
        seed: int = 0,
        normalize: bool = True,
    ) -> None:
        if not isinstance(observation_space, spaces.Box) or not isinstance(action_space, spaces.Box):
            raise TypeError(f"BehaviourCloning needs Box spaces, got {observation_space} and {action_space}")
        if not np.all(np.isfinite(action_space.low) & np.isfinite(action_space.high)):
            raise ValueError(f"BehaviourCloning needs a bounded action space, got {action_space}")
        if loss not in ("mse", "nll"):
            raise ValueError(f"loss must be 'mse' or 'nll', got {loss!r}")
        self.observation_space, self.action_space = observation_space, action_space
        self.net_arch, self.loss, self.normalize = tuple(net_arch), loss, normalize
        with th.random.fork_rng():
            th.manual_seed(seed)
            self.network = _BCNetwork(
                int(np.prod(observation_space.shape)),
                int(np.prod(action_space.shape)),
                net_arch,
                loss == "nll",
                normalize,
            )
        self.network.eval()
        self.gradient_steps = 0

    def loss_on(self, observations: th.Tensor, actions: th.Tensor) -> th.Tensor:
        """The training loss on a batch of observations and actions scaled to ``[-1, 1]``."""
        mean, log_std = self.network(observations)
        if log_std is None:
            return ((mean - actions) ** 2).mean()
        return -th.distributions.Normal(mean, log_std.exp()).log_prob(actions).sum(dim=1).mean()

    def fit(
        self,
        buffer: ReplayBuffer,
        gradient_steps: int,
        batch_size: int = 256,
        learning_rate: float = 1e-3,
        seed: int = 0,
        progress_bar: bool = False,
    ) -> list[float]:
        """Adam on the buffer's (observation, stored action) pairs; returns the loss of every step.

        Batches are drawn by a generator seeded with ``seed``; the global generators are untouched.
        The first fit sets the observation statistics (with ``normalize``) from the buffer.
        """
        n = buffer.size()
        if n == 0:
            raise ValueError(
                "the replay buffer is empty; fill it first with load_offline_data or fill_replay_buffer"
            )
        check_spaces(buffer.observation_space, buffer.action_space, self, "the replay buffer")
        observations = th.as_tensor(buffer.observations[:n, 0], dtype=th.float32)
        actions = th.as_tensor(buffer.actions[:n, 0], dtype=th.float32)
        if self.gradient_steps == 0:
            set_observation_statistics(self.network, *observation_statistics(buffer.observations[:n, 0]))
        generator = th.Generator().manual_seed(seed)
        optimizer = th.optim.Adam(self.network.parameters(), lr=learning_rate)
        losses = []
        self.network.train()
        for _ in tqdm(range(gradient_steps), desc="bc", disable=not progress_bar):
            rows = th.randint(n, (batch_size,), generator=generator)
            loss = self.loss_on(observations[rows], actions[rows])
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            losses.append(loss.item())
        self.network.eval()
        self.gradient_steps += gradient_steps
        return losses

    def predict(self, observation: np.ndarray, deterministic: bool = True) -> tuple[np.ndarray, None]:
        """SB3's ``predict``: the action in env units for one observation (or a batch), and no state."""
        assert isinstance(self.action_space, spaces.Box) and self.observation_space.shape is not None
        obs = np.asarray(observation, dtype=np.float32)
        single = obs.shape == self.observation_space.shape
        with th.no_grad():
            scaled, _ = self.network(th.as_tensor(obs.reshape(-1, *self.observation_space.shape)))
        low, high = self.action_space.low, self.action_space.high
        action = (low + 0.5 * (scaled.numpy() + 1.0) * (high - low)).astype(self.action_space.dtype)
        return (action[0] if single else action), None

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        return self.predict(observation)[0]

    def save(self, path: str | Path) -> None:
        """Weights and settings to one file; :meth:`load` restores them."""
        th.save(
            {
                "state_dict": self.network.state_dict(),
                "net_arch": self.net_arch,
                "loss": self.loss,
                "normalize": self.normalize,
                "gradient_steps": self.gradient_steps,
            },
            path,
        )

    @classmethod
    def load(
        cls, path: str | Path, observation_space: spaces.Space, action_space: spaces.Space
    ) -> BehaviourCloning:
        """A policy saved by :meth:`save`, for these spaces."""
        saved = th.load(path, weights_only=True)
        policy = cls(
            observation_space,
            action_space,
            saved["net_arch"],
            saved["loss"],
            normalize=saved.get("normalize", False),  # files saved before normalisation had none
        )
        policy.network.load_state_dict(saved["state_dict"])
        policy.gradient_steps = saved["gradient_steps"]
        return policy
