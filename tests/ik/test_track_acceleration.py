"""Joint acceleration limits enforced by the tracking loop (rmms_cli.ik.tracking.Tracker, ``acceleration``), issue 24.

Checked on the output rows only, independently of the code: with v_k = (q_k − q_{k−1}) / (t_k − t_{k−1}) from the
rows' own values and times (v_0 = 0: at rest on the first row), no row's velocity change exceeds the limit times its
duration, |v_k − v_{k−1}| ≤ A (t_k − t_{k−1}); the joint values are those of the path without limits (only the
times change); no sub-step is faster than the path's timing; and a sub-step slowed down is slowed no more than the
limits require from the row before: at its duration one of them is tight (the rule is causal, without look-ahead).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rmms_cli.arm import load_arm
from rmms_cli.errors import RmmsInputError
from rmms_cli.ik.track_limits import acceleration_duration
from rmms_cli.ik.tracking import Tracker, TrackOptions, Waypoint
from rmms_cli.kinematics.fk import fk
from tests.conftest import CONFIGS

SIX = str(CONFIGS / "rmms_6dof.yaml")
Q0 = np.radians([30, -20, 100, 20, -60, 10])
#: The rounding margin the test allows on a limit (relative), and how close to a limit counts as tight.
REL = 1e-8
TIGHT = 1e-6


def _path(arm, duration):
    T0 = fk(arm.dh, Q0)
    T1, T2 = T0.copy(), T0.copy()
    T1[:3, 3] += [0.05, -0.12, -0.08]
    T2[:3, 3] += [-0.03, 0.05, 0.02]  # a corner at waypoint 1: the velocity turns round
    return [Waypoint(T0, 0.0), Waypoint(T1, duration), Waypoint(T2, 1.7 * duration)]


def _run(arm, wps, velocity=None, acceleration=None, policy="scale"):
    tracker = Tracker(arm.dh, wps, Q0, TrackOptions(), velocity=velocity, acceleration=acceleration, velocity_policy=policy)
    return tracker, list(tracker.rows())


def _rates(rows):
    """(dt (K,), v (K + 1, N) with v_0 = 0, dv (K, N)) of the rows, from their q and t alone."""
    Q = np.array([r.q for r in rows])
    dt = np.diff([r.t for r in rows])
    v = np.vstack([np.zeros(Q.shape[1]), np.diff(Q, axis=0) / dt[:, None]])
    return dt, v, np.diff(v, axis=0)


def _check_within(rows, velocity, acceleration):
    dt, v, dv = _rates(rows)
    assert np.all(dt > 0.0)
    if velocity is not None:
        assert np.all(np.abs(v[1:]) <= velocity * (1.0 + REL))
    if acceleration is not None:
        ratio = np.abs(dv) / (acceleration * dt[:, None])
        assert np.all(ratio <= 1.0 + REL), float(np.max(ratio))


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    accel_deg=st.lists(st.floats(5.0, 2000.0), min_size=6, max_size=6),
    with_velocity=st.booleans(),
    duration=st.floats(0.05, 5.0),
)
def test_scaled_rows_change_velocity_within_the_limits_and_are_slowed_no_more_than_needed(accel_deg, with_velocity, duration):
    arm = load_arm(SIX)
    wps = _path(arm, duration)
    acceleration = np.radians(accel_deg)
    velocity = np.radians(np.full(6, 60.0)) if with_velocity else None
    free, free_rows = _run(arm, wps)
    tracker, rows = _run(arm, wps, velocity, acceleration)
    assert tracker.stop is None and free.stop is None
    np.testing.assert_array_equal(np.array([r.q for r in rows]), np.array([r.q for r in free_rows]))  # only the times change
    _check_within(rows, velocity, acceleration)
    dt, v, dv = _rates(rows)
    dt_path = np.diff([r.t for r in free_rows])
    assert np.all(dt >= dt_path * (1.0 - 1e-12))  # never faster than the path
    slowed = dt > dt_path * (1.0 + 1e-9)
    for k in np.flatnonzero(slowed):  # a limit is tight at the duration chosen: no slower than the row before requires
        tight_a = np.max(np.abs(dv[k]) / (acceleration * dt[k]))
        tight_v = np.max(np.abs(v[k + 1]) / velocity) if velocity is not None else 0.0
        assert max(tight_a, tight_v) >= 1.0 - TIGHT, (k, tight_a, tight_v)
    assert tracker.time_added == pytest.approx((rows[-1].t - rows[0].t) - (free_rows[-1].t - free_rows[0].t), rel=1e-9, abs=1e-12)
    assert tracker.time_added > 0.0 or not slowed.any()


def test_a_slow_limit_slows_the_start_from_rest_down():
    """From rest, a joint at limit A covers d in no less than sqrt(d / A) (the first sub-step's velocity change is v_1)."""
    arm = load_arm(SIX)
    wps = _path(arm, 1.0)
    acceleration = np.full(6, math.radians(10.0))
    tracker, rows = _run(arm, wps, acceleration=acceleration)
    _check_within(rows, None, acceleration)
    d = np.abs(rows[1].q - rows[0].q)
    assert rows[1].t - rows[0].t >= float(np.max(np.sqrt(d / acceleration))) * (1.0 - 1e-9)
    loose, loose_rows = _run(arm, wps, acceleration=np.full(6, 1e6))
    _, free_rows = _run(arm, wps)
    assert loose.time_added == 0.0 and [r.t for r in loose_rows] == [r.t for r in free_rows]


def test_strict_limits_stop_at_the_first_sub_step_whose_path_timing_is_too_abrupt():
    arm = load_arm(SIX)
    wps = _path(arm, 1.0)
    _, free_rows = _run(arm, wps)
    acceleration = np.full(6, np.inf)
    acceleration[0] = math.radians(50.0)
    tracker, rows = _run(arm, wps, acceleration=acceleration, policy="strict")
    dt, _, dv = _rates(free_rows)  # independently: the path's own timing
    first = int(np.flatnonzero(np.abs(dv[:, 0]) > acceleration[0] * dt)[0]) + 1
    assert tracker.stop is not None and tracker.stop.kind == "acceleration" and tracker.stop.cause == "acceleration"
    assert tracker.stop.index == first == len(rows) and tracker.stop.joints == (0,)
    assert "joint 1" in tracker.stop.message and "50°/s²" in tracker.stop.message
    assert [r.t for r in rows] == [r.t for r in free_rows[:first]]  # nothing slowed down


def test_without_times_the_acceleration_limits_do_nothing():
    arm = load_arm(SIX)
    wps = [Waypoint(w.pose) for w in _path(arm, 1.0)]
    tracker, rows = _run(arm, wps, acceleration=np.full(6, 1e-3), policy="strict")
    assert tracker.stop is None and all(r.t is None for r in rows) and tracker.time_added == 0.0


@settings(max_examples=200, deadline=None)
@given(
    dq=st.lists(st.floats(-0.2, 0.2), min_size=3, max_size=3),
    v_prev=st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3),
    accel=st.lists(st.floats(0.01, 100.0) | st.just(math.inf), min_size=3, max_size=3),
    dt_min=st.floats(1e-4, 1.0),
)
def test_the_duration_is_the_first_one_from_dt_min_within_every_limit(dq, v_prev, accel, dt_min):
    dq, v_prev, accel = np.array(dq), np.array(v_prev), np.array(accel)

    def within(dt, slack=0.0):
        return bool(np.all(np.abs(dq / dt - v_prev) <= accel * dt * (1.0 + slack) + 1e-15))

    dt = acceleration_duration(dq, v_prev, accel, dt_min)
    assert dt >= dt_min and within(dt, 1e-8)
    if dt > dt_min:  # none shorter: a grid of durations from dt_min up to dt, each breaks a limit
        grid = np.linspace(dt_min, dt, 400)[:-1]
        assert not any(within(x, -1e-6) for x in grid[grid < dt * (1.0 - 1e-6)])


