"""The package's layers: no module imports a higher layer, and no two modules import each other.

Every subpackage and top-level module of ``src/rmms_cli`` has a layer in :data:`LAYERS` (low to high); a
module may import only from its own layer or a lower one. Every ``import`` and ``from ... import`` of an
``rmms_cli`` module counts, at module level and inside functions (a lazy import is still a dependency);
only the imports under ``if TYPE_CHECKING:`` (annotations, never run) are exempt. The same imports make
the graph in which no cycle is allowed.

A name of the package root's lazy table (``from rmms_cli import load_assembly``, see ``_EXPORTS`` in
``rmms_cli/__init__.py``) counts as an import of the module that defines it. A package's implicit import
of its parents (``import rmms_cli.ik.steps`` runs ``rmms_cli/ik/__init__.py`` first) is not an edge: it
is how Python imports, not a dependency the code chose.
"""

from __future__ import annotations

import ast
import itertools
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[2] / "src" / "rmms_cli"

#: Subpackage or top-level module (``__init__`` is the package root) -> its layer, low to high.
LAYERS: dict[str, int] = {
    "__init__": 0,  # the package root: its code imports nothing of the package (its names are lazy, see above)
    "errors": 0,
    "limits": 0,
    "typing": 0,
    "process": 0,
    "spatial": 1,
    "modular": 2,
    "dh": 3,
    "kinematics": 4,
    "ik": 5,
    "dynamics": 5,  # inertias and the RNEA on the DH table: above kinematics, beside ik (neither uses the other)
    "collision": 5,  # primitives on the DH links: beside dynamics, whose placement of the inertials it uses
    "formats": 6,
    "arm": 7,
    "batch": 8,
    "plotting": 8,
    "experiments": 9,
    "design": 9,
    "cli": 10,
    "__main__": 11,
}


@dataclass(frozen=True)
class Import:
    """One import of a package module by another: where it is written and whether it runs at import time."""

    source: str  #: the importing module, dotted
    path: Path  #: its file
    line: int
    target: str  #: the imported module, dotted
    lazy: bool  #: inside a function (runs when the function is called)

    def where(self, root: Path) -> str:
        return f"{self.path.relative_to(root.parent.parent).as_posix()}:{self.line}"


def module_name(path: Path, root: Path) -> str:
    """``root/ik/steps.py`` -> ``rmms_cli.ik.steps``; a package's ``__init__.py`` is the package."""
    parts = path.relative_to(root.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules(root: Path) -> dict[str, Path]:
    """Every module of the package, dotted name -> file."""
    return {module_name(path, root): path for path in sorted(root.rglob("*.py"))}


def unit(module: str, root: Path) -> str:
    """The entry of :data:`LAYERS` a module belongs to: its top-level subpackage or module."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def undeclared(root: Path) -> list[str]:
    """Subpackages and top-level modules of the package with no layer in :data:`LAYERS`."""
    found = {unit(name, root) for name in modules(root)}
    return sorted(found - set(LAYERS))


def _root_exports(root: Path) -> dict[str, str]:
    """The package root's lazy names (``_EXPORTS``): public name -> the module that defines it."""
    init = root / "__init__.py"
    if not init.exists():
        return {}
    for node in ast.parse(init.read_text(encoding="utf-8")).body:
        target = node.targets[0] if isinstance(node, ast.Assign) and len(node.targets) == 1 else getattr(node, "target", None)
        if isinstance(target, ast.Name) and target.id == "_EXPORTS" and getattr(node, "value", None) is not None:
            return ast.literal_eval(node.value)
    return {}


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _known(name: str, known: dict[str, Path]) -> str | None:
    """The longest prefix of ``name`` that is a module of the package (``a.b.c`` -> ``a.b`` if ``c`` is a name in it)."""
    parts = name.split(".")
    for end in range(len(parts), 0, -1):
        candidate = ".".join(parts[:end])
        if candidate in known:
            return candidate
    return None


def _targets(node: ast.Import | ast.ImportFrom, source: str, is_package: bool, known: dict[str, Path],
             exports: dict[str, str], package: str) -> list[str]:
    """The package modules one import statement of module ``source`` imports."""
    if isinstance(node, ast.Import):
        return [t for a in node.names if (t := _known(a.name, known))]
    if node.level:  # relative: from the importing module's package, up level - 1
        base = source.split(".") if is_package else source.split(".")[:-1]
        base = base[: len(base) - (node.level - 1)]
        absolute = ".".join(base + ([node.module] if node.module else []))
    else:
        absolute = node.module or ""
    if absolute != package and not absolute.startswith(package + "."):
        return []
    out = []
    for alias in node.names:
        if absolute == package and alias.name in exports:
            out.append(_known(exports[alias.name], known) or exports[alias.name])
        elif f"{absolute}.{alias.name}" in known:
            out.append(f"{absolute}.{alias.name}")
        elif t := _known(absolute, known):
            out.append(t)
    return out


def _statements(node: ast.AST, lazy: bool = False) -> Iterator[tuple[ast.Import | ast.ImportFrom, bool]]:
    """Every import statement under ``node`` that can run, with whether it is inside a function."""
    for child in ast.iter_child_nodes(node):
        if isinstance(child, ast.If) and _is_type_checking(child.test):
            for sub in child.orelse:  # the else branch runs
                yield from _statements(ast.Module(body=[sub], type_ignores=[]), lazy)
        elif isinstance(child, (ast.Import, ast.ImportFrom)):
            yield child, lazy
        else:
            yield from _statements(child, lazy or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)))


