"""HEBI Robot Description Format (HRDF 1.0.0-1.6.0): read kits as assemblies, write assemblies as kits.

Read
    A ``<robot>`` holds a chain of elements: ``<actuator>``, ``<bracket>``,
    ``<link>``, ``<end-effector>``, ``<rigid-body>``, ``<joint>`` and
    ``<include>``. Each built-in element becomes the module of the same name in
    ``modules_db/hebi.yaml`` (links: ``X5_link`` & co. with their ``extension``
    and ``twist`` as params), so the geometry is written once, in the catalog.
    A ``<rigid-body>`` becomes a link module ``L = T(output_trans) · R(output_rot)``
    that keeps its mass, a ``<joint axis="rx|ry|rz|tx|ty|tz">`` a joint module
    along that axis, and the ``<end-effector>`` frame the assembly's tool point
    (the typed grippers X5Parallel and R8Parallel are modules, ``Tz(0.095)``).
    The ``rot``/``trans`` of the ``<robot>`` is the base. HRDF has no joint
    limits: actuators and rotational joints are unlimited, translational joints
    get none in memory (``[-1, 1]`` m when written as YAML, which needs limits).
    Without an ``<end-effector>`` the tool point is the output of the last
    element (the implicit end-effector frame of HRDF ≤ 1.1.0).

Refused (one line naming the file and the element)
    trees (more than one ``<output>`` carrying elements), unknown elements,
    types and attributes, features newer than the file's version, adjacent
    elements whose interfaces do not mate (HEBI's rule, as ``hebi.yaml`` declares it:
    see :func:`element_interfaces`), ``gear_ratio`` other
    than 1, document types and entities, include cycles, includes that are
    absolute or leave the folder of the top file, and files or chains over the
    limits (:data:`MAX_HRDF_BYTES` per file, :data:`MAX_INCLUDE_FILES` files,
    :data:`~rmms_cli.formats.yaml_schema.MAX_MODULES` elements,
    :data:`~rmms_cli.formats.yaml_schema.MAX_JOINTS` joints).

Write
    :func:`assembly_to_hrdf` writes HRDF 1.6.0: modules of ``hebi.yaml`` as
    their elements, other link modules as rigid bodies, other joint modules as
    a ``<joint>`` between rigid bodies, twists sigma as rigid bodies
    ``Rz(sigma)``, the tool as a ``Custom`` end effector. Numbers are written
    in decimal (no ``pi``), to the shortest text that reads back within 2 ulp.

All lengths are metres and angles radians here. The formula syntax is in
:mod:`rmms_cli.formats.formula`.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rmms_cli.dynamics.inertial import Inertial
from rmms_cli.errors import RmmsInputError, suggest
from rmms_cli.formats.formula import evaluate_formula, parse_rotation, parse_translation
from rmms_cli.formats.hrdf_physics import (
    decimal_text,
    element_inertial,
    module_body,
    override_attributes,
    rigid_body_attributes,
)
from rmms_cli.formats.xml_reader import parse_untrusted_xml
from rmms_cli.formats.yaml_reader import MAX_FILE_BYTES
from rmms_cli.formats.yaml_schema import MAX_JOINTS, MAX_MODULES, Catalog, read_catalog
from rmms_cli.modular.assembly import (
    MAX_MASS,
    Assembly,
    CatalogEntry,
    JointModule,
    LinkModule,
    Module,
    ParametricModule,
    Stage,
)
from rmms_cli.modular.interfaces import UNTYPED, Interfaces, MatingRules, Mismatch, interfaces_of, pair_mismatch
from rmms_cli.modular.multijoint import module_numbers
from rmms_cli.spatial import se3
from rmms_cli.typing import FloatArray

#: The HRDF versions read (HEBI's format, https://github.com/HebiRobotics/hebi-hrdf FORMAT.md).
HRDF_VERSIONS = ("1.0.0", "1.1.0", "1.2.0", "1.3.0", "1.4.0", "1.5.0", "1.6.0")
#: The version written.
WRITE_VERSION = "1.6.0"
#: Largest HRDF file read, in bytes (the YAML limit).
MAX_HRDF_BYTES = MAX_FILE_BYTES
#: Most files read for one kit (the top file and its includes, each use counted).
MAX_INCLUDE_FILES = 64
#: Deepest chain of includes.
MAX_INCLUDE_DEPTH = 16
#: Deepest nesting of ``<output>`` elements.
MAX_OUTPUT_DEPTH = 64

#: The shipped HEBI catalog (package data; a link to modules_db/hebi.yaml in a checkout).
HEBI_CATALOG = Path(__file__).resolve().parent.parent / "catalogs" / "hebi.yaml"

# ---------------------------------------------------------------------------------------------
# What HRDF 1.6.0 names, with the version that introduced it

ACTUATOR_TYPES: dict[str, str] = {
    **{f"X5-{g}": "1.0.0" for g in (1, 4, 9)},
    **{f"X8-{g}": "1.0.0" for g in (3, 9, 16)},
    **{f"R8-{g}": "1.2.0" for g in (3, 9, 16)},
    **{f"T5-{g}": "1.4.0" for g in (1, 4, 9)},
    **{f"T8-{g}": "1.4.0" for g in (3, 9, 16)},
    **{f"R25-{g}": "1.6.0" for g in (8, 20, 40)},
    **{f"T25-{g}": "1.6.0" for g in (8, 20, 40)},
}
_BRACKET_KINDS = ("LightLeft", "LightRight", "HeavyLeftInside", "HeavyLeftOutside", "HeavyRightInside", "HeavyRightOutside")
BRACKET_TYPES: dict[str, str] = {
    f"{fam}{kind}": since for fam, since in (("X5", "1.0.0"), ("R8", "1.2.0"), ("R25", "1.6.0")) for kind in _BRACKET_KINDS
}
LINK_TYPES: dict[str, str] = {"X5": "1.0.0", "R8": "1.2.0", "R25": "1.6.0", "R25-R8": "1.6.0"}
LINK_ENDS = ("RightAngle", "Inline")
END_EFFECTOR_TYPES: dict[str, str] = {"Custom": "1.2.0", "X5Parallel": "1.2.0", "R8Parallel": "1.2.0"}
JOINT_AXES = ("rx", "ry", "rz", "tx", "ty", "tz")

#: Element tags -> the version that introduced them.
ELEMENT_TAGS = {"actuator": "1.0.0", "bracket": "1.0.0", "link": "1.0.0", "rigid-body": "1.0.0", "joint": "1.0.0",
                "end-effector": "1.2.0", "include": "1.3.0"}

_INERTIA = ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")
_DYNAMICS = {"mass": "1.1.0", "mass_offset": "1.1.0", "com_rot": "1.1.0", "com_trans": "1.1.0",
             "com_trans_offset": "1.1.0", **{k: "1.1.0" for k in _INERTIA}, "tag": "1.4.0"}
#: Allowed attributes of each element -> the version that introduced them.
ATTRIBUTES: dict[str, dict[str, str]] = {
    "robot": {"version": "1.0.0", "rot": "1.0.0", "trans": "1.0.0", "description": "1.2.0"},
    "actuator": {"type": "1.0.0", **_DYNAMICS},
    "bracket": {"type": "1.0.0", **_DYNAMICS},
    "link": {"type": "1.0.0", "extension": "1.0.0", "twist": "1.0.0", "input": "1.2.0", "output": "1.2.0", **_DYNAMICS},
    "end-effector": {"type": "1.2.0", "output_rot": "1.2.0", "output_trans": "1.2.0", **_DYNAMICS},
    "rigid-body": {"mass": "1.0.0", "com_rot": "1.1.0", "com_trans": "1.0.0", "output_rot": "1.1.0", "output_trans": "1.0.0",
                   **{k: "1.1.0" for k in _INERTIA}, "mesh_path": "1.3.0", "mesh_rot": "1.3.0", "mesh_trans": "1.3.0", "tag": "1.4.0"},
    "joint": {"axis": "1.0.0", "gear_ratio": "1.5.0", "tag": "1.4.0"},
    "include": {"path": "1.3.0"},
    "output": {"rot": "1.3.0", "trans": "1.3.0"},
}


def _vkey(version: str) -> tuple[int, ...]:
    return tuple(int(p) for p in version.split("."))


def link_module_name(link_type: str, input_end: str = "RightAngle", output_end: str = "RightAngle") -> str:
    """The ``hebi.yaml`` module of a link element: ``X5_link``, ``X5_link_to_inline``, ``X5_link_from_inline``, ``X5_link_inline``."""
    suffix = {("RightAngle", "RightAngle"): "link", ("RightAngle", "Inline"): "link_to_inline",
              ("Inline", "RightAngle"): "link_from_inline", ("Inline", "Inline"): "link_inline"}[(input_end, output_end)]
    return f"{link_type}_{suffix}"


def _link_of_module(name: str) -> tuple[str, str, str] | None:
    """(type, input, output) of a ``hebi.yaml`` link module name, or None."""
    for lt in sorted(LINK_TYPES, key=len, reverse=True):
        for i in LINK_ENDS:
            for o in LINK_ENDS:
                if link_module_name(lt, i, o) == name:
                    return lt, i, o
    return None


@functools.lru_cache(maxsize=4)
def _catalog(path: str) -> Catalog:
    return read_catalog(path)


def hebi_catalog() -> dict[str, CatalogEntry]:
    """The modules of ``modules_db/hebi.yaml`` (read once per process)."""
    return _catalog(str(HEBI_CATALOG)).modules


def hebi_rules() -> MatingRules:
    """HEBI's mating rule, the ``mates`` of ``modules_db/hebi.yaml`` (read once per process)."""
    return _catalog(str(HEBI_CATALOG)).rules


