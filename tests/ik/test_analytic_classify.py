"""Classification: arms built to be in each family are found in it; arms skewed by 1e-3 rad are in none."""

from __future__ import annotations

import numpy as np
import pytest

from rmms_cli.arm import load_arm
from rmms_cli.ik.analytic import classify, family, lockable_joints, summary_line
from rmms_cli.ik.analytic.model import ScrewChain
from rmms_cli.kinematics.fk import fk
from rmms_cli.modular.assembly import modular_fk
from tests.conftest import CONFIGS, DATA, REPO
from tests.ik.analytic_arms import FAMILIES, arm, skew_arm

SEEDS = range(6)


@pytest.mark.parametrize("name", FAMILIES)
@pytest.mark.parametrize("seed", SEEDS)
def test_arm_built_in_a_family_is_classified_in_it(name, seed):
    dh, chain = arm(name, seed)
    q = np.random.default_rng(seed).uniform(-1, 1, (5, 6))
    assert np.abs(fk(dh, q) - modular_fk(chain, q)).max() < 1e-12  # the arm is what the builder meant
    assert family(dh) == name


@pytest.mark.parametrize("name", FAMILIES)
@pytest.mark.parametrize("seed", SEEDS)
def test_arm_skewed_by_a_milliradian_is_in_no_family(name, seed):
    dh, _ = skew_arm(name, seed, 1e-3)
    c = classify(dh)
    assert c.decomposition is None and c.name is None
    assert c.reason == "no three axes meet or are parallel"


@pytest.mark.parametrize(
    ("config", "options", "expected"),
    [
        (CONFIGS / "rmms_6dof.yaml", {}, "spherical_456+parallel_23"),
        (CONFIGS / "ur5.urdf", {"urdf_base": "base_link", "urdf_tip": "tool0"}, "parallel_234+intersecting_56"),
        (REPO / "benchmarks" / "arms" / "puma560.yaml", {}, "spherical_456+parallel_23"),
        (REPO / "benchmarks" / "arms" / "ur5.yaml", {}, "parallel_234+intersecting_56"),
        (DATA / "kuka_kr16_2.urdf", {"urdf_tip": "tool0"}, "spherical_456+parallel_23"),
        (DATA / "stanford_arm.yaml", {}, "spherical_456+intersecting_12+prismatic_3"),
        (CONFIGS / "rmms_7dof.yaml", {}, None),
        (CONFIGS / "fig3_3dof.yaml", {}, None),
        (CONFIGS / "cylindrical_rppr.yaml", {}, None),
        (REPO / "benchmarks" / "arms" / "panda.yaml", {}, None),
    ],
    ids=lambda v: getattr(v, "stem", None) or str(v),
)
def test_shipped_and_test_arms(config, options, expected):
    assert family(load_arm(str(config), **options).dh) == expected


def test_reasons_and_the_dh_line():
    six = load_arm(str(CONFIGS / "rmms_6dof.yaml")).dh
    assert summary_line(six) == "analytic IK: spherical wrist (axes 4-6 meet), axes 2 and 3 parallel; up to 8 solutions"
    three = load_arm(str(CONFIGS / "fig3_3dof.yaml")).dh
    assert summary_line(three) == "analytic IK: not available (3 joints; the closed forms are for 6 joints); numeric only"
    skewed, _ = skew_arm("spherical_456+parallel_23", 0)
    assert summary_line(skewed) == "analytic IK: not available (no three axes meet or are parallel); numeric only"
    # a spherical wrist whose first three axes are general
    dh, _ = arm("spherical_456+parallel_23", 1)
    general, _ = skew_arm("spherical_456+parallel_23", 1)
    c = classify(dh)
    assert c.max_solutions == 8 and "spherical wrist" in c.description


def test_seven_joints_with_a_locked_joint():
    seven = load_arm(str(CONFIGS / "rmms_7dof.yaml")).dh
    assert classify(seven).reason.startswith("7 joints: lock one with --fix")
    # an S-R-S arm: any joint but the elbow (locked, the wrist centre keeps its distance from the shoulder)
    assert lockable_joints(seven) == [0, 1, 2, 4, 5, 6]
    assert family(seven, (2, 0.4)) == "spherical_567+intersecting_12"
    assert family(seven, (0, -1.0)) == "spherical_567+intersecting_23"
    assert classify(seven, (3, 0.5)).reason.startswith("the arm cannot move its tool in all 6 directions")
    assert "--fix J=VALUE, J = 1, 2, 3, 5, 6 or 7" in summary_line(seven)
    panda = load_arm(str(REPO / "benchmarks" / "arms" / "panda.yaml")).dh
    # shoulder axes 1-3 meet; with joint 4, 6 or 7 locked two of the remaining wrist axes meet
    assert lockable_joints(panda) == [3, 5, 6]
    assert family(panda, (3, -1.0)) == "spherical_123+intersecting_56"
    assert family(panda, (5, 1.0)) == "spherical_123+intersecting_57"
    assert family(panda, (1, 0.5)) is None
    assert "J = 4, 6 or 7" in summary_line(panda)


def test_screw_chain_is_the_dh_table_reversed_and_locked():
    dh = load_arm(str(CONFIGS / "rmms_7dof.yaml")).dh
    c = ScrewChain.from_dh(dh)
    q = np.random.default_rng(3).uniform(-2, 2, 7)
    T = fk(dh, q)
    assert np.abs(c.fk(q) - T).max() < 1e-14
    assert np.abs(c.reversed().fk(q[::-1]) - np.linalg.inv(T)).max() < 1e-13
    locked = c.locked(3, q[3])
    assert np.abs(locked.fk(np.delete(q, 3)) - T).max() < 1e-14
    assert locked.joints == (0, 1, 2, 4, 5, 6)
