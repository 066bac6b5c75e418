"""The leaderboards as one static, self-contained web page (``leaderboards/index.html``).

The page has a tab per :class:`Section` and sortable tables; it loads nothing from the network
(inline CSS and one inline script, pinned by a Content-Security-Policy) and works from ``file://``.
Without JavaScript every section is shown, one after another.

Every string is plain text and is escaped here. Links and image paths must be relative paths
inside the leaderboards folder; anything else (a URL scheme, an absolute path, a ``..`` segment)
is shown as plain text instead.

A table can be sorted from the URL: ``index.html#sort=<table-id>:<column>:<asc|desc>``, where the
table id is ``<section-id>-t<k>`` (``k`` and ``column`` count from 0). Clicking a column header
sorts by it (numbers highest first, text A to Z; a second click reverses). Numeric cells such as
``"0.93 [0.90, 0.95]"`` sort by their first number, and cells without one (``"-"``, ``""``) go last
either way; ties keep the order given.
"""

from __future__ import annotations

import base64
import hashlib
import re
from collections.abc import Sequence
from dataclasses import dataclass
from html import escape
from pathlib import Path

from hrc_bench.io import atomic_write_text


@dataclass(frozen=True)
class Table:
    """One sortable table."""

    title: str
    """Shown above the table, e.g. ``"Leaderboard"`` or ``"By human profile: slow"``."""
    header: list[str]
    """Column names, plain text."""
    rows: list[list[str]]
    """Display cells, plain text (escaped when rendered); each row as long as ``header``."""
    numeric: list[bool] | None = None
    """Per column: right-aligned and sorted by the cell's first number. ``None``: all text."""
    links: list[str | None] | None = None
    """Per row: a relative href for the row's last cell (e.g. ``"submissions/x.json"``), or ``None``."""
    note: str = ""
    """A plain-text paragraph under the title."""


@dataclass(frozen=True)
class Section:
    """One tab of the page."""

    id: str
    """The tab's id, e.g. ``"suite"`` or a task slug; reduced to ``[a-z0-9_-]`` for HTML."""
    title: str
    """The tab's label, e.g. ``"Suite"`` or ``"HRC/LetterAssembly-v0"``."""
    intro: str
    """A plain-text paragraph at the top of the section."""
    tables: list[Table]
    images: Sequence[tuple[str, str]] = ()
    """``(relative src, alt text)`` of plots, shown under the tables."""


# A relative path of plain segments: no scheme (no ':'), no leading '/' or '\', no '%' (a browser
# reads '%2e%2e' as '..'), no whitespace or control characters (a browser drops some of those).
_SAFE_SEGMENT = re.compile(r"[A-Za-z0-9_.~+=@,-]+")


def safe_relative_path(path: str) -> str | None:
    """``path`` if it is a plain relative path inside the page's folder, else ``None``."""
    segments = path.split("/")
    if not all(_SAFE_SEGMENT.fullmatch(s) and s not in (".", "..") for s in segments):
        return None
    return path


def _html_id(raw: str, taken: set[str]) -> str:
    base = re.sub(r"[^a-z0-9_-]+", "-", raw.lower()).strip("-") or "section"
    if not base[0].isalpha():
        base = "s-" + base
    html_id, n = base, 2
    while html_id in taken:  # two ids that reduce to the same text stay distinct
        html_id, n = f"{base}-{n}", n + 1
    taken.add(html_id)
    return html_id


def _e(text: object) -> str:
    return escape(str(text), quote=True)


_CSS = """
body { font: 15px/1.45 system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; margin: 0 auto;
  max-width: 1200px; padding: 0 1rem 2rem; color: #1b1b1b; background: #fff; }
h1 { font-size: 1.5rem; margin: 1rem 0 .5rem; }
h2 { font-size: 1.25rem; margin: 1rem 0 .25rem; }
h3 { font-size: 1.05rem; margin: 1.25rem 0 .25rem; }
nav.tabs { display: flex; flex-wrap: wrap; gap: .25rem; border-bottom: 2px solid #888;
  position: sticky; top: 0; background: #fff; padding-top: .5rem; z-index: 2; }
nav.tabs a { padding: .35rem .75rem; border: 1px solid #bbb; border-bottom: none;
  border-radius: 4px 4px 0 0; color: #1b1b1b; text-decoration: none; background: #f2f2f2; }
nav.tabs a[aria-selected="true"] { background: #1b4f8a; border-color: #1b4f8a; color: #fff; }
.js section.panel:not(.active) { display: none; }
.scroll { overflow-x: auto; }
table { border-collapse: collapse; margin: .25rem 0 1rem; }
th, td { padding: .3rem .6rem; border-bottom: 1px solid #ddd; text-align: left; white-space: nowrap; }
thead th { background: #e8edf3; border-bottom: 2px solid #888; }
tbody tr:nth-child(even) { background: #f6f8fa; }
th.num, td.num { text-align: right; font-variant-numeric: tabular-nums; }
th button { font: inherit; font-weight: bold; border: 0; background: none; padding: 0;
  cursor: pointer; color: inherit; }
th[aria-sort="ascending"] button::after { content: " \\25B2"; }
th[aria-sort="descending"] button::after { content: " \\25BC"; }
p.note, footer { color: #555; }
img { max-width: 100%; height: auto; display: block; margin: .5rem 0; }
"""

