"""The interface keys of a catalog: a module's ``interfaces: {in: TYPE, out: TYPE}`` and the catalog's ``mates``.

Called by :mod:`rmms_cli.formats.yaml_schema` with its
:class:`~rmms_cli.formats.yaml_schema.SchemaContext` (the file and located errors). What the
types mean is :mod:`rmms_cli.modular.interfaces`; here they are read and checked:

* a type is a string of 1 to :data:`~rmms_cli.modular.interfaces.MAX_TYPE_CHARS` printable
  characters, without surrounding spaces; ``none`` (any case) is not a type: ``out: none``
  declares a module with no output connector;
* ``mates`` maps an output type to the list of input types it mates with (at most
  :data:`~rmms_cli.modular.interfaces.MAX_TYPES` of each, none listed twice); with ``mates``
  the types are closed: a module's output type must be a key and its input type listed in
  some entry (:func:`check_interface_types`).

Every mistake raises an error naming the key path.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from rmms_cli.errors import quote, suggest
from rmms_cli.modular.interfaces import (
    ANY_TO_ANY,
    MAX_TYPE_CHARS,
    MAX_TYPES,
    NO_OUTPUT,
    Interfaces,
    MatingRules,
    undeclared_type,
)

if TYPE_CHECKING:
    from collections.abc import Mapping

    from rmms_cli.formats.yaml_schema import SchemaContext
    from rmms_cli.modular.assembly import CatalogEntry

#: The interface key of a module.
INTERFACE_KEYS = {"interfaces"}


def _type_name(ctx: SchemaContext, value: Any, path: str) -> str:
    """One interface type: a short printable string (``none`` refused: it is the word for no output)."""
    if not isinstance(value, str) or not value:
        raise ctx.error(path, f"expected an interface type (a string), got {ctx.describe(value)}")
    if len(value) > MAX_TYPE_CHARS:
        raise ctx.error(path, f"an interface type has at most {MAX_TYPE_CHARS} characters, got {len(value)}")
    if not value.isprintable() or value != value.strip():
        raise ctx.error(path, f"an interface type is printable text without surrounding spaces, got {quote(value)}")
    if value.lower() == NO_OUTPUT:
        raise ctx.error(path, f"{quote(value)} is not an interface type here ('out: {NO_OUTPUT}' declares a module with no output)")
    return value


def parse_interfaces(ctx: SchemaContext, spec: dict, path: str) -> Interfaces | None:
    """The ``interfaces`` of a module spec (``None`` when not given): ``{in: TYPE, out: TYPE | none}``, both optional."""
    value = spec.get("interfaces")
    if value is None:
        return None
    ipath = ctx.join(path, "interfaces")
    ctx.mapping(value, ipath, {"in", "out"}, f"the types of the two connectors, {{in: TYPE, out: TYPE}} ('out: {NO_OUTPUT}' for no output)")
    inp = value.get("in")
    out = value.get("out")
    end = isinstance(out, str) and out.lower() == NO_OUTPUT
    return Interfaces(
        input=None if inp is None else _type_name(ctx, inp, ctx.join(ipath, "in")),
        output=None if out is None or end else _type_name(ctx, out, ctx.join(ipath, "out")),
        end=end,
    )


def parse_mates(ctx: SchemaContext, value: Any, path: str = "mates") -> MatingRules:
    """A catalog's ``mates`` (output type -> list of input types); :data:`ANY_TO_ANY` when not given."""
    if value is None:
        return ANY_TO_ANY
    if not isinstance(value, dict):
        raise ctx.error(path, f"expected a mapping of output types to lists of input types, got {ctx.describe(value)}")
    if len(value) > MAX_TYPES:
        raise ctx.error(path, f"{len(value)} output types is more than the limit of {MAX_TYPES}")
    mates: dict[str, frozenset[str]] = {}
    for key, inputs in value.items():
        kpath = ctx.join(path, str(key))
        out = _type_name(ctx, key, kpath)
        if not isinstance(inputs, list):
            raise ctx.error(kpath, f"expected the list of input types that output {out} mates with ([] for none), got {ctx.describe(inputs)}")
        if len(inputs) > MAX_TYPES:
            raise ctx.error(kpath, f"{len(inputs)} input types is more than the limit of {MAX_TYPES}")
        names = [_type_name(ctx, t, f"{kpath}[{k}]") for k, t in enumerate(inputs)]
        for k, t in enumerate(names):
            if t in names[:k]:
                raise ctx.error(f"{kpath}[{k}]", f"input type {quote(t)} is listed twice")
        mates[out] = frozenset(names)
    return MatingRules(mates)


def check_interface_types(ctx: SchemaContext, rules: MatingRules, modules: Mapping[str, CatalogEntry], path: str = "modules") -> None:
    """Every module's types are known to a declared rule (see :func:`~rmms_cli.modular.interfaces.undeclared_type`).

    Raises
    ------
    RmmsInputError
        At ``path.NAME.interfaces.in`` or ``.out`` of the first module whose type the rule does not name.
    """
    bad = undeclared_type(rules, modules.values())
    if bad is None:
        return
    name, end, kind = bad
    assert rules.mates is not None  # a rule is declared, or no type is unknown
    known = sorted(rules.mates) if end == "out" else sorted(set().union(*rules.mates.values()))
    where = "is not a key of the catalog's mates" if end == "out" else "is not listed for any output in the catalog's mates"
    raise ctx.error(ctx.join(ctx.join(ctx.join(path, name), "interfaces"), end),
                    f"{'output' if end == 'out' else 'input'} type {quote(kind)} {where}{suggest(kind, known)}; known: {', '.join(known) or 'none'}")
