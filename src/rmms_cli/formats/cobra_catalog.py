"""A CoBRA module database (:mod:`rmms_cli.formats.cobra`) as an rmms catalog: modules by ID, interfaces, mating rule.

Frames
    CoBRA (timor-python) connects two modules by turning the frame of one connector half a turn about
    its x axis onto the other (``Rot(x, π)``: both connector z axes point away from their bodies); the
    world's base connector is ``Rot(x, π)`` of the world frame. rmms connects an upper module's input
    frame onto the lower module's output frame directly. So a module's input frame here is its input
    connector's frame turned by ``Rot(x, π)`` (the frame of the connector it mates with) and its output
    frame is its output connector's frame. With ``P_in``, ``P_out`` the connector poses in their bodies
    and, for each joint on the way from the input body to the output body, ``poseParent · Z(q) ·
    poseChild``, a module is

        L = Rot(x, π) · P_in⁻¹ · [poseParent_1 · Z(q_1) · poseChild_1] ⋯ · P_out,

    and an assembly of these modules (no twist, base and tool the identity) has timor's forward
    kinematics: the world -> the last module's output connector. A joint met from its child body is
    ``poseChild⁻¹ · Z(q) · poseParent⁻¹``, as timor builds its model (the joint placed at the joint
    frame reached from the child, moving by +q about its z axis).

Modules
    A module without joints is a :class:`~rmms_cli.modular.assembly.LinkModule`; one with a joint and a
    massless output body a :class:`~rmms_cli.modular.assembly.JointModule` (the output body's primitives
    with ``body: output``); any other a :class:`~rmms_cli.modular.multijoint.MultiJointModule` (a Schunk
    PowerBall: two joints and three bodies; a one-joint module whose output body has a mass: one joint
    and a ``distal`` body). Each body's inertial goes to the frame :mod:`rmms_cli.modular.multijoint` puts it in. A
    module has exactly two connectors: the female one is the input and the male one the output (for
    two of one gender, the one whose ID says ``proximal``/``distal``).

Interfaces
    A connector's interface type is ``TYPE[SIZE]:GENDER`` (``schunk[1]:m``); an output mates with an input
    of the same type and size and a matching gender (f with m, h with h), as timor's ``Connector.connects``.
    The catalog's ``mates`` lists, for every output type of the file and for the complement of every
    input type (the world's side of a ``base`` connector), the input types it mates with.

Collision
    Boxes, cylinders and spheres become :mod:`rmms_cli.collision.primitives` in the module's frames. A
    mesh becomes its bounding primitive (a cylinder, capsule or box: :mod:`rmms_cli.formats.cobra_mesh`) when
    its file can be read beside the JSON; else it has no primitive and its file name is kept
    (:attr:`CobraCatalog.meshes`).
"""

from __future__ import annotations

import dataclasses
import os
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np

from rmms_cli.collision.primitives import Box, Capsule, Cylinder, Primitive, Sphere
from rmms_cli.dynamics.inertial import Inertial
from rmms_cli.errors import RmmsInputError, quote
from rmms_cli.formats.cobra import (
    CobraBody,
    CobraConnector,
    CobraFile,
    CobraGeometry,
    CobraJoint,
    CobraModule,
    load_cobra,
)
from rmms_cli.formats.cobra_mesh import Bound, bounding_primitive, mesh_parts, mesh_path
from rmms_cli.modular.assembly import CatalogEntry, JointModule, LinkModule
from rmms_cli.modular.interfaces import MAX_TYPE_CHARS, NO_OUTPUT, Interfaces, MatingRules
from rmms_cli.modular.multijoint import MAX_MODULE_JOINTS, MultiJointModule
from rmms_cli.typing import FloatArray

__all__ = ["ROT_X_PI", "CobraCatalog", "catalog_from_cobra", "connector_type", "connects", "load_cobra_catalog", "mating_rules",
           "mesh_capsules", "module_from_cobra", "primitive", "primitives", "resolve_module"]

#: ``Rot(x, π)``, exactly: how CoBRA turns one connector frame onto the other.
ROT_X_PI = np.diag([1.0, -1.0, -1.0, 1.0])
_COMPLEMENT: dict[str, Literal["f", "m", "h"]] = {"f": "m", "m": "f", "h": "h"}

