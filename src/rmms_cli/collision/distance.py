"""Signed distances of every pair of primitive kinds, over batches of poses.

:func:`signed_distance` takes two primitives, each with the pose of its body frame in the world (one
(4, 4) or a batch (..., 4, 4)); the kernels of :data:`KERNELS` take the primitives already in the world
(:func:`world_arrays`), stacked over any leading dimensions, which :mod:`rmms_cli.collision.checks` uses
to evaluate every pair of an arm of one kind pair at once.

What is computed (metres; positive: apart, negative: overlapping, so "overlap" is exactly "< 0")
    Spheres, capsules and boxes, each pair: the exact signed distance, the Euclidean distance when apart,
    minus the penetration depth when they overlap. A sphere and a capsule are a point and a segment grown
    by a radius, and growing a solid by r lowers its signed distance to anything by exactly r; point,
    segment and box pairs are exact (:mod:`rmms_cli.collision.kernels`).

    Sphere–cylinder: exact in the same sense (the signed distance of the centre to the cylinder, minus the
    radius).

    Capsule–cylinder, box–cylinder, cylinder–cylinder: the exact distance when apart, found by a
    search over one parameter a cylinder (:func:`~rmms_cli.collision.kernels.bracket_min`, rounds of a
    grid that bracket the minimiser of a unimodal function, :data:`SEARCH` and :data:`NESTED_SEARCH`,
    or golden-section steps on large batches: the bracket ends 1e-9 to 1e-10 of the parameter's range
    wide; within 1e-9 m of coal on random pairs, ``tests/collision/test_coal.py`` asserts 1e-8 m). For a capsule: the smallest signed distance from a point of its axis
    segment to the cylinder (a convex function along the segment), minus its radius. For a box or a
    second cylinder: a cylinder is the union of its rectangular slices parallel to its axis, a slice at
    distance r sin θ from the axis being r cos θ wide; the search runs over θ, each slice against the
    box (or, nested, against the other cylinder's slices) exactly. When they overlap the value is
    negative, and its magnitude is the penetration found along that search (the deepest point of the
    capsule's axis, or the deepest slice): at most the true penetration depth, never positive.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from rmms_cli.collision.kernels import (
    bracket_min,
    dot,
    golden_min,
    hull_hull,
    norm,
    orthonormal_frame,
    point_cylinder,
    point_hull,
    point_segment,
    segment_frame,
    segment_segment,
)
from rmms_cli.collision.primitives import KINDS, Primitive
from rmms_cli.typing import FloatArray

#: The searches over a cylinder: rounds and grid points a round (the bracket shrinks 16x a round: 16^9 ≈ 7e10).
SEARCH = (9, 33)
#: The capsule-cylinder search on small batches: a point is cheap, so few rounds of a fine grid (128^5 ≈ 3e10).
CAPSULE_SEARCH = (5, 257)
#: From this many pairs in one call, the capsule-cylinder search is golden-section (:data:`GOLDEN_ITERATIONS` steps).
GOLDEN_FROM = 256
#: Golden-section steps (0.618^48 ≈ 1e-10 of the range).
GOLDEN_ITERATIONS = 48
#: Each of the two nested searches of a cylinder pair (4x a round: 4^15 ≈ 1e9; a cylinder pair costs ~1000x a capsule pair).
NESTED_SEARCH = (15, 9)

#: The world-frame arrays of primitives of one kind (see :func:`world_arrays`).
Arrays = tuple[FloatArray, ...]


def local_arrays(kind: str, prims: Sequence[Any]) -> Arrays:
    """Primitives of one ``kind``, stacked (P, ...), in their body frames.

    Returns
    -------
    tuple of arrays
        sphere: centre (P, 3), radius (P,); capsule and cylinder: a, b (P, 3), radius (P,);
        box: pose (P, 4, 4), half extents (P, 3).
    """
    if kind == "sphere":
        return np.array([p.center for p in prims]).reshape(-1, 3), np.array([p.radius for p in prims])
    if kind in ("capsule", "cylinder"):
        return (np.array([p.a for p in prims]).reshape(-1, 3), np.array([p.b for p in prims]).reshape(-1, 3),
                np.array([p.radius for p in prims]))
    return np.array([p.pose for p in prims]).reshape(-1, 4, 4), 0.5 * np.array([p.size for p in prims]).reshape(-1, 3)


def _apply(T: FloatArray, p: FloatArray) -> FloatArray:
    return (T[..., :3, :3] @ p[..., None])[..., 0] + T[..., :3, 3]


def world_arrays(kind: str, local: Arrays, T: FloatArray) -> Arrays:
    """Primitives of one kind (:func:`local_arrays`, (P, ...)) placed by body poses ``T`` (..., P, 4, 4).

    Returns
    -------
    tuple of arrays, leading dimensions (..., P)
        sphere: centre, radius; capsule and cylinder: a, b, radius; box: axes R (..., P, 3, 3) as columns,
        centre (..., P, 3), half extents (..., P, 3).
    """
    lead = T.shape[:-2]
    if kind == "sphere":
        c, r = local
        return _apply(T, c), np.broadcast_to(r, lead)
    if kind in ("capsule", "cylinder"):
        a, b, r = local
        return _apply(T, a), _apply(T, b), np.broadcast_to(r, lead)
    pose, h = local
    world = T @ pose
    return world[..., :3, :3], world[..., :3, 3], np.broadcast_to(h, lead + (3,))


def _slice(a: FloatArray, b: FloatArray, r: FloatArray, theta: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The rectangular slices of cylinders parallel to their axes at r sin θ from it, as hulls (R, c, h).

    ``a``, ``b`` (..., 3) and ``r`` (...) are the cylinders, ``theta`` (..., K) the slices of each: (..., K, ...).
    """
    frame = orthonormal_frame(b - a)[..., None, :, :]  # columns e1, e2, axis
    width = r[..., None] * np.cos(theta)
    c = (0.5 * (a + b))[..., None, :] + (r[..., None] * np.sin(theta))[..., None] * frame[..., 0]
    half = np.broadcast_to(0.5 * norm(b - a)[..., None], width.shape)
    h = np.stack([np.zeros(width.shape), width, half], axis=-1)
    return frame, c, h


