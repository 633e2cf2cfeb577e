"""``rmms ik --targets FILE``: the file is read once per run and each target's rigidity is screened once.

The run is counted from outside: every ``open`` of the targets file, every matrix that goes
through the rigidity screen (:func:`rmms_cli.spatial.se3.rigid_defects`) and every call of the
orthonormality test (:func:`rmms_cli.spatial.se3.orthonormal`, the closed form's test for a
projection), for the numeric and the closed-form solvers and both input formats.
"""

from __future__ import annotations

import builtins
import json
import os
from pathlib import Path

import numpy as np
import pytest

from rmms_cli.arm import load_arm
from rmms_cli.kinematics.fk import fk
from rmms_cli.spatial import se3
from tests.conftest import CONFIGS, run_cli

ARM6 = CONFIGS / "rmms_6dof.yaml"
ROWS = 7


def _targets(tmp_path: Path, matrix: bool) -> Path:
    arm = load_arm(str(ARM6))
    rng = np.random.default_rng(11)
    T = fk(arm.dh, rng.uniform(arm.chain.limits[:, 0], arm.chain.limits[:, 1], (ROWS, arm.n)))
    if matrix:
        lines = [",".join(f"m{i}{j}" for i in range(4) for j in range(4))] + [",".join(repr(float(v)) for v in t.ravel()) for t in T]
    else:
        rpy = np.degrees(se3.matrix_to_rpy(T[:, :3, :3]))
        lines = ["x,y,z,roll,pitch,yaw"] + [",".join(repr(float(v)) for v in (*t[:3, 3], *a)) for t, a in zip(T, rpy)]
    path = tmp_path / ("matrices.csv" if matrix else "poses.csv")
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize("matrix", [False, True], ids=["pose rows", "matrix rows"])
@pytest.mark.parametrize("method", ["analytic", "sr"])
def test_one_read_and_one_screen_per_target(tmp_path: Path, monkeypatch, matrix: bool, method: str) -> None:
    path = _targets(tmp_path, matrix)
    opened: list[str] = []
    screened: list[int] = []
    orthonormal_calls: list[int] = []
    real_open, real_os_open, real_screen, real_orthonormal = builtins.open, os.open, se3.rigid_defects, se3.orthonormal

    def counting_open(file, *args, **kwargs):
        if str(file) == str(path):
            opened.append(str(file))
        return real_open(file, *args, **kwargs)

    def counting_os_open(file, *args, **kwargs):  # the inputs' one opener (process.files.open_input) uses os.open
        if str(file) == str(path):
            opened.append(str(file))
        return real_os_open(file, *args, **kwargs)

    def counting_screen(T, *args, **kwargs):
        screened.append(int(np.prod(np.shape(T)[:-2], dtype=int)))
        return real_screen(T, *args, **kwargs)

    def counting_orthonormal(R, *args, **kwargs):
        orthonormal_calls.append(1)
        return real_orthonormal(R, *args, **kwargs)

    monkeypatch.setattr(builtins, "open", counting_open)
    monkeypatch.setattr(os, "open", counting_os_open)
    monkeypatch.setattr(se3, "rigid_defects", counting_screen)
    monkeypatch.setattr(se3, "orthonormal", counting_orthonormal)
    out = tmp_path / "out.jsonl"
    result = run_cli("ik", ARM6, "--targets", path, "-o", out, "--method", method)
    monkeypatch.undo()
    assert result.exit_code == 0, result
    lines = [json.loads(line) for line in out.read_text().splitlines()]
    assert len(lines) == ROWS and all(r["converged"] and r["method"] == method for r in lines)
    assert len(opened) == 1, opened
    assert sum(screened) == (ROWS if matrix else 0), screened  # pose rows are rigid by construction
    assert not orthonormal_calls
