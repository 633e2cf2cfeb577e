"""Joint velocity limits enforced by the tracking loop (rmms_cli.ik.tracking.Tracker, ``velocity_policy``).

Checked on the output rows only, independently of the code: no row's joint step exceeds limit × Δt (Δt from the
rows' own times), and the run lasts no longer than the minimal time within the limits plus 1 %. The minimal time
is computed here from the path's own timing (the rows of the same path without limits: the loop's geometry does
not depend on the times) and the limits: each sub-step lasts at least its share of the path's time and at least
max_j |Δq_j| / v_j.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rmms_cli.arm import load_arm
from rmms_cli.errors import RmmsInputError
from rmms_cli.ik.tracking import Tracker, TrackOptions, Waypoint
from rmms_cli.kinematics.fk import fk
from tests.conftest import CONFIGS

SIX = str(CONFIGS / "rmms_6dof.yaml")
SEVEN = str(CONFIGS / "rmms_7dof.yaml")
Q0 = {SIX: np.radians([30, -20, 100, 20, -60, 10]), SEVEN: np.radians([30, 50, -120, 70, 40, 60, 20])}
#: The rounding margin the test allows on a joint step against limit × Δt (relative).
REL = 1e-8


def _path(arm, q0, duration):
    T0 = fk(arm.dh, q0)
    T1, T2 = T0.copy(), T0.copy()
    T1[:3, 3] += [0.05, -0.12, -0.08]
    T2[:3, 3] += [-0.03, 0.05, 0.02]
    return [Waypoint(T0, 0.0), Waypoint(T1, duration), Waypoint(T2, 1.7 * duration)]


def _run(arm, wps, q0, velocity, policy="scale"):
    tracker = Tracker(arm.dh, wps, q0, TrackOptions(), velocity=velocity, velocity_policy=policy)
    return tracker, list(tracker.rows())


def _check_within_limits(rows, velocity):
    Q = np.array([r.q for r in rows])
    t = np.array([r.t for r in rows])
    dt = np.diff(t)
    assert np.all(dt > 0.0)
    dq = np.abs(np.diff(Q, axis=0))
    assert np.all(dq <= velocity * dt[:, None] * (1.0 + REL)), np.max(dq / (velocity * dt[:, None]))


def _minimal_time(free_rows, velocity):
    """The shortest duration of the rows' joint motion within the limits, no sub-step faster than the path's timing."""
    Q = np.array([r.q for r in free_rows])
    dt_path = np.diff([r.t for r in free_rows])
    need = np.max(np.abs(np.diff(Q, axis=0)) / velocity, axis=1)
    return float(np.sum(np.maximum(dt_path, need)))


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    limits_deg=st.lists(st.floats(2.0, 200.0), min_size=6, max_size=6),
    duration=st.floats(0.05, 5.0),
)
def test_scaled_rows_stay_within_the_limits_and_take_at_most_1_percent_more_than_the_minimal_time(limits_deg, duration):
    arm = load_arm(SIX)
    wps = _path(arm, Q0[SIX], duration)
    velocity = np.radians(limits_deg)
    free, free_rows = _run(arm, wps, Q0[SIX], None)
    tracker, rows = _run(arm, wps, Q0[SIX], velocity)
    assert tracker.stop is None and free.stop is None
    # the same sub-steps (the geometry does not depend on the timing), now timed within the limits
    np.testing.assert_array_equal(np.array([r.q for r in rows]), np.array([r.q for r in free_rows]))
    _check_within_limits(rows, velocity)
    total = rows[-1].t - rows[0].t
    path_total = free_rows[-1].t - free_rows[0].t
    assert path_total == pytest.approx(1.7 * duration, rel=1e-12)
    minimal = _minimal_time(free_rows, velocity)
    assert minimal * (1.0 - 1e-12) <= total <= 1.01 * minimal
    assert tracker.time_added == pytest.approx(total - path_total, rel=1e-9, abs=1e-12)
    # the waypoints' rows keep their order and the first row its time
    assert rows[0].t == 0.0 and [r.waypoint for r in rows] == [r.waypoint for r in free_rows]


def test_a_slow_limit_slows_the_run_down_and_a_loose_one_does_not():
    arm = load_arm(SIX)
    wps = _path(arm, Q0[SIX], 1.0)
    free, free_rows = _run(arm, wps, Q0[SIX], None)
    slow = np.full(6, np.inf)
    slow[1] = math.radians(5.0)  # 5°/s on joint 2
    tracker, rows = _run(arm, wps, Q0[SIX], slow)
    moved = float(np.sum(np.abs(np.diff([r.q[1] for r in free_rows]))))
    assert rows[-1].t >= moved / slow[1] * (1.0 - 1e-9)  # at least the joint's travel at its limit
    assert tracker.time_added > 1.0
    _check_within_limits(rows, slow)
    loose, loose_rows = _run(arm, wps, Q0[SIX], np.full(6, 1e3))
    assert loose.time_added == 0.0 and [r.t for r in loose_rows] == [r.t for r in free_rows]


def test_strict_limits_stop_at_the_first_sub_step_too_fast_without_its_row():
    arm = load_arm(SIX)
    wps = _path(arm, Q0[SIX], 1.0)
    _, free_rows = _run(arm, wps, Q0[SIX], None)
    velocity = np.full(6, np.inf)
    velocity[1] = math.radians(5.0)
    tracker, rows = _run(arm, wps, Q0[SIX], velocity, "strict")
    assert tracker.stop is not None and tracker.stop.kind == "velocity" and tracker.stop.cause == "velocity"
    assert tracker.stop.joints == (1,) and "joint 2" in tracker.stop.message and "5°/s" in tracker.stop.message
    # independently: the first free row whose joint 2 is faster than 5°/s is where it stops
    Q = np.array([r.q for r in free_rows])
    speed = np.abs(np.diff(Q[:, 1])) / np.diff([r.t for r in free_rows])
    first = int(np.flatnonzero(speed > velocity[1])[0]) + 1
    assert tracker.stop.index == first == len(rows)
    _check_within_limits(rows, velocity)
    assert [r.t for r in rows] == [r.t for r in free_rows[:first]]  # nothing slowed down


def test_without_times_the_limits_do_nothing():
    arm = load_arm(SIX)
    wps = [Waypoint(w.pose) for w in _path(arm, Q0[SIX], 1.0)]
    tracker, rows = _run(arm, wps, Q0[SIX], np.full(6, 1e-3), "strict")
    assert tracker.stop is None and all(r.t is None for r in rows) and tracker.time_added == 0.0


def test_urdf_velocity_limits_are_read_and_enforced():
    urdf = CONFIGS / "ur5.urdf"
    arm = load_arm(str(urdf), urdf_tip="tool0")
    root = ET.parse(urdf).getroot()
    by_name = {j.get("name"): float(j.find("limit").get("velocity")) for j in root.iter("joint") if j.find("limit") is not None}
    expected = np.array([by_name[name] for name in arm.chain.joint_names])
    np.testing.assert_array_equal(arm.chain.velocity, expected)
    q0 = np.radians([10, -60, 80, -110, -90, 20])
    T0 = fk(arm.dh, q0)
    T1 = T0.copy()
    T1[:3, 3] += [0.1, -0.1, 0.05]
    wps = [Waypoint(T0, 0.0), Waypoint(T1, 0.02)]  # 17 cm in 20 ms: far faster than the motors
    tracker, rows = _run(arm, wps, q0, arm.chain.velocity)
    assert tracker.stop is None and tracker.time_added > 0.0
    _check_within_limits(rows, expected)


def test_bad_limits_are_input_errors():
    arm = load_arm(SIX)
    wps = _path(arm, Q0[SIX], 1.0)
    for bad in (np.zeros(6), np.full(6, np.nan), np.ones(5), -np.ones(6)):
        with pytest.raises(RmmsInputError):
            Tracker(arm.dh, wps, Q0[SIX], velocity=bad)
    with pytest.raises(RmmsInputError):
        Tracker(arm.dh, wps, Q0[SIX], velocity=np.ones(6), velocity_policy="warn")
