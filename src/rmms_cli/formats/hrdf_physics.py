"""The dynamic properties of HRDF elements: what an element's attributes make of its library body, and back.

HRDF 1.6.0 (HEBI's ``FORMAT.md``, "Offsetting and overwriting dynamic properties") gives every
built-in element (``<actuator>``, ``<bracket>``, ``<link>``, ``<end-effector>``) the library's mass,
centre of mass and inertia, which the file may change:

* override: ``mass`` (kg), ``com_trans`` (m) and ``com_rot`` (the CoM frame, in which the inertia is
  given), ``ixx iyy izz ixy ixz iyz`` (kg·m², about the CoM, axes of the CoM frame), each replacing
  the library's value;
* offset: ``mass_offset`` (kg) added to the library's mass, ``com_trans_offset`` (m) added to its CoM.

A ``<rigid-body>`` has the same override attributes, on the zero body (``mass`` is required); a
``Custom`` end effector's library body is the zero body too, a ``<joint>`` is massless. HEBI's library
bodies have their CoM frame parallel to the element's input frame (hebi-py 2.16.1 reports an identity
rotation for every one), so a library inertia is in input-frame axes, as rmms keeps every
:class:`~rmms_cli.dynamics.inertial.Inertial`. HRDF has no payload of its own: ``mass_offset`` on an
end effector adds to that element's mass at its CoM (hebi-py's ``get_payload`` stays 0), and an rmms
payload (``rmms torque --payload``) is not written to HRDF.

Everything here is in SI and in the element's input frame.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from rmms_cli.dynamics.inertial import Inertial
from rmms_cli.errors import RmmsInputError
from rmms_cli.formats.yaml_physics import INERTIA_KEYS
from rmms_cli.typing import FloatArray

#: The inertia attributes of HRDF, in the order of :data:`rmms_cli.formats.yaml_physics.INERTIA_KEYS`.
HRDF_INERTIA = INERTIA_KEYS
#: Largest difference (kg, m, kg·m²) between a module's body and its library body written as "the same".
SAME_TOL = 1e-12


def decimal_text(x: float) -> str:
    """Exact decimal text of a float (Python's shortest round-trip repr), ``0`` for |x| < 1e-15."""
    x = 0.0 if abs(x) < 1e-15 else float(x) + 0.0
    text = repr(x)
    return text[:-2] if text.endswith(".0") else text


def element_inertial(library: Inertial | None, dynamics: Mapping[str, Any]) -> Inertial | None:
    """The body of an element: its library body with the file's overrides and offsets applied.

    Parameters
    ----------
    library
        The library body (kg, m, kg·m² about the CoM, input-frame axes), or ``None`` when the
        library gives none (then only a file that gives ``mass`` makes a body).
    dynamics
        The attributes the file gives, parsed (SI): ``mass``, ``mass_offset`` (floats),
        ``com_trans``, ``com_trans_offset`` ((3,) m), ``com_rot`` ((3, 3)), ``inertia`` (a mapping
        of the given ``ixx`` ... ``iyz`` to floats). HRDF forbids ``mass`` with ``mass_offset`` and
        ``com_trans`` with ``com_trans_offset`` (the reader refuses those).

    Returns
    -------
    Inertial or None
        In the element's input frame: the inertia is rotated from the CoM frame (``com_rot``) to the
        input frame's axes. ``None`` when neither the library nor the file gives a mass.

    Raises
    ------
    RmmsInputError
        For a body that is not physical (a negative mass after the offset, an inertia that no
        distribution of mass has).
    """
    if not dynamics:
        return library
    base = library if library is not None else Inertial(0.0)
    if library is None and "mass" not in dynamics and "mass_offset" not in dynamics:
        return None  # a CoM or an inertia without a mass: no body
    mass = float(dynamics["mass"]) if "mass" in dynamics else base.mass + float(dynamics.get("mass_offset", 0.0))
    if mass < 0.0:
        raise RmmsInputError(f"the mass is {mass:g} kg after mass_offset={dynamics['mass_offset']:g}: expected at least 0")
    if "com_trans" in dynamics:
        com = np.asarray(dynamics["com_trans"], dtype=float)
    else:
        com = base.com + np.asarray(dynamics.get("com_trans_offset", np.zeros(3)), dtype=float)
    R = np.asarray(dynamics.get("com_rot", np.eye(3)), dtype=float)
    given = dynamics.get("inertia", {})
    if given or "com_rot" in dynamics:
        six = dict(zip(INERTIA_KEYS, _six(base.inertia)))  # the library inertia, in its CoM frame (parallel to the input frame)
        six.update({k: float(v) for k, v in given.items()})
        I_com = np.array([[six["ixx"], six["ixy"], six["ixz"]], [six["ixy"], six["iyy"], six["iyz"]], [six["ixz"], six["iyz"], six["izz"]]])
        inertia = R @ I_com @ R.T
    else:
        inertia = base.inertia
    if mass == 0.0 and not given:
        inertia = np.zeros((3, 3))  # a massless body has no inertia (HEBI's library zeroes it too)
    return Inertial(mass, com, inertia)


def module_body(module: Any) -> Inertial | None:
    """A module's body in its input frame: its ``inertial``, a point mass at the input origin for a ``mass`` alone, else ``None``."""
    if module.inertial is not None:
        return module.inertial
    return None if module.mass is None else Inertial(float(module.mass))


def _six(inertia: FloatArray) -> tuple[float, float, float, float, float, float]:
    I = np.asarray(inertia, dtype=float)
    return (float(I[0, 0]), float(I[1, 1]), float(I[2, 2]), float(I[0, 1]), float(I[0, 2]), float(I[1, 2]))


def _differs(a: FloatArray | float, b: FloatArray | float) -> bool:
    return bool(np.max(np.abs(np.asarray(a, dtype=float) - np.asarray(b, dtype=float))) > SAME_TOL)


def override_attributes(body: Inertial | None, library: Inertial | None) -> dict[str, str]:
    """The HRDF override attributes that turn an element's library body into ``body``.

    Parameters
    ----------
    body
        The module's body (input frame), or ``None`` (nothing to write: the library's body stays).
    library
        The element's library body, or ``None`` for none (then every part of ``body`` is written).

    Returns
    -------
    dict
        ``mass``, ``com_trans`` and the six ``i**`` (input-frame axes, so no ``com_rot``), each only
        where it differs from the library's by more than :data:`SAME_TOL`; empty when the bodies agree.
    """
    if body is None:
        return {}
    base = library if library is not None else Inertial(0.0)
    out: dict[str, str] = {}
    if library is None or _differs(body.mass, base.mass):
        out["mass"] = decimal_text(body.mass)
    if _differs(body.com, base.com) or (library is None and body.mass > 0.0):
        out["com_trans"] = " ".join(decimal_text(v) for v in body.com)
    if _differs(body.inertia, base.inertia):
        out.update({k: decimal_text(v) for k, v in zip(HRDF_INERTIA, _six(body.inertia))})
    return out


def rigid_body_attributes(body: Inertial | None) -> dict[str, str]:
    """``mass`` (always: HRDF requires it), ``com_trans`` and ``i**`` where not zero, of a ``<rigid-body>``."""
    if body is None:
        return {"mass": "0"}
    out = {"mass": decimal_text(body.mass)}
    if np.any(body.com != 0.0):
        out["com_trans"] = " ".join(decimal_text(v) for v in body.com)
    six = _six(body.inertia)
    if any(v != 0.0 for v in six):
        out.update({k: decimal_text(v) for k, v in zip(HRDF_INERTIA, six)})
    return out


__all__ = ["HRDF_INERTIA", "SAME_TOL", "decimal_text", "element_inertial", "module_body", "override_attributes", "rigid_body_attributes"]
