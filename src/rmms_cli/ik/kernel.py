"""The inverse kinematics of one target, written once: the loop and its numerical steps.

The algorithm is described in words in the docstring of :mod:`rmms_cli.ik`;
this module is that description as code, and the only one. Every other form
of it is either built from these functions or tested against them step by
step (see *The forms of the kernel* below).

One source, two forms
---------------------
The functions are written in the subset of Python that numba compiles
(scalars, ``for``/``while`` loops, indexing, tuples, ``math``; no classes,
dicts or numpy calls) and are duck-typed over their sequences, which are only
indexed, never sliced into new objects:

* **plain Python** (:data:`rmms_cli.ik.builds.PLAIN`, the default install):
  the sequences are Python lists and the numbers Python floats, the fastest
  form CPython runs; the small dense linear algebra (normal matrix, Cholesky,
  solve, SVD fallback) is replaced by its numpy/LAPACK twin in
  :mod:`rmms_cli.ik.lapack`, which is tested step by step against the loops
  of :mod:`rmms_cli.ik.kernel_linalg`;
* **compiled** (:mod:`rmms_cli.ik.compiled`, with the ``fast`` extra): every
  function of :data:`FUNCTIONS` is compiled by ``numba.njit`` (with numba's
  on-disk cache) from this very code, the sequences are numpy arrays and the
  linear algebra is the kernel's own loops.

A *build* is a namespace in which the functions call each other
(:func:`rmms_cli.ik.builds.build`); the module itself, run as it is, is a third
form (the kernel's own linear algebra in plain Python: slow, used by the tests
to check the twins without numba). The vectorized numpy solver of
:func:`rmms_cli.ik.solve_batch` (:mod:`rmms_cli.ik.vectorized`) is the second
form for batches; it emits the same trace (:data:`TRACE_COLUMNS`) and the
tests compare the two step by step (iterates, λ, ω, active set).

Data layout
-----------
``arm`` is the tuple of :func:`rmms_cli.ik.builds.pack_arm` (the order of
:data:`ARM_FIELDS`); ``opts`` the tuple ``(eps, max_iter, mode, fixed,
lambda0, mu, max_step, restarts)``; a target is its 4x4 pose row-major (16
numbers); J is held transposed (``Jt[i]``: column i of J, M numbers, see
:mod:`rmms_cli.ik.kernel_linalg`); ``axes[i]`` holds the axis of joint i and a
point on it (6 numbers); a tool pose is the tuple ``(p, R row-major)`` (12
numbers). Per-joint tables are lists of tuples in plain Python and 2-D arrays
compiled (a row is unpacked the same way in both). Lengths are in metres,
angles in radians; the error, the Jacobian, λ and the step are those of the
scaled arm (lengths / s).
"""

from __future__ import annotations

from math import atan2, cos, inf, nan, pi, sin, sqrt

from rmms_cli.ik.kernel_linalg import direction, free_direction, manipulability, new_floats, new_matrix
from rmms_cli.ik.options import (
    BACKTRACK_STEP,
    GIMBAL_FLOOR,
    LIMIT_TOL,
    MAX_BACKTRACK,
    STALL_FACTOR,
    STALL_WINDOW,
)
from rmms_cli.kinematics.fk import column_step

TWO_PI = 2.0 * pi

#: The fields of ``arm``, in order (see :func:`rmms_cli.ik.builds.pack_arm`): the counts N and M, the switches, the
#: length scale s, then per joint i ``joints[i] = (θ, d, a, cos α, sin α, prismatic)``, ``limits[i] = (lo, hi,
#: prismatic, bounded, column scale (s or 1), nudge)``, ``starts[i] = (restart lo, restart hi, Halton base, Halton
#: offset)``, the base (12 numbers, columns x y z p of rows 0-2), the tool (12 numbers, rows 0-2 row-major), the
#: task rows (M indices into [x y z roll pitch yaw]) and ``nudge``: whether an exactly singular J is nudged off
#: (False when the task rows lose rank at every configuration, where no nudge leaves the singularity: the step is
#: then the least-squares one within the rank, with the usual line search).
ARM_FIELDS = ("n", "m", "modified", "euler", "scale", "joints", "limits", "starts", "base", "tool", "rows", "nudge")

