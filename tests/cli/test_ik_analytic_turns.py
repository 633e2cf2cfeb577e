"""``rmms ik`` on arms whose joints turn more than once (issue 23): each branch once, its copies counted,
``--all-turns`` for every copy, ``--family-tol`` bounded; the batch path agrees.

The copies of a branch are counted here by brute force over each joint's window, the
solutions checked by the modular FK (:func:`tests.cli.test_cmd_ik_analytic.reaches`).
"""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

from rmms_cli.arm import load_arm
from tests.cli.test_cmd_ik_analytic import in_limits, reaches, target_of
from tests.conftest import CONFIGS, run_cli
from tests.support import random_q

UR5 = CONFIGS / "ur5.urdf"
CHAIN = ("--base", "base_link", "--tip", "tool0")
TWO_PI = 2.0 * math.pi


def copies_in(limits, q) -> int:
    """How many 2π copies of the joint vector q fit the limits (each joint counted by stepping through its window)."""
    total = 1
    for (lo, hi), v in zip(limits, q):
        v = math.remainder(v, TWO_PI)
        k = math.floor((lo - v) / TWO_PI)
        n = 0
        while v + k * TWO_PI <= hi + 1e-12:
            n += v + k * TWO_PI >= lo - 1e-12
            k += 1
        total *= n
    return total


def wide_urdf(tmp_path, turns: int):
    text = UR5.read_text(encoding="utf-8")
    limit = repr(turns * TWO_PI)
    text = re.sub(r'lower="[-0-9.e]+" upper="[-0-9.e]+"', f'lower="-{limit}" upper="{limit}"', text)
    path = tmp_path / f"ur5_{turns}_turns.urdf"
    path.write_text(text, encoding="utf-8")
    return path


def test_wide_limits_are_solved_by_default_and_their_copies_counted(tmp_path):
    """±30 turns a joint: 61 copies of most angles, 61⁶ ≈ 5e10 a branch (refused before, as 'more than 4096')."""
    path = wide_urdf(tmp_path, 30)
    arm = load_arm(str(path), urdf_base="base_link", urdf_tip="tool0")
    rng = np.random.default_rng(5)
    for _ in range(3):
        T, text = target_of(arm, random_q(arm.chain, None, rng, inner=0.01))
        res = run_cli("ik", path, *CHAIN, "--target-matrix", text, "--json")
        assert res.exit_code == 0, res
        obj = json.loads(res.stdout)
        assert obj["converged"] and obj["method"] == "analytic" and reaches(arm, obj["q"], T) and in_limits(arm, np.array(obj["q"]))
        assert obj["copies"] == copies_in(arm.chain.limits, obj["q"]) > 4096
        assert np.all(np.abs(np.array(obj["q"])) <= math.pi + 1e-9)  # the copy nearest to home
        every = json.loads(run_cli("ik", path, *CHAIN, "--target-matrix", text, "--all", "--json").stdout)
        inside = [s for s in every["solutions"] if s["in_limits"]]
        assert len(inside) == len({s["branch"] for s in inside}) <= 8
        assert all(s["copies"] == copies_in(arm.chain.limits, s["q"]) for s in inside)
    res = run_cli("ik", path, *CHAIN, "--target-matrix", text, "--all-turns")
    assert res.exit_code == 2 and "--all-turns" in res.stderr and len(res.stderr.strip().splitlines()) == 1


def test_batch_with_copies_beyond_int64_reports_every_exact_target_converged(tmp_path):
    """±2000 turns: about 4000⁶ ≈ 4e21 copies a branch, more than an int64 holds (the batch path wrapped round)."""
    path = wide_urdf(tmp_path, 2000)
    arm = load_arm(str(path), urdf_base="base_link", urdf_tip="tool0")
    Q = random_q(arm.chain, 20, np.random.default_rng(8), inner=0.001)
    rows = ["m00,m01,m02,m03,m10,m11,m12,m13,m20,m21,m22,m23,m30,m31,m32,m33"]
    targets = [target_of(arm, q) for q in Q]
    rows += [",".join(repr(float(v)) for v in T.ravel()) for T, _ in targets]
    csv = tmp_path / "targets.csv"
    csv.write_text("\n".join(rows) + "\n", encoding="utf-8")
    res = run_cli("ik", path, *CHAIN, "--targets", csv, "-o", tmp_path / "out.jsonl")
    assert res.exit_code == 0, res
    lines = [json.loads(line) for line in (tmp_path / "out.jsonl").read_text(encoding="utf-8").splitlines()]
    assert len(lines) == len(Q) and all(o["converged"] for o in lines)
    for o, (T, _) in zip(lines, targets):
        assert reaches(arm, o["q"], T) and in_limits(arm, np.array(o["q"]))


