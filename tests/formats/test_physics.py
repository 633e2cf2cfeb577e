"""Catalog physics (issue 22): per-module ``mass``, ``com``, ``inertia`` and per-joint ``effort``, ``velocity``.

SI after loading whatever the file's units (a CoM in the length unit, a velocity in the angle unit per
second; mass, inertia and effort are SI in every file), the CoM and the mass of a parametric module as
formulas of its parameters, every number bounded, every mistake an error naming the key path and its
line, and the modules immutable with their bodies.
"""

from __future__ import annotations

import dataclasses
import math
import pickle
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmms_cli.dynamics.inertial import Inertial
from rmms_cli.formats.load import load_assembly
from rmms_cli.formats.yaml_schema import load_catalog
from rmms_cli.modular.assembly import JointModule, LinkModule, ParametricModule
from tests.conftest import CATALOG, run_cli

UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}
ANGLES = {"deg": math.pi / 180.0, "rad": 1.0}

TUBE_CATALOG = """\
units: {length: mm, angle: deg}
modules:
  tube:
    kind: link
    params: {extension: 300, twist: 0}
    L: "Trans(0, 0, 20) Trans({extension}, 0, 0) Rot(x, {twist}) Trans(0, 0, 20)"
    mass: "0.0015 * {extension} + 0.15"
    com: ["{extension} / 2", 0, "20 + {twist} / 90"]
    inertia: {ixx: 0.0002, iyy: 0.003, izz: 0.003}
  pitch:
    kind: joint
    joint: revolute
    Jo: "Trans(0, 0, 50) Rot(x, -90)"
    Ju: "Rot(x, 90) Trans(0, 0, 50)"
    limits: [-90, 90]
    effort: 12.5
    velocity: 90
    mass: 0.8
    com: [0, 10, 50]
    inertia: [0.0011, 0.0012, 0.0009, 0.0001, 0, 0]
  slide:
    kind: joint
    joint: prismatic
    Jo: I
    Ju: I
    limits: [0, 300]
    effort: 200
    velocity: 250
    mass: 2
"""


