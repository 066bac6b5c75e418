from __future__ import annotations

import pytest


@pytest.fixture(autouse=True)
def _minari_root(tmp_path, monkeypatch):
    """Each test gets its own Minari datasets folder: nothing is read from, or written to, the user's."""
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))
