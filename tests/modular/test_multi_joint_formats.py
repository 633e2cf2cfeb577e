"""Modules with several joints in URDF and HRDF export (issue 25): a URDF joint and an HRDF joint for each of their joints.

URDF: the written file is read by yourdfpy (an independent URDF library): one actuated joint per joint,
its FK equal to the modular FK of tests/modular/test_multi_joint.py's own model; rmms reads it back with
the same gravity torques (the bodies were carried). HRDF: a HEBI actuator stays one ``actuator`` element
of one joint, a module of several joints becomes a ``joint`` element per joint; read back, the arm has the
FK of the test's model and the same gravity torques.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmms_cli.arm.model import load_arm
from rmms_cli.formats.hrdf import assembly_elements, assembly_to_hrdf
from rmms_cli.formats.load import load_assembly
from rmms_cli.formats.urdf import assembly_to_urdf, load_urdf_assembly
from rmms_cli.kinematics.fk import fk
from rmms_cli.modular.assembly import modular_fk
from tests.conftest import REPO
from tests.modular.test_multi_joint import _SETTINGS, Arm, _pose_error, arms

yourdfpy = pytest.importorskip("yourdfpy")


@settings(max_examples=25, **_SETTINGS)
@given(arm=arms(), seed=st.integers(0, 2**32 - 1))
def test_urdf_export_has_a_joint_per_joint_and_the_modular_fk(arm: Arm, seed: int) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        directory = Path(tmp)
        source = load_arm(str(arm.write(directory)))
        urdf = directory / "arm.urdf"
        urdf.write_text(assembly_to_urdf(source.assembly), encoding="utf-8")
        robot = yourdfpy.URDF.load(str(urdf), load_meshes=False, build_collision_scene_graph=False, load_collision_meshes=False)
        back = load_arm(str(urdf))
    assert len(robot.actuated_joint_names) == arm.dof
    names = back.assembly.chain().joint_names  # the joints in chain order, as rmms reads the path
    assert sorted(names) == sorted(robot.actuated_joint_names)
    rng = np.random.default_rng(seed)
    scale = back.assembly.chain().length_scale()
    for _ in range(3):
        q = arm.q(rng)
        robot.update_cfg(dict(zip(names, q)))
        assert _pose_error(robot.get_transform("tool0", "world"), arm.fk(q), scale) < 1e-9
        np.testing.assert_allclose(back.torque(q), source.torque(q), atol=1e-9)


def _hebi_arm(tmp: Path) -> Path:
    """A HEBI kit with a module of two joints (typed like an actuator) between its X-series actuators."""
    path = tmp / "hebi_pb.yaml"
    path.write_text(f"""\
name: hebi_pb
catalog: {REPO / "modules_db" / "hebi.yaml"}
modules:
  pb:
    kind: joint
    interfaces: {{in: X-AH-A, out: X-AO-A}}
    joints:
      - {{joint: revolute, Jo: "Trans(0, 0, 0.05)", mass: 0.4, com: [0, 0, 0.02], effort: 10}}
      - {{joint: revolute, Jo: "Rot(x, -90)", mass: 0.3, com: [0, 0.01, 0], effort: 10}}
    Ju: "Rot(x, 90) Trans(0, 0, 0.04)"
    distal: {{mass: 0.1, com: [0, 0, 0.01]}}
sequence:
  - X8-9
  - X5HeavyRightOutside
  - X8-16
  - {{module: X5_link, params: {{extension: 0.4, twist: 180}}}}
  - pb
  - {{module: X5_link, params: {{extension: 0.3, twist: 180}}}}
  - X5-4
""", encoding="utf-8")
    return path


def test_hrdf_keeps_hebi_actuators_and_writes_a_joint_per_joint_of_the_module(tmp_path):
    source = load_arm(str(_hebi_arm(tmp_path)))
    elements = assembly_elements(source.assembly)
    tags = [(tag, attrs.get("type")) for tag, attrs, _ in elements]
    assert [t for t in tags if t[0] == "actuator"] == [("actuator", "X8-9"), ("actuator", "X8-16"), ("actuator", "X5-4")]
    assert [t for t in tags if t[0] == "joint"] == [("joint", None), ("joint", None)]  # the two joints of pb
    hrdf = tmp_path / "arm.hrdf"
    hrdf.write_text(assembly_to_hrdf(source.assembly), encoding="utf-8")
    back = load_arm(str(hrdf))
    assert back.dh.n_joints == source.dh.n_joints == 5
    Q = np.array([np.random.default_rng(k).uniform(-np.pi, np.pi, 5) for k in range(10)])
    np.testing.assert_allclose(fk(back.dh, Q), modular_fk(source.assembly.chain(), Q), atol=1e-12)
    np.testing.assert_allclose(back.torque(Q), source.torque(Q), atol=1e-9)


@settings(max_examples=20, **_SETTINGS)
@given(arm=arms(), seed=st.integers(0, 2**32 - 1))
def test_hrdf_export_of_random_modules_reads_back_with_the_modular_fk(arm: Arm, seed: int) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        directory = Path(tmp)
        source = load_assembly(arm.write(directory))
        hrdf = directory / "arm.hrdf"
        hrdf.write_text(assembly_to_hrdf(source), encoding="utf-8")
        back = load_arm(str(hrdf))
        whole = load_arm(str(directory / "arm.yaml"))
    assert back.dh.n_joints == arm.dof
    rng = np.random.default_rng(seed)
    q = arm.q(rng)
    assert _pose_error(modular_fk(back.assembly.chain(), q), arm.fk(q), back.assembly.chain().length_scale()) < 1e-9
    np.testing.assert_allclose(back.torque(q), whole.torque(q), atol=1e-9)


def test_the_shipped_example_exports_to_urdf_with_six_joints(tmp_path):
    source = load_assembly(REPO / "examples" / "powerball_arm.yaml")
    path = tmp_path / "arm.urdf"
    path.write_text(assembly_to_urdf(source), encoding="utf-8")
    back = load_urdf_assembly(path)
    assert back.chain().n_joints == 6
    assert back.chain().joint_names == tuple(f"m{k}_powerball.{j}" for k in (1, 3, 5) for j in (1, 2))  # numbered by module: a module of two joints is one
