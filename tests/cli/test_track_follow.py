"""`rmms track --follow -` driven through a real pipe, one pose at a time, each answer checked by the modular FK;
and the velocity limits of `rmms track` (--dt, --max-velocity, --strict-limits, the catalog's) on its output."""

from __future__ import annotations

import csv
import json
import math
import os
import selectors
import subprocess
import sys

import numpy as np
import pytest

from rmms_cli.arm import load_arm
from rmms_cli.ik import IKOptions
from rmms_cli.kinematics.fk import fk
from rmms_cli.modular.assembly import modular_fk
from rmms_cli.spatial import se3
from tests.conftest import CONFIGS, REPO, run_cli

SEVEN = CONFIGS / "rmms_7dof.yaml"
PATH = REPO / "examples" / "path.csv"
Q0_DEG = "0 30 0 60 0 45 0"
EPS = IKOptions().tolerance
#: Longest wait for one answer (s): the first one may load (or, once, compile) the numba loop.
ANSWER_TIMEOUT = 240.0


def _pose_text(T):
    return ",".join(f"{v:.12g}" for v in [*T[:3, 3], *np.degrees(se3.matrix_to_rpy(T[:3, :3]))])


def _read_line(proc, timeout):
    """One line of the process's stdout within ``timeout`` s (None at EOF); fails the test when none comes."""
    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)
    try:
        if not sel.select(timeout):
            proc.kill()
            pytest.fail(f"no answer within {timeout} s")
        line = proc.stdout.readline()
    finally:
        sel.close()
    return line or None


def _start(*args, env=None):
    return subprocess.Popen([sys.executable, "-m", "rmms_cli", "track", str(SEVEN), "--q0", Q0_DEG, "--follow", "-", *args],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, bufsize=1,
                            env={**os.environ, **(env or {})})


def _targets(arm, count):
    q0 = np.radians([float(v) for v in Q0_DEG.split()])
    T0 = fk(arm.dh, q0)
    out = []
    for k in range(count):
        T = T0.copy()
        T[:3, 3] += [0.0, 0.01 * k, -0.005 * k]
        out.append(T)
    return out


@pytest.mark.parametrize("backend", ["numpy", "auto"])
def test_each_pose_is_answered_before_the_next_is_written_and_on_target_by_modular_fk(backend, warm_track_loop):
    arm = load_arm(str(SEVEN))
    proc = _start(env={"RMMS_IK_BACKEND": backend})
    try:
        proc.stdin.write("x,y,z,roll,pitch,yaw\n")
        proc.stdin.flush()
        scale = arm.dh.length_scale()
        for k, T in enumerate(_targets(arm, 6)):
            proc.stdin.write(_pose_text(T) + "\n")
            proc.stdin.flush()  # the next pose is written only after this one's answer is read
            line = _read_line(proc, ANSWER_TIMEOUT)
            assert line is not None, proc.stderr.read()
            answer = json.loads(line)
            assert answer["line"] == k + 2 and answer["status"] == "ok", answer
            Tq = modular_fk(arm.chain, np.array(answer["q"]))  # the module chain's FK, not the solver's DH table
            assert np.linalg.norm(Tq[:3, 3] - T[:3, 3]) <= EPS * scale * math.sqrt(3) + 1e-9
            assert se3.rotation_angle(T[:3, :3].T @ Tq[:3, :3]) <= EPS * math.sqrt(3) + 1e-9
            assert answer["substeps"] >= 1
        proc.stdin.close()
        assert _read_line(proc, ANSWER_TIMEOUT) is None  # EOF: nothing more on stdout
        assert proc.wait(60) == 0
        err = proc.stderr.read()
        assert "Done: 6 poses, 6 reached" in err and ("numpy loop" in err if backend == "numpy" else True), err
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait()