@dataclass(frozen=True)
class _Face:
    """An element of a kit as :func:`rmms_cli.modular.interfaces.pair_mismatch` sees it: a name for messages, its interfaces."""

    name: str
    interfaces: Interfaces


def element_interfaces(tag: str, kind: str, input_end: str = "RightAngle", output_end: str = "RightAngle",
                       catalog: dict[str, CatalogEntry] | None = None) -> Interfaces:
    """The interfaces of an HRDF element: those ``hebi.yaml`` declares for its module (the one source of HEBI's table).

    An actuator, bracket or end effector is the module of its type, a link the module of its
    type and ends (:func:`link_module_name`); a ``<rigid-body>`` and a ``<joint>`` are untyped
    (they mate with anything), and the ``Custom`` end effector has no output, as the catalog says.
    """
    catalog = hebi_catalog() if catalog is None else catalog
    name = link_module_name(kind, input_end, output_end) if tag == "link" else kind
    if tag not in ("actuator", "bracket", "link", "end-effector") or name not in catalog:
        return UNTYPED
    return interfaces_of(catalog[name])


def _mismatch_text(bad: Mismatch) -> str:
    """Why two elements do not mate, with both types (the elements are named by the caller)."""
    lo, up = bad.lower_interfaces, bad.upper_interfaces
    if lo.end:
        return "an end effector has no output: nothing can be mounted after it"
    return f"input {up.input} does not mate with output {lo.output}"


# ---------------------------------------------------------------------------------------------
# Reading


