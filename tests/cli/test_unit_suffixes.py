"""Every unit suffix the docs name is read (issue 20): angles in deg or rad, lengths in m, cm or mm.

docs/batch.md and docs/tracking.md name ``x_mm``; before, the reader knew only ``_m``, ``_deg`` and
``_rad``. The same poses and joint values written in other units read to the same SI numbers.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from rmms_cli.arm import load_arm
from rmms_cli.batch.inputs import QUANTITY_UNITS, UNIT_FACTORS
from rmms_cli.batch.jobs import read_targets
from rmms_cli.kinematics.fk import fk
from tests.conftest import run_cli
from tests.support import random_q

REPO = Path(__file__).resolve().parents[2]
PRISMATIC = REPO / "configs" / "cylindrical_rppr.yaml"
LENGTH = {"m": 1.0, "cm": 0.01, "mm": 0.001}  # the definitions of the units, not the reader's table


def _write(path: Path, header: list[str], rows: np.ndarray) -> Path:
    path.write_text(",".join(header) + "\n" + "\n".join(",".join(repr(float(v)) for v in r) for r in rows) + "\n")
    return path


@pytest.mark.parametrize("xu, yu, zu", [("mm", "cm", "m"), ("cm", "mm", "mm"), ("m", "m", "cm")])
def test_pose_columns_in_any_length_unit_read_the_same(tmp_path: Path, xu: str, yu: str, zu: str) -> None:
    rng = np.random.default_rng(7)
    xyz = rng.uniform(-0.8, 0.8, (6, 3))
    rpy = rng.uniform(-170, 170, (6, 3))
    ref = _write(tmp_path / "m.csv", ["x", "y", "z", "roll", "pitch", "yaw"], np.hstack([xyz, rpy]))
    scaled = xyz / np.array([LENGTH[xu], LENGTH[yu], LENGTH[zu]])
    other = _write(tmp_path / "u.csv", [f"x_{xu}", f"y_{yu}", f"z_{zu}", "roll_rad", "pitch_deg", "yaw_rad"],
                   np.hstack([scaled, np.radians(rpy[:, :1]), rpy[:, 1:2], np.radians(rpy[:, 2:])]))
    _, a = read_targets(str(ref))
    _, b = read_targets(str(other))
    Ta = np.array([T for _, T, _ in a])
    Tb = np.array([T for _, T, _ in b])
    np.testing.assert_allclose(Tb, Ta, atol=1e-12)


def test_a_prismatic_joint_in_mm_is_the_same_fk(tmp_path: Path) -> None:
    arm = load_arm(str(PRISMATIC))
    Q = random_q(arm, 5, seed=3, inner=0.9)
    names, rows = [], Q.copy()
    for j, prismatic in enumerate(arm.dh.prismatic):
        if prismatic:
            names.append(f"q{j + 1}_mm")
            rows[:, j] = Q[:, j] * 1000.0
        else:
            names.append(f"q{j + 1}_rad")
    assert any(n.endswith("_mm") for n in names)  # the arm has a prismatic joint
    res = run_cli("fk", PRISMATIC, "--q-file", _write(tmp_path / "q.csv", names, rows))
    assert res.exit_code == 0, res
    np.testing.assert_allclose([json.loads(line)["T"] for line in res.stdout.splitlines()], fk(arm.dh, Q), atol=1e-12)


def test_every_suffix_the_docs_name_is_a_unit_of_the_reader() -> None:
    docs = "".join((REPO / "docs" / page).read_text(encoding="utf-8") for page in ("batch.md", "tracking.md"))
    named = set(re.findall(r"`[a-z]+\d*_([a-z]+)`", docs)) & {"m", "cm", "mm", "km", "um", "deg", "rad", "in", "ft"}
    assert {"mm", "m", "rad", "deg"} <= named  # the scan sees the names
    known = {u for units in QUANTITY_UNITS.values() for u in units}
    assert named <= known, named - known
    for unit in known & LENGTH.keys():
        assert math.isclose(UNIT_FACTORS[unit], LENGTH[unit])
