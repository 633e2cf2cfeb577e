"""The catalog form of a module with several joints (issue 25): what it reads into, and its one-line errors (exit 2).

The frames are checked against the definition of docs/catalog.md written out by hand here: the module's
transform is Jo_1 Z(q_1) Jo_2 Z(q_2) ... Ju, every body in the frame its joint's Jo starts from.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from rmms_cli.errors import RmmsInputError
from rmms_cli.formats.yaml_schema import load_catalog, read_catalog
from rmms_cli.modular.assembly import JointModule, LinkModule
from rmms_cli.modular.multijoint import MAX_MODULE_JOINTS, MultiJointModule, module_sequence
from rmms_cli.spatial import se3
from tests.conftest import REPO, run_cli

EXAMPLE = REPO / "examples" / "powerball.yaml"

POWERBALL = """\
units: {length: mm, angle: deg}
modules:
  tube: {kind: link, L: "Trans(0, 0, 300)", mass: 0.6}
  pb:
    kind: joint
    interfaces: {in: F, out: F}
    joints:
      - joint: revolute
        Jo: "Trans(0, 0, 90)"
        limits: [-170, 170]
        effort: 176
        velocity: 72
        mass: 1.1
        com: [0, 0, 50]
        inertia: [0.003, 0.003, 0.002, 0, 0, 0]
      - joint: prismatic
        name: slide
        Jo: "Rot(x, -90) Trans(0, 10, 0)"
        limits: [0, 200]
        mass: 0.7
        com: [0, 0, 30]
    Ju: "Rot(x, 90) Trans(0, 0, 70)"
    distal: {mass: 0.25, com: [0, -50, 0]}
mates: {F: [F]}
"""


def _write(tmp_path: Path, text: str, name: str = "cat.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_the_form_reads_into_its_joints_in_si(tmp_path):
    pb = load_catalog(_write(tmp_path, POWERBALL))["pb"]
    assert isinstance(pb, MultiJointModule) and pb.dof == 2 and pb.kind == "joint"
    j1, j2 = pb.joints
    assert (j1.name, j2.name) == ("pb.1", "slide")
    assert (j1.joint, j2.joint) == ("revolute", "prismatic")
    np.testing.assert_allclose(j1.limits, np.radians([-170, 170]))
    np.testing.assert_allclose(j2.limits, [0.0, 0.2])
    assert j1.effort == 176 and j2.effort is None
    np.testing.assert_allclose(j1.velocity, np.radians(72))
    np.testing.assert_allclose(j1.inertial.com, [0, 0, 0.05])
    np.testing.assert_allclose(j2.inertial.com, [0, 0, 0.03])
    np.testing.assert_allclose(pb.distal.com, [0, -0.05, 0])
    assert pb.mass == pytest.approx(1.1 + 0.7 + 0.25)
    assert pb.interfaces is not None and (pb.interfaces.input, pb.interfaces.output) == ("F", "F")
    # the frames of docs/catalog.md, written out: Jo_1 Z(q1) Jo_2 Z(q2) Ju
    q1, q2 = 0.4, 0.05
    Z2 = np.eye(4)
    Z2[2, 3] = q2
    expected = se3.trans(0, 0, 0.09) @ se3.rot("z", q1) @ se3.rot("x", -np.pi / 2) @ se3.trans(0, 0.01, 0) @ Z2 @ se3.rot("x", np.pi / 2) @ se3.trans(0, 0, 0.07)
    np.testing.assert_allclose(pb.transform(np.array([q1, q2])), expected, atol=1e-15)


def test_the_parts_carry_the_bodies_in_their_frames(tmp_path):
    pb = load_catalog(_write(tmp_path, POWERBALL))["pb"]
    parts = pb.parts
    assert [type(p) for p in parts] == [JointModule, JointModule, LinkModule]  # a distal body: a link L = Ju after the last joint
    np.testing.assert_array_equal(parts[0].Ju, np.eye(4))
    np.testing.assert_array_equal(parts[1].Ju, np.eye(4))
    np.testing.assert_allclose(parts[2].L, pb.Ju)
    assert parts[2].inertial is pb.distal


def test_without_a_distal_body_the_last_joint_takes_ju(tmp_path):
    text = POWERBALL.replace("    distal: {mass: 0.25, com: [0, -50, 0]}\n", "")
    pb = load_catalog(_write(tmp_path, text))["pb"]
    assert [type(p) for p in pb.parts] == [JointModule, JointModule]
    np.testing.assert_allclose(pb.parts[-1].Ju, pb.Ju)


def test_one_joint_in_the_list_is_the_one_joint_module(tmp_path):
    text = """\
