"""`rmms track` from the command line: the pinned options, row keys, exit codes 0/2/3/130, messages."""

from __future__ import annotations

import csv
import json
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rmms_cli.arm import load_arm
from rmms_cli.kinematics.fk import fk
from rmms_cli.modular.assembly import modular_fk
from rmms_cli.spatial import se3
from tests.conftest import CONFIGS, REPO, run_cli

SIX = CONFIGS / "rmms_6dof.yaml"
SEVEN = CONFIGS / "rmms_7dof.yaml"
PATH = REPO / "examples" / "path.csv"
KEYS = ["index", "waypoint", "t", "q", "converged", "iterations", "position_error", "orientation_error", "manipulability", "lambda", "max_joint_step"]
WRIST = ["--line", "-0.062 -0.008 1.085 12.2 35.9 -155.3", "0.235 0.008 1.119 3.4 1.4 -160.2", "--q0", "0 30 60 20 8 0"]


def _jsonl(text):
    return [json.loads(line) for line in text.splitlines() if line.strip()]


def _pose_text(T):
    return " ".join(f"{v:.10g}" for v in [*T[:3, 3], *np.degrees(se3.matrix_to_rpy(T[:3, :3]))])


def test_example_path_to_csv_follows_every_waypoint(tmp_path):
    out = tmp_path / "trajectory.csv"
    res = run_cli("track", SEVEN, "--path", PATH, "--q0", "0 30 0 60 0 45 0", "-o", out)
    assert res.exit_code == 0, res
    with open(out) as fh:
        rows = list(csv.DictReader(fh))
    header = list(rows[0])
    assert header == ["index", "waypoint", "t", *[f"q{j}_rad" for j in range(1, 8)], "converged", "iterations", "position_error_m",
                      "orientation_error_rad", "manipulability", "lambda", "max_joint_step"]
    summary = [line for line in res.stderr.splitlines() if line.startswith("Done:")]
    assert len(summary) == 1 and f"{len(rows)} sub-steps, {len(rows)} converged" in summary[0]
    assert "smallest ω" in summary[0] and "largest joint step" in summary[0]
    # the rows that end a waypoint put the tool on it, by the modular FK
    arm = load_arm(str(SEVEN))
    waypoints = [line.split(",") for line in PATH.read_text().splitlines() if line and not line.startswith(("#", "x"))]
    ends = {}
    for r in rows:  # the first row with waypoint k is the one that reaches waypoint k
        ends.setdefault(int(r["waypoint"]), r)
    assert sorted(ends) == list(range(len(waypoints)))
    for k, r in ends.items():
        x, y, z, roll, pitch, yaw, t = map(float, waypoints[k])
        T = modular_fk(arm.chain, np.array([float(r[f"q{j}_rad"]) for j in range(1, 8)]))
        np.testing.assert_allclose(T[:3, 3], [x, y, z], atol=1e-6)
        assert se3.rotation_angle(T[:3, :3].T @ se3.rpy_to_matrix(*np.radians([roll, pitch, yaw]))) < 1e-6
        assert float(r["t"]) == t
    times = [float(r["t"]) for r in rows]
    assert all(b > a for a, b in zip(times, times[1:]))


def test_line_json_lines_on_stdout_have_exactly_the_pinned_keys():
    arm = load_arm(str(SIX))
    q0 = np.radians([30, -20, 100, 20, -60, 10])
    T0 = fk(arm.dh, q0)
    T1 = T0.copy()
    T1[:3, 3] += [0.0, 0.05, -0.03]
    res = run_cli("track", SIX, "--line", _pose_text(T0), _pose_text(T1), "--q0", "30 -20 100 20 -60 10", "--json")
    assert res.exit_code == 0, res
    rows = _jsonl(res.stdout)
    assert [list(r) for r in rows] == [[k for k in KEYS if k != "t"]] * len(rows)  # no t: the line has no times
    assert [r["index"] for r in rows] == list(range(len(rows)))
    assert rows[-1]["waypoint"] == 1 and all(r["converged"] for r in rows)
    assert len(rows) == math.ceil(np.linalg.norm([0.0, 0.05, -0.03]) / 0.005) + 1
    # JSON Lines is also what -o writes for a name not ending in .csv, and what plain stdout gets
    res2 = run_cli("track", SIX, "--line", _pose_text(T0), _pose_text(T1), "--q0", "30 -20 100 20 -60 10")
    assert _jsonl(res2.stdout) == rows


