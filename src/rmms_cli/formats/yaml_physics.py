"""The physics keys of a catalog module (``mass``, ``com``, ``inertia``; ``effort`` and ``acceleration`` of a joint), read into SI.

Called by :mod:`rmms_cli.formats.yaml_schema` with its :class:`~rmms_cli.formats.yaml_schema.SchemaContext`
(the file, its units and located errors). A ``com`` is in the file's length unit and a parametric
module's ``mass`` and ``com`` may be formulas of its parameters (:mod:`rmms_cli.formats.formula`);
``mass``, ``inertia`` and ``effort`` are SI in every file; a joint's ``acceleration`` is in the file's angle unit
(revolute) or length unit (prismatic) per second squared. Every mistake raises an error naming the key path.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from rmms_cli.dynamics.inertial import Inertial
from rmms_cli.errors import RmmsInputError
from rmms_cli.modular.assembly import MAX_EFFORT, MAX_MASS

if TYPE_CHECKING:
    from rmms_cli.formats.yaml_schema import SchemaContext

#: The physics keys of every module (a joint also has ``effort``, ``velocity`` and ``acceleration``).
PHYSICS_KEYS = {"mass", "com", "inertia"}
#: Largest joint acceleration limit (a joint module's ``acceleration``), in SI: rad/s² or m/s².
MAX_ACCELERATION = 1e8
#: The six numbers of ``inertia``, in the order of its list form.
INERTIA_KEYS = ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")


def number_or_formula(ctx: SchemaContext, value: Any, path: str, params: dict[str, float] | None, what: str) -> Any:
    """A number, or a formula text (:mod:`rmms_cli.formats.formula`): a float, or (parametric modules,
    ``params`` given) a :class:`~rmms_cli.formats.formula.Formula` over the parameters, kept to evaluate per instance."""
    if isinstance(value, str):
        from rmms_cli.formats.formula import parse_formula

        try:
            formula = parse_formula(value, allow_params=params is not None, what=what)
        except RmmsInputError as exc:
            raise exc.with_context(ctx.source, path) from None
        unknown = sorted(formula.names - set(params or {}))
        if unknown:
            raise ctx.error(path, f"placeholder {{{unknown[0]}}} has no parameter (declared parameters: {', '.join(params or {}) or 'none'})")
        if params is not None and formula.names:
            return formula
        value = formula.evaluate()
    return ctx.number(value, path)


def parse_mass(ctx: SchemaContext, spec: dict, path: str, params: dict[str, float] | None = None) -> Any:
    """``mass`` (kg): None, a number, or (parametric modules) a formula over the parameters."""
    value = spec.get("mass")
    mpath = ctx.join(path, "mass")
    if value is None:
        return None
    mass = number_or_formula(ctx, value, mpath, params, "mass formula")
    if isinstance(mass, float) and not 0.0 <= mass <= MAX_MASS:
        raise ctx.error(mpath, f"expected a mass from 0 to {MAX_MASS:g} kg, got {value!r}")
    return mass


def parse_com(ctx: SchemaContext, spec: dict, path: str, params: dict[str, float] | None = None) -> tuple[Any, Any, Any] | None:
    """``com: [x, y, z]``, the centre of mass in the module's input frame, in the file's length unit: metres
    (floats), or for a parametric module formulas over its parameters giving the length unit."""
    value = spec.get("com")
    if value is None:
        return None
    cpath = ctx.join(path, "com")
    if not isinstance(value, list) or len(value) != 3:
        raise ctx.error(cpath, f"expected [x, y, z], the centre of mass in the module's input frame (length unit), got {ctx.describe(value)}")
    out = []
    for k, item in enumerate(value):
        x = number_or_formula(ctx, item, f"{cpath}[{k}]", params, "centre of mass formula")
        out.append(x * ctx.length_scale if isinstance(x, float) else x)
    x, y, z = out
    return (x, y, z)


def parse_inertia(ctx: SchemaContext, spec: dict, path: str) -> np.ndarray | None:
    """``inertia`` (kg·m² about the CoM, axes of the module's input frame): ``[ixx, iyy, izz, ixy, ixz, iyz]``
    or a mapping of those keys (the products ``ixy ixz iyz`` default to 0) -> the six numbers."""
    value = spec.get("inertia")
    if value is None:
        return None
    ipath = ctx.join(path, "inertia")
    if isinstance(value, dict):
        ctx.mapping(value, ipath, set(INERTIA_KEYS), "the inertia about the CoM, kg*m^2")
        for key in INERTIA_KEYS[:3]:
            ctx.require(value, key, ipath, "a principal moment, kg*m^2")
        return np.array([ctx.number(value.get(k, 0.0), ctx.join(ipath, k)) for k in INERTIA_KEYS])
    if not isinstance(value, list) or len(value) != 6:
        raise ctx.error(ipath, f"expected [ixx, iyy, izz, ixy, ixz, iyz] in kg*m^2 about the centre of mass (or a mapping of them), got {ctx.describe(value)}")
    return np.array([ctx.number(v, f"{ipath}[{k}]") for k, v in enumerate(value)])


def parse_inertial(ctx: SchemaContext, path: str, mass: float | None, com: Any, inertia: np.ndarray | None) -> Inertial | None:
    """The module's rigid body (SI) from its mass, CoM (default the input frame's origin) and inertia
    (default zero: a point mass); ``None`` without a mass. Raises naming the key that is wrong."""
    if mass is None:
        for key, value in (("com", com), ("inertia", inertia)):
            if value is not None:
                raise ctx.error(ctx.join(path, key), f"{'a centre of mass' if key == 'com' else 'an inertia'} needs the module's mass: give 'mass' (kg) too")
        return None
    try:
        return Inertial(mass, np.zeros(3) if com is None else np.array(com), np.zeros(6) if inertia is None else inertia)
    except RmmsInputError as exc:
        raise ctx.error(ctx.join(path, "inertia"), exc.message) from None


def parse_effort(ctx: SchemaContext, spec: dict, path: str) -> float | None:
    """``effort``: the joint's largest torque (N·m) or force (N), SI whatever the file's units."""
    if spec.get("effort") is None:
        return None
    epath = ctx.join(path, "effort")
    effort = ctx.number(spec["effort"], epath)
    if not 0 < effort <= MAX_EFFORT:
        raise ctx.error(epath, f"expected an effort limit > 0 of at most {MAX_EFFORT:g} (N*m for a revolute joint, N for a prismatic one), got {spec['effort']!r}")
    return effort


def parse_acceleration(ctx: SchemaContext, spec: dict, path: str, joint: str) -> float | None:
    """``acceleration``: the joint's largest acceleration, in the file's angle unit per s² (revolute; deg/s² under
    ``angle: deg``) or length unit per s² (prismatic) -> rad/s² or m/s²; None when absent."""
    if spec.get("acceleration") is None:
        return None
    apath = ctx.join(path, "acceleration")
    value = ctx.number(spec["acceleration"], apath) * (ctx.length_scale if joint == "prismatic" else ctx.angle_scale)
    if not 0 < value <= MAX_ACCELERATION:
        raise ctx.error(apath, f"expected an acceleration limit > 0 (per second squared) of at most {MAX_ACCELERATION:g} in SI, "
                               f"got {spec['acceleration']!r}")
    return value


def joint_physics(ctx: SchemaContext, spec: dict, path: str, joint: str) -> dict[str, Any]:
    """A joint's ``effort`` (:func:`parse_effort`) and ``acceleration`` (:func:`parse_acceleration`), as the keyword
    arguments of :class:`~rmms_cli.modular.assembly.JointModule`."""
    return {"effort": parse_effort(ctx, spec, path), "acceleration": parse_acceleration(ctx, spec, path, joint)}


def physics_items(module: Any, length_scale: float = 1.0, angle_scale: float = 1.0) -> list[str]:
    """The physics keys of a module as YAML ``key: value`` texts, in a file of those units (the inverse of the readers here).

    Parameters
    ----------
    module
        A :class:`~rmms_cli.modular.assembly.LinkModule` or :class:`~rmms_cli.modular.assembly.JointModule`.
    length_scale, angle_scale
        Metres and radians per unit of the file written: ``com`` is in its length unit and a
        revolute joint's ``velocity`` in its angle unit per second (a prismatic one's in its length
        unit per second), its ``acceleration`` per second squared; ``mass``, ``inertia`` and ``effort`` are SI
        in every file.

    Returns
    -------
    list of str
        ``mass``, ``com`` and ``inertia`` (about the CoM, input-frame axes) of the module's body, those
        of its parts it has (``mass`` alone for a point mass at the input origin), then ``effort`` and
        ``velocity`` and ``acceleration`` of a joint that has them; numbers as the shortest text that reads back.
    """
    from rmms_cli.formats.urdf import fmt_float

    out: list[str] = []
    body = module.inertial
    if body is not None:
        out.append(f"mass: {fmt_float(body.mass)}")
        if np.any(body.com != 0.0):
            out.append(f"com: [{', '.join(fmt_float(c / length_scale) for c in body.com)}]")
        I = body.inertia
        six = (I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2])
        if any(v != 0.0 for v in six):
            out.append(f"inertia: [{', '.join(fmt_float(v) for v in six)}]")
    elif module.mass is not None:
        out.append(f"mass: {fmt_float(module.mass)}")
    if getattr(module, "effort", None) is not None:
        out.append(f"effort: {fmt_float(module.effort)}")
    if getattr(module, "velocity", None) is not None:
        scale = length_scale if module.joint == "prismatic" else angle_scale
        out.append(f"velocity: {fmt_float(module.velocity / scale)}")
    if getattr(module, "acceleration", None) is not None:
        scale = length_scale if module.joint == "prismatic" else angle_scale
        out.append(f"acceleration: {fmt_float(module.acceleration / scale)}")
    return out


def plain_inertial(ctx: SchemaContext, spec: dict, path: str) -> Inertial | None:
    """The rigid body of a module without parameters (see :func:`parse_inertial`)."""
    return parse_inertial(ctx, path, parse_mass(ctx, spec, path), parse_com(ctx, spec, path), parse_inertia(ctx, spec, path))
