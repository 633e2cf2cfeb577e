"""``rmms torque`` (issue 22): torques of arms computed by hand, exit codes, the JSON object, input errors.

The hand-computable arm is planar: two pitch joints about the world y axis (``Jo = Rot(x, -90)`` turns z
onto y), each followed by a bar along x. With the joints at q1, q2 a point at distance r along bar 1 is at
height ``-r sin q1``, along bar 2 at ``-(a sin q1 + r sin(q1 + q2))``. The potential is
``U = m g z``, and the torque that holds the arm is ``τ = ∂U/∂q`` (the sign of Pinocchio and HEBI), so
with g = 9.81 (gravity along -z):

    τ1 = -g [m1 r1 cos q1 + (h2 + m2 + P) a cos q1 + (m2 r2 + P b) cos(q1 + q2)],
    τ2 = -g (m2 r2 + P b) cos(q1 + q2),

for bar masses m1, m2 with their CoMs at r1, r2, joint 2's housing h2 at the end of bar 1 (length a),
and a payload P at the tool point at the end of bar 2 (length b).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmms_cli.arm import load_arm
from rmms_cli.dynamics.inertial import Inertial
from rmms_cli.errors import RmmsInputError
from tests.conftest import CONFIGS, run_cli

G = 9.81
M1, R1, A = 2.0, 0.25, 0.5  # bar 1: mass (kg), CoM and length (m)
M2, R2, B = 1.0, 0.2, 0.4  # bar 2
H2 = 0.5  # joint 2's housing (kg), at its input connector: the end of bar 1
EFFORT1, EFFORT2 = 30.0, 10.0

CATALOG = f"""\
units: {{length: m, angle: deg}}
modules:
  pitch1: {{kind: joint, joint: revolute, Jo: "Rot(x, -90)", Ju: "Rot(x, 90)", limits: [-180, 180], effort: {EFFORT1}, velocity: 90, mass: 0}}
  pitch2: {{kind: joint, joint: revolute, Jo: "Rot(x, -90)", Ju: "Rot(x, 90)", limits: [-180, 180], effort: {EFFORT2}, mass: {H2}}}
  bar1: {{kind: link, L: "Trans({A}, 0, 0)", mass: {M1}, com: [{R1}, 0, 0], inertia: [0.001, 0.002, 0.002, 0, 0, 0]}}
  bar2: {{kind: link, L: "Trans({B}, 0, 0)", mass: {M2}, com: [{R2}, 0, 0]}}
  massless: {{kind: link, L: "Trans(0.1, 0, 0)"}}
