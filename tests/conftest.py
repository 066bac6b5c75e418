from __future__ import annotations

import os

# Headless rendering for MuJoCo tasks; must be set before anything imports mujoco.
os.environ.setdefault("MUJOCO_GL", "egl")
if os.environ.get("PYTEST_XDIST_WORKER"):
    # With tests spread over processes (`make test` runs one per core), each computes on one
    # thread, its subprocesses included: more threads than cores only slows them all down.
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ.setdefault(var, "1")

import pytest


@pytest.fixture(autouse=True)
def _minari_root(tmp_path, monkeypatch):
    """Each test gets its own Minari datasets folder: nothing is read from, or written to, the user's."""
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))


@pytest.fixture(autouse=True, scope="session")
def _sb3_logs(tmp_path_factory):
    """SB3's default logger makes a folder per learn() under /tmp; the tests' go in their own temporary one."""
    previous = os.environ.get("SB3_LOGDIR")
    os.environ["SB3_LOGDIR"] = str(tmp_path_factory.mktemp("sb3"))
    yield
    if previous is None:
        os.environ.pop("SB3_LOGDIR", None)
    else:
        os.environ["SB3_LOGDIR"] = previous
