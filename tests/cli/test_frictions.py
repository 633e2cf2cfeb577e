"""Issue 21, frictions: ``dh --json`` joints, ``-o -`` is stdout, line numbers from stdin, offsets that print as
zero, install hints, the numpy-backend note. (Narrow terminals: tests/cli/test_narrow.py.)"""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from rmms_cli.arm import load_arm
from rmms_cli.cli import common, main
from tests.conftest import CONFIGS, REPO, assembly_files, run_cli

C6 = CONFIGS / "rmms_6dof.yaml"
ARM_CONFIGS = [*assembly_files(CONFIGS), *sorted((CONFIGS / "hebi").glob("*.hrdf"))]


# ------------------------------------------------------------------------------------------------
# 1. rmms dh --json: every joint's name, type and limits


@pytest.mark.parametrize("config", ARM_CONFIGS, ids=lambda p: p.name)
def test_dh_json_joints_carry_name_type_and_limits(config: Path) -> None:
    arm = load_arm(str(config))
    result = run_cli("dh", config, "--json")
    assert result.exit_code == 0, result
    joints = json.loads(result.stdout)["joints"]
    assert len(joints) == arm.n
    for j, joint in enumerate(joints):
        # the keys of before are still there, with the same values
        assert {"type", "theta", "d", "a", "alpha"} <= set(joint)
        assert joint["theta"] == pytest.approx(float(arm.dh.theta[j]), abs=0.0)
        assert joint["a"] == float(arm.dh.a[j]) + 0.0
        assert joint["name"] == arm.chain.joint_names[j]
        assert joint["type"] == ("prismatic" if arm.chain.prismatic[j] else "revolute")
        lo, hi = (float(v) for v in arm.chain.limits[j])
        if math.isinf(lo) and math.isinf(hi):
            assert joint["limits"] is None
        else:
            assert joint["limits"] == [lo if math.isfinite(lo) else None, hi if math.isfinite(hi) else None]


def test_dh_json_limits_are_null_without_limits_and_si_with_them() -> None:
    """HEBI actuators have no limits (null); the prismatic joint of cylindrical_rppr has metres, revolute radians."""
    hebi = json.loads(run_cli("dh", CONFIGS / "hebi_x5_4dof.yaml", "--json").stdout)["joints"]
    assert hebi and all(j["limits"] is None for j in hebi)
    rppr = json.loads(run_cli("dh", CONFIGS / "cylindrical_rppr.yaml", "--json").stdout)["joints"]
    catalog = yaml.safe_load((REPO / "modules_db" / "rmms.yaml").read_text())["modules"]
    for joint in rppr:
        lo, hi = catalog[joint["name"]]["limits"]  # the catalog says degrees or metres
        expected = [lo, hi] if joint["type"] == "prismatic" else [math.radians(lo), math.radians(hi)]
        assert joint["limits"] == pytest.approx(expected)


def test_dh_json_modified_convention_has_the_same_joints() -> None:
    standard = json.loads(run_cli("dh", C6, "--json").stdout)["joints"]
    modified = json.loads(run_cli("dh", C6, "--json", "--convention", "modified").stdout)["joints"]
    assert [(j["name"], j["type"], j["limits"]) for j in modified] == [(j["name"], j["type"], j["limits"]) for j in standard]


# ------------------------------------------------------------------------------------------------
# 5. An offset that prints as zero is left out: q2, never q2 - 0.0000

TINY_OFFSETS = """\
name: tiny_offsets
units: {length: m, angle: deg}
modules:
  j: {kind: joint, joint: revolute, Jo: "I", Ju: "I", limits: [-90, 90]}
  bar: {kind: link, L: "Trans(0.3, 0, 0)"}
  twist: {kind: link, L: "Rot(z, -5.729577951308232e-08)"}
  s: {kind: joint, joint: prismatic, Jo: "Trans(0, 0, -1e-9)", Ju: "I", limits: [0, 0.2]}
sequence: [j, bar, twist, j, bar, j, bar, s, bar]
"""