@dataclass(frozen=True)
class HrdfElement:
    """One element of the chain, its attributes checked.

    Attributes
    ----------
    tag, kind
        Element name and canonical ``type`` (``""`` for rigid-body, the axis for joint).
    where
        ``<tag type='...'> (element n)`` for messages; ``source`` the file it is in.
    values
        Parsed attributes, SI: ``extension``, ``twist``, ``input``, ``output``
        (links), ``output`` (4, 4) (rigid bodies, end effectors with output
        attributes), ``mass`` (kg, rigid bodies), ``tag``.
    """

    tag: str
    kind: str
    where: str
    source: str
    values: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class HrdfRobot:
    """A parsed serial HRDF kit: version, base (4, 4), the elements base first, warnings (case of enums)."""

    name: str
    version: str
    base: FloatArray
    elements: tuple[HrdfElement, ...]
    source: str
    description: str | None = None
    warnings: tuple[str, ...] = ()


def _read_bytes(path: Path, source: str) -> bytes:
    """The bytes of one HRDF file (:func:`rmms_cli.limits.read_input_file`), errors naming it as ``source``."""
    from rmms_cli.limits import read_input_file

    try:
        return read_input_file(path, "an HRDF file", MAX_HRDF_BYTES)
    except RmmsInputError as exc:
        raise RmmsInputError(exc.message, source=source) from None


def _describe_element(e: ET.Element, n: int) -> str:
    kind = e.get("type") or e.get("axis") or e.get("path")
    shown = f" {'type' if e.get('type') else ('axis' if e.get('axis') else 'path')}={kind!r}" if kind else ""
    if len(shown) > 50:
        shown = shown[:47] + "...'"
    return f"<{e.tag}{shown}> (element {n})"


