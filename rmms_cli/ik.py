"""Inverse kinematics: closed-loop Newton-Raphson with the pseudoinverse or the singularity-robust inverse.

This follows the paper's section 4 (Kelmar & Khosla, equations (2)-(10)),
with the differences listed under *Where we differ from the paper* below.

The iteration
-------------
Everything is done on the paper's *scaled arm* (:mod:`rmms_cli.jacobian`):
lengths are divided by ``s = DHTable.length_scale()`` (the largest |a_i|,
|d_i|), so position errors, prismatic joint steps, λ and ε are dimensionless
and comparable with the orientation error in radians. One iteration at q_k is

1. ``dx_k = [ (p_d − p(q_k)) / s ;  log(R_d R(q_k)^T) ]`` in the world (base)
   frame, keeping only the task rows (``full``, ``position``, ``planar``,
   masks like ``xyz+yaw``; see :func:`rmms_cli.jacobian.parse_task`).
   The orientation error is the rotation vector (axis · angle, radians) of the
   rotation that takes the current orientation to the desired one, expressed
   in the world frame: the exact geodesic error. Unlike the small-angle form
   ``0.5 Σ x_i × x_di`` (which is ``sin θ`` times the axis and vanishes at
   θ = 180°), it keeps pointing at the target however far away it is, so the
   iteration converges from far-away starts.
2. stop if every element of ``dx_k`` is within ε (and q_k is inside the
   joint limits, which the iteration maintains);
3. ``dq_k = G(q_k) dx_k`` with ``J`` the scaled geometric Jacobian (task rows) and

   * ``pinv``: the Moore-Penrose pseudoinverse — J^-1 when J is square,
     ``J^T (J J^T)^-1`` for a redundant arm (N > M) and the least-squares
     ``(J^T J)^-1 J^T`` when the task has more rows than the arm has joints
     (N < M). The paper's equation (6) prints ``J^T (J^T J)^-1``, which is
     dimensionally wrong for a redundant arm (J^T J is N x N and singular);
     we use the right form.
   * ``sr`` (default): the singularity-robust inverse
     ``J* = J^T (J J^T + λ I)^-1`` (the paper's equation (8), again printed
     with J^T J), with the paper's automatic λ, equation (10):
     ``λ = λ0 (1 − ω_{k+1}/ω_k)`` when ``ω_{k+1}/ω_k < μ``, else 0, where
     ω = sqrt(det(J J^T)) on the scaled arm, μ = 1/√10 and λ0 = 0.1 ε.
     ``damping`` replaces the automatic λ by a fixed value.

   Both are the step ``dq = J^T (J J^T + λI)^-1 dx`` (λ = 0 for pinv; for
   N < M the least-squares ``(J^T J + λI)^-1 J^T dx``), i.e. ``V g(Σ) U^T dx``
   with ``g(σ) = σ / (σ² + λ)`` in terms of the SVD ``J = U Σ V^T``; see
   *Numerics* below for how it is computed.
4. ``q_{k+1} = q_k + α dq_k`` (prismatic steps times s), then the joint limits
   are applied (:func:`apply_limits`). The step length α ∈ (0, 1] comes from
   the line search below; the direction is always that of the chosen method.

Attempts, restarts and the result
---------------------------------
An attempt ends when it converges, when it *stalls* (see below) or after
``max_iter`` (default :data:`DEFAULT_MAX_ITER`) steps. A failed attempt is
followed by the next of ``restarts`` (default :data:`DEFAULT_RESTARTS`)
seeded random starts inside the limits (:func:`random_starts`); the first
attempt starts at ``q0`` if given, else at home (all zeros). The result is
the first (lowest-numbered) converged attempt, or, when none converges, the
attempt that ended with the smallest ``|dx|``, marked not converged.

The restart starts depend on the seed only (``seed=None`` means
:data:`DEFAULT_SEED`): they are the same sequence for every target, so a
target's answer does not depend on the other targets of a batch, on the
chunks of ``rmms ik --targets`` or on where an interrupted run was resumed.

``solve`` and ``solve_batch`` run the same algorithm: ``solve`` with Python
floats (a lean path for one target: no batch dimension, numpy only for the
small linear algebra), ``solve_batch`` with numpy over every running attempt
of every target. ``solve_batch`` runs restart attempts of targets whose first
attempt failed *in parallel* (several starts of one target at once, when the
vector has room) so that the tail of slow targets does not run one attempt
after the other; a parallel attempt is only reported if every lower-numbered
attempt of the target has failed, so the answer is the one of the attempts
run one after the other. The two paths round differently (they are not
bit-identical) but agree in meaning: the same convergence flag, and both
answers pass the independent FK check (tested). ``solve_batch`` gives a
target bit-identical answers whatever the size of the batch it is in.

Backends
--------
Without ``trace``, ``solve`` and ``solve_batch`` run the compiled kernel of
:mod:`rmms_cli.ik_numba` (the single-target algorithm in numba, batches one
target after the other in compiled code) when numba is installed (the
``fast`` extra); otherwise, with ``trace``, or when the environment variable
``RMMS_NO_NUMBA`` is set (to anything but ``""`` or ``"0"``), the numpy code
below. numba is imported on the first solve, never at the import of this
module; :func:`backend` tells which one runs. Both agree in meaning (same
convergence criterion and flag, answers inside the limits, verified by FK),
not bit for bit.

Where we differ from the paper (additions it does not have)
------------------------------------------------------------
The paper's iteration is plain Newton-Raphson from one start. The
*globalisation* below (how far to go along the method's direction, when to
give up an attempt, what to do at joint limits) is ours; the direction of
every step is that of ``--method``.

* **Backtracking line search** on the scaled error ``|dx|²``: the full step
  (α = 1) is tried first; a step that does not decrease ``|dx|²`` is
  rejected and the next trial moves no joint by more than
  :data:`BACKTRACK_STEP` (1 rad, or scaled length) and at most half as far as
  the rejected one. After :data:`MAX_BACKTRACK` rejected trials the attempt
  has *stalled*. (A fixed bound on every step, ``max_step``, is still
  available, default :data:`DEFAULT_MAX_STEP`, i.e. none: measured on 1000
  random targets per arm, a 0.5-1 rad bound needed more restarts, because a
  step dominated by a near-singular direction is shrunk as a whole.)
* **Stall detection**: an attempt also ends when ``|dx|²`` has not fallen
  below :data:`STALL_FACTOR` times its value :data:`STALL_WINDOW` steps
  earlier. An attempt heading for a local minimum of the error (typically
  with a joint at a limit, or near a singular configuration) is given up
  after a few steps instead of running ``max_iter`` steps; restarts are
  therefore cheap, and the default number of restarts is 50 (RTB's ``ik_LM``
  makes up to 100 searches of 30 iterations). Measured: 100 % of 1000 random
  reachable targets on panda, ur5, puma560, rmms_6dof and rmms_7dof.
* **Joint limits**: revolute joints without limits are wrapped into [-π, π);
  revolute joints with limits are first wrapped by a multiple of 2π into the
  window starting at the lower limit, and clamped to the nearer limit if the
  angle still lies outside; prismatic joints are clamped. A solution outside
  the limits can therefore never be reported as converged. In addition, an
  **active set**: a joint that sits at a limit and that the step would push
  through it is taken out of J for that step (its column is zeroed and the
  step recomputed with the same λ), so the other joints do the work instead
  of the clamped step going nowhere (:func:`blocked_joints`). Measured on 1000
  random targets it cut the mean number of restarts per target from 1.5 to
  1.05 on the Panda (tight limits) and from 0.33 to 0.07 on rmms_7dof.
* **Exact singularities**: with the SVD path (below) singular values below
  ``RCOND · max(σ)`` are treated as zero (no step along them), so ``pinv``
  never gives NaN or inf. At an exactly singular iterate (σ_min ≤
  :data:`SINGULAR_RCOND` σ_max) no step reaches the lost directions, so a
  fixed, reproducible nudge of :data:`NUDGE_SIZE` per joint is added, and
  that step is taken without the line search.
* **Damping floor at an exact singularity** for ``sr``: equation (10) needs
  ω_k > 0 and a previous iterate; at the first iteration of an attempt the
  ratio counts as 1 (λ = 0), and when ω is (numerically) zero
  (ω ≤ :data:`OMEGA_FLOOR`) we use λ = λ0, the paper's "magnitude of the
  scale factor at singular points"; otherwise exactly equation (10).
* **Tasks with more rows than joints** (a full pose asked of a 3-DOF arm):
  least-squares step and ω = product of the singular values (sqrt(det(J^T J))).

Numerics
--------
The K x K normal matrix ``A = J J^T`` (K = M ≤ N; ``J^T J`` for N < M) is
shifted by :data:`CHOL_SHIFT` times its largest diagonal element (so that it
is positive definite in floating point even at a singular J; in effect a
λ of 1e-12 relative) and factorised by Cholesky, which also gives
``ω = Π L_ii``. When every pivot² exceeds :data:`CHOL_RCOND` times the
largest diagonal element (J well-conditioned, σ_min/σ_max ≳ 1e-5) the step
is solved from the factor (refactorised with ``+ λI`` when λ > 0);
otherwise J goes to the SVD path of :func:`svd_step`, with exact ω, the
rank cut-off and the singular nudge. ``svd_step``, ``step``, ``sr_lambda``
and ``apply_limits`` are the raw pieces, used as they are by
``rmms experiment singularity``.

Default tolerance
-----------------
ε (:data:`DEFAULT_EPS` = 5e-7) bounds every element of the scaled error, so
the position error is at most ``√3 · 5e-7 · s < 1e-6 · s`` metres and the
orientation error (the rotation angle) at most ``√3 · 5e-7 < 1e-6`` rad.
"""

from __future__ import annotations

import functools
import math
import os
import warnings
import weakref
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import se3
from .dh_table import DHTable
from .errors import RmmsInputError
from .fk import dh_frames
from .jacobian import jacobian_from_frames, manipulability_from_jacobian, scaled_jacobian, task_rows

FloatArray = NDArray[np.float64]

