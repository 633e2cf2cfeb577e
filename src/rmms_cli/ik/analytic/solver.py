"""Every solution of a decomposable arm: candidates, Newton polish, FK verification, joint limits.

For a target pose the pipeline is

1. **candidates**: the family's decomposition (:mod:`rmms_cli.ik.analytic.decompose`) gives one
   joint vector per branch of its subproblems (up to 8), for all targets of a batch at once
   (numpy, in blocks of :data:`BLOCK`) or for one target with Python floats;
2. **verification** by the forward kinematics of the DH table (:func:`rmms_cli.kinematics.fk.fk`
   for a batch, the same product in Python floats for one target): position error
   ``|p − p_d|`` (m) and orientation error, the angle of ``R_dᵀ R`` (rad);
3. **polish**: a candidate whose scaled error (position / s, s = ``DHTable.length_scale()``,
   and angle) lies between :data:`POLISH_FROM` and :data:`POLISH_UP_TO` gets up to
   :data:`POLISH_STEPS` Newton steps on the real arm (the numeric solver's step,
   :func:`rmms_cli.ik.steps.step`, each kept only while it reduces the error; the solution's
   ``polished`` counts them). This is what makes an arm that is only near its family (solved on
   the nearest exact arm, :mod:`rmms_cli.ik.analytic.tolerant`), or a target next to a
   singularity, exact; a polished candidate that does not converge is dropped and counted
   (``dropped``), never returned;
4. **exact** means both scaled errors ≤ :data:`EXACT_TOL`; anything else (in particular the
   least-squares candidates of an unreachable target) is never reported as a solution;
5. **branches**: exact candidates of a target that agree modulo 2π within
   :data:`~rmms_cli.ik.analytic.turns.BRANCH_TOL` are one branch (the lowest leaf of the
   decomposition keeps it; its index is the branch id);
6. **limits** (:mod:`rmms_cli.ik.analytic.turns`): each branch once, every revolute value moved
   by the multiple of 2π that brings it inside its window nearest to q0 (a joint without limits:
   within π of q0), with the number of its copies inside the limits (``turns``, per joint; the
   product is the branch's number of copies, an exact Python integer); with ``all_turns`` every
   copy instead. Values within :data:`LIMIT_SLACK` outside a limit are put on it. Exact solutions
   with no copy inside the limits are kept apart (``outside``), one representative each;
7. **order**: per target, by the distance from q0 (home when not given) in joint space,
   prismatic joints divided by s (the paper's scaled arm).

The target's rotation is first projected onto SO(3) when it is not orthonormal to 1e-12 (a
matrix read with few digits), and every error refers to the projected target.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rmms_cli.dh.table import DHTable
from rmms_cli.errors import RmmsInputError
from rmms_cli.ik.analytic import turns
from rmms_cli.ik.analytic.classify import Classification, classify
from rmms_cli.ik.analytic.decompose import Decomposition, Target
from rmms_cli.kinematics.fk import column_step, fk
from rmms_cli.spatial import se3
from rmms_cli.typing import FloatArray

#: Largest scaled pose error (position / s, and rad) of a solution.
EXACT_TOL = 1e-10
#: Candidates with a scaled error above this (and below POLISH_UP_TO) are polished.
POLISH_FROM = 1e-13
#: Candidates further off than this are least-squares answers of an unreachable target: not polished.
POLISH_UP_TO = 1e-3
#: Newton steps of the polish (the best iterate is kept; near a singularity Newton converges only linearly).
POLISH_STEPS = 20
#: A value this far outside a joint limit (rad, or scaled length) is put on the limit.
LIMIT_SLACK = 1e-12
#: Targets per block of the vectorized path (keeps the work arrays in the CPU cache).
BLOCK = 2048
#: Most rows one call lists with ``all_turns`` (every 2π copy of every branch of its targets).
MAX_ALL_TURNS = 1 << 20
_TWO_PI = turns.TWO_PI
_ORTHO_TOL = 1e-12
#: (cos α, sin α) of the twists that are quarter or half turns: exact, for the check of candidates (:class:`_Pose`).
_QUARTER_TURNS = {0.0: (1.0, 0.0), 0.5 * math.pi: (0.0, 1.0), -0.5 * math.pi: (0.0, -1.0), math.pi: (-1.0, 0.0), -math.pi: (-1.0, 0.0)}
_SCALED_ERROR = operator.itemgetter(3)  # of a candidate [q, pos2, fro2, scaled error, leaf, steps] of the one-target path


@dataclass
class Solutions:
    """Solutions of a batch of B targets (SI).

    The exact solutions inside the limits of target b are rows ``offsets[b]:offsets[b+1]`` of
    ``q``, sorted by distance from q0: each branch once, at its copy nearest to q0 (every copy
    when solved with ``all_turns``); exact solutions that have no copy inside the limits are
    rows ``outside_offsets[b]:outside_offsets[b+1]`` of ``outside_q`` (one representative each,
    the copy nearest to the limits, also sorted).

    Attributes
    ----------
    q, position_error, orientation_error
        (M, N), (M,), (M,): the solutions and their errors (m, rad).
    offsets
        (B + 1,) start of each target's rows.
    outside_q, outside_position_error, outside_orientation_error, outside_offsets
        The same for the exact solutions outside the limits.
    best_q, best_position_error, best_orientation_error
        (B, N), (B,), (B,): per target the candidate with the smallest error (a least-squares
        answer when the target is out of reach), as found, not wrapped.
    family
        The family's name.
    branch, outside_branch
        (M,), (M_out,): the branch of each row, the index of the decomposition's leaf that gave
        it (0 to 7; the same leaf gives the same kind of solution at every target).
    turns
        (M, N) int: how many 2π copies of the row's value fit each joint's window (1 for a
        prismatic joint and a joint without limits); :meth:`copies` multiplies them.
    polished, outside_polished
        (M,), (M_out,) int: the Newton steps the row's candidate took on the real arm (0: exact as found).
    dropped
        (B,) int: polished candidates of each target that did not converge, never returned.
    all_turns
        True when the rows are every copy of every branch.
    """

    q: FloatArray
    position_error: FloatArray
    orientation_error: FloatArray
    offsets: np.ndarray
    outside_q: FloatArray
    outside_position_error: FloatArray
    outside_orientation_error: FloatArray
    outside_offsets: np.ndarray
    best_q: FloatArray
    best_position_error: FloatArray
    best_orientation_error: FloatArray
    family: str
    extra: dict = field(default_factory=dict)
    branch: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    outside_branch: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    turns: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), dtype=np.int64))
    polished: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    outside_polished: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    dropped: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    all_turns: bool = False

    @property
    def counts(self) -> np.ndarray:
        """(B,) number of solutions inside the limits per target (branches; copies with ``all_turns``)."""
        return np.diff(self.offsets)

    def per_target(self) -> list[FloatArray]:
        """The (k, N) solution arrays of every target."""
        return np.split(self.q, self.offsets[1:-1]) if len(self.offsets) > 1 else []

    def of(self, b: int) -> FloatArray:
        return self.q[self.offsets[b] : self.offsets[b + 1]]

    def copies(self, rows: slice | None = None) -> list[int]:
        """The number of 2π copies inside the limits of each row's branch (exact Python integers)."""
        return turns.copies(self.turns if rows is None else self.turns[rows])