def test_all_turns_on_the_ur5_lists_every_copy_with_its_branch_count():
    arm = load_arm(str(UR5), urdf_base="base_link", urdf_tip="tool0")
    T, text = target_of(arm, np.radians([30.0, -60.0, 70.0, -100.0, 40.0, 10.0]))
    res = run_cli("ik", UR5, *CHAIN, "--target-matrix", text, "--all-turns", "--json")
    assert res.exit_code == 0, res
    obj = json.loads(res.stdout)
    sols = obj["solutions"]
    assert obj["all_turns"] and all(s["in_limits"] for s in sols)
    assert all(reaches(arm, s["q"], T) and in_limits(arm, np.array(s["q"])) for s in sols)
    assert len({tuple(np.round(s["q"], 9)) for s in sols}) == len(sols)
    for b in {s["branch"] for s in sols}:
        mine = [s for s in sols if s["branch"] == b]
        assert {s["copies"] for s in mine} == {len(mine)} == {copies_in(arm.chain.limits, mine[0]["q"])}
    distinct = json.loads(run_cli("ik", UR5, *CHAIN, "--target-matrix", text, "--all", "--json").stdout)["solutions"]
    assert sum(s["copies"] for s in distinct) == len(sols)
    table = run_cli("ik", UR5, *CHAIN, "--target-matrix", text, "--all")
    assert f"{len(sols)} in all (--all-turns lists them)" in table.stdout


def test_targets_with_all_turns_one_line_per_target_every_copy(tmp_path):
    csv = tmp_path / "t.csv"
    csv.write_text("x,y,z,roll,pitch,yaw\n0.4,0.2,0.3,180,0,0\n3,0,0.5,0,0,0\n", encoding="utf-8")
    res = run_cli("ik", UR5, *CHAIN, "--targets", csv, "--all-turns", "-o", tmp_path / "o.jsonl")
    assert res.exit_code == 3, res  # the second target is out of reach
    first, second = (json.loads(line) for line in (tmp_path / "o.jsonl").read_text(encoding="utf-8").splitlines())
    assert first["converged"] and len(first["solutions"]) == sum(1 for _ in first["solutions"]) > 8
    counts = {}
    for s in first["solutions"]:
        counts[s["branch"]] = counts.get(s["branch"], 0) + 1
    assert all(s["copies"] == counts[s["branch"]] for s in first["solutions"])
    assert not second["converged"] and second["solutions"] == []


@pytest.mark.parametrize(("args", "expected"), [
    (("--family-tol", "-1e-6"), "--family-tol: expected a tolerance from 0 to 0.001"),
    (("--family-tol", "0.5"), "--family-tol: expected a tolerance from 0 to 0.001"),
    (("--family-tol", "nan"), "--family-tol: expected a tolerance from 0 to 0.001"),
    (("--family-tol", "1e-6", "--method", "sr"), "--family-tol: goes with the closed form"),
    (("--all-turns", "--method", "pinv"), "--all: goes with the closed form"),
])
def test_closed_form_options_are_checked(args, expected):
    res = run_cli("ik", UR5, *CHAIN, "--target", "0.4 0.2 0.3 180 0 0", *args)
    assert res.exit_code == 2 and expected in res.stderr, res
    assert len(res.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("suffix", ["csv", "jsonl"])
def test_targets_lines_carry_the_branch_of_the_one_target_answer(tmp_path, suffix):
    """Each --targets line's branch (and polish steps) is the one-target answer's; -1 where no solution is reached."""
    import csv as csv_module

    arm = load_arm(str(UR5), urdf_base="base_link", urdf_tip="tool0")
    Q = random_q(arm.chain, 6, np.random.default_rng(12))
    rows = ["m00,m01,m02,m03,m10,m11,m12,m13,m20,m21,m22,m23,m30,m31,m32,m33"]
    texts = [target_of(arm, q)[1] for q in Q] + ["1 0 0 3 0 1 0 0 0 0 1 0.5 0 0 0 1"]  # the last out of reach
    rows += [t.replace(" ", ",") for t in texts]
    src = tmp_path / "targets.csv"
    src.write_text("\n".join(rows) + "\n", encoding="utf-8")
    out = tmp_path / f"out.{suffix}"
    res = run_cli("ik", UR5, *CHAIN, "--targets", src, "-o", out)
    assert res.exit_code == 3, res
    if suffix == "csv":
        with out.open(encoding="utf-8") as fh:
            lines = [{"branch": int(r["branch"]), "polished": int(r["polished"]), "converged": r["converged"] == "true"}
                     for r in csv_module.DictReader(fh)]
    else:
        lines = [json.loads(line) for line in out.read_text(encoding="utf-8").splitlines()]
    assert len(lines) == len(texts)
    for line, text in zip(lines, texts):
        one = json.loads(run_cli("ik", UR5, *CHAIN, "--target-matrix", text, "--json").stdout)
        if one["converged"]:
            assert line["converged"] and (line["branch"], line["polished"]) == (one["branch"], one["polished"])
        else:
            assert not line["converged"] and line["branch"] == -1
