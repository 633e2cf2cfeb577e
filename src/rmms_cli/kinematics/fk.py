"""Forward kinematics from a DH table, for one joint vector or a batch.

The pose is ``world_T_tool(q) = base · A_1(q_1) ⋯ A_N(q_N) · tool`` with the A
matrices of :mod:`rmms_cli.dh.table`. Instead of multiplying 4x4 matrices, the
product is accumulated column by column: for ``T = [x y z p]`` (three axis
columns and the origin, each a 3-vector in the world frame) the standard row
``Rz(θ) Tz(d) Tx(a) Rx(α)`` acts as

    x' = c x + s y,   y1 = c y - s x,   p' = p + d z + a x',
    y' = cα y1 + sα z,   z' = cα z - sα y1,

and the modified row ``Rx(α) Tx(a) Rz(θ) Tz(d)`` as the same steps in the
other order. This is the same product as the matrices (it agrees to a few
units in the last place), with about a third of the arithmetic and no
per-matrix call overhead.

The recurrence is written once, in :func:`column_step`, and every FK path of
the package runs it: this module (one pose, a batch), the IK kernel
(:mod:`rmms_cli.ik.kernel`, plain Python or compiled by numba) and the
vectorized IK solver (:mod:`rmms_cli.ik.vectorized`).

* A batch ``(B, N)`` is evaluated with numpy operations over ``(3, B)``
  column arrays, one call of :func:`column_step` per joint, in blocks of
  :data:`BLOCK` poses so that the work stays in the CPU cache (no Python loop
  over poses).
* A single ``(N,)`` vector is evaluated with Python floats, three calls of
  :func:`column_step` per joint (one per row of T), which for a handful of
  joints is several times faster than numpy calls on 4x4 arrays.

Both paths perform the same floating-point operations in the same order, so
they give the same numbers, bit for bit (both take cos θ and sin θ from numpy).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import cast

import numpy as np
from numpy.typing import ArrayLike

from rmms_cli.dh.table import DHTable, dh_matrices, modified_dh_matrices
from rmms_cli.typing import FloatArray

#: Poses per block in the batch path: 3 x BLOCK doubles per column array stay in L2.
BLOCK = 8192


def check_q(dh: DHTable, q: ArrayLike) -> FloatArray:
    """q as a float array (N,) or (B, N); raises ValueError naming the bad shape."""
    q = np.asarray(q, dtype=float)
    if q.ndim not in (1, 2) or q.shape[-1] != dh.n_joints:
        raise ValueError(f"q must have shape ({dh.n_joints},) or (B, {dh.n_joints}), got {q.shape}")
    return q


def link_matrices(dh: DHTable, q: ArrayLike) -> FloatArray:
    """The A matrices at q: (N,) -> (N, 4, 4) or (B, N) -> (B, N, 4, 4)."""
    q = check_q(dh, q)
    theta, d = dh.variables(q)
    if dh.convention == "modified":
        return modified_dh_matrices(theta, d, dh.a, dh.alpha)
    return dh_matrices(theta, d, dh.a, dh.alpha)


# ---------------------------------------------------------------------------
# The DH column step (shared by every FK path).
# ---------------------------------------------------------------------------


def column_step(x, y, z, p, c, s, d, a, ca, sa, modified):  # noqa: ANN001, ANN201 - duck-typed (see below)
    """One DH row applied to one row of ``T = [x y z p]``: ``T <- T · A_i``.

    The DH column recurrence, written once for every FK path: the single pose
    (Python floats, one call per row k = 0, 1, 2 of T), the batch (numpy
    arrays of shape (3, B), one call per joint), the IK kernel (floats in
    Python, scalars under numba) and the vectorized IK solver ((3, S) arrays).
    Row k of ``T · A`` depends on row k of T only, so the same arithmetic
    serves one component or a whole stack of them (numpy broadcasting).

    Parameters
    ----------
    x, y, z, p
        Row k of the axis columns and of the origin of T: floats, or arrays of
        one shape, which are **updated in place** (no temporaries beyond one
        product per operation; floats are simply rebound).
    c, s
        cos θ_i and sin θ_i (floats, or arrays broadcasting to x).
    d, a
        d_i (m; an array for a prismatic joint over a batch) and a_i (m, a float).
    ca, sa
        cos α_i and sin α_i (floats).
    modified
        False: the standard row ``Rz(θ) Tz(d) Tx(a) Rx(α)``; True: the modified
        (Craig) row ``Rx(α) Tx(a) Rz(θ) Tz(d)``.

    Returns
    -------
    x, y, z, p
        Row k of ``T · A_i``. The axis of joint i is (z, p) of T *before* the
        step for a standard row (frame i-1) and *after* it for a modified row
        (frame i); the callers record it there.

    Notes
    -----
    ``a = 0`` and ``α = 0`` skip their operations, which would be exact
    (``p + 0 · x``, ``1 · y + 0 · z``), so skipping changes no bit (except the
    sign of a zero) and every path performs the same operations in the same
    order: the products are those of ``x' = c x + s y``, ``y' = c y − s x``,
    ``p' = p + d z + a x'``, ``y'' = cα y' + sα z``, ``z' = cα z − sα y'``.
    """
    if modified:
        if sa != 0.0 or ca != 1.0:
            t = sa * y
            y *= ca
            y += sa * z
            z *= ca
            z -= t
        if a != 0.0:
            p += a * x
        t = s * x
        x *= c
        x += s * y
        y *= c
        y -= t
        p += d * z
        return x, y, z, p
    t = s * x
    x *= c
    x += s * y
    y *= c
    y -= t
    p += d * z
    if a != 0.0:
        p += a * x
    if sa != 0.0 or ca != 1.0:
        t = sa * y
        y *= ca
        y += sa * z
        z *= ca
        z -= t
    return x, y, z, p



# ---------------------------------------------------------------------------
# Constants of a table (computed once per table object).
# ---------------------------------------------------------------------------

_Columns = tuple[float, float, float, float, float, float, float, float, float, float, float, float]


class _Table:
    """What both paths need of one DH table, as Python values: built once per table object (:func:`_table`)."""

    def __init__(self, dh: DHTable):
        self.n = dh.n_joints
        self.modified = dh.convention == "modified"
        self.prismatic = dh.prismatic.tolist()
        self.any_prismatic = bool(dh.prismatic.any())
        self.theta = dh.theta  # read-only arrays of the table: shared
        self.d = dh.d
        self.d_list = dh.d.tolist()
        self.a = dh.a.tolist()
        # cos α and sin α as Python floats: the same values in both paths.
        self.ca = np.cos(dh.alpha).tolist()
        self.sa = np.sin(dh.alpha).tolist()
        self.base = _columns_py(dh.base)
        self.base_array = dh.base
        self.tool_plan = _tool_plan(dh.tool)
        # θ of a prismatic joint is constant: its cos and sin, computed once.
        self.ct0 = np.cos(dh.theta).tolist()
        self.st0 = np.sin(dh.theta).tolist()

    def trig(self, qT: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """cos θ_i, sin θ_i and d_i at joint values qT of shape (N, ...) (joints first): three (N, ...) arrays.

        Both paths take their trigonometry from here, so that they see the same numbers.
        """
        shape = (-1,) + (1,) * (qT.ndim - 1)
        if not self.any_prismatic:  # the same numbers as below, with fewer calls
            theta = qT + self.theta.reshape(shape)
            return np.cos(theta), np.sin(theta), np.broadcast_to(self.d.reshape(shape), qT.shape)
        prismatic = np.asarray(self.prismatic).reshape(shape)
        theta = np.where(prismatic, 0.0, qT) + self.theta.reshape(shape)
        d = np.where(prismatic, qT, 0.0) + self.d.reshape(shape)
        return np.cos(theta), np.sin(theta), d


def _table(dh: DHTable) -> _Table:
    """:class:`_Table` of a table object, made on first use and kept in ``dh.derived`` (the table is immutable)."""
    derived = dh.derived
    table = derived.get(_Table)
    if table is None:
        table = derived[_Table] = _Table(dh)
    return cast(_Table, table)


def _columns_py(T: FloatArray) -> _Columns:
    """(4, 4) -> its first three rows, column-major: x0 x1 x2 y0 y1 y2 z0 z1 z2 p0 p1 p2."""
    (a, b, c, d), (e, f, g, h), (i, j, k, m) = np.asarray(T, dtype=float).tolist()[:3]
    return (a, e, i, b, f, j, c, g, k, d, h, m)


def _tool_plan(tool: FloatArray) -> list[list[float] | None]:
    """Per column j of ``tool``: None where T · tool keeps column j of T exactly, else (t_0j, t_1j, t_2j).

    Rotation columns equal to the unit vector e_j, and a zero translation, are
    kept as they are (multiplying by 1 and adding 0 is exact); the batch and
    single-pose paths follow the same plan, so they round identically.
    """
    t = np.asarray(tool, dtype=float).tolist()
    unit = ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0])
    plan: list[list[float] | None] = []
    for j in range(4):
        col = [t[0][j], t[1][j], t[2][j]]
        plan.append(None if col == unit[j] else col)
    return plan


# ---------------------------------------------------------------------------
# Single pose: Python floats.
# ---------------------------------------------------------------------------


def _chain_py(tab: _Table, q: FloatArray, frames: list[_Columns] | None = None) -> _Columns:
    """world_T_dhN at one q (N,), as 12 floats (see :func:`_columns_py`); appends every frame to ``frames``.

    :func:`column_step` on each row of T: the same operations, in the same order, as :func:`_chain_block`.
    """
    x0, x1, x2, y0, y1, y2, z0, z1, z2, p0, p1, p2 = tab.base
    modified = tab.modified
    ct, st, dv = (v.tolist() for v in tab.trig(q))
    if frames is not None:
        frames.append((x0, x1, x2, y0, y1, y2, z0, z1, z2, p0, p1, p2))
    step = column_step
    for c, s, d, a, ca, sa in zip(ct, st, dv, tab.a, tab.ca, tab.sa):
        x0, y0, z0, p0 = step(x0, y0, z0, p0, c, s, d, a, ca, sa, modified)
        x1, y1, z1, p1 = step(x1, y1, z1, p1, c, s, d, a, ca, sa, modified)
        x2, y2, z2, p2 = step(x2, y2, z2, p2, c, s, d, a, ca, sa, modified)
        if frames is not None:
            frames.append((x0, x1, x2, y0, y1, y2, z0, z1, z2, p0, p1, p2))
    return (x0, x1, x2, y0, y1, y2, z0, z1, z2, p0, p1, p2)


def _times_tool_py(cols: _Columns, plan: list[list[float] | None]) -> list[list[float]]:
    """(T · tool) as nested lists (4, 4), T given by its 12 column floats; same operations as :func:`_store`."""
    x0, x1, x2, y0, y1, y2, z0, z1, z2, p0, p1, p2 = cols
    out = [x0, x1, x2, y0, y1, y2, z0, z1, z2, p0, p1, p2]
    for j, coef in enumerate(plan):
        if coef is None:
            continue
        a, b, c = coef
        r0 = x0 * a + y0 * b + z0 * c
        r1 = x1 * a + y1 * b + z1 * c
        r2 = x2 * a + y2 * b + z2 * c
        if j == 3:
            r0, r1, r2 = r0 + p0, r1 + p1, r2 + p2
        out[3 * j : 3 * j + 3] = (r0, r1, r2)
    return _matrix_py(out)


def _matrix_py(cols: Sequence[float]) -> list[list[float]]:
    """12 column floats -> the 4x4 matrix as nested lists."""
    x0, x1, x2, y0, y1, y2, z0, z1, z2, p0, p1, p2 = cols
    return [[x0, y0, z0, p0], [x1, y1, z1, p1], [x2, y2, z2, p2], [0.0, 0.0, 0.0, 1.0]]


# ---------------------------------------------------------------------------
# Batch: numpy over (3, B) column arrays.
# ---------------------------------------------------------------------------


def _store(cols: tuple[FloatArray, ...], plan: list[list[float] | None] | None, out: FloatArray, scratch: FloatArray) -> None:
    """out (B, 4, 4) <- T · tool (or T when ``plan`` is None), T given by its column arrays, each (3, B).

    ``plan`` is :func:`_tool_plan` of the tool; ``scratch`` is (3, 4, B). The
    operations are those of :func:`_times_tool_py`.
    """
    x, y, z, p = cols
    for j in range(4):
        dst = scratch[:, j, :]
        coef = None if plan is None else plan[j]
        if coef is None:
            dst[...] = cols[j]
            continue
        a, b, c = coef
        np.multiply(x, a, out=dst)
        dst += y * b
        dst += z * c
        if j == 3:
            dst += p
    out[:, :3, :] = scratch.transpose(2, 0, 1)
    out[:, 3, :3] = 0.0
    out[:, 3, 3] = 1.0


def _chain_block(tab: _Table, qT: FloatArray,
                 record: Callable[[int, tuple[FloatArray, ...]], None] | None = None) -> tuple[FloatArray, ...]:
    """T = base · A_1 ⋯ A_N over a block of joint vectors qT (N, B) -> its columns x, y, z, p, each (3, B).

    :func:`column_step` once per joint on the (3, B) column arrays (updated in
    place); ``record(i, (x, y, z, p))`` sees every frame i = 0..N.
    """
    B = qT.shape[1]
    ct, st, dvar = tab.trig(qT)
    b = tab.base_array
    x, y, z, p = (np.repeat(b[:3, j : j + 1], B, axis=1) for j in range(4))
    if record is not None:
        record(0, (x, y, z, p))
    modified = tab.modified
    for i in range(tab.n):
        if tab.prismatic[i]:
            c, s, d = tab.ct0[i], tab.st0[i], dvar[i]  # θ is constant for a prismatic joint
        else:
            c, s, d = ct[i], st[i], tab.d_list[i]
        x, y, z, p = column_step(x, y, z, p, c, s, d, tab.a[i], tab.ca[i], tab.sa[i], modified)
        if record is not None:
            record(i + 1, (x, y, z, p))
    return x, y, z, p


def _fk_batch(dh: DHTable, q: FloatArray) -> FloatArray:
    B = q.shape[0]
    out = np.empty((B, 4, 4))
    if B == 0:
        return out
    tab = _table(dh)
    scratch = np.empty((3, 4, min(B, BLOCK)))
    for start in range(0, B, BLOCK):
        stop = min(start + BLOCK, B)
        cols = _chain_block(tab, np.ascontiguousarray(q[start:stop].T))
        _store(cols, tab.tool_plan, out[start:stop], scratch[:, :, : stop - start])
    return out


def _frames_batch(dh: DHTable, q: FloatArray) -> FloatArray:
    B, N = q.shape
    frames = np.empty((B, N + 2, 4, 4))
    if B == 0:
        return frames
    tab = _table(dh)
    scratch0 = np.empty((3, 4, min(B, BLOCK)))
    for start in range(0, B, BLOCK):
        stop = min(start + BLOCK, B)
        scratch = scratch0[:, :, : stop - start]

        def record(i: int, cols: tuple[FloatArray, ...], start: int = start, stop: int = stop,
                   scratch: FloatArray = scratch) -> None:
            _store(cols, None, frames[start:stop, i], scratch)

        cols = _chain_block(tab, np.ascontiguousarray(q[start:stop].T), record)
        _store(cols, tab.tool_plan, frames[start:stop, N + 1], scratch)
    return frames


# ---------------------------------------------------------------------------
# Public API.
# ---------------------------------------------------------------------------


def dh_frames(dh: DHTable, q: ArrayLike) -> FloatArray:
    """Every DH frame in the world frame.

    Parameters
    ----------
    dh
        Standard or modified table.
    q
        (N,) or a batch (B, N): radians for revolute, metres for prismatic joints.

    Returns
    -------
    (N + 2, 4, 4) or (B, N + 2, 4, 4)
        ``world_T_dh_i`` for i = 0..N (frame 0 is ``base``), then ``world_T_tool``.
    """
    q = check_q(dh, q)
    if q.ndim == 2 and q.shape[0] != 1:
        return _frames_batch(dh, q)
    tab = _table(dh)
    cols: list[_Columns] = []
    last = _chain_py(tab, q.reshape(-1), cols)
    frames = np.array([_matrix_py(c) for c in cols] + [_times_tool_py(last, tab.tool_plan)])
    return frames if q.ndim == 1 else frames[None]


def fk(dh: DHTable, q: ArrayLike) -> FloatArray:
    """world_T_tool at q from the DH table.

    Parameters
    ----------
    dh
        Standard or modified table.
    q
        (N,) or a batch (B, N): radians for revolute, metres for prismatic joints.

    Returns
    -------
    (4, 4) or (B, 4, 4)
        A new array. The batch is evaluated with vectorized numpy operations
        over the whole block of poses (no Python loop over the batch); a single
        vector with Python floats. Both give the product
        ``base · A_1 ⋯ A_N · tool`` of :func:`link_matrices`.
    """
    q = check_q(dh, q)
    if q.ndim == 2 and q.shape[0] != 1:
        return _fk_batch(dh, q)
    tab = _table(dh)
    T = np.array(_times_tool_py(_chain_py(tab, q.reshape(-1)), tab.tool_plan))
    return T if q.ndim == 1 else T[None]