class AnalyticSolver:
    """The closed-form solver of one arm (classify once, solve many targets).

    Parameters
    ----------
    dh
        The arm (SI).
    fix
        ``(joint, value)`` (0-based joint, rad or m): lock this joint of a 7-joint arm.
    family_tol
        How near a family the arm may be (:func:`~rmms_cli.ik.analytic.classify.classify`; None:
        :data:`~rmms_cli.ik.analytic.tolerant.FAMILY_TOL`): an arm within it is solved on the
        nearest exact arm and each solution polished on the real one.
    general
        A six-revolute arm with no closed form is solved by the general 6R solver
        (:mod:`~rmms_cli.ik.analytic.general6r_family`: every solution, up to 16, slower than a family).

    Attributes
    ----------
    classification
        The family, or the reason there is none (``decomposition`` None: :meth:`solve` raises).
    """

    def __init__(self, dh: DHTable, fix: tuple[int, float] | None = None, family_tol: float | None = None,
                 general: bool = False):
        self.dh = dh
        self.fix = fix
        self.family_tol = family_tol
        self.classification: Classification = classify(dh, fix, family_tol)
        if general and self.classification.decomposition is None:
            from rmms_cli.ik.analytic import general6r_family

            if general6r_family.applies(dh, self.classification.reason, fix):
                self.classification = Classification(general6r_family.General6R(dh))  # type: ignore[arg-type]
        self.n = dh.n_joints
        self.scale = float(dh.length_scale())
        lo, hi = dh.limits[:, 0], dh.limits[:, 1]
        self.lo = lo.copy()
        self.hi = hi.copy()
        self.prismatic = dh.prismatic.copy()
        if fix is not None:  # the locked joint keeps exactly its value (one copy, no 2π multiples)
            j, value = fix
            if not lo[j] <= value <= hi[j]:
                raise RmmsInputError(
                    f"joint {j + 1} is locked at {value:g}, outside its limits [{lo[j]:g}, {hi[j]:g}]", source="--fix"
                )
            self.lo[j] = self.hi[j] = float(value)
        self.bounded = np.isfinite(self.lo) & np.isfinite(self.hi)
        # the same as Python lists for the one-target path (0 prismatic, 1 revolute without limits, 2 bounded)
        self._kinds = [0 if p else (2 if b else 1) for p, b in zip(self.prismatic.tolist(), self.bounded.tolist())]
        self._lo_list, self._hi_list = self.lo.tolist(), self.hi.tolist()
        # per joint for _window: kind, limits, and the limits widened by the slack (rad; m for prismatic)
        slack = [LIMIT_SLACK * self.scale if k == 0 else LIMIT_SLACK for k in self._kinds]
        self._window_rows = [(k, lo_, hi_, lo_ - sl, hi_ + sl) for k, lo_, hi_, sl in zip(self._kinds, self._lo_list, self._hi_list, slack)]
        self.col_scale = np.where(dh.prismatic, self.scale, 1.0)
        self._any_prismatic = bool(self.prismatic.any())
        self._col_scale_list = self.col_scale.tolist()
        free = ~self.prismatic & ~self.bounded
        self._clip_lo = np.where(np.isfinite(self.lo) & ~free, self.lo, -np.inf)
        self._clip_hi = np.where(np.isfinite(self.hi) & ~free, self.hi, np.inf)
        self._pose_errors = _Pose(dh)
        self._print_weights = (1.0 + np.arange(self.n) / (self.n + math.pi)).tolist()  # as turns.distinct
        self._print_bound = turns.BRANCH_TOL * sum(self._print_weights) * (1.0 + 1e-6) + 1e-13 * 4.0 * sum(self._print_weights)
        self._pos_tol2 = (EXACT_TOL * self.scale) ** 2
        d = self.classification.decomposition
        if d is not None:
            self._lines = list(d.chain.joints)  # the joint of the arm each line of the decomposition is
            self._revolute_line = [not bool(d.chain.prismatic[k]) for k in range(6)]
            self._length = d.length
            self._as_is = self.fix is None and self._lines == list(range(6)) and all(self._revolute_line)

    @property
    def decomposition(self) -> Decomposition:
        d = self.classification.decomposition
        if d is None:
            raise RmmsInputError(f"analytic IK is not available for this arm: {self.classification.reason}", source="--method analytic")
        return d

    @property
    def family(self) -> str | None:
        return self.classification.name

    def _joint_values(self, values: list) -> list:
        """A leaf's values in the arm's joint order: (cos, sin) for revolute, metres for prismatic."""
        if self._as_is:  # the lines are the joints, all revolute
            return values
        out: list = [None] * self.n
        for line, v in enumerate(values):
            out[self._lines[line]] = v if self._revolute_line[line] else v * self._length
        if self.fix is not None:
            j, value = self.fix
            out[j] = float(value) if self.prismatic[j] else (math.cos(value), math.sin(value))
        return out

    def _scaled_error(self, pos2: FloatArray, fro2: FloatArray) -> FloatArray:
        """max(position / s, angle), with the angle from the Frobenius distance (see :func:`_angle_from_fro2`)."""
        return np.maximum(np.sqrt(pos2) / self.scale, np.sqrt(0.5 * fro2))

    # ------------------------------------------------------------------ batch

    def solve(self, world_T_targets: FloatArray, q0: FloatArray | None = None, *, screened: bool = False,
              all_turns: bool = False) -> Solutions:
        """Every solution of each of B targets (B, 4, 4), vectorized.

        Parameters
        ----------
        world_T_targets
            (B, 4, 4) rigid poses (m); rotations are projected onto SO(3) when needed.
        q0
            None (home), (N,) or (B, N): each branch comes at its copy nearest to it, and the
            solutions are sorted by distance from it.
        screened
            True when every rotation is known to be orthonormal to rounding (a batch job's targets:
            projected or made from angles): the test for projection is not run again.
        all_turns
            Every 2π copy inside the limits instead of each branch once.

        Raises
        ------
        RmmsInputError
            With ``all_turns``, when the copies number more than :data:`MAX_ALL_TURNS`.
        """
        d = self.decomposition
        T = np.asarray(world_T_targets, dtype=float)
        if not screened:
            T = _projected(T)
        B, N = T.shape[0], self.n
        chunks = [self._candidates_block(d, T[start : start + BLOCK]) for start in range(0, B, BLOCK)]
        if chunks:
            Q, pos2, fro2, dup = (np.concatenate(parts) for parts in zip(*chunks))
        else:
            Q, pos2, fro2, dup = np.empty((0, 0, N)), np.empty((0, 0)), np.empty((0, 0)), np.empty((0, 0), dtype=bool)
        K = Q.shape[1]
        if self.classification.tolerant:  # branches that meet on the exact arm may be apart on this one
            dup = np.zeros_like(dup)
        err = self._scaled_error(pos2, fro2)
        polish = (err > POLISH_FROM) & (err <= POLISH_UP_TO) & ~dup
        steps = np.zeros((B, K), dtype=np.int64)
        if polish.any():
            bi, ki = np.nonzero(polish)
            q_new, p_new, f_new, n_new = self._polish(Q[bi, ki], T[bi], pos2[bi, ki], fro2[bi, ki])
            Q[bi, ki], pos2[bi, ki], fro2[bi, ki], steps[bi, ki] = q_new, p_new, f_new, n_new
            err[bi, ki] = self._scaled_error(p_new, f_new)
        live_err = np.where(dup, np.inf, err)
        best = np.argmin(live_err, axis=1) if K else np.zeros(B, dtype=np.int64)
        rows = np.arange(B)
        exact = live_err <= EXACT_TOL
        dropped = np.count_nonzero(polish & ~exact, axis=1) if K else np.zeros(B, dtype=np.int64)
        exact = turns.distinct(Q, exact, self.prismatic, self.scale)
        if K:
            best_q, best_p, best_f = Q[rows, best], pos2[rows, best], fro2[rows, best]
        else:
            best_q, best_p, best_f = np.zeros((B, N)), np.full(B, np.inf), np.full(B, np.inf)
        bt, bk = np.nonzero(exact)
        sol = self._assemble(Q[bt, bk], bt, bk, pos2[bt, bk], fro2[bt, bk], B, q0, all_turns, steps[bt, bk])
        sol.best_q, sol.best_position_error, sol.best_orientation_error = best_q, np.sqrt(best_p), _angle_from_fro2(best_f)
        sol.dropped = dropped.astype(np.int64)
        return sol

    def reachable(self, world_T_targets: FloatArray) -> np.ndarray:
        """(B,) True where a target has at least one exact solution inside the limits."""
        return self.solve(world_T_targets).counts > 0

    def _candidates_block(self, d: Decomposition, T: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, np.ndarray]:
        """Candidates (B, K, N) of a block of targets, their squared errors (B, K) and duplicate flags.

        The errors are those of the forward kinematics (:class:`_Pose`, on arrays: the same numbers
        as the one-target path on floats).
        """
        target = Target.from_matrix(T)
        leaves = d.candidates(target)
        B, K, N = T.shape[0], len(leaves), self.n
        Q = np.empty((K, N, B))  # filled row by row (contiguous), returned as a (B, K, N) view
        pos2 = np.empty((K, B))
        fro2 = np.empty((K, B))
        dup = np.zeros((K, B), dtype=bool)
        joints = [self._joint_values(values) for values, _ in leaves]
        for k, ((_, dflag), joint, (p2, f2)) in enumerate(zip(leaves, joints, self._pose_errors(joints, target))):
            pos2[k], fro2[k] = p2, f2
            for j, v in enumerate(joint):
                if self.prismatic[j]:
                    Q[k, j] = v
                else:
                    np.arctan2(v[1], v[0], out=Q[k, j])
            dup[k] = dflag
        return Q.transpose(2, 0, 1), pos2.T, fro2.T, dup.T

    def _errors(self, Q: FloatArray, T: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Squared position and Frobenius errors (M,) of joint vectors Q (M, N) against targets T (M, 4, 4).

        By :func:`rmms_cli.kinematics.fk.fk` (its batch form; one joint vector: its single form).
        """
        F = fk(self.dh, Q) if Q.shape[0] != 1 else fk(self.dh, Q[0])[None]
        D = F[:, :3, :] - T[:, :3, :]
        D *= D
        return D[:, :, 3].sum(axis=1), D[:, :, :3].sum(axis=(1, 2))

    def _polish(self, Q: FloatArray, T: FloatArray, pos2: FloatArray, fro2: FloatArray
                ) -> tuple[FloatArray, FloatArray, FloatArray, np.ndarray]:
        """Up to :data:`POLISH_STEPS` Newton steps on rows of Q; each row's best iterate, and the steps that led to it.

        The step is the numeric solver's (:func:`rmms_cli.ik.steps.step`, the paper's Newton step
        with λ = 0) on the scaled arm: the position rows of the geometric Jacobian and of the pose
        error divided by s. Every step is taken (near a singularity the first one may increase the
        error before the next ones converge), and the row ends with its smallest scaled error: never
        worse than it started. A row stops once its error is below :data:`POLISH_FROM`. A locked
        joint (``fix``) does not move.
        """
        from rmms_cli.ik.steps import pose_error, step
        from rmms_cli.kinematics.jacobian import geometric_jacobian

        best_q, pos2, fro2 = Q.copy(), pos2.copy(), fro2.copy()
        current = Q.copy()
        taken = np.zeros(Q.shape[0], dtype=np.int64)
        err = self._scaled_error(pos2, fro2)
        locked = self.fix[0] if self.fix is not None else None
        live = err > POLISH_FROM
        for k in range(POLISH_STEPS):
            idx = np.flatnonzero(live)
            if not idx.size:
                break
            q = current[idx]
            one = idx.size == 1
            F = fk(self.dh, q[0])[None] if one else fk(self.dh, q)
            J = geometric_jacobian(self.dh, q[0])[None] if one else geometric_jacobian(self.dh, q)
            J[:, :3, :] /= self.scale
            if locked is not None:
                J[:, :, locked] = 0.0
            trial = q + step(J, pose_error(F, T[idx], self.scale))
            p2, f2 = self._errors(trial, T[idx])
            e2 = self._scaled_error(p2, f2)
            finite = np.all(np.isfinite(trial), axis=1) & np.isfinite(e2)
            better = finite & (e2 < err[idx])
            keep = idx[better]
            best_q[keep], pos2[keep], fro2[keep], err[keep], taken[keep] = trial[better], p2[better], f2[better], e2[better], k + 1
            current[idx[finite]] = trial[finite]
            live[idx[~finite]] = False
            live[keep] = err[keep] > POLISH_FROM
        return best_q, pos2, fro2, taken

    def _assemble(
        self, Qe: FloatArray, tidx: np.ndarray, leaf: np.ndarray, pos2: FloatArray, fro2: FloatArray, B: int,
        q0: FloatArray | None, all_turns: bool, steps: np.ndarray,
    ) -> Solutions:
        """Wrap the exact candidates (M, N) of targets tidx (M,) into the limits (:mod:`.turns`), sort by distance from q0."""
        lo, hi, two_pi = self.lo, self.hi, _TWO_PI
        slack = LIMIT_SLACK * self.col_scale
        revolute = ~self.prismatic
        bnd = revolute & self.bounded
        free = revolute & ~self.bounded
        kmin, kmax, count = turns.windows(Qe, lo, hi, bnd, self.prismatic, slack)
        inside = np.all(count > 0, axis=1)
        src = np.flatnonzero(inside)
        ref = None if q0 is None else np.asarray(q0, dtype=float)
        ref_in = ref[tidx[src]] if ref is not None and ref.ndim == 2 else ref
        if all_turns:
            self._check_all_turns(count[src], tidx[src])
            lowest = turns.nearest_copies(Qe[src], ref_in, kmin[src], kmin[src], free)  # the first copy of each
            Q, k = turns.expand(lowest, count[src])
            src = src[k]
        else:
            Q = turns.nearest_copies(Qe[src], ref_in, kmin[src], kmax[src], free)
        Q = np.clip(Q, self._clip_lo, self._clip_hi)
        out = np.flatnonzero(~inside)
        Qo = Qe[out].copy()
        if free.any():
            Qo[:, free] = np.remainder(Qo[:, free] + math.pi, two_pi) - math.pi
        if bnd.any() and out.size:
            above = Qo[:, bnd] + two_pi * kmin[out][:, bnd]  # the lowest copy inside (or above) the window
            below = above - two_pi
            Qo[:, bnd] = np.where(lo[bnd] - below <= above - hi[bnd], below, above)
        pe, re = np.sqrt(pos2), _angle_from_fro2(fro2)  # of the M candidates, before they are copied
        pick, off = self._sorted(Q, tidx[src], B, q0)
        q, src = Q[pick], src[pick]
        pick, offo = self._sorted(Qo, tidx[out], B, q0)
        qo, out = Qo[pick], out[pick]
        N = self.n
        return Solutions(
            q, pe[src], re[src], off, qo, pe[out], re[out], offo,
            np.zeros((B, N)), np.zeros(B), np.zeros(B), self.family or "",
            branch=leaf[src].astype(np.int64), outside_branch=leaf[out].astype(np.int64), turns=count[src],
            polished=steps[src].astype(np.int64), outside_polished=steps[out].astype(np.int64), dropped=np.zeros(B, dtype=np.int64), all_turns=all_turns,
        )

    @staticmethod
    def _check_all_turns(count: np.ndarray, t: np.ndarray) -> None:
        """Refuse to list more than :data:`MAX_ALL_TURNS` copies (counted exactly, before any is made)."""
        per_target: dict[int, int] = {}
        for b, c in zip(t.tolist(), turns.copies(count)):
            per_target[b] = per_target.get(b, 0) + c
        total = sum(per_target.values())
        if total > MAX_ALL_TURNS:
            b = max(per_target, key=per_target.__getitem__)
            together = f" ({total} for the {len(per_target)} targets solved together)" if len(per_target) > 1 else ""
            raise RmmsInputError(
                f"target {b + 1} has {per_target[b]} solutions inside the joint limits counting every 2π copy"
                f"{together}; --all-turns lists at most {MAX_ALL_TURNS} "
                "at once: solve without --all-turns (each branch once), fewer targets at once (--chunk-size), or narrow the limits",
                source="--all-turns",
            )

    def _sorted(self, Q: FloatArray, t: np.ndarray, B: int, q0: FloatArray | None) -> tuple[np.ndarray, np.ndarray]:
        """The order of the rows of Q grouped by target (t is non-decreasing), sorted by distance from q0
        within each target, and the (B + 1,) offsets of the targets."""
        counts = np.bincount(t, minlength=B)
        offsets = np.zeros(B + 1, dtype=np.int64)
        np.cumsum(counts, out=offsets[1:])
        if Q.shape[0] <= 1:
            return np.arange(Q.shape[0]), offsets
        diff = Q
        if q0 is not None:
            ref = np.asarray(q0, dtype=float)
            diff = diff - (ref[t] if ref.ndim == 2 else ref)
        if self._any_prismatic:
            diff = diff / self.col_scale
        dist = np.einsum("ij,ij->i", diff, diff)
        width = int(counts.max())
        if width == 1:
            return np.arange(Q.shape[0]), offsets
        D = np.full((B, width), np.inf)
        slot = np.arange(t.size) - offsets[t]
        D[t, slot] = dist
        order = np.argsort(D, axis=1, kind="stable")
        pick = (offsets[:-1, None] + order)[np.arange(width)[None, :] < counts[:, None]]
        return pick, offsets

    # ------------------------------------------------------------------ one target, Python floats

    def solve_one(self, world_T_target: FloatArray, q0: FloatArray | None = None, *, all_turns: bool = False) -> Solutions:
        """Every solution of one target (4, 4): the same answer as ``solve(T[None], q0)``, on Python floats.

        With ``all_turns`` the batch path itself (the copies are made by numpy).
        """
        if all_turns:
            return self.solve(np.asarray(world_T_target, dtype=float)[None], q0, all_turns=True)
        N = self.n
        inside, outside, best, dropped = self._one(world_T_target, q0)
        k, m = len(inside), len(outside)
        q_in = np.array([c[0] for c in inside]) if inside else np.empty((0, N))
        q_out = np.array([o[0] for o in outside]) if outside else np.empty((0, N))
        # the errors of the solutions inside, outside, and of the best candidate, in one array each (elementwise)
        pos = np.sqrt(np.array([c[1] for c in inside] + [o[1] for o in outside] + [best[1]]))
        rot = _angle_from_fro2(np.array([c[2] for c in inside] + [o[2] for o in outside] + [best[2]]))
        # the integers (branch, steps) of the rows inside and outside, and the drops, in one array (fewer numpy calls)
        ints = np.array([v for c in inside for v in c[3:5]] + [v for o in outside for v in o[3:5]] + [dropped], dtype=np.int64)
        if any(c[5] is not None for c in inside):
            counts = np.array([c[5] or [1] * N for c in inside], dtype=np.int64).reshape(k, N)
        else:
            counts = np.ones((k, N), dtype=np.int64)
        return Solutions(
            q_in, pos[:k], rot[:k], np.array([0, k]), q_out, pos[k:k + m], rot[k:k + m], np.array([0, m]),
            np.array([best[0]]), pos[k + m:], rot[k + m:], self.family or "",
            branch=ints[0:2 * k:2], outside_branch=ints[2 * k:2 * (k + m):2], turns=counts,
            polished=ints[1:2 * k:2], outside_polished=ints[2 * k + 1:2 * (k + m):2], dropped=ints[-1:],
        )

    def solve_one_q(self, world_T_target: FloatArray, q0: FloatArray | None = None, rows: list | None = None) -> FloatArray:
        """``solve_one(T, q0).q`` without the rest of :class:`Solutions` (what :func:`solve_all` returns).

        ``rows``: ``T.tolist()`` when the caller has it already.
        """
        inside = self._one(world_T_target, q0, rows, inside_only=True)[0]
        return np.array([c[0] for c in inside]) if inside else np.empty((0, self.n))

    def _one(
        self, world_T_target: FloatArray, q0: FloatArray | None, rows: list | None = None, inside_only: bool = False
    ) -> tuple[list, list, Any, int]:
        """The work of :meth:`solve_one`: ``(inside, outside, best, dropped)``.

        ``inside``: ``[q, pos2, fro2, branch, steps, turns]`` per branch with a copy inside the limits
        (q at the copy nearest to q0, turns None when every joint has one copy), sorted by distance from
        q0; ``outside``: ``[q, pos2, fro2, branch, steps]`` (empty with ``inside_only``); ``best``: ``[q, pos2,
        fro2, ...]`` of the candidate with the smallest error; ``dropped``: polished candidates that
        did not converge.
        """
        d = self.decomposition
        T = np.asarray(world_T_target, dtype=float)
        if rows is None:
            rows = T.tolist()
        if not se3.orthonormal(T, _ORTHO_TOL):
            T = se3.project_rigid(T)
            rows = T.tolist()
        target = Target.from_rows(rows)
        scale = self.scale
        joint_values, atan2, sqrt = self._joint_values, math.atan2, math.sqrt
        tolerant = self.classification.tolerant  # branches that meet on the exact arm may be apart on this one
        leaves = [(leaf, joint_values(values)) for leaf, (values, dflag) in enumerate(d.candidates(target)) if tolerant or not dflag]
        joints = [j for _, j in leaves]
        cands: list[list[Any]] = []  # [q, pos2, fro2, scaled error, leaf, steps], updated in place by the polish
        for (leaf, joint), (pos2, fro2) in zip(leaves, self._pose_errors(joints, target)):
            q = [v if isinstance(v, float) else atan2(v[1], v[0]) for v in joint]
            cands.append([q, pos2, fro2, max(sqrt(pos2) / scale, sqrt(0.5 * fro2)), leaf, 0])
        dropped = 0
        for c in cands:
            if POLISH_FROM < c[3] <= POLISH_UP_TO:
                Qp, pp, fp, n = self._polish(np.array([c[0]]), T[None], np.array([c[1]]), np.array([c[2]]))
                c[0], c[1], c[2], c[5] = Qp[0].tolist(), float(pp[0]), float(fp[0]), int(n[0])
                c[3] = max(math.sqrt(c[1]) / scale, math.sqrt(0.5 * c[2]))
                dropped += c[3] > EXACT_TOL
        best = min(cands, key=_SCALED_ERROR)
        kept: list = []
        prints: list = []
        fingerprint, bound = self._fingerprint, self._print_bound
        for c in cands:  # each branch once: the first of the exact candidates that agree modulo 2π
            if c[3] > EXACT_TOL:
                continue
            f = fingerprint(c[0])  # as turns.distinct: only candidates this close can be one branch
            if not any(abs(f - g) <= bound and self._same(c[0], k[0]) for k, g in zip(kept, prints)):
                kept.append(c)
                prints.append(f)
        ref = [0.0] * self.n if q0 is None else [float(v) for v in np.asarray(q0, dtype=float).reshape(-1)]
        inside, outside = [], []
        for q, pos2, fro2, _, leaf, steps in kept:
            moved = self._nearest_copy(q, ref)
            if moved is not None:
                inside.append([moved[0], pos2, fro2, leaf, steps, moved[1]])
            elif not inside_only:
                outside.append([self._nearest(q), pos2, fro2, leaf, steps])
        if len(inside) > 1:
            inside.sort(key=self._distance_key(ref))
        if len(outside) > 1:
            outside.sort(key=self._distance_key(ref))
        return inside, outside, best, dropped

    def _fingerprint(self, q: list) -> float:
        """:func:`~rmms_cli.ik.analytic.turns.distinct`'s fingerprint of one joint vector (Python floats)."""
        sin, scale = math.sin, self.scale
        return sum([w * (v / scale if kind == 0 else sin(v)) for v, w, kind in zip(q, self._print_weights, self._kinds)])

    def _same(self, a: list, b: list) -> bool:
        """Whether two joint vectors are one branch (:data:`~rmms_cli.ik.analytic.turns.BRANCH_TOL`, revolute modulo 2π)."""
        remainder, tol, scale = math.remainder, turns.BRANCH_TOL, self.scale
        for x, y, kind in zip(a, b, self._kinds):
            diff = (x - y) / scale if kind == 0 else remainder(x - y, _TWO_PI)
            if abs(diff) > tol:
                return False
        return True

    def _distance_key(self, ref: list) -> Callable[[Sequence[Any]], float]:
        """Sort key of ``(q, ...)`` items: squared distance of q from ref, prismatic scaled."""
        cs = self._col_scale_list  # divided, as the batch does (the same order to the last bit)
        return lambda item: sum([((a - b) / s) ** 2 for a, b, s in zip(item[0], ref, cs)])

    def _nearest_copy(self, q: list, ref: list) -> tuple[list, list | None] | None:
        """q at its copy inside the limits nearest to ref, and the per-joint counts of copies (None: one each).

        None when no copy fits. The scalar form of :func:`~rmms_cli.ik.analytic.turns.windows` and
        :func:`~rmms_cli.ik.analytic.turns.nearest_copies` (the same operations, the same numbers).
        """
        out = []
        count = None
        ceil, floor, rint, two_pi = math.ceil, math.floor, round, _TWO_PI
        for j, (v, r, (kind, lo, hi, lo_slack, hi_slack)) in enumerate(zip(q, ref, self._window_rows)):
            if kind == 2:  # revolute, bounded
                kmin = ceil((lo_slack - v) / two_pi)
                kmax = floor((hi_slack - v) / two_pi)
                if kmax < kmin:
                    return None
                k = rint((r - v) / two_pi)
                v = v + two_pi * float(kmin if k < kmin else (kmax if k > kmax else k))
                out.append(lo if v < lo else (hi if v > hi else v))
                if kmax > kmin:
                    if count is None:
                        count = [1] * self.n
                    count[j] = kmax - kmin + 1
            elif kind == 1:  # revolute without limits: within π of ref
                out.append(v + two_pi * float(rint((r - v) / two_pi)))
            else:  # prismatic
                if not lo_slack <= v <= hi_slack:
                    return None
                out.append(lo if v < lo else (hi if v > hi else v))
        return out, count

    def _nearest(self, q: list) -> list:
        """The copy of q nearest to the limits (for an exact solution with none inside)."""
        out = []
        for j, v in enumerate(q):
            if self.prismatic[j]:
                out.append(v)
            elif not self.bounded[j]:
                out.append(math.remainder(v, _TWO_PI))
            else:
                lo, hi = float(self.lo[j]), float(self.hi[j])
                k = math.ceil((lo - LIMIT_SLACK - v) / _TWO_PI)
                above, below = v + _TWO_PI * k, v + _TWO_PI * (k - 1)
                out.append(below if lo - below <= above - hi else above)
        return out


