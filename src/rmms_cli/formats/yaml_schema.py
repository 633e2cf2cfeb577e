"""Reading module catalogs and assemblies from YAML, with strict validation.

Every mistake raises :class:`rmms_cli.errors.RmmsInputError` naming the file,
the key path (``sequence[3].sigma``) and what was expected. Units are
converted to SI here, once.
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
from pathlib import Path
from typing import Any, Literal

import numpy as np

from rmms_cli.errors import RmmsInputError, quote, suggest
from rmms_cli.formats.yaml_collision import parse_collision
from rmms_cli.formats.yaml_interfaces import INTERFACE_KEYS, check_interface_types, parse_interfaces, parse_mates
from rmms_cli.formats.yaml_multijoint import parse_multi_joint
from rmms_cli.formats.yaml_physics import (
    PHYSICS_KEYS,
    joint_physics,
    parse_com,
    parse_inertia,
    parse_inertial,
    parse_mass,
    plain_inertial,
)
from rmms_cli.formats.yaml_reader import MAX_FILE_BYTES, MAX_YAML_NODES, YamlDocument, load_yaml, load_yaml_document  # noqa: F401 - re-exported: the readers import them from here
from rmms_cli.limits import MAX_ABS_VALUE, MAX_JOINTS, MAX_MODULES, MAX_VELOCITY, check_arm_size  # noqa: F401 - the limits, re-exported for the readers
from rmms_cli.modular.assembly import (
    Assembly,
    CatalogEntry,
    JointModule,
    LinkModule,
    Module,
    ParametricModule,
    Stage,
)
from rmms_cli.modular.interfaces import MatingRules, find_mismatch
from rmms_cli.modular.multijoint import MultiJointModule
from rmms_cli.spatial.notation import PARAM_NAME, CompiledTransform, compile_transform_string, parse_transform

LENGTH_UNITS = {"m": 1.0, "cm": 1e-2, "mm": 1e-3}
ANGLE_UNITS = {"deg": math.pi / 180.0, "rad": 1.0}

_CATALOG_KEYS = {"units", "modules", "name", "description", "mates"}
_ASSEMBLY_KEYS = {"name", "description", "catalog", "modules", "units", "base", "sequence", "tool", "experiment"}
_STAGE_KEYS = {"module", "sigma", "params"}
_LINK_KEYS = {"kind", "L", "description", "params", "collision", *PHYSICS_KEYS, *INTERFACE_KEYS}
_JOINT_KEYS = {"kind", "joint", "Jo", "Ju", "limits", "velocity", "acceleration", "effort", "description", "params", "collision", *PHYSICS_KEYS, *INTERFACE_KEYS}


_SEQUENCE_ITEM = re.compile(r"sequence\[(\d+)\]")


class SchemaContext:
    """Where we are in a file: its name, its units, and helpers that raise located errors.

    With the loaded ``doc``, every key path in a message also gives the line it
    was written on, and a sequence item its module number counted from 1:
    ``sequence[3].sigma (module 4, line 12)``.
    """

    def __init__(self, source: str, length_scale: float = 1.0, angle_scale: float = math.pi / 180.0, doc: YamlDocument | None = None):
        self.source = source
        self.length_scale = length_scale
        self.angle_scale = angle_scale
        self.doc = doc

    def where(self, path: str) -> str | None:
        """The key path as shown in messages, with its line (and module number) when known."""
        if not path:
            return None
        notes = []
        if m := _SEQUENCE_ITEM.match(path):
            notes.append(f"module {int(m.group(1)) + 1}")
        line = self.doc.line(_split_path(path, self.doc)) if self.doc is not None else None
        if line is not None:
            notes.append(f"line {line}")
        return f"{path} ({', '.join(notes)})" if notes else path

    @staticmethod
    def describe(value: Any) -> str:
        """:func:`describe_value`, for the readers of other sections (:mod:`rmms_cli.formats.yaml_physics`)."""
        return describe_value(value)

    @staticmethod
    def join(path: str, key: str) -> str:
        """``path.key`` (``key`` alone at the top)."""
        return _join(path, key)

    def error(self, path: str, message: str) -> RmmsInputError:
        return RmmsInputError(message, source=self.source, key_path=self.where(path))

    def mapping(self, value: Any, path: str, allowed: set[str], what: str) -> dict:
        if not isinstance(value, dict):
            raise self.error(path, f"expected a mapping ({what}), got {describe_value(value)}")
        for key in value:
            if not isinstance(key, str):
                raise self.error(path, f"keys must be strings, got {describe_value(key)}")
            if key not in allowed:
                raise self.error(_join(path, key), f"unknown key {quote(key)}{suggest(key, allowed)}; allowed: {', '.join(sorted(allowed))}")
        return value

    def require(self, mapping: dict, key: str, path: str, what: str) -> Any:
        if key not in mapping or mapping[key] is None:
            raise self.error(_join(path, key), f"missing required field ({what})")
        return mapping[key]

    def string(self, value: Any, path: str) -> str:
        if not isinstance(value, str) or not value.strip():
            raise self.error(path, f"expected a non-empty string, got {describe_value(value)}")
        return value

    def number(self, value: Any, path: str) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.error(path, f"expected a number, got {describe_value(value)}")
        try:
            x = float(value)
        except OverflowError:
            x = math.inf
        if not math.isfinite(x) or abs(x) > MAX_ABS_VALUE:
            raise self.error(path, f"expected a finite number of magnitude at most {MAX_ABS_VALUE:g}, got {describe_value(value)}")
        return x

    def transform(self, value: Any, path: str) -> np.ndarray:
        try:
            return parse_transform(value, self.length_scale, self.angle_scale)
        except RmmsInputError as exc:
            raise exc.with_context(self.source, self.where(path)) from None


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def _split_path(path: str, doc: YamlDocument) -> tuple[str | int, ...]:
    """``"modules.j.Jo"`` -> ``("modules", "j", "Jo")``; ``"sequence[3].sigma"`` -> ``("sequence", 3, "sigma")``.

    A key may itself contain dots or brackets, so at every mapping the longest key
    of the document that matches is taken.
    """
    parts: list[str | int] = []
    data = doc.data
    rest = path
    while rest:
        if isinstance(data, list):
            m = re.match(r"\[(\d+)\]\.?", rest)
            if not m or int(m.group(1)) >= len(data):
                break
            parts.append(int(m.group(1)))
            data = data[int(m.group(1))]
            rest = rest[m.end():]
        elif isinstance(data, dict):
            keys = [k for k in data if isinstance(k, str) and rest.startswith(k) and rest[len(k):len(k) + 1] in ("", ".", "[")]
            if not keys:
                break
            key = max(keys, key=len)
            parts.append(key)
            data = data[key]
            rest = rest[len(key):].removeprefix(".")
        else:
            break
    return tuple(parts)


def describe_value(value: Any) -> str:
    """A value from a user's file as an error message quotes it: its type and repr (shortened), or ``nothing (null)``."""
    if value is None:
        return "nothing (null)"
    text = repr(value)
    if len(text) > 40:
        text = text[:37] + "..."
    return f"{type(value).__name__} {text}"