def test_wrist_singularity_pinv_stops_with_exit_3_and_says_why(tmp_path):
    out = tmp_path / "pinv.csv"
    res = run_cli("track", SIX, *WRIST, "--method", "pinv", "--max-iter", "2", "--eps", "1e-5", "-o", out)
    assert res.exit_code == 3, res
    stop = [line for line in res.stderr.splitlines() if line.startswith("Stopped: configuration jump")]
    assert len(stop) == 1
    assert "joint 4 (wrist_roll)" in stop[0] and "joint 6 (wrist_roll)" in stop[0] and "singular configuration" in stop[0] and "ω =" in stop[0]
    assert "more than --max-joint-step 10°" in stop[0]
    with open(out) as fh:
        rows = list(csv.DictReader(fh))
    at = int(stop[0].split("sub-step ")[1].split(" ")[0])
    assert len(rows) == at  # every row before the jump, not the jump
    assert max(float(r["max_joint_step"]) for r in rows[1:]) <= math.radians(10)


def test_wrist_singularity_damped_sr_stays_bounded_and_ends():
    res = run_cli("track", SIX, *WRIST, "--method", "sr", "--damping", "1e-3", "--max-iter", "2", "--eps", "1e-5", "--json")
    assert res.exit_code == 0, res
    rows = _jsonl(res.stdout)
    assert rows[-1]["waypoint"] == 1 and rows[-1]["converged"]
    assert max(r["max_joint_step"] for r in rows[1:]) < math.radians(10)
    assert all(r["lambda"] == 1e-3 for r in rows[1:])


def _path_file(tmp_path, lines):
    p = tmp_path / "path.csv"
    p.write_text("x,y,z,roll,pitch,yaw,t\n" + "".join(line + "\n" for line in lines))
    return p


GOOD = ["0.70,0.00,0.35,180,45,180,0", "0.70,0.05,0.35,180,45,180,1"]


@pytest.mark.parametrize(
    "bad,words",
    [
        ("0.70,0.10,0.35,180,45,180,1", "t must increase"),
        ("0.70,abc,0.35,180,45,180,2", "'abc' is not a number"),
        ("0.70,0.10,0.35,180,45,2", "expected 7 comma-separated values"),
        ("3.0,0.10,0.35,180,45,180,2", "was not reached"),
    ],
)
def test_bad_path_stops_with_exit_3_after_every_earlier_row(tmp_path, bad, words):
    path = _path_file(tmp_path, GOOD + [bad, "0.70,0.0,0.35,180,45,180,9"])
    out = tmp_path / "out.jsonl"
    res = run_cli("track", SEVEN, "--path", path, "--q0", "0 30 0 60 0 45 0", "-o", out)
    assert res.exit_code == 3, res
    assert words in res.stderr and "Traceback" not in res.stderr
    rows = _jsonl(out.read_text())
    assert any(r["waypoint"] == 1 and r["converged"] for r in rows)  # everything up to the good waypoint 1 was written
    assert all(r["waypoint"] <= 2 for r in rows)


def test_bad_header_and_bad_options_are_exit_2_one_line(tmp_path):
    p = tmp_path / "p.csv"
    p.write_text("x,y,z,roll,pitch,yawn\n0,0,0,0,0,0\n")
    for args in (["--path", p], ["--path", p, "--line", "0 0 0 0 0 0", "0 0 0 0 0 0"], ["--line", "0 0 0 0 0", "0 0 0 0 0 0"],
                 ["--line", "0 0 0 0 0 0", "0 0 0 0 0 0", "--step", "0"], ["--line", "0 0 0 0 0 0", "0 0 0 0 0 0", "--json", "-o", tmp_path / "x.csv"],
                 ["--line", "0 0 0 0 0 0", "0 0 0 0 0 0", "--max-joint-step", "nan"], ["--line", "0 0 0 0 0 0", "0 0 0 0 0 0", "--method", "pinv", "--damping", "1"]):
        res = run_cli("track", SEVEN, *args)
        assert res.exit_code == 2, (args, res)
        assert len(res.stderr.strip().splitlines()) == 1 and res.stderr.startswith("Error:"), res