sequence: [pitch1, bar1, pitch2, bar2]
"""


def hand_torque(q1: float, q2: float, payload: float = 0.0, reach: float = B) -> np.ndarray:
    """The module docstring's formula; ``reach`` is the payload's lever along bar 2 (its CoM offset added)."""
    outer = (M2 * R2 + payload * reach) * math.cos(q1 + q2)
    return -G * np.array([M1 * R1 * math.cos(q1) + (H2 + M2 + payload) * A * math.cos(q1) + outer, outer])


@pytest.fixture
def arm_file(tmp_path) -> Path:
    path = tmp_path / "planar.yaml"
    path.write_text(CATALOG)
    return path


def torque_json(*args: object) -> tuple[int, dict]:
    r = run_cli("torque", *args, "--json")
    assert r.exit_code in (0, 3), r
    return r.exit_code, json.loads(r.stdout)


@settings(max_examples=25, deadline=None)
@given(q1=st.floats(-180, 180), q2=st.floats(-180, 180), payload=st.floats(0, 3), offset=st.floats(-0.1, 0.1))
def test_the_torques_of_the_planar_arm_are_the_hand_formula(tmp_path_factory, q1, q2, payload, offset):
    path = tmp_path_factory.mktemp("arm") / "planar.yaml"
    path.write_text(CATALOG)
    code, out = torque_json(path, "--q", f"{q1} {q2}", "--payload", payload, "--payload-com", f"{offset} 0 0")
    expected = hand_torque(math.radians(q1), math.radians(q2), payload, B + offset)
    np.testing.assert_allclose(out["tau"], expected, rtol=1e-9, atol=1e-9)
    load = np.abs(expected) / [EFFORT1, EFFORT2]
    np.testing.assert_allclose(out["load"], load, rtol=1e-9, atol=1e-12)
    assert out["ok"] == bool(np.all(load <= 1.0))
    assert code == (0 if out["ok"] else 3)


def test_json_has_exactly_the_keys_and_si_units(arm_file):
    code, out = torque_json(arm_file, "--q", "90 0")
    assert list(out) == ["q", "tau", "effort", "load", "ok"]
    assert out["q"] == pytest.approx([math.pi / 2, 0.0])
    assert out["effort"] == [EFFORT1, EFFORT2]
    assert code == 0 and out["ok"] is True
    np.testing.assert_allclose(out["tau"], [0.0, 0.0], atol=1e-12)  # hanging straight down: no torque


def test_over_an_effort_limit_exits_3_and_the_table_says_which_joint(arm_file):
    # horizontal arm, 1.9 kg at the tool: joint 1 holds 9.81 (1.45 + 0.9 * 1.9) = 31.0 N·m > 30 N·m,
    # joint 2 9.81 (0.2 + 0.4 * 1.9) = 9.4 N·m < 10 N·m
    r = run_cli("torque", arm_file, "--q", "0 0", "--payload", "1.9")
    assert r.exit_code == 3, r
    assert "over the effort limit: joint 1 (pitch1, 103.3 %)\n" in r.stdout
    tau = hand_torque(0.0, 0.0, 1.9)
    assert f"{tau[0]:.4f} N·m" in r.stdout and f"{100 * abs(tau[0]) / EFFORT1:.1f}" in r.stdout
    r = run_cli("torque", arm_file, "--q", "0 0")
    assert r.exit_code == 0 and "within every effort limit" in r.stdout, r


def test_a_joint_without_an_effort_is_null_and_not_checked(tmp_path):
    path = tmp_path / "arm.yaml"
    path.write_text(CATALOG.replace(f", effort: {EFFORT2}", ""))
    code, out = torque_json(path, "--q", "0 0")
    assert out["effort"] == [EFFORT1, None] and out["load"][1] is None and out["load"][0] is not None
    r = run_cli("torque", path, "--q", "0 0")
    assert "joints without an effort limit (not checked): 2" in r.stdout, r


def test_gravity_is_a_vector_of_the_world(arm_file):
    q = "30 -60"
    _, down = torque_json(arm_file, "--q", q)
    _, up = torque_json(arm_file, "--q", q, "--gravity", "0 0 9.81")
    _, along_axis = torque_json(arm_file, "--q", q, "--gravity", "0 -9.81 0")
    np.testing.assert_allclose(up["tau"], -np.array(down["tau"]), rtol=1e-12)
    np.testing.assert_allclose(along_axis["tau"], [0.0, 0.0], atol=1e-12)


def test_qd_and_qdd_give_inverse_dynamics(arm_file):
    """Joint 1 alone accelerating with joint 2 at 0 and the arm along x: τ1 = I1 q̈1 + gravity, where I1 is the
    moment of inertia of everything about the joint-1 axis (y): bar 1's own iyy plus the point masses at their levers."""
    qdd = 2.0  # rad/s²
    _, out = torque_json(arm_file, "--q", "0 0", "--qdd", f"{math.degrees(qdd)} 0")
    _, rad = torque_json(arm_file, "--q", "0 0", "--qdd", f"{qdd} 0", "--rad")
    inertia = 0.002 + M1 * R1**2 + H2 * A**2 + M2 * (A + R2) ** 2
    np.testing.assert_allclose(out["tau"][0], inertia * qdd + hand_torque(0, 0)[0], rtol=1e-12)
    np.testing.assert_allclose(rad["tau"], out["tau"], rtol=1e-12)
    # a velocity alone, the arm straight out: the centripetal forces point at the axis and need no torque
    _, spin = torque_json(arm_file, "--q", "0 0", "--qd", "90 0")
    np.testing.assert_allclose(spin["tau"], hand_torque(0, 0), rtol=1e-12)


