"""HRDF in and out (issue 12): shipped kits against an independent evaluation and HEBI's library, refusals, round trips."""

from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rmms_cli.dh.generation import generate_dh
from rmms_cli.errors import RmmsInputError
from rmms_cli.formats.hrdf import (
    BRACKET_TYPES,
    assembly_to_hrdf,
    hebi_catalog,
    link_module_name,
    load_hrdf_assembly,
    parse_hrdf,
)
from rmms_cli.formats.load import load_assembly
from rmms_cli.kinematics.fk import fk
from rmms_cli.modular.assembly import Assembly, Stage, modular_fk
from tests.conftest import CONFIGS, REPO, run_cli

KITS = sorted((CONFIGS / "hebi").glob("*.hrdf"))
PI = math.pi

# ------------------------------------------------------------------------------------------------
# The element transforms, written here from the issue's table (input frame -> output frame), independent
# of modules_db/hebi.yaml and of rmms_cli's parsers.


def _rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def _ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1.0]])


def _rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def _t(x, y, z):
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


H = {"X5": 0.03105, "X8": 0.0451, "R8": 0.051, "T5": 0.034, "T8": 0.0475, "R25": 0.069, "T25": 0.067}
E = {"X5": 0.02, "R8": 0.02, "R25": 0.0275, "R25-R8": 0.0275}
YZ = {"LightLeft": (0.043, 0.04), "LightRight": (-0.043, 0.04), "HeavyLeftInside": (-0.0225, 0.055),
      "HeavyLeftOutside": (0.0375, 0.055), "HeavyRightInside": (0.0225, 0.055), "HeavyRightOutside": (-0.0375, 0.055)}
YZ25 = {"LightLeft": (0.055, 0.055), "LightRight": (-0.055, 0.055), "HeavyLeftInside": (-0.035, 0.07),
        "HeavyLeftOutside": (0.055, 0.07), "HeavyRightInside": (0.035, 0.07), "HeavyRightOutside": (-0.055, 0.07)}


def actuator(kind, q):
    return _t(0, 0, H[kind.split("-")[0]]) @ _rz(q)


def bracket(kind):
    fam = "R25" if kind.startswith("R25") else kind[:2]
    y, z = (YZ25 if fam == "R25" else YZ)[kind[len(fam):]]
    return _t(0, y, z) @ _rx(-PI / 2 if "Left" in kind else PI / 2)


def link(kind, ext, twist, inp="RightAngle", out="RightAngle"):
    e = E[kind]
    if (inp, out) == ("RightAngle", "RightAngle"):
        return _t(0, 0, e) @ _t(ext, 0, 0) @ _rx(twist) @ _t(0, 0, e)
    if (inp, out) == ("RightAngle", "Inline"):
        return _t(0, 0, e) @ _t(ext, 0, 0) @ _rx(twist) @ _ry(PI / 2)
    if (inp, out) == ("Inline", "RightAngle"):
        return _ry(-PI / 2) @ _t(ext, 0, 0) @ _rx(twist) @ _t(0, 0, e)
    return _rz(twist) @ _t(0, 0, ext)


#: Every shipped kit, element by element, as written in the files (numbers and formulas evaluated by hand).
KIT_CHAINS = {
    "x_series_6dof": (np.eye(4), [
        ("actuator", "X8-9"), ("bracket", "X5HeavyRightOutside"), ("actuator", "X8-16"), ("link", "X5", 0.325, PI),
        ("actuator", "X8-9"), ("link", "X5", 0.325, PI), ("actuator", "X5-9"), ("bracket", "X5LightRight"),
        ("actuator", "X5-4"), ("bracket", "X5LightRight"), ("actuator", "X5-4"), ("fixed", _t(0, 0, 0.05)),
    ]),
    "r_series_4dof": (np.eye(4), [
        ("actuator", "R8-16"), ("bracket", "R8HeavyRightOutside"), ("actuator", "R8-16"), ("link", "R8", 0.325, PI),
        ("actuator", "R8-9"), ("link", "R8", 0.3, PI / 2, "RightAngle", "Inline"), ("actuator", "R8-3"),
        ("fixed", _t(0, 0, 0.095)),
    ]),
    "t_series_7dof": (np.eye(4), [
        ("actuator", "T8-9"), ("bracket", "R8HeavyLeftOutside"), ("actuator", "T8-16"),
        ("fixed", _t(0.115, 0, -0.0875) @ _ry(PI / 2) @ _rz(PI)), ("actuator", "T8-9"),
        ("link", "R8", 0.3, 0.0, "Inline", "RightAngle"), ("actuator", "T8-9"), ("bracket", "R8LightRight"),
        ("actuator", "T5-4"), ("link", "R8", 0.275, PI / 2, "Inline", "RightAngle"), ("actuator", "T5-4"),
        ("bracket", "R8LightLeft"), ("actuator", "T5-1"), ("fixed", _t(0, 0, 0.04) @ _rz(-PI / 2)),
    ]),
    "scara_4dof": (_t(0, 0, 0.5), [
        ("actuator", "X8-16"), ("link", "X5", 0.3, PI), ("actuator", "X8-9"), ("link", "X5", 0.25, 0.0),
        ("actuator", "X5-4"), ("fixed", _t(0, 0, 0.01)), ("tz",), ("link", "X5", 0.1, 0.0, "Inline", "Inline"),
        ("fixed", _t(0, 0, 0.02)),
    ]),
}


def independent_fk(kit: str, q: np.ndarray) -> np.ndarray:
    base, chain = KIT_CHAINS[kit]
    T = base.copy()
    j = 0
    for item in chain:
        if item[0] == "actuator":
            T = T @ actuator(item[1], q[j])
            j += 1
        elif item[0] == "tz":
            T = T @ _t(0, 0, q[j])
            j += 1
        elif item[0] == "bracket":
            T = T @ bracket(item[1])
        elif item[0] == "link":
            T = T @ link(*item[1:])
        else:
            T = T @ item[1]
    assert j == len(q)
    return T


