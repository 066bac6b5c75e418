"""What every task's Minari datasets share: where they live, a build staged so a crash leaves none
half written, the check that a stored dataset is what a fresh build records, and the error that
names the build command of a dataset not built yet."""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
import warnings
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np


class DatasetMissingError(FileNotFoundError):
    """A dataset the caller needs has not been built on this machine."""


def datasets_root() -> Path:
    # Absolute: Minari resolves a relative root against its own working paths (a relative
    # MINARI_DATASETS_PATH doubled the path in a build).
    return Path(os.environ.get("MINARI_DATASETS_PATH", Path.home() / ".minari" / "datasets")).absolute()


@contextlib.contextmanager
def staged_build(did: str, target: Path) -> Iterator[None]:
    """Build a dataset inside the block in a temporary folder, then move it to ``target``.

    Minari writes under ``MINARI_DATASETS_PATH``, pointed at the temporary folder during the
    block. A crash leaves no half-written dataset behind.
    """
    root = datasets_root()
    root.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=".build-", dir=root))
    previous = os.environ.get("MINARI_DATASETS_PATH")
    try:
        os.environ["MINARI_DATASETS_PATH"] = str(staging)
        yield
        if target.exists():
            shutil.rmtree(target)
        target.parent.mkdir(parents=True, exist_ok=True)
        os.replace(staging / did, target)
    finally:
        if previous is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = previous
        shutil.rmtree(staging, ignore_errors=True)


def create_from_buffers(**kwargs: Any) -> Any:
    """``minari.create_dataset_from_buffers``, without its warning about a missing author email."""
    import minari

    with warnings.catch_warnings():
        # the datasets are made by the project, not a person: there is no author email to give
        warnings.filterwarnings("ignore", message=r"`author_email` is set to None", category=UserWarning)
        return minari.create_dataset_from_buffers(**kwargs)


def check_same_episodes(did: str, stored: Sequence[Any], fresh: Sequence[Any], rebuild: str) -> int:
    """Raise in one line, naming ``rebuild`` (the build command), unless the ``stored`` episodes
    (a Minari dataset's) have the observations, actions and rewards of the ``fresh`` ones (the
    episode buffers a new deterministic build records); return their number."""
    if len(stored) != len(fresh):
        raise ValueError(
            f"dataset {did} has {len(stored)} episodes, a fresh build {len(fresh)}; "
            f"rebuild it with `{rebuild} --overwrite`"
        )
    for ep, buf in zip(stored, fresh, strict=True):
        same = (
            np.array_equal(ep.observations, buf.observations)
            and np.array_equal(ep.actions, buf.actions)
            and np.array_equal(ep.rewards, np.asarray(buf.rewards))
        )
        if not same:
            raise ValueError(
                f"dataset {did} episode {ep.id} differs from a fresh build; rebuild it with `{rebuild} --overwrite`"
            )
    return len(stored)
