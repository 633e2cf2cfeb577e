"""The tracking loop in the kernel's subset (rmms_cli.ik.kernel_track) against its numpy form (rmms_cli.ik.tracking).

Three forms of one loop: the numpy reference (:meth:`Tracker.substep`, :meth:`Tracker.numpy_block`), the kernel's
loop in plain Python (:data:`rmms_cli.ik.builds.TRACK_REFERENCE`, no numba) and the same code compiled
(:mod:`rmms_cli.ik.compiled_track`). They must agree within 1e-12 sub-step by sub-step (from the same state) and on
whole paths (line, circle, round trip; every null-space objective), and across random paths on the shipped arms.
The numpy form is itself checked against the independent modular FK in tests/ik/test_tracking.py.

Where a sub-step is not reached in max_iter Newton steps, the steps need not contract: near a singular
configuration a difference of 1e-16 between the two SVDs (LAPACK's, the kernel's one-sided Jacobi) grows about
threefold per step, so no two implementations agree within 1e-12 on such a sub-step (nor on the rows after it, nor
on whether it is a jump). The random sweep compares the rows up to the first sub-step not converged in either loop.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rmms_cli.arm import load_arm
from rmms_cli.ik import IKOptions, builds
from rmms_cli.ik.kernel_track import N_ROW, STOP_NONE
from rmms_cli.ik.tracking import Tracker, TrackOptions, Waypoint
from rmms_cli.kinematics.fk import fk
from rmms_cli.spatial.interpolation import substep_count, substeps
from tests.conftest import CONFIGS

SEVEN = str(CONFIGS / "rmms_7dof.yaml")
SIX = str(CONFIGS / "rmms_6dof.yaml")
Q0 = {SIX: np.radians([30, -20, 100, 20, -60, 10]), SEVEN: np.radians([30, 50, -120, 70, 40, 60, 20])}
OBJECTIVES = ("none", "limits", "manipulability")
TOL = 1e-12
#: The shipped arms of the sweep and a task each (a redundant one where the arm has spare joints for it).
SWEEP_ARMS = {
    "rmms_7dof.yaml": "full",
    "rmms_6dof.yaml": "full",
    "experiment_7dof.yaml": "full",
    "hebi_x5_4dof.yaml": "position",
    "cylindrical_rppr.yaml": "position",
    "planar_3dof.yaml": "planar",
    "fig3_3dof.yaml": "planar",
    "hebi/x_series_6dof.hrdf": "full",
    "hebi/t_series_7dof.hrdf": "full",
    "hebi/r_series_4dof.hrdf": "position",
    "hebi/scara_4dof.hrdf": "position",
}


def _compiled_track():
    pytest.importorskip("numba")
    from rmms_cli.ik import compiled_track

    return compiled_track


def _path(arm, q0, kind):
    T0 = fk(arm.dh, q0)
    if kind == "line":
        T1 = T0.copy()
        T1[:3, 3] += [0.05, -0.12, -0.08]
        return [T0, T1]
    if kind == "round_trip":  # out along a line, turning the tool, and back to the start
        T1 = T0.copy()
        T1[:3, 3] += [-0.04, 0.08, 0.06]
        c, s = math.cos(0.4), math.sin(0.4)
        T1[:3, :3] = T0[:3, :3] @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        return [T0, T1, T0.copy()]
    centre = T0[:3, 3] - [0.06, 0.0, 0.0]
    out = []
    for a in np.linspace(0.0, 2.0 * math.pi, 25):
        T = T0.copy()
        T[:3, 3] = centre + 0.06 * np.array([math.cos(a), math.sin(a), 0.0])
        out.append(T)
    return out


def _rows(dh, poses, q0, options, loop):
    tracker = Tracker(dh, [Waypoint(T) for T in poses], q0, options, loop=loop)
    rows = list(tracker.rows())
    return tracker, rows


def _assert_same_rows(a, b, tol=TOL):
    """Two runs' rows agree: the same count, indices, flags and iterations, every number within tol."""
    assert len(a) == len(b)
    for x, y in zip(a, b):
        assert (x.index, x.waypoint, x.converged, x.iterations) == (y.index, y.waypoint, y.converged, y.iterations)
        assert np.max(np.abs(x.q - y.q), initial=0.0) <= tol, (x.index, x.q - y.q)
        for name in ("position_error", "orientation_error", "manipulability", "lam", "max_joint_step"):
            assert abs(getattr(x, name) - getattr(y, name)) <= tol, (x.index, name, getattr(x, name), getattr(y, name))


