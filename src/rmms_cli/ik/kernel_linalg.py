"""The kernel's small dense linear algebra: the Newton direction of ``sr`` and ``pinv``, and ω.

Part of the kernel (:mod:`rmms_cli.ik.kernel`): the same rules (written in
the numba subset, flat row-major buffers, duck-typed), compiled by numba in
the compiled build. The plain-Python build replaces :func:`direction`,
:func:`free_direction` and :func:`manipulability` by their numpy/LAPACK twins
(:mod:`rmms_cli.ik.lapack`), which the tests compare with these loops on the
same inputs (full rank, rank deficient, λ = 0 and λ > 0, blocked columns).

J is held transposed, one row per joint: ``Jt[i][k]`` = ∂e_k/∂q_i (N rows of M;
a list of tuples in plain Python, an (N, M) array compiled), so that the
Jacobian writes one row per joint. The step is ``dq = J^T (J J^T + λI)^-1 e`` (M ≤ N) or the least-squares
``(J^T J + λI)^-1 J^T e`` (M > N), i.e. ``V g(Σ) U^T e`` with
``g(σ) = σ / (σ² + λ)``. The K x K normal matrix (K = min(M, N)) is shifted by
CHOL_SHIFT times its largest diagonal element and factorised by Cholesky,
which also gives ω = Π L_ii; when a pivot² is not above CHOL_RCOND times the
largest diagonal element, the SVD (a one-sided Jacobi SVD, written here so
that the optional extra needs no SciPy/LAPACK for numba) gives the step with
the rank cut-off RCOND, the exact ω, and the "exactly singular" flag
(σ_min ≤ SINGULAR_RCOND σ_max).
"""

from __future__ import annotations

from math import inf, isfinite, sqrt

from rmms_cli.ik.options import (
    CHOL_RCOND,
    CHOL_SHIFT,
    JACOBI_NEGLIGIBLE,
    JACOBI_SWEEPS,
    JACOBI_TOL,
    OMEGA_FLOOR,
    RCOND,
    SINGULAR_RCOND,
)

#: Direction modes (the ``mode`` of :func:`lam_of`): equation (10), λ = 0 (pseudoinverse), a fixed λ.
MODE_SR, MODE_PINV, MODE_FIXED = 0, 1, 2


def new_floats(n):
    """A work buffer of n floats: a list here; the compiled build makes it a numpy array."""
    return [0.0] * n


def new_matrix(rows, cols):
    """A buffer of ``rows`` rows of ``cols`` floats: a list of lists here, a (rows, cols) array compiled."""
    return [[0.0] * cols for _ in range(rows)]


def lam_of(omega, mode, fixed, omega_prev, lambda0, mu):
    """λ of the method at ω: 0 (pinv), the fixed damping, or equation (10).

    Equation (10): ``λ0 (1 − ω/ω_prev)`` when ``ω/ω_prev < μ``, else 0; at the
    first iteration (ω_prev NaN) the ratio counts as 1; at ω ≤ OMEGA_FLOOR
    (an exact singularity, where the ratio is undefined) λ = λ0.
    """
    if mode == MODE_PINV:
        return 0.0
    if mode == MODE_FIXED:
        return fixed
    if omega <= OMEGA_FLOOR:
        return lambda0
    ratio = omega / omega_prev if (omega_prev > 0.0 and isfinite(omega_prev)) else 1.0
    return lambda0 * (1.0 - ratio) if ratio < mu else 0.0


def normal_matrix(Jt, m, n, A, shift_factor):
    """A (K x K) <- J J^T (m ≤ n) or J^T J (m > n) of J (m x n, given as Jt), shifted by shift_factor · max diag;
    returns max diag."""
    K = min(m, n)
    if m <= n:
        for i in range(K):
            for j in range(i + 1):
                t = 0.0
                for k in range(n):  # sum over the joints
                    row = Jt[k]
                    t += row[i] * row[j]
                A[i * K + j] = t
    else:
        for i in range(K):
            ri = Jt[i]
            for j in range(i + 1):
                rj = Jt[j]
                t = 0.0
                for k in range(m):
                    t += ri[k] * rj[k]
                A[i * K + j] = t
    dmax = 0.0
    for i in range(K):
        for j in range(i):
            A[j * K + i] = A[i * K + j]
        dmax = max(dmax, A[i * K + i])
    shift = shift_factor * dmax
    for i in range(K):
        A[i * K + i] += shift
    return dmax


def cholesky(A, K, L):
    """L (K x K) <- the lower Cholesky factor of A; returns the smallest pivot² (-inf when A is not positive definite)."""
    smallest = inf
    for j in range(K):
        s = A[j * K + j]
        for k in range(j):
            s -= L[j * K + k] * L[j * K + k]
        if not s > 0.0:
            return -inf
        smallest = min(smallest, s)
        piv = sqrt(s)
        L[j * K + j] = piv
        inv = 1.0 / piv
        for i in range(j + 1, K):
            t = A[i * K + j]
            for k in range(j):
                t -= L[i * K + k] * L[j * K + k]
            L[i * K + j] = t * inv
        for i in range(j):
            L[i * K + j] = 0.0
    return smallest


