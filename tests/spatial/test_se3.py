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