def _converged_prefix(a, b):
    """Rows before the first one that is not converged in either run (see the module docstring)."""
    k = 0
    while k < min(len(a), len(b)) and a[k].converged and b[k].converged:
        k += 1
    return k


def _assert_same_stop(ta, tb):
    if ta.stop is None or tb.stop is None:
        assert ta.stop is tb.stop is None
        return
    assert (ta.stop.kind, ta.stop.index, ta.stop.waypoint, ta.stop.cause, ta.stop.joints) == (
        tb.stop.kind, tb.stop.index, tb.stop.waypoint, tb.stop.cause, tb.stop.joints)


def _targets(poses, options):
    """The sub-step targets (4, 4) after the first waypoint, as the loop cuts the path."""
    out = []
    for P, Q in zip(poses[:-1], poses[1:]):
        for block in substeps(P, Q, substep_count(P, Q, options.step, options.angle_step)):
            out.extend(block)
    return out


# --------------------------------------------------------------------------- sub-step by sub-step


def _reference_block(tracker, target, q_prev, omega_prev):
    """One sub-step by the kernel's loop in plain Python (TRACK_REFERENCE): (q, ROW_FIELDS)."""
    dh, options = tracker.dh, tracker.options
    arm = list(builds.packed_for(dh, options.ik.task).lists)
    arm[3] = False  # the loop's rotation rows are those of the rotation vector, whatever the task
    n = dh.n_joints
    rows = [[0.0] * (n + N_ROW)]
    count, stop = builds.TRACK_REFERENCE.track_block(
        [np.asarray(target, dtype=float).ravel().tolist()], [0.0], list(map(float, q_prev)), float(omega_prev),
        tuple(arm), builds.pack_track_options(options, tracker.objective), [math.inf] * n, rows)
    assert (count, stop) == (1, STOP_NONE)
    return np.array(rows[0][:n]), rows[0][n:]


@pytest.mark.parametrize("objective", OBJECTIVES)
@pytest.mark.parametrize("method", ["sr", "pinv"])
def test_reference_kernel_loop_matches_numpy_substep_by_substep(objective, method):
    """TRACK_REFERENCE (the kernel's loop as written, plain Python) = Tracker.substep, each from the same state."""
    arm = load_arm(SEVEN)
    q0 = Q0[SEVEN]
    options = TrackOptions(ik=IKOptions(method=method), null_space=objective, follow_through=True)
    tracker = Tracker(arm.dh, [], q0, options)
    q_prev, omega_prev = q0.copy(), math.nan
    targets = _targets(_path(arm, q0, "round_trip"), options)[::3]  # every third: larger steps, several iterations
    iterations = []
    for target in targets:
        step = tracker.substep(target, q_prev, omega_prev)
        q, (conv, its, pos, rot, omega, lam, history, big) = _reference_block(tracker, target, q_prev, omega_prev)
        assert (conv != 0.0, int(its)) == (step.converged, step.iterations)
        assert np.max(np.abs(q - step.q)) <= TOL
        for mine, theirs in ((pos, step.position_error), (rot, step.orientation_error), (omega, step.omega),
                             (lam, step.lam), (big, float(np.max(np.abs(step.q - q_prev))))):
            assert abs(mine - theirs) <= TOL
        assert history == step.omega_prev or abs(history - step.omega_prev) <= TOL
        iterations.append(step.iterations)
        q_prev, omega_prev = step.q, step.omega_prev
    assert max(iterations) >= 2  # the sub-steps took more than one Newton step: λ and the ω history were exercised


