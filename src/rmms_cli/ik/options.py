"""Settings, results, tunable constants and input checks of the IK solver (:mod:`rmms_cli.ik` is the entry point).

The algorithm is described in the docstring of :mod:`rmms_cli.ik` and written
in :mod:`rmms_cli.ik.kernel`; the constants here are its tunable numbers.
Errors raised here name the argument of the library (``eps``, ``restarts``,
``q0``...); the command line names its flag instead (``--eps``, ...), see
:func:`rmms_cli.cli.cmd_ik`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from rmms_cli.errors import RmmsInputError
from rmms_cli.kinematics.jacobian import GIMBAL_FLOOR, task_rows, task_tuple  # noqa: F401 (GIMBAL_FLOOR: one of the constants)
from rmms_cli.limits import EPS_RANGE, MAX_ITER, MAX_LAMBDA
from rmms_cli.spatial import se3
from rmms_cli.typing import FloatArray

#: Default convergence tolerance on every element of the scaled pose error.
DEFAULT_EPS = 5e-7
#: Default iteration bound per attempt.
DEFAULT_MAX_ITER = 50
#: Largest iteration bound per attempt that the solver accepts (:data:`rmms_cli.limits.MAX_ITER`).
MAX_ITER_LIMIT = MAX_ITER
#: Default number of restarts (extra attempts from seeded quasi-random starts).
DEFAULT_RESTARTS = 50
#: Largest number of restarts that the solver accepts (the starts are computed one at a time, never stored).
MAX_RESTARTS = 10_000
#: Default largest element of one step (rad, or scaled length for prismatic joints): None, no fixed bound.
DEFAULT_MAX_STEP: float | None = None
#: The paper's threshold on ω_{k+1}/ω_k.
DEFAULT_MU = 1.0 / math.sqrt(10.0)
#: Seed of the random restarts when ``IKOptions.seed`` is None (every run is reproducible).
DEFAULT_SEED = 0
#: Largest seed (seeds are integers in [0, MAX_SEED]).
MAX_SEED = 2**63 - 1
#: The numeric methods: the singularity-robust inverse (equation (10)'s damping) and the pseudoinverse.
METHODS = ("sr", "pinv")
#: Targets farther than this from the origin (m) are rejected as input errors (no arm reaches them).
MAX_TARGET_DISTANCE = 1e6

# The numbers of the algorithm (see the docstring of rmms_cli.ik).
#: Relative cut-off on singular values (times max σ); smaller ones count as zero.
RCOND = 1e-12
#: At or below this (scaled) manipulability the ratio of equation (10) is undefined: λ = λ0.
OMEGA_FLOOR = 1e-12
#: J counts as exactly singular when its smallest singular value is below this times the largest.
SINGULAR_RCOND = 1e-9
#: Size (rad, or scaled length) of the fixed nudge that moves an exactly singular iterate off the singularity.
NUDGE_SIZE = 0.02
#: The Cholesky path is used when every pivot² exceeds this times the largest diagonal element of J J^T.
CHOL_RCOND = 1e-10
#: Relative shift added to J J^T before the Cholesky factorisation (keeps it defined at singular J).
CHOL_SHIFT = 1e-12
#: Halvings of a step that does not decrease the error before the attempt counts as stalled.
MAX_BACKTRACK = 4
#: Stall test: an attempt ends when |e|² has not fallen below STALL_FACTOR times its value STALL_WINDOW steps before.
STALL_WINDOW = 5
#: The fraction of the stall test (see STALL_WINDOW).
STALL_FACTOR = 0.9
#: After a rejected step, the next trial moves no joint by more than this (rad / m).
BACKTRACK_STEP = 1.0
#: A joint is at a limit, or cut by it, within this (rad / m).
LIMIT_TOL = 1e-9
# GIMBAL_FLOOR (from rmms_cli.kinematics.jacobian): cos²(pitch) is floored at it in the rows of roll, pitch and yaw.
#: A target whose cos(pitch) is below this has no roll and yaw of its own: a task with one of them (not all three) refuses it.
GIMBAL_TARGET_TOL = 1e-6
#: Jacobi SVD of the kernel: convergence (|h_p · h_q| ≤ this · |h_p| |h_q|), sweeps, negligible columns (times |G|_F²).
JACOBI_TOL = 1e-15
JACOBI_SWEEPS = 40
JACOBI_NEGLIGIBLE = 1e-32
#: Room for parallel restart attempts in the vector of the vectorized solver: at least this many rows.
PARALLEL_MIN = 16
#: At most this many attempts of one target run at once in the vectorized solver.
PARALLEL_MAX = 8
#: ``trace=True`` keeps at most this many iterations per target (later ones are counted, not kept).
TRACE_MAX_ROWS = 100_000


@dataclass(frozen=True)
class IKOptions:
    """Settings of the solver (see the docstring of :mod:`rmms_cli.ik`).

    Attributes
    ----------
    method
        ``"sr"`` (singularity-robust, default) or ``"pinv"``.
    eps
        Convergence tolerance on every element of the scaled pose error
        (dimensionless: scaled length or rad); None -> :data:`DEFAULT_EPS`.
    max_iter
        Newton steps per attempt, 1..:data:`MAX_ITER_LIMIT` (an attempt also ends early when it stalls).
    mu
        Threshold μ on ω_{k+1}/ω_k in equation (10), in (0, 1].
    lambda0
        λ0 of equation (10); None -> 0.1 · eps.
    damping
        Fixed λ ≥ 0 instead of equation (10) (sr only); None -> automatic.
    task
        Task rows: ``full``, ``position``, ``planar``, or a mask like ``xyz+yaw``.
    restarts
        Extra attempts from seeded quasi-random starts when an attempt fails, 0..:data:`MAX_RESTARTS`.
    seed
        Seed of the restarts, 0..:data:`MAX_SEED`; None -> :data:`DEFAULT_SEED` (every run is reproducible).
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
        Norm of the task's rotation rows in radians (0 without them): the
        rotation angle for ``full`` and ``orientation``, the roll / pitch / yaw
        differences for a mask with one or two of them.
    manipulability
        ω of the scaled arm (task rows) at q.
    method
        ``"sr"`` or ``"pinv"``.
    trace
        With ``trace=True``: one dict per iteration of every attempt made.
    message
        Why it did not converge (empty when it did).
    last_lambda
        λ of the last step of the reported attempt (0 without a step).
    tau
        With a payload check (:meth:`rmms_cli.arm.Arm.ik` ``payload=``): (N,) the joint torques that hold
        the arm and its payload at q (N·m or N), else None.
    load
        With ``tau``: (N,) |τ| / each joint's effort limit (NaN for a joint without one), else None.
        A solution with a load above 1 is not converged: the solver tried its other restarts or
        closed-form branches, and ``message`` says that every one it reached was over a limit.
    collision_free
        With a collision check (:meth:`rmms_cli.arm.Arm.ik` ``collision=``): whether q is free of
        self-collision, the floor and the obstacles, else None. A colliding solution is not converged.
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
    last_lambda: float = 0.0
    tau: np.ndarray | None = None
    load: np.ndarray | None = None
    collision_free: bool | None = None

    @property
    def within_effort(self) -> bool | None:
        """Whether every joint is within its effort limit at q (None without a payload check)."""
        if self.load is None:
            return None
        return not bool(np.any(np.asarray(self.load, dtype=float) > 1.0))