#: Default convergence tolerance on every element of the scaled pose error.
DEFAULT_EPS = 5e-7
#: Default iteration bound per attempt.
DEFAULT_MAX_ITER = 50
#: Default number of restarts (extra attempts from random starts).
DEFAULT_RESTARTS = 50
#: Default largest element of one step (rad, or scaled length for prismatic joints).
DEFAULT_MAX_STEP: float | None = None
#: The paper's threshold on ω_{k+1}/ω_k.
DEFAULT_MU = 1.0 / math.sqrt(10.0)
#: Relative cut-off on singular values (times max σ); smaller ones count as zero.
RCOND = 1e-12
#: At or below this (scaled) manipulability the ratio of equation (10) is undefined: λ = λ0.
OMEGA_FLOOR = 1e-12
#: J counts as exactly singular when its smallest singular value is below this times the largest.
SINGULAR_RCOND = 1e-9
#: Size (rad, or scaled length) of the fixed nudge that moves an exactly singular iterate off the singularity.
NUDGE_SIZE = 0.02
METHODS = ("sr", "pinv")
#: Targets farther than this from the origin (m) are rejected as input errors (no arm reaches them).
MAX_TARGET_DISTANCE = 1e6
#: Seed of the random restarts when ``IKOptions.seed`` is None (every run is reproducible).
DEFAULT_SEED = 0
#: The Cholesky path is used when every pivot² exceeds this times the largest diagonal element of J J^T.
CHOL_RCOND = 1e-10
#: Halvings of a step that does not decrease the error before the attempt counts as stalled.
MAX_BACKTRACK = 4
#: Stall test: an attempt ends when |e|² has not fallen below STALL_FACTOR times its value STALL_WINDOW steps before.
STALL_WINDOW = 5
STALL_FACTOR = 0.9
_TWO_PI = 2.0 * math.pi
#: After a rejected step, the next trial moves no joint by more than this (rad / m).
BACKTRACK_STEP = 1.0
#: A joint is at a limit, or cut by it, within this (rad / m).
LIMIT_TOL = 1e-9
_NONE = np.iinfo(np.int64).max
#: Room for parallel restart attempts in the vector of :func:`solve_batch`: at least this many rows.
PARALLEL_MIN = 16
#: At most this many attempts of one target run at once.
PARALLEL_MAX = 8
#: Relative shift added to J J^T before the Cholesky factorisation (keeps it defined at singular J).
CHOL_SHIFT = 1e-12


@dataclass(frozen=True)
class IKOptions:
    """Settings of the solver (see the module docstring).

    Attributes
    ----------
    method
        ``"sr"`` (singularity-robust, default) or ``"pinv"``.
    eps
        Convergence tolerance on every element of the scaled pose error
        (dimensionless: scaled length or rad); None -> :data:`DEFAULT_EPS`.
    max_iter
        Newton steps per attempt, ≥ 1 (an attempt also ends early when it stalls).
    mu
        Threshold μ on ω_{k+1}/ω_k in equation (10), in (0, 1].
    lambda0
        λ0 of equation (10); None -> 0.1 · eps.
    damping
        Fixed λ ≥ 0 instead of equation (10) (sr only); None -> automatic.
    task
        Task rows: ``full``, ``position``, ``planar``, or a mask like ``xyz+yaw``.
    restarts
        Extra attempts from seeded random starts when an attempt fails, ≥ 0.
    seed
        Seed of the random restarts; None -> :data:`DEFAULT_SEED` (every run is reproducible).
    trace
        Record every iteration in :attr:`IKResult.trace`.
    max_step
        Largest element of one step (rad / scaled length); None (default) -> no fixed
        bound (the line search still shortens steps that do not decrease the error).
    """

    method: str = "sr"
    eps: float | None = None
    max_iter: int = DEFAULT_MAX_ITER
    mu: float = DEFAULT_MU
    lambda0: float | None = None
    damping: float | None = None
    task: str = "full"
    restarts: int = DEFAULT_RESTARTS
    seed: int | None = None
    trace: bool = False
    max_step: float | None = DEFAULT_MAX_STEP

    @property
    def tolerance(self) -> float:
        return DEFAULT_EPS if self.eps is None else float(self.eps)

    @property
    def lambda_0(self) -> float:
        return 0.1 * self.tolerance if self.lambda0 is None else float(self.lambda0)


@dataclass
class IKResult:
    """Outcome of one inverse kinematics problem (SI units).

    Attributes
    ----------
    converged
        True when every element of the scaled task error is within ε and q is
        inside the joint limits.
    q
        (N,) the solution, or the best attempt when not converged (rad / m).
    iterations
        Newton steps of the reported attempt.
    restarts_used
        How many random restarts were made before the reported attempt ended
        (0: the first attempt).
    position_error
        Norm of the task's position rows of ``p_d − p`` in metres (0 without position rows).
    orientation_error
        Norm of the task's rotation rows of ``log(R_d R^T)`` in radians (0 without them).
    manipulability
        ω of the scaled arm (task rows) at q.
    method
        ``"sr"`` or ``"pinv"``.
    trace
        With ``trace=True``: one dict per iteration of every attempt.
    message
        Why it did not converge (empty when it did).
    """

    converged: bool
    q: np.ndarray
    iterations: int
    restarts_used: int
    position_error: float
    orientation_error: float
    manipulability: float
    method: str
    trace: list[dict] | None = None
    message: str = ""


# --------------------------------------------------------------------------- math


def rotation_log(R: ArrayLike) -> FloatArray:
    """Rotation vector (axis · angle) of rotations (..., 3, 3) -> (..., 3), radians, angle in [0, π].

    Accurate near 0 (first-order ``vee(R − R^T)/2``) and near π (axis from the
    symmetric part).
    """
    R = np.asarray(R, dtype=float)
    w = 0.5 * np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], axis=-1)
    sin = np.linalg.norm(w, axis=-1)
    cos = 0.5 * (np.trace(R, axis1=-2, axis2=-1) - 1.0)
    theta = np.arctan2(sin, cos)
    # Small and moderate angles: theta / sin(theta) * w  (-> w as theta -> 0).
    with np.errstate(invalid="ignore", divide="ignore"):
        factor = np.where(sin > 1e-12, theta / np.where(sin > 0, sin, 1.0), 1.0)
    out = factor[..., None] * w
    # Angles above π/2: axis from the symmetric part a a^T = (R_sym − cos I) / (1 − cos).
    near_pi = cos < 0.0
    if np.any(near_pi):
        Rn = R[near_pi]
        cn = cos[near_pi]
        B = (0.5 * (Rn + np.swapaxes(Rn, -1, -2)) - cn[:, None, None] * np.eye(3)) / (1.0 - cn)[:, None, None]
        diag = np.diagonal(B, axis1=-2, axis2=-1)
        k = np.argmax(diag, axis=-1)
        col = np.take_along_axis(B, k[:, None, None], axis=-1)[..., 0]
        axis = col / np.sqrt(np.maximum(np.take_along_axis(diag, k[:, None], axis=-1), 1e-300))
        sign = np.where(np.einsum("...i,...i->...", axis, w[near_pi]) < 0.0, -1.0, 1.0)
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


