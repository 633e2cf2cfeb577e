"""The tracking loop's collision stop (issue 25): ``Tracker(collision=CollisionCheck(...))`` and the Follower.

The oracle places every primitive by the modular FK (tests/collision/test_arms.oracle_world, not the DH frames
the checks use) and decides by closed forms written here: the lowest point of each primitive against the floor,
the distance of each primitive to a sphere obstacle; self-collision by sampled surface points
(tests/collision/sampling.py) and, where coal is importable, by coal's distance. The run with the check must be
the run without it cut at its first colliding row: every row before identical, that row colliding by the oracle.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from rmms_cli.arm import load_arm
from rmms_cli.arm.collision import CollisionCheck
from rmms_cli.collision.primitives import Box, Capsule, Cylinder, Primitive, Sphere
from rmms_cli.ik.follow import Follower
from rmms_cli.ik.tracking import Tracker, TrackRow, Waypoint
from rmms_cli.kinematics.fk import fk
from rmms_cli.modular.assembly import modular_fk
from rmms_cli.spatial import se3
from tests.collision.sampling import sampled_overlap
from tests.collision.test_arms import oracle_world
from tests.conftest import CONFIGS

SEVEN = str(CONFIGS / "rmms_7dof.yaml")
Q0 = np.radians([30, 50, -120, 70, 40, 60, 20])
LOOPS = ("numpy", "numba")


@pytest.fixture(scope="module")
def arm():
    return load_arm(SEVEN)


def lowest_z(p: Primitive) -> float:
    """The lowest point of a primitive in the world (m), in closed form."""
    if isinstance(p, Sphere):
        return float(p.center[2] - p.radius)
    if isinstance(p, Capsule):
        return float(min(p.a[2], p.b[2]) - p.radius)
    if isinstance(p, Cylinder):
        d = (p.b - p.a) / np.linalg.norm(p.b - p.a)
        return float(min(p.a[2], p.b[2]) - p.radius * math.sqrt(max(0.0, 1.0 - d[2] ** 2)))
    assert isinstance(p, Box)
    return float(p.pose[2, 3] - np.abs(p.pose[2, :3]) @ (p.size / 2))


def sphere_gap(p: Primitive, s: Sphere) -> float:
    """Signed distance (m; negative: overlap, its sign exact) between a sphere, capsule or cylinder and a sphere."""
    c = s.center
    if isinstance(p, Sphere):
        return float(np.linalg.norm(c - p.center) - p.radius - s.radius)
    d = p.b - p.a
    L = float(np.linalg.norm(d))
    t = float((c - p.a) @ d / L)  # along the axis, m
    if isinstance(p, Capsule):
        return float(np.linalg.norm(c - (p.a + np.clip(t / L, 0, 1) * d)) - p.radius - s.radius)
    assert isinstance(p, Cylinder)
    rho = float(np.linalg.norm(c - p.a - t / L * d))
    dr, da = max(rho - p.radius, 0.0), max(-t, t - L, 0.0)
    inside = -min(p.radius - rho, t, L - t) if dr == da == 0.0 else math.hypot(dr, da)
    return inside - s.radius


def _ball(p: Primitive) -> tuple[np.ndarray, float]:
    """A ball holding the primitive (centre, radius; m), in closed form."""
    if isinstance(p, Sphere):
        return p.center, p.radius
    if isinstance(p, (Capsule, Cylinder)):
        half = float(np.linalg.norm(p.b - p.a)) / 2
        return (p.a + p.b) / 2, half + p.radius if isinstance(p, Capsule) else math.hypot(half, p.radius)
    assert isinstance(p, Box)
    return p.pose[:3, 3], float(np.linalg.norm(p.size)) / 2


def _coal_gap(a: Primitive, b: Primitive) -> float | None:
    try:
        from tests.collision.test_coal import coal_distance
    except pytest.skip.Exception:  # coal is not installed
        return None
    return coal_distance(a, b)


def oracle_collides(arm, q: np.ndarray, obstacles: list[Sphere], floor: float = 0.0) -> str:
    """What collides at q by the oracle ('' when nothing): 'floor', 'obstacle' or 'self'."""
    check = CollisionCheck(arm)
    world = oracle_world(arm.assembly, q)
    on_links = [k for k, p in enumerate(check.bodies.primitives) if p.link > 0]
    if min(lowest_z(world[k]) for k in on_links) < floor - 1e-9:
        return "floor"
    if any(sphere_gap(world[k], s) < -1e-9 for k in range(len(world)) for s in obstacles):
        return "obstacle"
    balls = [_ball(p) for p in world]
    for i, j in check.bodies.pairs:
        (ci, ri), (cj, rj) = balls[i], balls[j]
        if np.linalg.norm(ci - cj) > ri + rj:  # their balls are apart: so are they
            continue
        gap = _coal_gap(world[i], world[j])
        if (gap is not None and gap < -1e-9) or sampled_overlap(world[i], world[j], 0.005):
            return "self"
    return ""


def run(arm, waypoints, loop: str, check: CollisionCheck | None = None) -> tuple[list[TrackRow], Tracker]:
    if loop == "numba":
        pytest.importorskip("numba")
    tracker = Tracker(arm.dh, waypoints, Q0, joint_names=arm.chain.joint_names, loop=loop, collision=check)
    return list(tracker.rows()), tracker


def _path(arm, end_offset) -> list[Waypoint]:
    T0 = fk(arm.dh, Q0)
    return [Waypoint(T0, label="start"), Waypoint(se3.trans(*end_offset) @ T0, label="end")]


def _same_rows(a: list[TrackRow], b: list[TrackRow], tol: float = 0.0) -> None:
    assert [r.index for r in a] == [r.index for r in b]
    for x, y in zip(a, b):
        assert np.allclose(x.q, y.q, atol=tol, rtol=0.0) and x.converged == y.converged and x.waypoint == y.waypoint


def _check_cut(arm, waypoints, obstacles: list[Sphere], loop: str, expected: str, words: str) -> tuple[list[TrackRow], Tracker]:
    """The run with the check is the free run cut before its first colliding row, which the oracle says collides."""
    check = CollisionCheck(arm, obstacles)
    rows, tracker = run(arm, waypoints, loop, check)
    free, unchecked = run(arm, waypoints, loop)
    stop = tracker.stop
    assert stop is not None and stop.kind == "collision" and stop.cause == "collision", stop
    assert words in stop.message and f"sub-step {stop.index} (toward end)" in stop.message, stop.message
    assert unchecked.stop is None and len(free) > stop.index == len(rows) > 1
    _same_rows(rows, free[: len(rows)])
    assert oracle_collides(arm, free[stop.index].q, obstacles) == expected  # the next path point collides
    assert not check.collides(np.array([r.q for r in rows])).any()
    for r in rows:  # every written row: collision-free by the oracle too
        assert oracle_collides(arm, r.q, obstacles) == "", r.index
    return rows, tracker


@pytest.mark.parametrize("loop", LOOPS)
def test_a_path_into_the_floor_stops_at_the_first_row_through_it(arm, loop):
    _check_cut(arm, _path(arm, [0, 0, -0.65]), [], loop, "floor", "and the floor overlap")


@pytest.mark.parametrize("loop", LOOPS)
def test_a_path_into_an_obstacle_stops_at_the_first_row_in_it(arm, loop):
    T1 = se3.trans(0, 0.3, 0) @ fk(arm.dh, Q0)
    ball = Sphere(T1[:3, 3] + [0, 0.05, 0], 0.05)
    _check_cut(arm, _path(arm, [0, 0.3, 0]), [ball], loop, "obstacle", "and obstacle 1 overlap")


def test_the_numpy_and_compiled_loops_stop_alike(arm):
    pytest.importorskip("numba")
    for offset in ([0, 0, -0.65], [0, 0.3, 0]):
        T1 = se3.trans(*offset) @ fk(arm.dh, Q0)
        check = CollisionCheck(arm, [Sphere(T1[:3, 3] + [0, 0.05, 0], 0.05)])
        (a, ta), (b, tb) = (run(arm, _path(arm, offset), loop, check) for loop in LOOPS)
        assert tb.engine == "numba"
        _same_rows(a, b, 1e-12)
        assert (ta.stop.kind, ta.stop.index, ta.stop.waypoint) == (tb.stop.kind, tb.stop.index, tb.stop.waypoint)


@pytest.mark.parametrize("loop", LOOPS)
def test_a_free_path_is_unchanged_by_the_check(arm, loop):
    waypoints = _path(arm, [0.05, 0.0, 0.03])
    far = Sphere(np.array([-1.0, -1.0, 1.0]), 0.2)
    rows, tracker = run(arm, waypoints, loop, CollisionCheck(arm, [far]))
    free, unchecked = run(arm, waypoints, loop)
    assert tracker.stop is None and unchecked.stop is None and len(rows) > 5
    _same_rows(rows, free)
    assert all(oracle_collides(arm, r.q, [far]) == "" for r in rows)


def test_a_colliding_first_waypoint_is_not_written(arm):
    """The first waypoint solved into the floor: no row, a collision stop at the first waypoint."""
    check = CollisionCheck(arm, floor=0.7)  # above the start's tool (z = 0.54 m)
    rows, tracker = run(arm, _path(arm, [0, 0, -0.1]), "numpy", check)
    assert rows == [] and tracker.stop is not None and tracker.stop.kind == "collision" and tracker.stop.index == 0
    assert "at the first waypoint (start)" in tracker.stop.message


def test_the_follower_answers_collision(arm):
    T0 = fk(arm.dh, Q0)
    follower = Follower(arm.dh, Q0, joint_names=arm.chain.joint_names, collision=CollisionCheck(arm))
    first = follower.step(T0)
    assert first.status == "ok"
    down = follower.step(se3.trans(0, 0, -0.65) @ T0)
    assert down.status == "collision" and "and the floor" in down.stop.message
    rows, _ = run(arm, _path(arm, [0, 0, -0.65]), "numpy", CollisionCheck(arm))
    assert len(first.rows) + len(down.rows) == len(rows)  # the same rows as the whole path's
    _same_rows(list(first.rows + down.rows), rows)
    assert not CollisionCheck(arm).collides(down.q[None])[0] and oracle_collides(arm, down.q, []) == ""


def test_a_colliding_first_solution_gives_way_to_a_free_restart(arm):
    """From home the first waypoint's solution goes through the floor (the numeric solve nearest home); with the check
    the restarts go on to a free one, and the run follows the path from there."""
    from rmms_cli.ik.tracking import TrackOptions

    T0 = se3.pose_from_xyz_rpy([0.447, -0.353, 0.536], [0.0, 0.0, 0.0])
    waypoints = [Waypoint(T0, label="start"), Waypoint(se3.trans(0.05, 0, 0) @ T0, label="end")]
    check = CollisionCheck(arm)
    plain = Tracker(arm.dh, waypoints, None, TrackOptions(), joint_names=arm.chain.joint_names)
    first = next(iter(plain.rows()))
    assert first.converged and oracle_collides(arm, first.q, []) != ""  # the plain first solution collides
    checked = Tracker(arm.dh, waypoints, None, TrackOptions(), joint_names=arm.chain.joint_names, collision=check)
    rows = list(checked.rows())
    assert checked.stop is None and rows[0].converged
    assert np.allclose(modular_fk(arm.assembly.chain(), rows[0].q), T0, atol=1e-6)  # on the first waypoint
    assert all(oracle_collides(arm, r.q, []) == "" for r in rows)


@pytest.mark.parametrize("loop", LOOPS)
def test_a_path_into_the_arm_itself_stops_at_the_first_row_through_it(arm, loop):
    """Down from a pose whose wrist folds onto the forearm: a self-collision stop (coal decides the shallow overlap)."""
    pytest.importorskip("coal", reason="the overlap at the stop is a fraction of a mm: sampled surfaces cannot see it")
    T = se3.pose_from_xyz_rpy([0.447, -0.353, 0.536], [0.0, 0.0, 0.0])
    waypoints = [Waypoint(fk(arm.dh, Q0), label="start"), Waypoint(T, label="end"), Waypoint(se3.trans(0, 0, -0.34) @ T, label="end")]
    rows, tracker = _check_cut(arm, waypoints, [], loop, "self", "link_100 (module 9) capsule 0 overlap")
    assert tracker.stop.waypoint == 1 and rows[-1].index > 0
