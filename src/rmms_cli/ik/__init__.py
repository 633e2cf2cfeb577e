"""Inverse kinematics: closed-loop Newton-Raphson with the pseudoinverse or the singularity-robust inverse.

This follows the paper's section 4 (Kelmar & Khosla, equations (2)-(10)),
with the differences listed under *Where we differ from the paper* below. The
algorithm is written once, in :mod:`rmms_cli.ik.kernel` (see *Where the code
is* at the end).

The iteration
-------------
Everything is done on the paper's *scaled arm* (:mod:`rmms_cli.kinematics.jacobian`):
lengths are divided by ``s = DHTable.length_scale()`` (the largest |a_i|,
|d_i|), so position errors, prismatic joint steps, λ and ε are dimensionless
and comparable with the orientation error in radians. One iteration at q_k is

1. ``dx_k`` = the task rows of ``[ (p_d − p(q_k)) / s ; r ]`` (``full``,
   ``position``, ``planar``, masks like ``xyz+yaw``; see
   :func:`rmms_cli.kinematics.jacobian.parse_task`), where the rotation rows
   ``r`` are

   * with all three of roll, pitch, yaw (``full``, ``orientation``): the rotation
     vector ``log(R_d R(q_k)^T)`` (axis · angle, world frame), the exact
     geodesic error. Unlike the small-angle form ``0.5 Σ x_i × x_di`` (which is
     ``sin θ`` times the axis and vanishes at θ = 180°), it keeps pointing at the
     target however far away it is;
   * with one or two of them (``planar`` = x y yaw, ``xyz+yaw``, ...): the
     differences of the URDF angles of the target and the tool
     (``R = Rz(yaw) Ry(pitch) Rx(roll)``), wrapped into [-π, π). *yaw* is the
     heading of the tool's x axis about world z, *pitch* its elevation and *roll*
     the rotation about it; the Jacobian rows are their exact rates
     (:func:`rmms_cli.kinematics.jacobian.task_jacobian`, e.g. yaw rate
     ``ω_z + tan(pitch) (cos(yaw) ω_x + sin(yaw) ω_y)``). A component of the
     rotation vector would not do: it depends on the roll and pitch that the
     task leaves free, so ``xyz+yaw`` could fail on a reachable target. At
     gimbal lock (pitch ±90°, the x axis vertical) roll and yaw are undefined:
     a target there is refused for a task with roll or yaw but not all three
     (:func:`rmms_cli.ik.options.check_gimbal`), and ``cos² pitch`` is floored at
     :data:`rmms_cli.kinematics.jacobian.GIMBAL_FLOOR` in the Jacobian of an iterate that passes through it.
     On a planar arm (all axes vertical) the yaw error is exactly the rotation
     about z, as before;
2. stop if every element of ``dx_k`` is within ε (and q_k is inside the
   joint limits, which the iteration maintains);
3. ``dq_k = G(q_k) dx_k`` with ``J`` the scaled task Jacobian and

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
   are applied (:func:`rmms_cli.ik.kernel.limit_one`). The step length
   α ∈ (0, 1] comes from the line search below; the direction is always that
   of the chosen method.

Attempts, restarts and the result
---------------------------------
An attempt ends when it converges, when it *stalls* (see below) or after
``max_iter`` (default :data:`DEFAULT_MAX_ITER`, at most :data:`MAX_ITER_LIMIT`)
steps. A failed attempt is followed by the next of ``restarts`` (default
:data:`DEFAULT_RESTARTS`, at most :data:`MAX_RESTARTS`) seeded quasi-random
starts inside the limits, each computed when it is needed (point k of a
Halton sequence with a seeded shift: nothing is allocated per restart); the
first attempt starts at ``q0`` if given, else at :func:`default_start`. The
result is the first (lowest-numbered) converged attempt, or, when none
converges, the attempt that ended with the smallest ``|dx|²`` (the first of
equal ones; the first attempt is kept even if its error were not finite, so
that there is always an answer).

The restart starts depend on the seed only (``seed=None`` means
:data:`DEFAULT_SEED`; seeds are integers in [0, :data:`MAX_SEED`]): they are
the same sequence for every target, so a target's answer does not depend on
the other targets of a batch, on the chunks of ``rmms ik --targets`` or on
where an interrupted run was resumed.

Where we differ from the paper (additions it does not have)
------------------------------------------------------------
The paper's iteration is plain Newton-Raphson from one start. The
*globalisation* below (how far to go along the method's direction, when to
give up an attempt, what to do at joint limits) is ours; the direction of
every step is that of ``method``.

* **Backtracking line search** on the scaled error ``|dx|²``: the full step
  (α = 1) is tried first; a step that does not decrease ``|dx|²`` is
  rejected and the next trial moves no joint by more than
  :data:`BACKTRACK_STEP` (1 rad, or scaled length) and at most half as far as
  the rejected one. After :data:`MAX_BACKTRACK` rejected trials the attempt
  has *stalled*. (A fixed bound on every step, ``max_step``, is available,
  default none: measured on 1000 random targets per arm, a 0.5-1 rad bound
  needed more restarts, because a step dominated by a near-singular
  direction is shrunk as a whole.)
* **Stall detection**: an attempt also ends when ``|dx|²`` has not fallen
  below :data:`STALL_FACTOR` times its value :data:`STALL_WINDOW` steps
  earlier, so restarts are cheap.
* **Joint limits**: revolute joints without limits are wrapped into [-π, π);
  revolute joints with limits are first wrapped by a multiple of 2π into the
  window starting at the lower limit, and clamped to the nearer limit (a tie
  goes to the upper one) if the angle still lies outside; prismatic joints are
  clamped. Values already inside are kept exactly. A solution outside the
  limits can never be reported as converged.
* **Active set**: a joint that sits at a limit (within :data:`LIMIT_TOL`) and
  that the step would push through it (modulo 2π, the multiple rounded as
  ``floor(x + 0.5)``) is taken out of J for that step: the step is solved, with
  the same λ, on the free columns of J, so the other joints do the work
  instead of the clamped step going nowhere. (Solving on the free columns is
  the step of J with those columns zeroed, but it keeps the Cholesky path
  where the zeroed J would be exactly singular.)
* **Exact singularities**: singular values below ``RCOND · max(σ)`` are
  treated as zero (no step along them), so ``pinv`` never gives NaN or inf. At
  an exactly singular iterate (σ_min ≤ :data:`SINGULAR_RCOND` σ_max) a fixed,
  reproducible nudge of :data:`NUDGE_SIZE` per joint is added, and the first
  finite trial of that step is taken, whatever its error.
* **Damping floor at an exact singularity** for ``sr``: equation (10) needs
  ω_k > 0 and a previous iterate; at the first iteration of an attempt the
  ratio counts as 1 (λ = 0), and when ω ≤ :data:`OMEGA_FLOOR` we use λ = λ0,
  the paper's "magnitude of the scale factor at singular points".
* **Tasks with more rows than joints** (a full pose asked of a 3-DOF arm):
  least-squares step and ω = product of the singular values (sqrt(det(J^T J))).

Numerics
--------
The K x K normal matrix ``A = J J^T`` (K = M ≤ N; ``J^T J`` for N < M) is
shifted by :data:`CHOL_SHIFT` times its largest diagonal element and
factorised by Cholesky, which also gives ``ω = Π L_ii``. When every pivot²
exceeds :data:`CHOL_RCOND` times the largest diagonal element (J
well-conditioned) the step is solved from the factor (refactorised with
``+ λI`` when λ > 0); otherwise the SVD gives the step with the rank cut-off,
the exact ω and the singular flag. ``svd_step``, ``step``, ``sr_lambda``,
``apply_limits`` and ``pose_error`` are the raw pieces over arrays, used as
they are by ``rmms experiment singularity``.

Default tolerance
-----------------
ε (:data:`DEFAULT_EPS` = 5e-7) bounds every element of the scaled error, so
the position error is at most ``√3 · 5e-7 · s < 1e-6 · s`` metres and the
orientation error (the rotation angle) at most ``√3 · 5e-7 < 1e-6`` rad.

Where the code is
-----------------
* :mod:`rmms_cli.ik.kernel` (+ :mod:`~rmms_cli.ik.kernel_linalg`): the algorithm for one target,
  written once in the subset of Python that numba compiles.
* :mod:`rmms_cli.ik.builds`: the plain-Python build of it (the default
  install: lists and floats, with the numpy/LAPACK twins of
  :mod:`rmms_cli.ik.lapack` for the small linear algebra).
* :mod:`rmms_cli.ik.compiled`: the numba build (the ``fast`` extra), for one
  target and for batches (one target after the other, on numba's threads).
* :mod:`rmms_cli.ik.vectorized`: the numpy solver of ``solve_batch`` without
  numba, one pass per round over every running attempt of every target,
  built from the array forms of the steps (:mod:`rmms_cli.ik.steps`). It emits
  the kernel's trace, and the tests compare it with the kernel step by step.

Backends
--------
``solve`` and ``solve_batch`` run the compiled build when numba is installed,
else the plain-Python build (``solve``) and the vectorized solver
(``solve_batch``). The environment variable ``RMMS_IK_BACKEND`` chooses:
``auto`` (default), ``numpy`` (never numba) or ``numba`` (always; an error if it
is not installed). ``RMMS_NO_NUMBA`` (deprecated, for one release) still works:
set to anything but ``""`` or ``"0"`` it means ``numpy``, ``"0"`` means
``numba`` when installed. numba is imported on the first solve that uses it,
never at the import of this module; :func:`backend` tells which one runs. The
forms agree in meaning (the same convergence criterion and flag, answers inside
the limits, verified by FK) and, step by step, up to rounding.
"""

