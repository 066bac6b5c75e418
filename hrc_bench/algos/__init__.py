"""The reference methods' algorithms, each a thin stable-baselines3 / sb3-contrib subclass or
function; :func:`model_class` names the SB3 classes a saved baseline model loads with."""

from __future__ import annotations

from typing import Any

ALGOS = {
    "dqfd": "DQfD (demonstrations, pre-training, n-step, margin loss)",
    "dqn": "DQN (no demonstrations)",
    "td3": "TD3 (WarehouseCollect's Setup I and II-b; baselines/td3.py)",
    "td3_help": "TD3 with a human helper (Setup II-a; baselines/td3_human.py)",
}
"""The baselines whose models are SB3 classes of their own name, and what each is."""


def model_class(algo: str) -> Any:
    """The SB3 class of a baseline's models: :data:`ALGOS`'s ``algo``."""
    if algo not in ALGOS:
        raise ValueError(f"unknown algorithm {algo!r}; known: {', '.join(ALGOS)}")
    if algo == "td3":
        from stable_baselines3 import TD3

        return TD3
    if algo == "td3_help":
        from hrc_bench.algos.human_td3 import HumanTD3

        return HumanTD3
    from hrc_bench.algos.dqfd import DQfD

    return DQfD
