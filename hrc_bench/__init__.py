"""hrc-bench: a benchmark suite for learning in human-robot collaboration.

Importing the package registers every task of ``tasks/*.toml`` in gymnasium under the
``HRC/`` namespace (idempotently), so ``gymnasium.make("HRC/LetterAssembly-v0")`` works
after ``import hrc_bench``; ``gymnasium.make("hrc_bench:HRC/LetterAssembly-v0")`` works
without the import.
"""

from __future__ import annotations

__version__ = "0.1.0"

from hrc_bench.registration import register_tasks

register_tasks()

__all__ = ["__version__", "register_tasks"]