def test_velocity_limits_from_the_catalog_are_enforced(tmp_path):
    text = (REPO / "modules_db" / "rmms.yaml").read_text()
    (tmp_path / "cat.yaml").write_text(text.replace("    limits: [-150, 150]\n    effort: 35\n    velocity: 90\n", "    limits: [-150, 150]\n    effort: 35\n    velocity: 2\n"))
    cfg = SEVEN.read_text().replace("../modules_db/rmms.yaml", "cat.yaml")
    (tmp_path / "arm.yaml").write_text(cfg)
    assert load_arm(str(tmp_path / "arm.yaml")).chain.velocity is not None
    res = run_cli("track", tmp_path / "arm.yaml", "--path", PATH, "--q0", "0 30 0 60 0 45 0", "-o", tmp_path / "o.csv")
    assert res.exit_code == 0 and "s added by the velocity limits" in res.stderr, res  # slowed down (issue 24)
    with open(tmp_path / "o.csv") as fh:
        rows = list(csv.DictReader(fh))
    Q = np.array([[float(r[k]) for k in r if k.startswith("q")] for r in rows])
    dt = np.diff([float(r["t"]) for r in rows])
    limit = load_arm(str(tmp_path / "arm.yaml")).chain.velocity
    assert np.all(np.abs(np.diff(Q, axis=0)) <= limit * dt[:, None] * (1 + 1e-8))
    res = run_cli("track", tmp_path / "arm.yaml", "--path", PATH, "--q0", "0 30 0 60 0 45 0", "--strict-limits", "-o", tmp_path / "s.csv")
    assert res.exit_code == 3 and "(pivot_c)" in res.stderr and "over its limit of 2°/s" in res.stderr, res


def test_bad_velocity_key_is_an_input_error(tmp_path):
    text = (REPO / "modules_db" / "rmms.yaml").read_text()
    (tmp_path / "cat.yaml").write_text(text.replace("    limits: [-150, 150]\n    effort: 35\n    velocity: 90\n", "    limits: [-150, 150]\n    effort: 35\n    velocity: -2\n", 1))
    (tmp_path / "arm.yaml").write_text(SEVEN.read_text().replace("../modules_db/rmms.yaml", "cat.yaml"))
    res = run_cli("track", tmp_path / "arm.yaml", "--path", PATH)
    assert res.exit_code == 2 and "velocity" in res.stderr and "pivot_c" in res.stderr, res


def test_plot_compare_writes_a_png(tmp_path):
    pytest.importorskip("matplotlib", reason="--plot needs matplotlib (the plot extra)")
    png = tmp_path / "track.png"
    res = run_cli("track", SIX, *WRIST, "--max-iter", "2", "--eps", "1e-5", "--damping", "1e-3", "--plot", png, "--compare", "-o", tmp_path / "o.csv")
    assert res.exit_code == 0, res
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(("loop", "step"), [("numpy", "0.0002"), ("numba", "0.00001")])
def test_sigint_keeps_every_written_row(tmp_path, loop, step, warm_track_loop):
    """Ctrl-C mid-run: exit 130, every row written is whole. The compiled loop (in pieces of 256 sub-steps, ~30 times
    faster) gets a path of 20 times more sub-steps, so that the signal comes before the end."""
    if loop == "numba":
        pytest.importorskip("numba")
    out = tmp_path / "out.jsonl"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    cmd = [sys.executable, "-m", "rmms_cli", "track", str(SEVEN), "--path", str(PATH), "--q0", "0 30 0 60 0 45 0", "--step", step,
           "--loop", loop, "-o", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, cwd=REPO)
    deadline = time.time() + 60
    while time.time() < deadline and (not out.exists() or out.read_text().count("\n") < 5):
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    text = out.read_text()
    assert text.endswith("\n")
    rows = _jsonl(text)
    assert len(rows) >= 5 and [r["index"] for r in rows] == list(range(len(rows)))
    assert b"Interrupted by SIGINT" in err and f"{len(rows)} sub-steps".encode() in err




@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.text(alphabet=st.sampled_from(list("0123456789.,-e+ xyzt\x1b\x07\r\tnaNinf#\u202e")), max_size=40))
def test_hostile_path_rows_give_a_clean_exit(tmp_path, row):
    p = tmp_path / "path.csv"
    p.write_text("x,y,z,roll,pitch,yaw,t\n0.70,0.00,0.35,180,45,180,0\n" + row + "\n", encoding="utf-8")
    res = run_cli("track", SEVEN, "--path", p, "--q0", "0 30 0 60 0 45 0", "--restarts", "0", "--max-iter", "5", "-o", tmp_path / "o.jsonl")
    assert res.exit_code in (0, 3), res
    assert "Traceback" not in res.stderr and "\x1b" not in res.stderr and "\x07" not in res.stderr and "\u202e" not in res.stderr
    rows = _jsonl((tmp_path / "o.jsonl").read_text())
    assert rows and rows[0]["index"] == 0