def sr_lambda(omega: ArrayLike, omega_prev: ArrayLike, lambda0: float, mu: float = DEFAULT_MU) -> FloatArray:
    """The paper's automatic scale factor, equation (10), with a floor at exact singularities.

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


def apply_limits(q: FloatArray, limits: FloatArray, prismatic: NDArray[np.bool_]) -> FloatArray:
    """Bring joint values (..., N) inside the limits (N, 2) (see the module docstring).

    Every value goes through the wrapping arithmetic (a value already inside
    may change in the last place); the solver uses :func:`_limits`, which
    keeps values that are inside exactly, and this function is kept as it is
    for the raw loop of ``rmms experiment singularity``.
    """
    lo, hi = limits[:, 0], limits[:, 1]
    bounded = np.isfinite(lo) & np.isfinite(hi)
    return _wrap_and_clamp(q, lo, hi, bounded, prismatic)


def _limits(q: FloatArray, limits: FloatArray, prismatic: NDArray[np.bool_]) -> FloatArray:
    """:func:`apply_limits`, but values already inside (free revolute joints: in [-π, π)) are kept exactly,
    and only the rows (..., N) with a value outside are computed. Returns a new array."""
    lo, hi = limits[:, 0], limits[:, 1]
    bounded = np.isfinite(lo) & np.isfinite(hi)
    free = ~bounded & ~prismatic
    inside = (q >= np.where(free, -np.pi, lo)) & (q <= np.where(free, np.pi, hi)) & ~(free & (q == np.pi))
    if inside.all():
        return q.copy()
    if q.ndim == 2:
        out = q.copy()
        rows = np.flatnonzero(~inside.all(axis=-1))
        out[rows] = np.where(inside[rows], q[rows], _wrap_and_clamp(q[rows], lo, hi, bounded, prismatic))
        return out
    return np.where(inside, q, _wrap_and_clamp(q, lo, hi, bounded, prismatic))


def _wrap_and_clamp(q: FloatArray, lo: FloatArray, hi: FloatArray, bounded: NDArray[np.bool_], prismatic: NDArray[np.bool_]) -> FloatArray:
    """The wrapping and clamping of :func:`apply_limits` for every value of q (..., N)."""
    two_pi = 2.0 * np.pi
    # Unbounded revolute: wrap into [-pi, pi).
    wrapped_free = np.mod(q + np.pi, two_pi) - np.pi
    # Bounded revolute: wrap into [lo, lo + 2 pi), then clamp to the nearer limit (circularly).
    lo_f = np.where(bounded, lo, 0.0)
    hi_f = np.where(bounded, hi, 0.0)
    w = lo_f + np.mod(q - lo_f, two_pi)
    outside = w > hi_f
    to_hi = w - hi_f
    to_lo = lo_f + two_pi - w
    w = np.where(outside, np.where(to_hi <= to_lo, hi_f, lo_f), w)
    revolute = np.where(bounded, w, wrapped_free)
    prism = np.clip(q, lo, hi)
    return np.where(prismatic, prism, revolute)


def blocked_joints(q: FloatArray, dq: FloatArray, limits: FloatArray, prismatic: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """Joints (..., N) that sit at a limit (within :data:`LIMIT_TOL`) and that the step dq (rad / m) pushes through it.

    "Through" means that :func:`apply_limits` would move ``q + dq`` by more
    than :data:`LIMIT_TOL` (modulo 2π for revolute joints, whose wrapped angle
    may lie inside the window).
    """
    lo, hi = limits[:, 0], limits[:, 1]
    at_limit = ((q - lo) <= LIMIT_TOL) | ((hi - q) <= LIMIT_TOL)
    w = q + dq
    diff = _limits(w, limits, prismatic) - w
    diff = np.where(prismatic, diff, diff - 2.0 * np.pi * np.round(diff / (2.0 * np.pi)))
    return at_limit & (np.abs(diff) > LIMIT_TOL)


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


def halton(count: int, dim: int) -> FloatArray:
    """The first ``count`` points (count, dim) of the Halton sequence in [0, 1)^dim, skipping 0.

    Dimensions beyond the 25th reuse the bases cyclically with a per-cycle digit shift.
    """
    return _halton(int(count), int(dim)).copy()


@functools.lru_cache(maxsize=64)
def _halton(count: int, dim: int) -> FloatArray:
    out = np.empty((count, dim))
    k = np.arange(1, count + 1)
    for j in range(dim):
        base = _PRIMES[j % len(_PRIMES)]
        i = k + (j // len(_PRIMES)) * 7919
        f = np.ones(count)
        r = np.zeros(count)
        while np.any(i > 0):
            f = f / base
            r = r + f * (i % base)
            i = i // base
        out[:, j] = r
    return out


def random_starts(limits: FloatArray, prismatic: NDArray[np.bool_], count: int, seed: int | None) -> FloatArray:
    """``count`` seeded quasi-random joint vectors (count, N) inside the limits (unbounded revolute: [-π, π]).

    The points are a Halton sequence with a seeded random shift (modulo 1,
    a Cranley-Patterson rotation): like uniform random starts, but spread
    more evenly, so that a few restarts visit the different branches
    (elbow up/down, wrist flip, ...) of the inverse kinematics.
    """
    rng = np.random.default_rng(seed)
    n = limits.shape[0]
    lo = np.where(np.isfinite(limits[:, 0]), limits[:, 0], -np.pi)
    hi = np.where(np.isfinite(limits[:, 1]), limits[:, 1], np.pi)
    u = np.mod(halton(count, n) + rng.random(n), 1.0)
    return lo + (hi - lo) * u


def check_options(options: IKOptions) -> None:
    """Raise :class:`RmmsInputError` (source: the CLI option) for an invalid setting."""
    def bad(option: str, message: str) -> RmmsInputError:
        return RmmsInputError(message, source=option)

    if options.method not in METHODS:
        raise bad("--method", f"expected one of {', '.join(METHODS)}, got {options.method!r}")
    eps = options.tolerance
    if not (math.isfinite(eps) and eps > 0):
        raise bad("--eps", f"expected a tolerance > 0, got {eps:g}")
    if isinstance(options.max_iter, bool) or int(options.max_iter) != options.max_iter or options.max_iter < 1:
        raise bad("--max-iter", f"expected an integer ≥ 1, got {options.max_iter!r}")
    if not (math.isfinite(options.mu) and 0 < options.mu <= 1):
        raise bad("--mu", f"expected a threshold in (0, 1], got {options.mu:g}")
    if not (math.isfinite(options.lambda_0) and options.lambda_0 >= 0):
        raise bad("--lambda0", f"expected λ0 ≥ 0, got {options.lambda_0:g}")
    if options.damping is not None and not (math.isfinite(options.damping) and options.damping >= 0):
        raise bad("--damping", f"expected a fixed damping λ ≥ 0, got {options.damping:g}")
    if options.damping is not None and options.method != "sr":
        raise bad("--damping", "a fixed damping applies to --method sr only")
    if isinstance(options.restarts, bool) or int(options.restarts) != options.restarts or options.restarts < 0:
        raise bad("--restarts", f"expected an integer ≥ 0, got {options.restarts!r}")
    if options.max_step is not None and not (math.isfinite(options.max_step) and options.max_step > 0):
        raise bad("--max-step", f"expected a step bound > 0, got {options.max_step:g}")
    task_rows(options.task)


def check_targets(world_T_targets: ArrayLike) -> FloatArray:
    """Targets as a (B, 4, 4) float array.

    Raises
    ------
    RmmsInputError
        For a pose that is not a rigid transform (:func:`rmms_cli.se3.rigid_defect`:
        non-finite, not orthonormal, a reflection, a bad last row) or whose
        position is farther than :data:`MAX_TARGET_DISTANCE` m from the origin.
    """
    T = np.asarray(world_T_targets, dtype=float)
    if T.ndim == 2:
        T = T[None]
    if T.ndim != 3 or T.shape[-2:] != (4, 4):
        raise RmmsInputError(f"expected target poses of shape (B, 4, 4), got {T.shape}", source="target")
    if T.shape[0] == 1 and _plainly_fine(T[0].tolist()):
        return T
    # Vectorized screen (the same tests as se3.rigid_defect); the message comes from rigid_defect.
    with np.errstate(invalid="ignore", over="ignore"):
        R = T[:, :3, :3]
        ortho = np.max(np.abs(np.einsum("bji,bjk->bik", R, R) - np.eye(3)), axis=(1, 2)) if T.shape[0] else np.zeros(0)
        det = np.linalg.det(R) if T.shape[0] else np.zeros(0)
        last = np.max(np.abs(T[:, 3] - (0.0, 0.0, 0.0, 1.0)), axis=1) if T.shape[0] else np.zeros(0)
        dist = np.linalg.norm(T[:, :3, 3], axis=-1)
    suspect = ~np.all(np.isfinite(T), axis=(1, 2)) | ~(ortho <= se3.RIGID_TOL) | ~(np.abs(det - 1.0) <= se3.RIGID_TOL) | ~(last <= se3.RIGID_TOL)
    for b in np.flatnonzero(suspect | ~(dist <= MAX_TARGET_DISTANCE)):
        where = "target" if T.shape[0] == 1 else f"target {b + 1}"
        defect = se3.rigid_defect(T[b])
        if defect is not None:
            raise RmmsInputError(f"not a rigid transform: {defect}", source=where)
        if not dist[b] <= MAX_TARGET_DISTANCE:
            raise RmmsInputError(
                f"target position is {dist[b]:.3g} m from the origin; expected at most {MAX_TARGET_DISTANCE:g} m", source=where
            )
    return T


def _plainly_fine(T: list[list[float]]) -> bool:
    """True when one pose (nested lists) passes every test of :func:`check_targets` (Python floats, no message)."""
    (a, b, c, x), (d, e, f, y), (g, h, i, z), last = T
    tol = se3.RIGID_TOL
    if not all(math.isfinite(v) for v in (a, b, c, x, d, e, f, y, g, h, i, z)):
        return False
    if max(abs(last[0]), abs(last[1]), abs(last[2]), abs(last[3] - 1.0)) > tol:
        return False
    gram = (
        a * a + d * d + g * g - 1.0, b * b + e * e + h * h - 1.0, c * c + f * f + i * i - 1.0,
        a * b + d * e + g * h, a * c + d * f + g * i, b * c + e * f + h * i,
    )
    if max(abs(v) for v in gram) > tol:
        return False
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    return abs(det - 1.0) <= tol and math.sqrt(x * x + y * y + z * z) <= MAX_TARGET_DISTANCE


# --------------------------------------------------------------------------- single target: Python floats


class _Arm:
    """Constants of one DH table for the lean single-target path, as Python floats and lists.

    Attributes hold the DH parameters (``theta``, ``d``, ``a``, ``cos α``, ``sin α``),
    the base columns, the tool rotation/translation, the scale s (m), the
    limits and the task rows, so that one iteration makes no numpy call in the
    well-conditioned case.
    """

    def __init__(self, dh: DHTable, rows: NDArray[np.intp]):
        self.n = dh.n_joints
        self.modified = dh.convention == "modified"
        self.prismatic = [bool(v) for v in dh.prismatic]
        self.theta = dh.theta.tolist()
        self.d = dh.d.tolist()
        self.a = dh.a.tolist()
        self.ca = np.cos(dh.alpha).tolist()
        self.sa = np.sin(dh.alpha).tolist()
        b = dh.base.tolist()
        self.base = (b[0][0], b[1][0], b[2][0], b[0][1], b[1][1], b[2][1], b[0][2], b[1][2], b[2][2], b[0][3], b[1][3], b[2][3])
        t = dh.tool.tolist()
        self.tool_R = [t[0][:3], t[1][:3], t[2][:3]]
        self.tool_p = [t[0][3], t[1][3], t[2][3]]
        self.scale = float(dh.length_scale())
        self.inv_s = 1.0 / self.scale
        lo = dh.limits[:, 0]
        hi = dh.limits[:, 1]
        self.lo = lo.tolist()
        self.hi = hi.tolist()
        self.bounded = (np.isfinite(lo) & np.isfinite(hi)).tolist()
        self.col_scale = np.where(dh.prismatic, self.scale, 1.0).tolist()
        self.rows = [int(r) for r in rows]
        self.m = len(self.rows)
        self.full = self.rows == [0, 1, 2, 3, 4, 5]
        # Per joint: prismatic, θ offset (prismatic: (cos θ, sin θ)), d offset, a, cos α, sin α, Rx(α) not identity.
        self.joints = [
            (pr, (math.cos(th), math.sin(th)) if pr else th, d, a, ca, sa, not (ca == 1.0 and sa == 0.0))
            for pr, th, d, a, ca, sa in zip(self.prismatic, self.theta, self.d, self.a, self.ca, self.sa)
        ]
        self.tool_identity = bool(np.array_equal(dh.tool, np.eye(4)))
        self.any_prismatic = any(self.prismatic)
        # Windows in which a joint value is kept as it is (free revolute joints: [-π, π)).
        free = ~np.isfinite(lo) | ~np.isfinite(hi)
        self.win_lo = np.where(free & ~dh.prismatic, -math.pi, lo).tolist()
        self.win_hi = np.where(free & ~dh.prismatic, math.nextafter(math.pi, 0.0), hi).tolist()

    def limit(self, q: list[float]) -> list[float]:
        """:func:`apply_limits` on one joint vector (list, rad / m)."""
        for v, lo, hi in zip(q, self.win_lo, self.win_hi):
            if not lo <= v <= hi:
                return [self.limit_one(j, v) for j, v in enumerate(q)]
        return q

    def blocked(self, q: list[float], dq: list[float]) -> list[int]:
        """Joints that sit at a limit and that the step dq (scaled units) pushes through it (see :func:`blocked_joints`)."""
        out = []
        for j, (v, d, c) in enumerate(zip(q, dq, self.col_scale)):
            if not (self.bounded[j] or self.prismatic[j]):
                continue
            if v - self.lo[j] > LIMIT_TOL and self.hi[j] - v > LIMIT_TOL:
                continue
            w = v + d * c
            diff = self.limit_one(j, w) - w
            if not self.prismatic[j]:
                diff -= _TWO_PI * round(diff / _TWO_PI)
            if abs(diff) > LIMIT_TOL:
                out.append(j)
        return out

    def limit_one(self, j: int, v: float) -> float:
        lo, hi = self.lo[j], self.hi[j]
        if self.prismatic[j]:
            return hi if v > hi else (lo if v < lo else v)
        if not self.bounded[j]:
            if -math.pi <= v < math.pi:
                return v
            return math.fmod(math.fmod(v + math.pi, _TWO_PI) + _TWO_PI, _TWO_PI) - math.pi
        if lo <= v <= hi:
            return v
        w = lo + math.fmod(math.fmod(v - lo, _TWO_PI) + _TWO_PI, _TWO_PI)
        if w > hi:
            w = hi if (w - hi) <= (lo + _TWO_PI - w) else lo
        return w

    def kinematics(self, q: list[float]) -> tuple[tuple[float, float, float], list[float], list[tuple[float, ...]]]:
        """Tool position p (3, m), rotation R (9, row-major) and the joint axes at q.

        The axes are ``(z0, z1, z2, o0, o1, o2)`` per joint (unit axis and a point
        on it, world frame); :meth:`jacobian` turns them into the scaled Jacobian.
        The same products as :func:`rmms_cli.fk.dh_frames` (column form).
        """
        x0, x1, x2, y0, y1, y2, z0, z1, z2, p0, p1, p2 = self.base
        axes = []
        append = axes.append
        modified = self.modified
        cos, sin = math.cos, math.sin
        if not modified and not self.any_prismatic:  # the common case, without the per-joint branches
            for v, (_, th0, d, a, ca, sa, rot_alpha) in zip(q, self.joints):
                append((z0, z1, z2, p0, p1, p2))
                c = cos(th0 + v)
                s = sin(th0 + v)
                x0, y0 = c * x0 + s * y0, c * y0 - s * x0
                x1, y1 = c * x1 + s * y1, c * y1 - s * x1
                x2, y2 = c * x2 + s * y2, c * y2 - s * x2
                if d != 0.0:
                    p0 += d * z0
                    p1 += d * z1
                    p2 += d * z2
                if a != 0.0:
                    p0 += a * x0
                    p1 += a * x1
                    p2 += a * x2
                if rot_alpha:
                    y0, z0 = ca * y0 + sa * z0, ca * z0 - sa * y0
                    y1, z1 = ca * y1 + sa * z1, ca * z1 - sa * y1
                    y2, z2 = ca * y2 + sa * z2, ca * z2 - sa * y2
            return self._tool_pose(x0, x1, x2, y0, y1, y2, z0, z1, z2, p0, p1, p2, axes)
        for v, (prism, th0, d0, a, ca, sa, rot_alpha) in zip(q, self.joints):
            if prism:
                c, s, d = th0[0], th0[1], d0 + v
            else:
                c, s, d = cos(th0 + v), sin(th0 + v), d0
            if modified:
                if rot_alpha:
                    y0, z0 = ca * y0 + sa * z0, ca * z0 - sa * y0
                    y1, z1 = ca * y1 + sa * z1, ca * z1 - sa * y1
                    y2, z2 = ca * y2 + sa * z2, ca * z2 - sa * y2
                if a != 0.0:
                    p0 += a * x0
                    p1 += a * x1
                    p2 += a * x2
                append((z0, z1, z2, p0, p1, p2))
                x0, y0 = c * x0 + s * y0, c * y0 - s * x0
                x1, y1 = c * x1 + s * y1, c * y1 - s * x1
                x2, y2 = c * x2 + s * y2, c * y2 - s * x2
                if d != 0.0:
                    p0 += d * z0
                    p1 += d * z1
                    p2 += d * z2
            else:
                append((z0, z1, z2, p0, p1, p2))
                x0, y0 = c * x0 + s * y0, c * y0 - s * x0
                x1, y1 = c * x1 + s * y1, c * y1 - s * x1
                x2, y2 = c * x2 + s * y2, c * y2 - s * x2
                if d != 0.0:
                    p0 += d * z0
                    p1 += d * z1
                    p2 += d * z2
                if a != 0.0:
                    p0 += a * x0
                    p1 += a * x1
                    p2 += a * x2
                if rot_alpha:
                    y0, z0 = ca * y0 + sa * z0, ca * z0 - sa * y0
                    y1, z1 = ca * y1 + sa * z1, ca * z1 - sa * y1
                    y2, z2 = ca * y2 + sa * z2, ca * z2 - sa * y2
        return self._tool_pose(x0, x1, x2, y0, y1, y2, z0, z1, z2, p0, p1, p2, axes)

    def _tool_pose(self, x0, x1, x2, y0, y1, y2, z0, z1, z2, p0, p1, p2, axes):  # noqa: ANN001, ANN202
        """(P, R, axes) of :meth:`kinematics` from the columns of world_T_dhN (applies the tool)."""
        if self.tool_identity:
            return (p0, p1, p2), [x0, y0, z0, x1, y1, z1, x2, y2, z2], axes
        (t00, t01, t02), (t10, t11, t12), (t20, t21, t22) = self.tool_R
        tp0, tp1, tp2 = self.tool_p
        P = (p0 + x0 * tp0 + y0 * tp1 + z0 * tp2, p1 + x1 * tp0 + y1 * tp1 + z1 * tp2, p2 + x2 * tp0 + y2 * tp1 + z2 * tp2)
        R = [
            x0 * t00 + y0 * t10 + z0 * t20, x0 * t01 + y0 * t11 + z0 * t21, x0 * t02 + y0 * t12 + z0 * t22,
            x1 * t00 + y1 * t10 + z1 * t20, x1 * t01 + y1 * t11 + z1 * t21, x1 * t02 + y1 * t12 + z1 * t22,
            x2 * t00 + y2 * t10 + z2 * t20, x2 * t01 + y2 * t11 + z2 * t21, x2 * t02 + y2 * t12 + z2 * t22,
        ]
        return P, R, axes

    def jacobian(self, P: tuple[float, float, float], axes: list[tuple[float, ...]]) -> FloatArray:
        """(M, N) scaled Jacobian (task rows) from the tool position and the axes of :meth:`kinematics`."""
        P0, P1, P2 = P
        inv_s = self.inv_s
        flat: list[float] = []
        extend = flat.extend
        for (a0, a1, a2, o0, o1, o2), prism in zip(axes, self.prismatic):
            if prism:
                extend((a0, a1, a2, 0.0, 0.0, 0.0))
            else:
                r0 = P0 - o0
                r1 = P1 - o1
                r2 = P2 - o2
                extend(((a1 * r2 - a2 * r1) * inv_s, (a2 * r0 - a0 * r2) * inv_s, (a0 * r1 - a1 * r0) * inv_s, a0, a1, a2))
        J = np.fromiter(flat, float, 6 * self.n).reshape(self.n, 6).T  # one column per joint
        return J if self.full else J[self.rows]


def _task_rows(task: "str | tuple[int, ...] | list[int]") -> NDArray[np.intp]:
    """:func:`rmms_cli.jacobian.task_rows`, memoised (read-only result)."""
    return _task_rows_cached(task if isinstance(task, str) else tuple(int(r) for r in task))


@functools.lru_cache(maxsize=64)
def _task_rows_cached(task: str | tuple[int, ...]) -> NDArray[np.intp]:
    rows = task_rows(task)
    rows.setflags(write=False)
    return rows


_ARM_CACHE: dict[tuple[int, tuple[int, ...]], tuple["weakref.ref[DHTable]", _Arm]] = {}


def _arm_for(dh: DHTable, rows: NDArray[np.intp]) -> _Arm:
    """:class:`_Arm` of a table and task rows, built once per table object (DHTable is frozen)."""
    key = (id(dh), tuple(int(r) for r in rows))
    hit = _ARM_CACHE.get(key)
    if hit is not None and hit[0]() is dh:
        return hit[1]
    arm = _Arm(dh, rows)
    if len(_ARM_CACHE) > 64:
        _ARM_CACHE.clear()
    try:
        _ARM_CACHE[key] = (weakref.ref(dh), arm)
    except TypeError:  # pragma: no cover - a table type without weak references: no cache
        pass
    return arm


def _rotation_log_py(r: list[float]) -> tuple[float, float, float]:
    """:func:`rotation_log` of one rotation given row-major as 9 floats -> 3 floats (rad)."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = r
    w0 = 0.5 * (r21 - r12)
    w1 = 0.5 * (r02 - r20)
    w2 = 0.5 * (r10 - r01)
    sin = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    cos = 0.5 * (r00 + r11 + r22 - 1.0)
    theta = math.atan2(sin, cos)
    if cos >= 0.0:
        f = theta / sin if sin > 1e-12 else 1.0
        return f * w0, f * w1, f * w2
    k = 1.0 / (1.0 - cos)
    B = (
        ((r00 - cos) * k, 0.5 * (r01 + r10) * k, 0.5 * (r02 + r20) * k),
        (0.5 * (r01 + r10) * k, (r11 - cos) * k, 0.5 * (r12 + r21) * k),
        (0.5 * (r02 + r20) * k, 0.5 * (r12 + r21) * k, (r22 - cos) * k),
    )
    j = 0 if (B[0][0] >= B[1][1] and B[0][0] >= B[2][2]) else (1 if B[1][1] >= B[2][2] else 2)
    n = math.sqrt(max(B[j][j], 1e-300))
    a0, a1, a2 = B[0][j] / n, B[1][j] / n, B[2][j] / n
    if a0 * w0 + a1 * w1 + a2 * w2 < 0.0:
        theta = -theta
    return theta * a0, theta * a1, theta * a2


