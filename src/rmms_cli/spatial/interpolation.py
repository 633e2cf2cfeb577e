"""Straight-line motion between two poses: position along the segment, orientation along the shortest rotation.

Between two poses ``T0 = (R0, p0)`` and ``T1 = (R1, p1)`` (world frame) the
tool moves along

    p(s) = p0 + s (p1 − p0),      R(s) = R0 · Rot(a, s θ),      s ∈ [0, 1],

where ``Rot(a, θ) = R0^T R1`` is the relative rotation written as an axis and
an angle θ ∈ [0, π] (the shortest rotation: spherical linear interpolation,
*slerp*, of the unit quaternions with the sign that makes them less than 90°
apart). The tool point moves at constant speed along the segment, and the
tool frame turns at constant rate about one fixed axis (fixed in the tool frame
and in the world frame alike). At θ = π the two rotations of angle π (about a
and −a) are equally short; the axis is then the one of
:func:`rmms_cli.spatial.se3.matrix_to_quaternion`.

:func:`substeps` cuts a segment into equal parts, none longer than a given
distance and none turning by more than a given angle: the sub-steps of
``rmms track``.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
from numpy.typing import ArrayLike

from rmms_cli.spatial import se3
from rmms_cli.typing import FloatArray

#: Largest number of sub-steps between two waypoints (a bound on --step and --angle-step against the path's length).
MAX_SUBSTEPS = 10_000_000


def relative_rotation(R0: ArrayLike, R1: ArrayLike) -> tuple[FloatArray, float]:
    """Axis (3,) and angle θ ∈ [0, π] (rad) of the shortest rotation ``R0^T R1``, in the frame of R0.

    The axis is a unit vector; for θ = 0 it is ``[0, 0, 1]`` (any axis would do).
    """
    R = np.asarray(R0, dtype=float).T @ np.asarray(R1, dtype=float)
    w, x, y, z = se3.matrix_to_quaternion(R)  # w >= 0: the shorter of the two rotations
    v = math.sqrt(x * x + y * y + z * z)
    theta = 2.0 * math.atan2(v, w)
    if v < 1e-300:
        return np.array([0.0, 0.0, 1.0]), 0.0
    return np.array([x / v, y / v, z / v]), theta


def axis_angle_matrices(axis: ArrayLike, angles: ArrayLike) -> FloatArray:
    """Rotations about one unit axis (3,) by angles (K,) radians -> (K, 3, 3) (Rodrigues' formula)."""
    a = np.asarray(axis, dtype=float)
    t = np.asarray(angles, dtype=float)
    K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return np.eye(3) + np.sin(t)[:, None, None] * K + (1.0 - np.cos(t))[:, None, None] * (K @ K)


def interpolate(T0: ArrayLike, T1: ArrayLike, s: ArrayLike) -> FloatArray:
    """Poses (K, 4, 4) at the fractions s (K,) of the way from T0 to T1 (4, 4) (see the module docstring).

    ``s = 0`` gives T0 and ``s = 1`` gives T1 (to rounding: the rotation is
    rebuilt from axis and angle, within about 1e-15).
    """
    T0 = np.asarray(T0, dtype=float)
    T1 = np.asarray(T1, dtype=float)
    s = np.atleast_1d(np.asarray(s, dtype=float))
    axis, theta = relative_rotation(T0[:3, :3], T1[:3, :3])
    out = np.zeros((s.shape[0], 4, 4))
    out[:, :3, :3] = T0[:3, :3] @ axis_angle_matrices(axis, s * theta)
    out[:, :3, 3] = T0[:3, 3] + s[:, None] * (T1[:3, 3] - T0[:3, 3])
    out[:, 3, 3] = 1.0
    return out


def substep_count(T0: ArrayLike, T1: ArrayLike, step: float, angle_step: float) -> int:
    """Number of equal sub-steps from T0 to T1 so that each moves at most ``step`` (m) and turns at most ``angle_step`` (rad).

    At least 1 (a repeated waypoint is one sub-step that stays in place).

    Raises
    ------
    ValueError
        When more than :data:`MAX_SUBSTEPS` would be needed (the caller says which option to change).
    """
    T0 = np.asarray(T0, dtype=float)
    T1 = np.asarray(T1, dtype=float)
    distance = float(np.linalg.norm(T1[:3, 3] - T0[:3, 3]))
    _, theta = relative_rotation(T0[:3, :3], T1[:3, :3])
    # A tiny relative slack so that a segment of exactly k·step is cut into k sub-steps, not k + 1.
    count = max(1, math.ceil(distance / step * (1.0 - 1e-12)), math.ceil(theta / angle_step * (1.0 - 1e-12)))
    if count > MAX_SUBSTEPS:
        raise ValueError(
            f"{distance:.6g} m and {math.degrees(theta):.6g}° would take {count:,} sub-steps, more than the limit of {MAX_SUBSTEPS:,}"
        )
    return count


def substeps(T0: ArrayLike, T1: ArrayLike, count: int, block: int = 1024) -> Iterator[FloatArray]:
    """The ``count`` sub-step poses from T0 (excluded) to T1 (included), in blocks of at most ``block`` poses (k, 4, 4).

    They are :func:`interpolate` at s = 1/K, 2/K, ..., 1 (K = ``count``); with K
    from :func:`substep_count`, every sub-step moves the tool point by at most
    ``step`` (m) and turns the tool by at most ``angle_step`` (rad). The last
    pose is T1 itself, exactly. Blocks keep memory flat however many sub-steps
    a long segment has.
    """
    T1 = np.asarray(T1, dtype=float)
    for start in range(0, count, block):
        k = np.arange(start + 1, min(count, start + block) + 1)
        out = interpolate(T0, T1, k / count)
        if k[-1] == count:
            out[-1] = T1
        yield out
