# ruff: noqa: ANN001, ANN201 - numba kernel code: duck-typed over floats, arrays and tuples, compiled by signature (as kernel.py)
"""The tracking loop of ``rmms track`` in the kernel's subset: one sub-step, and a block of sub-steps with the stop rules.

This is the compiled form of the loop of :mod:`rmms_cli.ik.tracking`, whose
numpy form (:meth:`rmms_cli.ik.tracking.Tracker.substep` and the block loop
:meth:`rmms_cli.ik.tracking.Tracker.numpy_block`) is the reference: the tests
compare the two sub-step by sub-step and on whole paths (the rows agree within
1e-12). It is written in the subset of Python that numba compiles, like
:mod:`rmms_cli.ik.kernel`, and built from that kernel's functions (the task
error, the Jacobian, the Jacobi SVD and the Newton direction of the SVD with
λ of equation (10)): :mod:`rmms_cli.ik.compiled_track` compiles it with them.
What is here is only what the IK solver does not do:

* the null-space term ``(I − J⁺J) g`` of the first Newton step of a sub-step,
  with g the capped gradient of the objective (``limits``, Liégeois' distance
  to the joint limits, or ``manipulability``, ω of the scaled arm, with its
  exact gradient from the SVD and the derivative of the Jacobian);
* joints clipped to their limits after every step, never wrapped, no line
  search, no restarts, no nudge (the loop's rules, see
  :mod:`rmms_cli.ik.tracking`);
* the ω history of equation (10) carried from one sub-step to the next;
* the loop's stop rules: a configuration jump (a joint moving more than its
  bound in one sub-step) and a point not reached (a waypoint, or a tool more
  than one sub-step behind the path). The messages are made in Python.

Data layout
-----------
``arm`` is the kernel's (:func:`rmms_cli.ik.builds.pack_arm`) with ``euler``
False: the rotation rows of the tracking loop are those of the rotation
vector, with the geometric Jacobian, whatever the task. ``topts`` is
:data:`TOPTS_FIELDS`. A block's rows (B, N + N_ROW) hold q (N) and then
:data:`ROW_FIELDS`.
"""

from __future__ import annotations

from math import sqrt

from rmms_cli.ik.kernel import jacobian, task_error
from rmms_cli.ik.kernel_linalg import new_floats, new_matrix, svd_direction, svd_of
from rmms_cli.ik.options import RCOND

#: The null-space objective codes of ``topts`` (none: no null-space term, also for a zero gain).
OBJ_NONE, OBJ_LIMITS, OBJ_MANIPULABILITY = 0, 1, 2
#: The fields of ``topts``, in order.
TOPTS_FIELDS = ("eps", "max_iter", "mode", "fixed", "lambda0", "mu", "objective", "gain", "cap", "step", "angle_step",
                "follow_through")
#: Entries of a row after q (N values); ``omega_prev`` is the ω history to carry to the next sub-step.
ROW_FIELDS = ("converged", "iterations", "position_error", "orientation_error", "manipulability", "lambda", "omega_prev",
              "max_joint_step")
N_ROW = len(ROW_FIELDS)
#: How a block ended: every sub-step done; a point not reached (its row is the last one, counted); a configuration
#: jump (its row is written after the counted ones, not counted); a jump at a point that is also not reached.
STOP_NONE, STOP_LOST, STOP_JUMP, STOP_JUMP_LOST = 0, 1, 2, 3


# --------------------------------------------------------------------------- the null-space term


def limits_gradient(q, arm, g):
    """g (N) <- ∇H of Liégeois' distance to the limits at q, ``−(2/n) (q_i − c_i) / h_i²`` (SI; 0 without limits), as
    :func:`rmms_cli.kinematics.objectives.joint_limit_gradient`."""
    n, lims = arm[0], arm[6]
    count = 0
    for j in range(n):
        if lims[j][3]:
            count += 1
    for j in range(n):
        lo, hi, _, bounded, _, _ = lims[j]
        if count == 0 or not bounded:
            g[j] = 0.0
        else:
            centre = 0.5 * (lo + hi)
            half = 0.5 * (hi - lo)
            g[j] = -2.0 / count * (q[j] - centre) / (half * half)


def singular_vectors(H, W, S, mm, kk, m, n, s, left, right):
    """left (M) and right (N) <- the singular vectors of triple s of the Jacobi SVD of J (:func:`svd_of`, with W).

    J = W H^T (M ≤ N: G = J^T) or H W^T (M > N: G = J), H = G W with columns of norm S; the vectors of the H side
    are its columns over S (zero when S_s is 0: a zero singular value contributes nothing where they are used).
    """
    inv = 1.0 / S[s] if S[s] > 0.0 else 0.0
    if m <= n:
        for a in range(m):
            left[a] = W[a * kk + s]
        for b in range(n):
            right[b] = H[b * kk + s] * inv
    else:
        for a in range(m):
            left[a] = H[a * kk + s] * inv
        for b in range(n):
            right[b] = W[b * kk + s]


