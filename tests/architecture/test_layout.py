"""The package's shape: the size rules of CONTRIBUTING.md's *Size rules* section, and its list of exceptions.

A module over :data:`MAX_MODULE_LINES` lines or a function over
:data:`MAX_FUNCTION_LINES` lines must be named in CONTRIBUTING.md's list of
exceptions (with the reason there), and every name in that list must still be
an exception: the list cannot go stale in either direction.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
PACKAGE = REPO / "src" / "rmms_cli"
MAX_MODULE_LINES = 500
MAX_FUNCTION_LINES = 80
#: One exception per line of the README's list: "* `rmms_cli/x/y.py` ..." or "* `rmms_cli/x/y.py:function` ...".
_ITEM = re.compile(r"^\* `(rmms_cli/[\w/]+\.py)(?::([\w.]+))?`", re.M)


def _code_lines(path: Path) -> int:
    return len(path.read_text(encoding="utf-8").splitlines())


def _function_lines(node: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    """Lines of a function's code: from its ``def`` (a click command's stack of option decorators
    is not its body) to its end, without its docstring (numpydoc parameters are not code)."""
    lines = node.end_lineno - node.lineno + 1
    body = node.body
    if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) and isinstance(body[0].value.value, str):
        lines -= body[0].end_lineno - body[0].lineno + 1
    return lines


def oversize() -> set[str]:
    """Every module and function over the limits, as ``path`` or ``path:qualified.name``."""
    found: set[str] = set()
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE.parent).as_posix()
        if _code_lines(path) > MAX_MODULE_LINES:
            found.add(rel)
        tree = ast.parse(path.read_text(encoding="utf-8"))

        def visit(node: ast.AST, prefix: str, rel: str = rel) -> None:
            for child in ast.iter_child_nodes(node):
                if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                    name = f"{prefix}{child.name}"
                    if not isinstance(child, ast.ClassDef) and _function_lines(child) > MAX_FUNCTION_LINES:
                        found.add(f"{rel}:{name}")
                    visit(child, name + ".")

        visit(tree, "")
    return found


def listed() -> set[str]:
    """The exceptions CONTRIBUTING.md names in its *Size rules* section."""
    text = (REPO / "CONTRIBUTING.md").read_text(encoding="utf-8")
    section = text[text.index("## Size rules") :]
    section = section[: section.find("\n## ", 1)]
    return {f"{m.group(1)}:{m.group(2)}" if m.group(2) else m.group(1) for m in _ITEM.finditer(section)}


def test_every_oversize_module_and_function_is_listed_in_the_readme():
    missing = sorted(oversize() - listed())
    assert not missing, "over the size rules and not named in CONTRIBUTING.md's Size rules section: " + ", ".join(missing)


def test_the_readme_lists_no_exception_that_is_not_one():
    stale = sorted(listed() - oversize())
    assert not stale, "named as exceptions in CONTRIBUTING.md but within the size rules (or gone): " + ", ".join(stale)


def test_the_check_sees_a_long_function(tmp_path, monkeypatch):
    """The checker itself: a module of one long function is found, a short one is not."""
    pkg = tmp_path / "rmms_cli"
    pkg.mkdir()
    doc = '    """' + "words\n" * 200 + '    """\n'
    (pkg / "long.py").write_text("def f():\n" + "    x = 1\n" * MAX_FUNCTION_LINES + "\n\ndef g():\n" + doc + "    return 1\n")
    monkeypatch.setattr(__import__(__name__, fromlist=["x"]), "PACKAGE", pkg)
    monkeypatch.setattr(__import__(__name__, fromlist=["x"]), "REPO", tmp_path)
    assert oversize() == {"rmms_cli/long.py:f"}
