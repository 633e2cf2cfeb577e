"""One description of the IK algorithm: its forms compared step by step.

* the LAPACK twins of the plain build (rmms_cli.ik.lapack) against the kernel's own loops (kernel_linalg);
* the array forms of the steps (rmms_cli.ik.steps) against the kernel's scalar ones, ties included;
* whole solves, iteration by iteration (iterate, λ, ω, active set, line search): the plain build (the default
  install) against the compiled build (skipped only when numba is missing) and against the vectorized solver, on
  arms with limits, at singular starts, with the active set at work and with ties at a limit.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmms_cli.arm import load_arm
from rmms_cli.ik import IKOptions, builds, kernel, lapack, steps
from rmms_cli.ik.kernel_linalg import MODE_FIXED, MODE_PINV, MODE_SR
from rmms_cli.ik.vectorized import solve_many
from rmms_cli.kinematics.fk import fk
from tests.support import random_q

try:
    import numba  # noqa: F401

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - the test extra installs numba
    HAVE_NUMBA = False
needs_numba = pytest.mark.skipif(not HAVE_NUMBA, reason="numba is not installed (pip install 'rmms_cli[fast]'): "
                                 "no compiled build to compare")

REPO = Path(__file__).resolve().parents[2]
ARMS = {
    "rmms_6dof": REPO / "configs" / "rmms_6dof.yaml",
    "planar_3dof": REPO / "configs" / "planar_3dof.yaml",
    "cylindrical_rppr": REPO / "configs" / "cylindrical_rppr.yaml",
    "panda": REPO / "benchmarks" / "arms" / "panda.yaml",
    "puma560": REPO / "benchmarks" / "arms" / "puma560.yaml",
}
# (cylindrical_rppr's xyz+yaw has rank 3 of 4 at every configuration, so every step is a rank-deficient one where
# rounding decides; tests/ik/test_masked_tasks.py covers it by outcome.)
TASKS = {"rmms_6dof": "full", "planar_3dof": "planar", "cylindrical_rppr": "position", "panda": "full",
         "puma560": "xyz+yaw"}
REF = builds.REFERENCE  # the kernel as written, its own loops, in plain Python


@pytest.fixture(scope="module")
def arms():
    return {name: load_arm(str(path)) for name, path in ARMS.items()}


# --------------------------------------------------------------------------- the linear algebra: twins vs loops


def _jacobians(rng):
    """Full-rank, rank-deficient, tall and wide J (M x N), and one with a zero column."""
    out = []
    for m, n in ((6, 6), (6, 7), (3, 3), (3, 4), (6, 3), (4, 2)):
        out.append(rng.normal(size=(m, n)))
        low = rng.normal(size=(m, 1)) @ rng.normal(size=(1, n)) + rng.normal(size=(m, 2)) @ rng.normal(size=(2, n))
        out.append(low)  # rank ≤ 3
        z = rng.normal(size=(m, n))
        z[:, 0] = 0.0
        out.append(z)
    return out


def _twin_and_loop(J, e, mode, fixed, omega_prev, lam0=5e-8, mu=1 / math.sqrt(10)):
    m, n = J.shape
    K = min(m, n)
    Jt = [tuple(J[:, i]) for i in range(n)]
    dq_t, dq_l = [0.0] * n, [0.0] * n
    bufs = ([0.0] * (K * K), [0.0] * (K * K), [0.0] * n, [0.0] * K)
    got_t = lapack.direction(Jt, m, n, list(e), mode, fixed, omega_prev, lam0, mu, *bufs, dq_t)
    got_l = REF.direction(Jt, m, n, list(e), mode, fixed, omega_prev, lam0, mu, *bufs, dq_l)
    return (np.array(dq_t), *got_t), (np.array(dq_l), *got_l)


@pytest.mark.parametrize("mode, fixed, omega_prev", [(MODE_SR, 0.0, math.nan), (MODE_SR, 0.0, 1e3), (MODE_PINV, 0.0, 1.0),
                                                     (MODE_FIXED, 0.3, 1.0)])
def test_direction_twin_equals_the_kernel_loops(mode, fixed, omega_prev):
    """Same path (Cholesky or SVD), same λ, same ω, same singular flag, the same step up to rounding; a step
    equal to the least-squares / damped-least-squares formula."""
    rng = np.random.default_rng(1)
    for J in _jacobians(rng):
        e = rng.normal(size=J.shape[0])
        (dq_t, om_t, lam_t, sing_t), (dq_l, om_l, lam_l, sing_l) = _twin_and_loop(J, e, mode, fixed, omega_prev)
        assert sing_t == sing_l
        assert om_t == pytest.approx(om_l, rel=1e-9, abs=1e-12 * max(1.0, np.abs(J).max() ** min(J.shape)))
        assert lam_t == pytest.approx(lam_l, rel=1e-9, abs=1e-20)
        scale = max(1.0, float(np.abs(dq_l).max()))
        np.testing.assert_allclose(dq_t, dq_l, rtol=0, atol=1e-8 * scale)
        if not sing_l:  # the formula: J^T (J J^T + λI)^-1 e (M ≤ N) or (J^T J + λI)^-1 J^T e
            ref = np.linalg.lstsq(J.T @ J + lam_l * np.eye(J.shape[1]), J.T @ e, rcond=None)[0] if J.shape[0] > J.shape[1] \
                else J.T @ np.linalg.solve(J @ J.T + (lam_l + 1e-12 * np.max(np.diag(J @ J.T))) * np.eye(J.shape[0]), e)
            np.testing.assert_allclose(dq_l, ref, rtol=0, atol=1e-6 * scale)


def test_free_direction_twin_equals_the_loops_and_is_the_zeroed_column_step():
    """The active set solves on the free columns; that is the step of J with the blocked columns zeroed."""
    rng = np.random.default_rng(2)
    for m, n in ((6, 6), (6, 7), (3, 4), (3, 3)):
        J = rng.normal(size=(m, n))
        e = rng.normal(size=m)
        for blocked in ([0], [1, 2], list(range(n))):
            mask = [j in blocked for j in range(n)]
            n_free = n - len(blocked)
            Jt = [tuple(J[:, i]) for i in range(n)]
            for lam in (0.0, 0.05):
                dq_t, dq_l = np.zeros(n), [0.0] * n
                la = (None, None, None, None, [[0.0] * m for _ in range(n)], [0.0] * 36, [0.0] * 36, [0.0] * n, [0.0] * 6,
                      [0.0] * n)
                lapack.free_direction(Jt, m, n, list(e), mask, n_free, lam, la, dq_t)
                REF.free_direction(Jt, m, n, list(e), mask, n_free, lam, la, dq_l)
                np.testing.assert_allclose(dq_t, dq_l, rtol=0, atol=1e-9)
                assert all(dq_t[j] == 0.0 for j in blocked)
                Jz = J.copy()
                Jz[:, blocked] = 0.0
                np.testing.assert_allclose(dq_t, steps.step(Jz, e, lam), rtol=0, atol=1e-7)


def test_manipulability_twin_equals_the_loops_and_the_singular_values():
    rng = np.random.default_rng(3)
    for J in _jacobians(rng):
        m, n = J.shape
        K = min(m, n)
        Jt = [tuple(J[:, i]) for i in range(n)]
        a = lapack.manipulability(Jt, m, n, None, None)
        b = REF.manipulability(Jt, m, n, [0.0] * (K * K), [0.0] * (K * K))
        ref = float(np.prod(np.linalg.svd(J, compute_uv=False)))
        S = np.linalg.svd(J, compute_uv=False)
        size = max(1.0, float(S[0])) ** K
        assert a == pytest.approx(b, rel=1e-9, abs=1e-13 * size)
        assert b == pytest.approx(ref, rel=1e-9, abs=1e-13 * size)


def test_jacobi_svd_gives_the_singular_values():
    """The kernel's one-sided Jacobi SVD (compiled in the fast extra, so that it needs no LAPACK) against numpy,
    rank-deficient J included."""
    rng = np.random.default_rng(8)
    for J in _jacobians(rng):
        m, n = J.shape
        Jt = [tuple(J[:, i]) for i in range(n)]
        S = np.sort(np.array(REF.svd_of(Jt, m, n, [0.0] * m, False)[2]))[::-1]
        np.testing.assert_allclose(S, np.linalg.svd(J, compute_uv=False), rtol=0, atol=1e-13 * np.abs(J).max())


def test_public_fallback_of_the_private_gufuncs_gives_the_same_numbers():
    """lapack uses numpy.linalg._umath_linalg (the one module that does) and falls back to the public functions."""
    rng = np.random.default_rng(4)
    cases = [(J, rng.normal(size=J.shape[0])) for J in _jacobians(rng)]
    private = lapack.API
    try:
        got = {}
        for api in ("private", "public"):
            assert lapack.select(api == "private") == (api if private == "private" else "public")
            got[api] = [_twin_and_loop(J, e, MODE_SR, 0.0, math.nan)[0] for J, e in cases]
            A = np.stack([np.eye(3) * 2.0, np.ones((3, 3))])  # the second is not positive definite
            L = lapack.cholesky_lower(A)
            np.testing.assert_allclose(L[0], np.sqrt(2.0) * np.eye(3))
            assert np.isnan(L[1]).any()
            G = rng.normal(size=(5, 4, 4))
            P = G @ np.swapaxes(G, -1, -2) + 0.1 * np.eye(4)  # a stack of positive definite matrices
            b = rng.normal(size=(5, 4))
            x = lapack.solve_stack(P, b)
            assert x.shape == (5, 4)
            np.testing.assert_allclose(np.einsum("sij,sj->si", P, x), b, rtol=0, atol=1e-10)
        for a, b in zip(got["private"], got["public"]):
            np.testing.assert_allclose(a[0], b[0], rtol=0, atol=1e-9)
            assert a[2] == b[2] and a[3] == b[3]
    finally:
        lapack.select(private == "private")


# --------------------------------------------------------------------------- the steps: array forms vs the kernel


_angles = st.floats(-20.0, 20.0, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(v=_angles, lo=st.floats(-3.0, 0.0), width=st.floats(0.0, 6.0), prism=st.booleans(), bounded=st.booleans())
def test_limit_one_scalar_and_array_forms_agree_bit_for_bit(v, lo, width, prism, bounded):
    hi = lo + width
    limits = np.array([[lo, hi] if (bounded or prism) else [-np.inf, np.inf]])
    got = float(steps.limits(np.array([v]), limits, np.array([prism]))[0])
    want = kernel.limit_one(v, limits[0, 0], limits[0, 1], prism, bounded or prism)
    assert got == want
    if bounded or prism:
        assert lo <= got <= hi
    else:
        assert -math.pi <= got < math.pi
    assert kernel.wrap_angle(v) == float(steps.wrap_angle(v))


def test_ties_at_a_limit_have_one_rule():
    """A revolute value exactly half-way round between hi and lo + 2π goes to hi, in every form; the wrap of
    ±π goes to -π (also in the active set's test), in every form."""
    lo, hi = -2.5, 2.5
    w = math.pi  # (w - hi) == (lo + 2π - w) exactly for these limits?
    while (w - hi) != (lo + 2 * math.pi - w):
        w = math.nextafter(w, 4.0)
    limits = np.array([[lo, hi]])
    assert kernel.limit_one(w, lo, hi, False, True) == hi
    assert float(steps.limits(np.array([w]), limits, np.array([False]))[0]) == hi
    assert kernel.wrap_angle(math.pi) == -math.pi == float(steps.wrap_angle(math.pi))
    assert kernel.wrap_angle(-math.pi) == -math.pi == float(steps.wrap_angle(-math.pi))
    assert kernel.mod_2pi(-1e-300) == 0.0 == float(steps.mod_2pi(-1e-300))


@settings(max_examples=200, deadline=None)
@given(q=st.lists(st.floats(-3.5, 3.5), min_size=4, max_size=4), dq=st.lists(st.floats(-8.0, 8.0), min_size=4, max_size=4),
       at=st.lists(st.sampled_from([None, "lo", "hi"]), min_size=4, max_size=4))
def test_blocked_joints_scalar_and_array_forms_agree(q, dq, at):
    dh = load_arm(str(ARMS["cylindrical_rppr"])).dh
    q = np.array(q)
    for j, where in enumerate(at):
        if where is not None:
            q[j] = dh.limits[j, 0 if where == "lo" else 1]
    q = steps.limits(q, dh.limits, dh.prismatic)
    arm = builds.pack_arm(dh, np.arange(6), arrays=False)
    dq = np.array(dq)
    blocked = [False] * 4
    count = kernel.blocked_joints(q.tolist(), dq.tolist(), arm, blocked)
    col = np.where(dh.prismatic, dh.length_scale(), 1.0)
    want = steps.blocked_joints(q, dq * col, dh.limits, dh.prismatic)
    assert blocked == want.tolist() and count == int(want.sum())


def test_restart_starts_scalar_and_array_forms_agree_bit_for_bit(arms):
    for dh in (a.dh for a in arms.values()):
        arm = builds.pack_arm(dh, np.arange(6), arrays=False)
        shift = steps.restart_shift(dh.n_joints, 7).tolist()
        want = steps.restart_starts(dh.limits, np.arange(1, 40), 7)
        for k in range(1, 40):
            out = [0.0] * dh.n_joints
            kernel.restart_start(k, arm, shift, out)
            assert out == want[k - 1].tolist()


def test_rotation_log_scalar_and_array_forms_agree():
    rng = np.random.default_rng(6)
    axes = rng.normal(size=(200, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = np.concatenate([rng.uniform(0, np.pi, 190), np.full(5, np.pi), np.full(5, np.pi - 1e-9)])
    from rmms_cli.spatial import se3

    R = np.array([se3.rodrigues(a, t) for a, t in zip(axes, angles)]) if hasattr(se3, "rodrigues") else None
    if R is None:
        K = np.zeros((200, 3, 3))
        K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -axes[:, 2], axes[:, 1], -axes[:, 0]
        K = K - np.swapaxes(K, 1, 2)
        s, c = np.sin(angles)[:, None, None], np.cos(angles)[:, None, None]
        R = np.eye(3) + s * K + (1 - c) * (K @ K)
    arr = steps.rotation_log(R)
    for k in range(200):
        np.testing.assert_array_equal(arr[k], kernel.rotation_log(*R[k].ravel().tolist()))


# --------------------------------------------------------------------------- whole solves, step by step


def _by_attempt(trace: list[dict]) -> dict[int, list[dict]]:
    out: dict[int, list[dict]] = {}
    for row in trace:
        out.setdefault(row["attempt"], []).append(row)
    return out


def _stationary(rows: list[dict], k: int) -> bool:
    """From row k on, |e|² stays within 1e-9 (relative) of its value: the attempt sits at a stationary point, where
    whether a trial decreases |e|² is decided by rounding (the two forms may then try more or fewer halvings)."""
    f = rows[k]["error_norm2"]
    return all(abs(r["error_norm2"] - f) <= 1e-9 * max(f, 1e-300) for r in rows[k:])


def _compare(a: list[dict], b: list[dict], atol_q: float = 1e-8, what: str = "") -> None:
    """Two traces, attempt by attempt and row by row: the same decisions (kind, active set, exact singularity,
    line-search trials) and the same numbers up to rounding (iterate, λ, ω, error). The one allowed difference is
    the line search of an attempt that has stalled at a stationary point (:func:`_stationary`): there both forms
    must end the attempt with the same |e|²."""
    A, B = _by_attempt(a), _by_attempt(b)
    assert sorted(A) == sorted(B), f"{what}: attempts {sorted(A)} vs {sorted(B)}"
    for att in A:
        ra_all, rb_all = A[att], B[att]
        for k, (ra, rb) in enumerate(zip(ra_all, rb_all)):
            where = f"{what}: attempt {att} iteration {ra['iteration']}"
            if (ra["kind"], ra["trials"]) != (rb["kind"], rb["trials"]) and _stationary(ra_all, k) and _stationary(rb_all, k):
                assert ra_all[-1]["error_norm2"] == pytest.approx(rb_all[-1]["error_norm2"], rel=1e-9), where
                break
            for key in ("iteration", "kind", "blocked", "singular", "trials"):
                assert ra[key] == rb[key], f"{where}: {key} {ra[key]} vs {rb[key]}"
            np.testing.assert_allclose(ra["q"], rb["q"], rtol=0, atol=atol_q, err_msg=where)
            for key in ("lambda", "manipulability", "max_error", "error_norm2", "step", "alpha"):
                assert ra[key] == pytest.approx(rb[key], rel=1e-6, abs=1e-12), f"{where}: {key}"
        else:
            assert len(ra_all) == len(rb_all), f"{what}: attempt {att}: {len(ra_all)} vs {len(rb_all)} iterations"


def _cases(arms):
    """(name, dh, target, q0, options, label): random reachable targets from random starts, singular starts,
    starts at a limit with targets beyond it (the active set at work) and a start half-way round outside the limits
    (a tie)."""
    rng = np.random.default_rng(11)
    out = []
    for name, arm in arms.items():
        dh = arm.dh
        n = dh.n_joints
        opts = IKOptions(task=TASKS[name], restarts=3, max_iter=40, trace=True)
        Q = random_q(dh, 6, rng)
        T = fk(dh, random_q(dh, 6, rng))
        for k in range(6):
            out.append((name, dh, T[k], Q[k], opts, f"random {k}"))
        out.append((name, dh, T[0], np.zeros(n), opts, "home (singular for most arms)"))
        q_lim = steps.limits(Q[1].copy(), dh.limits, dh.prismatic)
        q_lim[1] = dh.limits[1, 1]
        beyond = q_lim.copy()
        beyond[1] += 0.4 if not dh.prismatic[1] else 0.05
        out.append((name, dh, fk(dh, beyond), q_lim, opts, "at a limit, target beyond it"))
        lo, hi = dh.limits[0]
        if not dh.prismatic[0] and np.isfinite(lo) and hi - lo < 2 * math.pi:
            tie = Q[2].copy()
            tie[0] = 0.5 * (hi + lo + 2 * math.pi)
            out.append((name, dh, T[2], tie, opts, "start half-way round outside the limits"))
    return out


@needs_numba
def test_plain_and_compiled_builds_agree_step_by_step(arms):
    """The default install (plain build, LAPACK twins) and the compiled build of the same kernel take the same
    steps: the three drifts of issue 9 (active set, rounding at a limit, the first-attempt guard) cannot recur."""
    from rmms_cli.ik import compiled

    blocked_seen = singular_seen = 0
    for name, dh, T, q0, opts, label in _cases(arms):
        plain = builds.solve_one_plain(dh, T, q0, opts)
        outs, traces = compiled.run(dh, T[None], q0[None], opts, quiet=True)
        fast = builds.result_from_row(outs[0], dh.n_joints, opts, traces[0])
        _compare(plain.trace, fast.trace, atol_q=1e-6, what=f"{name}, {label}")
        assert plain.converged == fast.converged and plain.restarts_used == fast.restarts_used
        if plain.converged:
            np.testing.assert_allclose(plain.q, fast.q, rtol=0, atol=1e-6)
        blocked_seen += sum(bool(r["blocked"]) for r in plain.trace)
        singular_seen += sum(r["singular"] for r in plain.trace)
    assert blocked_seen and singular_seen  # the cases exercise the active set and exact singularities


@needs_numba
def test_reference_and_compiled_builds_agree_to_the_last_bits(arms):
    """The kernel's own loops in plain Python and the same code compiled: the same arithmetic."""
    from rmms_cli.ik import compiled

    for name, dh, T, q0, opts, label in _cases(arms)[::3]:
        ref = builds.solve_one_plain(dh, T, q0, opts, REF)
        outs, traces = compiled.run(dh, T[None], q0[None], opts, quiet=True)
        fast = builds.result_from_row(outs[0], dh.n_joints, opts, traces[0])
        _compare(ref.trace, fast.trace, atol_q=1e-12, what=f"{name}, {label}")


def test_plain_build_and_vectorized_solver_agree_step_by_step(arms):
    """The vectorized numpy solver of solve_batch (many targets and parallel restart attempts at once) takes the
    kernel's steps for every target, whatever the batch."""
    cases = _cases(arms)
    by_arm: dict[str, list] = {}
    for case in cases:
        by_arm.setdefault(case[0], []).append(case)
    blocked_seen = 0
    for name, group in by_arm.items():
        dh, opts = group[0][1], group[0][4]
        targets = np.array([c[2] for c in group])
        starts = np.array([c[3] for c in group])
        batch = solve_many(dh, targets, starts, opts)
        for (_, _, T, q0, _, label), got in zip(group, batch):
            plain = builds.solve_one_plain(dh, T, q0, opts)
            _compare(plain.trace, got.trace, atol_q=1e-6, what=f"{name}, {label}")
            assert (plain.converged, plain.restarts_used) == (got.converged, got.restarts_used)
            if plain.converged:
                assert plain.iterations == got.iterations
                np.testing.assert_allclose(plain.q, got.q, rtol=0, atol=1e-6)
            assert plain.last_lambda == pytest.approx(got.last_lambda, rel=1e-6, abs=1e-15)
            blocked_seen += sum(bool(r["blocked"]) for r in plain.trace)
    assert blocked_seen


def test_first_attempt_is_reported_even_when_no_attempt_improves_on_it(arms):
    """The ``best_att < 0`` guard, in every form: with restarts that all end worse (or equal), the first attempt's
    own end point is reported (not its start)."""
    dh = arms["planar_3dof"].dh
    far = np.eye(4)
    far[0, 3] = 50.0  # unreachable
    opts = IKOptions(task="planar", restarts=2, max_iter=5, trace=True)
    q0 = np.array([0.1, 0.2, 0.3])
    plain = builds.solve_one_plain(dh, far, q0, opts)
    vec = solve_many(dh, far[None], q0[None], opts)[0]
    assert not plain.converged and not vec.converged
    np.testing.assert_allclose(plain.q, vec.q, rtol=0, atol=1e-9)
    assert plain.iterations == vec.iterations
    ends = {}
    for r in plain.trace:
        ends[r["attempt"]] = r
    assert plain.iterations > 0 and not np.allclose(plain.q, q0)
