"""``rmms dh`` names the IK method of each arm (issue 23): its JSON key ``ik`` says what ``rmms ik`` then does.

The oracle is ``rmms ik`` itself on a reachable target (the ``method`` of its answer), and for an
arm only near its family the family of the exact arm and the Newton steps of the polish.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from rmms_cli.arm import load_arm
from tests.cli.test_cmd_ik_analytic import reaches, target_of
from tests.conftest import CONFIGS, DATA, REPO, run_cli

ARMS = [
    (CONFIGS / "rmms_6dof.yaml", ()),
    (CONFIGS / "ur5.urdf", ("--base", "base_link", "--tip", "tool0")),
    (CONFIGS / "rmms_7dof.yaml", ()),
    (CONFIGS / "fig3_3dof.yaml", ()),
    (DATA / "stanford_arm.yaml", ()),
    (REPO / "benchmarks" / "arms" / "panda.yaml", ()),
]


def dh_ik(path, chain=()):
    res = run_cli("dh", path, *chain, "--json")
    assert res.exit_code == 0, res
    obj = json.loads(res.stdout)
    assert set(obj["ik"]) == {"method", "family", "near", "lockable", "all_solutions"} and obj["ik"]["family"] == obj["analytic"]
    return obj["ik"]


@pytest.mark.parametrize(("path", "chain"), ARMS, ids=lambda v: getattr(v, "stem", "") or "-")
def test_the_named_method_is_what_ik_uses(path, chain):
    ik = dh_ik(path, chain)
    arm = load_arm(str(path), **({"urdf_base": chain[1], "urdf_tip": chain[3]} if chain else {}))
    lo, hi = arm.chain.limits[:, 0], arm.chain.limits[:, 1]
    q = np.where(np.isfinite(lo) & np.isfinite(hi), 0.5 * (lo + hi) + 0.1 * (hi - lo), 0.3)  # inside the limits
    _, text = target_of(arm, q)
    task = () if arm.n >= 6 else ("--task", "position")
    res = run_cli("ik", path, *chain, "--target-matrix", text, *task, "--json")
    used = json.loads(res.stdout)["method"]
    assert used == ("analytic" if ik["method"] == "analytic" else "sr")
    if ik["method"] == "analytic with --fix":
        assert ik["lockable"]
        for j in ik["lockable"]:
            fixed = run_cli("ik", path, *chain, "--target-matrix", text, "--fix", f"{j}={float(np.degrees(q[j - 1]))!r}", "--json")
            assert fixed.exit_code == 0 and json.loads(fixed.stdout)["method"] == "analytic"
    else:
        assert ik["lockable"] == []


def test_an_arm_near_its_family_is_named_with_how_near(tmp_path):
    """The UR5 with its elbow axis turned by 3e-7 rad: no longer exactly in its family, solved on the nearest exact arm."""
    text = (CONFIGS / "ur5.urdf").read_text(encoding="utf-8")
    old = '<origin xyz="0.0 -0.1197 0.425" rpy="0.0 0.0 0.0"/>'
    assert old in text
    path = tmp_path / "ur5_calibrated.urdf"
    path.write_text(text.replace(old, '<origin xyz="0.0 -0.1197 0.425" rpy="3e-7 0.0 0.0"/>'), encoding="utf-8")
    chain = ("--base", "base_link", "--tip", "tool0")
    ik = dh_ik(path, chain)
    assert ik["method"] == "analytic" and ik["family"] == "parallel_234+intersecting_56" and 1e-8 < ik["near"] < 1e-6
    assert "within" in run_cli("dh", path, *chain).stdout
    arm = load_arm(str(path), urdf_base="base_link", urdf_tip="tool0")
    T, target = target_of(arm, np.array([0.3, -0.8, 1.1, -0.7, 0.9, 0.2]))
    obj = json.loads(run_cli("ik", path, *chain, "--target-matrix", target, "--json").stdout)
    assert obj["method"] == "analytic" and obj["converged"] and obj["polished"] >= 1 and reaches(arm, obj["q"], T)
    exact = run_cli("ik", path, *chain, "--target-matrix", target, "--family-tol", "0", "--json")
    assert json.loads(exact.stdout)["method"] == "sr"  # exact families only: the numeric solver
