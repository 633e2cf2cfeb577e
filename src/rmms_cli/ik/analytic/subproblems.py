"""The canonical geometric subproblems of inverse kinematics (Paden-Kahan; numbered as in IK-Geo).

Every subproblem asks for the angle(s) of rotations about known axes through the origin:

* **SP1** ``R(k, θ) p1 = p2``: a rotation taking a point onto another (one θ);
* **SP2** ``R(k1, θ1) p1 = R(k2, θ2) p2``: two rotations meeting (two circles on a sphere; 0 or 2 solutions);
* **SP3** ``|R(k, θ) p1 − p2| = d``: circle-sphere (0 or 2);
* **SP4** ``h · R(k, θ) p = d``: circle-plane (0 or 2);
* **line-sphere** ``|a + t h| = r``: the prismatic counterpart of SP3 (0 or 2 values of t).

``R(k, θ)`` is the rotation by θ (right hand) about the unit vector k:
``R p = (k·p) k + cos θ (p − (k·p) k) + sin θ (k × p)``.

Representation
--------------
A vector is a 3-tuple ``(x, y, z)``. Its components are either Python floats (one target; the
constants of an arm) or numpy arrays of one common shape (a batch of targets, one element per
target), and the same code serves both: ``+``, ``-`` and ``*`` work on either, and the few
functions that differ (:func:`sqrt0`, :func:`where`, :func:`angle`) look at the type. Angles are
returned as ``(cos θ, sin θ)`` pairs, so that the next step can rotate by them without calling
trigonometric functions; :func:`angle` turns a pair into θ (radians, in (-π, π]).

Least squares and exactness
---------------------------
Where a subproblem has no exact solution the functions return its least-squares answer
(a negative discriminant is clamped to zero), together with the discriminant itself: the caller
does not trust any of it. Whether a joint vector assembled from subproblem answers is a solution
is decided by forward kinematics (:mod:`rmms_cli.ik.analytic.solver`). When the discriminant is
not positive the two branches coincide; ``double`` in the results says so, so that a solution is
not reported twice.
"""

from __future__ import annotations

import math
from typing import Any, cast

import numpy as np

Scalar = float | np.ndarray

#: Two branches of a subproblem closer than this (rad, or relative to the lengths involved) are one
#: solution and are reported once.
BRANCH_TOL = 1e-9
_DOUBLE = 0.25 * BRANCH_TOL * BRANCH_TOL
_TINY = float(np.finfo(float).tiny)
Vec = tuple[Any, Any, Any]
CosSin = tuple[Any, Any]


# --------------------------------------------------------------------------- vector arithmetic


def dot(a: Vec, b: Vec) -> Scalar:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a: Vec, b: Vec) -> Vec:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def add(a: Vec, b: Vec) -> Vec:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def sub(a: Vec, b: Vec) -> Vec:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def scale(a: Vec, s: Scalar) -> Vec:
    return (a[0] * s, a[1] * s, a[2] * s)


def neg(a: Vec) -> Vec:
    return (-a[0], -a[1], -a[2])


def norm2(a: Vec) -> Scalar:
    return a[0] * a[0] + a[1] * a[1] + a[2] * a[2]


def rot(k: Vec, cs: CosSin, v: Vec) -> Vec:
    """``R(k, θ) v`` for a unit vector k and θ given as ``(cos θ, sin θ)``."""
    c, s = cs
    kv = (k[0] * v[0] + k[1] * v[1] + k[2] * v[2]) * (1.0 - c)
    return (
        v[0] * c + (k[1] * v[2] - k[2] * v[1]) * s + k[0] * kv,
        v[1] * c + (k[2] * v[0] - k[0] * v[2]) * s + k[1] * kv,
        v[2] * c + (k[0] * v[1] - k[1] * v[0]) * s + k[2] * kv,
    )


def rot_t(k: Vec, cs: CosSin, v: Vec) -> Vec:
    """``R(k, θ)ᵀ v = R(k, −θ) v`` (:func:`rot` with −sin θ, written out: the hot path of one target)."""
    c, s = cs
    kv = (k[0] * v[0] + k[1] * v[1] + k[2] * v[2]) * (1.0 - c)
    return (
        v[0] * c - (k[1] * v[2] - k[2] * v[1]) * s + k[0] * kv,
        v[1] * c - (k[2] * v[0] - k[0] * v[2]) * s + k[1] * kv,
        v[2] * c - (k[0] * v[1] - k[1] * v[0]) * s + k[2] * kv,
    )


def mat_vec(m: tuple[Any, ...], v: Vec) -> Vec:
    """``M v`` for a 3x3 matrix given row-major as 9 components."""
    return (
        m[0] * v[0] + m[1] * v[1] + m[2] * v[2],
        m[3] * v[0] + m[4] * v[1] + m[5] * v[2],
        m[6] * v[0] + m[7] * v[1] + m[8] * v[2],
    )


