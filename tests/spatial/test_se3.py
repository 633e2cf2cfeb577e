"""SE(3) helpers and the transform notation: algebraic properties, not copied numbers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmms_cli.spatial import se3
from rmms_cli.spatial.notation import parse_transform

angles = st.floats(-math.pi, math.pi)
rpys = st.tuples(angles, st.floats(-math.pi / 2 + 1e-6, math.pi / 2 - 1e-6), angles)


def random_pose(rng: np.random.Generator) -> np.ndarray:
    return se3.pose_from_xyz_rpy(rng.normal(size=3), rng.uniform(-3, 3, 3))


@given(rpys)
def test_rpy_round_trip(rpy):
    R = se3.rpy_to_matrix(*rpy)
    assert se3.rotation_error(R) < 1e-12
    np.testing.assert_allclose(se3.rpy_to_matrix(*se3.matrix_to_rpy(R)), R, atol=1e-12)
    # The closed form of the batch against the product of the single form: the same up to rounding of a few
    # products of unit-size numbers (hypothesis found 1.04e-15 at roll = yaw = π - 4e-16).
    np.testing.assert_allclose(se3.rpy_to_matrix_batch(np.array(rpy)), R, rtol=0, atol=4e-15)


def test_rpy_is_urdf_convention():
    # URDF: R = Rz(yaw) Ry(pitch) Rx(roll) — fixed-axis roll about x first
    r, p, y = 0.3, -0.5, 1.1
    expected = se3.rot("z", y)[:3, :3] @ se3.rot("y", p)[:3, :3] @ se3.rot("x", r)[:3, :3]
    np.testing.assert_allclose(se3.rpy_to_matrix(r, p, y), expected, atol=1e-15)


def test_rpy_gimbal_lock_still_round_trips():
    R = se3.rpy_to_matrix(0.4, math.pi / 2, -0.2)
    np.testing.assert_allclose(se3.rpy_to_matrix(*se3.matrix_to_rpy(R)), R, atol=1e-12)


@settings(max_examples=200)
@given(st.integers(0, 2**32 - 1))
def test_quaternion_round_trip(seed):
    R = random_pose(np.random.default_rng(seed))[:3, :3]
    q = se3.matrix_to_quaternion(R)
    assert q[0] >= 0 and abs(np.linalg.norm(q) - 1) < 1e-12
    np.testing.assert_allclose(se3.quaternion_to_matrix(q), R, atol=1e-12)


@settings(max_examples=50)
@given(st.integers(0, 2**32 - 1), st.integers(1, 9))
def test_quaternion_batch_is_each_matrix_and_a_rotation(seed, n):
    """A batch (n, 3, 3) gives each matrix's quaternion, and each one rebuilds its matrix."""
    rng = np.random.default_rng(seed)
    R = np.stack([random_pose(rng)[:3, :3] for _ in range(n)])
    R[0] = se3.rot("x", math.pi)[:3, :3]  # a half turn: the w pivot is not the largest
    Q = se3.matrix_to_quaternion(R)
    assert Q.shape == (n, 4)
    for R_i, q_i in zip(R, Q, strict=True):
        np.testing.assert_array_equal(se3.matrix_to_quaternion(R_i), q_i)
        np.testing.assert_allclose(se3.quaternion_to_matrix(q_i), R_i, atol=1e-12)
        assert q_i[0] >= 0


@pytest.mark.parametrize("angle", [0.0, math.pi, -math.pi / 2, 1e-9, math.pi - 1e-9])
def test_quaternion_near_identity_and_half_turn(angle):
    R = se3.rot("y", angle)[:3, :3]
    np.testing.assert_allclose(se3.quaternion_to_matrix(se3.matrix_to_quaternion(R)), R, atol=1e-12)


@given(st.integers(0, 2**32 - 1))
def test_inverse_is_inverse(seed):
    T = random_pose(np.random.default_rng(seed))
    np.testing.assert_allclose(se3.inv(T) @ T, np.eye(4), atol=1e-12)
    batch = np.stack([T, T @ T])
    np.testing.assert_allclose(se3.inv(batch)[1] @ batch[1], np.eye(4), atol=1e-12)


def test_rotation_sign_convention_is_right_handed():
    # Rot(z, 90) maps x onto y; Rot(x, 90) maps y onto z; Rot(y, 90) maps z onto x
    np.testing.assert_allclose(se3.rot("z", math.pi / 2)[:3, :3] @ [1, 0, 0], [0, 1, 0], atol=0)
    np.testing.assert_allclose(se3.rot("x", math.pi / 2)[:3, :3] @ [0, 1, 0], [0, 0, 1], atol=0)
    np.testing.assert_allclose(se3.rot("y", math.pi / 2)[:3, :3] @ [0, 0, 1], [1, 0, 0], atol=0)