def test_every_shipped_kit_is_described_here():
    assert sorted(p.stem for p in KITS) == sorted(KIT_CHAINS)


@pytest.mark.parametrize("kit", KITS, ids=lambda p: p.stem)
def test_kit_elements_are_the_ones_evaluated_here(kit):
    """The tags and types of the file (read with ElementTree) are those of the hand-written chain."""
    tags = [(e.tag, e.get("type") or e.get("axis")) for e in ET.parse(kit).getroot()]
    expected = []
    for item in KIT_CHAINS[kit.stem][1]:
        expected.append(None if item[0] == "fixed" else ("joint", "tz") if item[0] == "tz" else (item[0], item[1]))
    assert len(tags) == len(expected)
    for got, want in zip(tags, expected):
        if want is None:
            assert got[0] in ("rigid-body", "end-effector")
        else:
            assert got == want


@pytest.mark.parametrize("kit", KITS, ids=lambda p: p.stem)
def test_rmms_fk_of_kit_equals_independent_evaluation(kit):
    asm = load_hrdf_assembly(kit)
    n = asm.chain().n_joints
    rng = np.random.default_rng(12)
    for _ in range(5):
        q = rng.uniform(-PI, PI, n)
        r = run_cli("fk", kit, "--rad", "--q", " ".join(repr(float(v)) for v in q), "--json")
        assert r.exit_code == 0, r
        T = np.array(json.loads(r.stdout)["T"])
        assert np.abs(T - independent_fk(kit.stem, q)).max() < 1e-12


@pytest.mark.parametrize("kit", KITS, ids=lambda p: p.stem)
def test_dh_fk_equals_modular_fk_for_kit(kit):
    asm = load_hrdf_assembly(kit)
    chain = asm.chain()
    dh = generate_dh(chain, asm.name)
    Q = np.random.default_rng(3).uniform(-PI, PI, (200, chain.n_joints))
    assert np.abs(fk(dh, Q) - modular_fk(chain, Q)).max() < 1e-12 * max(1.0, chain.length_scale())


#: The issue's list of the elements HRDF 1.6 names for serial arms, written out here.
PINNED_ACTUATORS = ["X5-1", "X5-4", "X5-9", "X8-3", "X8-9", "X8-16", "R8-3", "R8-9", "R8-16", "T5-1", "T5-4", "T5-9",
                    "T8-3", "T8-9", "T8-16", "R25-8", "R25-20", "R25-40", "T25-8", "T25-20", "T25-40"]
PINNED_BRACKETS = [f"{fam}{kind}" for fam in ("X5", "R8", "R25") for kind in
                   ("LightLeft", "LightRight", "HeavyLeftInside", "HeavyLeftOutside", "HeavyRightInside", "HeavyRightOutside")]
PINNED_LINKS = {  # module name -> (link type, input, output)
    **{f"{lt}_link": (lt, "RightAngle", "RightAngle") for lt in ("X5", "R8", "R25", "R25-R8")},
    **{f"{lt}_link_to_inline": (lt, "RightAngle", "Inline") for lt in ("X5", "R8", "R25")},
    **{f"{lt}_link_from_inline": (lt, "Inline", "RightAngle") for lt in ("X5", "R8", "R25", "R25-R8")},
    **{f"{lt}_link_inline": (lt, "Inline", "Inline") for lt in ("X5", "R8", "R25")},
}


def _rpy(roll, pitch, yaw):
    return _rz(yaw) @ _ry(pitch) @ _rx(roll)


def test_hebi_catalog_matches_the_issue_table():
    """modules_db/hebi.yaml holds every element of the issue's list, with the issue's transforms."""
    from rmms_cli.formats.yaml_schema import load_catalog

    cat = load_catalog(REPO / "modules_db" / "hebi.yaml")
    assert len(PINNED_ACTUATORS) == 21 and len(PINNED_BRACKETS) == 18
    for kind in PINNED_ACTUATORS:
        m = cat[kind]
        assert m.joint == "revolute" and m.limits is None
        for q in (0.0, 0.7, -2.5):
            assert np.abs(m.Jo @ _rz(q) @ m.Ju - actuator(kind, q)).max() < 1e-15
    for kind in PINNED_BRACKETS:
        assert np.abs(cat[kind].L - bracket(kind)).max() < 1e-15
    # the bracket table spelled out for two entries, apart from the YZ tables above
    assert np.abs(cat["X5HeavyRightOutside"].L - _t(0, -0.0375, 0.055) @ _rx(PI / 2)).max() < 1e-15
    assert np.abs(cat["R25HeavyLeftInside"].L - _t(0, -0.035, 0.07) @ _rx(-PI / 2)).max() < 1e-15
    for name, (lt, inp, out) in PINNED_LINKS.items():
        assert link_module_name(lt, inp, out) == name
        assert cat[name].defaults == {"extension": 0.325, "twist": 0.0}
        for ext, tw in ((0.41, 0.3), (0.0, -PI), (1.2, PI / 2)):
            m = cat[name].instantiate({"extension": ext, "twist": tw})
            assert np.abs(m.L - link(lt, ext, tw, inp, out)).max() < 1e-15
    # HRDF 1.6.0: an R25-R8 link has no Inline output
    assert "R25-R8_link_to_inline" not in cat and "R25-R8_link_inline" not in cat
    for gripper in ("X5Parallel", "R8Parallel"):
        assert np.abs(cat[gripper].L - _t(0, 0, 0.095)).max() == 0.0
    custom = cat["Custom"]
    assert np.abs(custom.instantiate({}).L - np.eye(4)).max() == 0.0
    v = {"x": 0.1, "y": -0.2, "z": 0.3, "roll": 0.4, "pitch": -0.5, "yaw": 0.6}
    assert np.abs(custom.instantiate(v).L - _t(0.1, -0.2, 0.3) @ _rpy(0.4, -0.5, 0.6)).max() < 1e-15  # translation first
    assert sorted(cat) == sorted([*PINNED_ACTUATORS, *PINNED_BRACKETS, *PINNED_LINKS, "X5Parallel", "R8Parallel", "Custom"])
    # the copy the package reads is the same file
    from rmms_cli.formats.hrdf import HEBI_CATALOG

    assert HEBI_CATALOG.read_bytes() == (REPO / "modules_db" / "hebi.yaml").read_bytes() and sorted(hebi_catalog()) == sorted(cat)