CobraEntry = LinkModule | JointModule | MultiJointModule


@dataclass(frozen=True)
class CobraCatalog:
    """A CoBRA file as a catalog.

    Attributes
    ----------
    modules
        Module ID -> module (SI), in file order.
    rules
        The mating rule of the connectors (see the module docstring).
    aliases
        A module ``name`` that is unique in the file and no module's ID -> that module's ID.
    names
        Module ID -> its CoBRA ``name``.
    meshes
        Module ID -> the mesh files of its collision geometry that have no primitive, each with why.
    capsules
        Module ID -> the mesh files of its collision geometry written as their bounding primitives.
    notes
        Module ID -> what the import changed (an inertia left out), one line each.
    ignore_collisions
        The file's ``ignore_collisions`` mode, or ``None``.
    source
        The file.
    """

    modules: dict[str, CobraEntry]
    rules: MatingRules
    aliases: Mapping[str, str] = field(default_factory=dict)
    names: Mapping[str, str] = field(default_factory=dict)
    meshes: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    capsules: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    notes: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    ignore_collisions: str | None = None
    source: str = ""

    def catalog_parts(self) -> tuple[dict[str, CatalogEntry], MatingRules, dict[str, str]]:
        """``(modules, rules, aliases)``: the fields of :class:`rmms_cli.formats.yaml_schema.Catalog` (copies)."""
        modules: dict[str, CatalogEntry] = dict(self.modules)
        return modules, self.rules, dict(self.aliases)


def connector_type(c: CobraConnector) -> str:
    """The interface type of a connector: ``TYPE[SIZE,...]:GENDER`` (sizes as the shortest text of the number)."""
    size = ",".join(_number_text(s) for s in c.size)
    return f"{c.type}[{size}]:{c.gender}"


def _number_text(x: float) -> str:
    text = repr(float(x) + 0.0)
    return text[:-2] if text.endswith(".0") else text


def connects(out: CobraConnector, inp: CobraConnector) -> bool:
    """Whether two connectors mate (timor's ``Connector.connects``): same type and size, f with m or h with h."""
    return out.type == inp.type and out.size == inp.size and _COMPLEMENT[out.gender] == inp.gender


def resolve_module(catalog: CobraCatalog, name: str) -> str | None:
    """The ID of the module a sequence names: its ID, or its CoBRA name where that is unique; ``None`` when neither."""
    if name in catalog.modules:
        return name
    return catalog.aliases.get(name)