def test_transform_string_is_left_to_right_product_in_file_units():
    T = parse_transform("Trans(0,0,50) * Rot(x,-90) Trans(0,-40,80)", length_scale=1e-3)
    expected = se3.trans(0, 0, 0.05) @ se3.rot("x", -math.pi / 2) @ se3.trans(0, -0.04, 0.08)
    np.testing.assert_allclose(T, expected, atol=1e-15)
    np.testing.assert_allclose(parse_transform("Rot(z,1.5)", angle_scale=1.0), se3.rot("z", 1.5), atol=0)


def test_three_transform_forms_agree():
    text = parse_transform("Trans(0.1,0.2,0.3) Rot(z,30) Rot(y,20) Rot(x,10)")
    rpy = parse_transform({"xyz": [0.1, 0.2, 0.3], "rpy": [10, 20, 30]})
    matrix = parse_transform({"matrix": text.tolist()})
    np.testing.assert_allclose(text, rpy, atol=1e-15)
    np.testing.assert_allclose(matrix, text, atol=1e-15)
    np.testing.assert_array_equal(parse_transform(""), np.eye(4))
    np.testing.assert_array_equal(parse_transform("I"), np.eye(4))
    np.testing.assert_array_equal(parse_transform(None), np.eye(4))


def test_rigid_defect_names_the_problem():
    assert se3.rigid_defect(np.eye(4)) is None
    scaled = np.eye(4)
    scaled[0, 0] = 2
    assert "not orthonormal" in se3.rigid_defect(scaled)
    mirror = np.diag([1.0, 1.0, -1.0, 1.0])
    assert "determinant" in se3.rigid_defect(mirror)
    bottom = np.eye(4)
    bottom[3, 0] = 1
    assert "last row" in se3.rigid_defect(bottom)


# ------------------------------------------------------------------------------------------------
# The batch SE(3) layer: the rigidity screen, the projection onto SO(3), the xyz/rpy conversions

TOL = se3.RIGID_TOL
unit = st.floats(-1.0, 1.0)
quaternions = st.tuples(unit, unit, unit, unit).filter(lambda q: 0.1 < math.sqrt(sum(v * v for v in q)))
positions = st.tuples(*[st.floats(-1e3, 1e3)] * 3)


def _pose(quat, xyz) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = se3.quaternion_to_matrix(quat)
    T[:3, 3] = xyz
    return T


poses = st.builds(_pose, quaternions, positions)


@given(st.lists(poses, min_size=1, max_size=6))
def test_screen_accepts_rigid_transforms(Ts):
    T = np.stack(Ts)
    assert not se3.rigid_defects(T).any()
    assert not se3.rigid_defects(T[0]) and se3.rigid_defect(T[0]) is None
    assert se3.rigid_defects(T).shape == (len(Ts),) and se3.rigid_defects(T[None]).shape == (1, len(Ts))


@given(poses, st.integers(0, 15), st.sampled_from([math.nan, math.inf, -math.inf]), st.integers(0, 4), st.integers(1, 6))
def test_screen_refuses_a_non_finite_element_anywhere(T, element, value, where, size):
    """NaN or ±inf in any of the 16 elements is a defect, for one matrix and at its place in a batch."""
    bad = T.copy()
    bad.flat[element] = value
    assert se3.rigid_defects(bad) and se3.rigid_defect(bad) == "matrix has non-finite entries"
    batch = np.repeat(T[None], size, axis=0)
    batch[where % size] = bad
    mask = se3.rigid_defects(batch)
    assert mask.tolist() == [b == where % size for b in range(size)]


@given(poses, st.sampled_from([(i, j) for i in range(4) for j in range(3)] + [(3, 3)]), st.floats(2.5, 1e5), st.booleans())
def test_screen_refuses_a_perturbation_above_tol(T, ij, factor, negative):
    """One element of the rotation block or of the last row moved by more than twice the tolerance."""
    bad = T.copy()
    bad[ij] += (-factor if negative else factor) * TOL
    assert se3.rigid_defects(bad) and se3.rigid_defect(bad) is not None
    assert se3.rigid_defects(np.stack([T, bad, T])).tolist() == [False, True, False]


@given(poses, st.sampled_from([(i, j) for i in range(4) for j in range(4)]), st.floats(-0.25, 0.25))
def test_screen_accepts_a_perturbation_below_tol(T, ij, factor):
    """A quarter of the tolerance in one element (any of the 16) stays a rigid transform."""
    moved = T.copy()
    moved[ij] += factor * TOL
    assert not se3.rigid_defects(moved) and se3.rigid_defect(moved) is None