def kind_of(value: Any) -> str:
    """What a whole document is, without quoting its content (it may be a file that is not YAML at all)."""
    if isinstance(value, str):
        return f"plain text ({len(value)} characters)"
    if isinstance(value, list):
        return f"a list of {len(value)} item{'s' if len(value) != 1 else ''}"
    return f"a single {type(value).__name__}"




def parse_units(ctx: SchemaContext, value: Any) -> tuple[float, float]:
    """The ``units:`` section: (metres per length unit, radians per angle unit); metres and degrees by default."""
    if value is None:
        return 1.0, ANGLE_UNITS["deg"]
    units = ctx.mapping(value, "units", {"length", "angle"}, "length and angle units")
    length = units.get("length", "m")
    angle = units.get("angle", "deg")
    if not isinstance(length, str) or length not in LENGTH_UNITS:
        raise ctx.error("units.length", f"unknown length unit {quote(length)}{suggest(length, LENGTH_UNITS)}; expected one of {', '.join(LENGTH_UNITS)}")
    if not isinstance(angle, str) or angle not in ANGLE_UNITS:
        raise ctx.error("units.angle", f"unknown angle unit {quote(angle)}{suggest(angle, ANGLE_UNITS)}; expected one of {', '.join(ANGLE_UNITS)}")
    return LENGTH_UNITS[length], ANGLE_UNITS[angle]


