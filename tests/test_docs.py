"""The documentation: its code blocks run, the site builds with ``mkdocs build --strict``, and
the generated task pages are deterministic and carry their card and docstring.

Code blocks of ``README.md`` and ``docs/**/*.md`` (the generated pages included): each file's
```` ```python ```` blocks run in order in one namespace, in a subprocess in a fresh folder;
```` ```bash ```` / ```` ```console ```` blocks run with bash only when their first line is
``# test: run``; any block whose first line is ``# test: skip`` is left out.
"""

from __future__ import annotations

import importlib.util
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from hrc_bench.cards import all_cards, slug
from hrc_bench.leaderboard import docs_pages

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
FENCE = re.compile(r"^([ \t]*)(`{3,}|~{3,})[ \t]*([\w+-]*)[^\n]*\n(.*?)^\1\2[ \t]*$", re.M | re.S)
SHELLS = ("bash", "console", "sh", "shell")
TIMEOUT_S = 60

# Runs a JSON list of {"file", "line", "code"} blocks in one namespace; a traceback names the
# markdown file and its line.
RUNNER = """
import json, sys
ns = {"__name__": "__docs__"}
for block in json.load(open(sys.argv[1], encoding="utf-8")):
    exec(compile("\\n" * block["line"] + block["code"], block["file"], "exec"), ns)
"""


def code_blocks(text: str, name: str) -> list[dict]:
    """The fenced code blocks of a markdown text: language, first line number (0-based) and code."""
    blocks = []
    for m in FENCE.finditer(text):
        code = "\n".join(line[len(m[1]) :] if line.startswith(m[1]) else line for line in m[4].splitlines())
        first = code.lstrip().split("\n", 1)[0].strip()
        blocks.append(
            {
                "file": name,
                "line": text.count("\n", 0, m.start()) + 1,
                "lang": m[3].lower(),
                "code": code + "\n",
                "marker": (first[len("# test:") :].split() or [""])[0] if first.startswith("# test:") else "",
            }
        )
    return blocks


def _env(tmp: Path) -> dict[str, str]:
    bin_dir = str(Path(sys.executable).parent)
    return {
        **os.environ,
        "PATH": bin_dir + os.pathsep + os.environ.get("PATH", ""),
        "MPLBACKEND": "Agg",
        "MINARI_DATASETS_PATH": str(tmp / "minari"),
        "NO_MKDOCS_2_WARNING": "1",
    }


def _markdown_files() -> list[Path]:
    generated = set(docs_pages.page_names())
    files = [ROOT / "README.md"]
    files += [p for p in sorted(DOCS.rglob("*.md")) if p.relative_to(DOCS).as_posix() not in generated]
    return files


def _run_python(blocks: list[dict], tmp: Path) -> None:
    python = [b for b in blocks if b["lang"] in ("python", "py") and b["marker"] != "skip"]
    if not python:
        return
    listing = tmp / "blocks.json"
    listing.write_text(json.dumps(python), encoding="utf-8")
    done = subprocess.run(
        [sys.executable, "-c", RUNNER, str(listing)],
        cwd=tmp,
        env=_env(tmp),
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,
    )
    assert done.returncode == 0, f"python blocks of {python[0]['file']} failed:\n{done.stderr[-4000:]}"


def _run_shell(blocks: list[dict], tmp: Path) -> None:
    for b in blocks:
        if b["lang"] in SHELLS and b["marker"] == "run":
            done = subprocess.run(
                ["bash", "-e", "-o", "pipefail", "-c", b["code"]],
                cwd=tmp,
                env=_env(tmp),
                capture_output=True,
                text=True,
                timeout=TIMEOUT_S,
            )
            assert done.returncode == 0, (
                f"{b['file']} line {b['line'] + 1}: bash block failed:\n{done.stdout[-2000:]}{done.stderr[-2000:]}"
            )


FILES = _markdown_files()