def _cholesky_py(A: list[list[float]]) -> list[list[float]] | None:
    """Lower Cholesky factor of a small symmetric matrix (lists), or None when a pivot is not
    clearly positive (below :data:`CHOL_RCOND` times the largest diagonal element)."""
    n = len(A)
    tiny = CHOL_RCOND * max(A[i][i] for i in range(n))
    L = [[0.0] * n for _ in range(n)]
    for j in range(n):
        Lj = L[j]
        s = A[j][j] - sum(v * v for v in Lj[:j])
        if not s > tiny:
            return None
        piv = math.sqrt(s)
        Lj[j] = piv
        inv = 1.0 / piv
        for i in range(j + 1, n):
            Li = L[i]
            Li[j] = (A[i][j] - sum(Li[k] * Lj[k] for k in range(j))) * inv
    return L


def _cho_solve_py(L: list[list[float]], b: list[float]) -> list[float]:
    """Solve L L^T x = b (lists)."""
    n = len(b)
    y = [0.0] * n
    for i in range(n):
        Li = L[i]
        y[i] = (b[i] - sum(Li[k] * y[k] for k in range(i))) / Li[i]
    x = [0.0] * n
    for i in range(n - 1, -1, -1):
        x[i] = (y[i] - sum(L[k][i] * x[k] for k in range(i + 1, n))) / L[i][i]
    return x


