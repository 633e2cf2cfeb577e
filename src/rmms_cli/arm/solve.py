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


def all_solutions(sol: Any, b: int, q0: FloatArray | None, scale: FloatArray, check: EffortCheck | None = None) -> list[dict]:
    """Every exact solution of target b, inside the limits and outside, sorted by distance from q0 (SI).

    Each has ``branch`` (the closed form's branch), ``copies`` (how many 2π copies of its branch fit
    the limits; 0 outside), ``polished`` (Newton steps on the real arm) and ``in_limits``; with a
    payload check also ``tau``, ``load`` (``None`` for a joint without a limit) and ``within_effort``.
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
    if check is not None and rows:
        tau, load, ok = check.torques(np.array([r["q"] for r in rows], dtype=float))
        for r, t, lo, fine in zip(rows, tau, load, ok):
            r["tau"] = [float(v) + 0.0 for v in t]
            r["load"] = [float(v) + 0.0 if np.isfinite(v) else None for v in lo]
            r["within_effort"] = bool(fine)
    for r in rows:
        r["q"] = [float(v) + 0.0 for v in r["q"]]
    return rows


def all_json(sol: Any, b: int, q0: FloatArray | None, scale: FloatArray, check: EffortCheck | None = None) -> dict:
    """The ``--all --json`` object of target b (``dropped``: polished candidates that did not converge, never listed);
    with a payload check converged means a solution inside the limits and within effort."""
    solutions = all_solutions(sol, b, q0, scale, check)
    converged = bool(sol.offsets[b + 1] > sol.offsets[b])
    if check is not None:
        converged = any(r["in_limits"] and r["within_effort"] for r in solutions)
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
                check: EffortCheck | None = None, all_turns: bool = False) -> Callable[[FloatArray], list]:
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
        A payload check (:class:`EffortCheck`): results over an effort limit do not count
        (:func:`with_effort`, :func:`analytic_with_effort`), and each has ``tau`` and ``load``.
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
            return results if check is None else with_effort(arm, world_T_targets, q0, options, results, check, backend)

        return numeric
    from rmms_cli.ik import result_to_json

    scale = solver.col_scale

    def chunk(world_T_targets: FloatArray) -> list[dict]:
        sol = solver.solve(world_T_targets, q0, screened=True, all_turns=all_turns)
        B = world_T_targets.shape[0]
        if want_all:
            return [all_json(sol, b, q0, scale, check) for b in range(B)]
        if check is not None:
            return analytic_with_effort(arm, solver, sol, q0, check)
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


# ---------------------------------------------------------------------------------------------- payloads and effort limits


class EffortCheck:
    """The torques of IK solutions against the joints' effort limits: the arm holding a payload (issue 22).

    A solution is *within effort* when every joint's |τ| is at most its effort limit (a joint without a
    limit always is), τ being the gravity torque of :meth:`rmms_cli.arm.Arm.torque` with the payload.

    Parameters
    ----------
    arm
        The arm; every module after the first joint needs a mass.
    payload
        As for :meth:`rmms_cli.arm.Arm.torque`: a mass in kg at the tool point, ``(mass, com)`` with the
        CoM (3,) m in the tool frame, or an :class:`~rmms_cli.dynamics.inertial.Inertial`.
    gravity
        (3,) m/s² in the world frame.

    Raises
    ------
    RmmsInputError
        A module without a mass (naming it), a payload or gravity that is not one.
    """

    def __init__(self, arm: Arm, payload: Any = 0.0, gravity: Any = (0.0, 0.0, -9.81)):
        arm.torque(np.zeros(arm.n), payload=payload, gravity=gravity)  # every input checked once, here
        self.arm = arm
        self.payload = payload
        self.gravity = np.asarray(gravity, dtype=float)

    def torques(self, Q: FloatArray) -> tuple[FloatArray, FloatArray, np.ndarray]:
        """τ (B, N) N·m or N, load (B, N) (NaN: no limit) and within effort (B,) at the configurations Q (B, N)."""
        tau = self.arm.torque(Q, payload=self.payload, gravity=self.gravity)
        return tau, self.arm.load(tau), np.atleast_1d(self.arm.within_effort(tau))


def _peak(load: FloatArray) -> FloatArray:
    """The largest load of each row (B, N) -> (B,), a joint without a limit counting as 0."""
    return np.max(np.where(np.isnan(load), 0.0, load), axis=-1, initial=0.0)


#: The start of the message of a target reached only over an effort limit (:func:`over_effort_message`).
OVER_EFFORT = "the target is reached only over an effort limit"


def over_effort_message(arm: Arm, load: FloatArray, reached: int, noun: str, where: str = "") -> str:
    """Why a reached target is not converged: ``reached`` of ``noun`` (an s added for several) ``where`` reach it, every one over a limit; ``load`` (N,)
    is the least loaded one's (|τ| / effort, NaN for no limit), e.g. ``... the least loaded needs 146 % of joint 2 (elbow))``."""
    over = [k for k in range(arm.n) if load[k] > 1.0]
    needs = ", ".join(f"{100.0 * load[k]:.1f} % of joint {k + 1} ({arm.joint_names[k]})" for k in over)
    return (f"{OVER_EFFORT} ({reached} {noun}{'s' if reached != 1 else ''}{where}, every one over; "
            f"the least loaded needs {needs})")


