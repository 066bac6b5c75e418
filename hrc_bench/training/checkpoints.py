"""Checkpoints of an SB3 model a killed run resumes from: complete or absent, never half written."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from hrc_bench.io import atomic_write_json


def save_checkpoint(
    model: Any, folder: Path, state: dict[str, Any], state_file: str = "progress.json"
) -> None:
    """Write model, replay buffer, then ``state_file``: a folder that has it is complete."""
    folder.mkdir(parents=True, exist_ok=True)
    model.save(folder / "model.tmp.zip")
    os.replace(folder / "model.tmp.zip", folder / "model.zip")
    model.save_replay_buffer(folder / "buffer.tmp.pkl")
    os.replace(folder / "buffer.tmp.pkl", folder / "buffer.pkl")
    atomic_write_json(folder / state_file, state)
