"""The numerical steps of the IK algorithm over numpy arrays (..., N): the vectorized forms of the kernel's steps.

Each function here is the array form of a step of :mod:`rmms_cli.ik.kernel`
(named in its docstring), used by the vectorized solver
(:mod:`rmms_cli.ik.vectorized`) and by ``rmms experiment singularity``, and
tested against the kernel's scalar form on the same inputs (including ties).
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rmms_cli.ik.options import DEFAULT_MU, LIMIT_TOL, NUDGE_SIZE, OMEGA_FLOOR, RCOND
from rmms_cli.kinematics.jacobian import euler_task
from rmms_cli.typing import FloatArray

_TWO_PI = 2.0 * math.pi


# --------------------------------------------------------------------------- pose error


def rotation_log(R: ArrayLike) -> FloatArray:
    """Rotation vector (axis · angle) of rotations (..., 3, 3) -> (..., 3), radians, angle in [0, π].

    The array form of :func:`rmms_cli.ik.kernel.rotation_log`: first-order
    ``vee(R − R^T)/2`` scaled by θ / sin θ for angles up to π/2, the axis from
    the symmetric part above.
    """
    R = np.asarray(R, dtype=float)
    w = 0.5 * np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], axis=-1)
    sin = np.sqrt(np.sum(w * w, axis=-1))
    cos = 0.5 * (R[..., 0, 0] + R[..., 1, 1] + R[..., 2, 2] - 1.0)
    theta = np.arctan2(sin, cos)
    with np.errstate(invalid="ignore", divide="ignore"):
        factor = np.where(sin > 1e-12, theta / np.where(sin > 0, sin, 1.0), 1.0)
    out = factor[..., None] * w
    near_pi = cos < 0.0
    if np.any(near_pi):
        Rn = R[near_pi]
        cn = cos[near_pi]
        k = 1.0 / (1.0 - cn)
        B = np.empty(Rn.shape)
        for i in range(3):
            B[:, i, i] = (Rn[:, i, i] - cn) * k
            for j in range(i + 1, 3):
                B[:, i, j] = B[:, j, i] = 0.5 * (Rn[:, i, j] + Rn[:, j, i]) * k
        diag = np.diagonal(B, axis1=-2, axis2=-1)
        # the column of the largest diagonal element (the first of equal ones, as in the kernel)
        col = np.where((diag[:, 0] >= diag[:, 1]) & (diag[:, 0] >= diag[:, 2]), 0, np.where(diag[:, 1] >= diag[:, 2], 1, 2))
        picked = np.take_along_axis(B, col[:, None, None], axis=-1)[..., 0]
        axis = picked / np.sqrt(np.maximum(np.take_along_axis(diag, col[:, None], axis=-1), 1e-300))
        sign = np.where(np.sum(axis * w[near_pi], axis=-1) < 0.0, -1.0, 1.0)
        out[near_pi] = (sign * theta[near_pi])[:, None] * axis
    return out


def pose_error(world_T_tool: ArrayLike, world_T_target: ArrayLike, scale: float = 1.0) -> FloatArray:
    """Differential pose error (..., 6) from the current to the desired pose, world frame.

    Parameters
    ----------
    world_T_tool, world_T_target
        (..., 4, 4) current and desired poses (m).
    scale
        Length scale s (m); the position part is divided by it.

    Returns
    -------
    (..., 6)
        ``[(p_d − p) / s, log(R_d R^T)]``: scaled position error, then the
        rotation vector (rad) taking R to R_d, both in the world frame.
    """
    T = np.asarray(world_T_tool, dtype=float)
    Td = np.asarray(world_T_target, dtype=float)
    dp = (Td[..., :3, 3] - T[..., :3, 3]) / scale
    dR = Td[..., :3, :3] @ np.swapaxes(T[..., :3, :3], -1, -2)
    return np.concatenate([dp, rotation_log(dR)], axis=-1)


def mod_2pi(x: ArrayLike) -> FloatArray:
    """x modulo 2π in [0, 2π) (the array form of :func:`rmms_cli.ik.kernel.mod_2pi`: ``numpy.mod``, 2π -> 0)."""
    r = np.mod(x, _TWO_PI)
    return np.where(r == _TWO_PI, 0.0, r)


def wrap_angle(x: ArrayLike) -> FloatArray:
    """Angles wrapped into [-π, π), values inside kept as they are (the array form of :func:`rmms_cli.ik.kernel.wrap_angle`)."""
    x = np.asarray(x, dtype=float)
    with np.errstate(invalid="ignore"):
        return np.where((x >= -np.pi) & (x < np.pi), x, mod_2pi(x + np.pi) - np.pi)


def rpy_angles(R: ArrayLike) -> FloatArray:
    """URDF (roll, pitch, yaw) of rotations (..., 3, 3) -> (..., 3), the kernel's formulas (pitch in [-π/2, π/2])."""
    R = np.asarray(R, dtype=float)
    roll = np.arctan2(R[..., 2, 1], R[..., 2, 2])
    pitch = np.arctan2(-R[..., 2, 0], np.sqrt(R[..., 0, 0] * R[..., 0, 0] + R[..., 1, 0] * R[..., 1, 0]))
    yaw = np.arctan2(R[..., 1, 0], R[..., 0, 0])
    return np.stack([roll, pitch, yaw], axis=-1)


