"""CobotPickPlace's offline datasets: deterministic builds, dataset cards, refusal of stale data, clear errors."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

import hrc_bench  # noqa: F401
from hrc_bench import cli
from hrc_bench.cards import load_card
from hrc_bench.cobot_pick_place import datasets as cobot_datasets
from hrc_bench.evaluation.protocol import episode_seed
from hrc_bench.training.datasets import DatasetMissingError, datasets_root

TASK = "HRC/CobotPickPlace-v0"


def arrays(tier: str, phase: str, budget: str = "full") -> list[tuple[np.ndarray, ...]]:
    dataset = cobot_datasets.load(TASK, tier, phase, budget)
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
    assert card["data_version"] == cobot_datasets.DATA_VERSION and card["build"] == {
        **cobot_datasets.build_settings(TASK),
        "episodes": 6,
    }
    # the episodes were not drawn with a seed of the protocol's evaluation episodes
    eval_seeds = {episode_seed(e, i) for e in load_card(TASK).eval_seeds for i in range(1000)}
    assert not {int(m["seed"]) for m in meta} & eval_seeds
    assert {int(m["seed"]) for m in meta} <= set(range(card["seeds"][0], card["seeds"][1] + 1))


def test_a_new_protocol_revision_keeps_the_data_and_stale_data_is_refused(monkeypatch):
    cobot_datasets.build(TASK, "expert", "pick", episodes=2)
    real = load_card(TASK)
    rebuild = f"; rebuild it with `hrc-bench datasets build --task {TASK} --overwrite`"
    # A protocol revision that changes only the evaluation (revision 4's held-out ranges) keeps it.
    with monkeypatch.context() as patch:
        patch.setattr(
            cobot_datasets, "load_card", lambda task: dataclasses.replace(real, revision=real.revision + 1)
        )
        assert cobot_datasets.load(TASK, "expert", "pick").total_episodes == 2

    # The card's [datasets] settings changed: the recording is not the card's.
    noisier = dataclasses.replace(cobot_datasets.config(TASK), noise_std=0.3)
    with monkeypatch.context() as patch:
        patch.setattr(cobot_datasets, "config", lambda task: noisier)
        with pytest.raises(ValueError) as refused:
            cobot_datasets.load(TASK, "expert", "pick")
    message = str(refused.value)
    assert "\n" not in message and message.endswith(rebuild)
    assert "built with other [datasets] settings: noise_std 0.2 (the card: 0.3)" in message

    # A dataset recorded at another data version (an older hrc-bench's recording).
    path = datasets_root() / cobot_datasets.dataset_id(TASK, "expert", "pick") / "data" / "metadata.json"
    meta = json.loads(path.read_text())
    older = json.loads(json.dumps(meta))
    older["hrc_bench"]["data_version"] = cobot_datasets.DATA_VERSION - 1
    path.write_text(json.dumps(older))
    with pytest.raises(ValueError) as refused:
        cobot_datasets.load(TASK, "expert", "pick")
    assert f"data version {cobot_datasets.DATA_VERSION - 1}; this hrc-bench reads " in str(refused.value)
    assert str(refused.value).endswith(f"data version {cobot_datasets.DATA_VERSION}" + rebuild)

    # A dataset built for another version of the env (its stored env spec says so).
    meta["env_spec"] = meta["env_spec"].replace(TASK, "HRC/CobotPickPlace-v1")
    path.write_text(json.dumps(meta))
    with pytest.raises(ValueError) as refused:
        cobot_datasets.load(TASK, "expert", "pick")
    assert str(refused.value) == (
        f"dataset {cobot_datasets.dataset_id(TASK, 'expert', 'pick')} was built for HRC/CobotPickPlace-v1 (pick), not {TASK} (pick)"
        + rebuild
    )


def test_a_plain_build_rebuilds_a_stale_dataset_and_keeps_a_current_one(monkeypatch, capsys):
    did = cobot_datasets.dataset_id(TASK, "expert", "pick")
    cobot_datasets.build(TASK, "expert", "pick", episodes=2)
    with pytest.raises(
        FileExistsError, match=f"dataset {did} already built under .*; pass --overwrite to rebuild"
    ):
        cobot_datasets.build(TASK, "expert", "pick", episodes=2)
    capsys.readouterr()
    noisier = dataclasses.replace(cobot_datasets.config(TASK), noise_std=0.3)
    monkeypatch.setattr(cobot_datasets, "config", lambda task: noisier)
    cobot_datasets.build(TASK, "expert", "pick", episodes=2)  # no --overwrite: the stored one is stale
    assert capsys.readouterr().out == (
        f"{did}: stale, rebuilding it (dataset {did} was built with other [datasets] settings: "
        "noise_std 0.2 (the card: 0.3))\n"
    )
    assert cobot_datasets.card_of(cobot_datasets.load(TASK, "expert", "pick"))["build"]["noise_std"] == 0.3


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


def test_the_sitting_rule_counts_the_pairs_that_fit():
    # pairs of 15, 25 and 35 steps: 15, 40 and 75 in all
    pick, place = [10, 20, 30], [5, 5, 5]
    assert cobot_datasets.sitting_pairs(pick, place, 40) == 2
    assert cobot_datasets.sitting_pairs(pick, place, 39) == 1
    assert cobot_datasets.sitting_pairs(pick, place, 14) == 0
    assert cobot_datasets.sitting_pairs(pick, place, 75) == 3  # all fit: the sequences were too short to tell
    sitting = cobot_datasets.sitting_config(TASK)
    assert sitting == cobot_datasets.SittingConfig(18000, {"expert": 675, "noisy": 449, "mixed": 302})


def drawn_steps(monkeypatch, tier: str, episodes: int) -> dict[str, list[int]]:
    """The env steps each episode of a full build took, its discarded draws included, counted at the env."""
    real = cobot_datasets.run_episode
    calls: list[tuple[int, int]] = []

    def counted(env, policy, seed):
        ep = real(env, policy, seed)
        calls.append((seed, ep.length))
        return ep

    steps = {}
    with monkeypatch.context() as patch:
        patch.setattr(cobot_datasets, "run_episode", counted)
        for phase in ("pick", "place"):
            calls.clear()
            cobot_datasets.build(TASK, tier, phase, overwrite=True, episodes=episodes)
            dataset = cobot_datasets.load(TASK, tier, phase)
            meta = dataset.storage.get_episode_metadata(range(dataset.total_episodes))
            ends = [int(m["seed"]) for m in meta]
            # episode k's draws: the seeds after episode k - 1's, up to its own
            steps[phase] = [
                sum(n for seed, n in calls if (k == 0 or ends[k - 1] < seed) and seed <= end)
                for k, end in enumerate(ends)
            ]
    return steps


def test_a_sitting_build_is_deterministic_nested_in_the_full_one_and_fits_its_steps(monkeypatch):
    steps = drawn_steps(monkeypatch, "mixed", 5)
    full = {phase: arrays("mixed", phase) for phase in ("pick", "place")}
    assert sum(steps["pick"]) > sum(len(e[1]) for e in full["pick"])  # a draw was discarded, and counted
    four = sum(steps["pick"][:4]) + sum(steps["place"][:4])  # the steps of 4 pairs; a fifth does not fit
    small = cobot_datasets.SittingConfig(four, {"expert": 4, "noisy": 4, "mixed": 4})
    monkeypatch.setattr(cobot_datasets, "sitting_config", lambda task: small)

    cobot_datasets.build_sitting(TASK, "mixed")
    first = {phase: arrays("mixed", phase, "sitting") for phase in ("pick", "place")}
    cobot_datasets.build_sitting(TASK, "mixed", overwrite=True)
    for phase in ("pick", "place"):
        again = arrays("mixed", phase, "sitting")
        assert len(first[phase]) == len(again) == 4
        for x, y, z in zip(first[phase], again, full[phase][:4], strict=True):
            assert all(np.array_equal(a, b) and np.array_equal(a, c) for a, b, c in zip(x, y, z, strict=True))
        dataset = cobot_datasets.load(TASK, "mixed", phase, "sitting")
        assert dataset.id == f"hrc-bench/cobot-pick-place/{phase}-mixed-sitting-v0"
        assert cobot_datasets.card_of(dataset)["sitting"] == {
            "steps_drawn": sum(steps[phase][:4]),
            "pairs_steps_drawn": four,
            "sitting_steps": four,
        }
        assert cobot_datasets.verify(TASK, "mixed", phase, "sitting") == 4
    # smoke and full still train on the full datasets, untouched by the sitting build
    assert (
        cobot_datasets.load(TASK, "mixed", "pick", "smoke").id == "hrc-bench/cobot-pick-place/pick-mixed-v0"
    )
    assert cobot_datasets.load(TASK, "mixed", "pick", "full").total_episodes == 5

    # A card whose count is not the rule's is refused, in one line that gives the rule's count.
    for wrong, says in ((small.steps - 1, "3 pairs"), (small.steps + 10**6, "at least 5 pairs")):
        monkeypatch.setattr(
            cobot_datasets, "sitting_config", lambda task, s=wrong: dataclasses.replace(small, steps=s)
        )
        with pytest.raises(ValueError) as refused:
            cobot_datasets.build_sitting(TASK, "mixed", overwrite=True)
        message = str(refused.value)
        assert (
            "\n" not in message
            and f"sitting mixed_episodes = 4 is not the sitting rule's count: {says}" in message
        )


def test_the_cli_builds_a_tiers_sitting_datasets_and_a_missing_one_names_its_command(monkeypatch, capsys):
    with pytest.raises(DatasetMissingError) as missing:
        cobot_datasets.load(TASK, "noisy", "place", "sitting")
    assert str(missing.value).count("\n") == 0 and str(missing.value).endswith(
        f"build it with `hrc-bench datasets build --task {TASK} --tier noisy --budget sitting`"
    )
    small = cobot_datasets.SittingConfig(10**6, {"expert": 2, "noisy": 2, "mixed": 2})
    monkeypatch.setattr(cobot_datasets, "sitting_config", lambda task: small)
    with pytest.raises(ValueError, match="at least 3 pairs"):  # 2 pairs are not all that fit in 10**6
        cobot_datasets.cli("build", TASK, "expert", False, "sitting")
    steps = drawn_steps(monkeypatch, "expert", 3)
    fitting = dataclasses.replace(small, steps=sum(steps["pick"][:2]) + sum(steps["place"][:2]))
    monkeypatch.setattr(cobot_datasets, "sitting_config", lambda task: fitting)
    capsys.readouterr()
    cobot_datasets.cli("build", TASK, "expert", False, "sitting")
    out = capsys.readouterr().out
    for phase in ("pick", "place"):
        assert f"built hrc-bench/cobot-pick-place/{phase}-expert-sitting-v0" in out
        assert f"hrc-bench/cobot-pick-place/{phase}-expert-sitting-v0: 2 episodes [2 expert" in out
    cobot_datasets.cli("build", TASK, "expert", False, "sitting")
    assert "the expert sitting datasets: already built" in capsys.readouterr().out
    cobot_datasets.cli("verify", TASK, "expert", False, "sitting")
    assert "pick-expert-sitting-v0: 2 episodes, identical to a fresh build" in capsys.readouterr().out


@pytest.mark.expensive
def test_the_cards_sitting_counts_are_the_rules_at_full_size():
    """Builds every tier's sitting datasets as the card sets them (about 2 minutes of one core)."""
    for tier in ("expert", "noisy", "mixed"):
        paths = cobot_datasets.build_sitting(TASK, tier)  # refuses a count that is not the rule's
        info = cobot_datasets.card_of(cobot_datasets.load(TASK, tier, "pick", "sitting"))["sitting"]
        assert len(paths) == 2 and info["pairs_steps_drawn"] <= info["sitting_steps"] == 18000
