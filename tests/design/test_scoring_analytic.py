"""``rmms search`` scoring: an arm whose DH table decomposes is scored in closed form (issue 14).

The rmms_6dof sequence as a one-arm search space, with targets made by the modular FK of random q
inside the limits (all reachable): the closed form solves every one, each answer passes the
search's own independent check, and the arm is counted as analytic. With a position-only task, or
an arm without a closed form, the numeric solver runs as before.
"""

from __future__ import annotations

import numpy as np
import pytest

from rmms_cli.design.scoring import SCORED, score_arm
from rmms_cli.design.space import load_search
from rmms_cli.formats.load import load_assembly
from rmms_cli.modular.assembly import modular_fk
from rmms_cli.spatial import se3
from tests.conftest import CATALOG, CONFIGS

SEQUENCE = ["roll_base", "pivot_a", "link_400", "pivot_a", "link_300", "wrist_roll", "wrist_pitch", "wrist_roll"]
SIGMAS = [0, 0, 0, 180, 0, 0, 0, 0]  # the sigma of each stage of configs/rmms_6dof.yaml


def _problem(tmp_path, task: str, count: int = 24):
    asm = load_assembly(CONFIGS / "rmms_6dof.yaml")
    chain = asm.chain()
    rng = np.random.default_rng(3)
    Q = rng.uniform(chain.limits[:, 0], chain.limits[:, 1], (count, 6))
    T = modular_fk(chain, Q)
    rows = ["x,y,z,roll,pitch,yaw"]
    for t in T:
        rows.append(",".join(repr(float(v)) for v in (*t[:3, 3], *np.degrees(se3.matrix_to_rpy(t[:3, :3])))))
    (tmp_path / "targets.csv").write_text("\n".join(rows) + "\n")
    modules = sorted(set(SEQUENCE), key=SEQUENCE.index)
    (tmp_path / "search.yaml").write_text(
        f"name: one_arm\ncatalog: {CATALOG}\ntool: \"Trans(0, 0, 0.08)\"\n"
        f"task:\n  targets: targets.csv\n  task: {task}\n"
        f"space:\n  joints: [6, 6]\n  max_modules: 8\n  modules: [{', '.join(modules)}]\n  first: [roll_base]\n  sigmas: [0, 180]\n"
        "objective: [reach, manipulability, modules]\nik:\n  restarts: 5\n"
    )
    problem = load_search(tmp_path / "search.yaml")
    space = problem.space
    names = [o.module.name for o in space.options]
    code = tuple(space.element(names.index(m), [0, 180].index(s)) for m, s in zip(SEQUENCE, SIGMAS))
    assert np.abs(problem.space.assembly(code, problem.base, problem.tool).chain().segments - chain.segments).max() < 1e-12
    return problem, code


def test_a_decomposable_arm_is_scored_in_closed_form(tmp_path):
    problem, code = _problem(tmp_path, "full")
    res = score_arm(problem, 0, code, None)
    assert res.status == SCORED and res.ik == "analytic"
    assert res.failed_check == 0
    assert res.reach == 1.0  # every target is reachable (made by FK inside the limits) and the closed form finds it
    assert res.manipulability > 0.0 and 0.0 <= res.margin <= 1.0


def test_position_task_stays_numeric(tmp_path):
    problem, code = _problem(tmp_path, "position", count=6)
    res = score_arm(problem, 0, code, None)
    assert res.status == SCORED and res.ik == "numeric"
    assert res.reach == pytest.approx(1.0)
