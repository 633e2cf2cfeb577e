"""Gravity torques and recursive Newton-Euler inverse dynamics from a DH table, over batches.

The arm is the DH table (standard or modified) and one :class:`~rmms_cli.dynamics.inertial.Inertial` per
link, in the link's DH frame (:func:`rmms_cli.dynamics.links.link_inertials`). The torques are what each
joint must apply (N·m for a revolute joint, N for a prismatic one) to hold the arm against gravity, and to
give it the accelerations q̈ at the velocities q̇:

    τ = M(q) q̈ + C(q, q̇) q̇ + g(q),

the sign of Pinocchio's ``rnea`` and ``computeGeneralizedGravity`` and of HEBI's gravity-compensation
efforts. Gravity is a vector in the world frame (the frame of ``dh.base``), default (0, 0, −9.81) m/s².

The algorithm (Featherstone, *Rigid Body Dynamics Algorithms*, 2008, chapter 5) runs in the world frame
with spatial vectors taken at the world origin: the motion of link i is ``V = (ω, v)`` (v the velocity of
the body point at the world origin), the joint's motion axis ``s = (z, p × z)`` for a revolute joint on the
line through p along the unit vector z, ``(0, z)`` for a prismatic joint. With the base accelerating at −g
(gravity as a fictitious acceleration of the base):

* forward: ``V_i = V_{i-1} + s_i q̇_i``, ``A_i = A_{i-1} + s_i q̈_i + V_i ×ₘ s_i q̇_i``;
* the force that gives link i its motion: ``f_i = I_i A_i + V_i ×_f I_i V_i``;
* backward: the wrench through joint i is the sum of ``f_k`` over k ≥ i, and ``τ_i = s_iᵀ`` of it.

Every step is a numpy operation over the whole batch (and over the links for the body forces); the only
Python loop is the forward pass over the joints. The poses of the links come from
:func:`rmms_cli.kinematics.fk.dh_frames`, the FK every other command uses. Without velocities and
accelerations (:func:`gravity_torque`), every ``A_i`` is −g and every ``V_i`` zero, so the same steps
reduce to ``f_i = (c_i × (−m_i g), −m_i g)``: the static wrenches, summed and projected as above.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from rmms_cli.dh.table import DHTable
from rmms_cli.dynamics.inertial import Inertial
from rmms_cli.kinematics.fk import check_q, dh_frames
from rmms_cli.typing import FloatArray

#: Default gravity in the world frame, m/s².
GRAVITY = (0.0, 0.0, -9.81)


def _cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """a × b of vector fields stored component first: (3, ...) × (3, ...) -> (3, ...) (broadcasting)."""
    return np.stack([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _dot(a: FloatArray, b: FloatArray) -> FloatArray:
    """a · b of vector fields stored component first: (3, ...) · (3, ...) -> (...)."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _mv(M: FloatArray, x: FloatArray) -> FloatArray:
    """M x for matrix fields (3, 3, ...) and vector fields (3, ...), component first."""
    return M[:, 0] * x[0] + M[:, 1] * x[1] + M[:, 2] * x[2]


def _mtv(M: FloatArray, x: FloatArray) -> FloatArray:
    """Mᵀ x for matrix fields (3, 3, ...) and vector fields (3, ...), component first."""
    return M[0] * x[0] + M[1] * x[1] + M[2] * x[2]


def _suffix(x: FloatArray) -> FloatArray:
    """Sums over the links k ≥ i, the axis before the batch: (3, N, B) -> (3, N, B)."""
    return np.cumsum(x[:, ::-1], axis=1)[:, ::-1]


