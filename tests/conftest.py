from __future__ import annotations

import os

# Headless rendering for MuJoCo tasks; must be set before anything imports mujoco.
os.environ.setdefault("MUJOCO_GL", "egl")

import pytest


@pytest.fixture(autouse=True)
def _minari_root(tmp_path, monkeypatch):
    """Each test gets its own Minari datasets folder: nothing is read from, or written to, the user's."""
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))
