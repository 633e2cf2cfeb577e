"""Exact signed distances of points, segments and boxes, over batches (world-frame arrays, metres).

The building blocks of :mod:`rmms_cli.collision.distance`. Shapes broadcast over any leading dimensions
``...``; a *hull* is a box given by its centre ``c`` (..., 3), its axes as the columns of ``R``
(..., 3, 3) and its half extents ``h`` (..., 3), each ≥ 0, so that a segment (one extent), a rectangle
(two) and a point (none) are hulls too.

Signed distance
    Positive: the Euclidean distance between the two solids. Negative: minus the penetration depth, the
    length of the shortest translation that separates them. Both are exact for two hulls: the distance
    of disjoint convex polytopes is reached at a vertex of one and the other solid, or at two edges
    (:func:`hull_hull`), and the penetration depth lies along a face normal of their Minkowski
    difference, one of the 15 axes of the separating-axis test (the three axes of each, the nine cross
    products).
"""

from __future__ import annotations

import itertools

import numpy as np

from rmms_cli.typing import FloatArray

#: Below this squared length (m²) a segment is a point and a cross product of two axes is no axis.
EPS = 1e-24

_SIGNS = np.array(list(itertools.product((-1.0, 1.0), repeat=3)))  # (8, 3): the corners of a box
#: The 12 edges of a box as pairs of corner indices (corners differing in one sign).
BOX_EDGES = np.array([(i, j) for i in range(8) for j in range(i + 1, 8) if np.sum(_SIGNS[i] != _SIGNS[j]) == 1])


def dot(u: FloatArray, v: FloatArray) -> FloatArray:
    """Inner product over the last axis (of length 3; broadcasting)."""
    return u[..., 0] * v[..., 0] + u[..., 1] * v[..., 1] + u[..., 2] * v[..., 2]


def norm(u: FloatArray) -> FloatArray:
    """Euclidean length over the last axis (of length 3)."""
    return np.sqrt(dot(u, u))


def point_segment(p: FloatArray, a: FloatArray, b: FloatArray) -> FloatArray:
    """Distance from points ``p`` to the segments ``a``-``b`` (..., 3) -> (...), m; a = b is a point."""
    d = b - a
    dd = dot(d, d)
    t = np.clip(dot(p - a, d) / np.where(dd > EPS, dd, 1.0), 0.0, 1.0)
    return norm(p - a - t[..., None] * d)


def segment_segment(p1: FloatArray, q1: FloatArray, p2: FloatArray, q2: FloatArray) -> FloatArray:
    """Distance between the segments ``p1``-``q1`` and ``p2``-``q2`` (..., 3) -> (...), m.

    The smallest of five candidates, each the distance of two actual points of the segments: the
    interior stationary pair when both of its parameters lie in [0, 1], and each end point to the other
    segment. One of them is the minimum (it is interior on both segments, or it has an end point), so the
    result is exact and no near-parallel case needs a rule of its own.
    """
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a, e, b = dot(d1, d1), dot(d2, d2), dot(d1, d2)
    c, f = dot(d1, r), dot(d2, r)
    denom = a * e - b * b
    ok = denom > 1e-12 * np.maximum(a * e, EPS)
    safe = np.where(ok, denom, 1.0)
    s = (b * f - c * e) / safe
    t = (a * f - b * c) / safe
    inside = ok & (s >= 0) & (s <= 1) & (t >= 0) & (t <= 1)
    gap = norm(r + s[..., None] * d1 - t[..., None] * d2)
    best = np.where(inside, gap, np.inf)
    for candidate in (point_segment(p1, p2, q2), point_segment(q1, p2, q2), point_segment(p2, p1, q1), point_segment(q2, p1, q1)):
        best = np.minimum(best, candidate)
    return best


def point_hull(p: FloatArray, R: FloatArray, c: FloatArray, h: FloatArray) -> FloatArray:
    """Signed distance from points ``p`` (..., 3) to hulls (``R`` (..., 3, 3), ``c``, ``h`` (..., 3)) -> (...), m."""
    local = np.abs((np.swapaxes(R, -1, -2) @ (p - c)[..., None])[..., 0]) - h
    outside = norm(np.maximum(local, 0.0))
    return outside + np.minimum(np.max(local, axis=-1), 0.0)