def imports(root: Path) -> list[Import]:
    """Every import of a package module by a package module (not those under ``if TYPE_CHECKING:``)."""
    known = modules(root)
    exports = _root_exports(root)
    found: list[Import] = []
    for source, path in known.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for node, lazy in _statements(tree):
            for target in _targets(node, source, path.name == "__init__.py", known, exports, root.name):
                if target != source:
                    found.append(Import(source, path, node.lineno, target, lazy))
    return found


def upward(root: Path) -> list[str]:
    """Every import of a higher layer, as ``file:line: module (layer) imports module (layer)``."""
    out = []
    for imp in imports(root):
        src, dst = unit(imp.source, root), unit(imp.target, root)
        if src in LAYERS and dst in LAYERS and LAYERS[dst] > LAYERS[src]:
            kind = " (inside a function)" if imp.lazy else ""
            out.append(
                f"{imp.where(root)}: {imp.source} (layer {LAYERS[src]} {src}) imports {imp.target} "
                f"(layer {LAYERS[dst]} {dst}){kind}"
            )
    return out


def cycles(root: Path) -> list[str]:
    """One cycle of each group of modules that import one another (a strongly connected component), with its imports."""
    edges: dict[str, dict[str, Import]] = {}
    for imp in imports(root):
        edges.setdefault(imp.source, {}).setdefault(imp.target, imp)
    graph = {name: sorted(targets) for name, targets in edges.items()}

    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []

    def connect(node: str) -> None:  # Tarjan's algorithm
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for nxt in graph.get(node, []):
            if nxt not in index:
                connect(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in on_stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            component = []
            while True:
                top = stack.pop()
                on_stack.discard(top)
                component.append(top)
                if top == node:
                    break
            if len(component) > 1:
                components.append(sorted(component))

    for name in sorted(graph):
        if name not in index:
            connect(name)

    out = []
    for component in sorted(components):
        members = set(component)
        start = component[0]
        previous: dict[str, str] = {}
        queue = [start]
        while queue and start not in previous:  # the shortest way back to start (breadth first)
            node = queue.pop(0)
            for nxt in graph.get(node, []):
                if nxt in members and nxt not in previous:
                    previous[nxt] = node
                    queue.append(nxt)
        path = [start]
        while len(path) == 1 or path[-1] != start:
            path.append(previous[path[-1]])
        path.reverse()
        steps = [f"{a} -> {b} ({edges[a][b].where(root)}{', inside a function' if edges[a][b].lazy else ''})" for a, b in itertools.pairwise(path)]
        others = f" [the group also holds {', '.join(sorted(members - set(path)))}]" if members - set(path) else ""
        out.append("import cycle: " + "; ".join(steps) + others)
    return out


def test_every_subpackage_and_module_has_a_layer():
    missing = undeclared(PACKAGE)
    assert not missing, "no layer in tests/architecture/test_layers.py LAYERS for: " + ", ".join(missing)


def test_every_layer_entry_exists():
    stale = sorted(set(LAYERS) - {unit(name, PACKAGE) for name in modules(PACKAGE)})
    assert not stale, "LAYERS names what the package no longer has: " + ", ".join(stale)


def test_no_module_imports_a_higher_layer():
    found = upward(PACKAGE)
    assert not found, "imports of a higher layer:\n" + "\n".join(found)


def test_no_import_cycle():
    found = cycles(PACKAGE)
    assert not found, "\n".join(found)


# --- the checker itself, on planted package trees -----------------------------------------------------


def _tree(root: Path, files: dict[str, str]) -> Path:
    package = root / "src" / "rmms_cli"
    for rel, text in {"__init__.py": "", **files}.items():
        path = package / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
    return package


def test_the_checker_names_an_upward_import(tmp_path):
    package = _tree(
        tmp_path,
        {
            "spatial/__init__.py": "",
            "spatial/se3.py": "import numpy\n\n\ndef f():\n    from rmms_cli.formats.load import load_assembly\n    return load_assembly\n",
            "formats/__init__.py": "",
            "formats/load.py": "from rmms_cli.spatial import se3\n\n\ndef load_assembly():\n    return se3\n",
        },
    )
    assert upward(package) == [
        "src/rmms_cli/spatial/se3.py:5: rmms_cli.spatial.se3 (layer 1 spatial) imports rmms_cli.formats.load "
        "(layer 6 formats) (inside a function)"
    ]
    with pytest.raises(AssertionError, match=r"spatial/se3\.py:5: .*imports rmms_cli\.formats\.load"):
        found = upward(package)
        assert not found, "imports of a higher layer:\n" + "\n".join(found)


def test_the_checker_reads_relative_imports_and_the_root_names(tmp_path):
    package = _tree(
        tmp_path,
        {
            "__init__.py": '_EXPORTS = {"load_assembly": "rmms_cli.formats.load"}\n',
            "errors.py": "from . import limits\n",
            "limits.py": "",
            "modular/__init__.py": "",
            "modular/assembly.py": "from ..formats import load\nfrom rmms_cli import load_assembly\n",
            "formats/__init__.py": "",
            "formats/load.py": "from .. import errors\n",
        },
    )
    assert [line.split(": ", 1)[0] for line in upward(package)] == [
        "src/rmms_cli/modular/assembly.py:1",
        "src/rmms_cli/modular/assembly.py:2",
    ]
    assert all("imports rmms_cli.formats.load" in line for line in upward(package))


def test_the_checker_exempts_type_checking_only(tmp_path):
    package = _tree(
        tmp_path,
        {
            "spatial/__init__.py": (
                "from typing import TYPE_CHECKING\n"
                "import typing\n"
                "if TYPE_CHECKING:\n    from rmms_cli.ik import x\n"
                "if typing.TYPE_CHECKING:\n    from rmms_cli.ik import y\n"
                "else:\n    from rmms_cli.ik import z\n"
                "class C:\n    import rmms_cli.ik\n"
            ),
            "ik/__init__.py": "",
        },
    )
    assert [line.split(": ", 1)[0] for line in upward(package)] == [
        "src/rmms_cli/spatial/__init__.py:8",
        "src/rmms_cli/spatial/__init__.py:10",
    ]


def test_the_checker_names_a_cycle(tmp_path):
    package = _tree(
        tmp_path,
        {
            "design/__init__.py": "",
            "design/search.py": "from rmms_cli.design.strategies import run\nLIMIT = 3\n",
            "design/strategies.py": "def run():\n    from rmms_cli.design.search import LIMIT\n    return LIMIT\n",
            "design/other.py": "from rmms_cli.design import search\n",
        },
    )
    assert cycles(package) == [
        "import cycle: rmms_cli.design.search -> rmms_cli.design.strategies (src/rmms_cli/design/search.py:1); "
        "rmms_cli.design.strategies -> rmms_cli.design.search (src/rmms_cli/design/strategies.py:2, inside a function)"
    ]


def test_the_checker_names_a_subpackage_without_a_layer(tmp_path):
    package = _tree(tmp_path, {"errors.py": "", "robots/__init__.py": "", "robots/arm.py": "", "extra.py": ""})
    assert undeclared(package) == ["extra", "robots"]
