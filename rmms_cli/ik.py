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

   Both are evaluated from one SVD ``J = U Σ V^T``: ``dq = V g(Σ) U^T dx`` with
   ``g(σ) = σ / (σ² + λ)`` (λ = 0 for pinv), which is algebraically the same
   as the formulas above; singular values below ``RCOND · max(σ)`` are treated
   as exactly zero (their direction gets no step) for both methods.
4. ``q_{k+1} = q_k + dq_k`` (prismatic steps times s), then the joint limits
   are applied (:func:`apply_limits`).

An attempt ends when it converges or after ``max_iter`` steps. A failed
attempt is retried from ``restarts`` seeded random starts inside the limits
(:func:`random_starts`); the first attempt starts at ``q0`` if given, else at
home (all zeros). The result is the first converged attempt, or the attempt
with the smallest error, marked not converged.

Where we differ from the paper (additions it does not have)
------------------------------------------------------------
* **SVD with a rank cut-off** (above) for both methods, so that an exactly
  singular J (e.g. the 6-DOF arm fully stretched at home) never gives NaN or
  inf with ``pinv``.
* **Damping floor at an exact singularity** for ``sr``: equation (10) needs
  ω_k > 0; at the first iteration of an attempt, or when ω is (numerically)
  zero (ω ≤ :data:`OMEGA_FLOOR`), we use λ = λ0, the paper's "magnitude of the
  scale factor at singular points"; otherwise exactly equation (10).
* **Step clamping** (``max_step``, default :data:`DEFAULT_MAX_STEP` rad, or
  scaled length for prismatic joints): a step whose largest element exceeds it
  is shortened (direction kept). Far from the target a full Newton step of a
  nonlinear map overshoots; clamping makes the far-from-target convergence
  reliable and does not change the last, quadratically converging steps.
  ``max_step=None`` turns it off (the experiment does, to show the raw steps).
* **Joint limits**: revolute joints without limits are wrapped into [-π, π);
  revolute joints with limits are first wrapped by a multiple of 2π into the
  window starting at the lower limit, and clamped to the nearer limit if the
  angle still lies outside; prismatic joints are clamped. A solution outside
  the limits can therefore never be reported as converged.
* **Restarts** from random starts (seeded) when an attempt fails.
* **Tasks with more rows than joints** (a full pose asked of a 3-DOF arm):
  least-squares step and ω = product of the singular values (sqrt(det(J^T J))).

Default tolerance
-----------------
ε (:data:`DEFAULT_EPS` = 5e-7) bounds every element of the scaled error, so
the position error is at most ``√3 · 5e-7 · s < 1e-6 · s`` metres and the
orientation error (the rotation angle) at most ``√3 · 5e-7 < 1e-6`` rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import se3
from .dh_table import DHTable
from .errors import RmmsInputError
from .fk import dh_frames
from .jacobian import jacobian_from_frames, scaled_jacobian, task_rows

FloatArray = NDArray[np.float64]