def test_custom_end_effector_module_writes_and_reads_as_the_hrdf_end_effector(tmp_path):
    cfg = tmp_path / "arm.yaml"
    cfg.write_text(f"catalog: {REPO / 'modules_db' / 'hebi.yaml'}\nunits: {{length: m, angle: deg}}\nsequence:\n"
                   "  - X5-9\n  - {module: X5_link, params: {extension: 0.2, twist: 90}}\n  - X5-4\n"
                   "  - {module: Custom, params: {x: 0.01, z: 0.05, roll: 30, yaw: -90}}\n")
    out = tmp_path / "arm.hrdf"
    assert run_cli("hrdf", cfg, "-o", out).exit_code == 0
    ee = ET.parse(out).getroot()[-1]
    assert ee.tag == "end-effector" and ee.get("type") == "Custom"
    q = np.array([0.3, -1.1])
    expected = (actuator("X5-9", q[0]) @ link("X5", 0.2, PI / 2) @ actuator("X5-4", q[1])
                @ _t(0.01, 0, 0.05) @ _rpy(math.radians(30), 0, -PI / 2))
    assert np.abs(modular_fk(load_hrdf_assembly(out).chain(), q) - expected).max() < 1e-12
    assert np.abs(modular_fk(load_assembly(cfg).chain(), q) - expected).max() < 1e-12
    bad = tmp_path / "bad.yaml"
    bad.write_text(cfg.read_text() + "  - X5-9\n")
    r = run_cli("hrdf", bad)  # refused when read: the catalog's Custom has no output (issue 22)
    assert r.exit_code == 2 and "module 5 (X5-9, input X-AH-A) cannot follow module 4 (Custom, no output)" in r.stderr, r
    after = load_assembly(cfg)  # built in code, never read: the writer refuses it too
    after = Assembly(name="after", stages=(*after.stages, Stage(module=hebi_catalog()["X5-9"])))  # type: ignore[arg-type]  # X5-9 is a plain module
    with pytest.raises(RmmsInputError, match=r"module 4 \(Custom\) is an end effector: it must be the last module"):
        assembly_to_hrdf(after)


# ------------------------------------------------------------------------------------------------
# HEBI's own library as an oracle (proprietary: optional, never a dependency)

try:
    from hebi import robot_model as _hebi_rm
except Exception:  # noqa: BLE001 - any failure means no oracle  # pragma: no cover - depends on the machine
    _hebi_rm = None

needs_hebi = pytest.mark.skipif(_hebi_rm is None, reason="hebi-py (HEBI's proprietary library, an optional oracle) is not installed")


@needs_hebi
@pytest.mark.parametrize("kit", KITS, ids=lambda p: p.stem)
def test_fk_agrees_with_hebis_library(kit):
    """Within 1e-6: HEBI's library evaluates pi in single precision and stores offsets as float32."""
    model = _hebi_rm.import_from_hrdf(str(kit))
    chain = load_hrdf_assembly(kit).chain()
    assert model.dof_count == chain.n_joints  # HEBI orders the joints base to tip, as rmms does
    rng = np.random.default_rng(7)
    for _ in range(20):
        q = rng.uniform(-PI, PI, chain.n_joints)
        T_hebi = np.asarray(model.get_end_effector(q))  # includes the robot's base frame
        assert np.abs(modular_fk(chain, q) - T_hebi).max() < 1e-6


@needs_hebi
def test_written_kits_open_in_hebis_library(tmp_path):
    """rmms hrdf output, for HEBI kits, a Custom end effector and a generic assembly, loads in HEBI's library with the same FK."""
    custom = tmp_path / "custom.yaml"
    custom.write_text(f"catalog: {REPO / 'modules_db' / 'hebi.yaml'}\nsequence:\n  - R8-9\n  - R8LightLeft\n  - R8-3\n"
                      "  - {module: R8_link_to_inline, params: {extension: 0.25, twist: 45}}\n  - R8-3\n"
                      "  - {module: Custom, params: {x: 0.02, y: -0.01, z: 0.1, roll: 10, pitch: 20, yaw: 30}}\n")
    for config in (*KITS, CONFIGS / "hebi_x5_4dof.yaml", custom, CONFIGS / "rmms_6dof.yaml"):
        out = tmp_path / f"{Path(config).stem}.hrdf"
        assert run_cli("hrdf", config, "-o", out).exit_code == 0
        model = _hebi_rm.import_from_hrdf(str(out))
        chain = load_assembly(config).chain()
        for q in np.random.default_rng(1).uniform(-PI, PI, (5, chain.n_joints)):
            assert np.abs(modular_fk(chain, q) - np.asarray(model.get_end_effector(q))).max() < 1e-6


# ------------------------------------------------------------------------------------------------
# Reading: features and refusals


def _kit(tmp_path: Path, body: str, version: str = "1.6.0", name: str = "kit.hrdf", robot_attrs: str = "") -> Path:
    path = tmp_path / name
    path.parent.mkdir(parents=True, exist_ok=True)
    v = f' version="{version}"' if version else ""
    path.write_text(f'<?xml version="1.0"?>\n<robot{v}{robot_attrs}>\n{body}\n</robot>\n')
    return path