def cho_solve(L, K, b, x):
    """x (K) <- the solution of L L^T x = b."""
    for i in range(K):
        t = b[i]
        for k in range(i):
            t -= L[i * K + k] * x[k]
        x[i] = t / L[i * K + i]
    for i in range(K - 1, -1, -1):
        t = x[i]
        for k in range(i + 1, K):
            t -= L[k * K + i] * x[k]
        x[i] = t / L[i * K + i]


def jacobi_svd(G, mm, kk, H, W, S, u, want_w):
    """One-sided (Hestenes) Jacobi SVD of G (mm x kk, mm ≥ kk): ``G W = H`` with orthogonal columns, S (kk) their norms.

    W (kk x kk) is orthogonal, so ``G = Σ_j S_j (H_j / S_j) W_j^T``; the
    singular values are not sorted. Columns of norm below ~1e-16 |G|_F stand
    for zero singular values and are left alone. W is accumulated only when
    ``want_w``; the vector u (kk) is always replaced by W^T u.
    """
    for i in range(mm * kk):
        H[i] = G[i]
    if want_w:
        for i in range(kk * kk):
            W[i] = 0.0
        for j in range(kk):
            W[j * kk + j] = 1.0
    tol2 = JACOBI_TOL * JACOBI_TOL
    for _ in range(JACOBI_SWEEPS):
        rotated = False
        total = 0.0
        for j in range(kk):  # squared column norms, exact at the start of a sweep, then updated by the rotations
            acc = 0.0
            for i in range(mm):
                acc += H[i * kk + j] * H[i * kk + j]
            S[j] = acc
            total += acc
        negligible = JACOBI_NEGLIGIBLE * total
        for p in range(kk - 1):
            for r in range(p + 1, kk):
                alpha = S[p]
                beta = S[r]
                if alpha <= negligible or beta <= negligible:  # a column of rounding noise: a zero singular value
                    continue
                gamma = 0.0
                for i in range(mm):
                    gamma += H[i * kk + p] * H[i * kk + r]
                if gamma * gamma <= tol2 * alpha * beta:
                    continue
                zeta = (beta - alpha) / (2.0 * gamma)
                az = abs(zeta)
                t = 1.0 / (az + sqrt(1.0 + az * az)) if az < 1e150 else 0.5 / az
                if zeta < 0.0:
                    t = -t
                if t == 0.0:  # the rotation is the identity in floating point
                    continue
                rotated = True
                S[p] = max(alpha - t * gamma, 0.0)
                S[r] = max(beta + t * gamma, 0.0)
                c = 1.0 / sqrt(1.0 + t * t)
                s = c * t
                for i in range(mm):
                    hp = H[i * kk + p]
                    hr = H[i * kk + r]
                    H[i * kk + p] = c * hp - s * hr
                    H[i * kk + r] = s * hp + c * hr
                up = u[p]
                ur = u[r]
                u[p] = c * up - s * ur
                u[r] = s * up + c * ur
                if want_w:
                    for i in range(kk):
                        wp = W[i * kk + p]
                        wr = W[i * kk + r]
                        W[i * kk + p] = c * wp - s * wr
                        W[i * kk + r] = s * wp + c * wr
        if not rotated:
            break
    for j in range(kk):
        acc = 0.0
        for i in range(mm):
            acc += H[i * kk + j] * H[i * kk + j]
        S[j] = sqrt(acc)


def svd_of(Jt, m, n, e, want_w):
    """The Jacobi SVD of J (m x n, given as Jt) as :func:`jacobi_svd` sees it: G = J^T (m ≤ n) or J (m > n).

    Returns ``(H, W, S, u, mm, kk)`` with u = W^T e for m ≤ n (the left singular
    vectors of J are then W's columns) and u = 0 otherwise.
    """
    if m <= n:
        mm, kk = n, m
    else:
        mm, kk = m, n
    G = new_floats(mm * kk)
    for i in range(n):
        row = Jt[i]
        for j in range(m):
            if m <= n:
                G[i * m + j] = row[j]
            else:
                G[j * n + i] = row[j]
    H = new_floats(mm * kk)
    W = new_floats(kk * kk if want_w else 1)
    S = new_floats(kk)
    u = new_floats(kk)
    if m <= n:
        for j in range(m):
            u[j] = e[j]
    jacobi_svd(G, mm, kk, H, W, S, u, want_w)
    return H, W, S, u, mm, kk