# ---------------------------------------------------------------------------- helpers


def _projected(T: FloatArray) -> FloatArray:
    """Targets (B, 4, 4), those whose rotation is not orthonormal to :data:`_ORTHO_TOL` replaced by the nearest
    rigid transform (:func:`rmms_cli.spatial.se3.project_rigid`); T itself when none is."""
    bad = ~se3.orthonormal(T, _ORTHO_TOL)
    if not bad.any():
        return T
    T = T.copy()
    T[bad] = se3.project_rigid(T[bad])
    return T


def _angle_from_fro2(fro2: FloatArray) -> FloatArray:
    """The rotation angle (rad) between two rotations from their squared Frobenius distance.

    ``|R − R_d|²_F = 6 − 2 tr(R_dᵀ R) = 8 sin²(θ/2)``, so ``θ = 2 asin(|R − R_d|_F / (2√2))``
    (accurate for small angles, where it matters).
    """
    return 2.0 * np.arcsin(np.minimum(1.0, np.sqrt(np.asarray(fro2, dtype=float) / 8.0)))


class _Pose:
    """Squared pose errors of candidates against a target: the solver's check of the decomposition's answers.

    The forward kinematics ``base · A_1 ⋯ A_N · tool`` of the DH table by the recurrence of every FK
    path of the package, :func:`rmms_cli.kinematics.fk.column_step`, run on the joints'
    ``(cos q, sin q)`` as the decomposition gives them (no trigonometry). Like ``column_step`` it
    takes Python floats (one target: for a handful of candidates numpy calls cost more than the
    arithmetic) or arrays over a batch of targets, with the same operations in the same order, so
    the one-target path and the batch give the same numbers to the last bit. Tested against
    :func:`rmms_cli.kinematics.fk.fk`.

    A twist α that is a quarter or half turn (the float ±π/2, ±π) turns the axes by exactly that
    (cos α and sin α of :data:`_QUARTER_TURNS`), as the solver's check always has.
    """

    def __init__(self, dh: DHTable):
        self.modified = dh.convention == "modified"
        (a, b, c, d), (e, f, g, h), (i, j, k, m) = dh.base[:3].tolist()
        self.base = (a, e, i, b, f, j, c, g, k, d, h, m)  # the columns x, y, z, p of the base, row by row
        theta, alpha = dh.theta.tolist(), dh.alpha.tolist()
        turns = [_QUARTER_TURNS.get(al, (math.cos(al), math.sin(al))) for al in alpha]
        self.rows = list(zip(dh.prismatic.tolist(), [math.cos(th) for th in theta], [math.sin(th) for th in theta],
                             [th != 0.0 for th in theta], dh.d.tolist(), dh.a.tolist(), *zip(*turns)))
        self.tool = None if np.array_equal(dh.tool, np.eye(4)) else dh.tool[:3].tolist()

    def __call__(self, joints: list[list], target: Target) -> list[tuple]:
        """Squared position error (m²) and squared Frobenius distance of the rotations at each joint vector
        (per joint: (cos, sin) of a revolute value, metres of a prismatic one) against ``target``.

        On floats, vectors that begin with the same values (the same objects: the branches of a
        decomposition share them) share that part of the product, computed once (the same
        operations as alone). On arrays (B targets) the three rows of T go through ``column_step``
        together, as (3, B) arrays (elementwise: the same operations), each vector from the base.
        """
        out = []
        modified, step, rows, tool, last = self.modified, column_step, self.rows, self.tool, len(self.rows) - 1
        # shared[i]: how many first values joint vector i has in common with vector i - 1 (floats only)
        shared = [0] * (len(joints) + 1)
        if isinstance(target.p[0], float):
            for i in range(1, len(joints)):
                before, now, k = joints[i - 1], joints[i], 0
                while k < last and before[k] is now[k]:
                    k += 1
                shared[i] = k
        frames = [self.base]  # frames[j]: base · A_1 ⋯ A_j, kept where the next vector needs it
        (r0, r1, r2, r3, r4, r5, r6, r7, r8), (pd0, pd1, pd2) = target.r, target.p
        batch = None if isinstance(pd0, float) else len(pd0)
        for i, joint in enumerate(joints):
            k, keep = shared[i], shared[i + 1]
            del frames[k + 1:]
            x0, x1, x2, y0, y1, y2, z0, z1, z2, p0, p1, p2 = frames[k]
            if batch is not None:  # arrays: the three rows of a column as one (3, B) array, one call per joint
                x, y, z, p = (np.repeat(np.array(col)[:, None], batch, axis=1) for col in ((x0, x1, x2), (y0, y1, y2), (z0, z1, z2), (p0, p1, p2)))
            for j in range(k, last + 1):
                prismatic, cb, sb, shift, d, a, ca, sa = rows[j]
                v = joint[j]
                if prismatic:
                    c, s, d = cb, sb, d + v
                elif shift:  # cos and sin of q + θ
                    c, s = v[0] * cb - v[1] * sb, v[1] * cb + v[0] * sb
                else:
                    c, s = v
                if batch is not None:
                    x, y, z, p = step(x, y, z, p, c, s, d, a, ca, sa, modified)
                    continue
                x0, y0, z0, p0 = step(x0, y0, z0, p0, c, s, d, a, ca, sa, modified)
                x1, y1, z1, p1 = step(x1, y1, z1, p1, c, s, d, a, ca, sa, modified)
                x2, y2, z2, p2 = step(x2, y2, z2, p2, c, s, d, a, ca, sa, modified)
                if j < keep:
                    frames.append((x0, x1, x2, y0, y1, y2, z0, z1, z2, p0, p1, p2))
            if batch is not None:
                (x0, x1, x2), (y0, y1, y2), (z0, z1, z2), (p0, p1, p2) = x, y, z, p
            if tool is not None:  # T · tool, column by column (t_rc: the elements of the tool's first three rows)
                (t00, t01, t02, t03), (t10, t11, t12, t13), (t20, t21, t22, t23) = tool
                x0, y0, z0, p0 = (x0 * t00 + y0 * t10 + z0 * t20, x0 * t01 + y0 * t11 + z0 * t21, x0 * t02 + y0 * t12 + z0 * t22,
                                  x0 * t03 + y0 * t13 + z0 * t23 + p0)
                x1, y1, z1, p1 = (x1 * t00 + y1 * t10 + z1 * t20, x1 * t01 + y1 * t11 + z1 * t21, x1 * t02 + y1 * t12 + z1 * t22,
                                  x1 * t03 + y1 * t13 + z1 * t23 + p1)
                x2, y2, z2, p2 = (x2 * t00 + y2 * t10 + z2 * t20, x2 * t01 + y2 * t11 + z2 * t21, x2 * t02 + y2 * t12 + z2 * t22,
                                  x2 * t03 + y2 * t13 + z2 * t23 + p2)
            e0, e1, e2 = p0 - pd0, p1 - pd1, p2 - pd2
            f0, f1, f2, f3, f4, f5, f6, f7, f8 = x0 - r0, y0 - r1, z0 - r2, x1 - r3, y1 - r4, z1 - r5, x2 - r6, y2 - r7, z2 - r8
            out.append((e0 * e0 + e1 * e1 + e2 * e2,
                        f0 * f0 + f1 * f1 + f2 * f2 + f3 * f3 + f4 * f4 + f5 * f5 + f6 * f6 + f7 * f7 + f8 * f8))
        return out
