"""Branches and their 2π copies: which exact solutions are one, and where each lands inside the joint limits.

A revolute joint's value and that value plus any multiple of 2π put the tool in the same place.
The closed form gives one joint vector per *branch* of its subproblems; inside the joint limits
each branch has ``Π_j count_j`` copies, ``count_j`` the number of 2π multiples of joint j that
fit its window (one for a prismatic joint and a joint without limits). A ±360° window holds two
copies of most values, and an arm with several turns of travel on each joint has thousands.

* :func:`distinct`: two exact solutions of a target are one branch when their joint values agree
  modulo 2π within :data:`BRANCH_TOL` (rad; prismatic values scaled by the arm's size);
* :func:`nearest_copies`: each branch once, at the copy inside the limits nearest to a
  reference (the start ``q0``, home when None), with the per-joint counts of its copies: the
  squared distance is a sum over joints, so the nearest copy is each joint's nearest multiple;
* :func:`copies` the number of copies of a branch as an exact Python integer (a product of
  per-joint counts overflows 64-bit integers for wide limits, and is never needed as an array);
* :func:`expand`: every copy (``--all-turns``), vectorized over the rows of each pattern of counts.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from rmms_cli.typing import FloatArray

#: Two solutions within this of each other modulo 2π (rad; prismatic: scaled length) are one branch.
BRANCH_TOL = 1e-9
TWO_PI = 2.0 * math.pi


def wrapped_difference(a: FloatArray, b: FloatArray, prismatic: NDArray[np.bool_], scale: float) -> FloatArray:
    """``a - b`` (..., N) with revolute differences wrapped into [-π, π) and prismatic ones divided by scale."""
    diff = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    return np.where(prismatic, diff / scale, np.remainder(diff + math.pi, TWO_PI) - math.pi)


def distinct(Q: FloatArray, keep: NDArray[np.bool_], prismatic: NDArray[np.bool_], scale: float) -> NDArray[np.bool_]:
    """Which candidates are a branch of their own: ``keep`` without the repeats of an earlier kept candidate.

    Parameters
    ----------
    Q
        (B, K, N) the candidates of B targets (rad / m).
    keep
        (B, K) the candidates that count (the exact ones).
    prismatic
        (N,) prismatic joints; their differences are divided by ``scale`` (m).

    Returns
    -------
    (B, K) bool
        ``keep``, where a candidate that agrees with a kept candidate of a lower index within
        :data:`BRANCH_TOL` in every joint (revolute modulo 2π) is False.
    """
    out = np.array(keep, dtype=bool, copy=True)
    B, K, N = Q.shape
    if K < 2 or B == 0:
        return out
    # A fingerprint per candidate, 2π-periodic in each revolute joint and Lipschitz with constant w_j (sin: 1;
    # prismatic: 1 / scale): candidates within BRANCH_TOL in every joint have fingerprints within BRANCH_TOL Σw
    # (plus rounding), so only pairs that close are compared joint by joint (a close pair that is not one branch
    # costs that comparison, nothing more).
    rev = ~np.asarray(prismatic, dtype=bool)
    w = 1.0 + np.arange(N) / (N + math.pi)
    F = np.sin(Q) @ np.where(rev, w, 0.0) + Q @ np.where(rev, 0.0, w / scale)
    bound = BRANCH_TOL * float(w.sum()) * (1.0 + 1e-6) + 1e-13 * (float(w.sum()) + float(np.abs(F).max(initial=0.0)))
    for k in range(1, K):
        near = (np.abs(F[:, :k] - F[:, k:k + 1]) <= bound) & out[:, :k] & out[:, k:k + 1]
        if not near.any():
            continue
        b, j = np.nonzero(near)
        same = np.all(np.abs(wrapped_difference(Q[b, j], Q[b, k], prismatic, scale)) <= BRANCH_TOL, axis=-1)
        out[b[same], k] = False
    return out


def windows(Q: FloatArray, lo: FloatArray, hi: FloatArray, revolute_bounded: NDArray[np.bool_],
            prismatic: NDArray[np.bool_], slack: FloatArray) -> tuple[FloatArray, FloatArray, np.ndarray]:
    """The 2π multiples of each joint value that fit its window.

    Parameters
    ----------
    Q
        (M, N) joint vectors (rad / m).
    lo, hi
        (N,) joint limits (rad / m).
    revolute_bounded
        (N,) revolute joints with finite limits (the others have one copy).
    prismatic
        (N,) prismatic joints: one copy when inside the limits, none outside.
    slack
        (N,) how far outside a limit a value still counts as on it (rad / m).

    Returns
    -------
    kmin, kmax, count
        (M, N) the lowest and highest multiple k with ``Q + 2π k`` inside (0 where the joint is
        not a bounded revolute), and ``count = kmax - kmin + 1`` (int64, 0 when none fits).
    """
    bnd = np.asarray(revolute_bounded, dtype=bool)
    lo_s = np.where(bnd | prismatic, lo - slack, 0.0)  # (whole rows: masked copies of columns cost more than the arithmetic)
    hi_s = np.where(bnd | prismatic, hi + slack, 0.0)
    kmin = np.where(bnd, np.ceil((lo_s - Q) / TWO_PI), 0.0)
    kmax = np.where(bnd, np.floor((hi_s - Q) / TWO_PI), 0.0)
    fits = np.where(prismatic, (Q >= lo_s) & (Q <= hi_s), 1.0)
    count = np.where(bnd, np.maximum(kmax - kmin + 1.0, 0.0), fits).astype(np.int64)
    return kmin, kmax, count


def nearest_copies(Q: FloatArray, ref: FloatArray | None, kmin: FloatArray, kmax: FloatArray,
                   revolute_free: NDArray[np.bool_]) -> FloatArray:
    """Each row of Q moved by 2π multiples to the copy inside its windows nearest to ref.

    Parameters
    ----------
    Q
        (M, N) joint vectors (rad / m), each with at least one copy inside the limits.
    ref
        (N,) or (M, N) the reference (rad / m), zeros when None.
    kmin, kmax
        (M, N) of :func:`windows`.
    revolute_free
        (N,) revolute joints without limits: moved to within π of ref.

    Returns
    -------
    (M, N)
        Per bounded revolute joint ``Q + 2π k`` with k the multiple nearest to ``(ref - Q) / 2π``
        clipped to ``[kmin, kmax]`` (the squared distance to ref is a sum over joints, so this
        is the copy nearest to ref); unbounded revolute joints ``Q + 2π round((ref - Q) / 2π)``;
        prismatic joints unchanged. Not yet clipped to the limits.
    """
    r = np.zeros(Q.shape[1]) if ref is None else np.asarray(ref, dtype=float)
    nearest = np.rint((r - Q) / TWO_PI)
    k = np.clip(nearest, kmin, kmax)
    k[:, revolute_free] = nearest[:, revolute_free]
    return Q + TWO_PI * k


def copies(count: np.ndarray) -> list[int]:
    """The number of copies of each row (M, N) of per-joint counts: exact Python integers (no overflow)."""
    return [math.prod(row) for row in np.asarray(count, dtype=np.int64).tolist()]


def copy_offsets(pattern: tuple) -> FloatArray:
    """The 2π multiples that make the copies of one joint vector: (Π pattern, N) (rad).

    ``pattern[j]`` copies of joint j fit its window; copy r adds ``2π digit_j(r)`` to joint j, the
    digits of r in the mixed radix ``pattern`` (the first joint varying fastest).
    """
    radix = np.array(pattern, dtype=np.int64)
    stride = np.cumprod(radix) // radix  # Π_{i<j} pattern_i
    return np.asarray(TWO_PI * ((np.arange(int(np.prod(radix)))[:, None] // stride) % radix), dtype=float)


def expand(base: FloatArray, count: np.ndarray) -> tuple[FloatArray, np.ndarray]:
    """Every 2π copy of joint vectors inside their windows, vectorized over the rows of each pattern.

    Parameters
    ----------
    base
        (M, N) joint vectors, each revolute value the lowest of its copies inside its window (rad).
    count
        (M, N) how many copies of each value fit (≥ 1; 1 for prismatic and unlimited joints); the
        caller has bounded the total (:func:`copies`).

    Returns
    -------
    Q, src
        (C, N) the copies, ``C = Σ_m Π_j count[m, j]``, grouped by row of base (src (C,) says
        which), the copies of row m being ``base[m] + copy_offsets(count[m])``.
    """
    M, N = base.shape
    reps = np.array(copies(count), dtype=np.int64) if M else np.zeros(0, dtype=np.int64)
    starts = np.cumsum(reps) - reps
    Q = np.empty((int(reps.sum()), N))
    src = np.repeat(np.arange(M), reps)
    patterns: dict[tuple, list[int]] = {}
    for m, row in enumerate(count.tolist()):  # the distinct patterns of counts (a few), vectorized over rows
        patterns.setdefault(tuple(row), []).append(m)
    for pattern, members in patterns.items():
        rows = np.array(members)
        off = copy_offsets(pattern)
        at = (starts[rows][:, None] + np.arange(off.shape[0])).ravel()
        Q[at] = (base[rows][:, None, :] + off[None]).reshape(-1, N)
    return Q, src