def _is_int(value: object) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def check_options(options: IKOptions) -> None:
    """Raise :class:`RmmsInputError` (source: the name of the argument, e.g. ``restarts``) for an invalid setting.

    An :class:`IKOptions` is checked once: it is frozen, so the object remembers that it passed
    (unless its ``task`` is a mutable sequence, which could change afterwards).
    """
    if getattr(options, "_valid", False):
        return
    _check_options(options)
    if isinstance(options, IKOptions) and isinstance(options.task, (str, tuple)):
        object.__setattr__(options, "_valid", True)  # not a field: equality, hashing and replace() ignore it


def mu_problem(mu: float) -> str | None:
    """What is wrong with a threshold μ on ω_{k+1}/ω_k (equation 10), or None: it must be in (0, 1]."""
    if math.isfinite(mu) and 0 < mu <= 1:
        return None
    return f"expected a threshold in (0, 1], got {mu:g}"


def lambda0_problem(lambda0: float, what: str = "λ0") -> str | None:
    """What is wrong with a λ0 of equation (10) (or a fixed damping λ), or None: it must be in [0, MAX_LAMBDA].

    ``what`` names the value in the message (``"λ0"``, ``"a fixed damping λ"``, ``"a number"``).
    """
    if math.isfinite(lambda0) and 0 <= lambda0 <= MAX_LAMBDA:
        return None
    return f"expected {what} from 0 to {MAX_LAMBDA:g}, got {lambda0:g}"


def _check_options(options: IKOptions) -> None:
    def bad(name: str, message: str) -> RmmsInputError:
        return RmmsInputError(message, source=name)

    if options.method not in METHODS:
        raise bad("method", f"expected one of {', '.join(METHODS)}, got {options.method!r}")
    eps = options.tolerance
    if not (math.isfinite(eps) and eps > 0):
        raise bad("eps", f"expected a tolerance > 0, got {eps:g}")
    if not EPS_RANGE[0] <= eps <= EPS_RANGE[1]:  # below EPS_RANGE[0] double precision cannot meet it
        raise bad("eps", f"expected a tolerance from {EPS_RANGE[0]:g} to {EPS_RANGE[1]:g}, got {eps:g}")
    if not (_is_int(options.max_iter) and 1 <= options.max_iter <= MAX_ITER_LIMIT):
        raise bad("max_iter", f"expected an integer ≥ 1 and ≤ {MAX_ITER_LIMIT:,}, got {options.max_iter!r}")
    problem = mu_problem(options.mu)
    if problem is not None:
        raise bad("mu", problem)
    problem = lambda0_problem(options.lambda_0)
    if problem is not None:
        raise bad("lambda0", problem)
    problem = None if options.damping is None else lambda0_problem(options.damping, "a fixed damping λ")
    if problem is not None:
        raise bad("damping", problem)
    if options.damping is not None and options.method != "sr":
        raise bad("damping", "a fixed damping applies to method sr only")
    if not (_is_int(options.restarts) and 0 <= options.restarts <= MAX_RESTARTS):
        raise bad("restarts", f"expected an integer ≥ 0 and ≤ {MAX_RESTARTS:,}, got {options.restarts!r}")
    if options.seed is not None and not (_is_int(options.seed) and 0 <= options.seed <= MAX_SEED):
        raise bad("seed", f"expected an integer ≥ 0 and ≤ {MAX_SEED} (2^63 - 1), got {options.seed!r}")
    if options.max_step is not None and not (math.isfinite(options.max_step) and options.max_step > 0):
        raise bad("max_step", f"expected a step bound > 0, got {options.max_step:g}")
    task_rows(options.task)


