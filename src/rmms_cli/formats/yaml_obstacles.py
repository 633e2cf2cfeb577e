"""An obstacles file: primitives in the world frame, for the collision checks (:mod:`rmms_cli.collision.checks`).

::

    units: {length: m, angle: deg}     # optional; metres and degrees by default
    obstacles:
      - {box: {center: [0.5, 0, 0.2], size: [0.4, 0.6, 0.05]}}
      - {sphere: {center: [0.3, 0.3, 0.5], radius: 0.1}}

Each item is a primitive of :mod:`rmms_cli.formats.yaml_collision` (no ``body`` key), in the world frame of
the assembly, in the file's units. Every mistake raises :class:`rmms_cli.errors.RmmsInputError` naming the
file and the key path.
"""

from __future__ import annotations

import os
from typing import Any

from rmms_cli.collision.primitives import Primitive
from rmms_cli.formats.yaml_collision import parse_primitive
from rmms_cli.formats.yaml_reader import load_yaml_document
from rmms_cli.formats.yaml_schema import SchemaContext, kind_of, parse_units

#: Most obstacles a file or a section may list.
MAX_OBSTACLES = 1000


def parse_obstacles(ctx: SchemaContext, value: Any, path: str) -> tuple[Primitive, ...]:
    """A list of obstacles (at key path ``path``, in ``ctx``'s units) -> primitives in the world frame (SI).

    For a section of another file (a search file's ``task.obstacles``) as for :func:`load_obstacles`.
    """
    if not isinstance(value, list):
        raise ctx.error(path, f"expected a list of primitives ({{sphere: ...}}, {{capsule: ...}}, ...), got {ctx.describe(value)}")
    if len(value) > MAX_OBSTACLES:
        raise ctx.error(path, f"{len(value)} obstacles; at most {MAX_OBSTACLES}")
    return tuple(parse_primitive(ctx, item, f"{path}[{k}]", None) for k, item in enumerate(value))


def load_obstacles(path: str | os.PathLike) -> tuple[Primitive, ...]:
    """Read an obstacles file (see the module docstring) -> its primitives in the world frame (SI).

    Raises
    ------
    RmmsInputError
        For every mistake, naming the file and the key path.
    """
    source = str(path)
    doc = load_yaml_document(path)
    ctx = SchemaContext(source, doc=doc)
    data = doc.data
    if not isinstance(data, dict) or "obstacles" not in data:
        raise ctx.error("", f"not an obstacles file: expected a mapping with 'obstacles', got {kind_of(data) if not isinstance(data, dict) else 'a mapping without it'}")
    ctx.mapping(data, "", {"units", "obstacles", "description"}, "an obstacles file")
    length, angle = parse_units(ctx, data.get("units"))
    ctx = SchemaContext(source, length, angle, doc)
    return parse_obstacles(ctx, data["obstacles"], "obstacles")