#: Columns of a trace row; the row of an iteration is followed by ``blocked`` (N, 1 = held at a limit) and ``q`` (N).
TRACE_COLUMNS = (
    "attempt", "iteration", "kind", "max_error", "f", "manipulability", "lambda", "step", "alpha", "trials", "singular",
    "n_blocked",
)
TRACE_FIXED = len(TRACE_COLUMNS)
#: ``kind`` of a trace row: a step that the line search accepted, a direction whose line search failed, a converged iterate.
STEP_ACCEPTED, STEP_REJECTED, CONVERGED = 0, 1, 2
#: Entries of the result row after q (N values).
OUT_COLUMNS = ("iterations", "restarts_used", "converged", "position_error", "orientation_error", "manipulability",
               "last_lambda", "trace_rows")
N_OUT = len(OUT_COLUMNS)


# --------------------------------------------------------------------------- joint limits


def mod_2pi(x):
    """x modulo 2π, in [0, 2π) (rad): Python's float ``%`` (the same in numba and ``numpy.mod``), with the 2π
    that rounding can give for a tiny negative x taken as 0. NaN stays NaN."""
    r = x % TWO_PI
    return 0.0 if r == TWO_PI else r


def wrap_angle(x):
    """x (rad) wrapped into [-π, π); a value inside is returned as it is (a tie, ±π, goes to -π)."""
    if -pi <= x < pi:
        return x
    return mod_2pi(x + pi) - pi


def limit_one(v, lo, hi, prism, bounded):
    """One joint value brought inside its limits (rad / m); a value already inside is returned as it is.

    Prismatic: clamped. Revolute without limits: wrapped into [-π, π). Revolute
    with limits: wrapped by a multiple of 2π into [lo, lo + 2π), then clamped to
    the nearer limit (circularly; a tie goes to ``hi``) if still outside.
    """
    if prism:
        return hi if v > hi else (lo if v < lo else v)
    if not bounded:
        return wrap_angle(v)
    if lo <= v <= hi:
        return v
    w = lo + mod_2pi(v - lo)
    if w > hi:
        w = hi if (w - hi) <= (lo + TWO_PI - w) else lo
    return w


def limit_into(q, arm, out):
    """out (N) <- every joint value of q (N) inside the limits (:func:`limit_one`)."""
    lims = arm[6]
    for j in range(arm[0]):
        lo, hi, prism, bounded, _, _ = lims[j]
        out[j] = limit_one(q[j], lo, hi, prism, bounded)


def blocked_joints(q, dq, arm, blocked):
    """The active set: joints that sit at a limit (within LIMIT_TOL) and that the step dq (scaled units) pushes through it.

    "Through" means that :func:`limit_one` would move ``q + dq`` by more than
    LIMIT_TOL, modulo 2π for a revolute joint (whose wrapped angle may lie
    inside the window): the difference is wrapped into [-π, π) by
    :func:`wrap_angle` (one rule, the same in Python, numba and numpy; a tie,
    a difference of ±π, is a push either way). Fills ``blocked`` (N) and returns
    how many joints it holds.
    """
    lims = arm[6]
    count = 0
    for j in range(arm[0]):
        blocked[j] = False
        lo, hi, prism, bounded, col, _ = lims[j]
        if not (bounded or prism):
            continue
        v = q[j]
        if v - lo > LIMIT_TOL and hi - v > LIMIT_TOL:
            continue
        w = v + dq[j] * col
        diff = limit_one(w, lo, hi, prism, bounded) - w
        if not prism:
            diff = wrap_angle(diff)
        if abs(diff) > LIMIT_TOL:
            blocked[j] = True
            count += 1
    return count


