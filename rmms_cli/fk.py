"""Forward kinematics from a DH table, for one joint vector or a batch."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .dh_table import DHTable, dh_matrices, modified_dh_matrices

FloatArray = NDArray[np.float64]


def check_q(dh: DHTable, q: ArrayLike) -> FloatArray:
    """q as a float array (N,) or (B, N); raises ValueError naming the bad shape."""
    q = np.asarray(q, dtype=float)
    if q.ndim not in (1, 2) or q.shape[-1] != dh.n_joints:
        raise ValueError(f"q must have shape ({dh.n_joints},) or (B, {dh.n_joints}), got {q.shape}")
    return q


def link_matrices(dh: DHTable, q: ArrayLike) -> FloatArray:
    """The A matrices at q: (N,) -> (N, 4, 4) or (B, N) -> (B, N, 4, 4)."""
    q = check_q(dh, q)
    theta, d = dh.variables(q)
    if dh.convention == "modified":
        return modified_dh_matrices(theta, d, dh.a, dh.alpha)
    return dh_matrices(theta, d, dh.a, dh.alpha)


def dh_frames(dh: DHTable, q: ArrayLike) -> FloatArray:
    """world_T_dh_i for i = 0..N, then world_T_tool: (N,) -> (N + 2, 4, 4), (B, N) -> (B, N + 2, 4, 4)."""
    A = link_matrices(dh, q)
    batch = A.shape[:-3]
    frames = np.empty(batch + (dh.n_joints + 2, 4, 4))
    T = np.broadcast_to(dh.base, batch + (4, 4))
    frames[..., 0, :, :] = T
    for i in range(dh.n_joints):
        T = T @ A[..., i, :, :]
        frames[..., i + 1, :, :] = T
    frames[..., -1, :, :] = T @ dh.tool
    return frames


def fk(dh: DHTable, q: ArrayLike) -> FloatArray:
    """world_T_tool at q from the DH table.

    Parameters
    ----------
    dh
        Standard or modified table.
    q
        (N,) or a batch (B, N): radians for revolute, metres for prismatic joints.

    Returns
    -------
    (4, 4) or (B, 4, 4)
        The batch is evaluated with one vectorized product per joint, no Python
        loop over the batch.
    """
    A = link_matrices(dh, q)
    T = np.broadcast_to(dh.base, A.shape[:-3] + (4, 4))
    for i in range(dh.n_joints):
        T = T @ A[..., i, :, :]
    return np.array(T @ dh.tool)
