"""Masked orientation rows (issue 11, point 3): with one or two of roll, pitch and yaw in the task, those rows are
the URDF angles of the tool (yaw: the heading of its x axis about world z), with their exact Jacobian rows.

Every shipped arm, random reachable masked targets (modular FK of random joint values), solved and checked by an
independent FK (the modular chain, not the DH table the solver uses)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from rmms_cli.arm import load_arm
from rmms_cli.ik import IKOptions, solve, solve_batch, steps
from rmms_cli.kinematics.jacobian import task_rows
from rmms_cli.modular.assembly import modular_fk
from tests.conftest import run_cli

REPO = Path(__file__).resolve().parents[2]
SHIPPED = sorted(p for p in (REPO / "configs").rglob("*") if p.suffix in (".yaml", ".hrdf") and "experiment" not in p.name)
SHIPPED += sorted((REPO / "benchmarks" / "arms").glob("*.yaml"))
MASKS = ("xyz+yaw", "xy+yaw", "xyz+pitch", "xyz+roll+yaw", "yaw", "z+pitch")


def _arm(path):
    try:
        return load_arm(str(path))
    except Exception as exc:  # noqa: BLE001 - a catalog file, not an assembly
        pytest.skip(f"{path.name} is not an arm: {exc}")


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_random_reachable_masked_targets_converge_on_every_shipped_arm(path):
    arm = _arm(path)
    dh = arm.dh
    rng = np.random.default_rng(17)
    lo, hi = steps.restart_window(dh.limits)
    for task in MASKS:
        rows = task_rows(task)
        if rows.size > dh.n_joints:
            continue
        Q = lo + (hi - lo) * rng.random((20, dh.n_joints))
        T = modular_fk(arm.chain, Q)
        T = T[np.hypot(T[:, 0, 0], T[:, 1, 0]) > 1e-3]  # roll and yaw are defined (not at gimbal lock)
        results = solve_batch(dh, T, None, IKOptions(task=task), backend="numpy")
        Qs = np.array([r.q for r in results])
        err = steps.task_error(modular_fk(arm.chain, Qs), T, rows, 1.0)
        pos = np.linalg.norm(err[:, rows < 3], axis=-1)
        rot = np.linalg.norm(err[:, rows >= 3], axis=-1)
        inside = np.all((Qs >= dh.limits[:, 0]) & (Qs <= dh.limits[:, 1]), axis=-1)
        ok = (pos <= 1e-6) & (rot <= 1e-6) & inside
        assert ok.all(), f"{path.name} {task}: {int((~ok).sum())} of {ok.size} masked targets not met"
        assert all(r.converged for r in results)


def test_the_issue_example_converges_with_xyz_yaw():
    """``--task xyz+yaw`` on cylindrical_rppr (whose yaw row is a function of the position rows: J has rank 3 of 4
    everywhere) meets a reachable target: no nudge off a singularity that is everywhere."""
    res = run_cli("ik", str(REPO / "configs" / "cylindrical_rppr.yaml"), "--target", "0.3637306696 0.21 0.4 90 70 120",
                  "--task", "xyz+yaw", "--method", "sr", "--json")
    assert res.exit_code == 0, res
    obj = json.loads(res.stdout)
    arm = load_arm(str(REPO / "configs" / "cylindrical_rppr.yaml"))
    from rmms_cli.spatial import se3

    target = se3.pose_from_xyz_rpy([0.3637306696, 0.21, 0.4], np.radians([90.0, 70.0, 120.0]))
    e = steps.task_error(modular_fk(arm.chain, np.array(obj["q"])), target, task_rows("xyz+yaw"), 1.0)
    assert np.abs(e).max() <= 1e-6


def test_singular_for_this_task_message():
    """A row that no joint moves (z of a planar arm): the failure says "singular for this task", not "outside"."""
    arm = load_arm(str(REPO / "configs" / "planar_3dof.yaml"))
    target = modular_fk(arm.chain, np.array([0.3, 0.2, 0.1]))
    target[2, 3] += 0.1  # off the plane
    result = solve(arm.dh, target, None, IKOptions(task="xz+yaw", restarts=2))
    assert not result.converged
    assert result.message.startswith("singular for this task: no joint of the arm moves the task row 'z'")