def test_formulas_base_and_rotations(tmp_path):
    kit = _kit(tmp_path, '<actuator type="X5-9"/><rigid-body mass="0.1" output_trans="0.1 pi/10 (1+1)/10" '
               'output_rot="Rx(pi/2)*Rz(-pi / 4)"/><actuator type="X5-4"/>'
               '<link type="X5" extension="0.1 + 2 * 0.1" twist="-pi/3"/><actuator type="X5-1"/><end-effector/>',
               robot_attrs=' rot="0 -1 0 1 0 0 0 0 1" trans="1 2 3"')
    asm = load_hrdf_assembly(kit)
    q = np.array([0.3, -0.2, 0.9])
    T = _t(1, 2, 3) @ _rz(PI / 2) @ actuator("X5-9", q[0]) @ _t(0.1, PI / 10, 0.2) @ _rx(PI / 2) @ _rz(-PI / 4)
    T = T @ actuator("X5-4", q[1]) @ link("X5", 0.3, -PI / 3) @ actuator("X5-1", q[2])
    assert np.abs(modular_fk(asm.chain(), q) - T).max() < 1e-12
    assert [s.module.mass for s in asm.stages][1] == 0.1


@pytest.mark.parametrize("axis", ["rx", "ry", "rz", "tx", "ty", "tz"])
def test_joint_elements_move_about_their_axis(tmp_path, axis):
    kit = _kit(tmp_path, f'<rigid-body mass="0" output_trans="0.1 0.2 0.3"/><joint axis="{axis}"/>'
               '<rigid-body mass="0" output_trans="0 0 0.5"/>')
    chain = load_hrdf_assembly(kit).chain()
    motion = {"rx": _rx, "ry": _ry, "rz": _rz, "tx": lambda v: _t(v, 0, 0), "ty": lambda v: _t(0, v, 0), "tz": lambda v: _t(0, 0, v)}
    assert bool(chain.prismatic[0]) == axis.startswith("t")
    for v in (-0.4, 0.7):
        assert np.abs(modular_fk(chain, [v]) - _t(0.1, 0.2, 0.3) @ motion[axis](v) @ _t(0, 0, 0.5)).max() < 1e-15


@pytest.mark.parametrize("version", ["1.0.0", "1.1.0", None])
def test_old_versions_get_the_implicit_end_effector_frame(tmp_path, version):
    kit = _kit(tmp_path, '<actuator type="X5-9"/><bracket type="X5LightLeft"/><actuator type="X5-9"/>', version=version or "")
    asm = load_hrdf_assembly(kit)
    assert asm.metadata["hrdf"]["version"] == (version or "1.0.0")
    q = [0.2, 0.4]
    assert np.abs(modular_fk(asm.chain(), q) - actuator("X5-9", 0.2) @ bracket("X5LightLeft") @ actuator("X5-9", 0.4)).max() < 1e-15


def test_enums_are_case_insensitive_with_a_warning(tmp_path):
    kit = _kit(tmp_path, '<actuator type="x5-9"/><link type="x5" extension="0.2" twist="0" output="inline"/><actuator type="X5-9"/>')
    r = run_cli("import-hrdf", kit)
    assert r.exit_code == 0, r
    assert "written as 'X5-9'" in r.stderr and "written as 'Inline'" in r.stderr
    assert "X5_link_to_inline" in r.stdout


def test_includes_by_relative_path(tmp_path):
    _kit(tmp_path, '<actuator type="X5-9"/><bracket type="X5LightRight"/><actuator type="X5-4"/>', name="parts/wrist.hrdf")
    _kit(tmp_path, '<link type="X5" extension="0.3" twist="pi"/><include path="wrist.hrdf"/>', name="parts/arm.hrdf")
    top = _kit(tmp_path, '<actuator type="X8-9"/><include path="parts/arm.hrdf"/><end-effector/>')
    flat = _kit(tmp_path, '<actuator type="X8-9"/><link type="X5" extension="0.3" twist="pi"/><actuator type="X5-9"/>'
                '<bracket type="X5LightRight"/><actuator type="X5-4"/><end-effector/>', name="flat.hrdf")
    q = np.array([0.5, -1.0, 0.25])
    assert np.abs(modular_fk(load_hrdf_assembly(top).chain(), q) - modular_fk(load_hrdf_assembly(flat).chain(), q)).max() == 0.0


def test_serial_outputs_are_followed(tmp_path):
    kit = _kit(tmp_path, '<actuator type="X5-9"/><rigid-body mass="1"><output/><output trans="0.1 0 0" rot="Rz(pi/2)">'
               '<actuator type="X5-9"/></output></rigid-body>')
    asm = load_hrdf_assembly(kit)
    q = [0.1, 0.2]
    assert np.abs(modular_fk(asm.chain(), q) - actuator("X5-9", 0.1) @ _t(0.1, 0, 0) @ _rz(PI / 2) @ actuator("X5-9", 0.2)).max() < 1e-15


