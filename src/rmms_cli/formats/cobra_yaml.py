"""The YAML catalog of a CoBRA module database (``rmms catalog import``): the inverse of the catalog reader.

:func:`catalog_yaml` writes a :class:`~rmms_cli.formats.cobra_catalog.CobraCatalog` in the catalog form that
:func:`rmms_cli.formats.yaml_schema.read_catalog` reads: metres and degrees, ``mates`` from the
connectors, one module per CoBRA ``ID`` (its CoBRA ``name`` in ``description``), a module of several joints
with a ``joints:`` list (:mod:`rmms_cli.formats.yaml_multijoint`), the physics keys
(:func:`~rmms_cli.formats.yaml_physics.physics_items`), ``interfaces`` and ``collision``
(:mod:`rmms_cli.formats.yaml_collision`). Numbers are the shortest text that reads back within 2 ulp and
transforms are written with :func:`~rmms_cli.formats.urdf.transform_to_spec`, so the catalog read back gives
the JSON's forward kinematics to about 1e-15. Text from the JSON is written as YAML double-quoted strings
(JSON escapes), and in comments only with :func:`~rmms_cli.errors.printable`.
"""

from __future__ import annotations

import json
import math

import numpy as np

from rmms_cli.collision.primitives import Box, Cylinder, Primitive, Sphere
from rmms_cli.errors import printable
from rmms_cli.formats.cobra_catalog import CobraCatalog, CobraEntry
from rmms_cli.formats.urdf import fmt_float, transform_to_spec
from rmms_cli.formats.yaml_physics import physics_items
from rmms_cli.modular.assembly import JointModule, LinkModule
from rmms_cli.modular.interfaces import Interfaces
from rmms_cli.spatial import se3
from rmms_cli.typing import FloatArray

__all__ = ["catalog_yaml", "primitive_yaml"]


def _q(text: str) -> str:
    """A YAML scalar for any text: JSON's double-quoted string (valid YAML, every control character escaped)."""
    return json.dumps(text)


def _transform(T: FloatArray) -> str:
    spec = transform_to_spec(T)
    if isinstance(spec, str):
        return _q(spec)
    return f"{{xyz: [{', '.join(spec['xyz'])}], rpy: [{', '.join(spec['rpy'])}]}}"


def _vec(v: FloatArray) -> str:
    return f"[{', '.join(fmt_float(x) for x in np.where(np.abs(v) < 1e-15, 0.0, v))}]"


def primitive_yaml(p: Primitive) -> str:
    """One primitive as an item of a ``collision`` list (metres, degrees)."""
    body = ", body: output" if p.body == "output" else ""
    if isinstance(p, Sphere):
        return f"{{sphere: {{center: {_vec(p.center)}, radius: {fmt_float(p.radius)}{body}}}}}"
    if isinstance(p, Cylinder):
        return f"{{cylinder: {{a: {_vec(p.a)}, b: {_vec(p.b)}, radius: {fmt_float(p.radius)}{body}}}}}"
    if isinstance(p, Box):
        rpy = np.degrees(se3.matrix_to_rpy(p.pose[:3, :3]))
        return f"{{box: {{center: {_vec(p.pose[:3, 3])}, size: {_vec(p.size)}, rpy: {_vec(rpy)}{body}}}}}"
    return f"{{capsule: {{a: {_vec(p.a)}, b: {_vec(p.b)}, radius: {fmt_float(p.radius)}{body}}}}}"


def _interfaces(faces: Interfaces | None) -> list[str]:
    if faces is None:
        return []
    out = "none" if faces.end else (None if faces.output is None else _q(faces.output))
    items = ([f"in: {_q(faces.input)}"] if faces.input is not None else []) + ([f"out: {out}"] if out is not None else [])
    return [f"interfaces: {{{', '.join(items)}}}"]


def _collision(prims: tuple[Primitive, ...], indent: str) -> list[str]:
    if not prims:
        return []
    return [f"{indent}collision:"] + [f"{indent}  - {primitive_yaml(p)}" for p in prims]


def _joint_items(j: JointModule) -> list[str]:
    """The keys of one joint (a one-joint module or an entry of ``joints``) but its ``Ju``, physics and collision."""
    items = [f"joint: {j.joint}", f"Jo: {_transform(j.Jo)}"]
    if j.limits is not None:
        conv = (lambda v: v) if j.joint == "prismatic" else math.degrees
        items.append(f"limits: [{fmt_float(conv(j.limits[0]))}, {fmt_float(conv(j.limits[1]))}]")
    return items + physics_items(j, 1.0, math.pi / 180.0)


def _module(key: str, m: CobraEntry, catalog: CobraCatalog) -> list[str]:
    lines = [f"  {_q(key)}:"]
    name = catalog.names.get(key)
    if name is not None and name != key:
        lines.append(f"    description: {_q(name)}")
    for note in catalog.notes.get(key, ()):
        lines.append(f"    # {printable(note)}")
    for mesh in catalog.capsules.get(key, ()):
        lines.append(f"    # collision mesh {printable(mesh)}: its bounding primitive")
    for mesh in catalog.meshes.get(key, ()):
        lines.append(f"    # collision mesh, no primitive: {printable(mesh)}")
    if isinstance(m, LinkModule):
        lines += ["    kind: link", f"    L: {_transform(m.L)}"] + [f"    {s}" for s in physics_items(m)]
    elif isinstance(m, JointModule):
        lines += ["    kind: joint"] + [f"    {s}" for s in _joint_items(m)] + [f"    Ju: {_transform(m.Ju)}"]
    else:
        lines += ["    kind: joint", "    joints:"]
        for j in m.joints:
            first, *rest = _joint_items(j)
            lines += [f"      - {first}", f"        name: {_q(j.name)}"] + [f"        {s}" for s in rest] + _collision(j.collision, "        ")
        lines.append(f"    Ju: {_transform(m.Ju)}")
        if m.distal is not None:
            lines.append(f"    distal: {{{', '.join(physics_items(LinkModule(name='distal', L=np.eye(4), inertial=m.distal)))}}}")
    lines += [f"    {s}" for s in _interfaces(m.interfaces)]
    if isinstance(m, (LinkModule, JointModule)):
        lines += _collision(m.collision, "    ")
    return lines


def catalog_yaml(catalog: CobraCatalog, source_name: str | None = None) -> str:
    """The YAML catalog text of a CoBRA catalog (see the module docstring).

    Parameters
    ----------
    catalog
        The catalog (:func:`~rmms_cli.formats.cobra_catalog.catalog_from_cobra`).
    source_name
        The JSON file's name for the header comment (default: the catalog's source).
    """
    src = printable(source_name if source_name is not None else catalog.source)
    lines = [f"# A catalog written by rmms catalog import from the CoBRA module file {src}.",
             "# Modules are named by their CoBRA ID (the CoBRA name is the description); connector types are TYPE[SIZE]:GENDER."]
    if catalog.ignore_collisions is not None:
        lines.append(f"# CoBRA ignore_collisions: {printable(catalog.ignore_collisions)}")
    lines += ["units: {length: m, angle: deg}", "mates:"]
    assert catalog.rules.mates is not None  # a CoBRA catalog always declares its rule
    for out, inputs in sorted(catalog.rules.mates.items()):
        lines.append(f"  {_q(out)}: [{', '.join(_q(t) for t in sorted(inputs))}]")
    lines.append("modules:")
    for key, m in catalog.modules.items():
        lines += _module(key, m, catalog)
    return "\n".join(lines) + "\n"
