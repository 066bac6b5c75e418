"""The reference baselines' hyperparameters: ``baselines/hyperparams/<algo>.toml``, a table per task id."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any


def hyperparams_dir() -> Path:
    """``baselines/hyperparams/`` of the checkout, or its copy inside an installed wheel."""
    package = Path(__file__).resolve().parents[1]
    packaged = package / "hyperparams"  # a wheel maps baselines/hyperparams/ there (see pyproject.toml)
    if packaged.is_dir() and any(packaged.glob("*.toml")):
        return packaged
    return package.parent / "baselines" / "hyperparams"


def known_algos() -> tuple[str, ...]:
    """The algorithms that have a hyperparameter file."""
    return tuple(sorted(p.stem for p in hyperparams_dir().glob("*.toml")))


def load_hyperparams(algo: str, task_id: str) -> dict[str, Any]:
    """The hyperparameters of ``algo`` for ``task_id``: no silent default for an unlisted task."""
    path = hyperparams_dir() / f"{algo}.toml"
    if not path.exists():
        raise FileNotFoundError(
            f"no hyperparameter file {path} for algorithm {algo!r}; known: {', '.join(known_algos())}"
        )
    table = tomllib.loads(path.read_text(encoding="utf-8"))
    if task_id not in table:
        raise ValueError(
            f"{path.name} has no hyperparameters for {task_id!r}; it has {', '.join(sorted(table))}"
        )
    return dict(table[task_id])
