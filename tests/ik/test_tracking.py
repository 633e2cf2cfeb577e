"""The tracking loop (rmms_cli.ik.tracking): path following checked by the independent modular FK, joint
continuity, configuration jumps at a wrist singularity, the redundancy objectives, bad paths."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rmms_cli.arm import load_arm
from rmms_cli.errors import RmmsInputError
from rmms_cli.ik import IKOptions
from rmms_cli.ik.tracking import Tracker, TrackOptions, Waypoint, null_space_projection, tracking_step
from rmms_cli.kinematics.fk import fk
from rmms_cli.kinematics.jacobian import geometric_jacobian, scaled_jacobian
from rmms_cli.kinematics.objectives import joint_limit_objective
from rmms_cli.modular.assembly import modular_fk
from rmms_cli.spatial import se3
from tests.conftest import CONFIGS

SIX = str(CONFIGS / "rmms_6dof.yaml")
SEVEN = str(CONFIGS / "rmms_7dof.yaml")
Q0 = {SIX: np.radians([30, -20, 100, 20, -60, 10]), SEVEN: np.radians([30, 50, -120, 70, 40, 60, 20])}
EPS = IKOptions().tolerance


def _distance_to_segment(p, a, b):
    ab = b - a
    s = np.clip((p - a) @ ab / max(ab @ ab, 1e-300), 0.0, 1.0)
    return np.linalg.norm(p - (a + s[..., None] * ab), axis=-1)


def _waypoints(arm, q0, kind):
    T0 = fk(arm.dh, q0)
    if kind == "line":
        T1 = T0.copy()
        T1[:3, 3] += [0.05, -0.12, -0.08]
        return [T0, T1]
    centre = T0[:3, 3] - [0.06, 0.0, 0.0]
    out = []
    for a in np.linspace(0.0, 2.0 * math.pi, 25):
        T = T0.copy()
        T[:3, 3] = centre + 0.06 * np.array([math.cos(a), math.sin(a), 0.0])
        out.append(T)
    return out


@pytest.mark.parametrize("config", [SEVEN, SIX])
@pytest.mark.parametrize("kind", ["line", "circle"])
def test_every_substep_is_on_the_path_by_modular_fk(config, kind):
    arm = load_arm(config)
    wps = _waypoints(arm, Q0[config], kind)
    options = TrackOptions(null_space="none")
    tracker = Tracker(arm.dh, [Waypoint(T) for T in wps], Q0[config], options)
    rows = list(tracker.rows())
    assert tracker.stop is None and len(rows) > len(wps)
    Q = np.array([r.q for r in rows])
    T = modular_fk(arm.chain, Q)  # the independent FK of the module chain, not the DH table the solver used
    scale = arm.dh.length_scale()
    R0 = wps[0][:3, :3]
    for r, Tq in zip(rows, T):
        assert r.converged
        a, b = wps[max(r.waypoint, 0)][:3, 3], wps[min(r.waypoint + 1, len(wps) - 1)][:3, 3]
        if r.index > 0 and r.waypoint == len(wps) - 1:
            a = b
        # position: on the straight segment between the waypoints, within eps of the scaled arm
        assert _distance_to_segment(Tq[:3, 3], a, b) <= EPS * scale * math.sqrt(3) + 1e-12
        # orientation: the path keeps the start orientation
        assert se3.rotation_angle(R0.T @ Tq[:3, :3]) <= EPS * math.sqrt(3) + 1e-12
    # consecutive targets are at most --step apart, so consecutive tool points are too (to within eps)
    steps = np.linalg.norm(np.diff(T[:, :3, 3], axis=0), axis=1)
    assert steps.max() <= options.step + 2 * EPS * scale * math.sqrt(3)


@pytest.mark.parametrize("config", [SEVEN, SIX])
def test_joint_continuity_away_from_singularities(config):
    arm = load_arm(config)
    options = TrackOptions(null_space="none", max_joint_step=math.radians(3.0))
    tracker = Tracker(arm.dh, [Waypoint(T) for T in _waypoints(arm, Q0[config], "circle")], Q0[config], options)
    rows = list(tracker.rows())
    assert tracker.stop is None
    Q = np.array([Q0[config]] + [r.q for r in rows])
    dq = np.abs(np.diff(Q, axis=0)).max(axis=1)
    assert dq[1:].max() <= math.radians(3.0)
    np.testing.assert_allclose([r.max_joint_step for r in rows], dq)


# A straight line along which the spherical wrist of rmms_6dof passes close to q5 = 0 (the wrist singularity):
# the exact inverse kinematics turns joints 4 and 6 by more than 10° per 5 mm sub-step there.
WRIST_Q0 = np.radians([0, 30, 60, 20, 8, 0])
WRIST_Q1 = np.radians([0, 40, 50, 20, -8, 0])


def _wrist_run(method, **ik):
    arm = load_arm(SIX)
    wps = [Waypoint(fk(arm.dh, WRIST_Q0)), Waypoint(fk(arm.dh, WRIST_Q1))]
    tracker = Tracker(arm.dh, wps, WRIST_Q0, TrackOptions(ik=IKOptions(method=method, **ik)))
    return tracker, list(tracker.rows())


def test_wrist_singularity_pinv_jumps_and_stops_with_the_reason():
    tracker, rows = _wrist_run("pinv", max_iter=2, eps=1e-5)
    assert tracker.stop is not None and tracker.stop.kind == "jump" and tracker.stop.cause == "singularity"
    assert set(tracker.stop.joints) == {3, 5}  # the two wrist rolls
    assert tracker.stop.index == len(rows)  # the jump's row is not written, every row before it is
    assert "joint 4" in tracker.stop.message and "joint 6" in tracker.stop.message and "ω =" in tracker.stop.message
    assert max(r.max_joint_step for r in rows[1:]) <= math.radians(10.0)


def test_wrist_singularity_sr_with_damping_keeps_the_joint_step_bounded():
    tracker, rows = _wrist_run("sr", max_iter=2, eps=1e-5, damping=1e-3)
    assert tracker.stop is None  # the end of the line is reached, within eps
    assert rows[-1].converged and rows[-1].waypoint == 1
    assert max(r.max_joint_step for r in rows[1:]) < math.radians(10.0)
    assert not all(r.converged for r in rows)  # near the singularity it lags behind the path instead of jumping
    assert all(r.lam == 1e-3 for r in rows[1:])


def test_sr_with_the_papers_automatic_lambda_follows_pinv_on_a_smooth_approach():
    """Equation (10) switches λ on only when ω falls by more than 1/μ in one step; it does not on this path."""
    t_pinv, pinv = _wrist_run("pinv")
    t_sr, sr = _wrist_run("sr")
    assert all(r.lam == 0.0 for r in sr)
    assert t_pinv.stop.kind == t_sr.stop.kind == "jump" and t_pinv.stop.index == t_sr.stop.index


def _redundant_run(objective):
    arm = load_arm(SEVEN)
    q0 = Q0[SEVEN]
    T0 = fk(arm.dh, q0)
    T1, T2 = T0.copy(), T0.copy()
    T1[:3, 3] += [0, -0.2, -0.1]
    T2[:3, 3] += [0.1, 0.2, 0]
    tracker = Tracker(arm.dh, [Waypoint(T0), Waypoint(T1), Waypoint(T2)], q0, TrackOptions(null_space=objective))
    rows = list(tracker.rows())
    assert tracker.stop is None and all(r.converged for r in rows)
    return arm, np.array([r.q for r in rows]), np.array([r.manipulability for r in rows]), modular_fk(arm.chain, np.array([r.q for r in rows]))


def test_redundancy_limits_objective_keeps_the_joints_farther_from_their_limits():
    arm, q_none, _, T_none = _redundant_run("none")
    _, q_lim, _, T_lim = _redundant_run("limits")
    lo, hi = arm.dh.limits.T
    def margin(Q: np.ndarray) -> float:
        return float((1.0 - np.abs(Q - (lo + hi) / 2) / ((hi - lo) / 2)).min())

    assert margin(q_lim) > margin(q_none)
    assert joint_limit_objective(q_lim, arm.dh.limits).mean() > joint_limit_objective(q_none, arm.dh.limits).mean()
    # the tool followed the same path either way
    np.testing.assert_allclose(T_lim[:, :3, 3], T_none[:, :3, 3], atol=3 * EPS * arm.dh.length_scale())


def test_redundancy_manipulability_objective_keeps_the_smallest_omega_higher():
    _, _, w_none, _ = _redundant_run("none")
    _, _, w_man, _ = _redundant_run("manipulability")
    assert w_man.min() > w_none.min()


def test_default_objective_is_limits_for_a_redundant_arm_and_none_otherwise():
    assert Tracker(load_arm(SEVEN).dh, [], Q0[SEVEN]).objective == "limits"
    assert Tracker(load_arm(SIX).dh, [], Q0[SIX]).objective == "none"
    assert Tracker(load_arm(SEVEN).dh, [], Q0[SEVEN], TrackOptions(ik=IKOptions(task="position"))).objective == "limits"


def test_null_space_projection_moves_no_task_direction():
    arm = load_arm(SEVEN)
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.uniform(-2, 2, 7)
        J = scaled_jacobian(geometric_jacobian(arm.dh, q), arm.dh.prismatic, arm.dh.length_scale())
        U, S, Vt = np.linalg.svd(J, full_matrices=False)
        g = rng.normal(size=7)
        n = null_space_projection(S, Vt, g)
        assert np.linalg.norm(J @ n) < 1e-12 * np.linalg.norm(g)
        np.testing.assert_allclose(null_space_projection(S, Vt, n), n, atol=1e-12)  # a projection
        assert n @ (g - n) == pytest.approx(0.0, abs=1e-12)  # orthogonal
        e = rng.normal(size=6)
        np.testing.assert_allclose(J @ tracking_step(U, S, Vt, e, 0.0, g), e, atol=1e-10)  # the task part is untouched


def _line(arm, q0, dz):
    T0 = fk(arm.dh, q0)
    T1 = T0.copy()
    T1[2, 3] += dz
    return T0, T1


def test_waypoint_out_of_reach_stops_there_with_every_earlier_row():
    arm = load_arm(SIX)
    T0, T1 = _line(arm, Q0[SIX], 0.05)
    far = T1.copy()
    far[:3, 3] = [3.0, 0.0, 0.5]
    tracker = Tracker(arm.dh, [Waypoint(T0, label="a"), Waypoint(T1, label="b"), Waypoint(far, label="c")], Q0[SIX])
    rows = list(tracker.rows())
    assert tracker.stop is not None and tracker.stop.kind == "not_converged"
    assert "toward waypoint 2 (c)" in tracker.stop.message and "behind the path" in tracker.stop.message
    assert tracker.stop.index >= len(rows) - 1 and tracker.stop.waypoint == 1
    assert [r.index for r in rows] == list(range(len(rows)))
    assert any(r.waypoint == 1 and r.converged for r in rows)  # b was reached
    # the run stopped where the line to c leaves the workspace: the arm is stretched there
    p = modular_fk(arm.chain, rows[-1].q)[:3, 3]
    assert np.linalg.norm(p - far[:3, 3]) > 1.0


def test_non_increasing_time_stops_at_that_waypoint():
    arm = load_arm(SIX)
    T0, T1 = _line(arm, Q0[SIX], 0.02)
    _, T2 = _line(arm, Q0[SIX], 0.04)
    tracker = Tracker(arm.dh, [Waypoint(T0, 0.0), Waypoint(T1, 1.0), Waypoint(T2, 1.0, "line 4")], Q0[SIX])
    rows = list(tracker.rows())
    assert tracker.stop.kind == "bad_path" and "t must increase" in tracker.stop.message
    assert rows[-1].waypoint == 1 and rows[-1].converged and rows[-1].t == 1.0
    np.testing.assert_allclose([r.t for r in rows], np.linspace(0.0, 1.0, len(rows)))


def test_a_bad_row_raised_by_the_reader_stops_the_loop_there():
    arm = load_arm(SIX)
    T0, T1 = _line(arm, Q0[SIX], 0.02)

    def waypoints():
        yield Waypoint(T0)
        yield Waypoint(T1)
        raise RmmsInputError("'abc' is not a number", source="p.csv", key_path="line 4")

    tracker = Tracker(arm.dh, waypoints(), Q0[SIX])
    rows = list(tracker.rows())
    assert tracker.stop.kind == "bad_path" and "line 4" in tracker.stop.message
    assert rows[-1].waypoint == 1


def test_velocity_limits_are_checked_between_rows_with_the_check_policy():
    arm = load_arm(SIX)
    T0, T1 = _line(arm, Q0[SIX], 0.05)
    velocity = np.full(6, np.inf)
    velocity[1] = math.radians(1.0)  # 1°/s on joint 2
    tracker = Tracker(arm.dh, [Waypoint(T0, 0.0), Waypoint(T1, 1.0)], Q0[SIX], velocity=velocity, velocity_policy="check")
    rows = list(tracker.rows())
    Q = np.array([r.q for r in rows])
    dt = np.diff([r.t for r in rows])
    speed = np.abs(np.diff(Q[:, 1])) / dt
    expected = [k + 1 for k in np.flatnonzero(speed > velocity[1] * (1 + 1e-12))]
    assert expected and [v.index for v in tracker.violations] == expected
    assert all(v.joint == 1 and v.limit == velocity[1] for v in tracker.violations)


def test_bad_options_are_input_errors():
    arm = load_arm(SIX)
    for bad in (TrackOptions(step=0.0), TrackOptions(angle_step=-1.0), TrackOptions(max_joint_step=math.inf), TrackOptions(null_space="x")):
        with pytest.raises(RmmsInputError):
            Tracker(arm.dh, [], None, bad)


def test_a_joint_limit_in_the_way_is_named():
    """On this circle joint 1 of rmms_6dof runs into its limit (180°): the run stops there and says so."""
    arm = load_arm(SIX)
    q0 = np.radians([20, 40, 70, 30, 50, -20])
    tracker = Tracker(arm.dh, [Waypoint(T) for T in _waypoints(arm, q0, "circle")], q0, TrackOptions(null_space="none"))
    rows = list(tracker.rows())
    assert tracker.stop is not None and tracker.stop.cause == "limit" and 0 in tracker.stop.joints
    assert "a joint limit is in the way (joint 1 (joint 1) at its upper limit 180°)" in tracker.stop.message
    assert "ω =" in tracker.stop.message
    assert all(r.max_joint_step <= math.radians(10) for r in rows[1:])
    assert all(r.q[0] <= arm.dh.limits[0, 1] for r in rows)