def restart_start(k, arm, shift, out):
    """out (N) <- the start of restart k ≥ 1, computed when needed (nothing is allocated per restart).

    Point k of a Halton sequence (joint j: base ``hbase[j]``, index ``k + hoff[j]``),
    shifted by the seeded ``shift`` (N, in [0, 1)) modulo 1 (a Cranley-Patterson
    rotation) and mapped onto ``[rlo, rhi]`` (the limits; [-π, π] without). The
    integers may be held as floats (compiled build): the arithmetic is exact.
    """
    starts = arm[7]
    for j in range(arm[0]):
        rlo, rhi, base, offset = starts[j]
        i = k + offset
        f = 1.0
        r = 0.0
        while i > 0:
            f = f / base
            r = r + f * (i % base)
            i = i // base
        out[j] = rlo + (rhi - rlo) * ((r + shift[j]) % 1.0)  # both ≥ 0: % is C's fmod


# --------------------------------------------------------------------------- kinematics, task error, Jacobian


def kinematics(q, arm, axes):
    """FK of the DH rows at q (:func:`rmms_cli.kinematics.fk.column_step`): the tool pose and the joint axes.

    Fills ``axes[i] = (z_x, z_y, z_z, o_x, o_y, o_z)``, the unit axis of joint i
    and a point on it (m), and returns the tool pose ``(p_x, p_y, p_z, R00, R01,
    R02, R10, ..., R22)`` (m; R row-major), world frame.
    """
    n, modified, joints = arm[0], arm[2], arm[5]
    x0, x1, x2, y0, y1, y2, z0, z1, z2, p0, p1, p2 = arm[8]
    for i in range(n):
        th0, d0, ai, cai, sai, prism = joints[i]
        if prism:
            th = th0
            di = d0 + q[i]
        else:
            th = th0 + q[i]
            di = d0
        c = cos(th)
        s = sin(th)
        ax = axes[i]  # written element by element: a whole-row store from a tuple is slow in numba (~20 ns)
        if not modified:  # standard: the axis of joint i is z of frame i-1
            ax[0], ax[1], ax[2], ax[3], ax[4], ax[5] = z0, z1, z2, p0, p1, p2
        x0, y0, z0, p0 = column_step(x0, y0, z0, p0, c, s, di, ai, cai, sai, modified)
        x1, y1, z1, p1 = column_step(x1, y1, z1, p1, c, s, di, ai, cai, sai, modified)
        x2, y2, z2, p2 = column_step(x2, y2, z2, p2, c, s, di, ai, cai, sai, modified)
        if modified:  # modified: z of frame i
            ax[0], ax[1], ax[2], ax[3], ax[4], ax[5] = z0, z1, z2, p0, p1, p2
    t00, t01, t02, t03, t10, t11, t12, t13, t20, t21, t22, t23 = arm[9]
    return (p0 + x0 * t03 + y0 * t13 + z0 * t23, p1 + x1 * t03 + y1 * t13 + z1 * t23, p2 + x2 * t03 + y2 * t13 + z2 * t23,
            x0 * t00 + y0 * t10 + z0 * t20, x0 * t01 + y0 * t11 + z0 * t21, x0 * t02 + y0 * t12 + z0 * t22,
            x1 * t00 + y1 * t10 + z1 * t20, x1 * t01 + y1 * t11 + z1 * t21, x1 * t02 + y1 * t12 + z1 * t22,
            x2 * t00 + y2 * t10 + z2 * t20, x2 * t01 + y2 * t11 + z2 * t21, x2 * t02 + y2 * t12 + z2 * t22)


