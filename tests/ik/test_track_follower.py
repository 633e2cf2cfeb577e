"""The step object of the tracking loop (rmms_cli.ik.follow.Follower): a pose sequence fed one at a time gives the
rows Tracker gives on the same path (numpy and compiled loops), every answer checked by the independent modular FK."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmms_cli.arm import load_arm
from rmms_cli.errors import RmmsInputError
from rmms_cli.ik import IKOptions
from rmms_cli.ik.follow import Follower
from rmms_cli.ik.tracking import Tracker, TrackOptions, Waypoint, one_substep
from rmms_cli.kinematics.fk import fk
from rmms_cli.modular.assembly import modular_fk
from rmms_cli.spatial import se3
from rmms_cli.spatial.interpolation import substep_count, substeps
from tests.conftest import CONFIGS

SIX = str(CONFIGS / "rmms_6dof.yaml")
SEVEN = str(CONFIGS / "rmms_7dof.yaml")
Q0 = {SIX: np.radians([30, -20, 100, 20, -60, 10]), SEVEN: np.radians([30, 50, -120, 70, 40, 60, 20])}
EPS = IKOptions().tolerance
FIELDS = ("index", "waypoint", "t", "converged", "iterations", "position_error", "orientation_error", "manipulability",
          "lam", "max_joint_step")


def _loops():
    loops = ["numpy"]
    try:
        import numba  # noqa: F401 - only whether it imports
    except ImportError:
        pass
    else:
        loops.append("numba")
    return loops


def _path(arm, q0, kind):
    T0 = fk(arm.dh, q0)
    if kind == "line":
        T1 = T0.copy()
        T1[:3, 3] += [0.05, -0.12, -0.08]
        return [T0, T1]
    if kind == "round_trip":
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


def _same_rows(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b):
        for f in FIELDS:
            u, v = getattr(x, f), getattr(y, f)
            if isinstance(u, float) and isinstance(v, float):
                assert u == pytest.approx(v, rel=0.0, abs=1e-12) or (math.isnan(u) and math.isnan(v)), f
            else:
                assert u == v, f
        np.testing.assert_allclose(x.q, y.q, rtol=0.0, atol=1e-12)


def _check_by_modular_fk(arm, result, T, ik=IKOptions()):
    """The answer's q puts the tool of the module chain (not the DH table) on T within the scaled ε."""
    Tq = modular_fk(arm.chain, result.q)
    scale = arm.dh.length_scale()
    assert np.linalg.norm(Tq[:3, 3] - T[:3, 3]) <= ik.tolerance * scale * math.sqrt(3) + 1e-12
    assert se3.rotation_angle(T[:3, :3].T @ Tq[:3, :3]) <= ik.tolerance * math.sqrt(3) + 1e-12


@pytest.mark.parametrize("loop", _loops())
@pytest.mark.parametrize("config", [SEVEN, SIX])
@pytest.mark.parametrize("kind", ["line", "circle", "round_trip"])
@pytest.mark.parametrize("objective", ["none", "limits", "manipulability"])
def test_poses_one_at_a_time_give_the_rows_of_the_tracker(loop, config, kind, objective):
    arm = load_arm(config)
    poses = _path(arm, Q0[config], kind)
    options = TrackOptions(null_space=objective)
    tracker = Tracker(arm.dh, [Waypoint(T) for T in poses], Q0[config], options, loop=loop)
    expected = list(tracker.rows())
    assert tracker.stop is None
    follower = Follower(arm.dh, Q0[config], options, loop=loop)
    got = []
    for k, T in enumerate(poses):
        result = follower.step(T)
        assert result.status == "ok" and result.converged and result.stop is None
        assert result.rows[-1].waypoint == k and all(r.waypoint in (k - 1, k) for r in result.rows)
        np.testing.assert_array_equal(result.q, result.rows[-1].q)
        np.testing.assert_array_equal(follower.q, result.q)
        _check_by_modular_fk(arm, result, T)
        got.extend(result.rows)
    assert follower.engine == tracker.engine == ("numpy" if loop == "numpy" else "numba")
    _same_rows(got, expected)


def test_manipulability_and_a_timed_path_with_velocity_limits_give_the_same_rows():
    arm = load_arm(SEVEN)
    poses = _path(arm, Q0[SEVEN], "round_trip")
    times = [0.0, 0.5, 0.9]
    velocity = np.full(7, math.radians(30.0))
    options = TrackOptions(null_space="manipulability")
    tracker = Tracker(arm.dh, [Waypoint(T, t) for T, t in zip(poses, times)], Q0[SEVEN], options, velocity=velocity)
    expected = list(tracker.rows())
    assert tracker.stop is None and tracker.time_added > 0.1  # the limit slows this path down
    follower = Follower(arm.dh, Q0[SEVEN], options, velocity=velocity)
    got = []
    for T, t in zip(poses, times):
        result = follower.step(T, t)
        assert result.status == "ok"
        _check_by_modular_fk(arm, result, T)
        got.extend(result.rows)
    _same_rows(got, expected)
    assert follower.time_added == tracker.time_added


WRIST_Q0 = np.radians([0, 40, 50, 20, 8, 0])
WRIST_Q1 = np.radians([0, 40, 50, 20, -8, 0])