def _sweep(f: Callable[[FloatArray], FloatArray], shape: tuple[int, ...], search: tuple[int, int] = SEARCH) -> FloatArray:
    half = np.full(shape, 0.5 * np.pi)
    return bracket_min(f, -half, half, *search)


def _expand(arrays: Sequence[FloatArray], ndims: Sequence[int]) -> list[FloatArray]:
    """Each array with a new axis before its last ``ndim`` axes (for the search's grid)."""
    return [np.expand_dims(x, x.ndim - n) for x, n in zip(arrays, ndims)]


def sphere_sphere(c1: FloatArray, r1: FloatArray, c2: FloatArray, r2: FloatArray) -> FloatArray:
    """Signed distance of spheres (exact), m."""
    return norm(c1 - c2) - r1 - r2


def sphere_capsule(c: FloatArray, r: FloatArray, a: FloatArray, b: FloatArray, rc: FloatArray) -> FloatArray:
    """Signed distance of a sphere and a capsule (exact), m."""
    return point_segment(c, a, b) - r - rc


def sphere_cylinder(c: FloatArray, r: FloatArray, a: FloatArray, b: FloatArray, rc: FloatArray) -> FloatArray:
    """Signed distance of a sphere and a cylinder (exact), m."""
    return point_cylinder(c, a, b, rc) - r


def sphere_box(c: FloatArray, r: FloatArray, R: FloatArray, cb: FloatArray, h: FloatArray) -> FloatArray:
    """Signed distance of a sphere and a box (exact), m."""
    return point_hull(c, R, cb, h) - r


def capsule_capsule(a1: FloatArray, b1: FloatArray, r1: FloatArray, a2: FloatArray, b2: FloatArray, r2: FloatArray) -> FloatArray:
    """Signed distance of capsules (exact: segment–segment distance minus both radii), m."""
    return segment_segment(a1, b1, a2, b2) - r1 - r2


