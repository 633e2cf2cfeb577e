"""rmms plot's solids (rmms_cli.plotting.bodies): primitive meshes, their placement at q, what collides."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import rmms_cli
from rmms_cli.arm.collision import CollisionCheck
from rmms_cli.collision.checks import TOLERANCE, arm_bodies
from rmms_cli.collision.distance import signed_distance
from rmms_cli.collision.primitives import Box, Capsule, Cylinder, Sphere
from rmms_cli.kinematics.fk import dh_frames
from rmms_cli.plotting.bodies import (
    box_mesh,
    capsule_mesh,
    column_pairs,
    contacts,
    cylinder_mesh,
    floor_below,
    primitive_mesh,
    scene_solids,
    sphere_mesh,
    world_primitives,
)
from rmms_cli.spatial import se3
from tests.conftest import CONFIGS
from tests.support import random_q

ARMS = ["rmms_7dof.yaml", "rmms_6dof.yaml", "fig3_3dof.yaml"]
coord = st.floats(-2, 2, allow_nan=False)
point = st.tuples(coord, coord, coord).map(np.array)
radius = st.floats(0.01, 1.0)
resolution = st.integers(2, 24)


def _unit(rng: np.random.Generator, k: int) -> np.ndarray:
    v = rng.standard_normal((k, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def _point_segment(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance of points (K, 3) to a segment, by a dense sampling of the segment (an independent oracle)."""
    s = a + np.linspace(0, 1, 4001)[:, None] * (b - a)
    return np.min(np.linalg.norm(p[:, None] - s[None], axis=-1), axis=1)


def _rotation(rng: np.random.Generator) -> np.ndarray:
    Q, R = np.linalg.qr(rng.standard_normal((3, 3)))
    Q = Q * np.sign(np.diag(R))
    return Q if np.linalg.det(Q) > 0 else -Q


@settings(max_examples=40, deadline=None)
@given(point, radius, resolution, st.integers(0, 2**31))
def test_sphere_mesh_vertices_are_at_the_radius_and_cover_it(c, r, n, seed):
    m = sphere_mesh(c, r, n)
    np.testing.assert_allclose(np.linalg.norm(m.vertices - c, axis=1), r, rtol=1e-12, atol=1e-12)
    # every direction has a vertex within one grid step (pi / n of arc) of it
    dirs = _unit(np.random.default_rng(seed), 50)
    nearest = np.min(np.linalg.norm((c + r * dirs)[:, None] - m.vertices[None], axis=-1), axis=1)
    assert np.all(nearest <= r * np.pi / n + 1e-12)
    assert m.faces.min() >= 0 and m.faces.max() < len(m.vertices)


