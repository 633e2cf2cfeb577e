"""SE(3) helpers over plain numpy arrays.

Every function works on homogeneous transforms of shape ``(..., 4, 4)`` or
rotation matrices of shape ``(..., 3, 3)``; angles are radians and lengths
metres. Names follow the convention ``a_T_b``: the pose of frame ``b``
expressed in frame ``a`` (it maps coordinates in ``b`` to coordinates in ``a``).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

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
    """Rotation (3, 3) -> unit quaternion ``[w, x, y, z]`` with ``w >= 0``."""
    R = np.asarray(R, dtype=float)
    tr = np.trace(R)
    # Shepperd's method: pivot on the largest of (w, x, y, z) for accuracy.
    diag = np.array([tr, R[0, 0], R[1, 1], R[2, 2]])
    k = int(np.argmax(diag))
    if k == 0:
        s = 2.0 * np.sqrt(max(1.0 + tr, 0.0))
        q = [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    elif k == 1:
        s = 2.0 * np.sqrt(max(1.0 + R[0, 0] - R[1, 1] - R[2, 2], 0.0))
        q = [(R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s]
    elif k == 2:
        s = 2.0 * np.sqrt(max(1.0 + R[1, 1] - R[0, 0] - R[2, 2], 0.0))
        q = [(R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s]
    else:
        s = 2.0 * np.sqrt(max(1.0 + R[2, 2] - R[0, 0] - R[1, 1], 0.0))
        q = [(R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s]
    quat = np.array(q)
    quat /= np.linalg.norm(quat)
    return quat if quat[0] >= 0 else -quat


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
    """Pose (4, 4) from a position (3,) in metres and URDF roll-pitch-yaw (3,) in radians."""
    T = np.eye(4)
    T[:3, :3] = rpy_to_matrix(*np.asarray(rpy, dtype=float))
    T[:3, 3] = np.asarray(xyz, dtype=float)
    return T


def rotation_error(R: ArrayLike) -> float:
    """How far a (3, 3) matrix is from a proper rotation: ``max(|R^T R - I|, |det R - 1|)``."""
    R = np.asarray(R, dtype=float)
    return float(max(np.max(np.abs(R.T @ R - np.eye(3))), abs(np.linalg.det(R) - 1.0)))


def rigid_defect(T: ArrayLike) -> str | None:
    """Why a (4, 4) matrix is not a rigid transform, or ``None`` when it is one.

    The rotation block must be orthonormal with determinant +1 within
    :data:`RIGID_TOL`, and the last row must be exactly ``0 0 0 1`` (within the
    same tolerance).
    """
    T = np.asarray(T, dtype=float)
    if T.shape != (4, 4):
        return f"expected a 4x4 matrix, got shape {T.shape}"
    if not np.all(np.isfinite(T)):
        return "matrix has non-finite entries"
    if np.max(np.abs(T[3] - (0.0, 0.0, 0.0, 1.0))) > RIGID_TOL:
        return f"last row must be [0, 0, 0, 1], got {T[3].tolist()}"
    R = T[:3, :3]
    ortho = float(np.max(np.abs(R.T @ R - np.eye(3))))
    if ortho > RIGID_TOL:
        return f"rotation block is not orthonormal (|R^T R - I| = {ortho:.3g} > {RIGID_TOL:g})"
    det = float(np.linalg.det(R))
    if abs(det - 1.0) > RIGID_TOL:
        return f"rotation block has determinant {det:.6g}, expected +1 (a reflection is not a rigid motion)"
    return None


def orthonormalize(T: ArrayLike) -> FloatArray:
    """Nearest proper rigid transform (4, 4): the rotation block is projected onto SO(3) by SVD."""
    T = np.array(T, dtype=float)
    U, _, Vt = np.linalg.svd(T[:3, :3])
    R = U @ Vt
    if np.linalg.det(R) < 0:
        U[:, -1] *= -1
        R = U @ Vt
    T[:3, :3] = R
    T[3] = (0.0, 0.0, 0.0, 1.0)
    return T


def rotation_angle(R: ArrayLike) -> float:
    """Angle in radians (in [0, pi]) of the rotation (3, 3), robust near 0 and pi."""
    R = np.asarray(R, dtype=float)
    w = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return float(np.arctan2(np.linalg.norm(w), 0.5 * (np.trace(R) - 1.0)))
