"""Round-trip latency per pose of `rmms track ARM --follow -` through a pipe, numpy and compiled loops.

A controller's way in: a program writes one target pose on the command's stdin, waits for its
one-line answer on stdout, then writes the next. This script is that program. The arm is
rmms_7dof from q0 = 0 30 0 60 0 45 0 (deg); the poses go round a circle of radius 5 cm in the
plane x = const in front of the tool, 1 mm apart (one sub-step each, as at a control tick), and
back, POSES poses after the first. The first pose (an ``ik.solve`` with restarts, getting onto
the path, and the numba loop loading) is not counted.

For each loop (``RMMS_IK_BACKEND=numpy``, and ``auto``: the compiled loop when numba is installed)
ROUNDS rounds alternate; a round is one process. Latency is wall clock from writing a pose to
having read its answer (``time.perf_counter``); the medians and the 90th percentiles are over
every pose of every round. Beside it, the CPU time of the rmms process per pose (its utime +
stime from /proc, over the counted poses), and the load average before and after. Every
answer's status must be ``ok``.

    python benchmarks/track_follow.py
"""

from __future__ import annotations

import json
import math
import os
import platform
import statistics
import subprocess
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
from machine import load, machine  # benchmarks/machine.py

from rmms_cli.arm import load_arm
from rmms_cli.kinematics.fk import fk
from rmms_cli.spatial import se3

REPO = Path(__file__).resolve().parent.parent
CONFIG = REPO / "configs" / "rmms_7dof.yaml"
Q0_DEG = "0 30 0 60 0 45 0"
POSES = 600
ROUNDS = 3
RADIUS = 0.05
STEP = 0.001


def _cpu_seconds(pid: int) -> float:
    """utime + stime of a process (s), from /proc/PID/stat; NaN where there is no /proc."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return math.nan
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _poses() -> list[str]:
    """The pose lines: the start, then round the circle and back, STEP apart (x y z roll pitch yaw, m and deg)."""
    arm = load_arm(str(CONFIG))
    T0 = fk(arm.dh, np.radians([float(v) for v in Q0_DEG.split()]))
    rpy = np.degrees(se3.matrix_to_rpy(T0[:3, :3]))
    centre = T0[:3, 3] - [0.0, RADIUS, 0.0]
    count = int(round(2 * math.pi * RADIUS / STEP))
    angles = [math.pi / 2 + 2 * math.pi * k / count for k in range(count + 1)]
    out: list[str] = []
    while len(out) < POSES + 1:
        for a in angles + angles[::-1]:
            p = centre + RADIUS * np.array([0.0, math.cos(a), math.sin(a)])
            out.append(",".join(f"{v:.12g}" for v in [*p, *rpy]))
    return out[: POSES + 1]


def _round(lines: list[str], backend: str) -> tuple[list[float], float, list[int], str]:
    """(latency per counted pose (s), CPU s of rmms over them, sub-steps per pose, the loop's line on stderr)."""
    proc = subprocess.Popen([sys.executable, "-m", "rmms_cli", "track", str(CONFIG), "--q0", Q0_DEG, "--follow", "-"],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, bufsize=1,
                            env={**os.environ, "RMMS_IK_BACKEND": backend})
    assert proc.stdin is not None and proc.stdout is not None and proc.stderr is not None
    proc.stdin.write("x,y,z,roll,pitch,yaw\n")
    latencies: list[float] = []
    substeps: list[int] = []
    cpu0 = math.nan
    for k, line in enumerate(lines):
        start = time.perf_counter()
        proc.stdin.write(line + "\n")
        proc.stdin.flush()
        answer = json.loads(proc.stdout.readline())
        elapsed = time.perf_counter() - start
        assert answer["status"] == "ok", answer
        if k == 0:
            cpu0 = _cpu_seconds(proc.pid)
            continue
        latencies.append(elapsed)
        substeps.append(answer["substeps"])
    cpu = _cpu_seconds(proc.pid) - cpu0
    proc.stdin.close()
    proc.wait(60)
    summary = proc.stderr.read().strip().splitlines()[-1]
    return latencies, cpu, substeps, summary


def main() -> None:
    import numpy

    now = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    print(f"benchmarks/track_follow.py, {now}, {machine()}, Python {platform.python_version()}, numpy {numpy.__version__}")
    before = load()
    lines = _poses()
    latency: dict[str, list[float]] = {"numpy": [], "auto": []}
    cpu_per_pose: dict[str, list[float]] = {"numpy": [], "auto": []}
    substeps: dict[str, list[int]] = {"numpy": [], "auto": []}
    summaries: dict[str, str] = {}
    for _ in range(ROUNDS):
        for backend in latency:
            lat, cpu, subs, summaries[backend] = _round(lines, backend)
            latency[backend].extend(lat)
            cpu_per_pose[backend].append(cpu / len(lat))
            substeps[backend].extend(subs)
    print(f"load average (1, 5, 15 min) before {before}, after {load()}")
    print(f"rmms_7dof, rmms track --follow - through a pipe: {POSES} poses {STEP * 1e3:g} mm apart after the first, "
          f"{ROUNDS} rounds per loop, alternating")
    print(f"{'loop':<38}{'median':>12}{'90th pct':>12}{'rate':>10}{'rmms CPU/pose':>16}{'sub-steps':>11}")
    for backend, lat in latency.items():
        engine = "compiled" if "numba loop" in summaries[backend] else "numpy"
        med = statistics.median(lat)
        p90 = float(np.percentile(lat, 90))
        cpu = statistics.median(cpu_per_pose[backend])
        name = f"RMMS_IK_BACKEND={backend} ({engine} loop)"
        print(f"{name:<38}{med * 1e6:>9.0f} µs{p90 * 1e6:>9.0f} µs{1 / med:>7.0f} Hz{cpu * 1e6:>13.0f} µs"
              f"{statistics.median(substeps[backend]):>11g}")


if __name__ == "__main__":
    main()