from __future__ import annotations

import math
import os
import sys
import warnings

import numpy as np

from rmms_cli.dh.table import DHTable
from rmms_cli.errors import RmmsInputError
from rmms_cli.errors import exception_line as _why
from rmms_cli.ik.options import (
    BACKTRACK_STEP,
    CHOL_RCOND,
    CHOL_SHIFT,
    DEFAULT_EPS,
    DEFAULT_MAX_ITER,
    DEFAULT_MAX_STEP,
    DEFAULT_MU,
    DEFAULT_RESTARTS,
    DEFAULT_SEED,
    LIMIT_TOL,
    MAX_BACKTRACK,
    MAX_ITER_LIMIT,
    MAX_RESTARTS,
    MAX_SEED,
    MAX_TARGET_DISTANCE,
    METHODS,
    NUDGE_SIZE,
    OMEGA_FLOOR,
    PARALLEL_MAX,
    PARALLEL_MIN,
    RCOND,
    SINGULAR_RCOND,
    STALL_FACTOR,
    STALL_WINDOW,
    IKOptions,
    IKResult,
    check_gimbal,
    check_options,
    check_targets,
)
from rmms_cli.ik.starts import default_start, task_singularity
from rmms_cli.ik.steps import (
    apply_limits,
    blocked_joints,
    clamp_step,
    halton,
    pose_error,
    random_starts,
    rotation_log,
    singular_nudge,
    sr_lambda,
    step,
    svd_step,
    task_error,
)
from rmms_cli.kinematics.jacobian import task_rows, task_tuple

