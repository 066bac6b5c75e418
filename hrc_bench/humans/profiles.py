"""Named human profiles: what each task's profiles module shares, and the lookup by human kind.

Each task names its simulated person's profiles in a module of its own, given in its card as
``[humans] profiles = "module"`` (``hrc_bench.letter_assembly.profiles``, ...). The module has
``NAMES``, the named profiles the card's train and test sets are drawn from, and ``get(name)``,
which resolves a name of the documented forms (``mistake-0.1``, ``noisy-0.3``, ...) into a
profile or raises a one-line ``ValueError`` listing the known names. :func:`parameters` reads a
name against a module's patterns; :func:`profiles_module` finds a kind's module through the cards.
"""

from __future__ import annotations

import importlib
import re
from collections.abc import Callable
from types import ModuleType
from typing import Any

from hrc_bench.cards import all_cards
from hrc_bench.humans.ranges import short_repr

Patterns = list[tuple[re.Pattern[str], Callable[[re.Match[str]], dict[str, Any]]]]
"""A profile module's name forms: each pattern with the parameters a match of it sets."""


def parameters(human: str, patterns: Patterns) -> dict[str, Any] | None:
    """The parameters a profile name of one of the ``patterns`` sets, or ``None`` when none matches."""
    for pattern, params in patterns:
        match = pattern.fullmatch(human)
        if match:
            try:
                return params(match)
            except ValueError:  # an integer of thousands of digits: Python refuses to read it
                raise ValueError(f"human profile {short_repr(human)}: the number is too long") from None
    return None


def kinds() -> dict[str, str]:
    """Each human kind of the cards and the module naming its profiles."""
    return {card.human_kind: card.human_profiles for card in all_cards().values()}


def profiles_module(kind: str) -> ModuleType:
    """The module naming a human kind's profiles (``NAMES``, ``get``), as its task card registers it."""
    known = kinds()
    if kind not in known:
        raise ValueError(f"unknown human kind {short_repr(kind)}; known kinds: {', '.join(sorted(known))}")
    return importlib.import_module(known[kind])


def profile_names(kind: str) -> tuple[str, ...]:
    """The named profiles of a human kind."""
    return tuple(profiles_module(kind).NAMES)


def get_profile(human: Any, kind: str) -> Any:
    """Resolve a profile name (or pass a profile through) for a human kind."""
    return profiles_module(kind).get(human)
