"""`rmms track` within the joints' acceleration and effort limits (issue 24), checked on the output rows alone.

* Acceleration: the catalog's ``acceleration`` key (deg/s² under ``angle: deg``, rad/s² under ``angle: rad``) and
  ``--max-acceleration``; on a timed path no row's velocity change exceeds limit × Δt, with the velocities taken from
  the rows' own q and t (the arm at rest on the first row); ``--strict-limits`` stops with exit 3 and the reason.
* Torques: with ``--payload`` each row carries τ; Pinocchio's RNEA (a model built from the modules themselves, no
  rmms DH table or placement of the bodies) on each row's q with the velocity and acceleration computed here from
  the rows gives the same τ; a row over an effort limit stops the run (exit 3, reason ``effort``).
"""

from __future__ import annotations

import csv
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from rmms_cli.arm import load_arm
from rmms_cli.dynamics.inertial import Inertial
from tests.conftest import CONFIGS, REPO, run_cli

SEVEN = CONFIGS / "rmms_7dof.yaml"
PATH = REPO / "examples" / "path.csv"
Q0 = "0 30 0 60 0 45 0"
PIVOT = "    limits: [-150, 150]\n    effort: 35\n    velocity: 90\n"
REL = 1e-8


def _arm_with(tmp_path, catalog_text):
    (tmp_path / "cat.yaml").write_text(catalog_text)
    (tmp_path / "arm.yaml").write_text(SEVEN.read_text().replace("../modules_db/rmms.yaml", "cat.yaml"))
    return tmp_path / "arm.yaml"


def _csv_rows(path):
    with open(path) as fh:
        rows = list(csv.DictReader(fh))
    Q = np.array([[float(r[k]) for k in r if k.startswith("q")] for r in rows])
    t = np.array([float(r["t"]) for r in rows]) if rows and "t" in rows[0] else None
    tau = np.array([[float(r[k]) for k in r if k.startswith("tau")] for r in rows])
    return rows, Q, t, tau


def _rates(Q, t):
    """Joint velocity and acceleration of each row from the rows alone: v_k = Δq_k / Δt_k (v_0 = 0), a_k = Δv_k / Δt_k."""
    dt = np.diff(t)
    v = np.vstack([np.zeros(Q.shape[1]), np.diff(Q, axis=0) / dt[:, None]])
    a = np.vstack([np.zeros(Q.shape[1]), np.diff(v, axis=0) / dt[:, None]])
    return dt, v, a


def test_the_catalog_acceleration_key_is_read_in_the_files_angle_unit(tmp_path):
    text = (REPO / "modules_db" / "rmms.yaml").read_text()
    deg = load_arm(str(_arm_with(tmp_path, text.replace(PIVOT, PIVOT + "    acceleration: 120\n"))))
    pivots = [j for j, name in enumerate(deg.chain.joint_names) if name == "pivot_c"]
    assert pivots and deg.chain.acceleration is not None
    np.testing.assert_allclose(deg.chain.acceleration[pivots], math.radians(120.0), rtol=1e-15)
    assert np.all(np.isinf(np.delete(deg.chain.acceleration, pivots)))
    rad_text = text.replace("units: {length: m, angle: deg}", "units: {length: m, angle: rad}")
    rad_text = rad_text.replace(PIVOT, "    limits: [-2.6, 2.6]\n    effort: 35\n    acceleration: 2.5\n")
    rad = load_arm(str(_arm_with(tmp_path, rad_text)))
    np.testing.assert_allclose(rad.chain.acceleration[pivots], 2.5, rtol=1e-15)
    assert load_arm(str(SEVEN)).chain.acceleration is None


@pytest.mark.parametrize("bad", ["-5", "0", "1e300", "fast", "[1, 2]"])
def test_a_bad_acceleration_key_is_exit_2_naming_it(tmp_path, bad):
    text = (REPO / "modules_db" / "rmms.yaml").read_text()
    arm = _arm_with(tmp_path, text.replace(PIVOT, PIVOT + f"    acceleration: {bad}\n", 1))
    res = run_cli("track", arm, "--path", PATH)
    assert res.exit_code == 2 and "acceleration" in res.stderr and "pivot_c" in res.stderr, res
    assert len(res.stderr.strip().splitlines()) == 1, res


