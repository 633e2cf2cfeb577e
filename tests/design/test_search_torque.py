"""A torque-limited search (issue 22, "Torque-limited search"): an arm that reaches every target on paper
but cannot hold the payload there is not ranked above one that can, and the -o file says why.

The space: two actuators (HEBI's X5-1, 2.5 N·m, and X5-9, 13 N·m: mass, CoM and effort from
hebi_description, as in modules_db/hebi.yaml) on an X5 link of 0.3 or 0.5 m, the axes horizontal
(``base: Rot(x, 90)``), a 1 kg payload at the tool 0.2 m past the second actuator. The targets are
planted: FK poses of X5-9, link 0.5, X5-9, each between 0.32 and 0.48 m from the first axis, so the
shorter X5-1, link 0.3, X5-1 reaches every one of them too (its annulus is 0.1 to 0.5 m), and each
at least 0.3 m out horizontally, where the payload alone needs 1 kg · 9.81 m/s² · 0.3 m = 2.9 N·m at
the first joint, over the X5-1's 2.5 N·m.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import yaml

from rmms_cli.design.space import load_search
from rmms_cli.modular.assembly import modular_fk
from tests.conftest import run_cli
from tests.design.tiny import write_targets

X5 = {"kind": "joint", "joint": "revolute", "Jo": "Trans(0, 0, 0.03105)", "Ju": "I", "com": [-0.0142, -0.0031, 0.0165]}
MODULES = {
    "X5-1": {**X5, "mass": 0.315, "effort": 2.5},
    "X5-9": {**X5, "mass": 0.36, "effort": 13},
    "X5_link": {"kind": "link", "params": {"extension": 0.325, "twist": 0},
                "L": "Trans(0, 0, 0.02) Trans({extension}, 0, 0) Rot(x, {twist}) Trans(0, 0, 0.02)",
                "mass": "0.4 * {extension} + 0.199", "com": ["{extension} / 2", 0, 0.02]},
}
PAYLOAD = 1.0
SHORT_X51 = ["X5-1", "X5_link", "X5-1"]
PLANTED = ["X5-9", "X5_link", "X5-9"]


def _search(tmp_path, torque: bool, targets=None):
    doc = {
        "name": "shelf_x5",
        "modules": MODULES,
        "base": "Rot(x, 90)",
        "tool": "Trans(0.2, 0, 0)",
        "task": {"targets": "targets.csv", "task": "xz", "payload": {"mass": PAYLOAD, "com": [0, 0, 0]}, "torque": torque},
        "space": {"joints": [2, 2], "max_modules": 3, "modules": ["X5-1", "X5-9", "X5_link"], "first": ["X5-1", "X5-9"],
                  "last": ["X5-1", "X5-9"], "params": {"X5_link.extension": [0.3, 0.5]}},
        "objective": ["reach", "length", "mass"],
        "ik": {"restarts": 20},
    }
    if targets is None:
        targets = np.eye(4)[None]
    write_targets(tmp_path / "targets.csv", targets)
    path = tmp_path / "search.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
    return path


def _planted_targets(tmp_path) -> np.ndarray:
    problem = load_search(_search(tmp_path, True))
    code = next(c for c in problem.space.enumerate()
                if [problem.space.options[e // problem.space.n_sigmas].name for e in c] == PLANTED
                and dict(problem.space.options[c[1] // problem.space.n_sigmas].params)["extension"] == 0.5)
    chain = problem.space.assembly(code, problem.base, problem.tool).chain()
    axis = chain.joint_frames_home()[0]
    rng = np.random.default_rng(7)
    out = []
    while len(out) < 6:
        T = modular_fk(chain, rng.uniform(-math.pi, math.pi, 2))
        d = T[:3, 3] - axis[:3, 3]
        radius = math.hypot(d[0], d[2])  # the axes are along world y: the arm moves in the xz plane
        if 0.32 <= radius <= 0.48 and abs(d[0]) >= 0.3:
            out.append(T)
    return np.array(out)


def _lines(path):
    return [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines()]


def _modules(record):
    return [s["module"] for s in record["sequence"]], record["sequence"][1].get("params", {}).get("extension")


def test_an_arm_over_its_effort_is_not_ranked_above_the_planted_arm_and_the_output_says_torque(tmp_path):
    targets = _planted_targets(tmp_path)

    # Without the torque check the short X5-1 arm reaches every target (the premise) and ranks first (shortest, lightest).
    geometric = tmp_path / "geometric"
    geometric.mkdir()
    r = run_cli("search", _search(geometric, False, targets), "--json", "--workers", "1")
    assert r.exit_code == 0, r
    ranked = [json.loads(line) for line in r.stdout.splitlines()]
    assert _modules(ranked[0]) == (SHORT_X51, 0.3) and ranked[0]["reach"] == 1.0

    # With it, the X5-1 arm cannot hold the payload at any target: it is not ranked above the planted arm.
    out = tmp_path / "all.jsonl"
    r = run_cli("search", _search(tmp_path, True, targets), "--json", "--workers", "1", "-o", out)
    assert r.exit_code == 0, r
    ranked = [json.loads(line) for line in r.stdout.splitlines()]
    order = [_modules(x) for x in ranked]
    assert (PLANTED, 0.5) in order
    planted = ranked[order.index((PLANTED, 0.5))]
    assert planted["reach"] == 1.0 and 0.0 < planted["torque"] <= 1.0 and planted["why"] is None
    if (SHORT_X51, 0.3) in order:
        assert order.index((SHORT_X51, 0.3)) > order.index((PLANTED, 0.5))
    assert ranked[0]["torque"] <= 1.0 and ranked[0]["reach"] == 1.0
    assert all(x["mass"] is not None and x["torque"] is None or x["torque"] <= 1.0 for x in ranked)

    # The -o file says why: the X5-1 arm lost its targets to the effort limits.
    (short,) = [x for x in _lines(out) if _modules(x) == (SHORT_X51, 0.3)]
    assert short["why"] == "torque" and short["over_effort"] == len(targets)
    assert short["status"] in ("rejected", "scored") and not short["reach"]
    assert "torque (payload 1 kg)" in r.stderr


def test_the_table_shows_torque_and_mass(tmp_path):
    r = run_cli("search", _search(tmp_path, True, _planted_targets(tmp_path)), "--top", "2", "--workers", "1")
    assert r.exit_code == 0, r
    header = next(line for line in r.stdout.splitlines() if "sequence" in line)
    assert [w for w in header.replace("┃", " ").split() if w in ("reach", "length", "mass", "torque")] == ["reach", "length", "mass", "torque"]
    rows = [line for line in r.stdout.splitlines() if line.startswith("│ 1 ")]
    assert rows and " kg " in rows[0] and rows[0].count("%") == 2  # reach and the load ratio, in %


def test_the_torque_bound_rejects_a_slide_that_cannot_lift_the_payload_before_any_ik(tmp_path):
    """A vertical slide_300 (300 N) under 40 kg and a pivot_c (1.1 kg): 41.1 kg x 9.81 m/s² = 403 N at every
    configuration, so the arm is rejected before any IK, and its -o line says torque; under 20 kg (207 N) the bound
    lets it through, it reaches every target, and its load ratio is the slide's, by hand."""
    from rmms_cli.formats.yaml_schema import load_catalog
    from rmms_cli.modular.assembly import Assembly, Stage
    from tests.conftest import CATALOG

    space = {"joints": [2, 2], "max_modules": 2, "modules": ["slide_300", "pivot_c"], "first": ["slide_300"],
             "last": ["pivot_c"]}
    cat = load_catalog(CATALOG)
    chain = Assembly(name="a", stages=(Stage(cat["slide_300"]), Stage(cat["pivot_c"]))).chain()
    rng = np.random.default_rng(2)
    targets = modular_fk(chain, np.column_stack([rng.uniform(0.05, 0.25, 3), rng.uniform(-2.0, 2.0, 3)]))
    for kg, rejected in ((40.0, True), (20.0, False)):
        sub = tmp_path / f"kg{kg:g}"
        sub.mkdir()
        write_targets(sub / "targets.csv", targets)
        doc = {"catalog": str(CATALOG), "task": {"targets": "targets.csv", "task": "position", "payload": {"mass": kg}},
               "space": space, "objective": ["reach", "modules"], "ik": {"restarts": 5}}
        (sub / "search.yaml").write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
        out = sub / "all.jsonl"
        r = run_cli("search", sub / "search.yaml", "--json", "--workers", "1", "-o", out)
        (line,) = _lines(out)
        if rejected:
            assert r.exit_code == 3, r
            assert line["status"] == "rejected" and line["why"] == "torque" and line["over_effort"] == 3
            assert "1 arms rejected before IK (the torque bound" in r.stderr and "IK: 0 of 0 target solves" in r.stderr
        else:
            assert r.exit_code == 0, r
            assert line["status"] == "scored" and line["reach"] == 1.0 and line["why"] is None
            assert line["torque"] == pytest.approx((kg + 1.1) * 9.81 / 300.0, rel=1e-9)  # the slide's load, by hand