def point_cylinder(p: FloatArray, a: FloatArray, b: FloatArray, r: FloatArray) -> FloatArray:
    """Signed distance from points ``p`` to solid cylinders (end centres ``a``, ``b`` (..., 3), radius ``r``) -> (...), m.

    Exact: in the cylinder's radial and axial coordinates the solid is the rectangle ρ ≤ r, |z| ≤ L/2, and
    the point's distance to it (or, inside, to its nearest side) is the distance to the cylinder.
    """
    axis = b - a
    length = norm(axis)
    u = axis / length[..., None]
    w = p - 0.5 * (a + b)
    z = dot(w, u)
    rho = norm(w - z[..., None] * u)
    dr, dz = rho - r, np.abs(z) - 0.5 * length
    outside = np.hypot(np.maximum(dr, 0.0), np.maximum(dz, 0.0))
    return outside + np.minimum(np.maximum(dr, dz), 0.0)


def hull_corners(R: FloatArray, c: FloatArray, h: FloatArray) -> FloatArray:
    """The 8 corners of hulls (..., 8, 3) (repeated for a degenerate hull), m."""
    return c[..., None, :] + (h[..., None, :] * _SIGNS) @ np.swapaxes(R, -1, -2)


def _support_radius(n: FloatArray, R: FloatArray, h: FloatArray) -> FloatArray:
    """Half the width of hulls along unit axes ``n`` (..., K, 3) -> (..., K)."""
    return np.sum(np.abs(n @ R) * h[..., None, :], axis=-1)


def sat_overlap(RA: FloatArray, cA: FloatArray, hA: FloatArray, RB: FloatArray, cB: FloatArray, hB: FloatArray) -> FloatArray:
    """The smallest overlap of two hulls' projections on the 15 axes of the separating-axis test (...), m.

    Negative: the hulls are disjoint (an axis separates them). Otherwise the penetration depth.
    """
    axA, axB = np.swapaxes(RA, -1, -2), np.swapaxes(RB, -1, -2)  # rows are the axes
    cross = np.cross(axA[..., :, None, :], axB[..., None, :, :]).reshape(axA.shape[:-2] + (9, 3))
    length = norm(cross)
    valid = np.concatenate([np.ones(axA.shape[:-2] + (6,), bool), length > 1e-9], axis=-1)
    n = np.concatenate([axA, axB, cross / np.where(length > 1e-9, length, 1.0)[..., None]], axis=-2)
    centre = np.abs(dot(n, (cB - cA)[..., None, :]))
    overlap = _support_radius(n, RA, hA) + _support_radius(n, RB, hB) - centre
    return np.min(np.where(valid, overlap, np.inf), axis=-1)


#: Which corners (indices into the 8 of :func:`hull_corners`) and edges (pairs of those) a hull has: a box; a
#: rectangle, flat along its first axis; a segment along its first axis.
SHAPES = {
    "box": (np.arange(8), BOX_EDGES),
    "rect": (np.array([0, 1, 2, 3]), np.array([(0, 1), (0, 2), (1, 3), (2, 3)])),
    "segment": (np.array([0, 4]), np.array([(0, 1)])),
}


def hull_hull(RA: FloatArray, cA: FloatArray, hA: FloatArray, RB: FloatArray, cB: FloatArray, hB: FloatArray,
              shape_a: str = "box", shape_b: str = "box") -> FloatArray:
    """Signed distance between two hulls (...), m, exact (see the module docstring).

    ``shape_a``, ``shape_b``: a key of :data:`SHAPES`, the hull's real corners and edges (a rectangle has
    zero extent along its first axis, a segment along its second and third): the same result as
    ``"box"``, with fewer edge pairs.
    """
    lead = np.broadcast_shapes(RA.shape[:-2], cA.shape[:-1], hA.shape[:-1], RB.shape[:-2], cB.shape[:-1], hB.shape[:-1])
    RA, RB = np.broadcast_to(RA, lead + (3, 3)), np.broadcast_to(RB, lead + (3, 3))
    cA, hA, cB, hB = (np.broadcast_to(x, lead + (3,)) for x in (cA, hA, cB, hB))
    overlap = sat_overlap(RA, cA, hA, RB, cB, hB)
    (ia, EA), (ib, EB) = SHAPES[shape_a], SHAPES[shape_b]
    VA, VB = hull_corners(RA, cA, hA)[..., ia, :], hull_corners(RB, cB, hB)[..., ib, :]
    vertex = np.minimum(
        np.min(point_hull(VA, RB[..., None, :, :], cB[..., None, :], hB[..., None, :]), axis=-1),
        np.min(point_hull(VB, RA[..., None, :, :], cA[..., None, :], hA[..., None, :]), axis=-1),
    )
    pA, qA = VA[..., EA[:, 0], None, :], VA[..., EA[:, 1], None, :]
    pB, qB = VB[..., None, EB[:, 0], :], VB[..., None, EB[:, 1], :]
    edge = np.min(segment_segment(pA, qA, pB, qB), axis=(-2, -1))
    return np.where(overlap < 0, np.minimum(vertex, edge), -np.maximum(overlap, 0.0))