class _Reader:
    """Walks the elements of a kit and its includes; keeps the file stack, counts and warnings."""

    def __init__(self, top: Path, source: str):
        self.root_dir = top.resolve().parent
        self.top_source = source
        self.files_read = 0
        self.count = 0
        self.joints = 0
        self.warnings: list[str] = []
        self.version = "1.0.0"
        self.depth = 0

    def error(self, source: str, where: str | None, message: str) -> RmmsInputError:
        return RmmsInputError(message, source=source, key_path=where)

    def load_root(self, path: Path, source: str) -> ET.Element:
        self.files_read += 1
        if self.files_read > MAX_INCLUDE_FILES:
            raise RmmsInputError(f"the kit reads more than {MAX_INCLUDE_FILES} files through <include>", source=self.top_source)
        root = parse_untrusted_xml(_read_bytes(path, source), source, "HRDF file")
        if root.tag != "robot":
            raise RmmsInputError(f"the root element is <{root.tag}>, expected <robot>", source=source)
        return root

    def since(self, what: str, version: str, source: str, where: str | None) -> None:
        if _vkey(self.version) < _vkey(version):
            raise self.error(source, where, f"{what} needs HRDF version {version} or later; the file says version=\"{self.version}\"")

    def enum(self, value: str, allowed: dict[str, str] | tuple[str, ...], what: str, source: str, where: str) -> str:
        if value in allowed:
            return value
        for name in allowed:
            if name.lower() == value.lower():
                self.warnings.append(f"{source}: {where}: {what} {value!r} written as {name!r} (HRDF enums are case-insensitive)")
                return name
        hint = suggest(value, allowed)
        if what == "actuator type" and value[:1].upper() == "H":
            hint = "; H-series modules are not supported by HRDF for serial arms"
        listing = ", ".join(allowed)
        raise self.error(source, where, f"unknown {what} {value!r}{hint}; HRDF {HRDF_VERSIONS[-1]} knows: {listing}")

    def attributes(self, e: ET.Element, tag: str, source: str, where: str) -> dict[str, str]:
        allowed = ATTRIBUTES[tag]
        for key in e.attrib:
            if key not in allowed:
                raise self.error(source, where, f"unknown attribute {key!r}{suggest(key, allowed)}; <{tag}> takes: {', '.join(allowed)}")
            self.since(f"the attribute {key!r} of <{tag}>", allowed[key], source, where)
        return dict(e.attrib)

    def number(self, attrs: dict[str, str], key: str, source: str, where: str, default: float | None = None) -> float:
        if key not in attrs:
            if default is None:
                raise self.error(source, where, f"missing required attribute {key!r}")
            return default
        try:
            return evaluate_formula(attrs[key], what=key)
        except RmmsInputError as exc:
            raise exc.with_context(source, where) from None

    def transform(self, attrs: dict[str, str], rot: str, trans: str, source: str, where: str) -> FloatArray:
        T = np.eye(4)
        try:
            if rot in attrs:
                if _vkey(self.version) < _vkey("1.1.0") and attrs[rot].lstrip()[:1] == "R":
                    raise RmmsInputError(f"{rot}: Rx/Ry/Rz rotations need HRDF version 1.1.0 or later; write the 9 numbers of the matrix")
                T[:3, :3] = parse_rotation(attrs[rot], what=rot)
            if trans in attrs:
                T[:3, 3] = parse_translation(attrs[trans], what=trans)
        except RmmsInputError as exc:
            raise exc.with_context(source, where) from None
        return T

    def check_text(self, text: str | None, source: str, where: str) -> None:
        if text is not None and text.strip():
            shown = text.strip()[:30]
            raise self.error(source, where, f"unexpected text {shown!r}: an HRDF file holds only elements (and comments)")

    def chain(self, parent: ET.Element, path: Path, source: str, stack: tuple[Path, ...]) -> list[HrdfElement]:
        """The elements under ``parent`` (a <robot> or an <output>), includes expanded."""
        out: list[HrdfElement] = []
        self.check_text(parent.text, source, f"<{parent.tag}>")
        children = [c for c in parent if isinstance(c.tag, str)]
        branched: HrdfElement | None = None
        for n, e in enumerate(children, start=1):
            where = _describe_element(e, n)
            self.check_text(e.tail, source, f"after {where}")
            if branched is not None:
                raise self.error(source, where, f"an element cannot follow {branched.where}, whose <output> carries the rest of the chain")
            if e.tag == "include":
                out.extend(self.include(e, path, source, stack, where))
                continue
            if e.tag == "output":
                raise self.error(source, where, "<output> may only be inside a <bracket> or a <rigid-body>")
            if e.tag not in ELEMENT_TAGS:
                raise self.error(source, where, f"unknown element <{e.tag}>{suggest(e.tag, ELEMENT_TAGS)}; HRDF elements are: "
                                 f"{', '.join(ELEMENT_TAGS)} (names are case sensitive)")
            self.since(f"<{e.tag}>", ELEMENT_TAGS[e.tag], source, where)
            self.count += 1
            if self.count > MAX_MODULES:
                raise self.error(source, where, f"the kit has more than {MAX_MODULES} elements")
            element, inner = self.element(e, source, where)
            out.append(element)
            if element.tag in ("actuator", "joint"):
                self.joints += 1
                if self.joints > MAX_JOINTS:
                    raise self.error(source, where, f"the kit has more than {MAX_JOINTS} joints")
            if inner is not None:
                branched = element
                self.depth += 1
                if self.depth > MAX_OUTPUT_DEPTH:
                    raise self.error(source, where, f"<output> elements are nested more than {MAX_OUTPUT_DEPTH} deep")
                out.extend(self.chain(inner, path, source, stack))
                self.depth -= 1
        return out

    def include(self, e: ET.Element, path: Path, source: str, stack: tuple[Path, ...], where: str) -> list[HrdfElement]:
        self.since("<include>", ELEMENT_TAGS["include"], source, where)
        attrs = self.attributes(e, "include", source, where)
        rel = attrs.get("path")
        if not rel:
            raise self.error(source, where, "missing required attribute 'path'")
        if len(list(e)):
            raise self.error(source, where, "<include> has no child elements")
        if rel.startswith(("/", "\\")) or (len(rel) > 1 and rel[1] == ":") or "\\" in rel:
            raise self.error(source, where, f"include path {rel!r} must be relative, with '/' between folders")
        target = (path.parent / rel).resolve()
        try:
            target.relative_to(self.root_dir)
        except ValueError:
            raise self.error(source, where, f"include path {rel!r} leaves the folder of {Path(self.top_source).name} "
                             "(includes must stay inside the kit's folder)") from None
        if target in stack:
            names = " -> ".join(p.name for p in (*stack[stack.index(target):], target))
            raise self.error(source, where, f"include cycle: {names}")
        if len(stack) >= MAX_INCLUDE_DEPTH:
            raise self.error(source, where, f"includes are nested more than {MAX_INCLUDE_DEPTH} deep")
        inc_source = os.path.join(os.path.dirname(source), rel)
        root = self.load_root(target, inc_source)
        version = root.get("version", "1.0.0")
        if version != self.version:
            raise self.error(inc_source, None, f"version=\"{version}\" differs from the including file's \"{self.version}\" "
                             "(included files must have the same HRDF version)")
        return self.chain(root, target, inc_source, (*stack, target))

    def element(self, e: ET.Element, source: str, where: str) -> tuple[HrdfElement, ET.Element | None]:
        tag = e.tag
        attrs = self.attributes(e, tag, source, where)
        values: dict[str, Any] = {}
        kind = ""
        if "mass" in attrs and "mass_offset" in attrs:
            raise self.error(source, where, "give either 'mass' or 'mass_offset', not both")
        if "com_trans" in attrs and "com_trans_offset" in attrs:
            raise self.error(source, where, "give either 'com_trans' or 'com_trans_offset', not both")
        # dynamic properties (hrdf_physics): kept parsed in values["dynamics"], applied to the element's library body
        dynamics: dict[str, Any] = {}
        for key in ("mass_offset", *_INERTIA):
            if key in attrs:
                v = self.number(attrs, key, source, where)
                if abs(v) > MAX_MASS:
                    raise self.error(source, where, f"{key}={attrs[key]!r}: expected a magnitude of at most {MAX_MASS:g}")
                if key == "mass_offset":
                    dynamics["mass_offset"] = v
                else:
                    dynamics.setdefault("inertia", {})[key] = v
        if "mass" in attrs:
            m = self.number(attrs, "mass", source, where)
            if not 0.0 <= m <= MAX_MASS:
                raise self.error(source, where, f"mass={attrs['mass']!r}: expected a mass from 0 to {MAX_MASS:g} kg")
            values["mass"] = dynamics["mass"] = m
        com = self.transform(attrs, "com_rot", "com_trans", source, where)
        if "com_rot" in attrs:
            dynamics["com_rot"] = com[:3, :3]
        if "com_trans" in attrs:
            dynamics["com_trans"] = com[:3, 3]
        if "com_trans_offset" in attrs:
            dynamics["com_trans_offset"] = self.transform(attrs, "", "com_trans_offset", source, where)[:3, 3]
        if dynamics:
            values["dynamics"] = dynamics
        if "mesh_rot" in attrs or "mesh_trans" in attrs:
            self.transform(attrs, "mesh_rot", "mesh_trans", source, where)
        if "tag" in attrs:
            values["tag"] = attrs["tag"]

        if tag in ("actuator", "bracket", "link"):
            if "type" not in attrs:
                raise self.error(source, where, "missing required attribute 'type'")
            table = {"actuator": ACTUATOR_TYPES, "bracket": BRACKET_TYPES, "link": LINK_TYPES}[tag]
            kind = self.enum(attrs["type"], table, f"{tag} type", source, where)
            self.since(f"the {tag} type {kind!r}", table[kind], source, where)
        if tag == "link":
            values["extension"] = self.number(attrs, "extension", source, where)
            values["twist"] = self.number(attrs, "twist", source, where)
            for end in ("input", "output"):
                values[end] = self.enum(attrs.get(end, "RightAngle"), LINK_ENDS, f"link {end}", source, where)
            if kind == "R25-R8" and values["output"] == "Inline":
                raise self.error(source, where, "an R25-R8 link has no Inline output (HRDF 1.6.0)")
        elif tag == "end-effector":
            kind = self.enum(attrs.get("type", "Custom"), END_EFFECTOR_TYPES, "end-effector type", source, where)
            if "output_rot" in attrs or "output_trans" in attrs or kind == "Custom":
                values["output"] = self.transform(attrs, "output_rot", "output_trans", source, where)
        elif tag == "rigid-body":
            if "mass" not in attrs:
                raise self.error(source, where, "missing required attribute 'mass'")
            values["output"] = self.transform(attrs, "output_rot", "output_trans", source, where)
        elif tag == "joint":
            if "axis" not in attrs:
                raise self.error(source, where, f"missing required attribute 'axis' (one of {', '.join(JOINT_AXES)})")
            kind = self.enum(attrs["axis"], JOINT_AXES, "joint axis", source, where)
            ratio = self.number(attrs, "gear_ratio", source, where, default=1.0)
            if ratio != 1.0:
                raise self.error(source, where, f"gear_ratio={attrs['gear_ratio']!r}: only gear_ratio 1 is supported "
                                 "(a geared joint does not move its output by q, so it is not a joint module)")

        inner = None
        outputs = [c for c in e if isinstance(c.tag, str)]
        if outputs:
            if tag not in ("bracket", "rigid-body"):
                raise self.error(source, where, f"<{tag}> has no child elements (only <bracket> and <rigid-body> have <output>s)")
            for c in outputs:
                if c.tag != "output":
                    raise self.error(source, where, f"<{tag}> may contain only <output> elements, found <{c.tag}>")
                self.since("<output>", "1.3.0", source, where)
            self.check_text(e.text, source, where)
            if tag == "bracket" and len(outputs) > 1:
                raise self.error(source, where, f"a {kind} bracket has one output, the file gives {len(outputs)}")
            if tag == "rigid-body" and ("output_rot" in attrs or "output_trans" in attrs):
                raise self.error(source, where, "give the output frames either as output_rot/output_trans or as <output> elements, not both")
            used = [k for k, c in enumerate(outputs) if any(isinstance(g.tag, str) for g in c)]
            if len(used) > 1:
                raise self.error(source, where, f"{len(used)} of its <output>s carry elements: this is a tree (outputs "
                                 f"{', '.join(str(k + 1) for k in used)}); only serial chains are supported")
            k = used[0] if used else 0
            out_attrs = self.attributes(outputs[k], "output", source, f"{where} <output> {k + 1}")
            if tag == "bracket" and out_attrs:
                raise self.error(source, where, "the <output> of a bracket takes no rot/trans (its output frame is fixed)")
            if tag == "rigid-body":
                values["output"] = self.transform(out_attrs, "rot", "trans", source, f"{where} <output> {k + 1}")
            if used:
                inner = outputs[k]
                values["branches"] = True
        return HrdfElement(tag=tag, kind=kind, where=where, source=source, values=values), inner