def test_a_pose_out_of_reach_is_answered_and_the_next_is_followed_then_exit_3():
    arm = load_arm(str(SEVEN))
    targets = _targets(arm, 2)
    far = targets[1].copy()
    far[:3, 3] = [5.0, 0.0, 0.0]
    text = "x,y,z,roll,pitch,yaw\n" + "".join(_pose_text(T) + "\n" for T in (targets[0], far, targets[1]))
    res = subprocess.run([sys.executable, "-m", "rmms_cli", "track", str(SEVEN), "--q0", Q0_DEG, "--follow", "-"], input=text,
                         capture_output=True, text=True, timeout=600, env={**os.environ, "RMMS_IK_BACKEND": "numpy"})
    answers = [json.loads(line) for line in res.stdout.splitlines()]
    assert [a["status"] for a in answers] == ["ok", "not_reached", "ok"], res.stderr
    assert "message" in answers[1] and answers[1]["position_error"] > 1.0
    Tq = modular_fk(arm.chain, np.array(answers[2]["q"]))
    assert np.linalg.norm(Tq[:3, 3] - targets[1][:3, 3]) <= EPS * arm.dh.length_scale() * math.sqrt(3) + 1e-9
    assert res.returncode == 3 and "3 poses, 2 reached" in res.stderr


def test_a_bad_line_is_answered_and_ends_the_run_with_exit_3():
    res = run_cli("track", SEVEN, "--q0", Q0_DEG, "--follow", "-", input="x,y,z,roll,pitch,yaw\n0.7,0,0.35,180,45,180\n0.7,oops,0,0,0,0\n")
    answers = [json.loads(line) for line in res.stdout.splitlines()]
    assert [a["status"] for a in answers] == ["ok", "bad_target"] and "line 3" in answers[1]["message"]
    assert res.exit_code == 3 and "Stopped:" in res.stderr


def test_follow_options_that_do_not_go_together_are_exit_2():
    for args in (["--path", PATH], ["-o", "x.csv"], ["--line", "0 0 0 0 0 0", "0 0 0 0 0 0"]):
        res = run_cli("track", SEVEN, "--follow", "-", *args, input="")
        assert res.exit_code == 2 and len(res.stderr.strip().splitlines()) == 1, (args, res)
    res = run_cli("track", SEVEN, "--follow", "-", "--dt", "0.1", input="x,y,z,roll,pitch,yaw,t\n")
    assert res.exit_code == 2 and "--dt" in res.stderr


# ------------------------------------------------------------------------------------------ velocity limits


def _rows(path):
    with open(path) as fh:
        rows = list(csv.DictReader(fh))
    Q = np.array([[float(r[k]) for k in r if k.startswith("q")] for r in rows])
    return Q, np.array([float(r["t"]) for r in rows])


def test_max_velocity_slows_the_path_down_to_the_limit_and_the_summary_says_by_how_much(tmp_path):
    free, limited = tmp_path / "free.csv", tmp_path / "limited.csv"
    base = ["track", SEVEN, "--path", PATH, "--q0", Q0_DEG]
    res = run_cli(*base, "-o", free, "--max-velocity", "1000")
    assert res.exit_code == 0 and "added by the velocity limits" not in res.stderr  # the path's own timing
    res = run_cli(*base, "-o", limited, "--max-velocity", "20")
    assert res.exit_code == 0, res
    Q, t = _rows(limited)
    Qf, tf = _rows(free)
    np.testing.assert_array_equal(Q, Qf)  # the same sub-steps, timed within 20°/s
    limit = math.radians(20.0)
    assert np.all(np.abs(np.diff(Q, axis=0)) <= limit * np.diff(t)[:, None] * (1 + 1e-8))
    minimal = float(np.sum(np.maximum(np.diff(tf), np.max(np.abs(np.diff(Q, axis=0)), axis=1) / limit)))
    assert minimal <= (t[-1] - t[0]) * (1 + 1e-12) and t[-1] - t[0] <= 1.01 * minimal
    added = float(res.stderr.split("s added by the velocity limits")[0].rsplit("; ", 1)[1])
    assert added == pytest.approx((t[-1] - t[0]) - (tf[-1] - tf[0]), rel=1e-3)


