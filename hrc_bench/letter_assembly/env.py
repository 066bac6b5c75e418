"""HRC/LetterAssembly-v0: a cobot hands letter blocks to a person spelling a product word."""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from hrc_bench.envs.common import (
    NOT_STARTED,
    check_discrete_action,
    check_reset_options,
    episode_human_rng,
    episode_over,
    human_rng,
    short_repr,
)
from hrc_bench.letter_assembly.human import OracleAcceptor, OracleAcceptorProfile
from hrc_bench.letter_assembly.profiles import get_profile

DEFAULT_PRODUCTS = ("ROBOTICS", "MACHINES", "INFOTECH")
DEFAULT_BLOCKS = "ABCEFHIMNOORSTX"


def resolve_blocks(products: Sequence[str], blocks: str | None) -> str:
    """Check that ``blocks`` can spell every product; ``None`` or ``""`` gives the smallest such set."""
    if not isinstance(products, (list, tuple)) or not products:
        raise ValueError(f"products must be a non-empty list of words, got {short_repr(products)}")
    for word in products:
        if not isinstance(word, str) or not word.isalpha() or not word.isupper() or len(word) < 2:
            raise ValueError(
                f"each product must be an upper-case word of at least 2 letters, got {short_repr(word)}"
            )
    if len(set(products)) != len(products):
        raise ValueError(f"products must be distinct, got {short_repr(list(products))}")
    if blocks is None or (isinstance(blocks, str) and not blocks):
        need: Counter[str] = Counter()
        for word in products:
            need |= Counter(word)
        return "".join(sorted(need.elements()))
    if not isinstance(blocks, str) or not blocks.isalpha() or not blocks.isupper():
        raise ValueError(
            f"blocks must be a string of upper-case letters, one per block, got {short_repr(blocks)}"
        )
    have: Counter[str] = Counter(blocks)
    for word in products:
        letters: Counter[str] = Counter(str(word))
        missing = letters - have
        if missing:
            lack = ", ".join(f"{n} x {letter!r}" for letter, n in sorted(missing.items()))
            raise ValueError(
                f"the blocks {blocks!r} cannot spell product {word!r}: missing {lack}; "
                "add those blocks or pass blocks='' to derive them from the products"
            )
    return blocks


def check_action(action: Any, n: int) -> int:
    """The block index of an action, or a one-line error saying what was expected."""
    return check_discrete_action(action, n, kind="block index")


