"""Demonstration datasets: deterministic Minari builds, the two tiers, clear errors."""

from __future__ import annotations

import numpy as np
import pytest

import hrc_bench  # noqa: F401
from hrc_bench.letter_assembly import datasets

TASK = "HRC/LetterAssembly-v0"


def test_expert_tier_is_the_teaching_phase():
    datasets.build(TASK, "expert")
    ds = datasets.load(TASK, "expert")
    assert ds.total_episodes == 3
    episodes = list(ds.iterate_episodes())
    assert all(ep.rewards.sum() == 7 and ep.terminations[-1] for ep in episodes)
    # one demonstration per product: each starts with a different first letter
    firsts = {int(np.argmax(ep.observations[0][0])) for ep in episodes}
    assert len(firsts) == 3
    demos = datasets.demonstrations(TASK, "expert")
    assert demos["observations"].shape == (21, 8, 15) and demos["actions"].shape == (21,)
    assert np.array_equal(demos["observations"][1:7], demos["next_observations"][:6])


def test_non_expert_tier_has_mistakes():
    datasets.build(TASK, "non-expert")
    demos = datasets.demonstrations(TASK, "non-expert")
    assert (demos["rewards"] < 0).any() and (demos["rewards"] > 0).sum() == 21


def test_build_is_deterministic_and_verifiable(tmp_path, monkeypatch):
    datasets.build(TASK, "non-expert")
    first = datasets.demonstrations(TASK, "non-expert")
    assert datasets.verify(TASK, "non-expert") == 3
    datasets.build(TASK, "non-expert", overwrite=True)
    second = datasets.demonstrations(TASK, "non-expert")
    assert all(np.array_equal(first[k], second[k]) for k in first)


def test_a_stored_dataset_unlike_a_fresh_build_is_refused_in_one_line(monkeypatch):
    """verify compares the stored episodes with what a build records now: a changed action or a
    missing episode names the episode or the counts, and the command that rebuilds it."""
    import copy

    datasets.build(TASK, "non-expert")
    fresh = datasets._episode_buffers(TASK, "non-expert")
    changed = copy.deepcopy(fresh)
    changed[1].actions[2] = (changed[1].actions[2] + 1) % 15
    rebuild = f"rebuild it with `hrc-bench datasets build --task {TASK} --tier non-expert --overwrite`"
    monkeypatch.setattr(datasets, "_episode_buffers", lambda task, tier: changed)
    with pytest.raises(ValueError, match=r"^dataset .* episode 1 differs from a fresh build; ") as refused:
        datasets.verify(TASK, "non-expert")
    assert str(refused.value).endswith(rebuild) and "\n" not in str(refused.value)
    monkeypatch.setattr(datasets, "_episode_buffers", lambda task, tier: fresh[:2])
    with pytest.raises(ValueError, match="has 3 episodes, a fresh build 2; ") as refused:
        datasets.verify(TASK, "non-expert")
    assert str(refused.value).endswith(rebuild)


def test_missing_dataset_names_the_build_command():
    with pytest.raises(
        datasets.DatasetMissingError,
        match=r"build it with `hrc-bench datasets build --task HRC/LetterAssembly-v0`",
    ):
        datasets.load(TASK, "expert")


def test_existing_dataset_is_not_overwritten_silently():
    datasets.build(TASK, "expert")
    with pytest.raises(FileExistsError, match="pass --overwrite"):
        datasets.build(TASK, "expert")


def test_unknown_tier():
    with pytest.raises(ValueError, match=r"unknown dataset tier 'great'; known tiers: expert, non-expert"):
        datasets.dataset_id(TASK, "great")


def test_crashed_build_leaves_nothing(monkeypatch):
    def boom(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(datasets, "_episode_buffers", boom)
    with pytest.raises(RuntimeError):
        datasets.build(TASK, "expert")
    root = datasets.datasets_root()
    assert not (root / datasets.dataset_id(TASK, "expert")).exists()
    assert not [p for p in root.iterdir() if p.name.startswith(".build-")]


def test_a_relative_datasets_path_builds_and_loads(tmp_path, monkeypatch):
    """``MINARI_DATASETS_PATH=runs/minari`` (relative, as a user types it) builds where it says."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MINARI_DATASETS_PATH", "runs/minari")
    datasets.build(TASK, "expert")
    assert (tmp_path / "runs" / "minari" / datasets.dataset_id(TASK, "expert")).is_dir()
    assert datasets.load(TASK, "expert").total_episodes == 3
