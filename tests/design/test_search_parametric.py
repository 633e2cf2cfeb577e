"""The design search on the HEBI catalog (issue 12: "the design search when it exists"): ``space.params``.

The expected results come from the geometry of the issue's table, not from rmms: an X5 actuator is
``Tz(0.03105) Rz(q)``, an X5 link ``Tz(0.02) Tx(extension) Rx(twist) Tz(0.02)``. Two actuators on one
link, with a tool 0.2 m along x, form a planar 2R arm of link lengths (extension, 0.2) about parallel
vertical axes: its tool point reaches the annulus |extension - 0.2| <= r <= extension + 0.2 in the
xy plane, at the height 2 * 0.03105 + 2 * 0.02.
"""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest
import yaml

from rmms_cli.design.space import MAX_PARAM_VALUES, load_search
from rmms_cli.formats.load import load_assembly
from rmms_cli.modular.assembly import modular_fk
from tests.conftest import REPO, run_cli

HEBI = REPO / "modules_db" / "hebi.yaml"
HEIGHT = 2 * 0.03105 + 2 * 0.02
TARGETS = [(0.75, 0.0), (0.0, 0.7), (-0.5, 0.5)]  # radii 0.75, 0.7, 0.707


def _rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def _rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def _t(x, y, z):
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def _x5_arm(q, extension, twist=0.0):
    """Tool pose of X5-9, X5_link(extension, twist), X5-9, tool Tx(0.2): from the issue's table."""
    return (_t(0, 0, 0.03105) @ _rz(q[0]) @ _t(0, 0, 0.02) @ _t(extension, 0, 0) @ _rx(twist) @ _t(0, 0, 0.02)
            @ _t(0, 0, 0.03105) @ _rz(q[1]) @ _t(0.2, 0, 0))


def _search_file(tmp_path, params="X5_link.extension: [0.1, 0.3, 0.6]", units="", extra_modules="", targets=TARGETS, scale=1.0):
    rows = "\n".join(f"{x * scale},{y * scale},{HEIGHT * scale},0,0,0" for x, y in targets)
    (tmp_path / "targets.csv").write_text(f"x,y,z,roll,pitch,yaw\n{rows}\n")
    path = tmp_path / "search.yaml"
    path.write_text(f"""\
catalog: {HEBI}
{units}
tool: "Trans({0.2 * scale}, 0, 0)"
task: {{targets: targets.csv, task: xy}}
space:
  joints: [2, 2]
  max_modules: 3
  modules: [X5-9, X5_link{extra_modules}]
  first: [X5-9]
  last: [X5-9]
  params:
    {params}
objective: [reach]
""")
    return path


def _reach_by_geometry(extension):
    """Share of TARGETS in the annulus of the planar 2R arm (extension, 0.2); None: no link (radius 0.2 only)."""
    lo, hi = (0.2, 0.2) if extension is None else (abs(extension - 0.2), extension + 0.2)
    return sum(lo - 1e-9 <= math.hypot(x, y) <= hi + 1e-9 for x, y in TARGETS) / len(TARGETS)


def test_each_parameter_value_is_an_option_with_the_issue_geometry(tmp_path):
    problem = load_search(_search_file(tmp_path, params="X5_link.extension: [0.1, 0.3, 0.6]\n    X5_link.twist: [0, 180]"))
    links = [o for o in problem.space.options if o.name == "X5_link"]
    assert [dict(o.file_params) for o in links] == [{"extension": e, "twist": t} for e in (0.1, 0.3, 0.6) for t in (0, 180)]
    assert [dict(o.params) for o in links] == [{"extension": e, "twist": t} for e in (0.1, 0.3, 0.6) for t in (0, math.pi)]  # SI
    for o in links:
        p = dict(o.file_params)
        L = _t(0, 0, 0.02) @ _t(p["extension"], 0, 0) @ _rx(math.radians(p["twist"])) @ _t(0, 0, 0.02)
        assert np.abs(o.module.L - L).max() < 1e-15
        assert o.mass == pytest.approx(0.4 * p["extension"] + 0.199)  # the catalog's mass formula (HEBI's library)
    assert [o.name for o in problem.space.options].count("X5-9") == 1
    assert problem.space.first == problem.space.last == frozenset({0})  # X5-9 only; every X5_link option is neither


def test_values_are_in_the_search_files_units(tmp_path):
    problem = load_search(_search_file(tmp_path, params="X5_link.extension: [60]\n    X5_link.twist: [3.14159265358979]",
                                       units="units: {length: cm, angle: rad}", scale=100.0))
    (link,) = [o for o in problem.space.options if o.name == "X5_link"]
    assert dict(link.file_params) == {"extension": 60.0, "twist": 3.14159265358979}
    assert dict(link.params) == pytest.approx({"extension": 0.6, "twist": 3.14159265358979}, abs=1e-15)
    assert np.abs(link.module.L - _t(0, 0, 0.02) @ _t(0.6, 0, 0) @ _rx(3.14159265358979) @ _t(0, 0, 0.02)).max() < 1e-14