def parse_hrdf(path: str | os.PathLike) -> HrdfRobot:
    """Read an HRDF file (and its includes) into its serial chain of elements.

    Raises
    ------
    RmmsInputError
        Naming the file and the element at fault (see the module docstring).
    """
    source = str(path)
    p = Path(path)
    reader = _Reader(p, source)
    root = reader.load_root(p, source)
    attrs = dict(root.attrib)
    version = attrs.get("version", "1.0.0")
    if version not in HRDF_VERSIONS:
        raise RmmsInputError(f"<robot version={version!r}>: unsupported HRDF version; supported: {', '.join(HRDF_VERSIONS)}", source=source)
    reader.version = version
    reader.attributes(root, "robot", source, "<robot>")
    base = reader.transform(attrs, "rot", "trans", source, "<robot>")
    elements = reader.chain(root, p.resolve(), source, (p.resolve(),))
    # interfaces must mate (HEBI's rule, declared by hebi.yaml), and nothing follows an end effector
    rules = hebi_rules()
    faces = [_Face(el.where, element_interfaces(el.tag, el.kind, el.values.get("input", "RightAngle"), el.values.get("output", "RightAngle")))
             for el in elements]
    for k in range(1, len(elements)):
        bad = pair_mismatch(rules, faces[k - 1], faces[k], k - 1)
        if bad is not None:
            previous, el = elements[k - 1], elements[k]
            before = previous.where if previous.source == el.source else f"{previous.where} of {Path(previous.source).name}"
            if bad.lower_interfaces.end:
                raise RmmsInputError(f"nothing can follow the end effector {before}", source=el.source, key_path=el.where)
            raise RmmsInputError(
                f"does not fit on {before}: its input interface {bad.upper_interfaces.input} does not mate with output "
                f"{bad.lower_interfaces.output} "
                "(HRDF connects an output only to an input of the same type and the other polarity)",
                source=el.source, key_path=el.where,
            )
    return HrdfRobot(
        name=p.stem,
        version=version,
        base=base,
        elements=tuple(elements),
        source=source,
        description=attrs.get("description"),
        warnings=tuple(reader.warnings),
    )