def manipulability_gradient(pose, axes, arm, svd, ws, g):
    """g (N) <- ∇ω of the scaled arm's task rows at the pose and axes of :func:`kinematics` (SI: per rad, per m).

    As :func:`rmms_cli.kinematics.objectives.manipulability_gradient` (tasks with all three rotation rows or
    none): ``∂ω/∂q_k = Σ_s (Π_{t≠s} σ_t) u_sᵀ (∂J_s/∂q_k) v_s``, with the exact derivative of the geometric
    Jacobian (:func:`rmms_cli.kinematics.objectives.jacobian_derivative`). ``svd`` is :func:`svd_of` of J with W;
    ``ws`` the tracking buffers (:func:`track_block`).
    """
    n, m, scale, joints, rows = arm[0], arm[1], arm[4], arm[5], arm[10]
    H, W, S, _, mm, kk = svd
    A, left, right = ws[5], ws[6], ws[7]
    inv_s = 1.0 / scale
    for i in range(n):  # A[i] (6): Σ_s c_s v_s[i] u_s over the task rows, times the row and column scales of J_s
        row = A[i]
        for a in range(6):
            row[a] = 0.0
    for s in range(kk):
        c = 1.0
        for t in range(kk):
            if t != s:
                c *= S[t]
        singular_vectors(H, W, S, mm, kk, m, n, s, left, right)
        for i in range(n):
            w = c * right[i]
            row = A[i]
            for a in range(m):
                row[rows[a]] += w * left[a]
    for i in range(n):
        col = scale if joints[i][5] else 1.0
        row = A[i]
        for a in range(3):
            row[a] *= inv_s * col
        for a in range(3, 6):
            row[a] *= col
    P0, P1, P2 = pose[0], pose[1], pose[2]
    for k in range(n):
        zk0, zk1, zk2, ok0, ok1, ok2 = axes[k]
        rev_k = not joints[k][5]
        if rev_k:  # the linear part of column k: z_k × (p − o_k)
            r0, r1, r2 = P0 - ok0, P1 - ok1, P2 - ok2
            lk0, lk1, lk2 = zk1 * r2 - zk2 * r1, zk2 * r0 - zk0 * r2, zk0 * r1 - zk1 * r0
        else:
            lk0, lk1, lk2 = zk0, zk1, zk2
        total = 0.0
        for i in range(n):
            zi0, zi1, zi2, oi0, oi1, oi2 = axes[i]
            rev_i = not joints[i][5]
            d0 = d1 = d2 = d3 = d4 = d5 = 0.0
            if k <= i:
                if rev_k:  # joint k turns z_i and (p − o_i) about z_k
                    if rev_i:
                        r0, r1, r2 = P0 - oi0, P1 - oi1, P2 - oi2
                        l0, l1, l2 = zi1 * r2 - zi2 * r1, zi2 * r0 - zi0 * r2, zi0 * r1 - zi1 * r0
                        d3, d4, d5 = zk1 * zi2 - zk2 * zi1, zk2 * zi0 - zk0 * zi2, zk0 * zi1 - zk1 * zi0
                    else:
                        l0, l1, l2 = zi0, zi1, zi2
                    d0, d1, d2 = zk1 * l2 - zk2 * l1, zk2 * l0 - zk0 * l2, zk0 * l1 - zk1 * l0
            elif rev_i:  # k > i: only p moves, by z_k × (p − o_k) (revolute k) or z_k (prismatic k)
                d0, d1, d2 = zi1 * lk2 - zi2 * lk1, zi2 * lk0 - zi0 * lk2, zi0 * lk1 - zi1 * lk0
            row = A[i]
            total += row[0] * d0 + row[1] * d1 + row[2] * d2 + row[3] * d3 + row[4] * d4 + row[5] * d5
        g[k] = total


def null_space_term(q, pose, axes, arm, topts, ws, e, dq):
    """dq (N, scaled) += ``(I − J⁺J) g``, g the objective's gradient times the gain and the column scale, shortened so
    that no element exceeds the cap (as :meth:`rmms_cli.ik.tracking.Tracker._gradient` and
    :func:`rmms_cli.ik.tracking.null_space_projection`; singular values at or below RCOND times the largest count as
    zero). J is in ``ws[2]`` (:func:`jacobian`)."""
    n, m, lims = arm[0], arm[1], arm[6]
    objective, gain, cap = topts[6], topts[7], topts[8]
    Jt, g = ws[2], ws[4]
    svd = svd_of(Jt, m, n, e, True)
    H, W, S, _, mm, kk = svd
    if objective == OBJ_LIMITS:
        limits_gradient(q, arm, g)
    else:
        manipulability_gradient(pose, axes, arm, svd, ws, g)
    big = 0.0
    for j in range(n):
        g[j] = gain * g[j] * lims[j][4]
        big = max(big, abs(g[j]))
    if big > cap:
        f = cap / big
        for j in range(n):
            g[j] = g[j] * f
    smax = 0.0
    for s in range(kk):
        smax = max(smax, S[s])
    left, right = ws[6], ws[7]
    for j in range(n):
        dq[j] += g[j]
    for s in range(kk):
        if not S[s] > RCOND * smax:
            continue
        singular_vectors(H, W, S, mm, kk, m, n, s, left, right)
        c = 0.0
        for j in range(n):
            c += right[j] * g[j]
        for j in range(n):
            dq[j] -= c * right[j]


