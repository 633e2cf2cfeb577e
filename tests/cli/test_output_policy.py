"""The output policy of every command that writes a file (issue 20, docs/security.md "Outputs").

Every writing command is run with each of its outputs pointed at each of its inputs (by the
same name and through a hard link), at another output of the same run, at a symbolic link to
a file outside the output directory (and a dangling one), and at an existing file. A name that
is an input, another output or a link is refused before any work (exit status 2, one line);
an existing regular file is replaced whole. In every case the inputs keep their bytes
(SHA-256 before and after).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import xml.etree.ElementTree as ET
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import yaml

from rmms_cli.arm import load_arm
from rmms_cli.spatial import se3
from tests.conftest import CONFIGS, REPO, run_cli

PNG = b"\x89PNG\r\n\x1a\n"


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _config(src: Path, dst: Path, catalog: str) -> Path:
    """A copy of a config whose catalog is ``catalog`` (a file beside it)."""
    text = src.read_text()
    lines = [f"catalog: {catalog}" if line.startswith("catalog:") else line for line in text.splitlines()]
    dst.write_text("\n".join(lines) + "\n")
    return dst


def make_inputs(root: Path) -> dict[str, Path]:
    """The input files of every command, in ``root/in``: configs, catalogs, batch rows, a path, a URDF, an HRDF kit with an include."""
    d = root / "in"
    d.mkdir(parents=True)
    files = {
        "cat": d / "cat.yaml",
        "hebicat": d / "hebicat.yaml",
        "path": d / "path.csv",
        "urdf": d / "ur5.urdf",
        "kit": d / "kit.hrdf",
        "part": d / "part.hrdf",
    }
    shutil.copy(REPO / "modules_db" / "rmms.yaml", files["cat"])
    shutil.copy(REPO / "modules_db" / "hebi.yaml", files["hebicat"])
    shutil.copy(REPO / "examples" / "path.csv", files["path"])
    shutil.copy(CONFIGS / "ur5.urdf", files["urdf"])
    files["arm"] = _config(CONFIGS / "rmms_6dof.yaml", d / "arm.yaml", "cat.yaml")
    files["arm7"] = _config(CONFIGS / "rmms_7dof.yaml", d / "arm7.yaml", "cat.yaml")
    files["hebi"] = _config(CONFIGS / "hebi_x5_4dof.yaml", d / "hebi.yaml", "hebicat.yaml")
    files["exp"] = _config(CONFIGS / "experiment_planar_3dof.yaml", d / "exp.yaml", "cat.yaml")
    files["part"].write_text('<?xml version="1.0"?>\n<robot version="1.6.0">\n<bracket type="X5LightRight"/><actuator type="X5-4"/>\n</robot>\n')
    files["kit"].write_text('<?xml version="1.0"?>\n<robot version="1.6.0">\n<actuator type="X8-9"/><link type="X5" extension="0.3" twist="pi"/>'
                            '<actuator type="X5-9"/><include path="part.hrdf"/><end-effector/>\n</robot>\n')
    files["stargets"] = d / "stargets.csv"
    shutil.copy(CONFIGS / "search_tiny_targets.csv", files["stargets"])
    search = (CONFIGS / "search_tiny.yaml").read_text().replace("catalog: ../modules_db/rmms.yaml", "catalog: cat.yaml")
    files["search"] = d / "search.yaml"
    files["search"].write_text(search.replace("targets: search_tiny_targets.csv", "targets: stargets.csv"))
    arm = load_arm(str(files["arm"]))
    rng = np.random.default_rng(20)
    Q = rng.uniform(-1.0, 1.0, (5, arm.n))
    files["q"] = d / "q.csv"
    files["q"].write_text(",".join(f"q{j + 1}" for j in range(arm.n)) + "\n" + "".join(",".join(repr(float(v)) for v in np.degrees(q)) + "\n" for q in Q))
    T = np.stack([arm.fk(q) for q in Q])  # reachable by construction
    rpy = np.degrees(se3.matrix_to_rpy(T[:, :3, :3]))
    files["targets"] = d / "targets.csv"
    files["targets"].write_text("x,y,z,roll,pitch,yaw\n" + "".join(",".join(repr(float(v)) for v in (*t[:3, 3], *r)) + "\n" for t, r in zip(T, rpy)))
    return files


def _jsonl(path: Path) -> None:
    lines = path.read_text().splitlines()
    assert lines and all(isinstance(json.loads(line), dict) for line in lines)


def _xml(path: Path) -> None:
    ET.fromstring(path.read_bytes())


def _yaml(path: Path) -> None:
    assert isinstance(yaml.safe_load(path.read_text()), dict)


def _png(path: Path) -> None:
    assert path.read_bytes()[:8] == PNG


@dataclass(frozen=True)
class Command:
    """A writing command: its arguments (outputs by role), its inputs (keys of make_inputs), each output's default name and check."""

    name: str
    args: Callable[[dict[str, Path], dict[str, Path]], list[object]]
    inputs: tuple[str, ...]
    outputs: dict[str, tuple[str, Callable[[Path], None]]]
    ok: tuple[int, ...] = (0,)


