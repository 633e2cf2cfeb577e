"""The Raghavan-Roth elimination of a closed 6R loop: candidates for every solution (up to 16).

The loop is six joints, each a rotation ``Z(q) = Rot(z, q)`` followed by a fixed rigid motion:

    Z(q_1) L_1 Z(q_2) L_2 Z(q_3) L_3 Z(q_4) L_4 Z(q_5) L_5 Z(q_6) L_6 = I

(an arm ``F_0 Z(q_1) F_1 ⋯ Z(q_6) F_6 = T`` is such a loop with ``L_6 = (F_0⁻¹ T F_6⁻¹)⁻¹``; see
:mod:`rmms_cli.ik.analytic.general6r`). Written as

    Z(q_3) L_3 Z(q_4) L_4 Z(q_5) L_5 = L_2⁻¹ Z(-q_2) L_1⁻¹ Z(-q_1) L_6⁻¹ Z(-q_6),

the third and fourth columns of both sides (the direction ``l`` and a point ``p`` of the axis of
joint 6, in the frame after ``L_2``) do not depend on q_6. Raghavan & Roth (1993) take the 14
functions of that line

    l, p, p·p, p·l, p × l, l (p·p) − 2 p (p·l)

which keep the form of their arguments through a rigid motion: each is, on the left, a
combination of the 27 products ``b(q_3) b(q_4) b(q_5)`` with ``b(q) ∈ {1, cos q, sin q}`` and, on
the right, of the 9 products ``b(q_1) b(q_2)``. The coefficients are found here by evaluating the
functions on a 3 × 3 (× 3) grid of angles and inverting the (tensor-product) basis matrix: exact
(the functions are in the span), and free of hand-derived algebra. The left coefficients depend on
the arm only and are computed once.

Elimination (Manocha & Canny, 1994): the 8 non-constant products of q_1, q_2 are eliminated with
the 6 rows of the left null space of their 14 × 8 coefficient matrix, leaving 6 equations in q_3,
q_4, q_5. With ``x_i = tan(φ_i / 2)`` (``φ_i = q_i − δ_i``, fixed shifts δ that move the
half-angle's pole ``φ = π`` away from any special joint value) and multiplied by
``(1 + x_3²)(1 + x_4²)(1 + x_5²)``, they are quadratic in each x; with the same 6 multiplied by
x_4 they form 12 linear equations in the 12 monomials ``x_4^i x_5^j`` (i ≤ 3, j ≤ 2):

    (A x_3² + B x_3 + C) z = 0,   z = (x_4^i x_5^j),

a quadratic matrix polynomial whose determinant has degree 24 (16 roots and the spurious pair
``x_3 = ±i``, four times). Its roots are the eigenvalues of the 24 × 24 companion matrix; each real
root's eigenvector gives x_4 and x_5, the 8 eliminated products give q_1 and q_2 (least squares),
and the loop gives q_6. The candidates are approximate: the caller polishes them with Newton steps
and keeps only those that pass forward kinematics.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rmms_cli.typing import FloatArray

#: The angles (rad) of the sampling grid: ``1, cos q, sin q`` at them form an invertible 3 × 3 matrix.
GRID = np.array([0.0, 2.0 * np.pi / 3.0, 4.0 * np.pi / 3.0])
_BASIS = np.stack([np.ones(3), np.cos(GRID), np.sin(GRID)], axis=1)  # rows: grid angle; columns: 1, cos, sin
_BASIS_INV = np.linalg.inv(_BASIS)
#: Shifts δ (rad) of q_3, q_4, q_5 in the half-angle substitution (arbitrary values, none special).
SHIFTS = (0.5236 * 1.0631, -0.7359, 0.3917)
#: Half-angle polynomials of 1, cos φ, sin φ times (1 + x²): rows 1, cos, sin; columns x⁰, x¹, x².
_HALF = np.array([[1.0, 0.0, 1.0], [1.0, 0.0, -1.0], [0.0, 2.0, 0.0]])
#: A root x_3 counts as real when its imaginary part is below this, relative to 1 + |x_3|.
IMAG_TOL = 1e-5
#: The 14 × 8 matrix of the eliminated products counts as of full rank above this ratio of singular values.
RANK_TOL = 1e-9
#: The matrix polynomial counts as regular (its determinant not identically 0) when, at a few values
#: of x_3, the 12 × 12 matrix has a smallest over largest singular value above this.
REGULAR_TOL = 1e-11


def z_rotations(q: FloatArray) -> FloatArray:
    """(..., 4, 4) rotations about z by the angles q (...,) (rad)."""
    q = np.asarray(q, dtype=float)
    Z = np.zeros(q.shape + (4, 4))
    c, s = np.cos(q), np.sin(q)
    Z[..., 0, 0], Z[..., 0, 1], Z[..., 1, 0], Z[..., 1, 1] = c, -s, s, c
    Z[..., 2, 2] = Z[..., 3, 3] = 1.0
    return Z


def rigid_inverse(T: FloatArray) -> FloatArray:
    """The inverse of rigid motions (..., 4, 4)."""
    R = np.swapaxes(T[..., :3, :3], -1, -2)
    out = np.zeros_like(T)
    out[..., :3, :3] = R
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", R, T[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


def line_functions(M: FloatArray) -> FloatArray:
    """The 14 functions of the line (z axis, origin) of the frames M (..., 4, 4): (..., 14)."""
    l, p = M[..., :3, 2], M[..., :3, 3]
    pp = np.einsum("...i,...i->...", p, p)[..., None]
    pl = np.einsum("...i,...i->...", p, l)[..., None]
    return np.concatenate([l, p, pp, pl, np.cross(p, l), l * pp - 2.0 * p * pl], axis=-1)


def left_coefficients(loop: FloatArray) -> FloatArray:
    """(3, 3, 3, 14) coefficients of the left side in ``b(φ_3) b(φ_4) b(φ_5)`` (b: 1, cos, sin).

    ``loop`` is (6, 4, 4) (only L_3, L_4, L_5 are used); ``φ_i = q_i − δ_i`` (:data:`SHIFTS`).
    """
    g3, g4, g5 = np.meshgrid(GRID + SHIFTS[0], GRID + SHIFTS[1], GRID + SHIFTS[2], indexing="ij")
    M = z_rotations(g3) @ loop[2] @ z_rotations(g4) @ loop[3] @ z_rotations(g5) @ loop[4]
    values = line_functions(M)  # (3, 3, 3, 14) on the grid
    return np.einsum("ai,bj,ck,ijkr->abcr", _BASIS_INV, _BASIS_INV, _BASIS_INV, values)


def right_coefficients(loop: FloatArray) -> FloatArray:
    """(3, 3, 14) coefficients of the right side in ``b(q_1) b(q_2)`` (b: 1, cos, sin)."""
    g1, g2 = np.meshgrid(GRID, GRID, indexing="ij")
    inv = rigid_inverse(loop)
    M = inv[1] @ z_rotations(-g2) @ inv[0] @ z_rotations(-g1) @ inv[5]
    return np.einsum("ai,bj,ijr->abr", _BASIS_INV, _BASIS_INV, line_functions(M))


@dataclass(frozen=True)
class Pencil:
    """The eliminated equations of one loop and one target.

    Attributes
    ----------
    left
        (3, 3, 3, 14) left coefficients with the right side's constant moved over, rows equilibrated.
    right
        (14, 8) coefficients of the 8 non-constant products ``b(q_1) b(q_2)``, rows equilibrated.
    sigma
        (3, 6, 9) the 6 eliminated equations: for ``1, cos φ_3, sin φ_3``, a (6, 9) matrix acting on
        ``b(φ_4) b(φ_5)``.
    rank_ratio
        Smallest over largest singular value of ``right`` (0 when it is rank-deficient).
    right_pinv
        (8, 14) the pseudoinverse of ``right`` (least squares for the 8 products).
    """

    left: FloatArray
    right: FloatArray
    sigma: FloatArray
    rank_ratio: float
    right_pinv: FloatArray


def pencil(left: FloatArray, right: FloatArray) -> Pencil:
    """Move the constant over, equilibrate the 14 rows and eliminate q_1, q_2 (left null space)."""
    left = left.reshape(27, 14).T.copy()  # (14, 27): columns (a, b, c) row-major
    rhs = right.reshape(9, 14).T  # (14, 9): columns (i, j) row-major; column 0 is the constant
    left[:, 0] -= rhs[:, 0]
    R = rhs[:, 1:]
    norms = np.maximum(np.abs(left).max(axis=1), np.abs(R).max(axis=1))
    norms[norms == 0.0] = 1.0
    left /= norms[:, None]
    R = R / norms[:, None]
    U, S, Vt = np.linalg.svd(R)
    ratio = float(S[-1] / S[0]) if S[0] > 0 else 0.0
    N = U[:, 8:].T  # (6, 14)
    sigma = (N @ left).reshape(6, 3, 9).transpose(1, 0, 2)
    with np.errstate(divide="ignore"):
        inv_s = np.where(S > RANK_TOL * S[0], 1.0 / S, 0.0) if S[0] > 0 else np.zeros_like(S)
    pinv = (Vt.T * inv_s) @ U[:, :8].T
    return Pencil(left.reshape(14, 3, 3, 3), R, sigma, ratio, pinv)


def quadratic_matrices(sigma: FloatArray, epsilon: float = 0.0) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The 12 × 12 matrices ``A, B, C`` of ``(A x² + B x + C) z = 0`` with ``x = tan((φ_3 − ε) / 2)``."""
    S1, Sc, Ss = sigma
    if epsilon:
        ce, se = np.cos(epsilon), np.sin(epsilon)
        Sc, Ss = ce * Sc + se * Ss, ce * Ss - se * Sc
    out = []
    for K in (S1 - Sc, 2.0 * Ss, S1 + Sc):  # x², x¹, x⁰
        poly = np.einsum("rij,iu,jv->ruv", K.reshape(6, 3, 3), _HALF, _HALF)  # (6, 3, 3): x_4^u x_5^v
        M = np.zeros((12, 4, 3))
        M[:6, :3], M[6:, 1:] = poly, poly
        out.append(M.reshape(12, 12))
    return out[0], out[1], out[2]