_TRANSFORM_KEYS = {"link": ("L",), "joint": ("Jo", "Ju")}


def _parse_parametric(ctx: SchemaContext, name: str, spec: dict, path: str, kind: Literal["link", "joint"]) -> ParametricModule:
    """A module with ``params: {name: default}`` and ``{name}`` placeholders in its transforms."""
    if spec.get("collision") is not None:  # fixed primitives would not follow the parameters
        raise ctx.error(_join(path, "collision"), "a module with params takes no collision primitives (they would not follow its parameters)")
    # Everything but the transforms, the parameters and the mass is validated as for a plain module.
    plain = _parse_module(ctx, name, {**spec, "params": None, **dict.fromkeys(PHYSICS_KEYS), **{k: "I" for k in _TRANSFORM_KEYS[kind] if k in spec}}, path)
    ppath = _join(path, "params")
    raw = ctx.mapping(spec["params"], ppath, set(spec["params"]) if isinstance(spec["params"], dict) else set(), "parameter name: default value")
    for key in raw:
        if not PARAM_NAME.match(key):
            raise ctx.error(_join(ppath, key), "a parameter name is a letter or '_' followed by letters, digits or '_'")
    kinds: dict[str, Literal["length", "angle", "number"]] = {}
    transforms: dict[str, CompiledTransform] = {}
    for key in _TRANSFORM_KEYS[kind]:
        value = spec[key]
        tpath = _join(path, key)
        if isinstance(value, str):
            try:
                compiled = compile_transform_string(value, ctx.length_scale, ctx.angle_scale)
            except RmmsInputError as exc:
                raise exc.with_context(ctx.source, tpath) from None
        else:
            compiled = CompiledTransform(factors=(ctx.transform(value, tpath),), params={})
        for pname, pkind in compiled.params.items():
            if pname not in raw:
                raise ctx.error(tpath, f"placeholder {{{pname}}} has no parameter (declared parameters: {', '.join(raw) or 'none'})")
            if kinds.setdefault(pname, pkind) != pkind:
                raise ctx.error(_join(ppath, pname), f"parameter {pname!r} is used both as a length (in Trans) and as an angle (in Rot)")
        transforms[key] = compiled
    module = ParametricModule(
        name=name,
        kind=kind,
        defaults={},
        kinds={k: kinds.get(k, "number") for k in raw},
        transforms=transforms,
        joint=getattr(plain, "joint", None),
        limits=getattr(plain, "limits", None),
        velocity=getattr(plain, "velocity", None), acceleration=getattr(plain, "acceleration", None),
        length_scale=ctx.length_scale,
        angle_scale=ctx.angle_scale,
        interfaces=plain.interfaces,
    )
    defaults = {k: ctx.number(v, _join(ppath, k)) * module.scale(k) for k, v in raw.items()}
    module = dataclasses.replace(module, defaults=defaults)
    module = dataclasses.replace(module, mass=parse_mass(ctx, spec, path, raw), com=parse_com(ctx, spec, path, raw),
                                 effort=getattr(plain, "effort", None))
    inertia = parse_inertia(ctx, spec, path)
    try:
        mass, com = module.mass_of(defaults), module.com_of(defaults)
    except RmmsInputError as exc:
        raise exc.with_context(ctx.source, ctx.where(path)) from None
    module = dataclasses.replace(module, inertial=parse_inertial(ctx, path, mass, com, inertia))
    try:
        module.instantiate()
    except RmmsInputError as exc:
        raise exc.with_context(ctx.source, path) from None
    return module