#: Default convergence tolerance on every element of the scaled pose error.
DEFAULT_EPS = 5e-7
#: Default iteration bound per attempt.
DEFAULT_MAX_ITER = 100
#: Default largest element of one step (rad, or scaled length for prismatic joints).
DEFAULT_MAX_STEP = 0.5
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
        Newton steps per attempt, ≥ 1.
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
        Seed of the random starts; None -> fresh entropy.
    trace
        Record every iteration in :attr:`IKResult.trace`.
    max_step
        Largest element of one step (rad / scaled length); None -> no clamping.
    """

    method: str = "sr"
    eps: float | None = None
    max_iter: int = DEFAULT_MAX_ITER
    mu: float = DEFAULT_MU
    lambda0: float | None = None
    damping: float | None = None
    task: str = "full"
    restarts: int = 10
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
    """Bring joint values (..., N) inside the limits (N, 2) (see the module docstring)."""
    lo, hi = limits[:, 0], limits[:, 1]
    bounded = np.isfinite(lo) & np.isfinite(hi)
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


def singular_nudge(n: int) -> FloatArray:
    """The fixed, reproducible nudge (n,) added at an exactly singular iterate (rad / scaled length).

    Every element has magnitude :data:`NUDGE_SIZE` with a fixed pseudo-random
    sign pattern (the same for every target and every run), so that all the
    usual singularities (stretched elbow, aligned wrist axes, wrist centre on
    the first axis) are left at once.
    """
    signs = np.where(np.random.default_rng(20240531).random(n) < 0.5, -1.0, 1.0)
    return NUDGE_SIZE * signs


_PRIMES = (2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37, 41, 43, 47, 53, 59, 61, 67, 71, 73, 79, 83, 89, 97)


def halton(count: int, dim: int) -> FloatArray:
    """The first ``count`` points (count, dim) of the Halton sequence in [0, 1)^dim, skipping 0.

    Dimensions beyond the 25th reuse the bases cyclically with a per-cycle digit shift.
    """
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
    """Targets as a (B, 4, 4) float array; raises RmmsInputError for a non-rigid or non-finite pose."""
    T = np.asarray(world_T_targets, dtype=float)
    if T.ndim == 2:
        T = T[None]
    if T.ndim != 3 or T.shape[-2:] != (4, 4):
        raise RmmsInputError(f"expected target poses of shape (B, 4, 4), got {T.shape}", source="target")
    for b in range(T.shape[0]):
        defect = se3.rigid_defect(T[b])
        if defect is not None:
            where = "target" if T.shape[0] == 1 else f"target {b + 1}"
            raise RmmsInputError(f"not a rigid transform: {defect}", source=where)
    return T


# --------------------------------------------------------------------------- solver


@dataclass
class _Best:
    """Per-target bookkeeping of the best attempt so far (arrays over the batch)."""

    err: FloatArray
    q: FloatArray
    iterations: NDArray[np.int64]
    attempt: NDArray[np.int64]
    traces: list[list[dict]] | None = field(default=None)


def solve(
    dh: DHTable,
    world_T_target: np.ndarray,
    q0: np.ndarray | None = None,
    options: IKOptions = IKOptions(),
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

    Returns
    -------
    IKResult
        Identical to ``solve_batch(dh, world_T_target[None], q0, options)[0]``.

    Raises
    ------
    RmmsInputError
        For invalid options, a non-rigid target or a q0 of the wrong length.
    """
    return solve_batch(dh, np.asarray(world_T_target, dtype=float)[None], q0, options)[0]


