"""The gravity torque of a batch, compiled by numba (the ``fast`` extra): :func:`gravity_torque_compiled`.

This module imports numba; nothing imports it unless it is asked for. It runs the same steps as
:func:`rmms_cli.dynamics.rnea.gravity_torque`, in the same order, one configuration at a time
instead of one operation over the whole batch (so that nothing leaves the CPU's registers and
cache):

* the DH frames by :func:`rmms_cli.kinematics.fk.column_step` (the FK recurrence of every other
  path, compiled here), recording the axis (z, p) of each joint and the world CoM of each link,
  ``c = x c_x + y c_y + z c_z + p``;
* the static wrenches ``f_i = −m_i g`` and ``c_i × f_i``, summed from the last link down, and
  projected on the joint's motion axis ``(z, p × z)`` (revolute) or ``(0, z)`` (prismatic).

The one difference in arithmetic is cos and sin (the C library's here, numpy's there): the two
agree to a few units in the last place (tested in ``tests/dynamics/test_compiled.py``). Compiled on
first use in each process (about a second), without numba's disk cache: the kernel spans two
source files (this one and :mod:`rmms_cli.kinematics.fk`) and numba's cache would only see this one.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numba
import numpy as np
from numpy.typing import ArrayLike

from rmms_cli.dh.table import DHTable
from rmms_cli.dynamics.inertial import Inertial
from rmms_cli.dynamics.rnea import GRAVITY, _gravity, _links
from rmms_cli.kinematics.fk import check_q, column_step
from rmms_cli.typing import FloatArray

_step = numba.njit(inline="always")(column_step)


@numba.njit(nogil=True, cache=False)
def _gravity_kernel(
    Q: FloatArray,
    theta: FloatArray,
    d: FloatArray,
    a: FloatArray,
    ca: FloatArray,
    sa: FloatArray,
    prismatic: np.ndarray,
    modified: bool,
    base: FloatArray,
    mass: FloatArray,
    com: FloatArray,
    g: FloatArray,
    out: FloatArray,
) -> None:  # pragma: no cover - compiled (its Python source runs in the tests as the reference of itself)
    """τ_g for every row of Q (B, N) into out (B, N); base is (4, 4), com (N, 3), g (3,)."""
    B, n = Q.shape
    axes = np.empty((n, 6))  # z and p of each joint axis
    coms = np.empty((n, 3))
    for b in range(B):
        x0, x1, x2 = base[0, 0], base[1, 0], base[2, 0]
        y0, y1, y2 = base[0, 1], base[1, 1], base[2, 1]
        z0, z1, z2 = base[0, 2], base[1, 2], base[2, 2]
        p0, p1, p2 = base[0, 3], base[1, 3], base[2, 3]
        for i in range(n):
            if prismatic[i]:
                th, di = theta[i], d[i] + Q[b, i]
            else:
                th, di = Q[b, i] + theta[i], d[i]
            c, s = math.cos(th), math.sin(th)
            if not modified:  # the axis of joint i is z of frame i-1
                axes[i, 0], axes[i, 1], axes[i, 2], axes[i, 3], axes[i, 4], axes[i, 5] = z0, z1, z2, p0, p1, p2
            x0, y0, z0, p0 = _step(x0, y0, z0, p0, c, s, di, a[i], ca[i], sa[i], modified)
            x1, y1, z1, p1 = _step(x1, y1, z1, p1, c, s, di, a[i], ca[i], sa[i], modified)
            x2, y2, z2, p2 = _step(x2, y2, z2, p2, c, s, di, a[i], ca[i], sa[i], modified)
            if modified:  # ... of frame i
                axes[i, 0], axes[i, 1], axes[i, 2], axes[i, 3], axes[i, 4], axes[i, 5] = z0, z1, z2, p0, p1, p2
            cx, cy, cz = com[i, 0], com[i, 1], com[i, 2]
            coms[i, 0] = x0 * cx + y0 * cy + z0 * cz + p0
            coms[i, 1] = x1 * cx + y1 * cy + z1 * cz + p1
            coms[i, 2] = x2 * cx + y2 * cy + z2 * cz + p2
        f0 = f1 = f2 = 0.0  # the wrench through joint i, at the world origin
        t0 = t1 = t2 = 0.0
        for i in range(n - 1, -1, -1):
            m = -mass[i]
            h0, h1, h2 = m * g[0], m * g[1], m * g[2]
            c0, c1, c2 = coms[i, 0], coms[i, 1], coms[i, 2]
            f0, f1, f2 = h0 + f0, h1 + f1, h2 + f2
            t0, t1, t2 = (c1 * h2 - c2 * h1) + t0, (c2 * h0 - c0 * h2) + t1, (c0 * h1 - c1 * h0) + t2
            w0, w1, w2 = axes[i, 0], axes[i, 1], axes[i, 2]
            if prismatic[i]:
                out[b, i] = (0.0 * t0 + 0.0 * t1 + 0.0 * t2) + (w0 * f0 + w1 * f1 + w2 * f2)
            else:
                q0, q1, q2 = axes[i, 3], axes[i, 4], axes[i, 5]
                v0, v1, v2 = q1 * w2 - q2 * w1, q2 * w0 - q0 * w2, q0 * w1 - q1 * w0
                out[b, i] = (w0 * t0 + w1 * t1 + w2 * t2) + (v0 * f0 + v1 * f1 + v2 * f2)


def gravity_torque_compiled(dh: DHTable, links: Sequence[Inertial], q: ArrayLike, gravity: ArrayLike = GRAVITY) -> FloatArray:
    """:func:`rmms_cli.dynamics.rnea.gravity_torque`, compiled: the same arguments and result.

    Parameters
    ----------
    dh
        Standard or modified DH table; frame 0 is ``dh.base`` in the world.
    links
        N + 1 inertials, link i in DH frame i (entry 0, the base, is ignored).
    q
        (N,) or (B, N): rad or m.
    gravity
        (3,) m/s² in the world frame.

    Returns
    -------
    (N,) or (B, N)
        N·m or N: what each joint must apply to hold the arm.

    Raises
    ------
    ValueError
        As :func:`~rmms_cli.dynamics.rnea.gravity_torque`.
    """
    q = check_q(dh, q)
    n = dh.n_joints
    Q = np.ascontiguousarray(q.reshape(-1, n))
    g = _gravity(gravity)
    m, com, _ = _links(links, n)
    out = np.empty(Q.shape)
    _gravity_kernel(
        Q,
        np.ascontiguousarray(dh.theta),
        np.ascontiguousarray(dh.d),
        np.ascontiguousarray(dh.a),
        np.cos(dh.alpha),
        np.sin(dh.alpha),
        np.ascontiguousarray(dh.prismatic),
        dh.convention == "modified",
        np.ascontiguousarray(dh.base),
        np.ascontiguousarray(m[:, 0]),
        np.ascontiguousarray(com[:, :, 0].T),
        g,
        out,
    )
    return out.reshape(q.shape)
