"""Arms near a family: the nearest arm of the family, on which the closed form runs.

A calibrated arm's axes are parallel or meet only to within its calibration (1e-4 rad is
common), so the exact tests of :mod:`rmms_cli.ik.analytic.classify` find no family. Within a
tolerance (:data:`FAMILY_TOL` by default: rad for directions, and of the arm's size for
distances, i.e. metres of the scaled arm) the classifier takes the family it finds and
:func:`snap` moves the lines just enough to make the relations exact:

* a set of parallel lines takes the direction of its first line (each keeping its sense, turned
  about its point nearest to the first line's point);
* a set of lines that meet goes through their least-squares common point (each keeping its
  direction).

The closed form then solves that exact arm, and the solver polishes each candidate with
Newton steps on the real arm (:meth:`rmms_cli.ik.analytic.AnalyticSolver.solve`); a candidate
that does not converge there is dropped and counted, never returned.
"""

from __future__ import annotations

import numpy as np

from rmms_cli.ik.analytic.decompose import Decomposition
from rmms_cli.ik.analytic.model import ScrewChain

#: Default tolerance of a family (rad for directions; fraction of the arm's size for distances).
FAMILY_TOL = 1e-6
#: Largest accepted tolerance: candidates further off than the polish range are not polished.
MAX_FAMILY_TOL = 1e-3


def relations(d: Decomposition) -> tuple[list[tuple[int, ...]], list[tuple[int, ...]]]:
    """The lines (0-based, of ``d.chain``) that the family needs parallel, and those it needs to meet."""
    if d.kind == "spherical_wrist":
        meets: list[tuple[int, ...]] = [(3, 4, 5)]
        parallel: list[tuple[int, ...]] = []
        pair = d.position.rsplit("_", 1)[-1] if ":" in d.position else ""
        lines = (int(pair[0]) - 1, int(pair[1]) - 1) if pair else None
        if lines is not None:
            (parallel if "parallel" in d.position else meets).append(lines)
        return parallel, meets
    if d.kind == "three_parallel_inner":
        return [(1, 2, 3)], [(4, 5)]
    return [(0, 1, 2)], [(4, 5)]


def common_point(h: np.ndarray, o: np.ndarray) -> np.ndarray:
    """The point (3,) nearest to the lines ``(o_k, h_k)`` (rows) in the least-squares sense."""
    A = np.zeros((3, 3))
    b = np.zeros(3)
    for hk, ok in zip(h, o):
        P = np.eye(3) - np.outer(hk, hk)
        A += P
        b += P @ ok
    return np.asarray(np.linalg.lstsq(A, b, rcond=None)[0], dtype=float)


def snap(d: Decomposition) -> tuple[ScrewChain, float]:
    """The nearest chain on which the relations of ``d``'s family hold exactly, and how far it is.

    Returns
    -------
    chain, deviation
        The chain (the same joints, home pose and scale as ``d.chain``) and the largest change of
        a direction (rad) or of a line's position (divided by the chain's scale).
    """
    c = d.chain
    h, o = c.h.copy(), c.o.copy()
    parallel, meets = relations(d)
    for group in parallel:
        i = group[0]
        ref = h[i]
        for k in group[1:]:
            # turned about the point of line k nearest to line i's point (a DH table of nearly parallel axes
            # puts o_k far away along the common normal: turning about it would move the line near the arm)
            o[k] = o[k] + float((o[i] - o[k]) @ h[k]) * h[k]
            h[k] = ref if float(h[k] @ ref) >= 0.0 else -ref
    moved = 0.0
    for group in meets:
        idx = list(group)
        p = common_point(h[idx], o[idx])
        for k in idx:
            off = p - o[k]
            moved = max(moved, float(np.linalg.norm(off - (off @ h[k]) * h[k])) / c.scale)
            o[k] = p
    turned = float(np.max(np.linalg.norm(h - c.h, axis=1), initial=0.0))
    return ScrewChain(h, o, c.prismatic.copy(), c.home.copy(), c.scale, c.joints), max(turned, moved)