def solve_batch(
    dh: DHTable,
    world_T_targets: np.ndarray,
    q0: np.ndarray | None = None,
    options: IKOptions = IKOptions(),
) -> list[IKResult]:
    """Solve many targets at once, vectorized across targets.

    Each iteration is one numpy pass (FK, Jacobian, SVD, step) over all
    targets still running; every target keeps its own λ, ω history,
    iteration count, attempt number and convergence flag, and drops out when
    it converges or runs out of restarts. The random restart starts are drawn
    once from ``options.seed`` and are the same sequence for every target, so
    target b of a batch gets exactly the result ``solve`` gives it alone.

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
    prismatic = dh.prismatic
    limits = dh.limits
    scale = dh.length_scale()
    rows = task_rows(options.task)
    eps = options.tolerance
    lambda0 = options.lambda_0
    col_scale = np.where(prismatic, scale, 1.0)  # scaled step -> SI step
    nudge = singular_nudge(N) * col_scale
    starts = random_starts(limits, prismatic, int(options.restarts), options.seed)

    q = apply_limits(start, limits, prismatic)
    it = np.zeros(B, dtype=np.int64)
    attempt = np.zeros(B, dtype=np.int64)
    omega_prev = np.full(B, np.nan)
    err_prev = np.full(B, np.inf)
    max_step = np.inf if options.max_step is None else float(options.max_step)
    bound = np.full(B, max_step)
    active = np.ones(B, dtype=bool)
    converged = np.zeros(B, dtype=bool)
    # Best iterate per target (norm of the scaled task error; -1 once converged).
    best_err = np.full(B, np.inf)
    best_q = q.copy()
    best_it = np.zeros(B, dtype=np.int64)
    best_attempt = np.zeros(B, dtype=np.int64)
    traces: list[list[dict]] | None = [[] for _ in range(B)] if options.trace else None

    while np.any(active):
        idx = np.flatnonzero(active)
        qa = q[idx]
        frames = dh_frames(dh, qa)
        dx = pose_error(frames[:, -1], targets[idx], scale)[:, rows]
        J = scaled_jacobian(jacobian_from_frames(frames, prismatic, dh.convention), prismatic, scale)[:, rows, :]
        U, S, Vt = np.linalg.svd(J, full_matrices=False)
        omega = np.prod(S, axis=-1)
        err = np.max(np.abs(dx), axis=-1)
        err_norm = np.linalg.norm(dx, axis=-1)
        if options.max_step is not None:
            # Adaptive step bound: halve it after a step that made the error worse, else let it grow back.
            worse = err_norm > err_prev[idx]
            bound[idx] = np.where(worse, 0.5 * bound[idx], np.minimum(2.0 * bound[idx], max_step))
        done = err <= eps
        exhausted = ~done & (it[idx] >= options.max_iter)

        if options.method == "pinv":
            lam = np.zeros(idx.size)
        elif options.damping is not None:
            lam = np.full(idx.size, float(options.damping))
        else:
            lam = sr_lambda(omega, omega_prev[idx], lambda0, options.mu)
        stepping = ~(done | exhausted)
        dq = np.zeros_like(qa)
        if np.any(stepping):
            s_idx = np.flatnonzero(stepping)
            dq_s = svd_step(U[s_idx], S[s_idx], Vt[s_idx], dx[s_idx], lam[s_idx])
            dq[s_idx] = clamp_step(dq_s, None if options.max_step is None else bound[idx[s_idx]])

        if traces is not None:
            for k, b in enumerate(idx):
                traces[b].append(
                    {
                        "attempt": int(attempt[b]),
                        "iteration": int(it[b]),
                        "max_error": float(err[k]),
                        "manipulability": float(omega[k]),
                        "lambda": float(lam[k]) if stepping[k] else 0.0,
                        "step": float(np.max(np.abs(dq[k] * col_scale), initial=0.0)),
                    }
                )

        # Best iterate so far of every target (over all its attempts), by the norm of the scaled error.
        better = done | (err_norm < best_err[idx])
        if np.any(better):
            b_idx = idx[better]
            best_err[b_idx] = np.where(done[better], -1.0, err_norm[better])
            best_q[b_idx] = qa[better]
            best_it[b_idx] = it[b_idx]
            best_attempt[b_idx] = attempt[b_idx]

        # Attempts that end now: converged, or out of iterations.
        ended = done | exhausted
        if np.any(ended):
            converged[idx[done]] = True
            active[idx[done]] = False
            fail_idx = idx[exhausted]
            retry = fail_idx[attempt[fail_idx] < options.restarts]
            active[fail_idx[attempt[fail_idx] >= options.restarts]] = False
            if retry.size:
                q[retry] = apply_limits(starts[attempt[retry]], limits, prismatic)
                attempt[retry] += 1
                it[retry] = 0
                omega_prev[retry] = np.nan
                err_prev[retry] = np.inf
                bound[retry] = max_step

        if np.any(stepping):
            s_glob = idx[stepping]
            # Exactly singular iterate: no step reaches the lost directions; add the fixed nudge.
            singular = (S[stepping, -1] <= SINGULAR_RCOND * S[stepping, 0])[:, None]
            q_new = qa[stepping] + dq[stepping] * col_scale + np.where(singular, nudge, 0.0)
            q[s_glob] = apply_limits(q_new, limits, prismatic)
            omega_prev[s_glob] = omega[stepping]
            err_prev[s_glob] = err_norm[stepping]
            it[s_glob] += 1

    return _results(dh, targets, best_q, best_it, best_attempt, converged, rows, options, traces, attempt)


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
            message = (
                f"did not converge to eps = {options.tolerance:g} within {options.max_iter} iterations "
                f"per attempt and {restarts_used} restart(s); best attempt: position error "
                f"{pos_err[b]:.3g} m, orientation error {rot_err[b]:.3g} rad"
            )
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
