"""The API reference (mkdocs.yml, docs/api/) covers the whole library: a new package or module cannot be forgotten.

CI builds the reference itself (``mkdocs build --strict`` in .ci/run); this test only reads mkdocs.yml and the
pages, so it needs no mkdocs.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest
import yaml

REPO = Path(__file__).resolve().parents[2]
SRC = REPO / "src"
PACKAGE = SRC / "rmms_cli"
DOCS = REPO / "docs"
#: Parts of rmms_cli that have no page, and why (``__main__``, the console entry point, is private by its name).
NO_PAGE = {
    "rmms_cli.cli": "the command line: click commands and their rendering only; `rmms --help` is its reference",
}
DIRECTIVE = re.compile(r"^:::\s*(\S+)", re.MULTILINE)


def nav_pages(nav: object) -> list[str]:
    """Every page of an mkdocs nav (nested lists of pages, ``{title: page}`` and ``{title: [section]}``)."""
    if isinstance(nav, str):
        return [nav]
    if isinstance(nav, list):
        return [page for item in nav for page in nav_pages(item)]
    if isinstance(nav, dict):
        return [page for value in nav.values() for page in nav_pages(value)]
    raise TypeError(f"unexpected nav entry {nav!r}")


def config() -> dict:
    return yaml.safe_load((REPO / "mkdocs.yml").read_text(encoding="utf-8"))


def documented() -> dict[str, str]:
    """Object rendered by a ``::: identifier`` directive -> the nav page it is on."""
    found: dict[str, str] = {}
    for page in nav_pages(config()["nav"]):
        for identifier in DIRECTIVE.findall((DOCS / page).read_text(encoding="utf-8")):
            found.setdefault(identifier, page)
    return found


def public_modules() -> list[str]:
    """Every package and module of src/rmms_cli whose path has no part starting with ``_`` (``__init__`` aside)."""
    names = []
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(SRC).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        if not any(part.startswith("_") for part in parts):
            names.append(".".join(parts))
    return names


def package_with_submodules(identifier: str) -> bool:
    """Whether the page of ``identifier`` (a package) shows its submodules: the default unless the page turns it off."""
    text = (DOCS / documented()[identifier]).read_text(encoding="utf-8")
    block = text[text.index(f"::: {identifier}"):].split("\n:::")[0]
    return "show_submodules: false" not in block


def covered_by(module: str, rendered: dict[str, str]) -> str | None:
    """The directive that renders ``module``: its own, or a package above it that shows its submodules."""
    parts = module.split(".")
    for n in range(len(parts), 0, -1):
        identifier = ".".join(parts[:n])
        if identifier in rendered and (n == len(parts) or package_with_submodules(identifier)):
            return identifier
    return None


def test_every_nav_page_exists() -> None:
    missing = [page for page in nav_pages(config()["nav"]) if not (DOCS / page).is_file()]
    assert not missing, f"mkdocs.yml's nav names pages that do not exist: {missing}"


def test_every_top_level_package_has_its_own_page() -> None:
    rendered = documented()
    packages = sorted(
        f"rmms_cli.{p.name}" for p in PACKAGE.iterdir() if (p / "__init__.py").is_file() and not p.name.startswith("_")
    )
    assert "rmms_cli.ik" in packages and "rmms_cli.design" in packages  # the scan sees the packages
    missing = [name for name in packages if name not in rendered and name not in NO_PAGE]
    assert not missing, f"packages without a '::: rmms_cli.X' page in mkdocs.yml's nav: {missing}"
    assert "rmms_cli" in rendered, "the package itself (its docstring and exports) has no page"


@pytest.mark.parametrize("module", public_modules())
def test_every_public_module_is_rendered(module: str) -> None:
    for skip, why in NO_PAGE.items():
        if module == skip or module.startswith(f"{skip}."):
            pytest.skip(why)
    assert covered_by(module, documented()) is not None, (
        f"{module} is on no page of the API reference: add '::: {module}' to a page of docs/api/ "
        f"(or render a package above it with its submodules)"
    )


def test_the_exports_of_rmms_cli_are_listed() -> None:
    # The hook (docs/api/hooks.py) fills this marker with the table of rmms_cli._EXPORTS.
    hooks = config().get("hooks", [])
    assert "docs/api/hooks.py" in hooks
    assert "<!-- rmms_cli exports -->" in (DOCS / "api" / "rmms_cli.md").read_text(encoding="utf-8")
    tree = ast.parse((PACKAGE / "__init__.py").read_text(encoding="utf-8"))
    assert any(isinstance(n, ast.Assign) and getattr(n.targets[0], "id", None) == "_EXPORTS" for n in tree.body), (
        "rmms_cli/__init__.py has no _EXPORTS dict for the hook to read"
    )


def test_the_build_is_strict_in_ci() -> None:
    assert config().get("strict") is True
    ci = (REPO / ".ci" / "run").read_text(encoding="utf-8")
    assert re.search(r"^[^#\n]*mkdocs build --strict", ci, re.MULTILINE), ".ci/run does not build the reference strictly"


# ---------------------------------------------------------------------------------------------- dotted names
#: A dotted name in backticks in the prose (``rmms_cli.x.y``), and a Sphinx role in a docstring.
PROSE_NAME = re.compile(r"`(rmms_cli(?:\.[A-Za-z_]\w*)+)")
DOCSTRING_ROLE = re.compile(r":(?:func|class|mod|meth|data|attr|exc|obj):`~?(rmms_cli(?:\.[A-Za-z_]\w*)+)`")


def _module_prefix(dotted: str) -> tuple[object, list[str]]:
    """The longest importable module of ``dotted`` and the attribute names after it."""
    import importlib

    parts = dotted.split(".")
    for n in range(len(parts), 0, -1):
        try:
            return importlib.import_module(".".join(parts[:n])), parts[n:]
        except ImportError:
            continue
    raise ImportError(dotted)


def _named_places() -> list[tuple[str, str]]:
    found = []
    for path in [REPO / "README.md", REPO / "CONTRIBUTING.md", *sorted(DOCS.rglob("*.md"))]:
        found += [(str(path.relative_to(REPO)), m) for m in PROSE_NAME.findall(path.read_text(encoding="utf-8"))]
    for path in sorted(PACKAGE.rglob("*.py")):
        found += [(str(path.relative_to(REPO)), m) for m in DOCSTRING_ROLE.findall(path.read_text(encoding="utf-8"))]
    return sorted(set(found))


def _declared_field(cls: type, name: str) -> bool:
    """Whether ``name`` is an instance attribute the class declares (annotation, dataclass field, slot)."""
    return any(name in getattr(c, "__annotations__", {}) or name in getattr(c, "__slots__", ()) for c in cls.__mro__)


def test_every_dotted_name_in_the_docs_and_docstrings_exists_where_it_says() -> None:
    """``rmms_cli.a.b.C`` in the README, docs/ or a docstring role names a real object, by its home or a package above it.

    A re-export through a sibling module (``rmms_cli.cli.common.Arm`` for ``rmms_cli.arm.model.Arm``) is
    refused: the reader would look for the object in the wrong file.
    """
    import inspect

    places = _named_places()
    assert len(places) > 50  # the scan sees the names
    wrong = []
    for where, dotted in places:
        try:
            obj, attrs = _module_prefix(dotted)
            module_name = getattr(obj, "__name__", "")
            for k, attr in enumerate(attrs):
                if k == len(attrs) - 1 and inspect.isclass(obj) and _declared_field(obj, attr):
                    obj = None  # a dataclass field or an annotated instance attribute: no class attribute
                    break
                obj = getattr(obj, attr)
        except (ImportError, AttributeError) as exc:
            wrong.append(f"{where}: {dotted} does not exist ({type(exc).__name__})")
            continue
        home = getattr(obj, "__module__", None) if inspect.isclass(obj) or inspect.isfunction(obj) else None
        if home and home.startswith("rmms_cli") and home != module_name and not home.startswith(f"{module_name}."):
            wrong.append(f"{where}: {dotted} is defined in {home}, not under {module_name}")
    assert not wrong, "\n".join(wrong)


def test_ci_runs_ruff_and_mypy_and_the_slow_sweeps() -> None:
    """Issue 19: lint and types pass in .ci/run (a step of their own, whose failure fails CI), as do the slow tests."""
    ci = (REPO / ".ci" / "run").read_text(encoding="utf-8")
    assert re.search(r"^\s*set -euo pipefail", ci, re.MULTILINE), ".ci/run does not stop at the first failing step"
    for step in ("ruff check .", "mypy", "pytest -m slow"):
        assert re.search(rf"^{re.escape(step)}\s*$", ci, re.MULTILINE), f".ci/run has no line '{step}' of its own"
