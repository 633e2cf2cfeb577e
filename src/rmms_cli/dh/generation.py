"""Automatic generation of standard DH parameters from module geometry (paper, section 3.1).

Each joint axis is a line in the world frame at q = 0: the z axis of the
joint's origin frame in the modular chain. DH frame i-1 has its z axis on the
line of joint i. Successive frames are found from the relative geometry of two
lines (``_dh_step``):

* **skew** lines: x_i lies on their common normal, a_i is its length (> 0),
  d_i the distance along z_{i-1} to its foot;
* **intersecting** lines (a = 0, or the tiny signed distance of lines that
  meet only to the tolerance): x_i = ±(z_{i-1} × z_i) through the
  intersection, with the sign that keeps x_i closest to x_{i-1} (|β_i| ≤ 90°);
* **parallel** lines: the common normal is not unique. Like the paper we take
  d_i = 0 (the normal through the origin of frame i-1), so that the axial
  offset between the modules shows up once, in the next row's d;
* **coincident** lines: a_i = d_i = 0 and x_i = x_{i-1} (β_i = 0), α_i = 0 or π;
  lines that coincide only to the tolerance keep their offset: x_i along it, on
  x_{i-1}'s side (|β_i| ≤ 90°), a_i the signed offset.

β_i (the ``theta`` column) is the angle from x_{i-1} to x_i about z_{i-1} at
q = 0, α_i the angle from z_{i-1} to z_i about x_i. Frame 0 lies on the first
axis at the point closest to the world origin, with x_0 the world x axis
projected onto the plane normal to the axis. Frame N keeps z_N parallel to z_{N-1}
(α_N = 0 unless the tool's z can be reached by a rotation about x_N) and is
placed so that a_N and d_N reach the tool point. Whatever DH cannot express (the
paper's footnote 4: offsets along y, tool orientation) goes into the constant
``base`` and ``tool`` transforms, so that ``base · A_1 ⋯ A_N · tool`` equals the
modular FK for every q.

Classification tolerances are scale-aware: two lines closer than
``rel_tol · (arm size)`` count as meeting. The tolerance decides the case (and so the
frame's orientation, which stays clear of rounding noise), never a length: lines that pass
a small distance e apart are "intersecting" (or "coincident") and their row keeps
a = ±e, the signed length along the x_i the case chose, so the DH frames stay on the
joint axes. Only lengths below ``_LENGTH_NOISE · (arm size)`` (rounding) are written as 0.
For intersecting and coincident rows, a can therefore be a tiny negative number
(|a| < rel_tol · size); skew and parallel rows have a > 0. Nearly parallel lines are the one
ill-conditioned case of standard DH: an angle s apart and offset by r, their
common normal lies about r/s away. They are treated as parallel (cost ≈ s·size)
only when that is cheaper than the rounding at that distance (≈ 1e-15·r/s);
the worst case, s ≈ 3e-8·sqrt(r/size), is about 3e-8 of the arm's size, and
outside 1e-10 < s < 1e-5 rad everything is exact to ~1e-12. The table is rebuilt
from the snapped parameters, so what is printed is exactly what is evaluated.
"""

from __future__ import annotations

import math

import numpy as np

from rmms_cli.dh.table import DHTable, dh_matrices
from rmms_cli.errors import RmmsInputError
from rmms_cli.modular.assembly import ModularChain
from rmms_cli.modular.frozen import frozen_array
from rmms_cli.spatial import se3
from rmms_cli.typing import FloatArray

#: Default relative length tolerance (fraction of the arm's size) for "lines meet".
REL_TOL = 1e-10
#: Directions closer than this (radians) are parallel whatever the geometry.
ANG_TOL = 1e-12
#: Relative rounding error of a length computed through a few products (a few machine epsilons).
_ROUNDING = 1e-15
#: Lengths below this fraction of the arm's size are rounding noise of the frame products (about
#: fifty roundings of the size) and written as 0; every longer length is kept as measured.
_LENGTH_NOISE = 1e-14
#: Supported arm sizes (sum of the module lengths, metres). Far outside, squared lengths under- or
#: overflow and the scale-aware tolerances stop meaning anything; no real arm is there.
ARM_SIZE_RANGE = (1e-100, 1e100)
_ANGLE_SNAP = 1e-13


def _snap_angle(x: float) -> float:
    if abs(x) < _ANGLE_SNAP:
        return 0.0
    if abs(abs(x) - math.pi) < _ANGLE_SNAP:
        return math.pi
    for q in (0.5 * math.pi, -0.5 * math.pi):
        if abs(x - q) < _ANGLE_SNAP:
            return q
    return x


def _snap_length(x: float, tiny: float) -> float:
    return 0.0 if abs(x) < tiny else x