def rotation_log(r00, r01, r02, r10, r11, r12, r20, r21, r22):
    """Rotation vector (axis · angle, radians, angle in [0, π]) of a rotation given row-major.

    First-order ``vee(R − R^T)/2`` scaled by θ / sin θ below π/2; above it, the
    axis from the symmetric part ``(R + R^T)/2 − cos θ I = (1 − cos θ) a a^T``,
    signed like ``vee(R − R^T)``.
    """
    w0 = 0.5 * (r21 - r12)
    w1 = 0.5 * (r02 - r20)
    w2 = 0.5 * (r10 - r01)
    sn = sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    cs = 0.5 * (r00 + r11 + r22 - 1.0)
    theta = atan2(sn, cs)
    if cs >= 0.0:
        f = theta / sn if sn > 1e-12 else 1.0
        return f * w0, f * w1, f * w2
    k = 1.0 / (1.0 - cs)
    b00 = (r00 - cs) * k
    b11 = (r11 - cs) * k
    b22 = (r22 - cs) * k
    b01 = 0.5 * (r01 + r10) * k
    b02 = 0.5 * (r02 + r20) * k
    b12 = 0.5 * (r12 + r21) * k
    if b00 >= b11 and b00 >= b22:
        nb = sqrt(max(b00, 1e-300))
        a0, a1, a2 = b00 / nb, b01 / nb, b02 / nb
    elif b11 >= b22:
        nb = sqrt(max(b11, 1e-300))
        a0, a1, a2 = b01 / nb, b11 / nb, b12 / nb
    else:
        nb = sqrt(max(b22, 1e-300))
        a0, a1, a2 = b02 / nb, b12 / nb, b22 / nb
    if a0 * w0 + a1 * w1 + a2 * w2 < 0.0:
        theta = -theta
    return theta * a0, theta * a1, theta * a2


def task_error(q, target, arm, axes, e):
    """The scaled task error e (M) at q; returns ``(|e|², max |e_k|, pose)`` and fills ``axes`` (:func:`kinematics`).

    ``target`` is the desired pose, 16 numbers row-major. Rows 0-2:
    ``(p_d − p) / s``. Rotation rows: with all three of them (or none), the
    rotation vector of ``R_d R^T`` (world frame); with one or two (``euler``),
    the differences of the URDF roll, pitch and yaw (``R = Rz(yaw) Ry(pitch)
    Rx(roll)``) of the target and of the tool, wrapped into [-π, π).
    """
    m, euler, scale, rows = arm[1], arm[3], arm[4], arm[10]
    pose = kinematics(q, arm, axes)
    P0, P1, P2, r00, r01, r02, r10, r11, r12, r20, r21, r22 = pose
    d00, d01, d02, pd0, d10, d11, d12, pd1, d20, d21, d22, pd2, _, _, _, _ = target
    inv_s = 1.0 / scale
    e0 = (pd0 - P0) * inv_s
    e1 = (pd1 - P1) * inv_s
    e2 = (pd2 - P2) * inv_s
    if euler:
        e3 = wrap_angle(atan2(d21, d22) - atan2(r21, r22))
        e4 = wrap_angle(atan2(-d20, sqrt(d00 * d00 + d10 * d10)) - atan2(-r20, sqrt(r00 * r00 + r10 * r10)))
        e5 = wrap_angle(atan2(d10, d00) - atan2(r10, r00))
    else:  # E = R_d R^T
        e3, e4, e5 = rotation_log(
            d00 * r00 + d01 * r01 + d02 * r02, d00 * r10 + d01 * r11 + d02 * r12, d00 * r20 + d01 * r21 + d02 * r22,
            d10 * r00 + d11 * r01 + d12 * r02, d10 * r10 + d11 * r11 + d12 * r12, d10 * r20 + d11 * r21 + d12 * r22,
            d20 * r00 + d21 * r01 + d22 * r02, d20 * r10 + d21 * r11 + d22 * r12, d20 * r20 + d21 * r21 + d22 * r22,
        )
    e6 = (e0, e1, e2, e3, e4, e5)
    f = 0.0
    err = 0.0
    for k in range(m):
        v = e6[rows[k]]
        e[k] = v
        f += v * v
        if abs(v) > err:
            err = abs(v)
    return f, err, pose