def regular(sigma: FloatArray) -> bool:
    """Whether ``det(A x² + B x + C)`` is not identically zero (checked at three values of x)."""
    A, B, C = quadratic_matrices(sigma)
    for x in (0.3137, -1.2719, 2.931):
        s = np.linalg.svd(A * x * x + B * x + C, compute_uv=False)
        if s[0] > 0 and s[-1] > REGULAR_TOL * s[0]:
            return True
    return False


def _half_angle(num: FloatArray, den: FloatArray) -> FloatArray:
    """``2 atan2(num, den)``: the angle whose half-angle tangent is num / den."""
    return 2.0 * np.arctan2(num, den)


def roots(sigma: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(q_3, q_4, q_5) (k,) of the real roots of the matrix polynomial (rad; the shifts δ added back).

    Of the shifts ε that move the pole of x_3, the one whose leading matrix is best conditioned is
    used (the companion matrix needs its inverse); for a root x_3 the null vector z of the 12 × 12
    matrix is the eigenvector's better-scaled half, and x_4, x_5 are ratios of its largest
    neighbouring entries.
    """
    best = None
    for epsilon in (0.0, 1.1, 2.3, -1.7):
        A, B, C = quadratic_matrices(sigma, epsilon)
        s = np.linalg.svd(A, compute_uv=False)
        score = s[-1] / s[0] if s[0] > 0 else 0.0
        if best is None or score > best[0]:
            best = (score, epsilon, A, B, C)
        if score > 1e-6:
            break
    assert best is not None
    _, epsilon, A, B, C = best
    try:
        Ainv = np.linalg.inv(A)
    except np.linalg.LinAlgError:
        return np.empty(0), np.empty(0), np.empty(0)
    companion = np.zeros((24, 24))
    companion[:12, 12:] = np.eye(12)
    companion[12:, :12] = -Ainv @ C
    companion[12:, 12:] = -Ainv @ B
    w, V = np.linalg.eig(companion)
    real = np.isfinite(w) & (np.abs(w.imag) <= IMAG_TOL * (1.0 + np.abs(w)))
    x3, V = w[real].real, V[:, real]
    if not len(x3):
        return x3, x3, x3
    top, bottom = V[:12], V[12:]
    use_top = np.linalg.norm(top, axis=0) >= np.linalg.norm(bottom, axis=0)
    z = np.where(use_top, top, bottom)  # (12, k)
    k = np.argmax(np.abs(z), axis=0)
    pivot = z[k, np.arange(z.shape[1])]
    z = (z * (np.conj(pivot) / np.abs(pivot))).real.reshape(4, 3, -1)  # [x_4^i, x_5^j, root]
    phi4 = _best_ratio(z[:-1], z[1:])
    phi5 = _best_ratio(z[:, :-1], z[:, 1:])
    return _half_angle(x3, np.ones_like(x3)) + epsilon + SHIFTS[0], phi4 + SHIFTS[1], phi5 + SHIFTS[2]


def _best_ratio(den: FloatArray, num: FloatArray) -> FloatArray:
    """Per root (last axis), the half-angle of the entry pair ``(den, num) ∝ (1, x)`` of largest norm."""
    den, num = den.reshape(-1, den.shape[-1]), num.reshape(-1, num.shape[-1])
    k = np.argmax(den * den + num * num, axis=0)
    cols = np.arange(den.shape[1])
    return _half_angle(num[k, cols], den[k, cols])


def back_substitute(p: Pencil, loop: FloatArray, q3: FloatArray, q4: FloatArray, q5: FloatArray) -> FloatArray:
    """(k, 6) loop joint values for candidate q_3, q_4, q_5 (k,) (rad).

    q_1 and q_2 from the 8 products ``b(q_1) b(q_2)`` (least squares on the 14 equations), q_6 from
    the loop: ``Z(q_6) = (L_6 Z(q_1) L_1 ⋯ Z(q_5) L_5)⁻¹``.
    """
    def basis(q: FloatArray) -> FloatArray:
        return np.stack([np.ones_like(q), np.cos(q), np.sin(q)], axis=-1)

    b3, b4, b5 = basis(q3 - SHIFTS[0]), basis(q4 - SHIFTS[1]), basis(q5 - SHIFTS[2])
    rhs = np.einsum("rabc,ka,kb,kc->kr", p.left, b3, b4, b5)  # (k, 14)
    n = p.right_pinv @ rhs.T  # (8, k): products (i, j) ≠ (0, 0), row-major
    c1, s1, c2, s2 = n[2], n[5], n[0], n[1]  # (1,0) -> index 2, (2,0) -> 5, (0,1) -> 0, (0,2) -> 1
    q1, q2 = np.arctan2(s1, c1), np.arctan2(s2, c2)
    qs = np.stack([q1, q2, q3, q4, q5], axis=1)
    W = loop[5] @ z_rotations(qs[:, 0]) @ loop[0]
    for i in range(1, 5):
        W = W @ z_rotations(qs[:, i]) @ loop[i]
    q6 = np.arctan2(W[:, 0, 1] - W[:, 1, 0], W[:, 0, 0] + W[:, 1, 1])
    return np.concatenate([qs, q6[:, None]], axis=1)