def with_effort(arm: Arm, world_T_targets: FloatArray, q0: Any, options: Any, results: list, check: EffortCheck,
                backend: str = "auto") -> list:
    """Numeric IK results with the payload check: a converged solution over an effort limit does not count.

    For each such target the solver goes on with its next restarts (the same seeded starts that
    :func:`rmms_cli.ik.solve` would have tried next, one attempt each, the pending targets of a batch
    together) until an attempt converges within effort or the restarts run out. Every result gets
    ``tau`` and ``load`` (at its q, the best attempt's when not converged).

    Parameters
    ----------
    arm
        The arm.
    world_T_targets
        (B, 4, 4) the targets (m), screened already (rigid).
    q0
        Unused (the first attempt was the solver's); kept for the symmetry with the solve functions.
    options
        The :class:`~rmms_cli.ik.IKOptions` of the solve (its ``restarts`` and ``seed``).
    results
        The B :class:`~rmms_cli.ik.IKResult` of ``solve``/``solve_batch`` with these options.
    check
        The payload and the effort limits.
    backend
        The IK backend of the further attempts.

    Returns
    -------
    list of IKResult
        Converged only within effort; a target reached by every converged attempt over a limit is
        not converged, with the least loaded of them and a message that says so.
    """
    import dataclasses

    from rmms_cli.ik import DEFAULT_SEED, solve_batch
    from rmms_cli.ik.steps import limits, restart_starts

    del q0
    out = list(results)
    if not out:
        return out
    tau, load, ok = check.torques(np.array([r.q for r in out], dtype=float))
    best: dict[int, Any] = {}
    reached: dict[int, int] = {}
    for b, r in enumerate(out):
        r.tau, r.load = tau[b], load[b]
        if r.converged and not ok[b]:
            best[b], reached[b] = r, 1
    attempt = {b: out[b].restarts_used + 1 for b in best}
    single = dataclasses.replace(options, restarts=0, trace=False)
    seed = DEFAULT_SEED if options.seed is None else int(options.seed)
    pending = [b for b in best if attempt[b] <= options.restarts]
    while pending:
        raw = restart_starts(arm.dh.limits, np.array([attempt[b] for b in pending]), seed)
        starts = limits(raw, arm.dh.limits, arm.dh.prismatic)  # as the solver brings its restarts inside the limits
        tries = solve_batch(arm.dh, world_T_targets[pending], starts, single, backend=backend, screened=True)
        hit = [k for k, t in enumerate(tries) if t.converged]
        done = set()
        if hit:
            t_tau, t_load, t_ok = check.torques(np.array([tries[k].q for k in hit], dtype=float))
            for i, k in enumerate(hit):
                b, t = pending[k], tries[k]
                t.tau, t.load, t.restarts_used = t_tau[i], t_load[i], attempt[b]
                if t_ok[i]:
                    out[b] = t
                    done.add(b)
                else:
                    reached[b] += 1
                    if _peak(t.load[None])[0] < _peak(best[b].load[None])[0]:
                        best[b] = t
        for b in pending:
            attempt[b] += 1
        pending = [b for b in pending if b not in done and attempt[b] <= options.restarts]
        for b in done:
            del best[b]
    for b, r in best.items():
        r.converged = False
        r.message = over_effort_message(arm, r.load, reached[b], "converged attempt")
        out[b] = r
    return out


def analytic_with_effort(arm: Arm, solver: Any, sol: Any, q0: FloatArray | None, check: EffortCheck) -> list:
    """The closed-form results of every target of a Solutions with the payload check.

    Each target's answer is the solution inside the limits nearest to q0 among those within effort
    (the other branches are tried in order of distance); when every branch inside the limits is
    over a limit, the least loaded one, not converged, with a message that says so. Every result
    gets ``tau`` and ``load`` (see :func:`with_effort`).
    """
    from rmms_cli.ik import IKResult
    from rmms_cli.kinematics.jacobian import manipulability

    B = len(sol.offsets) - 1
    if len(sol.q):
        tau, load, ok = check.torques(np.asarray(sol.q, dtype=float))
    out = []
    for b in range(B):
        k0, k1 = int(sol.offsets[b]), int(sol.offsets[b + 1])
        if k1 == k0:
            r = analytic_result(arm, solver, sol, b, q0)
            t, lo, _ = check.torques(r.q[None])
            r.tau, r.load = t[0], lo[0]
            out.append(r)
            continue
        good = [k for k in range(k0, k1) if ok[k]]
        k = good[0] if good else k0 + int(np.argmin(_peak(load[k0:k1])))
        q = np.asarray(sol.q[k], dtype=float)
        out.append(IKResult(
            converged=bool(good), q=q, iterations=0, restarts_used=0, position_error=float(sol.position_error[k]),
            orientation_error=float(sol.orientation_error[k]), manipulability=float(manipulability(arm.dh, q)), method="analytic",
            message="" if good else over_effort_message(arm, load[k], k1 - k0, "solution", " inside the joint limits"),
            tau=tau[k], load=load[k],
        ))
    return out
