"""The general 6R solver behind the commands (issue 23): a six-revolute arm with no closed form gets every
solution with ``rmms ik --all`` (and ``--method analytic``, ``Arm.ik_all``), ``--method auto`` alone keeps
the numeric solver, and ``rmms dh --json`` says so.

The arm is a URDF with skew joint axes written here. Every printed solution is checked by the modular FK
of the assembly (not the DH table the solver uses), and the set is checked against the numeric solver
from random starts: each solution it converges to is among those printed.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import rmms_cli
from rmms_cli.ik import IKOptions, solve
from tests.cli.test_cmd_ik_analytic import reaches, target_of
from tests.conftest import run_cli

#: Joint origins (xyz m, rpy rad) of a 6R arm with no two axes parallel or meeting.
ORIGINS = [
    ((0.0, 0.0, 0.10), (0.0, 0.0, 0.0)),
    ((0.05, 0.02, 0.12), (1.1, 0.3, -0.4)),
    ((0.30, -0.04, 0.03), (-0.2, 0.9, 0.5)),
    ((0.04, 0.25, 0.06), (0.7, -0.6, 0.2)),
    ((0.02, 0.03, 0.21), (-1.2, 0.4, 0.9)),
    ((0.07, -0.05, 0.04), (0.5, 1.0, -0.3)),
]


def skew_urdf(path) -> str:
    links = "".join(f'<link name="l{k}"/>' for k in range(8))
    joints = "".join(
        f'<joint name="j{k + 1}" type="revolute"><parent link="l{k}"/><child link="l{k + 1}"/>'
        f'<origin xyz="{x[0]} {x[1]} {x[2]}" rpy="{r[0]} {r[1]} {r[2]}"/><axis xyz="0 0 1"/>'
        f'<limit lower="-3.14159" upper="3.14159" effort="10" velocity="1"/></joint>'
        for k, (x, r) in enumerate(ORIGINS)
    )
    tool = '<joint name="tool" type="fixed"><parent link="l6"/><child link="l7"/><origin xyz="0 0 0.08" rpy="0 0 0"/></joint>'
    path.write_text(f'<?xml version="1.0"?><robot name="skew6">{links}{joints}{tool}</robot>', encoding="utf-8")
    return str(path)


@pytest.fixture(scope="module")
def skew(tmp_path_factory):
    return skew_urdf(tmp_path_factory.mktemp("skew") / "skew6.urdf")


def wrapped_close(a, b, tol=1e-6) -> bool:
    d = (np.asarray(a) - np.asarray(b) + math.pi) % (2 * math.pi) - math.pi
    return bool(np.max(np.abs(d)) <= tol)


def test_dh_names_the_general_solver_for_every_solution(skew):
    res = run_cli("dh", skew, "--json")
    assert res.exit_code == 0, res
    ik = json.loads(res.stdout)["ik"]
    assert ik["family"] is None and ik["method"] == "sr" and ik["all_solutions"] == "general_6r"


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_all_prints_every_solution_the_numeric_solver_finds(skew, seed):
    arm = rmms_cli.load(skew)
    rng = np.random.default_rng(seed)
    q_true = rng.uniform(-2.5, 2.5, 6)
    T, text = target_of(arm, q_true)
    res = run_cli("ik", skew, "--target-matrix", text, "--all", "--json")
    assert res.exit_code == 0, res
    obj = json.loads(res.stdout)
    assert obj["method"] == "analytic" and obj["family"] == "general_6r"
    printed = [np.array(s["q"]) for s in obj["solutions"]]
    assert 1 <= len(printed) <= 16
    for q in printed:  # every one by the modular FK, inside the limits
        assert reaches(arm, q, T, tol=1e-8)
    assert any(wrapped_close(q, q_true) for q in printed)  # the configuration the target was made from
    found = 0
    for k in range(40):
        r = solve(arm.dh, T, rng.uniform(-math.pi, math.pi, 6), IKOptions(restarts=0))
        if r.converged and reaches(arm, r.q, T, tol=1e-6):
            found += 1
            assert any(wrapped_close(q, r.q, 1e-5) for q in printed), f"numeric solution {k} not among the printed"
    assert found > 0


def test_auto_stays_numeric_and_analytic_takes_the_nearest_branch(skew):
    arm = rmms_cli.load(skew)
    q_true = np.array([0.3, -0.8, 1.2, 0.4, -0.6, 0.9])
    T, text = target_of(arm, q_true)
    auto = json.loads(run_cli("ik", skew, "--target-matrix", text, "--json").stdout)
    assert auto["method"] == "sr" and auto["converged"]
    q0 = q_true + 0.05
    q0_text = " ".join(repr(float(v)) for v in np.degrees(q0))
    res = run_cli("ik", skew, "--target-matrix", text, "--method", "analytic", "--q0", q0_text, "--json")
    assert res.exit_code == 0, res
    one = json.loads(res.stdout)
    assert one["method"] == "analytic" and reaches(arm, np.array(one["q"]), T, tol=1e-8)
    every = arm.ik_all(T, q0)
    assert every and all(r.converged for r in every)
    nearest = min(every, key=lambda r: float(np.linalg.norm(r.q - q0)))
    np.testing.assert_allclose(one["q"], nearest.q, atol=1e-9)
    assert wrapped_close(one["q"], q_true)


def test_targets_with_all_equal_the_one_target_answers(skew, tmp_path):
    arm = rmms_cli.load(skew)
    rng = np.random.default_rng(7)
    rows = [target_of(arm, rng.uniform(-2.5, 2.5, 6))[0] for _ in range(3)]
    path = tmp_path / "targets.csv"
    cells = ",".join(f"m{i}{j}" for i in range(4) for j in range(4))
    path.write_text(cells + "\n" + "".join(",".join(repr(float(v)) for v in T.ravel()) + "\n" for T in rows))
    res = run_cli("ik", skew, "--targets", path, "--all")
    assert res.exit_code == 0, res
    lines = [json.loads(line) for line in res.stdout.splitlines()]
    assert len(lines) == 3
    for line, T in zip(lines, rows):
        one = json.loads(run_cli("ik", skew, "--target-matrix", " ".join(repr(float(v)) for v in T.ravel()), "--all",
                                 "--json").stdout)
        assert len(line["solutions"]) == len(one["solutions"]) >= 1
        np.testing.assert_allclose([s["q"] for s in line["solutions"]], [s["q"] for s in one["solutions"]], atol=1e-12)