modules:
  a: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.05) Rot(x, -90)", Ju: "Trans(0, -0.04, 0.08) Rot(x, 90)", limits: [-170, 170], mass: 1.3, com: [0, 0.03, 0.05]}
  b:
    kind: joint
    joints: [{joint: revolute, Jo: "Trans(0, 0, 0.05) Rot(x, -90)", limits: [-170, 170], mass: 1.3, com: [0, 0.03, 0.05]}]
    Ju: "Trans(0, -0.04, 0.08) Rot(x, 90)"
"""
    mods = load_catalog(_write(tmp_path, text))
    (part,) = mods["b"].parts
    a = mods["a"]
    np.testing.assert_array_equal(part.Jo, a.Jo)
    np.testing.assert_array_equal(part.Ju, a.Ju)
    assert part.limits == a.limits and part.mass == a.mass
    np.testing.assert_array_equal(part.inertial.com, a.inertial.com)


def test_the_shipped_example_reads():
    pb = read_catalog(EXAMPLE).modules["powerball"]
    assert isinstance(pb, MultiJointModule) and pb.dof == 2


def _joints(n: int) -> str:
    return "[" + ", ".join('{joint: revolute, Jo: "Trans(0, 0, 0.1)"}' for _ in range(n)) + "]"


# (the module's mapping, the message after "modules.pb" in one line)
BAD = [
    (f'kind: joint\n    joints: {_joints(1)}\n    Ju: I\n    limits: [-1, 1]',
     r"\.limits \(line \d+\): 'limits' belongs to each entry of 'joints' in a module with several joints"),
    (f'kind: joint\n    joints: {_joints(1)}\n    Ju: I\n    mass: 1',
     r"\.mass \(line \d+\): 'mass' belongs to each entry of 'joints'"),
    (f'kind: joint\n    joints: {_joints(1)}\n    Ju: I\n    params: {{a: 1}}', r"\.params \(line \d+\): a module with 'joints' takes no params"),
    (f'kind: joint\n    joints: {_joints(1)}\n    Ju: I\n    colour: red', r"\.colour \(line \d+\): unknown key 'colour'; allowed: Ju, description, distal, interfaces, joints, kind"),
    ('kind: joint\n    joints: []\n    Ju: I', rf"\.joints \(line \d+\): expected a list of 1 to {MAX_MODULE_JOINTS} joints, got list \[\]"),
    (f'kind: joint\n    joints: {_joints(MAX_MODULE_JOINTS + 1)}\n    Ju: I', rf"\.joints \(line \d+\): expected a list of 1 to {MAX_MODULE_JOINTS} joints"),
    ('kind: joint\n    joints: {joint: revolute}\n    Ju: I', r"\.joints \(line \d+\): expected a list of 1 to 8 joints, got dict"),
    ('kind: joint\n    joints: [3]\n    Ju: I', r"\.joints\[0\] \(line \d+\): expected a mapping \(one joint: .*\), got int 3"),
    (f'kind: joint\n    joints: {_joints(1)}', r"\.Ju \(line \d+\): missing required field \(the frame of the last joint -> upper connector\)"),
    ('kind: joint\n    joints: [{joint: revolute}]\n    Ju: I', r"\.joints\[0\]\.Jo \(line \d+\): missing required field \(lower connector -> joint origin\)"),
    ('kind: joint\n    joints: [{joint: hinge, Jo: I}]\n    Ju: I', r"\.joints\[0\]\.joint \(line \d+\): expected 'revolute' or 'prismatic', got str 'hinge'"),
    ('kind: joint\n    joints: [{joint: prismatic, Jo: I}]\n    Ju: I', r"\.joints\[0\]\.limits \(line \d+\): missing required field \(a prismatic joint needs \[lower, upper\] limits"),
    ('kind: joint\n    joints: [{joint: revolute, Jo: I, Ju: I}]\n    Ju: I', r"\.joints\[0\]\.Ju \(line \d+\): unknown key 'Ju'"),
    ('kind: joint\n    joints: [{joint: revolute, Jo: I, effort: -3}]\n    Ju: I', r"\.joints\[0\]\.effort \(line \d+\): expected an effort limit > 0"),
    ('kind: joint\n    joints: [{joint: revolute, Jo: I, velocity: 1e8}]\n    Ju: I', r"\.joints\[0\]\.velocity \(line \d+\): expected a velocity limit > 0"),
    ('kind: joint\n    joints: [{joint: revolute, Jo: I, mass: 1e9}]\n    Ju: I', r"\.joints\[0\]\.mass \(line \d+\): expected a mass from 0 to 10000 kg"),
    ('kind: joint\n    joints: [{joint: revolute, Jo: I, com: [0, 0, 1]}]\n    Ju: I', r"\.joints\[0\]\.com \(line \d+\): a centre of mass needs the module's mass"),
    ('kind: joint\n    joints: [{joint: revolute, Jo: I, mass: 1}, {joint: revolute, Jo: I}]\n    Ju: I',
     r"\.joints\[1\] \(line \d+\): give 'mass' for every joint of the module or for none \(joints\[0\] has one\)"),
    (f'kind: joint\n    joints: {_joints(1)}\n    Ju: I\n    distal: {{com: [0, 0, 1]}}', r"\.distal\.mass \(line \d+\): missing required field"),
    (f'kind: joint\n    joints: {_joints(1)}\n    Ju: I\n    distal: {{mass: 1}}', r"\.distal \(line \d+\): a distal body needs the bodies of the joints"),
    ('kind: joint\n    joints: [{joint: revolute, Jo: I, mass: 1}]\n    Ju: I\n    distal: {mass: 1, effort: 3}', r"\.distal\.effort \(line \d+\): unknown key 'effort'"),
    ('kind: joint\n    joints: [{joint: revolute, Jo: I, name: x}, {joint: revolute, Jo: I, name: x}]\n    Ju: I',
     r"\.joints\[1\]\.name \(line \d+\): joint name 'x' is used twice in module 'pb'"),
    ('kind: joint\n    joints: [{joint: revolute, Jo: I, name: ' + "n" * 201 + '}]\n    Ju: I', r"\.joints\[0\]\.name \(line \d+\): a joint name has at most 200 characters"),
    ('kind: joint\n    joints: [{joint: revolute, Jo: "Rot(q, 3)"}]\n    Ju: I', r"\.joints\[0\]\.Jo"),
    ('kind: joint\n    joints: [{joint: revolute, Jo: I}]\n    Ju: {matrix: [[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}', r"\.Ju \(line \d+\)"),
]


@pytest.mark.parametrize(("spec", "message"), BAD, ids=range(len(BAD)))
def test_each_mistake_is_one_line_naming_the_key(tmp_path, spec, message):
    path = _write(tmp_path, f"modules:\n  pb:\n    {spec}\n")
    with pytest.raises(RmmsInputError) as info:
        load_catalog(path)
    text = str(info.value)
    assert "\n" not in text
    assert re.search(r"modules\.pb" + message, text), text


def test_a_bad_catalog_is_exit_2_on_the_command_line(tmp_path):
    _write(tmp_path, f"modules:\n  pb:\n    kind: joint\n    joints: {_joints(2)}\n    Ju: I\n    velocity: 3\n")
    arm = _write(tmp_path, "catalog: cat.yaml\nsequence: [pb]\n", "arm.yaml")
    result = run_cli("dh", arm)
    assert result.exit_code == 2
    lines = (result.stdout + result.stderr).strip().splitlines()
    assert len(lines) == 1 and "modules.pb.velocity (line 6): 'velocity' belongs to each entry of 'joints'" in lines[0]


def test_an_assembly_counts_the_module_once_and_its_joints_each(tmp_path):
    _write(tmp_path, POWERBALL)
    arm = _write(tmp_path, "catalog: cat.yaml\nsequence: [pb, tube, {module: pb, sigma: 90}]\n", "arm.yaml")
    from rmms_cli.formats.load import load_assembly

    assembly = load_assembly(arm)
    assert [(m.name, s) for m, s in module_sequence(assembly)] == [("pb", 0.0), ("tube", 0.0), ("pb", pytest.approx(np.pi / 2))]
    assert len(assembly.stages) == 7 and len(assembly.joints) == 4
    assert assembly.chain().joint_names == ("pb.1", "slide", "pb.1", "slide")


def test_a_module_that_does_not_mate_is_named_as_the_module(tmp_path):
    text = POWERBALL.replace("mates: {F: [F]}", "mates: {F: [F], G: [G]}").replace("tube: {kind: link,", "tube: {kind: link, interfaces: {in: G, out: G},")
    _write(tmp_path, text)
    arm = _write(tmp_path, "catalog: cat.yaml\nsequence: [pb, tube]\n", "arm.yaml")
    result = run_cli("dh", arm)
    assert result.exit_code == 2
    assert "sequence[1] (module 2, line 2): module 2 (tube, input G) cannot follow module 1 (pb, output F)" in (result.stdout + result.stderr)


def test_an_assembly_of_parts_pickles_and_replaces_as_itself(tmp_path):
    import dataclasses
    import pickle

    from rmms_cli.modular.assembly import Assembly, Stage, modular_fk

    pb = load_catalog(_write(tmp_path, POWERBALL))["pb"]
    assembly = Assembly(name="a", stages=(Stage(pb, 0.5), Stage(pb)))  # a library user gives the module, the assembly holds its parts
    assert len(assembly.stages) == 6 and [s.part for s in assembly.stages] == [0, 1, 2, 0, 1, 2]
    assert assembly.stages[0].sigma == 0.5 and assembly.stages[1].sigma == 0.0
    q = np.array([0.3, 0.1, -0.7, 0.05])
    again = pickle.loads(pickle.dumps(assembly))
    moved = dataclasses.replace(assembly, base=se3.trans(0, 0, 1))
    assert [(m.name, s) for m, s in module_sequence(again)] == [("pb", 0.5), ("pb", 0.0)]
    assert len(moved.stages) == 6 and len(module_sequence(moved)) == 2
    np.testing.assert_array_equal(modular_fk(again.chain(), q), modular_fk(assembly.chain(), q))
    np.testing.assert_allclose(modular_fk(moved.chain(), q), se3.trans(0, 0, 1) @ modular_fk(assembly.chain(), q), atol=1e-15)
    np.testing.assert_allclose(modular_fk(assembly.chain(), q)[:3, :3], (se3.rot("z", 0.5) @ pb.transform(q[:2]) @ pb.transform(q[2:]))[:3, :3], atol=1e-15)


def test_dynamics_names_a_massless_module_of_several_joints_by_its_sequence(tmp_path):
    from rmms_cli.arm.model import load_arm

    text = POWERBALL.replace("        mass: 1.1\n", "").replace("        mass: 0.7\n", "").replace("        com: [0, 0, 50]\n", "")
    text = text.replace("        com: [0, 0, 30]\n", "").replace("        inertia: [0.003, 0.003, 0.002, 0, 0, 0]\n", "")
    text = text.replace("    distal: {mass: 0.25, com: [0, -50, 0]}\n", "")
    _write(tmp_path, text)
    arm = load_arm(str(_write(tmp_path, "catalog: cat.yaml\nsequence: [tube, pb, tube, pb]\n", "arm.yaml")))
    with pytest.raises(RmmsInputError, match=r"module 'pb' \(stage 2\) has no mass"):
        arm.torque(np.zeros(4))