def test_catalog_acceleration_limits_time_scale_the_rows(tmp_path):
    text = (REPO / "modules_db" / "rmms.yaml").read_text()
    arm = _arm_with(tmp_path, text.replace(PIVOT, "    limits: [-150, 150]\n    effort: 35\n    acceleration: 30\n"))
    res = run_cli("track", arm, "--path", PATH, "--q0", Q0, "-o", tmp_path / "o.csv")
    assert res.exit_code == 0 and "acceleration limits" in res.stderr, res  # the catalog's other joints: velocity too
    _, Q, t, _ = _csv_rows(tmp_path / "o.csv")
    dt, _, a = _rates(Q, t)
    limit = load_arm(str(arm)).chain.acceleration
    assert np.all(np.abs(a[1:]) <= limit * (1 + REL))  # |Δv_k| / Δt_k within the limit: |Δv_k| <= A Δt_k


def test_max_acceleration_scales_the_rows_and_strict_limits_stop_with_the_reason(tmp_path):
    out = tmp_path / "o.csv"
    res = run_cli("track", SEVEN, "--path", PATH, "--q0", Q0, "--max-acceleration", "60", "--max-velocity", "40", "-o", out)
    assert res.exit_code == 0 and "s added by the velocity and acceleration limits" in res.stderr, res
    _, Q, t, _ = _csv_rows(out)
    free = tmp_path / "free.csv"
    assert run_cli("track", SEVEN, "--path", PATH, "--q0", Q0, "-o", free).exit_code == 0
    _, Q_free, t_free, _ = _csv_rows(free)
    np.testing.assert_array_equal(Q, Q_free)  # the same joint motion, other times
    dt, v, a = _rates(Q, t)
    assert np.all(np.abs(a[1:]) * dt[:, None] <= math.radians(60.0) * dt[:, None] * (1 + REL))
    assert np.all(np.abs(v) <= math.radians(40.0) * (1 + REL))
    assert t[-1] > t_free[-1]
    strict = run_cli("track", SEVEN, "--path", PATH, "--q0", Q0, "--max-acceleration", "60", "--strict-limits", "-o", tmp_path / "s.csv")
    assert strict.exit_code == 3, strict
    stop = [line for line in strict.stderr.splitlines() if line.startswith("Stopped:")]
    assert len(stop) == 1 and "acceleration limit at sub-step" in stop[0] and "over its limit of 60°/s²" in stop[0], strict
    _, Q_s, t_s, _ = _csv_rows(tmp_path / "s.csv")
    _, _, a_s = _rates(Q_s, t_s)
    assert np.all(np.abs(a_s) <= math.radians(60.0) * (1 + REL))  # every row written is within, at the path's times
    np.testing.assert_array_equal(t_s, t_free[: len(t_s)])
    _, v_all, a_all = _rates(Q_free, t_free)  # the first row of the path's timing over the limit is the stop
    assert len(t_s) == int(np.flatnonzero(np.any(np.abs(a_all) > math.radians(60.0), axis=1))[0])


@pytest.mark.parametrize("bad", ["0", "-1", "nan", "1 2", "1e12"])
def test_bad_max_acceleration_is_exit_2_one_line(bad):
    res = run_cli("track", SEVEN, "--path", PATH, "--max-acceleration", bad)
    assert res.exit_code == 2 and "--max-acceleration" in res.stderr and len(res.stderr.strip().splitlines()) == 1, res


# ----------------------------------------------------------------------------------------------- torque rows


def _pinocchio_model(arm, payload_kg, payload_com):
    pin = pytest.importorskip("pinocchio")
    from tests.dynamics.arms import modular_model

    bodies = [m.inertial if m.inertial is not None else Inertial(m.mass or 0.0) for m in (s.module for s in arm.assembly.stages)]
    payload = Inertial(payload_kg, np.array(payload_com))
    model = modular_model(pin, arm.assembly, bodies, payload)
    return pin, model, model.createData()


