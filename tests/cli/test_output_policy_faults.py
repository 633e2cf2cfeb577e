"""The output policy under faults, on the real command line (issue 20, docs/security.md "Outputs").

* A FIFO (and a device, a directory) named as any input read whole is refused at once,
  exit status 2 and one line; every test has a timeout, so a command that waits for a
  writer fails instead of hanging.
* Two ``rmms track -o F`` at once: the second is refused at once, F holds the first run's
  rows intact.
* A file size limit (``ulimit -f``: RLIMIT_FSIZE, SIGXFSZ ignored) makes every writing
  command exit 2 with one line; a whole file (URDF, HRDF, YAML, picture) leaves the earlier
  file as it was and no temporary file; a streamed output (``-o`` of fk, torque, ik, track)
  keeps only whole lines, the first lines of an undisturbed run.
"""

from __future__ import annotations

import hashlib
import json
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.cli.test_output_policy import BY_NAME, COMMANDS, make_inputs
from tests.conftest import REPO

pytestmark = pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs and RLIMIT_FSIZE (POSIX)")

#: Longest a refusal may take, start-up of the interpreter and the package included (seconds).
AT_ONCE = 20.0
Q0_7 = "0 30 0 60 0 45 0"


def _cli(*args: object) -> list[str]:
    return [sys.executable, "-m", "rmms_cli", *map(str, args)]


def _env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    return env


def _run(args: list[object], timeout: float = 120, **kwargs) -> tuple[subprocess.CompletedProcess, float]:
    start = time.monotonic()
    r = subprocess.run(_cli(*args), env=_env(), capture_output=True, text=True, timeout=timeout, **kwargs)
    return r, time.monotonic() - start


def _one_line(r: subprocess.CompletedProcess) -> str:
    assert "Traceback" not in r.stderr, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("Error: "), r.stderr
    return lines[0]


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture
def ws(tmp_path: Path) -> dict[str, Path]:
    files = make_inputs(tmp_path)
    (tmp_path / "out").mkdir()
    files["root"] = tmp_path
    return files


# --- FIFOs, devices and directories as inputs ------------------------------------------------------------


def _fifo(path: Path) -> Path:
    os.mkfifo(path)
    return path


def _with_catalog(ws: dict[str, Path], catalog: Path) -> Path:
    cfg = ws["root"] / "in" / "fifo_cat_arm.yaml"
    cfg.write_text(ws["arm"].read_text().replace("catalog: cat.yaml", f"catalog: {catalog.name}"))
    return cfg


def _with_include(ws: dict[str, Path], part: Path) -> Path:
    kit = ws["root"] / "in" / "fifo_include.hrdf"
    kit.write_text(ws["kit"].read_text().replace('path="part.hrdf"', f'path="{part.name}"'))
    return kit


def _search_file(ws: dict[str, Path], targets: str) -> Path:
    search = ws["root"] / "in" / "search.yaml"
    text = (REPO / "configs" / "search_tiny.yaml").read_text()
    text = text.replace("catalog: ../modules_db/rmms.yaml", "catalog: cat.yaml").replace("targets: search_tiny_targets.csv", f"targets: {targets}")
    search.write_text(text)
    return search


def _search_with_catalog(ws: dict[str, Path], catalog: Path) -> Path:
    targets = ws["root"] / "in" / "search_targets.csv"
    targets.write_bytes((REPO / "configs" / "search_tiny_targets.csv").read_bytes())
    search = _search_file(ws, targets.name)
    search.write_text(search.read_text().replace("catalog: cat.yaml", f"catalog: {catalog.name}"))
    return search


