"""House rules of issue 9 for the IK and kinematics packages, checked on the source: no import cycle, no
``import *``, numpy's private linear algebra in one module only, no dead helpers of the old single-target path."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2] / "src" / "rmms_cli"
PACKAGES = ("ik", "kinematics")


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for path in (ROOT / pkg).rglob("*.py"):
            out[_module_name(path)] = path
    return out


def _top_level_imports(path: Path, known: dict[str, Path]) -> set[str]:
    """rmms_cli modules imported when the module is imported (module level, not inside functions)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out: set[str] = set()
    for node in tree.body:
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name in known)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            for a in node.names:
                sub = f"{node.module}.{a.name}"
                if sub in known:
                    out.add(sub)
                elif node.module in known:
                    out.add(node.module)
    return out


def test_no_import_cycle_in_ik_and_kinematics():
    known = _modules()
    graph = {name: _top_level_imports(path, known) - {name} for name, path in known.items()}
    state: dict[str, int] = {}

    def visit(node: str, stack: list[str]) -> None:
        state[node] = 1
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                raise AssertionError("import cycle: " + " -> ".join(stack[stack.index(nxt):] + [node, nxt]))
            if nxt not in state:
                visit(nxt, stack + [node])
        state[node] = 2

    for name in sorted(graph):
        if name not in state:
            visit(name, [])


def test_no_star_import_and_private_numpy_in_one_module():
    users = []
    for path in ROOT.rglob("*.py"):
        text = path.read_text(encoding="utf-8")
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.ImportFrom):
                assert all(a.name != "*" for a in node.names), f"{path}: import *"
        if "_umath_linalg" in text:
            users.append(path.relative_to(ROOT).as_posix())
    assert users == ["ik/lapack.py"]


def test_dead_helpers_are_gone():
    for path in ROOT.rglob("*.py"):
        text = path.read_text(encoding="utf-8")
        for name in ("_cholesky_py", "_cho_solve_py", "ik_single", "_free_direction_py"):
            assert name not in text, f"{path}: {name}"
