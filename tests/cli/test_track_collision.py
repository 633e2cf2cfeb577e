"""`rmms track --collision` / `--obstacles FILE` / `--floor Z` (issue 25), checked on the output rows alone.

Every row written is collision-free by the oracle of tests/ik/test_track_collision.py (the modular FK's placement,
closed-form floor and sphere distances, sampled surfaces, coal where installed), the run without the option is the
same rows and goes on, and its next row collides by the oracle; a free path's output is the same text with the
option or without; a bad obstacles file or option is exit 2 with one line.
"""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from rmms_cli.arm import load_arm
from rmms_cli.collision.primitives import Sphere
from rmms_cli.kinematics.fk import fk
from rmms_cli.spatial import se3
from tests.conftest import CONFIGS, run_cli
from tests.ik.test_track_collision import oracle_collides

SEVEN = CONFIGS / "rmms_7dof.yaml"
Q0_DEG = "30 50 -120 70 40 60 20"
Q0 = np.radians([30, 50, -120, 70, 40, 60, 20])
MATRIX = ",".join(f"m{i}{j}" for i in range(4) for j in range(4))


@pytest.fixture(scope="module")
def arm():
    return load_arm(str(SEVEN))


def _pose_line(T) -> str:
    return ",".join(repr(float(v)) for v in T.reshape(-1))


def _path(tmp_path, arm, *offsets) -> str:
    T0 = fk(arm.dh, Q0)
    lines = [MATRIX] + [_pose_line(se3.trans(*o) @ T0) for o in ([0, 0, 0], *offsets)]
    (tmp_path / "path.csv").write_text("\n".join(lines) + "\n")
    return str(tmp_path / "path.csv")


def _rows(path) -> np.ndarray:
    with open(path) as fh:
        return np.array([[float(r[k]) for k in r if k.startswith("q")] for r in csv.DictReader(fh)])


def _cut(tmp_path, arm, path, extra, obstacles, expected, words):
    """With the option: exit 3, the reason; the rows are the free run's first rows; its next row collides."""
    res = run_cli("track", SEVEN, "--path", path, "--q0", Q0_DEG, "-o", tmp_path / "with.csv", *extra)
    assert res.exit_code == 3, res
    assert "Stopped: collision at sub-step" in res.stderr and words in res.stderr, res.stderr
    free = run_cli("track", SEVEN, "--path", path, "--q0", Q0_DEG, "-o", tmp_path / "free.csv")
    assert free.exit_code == 0, free.output
    Q, F = _rows(tmp_path / "with.csv"), _rows(tmp_path / "free.csv")
    assert 1 < len(Q) < len(F)
    assert np.array_equal(Q, F[: len(Q)])
    assert oracle_collides(arm, F[len(Q)], obstacles) == expected
    for q in Q:  # every written row
        assert oracle_collides(arm, q, obstacles) == ""


def test_collision_stops_a_path_into_the_floor_before_its_first_row_through_it(tmp_path, arm):
    _cut(tmp_path, arm, _path(tmp_path, arm, [0, 0, -0.65]), ["--collision"], [], "floor", "and the floor overlap")


def test_floor_moves_the_floor(tmp_path, arm):
    """--floor 0.03 (above the ground): the same path stops earlier, every row above that floor by the oracle."""
    path = _path(tmp_path, arm, [0, 0, -0.65])
    res = run_cli("track", SEVEN, "--path", path, "--q0", Q0_DEG, "-o", tmp_path / "high.csv", "--collision", "--floor", "0.03")
    assert res.exit_code == 3 and "and the floor" in res.stderr
    low = run_cli("track", SEVEN, "--path", path, "--q0", Q0_DEG, "-o", tmp_path / "low.csv", "--collision")
    high, ground = _rows(tmp_path / "high.csv"), _rows(tmp_path / "low.csv")
    assert 0 < len(high) < len(ground) and low.exit_code == 3
    assert oracle_collides(arm, high[-1], [], floor=0.03) == "" and oracle_collides(arm, ground[len(high)], [], floor=0.03) == "floor"


def test_no_floor_lets_the_path_through_the_floor(tmp_path, arm):
    """--no-floor: the path into the floor is followed further than with the floor (self-collision still checked)."""
    path = _path(tmp_path, arm, [0, 0, -0.65])
    run_cli("track", SEVEN, "--path", path, "--q0", Q0_DEG, "-o", tmp_path / "floor.csv", "--collision")
    res = run_cli("track", SEVEN, "--path", path, "--q0", Q0_DEG, "-o", tmp_path / "none.csv", "--collision", "--no-floor")
    assert "and the floor" not in res.stderr
    with_floor, without = _rows(tmp_path / "floor.csv"), _rows(tmp_path / "none.csv")
    assert len(without) > len(with_floor) and oracle_collides(arm, without[len(with_floor)], []) == "floor"


