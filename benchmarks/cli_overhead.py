"""What the ``rmms`` command line costs on top of the library: start-up, and per target of a batch.

    python benchmarks/cli_overhead.py            # full run (a few minutes)
    python benchmarks/cli_overhead.py --quick    # fewer repeats and targets

Measured in one run, on one machine, medians of ``--repeat`` fresh processes:

* Start-up: wall time of ``python -c pass`` (the interpreter alone), ``python
  -c "import rmms_cli"``, ``rmms --version`` and ``rmms dh configs/rmms_6dof.yaml``.
* Per target of ``rmms ik --targets`` (issue 14: "the CLI costs more than the
  solve"): the same random reachable targets (FK of random q inside the
  limits, written as ``m00..m33`` CSV) through the command line (``-o
  FILE.jsonl``) and through the library in this process (``solve_batch`` for
  the numeric method, ``rmms_cli.ik.solve_all`` for the closed form; CPU time
  of the process, which a loaded machine does not stretch), on the
  Panda of ``benchmarks/arms`` (7 joints: numeric, ``--method sr``) and on
  ``configs/rmms_6dof.yaml`` (closed form, ``--method analytic``). The
  overhead per target is (CLI CPU time - ``rmms --version`` CPU time -
  library time) / targets; the ratio overhead / library is what issue 14 asks
  to bring under 1/4.
* ``--resume`` (issue 10, point 17): ``rmms fk --q-file`` of N rows, fresh,
  against ``--resume`` on its finished output (which only checks the N kept
  rows: key and input digest per line).

Nothing is written outside a temporary directory.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from machine import cpu_model

REPO = Path(__file__).resolve().parents[1]
RMMS = [sys.executable, "-m", "rmms_cli.cli"]
ARM6 = REPO / "configs" / "rmms_6dof.yaml"
PANDA = REPO / "benchmarks" / "arms" / "panda.yaml"


#: CPU seconds (user + system) of the last measured command, median; reported next to wall time because a
#: loaded machine stretches wall time but not CPU time.
CPU: dict[str, float] = {}


def _wall(cmd: list[str], repeat: int, env: dict | None = None) -> float:
    """Median wall time (s) of ``repeat`` fresh processes (each must exit 0 or 3); CPU time in :data:`CPU`."""
    times, cpu = [], []
    for _ in range(repeat):
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env)
        err = proc.stderr.read()
        _, status, usage = os.wait4(proc.pid, 0)
        times.append(time.perf_counter() - t0)
        cpu.append(usage.ru_utime + usage.ru_stime)
        proc.returncode = os.waitstatus_to_exitcode(status)
        if proc.returncode not in (0, 3):
            raise SystemExit(f"{' '.join(map(str, cmd))} failed ({proc.returncode}): {err.decode()[-500:]}")
    CPU["last"] = statistics.median(cpu)
    return statistics.median(times)


def _median_call(fn, repeat: int) -> float:
    """Median CPU time (s) of this process for ``fn()`` (like the CPU time of the CLI processes)."""
    times = []
    for _ in range(repeat):
        t0 = time.process_time()
        fn()
        times.append(time.process_time() - t0)
    return statistics.median(times)


def _targets(arm, count: int, seed: int) -> np.ndarray:
    from rmms_cli.kinematics.fk import fk

    rng = np.random.default_rng(seed)
    lo, hi = arm.chain.limits[:, 0], arm.chain.limits[:, 1]
    lo = np.where(np.isfinite(lo), lo, -np.pi)
    hi = np.where(np.isfinite(hi), hi, np.pi)
    return fk(arm.dh, rng.uniform(0.9 * lo, 0.9 * hi, size=(count, arm.n)))


def _write_matrix_csv(path: Path, T: np.ndarray) -> None:
    names = [f"m{i}{j}" for i in range(4) for j in range(4)]
    with open(path, "w") as fh:
        fh.write(",".join(names) + "\n")
        for t in T:
            fh.write(",".join(repr(float(v)) for v in t.ravel()) + "\n")


def startup(repeat: int) -> dict[str, tuple[float, float]]:
    """(wall, CPU) seconds of each start-up command."""
    out = {}
    for label, cmd in (
        ("python -c pass", [sys.executable, "-c", "pass"]),
        ('python -c "import rmms_cli"', [sys.executable, "-c", "import rmms_cli"]),
        ("rmms --version", [*RMMS, "--version"]),
        ("rmms dh configs/rmms_6dof.yaml", [*RMMS, "dh", str(ARM6)]),
    ):
        wall = _wall(cmd, repeat)
        out[label] = (wall, CPU["last"])
    return out


def per_target(tmp: Path, sizes: list[int], repeat: int, base: float) -> list[dict]:
    from rmms_cli.arm import load_arm
    from rmms_cli.ik import IKOptions, solve_batch

    rows = []
    for label, config, method in (("panda (numeric sr)", PANDA, "sr"), ("rmms_6dof (analytic)", ARM6, "analytic")):
        arm = load_arm(str(config))
        for size in sizes:
            T = _targets(arm, size, seed=size)
            path = tmp / f"t{size}.csv"
            _write_matrix_csv(path, T)
            cli = _wall([*RMMS, "ik", str(config), "--targets", str(path), "-o", str(tmp / "o.jsonl"), "--method", method], repeat)
            cli_cpu = CPU["last"]
            if method == "sr":
                backend = "numpy" if size <= 1000 else "auto"  # what the CLI picks (cmd_ik.NUMBA_MIN_TARGETS)
                options = IKOptions(method="sr")
                solve_batch(arm.dh, T[:4], None, options, backend=backend)  # warm-up (numba: load the cached kernel)
                lib = _median_call(lambda arm=arm, T=T, options=options, backend=backend: solve_batch(arm.dh, T, None, options, backend=backend), repeat)
            else:
                from rmms_cli.ik import solve_all

                solve_all(arm.dh, T[:4])
                lib = _median_call(lambda arm=arm, T=T: solve_all(arm.dh, T), repeat)
            overhead = max(cli_cpu - base - lib, 0.0) / size
            rows.append(
                {
                    "arm": label,
                    "targets": size,
                    "cli_s": cli,
                    "cli_cpu_s": cli_cpu,
                    "lib_us": 1e6 * lib / size,
                    "cli_us": 1e6 * (cli_cpu - base) / size,
                    "overhead_us": 1e6 * overhead,
                    "ratio": overhead / (lib / size) if lib > 0 else float("nan"),
                }
            )
    return rows


def resume_scan(tmp: Path, count: int, repeat: int) -> dict[str, float]:
    from rmms_cli.arm import load_arm

    arm = load_arm(str(ARM6))
    rng = np.random.default_rng(1)
    Q = np.degrees(rng.uniform(-2.5, 2.5, size=(count, arm.n)))
    q = tmp / "q.csv"
    with open(q, "w") as fh:
        fh.write(",".join(f"q{j + 1}" for j in range(arm.n)) + "\n")
        fh.writelines(",".join(repr(float(v)) for v in row) + "\n" for row in Q)
    out = tmp / "fk.jsonl"
    fresh = _wall([*RMMS, "fk", str(ARM6), "--q-file", str(q), "-o", str(out)], repeat)
    fresh_cpu = CPU["last"]
    resumed = _wall([*RMMS, "fk", str(ARM6), "--q-file", str(q), "-o", str(out), "--resume"], repeat)
    return {"rows": count, "fresh_s": fresh, "fresh_cpu": fresh_cpu, "resume_s": resumed, "resume_cpu": CPU["last"]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats and targets")
    parser.add_argument("--repeat", type=int, default=None, help="processes per measurement (default 7, quick 3)")
    args = parser.parse_args()
    repeat = args.repeat or (3 if args.quick else 7)
    sizes = [300, 3000] if args.quick else [300, 3000, 10000]
    scan_rows = 50_000 if args.quick else 200_000
    env_note = "numba installed" if _has("numba") else "numpy only"
    print(f"# benchmarks/cli_overhead.py, {_dt.date.today().isoformat()}, {platform.machine()} {cpu_model()}, {os.cpu_count()} cores, "
          f"Python {platform.python_version()}, {env_note}; medians of {repeat} processes")
    s = startup(repeat)
    print(f"load average before: {os.getloadavg()[0]:.1f}")
    print("\n| start-up | wall (ms) | CPU (ms) |\n|---|---:|---:|")
    for k, (wall, cpu) in s.items():
        print(f"| `{k}` | {1e3 * wall:.0f} | {1e3 * cpu:.0f} |")
    base = s["rmms --version"][1]
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        rows = per_target(tmp, sizes, repeat, base)
        print("\n| `rmms ik --targets` | targets | CLI wall (s) | CLI CPU (s) | CLI CPU µs/target (- start-up) | library µs/target "
              "| overhead µs/target | overhead ÷ library |")
        print("|---|---:|---:|---:|---:|---:|---:|---:|")
        for r in rows:
            print(f"| {r['arm']} | {r['targets']} | {r['cli_s']:.2f} | {r['cli_cpu_s']:.2f} | {r['cli_us']:.1f} | {r['lib_us']:.1f} "
                  f"| {r['overhead_us']:.1f} | {r['ratio']:.2f} |")
        sc = resume_scan(tmp, scan_rows, max(1, repeat // 2))
        print(f"\n| `rmms fk --q-file`, {sc['rows']} rows | wall (s) | CPU (s) |\n|---|---:|---:|")
        print(f"| fresh run | {sc['fresh_s']:.2f} | {sc['fresh_cpu']:.2f} |")
        print(f"| `--resume` of the finished output (checks every kept row) | {sc['resume_s']:.2f} | {sc['resume_cpu']:.2f} |")
    print(f"\nload average after: {os.getloadavg()[0]:.1f}")


def _has(name: str) -> bool:
    import importlib.util

    return importlib.util.find_spec(name) is not None


if __name__ == "__main__":
    main()
