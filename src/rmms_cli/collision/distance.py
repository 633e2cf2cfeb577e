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
    golden-section search of :data:`SEARCH_ITERATIONS` steps over one parameter a cylinder (to about
    1e-9 of the cylinder's size). For a capsule: the smallest signed distance from a point of its axis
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
    dot,
    golden_min,
    hull_hull,
    orthonormal_frame,
    point_cylinder,
    point_hull,
    point_segment,
    segment_frame,
    segment_segment,
)
from rmms_cli.collision.primitives import KINDS, Primitive
from rmms_cli.typing import FloatArray

#: Golden-section steps of a search over a cylinder (0.618^n of the parameter's range).
SEARCH_ITERATIONS = 40
#: Steps of each of the two nested searches of a cylinder pair (0.618^32 ≈ 2e-7 of the range).
NESTED_ITERATIONS = 32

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
    return np.einsum("...ij,...j->...i", T[..., :3, :3], p) + T[..., :3, 3]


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
    """The rectangular slice of cylinders parallel to their axes at r sin θ from it, as hulls (R, c, h)."""
    frame = orthonormal_frame(b - a)  # columns e1, e2, axis
    c = 0.5 * (a + b) + (r * np.sin(theta))[..., None] * frame[..., 0]
    width, half = r * np.cos(theta), 0.5 * np.linalg.norm(b - a, axis=-1)
    shape = np.broadcast_shapes(width.shape, half.shape)
    h = np.stack([np.zeros(shape), np.broadcast_to(width, shape), np.broadcast_to(half, shape)], axis=-1)
    return frame, c, h


def _sweep(r: FloatArray, f: Callable[[FloatArray], FloatArray], iterations: int = SEARCH_ITERATIONS) -> FloatArray:
    half = np.full(r.shape, 0.5 * np.pi)
    return golden_min(f, -half, half, iterations)


def sphere_sphere(c1: FloatArray, r1: FloatArray, c2: FloatArray, r2: FloatArray) -> FloatArray:
    """Signed distance of spheres (exact), m."""
    return np.linalg.norm(c1 - c2, axis=-1) - r1 - r2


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
    return golden_min(lambda t: point_cylinder(a + t[..., None] * (b - a), ca, cb, rc), np.zeros(r.shape), np.ones(r.shape),
                      SEARCH_ITERATIONS) - r


def capsule_box(a: FloatArray, b: FloatArray, r: FloatArray, R: FloatArray, c: FloatArray, h: FloatArray) -> FloatArray:
    """Signed distance of a capsule and a box (exact: segment–box minus the radius), m."""
    Rs, cs, hs = segment_frame(a, b)
    return hull_hull(Rs, cs, hs, R, c, h, "segment") - r


def cylinder_cylinder(a1: FloatArray, b1: FloatArray, r1: FloatArray, a2: FloatArray, b2: FloatArray, r2: FloatArray) -> FloatArray:
    """Cylinders: the smallest signed distance between a slice of each (nested searches), m."""
    def inner(t1: FloatArray) -> FloatArray:
        s1 = _slice(a1, b1, r1, t1)
        return _sweep(r2, lambda t2: hull_hull(*s1, *_slice(a2, b2, r2, t2), "rect", "rect"), NESTED_ITERATIONS)

    return _sweep(r1, inner, NESTED_ITERATIONS)


def cylinder_box(a: FloatArray, b: FloatArray, r: FloatArray, R: FloatArray, c: FloatArray, h: FloatArray) -> FloatArray:
    """Cylinder and box: the smallest signed distance between a slice of the cylinder and the box, m."""
    return _sweep(r, lambda t: hull_hull(R, c, h, *_slice(a, b, r, t), "box", "rect"))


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
        u = (b - a) / np.linalg.norm(b - a, axis=-1, keepdims=True)
        return np.minimum(a[..., 2], b[..., 2]) - r * np.sqrt(np.maximum(0.0, 1.0 - u[..., 2] ** 2)) - height
    R, c, h = world
    return c[..., 2] - dot(np.abs(R[..., 2, :]), h) - height


__all__ = [
    "KERNELS", "SEARCH_ITERATIONS", "Arrays", "box_box", "capsule_box", "capsule_capsule", "capsule_cylinder", "cylinder_box",
    "cylinder_cylinder", "floor_distance", "kernel_distance", "local_arrays", "ordered", "signed_distance", "sphere_box",
    "sphere_capsule", "sphere_cylinder", "sphere_sphere", "world_arrays",
]  # fmt: skip
