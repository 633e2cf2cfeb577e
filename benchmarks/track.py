"""Time per sub-step of the tracking loop (`rmms track`) on rmms_7dof: the highest control rate each backend sustains.

The paper's loop needs one closed-loop solve per control tick; the paper reports 35 ms per
Newton iteration. Path: examples/path.csv (181 sub-steps of at most 5 mm / 1°) from
q0 = 0 30 0 60 0 45 0 (deg). Each figure is the median over REPEATS runs of the whole path,
divided by its number of sub-steps, all in this one process. Times are CPU time of this
process (time.process_time), so that other load on the machine does not count:

* ``tracking loop, numpy``: :meth:`rmms_cli.ik.tracking.Tracker.substep` (what `rmms track` runs),
  with --null-space none, limits and manipulability;
* ``ik.solve warm start, numpy`` / ``compiled``: :func:`rmms_cli.ik.solve` from the previous
  sub-step's solution with restarts=0 on the same sub-step targets: the IK kernel's cost per
  tick, which the loop would have once its step (null-space term included) moves into the kernel.
  The compiled line needs numba (the ``fast`` extra) and is skipped without it.

    python benchmarks/track.py
"""

from __future__ import annotations

import platform
import statistics
import time
from datetime import date
from pathlib import Path

import numpy as np

from rmms_cli.arm import load_arm
from rmms_cli.cli.cmd_track import read_path
from rmms_cli.ik import IKOptions, solve
from rmms_cli.ik.tracking import Tracker, TrackOptions

REPO = Path(__file__).resolve().parent.parent
REPEATS = 7
PAPER_MS_PER_ITERATION = 35.0


def _path_run(arm, q0, objective):
    tracker = Tracker(arm.dh, read_path(str(REPO / "examples" / "path.csv"))[1], q0, TrackOptions(null_space=objective))
    t = time.process_time()
    rows = list(tracker.rows())
    dt = time.process_time() - t
    assert tracker.stop is None
    return dt, rows


def _median_per_substep(fn) -> tuple[float, int]:
    times, n = [], 0
    fn()  # warm-up (imports, caches, compilation)
    for _ in range(REPEATS):
        dt, n = fn()
        times.append(dt / n)
    return statistics.median(times), n


def main() -> None:
    arm = load_arm(str(REPO / "configs" / "rmms_7dof.yaml"))
    q0 = np.radians([0, 30, 0, 60, 0, 45, 0])
    _, rows = _path_run(arm, q0, "none")
    iterations = statistics.median(r.iterations for r in rows[1:])
    # the sub-step targets, from the modular-free DH FK of the loop's own solutions (they are on the path within eps)
    from rmms_cli.kinematics.fk import fk

    targets = fk(arm.dh, np.array([r.q for r in rows]))
    print(f"benchmarks/track.py, {date.today()}, {platform.processor() or platform.machine()}, Python {platform.python_version()}, numpy {np.__version__}")
    print(f"rmms_7dof, examples/path.csv: {len(rows)} sub-steps, median {iterations:g} Newton steps per sub-step; median of {REPEATS} runs")
    print(f"{'backend':<50} {'per sub-step':>14} {'control rate':>14}")

    def line(label, seconds):
        print(f"{label:<50} {seconds * 1e6:11.0f} µs {1.0 / seconds:11.0f} Hz")

    for objective in ("none", "limits", "manipulability"):
        s, _ = _median_per_substep(lambda objective=objective: (lambda r: (r[0], len(r[1])))(_path_run(arm, q0, objective)))
        line(f"tracking loop, numpy, --null-space {objective}", s)

    def warm(backend):
        options = IKOptions(restarts=0)

        def run():
            q = rows[0].q
            t = time.process_time()
            for T in targets[1:]:
                q = solve(arm.dh, T, q, options, backend=backend).q
            return time.process_time() - t, len(targets) - 1

        return run

    line("ik.solve warm start, numpy", _median_per_substep(warm("numpy"))[0])
    try:
        import numba  # noqa: F401 - only whether it imports
    except ImportError:
        print("ik.solve warm start, compiled: skipped (numba is not installed: pip install '.[fast]')")
    else:
        line("ik.solve warm start, compiled (numba)", _median_per_substep(warm("auto"))[0])
    print(f"paper: {PAPER_MS_PER_ITERATION:g} ms per iteration, {iterations:g} iterations per sub-step -> "
          f"{PAPER_MS_PER_ITERATION * iterations:g} ms per sub-step ({1000.0 / (PAPER_MS_PER_ITERATION * iterations):.1f} Hz)")


if __name__ == "__main__":
    main()