def test_an_offset_that_rounds_to_zero_prints_the_bare_joint_variable(tmp_path: Path) -> None:
    path = tmp_path / "tiny.yaml"
    path.write_text(TINY_OFFSETS)
    joints = json.loads(run_cli("dh", path, "--json").stdout)["joints"]
    # the arm has what the test is about: a revolute θ and a prismatic d of about -1e-9, not 0
    assert joints[1]["type"] == "revolute" and -1e-8 < joints[1]["theta"] < 0
    assert joints[3]["type"] == "prismatic" and -1e-8 < joints[3]["d"] < 0
    text = run_cli("dh", path).stdout
    rows = {int(cells[0]): cells for cells in (re.split(r"\s*│\s*", line.strip("│ ")) for line in text.splitlines() if line.startswith("│"))}
    assert rows[2][3] == "q2", rows[2]  # θ column of joint 2
    assert rows[4][4] == "q4", rows[4]  # d column of joint 4
    assert not re.search(r"q\d+ [+-] 0\.0+(?![0-9])", text), text


def test_a_visible_offset_still_prints_with_its_sign() -> None:
    text = run_cli("dh", CONFIGS / "fig3_3dof.yaml").stdout
    assert "q2 - 90.0000" in text


# ------------------------------------------------------------------------------------------------
# 2. -o - is stdout for every command that writes a file


def _invoke(args: list[str], cwd: Path, monkeypatch: pytest.MonkeyPatch, input: str | None = None):
    monkeypatch.chdir(cwd)
    monkeypatch.setenv("RMMS_IK_BACKEND", "numpy")  # no compiling in these tests
    result = CliRunner().invoke(main, [str(a) for a in args], input=input, catch_exceptions=False)
    assert not (cwd / "-").exists(), f"rmms {' '.join(map(str, args))} wrote a file named '-'"
    return result


def _jsonl(text: str) -> list[dict]:
    return [json.loads(line) for line in text.splitlines() if line.strip()]


