"""Helpers the tests share that need neither click nor pytest: random joint values inside an arm's limits."""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def joint_limits(source: Any) -> np.ndarray:
    """The (N, 2) joint limits (rad / m) of an arm or assembly (its chain's), a chain or DH table
    (``.limits``), or the limits themselves (an (N, 2) array or list)."""
    if hasattr(source, "chain"):  # an arm (its attribute) or an assembly (its method)
        source = source.chain() if callable(source.chain) else source.chain
    limits = np.asarray(getattr(source, "limits", source), dtype=float)
    if limits.ndim != 2 or limits.shape[1] != 2:
        raise ValueError(f"expected (N, 2) joint limits, got shape {limits.shape}")
    return limits


def random_q(source: Any, count: int | None = None, seed: int | np.random.Generator = 0, *, inner: float = 1.0) -> np.ndarray:
    """Joint values uniform inside the limits: (count, N), or (N,) when ``count`` is None (rad / m).

    Parameters
    ----------
    source
        An arm, a chain, a DH table or (N, 2) limits (see :func:`joint_limits`). A side without a
        limit (±inf) is ±π.
    count
        Number of joint vectors; None: one vector (N,).
    seed
        A seed, or a ``numpy.random.Generator`` to draw from (it advances).
    inner
        The middle part of each range to draw from (0.8: the middle 80 %, clear of the limits).
    """
    limits = joint_limits(source)
    lo = np.where(np.isfinite(limits[:, 0]), limits[:, 0], -math.pi)
    hi = np.where(np.isfinite(limits[:, 1]), limits[:, 1], math.pi)
    if inner != 1.0:
        mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo) * inner
        lo, hi = mid - half, mid + half
    size = limits.shape[0] if count is None else (count, limits.shape[0])
    return np.random.default_rng(seed).uniform(lo, hi, size=size)
