"""mkdocs hook of the API reference: the table of the names ``import rmms_cli`` offers.

``rmms_cli/__init__.py`` exports its names lazily from the dict ``_EXPORTS`` (name -> the module
that defines it), which griffe cannot follow. This hook reads that dict from the source (no
import) and writes, where ``api/rmms_cli.md`` has the marker below, a table of links to each
name's entry on its package's page with the first paragraph of its docstring. An exported name whose
module is not rendered by any page is an unresolved link: a warning, so ``--strict`` fails.
"""

from __future__ import annotations

import ast
from pathlib import Path
from typing import Any

import griffe

MARKER = "<!-- rmms_cli exports -->"
HERE = Path(__file__).resolve().parent
SRC = HERE.parents[1] / "src"


def exports(init: Path) -> dict[str, str]:
    """The ``_EXPORTS`` dict of ``rmms_cli/__init__.py``, read as a literal."""
    for node in ast.parse(init.read_text(encoding="utf-8")).body:
        target = node.targets[0] if isinstance(node, ast.Assign) and len(node.targets) == 1 else None
        if isinstance(target, ast.Name) and target.id == "_EXPORTS":
            return ast.literal_eval(node.value)
    raise ValueError(f"{init}: no _EXPORTS dict")


def entry(package: Any, module: str, name: str) -> tuple[str, str]:
    """The path of the object ``module.name`` is (through imports) and the first paragraph of its docstring."""
    try:
        obj = package[f"{module.removeprefix('rmms_cli.')}.{name}"]
    except KeyError:
        raise ValueError(f"rmms_cli._EXPORTS: {module} has no {name}") from None
    if obj.is_alias:
        obj = obj.final_target
    paragraph = obj.docstring.value.strip().split("\n\n")[0] if obj.docstring else ""
    return obj.path, " ".join(paragraph.split()).replace("|", "\\|")


def exports_table() -> str:
    """Markdown table: the name (a link to its entry), the module that defines it, its summary."""
    extensions = griffe.load_extensions(f"{HERE / 'griffe_sphinx.py'}:SphinxHabits")
    package = griffe.load("rmms_cli", search_paths=[str(SRC)], docstring_parser=griffe.Parser.numpy, extensions=extensions)
    rows = ["| name | defined in | |", "| --- | --- | --- |"]
    for name, module in sorted(exports(SRC / "rmms_cli" / "__init__.py").items(), key=lambda kv: kv[0].lower()):
        path, doc = entry(package, module, name)
        rows.append(f"| [`{name}`][{path}] | `{path.rpartition('.')[0]}` | {doc} |")
    return "\n".join(rows)


def on_page_markdown(markdown: str, page: Any, **kwargs: Any) -> str:
    """mkdocs event: fill the marker of ``api/rmms_cli.md``."""
    if MARKER in markdown:
        return markdown.replace(MARKER, exports_table())
    return markdown