def _unit(v: FloatArray) -> FloatArray:
    # v / np.linalg.norm(v), without its overhead (norm is sqrt(v.dot(v)) for a vector: the same number).
    return v / math.sqrt(v.dot(v))


def _cross(u: FloatArray, v: FloatArray) -> FloatArray:
    """u × v of two 3-vectors: the arithmetic of numpy.cross, without its overhead (a hot path of the search)."""
    u0, u1, u2 = u.tolist()
    v0, v1, v2 = v.tolist()
    return np.array([u1 * v2 - u2 * v1, u2 * v0 - u0 * v2, u0 * v1 - u1 * v0])


def base_frame(point: FloatArray, direction: FloatArray) -> FloatArray:
    """DH frame 0 (world_T_dh0) on the first joint axis.

    The origin is the point of the axis closest to the world origin; x_0 is
    world x projected onto the plane normal to the axis (world y when the axis
    is along world x).
    """
    z = _unit(direction)
    origin = point - np.dot(point, z) * z
    for ref in (np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])):
        y = _cross(z, ref)
        if math.sqrt(y.dot(y)) > 1e-6:
            break
    # (z × ref) × z is ref - (ref·z) z without the cancellation when ref is nearly along z
    x = _unit(_cross(y, z))
    F = np.eye(4)
    F[:3, 0] = x
    F[:3, 1] = _cross(z, x)
    F[:3, 2] = z
    F[:3, 3] = origin
    return F


def _dh_parallel(p: FloatArray, u: FloatArray, tol_len: float, noise: float) -> tuple[float, float, float, float, str]:
    """Row for (nearly) parallel axes in frame i-1 coordinates: d = 0, a = distance, α = 0 or π.

    Lines closer than ``tol_len`` are coincident: x_i = x_{i-1} (β = 0, a = 0) when they are
    the same line to rounding (``noise``); otherwise x_i points along their offset, on the side
    of x_{i-1} (|β| ≤ 90°), and a is the signed offset, so that z_i lies on the new axis.
    """
    alpha = 0.0 if u[2] > 0 else math.pi
    radial = (p - (p[2] / u[2]) * u)[:2]  # the new axis where it crosses the plane z = 0
    dist = float(np.linalg.norm(radial))
    if dist >= tol_len:
        theta = math.atan2(radial[1], radial[0])
        return _snap_angle(theta), 0.0, _snap_length(dist, noise), alpha, "parallel"
    if dist < noise:
        return 0.0, 0.0, 0.0, alpha, "coincident"
    flip = radial[0] < 0 if abs(radial[0]) > 1e-12 * dist else radial[1] < 0
    x = -radial if flip else radial
    return _snap_angle(math.atan2(x[1], x[0])), 0.0, -dist if flip else dist, alpha, "coincident"


def _dh_step(
    F: FloatArray, point: FloatArray, direction: FloatArray, tol_len: float, ang_tol: float, scale: float
) -> tuple[float, float, float, float, str]:
    """DH row (θ, d, a, α, case) from frame i-1 (world_T_dh{i-1}) to the next joint's axis line.

    ``tol_len`` decides the case only; a is the signed distance of the lines along the chosen
    x_i in every case (below ``tol_len`` in magnitude for intersecting and coincident lines).
    """
    R, O = F[:3, :3], F[:3, 3]
    p = R.T @ (point - O)
    u = _unit(R.T @ direction)
    s = math.hypot(u[0], u[1])
    noise = _LENGTH_NOISE * scale
    if s < ang_tol:
        return _dh_parallel(p, u, tol_len, noise)
    n = np.array([-u[1], u[0], 0.0]) / s  # e_z × u, normalized
    signed = float(np.dot(n, p))
    b = u[2]
    # Closest points: t along z_{i-1}, s_line along the new axis. p_z·b - p·u is written as
    # -(p_x u_x + p_y u_y): the same number without cancellation when the axes are nearly parallel.
    s_line = -(p[0] * u[0] + p[1] * u[1]) / (s * s)
    t = float(p[2] + s_line * b)
    if s * scale < _ROUNDING * abs(t):
        # Nearly parallel axes whose common normal lies very far away: rounding at that distance
        # (about 1e-15·|t|) would cost more than treating them as parallel (about s·scale).
        return _dh_parallel(p, u, tol_len, noise)
    if abs(signed) < tol_len:
        # the lines meet (to tol_len): x_i = ±(z_{i-1} × z_i), the sign closest to x_{i-1}
        case = "intersecting"
        flip = n[0] < 0 if abs(n[0]) > 1e-12 else not n[1] > 0
    else:
        case = "skew"
        flip = signed < 0
    x = -n if flip else n
    a = -signed if flip else signed  # the lines' distance along x_i: > 0 for skew lines
    theta = math.atan2(x[1], x[0])
    y_rot = np.array([-x[1], x[0], 0.0])  # e_z × x
    alpha = math.atan2(-np.dot(u, y_rot), u[2])
    return _snap_angle(theta), _snap_length(t, noise), _snap_length(a, noise), _snap_angle(alpha), case


