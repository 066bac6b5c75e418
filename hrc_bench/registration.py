"""Register every task of ``tasks/*.toml`` (and its kwargs variants) in gymnasium.

Registration is idempotent and cheap: it reads the cards and registers string entry
points; no env module is imported until ``gymnasium.make``.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any

import gymnasium as gym

from hrc_bench.cards import all_cards


def load_object(name: str) -> Any:
    """What a card names as ``"module:name"`` (its ``training_column``), imported now."""
    module, _, attr = name.partition(":")
    return getattr(importlib.import_module(module), attr)


def load_callable(name: str) -> Callable[..., Any]:
    """The callable a card names as ``"module:callable"`` (its ``expert``, its ``datasets``), imported now."""
    found = load_object(name)
    if not callable(found):
        raise TypeError(f"{name} is not callable")
    return found  # type: ignore[no-any-return]


def register_tasks() -> list[str]:
    """Register all tasks; return their ids. Calling it again changes nothing."""
    ids = []
    for card in all_cards().values():
        entries = [(card.id, card.kwargs), *((v.id, {**card.kwargs, **v.kwargs}) for v in card.variants)]
        for env_id, kwargs in entries:
            ids.append(env_id)
            if env_id in gym.registry:
                continue
            gym.register(
                id=env_id,
                entry_point=card.entry_point,
                vector_entry_point=card.vector_entry_point,
                max_episode_steps=card.max_episode_steps,
                kwargs=dict(kwargs),
            )
    return ids
