"""The choice between the closed form and the numeric solver, and the analytic results as the library's result type.

Method choice
-------------
``method="analytic"`` needs an arm with a closed form (a 7-joint arm with one joint locked,
``fix``), the full pose as the task and none of the numeric solver's options; otherwise it
is an input error that says why. ``method="auto"`` (the default of the command line) takes
the closed form under the same conditions and the singularity-robust Newton iteration
(``sr``) otherwise; every solution (``want_all``) and ``fix`` need the closed form. A six-revolute
arm with no closed form has the general 6R solver (:mod:`rmms_cli.ik.analytic.general6r_family`)
for ``method="analytic"`` and ``want_all``; ``auto`` without ``want_all`` keeps ``sr`` for it.
:func:`choose_method` is that choice for an :class:`~rmms_cli.arm.model.Arm`,
:func:`closed_form_choice` for a DH table (the design search's candidates).

Batch runs
----------
:func:`batch_chunk` is the solver of one chunk of a batch run (``rmms ik --targets``), closed
form or numeric; the numeric one runs on numpy for a file of at most :data:`NUMBA_MIN_TARGETS`
targets (:func:`batch_backend`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from rmms_cli.arm.joints import limit_violations
from rmms_cli.arm.validity import (  # noqa: F401 - EffortCheck, OVER_EFFORT, over_effort_message: their names here since issue 22
    OVER_EFFORT,
    EffortCheck,
    SolutionChecks,
    as_checks,
    over_effort_message,
    with_checks,
)
from rmms_cli.errors import RmmsInputError
from rmms_cli.typing import FloatArray

if TYPE_CHECKING:
    from collections.abc import Callable

    from rmms_cli.arm.model import Arm
    from rmms_cli.dh.table import DHTable
    from rmms_cli.ik.options import IKResult

#: Options of the Newton iteration only; with one of them ``auto`` means ``sr``.
NUMERIC_OPTIONS = ("--eps", "--max-iter", "--mu", "--lambda0", "--damping", "--restarts", "--seed", "--trace")
#: ``rmms ik --targets`` with fewer targets than this stays on the numpy solver: loading numba's
#: compiled kernel costs about 0.5 s, more than the numpy solver needs for them (benchmarks/cli_overhead.py).
NUMBA_MIN_TARGETS = 1000


def choose_method(arm: Arm, method: str, task: str, numeric_given: list[str], fix: tuple[int, float] | None,
                  want_all: bool, family_tol: float | None = None) -> tuple[str, Any]:
    """The method to run (``"analytic"``, ``"sr"`` or ``"pinv"``) and the analytic solver (or None).

    :func:`closed_form_choice` for the arm's DH table, its messages naming the arm.

    Raises
    ------
    RmmsInputError
        ``--method analytic`` (or ``--all`` / ``--fix``) where the closed form cannot be used, saying why.
    """
    return closed_form_choice(arm.dh, method, task, numeric_given, fix, want_all, arm.assembly.name, family_tol)


def closed_form_choice(dh: DHTable, method: str, task: str, numeric_given: list[str] | tuple[str, ...] = (),
                       fix: tuple[int, float] | None = None, want_all: bool = False, name: str | None = None,
                       family_tol: float | None = None) -> tuple[str, Any]:
    """The method choice (see the module docstring) for a DH table.

    Parameters
    ----------
    dh
        The arm (SI).
    method
        ``"auto"``, ``"analytic"``, ``"sr"`` or ``"pinv"``.
    task
        The task's name (``"full"`` for the whole pose).
    numeric_given
        The options of the numeric methods that were given (``--eps``, ...): with one, ``auto`` is ``sr``.
    fix
        ``(joint, value)``: lock a joint of a 7-joint arm (0-based joint, rad or m).
    want_all
        Every solution is asked for (``--all``).
    name
        The arm's name in messages (default: the table's).
    family_tol
        How near a family the arm may be (:class:`~rmms_cli.ik.analytic.AnalyticSolver`).

    Returns
    -------
    tuple
        ``(method, solver)``: ``"analytic"`` and its :class:`~rmms_cli.ik.analytic.AnalyticSolver`,
        or ``"sr"`` / ``"pinv"`` and None.

    Raises
    ------
    RmmsInputError
        ``method="analytic"`` (or ``want_all`` / ``fix``) where the closed form cannot be used, saying why.
    """
    from rmms_cli.ik.analytic import AnalyticSolver

    if method in ("sr", "pinv"):
        for opt, given in (("--all", want_all), ("--fix", fix is not None)):
            if given:
                raise RmmsInputError(f"goes with the closed form (--method auto or analytic), not --method {method}", source=opt)
        return method, None
    solver = AnalyticSolver(dh, fix, family_tol, general=want_all or method == "analytic")
    why = None
    if task != "full":
        why = f"the closed form solves full 6-D poses; --task {task} needs --method sr or pinv"
    elif numeric_given:
        why = f"{numeric_given[0]} is an option of the numeric methods (--method sr or pinv)"
    elif solver.classification.decomposition is None:
        locked = f" with joint {fix[0] + 1} locked" if fix is not None else ""
        why = f"analytic IK is not available for {dh.name if name is None else name}{locked}: {solver.classification.reason}"
    if why is None:
        return "analytic", solver
    if method == "analytic":
        raise RmmsInputError(why, source="--method analytic")
    for opt, given in (("--all", want_all), ("--fix", fix is not None)):
        if given:
            raise RmmsInputError(f"needs the closed form, but {why}", source=opt)
    return "sr", None


def arm_ik(arm: Arm, world_T_target: Any, q0: Any, method: str, fix: tuple[int, float] | None, check: SolutionChecks | None,
           options: dict) -> Any:
    """:meth:`rmms_cli.arm.Arm.ik` once its method is known to exist and its checks are built: one IKResult or B."""
    from rmms_cli.ik import IKOptions, solve, solve_batch
    from rmms_cli.ik.options import check_targets

    T = np.asarray(world_T_target, dtype=float)
    one = T.shape == (4, 4)
    task = options.get("task", "full")
    numeric = [f"--{k.replace('_', '-')}" for k in options if k != "task"]
    chosen, _ = choose_method(arm, method, task if isinstance(task, str) else "custom", numeric, fix, False)
    start = None if q0 is None else np.asarray(q0, dtype=float)
    if chosen == "analytic":
        solver = arm.analytic_solver(fix)
        targets = check_targets(T)

        def answers(sol: Any, q_ref: Any) -> list:
            if check is not None:
                return analytic_with_checks(arm, solver, sol, q_ref, check)
            return [analytic_result(arm, solver, sol, b, q_ref) for b in range(len(sol.offsets) - 1)]

        if start is not None and start.ndim == 2:
            results = [answers(solver.solve(targets[b:b + 1], start[b]), start[b])[0] for b in range(len(targets))]
        else:
            results = answers(solver.solve(targets, start), start)
        return results[0] if one else results
    opts = IKOptions(method=chosen, **options)
    results = [solve(arm.dh, T, start, opts)] if one else solve_batch(arm.dh, T, start, opts)
    if check is not None:
        results = with_checks(arm, check_targets(T), start, opts, results, check)
    return results[0] if one else results


def batch_backend(rows: int | None) -> str:
    """The IK backend of a batch run: ``"numpy"`` for at most :data:`NUMBA_MIN_TARGETS` targets, else ``"auto"``.

    ``rows`` is the number of targets when the batch job could count them (a regular file with
    few rows), else None (a long file, or a pipe: taken to be long). ``RMMS_IK_BACKEND=numba``
    (or the deprecated ``RMMS_NO_NUMBA=0``) asks for the compiled backend whatever the size;
    ``RMMS_IK_BACKEND=numpy`` keeps every batch on numpy.
    """
    from rmms_cli.ik import requested_backend

    choice, strict = requested_backend()
    if choice == "numba":
        return "numba" if strict else "auto"
    if choice == "numpy":
        return "numpy"
    return "numpy" if rows is not None and rows <= NUMBA_MIN_TARGETS else "auto"


def analytic_result(arm: Arm, solver: Any, sol: Any, b: int, q0: FloatArray | None) -> IKResult:
    """The IKResult of target b of a Solutions: the solution in the limits closest to q0, else the best attempt."""
    from rmms_cli.ik import IKResult

    k0, k1 = sol.offsets[b], sol.offsets[b + 1]
    if k1 > k0:
        q, pos, rot, message = sol.q[k0], float(sol.position_error[k0]), float(sol.orientation_error[k0]), ""
    else:
        o0, o1 = sol.outside_offsets[b], sol.outside_offsets[b + 1]
        if o1 > o0:
            q, pos, rot = sol.outside_q[o0], float(sol.outside_position_error[o0]), float(sol.outside_orientation_error[o0])
            why = limit_violations(arm, q)
            message = (
                f"the target is reached only outside the joint limits ({o1 - o0} exact solution{'s' if o1 - o0 != 1 else ''}, "
                f"none inside; the nearest to q0: {why[0] if why else 'at a limit'})"
            )
        else:
            q, pos, rot = sol.best_q[b], float(sol.best_position_error[b]), float(sol.best_orientation_error[b])
            # an error below 1e-12 is rounding, not a miss: not printed as a number that differs between machines
            misses = [f"{v:.3g} {unit}" for v, unit in ((pos, "m"), (rot, "rad")) if v > 1e-12]
            message = (
                "the target is out of reach: no exact solution (the closest candidate of the closed form misses it by "
                + " and ".join(misses or ["less than 1e-12"]) + ")"
            )
    from rmms_cli.kinematics.jacobian import manipulability

    return IKResult(
        converged=k1 > k0,
        q=np.asarray(q, dtype=float),
        iterations=0,
        restarts_used=0,
        position_error=pos,
        orientation_error=rot,
        manipulability=float(manipulability(arm.dh, q)),
        method="analytic",
        message=message,
    )


def all_solutions(sol: Any, b: int, q0: FloatArray | None, scale: FloatArray, check: Any = None) -> list[dict]:
    """Every exact solution of target b, inside the limits and outside, sorted by distance from q0 (SI).

    Each has ``branch`` (the closed form's branch), ``copies`` (how many 2π copies of its branch fit
    the limits; 0 outside), ``polished`` (Newton steps on the real arm) and ``in_limits``; with a
    payload check also ``tau``, ``load`` (``None`` for a joint without a limit) and ``within_effort``, with a
    collision check ``collision_free`` (``check``: as for :func:`analytic_with_checks`), and then ``valid``
    (passes every check; removed by :func:`all_json`).
    """
    rows = []
    for qs, br, ps, rs, pol, off, inside in (
        (sol.q, sol.branch, sol.position_error, sol.orientation_error, sol.polished, sol.offsets, True),
        (sol.outside_q, sol.outside_branch, sol.outside_position_error, sol.outside_orientation_error, sol.outside_polished,
         sol.outside_offsets, False),
    ):
        k0, k1 = int(off[b]), int(off[b + 1])
        for k, copies in zip(range(k0, k1), sol.copies(slice(k0, k1)) if inside else [0] * (k1 - k0)):
            rows.append({"q": qs[k], "branch": int(br[k]), "copies": copies, "position_error": float(ps[k]),
                         "orientation_error": float(rs[k]), "in_limits": inside, "polished": int(pol[k])})
    ref = np.zeros(len(scale)) if q0 is None else np.asarray(q0, dtype=float)
    rows.sort(key=lambda r: float(np.sum(((r["q"] - ref) / scale) ** 2)))
    checks = as_checks(check)
    if checks is not None and rows:
        verdict = checks.verdict(np.array([r["q"] for r in rows], dtype=float))
        for i, r in enumerate(rows):
            r.update(verdict.row_keys(i), valid=bool(verdict.ok[i]))
    for r in rows:
        r["q"] = [float(v) + 0.0 for v in r["q"]]
    return rows


def all_json(sol: Any, b: int, q0: FloatArray | None, scale: FloatArray, check: Any = None) -> dict:
    """The ``--all --json`` object of target b (``dropped``: polished candidates that did not converge, never listed);
    with validity checks converged means a solution inside the limits that passes every check."""
    solutions = all_solutions(sol, b, q0, scale, check)
    converged = bool(sol.offsets[b + 1] > sol.offsets[b])
    if check is not None:
        converged = any(r["in_limits"] and r["valid"] for r in solutions)
        for r in solutions:
            del r["valid"]
    return {"converged": converged, "solutions": solutions, "method": "analytic", "family": sol.family,
            "all_turns": bool(sol.all_turns), "dropped": int(sol.dropped[b])}


def branch_keys(sol: Any, k: int) -> dict:
    """The keys of row k of a Solutions in a one-result line: ``branch``, ``copies`` (2π copies inside the limits), ``polished``."""
    return {"branch": int(sol.branch[k]), "copies": sol.copies(slice(k, k + 1))[0], "polished": int(sol.polished[k])}

def nearest_solutions(dh: DHTable, sol: Any) -> tuple[FloatArray, np.ndarray, FloatArray]:
    """The answer of each target of a batch of closed-form solutions: the solution inside the limits closest to q0.

    Parameters
    ----------
    dh
        The arm (SI).
    sol
        The :class:`~rmms_cli.ik.analytic.Solutions` of B targets.

    Returns
    -------
    q, found, omega
        (B, N) the solution (rad / m; NaN where the target has none inside the limits), (B,) whether
        it has one, (B,) the manipulability ω of the scaled arm there (full pose; 0 where none).
    """
    from rmms_cli.kinematics.jacobian import manipulability

    B = len(sol.offsets) - 1
    found = sol.counts > 0
    q = np.full((B, dh.n_joints), np.nan)
    q[found] = sol.q[sol.offsets[:-1][found]]
    omega = np.zeros(B)
    need = np.flatnonzero(found)
    if need.size:
        omega[need] = manipulability(dh, q[need]) if need.size > 1 else manipulability(dh, q[need[0]])
    return q, found, omega


def batch_chunk(arm: Arm, solver: Any, q0: FloatArray | None, want_all: bool, options: Any = None, rows: int | None = None,
                check: Any = None, all_turns: bool = False) -> Callable[[FloatArray], list]:
    """``solve_chunk`` of a batch run (:func:`rmms_cli.batch.jobs.run_ik_targets`): (B, 4, 4) SI targets -> B results.

    Parameters
    ----------
    arm
        The arm.
    solver
        The analytic solver of :func:`choose_method`, or None: the numeric method of ``options``.
    q0
        (N,) start / reference (rad / m), or None (home).
    want_all
        Every closed-form solution of each target (dicts with the keys of ``rmms ik --all``).
    options
        The :class:`~rmms_cli.ik.IKOptions` of the numeric method (solver None).
    rows
        The number of targets when known to be few (:func:`batch_backend`).
    check
        Validity checks (:class:`~rmms_cli.arm.validity.SolutionChecks`, or one :class:`EffortCheck` or
        :class:`~rmms_cli.arm.collision.CollisionCheck`): results that fail one do not count
        (:func:`with_checks`, :func:`analytic_with_checks`), and each has the checks' answers.
    all_turns
        With ``want_all``: every 2π copy inside the limits, not each branch once.

    Returns
    -------
    callable
        The chunk's targets must have passed the batch job's rigidity screen: they are not
        screened again. Closed form: dicts with the keys of ``rmms ik --json``; numeric: IKResult objects.
    """
    if solver is None:
        from rmms_cli.ik import solve_batch

        backend = batch_backend(rows)

        def numeric(world_T_targets: FloatArray) -> list:
            results = solve_batch(arm.dh, world_T_targets, q0, options, backend=backend, screened=True)
            return results if check is None else with_checks(arm, world_T_targets, q0, options, results, check, backend)

        return numeric
    from rmms_cli.ik import result_to_json

    scale = solver.col_scale

    def chunk(world_T_targets: FloatArray) -> list[dict]:
        sol = solver.solve(world_T_targets, q0, screened=True, all_turns=all_turns)
        B = world_T_targets.shape[0]
        if want_all:
            return [all_json(sol, b, q0, scale, check) for b in range(B)]
        if check is not None:
            return analytic_with_checks(arm, solver, sol, q0, check)
        q, found, omega = nearest_solutions(arm.dh, sol)
        out = []
        for b in range(B):
            if found[b]:
                k = sol.offsets[b]
                out.append(
                    {
                        "converged": True,
                        "q": [float(v) + 0.0 for v in q[b]],
                        "iterations": 0,
                        "restarts_used": 0,
                        "position_error": float(sol.position_error[k]),
                        "orientation_error": float(sol.orientation_error[k]),
                        "manipulability": float(omega[b]),
                        "method": "analytic",
                        **branch_keys(sol, k),
                    }
                )
            else:
                obj = result_to_json(analytic_result(arm, solver, sol, b, q0))
                obj.pop("message", None)
                out.append({**obj, "branch": -1, "copies": 0, "polished": 0})
        return out

    return chunk


# ---------------------------------------------------------------------------------------------- validity checks (effort, collision)

#: The numeric solver with the validity checks (:func:`rmms_cli.arm.validity.with_checks`; its name of issue 22).
with_effort = with_checks


def analytic_with_checks(arm: Arm, solver: Any, sol: Any, q0: FloatArray | None, check: Any) -> list:
    """The closed-form results of every target of a Solutions with the validity checks (:mod:`rmms_cli.arm.validity`).

    Each target's answer is the solution inside the limits nearest to q0 among those that pass every
    check (the other branches are tried in order of distance); when every branch inside the limits
    fails, the least bad one (:meth:`~rmms_cli.arm.validity.Verdict.rank`: collision-free first, then
    the least loaded), not converged, with a message that says why. Every result gets the checks'
    answers (``tau`` and ``load``, ``collision_free``; see :func:`rmms_cli.arm.validity.with_checks`).
    ``check``: a :class:`~rmms_cli.arm.validity.SolutionChecks`, an :class:`EffortCheck` or a
    :class:`~rmms_cli.arm.collision.CollisionCheck`.
    """
    from rmms_cli.ik import IKResult
    from rmms_cli.kinematics.jacobian import manipulability

    checks = as_checks(check)
    assert checks is not None
    B = len(sol.offsets) - 1
    verdict = checks.verdict(np.asarray(sol.q, dtype=float)) if len(sol.q) else None
    out = []
    for b in range(B):
        k0, k1 = int(sol.offsets[b]), int(sol.offsets[b + 1])
        if k1 == k0 or verdict is None:
            r = analytic_result(arm, solver, sol, b, q0)
            out.append(checks.verdict(r.q[None]).annotate(r, 0))
            continue
        good = [k for k in range(k0, k1) if verdict.ok[k]]
        k = good[0] if good else min(range(k0, k1), key=verdict.rank)
        q = np.asarray(sol.q[k], dtype=float)
        r = verdict.annotate(IKResult(
            converged=bool(good), q=q, iterations=0, restarts_used=0, position_error=float(sol.position_error[k]),
            orientation_error=float(sol.orientation_error[k]), manipulability=float(manipulability(arm.dh, q)), method="analytic",
        ), k)
        if not good:
            r.message = checks.failure(arm, r, k1 - k0, "solution", " inside the joint limits", verdict.overlap(k))
        out.append(r)
    return out


#: The closed form with the validity checks (:func:`analytic_with_checks`; its name of issue 22).
analytic_with_effort = analytic_with_checks
