"""``rmms ik --payload KG [--payload-com "x y z"] [--gravity "gx gy gz"]`` (issue 22): torques and loads with
each solution, and a solution over an effort limit is not converged (exit 3) while another restart or branch
within the limits is taken.

The arms, targets and oracles are those of :mod:`tests.arm.test_ik_payload`: the planar arm's hand statics,
Pinocchio for rmms_6dof, the modular chain product for every pose.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import rmms_cli
from rmms_cli.modular.assembly import modular_fk
from rmms_cli.spatial import se3
from tests.arm.test_ik_payload import (
    EFFORT1,
    EFFORT2,
    FAR_TARGET,
    PAYLOAD,
    PLANAR,
    TARGET,
    hand_torque,
    pinocchio_gravity,
)
from tests.conftest import CONFIGS, run_cli

SIX = CONFIGS / "rmms_6dof.yaml"
SIX_TARGET = "0.41 -0.15 0.83 3 -2 120"  # 4 closed-form solutions: the 2 nearest to home need > 100 % at 7.5 kg


def matrix_text(T: np.ndarray) -> str:
    return " ".join(repr(float(v)) for v in T.ravel())


@pytest.fixture(scope="module")
def planar_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("arm") / "planar.yaml"
    path.write_text(PLANAR)
    return path


def ik_json(*args: object) -> tuple[int, dict, str]:
    r = run_cli("ik", *args, "--json")
    assert r.exit_code in (0, 3), r
    return r.exit_code, json.loads(r.stdout), r.stderr


def planar_ik(path, target: np.ndarray, *extra: object) -> tuple[int, dict, str]:
    return ik_json(path, "--target-matrix", matrix_text(target), "--task", "xz", *extra)


# ------------------------------------------------------------------ numeric: the next restarts


def test_an_attempt_over_the_limit_does_not_count_and_another_restart_is_taken(planar_file):
    code, plain, _ = planar_ik(planar_file, TARGET, "--q0", "70 -80")
    assert code == 0 and plain["restarts_used"] == 0 and "tau" not in plain
    assert abs(hand_torque(np.array(plain["q"]))[1]) > 1.2 * EFFORT2  # the plant: the first attempt needs too much of joint 2

    code, out, _ = planar_ik(planar_file, TARGET, "--q0", "70 -80", "--payload", PAYLOAD)
    assert code == 0 and out["converged"] and out["within_effort"] is True and out["restarts_used"] > 0
    q = np.array(out["q"])
    assert np.allclose(modular_fk(rmms_cli.load(str(planar_file)).chain, q)[[0, 2], 3], TARGET[[0, 2], 3], atol=1e-6)
    tau = hand_torque(q)
    np.testing.assert_allclose(out["tau"], tau, rtol=1e-9, atol=1e-9)
    assert out["effort"] == [EFFORT1, EFFORT2]
    np.testing.assert_allclose(out["load"], np.abs(tau) / [EFFORT1, EFFORT2], rtol=1e-9, atol=1e-12)
    assert np.all(np.abs(tau) <= [EFFORT1, EFFORT2])


def test_no_restart_within_effort_is_exit_3_and_says_why(planar_file):
    code, out, err = planar_ik(planar_file, FAR_TARGET, "--payload", PAYLOAD, "--restarts", "12")
    assert code == 3 and not out["converged"] and out["within_effort"] is False
    assert out["message"].startswith("the target is reached only over an effort limit (13 converged attempts, every one over")
    assert "Not converged: the target is reached only over an effort limit" in err
    assert abs(hand_torque(np.array(out["q"]))[1]) > EFFORT2
    text = run_cli("ik", planar_file, "--target-matrix", matrix_text(FAR_TARGET), "--task", "xz", "--payload", PAYLOAD, "--restarts", "12")
    assert text.exit_code == 3
    assert "least loaded solution (NOT within effort)" in text.stdout
    assert "No solution: the target is reached only over an effort limit" in " ".join(text.stdout.split())
    assert "holding 2 kg: over the effort limit" in text.stdout


def test_the_text_output_has_the_torques_and_the_largest_load(planar_file):
    r = run_cli("ik", planar_file, "--target-matrix", matrix_text(TARGET), "--task", "xz", "--q0", "70 -80", "--payload", PAYLOAD)
    assert r.exit_code == 0, r
    assert "load %" in r.stdout and "effort limit" in r.stdout and "6 N·m" in r.stdout
    assert "holding 2 kg: within every effort limit (largest load" in r.stdout


def test_payload_com_and_gravity_change_the_torques_as_statics_says(planar_file):
    code, out, _ = planar_ik(planar_file, TARGET, "--payload", "1", "--payload-com", "0.05 0 0", "--gravity", "0 0 -3")
    assert code == 0
    q1, q2 = out["q"]
    outer = (1.0 * 0.2 + 1.0 * (0.4 + 0.05)) * math.cos(q1 + q2)
    expected = -3.0 * np.array([2.0 * 0.25 * math.cos(q1) + (0.5 + 1.0 + 1.0) * 0.5 * math.cos(q1) + outer, outer])
    np.testing.assert_allclose(out["tau"], expected, rtol=1e-9, atol=1e-9)


# ------------------------------------------------------------------ closed form: the other branches


def six_target() -> np.ndarray:
    v = [float(x) for x in SIX_TARGET.split()]
    return se3.pose_from_xyz_rpy(np.array(v[:3]), np.radians(v[3:]))


def test_the_closed_form_answer_is_the_nearest_branch_within_effort():
    arm = rmms_cli.load(str(SIX))
    code, plain, _ = ik_json(SIX, "--target", SIX_TARGET)
    assert code == 0 and plain["method"] == "analytic"
    peak = np.max(np.abs(pinocchio_gravity(arm, np.array(plain["q"]), 7.5)) / arm.effort)
    assert peak > 1.03  # the plant: the nearest solution cannot hold 7.5 kg

    code, out, _ = ik_json(SIX, "--target", SIX_TARGET, "--payload", "7.5")
    assert code == 0 and out["converged"] and out["within_effort"] is True and out["method"] == "analytic"
    q = np.array(out["q"])
    T = modular_fk(arm.chain, q)
    assert np.allclose(T, six_target(), atol=1e-9)
    tau = pinocchio_gravity(arm, q, 7.5)[0]
    np.testing.assert_allclose(out["tau"], tau, rtol=1e-9, atol=1e-9 * np.max(np.abs(tau)))
    assert np.all(np.abs(tau) <= arm.effort)
    # the nearest to home of the solutions inside the limits within effort (Pinocchio's torques)
    every = arm.ik_all(six_target())
    fine = [s.q for s in every if np.all(np.abs(pinocchio_gravity(arm, s.q, 7.5)[0]) <= arm.effort)]
    np.testing.assert_allclose(q, fine[0], atol=1e-9)


def test_the_closed_form_with_every_branch_over_is_exit_3():
    code, out, err = ik_json(SIX, "--target", SIX_TARGET, "--payload", "11")
    assert code == 3 and not out["converged"] and out["within_effort"] is False
    assert "4 solutions inside the joint limits, every one over" in out["message"] and "Not converged" in err
    text = run_cli("ik", SIX, "--target", SIX_TARGET, "--payload", "11")
    assert text.exit_code == 3 and "0 within effort" in text.stdout


def test_every_solution_of_all_has_its_torques():
    arm = rmms_cli.load(str(SIX))
    code, obj, _ = ik_json(SIX, "--target", SIX_TARGET, "--payload", "7.5", "--all")
    assert code == 0 and obj["converged"] and obj["effort"] == arm.effort.tolist()
    for s in obj["solutions"]:
        tau = pinocchio_gravity(arm, np.array(s["q"]), 7.5)[0]
        np.testing.assert_allclose(s["tau"], tau, rtol=1e-9, atol=1e-9 * np.max(np.abs(tau)))
        assert s["within_effort"] == bool(np.all(np.abs(tau) <= arm.effort))
    code, obj, _ = ik_json(SIX, "--target", SIX_TARGET, "--payload", "11", "--all")
    assert code == 3 and not obj["converged"] and "over an effort limit" in obj["message"]
    text = run_cli("ik", SIX, "--target", SIX_TARGET, "--payload", "7.5", "--all")
    assert text.exit_code == 0 and "within" in text.stdout and "largest load %" in text.stdout


# ------------------------------------------------------------------ input errors: exit 2, one line naming the option


@pytest.mark.parametrize(("extra", "words"), [
    (["--payload-com", "0 0 0.1"], "--payload-com goes with --payload"),
    (["--gravity", "0 0 -9.81"], "--gravity goes with --payload"),
    (["--payload", "-1"], "--payload"),
    (["--payload", "nan"], "--payload"),
    (["--payload", "1", "--payload-com", "0 0"], "--payload-com"),
    (["--payload", "1", "--gravity", "0 0 1e300"], "--gravity"),
])
def test_bad_payload_options_are_exit_2_naming_the_option(extra, words):
    r = run_cli("ik", SIX, "--target", SIX_TARGET, *extra)
    assert r.exit_code == 2, r
    assert words in r.stderr and "Traceback" not in r.stderr


# ------------------------------------------------------------------ --targets: the same check on every row


def six_targets_file(tmp_path) -> object:
    """SIX_TARGET (its nearest branches over at 7.5 kg), a pose of a light configuration, and SIX_TARGET again."""
    arm = rmms_cli.load(str(SIX))
    light = modular_fk(arm.chain, np.radians([0.0, 10.0, 20.0, 0.0, 10.0, 0.0]))
    rows = [six_target(), light, six_target()]
    path = tmp_path / "targets.csv"
    cells = ",".join(f"m{i}{j}" for i in range(4) for j in range(4))
    path.write_text(cells + "\n" + "".join(",".join(repr(float(v)) for v in T.ravel()) + "\n" for T in rows))
    return path, rows


def one_target(T: np.ndarray, *extra: object) -> tuple[int, dict]:
    code, out, _ = ik_json(SIX, "--target-matrix", matrix_text(T), *extra)
    return code, out


@pytest.mark.parametrize("payload", ["7.5", "11"])
def test_every_row_of_targets_gets_the_one_target_answer_with_its_torques(tmp_path, payload):
    arm = rmms_cli.load(str(SIX))
    path, rows = six_targets_file(tmp_path)
    r = run_cli("ik", SIX, "--targets", path, "--payload", payload)
    lines = [json.loads(line) for line in r.stdout.splitlines()]
    assert len(lines) == 3
    for line, T in zip(lines, rows):
        code, one = one_target(T, "--payload", payload)
        for key in ("converged", "within_effort", "method"):
            assert line[key] == one[key], key
        np.testing.assert_allclose(line["q"], one["q"], atol=1e-12)
        q = np.array(line["q"])
        np.testing.assert_allclose(modular_fk(arm.chain, q), T, atol=1e-9)  # every row's q reaches its target
        tau = pinocchio_gravity(arm, q, float(payload))[0]
        np.testing.assert_allclose(line["tau"], tau, rtol=1e-9, atol=1e-9 * np.max(np.abs(tau)))
        load = np.abs(tau) / arm.effort
        np.testing.assert_allclose([math.nan if v is None else v for v in line["load"]], load, rtol=1e-9, atol=1e-12)
        assert line["within_effort"] == bool(np.all(load <= 1.0))
        assert not line["converged"] or line["within_effort"]
    over = sum(not line["within_effort"] for line in lines)
    if payload == "11":
        assert over == 2 and r.exit_code == 3 and "1 of 3 converged; 2 over an effort limit" in r.stderr
    else:
        assert over == 0 and r.exit_code == 0 and "3 of 3 converged" in r.stderr


def test_targets_with_payload_to_csv_has_torque_and_load_columns(tmp_path):
    path, _ = six_targets_file(tmp_path)
    out = tmp_path / "out.csv"
    r = run_cli("ik", SIX, "--targets", path, "--payload", "11", "-o", out)
    assert r.exit_code == 3, r
    import csv

    table = list(csv.DictReader(out.open()))
    lines = [json.loads(line) for line in run_cli("ik", SIX, "--targets", path, "--payload", "11").stdout.splitlines()]
    for row, line in zip(table, lines):
        assert row["within_effort"] == ("true" if line["within_effort"] else "false")
        np.testing.assert_allclose([float(row[f"tau{j}_Nm"]) for j in range(1, 7)], line["tau"], rtol=1e-15)
        np.testing.assert_allclose([float(row[f"load{j}"]) for j in range(1, 7)], line["load"], rtol=1e-15)
    # the output, read back as a targets file, is the same targets (its torque columns are rmms's own, ignored)
    again = run_cli("ik", SIX, "--targets", path, "--payload", "11", "-o", tmp_path / "again.csv")
    assert again.exit_code == 3
    assert (tmp_path / "again.csv").read_text() == out.read_text()


def test_numeric_targets_with_payload_take_another_restart(planar_file, tmp_path):
    path = tmp_path / "targets.csv"
    cells = ",".join(f"m{i}{j}" for i in range(4) for j in range(4))
    path.write_text(cells + "\n" + ",".join(repr(float(v)) for v in TARGET.ravel()) + "\n")
    args = ("ik", planar_file, "--targets", path, "--task", "xz", "--q0", "70 -80")
    plain = json.loads(run_cli(*args).stdout)
    assert plain["restarts_used"] == 0 and "tau" not in plain
    r = run_cli(*args, "--payload", PAYLOAD)
    assert r.exit_code == 0, r
    line = json.loads(r.stdout)
    assert line["converged"] and line["within_effort"] and line["restarts_used"] > 0
    np.testing.assert_allclose(line["tau"], hand_torque(np.array(line["q"])), rtol=1e-9, atol=1e-9)
    code, one, _ = planar_ik(planar_file, TARGET, "--q0", "70 -80", "--payload", PAYLOAD)
    np.testing.assert_allclose(line["q"], one["q"], atol=1e-9)


def test_a_module_without_a_mass_is_exit_2_naming_it(tmp_path):
    path = tmp_path / "bare.yaml"
    path.write_text(PLANAR.replace("sequence: [pitch1, bar1, pitch2, bar2]", "sequence: [pitch1, bar1, pitch2, bare]"))
    args = ("ik", path, "--target-matrix", matrix_text(TARGET), "--task", "xz")
    assert run_cli(*args).exit_code == 0  # kinematics needs no masses
    r = run_cli(*args, "--payload", "1")
    assert r.exit_code == 2 and "'bare'" in r.stderr and "no mass" in r.stderr and "Traceback" not in r.stderr