@settings(max_examples=40, deadline=None)
@given(point, point, radius, resolution, st.integers(0, 2**31))
def test_capsule_mesh_is_at_the_radius_of_its_segment_and_covers_both_caps(a, b, r, n, seed):
    m = capsule_mesh(a, b, r, n)
    np.testing.assert_allclose(_point_segment(m.vertices, a, b), r, rtol=1e-3 if np.linalg.norm(b - a) > 0 else 1e-12, atol=1e-9)
    rng = np.random.default_rng(seed)
    L = np.linalg.norm(b - a)
    u = (b - a) / L if L > 0 else np.array([0.0, 0.0, 1.0])
    t = (m.vertices - a) @ u
    assert t.min() == pytest.approx(-r, abs=1e-9) and t.max() == pytest.approx(L + r, abs=1e-9)  # both poles
    for centre, side in ((a, -1.0), (b, 1.0)):  # each cap: its half sphere's points have a vertex within a grid step
        d = _unit(rng, 40)
        d = np.where((d @ u)[:, None] * side >= 0, d, d - 2 * np.outer(d @ u, u))
        nearest = np.min(np.linalg.norm((centre + r * d)[:, None] - m.vertices[None], axis=-1), axis=1)
        assert np.all(nearest <= r * np.pi / max(2 * (n // 2), 2) * 1.5 + 1e-12)


@settings(max_examples=40, deadline=None)
@given(point, point, radius, resolution)
def test_cylinder_mesh_is_on_the_surface_of_the_cylinder(a, b, r, n):
    L = np.linalg.norm(b - a)
    if L < 1e-3:
        return
    m = cylinder_mesh(a, b, r, n)
    u = (b - a) / L
    t = (m.vertices - a) @ u
    radial = np.linalg.norm((m.vertices - a) - np.outer(t, u), axis=1)
    at_end = np.isclose(t, 0.0, atol=1e-9) | np.isclose(t, L, atol=1e-9)
    assert np.all(at_end) and np.all(radial <= r + 1e-9)
    assert np.sum(np.isclose(radial, r, atol=1e-9)) == 4 * n  # a rim of 2n vertices at each end
    assert np.sum(radial < 1e-9) == 4 * n  # and the disc centres (one row of repeated centres each)


@settings(max_examples=40, deadline=None)
@given(point, st.tuples(radius, radius, radius).map(np.array), st.integers(0, 2**31))
def test_box_mesh_vertices_are_its_8_corners_and_faces_its_6_sides(c, size, seed):
    T = se3.trans(*c) @ np.eye(4)
    T[:3, :3] = _rotation(np.random.default_rng(seed))
    m = box_mesh(T, size)
    corners = np.array([T[:3, :3] @ (np.array(s) * size / 2) + T[:3, 3] for s in itertools.product((-1, 1), repeat=3)])
    assert m.vertices.shape == (8, 3)
    d = np.linalg.norm(m.vertices[:, None] - corners[None], axis=-1)
    assert np.all(d.min(axis=1) < 1e-12) and np.all(d.min(axis=0) < 1e-12)  # the same 8 points
    local = (m.polygons() - T[:3, 3]) @ T[:3, :3]  # (6, 4, 3) in the box frame
    sides = set()
    for face in local:
        axis = int(np.argmin(np.ptp(face, axis=0)))  # the coordinate a side keeps fixed
        assert np.ptp(face[:, axis]) < 1e-12 and abs(abs(face[0, axis]) - size[axis] / 2) < 1e-12
        sides.add((axis, bool(face[0, axis] > 0)))
        e1, e2 = face[1] - face[0], face[3] - face[0]  # a rectangle: consecutive corners, right angle
        assert abs(e1 @ e2) < 1e-12 and np.allclose(face[2], face[0] + e1 + e2, atol=1e-12)
    assert len(sides) == 6


def test_primitive_mesh_of_each_kind():
    assert primitive_mesh(Sphere([0, 0, 0], 1.0)).vertices.shape[1] == 3
    assert len(primitive_mesh(Box(np.eye(4), [1, 2, 3])).vertices) == 8
    for p in (Capsule([0, 0, 0], [0, 0, 1], 0.1), Cylinder([0, 0, 0], [1, 0, 0], 0.2)):
        assert primitive_mesh(p, 6).faces.shape[1] == 4
    with pytest.raises(TypeError):
        primitive_mesh("box")  # type: ignore[arg-type]


@pytest.mark.parametrize("name", ARMS)
def test_placement_agrees_with_the_collision_models_world_arrays(name):
    arm = rmms_cli.load(CONFIGS / name)
    bodies = arm_bodies(arm.assembly, arm.dh)
    assert bodies.primitives
    for q in random_q(arm.assembly.chain(), 10, seed=3):
        posed = world_primitives(bodies, q)
        world = bodies.world(dh_frames(bodies.dh, q[None]))
        for kind, group in bodies.kinds.items():
            for k, i in enumerate(group.members):
                p = posed[i]
                assert p.kind == kind
                if kind == "sphere":
                    np.testing.assert_allclose(p.center, world[kind][0][0, k], atol=1e-12)
                elif kind in ("capsule", "cylinder"):
                    np.testing.assert_allclose(np.stack([p.a, p.b]), np.stack([world[kind][0][0, k], world[kind][1][0, k]]), atol=1e-12)
                else:
                    np.testing.assert_allclose(p.pose[:3, :3], world[kind][0][0, k], atol=1e-12)
                    np.testing.assert_allclose(p.pose[:3, 3], world[kind][1][0, k], atol=1e-12)
        # the drawn mesh, carried back by its link's DH frame, lies on the surface of the link-frame primitive
        F = dh_frames(bodies.dh, q)
        for lp, p in zip(bodies.primitives, posed):
            back = (primitive_mesh(p, 6).vertices - F[lp.link, :3, 3]) @ F[lp.link, :3, :3]
            gaps = [float(signed_distance(Sphere(v, 1e-6), lp.primitive)) + 1e-6 for v in back]
            assert np.max(np.abs(gaps)) < 1e-9, (lp.label(), gaps)


def test_columns_name_the_pairs_of_the_labels():
    arm = rmms_cli.load(CONFIGS / "rmms_7dof.yaml")
    bodies = arm_bodies(arm.assembly, arm.dh)
    cols = column_pairs(bodies, 2)
    labels = bodies.labels(2)
    assert len(cols) == len(labels)
    for (i, j), text in zip(cols, labels):
        other = bodies.primitives[j].label() if j >= 0 else ("the floor" if j == -1 else f"obstacle {-1 - j}")
        assert text == f"{bodies.primitives[i].label()} and {other}"


def _floor_gap(p) -> float:
    """Lowest point of a primitive above z = 0, from a fine mesh (a cylinder's rim sampled at 2 x 200 points)."""
    return float(primitive_mesh(p, 200).vertices[:, 2].min())


def test_contacts_flag_exactly_the_overlapping_primitives():
    arm = rmms_cli.load(CONFIGS / "rmms_7dof.yaml")
    obstacles = (Box(se3.trans(0.45, 0, 0.2), [0.4, 0.6, 0.05]), Sphere([0.3, 0.3, 0.5], 0.1))
    check = CollisionCheck(arm, obstacles)
    bodies = check.bodies
    Q = np.concatenate([np.radians([[0, 0, 0, 0, 0, 0, 0], [0, 0, 0, 150, 0, 0, 0], [0, -120, 0, 0, 0, 0, 0], [0, 60, 0, 60, 0, 0, 0]]),
                        random_q(arm.assembly.chain(), 16, seed=5)])
    expected_any = check.collides(Q)
    assert expected_any[:4].tolist() == [False, True, True, True]
    for q, want in zip(Q, expected_any):
        c = contacts(bodies, q, obstacles)
        assert c.any == bool(want)
        posed = world_primitives(bodies, q)
        hit = np.zeros(len(posed), dtype=bool)
        for i, j in bodies.pairs:  # the oracle: one pair at a time, by the scalar signed distance
            if signed_distance(posed[i], posed[j]) < -TOLERANCE:
                hit[[i, j]] = True
        obs = np.zeros(len(obstacles), dtype=bool)
        for i, p in enumerate(posed):
            for o, ob in enumerate(obstacles):
                if signed_distance(p, ob) < -TOLERANCE:
                    hit[i] = obs[o] = True
        low = [k for k, lp in enumerate(bodies.primitives) if lp.link > 0 and _floor_gap(posed[k]) < -1e-6]
        hit[low] = True
        np.testing.assert_array_equal(c.arm, hit)
        np.testing.assert_array_equal(c.obstacles, obs)
        assert c.floor == bool(low)
        d, which = check.closest(q)
        assert c.distance == pytest.approx(d, abs=1e-12) and c.closest == which


def test_scene_solids_without_bodies_and_floor_below():
    arm = rmms_cli.load(CONFIGS / "fig3_3dof.yaml")
    ob = (Sphere([1, 0, 0], 0.1),)
    s = scene_solids(None, np.zeros(3), ob, None)
    assert s.arm == () and s.contacts is None and len(s.obstacles) == 1 and s.floor is None
    s = scene_solids(arm_bodies(arm.assembly, arm.dh), np.zeros(3), ob)
    assert len(s.arm) == len(arm_bodies(arm.assembly, arm.dh).primitives) and s.contacts is not None and not s.contacts.any
    assert s.vertices().shape[1] == 3
    np.testing.assert_array_equal(floor_below([[0, 0, -0.1], [0, 0, 0.0], [0, 0, 0.2]], 0.0), [True, False, False])
    np.testing.assert_array_equal(floor_below([[0, 0, -0.1], [0, 0, 0.0], [0, 0, 0.2]], 0.1), [True, True, False])
