"""The package's layout and import structure, read from the source (nothing is imported): issue 27's rules.

A package per task holds what is only that task's; a package per shared concern holds the rest;
the top level holds a handful of modules. Every ``import`` statement counts, those inside
functions and under ``TYPE_CHECKING`` included: a cycle held apart by an import inside a function
is still a cycle. There is none; no module imports another's private name; no script imports the
CLI (their shared arguments are in ``hrc_bench.training.arguments``); the results package imports
nothing above it; no shared package imports a task's, and no task imports another's (the CLI,
the top of the graph, finds a task's pieces through its card, where it can).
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


RESULTS_MAY_IMPORT = {
    "",
    "cards",
    "io",
    "evaluation",
    "evaluation.scoring",
    "evaluation.protocol",
    "evaluation.seeding",
}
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


TASKS = ("letter_assembly", "warehouse_collect", "station_assist", "cobot_pick_place", "teleop_assist")
SHARED = ("envs", "humans", "algos", "evaluation", "results", "leaderboard", "training")
TOP_LEVEL = {"__init__", "cards", "cli", "io", "registration"}


def test_the_top_level_is_a_handful_of_modules_and_a_package_per_task_and_concern():
    modules = {p.stem for p in PACKAGE.glob("*.py")}
    packages = {p.name for p in PACKAGE.iterdir() if (p / "__init__.py").exists()}
    assert modules == TOP_LEVEL, (
        f"top-level modules besides {sorted(TOP_LEVEL)}: {sorted(modules - TOP_LEVEL)}"
    )
    assert packages == {*TASKS, *SHARED}, sorted(packages ^ {*TASKS, *SHARED})


def test_each_task_package_holds_its_env_human_profiles_expert_and_what_its_card_registers():
    """A card's entry points, expert, profiles, datasets and driver are all in its task's package."""
    import tomllib

    for card in sorted((ROOT / "tasks").glob("*.toml")):
        data = tomllib.loads(card.read_text())
        package = f"hrc_bench.{card.stem}"
        assert {"env.py", "human.py", "expert.py"} <= {p.name for p in (PACKAGE / card.stem).glob("*.py")}, (
            card.stem
        )
        named = [
            data["task"][k]
            for k in (
                "entry_point",
                "vector_entry_point",
                "expert",
                "datasets",
                "driver",
                "training_column",
                "model_policy",
            )
            if k in data["task"]
        ]
        named.append(data["humans"]["profiles"])
        outside = [n for n in named if not n.partition(":")[0].startswith(package + ".")]
        assert not outside, f"{card.name} names pieces outside {package}: {outside}"


def test_shared_packages_import_no_task_and_tasks_import_no_other_task():
    edges = graph()
    crossing = sorted(
        f"{m} -> {t}"
        for m in edges
        for t in edges[m]
        if t.split(".")[0] in TASKS and m.split(".")[0] != t.split(".")[0] and m != "cli"
    )
    assert not crossing, f"imports of a task's package from outside it: {crossing}"
    assert any(m.startswith("teleop_assist.") for m in edges)  # the task packages are in the graph


TEMPLATE = ("Description", "Action Space", "Observation Space", "Rewards", "Starting State", "Episode End")
"""Gymnasium's env docstring sections, in order; a task's own (Human Model, Safety, ...) come after
them, then Arguments and Version History last."""


def test_every_env_docstring_follows_gymnasiums_template():
    import re
    import tomllib

    for card in sorted((ROOT / "tasks").glob("*.toml")):
        module, _, cls = tomllib.loads(card.read_text())["task"]["entry_point"].partition(":")
        tree = ast.parse((ROOT / (module.replace(".", "/") + ".py")).read_text())
        node = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == cls)
        sections = re.findall(r"^## (.+)$", ast.get_docstring(node) or "", re.M)
        assert tuple(sections[: len(TEMPLATE)]) == TEMPLATE, f"{cls}: {sections}"
        assert sections[-2:] == ["Arguments", "Version History"], f"{cls}: {sections}"
        assert all(w[0].isupper() for s in sections for w in s.split()), f"{cls}: {sections}"