def _parse_module(ctx: SchemaContext, name: str, spec: Any, path: str) -> CatalogEntry:
    if not isinstance(spec, dict):
        raise ctx.error(path, f"expected a mapping describing the module, got {describe_value(spec)}")
    kind = ctx.require(spec, "kind", path, "'link' or 'joint'")
    if kind == "joint" and "joints" in spec:  # a module of several joints (formats/yaml_multijoint.py)
        return parse_multi_joint(ctx, name, spec, path, _JOINT_KEYS, _parse_module)
    if kind in ("link", "joint") and spec.get("params") is not None:
        return _parse_parametric(ctx, name, spec, path, kind)
    if kind == "link":
        ctx.mapping(spec, path, _LINK_KEYS, "a link module")
        L = ctx.transform(ctx.require(spec, "L", path, "the link transform, lower -> upper connector"), _join(path, "L"))
        return LinkModule(name=name, L=L, inertial=plain_inertial(ctx, spec, path),  # its mass is the inertial's
                          interfaces=parse_interfaces(ctx, spec, path), collision=parse_collision(ctx, spec, path, joint=False))
    if kind != "joint":
        raise ctx.error(_join(path, "kind"), f"expected 'link' or 'joint', got {describe_value(kind)}{suggest(kind, ['link', 'joint'])}")
    ctx.mapping(spec, path, _JOINT_KEYS, "a joint module")
    joint = ctx.require(spec, "joint", path, "'revolute' or 'prismatic'")
    if joint not in ("revolute", "prismatic"):
        raise ctx.error(_join(path, "joint"), f"expected 'revolute' or 'prismatic', got {describe_value(joint)}{suggest(joint, ['revolute', 'prismatic'])}")
    try:
        Jo = ctx.transform(ctx.require(spec, "Jo", path, "lower connector -> joint origin"), _join(path, "Jo"))
    except RmmsInputError as exc:
        if "its z axis" in exc.message:
            raise RmmsInputError(exc.message + " (the z axis of Jo is the joint axis)", source=exc.source, key_path=exc.key_path) from None
        raise
    Ju = ctx.transform(ctx.require(spec, "Ju", path, "joint origin -> upper connector"), _join(path, "Ju"))
    limits = None
    lpath = _join(path, "limits")
    if spec.get("limits") is not None:
        raw = spec["limits"]
        if not isinstance(raw, list) or len(raw) != 2:
            raise ctx.error(lpath, f"expected [lower, upper], got {describe_value(raw)}")
        scale = ctx.length_scale if joint == "prismatic" else ctx.angle_scale
        lo = ctx.number(raw[0], f"{lpath}[0]") * scale
        hi = ctx.number(raw[1], f"{lpath}[1]") * scale
        if not lo < hi:
            raise ctx.error(lpath, f"lower limit must be below the upper limit, got {raw}")
        limits = (lo, hi)
    elif joint == "prismatic":
        raise ctx.error(lpath, "missing required field (a prismatic joint needs [lower, upper] limits, in the length unit)")
    velocity = None
    if spec.get("velocity") is not None:  # angle unit per second (revolute) or length unit per second (prismatic)
        vpath = _join(path, "velocity")
        velocity = ctx.number(spec["velocity"], vpath) * (ctx.length_scale if joint == "prismatic" else ctx.angle_scale)
        if not 0 < velocity <= MAX_VELOCITY:
            raise ctx.error(vpath, f"expected a velocity limit > 0 (per second) of at most {MAX_VELOCITY:g} in SI, got {spec['velocity']!r}")
    return JointModule(name=name, joint=joint, Jo=Jo, Ju=Ju, limits=limits, velocity=velocity,
                       **joint_physics(ctx, spec, path, joint), inertial=plain_inertial(ctx, spec, path),
                       interfaces=parse_interfaces(ctx, spec, path), collision=parse_collision(ctx, spec, path, joint=True))



def parse_modules(ctx: SchemaContext, value: Any, path: str) -> dict[str, CatalogEntry]:
    """The ``modules:`` mapping of a catalog (at key path ``path``): name -> module (SI units)."""
    if not isinstance(value, dict):
        raise ctx.error(path, f"expected a mapping of module names to modules, got {describe_value(value)}")
    modules = {}
    for name, spec in value.items():
        if not isinstance(name, str) or not name:
            raise ctx.error(path, f"module names must be strings, got {describe_value(name)}")
        modules[name] = _parse_module(ctx, name, spec, _join(path, name))
    return modules


@dataclasses.dataclass(frozen=True)
class Catalog:
    """A catalog file as read: its modules by name (SI) and its mating rule.

    Attributes
    ----------
    modules
        Name -> module (a :class:`~rmms_cli.modular.assembly.ParametricModule` for one with ``params``).
    rules
        The catalog's ``mates`` (:data:`~rmms_cli.modular.interfaces.ANY_TO_ANY` when it declares none).
    aliases
        Other names a sequence may use -> the module's name (a CoBRA module's unique ``name`` -> its ID).
    """

    modules: dict[str, CatalogEntry]
    rules: MatingRules
    aliases: dict[str, str] = dataclasses.field(default_factory=dict)


