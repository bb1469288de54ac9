"""Every module of src/ imports only what docs/development.md's layering tables allow, and
every package declares (package.xml, setup.py) the workspace packages it imports.

The tables are read from the document itself (the Markdown tables following the
``<!-- layering: ... -->`` markers), so the document is the single source. Imports are
found with ``ast`` in the whole module, function bodies included.
"""

from __future__ import annotations

import ast
import re
from dataclasses import dataclass
from pathlib import Path

import pytest
from catkin_pkg.package import parse_package

REPO_ROOT = Path(__file__).resolve().parents[3]
DOC = REPO_ROOT / "docs" / "development.md"
PACKAGES = sorted(p.parent.name for p in (REPO_ROOT / "src").glob("*/package.xml"))
#: Top-level modules that are a middleware: the ROS client library, generated message
#: and service packages, Zenoh. (``node_runtime``, the seam over them, is a package of
#: ours: the "may import" column governs it.)
MIDDLEWARE = {
    "rclpy", "rcl_interfaces", "rosidl_runtime_py", "rosidl_parser", "builtin_interfaces",
    "std_msgs", "sensor_msgs", "diagnostic_msgs", "rosgraph_msgs", "zenoh",
}


@dataclass(frozen=True)
class Import:
    """One import statement of a module: the module it names, where."""

    module: str  # dotted name of the importing module
    target: str  # dotted name imported (absolute)
    path: Path
    line: int

    def __str__(self) -> str:
        where = f"{self.path.relative_to(REPO_ROOT)}:{self.line}"
        return f"{where}: {self.module} imports {self.target}"


def _tables(text: str) -> dict[str, list[list[str]]]:
    """Rows (cells, code marks stripped) of each table after a ``<!-- layering: X -->``."""
    tables: dict[str, list[list[str]]] = {}
    lines = text.splitlines()
    for i, line in enumerate(lines):
        marker = re.fullmatch(r"<!-- layering: (.+) -->", line.strip())
        if not marker:
            continue
        rows = []
        for row in lines[i + 1:]:
            if not row.startswith("|"):
                break
            cells = [c.strip() for c in row.strip().strip("|").split("|")]
            if set("".join(cells)) <= set("-: "):
                continue  # the separator row
            rows.append([c.replace("`", "") for c in cells])
        tables[marker.group(1)] = rows[1:]  # without the header row
    return tables


def _names(cell: str) -> set[str]:
    return set() if cell.strip() == "nothing" else {n.strip() for n in cell.split(",")}


@dataclass(frozen=True)
class Rules:
    may_import: dict[str, set[str]]  # package or module -> workspace packages it may import
    middleware: dict[str, bool]
    imported_only_by: dict[str, set[str]]

    def row(self, module: str) -> str:
        """The most specific row for ``module`` (the longest matching prefix)."""
        parts = module.split(".")
        for cut in range(len(parts), 0, -1):
            key = ".".join(parts[:cut])
            if key in self.may_import:
                return key
        raise AssertionError(f"{module}: no row in the layering table of {DOC.name}")


def _rules(text: str) -> Rules:
    tables = _tables(text)
    main = tables["package or module | may import (of ours) | middleware"]
    only = tables["module | imported only by"]
    return Rules(
        may_import={r[0]: _names(r[1]) for r in main},
        middleware={r[0]: r[2] == "yes" for r in main},
        imported_only_by={r[0]: _names(r[1]) for r in only},
    )