@settings(max_examples=200)
@given(st.lists(st.tuples(poses, st.sampled_from([(i, j) for i in range(4) for j in range(4)]), st.floats(-4.0, 4.0)), min_size=2, max_size=8))
def test_screen_of_a_batch_is_the_screen_of_each_and_the_message_agrees(items):
    """Around the tolerance: the batch mask, the mask of each matrix alone and rigid_defect agree."""
    T = np.stack([p for p, _, _ in items])
    for k, (_, ij, factor) in enumerate(items):
        T[k][ij] += factor * TOL
    mask = se3.rigid_defects(T)
    assert mask.tolist() == [bool(se3.rigid_defects(t)) for t in T] == [se3.rigid_defect(t) is not None for t in T]


def test_screen_takes_the_tolerance_and_names_each_defect():
    T = np.eye(4)
    T[0, 1] = 1e-4
    assert se3.rigid_defects(T) and not se3.rigid_defects(T, tol=1e-3)
    assert se3.orthonormal(T, 1e-3) and not se3.orthonormal(T, 1e-5) and not se3.orthonormal(T[:3, :3], 1e-5)
    assert "not orthonormal" in se3.rigid_defect(T)
    with pytest.raises(ValueError, match="4, 4"):
        se3.rigid_defects(np.eye(3))


matrices = st.lists(st.floats(-3.0, 3.0), min_size=9, max_size=9).map(lambda v: np.array(v).reshape(3, 3)).filter(
    lambda M: np.linalg.svd(M, compute_uv=False)[-1] > 1e-3)


def _random_rotations(rng: np.random.Generator, count: int) -> np.ndarray:
    q = rng.normal(size=(count, 4))
    return np.stack([se3.quaternion_to_matrix(v) for v in q])


@settings(max_examples=60, deadline=None)
@given(matrices, st.integers(0, 2**32 - 1))
def test_projection_is_the_nearest_rotation(M, seed):
    """In SO(3), a fixed point, and no rotation is nearer in the Frobenius norm: random rotations and
    small turns of the answer about every axis are all at least as far (reflections included)."""
    P = se3.project_so3(M)
    assert np.abs(P.T @ P - np.eye(3)).max() < 1e-12 and abs(np.linalg.det(P) - 1.0) < 1e-12
    np.testing.assert_allclose(se3.project_so3(P), P, rtol=0, atol=1e-14)
    rng = np.random.default_rng(seed)
    best = np.linalg.norm(M - P)
    others = _random_rotations(rng, 500)
    axes = rng.normal(size=(200, 3))
    turns = np.stack([se3.quaternion_to_matrix([math.cos(a / 2), *(math.sin(a / 2) * w / np.linalg.norm(w))])
                      for a, w in zip(rng.uniform(-1e-3, 1e-3, 200), axes)])
    near = P @ turns
    for Q in (others, near):
        assert best <= np.linalg.norm(M - Q, axis=(1, 2)).min() + 1e-12


@given(st.lists(matrices, min_size=1, max_size=5), positions)
def test_projection_of_a_batch_and_of_poses(Ms, xyz):
    R = np.stack(Ms)
    P = se3.project_so3(R)
    for k, M in enumerate(Ms):
        np.testing.assert_allclose(P[k], se3.project_so3(M), rtol=0, atol=1e-15)
    T = np.zeros((len(Ms), 4, 4))
    T[:, :3, :3] = R
    T[:, :3, 3] = xyz
    T[:, 3] = (0.1, 0.0, 0.0, 2.0)
    out = se3.project_rigid(T)
    assert not se3.rigid_defects(out, tol=1e-12).any()
    np.testing.assert_array_equal(out[:, :3, 3], T[:, :3, 3])
    np.testing.assert_array_equal(out[:, :3, :3], P)
    np.testing.assert_array_equal(se3.orthonormalize(T[0]), out[0])


@given(st.lists(st.tuples(positions, rpys), min_size=1, max_size=5))
def test_xyz_rpy_conversions_round_trip(rows):
    V = np.array([[*xyz, *rpy] for xyz, rpy in rows])
    T = se3.poses_from_xyz_rpy(V)
    assert not se3.rigid_defects(T, tol=1e-12).any()
    for k, (xyz, rpy) in enumerate(rows):
        np.testing.assert_allclose(T[k], se3.pose_from_xyz_rpy(xyz, rpy), rtol=0, atol=4e-15)
    back = se3.xyz_rpy_from_poses(T)
    np.testing.assert_array_equal(back[:, :3], V[:, :3])
    np.testing.assert_allclose(se3.poses_from_xyz_rpy(back), T, rtol=0, atol=1e-12)
    assert se3.poses_from_xyz_rpy(V[0]).shape == (4, 4) and se3.xyz_rpy_from_poses(T[0]).shape == (6,)