def _dh_last(F: FloatArray, world_T_tool: FloatArray, tol_len: float, noise: float) -> tuple[float, float, float, float]:
    """Last DH row (θ, d, a, α): frame N on z_{N-1}'s side, reaching the tool point.

    Nothing is lost here: the constant tool transform takes whatever the row does not reach.
    """
    R, O = F[:3, :3], F[:3, 3]
    local = R.T @ world_T_tool[:3, :3]
    p = R.T @ (world_T_tool[:3, 3] - O)
    dist = math.hypot(p[0], p[1])
    if dist > tol_len:
        theta, a = math.atan2(p[1], p[0]), dist
    else:
        a = 0.0
        tx, ty = local[:, 0], local[:, 1]
        if math.hypot(tx[0], tx[1]) > 1e-9:
            theta = math.atan2(tx[1], tx[0])
        else:
            theta = math.atan2(ty[1], ty[0]) - 0.5 * math.pi
    theta = _snap_angle(math.remainder(theta, 2 * math.pi))
    v = se3.rot("z", theta)[:3, :3].T @ local[:, 2]
    alpha = _snap_angle(math.atan2(-v[1], v[2])) if abs(v[0]) < 1e-9 else 0.0
    return theta, _snap_length(float(p[2]), noise), _snap_length(a, noise), alpha


def generate_dh(
    chain: ModularChain, name: str = "arm", rel_tol: float = REL_TOL, ang_tol: float = ANG_TOL
) -> DHTable:
    """Standard DH table of a modular chain, with base and tool transforms.

    Parameters
    ----------
    chain
        The assembly folded into segments (:meth:`rmms_cli.modular.assembly.Assembly.chain`).
    name
        Name stored in the table.
    rel_tol
        Two axes closer than ``rel_tol`` times the arm's size (metres) meet: the row's case is
        "intersecting" or "coincident", and its a is their distance, signed (|a| < rel_tol · size).
    ang_tol
        Two axes whose directions differ by less than ``ang_tol`` radians are parallel. Axes
        further apart are also treated as parallel when their common normal is so far away
        (|t| > s·size / 1e-15) that rounding there would cost more than the snap.

    Returns
    -------
    DHTable
        ``base · A_1(q_1) ⋯ A_N(q_N) · tool`` equals :func:`rmms_cli.modular.assembly.modular_fk`
        for every q; ``cases`` names the geometric case of every row.

    Raises
    ------
    RmmsInputError
        For a chain without joints, or an arm whose size is outside :data:`ARM_SIZE_RANGE`.
    """
    n = chain.n_joints
    if n == 0:
        raise RmmsInputError("the assembly has no joints: a DH table needs at least one joint module")
    total = float(np.sum(np.linalg.norm(chain.segments[:, :3, 3], axis=-1)))
    if total > 0 and not ARM_SIZE_RANGE[0] <= total <= ARM_SIZE_RANGE[1]:
        raise RmmsInputError(
            f"the arm's size (sum of its module lengths) is {total:.3g} m, outside the supported range "
            f"[{ARM_SIZE_RANGE[0]:g}, {ARM_SIZE_RANGE[1]:g}] m (check the length unit)"
        )
    W = chain.joint_frames_home()
    world_T_tool = W[-1] @ chain.segments[-1]
    scale = chain.length_scale()
    tol_len = rel_tol * scale
    F = base_frame(W[0, :3, 3], W[0, :3, 2])
    base = frozen_array(F)
    rows = []
    cases = []
    for i in range(1, n):
        theta, d, a, alpha, case = _dh_step(F, W[i, :3, 3], W[i, :3, 2], tol_len, ang_tol, scale)
        rows.append((theta, d, a, alpha))
        cases.append(case)
        F = F @ dh_matrices(theta, d, a, alpha)
    rows.append(_dh_last(F, world_T_tool, tol_len, _LENGTH_NOISE * scale))
    cases.append("tool")
    F = F @ dh_matrices(*rows[-1])
    columns = [frozen_array(col) for col in zip(*rows)]
    return DHTable(  # the chain's read-only prismatic and limits are shared, not copied
        name=name,
        prismatic=chain.prismatic,
        theta=columns[0],
        d=columns[1],
        a=columns[2],
        alpha=columns[3],
        base=base,
        tool=se3.inv(F) @ world_T_tool,
        limits=chain.limits,
        cases=tuple(cases),
    )
