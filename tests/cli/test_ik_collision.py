"""``rmms ik --collision``, ``--obstacles FILE.yaml``, ``--floor Z``, ``--no-floor`` (issue 25): a colliding solution is
not valid; another branch or restart is taken, a target reached only in collision is exit 3 naming the pair,
``--targets`` lines carry ``collision_free`` and the summary counts them; a bad obstacles file is exit 2.

The plants and the oracles (primitives placed by the modular FK, judged by coal or sampling) are those of
:mod:`tests.arm.test_ik_collision`.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from rmms_cli.collision.checks import arm_bodies, arm_collides
from rmms_cli.collision.primitives import Sphere
from rmms_cli.modular.assembly import modular_fk
from tests.arm.test_ik_collision import FREE, ONLY_IN_THE_FLOOR, SIX, THROUGH_THE_FLOOR, oracle_collisions, six, target
from tests.collision.test_arms import oracle_world
from tests.conftest import run_cli


def matrix_text(T: np.ndarray) -> str:
    return " ".join(repr(float(v)) for v in T.ravel())


def ik_json(*args: object) -> tuple[int, dict, str]:
    r = run_cli("ik", SIX, *args, "--json")
    assert r.exit_code in (0, 3), r
    return r.exit_code, json.loads(r.stdout), r.stderr


def at(q_deg) -> tuple[str, str]:
    return "--target-matrix", matrix_text(target(six(), q_deg))


def test_the_closed_form_answer_through_the_floor_is_replaced_by_a_free_one():
    arm = six()
    code, plain, _ = ik_json(*at(THROUGH_THE_FLOOR))
    assert code == 0 and "collision_free" not in plain and oracle_collisions(arm, plain["q"])  # the plant
    code, out, _ = ik_json(*at(THROUGH_THE_FLOOR), "--collision")
    assert code == 0 and out["converged"] and out["collision_free"] is True and out["method"] == "analytic"
    q = np.array(out["q"])
    np.testing.assert_allclose(modular_fk(arm.chain, q), target(arm, THROUGH_THE_FLOOR), atol=1e-9)
    assert not oracle_collisions(arm, q)
    assert not arm_collides(arm_bodies(arm.assembly, arm.dh), q)
    text = run_cli("ik", SIX, *at(THROUGH_THE_FLOOR), "--collision")
    assert text.exit_code == 0 and "collision-free; this one is the closest to home" in text.stdout
    assert "collision:         free; closest:" in text.stdout


def test_the_numeric_solver_tries_its_next_restarts():
    arm = six()
    start = arm.ik_all(target(arm, THROUGH_THE_FLOOR))[0].q
    q0 = " ".join(repr(float(v)) for v in np.degrees(start))
    code, plain, _ = ik_json(*at(THROUGH_THE_FLOOR), "--method", "sr", "--q0", q0)
    assert code == 0 and plain["restarts_used"] == 0 and oracle_collisions(arm, plain["q"])
    code, out, _ = ik_json(*at(THROUGH_THE_FLOOR), "--method", "sr", "--q0", q0, "--collision")
    assert code == 0 and out["collision_free"] is True and out["restarts_used"] > 0
    np.testing.assert_allclose(modular_fk(arm.chain, np.array(out["q"])), target(arm, THROUGH_THE_FLOOR), atol=1e-6)
    assert not oracle_collisions(arm, out["q"])


def _ball_file(tmp_path, center, radius: float, units: str = "m") -> str:
    scale = 1000.0 if units == "mm" else 1.0
    c = ", ".join(repr(float(v) * scale) for v in center)
    path = tmp_path / "obstacles.yaml"
    path.write_text(f"units: {{length: {units}, angle: deg}}\nobstacles:\n  - {{sphere: {{center: [{c}], radius: {radius * scale!r}}}}}\n")
    return str(path)


def test_an_obstacle_file_moves_the_solution(tmp_path):
    arm = six()
    a, b = arm.ik_all(target(arm, FREE))[:2]
    w = oracle_world(arm.assembly, a.q)
    center = (w[5].a + w[5].b) / 2
    path = _ball_file(tmp_path, center, 0.03, "mm")  # in mm: the file's units are honoured
    ball = Sphere(center, 0.03)
    code, out, _ = ik_json(*at(FREE), "--obstacles", path)
    assert code == 0 and out["collision_free"] is True
    np.testing.assert_allclose(out["q"], b.q, atol=1e-9)
    assert not oracle_collisions(arm, out["q"], [ball]) and oracle_collisions(arm, a.q, [ball])


def test_reached_only_in_collision_is_exit_3_naming_the_pair(tmp_path):
    code, out, err = ik_json(*at(ONLY_IN_THE_FLOOR), "--collision")
    assert code == 3 and not out["converged"] and out["collision_free"] is False
    assert out["message"].startswith("the target is reached only in collision (2 solutions inside the joint limits")
    assert "and the floor" in out["message"] and "Not converged: the target is reached only in collision" in err
    arm = six()
    floor_hits = [h for h in oracle_collisions(arm, out["q"]) if h.startswith("floor")]
    prims = arm_bodies(arm.assembly, arm.dh, floor=None).primitives
    named = out["message"].split("the shallowest of them: ")[1].split(" and the floor")[0]
    assert named in {prims[int(h.split()[1])].label() for h in floor_hits}
    text = run_cli("ik", SIX, *at(ONLY_IN_THE_FLOOR), "--collision")
    assert text.exit_code == 3 and "in collision" in text.stdout and "least bad solution (NOT collision-free)" in text.stdout
    # numeric: every restart collides
    code, out, _ = ik_json(*at(ONLY_IN_THE_FLOOR), "--collision", "--method", "sr", "--restarts", "3")
    assert code == 3 and "converged attempt" in out["message"] and "and the floor" in out["message"]
    # the floor lowered, or none: valid
    assert ik_json(*at(ONLY_IN_THE_FLOOR), "--collision", "--no-floor")[0] == 0
    assert ik_json(*at(ONLY_IN_THE_FLOOR), "--collision", "--floor", "-0.5")[0] == 0
    # a ball around the tool of a free target (the last sphere is 0.1 m behind it): every solution hits obstacle 1
    tool = modular_fk(arm.chain, np.radians(FREE))[:3, 3]
    assert all(oracle_collisions(arm, s.q, [Sphere(tool, 0.15)]) for s in arm.ik_all(target(arm, FREE)))
    code, out, _ = ik_json(*at(FREE), "--obstacles", _ball_file(tmp_path, tool, 0.15))
    assert code == 3 and "and obstacle 1" in out["message"]


def test_targets_rows_carry_collision_free_and_the_summary_counts(tmp_path):
    arm = six()
    rows = [THROUGH_THE_FLOOR, ONLY_IN_THE_FLOOR, FREE]
    header = ",".join(f"m{i}{j}" for i in range(4) for j in range(4))
    csv = tmp_path / "targets.csv"
    csv.write_text(header + "\n" + "".join(",".join(repr(float(v)) for v in target(arm, q).ravel()) + "\n" for q in rows))
    out_jsonl = tmp_path / "out.jsonl"
    r = run_cli("ik", SIX, "--targets", csv, "--collision", "-o", out_jsonl)
    assert r.exit_code == 3, r
    assert "2 of 3 converged; 1 in collision at the reported q" in r.stderr
    lines = [json.loads(x) for x in out_jsonl.read_text().splitlines()]
    assert [x["collision_free"] for x in lines] == [True, False, True]
    for x, q in zip(lines, rows):
        one = ik_json(*at(q), "--collision")[1]
        assert x["converged"] == one["converged"] and x["collision_free"] == bool(not oracle_collisions(arm, x["q"]))
        np.testing.assert_allclose(x["q"], one["q"], atol=1e-9)
    out_csv = tmp_path / "out.csv"
    r = run_cli("ik", SIX, "--targets", csv, "--collision", "--method", "sr", "-o", out_csv)
    assert r.exit_code == 3
    head, *body = out_csv.read_text().splitlines()
    k = head.split(",").index("collision_free")
    assert [line.split(",")[k] for line in body] == ["true", "false", "true"]


@pytest.mark.parametrize(("content", "words"), [
    (None, "obstacles.yaml"),
    ("obstacles: [{sphere: {center: [0, 0, 1], radius: -1}}]", "radius"),
    ("obstacles: [{cone: {radius: 1}}]", "cone"),
    ("things: []", "not an obstacles file"),
    ("obstacles: [{sphere: {center: [0, 0], radius: 0.1}}]", "center"),
])
def test_a_bad_obstacles_file_is_exit_2(tmp_path, content, words):
    path = tmp_path / "obstacles.yaml"
    if content is not None:
        path.write_text(content)
    r = run_cli("ik", SIX, *at(FREE), "--obstacles", path)
    assert r.exit_code == 2, r
    assert words in r.stderr and "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize(("extra", "words"), [
    (["--floor", "0.1"], "--floor goes with --collision or --obstacles"),
    (["--no-floor"], "--no-floor goes with --collision or --obstacles"),
    (["--collision", "--floor", "0.1", "--no-floor"], "not both"),
    (["--collision", "--floor", "nan"], "--floor"),
    (["--collision", "--floor", "1e6"], "--floor"),
])
def test_bad_floor_options_are_exit_2(extra, words):
    r = run_cli("ik", SIX, *at(FREE), *extra)
    assert r.exit_code == 2 and words in r.stderr, r


def test_every_solution_of_all_says_whether_it_is_collision_free():
    arm = six()
    code, obj, _ = ik_json(*at(THROUGH_THE_FLOOR), "--collision", "--all")
    assert code == 0 and obj["converged"]
    flags = [s["collision_free"] for s in obj["solutions"]]
    assert flags == [not oracle_collisions(arm, s["q"]) for s in obj["solutions"]]
    assert True in flags and False in flags
    text = run_cli("ik", SIX, *at(THROUGH_THE_FLOOR), "--collision", "--all")
    assert text.exit_code == 0 and "collision-free" in text.stdout
    code, obj, _ = ik_json(*at(ONLY_IN_THE_FLOOR), "--collision", "--all")
    assert code == 3 and not obj["converged"] and not any(s["collision_free"] for s in obj["solutions"] if s["in_limits"])
