"""Reading a CoBRA module database (JSON, as timor-python ships IMPROV and ``geometric_primitive_modules``).

A CoBRA module file is ``{"modules": [MODULE, ...], "ignore_collisions": MODE?}``; a module is

* ``header``: ``ID`` (the name CoBRA assemblies use), ``name``, and free metadata (author, date, cost, ...);
* ``bodies``: rigid bodies, each with ``ID``, ``mass`` (kg), ``r_com`` (m, body frame), ``inertia`` (3x3,
  kg·m², about the CoM, body axes), ``connectors`` and the ``collision`` (and ``visual``) geometries;
* ``joints``: ``ID``, ``parent`` and ``child`` (body IDs), ``type`` (``revolute``/``prismatic``), ``poseParent``
  (parent body -> joint frame) and ``poseChild`` (joint frame -> child body), ``limits``
  (``positionLower``/``positionUpper`` in rad or m, ``peakTorque``, ``velocity``, ``acceleration``; ``Infinity``
  for none) and drive data (``gearRatio``, ``motorInertia``, ``frictionCoulomb``, ``frictionViscous``).

A connector has ``ID``, ``pose`` (body -> connector, its z axis pointing away from the body), ``gender``
(``f``/``female``, ``m``/``male``, ``h``/``hermaphroditic``), ``type`` (a string) and ``size`` (a list of
numbers). A geometry is ``{type: box|cylinder|sphere|mesh, parameters, pose}``: a box of edges ``x, y, z``,
a cylinder of radius ``r`` and length ``z`` along its z axis, a sphere of radius ``r``, each centred at its
``pose`` in the body frame, or a ``mesh`` (``file``, ``scale``), whose path is kept.

The keys and their meaning are those of the CoBRA module schema as timor-python 1.1.1 reads it
(``timor.Module``, ``timor.Bodies``, ``timor.Joints``, ``timor.Geometry``): the schema itself is published
on the CoBRA site, not in the package. This module only reads and checks the file into plain records
(SI, every number bounded); :mod:`rmms_cli.formats.cobra_catalog` turns them into catalog modules. Every
mistake raises :class:`~rmms_cli.errors.RmmsInputError` naming the file and the JSON key path
(``modules[3].joints[0].limits.positionLower``, with the module's ID).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from rmms_cli.errors import RmmsInputError, quote, suggest
from rmms_cli.formats.yaml_physics import MAX_ACCELERATION
from rmms_cli.limits import MAX_ABS_VALUE, MAX_DOCUMENT_NODES, MAX_NESTING_DEPTH, MAX_VELOCITY, read_input_file
from rmms_cli.modular.assembly import MAX_EFFORT, MAX_MASS
from rmms_cli.spatial import se3
from rmms_cli.typing import FloatArray

__all__ = [
    "GENDERS",
    "MAX_BODIES",
    "MAX_CONNECTORS",
    "MAX_GEOMETRIES",
    "MAX_GEOMETRY_SIZE",
    "MAX_ID_CHARS",
    "MAX_COBRA_MODULES",
    "CobraBody",
    "CobraConnector",
    "CobraFile",
    "CobraGeometry",
    "CobraJoint",
    "CobraModule",
    "load_cobra",
    "parse_cobra",
]

#: Most modules in one file.
MAX_COBRA_MODULES = 1000
#: Most bodies (and joints) in one module.
MAX_BODIES = 64
#: Most connectors on one body.
MAX_CONNECTORS = 16
#: Most collision geometries on one body.
MAX_GEOMETRIES = 64
#: Longest ID, name, type or file text, in characters.
MAX_ID_CHARS = 200
#: Largest size of a geometry (edge, radius, length), in metres.
MAX_GEOMETRY_SIZE = 100.0
#: The genders of a connector, by every spelling CoBRA accepts -> ``f``, ``m`` or ``h``.
GENDERS = {"f": "f", "female": "f", "m": "m", "male": "m", "h": "h", "hermaphroditic": "h"}

_GEOMETRY_PARAMS = {"box": ("x", "y", "z"), "cylinder": ("r", "z"), "sphere": ("r",), "mesh": ()}
_FILE_KEYS = {"modules", "ignore_collisions", "name", "description", "version", "$schema"}
_MODULE_KEYS = {"header", "bodies", "joints"}
_BODY_KEYS = {"ID", "mass", "inertia", "r_com", "connectors", "visual", "collision", "gazebo"}
_CONNECTOR_KEYS = {"ID", "pose", "gender", "type", "size"}
_JOINT_KEYS = {"ID", "parent", "child", "type", "passive", "poseParent", "poseChild", "limits", "gearRatio", "motorInertia",
               "frictionCoulomb", "frictionViscous"}
_LIMIT_KEYS = {"positionLower", "positionUpper", "peakTorque", "velocity", "acceleration"}
_GEOMETRY_KEYS = {"type", "parameters", "pose"}


@dataclass(frozen=True)
class CobraConnector:
    """A connector: ``pose`` (4, 4) body -> connector (m), ``gender`` ``f``/``m``/``h``, ``type`` and ``size``."""

    id: str
    pose: FloatArray
    gender: Literal["f", "m", "h"]
    type: str
    size: tuple[float, ...]


@dataclass(frozen=True)
class CobraGeometry:
    """A collision geometry in its body's frame: ``kind``, ``pose`` (4, 4, m) and its parameters (SI).

    ``params`` holds ``x, y, z`` (box edges), ``r, z`` (cylinder radius and length along the pose's z),
    ``r`` (sphere), or nothing for a mesh, whose ``file`` (as written) and ``scale`` are kept.
    """

    kind: Literal["box", "cylinder", "sphere", "mesh"]
    pose: FloatArray
    params: Mapping[str, float]
    file: str | None = None
    scale: tuple[float, ...] = (1.0, 1.0, 1.0)


@dataclass(frozen=True)
class CobraBody:
    """A rigid body: mass (kg), ``r_com`` (3,) and ``inertia`` (3, 3) about the CoM, both in the body frame."""

    id: str
    mass: float
    r_com: FloatArray
    inertia: FloatArray
    connectors: tuple[CobraConnector, ...]
    collision: tuple[CobraGeometry, ...]


@dataclass(frozen=True)
class CobraJoint:
    """A joint between two bodies: ``parent -> poseParent -> Z(q) -> poseChild -> child`` (SI).

    ``lower``/``upper`` in rad or m (``None`` when infinite); ``effort`` (N·m or N), ``velocity``
    (rad/s or m/s) and ``acceleration`` are ``None`` when the file gives ``Infinity``.
    """

    id: str
    parent: str
    child: str
    type: Literal["revolute", "prismatic"]
    pose_parent: FloatArray
    pose_child: FloatArray
    lower: float | None
    upper: float | None
    effort: float | None
    velocity: float | None
    acceleration: float | None
    drive: Mapping[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class CobraModule:
    """One module of the file: ``id`` (its header ``ID``), ``name``, bodies and joints; ``path`` is its key path."""

    id: str
    name: str
    bodies: tuple[CobraBody, ...]
    joints: tuple[CobraJoint, ...]
    path: str


@dataclass(frozen=True)
class CobraFile:
    """A CoBRA module file as read: its modules in file order and its ``ignore_collisions`` mode (or ``None``)."""

    source: str
    modules: tuple[CobraModule, ...]
    ignore_collisions: str | None = None


class _Ctx:
    """The file being read, for located one-line errors."""

    def __init__(self, source: str):
        self.source = source
        self.note = ""  # " (module 'ID')" while a module is read

    def error(self, path: str, message: str) -> RmmsInputError:
        return RmmsInputError(message, source=self.source, key_path=f"{path}{self.note}" if path else None)

    def mapping(self, value: Any, path: str, allowed: set[str], what: str) -> dict:
        if not isinstance(value, dict):
            raise self.error(path, f"expected an object ({what}), got {_describe(value)}")
        for key in value:
            if key not in allowed:
                raise self.error(_join(path, key), f"unknown key {quote(key)}{suggest(key, allowed)}; allowed: {', '.join(sorted(allowed))}")
        return value

    def require(self, mapping: dict, key: str, path: str, what: str) -> Any:
        if mapping.get(key) is None:
            raise self.error(_join(path, key), f"missing required key ({what})")
        return mapping[key]

    def items(self, value: Any, path: str, limit: int, what: str) -> list:
        if not isinstance(value, list):
            raise self.error(path, f"expected a list ({what}), got {_describe(value)}")
        if len(value) > limit:
            raise self.error(path, f"{len(value)} entries is more than the limit of {limit}")
        return value

    def text(self, value: Any, path: str, what: str, empty: bool = False) -> str:
        if isinstance(value, (int, float)) and not isinstance(value, bool) and path.endswith("ID"):
            value = str(value)  # an ID written as a number: timor reads it as its text
        if not isinstance(value, str) or (not empty and not value.strip()):
            raise self.error(path, f"expected {what} (a non-empty string), got {_describe(value)}")
        if len(value) > MAX_ID_CHARS:
            raise self.error(path, f"{what} has {len(value)} characters, more than the limit of {MAX_ID_CHARS}")
        return value

    def number(self, value: Any, path: str, lo: float = -MAX_ABS_VALUE, hi: float = MAX_ABS_VALUE, infinite: bool = False) -> float:
        """A finite number in [lo, hi]; ``math.inf`` for ``Infinity`` where ``infinite`` (no limit)."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.error(path, f"expected a number, got {_describe(value)}")
        x = float(value)
        if infinite and x == math.inf:
            return x
        if not (math.isfinite(x) and lo <= x <= hi):
            raise self.error(path, f"expected a finite number from {lo:g} to {hi:g}, got {_describe(value)}")
        return x

    def vector(self, value: Any, path: str, n: int, what: str) -> FloatArray:
        if not isinstance(value, list) or len(value) != n:
            raise self.error(path, f"expected {n} numbers ({what}), got {_describe(value)}")
        return np.array([self.number(v, f"{path}[{k}]") for k, v in enumerate(value)])

    def matrix(self, value: Any, path: str, what: str) -> FloatArray:
        if not isinstance(value, list) or len(value) not in (3, 4):
            raise self.error(path, f"expected a {what} (a list of rows), got {_describe(value)}")
        n = len(value)
        return np.array([self.vector(row, f"{path}[{k}]", n, f"row {k} of a {n}x{n} matrix") for k, row in enumerate(value)])

    def pose(self, value: Any, path: str) -> FloatArray:
        """A 4x4 rigid transform (m); a missing pose is the identity, as in timor."""
        if value is None:
            return np.eye(4)
        T = self.matrix(value, path, "4x4 homogeneous transform")
        if T.shape != (4, 4):
            raise self.error(path, f"expected a 4x4 homogeneous transform, got a {T.shape[0]}x{T.shape[1]} matrix")
        problem = se3.rigid_defect(T)
        if problem:
            raise self.error(path, f"not a rigid transform: {problem}")
        return T


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def _describe(value: Any) -> str:
    if value is None:
        return "nothing (null)"
    text = repr(value)
    return f"{type(value).__name__} {text[:37] + '...' if len(text) > 40 else text}"


def _connector(ctx: _Ctx, value: Any, path: str) -> CobraConnector:
    spec = ctx.mapping(value, path, _CONNECTOR_KEYS, "a connector: ID, pose, gender, type, size")
    cid = ctx.text(ctx.require(spec, "ID", path, "the connector's ID"), _join(path, "ID"), "an ID")
    gender = spec.get("gender", "h")
    if not isinstance(gender, str) or gender not in GENDERS:
        raise ctx.error(_join(path, "gender"), f"expected a gender f, m or h (female, male, hermaphroditic), got {_describe(gender)}")
    ctype = ctx.text(spec.get("type", ""), _join(path, "type"), "a connector type", empty=True)
    size = spec.get("size", [])
    size = [size] if isinstance(size, (int, float)) and not isinstance(size, bool) else size
    sizes = ctx.items(size, _join(path, "size"), 16, "the connector's size, numbers")
    return CobraConnector(id=cid, pose=ctx.pose(spec.get("pose"), _join(path, "pose")), gender=GENDERS[gender],  # type: ignore[arg-type]  # a value of GENDERS
                          type=ctype, size=tuple(ctx.number(s, f"{path}.size[{k}]") for k, s in enumerate(sizes)))


def _geometry(ctx: _Ctx, value: Any, path: str) -> CobraGeometry:
    spec = ctx.mapping(value, path, _GEOMETRY_KEYS, "a geometry: type, parameters, pose")
    kind = ctx.require(spec, "type", path, "box, cylinder, sphere or mesh")
    if kind not in _GEOMETRY_PARAMS:
        raise ctx.error(_join(path, "type"), f"expected box, cylinder, sphere or mesh, got {_describe(kind)}{suggest(kind, _GEOMETRY_PARAMS)}")
    ppath = _join(path, "parameters")
    raw = spec.get("parameters") or {}
    if not isinstance(raw, dict):
        raise ctx.error(ppath, f"expected an object of the {kind}'s parameters, got {_describe(raw)}")
    pose = ctx.pose(spec.get("pose"), _join(path, "pose"))
    if kind == "mesh":
        file = ctx.text(ctx.require(raw, "file", ppath, "the mesh file"), _join(ppath, "file"), "a mesh file name")
        scale = raw.get("scale", 1.0)
        scales = [scale] * 3 if isinstance(scale, (int, float)) and not isinstance(scale, bool) else scale
        vec = ctx.vector(scales, _join(ppath, "scale"), 3, "the mesh's scale x, y, z")
        return CobraGeometry(kind="mesh", pose=pose, params={}, file=file, scale=tuple(float(v) for v in vec))
    aliases: dict[str, str] = {"radius": "r", "length": "z"} if kind == "cylinder" else {}
    params: dict[str, Any] = {aliases.get(str(k), str(k)): v for k, v in raw.items()}
    names = _GEOMETRY_PARAMS[kind]
    for key in params:
        if key not in names:
            raise ctx.error(_join(ppath, key), f"unknown parameter {quote(key)} of a {kind}; expected {', '.join(names)}")
    values = {}
    for key in names:
        what = f"the {kind}'s {key} (m)"
        values[key] = ctx.number(ctx.require(params, key, ppath, what), _join(ppath, key), 0.0, MAX_GEOMETRY_SIZE)
        if values[key] <= 0.0:
            raise ctx.error(_join(ppath, key), f"expected {what} > 0, got 0")
    return CobraGeometry(kind=kind, pose=pose, params=values)


def _body(ctx: _Ctx, value: Any, path: str) -> CobraBody:
    spec = ctx.mapping(value, path, _BODY_KEYS, "a body: ID, mass, inertia, r_com, connectors, collision")
    bid = ctx.text(ctx.require(spec, "ID", path, "the body's ID"), _join(path, "ID"), "an ID")
    mass = ctx.number(spec.get("mass", 0.0), _join(path, "mass"), 0.0, MAX_MASS)
    r_com = ctx.vector(spec.get("r_com", [0.0, 0.0, 0.0]), _join(path, "r_com"), 3, "the centre of mass x, y, z in m")
    inertia = ctx.matrix(spec.get("inertia", [[0.0] * 3] * 3), _join(path, "inertia"), "3x3 inertia matrix")
    if inertia.shape != (3, 3):
        raise ctx.error(_join(path, "inertia"), "expected a 3x3 inertia matrix (kg*m^2, about the centre of mass)")
    cpath = _join(path, "connectors")
    connectors = tuple(_connector(ctx, c, f"{cpath}[{k}]") for k, c in enumerate(ctx.items(spec.get("connectors", []), cpath, MAX_CONNECTORS, "connectors")))
    gpath = _join(path, "collision")
    raw = spec.get("collision", [])
    raw = [raw] if isinstance(raw, dict) else raw  # timor accepts one geometry or a list
    collision = tuple(_geometry(ctx, g, f"{gpath}[{k}]") for k, g in enumerate(ctx.items(raw, gpath, MAX_GEOMETRIES, "geometries")))
    return CobraBody(id=bid, mass=mass, r_com=r_com, inertia=inertia, connectors=connectors, collision=collision)


def _limit(ctx: _Ctx, limits: dict, key: str, path: str, hi: float = MAX_ABS_VALUE) -> float | None:
    """An optional limit in (0, hi]: ``None`` when absent or ``Infinity``."""
    if limits.get(key) is None:
        return None
    x = ctx.number(limits[key], _join(path, key), 0.0, hi, infinite=True)
    if x == 0.0:
        raise ctx.error(_join(path, key), f"expected a limit > 0 (or Infinity for none), got {_describe(limits[key])}")
    return None if x == math.inf else x


def _joint(ctx: _Ctx, value: Any, path: str) -> CobraJoint:
    spec = ctx.mapping(value, path, _JOINT_KEYS, "a joint: ID, parent, child, type, poseParent, poseChild, limits")
    jid = ctx.text(ctx.require(spec, "ID", path, "the joint's ID"), _join(path, "ID"), "an ID")
    jtype = ctx.require(spec, "type", path, "revolute or prismatic")
    if jtype not in ("revolute", "prismatic"):
        raise ctx.error(_join(path, "type"), f"expected revolute or prismatic, got {_describe(jtype)}{suggest(jtype, ['revolute', 'prismatic'])}")
    if spec.get("passive") not in (None, False, "false", "False"):
        raise ctx.error(_join(path, "passive"), "a passive joint cannot be read (timor does not implement them either)")
    lpath = _join(path, "limits")
    limits = ctx.mapping(spec.get("limits") or {}, lpath, _LIMIT_KEYS, "positionLower, positionUpper, peakTorque, velocity, acceleration")
    bounds: list[float | None] = []
    for key, sign in (("positionLower", -1.0), ("positionUpper", 1.0)):
        if limits.get(key) is None:
            bounds.append(None)
            continue
        x = float(limits[key]) if isinstance(limits[key], (int, float)) and not isinstance(limits[key], bool) else None
        if x == sign * math.inf:
            bounds.append(None)
            continue
        bounds.append(ctx.number(limits[key], _join(lpath, key)))
    lower, upper = bounds
    if lower is not None and upper is not None and not lower < upper:
        raise ctx.error(lpath, f"positionLower ({lower:g}) must be below positionUpper ({upper:g})")
    if jtype == "prismatic" and (lower is None or upper is None):
        raise ctx.error(lpath, "a prismatic joint needs finite positionLower and positionUpper (m)")
    effort = _limit(ctx, limits, "peakTorque", lpath, MAX_EFFORT)  # N*m or N
    velocity = _limit(ctx, limits, "velocity", lpath, MAX_VELOCITY)  # rad/s or m/s
    acceleration = _limit(ctx, limits, "acceleration", lpath, MAX_ACCELERATION)  # rad/s^2 or m/s^2
    drive = {k: ctx.number(spec[k], _join(path, k)) for k in ("gearRatio", "motorInertia", "frictionCoulomb", "frictionViscous") if spec.get(k) is not None}
    return CobraJoint(
        id=jid,
        parent=ctx.text(ctx.require(spec, "parent", path, "the parent body's ID"), _join(path, "parent"), "a body ID"),
        child=ctx.text(ctx.require(spec, "child", path, "the child body's ID"), _join(path, "child"), "a body ID"),
        type=jtype,
        pose_parent=ctx.pose(spec.get("poseParent"), _join(path, "poseParent")),
        pose_child=ctx.pose(spec.get("poseChild"), _join(path, "poseChild")),
        lower=lower,
        upper=upper,
        effort=effort,
        velocity=velocity,
        acceleration=acceleration,
        drive=drive,
    )


def _unique(ctx: _Ctx, ids: list[tuple[str, str]], what: str) -> None:
    seen: dict[str, str] = {}
    for ident, path in ids:
        if ident in seen:
            raise ctx.error(path, f"{what} ID {quote(ident)} is used twice (first at {seen[ident]})")
        seen[ident] = path


def _module(ctx: _Ctx, value: Any, path: str) -> CobraModule:
    spec = ctx.mapping(value, path, _MODULE_KEYS, "a module: header, bodies, joints")
    header = ctx.require(spec, "header", path, "the module's header with its ID")
    hpath = _join(path, "header")
    if not isinstance(header, dict):
        raise ctx.error(hpath, f"expected an object with ID and name, got {_describe(header)}")
    mid = ctx.text(ctx.require(header, "ID", hpath, "the module's ID"), _join(hpath, "ID"), "an ID")
    name = ctx.text(header.get("name", mid), _join(hpath, "name"), "a name")
    where = path
    ctx.note = f" (module {quote(mid)})"
    bpath, jpath = _join(where, "bodies"), _join(where, "joints")
    bodies = tuple(_body(ctx, b, f"{bpath}[{k}]") for k, b in enumerate(ctx.items(ctx.require(spec, "bodies", where, "its bodies"), bpath, MAX_BODIES, "bodies")))
    joints = tuple(_joint(ctx, j, f"{jpath}[{k}]") for k, j in enumerate(ctx.items(spec.get("joints", []), jpath, MAX_BODIES, "joints")))
    if not bodies:
        raise ctx.error(bpath, "a module has at least one body")
    _unique(ctx, [(b.id, f"{bpath}[{k}].ID") for k, b in enumerate(bodies)], "body")
    _unique(ctx, [(j.id, f"{jpath}[{k}].ID") for k, j in enumerate(joints)], "joint")
    _unique(ctx, [(c.id, f"{bpath}[{k}].connectors[{i}].ID") for k, b in enumerate(bodies) for i, c in enumerate(b.connectors)], "connector")
    ids = {b.id for b in bodies}
    for k, j in enumerate(joints):
        for key in ("parent", "child"):
            if getattr(j, key) not in ids:
                raise ctx.error(f"{jpath}[{k}].{key}", f"no body {quote(getattr(j, key))} in this module{suggest(getattr(j, key), ids)}")
        if j.parent == j.child:
            raise ctx.error(f"{jpath}[{k}].child", "a joint connects two different bodies")
    ctx.note = ""
    return CobraModule(id=mid, name=name, bodies=bodies, joints=joints, path=where)


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict:
    out: dict = {}
    for key, value in pairs:
        if key in out:
            raise RmmsInputError(f"duplicate key {quote(key)} in one JSON object")
        out[key] = value
    return out


def _constant(name: str) -> float:
    if name == "NaN":
        raise RmmsInputError("NaN is not a number rmms reads (a missing limit is Infinity)")
    return math.inf if name == "Infinity" else -math.inf


def _count(value: Any, depth: int = 0) -> int:
    """The values of a JSON document (iteratively bounded: deeper than MAX_NESTING_DEPTH raises)."""
    if depth > MAX_NESTING_DEPTH:
        raise RmmsInputError(f"the JSON document is nested more than {MAX_NESTING_DEPTH} levels deep")
    if isinstance(value, dict):
        return 1 + sum(_count(v, depth + 1) for v in value.values())
    if isinstance(value, list):
        return 1 + sum(_count(v, depth + 1) for v in value)
    return 1


def parse_cobra(text: str, source: str) -> CobraFile:
    """Read a CoBRA module database from JSON text.

    Parameters
    ----------
    text
        The document.
    source
        The file name, for messages.

    Raises
    ------
    RmmsInputError
        One line naming ``source`` and the JSON key path: invalid JSON (line and column), a duplicate
        key, NaN, nesting deeper than :data:`~rmms_cli.limits.MAX_NESTING_DEPTH` or more than
        :data:`~rmms_cli.limits.MAX_DOCUMENT_NODES` values, an unknown key, a missing one, a number
        out of its bounds, a transform that is not rigid, an ID used twice.
    """
    ctx = _Ctx(source)
    try:
        data = json.loads(text, object_pairs_hook=_no_duplicates, parse_constant=_constant)
        nodes = _count(data)
    except json.JSONDecodeError as exc:
        raise ctx.error("", f"line {exc.lineno}, column {exc.colno}: invalid JSON: {exc.msg}") from None
    except RmmsInputError as exc:
        raise exc.with_context(source=source) from None
    except RecursionError:
        raise ctx.error("", f"the JSON document is nested more than {MAX_NESTING_DEPTH} levels deep") from None
    if nodes > MAX_DOCUMENT_NODES:
        raise ctx.error("", f"the JSON document has {nodes} values, more than the limit of {MAX_DOCUMENT_NODES}")
    if not isinstance(data, dict) or "modules" not in data:
        raise ctx.error("", f"not a CoBRA module file: expected an object with 'modules', got {type(data).__name__}")
    ctx.mapping(data, "", _FILE_KEYS, "a CoBRA module file with 'modules'")
    raw = ctx.items(data["modules"], "modules", MAX_COBRA_MODULES, "the modules")
    modules = tuple(_module(ctx, m, f"modules[{k}]") for k, m in enumerate(raw))
    if not modules:
        raise ctx.error("modules", "the file has no modules")
    _unique(ctx, [(m.id, _join(m.path, "header.ID")) for m in modules], "module")
    mode = data.get("ignore_collisions")
    if mode is not None and mode not in ("rigid", "via_joint", "rigid_via_joint"):
        raise ctx.error("ignore_collisions", f"expected rigid, via_joint or rigid_via_joint, got {_describe(mode)}")
    return CobraFile(source=source, modules=modules, ignore_collisions=mode)


def load_cobra(path: str | os.PathLike) -> CobraFile:
    """Read a CoBRA module database file (``modules.json``), at most :data:`~rmms_cli.limits.MAX_FILE_BYTES`.

    Raises
    ------
    RmmsInputError
        For a missing or unreadable file, one over the size limit or not UTF-8, and everything
        :func:`parse_cobra` refuses.
    """
    source = str(path)
    raw = read_input_file(path, "a CoBRA module file (JSON)")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise RmmsInputError(f"not UTF-8 text (byte {exc.start}); save the file as UTF-8", source=source) from None
    return parse_cobra(text, source)
