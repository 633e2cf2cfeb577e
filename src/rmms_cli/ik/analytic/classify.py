"""Which closed form an arm's inverse kinematics has: the families, from the generated DH table.

A 6-joint arm has a closed-form inverse kinematics when three of its axes meet in a point or
are parallel (and the rest of the arm fits one of the cases below): then the pose equations
split into subproblems (:mod:`rmms_cli.ik.analytic.subproblems`) with up to 8 solutions. The
families (IK-Geo, Elias & Wen; EAIK, Ostermeier et al.), with the arm read from the base or,
reversed, from the tool (:meth:`~rmms_cli.ik.analytic.model.ScrewChain.reversed`):

==============================  ===================================================  ============
family (name)                   condition                                            examples
==============================  ===================================================  ============
``spherical_456+parallel_23``   axes 4-6 meet (spherical wrist), axes 2 ∥ 3          Puma 560, KUKA KR,
                                                                                     ``rmms_6dof``
``spherical_456+parallel_12``   spherical wrist, axes 1 ∥ 2
``spherical_456+intersecting_12``  spherical wrist, axes 1 and 2 meet                Stanford arm (joint 3 P)
``spherical_456+intersecting_23``  spherical wrist, axes 2 and 3 meet
``parallel_234+intersecting_56``   axes 2 ∥ 3 ∥ 4, axes 5 and 6 meet                 UR3/5/10
``parallel_123+intersecting_56``   axes 1 ∥ 2 ∥ 3, axes 5 and 6 meet
``spherical_123+...``           the spherical wrist at the base (the reversed arm)
``parallel_345+intersecting_12``   the UR family, reversed
``parallel_456+intersecting_12``   the last one, reversed
==============================  ===================================================  ============

Prismatic joints are allowed where the position part of a spherical-wrist arm has a closed form
(joints 1-3: RRP with axes 1 and 2 meeting, PRR with axes 2 ∥ 3 or meeting, RPP, PPR, PPP);
the name then ends in ``+prismatic_3`` (the prismatic joints). A 7-joint arm has a closed form
once one joint is locked (``rmms ik --fix``) and the other six form one of the families.

Tolerances are first those of the DH generator (:mod:`rmms_cli.dh.generation`): two lines meet
when they pass within ``REL_TOL`` times the arm's size of each other, and directions are parallel
within ``ANG_TOL`` radians. An arm in no family so is then tried with ``family_tol`` (default
:data:`~rmms_cli.ik.analytic.tolerant.FAMILY_TOL`, rad and of the span of its lines,
:meth:`~rmms_cli.ik.analytic.model.ScrewChain.anchored`): a family found so is decomposed on the
nearest exact arm (:func:`~rmms_cli.ik.analytic.tolerant.snap`), and ``deviation`` says how far
that is. The Newton polish of the solver absorbs the difference, and FK verification rejects
anything that it cannot. :func:`ik_method` is what ``rmms dh`` says of an arm.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rmms_cli.dh.generation import ANG_TOL, REL_TOL
from rmms_cli.dh.table import DHTable
from rmms_cli.ik.analytic.decompose import (
    Decomposition,
    SphericalWrist,
    ThreeParallelInner,
    ThreeParallelOuter,
)
from rmms_cli.ik.analytic.model import ScrewChain
from rmms_cli.typing import FloatArray

#: Two lines closer than this (the angle between a prismatic axis and a plane's normal, or two
#: directions being "independent") count as degenerate for the prismatic position cases.
_INDEPENDENT = 1e-6


@dataclass(frozen=True, eq=False)
class Classification:
    """The outcome of :func:`classify`.

    Attributes
    ----------
    decomposition
        The closed form, or None.
    reason
        Why there is none ("" when there is one).
    """

    decomposition: Decomposition | None
    reason: str = ""
    deviation: float = 0.0

    @property
    def tolerant(self) -> bool:
        """True when the arm is only near its family: solved on the nearest exact arm, then polished on itself."""
        return self.deviation > 0.0

    @property
    def name(self) -> str | None:
        return None if self.decomposition is None else self.decomposition.name

    @property
    def description(self) -> str:
        if self.decomposition is None:
            return ""
        near = f" within {self.deviation:.1e} (polished on this arm)" if self.tolerant else ""
        return self.decomposition.description + near

    @property
    def max_solutions(self) -> int:
        return 0 if self.decomposition is None else self.decomposition.max_solutions


class _Geometry:
    """Relations between the lines of a chain, with the generator's tolerances."""

    def __init__(self, chain: ScrewChain, rel_tol: float = REL_TOL, ang_tol: float = ANG_TOL):
        self.c = chain
        self.tol = rel_tol * chain.scale
        self.ang = ang_tol

    def parallel(self, i: int, j: int) -> bool:
        return float(np.linalg.norm(np.cross(self.c.h[i], self.c.h[j]))) <= self.ang

    def meet(self, i: int, j: int) -> FloatArray | None:
        """The meeting point of lines i and j (not parallel), or None."""
        if self.parallel(i, j):
            return None
        hi, hj, oi, oj = self.c.h[i], self.c.h[j], self.c.o[i], self.c.o[j]
        n = np.cross(hi, hj)
        n2 = float(n @ n)
        d = oj - oi
        if abs(float(d @ n)) / np.sqrt(n2) > self.tol:
            return None
        # closest points: oi + s hi, oj + t hj
        s = float(np.cross(d, hj) @ n) / n2
        t = float(np.cross(d, hi) @ n) / n2
        return 0.5 * ((oi + s * hi) + (oj + t * hj))

    def on_line(self, point: FloatArray, j: int) -> bool:
        return float(np.linalg.norm(np.cross(point - self.c.o[j], self.c.h[j]))) <= self.tol

    def common_point(self, i: int, j: int, k: int) -> FloatArray | None:
        """The point where lines i, j, k meet (consecutive pairs not parallel), or None."""
        p = self.meet(i, j)
        if p is None or self.parallel(j, k) or not self.on_line(p, k):
            return None
        return p

    def all_parallel(self, *idx: int) -> bool:
        return all(self.parallel(idx[0], k) for k in idx[1:])