def _axis_frame(axis: str) -> FloatArray:
    """A rotation (4, 4) taking z to the principal axis x, y or z (exact quarter turns)."""
    return {"x": se3.rot("y", math.pi / 2), "y": se3.rot("x", -math.pi / 2), "z": np.eye(4)}[axis]


def _element_body(library: Inertial | None, el: HrdfElement) -> Inertial | None:
    """The element's body from its library body and the file's dynamic attributes, errors naming the element."""
    try:
        return element_inertial(library, el.values.get("dynamics", {}))
    except RmmsInputError as exc:
        raise exc.with_context(el.source, el.where) from None


def _with_dynamics(module: Module, el: HrdfElement) -> Module:
    """The catalog's module of a built-in element, with the body the file's attributes make of the catalog's."""
    if not el.values.get("dynamics"):
        return module
    body = _element_body(module_body(module), el)
    return dataclasses.replace(module, inertial=body, mass=None if body is None else body.mass)


def _custom_end_effector(catalog: dict[str, CatalogEntry], output: FloatArray, body: Inertial) -> Module:
    """The catalog's ``Custom`` module for a Custom end effector's output frame (params x y z roll pitch yaw), with ``body``."""
    entry = catalog["Custom"]
    assert isinstance(entry, ParametricModule)
    roll, pitch, yaw = se3.matrix_to_rpy(output[:3, :3]).tolist()
    x, y, z = output[:3, 3].tolist()
    module = entry.instantiate({"x": x, "y": y, "z": z, "roll": roll, "pitch": pitch, "yaw": yaw})
    return dataclasses.replace(module, inertial=body, mass=body.mass)


def hrdf_to_assembly(robot: HrdfRobot, catalog: dict[str, CatalogEntry] | None = None) -> Assembly:
    """The chain of a parsed kit as an :class:`Assembly` on the modules of ``hebi.yaml``.

    Modules built here (rigid bodies, joints) are named ``rigid_body_<k>`` and
    ``joint_<axis>_<k>``, with k the element's position in the expanded chain.
    """
    catalog = hebi_catalog() if catalog is None else catalog
    stages: list[Stage] = []
    tool = np.eye(4)
    for k, el in enumerate(robot.elements, start=1):
        module: Module
        dynamics = el.values.get("dynamics", {})
        if el.tag in ("actuator", "bracket"):
            module = _with_dynamics(catalog[el.kind], el)  # type: ignore[arg-type]  # HEBI's actuators, brackets and grippers are plain modules
        elif el.tag == "link":
            entry = catalog[link_module_name(el.kind, el.values["input"], el.values["output"])]
            assert isinstance(entry, ParametricModule)
            try:
                module = entry.instantiate({"extension": el.values["extension"], "twist": el.values["twist"]})
            except RmmsInputError as exc:  # e.g. a mass over the limit: name the element
                raise exc.with_context(el.source, el.where) from None
            module = _with_dynamics(module, el)
        elif el.tag == "rigid-body":
            body = _element_body(Inertial(0.0), el)
            module = LinkModule(name=f"rigid_body_{k}", L=el.values["output"], inertial=body)
        elif el.tag == "joint":
            A = _axis_frame(el.kind[1])
            module = JointModule(name=f"joint_{el.kind}_{k}", joint="revolute" if el.kind[0] == "r" else "prismatic",
                                 Jo=A, Ju=se3.inv(A), limits=None, inertial=Inertial(0.0))  # HRDF: a massless degree of freedom
        else:  # end-effector: the tool point (typed grippers are modules)
            if el.kind == "Custom":
                body = _element_body(Inertial(0.0), el) if dynamics else None
                if body is None or body.mass == 0.0:
                    tool = el.values["output"]
                    continue
                module = _custom_end_effector(catalog, el.values["output"], body)  # a body: the catalog's Custom module carries it
            else:
                module = _with_dynamics(catalog[el.kind], el)  # type: ignore[arg-type]  # HEBI's actuators, brackets and grippers are plain modules
                if "output" in el.values:  # the output frame given in the file replaces the gripper's
                    tool = se3.inv(module.L) @ el.values["output"]  # type: ignore[union-attr]  # a gripper is a link module
        stages.append(Stage(module=module))
    if not any(isinstance(s.module, JointModule) for s in stages):
        raise RmmsInputError("the kit has no actuator or joint: an arm needs at least one joint", source=robot.source)
    return Assembly(
        name=robot.name,
        stages=tuple(stages),
        base=robot.base,
        tool=tool,
        source=robot.source,
        metadata={"hrdf": {"version": robot.version, "warnings": list(robot.warnings),
                           "end_effector": any(el.tag == "end-effector" for el in robot.elements)}},
    )


def load_hrdf_assembly(path: str | os.PathLike) -> Assembly:
    """Read an HRDF kit as an assembly (see :func:`parse_hrdf` and :func:`hrdf_to_assembly`)."""
    return hrdf_to_assembly(parse_hrdf(path))


# ---------------------------------------------------------------------------------------------
# Writing


_num = decimal_text  # exact decimal text of a float (hrdf_physics)


def _same(a: FloatArray, b: FloatArray, tol: float = 1e-12) -> bool:
    return bool(np.max(np.abs(np.asarray(a) - np.asarray(b))) <= tol)


def _rotation_text(R: FloatArray) -> str:
    if abs(R[2, 2] - 1.0) < 1e-15 and max(abs(R[0, 2]), abs(R[1, 2]), abs(R[2, 0]), abs(R[2, 1])) < 1e-15:
        return f"Rz({_num(math.atan2(R[1, 0], R[0, 0]))})"
    return " ".join(_num(v) for v in np.asarray(R).ravel())