def load_catalog(path: str | os.PathLike) -> dict[str, CatalogEntry]:
    """Read a module catalog file: ``{units?, mates?, modules: {name: module}}`` -> modules by name (SI).

    A module with ``params`` is a :class:`~rmms_cli.modular.assembly.ParametricModule`:
    call its ``instantiate({name: SI value})`` for a module. :func:`read_catalog` gives the
    mating rule too.
    """
    return read_catalog(path).modules


def read_catalog(path: str | os.PathLike) -> Catalog:
    """Read a module catalog file: its modules and its mating rule (``mates``, see :mod:`rmms_cli.modular.interfaces`).

    Raises
    ------
    RmmsInputError
        For every mistake (naming the key path), a module interface type that a declared
        ``mates`` does not know among them.
    """
    if str(path).lower().endswith(".json"):  # a CoBRA module file (formats/cobra_catalog.py)
        from rmms_cli.formats.cobra_catalog import load_cobra_catalog

        return Catalog(*load_cobra_catalog(path).catalog_parts())
    source = str(path)
    doc = load_yaml_document(path)
    data = doc.data
    ctx = SchemaContext(source, doc=doc)
    if data is None:
        raise ctx.error("", "the file is empty: expected a module catalog (a mapping with 'modules')")
    if not isinstance(data, dict):
        raise ctx.error("", f"not a YAML catalog: expected a mapping with 'modules', got {kind_of(data)}")
    if "sequence" in data and "modules" not in data:
        raise ctx.error("", "this is an assembly (it has a 'sequence'), not a catalog: a catalog has a 'modules' mapping")
    if "modules" not in data:  # some other mapping (a config file, an .env): its keys are not shown
        raise ctx.error("", f"not a YAML catalog: expected a mapping with 'modules', got a mapping of {len(data)} other keys")
    ctx.mapping(data, "", _CATALOG_KEYS, "a module catalog with 'modules'")
    length_scale, angle_scale = parse_units(ctx, data.get("units"))
    ctx = SchemaContext(source, length_scale, angle_scale, doc)
    rules = parse_mates(ctx, data.get("mates"))
    modules = parse_modules(ctx, ctx.require(data, "modules", "", "the mapping of modules"), "modules")
    check_interface_types(ctx, rules, modules)
    return Catalog(modules=modules, rules=rules)


