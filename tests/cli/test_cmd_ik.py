"""`rmms ik` from the command line: exit codes, messages, JSON contract, independent FK check."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rmms_cli.arm import load_arm
from rmms_cli.modular.assembly import modular_fk
from rmms_cli.spatial import se3
from tests.conftest import CONFIGS, run_cli

SIX = CONFIGS / "rmms_6dof.yaml"
SEVEN = CONFIGS / "rmms_7dof.yaml"
PLANAR = CONFIGS / "planar_3dof.yaml"
FIG3 = CONFIGS / "fig3_3dof.yaml"
KEYS = {"converged", "q", "iterations", "restarts_used", "position_error", "orientation_error", "manipulability", "method"}


def _target_text(T):
    rpy = np.degrees(se3.matrix_to_rpy(T[:3, :3]))
    return " ".join(f"{v:.12g}" for v in [*T[:3, 3], *rpy])


def test_ik_json_solution_reaches_target_by_modular_fk():
    arm = load_arm(str(SEVEN))
    T = modular_fk(arm.chain, np.radians([10, 20, 30, 40, 50, 60, 70]))
    for method in ("sr", "pinv"):
        res = run_cli("ik", SEVEN, "--target", _target_text(T), "--method", method, "--seed", "1", "--json")
        assert res.exit_code == 0, res
        obj = json.loads(res.stdout)
        assert set(obj) == KEYS and obj["converged"] and obj["method"] == method
        Tq = modular_fk(arm.chain, np.array(obj["q"]))
        assert np.linalg.norm(Tq[:3, 3] - T[:3, 3]) < 1e-6
        assert se3.rotation_angle(T[:3, :3] @ Tq[:3, :3].T) < 1e-6


def test_ik_target_matrix_q0_and_human_output():
    arm = load_arm(str(SIX))
    T = modular_fk(arm.chain, np.radians([30, -20, 40, 10, 50, -30]))
    res = run_cli("ik", SIX, "--target-matrix", " ".join(f"{v:.15g}" for v in T.ravel()), "--q0", "20 -10 30 0 40 -20", "--trace")
    assert res.exit_code == 0, res
    assert "converged" in res.stdout and "joint solution" in res.stdout
    assert "iterations" in res.stdout and "manipulability" in res.stdout and "λ" in res.stdout
    assert "NaN" not in res.stdout and "inf" not in res.stdout.lower().replace("info", "")


def test_ik_planar_issue_example():
    res = run_cli("ik", PLANAR, "--target", "0.5 0.2 0 0 0 30", "--task", "planar", "--json")
    assert res.exit_code == 0, res
    q = np.array(json.loads(res.stdout)["q"])
    arm = load_arm(str(PLANAR))
    T = modular_fk(arm.chain, q)
    np.testing.assert_allclose(T[:2, 3], [0.5, 0.2], atol=1e-6)


def test_unreachable_outside_workspace_exit_3_with_best_attempt():
    res = run_cli("ik", SIX, "--target", "3 0 0.5 0 0 0", "--max-iter", "30", "--restarts", "2", "--seed", "0")
    assert res.exit_code == 3, res
    assert "NOT converged" in res.stdout and "best attempt" in res.stdout
    assert "No solution" in res.stdout and "outside the workspace" in res.stdout
    res = run_cli("ik", SIX, "--target", "3 0 0.5 0 0 0", "--max-iter", "30", "--restarts", "2", "--json")
    assert res.exit_code == 3, res
    obj = json.loads(res.stdout)
    assert obj["converged"] is False and obj["iterations"] <= 30 and obj["restarts_used"] == 2
    assert "did not converge" in obj["message"]
    assert all(np.isfinite(obj["q"]))


def test_full_pose_on_3dof_exit_3_with_task_hint():
    arm = load_arm(str(FIG3))
    T = modular_fk(arm.chain, np.radians([30, 20, -40]))
    T[:3, :3] = T[:3, :3] @ se3.rot("x", 0.8)[:3, :3]
    res = run_cli("ik", FIG3, "--target", _target_text(T), "--max-iter", "40", "--restarts", "1")
    assert res.exit_code == 3, res
    assert "has 3 joints and cannot meet a 6-row task" in res.stdout
    assert "--task position" in res.stdout
    res = run_cli("ik", FIG3, "--target", _target_text(T), "--task", "position", "--json")
    assert res.exit_code == 0, res


@pytest.mark.parametrize(
    "args, message",
    [
        (["--target", "1 2 3"], "--target: expected 6 numbers"),
        (["--target", "1 2 3 4 5 x"], "--target: value 6 ('x') is not a number"),
        (["--target", "0.3 0 0.5 0 0 0", "--eps", "0"], "--eps: expected a tolerance > 0"),
        (["--target", "0.3 0 0.5 0 0 0", "--eps", "-1e-3"], "--eps: expected a tolerance > 0"),
        (["--target", "0.3 0 0.5 0 0 0", "--max-iter", "0"], "--max-iter: expected an integer ≥ 1"),
        (["--target", "0.3 0 0.5 0 0 0", "--eps", "1e-300"], "--eps: expected a tolerance from 1e-15 to 1"),
        (["--target", "0.3 0 0.5 0 0 0", "--eps", "5"], "--eps: expected a tolerance from 1e-15 to 1"),
        (["--target", "0.3 0 0.5 0 0 0", "--lambda0", "1e300"], "--lambda0: expected λ0 from 0 to 1e+06"),
        (["--target", "0.3 0 0.5 0 0 0", "--damping", "1e7"], "--damping: expected a fixed damping λ from 0 to 1e+06"),
        (["--target", "0.3 0 0.5 0 0 0", "--task", "xyzq"], "--task: unknown task part 'xyzq'"),
        (["--target", "0.3 0 0.5 0 0 0", "--restarts", "-2"], "--restarts: expected an integer ≥ 0"),
        (["--target", "0.3 0 0.5 0 0 0", "--q0", "1 2"], "--q0: expected 6 joint values"),
        (["--target-matrix", "1 0 0 0 0 1 0 0 0 0 2 0 0 0 0 1"], "--target-matrix: not a rigid transform"),
        (["--target-matrix", "1 0 0"], "--target-matrix: expected 16 numbers"),
        ([], "give exactly one of --target, --target-matrix or --targets"),
        (["--target", "0.3 0 0.5 0 0 0", "--target-matrix", "1"], "give exactly one of"),
        (["--target", "0.3 0 0.5 0 0 0", "-o", "x.csv"], "-o/--output goes with --targets"),
        (["--target", "0.3 0 0.5 0 0 0", "--method", "pinv", "--damping", "0.1"], "--damping: a fixed damping applies to --method sr only"),
    ],
)
def test_bad_input_exit_2_one_line(args, message):
    res = run_cli("ik", SIX, *args)
    assert res.exit_code == 2, res
    assert message in res.stderr
    assert "Traceback" not in res.stderr
    assert len([line for line in res.stderr.splitlines() if line.startswith("Error")]) == 1


def test_bad_config_exit_2():
    res = run_cli("ik", CONFIGS / "does_not_exist.yaml", "--target", "0 0 0 0 0 0")
    assert res.exit_code == 2 and "file not found" in res.stderr


def test_targets_file_jsonl_in_order(tmp_path):
    arm = load_arm(str(SEVEN))
    rng = np.random.default_rng(0)
    Q = rng.uniform(-1.0, 1.0, (5, 7))
    T = modular_fk(arm.chain, Q)
    lines = ["x,y,z,roll,pitch,yaw"] + [",".join(f"{v:.12g}" for v in [*t[:3, 3], *np.degrees(se3.matrix_to_rpy(t[:3, :3]))]) for t in T]
    lines.append("3,0,0,0,0,0")  # unreachable
    path = tmp_path / "poses.csv"
    path.write_text("\n".join(lines) + "\n")
    res = run_cli("ik", SEVEN, "--targets", path, "--seed", "0", "--restarts", "1", "--max-iter", "40")
    assert res.exit_code == 3, res
    objs = [json.loads(line) for line in res.stdout.splitlines() if line.strip()]
    assert len(objs) == 6
    for obj, t in zip(objs[:5], T):
        assert obj["converged"]
        Tq = modular_fk(arm.chain, np.array(obj["q"]))
        assert np.linalg.norm(Tq[:3, 3] - t[:3, 3]) < 1e-6
    assert objs[5]["converged"] is False


def test_targets_file_answers_do_not_depend_on_chunks_or_resume(tmp_path):
    """Each row's restarts depend on the seed (default 0) only: a chunked run and a resumed run
    write exactly the lines of one uninterrupted run."""
    arm = load_arm(str(SIX))
    rng = np.random.default_rng(5)
    lo, hi = arm.chain.limits[:, 0], arm.chain.limits[:, 1]
    T = modular_fk(arm.chain, lo + (hi - lo) * rng.random((9, arm.n)))
    lines = ["x,y,z,roll,pitch,yaw"] + [",".join(f"{v:.12g}" for v in [*t[:3, 3], *np.degrees(se3.matrix_to_rpy(t[:3, :3]))]) for t in T]
    lines.insert(4, "2.5,0,0.5,0,0,0")  # unreachable: runs every restart
    path = tmp_path / "poses.csv"
    path.write_text("\n".join(lines) + "\n")
    common = ("--restarts", "6", "--max-iter", "30")
    ref = tmp_path / "ref.jsonl"
    res = run_cli("ik", SIX, "--targets", path, "-o", ref, *common)
    assert res.exit_code == 3, res
    ref_lines = ref.read_text().splitlines()
    assert len(ref_lines) == 10
    chunked = tmp_path / "chunked.jsonl"
    res = run_cli("ik", SIX, "--targets", path, "-o", chunked, "--chunk-size", "2", *common)
    assert res.exit_code == 3, res
    assert chunked.read_text().splitlines() == ref_lines
    resumed = tmp_path / "resumed.jsonl"
    resumed.write_text("\n".join(ref_lines[:5]) + "\n")  # as if interrupted after 5 rows
    res = run_cli("ik", SIX, "--targets", path, "-o", resumed, "--resume", "--chunk-size", "3", *common)
    assert res.exit_code == 3, res
    assert resumed.read_text().splitlines() == ref_lines
    objs = [json.loads(line) for line in ref_lines]
    assert objs[3]["converged"] is False and sum(o["converged"] for o in objs) >= 7


@pytest.mark.parametrize("args, message", [
    (["--restarts", "1000000000"], "Error: --restarts: expected an integer ≥ 0 and ≤ 10,000, got 1000000000"),
    (["--restarts", "1" + "0" * 30], "Error: --restarts: expected an integer ≥ 0 and ≤ 10,000, got 1" + "0" * 30),
    (["--seed", "-1"], "Error: --seed: expected an integer ≥ 0 and ≤ 9223372036854775807 (2^63 - 1), got -1"),
    (["--max-iter", "100000"], "Error: --max-iter: expected an integer ≥ 1 and ≤ 10,000, got 100000"),
])
def test_restarts_seed_and_iterations_are_bounded_one_line_exit_2(tmp_path, args, message):
    """Issue 10 (13, 15): no MemoryError or ValueError traceback, one line naming the flag (one target and a batch)."""
    res = run_cli("ik", SIX, "--target", "0.3 0 0.5 0 0 0", "--method", "sr", *args)
    assert res.exit_code == 2 and res.stderr.strip() == message, res
    targets = tmp_path / "t.csv"
    targets.write_text("x,y,z,roll,pitch,yaw\n0.3,0,0.5,0,0,0\n")
    res = run_cli("ik", SIX, "--targets", str(targets), "--method", "sr", *args)
    assert res.exit_code == 2 and res.stderr.strip() == message, res
