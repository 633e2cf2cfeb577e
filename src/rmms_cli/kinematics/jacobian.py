"""Geometric Jacobian from the DH frames, the scaled arm and the manipulability ω (paper, section 4).

The geometric Jacobian ``J(q)`` (6 x N) maps joint rates to the twist of the
tool point, both expressed in the world (base) frame::

    [ v ]          v   linear velocity of the tool point (m/s)
    [ w ] = J q̇,   w   angular velocity of the tool frame (rad/s)

Column i (joint i, axis z_i through o_i, both in the world frame) is

* revolute:  ``[z_i × (p_tool − o_i); z_i]``
* prismatic: ``[z_i; 0]``

For a standard DH table the axis of joint i is z of DH frame i-1, for a
modified (Craig) table it is z of DH frame i.

The *scaled arm* (section 4.2) divides every a_i and d_i — and the base and
tool translations — by ``s = DHTable.length_scale()`` (the largest |a_i|,
|d_i|), so that lengths are dimensionless. Its joint variables are the
revolute angles unchanged and the prismatic displacements divided by s. Its
Jacobian is therefore ``J_s = diag(I/s, I) · J · diag(1 or s)`` (rows: linear
over s; columns: prismatic columns times s), which :func:`scaled_jacobian`
computes without building the scaled table (a test checks it against the
Jacobian of the explicitly scaled table, :func:`scaled_table`).

The manipulability is ``ω = sqrt(det(J_task J_task^T))`` on the scaled arm,
where ``J_task`` is the Jacobian of the task rows (:func:`task_rows`,
:func:`task_jacobian`). It equals the
product of the singular values of ``J_task``; when the task has more rows
than the arm has joints (M > N) ``det(J J^T)`` is identically zero and we
return the product of the N singular values, i.e. ``sqrt(det(J^T J))`` — an
extension the paper (which assumes M ≤ N) does not need.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rmms_cli.dh.table import DHTable
from rmms_cli.errors import RmmsInputError
from rmms_cli.kinematics.fk import check_q, dh_frames
from rmms_cli.typing import FloatArray

#: Row indices of the 6-vector [x y z | rotation about world x, y, z].
ROW_NAMES = ("x", "y", "z", "roll", "pitch", "yaw")
_NAMED_TASKS = {
    "full": (0, 1, 2, 3, 4, 5),
    "position": (0, 1, 2),
    "orientation": (3, 4, 5),
    "planar": (0, 1, 5),
}
_ROT_TOKENS = {"roll": 3, "rx": 3, "pitch": 4, "ry": 4, "yaw": 5, "rz": 5}
#: Masked orientation rows: cos²(pitch) is floored at this in their Jacobian (at gimbal lock roll and yaw are undefined).
GIMBAL_FLOOR = 1e-12


def geometric_jacobian(dh: DHTable, q: ArrayLike) -> FloatArray:
    """Geometric Jacobian of the tool point in the world frame.

    Parameters
    ----------
    dh
        Standard or modified DH table (SI units).
    q
        Joint values (N,) or a batch (B, N): radians (revolute), metres (prismatic).

    Returns
    -------
    (6, N) or (B, 6, N)
        Rows 0-2: linear velocity of the tool point (m per rad or m per m),
        rows 3-5: angular velocity (rad per rad, 0 for prismatic joints);
        both in the world frame.
    """
    q = check_q(dh, q)
    frames = dh_frames(dh, q)  # (..., N + 2, 4, 4)
    return jacobian_from_frames(frames, dh.prismatic, dh.convention)


def jacobian_from_frames(frames: FloatArray, prismatic: NDArray[np.bool_], convention: str = "standard") -> FloatArray:
    """The geometric Jacobian from precomputed DH frames.

    Parameters
    ----------
    frames
        (..., N + 2, 4, 4) world_T_dh_i for i = 0..N, then world_T_tool, as
        returned by :func:`rmms_cli.kinematics.fk.dh_frames`.
    prismatic
        (N,) True for prismatic joints.
    convention
        ``"standard"`` (axis i on frame i-1) or ``"modified"`` (axis i on frame i).

    Returns
    -------
    (..., 6, N)
    """
    n = prismatic.shape[0]
    axis_frames = frames[..., 0:n, :, :] if convention == "standard" else frames[..., 1 : n + 1, :, :]
    z = axis_frames[..., :3, 2]  # (..., N, 3)
    o = axis_frames[..., :3, 3]  # (..., N, 3)
    p = frames[..., -1, :3, 3]  # (..., 3)
    lin_rev = np.cross(z, p[..., None, :] - o)
    lin = np.where(prismatic[:, None], z, lin_rev)
    ang = np.where(prismatic[:, None], 0.0, z)
    return np.concatenate([np.swapaxes(lin, -1, -2), np.swapaxes(ang, -1, -2)], axis=-2)


def scaled_table(dh: DHTable) -> DHTable:
    """The paper's scaled arm: a_i, d_i and the base/tool translations divided by ``dh.length_scale()``.

    Limits of prismatic joints are scaled the same way. The result is
    dimensionless; its prismatic joint variables are the original ones
    divided by the same scale.
    """
    s = dh.length_scale()
    base = dh.base.copy()
    tool = dh.tool.copy()
    base[:3, 3] /= s
    tool[:3, 3] /= s
    limits = np.where(dh.prismatic[:, None], dh.limits / s, dh.limits)
    return replace(dh, d=dh.d / s, a=dh.a / s, base=base, tool=tool, limits=limits)


def scaled_jacobian(J: FloatArray, prismatic: NDArray[np.bool_], scale: float) -> FloatArray:
    """Jacobian of the scaled arm from the Jacobian J (..., 6, N) of the arm itself.

    Linear rows are divided by ``scale`` (metres -> scaled units) and prismatic
    columns multiplied by it (scaled joint variable = q / scale).
    """
    col = np.where(prismatic, scale, 1.0)
    row = np.array([1.0 / scale] * 3 + [1.0] * 3)
    return J * row[:, None] * col


def parse_task(task: str) -> tuple[int, ...]:
    """Rows of the 6-vector [x y z roll pitch yaw] a task keeps.

    Parameters
    ----------
    task
        ``full``, ``position`` (x y z), ``orientation``, ``planar`` (x y yaw),
        or a ``+``-joined mask of such names, of letters from ``xyz`` and of
        ``roll``/``pitch``/``yaw`` (or ``rx``/``ry``/``rz``), e.g. ``xyz+yaw``
        or ``xy+yaw``. With all three of roll, pitch and yaw (``full``,
        ``orientation``) the rotation rows are the rotation vector of the
        orientation error (world frame); with one or two of them they are the
        URDF angles of the tool (``R = Rz(yaw) Ry(pitch) Rx(roll)``): yaw is the
        heading of the tool's x axis about world z, pitch its elevation, roll
        the rotation about it (:func:`task_jacobian`).

    Returns
    -------
    tuple of int
        Sorted, distinct row indices (0-5).

    Raises
    ------
    RmmsInputError
        For an empty or unknown mask (source ``task``, the argument's name).
    """
    text = str(task).strip().lower()
    rows: set[int] = set()
    tokens = [t for t in re.split(r"\s*\+\s*", text) if t] if text else []
    if not tokens:
        raise RmmsInputError("expected a task such as full, position, planar or a mask like xyz+yaw, got an empty value", source="task")
    for tok in tokens:
        if tok in _NAMED_TASKS:
            rows.update(_NAMED_TASKS[tok])
        elif tok in _ROT_TOKENS:
            rows.add(_ROT_TOKENS[tok])
        elif re.fullmatch(r"[xyz]+", tok):
            rows.update("xyz".index(c) for c in tok)
        else:
            raise RmmsInputError(
                f"unknown task part {tok!r} in {task!r}; expected full, position, orientation, planar, "
                "letters from xyz, roll, pitch, yaw (joined with '+', e.g. xyz+yaw)",
                source="task",
            )
    return tuple(sorted(rows))


_PARSED: dict[str, tuple[int, ...]] = {}


def task_tuple(task: str | Sequence[int] | NDArray[np.intp]) -> tuple[int, ...]:
    """Row indices (a tuple) for a task given by name/mask or already as indices; a name is parsed once."""
    if not isinstance(task, str):
        return tuple(int(r) for r in task)
    hit = _PARSED.get(task)
    if hit is None:
        hit = parse_task(task)
        if len(_PARSED) > 256:
            _PARSED.clear()
        _PARSED[task] = hit
    return hit


def task_rows(task: str | tuple[int, ...]) -> NDArray[np.intp]:
    """Row indices (a new array) for a task given by name/mask or already as indices."""
    return np.array(task_tuple(task), dtype=np.intp)


def euler_task(rows: ArrayLike) -> bool:
    """True when the task keeps one or two of the rotation rows: they are then roll, pitch and yaw (URDF)."""
    k = int(np.count_nonzero(np.asarray(rows) >= 3))
    return 0 < k < 3


def task_jacobian(J: FloatArray, R: FloatArray, rows: ArrayLike) -> FloatArray:
    """The Jacobian of the task rows (..., M, N) from the geometric Jacobian J (..., 6, N) and the tool rotation R (..., 3, 3).

    With all three rotation rows (or none) these are rows of J. With one or two
    (:func:`euler_task`), the angular rows become the rates of the URDF roll,
    pitch and yaw of the tool (``R = Rz(ψ) Ry(θ) Rx(φ)``, from ω = E(φ, θ, ψ) (φ̇, θ̇, ψ̇)):

        φ̇ = (cos ψ ω_x + sin ψ ω_y) / cos θ
        θ̇ = −sin ψ ω_x + cos ψ ω_y
        ψ̇ = ω_z + tan θ (cos ψ ω_x + sin ψ ω_y)

    with cos θ = sqrt(R00² + R10²), cos ψ = R00 / cos θ, sin ψ = R10 / cos θ,
    sin θ = −R20. At gimbal lock (cos θ = 0) roll and yaw are not defined; cos²θ
    is floored at :data:`GIMBAL_FLOOR` so the rows stay finite.
    """
    rows = np.asarray(rows, dtype=np.intp)
    if not euler_task(rows):
        return J[..., rows, :]
    R = np.asarray(R, dtype=float)
    r00, r10, r20 = R[..., 0, 0, None], R[..., 1, 0, None], R[..., 2, 0, None]
    c2 = np.maximum(r00 * r00 + r10 * r10, GIMBAL_FLOOR)
    wx, wy, wz = J[..., 3, :], J[..., 4, :], J[..., 5, :]
    u = (r00 * wx + r10 * wy) / c2
    out = np.concatenate([J[..., :3, :], np.stack([u, (r00 * wy - r10 * wx) / np.sqrt(c2), wz - r20 * u], axis=-2)], axis=-2)
    return out[..., rows, :]


def manipulability_from_jacobian(J_task: FloatArray) -> FloatArray:
    """ω = product of the singular values of J_task (..., M, N) = sqrt(det(J J^T)) for M ≤ N.

    Returns
    -------
    (...,) float, ≥ 0
    """
    return np.prod(np.linalg.svd(J_task, compute_uv=False), axis=-1)


def manipulability(dh: DHTable, q: ArrayLike, task: str | tuple[int, ...] = "full") -> FloatArray | float:
    """Manipulability ω = sqrt(det(J_task J_task^T)) of the *scaled* arm at q.

    Parameters
    ----------
    dh
        DH table (SI); it is scaled by ``dh.length_scale()`` internally.
    q
        (N,) or (B, N) joint values (rad / m, unscaled).
    task
        Rows of J to keep, see :func:`parse_task`.

    Returns
    -------
    float or (B,)
        Dimensionless.
    """
    rows = task_rows(task)
    q = check_q(dh, q)
    frames = dh_frames(dh, q)
    J = scaled_jacobian(jacobian_from_frames(frames, dh.prismatic, dh.convention), dh.prismatic, dh.length_scale())
    w = manipulability_from_jacobian(task_jacobian(J, frames[..., -1, :3, :3], rows))
    return float(w) if np.ndim(w) == 0 else w