def _types(chain: ScrewChain, idx: range) -> str:
    return "".join("P" if chain.prismatic[k] else "R" for k in idx)


def _spherical_position(g: _Geometry) -> tuple[str, FloatArray | None] | None:
    """The position case of joints 1-3 (0-based lines 0-2) for a spherical wrist, or None."""
    c = g.c
    t = _types(c, range(3))
    h = c.h
    if t == "RRR":
        if g.parallel(1, 2) and not g.parallel(0, 1):
            return "RRR:parallel_23", None
        if g.parallel(0, 1) and not g.parallel(1, 2):
            return "RRR:parallel_12", None
        p = g.meet(0, 1)
        if p is not None:
            return "RRR:intersecting_12", p
        p = g.meet(1, 2)
        if p is not None:
            return "RRR:intersecting_23", p
        return None
    if t == "RRP":
        p = g.meet(0, 1)
        return ("RRP:intersecting_12", p) if p is not None else None
    if t == "PRR":
        if g.parallel(1, 2) and abs(float(h[0] @ h[1])) > _INDEPENDENT:
            return "PRR:parallel_23", None
        p = g.meet(1, 2)
        return ("PRR:intersecting_23", p) if p is not None else None
    if t == "RPP":
        n = np.cross(h[1], h[2])
        if np.linalg.norm(n) > _INDEPENDENT and np.linalg.norm(np.cross(n / np.linalg.norm(n), h[0])) > _INDEPENDENT:
            return "RPP", None
        return None
    if t == "PPR":
        n = np.cross(h[0], h[1])
        if np.linalg.norm(n) > _INDEPENDENT and np.linalg.norm(np.cross(n / np.linalg.norm(n), h[2])) > _INDEPENDENT:
            return "PPR", None
        return None
    if t == "PPP":
        return ("PPP", None) if abs(float(np.linalg.det(h[:3]))) > _INDEPENDENT else None
    return None


def _forward(chain: ScrewChain, inverse_target: bool, tol: float | None = None) -> Decomposition | None:
    """A decomposition of the 6-line chain read from its base, or None (``tol``: rad and of the arm's size; exact when None)."""
    g = _Geometry(chain) if tol is None else _Geometry(chain, tol, tol)
    revolute = ~chain.prismatic
    if revolute[3:].all():
        w = g.common_point(3, 4, 5)
        if w is not None:
            case = _spherical_position(g)
            if case is not None:
                return SphericalWrist(chain, inverse_target, w, case[0], case[1])
    if revolute.all():
        u = g.meet(4, 5)
        if u is not None:
            if g.all_parallel(1, 2, 3) and not g.parallel(0, 1) and not g.parallel(1, 4):
                return ThreeParallelInner(chain, inverse_target, u)
            if g.all_parallel(0, 1, 2) and not g.parallel(0, 3) and not g.parallel(0, 4):
                return ThreeParallelOuter(chain, inverse_target, u)
    return None


def _label(d: Decomposition, *lines: int) -> str:
    return "".join(str(x) for x in sorted(d.joint_label(k) for k in lines))


def _and(a: int, b: int) -> str:
    lo, hi = sorted((a, b))
    return f"{lo} and {hi}"


