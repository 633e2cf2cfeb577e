"""The general 6R solver (:func:`rmms_cli.ik.analytic.general6r.solve_general_6r`) as a decomposition of the
closed-form solver, for the six-revolute arms that have no closed form.

:class:`General6R` gives :class:`~rmms_cli.ik.analytic.AnalyticSolver` the candidates of a target in the
form of a family's decomposition (each joint's ``(cos q, sin q)``, one leaf per solution), so that the
solver's own steps follow unchanged: the FK verification, the 2π copies inside the joint limits, each
branch once, the order from ``q0``, the outputs. It is used when every solution is asked for
(``rmms ik --all``, ``--method analytic``, :meth:`rmms_cli.arm.Arm.ik_all`); ``--method auto`` without
``--all`` keeps the numeric solver on such arms, which finds one solution in a fraction of the time.

A branch is the solution's place among the target's solutions sorted by joint values (not the same
branch from one target to the next, unlike a family's leaves).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rmms_cli.dh.table import DHTable
from rmms_cli.ik.analytic.decompose import Leaf, Target
from rmms_cli.ik.analytic.general6r import MAX_SOLUTIONS, solve_general_6r
from rmms_cli.typing import FloatArray

NAME = "general_6r"
DESCRIPTION = "general 6R (no closed form): every solution, up to 16, by Raghavan-Roth / Manocha-Canny elimination"


class _Lines:
    """The lines the solver's outputs map to the arm's joints: joint k is line k, all revolute."""

    joints = tuple(range(6))
    prismatic = np.zeros(6, dtype=bool)


class General6R:
    """A decomposition-shaped wrapper of :func:`~rmms_cli.ik.analytic.general6r.solve_general_6r`.

    Parameters
    ----------
    dh
        A six-revolute arm (SI).
    """

    kind = NAME
    position = ""
    max_solutions = MAX_SOLUTIONS
    inverse_target = False
    length = 1.0  # no prismatic joint: the scale of prismatic values is never used

    def __init__(self, dh: DHTable):
        self.dh = dh
        self.chain = _Lines()
        self.name = NAME
        self.description = DESCRIPTION

    def joint_label(self, k: int) -> int:
        """The 1-based joint number of line k."""
        return k + 1

    def candidates(self, target: Target) -> list[Leaf]:
        """One leaf per solution of the target(s), in :class:`~rmms_cli.ik.analytic.decompose.Decomposition`'s form.

        For a batch, targets with fewer solutions than the most of any are padded with duplicate-flagged
        leaves; a target with none gets one leaf at q = 0 (not flagged, so that it has a best attempt),
        which the solver's FK check rejects.
        """
        one = isinstance(target.p[0], float)
        T = _matrices(target)
        solutions = [solve_general_6r(self.dh, T[b]) for b in range(T.shape[0])]
        K = max([1, *(len(s) for s in solutions)])
        B = len(solutions)
        Q = np.zeros((K, B, 6))
        pad = np.ones((K, B), dtype=bool)
        for b, s in enumerate(solutions):
            Q[: len(s), b] = s
            pad[: len(s), b] = False
            if not len(s):
                pad[0, b] = False
        cos, sin = np.cos(Q), np.sin(Q)
        leaves: list[Leaf] = []
        for k in range(K):
            if one:
                values: list[Any] = [(float(cos[k, 0, j]), float(sin[k, 0, j])) for j in range(6)]
                leaves.append((values, bool(pad[k, 0])))
            else:
                leaves.append(([(cos[k, :, j], sin[k, :, j]) for j in range(6)], pad[k]))
        return leaves


def _matrices(target: Target) -> FloatArray:
    """(B, 4, 4) poses of a :class:`~rmms_cli.ik.analytic.decompose.Target` (floats: B = 1)."""
    r = [np.atleast_1d(np.asarray(v, dtype=float)) for v in target.r]
    p = [np.atleast_1d(np.asarray(v, dtype=float)) for v in target.p]
    B = r[0].shape[0]
    T = np.zeros((B, 4, 4))
    for i in range(3):
        for j in range(3):
            T[:, i, j] = r[3 * i + j]
        T[:, i, 3] = p[i]
    T[:, 3, 3] = 1.0
    return T


def applies(dh: DHTable, reason: str, fix: tuple[int, float] | None) -> bool:
    """Whether an arm the closed forms do not cover (``reason``) is one for the general 6R solver:
    six revolute joints, none locked, and a tool that can move in all 6 directions."""
    return fix is None and dh.n_joints == 6 and not bool(np.any(dh.prismatic)) and not reason.startswith("the arm cannot move")
