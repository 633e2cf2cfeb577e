"""``rmms_cli.load`` and the :class:`~rmms_cli.arm.Arm` methods, each checked by an independent computation:
the modular chain product for poses, finite differences for the Jacobian, and the modular FK for every IK answer."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import rmms_cli
from rmms_cli.errors import RmmsInputError
from rmms_cli.modular.assembly import modular_fk
from tests.support import random_q

REPO = Path(__file__).resolve().parents[2]
CONFIGS = REPO / "configs"
ARMS = {name: rmms_cli.load(str(CONFIGS / name)) for name in ("rmms_6dof.yaml", "rmms_7dof.yaml", "cylindrical_rppr.yaml")}


@pytest.mark.parametrize("name", sorted(ARMS))
@given(seed=st.integers(0, 2**32 - 1))
@settings(max_examples=20, deadline=None)
def test_fk_is_the_modular_chain_product(name, seed):
    arm = ARMS[name]
    q = random_q(arm, seed=seed, inner=0.9)
    assert np.allclose(arm.fk(q), modular_fk(arm.chain, q), atol=1e-12)
    Q = random_q(arm, 5, seed, inner=0.9)
    assert arm.fk(Q).shape == (5, 4, 4)
    assert np.allclose(arm.fk(Q), modular_fk(arm.chain, Q), atol=1e-12)


@pytest.mark.parametrize("name", sorted(ARMS))
@given(seed=st.integers(0, 2**32 - 1))
@settings(max_examples=15, deadline=None)
def test_jacobian_equals_finite_differences_of_fk(name, seed):
    arm = ARMS[name]
    q = random_q(arm, seed=seed, inner=0.9)
    J = arm.jacobian(q)
    h = 1e-6
    T = arm.fk(q)
    for j in range(arm.n):
        dq = np.zeros(arm.n)
        dq[j] = h
        Tp, Tm = arm.fk(q + dq), arm.fk(q - dq)
        v = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
        dR = (Tp[:3, :3] - Tm[:3, :3]) / (2 * h) @ T[:3, :3].T  # [ω]×
        w = np.array([dR[2, 1], dR[0, 2], dR[1, 0]])
        assert np.allclose(J[:3, j], v, atol=1e-7)
        assert np.allclose(J[3:, j], w, atol=1e-7)


@given(seed=st.integers(0, 2**32 - 1))
@settings(max_examples=20, deadline=None)
def test_ik_auto_takes_the_closed_form_and_every_answer_is_on_the_target(seed):
    arm = ARMS["rmms_6dof.yaml"]
    T = modular_fk(arm.chain, random_q(arm, seed=seed, inner=0.9))
    result = arm.ik(T)
    assert result.method == "analytic" and result.converged
    assert np.allclose(modular_fk(arm.chain, result.q), T, atol=1e-9)
    every = arm.ik_all(T)
    assert 1 <= len(every) <= 8
    lo, hi = arm.chain.limits[:, 0], arm.chain.limits[:, 1]
    for r in every:
        assert r.converged and r.method == "analytic"
        assert np.all(r.q >= lo - 1e-12) and np.all(r.q <= hi + 1e-12)
        assert np.allclose(modular_fk(arm.chain, r.q), T, atol=1e-9)
    # distinct branches, nearest to home first
    d = [float(np.sum(r.q**2)) for r in every]
    assert d == sorted(d)
    assert np.allclose(every[0].q, result.q)


def test_ik_on_a_redundant_arm_is_numeric_and_a_batch_gives_one_result_per_target():
    arm = ARMS["rmms_7dof.yaml"]
    Q = random_q(arm, 4, 7, inner=0.9)
    T = arm.fk(Q)
    results = arm.ik(T, q0=Q + 0.05)
    assert len(results) == 4
    for r, Tb in zip(results, T):
        assert r.method == "sr" and r.converged
        assert np.allclose(modular_fk(arm.chain, r.q), Tb, atol=1e-6)
    assert arm.ik(T[0], method="pinv").method == "pinv"
    # a numeric option chooses the numeric method, as on the command line
    assert ARMS["rmms_6dof.yaml"].ik(ARMS["rmms_6dof.yaml"].fk(np.zeros(6) + 0.3), eps=1e-9).method == "sr"


def test_library_and_command_line_defaults_agree():
    from click.testing import CliRunner

    from rmms_cli.cli import main

    out = CliRunner().invoke(main, ["ik", str(CONFIGS / "rmms_6dof.yaml"), "--target", "0.5 0.1 0.4 180 0 0", "--json"])
    import json

    cli = json.loads(out.stdout)
    from rmms_cli.spatial import se3

    T = se3.pose_from_xyz_rpy(np.array([0.5, 0.1, 0.4]), np.radians([180.0, 0.0, 0.0]))
    lib = ARMS["rmms_6dof.yaml"].ik(T)
    assert cli["method"] == lib.method == "analytic"
    assert np.allclose(cli["q"], lib.q, atol=1e-12)


def test_errors_name_the_library_arguments():
    with pytest.raises(RmmsInputError, match="base and tip apply to URDF"):
        rmms_cli.load(str(CONFIGS / "rmms_6dof.yaml"), tip="tool0")
    with pytest.raises(RmmsInputError, match="method"):
        ARMS["rmms_6dof.yaml"].ik(np.eye(4), method="newton")
    with pytest.raises(RmmsInputError, match="not available"):
        ARMS["rmms_7dof.yaml"].ik_all(np.eye(4))
    with pytest.raises(RmmsInputError, match="rigid"):
        rmms_cli.load(str(CONFIGS / "rmms_6dof.yaml"), tool=np.diag([2.0, 1, 1, 1]))


def test_urdf_chain_ends_and_a_tool_override():
    arm = rmms_cli.load(str(CONFIGS / "ur5.urdf"), base="base_link", tip="tool0")
    assert arm.n == 6
    q = random_q(arm, seed=3, inner=0.9)
    longer = arm.with_tool("Trans(0, 0, 0.1)")
    T, T2 = arm.fk(q), longer.fk(q)
    assert np.allclose(T2[:3, 3], T[:3, 3] + 0.1 * T[:3, 2], atol=1e-12)
    assert np.allclose(rmms_cli.load(str(CONFIGS / "ur5.urdf"), base="base_link", tip="tool0", tool=np.eye(4)).fk(q), modular_fk(arm.chain, q) @ np.linalg.inv(arm.assembly.tool), atol=1e-12)
