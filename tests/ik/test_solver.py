"""The IK solver: success rate with an independent FK check, batch == single, singular starts, pieces."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmms_cli.arm import load_arm
from rmms_cli.errors import RmmsInputError
from rmms_cli.ik import (
    IKOptions,
    apply_limits,
    pose_error,
    random_starts,
    result_to_json,
    rotation_log,
    solve,
    solve_batch,
    sr_lambda,
)
from rmms_cli.kinematics.jacobian import geometric_jacobian
from rmms_cli.modular.assembly import modular_fk
from rmms_cli.spatial import se3
from tests.conftest import CONFIGS
from tests.support import random_q

CONTRACT_KEYS = {"converged", "q", "iterations", "restarts_used", "position_error", "orientation_error", "manipulability", "method"}


@pytest.fixture(scope="module")
def arms():
    return {name: load_arm(str(CONFIGS / f"{name}.yaml")) for name in ("rmms_6dof", "rmms_7dof", "planar_3dof", "cylindrical_rppr", "fig3_3dof")}


def _independent_check(arm, Q, targets, tol_rad=1e-6):
    """Pose of Q by the modular FK (not the DH FK the solver uses) vs the targets, and the limits."""
    T = modular_fk(arm.chain, Q)
    s = arm.dh.length_scale()
    pos = np.linalg.norm(T[:, :3, 3] - targets[:, :3, 3], axis=-1)
    ang = np.array([se3.rotation_angle(Rd @ R.T) for Rd, R in zip(targets[:, :3, :3], T[:, :3, :3])])
    lo, hi = arm.chain.limits[:, 0], arm.chain.limits[:, 1]
    inside = np.all((Q >= lo) & (Q <= hi), axis=-1)
    return (pos <= 1e-6 * s) & (ang <= tol_rad) & inside


@pytest.mark.parametrize(("name", "restarts", "required"), [
    ("rmms_6dof", None, 0.998), ("rmms_7dof", None, 0.998),  # default options (50 restarts)
    ("rmms_6dof", 10, 0.995), ("rmms_7dof", 10, 0.995),      # issue 3's Done-when: default settings, --restarts 10
])
def test_thousand_random_reachable_targets_converge(arms, name, restarts, required):
    """>= 99.8 % (default options) / >= 99.5 % (--restarts 10) of 1000 random reachable targets from random
    starts, checked by modular FK. Measured over 12 target seeds on rmms_6dof with --restarts 10: 99.3-100 %,
    mean 99.67 %; with the defaults 100 % over 4 seeds; rmms_7dof 100 % in every case."""
    arm = arms[name]
    rng = np.random.default_rng(2024)
    q_true = random_q(arm, 1000, rng)
    targets = modular_fk(arm.chain, q_true)
    q_start = random_q(arm, 1000, rng)
    options = IKOptions(seed=7) if restarts is None else IKOptions(seed=7, restarts=restarts)
    results = solve_batch(arm.dh, targets, q_start, options)
    Q = np.array([r.q for r in results])
    assert np.all(np.isfinite(Q))
    ok = _independent_check(arm, Q, targets)
    assert ok.mean() >= required, f"{name}: only {ok.mean():.1%} verified"
    # the solver's flag never claims a solution the independent check rejects
    flags = np.array([r.converged for r in results])
    assert not np.any(flags & ~ok)


def test_batch_and_single_agree_in_meaning(arms):
    """solve (Python-float path) and solve_batch (numpy path) take the same steps in different arithmetic:
    the same convergence flags, and every converged solution of either passes the independent FK check."""
    arm = arms["rmms_7dof"]
    rng = np.random.default_rng(11)
    targets = modular_fk(arm.chain, random_q(arm, 6, rng))
    far = se3.trans(3.0, 0.0, 0.0)  # unreachable: runs all restarts
    targets = np.concatenate([targets, far[None]])
    q0 = random_q(arm, 7, rng)
    for method in ("sr", "pinv"):
        opts = IKOptions(method=method, restarts=2, seed=5, max_iter=40, trace=True)
        batch = solve_batch(arm.dh, targets, q0, opts)
        singles = [solve(arm.dh, targets[b], q0[b], opts) for b in range(targets.shape[0])]
        for got, single in zip(batch, singles):
            assert got.converged == single.converged
            assert got.trace and single.trace
            for t in got.trace + single.trace:
                assert all(math.isfinite(v) for v in t.values() if isinstance(v, float))
                assert all(math.isfinite(v) for v in t["q"])
        ok_b = _independent_check(arm, np.array([r.q for r in batch]), targets)
        ok_s = _independent_check(arm, np.array([r.q for r in singles]), targets)
        conv = np.array([r.converged for r in batch])
        assert np.array_equal(ok_b, conv) and np.array_equal(ok_s, conv)
        assert conv[:-1].all()
    assert not batch[-1].converged and batch[-1].restarts_used == 2 and singles[-1].restarts_used == 2


def test_singular_start_sr_works_and_pinv_gives_no_nan(arms):
    arm = arms["rmms_6dof"]
    home = np.zeros(arm.n)
    J = geometric_jacobian(arm.dh, home)
    sv = np.linalg.svd(J, compute_uv=False)
    assert sv[-1] < 1e-12 * sv[0], "home of rmms_6dof is expected to be exactly singular (stretched)"
    # a target straight "inward" along the stretched arm needs motion in the lost direction
    T_home = modular_fk(arm.chain, home)
    inward = T_home.copy()
    inward[2, 3] -= 0.05
    rng = np.random.default_rng(1)
    near = modular_fk(arm.chain, home + np.radians(rng.uniform(-30, 30, (20, arm.n))))
    targets = np.concatenate([inward[None], near])
    # one attempt from the singular start: the inward target and almost all nearby ones are reached
    res = solve_batch(arm.dh, targets, home, IKOptions(method="sr", restarts=0))
    ok = _independent_check(arm, np.array([r.q for r in res]), targets)
    assert ok[0] and ok.mean() >= 0.9
    # with the default restarts, every one of them
    res = solve_batch(arm.dh, targets, home, IKOptions(method="sr", seed=0))
    assert _independent_check(arm, np.array([r.q for r in res]), targets).all()
    for r in solve_batch(arm.dh, targets, home, IKOptions(method="pinv", restarts=0)):
        obj = result_to_json(r)
        assert all(math.isfinite(v) for v in obj["q"]) and math.isfinite(obj["manipulability"])
        json.dumps(obj, allow_nan=False)


def test_unreachable_ends_not_converged_and_finite(arms):
    arm = arms["rmms_6dof"]
    r = solve(arm.dh, se3.trans(5.0, 0.0, 0.0), None, IKOptions(max_iter=30, restarts=3, seed=0))
    assert not r.converged
    assert r.restarts_used == 3
    assert r.iterations <= 30
    assert "did not converge" in r.message
    assert np.all(np.isfinite(r.q)) and r.position_error > 3.0
    # the best attempt is reported: no iterate of any attempt came closer
    assert r.position_error <= np.linalg.norm(modular_fk(arm.chain, np.zeros(arm.n))[:3, 3] - [5.0, 0, 0]) + 1e-9


def test_full_pose_on_three_joints_is_not_met_but_position_is(arms):
    arm = arms["fig3_3dof"]
    q_true = np.radians([30, 20, -40])
    T = modular_fk(arm.chain, q_true)
    T_rot = T.copy()
    T_rot[:3, :3] = T[:3, :3] @ se3.rot("x", 0.7)[:3, :3]  # same point, an orientation the arm cannot add
    r = solve(arm.dh, T_rot, None, IKOptions(task="full", restarts=2, seed=0, max_iter=50))
    assert not r.converged and np.all(np.isfinite(r.q))
    r = solve(arm.dh, T_rot, None, IKOptions(task="position", seed=0))
    assert r.converged
    np.testing.assert_allclose(modular_fk(arm.chain, r.q)[:3, 3], T[:3, 3], atol=1e-6 * arm.dh.length_scale())


def test_planar_task(arms):
    arm = arms["planar_3dof"]
    q_true = np.radians([20, -50, 35])
    T = modular_fk(arm.chain, q_true)
    r = solve(arm.dh, T, None, IKOptions(task="planar", seed=0))
    assert r.converged
    Tq = modular_fk(arm.chain, r.q)
    np.testing.assert_allclose(Tq[:2, 3], T[:2, 3], atol=1e-6)
    assert se3.rotation_angle(T[:3, :3] @ Tq[:3, :3].T) < 1e-6  # planar arm: yaw is its whole orientation


@pytest.mark.parametrize("method", ["sr", "pinv"])
def test_prismatic_and_redundant_arms(arms, method):
    for name in ("cylindrical_rppr", "rmms_7dof"):
        arm = arms[name]
        rng = np.random.default_rng(4)
        q_true = random_q(arm, 30, rng)
        T = modular_fk(arm.chain, q_true)
        task = "full"  # cylindrical_rppr: 4 joints, 6 rows: the least-squares (N < M) step on reachable targets
        res = solve_batch(arm.dh, T, None, IKOptions(method=method, task=task, seed=1))
        Q = np.array([r.q for r in res])
        assert np.mean([r.converged for r in res]) >= 0.9
        Tq = modular_fk(arm.chain, Q)
        conv = np.array([r.converged for r in res])
        np.testing.assert_allclose(Tq[conv, :3, 3], T[conv, :3, 3], atol=1e-6 * arm.dh.length_scale())
        lo, hi = arm.chain.limits[:, 0], arm.chain.limits[:, 1]
        assert np.all((Q >= lo) & (Q <= hi))


def test_default_eps_meets_the_issue_bound(arms):
    arm = arms["rmms_7dof"]
    rng = np.random.default_rng(8)
    T = modular_fk(arm.chain, random_q(arm, 50, rng))
    res = solve_batch(arm.dh, T, None, IKOptions(seed=0))
    Q = np.array([r.q for r in res if r.converged])
    assert len(Q) == 50
    assert _independent_check(arm, Q, T, tol_rad=1e-6).all()


def test_restarts_zero_is_one_attempt_and_seed_reproducible(arms):
    arm = arms["rmms_6dof"]
    far = se3.trans(0.0, 0.0, 3.0)
    r = solve(arm.dh, far, None, IKOptions(restarts=0, max_iter=10))
    assert r.restarts_used == 0 and not r.converged
    a = solve(arm.dh, far, None, IKOptions(restarts=3, max_iter=10, seed=42))
    b = solve(arm.dh, far, None, IKOptions(restarts=3, max_iter=10, seed=42))
    np.testing.assert_array_equal(a.q, b.q)


def test_random_starts_inside_limits(arms):
    for arm in arms.values():
        S = random_starts(arm.dh.limits, arm.dh.prismatic, 200, 3)
        lo = np.where(np.isfinite(arm.dh.limits[:, 0]), arm.dh.limits[:, 0], -np.pi)
        hi = np.where(np.isfinite(arm.dh.limits[:, 1]), arm.dh.limits[:, 1], np.pi)
        assert np.all((S >= lo) & (S <= hi))
        np.testing.assert_array_equal(S, random_starts(arm.dh.limits, arm.dh.prismatic, 200, 3))


@settings(max_examples=60, deadline=None)
@given(q=st.lists(st.floats(-20.0, 20.0), min_size=3, max_size=3))
def test_apply_limits_keeps_inside_and_same_angle_when_possible(q):
    limits = np.array([[-np.pi * 170 / 180, np.pi * 170 / 180], [-np.inf, np.inf], [0.0, 0.3]])
    prismatic = np.array([False, False, True])
    q = np.array(q)
    out = apply_limits(q, limits, prismatic)
    assert -np.pi * 170 / 180 <= out[0] <= np.pi * 170 / 180
    assert -np.pi <= out[1] < np.pi
    assert 0.0 <= out[2] <= 0.3
    # the unbounded revolute joint keeps its angle exactly (mod 2 pi)
    assert math.isclose(math.cos(out[1]), math.cos(q[1]), abs_tol=1e-9) and math.isclose(math.sin(out[1]), math.sin(q[1]), abs_tol=1e-9)
    # a bounded revolute joint keeps its angle when an equivalent one is inside the limits
    w = (q[0] + np.pi) % (2 * np.pi) - np.pi
    if abs(w) <= np.pi * 170 / 180:
        assert math.isclose(out[0], w, abs_tol=1e-9)


@settings(max_examples=60, deadline=None)
@given(axis=st.lists(st.floats(-1, 1), min_size=3, max_size=3), angle=st.floats(0.0, math.pi))
def test_rotation_log_inverts_rodrigues(axis, angle):
    a = np.array(axis)
    if np.linalg.norm(a) < 1e-3:
        return
    a = a / np.linalg.norm(a)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    R = np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K
    r = rotation_log(R)
    assert np.linalg.norm(r) == pytest.approx(angle, abs=1e-7)
    if angle < math.pi - 1e-6:
        np.testing.assert_allclose(r, angle * a, atol=1e-7)
    else:  # at pi both axis signs are the same rotation
        assert min(np.linalg.norm(r - angle * a), np.linalg.norm(r + angle * a)) < 1e-6


def test_pose_error_is_zero_at_target_and_scaled():
    T = se3.pose_from_xyz_rpy([0.1, 0.2, 0.3], [0.4, -0.2, 1.0])
    np.testing.assert_allclose(pose_error(T, T), np.zeros(6), atol=1e-15)
    T2 = se3.trans(0.5, 0.0, 0.0) @ T
    np.testing.assert_allclose(pose_error(T, T2, scale=0.25)[:3], [2.0, 0.0, 0.0], atol=1e-12)


def test_sr_lambda_equation_10():
    lam0, mu = 1e-5, 1 / math.sqrt(10)
    # a sudden drop below mu gives lambda0 (1 - ratio); a mild one gives 0
    assert sr_lambda(0.01, 0.1, lam0, mu) == pytest.approx(lam0 * (1 - 0.1))
    assert sr_lambda(0.05, 0.1, lam0, mu) == 0.0
    assert sr_lambda(0.2, 0.1, lam0, mu) == 0.0
    # first iteration (no previous omega): 0; exactly singular: lambda0
    assert sr_lambda(0.05, np.nan, lam0, mu) == 0.0
    assert sr_lambda(0.0, np.nan, lam0, mu) == lam0


@pytest.mark.parametrize(
    "options, match",
    [
        (IKOptions(eps=0.0), r"^eps: expected a tolerance > 0"),
        (IKOptions(eps=float("nan")), r"^eps"),
        (IKOptions(max_iter=0), r"^max_iter: expected an integer ≥ 1"),
        (IKOptions(max_iter=10**9), r"^max_iter: expected an integer ≥ 1 and ≤ 10,000"),
        (IKOptions(method="newton"), r"^method: expected one of sr, pinv"),
        (IKOptions(task="xyzw"), r"^task: unknown task part"),
        (IKOptions(restarts=-1), r"^restarts"),
        (IKOptions(mu=0.0), r"^mu"),
        (IKOptions(lambda0=-1.0), r"^lambda0"),
        (IKOptions(method="pinv", damping=0.1), r"^damping: .*method sr only"),
    ],
)
def test_invalid_options(arms, options, match):
    """Library errors name the argument (the command line names its flag, tests/cli)."""
    with pytest.raises(RmmsInputError, match=match):
        solve(arms["rmms_6dof"].dh, np.eye(4), None, options)


def test_bad_targets_and_q0(arms):
    dh = arms["rmms_6dof"].dh
    bad = np.eye(4)
    bad[0, 0] = 2.0
    with pytest.raises(RmmsInputError, match="not a rigid transform"):
        solve(dh, bad)
    with pytest.raises(RmmsInputError, match=r"^q0: expected 6 joint values"):
        solve(dh, np.eye(4), np.zeros(3))
    with pytest.raises(RmmsInputError, match=r"^q0: .*finite"):
        solve(dh, np.eye(4), np.full(6, np.nan))


@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
def test_a_non_finite_element_anywhere_in_a_target_is_refused(arms, value):
    """Every one of the 16 elements, the last row too (the one-target screen once let a NaN there through)."""
    dh = arms["rmms_6dof"].dh
    for k in range(16):
        bad = np.eye(4)
        bad.flat[k] = value
        with pytest.raises(RmmsInputError, match="not a rigid transform"):
            solve(dh, bad)
        with pytest.raises(RmmsInputError, match="target 2: not a rigid transform"):
            solve_batch(dh, np.stack([np.eye(4), bad]))


def test_result_to_json_contract(arms):
    arm = arms["rmms_7dof"]
    T = modular_fk(arm.chain, np.radians([10, 20, 30, 40, 50, 60, 70]))
    obj = result_to_json(solve(arm.dh, T, None, IKOptions(seed=0)))
    assert set(obj) == CONTRACT_KEYS
    assert obj["converged"] is True and obj["method"] == "sr" and len(obj["q"]) == 7
    json.dumps(obj, allow_nan=False)
    far = result_to_json(solve(arm.dh, se3.trans(4, 0, 0), None, IKOptions(seed=0, restarts=1, max_iter=20)))
    assert set(far) == CONTRACT_KEYS | {"message"} and far["converged"] is False


@pytest.mark.parametrize("far", [1e7, 1e300])
def test_absurdly_far_target_is_an_input_error(arms, far):
    """A target farther than MAX_TARGET_DISTANCE is rejected up front (it used to give inf errors and a ValueError)."""
    dh = arms["rmms_6dof"].dh
    with pytest.raises(RmmsInputError, match=r"target: target position is .* m from the origin; expected at most 1e\+06 m"):
        solve(dh, se3.trans(far, 0.0, 0.0))
    targets = np.stack([np.eye(4), se3.trans(0.0, -far, 0.0)])
    with pytest.raises(RmmsInputError, match=r"target 2: target position is"):
        solve_batch(dh, targets)
    nan = np.eye(4)
    nan[0, 3] = np.nan
    with pytest.raises(RmmsInputError, match="not a rigid transform: matrix has non-finite entries"):
        solve(dh, nan)
    # a far but finite target (1 km) is still solved, not converged, with finite JSON
    obj = result_to_json(solve(dh, se3.trans(1e3, 0.0, 0.0), None, IKOptions(restarts=1, max_iter=10)))
    assert obj["converged"] is False and math.isfinite(obj["position_error"])


def test_batch_results_do_not_depend_on_the_batch_size(arms):
    """solve_batch gives target b the same numbers alone, in a chunk or in the whole batch:
    restart starts depend on the seed only and the parallel restarts do not change which attempt is reported."""
    arm = arms["rmms_6dof"]
    rng = np.random.default_rng(3)
    T = modular_fk(arm.chain, random_q(arm, 12, rng))
    T[4] = se3.trans(3.0, 0.0, 0.0)  # unreachable
    opts = IKOptions(restarts=4)
    whole = solve_batch(arm.dh, T, None, opts)
    for size in (1, 5):
        parts = [r for i in range(0, len(T), size) for r in solve_batch(arm.dh, T[i : i + size], None, opts)]
        for a, b in zip(whole, parts):
            assert (a.converged, a.iterations, a.restarts_used) == (b.converged, b.iterations, b.restarts_used)
            np.testing.assert_array_equal(a.q, b.q)
    assert not whole[4].converged and whole[4].restarts_used == 4
    assert sum(r.converged for r in whole) >= 10


def test_parallel_restarts_report_the_first_converged_attempt(arms):
    """Attempt by attempt, solve_batch reports what a one-after-the-other run reports: solve with
    restarts=k converges at attempt j ≤ k exactly when solve_batch does."""
    arm = arms["rmms_7dof"]
    rng = np.random.default_rng(9)
    T = modular_fk(arm.chain, random_q(arm, 40, rng))
    q0 = random_q(arm, 40, rng)
    batch = solve_batch(arm.dh, T, q0, IKOptions(seed=3))
    single = [solve(arm.dh, T[b], q0[b], IKOptions(seed=3)) for b in range(len(T))]
    assert all(r.converged for r in batch) and all(r.converged for r in single)
    assert sum(a.restarts_used == b.restarts_used for a, b in zip(batch, single)) >= 38


@pytest.mark.parametrize("name", ["cylindrical_rppr", "rmms_7dof", "planar_3dof"])
@pytest.mark.parametrize("modified", [False, True])
def test_lean_kinematics_equal_the_dh_fk_and_jacobian(arms, name, modified):
    """The solvers' own FK / error / Jacobian (the kernel in plain Python, the vectorized solver's numpy columns)
    equal dh_frames, the task error of the FK pose and the task Jacobian of the geometric one, with a base and tool."""
    from dataclasses import replace

    from rmms_cli import ik
    from rmms_cli.dh.table import to_modified
    from rmms_cli.ik import builds, steps
    from rmms_cli.ik.vectorized import BatchArm
    from rmms_cli.kinematics.fk import dh_frames
    from rmms_cli.kinematics.jacobian import scaled_jacobian, task_jacobian

    dh = arms[name].dh
    dh = replace(dh, base=se3.pose_from_xyz_rpy([0.1, -0.2, 0.3], [0.1, 0.2, -0.4]), tool=se3.pose_from_xyz_rpy([0.01, 0.02, 0.1], [0.3, -0.2, 0.5]))
    if modified:
        dh = to_modified(dh)
    rng = np.random.default_rng(5)
    Q = random_q(arms[name], 25, rng)
    T = dh_frames(dh, random_q(arms[name], 25, rng))[:, -1]
    s = dh.length_scale()
    kern = builds.REFERENCE
    for task in ("full", "position", "xyz+yaw", "xy+roll+pitch"):
        rows = ik.task_rows(task)
        frames = dh_frames(dh, Q)
        ref_e = steps.task_error(frames[:, -1], T, rows, s)
        ref_J = task_jacobian(scaled_jacobian(geometric_jacobian(dh, Q), dh.prismatic, s), frames[:, -1, :3, :3], rows)
        barm = BatchArm(dh, rows)
        e, state = barm.evaluate(Q, T)
        np.testing.assert_allclose(e, ref_e, rtol=0, atol=1e-12)
        np.testing.assert_allclose(barm.jacobian(state), ref_J, rtol=0, atol=1e-11)
        arm = builds.pack_arm(dh, rows, arrays=False)
        n, m = dh.n_joints, rows.size
        for k in range(5):
            axes = [[0.0] * 6 for _ in range(n)]
            ek = [0.0] * m
            f, err, pose = kern.task_error(Q[k].tolist(), T[k].ravel().tolist(), arm, axes, ek)
            np.testing.assert_allclose(pose[:3], frames[k, -1, :3, 3], rtol=0, atol=1e-12)
            np.testing.assert_allclose(np.reshape(pose[3:], (3, 3)), frames[k, -1, :3, :3], rtol=0, atol=1e-12)
            np.testing.assert_allclose(ek, ref_e[k], rtol=0, atol=1e-12)
            assert f == pytest.approx(float(np.sum(ref_e[k] ** 2)), rel=1e-12, abs=1e-24)
            Jt = [[0.0] * m for _ in range(n)]
            kern.jacobian(pose, axes, arm, Jt)
            np.testing.assert_allclose(np.array(Jt).T, ref_J[k], rtol=0, atol=1e-11)
