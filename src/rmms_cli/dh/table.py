"""Denavit-Hartenberg tables (standard and modified) and their A matrices.

Standard DH (the paper, section 2): the pose of DH frame i in frame i-1 is

    A_i = Rot(z, θ_i) · Trans(0, 0, d_i) · Trans(a_i, 0, 0) · Rot(x, α_i).

For a revolute joint θ_i = q_i + β_i (``theta`` holds β_i); for a prismatic
joint d_i = q_i + d_offset (``d`` holds the offset) and θ_i is constant.
The full pose is ``world_T_tool(q) = base · A_1(q_1) ⋯ A_N(q_N) · tool``.

Modified (Craig) DH: ``Rot(x, α_{i-1}) · Trans(a_{i-1}, 0, 0) · Rot(z, θ_i) · Trans(0, 0, d_i)``.
"""

from __future__ import annotations

import functools
from collections.abc import Hashable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rmms_cli.modular.frozen import FrozenArrays
from rmms_cli.spatial import se3
from rmms_cli.typing import FloatArray

#: Entries of :attr:`DHTable.derived` beyond which its users compute a value again instead of keeping it
#: (one per task, say: a program that tries thousands of task masks on one table does not grow it without end).
MAX_DERIVED = 256


@dataclass(frozen=True)
class DHTable(FrozenArrays):
    """A DH table with its constant base and tool transforms (SI units).

    Immutable: the arrays are read-only (writing into one raises ``ValueError``);
    ``dataclasses.replace(dh, a=new_a)`` makes a changed table. What the layers
    above compute from a table once (FK constants, the IK kernel's packing) is
    kept in :attr:`derived`, on the table itself, so it cannot outlive or
    disagree with it.

    Attributes
    ----------
    name
        Name of the arm.
    prismatic
        (N,) True where joint i is prismatic.
    theta, d, a, alpha
        (N,) the DH parameters at q = 0 (radians, metres, metres, radians).
    base
        world_T_dh0, (4, 4).
    tool
        dhN_T_tool, (4, 4).
    limits
        (N, 2) joint limits in rad or m; ``-inf``/``inf`` where there is none.
    convention
        ``"standard"`` or ``"modified"``. For a modified table ``a`` and
        ``alpha`` at row i hold a_{i-1} and α_{i-1}.
    cases
        Per row, the geometric case the generator found between axis i and
        axis i+1 (``skew``, ``intersecting``, ``parallel``, ``coincident``,
        ``tool`` for the last row); empty for tables from elsewhere.
    """

    name: str
    prismatic: NDArray[np.bool_]
    theta: FloatArray
    d: FloatArray
    a: FloatArray
    alpha: FloatArray
    base: FloatArray
    tool: FloatArray
    limits: FloatArray
    convention: str = "standard"
    cases: tuple[str, ...] = ()

    _ARRAYS = (("prismatic", bool), ("theta", float), ("d", float), ("a", float), ("alpha", float), ("base", float),
               ("tool", float), ("limits", float))

    @functools.cached_property
    def derived(self) -> dict[Hashable, object]:
        """Values computed from this table, each once, by the modules that use them (key: the module's own).

        Empty for a new table (a :func:`dataclasses.replace` or an unpickled
        copy starts again). The values depend on the table only (its arrays are
        read-only), so they stay valid as long as the table lives. Users add
        no entry once it holds :data:`MAX_DERIVED`.
        """
        return {}

    @property
    def n_joints(self) -> int:
        return int(self.prismatic.shape[0])

    def joint_types(self) -> list[str]:
        return ["prismatic" if p else "revolute" for p in self.prismatic]

    def variables(self, q: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """The DH θ and d at joint values q (..., N): returns two (..., N) arrays."""
        q = np.asarray(q, dtype=float)
        theta = self.theta + np.where(self.prismatic, 0.0, q)
        d = self.d + np.where(self.prismatic, q, 0.0)
        return theta, d

    def length_scale(self) -> float:
        """Largest |a_i|, |d_i| (metres), the paper's scale for the 'scaled arm'; 1.0 if all are zero."""
        m = float(np.max(np.abs(np.concatenate([self.a, self.d])), initial=0.0))
        return m if m > 0 else 1.0


_SCALARS = (float, np.float64)


def dh_matrices(theta: ArrayLike, d: ArrayLike, a: ArrayLike, alpha: ArrayLike) -> FloatArray:
    """Standard DH A matrices, broadcast over any shape (...,) -> (..., 4, 4)."""
    if all(type(x) in _SCALARS for x in (theta, d, a, alpha)):
        # One matrix (DH generation, row by row): the same arithmetic without the broadcasting overhead.
        ct, st = np.cos(theta), np.sin(theta)
        ca, sa = np.cos(alpha), np.sin(alpha)
        return np.array(
            [
                [ct, -st * ca, st * sa, a * ct],
                [st, ct * ca, -ct * sa, a * st],
                [0.0, sa, ca, d],
                [0.0, 0.0, 0.0, 1.0],
            ],
            dtype=float,
        )
    theta, d, a, alpha = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (theta, d, a, alpha)))
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(alpha), np.sin(alpha)
    A = np.zeros(theta.shape + (4, 4))
    A[..., 0, 0] = ct
    A[..., 0, 1] = -st * ca
    A[..., 0, 2] = st * sa
    A[..., 0, 3] = a * ct
    A[..., 1, 0] = st
    A[..., 1, 1] = ct * ca
    A[..., 1, 2] = -ct * sa
    A[..., 1, 3] = a * st
    A[..., 2, 1] = sa
    A[..., 2, 2] = ca
    A[..., 2, 3] = d
    A[..., 3, 3] = 1.0
    return A


