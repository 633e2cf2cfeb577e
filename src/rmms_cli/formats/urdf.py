"""URDF import and export of modular assemblies (pure functions, no click).

Import
    A URDF joint maps ``parent_T_child(q) = origin(xyz, rpy) · M(axis, q)``
    with ``M`` a rotation about (revolute, continuous) or a translation along
    (prismatic) the unit vector ``axis``. With ``R_a`` any rotation taking z to
    the axis, ``Rot(axis, q) = R_a · Rot(z, q) · R_a^-1``, so the joint becomes a
    joint module with ``Jo = origin · R_a`` and ``Ju = R_a^-1``; a fixed joint
    becomes a link module with ``L = origin``. The modular FK of the resulting
    :class:`~rmms_cli.modular.assembly.Assembly` (world = base link frame, tool = tip
    link frame) equals the URDF's FK for every q.

    A joint's ``<limit effort velocity>`` become the module's effort and velocity
    limits (0, which many files write for "none", is none). The ``<inertial>`` of
    the links become the modules' rigid bodies: each module rides on the link
    before its joint (a joint module's body is its housing, on its input side), so
    the module of path joint k carries the parent link of that joint, in that
    link's frame (its input frame). Links off the path (a camera, a gripper's
    fingers) are carried by the path link they hang from, with the joints off the
    path at zero (Pinocchio's torques with those joints held at 0); the tip link's
    body is added to the last module when it is a fixed joint, else carried by a
    link module with no extent, named after the tip link, appended to the sequence.
    A chain of which no link has an ``<inertial>`` gives modules without a mass; a
    link's inertial that no body can have (URDFs often hold such numbers) leaves
    its module without a mass, and the reason goes in ``metadata["missing_inertials"]``.

Export
    :func:`assembly_to_urdf` writes one link per module (with a cylinder
    visual sized from the module geometry), the twist sigma folded into the
    joint origins, and fixed joints for the base and tool transforms. With the
    modules' masses, every link gets the ``<inertial>`` of the modules it
    carries (a link module's body on its own link, a joint module's housing on
    the link before the joint), and every joint its effort and velocity limits.
    :func:`assembly_to_yaml` writes a self-contained assembly YAML.

Safety
    URDF files are untrusted: they are read by :mod:`rmms_cli.formats.xml_reader`
    (defusedxml), which refuses document type declarations, entity definitions
    and external references on the parsed document, whatever the encoding, so no
    entity is expanded and nothing is fetched; file size, element count and
    nesting are bounded (:mod:`rmms_cli.limits`), and every step here is linear
    in the size of the file. Unexpanded xacro (a xacro element or attribute, or a
    ``${...}`` / ``$(...)`` expression in an attribute) is refused with its line
    and a hint to expand the file first; the ``xmlns:xacro`` declaration that
    expanded files keep is not xacro. Meshes are never read.

All lengths are metres and all angles radians here; YAML output is written in
metres and degrees.
"""

from __future__ import annotations

import math
import os
import re
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from rmms_cli.dynamics.inertial import Inertial, combine
from rmms_cli.dynamics.links import module_inertials
from rmms_cli.errors import RmmsInputError, printable, quote, shorten, suggest
from rmms_cli.formats.xml_reader import parse_untrusted_xml
from rmms_cli.limits import MAX_FILE_BYTES, MAX_VELOCITY, check_arm_size, read_input_file
from rmms_cli.modular.assembly import MAX_EFFORT, Assembly, JointModule, LinkModule, Module, Stage
from rmms_cli.modular.multijoint import module_numbers
from rmms_cli.spatial import se3
from rmms_cli.typing import FloatArray

#: Largest URDF file read, in bytes (the same as every input file: :data:`rmms_cli.limits.MAX_FILE_BYTES`).
MAX_URDF_BYTES = MAX_FILE_BYTES
#: Joint types that are imported, and what they become.
SUPPORTED_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed")
#: Joint types that are refused when they lie on the base-tip path.
UNSUPPORTED_JOINT_TYPES = ("floating", "planar")

#: Namespace URIs of xacro (``http://www.ros.org/wiki/xacro``, ``http://ros.org/wiki/xacro``, ``http://wiki.ros.org/xacro``, ...).
_XACRO_URI = re.compile(r"ros\.org/(wiki/)?xacro/?$", re.IGNORECASE)
#: A xacro expression ``${...}`` or substitution ``$(...)`` in an attribute value.
_XACRO_EXPR = re.compile(r"\$[{(]")
_XACRO_HINT = "xacro robot.urdf.xacro > robot.urdf"

#: Entries of a rotation matrix closer than this to 0 or +-1 count as exact
#: when a transform is written as ``Trans(...) Rot(...)`` (the change is far
#: below the 1e-12 round-trip tolerance).
_EXACT_TOL = 1e-14


# --------------------------------------------------------------------------------------------
# Parsing


@dataclass(frozen=True)
class UrdfJoint:
    """One ``<joint>`` of a URDF, in SI units.

    Attributes
    ----------
    name, type, parent, child
        As in the file.
    origin
        parent link frame -> joint frame at q = 0, (4, 4).
    axis
        Unit joint axis in the joint frame, (3,); ``None`` when the axis is zero
        (an error for a moving joint, harmless for a fixed one).
    limits
        ``(lower, upper)`` in rad or m, or ``None`` when the file gives none.
    mimic
        Name of the joint this one mimics, or ``None``.
    effort, velocity
        ``<limit effort velocity>``: N·m or N, rad/s or m/s; ``None`` when absent or 0.
    """

    name: str
    type: str
    parent: str
    child: str
    origin: FloatArray
    axis: FloatArray | None
    limits: tuple[float, float] | None
    mimic: str | None
    effort: float | None = None
    velocity: float | None = None


