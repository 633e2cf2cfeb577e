"""Parametric catalog modules (issue 12, section 1): defaults, per-use overrides, units, mass, errors."""

from __future__ import annotations

import math
import re
import textwrap
from pathlib import Path

import numpy as np
import pytest

from rmms_cli.errors import RmmsInputError
from rmms_cli.formats.load import load_assembly
from rmms_cli.formats.yaml_schema import load_catalog
from rmms_cli.modular.assembly import JointModule, LinkModule, ParametricModule, modular_fk
from tests.conftest import CONFIGS, run_cli


def _rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def _rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def _t(x, y, z):
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def x5_link(ext, twist):
    return _t(0, 0, 0.02) @ _t(ext, 0, 0) @ _rx(twist) @ _t(0, 0, 0.02)


CATALOG = """\
units: {length: m, angle: deg}
modules:
  X5_link:
    kind: link
    params: {extension: 0.325, twist: 0}
    L: "Trans(0, 0, 0.02) Trans({extension}, 0, 0) Rot(x, {twist}) Trans(0, 0, 0.02)"
    mass: "0.4 * ({extension} + 0.03) + 0.26"
  lift:
    kind: joint
    joint: revolute
    params: {h: 0.05, tilt: 0}
    Jo: "Trans(0, 0, {h}) Rot(y, {tilt})"
    Ju: "Trans(0, 0, { h })"
    limits: [-90, 90]
    mass: 0.5
  plain:
    kind: link
    L: "Trans(0, 0, 0.1)"
    mass: 0.25
"""


def _files(tmp_path: Path, assembly: str, catalog: str = CATALOG) -> Path:
    (tmp_path / "cat.yaml").write_text(catalog)
    path = tmp_path / "arm.yaml"
    path.write_text(textwrap.dedent(assembly))
    return path


def test_defaults_and_overrides(tmp_path):
    arm = _files(tmp_path, """\
        catalog: cat.yaml
        sequence:
          - lift
          - X5_link
          - {module: X5_link, params: {extension: 0.4, twist: 90}}
          - {module: lift, sigma: 30, params: {tilt: 45}}
          - plain
        """)
    asm = load_assembly(arm)
    mods = [s.module for s in asm.stages]
    assert mods[1].params == {"extension": 0.325, "twist": 0.0}
    assert mods[2].params == pytest.approx({"extension": 0.4, "twist": math.pi / 2})
    assert np.abs(mods[2].L - x5_link(0.4, math.pi / 2)).max() < 1e-15
    q = np.array([0.3, -0.6])
    def lift(h: float, tilt: float, qj: float) -> np.ndarray:
        return _t(0, 0, h) @ _ry(tilt) @ _rz(qj) @ _t(0, 0, h)

    T = lift(0.05, 0, q[0]) @ x5_link(0.325, 0) @ x5_link(0.4, math.pi / 2) @ _rz(math.radians(30))
    T = T @ lift(0.05, math.pi / 4, q[1]) @ _t(0, 0, 0.1)
    assert np.abs(modular_fk(asm.chain(), q) - T).max() < 1e-15
    # masses: the link mass formula of the catalog, summed by Assembly.mass()
    assert mods[1].mass == pytest.approx(0.4 * 0.355 + 0.26)
    assert mods[2].mass == pytest.approx(0.4 * 0.43 + 0.26)
    assert asm.mass() == pytest.approx(0.5 + 0.402 + 0.432 + 0.5 + 0.25)


def _ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1.0]])


