"""HumanTD3 (Setup II-a): the helper's actions and the human reward go to a short replay buffer."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

import hrc_bench  # noqa: F401
from hrc_bench.algos.human_td3 import HUMAN_REWARD, HumanTD3, shape_reward

TASK = "HRC/WarehouseCollect-v0"


@pytest.mark.parametrize(
    "reward, acted, expected",
    [
        (-0.1, True, HUMAN_REWARD),  # the person's "mistake" is not punished
        (-0.1, False, -0.1),  # the policy's is
        (0.3, False, 0.3 + HUMAN_REWARD),  # h is added to positive rewards on every step
        (100.3, True, 100.3 + HUMAN_REWARD),
        (0.0, True, 0.0),
    ],
)
def test_shape_reward(reward, acted, expected):
    assert shape_reward(reward, acted) == pytest.approx(expected)


class _Recorder(gym.Wrapper):
    """Keeps what the env reported each step, to compare with what the buffer stored."""

    def __init__(self, env):
        super().__init__(env)
        self.log = []

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.log.append(
            (reward, info["human"]["takeover"], info["human"]["action"], np.asarray(action).copy())
        )
        return obs, reward, terminated, truncated, info


def test_buffer_holds_the_helpers_actions_and_shaped_rewards():
    torch.manual_seed(0)
    env = _Recorder(gym.make(TASK, human="oracle"))
    settings = HumanTD3.help_settings(200)
    model = HumanTD3("MlpPolicy", env, seed=0, device="cpu", policy_kwargs={"net_arch": [16]}, **settings)
    # A policy that stops the robot: the helper must take over, and that is what gets stored.
    with torch.no_grad():
        for p in model.actor.parameters():
            p.zero_()
    model.learn(150)
    buf = model.replay_buffer
    assert buf.buffer_size == 200 and model.batch_size == 200 and model.action_noise is None
    n = buf.pos if not buf.full else buf.buffer_size
    stored_actions = model.policy.unscale_action(buf.actions[:n, 0])
    stored_rewards = buf.rewards[:n, 0]
    took = [t for t in env.log if t[1]]
    assert len(took) > 20 and model.human_steps == len(took)
    for (reward, acted, human_action, policy_action), a, r in zip(
        env.log, stored_actions, stored_rewards, strict=False
    ):
        if acted:
            assert a == pytest.approx(np.array(human_action, dtype=np.float32), abs=1e-6)
            assert not np.allclose(a, policy_action)
        else:
            assert a == pytest.approx(policy_action, abs=1e-6)
        assert r == pytest.approx(shape_reward(reward, acted), rel=1e-6, abs=1e-6)  # stored as float32


def test_buffer_keeps_only_the_last_episode_length():
    env = gym.make(TASK, human="oracle")
    model = HumanTD3(
        "MlpPolicy", env, seed=0, device="cpu", policy_kwargs={"net_arch": [16]}, **HumanTD3.help_settings(50)
    )
    model.learn(120)
    assert model.replay_buffer.full and model.replay_buffer.size() == 50
