"""HRDF carries the elements' bodies (issue 22): overrides and offsets read as HRDF 1.6.0 says, written back, round trips.

HRDF 1.6.0 ("Offsetting and overwriting dynamic properties"): ``mass``, ``com_trans``, ``com_rot`` and
``ixx`` ... ``iyz`` replace the library's values of a built-in element, ``mass_offset`` and
``com_trans_offset`` add to them; a ``<rigid-body>`` has the same attributes on the zero body, a
``<joint>`` is massless. The properties checked here follow from those rules and from rigid-body
mechanics, not from rmms's output: an override is the value written, an offset adds to the catalog's
value, a rotated CoM frame keeps the principal moments, and a kit written by ``rmms hrdf`` and read
back gives the same gravity torques at random q as the assembly it was written from.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rmms_cli.dh.generation import generate_dh
from rmms_cli.dynamics.inertial import Inertial
from rmms_cli.dynamics.links import link_inertials, module_inertials
from rmms_cli.dynamics.rnea import gravity_torque
from rmms_cli.errors import RmmsInputError
from rmms_cli.formats.hrdf import (
    assembly_to_hrdf,
    hebi_catalog,
    hrdf_to_assembly,
    link_module_name,
    load_hrdf_assembly,
    parse_hrdf,
)
from rmms_cli.formats.hrdf_physics import element_inertial, module_body, override_attributes
from rmms_cli.formats.load import load_assembly
from rmms_cli.modular.assembly import Assembly, Stage, modular_fk
from rmms_cli.spatial import se3
from tests.conftest import CONFIGS, run_cli
from tests.dynamics.arms import inertials

PI = math.pi
G = np.array([0.0, 0.0, -9.81])


def _kit(tmp_path: Path, body: str, name: str = "kit.hrdf") -> Path:
    path = tmp_path / name
    path.write_text(f'<robot version="1.6.0">\n{body}\n</robot>\n')
    return path


def _body_close(a: Inertial | None, b: Inertial | None, tol: float = 1e-12) -> bool:
    if a is None or b is None:
        return a is b
    return abs(a.mass - b.mass) <= tol and np.abs(a.com - b.com).max() <= tol and np.abs(a.inertia - b.inertia).max() <= tol


def _gravity(assembly: Assembly, q: np.ndarray, gravity: np.ndarray = G) -> np.ndarray:
    dh = generate_dh(assembly.chain(), assembly.name)
    return gravity_torque(dh, link_inertials(assembly, module_inertials(assembly), dh), q, gravity)


def _attrs_text(attrs: dict[str, str]) -> str:
    return " ".join(f'{k}="{v}"' for k, v in attrs.items())


# ------------------------------------------------------------------ the rules, on bodies


@settings(max_examples=60, deadline=None)
@given(lib=inertials(), mass=st.floats(0.0, 20.0), offset=st.floats(-0.005, 5.0), dc=st.tuples(*[st.floats(-0.1, 0.1)] * 3))
def test_overrides_replace_and_offsets_add(lib, mass, offset, dc):
    assert element_inertial(lib, {}) is lib
    over = element_inertial(lib, {"mass": mass})
    assert over.mass == mass and np.array_equal(over.com, lib.com)
    added = element_inertial(lib, {"mass_offset": offset, "com_trans_offset": np.array(dc)})
    assert math.isclose(added.mass, lib.mass + offset, abs_tol=1e-15)
    assert np.allclose(added.com, lib.com + np.array(dc), atol=1e-15, rtol=0)
    assert np.array_equal(added.inertia, lib.inertia)  # an offset moves the mass, the inertia about the CoM stays
    moved = element_inertial(lib, {"com_trans": np.array(dc)})
    assert np.array_equal(moved.com, np.array(dc)) and moved.mass == lib.mass


@settings(max_examples=60, deadline=None)
@given(body=inertials(), rpy=st.tuples(*[st.floats(-PI, PI)] * 3))
def test_inertia_in_a_rotated_com_frame_is_turned_into_the_input_frame(body, rpy):
    """``i**`` are given in the CoM frame ``com_rot``: the input-frame inertia is R I Rᵀ, with the same principal moments."""
    R = se3.rpy_to_matrix(*rpy)[:3, :3]
    I = body.inertia
    six = {"ixx": I[0, 0], "iyy": I[1, 1], "izz": I[2, 2], "ixy": I[0, 1], "ixz": I[0, 2], "iyz": I[1, 2]}
    out = element_inertial(Inertial(1.0), {"mass": body.mass, "com_rot": R, "inertia": six})
    assert np.allclose(R.T @ out.inertia @ R, I, atol=1e-15, rtol=1e-12)
    assert np.allclose(np.linalg.eigvalsh(out.inertia), np.linalg.eigvalsh(I), atol=1e-15, rtol=1e-12)


def test_a_single_inertia_attribute_overrides_one_entry_of_the_library_inertia():
    lib = Inertial(0.3, np.array([0.01, 0.0, 0.02]), np.diag([1e-4, 2e-4, 2.5e-4]))
    out = element_inertial(lib, {"inertia": {"izz": 1.5e-4}})
    assert np.array_equal(out.inertia, np.diag([1e-4, 2e-4, 1.5e-4])) and out.mass == lib.mass


@settings(max_examples=60, deadline=None)
@given(body=inertials(), lib=st.none() | inertials())
def test_the_written_override_attributes_read_back_as_the_body(tmp_path_factory, body, lib):
    """override_attributes writes what element_inertial, through the HRDF reader, turns back into the body."""
    attrs = override_attributes(body, lib)
    path = _kit(tmp_path_factory.mktemp("kit"), f'<actuator type="X5-4" {_attrs_text(attrs)}/>')
    (element,) = parse_hrdf(path).elements
    back = element_inertial(lib, element.values.get("dynamics", {}))
    assert _body_close(back, body, 1e-12 * max(1.0, body.mass))


def test_the_written_attributes_are_only_the_changed_ones():
    lib = Inertial(0.36, np.array([-0.0142, -0.0031, 0.0165]), np.diag([1.5e-4, 2.55e-4, 3.5e-4]))
    assert override_attributes(lib, lib) == {}
    assert override_attributes(dataclasses.replace(lib, mass=0.5), lib) == {"mass": "0.5"}
    assert set(override_attributes(dataclasses.replace(lib, com=np.zeros(3)), lib)) == {"com_trans"}


# ------------------------------------------------------------------ reading kits


def test_kit_elements_get_the_catalog_bodies_with_the_files_changes(tmp_path):
    cat = hebi_catalog()
    path = _kit(tmp_path, '<actuator type="X5-4" mass_offset="0.1" com_trans_offset="0 0 0.01"/>\n'
                          '<link type="X5" extension="0.3" twist="0" mass="0.5" com_trans="0.1 0 0.02"/>\n'
                          '<actuator type="X5-1"/>\n'
                          '<rigid-body mass="0.2" com_trans="0 0 0.03" ixx="1e-4" iyy="1e-4" izz="1e-4" output_trans="0 0 0.05"/>\n'
                          '<joint axis="tz"/>\n'
                          '<end-effector type="Custom" mass="0.3" com_trans="0 0 0.04" output_trans="0 0 0.1"/>')
    a = load_hrdf_assembly(path)
    x54 = module_body(cat["X5-4"])
    m = [module_body(s.module) for s in a.stages]
    assert math.isclose(m[0].mass, x54.mass + 0.1) and np.allclose(m[0].com, x54.com + [0, 0, 0.01], atol=1e-15, rtol=0)
    assert np.array_equal(m[0].inertia, x54.inertia)
    assert m[1].mass == 0.5 and np.array_equal(m[1].com, [0.1, 0, 0.02])
    assert _body_close(m[2], module_body(cat["X5-1"]))  # no attribute: the catalog's body
    assert m[3].mass == 0.2 and np.array_equal(m[3].com, [0, 0, 0.03]) and np.array_equal(m[3].inertia, np.diag([1e-4] * 3))
    assert m[4].mass == 0.0  # <joint>: a massless degree of freedom
    assert a.stages[5].module.name == "Custom" and m[5].mass == 0.3 and np.array_equal(m[5].com, [0, 0, 0.04])
    assert np.array_equal(a.tool, np.eye(4))  # the Custom module carries the end-effector frame
    Q = np.random.default_rng(0).uniform(-1, 1, (5, 3))
    plain = load_hrdf_assembly(_kit(tmp_path, '<actuator type="X5-4"/><link type="X5" extension="0.3" twist="0"/><actuator type="X5-1"/>'
                                              '<rigid-body mass="0" output_trans="0 0 0.05"/><joint axis="tz"/>'
                                              '<end-effector type="Custom" output_trans="0 0 0.1"/>', "plain.hrdf"))
    assert np.abs(modular_fk(a.chain(), Q) - modular_fk(plain.chain(), Q)).max() < 1e-15  # bodies change no frame


def test_a_massless_custom_end_effector_stays_the_tool(tmp_path):
    a = load_hrdf_assembly(_kit(tmp_path, '<actuator type="X5-4"/><end-effector type="Custom" mass="0" output_trans="0 0 0.1"/>'))
    assert [s.module.name for s in a.stages] == ["X5-4"] and np.array_equal(a.tool, se3.trans(0, 0, 0.1))


@pytest.mark.parametrize("body, message", [
    ('<actuator type="X5-4" mass_offset="-1"/>', "after mass_offset=-1: expected at least 0"),
    ('<actuator type="X5-4" ixx="-1" iyy="1" izz="1"/>', "<actuator type='X5-4'> (element 1)"),
])
def test_bodies_that_are_not_physical_are_refused(tmp_path, body, message):
    r = run_cli("dh", _kit(tmp_path, body))
    assert r.exit_code == 2 and message in r.stderr and len(r.stderr.strip().splitlines()) == 1, r


# ------------------------------------------------------------------ round trips


def _random_x_arm(data: st.DataObject) -> Assembly:
    """A random X-series arm (actuator, then a bracket or a link, ...) with twists and, on some modules, a body of its own."""
    cat = hebi_catalog()
    n = data.draw(st.integers(1, 4))
    stages = []

    def maybe_body(module):
        if data.draw(st.booleans()):
            return module
        body = data.draw(inertials(max_mass=3.0))
        return dataclasses.replace(module, inertial=body, mass=body.mass)

    for j in range(n):
        stages.append(Stage(module=maybe_body(cat[data.draw(st.sampled_from(["X5-1", "X5-9", "X8-16"]))]), sigma=data.draw(st.floats(-PI, PI))))
        if j < n - 1:
            if data.draw(st.booleans()):
                stages.append(Stage(module=maybe_body(cat[data.draw(st.sampled_from(["X5LightLeft", "X5HeavyRightOutside"]))])))
            else:
                name = link_module_name("X5", data.draw(st.sampled_from(["RightAngle", "Inline"])), data.draw(st.sampled_from(["RightAngle", "Inline"])))
                link = cat[name].instantiate({"extension": data.draw(st.floats(0.0, 1.0)), "twist": data.draw(st.floats(-PI, PI))})
                stages.append(Stage(module=maybe_body(link)))
    if data.draw(st.booleans()):
        stages.append(Stage(module=maybe_body(cat["X5Parallel"])))
    tool = se3.trans(*data.draw(st.tuples(*[st.floats(-0.2, 0.2)] * 3))) @ se3.rot("x", data.draw(st.floats(-PI, PI)))
    return Assembly(name="random", stages=tuple(stages), base=se3.trans(0.1, 0, 0.2) @ se3.rot("x", 0.4), tool=tool)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.data())
def test_rmms_hrdf_rmms_keeps_every_body_and_the_gravity_torques(tmp_path, data):
    asm = _random_x_arm(data)
    path = tmp_path / "random.hrdf"
    path.write_text(assembly_to_hrdf(asm))
    back = load_hrdf_assembly(path)
    ours = [module_body(s.module) for s in asm.stages]
    theirs = [module_body(s.module) for s in back.stages if not s.module.name.startswith("rigid_body_")]  # the sigmas are massless rigid bodies
    assert len(ours) == len(theirs) and all(_body_close(a, b, 1e-12) for a, b in zip(ours, theirs))
    n = asm.chain().n_joints
    Q = np.random.default_rng(1).uniform(-PI, PI, (8, n))
    for gravity in (G, np.array([1.5, -2.0, -9.0])):
        ref = _gravity(asm, Q, gravity)
        assert np.abs(_gravity(back, Q, gravity) - ref).max() <= 1e-12 * max(1.0, np.abs(ref).max())


@pytest.mark.parametrize("config", ["rmms_6dof.yaml", "cylindrical_rppr.yaml"])
def test_generic_joint_modules_keep_their_housing_before_the_joint(tmp_path, config):
    """A generic joint module's body rides on the link before its joint (dynamics/links.py): its HRDF rigid body comes before the <joint>."""
    asm = load_assembly(CONFIGS / config)
    out = tmp_path / "arm.hrdf"
    out.write_text(assembly_to_hrdf(asm))
    back = load_hrdf_assembly(out)
    n = asm.chain().n_joints
    Q = np.random.default_rng(3).uniform(-1, 1, (10, n))
    ref = _gravity(asm, Q)
    assert np.abs(ref).max() > 0.1  # the arm has masses that load its joints
    assert np.abs(_gravity(back, Q) - ref).max() <= 1e-12 * np.abs(ref).max()


