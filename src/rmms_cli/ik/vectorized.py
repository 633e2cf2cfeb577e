"""The vectorized IK solver of :func:`rmms_cli.ik.solve_batch` without numba: one numpy pass per round over every running attempt.

The algorithm is the kernel's (:mod:`rmms_cli.ik.kernel`, described in the
docstring of :mod:`rmms_cli.ik`); this is its second form for batches, built
from the array forms of its steps (:mod:`rmms_cli.ik.steps`, the DH column
step :func:`rmms_cli.kinematics.fk.column_step`, the LAPACK twins of
:mod:`rmms_cli.ik.lapack`). Each row of the vector is one (target, attempt)
with its own iterate, λ, ω history, step length, iteration count and stall
history. A round evaluates every pending trial point, books the attempts that
end, computes new directions and starts new attempts. It records the kernel's
trace (the same keys, one row per iteration), and the tests compare the two
step by step.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rmms_cli.dh.table import DHTable
from rmms_cli.ik import kernel, lapack
from rmms_cli.ik.kernel_linalg import MODE_FIXED, MODE_PINV, MODE_SR
from rmms_cli.ik.options import (
    BACKTRACK_STEP,
    CHOL_RCOND,
    CHOL_SHIFT,
    MAX_BACKTRACK,
    PARALLEL_MAX,
    PARALLEL_MIN,
    SINGULAR_RCOND,
    STALL_FACTOR,
    STALL_WINDOW,
    TRACE_MAX_ROWS,
    IKOptions,
    IKResult,
    failure_message,
    seed_of,
)
from rmms_cli.ik.starts import task_singularity
from rmms_cli.ik.steps import (
    blocked_joints,
    clamp_step,
    limits,
    restart_starts,
    rotation_log,
    rpy_angles,
    singular_nudge,
    sr_lambda,
    svd_step,
    task_error,
    wrap_angle,
)
from rmms_cli.kinematics.fk import column_step, dh_frames
from rmms_cli.kinematics.jacobian import euler_task, task_jacobian, task_rows
from rmms_cli.typing import FloatArray

_NONE = np.iinfo(np.int64).max  # "no attempt" in the per-target attempt numbers


# --------------------------------------------------------------------------- the direction over a stack


def directions(Jr: FloatArray, e: FloatArray, mode: int, fixed: float, omega_prev: FloatArray, lambda0: float, mu: float,
               ) -> tuple[FloatArray, FloatArray, FloatArray, NDArray[np.bool_]]:
    """The array form of :func:`rmms_cli.ik.kernel_linalg.direction` for a stack of problems.

    Parameters
    ----------
    Jr
        (S, M, N) scaled task Jacobians.
    e
        (S, M) scaled task errors.
    mode, fixed, lambda0, mu
        The λ rule (``MODE_SR``, ``MODE_PINV`` or ``MODE_FIXED`` of :mod:`~rmms_cli.ik.kernel_linalg`; the fixed λ
        ``fixed`` a float or one per problem (S,)).
    omega_prev
        (S,) ω at the previous iterate of each attempt (NaN: none).

    Returns
    -------
    dq, omega, lam, singular
        (S, N) directions (scaled joint units), (S,) ω, (S,) λ, (S,) exactly singular.
    """
    S, M, N = Jr.shape
    Jt = np.swapaxes(Jr, -1, -2)
    A = Jr @ Jt if M <= N else Jt @ Jr
    K = A.shape[-1]
    dmax = np.diagonal(A, axis1=-2, axis2=-1).max(axis=-1)
    eye = np.eye(K)
    A = A + (CHOL_SHIFT * dmax)[:, None, None] * eye
    L = lapack.cholesky_lower(A)  # NaN for a matrix that is not positive definite: the SVD path
    piv = np.diagonal(L, axis1=-2, axis2=-1)
    with np.errstate(invalid="ignore"):
        ok = piv.min(axis=-1) ** 2 > CHOL_RCOND * dmax
    omega = np.prod(piv, axis=-1)
    dq = np.zeros((S, N))
    singular = np.zeros(S, dtype=bool)
    bad = np.flatnonzero(~ok)
    if bad.size:
        U, Sv, Vt = np.linalg.svd(Jr[bad], full_matrices=False)
        omega[bad] = np.prod(Sv, axis=-1)
        singular[bad] = Sv[:, -1] <= SINGULAR_RCOND * Sv[:, 0]
    if mode == MODE_PINV:
        lam = np.zeros(S)
    elif mode == MODE_FIXED:
        lam = np.broadcast_to(np.asarray(fixed, dtype=float), (S,)).copy()
    else:
        lam = sr_lambda(omega, omega_prev, lambda0, mu)
    if bad.size:
        dq[bad] = svd_step(U, Sv, Vt, e[bad], lam[bad])
    good = slice(None) if ok.all() else np.flatnonzero(ok)
    Ag, Jg, eg, lg = A[good], Jr[good], e[good], lam[good]
    if Ag.shape[0]:
        if np.any(lg > 0.0):  # J J^T + λI (rare: eq. (10) damps only on a sudden drop of ω)
            Ag = Ag + lg[:, None, None] * eye
        # One LAPACK solve of the stack (as the plain build's twin); the kernel solves with the Cholesky factor.
        if M <= N:
            dq[good] = (lapack.solve_stack(Ag, eg)[:, None, :] @ Jg)[:, 0]
        else:
            dq[good] = lapack.solve_stack(Ag, (eg[:, None, :] @ Jg)[:, 0])
    return dq, omega, lam, singular


def free_directions(Jr: FloatArray, e: FloatArray, blocked: NDArray[np.bool_], lam: FloatArray) -> FloatArray:
    """The array form of :func:`rmms_cli.ik.kernel_linalg.free_direction`: (S, N) directions of the fixed λ (S,) on
    the free columns of Jr (S, M, N), 0 at the blocked joints (S, N).

    Computed on J with the blocked columns zeroed, which leaves the normal matrix of the free columns exactly as it
    is: ``J J^T`` when M ≤ N_free (zero columns add only exact zeros), and ``J^T J`` of the free columns, with the
    blocked rows and columns replaced by ``max(diag) I`` (decoupled; never the smallest pivot of a well-conditioned
    J), when M > N_free. The Cholesky test, the SVD fallback and λ are those of the kernel on the free columns.
    """
    S, M, N = Jr.shape
    n_free = N - blocked.sum(axis=-1)
    Jz = np.where(blocked[:, None, :], 0.0, Jr)
    dq = np.zeros((S, N))
    wide = n_free >= M
    if wide.any():
        dq[wide] = directions(Jz[wide], e[wide], MODE_FIXED, lam[wide], np.zeros(int(wide.sum())), 0.0, 1.0)[0]
    tall = np.flatnonzero(~wide & (n_free > 0))
    if tall.size:
        dq[tall] = _tall_free_directions(Jz[tall], e[tall], blocked[tall], lam[tall])
    dq[blocked] = 0.0
    return dq


def _tall_free_directions(Jz: FloatArray, e: FloatArray, blocked: NDArray[np.bool_], lam: FloatArray) -> FloatArray:
    """(J_f^T J_f + λI)^-1 J_f^T e on the free columns (fewer than the M rows), see :func:`free_directions`."""
    S, M, N = Jz.shape
    A = np.swapaxes(Jz, -1, -2) @ Jz
    diag = np.diagonal(A, axis1=-2, axis2=-1)
    dmax = np.where(blocked, 0.0, diag).max(axis=-1)
    eye = np.eye(N)
    A = A + ((CHOL_SHIFT * dmax)[:, None] * ~blocked)[:, None, :] * eye + (dmax[:, None] * blocked)[:, None, :] * eye
    L = lapack.cholesky_lower(A)
    piv = np.where(blocked, np.inf, np.diagonal(L, axis1=-2, axis2=-1))
    with np.errstate(invalid="ignore"):
        ok = piv.min(axis=-1) ** 2 > CHOL_RCOND * dmax
    out = np.zeros((S, N))
    bad = np.flatnonzero(~ok)
    if bad.size:
        U, Sv, Vt = np.linalg.svd(Jz[bad], full_matrices=False)
        out[bad] = svd_step(U, Sv, Vt, e[bad], lam[bad])
    good = np.flatnonzero(ok)
    if good.size:
        Ag = A[good] + (lam[good, None] * ~blocked[good])[:, None, :] * eye
        out[good] = lapack.solve_stack(Ag, (e[good][:, None, :] @ Jz[good])[:, 0])
    return out


# --------------------------------------------------------------------------- FK, error and Jacobian of a stack


class BatchArm:
    """One DH table and task for the vectorized solver: pose, error and Jacobian of many joint vectors at once.

    FK runs :func:`rmms_cli.kinematics.fk.column_step` over (3, S) column
    arrays, recording every joint axis and a point on it; the error and the
    Jacobian are those of :func:`rmms_cli.ik.kernel.task_error` and
    :func:`rmms_cli.ik.kernel.jacobian` over the stack.
    """

    def __init__(self, dh: DHTable, rows: NDArray[np.intp]):
        self.n = dh.n_joints
        self.modified = dh.convention == "modified"
        self.prismatic = dh.prismatic.copy()
        self.theta, self.d, self.a = dh.theta.tolist(), dh.d.tolist(), dh.a.tolist()
        self.ca, self.sa = np.cos(dh.alpha).tolist(), np.sin(dh.alpha).tolist()
        self.base = dh.base.copy()
        self.tool = dh.tool.copy()
        self.tool_identity = bool(np.array_equal(dh.tool, np.eye(4)))
        self.scale = float(dh.length_scale())
        self.rows = np.asarray(rows)
        self.full = self.rows.size == 6 and bool(np.array_equal(self.rows, np.arange(6)))
        self.euler = euler_task(self.rows)
        self.rot_task = bool(np.any(self.rows >= 3))

    def evaluate(self, q: FloatArray, Td: FloatArray) -> tuple[FloatArray, tuple]:
        """Scaled task errors (S, M) at q (S, N) for targets Td (S, 4, 4), and the state for :meth:`jacobian`."""
        S, n = q.shape
        qT = q.T
        Z = np.empty((n, 3, S))
        O = np.empty((n, 3, S))
        x, y, z, p = (np.repeat(self.base[:3, j : j + 1], S, axis=1) for j in range(4))
        for i in range(n):
            if self.prismatic[i]:
                c, s, d = np.cos(self.theta[i]), np.sin(self.theta[i]), self.d[i] + qT[i]
            else:
                th = qT[i] + self.theta[i]
                c, s, d = np.cos(th), np.sin(th), self.d[i]
            if not self.modified:  # the axis of joint i: z of frame i-1 (standard) or of frame i (modified)
                Z[i], O[i] = z, p
            x, y, z, p = column_step(x, y, z, p, c, s, d, self.a[i], self.ca[i], self.sa[i], self.modified)
            if self.modified:
                Z[i], O[i] = z, p
        if not self.tool_identity:
            t = self.tool
            p = p + x * t[0, 3] + y * t[1, 3] + z * t[2, 3]
            x, y, z = (x * t[0, j] + y * t[1, j] + z * t[2, j] for j in range(3))
        e = np.empty((S, 6))
        e[:, 0:3] = ((Td[:, :3, 3].T - p) * (1.0 / self.scale)).T
        R = np.stack([x, y, z], axis=-1).transpose(1, 0, 2)  # (S, 3, 3): the columns are x, y, z
        if self.euler:
            e[:, 3:6] = wrap_angle(rpy_angles(Td[:, :3, :3]) - rpy_angles(R))
        elif self.rot_task:
            e[:, 3:6] = rotation_log(Td[:, :3, :3] @ np.swapaxes(R, -1, -2))
        else:
            e[:, 3:6] = 0.0
        return (e if self.full else e[:, self.rows]), (p, Z, O, R)

    def jacobian(self, state: tuple) -> FloatArray:
        """(S, M, N) scaled task Jacobians from the state of :meth:`evaluate`."""
        P, Z, O, R = state
        r = (P[None] - O) * (1.0 / self.scale)  # (N, 3, S)
        z0, z1, z2 = Z[:, 0], Z[:, 1], Z[:, 2]
        r0, r1, r2 = r[:, 0], r[:, 1], r[:, 2]
        J = np.empty((P.shape[1], 6, self.n))
        J[:, 0] = (z1 * r2 - z2 * r1).T
        J[:, 1] = (z2 * r0 - z0 * r2).T
        J[:, 2] = (z0 * r1 - z1 * r0).T
        J[:, 3:6] = np.transpose(Z, (2, 1, 0))
        if self.prismatic.any():
            pr = self.prismatic
            J[:, 0:3, pr] = np.transpose(Z[pr], (2, 1, 0))
            J[:, 3:6, pr] = 0.0
        if self.full:
            return J
        return task_jacobian(J, R, self.rows)

    def take(self, state: tuple, idx: NDArray[np.intp]) -> tuple:
        P, Z, O, R = state
        return P[:, idx], Z[:, :, idx], O[:, :, idx], R[idx]


# --------------------------------------------------------------------------- the attempts in the vector


class Slots:
    """The attempts running in the vector: one row per (target, attempt), with what the kernel keeps per attempt."""

    # one row per attempt (S of them); N joints, M task rows
    tgt: NDArray[np.int64]  # (S,) target index
    att: NDArray[np.int64]  # (S,) attempt number
    q: FloatArray  # (S, N)
    q_t: FloatArray  # (S, N)
    dq: FloatArray  # (S, N)
    e: FloatArray  # (S, M)
    J: FloatArray  # (S, M, N)
    f: FloatArray
    err: FloatArray
    alpha: FloatArray
    big: FloatArray
    nbt: NDArray[np.int64]
    it: NDArray[np.int64]
    omega_prev: FloatArray
    hist: FloatArray  # (S, STALL_WINDOW + 1)
    fresh: NDArray[np.bool_]
    need_dir: NDArray[np.bool_]
    f_dir: FloatArray
    omega: FloatArray
    lam: FloatArray
    singular: NDArray[np.bool_]
    blocked: NDArray[np.bool_]  # (S, N)
    lam_last: FloatArray

    def __init__(self, N: int, M: int):
        zeros = {"q": (N,), "q_t": (N,), "dq": (N,), "e": (M,), "J": (M, N), "blocked": (N,)}
        for name in self.FIELDS:
            shape = zeros.get(name, ())
            dtype = np.int64 if name in ("tgt", "att", "nbt", "it") else bool if name in self.BOOLS else float
            setattr(self, name, np.zeros((0, *shape), dtype=dtype))
        self.hist = np.zeros((0, STALL_WINDOW + 1))

    FIELDS = ("tgt", "att", "q", "q_t", "dq", "e", "J", "f", "err", "alpha", "big", "nbt", "it", "omega_prev", "hist",
              "fresh", "need_dir", "f_dir", "omega", "lam", "singular", "blocked", "lam_last")
    BOOLS = ("fresh", "need_dir", "singular", "blocked")

    def __len__(self) -> int:
        return self.tgt.shape[0]

    def keep(self, mask: NDArray[np.bool_]) -> None:
        for name in self.FIELDS:
            setattr(self, name, getattr(self, name)[mask])

    def add(self, tgt: NDArray[np.int64], att: NDArray[np.int64], q: FloatArray) -> None:
        k = tgt.shape[0]
        new = {"tgt": tgt, "att": att, "q": q, "q_t": q, "f": np.full(k, np.inf), "err": np.full(k, np.inf),
               "alpha": np.ones(k), "big": np.ones(k), "omega_prev": np.full(k, np.nan), "fresh": np.ones(k, dtype=bool),
               "hist": np.full((k, STALL_WINDOW + 1), np.inf)}
        for name in self.FIELDS:
            old = getattr(self, name)
            part = new.get(name)
            if part is None:
                part = np.zeros((k, *old.shape[1:]), dtype=old.dtype)
            setattr(self, name, np.concatenate([old, part]))


class Book:
    """Per target: what running its attempts one after the other would report (:func:`rmms_cli.ik.kernel.solve_target`).

    A converged attempt replaces the result when its number is lower than the
    target's lowest converged attempt so far; while none has converged, a
    failed one replaces it when it is the first booked (attempt 0, whatever
    its |e|²) or when its |e|² is smaller, or equal with a lower number.
    """

    def __init__(self, q0: FloatArray):
        B = q0.shape[0]
        self.conv_att = np.full(B, _NONE)
        self.best_f = np.full(B, np.inf)
        self.q = q0.copy()
        self.it = np.zeros(B, dtype=np.int64)
        self.att = np.full(B, -1, dtype=np.int64)
        self.lam = np.zeros(B)

    def _set(self, b: NDArray[np.int64], sel: NDArray[np.intp], slots: Slots) -> None:
        self.q[b], self.it[b], self.att[b], self.lam[b] = slots.q[sel], slots.it[sel], slots.att[sel], slots.lam_last[sel]

    def end(self, slots: Slots, k: NDArray[np.intp], done: NDArray[np.bool_]) -> None:
        """Book the attempts of rows k that end now (done: converged)."""
        for rows, converged in ((k[~done[k]], False), (k[done[k]], True)):
            if not rows.size:
                continue
            tgt, att, f = slots.tgt[rows], slots.att[rows], slots.f[rows]
            order = np.lexsort((att, f, tgt) if not converged else (att, tgt))
            tb = tgt[order]
            first = order[np.flatnonzero(np.r_[True, tb[1:] != tb[:-1]])]
            sel, b = rows[first], tgt[first]
            if converged:
                better = slots.att[sel] < self.conv_att[b]
                sel, b = sel[better], b[better]
                self.conv_att[b] = slots.att[sel]
                self._set(b, sel, slots)
                continue
            live = self.conv_att[b] == _NONE
            fs, fb = slots.f[sel], self.best_f[b]
            better = live & ((self.att[b] < 0) | (fs < fb) | ((fs == fb) & (slots.att[sel] < self.att[b])))
            sel, b = sel[better], b[better]
            self.best_f[b] = np.where(slots.f[sel] < np.inf, slots.f[sel], np.inf)
            self._set(b, sel, slots)


# --------------------------------------------------------------------------- the solver


class _Run:
    """The state of one :func:`solve_many` call: the arm, the options, the vector of attempts and the book."""

    def __init__(self, dh: DHTable, targets: FloatArray, start: FloatArray, options: IKOptions):
        B, N = start.shape
        self.dh, self.options, self.B, self.N = dh, options, B, N
        self.rows = task_rows(options.task)
        self.arm = BatchArm(dh, self.rows)
        self.col_scale = np.where(dh.prismatic, self.arm.scale, 1.0)
        self.nudge = singular_nudge(N) * self.col_scale
        self.nudge_on = task_singularity(dh, tuple(int(r) for r in self.rows)) is None  # see kernel.ARM_FIELDS
        self.restarts = int(options.restarts)
        self.seed = seed_of(options)
        self.restart_table = np.zeros((0, N))
        self.eps, self.max_iter = options.tolerance, int(options.max_iter)
        if options.method == "pinv":
            self.mode, self.fixed = MODE_PINV, 0.0
        elif options.damping is not None:
            self.mode, self.fixed = MODE_FIXED, float(options.damping)
        else:
            self.mode, self.fixed = MODE_SR, 0.0
        self.targets = targets
        self.next_att = np.ones(B, dtype=np.int64)  # attempt 0 starts now
        self.resolved = np.zeros(B, dtype=bool)
        q0 = limits(start, dh.limits, dh.prismatic)
        self.book = Book(q0)
        self.traces: list[dict[int, list[dict]]] | None = [{} for _ in range(B)] if options.trace else None
        self.slots = Slots(N, self.rows.size)
        self.slots.add(np.arange(B), np.zeros(B, dtype=np.int64), q0)

    def trace_row(self, k: int, kind: int, alpha: float, trials: int) -> None:
        s, traces = self.slots, self.traces
        assert traces is not None  # called only when tracing
        rows = traces[int(s.tgt[k])].setdefault(int(s.att[k]), [])
        if len(rows) >= TRACE_MAX_ROWS:
            return
        converged = kind == kernel.CONVERGED
        rows.append({
            "attempt": int(s.att[k]), "iteration": int(s.it[k]) - (0 if converged else 1),
            "kind": ("step", "rejected", "converged")[kind], "max_error": float(s.err[k]),
            "error_norm2": float(s.f_dir[k] if not converged else s.f[k]), "manipulability": float(s.omega[k]),
            "lambda": 0.0 if converged else float(s.lam[k]), "step": 0.0 if converged else float(s.big[k]),
            "alpha": alpha, "trials": trials, "singular": bool(s.singular[k]) and not converged,
            "blocked": [] if converged else [int(j) for j in np.flatnonzero(s.blocked[k])],
            "q": s.q[k].tolist(),
        })

    def trials(self) -> tuple[NDArray[np.bool_], NDArray[np.intp]]:
        """Evaluate every pending trial point; accept those that decrease |e|² (any finite one after a nudge)."""
        s = self.slots
        e_t, state = self.arm.evaluate(s.q_t, self.targets[s.tgt])
        f_t = np.sum(e_t * e_t, axis=-1)
        accepted = (f_t < s.f) | (~s.fresh & s.singular & (f_t < np.inf))
        acc = np.flatnonzero(accepted)
        if self.traces is not None:
            for k in acc[~s.fresh[acc]]:
                self.trace_row(k, kernel.STEP_ACCEPTED, float(s.alpha[k]), int(s.nbt[k]) + 1)
        if acc.size:
            s.q[acc], s.e[acc], s.f[acc] = s.q_t[acc], e_t[acc], f_t[acc]
            s.err[acc] = np.max(np.abs(e_t[acc]), axis=-1, initial=0.0)
            s.J[acc] = self.arm.jacobian(self.arm.take(state, acc))
            shifted = np.concatenate([s.hist[acc, 1:], f_t[acc, None]], axis=1)
            s.hist[acc] = np.where(s.fresh[acc, None], f_t[acc, None], shifted)
            s.need_dir[acc] = True
        rej = ~accepted
        s.alpha[rej] = np.minimum(0.5 * s.alpha[rej], BACKTRACK_STEP / s.big[rej])
        s.nbt[rej] += 1
        return rej, acc

    def ends(self, rej: NDArray[np.bool_], acc: NDArray[np.intp]) -> NDArray[np.bool_]:
        """Book the attempts that end now (converged, stalled, out of iterations, failed line search); returns
        the rows to drop (ended, or of a target that is resolved)."""
        s = self.slots
        done = s.need_dir & (s.err <= self.eps)
        stalled = s.need_dir & ~s.fresh & (s.it >= STALL_WINDOW) & (s.hist[:, -1] > STALL_FACTOR * s.hist[:, 0])
        line_failed = rej & (s.nbt > MAX_BACKTRACK)
        failed = line_failed | (stalled & ~done) | (s.need_dir & ~done & (s.it >= self.max_iter))
        s.fresh[acc] = False
        if self.traces is not None:
            for k in np.flatnonzero(line_failed):
                self.trace_row(int(k), kernel.STEP_REJECTED, 0.0, int(s.nbt[k]))
            for k in np.flatnonzero(done):
                s.omega[k] = float(np.prod(np.linalg.svd(s.J[k], compute_uv=False)))
                self.trace_row(int(k), kernel.CONVERGED, 0.0, 0)
        ended = done | failed
        if not np.any(ended):
            return ended
        self.book.end(s, np.flatnonzero(ended & ~self.resolved[s.tgt]), done)
        # A target is resolved when its lowest converged attempt has no lower attempt still running,
        # or when none converged and every attempt has ended.
        alive = ~ended
        min_run = np.full(self.B, _NONE)
        np.minimum.at(min_run, s.tgt[alive], s.att[alive])
        touched = np.unique(s.tgt[ended])
        conv_t = self.book.conv_att[touched]
        r1 = (conv_t != _NONE) & (min_run[touched] > conv_t)
        r2 = (conv_t == _NONE) & (min_run[touched] == _NONE) & (self.next_att[touched] > self.restarts)
        self.resolved[touched[r1 | r2]] = True
        return ended | self.resolved[s.tgt]

    def new_directions(self, go: NDArray[np.intp]) -> None:
        """The kernel's :func:`~rmms_cli.ik.kernel.newton_step` up to the line search, for the rows ``go``."""
        s, dh, options = self.slots, self.dh, self.options
        dq, omega, lam, singular = directions(s.J[go], s.e[go], self.mode, self.fixed, s.omega_prev[go],
                                              options.lambda_0, options.mu)
        singular &= self.nudge_on
        blocked = blocked_joints(s.q[go], dq * self.col_scale, dh.limits, dh.prismatic)
        held = np.flatnonzero(blocked.any(axis=-1))
        if held.size:  # the active set: the step on the free columns, with the same λ
            dq[held] = free_directions(s.J[go[held]], s.e[go[held]], blocked[held], lam[held])
        dq = clamp_step(dq, options.max_step)
        dq_si = dq * self.col_scale + np.where(singular[:, None], self.nudge, 0.0)
        s.f_dir[go] = s.f[go]
        s.omega[go], s.lam[go], s.singular[go], s.blocked[go] = omega, lam, singular, blocked
        s.dq[go] = dq_si
        s.big[go] = np.maximum(np.max(np.abs(dq_si), axis=-1, initial=0.0), 1e-300)
        s.alpha[go] = 1.0
        s.nbt[go] = 0
        s.it[go] += 1
        s.omega_prev[go] = omega
        s.lam_last[go] = lam
        s.need_dir[go] = False

    def start_attempts(self, capacity: int) -> None:
        """Every unresolved target keeps one attempt running; spare room in the vector goes to the targets whose
        first attempt failed, several attempts each (their starts computed now)."""
        s, B, restarts = self.slots, self.B, self.restarts
        next_att, resolved = self.next_att, self.resolved
        n_running = np.bincount(s.tgt, minlength=B)
        need = np.flatnonzero(~resolved & (next_att <= restarts) & (n_running == 0))
        new_t, new_a = [need], [next_att[need].copy()]
        next_att[need] += 1
        n_running[need] += 1
        room = capacity - len(s) - need.size
        lag = np.flatnonzero(~resolved & (next_att <= restarts) & (next_att > 1) & (self.book.conv_att == _NONE))
        if room > 0 and lag.size:
            per = max(1, min(PARALLEL_MAX, room // lag.size))
            extra = np.clip(per - n_running[lag], 0, restarts + 1 - next_att[lag])
            before = np.cumsum(extra) - extra
            extra = np.clip(np.minimum(extra, room - before), 0, None)
            total = int(extra.sum())
            if total:
                new_t.append(np.repeat(lag, extra))
                new_a.append(np.repeat(next_att[lag], extra) + np.arange(total) - np.repeat(np.cumsum(extra) - extra, extra))
                next_att[lag] += extra
        t_arr = np.concatenate(new_t)
        if t_arr.size:
            a_arr = np.concatenate(new_a)
            s.add(t_arr, a_arr, self.restart_q(a_arr))

    def restart_q(self, attempts: NDArray[np.int64]) -> FloatArray:
        """The starts (K, N) of restart attempts (K,) ≥ 1, inside the limits, from a table of the first ones that
        grows when needed (the same numbers as computing them one by one: every operation is element-wise)."""
        need = int(attempts.max())
        if need > self.restart_table.shape[0]:
            count = min(self.restarts, max(need, 2 * self.restart_table.shape[0], 16))
            raw = restart_starts(self.dh.limits, np.arange(1, count + 1), self.seed)
            self.restart_table = limits(raw, self.dh.limits, self.dh.prismatic)
        return self.restart_table[attempts - 1]


def solve_many(dh: DHTable, targets: FloatArray, start: FloatArray, options: IKOptions) -> list[IKResult]:
    """The vectorized solver: targets (B, 4, 4) from starts (B, N) (checked inputs); see :func:`rmms_cli.ik.solve_batch`."""
    run = _Run(dh, np.ascontiguousarray(targets, dtype=float), start, options)
    capacity = max(run.B, PARALLEL_MIN)
    while len(run.slots):
        rej, acc = run.trials()
        kill = run.ends(rej, acc)
        s = run.slots
        go = np.flatnonzero(s.need_dir & ~kill)
        if go.size:
            run.new_directions(go)
        s.keep(~kill)
        run.start_attempts(capacity)
        s = run.slots
        step_rows = ~s.fresh
        if np.any(step_rows):
            s.q_t[step_rows] = limits(s.q[step_rows] + s.alpha[step_rows, None] * s.dq[step_rows], dh.limits, dh.prismatic)
    return _results(run)


def _results(run: _Run) -> list[IKResult]:
    """Final errors and ω at the reported q of every target (those of the kernel's ``finish``), as IKResults."""
    dh, options, book = run.dh, run.options, run.book
    rows = run.rows
    frames = dh_frames(dh, book.q)
    err = task_error(frames[:, -1], run.targets, rows, 1.0)
    pos_err = np.linalg.norm(err[:, rows < 3], axis=-1)
    rot_err = np.linalg.norm(err[:, rows >= 3], axis=-1)
    _, state = run.arm.evaluate(book.q, run.targets)
    omega = np.prod(np.linalg.svd(run.arm.jacobian(state), compute_uv=False), axis=-1)
    converged = book.conv_att != _NONE
    out = []
    for b in range(run.B):
        restarts_used = int(book.att[b]) if converged[b] else run.restarts
        trace = None
        if run.traces is not None:
            trace = [t for a in sorted(run.traces[b]) if a <= restarts_used for t in run.traces[b][a]]
        out.append(IKResult(
            converged=bool(converged[b]), q=book.q[b].copy(), iterations=int(book.it[b]), restarts_used=restarts_used,
            position_error=float(pos_err[b]), orientation_error=float(rot_err[b]), manipulability=float(omega[b]),
            method=options.method, trace=trace,
            message="" if converged[b] else failure_message(options, restarts_used, float(pos_err[b]), float(rot_err[b])),
            last_lambda=float(book.lam[b]),
        ))
    return out