def mat_t_vec(m: tuple[Any, ...], v: Vec) -> Vec:
    """``Mᵀ v`` for a 3x3 matrix given row-major as 9 components."""
    return (
        m[0] * v[0] + m[3] * v[1] + m[6] * v[2],
        m[1] * v[0] + m[4] * v[1] + m[7] * v[2],
        m[2] * v[0] + m[5] * v[1] + m[8] * v[2],
    )


def cs_div(a: CosSin, b: CosSin) -> CosSin:
    """The pair of θa − θb."""
    return (a[0] * b[0] + a[1] * b[1], a[1] * b[0] - a[0] * b[1])


# --------------------------------------------------------------------------- float / array dispatch


def sqrt0(x: Scalar) -> Scalar:
    """``sqrt(max(x, 0))``."""
    if x.__class__ is float or isinstance(x, float):
        return math.sqrt(x) if x > 0.0 else 0.0
    return np.sqrt(np.maximum(x, 0.0))


def where(cond: Any, a: Scalar, b: Scalar) -> Scalar:
    if isinstance(cond, (bool, np.bool_)):
        return a if cond else b
    return np.where(cond, a, b)


def angle(cs: CosSin) -> Scalar:
    """θ in (-π, π] from ``(cos θ, sin θ)`` (need not be normalised)."""
    c, s = cs
    if isinstance(c, float) and isinstance(s, float):
        return math.atan2(s, c)
    return np.arctan2(s, c)


def unit_cs(x: Scalar, y: Scalar) -> CosSin:
    """``(x, y) / |(x, y)|`` as a (cos, sin) pair; ``(1, 0)`` (θ = 0) where (x, y) is zero.

    "Zero" is ``x² + y²`` below the smallest normal double (its square root would have lost digits).
    """
    r2 = x * x + y * y  # the decompositions work on an arm scaled to unit size: no overflow
    if r2.__class__ is float:  # one target (both components are floats, or r2 would be an array)
        if r2 < _TINY:
            return (1.0, 0.0)
        r = math.sqrt(r2)
        return (x / r, y / r)
    zero = cast(np.ndarray, r2 < _TINY)  # r2 is an array here
    if zero.any():
        inv = 1.0 / np.sqrt(np.where(zero, 1.0, r2))
        return (np.where(zero, 1.0, x * inv), y * inv)
    inv = 1.0 / np.sqrt(r2)
    return (x * inv, y * inv)


# --------------------------------------------------------------------------- subproblems


def sp1(p1: Vec, p2: Vec, k: Vec) -> CosSin:
    """SP1: θ with ``R(k, θ) p1 = p2`` (least squares: the θ that brings p1 closest to p2).

    Exact when ``|p1| = |p2|`` and ``k·p1 = k·p2``. When p1 or p2 lies on the axis every θ is
    as good as any other and θ = 0 is returned.
    """
    # R p1 = par + cos θ perp + sin θ (k × p1); maximise p2 · R p1. The parts of p1 and p2 across
    # the axis are formed first: (p1·p2 − (k·p1)(k·p2)) would cancel to rounding noise when the
    # points lie close to the axis.
    # Written out component by component (the same operations as sub/scale/dot/cross, in the same
    # order): function calls dominate the one-target path on Python floats.
    k0, k1, k2 = k
    a0, a1, a2 = p1
    b0, b1, b2 = p2
    ka = k0 * a0 + k1 * a1 + k2 * a2
    kb = k0 * b0 + k1 * b1 + k2 * b2
    u0, u1, u2 = a0 - k0 * ka, a1 - k1 * ka, a2 - k2 * ka
    v0, v1, v2 = b0 - k0 * kb, b1 - k1 * kb, b2 - k2 * kb
    return unit_cs(
        u0 * v0 + u1 * v1 + u2 * v2,
        (k1 * u2 - k2 * u1) * v0 + (k2 * u0 - k0 * u2) * v1 + (k0 * u1 - k1 * u0) * v2,
    )