@dataclass(frozen=True)
class UrdfRobot:
    """The kinematic tree of a URDF: link names, joints, and the file it came from.

    ``inertials`` maps a link with an ``<inertial>`` to its body in the link frame, or to the
    reason why no body has its numbers (a phrase: the file is still read, its kinematics used).
    """

    name: str
    links: tuple[str, ...]
    joints: tuple[UrdfJoint, ...]
    source: str
    inertials: Mapping[str, Inertial | str] = field(default_factory=dict)

    def parent_joint(self) -> dict[str, UrdfJoint]:
        """child link -> the joint that carries it."""
        return {j.child: j for j in self.joints}

    def children(self) -> dict[str, list[UrdfJoint]]:
        """link -> joints that have it as parent, in file order."""
        out: dict[str, list[UrdfJoint]] = {name: [] for name in self.links}
        for j in self.joints:
            out[j.parent].append(j)
        return out

    def roots(self) -> list[str]:
        """Links that are no joint's child."""
        carried = {j.child for j in self.joints}
        return [name for name in self.links if name not in carried]

    def leaves(self, start: str | None = None) -> list[str]:
        """Links without children (below ``start`` only, when given), in file order."""
        children = self.children()
        if start is None:
            return [name for name in self.links if not children[name]]
        out, stack, seen = [], [start], set()
        while stack:
            link = stack.pop()
            if link in seen:
                continue
            seen.add(link)
            kids = [j.child for j in children[link]]
            if not kids:
                out.append(link)
            stack.extend(reversed(kids))
        order = {name: k for k, name in enumerate(self.links)}
        return sorted(out, key=order.__getitem__)


def _read_bytes(path: str | os.PathLike) -> bytes:
    return read_input_file(path, "a URDF file", MAX_URDF_BYTES)


def _as_written(name: str, prefixes: Mapping[str, str]) -> tuple[str | None, str]:
    """``(namespace URI or None, the name as the file writes it: prefix:local)`` of an ElementTree name."""
    if not name.startswith("{"):
        return None, name
    uri, _, local = name[1:].partition("}")
    prefix = prefixes.get(uri, "")
    return uri, f"{prefix}:{local}" if prefix else local


def _in_xacro_namespace(uri: str | None, prefixes: Mapping[str, str]) -> bool:
    """A name is xacro when its URI is the one the file binds to the prefix ``xacro`` (what the xacro
    tool goes by) or a xacro URI (``http://www.ros.org/wiki/xacro`` and its variants) under any prefix."""
    return uri is not None and (prefixes.get(uri) == "xacro" or _XACRO_URI.search(uri) is not None)


def check_xacro_element(tag: str, attrs: dict[str, str], prefixes: Mapping[str, str]) -> None:
    """Refuse one element of unexpanded xacro (a ``check_element`` of :func:`~rmms_cli.formats.xml_reader.parse_untrusted_xml`).

    Xacro content is an element or an attribute in the xacro namespace
    (``<xacro:include>``, ``<xacro:macro>``, ``<xacro:property>``, a macro call,
    a ``xacro:`` attribute), or a ``${...}`` or ``$(...)`` expression in an
    attribute value. The declaration ``xmlns:xacro="..."`` alone is not: files
    expanded by xacro keep it on ``<robot>``. Comments and text are not looked at
    (expanded files often quote the xacro source in comments).

    Parameters
    ----------
    tag, attrs
        The element's tag and attributes as ElementTree gives them (``{uri}local`` names).
    prefixes
        Namespace URI -> the prefix the file declared for it.

    Raises
    ------
    RmmsInputError
        For xacro content, saying what was found and how to expand the file (the
        XML reader puts the line in front).
    """
    uri, written_tag = _as_written(tag, prefixes)
    found = None
    if _in_xacro_namespace(uri, prefixes):
        found = f"the xacro element <{written_tag}>"
    else:
        for key, value in attrs.items():
            uri, written_key = _as_written(key, prefixes)
            if _in_xacro_namespace(uri, prefixes):
                found = f"the xacro attribute {written_key} in <{written_tag}>"
            elif _XACRO_EXPR.search(value):
                found = f"the xacro expression {written_key}={quote(value, 60)} in <{written_tag}>"
            if found:
                break
    if found is not None:
        raise RmmsInputError(f"found {found}; this is a xacro file, not a URDF: expand it first, e.g. `{_XACRO_HINT}`")


def _floats(text: str | None, count: int, default: tuple[float, ...], source: str, where: str, attr: str) -> FloatArray:
    if text is None:
        return np.array(default, dtype=float)
    items = text.split()
    try:
        values = np.array([float(t) for t in items], dtype=float)
    except ValueError:
        raise RmmsInputError(f"{attr}={quote(text)}: expected {count} numbers", source=source, key_path=where) from None
    if values.shape != (count,):
        raise RmmsInputError(f"{attr}={quote(text)}: expected {count} numbers, got {len(items)}", source=source, key_path=where)
    if not np.all(np.isfinite(values)) or np.any(np.abs(values) > 1e9):
        raise RmmsInputError(f"{attr}={quote(text)}: expected finite numbers", source=source, key_path=where)
    return values


def _float_attr(elem: ET.Element, attr: str, source: str, where: str) -> float | None:
    text = elem.get(attr)
    if text is None:
        return None
    return float(_floats(text, 1, (0.0,), source, where, attr)[0])


def _origin(elem: ET.Element, source: str, where: str) -> FloatArray:
    o = elem.find("origin")
    if o is None:
        return np.eye(4)
    xyz = _floats(o.get("xyz"), 3, (0.0, 0.0, 0.0), source, where, "origin xyz")
    rpy = _floats(o.get("rpy"), 3, (0.0, 0.0, 0.0), source, where, "origin rpy")
    return se3.pose_from_xyz_rpy(xyz, rpy)


