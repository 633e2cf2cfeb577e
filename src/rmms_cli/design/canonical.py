"""The generated DH table as the canonical form of an arm, and the deduplication of candidates.

Many sequences are one arm: a link moved across a roll joint leaves every joint
axis where it was; a twist σ on a module right after a roll joint turns the rest
of the arm about that joint's axis, which is the same as starting the roll joint
elsewhere in its range. Two sequences are folded into one arm when their
*canonical forms* agree. The canonical form is the DH table generated from the
geometry of the joint axes (:func:`rmms_cli.dh.generation.generate_dh`), with
the two choices the DH convention leaves open normalized away:

1. **The sign of x_i where two axes intersect** (a_i = 0). x_i = ±(z_{i−1} × z_i)
   are both valid; the generator picks the one closest to x_{i−1}. Here the one
   with α_i ∈ (0, π) is taken: ``A_i · Rot(z, π)`` is ``(θ_i + π, d_i, 0, −α_i)``
   and ``Rot(z, −π) · A_{i+1}`` is ``(θ_{i+1} − π, ...)``, so the FK is unchanged.
2. **The zero of each joint variable.** A revolute row's θ_i = q_i + β_i is the
   joint variable; its offset β_i is folded into the joint's window of θ values,
   ``[lo + β_i, hi + β_i]`` (mod 2π). A window of a full turn or more (or no
   limits) has no start at all. For a prismatic joint, d_i = q_i + d_offset.

What is left, the form compared, is: the joint types, the base transform
(world → DH frame 0, which the generator derives from the first axis alone), for
every row but the last ``d_i, a_i, α_i`` and the window (revolute) or ``θ_i, a_i,
α_i`` and the window of d (prismatic), and for the last row its window and the
constant transform from the joint to the tool point (``Tz(d_N) Tx(a_N) Rx(α_N) ·
tool``; ``Rz(θ_N) Tx(a_N) Rx(α_N) · tool`` for a prismatic joint). Two arms with
equal forms have the same FK for every q up to the shift of each joint variable
by the difference of the offsets (:attr:`CanonicalArm.offsets`), and the same
joint ranges: they reach the same poses in the same ways (tested:
``tests/design/test_canonical.py``).

Values are compared after rounding to 1e-9 (lengths relative to the catalog's
largest module, angles as cos and sin); the rounded values are hashed into a
16-byte digest. Two candidates that differ only in the last bits of a value
agree; a value that falls just on a rounding boundary could keep two copies of
one arm apart (a missed fold, never a wrong one), which the round numbers of
real catalogs make very unlikely.

Not folded: a joint mounted with its axis reversed (the joint variable changes
sign; the same arm only when its limits are symmetric), and two joints on one
axis line (degenerate arms).
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass

import numpy as np

from rmms_cli.dh.table import DHTable
from rmms_cli.modular.assembly import ModularChain
from rmms_cli.spatial import se3
from rmms_cli.typing import FloatArray

#: Resolution of the canonical form: lengths relative to the catalog's largest module, and radians.
RESOLUTION = 1e-9
#: A revolute window at least this wide (rad) is a full turn: its start does not matter.
FULL_TURN = 2.0 * math.pi - 1e-9


@dataclass(frozen=True)
class CanonicalArm:
    """The canonical form of an arm.

    Attributes
    ----------
    digest
        16 bytes; equal digests mean one arm.
    offsets
        (N,) what is added to each joint value q_i to get the canonical joint
        variable: the normalized β_i (rad) of a revolute joint, the d offset (m)
        of a prismatic one. Arms with one digest satisfy
        ``FK_A(q) = FK_B(q + offsets_A − offsets_B)`` (revolute values mod 2π).
    values
        The rounded numbers that were hashed (for tests and debugging).
    """

    digest: bytes
    offsets: FloatArray
    values: np.ndarray


def _normalized_rows(dh: DHTable) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """θ, d, a, α with x_i of every intersecting row chosen so that α_i ∈ (0, π) (step 1 of the docstring)."""
    theta, d, a, alpha = (np.array(x, dtype=float) for x in (dh.theta, dh.d, dh.a, dh.alpha))
    for i in range(dh.n_joints - 1):
        if a[i] == 0.0 and -math.pi + 1e-12 < alpha[i] < -1e-12:
            alpha[i] = -alpha[i]
            theta[i] += math.pi
            theta[i + 1] -= math.pi
    return theta, d, a, alpha


def _window(lo: float, hi: float, offset: float, revolute: bool) -> list[float]:
    if revolute:
        width = hi - lo
        if not math.isfinite(width) or width >= FULL_TURN:
            return [1.0, 0.0, 0.0, 0.0]
        start = lo + offset
        return [0.0, math.cos(start), math.sin(start), width]
    return [0.0, lo + offset, hi + offset, 0.0]


def canonical_form(dh: DHTable, length_unit: float) -> CanonicalArm:
    """The canonical form of an arm from its generated DH table (see the module docstring).

    Parameters
    ----------
    dh
        The table :func:`rmms_cli.dh.generation.generate_dh` generated for the arm (standard DH, SI).
    length_unit
        Lengths are compared relative to this (m): the catalog's largest module.
    """
    if dh.convention != "standard":
        raise ValueError("the canonical form is defined on the standard DH table")
    n = dh.n_joints
    theta, d, a, alpha = _normalized_rows(dh)
    L = float(length_unit)
    vals: list[float] = [float(n), *(1.0 if p else 0.0 for p in dh.prismatic)]
    vals += [*dh.base[:3, :3].ravel(), *(dh.base[:3, 3] / L)]
    offsets = np.where(dh.prismatic, d, theta)
    for i in range(n):
        lo, hi = (float(x) for x in dh.limits[i])
        revolute = not bool(dh.prismatic[i])
        if revolute:
            lo_s, hi_s = lo, hi
        else:
            lo_s, hi_s = lo / L, hi / L
        window = _window(lo_s, hi_s, theta[i] if revolute else d[i] / L, revolute)
        if i < n - 1:
            if revolute:
                vals += [d[i] / L, a[i] / L, math.cos(alpha[i]), math.sin(alpha[i]), *window]
            else:
                vals += [math.cos(theta[i]), math.sin(theta[i]), a[i] / L, math.cos(alpha[i]), math.sin(alpha[i]), *window]
        else:
            if revolute:
                M = se3.trans(0.0, 0.0, d[i]) @ se3.trans(a[i], 0.0, 0.0) @ se3.rot("x", alpha[i]) @ dh.tool
            else:
                M = se3.rot("z", theta[i]) @ se3.trans(a[i], 0.0, 0.0) @ se3.rot("x", alpha[i]) @ dh.tool
            vals += [*window, *M[:3, :3].ravel(), *(M[:3, 3] / L)]
    q = np.round(np.asarray(vals, dtype=float) / RESOLUTION)
    q = q.astype(np.int64) + 0  # -0 -> 0
    return CanonicalArm(digest=hashlib.blake2b(q.tobytes(), digest_size=16).digest(), offsets=offsets, values=q)


def line_key(chain: ModularChain, length_unit: float) -> bytes:
    """A key of what DH generation reads from a chain: the joint axis lines at q = 0, the tool pose, the limits.

    :func:`rmms_cli.dh.generation.generate_dh` is a function of the axis lines (not of
    where on its line each joint origin sits), the tool pose, the joint types and limits,
    and the arm's size (for its tolerances). Sequences with equal line keys therefore
    have equal DH tables (to rounding), so the table is generated once per line key:
    a cache in front of the generator, not a second canonical form.
    """
    W = chain.joint_frames_home()
    z = W[:, :3, 2]
    p = W[:, :3, 3]
    closest = p - np.sum(p * z, axis=1, keepdims=True) * z
    tool = W[-1] @ chain.segments[-1]
    L = float(length_unit)
    lim = np.where(chain.prismatic[:, None], chain.limits / L, chain.limits)
    lim = np.where(np.isfinite(lim), lim, 1e9)
    parts = np.concatenate(
        [z.ravel(), closest.ravel() / L, tool[:3, :3].ravel(), tool[:3, 3] / L, lim.ravel(), chain.prismatic.astype(float)]
    )
    q = np.round(parts / RESOLUTION).astype(np.int64) + 0
    size = np.array([round(chain.length_scale() / L, 6)])
    return hashlib.blake2b(q.tobytes() + size.tobytes(), digest_size=16).digest()