def test_obstacles_stop_a_path_into_a_ball(tmp_path, arm):
    T1 = se3.trans(0, 0.3, 0) @ fk(arm.dh, Q0)
    ball = Sphere(T1[:3, 3] + [0, 0.05, 0], 0.05)
    (tmp_path / "obstacles.yaml").write_text(
        "units: {length: mm}\nobstacles:\n  - {sphere: {center: [" + ", ".join(repr(float(v)) for v in 1000 * ball.center)
        + "], radius: 50}}\n")
    _cut(tmp_path, arm, _path(tmp_path, arm, [0, 0.3, 0]), ["--obstacles", tmp_path / "obstacles.yaml"], [ball], "obstacle",
         "and obstacle 1 overlap")


def test_a_free_path_is_written_the_same(tmp_path, arm):
    path = _path(tmp_path, arm, [0.05, 0, 0.03], [0.05, 0.05, 0.03])
    (tmp_path / "far.yaml").write_text("obstacles:\n  - {box: {center: [-1, -1, 1], size: [0.2, 0.2, 0.2]}}\n")
    plain = run_cli("track", SEVEN, "--path", path, "--q0", Q0_DEG, "-o", tmp_path / "a.csv")
    checked = run_cli("track", SEVEN, "--path", path, "--q0", Q0_DEG, "-o", tmp_path / "b.csv", "--obstacles", tmp_path / "far.yaml")
    assert plain.exit_code == checked.exit_code == 0, checked.output
    assert (tmp_path / "a.csv").read_text() == (tmp_path / "b.csv").read_text()
    assert len(_rows(tmp_path / "a.csv")) > 5


def test_follow_answers_collision(tmp_path, arm):
    T0 = fk(arm.dh, Q0)
    text = "\n".join([MATRIX, _pose_line(T0), _pose_line(se3.trans(0, 0, -0.65) @ T0)]) + "\n"
    res = run_cli("track", SEVEN, "--q0", Q0_DEG, "--follow", "-", "--collision", input=text)
    assert res.exit_code == 3, res
    answers = [json.loads(line) for line in res.stdout.splitlines()]
    assert [a["status"] for a in answers] == ["ok", "collision"]
    assert "and the floor" in answers[1]["message"] and answers[1]["substeps"] > 1
    assert oracle_collides(arm, np.array(answers[1]["q"]), []) == ""


@pytest.mark.parametrize(("text", "words"), [
    ("obstacles: {sphere: 1}\n", "obstacles.yaml"),
    ("obstacles:\n  - {sphere: {center: [0, 0], radius: 0.1}}\n", "obstacles[0]"),
    ("nothing: here\n", "not an obstacles file"),
])
def test_a_bad_obstacles_file_is_exit_2_naming_it(tmp_path, text, words):
    (tmp_path / "obstacles.yaml").write_text(text)
    res = run_cli("track", SEVEN, "--line", "0.4 0 0.4 0 180 0", "0.4 0.1 0.4 0 180 0", "--obstacles", tmp_path / "obstacles.yaml")
    assert res.exit_code == 2 and words in res.stderr, res
    assert len(res.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize(("args", "words"), [
    (["--floor", "0.1"], "--floor goes with --collision or --obstacles"),
    (["--collision", "--floor", "nan"], "--floor: expected a height"),
    (["--collision", "--floor", "1e9"], "--floor: expected a height"),
    (["--no-floor"], "--no-floor goes with --collision or --obstacles"),
    (["--collision", "--no-floor", "--floor", "0"], "not both"),
    (["--obstacles", "missing.yaml"], "missing.yaml"),
])
def test_bad_collision_options_are_exit_2(args, words):
    res = run_cli("track", SEVEN, "--line", "0.4 0 0.4 0 180 0", "0.4 0.1 0.4 0 180 0", *args)
    assert res.exit_code == 2 and words in res.stderr, res


def test_an_arm_without_collision_primitives_is_exit_2():
    res = run_cli("track", CONFIGS / "hebi_x5_4dof.yaml", "--line", "0.3 0 0.2 0 0 0", "0.3 0.1 0.2 0 0 0", "--collision")
    assert res.exit_code == 2 and "no collision primitives" in res.stderr, res
