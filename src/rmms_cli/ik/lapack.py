"""numpy/LAPACK twins of the kernel's small linear algebra, for the plain-Python build (and LAPACK for the vectorized solver).

In plain Python, the kernel's own loops over the normal matrix, the Cholesky
factor and the Jacobi SVD (:mod:`rmms_cli.ik.kernel_linalg`) would dominate
the time of an iteration; these functions compute the same things with one
LAPACK call each and have the same signatures and the same rules (the
Cholesky path and its test, λ from :func:`rmms_cli.ik.kernel_linalg.lam_of`,
the SVD path with the rank cut-off, the free columns of the active set). The
tests compare them with the kernel's loops on the same inputs.

This is the one module that uses numpy's private gufuncs
(``numpy.linalg._umath_linalg``: ``np.linalg.cholesky`` and
``np.linalg.solve`` without their per-call checks, about 3 µs each); when
they are missing (another numpy layout) it falls back to the public
functions, with the same results (tested by forcing the fallback).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, cast

import numpy as np

from rmms_cli.ik.kernel_linalg import MODE_FIXED, lam_of
from rmms_cli.ik.options import CHOL_RCOND, CHOL_SHIFT, RCOND, SINGULAR_RCOND
from rmms_cli.typing import FloatArray

_EYE = [np.eye(k) for k in range(7)]  # K = min(M, N) ≤ 6


def _public_cholesky(A: FloatArray) -> FloatArray:
    """Lower Cholesky factors of A (..., K, K) by ``np.linalg.cholesky``; a matrix that is not positive definite gives NaN."""
    try:
        return cast(FloatArray, np.linalg.cholesky(A))
    except np.linalg.LinAlgError:
        if A.ndim == 2:
            return np.full(A.shape, np.nan)
        out = np.empty(A.shape)
        for k in range(A.shape[0]):
            out[k] = _public_cholesky(A[k])
        return out


def _private_cholesky(gufunc: Callable) -> Callable:
    def cholesky(A: FloatArray) -> FloatArray:
        with np.errstate(invalid="ignore"):
            return gufunc(A)

    return cholesky




def _public_solve_stack(A: FloatArray, b: FloatArray) -> FloatArray:
    """x (..., K) with A x = b for A (..., K, K) and b (..., K), by ``np.linalg.solve`` (b as column vectors)."""
    return cast(FloatArray, np.linalg.solve(A, b[..., None])[..., 0])


def _public_solve(A: FloatArray, b: FloatArray) -> FloatArray:
    """x (K,) with A x = b for one A (K, K) and b (K,), by ``np.linalg.solve``."""
    return cast(FloatArray, np.linalg.solve(A, b))


def _private_solve_stack(gufunc: Callable) -> Callable:
    def solve_stack(A: FloatArray, b: FloatArray) -> FloatArray:
        with np.errstate(invalid="ignore"):
            return gufunc(A, b)

    return solve_stack


def select(private: bool = True) -> str:
    """Use numpy's private gufuncs (when they exist and ``private``) or the public functions; returns which."""
    global cholesky_lower, cholesky_one, solve_vector, solve_stack
    umath: Any = None
    if private:
        try:
            from numpy.linalg import _umath_linalg

            _umath_linalg.cholesky_lo, _umath_linalg.solve1  # noqa: B018 - both must exist
            umath = _umath_linalg
        except (ImportError, AttributeError):  # pragma: no cover - another numpy layout
            umath = None
    if umath is None:
        cholesky_lower = cholesky_one = _public_cholesky
        solve_vector = _public_solve
        solve_stack = _public_solve_stack
        return "public"
    cholesky_lower, cholesky_one, solve_vector = _private_cholesky(umath.cholesky_lo), umath.cholesky_lo, umath.solve1
    solve_stack = _private_solve_stack(umath.solve1)
    return "private"