def check_targets(world_T_targets: ArrayLike, *, screened: bool = False) -> FloatArray:
    """Targets as a (B, 4, 4) float array (a (4, 4) pose becomes a batch of one).

    Parameters
    ----------
    world_T_targets
        (4, 4) or (B, 4, 4) desired ``world_T_tool`` poses (m).
    screened
        True when the caller has already passed these targets through the rigidity screen
        (:func:`rmms_cli.spatial.se3.rigid_defects`; a batch job's rows): only the shape and the
        distance are checked, each target's rigidity is not screened a second time.

    Raises
    ------
    RmmsInputError
        For a pose that is not a rigid transform (:func:`rmms_cli.spatial.se3.rigid_defect`:
        non-finite, not orthonormal, a reflection, a bad last row) or whose
        position is farther than :data:`MAX_TARGET_DISTANCE` m from the origin.
    """
    T = np.asarray(world_T_targets, dtype=float)
    if T.ndim == 2:
        T = T[None]
    if T.ndim != 3 or T.shape[-2:] != (4, 4):
        raise RmmsInputError(f"expected target poses of shape (B, 4, 4), got {T.shape}", source="target")
    if T.shape[0] == 1:  # one target: the screen on Python floats (numpy calls cost more than the tests here)
        x, y, z = T.item(3), T.item(7), T.item(11)
        if (screened or not se3.rigid_defects(T[0])) and math.sqrt(x * x + y * y + z * z) <= MAX_TARGET_DISTANCE:
            return T
        bad = np.ones(1, dtype=bool)
    else:
        with np.errstate(invalid="ignore", over="ignore"):
            bad = ~(np.linalg.norm(T[:, :3, 3], axis=-1) <= MAX_TARGET_DISTANCE)
        if not screened:
            bad |= se3.rigid_defects(T)
    if bad.any():
        b = int(np.flatnonzero(bad)[0])
        where = "target" if T.shape[0] == 1 else f"target {b + 1}"
        defect = None if screened else se3.rigid_defect(T[b])
        if defect is not None:
            raise RmmsInputError(f"not a rigid transform: {defect}", source=where)
        with np.errstate(over="ignore"):
            dist = float(np.linalg.norm(T[b, :3, 3]))
        raise RmmsInputError(f"target position is {dist:.3g} m from the origin; expected at most {MAX_TARGET_DISTANCE:g} m", source=where)
    return T


def check_gimbal(targets: FloatArray, rows: np.ndarray | tuple[int, ...]) -> None:
    """Refuse targets whose roll or yaw is asked for alone but undefined (the target's pitch is ±90°).

    With one or two of roll, pitch and yaw in the task, those rows are the URDF
    angles of the tool (``R = Rz(yaw) Ry(pitch) Rx(roll)``); at pitch = ±90° (the
    tool's x axis vertical) only ``yaw ∓ roll`` is defined, so a task asking for
    roll or yaw without the whole orientation has no target value.
    """
    rot = [r for r in (rows if isinstance(rows, tuple) else task_tuple(rows)) if r >= 3]
    if len(rot) in (0, 3) or not (3 in rot or 5 in rot):
        return
    cos_pitch = np.hypot(targets[:, 0, 0], targets[:, 1, 0])
    bad = np.flatnonzero(cos_pitch < GIMBAL_TARGET_TOL)
    if bad.size:
        where = "target" if targets.shape[0] == 1 else f"target {bad[0] + 1}"
        raise RmmsInputError(
            "the target's pitch is ±90° (its x axis is vertical), so its roll and yaw are not defined separately; "
            "use the task full or orientation, or a mask without roll and yaw", source=where)


def failure_message(options: IKOptions, restarts_used: int, pos_err: float, rot_err: float) -> str:
    """The ``message`` of a result that did not converge."""
    return (
        f"did not converge to eps = {options.tolerance:g} within {options.max_iter} iterations "
        f"per attempt and {restarts_used} restart(s); best attempt: position error "
        f"{pos_err:.3g} m, orientation error {rot_err:.3g} rad"
    )


def seed_of(options: IKOptions) -> int:
    """The seed of the restarts: ``options.seed``, or :data:`DEFAULT_SEED` when None."""
    return DEFAULT_SEED if options.seed is None else int(options.seed)
