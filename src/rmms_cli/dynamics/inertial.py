"""The inertial of a rigid body: mass, centre of mass and rotational inertia about the centre of mass.

An :class:`Inertial` is expressed in one frame (a module's input frame, a DH
frame, the tool frame): its centre of mass ``com`` is a point of that frame and
its ``inertia`` is the 3x3 inertia matrix about the centre of mass, with axes
parallel to that frame's. The off-diagonal entries are those of the matrix,
``ixy = -∫ x y dm``, as in URDF's ``<inertia ixx ixy ixz iyy iyz izz>``,
Pinocchio's ``Inertia`` and HEBI's HRDF ``mass_offset``/``inertia``.

Every :class:`Inertial` is physically valid (:func:`inertia_defect`): its
mass is in [0, :data:`~rmms_cli.modular.assembly.MAX_MASS`] kg and its inertia
matrix is that of some distribution of non-negative mass: symmetric, with
principal moments λ1 ≤ λ2 ≤ λ3 that are non-negative and satisfy the triangle
inequality λ1 + λ2 ≥ λ3, within :data:`INERTIA_REL_TOL` of the trace (and :data:`INERTIA_ABS_TOL`). A body
of zero mass has zero inertia. The two operations keep these properties
exactly (up to rounding): :meth:`Inertial.transformed` (the same body seen from
another frame) and :meth:`Inertial.combined` (two bodies rigidly joined, by the
parallel-axis theorem).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from rmms_cli.errors import RmmsInputError
from rmms_cli.limits import MAX_ABS_VALUE
from rmms_cli.modular.assembly import MAX_MASS
from rmms_cli.modular.frozen import FrozenArrays
from rmms_cli.spatial import se3
from rmms_cli.typing import FloatArray

#: Tolerance of the validity checks (symmetry, principal moments ≥ 0, triangle inequality), as a fraction of
#: the trace of the inertia matrix: catalogs print inertias to six or seven significant digits, and a thin rod
#: (λ1 + λ2 = λ3 exactly) rounded there must still be accepted.
INERTIA_REL_TOL = 1e-6
#: Absolute floor of that tolerance, kg·m² (a gram at a micrometre is 1e-15; the smallest real part is far above).
INERTIA_ABS_TOL = 1e-15
#: Largest trace (kg·m²) of the inertia of a body of zero mass: it must be zero, up to rounding.
ZERO_MASS_INERTIA_TOL = 1e-12


def _matrix(inertia: ArrayLike) -> FloatArray:
    """(3, 3) from a (3, 3) matrix or the six numbers (ixx, iyy, izz, ixy, ixz, iyz); raises RmmsInputError."""
    a = np.asarray(inertia, dtype=float)
    if a.shape == (6,):
        ixx, iyy, izz, ixy, ixz, iyz = a.tolist()
        return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    if a.shape == (3, 3):
        return a
    raise RmmsInputError(f"an inertia is 6 numbers (ixx iyy izz ixy ixz iyz) or a 3x3 matrix, got shape {a.shape}")


def inertia_defect(mass: float, inertia: FloatArray) -> str | None:
    """Why ``inertia`` (3, 3, kg·m², about the CoM) is not that of a body of ``mass`` kg, or ``None`` when it is.

    Parameters
    ----------
    mass
        kg, already known to be finite and ≥ 0.
    inertia
        (3, 3) kg·m², finite.

    Returns
    -------
    str or None
        A phrase for a message (``"is not symmetric ..."``), or None for a valid inertia: symmetric,
        principal moments ≥ 0 and λ1 + λ2 ≥ λ3, each within :data:`INERTIA_REL_TOL` · trace +
        :data:`INERTIA_ABS_TOL`; zero
        (trace ≤ :data:`ZERO_MASS_INERTIA_TOL`) for zero mass.
    """
    trace = float(np.trace(inertia))
    tol = INERTIA_REL_TOL * abs(trace) + INERTIA_ABS_TOL
    asym = float(np.max(np.abs(inertia - inertia.T)))
    if asym > tol:
        return f"is not symmetric (|I - I^T| = {asym:.3g} kg*m^2)"
    lam = np.linalg.eigvalsh(0.5 * (inertia + inertia.T))  # ascending
    if lam[0] < -tol:
        return f"has a negative principal moment ({lam[0]:.6g} kg*m^2): it is not positive semi-definite"
    if lam[0] + lam[1] < lam[2] - tol:
        return (
            f"has principal moments {lam[0]:.6g}, {lam[1]:.6g}, {lam[2]:.6g} kg*m^2 that break the triangle "
            "inequality (the two smaller must add up to at least the largest)"
        )
    if mass == 0.0 and trace > ZERO_MASS_INERTIA_TOL:
        return f"is not zero (trace {trace:.3g} kg*m^2) for a body of zero mass"
    return None


@dataclass(frozen=True)
class Inertial(FrozenArrays):
    """The inertial of a rigid body in one frame (immutable: its arrays are read-only).

    Parameters
    ----------
    mass
        kg, in [0, :data:`~rmms_cli.modular.assembly.MAX_MASS`].
    com
        (3,) m: the centre of mass in the frame of the inertial. Default: the origin.
    inertia
        kg·m², about the centre of mass, axes of the frame: the six numbers
        ``(ixx, iyy, izz, ixy, ixz, iyz)`` or the symmetric (3, 3) matrix
        (stored as the matrix). Default: zero (a point mass).

    Raises
    ------
    RmmsInputError
        For a value that is not finite or over :data:`rmms_cli.limits.MAX_ABS_VALUE`, a mass outside
        [0, MAX_MASS] kg, or an inertia that no body has (see :func:`inertia_defect`).
        The message names the quantity; a caller adds the module and file with
        :meth:`RmmsInputError.with_context`.
    """

    mass: float
    com: FloatArray = field(default_factory=lambda: np.zeros(3))
    inertia: FloatArray = field(default_factory=lambda: np.zeros((3, 3)))

    _ARRAYS = (("com", float), ("inertia", float))

    def __post_init__(self) -> None:
        mass = self.mass
        if isinstance(mass, bool) or not isinstance(mass, (int, float, np.integer, np.floating)) or not math.isfinite(mass):
            raise RmmsInputError(f"mass must be a finite number of kg, got {mass!r}")
        if not 0.0 <= mass <= MAX_MASS:
            raise RmmsInputError(f"mass {mass:g} kg is outside 0 to {MAX_MASS:g} kg")
        com = np.asarray(self.com, dtype=float)
        if com.shape != (3,):
            raise RmmsInputError(f"a centre of mass is 3 numbers (x y z, m), got shape {com.shape}")
        inertia = _matrix(self.inertia)
        for what, value, unit in (("centre of mass", com, "m"), ("inertia", inertia, "kg*m^2")):
            if not np.all(np.isfinite(value)) or np.max(np.abs(value)) > MAX_ABS_VALUE:
                raise RmmsInputError(f"the {what} must be finite numbers of magnitude at most {MAX_ABS_VALUE:g} {unit}, got {value.tolist()}")
        problem = inertia_defect(float(mass), inertia)
        if problem:
            raise RmmsInputError(f"the inertia {np.round(inertia, 12).tolist()} {problem}")
        object.__setattr__(self, "mass", float(mass))
        object.__setattr__(self, "com", com)
        object.__setattr__(self, "inertia", 0.5 * (inertia + inertia.T))
        super().__post_init__()

    @property
    def six(self) -> tuple[float, float, float, float, float, float]:
        """The inertia about the CoM as ``(ixx, iyy, izz, ixy, ixz, iyz)``, kg·m² (matrix entries)."""
        m = self.inertia
        return (float(m[0, 0]), float(m[1, 1]), float(m[2, 2]), float(m[0, 1]), float(m[0, 2]), float(m[1, 2]))

    def transformed(self, a_T_b: ArrayLike) -> Inertial:
        """The same body expressed in frame ``a``, this inertial being in frame ``b``.

        Parameters
        ----------
        a_T_b
            (4, 4) rigid transform, metres: the pose of frame b (this inertial's frame) in frame a.

        Returns
        -------
        Inertial
            In frame a: ``com_a = R com_b + p`` and ``I_a = R I_b R^T`` (still about the CoM).

        Raises
        ------
        ValueError
            When ``a_T_b`` is not a rigid transform (:func:`rmms_cli.spatial.se3.rigid_defect`).
        """
        T = np.asarray(a_T_b, dtype=float)
        problem = se3.rigid_defect(T)
        if problem:
            raise ValueError(f"transformed: a_T_b is not a rigid transform: {problem}")
        R = T[:3, :3]
        return Inertial(self.mass, R @ self.com + T[:3, 3], R @ self.inertia @ R.T)

    def combined(self, other: Inertial) -> Inertial:
        """The two bodies rigidly joined (both inertials in the same frame): the parallel-axis theorem.

        Parameters
        ----------
        other
            A body in the same frame as this one.

        Returns
        -------
        Inertial
            Mass ``m = m1 + m2``, CoM ``c = (m1 c1 + m2 c2) / m`` and inertia
            ``Σ I_k + m_k (|d_k|² E - d_k d_kᵀ)`` about c with ``d_k = c_k - c``, in the same frame. Two
            bodies of zero mass give a body of zero mass at the midpoint of their CoMs.

        Raises
        ------
        RmmsInputError
            When the summed mass is over :data:`~rmms_cli.modular.assembly.MAX_MASS` kg.
        """
        return combine([self, other])


def combine(bodies: Sequence[Inertial]) -> Inertial:
    """Several bodies rigidly joined, all in one frame: :meth:`Inertial.combined` over a sequence.

    Parameters
    ----------
    bodies
        Inertials in one frame; none gives the zero body (mass 0 at the origin).

    Returns
    -------
    Inertial
        In the same frame, by the parallel-axis theorem about the combined CoM (one pass, so
        that the result does not depend on how the bodies are grouped beyond rounding).

    Raises
    ------
    RmmsInputError
        When the summed mass is over :data:`~rmms_cli.modular.assembly.MAX_MASS` kg.
    """
    if not bodies:
        return Inertial(0.0)
    masses = np.array([b.mass for b in bodies])
    coms = np.array([b.com for b in bodies])
    total = float(masses.sum())
    if total > MAX_MASS:
        raise RmmsInputError(f"the bodies joined weigh {total:g} kg, over {MAX_MASS:g} kg")
    com = (masses @ coms) / total if total > 0.0 else coms.mean(axis=0)
    d = coms - com
    shifts = masses[:, None, None] * (np.einsum("ki,ki->k", d, d)[:, None, None] * np.eye(3) - d[:, :, None] * d[:, None, :])
    inertia = np.sum([b.inertia for b in bodies], axis=0) + shifts.sum(axis=0)
    return Inertial(total, com, inertia)


def point_mass(mass: float, com: ArrayLike = (0.0, 0.0, 0.0)) -> Inertial:
    """A point mass (a payload): ``mass`` kg at ``com`` (3,) m, zero inertia about it.

    Raises
    ------
    RmmsInputError
        For a mass outside [0, MAX_MASS] kg or a CoM that is not 3 finite numbers.
    """
    return Inertial(mass, np.asarray(com, dtype=float))
