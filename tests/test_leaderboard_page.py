"""The static leaderboard page: escaping, safe links, determinism, and (in headless Chromium) sorting.

The browser tests skip where no Chromium is installed, but fail under CI (``CI`` set) or with
``HRC_REQUIRE_BROWSER=1``: ``make test`` installs Chromium first where it can (``.ci/browser``), so a
skip under CI would hide a defect.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import pytest

from hrc_bench.leaderboard.page import Section, Table, render_page, safe_relative_path, write_page

HOSTILE = "<script>alert(1)</script><img src=x onerror=alert(2)>"


def _sections() -> list[Section]:
    suite = Table(
        title="Leaderboard",
        header=["Method", "Success IQM [95% CI]", "Submission"],
        rows=[
            ["dqfd", "0.50 [0.40, 0.60]", "dqfd.json"],
            [HOSTILE, "0.93 [0.90, 0.95]", "evil.json"],
            ["random", "-", "random.json"],
            ["td3", "0.07 [0.00, 0.10]", "td3.json"],
            ["bc", "0.50 [0.45, 0.55]", "bc.json"],  # ties with dqfd: keeps the order given
        ],
        numeric=[False, True, False],
        links=[
            "submissions/dqfd_letter_assembly_full.json",
            "javascript:alert(3)",
            "../x",
            "http://example.com/x",
            None,
        ],
        note="Interquartile mean over train seeds.",
    )
    by_human = Table(
        title="By human profile: slow",
        header=["Method", "Return"],
        rows=[["a", "2"], ["b", "-1.5"], ["c", ""], ["d", "12"], ["e", "0.07 [0.00, 0.10]"]],
        numeric=[False, True],
    )
    return [
        Section(id="suite", title="Suite", intro="All tasks.", tables=[suite]),
        Section(
            id="letter_assembly",
            title="HRC/LetterAssembly-v0",
            intro="One task.",
            tables=[suite, by_human],
            images=[("plots/letter_assembly.png", "learning curves"), ("https://x.org/a.png", "remote plot")],
        ),
    ]


class _Dom(HTMLParser):
    """The start tags of a page, and per table (by id) its rows' ``data-row`` and cell texts, in order."""

    def __init__(self, text: str):
        super().__init__(convert_charrefs=True)
        self.tags: list[tuple[str, dict[str, str | None]]] = []
        self.rows: dict[str, list[int]] = {}
        self.cells: dict[str, list[list[str]]] = {}
        self._table: str | None = None
        self._cell: list[str] | None = None
        self.feed(text)
        self.close()

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.tags.append((tag, a))
        if tag == "table":
            self._table = a.get("id") or ""
            self.rows[self._table], self.cells[self._table] = [], []
        elif tag == "tr" and self._table is not None and "data-row" in a:
            self.rows[self._table].append(int(a["data-row"] or -1))
            self.cells[self._table].append([])
        elif tag == "td" and self._table is not None:
            self._cell = []

    def handle_endtag(self, tag):
        if tag == "table":
            self._table = None
        elif tag == "td" and self._cell is not None and self._table is not None:
            self.cells[self._table][-1].append("".join(self._cell))
            self._cell = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)

    def find(self, tag: str, **attrs: str) -> list[dict[str, str | None]]:
        return [a for t, a in self.tags if t == tag and all(a.get(k) == v for k, v in attrs.items())]


def _assert_nothing_injected(dom: _Dom) -> None:
    assert len(dom.find("script")) == 1  # the page's own
    assert dom.find("img", src="x") == []
    assert not any("onerror" in attrs for _, attrs in dom.tags)
    hostile_row = dom.rows["suite-t0"].index(1)  # wherever sorting put it
    assert dom.cells["suite-t0"][hostile_row][0] == HOSTILE  # shown as text


# --- the HTML itself --------------------------------------------------------------------------


def test_hostile_method_name_is_text():
    page = render_page(_sections())
    assert "&lt;script&gt;alert(1)&lt;/script&gt;&lt;img src=x onerror=alert(2)&gt;" in page
    assert "<script>alert" not in page
    assert not re.search(r"<[a-z][^<>]*\bonerror\s*=", page, re.IGNORECASE)
    _assert_nothing_injected(_Dom(page))


@pytest.mark.parametrize(
    "path",
    [
        "javascript:alert(1)",
        "JavaScript:alert(1)",
        " javascript:alert(1)",
        "java\tscript:alert(1)",
        "data:image/png;base64,AAAA",
        "mailto:a@b.c",
        "http://example.com/x.json",
        "https://example.com/x.png",
        "//example.com/x",
        "/etc/passwd",
        "\\\\host\\share",
        "a\\..\\b",
        "../x",
        "a/../../x",
        "a/%2e%2e/x",
        "a//b",
        "a/./b",
        'x" onmouseover="alert(1)',
        "",
    ],
)
def test_unsafe_paths_are_refused(path):
    assert safe_relative_path(path) is None


@pytest.mark.parametrize(
    "path", ["submissions/dqfd_letter_assembly_full.json", "plots/letter_assembly.png", "x.csv"]
)
def test_relative_paths_are_kept(path):
    assert safe_relative_path(path) == path