#: Each input kind read whole: (how to make the command line, given the workspace and the special file).
KINDS = {
    "yaml-config": lambda ws, f: ["dh", f],
    "catalog": lambda ws, f: ["dh", _with_catalog(ws, f)],
    "hrdf": lambda ws, f: ["dh", f],
    "hrdf-include": lambda ws, f: ["import-hrdf", _with_include(ws, f)],
    "urdf": lambda ws, f: ["import-urdf", f],
    "urdf-config": lambda ws, f: ["dh", f],
    "track-path": lambda ws, f: ["track", ws["arm7"], "--path", f, "--q0", Q0_7],
    "search-file": lambda ws, f: ["search", f],
    "search-targets": lambda ws, f: ["search", _search_file(ws, f.name)],
    "search-catalog": lambda ws, f: ["search", _search_with_catalog(ws, f)],
}
#: The kinds whose refusal says what the file is (the others, a search's catalog and targets, are refused by the
#: search file's own check of a regular file: "not found").
NAMED_FIFO = {"yaml-config", "hrdf", "hrdf-include", "urdf", "urdf-config", "track-path", "search-file"}
SUFFIX = {"yaml-config": ".yaml", "catalog": ".yaml", "hrdf": ".hrdf", "hrdf-include": ".hrdf", "urdf": ".urdf", "urdf-config": ".urdf",
          "track-path": ".csv", "search-file": ".yaml", "search-targets": ".csv", "search-catalog": ".yaml"}


@pytest.mark.parametrize("kind", list(KINDS))
def test_a_fifo_as_any_input_read_whole_is_refused_at_once(ws, kind: str) -> None:
    fifo = _fifo(ws["root"] / "in" / f"fifo{SUFFIX[kind]}")
    r, elapsed = _run(KINDS[kind](ws, fifo), timeout=60)  # a command that waits for a writer fails here instead of hanging
    assert r.returncode == 2, r.stderr
    line = _one_line(r)
    assert fifo.name in line, line
    if kind in NAMED_FIFO:
        assert "is a FIFO (named pipe)" in line, line
    assert elapsed < AT_ONCE


@pytest.mark.parametrize(("kind", "special", "what"), [("yaml-config", "/dev/zero", "is a character device"),
                                                      ("hrdf-include", "dir", "is a directory")])
def test_a_device_or_directory_as_an_input_is_refused_at_once(ws, kind: str, special: str, what: str) -> None:
    path = Path(special) if special.startswith("/") else ws["root"] / "in" / "a_dir.hrdf"
    if not special.startswith("/"):
        path.mkdir()
    r, elapsed = _run(KINDS[kind](ws, path), timeout=60)  # /dev/zero would be read for ever (up to the size limit)
    assert r.returncode == 2
    assert what in _one_line(r)
    assert elapsed < AT_ONCE


def test_a_fifo_streamed_input_is_read_as_a_pipe(ws) -> None:
    """``--q-file`` (like ``--targets``) is a stream: a FIFO is read as it comes, the documented exception."""
    fifo = _fifo(ws["root"] / "in" / "q_fifo.csv")
    out = ws["root"] / "out" / "poses.jsonl"
    proc = subprocess.Popen(_cli("fk", ws["arm"], "--q-file", fifo, "-o", out), env=_env(), stderr=subprocess.PIPE, text=True)
    try:
        with open(fifo, "w") as feed:
            feed.write(ws["q"].read_text())
        assert proc.wait(timeout=120) == 0, proc.stderr.read() if proc.stderr else ""
    finally:
        if proc.poll() is None:
            proc.kill()
    assert len(out.read_text().splitlines()) == len(ws["q"].read_text().splitlines()) - 1


# --- two track runs on one -o ----------------------------------------------------------------------------


def _long_path(ws: dict[str, Path], laps: int) -> Path:
    """``laps`` times round the square of examples/path.csv (t increasing)."""
    lines = [ln for ln in ws["path"].read_text().splitlines() if ln and not ln.startswith("#")]
    header, rows = lines[0], [ln.split(",") for ln in lines[1:]]
    period = float(rows[-1][-1]) + 1.5
    out = [header]
    for lap in range(laps):
        out += [",".join([*r[:-1], repr(float(r[-1]) + lap * period)]) for r in rows]
    path = ws["root"] / "in" / "long_path.csv"
    path.write_text("\n".join(out) + "\n")
    return path


def _rows_in(path: Path) -> int:
    try:
        return path.read_bytes().count(b"\n")
    except FileNotFoundError:
        return 0