def _parse_joint(elem: ET.Element, source: str, links: set[str]) -> UrdfJoint:
    name = elem.get("name")
    if not name:
        raise RmmsInputError("a <joint> has no name attribute", source=source)
    where = f"joint {quote(name)}"
    jtype = elem.get("type")
    if jtype is None:
        raise RmmsInputError("missing type attribute", source=source, key_path=where)
    ends = {}
    for tag in ("parent", "child"):
        e = elem.find(tag)
        link = e.get("link") if e is not None else None
        if not link:
            raise RmmsInputError(f"missing <{tag} link=\"...\"/>", source=source, key_path=where)
        if link not in links:
            raise RmmsInputError(f"{tag} link {quote(link)} is not a <link> of the file{suggest(link, links)}", source=source, key_path=where)
        ends[tag] = link
    origin = _origin(elem, source, where)
    a = elem.find("axis")
    axis_raw = _floats(a.get("xyz") if a is not None else None, 3, (1.0, 0.0, 0.0), source, where, "axis xyz")
    norm = float(np.linalg.norm(axis_raw))
    axis = axis_raw / norm if norm > 1e-12 else None
    limits = None
    rates: dict[str, float | None] = {"effort": None, "velocity": None}
    lim = elem.find("limit")
    if lim is not None:
        lower = _float_attr(lim, "lower", source, where)
        upper = _float_attr(lim, "upper", source, where)
        if lower is not None or upper is not None:
            limits = (lower or 0.0, upper or 0.0)
        for attr, bound in (("effort", MAX_EFFORT), ("velocity", MAX_VELOCITY)):
            value = _float_attr(lim, attr, source, where)
            if value is not None and not 0.0 <= value <= bound:
                raise RmmsInputError(f"limit {attr}={value:g}: expected 0 (none) to {bound:g}", source=source, key_path=where)
            rates[attr] = value or None
    m = elem.find("mimic")
    mimic = (m.get("joint") or "?") if m is not None else None
    return UrdfJoint(name=name, type=jtype, parent=ends["parent"], child=ends["child"], origin=origin, axis=axis, limits=limits, mimic=mimic,
                     **rates)


