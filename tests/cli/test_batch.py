"""Batch runs: ``rmms fk --q-file`` and ``rmms ik --targets`` stream, survive interrupts and resume.

The interruption tests start the real CLI as a subprocess, wait until rows are
in the output, send SIGINT or SIGTERM, check exit status 130 and the output
file, then ``--resume`` and compare with an uninterrupted run.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from rmms_cli.arm import load_arm
from rmms_cli.batch import jobs as batch
from rmms_cli.kinematics.fk import fk
from rmms_cli.modular.assembly import modular_fk
from rmms_cli.spatial import se3
from tests.conftest import CONFIGS, REPO, run_cli
from tests.support import random_q

ARM6 = CONFIGS / "rmms_6dof.yaml"
ARM_RPPR = CONFIGS / "cylindrical_rppr.yaml"


@pytest.fixture(scope="module")
def arm6():
    return load_arm(str(ARM6))


def _write_q_csv(path: Path, arm, Q: np.ndarray, comments: bool = True) -> list[int]:
    """CSV in user units (deg | m) with comments and blank lines; returns the line number of each row."""
    user = np.where(arm.chain.prismatic, Q, np.degrees(Q))
    lines = ["# joint vectors", ",".join(f"q{j + 1}" for j in range(arm.n))]
    rows = []
    for k, q in enumerate(user):
        if comments and k % 7 == 3:
            lines.append("")
            lines.append("# a comment")
        lines.append(",".join(repr(float(v)) for v in q))
        rows.append(len(lines))
    path.write_text("\n".join(lines) + "\n")
    return rows


def _write_targets(path: Path, T: np.ndarray, matrix: bool = False) -> list[int]:
    if matrix:
        lines = [",".join(batch.MATRIX_COLUMNS)] + [",".join(repr(float(v)) for v in t.ravel()) for t in T]
    else:
        rpy = np.degrees(se3.matrix_to_rpy(T[:, :3, :3]))
        lines = ["x,y,z,roll,pitch,yaw"] + [",".join(repr(float(v)) for v in (*t[:3, 3], *r)) for t, r in zip(T, rpy)]
    path.write_text("\n".join(lines) + "\n")
    return list(range(2, len(lines) + 1))


def _jsonl(path_or_text) -> list[dict]:
    text = path_or_text.read_text() if isinstance(path_or_text, Path) else path_or_text
    return [json.loads(line) for line in text.splitlines()]


def _assert_complete_lines(path: Path) -> list[dict]:
    data = path.read_bytes()
    assert data == b"" or data.endswith(b"\n"), "output ends in a partial line"
    return [json.loads(line) for line in data.decode().splitlines()]


# --- fk --q-file ---------------------------------------------------------------------------------


def test_fk_q_file_csv_equals_modular_fk_row_by_row(tmp_path: Path, arm6) -> None:
    Q = random_q(arm6, 300, seed=1, inner=0.9)
    rows = _write_q_csv(tmp_path / "q.csv", arm6, Q)
    result = run_cli("fk", ARM6, "--q-file", tmp_path / "q.csv")
    assert result.exit_code == 0, result
    assert result.stderr.strip() == "Done: 300 rows written"
    out = _jsonl(result.stdout)
    assert [o["row"] for o in out] == rows
    assert all(list(o) == ["row", "input_digest", "q", "T", "position", "rpy", "quaternion"] for o in out)
    T = np.array([o["T"] for o in out])
    np.testing.assert_allclose(np.array([o["q"] for o in out]), Q, atol=1e-12)
    np.testing.assert_allclose(T, modular_fk(arm6.chain, Q), atol=1e-12)
    np.testing.assert_allclose(np.array([o["position"] for o in out]), T[:, :3, 3], atol=0)
    for o, Tk in zip(out[:50], T[:50]):  # the vectorized rpy and quaternion against the scalar helpers
        np.testing.assert_allclose(se3.rpy_to_matrix(*o["rpy"]), Tk[:3, :3], atol=1e-12)
        np.testing.assert_allclose(o["quaternion"], se3.matrix_to_quaternion(Tk[:3, :3]), atol=1e-12)


def test_fk_q_file_single_row_equals_fk_json(tmp_path: Path, arm6) -> None:
    (tmp_path / "q.csv").write_text("q1,q2,q3,q4,q5,q6\n10,20,30,40,50,60\n")
    batch_out = _jsonl(run_cli("fk", ARM6, "--q-file", tmp_path / "q.csv").stdout)[0]
    single = json.loads(run_cli("fk", ARM6, "--q", "10 20 30 40 50 60", "--json").stdout)
    for key in ("q", "T", "position", "rpy", "quaternion"):
        np.testing.assert_allclose(batch_out[key], single[key], atol=1e-14)


def test_fk_q_file_jsonl_is_si_and_rad_csv(tmp_path: Path) -> None:
    arm = load_arm(str(ARM_RPPR))
    Q = random_q(arm, 40, seed=2, inner=0.9)
    lines = []
    for k, q in enumerate(Q):
        lines.append(json.dumps(q.tolist()) if k % 2 else json.dumps({"q": q.tolist(), "converged": True}))
    (tmp_path / "q.jsonl").write_text("\n".join(lines) + "\n")
    a = _jsonl(run_cli("fk", ARM_RPPR, "--q-file", tmp_path / "q.jsonl").stdout)
    np.testing.assert_allclose(np.array([o["T"] for o in a]), modular_fk(arm.chain, Q), atol=1e-12)
    # CSV with --rad: revolute values in radians, prismatic in metres
    (tmp_path / "q.csv").write_text("q1,q2,q3,q4\n" + "".join(",".join(map(repr, q.tolist())) + "\n" for q in Q))
    b = _jsonl(run_cli("fk", ARM_RPPR, "--q-file", tmp_path / "q.csv", "--rad").stdout)
    np.testing.assert_allclose(np.array([o["T"] for o in b]), modular_fk(arm.chain, Q), atol=1e-12)


def test_fk_q_file_columns_in_any_order(tmp_path: Path, arm6) -> None:
    (tmp_path / "a.csv").write_text("q1,q2,q3,q4,q5,q6\n1,2,3,4,5,6\n")
    (tmp_path / "b.csv").write_text(" Q6 , q5,q4,q3,q2,q1\n6,5,4,3,2,1\n")
    a = _jsonl(run_cli("fk", ARM6, "--q-file", tmp_path / "a.csv").stdout)
    b = _jsonl(run_cli("fk", ARM6, "--q-file", tmp_path / "b.csv").stdout)
    assert a == b


def test_fk_csv_output_parses_back(tmp_path: Path, arm6) -> None:
    Q = random_q(arm6, 100, seed=3, inner=0.9)
    rows = _write_q_csv(tmp_path / "q.csv", arm6, Q)
    result = run_cli("fk", ARM6, "--q-file", tmp_path / "q.csv", "-o", tmp_path / "out.csv")
    assert result.exit_code == 0, result
    assert result.stdout == ""
    lines = (tmp_path / "out.csv").read_text().splitlines()
    header = lines[0].split(",")
    assert header[:8] == ["row", "input_digest", "q1_rad", "q2_rad", "q3_rad", "q4_rad", "q5_rad", "q6_rad"]
    assert header[8:24] == list(batch.MATRIX_COLUMNS)
    assert header[24:] == ["x_m", "y_m", "z_m", "roll_rad", "pitch_rad", "yaw_rad", "qw", "qx", "qy", "qz"]
    cells = [line.split(",") for line in lines[1:]]
    assert all(re.fullmatch(r"[0-9a-f]{16}", c[1]) for c in cells)
    data = np.array([[float(x) for i, x in enumerate(c) if i != 1] for c in cells])
    assert data[:, 0].astype(int).tolist() == rows
    np.testing.assert_allclose(data[:, 1:7], Q, atol=1e-12)
    np.testing.assert_allclose(data[:, 7:23].reshape(-1, 4, 4), modular_fk(arm6.chain, Q), atol=1e-12)


def test_fk_q_file_out_of_limits_is_one_warning(tmp_path: Path) -> None:
    (tmp_path / "q.csv").write_text("q1,q2,q3,q4\n0,0.1,0.1,0\n0,0.5,0.1,0\n0,0.4,-0.2,0\n")
    result = run_cli("fk", ARM_RPPR, "--q-file", tmp_path / "q.csv")
    assert result.exit_code == 0, result
    assert len(_jsonl(result.stdout)) == 3
    assert result.stderr.splitlines()[-1] == (
        "Warning: 2 row(s) have joint values outside the joint limits (first: line 3, q2); their poses were computed anyway"
    )


def test_fk_q_file_at_prismatic_limits_and_tiny_and_huge_values(tmp_path: Path) -> None:
    arm = load_arm(str(ARM_RPPR))
    Q = np.array([[0, 0, 0, 0], [np.pi, 0.3, 0.3, -np.pi], [1e-12, 1e-12, 0.3 - 1e-12, 0], [0, 0.3, 0, 1e6]])
    (tmp_path / "q.jsonl").write_text("".join(json.dumps(q.tolist()) + "\n" for q in Q))
    result = run_cli("fk", ARM_RPPR, "--q-file", tmp_path / "q.jsonl")
    assert result.exit_code == 0, result
    assert "NaN" not in result.stdout and "Infinity" not in result.stdout
    np.testing.assert_allclose(np.array([o["T"] for o in _jsonl(result.stdout)]), modular_fk(arm.chain, Q), atol=1e-9)


# --- bad rows ------------------------------------------------------------------------------------


BAD_Q_FILES = [
    ("q1,q2,q3,q4,q5,q6\n1,2,3,4,5,6\n1,2,x,4,5,6\n", r"line 3, column q3: 'x' is not a number"),
    ("q1,q2,q3,q4,q5,q6\n1,2,3,4,5\n", r"line 2: expected 6 comma-separated values \(q1,q2,q3,q4,q5,q6\), got 5"),
    ("q1,q2,q3,q4,q5,q6\n1,2,3,4,5,nan\n", r"line 2, column q6: 'nan' is not a finite number of magnitude at most 1e\+09"),
    ("q1,q2,q3,q4,q5,q6\n1,2,3,4,5,1e400\n", r"line 2, column q6: '1e400' is not a finite number .*"),
    ("q1,q2,q3,q4,q5,q6\n1,2,,4,5,6\n", r"line 2, column q3: empty value, expected a number"),
    ("q1,q2,q3,q4,q5,q7\n", r"line 1: header: unknown column 'q7' \(did you mean 'q6'\?\); expected the columns q1,q2,q3,q4,q5,q6"),
    ("q1,q2,q3,q4,q5\n", r"line 1: header: missing column 'q6'; expected the columns q1,q2,q3,q4,q5,q6"),
    ("q1,q2,q3,q4,q5,q5,q6\n", r"line 1: column 'q5' appears twice in the header"),
    ("# only a comment\n\n", r"no data: expected a CSV header q1,q2,q3,q4,q5,q6 or JSON Lines of joint vectors"),
    ("[1, 2, 3, 4, 5, 6]\n[1, 2, 3]\n", r"line 2: expected a list of 6 joint values, got 3 values"),
    ('{"q": [1, 2, 3, 4, 5, 6]}\n{"qq": [1, 2, 3, 4, 5, 6]}\n', r'line 2: expected an object with the key "q" \(joint values in SI\)'),
    ('{"q": [1, 2, 3, 4, 5, 6], "qs": 1}\n', r"line 1: unknown key 'qs' \(did you mean 'q'\?\)"),
    ("[1, 2, 3, 4, 5, NaN]\n", r"line 1: value 6 is not a finite number of magnitude at most 1e\+09"),
    ('{"q": [1, 2, 3, 4, 5, true]}\n', r"line 1, q: value 6 is not a number: true"),
    ("[1, 2, 3, 4, 5, 6\n", r"line 1: not valid JSON \(.*\)"),
]


@pytest.mark.parametrize("text, pattern", BAD_Q_FILES)
def test_fk_q_file_bad_row_names_file_line_and_column(tmp_path: Path, text: str, pattern: str) -> None:
    path = tmp_path / "q.csv"
    path.write_text(text)
    result = run_cli("fk", ARM6, "--q-file", path, "-o", tmp_path / "out.jsonl")
    assert result.exit_code == 2, result
    assert result.stderr.strip().splitlines()[-1] == result.stderr.strip(), result  # one line
    assert re.fullmatch(rf"Error: {re.escape(str(path))}: {pattern}", result.stderr.strip()), result.stderr


def test_q_file_not_utf8_and_too_long_lines(tmp_path: Path) -> None:
    path = tmp_path / "q.csv"
    path.write_bytes(b"q1,q2,q3,q4,q5,q6\n1,2,3,4,5,6\n1,2,3,4,5,6 \xe9\n")
    result = run_cli("fk", ARM6, "--q-file", path)
    assert result.exit_code == 2
    assert result.stderr.strip() == f"Error: {path}: line 3: not UTF-8 text (byte 12 of the line)"
    path.write_bytes(b"q1,q2,q3,q4,q5,q6\n" + b"1," * (batch.MAX_LINE_BYTES // 2 + 1) + b"\n")
    result = run_cli("fk", ARM6, "--q-file", path)
    assert result.exit_code == 2
    assert result.stderr.strip() == f"Error: {path}: line 2: line is longer than the limit of {batch.MAX_LINE_BYTES} bytes"


def test_fk_bad_rows_fail_keeps_earlier_chunks_and_skip_reports_them(tmp_path: Path, arm6) -> None:
    Q = random_q(arm6, 30, seed=4, inner=0.9)
    user = np.degrees(Q)
    lines = ["q1,q2,q3,q4,q5,q6"] + [",".join(map(repr, q.tolist())) for q in user]
    lines[12] = "1,2,3,four,5,6"
    lines[25] = "1,2,3"
    (tmp_path / "q.csv").write_text("\n".join(lines) + "\n")
    out = tmp_path / "out.jsonl"
    fail = run_cli("fk", ARM6, "--q-file", tmp_path / "q.csv", "-o", out, "--chunk-size", "5")
    assert fail.exit_code == 2
    assert fail.stderr.strip() == f"Error: {tmp_path / 'q.csv'}: line 13, column q4: 'four' is not a number"
    assert [o["row"] for o in _assert_complete_lines(out)] == list(range(2, 12))  # two whole chunks

    skip = run_cli("fk", ARM6, "--q-file", tmp_path / "q.csv", "-o", out, "--on-error", "skip")
    assert skip.exit_code == 0, skip
    assert skip.stderr.splitlines() == [
        "Skipped 2 bad rows:",
        f"  {tmp_path / 'q.csv'}: line 13, column q4: 'four' is not a number",
        f"  {tmp_path / 'q.csv'}: line 26: expected 6 comma-separated values (q1,q2,q3,q4,q5,q6), got 3",
        f"Done: 28 rows written to {out}; 2 bad skipped",
    ]
    got = _assert_complete_lines(out)
    assert [o["row"] for o in got] == [r for r in range(2, 32) if r not in (13, 26)]
    keep = [k for k in range(30) if k + 2 not in (13, 26)]
    np.testing.assert_allclose(np.array([o["T"] for o in got]), modular_fk(arm6.chain, Q[keep]), atol=1e-12)


def test_skip_with_no_valid_row_is_exit_2(tmp_path: Path) -> None:
    (tmp_path / "q.csv").write_text("q1,q2,q3,q4,q5,q6\na,b,c,d,e,f\n")
    result = run_cli("fk", ARM6, "--q-file", tmp_path / "q.csv", "--on-error", "skip")
    assert result.exit_code == 2
    assert result.stderr.splitlines()[-1] == "Done: 0 rows written; 1 bad skipped"


def test_fk_batch_option_errors(tmp_path: Path) -> None:
    q = tmp_path / "q.csv"
    q.write_text("q1,q2,q3,q4,q5,q6\n0,0,0,0,0,0\n")
    cases = [
        (["--q-file", q, "--resume"], r"Error: --resume: needs -o/--output FILE .*"),
        (["--q-file", q, "--chunk-size", "0"], r"Error: --chunk-size: expected an integer from 1 to 100000, got 0"),
        (["--q-file", q, "-o", q], rf"Error: {re.escape(str(q))}: the output file is an input of this run \(a file of rows\); choose another output file"),
        (["--q-file", q, "-o", tmp_path], r"Error: Invalid value for '-o' / '--output': .* is a directory\."),
        (["--q-file", q, "--json"], r"Error: --frames and --json are for a single --q; .*"),
        (["--q-file", tmp_path / "none.csv"], rf"Error: {re.escape(str(tmp_path / 'none.csv'))}: file not found"),
        (["--q-file", q, "--on-error", "ignore"], r"Error: Invalid value for '--on-error': 'ignore' is not one of 'fail', 'skip'\."),
    ]
    for args, pattern in cases:
        result = run_cli("fk", ARM6, *args)
        assert result.exit_code == 2, (args, result)
        assert re.fullmatch(pattern, result.stderr.strip().splitlines()[-1]), (args, result.stderr)


# --- ik --targets --------------------------------------------------------------------------------


def _fake_solver(arm):
    """A trivial stand-in for the IK engine: 'converged' iff the target is above z = 0.5 m."""

    def solve_chunk(T: np.ndarray) -> list[dict]:
        return [
            {
                "converged": bool(t[2, 3] > 0.5),
                "q": np.full(arm.n, t[2, 3]),
                "iterations": np.int64(3),
                "restarts_used": 0,
                "position_error": float(abs(t[0, 3])),
                "orientation_error": np.float64(0.0),
                "manipulability": 1.0,
                "method": "fake",
            }
            for t in T
        ]

    return solve_chunk


def test_run_ik_targets_with_a_fake_solver(tmp_path: Path, arm6, capsys) -> None:
    Q = random_q(arm6, 50, seed=5, inner=0.9)
    T = fk(arm6.dh, Q)
    rows = _write_targets(tmp_path / "t.csv", T)
    code = batch.run_ik_targets(arm6, str(tmp_path / "t.csv"), str(tmp_path / "o.jsonl"), _fake_solver(arm6), chunk_size=7)
    out = _assert_complete_lines(tmp_path / "o.jsonl")
    assert [o["row"] for o in out] == rows
    assert all(list(o) == ["row", "input_digest", *batch.IK_KEYS] for o in out)
    z = T[:, 2, 3]
    np.testing.assert_allclose([o["q"][0] for o in out], z, atol=1e-12)
    np.testing.assert_allclose([o["position_error"] for o in out], np.abs(T[:, 0, 3]), atol=1e-12)
    assert [o["converged"] for o in out] == (z > 0.5).tolist()
    assert code == (3 if np.any(z <= 0.5) else 0)
    n_conv = int(np.sum(z > 0.5))
    assert capsys.readouterr().err.strip() == f"Done: 50 rows written to {tmp_path / 'o.jsonl'}; {n_conv} of 50 converged"


def test_run_ik_targets_matrix_columns_equal_pose_columns(tmp_path: Path, arm6) -> None:
    T = fk(arm6.dh, random_q(arm6, 20, seed=6, inner=0.9))
    seen = []

    def solver(world_T: np.ndarray) -> list[dict]:
        seen.append(world_T.copy())
        return _fake_solver(arm6)(world_T)

    _write_targets(tmp_path / "pose.csv", T)
    _write_targets(tmp_path / "mat.csv", T, matrix=True)
    assert batch.run_ik_targets(arm6, str(tmp_path / "pose.csv"), str(tmp_path / "a.csv"), solver) in (0, 3)
    assert batch.run_ik_targets(arm6, str(tmp_path / "mat.csv"), str(tmp_path / "b.csv"), solver) in (0, 3)
    np.testing.assert_allclose(seen[0], T, atol=1e-12)
    np.testing.assert_allclose(seen[1], T, atol=1e-12)
    a = (tmp_path / "a.csv").read_text().splitlines()
    assert a[0] == (
        "row,input_digest,converged,q1_rad,q2_rad,q3_rad,q4_rad,q5_rad,q6_rad,iterations,restarts_used,"
        "position_error_m,orientation_error_rad,manipulability,method"
    )
    assert a[1].split(",")[2] in ("true", "false") and a[1].endswith(",fake")


def test_run_ik_targets_never_writes_nan(tmp_path: Path, arm6) -> None:
    _write_targets(tmp_path / "t.csv", fk(arm6.dh, random_q(arm6, 5, seed=7, inner=0.9)))

    def bad_solver(T):
        res = _fake_solver(arm6)(T)
        res[-1]["manipulability"] = float("nan")
        return res

    with pytest.raises(RuntimeError, match=r"internal error: a result in lines 2-6 is not finite or not JSON"):
        batch.run_ik_targets(arm6, str(tmp_path / "t.csv"), str(tmp_path / "o.jsonl"), bad_solver)
    assert (tmp_path / "o.jsonl").read_text() == ""


BAD_TARGETS = [
    ("x,y,z,roll,pitch,yaw\n0.1,0.2,0.3,0,0,0\n0.1,0.2,0.3,0,abc,0\n", r"line 3, column pitch: 'abc' is not a number"),
    ("x,y,z,roll,pitch,yaw\n0.1,0.2,0.3,0,0\n", r"line 2: expected 6 comma-separated values \(x,y,z,roll,pitch,yaw\), got 5"),
    ("x,y,z,roll,pitch,yaw\n0.1,0.2,inf,0,0,0\n", r"line 2, column z: 'inf' is not a finite number of magnitude at most 1e\+09"),
    ("x,y,z,roll,pitch,yow\n", r"line 1: header: unknown column 'yow' \(did you mean 'yaw'\?\); expected the columns x,y,z,roll,pitch,yaw .*"),
    ("x,y,z\n", r"line 1: header: missing column 'roll'; expected the columns .*"),
    ("0.1,0.2,0.3,0,0,0\n", r"line 1: the first line must be a header naming the columns x,y,z,roll,pitch,yaw \(m, deg\) or m00,m01,\.\.\.,m33, got numbers"),
    ("", r"no header: expected the columns x,y,z,roll,pitch,yaw or m00\.\.m33"),
    (
        ",".join(batch.MATRIX_COLUMNS) + "\n" + "2,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1\n",
        r"line 2: columns m00\.\.m33: not a rigid transform: rotation block is not orthonormal .*",
    ),
    (
        ",".join(batch.MATRIX_COLUMNS) + "\n" + "1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0.5,1\n",
        r"line 2: columns m00\.\.m33: not a rigid transform: last row must be \[0, 0, 0, 1\], got .*",
    ),
]


@pytest.mark.parametrize("text, pattern", BAD_TARGETS)
def test_run_ik_targets_bad_rows(tmp_path: Path, arm6, text: str, pattern: str) -> None:
    path = tmp_path / "t.csv"
    path.write_text(text)
    with pytest.raises(batch.RmmsInputError, match=rf"^{re.escape(str(path))}: {pattern}$"):
        batch.run_ik_targets(arm6, str(path), None, _fake_solver(arm6))


def test_ik_targets_cli_bad_row_fail_and_skip(tmp_path: Path, arm6) -> None:
    T = fk(arm6.dh, random_q(arm6, 6, seed=8, inner=0.9))
    _write_targets(tmp_path / "t.csv", T)
    lines = (tmp_path / "t.csv").read_text().splitlines()
    lines[3] = "0.1,0.2,0.3,0,abc,0"
    (tmp_path / "t.csv").write_text("\n".join(lines) + "\n")
    fail = run_cli("ik", ARM6, "--targets", tmp_path / "t.csv", "--seed", "1")
    assert fail.exit_code == 2
    assert fail.stderr.strip() == f"Error: {tmp_path / 't.csv'}: line 4, column pitch: 'abc' is not a number"
    skip = run_cli("ik", ARM6, "--targets", tmp_path / "t.csv", "--seed", "1", "--on-error", "skip")
    assert skip.exit_code in (0, 3), skip
    assert skip.stderr.splitlines()[:2] == ["Skipped 1 bad row:", f"  {tmp_path / 't.csv'}: line 4, column pitch: 'abc' is not a number"]
    out = _jsonl(skip.stdout)
    assert [o["row"] for o in out] == [2, 3, 5, 6, 7]
    for o, k in zip(out, [0, 1, 3, 4, 5]):  # the real solver: FK of a converged solution is the target
        if o["converged"]:
            np.testing.assert_allclose(fk(arm6.dh, np.array(o["q"])), T[k], atol=1e-6)
    assert sum(o["converged"] for o in out) >= 4


def test_ik_targets_unreachable_target_is_exit_3(tmp_path: Path) -> None:
    (tmp_path / "t.csv").write_text("x,y,z,roll,pitch,yaw\n5,5,5,0,0,0\n")
    result = run_cli("ik", ARM6, "--targets", tmp_path / "t.csv", "-o", tmp_path / "o.csv", "--restarts", "1", "--seed", "0")
    assert result.exit_code == 3, result
    assert result.stderr.strip() == f"Done: 1 row written to {tmp_path / 'o.csv'}; 0 of 1 converged"
    row = (tmp_path / "o.csv").read_text().splitlines()[1].split(",")
    assert row[0] == "2" and row[2] == "false"
    assert all(np.isfinite(float(c)) for c in row[3:-1])


# --- streaming and memory ------------------------------------------------------------------------


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "rmms_cli", *map(str, args)]


def _env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _wait_for(predicate, proc: subprocess.Popen, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        if proc.poll() is not None:
            raise AssertionError(f"process ended early with {proc.returncode}: {proc.stderr.read()}")
        if time.monotonic() > deadline:
            proc.kill()
            raise AssertionError("timed out waiting for the batch run")
        time.sleep(0.01)


def _count_lines(path: Path) -> int:
    try:
        return path.read_bytes().count(b"\n")
    except FileNotFoundError:
        return 0


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs a FIFO")
def test_results_are_written_while_the_input_is_still_coming(tmp_path: Path) -> None:
    fifo = tmp_path / "in.csv"
    os.mkfifo(fifo)
    out = tmp_path / "out.jsonl"
    proc = subprocess.Popen(_cli("fk", ARM6, "--q-file", fifo, "-o", out, "--chunk-size", "10"), env=_env(), stderr=subprocess.PIPE, text=True)
    with open(fifo, "w") as feed:
        feed.write("q1,q2,q3,q4,q5,q6\n" + "1,2,3,4,5,6\n" * 25)
        feed.flush()
        _wait_for(lambda: _count_lines(out) >= 20, proc)
        assert proc.poll() is None  # still waiting for input, yet two chunks are on disk
        assert _count_lines(out) == 20
        feed.write("1,2,3,4,5,6\n" * 5)
    assert proc.wait(timeout=60) == 0
    assert [o["row"] for o in _assert_complete_lines(out)] == list(range(2, 32))


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs a FIFO")
def test_interrupt_while_waiting_for_input(tmp_path: Path) -> None:
    fifo = tmp_path / "in.csv"
    os.mkfifo(fifo)
    out = tmp_path / "out.csv"
    proc = subprocess.Popen(_cli("fk", ARM6, "--q-file", fifo, "-o", out, "--chunk-size", "4"), env=_env(), stderr=subprocess.PIPE, text=True)
    with open(fifo, "w") as feed:
        feed.write("q1,q2,q3,q4,q5,q6\n" + "1,2,3,4,5,6\n" * 6)
        feed.flush()
        _wait_for(lambda: _count_lines(out) >= 5, proc)  # header + one chunk
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=60) == 130
    assert proc.stderr.read().strip() == f"Interrupted by SIGINT: 4 rows written to {out}; run again with --resume to continue"
    lines = out.read_text().splitlines()
    assert len(lines) == 5 and all(len(line.split(",")) == 34 for line in lines)


MEMORY_SCRIPT = textwrap.dedent(
    """
    import os, resource, sys, tempfile, threading
    from rmms_cli.batch.jobs import run_ik_targets
    from rmms_cli.arm import load_arm

    arm = load_arm(sys.argv[1])

    def solve_chunk(T):
        return [{"converged": True, "q": [0.0] * arm.n, "iterations": 1, "restarts_used": 0,
                 "position_error": 0.0, "orientation_error": 0.0, "manipulability": 1.0, "method": "stub"}
                for _ in range(len(T))]

    def feed(path, n):  # a generator-fed file: the rows never exist all at once, not even on disk
        with open(path, "w") as fh:
            fh.write("x,y,z,roll,pitch,yaw\\n")
            for start in range(0, n, 10_000):
                fh.write("".join(f"0.{k % 997},0.25,0.5,{k % 360},10,20\\n" for k in range(start, min(n, start + 10_000))))

    def run(n):
        path = os.path.join(tempfile.mkdtemp(), "targets.csv")
        os.mkfifo(path)
        t = threading.Thread(target=feed, args=(path, n))
        t.start()
        code = run_ik_targets(arm, path, os.devnull, solve_chunk)
        t.join()
        assert code == 0, code
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss

    small = run(20_000)
    big = run(1_000_000)
    print(small, big)
    """
)


@pytest.mark.slow
@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs a FIFO")
def test_memory_stays_flat_for_a_million_rows(tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, "-c", MEMORY_SCRIPT, str(ARM6)], env=_env(), capture_output=True, text=True, timeout=600
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.splitlines()[-1] == f"Done: 1000000 rows written to {os.devnull}; 1000000 of 1000000 converged"
    small_kb, big_kb = map(int, proc.stdout.split())
    # Holding a million parsed rows or result lines would take hundreds of MB.
    assert big_kb - small_kb < 20 * 1024, (small_kb, big_kb)


# --- interrupt and resume ------------------------------------------------------------------------


@pytest.fixture(scope="module")
def fk_job(tmp_path_factory):
    """A 10,000-row joint file and its uninterrupted result."""
    d = tmp_path_factory.mktemp("fkjob")
    arm = load_arm(str(ARM6))
    _write_q_csv(d / "q.csv", arm, random_q(arm, 10_000, seed=9, inner=0.9))
    ref = d / "ref.jsonl"
    result = run_cli("fk", ARM6, "--q-file", d / "q.csv", "-o", ref)
    assert result.exit_code == 0, result
    return d / "q.csv", ref.read_text().splitlines()


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_fk_q_file_interrupt_then_resume(tmp_path: Path, fk_job, sig) -> None:
    q_file, ref_lines = fk_job
    out = tmp_path / "out.jsonl"
    proc = subprocess.Popen(_cli("fk", ARM6, "--q-file", q_file, "-o", out, "--chunk-size", "1"), env=_env(), stderr=subprocess.PIPE, text=True)
    _wait_for(lambda: _count_lines(out) >= 50, proc)
    proc.send_signal(sig)
    assert proc.wait(timeout=60) == 130
    err = proc.stderr.read().strip()
    done = _assert_complete_lines(out)
    assert 50 <= len(done) < len(ref_lines)
    assert err == f"Interrupted by {sig.name}: {len(done)} rows written to {out}; run again with --resume to continue"
    assert out.read_text().splitlines() == ref_lines[: len(done)]  # the finished rows, exactly

    resumed = run_cli("fk", ARM6, "--q-file", q_file, "-o", out, "--resume")
    assert resumed.exit_code == 0, resumed
    assert resumed.stderr.strip() == f"Done: {len(ref_lines) - len(done)} rows written to {out}; {len(done)} kept from before (--resume)"
    assert out.read_text().splitlines() == ref_lines  # every row once, in input order


@pytest.fixture(scope="module")
def fk_small_job(tmp_path_factory):
    d = tmp_path_factory.mktemp("fksmall")
    arm = load_arm(str(ARM6))
    _write_q_csv(d / "q.csv", arm, random_q(arm, 1500, seed=13, inner=0.9))
    result = run_cli("fk", ARM6, "--q-file", d / "q.csv", "-o", d / "ref.jsonl")
    assert result.exit_code == 0, result
    return d / "q.csv", (d / "ref.jsonl").read_text().splitlines()


def test_resume_drops_a_partial_last_line_and_recomputes_nothing_kept(tmp_path: Path, fk_small_job) -> None:
    q_file, ref_lines = fk_small_job
    out = tmp_path / "out.jsonl"
    head = "\n".join(ref_lines[:1000]) + "\n"
    # Mark the kept rows: if they were recomputed, the marks would disappear.
    marked = head.replace('"position": [', '"position": [ ')
    out.write_text(marked + ref_lines[1000][: len(ref_lines[1000]) // 2])
    result = run_cli("fk", ARM6, "--q-file", q_file, "-o", out, "--resume")
    assert result.exit_code == 0, result
    lines = out.read_text().splitlines()
    assert lines[:1000] == marked.splitlines()
    assert lines[1000:] == ref_lines[1000:]


def test_resume_of_a_finished_run_adds_nothing(tmp_path: Path, fk_small_job) -> None:
    q_file, ref_lines = fk_small_job
    out = tmp_path / "out.jsonl"
    out.write_text("\n".join(ref_lines) + "\n")
    result = run_cli("fk", ARM6, "--q-file", q_file, "-o", out, "--resume")
    assert result.exit_code == 0
    assert result.stderr.strip() == f"Done: 0 rows written to {out}; {len(ref_lines)} kept from before (--resume)"
    assert out.read_text().splitlines() == ref_lines


def test_resume_without_an_output_file_starts_fresh(tmp_path: Path, arm6) -> None:
    _write_q_csv(tmp_path / "q.csv", arm6, random_q(arm6, 10, seed=10, inner=0.9))
    result = run_cli("fk", ARM6, "--q-file", tmp_path / "q.csv", "-o", tmp_path / "new.csv", "--resume")
    assert result.exit_code == 0, result
    assert len((tmp_path / "new.csv").read_text().splitlines()) == 11


def test_resume_refuses_an_output_of_another_run(tmp_path: Path, arm6) -> None:
    Q = random_q(arm6, 20, seed=11, inner=0.9)
    _write_q_csv(tmp_path / "q.csv", arm6, Q, comments=False)
    _write_q_csv(tmp_path / "other.csv", arm6, Q + 0.1, comments=False)
    run_cli("fk", ARM6, "--q-file", tmp_path / "other.csv", "-o", tmp_path / "other.jsonl")
    run_cli("fk", ARM6, "--q-file", tmp_path / "other.csv", "-o", tmp_path / "other.csv.out.csv")
    (tmp_path / "ik.jsonl").write_text('{"row": 2, "converged": true, "q": [0,0,0,0,0,0], "iterations": 1, "restarts_used": 0, '
                                       '"position_error": 0, "orientation_error": 0, "manipulability": 1, "method": "sr"}\n')
    (tmp_path / "header.csv").write_text("row,q1,q2\n")
    run_cli("fk", ARM6, "--q-file", tmp_path / "q.csv", "-o", tmp_path / "good.jsonl")
    (tmp_path / "late.jsonl").write_text((tmp_path / "good.jsonl").read_text().replace('"row": 3,', '"row": 99,', 1))
    cases = [
        ("other.jsonl", r"line 1: cannot resume: this row's q differs from the input \(the output was written for another input\?\)"),
        ("ik.jsonl", r"line 1: cannot resume: not a result line of this run \(expected the keys row, input_digest, q, T, position, rpy, "
                     r"quaternion; a line without 'input_digest' was written by an older rmms, which --resume cannot check\)"),
        ("header.csv", r"line 1: cannot resume: the header does not match this run \(expected row,input_digest,q1_rad,q2_rad,\.\.\.\)"),
        ("late.jsonl", r"line 2: cannot resume: row 4 does not follow row 99"),
    ]
    for name, pattern in cases:
        target = tmp_path / name
        before = target.read_bytes()
        result = run_cli("fk", ARM6, "--q-file", tmp_path / "q.csv", "-o", target, "--resume")
        assert result.exit_code == 2, (name, result)
        assert re.fullmatch(rf"Error: {re.escape(str(target))}: {pattern}", result.stderr.strip()), (name, result.stderr)
        assert target.read_bytes() == before  # refused before touching the file
    # the right output of a *shorter* input: rows that the input does not have
    (tmp_path / "short.csv").write_text("q1,q2,q3,q4,q5,q6\n" + "0,0,0,0,0,0\n" * 3)
    result = run_cli("fk", ARM6, "--q-file", tmp_path / "short.csv", "-o", tmp_path / "other.jsonl", "--resume")
    assert result.exit_code == 2
    assert "cannot resume" in result.stderr and result.stderr.count("\n") == 1


@pytest.fixture(scope="module")
def ik_job(tmp_path_factory):
    """400 reachable targets and an uninterrupted ``rmms ik --targets`` run."""
    d = tmp_path_factory.mktemp("ikjob")
    arm = load_arm(str(ARM6))
    T = fk(arm.dh, random_q(arm, 400, seed=12, inner=0.9))
    _write_targets(d / "t.csv", T)
    ref = d / "ref.jsonl"
    result = run_cli("ik", ARM6, "--targets", d / "t.csv", "-o", ref, "--seed", "3")
    assert result.exit_code in (0, 3), result
    return d / "t.csv", T, _jsonl(ref)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_ik_targets_interrupt_then_resume(tmp_path: Path, ik_job, arm6, sig) -> None:
    targets, T, ref = ik_job
    out = tmp_path / "out.jsonl"
    proc = subprocess.Popen(
        _cli("ik", ARM6, "--targets", targets, "-o", out, "--seed", "3", "--chunk-size", "4"), env=_env(), stderr=subprocess.PIPE, text=True
    )
    _wait_for(lambda: _count_lines(out) >= 8, proc)
    proc.send_signal(sig)
    assert proc.wait(timeout=60) == 130
    err = proc.stderr.read().strip()
    done = _assert_complete_lines(out)
    assert 8 <= len(done) < len(ref)
    assert re.fullmatch(
        rf"Interrupted by {sig.name}: {len(done)} rows written to {re.escape(str(out))}; \d+ of {len(done)} converged; "
        r"run again with --resume to continue",
        err,
    ), err

    resumed = run_cli("ik", ARM6, "--targets", targets, "-o", out, "--seed", "3", "--resume")
    assert resumed.exit_code in (0, 3), resumed
    assert resumed.stderr.startswith(f"Done: {len(ref) - len(done)} rows written to {out}; {len(done)} kept from before (--resume); ")
    final = _assert_complete_lines(out)
    assert final[: len(done)] == done  # kept, not recomputed
    assert [o["row"] for o in final] == [o["row"] for o in ref] == list(range(2, 402))
    for a, b in zip(final, ref):
        if a["restarts_used"] == 0 and b["restarts_used"] == 0:
            assert a == b  # the same Newton iterations from the same start
        if a["converged"]:  # restarts are random per chunk: check the solution itself
            np.testing.assert_allclose(fk(arm6.dh, np.array(a["q"])), T[a["row"] - 2], atol=1e-6)
    assert sum(o["converged"] for o in final) >= 0.95 * len(final)


def test_ik_resume_refuses_fk_output(tmp_path: Path, ik_job, fk_small_job) -> None:
    targets, _, _ = ik_job
    out = tmp_path / "out.jsonl"
    out.write_text("\n".join(fk_small_job[1][:3]) + "\n")
    result = run_cli("ik", ARM6, "--targets", targets, "-o", out, "--resume")
    assert result.exit_code == 2
    assert result.stderr.strip() == (
        f"Error: {out}: line 1: cannot resume: not a result line of this run (expected the keys row, input_digest, converged, q, "
        "iterations, restarts_used, position_error, orientation_error, manipulability, method, branch, polished)"
    )