class LetterAssemblyEnv(gym.Env[np.ndarray, np.int64]):
    """

    ## Description
    A cobot helps a person assemble a product from letter blocks (the
    teaching-learning-prediction-collaboration study). Blocks lie in the workspace; the
    person intends one product (a word), takes its first part themselves, and the robot
    then predicts the next part and hands it over. The person accepts it or puts it back,
    and the robot offers again. Offering a block that is already used is nonsensical.
    An 8-letter word has a perfect return of 7.

    ## Action Space
    `Discrete(NA)`: the index of the block to offer, one per block (`NA = len(blocks)`, 15
    by default). Blocks with the same letter are interchangeable for the person.

    ## Observation Space
    `Box(0, 1, (LT, NA), float32)`: the one-hot sequence of the parts assembled so far; row
    `i` has a 1 in the column of the block placed `i`-th, rows past the assembly are zero.
    `LT` is the length of the longest product (8 by default).

    | Num | Observation | Min | Max |
    |-----|-------------|-----|-----|
    | (i, j) | block `j` was placed at position `i` | 0 | 1 |

    ## Rewards
    The person's feedback, one term per step, in `info["reward_<term>"]`:

    - `accept`: +1 when the offered part is accepted;
    - `reject`: -1 when it is put back;
    - `invalid`: -1 when the offered block is already used (no response from the person).

    ## Starting State
    The person draws a product (uniformly, or by the profile's preference; the reset option
    `product` fixes it) and places its first letter. The observation has one row set.

    ## Episode End
    - Termination: the word has as many parts as the product (done, possibly with a
      mistakenly accepted wrong part), or no free block has the letter the person needs
      (possible only after a mistaken acceptance).
    - Truncation: at `max_episode_steps` (50), set at registration.

    `step` after the termination (or before the first `reset`) raises `RuntimeError`: call
    `reset()`. A bad action raises a one-line `TypeError` (not an integer index) or
    `ValueError` (out of range); unknown reset options a `ValueError`.

    ## Human Model
    An oracle acceptor (`hrc_bench.letter_assembly.human`): accepts a part iff its letter is
    the next letter of the intended product. `mistake-p` gives the wrong response with
    probability p; `impatient-k` fetches the next part after k rejections in a row (human
    effort, `info["human"]["fetched"]`); `prefers-word[-p]` intends that word with
    probability p; `changes-word-k` changes their word once k parts are assembled: they want
    the rest of another product (drawn among those the free blocks can spell; none, no change),
    which the observation does not show (`info["human"]["product"]` does). The person's noise comes from a stream derived from the reset seed,
    separate from the world's. `info["human"]` holds the response this step.

    ## Safety
    No physical safety cost: the task is discrete. Invalid offers (already used blocks)
    are counted in `info["invalid_offers"]`.

    ## Arguments
    | Parameter | Type | Default | Description |
    |-----------|------|---------|-------------|
    | `products` | `list[str]` | `["ROBOTICS", "MACHINES", "INFOTECH"]` | the words the person may build |
    | `blocks` | `str` | `"ABCEFHIMNOORSTX"` | one letter per block; `""` derives the smallest set |
    | `human` | `str \\| OracleAcceptorProfile` | `"oracle"` | the simulated person's profile |

    ## Version History
    - v0: initial release.
    """

    metadata = {"render_modes": ["ansi"], "render_fps": 4}  # noqa: RUF012

    def __init__(
        self,
        products: Sequence[str] = DEFAULT_PRODUCTS,
        blocks: str | None = DEFAULT_BLOCKS,
        human: str | OracleAcceptorProfile = "oracle",
        render_mode: str | None = None,
    ) -> None:
        self.products = tuple(products) if isinstance(products, (list, tuple)) else products
        self.blocks = resolve_blocks(self.products, blocks)
        self.profile = get_profile(human)
        self.human = OracleAcceptor(self.profile)
        self._product_probs = self.human.product_probabilities(self.products)  # validates the preference
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}"
            )
        self.render_mode = render_mode

        self.n_blocks = len(self.blocks)
        self.max_len = max(len(w) for w in self.products)
        self.observation_space = spaces.Box(0.0, 1.0, (self.max_len, self.n_blocks), np.float32)
        self.action_space = spaces.Discrete(self.n_blocks)

        self._human_rng = human_rng(0)
        self._human_seeded = False
        self._obs = np.zeros((self.max_len, self.n_blocks), np.float32)
        self._used = [False] * self.n_blocks
        self._assembly: list[int] = []
        self._word = ""
        self._product = self.products[0]
        self._change_draw: float | None = None  # a changes-word person's draw, until the change
        self._rejections_in_a_row = 0
        self._ended = NOT_STARTED  # "" while an episode runs; else why step() is refused
        self._counts = {
            "rejections": 0,
            "invalid_offers": 0,
            "human_fetches": 0,
            "mistakes": 0,
            "wrong_accepted": 0,
        }

    # -- helpers -------------------------------------------------------------------------------------------

    def _free_block(self, letter: str) -> int | None:
        for i, b in enumerate(self.blocks):
            if b == letter and not self._used[i]:
                return i
        return None

    def _place(self, block: int) -> None:
        self._obs[len(self._assembly), block] = 1.0
        self._assembly.append(block)
        self._word += self.blocks[block]
        self._used[block] = True
        if self._change_draw is not None and len(self._assembly) == self.profile.changes_word_at:
            free = "".join(self.blocks[i] for i in self.free_blocks())
            changed = self.human.changed_word(self._product, self.products, free, self._change_draw)
            self._change_draw = None  # once an episode
            self._product = changed or self._product

    @property
    def word(self) -> str:
        """The letters assembled so far."""
        return self._word

    # What the person knows, for privileged policies (a scripted expert, a demonstrator):

    @property
    def product(self) -> str:
        """The word the person wants: the episode's product, or the changed word of a ``changes-word-K`` person."""
        return self._product

    @property
    def needed_letter(self) -> str:
        """The letter the person needs next."""
        return self._product[len(self._assembly)]

    def free_blocks(self, letter: str | None = None) -> list[int]:
        """Indices of the unused blocks (with ``letter``, if given), lowest first."""
        return [i for i, b in enumerate(self.blocks) if not self._used[i] and (letter is None or b == letter)]

    # -- gymnasium API -------------------------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        options = check_reset_options(options, ("product",))
        index = None
        if "product" in options:
            product = options["product"]
            if isinstance(product, (int, np.integer)) and not isinstance(product, (bool, np.bool_)):
                if 0 <= product < len(self.products):
                    index = int(product)
            elif isinstance(product, str) and product in self.products:
                index = self.products.index(product)
            if index is None:
                raise ValueError(
                    f"option product must be one of {list(self.products)} or its index, got {short_repr(product)}"
                )
        super().reset(seed=seed)
        self._human_rng = episode_human_rng(self, seed, self._human_rng if self._human_seeded else None)
        self._human_seeded = True

        if index is not None:
            # Draw anyway, so fixing the product leaves the rest of the human stream unchanged.
            self.human.choose_product(self.products, self._human_rng)
        else:
            index = self.human.choose_product(self.products, self._human_rng)
        self._product = self.products[index]
        self._change_draw = self.human.change_draw(self._human_rng)

        self._obs[:] = 0.0
        self._used = [False] * self.n_blocks
        self._assembly = []
        self._word = ""
        self._rejections_in_a_row = 0
        self._counts = dict.fromkeys(self._counts, 0)
        product = self._product
        first = self._free_block(product[0])
        assert first is not None  # resolve_blocks guarantees every product can be spelled
        self._place(first)  # a changes-word-1 person changes here
        self._ended = ""
        return self._obs.copy(), {"product": product, "word": self.word}

    def step(self, action: Any):
        if self._ended:
            raise episode_over(self._ended)
        block = check_action(action, self.n_blocks)
        needed = self._product[len(self._assembly)]
        accept = reject = invalid = 0.0
        response, mistake, fetched = "none", False, False
        if self._used[block]:
            invalid = -1.0
            self._counts["invalid_offers"] += 1
        else:
            accepted, mistake = self.human.respond(self.blocks[block], needed, self._human_rng)
            self._counts["mistakes"] += mistake
            self._counts["wrong_accepted"] += accepted and mistake
            if accepted:
                response = "accept"
                accept = 1.0
                self._rejections_in_a_row = 0
                self._place(block)
            else:
                response = "reject"
                reject = -1.0
                self._counts["rejections"] += 1
                self._rejections_in_a_row += 1
                if self.human.fetches_after(self._rejections_in_a_row):
                    own = self._free_block(needed)
                    if own is not None:
                        fetched = True
                        self._counts["human_fetches"] += 1
                        self._rejections_in_a_row = 0
                        self._place(own)

        complete = len(self._assembly) == len(self._product)
        # Only a wrong part accepted by mistake can use up a block a later letter needs.
        dead_end = (
            self._counts["wrong_accepted"] > 0
            and not complete
            and self._free_block(self._product[len(self._assembly)]) is None
        )
        terminated = complete or dead_end
        if terminated:
            self._ended = "terminated"
        word = self._word
        correct = complete and word == self._product
        info = {
            "reward_accept": accept,
            "reward_reject": reject,
            "reward_invalid": invalid,
            "is_success": correct and self._counts["rejections"] == 0 and self._counts["invalid_offers"] == 0,
            "human": {"response": response, "mistake": mistake, "fetched": fetched, "product": self._product},
            "word": word,
            "correct": correct,
            "dead_end": dead_end,
            **self._counts,
        }
        return self._obs.copy(), accept + reject + invalid, terminated, False, info

    def render(self) -> str | None:
        if self.render_mode != "ansi":
            return None
        free = "".join(b.lower() if u else b for b, u in zip(self.blocks, self._used, strict=True))
        return f"product {self._product}  assembled {self.word:<{self.max_len}}  blocks {free}"
