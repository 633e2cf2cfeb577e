"""The ``collision`` key of a catalog module: its primitives, read into SI (:mod:`rmms_cli.collision.primitives`).

::

    collision:
      - {capsule: {a: [0, 0, 0], b: [0, 0, 0.3], radius: 0.04}}
      - {sphere: {center: [0, 0, 0.05], radius: 0.06}}
      - {cylinder: {a: [0, 0, 0], b: [0, 0, 0.1], radius: 0.05, body: output}}
      - {box: {center: [0, 0, 0.05], size: [0.1, 0.08, 0.1], rpy: [0, 0, 45]}}

Every point is in the module's input frame (its lower connector, turned by the stage's twist), at q = 0 for a
joint module, in the file's length unit; ``rpy`` (roll, pitch, yaw about the fixed x, y, z axes, as URDF) in
its angle unit, default 0. ``body: output`` (joint modules only) puts a primitive on the body the joint moves;
the default ``input`` is the housing, carried with the module's inertial. Called by
:mod:`rmms_cli.formats.yaml_schema` with its :class:`~rmms_cli.formats.yaml_schema.SchemaContext`; every
mistake raises an error naming the key path.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from rmms_cli.collision.primitives import Box, Capsule, Cylinder, Primitive, Sphere
from rmms_cli.spatial import se3

if TYPE_CHECKING:
    from rmms_cli.formats.yaml_schema import SchemaContext

#: Most primitives a module may list under ``collision``.
MAX_PRIMITIVES = 64
#: Largest radius, edge or segment length of a primitive accepted, in metres.
MAX_PRIMITIVE_SIZE = 100.0

_KEYS = {
    "sphere": ({"center", "radius"}, {"body"}),
    "capsule": ({"a", "b", "radius"}, {"body"}),
    "cylinder": ({"a", "b", "radius"}, {"body"}),
    "box": ({"center", "size"}, {"rpy", "body"}),
}
_FORMS = "{sphere: {center, radius}}, {capsule: {a, b, radius}}, {cylinder: {a, b, radius}} or {box: {center, size, rpy}}"


def _point(ctx: SchemaContext, value: Any, path: str, scale: float, what: str) -> np.ndarray:
    if not isinstance(value, list) or len(value) != 3:
        raise ctx.error(path, f"expected [x, y, z] ({what}), got {ctx.describe(value)}")
    return np.array([ctx.number(v, f"{path}[{k}]") * scale for k, v in enumerate(value)])


def _size(ctx: SchemaContext, value: float, path: str, what: str) -> float:
    if not 0 < value <= MAX_PRIMITIVE_SIZE:
        raise ctx.error(path, f"expected {what} > 0 and at most {MAX_PRIMITIVE_SIZE:g} m, got {value:g} m")
    return value


def parse_primitive(ctx: SchemaContext, item: Any, path: str, joint: bool | None) -> Primitive:
    """One item of a primitive list -> the primitive (SI). ``joint``: whether ``body: output`` is allowed
    (a joint module's); ``None``: no ``body`` key at all (an obstacle in the world frame)."""
    if not isinstance(item, dict) or len(item) != 1 or next(iter(item)) not in _KEYS:
        raise ctx.error(path, f"expected one of {_FORMS}, got {ctx.describe(item)}")
    kind, spec = next(iter(item.items()))
    path = ctx.join(path, kind)
    required, optional = _KEYS[kind]
    if joint is None:
        optional = optional - {"body"}
    spec = ctx.mapping(spec, path, required | optional, f"a {kind}")
    for key in sorted(required):
        ctx.require(spec, key, path, f"the {kind}'s {key}")
    body = spec.get("body", "input")
    if body not in ("input", "output"):
        raise ctx.error(ctx.join(path, "body"), f"expected 'input' (the housing) or 'output' (moved by the joint), got {ctx.describe(body)}")
    if body == "output" and not joint:
        raise ctx.error(ctx.join(path, "body"), "'body: output' is for a joint module (a link module is one body)")
    ls = ctx.length_scale
    if kind == "box":
        center = _point(ctx, spec["center"], ctx.join(path, "center"), ls, "the box's centre")
        size = _point(ctx, spec["size"], ctx.join(path, "size"), ls, "the box's edge lengths")
        for k in range(3):
            _size(ctx, float(size[k]), f"{ctx.join(path, 'size')}[{k}]", "an edge length")
        rpy = _point(ctx, spec.get("rpy", [0, 0, 0]), ctx.join(path, "rpy"), ctx.angle_scale, "roll, pitch, yaw")
        pose = np.eye(4)
        pose[:3, :3] = se3.rpy_to_matrix(*rpy)
        pose[:3, 3] = center
        return Box(pose, size, body)
    radius = _size(ctx, ctx.number(spec["radius"], ctx.join(path, "radius")) * ls, ctx.join(path, "radius"), "a radius")
    if kind == "sphere":
        return Sphere(_point(ctx, spec["center"], ctx.join(path, "center"), ls, "the sphere's centre"), radius, body)
    a = _point(ctx, spec["a"], ctx.join(path, "a"), ls, f"one end of the {kind}'s axis")
    b = _point(ctx, spec["b"], ctx.join(path, "b"), ls, f"the other end of the {kind}'s axis")
    length = float(np.linalg.norm(b - a))
    if length > MAX_PRIMITIVE_SIZE:
        raise ctx.error(path, f"the {kind} is {length:g} m long; at most {MAX_PRIMITIVE_SIZE:g} m")
    if kind == "capsule":
        return Capsule(a, b, radius, body)
    if not length > 0:
        raise ctx.error(ctx.join(path, "b"), "a cylinder's end centres a and b must differ (a disc of no height is not a solid)")
    return Cylinder(a, b, radius, body)


def parse_collision(ctx: SchemaContext, spec: dict, path: str, joint: bool) -> tuple[Primitive, ...]:
    """A module's ``collision`` list -> its primitives in its input frame (SI); ``()`` when the key is absent.

    Parameters
    ----------
    ctx
        The file, its units and located errors.
    spec
        The module's mapping.
    path
        The module's key path (``modules.NAME``).
    joint
        Whether the module is a joint module (``body: output`` allowed).
    """
    value = spec.get("collision")
    if value is None:
        return ()
    cpath = ctx.join(path, "collision")
    if not isinstance(value, list):
        raise ctx.error(cpath, f"expected a list of primitives ({_FORMS}), got {ctx.describe(value)}")
    if len(value) > MAX_PRIMITIVES:
        raise ctx.error(cpath, f"{len(value)} primitives; at most {MAX_PRIMITIVES} a module")
    return tuple(parse_primitive(ctx, item, f"{cpath}[{k}]", joint) for k, item in enumerate(value))
