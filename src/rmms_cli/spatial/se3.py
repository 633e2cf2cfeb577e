"""SE(3) helpers over plain numpy arrays.

Every function works on homogeneous transforms of shape ``(..., 4, 4)`` or
rotation matrices of shape ``(..., 3, 3)``; angles are radians and lengths
metres. Names follow the convention ``a_T_b``: the pose of frame ``b``
expressed in frame ``a`` (it maps coordinates in ``b`` to coordinates in ``a``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rmms_cli.typing import FloatArray

#: Tolerance on ``R^T R - I`` and ``det R - 1`` for a matrix to count as a rotation.
RIGID_TOL = 1e-6


def trans(x: float, y: float, z: float) -> FloatArray:
    """Pure translation ``Trans(x, y, z)``, metres -> (4, 4)."""
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def rot(axis: str, angle: float) -> FloatArray:
    """Pure rotation ``Rot(axis, angle)`` about ``x``, ``y`` or ``z``, radians -> (4, 4)."""
    c, s = np.cos(angle), np.sin(angle)
    # Quarter turns give exact zeros, so that Rot(x, 90) is exactly a permutation.
    c = 0.0 if abs(c) < 1e-15 else c
    s = 0.0 if abs(s) < 1e-15 else s
    T = np.eye(4)
    i, j = {"x": (1, 2), "y": (2, 0), "z": (0, 1)}[axis]
    T[i, i] = c
    T[j, j] = c
    T[i, j] = -s
    T[j, i] = s
    return T


def rot_z_batch(angle: ArrayLike) -> FloatArray:
    """``Rot(z, angle)`` for an array of angles (...,) -> (..., 4, 4)."""
    angle = np.asarray(angle, dtype=float)
    T = np.zeros(angle.shape + (4, 4))
    c, s = np.cos(angle), np.sin(angle)
    T[..., 0, 0] = c
    T[..., 0, 1] = -s
    T[..., 1, 0] = s
    T[..., 1, 1] = c
    T[..., 2, 2] = 1.0
    T[..., 3, 3] = 1.0
    return T


def trans_z_batch(dz: ArrayLike) -> FloatArray:
    """``Trans(0, 0, dz)`` for an array of offsets (...,) in metres -> (..., 4, 4)."""
    dz = np.asarray(dz, dtype=float)
    T = np.broadcast_to(np.eye(4), dz.shape + (4, 4)).copy()
    T[..., 2, 3] = dz
    return T


def inv(a_T_b: ArrayLike) -> FloatArray:
    """Inverse of rigid transforms (..., 4, 4), using ``R^T`` instead of a general inverse."""
    a_T_b = np.asarray(a_T_b, dtype=float)
    R = a_T_b[..., :3, :3]
    p = a_T_b[..., :3, 3]
    out = np.zeros_like(a_T_b)
    Rt = np.swapaxes(R, -1, -2)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, p)
    out[..., 3, 3] = 1.0
    return out


def rpy_to_matrix(roll: float, pitch: float, yaw: float) -> FloatArray:
    """URDF roll-pitch-yaw to rotation: ``R = Rz(yaw) Ry(pitch) Rx(roll)``, radians -> (3, 3)."""
    return (rot("z", yaw) @ rot("y", pitch) @ rot("x", roll))[:3, :3]


def rpy_to_matrix_batch(rpy: ArrayLike) -> FloatArray:
    """Vectorized :func:`rpy_to_matrix`: (..., 3) radians -> (..., 3, 3)."""
    rpy = np.asarray(rpy, dtype=float)
    cr, sr = np.cos(rpy[..., 0]), np.sin(rpy[..., 0])
    cp, sp = np.cos(rpy[..., 1]), np.sin(rpy[..., 1])
    cy, sy = np.cos(rpy[..., 2]), np.sin(rpy[..., 2])
    R = np.empty(rpy.shape[:-1] + (3, 3))
    R[..., 0, 0] = cy * cp
    R[..., 0, 1] = cy * sp * sr - sy * cr
    R[..., 0, 2] = cy * sp * cr + sy * sr
    R[..., 1, 0] = sy * cp
    R[..., 1, 1] = sy * sp * sr + cy * cr
    R[..., 1, 2] = sy * sp * cr - cy * sr
    R[..., 2, 0] = -sp
    R[..., 2, 1] = cp * sr
    R[..., 2, 2] = cp * cr
    return R


def matrix_to_rpy(R: ArrayLike) -> FloatArray:
    """Inverse of :func:`rpy_to_matrix`: (..., 3, 3) -> (..., 3) as (roll, pitch, yaw), radians.

    Pitch is in [-pi/2, pi/2]. At pitch = +-pi/2 (gimbal lock) roll is set to 0
    and the whole rotation about the vertical goes into yaw.
    """
    R = np.asarray(R, dtype=float)
    pitch = np.arctan2(-R[..., 2, 0], np.hypot(R[..., 0, 0], R[..., 1, 0]))
    gimbal = np.hypot(R[..., 0, 0], R[..., 1, 0]) < 1e-12
    roll = np.where(gimbal, 0.0, np.arctan2(R[..., 2, 1], R[..., 2, 2]))
    yaw = np.where(
        gimbal,
        np.arctan2(-R[..., 0, 1], R[..., 1, 1]),
        np.arctan2(R[..., 1, 0], R[..., 0, 0]),
    )
    return np.stack([roll, pitch, yaw], axis=-1)


def matrix_to_quaternion(R: ArrayLike) -> FloatArray:
    """Rotations -> unit quaternions ``[w, x, y, z]`` with ``w >= 0``.

    Parameters
    ----------
    R : array_like, shape (..., 3, 3)
        Rotation matrices; one (3, 3) or a batch.

    Returns
    -------
    ndarray, shape (..., 4)
        Shepperd's method: each quaternion is computed from the pivot with the largest of
        (w, x, y, z) for accuracy, then normalized; the sign makes ``w >= 0``.
    """
    R = np.asarray(R, dtype=float)
    M = R.reshape(-1, 3, 3)
    tr = np.trace(M, axis1=1, axis2=2)
    r00, r11, r22 = M[:, 0, 0], M[:, 1, 1], M[:, 2, 2]
    d21, d02, d10 = M[:, 2, 1] - M[:, 1, 2], M[:, 0, 2] - M[:, 2, 0], M[:, 1, 0] - M[:, 0, 1]
    s01, s02, s12 = M[:, 0, 1] + M[:, 1, 0], M[:, 0, 2] + M[:, 2, 0], M[:, 1, 2] + M[:, 2, 1]
    k = np.argmax(np.stack([tr, r00, r11, r22], axis=1), axis=1)
    pivot = np.choose(k, [1.0 + tr, 1.0 + r00 - r11 - r22, 1.0 + r11 - r00 - r22, 1.0 + r22 - r00 - r11])
    s = 2.0 * np.sqrt(np.maximum(pivot, 1e-300))
    candidates = np.stack(
        [
            np.stack([0.25 * s, d21 / s, d02 / s, d10 / s], axis=1),
            np.stack([d21 / s, 0.25 * s, s01 / s, s02 / s], axis=1),
            np.stack([d02 / s, s01 / s, 0.25 * s, s12 / s], axis=1),
            np.stack([d10 / s, s02 / s, s12 / s, 0.25 * s], axis=1),
        ],
        axis=0,
    )
    q = candidates[k, np.arange(M.shape[0])]
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q = np.where(q[:, :1] < 0, -q, q)
    return q.reshape(R.shape[:-2] + (4,))


def quaternion_to_matrix(quat: ArrayLike) -> FloatArray:
    """Unit quaternion ``[w, x, y, z]`` -> rotation (3, 3)."""
    w, x, y, z = np.asarray(quat, dtype=float) / np.linalg.norm(quat)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def pose_from_xyz_rpy(xyz: ArrayLike, rpy: ArrayLike) -> FloatArray:
    """Pose (4, 4) from a position (3,) in metres and URDF roll-pitch-yaw (3,) in radians.

    The rotation is the product :func:`rpy_to_matrix` (quarter turns exact); for a batch of
    poses see :func:`poses_from_xyz_rpy`.
    """
    T = np.eye(4)
    T[:3, :3] = rpy_to_matrix(*np.asarray(rpy, dtype=float))
    T[:3, 3] = np.asarray(xyz, dtype=float)
    return T


def poses_from_xyz_rpy(values: ArrayLike) -> FloatArray:
    """Poses from rows ``x, y, z, roll, pitch, yaw``: (..., 6) metres and radians -> (..., 4, 4).

    Each rotation is :func:`rpy_to_matrix_batch` of the angles (URDF ``R = Rz(yaw) Ry(pitch) Rx(roll)``);
    the position and the rotation are expressed in the frame the rows are given in.
    """
    values = np.asarray(values, dtype=float)
    T = np.zeros(values.shape[:-1] + (4, 4))
    T[..., :3, :3] = rpy_to_matrix_batch(values[..., 3:6])
    T[..., :3, 3] = values[..., :3]
    T[..., 3, 3] = 1.0
    return T


def xyz_rpy_from_poses(T: ArrayLike) -> FloatArray:
    """Inverse of :func:`poses_from_xyz_rpy`: (..., 4, 4) -> (..., 6) as ``x, y, z`` (m), roll, pitch, yaw (rad).

    The angles are :func:`matrix_to_rpy` of the rotation blocks (pitch in [-pi/2, pi/2]).
    """
    T = np.asarray(T, dtype=float)
    return np.concatenate([T[..., :3, 3], matrix_to_rpy(T[..., :3, :3])], axis=-1)


# ----------------------------------------------------------------------------------------------
# The rigidity screen and the projection onto SO(3), each written once for one matrix and batches.
#
# The screen's arithmetic (_rotation_terms, _rigid_terms) is duck-typed: it runs on the Python floats
# of one matrix (``T.tolist()``: for one matrix far cheaper than numpy calls) and on the component
# arrays of a batch (_components), the same operations in the same order either way.

#: The rows of one matrix as nested Python floats, or of a batch as component arrays (duck-typed).
Rows = Any
#: A term of the screen: a Python float (one matrix) or an array over the batch.
Term = Any


def _rotation_terms(rows: Rows) -> tuple[tuple[Term, ...], Term]:
    """The six distinct elements of ``R^T R - I`` and ``det R``, from the first three rows of R (or of a pose).

    The elements are the three column norms squared minus 1, then the dot products of columns
    0·1, 0·2 and 1·2; ``det R`` is the cofactor expansion along the first row.
    """
    r0, r1, r2 = rows[0], rows[1], rows[2]
    a, b, c, d, e, f, g, h, i = r0[0], r0[1], r0[2], r1[0], r1[1], r1[2], r2[0], r2[1], r2[2]
    ortho = (
        a * a + d * d + g * g - 1.0,
        b * b + e * e + h * h - 1.0,
        c * c + f * f + i * i - 1.0,
        a * b + d * e + g * h,
        a * c + d * f + g * i,
        b * c + e * f + h * i,
    )
    return ortho, a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)


def _rigid_terms(rows: Rows) -> tuple[tuple[Term, ...], tuple[Term, ...], Term, Term]:
    """What the rigidity screen compares with its tolerance, from the four rows of a pose (or of poses).

    Returns ``(last, ortho, det, translation)``: the four elements of ``T[3] - (0, 0, 0, 1)``, the
    elements and the determinant of :func:`_rotation_terms`, and ``0 x + 0 y + 0 z`` of the
    position (0 when it is finite, NaN when it is not).
    """
    ortho, det = _rotation_terms(rows)
    last = rows[3]
    return (last[0], last[1], last[2], last[3] - 1.0), ortho, det, 0.0 * rows[0][3] + 0.0 * rows[1][3] + 0.0 * rows[2][3]


def _all_within(terms: Sequence[Term], tol: float) -> Term:
    """``|t| <= tol`` for every term: one bool (floats) or one bool array; False where a term is NaN."""
    ok = abs(terms[0]) <= tol
    for t in terms[1:]:
        ok = ok & (abs(t) <= tol)
    return ok


def _rigid_ok(rows: Rows, tol: float) -> Term:
    """True where the pose(s) of ``rows`` pass the rigidity screen (see :func:`rigid_defects`)."""
    last, ortho, det, translation = _rigid_terms(rows)
    return _all_within((*last, *ortho, det - 1.0), tol) & (translation == 0.0)


def _components(M: FloatArray) -> FloatArray:
    """The elements of matrices (..., r, c) as an (r, c, ...) array (rows, then elements, then the batch)."""
    return np.moveaxis(M, (-2, -1), (0, 1))


def _screen(M: FloatArray, test: Callable[[Rows, float], Term], tol: float) -> NDArray[np.bool_]:
    """``test(rows, tol)`` for every matrix of a batch M (..., r, c) -> (...) bool (a batch of one on Python floats)."""
    if M.shape[-2] * M.shape[-1] == M.size:  # one matrix in a batch of one
        return np.full(M.shape[:-2], bool(test(M.reshape(M.shape[-2:]).tolist(), tol)))
    with np.errstate(invalid="ignore", over="ignore"):  # a non-finite element gives NaN terms: refused, no warning
        return np.asarray(test(_components(M), tol), dtype=bool)


def _orthonormal_ok(rows: Rows, tol: float) -> Term:
    """True where the rotation(s) of ``rows`` are orthonormal within tol (see :func:`orthonormal`)."""
    return _all_within(_rotation_terms(rows)[0], tol)


def rigid_defects(T: ArrayLike, tol: float = RIGID_TOL) -> NDArray[np.bool_] | np.bool_:
    """The rigidity screen: which matrices are **not** rigid transforms (a per-matrix defect mask).

    Parameters
    ----------
    T
        (..., 4, 4) homogeneous transforms ``a_T_b`` (any frames; lengths in m). One matrix is
        screened on Python floats, a batch with numpy over its leading dimensions, by the
        same arithmetic.
    tol
        Tolerance on every element of ``R^T R - I`` (``R = T[:3, :3]``), on ``det R - 1`` and on
        every element of ``T[3] - (0, 0, 0, 1)``.

    Returns
    -------
    (...) bool
        True where the matrix has a non-finite element (NaN or inf, in any of the 16), a rotation
        block that is not orthonormal or not proper (a reflection), or a last row other than
        ``0 0 0 1``, within ``tol``. :func:`rigid_defect` says why, for one matrix.

    Raises
    ------
    ValueError
        When the last two dimensions of T are not (4, 4).
    """
    T = np.asarray(T, dtype=float)
    if T.shape[-2:] != (4, 4):
        raise ValueError(f"expected matrices of shape (..., 4, 4), got {T.shape}")
    if T.ndim == 2:  # one matrix: Python floats
        return np.False_ if _rigid_ok(T.tolist(), tol) else np.True_
    return ~_screen(T, _rigid_ok, tol)


def orthonormal(R: ArrayLike, tol: float) -> NDArray[np.bool_] | np.bool_:
    """Which matrices are orthonormal: every element of ``R^T R - I`` within ``tol``.

    Parameters
    ----------
    R
        (..., 3, 3) matrices, or (..., 4, 4) poses (their rotation blocks ``T[:3, :3]``).
    tol
        Largest element of ``|R^T R - I|`` accepted.

    Returns
    -------
    (...) bool
        False also where the block has a non-finite element. The sign of ``det R`` is not
        tested (:func:`rigid_defects` tests it).
    """
    R = np.asarray(R, dtype=float)
    if R.shape[-2:] not in ((3, 3), (4, 4)):
        raise ValueError(f"expected matrices of shape (..., 3, 3) or (..., 4, 4), got {R.shape}")
    if R.ndim == 2:  # one matrix: Python floats
        return np.True_ if _orthonormal_ok(R.tolist(), tol) else np.False_
    return _screen(R, _orthonormal_ok, tol)


def rotation_error(R: ArrayLike) -> float:
    """How far a (3, 3) matrix is from a proper rotation: ``max(|R^T R - I|, |det R - 1|)`` (the screen's numbers)."""
    ortho, det = _rotation_terms(np.asarray(R, dtype=float).reshape(3, 3).tolist())
    return float(max(max(abs(t) for t in ortho), abs(det - 1.0)))


def rigid_defect(T: ArrayLike, tol: float = RIGID_TOL) -> str | None:
    """Why a (4, 4) matrix is not a rigid transform, or ``None`` when it is one.

    The tests of :func:`rigid_defects` on the same numbers, in this order: every element
    finite, the last row ``0 0 0 1``, the rotation block orthonormal, its determinant +1, each
    within ``tol`` (default :data:`RIGID_TOL`). ``rigid_defect(T, tol) is None`` exactly when
    ``rigid_defects(T, tol)`` is False.
    """
    T = np.asarray(T, dtype=float)
    if T.shape != (4, 4):
        return f"expected a 4x4 matrix, got shape {T.shape}"
    if not np.all(np.isfinite(T)):
        return "matrix has non-finite entries"
    last, ortho, det, _ = _rigid_terms(T.tolist())
    if not _all_within(last, tol):
        return f"last row must be [0, 0, 0, 1], got {T[3].tolist()}"
    if not _all_within(ortho, tol):
        worst = max(abs(t) for t in ortho)
        return f"rotation block is not orthonormal (|R^T R - I| = {worst:.3g} > {tol:g})"
    if not abs(det - 1.0) <= tol:
        return f"rotation block has determinant {det:.6g}, expected +1 (a reflection is not a rigid motion)"
    return None


def project_so3(R: ArrayLike) -> FloatArray:
    """The nearest rotations in the Frobenius norm: (..., 3, 3) -> a new (..., 3, 3) array in SO(3).

    ``U diag(1, 1, det(U V^T)) V^T`` from the SVD ``R = U S V^T`` (the polar factor, the last
    singular direction flipped where it would be a reflection). Frames are kept: the result maps
    the same frames as R. The elements of R must be finite.
    """
    R = np.asarray(R, dtype=float)
    U, _, Vt = np.linalg.svd(R)
    P = U @ Vt
    flip = np.linalg.det(P) < 0
    if np.any(flip):
        U[..., :, -1] = np.where(flip[..., None], -U[..., :, -1], U[..., :, -1])
        P = U @ Vt
    return P


def project_rigid(T: ArrayLike) -> FloatArray:
    """The nearest rigid transforms: (..., 4, 4) -> a new (..., 4, 4) array.

    Each rotation block becomes :func:`project_so3` of it and each last row ``0 0 0 1``; the
    translations (m) and the frames are kept.
    """
    out = np.array(T, dtype=float)
    out[..., :3, :3] = project_so3(out[..., :3, :3])
    out[..., 3, :] = (0.0, 0.0, 0.0, 1.0)
    return out


def orthonormalize(T: ArrayLike) -> FloatArray:
    """Nearest proper rigid transform of one (4, 4) matrix: :func:`project_rigid`."""
    return project_rigid(T)


def rotation_angle(R: ArrayLike) -> float:
    """Angle in radians (in [0, pi]) of the rotation (3, 3), robust near 0 and pi."""
    R = np.asarray(R, dtype=float)
    w = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return float(np.arctan2(np.linalg.norm(w), 0.5 * (np.trace(R) - 1.0)))
