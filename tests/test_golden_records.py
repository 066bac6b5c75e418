"""Every registered task's first two evaluation episodes, to the bit, as they were (issue 27's guard).

A restructure moves code, never behaviour: the same reset seeds must give the same
observations, rewards, actions and infos. For each registered id and each built-in policy
(``random``, ``expert``), the first two episodes of the task card's evaluation plan are rolled out
(as ``protocol.run_episode`` does, up to ``MAX_STEPS`` steps each) and hashed: every observation's bytes, every reward, termination and truncation, every action
and the last info's numbers. The digests below were computed before the restructure
(``python tests/test_golden_records.py`` prints them). A change in one is a change of dynamics,
reward or observation: that bumps the env's ``-vN`` and its card's revision, and only then are
the digests rewritten.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import sys
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import hrc_bench  # noqa: F401
from hrc_bench.cards import load_card
from hrc_bench.evaluation.policies import builtin_policy
from hrc_bench.evaluation.protocol import episodes, eval_humans

EPISODES = 2
MAX_STEPS = 600
"""Steps hashed per episode at most: StationAssist's run to 5,400 image steps, whose first 600 do."""

GOLDEN = {  # computed at 5202076, before the restructure
    # CobotPickPlace's card revision 4 moved the final test to held-out ranges (computed at revision
    # 4); the study's ranges' episodes, revision 3's plan, are as they were (OLDER_PLANS)
    ("HRC/CobotPickPlace-v0", "random"): "422f3b28ab95deac5a7896f2afa93ec239a16dcfbc9677b5082b507ab65e8715",
    ("HRC/CobotPickPlace-v0", "expert"): "b28b9544fe58b1de4443408525efa5b57901b5bafc6928b2c0e7fe948eff6f76",
    ("HRC/LetterAssembly-v0", "random"): "4f4fd723cfe129987d868da8c5571de60bb7b613cf5131b46241e357e7f77f58",
    ("HRC/LetterAssembly-v0", "expert"): "bfe2f95214394a505b65a8d6a53772b6a7bb8842a7ab9f99af34dac71d306df3",
    (
        "HRC/LetterAssemblyAmbiguous-v0",
        "random",
    ): "e0ca8dc985027e511bda80e94e241465ffa6823d46be4ab8429e6e2501ec5692",
    (
        "HRC/LetterAssemblyAmbiguous-v0",
        "expert",
    ): "ac350708fe4444713d378e92f55ba0cc4e1ec0eb43073c3abbe2cd61685ecc30",
    ("HRC/StationAssist-v0", "random"): "7f2f489ef5819b13e04cec851b760634a7d6b07fd8a31d27cce162b9e82300a7",
    ("HRC/StationAssist-v0", "expert"): "a539944091fa65df811b7a90639e040560b1b76da10e2ce62fc64a1e514e8aaf",
    (
        "HRC/StationAssistSmall-v0",
        "random",
    ): "d3d2bada910e609efb99aef43a9621272a0e6995b5da154bc7b21909bf6f03e1",
    (
        "HRC/StationAssistSmall-v0",
        "expert",
    ): "a3ec837b160d7dc3d31cbfceeb4c72a673e80b0bcb11c4f268caac4f407f8d39",
    # TeleopAssist's card revision 2 moved reach's final test to raised balls (computed at revision
    # 2); the table's episodes, revision 1's plan, are as they were (OLDER_PLANS); pick-and-place
    # keeps revision 1
    ("HRC/TeleopAssist-v0", "random"): "8800fe45b49eeb25baec2dd07b9970a245c24794dc1183d1e98063e52b365f3a",
    ("HRC/TeleopAssist-v0", "expert"): "af4734d28a7973707ee4c79def59e8e8f491534204dc4b3a59bd42108e40e7a5",
    (
        "HRC/TeleopAssistPickPlace-v0",
        "random",
    ): "a021153a323fea8b6fece3de65a7bf7621f4415fb4c8c2090df4525bf0c2ec84",
    (
        "HRC/TeleopAssistPickPlace-v0",
        "expert",
    ): "918c152f6e4311f48e896e003d254e9beb354d9979f0585764cbb6833d376839",
    # WarehouseCollect's card revision 4 moved the final test to held-out start poses, revision 5 to
    # held-out scenes (poses with box layouts), revision 6 made the scenes' boxes smaller, so its
    # plan's first episodes are new ones (computed at revision 6; the scene option is the card's
    # test set, versioned by the card's revision that every record carries, while the study's poses
    # and layout, what v0 trains in, are unchanged); the older plans' episodes, the training poses'
    # (revision 3) and the held-out poses' (revision 4), are as they were (OLDER_PLANS)
    ("HRC/WarehouseCollect-v0", "random"): "3182f32651ed8298d5a0db35379f058296c1e4aa966da625e0d748b8ac693290",
    ("HRC/WarehouseCollect-v0", "expert"): "7ad47e5ee03f068376159efac2ae0da972550684c816484146b9474eb774ca35",
}