#: The submodules, imported on first use where they are not already (PEP 562): ``compiled`` and
#: ``compiled_track`` import numba, so they load only when asked for.
_SUBMODULES = (
    "analytic", "builds", "compiled", "compiled_track", "follow", "kernel", "kernel_linalg", "kernel_track", "lapack",
    "options", "starts", "steps", "track_limits", "track_stops", "tracking", "vectorized",
)

__all__ = [
    "solve", "solve_batch", "backend", "requested_backend", "result_to_json", "default_start", "task_singularity",
    "IKOptions", "IKResult", "check_options", "check_targets", "check_gimbal", "task_rows", "BACKENDS", "BACKEND_ENV",
    "NO_NUMBA_ENV",
    # the closed form
    "family", "solve_all",
    # the raw steps over arrays
    "rotation_log", "pose_error", "task_error", "sr_lambda", "svd_step", "step", "clamp_step", "apply_limits",
    "blocked_joints", "singular_nudge", "halton", "random_starts",
    # constants
    "DEFAULT_EPS", "DEFAULT_MAX_ITER", "MAX_ITER_LIMIT", "DEFAULT_RESTARTS", "MAX_RESTARTS", "DEFAULT_MAX_STEP",
    "DEFAULT_MU", "DEFAULT_SEED", "MAX_SEED", "METHODS", "MAX_TARGET_DISTANCE", "RCOND", "OMEGA_FLOOR",
    "SINGULAR_RCOND", "NUDGE_SIZE", "CHOL_RCOND", "CHOL_SHIFT", "MAX_BACKTRACK", "STALL_WINDOW", "STALL_FACTOR",
    "BACKTRACK_STEP", "LIMIT_TOL", "PARALLEL_MIN", "PARALLEL_MAX",
    *_SUBMODULES,
]


