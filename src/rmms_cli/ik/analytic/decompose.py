"""The decompositions: each family's inverse kinematics as a sequence of subproblems.

A decomposition works on a 6-line :class:`~rmms_cli.ik.analytic.model.ScrewChain` (possibly
the reversed arm, or a 7-joint arm with one joint locked) and turns a target pose into candidate
joint vectors, one per branch of the subproblems (up to 8). The same code runs on one target
(Python floats) and on a batch (numpy arrays with one element per target): see
:mod:`rmms_cli.ik.analytic.subproblems`. Candidates are not trusted: the solver verifies each by
forward kinematics.

Notation: ``G_i`` is the motion of joint i (rotation ``R_i = R(h_i, q_i)`` about the line
``(o_i, h_i)``, or a translation ``q_i h_i``), the tool pose is ``T = G_1 ⋯ G_6 M``, and all
vectors are in the world frame at q = 0. Joints are 0-based in the code, 1-based in the text.

Spherical wrist (axes 4, 5, 6 meet in w)
    G_4 G_5 G_6 leave w where it is, so the wrist centre of the target, ``T M⁻¹ w``, equals
    ``G_1 G_2 G_3 w``: a 3-joint position problem, solved per case (``position`` below). Then
    ``R_4 R_5 R_6 = R_w := (R_1 R_2 R_3)ᵀ R_T R_Mᵀ``: q5 from SP4 (``h4 · R_5 h6 = h4 · R_w h6``),
    q4 from SP1 (``R_4 (R_5 h6) = R_w h6``), q6 from SP1 on a vector normal to h6. 2 × 4 branches.

Axes 2, 3, 4 parallel, axes 5 and 6 meet in u (the UR family)
    The point u is moved by G_1..G_4 only, so ``p_u = T M⁻¹ u``. The component of
    ``G_1⁻¹ p_u`` along h2 is not changed by G_2 G_3 G_4: SP4 for q1. ``h2 · R_5 h6`` is fixed
    by the orientation: SP4 for q5; then q6 (SP1), the sum θ = q2 ± q3 ± q4 (SP1), and the
    planar 2R problem of joints 2 and 3 for the point o4 (SP3, SP1). 2 × 2 × 2 branches.

Axes 1, 2, 3 parallel, axes 5 and 6 meet in u
    The component of ``p_u`` along h1 depends on q4 only: SP4 for q4. The orientation gives
    ``R_5 R_6 (R_Tᵀ h1) = R_4ᵀ h1``: SP2 for q5, q6; then θ = q1 ± q2 ± q3 (SP1) and the planar
    2R problem of joints 1 and 2 (SP3, SP1). 2 × 2 × 2 branches.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import numpy as np

from rmms_cli.ik.analytic import subproblems as sp
from rmms_cli.ik.analytic.model import ScrewChain
from rmms_cli.typing import FloatArray

Vec = sp.Vec
#: A joint value in a candidate: ``(cos q, sin q)`` for a revolute joint, q (m) for a prismatic one.
JointValue = Any
#: One candidate: the 6 joint values (in the decomposition's order) and where it duplicates a sibling branch.
Leaf = tuple[list[JointValue], Any]


def _v(x: FloatArray) -> Vec:
    """A constant vector as a tuple of Python floats."""
    a, b, c = x
    return (float(a), float(b), float(c))


def _perpendicular(h: Vec) -> Vec:
    """A unit vector normal to the unit vector h."""
    ref = (1.0, 0.0, 0.0) if abs(h[0]) < 0.9 else (0.0, 1.0, 0.0)
    n = sp.cross(h, ref)
    length = float(np.sqrt(sp.norm2(n)))
    return sp.scale(n, 1.0 / length)


def _or(a: Any, b: Any) -> Any:
    if isinstance(a, (bool, np.bool_)) and isinstance(b, (bool, np.bool_)):
        return bool(a or b)
    return np.logical_or(a, b)


class Target:
    """A target pose (or a batch) as components: rotation r (9, row-major) and position p (3).

    Components are Python floats for one target and (B,) arrays for a batch.
    """

    __slots__ = ("r", "p")

    def __init__(self, r: tuple[Any, ...], p: Vec):
        self.r = r
        self.p = p

    @classmethod
    def from_matrix(cls, T: FloatArray) -> Target:
        """From one (4, 4) pose (floats) or a batch (B, 4, 4) (arrays)."""
        if T.ndim == 2:
            return cls.from_rows(T[:3].tolist())
        cols = np.ascontiguousarray(T[:, :3, :].reshape(-1, 12).T)  # (12, B): rows r00 r01 r02 p0 r10 ...
        return cls(tuple(cols[k] for k in (0, 1, 2, 4, 5, 6, 8, 9, 10)), (cols[3], cols[7], cols[11]))

    @classmethod
    def from_rows(cls, rows: list) -> Target:
        """One target from the rows of its pose, ``T.tolist()`` or ``T[:3].tolist()`` (Python floats)."""
        (a, b, c, x), (d, e, f, y), (g, h, i, z) = rows[:3]
        return cls((a, b, c, d, e, f, g, h, i), (x, y, z))

    def inverse(self) -> Target:
        r = self.r
        rt = (r[0], r[3], r[6], r[1], r[4], r[7], r[2], r[5], r[8])
        return Target(rt, sp.neg(sp.mat_vec(rt, self.p)))

    def point(self, local: Vec) -> Vec:
        """``T · local`` for a point given in the tool frame."""
        return sp.add(self.p, sp.mat_vec(self.r, local))


class Decomposition:
    """Base class: a 6-line chain and its candidates for a target.

    Attributes
    ----------
    chain
        The lines the decomposition works on (reversed or locked as needed).
    inverse_target
        True when ``chain`` is the reversed arm (the target must be inverted first).
    kind, position
        Which decomposition, and which case of its position part.
    name, description, max_solutions
        For users: see :mod:`rmms_cli.ik.analytic.classify`.
    """

    kind = ""
    position = ""
    max_solutions = 8

    def __init__(self, chain: ScrewChain, inverse_target: bool):
        self.chain = chain
        self.inverse_target = inverse_target
        # The subproblems run on the arm scaled to unit size (lengths divided by ``length``):
        # well conditioned, and no overflow for any supported arm size.
        self.length = float(chain.scale)
        c = chain
        self.h = [_v(x) for x in c.h]
        self.o = [_v(x / self.length) for x in c.o]
        R, p = c.home[:3, :3], c.home[:3, 3] / self.length
        self._home_R = R
        self._home_p = p
        self.name = ""
        self.description = ""

    def joint_label(self, k: int) -> int:
        """The 1-based joint number (in the user's arm) of line k (0-based) of this decomposition."""
        return self.chain.joints[k] + 1

    def in_tool(self, point: FloatArray) -> Vec:
        """A world point at q = 0 (m) in the tool frame at q = 0 (``M⁻¹ point``), scaled."""
        return _v(self._home_R.T @ (point / self.length - self._home_p))

    def tool_dir(self, direction: FloatArray) -> Vec:
        """A world direction at q = 0 in the tool frame at q = 0 (``R_Mᵀ direction``)."""
        return _v(self._home_R.T @ direction)

    def candidates(self, target: Target) -> list[Leaf]:
        """Every branch for the target (metres; inverted first when ``inverse_target``).

        Prismatic values come out in units of :attr:`length` (multiply by it for metres).
        """
        target = Target(target.r, sp.scale(target.p, 1.0 / self.length))
        return list(self._leaves(target.inverse() if self.inverse_target else target))

    def _leaves(self, target: Target) -> Iterator[Leaf]:  # pragma: no cover - abstract
        raise NotImplementedError


# --------------------------------------------------------------------------- spherical wrist


#: Position cases of the spherical wrist: joint types of lines 1-3 and the relation used.
POSITION_CASES = (
    "RRR:parallel_23",
    "RRR:parallel_12",
    "RRR:intersecting_12",
    "RRR:intersecting_23",
    "RRP:intersecting_12",
    "PRR:parallel_23",
    "PRR:intersecting_23",
    "RPP",
    "PPR",
    "PPP",
)


class SphericalWrist(Decomposition):
    """Axes 4, 5, 6 (revolute) meet in w; joints 1-3 place w (see the module docstring).

    Parameters
    ----------
    chain, inverse_target
        As for :class:`Decomposition`.
    w
        (3,) the wrist centre (world, q = 0).
    position
        One of :data:`POSITION_CASES`.
    point
        The meeting point of the intersecting pair of the position case, if any.
    """

    kind = "spherical_wrist"

    def __init__(self, chain: ScrewChain, inverse_target: bool, w: FloatArray, position: str, point: FloatArray | None = None):
        super().__init__(chain, inverse_target)
        self.position = position
        self.w = _v(w / self.length)
        self.w_tool = self.in_tool(w)
        self.c = _v(point / self.length) if point is not None else None
        h = self.h
        self.u6 = self.tool_dir(chain.h[5])  # R_Mᵀ h6
        self.e6 = _perpendicular(h[5])
        self.x6 = self.tool_dir(np.array(self.e6))  # R_Mᵀ e6
        self._position: Callable[[Vec], Iterator[tuple[list[JointValue], Any]]] = getattr(self, "_pos_" + position.replace(":", "_"))
        if position in ("RPP", "PPR", "PPP"):
            self._linear_setup()

    # ---- orientation

    def _leaves(self, target: Target) -> Iterator[Leaf]:
        h = self.h
        pw = target.point(self.w_tool)
        a6 = sp.mat_vec(target.r, self.u6)  # R_T R_Mᵀ h6
        b6 = sp.mat_vec(target.r, self.x6)  # R_T R_Mᵀ e6
        for q123, dup in self._position(pw):
            y6, yb = a6, b6
            for k in range(3):
                if not isinstance(q123[k], (float, np.ndarray)):  # a revolute (cos, sin): undo R_k
                    y6 = sp.rot_t(h[k], q123[k], y6)
                    yb = sp.rot_t(h[k], q123[k], yb)
            # y6 = R_w h6, yb = R_w e6
            c5a, c5b, _, dup5 = sp.sp4(h[3], h[5], h[4], sp.dot(h[3], y6))
            for cs5, d5 in ((c5a, dup), (c5b, _or(dup, dup5))):
                cs4 = sp.sp1(sp.rot(h[4], cs5, h[5]), y6, h[3])
                z = sp.rot_t(h[4], cs5, sp.rot_t(h[3], cs4, yb))
                cs6 = sp.sp1(self.e6, z, h[5])
                yield [q123[0], q123[1], q123[2], cs4, cs5, cs6], d5

    # ---- position cases: joints 1-3 take w to p (world); yield ([j1, j2, j3], duplicate)

    def _pos_RRR_parallel_23(self, p: Vec) -> Iterator[tuple[list[JointValue], Any]]:
        h, o, w = self.h, self.o, self.w
        # h2 · G1⁻¹ p = h2 · w  (G2 G3 keep the component along h2 = ±h3)
        pa = sp.sub(p, o[0])
        c1a, c1b, _, dup1 = sp.sp4(h[1], pa, sp.neg(h[0]), sp.dot(h[1], sp.sub(w, o[0])))
        w3 = sp.sub(w, o[2])
        o23 = sp.sub(o[1], o[2])
        for cs1, d1 in ((c1a, False), (c1b, dup1)):
            y = sp.add(o[0], sp.rot_t(h[0], cs1, pa))  # G1⁻¹ p
            yo = sp.sub(y, o[1])
            c3a, c3b, _, dup3 = sp.sp3_sq(w3, o23, h[2], sp.norm2(yo))
            for cs3, d3 in ((c3a, d1), (c3b, _or(d1, dup3))):
                v = sp.add(sp.sub(o[2], o[1]), sp.rot(h[2], cs3, w3))  # G3 w - o2
                cs2 = sp.sp1(v, yo, h[1])
                yield [cs1, cs2, cs3], d3

    def _pos_RRR_parallel_12(self, p: Vec) -> Iterator[tuple[list[JointValue], Any]]:
        h, o, w = self.h, self.o, self.w
        # h1 · p = h1 · G3 w  (G1 G2 keep the component along h1 = ±h2)
        w3 = sp.sub(w, o[2])
        c3a, c3b, _, dup3 = sp.sp4(h[0], w3, h[2], sp.dot(h[0], sp.sub(p, o[2])))
        po = sp.sub(p, o[0])
        o12 = sp.sub(o[0], o[1])
        for cs3, d3 in ((c3a, False), (c3b, dup3)):
            v = sp.add(sp.sub(o[2], o[1]), sp.rot(h[2], cs3, w3))  # G3 w - o2
            c2a, c2b, _, dup2 = sp.sp3_sq(v, o12, h[1], sp.norm2(po))
            for cs2, d2 in ((c2a, d3), (c2b, _or(d3, dup2))):
                u = sp.sub(sp.rot(h[1], cs2, v), o12)  # G2 G3 w - o1
                cs1 = sp.sp1(u, po, h[0])
                yield [cs1, cs2, cs3], d2

    def _pos_RRR_intersecting_12(self, p: Vec) -> Iterator[tuple[list[JointValue], Any]]:
        h, o, w, c = self.h, self.o, self.w, self.c
        assert c is not None  # the intersecting cases have their meeting point
        # |p - c| = |G3 w - c|  (G1 G2 keep c)
        w3 = sp.sub(w, o[2])
        pc = sp.sub(p, c)
        c3a, c3b, _, dup3 = sp.sp3_sq(w3, sp.sub(c, o[2]), h[2], sp.norm2(pc))
        for cs3, d3 in ((c3a, False), (c3b, dup3)):
            v = sp.add(sp.sub(o[2], c), sp.rot(h[2], cs3, w3))  # G3 w - c
            yield from self._two_rotations(pc, v, 0, 1, [cs3], d3, tail=True)

    def _pos_RRR_intersecting_23(self, p: Vec) -> Iterator[tuple[list[JointValue], Any]]:
        h, o, w, c = self.h, self.o, self.w, self.c
        assert c is not None  # the intersecting cases have their meeting point
        # |G1⁻¹ p - c| = |w - c|  (G2 G3 keep c)
        pa = sp.sub(p, o[0])
        c1a, c1b, _, dup1 = sp.sp3_sq(pa, sp.sub(c, o[0]), sp.neg(h[0]), sp.norm2(sp.sub(w, c)))
        wc = sp.sub(w, c)
        for cs1, d1 in ((c1a, False), (c1b, dup1)):
            yc = sp.sub(sp.add(o[0], sp.rot_t(h[0], cs1, pa)), c)  # G1⁻¹ p - c
            yield from self._two_rotations(yc, wc, 1, 2, [cs1], d1, tail=False)

    def _two_rotations(self, target: Vec, v: Vec, i: int, j: int, known: list, dup: Any, tail: bool) -> Iterator[tuple[list[JointValue], Any]]:
        """``R_i R_j v = target`` by SP2 (``R(−h_i, q_i) target = R(h_j, q_j) v``)."""
        h = self.h
        (ai, aj), (bi, bj), _, dupb = sp.sp2(target, sp.neg(h[i]), v, h[j])
        for csi, csj, d in ((ai, aj, dup), (bi, bj, _or(dup, dupb))):
            yield ([csi, csj] + known if tail else known + [csi, csj]), d

    def _pos_RRP_intersecting_12(self, p: Vec) -> Iterator[tuple[list[JointValue], Any]]:
        h, w, c = self.h, self.w, self.c
        assert c is not None  # the intersecting cases have their meeting point
        # |p - c| = |w + q3 h3 - c|
        pc = sp.sub(p, c)
        ta, tb, _, dup3 = sp.line_sphere(sp.sub(w, c), h[2], sp.norm2(pc))
        for t, d3 in ((ta, False), (tb, dup3)):
            v = sp.add(sp.sub(w, c), sp.scale(h[2], t))
            yield from self._two_rotations(pc, v, 0, 1, [t], d3, tail=True)

    def _pos_PRR_parallel_23(self, p: Vec) -> Iterator[tuple[list[JointValue], Any]]:
        h, o, w = self.h, self.o, self.w
        # h2 · (p - q1 h1) = h2 · w
        t = sp.dot(h[1], sp.sub(p, w)) / sp.dot(h[1], h[0])
        y = sp.sub(p, sp.scale(h[0], t))
        yo = sp.sub(y, o[1])
        w3 = sp.sub(w, o[2])
        c3a, c3b, _, dup3 = sp.sp3_sq(w3, sp.sub(o[1], o[2]), h[2], sp.norm2(yo))
        for cs3, d3 in ((c3a, False), (c3b, dup3)):
            v = sp.add(sp.sub(o[2], o[1]), sp.rot(h[2], cs3, w3))
            yield [t, sp.sp1(v, yo, h[1]), cs3], d3

    def _pos_PRR_intersecting_23(self, p: Vec) -> Iterator[tuple[list[JointValue], Any]]:
        h, w, c = self.h, self.w, self.c
        assert c is not None  # the intersecting cases have their meeting point
        # |p - q1 h1 - c| = |w - c|
        ta, tb, _, dup1 = sp.line_sphere(sp.sub(p, c), sp.neg(h[0]), sp.norm2(sp.sub(w, c)))
        wc = sp.sub(w, c)
        for t, d1 in ((ta, False), (tb, dup1)):
            yc = sp.sub(sp.sub(p, sp.scale(h[0], t)), c)
            yield from self._two_rotations(yc, wc, 1, 2, [t], d1, tail=False)

    def _linear_setup(self) -> None:
        """Constant matrices of the cases with two or three prismatic joints."""
        H: FloatArray = np.array(self.h[:3])
        if self.position == "PPP":
            self._inv = np.linalg.inv(H.T)  # p - w = H^T q
        elif self.position == "RPP":
            self._n = _v(np.cross(H[1], H[2]) / np.linalg.norm(np.cross(H[1], H[2])))
            A = H[1:].T  # (3, 2)
            self._pinv = np.linalg.pinv(A)
        else:  # PPR
            self._n = _v(np.cross(H[0], H[1]) / np.linalg.norm(np.cross(H[0], H[1])))
            self._pinv = np.linalg.pinv(H[:2].T)

    def _solve2(self, r: Vec) -> tuple[Any, Any]:
        m = self._pinv
        return (
            float(m[0, 0]) * r[0] + float(m[0, 1]) * r[1] + float(m[0, 2]) * r[2],
            float(m[1, 0]) * r[0] + float(m[1, 1]) * r[1] + float(m[1, 2]) * r[2],
        )

    def _pos_PPP(self, p: Vec) -> Iterator[tuple[list[JointValue], Any]]:
        m = self._inv
        r = sp.sub(p, self.w)
        q = [float(m[k, 0]) * r[0] + float(m[k, 1]) * r[1] + float(m[k, 2]) * r[2] for k in range(3)]
        yield q, False

    def _pos_RPP(self, p: Vec) -> Iterator[tuple[list[JointValue], Any]]:
        h, o, w, n = self.h, self.o, self.w, self._n
        # n · G1⁻¹ p = n · w with n normal to h2 and h3
        pa = sp.sub(p, o[0])
        c1a, c1b, _, dup1 = sp.sp4(n, pa, sp.neg(h[0]), sp.dot(n, sp.sub(w, o[0])))
        for cs1, d1 in ((c1a, False), (c1b, dup1)):
            y = sp.add(o[0], sp.rot_t(h[0], cs1, pa))
            t2, t3 = self._solve2(sp.sub(y, w))
            yield [cs1, t2, t3], d1

    def _pos_PPR(self, p: Vec) -> Iterator[tuple[list[JointValue], Any]]:
        h, o, w, n = self.h, self.o, self.w, self._n
        # n · G3 w = n · p with n normal to h1 and h2
        w3 = sp.sub(w, o[2])
        c3a, c3b, _, dup3 = sp.sp4(n, w3, h[2], sp.dot(n, sp.sub(p, o[2])))
        for cs3, d3 in ((c3a, False), (c3b, dup3)):
            v = sp.add(o[2], sp.rot(h[2], cs3, w3))
            t1, t2 = self._solve2(sp.sub(p, v))
            yield [t1, t2, cs3], d3


# --------------------------------------------------------------------------- three parallel axes


def _signs(h: list[Vec], ref: int, idx: tuple[int, ...]) -> list[float]:
    return [1.0 if sp.dot(h[k], h[ref]) > 0 else -1.0 for k in idx]


def _cs_pow(cs: tuple[Any, Any], sign: float) -> tuple[Any, Any]:
    return cs if sign > 0 else (cs[0], -cs[1])


class ThreeParallelInner(Decomposition):
    """Axes 2, 3, 4 parallel and axes 5, 6 meeting in u (the UR family); all joints revolute."""

    kind = "three_parallel_inner"

    def __init__(self, chain: ScrewChain, inverse_target: bool, u: FloatArray):
        super().__init__(chain, inverse_target)
        self.position = ""
        self.u = _v(u / self.length)
        self.u_tool = self.in_tool(u)
        h = self.h
        self.u6 = self.tool_dir(chain.h[5])
        self.s = _signs(h, 1, (1, 2, 3))  # h_k = s_k h2
        self.x2 = _perpendicular(h[1])
        self.RM = tuple(float(v) for v in self._home_R.ravel())

    def _leaves(self, target: Target) -> Iterator[Leaf]:
        h, o, s = self.h, self.o, self.s
        pu = target.point(self.u_tool)
        pa = sp.sub(pu, o[0])
        c1a, c1b, _, dup1 = sp.sp4(h[1], pa, sp.neg(h[0]), sp.dot(h[1], sp.sub(self.u, o[0])))
        a6 = sp.mat_vec(target.r, self.u6)  # R_T R_Mᵀ h6
        uo4 = sp.sub(self.u, o[3])
        o43 = sp.sub(o[3], o[2])
        o23 = sp.sub(o[1], o[2])
        for cs1, d1 in ((c1a, False), (c1b, dup1)):
            ra6 = sp.rot_t(h[0], cs1, a6)  # R_a h6 with R_a = R1ᵀ R_T R_Mᵀ = R(h2, θ) R5 R6
            c5a, c5b, _, dup5 = sp.sp4(h[1], h[5], h[4], sp.dot(h[1], ra6))
            # R_aᵀ h2 = R_M R_Tᵀ R1 h2
            rah2 = sp.mat_vec(self.RM, sp.mat_t_vec(target.r, sp.rot(h[0], cs1, h[1])))
            y = sp.add(o[0], sp.rot_t(h[0], cs1, pa))  # G1⁻¹ p_u
            for cs5, d5 in ((c5a, d1), (c5b, _or(d1, dup5))):
                cs6 = sp.sp1(rah2, sp.rot_t(h[4], cs5, h[1]), h[5])
                # θ: R(h2, θ) x2 = R_a R6ᵀ R5ᵀ x2
                v = sp.rot_t(h[5], cs6, sp.rot_t(h[4], cs5, self.x2))
                rv = sp.rot_t(h[0], cs1, sp.mat_vec(target.r, sp.mat_t_vec(self.RM, v)))
                cst = sp.sp1(self.x2, rv, h[1])
                z = sp.sub(y, sp.rot(h[1], cst, uo4))  # G2 G3 o4
                zo = sp.sub(z, o[1])
                c3a, c3b, _, dup3 = sp.sp3_sq(o43, o23, h[2], sp.norm2(zo))
                for cs3, d3 in ((c3a, d5), (c3b, _or(d5, dup3))):
                    vv = sp.sub(sp.rot(h[2], cs3, o43), o23)  # G3 o4 - o2
                    cs2 = sp.sp1(vv, zo, h[1])
                    # θ = q2 + s3 q3 + s4 q4
                    rest = sp.cs_div(sp.cs_div(cst, cs2), _cs_pow(cs3, s[1]))
                    cs4 = _cs_pow(rest, s[2])
                    yield [cs1, cs2, cs3, cs4, cs5, cs6], d3


class ThreeParallelOuter(Decomposition):
    """Axes 1, 2, 3 parallel and axes 5, 6 meeting in u; all joints revolute."""

    kind = "three_parallel_outer"

    def __init__(self, chain: ScrewChain, inverse_target: bool, u: FloatArray):
        super().__init__(chain, inverse_target)
        self.position = ""
        self.u = _v(u / self.length)
        self.u_tool = self.in_tool(u)
        h = self.h
        self.s = _signs(h, 0, (0, 1, 2))
        self.x1 = _perpendicular(h[0])
        self.RM = tuple(float(v) for v in self._home_R.ravel())

    def _leaves(self, target: Target) -> Iterator[Leaf]:
        h, o, s = self.h, self.o, self.s
        pu = target.point(self.u_tool)
        uo4 = sp.sub(self.u, o[3])
        c4a, c4b, _, dup4 = sp.sp4(h[0], uo4, h[3], sp.dot(h[0], sp.sub(pu, o[3])))
        rth1 = sp.mat_vec(self.RM, sp.mat_t_vec(target.r, h[0]))  # R_tᵀ h1, R_t = R_T R_Mᵀ
        o32 = sp.sub(o[2], o[1])
        o12 = sp.sub(o[0], o[1])
        for cs4, d4 in ((c4a, False), (c4b, dup4)):
            v4 = sp.add(o[3], sp.rot(h[3], cs4, uo4))  # G4 u
            r4h1 = sp.rot_t(h[3], cs4, h[0])
            (a5, a6), (b5, b6), _, dup56 = sp.sp2(r4h1, sp.neg(h[4]), rth1, h[5])
            for cs5, cs6, d56 in ((a5, a6, d4), (b5, b6, _or(d4, dup56))):
                # θ: R(h1, θ) x1 = R_t R6ᵀ R5ᵀ R4ᵀ x1
                v = sp.rot_t(h[3], cs4, self.x1)
                v = sp.rot_t(h[5], cs6, sp.rot_t(h[4], cs5, v))
                rv = sp.mat_vec(target.r, sp.mat_t_vec(self.RM, v))
                cst = sp.sp1(self.x1, rv, h[0])
                z = sp.sub(pu, sp.rot(h[0], cst, sp.sub(v4, o[2])))  # G1 G2 o3
                zo = sp.sub(z, o[0])
                c2a, c2b, _, dup2 = sp.sp3_sq(o32, o12, h[1], sp.norm2(zo))
                for cs2, d2 in ((c2a, d56), (c2b, _or(d56, dup2))):
                    uu = sp.sub(sp.rot(h[1], cs2, o32), o12)  # G2 o3 - o1
                    cs1 = sp.sp1(uu, zo, h[0])
                    rest = sp.cs_div(sp.cs_div(cst, cs1), _cs_pow(cs2, s[1]))
                    cs3 = _cs_pow(rest, s[2])
                    yield [cs1, cs2, cs3, cs4, cs5, cs6], d2