REFUSED = {
    "tree": ('<actuator type="X5-9"/><rigid-body mass="1"><output><actuator type="X5-9"/></output>'
             '<output><actuator type="X5-9"/></output></rigid-body>', "<rigid-body> (element 2): 2 of its <output>s carry elements: this is a tree"),
    "tree_message_says_serial": ('<actuator type="X5-9"/><rigid-body mass="1"><output><actuator type="X5-9"/></output>'
                                 '<output><actuator type="X5-9"/></output></rigid-body>', "only serial chains are supported"),
    "after_output": ('<rigid-body mass="1"><output><actuator type="X5-9"/></output></rigid-body><actuator type="X5-9"/>',
                     "cannot follow <rigid-body> (element 1), whose <output> carries the rest"),
    "h_series": ('<actuator type="H8-9"/>', "<actuator type='H8-9'> (element 1): unknown actuator type 'H8-9'; H-series modules are not supported"),
    "unknown_element": ('<actuator type="X5-9"/><gripper/>', "<gripper> (element 2): unknown element <gripper>"),
    "element_case": ('<Actuator type="X5-9"/>', "unknown element <Actuator> (did you mean 'actuator'?)"),
    "unknown_attribute": ('<actuator type="X5-9" colour="red"/>', "unknown attribute 'colour'"),
    "unknown_bracket": ('<actuator type="X5-9"/><bracket type="X5Medium"/>', "unknown bracket type 'X5Medium'"),
    "gear_ratio": ('<joint axis="rz" gear_ratio="2"/>', "gear_ratio='2': only gear_ratio 1 is supported"),
    "bad_axis": ('<joint axis="rw"/>', "unknown joint axis 'rw'"),
    "no_joint": ('<bracket type="X5LightLeft"/>', "no actuator or joint"),
    "formula": ('<link type="X5" extension="2 pi" twist="0"/>', "extension '2 pi': expected an operator"),
    "division_by_zero": ('<link type="X5" extension="1/0" twist="0"/>', "division by zero"),
    "huge": ('<link type="X5" extension="1e5*1e5" twist="0"/>', "beyond the limit"),
    "not_rotation": ('<rigid-body mass="0" output_rot="1 0 0 0 1 0 0 0 2"/><joint axis="rz"/>', "is not a rotation matrix"),
    "rotation_syntax": ('<rigid-body mass="0" output_rot="rx(1)"/><joint axis="rz"/>', "case sensitive"),
    "translation_count": ('<rigid-body mass="0" output_trans="1 2"/><joint axis="rz"/>', "expected 3 numbers"),
    "missing_extension": ('<link type="X5" twist="0"/>', "missing required attribute 'extension'"),
    "missing_mass": ('<rigid-body/>', "missing required attribute 'mass'"),
    "negative_mass": ('<rigid-body mass="-1"/><joint axis="rz"/>', "expected a mass from 0"),
    "mass_and_offset": ('<actuator type="X5-9" mass="1" mass_offset="0.1"/>', "either 'mass' or 'mass_offset'"),
    "interfaces": ('<actuator type="X5-9"/><actuator type="X5-9"/>', "does not mate with output X-AO-A"),
    "interfaces_family": ('<actuator type="X5-9"/><bracket type="R8LightLeft"/>', "input interface R8-AO-B does not mate with output X-AO-A"),
    "after_end_effector": ('<actuator type="X5-9"/><end-effector/><actuator type="X5-9"/>', "nothing can follow the end effector"),
    "r25_r8_inline": ('<actuator type="R25-8"/><link type="R25-R8" extension="0.2" twist="0" output="Inline"/>', "has no Inline output"),
    "text": ('<actuator type="X5-9"/> hello <actuator type="X5-9"/>', "unexpected text 'hello'"),
    "two_bracket_outputs": ('<actuator type="X5-9"/><bracket type="X5LightLeft"><output/><output/></bracket>', "has one output"),
}


@pytest.mark.parametrize("case", sorted(REFUSED))
def test_refused_kits_exit_2_with_one_line(tmp_path, case):
    body, message = REFUSED[case]
    kit = _kit(tmp_path, body)
    r = run_cli("dh", kit)
    assert r.exit_code == 2, r
    assert r.stderr.count("\n") == 1 and r.stdout == ""
    assert str(kit) in r.stderr and message in r.stderr, r.stderr


VERSIONED = {
    "end_effector_1_1": ("1.1.0", '<actuator type="X5-9"/><end-effector/>', "<end-effector> needs HRDF version 1.2.0 or later"),
    "r8_1_1": ("1.1.0", '<actuator type="R8-9"/>', "the actuator type 'R8-9' needs HRDF version 1.2.0"),
    "t8_1_3": ("1.3.0", '<actuator type="T8-9"/>', "needs HRDF version 1.4.0"),
    "r25_1_5": ("1.5.0", '<actuator type="R25-8"/>', "needs HRDF version 1.6.0"),
    "tag_1_3": ("1.3.0", '<actuator type="X5-9" tag="a"/>', "the attribute 'tag' of <actuator> needs HRDF version 1.4.0"),
    "gear_1_4": ("1.4.0", '<joint axis="rz" gear_ratio="1"/>', "'gear_ratio' of <joint> needs HRDF version 1.5.0"),
    "inline_1_1": ("1.1.0", '<actuator type="X5-9"/><link type="X5" extension="1" twist="0" input="Inline"/>', "needs HRDF version 1.2.0"),
    "include_1_2": ("1.2.0", '<include path="a.hrdf"/>', "<include> needs HRDF version 1.3.0"),
    "rx_1_0": ("1.0.0", '<rigid-body mass="0" output_trans="0 0 1"/><joint axis="rz"/><rigid-body mass="0" output_rot="Rx(1)"/>', "needs HRDF version 1.1.0"),
    "unknown_version": ("1.7.0", '<actuator type="X5-9"/>', "unsupported HRDF version; supported: 1.0.0"),
}


@pytest.mark.parametrize("case", sorted(VERSIONED))
def test_features_newer_than_the_version_are_refused(tmp_path, case):
    version, body, message = VERSIONED[case]
    r = run_cli("dh", _kit(tmp_path, body, version=version))
    assert r.exit_code == 2, r
    assert message in r.stderr, r.stderr


def test_doctype_and_entities_are_refused(tmp_path):
    kit = tmp_path / "bomb.hrdf"
    kit.write_text('<?xml version="1.0"?>\n<!DOCTYPE robot [<!ENTITY e "0.3">]>\n'
                   '<robot version="1.6.0"><actuator type="X5-9"/><link type="X5" extension="&e;" twist="0"/></robot>\n')
    r = run_cli("dh", kit)
    assert r.exit_code == 2 and "DOCTYPE" in r.stderr and str(kit) in r.stderr


def test_wrong_root_and_malformed_xml(tmp_path):
    (tmp_path / "a.hrdf").write_text('<hrdf version="1.6.0"><actuator type="X5-9"/></hrdf>')
    (tmp_path / "b.hrdf").write_text('<robot version="1.6.0"><actuator type="X5-9"></robot>')
    r = run_cli("dh", tmp_path / "a.hrdf")
    assert r.exit_code == 2 and "expected <robot>" in r.stderr
    r = run_cli("dh", tmp_path / "b.hrdf")
    assert r.exit_code == 2 and "line 1" in r.stderr and "invalid XML" in r.stderr