_EYE = [np.eye(k) for k in range(7)]  # K = min(M, N) ≤ 6
try:  # the gufuncs behind np.linalg.cholesky / np.linalg.solve, without their per-call checks (~3 µs each)
    from numpy.linalg import _umath_linalg

    _cholesky = _umath_linalg.cholesky_lo
    _solve1 = _umath_linalg.solve1
except (ImportError, AttributeError):  # pragma: no cover - other numpy layouts
    _cholesky = np.linalg.cholesky
    _solve1 = np.linalg.solve


def _sr_lambda_py(omega: float, omega_prev: float, lambda0: float, mu: float) -> float:
    """:func:`sr_lambda` for Python floats (omega_prev NaN: no previous iterate)."""
    if omega <= OMEGA_FLOOR:
        return lambda0
    ratio = omega / omega_prev if (omega_prev > 0.0 and math.isfinite(omega_prev)) else 1.0
    return lambda0 * (1.0 - ratio) if ratio < mu else 0.0


def _direction(Jr: FloatArray, e: FloatArray, lam_of: "Callable[[float], float]") -> tuple[FloatArray, float, float, bool]:
    """The Newton direction ``J^T (J J^T + λI)^-1 e`` (or the least-squares form for M > N) of one problem.

    Parameters
    ----------
    Jr
        (M, N) scaled Jacobian, task rows.
    e
        (M,) scaled task error.
    lam_of
        λ as a function of ω (the method: 0, a fixed value or equation (10)).

    Returns
    -------
    dq, omega, lam, singular
        (N,) step in scaled joint units; ω; the λ used; True when J is exactly
        singular (σ_min ≤ :data:`SINGULAR_RCOND` σ_max, the nudge applies).

    Notes
    -----
    Well-conditioned J (every Cholesky pivot of the M x M (or N x N) normal
    matrix above :data:`CHOL_RCOND` times its largest diagonal element): a
    Cholesky factorisation gives ω and np.linalg.solve the step. Otherwise the
    SVD of :func:`svd_step` (rank cut-off, exact ω).
    """
    M, N = Jr.shape
    if M <= N:
        A = Jr @ Jr.T
    else:
        A = Jr.T @ Jr
    K = A.shape[0]
    dmax = max(A.diagonal().tolist())
    A += (CHOL_SHIFT * dmax) * _EYE[K]
    piv = _cholesky(A).diagonal().tolist()
    if min(piv) ** 2 > CHOL_RCOND * dmax:  # False for NaN
        omega = math.prod(piv)
        lam = lam_of(omega)
        if lam > 0.0:
            A += lam * _EYE[K]
        if M <= N:
            return _solve1(A, e) @ Jr, omega, lam, False
        return _solve1(A, e @ Jr), omega, lam, False
    U, S, Vt = np.linalg.svd(Jr, full_matrices=False)
    omega = float(np.prod(S))
    lam = lam_of(omega)
    return svd_step(U, S, Vt, e, lam), omega, lam, bool(S[-1] <= SINGULAR_RCOND * S[0])


def _solve_one(dh: DHTable, target: FloatArray, start: FloatArray, options: IKOptions) -> IKResult:
    """The single-target solver (Python floats; numpy only for the small linear algebra)."""
    rows = _task_rows(options.task)
    arm = _arm_for(dh, rows)
    rows_l = arm.rows
    s = arm.scale
    eps = options.tolerance
    lambda0 = options.lambda_0
    mu = options.mu
    col_scale = arm.col_scale
    nudge = (singular_nudge(arm.n) * np.asarray(col_scale)).tolist()
    max_step = options.max_step
    Td = np.asarray(target, dtype=float).tolist()
    pd = (Td[0][3], Td[1][3], Td[2][3])
    Rd = (Td[0][:3], Td[1][:3], Td[2][:3])
    rot_task = any(r >= 3 for r in rows_l)
    trace: list[dict] | None = [] if options.trace else None
    if options.method == "pinv":
        def lam_of(omega: float) -> float:
            return 0.0
    elif options.damping is not None:
        fixed = float(options.damping)

        def lam_of(omega: float) -> float:
            return fixed
    else:
        def lam_of(omega: float) -> float:
            return _sr_lambda_py(omega, omega_prev, lambda0, mu)

    full = arm.full
    (d00, d01, d02), (d10, d11, d12), (d20, d21, d22) = Rd
    inv_s = 1.0 / s

    def evaluate(q: list[float]):
        """Scaled task error e, |e|², max |e_i| and the (P, axes) state at q."""
        P, R, axes = arm.kinematics(q)
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = R
        e6 = [(pd[0] - P[0]) * inv_s, (pd[1] - P[1]) * inv_s, (pd[2] - P[2]) * inv_s]
        if rot_task:
            # R_d R^T, row-major
            e6.extend(_rotation_log_py((
                d00 * r00 + d01 * r01 + d02 * r02, d00 * r10 + d01 * r11 + d02 * r12, d00 * r20 + d01 * r21 + d02 * r22,
                d10 * r00 + d11 * r01 + d12 * r02, d10 * r10 + d11 * r11 + d12 * r12, d10 * r20 + d11 * r21 + d12 * r22,
                d20 * r00 + d21 * r01 + d22 * r02, d20 * r10 + d21 * r11 + d22 * r12, d20 * r20 + d21 * r21 + d22 * r22,
            )))
        else:
            e6.extend((0.0, 0.0, 0.0))
        e = e6 if full else [e6[k] for k in rows_l]
        f = 0.0
        err = 0.0
        for v in e:
            f += v * v
            if abs(v) > err:
                err = abs(v)
        return e, f, err, (P, axes)

    best_f = math.inf
    best = None
    restarts = int(options.restarts)
    starts = None
    for attempt in range(restarts + 1):
        if attempt == 0:
            q = arm.limit([float(v) for v in start])
        else:
            if starts is None:
                starts = random_starts(dh.limits, dh.prismatic, restarts, _seed(options.seed))
            q = arm.limit(starts[attempt - 1].tolist())
        e, f, err, cols = evaluate(q)
        omega_prev = math.nan
        hist = [f]
        it = 0
        converged = False
        while True:
            if err <= eps:
                converged = True
                if trace is not None:
                    trace.append({"attempt": attempt, "iteration": it, "max_error": err, "lambda": 0.0, "step": 0.0,
                                  "manipulability": float(manipulability_from_jacobian(arm.jacobian(*cols)))})
                break
            if it >= options.max_iter:
                break
            Jr = arm.jacobian(*cols)
            e_arr = np.fromiter(e, float, len(e))
            dq, omega, lam, singular = _direction(Jr, e_arr, lam_of)
            dq = dq.tolist()
            blocked = arm.blocked(q, dq)
            if blocked:  # active set: joints held at a limit leave J for this step
                Jr = Jr.copy()
                Jr[:, blocked] = 0.0
                dq = _direction(Jr, e_arr, lambda _omega: lam)[0].tolist()
            if max_step is not None:
                big = max(abs(v) for v in dq)
                if big > max_step:
                    k = max_step / big
                    dq = [v * k for v in dq]
            if singular:
                dq_si = [v * c + nv for v, c, nv in zip(dq, col_scale, nudge)]
            else:
                dq_si = [v * c for v, c in zip(dq, col_scale)]
            if trace is not None:
                trace.append({"attempt": attempt, "iteration": it, "max_error": err, "manipulability": omega, "lambda": lam,
                              "step": max(abs(v) for v in dq_si)})
            big_si = max(max(abs(v) for v in dq_si), 1e-300)
            if singular:
                f = math.inf  # the nudged step off an exact singularity is taken as it is
            alpha = 1.0
            accepted = False
            for _ in range(MAX_BACKTRACK + 1):
                q_t = arm.limit([a + alpha * b for a, b in zip(q, dq_si)])
                e_t, f_t, err_t, cols_t = evaluate(q_t)
                if f_t < f:
                    accepted = True
                    break
                alpha = min(0.5 * alpha, BACKTRACK_STEP / big_si)
            it += 1
            omega_prev = omega
            if not accepted:
                break
            q, e, f, err, cols = q_t, e_t, f_t, err_t, cols_t
            hist.append(f)
            if err > eps and it >= STALL_WINDOW and f > STALL_FACTOR * hist[it - STALL_WINDOW]:
                break
        if converged:
            best = (q, it, attempt, True, e, cols)
            break
        if f < best_f:
            best_f = f
            best = (q, it, attempt, False, e, cols)
    q, it, attempt_used, converged, e, (P, axes) = best
    pos_err = s * math.sqrt(sum(v * v for v, k in zip(e, rows_l) if k < 3))
    rot_err = math.sqrt(sum(v * v for v, k in zip(e, rows_l) if k >= 3))
    omega = float(manipulability_from_jacobian(arm.jacobian(P, axes)))
    restarts_used = attempt_used if converged else restarts
    message = "" if converged else _failure_message(options, restarts_used, pos_err, rot_err)
    return IKResult(converged=converged, q=np.array(q), iterations=it, restarts_used=restarts_used, position_error=pos_err,
                    orientation_error=rot_err, manipulability=omega, method=options.method, trace=trace, message=message)


def _failure_message(options: IKOptions, restarts_used: int, pos_err: float, rot_err: float) -> str:
    return (
        f"did not converge to eps = {options.tolerance:g} within {options.max_iter} iterations "
        f"per attempt and {restarts_used} restart(s); best attempt: position error "
        f"{pos_err:.3g} m, orientation error {rot_err:.3g} rad"
    )


def _seed(seed: int | None) -> int:
    """The seed of the random restarts: ``seed``, or :data:`DEFAULT_SEED` when None."""
    return DEFAULT_SEED if seed is None else seed

# --------------------------------------------------------------------------- solver