@pytest.mark.parametrize("objective", OBJECTIVES)
def test_compiled_loop_matches_numpy_substep_by_substep(objective):
    """The compiled block of one sub-step = Tracker.substep, each from the numpy loop's state."""
    compiled_track = _compiled_track()
    arm = load_arm(SEVEN)
    q0 = Q0[SEVEN]
    options = TrackOptions(null_space=objective, follow_through=True)
    tracker = Tracker(arm.dh, [], q0, options)
    runner = compiled_track.Runner(arm.dh, options, tracker.objective, tracker.bound, strict=True)
    n = arm.dh.n_joints
    q_prev, omega_prev = q0.copy(), math.nan
    for target in _targets(_path(arm, q0, "round_trip"), options):
        step = tracker.substep(target, q_prev, omega_prev)
        out, count, stop = runner.block(target[None], np.zeros(1, dtype=bool), q_prev, omega_prev)
        assert (count, stop) == (1, STOP_NONE)
        conv, its, pos, rot, omega, lam, history, _ = out[0, n:].tolist()
        assert (conv != 0.0, int(its)) == (step.converged, step.iterations)
        assert np.max(np.abs(out[0, :n] - step.q)) <= TOL
        for mine, theirs in ((pos, step.position_error), (rot, step.orientation_error), (omega, step.omega),
                             (lam, step.lam), (history, step.omega_prev)):
            assert abs(mine - theirs) <= TOL
        q_prev, omega_prev = step.q, step.omega_prev


# --------------------------------------------------------------------------- whole paths


@pytest.mark.parametrize("config", [SEVEN, SIX])
@pytest.mark.parametrize("kind", ["line", "circle", "round_trip"])
@pytest.mark.parametrize("objective", OBJECTIVES)
def test_compiled_and_numpy_loops_give_the_same_rows(config, kind, objective):
    _compiled_track()
    arm = load_arm(config)
    poses = _path(arm, Q0[config], kind)
    options = TrackOptions(null_space=objective)
    ta, a = _rows(arm.dh, poses, Q0[config], options, "numpy")
    tb, b = _rows(arm.dh, poses, Q0[config], options, "numba")
    assert (ta.engine, tb.engine) == ("numpy", "numba")
    assert ta.stop is None and len(a) > len(poses)  # the whole path was followed
    _assert_same_rows(a, b)
    _assert_same_stop(ta, tb)
    assert (ta.count, ta.converged) == (tb.count, tb.converged)
    assert abs(ta.smallest_omega - tb.smallest_omega) <= TOL and abs(ta.largest_step - tb.largest_step) <= TOL


def test_the_compiled_loop_crosses_its_pieces():
    """A segment longer than a piece of the compiled loop (COMPILED_PIECE sub-steps) carries q and ω across calls."""
    from rmms_cli.ik.tracking import COMPILED_PIECE

    _compiled_track()
    arm = load_arm(SEVEN)
    q0 = Q0[SEVEN]
    T0 = fk(arm.dh, q0)
    T1 = T0.copy()
    T1[:3, 3] += [0.0, 0.0, -0.1]
    options = TrackOptions(step=0.1 / (COMPILED_PIECE + 40))
    ta, a = _rows(arm.dh, [T0, T1], q0, options, "numpy")
    tb, b = _rows(arm.dh, [T0, T1], q0, options, "numba")
    assert len(a) > COMPILED_PIECE + 1 and tb.engine == "numba"
    _assert_same_rows(a, b)