def test_include_refusals(tmp_path):
    _kit(tmp_path, '<include path="b.hrdf"/>', name="a.hrdf")
    _kit(tmp_path, '<actuator type="X5-9"/><include path="a.hrdf"/>', name="b.hrdf")
    r = run_cli("dh", tmp_path / "a.hrdf")
    assert r.exit_code == 2 and "include cycle: a.hrdf -> b.hrdf -> a.hrdf" in r.stderr, r
    _kit(tmp_path, '<actuator type="X5-9"/>', name="outside.hrdf")
    inner = _kit(tmp_path, '<include path="../outside.hrdf"/>', name="kit/top.hrdf")
    r = run_cli("dh", inner)
    assert r.exit_code == 2 and "leaves the folder of top.hrdf" in r.stderr, r
    r = run_cli("dh", _kit(tmp_path, f'<include path="{tmp_path / "outside.hrdf"}"/>', name="abs.hrdf"))
    assert r.exit_code == 2 and "must be relative" in r.stderr, r
    r = run_cli("dh", _kit(tmp_path, '<include path="missing.hrdf"/>', name="missing_inc.hrdf"))
    assert r.exit_code == 2 and "missing.hrdf: file not found" in r.stderr, r
    _kit(tmp_path, '<actuator type="X5-9"/>', version="1.5.0", name="old.hrdf")
    r = run_cli("dh", _kit(tmp_path, '<include path="old.hrdf"/>', name="new.hrdf"))
    assert r.exit_code == 2 and "same HRDF version" in r.stderr, r
    # a file included many times over is bounded
    _kit(tmp_path, '<actuator type="X5-9"/><bracket type="X5LightLeft"/>', name="unit.hrdf")
    r = run_cli("dh", _kit(tmp_path, '<include path="unit.hrdf"/>' * 70, name="many.hrdf"))
    assert r.exit_code == 2 and "more than 64 files" in r.stderr, r


def test_inside_folder_parent_references_are_allowed(tmp_path):
    _kit(tmp_path, '<actuator type="X5-9"/>', name="parts/a.hrdf")
    _kit(tmp_path, '<include path="../parts/a.hrdf"/>', name="sub/b.hrdf")
    top = _kit(tmp_path, '<include path="sub/b.hrdf"/>')
    assert load_hrdf_assembly(top).chain().n_joints == 1


def test_deeply_nested_outputs_are_bounded(tmp_path):
    # in one file, the XML reader's nesting limit (100 levels) stops it first, at the line it is passed
    body = '<rigid-body mass="0"><output>' * 1500 + '<joint axis="rz"/>' + "</output></rigid-body>" * 1500
    r = run_cli("dh", _kit(tmp_path, body))
    assert r.exit_code == 2 and "kit.hrdf: line 3: elements are nested more than 100 levels deep" in r.stderr, r
    # through includes every file is shallow, and the HRDF reader's own bound on <output> nesting (64) stops it
    nest = '<rigid-body mass="0"><output>' * 40
    unnest = "</output></rigid-body>" * 40
    _kit(tmp_path, nest + '<joint axis="rz"/>' + unnest, name="inner.hrdf")
    top = _kit(tmp_path, nest + '<include path="inner.hrdf"/>' + unnest, name="top.hrdf")
    r = run_cli("dh", top)
    assert r.exit_code == 2 and "inner.hrdf" in r.stderr and "<output> elements are nested more than 64 deep" in r.stderr, r
    assert r.stderr.count("\n") == 1
    # 30 + 30 levels are within both bounds
    _kit(tmp_path, '<rigid-body mass="0"><output>' * 30 + '<joint axis="rz"/>' + "</output></rigid-body>" * 30, name="inner.hrdf")
    top = _kit(tmp_path, '<rigid-body mass="0"><output>' * 30 + '<include path="inner.hrdf"/>' + "</output></rigid-body>" * 30,
               name="top.hrdf")
    assert load_hrdf_assembly(top).chain().n_joints == 1


def test_joint_and_element_limits(tmp_path):
    r = run_cli("dh", _kit(tmp_path, '<joint axis="rz"/>' * 501))
    assert r.exit_code == 2 and "more than 500 joints" in r.stderr, r
    big = tmp_path / "big.hrdf"
    big.write_bytes(b'<robot version="1.6.0">' + b" " * (4 * 1024 * 1024) + b"</robot>")
    r = run_cli("dh", big)
    assert r.exit_code == 2 and "more than the limit" in r.stderr


# ------------------------------------------------------------------------------------------------
# import-hrdf, hrdf, and the round trips


@pytest.mark.parametrize("kit", KITS, ids=lambda p: p.stem)
def test_round_trip_hrdf_yaml_hrdf_keeps_the_fk(tmp_path, kit):
    yml = tmp_path / "out" / "kit.yaml"
    yml.parent.mkdir()
    r = run_cli("import-hrdf", kit, "-o", yml)
    assert r.exit_code == 0, r
    doc = yaml.safe_load(yml.read_text())
    # the catalog the reader used: modules_db/hebi.yaml, or the installed copy of it
    assert (yml.parent / doc["catalog"]).read_bytes() == (REPO / "modules_db" / "hebi.yaml").read_bytes()
    links = [s for s in doc["sequence"] if "_link" in s["module"]]
    assert links and all(set(s["params"]) == {"extension", "twist"} for s in links)
    out = tmp_path / "again.hrdf"
    assert run_cli("hrdf", yml, "-o", out).exit_code == 0
    chains = [load_hrdf_assembly(kit).chain(), load_assembly(yml).chain(), load_hrdf_assembly(out).chain()]
    Q = np.random.default_rng(5).uniform(-PI, PI, (50, chains[0].n_joints))
    for c in chains[1:]:
        assert np.abs(modular_fk(c, Q) - modular_fk(chains[0], Q)).max() < 1e-12
    # and the written HRDF is made of the same HEBI elements
    def tags(p: Path) -> list[tuple[str, str | None, str | None]]:
        return [(e.tag, e.get("type"), e.get("axis")) for e in ET.parse(p).getroot() if e.tag not in ("rigid-body", "end-effector")]

    assert tags(out) == tags(kit)