def _frame_attrs(T: FloatArray, rot: str = "output_rot", trans: str = "output_trans") -> dict[str, str]:
    out = {}
    if not _same(T[:3, 3], np.zeros(3), 0.0):
        out[trans] = " ".join(_num(v) for v in T[:3, 3])
    if not _same(T[:3, :3], np.eye(3), 0.0):
        out[rot] = _rotation_text(T[:3, :3])
    return out


def _hebi_element(module: Module, catalog: dict[str, CatalogEntry]) -> tuple[str, dict[str, str]] | None:
    """The HRDF element of a module of ``hebi.yaml`` (same name, same geometry), else None."""
    entry = catalog.get(module.name)
    if entry is None:
        return None
    if isinstance(entry, ParametricModule) and module.name == "Custom":  # the Custom end effector
        if not isinstance(module, LinkModule) or not module.params or not _same(entry.instantiate(module.params).L, module.L):  # type: ignore[union-attr]  # the entry of a link module instantiates a link module
            return None
        return "end-effector", {"type": "Custom", **_frame_attrs(module.L)}
    if isinstance(entry, ParametricModule):
        link = _link_of_module(module.name)
        if link is None or not isinstance(module, LinkModule) or not module.params:
            return None
        if not _same(entry.instantiate(module.params).L, module.L):  # type: ignore[union-attr]  # the entry of a link module instantiates a link module
            return None
        attrs = {"type": link[0], "extension": _num(module.params["extension"]), "twist": _num(module.params["twist"])}
        if link[1] != "RightAngle":
            attrs["input"] = link[1]
        if link[2] != "RightAngle":
            attrs["output"] = link[2]
        return "link", attrs
    if isinstance(entry, JointModule):
        if not isinstance(module, JointModule) or not (_same(entry.Jo, module.Jo) and _same(entry.Ju, module.Ju)):
            return None
        return ("actuator", {"type": module.name}) if module.name in ACTUATOR_TYPES else None
    if not isinstance(module, LinkModule) or not isinstance(entry, LinkModule) or not _same(entry.L, module.L):
        return None
    if module.name in BRACKET_TYPES:
        return "bracket", {"type": module.name}
    if module.name in END_EFFECTOR_TYPES:
        return "end-effector", {"type": module.name}
    return None


def _catalog_body(module: Module, catalog: dict[str, CatalogEntry]) -> Inertial | None:
    """The body of the catalog's module of that name (a parametric one at the module's params): the element's library body."""
    entry = catalog[module.name]
    if isinstance(entry, ParametricModule):
        return module_body(entry.instantiate(module.params))
    return module_body(entry)


def assembly_elements(assembly: Assembly, catalog: dict[str, CatalogEntry] | None = None) -> list[tuple[str, dict[str, str], str]]:
    """The HRDF elements (tag, attributes, comment) that make the assembly, tool last.

    Raises
    ------
    RmmsInputError
        When two elements do not mate (HEBI's tools would refuse the file), or
        when a module follows a gripper.
    """
    catalog = hebi_catalog() if catalog is None else catalog
    out: list[tuple[str, dict[str, str], str]] = []
    n = len(assembly.stages)
    numbers = module_numbers(assembly)  # a module of several joints is one module
    for k, stage in enumerate(assembly.stages):
        m = stage.module
        label = f"module {numbers[k]} ({m.name})"
        if abs(stage.sigma) > 0.0:
            out.append(("rigid-body", {"mass": "0", "output_rot": f"Rz({_num(stage.sigma)})"}, f"{label}: sigma"))
        hebi = _hebi_element(m, catalog)
        if hebi is not None:
            tag, attrs = hebi
            if tag == "end-effector":
                if k != n - 1:
                    what = "an end effector" if attrs["type"] == "Custom" else "a gripper (an end effector)"
                    raise RmmsInputError(f"{label} is {what}: it must be the last module", source=assembly.source)
                if not _same(assembly.tool, np.eye(4), 0.0):  # the end-effector frame is the tool point
                    attrs = {"type": attrs["type"], **_frame_attrs(m.L @ assembly.tool)}  # type: ignore[union-attr]  # an end effector is a link module
            out.append((tag, {**attrs, **override_attributes(module_body(m), _catalog_body(m, catalog))}, label))
        elif isinstance(m, LinkModule):
            attrs = {**rigid_body_attributes(module_body(m)), **_frame_attrs(m.L)}
            out.append(("rigid-body", attrs, label))
        else:  # the joint module's body is its housing, on the input side of the joint (dynamics/links.py)
            body = module_body(m)
            if not _same(m.Jo, np.eye(4), 0.0) or (body is not None and body.mass > 0.0):
                out.append(("rigid-body", {**rigid_body_attributes(body), **_frame_attrs(m.Jo)}, f"{label}: to the joint"))
            limits = "" if m.limits is None else f"; limits {m.limits[0]:.6g} to {m.limits[1]:.6g} {'m' if m.joint == 'prismatic' else 'rad'} are not in HRDF"
            out.append(("joint", {"axis": "tz" if m.joint == "prismatic" else "rz"}, f"{label}: the joint{limits}"))
            if not _same(m.Ju, np.eye(4), 0.0):
                out.append(("rigid-body", {"mass": "0", **_frame_attrs(m.Ju)}, f"{label}: from the joint"))
    if not out or out[-1][0] != "end-effector":
        out.append(("end-effector", {"type": "Custom", **_frame_attrs(assembly.tool)}, "the tool point:"))
    rules = hebi_rules()
    faces = [element_interfaces(tag, attrs.get("type", ""), attrs.get("input", "RightAngle"), attrs.get("output", "RightAngle"), catalog)
             for tag, attrs, _ in out]
    for k in range(1, len(out)):
        bad = pair_mismatch(rules, _Face(out[k - 1][2], faces[k - 1]), _Face(out[k][2], faces[k]), k - 1)
        if bad is not None:
            tag, attrs, label = out[k]
            raise RmmsInputError(
                f"{label} (<{tag} type={attrs.get('type')!r}>) does not fit on {out[k - 1][2]}: {_mismatch_text(bad)}; "
                "HEBI's tools would refuse this kit (put a bracket or a link between them)",
                source=assembly.source,
            )
    return out