def _parse_inertial(link: ET.Element, source: str) -> Inertial | str | None:
    """A link's ``<inertial>`` as a body in the link frame; a phrase saying why when no body has its numbers;
    ``None`` without one. Numbers that are not numbers are an error, as everywhere in the file."""
    elem = link.find("inertial")
    if elem is None:
        return None
    where = f"link {quote(link.get('name') or '')}"
    origin = _origin(elem, source, where)
    m = elem.find("mass")
    mass = _float_attr(m, "value", source, where) if m is not None else None
    i = elem.find("inertia")
    six = [(_float_attr(i, k, source, where) or 0.0) if i is not None else 0.0 for k in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")]
    if mass is None:
        return "its <inertial> has no <mass value=...>"
    try:
        return Inertial(mass, np.zeros(3), np.array(six)).transformed(origin)
    except RmmsInputError as exc:
        return f"its <inertial> is not a body: {exc.message}"


#: What an undeclared prefix is looked for outside of: comments, CDATA sections, processing instructions.
_NOT_MARKUP = re.compile(r"<!--.*?-->|<!\[CDATA\[.*?\]\]>|<\?.*?\?>", re.DOTALL)
#: A start or end tag with its attributes (quoted values may hold ``>``).
_TAG = re.compile(r"</?([^\s/>!?]+)((?:\s+[^\s=/>]+\s*=\s*(?:\"[^\"]*\"|'[^']*'))*)\s*/?>")
_ATTRIBUTE = re.compile(r"([^\s=/>]+)\s*=\s*(?:\"[^\"]*\"|'[^']*')")
_DECLARED = re.compile(r"\bxmlns:([^\s=/>]+)\s*=")


def _blanked(text: str) -> str:
    """``text`` with comments, CDATA and processing instructions blanked (newlines kept, so lines still count)."""
    return _NOT_MARKUP.sub(lambda m: re.sub(r"[^\n]", " ", m.group()), text)


def check_undeclared_prefix(text: str, source: str) -> None:
    """Refuse a document whose element or attribute name uses a namespace prefix it never declares.

    XML cannot read ``<xacro:property>`` without ``xmlns:xacro="..."``: a xacro file whose
    declaration was dropped. This names it as xacro (with the hint to expand it), and any other
    undeclared prefix by name, instead of the XML parser's "unbound prefix".

    Parameters
    ----------
    text
        The decoded document.
    source
        File name for the message.

    Raises
    ------
    RmmsInputError
        At the first name (in document order) whose prefix no ``xmlns:prefix`` declares,
        with its line. Returns when there is none (the caller keeps the parser's message).
    """
    text = _blanked(text)
    declared = {"xml", "xmlns", *_DECLARED.findall(text)}
    for tag in _TAG.finditer(text):
        names = [(tag.group(1), "element")] + [(a.group(1), "attribute") for a in _ATTRIBUTE.finditer(tag.group(2))]
        for name, kind in names:
            prefix, colon, _ = name.partition(":")
            if not colon or prefix in declared:
                continue
            line = text.count("\n", 0, tag.start()) + 1
            shown_tag = quote(tag.group(1), 60)[1:-1]
            where = f"<{shown_tag}>" if kind == "element" else f"the attribute {quote(name, 60)[1:-1]} of <{shown_tag}>"
            if prefix == "xacro":
                raise RmmsInputError(
                    f"line {line}: found {where} (xacro markup, and the file does not even declare xmlns:xacro); "
                    f"this is a xacro file, not a URDF: expand it first, e.g. `{_XACRO_HINT}`",
                    source=source,
                )
            shown = quote(prefix, 40)[1:-1]
            raise RmmsInputError(
                f"line {line}: {where} uses the namespace prefix '{shown}:', which the file never declares "
                f"(xmlns:{shown}=\"...\"); a URDF's own elements have no prefix",
                source=source,
            )


def parse_urdf(raw: bytes, source: str) -> UrdfRobot:
    """Parse URDF text into its kinematic tree, safely.

    Parameters
    ----------
    raw
        The file's bytes.
    source
        File name for error messages.

    Raises
    ------
    RmmsInputError
        For refused content (xacro, see :func:`check_xacro_element` and
        :func:`check_undeclared_prefix`; DTDs and
        entities, see :mod:`rmms_cli.formats.xml_reader`), malformed XML
        (with line and column), a root element other than ``<robot>``,
        duplicate names, joints naming unknown links, and links with two parents.
    """
    decoded: list[str] = []
    try:
        root = parse_untrusted_xml(raw, source, "URDF", check_text=decoded.append, check_element=check_xacro_element)
    except RmmsInputError as exc:
        if "unbound prefix" in exc.message and decoded:  # expat's words for a prefix without xmlns:prefix
            check_undeclared_prefix(decoded[0], source)
        raise
    if root.tag != "robot":
        raise RmmsInputError(f"the root element is <{quote(root.tag)[1:-1]}>, expected <robot>", source=source)
    links: list[str] = []
    link_set: set[str] = set()
    inertials: dict[str, Inertial | str] = {}
    for e in root.findall("link"):
        name = e.get("name")
        if not name:
            raise RmmsInputError("a <link> has no name attribute", source=source)
        if name in link_set:
            raise RmmsInputError(f"link {quote(name)} is defined twice", source=source)
        links.append(name)
        link_set.add(name)
        body = _parse_inertial(e, source)
        if body is not None:
            inertials[name] = body
    joints: list[UrdfJoint] = []
    names: set[str] = set()
    parent_of: dict[str, str] = {}
    for e in root.findall("joint"):
        j = _parse_joint(e, source, link_set)
        if j.name in names:
            raise RmmsInputError("joint name defined twice", source=source, key_path=f"joint {quote(j.name)}")
        if j.child in parent_of:
            raise RmmsInputError(
                f"link {quote(j.child)} is the child of two joints ({quote(parent_of[j.child])} and {quote(j.name)}): a URDF must be a tree",
                source=source,
                key_path=f"joint {quote(j.name)}",
            )
        names.add(j.name)
        parent_of[j.child] = j.name
        joints.append(j)
    if not links:
        raise RmmsInputError("the robot has no <link>", source=source)
    return UrdfRobot(name=root.get("name") or Path(source).stem, links=tuple(links), joints=tuple(joints), source=source, inertials=inertials)




def _listing(names: list[str], limit: int = 12) -> str:
    shown = ", ".join(shorten(printable(n), 60) for n in names[:limit])
    return shown + (f", ... ({len(names)} in all)" if len(names) > limit else "")


def serial_path(robot: UrdfRobot, base_link: str | None = None, tip_link: str | None = None) -> tuple[str, str, list[UrdfJoint]]:
    """The joints from ``base_link`` to ``tip_link``, base first.

    Defaults: the root link, and the only leaf below the base.

    Returns
    -------
    base, tip, joints

    Raises
    ------
    RmmsInputError
        For an unknown link, several roots or leaves when a default is needed
        (the message lists them), or base and tip not on one path.
    """
    src = robot.source
    for link, opt in ((base_link, "base"), (tip_link, "tip")):
        if link is not None and link not in robot.links:
            raise RmmsInputError(f"{opt} link {quote(link)} is not a link of the file{suggest(link, robot.links)}", source=src)
    if base_link is None:
        roots = robot.roots()
        if len(roots) != 1:
            what = "no root link (the joints form a loop)" if not roots else f"several root links: {_listing(roots)}"
            raise RmmsInputError(f"the URDF has {what}; choose the first link with --base", source=src)
        base_link = roots[0]
    if tip_link is None:
        leaves = robot.leaves(base_link)
        if len(leaves) != 1:
            raise RmmsInputError(
                f"the tree below {quote(base_link)} is not a single serial path: it has {len(leaves)} leaves "
                f"({_listing(leaves)}); choose the last link with --tip",
                source=src,
            )
        tip_link = leaves[0]
    if base_link == tip_link:
        raise RmmsInputError(f"base and tip are the same link {quote(base_link)}", source=src)
    parent = robot.parent_joint()
    path: list[UrdfJoint] = []
    link = tip_link
    seen = {link}
    while link != base_link:
        j = parent.get(link)
        if j is None or j.parent in seen:
            raise RmmsInputError(
                f"links {quote(base_link)} (base) and {quote(tip_link)} (tip) are not on one path: {quote(base_link)} is not an "
                f"ancestor of {quote(tip_link)}",
                source=src,
            )
        path.append(j)
        link = j.parent
        seen.add(link)
    path.reverse()
    return base_link, tip_link, path


def rotation_z_to(axis: ArrayLike) -> FloatArray:
    """A rotation (3, 3) taking z to the unit vector ``axis`` (3,).

    For the six signed coordinate axes the result is an exact signed
    permutation (``Rot(x, -90)`` for +y, ``Rot(y, 90)`` for +x, ...); otherwise it
    is the rotation about ``z × axis`` by the angle between them (Rodrigues).
    """
    a = np.asarray(axis, dtype=float)
    exact = {
        (0, 0, 1): se3.rot("z", 0.0),
        (0, 0, -1): se3.rot("x", math.pi),
        (1, 0, 0): se3.rot("y", math.pi / 2),
        (-1, 0, 0): se3.rot("y", -math.pi / 2),
        (0, 1, 0): se3.rot("x", -math.pi / 2),
        (0, -1, 0): se3.rot("x", math.pi / 2),
    }
    key = tuple(int(v) for v in np.round(a))
    if key in exact and np.max(np.abs(a - key)) < _EXACT_TOL:
        return exact[key][:3, :3].copy()
    z = np.array([0.0, 0.0, 1.0])
    k = np.cross(z, a)
    s = float(np.linalg.norm(k))
    c = float(a[2])
    if s < 1e-15:  # antiparallel (parallel handled above)
        return se3.rot("x", math.pi)[:3, :3].copy()
    k = k / s
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + s * K + (1.0 - c) * (K @ K)


def joint_to_module(j: UrdfJoint, source: str) -> Module:
    """One URDF joint on the path as a module (see the module docstring for the transforms).

    Raises
    ------
    RmmsInputError
        For floating, planar, mimic and unknown joint types, a zero axis, a
        prismatic joint without ``lower``/``upper`` limits, and limits with
        lower >= upper; the message names the joint.
    """
    where = f"joint {quote(j.name)}"
    if j.type in UNSUPPORTED_JOINT_TYPES:
        raise RmmsInputError(
            f"{j.type} joints have more than one degree of freedom and cannot be a module; "
            "choose --base/--tip so that the path avoids it",
            source=source,
            key_path=where,
        )
    if j.type not in SUPPORTED_JOINT_TYPES:
        raise RmmsInputError(f"unknown joint type {quote(j.type)}; expected one of {', '.join(SUPPORTED_JOINT_TYPES + UNSUPPORTED_JOINT_TYPES)}", source=source, key_path=where)
    if j.type == "fixed":
        return LinkModule(name=j.name, L=j.origin)
    if j.mimic is not None:
        raise RmmsInputError(
            f"mimic joints (this one mimics {quote(j.mimic)}) are not supported: every joint of an assembly is independent",
            source=source,
            key_path=where,
        )
    if j.axis is None:
        raise RmmsInputError("the joint axis is the zero vector; expected a direction such as <axis xyz=\"0 0 1\"/>", source=source, key_path=where)
    limits = j.limits
    if j.type == "continuous":
        limits = None
    elif j.type == "prismatic" and limits is None:
        raise RmmsInputError("a prismatic joint needs <limit lower=\"...\" upper=\"...\"/> (metres)", source=source, key_path=where)
    if limits is not None and not limits[0] < limits[1]:
        raise RmmsInputError(f"limit lower={limits[0]:g} must be below upper={limits[1]:g}", source=source, key_path=where)
    R = np.eye(4)
    R[:3, :3] = rotation_z_to(j.axis)
    return JointModule(
        name=j.name,
        joint="prismatic" if j.type == "prismatic" else "revolute",
        Jo=j.origin @ R,
        Ju=se3.inv(R),
        limits=limits,
        effort=j.effort,
        velocity=j.velocity,
    )


def urdf_to_assembly(robot: UrdfRobot, base_link: str | None = None, tip_link: str | None = None) -> Assembly:
    """The serial path ``base_link`` -> ``tip_link`` of a parsed URDF as an :class:`Assembly`.

    World is the base link's frame and the tool point is the tip link's frame
    (base and tool transforms are the identity).
    """
    base, tip, path = serial_path(robot, base_link, tip_link)
    n_moving = sum(j.type != "fixed" for j in path)
    check_arm_size(len(path), n_moving, robot.source, f"the chain {shorten(printable(base), 60)} -> {shorten(printable(tip), 60)}")
    modules = [joint_to_module(j, robot.source) for j in path]
    if not any(isinstance(m, JointModule) for m in modules):
        raise RmmsInputError(f"no moving joint between {quote(base)} and {quote(tip)}: an arm needs at least one joint", source=robot.source)
    metadata: dict = {"urdf": {"base_link": base, "tip_link": tip}}
    modules, missing = _with_bodies(robot, base, path, modules)
    if missing:
        metadata["missing_inertials"] = missing
    return Assembly(
        name=robot.name,
        stages=tuple(Stage(module=m) for m in modules),
        source=robot.source,
        metadata=metadata,
    )


def _carried(robot: UrdfRobot, link: str, skip: str | None) -> tuple[list[Inertial], list[str]]:
    """The bodies rigid with ``link`` when the joints off the path are at zero: its own and those of the links
    below it except through the path link ``skip``, each in ``link``'s frame; and the reasons of the bodies
    that have none (``link 'x': ...``)."""
    children = robot.children()
    bodies: list[Inertial] = []
    problems: list[str] = []
    stack: list[tuple[str, FloatArray]] = [(link, np.eye(4))]
    while stack:
        name, T = stack.pop()
        body = robot.inertials.get(name)
        if isinstance(body, str):
            problems.append(f"link {quote(name)}: {body}")
        elif body is not None:
            bodies.append(body.transformed(T))
        stack.extend((j.child, T @ j.origin) for j in children[name] if j.child != skip)
    return bodies, problems


def _with_bodies(robot: UrdfRobot, base: str, path: list[UrdfJoint], modules: list[Module]) -> tuple[list[Module], dict[int, str]]:
    """The modules with their rigid bodies (see the module docstring), and stage -> why a module has none."""
    if not robot.inertials:
        return modules, {}
    links = [base] + [j.child for j in path]  # links[k] is the parent of path joint k; links[-1] the tip
    carried = [_carried(robot, link, links[k + 1] if k + 1 < len(links) else None) for k, link in enumerate(links)]
    if not any(bodies or problems for bodies, problems in carried):
        return modules, {}
    tip_bodies, tip_problems = carried.pop()
    if isinstance(modules[-1], LinkModule):  # the tip is rigid with the parent link of the last (fixed) joint
        L = modules[-1].L
        carried[-1] = (carried[-1][0] + [b.transformed(L) for b in tip_bodies], carried[-1][1] + tip_problems)
    elif tip_problems or (tip_bodies and combine(tip_bodies).mass > 0.0):
        modules = [*modules, LinkModule(name=links[-1], L=np.eye(4))]
        carried.append((tip_bodies, tip_problems))
    out, missing = [], {}
    for k, (m, (bodies, problems)) in enumerate(zip(modules, carried)):
        if problems:
            missing[k] = "; ".join(problems)
            out.append(m)
            continue
        try:
            out.append(replace(m, inertial=combine(bodies)))
        except RmmsInputError as exc:  # heavier than any module may be
            missing[k] = exc.message
            out.append(m)
    return out, missing


def load_urdf_assembly(path: str | os.PathLike, base_link: str | None = None, tip_link: str | None = None) -> Assembly:
    """Read a URDF file and import the serial chain from ``base_link`` to ``tip_link``.

    Parameters
    ----------
    path
        The ``.urdf`` file (plain URDF; xacro must be expanded first).
    base_link, tip_link
        First and last link of the chain; default the root link and the only leaf.

    Returns
    -------
    Assembly
        One module per joint on the path (revolute/continuous -> revolute joint
        module, prismatic -> prismatic joint module, fixed -> link module), SI.

    Raises
    ------
    RmmsInputError
        Naming the file and the joint or link at fault.
    """
    source = str(path)
    robot = parse_urdf(_read_bytes(path), source)
    return urdf_to_assembly(robot, base_link, tip_link)


# --------------------------------------------------------------------------------------------
# Writing numbers and transforms


def fmt_float(x: float) -> str:
    """Shortest decimal text of a finite x that reads back within 2 ulp of it.

    ``360.0`` -> ``"360"``, ``0.1 + 0.2`` -> ``"0.3"``, ``1e-05`` -> ``"1.0e-05"``
    (PyYAML reads an exponent only after a decimal point).
    """
    x = float(x) + 0.0
    if not math.isfinite(x):
        raise ValueError(f"cannot write a non-finite number {x!r}")
    if x == 0.0:
        return "0"
    tol = 2.0 * math.ulp(x)
    v = x
    for k in range(1, 18):
        v = float(f"{x:.{k}g}")
        if abs(v - x) <= tol:
            break
    s = repr(v)
    if s.endswith(".0"):
        s = s[:-2]
    if "e" in s:
        mant, exp = s.split("e")
        if "." not in mant:
            mant += ".0"
        s = f"{mant}e{exp}"
    return s


def _build_quarter_turns() -> dict[tuple[int, ...], tuple[tuple[str, int], ...]]:
    """Every one of the 24 axis-aligned rotations -> a shortest product of quarter/half turns."""
    prims = [(ax, ang) for ax in "xyz" for ang in (90, -90, 180)]
    table: dict[tuple[int, ...], tuple[tuple[str, int], ...]] = {tuple(np.eye(3, dtype=int).ravel()): ()}
    frontier: list[tuple[tuple[tuple[str, int], ...], FloatArray]] = [((), np.eye(3))]
    while len(table) < 24:
        nxt = []
        for seq, R in frontier:
            for ax, ang in prims:
                R2 = R @ se3.rot(ax, math.radians(ang))[:3, :3]
                key = tuple(np.rint(R2).astype(int).ravel())
                if key not in table:
                    table[key] = seq + ((ax, ang),)
                    nxt.append((table[key], R2))
        frontier = nxt
    return table


_QUARTER_TURNS = _build_quarter_turns()


def _single_axis(R: FloatArray) -> tuple[str, float] | None:
    """``(axis, angle_rad)`` when R is (numerically exactly) a rotation about x, y or z."""
    for k, ax in enumerate("xyz"):
        others = [i for i in range(3) if i != k]
        off = [R[k, i] for i in others] + [R[i, k] for i in others]
        if abs(R[k, k] - 1.0) < _EXACT_TOL and max(abs(v) for v in off) < _EXACT_TOL:
            i, j = others if ax != "y" else (2, 0)
            return ax, math.atan2(R[j, i], R[i, i])
    return None


def transform_to_spec(T: ArrayLike) -> str | dict[str, list[str]]:
    """A (4, 4) rigid transform (SI) in the assembly notation, metres and degrees.

    Returns a ``"Trans(x, y, z) Rot(a, deg) ..."`` string when the rotation is
    axis-aligned (a product of quarter turns) or about one coordinate axis, and
    otherwise ``{"xyz": [...], "rpy": [...]}`` with the numbers as text
    (degrees for rpy). Reading it back reproduces T to about 1e-15.
    """
    T = np.asarray(T, dtype=float)
    R = T[:3, :3]
    p = np.where(np.abs(T[:3, 3]) < 1e-15, 0.0, T[:3, 3])
    parts = []
    if np.any(p != 0.0):
        parts.append(f"Trans({', '.join(fmt_float(v) for v in p)})")
    rounded = np.rint(R)
    if np.max(np.abs(R - rounded)) < _EXACT_TOL:
        key = tuple(rounded.astype(int).ravel())
        if key in _QUARTER_TURNS:
            parts.extend(f"Rot({ax}, {ang})" for ax, ang in _QUARTER_TURNS[key])
            return " ".join(parts) or "I"
    single = _single_axis(R)
    if single is not None:
        parts.append(f"Rot({single[0]}, {fmt_float(math.degrees(single[1]))})")
        return " ".join(parts)
    rpy = np.degrees(se3.matrix_to_rpy(R))
    return {"xyz": [fmt_float(v) for v in p], "rpy": [fmt_float(v) for v in rpy]}


def _yaml_transform(T: ArrayLike) -> str:
    spec = transform_to_spec(T)
    if isinstance(spec, str):
        return f'"{spec}"'
    return f"{{xyz: [{', '.join(spec['xyz'])}], rpy: [{', '.join(spec['rpy'])}]}}"


_PLAIN = re.compile(r"[A-Za-z_][A-Za-z0-9_.\-]*\Z")
_YAML_WORDS = {"y", "n", "yes", "no", "true", "false", "on", "off", "null"}


def _yaml_str(s: str) -> str:
    """A YAML scalar for a name: bare when it is a plain identifier, else double-quoted (JSON syntax is valid YAML)."""
    import json

    if _PLAIN.match(s) and s.lower() not in _YAML_WORDS:
        return s
    return json.dumps(s)


def _module_key(m: Module) -> tuple:
    """A hashable key equal for two modules exactly when they have the same name, kind, joint, limits and transforms.

    The name is part of the key: two catalog modules of equal geometry (HEBI's X8-9 and X8-16) stay two
    modules, so that the joints keep their names.
    """
    def exact(T: FloatArray) -> bytes:
        return (np.asarray(T, dtype=float) + 0.0).tobytes()  # + 0.0: -0.0 and 0.0 are the same number

    if isinstance(m, LinkModule):
        return (m.name, "link", exact(m.L))
    return (m.name, "joint", m.joint, m.limits, exact(m.Jo), exact(m.Ju))


def _module_names(stages: Iterable[Stage]) -> list[tuple[str, Module, bool]]:
    """(unique name, module, first use) per stage: equal modules share a name, different ones get a suffix."""
    out = []
    names = _Names()
    by_key: dict[tuple, str] = {}
    for stage in stages:
        m = stage.module
        key = _module_key(m)
        if key in by_key:
            out.append((by_key[key], m, False))
        else:
            by_key[key] = names.take(m.name)
            out.append((by_key[key], m, True))
    return out


def assembly_to_yaml(assembly: Assembly) -> str:
    """A self-contained assembly YAML (inline ``modules:``, metres and degrees).

    Transforms are written with :func:`transform_to_spec`; numbers are written
    to the shortest text that reads back within 2 ulp, so loading the result
    with :func:`rmms_cli.formats.load.load_assembly` reproduces the modular FK to
    about 1e-15. A revolute joint without limits (a URDF ``continuous`` joint)
    is written with limits [-180, 180] deg.
    """
    import yaml

    lines = [f"# {printable(assembly.name)}: a self-contained RMMS assembly written by rmms"]
    if assembly.source:
        lines[0] += f" from {printable(Path(assembly.source).name)}"
    urdf = assembly.metadata.get("urdf")
    if urdf:
        base, tip = printable(urdf["base_link"]), printable(urdf["tip_link"])
        lines.append(f"# URDF chain: {base} -> {tip}; world = {base} frame, tool = {tip} frame.")
    lines += [f"name: {_yaml_str(assembly.name)}", "units: {length: m, angle: deg}", "modules:"]
    named = _module_names(assembly.stages)
    for name, m, first in named:
        if not first:
            continue
        if isinstance(m, LinkModule):
            lines.append(f"  {_yaml_str(name)}: {{kind: link, L: {_yaml_transform(m.L)}}}")
            continue
        if m.limits is None:
            limits, note = "[-180, 180]", "  # no limit in the source (continuous)"
        else:
            conv = (lambda v: v) if m.joint == "prismatic" else math.degrees
            limits, note = f"[{fmt_float(conv(m.limits[0]))}, {fmt_float(conv(m.limits[1]))}]", ""
        lines += [
            f"  {_yaml_str(name)}:",
            "    kind: joint",
            f"    joint: {m.joint}",
            f"    Jo: {_yaml_transform(m.Jo)}",
            f"    Ju: {_yaml_transform(m.Ju)}",
            f"    limits: {limits}{note}",
        ]
    lines.append("sequence:")
    for (name, _, _), stage in zip(named, assembly.stages):
        sigma = math.degrees(stage.sigma)
        extra = f", sigma: {fmt_float(sigma)}" if sigma != 0.0 else ""
        lines.append(f"  - {{module: {_yaml_str(name)}{extra}}}")
    lines.append(f"base: {_yaml_transform(assembly.base)}")
    lines.append(f"tool: {_yaml_transform(assembly.tool)}")
    if assembly.metadata.get("experiment") is not None:
        lines.append(yaml.safe_dump({"experiment": assembly.metadata["experiment"]}, default_flow_style=False, sort_keys=False).rstrip())
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------------------------
# URDF export


def _xyz_rpy(T: FloatArray) -> dict[str, str]:
    p = np.where(np.abs(T[:3, 3]) < 1e-15, 0.0, T[:3, 3])
    rpy = se3.matrix_to_rpy(T[:3, :3])
    rpy = np.where(np.abs(rpy) < 1e-15, 0.0, rpy)
    return {"xyz": " ".join(fmt_float(v) for v in p), "rpy": " ".join(fmt_float(v) for v in rpy)}


def _cylinder_between(a: FloatArray, b: FloatArray, radius: float) -> tuple[FloatArray, float, float] | None:
    """Pose (4, 4), length and radius of a URDF cylinder (local z, centred) from point a to point b."""
    v = b - a
    length = float(np.linalg.norm(v))
    if length < 1e-9:
        return None
    T = np.eye(4)
    T[:3, :3] = rotation_z_to(v / length)
    T[:3, 3] = 0.5 * (a + b)
    return T, length, radius


def _xml_text(name: str) -> str:
    """A name as XML text: characters XML cannot hold (control characters) written as escapes, like in messages."""
    return printable(name)


class _Names:
    """Unique names: a clash gets the next free numeric suffix (``name_2``, ``name_3``, ...)."""

    def __init__(self, reserved: Iterable[str] = ()):
        self.used = set(reserved)
        self._next: dict[str, int] = {}

    def take(self, name: str) -> str:
        out, k = name, self._next.get(name, 2)
        while out in self.used:
            out = f"{name}_{k}"
            k += 1
        self._next[name] = k
        self.used.add(out)
        return out


def _inertial_element(body: Inertial) -> ET.Element:
    """``<inertial>`` of a body in a link's frame: the CoM as the origin (axes of the link), the inertia about it."""
    elem = ET.Element("inertial")
    ET.SubElement(elem, "origin", xyz=" ".join(fmt_float(v) for v in body.com), rpy="0 0 0")
    ET.SubElement(elem, "mass", value=fmt_float(body.mass))
    I = body.inertia
    ET.SubElement(elem, "inertia", {f"i{'xyz'[a]}{'xyz'[b]}": fmt_float(I[a, b]) for a, b in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))})
    return elem