def test_import_writes_stdout_with_catalog_relative_to_the_current_folder(monkeypatch):
    monkeypatch.chdir(REPO / "configs")
    r = run_cli("import-hrdf", CONFIGS / "hebi" / "x_series_6dof.hrdf")
    assert r.exit_code == 0, r
    assert 'catalog: "../modules_db/hebi.yaml"' in r.stdout  # the checkout's catalog, found above the folder
    assert "{module: X5_link, params: {extension: 0.325, twist: 180}}" in r.stdout


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.data())
def test_round_trip_rmms_hrdf_rmms_for_random_x_series_arms(tmp_path, data):
    """Random X-series arms (actuator, then bracket or link, ...) with random twists sigma and link params."""
    cat = hebi_catalog()
    n = data.draw(st.integers(1, 5))
    stages = []
    for j in range(n):
        stages.append(Stage(module=cat[data.draw(st.sampled_from(["X5-1", "X5-9", "X8-16"]))], sigma=data.draw(st.floats(-PI, PI))))
        if j < n - 1:
            if data.draw(st.booleans()):
                stages.append(Stage(module=cat[data.draw(st.sampled_from(sorted(k for k in BRACKET_TYPES if k.startswith("X5"))))]))
            else:
                name = link_module_name("X5", data.draw(st.sampled_from(["RightAngle", "Inline"])), data.draw(st.sampled_from(["RightAngle", "Inline"])))
                ext = data.draw(st.floats(0.0, 1.0))
                tw = data.draw(st.floats(-PI, PI))
                stages.append(Stage(module=cat[name].instantiate({"extension": ext, "twist": tw})))
    tool = _t(*data.draw(st.tuples(*[st.floats(-0.2, 0.2)] * 3))) @ _rx(data.draw(st.floats(-PI, PI)))
    asm = Assembly(name="random", stages=tuple(stages), base=_t(0.1, 0, 0.2) @ _rz(0.3), tool=tool)
    path = tmp_path / "random.hrdf"
    path.write_text(assembly_to_hrdf(asm))
    back = load_hrdf_assembly(path)
    Q = np.random.default_rng(0).uniform(-PI, PI, (10, n))
    assert np.abs(modular_fk(back.chain(), Q) - modular_fk(asm.chain(), Q)).max() < 1e-12


def test_generic_assemblies_export_as_joints_and_rigid_bodies(tmp_path):
    for config in ("rmms_6dof.yaml", "cylindrical_rppr.yaml", "fig3_3dof.yaml"):
        out = tmp_path / f"{config}.hrdf"
        r = run_cli("hrdf", CONFIGS / config, "-o", out)
        assert r.exit_code == 0, r
        a, b = load_assembly(CONFIGS / config).chain(), load_hrdf_assembly(out).chain()
        assert np.array_equal(a.prismatic, b.prismatic)
        Q = np.random.default_rng(2).uniform(-1, 1, (20, a.n_joints))
        assert np.abs(modular_fk(a, Q) - modular_fk(b, Q)).max() < 1e-12
        assert "are not in HRDF" in out.read_text()  # the joint limits are said to be lost


def test_export_refuses_elements_that_do_not_mate(tmp_path):
    cfg = tmp_path / "bad.yaml"
    cfg.write_text(f"catalog: {REPO / 'modules_db' / 'hebi.yaml'}\nsequence: [X5-9, X5-9]\n")
    r = run_cli("hrdf", cfg)  # refused when read, by the catalog's mates (issue 22)
    assert r.exit_code == 2, r
    assert "module 2 (X5-9, input X-AH-A) cannot follow module 1 (X5-9, output X-AO-A)" in r.stderr, r
    x5 = hebi_catalog()["X5-9"]
    built = Assembly(name="built", stages=(Stage(module=x5), Stage(module=x5)))  # type: ignore[arg-type]  # X5-9 is a plain module
    with pytest.raises(RmmsInputError) as info:  # built in code, never read: the writer refuses it too
        assembly_to_hrdf(built)
    text = info.value.message
    assert "module 2 (X5-9)" in text and "does not fit on module 1 (X5-9)" in text and "HEBI's tools would refuse" in text
    assert "input X-AH-A does not mate with output X-AO-A" in text


def test_parse_hrdf_reports_tags_of_a_kit():
    robot = parse_hrdf(CONFIGS / "hebi" / "t_series_7dof.hrdf")
    assert robot.version == "1.6.0"
    assert [e.values.get("tag") for e in robot.elements if e.tag == "actuator"][:2] == ["base", "shoulder"]


@pytest.mark.parametrize("command", ["import-hrdf", "hrdf"])
def test_commands_have_help(command):
    r = run_cli(command, "--help")
    assert r.exit_code == 0 and r.stdout.startswith(f"Usage: main {command}") or r.stdout.startswith(f"Usage: rmms {command}"), r


def test_ik_on_a_kit_with_a_prismatic_joint():
    """A SCARA reaches a position and a yaw about its vertical axes (4 rows), the quill pointing down."""
    r = run_cli("ik", CONFIGS / "hebi" / "scara_4dof.hrdf", "--target", "0.4 0.2 0.3 180 0 30", "--task", "xyz+yaw", "--json")
    assert r.exit_code == 0, r
    q = np.array(json.loads(r.stdout)["q"])
    T = independent_fk("scara_4dof", q)
    assert np.abs(T[:3, 3] - [0.4, 0.2, 0.3]).max() < 1e-6
    assert T[2, 2] == pytest.approx(-1.0)