def capsule_cylinder(a: FloatArray, b: FloatArray, r: FloatArray, ca: FloatArray, cb: FloatArray, rc: FloatArray) -> FloatArray:
    """Capsule and cylinder: the smallest signed distance from the capsule's axis to the cylinder, minus its radius, m."""
    shape = np.broadcast_shapes(a.shape[:-1], b.shape[:-1], r.shape, ca.shape[:-1], cb.shape[:-1], rc.shape)
    lo, hi = np.zeros(shape), np.ones(shape)
    if lo.size >= GOLDEN_FROM:  # one evaluation a step beats a grid a round on large batches
        return golden_min(lambda t: point_cylinder(a + t[..., None] * (b - a), ca, cb, rc), lo, hi, GOLDEN_ITERATIONS) - r
    a, b, ca, cb, rc = _expand((a, b, ca, cb, rc), (1, 1, 1, 1, 0))
    return bracket_min(lambda t: point_cylinder(a + t[..., None] * (b - a), ca, cb, rc), lo, hi, *CAPSULE_SEARCH) - r


def capsule_box(a: FloatArray, b: FloatArray, r: FloatArray, R: FloatArray, c: FloatArray, h: FloatArray) -> FloatArray:
    """Signed distance of a capsule and a box (exact: segment–box minus the radius), m."""
    Rs, cs, hs = segment_frame(a, b)
    return hull_hull(Rs, cs, hs, R, c, h, "segment") - r


def cylinder_cylinder(a1: FloatArray, b1: FloatArray, r1: FloatArray, a2: FloatArray, b2: FloatArray, r2: FloatArray) -> FloatArray:
    """Cylinders: the smallest signed distance between a slice of each (nested searches), m.

    Two slices in parallel planes (parallel cylinders) overlap by 0 at most, so an overlap found only so would
    read as touching: the signed distance of the capsules inside the cylinders (:func:`_inner_capsule`) is
    taken when it is smaller, so overlapping parallel or coincident cylinders count as colliding. Both values
    are at least the true signed distance (a search over subsets; solids inside the cylinders), so their
    minimum is too.
    """
    shape = np.broadcast_shapes(a1.shape[:-1], r1.shape, a2.shape[:-1], r2.shape)
    inner = capsule_capsule(*_inner_capsule(a1, b1, r1), *_inner_capsule(a2, b2, r2))
    a2, b2, r2 = _expand((a2, b2, r2), (1, 1, 0))

    def outer(t1: FloatArray) -> FloatArray:  # t1 (..., K): the slices of the first
        R1, c1, h1 = _expand(_slice(a1, b1, r1, t1), (2, 1, 1))  # (..., K, 1, ...)
        return _sweep(lambda t2: hull_hull(R1, c1, h1, *_slice(a2, b2, r2, t2), "rect", "rect"), t1.shape, NESTED_SEARCH)

    d = _sweep(outer, shape, NESTED_SEARCH)
    return np.minimum(d, inner)