def _inv(T: FloatArray) -> FloatArray:
    out = np.eye(4)
    out[:3, :3] = T[:3, :3].T
    out[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return out


def _ends(m: CobraModule) -> tuple[tuple[CobraConnector, CobraBody], tuple[CobraConnector, CobraBody]]:
    """The input and the output connector of a module, each with its body."""
    found = [(c, b) for b in m.bodies for c in b.connectors]
    if len(found) != 2:
        raise RmmsInputError(f"a module here has one input and one output connector, this one has {len(found)}",
                             key_path=f"{m.path}.bodies (module {quote(m.id)})")
    (a, _), (b, _) = found
    genders = {a.gender, b.gender}
    if genders == {"f", "m"}:
        return (found[0], found[1]) if a.gender == "f" else (found[1], found[0])
    hint = [("proximal" in c.id.lower(), "distal" in c.id.lower()) for c, _ in found]
    if hint[0] == (True, False) or hint[1] == (False, True):
        return found[0], found[1]
    if hint[1] == (True, False) or hint[0] == (False, True):
        return found[1], found[0]
    raise RmmsInputError(f"cannot tell the input connector from the output one: both are {a.gender} and neither ID says "
                         "'proximal' or 'distal'", key_path=f"{m.path}.bodies (module {quote(m.id)})")


def _path(m: CobraModule, start: str, goal: str) -> list[tuple[CobraJoint, bool]]:
    """The joints from body ``start`` to body ``goal`` (each with True when met from its parent); all must be on it."""
    edges: dict[str, list[tuple[CobraJoint, bool, str]]] = {b.id: [] for b in m.bodies}
    for j in m.joints:
        edges[j.parent].append((j, True, j.child))
        edges[j.child].append((j, False, j.parent))
    where = f"{m.path}.joints (module {quote(m.id)})"
    if len(m.joints) != len(m.bodies) - 1:
        raise RmmsInputError(f"{len(m.bodies)} bodies and {len(m.joints)} joints: a module here is a chain of bodies, one joint between two",
                             key_path=where)
    came: dict[str, tuple[str, CobraJoint, bool] | None] = {start: None}
    todo = deque([start])
    while todo:
        body = todo.popleft()
        for j, forward, other in edges[body]:
            if other not in came:
                came[other] = (body, j, forward)
                todo.append(other)
    if len(came) != len(m.bodies):
        lost = next(b.id for b in m.bodies if b.id not in came)
        raise RmmsInputError(f"body {quote(lost)} is joined to no other body of the module", key_path=where)
    steps: list[tuple[CobraJoint, bool]] = []
    node = goal
    while (prev := came[node]) is not None:
        node, j, forward = prev
        steps.append((j, forward))
    steps.reverse()
    if len(steps) != len(m.joints):
        off = next(j.id for j in m.joints if all(j is not s for s, _ in steps))
        raise RmmsInputError(f"joint {quote(off)} is not between the module's two connectors (a branch: not a serial module)", key_path=where)
    return steps


def _pre(j: CobraJoint, forward: bool) -> FloatArray:
    """The body before the joint -> the joint frame (z its axis, q with its sign)."""
    return j.pose_parent if forward else _inv(j.pose_child)


def _post(j: CobraJoint, forward: bool) -> FloatArray:
    """The joint frame (moved by q) -> the body after the joint."""
    return j.pose_child if forward else _inv(j.pose_parent)


def _inertial(body: CobraBody, T: FloatArray, notes: list[str]) -> Inertial:
    """The body's inertial in the frame that ``T`` maps its body frame into.

    An inertia that no body has (IMPROV's L5 breaks the triangle inequality) is left out: the body is
    a point mass at its CoM, and ``notes`` gets a line saying so.
    """
    try:
        body_inertial = Inertial(body.mass, body.r_com, body.inertia)
    except RmmsInputError as exc:
        body_inertial = Inertial(body.mass, body.r_com)
        notes.append(f"body {quote(body.id)}: {exc.message}; its inertia is left out (a point mass at its centre of mass)")
    return body_inertial.transformed(T)


#: A mesh's bounding primitives in the mesh's own frame (scaled; one :data:`~rmms_cli.formats.cobra_mesh.Bound` a part), by ``(file, scale)``.
Capsules = Mapping[tuple[str, tuple[float, ...]], tuple[Bound, ...]]


def _bound(kind: str, a: FloatArray, b: FloatArray, r: float, pose: FloatArray, body: str) -> Primitive:
    if kind == "box":
        return Box(pose @ a, b, body)  # type: ignore[arg-type]  # "input" or "output"
    solid = Capsule if kind == "capsule" else Cylinder
    return solid(pose[:3, :3] @ a + pose[:3, 3], pose[:3, :3] @ b + pose[:3, 3], r, body)  # type: ignore[arg-type]


def primitives(g: CobraGeometry, T: FloatArray, body: str = "input", capsules: Capsules | None = None) -> tuple[Primitive, ...]:
    """A geometry as primitives in the frame that ``T`` (4, 4) maps its body frame into: one for a box,
    cylinder or sphere; a mesh's bounding primitives from ``capsules`` (by file and scale; none when absent)."""
    pose = T @ g.pose
    if g.kind == "mesh":
        return tuple(_bound(*found, pose, body) for found in (capsules or {}).get((g.file or "", g.scale), ()))
    single = primitive(g, T, body)
    return () if single is None else (single,)


def primitive(g: CobraGeometry, T: FloatArray, body: str = "input") -> Primitive | None:
    """A box, cylinder or sphere as a primitive in the frame that ``T`` (4, 4) maps its body frame into (``None``: a mesh)."""
    pose = T @ g.pose
    if g.kind == "sphere":
        return Sphere(pose[:3, 3], g.params["r"], body)  # type: ignore[arg-type]  # "input" or "output"
    if g.kind == "cylinder":
        half = 0.5 * g.params["z"] * pose[:3, 2]
        return Cylinder(pose[:3, 3] - half, pose[:3, 3] + half, g.params["r"], body)  # type: ignore[arg-type]
    if g.kind == "box":
        return Box(pose, np.array([g.params["x"], g.params["y"], g.params["z"]]), body)  # type: ignore[arg-type]
    return None


def _primitives(b: CobraBody, T: FloatArray, capsules: Capsules, body: str = "input") -> tuple[Primitive, ...]:
    return tuple(p for g in b.collision for p in primitives(g, T, body, capsules))


def _interfaces(inp: CobraConnector, out: CobraConnector, where: str) -> Interfaces:
    types = []
    for c in (inp, out):
        t = connector_type(c)
        if len(t) > MAX_TYPE_CHARS or not t.isprintable() or t != t.strip() or t.lower() == NO_OUTPUT:
            raise RmmsInputError(f"connector {quote(c.id)}: its interface type {quote(t)} is not one rmms can name "
                                 f"(printable, no surrounding spaces, at most {MAX_TYPE_CHARS} characters)", key_path=where)
        types.append(t)
    return Interfaces(input=types[0], output=types[1])


def _joint_part(j: CobraJoint, Jo: FloatArray, inertial: Inertial, collision: tuple[Primitive, ...], where: str) -> JointModule:
    if (j.lower is None) != (j.upper is None):
        raise RmmsInputError(f"joint {quote(j.id)} has a limit on one side only; rmms takes both or none (revolute)", key_path=where)
    limits = None if j.lower is None or j.upper is None else (j.lower, j.upper)
    return JointModule(name=j.id, joint=j.type, Jo=Jo, Ju=np.eye(4), limits=limits, velocity=j.velocity, acceleration=j.acceleration,
                       effort=j.effort, inertial=inertial, collision=collision)


def module_from_cobra(m: CobraModule, notes: list[str] | None = None, capsules: Capsules | None = None) -> CobraEntry:
    """One CoBRA module as a catalog module named by its ID (see the module docstring for the frames).

    ``notes`` (when given) gets a line for each body whose inertia is left out (:func:`_inertial`);
    ``capsules`` are the bounding primitives of its meshes (a mesh without one has no primitive).

    Raises
    ------
    RmmsInputError
        For a module that is not a chain between two connectors, more than
        :data:`~rmms_cli.modular.multijoint.MAX_MODULE_JOINTS` joints, a body that is not physical,
        a one-sided joint limit, a connector type rmms cannot name.
    """
    where = f"{m.path} (module {quote(m.id)})"
    notes = [] if notes is None else notes
    capsules = {} if capsules is None else capsules
    (c_in, b_in), (c_out, b_out) = _ends(m)
    steps = _path(m, b_in.id, b_out.id)
    faces = _interfaces(c_in, c_out, where)
    bodies = {b.id: b for b in m.bodies}
    A0 = ROT_X_PI @ _inv(c_in.pose)
    if not steps:
        return LinkModule(name=m.id, L=A0 @ c_out.pose, inertial=_inertial(b_in, A0, notes), interfaces=faces,
                          collision=_primitives(b_in, A0, capsules))
    if len(steps) > MAX_MODULE_JOINTS:
        raise RmmsInputError(f"{len(steps)} joints in one module; at most {MAX_MODULE_JOINTS}", key_path=where)
    parts: list[JointModule] = []
    before, frame = b_in, A0  # the body before the next joint, and its body frame in the frame that joint's Jo starts from
    for j, forward in steps:
        parts.append(_joint_part(j, frame @ _pre(j, forward), _inertial(before, frame, notes), _primitives(before, frame, capsules), where))
        before, frame = bodies[j.child if forward else j.parent], _post(j, forward)
    Ju = frame @ c_out.pose
    distal = _inertial(before, frame, notes)
    moved = _primitives(before, parts[-1].Jo @ frame, capsules, "output")
    last = dataclasses.replace(parts[-1], collision=parts[-1].collision + moved)
    if len(parts) == 1 and distal.mass == 0.0:
        return dataclasses.replace(last, name=m.id, Ju=Ju, interfaces=faces)
    parts[-1] = last
    return MultiJointModule(name=m.id, joints=tuple(parts), Ju=Ju, distal=distal, interfaces=faces)


def mating_rules(modules: Sequence[CobraModule]) -> MatingRules:
    """The catalog's ``mates``: every output type and the complement of every input type -> the input types it mates with."""
    ends = [_ends(m) for m in modules]
    inputs = {connector_type(c): c for (c, _), _ in ends}
    keys = {connector_type(c): c for _, (c, _) in ends}
    for c in list(inputs.values()):
        world = dataclasses.replace(c, gender=_COMPLEMENT[c.gender])  # what a base connector is mounted on
        keys.setdefault(connector_type(world), world)
    return MatingRules({k: frozenset(t for t, c in inputs.items() if connects(out, c)) for k, out in keys.items()})


def mesh_capsules(cobra: CobraFile, folder: Path | None) -> tuple[dict, dict[str, list[str]], dict[str, list[str]]]:
    """The bounding primitives of the file's meshes read from ``folder`` (none when ``None``).

    Returns
    -------
    capsules, missing, bounded
        ``(file, scale) ->`` :data:`~rmms_cli.formats.cobra_mesh.Bound` in the mesh's frame, m; module ID -> the
        meshes without a primitive (each with why); module ID -> the meshes written as bounding primitives.
    """
    capsules: dict = {}
    reasons: dict[tuple[str, tuple[float, ...]], str] = {}
    missing: dict[str, list[str]] = {}
    bounded: dict[str, list[str]] = {}
    for m in cobra.modules:
        for file, scale in ((g.file, g.scale) for b in m.bodies for g in b.collision if g.kind == "mesh" and g.file is not None):
            key = (file, scale)
            if key not in capsules and key not in reasons:
                if folder is None:
                    reasons[key] = "not read"
                else:
                    try:
                        capsules[key] = tuple(bounding_primitive(part * np.array(scale)) for part in mesh_parts(mesh_path(folder, file)))
                    except RmmsInputError as exc:
                        reasons[key] = exc.message
            if key in capsules:
                bounded.setdefault(m.id, []).append(file)
            else:
                missing.setdefault(m.id, []).append(f"{file} ({reasons[key]})")
    return capsules, missing, bounded


def catalog_from_cobra(cobra: CobraFile, mesh_folder: Path | None = None) -> CobraCatalog:
    """A CoBRA file as a catalog (see the module docstring).

    Parameters
    ----------
    cobra
        The file as read.
    mesh_folder
        Where its mesh files are (the JSON's folder); ``None``: none is read, a mesh has no primitive.

    Raises
    ------
    RmmsInputError
        Naming the file and the module's key path, from :func:`module_from_cobra`.
    """
    notes: dict[str, list[str]] = {m.id: [] for m in cobra.modules}
    capsules, missing, bounded = mesh_capsules(cobra, mesh_folder)
    try:
        modules = {m.id: module_from_cobra(m, notes[m.id], capsules) for m in cobra.modules}
        rules = mating_rules(cobra.modules)
    except RmmsInputError as exc:
        raise exc.with_context(source=cobra.source) from None
    counts: dict[str, int] = {}
    for m in cobra.modules:
        counts[m.name] = counts.get(m.name, 0) + 1
    aliases = {m.name: m.id for m in cobra.modules if counts[m.name] == 1 and m.name not in modules}
    return CobraCatalog(modules=modules, rules=rules, aliases=aliases, names={m.id: m.name for m in cobra.modules},
                        meshes={k: tuple(v) for k, v in missing.items()}, capsules={k: tuple(v) for k, v in bounded.items()},
                        notes={k: tuple(v) for k, v in notes.items() if v}, ignore_collisions=cobra.ignore_collisions,
                        source=cobra.source)


def load_cobra_catalog(path: str | os.PathLike) -> CobraCatalog:
    """Read a CoBRA module file (:func:`~rmms_cli.formats.cobra.load_cobra`) as a catalog (:func:`catalog_from_cobra`)."""
    return catalog_from_cobra(load_cobra(path), Path(path).parent)