def jacobian(pose, axes, arm, Jt):
    """The scaled task Jacobian, transposed: ``Jt[i]`` = column i of J (M numbers), from the pose and axes of :func:`kinematics`.

    Column i: ``[z_i × (p − o_i) / s ; z_i]`` (revolute) or ``[z_i ; 0]``
    (prismatic, times s for the scaled variable: the two cancel). With
    ``euler`` the angular rows become the rates of roll, pitch and yaw,
    ``(R00 ω_x + R10 ω_y) / c²``, ``(R00 ω_y − R10 ω_x) / c`` and
    ``ω_z − R20 (R00 ω_x + R10 ω_y) / c²``, with ``c = cos(pitch)`` (c² floored
    at GIMBAL_FLOOR: at gimbal lock roll and yaw are not defined).
    """
    n, m, euler, scale, joints, rows = arm[0], arm[1], arm[3], arm[4], arm[5], arm[10]
    inv_s = 1.0 / scale
    P0, P1, P2 = pose[0], pose[1], pose[2]
    r00, r10, r20 = pose[3], pose[6], pose[9]
    c2 = r00 * r00 + r10 * r10
    if c2 < GIMBAL_FLOOR:
        c2 = GIMBAL_FLOOR
    inv_c2 = 1.0 / c2
    inv_c = sqrt(inv_c2)
    for i in range(n):
        a0, a1, a2, o0, o1, o2 = axes[i]
        if joints[i][5]:  # prismatic
            j0, j1, j2, w0, w1, w2 = a0, a1, a2, 0.0, 0.0, 0.0
        else:
            v0 = P0 - o0
            v1 = P1 - o1
            v2 = P2 - o2
            j0 = (a1 * v2 - a2 * v1) * inv_s
            j1 = (a2 * v0 - a0 * v2) * inv_s
            j2 = (a0 * v1 - a1 * v0) * inv_s
            w0, w1, w2 = a0, a1, a2
        if euler:
            u = (r00 * w0 + r10 * w1) * inv_c2
            w0, w1, w2 = u, (r00 * w1 - r10 * w0) * inv_c, w2 - r20 * u
        row = Jt[i]
        if m == 6:  # the full task: the rows are 0..5 in order
            row[0], row[1], row[2], row[3], row[4], row[5] = j0, j1, j2, w0, w1, w2
        else:
            col6 = (j0, j1, j2, w0, w1, w2)
            for k in range(m):
                row[k] = col6[rows[k]]


# --------------------------------------------------------------------------- one iteration


def newton_step(target, q, f, pose, axes, e, arm, opts, omega_prev, ws, q_t, axes_t, e_t):
    """One Newton-Raphson iteration from q: direction, active set, step, backtracking line search.

    The accepted trial point is left in q_t, axes_t, e_t. Returns ``(accepted,
    f_t, err_t, pose_t, omega, lam, singular, n_blocked, alpha, step, trials)``:
    whether a trial decreased |e|² (a nudged step off an exact singularity is
    taken as it is), its |e|², max |e_k| and tool pose, ω and λ at q, whether J
    was exactly singular, how many joints the active set held, the step length
    α of the accepted trial (0: none), the largest joint motion of the full
    step (rad / m) and how many trials were evaluated.
    """
    n, m, lims = arm[0], arm[1], arm[6]
    mode, fixed, lambda0, mu, max_step = opts[2], opts[3], opts[4], opts[5], opts[6]
    J, dq, dq_si, q_raw, blocked, la = ws
    jacobian(pose, axes, arm, J)
    omega, lam, singular = direction(J, m, n, e, mode, fixed, omega_prev, lambda0, mu, la[0], la[1], la[2], la[3], dq)
    singular = singular and arm[11]
    n_blocked = blocked_joints(q, dq, arm, blocked)
    if n_blocked:  # the active set: the joints held at a limit leave J for this step (same λ)
        free_direction(J, m, n, e, blocked, n - n_blocked, lam, la, dq)
    k_step = 1.0
    if max_step < inf:  # the optional bound on the largest element of the step (scaled units)
        big = 0.0
        for j in range(n):
            big = max(big, abs(dq[j]))
        if big > max_step:
            k_step = max_step / big
    big_si = 1e-300
    for j in range(n):
        col, nudge = lims[j][4], lims[j][5]
        v = dq[j] * k_step * col
        if singular:
            v += nudge
        dq_si[j] = v
        big_si = max(big_si, abs(v))
    alpha = 1.0
    f_t = inf
    err_t = inf
    pose_t = pose
    trials = 0
    for _ in range(MAX_BACKTRACK + 1):
        trials += 1
        for j in range(n):
            q_raw[j] = q[j] + alpha * dq_si[j]
        limit_into(q_raw, arm, q_t)
        f_t, err_t, pose_t = task_error(q_t, target, arm, axes_t, e_t)
        if f_t < f or (singular and f_t < inf):
            return True, f_t, err_t, pose_t, omega, lam, singular, n_blocked, alpha, big_si, trials
        alpha = min(0.5 * alpha, BACKTRACK_STEP / big_si)
    return False, f_t, err_t, pose_t, omega, lam, singular, n_blocked, 0.0, big_si, trials