def task_error(world_T_tool: ArrayLike, world_T_target: ArrayLike, rows: ArrayLike, scale: float = 1.0) -> FloatArray:
    """The task error (..., M) the solver drives to zero (the array form of :func:`rmms_cli.ik.kernel.task_error`).

    Position rows: ``(p_d − p) / s``. Rotation rows: with all three of them,
    the rotation vector of ``R_d R^T`` (as :func:`pose_error`); with one or two
    of roll, pitch and yaw, the differences of the URDF angles (target minus
    tool), wrapped into [-π, π): yaw is then the heading of the tool's x axis
    about world z, pitch its elevation, roll the rotation about it.
    """
    rows = np.asarray(rows, dtype=np.intp)
    T = np.asarray(world_T_tool, dtype=float)
    Td = np.asarray(world_T_target, dtype=float)
    if not euler_task(rows):
        return pose_error(T, Td, scale)[..., rows]
    err = np.concatenate([(Td[..., :3, 3] - T[..., :3, 3]) / scale,
                          wrap_angle(rpy_angles(Td[..., :3, :3]) - rpy_angles(T[..., :3, :3]))], axis=-1)
    return err[..., rows]


# --------------------------------------------------------------------------- λ and the step


def sr_lambda(omega: ArrayLike, omega_prev: ArrayLike, lambda0: float, mu: float = DEFAULT_MU) -> FloatArray:
    """The paper's automatic scale factor, equation (10), with a floor at exact singularities.

    The array form of :func:`rmms_cli.ik.kernel_linalg.lam_of` (mode ``sr``).

    Parameters
    ----------
    omega
        (...,) ω_{k+1}: manipulability (scaled arm) at the current iterate.
    omega_prev
        (...,) ω_k at the previous iterate; NaN where there is none (first iteration).
    lambda0, mu
        λ0 and μ of equation (10).

    Returns
    -------
    (...,) λ ≥ 0: ``λ0 (1 − ω_{k+1}/ω_k)`` where ``ω_{k+1}/ω_k < μ``, else 0;
    λ0 where ω ≤ :data:`OMEGA_FLOOR` (the ratio is undefined at an exact singularity).
    """
    omega = np.asarray(omega, dtype=float)
    omega_prev = np.asarray(omega_prev, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.where(np.isfinite(omega_prev) & (omega_prev > 0), omega / np.where(omega_prev > 0, omega_prev, 1.0), 1.0)
    lam = np.where(ratio < mu, lambda0 * (1.0 - ratio), 0.0)
    return np.where(omega <= OMEGA_FLOOR, lambda0, lam)


def svd_step(U: FloatArray, S: FloatArray, Vt: FloatArray, dx: FloatArray, lam: ArrayLike) -> FloatArray:
    """``dq = V g(Σ) U^T dx`` with ``g(σ) = σ / (σ² + λ)``, zero below the rank cut-off.

    Parameters
    ----------
    U, S, Vt
        Thin SVD of J (..., M, N): (..., M, K), (..., K), (..., K, N), K = min(M, N).
    dx
        (..., M) task error.
    lam
        (...,) λ ≥ 0 per problem (0: pseudoinverse).

    Returns
    -------
    (..., N)
        ``J^T (J J^T + λ I)^-1 dx`` (sr) or ``J^+ dx`` (λ = 0).
    """
    lam = np.asarray(lam, dtype=float)[..., None]
    cut = RCOND * S[..., :1]
    keep = S > cut
    denom = S * S + lam
    g = np.where(keep, S / np.where(keep, denom, 1.0), 0.0)
    coef = g * np.einsum("...mk,...m->...k", U, dx)
    return np.einsum("...kn,...k->...n", Vt, coef)


def step(J: ArrayLike, dx: ArrayLike, lam: ArrayLike = 0.0) -> FloatArray:
    """One Newton step ``G(q) dx`` for Jacobians J (..., M, N) and errors dx (..., M).

    ``lam = 0`` gives the pseudoinverse step, ``lam > 0`` the singularity-robust one.
    """
    J = np.asarray(J, dtype=float)
    U, S, Vt = np.linalg.svd(J, full_matrices=False)
    return svd_step(U, S, Vt, np.asarray(dx, dtype=float), lam)


def clamp_step(dq: FloatArray, max_step: ArrayLike | None) -> FloatArray:
    """Shorten steps (..., N) whose largest |element| exceeds max_step (scalar or (...,)), keeping the direction."""
    if max_step is None:
        return dq
    big = np.max(np.abs(dq), axis=-1)
    return dq * np.minimum(1.0, np.asarray(max_step, dtype=float) / np.maximum(big, 1e-300))[..., None]


# --------------------------------------------------------------------------- joint limits


def limits(q: FloatArray, joint_limits: FloatArray, prismatic: NDArray[np.bool_]) -> FloatArray:
    """Joint values (..., N) brought inside the limits (N, 2); values already inside are kept exactly.

    The array form of :func:`rmms_cli.ik.kernel.limit_one` (the same
    operations, so the same numbers). Returns a new array.
    """
    q = np.asarray(q, dtype=float)
    lo, hi = joint_limits[:, 0], joint_limits[:, 1]
    bounded = np.isfinite(lo) & np.isfinite(hi)
    free = ~bounded & ~prismatic
    inside = np.where(free, (q >= -np.pi) & (q < np.pi), (q >= lo) & (q <= hi))
    if inside.all():
        return q.copy()
    if q.ndim == 2:
        out = q.copy()
        rows = np.flatnonzero(~inside.all(axis=-1))
        out[rows] = np.where(inside[rows], q[rows], _wrap_and_clamp(q[rows], lo, hi, bounded, prismatic))
        return out
    return np.where(inside, q, _wrap_and_clamp(q, lo, hi, bounded, prismatic))


def apply_limits(q: FloatArray, joint_limits: FloatArray, prismatic: NDArray[np.bool_]) -> FloatArray:
    """Bring joint values (..., N) inside the limits (N, 2), every value through the wrapping arithmetic.

    The raw step of ``rmms experiment singularity`` (kept as it was, so that the
    experiment's numbers do not move; the experiment is to run on the solver's
    loop, issue 15): the rule of :func:`limits`, but with ``numpy.mod`` and
    applied to values already inside too (which may then change in the last
    place). The solver uses :func:`limits`.
    """
    lo, hi = joint_limits[:, 0], joint_limits[:, 1]
    bounded = np.isfinite(lo) & np.isfinite(hi)
    wrapped_free = np.mod(q + np.pi, _TWO_PI) - np.pi
    lo_f = np.where(bounded, lo, 0.0)
    hi_f = np.where(bounded, hi, 0.0)
    w = lo_f + np.mod(q - lo_f, _TWO_PI)
    w = np.where(w > hi_f, np.where((w - hi_f) <= (lo_f + _TWO_PI - w), hi_f, lo_f), w)
    return np.where(prismatic, np.clip(q, lo, hi), np.where(bounded, w, wrapped_free))


def _wrap_and_clamp(q: FloatArray, lo: FloatArray, hi: FloatArray, bounded: NDArray[np.bool_], prismatic: NDArray[np.bool_]) -> FloatArray:
    """The wrapping and clamping of :func:`limits` for every value of q (..., N) (those inside as well)."""
    with np.errstate(invalid="ignore"):
        wrapped_free = wrap_angle(q)
        lo_f = np.where(bounded, lo, 0.0)
        hi_f = np.where(bounded, hi, 0.0)
        w = lo_f + mod_2pi(q - lo_f)
        w = np.where(w > hi_f, np.where((w - hi_f) <= (lo_f + _TWO_PI - w), hi_f, lo_f), w)
        revolute = np.where(bounded, w, wrapped_free)
        prism = np.where(q > hi, hi, np.where(q < lo, lo, q))
    return np.where(prismatic, prism, revolute)


def blocked_joints(q: FloatArray, dq: FloatArray, joint_limits: FloatArray, prismatic: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """The active set (..., N): joints at a limit (within LIMIT_TOL) that the step dq (rad / m) pushes through it.

    The array form of :func:`rmms_cli.ik.kernel.blocked_joints` (the difference wrapped by :func:`wrap_angle`).
    """
    lo, hi = joint_limits[:, 0], joint_limits[:, 1]
    bounded = np.isfinite(lo) & np.isfinite(hi)
    at_limit = (bounded | prismatic) & ~(((q - lo) > LIMIT_TOL) & ((hi - q) > LIMIT_TOL))
    w = q + dq
    diff = limits(w, joint_limits, prismatic) - w
    diff = np.where(prismatic, diff, wrap_angle(diff))
    return at_limit & (np.abs(diff) > LIMIT_TOL)


# --------------------------------------------------------------------------- starts


def singular_nudge(n: int) -> FloatArray:
    """The fixed, reproducible nudge (n,) added at an exactly singular iterate (rad / scaled length).

    Every element has magnitude :data:`NUDGE_SIZE` with a fixed pseudo-random
    sign pattern (the same for every target and every run), so that all the
    usual singularities (stretched elbow, aligned wrist axes, wrist centre on
    the first axis) are left at once.
    """
    return _nudge(int(n)).copy()


@functools.lru_cache(maxsize=64)
def _nudge(n: int) -> FloatArray:
    signs = np.where(np.random.default_rng(20240531).random(n) < 0.5, -1.0, 1.0)
    return NUDGE_SIZE * signs


_PRIMES = (2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37, 41, 43, 47, 53, 59, 61, 67, 71, 73, 79, 83, 89, 97)
#: Index offset per cycle of the bases, for dimensions beyond the 25th.
_HALTON_CYCLE_OFFSET = 7919


def halton_layout(dim: int) -> tuple[list[int], list[int]]:
    """Per dimension j < dim: the Halton base and the index offset (dimensions beyond the 25th reuse the bases)."""
    return ([_PRIMES[j % len(_PRIMES)] for j in range(dim)],
            [(j // len(_PRIMES)) * _HALTON_CYCLE_OFFSET for j in range(dim)])


def halton_points(index: ArrayLike, dim: int) -> FloatArray:
    """Points (K, dim) of the Halton sequence in [0, 1)^dim at the indices (K,) ≥ 1 (the array form of the
    kernel's :func:`rmms_cli.ik.kernel.restart_start`, the same operations)."""
    k = np.asarray(index, dtype=np.int64).reshape(-1)
    bases, offsets = halton_layout(dim)
    out = np.empty((k.size, dim))
    for j in range(dim):
        base = bases[j]
        i = k + offsets[j]
        f = np.ones(k.size)
        r = np.zeros(k.size)
        while np.any(i > 0):
            f = f / base
            r = r + f * (i % base)
            i = i // base
        out[:, j] = r
    return out


def halton(count: int, dim: int) -> FloatArray:
    """The first ``count`` points (count, dim) of the Halton sequence in [0, 1)^dim, skipping 0."""
    return halton_points(np.arange(1, int(count) + 1), int(dim))


def restart_window(joint_limits: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Where the restart starts lie: the limits, [-π, π] for a joint without them."""
    lo = np.where(np.isfinite(joint_limits[:, 0]), joint_limits[:, 0], -np.pi)
    hi = np.where(np.isfinite(joint_limits[:, 1]), joint_limits[:, 1], np.pi)
    return lo, hi


def restart_shift(n: int, seed: int) -> FloatArray:
    """The seeded random shift (n,) in [0, 1) of the restart starts."""
    return np.random.default_rng(seed).random(n)


def restart_starts(joint_limits: FloatArray, index: ArrayLike, seed: int) -> FloatArray:
    """The starts (K, N) of restarts number ``index`` (K,) ≥ 1: Halton points with a seeded shift modulo 1
    (a Cranley-Patterson rotation), mapped onto :func:`restart_window` (not yet brought inside the limits)."""
    n = joint_limits.shape[0]
    lo, hi = restart_window(joint_limits)
    u = np.fmod(halton_points(index, n) + restart_shift(n, seed), 1.0)
    return lo + (hi - lo) * u


def random_starts(joint_limits: FloatArray, prismatic: NDArray[np.bool_], count: int, seed: int | None) -> FloatArray:
    """The starts (count, N) of the first ``count`` restarts (seed None: 0), inside the limits (unbounded revolute: [-π, π]).

    Like uniform random starts, but spread more evenly, so that a few restarts
    visit the different branches (elbow up/down, wrist flip, ...) of the
    inverse kinematics. The solver computes them one at a time, when needed.
    """
    del prismatic  # the window depends on the limits only
    return restart_starts(joint_limits, np.arange(1, int(count) + 1), 0 if seed is None else int(seed))