def modified_dh_matrices(theta: ArrayLike, d: ArrayLike, a_prev: ArrayLike, alpha_prev: ArrayLike) -> FloatArray:
    """Modified (Craig) DH matrices ``Rx(α_{i-1}) Tx(a_{i-1}) Rz(θ_i) Tz(d_i)``, (...,) -> (..., 4, 4)."""
    theta, d, a, alpha = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (theta, d, a_prev, alpha_prev)))
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(alpha), np.sin(alpha)
    A = np.zeros(theta.shape + (4, 4))
    A[..., 0, 0] = ct
    A[..., 0, 1] = -st
    A[..., 0, 3] = a
    A[..., 1, 0] = st * ca
    A[..., 1, 1] = ct * ca
    A[..., 1, 2] = -sa
    A[..., 1, 3] = -sa * d
    A[..., 2, 0] = st * sa
    A[..., 2, 1] = ct * sa
    A[..., 2, 2] = ca
    A[..., 2, 3] = ca * d
    A[..., 3, 3] = 1.0
    return A


def to_modified(dh: DHTable) -> DHTable:
    """The equivalent modified (Craig) table of a standard one.

    Regrouping ``Rz Tz Tx Rx`` products gives row i of the modified table as
    (θ_i, d_i, a_{i-1}, α_{i-1}) with a_0 = α_0 = 0; the last ``Tx(a_N) Rx(α_N)``
    moves into the tool transform. Base and joint variables are unchanged.
    """
    if dh.convention != "standard":
        raise ValueError(f"expected a standard DH table, got convention {dh.convention!r}")
    a_prev = np.concatenate([[0.0], dh.a[:-1]])
    alpha_prev = np.concatenate([[0.0], dh.alpha[:-1]])
    if dh.n_joints:
        tail = se3.trans(dh.a[-1], 0.0, 0.0) @ se3.rot("x", dh.alpha[-1])
    else:
        tail = np.eye(4)
    return DHTable(
        name=dh.name,
        prismatic=dh.prismatic,
        theta=dh.theta,
        d=dh.d,
        a=a_prev,
        alpha=alpha_prev,
        base=dh.base,
        tool=tail @ dh.tool,
        limits=dh.limits,
        convention="modified",
        cases=dh.cases,
    )