# ------------------------------------------------------------------------------------------------
# Every command on a kit (issue 12: "DH, FK, IK, URDF, plots ... on them like on any assembly"),
# each checked against the hand-built evaluation of the kit above


def _dh(theta, d, a, alpha):
    """Standard DH: Rz(theta) Tz(d) Tx(a) Rx(alpha), written here."""
    return _rz(theta) @ _t(0, 0, d) @ _t(a, 0, 0) @ _rx(alpha)


def _kit_q(kit: Path, n: int, rng) -> np.ndarray:
    """Random joint values: radians for the actuators, metres (0 to 0.2) for the SCARA quill."""
    q = rng.uniform(-PI, PI, n)
    if kit.stem == "scara_4dof":
        q[3] = rng.uniform(0.0, 0.2)
    return q


@pytest.mark.parametrize("kit", KITS, ids=lambda p: p.stem)
def test_dh_json_of_kit_rebuilds_the_independent_fk(kit):
    r = run_cli("dh", kit, "--json")
    assert r.exit_code == 0, r
    obj = json.loads(r.stdout)
    base, tool = np.array(obj["base"]), np.array(obj["tool"])
    rng = np.random.default_rng(21)
    for _ in range(10):
        q = _kit_q(kit, len(obj["joints"]), rng)
        T = base.copy()
        for qi, row in zip(q, obj["joints"]):
            revolute = row["type"] == "revolute"
            T = T @ _dh(row["theta"] + qi * revolute, row["d"] + qi * (not revolute), row["a"], row["alpha"])
        assert np.abs(T @ tool - independent_fk(kit.stem, q)).max() < 1e-12


@pytest.mark.parametrize("kit", [k for k in KITS if k.stem != "scara_4dof"], ids=lambda p: p.stem)
def test_ik_on_kit_reaches_a_pose_of_the_independent_fk(kit):
    n = load_hrdf_assembly(kit).chain().n_joints
    q0 = np.random.default_rng(8).uniform(-2, 2, n)
    T0 = independent_fk(kit.stem, q0)
    task = "full" if n >= 6 else "position"
    R = T0[:3, :3]  # URDF roll, pitch, yaw: R = Rz(yaw) Ry(pitch) Rx(roll)
    rpy = (math.atan2(R[2, 1], R[2, 2]), math.asin(-R[2, 0]), math.atan2(R[1, 0], R[0, 0]))
    assert np.abs((_rz(rpy[2]) @ _ry(rpy[1]) @ _rx(rpy[0]))[:3, :3] - R).max() < 1e-12
    target = " ".join(repr(float(v)) for v in (*T0[:3, 3], *rpy))
    r = run_cli("ik", kit, "--target", target, "--rad", "--task", task, "--json")
    assert r.exit_code == 0, r
    T = independent_fk(kit.stem, np.array(json.loads(r.stdout)["q"]))
    assert np.abs(T[:3, 3] - T0[:3, 3]).max() < 1e-6
    if task == "full":
        assert np.abs(T[:3, :3] - T0[:3, :3]).max() < 1e-6


@pytest.mark.parametrize("kit", KITS, ids=lambda p: p.stem)
def test_urdf_of_kit_has_the_independent_fk(tmp_path, kit):
    yourdfpy = pytest.importorskip("yourdfpy", reason="yourdfpy (an independent URDF reader, in the test extra) is not installed")
    out = tmp_path / f"{kit.stem}.urdf"
    r = run_cli("urdf", kit, "-o", out)
    assert r.exit_code == 0, r
    robot = yourdfpy.URDF.load(str(out), load_meshes=False, build_collision_scene_graph=False, load_collision_meshes=False)
    parents = {j.parent for j in robot.robot.joints}
    children = {j.child for j in robot.robot.joints}
    (root,) = parents - children
    moving = [j.name for j in robot.robot.joints if j.type != "fixed"]
    rng = np.random.default_rng(9)
    for _ in range(5):
        q = _kit_q(kit, len(moving), rng)
        robot.update_cfg(dict(zip(moving, q)))
        # the tool point: the leaf on the path of the last moving joint
        leaves = sorted(children - parents)
        poses = [robot.get_transform(leaf, root) for leaf in leaves]
        T = independent_fk(kit.stem, q)
        assert min(np.abs(P - T).max() for P in poses) < 1e-9
    if kit.stem == "scara_4dof":  # HRDF gives the quill no travel: URDF needs limits, the file says so
        (quill,) = [j for j in robot.robot.joints if j.type == "prismatic"]
        assert (quill.limit.lower, quill.limit.upper) == (-1.0, 1.0)
        assert "the source gives no travel for this prismatic joint" in out.read_text()


@pytest.mark.parametrize("kit", KITS, ids=lambda p: p.stem)
def test_plot_geometry_of_kit_ends_at_the_independent_fk(kit):
    from rmms_cli.plotting.figures import arm_geometry

    asm = load_hrdf_assembly(kit)
    rng = np.random.default_rng(10)
    for _ in range(5):
        q = _kit_q(kit, asm.chain().n_joints, rng)
        geo = arm_geometry(asm, q)
        T = independent_fk(kit.stem, q)
        assert np.abs(geo.points[-1] - T[:3, 3]).max() < 1e-12 and np.abs(geo.tool_frame - T).max() < 1e-12


@pytest.mark.parametrize("kit", KITS, ids=lambda p: p.stem)
def test_plot_of_kit_writes_a_picture(tmp_path, kit):
    pytest.importorskip("matplotlib", reason="matplotlib (the 'plot' extra) is not installed")
    out = tmp_path / f"{kit.stem}.png"
    r = run_cli("plot", kit, "-o", out, "--size", "400x300", "--workspace", "200")
    assert r.exit_code == 0, r
    raw = out.read_bytes()
    assert raw[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 5_000