# --------------------------------------------------------------------------- attempts and the result


def record(trace, n_trace, attempt, it, kind, err, f, omega, lam, step, alpha, trials, singular, n_blocked, blocked, q,
           n):
    """Write one trace row (:data:`TRACE_COLUMNS`, then blocked (N), then q (N)) if there is room; returns the row count."""
    width = TRACE_FIXED + 2 * n
    if (n_trace + 1) * width > len(trace):
        return n_trace + 1
    b = n_trace * width
    trace[b], trace[b + 1], trace[b + 2], trace[b + 3], trace[b + 4] = attempt, it, kind, err, f
    trace[b + 5], trace[b + 6], trace[b + 7], trace[b + 8] = omega, lam, step, alpha
    trace[b + 9], trace[b + 10], trace[b + 11] = trials, 1.0 if singular else 0.0, n_blocked
    for j in range(n):
        trace[b + TRACE_FIXED + j] = 1.0 if (n_blocked > 0 and blocked[j]) else 0.0
        trace[b + TRACE_FIXED + n + j] = q[j]
    return n_trace + 1


def run_attempt(target, q, arm, opts, attempt, ws, bufs, trace, n_trace):
    """One attempt from q (inside the limits): iterate until converged, stalled or out of iterations.

    Returns ``(q, e, it, f, converged, last_lam, n_trace)``: the buffers that
    hold the last iterate and its error (the iteration swaps its buffers), the
    number of iterations, |e|² at that iterate, the convergence flag, the λ of
    the last step and the trace row count.
    """
    n, m = arm[0], arm[1]
    eps, max_iter = opts[0], opts[1]
    axes, e, q_t, axes_t, e_t, hist = bufs
    f, err, pose = task_error(q, target, arm, axes, e)
    omega_prev = nan
    hist[0] = f
    it = 0
    last_lam = 0.0
    converged = False
    while True:
        if err <= eps:
            converged = True
            if len(trace):
                jacobian(pose, axes, arm, ws[0])
                omega = manipulability(ws[0], m, n, ws[5][0], ws[5][1])
                n_trace = record(trace, n_trace, attempt, it, CONVERGED, err, f, omega, 0.0, 0.0, 0.0, 0, False, 0, ws[4],
                                 q, n)
            break
        if it >= max_iter:
            break
        accepted, f_t, err_t, pose_t, omega, lam, singular, n_blocked, alpha, step, trials = newton_step(
            target, q, f, pose, axes, e, arm, opts, omega_prev, ws, q_t, axes_t, e_t)
        if len(trace):
            n_trace = record(trace, n_trace, attempt, it, STEP_ACCEPTED if accepted else STEP_REJECTED, err, f, omega,
                             lam, step, alpha, trials, singular, n_blocked, ws[4], q, n)
        it += 1
        omega_prev = omega
        last_lam = lam
        if not accepted:  # pose, axes and e still describe q (the trials wrote the _t buffers)
            break
        q, q_t = q_t, q  # the trial becomes the iterate: swap the buffers rather than copy them
        e, e_t = e_t, e
        axes, axes_t = axes_t, axes
        pose = pose_t
        f = f_t
        err = err_t
        hist[it % (STALL_WINDOW + 1)] = f
        if err > eps and it >= STALL_WINDOW and f > STALL_FACTOR * hist[(it - STALL_WINDOW) % (STALL_WINDOW + 1)]:
            break
    return q, e, it, f, converged, last_lam, n_trace