def test_import_hrdf_yaml_keeps_the_bodies(tmp_path):
    """rmms import-hrdf writes a changed catalog module as a module of its own; the YAML gives the kit's torques."""
    kit = _kit(tmp_path, '<actuator type="X5-4" mass_offset="0.1"/>\n<bracket type="X5LightLeft" com_trans="0 0.02 0.01"/>\n'
                         '<actuator type="X5-1"/>\n<link type="X5" extension="0.3" twist="pi/2" mass="0.4"/>\n'
                         '<actuator type="X5-1"/>\n<rigid-body mass="0.2" com_trans="0 0 0.03" izz="2e-4" ixx="1e-4" iyy="1e-4" output_trans="0 0 0.05"/>\n'
                         '<end-effector type="Custom" mass="0.3" com_trans="0 0 0.04" output_trans="0 0 0.1" output_rot="Rx(0.3)"/>')
    yml = tmp_path / "kit.yaml"
    r = run_cli("import-hrdf", kit, "-o", yml)
    assert r.exit_code == 0, r
    doc = yaml.safe_load(yml.read_text())
    assert "X5-4_1" in doc["modules"] and doc["modules"]["X5-4_1"]["effort"] == hebi_catalog()["X5-4"].effort
    a, b = load_hrdf_assembly(kit), load_assembly(yml)
    Q = np.random.default_rng(4).uniform(-PI, PI, (10, 3))
    ref = _gravity(a, Q, np.array([0.5, 1.0, -9.81]))
    assert np.abs(ref).max() > 0.1
    assert np.abs(_gravity(b, Q, np.array([0.5, 1.0, -9.81])) - ref).max() <= 1e-12 * np.abs(ref).max()
    assert np.abs(modular_fk(a.chain(), Q) - modular_fk(b.chain(), Q)).max() < 1e-12


def test_kit_torques_need_no_mass_from_the_user():
    """Every element of the shipped kits has a body (the catalog's, the rigid bodies', massless joints): the torques exist."""
    for kit in sorted((CONFIGS / "hebi").glob("*.hrdf")):
        a = hrdf_to_assembly(parse_hrdf(kit))
        assert all(module_body(s.module) is not None for s in a.stages), kit
        q = np.zeros(a.chain().n_joints)
        assert np.isfinite(_gravity(a, q)).all()


def test_refuses_a_mass_with_a_mass_offset(tmp_path):
    r = run_cli("dh", _kit(tmp_path, '<actuator type="X5-4" mass="1" mass_offset="0.1"/>'))
    assert r.exit_code == 2 and "give either 'mass' or 'mass_offset', not both" in r.stderr, r
    with pytest.raises(RmmsInputError):
        element_inertial(Inertial(0.1), {"mass_offset": -0.2})