def solve(
    dh: DHTable,
    world_T_target: np.ndarray,
    q0: np.ndarray | None = None,
    options: IKOptions = IKOptions(),
    *,
    backend: str = "auto",
) -> IKResult:
    """Solve the inverse kinematics for one target pose.

    Parameters
    ----------
    dh
        DH table of the arm (SI).
    world_T_target
        (4, 4) desired world_T_tool (m).
    q0
        (N,) start (rad / m); None -> home (zeros). Brought inside the limits first.
    options
        Solver settings.
    backend
        ``"auto"`` (the compiled code when numba is available, see :func:`backend`)
        or ``"numpy"`` (always the numpy code).

    Returns
    -------
    IKResult
        The same algorithm as :func:`solve_batch` on a lean single-target path
        (Python floats): the same convergence flag as
        ``solve_batch(dh, world_T_target[None], q0, options)[0]``, not
        necessarily bit-identical numbers.

    Raises
    ------
    RmmsInputError
        For invalid options, a non-rigid or absurdly far target, or a q0 of the wrong length.
    """
    check_options(options)
    if np.shape(world_T_target) != (4, 4):
        raise RmmsInputError(f"expected a target pose of shape (4, 4), got {np.shape(world_T_target)}", source="target")
    target = check_targets(world_T_target)
    N = dh.n_joints
    if q0 is None:
        start = np.zeros(N)
    else:
        start = np.asarray(q0, dtype=float)
        if start.shape != (N,):
            raise RmmsInputError(f"expected {N} joint values per start, got shape {start.shape}", source="--q0")
        if not np.all(np.isfinite(start)):
            raise RmmsInputError("start joint values must be finite", source="--q0")
    fast = _compiled(options, dh, backend)
    if fast is not None:
        return fast.solve_one(dh, target[0], start, options)
    return _solve_one(dh, target[0], start, options)


def solve_batch(
    dh: DHTable,
    world_T_targets: np.ndarray,
    q0: np.ndarray | None = None,
    options: IKOptions = IKOptions(),
    *,
    backend: str = "auto",
) -> list[IKResult]:
    """Solve many targets at once, vectorized across targets.

    Each round is one numpy pass (FK, error, Jacobian, step) over every
    running attempt: one row per (target, attempt), each with its own λ, ω
    history, step length, iteration count and stall history. Restart attempts
    of a target whose first attempt failed run several at a time when the
    vector has room; the reported attempt is the lowest-numbered one that
    converges, as if they had run one after the other (see the module
    docstring). The restart starts depend on ``options.seed`` only, so a
    target's answer is bit-identical whatever batch it is in, and agrees in
    meaning with ``solve`` (same convergence flag, both verified by FK).

    Parameters
    ----------
    dh
        DH table of the arm (SI).
    world_T_targets
        (B, 4, 4) desired poses (m).
    q0
        None (home), (N,) shared start, or (B, N) one start per target (rad / m).
    options
        Solver settings.
    backend
        ``"auto"`` (the compiled code when numba is available, see :func:`backend`)
        or ``"numpy"`` (always the numpy code).

    Returns
    -------
    list of IKResult
        In input order.
    """
    check_options(options)
    targets = check_targets(world_T_targets)
    B, N = targets.shape[0], dh.n_joints
    if q0 is None:
        start = np.zeros((B, N))
    else:
        q0 = np.asarray(q0, dtype=float)
        if q0.shape not in ((N,), (B, N)):
            raise RmmsInputError(f"expected {N} joint values per start, got shape {q0.shape}", source="--q0")
        if not np.all(np.isfinite(q0)):
            raise RmmsInputError("start joint values must be finite", source="--q0")
        start = np.broadcast_to(q0, (B, N)).astype(float)
    if B == 0:
        return []
    fast = _compiled(options, dh, backend)
    if fast is not None:
        return fast.solve_many(dh, targets, np.ascontiguousarray(start), options)
    return _solve_many(dh, targets, start, options)


# --------------------------------------------------------------------------- optional compiled backend

#: Environment variable: set to anything but "" or "0" to keep solve / solve_batch on the numpy code.
NO_NUMBA_ENV = "RMMS_NO_NUMBA"
_COMPILED: object = None  # rmms_cli.ik_numba once imported, False when it cannot be, None before the first try


def _compiled_module():  # noqa: ANN202
    """:mod:`rmms_cli.ik_numba`, imported on first use, or None (numba missing or unusable, or RMMS_NO_NUMBA set)."""
    global _COMPILED
    if os.environ.get(NO_NUMBA_ENV, "") not in ("", "0"):
        return None
    if _COMPILED is None:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                from . import ik_numba
            _COMPILED = ik_numba
        except Exception:  # noqa: BLE001 - no numba, a broken install, or no place for its cache: numpy path
            _COMPILED = False
    return _COMPILED or None


#: Values of the ``backend`` argument of :func:`solve` and :func:`solve_batch`.
BACKENDS = ("auto", "numpy")


def _compiled(options: IKOptions, dh: DHTable, backend: str = "auto"):  # noqa: ANN202
    """The compiled backend for these options and this arm, or None (``trace`` stays on the Python path)."""
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    if backend == "numpy" or options.trace or dh.n_joints == 0:
        return None
    return _compiled_module()


def backend() -> str:
    """The backend :func:`solve` and :func:`solve_batch` use (without ``trace``): ``"numba"`` or ``"numpy"``.

    ``"numba"`` when numba is installed (the ``fast`` extra) and the environment
    variable ``RMMS_NO_NUMBA`` is unset, empty or ``0``; asking imports numba
    (not the compiled code, which is loaded or compiled on the first solve).
    """
    return "numba" if _compiled_module() is not None else "numpy"


# --------------------------------------------------------------------------- many targets: numpy over attempts


def _normal_matrix(Jr: FloatArray) -> FloatArray:
    """(S, M, N) -> the (S, K, K) normal matrices J J^T (M ≤ N) or J^T J (M > N), K = min(M, N)."""
    M, N = Jr.shape[-2:]
    Jt = np.swapaxes(Jr, -1, -2)
    return Jr @ Jt if M <= N else Jt @ Jr


def _directions(
    Jr: FloatArray, e: FloatArray, method: str, damping: float | None, omega_prev: FloatArray, lambda0: float, mu: float
) -> tuple[FloatArray, FloatArray, FloatArray, NDArray[np.bool_]]:
    """:func:`_direction` for a stack of problems.

    Parameters
    ----------
    Jr
        (S, M, N) scaled Jacobians (task rows).
    e
        (S, M) scaled task errors.
    method, damping, lambda0, mu
        As in :class:`IKOptions`.
    omega_prev
        (S,) ω at the previous iterate of each attempt (NaN: none).

    Returns
    -------
    dq, omega, lam, singular
        (S, N) steps (scaled joint units), (S,) ω, (S,) λ, (S,) exactly singular.
    """
    S, M, N = Jr.shape
    A = _normal_matrix(Jr)
    K = A.shape[-1]
    diag = np.diagonal(A, axis1=-2, axis2=-1)
    dmax = diag.max(axis=-1)
    eye = np.eye(K)
    A = A + (CHOL_SHIFT * dmax)[:, None, None] * eye
    with np.errstate(invalid="ignore"):
        L = _cholesky(A)  # NaN rows (never expected: A is shifted to be positive definite) take the SVD path
    piv = np.diagonal(L, axis1=-2, axis2=-1)
    ok = piv.min(axis=-1) ** 2 > CHOL_RCOND * dmax
    omega = np.prod(piv, axis=-1)
    dq = np.zeros((S, N))
    singular = np.zeros(S, dtype=bool)
    bad = np.flatnonzero(~ok)
    if bad.size:
        U, Sv, Vt = np.linalg.svd(Jr[bad], full_matrices=False)
        omega[bad] = np.prod(Sv, axis=-1)
        singular[bad] = Sv[:, -1] <= SINGULAR_RCOND * Sv[:, 0]
    if method == "pinv":
        lam = np.zeros(S)
    elif method == "given":  # λ given per problem (the re-solve without the joints held at a limit)
        lam = np.asarray(damping, dtype=float)
    elif damping is not None:
        lam = np.full(S, float(damping))
    else:
        lam = sr_lambda(omega, omega_prev, lambda0, mu)
    if bad.size:
        dq[bad] = svd_step(U, Sv, Vt, e[bad], lam[bad])
    if ok.all():  # the usual case: no copies
        good = slice(None)
        Lg, Ag, Jg, eg, lg = L, A, Jr, e, lam
    else:
        good = np.flatnonzero(ok)
        Lg, Ag, Jg, eg, lg = L[good], A[good], Jr[good], e[good], lam[good]
    if Lg.shape[0]:
        damped = np.flatnonzero(lg > 0.0)
        if damped.size:  # J J^T + λI: factorise again (rare: eq. (10) damps only on a sudden drop of ω)
            Lg = Lg.copy()
            with np.errstate(invalid="ignore"):
                Lg[damped] = _cholesky(Ag[damped] + lg[damped, None, None] * eye)
        if M <= N:
            y = _cho_solve_stack(Lg, eg)
            dq[good] = (y[:, None, :] @ Jg)[:, 0]
        else:
            dq[good] = _cho_solve_stack(Lg, (eg[:, None, :] @ Jg)[:, 0])
    return dq, omega, lam, singular


def _cho_solve_stack(L: FloatArray, b: FloatArray) -> FloatArray:
    """x with L L^T x = b for a stack of lower Cholesky factors L (S, K, K) and b (S, K): K forward and K back steps."""
    K = L.shape[-1]
    y = np.empty_like(b)
    for i in range(K):
        acc = b[:, i] - np.sum(L[:, i, :i] * y[:, :i], axis=1) if i else b[:, 0]
        y[:, i] = acc / L[:, i, i]
    x = np.empty_like(b)
    for i in range(K - 1, -1, -1):
        acc = y[:, i] - np.sum(L[:, i + 1 :, i] * x[:, i + 1 :], axis=1) if i < K - 1 else y[:, i]
        x[:, i] = acc / L[:, i, i]
    return x


_ALL_ROWS = np.arange(6)