def catalog_file(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "cat.yaml"
    path.write_text(text)
    return path


def test_a_catalog_in_mm_and_deg_is_si_after_loading(tmp_path):
    cat = load_catalog(catalog_file(tmp_path, TUBE_CATALOG))
    pitch, slide = cat["pitch"], cat["slide"]
    assert isinstance(pitch, JointModule) and isinstance(slide, JointModule)
    assert pitch.effort == 12.5 and slide.effort == 200.0  # N·m and N whatever the units
    assert pitch.velocity == pytest.approx(math.pi / 2) and slide.velocity == pytest.approx(0.25)  # deg/s, mm/s -> rad/s, m/s
    assert pitch.mass == 0.8 and pitch.inertial.mass == 0.8
    np.testing.assert_allclose(pitch.inertial.com, [0.0, 0.01, 0.05])
    np.testing.assert_array_equal(pitch.inertial.inertia, [[0.0011, 0.0001, 0.0], [0.0001, 0.0012, 0.0], [0.0, 0.0, 0.0009]])
    # a mass alone is a point mass at the origin of the input frame
    np.testing.assert_array_equal(slide.inertial.com, np.zeros(3))
    np.testing.assert_array_equal(slide.inertial.inertia, np.zeros((3, 3)))


@settings(max_examples=40, deadline=None)
@given(
    unit=st.sampled_from(sorted(UNITS)),
    angle=st.sampled_from(sorted(ANGLES)),
    mass=st.floats(0.01, 50.0),
    com=st.tuples(*[st.floats(-500.0, 500.0)] * 3),
    moments=st.tuples(*[st.floats(0.01, 1.0)] * 3),
    effort=st.floats(0.1, 1e5),
    velocity=st.floats(0.1, 1000.0),
)
def test_the_numbers_come_back_in_si_in_any_unit(tmp_path_factory, unit, angle, mass, com, moments, effort, velocity):
    a, b, c = sorted(moments)
    c = min(c, a + b)  # a body: the largest principal moment at most the sum of the others
    text = (
        f"units: {{length: {unit}, angle: {angle}}}\n"
        "modules:\n"
        f"  j: {{kind: joint, joint: revolute, Jo: I, Ju: I, effort: {effort!r}, velocity: {velocity!r}, mass: {mass!r},\n"
        f"      com: [{com[0]!r}, {com[1]!r}, {com[2]!r}], inertia: [{a!r}, {b!r}, {c!r}, 0, 0, 0]}}\n"
    )
    m = load_catalog(catalog_file(tmp_path_factory.mktemp("cat"), text))["j"]
    assert m.mass == mass and m.effort == effort
    assert m.velocity == pytest.approx(velocity * ANGLES[angle], rel=1e-15)
    np.testing.assert_allclose(m.inertial.com, np.array(com) * UNITS[unit], rtol=1e-15)
    np.testing.assert_array_equal(np.diag(m.inertial.inertia), [a, b, c])


@settings(max_examples=30, deadline=None)
@given(extension=st.floats(0.0, 1000.0), twist=st.floats(-180.0, 180.0))
def test_a_parametric_mass_and_com_follow_the_parameters_in_file_units(tmp_path_factory, extension, twist):
    path = catalog_file(tmp_path_factory.mktemp("cat"), TUBE_CATALOG)
    arm = path.parent / "arm.yaml"
    arm.write_text(f"catalog: cat.yaml\nunits: {{length: mm, angle: deg}}\nsequence:\n  - pitch\n"
                   f"  - {{module: tube, params: {{extension: {extension!r}, twist: {twist!r}}}}}\n")
    tube = load_assembly(arm).stages[1].module
    assert isinstance(tube, LinkModule)
    assert tube.mass == pytest.approx(0.0015 * extension + 0.15, rel=1e-12) == tube.inertial.mass
    np.testing.assert_allclose(tube.inertial.com, [extension / 2 / 1000, 0.0, (20 + twist / 90) / 1000], rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(np.diag(tube.inertial.inertia), [0.0002, 0.003, 0.003])  # the catalog's, whatever the parameters


def test_the_catalog_entry_holds_the_body_at_its_defaults(tmp_path):
    entry = load_catalog(catalog_file(tmp_path, TUBE_CATALOG))["tube"]
    assert isinstance(entry, ParametricModule)
    assert entry.inertial.mass == pytest.approx(0.0015 * 300 + 0.15)
    np.testing.assert_allclose(entry.inertial.com, [0.15, 0.0, 0.02])
    again = entry.instantiate()  # at the defaults: the same body
    assert again.inertial.mass == entry.inertial.mass
    np.testing.assert_array_equal(again.inertial.com, entry.inertial.com)


def test_modules_hold_their_bodies_immutably(tmp_path):
    pitch = load_catalog(catalog_file(tmp_path, TUBE_CATALOG))["pitch"]
    with pytest.raises(ValueError):
        pitch.inertial.com[0] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        pitch.effort = 1.0  # type: ignore[misc]  # writing a frozen field is the point
    again = pickle.loads(pickle.dumps(pitch))
    assert again.effort == pitch.effort and again.inertial.mass == pitch.inertial.mass
    assert not again.inertial.com.flags.writeable
    # the mass is the body's: filled in from it, and a different one refused
    body = Inertial(1.5, np.array([0.0, 0.0, 0.1]))
    assert dataclasses.replace(pitch, inertial=body, mass=None).mass == 1.5
    with pytest.raises(ValueError, match="differs from the mass of its inertial"):
        dataclasses.replace(pitch, inertial=body)


def test_the_shipped_rmms_catalog_has_physics_for_every_module_and_says_it_is_illustrative():
    text = CATALOG.read_text()
    assert "ILLUSTRATIVE" in text.split("modules:")[0]
    for name, m in load_catalog(CATALOG).items():
        assert m.inertial is not None and m.mass > 0 and np.any(m.inertial.com != 0), name
        assert np.trace(m.inertial.inertia) > 0, name
        if isinstance(m, JointModule):
            assert m.effort is not None and m.velocity is not None, name


#: (what to change in TUBE_CATALOG, the message without its location)
ERRORS = {
    "com_not_three": (("com: [0, 10, 50]", "com: [0, 10]"), "modules.pitch.com: expected [x, y, z]"),
    "com_not_number": (("com: [0, 10, 50]", "com: [0, ten, 50]"), "modules.pitch.com[1]: centre of mass formula"),
    "com_huge": (("com: [0, 10, 50]", "com: [0, 1.0e12, 50]"), "modules.pitch.com[1]: expected a finite number"),
    "com_without_mass": (("    mass: 0.8\n", ""), "modules.pitch.com: a centre of mass needs the module's mass"),
    "inertia_without_mass": (("    mass: 2\n", "    inertia: [1, 1, 1, 0, 0, 0]\n"), "modules.slide.inertia: an inertia needs the module's mass"),
    "inertia_five": (("[0.0011, 0.0012, 0.0009, 0.0001, 0, 0]", "[0.0011, 0.0012, 0.0009, 0.0001, 0]"), "modules.pitch.inertia: expected [ixx, iyy, izz, ixy, ixz, iyz]"),
    "inertia_triangle": (("[0.0011, 0.0012, 0.0009, 0.0001, 0, 0]", "[0.0011, 0.0012, 0.0099, 0, 0, 0]"), "modules.pitch.inertia: the inertia"),
    "inertia_negative": (("[0.0011, 0.0012, 0.0009, 0.0001, 0, 0]", "[-0.001, 0.0012, 0.0009, 0, 0, 0]"), "modules.pitch.inertia: the inertia"),
    "inertia_unknown_key": (("{ixx: 0.0002, iyy: 0.003, izz: 0.003}", "{ixx: 0.0002, iyy: 0.003, izz: 0.003, jxy: 0}"), "modules.tube.inertia.jxy: unknown key"),
    "inertia_missing_moment": (("{ixx: 0.0002, iyy: 0.003, izz: 0.003}", "{ixx: 0.0002, iyy: 0.003}"), "modules.tube.inertia.izz: missing required field"),
    "effort_negative": (("effort: 12.5", "effort: -1"), "modules.pitch.effort: expected an effort limit > 0"),
    "effort_huge": (("effort: 12.5", "effort: 1.0e7"), "modules.pitch.effort: expected an effort limit > 0 of at most 1e+06"),
    "effort_text": (("effort: 12.5", "effort: strong"), "modules.pitch.effort: expected a number"),
    "effort_on_a_link": (("    mass: \"0.0015", "    effort: 3\n    mass: \"0.0015"), "modules.tube.effort: unknown key 'effort'"),
    "com_placeholder": (("\"{extension} / 2\"", "\"{length} / 2\""), "modules.tube.com[0]: placeholder {length} has no parameter"),
    "com_placeholder_in_plain_module": (("com: [0, 10, 50]", "com: [0, \"{h}\", 50]"), "modules.pitch.com[1]: centre of mass formula '{h}': a {placeholder} at character 2 is not allowed here"),
    "parametric_mass_out_of_range": (("extension: 300, twist", "extension: -300, twist"), "the mass of module 'tube' is -0.3 kg"),
}


@pytest.mark.parametrize("case", sorted(ERRORS))
def test_errors_name_the_key_path_and_its_line(tmp_path, case):
    (old, new), message = ERRORS[case]
    assert old in TUBE_CATALOG
    catalog_file(tmp_path, TUBE_CATALOG.replace(old, new, 1))
    (tmp_path / "arm.yaml").write_text("catalog: cat.yaml\nsequence: [pitch, tube, slide]\n")
    r = run_cli("dh", tmp_path / "arm.yaml")
    assert r.exit_code == 2 and r.stdout == "", r
    assert r.stderr.count("\n") == 1, r.stderr
    assert message in re.sub(r" \(line \d+\)", "", r.stderr), r.stderr
    located = re.search(r"cat\.yaml: ([^ ]+) \(line (\d+)\): ", r.stderr)
    if located:  # the line shown holds the key (or, for a missing key, the mapping it is missing from)
        keys = [k.rstrip("]") for k in re.split(r"[.\[]", located.group(1)) if not k.rstrip("]").isdigit()]
        text = (tmp_path / "cat.yaml").read_text().splitlines()[int(located.group(2)) - 1]
        assert keys[-1] in text or ("missing" in r.stderr and keys[-2] in text), (r.stderr, text)
