"""The layout's one-way rule, read from the import graph (DESIGN.md, issue 8).

reproductions -> applications -> core. The core (systems, costs, bases, oracles, solvers,
learners, simulate, mesh, ...) imports neither ``adpkit.applications`` nor
``adpkit.reproductions``; ``applications`` never imports ``reproductions``. The command-line
tooling (cli, __main__, sweep, report) sits above everything and may import all of it.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import adpkit

PACKAGE = Path(adpkit.__file__).parent
TOOLING = {"adpkit.cli", "adpkit.__main__", "adpkit.sweep", "adpkit.report"}


def module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def imported_modules(path: Path) -> set[str]:
    """Every adpkit module that ``path`` imports, at module level or inside functions."""
    return imports_of(path.read_text(), module_name(path), path.name == "__init__.py")


def imports_of(source: str, name: str, is_package: bool) -> set[str]:
    package = name if is_package else name.rsplit(".", 1)[0]
    out: set[str] = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            out.add(mod)
            out.update(f"{mod}.{a.name}" for a in node.names)
    return {m for m in out if m == "adpkit" or m.startswith("adpkit.")}


def layer(module: str) -> str:
    if module in TOOLING:
        return "tooling"
    for top in ("applications", "reproductions"):
        if module == f"adpkit.{top}" or module.startswith(f"adpkit.{top}."):
            return top
    return "core"


ALLOWED = {
    "core": {"core"},
    "applications": {"core", "applications"},
    "reproductions": {"core", "applications", "reproductions"},
    "tooling": {"core", "applications", "reproductions", "tooling"},
}

MODULES = sorted(PACKAGE.rglob("*.py"))


def test_the_layers_exist():
    layers = {layer(module_name(p)) for p in MODULES}
    assert layers == {"core", "applications", "reproductions", "tooling"}
    assert (PACKAGE / "applications" / "engine.py").exists()
    assert not (PACKAGE / "experiments").exists()


@pytest.mark.parametrize("path", MODULES, ids=lambda p: module_name(p))
def test_imports_point_one_way(path: Path):
    here = layer(module_name(path))
    bad = sorted(m for m in imported_modules(path) if layer(m) not in ALLOWED[here])
    assert not bad, f"{module_name(path)} ({here}) imports {bad}"


def test_the_checker_sees_a_violation():
    """The rule can fail: absolute, relative and function-local imports upward are all seen."""
    src = (
        "from ..applications import engine\n"
        "def f():\n    import adpkit.reproductions.base\n"
        "from adpkit.costs import QuadraticCost\n"
    )
    mods = imports_of(src, "adpkit.solvers.fake", is_package=False)
    bad = sorted(m for m in mods if layer(m) not in ALLOWED["core"])
    assert bad == ["adpkit.applications", "adpkit.applications.engine",
                   "adpkit.reproductions.base"]
