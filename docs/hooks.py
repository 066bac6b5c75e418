"""mkdocs hooks: add the generated pages to every build, and hide the code-block test markers.

The pages of :mod:`hrc_bench.leaderboard.docs_pages` (one per task, the human simulators, the leaderboard
tables) are added to the build in memory, so ``mkdocs build`` always shows the current
docstrings, task cards and tables and nothing is written into ``docs/``. A file of the same
name on disk (from ``python -m hrc_bench.leaderboard.docs_pages``) is replaced by the fresh one.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from mkdocs.structure.files import File, Files

from hrc_bench.leaderboard.docs_pages import generated_pages

# The first line of a fenced block that tells tests/test_docs.py to run or skip it.
TEST_MARKER = re.compile(r"^([ \t]*(?:```|~~~)[^\n]*\n)[ \t]*# test: (?:run|skip)\b[^\n]*\n", re.M)


def on_files(files: Files, config: Any) -> Files:
    root = Path(config["docs_dir"]).resolve().parent
    for src_uri, content in generated_pages(root).items():
        on_disk = files.get_file_from_path(src_uri)
        if on_disk is not None:
            files.remove(on_disk)
        if isinstance(content, Path):  # an image that a generated page embeds
            files.append(File.generated(config, src_uri, abs_src_path=str(content)))
        else:
            files.append(File.generated(config, src_uri, content=content))
    return files


def on_page_markdown(markdown: str, page: Any, config: Any, files: Files) -> str:
    return TEST_MARKER.sub(r"\1", markdown)
