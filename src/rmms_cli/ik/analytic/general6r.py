"""Every inverse kinematics solution (up to 16) of a general six-revolute arm, closed form or not.

:func:`solve_general_6r` needs no structure of the arm (no spherical wrist, no parallel axes): it
is for the 6R arms that :func:`rmms_cli.ik.analytic.family` finds no closed form for.

The method (Raghavan & Roth 1993, Manocha & Canny 1994; the algebra is in
:mod:`rmms_cli.ik.analytic.general6r_pencil`):

1. the DH table (standard or modified, any base and tool) is written as fixed rigid motions
   between rotations about z, ``T(q) = F_0 Z(q_1) F_1 ⋯ Z(q_6) F_6`` (standard rows:
   ``A_i(q) = Z(q) A_i(0)``; modified rows: ``A_i(q) = A_i(0) Z(q)``), lengths divided by the
   arm's scale, and the target closes it into a loop of six joints;
2. the loop is reduced to a 12 × 12 quadratic matrix polynomial in ``tan(φ_3 / 2)``, solved as a
   24 × 24 eigenproblem; each real root gives a candidate for all six joints;
3. each candidate is polished with Newton steps ``Δq = J⁺ e`` on the arm's pose error and kept
   only if the forward kinematics of the DH table (:func:`rmms_cli.kinematics.fk.fk`) puts the
   tool on the target within :data:`TOL` (position relative to the arm's scale, orientation in
   rad). Solutions that agree modulo 2π within :data:`DUPLICATE_TOL` are one.

The elimination can fail on a particular loop: a rank-deficient 14 × 8 matrix (special link
geometry), or a root whose eigenvector is ill-conditioned. A generic 6R target has an even number
of real solutions (the complex ones come in conjugate pairs), each a real root of its own, so
the first loop's answer is kept when it is *clean*: well-conditioned, every real root verified as
a distinct solution, an even number of them. Otherwise the same loop is read from other joints
(the loop cycled, or reversed, so that another joint takes the role of joint 3) and the answers
are merged, until a clean reading holds all that was found (else all 12 readings are merged).
Every returned solution passed the FK check, whichever reading found it.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rmms_cli.dh.table import MAX_DERIVED, DHTable, dh_matrices, modified_dh_matrices
from rmms_cli.errors import RmmsInputError
from rmms_cli.ik.analytic import general6r_pencil as rr
from rmms_cli.typing import FloatArray

#: Largest FK error of a returned solution: position / the arm's scale, and orientation (rad).
TOL = 1e-10
#: Two solutions whose joint values agree modulo 2π within this (rad) are one.
DUPLICATE_TOL = 1e-6
#: The most solutions a 6R arm has for a target that is not on a continuum of them.
MAX_SOLUTIONS = 16
#: Two consecutive joint axes closer than this (rad, and scaled length) are one line.
COINCIDENT_TOL = 1e-9
#: Newton steps at most per candidate.
NEWTON_STEPS = 8
#: Candidates further off than this (scaled pose error) after the Newton steps are dropped unpolished.
_NEWTON_GIVE_UP = 1e-2
_IntArray = NDArray[np.intp]
_DERIVED_KEY = "rmms_cli.ik.analytic.general6r.Arm6R"
_X_PI = np.diag([1.0, -1.0, -1.0, 1.0])  # Rot(x, π): Z(-q) = X Z(q) X


@dataclass(frozen=True)
class Arm6R:
    """A 6R arm as ``T(q) = F_0 Z(q_1) F_1 ⋯ Z(q_6) F_6`` with lengths divided by ``scale``.

    Attributes
    ----------
    links
        (7, 4, 4) the fixed rigid motions F_0 … F_6 (scaled lengths).
    scale
        The length (m) the translations are divided by.
    left
        (3, 3, 3, 14) left coefficients of the arm's own loop (:func:`~rmms_cli.ik.analytic.general6r_pencil.left_coefficients`).
    """

    links: FloatArray
    scale: float
    left: FloatArray

    @classmethod
    def from_dh(cls, dh: DHTable) -> Arm6R:
        """The arm of a 6-joint revolute DH table (standard or modified); kept in ``dh.derived``."""
        arm = dh.derived.get(_DERIVED_KEY)
        if isinstance(arm, cls):
            return arm
        if dh.n_joints != 6 or bool(np.any(dh.prismatic)):
            raise RmmsInputError(
                f"the general 6R solver needs six revolute joints; this arm has {dh.n_joints} joints"
                f"{', some prismatic' if np.any(dh.prismatic) else ''}", source="arm"
            )
        if dh.convention == "standard":
            A = dh_matrices(dh.theta, dh.d, dh.a, dh.alpha)
            F = np.concatenate([dh.base[None], A[:5], (A[5] @ dh.tool)[None]])
        else:
            A = modified_dh_matrices(dh.theta, dh.d, dh.a, dh.alpha)
            F = np.concatenate([(dh.base @ A[0])[None], A[1:], dh.tool[None]])
        inner = float(np.max(np.linalg.norm(F[1:6, :3, 3], axis=1)))
        scale = inner if inner > 0 else 1.0
        F[:, :3, 3] /= scale
        _refuse_coincident_axes(F)
        loop = np.concatenate([F[1:6], np.eye(4)[None]])
        arm = cls(F, scale, rr.left_coefficients(loop))
        if len(dh.derived) < MAX_DERIVED:
            dh.derived[_DERIVED_KEY] = arm
        return arm

    def closure(self, world_T_tool: FloatArray) -> FloatArray:
        """``F_0⁻¹ T F_6⁻¹`` for a target T (4, 4) (m): what ``Z(q_1) F_1 ⋯ Z(q_6)`` must equal."""
        T = world_T_tool.copy()
        T[:3, 3] /= self.scale
        return rr.rigid_inverse(self.links[0]) @ T @ rr.rigid_inverse(self.links[6])

    def frames(self, Q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """For joint vectors Q (k, 6): the frame before each rotation (k, 6, 4, 4) and ``Z(q_1) ⋯ Z(q_6)``."""
        W = np.empty(Q.shape + (4, 4))
        M = np.broadcast_to(np.eye(4), (Q.shape[0], 4, 4))
        for i in range(6):
            W[:, i] = M
            M = M @ rr.z_rotations(Q[:, i])
            if i < 5:
                M = M @ self.links[i + 1]
        return W, M


def _refuse_coincident_axes(F: FloatArray) -> None:
    """Raise when two consecutive joints turn about one line (F_i maps the z axis onto the z axis)."""
    for i in range(1, 6):
        if abs(abs(F[i, 2, 2]) - 1.0) <= COINCIDENT_TOL and np.hypot(F[i, 0, 3], F[i, 1, 3]) <= COINCIDENT_TOL:
            raise RmmsInputError(
                f"joints {i} and {i + 1} turn about the same line: the arm has 5 degrees of freedom, and a target "
                "it reaches has infinitely many solutions", source="arm"
            )


def _loops(arm: Arm6R, closure: FloatArray) -> Iterator[tuple[FloatArray, _IntArray, FloatArray]]:
    """(loop (6, 4, 4), its joints (6,) as joints of the arm, left coefficients) of each formulation.

    The arm's own loop first (its left side is the arm's, computed once), then the loop started
    at joint k (cycled) and the reversed loop ``Z(q_6) X L_5⁻¹ X Z(q_5) ⋯ Z(q_1) X L_6⁻¹ X = I``.
    """
    links = np.concatenate([arm.links[1:6], rr.rigid_inverse(closure)[None]])
    joints = np.arange(6)
    yield links, joints, arm.left
    reversed_links = _X_PI @ rr.rigid_inverse(links[[4, 3, 2, 1, 0, 5]]) @ _X_PI
    reversed_joints = joints[::-1].copy()
    for k in (0, 3, 1, 4, 2, 5):
        for L, J in ((links, joints), (reversed_links, reversed_joints)):
            if k == 0 and J is joints:
                continue
            L, J = np.roll(L, -k, axis=0), np.roll(J, -k)
            yield L, J, rr.left_coefficients(L)


def _candidates(loop: FloatArray, left: FloatArray) -> tuple[FloatArray, bool]:
    """(k, 6) candidate loop joint values and whether the elimination was well-conditioned."""
    p = rr.pencil(left, rr.right_coefficients(loop))
    if p.rank_ratio < rr.RANK_TOL or not rr.regular(p.sigma):
        return np.empty((0, 6)), False
    q3, q4, q5 = rr.roots(p.sigma)
    return rr.back_substitute(p, loop, q3, q4, q5), True


def _pose_error(closure: FloatArray, M: FloatArray) -> FloatArray:
    """(k, 6) position and orientation error of poses M (k, 4, 4) from the closure (scaled)."""
    D = closure[:3, :3] @ np.swapaxes(M[:, :3, :3], 1, 2)  # ½ Σ_c r_c × t_c = ½ vee(D − Dᵀ)
    e = np.empty((M.shape[0], 6))
    e[:, :3] = closure[:3, 3] - M[:, :3, 3]
    e[:, 3] = 0.5 * (D[:, 2, 1] - D[:, 1, 2])
    e[:, 4] = 0.5 * (D[:, 0, 2] - D[:, 2, 0])
    e[:, 5] = 0.5 * (D[:, 1, 0] - D[:, 0, 1])
    return e


def _step(J: FloatArray, e: FloatArray) -> FloatArray:
    """``J⁺ e`` for a stack of square J (k, 6, 6) and e (k, 6)."""
    try:
        return np.asarray(np.linalg.solve(J, e[..., None])[..., 0], dtype=float)
    except np.linalg.LinAlgError:  # an exactly singular J (a candidate on a singularity)
        return np.einsum("kij,kj->ki", np.linalg.pinv(J, rcond=1e-12), e)


def polish(arm: Arm6R, closure: FloatArray, Q: FloatArray) -> FloatArray:
    """Newton steps ``Δq = J⁺ e`` from the candidates Q (k, 6) (rad); those that do not settle are dropped."""
    Q = Q.copy()
    for _ in range(NEWTON_STEPS):
        if not len(Q):
            break
        W, M = arm.frames(Q)
        e = _pose_error(closure, M)
        worst = np.abs(e).max(axis=1)
        keep = np.isfinite(worst) & (worst < 1.0)
        Q, W, M, e, worst = Q[keep], W[keep], M[keep], e[keep], worst[keep]
        if not len(Q) or worst.max() < 1e-14:
            break
        z, r = W[:, :, :3, 2], M[:, None, :3, 3] - W[:, :, :3, 3]  # (k, 6, 3): axes, tool point from each axis
        J = np.empty((len(Q), 6, 6))
        J[:, 0] = z[..., 1] * r[..., 2] - z[..., 2] * r[..., 1]
        J[:, 1] = z[..., 2] * r[..., 0] - z[..., 0] * r[..., 2]
        J[:, 2] = z[..., 0] * r[..., 1] - z[..., 1] * r[..., 0]
        J[:, 3:] = np.swapaxes(z, 1, 2)
        Q = Q + _step(J, e)
    if len(Q):
        Q = Q[np.abs(_pose_error(closure, arm.frames(Q)[1])).max(axis=1) < _NEWTON_GIVE_UP]
    return Q


def verified(dh: DHTable, world_T_tool: FloatArray, Q: FloatArray) -> FloatArray:
    """The rows of Q (k, 6) whose DH forward kinematics reaches the target within :data:`TOL`."""
    from rmms_cli.kinematics.fk import fk

    if not len(Q):
        return Q
    T = fk(dh, Q)
    position = np.linalg.norm(T[:, :3, 3] - world_T_tool[:3, 3], axis=1) / dh.length_scale()
    orientation = np.abs(T[:, :3, :3] - world_T_tool[:3, :3]).max(axis=(1, 2))
    return Q[(position <= TOL) & (orientation <= TOL)]


def distinct(Q: FloatArray) -> FloatArray:
    """Q (k, 6) wrapped into [-π, π), each solution once (modulo 2π within :data:`DUPLICATE_TOL`), sorted."""
    Q = np.remainder(Q + np.pi, 2.0 * np.pi) - np.pi
    kept: list[FloatArray] = []
    for q in Q:
        if not any(np.abs(np.remainder(q - k + np.pi, 2.0 * np.pi) - np.pi).max() <= DUPLICATE_TOL for k in kept):
            kept.append(q)
    out = np.array(kept).reshape(-1, 6)
    return out[np.lexsort(out.T[::-1])] if len(out) else out


def solve_general_6r(dh: DHTable, world_T_tool: FloatArray) -> FloatArray:
    """Every inverse kinematics solution of a six-revolute arm for one target.

    Parameters
    ----------
    dh
        The arm: six revolute joints, standard or modified DH, any base and tool (SI). Joint
        limits are not applied.
    world_T_tool
        (4, 4) target pose of the tool in the world frame (m).

    Returns
    -------
    (n, 6) array
        n ≤ 16 distinct joint vectors (rad, each in [-π, π), sorted), each verified by the DH
        forward kinematics within :data:`TOL`; (0, 6) when the target is out of reach.

    Raises
    ------
    RmmsInputError
        When the arm is not six revolute joints or two consecutive joints turn about one line,
        the target is not a rigid pose, or more than 16 solutions are found (the arm or the
        target has a continuum of them).
    """
    from rmms_cli.ik.options import check_targets

    if np.shape(world_T_tool) != (4, 4):
        raise RmmsInputError(f"expected a target pose of shape (4, 4), got {np.shape(world_T_tool)}", source="target")
    T = check_targets(np.asarray(world_T_tool, dtype=float))[0]
    arm = Arm6R.from_dh(dh)
    closure = arm.closure(T)
    found = np.empty((0, 6))
    for loop, joints, left in _loops(arm, closure):
        C, ok = _candidates(loop, left)
        Q = np.empty_like(C)
        Q[:, joints] = C
        S = distinct(verified(dh, T, polish(arm, closure, Q)))
        # Clean: every real root gave a solution of its own, and their number is even.
        clean = ok and len(S) == len(C) and len(S) % 2 == 0
        merged = distinct(np.concatenate([found, S])) if len(found) else S
        found = merged
        if clean and len(merged) == len(S):  # a clean reading that holds everything found so far
            break
    if len(found) > MAX_SOLUTIONS:
        raise RmmsInputError(
            f"{len(found)} solutions found, more than the {MAX_SOLUTIONS} of a 6R arm: the arm or the target has "
            "a continuum of them", source="target"
        )
    return found
