"""``rmms ik`` with the closed form: ``--method auto|analytic``, ``--all``, ``--fix``, ``--targets --all``.

Every joint vector the command prints is checked by the modular FK of the assembly (not the DH FK
the solver uses); orderings and limit flags are checked against the limits and --q0 given.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from rmms_cli.arm import load_arm
from rmms_cli.modular.assembly import modular_fk
from rmms_cli.spatial import se3
from tests.conftest import CONFIGS, DATA, run_cli
from tests.support import random_q

SIX = CONFIGS / "rmms_6dof.yaml"
SEVEN = CONFIGS / "rmms_7dof.yaml"
STANFORD = DATA / "stanford_arm.yaml"
IK_KEYS = {"converged", "q", "iterations", "restarts_used", "position_error", "orientation_error", "manipulability", "method"}
#: What a closed-form answer adds (issue 23): its branch, the 2π copies of it inside the limits, the Newton steps of its polish.
BRANCH_KEYS = {"branch", "copies", "polished"}


def target_of(arm, q) -> tuple[np.ndarray, str]:
    """The modular FK of q and the --target-matrix text of it."""
    T = modular_fk(arm.chain, np.asarray(q, dtype=float))
    return T, " ".join(repr(float(v)) for v in T.ravel())


def reaches(arm, q, T, tol=1e-9) -> bool:
    F = modular_fk(arm.chain, np.asarray(q, dtype=float))
    dR = F[:3, :3].T @ T[:3, :3]
    angle = math.acos(max(-1.0, min(1.0, 0.5 * (np.trace(dR) - 1.0))))
    return bool(np.linalg.norm(F[:3, 3] - T[:3, 3]) <= tol and angle <= 1e-7)


def in_limits(arm, q) -> bool:
    lo, hi = arm.chain.limits[:, 0], arm.chain.limits[:, 1]
    return bool(np.all((q >= lo - 1e-12) & (q <= hi + 1e-12)))


def wrapped_equal(a, b, prismatic, tol=1e-7) -> bool:
    d = np.asarray(a) - np.asarray(b)
    d = np.where(prismatic, d, np.remainder(d + math.pi, 2 * math.pi) - math.pi)
    return bool(np.all(np.abs(d) <= tol))


@pytest.mark.parametrize("config", [SIX, STANFORD], ids=lambda p: p.stem)
def test_default_method_is_the_closed_form_with_todays_json_keys(config):
    arm = load_arm(str(config))
    rng = np.random.default_rng(4)
    lo, hi = arm.chain.limits[:, 0], arm.chain.limits[:, 1]
    for _ in range(5):
        q = rng.uniform(np.maximum(lo, -math.pi), np.minimum(hi, math.pi))
        T, text = target_of(arm, q)
        res = run_cli("ik", config, "--target-matrix", text, "--json")
        assert res.exit_code == 0, res
        obj = json.loads(res.stdout)
        assert set(obj) == IK_KEYS | BRANCH_KEYS
        assert obj["method"] == "analytic" and obj["iterations"] == 0 and obj["restarts_used"] == 0 and obj["converged"]
        assert reaches(arm, obj["q"], T) and in_limits(arm, np.array(obj["q"]))
        # the reported one is the solution inside the limits closest to home: compare with --all
        every = json.loads(run_cli("ik", config, "--target-matrix", text, "--all", "--json").stdout)
        inside = [s["q"] for s in every["solutions"] if s["in_limits"]]
        scale = np.where(arm.dh.prismatic, arm.dh.length_scale(), 1.0)
        dist = [float(np.sum((np.array(s) / scale) ** 2)) for s in inside]
        assert np.allclose(obj["q"], inside[int(np.argmin(dist))], atol=1e-12)


def test_all_lists_every_solution_sorted_from_q0_and_each_one_reaches_the_target():
    arm = load_arm(str(SIX))
    q = np.radians([20.0, 30.0, -40.0, 50.0, 60.0, 70.0])
    T, text = target_of(arm, q)
    q0_deg = [15.0, 25.0, -35.0, 45.0, 55.0, 65.0]
    res = run_cli("ik", SIX, "--target-matrix", text, "--all", "--json", "--q0", " ".join(map(str, q0_deg)))
    assert res.exit_code == 0, res
    obj = json.loads(res.stdout)
    assert set(obj) == {"converged", "solutions", "method", "family", "all_turns", "dropped"}
    assert obj["method"] == "analytic" and obj["family"] == "spherical_456+parallel_23" and obj["converged"]
    sols = obj["solutions"]
    assert len(sols) == 8  # a spherical wrist with two parallel axes: 8 solutions at a generic pose
    for s in sols:
        assert set(s) == {"q", "position_error", "orientation_error", "in_limits"} | BRANCH_KEYS
        assert reaches(arm, s["q"], T)
        assert s["in_limits"] == in_limits(arm, np.array(s["q"]))
        assert s["position_error"] < 1e-12 and s["orientation_error"] < 1e-12
    d = [float(np.linalg.norm(np.array(s["q"]) - np.radians(q0_deg))) for s in sols]
    assert np.all(np.diff(d) >= -1e-12)  # inside the limits and outside, sorted by distance from --q0
    # a pose with solutions inside the limits and outside: one list, sorted from home
    mixed = json.loads(run_cli("ik", SIX, "--target", "0.5 0.1 0.4 180 0 0", "--all", "--json").stdout)["solutions"]
    flags = [s["in_limits"] for s in mixed]
    assert any(flags) and not all(flags)
    assert flags == [in_limits(arm, np.array(s["q"])) for s in mixed]
    assert np.all(np.diff([float(np.linalg.norm(s["q"])) for s in mixed]) >= -1e-12)
    assert wrapped_equal(sols[0]["q"], q, arm.dh.prismatic)  # the closest to a start near q is q
    # distinct modulo 2π
    for a in range(8):
        for b in range(a):
            assert not wrapped_equal(sols[a]["q"], sols[b]["q"], arm.dh.prismatic, 1e-6)
    table = run_cli("ik", SIX, "--target-matrix", text, "--all")
    assert table.exit_code == 0 and "every solution: " in table.stdout and "[bold" not in table.stdout


def test_unreachable_target_is_not_converged_never_a_solution():
    res = run_cli("ik", SIX, "--target", "3 0 0.5 0 0 0", "--json")
    assert res.exit_code == 3, res
    obj = json.loads(res.stdout)
    assert obj["converged"] is False and obj["position_error"] > 1.0 and obj["method"] == "analytic"
    every = run_cli("ik", SIX, "--target", "3 0 0.5 0 0 0", "--all", "--json")
    assert every.exit_code == 3
    assert json.loads(every.stdout)["solutions"] == [] and not json.loads(every.stdout)["converged"]
    text = run_cli("ik", SIX, "--target", "3 0 0.5 0 0 0")
    assert text.exit_code == 3 and "NOT converged" in text.stdout and "No solution:" in text.stdout


@pytest.mark.parametrize(
    ("config", "why"),
    [
        (SEVEN, "7 joints: lock one with --fix"),
        (CONFIGS / "fig3_3dof.yaml", "3 joints; the closed forms are for 6 joints"),
    ],
    ids=["7dof", "3dof"],
)
def test_method_analytic_on_an_arm_without_closed_form_is_an_input_error(config, why):
    res = run_cli("ik", config, "--target", "0.3 0.1 0.4 180 0 0", "--method", "analytic")
    assert res.exit_code == 2, res
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and why in lines[0] and "Traceback" not in res.stderr
    # auto falls back to the numeric solver on the same arm
    auto = run_cli("ik", config, "--target", "0.3 0.1 0.4 180 0 0", "--json", "--task", "full")
    assert auto.exit_code in (0, 3) and json.loads(auto.stdout)["method"] == "sr"


def test_all_and_numeric_options_need_the_closed_form():
    res = run_cli("ik", SEVEN, "--target", "0.3 0.1 0.4 180 0 0", "--all")
    assert res.exit_code == 2 and len(res.stderr.strip().splitlines()) == 1
    res = run_cli("ik", SIX, "--target", "0.3 0.1 0.4 180 0 0", "--method", "analytic", "--eps", "1e-3")
    assert res.exit_code == 2 and "--eps" in res.stderr
    # with a numeric option, auto is the numeric solver
    res = run_cli("ik", SIX, "--target", "0.3 0.1 0.4 180 0 0", "--eps", "1e-9", "--json")
    assert json.loads(res.stdout)["method"] == "sr"


def test_fix_locks_a_joint_of_the_seven_joint_arm():
    arm = load_arm(str(SEVEN))
    rng = np.random.default_rng(9)
    for joint in (1, 2, 3, 5, 6, 7):
        q = random_q(arm, seed=rng)
        T, text = target_of(arm, q)
        value = math.degrees(q[joint - 1])
        res = run_cli("ik", SEVEN, "--target-matrix", text, "--fix", f"{joint}={value!r}", "--all", "--json")
        assert res.exit_code == 0, (joint, res)
        obj = json.loads(res.stdout)
        assert obj["method"] == "analytic" and obj["family"]
        assert obj["solutions"], joint
        for s in obj["solutions"]:
            assert reaches(arm, s["q"], T), (joint, s)
            assert s["q"][joint - 1] == pytest.approx(q[joint - 1], abs=1e-12)
        assert any(wrapped_equal(s["q"], q, arm.dh.prismatic) for s in obj["solutions"])
    # by joint name, and the one-solution form keeps today's keys
    q = random_q(arm, seed=rng)
    T, text = target_of(arm, q)
    res = run_cli("ik", SEVEN, "--target-matrix", text, "--fix", f"roll_base={math.degrees(q[0])!r}", "--json")
    obj = json.loads(res.stdout)
    assert res.exit_code == 0 and set(obj) == IK_KEYS | BRANCH_KEYS and reaches(arm, obj["q"], T)


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["--fix", "4=30"], "cannot move its tool in all 6 directions"),  # the elbow of an S-R-S arm
        (["--fix", "2=400"], "outside its limits"),
        (["--fix", "9=0"], "does not exist"),
        (["--fix", "2"], "expected JOINT=VALUE"),
        (["--fix", "nosuch=3"], "unknown joint"),
    ],
)
def test_fix_mistakes_are_one_line_errors(args, expected):
    res = run_cli("ik", SEVEN, "--target", "0.3 0.1 0.5 180 0 0", *args)
    assert res.exit_code == 2, res
    assert expected in res.stderr and len(res.stderr.strip().splitlines()) == 1


def test_fix_on_a_six_joint_arm_is_an_input_error():
    res = run_cli("ik", SIX, "--target", "0.3 0.1 0.5 180 0 0", "--fix", "3=20")
    assert res.exit_code == 2 and "7-joint arm" in res.stderr


def test_targets_with_all_one_json_line_per_target(tmp_path):
    arm = load_arm(str(SIX))
    rng = np.random.default_rng(12)
    Q = rng.uniform(arm.chain.limits[:, 0], arm.chain.limits[:, 1], (40, 6))
    T = modular_fk(arm.chain, Q)
    rows = ["x,y,z,roll,pitch,yaw"]
    for t in T:
        rpy = np.degrees(se3.matrix_to_rpy(t[:3, :3]))
        rows.append(",".join(repr(float(v)) for v in (*t[:3, 3], *rpy)))
    rows.append("3,0,0.5,0,0,0")  # out of reach
    path = tmp_path / "targets.csv"
    path.write_text("\n".join(rows) + "\n")
    res = run_cli("ik", SIX, "--targets", path, "--all")
    assert res.exit_code == 3, res  # one target is not reached
    lines = [json.loads(line) for line in res.stdout.splitlines()]
    assert len(lines) == 41
    for b, obj in enumerate(lines):
        assert list(obj) == ["row", "input_digest", "converged", "solutions", "method", "family"] and obj["row"] == b + 2
    for b in range(40):
        Tb = T[b]
        # the target went through x y z roll pitch yaw text: reached to its rounding
        assert lines[b]["converged"]
        assert all(reaches(arm, s["q"], Tb, tol=1e-8) for s in lines[b]["solutions"])
        assert any(wrapped_equal(s["q"], Q[b], arm.dh.prismatic, 1e-6) for s in lines[b]["solutions"])
    assert lines[40]["converged"] is False and lines[40]["solutions"] == []
    out = tmp_path / "all.csv"
    res = run_cli("ik", SIX, "--targets", path, "--all", "-o", out)
    assert res.exit_code == 2 and "JSON line" in res.stderr


def test_prismatic_stanford_arm_all_solutions():
    arm = load_arm(str(STANFORD))
    q = np.array([0.4, -0.7, 0.8, 0.3, 0.9, -1.2])  # joint 3 is prismatic (m)
    T, text = target_of(arm, q)
    obj = json.loads(run_cli("ik", STANFORD, "--target-matrix", text, "--all", "--json").stdout)
    assert obj["family"] == "spherical_456+intersecting_12+prismatic_3" and obj["converged"]
    assert any(wrapped_equal(s["q"], q, arm.dh.prismatic) for s in obj["solutions"])
    for s in obj["solutions"]:
        assert reaches(arm, s["q"], T) and s["in_limits"] == in_limits(arm, np.array(s["q"]))


def test_without_all_the_answer_is_the_solution_in_the_limits_closest_to_q0():
    arm = load_arm(str(SIX))
    q = np.radians([20.0, 30.0, -40.0, 50.0, 60.0, 70.0])
    T, text = target_of(arm, q)
    every = json.loads(run_cli("ik", SIX, "--target-matrix", text, "--all", "--json").stdout)["solutions"]
    inside = [np.array(s["q"]) for s in every if s["in_limits"]]
    assert len(inside) >= 2
    for target_q in inside:
        q0 = np.degrees(target_q + 0.05)  # a start next to this solution
        res = run_cli("ik", SIX, "--target-matrix", text, "--json", "--q0", " ".join(repr(float(v)) for v in q0))
        obj = json.loads(res.stdout)
        assert res.exit_code == 0 and np.allclose(obj["q"], target_q, atol=1e-9)
