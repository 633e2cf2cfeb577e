"""Analytic inverse kinematics: every solution, in closed form, for arms whose DH table allows it.

* :func:`family` / :func:`classify`: which closed form an arm has (:mod:`.classify`);
* :func:`solve_all`: every exact solution inside the joint limits of one target or a batch;
* :class:`AnalyticSolver`: classify once, then solve many batches (the design search uses it:
  ``AnalyticSolver(dh).reachable(targets)``); :class:`Solutions` holds a batch's answers.

The pieces: :mod:`.subproblems` (the geometric subproblems, for one target or a batch),
:mod:`.model` (the arm as joint lines), :mod:`.decompose` (each family as subproblems),
:mod:`.tolerant` (an arm near a family: the nearest exact arm), :mod:`.solver` (verification by
FK, Newton polish, ordering), :mod:`.turns` (branches and their 2π copies inside the limits).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from rmms_cli.dh.table import MAX_DERIVED, DHTable
from rmms_cli.ik.analytic.classify import Classification, classify, lockable_joints, summary_line
from rmms_cli.typing import FloatArray

if TYPE_CHECKING:
    from rmms_cli.ik.analytic.solver import EXACT_TOL, AnalyticSolver, Solutions

__all__ = [
    "AnalyticSolver", "Classification", "EXACT_TOL", "Solutions", "classify", "family", "lockable_joints", "solve_all",
    "summary_line",
]
_LAZY = ("AnalyticSolver", "Solutions", "EXACT_TOL")


def __getattr__(name: str) -> Any:
    # The solver is imported on first use: ``rmms dh`` needs only the classification.
    if name in _LAZY:
        from rmms_cli.ik.analytic import solver

        return getattr(solver, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def family(dh: DHTable, fix: tuple[int, float] | None = None, family_tol: float | None = None) -> str | None:
    """The name of the arm's closed-form family (e.g. ``"spherical_456+parallel_23"``), or None.

    Parameters
    ----------
    dh
        The arm (SI).
    fix
        ``(joint, value)``: for a 7-joint arm, the joint (0-based) locked at value (rad or m).
    family_tol
        How near a family the arm may be (:func:`classify`).
    """
    return classify(dh, fix, family_tol).name


def solve_all(
    dh: DHTable, world_T_targets: FloatArray, q0: FloatArray | None = None, *, fix: tuple[int, float] | None = None,
    all_turns: bool = False, family_tol: float | None = None,
) -> FloatArray | list[FloatArray]:
    """Every exact solution inside the joint limits.

    Parameters
    ----------
    dh
        The arm (SI); its family must not be None (:func:`family`).
    world_T_targets
        One (4, 4) target pose or a batch (B, 4, 4) (m).
    q0
        Each branch comes at its 2π copy inside the limits nearest to q0 (N,) (rad / m), and the
        solutions are sorted by their distance from it (prismatic joints scaled by
        ``dh.length_scale()``); home when None.
    fix
        ``(joint, value)`` for a 7-joint arm (see :func:`family`).
    all_turns
        Every 2π copy inside the limits instead of each branch once (at most
        :data:`~rmms_cli.ik.analytic.solver.MAX_ALL_TURNS`).
    family_tol
        How near a family the arm may be (:func:`classify`; None: the default
        :data:`~rmms_cli.ik.analytic.tolerant.FAMILY_TOL`).

    Returns
    -------
    (k, N) array for one target, or a list of B such arrays
        k ≥ 0 joint vectors (rad / m), each verified by forward kinematics to
        :data:`EXACT_TOL` of the arm's scale (position) and in rad (orientation): each branch
        once (two are one when they agree modulo 2π within 1e-9), or every copy with ``all_turns``.

    Raises
    ------
    RmmsInputError
        When the arm has no closed form (the message says why), or for an invalid target.
    """
    from rmms_cli.ik.options import check_targets

    T = np.asarray(world_T_targets, dtype=float)
    one = T.shape == (4, 4)
    from rmms_cli.ik.analytic.solver import AnalyticSolver

    T = check_targets(T)
    solver = _cached_solver(dh, fix, AnalyticSolver, family_tol)
    if one and not all_turns:
        return solver.solve_one_q(T[0], q0)
    answers = solver.solve(T, q0, all_turns=all_turns).per_target()
    return answers[0] if one else answers


#: Solvers of the arms solved last (classification costs far more than one target's solve).
_SOLVERS: dict = {}
_SOLVERS_KEPT = 16


def _cached_solver(dh: DHTable, fix: tuple[int, float] | None, cls: Any, family_tol: float | None = None) -> Any:
    """The :class:`AnalyticSolver` of ``(dh, fix)``, reused while the table's numbers are the same.

    Kept on the table (:attr:`~rmms_cli.dh.table.DHTable.derived`: the next call with the same table
    finds it at once) and among the solvers of the last tables (an equal table made again).
    """
    fix = fix if fix is None else (int(fix[0]), float(fix[1]))
    derived = dh.derived
    solver = derived.get((_cached_solver, fix, family_tol))
    if solver is not None:
        return solver
    key = (
        dh.convention, fix, family_tol,
        b"".join(np.ascontiguousarray(v, dtype=float).tobytes()
                 for v in (dh.prismatic, dh.theta, dh.d, dh.a, dh.alpha, dh.base, dh.tool, dh.limits)),
    )
    solver = _SOLVERS.get(key)
    if solver is None:
        if len(_SOLVERS) >= _SOLVERS_KEPT:
            _SOLVERS.pop(next(iter(_SOLVERS)))
        solver = _SOLVERS[key] = cls(dh, fix, family_tol)
    if len(derived) < MAX_DERIVED:
        derived[(_cached_solver, fix, family_tol)] = solver
    return solver