# The wrist singularity of rmms_6dof (as in tests/ik/test_tracking.py): the exact inverse kinematics turns joints 4
# and 6 by more than 10° per 5 mm sub-step near q5 = 0.
WRIST_Q0 = np.radians([0, 30, 60, 20, 8, 0])
WRIST_Q1 = np.radians([0, 40, 50, 20, -8, 0])
WRIST_RUNS = {
    "pinv": dict(method="pinv"),  # a configuration jump
    "pinv_two_steps": dict(method="pinv", max_iter=2, eps=1e-5),  # a jump, after sub-steps not converged
    "sr_damped": dict(method="sr", max_iter=2, eps=1e-5, damping=1e-3),  # lags behind near the singularity, no jump
}


def _wrist(run):
    arm = load_arm(SIX)
    poses = [fk(arm.dh, WRIST_Q0), fk(arm.dh, WRIST_Q1)]
    return arm, poses, TrackOptions(ik=IKOptions(**WRIST_RUNS[run]))


@pytest.mark.parametrize("run", sorted(WRIST_RUNS))
def test_the_same_rows_and_stop_through_a_wrist_singularity(run):
    """Both loops give the same rows and the same stop (kind, index, joints, message) at a configuration jump."""
    _compiled_track()
    arm, poses, options = _wrist(run)
    ta, a = _rows(arm.dh, poses, WRIST_Q0, options, "numpy")
    tb, b = _rows(arm.dh, poses, WRIST_Q0, options, "numba")
    assert tb.engine == "numba"
    _assert_same_rows(a, b)
    _assert_same_stop(ta, tb)
    if run == "sr_damped":
        assert ta.stop is None and not all(r.converged for r in a)  # rows not converged, and still the same
    else:
        assert ta.stop.kind == "jump" and ta.stop.message == tb.stop.message


def test_reference_kernel_block_stops_at_the_jump_as_numpy_does():
    """TRACK_REFERENCE.track_block (the kernel's stop rules, plain Python) = Tracker.numpy_block on a whole segment."""
    arm, poses, options = _wrist("pinv")
    tracker = Tracker(arm.dh, [], WRIST_Q0, options)
    targets = np.array(_targets(poses, options))
    n = arm.dh.n_joints
    # start on the path, as the loop does after its first waypoint
    q_start = tracker._first(poses[0]).q
    out, count, stop = tracker.numpy_block(targets, np.zeros(len(targets), dtype=bool), q_start, math.nan)
    arm_lists = list(builds.packed_for(arm.dh, options.ik.task).lists)
    arm_lists[3] = False
    rows = [[0.0] * (n + N_ROW) for _ in targets]
    got = builds.TRACK_REFERENCE.track_block([T.ravel().tolist() for T in targets], [0.0] * len(targets),
                                             q_start.tolist(), math.nan, tuple(arm_lists),
                                             builds.pack_track_options(options, tracker.objective),
                                             tracker.bound.tolist(), rows)
    assert stop != STOP_NONE and got == (count, stop)
    assert np.max(np.abs(np.array(rows[: count + 1]) - out[: count + 1])) <= TOL  # the jump's row too


def test_the_same_rows_up_to_a_stop_past_reach():
    """A path that leaves the workspace: both loops hand out the same rows and stop at the same sub-step.

    The stop's sub-step is 50 Newton steps that do not converge nor contract: the two loops' attempts there differ
    (by rounding amplified), so whether it is called a jump or a point not reached is not compared.
    """
    _compiled_track()
    arm = load_arm(SEVEN)
    q0 = Q0[SEVEN]
    T0 = fk(arm.dh, q0)
    T1 = T0.copy()
    T1[:3, 3] *= 4.0
    ta, a = _rows(arm.dh, [T0, T1], q0, TrackOptions(), "numpy")
    tb, b = _rows(arm.dh, [T0, T1], q0, TrackOptions(), "numba")
    assert ta.stop is not None and tb.stop is not None and len(a) > 10
    _assert_same_rows(a, b)
    assert ta.stop.index == tb.stop.index