def test_a_configuration_jump_is_answered_and_the_follower_goes_on():
    """pinv through the wrist singularity jumps: the answer says so with the tracker's stop; the next pose is then
    approached from where the tool is, and reached."""
    arm = load_arm(SIX)
    options = TrackOptions(ik=IKOptions(method="pinv", max_iter=2, eps=1e-5))
    poses = [fk(arm.dh, WRIST_Q0), fk(arm.dh, WRIST_Q1)]
    tracker = Tracker(arm.dh, [Waypoint(T, label=f"pose {k}") for k, T in enumerate(poses)], WRIST_Q0, options)
    expected = list(tracker.rows())
    assert tracker.stop is not None and tracker.stop.kind == "jump"
    follower = Follower(arm.dh, WRIST_Q0, options)
    first = follower.step(poses[0])
    second = follower.step(poses[1])
    assert first.status == "ok" and second.status == "jump"
    assert second.stop is not None and second.stop.message == tracker.stop.message
    _same_rows(list(first.rows) + list(second.rows), expected)
    np.testing.assert_array_equal(follower.q, expected[-1].q)  # the jump's row is not taken
    # going on: back to the start, away from the singular configuration, from where the tool is
    third = follower.step(poses[0])
    assert third.status == "ok" and third.rows[0].max_joint_step <= options.max_joint_step
    _check_by_modular_fk(arm, third, poses[0], options.ik)


def test_a_pose_out_of_reach_is_not_reached_and_the_next_one_is():
    arm = load_arm(SIX)
    T0 = fk(arm.dh, Q0[SIX])
    far = T0.copy()
    far[:3, 3] = [3.0, 0.0, 0.5]
    follower = Follower(arm.dh, Q0[SIX])
    assert follower.step(T0).status == "ok"
    lost = follower.step(far)
    assert lost.status == "not_reached" and lost.stop is not None and "behind the path" in lost.stop.message
    assert not lost.rows[-1].converged
    # its errors: how far the tool (the module chain's FK) is from the pose asked for
    Tq = modular_fk(arm.chain, lost.q)
    assert lost.position_error == pytest.approx(float(np.linalg.norm(Tq[:3, 3] - far[:3, 3])), rel=1e-9)
    assert lost.position_error > 1.0
    back = T0.copy()
    back[:3, 3] += [0.0, 0.0, 0.02]
    answer = follower.step(back)
    assert answer.status == "ok"
    _check_by_modular_fk(arm, answer, back)


def test_bad_targets_and_times():
    arm = load_arm(SIX)
    follower = Follower(arm.dh, Q0[SIX])
    T0 = fk(arm.dh, Q0[SIX])
    for bad in (np.eye(3), np.full((4, 4), np.nan)):
        with pytest.raises(RmmsInputError):
            follower.step(bad)
    with pytest.raises(RmmsInputError):
        follower.step(T0, math.inf)
    assert follower.step(T0, 1.0).status == "ok"
    late = follower.step(T0, 0.5)  # time going back: answered, nothing moves
    assert late.status == "bad_target" and late.rows == () and "must increase" in late.stop.message
    np.testing.assert_array_equal(late.q, follower.q)
    assert follower.step(T0, 2.0).status == "ok"


@settings(max_examples=300, deadline=None)
@given(
    axis=st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)).filter(lambda a: np.linalg.norm(a) > 1e-3),
    angle_frac=st.floats(0.0, 1.5),
    move=st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)),
    move_frac=st.floats(0.0, 1.5),
    start=st.tuples(st.floats(-math.pi, math.pi), st.floats(-1.5, 1.5), st.floats(-math.pi, math.pi)),
)
def test_the_one_substep_shortcut_agrees_with_substep_count(axis, angle_frac, move, move_frac, start):
    """Where the loop skips the interpolation (a segment surely shorter than one sub-step), substep_count says 1 and
    the one sub-step's target is the pose itself; near the bounds it does not skip."""
    step, angle_step = 0.005, math.radians(1.0)
    T0 = np.eye(4)
    T0[:3, :3] = se3.rpy_to_matrix(*start)
    T0[:3, 3] = [0.3, -0.2, 0.5]
    a = np.array(axis) / np.linalg.norm(axis)
    theta = angle_frac * angle_step
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    T1 = T0.copy()
    T1[:3, :3] = T0[:3, :3] @ (np.eye(3) + math.sin(theta) * K + (1 - math.cos(theta)) * K @ K)
    m = np.array(move)
    T1[:3, 3] += move_frac * step * m / max(np.linalg.norm(m), 1e-300) if np.linalg.norm(m) > 0 else 0.0
    distance = float(np.linalg.norm(T1[:3, 3] - T0[:3, 3]))
    if one_substep(T0, T1, step, angle_step):
        assert substep_count(T0, T1, step, angle_step) == 1
        np.testing.assert_array_equal(next(substeps(T0, T1, 1))[-1], T1)
        assert distance < step and theta < angle_step
    if distance < 0.99 * step and theta < 0.99 * angle_step:
        assert one_substep(T0, T1, step, angle_step)  # the shortcut is taken where it should be


def test_strict_velocity_limits_answer_velocity_and_the_follower_goes_on_within_them():
    arm = load_arm(SIX)
    poses = _path(arm, Q0[SIX], "line")
    velocity = np.full(6, math.radians(30.0))
    follower = Follower(arm.dh, Q0[SIX], velocity=velocity, velocity_policy="strict")
    assert follower.step(poses[0], 0.0).status == "ok"
    fast = follower.step(poses[1], 0.1)  # 15 cm in 0.1 s: faster than 30°/s
    assert fast.status == "velocity" and fast.stop is not None and "over its limit of 30°/s" in fast.stop.message
    rows = [r for r in fast.rows]
    if len(rows) > 1:
        Q = np.array([r.q for r in rows])
        assert np.all(np.abs(np.diff(Q, axis=0)) <= velocity * np.diff([r.t for r in rows])[:, None] * (1 + 1e-8))
    slow = follower.step(poses[1], 100.0)  # the same pose, given time: reached from where the tool is
    assert slow.status == "ok"
    _check_by_modular_fk(arm, slow, poses[1])