_SCRIPT = """
"use strict";
(function () {
  document.documentElement.classList.add("js");
  var tabs = Array.from(document.querySelectorAll("nav.tabs a"));
  var panels = Array.from(document.querySelectorAll("section.panel"));

  function showTab(id) {
    if (!panels.some(function (p) { return p.id === id; })) return;
    panels.forEach(function (p) { p.classList.toggle("active", p.id === id); });
    tabs.forEach(function (t) { t.setAttribute("aria-selected", String(t.dataset.tab === id)); });
  }

  var NUMBER = /[-+]?(?:\\d+\\.?\\d*|\\.\\d+)(?:[eE][-+]?\\d+)?/;
  function key(cell, numeric) {  // null: no value, sorts last
    var text = cell ? cell.textContent.trim() : "";
    if (numeric) { var m = text.match(NUMBER); return m ? parseFloat(m[0]) : null; }
    return text === "" || text === "-" ? null : text;
  }

  function sortTable(table, col, dir) {
    var heads = Array.from(table.tHead.rows[0].cells);
    if (!(col >= 0 && col < heads.length)) return false;
    var numeric = heads[col].classList.contains("num");
    var sign = dir === "desc" ? -1 : 1;
    var body = table.tBodies[0];
    var rows = Array.from(body.rows).map(function (r) {
      return { row: r, index: Number(r.dataset.row), key: key(r.cells[col], numeric) };
    });
    rows.sort(function (a, b) {
      if (a.key === null || b.key === null) {
        if (a.key !== b.key) return a.key === null ? 1 : -1;
      } else {
        var c = numeric ? a.key - b.key : a.key.localeCompare(b.key, "en");
        if (c !== 0) return c < 0 ? -sign : sign;
      }
      return a.index - b.index;  // stable: ties keep the order given
    });
    rows.forEach(function (r) { body.appendChild(r.row); });
    heads.forEach(function (h, j) {
      if (j === col) h.setAttribute("aria-sort", dir === "asc" ? "ascending" : "descending");
      else h.removeAttribute("aria-sort");
    });
    return true;
  }

  function applyHash() {
    var hash = location.hash.slice(1);
    var m = /^sort=([A-Za-z0-9_-]+):(\\d+):(asc|desc)$/.exec(hash);
    var table = m && document.getElementById(m[1]);
    if (table && table.matches("table.sortable") && sortTable(table, Number(m[2]), m[3])) {
      showTab(table.closest("section.panel").id);
    } else {
      showTab(hash);
    }
  }

  function keepInUrl(hash) {  // a sorted view or tab can be linked; not all browsers allow it on file://
    try { history.replaceState(null, "", "#" + hash); } catch (e) { /* the page still works */ }
  }

  tabs.forEach(function (t) {
    t.addEventListener("click", function (ev) {
      ev.preventDefault();
      showTab(t.dataset.tab);
      keepInUrl(t.dataset.tab);
    });
  });
  document.querySelectorAll("table.sortable").forEach(function (table) {
    Array.from(table.tHead.rows[0].cells).forEach(function (th, col) {
      th.querySelector("button").addEventListener("click", function () {
        var now = th.getAttribute("aria-sort");
        var dir = now ? (now === "ascending" ? "desc" : "asc") : (th.classList.contains("num") ? "desc" : "asc");
        sortTable(table, col, dir);
        keepInUrl("sort=" + table.id + ":" + col + ":" + dir);
      });
    });
  });
  window.addEventListener("hashchange", applyHash);
  applyHash();
})();
"""


def _csp_hash(source: str) -> str:
    digest = hashlib.sha256(source.encode("utf-8")).digest()
    return "'sha256-" + base64.b64encode(digest).decode("ascii") + "'"