# --------------------------------------------------------------------------- random paths on the shipped arms


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    name=st.sampled_from(sorted(SWEEP_ARMS)),
    objective=st.sampled_from(OBJECTIVES),
    method=st.sampled_from(["sr", "pinv"]),
    seed=st.integers(0, 2**31 - 1),
    waypoints=st.integers(2, 4),
    spread=st.floats(0.05, 0.6),
)
def test_random_paths_on_the_shipped_arms(name, objective, method, seed, waypoints, spread):
    """Random start within the limits, waypoints at the FK of nearby random joint vectors: the same rows and stop."""
    _compiled_track()
    arm = load_arm(str(CONFIGS / name))
    dh = arm.dh
    rng = np.random.default_rng(seed)
    lo = np.where(np.isfinite(dh.limits[:, 0]), dh.limits[:, 0], -math.pi)
    hi = np.where(np.isfinite(dh.limits[:, 1]), dh.limits[:, 1], math.pi)
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    q0 = mid + 0.8 * half * rng.uniform(-1.0, 1.0, dh.n_joints)
    qs = [np.clip(q0 + spread * half * rng.uniform(-1.0, 1.0, dh.n_joints), lo, hi) for _ in range(waypoints - 1)]
    poses = [fk(dh, q) for q in [q0, *qs]]
    options = TrackOptions(ik=IKOptions(method=method, task=SWEEP_ARMS[name]), null_space=objective,
                           step=0.01, angle_step=math.radians(3.0))
    ta, a = _rows(dh, poses, q0, options, "numpy")
    tb, b = _rows(dh, poses, q0, options, "numba")
    k = _converged_prefix(a, b)
    _assert_same_rows(a[:k], b[:k])
    if k == len(a) == len(b):  # no sub-step left unconverged: the same path, stopped at the same sub-step or not at all
        assert (ta.stop is None) == (tb.stop is None)
        if ta.stop is not None:
            assert ta.stop.index == tb.stop.index


# --------------------------------------------------------------------------- which loop runs


def test_loop_auto_follows_rmms_ik_backend(monkeypatch):
    """loop="auto" runs the compiled loop, unless RMMS_IK_BACKEND=numpy asks for numpy (as for ik.solve)."""
    _compiled_track()
    arm = load_arm(SEVEN)
    poses = _path(arm, Q0[SEVEN], "line")
    monkeypatch.delenv("RMMS_IK_BACKEND", raising=False)
    monkeypatch.delenv("RMMS_NO_NUMBA", raising=False)
    auto, _ = _rows(arm.dh, poses, Q0[SEVEN], TrackOptions(), "auto")
    monkeypatch.setenv("RMMS_IK_BACKEND", "numpy")
    off, _ = _rows(arm.dh, poses, Q0[SEVEN], TrackOptions(), "auto")
    default, _ = _rows(arm.dh, poses, Q0[SEVEN], TrackOptions(), "numpy")
    assert (auto.engine, off.engine, default.engine) == ("numba", "numpy", "numpy")


def test_manipulability_of_a_task_with_one_rotation_row_stays_on_numpy():
    """Its gradient is a finite difference the kernel does not have: the numpy loop runs it, whatever loop asks."""
    _compiled_track()
    arm = load_arm(str(CONFIGS / "planar_3dof.yaml"))
    q0 = np.radians([20.0, 40.0, -30.0])
    T0 = fk(arm.dh, q0)
    T1 = T0.copy()
    T1[:2, 3] += [0.02, -0.03]
    tracker, rows = _rows(arm.dh, [T0, T1], q0, TrackOptions(ik=IKOptions(task="planar"), null_space="manipulability"),
                          "numba")
    assert tracker.engine == "numpy" and len(rows) > 2
    limits, _ = _rows(arm.dh, [T0, T1], q0, TrackOptions(ik=IKOptions(task="planar"), null_space="limits"), "numba")
    assert limits.engine == "numba"