def _module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _imports(path: Path, module: str) -> list[Import]:
    """Every import of the file, relative ones made absolute."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [Import(module, alias.name, path, node.lineno) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if node.module is None or node.level:
                found += [Import(module, f"{target}.{a.name}", path, node.lineno)
                          for a in node.names]
            else:
                found.append(Import(module, target, path, node.lineno))
    return found


def _package_modules(name: str) -> list[tuple[str, Path]]:
    root = REPO_ROOT / "src" / name
    return [(_module_name(p, root), p) for p in sorted((root / name).rglob("*.py"))]


@pytest.fixture(scope="module")
def rules() -> Rules:
    return _rules(DOC.read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def all_imports() -> list[Import]:
    return [imp for name in PACKAGES for module, path in _package_modules(name)
            for imp in _imports(path, module)]


def test_every_package_has_a_row(rules: Rules) -> None:
    assert set(PACKAGES) <= set(rules.may_import), (
        f"packages without a row in {DOC.name}: {sorted(set(PACKAGES) - set(rules.may_import))}")
    for names in rules.may_import.values():
        assert names <= set(PACKAGES), names


def test_modules_import_only_what_the_table_allows(rules: Rules, all_imports: list[Import]
                                                   ) -> None:
    bad = []
    for imp in all_imports:
        row = rules.row(imp.module)
        own = imp.module.split(".")[0]
        top = imp.target.split(".")[0]
        if top in MIDDLEWARE and top != own and not rules.middleware[row]:
            bad.append(f"{imp} (a middleware; {row} may import none)")
        elif top in PACKAGES and top != own and top not in rules.may_import[row]:
            bad.append(f"{imp} ({row} may import {sorted(rules.may_import[row]) or 'nothing'}"
                       " of ours)")
    assert not bad, "imports the layering table does not allow:\n" + "\n".join(bad)


def test_the_pipeline_is_imported_only_from_above(rules: Rules, all_imports: list[Import]
                                                  ) -> None:
    bad = []
    for imp in all_imports:
        for module, allowed in rules.imported_only_by.items():
            hit = imp.target == module or imp.target.startswith(module + ".")
            if hit and imp.module != module and imp.module not in allowed:
                bad.append(f"{imp} (only {sorted(allowed) or 'nothing'} may)")
    assert not bad, "\n".join(bad)


def test_the_check_finds_what_it_is_for(tmp_path: Path) -> None:
    """The parser and the rules catch a forbidden import inside a function."""
    doc = (
        "<!-- layering: package or module | may import (of ours) | middleware -->\n"
        "| package or module | may import (of ours) | middleware |\n|---|---|---|\n"
        "| `a` | nothing | no |\n| `a.node` | `b` | yes |\n\n"
        "<!-- layering: module | imported only by -->\n"
        "| module | imported only by |\n|---|---|\n| `a.top` | nothing |\n"
    )
    rules = _rules(doc)
    assert rules.may_import == {"a": set(), "a.node": {"b"}}
    assert rules.row("a.node.x") == "a.node" and rules.row("a.core") == "a"
    assert rules.imported_only_by == {"a.top": set()}
    src = tmp_path / "a" / "core.py"
    src.parent.mkdir()
    src.write_text("def f():\n    import rclpy\n    from .top import main\n")
    targets = [i.target for i in _imports(src, "a.core")]
    assert targets == ["rclpy", "a.top.main"]


def _declared(name: str) -> tuple[set[str], set[str], set[str]]:
    """(exec_depend, test_depend, install_requires) of a package, workspace names only."""
    pkg = parse_package(str(REPO_ROOT / "src" / name / "package.xml"))
    tree = ast.parse((REPO_ROOT / "src" / name / "setup.py").read_text())
    requires: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.keyword) and node.arg == "install_requires":
            requires = set(ast.literal_eval(node.value))
    ours = set(PACKAGES)
    return ({d.name for d in pkg.exec_depends} & ours, {d.name for d in pkg.test_depends} & ours,
            requires & ours)


@pytest.mark.parametrize("name", PACKAGES)
def test_packages_declare_the_workspace_packages_they_import(name: str,
                                                             all_imports: list[Import]) -> None:
    exec_deps, test_deps, requires = _declared(name)
    used = {imp.target.split(".")[0] for imp in all_imports
            if imp.module.split(".")[0] == name} & set(PACKAGES) - {name}
    assert used <= exec_deps, f"{name}/package.xml lacks exec_depend {sorted(used - exec_deps)}"
    assert used <= requires, f"{name}/setup.py lacks install_requires {sorted(used - requires)}"
    assert requires == exec_deps, f"{name}: setup.py and package.xml list different packages"
    tests = REPO_ROOT / "test" / "core" / name
    tested = {i.target.split(".")[0] for p in sorted(tests.rglob("*.py"))
              for i in _imports(p, p.stem)} & set(PACKAGES) - {name}
    assert tested <= exec_deps | test_deps, (
        f"test/core/{name} imports {sorted(tested - exec_deps - test_deps)}, not a dependency")