def test_strict_limits_is_exit_3_with_the_reason_and_every_row_within_the_limit(tmp_path):
    out = tmp_path / "o.csv"
    res = run_cli("track", SEVEN, "--path", PATH, "--q0", Q0_DEG, "-o", out, "--max-velocity", "20", "--strict-limits")
    assert res.exit_code == 3 and "Stopped: velocity limit at sub-step" in res.stderr and "over its limit of 20°/s" in res.stderr, res
    Q, t = _rows(out)
    assert np.all(np.abs(np.diff(Q, axis=0)) <= math.radians(20.0) * np.diff(t)[:, None] * (1 + 1e-8))


def test_dt_times_a_line_and_the_catalog_limit_applies(tmp_path):
    text = (REPO / "modules_db" / "rmms.yaml").read_text()
    (tmp_path / "cat.yaml").write_text(text.replace("    limits: [-150, 150]\n    effort: 35\n    velocity: 90\n", "    limits: [-150, 150]\n    effort: 35\n    velocity: 2\n"))
    (tmp_path / "arm.yaml").write_text(SEVEN.read_text().replace("../modules_db/rmms.yaml", "cat.yaml"))
    arm = load_arm(str(tmp_path / "arm.yaml"))
    out = tmp_path / "o.csv"
    line = ["--line", "0.7 0 0.35 180 45 180", "0.7 0.1 0.35 180 45 180"]
    res = run_cli("track", tmp_path / "arm.yaml", *line, "--q0", Q0_DEG, "--dt", "0.5", "-o", out)
    assert res.exit_code == 0 and "s added by the velocity limits" in res.stderr, res
    Q, t = _rows(out)
    assert t[0] == 0.0 and t[-1] > 0.5
    assert np.all(np.abs(np.diff(Q, axis=0)) <= arm.chain.velocity * np.diff(t)[:, None] * (1 + 1e-8))


def test_bad_velocity_options_are_exit_2():
    line = ["--line", "0.7 0 0.35 180 45 180", "0.7 0.1 0.35 180 45 180"]
    for args in (["--max-velocity", "0"], ["--max-velocity", "1 2"], ["--max-velocity", "-5"], ["--dt", "0"], ["--dt", "nan"],
                 ["--path", PATH, "--dt", "1"]):
        full = [*line, *args] if "--path" not in args else args
        res = run_cli("track", SEVEN, *full)
        assert res.exit_code == 2 and len(res.stderr.strip().splitlines()) == 1, (args, res)


def test_follow_with_dt_and_strict_limits_answers_velocity_then_goes_on():
    arm = load_arm(str(SEVEN))
    targets = _targets(arm, 3)
    text = "x,y,z,roll,pitch,yaw\n" + "".join(_pose_text(T) + "\n" for T in targets)
    slow = run_cli("track", SEVEN, "--q0", Q0_DEG, "--follow", "-", "--dt", "1", "--max-velocity", "10", "--strict-limits", input=text)
    fast = run_cli("track", SEVEN, "--q0", Q0_DEG, "--follow", "-", "--dt", "0.001", "--max-velocity", "10", "--strict-limits", input=text)
    assert [json.loads(x)["status"] for x in slow.stdout.splitlines()] == ["ok", "ok", "ok"] and slow.exit_code == 0, slow
    assert [json.loads(x)["t"] for x in slow.stdout.splitlines()] == [0.0, 1.0, 2.0]  # within the limit: the poses' times
    answers = [json.loads(x) for x in fast.stdout.splitlines()]
    assert answers[0]["status"] == "ok" and answers[1]["status"] == "velocity" and "over its limit of 10°/s" in answers[1]["message"]
    assert fast.exit_code == 3, fast
