"""URDF import and export (issue 4): FK against an independent URDF library, round trips, error cases."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from rmms_cli.dh.generation import generate_dh
from rmms_cli.errors import RmmsInputError
from rmms_cli.formats.load import load_assembly
from rmms_cli.formats.urdf import (
    assembly_to_urdf,
    assembly_to_yaml,
    fmt_float,
    load_urdf_assembly,
    parse_urdf,
    rotation_z_to,
    transform_to_spec,
)
from rmms_cli.kinematics.fk import fk
from rmms_cli.modular.assembly import JointModule, LinkModule, modular_fk
from rmms_cli.spatial import se3
from rmms_cli.spatial.notation import parse_transform
from tests.conftest import CONFIGS, DATA, assembly_files, run_cli
from tests.support import random_q

yourdfpy = pytest.importorskip("yourdfpy")

SHIPPED_YAML = assembly_files(CONFIGS)
#: (file, base, tip) of the hand-written URDFs that import.
IMPORTABLE = [
    ("mixed_chain.urdf", None, None),
    ("ur5.urdf", "base_link", "tool0"),
    ("ur5.urdf", "base_link", "ee_link"),
    ("ur5.urdf", "world", "wrist_2_link"),
    ("branching.urdf", None, "palm"),
    ("branching.urdf", "a1", "camera"),
    ("xacro_expanded.urdf", None, None),
]


def _load_ref(path: Path):
    return yourdfpy.URDF.load(str(path), load_meshes=False, build_collision_scene_graph=False, load_collision_meshes=False)


def _ref_fk(robot, joint_names, q, base, tip) -> np.ndarray:
    """world_T_tip from yourdfpy at q (joints not on the path at 0)."""
    cfg = dict.fromkeys(robot.actuated_joint_names, 0.0)
    cfg.update(zip(joint_names, q))
    robot.update_cfg(cfg)
    return robot.get_transform(tip, base)


def _wrap(x):
    return (np.asarray(x) + math.pi) % (2 * math.pi) - math.pi


def _assert_same_dh(a, b, tol=1e-9):
    assert np.array_equal(a.prismatic, b.prismatic)
    # revolute theta offsets and alpha are angles: compare modulo 2 pi
    assert np.allclose(_wrap(a.theta - b.theta), 0.0, atol=tol)
    assert np.allclose(_wrap(a.alpha - b.alpha), 0.0, atol=tol)
    assert np.allclose(a.d, b.d, atol=tol)
    assert np.allclose(a.a, b.a, atol=tol)
    assert np.allclose(a.base, b.base, atol=tol)
    assert np.allclose(a.tool, b.tool, atol=tol)
    assert np.array_equal(np.isfinite(a.limits), np.isfinite(b.limits))
    fin = np.isfinite(a.limits)
    assert np.allclose(a.limits[fin], b.limits[fin], atol=1e-12)


# ------------------------------------------------------------------------------------------------
# Import: FK equals yourdfpy's


@pytest.mark.parametrize("name,base,tip", IMPORTABLE)
def test_imported_fk_equals_yourdfpy(name, base, tip):
    path = DATA / name
    asm = load_urdf_assembly(path, base_link=base, tip_link=tip)
    chain = asm.chain()
    dh = generate_dh(chain, asm.name)
    ref = _load_ref(path)
    base = base or ref.base_link
    tip = tip or asm.metadata["urdf"]["tip_link"]
    Q = random_q(chain, 150, seed=len(name))
    T_mod = modular_fk(chain, Q)
    T_dh = fk(dh, Q)
    for k, q in enumerate(Q):
        T_ref = _ref_fk(ref, chain.joint_names, q, base, tip)
        np.testing.assert_allclose(T_mod[k], T_ref, atol=1e-12)
        np.testing.assert_allclose(T_dh[k], T_ref, atol=1e-12)


def test_mixed_chain_modules_types_and_limits():
    asm = load_urdf_assembly(DATA / "mixed_chain.urdf")
    kinds = [(s.module.name, type(s.module).__name__, getattr(s.module, "joint", None)) for s in asm.stages]
    assert kinds == [
        ("waist", "JointModule", "revolute"),
        ("flange", "LinkModule", None),
        ("skew", "JointModule", "revolute"),
        ("slide", "JointModule", "prismatic"),
        ("bracket", "LinkModule", None),
        ("plate", "LinkModule", None),
        ("elbow", "JointModule", "revolute"),
        ("spin", "JointModule", "revolute"),
        ("tool_mount", "LinkModule", None),
    ]
    joints = {m.name: m for m in asm.joints}
    assert joints["waist"].limits == (-2.5, 2.5)
    assert joints["slide"].limits == (-0.05, 0.25)  # metres
    assert joints["spin"].limits is None  # continuous


def test_joint_module_reproduces_rotation_about_the_urdf_axis():
    """Jo · Rot(z, q) · Ju = origin · Rot(axis, q) for the skew (non-normalised) axis of the test file."""
    asm = load_urdf_assembly(DATA / "mixed_chain.urdf")
    m = next(s.module for s in asm.stages if s.module.name == "skew")
    origin = se3.pose_from_xyz_rpy([0.05, 0, 0.1], [math.pi / 2, 0, 0])
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    for q in np.linspace(-2, 2, 9):
        K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        R = np.eye(4)
        R[:3, :3] = np.eye(3) + math.sin(q) * K + (1 - math.cos(q)) * K @ K  # Rodrigues, written out here
        np.testing.assert_allclose(m.Jo @ se3.rot("z", q) @ m.Ju, origin @ R, atol=1e-14)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-1, 1), min_size=3, max_size=3).filter(lambda v: np.linalg.norm(v) > 1e-3))
def test_rotation_z_to_takes_z_to_the_axis(v):
    a = np.array(v) / np.linalg.norm(v)
    R = rotation_z_to(a)
    np.testing.assert_allclose(R @ [0, 0, 1], a, atol=1e-14)
    assert se3.rotation_error(R) < 1e-14


@pytest.mark.parametrize("axis", [(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)])
def test_rotation_z_to_is_exact_for_coordinate_axes(axis):
    R = rotation_z_to(np.array(axis, dtype=float))
    assert np.array_equal(R @ [0, 0, 1], np.array(axis, dtype=float))
    assert set(np.abs(R).ravel()) <= {0.0, 1.0}


def test_ur5_matches_published_dh():
    """The hand-written UR5 against the published UR5 DH (d1, a2, a3, d4, d5, d6): FK equal up to the base turn."""
    d = np.array([0.089159, 0, 0, 0.10915, 0.09465, 0.0823])
    a = np.array([0, -0.425, -0.39225, 0, 0, 0])
    alpha = np.array([math.pi / 2, 0, 0, math.pi / 2, -math.pi / 2, 0])
    from rmms_cli.dh.table import dh_matrices

    asm = load_urdf_assembly(DATA / "ur5.urdf", base_link="base_link", tip_link="tool0")
    chain = asm.chain()
    Q = random_q(chain, 50, seed=5)
    A = dh_matrices(Q, d, a, alpha)  # (B, 6, 4, 4)
    T = np.broadcast_to(se3.rot("z", math.pi), (len(Q), 4, 4))  # ROS 'base' is base_link turned by pi
    for i in range(6):
        T = T @ A[:, i]
    np.testing.assert_allclose(modular_fk(chain, Q), T, atol=1e-12)
    # and our generated table has the published lengths (up to the sign of x axes)
    dh = generate_dh(chain, "ur5")
    np.testing.assert_allclose(dh.d, d, atol=1e-12)
    np.testing.assert_allclose(np.abs(dh.a), np.abs(a), atol=1e-12)
    np.testing.assert_allclose(np.abs(dh.alpha), np.abs(alpha), atol=1e-12)
    # footnote 4: the y offsets of shoulder, elbow and wrist 1 -> 2 fold into d4
    assert dh.d[3] == pytest.approx(0.13585 - 0.1197 + 0.093, abs=1e-12)


def test_configs_ur5_is_the_test_copy():
    assert (CONFIGS / "ur5.urdf").read_bytes() == (DATA / "ur5.urdf").read_bytes()


def test_mimic_joint_off_the_path_is_ignored():
    asm = load_urdf_assembly(DATA / "branching.urdf", tip_link="palm")
    assert asm.chain().joint_names == ("j1", "j2", "j3")


def test_dh_command_accepts_urdf_with_base_and_tip():
    res = run_cli("dh", DATA / "ur5.urdf", "--base", "base_link", "--tip", "tool0", "--json")
    assert res.exit_code == 0, res
    obj = yaml.safe_load(res.stdout)
    assert [j["type"] for j in obj["joints"]] == ["revolute"] * 6
    assert obj["joints"][3]["d"] == pytest.approx(0.10915, abs=1e-12)


# ------------------------------------------------------------------------------------------------
# YAML output and round trip


@pytest.mark.parametrize("name,base,tip", IMPORTABLE[:3])
def test_import_urdf_yaml_round_trip(tmp_path, name, base, tip):
    out = tmp_path / "arm.yaml"
    args = ["import-urdf", DATA / name, "-o", out] + (["--base", base] if base else []) + (["--tip", tip] if tip else [])
    res = run_cli(*args)
    assert res.exit_code == 0, res
    assert res.stdout == ""
    assert "wrote" in res.stderr
    text = out.read_text()
    data = yaml.safe_load(text)
    assert "catalog" not in data and isinstance(data["modules"], dict)  # self-contained
    assert data["units"] == {"length": "m", "angle": "deg"}
    loaded = load_assembly(out)
    direct = load_urdf_assembly(DATA / name, base_link=base, tip_link=tip)
    np.testing.assert_allclose(loaded.chain().segments, direct.chain().segments, atol=1e-12)
    ref = _load_ref(DATA / name)
    chain = loaded.chain()
    for q in random_q(chain, 40, seed=3):
        T_ref = _ref_fk(ref, chain.joint_names, q, base or ref.base_link, tip or direct.metadata["urdf"]["tip_link"])
        np.testing.assert_allclose(modular_fk(chain, q), T_ref, atol=1e-12)


def test_import_urdf_prints_yaml_without_output():
    res = run_cli("import-urdf", DATA / "mixed_chain.urdf")
    assert res.exit_code == 0, res
    data = yaml.safe_load(res.stdout)
    assert data["name"] == "mixed_chain"
    assert data["modules"]["elbow"]["Jo"] == "Trans(0, 0.02, 0.08) Rot(x, 90)"  # readable axis-aligned form
    assert data["modules"]["spin"]["limits"] == [-180, 180]  # continuous shown as +-180
    assert set(data["modules"]["skew"]["Jo"]) == {"xyz", "rpy"}  # not axis-aligned


def test_continuous_comes_back_as_plus_minus_180(tmp_path):
    out = tmp_path / "m.yaml"
    assert run_cli("import-urdf", DATA / "mixed_chain.urdf", "-o", out).exit_code == 0
    spin = next(m for m in load_assembly(out).joints if m.name == "spin")
    assert spin.limits == pytest.approx((-math.pi, math.pi), abs=1e-15)


@pytest.mark.parametrize("config", SHIPPED_YAML, ids=lambda p: p.name)
def test_yaml_round_trip_of_shipped_configs(tmp_path, config):
    asm = load_assembly(config)
    out = tmp_path / "again.yaml"
    out.write_text(assembly_to_yaml(asm))
    again = load_assembly(out)
    np.testing.assert_allclose(again.chain().segments, asm.chain().segments, atol=1e-12)
    assert again.chain().joint_names == asm.chain().joint_names
    # a revolute joint without limits (HEBI's actuators turn freely) is written with [-180, 180] deg, as documented
    lim = asm.chain().limits
    expected = np.where(np.isinf(lim), np.sign(lim) * math.pi, lim)
    np.testing.assert_allclose(again.chain().limits, expected, atol=1e-12)
    assert again.metadata.get("experiment") == asm.metadata.get("experiment")


_angles = st.floats(-math.pi, math.pi, allow_nan=False)
_lengths = st.floats(-2, 2, allow_nan=False)


@settings(max_examples=150, deadline=None)
@given(
    st.tuples(_lengths, _lengths, _lengths),
    st.one_of(
        st.tuples(_angles, _angles, _angles),
        st.tuples(*[st.sampled_from([0, math.pi / 2, -math.pi / 2, math.pi])] * 3),
        st.tuples(st.just(0.0), st.sampled_from([math.pi / 2, -math.pi / 2]), _angles),  # gimbal lock
        st.tuples(_angles, st.just(0.0), st.just(0.0)),
    ),
    st.booleans(),
)
def test_transform_spec_reads_back_exactly(xyz, rpy, then_quarter_turn):
    T = se3.pose_from_xyz_rpy(xyz, rpy)
    if then_quarter_turn:
        T = T @ se3.rot("x", -math.pi / 2)
    spec = transform_to_spec(T)
    if isinstance(spec, dict):  # as the YAML writer would: numbers as YAML scalars
        spec = {k: [yaml.safe_load(v) for v in vals] for k, vals in spec.items()}
    back = parse_transform(spec)
    np.testing.assert_allclose(back, T, atol=1e-12)


@settings(max_examples=200, deadline=None)
@given(st.floats(allow_nan=False, allow_infinity=False, min_value=-1e9, max_value=1e9))
def test_fmt_float_is_a_yaml_float_within_two_ulp(x):
    text = fmt_float(x)
    value = yaml.safe_load(f"[{text}]")[0]
    assert isinstance(value, (int, float)) and not isinstance(value, bool)
    assert abs(value - x) <= 2 * math.ulp(x)


def test_yaml_writer_keeps_different_modules_with_one_name_apart():
    link_a = LinkModule(name="seg", L=se3.trans(0, 0, 0.1))
    link_b = LinkModule(name="seg", L=se3.trans(0, 0, 0.2))
    joint = JointModule(name="j", joint="revolute", Jo=np.eye(4), Ju=np.eye(4), limits=(-1.0, 1.0))
    from rmms_cli.formats.yaml_schema import parse_assembly
    from rmms_cli.modular.assembly import Assembly, Stage

    asm = Assembly(name="dup", stages=(Stage(joint), Stage(link_a), Stage(joint, sigma=0.5), Stage(link_b)))
    data = yaml.safe_load(assembly_to_yaml(asm))
    assert sorted(data["modules"]) == ["j", "seg", "seg_2"]
    again = parse_assembly(data, "dup.yaml")
    np.testing.assert_allclose(again.chain().segments, asm.chain().segments, atol=1e-15)


# ------------------------------------------------------------------------------------------------
# Export


@pytest.mark.parametrize("config", SHIPPED_YAML, ids=lambda p: p.name)
def test_exported_urdf_fk_equals_ours_in_yourdfpy(tmp_path, config):
    out = tmp_path / "arm.urdf"
    res = run_cli("urdf", config, "-o", out)
    assert res.exit_code == 0, res
    ref = _load_ref(out)
    assert ref.validate(), ref.errors
    asm = load_assembly(config)
    chain = asm.chain()
    dh = generate_dh(chain, asm.name)
    assert len(ref.actuated_joint_names) == chain.n_joints
    Q = random_q(chain, 60, seed=11)
    T_ours = fk(dh, Q)
    for k, q in enumerate(Q):
        ref.update_cfg(q)  # actuated joints in chain order
        np.testing.assert_allclose(ref.get_transform("tool0", "world"), T_ours[k], atol=1e-12)


@pytest.mark.parametrize("config", SHIPPED_YAML, ids=lambda p: p.name)
def test_import_of_export_gives_the_same_dh_table(tmp_path, config):
    urdf_path = tmp_path / "arm.urdf"
    yaml_path = tmp_path / "arm.yaml"
    assert run_cli("urdf", config, "-o", urdf_path).exit_code == 0
    res = run_cli("import-urdf", urdf_path, "-o", yaml_path)
    assert res.exit_code == 0, res
    original = load_assembly(config)
    dh0 = generate_dh(original.chain(), "a")
    for path in (urdf_path, yaml_path):
        asm = load_assembly(path)
        dh1 = generate_dh(asm.chain(), "b")
        if path is yaml_path:  # continuous joints come back with +-180 limits from YAML
            assert all(np.isfinite(dh1.limits).ravel())
            dh1 = type(dh1)(**{**dh1.__dict__, "limits": np.where(np.isfinite(dh0.limits), dh1.limits, dh0.limits)})
        _assert_same_dh(dh0, dh1)


def test_export_structure_one_link_per_module_with_visuals():
    import xml.etree.ElementTree as ET

    asm = load_assembly(CONFIGS / "fig3_3dof.yaml")
    root = ET.fromstring(assembly_to_urdf(asm))
    links = [e.get("name") for e in root.findall("link")]
    joints = {e.get("name"): e for e in root.findall("joint")}
    assert links[0] == "world" and links[1] == "base_link" and links[-1] == "tool0"
    assert len(links) == len(asm.stages) + 3  # world, base_link, one per module, tool0
    assert joints["base_joint"].get("type") == "fixed" and joints["tool_joint"].get("type") == "fixed"
    moving = [j for j in joints.values() if j.get("type") != "fixed"]
    assert len(moving) == 3
    for j in moving:
        assert j.find("axis").get("xyz") == "0 0 1"
        lim = j.find("limit")
        assert float(lim.get("lower")) < float(lim.get("upper"))
    for e in root.findall("link")[2:-1]:
        sizes = [float(c.get("length")) for c in e.iter("cylinder")]
        assert sizes and min(sizes) > 0


def test_revolute_without_limits_exports_as_continuous(tmp_path):
    import xml.etree.ElementTree as ET

    asm = load_urdf_assembly(DATA / "mixed_chain.urdf")
    root = ET.fromstring(assembly_to_urdf(asm))
    spin = next(j for j in root.findall("joint") if j.get("name") == "spin")
    limit = spin.find("limit")  # no travel, only the source's effort and velocity
    assert spin.get("type") == "continuous" and limit.get("lower") is None and limit.get("upper") is None
    assert (float(limit.get("effort")), float(limit.get("velocity"))) == (5.0, 2.0)
    slide = next(j for j in root.findall("joint") if j.get("name") == "slide")
    assert slide.get("type") == "prismatic"
    assert (float(slide.find("limit").get("lower")), float(slide.find("limit").get("upper"))) == (-0.05, 0.25)
    # the export of an imported URDF has the URDF's FK too
    out = tmp_path / "again.urdf"
    out.write_text(assembly_to_urdf(asm))
    ref_again, ref = _load_ref(out), _load_ref(DATA / "mixed_chain.urdf")
    for q in random_q(asm.chain(), 20, seed=2):
        ref_again.update_cfg(q)
        np.testing.assert_allclose(ref_again.get_transform("tool0", "world"), _ref_fk(ref, asm.chain().joint_names, q, "base", "tool"), atol=1e-12)


def test_export_prints_to_stdout_and_reports_unwritable_output(tmp_path):
    res = run_cli("urdf", CONFIGS / "rmms_7dof.yaml")
    assert res.exit_code == 0 and res.stdout.startswith("<?xml")
    res = run_cli("urdf", CONFIGS / "rmms_7dof.yaml", "-o", tmp_path / "missing_dir" / "x.urdf")
    assert res.exit_code == 2
    assert "-o/--output" in res.stderr and "cannot write the URDF" in res.stderr


# ------------------------------------------------------------------------------------------------
# Errors: exit 2, one line naming the file and the joint or link


ERROR_CASES = [
    ("err_mimic.urdf", [], ["err_mimic.urdf", "joint 'follower'", "mimic"]),
    ("err_floating.urdf", [], ["err_floating.urdf", "joint 'free_flyer'", "floating"]),
    ("err_planar.urdf", [], ["err_planar.urdf", "joint 'table_xy'", "planar"]),
    ("err_xacro.urdf", [], ["err_xacro.urdf: line 4: found the xacro element <xacro:property>", "xacro robot.urdf.xacro > robot.urdf"]),
    ("err_xacro_macro.urdf", [], ["err_xacro_macro.urdf: line 9: found the xacro element <xacro:macro>", "expand it first"]),
    (
        "err_xacro_expression.urdf",
        [],
        ["err_xacro_expression.urdf: line 8: found the xacro expression xyz='0 0 ${shoulder_height}' in <origin>", "expand it first"],
    ),
    ("err_entity.urdf", [], ["err_entity.urdf", "DOCTYPE", "refused"]),
    ("err_zero_axis.urdf", [], ["err_zero_axis.urdf", "joint 'broken_axis'", "zero vector"]),
    ("err_prismatic_nolimit.urdf", [], ["err_prismatic_nolimit.urdf", "joint 'endless_slide'", "limit"]),
    ("branching.urdf", [], ["branching.urdf", "3 leaves", "camera", "finger_left", "finger_right", "--tip"]),
    ("branching.urdf", ["--base", "finger_left", "--tip", "camera"], ["'finger_left' (base)", "'camera' (tip)", "not on one path"]),
    ("branching.urdf", ["--tip", "finger_right"], ["joint 'finger_right_joint'", "mimic"]),
    ("branching.urdf", ["--tip", "plam"], ["tip link 'plam'", "did you mean 'palm'"]),
    ("ur5.urdf", [], ["ur5.urdf", "ee_link", "base", "tool0", "--tip"]),
]


@pytest.mark.parametrize("command", ["import-urdf", "dh"])
@pytest.mark.parametrize("name,extra,expected", ERROR_CASES, ids=[f"{c[0]}{c[1]}" for c in ERROR_CASES])
def test_error_cases_exit_2_naming_the_joint_or_file(command, name, extra, expected):
    res = run_cli(command, DATA / name, *extra)
    assert res.exit_code == 2, res
    assert res.stdout == ""
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("Error: ")
    for text in expected:
        assert text in lines[0]


# ------------------------------------------------------------------------------------------------
# Xacro (issue 21): only xacro content is refused, not the xmlns:xacro declaration that expanded files keep


def test_expanded_xacro_keeping_the_namespace_declaration_is_read():
    """UR, Panda and Kinova URDFs are shipped like this fixture: expanded, with xmlns:xacro on <robot>."""
    text = (DATA / "xacro_expanded.urdf").read_text()
    # the fixture is what it says: the declaration, and xacro quoted in comments only
    assert 'xmlns:xacro="http://www.ros.org/wiki/xacro"' in text and "<xacro:macro" in text and "${" in text
    outside_comments = re.sub(r"<!--.*?-->", "", text, flags=re.DOTALL)
    assert outside_comments.count("xacro:") == 0 and "$" not in outside_comments and "xmlns:xacro" in outside_comments
    for command in ("dh", "import-urdf"):
        res = run_cli(command, DATA / "xacro_expanded.urdf")
        assert res.exit_code == 0 and res.stderr == "", res
    assert [j.name for j in parse_urdf((DATA / "xacro_expanded.urdf").read_bytes(), "x.urdf").joints] == ["shoulder", "elbow", "tool_fixed"]


_XACRO_NS = 'xmlns:xacro="http://www.ros.org/wiki/xacro"'


def _two_line_robot(body: str, ns: str = _XACRO_NS) -> bytes:
    """A robot whose ``body`` is on line 3."""
    return f'<robot name="r" {ns}>\n<link name="a"/>\n{body}\n</robot>'.encode()


@pytest.mark.parametrize(
    "body,ns,found",
    [
        ('<xacro:include filename="arm.xacro"/>', _XACRO_NS, "the xacro element <xacro:include>"),
        ('<xacro:property name="l" value="0.1"/>', _XACRO_NS, "the xacro element <xacro:property>"),
        ('<xacro:arm prefix="left_"/>', _XACRO_NS, "the xacro element <xacro:arm>"),  # a macro call
        ('<xacro:if value="1"><link name="b"/></xacro:if>', _XACRO_NS, "the xacro element <xacro:if>"),
        ('<link name="b" xacro:targetNamespace="urn:x"/>', _XACRO_NS, "the xacro attribute xacro:targetNamespace in <link>"),
        # the xacro namespace under another prefix, the usual URIs
        ('<x:property name="l" value="0.1"/>', 'xmlns:x="http://wiki.ros.org/xacro"', "the xacro element <x:property>"),
        ('<x:macro name="m"/>', 'xmlns:x="http://ros.org/wiki/xacro"', "the xacro element <x:macro>"),
        # the prefix xacro, whatever URI it is bound to (the xacro tool goes by the prefix)
        ('<xacro:macro name="m"/>', 'xmlns:xacro="urn:my-xacro"', "the xacro element <xacro:macro>"),
        # expressions in attribute values, with or without the namespace declared
        ('<link name="${prefix}b"/>', "", "the xacro expression name='${prefix}b' in <link>"),
        (
            '<link name="b"><visual><geometry><mesh filename="$(find arm)/b.stl"/></geometry></visual></link>',
            _XACRO_NS,
            "the xacro expression filename='$(find arm)/b.stl' in <mesh>",
        ),
        ('<g:plugin xmlns:g="urn:gazebo" g:ns="$(arg ns)"/>', "", "the xacro expression g:ns='$(arg ns)' in <g:plugin>"),
    ],
)
def test_xacro_content_is_refused_naming_its_line_and_what_was_found(body, ns, found):
    with pytest.raises(RmmsInputError) as err:
        parse_urdf(_two_line_robot(body, ns), "arm.urdf")
    assert str(err.value) == f"arm.urdf: line 3: found {found}; this is a xacro file, not a URDF: expand it first, e.g. `xacro robot.urdf.xacro > robot.urdf`"


@pytest.mark.parametrize(
    "body,ns",
    [
        ('<link name="b"/>', _XACRO_NS),  # the declaration alone
        ('<link name="b"/>', 'xmlns:xacro="http://wiki.ros.org/xacro" xmlns:sensor="http://playerstage.sourceforge.net/gazebo/xmlschema/#sensor"'),
        ('<!-- <xacro:macro name="m" params="${p}"/> $(find arm) --><link name="b"/>', _XACRO_NS),  # quoted in a comment
        ('<gazebo reference="b"><s:camera xmlns:s="urn:sensor" s:rate="$30"/></gazebo><link name="b"/>', ""),  # other namespaces, a lone $
        ('<link name="b"/><gazebo reference="b" cost="$1 {2} (3) $ {4}"/>', ""),
    ],
)
def test_no_xacro_content_is_read(body, ns):
    robot = parse_urdf(_two_line_robot(body, ns), "arm.urdf")
    assert robot.links == ("a", "b")


_XACRO_UNDECLARED = "(xacro markup, and the file does not even declare xmlns:xacro); this is a xacro file, not a URDF: expand it first, e.g. `xacro robot.urdf.xacro > robot.urdf`"


@pytest.mark.parametrize(
    "body,line,found",
    [
        ('<xacro:property name="l" value="0.1"/>', 3, "<xacro:property>"),
        ('<xacro:if value="1">\n<link name="b"/></xacro:if>', 3, "<xacro:if>"),
        ('<link name="b" xacro:targetNamespace="urn:x"/>', 3, "the attribute xacro:targetNamespace of <link>"),
        ('<link name="b"><visual><geometry><xacro:box size="1 1 1"/></geometry></visual></link>', 3, "<xacro:box>"),
        # xacro quoted in a comment first: the line is that of the markup, after it
        ('<!-- <xacro:macro name="m"/>\n\n -->\n<xacro:arm prefix="left_"/>', 6, "<xacro:arm>"),
        ('<link name="b"/>\n<link name="c" note="a > b"\n  xacro:x="1"/>', 4, "the attribute xacro:x of <link>"),
    ],
)
def test_an_undeclared_xacro_prefix_is_named_as_xacro_on_its_line(body, line, found):
    """Without xmlns:xacro the XML parser can only say "unbound prefix": the message names the xacro markup."""
    raw = _two_line_robot(body, ns="")
    with pytest.raises(RmmsInputError) as err:
        parse_urdf(raw, "arm.urdf")
    assert str(err.value) == f"arm.urdf: line {line}: found {found} {_XACRO_UNDECLARED}"


def test_an_undeclared_xacro_prefix_is_one_line_and_exit_2_in_the_cli(tmp_path):
    path = tmp_path / "arm.urdf"
    path.write_bytes(b'<robot name="r">\n<link name="a"/>\n<xacro:include filename="arm.xacro"/>\n</robot>')
    for command in ("dh", "import-urdf"):
        res = run_cli(command, path)
        assert res.exit_code == 2, res
        assert res.stderr.count("\n") == 1 and "Traceback" not in res.stderr, res.stderr
        assert "line 3: found <xacro:include>" in res.stderr and "expand it first" in res.stderr
        assert "unbound prefix" not in res.stderr


@pytest.mark.parametrize(
    "body,message",
    [
        ('<gz:plugin name="p"/>', "line 3: <gz:plugin> uses the namespace prefix 'gz:', which the file never declares"),
        ('<link name="b" s:rate="30"/>', "line 3: the attribute s:rate of <link> uses the namespace prefix 's:'"),
        # the declared prefix is fine, the undeclared one is named
        ('<g:a xmlns:g="urn:g"/><hü:b/>', "line 3: <hü:b> uses the namespace prefix 'hü:'"),
    ],
)
def test_another_undeclared_prefix_is_named(body, message):
    with pytest.raises(RmmsInputError) as err:
        parse_urdf(_two_line_robot(body, ns=""), "arm.urdf")
    assert str(err.value).startswith(f"arm.urdf: {message}")
    assert "xacro" not in str(err.value)


_XML_TEXT = st.text(st.characters(exclude_categories=("Cs", "Cc", "Co", "Cn")), max_size=20)


@settings(max_examples=150, deadline=None)
@given(head=_XML_TEXT, tail=_XML_TEXT, opener=st.sampled_from(["${", "$("]), blank_lines=st.integers(0, 40))
def test_any_xacro_expression_in_an_attribute_is_refused_on_its_line(head, tail, opener, blank_lines):
    from xml.sax.saxutils import quoteattr

    raw = ('<robot name="r">' + "\n" * blank_lines + f'<link name="a" extra={quoteattr(head + opener + tail)}/></robot>').encode()
    with pytest.raises(RmmsInputError) as err:
        parse_urdf(raw, "x.urdf")
    assert str(err.value).startswith(f"x.urdf: line {blank_lines + 1}: found the xacro expression extra=")
    # the same value without its "$" is an ordinary attribute
    plain = raw.replace(b"$", b"")
    assert parse_urdf(plain, "x.urdf").links == ("a",)


def test_doctype_is_refused_before_parsing(monkeypatch):
    import xml.etree.ElementTree as ET

    def boom(*a, **k):
        raise AssertionError("the XML parser must not see a DOCTYPE")

    monkeypatch.setattr(ET, "fromstring", boom)
    raw = b'<?xml version="1.0"?><!DOCTYPE robot SYSTEM "http://example.com/robot.dtd"><robot name="x"><link name="a"/></robot>'
    with pytest.raises(RmmsInputError, match=r"x\.urdf: .*DOCTYPE"):
        parse_urdf(raw, "x.urdf")


@pytest.mark.parametrize(
    "body,match",
    [
        ("<robot name='r'><link name='a'/><link name='b'/>", r"line \d+, column \d+: invalid XML"),
        ("<model/>", r"root element is <model>, expected <robot>"),
        (
            "<robot name='r'><link name='a'/><joint name='j' type='revolute'><parent link='a'/><child link='c'/></joint></robot>",
            r"joint 'j': child link 'c' is not a <link>",
        ),
        (
            "<robot name='r'><link name='a'/><link name='b'/><joint name='j' type='revolute'><parent link='a'/><child link='b'/>"
            "<origin xyz='0 0'/><axis xyz='0 0 1'/></joint></robot>",
            r"joint 'j': origin xyz='0 0': expected 3 numbers",
        ),
        (
            "<robot name='r'><link name='a'/><link name='b'/><joint name='j' type='revolute'><parent link='a'/><child link='b'/>"
            "<axis xyz='0 0 1'/><limit lower='1' upper='-1'/></joint></robot>",
            r"joint 'j': limit lower=1 must be below upper=-1",
        ),
        (
            "<robot name='r'><link name='a'/><link name='b'/><joint name='j' type='fixed'><parent link='a'/><child link='b'/></joint></robot>",
            r"no moving joint between 'a' and 'b'",
        ),
        (
            "<robot name='r'><link name='a'/><link name='b'/><joint name='j' type='ball'><parent link='a'/><child link='b'/></joint></robot>",
            r"joint 'j': unknown joint type 'ball'",
        ),
    ],
)
def test_malformed_urdf_is_a_clear_error(tmp_path, body, match):
    path = tmp_path / "bad.urdf"
    path.write_text(body)
    with pytest.raises(RmmsInputError, match=match):
        load_urdf_assembly(path)
    res = run_cli("import-urdf", path)
    assert res.exit_code == 2 and "bad.urdf" in res.stderr


def test_missing_file_is_exit_2(tmp_path):
    res = run_cli("import-urdf", tmp_path / "nope.urdf")
    assert res.exit_code == 2 and "nope.urdf: file not found" in res.stderr
