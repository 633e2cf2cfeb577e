"""Cheap bounds: what can be proved about a candidate before (or while) its targets are solved.

Two bounds are used by the search:

* **Distance bound** (:func:`reachable_mask`), from the modular chain alone. Joint 1
  turns (or slides) the rest of the arm about (along) its axis. For a revolute
  joint 1, the origin o_2 of joint 2 stays at a fixed distance from the point c
  of the axis nearest to it, and everything after o_2 stays within
  ``R_2 = Σ_{j≥2} |t(C_j)| + Σ_{prismatic j≥2} max(|lo_j|, |hi_j|)`` of o_2
  (triangle inequality over the segments C_j of :class:`rmms_cli.modular.assembly.ModularChain`).
  So the tool point always lies within ``|o_2 − c| + R_2`` of c. For a prismatic
  joint 1 it lies within R_2 of the segment that o_2 slides along. A target
  farther than that cannot be reached, whatever q is. For a task that constrains
  only some position rows (``planar``: x and y) the same holds for the projection
  onto those rows; a task without position rows has no distance bound. A slack
  of twice the IK's position tolerance is added, so a target that the solver
  could meet within its tolerance is never excluded.
* **Lexicographic bound** (:class:`TopK` and :func:`rmms_cli.design.objectives.bound_key`):
  an arm's structural values are exact before any IK, and the IK values have
  upper bounds (reach ≤ (solved + not yet tried) / T; the smallest ω or margin
  can only go down as more targets are solved). When the best sort key the arm
  can still get is strictly worse than the K-th best found so far, the arm cannot
  enter the top K and is dropped: before any IK (*rejected*) or between batches
  of targets (*pruned*).
"""

from __future__ import annotations

import bisect
from collections.abc import Iterable, Sequence

import numpy as np

from rmms_cli.design.objectives import SortKey
from rmms_cli.modular.assembly import ModularChain
from rmms_cli.typing import BoolArray, FloatArray


def reach_sphere(chain: ModularChain) -> tuple[FloatArray, FloatArray, float]:
    """The region the tool point cannot leave: a segment [p0, p1] and a radius r (m).

    Every tool point of the arm, for every q inside the limits, lies within r of the
    segment (a point when joint 1 is revolute).
    """
    seg = chain.segments
    n = chain.n_joints
    strokes = np.where(chain.prismatic, np.max(np.abs(np.where(np.isfinite(chain.limits), chain.limits, 0.0)), axis=1), 0.0)
    o1 = seg[0, :3, 3]
    z1 = seg[0, :3, 2]
    # Joint 2's origin (or the tool point when there is one joint) at q = 0.
    o2 = (seg[0] @ seg[1])[:3, 3]
    rest = float(np.sum(np.linalg.norm(seg[2:, :3, 3], axis=-1)) + np.sum(strokes[1:])) if n >= 1 else 0.0
    if chain.prismatic[0]:
        lo, hi = (float(x) for x in chain.limits[0])
        return o2 + lo * z1, o2 + hi * z1, rest
    c = o1 + float(np.dot(o2 - o1, z1)) * z1
    return c, c, float(np.linalg.norm(o2 - c)) + rest


def reachable_mask(chain: ModularChain, targets: FloatArray, rows: Sequence[int], slack: float) -> BoolArray:
    """Which targets the distance bound does not exclude: (T,) bool.

    Parameters
    ----------
    chain
        The candidate's modular chain.
    targets
        (T, 4, 4) target poses (m).
    rows
        The task rows (0-5); only position rows 0-2 enter the bound.
    slack
        Extra distance (m) added to the radius (the IK's position tolerance).
    """
    pos = [r for r in rows if r < 3]
    T = targets.shape[0]
    if not pos:
        return np.ones(T, dtype=bool)
    p0, p1, r = reach_sphere(chain)
    P = targets[:, :3, 3][:, pos]
    a, b = p0[pos], p1[pos]
    ab = b - a
    denom = float(np.dot(ab, ab))
    if denom > 0:
        t = np.clip((P - a) @ ab / denom, 0.0, 1.0)
        nearest = a + t[:, None] * ab
    else:
        nearest = np.broadcast_to(a, P.shape)
    dist = np.linalg.norm(P - nearest, axis=1)
    return dist <= r * (1.0 + 1e-9) + slack


class TopK:
    """The K best sort keys seen so far (lower is better); :meth:`kth` is the bar an arm must beat."""

    def __init__(self, k: int, keys: Iterable[SortKey] = ()):
        self.k = int(k)
        self.keys: list[SortKey] = []
        for key in keys:
            self.add(key)

    def add(self, key: SortKey) -> None:
        if len(self.keys) >= self.k and key >= self.keys[-1]:
            return
        bisect.insort(self.keys, key)
        del self.keys[self.k :]

    def kth(self) -> SortKey | None:
        """The K-th best key, or None while fewer than K arms are known."""
        return self.keys[-1] if len(self.keys) >= self.k else None

    def snapshot(self) -> tuple[SortKey, ...]:
        return tuple(self.keys)

    def copy(self) -> TopK:
        return TopK(self.k, self.keys)
