"""Tiny search problems for the tests: a search file over the RMMS catalog, with targets planted by FK."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from rmms_cli.batch.jobs import MATRIX_COLUMNS
from rmms_cli.modular.assembly import modular_fk
from tests.conftest import CATALOG
from tests.support import random_q

#: A small space: three joint types, one link, two twists; 3 joints, at most 4 modules.
SPACE: dict[str, Any] = {
    "joints": [3, 3],
    "max_modules": 4,
    "modules": ["pivot_c", "link_200", "wrist_roll", "roll_a"],
    "sigmas": [0, 90],
}


def write_targets(path: Path, T: np.ndarray) -> Path:
    """A targets CSV with the 16 matrix columns (exact, no Euler angles)."""
    lines = [",".join(MATRIX_COLUMNS)] + [",".join(repr(float(v)) for v in M.ravel()) for M in T]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def write_search(
    directory: Path,
    targets: np.ndarray,
    *,
    space: dict | None = None,
    task: str = "position",
    objective: Sequence[str] = ("reach", "manipulability", "modules"),
    ik: dict | None = None,
    tool: str | None = None,
    name: str = "tiny",
    torque: bool | None = None,
) -> Path:
    """A search file in ``directory`` over the RMMS catalog with these target poses."""
    write_targets(directory / "targets.csv", targets)
    doc: dict[str, Any] = {
        "name": name,
        "catalog": str(CATALOG),
        "task": {"targets": "targets.csv", "task": task},
        "space": dict(SPACE if space is None else space),
        "objective": list(objective),
        "ik": ik if ik is not None else {"restarts": 10},
    }
    if tool is not None:
        doc["tool"] = tool
    if torque is not None:
        doc["task"]["torque"] = torque
    path = directory / "search.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
    return path


def planted_targets(chain, rng: np.random.Generator, n: int) -> np.ndarray:
    """FK (modular, the ground truth) of ``n`` random q of ``chain``: (n, 4, 4)."""
    return modular_fk(chain, random_q(chain, n, rng, inner=0.8))