def test_units_of_the_place_and_of_the_file(tmp_path):
    """A catalog in mm/rad, an assembly in cm/deg: each value is read in the units of the file it is written in."""
    catalog = CATALOG.replace("units: {length: m, angle: deg}", "units: {length: mm, angle: rad}").replace(
        "params: {extension: 0.325, twist: 0}", "params: {extension: 325, twist: 0}").replace(
        "Trans(0, 0, 0.02) Trans({extension}", "Trans(0, 0, 20) Trans({extension}").replace(
        "Rot(x, {twist}) Trans(0, 0, 0.02)", "Rot(x, {twist}) Trans(0, 0, 20)").replace(
        '"0.4 * ({extension} + 0.03) + 0.26"', '"0.4 * ({extension} / 1000 + 0.03) + 0.26"').replace(
        "params: {h: 0.05, tilt: 0}", "params: {h: 50, tilt: 0}").replace("limits: [-90, 90]", "limits: [-1.5, 1.5]").replace(
        "Trans(0, 0, 0.1)", "Trans(0, 0, 100)")
    arm = _files(tmp_path, """\
        catalog: cat.yaml
        units: {length: cm, angle: deg}
        sequence:
          - lift
          - {module: X5_link, params: {extension: 40, twist: 90}}
          - X5_link
        """, catalog)
    mods = [s.module for s in load_assembly(arm).stages]
    assert mods[1].params == pytest.approx({"extension": 0.4, "twist": math.pi / 2})
    assert np.abs(mods[1].L - x5_link(0.4, math.pi / 2)).max() < 1e-15
    assert np.abs(mods[2].L - x5_link(0.325, 0.0)).max() < 1e-15
    assert mods[1].mass == pytest.approx(0.4 * 0.43 + 0.26)  # the formula sees the catalog's unit (mm)
    assert mods[0].limits == (-1.5, 1.5)


def test_library_instantiate_is_a_pure_function():
    cat = load_catalog(CONFIGS.parent / "modules_db" / "hebi.yaml")
    entry = cat["X5_link"]
    assert isinstance(entry, ParametricModule)
    a = entry.instantiate({"extension": 0.2, "twist": math.pi})
    b = entry.instantiate({"extension": 0.2, "twist": math.pi})
    assert isinstance(a, LinkModule) and np.array_equal(a.L, b.L)
    assert np.abs(a.L - x5_link(0.2, math.pi)).max() < 1e-15
    assert entry.defaults == {"extension": 0.325, "twist": 0.0}  # unchanged by use
    assert entry.kinds == {"extension": "length", "twist": "angle"}
    # a search converts its values in its own file's units
    assert entry.scale("twist", 1.0, math.pi / 180) == pytest.approx(math.pi / 180)
    with pytest.raises(RmmsInputError, match="has no parameter 'extnsion' \\(did you mean 'extension'\\?\\)"):
        entry.instantiate({"extnsion": 0.2})
    with pytest.raises(RmmsInputError, match="must be a finite number"):
        entry.instantiate({"extension": float("nan")})


ERRORS = {
    "undeclared_override": ("- {module: X5_link, params: {extension: 0.4, twisst: 9}}", CATALOG,
                            "arm.yaml: sequence[0].params.twisst: unknown key 'twisst' (did you mean 'twist'?); allowed: extension, twist"),
    "non_number_override": ("- {module: X5_link, params: {extension: long}}", CATALOG,
                            "arm.yaml: sequence[0].params.extension: expected a number, got str 'long'"),
    "params_on_plain_module": ("- {module: plain, params: {extension: 0.4}}", CATALOG,
                               "arm.yaml: sequence[0].params: module 'plain' takes no parameters"),
    "huge_override": ("- {module: X5_link, params: {extension: 1.0e12}}", CATALOG,
                      "sequence[0].params.extension: expected a finite number of magnitude at most 1e+09"),
    "placeholder_without_parameter": ("- X5_link", CATALOG.replace("Rot(x, {twist})", "Rot(x, {twists})"),
                                      "cat.yaml: modules.X5_link.L: placeholder {twists} has no parameter (declared parameters: extension, twist)"),
    "placeholder_in_plain_module": ("- plain", CATALOG.replace('L: "Trans(0, 0, 0.1)"', 'L: "Trans(0, 0, {z})"'),
                                    "cat.yaml: modules.plain.L: placeholder {z} has no parameter (declared parameters: none)"),
    "non_number_default": ("- X5_link", CATALOG.replace("extension: 0.325", "extension: long"),
                           "cat.yaml: modules.X5_link.params.extension: expected a number, got str 'long'"),
    "length_and_angle": ("- X5_link", CATALOG.replace("Rot(x, {twist})", "Rot(x, {extension})"),
                         "parameter {extension} is used both as a length (in Trans) and as an angle (in Rot)"),
    "bad_name": ("- X5_link", CATALOG.replace("params: {extension: 0.325, twist: 0}", "params: {extension: 0.325, twist: 0, 2x: 1}"),
                 "cat.yaml: modules.X5_link.params.2x: a parameter name is a letter"),
    "mass_placeholder": ("- X5_link", CATALOG.replace("({extension} + 0.03)", "({length} + 0.03)"),
                         "cat.yaml: modules.X5_link.mass: placeholder {length} has no parameter"),
    "negative_mass": ("- plain", CATALOG.replace("mass: 0.25", "mass: -1"), "cat.yaml: modules.plain.mass: expected a mass from 0 to 10000 kg"),
    "mass_not_number": ("- plain", CATALOG.replace("mass: 0.25", "mass: [1]"), "cat.yaml: modules.plain.mass: expected a number"),
    "mass_formula_syntax": ("- X5_link", CATALOG.replace("0.4 * ({extension}", "0.4 ** ({extension}"),
                            "cat.yaml: modules.X5_link.mass: mass formula"),
    "bad_literal_with_params": ("- X5_link", CATALOG.replace("Trans(0, 0, 0.02) Trans({extension}", "Trans(0, 0, 2e9) Trans({extension}"),
                                "cat.yaml: modules.X5_link.L: a Trans() component must be a finite number"),
    "params_not_mapping": ("- X5_link", CATALOG.replace("params: {extension: 0.325, twist: 0}", "params: [extension]"),
                           "cat.yaml: modules.X5_link.params: expected a mapping"),
}