@pytest.mark.parametrize(
    "args, words",
    [
        (["--payload-com", "0 0 0.1"], "--payload-com goes with --payload"),
        (["--payload", "-1"], "--payload: mass -1 kg"),
        (["--payload", "nan"], "--payload"),
        (["--gravity", "0 0"], "--gravity: expected 3"),
        (["--gravity", "0 0 x"], "--gravity"),
        (["--q", "1 2 3"], "--q: expected 2 joint values"),
        (["--qd", "1"], "--qd: expected 2 joint values"),
        (["--qdd", "1 inf"], "--qdd"),
        (["--payload", "1", "--payload-com", "1 2"], "--payload-com: expected 3"),
    ],
)
def test_input_errors_exit_2_naming_the_option(arm_file, args, words):
    r = run_cli("torque", arm_file, *args)
    assert r.exit_code == 2 and r.stdout == "", r
    assert words in r.stderr and r.stderr.count("\n") == 1, r.stderr


def test_a_module_without_a_mass_is_an_input_error_naming_it(tmp_path):
    path = tmp_path / "arm.yaml"
    path.write_text(CATALOG.replace("sequence: [pitch1, bar1, pitch2, bar2]", "sequence: [pitch1, bar1, pitch2, massless, bar2]"))
    r = run_cli("torque", path)
    assert r.exit_code == 2, r
    assert str(path) in r.stderr and "'massless' (stage 4) has no mass" in r.stderr, r.stderr


def test_a_module_before_the_first_joint_needs_no_mass(tmp_path):
    path = tmp_path / "arm.yaml"
    path.write_text(CATALOG.replace("sequence: [pitch1,", "sequence: [massless, pitch1,"))
    code, out = torque_json(path, "--q", "0 0")
    np.testing.assert_allclose(out["tau"], hand_torque(0.0, 0.0), rtol=1e-12)


def test_the_shipped_catalog_arms_have_torques(tmp_path):
    for config in ("rmms_6dof.yaml", "rmms_7dof.yaml", "cylindrical_rppr.yaml"):
        r = run_cli("torque", CONFIGS / config, "--q", " ".join(["20"] * load_arm(str(CONFIGS / config)).n))
        assert r.exit_code in (0, 3) and "effort limit" in r.stdout, r


# --- the library call behind the command --------------------------------------------------------------


def test_arm_torque_over_a_batch_is_the_torque_of_each_row(arm_file):
    arm = load_arm(str(arm_file))
    Q = np.random.default_rng(1).uniform(-math.pi, math.pi, (7, 2))
    batch = arm.torque(Q, payload=(1.5, (0.05, 0.0, 0.0)))
    assert batch.shape == (7, 2)
    for b in range(7):
        np.testing.assert_allclose(batch[b], hand_torque(*Q[b], 1.5, B + 0.05), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(arm.torque(Q, payload=Inertial(1.5, np.array([0.05, 0.0, 0.0]))), batch, rtol=1e-15)
    np.testing.assert_allclose(arm.torque(Q, payload=2.0), [hand_torque(*q, 2.0) for q in Q], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(arm.torque(Q), [hand_torque(*q) for q in Q], rtol=1e-9, atol=1e-12)  # the kept links follow the payload
    np.testing.assert_array_equal(arm.effort, [EFFORT1, EFFORT2])


@pytest.mark.parametrize(
    "call, name",
    [
        (lambda arm: arm.torque([0.0]), "q"),
        (lambda arm: arm.torque([[0.0, 0.0, 0.0]]), "q"),
        (lambda arm: arm.torque([0.0, math.nan]), "q"),
        (lambda arm: arm.torque([0.0, 0.0], qd=[1.0]), "qd"),
        (lambda arm: arm.torque([0.0, 0.0], gravity=(0, 0)), "gravity"),
        (lambda arm: arm.torque([0.0, 0.0], payload="heavy"), "payload"),
        (lambda arm: arm.torque([0.0, 0.0], payload=(1.0, (0, 0))), "payload"),
    ],
)
def test_arm_torque_names_the_argument_in_error(arm_file, call, name):
    with pytest.raises(RmmsInputError) as err:
        call(load_arm(str(arm_file)))
    assert err.value.source == name
