"""rmms plot with the collision primitives, the floor and --obstacles: the pictures written and the output policy."""

from __future__ import annotations

import os
import re
import struct
from pathlib import Path

import numpy as np
import pytest

from rmms_cli.plotting.bodies import scene_solids
from rmms_cli.plotting.figures import _collision_line
from tests.conftest import CONFIGS, DATA, run_cli

ARM = CONFIGS / "rmms_7dof.yaml"
OBSTACLES = """\
units: {length: m, angle: deg}
obstacles:
  - {box: {center: [0.45, 0, 0.2], size: [0.4, 0.6, 0.05]}}
  - {sphere: {center: [0.3, 0.3, 0.5], radius: 0.1}}
"""
#: The fill colours of figures.py: a colliding solid, an obstacle, a primitive, the floor, a workspace point below it.
HIT, OBSTACLE, BODY, FLOOR, BELOW = "#e0302a", "#c8a165", "#8fb3d9", "#6f8f6f", "#707070"


@pytest.fixture(autouse=True)
def mpl():
    return pytest.importorskip("matplotlib")


@pytest.fixture
def obstacles(tmp_path: Path) -> Path:
    path = tmp_path / "obstacles.yaml"
    path.write_text(OBSTACLES)
    return path


def _png_size(path: Path) -> tuple[int, int]:
    raw = path.read_bytes()
    assert raw[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG file"
    return struct.unpack(">II", raw[16:24])


def _svg(tmp_path: Path, *args: object, name: str = "a.svg") -> str:
    out = tmp_path / name
    res = run_cli("plot", *args, "-o", out, "--size", "400x400")
    assert res.exit_code == 0, res
    return out.read_text()


def _fills(svg: str) -> set[str]:
    return set(re.findall(r"fill: (#[0-9a-f]{6})", svg))


@pytest.mark.parametrize("with_obstacles", [False, True])
def test_plot_writes_a_png_with_and_without_obstacles(tmp_path, obstacles, with_obstacles):
    out = tmp_path / "arm.png"
    extra = ["--obstacles", obstacles] if with_obstacles else []
    res = run_cli("plot", ARM, "--q", "0 60 0 60 0 0 0", "-o", out, "--size", "500x400", *extra)
    assert res.exit_code == 0, res
    assert _png_size(out) == (500, 400) and out.stat().st_size > 10_000
    assert res.stderr.strip() == "wrote " + f"{out}: rmms_7dof, 500x400 px"


def test_primitives_floor_and_obstacles_are_drawn_and_the_colliding_ones_red(tmp_path, obstacles):
    free = _fills(_svg(tmp_path, ARM))  # home: collision-free (tests/collision: the same configuration)
    assert BODY in free and FLOOR in free and HIT not in free and OBSTACLE not in free
    self_hit = _fills(_svg(tmp_path, ARM, "--q", "0 0 0 150 0 0 0"))  # the wrist folded onto the shoulder
    assert HIT in self_hit
    with_obs = _fills(_svg(tmp_path, ARM, "--obstacles", obstacles))  # home, clear of both obstacles
    assert OBSTACLE in with_obs and HIT not in with_obs
    into = _fills(_svg(tmp_path, ARM, "--q", "0 60 0 60 0 0 0", "--obstacles", obstacles))  # down onto the table
    assert HIT in into
    assert HIT in _fills(_svg(tmp_path, ARM, "--floor", "0.3"))  # a floor raised to 0.3 m cuts the arm's lower links
    bare = _fills(_svg(tmp_path, ARM, "--no-bodies", "--no-floor"))
    assert not bare & {BODY, FLOOR, HIT}
    assert not _fills(_svg(tmp_path, DATA / "ur5.urdf", "--base", "base_link", "--tip", "tool0", "--no-floor")) & {BODY, HIT}


def test_workspace_points_below_the_floor_are_drawn_apart(tmp_path):
    assert BELOW in _svg(tmp_path, ARM, "--workspace", "400")  # the 7-DOF arm reaches below its base
    assert BELOW not in _svg(tmp_path, ARM, "--workspace", "400", "--floor", "-5")  # nothing below a floor 5 m down
    assert BELOW not in _svg(tmp_path, ARM, "--workspace", "400", "--no-floor")


def test_the_title_line_names_what_collides_or_the_closest_pair():
    import rmms_cli
    from rmms_cli.collision.checks import arm_bodies

    arm = rmms_cli.load(ARM)
    bodies = arm_bodies(arm.assembly, arm.dh)
    hit = _collision_line(scene_solids(bodies, np.radians([0, 0, 0, 150, 0, 0, 0])))
    assert hit.startswith("\nCOLLIDES: ") and "roll_a (module 4) sphere 0" in hit and "overlap" in hit
    free = _collision_line(scene_solids(bodies, np.zeros(7)))
    assert free.startswith("\ncollision-free: closest ") and free.endswith(" m")
    assert _collision_line(scene_solids(None, np.zeros(7))) == ""


@pytest.mark.parametrize(
    "args,message",
    [
        (["--floor", "0.5", "--no-floor"], "--floor and --no-floor: give one of them"),
        (["--no-floor", "--floor", "0"], "--floor and --no-floor: give one of them"),
        (["--floor", "1000"], "--floor"),
        (["--obstacles", "missing.yaml"], "missing.yaml: file not found"),
    ],
)
def test_bad_floor_or_obstacles_exit_2(tmp_path, monkeypatch, args, message):
    monkeypatch.chdir(tmp_path)
    res = run_cli("plot", ARM, "-o", tmp_path / "a.png", *args)
    assert res.exit_code == 2, res
    assert message in res.stderr
    assert not (tmp_path / "a.png").exists()


def test_a_bad_obstacles_file_is_one_line_naming_the_key(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("obstacles:\n  - {sphere: {center: [0, 0], radius: 0.1}}\n")
    res = run_cli("plot", ARM, "--obstacles", bad, "-o", tmp_path / "a.png")
    assert res.exit_code == 2, res
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "obstacles[0].sphere.center" in lines[0] and "bad.yaml" in lines[0]
    assert not (tmp_path / "a.png").exists()


@pytest.mark.parametrize("link", [False, True], ids=["same-name", "hard-link"])
def test_the_picture_never_replaces_the_obstacles_file(tmp_path, obstacles, link):
    target = obstacles
    if link:  # another name of the same file, with a picture's suffix (so the format check passes)
        target = tmp_path / "alias.png"
        os.link(obstacles, target)
    res = run_cli("plot", ARM, "--obstacles", obstacles, "-o", target)
    assert res.exit_code == 2, res
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and str(target) in lines[0]
    assert obstacles.read_text() == OBSTACLES
    if link:
        assert "input" in lines[0]


def test_an_existing_picture_is_replaced_whole(tmp_path, obstacles):
    out = tmp_path / "arm.png"
    out.write_bytes(b"old" * 10_000)
    res = run_cli("plot", ARM, "--obstacles", obstacles, "-o", out, "--size", "300x300")
    assert res.exit_code == 0, res
    assert _png_size(out) == (300, 300)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["arm.png", "obstacles.yaml"]  # no temporary file left


def test_a_png_to_stdout_with_obstacles(obstacles):
    from click.testing import CliRunner

    from rmms_cli.cli import main

    res = CliRunner().invoke(main, ["plot", str(ARM), "--obstacles", str(obstacles), "-o", "-", "--size", "300x300"])
    assert res.exit_code == 0, res.output
    raw = res.stdout_bytes
    assert raw[:8] == b"\x89PNG\r\n\x1a\n" and struct.unpack(">II", raw[16:24]) == (300, 300)
