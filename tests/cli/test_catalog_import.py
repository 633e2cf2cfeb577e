"""``rmms catalog import FILE.json`` (issue 25): a CoBRA module file as a YAML catalog, and the JSON named
directly as the ``catalog:`` of an assembly or a search. FK oracle: poses captured from timor-python 1.1.1
(tests/data/cobra/timor_fk.json, made by tests/data/cobra/capture_timor_fk.py)."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from rmms_cli.batch.jobs import MATRIX_COLUMNS
from rmms_cli.design.space import load_search
from rmms_cli.formats.load import load_assembly
from rmms_cli.formats.yaml_schema import read_catalog
from rmms_cli.modular.assembly import modular_fk
from tests.conftest import run_cli

DATA = Path(__file__).resolve().parents[1] / "data" / "cobra"
IMPROV = DATA / "improv_modules.json"
CAPTURED = json.loads((DATA / "timor_fk.json").read_text())


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_import_writes_a_catalog_whose_assemblies_have_timors_fk(tmp_path: Path) -> None:
    out = tmp_path / "improv.yaml"
    r = run_cli("catalog", "import", IMPROV, "-o", out)
    assert r.exit_code == 0, r
    assert f"wrote {out}: 16 modules (8 joints), 4 connector types in mates, 6 meshes as bounding primitives" in r.stderr
    assert "module '7'" in r.stderr
    catalog = read_catalog(out)
    assert set(catalog.modules) == {m["header"]["ID"] for m in json.loads(IMPROV.read_text())["modules"]}
    for case in (c for c in CAPTURED["assemblies"] if c["file"] == IMPROV.name):
        arm = tmp_path / "arm.yaml"
        arm.write_text(yaml.safe_dump({"catalog": "improv.yaml", "sequence": case["modules"]}))
        chain = load_assembly(arm).chain()
        for q, T in zip(case["q"], case["tcp"]):
            assert np.abs(modular_fk(chain, q) - np.array(T)).max() < 1e-12


def test_import_to_stdout_is_the_same_text(tmp_path: Path) -> None:
    out = tmp_path / "a.yaml"
    assert run_cli("catalog", "import", IMPROV, "-o", out).exit_code == 0
    r = run_cli("catalog", "import", IMPROV)
    assert r.exit_code == 0 and r.stdout == out.read_text()
    assert run_cli("catalog", "import", IMPROV, "-o", "-").stdout == r.stdout


def test_the_output_never_replaces_the_input(tmp_path: Path) -> None:
    copy = tmp_path / "modules.json"
    copy.write_bytes(IMPROV.read_bytes())
    link = tmp_path / "hard.json"
    link.hardlink_to(copy)
    before = _digest(copy)
    for target in (copy, link):
        r = run_cli("catalog", "import", copy, "-o", target)
        assert r.exit_code == 2 and "of this run (a CoBRA module file (JSON))" in r.stderr and len(r.stderr.strip().splitlines()) == 1, r
    assert _digest(copy) == before
    mesh = DATA / "STLfiles" / "convexDecompose" / "L1.stl.wrl"
    r = run_cli("catalog", "import", IMPROV, "-o", mesh)  # a mesh it reads is an input too
    assert r.exit_code == 2 and "of this run (a mesh file)" in r.stderr, r


@pytest.mark.parametrize("edit,where", [
    (lambda db: db["modules"][7]["joints"][0].update(type="ball"), "modules[7].joints[0].type (module '21')"),
    (lambda db: db["modules"][0]["bodies"][0].update(mass="heavy"), "modules[0].bodies[0].mass (module '1')"),
])
def test_a_bad_file_is_exit_2_and_one_line_naming_the_key_path(tmp_path: Path, edit, where: str) -> None:
    db = json.loads(IMPROV.read_text())
    edit(db)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(db))
    out = tmp_path / "out.yaml"
    r = run_cli("catalog", "import", bad, "-o", out)
    assert r.exit_code == 2 and where in r.stderr and len(r.stderr.strip().splitlines()) == 1, r
    assert not out.exists()


def test_text_of_the_json_is_escaped_in_the_yaml(tmp_path: Path) -> None:
    db = json.loads(IMPROV.read_text())
    db["modules"][1]["header"]["name"] = "L11\x1b[31m\nnext: line"
    db["modules"][1]["bodies"][0]["collision"][0]["parameters"]["file"] = "mesh\x1b]0;x\x07.stl"
    src = tmp_path / "odd.json"
    src.write_text(json.dumps(db))
    out = tmp_path / "odd.yaml"
    r = run_cli("catalog", "import", src, "-o", out)
    assert r.exit_code == 0, r
    text = out.read_text()
    assert "\x1b" not in text and "\x07" not in text and "\x1b" not in r.stderr
    assert read_catalog(out).modules["101"] is not None  # the name is a quoted description, not a key


def test_rmms_dh_on_an_assembly_naming_the_json(tmp_path: Path) -> None:
    arm = tmp_path / "arm.yaml"
    arm.write_text(f"catalog: {IMPROV}\nsequence: ['1', PB21, L1, PB22, L2, PB23, L3]\n")
    r = run_cli("dh", arm)
    assert r.exit_code == 0, r


def test_a_search_names_the_json_as_its_catalog(tmp_path: Path) -> None:
    """The search reads the JSON's modules (by ID, or by unique name) and its mates; a PowerBall stays one module of two joints."""
    case = CAPTURED["assemblies"][3]  # ['1', '23', '16']: PB23 and the end link L10
    lines = [",".join(MATRIX_COLUMNS)] + [",".join(repr(float(v)) for v in np.array(T).ravel()) for T in case["tcp"][1:3]]
    (tmp_path / "targets.csv").write_text("\n".join(lines) + "\n")
    doc = {"catalog": str(IMPROV), "task": {"targets": "targets.csv", "task": "position"},
           "space": {"joints": [2, 2], "max_modules": 3, "modules": ["base", "21", "PB23", "16", "L3"], "first": ["1"]},
           "objective": ["reach", "modules"], "ik": {"restarts": 5}}
    search = tmp_path / "search.yaml"
    search.write_text(yaml.safe_dump(doc))
    problem = load_search(search)
    assert problem.raw["catalog"] == str(IMPROV) and problem.catalog_bytes
    r = run_cli("search", search, "--top", "10", "--json", "--workers", "1")
    assert r.exit_code in (0, 3), r
    ranked = [json.loads(line) for line in r.stdout.splitlines()]
    sequences = {tuple(s["module"] for s in x["sequence"]) for x in ranked}
    # every mating sequence of the space: the base, one PowerBall (two joints), then nothing or an end link
    assert sequences == {("1", pb, *end) for pb in ("21", "23") for end in ((), ("16",), ("12",))}
    assert all(x["joints"] == 2 for x in ranked)


@pytest.mark.parametrize("kind", ["symlink", "dangling symlink", "directory", "missing directory"])
def test_an_output_the_policy_refuses_is_one_line_before_work(tmp_path: Path, kind: str) -> None:
    """As every writer (docs/security.md, Output files): a symlink, a directory, a missing directory; nothing changes."""
    outside = tmp_path / "outside.yaml"
    outside.write_text("keep\n")
    target = tmp_path / "out.yaml"
    if kind == "symlink":
        target.symlink_to(outside)
    elif kind == "dangling symlink":
        target.symlink_to(tmp_path / "nowhere.yaml")
    elif kind == "directory":
        target.mkdir()
    else:
        target = tmp_path / "no" / "out.yaml"
    r = run_cli("catalog", "import", IMPROV, "-o", target)
    lines = r.stderr.strip().splitlines()
    assert r.exit_code == 2 and lines[-1].startswith("Error: ") and str(target) in lines[-1], r
    assert len(lines) == 1 or kind == "directory"  # a directory: click's usage error, as for every -o FILE
    assert outside.read_text() == "keep\n" and not (tmp_path / "nowhere.yaml").exists()
