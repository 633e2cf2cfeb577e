"""The benchmark arms (benchmarks/arms/*.yaml) are the published robots.

The DH tables below are written by hand from the manufacturers' and the
textbook's published values, with an FK written here from the DH definitions
(independent of rmms' dh_table/fk code). Robotics Toolbox is not needed: the
files are checked against the numbers, not against the program that wrote them.
"""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from rmms_cli.dh.generation import generate_dh
from rmms_cli.formats.load import load_assembly
from rmms_cli.formats.yaml_schema import parse_assembly
from rmms_cli.kinematics.fk import fk
from rmms_cli.modular.assembly import modular_fk
from tests.support import random_q

REPO = Path(__file__).resolve().parents[2]
ARMS = REPO / "benchmarks" / "arms"
PI = math.pi
DEG = PI / 180.0
INCH = 0.0254

# Franka Emika Panda, Franka Control Interface documentation, "Denavit-Hartenberg parameters"
# (modified/Craig convention: row i holds a_{i-1}, d_i, alpha_{i-1}), plus the flange d = 0.107 m.
PANDA = {
    "modified": True,
    "a": [0.0, 0.0, 0.0, 0.0825, -0.0825, 0.0, 0.088],
    "d": [0.333, 0.0, 0.316, 0.0, 0.384, 0.0, 0.0],
    "alpha": [0.0, -PI / 2, PI / 2, PI / 2, -PI / 2, PI / 2, PI / 2],
    "flange_d": 0.107,
    # The toolbox's hand offset (Franka documents 0.1034 m for its hand; the toolbox model uses 0.103 m).
    "hand": (0.103, -PI / 4),
    "limits": [
        (-2.8973, 2.8973),
        (-1.7628, 1.7628),
        (-2.8973, 2.8973),
        (-3.0718, -0.0698),
        (-2.8973, 2.8973),
        (-0.0175, 3.7525),
        (-2.8973, 2.8973),
    ],
}

# Universal Robots UR5, standard DH as published by Universal Robots.
UR5 = {
    "modified": False,
    "a": [0.0, -0.425, -0.39225, 0.0, 0.0, 0.0],
    "d": [0.089159, 0.0, 0.0, 0.10915, 0.09465, 0.0823],
    "alpha": [PI / 2, 0.0, 0.0, PI / 2, -PI / 2, 0.0],
    # Robotics Toolbox's UR5 has no qlim; its default, +-pi, is what the benchmark uses for both libraries.
    "limits": [(-PI, PI)] * 6,
}

# Unimation Puma 560, standard DH per Corke (Robotics Toolbox / "Robotics, Vision and Control"):
# a2 = 17 in, a3 = 0.0203 m, d3 = 0.15005 m, d4 = 17 in, and the shoulder 26.45 in above the mounting surface.
PUMA560 = {
    "modified": False,
    "a": [0.0, 0.4318, 0.0203, 0.0, 0.0, 0.0],
    "d": [26.45 * INCH, 0.0, 0.15005, 0.4318, 0.0, 0.0],
    "alpha": [PI / 2, 0.0, -PI / 2, PI / 2, -PI / 2, 0.0],
    "limits": [(-160 * DEG, 160 * DEG), (-45 * DEG, 225 * DEG), (-225 * DEG, 45 * DEG), (-110 * DEG, 170 * DEG), (-100 * DEG, 100 * DEG), (-266 * DEG, 266 * DEG)],
}

PUBLISHED = {"panda": PANDA, "ur5": UR5, "puma560": PUMA560}


def _rz(t: np.ndarray) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    M = np.zeros(np.shape(t) + (4, 4))
    M[..., 0, 0], M[..., 0, 1], M[..., 1, 0], M[..., 1, 1] = c, -s, s, c
    M[..., 2, 2] = M[..., 3, 3] = 1.0
    return M