COMMANDS = [
    Command("fk", lambda i, o: ["fk", i["arm"], "--q-file", i["q"], "-o", o["-o"]], ("arm", "cat", "q"), {"-o": ("poses.jsonl", _jsonl)}),
    Command("torque", lambda i, o: ["torque", i["arm"], "--q-file", i["q"], "-o", o["-o"]], ("arm", "cat", "q"), {"-o": ("loads.jsonl", _jsonl)}),
    Command("ik", lambda i, o: ["ik", i["arm"], "--targets", i["targets"], "--seed", "0", "-o", o["-o"]], ("arm", "cat", "targets"),
            {"-o": ("q.jsonl", _jsonl)}, ok=(0, 3)),
    Command("urdf", lambda i, o: ["urdf", i["arm"], "-o", o["-o"]], ("arm", "cat"), {"-o": ("arm.urdf", _xml)}),
    Command("hrdf", lambda i, o: ["hrdf", i["hebi"], "-o", o["-o"]], ("hebi", "hebicat"), {"-o": ("arm.hrdf", _xml)}),
    Command("import-urdf", lambda i, o: ["import-urdf", i["urdf"], "--tip", "tool0", "-o", o["-o"]], ("urdf",), {"-o": ("ur5.yaml", _yaml)}),
    Command("import-hrdf", lambda i, o: ["import-hrdf", i["kit"], "-o", o["-o"]], ("kit", "part"), {"-o": ("kit.yaml", _yaml)}),
    Command("track", lambda i, o: ["track", i["arm7"], "--path", i["path"], "--q0", "0 30 0 60 0 45 0", "-o", o["-o"], "--plot", o["--plot"]],
            ("arm7", "cat", "path"), {"-o": ("rows.jsonl", _jsonl), "--plot": ("track.png", _png)}),
    Command("plot", lambda i, o: ["plot", i["arm"], "-o", o["-o"]], ("arm", "cat"), {"-o": ("arm.png", _png)}),
    Command("experiment", lambda i, o: ["experiment", "singularity", i["exp"], "--plot", o["--plot"]], ("exp", "cat"), {"--plot": ("omega.png", _png)}),
    Command("search", lambda i, o: ["search", i["search"], "--workers", "1", "--top", "2", "-o", o["-o"]], ("search", "cat", "stargets"),
            {"-o": ("ranking.jsonl", _jsonl)}),
]
BY_NAME = {c.name: c for c in COMMANDS}
ROLES = [(c.name, role) for c in COMMANDS for role in c.outputs]
AT_INPUTS = [(c.name, role, key) for c in COMMANDS for role in c.outputs for key in c.inputs]


@pytest.fixture
def ws(tmp_path: Path) -> dict[str, Path]:
    files = make_inputs(tmp_path)
    (tmp_path / "out").mkdir()
    (tmp_path / "outside").mkdir()
    files["root"] = tmp_path
    return files


def _outputs(cmd: Command, ws: dict[str, Path], **given: Path) -> dict[str, Path]:
    return {role: given.get(role, ws["root"] / "out" / name) for role, (name, _) in cmd.outputs.items()}


def _hashes(cmd: Command, ws: dict[str, Path]) -> dict[str, str]:
    return {key: sha256(ws[key]) for key in cmd.inputs}


def _refused(res, *, names: str) -> str:
    assert res.exit_code == 2, res
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("Error: "), res.stderr
    assert names in lines[0], (names, lines[0])
    return lines[0]


def _listing(directory: Path) -> list[str]:
    return sorted(p.name for p in directory.iterdir())


def _suffix(cmd: Command, role: str) -> str:
    return Path(cmd.outputs[role][0]).suffix


@pytest.mark.parametrize("link", [False, True], ids=["same-name", "hard-link"])
@pytest.mark.parametrize(("command", "role", "key"), AT_INPUTS, ids=[f"{c}-{r}-at-{k}" for c, r, k in AT_INPUTS])
def test_an_output_at_an_input_is_refused_before_work(ws, command: str, role: str, key: str, link: bool) -> None:
    cmd = BY_NAME[command]
    before = _hashes(cmd, ws)
    target = ws[key]
    if link:  # another name for the same file (with the role's suffix, so a picture name passes its format check)
        target = ws["root"] / "out" / f"alias{_suffix(cmd, role)}"
        os.link(ws[key], target)
    outs = _outputs(cmd, ws, **{role: target})
    line = _refused(run_cli(*cmd.args(ws, outs)), names=str(target))
    if not target.name.endswith(".yaml") or _suffix(cmd, role) not in (".png", ".svg", ".pdf"):
        assert "input" in line, line  # named as one of the run's inputs (a .yaml picture name fails its format first)
    assert _hashes(cmd, ws) == before
    assert _listing(ws["root"] / "out") == (["alias" + _suffix(cmd, role)] if link else [])  # no other output written