def _name(d: Decomposition) -> None:
    """Set the family name and description of a decomposition, in the user's joint numbers."""
    lab = d.joint_label
    prismatic = sorted(lab(k) for k in range(6) if d.chain.prismatic[k])
    if d.kind == "spherical_wrist":
        wrist = sorted(lab(k) for k in (3, 4, 5))
        at = "wrist" if wrist[0] > 1 else "wrist at the base"
        name = f"spherical_{_label(d, 3, 4, 5)}"
        desc = f"spherical {at} (axes {wrist[0]}-{wrist[-1]} meet)"
        case = d.position.split(":")
        if len(case) == 2:
            rel, pair = case[1].rsplit("_", 1)
            i, j = int(pair[0]) - 1, int(pair[1]) - 1
            name += f"+{rel}_{_label(d, i, j)}"
            desc += f", axes {_and(lab(i), lab(j))} " + ("parallel" if rel == "parallel" else "meet")
    elif d.kind == "three_parallel_inner":
        p = sorted(lab(k) for k in (1, 2, 3))
        name = f"parallel_{_label(d, 1, 2, 3)}+intersecting_{_label(d, 4, 5)}"
        desc = f"axes {p[0]}-{p[-1]} parallel, axes {_and(lab(4), lab(5))} meet"
    else:
        p = sorted(lab(k) for k in (0, 1, 2))
        name = f"parallel_{_label(d, 0, 1, 2)}+intersecting_{_label(d, 4, 5)}"
        desc = f"axes {p[0]}-{p[-1]} parallel, axes {_and(lab(4), lab(5))} meet"
    if prismatic:
        name += "+prismatic_" + "".join(map(str, prismatic))
        desc += ", joint" + ("s " if len(prismatic) > 1 else " ") + ", ".join(map(str, prismatic)) + " prismatic"
    d.name = name
    d.description = desc


def _full_rank(chain: ScrewChain) -> bool:
    """Whether the arm moves its tool in all 6 directions somewhere (Jacobian of rank 6 at a generic q).

    A family's conditions can hold on a degenerate arm (three axes through the shoulder point and
    a spherical wrist with the elbow locked: the wrist centre keeps its distance), whose
    solutions form a continuum; the closed forms are not meant for those.
    """
    rng = np.random.default_rng(20240607)
    # the lines by points near the arm, and the arm's own size (ScrewChain.anchored: a DH table of nearly
    # parallel axes is far larger than the arm, and its position columns would look singular)
    anchored = chain.anchored()
    points, size = anchored.o, anchored.scale
    for _ in range(2):
        q = rng.uniform(-np.pi, np.pi, chain.n)
        G = np.eye(4)
        cols = []
        for i in range(chain.n):
            h = G[:3, :3] @ chain.h[i]
            o = G[:3, :3] @ points[i] + G[:3, 3]
            cols.append(np.concatenate([np.zeros(3), h]) if chain.prismatic[i] else np.concatenate([h, np.cross(o / size, h)]))
            G = G @ chain.motion(i, float(q[i]))
        sv = np.linalg.svd(np.array(cols).T, compute_uv=False)
        if sv[-1] > 1e-9 * sv[0]:
            return True
    return False


def _six(chain: ScrewChain, tol: float | None = None) -> Decomposition | None:
    d = _forward(chain, inverse_target=False, tol=tol)
    if d is None:
        d = _forward(chain.reversed(), inverse_target=True, tol=tol)
    if d is not None:
        _name(d)
    return d


def _near(chain: ScrewChain, family_tol: float) -> tuple[Decomposition, float] | None:
    """The family of an arm within ``family_tol`` of one, decomposed on the nearest exact arm (:mod:`.tolerant`)."""
    from rmms_cli.ik.analytic.tolerant import snap

    d = _six(chain.anchored(), family_tol)  # distances relative to the arm's own size
    if d is None:
        return None
    exact, deviation = snap(d)
    e = _forward(exact, d.inverse_target)
    if e is None or e.kind != d.kind or e.position != d.position:
        return None
    _name(e)
    return e, deviation


def _why_not(chain: ScrewChain) -> str:
    """Why a 6-line chain has no closed form here (one clause)."""
    g = _Geometry(chain)
    n = chain.n
    special = []
    for i in range(n - 2):
        rev = not chain.prismatic[i : i + 3].any()
        if rev and g.common_point(i, i + 1, i + 2) is not None:
            special.append(f"axes {i + 1}-{i + 3} meet")
        elif rev and g.all_parallel(i, i + 1, i + 2):
            special.append(f"axes {i + 1}-{i + 3} are parallel")
    if not special:
        return "no three axes meet or are parallel"
    return f"{' and '.join(special)}, but the other joints fit none of the closed forms"