def __getattr__(name: str) -> object:
    """The submodule ``name`` of ``__all__`` (``compiled``, ``tracking``, ...), imported on first access."""
    if name in _SUBMODULES:
        import importlib

        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    """``__all__``: ``dir()`` shows the API and nothing else."""
    return sorted(__all__)


# --------------------------------------------------------------------------- solver


def _start(dh: DHTable, q0: object, count: int | None) -> np.ndarray:
    """The first starts: (N,) (count None) or (count, N); q0 None -> :func:`default_start`. Raises naming ``q0``."""
    N = dh.n_joints
    if q0 is None:
        start = default_start(dh)
        return start if count is None else np.broadcast_to(start, (count, N)).copy()
    start = np.array(q0, dtype=float)  # a copy
    shapes = ((N,),) if count is None else ((N,), (count, N))
    if start.shape not in shapes:
        raise RmmsInputError(f"expected {N} joint values per start, got shape {start.shape}", source="q0")
    # A finite sum is the quick test (an overflow to inf only sends finite values to the exact one).
    if not math.isfinite(sum(start.tolist()) if start.ndim == 1 else float(start.sum())) and not np.all(np.isfinite(start)):
        raise RmmsInputError("start joint values must be finite", source="q0")
    return start if count is None or start.ndim == 2 else np.broadcast_to(start, (count, N)).copy()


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
        (N,) start (rad / m); None -> :func:`default_start`. Brought inside the limits first.
    options
        Solver settings.
    backend
        ``"auto"`` (see :func:`backend`), ``"numpy"`` (the plain-Python build of the kernel)
        or ``"numba"`` (the compiled build; an error when numba is not installed).

    Returns
    -------
    IKResult
        The same as ``solve_batch(dh, world_T_target[None], q0, options)[0]`` on the
        compiled backend; on the numpy backend the same algorithm in other arithmetic
        (the same steps up to rounding).

    Raises
    ------
    RmmsInputError
        For invalid options, a non-rigid or absurdly far target, or a q0 of the wrong
        length (the message names the argument: ``q0``, ``restarts``, ...).
    """
    check_options(options)
    if np.shape(world_T_target) != (4, 4):
        raise RmmsInputError(f"expected a target pose of shape (4, 4), got {np.shape(world_T_target)}", source="target")
    target = check_targets(world_T_target)
    check_gimbal(target, task_tuple(options.task))
    start = _start(dh, q0, None)
    result = _on_compiled(dh, backend, "solve_one", target[0], start, options)
    if result is None:
        from rmms_cli.ik.builds import solve_one_plain

        result = solve_one_plain(dh, target[0], start, options)
    return _explain(dh, options, [result])[0]


def solve_batch(
    dh: DHTable,
    world_T_targets: np.ndarray,
    q0: np.ndarray | None = None,
    options: IKOptions = IKOptions(),
    *,
    backend: str = "auto",
    screened: bool = False,
) -> list[IKResult]:
    """Solve many targets at once.

    The compiled backend solves the targets one after the other in compiled
    code (on numba's threads for large batches); the numpy backend runs the
    vectorized solver: one numpy pass per round over every running attempt
    (one row per (target, attempt), each with its own λ, ω history, step
    length, iteration count and stall history); restart attempts of a target
    whose first attempt failed run several at a time when the vector has room,
    and the reported attempt is the lowest-numbered one that converges, as if
    they had run one after the other. Either way a target's answer depends on
    the target, its start and the options only (bit-identical whatever batch it
    is in).

    Parameters
    ----------
    dh
        DH table of the arm (SI).
    world_T_targets
        (B, 4, 4) desired poses (m).
    q0
        None (:func:`default_start`), (N,) shared start, or (B, N) one start per target (rad / m).
    options
        Solver settings.
    backend
        ``"auto"``, ``"numpy"`` or ``"numba"``, as for :func:`solve`.
    screened
        The targets passed the rigidity screen already (a batch job's rows, the design search's
        targets): only their shape and distance are checked (:func:`check_targets`).

    Returns
    -------
    list of IKResult
        In input order.
    """
    check_options(options)
    targets = check_targets(world_T_targets, screened=screened)
    check_gimbal(targets, task_tuple(options.task))
    B = targets.shape[0]
    start = _start(dh, q0, B)
    if B == 0:
        return []
    results = _on_compiled(dh, backend, "solve_many", targets, np.ascontiguousarray(start), options)
    if results is None:
        from rmms_cli.ik.vectorized import solve_many

        results = solve_many(dh, targets, start, options)
    return _explain(dh, options, results)


def _explain(dh: DHTable, options: IKOptions, results: list[IKResult]) -> list[IKResult]:
    """Say "singular for this task" in the message of a failure when the task rows lose rank everywhere."""
    if (results[0].converged if len(results) == 1 else all(r.converged for r in results)):
        return results
    reason = task_singularity(dh, options.task)
    if reason is not None:
        for r in results:
            if not r.converged:
                r.message = f"singular for this task: {reason}; {r.message}"
    return results


# --------------------------------------------------------------------------- backends

#: Environment variable choosing the backend of solve / solve_batch: auto (default), numpy or numba.
BACKEND_ENV = "RMMS_IK_BACKEND"
#: Deprecated alias (one release): anything but "" or "0" means numpy, "0" means numba when installed.
NO_NUMBA_ENV = "RMMS_NO_NUMBA"
#: Values of the ``backend`` argument of :func:`solve` and :func:`solve_batch` (and of RMMS_IK_BACKEND).
BACKENDS = ("auto", "numpy", "numba")
_COMPILED: object = None  # rmms_cli.ik.compiled once imported, False when it cannot be used, None before the first try
_WHY = ""  # why it cannot be used, when _COMPILED is False
_UNUSABLE_NOTE = "compiled-unusable"  # in _WARNED once the note is said (or needs no saying: numba is not installed)
_WARNED: set[str] = set()


def requested_backend() -> tuple[str, bool]:
    """The backend the environment asks for, and whether it insists: ``(choice, strict)``.

    ``RMMS_IK_BACKEND`` (``auto``, ``numpy``, ``numba``; strict), else the
    deprecated ``RMMS_NO_NUMBA`` (not strict: ``"0"`` prefers numba but falls back
    to numpy), else ``("auto", False)``.

    Raises
    ------
    RmmsInputError
        For another value of RMMS_IK_BACKEND (source: the variable's name).
    """
    raw = os.environ.get(BACKEND_ENV)
    legacy = os.environ.get(NO_NUMBA_ENV)
    if not raw and not legacy:
        return "auto", False
    value = (raw or "").strip().lower()
    if value:
        if value not in BACKENDS:
            raise RmmsInputError(f"expected auto, numpy or numba, got {value!r}", source=BACKEND_ENV)
        return value, True
    if legacy is None or legacy == "":
        return "auto", False
    if NO_NUMBA_ENV not in _WARNED:
        _WARNED.add(NO_NUMBA_ENV)
        warnings.warn(f"{NO_NUMBA_ENV} is deprecated and goes in the next release; use {BACKEND_ENV}=numpy or "
                      f"{BACKEND_ENV}=numba", DeprecationWarning, stacklevel=3)
    return ("numba", False) if legacy == "0" else ("numpy", False)


def _unusable(why: str, strict: bool) -> None:
    """The compiled backend cannot be used (why: one line): recorded; said once on stderr unless the caller insists
    on numba (it raises an error that says why) or numba is not installed (a plain install: nothing to say)."""
    global _COMPILED, _WHY
    _COMPILED, _WHY = False, why
    if not strict and _UNUSABLE_NOTE not in _WARNED:
        _WARNED.add(_UNUSABLE_NOTE)
        print(f"note: the compiled IK backend is not available ({why}); using numpy", file=sys.stderr, flush=True)


def _compiled_module(strict: bool = False):  # noqa: ANN202
    """:mod:`rmms_cli.ik.compiled`, imported on first use, or None (numba not installed, or not importable)."""
    global _COMPILED
    if _COMPILED is None:
        try:
            with warnings.catch_warnings():  # numba's own warnings on import (deprecations) are not the user's business
                warnings.simplefilter("ignore")
                from rmms_cli.ik import compiled
        except ImportError as exc:
            if isinstance(exc, ModuleNotFoundError) and exc.name == "numba":  # not installed: the numpy backend, quietly
                _WARNED.add(_UNUSABLE_NOTE)
            _unusable(_why(exc), strict)
        else:
            _COMPILED = compiled
    elif _COMPILED is False and _WHY:
        _unusable(_WHY, strict)
    return _COMPILED or None


def _not_available(source: str) -> RmmsInputError:
    return RmmsInputError(f"the numba backend was asked for but is not available ({_WHY or 'numba is not installed'}); pip install numba, or from "
                          "a clone of rmms: pip install '.[fast]'", source=source)


def _compiled(dh: DHTable, backend: str = "auto") -> tuple[object, bool]:
    """The compiled module for this call, or None (the numpy backend), and whether the caller insists on it."""
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    if dh.n_joints == 0:
        return None, False
    choice, strict = (backend, True) if backend != "auto" else requested_backend()
    if choice == "numpy":
        return None, False
    strict = strict and choice == "numba"
    module = _compiled_module(strict)
    if module is None and strict:
        raise _not_available(BACKEND_ENV if backend == "auto" else "backend")
    return module, strict


def _on_compiled(dh: DHTable, backend: str, function: str, *args: object):  # noqa: ANN202
    """``compiled.<function>(dh, *args)`` when this call runs on the compiled backend, else None (the numpy backend).

    A compile or cache error of numba on the first solve of the process (compiled.Unavailable) is said once on
    stderr and the numpy backend takes over, or, when the caller insists on numba, raised as an RmmsInputError.
    """
    module, strict = _compiled(dh, backend)
    if module is None:
        return None
    try:
        return getattr(module, function)(dh, *args)
    except module.Unavailable as exc:  # type: ignore[attr-defined]
        _unusable(str(exc), strict)
        if strict:
            raise _not_available(BACKEND_ENV if backend == "auto" else "backend") from exc
        return None


def backend() -> str:
    """The backend :func:`solve` and :func:`solve_batch` use with ``backend="auto"``: ``"numba"`` or ``"numpy"``.

    Asking imports numba when the environment allows it (not the compiled code,
    which is loaded or compiled on the first solve).

    Raises
    ------
    RmmsInputError
        RMMS_IK_BACKEND=numba, and the compiled backend is not available (the message says why).
    """
    choice, strict = requested_backend()
    if choice == "numpy":
        return "numpy"
    strict = strict and choice == "numba"
    module = _compiled_module(strict)
    if module is None and strict:
        raise _not_available(BACKEND_ENV)
    return "numba" if module is not None else "numpy"


def result_to_json(result: IKResult) -> dict:
    """The ``--json`` object of one result: the output contract's keys (+ ``tau``, ``load`` and ``within_effort``
    with a payload check, + ``message``), SI units (``null`` load for a joint without an effort limit).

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
    if result.tau is not None and result.load is not None:
        obj["tau"] = [float(v) + 0.0 for v in np.asarray(result.tau, dtype=float)]
        obj["load"] = [float(v) + 0.0 if math.isfinite(v) else None for v in np.asarray(result.load, dtype=float).tolist()]
        obj["within_effort"] = result.within_effort
    if result.collision_free is not None:
        obj["collision_free"] = bool(result.collision_free)
    if result.message:
        obj["message"] = result.message
    values = [*q, float(result.position_error), float(result.orientation_error), float(result.manipulability)]
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"non-finite value in an IK result: {obj}")
    return obj


# --------------------------------------------------------------------------- closed form (issue 14)

from rmms_cli.ik.analytic import family, solve_all  # noqa: E402  (every solution of arms with a closed form)