def test_torque_rows_are_pinocchios_rnea_with_the_rows_velocities_and_accelerations(tmp_path):
    out = tmp_path / "o.csv"
    res = run_cli("track", SEVEN, "--path", PATH, "--q0", Q0, "--payload", "1.5", "--payload-com", "0.01 0 0.05",
                  "--max-velocity", "25", "--max-acceleration", "200", "-o", out)
    assert res.exit_code == 0, res
    rows, Q, t, tau = _csv_rows(out)
    assert list(rows[0])[-7:] == [f"tau{j}_Nm" for j in range(1, 8)]
    arm = load_arm(str(SEVEN))
    pin, model, data = _pinocchio_model(arm, 1.5, [0.01, 0.0, 0.05])
    _, v, a = _rates(Q, t)
    assert np.max(np.abs(a)) > 0.1  # the dynamic part is there to be checked
    for k in range(len(rows)):
        ref = pin.rnea(model, data, Q[k], v[k], a[k])
        assert np.max(np.abs(tau[k] - ref)) <= 1e-9 * max(1.0, float(np.max(np.abs(ref)))), (k, tau[k], ref)


def test_untimed_torque_rows_are_the_gravity_torques_json_lines(tmp_path):
    res = run_cli("track", SEVEN, "--line", "0.5 0 0.4 180 0 0", "0.5 0.03 0.4 180 0 0", "--payload", "0.8", "--gravity", "0 -3 -9")
    assert res.exit_code == 0, res
    rows = [json.loads(line) for line in res.stdout.splitlines()]
    assert rows and all(list(r)[-1] == "tau" for r in rows)
    arm = load_arm(str(SEVEN))
    pin, model, data = _pinocchio_model(arm, 0.8, [0.0, 0.0, 0.0])
    model.gravity.linear = np.array([0.0, -3.0, -9.0])
    for r in rows:
        ref = pin.computeGeneralizedGravity(model, data, np.array(r["q"]))
        np.testing.assert_allclose(r["tau"], ref, rtol=0, atol=1e-9 * max(1.0, float(np.max(np.abs(ref)))))


def test_a_row_over_an_effort_limit_stops_the_run_with_reason_effort(tmp_path):
    """A payload the arm holds at the start but not further along: every row written is within effort, the next is not."""
    out = tmp_path / "o.csv"
    line = ["--line", "0.70 0 0.35 180 45 180", "0.85 0 0.35 180 45 180", "--q0", "0 30 0 60 0 45 0"]
    res = run_cli("track", SEVEN, *line, "--payload", "1.5", "-o", out)
    assert res.exit_code == 3, res
    stop = [ln for ln in res.stderr.splitlines() if ln.startswith("Stopped:")]
    assert len(stop) == 1 and "effort limit at sub-step" in stop[0] and "(pivot_c) needs" in stop[0] and "over its limit of 35 N·m" in stop[0], res
    rows, Q, _, tau = _csv_rows(out)
    arm = load_arm(str(SEVEN))
    pin, model, data = _pinocchio_model(arm, 1.5, [0.0, 0.0, 0.0])
    assert len(rows) > 5 and np.all(np.abs(tau) <= arm.effort)
    free = tmp_path / "free.csv"  # the same path without the payload (it leaves the reach later): its next row is over
    assert run_cli("track", SEVEN, *line, "-o", free).exit_code in (0, 3)
    _, Q_free, _, _ = _csv_rows(free)
    assert len(Q_free) > len(Q)
    np.testing.assert_array_equal(Q, Q_free[: len(Q)])
    nxt = pin.computeGeneralizedGravity(model, data, Q_free[len(Q)])
    assert np.any(np.abs(nxt) > arm.effort)


def test_payload_options_go_together_and_need_masses(tmp_path):
    res = run_cli("track", SEVEN, "--path", PATH, "--payload-com", "0 0 0.1")
    assert res.exit_code == 2 and "--payload-com goes with --payload" in res.stderr, res
    res = run_cli("track", SEVEN, "--path", PATH, "--payload", "-1")
    assert res.exit_code == 2 and "--payload" in res.stderr and len(res.stderr.strip().splitlines()) == 1, res
    text = (REPO / "modules_db" / "rmms.yaml").read_text().replace("    velocity: 90\n    mass: 1.1\n", "    velocity: 90\n", 1)
    res = run_cli("track", _arm_with(tmp_path, text), "--path", PATH, "--payload", "1")
    assert res.exit_code == 2 and "mass" in res.stderr and len(res.stderr.strip().splitlines()) == 1, res


