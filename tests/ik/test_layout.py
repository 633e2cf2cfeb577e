"""House rules of issue 9 for the IK and kinematics packages, checked on the source: no ``import *``, numpy's
private linear algebra in one module only, no dead helpers of the old single-target path. (No import cycle:
tests/architecture/test_layers.py checks it for the whole package.)"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2] / "src" / "rmms_cli"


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
