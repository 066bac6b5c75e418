"""A checkpoint is one whole checkpoint or none: a kill while writing one keeps the last."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from hrc_bench.training.checkpoints import commit_checkpoint, recover, save_checkpoint


class Killed(Exception):
    pass


def writer(step: int, kill_after: str | None = None):
    def write(new: Path) -> None:
        (new / "model.zip").write_text(f"model {step}")
        if kill_after == "model":
            raise Killed
        (new / "buffer.pkl").write_text(f"buffer {step}")

    return write


def contents(folder: Path) -> tuple[str, str, int]:
    state = json.loads((folder / "progress.json").read_text())
    return (folder / "model.zip").read_text(), (folder / "buffer.pkl").read_text(), state["step"]


def test_a_kill_while_writing_a_checkpoint_leaves_the_last_one_whole(tmp_path):
    ckpt = tmp_path / "checkpoint"
    commit_checkpoint(ckpt, writer(1), {"step": 1})
    with pytest.raises(Killed):
        commit_checkpoint(ckpt, writer(2, kill_after="model"), {"step": 2})
    assert contents(recover(ckpt)) == ("model 1", "buffer 1", 1)
    commit_checkpoint(ckpt, writer(3), {"step": 3})  # the resumed run's next one replaces it
    assert contents(ckpt) == ("model 3", "buffer 3", 3)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["checkpoint"]


def test_a_kill_between_the_swaps_renames_is_recovered(tmp_path):
    ckpt = tmp_path / "checkpoint"
    commit_checkpoint(ckpt, writer(1), {"step": 1})
    ckpt.rename(tmp_path / "checkpoint.old")  # the swap's first rename done, its second not
    (tmp_path / "checkpoint.tmp").mkdir()
    (tmp_path / "checkpoint.tmp" / "model.zip").write_text("model 2")
    assert not (ckpt / "progress.json").exists()
    assert contents(recover(ckpt)) == ("model 1", "buffer 1", 1)
    assert not (tmp_path / "checkpoint.old").exists()


def test_no_checkpoint_is_no_checkpoint(tmp_path):
    assert not (recover(tmp_path / "checkpoint") / "progress.json").exists()


def test_kept_files_come_from_the_last_checkpoint_unless_written_anew(tmp_path):
    ckpt = tmp_path / "checkpoint"

    def write(model: str, best: bool):
        def w(new: Path) -> None:
            (new / "model.zip").write_text(model)
            if best:
                (new / "best.zip").write_text(model)

        return w

    commit_checkpoint(ckpt, write("epoch 1", best=True), {"step": 1}, keep=["best.zip"])
    commit_checkpoint(ckpt, write("epoch 2", best=False), {"step": 2}, keep=["best.zip"])
    assert (ckpt / "best.zip").read_text() == "epoch 1"
    assert (ckpt / "model.zip").read_text() == "epoch 2"
    commit_checkpoint(ckpt, write("epoch 3", best=True), {"step": 3}, keep=["best.zip"])
    assert (ckpt / "best.zip").read_text() == "epoch 3"


def test_an_sb3_models_checkpoint_holds_its_model_buffer_and_state(tmp_path):
    class Model:  # the two calls save_checkpoint makes of an SB3 off-policy model
        def save(self, path: Path) -> None:
            Path(path).write_text("weights")

        def save_replay_buffer(self, path: Path) -> None:
            Path(path).write_text("transitions")

    save_checkpoint(Model(), tmp_path / "checkpoint", {"step": 7}, "state.json")
    folder = tmp_path / "checkpoint"
    assert (folder / "model.zip").read_text() == "weights"
    assert (folder / "buffer.pkl").read_text() == "transitions"
    assert json.loads((folder / "state.json").read_text()) == {"step": 7}
