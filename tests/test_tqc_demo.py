"""DemoTQC: TQC + HER with demonstrations in the buffer and the Q-filtered cloning loss of Nair et al. 2018."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch as th

import hrc_bench  # noqa: F401
from hrc_bench.algos.tqc_demo import DemoEpisode, DemoTQC

TARGET = np.array([0.5, -0.5, 0.25, 1.0], dtype=np.float32)  # every demonstrated action


def _env() -> gym.Env:
    return gym.make("HRC/TeleopAssist-v0", control="agent", reward_type="sparse", terminate_on_success=False)


def _stack(observations: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    return {k: np.stack([o[k] for o in observations]) for k in observations[0]}


def _episodes(env: gym.Env, n: int = 2, steps: int = 20) -> list[DemoEpisode]:
    """Short episodes from real states, every action TARGET (a demonstrator with one answer)."""
    out = []
    for i in range(n):
        obs, _ = env.reset(seed=100 + i)
        rows: dict[str, list] = {"o": [], "n": [], "r": []}
        for _ in range(steps):
            nxt, reward, *_ = env.step(TARGET)
            rows["o"].append(obs)
            rows["n"].append(nxt)
            rows["r"].append(reward)
            obs = nxt
        ends = np.zeros(steps, bool)
        ends[-1] = True
        out.append(DemoEpisode(_stack(rows["o"]), _stack(rows["n"]), np.tile(TARGET, (steps, 1)), np.array(rows["r"]),
                               np.zeros(steps, bool), ends))  # fmt: skip
    return out


def _model(env: gym.Env, **kwargs) -> DemoTQC:
    from stable_baselines3 import HerReplayBuffer

    return DemoTQC(
        "MultiInputPolicy", env, replay_buffer_class=HerReplayBuffer, buffer_size=2000, learning_starts=0,
        batch_size=32, policy_kwargs={"net_arch": [32, 32], "n_critics": 1, "n_quantiles": 5}, seed=0,
        device="cpu", learning_rate=3e-3, **kwargs,
    )  # fmt: skip


class _Critic(th.nn.Module):
    """A rigged critic of ``(B, 1, 1)`` quantiles: prefers TARGET (``demo``) or the actor's own action."""

    def __init__(self, actor: th.nn.Module, prefer: str) -> None:
        super().__init__()
        self.actor, self.prefer = actor, prefer

    def forward(self, obs, actions):
        if self.prefer == "demo":
            best = th.as_tensor(TARGET).expand_as(actions)
        else:
            with th.no_grad():
                best = self.actor(obs, deterministic=True)
        return -((actions - best) ** 2).sum(dim=1).reshape(-1, 1, 1)


def _distance(model: DemoTQC) -> float:
    assert model.demo_observations is not None
    obs = {k: th.as_tensor(v) for k, v in model.demo_observations.items()}
    with th.no_grad():
        return float(((model.actor(obs, deterministic=True) - th.as_tensor(TARGET)) ** 2).sum(dim=1).mean())


def test_demonstrations_go_into_the_her_buffer_and_are_kept_for_cloning() -> None:
    env = _env()
    model = _model(env)
    episodes = _episodes(env)
    assert model.add_demonstrations(episodes) == 40
    assert model.replay_buffer is not None and model.replay_buffer.size() == 40
    assert model.demo_actions is not None and model.demo_actions.shape == (40, 4)
    np.testing.assert_allclose(model.demo_actions, np.tile(TARGET, (40, 1)))  # the action space is [-1, 1]
    sample = model.replay_buffer.sample(16)  # HER relabels the demonstrations like any episode
    assert sample.observations["desired_goal"].shape == (16, 3)


@pytest.mark.parametrize("prefer", ["demo", None])
def test_cloning_pulls_the_policy_to_the_demonstrations(prefer: str | None) -> None:
    """With the filter on and a critic that rates the demonstrated action higher, or with no filter."""
    env = _env()
    model = _model(env, q_filter=prefer is not None)
    model.add_demonstrations(_episodes(env))
    if prefer:
        model.critic = _Critic(model.actor, prefer)
    before = _distance(model)
    fractions = [model.cloning_step()[1] for _ in range(150)]
    assert _distance(model) < 0.1 * before
    assert fractions[0] == 1.0


def test_the_q_filter_drops_cloning_where_the_critic_prefers_the_policy() -> None:
    env = _env()
    model = _model(env)
    model.add_demonstrations(_episodes(env))
    model.critic = _Critic(model.actor, "policy")
    weights = [p.detach().clone() for p in model.actor.parameters()]
    for _ in range(20):
        loss, kept = model.cloning_step()
        assert kept == 0.0 and loss == 0.0
    assert all(th.equal(a, b) for a, b in zip(weights, model.actor.parameters(), strict=True))


def test_learning_runs_tqc_and_cloning_and_logs_both() -> None:
    from stable_baselines3.common.logger import configure

    env = _env()
    model = _model(env)
    model.add_demonstrations(_episodes(env))
    model.set_logger(configure(None, []))
    model.learn(60)  # less than an episode: nothing is dumped yet, the last values are there
    logged = model.logger.name_to_value
    assert {"train/bc_loss", "train/q_filter_pass", "train/critic_loss", "train/actor_loss"} <= set(logged)
    assert 0.0 <= logged["train/q_filter_pass"] <= 1.0


def test_save_and_load_keep_the_demonstrations(tmp_path: Path) -> None:
    env = _env()
    model = _model(env, demo_weight=0.5, demo_batch_size=7)
    model.add_demonstrations(_episodes(env, n=1))
    model.save(tmp_path / "model.zip")
    loaded = DemoTQC.load(tmp_path / "model.zip", env=env, device="cpu")
    assert (loaded.demo_weight, loaded.demo_batch_size, loaded.q_filter) == (0.5, 7, True)
    assert loaded.demo_actions is not None and model.demo_actions is not None
    np.testing.assert_array_equal(loaded.demo_actions, model.demo_actions)


@pytest.mark.parametrize(("kwargs", "message"), [({"demo_weight": -1.0}, "demo_weight"),
                                                 ({"demo_batch_size": 0}, "demo_batch_size")])  # fmt: skip
def test_bad_settings_are_refused(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        _model(_env(), **kwargs)


def test_the_guidances_demonstrations_are_successful_and_reproducible() -> None:
    from hrc_bench.teleop_assist.driver import demonstrations
    from hrc_bench.training.hyperparams import load_hyperparams

    task = "HRC/TeleopAssistPickPlace-v0"
    hp = load_hyperparams("tqc_her", task)
    a, b = demonstrations(task, hp, 2, seed=0), demonstrations(task, hp, 2, seed=0)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x.actions, y.actions)
        assert x.truncations[-1] or x.terminations[-1]
        assert x.rewards[-1] == 0.0  # sparse: 0 once the cube is at the target, -1 before
        assert np.all(np.abs(x.actions) <= 1.0)
    other = demonstrations(task, hp, 1, seed=1)[0]
    assert not np.array_equal(other.observations["desired_goal"][0], a[0].observations["desired_goal"][0])