def _inner_capsule(a: FloatArray, b: FloatArray, r: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The largest capsule of the cylinder's axis inside it: its segment shortened by ρ at each end, radius
    ρ = min(r, L / 2) (a sphere at the middle when the cylinder is no longer than wide)."""
    axis = b - a
    length = norm(axis)
    rho = np.minimum(r, 0.5 * length)
    u = axis / length[..., None]
    return a + rho[..., None] * u, b - rho[..., None] * u, rho


def cylinder_box(a: FloatArray, b: FloatArray, r: FloatArray, R: FloatArray, c: FloatArray, h: FloatArray) -> FloatArray:
    """Cylinder and box: the smallest signed distance between a slice of the cylinder and the box, m."""
    shape = np.broadcast_shapes(a.shape[:-1], r.shape, R.shape[:-2], c.shape[:-1])
    R, c, h = _expand((R, c, h), (2, 1, 1))
    return _sweep(lambda t: hull_hull(R, c, h, *_slice(a, b, r, t), "box", "rect"), shape)


def box_box(R1: FloatArray, c1: FloatArray, h1: FloatArray, R2: FloatArray, c2: FloatArray, h2: FloatArray) -> FloatArray:
    """Signed distance of boxes (exact), m."""
    return hull_hull(R1, c1, h1, R2, c2, h2)


#: (kind, kind) in the order of :data:`~rmms_cli.collision.primitives.KINDS` -> the kernel over world arrays.
KERNELS: dict[tuple[str, str], Callable[..., FloatArray]] = {
    ("sphere", "sphere"): sphere_sphere,
    ("sphere", "capsule"): sphere_capsule,
    ("sphere", "cylinder"): sphere_cylinder,
    ("sphere", "box"): sphere_box,
    ("capsule", "capsule"): capsule_capsule,
    ("capsule", "cylinder"): capsule_cylinder,
    ("capsule", "box"): capsule_box,
    ("cylinder", "cylinder"): cylinder_cylinder,
    ("cylinder", "box"): cylinder_box,
    ("box", "box"): box_box,
}


def ordered(kind_a: str, kind_b: str) -> bool:
    """Whether (kind_a, kind_b) is in the order of :data:`KERNELS` (else swap the two)."""
    return KINDS.index(kind_a) <= KINDS.index(kind_b)


def kernel_distance(kind_a: str, world_a: Arrays, kind_b: str, world_b: Arrays) -> FloatArray:
    """Signed distance of primitives already in the world (:func:`world_arrays`), broadcast over leading dimensions, m."""
    if not ordered(kind_a, kind_b):
        kind_a, world_a, kind_b, world_b = kind_b, world_b, kind_a, world_a
    return KERNELS[(kind_a, kind_b)](*world_a, *world_b)


def _pose(T: ArrayLike | None) -> FloatArray:
    return np.eye(4) if T is None else np.asarray(T, dtype=float)


def signed_distance(a: Primitive, b: Primitive, Ta: ArrayLike | None = None, Tb: ArrayLike | None = None) -> FloatArray:
    """The signed distance of two primitives, each placed by the pose of its body frame in the world.

    Parameters
    ----------
    a, b
        The primitives, each in its body frame.
    Ta, Tb
        world_T_body of each, (4, 4) or batches (..., 4, 4) that broadcast; ``None``: the identity.

    Returns
    -------
    () or (...)
        Metres: the distance when apart, negative when they overlap (see the module docstring for what a
        pair with a cylinder computes).
    """
    TA, TB = _pose(Ta), _pose(Tb)
    lead = np.broadcast_shapes(TA.shape[:-2], TB.shape[:-2])
    TA, TB = np.broadcast_to(TA, lead + (4, 4)), np.broadcast_to(TB, lead + (4, 4))
    wa = world_arrays(a.kind, local_arrays(a.kind, [a]), TA[..., None, :, :])
    wb = world_arrays(b.kind, local_arrays(b.kind, [b]), TB[..., None, :, :])
    return kernel_distance(a.kind, wa, b.kind, wb)[..., 0]


def floor_distance(kind: str, world: Arrays, height: float = 0.0) -> FloatArray:
    """Signed distance of primitives in the world to the floor, the half-space z < ``height`` (exact), m."""
    if kind == "sphere":
        c, r = world
        return c[..., 2] - r - height
    if kind == "capsule":
        a, b, r = world
        return np.minimum(a[..., 2], b[..., 2]) - r - height
    if kind == "cylinder":
        a, b, r = world
        u = (b - a) / norm(b - a)[..., None]
        return np.minimum(a[..., 2], b[..., 2]) - r * np.sqrt(np.maximum(0.0, 1.0 - u[..., 2] ** 2)) - height
    R, c, h = world
    return c[..., 2] - dot(np.abs(R[..., 2, :]), h) - height


__all__ = [
    "CAPSULE_SEARCH", "GOLDEN_FROM", "GOLDEN_ITERATIONS", "KERNELS", "NESTED_SEARCH", "SEARCH", "Arrays", "box_box", "capsule_box", "capsule_capsule", "capsule_cylinder", "cylinder_box",
    "cylinder_cylinder", "floor_distance", "kernel_distance", "local_arrays", "ordered", "signed_distance", "sphere_box",
    "sphere_capsule", "sphere_cylinder", "sphere_sphere", "world_arrays",
]  # fmt: skip