@pytest.mark.parametrize("suffix", [".jsonl", ".csv"])
def test_a_second_track_on_one_output_is_refused_at_once_and_the_first_keeps_its_rows(ws, suffix: str) -> None:
    path = _long_path(ws, 6)
    out = ws["root"] / "out" / f"rows{suffix}"
    args = ["track", ws["arm7"], "--path", path, "--q0", Q0_7, "--loop", "numpy", "-o", out]  # numpy: slow enough to be held
    reference = ws["root"] / "out" / f"reference{suffix}"
    r, _ = _run([*args[:-1], reference])
    assert r.returncode == 0, r.stderr
    first = subprocess.Popen(_cli(*args), env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while _rows_in(out) < 3 and first.poll() is None and time.monotonic() < deadline:
            time.sleep(0.005)
        first.send_signal(signal.SIGSTOP)  # held mid-run (the lock with it) while the second run starts
        assert first.poll() is None and _rows_in(out) < _rows_in(reference), "the first run ended before the second could start"
        held = out.read_bytes()
        second, elapsed = _run(args, timeout=60)
        assert second.returncode == 2
        line = _one_line(second)
        assert "locked" in line and str(out) in line, line
        assert elapsed < AT_ONCE
        assert out.read_bytes() == held  # the second run changed nothing
        first.send_signal(signal.SIGCONT)
        assert first.wait(timeout=120) == 0, first.stderr.read() if first.stderr else ""
    finally:
        if first.poll() is None:
            first.send_signal(signal.SIGCONT)
            first.kill()
    assert out.read_bytes() == reference.read_bytes()  # every row of the first run, whole, nothing of the second


# --- a file size limit (ulimit -f) -----------------------------------------------------------------------


def _limited(nbytes: int):
    def preexec() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (nbytes, nbytes))

    return preexec


#: (command, output role) of every writing command; a streamed output keeps whole lines, a whole file its earlier version.
LIMITED = [(c.name, role) for c in COMMANDS for role in c.outputs]
STREAMED = {("fk", "-o"), ("torque", "-o"), ("ik", "-o"), ("track", "-o"), ("search", "-o")}


def _args_for(ws: dict[str, Path], command: str, role: str, path: Path) -> list[object]:
    cmd = BY_NAME[command]
    outs = {r: ws["root"] / "out" / name for r, (name, _) in cmd.outputs.items()}
    outs[role] = path
    args = cmd.args(ws, outs)
    if command == "track" and role == "--plot":  # the rows to stdout: only the picture is a file
        i = args.index("-o")
        del args[i:i + 2]
    if command in ("fk", "torque", "ik"):
        args += ["--chunk-size", "1"]  # rows written one at a time: the limit falls inside the run
    return args


@pytest.mark.parametrize(("command", "role"), LIMITED, ids=[f"{c}-{r}" for c, r in LIMITED])
def test_a_file_size_limit_is_one_line_and_leaves_no_wiped_file_or_cut_row(ws, command: str, role: str) -> None:
    cmd = BY_NAME[command]
    name = cmd.outputs[role][0]
    full = ws["root"] / "full" / name
    full.parent.mkdir()
    r, _ = _run(_args_for(ws, command, role, full))  # an undisturbed run: how big the output is
    assert r.returncode in cmd.ok, r.stderr
    size = full.stat().st_size
    limit = size // 2
    out = ws["root"] / "out" / name
    earlier = b"an earlier file\n" * 8
    out.write_bytes(earlier)
    before = {key: sha256(ws[key]) for key in cmd.inputs}
    r, _ = _run(_args_for(ws, command, role, out), preexec_fn=_limited(limit))
    assert r.returncode == 2, r.stderr
    line = _one_line(r)
    assert "File too large" in line and str(out) in line, line
    assert {key: sha256(ws[key]) for key in cmd.inputs} == before
    if (command, role) in STREAMED:  # replaced from the start, in whole lines: the first lines of the undisturbed run
        data = out.read_bytes()
        assert data.endswith(b"\n") and len(data) <= limit
        assert full.read_bytes().startswith(data)
        if name.endswith(".jsonl"):
            assert all(isinstance(json.loads(ln), dict) for ln in data.decode().splitlines())
    else:  # the earlier file as it was, no temporary file beside it
        assert out.read_bytes() == earlier
        assert sorted(p.name for p in out.parent.iterdir()) == [name]
