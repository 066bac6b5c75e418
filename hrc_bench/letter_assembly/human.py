"""The oracle acceptor: the person of the letter-assembly study.

The person intends one product (a word). The robot offers one block at a time; the person
accepts it iff its letter is the next letter of the intended word (blocks with the same
letter are interchangeable), otherwise puts it back. Profiles add the established
simulated-teacher imperfections with explicit rates: mistaken feedback, impatience, and a
preference over products; and a person who changes their word midway (``changes-word-K``): once
K parts are assembled they want the rest of another product instead, which the observation (the
parts assembled) does not show; only the rejections do.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hrc_bench.humans.ranges import check_range, short_repr

MAX_IMPATIENCE = 50
"""The most rejections in a row a person waits for: the letter-assembly episode's 50 steps."""


@dataclass(frozen=True)
class OracleAcceptorProfile:
    """Parameters of a simulated person who accepts or rejects offered parts."""

    name: str
    """Profile name, as given to ``gym.make(..., human=name)``."""
    mistake_rate: float = 0.0
    """Probability that a response is wrong: a right part rejected or a wrong part accepted. In [0, 1]."""
    impatience: int | None = None
    """After this many rejections in a row the person fetches the next part themselves
    (counted as human effort); ``None`` never. An integer in [1, 50] (``MAX_IMPATIENCE``: the episode)."""
    preferred_product: str | None = None
    """The product the person chooses more often (``None``: all products equally often); upper case."""
    preference: float = 0.8
    """Probability of choosing ``preferred_product``; the rest is shared equally. In [0, 1]."""
    changes_word_at: int | None = None
    """Once this many parts are assembled, the person wants the rest of another product: the word
    becomes the first ``changes_word_at`` letters they intended and the rest of one of the other
    products, drawn among those whose remaining letters the free blocks can spell (no change if
    none can); ``None`` never. An integer in [1, 49] (below ``MAX_IMPATIENCE``)."""

    def __post_init__(self) -> None:
        check_range("mistake_rate", self.mistake_rate, 0.0, 1.0)
        if self.impatience is not None:
            check_range("impatience", self.impatience, 1, MAX_IMPATIENCE, integer=True, unit="rejections")
        check_range("preference", self.preference, 0.0, 1.0)
        if self.changes_word_at is not None:
            check_range(
                "changes_word_at", self.changes_word_at, 1, MAX_IMPATIENCE - 1, integer=True, unit="parts"
            )
        if self.preferred_product is not None and (
            not isinstance(self.preferred_product, str)
            or self.preferred_product != self.preferred_product.upper()
        ):
            raise ValueError(
                f"preferred_product must be an upper-case word, got {short_repr(self.preferred_product)}"
            )


class OracleAcceptor:
    """Maps what the person perceives (the offered letter, the letter they need) to accept/reject.

    The simulator owns no generator: the env passes its human stream, so the person's
    noise is reproducible from ``reset(seed=...)`` and independent of the world's.
    """

    def __init__(self, profile: OracleAcceptorProfile) -> None:
        self.profile = profile

    def product_probabilities(self, products: Sequence[str]) -> np.ndarray:
        """Probability of intending each product, in the order given."""
        n = len(products)
        preferred = self.profile.preferred_product
        if preferred is None:
            return np.full(n, 1.0 / n)
        if preferred not in products:
            raise ValueError(
                f"human profile {self.profile.name!r} prefers {preferred!r}, which is not one of the "
                f"task's products {list(products)}; pick a profile for these products"
            )
        if n == 1:
            return np.ones(1)
        probs = np.full(n, (1.0 - self.profile.preference) / (n - 1))
        probs[list(products).index(preferred)] = self.profile.preference
        return probs

    def choose_product(self, products: Sequence[str], rng: np.random.Generator) -> int:
        """Index of the product the person intends this episode."""
        return int(rng.choice(len(products), p=self.product_probabilities(products)))

    def respond(self, offered: str, needed: str, rng: np.random.Generator) -> tuple[bool, bool]:
        """Whether the person accepts ``offered`` when they need ``needed``, and whether that was a mistake."""
        right = offered == needed
        # One draw per response, always, so the human stream stays aligned across policies.
        mistake = bool(rng.random() < self.profile.mistake_rate)
        return right != mistake, mistake

    def change_draw(self, rng: np.random.Generator) -> float | None:
        """At reset: the uniform draw that later picks the new word (``None`` if the person never changes).

        Drawn at reset, whatever the policy does, so the human stream stays aligned across policies.
        """
        return None if self.profile.changes_word_at is None else float(rng.random())

    def changed_word(
        self, intended: str, products: Sequence[str], free_letters: str, draw: float
    ) -> str | None:
        """The word the person wants once ``changes_word_at`` parts are assembled, or ``None`` (no change).

        ``intended`` is the word they wanted until now, ``free_letters`` the letters of the unused
        blocks; the candidates are the other products longer than the assembly whose remaining letters
        the free blocks can spell, in the task's order, and ``draw`` (from :meth:`change_draw`) picks one.
        """
        k = self.profile.changes_word_at
        if k is None or k >= len(intended):
            return None
        free = Counter(free_letters)
        candidates = [w for w in products if w != intended and len(w) > k and not Counter(w[k:]) - free]
        if not candidates:
            return None
        return intended[:k] + candidates[min(int(draw * len(candidates)), len(candidates) - 1)][k:]

    def fetches_after(self, rejections_in_a_row: int) -> bool:
        """Whether the person gives up on the robot and fetches the next part themselves."""
        k = self.profile.impatience
        return k is not None and rejections_in_a_row >= k