cholesky_lower: Callable[[FloatArray], FloatArray]
#: The factor of one shifted normal matrix (positive definite unless J holds NaN, which the kernel never makes).
cholesky_one: Callable[[FloatArray], FloatArray]
solve_vector: Callable[[FloatArray, FloatArray], FloatArray]
#: x (S, K) with A x = b for stacks A (S, K, K) and b (S, K) (LU; positive definite A in the solver).
solve_stack: Callable[[FloatArray, FloatArray], FloatArray]
API = select()


def svd_step_1(Jr: FloatArray, e: FloatArray, lam_rule: tuple) -> tuple[FloatArray, float, float, bool]:
    """The SVD path of :func:`direction` for one J (m, n): (dq, ω, λ, exactly singular)."""
    U, S, Vt = np.linalg.svd(Jr, full_matrices=False)
    s = S.tolist()
    omega = math.prod(s)
    lam = lam_of(omega, *lam_rule)
    keep = S > RCOND * s[0]
    g = np.where(keep, S / np.where(keep, S * S + lam, 1.0), 0.0)
    return ((g * (e @ U)) @ Vt), omega, lam, s[-1] <= SINGULAR_RCOND * s[0]


def direction(Jt, m, n, e, mode, fixed, omega_prev, lambda0, mu, A, L, b, y, dq):
    """:func:`rmms_cli.ik.kernel_linalg.direction` with LAPACK (the work buffers A, L, b, y are not used)."""
    Jr = np.array(Jt if len(Jt) == n else Jt[:n], dtype=float).T
    ev = np.array(e, dtype=float)
    N = Jr @ Jr.T if m <= n else Jr.T @ Jr
    K = N.shape[0]
    dmax = max(N.diagonal().tolist())
    N += (CHOL_SHIFT * dmax) * _EYE[K]
    # The shift makes N positive definite unless J is 0 (then the kernel's Cholesky fails too): not factorised, so
    # that numpy warns of no failure (on the user's terminal).
    piv = cholesky_one(N).diagonal().tolist() if dmax > 0.0 else [math.nan]
    smallest = min(piv)
    if smallest * smallest > CHOL_RCOND * dmax:  # False for NaN (not positive definite)
        omega = math.prod(piv)
        lam = lam_of(omega, mode, fixed, omega_prev, lambda0, mu)
        if lam > 0.0:
            N += lam * _EYE[K]
        x = solve_vector(N, ev) @ Jr if m <= n else solve_vector(N, ev @ Jr)
        dq[:] = x.tolist()
        return omega, lam, False
    x, omega, lam, singular = svd_step_1(Jr, ev, (mode, fixed, omega_prev, lambda0, mu))
    dq[:] = x.tolist()
    return omega, lam, singular


def free_direction(Jt, m, n, e, blocked, n_free, lam, la, dq):
    """:func:`rmms_cli.ik.kernel_linalg.free_direction` with LAPACK: the fixed λ on the free columns of J."""
    free = [j for j in range(n) if not blocked[j]]
    for j in range(n):
        dq[j] = 0.0
    if not free:
        return
    sub = [0.0] * n_free
    direction([Jt[j] for j in free], m, n_free, e, MODE_FIXED, lam, 0.0, 0.0, 1.0, None, None, None, None, sub)
    for j, v in zip(free, sub):
        dq[j] = v


def manipulability(Jt, m, n, A, L):
    """:func:`rmms_cli.ik.kernel_linalg.manipulability` with LAPACK: the product of the Cholesky pivots of the
    unshifted normal matrix when it passes the kernel's test, else the product of the singular values."""
    Jr = np.array(Jt if len(Jt) == n else Jt[:n], dtype=float).T
    N = Jr @ Jr.T if m <= n else Jr.T @ Jr
    dmax = max(N.diagonal().tolist())
    piv = cholesky_lower(N).diagonal().tolist()  # NaN when not positive definite (rank deficient)
    smallest = min(piv)
    if smallest * smallest > CHOL_RCOND * dmax:  # False for NaN (not positive definite)
        return math.prod(piv)
    return math.prod(np.linalg.svd(Jr, compute_uv=False).tolist())


#: The kernel functions these replace in the plain-Python build.
TWINS: dict[str, Callable[..., Any]] = {"direction": direction, "free_direction": free_direction, "manipulability": manipulability}