def sp4(h: Vec, p: Vec, k: Vec, d: Scalar) -> tuple[CosSin, CosSin, Scalar, Any]:
    """SP4: the θ with ``h · R(k, θ) p = d`` (two branches).

    Writing ``h · R(k, θ) p = a sin θ + b cos θ + h·k k·p``, the equation is
    ``a sin θ + b cos θ = e`` with ``e = d − (h·k)(k·p)``. With ``r² = a² + b²`` and
    ``s = sqrt(r² − e²)`` the solutions are ``(sin θ, cos θ) = (e a ± s b, e b ∓ s a) / r²``.

    Returns
    -------
    branch_a, branch_b
        ``(cos θ, sin θ)`` of the two solutions (the same one twice when ``r² ≤ e²``).
    disc
        ``r² − e²``: negative when there is no exact solution (the least-squares θ is returned).
    double
        Where the two branches are one solution: closer than :data:`BRANCH_TOL` (rad), i.e.
        ``disc ≤ BRANCH_TOL² r² / 4``.
    """
    k0, k1, k2 = k
    p0, p1, p2 = p
    h0, h1, h2 = h
    kp = k0 * p0 + k1 * p1 + k2 * p2
    hk_kp = (h0 * k0 + h1 * k1 + h2 * k2) * kp
    a = h0 * (k1 * p2 - k2 * p1) + h1 * (k2 * p0 - k0 * p2) + h2 * (k0 * p1 - k1 * p0)
    b = (h0 * p0 + h1 * p1 + h2 * p2) - hk_kp
    e = d - hk_kp
    r2 = a * a + b * b
    disc = r2 - e * e
    s = sqrt0(disc)
    first = unit_cs(e * b - s * a, e * a + s * b)
    second = unit_cs(e * b + s * a, e * a - s * b)
    return first, second, disc, disc <= _DOUBLE * r2


def sp3(p1: Vec, p2: Vec, k: Vec, d: Scalar) -> tuple[CosSin, CosSin, Scalar, Any]:
    """SP3: the θ with ``|R(k, θ) p1 − p2| = d`` (two branches), as SP4 on ``p2 · R p1``.

    ``|R p1 − p2|² = |p1|² + |p2|² − 2 p2 · R p1``, so ``p2 · R(k, θ) p1 = (|p1|² + |p2|² − d²) / 2``.
    ``d`` may be given squared through :func:`sp3_sq`. Returns as :func:`sp4`.
    """
    return sp3_sq(p1, p2, k, d * d)


def sp3_sq(p1: Vec, p2: Vec, k: Vec, d2: Scalar) -> tuple[CosSin, CosSin, Scalar, Any]:
    """:func:`sp3` with the squared distance ``d2 = d²``."""
    return sp4(p2, p1, k, 0.5 * (norm2(p1) + norm2(p2) - d2))


def sp2(p1: Vec, k1: Vec, p2: Vec, k2: Vec) -> tuple[tuple[CosSin, CosSin], tuple[CosSin, CosSin], Scalar, Any]:
    """SP2: θ1, θ2 with ``R(k1, θ1) p1 = R(k2, θ2) p2`` (two branches); k1 and k2 not parallel.

    The common point x lies on both circles: ``k1·x = k1·p1``, ``k2·x = k2·p2`` and
    ``|x| = |p1|`` (= |p2| for an exact solution; the mean of the two is used). Written as
    ``x = α k1 + β k2 ± γ (k1 × k2)``, the first two fix α and β, the third γ² (the
    discriminant). Then θ1 and θ2 are SP1 from p1 and p2 to x.

    Returns
    -------
    branch_a, branch_b
        ``((cos θ1, sin θ1), (cos θ2, sin θ2))`` for +γ and −γ.
    disc
        γ² |k1 × k2|²: negative when the circles do not meet.
    double
        Where the two common points are closer than :data:`BRANCH_TOL` times |p|.
    """
    c12 = dot(k1, k2)
    n = cross(k1, k2)
    n2 = dot(n, n)  # 1 - c12², > 0 for non-parallel axes
    a1 = dot(k1, p1)
    a2 = dot(k2, p2)
    alpha = (a1 - c12 * a2) / n2
    beta = (a2 - c12 * a1) / n2
    r2 = 0.5 * (norm2(p1) + norm2(p2))
    disc = r2 - (alpha * alpha + beta * beta + 2.0 * c12 * alpha * beta)
    gamma = sqrt0(disc / n2)
    base = add(scale(k1, alpha), scale(k2, beta))
    xa = add(base, scale(n, gamma))
    xb = sub(base, scale(n, gamma))
    return (sp1(p1, xa, k1), sp1(p2, xa, k2)), (sp1(p1, xb, k1), sp1(p2, xb, k2)), disc, disc <= _DOUBLE * r2


def line_sphere(a: Vec, h: Vec, r2: Scalar) -> tuple[Scalar, Scalar, Scalar, Any]:
    """The t with ``|a + t h| = r`` for a unit vector h and ``r2 = r²`` (two values).

    ``t² + 2 (a·h) t + |a|² − r² = 0``, so ``t = −(a·h) ± sqrt((a·h)² − |a|² + r²)``.

    Returns
    -------
    t_a, t_b
        The larger and the smaller root (the same value twice when there is no exact solution:
        then −(a·h), the least-squares t).
    disc
        ``(a·h)² − |a|² + r²``.
    double
        Where the roots are closer than :data:`BRANCH_TOL` times ``sqrt(|a|² + r²)``.
    """
    ah = dot(a, h)
    a2 = norm2(a)
    disc = ah * ah - a2 + r2
    s = sqrt0(disc)
    return -ah + s, -ah - s, disc, disc <= _DOUBLE * (a2 + r2)