def test_search_ranks_the_link_length_that_reaches_the_targets(tmp_path):
    search = _search_file(tmp_path)
    r = run_cli("search", search, "--workers", "1", "--json", "--top", "4", "--write-top", "1", tmp_path / "top")
    assert r.exit_code == 0, r
    ranking = [json.loads(line) for line in r.stdout.splitlines()]
    # X5-9 X5_link(e) X5-9 for the three e; X5-9 X5-9 (an actuator on an actuator) does not mate: never proposed
    assert len(ranking) == 3
    assert all([s["module"] for s in rec["sequence"]] == ["X5-9", "X5_link", "X5-9"] for rec in ranking)
    for rec in ranking:
        link = [s for s in rec["sequence"] if s["module"] == "X5_link"]
        ext = link[0]["params"]["extension"] if link else None
        assert rec["reach"] == pytest.approx(_reach_by_geometry(ext)), rec
    assert ranking[0]["sequence"][1] == {"module": "X5_link", "sigma": 0.0, "params": {"extension": 0.6}}
    assert ranking[0]["mass"] == pytest.approx(0.36 + (0.4 * 0.6 + 0.199) + 0.36)  # catalog masses of the three modules
    # the written assembly reads back with its params, and its FK is the hand-built one
    (written,) = sorted((tmp_path / "top").glob("*.yaml"))
    doc = yaml.safe_load(written.read_text())
    assert doc["sequence"][1] == {"module": "X5_link", "params": {"extension": 0.6}}
    chain = load_assembly(written).chain()
    for q in np.random.default_rng(4).uniform(-math.pi, math.pi, (10, 2)):
        assert np.abs(modular_fk(chain, q) - _x5_arm(q, 0.6)).max() < 1e-12


def test_json_params_are_si_and_written_files_use_the_search_files_units(tmp_path):
    search = _search_file(tmp_path, params="X5_link.extension: [60]\n    X5_link.twist: [90]",
                          units="units: {length: cm, angle: deg}", scale=100.0)
    r = run_cli("search", search, "--workers", "1", "--json", "--top", "2", "--write-top", "2", tmp_path / "top")
    assert r.exit_code in (0, 3), r
    records = [json.loads(line) for line in r.stdout.splitlines()]
    links = [s for rec in records for s in rec["sequence"] if s["module"] == "X5_link"]
    assert links and links[0]["params"] == pytest.approx({"extension": 0.6, "twist": math.pi / 2}, abs=1e-15)
    checked = 0
    for written in sorted((tmp_path / "top").glob("*.yaml")):
        doc = yaml.safe_load(written.read_text())
        assert doc["units"] == {"length": "cm", "angle": "deg"}
        for item in doc["sequence"]:
            if item["module"] == "X5_link":
                assert item["params"] == {"extension": 60, "twist": 90}
                chain = load_assembly(written).chain()
                q = np.array([0.4, -0.9])
                assert np.abs(modular_fk(chain, q) - _x5_arm(q, 0.6, math.pi / 2)).max() < 1e-12
                checked += 1
    assert checked == 1


def test_resume_reads_parametric_records_back(tmp_path):
    search = _search_file(tmp_path, params="X5_link.extension: [0.1, 0.3, 0.6]\n    X5_link.twist: [0, 45]")
    out = tmp_path / "all.jsonl"
    first = run_cli("search", search, "--workers", "1", "--json", "-o", out)
    assert first.exit_code == 0, first
    again = run_cli("search", search, "--workers", "1", "--json", "-o", out, "--resume")
    assert again.exit_code == 0, again
    assert again.stdout == first.stdout
    # every parametric record matched: X5-9 X5_link(e, t) X5-9, 3 x 2 of them (X5-9 X5-9 does not mate)
    assert "6 of them read back from the output file" in again.stderr, again.stderr


ERRORS = {
    "unknown_parameter": ("X5_link.extnsion: [0.1]", "space.params.X5_link.extnsion: module 'X5_link' has no parameter 'extnsion' (did you mean 'extension'?)"),
    "not_parametric": ("X5-9.extension: [0.1]", "space.params.X5-9.extension: module 'X5-9' has no parameter 'extension' (it is not a parametric module)"),
    "unknown_module": ("X5_lnk.extension: [0.1]", "space.params.X5_lnk.extension: unknown module 'X5_lnk' (did you mean 'X5_link'?)"),
    "not_in_space": ("R8_link.extension: [0.1]", "space.params.R8_link.extension: module 'R8_link' is not in space.modules"),
    "no_dot": ("X5_link: [0.1]", "space.params.X5_link: expected a key MODULE.PARAMETER"),
    "not_a_list": ("X5_link.extension: 0.1", "space.params.X5_link.extension: expected a non-empty list of values, got float 0.1"),
    "empty_list": ("X5_link.extension: []", "space.params.X5_link.extension: expected a non-empty list of values"),
    "not_a_number": ("X5_link.extension: [0.1, long]", "space.params.X5_link.extension[1]: expected a number, got str 'long'"),
    "huge": ("X5_link.extension: [1.0e12]", "space.params.X5_link.extension[0]: expected a finite number of magnitude at most 1e+09"),
    "twice": ("X5_link.extension: [0.1, 0.1]", "space.params.X5_link.extension[1]: the value 0.1 is listed twice"),
    "too_many": (f"X5_link.extension: {list(range(MAX_PARAM_VALUES + 1))}", f"{MAX_PARAM_VALUES + 1} values is more than the limit of {MAX_PARAM_VALUES}"),
    "too_many_combinations": (f"X5_link.extension: {list(range(20))}\n    X5_link.twist: {list(range(20))}",
                              "module 'X5_link' has 400 combinations of parameter values, more than the limit of 256"),
}


@pytest.mark.parametrize("case", sorted(ERRORS))
def test_space_params_errors_exit_2_with_the_key_path(tmp_path, case):
    params, message = ERRORS[case]
    search = _search_file(tmp_path, params=params)
    r = run_cli("search", search, "--workers", "1")
    assert r.exit_code == 2, r
    assert r.stderr.count("\n") == 1 and str(search) in r.stderr
    assert message in re.sub(r" \((?:module \d+, )?line \d+\)", "", r.stderr), r.stderr
    assert "(line " in r.stderr  # the search file's line, as for an assembly