def test_unsafe_links_and_images_render_as_text():
    dom = _Dom(render_page(_sections()))
    hrefs = [a["href"] for a in dom.find("a") if not (a["href"] or "").startswith("#")]
    assert hrefs == ["submissions/dqfd_letter_assembly_full.json"] * 2  # the suite and the task table
    assert [a["src"] for a in dom.find("img")] == ["plots/letter_assembly.png"]
    assert dom.cells["suite-t0"][1][2] == "evil.json"  # the cell stays, without its link
    assert "remote plot" in render_page(_sections())


def test_page_loads_nothing_from_the_network():
    page = render_page(_sections())
    assert not re.search(r"(?:src|href|action)\s*=\s*[\"']?\s*(?:[a-z][a-z0-9+.-]*:|//)", page, re.IGNORECASE)
    assert "http://" not in page and "https://" not in page
    assert "@import" not in page and "url(" not in page
    (csp,) = _Dom(page).find("meta", **{"http-equiv": "Content-Security-Policy"})
    assert (csp["content"] or "").startswith("default-src 'none'; img-src 'self' data: file:;")


def test_tabs_and_table_ids():
    sections = [*_sections(), Section(id="HRC/Odd Id!", title="Odd", intro="", tables=[])]
    sections.append(Section(id="hrc-odd-id", title="Same id once reduced", intro="", tables=[]))
    dom = _Dom(render_page(sections))
    ids = ["suite", "letter_assembly", "hrc-odd-id", "hrc-odd-id-2"]
    tabs = dom.find("a", role="tab")
    assert [t["data-tab"] for t in tabs] == ids
    assert [t["aria-selected"] for t in tabs] == ["true", "false", "false", "false"]
    assert [s["id"] for s in dom.find("section")] == ids
    assert dom.find("section")[0]["class"] == "panel active"
    assert list(dom.rows) == ["suite-t0", "letter_assembly-t0", "letter_assembly-t1"]
    assert dom.rows["letter_assembly-t1"] == [0, 1, 2, 3, 4]
    assert [th.get("class") for th in dom.find("th")][:3] == [None, "num", None]


def test_rows_must_match_the_header():
    bad = Table(title="T", header=["a", "b"], rows=[["1"]])
    with pytest.raises(ValueError, match="row 0 has 1 cells for 2 columns"):
        render_page([Section(id="s", title="S", intro="", tables=[bad])])


def test_page_is_deterministic(tmp_path):
    first = write_page(tmp_path / "a" / "index.html", _sections(), generated="from 5 submissions")
    second = write_page(tmp_path / "b" / "index.html", _sections(), generated="from 5 submissions")
    assert first.read_bytes() == second.read_bytes()
    assert b"from 5 submissions" in first.read_bytes()


# --- in headless Chromium ---------------------------------------------------------------------


def _chromium() -> str:
    found = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
    if found:
        return found
    why = "no chromium, chromium-browser or google-chrome on PATH; install one (Debian: apt-get install chromium)"
    if os.environ.get("CI", "") not in ("", "0", "false") or os.environ.get("HRC_REQUIRE_BROWSER") == "1":
        pytest.fail(f"{why}; CI / HRC_REQUIRE_BROWSER=1 requires the browser tests to run")
    pytest.skip(why)


@pytest.fixture(scope="module")
def page(tmp_path_factory) -> Path:
    return write_page(tmp_path_factory.mktemp("leaderboards") / "index.html", _sections())


def _run_chromium(tmp_path: Path, *args: str) -> str:
    command = [
        _chromium(),
        "--headless=new",
        "--no-sandbox",  # CI runs as root, where Chromium's sandbox cannot start
        "--disable-gpu",
        "--disable-dev-shm-usage",
        "--no-first-run",
        "--disable-extensions",
        f"--user-data-dir={tmp_path / 'profile'}",
        "--virtual-time-budget=3000",
        *args,
    ]
    done = subprocess.run(command, capture_output=True, text=True, timeout=60, check=False)
    assert done.returncode == 0, f"chromium exited {done.returncode}: {done.stderr[-2000:]}"
    return done.stdout


def test_browser_sorts_numbers_descending(page, tmp_path):
    dom = _Dom(_run_chromium(tmp_path, "--dump-dom", page.as_uri() + "#sort=suite-t0:1:desc"))
    assert "js" in (dom.find("html")[0].get("class") or "")  # the script ran under the page's CSP
    assert dom.rows["suite-t0"] == [1, 0, 4, 3, 2]  # 0.93, 0.50, 0.50 (given order), 0.07, "-" last
    assert dom.rows["letter_assembly-t0"] == [0, 1, 2, 3, 4]  # other tables untouched
    assert [th.get("aria-sort") for th in dom.find("th")[:3]] == [None, "descending", None]
    _assert_nothing_injected(dom)


def test_browser_sorts_ascending_and_opens_the_tab(page, tmp_path):
    dom = _Dom(_run_chromium(tmp_path, "--dump-dom", page.as_uri() + "#sort=letter_assembly-t1:1:asc"))
    assert dom.rows["letter_assembly-t1"] == [1, 4, 0, 3, 2]  # -1.5, 0.07, 2, 12 (as numbers), "" last
    sections = {s["id"]: s["class"] for s in dom.find("section")}
    assert sections == {"suite": "panel", "letter_assembly": "panel active"}
    _assert_nothing_injected(dom)


def test_browser_screenshot(page, tmp_path):
    png = tmp_path / "page.png"
    _run_chromium(tmp_path, f"--screenshot={png}", "--window-size=1280,900", page.as_uri())
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert png.stat().st_size > 5_000
