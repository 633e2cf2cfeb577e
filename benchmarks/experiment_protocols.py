"""The readings of the paper's Table 1 protocol that were tried, with ω_f under pinv and sr (docs/experiments.md).

For each reading of :data:`rmms_cli.experiments.protocols.READINGS` (point-to-point solves, one
Newton step per path point, goals past the reach, μ = 1, a larger λ0, and two combinations) and
each shipped Table 1 config (configs/experiment_planar_3dof.yaml, experiment_6dof.yaml,
experiment_7dof.yaml), one run of :func:`rmms_cli.experiments.protocols.run_reading`: the path
to the pose of the config's singular configuration (``--fraction``, default the whole way), once
with pinv and once with sr. Prints the date, the machine and the load, then one Markdown table:
ω_f pinv / sr per arm (the paper's Table 1 quantity: ω of the scaled arm after the last path
point), the path points reached within ε where some were not, sr's largest λ, and whether Table 1's ordering
(ω_f pinv < ω_f sr < ω_i) appears on each arm. The numbers do not depend on the machine's speed;
``tests/experiments/test_protocols.py`` checks that the table in docs/experiments.md is this output.

    python benchmarks/experiment_protocols.py
"""

from __future__ import annotations

import platform
import subprocess
from datetime import datetime, timezone
from pathlib import Path

from machine import load, machine  # benchmarks/machine.py

from rmms_cli.arm import load_arm
from rmms_cli.experiments.protocols import READINGS, run_reading
from rmms_cli.experiments.singularity import parse_experiment

REPO = Path(__file__).resolve().parent.parent
ARMS = (("planar 3-DOF", "experiment_planar_3dof"), ("6-DOF", "experiment_6dof"), ("7-DOF", "experiment_7dof"))
#: The paper's Table 1 (ω_f under pinv, under sr), printed in the first row.
PAPER = {"planar 3-DOF": (6.2e-3, 8.4e-3), "6-DOF": (1.1e-7, 1.9e-6), "7-DOF": (3.5e-5, 1.1e-4)}


def fmt(x: float, digits: int = 3) -> str:
    """``digits`` significant digits in the paper's style: ``fmt(6.2e-3, 2) == "6.2E-3"``."""
    mantissa, exponent = f"{x:.{digits - 1}E}".split("E")
    return f"{mantissa}E{int(exponent)}"


def table() -> list[str]:
    """The Markdown table, one string per line."""
    specs = []
    for label, name in ARMS:
        arm = load_arm(str(REPO / "configs" / f"{name}.yaml"))
        specs.append((label, arm, parse_experiment(arm.assembly.metadata["experiment"], arm.dh, name)))
    results = [[run_reading(arm.dh, spec, r) for _, arm, spec in specs] for r in READINGS]
    head = [f"{label} (ω_i {fmt(res['omega_i'], 2)}): ω_f pinv / sr" for (label, _, _), res in zip(specs, results[0])]
    lines = ["| reading | options | " + " | ".join(head) + " | sr's largest λ | Table 1 ordering (3-DOF, 6-DOF, 7-DOF) |",
             "|---|---|" + "---|" * len(specs) + "---|---|",
             "| the paper's Table 1 | | " + " | ".join(f"{fmt(PAPER[label][0], 2)} / {fmt(PAPER[label][1], 2)}" for label, _, _ in specs) + " | | yes, yes, yes |"]
    for reading, row in zip(READINGS, results):
        cells = []
        for res in row:
            cell = f"{fmt(res['omega_f']['pinv'])} / {fmt(res['omega_f']['sr'])}"
            if min(res["reached"].values()) < res["points"]:
                cell += f" ({res['reached']['pinv']}/{res['points']}, {res['reached']['sr']}/{res['points']} reached)"
            cells.append(cell)
        options = f"`{reading.options}`" if reading.options else ""
        name = f"({reading.key}) {reading.name}" if reading.key else reading.name
        lines.append(f"| {name} | {options} | " + " | ".join(cells) + " | "
                     + ", ".join(fmt(res["max_lambda"], 2) if res["max_lambda"] else "0" for res in row) + " | " + ", ".join(res["ordering"] for res in row) + " |")
    return lines


def main() -> None:
    commit = subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    print(f"{datetime.now(timezone.utc):%Y-%m-%d %H:%M} UTC, {machine()}, load {load()}, Python {platform.python_version()}, commit {commit or 'n/a'}")
    print()
    print("\n".join(table()))


if __name__ == "__main__":
    main()