# Only this page's own style and script run (pinned by hash, so an injected tag or handler would
# not); images may come from the page's folder, which is 'self' over http and file: from disk.
_CSP = (
    "default-src 'none'; img-src 'self' data: file:; "
    f"style-src {_csp_hash(_CSS)}; script-src {_csp_hash(_SCRIPT)}; base-uri 'none'; form-action 'none'"
)


def _table(table: Table, table_id: str) -> list[str]:
    width = len(table.header)
    numeric = table.numeric if table.numeric is not None else [False] * width
    if len(numeric) != width:
        raise ValueError(
            f"table {table.title!r}: numeric has {len(numeric)} entries for {width} columns; give one per column"
        )
    if table.links is not None and len(table.links) != len(table.rows):
        raise ValueError(
            f"table {table.title!r}: links has {len(table.links)} entries for {len(table.rows)} rows; "
            "give one per row (None for no link)"
        )
    num = [' class="num"' if n else "" for n in numeric]
    out = [f"<h3>{_e(table.title)}</h3>"]
    if table.note:
        out.append(f'<p class="note">{_e(table.note)}</p>')
    out.append(f'<div class="scroll"><table class="sortable" id="{table_id}">')
    heads = "".join(
        f'<th scope="col"{num[j]}><button type="button">{_e(h)}</button></th>'
        for j, h in enumerate(table.header)
    )
    out.append(f"<thead><tr>{heads}</tr></thead>")
    out.append("<tbody>")
    for i, row in enumerate(table.rows):
        if len(row) != width:
            raise ValueError(
                f"table {table.title!r}: row {i} has {len(row)} cells for {width} columns; give one per column"
            )
        cells = [_e(c) for c in row]
        href = safe_relative_path(table.links[i] or "") if table.links is not None else None
        if href is not None and cells:
            cells[-1] = f'<a href="{_e(href)}">{cells[-1]}</a>'
        out.append(
            f'<tr data-row="{i}">' + "".join(f"<td{num[j]}>{c}</td>" for j, c in enumerate(cells)) + "</tr>"
        )
    out.append("</tbody></table></div>")
    return out


def render_page(sections: list[Section], title: str = "hrc-bench leaderboards", generated: str = "") -> str:
    """The page's HTML: one tab per section, the first shown first. Deterministic for equal input."""
    if not sections:
        raise ValueError("render_page needs at least one Section; got none")
    taken: set[str] = set()
    ids = [_html_id(s.id, taken) for s in sections]
    out = [
        "<!DOCTYPE html>",
        '<html lang="en">',
        "<head>",
        '<meta charset="utf-8">',
        f'<meta http-equiv="Content-Security-Policy" content="{_CSP}">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>{_e(title)}</title>",
        f"<style>{_CSS}</style>",
        "</head>",
        "<body>",
        f"<h1>{_e(title)}</h1>",
        '<nav class="tabs" role="tablist">',
    ]
    for k, (section, html_id) in enumerate(zip(sections, ids, strict=True)):
        selected = "true" if k == 0 else "false"
        out.append(
            f'<a role="tab" href="#{html_id}" data-tab="{html_id}" aria-controls="{html_id}" '
            f'aria-selected="{selected}">{_e(section.title)}</a>'
        )
    out.append("</nav>")
    for k, (section, html_id) in enumerate(zip(sections, ids, strict=True)):
        active = " active" if k == 0 else ""
        out.append(f'<section class="panel{active}" id="{html_id}" role="tabpanel">')
        out.append(f"<h2>{_e(section.title)}</h2>")
        if section.intro:
            out.append(f"<p>{_e(section.intro)}</p>")
        for t, table in enumerate(section.tables):
            out += _table(table, f"{html_id}-t{t}")
        for src, alt in section.images:
            safe = safe_relative_path(src)
            if safe is None:
                out.append(f'<p class="note">{_e(alt)}</p>')  # refused path: the alt text stands in
            else:
                out.append(f'<img src="{_e(safe)}" alt="{_e(alt)}">')
        out.append("</section>")
    if generated:
        out.append(f"<footer><p>Generated {_e(generated)}.</p></footer>")
    out += [f"<script>{_SCRIPT}</script>", "</body>", "</html>", ""]
    return "\n".join(out)


def write_page(path: str | Path, sections: list[Section], **kw: str) -> Path:
    """Write :func:`render_page` ``(sections, **kw)`` to ``path`` atomically; return the path."""
    return atomic_write_text(path, render_page(sections, **kw))