def svd_direction(Jt, m, n, e, mode, fixed, omega_prev, lambda0, mu, dq):
    """dq (n) <- V g(Σ) U^T e with λ of the mode, zero below the rank cut-off; returns (ω, λ, exactly singular)."""
    H, W, S, u, mm, kk = svd_of(Jt, m, n, e, m > n)
    smax = 0.0
    smin = inf
    omega = 1.0
    for j in range(kk):
        smax = max(smax, S[j])
        smin = min(smin, S[j])
        omega *= S[j]
    lam = lam_of(omega, mode, fixed, omega_prev, lambda0, mu)
    cut = RCOND * smax
    for i in range(n):
        dq[i] = 0.0
    for j in range(kk):
        sj = S[j]
        if not sj > cut:
            continue
        g = sj / (sj * sj + lam)
        if m <= n:  # J = Σ S_j W_j (H_j / S_j)^T: left vectors W_j (u_j = W_j · e), right vectors H_j / S_j
            coef = u[j] * (g / sj)
            for i in range(n):
                dq[i] += coef * H[i * kk + j]
        else:  # J = Σ S_j (H_j / S_j) W_j^T
            coef = 0.0
            for i in range(m):
                coef += H[i * kk + j] * e[i]
            coef *= g / sj
            for i in range(n):
                dq[i] += coef * W[i * kk + j]
    return omega, lam, smin <= SINGULAR_RCOND * smax


def direction(Jt, m, n, e, mode, fixed, omega_prev, lambda0, mu, A, L, b, y, dq):
    """dq (n) <- the Newton direction of J (m x n, given as Jt: n rows of m) and e (m); returns (ω, λ, exactly singular).

    A, L (K², K = min(m, n)), b (n) and y (K) are work buffers.
    """
    K = min(m, n)
    dmax = normal_matrix(Jt, m, n, A, CHOL_SHIFT)
    if not cholesky(A, K, L) > CHOL_RCOND * dmax:
        return svd_direction(Jt, m, n, e, mode, fixed, omega_prev, lambda0, mu, dq)
    omega = 1.0
    for i in range(K):
        omega *= L[i * K + i]
    lam = lam_of(omega, mode, fixed, omega_prev, lambda0, mu)
    if lam > 0.0:
        for i in range(K):
            A[i * K + i] += lam
        if not cholesky(A, K, L) > 0.0:  # pragma: no cover - A + λI is more definite than A
            return svd_direction(Jt, m, n, e, MODE_FIXED, lam, omega_prev, lambda0, mu, dq)
    if m <= n:
        cho_solve(L, K, e, y)
        for k in range(n):
            row = Jt[k]
            t = 0.0
            for i in range(m):
                t += y[i] * row[i]
            dq[k] = t
    else:
        for k in range(n):
            row = Jt[k]
            t = 0.0
            for i in range(m):
                t += e[i] * row[i]
            b[k] = t
        cho_solve(L, K, b, dq)
    return omega, lam, False


def free_direction(Jt, m, n, e, blocked, n_free, lam, la, dq):
    """dq (n) <- the direction of the fixed λ on the free columns of J (the joints not ``blocked``), 0 at the blocked ones.

    This is the step of J with the blocked columns zeroed (a zero column adds
    only a zero singular value, cut by the rank cut-off, and a zero element of
    the step), computed on the m x n_free matrix of the free columns, which
    keeps the Cholesky path where the zeroed J would be exactly singular.
    ``la`` holds the work buffers (see :func:`rmms_cli.ik.kernel.solve_target`).
    """
    Jc, Ac, Lc, bc, yc, dqc = la[4], la[5], la[6], la[7], la[8], la[9]
    for j in range(n):
        dq[j] = 0.0
    if n_free == 0:
        return
    c = 0
    for j in range(n):
        if not blocked[j]:
            src = Jt[j]
            dst = Jc[c]
            for k in range(m):
                dst[k] = src[k]
            c += 1
    direction(Jc, m, n_free, e, MODE_FIXED, lam, 0.0, 0.0, 1.0, Ac, Lc, bc, yc, dqc)
    c = 0
    for j in range(n):
        if not blocked[j]:
            dq[j] = dqc[c]
            c += 1


def manipulability(Jt, m, n, A, L):
    """ω of J (m x n, given as Jt): the product of its singular values (sqrt(det(J J^T)) for m ≤ n), as
    :func:`rmms_cli.kinematics.jacobian.manipulability_from_jacobian`.

    When the unshifted normal matrix passes the Cholesky test of :func:`direction` (well conditioned), ω is the
    product of its Cholesky pivots (the same number up to rounding, a fraction of the cost); else the product of
    the singular values of the Jacobi SVD. A and L (K², K = min(m, n)) are work buffers.
    """
    K = min(m, n)
    dmax = normal_matrix(Jt, m, n, A, 0.0)
    if cholesky(A, K, L) > CHOL_RCOND * dmax:
        omega = 1.0
        for i in range(K):
            omega *= L[i * K + i]
        return omega
    S = svd_of(Jt, m, n, new_floats(K), False)[2]
    omega = 1.0
    for j in range(len(S)):
        omega *= S[j]
    return omega


#: The functions of this part of the kernel, callees first.
FUNCTIONS = (
    "new_floats", "new_matrix", "lam_of", "normal_matrix", "cholesky", "cho_solve", "jacobi_svd", "svd_of", "svd_direction",
    "direction", "free_direction", "manipulability",
)