def segment_frame(a: FloatArray, b: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Segments ``a``-``b`` as hulls: (R, c, h) with the first axis along the segment (any frame for a point)."""
    d = b - a
    length = norm(d)
    R = orthonormal_frame(np.where(length[..., None] > 0, d, np.array([0.0, 0.0, 1.0])))
    R = R[..., [2, 0, 1]]  # the given direction first
    h = np.zeros(a.shape)
    h[..., 0] = 0.5 * length
    return R, 0.5 * (a + b), h


def orthonormal_frame(d: FloatArray) -> FloatArray:
    """A right-handed frame (..., 3, 3) whose third column is the direction of ``d`` (..., 3), not zero."""
    z = d / norm(d)[..., None]
    helper = np.where(np.abs(z[..., :1]) < 0.9, np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
    x = np.cross(helper, z)
    x /= norm(x)[..., None]
    return np.stack([x, np.cross(z, x), z], axis=-1)


def golden_min(f, lo: FloatArray, hi: FloatArray, iterations: int) -> FloatArray:  # noqa: ANN001 - an array function
    """The smallest value of a unimodal ``f`` on [lo, hi] (...) seen by golden-section search (both ends too).

    ``f`` takes and returns arrays of the shape of ``lo``; the bracket shrinks by 0.618 an iteration.
    One evaluation an iteration: cheaper than :func:`bracket_min` on large batches, dearer in calls.
    """
    g = (np.sqrt(5.0) - 1.0) / 2.0
    x1, x2 = hi - g * (hi - lo), lo + g * (hi - lo)
    f1, f2 = f(x1), f(x2)
    best = np.minimum(np.minimum(f1, f2), np.minimum(f(lo), f(hi)))
    for _ in range(iterations):
        left = f1 < f2  # the minimiser is in [lo, x2]
        hi, lo = np.where(left, x2, hi), np.where(left, lo, x1)
        new = np.where(left, hi - g * (hi - lo), lo + g * (hi - lo))
        fn = f(new)
        x1, x2, f1, f2 = np.where(left, new, x2), np.where(left, x1, new), np.where(left, fn, f2), np.where(left, f1, fn)
        best = np.minimum(best, fn)
    return best


def bracket_min(f, lo: FloatArray, hi: FloatArray, rounds: int, points: int) -> FloatArray:  # noqa: ANN001 - an array function
    """The smallest value of a unimodal ``f`` on [lo, hi] (...), by repeated grids that bracket its minimiser.

    Each round evaluates ``f`` at ``points`` equally spaced parameters at once (``f`` takes and returns
    arrays of shape (..., points)) and keeps the two cells around the smallest value: for a unimodal
    function (here: quasiconvex in the parameter) the minimiser lies there, so the bracket shrinks by
    (points - 1) / 2 a round. Returns the smallest value seen (...).
    """
    grid = np.linspace(0.0, 1.0, points)
    best = np.full(np.shape(lo), np.inf)
    for _ in range(rounds):
        t = lo[..., None] + (hi - lo)[..., None] * grid
        v = f(t)
        k = np.argmin(v, axis=-1)[..., None]
        best = np.minimum(best, np.take_along_axis(v, k, axis=-1)[..., 0])
        lo = np.take_along_axis(t, np.maximum(k - 1, 0), axis=-1)[..., 0]
        hi = np.take_along_axis(t, np.minimum(k + 1, points - 1), axis=-1)[..., 0]
    return best