def assembly_to_hrdf(assembly: Assembly, catalog: dict[str, CatalogEntry] | None = None) -> str:
    """HRDF 1.6.0 text of an assembly (see the module docstring)."""
    robot = ET.Element("robot", version=WRITE_VERSION)
    if not _same(assembly.base, np.eye(4), 0.0):
        robot.attrib.update(_frame_attrs(assembly.base, "rot", "trans"))
    source = f" from {Path(assembly.source).name}" if assembly.source else ""
    robot.append(ET.Comment(f" {_comment(assembly.name)}: written by rmms{_comment(source)}; metres and radians "))
    for tag, attrs, label in assembly_elements(assembly, catalog):
        if ":" in label or tag == "rigid-body":  # say where the elements that are not HEBI modules come from
            robot.append(ET.Comment(f" {_comment(label)} "))
        ET.SubElement(robot, tag, attrs)
    ET.indent(robot, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"


def _comment(text: str) -> str:
    """Text safe inside an XML comment: printable, no '--'."""
    text = "".join(c if c.isprintable() else "?" for c in text)
    while "--" in text:
        text = text.replace("--", "-")
    return text.rstrip("-")


def assembly_to_yaml_on_catalog(assembly: Assembly, catalog_path: str, catalog: dict[str, CatalogEntry] | None = None) -> str:
    """An assembly YAML on ``hebi.yaml`` (``catalog: catalog_path``) for an assembly read from HRDF.

    Modules of the catalog are used by name, links with their ``extension`` (m)
    and ``twist`` (deg) as params; rigid bodies and joints are written inline,
    with their bodies (``mass``, ``com``, ``inertia``), and so is a catalog module
    whose body the file changed (``mass``, ``mass_offset``, ``com_*``, ``i**``),
    as ``<name>_<k>`` with k its position. Loading the result reproduces the
    modular FK to about 1e-15 and the bodies to about 1e-15 relative.
    """
    from rmms_cli.formats.urdf import _yaml_str, _yaml_transform, fmt_float
    from rmms_cli.formats.yaml_physics import physics_items

    catalog = hebi_catalog() if catalog is None else catalog
    head = f"# {assembly.name}: written by rmms"
    if assembly.source:
        head += f" from {Path(assembly.source).name}"
    lines = [_comment(head), f"name: {_yaml_str(assembly.name)}", f"catalog: {_yaml_str(catalog_path)}", "units: {length: m, angle: deg}"]
    inline: list[str] = []
    seq: list[str] = []
    for pos, stage in enumerate(assembly.stages, start=1):
        m = stage.module
        sigma = f", sigma: {fmt_float(math.degrees(stage.sigma))}" if stage.sigma else ""
        entry = catalog.get(m.name)
        same_body = entry is not None and not override_attributes(module_body(m), _catalog_body(m, catalog))
        if entry is not None and _hebi_element(m, catalog) is not None and same_body:
            params = ""
            if isinstance(entry, ParametricModule) and m.params:
                values = ", ".join(f"{k}: {fmt_float(v / entry.scale(k))}" for k, v in m.params.items())
                params = f", params: {{{values}}}"
            seq.append(f"  - {{module: {_yaml_str(m.name)}{sigma}{params}}}")
            continue
        # a module of its own: a rigid body, a joint, or a catalog module whose body the file changed (its own name)
        name = _yaml_str(m.name if entry is None else f"{m.name}_{pos}")
        physics = physics_items(m, length_scale=1.0, angle_scale=math.pi / 180.0)
        if isinstance(m, LinkModule):
            inline.append(f"  {name}: {{kind: link, L: {_yaml_transform(m.L)}{''.join(', ' + p for p in physics)}}}")
        else:
            if m.limits is not None:
                conv = (lambda v: v) if m.joint == "prismatic" else math.degrees
                limits = f"\n    limits: [{fmt_float(conv(m.limits[0]))}, {fmt_float(conv(m.limits[1]))}]"
            elif m.joint == "prismatic":
                limits = "\n    limits: [-1, 1]  # HRDF gives no travel: set this joint's limits (m)"
            else:
                limits = ""
            inline.append(f"  {name}:\n    kind: joint\n    joint: {m.joint}\n    Jo: {_yaml_transform(m.Jo)}\n    Ju: {_yaml_transform(m.Ju)}{limits}"
                          + "".join(f"\n    {p}" for p in physics))
        seq.append(f"  - {{module: {name}{sigma}}}")
    if inline:
        lines += ["modules:", *inline]
    lines += ["sequence:", *seq]
    lines.append(f"base: {_yaml_transform(assembly.base)}")
    lines.append(f"tool: {_yaml_transform(assembly.tool)}")
    return "\n".join(lines) + "\n"


__all__ = [
    "ACTUATOR_TYPES",
    "BRACKET_TYPES",
    "END_EFFECTOR_TYPES",
    "HEBI_CATALOG",
    "HRDF_VERSIONS",
    "HrdfElement",
    "HrdfRobot",
    "LINK_TYPES",
    "assembly_elements",
    "assembly_to_hrdf",
    "assembly_to_yaml_on_catalog",
    "element_interfaces",
    "hebi_catalog",
    "hebi_rules",
    "hrdf_to_assembly",
    "link_module_name",
    "load_hrdf_assembly",
    "parse_hrdf",
]
