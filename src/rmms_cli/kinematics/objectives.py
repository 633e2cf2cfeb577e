"""Objectives for the redundancy of an arm, and their gradients: what the extra joints are used for.

When an arm has more joints than its task has rows (N > M), the joint motions
``(I − J⁺J) g`` move the joints without moving the tool (to first order): they
lie in the null space of the task Jacobian J. ``rmms track --null-space``
adds ``k · (I − J⁺J) ∇H`` to its steps, which climbs an objective H(q) while the
tool follows its path (Liégeois, *Automatic supervisory control of the
configuration and behavior of multibody mechanisms*, IEEE SMC 1977). Two
objectives are offered, both to be made *larger*:

* **distance to the joint limits** (Liégeois' criterion, with the sign that
  makes it a quantity to maximise)::

      H_limits(q) = −(1/n) Σ_i ((q_i − c_i) / h_i)²

  over the n joints that have limits, with ``c_i`` the middle of the range
  and ``h_i`` its half width. It is 0 with every joint in the middle of its
  range and −1 with every joint at a limit. Revolute joints without limits
  do not count.
* **manipulability** ω = sqrt(det(J Jᵀ)) of the scaled arm (task rows), the
  paper's measure of the distance to a singular configuration
  (:func:`rmms_cli.kinematics.jacobian.manipulability`).

The gradients are with respect to the joint values in SI (rad, m).

The gradient of ω
-----------------
With the singular value decomposition ``J_s = U Σ Vᵀ`` of the scaled task
Jacobian, ω = Π σ_i and ``∂σ_i = u_iᵀ ∂J_s v_i``, so

    ∂ω/∂q_k = Σ_i (Π_{j≠i} σ_j) · u_iᵀ (∂J_s/∂q_k) v_i,

which stays finite at a singular configuration (where ω itself is not
differentiable only if two singular values vanish together). The derivative
of the geometric Jacobian is exact (:func:`jacobian_derivative`): joint k turns
(or moves) every axis and point beyond it. When the task keeps one or two of
the rotation rows (``xyz+yaw``, ``planar``), the rows of the task Jacobian are
rates of the tool's roll, pitch and yaw, which depend on the tool's
orientation as well; the gradient is then computed by central differences of
:func:`rmms_cli.kinematics.jacobian.manipulability` (step
:data:`FD_STEP`), the same function that reports ω.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rmms_cli.dh.table import DHTable
from rmms_cli.kinematics.fk import check_q, dh_frames
from rmms_cli.kinematics.jacobian import jacobian_from_frames, manipulability, task_rows
from rmms_cli.typing import FloatArray

#: Objectives of ``--null-space`` (besides ``none``).
OBJECTIVES = ("limits", "manipulability")
#: Step (rad / m) of the central differences of ω for tasks with one or two rotation rows.
FD_STEP = 1e-6


# --------------------------------------------------------------------------- distance to the joint limits


def _range(limits: FloatArray) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    lo, hi = limits[:, 0], limits[:, 1]
    bounded = np.isfinite(lo) & np.isfinite(hi)
    centre = 0.5 * (np.where(bounded, lo, 0.0) + np.where(bounded, hi, 0.0))
    half = np.where(bounded, 0.5 * (np.where(bounded, hi, 1.0) - np.where(bounded, lo, -1.0)), 1.0)
    return centre, half, bounded


def joint_limit_objective(q: ArrayLike, limits: ArrayLike) -> FloatArray | float:
    """Liégeois' distance to the joint limits, ``H = −(1/n) Σ ((q_i − c_i)/h_i)²`` over the n bounded joints.

    Parameters
    ----------
    q
        (N,) or (B, N) joint values (rad / m).
    limits
        (N, 2) lower and upper limits (rad / m; ±inf for none).

    Returns
    -------
    float or (B,)
        0 with every joint in the middle of its range, −1 with every joint at a
        limit (below −1 outside the limits); 0 when no joint has limits.
    """
    q = np.asarray(q, dtype=float)
    centre, half, bounded = _range(np.asarray(limits, dtype=float))
    n = int(np.count_nonzero(bounded))
    if n == 0:
        h = np.zeros(q.shape[:-1])
    else:
        u = np.where(bounded, (q - centre) / half, 0.0)
        h = -np.sum(u * u, axis=-1) / n
    return float(h) if np.ndim(h) == 0 else h


def joint_limit_gradient(q: ArrayLike, limits: ArrayLike) -> FloatArray:
    """∇H of :func:`joint_limit_objective`: ``−(2/n) (q_i − c_i) / h_i²`` (0 for joints without limits), shape of q."""
    q = np.asarray(q, dtype=float)
    centre, half, bounded = _range(np.asarray(limits, dtype=float))
    n = int(np.count_nonzero(bounded))
    if n == 0:
        return np.zeros_like(q)
    return np.where(bounded, -2.0 / n * (q - centre) / (half * half), 0.0)


# --------------------------------------------------------------------------- manipulability


def jacobian_derivative(dh: DHTable, q: ArrayLike) -> FloatArray:
    """Derivative of the geometric Jacobian: ``D[..., :, i, k] = ∂J[..., :, i] / ∂q_k``, shape (..., 6, N, N).

    Column i of J is ``[z_i × (p − o_i); z_i]`` (revolute) or ``[z_i; 0]``
    (prismatic), world frame (:func:`rmms_cli.kinematics.jacobian.geometric_jacobian`).
    A revolute joint k turns every axis z_i and point o_i beyond it and the
    tool point p about z_k; a prismatic joint k moves them along z_k:

    * revolute k ≤ i: ``∂z_i = z_k × z_i`` and ``∂(p − o_i) = z_k × (p − o_i)``;
    * revolute k > i: only p moves, ``∂p = z_k × (p − o_k)``;
    * prismatic k > i: ``∂p = z_k``; prismatic k ≤ i: nothing changes that column i depends on.

    Units: per rad for revolute k, per m for prismatic k.
    """
    q = check_q(dh, q)
    prismatic = np.asarray(dh.prismatic, dtype=bool)
    n = prismatic.shape[0]
    frames = dh_frames(dh, q)
    axis_frames = frames[..., 0:n, :, :] if dh.convention == "standard" else frames[..., 1 : n + 1, :, :]
    z = axis_frames[..., :3, 2]  # (..., N, 3)
    o = axis_frames[..., :3, 3]
    p = frames[..., -1, :3, 3]
    r = p[..., None, :] - o  # p − o_i
    lin = np.where(prismatic[:, None], z, np.cross(z, r))  # linear part of column i

    zk = z[..., None, :, :]  # index k on axis -2
    zi = z[..., :, None, :]  # index i on axis -3
    # revolute k: ∂z_i (k ≤ i), ∂(linear part of column i)
    dz = np.cross(zk, zi)  # (..., i, k, 3)
    d_lin_rev_near = np.cross(zk, lin[..., :, None, :])  # k ≤ i, revolute i: z_k × (z_i × r_i); prismatic i: z_k × z_i
    d_lin_rev_far = np.cross(zi, lin[..., None, :, :])  # k > i, revolute i: z_i × (z_k × r_k) (= z_i × lin_k)
    # prismatic k > i: ∂p = z_k, so revolute i gets z_i × z_k
    d_lin_pri_far = np.cross(zi, zk)

    i_idx = np.arange(n)[:, None]
    k_idx = np.arange(n)[None, :]
    near = k_idx <= i_idx  # (i, k)
    rev_i = ~prismatic[:, None]
    rev_k = ~prismatic[None, :]
    m_lin = np.where(
        rev_k[..., None],
        np.where(near[..., None], d_lin_rev_near, np.where(rev_i[..., None], d_lin_rev_far, 0.0)),
        np.where((~near & rev_i)[..., None], d_lin_pri_far, 0.0),
    )
    m_ang = np.where((rev_k & near & rev_i)[..., None], dz, 0.0)
    D = np.concatenate([m_lin, m_ang], axis=-1)  # (..., i, k, 6)
    return np.moveaxis(D, -1, -3)  # (..., 6, i, k)


def _euler_task(rows: NDArray[np.intp]) -> bool:
    k = int(np.count_nonzero(rows >= 3))
    return 0 < k < 3


def manipulability_gradient(dh: DHTable, q: ArrayLike, task: str | tuple[int, ...] = "full") -> FloatArray:
    """∇ω of the manipulability of the scaled arm (task rows) with respect to q (SI), shape of q.

    See the module docstring: exact (from the SVD and :func:`jacobian_derivative`)
    unless the task keeps one or two rotation rows (central differences).
    Units: per rad (revolute joints), per m (prismatic joints).
    """
    q = check_q(dh, q)
    rows = task_rows(task)
    if _euler_task(rows):
        return _manipulability_gradient_fd(dh, q, rows)
    s = dh.length_scale()
    col = np.where(dh.prismatic, s, 1.0)
    row = np.array([1.0 / s] * 3 + [1.0] * 3)[rows]
    frames = dh_frames(dh, q)
    J = jacobian_from_frames(frames, dh.prismatic, dh.convention)[..., rows, :] * row[:, None] * col
    D = jacobian_derivative(dh, q)[..., rows, :, :] * row[:, None, None] * col[:, None]  # (..., M, N_i, N_k)
    U, S, Vt = np.linalg.svd(J, full_matrices=False)  # (..., M, K), (..., K), (..., K, N)
    K = S.shape[-1]
    # c_i = Π_{j≠i} σ_j, without dividing by σ_i (which may be 0)
    others = np.stack([np.prod(np.delete(S, i, axis=-1), axis=-1) for i in range(K)], axis=-1) if K > 1 else np.ones_like(S)
    # u_i^T D_k v_i for every i (singular triple) and k (joint)
    proj = np.einsum("...mi,...mnk,...in->...ik", U, D, Vt)
    return np.einsum("...i,...ik->...k", others, proj)


def _manipulability_gradient_fd(dh: DHTable, q: FloatArray, rows: NDArray[np.intp]) -> FloatArray:
    n = dh.n_joints
    E = np.eye(n) * FD_STEP
    flat = q.reshape(-1, n)
    Q = np.concatenate([flat[:, None, :] + E, flat[:, None, :] - E], axis=1).reshape(-1, n)
    w = np.asarray(manipulability(dh, Q, tuple(int(r) for r in rows))).reshape(flat.shape[0], 2, n)
    return ((w[:, 0] - w[:, 1]) / (2.0 * FD_STEP)).reshape(q.shape)


# --------------------------------------------------------------------------- the null-space motion


#: Singular values below this times the largest count as zero in the null-space projection (the IK's ``RCOND``).
NULL_SPACE_RCOND = 1e-12


def null_space_from_svd(S: FloatArray, Vt: FloatArray, g: FloatArray, rcond: float = NULL_SPACE_RCOND) -> FloatArray:
    """``(I − J⁺J) g`` from the thin SVD J = U diag(S) Vt: the part of g that J does not see.

    Parameters
    ----------
    S
        (..., K) singular values of J (M, N), K = min(M, N), largest first.
    Vt
        (..., K, N) right singular vectors.
    g
        (..., N) a joint motion.
    rcond
        Singular values below ``rcond`` times the largest count as zero.

    Returns
    -------
    (..., N) the orthogonal projection of g on the null space of J; 0 when J has full column rank (N ≤ M).
    """
    keep = S > rcond * S[..., :1]
    c = np.einsum("...kn,...n->...k", Vt, g) * keep
    return g - np.einsum("...kn,...k->...n", Vt, c)


def null_space_motion(J: ArrayLike, g: ArrayLike) -> FloatArray:
    """``(I − J⁺J) g``: the part of the joint motion g (..., N) that does not move the task (J (..., M, N)).

    J⁺ is the Moore-Penrose pseudoinverse (singular values below :data:`NULL_SPACE_RCOND` of the
    largest count as zero), so the result is the orthogonal projection of g on the null space
    of J (:func:`null_space_from_svd`); it is 0 when J has full column rank (N ≤ M).
    """
    J = np.asarray(J, dtype=float)
    g = np.asarray(g, dtype=float)
    _, S, Vt = np.linalg.svd(J, full_matrices=False)
    return null_space_from_svd(S, Vt, g)