OLDER_PLANS: dict[tuple[str, str, str], tuple[dict[str, Any], str]] = {
    # (env id, policy, which plan): the card fields that plan had, and its digest, from before the
    # card's revision changed them
    ("HRC/WarehouseCollect-v0", "random", "revision 3"): (
        {"condition": "start", "conditions": tuple(range(7))},
        "1e07aecf05078c382d94345c9db9e0f5f6fc76396c41bc5a109fe17972ab6afa",
    ),
    ("HRC/WarehouseCollect-v0", "expert", "revision 3"): (
        {"condition": "start", "conditions": tuple(range(7))},
        "f4dd5488b5ac63ec9ee9f5ff52cdc93d8679bf44597fcc85910670f59bb04f0b",
    ),
    ("HRC/WarehouseCollect-v0", "random", "revision 4"): (
        {"condition": "start", "conditions": tuple(range(7, 14))},
        "6bb4a3bd1ae4e8a22ba9ac9db4ce620840649708f849586fb38728caea5e8af7",
    ),
    ("HRC/WarehouseCollect-v0", "expert", "revision 4"): (
        {"condition": "start", "conditions": tuple(range(7, 14))},
        "789644327436dd2bb41540982cfdb8c1e7ba197735f181cdb832561b6b1a65ae",
    ),
    ("HRC/CobotPickPlace-v0", "random", "revision 3"): (  # the study's ranges
        {"reset_options": {}},
        "700d25931c643fe243f3c679aed653ad743c4de3fabdf11a89ec145d53a2a488",
    ),
    ("HRC/CobotPickPlace-v0", "expert", "revision 3"): (
        {"reset_options": {}},
        "a02f70c7f8168c9f2d9f68c9be8534b3f1c9ce484fea641613fe1febbe66b0df",
    ),
    ("HRC/TeleopAssist-v0", "random", "revision 1"): (  # the balls on the table
        {"reset_options": {}},
        "babf5cc42d8cad0de580e6cd793ab1de1b705245f33be57e470b3f6707aabfb3",
    ),
    ("HRC/TeleopAssist-v0", "expert", "revision 1"): (
        {"reset_options": {}},
        "741cd589271289ef629c4834509032515cf554653687bdb46ff3c1b021e5b7a3",
    ),
}


def _update(h: Any, value: Any) -> None:
    if isinstance(value, dict):
        for key in sorted(value):
            h.update(key.encode())
            _update(h, value[key])
    elif isinstance(value, np.ndarray):
        h.update(
            str(value.dtype).encode() + str(value.shape).encode() + np.ascontiguousarray(value).tobytes()
        )
    else:
        h.update(json.dumps(value, sort_keys=True, default=repr).encode())


def digest(env_id: str, policy_name: str, **plan: Any) -> str:
    """SHA-256 of the first EPISODES episodes of the card's plan for ``env_id`` with a built-in policy.

    ``plan``: card fields instead of the card's (``condition``, ``conditions``, ``reset_options``:
    an older revision's plan).
    """
    card = dataclasses.replace(load_card(env_id), **plan)
    probe = gym.make(env_id)
    products = getattr(probe.unwrapped, card.condition + "s", None) if card.conditions is None else None
    probe.close()
    plan = list(episodes(card, eval_humans(card, env_id), None if products is None else tuple(products)))
    h = hashlib.sha256()
    for ep in plan[:EPISODES]:  # run_episode's loop, hashed as it goes (StationAssist's images are large)
        env = gym.make(env_id, human=ep.human)
        policy = builtin_policy(policy_name, env)
        if hasattr(policy, "reset"):
            policy.reset(ep.reset_seed)
        privileged = getattr(policy, "privileged", False)
        obs, info = env.reset(seed=ep.reset_seed, options=card.episode_options(ep.product))
        _update(h, obs)
        done, steps = False, 0
        while not done and steps < MAX_STEPS:
            action = policy(obs, env=env.unwrapped) if privileged else policy(obs)
            obs, reward, terminated, truncated, info = env.step(action)
            _update(h, obs)
            _update(h, [float(reward), bool(terminated), bool(truncated)])
            _update(h, np.asarray(action))
            done, steps = terminated or truncated, steps + 1
        _update(h, {k: v for k, v in info.items() if isinstance(v, (bool, int, float, str, type(None)))})
        env.close()
    return h.hexdigest()


IDS = sorted(k for k in gym.registry if k.startswith("HRC/"))


def test_every_registered_task_has_its_digests() -> None:
    assert sorted({env_id for env_id, _ in GOLDEN}) == IDS


@pytest.mark.parametrize("policy_name", ["random", "expert"])
@pytest.mark.parametrize("env_id", IDS)
def test_the_first_episodes_are_bit_identical(env_id: str, policy_name: str) -> None:
    assert digest(env_id, policy_name) == GOLDEN[env_id, policy_name], (
        f"{env_id} with builtin:{policy_name}: the episodes changed; a change of dynamics, reward or "
        "observation bumps the env's version (see this file's docstring)"
    )


@pytest.mark.parametrize(("env_id", "policy_name", "which"), sorted(OLDER_PLANS))
def test_an_older_revisions_plan_still_gives_its_episodes(env_id: str, policy_name: str, which: str) -> None:
    """A revision that changed only the evaluation plan changed no dynamics: the old plan's episodes hold."""
    plan, expected = OLDER_PLANS[env_id, policy_name, which]
    assert digest(env_id, policy_name, **plan) == expected


if __name__ == "__main__":
    for env_id in IDS:
        for name in ("random", "expert"):
            print(f'    ("{env_id}", "{name}"): "{digest(env_id, name)}",', flush=True)
    sys.exit(0)
