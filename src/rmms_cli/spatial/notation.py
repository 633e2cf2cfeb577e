"""Parsing of the transform notation used in catalogs and assemblies.

A transform is one of

* a string of primitives applied left to right, ``Trans(x,y,z)`` and
  ``Rot(axis,angle)`` with axis ``x``, ``y`` or ``z``, separated by white
  space or ``*``; the empty string or ``I`` is the identity;
* ``{matrix: [[...4x4...]]}``, a rigid homogeneous transform;
* ``{xyz: [x, y, z], rpy: [r, p, y]}`` with URDF's ``R = Rz(y) Ry(p) Rx(r)``.

Lengths are in the file's length unit and angles in its angle unit; the result
is SI (metres, radians).

Parametric modules write ``{name}`` where a number may stand in a string
(``Trans({extension}, 0, 0) Rot(x, {twist})``): the placeholder takes the unit
of its place (a length inside ``Trans``, an angle inside ``Rot``) and the same
validation as a literal. :func:`compile_transform_string` turns a string into
a :class:`CompiledTransform` once (literals in SI, constant runs multiplied
out), which :meth:`CompiledTransform.evaluate` then evaluates for any SI
parameter values cheaply.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from rmms_cli.errors import RmmsInputError
from rmms_cli.limits import MAX_ABS_VALUE
from rmms_cli.spatial import se3

_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
#: A parameter name: a letter or underscore, then letters, digits or underscores.
PARAM_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_VALUE = rf"(?:{_NUMBER}|\{{\s*[A-Za-z_][A-Za-z0-9_]*\s*\}})"
_PLACEHOLDER = re.compile(r"\{\s*([A-Za-z_][A-Za-z0-9_]*)\s*\}")
_TRANS = re.compile(rf"Trans\(\s*({_VALUE})\s*,\s*({_VALUE})\s*,\s*({_VALUE})\s*\)")
_ROT = re.compile(rf"Rot\(\s*([xyzXYZ])\s*,\s*({_VALUE})\s*\)")
_SEPARATOR = re.compile(r"[\s*]+")
_IDENTITY = re.compile(r"I\b")

#: Largest magnitude accepted for any length or angle in a transform (in file units); see :mod:`rmms_cli.limits`.
MAX_ABS_VALUE = MAX_ABS_VALUE


def _finite(value: float, what: str) -> float:
    if not math.isfinite(value) or abs(value) > MAX_ABS_VALUE:
        raise RmmsInputError(f"{what} must be a finite number of magnitude at most {MAX_ABS_VALUE:g}, got {value!r}")
    return value


ParamKind = Literal["length", "angle"]


@dataclass(frozen=True)
class CompiledTransform:
    """A transform string compiled once: constant (4, 4) factors and parametric primitives, in order.

    Attributes
    ----------
    factors
        Each item is a constant (4, 4) SI transform, or ``("trans", (a, b, c))`` with
        each of a, b, c a float (metres) or a parameter name, or ``("rot", axis, a)``
        with a a float (radians) or a parameter name.
    params
        Parameter name -> its kind (``"length"`` inside ``Trans``, ``"angle"`` inside ``Rot``).
    """

    factors: tuple[Any, ...]
    params: Mapping[str, ParamKind]

    def evaluate(self, values: Mapping[str, float] | None = None) -> np.ndarray:
        """The (4, 4) SI transform for SI parameter values (metres, radians).

        Raises
        ------
        KeyError
            When a parameter of the string has no value (callers check the names first).
        """
        known: Mapping[str, float] = {} if values is None else values
        T = np.eye(4)
        for f in self.factors:
            if isinstance(f, np.ndarray):
                T = T @ f
            elif f[0] == "trans":
                x, y, z = (v if isinstance(v, float) else float(known[v]) for v in f[1])
                T = T @ se3.trans(x, y, z)
            else:
                a = f[2] if isinstance(f[2], float) else float(known[f[2]])
                T = T @ se3.rot(f[1], a)
        return T


def placeholders(text: str) -> list[str]:
    """The parameter names of the ``{name}`` placeholders in ``text``, in order of appearance."""
    return _PLACEHOLDER.findall(text)


def compile_transform_string(text: str, length_scale: float = 1.0, angle_scale: float = math.pi / 180) -> CompiledTransform:
    """Compile ``"Trans(0,0,{h}) Rot(x,-90)"`` once; see :class:`CompiledTransform`.

    Literals are validated (finite, magnitude at most :data:`MAX_ABS_VALUE` in file
    units) and converted to SI here; consecutive constant primitives are multiplied out.

    Raises
    ------
    RmmsInputError
        When the string does not parse (the message shows where), for a bad
        literal, or for a parameter used both as a length and as an angle.
    """
    factors: list[Any] = []
    kinds: dict[str, ParamKind] = {}
    const: np.ndarray | None = None

    def value(token: str, kind: ParamKind, what: str) -> float | str:
        if token.startswith("{"):
            name = token[1:-1].strip()
            if kinds.setdefault(name, kind) != kind:
                raise RmmsInputError(f"parameter {{{name}}} is used both as a length (in Trans) and as an angle (in Rot)")
            return name
        return _finite(float(token), what) * (length_scale if kind == "length" else angle_scale)

    def push(M: np.ndarray) -> None:
        nonlocal const
        const = M if const is None else const @ M

    pos = 0
    n = len(text)
    while True:
        m = _SEPARATOR.match(text, pos)
        if m:
            pos = m.end()
        if pos >= n:
            break
        if m := _TRANS.match(text, pos):
            args = tuple(value(g, "length", "a Trans() component") for g in m.groups())
            x, y, z = args
            if isinstance(x, float) and isinstance(y, float) and isinstance(z, float):
                push(se3.trans(x, y, z))
            else:
                if const is not None:
                    factors.append(const)
                    const = None
                factors.append(("trans", args))
        elif m := _ROT.match(text, pos):
            angle = value(m.group(2), "angle", "a Rot() angle")
            if isinstance(angle, float):
                push(se3.rot(m.group(1).lower(), angle))
            else:
                if const is not None:
                    factors.append(const)
                    const = None
                factors.append(("rot", m.group(1).lower(), angle))
        elif m := _IDENTITY.match(text, pos):
            pass
        else:
            snippet = text[pos : pos + 20]
            raise RmmsInputError(
                f"cannot parse transform {_shown(text)} at character {pos + 1} ({snippet!r}): "
                "expected Trans(x,y,z), Rot(x|y|z,angle) or I"
            )
        pos = m.end()
    if const is not None:
        factors.append(const)
    return CompiledTransform(factors=tuple(factors), params=kinds)


def parse_transform_string(
    text: str,
    length_scale: float = 1.0,
    angle_scale: float = math.pi / 180,
    params: Mapping[str, float] | None = None,
) -> np.ndarray:
    """Parse ``"Trans(0,0,0.05) Rot(x,-90)"`` into a (4, 4) transform.

    Parameters
    ----------
    text
        The primitives, applied left to right (the result is their product).
    length_scale
        Metres per file length unit (1 for m, 1e-3 for mm).
    angle_scale
        Radians per file angle unit (pi/180 for deg, 1 for rad).
    params
        Values of the ``{name}`` placeholders, in file units (a length inside
        ``Trans``, an angle inside ``Rot``).

    Raises
    ------
    RmmsInputError
        When the string does not parse (the message shows where), or for a
        placeholder without a value.
    """
    compiled = compile_transform_string(text, length_scale, angle_scale)
    return compiled.evaluate(_si_values(compiled, params or {}, length_scale, angle_scale))


def _si_values(compiled: CompiledTransform, params: Mapping[str, float], length_scale: float, angle_scale: float) -> dict[str, float]:
    out = {}
    for name, kind in compiled.params.items():
        if name not in params:
            known = ", ".join(sorted(params)) or "none"
            raise RmmsInputError(f"placeholder {{{name}}} has no parameter (declared parameters: {known})")
        v = _finite(float(params[name]), f"parameter {name}")
        out[name] = v * (length_scale if kind == "length" else angle_scale)
    return out


def _axis_detail(M: np.ndarray) -> str:
    """Which axis (column of the rotation block) of a (4, 4) matrix is not a unit vector, if any."""
    norms = np.linalg.norm(M[:3, :3], axis=0)
    bad = np.flatnonzero(np.abs(norms - 1.0) > se3.RIGID_TOL)
    if bad.size == 0:
        return ""
    k = int(bad[-1]) if abs(norms[2] - 1.0) > se3.RIGID_TOL else int(bad[0])
    return f"; its {'xyz'[k]} axis (column {k + 1}) has length {norms[k]:.3g}, expected a unit vector"


def _short(value: Any, limit: int = 60) -> str:
    """repr of a value, cut to ``limit`` characters (error messages stay one short line)."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _shown(text: str, limit: int = 60) -> str:
    """A transform string as quoted in a message: cut to ``limit`` characters, then repr."""
    return repr(text if len(text) <= limit else text[: limit - 3] + "...")