def assembly_to_urdf(assembly: Assembly) -> str:
    """A URDF of the assembly (SI), readable by any URDF parser.

    Layout: link ``world`` (the assembly's world frame) -> fixed joint
    ``base_joint`` (origin = base) -> ``base_link`` -> one link per module ->
    fixed joint ``tool_joint`` (origin = tool) -> ``tool0``. A link module is a
    fixed joint to a link whose frame is its lower connector (twist sigma folded
    into the origin); a joint module is a revolute/prismatic joint (``continuous``
    when it has no limits) with axis z, whose child link frame is the joint
    origin. Visuals are cylinders sized from the module geometry (the housing of
    a joint, along its axis, sits on the parent link).

    Physics: when every module after the first joint has a mass
    (:func:`rmms_cli.dynamics.links.module_inertials`), every link carrying a
    module gets an ``<inertial>`` (mass, CoM as its origin, inertia about the
    CoM in the link's axes): a link module's body on its own link, a joint
    module's housing on the link before its joint, combined. Each joint's
    ``<limit>`` has the module's ``effort`` and ``velocity``; a module without
    them gets the placeholders 100 and 1 (URDF requires both), which a reader
    takes for limits. A ``continuous`` joint gets a ``<limit>`` only when its
    module has an effort or a velocity.
    """
    chain = assembly.chain()
    scale = chain.length_scale()
    radius = float(np.clip(0.025 * scale, 0.004, 0.05))
    names = _Names(["world", "base_link", "tool0", "base_joint", "tool_joint"])
    stage_names = [_xml_text(s.module.name) for s in assembly.stages]
    numbers = module_numbers(assembly)  # a module of several joints is one module
    unique = len(set(stage_names)) == len(stage_names)

    robot = ET.Element("robot", name=_xml_text(assembly.name))
    robot.append(ET.Comment(f" {re.sub(r'-(?=-)', '- ', _xml_text(assembly.name))}: written by rmms (Kelmar & Khosla modular kinematics); lengths in m, angles in rad "))
    for mat, rgba in (("rmms_link", "0.62 0.64 0.68 1"), ("rmms_joint", "0.16 0.42 0.72 1"), ("rmms_base", "0.25 0.25 0.25 1")):
        ET.SubElement(ET.SubElement(robot, "material", name=mat), "color", rgba=rgba)

    link_elems: dict[str, ET.Element] = {}
    stage_bodies = module_inertials(assembly)
    bodies = [b for b in stage_bodies if b is not None]
    physics = len(bodies) == len(stage_bodies)
    carried: dict[str, list[Inertial]] = {}  # URDF link -> the module bodies it carries, in its frame

    def carry(link: str, k: int, link_T_input: FloatArray) -> None:
        if physics:
            carried.setdefault(link, []).append(bodies[k].transformed(link_T_input))

    def add_link(name: str) -> None:
        link_elems[name] = ET.SubElement(robot, "link", name=name)

    def add_visual(link: str, pose: FloatArray, geometry: tuple[str, dict[str, str]], material: str) -> None:
        v = ET.SubElement(link_elems[link], "visual")
        ET.SubElement(v, "origin", _xyz_rpy(pose))
        g = ET.SubElement(v, "geometry")
        ET.SubElement(g, geometry[0], geometry[1])
        ET.SubElement(v, "material", name=material)

    def add_segment(link: str, a: FloatArray, b: FloatArray, r: float, material: str) -> None:
        cyl = _cylinder_between(a, b, r)
        if cyl is not None:
            add_visual(link, cyl[0], ("cylinder", {"radius": fmt_float(cyl[2]), "length": fmt_float(cyl[1])}), material)

    def add_joint(name: str, jtype: str, parent: str, child: str, origin: FloatArray) -> ET.Element:
        j = ET.SubElement(robot, "joint", name=name, type=jtype)
        ET.SubElement(j, "origin", _xyz_rpy(origin))
        ET.SubElement(j, "parent", link=parent)
        ET.SubElement(j, "child", link=child)
        return j

    add_link("world")
    add_link("base_link")
    add_joint("base_joint", "fixed", "world", "base_link", assembly.base)
    add_visual("base_link", se3.trans(0, 0, -radius / 2), ("box", {"size": " ".join(fmt_float(v) for v in (6 * radius, 6 * radius, radius))}), "rmms_base")

    parent = "base_link"
    P = np.eye(4)  # parent link frame -> current lower connector (before the twist)
    zero = np.zeros(3)
    for k, stage in enumerate(assembly.stages):
        m = stage.module
        base_name = stage_names[k] if unique else f"m{numbers[k]}_{stage_names[k]}"
        jname = names.take(base_name)
        lname = names.take(f"{base_name}_link")
        connector = P @ se3.rot("z", stage.sigma)
        if isinstance(m, LinkModule):
            add_link(lname)
            add_joint(jname, "fixed", parent, lname, connector)
            add_segment(lname, zero, m.L[:3, 3], radius, "rmms_link")
            carry(lname, k, np.eye(4))
            P = m.L
        else:
            origin = connector @ m.Jo
            # the housing: lower connector -> joint origin on the parent, a drum along the axis
            add_segment(parent, connector[:3, 3], origin[:3, 3], radius, "rmms_joint")
            carry(parent, k, connector)
            add_link(lname)
            continuous = m.joint == "revolute" and m.limits is None
            j = add_joint(jname, "continuous" if continuous else m.joint, parent, lname, origin)
            ET.SubElement(j, "axis", xyz="0 0 1")
            rates = {"effort": "100" if m.effort is None else fmt_float(m.effort),
                     "velocity": "1" if m.velocity is None else fmt_float(m.velocity)}
            if not continuous:
                if m.limits is None:  # a prismatic joint read from HRDF, which gives no travel; URDF needs limits
                    j.append(ET.Comment(" the source gives no travel for this prismatic joint: -1 to 1 m written; set its limits "))
                    lo, hi = -1.0, 1.0
                else:
                    lo, hi = m.limits
                ET.SubElement(j, "limit", {"lower": fmt_float(lo), "upper": fmt_float(hi), **rates})
            elif m.effort is not None or m.velocity is not None:
                ET.SubElement(j, "limit", rates)
            add_segment(lname, np.array([0.0, 0.0, -1.4 * radius]), np.array([0.0, 0.0, 1.4 * radius]), 1.3 * radius, "rmms_joint")
            add_segment(lname, zero, m.Ju[:3, 3], radius, "rmms_joint")
            P = m.Ju
        parent = lname
    add_link("tool0")
    add_joint("tool_joint", "fixed", parent, "tool0", P @ assembly.tool)
    add_segment(parent, P[:3, 3], (P @ assembly.tool)[:3, 3], 0.5 * radius, "rmms_base")
    for link, bodies in carried.items():
        link_elems[link].insert(0, _inertial_element(combine(bodies)))

    # links first, then joints, as URDF files usually read
    for child in list(robot):
        if child.tag == "joint":
            robot.remove(child)
            robot.append(child)
    ET.indent(robot, space="  ")
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"


__all__ = [
    "UrdfJoint",
    "UrdfRobot",
    "parse_urdf",
    "serial_path",
    "rotation_z_to",
    "joint_to_module",
    "urdf_to_assembly",
    "load_urdf_assembly",
    "fmt_float",
    "transform_to_spec",
    "assembly_to_yaml",
    "assembly_to_urdf",
    "check_undeclared_prefix",
    "check_xacro_element",
]
