"""Geometric Jacobian vs finite differences of fk, scaled arm, manipulability, task masks."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmms_cli.arm import load_arm
from rmms_cli.dh.table import to_modified
from rmms_cli.errors import RmmsInputError
from rmms_cli.kinematics.fk import fk
from rmms_cli.kinematics.jacobian import geometric_jacobian, manipulability, parse_task, scaled_jacobian, scaled_table
from tests.conftest import CONFIGS, assembly_files

ARMS = {p.stem: load_arm(str(p)) for p in assembly_files(CONFIGS)}
NAMES = sorted(ARMS)


def _q_from_unit(arm, u):
    lo = np.where(np.isfinite(arm.dh.limits[:, 0]), arm.dh.limits[:, 0], -np.pi)
    hi = np.where(np.isfinite(arm.dh.limits[:, 1]), arm.dh.limits[:, 1], np.pi)
    return lo + (hi - lo) * np.asarray(u)


def _fd_jacobian(dh, q, h=1e-6):
    """Central differences of fk: linear part d p / dq, angular part vee(dR/dq R^T)."""
    n = q.size
    J = np.zeros((6, n))
    R = fk(dh, q)[:3, :3]
    for i in range(n):
        e = np.zeros(n)
        e[i] = h
        Tp, Tm = fk(dh, q + e), fk(dh, q - e)
        J[:3, i] = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
        W = (Tp[:3, :3] - Tm[:3, :3]) / (2 * h) @ R.T
        J[3:, i] = [W[2, 1], W[0, 2], W[1, 0]]
    return J


@settings(max_examples=25, deadline=None)
@given(name=st.sampled_from(NAMES), u=st.lists(st.floats(0.0, 1.0), min_size=7, max_size=7), modified=st.booleans())
def test_jacobian_equals_finite_differences(name, u, modified):
    arm = ARMS[name]
    dh = to_modified(arm.dh) if modified else arm.dh
    q = _q_from_unit(arm, u[: arm.n])
    J = geometric_jacobian(dh, q)
    assert J.shape == (6, arm.n)
    np.testing.assert_allclose(J, _fd_jacobian(dh, q), atol=1e-7 * max(1.0, dh.length_scale()))


def test_prismatic_columns_present():
    # cylindrical_rppr has two prismatic joints: their columns are [z; 0]
    arm = ARMS["cylindrical_rppr"]
    J = geometric_jacobian(arm.dh, np.array([0.3, 0.1, 0.2, -0.4]))
    for j in np.flatnonzero(arm.dh.prismatic):
        assert np.linalg.norm(J[:3, j]) == pytest.approx(1.0)
        assert np.all(J[3:, j] == 0.0)


def test_batch_jacobian_equals_single():
    arm = ARMS["rmms_7dof"]
    Q = np.random.default_rng(3).uniform(-2, 2, (17, arm.n))
    JB = geometric_jacobian(arm.dh, Q)
    assert JB.shape == (17, 6, arm.n)
    for b in range(17):
        np.testing.assert_allclose(JB[b], geometric_jacobian(arm.dh, Q[b]), atol=1e-14)


@pytest.mark.parametrize("name", ["cylindrical_rppr", "rmms_6dof", "planar_3dof"])
def test_scaled_jacobian_equals_jacobian_of_scaled_table(name):
    arm = ARMS[name]
    dh = arm.dh
    s = dh.length_scale()
    q = _q_from_unit(arm, np.linspace(0.2, 0.8, arm.n))
    q_scaled = np.where(dh.prismatic, q / s, q)
    J_direct = geometric_jacobian(scaled_table(dh), q_scaled)
    np.testing.assert_allclose(scaled_jacobian(geometric_jacobian(dh, q), dh.prismatic, s), J_direct, atol=1e-12)
    # scaled table: largest |a|, |d| is exactly 1
    assert scaled_table(dh).length_scale() == pytest.approx(1.0)


def test_manipulability_is_sqrt_det_and_unit_free():
    arm = ARMS["rmms_7dof"]
    q = np.radians([10, 40, -20, 60, 15, -30, 5])
    J = scaled_jacobian(geometric_jacobian(arm.dh, q), arm.dh.prismatic, arm.dh.length_scale())
    assert manipulability(arm.dh, q) == pytest.approx(np.sqrt(np.linalg.det(J @ J.T)), rel=1e-10)
    # planar arm, planar task: ω = |det J| = a1 a2 |sin q2| on the scaled arm (a1 = a2 = 1 after scaling)
    planar = ARMS["planar_3dof"]
    for q2 in (0.3, 1.0, 2.0):
        assert manipulability(planar.dh, np.array([0.2, q2, -0.4]), "planar") == pytest.approx(abs(np.sin(q2)), rel=1e-10)
    # stretched planar arm is singular
    assert manipulability(planar.dh, np.zeros(3), "planar") < 1e-12


def test_parse_task():
    assert parse_task("full") == (0, 1, 2, 3, 4, 5)
    assert parse_task("position") == (0, 1, 2)
    assert parse_task("planar") == (0, 1, 5)
    assert parse_task("xyz+yaw") == (0, 1, 2, 5)
    assert parse_task("xy + rz") == (0, 1, 5)
    with pytest.raises(RmmsInputError, match=r"^task: unknown task part 'foo'"):
        parse_task("xyz+foo")
    with pytest.raises(RmmsInputError, match=r"^task: .*empty"):
        parse_task("  ")