@pytest.mark.parametrize("path", FILES, ids=[p.relative_to(ROOT).as_posix() for p in FILES])
def test_code_blocks_run(path: Path, tmp_path: Path) -> None:
    name = path.relative_to(ROOT).as_posix()
    blocks = code_blocks(path.read_text(encoding="utf-8"), name)
    _run_python(blocks, tmp_path)
    _run_shell(blocks, tmp_path)


@pytest.fixture(scope="module")
def generated(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("docs")
    docs_pages.write_pages(out)
    return out


def test_generated_pages_code_blocks_run(generated: Path, tmp_path: Path) -> None:
    pages = sorted(generated.rglob("*.md"))
    assert pages
    for i, page in enumerate(pages):
        cwd = tmp_path / str(i)
        cwd.mkdir()
        blocks = code_blocks(page.read_text(encoding="utf-8"), f"<generated> {page.relative_to(generated)}")
        _run_python(blocks, cwd)
        _run_shell(blocks, cwd)


def test_task_pages_are_deterministic_and_complete(generated: Path, tmp_path: Path) -> None:
    again = {p.relative_to(tmp_path).as_posix(): p for p in docs_pages.write_task_pages(tmp_path)}
    assert again
    for rel, path in again.items():
        assert path.read_bytes() == (generated / rel).read_bytes(), f"{rel} differs between two generations"
    # ... and in another process, with another hash seed (set and dict orders)
    other = tmp_path / "other"
    subprocess.run(
        [sys.executable, "-m", "hrc_bench.leaderboard.docs_pages", "--out", str(other)],
        env={**_env(tmp_path), "PYTHONHASHSEED": "12345"},
        check=True,
        capture_output=True,
        timeout=TIMEOUT_S,
    )
    for path in generated.rglob("*"):
        if path.is_file():
            rel = path.relative_to(generated)
            assert (other / rel).read_bytes() == path.read_bytes(), f"{rel} differs in another process"
    for card in all_cards().values():
        page = (tmp_path / docs_pages.TASKS_DIR / f"{slug(card.id)}.md").read_text(encoding="utf-8")
        assert f"# {card.id}\n" in page
        headings = docs_pages.docstring_headings(docs_pages.env_class(card).__doc__)
        assert headings, f"{card.entry_point} has no '## ' sections in its docstring"
        for heading in headings:
            assert f"\n### {heading}\n" in page, f"{card.id}: docstring section {heading!r} missing"
        for human in (*card.train_humans, *card.test_humans):
            assert f"`{human}`" in page


def test_embedded_tables_keep_their_images(tmp_path: Path) -> None:
    # A leaderboard table linking an image next to it: the image becomes a file of the site.
    (tmp_path / "leaderboards" / "plots").mkdir(parents=True)
    (tmp_path / "leaderboards" / "plots" / "curve.png").write_bytes(b"png")
    (tmp_path / "leaderboards" / "suite.md").write_text(
        "# Leaderboard: the suite\n\n## Profiles\n\n![profiles](plots/curve.png) and [a file](x.json)\n"
    )
    pages = docs_pages.generated_pages(tmp_path)
    assert pages["leaderboards/plots/curve.png"] == tmp_path / "leaderboards" / "plots" / "curve.png"
    page = pages[docs_pages.LEADERBOARDS_PAGE]
    assert "## Leaderboard: the suite\n" in page and "### Profiles\n" in page
    assert "![profiles](leaderboards/plots/curve.png) and a file" in page


def test_mkdocs_build_strict(tmp_path: Path) -> None:
    missing = [m for m in ("mkdocs", "material") if importlib.util.find_spec(m) is None]
    if missing:
        message = f"{' and '.join(missing)} not installed: pip install -e '.[docs]'"
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)
    site = tmp_path / "site"
    done = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-d", str(site)],
        cwd=ROOT,
        env=_env(tmp_path),
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,
    )
    assert done.returncode == 0, f"mkdocs build --strict failed:\n{done.stderr[-4000:]}"
    assert (site / "index.html").is_file()
    for card in all_cards().values():
        assert (site / docs_pages.TASKS_DIR / slug(card.id) / "index.html").is_file(), card.id
    assert "# test:" not in (site / "add-a-method" / "index.html").read_text(encoding="utf-8")
