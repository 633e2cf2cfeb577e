"""Faults around batch runs and every command (issue 10, points 6-9 and 16-18; issue 11, point 5).

Each test reproduces a failure that rmms 0.1 had: two runs on one ``-o``, a
``--resume`` that overwrote an unrelated file, stale IK answers kept by
``--resume``, write errors and closed or odd streams that gave tracebacks,
signals during start-up, and CSV output that rmms could not read back. The
process tests run the real command line (``python -m rmms_cli``).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from rmms_cli.arm import load_arm
from rmms_cli.kinematics.fk import fk
from tests.cli.test_batch import (
    ARM6,
    _count_lines,
    _wait_for,
    _write_q_csv,
    _write_targets,
)
from tests.conftest import CONFIGS, REPO, run_cli
from tests.support import random_q

PLANAR = CONFIGS / "planar_3dof.yaml"


def _cli(*args: object) -> list[str]:
    return [sys.executable, "-m", "rmms_cli", *map(str, args)]


def _env(**extra: str) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    env.update(extra)
    return env


def _run(*args: object, timeout: float = 120, **kwargs) -> subprocess.CompletedProcess:
    kwargs.setdefault("stdout", subprocess.PIPE)
    return subprocess.run(_cli(*args), env=kwargs.pop("env", _env()), stderr=subprocess.PIPE, text=True, timeout=timeout, **kwargs)


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def arm6():
    return load_arm(str(ARM6))


def _one_line_no_traceback(stderr: str) -> str:
    assert "Traceback" not in stderr, stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    return lines[0]


# --- 6: an exclusive lock on -o for the whole run ---------------------------------------------------


def _slow_run(tmp_path: Path, out: Path, *extra: str) -> tuple[subprocess.Popen, object]:
    """An fk run that keeps ``out`` open: its input is a FIFO fed by the test."""
    fifo = tmp_path / f"in-{out.name}.csv"
    os.mkfifo(fifo)
    proc = subprocess.Popen(_cli("fk", ARM6, "--q-file", fifo, "-o", out, "--chunk-size", "2", *extra), env=_env(),
                            stderr=subprocess.PIPE, text=True)
    feed = open(fifo, "w")  # noqa: SIM115 - the caller closes it
    return proc, feed


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs a FIFO")
@pytest.mark.parametrize("second_resumes", [False, True], ids=["fresh", "resume"])
def test_a_second_run_on_a_locked_output_is_refused_at_once(tmp_path: Path, second_resumes: bool) -> None:
    out = tmp_path / "out.jsonl"
    first, feed = _slow_run(tmp_path, out)
    with feed:
        feed.write("q1,q2,q3,q4,q5,q6\n" + "1,2,3,4,5,6\n" * 4)
        feed.flush()
        _wait_for(lambda: _count_lines(out) >= 4, first)
        _write_q_csv(tmp_path / "other.csv", load_arm(str(ARM6)), np.zeros((50, 6)), comments=False)
        t0 = time.monotonic()
        second = _run("fk", ARM6, "--q-file", tmp_path / "other.csv", "-o", out, *(["--resume"] if second_resumes else []))
        elapsed = time.monotonic() - t0
        assert first.poll() is None  # the first run is still going: the second one did not wait for it
        assert second.returncode == 2, second.stderr
        assert _one_line_no_traceback(second.stderr) == (
            f"Error: {out}: another rmms run is writing to this file (it is locked); wait for it to finish or choose another output file"
        )
        assert elapsed < 30
        feed.write("1,2,3,4,5,6\n" * 2)
    assert first.wait(timeout=60) == 0
    rows = [json.loads(line)["row"] for line in out.read_text().splitlines()]
    assert rows == list(range(2, 8))  # the first run's rows, all of them, once


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs a FIFO")
def test_two_concurrent_resumes_of_one_partial_file_do_not_duplicate_rows(tmp_path: Path, arm6) -> None:
    q = tmp_path / "q.csv"
    _write_q_csv(q, arm6, random_q(arm6, 3000, seed=5, inner=0.9), comments=False)
    ref = tmp_path / "ref.jsonl"
    assert run_cli("fk", ARM6, "--q-file", q, "-o", ref).exit_code == 0
    ref_lines = ref.read_text().splitlines()
    out = tmp_path / "out.jsonl"
    out.write_text("\n".join(ref_lines[:1000]) + "\n")
    procs = [subprocess.Popen(_cli("fk", ARM6, "--q-file", q, "-o", out, "--resume", "--chunk-size", "1"), env=_env(),
                              stderr=subprocess.PIPE, text=True) for _ in range(2)]
    codes = sorted(p.wait(timeout=120) for p in procs)
    errors = [p.stderr.read() for p in procs]
    assert codes == [0, 2], errors
    assert any("another rmms run is writing to this file" in e for e in errors)
    assert out.read_text().splitlines() == ref_lines


# --- 7: --resume never destroys a file that is not this run's output ---------------------------------


@pytest.mark.parametrize(
    "name, content",
    [
        ("notes.jsonl", b"my notes, no newline"),
        ("notes.csv", b"my notes, no newline"),
        ("notes2.jsonl", b"line one\nline two, no newline"),
        ("header_only.csv", b"row,input_digest"),
    ],
)
def test_resume_refuses_a_file_without_result_lines_and_leaves_it(tmp_path: Path, arm6, name: str, content: bytes) -> None:
    _write_q_csv(tmp_path / "q.csv", arm6, random_q(arm6, 5, seed=1, inner=0.9), comments=False)
    target = tmp_path / name
    target.write_bytes(content)
    result = run_cli("fk", ARM6, "--q-file", tmp_path / "q.csv", "-o", target, "--resume")
    assert result.exit_code == 2, result
    assert result.stderr.startswith(f"Error: {target}: ") and "cannot resume" in result.stderr
    assert result.stderr.count("\n") == 1
    assert target.read_bytes() == content


def test_resume_drops_a_partial_line_only_after_result_lines(tmp_path: Path, arm6) -> None:
    _write_q_csv(tmp_path / "q.csv", arm6, random_q(arm6, 5, seed=1, inner=0.9), comments=False)
    ref = tmp_path / "ref.jsonl"
    assert run_cli("fk", ARM6, "--q-file", tmp_path / "q.csv", "-o", ref).exit_code == 0
    lines = ref.read_text().splitlines()
    out = tmp_path / "out.jsonl"
    out.write_text(lines[0] + "\nmy notes, no newline")  # a line of this run, then something that is not the start of one
    result = run_cli("fk", ARM6, "--q-file", tmp_path / "q.csv", "-o", out, "--resume")
    assert result.exit_code == 2
    assert "line 2: cannot resume: the last line (it has no line end) is not the beginning of a result line" in result.stderr
    out.write_text(lines[0] + "\n" + lines[1][:40])
    result = run_cli("fk", ARM6, "--q-file", tmp_path / "q.csv", "-o", out, "--resume")
    assert result.exit_code == 0, result
    assert out.read_text().splitlines() == lines


# --- 8: ik --resume checks the targets of the rows already done --------------------------------------


@pytest.mark.parametrize("method", ["sr", "auto"])
def test_ik_resume_refuses_a_changed_target_in_the_done_region(tmp_path: Path, arm6, method: str) -> None:
    T = fk(arm6.dh, random_q(arm6, 30, seed=21, inner=0.9))
    targets = tmp_path / "t.csv"
    _write_targets(targets, T)
    out = tmp_path / "out.jsonl"
    assert run_cli("ik", ARM6, "--targets", targets, "-o", out, "--method", method).exit_code in (0, 3)
    lines = out.read_text().splitlines()
    out.write_text("\n".join(lines[:20]) + "\n")
    before = _digest(out)
    text = targets.read_text().splitlines()
    cells = text[10].split(",")
    cells[0] = repr(float(cells[0]) + 1e-9)  # line 11 of the targets, row 11: inside the done region
    text[10] = ",".join(cells)
    targets.write_text("\n".join(text) + "\n")
    result = run_cli("ik", ARM6, "--targets", targets, "-o", out, "--resume", "--method", method)
    assert result.exit_code == 2, result
    assert result.stderr.strip() == (
        f"Error: {out}: line 10: cannot resume: this row's target differs from the input (the output was written for another input?)"
    )
    assert _digest(out) == before


def test_ik_all_resume_checks_targets_too(tmp_path: Path, arm6) -> None:
    T = fk(arm6.dh, random_q(arm6, 12, seed=22, inner=0.9))
    targets = tmp_path / "t.csv"
    _write_targets(targets, T)
    out = tmp_path / "all.jsonl"
    assert run_cli("ik", ARM6, "--targets", targets, "--all", "-o", out).exit_code in (0, 3)
    lines = out.read_text().splitlines()
    objs = [json.loads(line) for line in lines]
    assert all(list(o) == ["row", "input_digest", "converged", "solutions", "method", "family"] for o in objs)
    for o in objs:  # every solution is a solution, by an independent FK
        for s in o["solutions"]:
            np.testing.assert_allclose(fk(arm6.dh, np.array(s["q"])), T[o["row"] - 2], atol=1e-8)
    out.write_text("\n".join(lines[:6]) + "\n")
    resumed = run_cli("ik", ARM6, "--targets", targets, "--all", "-o", out, "--resume")
    assert resumed.exit_code in (0, 3)
    assert out.read_text().splitlines() == lines
    out.write_text("\n".join(lines[:6]) + "\n")
    _write_targets(targets, T[::-1])
    refused = run_cli("ik", ARM6, "--targets", targets, "--all", "-o", out, "--resume")
    assert refused.exit_code == 2 and "this row's target differs from the input" in refused.stderr


# --- 9: write errors are one line, exit 2, with the --resume hint for batch runs ------------------------


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full")
def test_output_to_dev_full(tmp_path: Path, arm6) -> None:
    _write_q_csv(tmp_path / "q.csv", arm6, np.zeros((5, 6)), comments=False)
    r = _run("fk", ARM6, "--q-file", tmp_path / "q.csv", "-o", "/dev/full")
    assert r.returncode == 2
    assert _one_line_no_traceback(r.stderr) == (
        "Error: /dev/full: cannot write: No space left on device (0 rows written; run again with --resume to continue)"
    )
    with open("/dev/full", "w") as full:
        for args in (("dh", ARM6, "--json"), ("dh", ARM6), ("fk", ARM6, "--q-file", tmp_path / "q.csv"),
                     ("import-urdf", REPO / "tests" / "data" / "ur5.urdf", "--tip", "tool0")):
            r = _run(*args, stdout=full)
            assert r.returncode == 2, (args, r.stderr)
            line = _one_line_no_traceback(r.stderr)
            assert line.startswith("Error: cannot write to stdout: No space left on device"), (args, line)


@pytest.mark.skipif(sys.platform == "win32", reason="needs RLIMIT_FSIZE")
def test_file_size_limit_then_resume(tmp_path: Path, arm6) -> None:
    import resource

    q = tmp_path / "q.csv"
    _write_q_csv(q, arm6, random_q(arm6, 400, seed=3, inner=0.9), comments=False)
    ref = tmp_path / "ref.jsonl"
    assert run_cli("fk", ARM6, "--q-file", q, "-o", ref).exit_code == 0
    out = tmp_path / "out.jsonl"

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (50_000, 50_000))

    r = subprocess.run(_cli("fk", ARM6, "--q-file", q, "-o", out, "--chunk-size", "7"), env=_env(), stderr=subprocess.PIPE,
                       text=True, preexec_fn=limit, timeout=120)
    assert r.returncode == 2
    line = _one_line_no_traceback(r.stderr)
    assert re.fullmatch(rf"Error: {re.escape(str(out))}: cannot write: File too large \(\d+ rows written; run again with --resume to continue\)", line)
    assert 0 < out.stat().st_size <= 50_000
    resumed = run_cli("fk", ARM6, "--q-file", q, "-o", out, "--resume")
    assert resumed.exit_code == 0, resumed
    assert out.read_text() == ref.read_text()


# --- 16, 17: signals during start-up, during the resume scan, for every command --------------------------


@pytest.fixture(scope="module")
def interpreter_start() -> float:
    """Seconds this machine's Python, started as the tests start rmms, takes to start and import the package (the longest of 5).

    A signal before that (while Python itself starts: site, .pth files, the package's first lines, a few
    milliseconds) comes before any code of rmms can catch it; the console entry point catches it right after.
    """
    times = []
    for _ in range(5):
        t0 = time.monotonic()
        subprocess.run([sys.executable, "-c", "import rmms_cli"], env=_env(), check=True, timeout=60)
        times.append(time.monotonic() - t0)
    return max(times)


@pytest.mark.parametrize("sig, delay", [(signal.SIGINT, 0.05), (signal.SIGTERM, 0.03), (signal.SIGINT, 0.15), (signal.SIGTERM, 0.3)])
def test_a_signal_during_start_up_of_a_batch_run(tmp_path: Path, arm6, sig, delay: float, interpreter_start: float) -> None:
    """The signal comes ``delay`` seconds after rmms's handlers can exist: while numpy, click and the config load, or the run starts."""
    q = tmp_path / "q.csv"
    _write_q_csv(q, arm6, random_q(arm6, 2000, seed=4, inner=0.9), comments=False)
    out = tmp_path / "out.jsonl"
    proc = subprocess.Popen(_cli("fk", ARM6, "--q-file", q, "-o", out), env=_env(), stderr=subprocess.PIPE, text=True)
    time.sleep(interpreter_start + delay)
    proc.send_signal(sig)
    code = proc.wait(timeout=60)
    line = _one_line_no_traceback(proc.stderr.read())
    if line.startswith("Done: 2000 rows"):  # it finished first (a fast machine)
        # the signal came after the run, during the interpreter's exit, where the default action ends it
        assert code in (0, -sig), (code, line)
        assert len(out.read_text().splitlines()) == 2000
        return
    assert code == 130, line
    assert re.fullmatch(rf"Interrupted by {sig.name}: \d+ rows? written to {re.escape(str(out))}; run again with --resume to continue", line), line


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs a FIFO")
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_ctrl_c_of_any_command_is_one_line_and_130(tmp_path: Path, sig) -> None:
    fifo = tmp_path / "q.csv"  # the command waits, reading its streamed input (a config that is a FIFO is refused at once)
    os.mkfifo(fifo)
    proc = subprocess.Popen(_cli("fk", ARM6, "--q-file", fifo), env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(1.0)
    proc.send_signal(sig)
    assert proc.wait(timeout=60) == 130
    assert _one_line_no_traceback(proc.stderr.read()) == f"Interrupted by {sig.name}: 0 rows written"
    assert proc.stdout.read() == ""


def test_sigint_during_the_resume_scan_is_130_and_leaves_the_file(tmp_path: Path, interpreter_start: float) -> None:
    q = tmp_path / "q.csv"
    q.write_text("q1,q2,q3\n0,0,0\n")
    one = run_cli("fk", PLANAR, "--q-file", q)
    assert one.exit_code == 0, one
    template = one.stdout.strip()
    assert template.startswith('{"row": 2, ')
    rest = template[len('{"row": 2'):]
    out = tmp_path / "big.jsonl"
    # A long output of this layout (row numbers the one-row input does not have: refused once the scan is over).
    with open(out, "w") as fh:
        for start in range(2, 600_002, 10_000):
            fh.write("".join(f'{{"row": {k}{rest}\n' for k in range(start, start + 10_000)))
    before = _digest(out)
    proc = subprocess.Popen(_cli("fk", PLANAR, "--q-file", q, "-o", out, "--resume"), env=_env(), stderr=subprocess.PIPE, text=True)
    time.sleep(interpreter_start + 0.4)
    proc.send_signal(signal.SIGINT)
    code = proc.wait(timeout=120)
    err = proc.stderr.read()
    line = _one_line_no_traceback(err)
    assert code in (130, 2), err  # 2: the scan finished first and refused the file (its rows are not of this input)
    if code == 130:
        assert line == f"Interrupted by SIGINT: 0 rows written to {out}; run again with --resume to continue"
    else:
        assert "cannot resume: the output holds row 3, which is not a row of the input" in line, line
    assert _digest(out) == before


# --- 18: closed and odd streams -------------------------------------------------------------------------


def test_a_closed_stdout_is_an_error_for_every_command(tmp_path: Path, arm6) -> None:
    _write_q_csv(tmp_path / "q.csv", arm6, np.zeros((3, 6)), comments=False)
    for args in (("dh", ARM6), ("dh", ARM6, "--json"), ("fk", ARM6, "--q-file", tmp_path / "q.csv"), ("fk", ARM6, "--q", "0 0 0 0 0 0")):
        r = subprocess.run(_cli(*args), env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, timeout=60,
                           pass_fds=(), preexec_fn=lambda: os.close(1))
        assert r.returncode == 2, (args, r.stderr)
        assert _one_line_no_traceback(r.stderr).startswith("Error: cannot write to stdout: stdout is closed"), args


def test_a_broken_pipe_ends_quietly_with_141(tmp_path: Path, arm6) -> None:
    q = tmp_path / "q.csv"
    _write_q_csv(q, arm6, random_q(arm6, 3000, seed=6, inner=0.9), comments=False)
    for args in (("dh", ARM6), ("dh", ARM6, "--json"), ("fk", ARM6, "--q-file", q), ("fk", ARM6, "--q", "0 0 0 0 0 0")):
        proc = subprocess.Popen(_cli(*args), env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        proc.stdout.read(10)
        proc.stdout.close()  # the reader goes away (like `| head -c 10`)
        code = proc.wait(timeout=60)
        err = proc.stderr.read().decode()
        assert "Traceback" not in err and "Error" not in err, (args, err)
        assert code in (141, 0), (args, code)  # 0: everything fit into the pipe before it closed
    proc = subprocess.Popen(_cli("fk", ARM6, "--q-file", q), env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.read(10)
    proc.stdout.close()
    assert proc.wait(timeout=60) == 141  # 3000 rows do not fit into a pipe


@pytest.mark.parametrize("encoding", ["ascii", "latin-1"])
def test_a_non_utf8_output_encoding_gets_ascii_spellings(encoding: str) -> None:
    for args in (("dh", ARM6), ("fk", ARM6, "--q", "0 10 20 30 40 50"), ("ik", ARM6, "--target", "0.3 0.1 0.4 0 90 0", "--method", "sr"),
                 ("ik", "--help")):
        r = subprocess.run(_cli(*args), env=_env(PYTHONIOENCODING=encoding), capture_output=True, timeout=60)
        assert r.returncode in (0, 3), (args, r.stderr)
        assert b"Traceback" not in r.stderr
        text = r.stdout.decode(encoding)  # only characters of the encoding
        assert "\\u" not in text and "\\x" not in text, text
    r = subprocess.run(_cli("dh", ARM6), env=_env(PYTHONIOENCODING="ascii"), stdout=subprocess.PIPE, timeout=60)
    table = r.stdout.decode("ascii").splitlines()
    assert "theta (deg)" in r.stdout.decode("ascii") and "alpha (deg)" in r.stdout.decode("ascii")
    rows = [line for line in table if line.startswith("|")]
    assert len({len(line) for line in rows}) == 1  # the table stays aligned


# --- minor: duplicate JSON Lines keys, invisible characters in a CSV header -----------------------------


def test_a_duplicated_jsonl_key_is_refused(tmp_path: Path) -> None:
    q = tmp_path / "q.jsonl"
    q.write_text('{"q": [0, 0, 0], "q": [1, 1, 1]}\n')
    r = run_cli("fk", PLANAR, "--q-file", q)
    assert r.exit_code == 2
    assert r.stderr.strip() == f"Error: {q}: line 1: duplicate key 'q'"
    q.write_text('{"q": [0, 0, 0], "row": 1, "row": 2}\n')
    r = run_cli("fk", PLANAR, "--q-file", q)
    assert r.exit_code == 2 and "duplicate key 'row'" in r.stderr


@pytest.mark.parametrize("invisible", ["\u200b", "\ufeff", "\u00a0", "\u2060"])
def test_an_invisible_character_in_a_header_name(tmp_path: Path, arm6, invisible: str) -> None:
    """rmms 0.1 said "unknown column 'm00' (did you mean 'm00'?)": the name held a character one cannot see."""
    T = fk(arm6.dh, random_q(arm6, 3, seed=8, inner=0.9))
    _write_targets(tmp_path / "t.csv", T, matrix=True)
    text = (tmp_path / "t.csv").read_text()
    (tmp_path / "t.csv").write_text(text.replace("m00", invisible + "m00" if invisible != "\u00a0" else "m00" + invisible, 1))
    r = run_cli("ik", ARM6, "--targets", tmp_path / "t.csv", "--method", "sr")
    assert r.exit_code == 0, r
    for name, hint in (("m0o", "m00"), ("m3", "m33")):
        (tmp_path / "bad.csv").write_text(text.replace(hint, name, 1))
        r = run_cli("ik", ARM6, "--targets", tmp_path / "bad.csv")
        assert r.exit_code == 2
        m = re.search(r"unknown column '([^']*)' \(did you mean '([^']*)'\?\)", r.stderr)
        assert m and m.group(1) != m.group(2), r.stderr


# --- issue 11, point 5: what rmms writes as CSV, rmms reads back ----------------------------------------


def test_fk_csv_output_is_ik_targets_input(tmp_path: Path, arm6) -> None:
    Q = random_q(arm6, 40, seed=30, inner=0.9)
    _write_q_csv(tmp_path / "q.csv", arm6, Q, comments=False)
    assert run_cli("fk", ARM6, "--q-file", tmp_path / "q.csv", "-o", tmp_path / "fk.csv").exit_code == 0
    header = (tmp_path / "fk.csv").read_text().splitlines()[0].split(",")
    assert {"q1_rad", "x_m", "roll_rad"} <= set(header)
    r = run_cli("ik", ARM6, "--targets", tmp_path / "fk.csv", "-o", tmp_path / "ik.jsonl", "--method", "sr")
    assert r.exit_code in (0, 3), r
    rows = [json.loads(line) for line in (tmp_path / "ik.jsonl").read_text().splitlines()]
    assert len(rows) == 40 and sum(o["converged"] for o in rows) >= 38
    T = fk(arm6.dh, Q)
    for o in rows:
        if o["converged"]:
            np.testing.assert_allclose(fk(arm6.dh, np.array(o["q"])), T[o["row"] - 2], atol=1e-6)


def test_fk_csv_output_read_by_its_pose_columns(tmp_path: Path, arm6) -> None:
    """The fk CSV without its m00..m33 columns: the targets come from x_m..yaw_rad (radians, as the header says)."""
    Q = random_q(arm6, 10, seed=31, inner=0.9)
    _write_q_csv(tmp_path / "q.csv", arm6, Q, comments=False)
    assert run_cli("fk", ARM6, "--q-file", tmp_path / "q.csv", "-o", tmp_path / "fk.csv").exit_code == 0
    lines = [line.split(",") for line in (tmp_path / "fk.csv").read_text().splitlines()]
    keep = [k for k, name in enumerate(lines[0]) if not re.fullmatch(r"m\d\d", name)]
    (tmp_path / "pose.csv").write_text("\n".join(",".join(c[k] for k in keep) for c in lines) + "\n")
    r = run_cli("ik", ARM6, "--targets", tmp_path / "pose.csv", "-o", tmp_path / "ik.jsonl", "--method", "sr")
    assert r.exit_code in (0, 3), r
    T = fk(arm6.dh, Q)
    for o in map(json.loads, (tmp_path / "ik.jsonl").read_text().splitlines()):
        if o["converged"]:
            np.testing.assert_allclose(fk(arm6.dh, np.array(o["q"])), T[o["row"] - 2], atol=1e-6)


@pytest.mark.parametrize("config", [ARM6, CONFIGS / "cylindrical_rppr.yaml"], ids=["rmms_6dof", "cylindrical_rppr"])
def test_ik_csv_output_is_fk_q_file_input(tmp_path: Path, config: Path) -> None:
    arm = load_arm(str(config))
    T = fk(arm.dh, random_q(arm, 30, seed=32, inner=0.9))
    _write_targets(tmp_path / "t.csv", T)
    r = run_cli("ik", config, "--targets", tmp_path / "t.csv", "-o", tmp_path / "sol.csv", "--method", "sr")
    assert r.exit_code in (0, 3), r
    header = (tmp_path / "sol.csv").read_text().splitlines()[0].split(",")
    units = ["m" if p else "rad" for p in arm.chain.prismatic]
    assert header[3 : 3 + arm.n] == [f"q{j + 1}_{u}" for j, u in enumerate(units)]
    r = run_cli("fk", config, "--q-file", tmp_path / "sol.csv", "-o", tmp_path / "back.jsonl")  # no --rad: the header says rad
    assert r.exit_code == 0, r
    sol = [line.split(",") for line in (tmp_path / "sol.csv").read_text().splitlines()[1:]]
    converged = {int(c[0]) for c in sol if c[2] == "true"}
    assert len(converged) >= 27
    for o in map(json.loads, (tmp_path / "back.jsonl").read_text().splitlines()):
        if o["row"] in converged:
            np.testing.assert_allclose(np.array(o["T"]), T[o["row"] - 2], atol=1e-6)


def test_units_in_input_headers(tmp_path: Path, arm6) -> None:
    Q = random_q(arm6, 5, seed=33, inner=0.9)
    deg = ["q1_deg,q2_deg,q3_deg,q4_deg,q5_deg,q6_deg"] + [",".join(repr(float(v)) for v in np.degrees(q)) for q in Q]
    rad = ["q1_rad,q2_rad,q3_rad,q4_rad,q5_rad,q6_rad"] + [",".join(repr(float(v)) for v in q) for q in Q]
    (tmp_path / "deg.csv").write_text("\n".join(deg) + "\n")
    (tmp_path / "rad.csv").write_text("\n".join(rad) + "\n")
    a = run_cli("fk", ARM6, "--q-file", tmp_path / "deg.csv")
    b = run_cli("fk", ARM6, "--q-file", tmp_path / "rad.csv", "--rad")  # --rad changes nothing when the header says it
    c = run_cli("fk", ARM6, "--q-file", tmp_path / "rad.csv")
    for res in (a, b, c):
        assert res.exit_code == 0, res
        np.testing.assert_allclose([json.loads(line)["T"] for line in res.stdout.splitlines()], fk(arm6.dh, Q), atol=1e-12)
    (tmp_path / "bad.csv").write_text("x_m,y_m,z_deg,roll,pitch,yaw\n0,0,0,0,0,0\n")
    r = run_cli("ik", ARM6, "--targets", tmp_path / "bad.csv")
    assert r.exit_code == 2 and "column 'z_deg': z is in m" in r.stderr
