"""A native numpy vector env for HRC/LetterAssembly-v0: N episodes stepped as arrays.

``gymnasium.make_vec("HRC/LetterAssembly-v0", num_envs=1024, vectorization_mode="vector_entry_point")``.
Same dynamics, rewards and human model as :class:`LetterAssemblyEnv`; the person's noise
of all N envs comes from one human stream of the reset seed, so a vector rollout is
reproducible but not draw-for-draw equal to N single envs. Autoreset is gymnasium's
next-step mode: the step after an episode ends resets that env (reward 0).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector.utils import batch_space

from hrc_bench.letter_assembly.env import DEFAULT_BLOCKS, DEFAULT_PRODUCTS, human_rng, resolve_blocks
from hrc_bench.letter_assembly.human import OracleAcceptor, OracleAcceptorProfile
from hrc_bench.letter_assembly.profiles import get_profile


class LetterAssemblyVectorEnv(gym.vector.VectorEnv):
    """``num_envs`` letter-assembly episodes in numpy arrays. See :class:`LetterAssemblyEnv`."""

    metadata = {"autoreset_mode": gym.vector.AutoresetMode.NEXT_STEP}  # noqa: RUF012

    def __init__(
        self,
        num_envs: int = 1,
        products: Sequence[str] = DEFAULT_PRODUCTS,
        blocks: str | None = DEFAULT_BLOCKS,
        human: str | OracleAcceptorProfile = "oracle",
        max_episode_steps: int = 50,
    ) -> None:
        self.num_envs = num_envs
        self.products = tuple(products)
        self.blocks = resolve_blocks(self.products, blocks)
        self.profile = get_profile(human)
        self._human = OracleAcceptor(self.profile)
        self._product_probs = self._human.product_probabilities(self.products)
        self.max_episode_steps = max_episode_steps
        self.n_blocks = len(self.blocks)
        self.max_len = max(len(w) for w in self.products)

        self.single_observation_space = spaces.Box(0.0, 1.0, (self.max_len, self.n_blocks), np.float32)
        self.single_action_space = spaces.Discrete(self.n_blocks)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)

        letters = sorted(set(self.blocks))
        self._letters = letters
        code = self._code = {c: i for i, c in enumerate(letters)}
        self._block_letter = np.array([code[c] for c in self.blocks], np.int64)
        # Products as letter codes, padded with -1 (never matches a block).
        self._product_letters = np.full((len(self.products), self.max_len), -1, np.int64)
        for p, word in enumerate(self.products):
            self._product_letters[p, : len(word)] = [code[c] for c in word]
        self._product_len = np.array([len(w) for w in self.products], np.int64)

        n = num_envs
        self._obs = np.zeros((n, self.max_len, self.n_blocks), np.float32)
        self._used = np.zeros((n, self.n_blocks), bool)
        self._length = np.zeros(n, np.int64)
        self._product = np.zeros(n, np.int64)
        # The word each person wants, as letter codes padded with -1: the product's, or a changed word.
        self._target = np.full((n, self.max_len), -1, np.int64)
        self._target_len = np.zeros(n, np.int64)
        self._change_draw = np.full(n, np.nan)  # a changes-word person's draw, NaN once used (or never)
        self._in_a_row = np.zeros(n, np.int64)
        self._flawed = np.zeros(n, bool)
        self._steps = np.zeros(n, np.int64)
        self._autoreset = np.zeros(n, bool)
        self._rows = np.arange(n)
        self._human_rng = human_rng(0)

    def _first_free(self, rows: np.ndarray, letters: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """For each row, the first unused block with the given letter, and whether there is one."""
        match = (~self._used[rows]) & (self._block_letter[None, :] == letters[:, None])
        return match.argmax(axis=1), match.any(axis=1)

    def _place(self, rows: np.ndarray, blocks: np.ndarray) -> None:
        self._obs[rows, self._length[rows], blocks] = 1.0
        self._used[rows, blocks] = True
        self._length[rows] += 1
        k = self.profile.changes_word_at
        if k is not None:  # the single env's rule, row by row (a change happens once an episode)
            for row in rows[(self._length[rows] == k) & ~np.isnan(self._change_draw[rows])]:
                intended = "".join(self._letters[c] for c in self._target[row, : self._target_len[row]])
                free = "".join(b for b, used in zip(self.blocks, self._used[row], strict=True) if not used)
                changed = self._human.changed_word(intended, self.products, free, self._change_draw[row])
                self._change_draw[row] = np.nan
                if changed is not None:
                    self._target[row] = -1
                    self._target[row, : len(changed)] = [self._code[c] for c in changed]
                    self._target_len[row] = len(changed)

    def _reset_rows(self, rows: np.ndarray) -> None:
        if rows.size == 0:
            return
        self._product[rows] = self._human_rng.choice(
            len(self.products), size=rows.size, p=self._product_probs
        )
        self._target[rows] = self._product_letters[self._product[rows]]
        self._target_len[rows] = self._product_len[self._product[rows]]
        if self.profile.changes_word_at is not None:
            self._change_draw[rows] = self._human_rng.random(rows.size)
        self._obs[rows] = 0.0
        self._used[rows] = False
        self._length[rows] = 0
        self._in_a_row[rows] = 0
        self._flawed[rows] = False
        self._steps[rows] = 0
        first, _ = self._first_free(rows, self._target[rows, 0])
        self._place(rows, first)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self._human_rng = human_rng(seed)
        self._reset_rows(self._rows)
        self._autoreset[:] = False
        return self._obs.copy(), {}

    def step(self, actions: Any):
        actions = np.asarray(actions)
        if actions.shape != (self.num_envs,) or not np.issubdtype(actions.dtype, np.integer):
            raise ValueError(
                f"actions must be an integer array of shape ({self.num_envs},), got dtype {actions.dtype} "
                f"and shape {actions.shape}"
            )
        if actions.min() < 0 or actions.max() >= self.n_blocks:
            raise ValueError(
                f"actions must be block indices in [0, {self.n_blocks}), got {actions.min()}..{actions.max()}"
            )
        rows = self._rows
        done_before = self._autoreset
        live = ~done_before

        used = self._used[rows, actions]
        invalid = used & live
        valid = ~used & live
        needed = self._target[rows, np.minimum(self._length, self.max_len - 1)]
        right = self._block_letter[actions] == needed
        if self.profile.mistake_rate > 0:
            mistake = self._human_rng.random(self.num_envs) < self.profile.mistake_rate
            accepted = valid & (right != mistake)
            # a wrong part accepted by mistake can leave no block for a later letter (a dead end)
            self._flawed |= accepted & ~right
        else:
            accepted = valid & right
        rejected = valid & ~accepted
        rewards = accepted.astype(np.float64) - invalid - rejected

        self._place(rows[accepted], actions[accepted])
        self._in_a_row[accepted] = 0
        self._in_a_row += rejected
        if self.profile.impatience is not None:
            fetch_rows = rows[rejected & (self._in_a_row >= self.profile.impatience)]
            own, has = self._first_free(fetch_rows, needed[fetch_rows])
            self._place(fetch_rows[has], own[has])
            self._in_a_row[fetch_rows[has]] = 0

        self._steps += live
        terminated = live & (self._length == self._target_len)
        flawed = rows[self._flawed & ~terminated]
        if flawed.size:
            next_letter = self._target[flawed, self._length[flawed]]
            _, has_next = self._first_free(flawed, next_letter)
            terminated[flawed[~has_next]] = True
        truncated = live & ~terminated & (self._steps >= self.max_episode_steps)

        self._reset_rows(rows[done_before])
        self._autoreset = terminated | truncated
        return self._obs.copy(), rewards, terminated, truncated, {}