def parse_assembly(data: Any, source: str, base_dir: str | os.PathLike = ".", doc: YamlDocument | None = None) -> Assembly:
    """Build an :class:`Assembly` from an already loaded assembly document.

    Parameters
    ----------
    data
        The YAML document (a mapping).
    source
        File name used in error messages and stored in the assembly.
    base_dir
        Directory against which a relative ``catalog`` path is resolved.
    doc
        The loaded document, for the lines in error messages (optional).
    """
    ctx = SchemaContext(source, doc=doc)
    if data is None:
        raise ctx.error("", "the file is empty: expected an assembly (a mapping with 'sequence')")
    if not isinstance(data, dict):
        raise ctx.error("", f"not a YAML assembly: expected a mapping with 'sequence', got {kind_of(data)}")
    if "modules" in data and "sequence" not in data and "catalog" not in data and set(data) <= _CATALOG_KEYS:
        raise ctx.error(
            "",
            "this is a module catalog, not an assembly: an assembly lists a 'sequence' of modules "
            "and names its catalog with 'catalog: <this file>' (see configs/)",
        )
    ctx.mapping(data, "", _ASSEMBLY_KEYS, "an assembly with 'sequence'")
    length_scale, angle_scale = parse_units(ctx, data.get("units"))
    ctx = SchemaContext(source, length_scale, angle_scale, doc)

    modules: dict[str, CatalogEntry] = {}
    rules, aliases = parse_mates(ctx, None), {}  # a catalog's rule (or any to any) and its other names of modules
    if data.get("catalog") is not None:
        rel = ctx.string(data["catalog"], "catalog")
        cat_path = Path(base_dir) / rel
        if not cat_path.is_file():
            why = "is not a file" if cat_path.exists() else "not found"
            relative = "" if Path(rel).is_absolute() else f" (a relative path is resolved from the directory of the assembly file, {Path(base_dir) or '.'})"
            raise ctx.error("catalog", f"catalog file {why}: {cat_path}{relative}")
        catalog = read_catalog(cat_path)
        modules.update(catalog.modules)
        rules, aliases = catalog.rules, catalog.aliases
    if data.get("modules") is not None:
        inline = parse_modules(ctx, data["modules"], "modules")
        check_interface_types(ctx, rules, inline)  # inline modules obey the catalog's rule
        modules.update(inline)
    if not modules:
        raise ctx.error("catalog", "no modules: give a 'catalog' file or an inline 'modules' mapping")

    seq = ctx.require(data, "sequence", "", "the list of modules from base to tool")
    if not isinstance(seq, list):
        raise ctx.error("sequence", f"expected a list of modules, got {describe_value(seq)}")
    if not seq:
        raise ctx.error("sequence", "the sequence is empty: list at least one joint module")
    check_arm_size(len(seq), 0, source, ctx.where("sequence"))
    stages: list[Stage] = []
    units: list[Module | MultiJointModule] = []  # the modules as sequenced (a module of several joints once)
    for k, item in enumerate(seq):
        path = f"sequence[{k}]"
        if isinstance(item, str):
            item = {"module": item}
        ctx.mapping(item, path, _STAGE_KEYS, "{module: NAME, sigma: ANGLE, params: {NAME: VALUE}}")
        name = ctx.require(item, "module", path, "the name of a module in the catalog")
        if not isinstance(name, str):
            raise ctx.error(f"{path}.module", f"expected the name of a module (a string), got {describe_value(name)}")
        name = aliases.get(name, name) if name not in modules else name  # a CoBRA module's name
        if name not in modules:
            raise ctx.error(f"{path}.module", f"unknown module {quote(name)}{suggest(name, modules)}")
        sigma = ctx.number(item["sigma"], f"{path}.sigma") * angle_scale if item.get("sigma") is not None else 0.0
        unit = _stage_module(ctx, modules[name], item.get("params"), path)
        units.append(unit)
        stages.extend(unit.stages(sigma) if isinstance(unit, MultiJointModule) else (Stage(module=unit, sigma=sigma),))
    bad = find_mismatch(rules, units)
    if bad is not None:  # neighbours that cannot be bolted together: named at the upper one
        raise ctx.error(f"sequence[{bad.index + 1}]", bad.message())
    n_joints = sum(isinstance(s.module, JointModule) for s in stages)  # every joint of a module of several joints
    if n_joints == 0:
        raise ctx.error("sequence", "the assembly has no joint modules: an arm needs at least one joint")
    check_arm_size(len(units), n_joints, source, ctx.where("sequence"))

    name = ctx.string(data["name"], "name") if data.get("name") is not None else Path(source).stem
    return Assembly(
        name=name,
        stages=tuple(stages),
        base=ctx.transform(data.get("base"), "base"),
        tool=ctx.transform(data.get("tool"), "tool"),
        source=source,
        metadata={"experiment": data["experiment"]} if data.get("experiment") is not None else {},
    )


def _stage_module(ctx: SchemaContext, entry: CatalogEntry, params: Any, path: str) -> Module | MultiJointModule:
    """The module of one stage: a parametric module gets its defaults and the stage's ``params`` (file units)."""
    ppath = f"{path}.params"
    if not isinstance(entry, ParametricModule):
        if params is not None:
            raise ctx.error(ppath, f"module {entry.name!r} takes no parameters")
        return entry
    overrides = {}
    if params is not None:
        ctx.mapping(params, ppath, set(entry.defaults), f"values of the parameters of {entry.name!r}")
        scales = (ctx.length_scale, ctx.angle_scale)
        overrides = {k: ctx.number(v, f"{ppath}.{k}") * entry.scale(k, *scales) for k, v in params.items()}
    try:
        return entry.instantiate(overrides)
    except RmmsInputError as exc:
        raise exc.with_context(ctx.source, ppath) from None
