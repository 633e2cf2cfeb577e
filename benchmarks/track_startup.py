"""Start-up of `rmms track` with the compiled loop (its default, ``--loop auto``) and with the numpy loop.

Two measurements, each a fresh process of ``python -m rmms_cli track`` on rmms_7dof:

1. **The first compile.** ``rmms track --warm-up`` with ``NUMBA_CACHE_DIR`` set to an empty temporary directory:
   numba compiles the tracking loop and writes its cache there. CPU time (user + system) and wall time of the
   process (``os.wait4``), COLD rounds, each with a directory of its own.
2. **A later process.** With that cache in place, ``rmms track`` on a short line (11 sub-steps after the first
   point: start-up dominates) with ``--loop numba`` (the loop loaded from numba's cache) and ``--loop numpy``,
   ROUNDS alternating rounds; the medians of CPU and wall time per process. The difference is what loading the
   compiled loop costs a process; every run must say nothing about compiling.

    python benchmarks/track_startup.py [--cold 1] [--rounds 7]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

from machine import load, machine  # benchmarks/machine.py

REPO = Path(__file__).resolve().parent.parent
CONFIG = REPO / "configs" / "rmms_7dof.yaml"
LINE = ["--line", "0.5 0 0.4 180 0 0", "0.5 0.05 0.4 180 0 0"]


def _timed(args: list[str], env: dict[str, str]) -> tuple[float, float, str]:
    """(CPU s, wall s, stderr) of one process of ``python -m rmms_cli ARGS``; it must exit 0."""
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "rmms_cli", *args], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True, env=env, cwd=REPO)
    assert proc.stderr is not None
    err = proc.stderr.read()
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise SystemExit(f"rmms {' '.join(args)} failed ({proc.returncode}): {err}")
    return usage.ru_utime + usage.ru_stime, wall, err


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cold", type=int, default=1, help="first compiles to time (each in an empty cache)")
    parser.add_argument("--rounds", type=int, default=7, help="alternating rounds of the later processes")
    opts = parser.parse_args()
    env = {k: v for k, v in os.environ.items() if k != "RMMS_IK_BACKEND"}
    print(f"benchmarks/track_startup.py, {datetime.now(timezone.utc):%Y-%m-%d %H:%M} UTC, {machine()}, "
          f"Python {sys.version.split()[0]}")
    print(f"load average (1, 5, 15 min) before {load()}")
    with tempfile.TemporaryDirectory(prefix="rmms-track-startup-") as tmp:
        cache_env = {**env, "NUMBA_CACHE_DIR": str(Path(tmp) / "warm")}
        for k in range(opts.cold):
            cold_env = {**env, "NUMBA_CACHE_DIR": str(Path(tmp) / f"cold{k}")}
            cpu, wall, err = _timed(["track", "--warm-up"], cold_env)
            assert "compiling the tracking loop" in err, err
            print(f"first compile (rmms track --warm-up, empty cache): CPU {cpu:6.1f} s, wall {wall:6.1f} s")
        _timed(["track", "--warm-up"], cache_env)
        runs: dict[str, list[tuple[float, float]]] = {"numba": [], "numpy": []}
        for _ in range(opts.rounds):
            for loop in runs:
                cpu, wall, err = _timed(["track", str(CONFIG), *LINE, "--loop", loop], cache_env)
                assert "compiling" not in err, err
                runs[loop].append((cpu, wall))
    for loop, values in runs.items():
        cpu = statistics.median(v[0] for v in values)
        wall = statistics.median(v[1] for v in values)
        print(f"a later process, --loop {loop:5s} (11 sub-steps): CPU {cpu:5.2f} s, wall {wall:5.2f} s "
              f"(median of {len(values)})")
    print(f"load average (1, 5, 15 min) after {load()}")


if __name__ == "__main__":
    main()