def solve_target(target, q0, arm, opts, shift, trace, out):
    """The solver for one target (16 numbers, row-major) from q0 (N): attempts, restarts and the reported result.

    Attempt 0 starts at q0, attempt k ≥ 1 at :func:`restart_start` k; both are
    brought inside the limits first. The result is the first converged attempt,
    or, when none converges, the attempt that ended with the smallest |e|² (the
    first of equal ones). Writes q (N) and :data:`OUT_COLUMNS` into out; the
    trace (a flat buffer, length 0 for none) gets one row per iteration.
    """
    n, m = arm[0], arm[1]
    restarts = opts[7]
    K = min(m, n)
    la = (new_floats(K * K), new_floats(K * K), new_floats(n), new_floats(K), new_matrix(n, m), new_floats(K * K),
          new_floats(K * K), new_floats(n), new_floats(K), new_floats(n))
    ws = (new_matrix(n, m), new_floats(n), new_floats(n), new_floats(n), new_floats(n), la)
    bufs = (new_matrix(n, 6), new_floats(m), new_floats(n), new_matrix(n, 6), new_floats(m), new_floats(STALL_WINDOW + 1))
    q = new_floats(n)
    q_raw = new_floats(n)
    best_q = new_floats(n)
    best_e = new_floats(m)
    best_f = inf
    best_it = 0
    best_att = -1
    best_lam = 0.0
    n_trace = 0
    converged = False
    for attempt in range(restarts + 1):
        if attempt == 0:
            limit_into(q0, arm, q)
        else:
            restart_start(attempt, arm, shift, q_raw)
            limit_into(q_raw, arm, q)
        q_end, e_end, it, f, converged, last_lam, n_trace = run_attempt(target, q, arm, opts, attempt, ws, bufs, trace,
                                                                        n_trace)
        if converged or f < best_f or best_att < 0:  # the first attempt is kept even if its |e|² is not finite
            best_f = f if f < inf else inf
            for j in range(n):
                best_q[j] = q_end[j]
            for k in range(m):
                best_e[k] = e_end[k]
            best_it = it
            best_att = attempt
            best_lam = last_lam
        if converged:
            break
    finish(best_q, best_e, best_it, best_att if converged else restarts, converged, best_lam, n_trace, arm, ws, bufs, out)


def finish(q, e, it, restarts_used, converged, last_lam, n_trace, arm, ws, bufs, out):
    """out <- q and the result entries (:data:`OUT_COLUMNS`): the errors in m and rad, ω of the task rows at q."""
    n, m, scale, rows = arm[0], arm[1], arm[4], arm[10]
    pos = 0.0
    rot = 0.0
    for k in range(m):
        if rows[k] < 3:
            pos += e[k] * e[k]
        else:
            rot += e[k] * e[k]
    axes = bufs[0]
    pose = kinematics(q, arm, axes)
    jacobian(pose, axes, arm, ws[0])
    for j in range(n):
        out[j] = q[j]
    out[n] = it
    out[n + 1] = restarts_used
    out[n + 2] = 1.0 if converged else 0.0
    out[n + 3] = scale * sqrt(pos)
    out[n + 4] = sqrt(rot)
    out[n + 5] = manipulability(ws[0], m, n, ws[5][0], ws[5][1])
    out[n + 6] = last_lam
    out[n + 7] = n_trace


def solve_targets(targets, q0s, arm, opts, shift, traces, outs):
    """:func:`solve_target` for B targets (B, 16) from q0s (B, N) into outs (B, N + N_OUT), one after the other."""
    for t in range(len(outs)):
        solve_target(targets[t], q0s[t], arm, opts, shift, traces[t], outs[t])


#: The functions of the kernel, callees first (the order in which a build compiles them).
FUNCTIONS = (
    "mod_2pi", "wrap_angle", "limit_one", "limit_into", "blocked_joints", "restart_start", "kinematics", "rotation_log",
    "task_error", "jacobian", "newton_step", "record", "run_attempt", "finish", "solve_target", "solve_targets",
)