def test_dash_output_of_the_batch_commands_is_stdout(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    q_file = tmp_path / "q.csv"
    q_file.write_text("q1,q2,q3,q4,q5,q6\n10,20,30,40,50,60\n0,0,0,0,0,0\n")
    fk_rows = _jsonl(_invoke(["fk", C6, "--q-file", q_file, "-o", "-"], tmp_path, monkeypatch).stdout)
    assert [r["row"] for r in fk_rows] == [2, 3] and all(len(r["T"]) == 4 for r in fk_rows)
    targets = tmp_path / "t.csv"
    targets.write_text("x,y,z,roll,pitch,yaw\n" + "\n".join(",".join(map(repr, [*r["position"], *np.degrees(r["rpy"]).tolist()])) for r in fk_rows) + "\n")
    result = _invoke(["ik", C6, "--method", "sr", "--targets", targets, "-o", "-"], tmp_path, monkeypatch)
    assert result.exit_code == 0, result.output
    assert [(r["row"], r["converged"]) for r in _jsonl(result.stdout)] == [(2, True), (3, True)]
    analytic = _invoke(["ik", C6, "--all", "--targets", targets, "-o", "-"], tmp_path, monkeypatch)
    assert [r["row"] for r in _jsonl(analytic.stdout)] == [2, 3] and all(r["solutions"] for r in _jsonl(analytic.stdout))


def test_dash_output_of_track_is_stdout(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    result = _invoke(["track", CONFIGS / "rmms_7dof.yaml", "--line", "0.5 0 0.4 180 0 0", "0.5 0.02 0.4 180 0 0",
                      "--q0", "0 30 0 60 0 45 0", "-o", "-"], tmp_path, monkeypatch)
    rows = _jsonl(result.stdout)
    assert rows and [r["index"] for r in rows] == list(range(len(rows))), result.output
    refused = _invoke(["track", CONFIGS / "rmms_7dof.yaml", "--line", "0.5 0 0.4 180 0 0", "0.5 0.02 0.4 180 0 0",
                       "--plot", "-"], tmp_path, monkeypatch)
    assert refused.exit_code == 2 and "--plot -" in refused.output


def test_dash_output_of_the_format_writers_is_stdout(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from defusedxml import ElementTree

    urdf = _invoke(["urdf", C6, "-o", "-"], tmp_path, monkeypatch).stdout
    assert ElementTree.fromstring(urdf.encode()).tag == "robot"
    hebi = CONFIGS / "hebi_x5_4dof.yaml"
    hrdf = _invoke(["hrdf", hebi, "-o", "-"], tmp_path, monkeypatch).stdout
    assert ElementTree.fromstring(hrdf.encode()).tag == "robot"
    imported = _invoke(["import-urdf", CONFIGS / "ur5.urdf", "--base", "base_link", "--tip", "tool0", "-o", "-"], tmp_path, monkeypatch).stdout
    assert yaml.safe_load(imported)["name"] == "ur5"
    (tmp_path / "kit.hrdf").write_text(hrdf)
    kit = _invoke(["import-hrdf", tmp_path / "kit.hrdf", "-o", "-"], tmp_path, monkeypatch).stdout
    doc = yaml.safe_load(kit)
    assert len(doc["sequence"]) > 0
    # the catalog path of a YAML on stdout is relative to the current folder, and it is found from there
    assert (tmp_path / doc["catalog"]).is_file()


def test_dash_output_of_plot_is_a_png_on_stdout(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("matplotlib")
    result = _invoke(["plot", C6, "-o", "-", "--size", "300x200"], tmp_path, monkeypatch)
    assert result.exit_code == 0, result.output
    png = result.stdout_bytes
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and png[12:16] == b"IHDR"
    assert tuple(int.from_bytes(png[k:k + 4], "big") for k in (16, 20)) == (300, 200)


def test_plot_to_a_terminal_is_refused(tmp_path: Path) -> None:
    """-o - on a terminal would print PNG bytes on the screen: exit 2, and no file."""
    import os
    import pty

    master, slave = pty.openpty()
    proc = subprocess.run([sys.executable, "-m", "rmms_cli", "plot", str(C6), "-o", "-"], stdout=slave,
                          stderr=subprocess.PIPE, cwd=tmp_path, timeout=120, check=False)
    os.close(slave)
    os.close(master)
    assert proc.returncode == 2 and b"stdout is a terminal" in proc.stderr, proc.stderr
    assert not (tmp_path / "-").exists()


def test_dash_output_of_search_streams_the_candidates_and_the_ranking_goes_to_stderr(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    search = CONFIGS / "search_tiny.yaml"
    result = _invoke(["search", search, "--workers", "1", "--top", "2", "-o", "-"], tmp_path, monkeypatch)
    assert result.exit_code in (0, 3), result.output
    lines = _jsonl(result.stdout)  # every stdout line is a candidate: nothing else is there
    assert len(lines) > 2 and all("sequence" in line for line in lines)
    assert "best 2 of" in result.stderr
    for args, word in ((["--json"], "--json"), (["--resume"], "--resume"), (["--write-top", "2", "-"], "--write-top")):
        refused = _invoke(["search", search, "--workers", "1", "-o", "-", *args] if word != "--write-top" else ["search", search, *args],
                          tmp_path, monkeypatch)
        assert refused.exit_code == 2 and word in refused.output, (args, refused.output)


def test_without_dash_the_files_are_written_as_before(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "arm.urdf"
    _invoke(["urdf", C6, "-o", out], tmp_path, monkeypatch)
    assert out.read_text().startswith("<?xml")


# ------------------------------------------------------------------------------------------------
# 3. Rows are numbered by their line in the input, from a file, a pipe or standard input (-)

Q_TEXT = "\ufeff# joints of a test\nq1,q2,q3,q4,q5,q6\n\n10,20,30,40,50,60\n# a comment\n  \n0,0,0,0,0,0\nx,0,0,0,0,0\n5,5,5,5,5,5\n"


def _data_line_numbers(text: str) -> list[int]:
    """1-based line numbers of the rows of a CSV text: not blank, not a comment, after the header."""
    numbered = [(k, line.strip().lstrip("\ufeff")) for k, line in enumerate(text.splitlines(), 1)]
    data = [k for k, line in numbered if line and not line.startswith("#")]
    return data[1:]


def _fk_rows(args: list[str], input: str | None = None) -> tuple[list[int], str]:
    result = run_cli("fk", C6, *args, "--on-error", "skip", input=input)
    assert result.exit_code == 0, result
    return [r["row"] for r in _jsonl(result.stdout)], result.stderr


def test_rows_from_stdin_and_from_a_file_have_the_same_numbers(tmp_path: Path) -> None:
    path = tmp_path / "q.csv"
    path.write_text(Q_TEXT, encoding="utf-8")
    expected = _data_line_numbers(Q_TEXT)
    bad = 8  # the x row
    from_file, file_err = _fk_rows(["--q-file", str(path)])
    from_stdin, stdin_err = _fk_rows(["--q-file", "-"], input=Q_TEXT)
    assert from_file == from_stdin == [k for k in expected if k != bad]
    assert f"{path}: line {bad}, column q1" in file_err and f"-: line {bad}, column q1" in stdin_err


def test_rows_from_a_pipe_have_the_numbers_of_the_file(tmp_path: Path) -> None:
    """A real pipe (/dev/stdin, and -) in a subprocess: not a seekable file."""
    path = tmp_path / "q.csv"
    path.write_text(Q_TEXT, encoding="utf-8")
    from_file, _ = _fk_rows(["--q-file", str(path)])
    for name in ("-", "/dev/stdin"):
        proc = subprocess.run([sys.executable, "-m", "rmms_cli", "fk", str(C6), "--q-file", name, "--on-error", "skip"],
                              input=Q_TEXT.encode(), capture_output=True, cwd=REPO, timeout=120, check=False)
        assert proc.returncode == 0, proc.stderr
        assert [r["row"] for r in _jsonl(proc.stdout.decode())] == from_file, name


def test_ik_targets_from_stdin_are_numbered_like_the_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("RMMS_IK_BACKEND", "numpy")
    text = "# targets\nx,y,z,roll,pitch,yaw\n\n0.5,0.1,0.4,180,0,0\n#\n0.4,0.2,0.3,180,0,0\n"
    path = tmp_path / "t.csv"
    path.write_text(text)
    rows = [[r["row"] for r in _jsonl(run_cli("ik", C6, "--targets", *src, input=inp).stdout)]
            for src, inp in (([str(path)], None), (["-"], text))]
    assert rows[0] == rows[1] == _data_line_numbers(text)


# ------------------------------------------------------------------------------------------------
# 6. Install hints name commands that work: no distribution that is not on the package index

_HINT = re.compile(r"pip install ([^)\"`\n;]+)")


def _hint_texts() -> list[tuple[str, str]]:
    files = [p for p in (REPO / "src" / "rmms_cli").rglob("*.py")] + [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
    found = []
    for path in files:
        for m in _HINT.finditer(path.read_text(encoding="utf-8")):
            found.append((f"{path.relative_to(REPO)}", m.group(1).strip()))
    return found


def test_install_hints_name_installable_things() -> None:
    section = (REPO / "pyproject.toml").read_text().split("[project.optional-dependencies]")[1].split("\n[")[0]
    extras = set(re.findall(r"^(\w+) = \[", section, re.M))
    assert {"plot", "fast"} <= extras
    hints = _hint_texts()
    assert any("src" in where for where, _ in hints)  # the hints are found at all
    for where, command in hints:
        for target in re.findall(r"'([^']+)'|(\S+)", command):
            name = target[0] or target[1]
            assert not re.match(r"rmms[_-]cli\b", name, re.I), f"{where}: pip install {command}"
            m = re.fullmatch(r"\.\[(\w+)\]", name)
            if m:
                assert m.group(1) in extras, f"{where}: pip install {command}: no extra {m.group(1)!r}"


def test_the_plot_and_fast_hints_give_the_index_package_and_the_clone_command() -> None:
    from rmms_cli.plotting.figures import MATPLOTLIB_HINT

    for text, package, extra in ((MATPLOTLIB_HINT, "matplotlib", "plot"), (common.PLOT_INSTALL_HINT, "matplotlib", "plot"),
                                 (common.FAST_INSTALL_HINT, "numba", "fast"), (common.NUMPY_BACKEND_NOTE, "numba", "fast")):
        assert f"pip install {package}" in text and f"'.[{extra}]'" in text, text


# ------------------------------------------------------------------------------------------------
# 7. A batch or a search on the numpy backend because numba is missing says so, once

TARGETS = "x,y,z,roll,pitch,yaw\n0.5,0.1,0.4,180,0,0\n0.4,0.2,0.3,180,0,0\n0.45,0.0,0.35,180,0,0\n"


@pytest.fixture
def numba_missing(monkeypatch: pytest.MonkeyPatch):
    """rmms as installed without numba: the compiled module cannot be imported (rmms_cli.ik's own record of that)."""
    import rmms_cli.ik as ik

    monkeypatch.delenv("RMMS_IK_BACKEND", raising=False)
    monkeypatch.delenv("RMMS_NO_NUMBA", raising=False)
    monkeypatch.setattr(ik, "_COMPILED", False)
    monkeypatch.setattr(common, "_NOTED", set())
    assert ik.backend() == "numpy"


def test_a_batch_without_numba_says_once_how_to_get_the_compiled_backend(numba_missing) -> None:
    result = run_cli("ik", C6, "--method", "sr", "--targets", "-", "--chunk-size", "1", input=TARGETS)
    assert result.exit_code == 0, result
    assert result.stderr.count(common.NUMPY_BACKEND_NOTE) == 1, result.stderr
    assert re.search(r"about \d+-\d+x faster", common.NUMPY_BACKEND_NOTE)
    assert len(_jsonl(result.stdout)) == 3


def test_no_note_when_numpy_is_asked_for_or_the_batch_is_small_or_closed_form(numba_missing, monkeypatch, tmp_path: Path) -> None:
    path = tmp_path / "t.csv"
    path.write_text(TARGETS)
    small = run_cli("ik", C6, "--method", "sr", "--targets", path)  # a small file stays on numpy anyway
    analytic = run_cli("ik", C6, "--targets", "-", input=TARGETS)  # the closed form does not use the IK backend
    monkeypatch.setenv("RMMS_IK_BACKEND", "numpy")
    asked = run_cli("ik", C6, "--method", "sr", "--targets", "-", input=TARGETS)
    fk = run_cli("fk", C6, "--q-file", "-", input="q1,q2,q3,q4,q5,q6\n0,0,0,0,0,0\n")
    for result in (small, analytic, asked, fk):
        assert result.exit_code == 0, result
        assert "numpy backend" not in result.stderr, result.stderr


def test_no_note_when_numba_is_there(monkeypatch: pytest.MonkeyPatch) -> None:
    import rmms_cli.ik as ik

    monkeypatch.delenv("RMMS_IK_BACKEND", raising=False)
    monkeypatch.setattr(ik, "backend", lambda: "numba")
    assert not common.numba_missing()
    monkeypatch.setattr(ik, "backend", lambda: "numpy")
    assert common.numba_missing()
    monkeypatch.setenv("RMMS_IK_BACKEND", "numpy")
    assert not common.numba_missing()


def test_a_search_without_numba_says_it_once(numba_missing) -> None:
    result = run_cli("search", CONFIGS / "search_tiny.yaml", "--workers", "1", "--top", "2")
    assert result.exit_code in (0, 3), result
    assert "(numpy)" in result.stderr  # the summary's own word for the backend
    assert result.stderr.count(common.NUMPY_BACKEND_NOTE) == 1, result.stderr