def classify(dh: DHTable, fix: tuple[int, float] | None = None, family_tol: float | None = None) -> Classification:
    """The closed form of an arm's inverse kinematics, if it has one.

    Parameters
    ----------
    dh
        The arm (standard or modified DH table, SI).
    fix
        ``(joint, value)``: lock this joint (0-based) at this value (rad or m) first; for
        7-joint arms.
    family_tol
        An arm whose lines are within this of a family's relations (rad for directions, a
        fraction of the arm's size for distances; :data:`~rmms_cli.ik.analytic.tolerant.FAMILY_TOL`
        when None, 0: exact only) gets that family, decomposed on the nearest exact arm
        (``deviation`` says how far it is).

    Returns
    -------
    Classification
        The decomposition (family name, description, maximal number of solutions) or the reason
        why there is none. Cheap: no target is involved (tens of microseconds).
    """
    chain = ScrewChain.from_dh(dh)
    n = chain.n
    if fix is not None:
        j, value = fix
        if not 0 <= j < n:
            raise ValueError(f"joint {j} out of range for {n} joints")
        chain = chain.locked(j, float(value))
        n -= 1
    if n != 6:
        if fix is None and n == 7:
            return Classification(None, "7 joints: lock one with --fix JOINT=VALUE to solve the other 6 in closed form")
        joints = f"{n} joints" + (" after locking one" if fix is not None else "")
        return Classification(None, f"{joints}; the closed forms are for 6 joints")
    if not _full_rank(chain):
        return Classification(None, "the arm cannot move its tool in all 6 directions (its Jacobian has rank < 6 everywhere)")
    d = _six(chain)
    if d is not None:
        return Classification(d)
    from rmms_cli.ik.analytic.tolerant import FAMILY_TOL

    tol = FAMILY_TOL if family_tol is None else float(family_tol)
    near = _near(chain, tol) if tol > 0.0 else None
    if near is None:
        return Classification(None, _why_not(chain))
    return Classification(near[0], deviation=max(near[1], 1e-300))


def lockable_joints(dh: DHTable) -> list[int]:
    """The joints (0-based) of a 7-joint arm whose locking at generic values leaves a 6-joint closed form.

    Two values that are no multiple of π/2 (0 would line up axes on many arms and hide the family).
    """
    if dh.n_joints != 7:
        return []
    out = []
    for j in range(7):
        if all(classify(dh, (j, v)).decomposition is not None for v in (0.7390851332151607, -2.0943951023931957)):
            out.append(j)
    return out


def summary_line(dh: DHTable) -> str:
    """The line ``rmms dh`` prints under the table: the arm's closed form, or why it has none."""
    c = classify(dh)
    if c.decomposition is not None:
        return f"analytic IK: {c.description}; up to {c.max_solutions} solutions"
    if dh.n_joints == 7:
        joints = [j + 1 for j in lockable_joints(dh)]
        if joints:
            listed = ", ".join(map(str, joints[:-1])) + (" or " if len(joints) > 1 else "") + str(joints[-1])
            return f"analytic IK: with one joint locked (rmms ik --fix J=VALUE, J = {listed}); numeric otherwise"
        return "analytic IK: not available (7 joints, and no joint locked leaves a closed form); numeric only"
    return f"analytic IK: not available ({c.reason}); numeric only"


def ik_method(dh: DHTable) -> dict:
    """What ``rmms ik --method auto`` uses on a full-pose target of this arm, for ``rmms dh --json`` (key ``"ik"``).

    Returns
    -------
    dict
        ``method``: ``"analytic"`` (a closed form), ``"analytic with --fix"`` (a 7-joint arm with a
        lockable joint; ``sr`` without it) or ``"sr"`` (the numeric solver); ``family``: the family's
        name or None; ``near``: how far the arm is from its family (rad, or of its size) when it is
        only near one, else None; ``lockable``: the joints (1-based) that ``--fix`` can lock;
        ``all_solutions``: what ``--all`` (and ``--method analytic``) solve with: ``"analytic"`` (the family),
        ``"general_6r"`` (a six-revolute arm without one: :mod:`~rmms_cli.ik.analytic.general6r_family`)
        or None (``--all`` is refused; with ``lockable`` joints, ``--fix`` makes a closed form).
    """
    from rmms_cli.ik.analytic import general6r_family

    c = classify(dh)
    lockable = [j + 1 for j in lockable_joints(dh)] if c.decomposition is None else []
    method = "analytic" if c.decomposition is not None else ("analytic with --fix" if lockable else "sr")
    every = "analytic" if c.decomposition is not None else (
        general6r_family.NAME if general6r_family.applies(dh, c.reason, None) else None)
    return {"method": method, "family": c.name, "near": c.deviation if c.tolerant else None, "lockable": lockable,
            "all_solutions": every}