def _number_list(value: Any, length: int, what: str) -> list[float]:
    if not isinstance(value, (list, tuple)) or len(value) != length:
        raise RmmsInputError(f"{what} must be a list of {length} numbers, got {_short(value)}")
    out = []
    for k, v in enumerate(value):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise RmmsInputError(f"{what} value {k + 1} must be a number, got {_short(v)}")
        try:
            x = float(v)
        except OverflowError:
            x = math.inf
        out.append(_finite(x, f"{what} value {k + 1}"))
    return out


def parse_transform(
    value: Any,
    length_scale: float = 1.0,
    angle_scale: float = math.pi / 180,
    params: Mapping[str, float] | None = None,
) -> np.ndarray:
    """Parse any of the three transform forms (string, ``matrix``, ``xyz``/``rpy``) into SI (4, 4).

    ``None`` is the identity. Matrix translations are scaled by ``length_scale``;
    the matrix must be rigid (see :func:`rmms_cli.spatial.se3.rigid_defect`). ``params``
    gives the ``{name}`` placeholders of a string form (file units).
    """
    if value is None:
        return np.eye(4)
    if isinstance(value, str):
        return parse_transform_string(value, length_scale, angle_scale, params)
    if isinstance(value, dict):
        keys = set(value)
        if keys == {"matrix"}:
            rows = value["matrix"]
            if not isinstance(rows, (list, tuple)) or len(rows) != 4:
                raise RmmsInputError(f"matrix must be a list of 4 rows of 4 numbers, got {_short(rows)}")
            M = np.array([_number_list(r, 4, f"matrix row {i + 1}") for i, r in enumerate(rows)])
            defect = se3.rigid_defect(M)
            if defect:
                raise RmmsInputError(f"matrix is not a rigid transform: {defect}{_axis_detail(M)}")
            M = se3.orthonormalize(M)
            M[:3, 3] *= length_scale
            return M
        if keys and keys <= {"xyz", "rpy"}:
            xyz = _number_list(value.get("xyz", [0, 0, 0]), 3, "xyz")
            rpy = _number_list(value.get("rpy", [0, 0, 0]), 3, "rpy")
            return se3.pose_from_xyz_rpy(np.array(xyz) * length_scale, np.array(rpy) * angle_scale)
        raise RmmsInputError(
            f"a transform mapping must have the key 'matrix', or 'xyz' and/or 'rpy'; got keys {sorted(map(str, keys))}"
        )
    raise RmmsInputError(
        f"a transform must be a string like 'Trans(0,0,0.1) Rot(x,90)', or a mapping with 'matrix' or 'xyz'/'rpy'; "
        f"got {type(value).__name__} {_short(value)}"
    )