# --------------------------------------------------------------------------- one sub-step, a block of them


def track_substep(target, q, omega_prev, arm, topts, ws):
    """One sub-step: at most ``max_iter`` Newton steps from q (N, updated in place) toward the target (16 numbers).

    As :meth:`rmms_cli.ik.tracking.Tracker.substep`: ``dq = J#(λ) e`` (:func:`svd_direction`, λ of the mode with
    the ω history) plus the null-space term in the first step; joints clipped to their limits; it ends when every
    element of the scaled error is within ε (after the first step, with a null-space term). Returns
    ``(converged, iterations, position error (m), orientation error (rad), ω at q, the largest λ, the ω history)``.
    """
    n, m, scale, lims, rows = arm[0], arm[1], arm[4], arm[6], arm[10]
    eps, max_iter, mode, fixed, lambda0, mu, objective = topts[0], topts[1], topts[2], topts[3], topts[4], topts[5], topts[6]
    axes, e, Jt, dq = ws[0], ws[1], ws[2], ws[3]
    lam_max = 0.0
    iterations = 0
    while True:
        _, err, pose = task_error(q, target, arm, axes, e)
        jacobian(pose, axes, arm, Jt)
        omega, lam, _ = svd_direction(Jt, m, n, e, mode, fixed, omega_prev, lambda0, mu, dq)
        converged = err <= eps
        with_term = iterations == 0 and objective != OBJ_NONE
        if (converged and not with_term) or iterations == max_iter:
            break
        lam_max = max(lam_max, lam)
        if with_term:
            null_space_term(q, pose, axes, arm, topts, ws, e, dq)
        for j in range(n):
            lo, hi, _, _, col, _ = lims[j]
            v = q[j] + dq[j] * col
            if v < lo:
                v = lo
            if v > hi:
                v = hi
            q[j] = v
        omega_prev = omega
        iterations += 1
    pos = 0.0
    rot = 0.0
    for k in range(m):
        if rows[k] < 3:
            pos += e[k] * e[k]
        else:
            rot += e[k] * e[k]
    return converged, iterations, scale * sqrt(pos), sqrt(rot), omega, lam_max, omega_prev


def track_block(targets, at_waypoint, q_prev, omega_prev, arm, topts, bound, rows):
    """The sub-steps of a block (targets (B, 16)) from q_prev (N) with the ω history, until a stop rule ends it.

    As the block loop of :class:`rmms_cli.ik.tracking.Tracker` (``numpy_block``): row b (q, then
    :data:`ROW_FIELDS`) is written for every sub-step computed. Unless ``follow_through``: a sub-step that moves a
    joint j by more than ``bound[j]`` ends the block there (a configuration jump: its row is written, not counted);
    one that is not converged and is a waypoint (``at_waypoint[b]``) or more than one sub-step (``step`` m,
    ``angle_step`` rad) behind the path ends it after its row (not reached). Returns ``(rows counted, STOP_*)``.
    """
    n, m = arm[0], arm[1]
    step, angle_step, follow_through = topts[9], topts[10], topts[11]
    ws = (new_matrix(n, 6), new_floats(m), new_matrix(n, m), new_floats(n), new_floats(n), new_matrix(n, 6),
          new_floats(m), new_floats(n))
    q = new_floats(n)
    qp = new_floats(n)
    for j in range(n):
        qp[j] = q_prev[j]
    for b in range(len(rows)):
        for j in range(n):
            q[j] = qp[j]
        converged, iterations, pos, rot, omega, lam, history = track_substep(targets[b], q, omega_prev, arm, topts, ws)
        row = rows[b]
        big = 0.0
        jump = False
        for j in range(n):
            d = abs(q[j] - qp[j])
            big = max(big, d)
            if d > bound[j]:
                jump = True
            row[j] = q[j]
        row[n], row[n + 1], row[n + 2], row[n + 3] = 1.0 if converged else 0.0, iterations, pos, rot
        row[n + 4], row[n + 5], row[n + 6], row[n + 7] = omega, lam, history, big
        lost = (not converged) and (at_waypoint[b] != 0.0 or pos > step or rot > angle_step) and not follow_through
        if jump and not follow_through:
            return b, STOP_JUMP_LOST if lost else STOP_JUMP
        if lost:
            return b + 1, STOP_LOST
        q, qp = qp, q
        omega_prev = history
    return len(rows), STOP_NONE


#: The functions of this part of the kernel, callees first.
FUNCTIONS = ("limits_gradient", "singular_vectors", "manipulability_gradient", "null_space_term", "track_substep",
             "track_block")
