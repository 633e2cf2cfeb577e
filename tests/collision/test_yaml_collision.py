"""The ``collision`` key of a catalog module (issue 25): read into SI in the module's input frame, every
mistake an input error naming the file and the key path, every number bounded."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from rmms_cli.collision.primitives import Box, Capsule, Cylinder, Sphere
from rmms_cli.errors import RmmsInputError
from rmms_cli.formats.yaml_collision import MAX_PRIMITIVE_SIZE, MAX_PRIMITIVES
from rmms_cli.formats.yaml_schema import load_catalog
from tests.conftest import run_cli

REPO = Path(__file__).resolve().parents[2]

CATALOG = """\
units: {length: mm, angle: deg}
modules:
  tube: {kind: link, L: "Trans(0, 0, 100)", collision: COLLISION}
  turn: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 50)", Ju: "Trans(0, 0, 50)", limits: [-90, 90],
         collision: [{sphere: {center: [0, 0, 50], radius: 60}}, {cylinder: {a: [0, 0, 50], b: [0, 0, 100], radius: 30, body: output}}]}
"""


def _catalog(tmp_path, collision: str) -> Path:
    path = tmp_path / "cat.yaml"
    path.write_text(CATALOG.replace("COLLISION", collision))
    return path


def test_every_kind_is_read_into_si(tmp_path):
    cat = load_catalog(_catalog(tmp_path, "[{capsule: {a: [0, 0, 40], b: [0, 0, 60], radius: 40}}, "
                                          "{box: {center: [10, 0, 50], size: [10, 20, 30], rpy: [0, 0, 90]}}]"))
    capsule, box = cat["tube"].collision
    assert isinstance(capsule, Capsule) and np.allclose(capsule.b, [0, 0, 0.06]) and capsule.radius == pytest.approx(0.04)
    assert isinstance(box, Box) and np.allclose(box.size, [0.01, 0.02, 0.03]) and np.allclose(box.pose[:3, 3], [0.01, 0, 0.05])
    assert np.allclose(box.pose[:3, 0], [0, 1, 0])  # yaw 90 degrees turns x onto y
    sphere, cylinder = cat["turn"].collision
    assert isinstance(sphere, Sphere) and sphere.radius == pytest.approx(0.06) and sphere.body == "input"
    assert isinstance(cylinder, Cylinder) and cylinder.body == "output"


def test_the_shipped_catalog_has_primitives_for_every_module():
    cat = load_catalog(REPO / "modules_db" / "rmms.yaml")
    assert all(m.collision for m in cat.values())


@pytest.mark.parametrize(
    ("collision", "where", "what"),
    [
        ("{sphere: {center: [0, 0, 0], radius: 1}}", "modules.tube.collision", "expected a list of primitives"),
        ("[{ball: {center: [0, 0, 0], radius: 1}}]", "modules.tube.collision[0]", "expected one of"),
        ("[{sphere: {center: [0, 0], radius: 1}}]", "modules.tube.collision[0].sphere.center", "expected [x, y, z]"),
        ("[{sphere: {center: [0, 0, 0]}}]", "modules.tube.collision[0].sphere.radius", "missing required field"),
        ("[{sphere: {center: [0, 0, 0], radius: -1}}]", "modules.tube.collision[0].sphere.radius", "expected a radius > 0"),
        ("[{sphere: {center: [0, 0, 0], radius: 1e8}}]", "modules.tube.collision[0].sphere.radius", f"at most {MAX_PRIMITIVE_SIZE:g} m"),
        ("[{sphere: {center: [0, .nan, 0], radius: 1}}]", "modules.tube.collision[0].sphere.center[1]", "finite number"),
        ("[{capsule: {a: [0, 0, 0], b: [0, 0, 0], radius: 1, color: red}}]", "modules.tube.collision[0].capsule.color", "unknown key"),
        ("[{capsule: {a: [0, 0, 0], b: [0, 0, 2e5], radius: 1}}]", "modules.tube.collision[0].capsule", "long; at most"),
        ("[{cylinder: {a: [0, 0, 0], b: [0, 0, 0], radius: 1}}]", "modules.tube.collision[0].cylinder.b", "must differ"),
        ("[{box: {center: [0, 0, 0], size: [1, 0, 1]}}]", "modules.tube.collision[0].box.size[1]", "edge length > 0"),
        ("[{sphere: {center: [0, 0, 0], radius: 1, body: output}}]", "modules.tube.collision[0].sphere.body", "for a joint module"),
        ("[{sphere: {center: [0, 0, 0], radius: 1, body: flange}}]", "modules.tube.collision[0].sphere.body", "expected 'input'"),
        ("[" + ", ".join(["{sphere: {center: [0, 0, 0], radius: 1}}"] * (MAX_PRIMITIVES + 1)) + "]",
         "modules.tube.collision", f"at most {MAX_PRIMITIVES} a module"),
    ],
)
def test_mistakes_name_the_key(tmp_path, collision, where, what):
    path = _catalog(tmp_path, collision)
    with pytest.raises(RmmsInputError) as info:
        load_catalog(path)
    assert info.value.key_path.startswith(where) and what in info.value.message, str(info.value)
    assert info.value.source == str(path)


def test_a_parametric_module_takes_no_primitives(tmp_path):
    path = tmp_path / "cat.yaml"
    path.write_text('modules:\n  tube: {kind: link, L: "Trans(0, 0, {w})", params: {w: 0.1}, '
                    "collision: [{sphere: {center: [0, 0, 0], radius: 0.1}}]}\n")
    with pytest.raises(RmmsInputError, match="takes no collision primitives"):
        load_catalog(path)


def test_a_bad_key_is_exit_2_and_one_line(tmp_path):
    cat = _catalog(tmp_path, "[{sphere: {center: [0, 0, 0], radius: 0}}]")
    arm = tmp_path / "arm.yaml"
    arm.write_text(f"catalog: {cat.name}\nsequence: [turn, tube]\n")
    res = run_cli("dh", arm)
    assert res.exit_code == 2 and len(res.stderr.strip().splitlines()) == 1, res
    assert "cat.yaml" in res.stderr and "collision[0].sphere.radius" in res.stderr and "radius > 0" in res.stderr


def test_angles_follow_the_file_unit(tmp_path):
    path = tmp_path / "cat.yaml"
    path.write_text("units: {angle: rad}\nmodules:\n  tube: {kind: link, L: I, "
                    f"collision: [{{box: {{center: [0, 0, 0], size: [1, 1, 1], rpy: [{math.pi / 2}, 0, 0]}}}}]}}\n")
    (box,) = load_catalog(path)["tube"].collision
    assert np.allclose(box.pose[:3, 1], [0, 0, 1])  # roll 90 degrees turns y onto z


def test_an_obstacles_file(tmp_path):
    from rmms_cli.formats.yaml_obstacles import load_obstacles

    path = tmp_path / "obstacles.yaml"
    path.write_text("units: {length: mm}\nobstacles:\n  - {box: {center: [500, 0, 200], size: [400, 600, 50]}}\n"
                    "  - {sphere: {center: [0, 0, 2000], radius: 100}}\n")
    box, sphere = load_obstacles(path)
    assert isinstance(box, Box) and np.allclose(box.pose[:3, 3], [0.5, 0, 0.2]) and np.allclose(box.size, [0.4, 0.6, 0.05])
    assert isinstance(sphere, Sphere) and sphere.radius == pytest.approx(0.1)


@pytest.mark.parametrize(
    ("text", "where", "what"),
    [
        ("obstacles: [{sphere: {center: [0, 0, 0], radius: 1, body: output}}]", "obstacles[0].sphere.body", "unknown key"),
        ("obstacles: {sphere: {center: [0, 0, 0], radius: 1}}", "obstacles", "expected a list"),
        ("modules: {}", None, "not an obstacles file"),
        ("obstacles: []\ncolour: red", "colour", "unknown key"),
    ],
)
def test_obstacles_file_mistakes(tmp_path, text, where, what):
    from rmms_cli.formats.yaml_obstacles import load_obstacles

    path = tmp_path / "obstacles.yaml"
    path.write_text(text + "\n")
    with pytest.raises(RmmsInputError) as info:
        load_obstacles(path)
    assert what in info.value.message and info.value.source == str(path), str(info.value)
    if where is not None:
        assert info.value.key_path.startswith(where), str(info.value)
