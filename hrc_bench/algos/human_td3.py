"""TD3 with a human helper in the loop: the Hu-bot study's Setup II-a, as an SB3 subclass.

While a person helps (the env's ``info["human"]["takeover"]`` is true on steps they drove),
four things change from plain TD3 (Section 4.3.2 of the study):

1. no exploration noise (``action_noise=None``): a wandering policy confuses the helper;
2. the replay buffer receives the person's state-action pairs, not the policy's, on the steps
   they drove (the env executed the person's command; ``info["human"]["action"]``);
3. a human reward ``h`` (0.1) replaces negative rewards on steps the person drove, and is added
   to positive rewards on every step;
4. the buffer holds only the last ``k`` transitions (k = 200, the episode length), and the batch
   is ``k`` too: each transition lives ``k`` steps, so the helper's mistakes do not linger.

``HumanTD3.help_settings()`` gives the constructor arguments for 1 and 4; 2 and 3 happen in
:meth:`HumanTD3._store_transition`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3 import TD3
from stable_baselines3.common.buffers import ReplayBuffer

HUMAN_REWARD = 0.1


def shape_reward(reward: float, human_acted: bool, h: float = HUMAN_REWARD) -> float:
    """The study's reward during help: h replaces a negative reward the person caused; h is added to positive ones."""
    if reward > 0:
        return reward + h
    if reward < 0 and human_acted:
        return h
    return reward


class HumanTD3(TD3):
    """TD3 that learns from a joystick helper's interventions (Setup II-a)."""

    def __init__(self, *args: Any, human_reward: float = HUMAN_REWARD, **kwargs: Any) -> None:
        self.human_reward = human_reward
        self.human_steps = 0  # transitions stored with the person's action
        super().__init__(*args, **kwargs)

    @staticmethod
    def help_settings(episode_length: int = 200) -> dict[str, Any]:
        """Constructor arguments of the study's help phase: no noise, buffer = batch = k."""
        return {
            "action_noise": None,
            "buffer_size": episode_length,
            "batch_size": episode_length,
            "learning_starts": 0,
            "replay_buffer_class": ReplayBuffer,
        }

    def _store_transition(
        self,
        replay_buffer: ReplayBuffer,
        buffer_action: np.ndarray,
        new_obs: np.ndarray | dict[str, np.ndarray],
        reward: np.ndarray,
        dones: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        buffer_action = np.array(buffer_action, copy=True)
        reward = np.array(reward, dtype=np.float64, copy=True)
        for i, info in enumerate(infos):
            human = info.get("human") or {}
            acted = bool(human.get("takeover"))
            if acted:
                # The env ran the person's command: store it, scaled as SB3 stores actions.
                buffer_action[i] = self.policy.scale_action(np.asarray(human["action"], dtype=np.float32))
                self.human_steps += 1
            reward[i] = shape_reward(float(reward[i]), acted, self.human_reward)
        super()._store_transition(replay_buffer, buffer_action, new_obs, reward, dones, infos)