def test_follow_answers_carry_the_torques_and_an_effort_stop():
    arm = load_arm(str(SEVEN))
    text = "x,y,z,roll,pitch,yaw\n0.70,0,0.35,180,45,180\n0.71,0,0.35,180,45,180\n0.85,0,0.35,180,45,180\n"
    res = subprocess.run([sys.executable, "-m", "rmms_cli", "track", str(SEVEN), "--q0", Q0, "--follow", "-", "--payload", "1.5"],
                         input=text, capture_output=True, text=True, timeout=600, env={**os.environ, "RMMS_IK_BACKEND": "numpy"})
    answers = [json.loads(line) for line in res.stdout.splitlines()]
    assert [a["status"] for a in answers] == ["ok", "ok", "effort"], answers
    assert "effort limit" in answers[2]["message"] and "pivot_c" in answers[2]["message"]
    pin, model, data = _pinocchio_model(arm, 1.5, [0.0, 0.0, 0.0])
    for a in answers[:2]:
        np.testing.assert_allclose(a["tau"], pin.computeGeneralizedGravity(model, data, np.array(a["q"])), rtol=0, atol=1e-8)
    assert res.returncode == 3


def test_a_written_acceleration_reads_back(tmp_path):
    """physics_items (the writers of catalogs: HRDF import, CoBRA import) writes a joint's acceleration in the file's units."""
    from rmms_cli.formats.yaml_physics import physics_items
    from rmms_cli.formats.yaml_schema import read_catalog
    from rmms_cli.modular.assembly import JointModule

    for joint, value in (("revolute", math.radians(123.4)), ("prismatic", 0.75)):
        module = JointModule(name="j", joint=joint, Jo=np.eye(4), Ju=np.eye(4), limits=(-1.0, 1.0), velocity=0.5, acceleration=value)
        items = physics_items(module, 1.0, math.pi / 180.0)
        limits = "[-57.29577951308232, 57.29577951308232]" if joint == "revolute" else "[-1, 1]"
        body = "\n".join(f"    {item}" for item in items)
        (tmp_path / "c.yaml").write_text(f"units: {{length: m, angle: deg}}\nmodules:\n  j:\n    kind: joint\n    joint: {joint}\n"
                                         f"    Jo: I\n    Ju: I\n    limits: {limits}\n{body}\n")
        read = read_catalog(tmp_path / "c.yaml").modules["j"]
        assert read.acceleration == pytest.approx(value, rel=1e-15), items


@pytest.mark.parametrize("payload", ["1", "1.5"])
def test_the_compiled_and_numpy_loops_give_the_same_times_torques_and_stop(tmp_path, payload):
    """The compiled loop's rows come in blocks (one torque call per block), the numpy loop's one at a time."""
    pytest.importorskip("numba")
    line = ["--line", "0.70 0 0.35 180 45 180", "0.82 0 0.35 180 45 180", "--q0", Q0, "--dt", "0.4"]
    runs = {}
    for loop in ("numpy", "numba"):
        out = tmp_path / f"{loop}.csv"
        res = run_cli("track", SEVEN, *line, "--payload", payload, "--max-acceleration", "50", "--loop", loop, "-o", out)
        runs[loop] = (res.exit_code, [ln for ln in res.stderr.splitlines() if ln.startswith("Stopped:")], _csv_rows(out)[1:])
    (code_a, stop_a, (Q_a, t_a, tau_a)), (code_b, stop_b, (Q_b, t_b, tau_b)) = runs["numpy"], runs["numba"]
    assert code_a == code_b and stop_a == stop_b and len(Q_a) == len(Q_b) > 5
    np.testing.assert_allclose(Q_b, Q_a, rtol=0, atol=1e-12)
    np.testing.assert_allclose(t_b, t_a, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(tau_b, tau_a, rtol=1e-8, atol=1e-9)
