"""The public API of every package (issue 21): ``__all__`` names it, ``dir()`` shows it and nothing else.

A user exploring the library with ``dir(rmms_cli.dh)`` or tab completion sees the package's API: every
name of ``__all__`` exists, has a docstring, and no module object the package merely uses (``np``,
``os``, ``importlib``) shows up. A package's ``__all__`` lists all of its public submodules, so a new
module is not hidden from ``dir()``.
"""

from __future__ import annotations

import importlib
import inspect
import re
import subprocess
import sys
import types
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[2] / "src" / "rmms_cli"
#: The command line is no library API (``rmms --help`` is its reference).
NOT_API = {"rmms_cli.cli"}
PACKAGES = ["rmms_cli"] + sorted(
    f"rmms_cli.{p.name}"
    for p in PACKAGE.iterdir()
    if (p / "__init__.py").is_file() and not p.name.startswith("_") and f"rmms_cli.{p.name}" not in NOT_API
)
#: Names ``dir()`` may show beyond ``__all__``.
EXTRA_DIR = {"rmms_cli": {"__version__"}}


def _has_doc_comment(package: str, attr: str) -> bool:
    """A constant's docstring: a ``#:`` comment on the line above its assignment, in the package's source."""
    folder = PACKAGE.parent / Path(*package.split("."))
    pattern = re.compile(rf"^#:.*\n(?:#:.*\n)*{re.escape(attr)}\s*(?::[^=\n]+)?=", re.MULTILINE)
    return any(pattern.search(p.read_text(encoding="utf-8")) for p in folder.rglob("*.py"))


def _package(name: str) -> types.ModuleType:
    module = importlib.import_module(name)
    assert "__all__" in vars(module), f"{name} has no __all__"
    return module


def test_the_scan_sees_the_packages():
    assert {"rmms_cli", "rmms_cli.dh", "rmms_cli.formats", "rmms_cli.process", "rmms_cli.design"} <= set(PACKAGES)


@pytest.mark.parametrize("name", PACKAGES)
def test_every_name_of_all_exists_and_has_a_docstring(name):
    module = _package(name)
    assert len(module.__all__) == len(set(module.__all__)), f"{name}.__all__ names something twice"
    for attr in module.__all__:
        obj = getattr(module, attr)  # raises AttributeError for a name that does not exist
        if isinstance(obj, (types.ModuleType, type, types.FunctionType)):
            assert inspect.getdoc(obj), f"{name}.{attr} has no docstring"
        else:  # a constant: documented by a #: comment where it is assigned
            assert _has_doc_comment(name, attr), f"{name}.{attr} (a {type(obj).__name__}) has no #: comment"
        if isinstance(obj, types.ModuleType):
            assert obj.__name__ == f"{name}.{attr}", f"{name}.{attr} is the module {obj.__name__}, not a submodule"


@pytest.mark.parametrize("name", PACKAGES)
def test_dir_shows_the_api_and_nothing_else(name):
    module = _package(name)
    for attr in module.__all__:  # after every submodule is imported (the attributes they set on the package)
        getattr(module, attr)
    shown = set(dir(module))
    assert shown == set(module.__all__) | EXTRA_DIR.get(name, set()), f"dir({name}) beyond __all__: {sorted(shown - set(module.__all__))}"
    leaked = [a for a in shown if isinstance(getattr(module, a), types.ModuleType) and not getattr(module, a).__name__.startswith(f"{name}.")]
    assert not leaked, f"dir({name}) shows modules it only uses: {leaked}"


@pytest.mark.parametrize("name", [p for p in PACKAGES if p != "rmms_cli"])
def test_all_lists_every_public_submodule(name):
    module = _package(name)
    folder = PACKAGE / name.removeprefix("rmms_cli.")
    submodules = {p.stem for p in folder.glob("*.py") if not p.stem.startswith("_")}
    submodules |= {p.name for p in folder.iterdir() if (p / "__init__.py").is_file() and not p.name.startswith("_")}
    missing = submodules - set(module.__all__)
    assert not missing, f"{name}.__all__ leaves out its submodules {sorted(missing)}"


def test_the_package_root_lists_every_library_subpackage():
    import rmms_cli

    subpackages = {p.split(".")[1] for p in PACKAGES if p != "rmms_cli"}
    assert subpackages <= set(rmms_cli.__all__)
    assert rmms_cli.cli.__name__ == "rmms_cli.cli"  # reachable, though not in __all__


def test_import_rmms_cli_and_a_package_stays_cheap():
    """The lazy attributes import nothing up front: the console script loads numpy only when it needs it."""
    code = (
        "import sys, rmms_cli, rmms_cli.process, rmms_cli.dh, rmms_cli.formats; "
        "dir(rmms_cli); dir(rmms_cli.dh); "
        "print(sorted(m for m in ('numpy', 'rmms_cli.dh.table', 'rmms_cli.formats.urdf') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_a_name_outside_all_is_an_attribute_error():
    import rmms_cli.dh

    with pytest.raises(AttributeError, match="module 'rmms_cli.dh' has no attribute 'np'"):
        rmms_cli.dh.np  # noqa: B018
