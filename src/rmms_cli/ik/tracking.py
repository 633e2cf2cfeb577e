"""Following a Cartesian path with the closed-loop inverse kinematics: the paper's IK control loop (``rmms track``).

The paper's Newton-Raphson iteration exists to run "within a real-time inverse
kinematics control loop" while the tool traces a path. :class:`Tracker` is that
loop:

1. The path is a sequence of waypoints (poses, optionally with times). Between
   two waypoints the tool moves in a straight line in position and along the
   shortest rotation in orientation, cut into equal sub-steps none longer than
   ``step`` (m) and none turning more than ``angle_step`` (rad)
   (:mod:`rmms_cli.spatial.interpolation`).
2. The first waypoint is solved from the start ``q0`` with :func:`rmms_cli.ik.solve`
   and ``restarts`` random restarts if needed (getting onto the path). Every
   later sub-step is one closed-loop Newton-Raphson solve warm-started from the
   previous joint vector, with no restarts: the paper's loop, which follows one
   branch of the inverse kinematics instead of jumping between them. Its step
   (:func:`tracking_step`) is

       dq = J#(λ) e + (I − J⁺J) · k ∇H          (scaled arm, task rows)

   with ``J#(λ) = Jᵀ (J Jᵀ + λ I)⁻¹`` (λ = 0: pinv; sr: the paper's equation (10),
   :func:`rmms_cli.ik.sr_lambda`), e the scaled pose error, and the null-space
   term taken in the first Newton step of each sub-step only (once per control
   tick, whatever the number of iterations). The ω history of equation (10)
   runs on across sub-steps: one continuous control loop. Joints with limits
   are clipped to them after every step; joints without limits are not wrapped,
   so the joint trajectory is continuous.
3. A sub-step that is not reached within ``max_iter`` steps, but by less than
   one sub-step (``step``, ``angle_step``), is written marked
   ``converged: false`` and the loop goes on from where it is (a real control
   loop cannot stop; near a singular configuration the singularity-robust
   inverse trades a tracking error for bounded joint motion). A *waypoint*
   that is not reached, or a tool more than one sub-step behind the path,
   stops the loop (the path leaves the reachable set, or a limit is in the
   way), its best attempt being the last row (unless it also jumped). A sub-step whose
   solution moves any joint further than ``max_joint_step`` is a
   *configuration jump*: the loop stops there, without that row, and says where
   and why (a singular configuration, or a joint limit, in the way). Rows are
   produced one at a time, so everything before the stop has been handed out
   (and written by ``rmms track``).
4. For a redundant task (N joints > M task rows), the extra joints are put to
   work: the null-space term climbs H, the distance to the joint limits or the
   manipulability ω (:mod:`rmms_cli.kinematics.objectives`): the tool does not
   move (to first order), the joints climb H.

5. With joint velocity (and acceleration) limits and a timed path, a sub-step that would move a
   joint faster than its limit (or change its speed faster) is slowed down to the limits
   (:mod:`rmms_cli.ik.track_limits`; the later rows' times moved by as much),
   or, with ``velocity_policy="strict"``, stops the loop (see :class:`Tracker`). With a ``torque``
   function, each row carries the joint torques, and a torque over an effort limit stops the loop. With a
   ``collision`` check, a row where the arm hits itself, the floor or an obstacle stops the loop.

The first solve (:func:`rmms_cli.ik.solve`) may wrap a joint without limits;
it is taken modulo 2π nearest to ``q0``.

:class:`Tracker` follows a whole path; :class:`rmms_cli.ik.follow.Follower` is the same loop one
target pose at a time (``step(T)``), for a caller's own control loop.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rmms_cli.dh.table import DHTable
from rmms_cli.errors import RmmsInputError
from rmms_cli.ik.kernel_track import N_ROW, STOP_JUMP, STOP_JUMP_LOST, STOP_LOST, STOP_NONE
from rmms_cli.ik.options import DEFAULT_MAX_ITER, RCOND, IKOptions, IKResult, check_options
from rmms_cli.ik.steps import pose_error, sr_lambda, svd_step
from rmms_cli.ik.track_limits import Timing, VelocityViolation, limit_words, over_effort
from rmms_cli.ik.track_stops import Collisions, StopWords, TrackStop, first_collision
from rmms_cli.kinematics.fk import dh_frames
from rmms_cli.kinematics.jacobian import euler_task, jacobian_from_frames, task_rows
from rmms_cli.kinematics.objectives import (
    OBJECTIVES,
    joint_limit_gradient,
    manipulability_gradient,
    null_space_from_svd,
)
from rmms_cli.spatial.interpolation import substep_count, substeps
from rmms_cli.typing import FloatArray

#: Defaults of ``rmms track``: sub-step length (m), sub-step angle (rad), largest joint motion per sub-step (rad; m).
DEFAULT_STEP = 0.005
DEFAULT_ANGLE_STEP = math.radians(1.0)
DEFAULT_MAX_JOINT_STEP = math.radians(10.0)
DEFAULT_MAX_JOINT_STEP_PRISMATIC = 10.0
#: Default gain k of the null-space motion k (I − J⁺J) ∇H.
DEFAULT_NULL_GAIN = 1.0
#: Bounds of the options (SI).
STEP_RANGE = (1e-6, 1e3)
ANGLE_STEP_RANGE = (math.radians(1e-4), math.pi)
MAX_JOINT_STEP_RANGE = (1e-9, 2.0 * math.pi)
MAX_JOINT_STEP_PRISMATIC_RANGE = (1e-9, 1e3)
NULL_GAIN_RANGE = (0.0, 1e3)
NULL_SPACE_CHOICES = ("none", *OBJECTIVES)
#: Sub-steps per call of the compiled loop (a call costs ~10 µs; a piece is ~5 ms, so Ctrl-C is seen soon).
COMPILED_PIECE = 256


@dataclass(frozen=True)
class TrackOptions:
    """Settings of the tracking loop (SI units).

    Attributes
    ----------
    ik
        The solver settings (method, eps, max_iter, task, mu, lambda0, damping,
        seed); ``ik.restarts`` applies to the first waypoint only.
    step, angle_step
        Longest sub-step (m) and largest turn of the tool per sub-step (rad).
    max_joint_step, max_joint_step_prismatic
        Largest motion of a revolute joint (rad) and of a prismatic joint (m)
        in one sub-step; more is a configuration jump and stops the loop.
    null_space
        ``"none"``, ``"limits"`` or ``"manipulability"``; None: ``"limits"`` when
        the arm is redundant for the task (N > M), else ``"none"``.
    null_gain
        k of the null-space motion (per sub-step; H_limits is in [−1, 0], ω of the scaled arm about 0..1).
        The motion is shortened so that no joint moves more than ``angle_step`` (rad; prismatic:
        that times the length scale) by it in one sub-step.
    follow_through
        Never stop on a configuration jump or a point not reached: write every
        sub-step and go on (the paper's experiments, which measure what happens).
    """

    ik: IKOptions = field(default_factory=IKOptions)
    step: float = DEFAULT_STEP
    angle_step: float = DEFAULT_ANGLE_STEP
    max_joint_step: float = DEFAULT_MAX_JOINT_STEP
    max_joint_step_prismatic: float = DEFAULT_MAX_JOINT_STEP_PRISMATIC
    null_space: str | None = None
    null_gain: float = DEFAULT_NULL_GAIN
    follow_through: bool = False


def _in_range(value: float, bounds: tuple[float, float], name: str, what: str) -> None:
    lo, hi = bounds
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value) and lo <= value <= hi):
        raise RmmsInputError(f"expected {what} from {lo:g} to {hi:g}, got {value!r}", source=name)


def check_track_options(options: TrackOptions) -> None:
    """Raise :class:`RmmsInputError` (source: the name of the setting) for an invalid setting."""
    check_options(options.ik)
    _in_range(options.step, STEP_RANGE, "step", "a sub-step length in m")
    _in_range(options.angle_step, ANGLE_STEP_RANGE, "angle_step", "a sub-step angle in rad")
    _in_range(options.max_joint_step, MAX_JOINT_STEP_RANGE, "max_joint_step", "a joint step bound in rad")
    _in_range(options.max_joint_step_prismatic, MAX_JOINT_STEP_PRISMATIC_RANGE, "max_joint_step_prismatic", "a joint step bound in m")
    _in_range(options.null_gain, NULL_GAIN_RANGE, "null_gain", "a gain")
    if options.null_space is not None and options.null_space not in NULL_SPACE_CHOICES:
        raise RmmsInputError(f"expected one of {', '.join(NULL_SPACE_CHOICES)}, got {options.null_space!r}", source="null_space")


def redundant(dh: DHTable, task: str) -> bool:
    """Whether the arm has more joints than the task has rows (N > M): the null space is not empty."""
    return dh.n_joints > len(task_rows(task))


def null_space_objective(dh: DHTable, options: TrackOptions) -> str:
    """The objective the loop uses: the option, or its default (``limits`` for a redundant task, else ``none``)."""
    if options.null_space is not None:
        return options.null_space
    return "limits" if redundant(dh, options.ik.task) else "none"


# --------------------------------------------------------------------------- the step (pure functions)


def null_space_projection(S: FloatArray, Vt: FloatArray, g: FloatArray) -> FloatArray:
    """``(I − J⁺J) g`` from the thin SVD of J = U diag(S) Vt (K = min(M, N)): the part of g (N,) that J does not see.

    Singular values below ``RCOND`` times the largest count as zero (as in the
    step), so the result is the orthogonal projection of g on the null space
    of J; 0 when J has full column rank (N ≤ M).
    """
    return null_space_from_svd(S, Vt, g, RCOND)


def tracking_step(U: FloatArray, S: FloatArray, Vt: FloatArray, e: FloatArray, lam: float, g: FloatArray | None) -> FloatArray:
    """One step of the tracking loop, scaled arm: ``dq = J#(λ) e + (I − J⁺J) g``.

    Parameters
    ----------
    U, S, Vt
        Thin SVD of the scaled task Jacobian J (M, N): (M, K), (K,), (K, N).
    e
        (M,) scaled task error (position / s, rotation vector in rad), world frame.
    lam
        λ ≥ 0 of the singularity-robust inverse (0: the pseudoinverse).
    g
        (N,) null-space motion k ∇H in scaled joint variables, or None.

    Returns
    -------
    (N,) the step in scaled joint variables (rad; prismatic: length / s).
    """
    dq = svd_step(U, S, Vt, e, lam)
    return dq if g is None else dq + null_space_projection(S, Vt, g)


def cap_motion(g: FloatArray, cap: float) -> FloatArray:
    """g (N,) shortened, keeping its direction, so that no element exceeds ``cap`` (rad | scaled length)."""
    big = float(np.max(np.abs(g))) if g.size else 0.0
    return g if big <= cap else g * (cap / big)


@dataclass
class SubStep:
    """The outcome of one sub-step of the loop (SI units).

    ``lam`` is the largest λ used in it; ``omega`` ω at the returned q;
    ``omega_prev`` the ω history of equation (10) to carry to the next sub-step;
    ``sigma_min`` the smallest singular value of the scaled task Jacobian at q
    and ``v_min`` (N,) its right singular vector (scaled joint variables): the
    joint motion that moves the tool least (used in the messages).
    """

    q: FloatArray
    converged: bool
    iterations: int
    position_error: float
    orientation_error: float
    omega: float
    lam: float
    omega_prev: float
    sigma_min: float = math.nan
    v_min: FloatArray | None = None


@dataclass(frozen=True)
class Waypoint:
    """One pose of the path.

    Attributes
    ----------
    pose
        (4, 4) world_T_tool (m).
    t
        Time (s), or None when the path has no times.
    label
        Where it comes from, for messages (``"path.csv line 5"``, ``"--line END"``).
    """

    pose: FloatArray
    t: float | None = None
    label: str = ""


@dataclass
class TrackRow:
    """One sub-step of the path (SI units): the keys of an output row of ``rmms track``.

    ``waypoint`` is the index (from 0) of the waypoint at or before the sub-step
    (the row that reaches waypoint k has ``waypoint == k``); ``t`` is interpolated
    linearly between the waypoints' times (None without times); ``lam`` is λ of
    the solve (0 for pinv); ``max_joint_step`` the largest |Δq_j| from the previous
    row (rad / m; for the first row, from the start q0); ``tau`` the joint torques (N·m / N) when the tracker
    has a ``torque`` function (else None).
    """

    index: int
    waypoint: int
    t: float | None
    q: FloatArray
    converged: bool
    iterations: int
    position_error: float
    orientation_error: float
    manipulability: float
    lam: float
    max_joint_step: float
    tau: FloatArray | None = None


class Tracker(StopWords):
    """The tracking loop over a path (see the module docstring).

    Parameters
    ----------
    dh
        DH table of the arm (SI).
    waypoints
        The path: an iterable of :class:`Waypoint` (read lazily; a
        :class:`RmmsInputError` raised while reading it stops the loop at that
        waypoint, as a ``bad_path`` stop).
    q0
        (N,) start (rad / m); None: home (zeros).
    options
        :class:`TrackOptions`.
    joint_names
        Names for messages (default ``joint 1``, ...).
    velocity
        (N,) joint velocity limits (rad/s, m/s; inf: none), positive. They apply when the waypoints have times
        (from the path's times, a sub-step lasts its share of its segment's duration).
    acceleration
        (N,) joint acceleration limits (rad/s², m/s²; inf: none), positive: the change of a joint's velocity from
        one row to the next at most the limit times the row's duration (:mod:`rmms_cli.ik.track_limits`; the arm
        is at rest on the first row). They apply when the waypoints have times.
    velocity_policy
        What a sub-step that would move a joint faster than its limit (or change its velocity faster) does:
        ``"scale"`` (default) slows it down to the limits, its duration the shortest from the path's within them
        (``max(path's, max_j |Δq_j| / v_j)`` for the velocity), and every later row's time moves by as much
        (a row's ``t`` is the actual time; :attr:`time_added` is the sum); ``"strict"`` stops the loop there,
        without that row (a ``velocity`` or ``acceleration`` stop); ``"check"`` keeps the path's times and lists the
        sub-step's joints over a velocity limit in :attr:`violations`.
    torque, effort
        ``torque(Q, QD, QDD) -> tau`` (B, N), the joint torques (N·m / N) of a batch of rows: at Q (B, N) with the
        rates (B, N), or None for both (gravity only); called once per block of rows, e.g.
        ``lambda Q, QD, QDD: arm.torque(Q, QD, QDD, payload=1.0)``
        (:meth:`rmms_cli.arm.Arm.torque`), and the effort limits (N,) (inf: none). With ``torque``, each row
        carries τ (:attr:`TrackRow.tau`): with the row's velocity and its change (:meth:`Timing.rates
        <rmms_cli.ik.track_limits.Timing.rates>`) on a timed path, else gravity only (the first row: at rest); a
        row over an effort limit stops the loop, without that row (an ``effort`` stop).
    collision
        A collision check (:class:`rmms_cli.arm.collision.CollisionCheck`: ``collides(Q)`` of a block of rows, one call
        per block after the loop's rows, and ``closest(q)`` for the message): the first row that collides stops the
        loop, without that row (a ``collision`` stop naming the pair). None (default): no check.
    backend
        Backend of the first solve (:func:`rmms_cli.ik.solve`): ``"numpy"`` (default; starts at once) or ``"auto"``.
    loop
        The loop after the first waypoint: ``"numpy"`` (default: :meth:`numpy_block`, the reference), ``"auto"``
        (the compiled loop of :mod:`rmms_cli.ik.compiled_track` when numba is installed, ``RMMS_IK_BACKEND``
        allows it, as for :func:`rmms_cli.ik.solve`, and numba can keep the compiled loop in its cache; the
        default of ``rmms track``) or ``"numba"`` (an error without numba). The compiled loop gives
        the same rows within 1e-12; it does not run the ``manipulability`` objective of a task with one or two rotation
        rows (whose gradient is a finite difference), which stays on numpy. :attr:`engine` says which one ran.

    Notes
    -----
    After :meth:`rows` is exhausted, :attr:`stop` says why it ended early (None:
    the whole path was followed), :attr:`time_added` the time (s) the velocity limits added to the path's and
    :attr:`violations` the velocity violations (``velocity_policy="check"`` only).
    """

    def __init__(
        self,
        dh: DHTable,
        waypoints: Iterable[Waypoint],
        q0: FloatArray | None = None,
        options: TrackOptions = TrackOptions(),
        *,
        joint_names: tuple[str, ...] | None = None,
        velocity: FloatArray | None = None,
        velocity_policy: str = "scale",
        backend: str = "numpy",
        loop: str = "numpy",
        acceleration: FloatArray | None = None,
        torque: Callable[[FloatArray, FloatArray | None, FloatArray | None], FloatArray] | None = None,
        effort: FloatArray | None = None,
        collision: Collisions | None = None,
    ):
        check_track_options(options)
        self.dh = dh
        self.waypoints = waypoints
        self.options = options
        n = dh.n_joints
        self.q0 = np.zeros(n) if q0 is None else np.asarray(q0, dtype=float).copy()
        if self.q0.shape != (n,) or not np.all(np.isfinite(self.q0)):
            raise RmmsInputError(f"expected {n} finite joint values", source="q0")
        self.names = joint_names or tuple(f"joint {j + 1}" for j in range(n))
        self.timing = Timing(n, velocity, acceleration, velocity_policy)
        self.velocity, self.velocity_policy = self.timing.velocity, velocity_policy
        self.torque = torque
        self.effort = None if effort is None else np.asarray(effort, dtype=float).copy()
        if self.effort is not None and (self.effort.shape != (n,) or not np.all(self.effort > 0.0)):
            raise RmmsInputError(f"expected {n} positive effort limits (inf: none)", source="effort")
        self.collision = collision
        self.backend = backend
        self.loop = loop
        self.engine = "numpy"
        self.objective = null_space_objective(dh, options)
        self.rows_ = task_rows(options.ik.task)
        lo, hi = dh.limits[:, 0], dh.limits[:, 1]
        self.free = ~dh.prismatic & ~(np.isfinite(lo) & np.isfinite(hi))  # revolute joints without limits
        self.bound = np.where(dh.prismatic, options.max_joint_step_prismatic, options.max_joint_step)
        self.scale = dh.length_scale()
        self.col = np.where(dh.prismatic, self.scale, 1.0)  # scaled joint variable -> SI
        self.row_scale = np.array([1.0 / self.scale] * 3 + [1.0] * 3)[self.rows_]
        self.task = tuple(int(r) for r in self.rows_)
        self.lo = np.where(np.isfinite(lo), lo, -np.inf)
        self.hi = np.where(np.isfinite(hi), hi, np.inf)
        self.stop: TrackStop | None = None
        self.count = 0
        self.converged = 0
        self.smallest_omega = math.inf
        self.largest_step = 0.0
        self.first_omega: float | None = None
        self.first_sigma: float = math.nan
        self.omega_last = math.nan  # ω of the last row

    # ------------------------------------------------------------------ the engine (one sub-step)

    def _first(self, target: FloatArray) -> SubStep:
        """The first waypoint: :func:`rmms_cli.ik.solve` from q0, with the restarts (getting onto the path).

        It takes at least the solver's default number of steps per attempt
        (:data:`rmms_cli.ik.DEFAULT_MAX_ITER`), whatever ``max_iter`` the loop's
        sub-steps are given, and the automatic λ of equation (10) even when the
        sub-steps have a fixed ``damping`` (a fixed λ far from the path's start
        can end on another branch of the inverse kinematics). With a ``collision`` check, a colliding solution does
        not count: the solver goes on with its next restarts (:meth:`_free_restart`, as ``rmms ik --collision``).
        """
        from rmms_cli.ik import solve

        ik = self.options.ik
        ik = replace(ik, max_iter=max(ik.max_iter, DEFAULT_MAX_ITER), damping=None)  # getting onto the path is not a control tick
        result: IKResult = solve(self.dh, target, self.q0, ik, backend=self.backend)
        if self.collision is not None and result.converged and first_collision(self.collision, np.asarray(result.q)[None]) == 0:
            result = self._free_restart(target, ik, result)
        q = np.asarray(result.q, dtype=float).copy()
        if np.any(self.free):  # the solver wraps joints without limits: take q modulo 2π nearest to q0
            d = q - self.q0
            q = np.where(self.free, self.q0 + (d - 2.0 * math.pi * np.round(d / (2.0 * math.pi))), q)
        omega = float(result.manipulability)
        J = jacobian_from_frames(dh_frames(self.dh, q), self.dh.prismatic, self.dh.convention)[self.rows_] * self.row_scale[:, None] * self.col
        _, S, Vt = np.linalg.svd(J, full_matrices=False)
        return SubStep(q, bool(result.converged), int(result.iterations), float(result.position_error),
                       float(result.orientation_error), omega, 0.0, omega, float(S[-1]) if S.size else 0.0, Vt[-1] if S.size else None)

    def _free_restart(self, target: FloatArray, ik: IKOptions, result: IKResult) -> IKResult:
        """The first of the solver's next restarts (the seeded starts :func:`rmms_cli.ik.solve` would try after
        ``result``'s, one attempt each) that converges collision-free; ``result`` (colliding) when none does."""
        from rmms_cli.ik import DEFAULT_SEED, solve
        from rmms_cli.ik.steps import limits, restart_starts

        assert self.collision is not None  # called only with a collision check
        seed = DEFAULT_SEED if ik.seed is None else int(ik.seed)
        single = replace(ik, restarts=0, trace=False)
        for attempt in range(result.restarts_used + 1, ik.restarts + 1):
            start = limits(restart_starts(self.dh.limits, np.array([attempt]), seed), self.dh.limits, self.dh.prismatic)[0]
            tried = solve(self.dh, target, start, single, backend=self.backend)
            if tried.converged and first_collision(self.collision, np.asarray(tried.q)[None]) < 0:
                return tried
        return result

    def _gradient(self, q: FloatArray) -> FloatArray | None:
        """k ∇H at q in scaled joint variables, or None without a null-space objective."""
        if self.objective == "none" or self.options.null_gain == 0.0:
            return None
        if self.objective == "limits":
            g = joint_limit_gradient(q, self.dh.limits)
        else:
            g = manipulability_gradient(self.dh, q, self.task)
        g = self.options.null_gain * g * self.col  # ∂H/∂(q/s) = s ∂H/∂q for prismatic joints
        return cap_motion(g, self.options.angle_step)

    def substep(self, target: FloatArray, q: FloatArray, omega_prev: float) -> SubStep:
        """One closed-loop Newton-Raphson solve of ``target`` (4, 4) from q (N,): the loop's sub-step.

        At most ``max_iter`` steps of :func:`tracking_step`, ending when every
        element of the scaled task error is within ε; the null-space term is
        in the first step. Joints are clipped to their limits after each step.
        """
        dh, ik = self.dh, self.options.ik
        eps, lam0, mu = ik.tolerance, ik.lambda_0, ik.mu
        sr = ik.method == "sr"
        q = q.copy()
        lam_max = 0.0
        iterations = 0
        while True:
            frames = dh_frames(dh, q)
            e = pose_error(frames[-1], target, self.scale)[self.rows_]
            J = jacobian_from_frames(frames, dh.prismatic, dh.convention)[self.rows_] * self.row_scale[:, None] * self.col
            U, S, Vt = np.linalg.svd(J, full_matrices=False)
            omega = float(np.prod(S))
            converged = float(np.max(np.abs(e))) <= eps
            g = self._gradient(q) if iterations == 0 else None
            if (converged and g is None) or iterations == ik.max_iter:
                break
            if ik.damping is not None and sr:
                lam = float(ik.damping)
            else:
                lam = float(sr_lambda(omega, omega_prev, lam0, mu)) if sr else 0.0
            lam_max = max(lam_max, lam)
            q = np.clip(q + tracking_step(U, S, Vt, e, lam, g) * self.col, self.lo, self.hi)
            omega_prev = omega
            iterations += 1
        pos = self.rows_ < 3
        e_si = e * np.where(pos, self.scale, 1.0)
        return SubStep(q, converged, iterations, float(np.linalg.norm(e_si[pos])), float(np.linalg.norm(e_si[~pos])),
                       omega, lam_max, omega_prev, float(S[-1]) if S.size else 0.0, Vt[-1] if S.size else None)

    # ------------------------------------------------------------------ the loop

    def _sub_blocks(self) -> Iterator[tuple[FloatArray, NDArray[np.intp], list | None, str, NDArray[np.bool_]]]:
        """The sub-steps of the path in blocks, the first waypoint first (a block of its own): (poses (B, 4, 4), the
        waypoint index of each (B,), their times (B floats, or None), the label of the waypoint ahead, whether each
        is that waypoint (B,)).

        Raises _BadPath for a waypoint that cannot be read or whose time does not increase.
        """
        it = iter(self.waypoints)
        k = 0
        prev: Waypoint | None = None
        while True:
            try:
                wp = next(it)
            except StopIteration:
                return
            except RmmsInputError as exc:
                raise _BadPath(k, str(exc)) from None
            if prev is None:
                yield first_block(wp)
            else:
                yield from self._segment(prev, wp, k)
            prev = wp
            k += 1

    def _segment(self, prev: Waypoint, wp: Waypoint, k: int,
                 ) -> Iterator[tuple[FloatArray, NDArray[np.intp], list | None, str, NDArray[np.bool_]]]:
        """The blocks of sub-steps from waypoint ``k - 1`` (``prev``) to waypoint ``k`` (``wp``), as :meth:`_sub_blocks`.

        Raises _BadPath when the time of ``wp`` does not increase or the segment needs too many sub-steps.
        """
        if (wp.t is None) != (prev.t is None):
            raise _BadPath(k, f"{wp.label}: a waypoint {'without' if wp.t is None else 'with'} a time after one {'with' if wp.t is None else 'without'}")
        if wp.t is not None and prev.t is not None and not wp.t > prev.t:
            raise _BadPath(k, f"{wp.label}: t = {wp.t:g} s does not come after t = {prev.t:g} s of the waypoint before (t must increase)")
        if one_substep(prev.pose, wp.pose, self.options.step, self.options.angle_step):  # a control tick's target
            yield (np.asarray(wp.pose, dtype=float)[None], np.full(1, k, dtype=np.intp), None if wp.t is None else [wp.t],
                   wp.label, np.ones(1, dtype=bool))
            return
        try:
            total = substep_count(prev.pose, wp.pose, self.options.step, self.options.angle_step)
        except ValueError as exc:  # too many sub-steps
            raise _BadPath(k, f"{wp.label}: {exc}; use a larger --step / --angle-step") from None
        done = 0
        for block in substeps(prev.pose, wp.pose, total):
            steps = np.arange(done + 1, done + block.shape[0] + 1)
            done += block.shape[0]
            at = steps == total
            times = None
            if wp.t is not None and prev.t is not None:
                times = (prev.t + (wp.t - prev.t) * steps / total).tolist()
                if at[-1]:
                    times[-1] = wp.t
            yield block, np.where(at, k, k - 1), times, wp.label, at

    def _block_engine(self) -> Callable[..., tuple[FloatArray, int, int]]:
        """The block loop to run: the compiled one (:mod:`rmms_cli.ik.compiled_track`) when ``loop`` asks for it and
        it can run this arm and objective, else :meth:`numpy_block`; :attr:`engine` says which."""
        if self.loop != "numpy" and self.dh.n_joints:
            from rmms_cli.ik import _compiled

            module, strict = _compiled(self.dh, self.loop)
            if module is not None and not (self.objective == "manipulability" and euler_task(self.rows_)):
                from rmms_cli.ik import compiled_track

                if not strict and self.loop == "auto" and not _cache_usable(compiled_track):
                    self.engine = "numpy"
                    return self.numpy_block
                runner = compiled_track.Runner(self.dh, self.options, self.objective, self.bound, strict)
                if runner.usable():
                    self.engine = "numba"
                    return runner.block
        self.engine = "numpy"
        return self.numpy_block

    def numpy_block(self, targets: FloatArray, at_waypoint: NDArray[np.bool_], q_prev: FloatArray, omega_prev: float,
                    ) -> tuple[FloatArray, int, int]:
        """The sub-steps of a block of targets (B, 4, 4) from q_prev (N,) with the ω history, until a stop rule ends it.

        The numpy form of :func:`rmms_cli.ik.kernel_track.track_block` (the reference): one :meth:`substep` each.

        Returns
        -------
        rows
            (B, N + N_ROW): q, then :data:`rmms_cli.ik.kernel_track.ROW_FIELDS`, for every sub-step computed.
        count
            The rows that count (the stop's row of a jump is written after them).
        stop
            :data:`rmms_cli.ik.kernel_track.STOP_NONE`, ``STOP_LOST``, ``STOP_JUMP`` or ``STOP_JUMP_LOST``.
        """
        n = self.dh.n_joints
        out = np.zeros((targets.shape[0], n + N_ROW))
        follow = self.options.follow_through
        for b in range(targets.shape[0]):
            step = self.substep(targets[b], q_prev, omega_prev)
            dq = np.abs(step.q - q_prev)
            out[b, :n] = step.q
            out[b, n:] = (step.converged, step.iterations, step.position_error, step.orientation_error, step.omega,
                          step.lam, step.omega_prev, float(np.max(dq)) if dq.size else 0.0)
            lost = not step.converged and (
                bool(at_waypoint[b]) or step.position_error > self.options.step or step.orientation_error > self.options.angle_step
            ) and not follow
            if not follow and np.any(dq > self.bound):
                return out, b, STOP_JUMP_LOST if lost else STOP_JUMP
            if lost:
                return out, b + 1, STOP_LOST
            q_prev = step.q
            omega_prev = step.omega_prev
        return out, targets.shape[0], STOP_NONE

    def _singular(self, q: FloatArray) -> tuple[float, FloatArray | None]:
        """The smallest singular value of the scaled task Jacobian at q and its right singular vector (for messages)."""
        J = jacobian_from_frames(dh_frames(self.dh, q), self.dh.prismatic, self.dh.convention)[self.rows_] * self.row_scale[:, None] * self.col
        _, S, Vt = np.linalg.svd(J, full_matrices=False)
        return (float(S[-1]), Vt[-1]) if S.size else (0.0, None)

    def rows(self) -> Iterator[TrackRow]:
        """The rows of the path, one per sub-step, as they are computed (see the class docstring).

        The first waypoint is :meth:`_first`; the sub-steps after it run in blocks on the engine (:attr:`engine`),
        the numpy one a sub-step at a time (rows are handed out as they are computed), the compiled one in pieces of
        :data:`COMPILED_PIECE`.
        """
        self.start()
        blocks = self._sub_blocks()
        while True:
            try:
                item = next(blocks, None)
            except _BadPath as exc:
                self.stop = self._bad_path(exc)
                return
            if item is None:
                return
            yield from self.advance(item)
            if self.stop is not None:
                return

    def start(self) -> None:
        """Choose the engine (:attr:`engine`) and put the loop at its start: q0, no row yet (called by :meth:`rows`)."""
        self._engine = self._block_engine()
        self._piece = 1 if self.engine == "numpy" else COMPILED_PIECE
        self._q_prev = self.q0.copy()
        self._t_path_prev: float | None = None  # the path's time of the last row
        self._t_prev: float | None = None  # the actual time of the last row (later than the path's when slowed)
        self._omega_prev = math.nan  # the ω history of equation (10)
        self._index = 0
        self.timing.advance(None)  # at rest on the first row

    def _bad_path(self, exc: _BadPath) -> TrackStop:
        return TrackStop("bad_path", self._index, max(exc.waypoint - 1, 0), f"the path stops at waypoint {exc.waypoint}: {exc.message}", cause="input")

    def advance(self, item: tuple[FloatArray, NDArray[np.intp], list | None, str, NDArray[np.bool_]]) -> Iterator[TrackRow]:
        """The rows of one block of sub-steps (an item of :meth:`_sub_blocks`) from where the loop is (after :meth:`start`).

        The first block of the loop (no row yet) is the first waypoint, solved by :meth:`_first`. A stop sets
        :attr:`stop` and ends the block; the loop's state is then that of the last row handed out (a first waypoint
        not reached leaves the loop at its start).
        """
        engine = self._engine
        poses, waypoints, times, label, at_waypoint = item
        if self._index == 0:  # the first waypoint: getting onto the path
            step = self._first(poses[0])
            q = step.q
            dq = np.abs(q - self._q_prev)
            tau = None if self.torque is None else np.asarray(self.torque(q[None], None, None), dtype=float).reshape(-1)
            if tau is not None and over_effort(tau, self.effort):
                self.stop = self._over_effort(0, int(waypoints[0]), label, tau)
                return
            if self.collision is not None and first_collision(self.collision, q[None]) == 0:
                self.stop = self._collided(self.collision, 0, int(waypoints[0]), label, q)
                return
            row = TrackRow(0, int(waypoints[0]), times[0] if times else None, q, step.converged, step.iterations, step.position_error,
                           step.orientation_error, step.omega, step.lam, float(np.max(dq)) if dq.size else 0.0, tau)
            self._count(row, step.sigma_min)
            yield row
            if not step.converged:  # its best attempt is the last row
                where = f"the first waypoint ({label})".replace(" ()", "")
                self.stop = self._not_reached(0, int(waypoints[0]), where, q, step, True)
                return
            self._q_prev, self._t_path_prev, self._t_prev, self._omega_prev, self._index = q, row.t, row.t, step.omega_prev, 1
            return
        piece = self._piece
        for a in range(0, poses.shape[0], piece):
            b = min(a + piece, poses.shape[0])
            out, count, stop = engine(poses[a:b], at_waypoint[a:b], self._q_prev, self._omega_prev)
            items, pending = self._timed_rows(out, count, times, waypoints, a, label)
            items, pending = self._checked(items, pending, label)
            for row, rates, t_path, history, added in items:
                self._count(row)
                yield row
                self.timing.advance(None if rates is None else rates[0])
                self.timing.time_added = added
                self._q_prev, self._t_path_prev, self._t_prev, self._omega_prev = row.q, t_path, row.t, history
                self._index += 1
            if pending is not None:  # a limit stops the loop before the row after the last one handed out
                self.timing.violations[:] = [v for v in self.timing.violations if v.index < pending.index]  # of rows handed out
                self.stop = pending
                return
            if stop != STOP_NONE:
                self.stop = self._stopped(stop, out, count, self._index, int(waypoints[a + count - (stop == STOP_LOST)]), label,
                                          bool(at_waypoint[a + count - (stop == STOP_LOST)]), self._q_prev)
                return

    def _timed_rows(self, out: FloatArray, count: int, times: list | None, waypoints: NDArray[np.intp], a: int, label: str,
                    ) -> tuple[list[tuple[TrackRow, tuple[FloatArray, FloatArray] | None, float | None, float, float]], TrackStop | None]:
        """The first ``count`` rows of an engine's block (the block's sub-steps from ``a`` of ``times`` and ``waypoints``)
        with their actual times: (row, (q̇, q̈) or None, the path's time, the ω history, :attr:`time_added` after it)
        each, and the stop of a sub-step whose path duration breaks a limit under ``velocity_policy="strict"`` (its row
        and those after it left out). The loop's state is left as it was: :meth:`advance` moves it row by row."""
        n = self.dh.n_joints
        values = out[:, n:].tolist()
        timing = self.timing
        saved = timing.v_prev, timing.time_added
        q_prev, t_path_prev, t_prev = self._q_prev, self._t_path_prev, self._t_prev
        items = []
        stop = None
        for r in range(count):
            conv, its, pos, rot, omega, lam, history, big = values[r]
            q = out[r, :n].copy()
            index, waypoint = self._index + r, int(waypoints[a + r])
            t_path = times[a + r] if times is not None else None
            t, rates = t_path, None
            if t_path is not None and t_path_prev is not None and t_prev is not None:
                dq, dt_path = q - q_prev, t_path - t_path_prev
                dt, broken = timing.duration(index, dq, dt_path)
                if broken:
                    words, joints = limit_words(broken, timing, dq, dt_path, self.names, self.dh.prismatic)
                    where = f"sub-step {index} (toward {label})".replace(" (toward )", "")
                    stop = TrackStop(broken, index, waypoint, f"{broken} limit at {where}: {words}", joints, broken)
                    break
                t, rates = t_prev + dt, timing.rates(dq, dt)
            items.append((TrackRow(index, waypoint, t, q, conv != 0.0, int(its), pos, rot, omega, lam, big), rates, t_path,
                          history, timing.time_added))
            timing.advance(None if rates is None else rates[0])
            q_prev, t_path_prev, t_prev = q, t_path, t
        timing.v_prev, timing.time_added = saved
        return items, stop

    def _checked(self, items: list, pending: TrackStop | None, label: str) -> tuple[list, TrackStop | None]:
        """The items of :meth:`_timed_rows` (``pending``: the stop after them) with their torques, cut before the first
        row over an effort limit, then before the first that collides (one call of each check for the block), and the
        stop of the earliest row cut (else ``pending``)."""
        if self.torque is not None and items:
            items, over = self._with_torques(items, label)
            pending = over or pending
        if self.collision is not None and items:
            hit = first_collision(self.collision, np.array([row.q for row, *_ in items]))
            if hit >= 0:
                row = items[hit][0]
                return items[:hit], self._collided(self.collision, row.index, row.waypoint, label, row.q)
        return items, pending

    def _with_torques(self, items: list, label: str) -> tuple[list, TrackStop | None]:
        """The items of :meth:`_timed_rows` with each row's τ (one call of ``torque`` for the block), cut before the
        first row over an effort limit, and that row's stop (None: none)."""
        assert self.torque is not None  # called only with a torque function
        Q = np.array([row.q for row, *_ in items])
        timed = [rates is not None for _, rates, *_ in items]
        if any(timed):
            zero = np.zeros(Q.shape[1])
            QD = np.array([rates[0] if rates is not None else zero for _, rates, *_ in items])
            QDD = np.array([rates[1] if rates is not None else zero for _, rates, *_ in items])
            tau = np.asarray(self.torque(Q, QD, QDD), dtype=float).reshape(Q.shape)
        else:
            tau = np.asarray(self.torque(Q, None, None), dtype=float).reshape(Q.shape)
        for r, (row, *_) in enumerate(items):
            row.tau = tau[r]
            if over_effort(tau[r], self.effort):
                return items[:r], self._over_effort(row.index, row.waypoint, label, tau[r])
        return items, None

    @property
    def time_added(self) -> float:
        """The time (s) the velocity and acceleration limits added to the path's so far."""
        return self.timing.time_added

    @property
    def violations(self) -> list[VelocityViolation]:
        """The velocity violations (``velocity_policy="check"`` only)."""
        return self.timing.violations

    def _count(self, row: TrackRow, sigma: float = math.nan) -> None:
        """Add a row to the run's statistics (:attr:`count`, :attr:`smallest_omega`, ...)."""
        self.count += 1
        self.converged += row.converged
        self.smallest_omega = min(self.smallest_omega, row.manipulability)
        if self.first_omega is None:
            self.first_omega = row.manipulability
            self.first_sigma = sigma
        if row.index > 0:
            self.largest_step = max(self.largest_step, row.max_joint_step)
        self.omega_last = row.manipulability

    def _stopped(self, stop: int, out: FloatArray, count: int, index: int, waypoint: int, label: str, at_waypoint: bool,
                 q_prev: FloatArray) -> TrackStop:
        """The stop of a block (:data:`rmms_cli.ik.kernel_track.STOP_LOST`, ``STOP_JUMP``, ``STOP_JUMP_LOST``) at its row
        ``count`` (a jump) or ``count - 1`` (not reached), ``index`` the next row's index."""
        n = self.dh.n_joints
        r = count - 1 if stop == STOP_LOST else count
        conv, its, pos, rot, omega, lam, history, _ = out[r, n:].tolist()
        q = out[r, :n].copy()
        step = SubStep(q, conv != 0.0, int(its), pos, rot, omega, lam, history)
        if stop == STOP_LOST:
            return self._not_reached(index - 1, waypoint, label, q, step, False, at_waypoint)
        if stop == STOP_JUMP_LOST:  # the path has left the reachable set: say so rather than blame the jump
            return self._not_reached(index, waypoint, label, q, step, False, at_waypoint)
        dq = np.abs(q - q_prev)
        where = f"sub-step {index} (toward {label})".replace(" (toward )", "")
        sigma_prev, v_prev = self._singular(q_prev)
        return self._jump(index, waypoint, where, q_prev, q, dq, np.flatnonzero(dq > self.bound), self.omega_last,
                          sigma_prev, v_prev, step)


def one_substep(T0: FloatArray, T1: FloatArray, step: float, angle_step: float) -> bool:
    """Whether the segment from T0 to T1 (4, 4) is surely one sub-step: it moves less than 0.999 ``step`` (m) and turns
    less than 0.999 ``angle_step`` (rad). Then :func:`rmms_cli.spatial.interpolation.substep_count` is 1 and the sub-step's
    target is T1 itself, found without its quaternions (the cost of a pose of :class:`rmms_cli.ik.follow.Follower` at a control tick).

    The angle is from the trace of ``R0ᵀ R1`` (within about 1e-8 rad near 0, where the bound leaves far more room).
    """
    d = T1[:3, 3] - T0[:3, 3]
    if float(d @ d) > (0.999 * step) ** 2:
        return False
    trace = float(np.einsum("ij,ij->", T0[:3, :3], T1[:3, :3]))  # tr(R0ᵀ R1) = 1 + 2 cos θ
    return math.acos(min(1.0, max(-1.0, 0.5 * (trace - 1.0)))) < 0.999 * angle_step - 1e-7


def first_block(wp: Waypoint, k: int = 0) -> tuple[FloatArray, NDArray[np.intp], list | None, str, NDArray[np.bool_]]:
    """The block of the first waypoint (``wp``, waypoint ``k``) of a loop, as :meth:`Tracker._sub_blocks` gives it."""
    return np.asarray(wp.pose, dtype=float)[None], np.full(1, k, dtype=np.intp), [wp.t], wp.label, np.ones(1, dtype=bool)


_CACHE_NOTED: list[str] = []


def _cache_usable(compiled_track: Any) -> bool:
    """Whether numba can keep the compiled loop in its cache (else ``loop="auto"`` runs numpy: compiling it again in
    every process costs about a minute of CPU); the reason it cannot is said once per process on stderr."""
    why = compiled_track.cache_problem()
    if why is None:
        return True
    if not _CACHE_NOTED:
        _CACHE_NOTED.append(why)
        print(f"note: numba cannot keep the compiled tracking loop in {compiled_track.CACHE_DIR} ({why}); the numpy "
              "loop runs (NUMBA_CACHE_DIR names another place; loop \"numba\" compiles it in every process)",
              file=sys.stderr, flush=True)
    return False


class _BadPath(Exception):
    def __init__(self, waypoint: int, message: str):
        super().__init__(message)
        self.waypoint = waypoint
        self.message = message