def _rx(t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def _tr(x: float, y: float, z: float) -> np.ndarray:
    M = np.eye(4)
    M[:3, 3] = (x, y, z)
    return M


def published_fk(table: dict, q: np.ndarray) -> np.ndarray:
    """FK from the hand-written table: q (B, N) -> (B, 4, 4)."""
    q = np.atleast_2d(q)
    T = np.broadcast_to(np.eye(4), (q.shape[0], 4, 4))
    for i, (a, d, alpha) in enumerate(zip(table["a"], table["d"], table["alpha"])):
        if table["modified"]:  # Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i)
            T = T @ (_rx(alpha) @ _tr(a, 0, 0)) @ _rz(q[:, i]) @ _tr(0, 0, d)
        else:  # Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)
            T = T @ _rz(q[:, i]) @ (_tr(0, 0, d) @ _tr(a, 0, 0) @ _rx(alpha))
    if "flange_d" in table:
        T = T @ _tr(0, 0, table["flange_d"])
    if "hand" in table:
        dz, yaw = table["hand"]
        T = T @ _tr(0, 0, dz) @ _rz(np.array(yaw))
    return T


@pytest.fixture(scope="module", params=sorted(PUBLISHED))
def arm(request):
    asm = load_assembly(ARMS / f"{request.param}.yaml")
    chain = asm.chain()
    return request.param, chain, generate_dh(chain, asm.name)


def test_shipped_arm_fk_equals_published_table(arm):
    name, chain, dh = arm
    table = PUBLISHED[name]
    Q = random_q(table["limits"], 300, seed=6)
    ref = published_fk(table, Q)
    assert np.abs(modular_fk(chain, Q) - ref).max() < 1e-12
    assert np.abs(fk(dh, Q) - ref).max() < 1e-12


def test_shipped_arm_limits_are_the_published_ones(arm):
    name, chain, _ = arm
    np.testing.assert_allclose(chain.limits, np.array(PUBLISHED[name]["limits"]), rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", sorted(PUBLISHED))
@settings(max_examples=30, deadline=None)
@given(u=st.lists(st.floats(0.0, 1.0), min_size=7, max_size=7))
def test_single_pose_fk_equals_published_table(name, u):
    asm = load_assembly(ARMS / f"{name}.yaml")
    table = PUBLISHED[name]
    lim = np.array(table["limits"])
    q = lim[:, 0] + np.array(u[: lim.shape[0]]) * (lim[:, 1] - lim[:, 0])
    dh = generate_dh(asm.chain(), asm.name)
    assert np.abs(fk(dh, q) - published_fk(table, q)[0]).max() < 1e-12


def _load_make_arms():
    spec = importlib.util.spec_from_file_location("make_arms", REPO / "benchmarks" / "make_arms.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["make_arms"] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("name", sorted(PUBLISHED))
def test_generator_reproduces_a_dh_table_without_the_toolbox(name):
    """make_arms.assembly_yaml turns DH rows into modules whose FK is the DH table's FK."""
    make_arms = _load_make_arms()
    table = PUBLISHED[name]
    d = list(table["d"])
    if "flange_d" in table:
        d[-1] += table["flange_d"]  # Tz(flange) commutes with Rz(q7): the toolbox folds it into d7
    rows = tuple(
        make_arms.DHRow(d=d[i], a=table["a"][i], alpha=table["alpha"][i], offset=0.0, qlim=table["limits"][i])
        for i in range(len(d))
    )
    tool = np.eye(4)
    if "hand" in table:
        tool = _tr(0, 0, table["hand"][0]) @ _rz(np.array(table["hand"][1]))
    model = make_arms.DHModel(stem=name, name=name, modified=table["modified"], rows=rows, base=np.eye(4), tool=tool)
    text = make_arms.assembly_yaml(model)
    asm = parse_assembly(yaml.safe_load(text), f"{name}-generated.yaml")
    Q = random_q(table["limits"], 100, seed=7)
    assert np.abs(modular_fk(asm.chain(), Q) - published_fk(table, Q)).max() < 1e-12
