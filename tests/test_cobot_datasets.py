"""CobotPickPlace's offline datasets: deterministic builds, dataset cards, refusal of stale data, clear errors."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

import hrc_bench  # noqa: F401
from hrc_bench import cli, cobot_datasets
from hrc_bench.cards import load_card
from hrc_bench.datasets import DatasetMissingError, datasets_root
from hrc_bench.protocol import episode_seed

TASK = "HRC/CobotPickPlace-v0"


def arrays(tier: str, phase: str) -> list[tuple[np.ndarray, ...]]:
    dataset = cobot_datasets.load(TASK, tier, phase)
    return [
        (ep.observations, ep.actions, ep.rewards, ep.terminations, ep.truncations, ep.infos["is_success"])
        for ep in dataset.iterate_episodes()
    ]


def test_build_is_deterministic_and_the_card_matches_the_data():
    cobot_datasets.build(TASK, "mixed", "place", episodes=6)
    first = arrays("mixed", "place")
    cobot_datasets.build(TASK, "mixed", "place", overwrite=True, episodes=6)
    second = arrays("mixed", "place")
    assert len(first) == len(second) == 6
    assert all(
        np.array_equal(a, b) for x, y in zip(first, second, strict=True) for a, b in zip(x, y, strict=True)
    )

    dataset = cobot_datasets.load(TASK, "mixed", "place")
    card = cobot_datasets.card_of(dataset)
    meta = list(dataset.storage.get_episode_metadata(range(6)))
    success = [bool(ep[5][-1]) for ep in first]
    returns = [float(ep[2].sum()) for ep in first]
    assert (
        (card["episodes"], card["steps"])
        == (dataset.total_episodes, dataset.total_steps)
        == (6, sum(len(e[1]) for e in first))
    )
    assert card["success"] == pytest.approx(np.mean(success), abs=1e-6)
    assert (card["return_mean"], card["return_min"], card["return_max"]) == pytest.approx(
        (np.mean(returns), min(returns), max(returns)), abs=1e-5
    )
    # expert, noisy and failed episodes in turn, with the card's train people in turn
    assert [m["source"] for m in meta] == ["expert", "noisy", "failed"] * 2
    assert card["sources"]["failed"]["success"] == 0.0 and card["sources"]["expert"]["episodes"] == 2
    train = load_card(TASK).train_humans
    assert [m["human"] for m in meta] == [train[k % len(train)] for k in range(6)]
    assert [bool(m["success"]) for m in meta] == success
    assert card["protocol_revision"] == load_card(TASK).revision and dataset.env_spec.kwargs == {
        "phase": "place"
    }
    # the episodes were not drawn with a seed of the protocol's evaluation episodes
    eval_seeds = {episode_seed(e, i) for e in load_card(TASK).eval_seeds for i in range(1000)}
    assert not {int(m["seed"]) for m in meta} & eval_seeds
    assert {int(m["seed"]) for m in meta} <= set(range(card["seeds"][0], card["seeds"][1] + 1))


def test_a_dataset_of_another_env_version_or_protocol_revision_is_refused(monkeypatch):
    cobot_datasets.build(TASK, "expert", "pick", episodes=2)
    real = load_card(TASK)
    with monkeypatch.context() as patch:  # the card moved on to a new protocol revision
        patch.setattr(
            cobot_datasets, "load_card", lambda task: dataclasses.replace(real, revision=real.revision + 1)
        )
        with pytest.raises(ValueError) as refused:
            cobot_datasets.load(TASK, "expert", "pick")
    message = str(refused.value)
    assert "\n" not in message
    assert (
        f"built for {TASK} (pick, protocol revision {real.revision}), not {TASK} (pick, revision {real.revision + 1})"
        in message
    )
    assert f"rebuild it with `hrc-bench datasets build --task {TASK} --overwrite`" in message

    # A dataset built for another version of the env (its stored env spec says so).
    path = datasets_root() / cobot_datasets.dataset_id(TASK, "expert", "pick") / "data" / "metadata.json"
    meta = json.loads(path.read_text())
    meta["env_spec"] = meta["env_spec"].replace(TASK, "HRC/CobotPickPlace-v1")
    path.write_text(json.dumps(meta))
    with pytest.raises(
        ValueError,
        match=rf"built for HRC/CobotPickPlace-v1 \(pick, protocol revision {real.revision}\), not {TASK}",
    ):
        cobot_datasets.load(TASK, "expert", "pick")


def test_missing_dataset_and_bad_names_are_one_line_errors(capsys):
    with pytest.raises(DatasetMissingError, match=rf"build it with `hrc-bench datasets build --task {TASK}`"):
        cobot_datasets.load(TASK, "mixed", "pick")
    with pytest.raises(ValueError, match="unknown dataset tier 'great'; known tiers: expert, noisy, mixed"):
        cobot_datasets.dataset_id(TASK, "great", "pick")
    assert cli.main(["datasets", "build", "--task", TASK, "--tier", "great"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "unknown dataset tier 'great'" in err


def test_cli_builds_every_tier_prints_its_card_and_verifies(monkeypatch, capsys):
    small = dataclasses.replace(cobot_datasets.config(TASK), episodes=3)
    monkeypatch.setattr(cobot_datasets, "config", lambda task: small)
    assert cli.main(["datasets", "build", "--task", TASK]) == 0
    out = capsys.readouterr().out
    for phase in ("pick", "place"):
        for tier in ("expert", "noisy", "mixed"):
            assert f"built hrc-bench/cobot-pick-place/{phase}-{tier}-v0" in out
    assert "hrc-bench/cobot-pick-place/pick-mixed-v0: 3 episodes [1 expert (success 1.000), 1 noisy" in out
    assert cli.main(["datasets", "build", "--task", TASK, "--tier", "expert"]) == 0
    assert "already built" in capsys.readouterr().out
    assert cli.main(["datasets", "verify", "--task", TASK, "--tier", "mixed"]) == 0
    assert "pick-mixed-v0: 3 episodes, identical to a fresh build" in capsys.readouterr().out


def test_a_dataset_of_another_size_fails_verification():
    cobot_datasets.build(TASK, "noisy", "pick", episodes=2)
    with pytest.raises(ValueError, match="has 2 episodes, the card's build 300; rebuild it"):
        cobot_datasets.verify(TASK, "noisy", "pick")
