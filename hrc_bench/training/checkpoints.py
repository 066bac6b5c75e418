"""Checkpoints a killed run resumes from: one whole checkpoint or none, never a mix of two.

A checkpoint is a folder: the model (and replay buffer) and a state file that says how far the run
got. Each one is written whole into ``<folder>.tmp``, then swapped for the last: the last is
renamed ``<folder>.old``, the new one takes its name, the old one is removed. A run killed while
writing leaves the last checkpoint as it was; killed between the two renames, it leaves the last
one as ``<folder>.old``, which :func:`recover` (called before a checkpoint is read) puts back.
Writing the files in place, one after the other, could leave a new model beside the old state
(a kill between the two), which the resumed run would train on as if it were the old one.
"""

from __future__ import annotations

import shutil
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from hrc_bench.io import atomic_write_json


def _sibling(folder: Path, suffix: str) -> Path:
    return folder.with_name(f"{folder.name}.{suffix}")


def recover(folder: Path, state_file: str = "progress.json") -> Path:
    """``folder``, complete: the last checkpoint put back if a kill came between the swap's renames."""
    old = _sibling(folder, "old")
    if not (folder / state_file).exists() and (old / state_file).exists():
        shutil.rmtree(folder, ignore_errors=True)
        old.rename(folder)
    return folder


def commit_checkpoint(
    folder: Path,
    write: Callable[[Path], None],
    state: dict[str, Any],
    state_file: str = "progress.json",
    keep: Iterable[str] = (),
) -> None:
    """Write a checkpoint whole, then let it replace the last one in ``folder``.

    ``write(new)`` writes the model's files into the new folder; ``keep`` names files of the last
    checkpoint carried into the new one where ``write`` did not write them (a best model kept
    from an earlier epoch); ``state`` goes last, as ``state_file``.
    """
    tmp, old = _sibling(folder, "tmp"), _sibling(folder, "old")
    recover(folder, state_file)
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    write(tmp)
    for name in keep:
        if not (tmp / name).exists() and (folder / name).exists():
            shutil.copyfile(folder / name, tmp / name)
    atomic_write_json(tmp / state_file, state)
    shutil.rmtree(old, ignore_errors=True)
    if folder.exists():
        folder.rename(old)
    tmp.rename(folder)
    shutil.rmtree(old, ignore_errors=True)


def save_checkpoint(
    model: Any, folder: Path, state: dict[str, Any], state_file: str = "progress.json", best: bool = False
) -> None:
    """An SB3 model's checkpoint: ``model.zip``, ``buffer.pkl`` (its replay buffer), ``state_file``,
    and ``best_model.zip``: this model where ``best`` (it validated best so far), else the last
    checkpoint's (if it has one)."""

    def write(new: Path) -> None:
        model.save(new / "model.zip")
        model.save_replay_buffer(new / "buffer.pkl")
        if best:
            shutil.copyfile(new / "model.zip", new / "best_model.zip")

    commit_checkpoint(folder, write, state, state_file, keep=("best_model.zip",))
