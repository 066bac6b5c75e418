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


@pytest.fixture(autouse=True, scope="session")
def _minari_session_root(tmp_path_factory):
    """Module- and session-scoped fixtures run before the per-test folder below is set: they get
    this process's own folder, never the one ``make test`` exports (shared by the test processes)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("MINARI_DATASETS_PATH", str(tmp_path_factory.mktemp("minari")))
        yield


@pytest.fixture(autouse=True)
def _minari_root(tmp_path, monkeypatch):
    """Each test gets its own Minari datasets folder: nothing is read from, or written to, the user's."""
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))


@pytest.fixture
def hazard_series():
    """A StationAssist demonstration's time series at 2 Hz (no images): a move at 2 s stopped for a
    hand at 4 s (held 2 s, no station), on again at 6 s to station 2, held from 9 s; dt = 1 s."""
    import numpy as np

    from hrc_bench.station_assist import datasets as sd

    times = np.arange(0, 30, 0.5)
    moves, stops = np.array([2.0, 6.0]), np.array([4.0, 9.0])
    poses = np.array([[0.0, 0.0, 0.1, 0, 0, 90.0], [0.05, 0.0, 0.10, 0, 0, 0]])
    labels = sd.label_images(times, moves, stops, sd.stop_stations(moves, stops, poses), dt=1.0)
    empty = np.zeros(0)
    return sd.Demonstration(empty, times, labels, empty, moves, stops, poses, labels, {})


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


def pytest_collection_modifyitems(config, items):
    """Spread the long tests (marked ``expensive``) over the test processes, each process's share
    starting with its long ones: pytest-xdist's worksteal hands process k the k-th contiguous slice
    of this order, and an idle process takes queued tests from the end of a busy one's, so no long
    test is left to run alone at the end. Without xdist the order is unchanged."""
    workers = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
    long = [item for item in items if item.get_closest_marker("expensive")]
    if workers < 2 or not long:
        return
    short = [item for item in items if not item.get_closest_marker("expensive")]
    ordered, left = [], len(items)
    for k in range(workers):  # worksteal's split: len(pending) // workers remaining, in turn
        size = left // (workers - k)
        own = long[k::workers]
        ordered += own + short[: size - len(own)]
        short = short[size - len(own) :]
        left -= size
    items[:] = ordered + short