class _BatchArm:
    """Constants of one DH table for the vectorized path: FK, error and Jacobian of many joint vectors.

    Works on (3, S) column arrays (x, y, z axes and origin of the current
    frame), like :func:`rmms_cli.fk.dh_frames`, but records only what the
    solver needs: every joint axis and a point on it, and the tool pose.
    """

    def __init__(self, dh: DHTable, rows: NDArray[np.intp]):
        self.n = dh.n_joints
        self.modified = dh.convention == "modified"
        self.prismatic = dh.prismatic.copy()
        self.any_prismatic = bool(dh.prismatic.any())
        self.theta = dh.theta.tolist()
        self.d = dh.d.tolist()
        self.a = dh.a.tolist()
        self.ca = np.cos(dh.alpha).tolist()
        self.sa = np.sin(dh.alpha).tolist()
        self.base = dh.base.copy()
        self.tool = dh.tool.copy()
        self.tool_identity = bool(np.array_equal(dh.tool, np.eye(4)))
        self.scale = float(dh.length_scale())
        self.rows = np.asarray(rows)
        self.full = self.rows.size == 6 and bool(np.array_equal(self.rows, _ALL_ROWS))
        self.rot_task = bool(np.any(self.rows >= 3))

    def evaluate(self, q: FloatArray, Rd: FloatArray, pd: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Scaled task errors and the state for :meth:`jacobian`.

        Parameters
        ----------
        q
            (S, N) joint values (rad / m).
        Rd, pd
            (S, 3, 3) and (S, 3) target rotations and positions (m).

        Returns
        -------
        e, P, Z, O
            (S, M) scaled task errors ``[(p_d − p)/s, log(R_d R^T)]`` (task rows),
            (3, S) tool positions, (N, 3, S) joint axes and (N, 3, S) points on them.
        """
        S = q.shape[0]
        n = self.n
        qT = q.T
        Z = np.empty((n, 3, S))
        O = np.empty((n, 3, S))
        b = self.base
        x = np.repeat(b[:3, 0:1], S, axis=1)
        y = np.repeat(b[:3, 1:2], S, axis=1)
        z = np.repeat(b[:3, 2:3], S, axis=1)
        p = np.repeat(b[:3, 3:4], S, axis=1)
        for i in range(n):
            if self.prismatic[i]:
                c, s = math.cos(self.theta[i]), math.sin(self.theta[i])
                d = self.d[i] + qT[i]
            else:
                th = qT[i] + self.theta[i]
                c, s = np.cos(th), np.sin(th)
                d = self.d[i]
            a, ca, sa = self.a[i], self.ca[i], self.sa[i]
            rot_alpha = not (ca == 1.0 and sa == 0.0)
            if self.modified:
                if rot_alpha:
                    y, z = ca * y + sa * z, ca * z - sa * y
                if a != 0.0:
                    p = p + a * x
                Z[i] = z
                O[i] = p
                x, y = c * x + s * y, c * y - s * x
                if not (isinstance(d, float) and d == 0.0):
                    p = p + d * z
            else:
                Z[i] = z
                O[i] = p
                x, y = c * x + s * y, c * y - s * x
                if not (isinstance(d, float) and d == 0.0):
                    p = p + d * z
                if a != 0.0:
                    p = p + a * x
                if rot_alpha:
                    y, z = ca * y + sa * z, ca * z - sa * y
        if not self.tool_identity:
            t = self.tool
            p = p + x * t[0, 3] + y * t[1, 3] + z * t[2, 3]
            x, y, z = (x * t[0, j] + y * t[1, j] + z * t[2, j] for j in range(3))
        inv_s = 1.0 / self.scale
        e = np.empty((S, 6))
        e[:, 0:3] = ((pd.T - p) * inv_s).T
        if self.rot_task:
            # E = R_d R^T with R = [x y z] (columns): E_ij = Σ_k Rd_ik R_jk
            E = [[Rd[:, i, 0] * x[j] + Rd[:, i, 1] * y[j] + Rd[:, i, 2] * z[j] for j in range(3)] for i in range(3)]
            e[:, 3:6] = _rotation_log_cols(E)
        else:
            e[:, 3:6] = 0.0
        return (e if self.full else e[:, self.rows]), p, Z, O

    def jacobian(self, P: FloatArray, Z: FloatArray, O: FloatArray) -> FloatArray:
        """(S, M, N) scaled Jacobians (task rows) from the state of :meth:`evaluate` (same S)."""
        inv_s = 1.0 / self.scale
        r = (P[None] - O) * inv_s  # (N, 3, S)
        z0, z1, z2 = Z[:, 0], Z[:, 1], Z[:, 2]
        r0, r1, r2 = r[:, 0], r[:, 1], r[:, 2]
        S = P.shape[1]
        J = np.empty((S, 6, self.n))
        J[:, 0] = (z1 * r2 - z2 * r1).T
        J[:, 1] = (z2 * r0 - z0 * r2).T
        J[:, 2] = (z0 * r1 - z1 * r0).T
        J[:, 3] = z0.T
        J[:, 4] = z1.T
        J[:, 5] = z2.T
        if self.any_prismatic:
            pr = self.prismatic
            J[:, 0:3, pr] = np.transpose(Z[pr], (2, 1, 0))
            J[:, 3:6, pr] = 0.0
        return J if self.full else J[:, self.rows]


def _rotation_log_cols(E: list[list[FloatArray]]) -> FloatArray:
    """:func:`rotation_log` of rotations given entry by entry (E[i][j] of shape (S,)) -> (S, 3)."""
    w0 = 0.5 * (E[2][1] - E[1][2])
    w1 = 0.5 * (E[0][2] - E[2][0])
    w2 = 0.5 * (E[1][0] - E[0][1])
    sin = np.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    cos = 0.5 * (E[0][0] + E[1][1] + E[2][2] - 1.0)
    theta = np.arctan2(sin, cos)
    factor = theta / np.where(sin > 1e-12, sin, 1.0)
    factor = np.where(sin > 1e-12, factor, 1.0)
    out = np.stack([factor * w0, factor * w1, factor * w2], axis=-1)
    near_pi = np.flatnonzero(cos < 0.0)
    if near_pi.size:
        R = np.empty((near_pi.size, 3, 3))
        for i in range(3):
            for j in range(3):
                R[:, i, j] = E[i][j][near_pi]
        out[near_pi] = rotation_log(R)
    return out


class _Slots:
    """The attempts running in the vector: one row per (target, attempt)."""

    def __init__(self, N: int, M: int):
        self.tgt = np.zeros(0, dtype=np.int64)
        self.att = np.zeros(0, dtype=np.int64)
        self.q = np.zeros((0, N))
        self.q_t = np.zeros((0, N))
        self.dq = np.zeros((0, N))
        self.e = np.zeros((0, M))
        self.J = np.zeros((0, M, N))
        self.f = np.zeros(0)
        self.err = np.zeros(0)
        self.alpha = np.zeros(0)
        self.big = np.zeros(0)
        self.nbt = np.zeros(0, dtype=np.int64)
        self.it = np.zeros(0, dtype=np.int64)
        self.omega_prev = np.zeros(0)
        self.hist = np.zeros((0, STALL_WINDOW + 1))
        self.fresh = np.zeros(0, dtype=bool)
        self.need_dir = np.zeros(0, dtype=bool)

    FIELDS = ("tgt", "att", "q", "q_t", "dq", "e", "J", "f", "err", "alpha", "big", "nbt", "it", "omega_prev", "hist", "fresh", "need_dir")

    def __len__(self) -> int:
        return self.tgt.shape[0]

    def keep(self, mask: NDArray[np.bool_]) -> None:
        for name in self.FIELDS:
            setattr(self, name, getattr(self, name)[mask])

    def add(self, tgt: NDArray[np.int64], att: NDArray[np.int64], q: FloatArray) -> None:
        k = tgt.shape[0]
        N, M = self.q.shape[1], self.e.shape[1]
        new = {
            "tgt": tgt, "att": att, "q": q, "q_t": q, "dq": np.zeros((k, N)), "e": np.zeros((k, M)),
            "J": np.zeros((k, M, N)), "f": np.full(k, np.inf), "err": np.full(k, np.inf), "alpha": np.ones(k), "big": np.ones(k),
            "nbt": np.zeros(k, dtype=np.int64), "it": np.zeros(k, dtype=np.int64), "omega_prev": np.full(k, np.nan),
            "hist": np.full((k, STALL_WINDOW + 1), np.inf), "fresh": np.ones(k, dtype=bool), "need_dir": np.zeros(k, dtype=bool),
        }
        for name in self.FIELDS:
            setattr(self, name, np.concatenate([getattr(self, name), new[name]]))


def _record_ends(
    slots: "_Slots",
    ended: NDArray[np.bool_],
    done: NDArray[np.bool_],
    failed: NDArray[np.bool_],
    resolved: NDArray[np.bool_],
    conv_att: NDArray[np.int64],
    best_f: FloatArray,
    res_q: FloatArray,
    res_it: NDArray[np.int64],
    res_att: NDArray[np.int64],
) -> None:
    """Book the attempts that end now into the per-target result arrays (in place).

    A converged attempt replaces the result when its number is lower than the
    target's lowest converged attempt so far; a failed one, while nothing has
    converged, when its |e|² is the target's smallest so far. So the result is
    what running the attempts one after the other would report, whatever the
    order in which the parallel attempts end.
    """
    k = np.flatnonzero(ended & ~resolved[slots.tgt])
    fk = k[failed[k] & (conv_att[slots.tgt[k]] == _NONE)]
    if fk.size:
        order = np.lexsort((slots.att[fk], slots.f[fk], slots.tgt[fk]))  # per target: smallest f, then lowest attempt
        tb = slots.tgt[fk][order]
        first = np.flatnonzero(np.r_[True, tb[1:] != tb[:-1]])
        sel = fk[order[first]]
        b = tb[first]
        better = slots.f[sel] < best_f[b]
        sel, b = sel[better], b[better]
        best_f[b] = slots.f[sel]
        res_q[b] = slots.q[sel]
        res_it[b] = slots.it[sel]
        res_att[b] = slots.att[sel]
    dk = k[done[k]]
    if dk.size:
        order = np.lexsort((slots.att[dk], slots.tgt[dk]))  # per target: lowest attempt
        tb = slots.tgt[dk][order]
        first = np.flatnonzero(np.r_[True, tb[1:] != tb[:-1]])
        sel = dk[order[first]]
        b = tb[first]
        better = slots.att[sel] < conv_att[b]
        sel, b = sel[better], b[better]
        conv_att[b] = slots.att[sel]
        res_q[b] = slots.q[sel]
        res_it[b] = slots.it[sel]
        res_att[b] = slots.att[sel]


def _solve_many(dh: DHTable, targets: FloatArray, start: FloatArray, options: IKOptions) -> list[IKResult]:
    """The vectorized solver (see :func:`solve_batch`)."""
    B, N = start.shape
    prismatic = dh.prismatic
    limits = dh.limits
    scale = dh.length_scale()
    rows = task_rows(options.task)
    M = rows.size
    eps = options.tolerance
    restarts = int(options.restarts)
    col_scale = np.where(prismatic, scale, 1.0)
    nudge = singular_nudge(N) * col_scale
    max_step = options.max_step
    starts = _limits(random_starts(limits, prismatic, restarts, _seed(options.seed)), limits, prismatic) if restarts else None
    capacity = max(B, PARALLEL_MIN)
    barm = _BatchArm(dh, rows)
    target_R = np.ascontiguousarray(targets[:, :3, :3])
    target_p = np.ascontiguousarray(targets[:, :3, 3])

    # Per target.
    next_att = np.ones(B, dtype=np.int64)  # attempt 0 starts now
    conv_att = np.full(B, _NONE)
    resolved = np.zeros(B, dtype=bool)
    res_q = _limits(start, limits, prismatic)
    res_it = np.zeros(B, dtype=np.int64)
    res_att = np.zeros(B, dtype=np.int64)
    best_f = np.full(B, np.inf)
    traces: list[dict[int, list[dict]]] | None = [dict() for _ in range(B)] if options.trace else None

    slots = _Slots(N, M)
    slots.add(np.arange(B), np.zeros(B, dtype=np.int64), res_q.copy())

    while len(slots):
        # 1. Trial points: fresh starts, full steps, or halved steps.
        e_t, P_t, Z_t, O_t = barm.evaluate(slots.q_t, target_R[slots.tgt], target_p[slots.tgt])
        f_t = np.sum(e_t * e_t, axis=-1)
        accepted = f_t < slots.f
        acc = np.flatnonzero(accepted)
        if acc.size:
            J_t = barm.jacobian(P_t[:, acc], Z_t[:, :, acc], O_t[:, :, acc])
            slots.q[acc] = slots.q_t[acc]
            slots.e[acc] = e_t[acc]
            slots.f[acc] = f_t[acc]
            slots.err[acc] = np.max(np.abs(e_t[acc]), axis=-1)
            slots.J[acc] = J_t
            hist = slots.hist[acc]
            hist = np.where(slots.fresh[acc][:, None], f_t[acc][:, None], np.concatenate([hist[:, 1:], f_t[acc][:, None]], axis=1))
            slots.hist[acc] = hist
            slots.need_dir[acc] = True
        rej = ~accepted
        slots.alpha[rej] = np.minimum(0.5 * slots.alpha[rej], BACKTRACK_STEP / slots.big[rej])
        slots.nbt[rej] += 1
        # 2. End of attempts: converged, stalled (slow decrease or a failed line search), out of iterations.
        done = slots.need_dir & (slots.err <= eps)
        stalled = (slots.need_dir & ~slots.fresh & (slots.it >= STALL_WINDOW)
                   & (slots.hist[:, -1] > STALL_FACTOR * slots.hist[:, 0]))
        failed = rej & (slots.nbt > MAX_BACKTRACK)
        failed |= stalled & ~done
        failed |= slots.need_dir & ~done & (slots.it >= options.max_iter)
        slots.fresh[acc] = False
        ended = done | failed
        if traces is not None:
            for k in np.flatnonzero(done):
                traces[slots.tgt[k]].setdefault(int(slots.att[k]), []).append(
                    {"attempt": int(slots.att[k]), "iteration": int(slots.it[k]), "max_error": float(slots.err[k]),
                     "manipulability": float(manipulability_from_jacobian(slots.J[k])), "lambda": 0.0, "step": 0.0})
        kill = ended
        if np.any(ended):
            _record_ends(slots, ended, done, failed, resolved, conv_att, best_f, res_q, res_it, res_att)
            # A target is resolved when its lowest converged attempt has no lower attempt still running,
            # or when none converged and every attempt has ended.
            alive = ~ended
            min_run = np.full(B, _NONE)
            np.minimum.at(min_run, slots.tgt[alive], slots.att[alive])
            touched = np.unique(slots.tgt[ended])
            conv_t = conv_att[touched]
            r1 = (conv_t != _NONE) & (min_run[touched] > conv_t)
            r2 = (conv_t == _NONE) & (min_run[touched] == _NONE) & (next_att[touched] > restarts)
            resolved[touched[r1 | r2]] = True
            kill = ended | resolved[slots.tgt]
        # 3. New directions for the attempts that go on.
        go = slots.need_dir & ~kill
        gi = np.flatnonzero(go)
        if gi.size:
            dq, omega, lam, singular = _directions(
                slots.J[gi], slots.e[gi], options.method, options.damping, slots.omega_prev[gi], options.lambda_0, options.mu
            )
            blocked = blocked_joints(slots.q[gi], dq * col_scale, limits, prismatic)
            bl = np.flatnonzero(np.any(blocked, axis=-1))
            if bl.size:  # active set: joints held at a limit leave J for this step
                Jb = np.where(blocked[bl][:, None, :], 0.0, slots.J[gi[bl]])
                dq[bl] = _directions(Jb, slots.e[gi[bl]], "given", lam[bl], slots.omega_prev[gi[bl]], options.lambda_0, options.mu)[0]
            if max_step is not None:
                big = np.max(np.abs(dq), axis=-1)
                dq = dq * np.minimum(1.0, max_step / np.maximum(big, 1e-300))[:, None]
            dq_si = dq * col_scale + np.where(singular[:, None], nudge, 0.0)
            if traces is not None:
                for j, k in enumerate(gi):
                    traces[slots.tgt[k]].setdefault(int(slots.att[k]), []).append(
                        {"attempt": int(slots.att[k]), "iteration": int(slots.it[k]), "max_error": float(slots.err[k]),
                         "manipulability": float(omega[j]), "lambda": float(lam[j]), "step": float(np.max(np.abs(dq_si[j])))})
            slots.f[gi[singular]] = np.inf  # the nudged step off an exact singularity is taken as it is
            slots.dq[gi] = dq_si
            slots.big[gi] = np.maximum(np.max(np.abs(dq_si), axis=-1), 1e-300)
            slots.alpha[gi] = 1.0
            slots.nbt[gi] = 0
            slots.it[gi] += 1
            slots.omega_prev[gi] = omega
            slots.need_dir[gi] = False
        slots.keep(~kill)
        # 4. Restart attempts: every unresolved target keeps one running; spare room in the vector goes to
        #    the targets whose first attempt failed, several attempts each.
        n_running = np.bincount(slots.tgt, minlength=B)
        need = np.flatnonzero(~resolved & (next_att <= restarts) & (n_running == 0))
        new_t = [need]
        new_a = [next_att[need].copy()]
        next_att[need] += 1
        n_running[need] += 1
        room = capacity - len(slots) - need.size
        if room > 0:
            lag = np.flatnonzero(~resolved & (next_att <= restarts) & (next_att > 1) & (conv_att == _NONE))
            if lag.size:
                per = max(1, min(PARALLEL_MAX, room // lag.size))
                extra = np.clip(per - n_running[lag], 0, restarts + 1 - next_att[lag])
                before = np.cumsum(extra) - extra
                extra = np.clip(np.minimum(extra, room - before), 0, None)
                total = int(extra.sum())
                if total:
                    new_t.append(np.repeat(lag, extra))
                    new_a.append(np.repeat(next_att[lag], extra) + np.arange(total) - np.repeat(np.cumsum(extra) - extra, extra))
                    next_att[lag] += extra
        t_arr = np.concatenate(new_t)
        if t_arr.size:
            a_arr = np.concatenate(new_a)
            slots.add(t_arr, a_arr, starts[a_arr - 1])
        # Trial points of the attempts that go on.
        step_rows = ~slots.fresh
        if np.any(step_rows):
            qt = slots.q[step_rows] + slots.alpha[step_rows, None] * slots.dq[step_rows]
            slots.q_t[step_rows] = _limits(qt, limits, prismatic)

    converged = conv_att != _NONE
    attempts_made = np.where(converged, res_att, restarts)
    tr = None
    if traces is not None:
        tr = []
        for b in range(B):
            last = int(res_att[b]) if converged[b] else restarts
            tr.append([t for a in sorted(traces[b]) if a <= last for t in traces[b][a]])
    return _results(dh, targets, res_q, res_it, res_att, converged, rows, options, tr, attempts_made)


def _results(
    dh: DHTable,
    targets: FloatArray,
    q: FloatArray,
    iterations: NDArray[np.int64],
    attempt: NDArray[np.int64],
    converged: NDArray[np.bool_],
    rows: NDArray[np.intp],
    options: IKOptions,
    traces: list[list[dict]] | None,
    attempts_made: NDArray[np.int64],
) -> list[IKResult]:
    """Final errors and ω at the reported q of every target, as IKResults."""
    scale = dh.length_scale()
    frames = dh_frames(dh, q)
    err = pose_error(frames[:, -1], targets, 1.0)
    pos_rows = rows[rows < 3]
    rot_rows = rows[rows >= 3]
    pos_err = np.linalg.norm(err[:, pos_rows], axis=-1)
    rot_err = np.linalg.norm(err[:, rot_rows], axis=-1)
    J = scaled_jacobian(jacobian_from_frames(frames, dh.prismatic, dh.convention), dh.prismatic, scale)[:, rows, :]
    omega = np.prod(np.linalg.svd(J, compute_uv=False), axis=-1)
    out = []
    for b in range(targets.shape[0]):
        if converged[b]:
            message = ""
            restarts_used = int(attempt[b])
        else:
            restarts_used = int(attempts_made[b])
            message = _failure_message(options, restarts_used, float(pos_err[b]), float(rot_err[b]))
        out.append(
            IKResult(
                converged=bool(converged[b]),
                q=q[b].copy(),
                iterations=int(iterations[b]),
                restarts_used=restarts_used,
                position_error=float(pos_err[b]),
                orientation_error=float(rot_err[b]),
                manipulability=float(omega[b]),
                method=options.method,
                trace=traces[b] if traces is not None else None,
                message=message,
            )
        )
    return out


def result_to_json(result: IKResult) -> dict:
    """The ``--json`` object of one result: the output contract's keys (+ ``message``), SI units.

    Raises
    ------
    ValueError
        If a value is NaN or inf (a bug: the solver never produces them).
    """
    q = [float(v) + 0.0 for v in np.asarray(result.q, dtype=float)]
    obj = {
        "converged": bool(result.converged),
        "q": q,
        "iterations": int(result.iterations),
        "restarts_used": int(result.restarts_used),
        "position_error": float(result.position_error),
        "orientation_error": float(result.orientation_error),
        "manipulability": float(result.manipulability),
        "method": str(result.method),
    }
    if result.message:
        obj["message"] = result.message
    values = q + [obj["position_error"], obj["orientation_error"], obj["manipulability"]]
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"non-finite value in an IK result: {obj}")
    return obj