def test_bad_acceleration_limits_are_input_errors():
    arm = load_arm(SIX)
    wps = _path(arm, 1.0)
    for bad in (np.zeros(6), np.full(6, np.nan), np.ones(5), -np.ones(6)):
        with pytest.raises(RmmsInputError, match="acceleration"):
            Tracker(arm.dh, wps, Q0, acceleration=bad)


def test_a_follower_fed_the_waypoints_one_at_a_time_gives_the_trackers_rows_and_times():
    from rmms_cli.ik.follow import Follower

    arm = load_arm(SIX)
    wps = _path(arm, 0.5)
    acceleration = np.full(6, math.radians(40.0))
    velocity = np.full(6, math.radians(45.0))
    tracker, expected = _run(arm, wps, velocity, acceleration)
    assert tracker.time_added > 0.1
    follower = Follower(arm.dh, Q0, TrackOptions(), velocity=velocity, acceleration=acceleration)
    got = []
    for wp in wps:
        result = follower.step(wp.pose, wp.t)
        assert result.status == "ok"
        got.extend(result.rows)
    assert [r.t for r in got] == [r.t for r in expected]
    np.testing.assert_array_equal(np.array([r.q for r in got]), np.array([r.q for r in expected]))
    assert follower.time_added == tracker.time_added
    _check_within(got, velocity, acceleration)
