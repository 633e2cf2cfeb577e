"""Redundancy objectives and their gradients (rmms_cli.kinematics.objectives) against finite differences."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmms_cli.arm import load_arm
from rmms_cli.kinematics.jacobian import geometric_jacobian, manipulability
from rmms_cli.kinematics.objectives import (
    jacobian_derivative,
    joint_limit_gradient,
    joint_limit_objective,
    manipulability_gradient,
    null_space_motion,
)
from tests.conftest import CONFIGS

ARMS = {name: load_arm(str(CONFIGS / f"{name}.yaml")) for name in ("rmms_7dof", "rmms_6dof", "cylindrical_rppr")}


def _fd(f, q, h=1e-6):
    out = []
    for k in range(q.shape[0]):
        e = np.zeros_like(q)
        e[k] = h
        out.append((f(q + e) - f(q - e)) / (2 * h))
    return np.stack(out, axis=-1)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-3, 3), min_size=7, max_size=7))
def test_joint_limit_gradient_matches_finite_differences(values):
    arm = ARMS["rmms_7dof"]
    q = np.array(values)
    np.testing.assert_allclose(joint_limit_gradient(q, arm.dh.limits), _fd(lambda x: joint_limit_objective(x, arm.dh.limits), q), atol=1e-7)


def test_joint_limit_objective_range():
    limits = np.array([[-1.0, 1.0], [0.0, 2.0], [-np.inf, np.inf]])
    assert joint_limit_objective([0.0, 1.0, 5.0], limits) == 0.0
    assert joint_limit_objective([1.0, 0.0, -5.0], limits) == pytest.approx(-1.0)


@pytest.mark.parametrize("name", sorted(ARMS))
def test_jacobian_derivative_matches_finite_differences(name):
    arm = ARMS[name]
    rng = np.random.default_rng(1)
    for _ in range(5):
        q = rng.uniform(-1.5, 1.5, arm.n)
        q = np.clip(q, arm.dh.limits[:, 0] + 0.01, arm.dh.limits[:, 1] - 0.01)
        np.testing.assert_allclose(jacobian_derivative(arm.dh, q), _fd(lambda x: geometric_jacobian(arm.dh, x), q), atol=1e-6)


@pytest.mark.parametrize("name,task", [("rmms_7dof", "full"), ("rmms_7dof", "position"), ("rmms_7dof", "xyz+yaw"), ("rmms_6dof", "full"), ("cylindrical_rppr", "position")])
def test_manipulability_gradient_matches_finite_differences(name, task):
    arm = ARMS[name]
    rng = np.random.default_rng(2)
    for _ in range(5):
        q = rng.uniform(-1.5, 1.5, arm.n)
        q = np.clip(q, arm.dh.limits[:, 0] + 0.01, arm.dh.limits[:, 1] - 0.01)
        fd = _fd(lambda x: np.asarray(manipulability(arm.dh, x, task)), q, 1e-6)
        np.testing.assert_allclose(manipulability_gradient(arm.dh, q, task), fd, rtol=1e-5, atol=1e-7)


def test_null_space_motion_is_invisible_to_the_task():
    arm = ARMS["rmms_7dof"]
    rng = np.random.default_rng(4)
    q = rng.uniform(-1, 1, 7)
    J = geometric_jacobian(arm.dh, q)
    g = rng.normal(size=7)
    n = null_space_motion(J, g)
    assert np.linalg.norm(J @ n) < 1e-12 and np.linalg.norm(n) > 1e-3
    assert np.linalg.norm(null_space_motion(J[:, :6], g[:6])) < 1e-12  # full column rank: no null space
