"""griffe extension of the API reference: the two Sphinx habits of rmms's docstrings, for mkdocstrings.

* ``#:`` comments above an assignment are the docstring of that constant or field (griffe reads only
  a string literal after it).
* Roles (``:func:`solve```, ``:class:`~rmms_cli.dh.table.DHTable```, ``:meth:`rows```, ...) become
  links: the target is looked up as Python would (fully qualified, or in the scope of the object and
  its parents, a leading ``.`` or ``~`` as in Sphinx). A target found in rmms_cli becomes an optional
  autoref (a link when that object is on a page; plain code when it is not, e.g. a name without a
  docstring or the command line, which has no page); one not found, e.g. numpy's, is shown as code.
* A name that a package exports in ``__all__`` from one of its own modules (``rmms_cli.arm.Arm``,
  ``rmms_cli.ik.solve``) is documented once, under the package: its definition in the module is
  marked not public, so the pages (``filters: public``) do not show it twice. So is a subpackage
  named in the option ``own_page`` (``rmms_cli.ik.analytic``): its page is its own, not its parent's.
"""

from __future__ import annotations

import logging
import re
from typing import Any

import griffe

ROLE = re.compile(r":(?:py:)?(?:func|meth|class|mod|data|attr|exc|obj|const):`([^`<]+)`")
_log = logging.getLogger("mkdocs.plugins.rmms_api")


def _member(obj: Any, name: str) -> Any:
    """``obj.name``, through imports; None when griffe does not know it."""
    try:
        obj = obj.final_target if obj.is_alias else obj
        return obj.members.get(name)
    except (griffe.AliasResolutionError, griffe.CyclicAliasError):
        return None


def target_path(obj: Any, target: str, collection: Any) -> str | None:
    """The canonical path of the object a role in ``obj``'s docstring names, or None."""
    parts = target.lstrip("~.").split(".")
    first = None
    if parts[0] in collection.members:
        first = collection.members[parts[0]]
    scope = obj
    while first is None and scope is not None:
        first = _member(scope, parts[0])
        scope = scope.parent
    for name in parts[1:]:
        first = None if first is None else _member(first, name)
    if first is None:
        return None
    try:
        return (first.final_target if first.is_alias else first).path
    except (griffe.AliasResolutionError, griffe.CyclicAliasError):
        return None


def link_roles(obj: Any, text: str, collection: Any) -> str:
    """``text`` with each role replaced by an optional autoref (or by code)."""

    def replace(match: re.Match[str]) -> str:
        target = match[1].strip()
        shown = target.lstrip("~.").rpartition(".")[2] if target.startswith("~") else target.lstrip(".")
        path = target_path(obj, target, collection)
        if path is None or not path.startswith("rmms_cli"):
            if path is None:
                _log.debug("%s: role target %r not found", obj.path, target)
            return f"`{shown}`"
        return f'<autoref identifier="{path}" optional>`{shown}`</autoref>'

    return ROLE.sub(replace, text)


def comment_docstring(attr: Any) -> str | None:
    """The ``#:`` comment lines just above an attribute's assignment, or None."""
    try:
        lines = attr.lines_collection[attr.filepath]
    except (KeyError, TypeError, griffe.BuiltinModuleError):
        return None
    found: list[str] = []
    index = attr.lineno - 2
    while index >= 0 and lines[index].strip().startswith("#:"):
        found.insert(0, lines[index].strip()[2:].strip())
        index -= 1
    return "\n".join(found) if found else None


class SphinxHabits(griffe.Extension):
    """Reads ``#:`` comments and turns roles into links, once the package is loaded."""

    def __init__(self, own_page: list[str] | None = None) -> None:
        super().__init__()
        self.own_page = list(own_page or ())

    def on_package(self, *, pkg: griffe.Module, loader: griffe.GriffeLoader, **kwargs: Any) -> None:
        """griffe event: the whole package is loaded."""
        self._walk(pkg, loader.modules_collection, set())
        self._document_exports_once(pkg)
        for path in self.own_page:
            if path.startswith(f"{pkg.path}."):
                pkg[path.removeprefix(f"{pkg.path}.")].public = False

    def _document_exports_once(self, module: Any) -> None:
        for name in module.exports or ():
            if not isinstance(name, str):  # an entry griffe could not evaluate (``*_SUBMODULES``): no member to hide
                continue
            member = module.members.get(name)
            try:
                target = member.final_target if member is not None and member.is_alias else None
            except (griffe.AliasResolutionError, griffe.CyclicAliasError):
                target = None
            if target is not None and target.path.startswith(f"{module.path}."):
                target.public = False
        for member in module.modules.values():
            self._document_exports_once(member)

    def _walk(self, obj: Any, collection: Any, seen: set[str]) -> None:
        if obj.is_alias or obj.path in seen:
            return
        seen.add(obj.path)
        if obj.is_attribute and obj.docstring is None and obj.lineno:
            text = comment_docstring(obj)
            if text:
                obj.docstring = griffe.Docstring(text, lineno=obj.lineno, parent=obj)
        if obj.docstring is not None:
            obj.docstring.value = link_roles(obj, obj.docstring.value, collection)
        for member in list(obj.members.values()):
            self._walk(member, collection, seen)