@pytest.mark.parametrize("case", sorted(ERRORS))
def test_errors_name_the_key_path(tmp_path, case):
    item, catalog, message = ERRORS[case]
    arm = _files(tmp_path, f"catalog: cat.yaml\nsequence:\n  {item}\n  - lift\n", catalog)
    r = run_cli("dh", arm)
    assert r.exit_code == 2, r
    assert r.stderr.count("\n") == 1
    # "<file>: <key path> (module N, line L): <what>": the message without its location, and the location right
    located = re.search(r"(\w+\.yaml): ([^ ]+) \((?:module \d+, )?line (\d+)\): ", r.stderr)
    assert message in re.sub(r" \((?:module \d+, )?line \d+\)", "", r.stderr), r.stderr
    if located:
        name, key_path, line = located.group(1), located.group(2), int(located.group(3))
        last_key = re.split(r"[.\[]", key_path)[-1].rstrip("]")
        text = (tmp_path / name).read_text().splitlines()[line - 1]
        assert (last_key if not last_key.isdigit() else "- ") in text, (r.stderr, text)


def test_existing_catalogs_and_assemblies_are_unchanged(tmp_path):
    """Modules without params are plain modules as before, and carry no mass unless given."""
    cat = load_catalog(CONFIGS.parent / "modules_db" / "rmms.yaml")
    assert all(isinstance(m, (LinkModule, JointModule)) and m.params is None for m in cat.values())
    asm = load_assembly(CONFIGS / "rmms_7dof.yaml")  # the catalog gives every module a mass (illustrative)
    assert asm.mass() == pytest.approx(sum(cat[s.module.name].mass for s in asm.stages))
    (tmp_path / "cat.yaml").write_text("modules:\n  j: {kind: joint, joint: revolute, Jo: I, Ju: I}\n  l: {kind: link, L: I}\n")
    assert all(m.mass is None and m.inertial is None for m in load_catalog(tmp_path / "cat.yaml").values())


def test_hebi_arm_mass_sums_the_catalog_masses(tmp_path):
    arm = tmp_path / "arm.yaml"
    arm.write_text(f"catalog: {CONFIGS.parent / 'modules_db' / 'hebi.yaml'}\n"
                   "sequence: [X8-9, X5HeavyRightOutside, X8-16, {module: X5_link, params: {extension: 0.5}}, X5-9]\n")
    assert load_assembly(arm).mass() == pytest.approx(0.48 + 0.215 + 0.5 + (0.4 * 0.5 + 0.199) + 0.36)