@pytest.mark.parametrize("spelling", ["same-name", "other-spelling"])
def test_two_outputs_of_one_run_on_one_file_are_refused(ws, spelling: str) -> None:
    cmd = BY_NAME["track"]
    before = _hashes(cmd, ws)
    out = ws["root"] / "out"
    (out / "sub").mkdir()
    first = out / "both.png"
    second = first if spelling == "same-name" else out / "sub" / ".." / "both.png"
    _refused(run_cli(*cmd.args(ws, {"-o": first, "--plot": second})), names=str(second))
    assert _hashes(cmd, ws) == before
    assert _listing(out) == ["sub"]


@pytest.mark.parametrize("dangling", [False, True], ids=["to-a-file", "dangling"])
@pytest.mark.parametrize(("command", "role"), ROLES, ids=[f"{c}-{r}" for c, r in ROLES])
def test_an_output_at_a_symlink_is_refused_and_nothing_outside_changes(ws, command: str, role: str, dangling: bool) -> None:
    cmd = BY_NAME[command]
    before = _hashes(cmd, ws)
    victim = ws["root"] / "outside" / "victim.txt"
    if not dangling:
        victim.write_bytes(b"precious\n")
    link = ws["root"] / "out" / f"link{_suffix(cmd, role)}"
    link.symlink_to(victim)
    line = _refused(run_cli(*cmd.args(ws, _outputs(cmd, ws, **{role: link}))), names=str(link))
    assert "symbolic link" in line
    assert _hashes(cmd, ws) == before
    assert link.is_symlink() and os.readlink(link) == str(victim)
    assert _listing(ws["root"] / "outside") == ([] if dangling else ["victim.txt"])
    if not dangling:
        assert victim.read_bytes() == b"precious\n"
    assert _listing(ws["root"] / "out") == [link.name]


@pytest.mark.parametrize("command", [c.name for c in COMMANDS])
def test_an_existing_output_file_is_replaced_whole(ws, command: str) -> None:
    cmd = BY_NAME[command]
    before = _hashes(cmd, ws)
    outs = _outputs(cmd, ws)
    for path in outs.values():
        path.write_bytes(b"an earlier file\n" * 4096)
        path.chmod(0o640)
    res = run_cli(*cmd.args(ws, outs))
    assert res.exit_code in cmd.ok, res
    for role, path in outs.items():
        assert b"an earlier file" not in path.read_bytes()
        cmd.outputs[role][1](path)  # what the command writes, whole
        assert path.stat().st_mode & 0o777 == 0o640  # the file keeps its permissions
    assert _listing(ws["root"] / "out") == sorted(p.name for p in outs.values())  # no temporary file left
    assert _hashes(cmd, ws) == before


PICTURES = [(c.name, role) for c in COMMANDS for role, (name, _) in c.outputs.items() if name.endswith(".png")]


@pytest.mark.parametrize("bad", ["no-suffix", "jpeg", "missing-directory"])
@pytest.mark.parametrize(("command", "role"), PICTURES, ids=[f"{c}-{r}" for c, r in PICTURES])
def test_a_bad_picture_name_is_refused_before_any_work(ws, command: str, role: str, bad: str) -> None:
    """A picture's name is checked before the run (a missing suffix would have made matplotlib write NAME.png)."""
    cmd = BY_NAME[command]
    out = ws["root"] / "out"
    name = {"no-suffix": out / "picture", "jpeg": out / "picture.jpeg", "missing-directory": out / "nowhere" / "picture.png"}[bad]
    line = _refused(run_cli(*cmd.args(ws, _outputs(cmd, ws, **{role: name}))), names=str(name))
    assert ("unknown picture format" in line) == (bad != "missing-directory"), line
    assert _listing(out) == []  # no picture, and no other output of the run (track's rows) written first


@pytest.mark.parametrize("case", ["is-the-search-file", "is-a-symlink", "is-o"])
def test_a_write_top_file_that_is_an_input_a_link_or_the_other_output_is_refused_before_work(ws, case: str) -> None:
    """``--write-top N DIR`` writes DIR/<name>_<rank>.yaml: each of those names is checked like ``-o``, before the search."""
    d = ws["root"] / "in"
    search = d / "tiny_1.yaml"  # the name rank 1 of the search 'tiny' gets
    search.write_text(ws["search"].read_text())
    before = {p.name: sha256(p) for p in d.iterdir() if p.is_file()}
    top = d if case == "is-the-search-file" else ws["root"] / "out"
    out = ws["root"] / "out" / "ranking.jsonl"
    if case == "is-a-symlink":
        (top / "tiny_1.yaml").symlink_to(ws["root"] / "outside" / "victim.yaml")
    if case == "is-o":
        out = top / "tiny_1.yaml"
    res = run_cli("search", search, "--workers", "1", "--top", "2", "-o", out, "--write-top", "1", top)
    _refused(res, names=str(top / "tiny_1.yaml"))
    assert {p.name: sha256(p) for p in d.iterdir() if p.is_file()} == before
    assert not out.exists() or out.is_symlink() or case == "is-the-search-file"
    assert _listing(ws["root"] / "outside") == []