def _links(links: Sequence[Inertial], n: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Links 1..N in their DH frames, component first: masses (N, 1), CoMs (3, N, 1), inertias (3, 3, N, 1)."""
    if len(links) != n + 1:
        raise ValueError(f"expected {n + 1} link inertials (the base and {n} links), got {len(links)}")
    moving = links[1:]
    return (
        np.array([b.mass for b in moving]).reshape(n, 1),
        np.array([b.com for b in moving]).reshape(n, 3).T[:, :, None],
        np.array([b.inertia for b in moving]).reshape(n, 3, 3).transpose(1, 2, 0)[..., None],
    )


def _gravity(gravity: ArrayLike) -> FloatArray:
    g = np.asarray(gravity, dtype=float)
    if g.shape != (3,) or not np.all(np.isfinite(g)):
        raise ValueError(f"gravity must be 3 finite numbers (m/s^2, world frame), got {g.tolist()}")
    return g


def _rates(q: FloatArray, value: ArrayLike | None, name: str) -> FloatArray | None:
    """q̇ or q̈ as (N, B), joints first (None stays None); raises ValueError unless it has the shape of q."""
    if value is None:
        return None
    v = np.asarray(value, dtype=float)
    if v.shape != q.shape:
        raise ValueError(f"{name} must have the shape of q {q.shape}, got {v.shape}")
    return np.ascontiguousarray(v.reshape(-1, q.shape[-1]).T)


def _rnea(
    dh: DHTable,
    links: Sequence[Inertial],
    q: ArrayLike,
    qd: ArrayLike | None,
    qdd: ArrayLike | None,
    gravity: ArrayLike,
) -> FloatArray:
    """τ (N,) or (B, N) by the recursive Newton-Euler algorithm of the module docstring; None rates are zero.

    Vectors are stored component first and batch last, (3, N, B), and matrices (3, 3, N, B): every
    operation runs on contiguous rows of B numbers.
    """
    q = check_q(dh, q)
    n = dh.n_joints
    Q = q.reshape(-1, n)
    Qd, Qdd = _rates(q, qd, "qd"), _rates(q, qdd, "qdd")
    g = _gravity(gravity)[:, None, None]  # (3, 1, 1)
    m, com, inertia = _links(links, n)
    # world_T_dh_i, i = 0..N, as (3 rows, 4 columns, N + 1, B): x, y, z axes and origin of every DH frame.
    T = np.ascontiguousarray(dh_frames(dh, Q)[:, : n + 1, :3, :].transpose(2, 3, 1, 0))
    # The axis of joint i: z of frame i-1 (standard) or of frame i (modified), through its origin.
    axis = T[:, :, 1:] if dh.convention == "modified" else T[:, :, :n]
    z, p = axis[:, 2], axis[:, 3]  # (3, N, B)
    R = T[:, :3, 1:]  # world_R_link_i, (3, 3, N, B)
    c = _mv(R, com) + T[:, 3, 1:]  # the CoMs in the world, (3, N, B)
    prismatic = dh.prismatic[:, None]
    s_w = np.where(prismatic, 0.0, z)  # motion axes s_i = (s_w, s_v), (3, N, B) each
    s_v = np.where(prismatic, z, _cross(p, z))
    if Qd is None and Qdd is None:
        force = -m * g  # f_i = I_i (0, -g): (3, N, 1)
        torque = _cross(c, force)
    else:
        B = Q.shape[0]
        w, v = np.zeros((3, B)), np.zeros((3, B))  # V_i = (ω, v) of the link, (3, B) each
        dw, a = np.zeros((3, B)), np.broadcast_to(-g[:, :, 0], (3, B))  # A_i
        W, V, DW, A = (np.empty((3, n, B)) for _ in range(4))
        for i in range(n):
            if Qd is not None:
                jw, jv = s_w[:, i] * Qd[i], s_v[:, i] * Qd[i]
                w, v = w + jw, v + jv
                dw = dw + _cross(w, jw)
                a = a + _cross(w, jv) + _cross(v, jw)
            if Qdd is not None:
                dw = dw + s_w[:, i] * Qdd[i]
                a = a + s_v[:, i] * Qdd[i]
            W[:, i], V[:, i], DW[:, i], A[:, i] = w, v, dw, a
        h = m * (V + _cross(W, c))  # momentum of each link, (3, N, B)
        Iw = _mv(R, _mv(inertia, _mtv(R, W)))  # its angular momentum about its CoM
        Idw = _mv(R, _mv(inertia, _mtv(R, DW)))
        inertial_force = m * (A + _cross(DW, c))  # I_i A_i = (Idw + c × inertial_force, inertial_force)
        force = inertial_force + _cross(W, h)  # + V_i ×_f I_i V_i, with I_i V_i = (Iw + c × h, h)
        torque = Idw + _cross(c, inertial_force) + _cross(W, Iw + _cross(c, h)) + _cross(V, h)
    force, torque = _suffix(force), _suffix(torque)  # the wrench each joint transmits, at the world origin
    tau = _dot(s_w, torque) + _dot(s_v, force)  # (N, B)
    return tau.T.reshape(q.shape)


def gravity_torque(dh: DHTable, links: Sequence[Inertial], q: ArrayLike, gravity: ArrayLike = GRAVITY) -> FloatArray:
    """Gravity torques τ_g(q): what each joint must apply to hold the arm still.

    Parameters
    ----------
    dh
        Standard or modified DH table; frame 0 is ``dh.base`` in the world.
    links
        N + 1 inertials: the base (ignored: it does not move) and links 1..N, link i in DH frame i
        (:func:`rmms_cli.dynamics.links.link_inertials`, the payload included).
    q
        (N,) or a batch (B, N): radians for revolute, metres for prismatic joints.
    gravity
        (3,) m/s² in the world frame.

    Returns
    -------
    (N,) or (B, N)
        N·m (revolute) or N (prismatic), the sign of Pinocchio's ``computeGeneralizedGravity``: the
        generalized force of gravity is −τ_g, and τ_g = ∂U/∂q for the potential energy
        U(q) = −Σ m_i gᵀ c_i(q).

    Raises
    ------
    ValueError
        For q of the wrong shape, a number of links other than N + 1, or gravity that is not 3 finite numbers.
    """
    return _rnea(dh, links, q, None, None, gravity)


def inverse_dynamics(
    dh: DHTable,
    links: Sequence[Inertial],
    q: ArrayLike,
    qd: ArrayLike | None,
    qdd: ArrayLike | None,
    gravity: ArrayLike = GRAVITY,
) -> FloatArray:
    """Joint torques τ(q, q̇, q̈) = M(q) q̈ + C(q, q̇) q̇ + g(q), by recursive Newton-Euler.

    Parameters
    ----------
    dh
        Standard or modified DH table; frame 0 is ``dh.base`` in the world.
    links
        N + 1 inertials, link i in DH frame i (entry 0, the base, is ignored).
    q
        (N,) or (B, N): rad or m.
    qd, qdd
        Joint velocities (rad/s or m/s) and accelerations (rad/s² or m/s²), the shape of q; ``None``
        for zero.
    gravity
        (3,) m/s² in the world frame; ``(0, 0, 0)`` for none.

    Returns
    -------
    (N,) or (B, N)
        N·m or N: what each joint must apply, the sign of Pinocchio's ``rnea``.

    Raises
    ------
    ValueError
        For arrays of the wrong shape, a number of links other than N + 1, or gravity that is not 3 finite numbers.
    """
    return _rnea(dh, links, q, qd, qdd, gravity)
