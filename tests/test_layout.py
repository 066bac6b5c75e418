"""The package's import structure, read from the source (nothing is imported): issue 27's rules.

Every ``import`` statement counts, those inside functions and under ``TYPE_CHECKING`` included: a
cycle held apart by an import inside a function is still a cycle. There is none; no module
imports another's private name; no script imports the CLI (their shared arguments are in
``hrc_bench.training.arguments``); the results package imports nothing above it.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "hrc_bench"


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imports(path: Path, package: str | None) -> list[tuple[str, list[str]]]:
    """(imported hrc_bench module, names taken from it) for every import statement of the file."""
    found: list[tuple[str, list[str]]] = []
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            found += [(a.name, []) for a in node.names if a.name.split(".")[0] == "hrc_bench"]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative: from the file's own package
                assert package is not None, f"{path}: a relative import outside the package"
                up = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*up, base] if base else up)
            if base.split(".")[0] == "hrc_bench":
                found.append((base, [a.name for a in node.names]))
    return found


def graph() -> dict[str, set[str]]:
    """hrc_bench module (without the package prefix) -> the hrc_bench modules it imports."""
    modules = {module_name(p): p for p in PACKAGE.rglob("*.py")}
    edges: dict[str, set[str]] = {m: set() for m in modules}
    for name, path in modules.items():
        package = ".".join(["hrc_bench", *path.parent.relative_to(PACKAGE).parts])  # for relative imports
        for target, names in imports(path, package):
            target = target.removeprefix("hrc_bench").removeprefix(".")
            for t in [f"{target}.{n}" if target else n for n in names] or [target]:
                if t in modules and t != name:  # `from hrc_bench.envs import common`: the module
                    edges[name].add(t)
                    break
            else:
                if target in modules and target != name:
                    edges[name].add(target)
    return edges


def cycles(edges: dict[str, set[str]]) -> set[frozenset[str]]:
    """Every elementary cycle's set of modules (Johnson-style search; the graph is small)."""
    found: set[frozenset[str]] = set()
    order = sorted(edges)

    def walk(start: str, node: str, path: list[str]) -> None:
        for nxt in edges[node]:
            if nxt == start:
                found.add(frozenset(path))
            elif nxt not in path and order.index(nxt) > order.index(start):
                walk(start, nxt, [*path, nxt])

    for start in order:
        walk(start, start, [start])
    return found


def test_there_is_no_import_cycle():
    found = sorted(sorted(c) for c in cycles(graph()))
    assert not found, f"import cycle(s) among hrc_bench modules: {found}"
    assert len(graph()) > 50  # the graph is read: every module of the package


RESULTS_MAY_IMPORT = {"", "cards", "io", "scoring", "protocol", "evaluation", "evaluation.seeding"}
"""What the results package may import besides itself: the layers below it, never the leaderboard."""


def test_the_results_package_imports_only_the_layers_below_it():
    edges = graph()
    up = {
        f"{m} -> {t}"
        for m in edges
        if m.startswith("results")
        for t in edges[m]
        if not t.startswith("results") and t not in RESULTS_MAY_IMPORT
    }
    assert not up, f"the results package imports what is above it: {sorted(up)}"
    assert any(m.startswith("results.") for m in edges)  # the package is there to check


def test_the_cycle_finder_sees_a_cycle_held_apart_by_an_import_inside_a_function(tmp_path):
    """The detector itself: a two-module cycle written with an import inside a function is found."""
    (tmp_path / "a.py").write_text("from hrc_bench import b\n")
    (tmp_path / "b.py").write_text("def f():\n    from hrc_bench.a import x\n    return x\n")
    edges = {"a": set(), "b": set()}
    for name in edges:
        for target, _ in imports(tmp_path / f"{name}.py", "hrc_bench"):
            edges[name].add(target.removeprefix("hrc_bench.") if target != "hrc_bench" else "b")
    assert cycles(edges) == {frozenset({"a", "b"})}


def test_no_module_imports_a_private_name_of_another():
    private = [
        f"{path.relative_to(ROOT)}: {target}.{n}"
        for path in [*PACKAGE.rglob("*.py"), *(ROOT / "baselines").glob("*.py")]
        for target, names in imports(path, "hrc_bench")
        for n in names
        if n.startswith("_") and not n.startswith("__")
    ]
    assert not private, f"private names imported across modules: {private}"


def test_no_script_imports_the_cli():
    scripts = sorted((ROOT / "baselines").glob("*.py"))
    found = {
        path.stem
        for path in scripts
        if any(
            target == "hrc_bench.cli" or (target == "hrc_bench" and "cli" in names)
            for target, names in imports(path, None)
        )
    }
    assert not found, (
        f"script(s) importing the CLI (take the shared arguments from hrc_bench.training): {sorted(found)}"
    )
    assert len(scripts) > 5
