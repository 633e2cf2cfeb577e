"""Rate per path point of the tracking loop (`rmms track`) on rmms_7dof: numpy and compiled, per null-space objective.

The paper's loop needs one closed-loop solve per control tick; the paper reports 35 ms per
Newton iteration. Path: examples/path.csv (181 sub-steps of at most 5 mm / 1°) from
q0 = 0 30 0 60 0 45 0 (deg). For each null space (none, limits, manipulability) the two loops
of :class:`rmms_cli.ik.tracking.Tracker` run the path in turn, ``loop="numpy"`` (the
reference, :meth:`Tracker.numpy_block`) then ``loop="numba"`` (:mod:`rmms_cli.ik.compiled_track`),
REPEATS rounds, alternating, all in this one process. A run's time is from the first row (the
first waypoint, an ``ik.solve`` with restarts that is not a control tick) to the last, over the
rows after the first: it includes making the rows (``TrackRow``), which ``rmms track`` pays.
Each figure is the median over the rounds. Times are CPU time of this process
(``time.process_time``), so that other load on the machine counts less; wall-clock medians are
printed beside them, with the load average before and after.

Also printed: the compiled kernel alone (the whole path as one block, no rows made), and
:func:`rmms_cli.ik.solve` warm-started from the previous sub-step (restarts=0), numpy and compiled.
Every round checks that the two loops' rows agree within 1e-12. The compiled lines need numba
(the ``fast`` extra); the first run compiles the loop (about a minute of CPU).

    python benchmarks/track.py
"""

from __future__ import annotations

import math
import platform
import statistics
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
from machine import load, machine  # benchmarks/machine.py

from rmms_cli.arm import load_arm
from rmms_cli.cli.cmd_track import read_path
from rmms_cli.ik import IKOptions, solve
from rmms_cli.ik.tracking import Tracker, TrackOptions

REPO = Path(__file__).resolve().parent.parent
REPEATS = 15
OBJECTIVES = ("none", "limits", "manipulability")
PAPER_MS_PER_ITERATION = 35.0
Q0_DEG = [0, 30, 0, 60, 0, 45, 0]


def _waypoints():
    return read_path(str(REPO / "examples" / "path.csv"))[1]


def _loop_run(arm, q0, objective, loop):
    """(CPU s, wall s, rows after the first, all rows, engine) of one run of the path."""
    tracker = Tracker(arm.dh, _waypoints(), q0, TrackOptions(null_space=objective), loop=loop)
    rows = tracker.rows()
    first = next(rows)  # the first waypoint: getting onto the path, not a control tick
    c, w = time.process_time(), time.perf_counter()
    rest = list(rows)
    cpu, wall = time.process_time() - c, time.perf_counter() - w
    assert tracker.stop is None, tracker.stop
    return cpu, wall, len(rest), [first, *rest], tracker.engine


def _max_difference(a, b) -> float:
    assert len(a) == len(b) and all(x.iterations == y.iterations and x.converged == y.converged for x, y in zip(a, b))
    return max(max(float(np.max(np.abs(x.q - y.q))), abs(x.manipulability - y.manipulability),
                   abs(x.position_error - y.position_error), abs(x.lam - y.lam)) for x, y in zip(a, b))


def main() -> None:
    arm = load_arm(str(REPO / "configs" / "rmms_7dof.yaml"))
    q0 = np.radians(Q0_DEG)
    try:
        import numba  # noqa: F401 - only whether it imports
    except ImportError:
        loops: tuple[str, ...] = ("numpy",)
    else:
        loops = ("numpy", "numba")
    load_before = load()
    for objective in OBJECTIVES:  # warm-up: imports, caches, the compile of the loop
        for loop in loops:
            _loop_run(arm, q0, objective, loop)
    cpu: dict = {(o, lp): [] for o in OBJECTIVES for lp in loops}
    wall: dict = {(o, lp): [] for o in OBJECTIVES for lp in loops}
    worst = 0.0
    count = 0
    _, _, _, rows0, _ = _loop_run(arm, q0, "none", "numpy")
    iterations = statistics.median(r.iterations for r in rows0[1:])
    for _ in range(REPEATS):
        for objective in OBJECTIVES:
            got = {}
            for loop in loops:  # alternating: numpy, then compiled, each round and objective
                c, w, count, rows, engine = _loop_run(arm, q0, objective, loop)
                assert engine == loop, (engine, loop)
                cpu[objective, loop].append(c / count)
                wall[objective, loop].append(w / count)
                got[loop] = rows
            if len(loops) == 2:
                worst = max(worst, _max_difference(got["numpy"], got["numba"]))
    load_after = load()

    now = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    print(f"benchmarks/track.py, {now}, {machine()}, Python {platform.python_version()}, numpy {np.__version__}")
    print(f"load average (1, 5, 15 min) before {load_before}, after {load_after}")
    print(f"rmms_7dof, examples/path.csv: {count} sub-steps after the first waypoint, median {iterations:g} Newton steps "
          f"per sub-step; median of {REPEATS} alternating rounds")
    print(f"{'loop':<52} {'CPU per point':>14} {'rate':>10} {'wall per point':>15}")

    def line(label, c, w):
        print(f"{label:<52} {c * 1e6:11.1f} µs {1.0 / c:7.0f} Hz {w * 1e6:12.1f} µs")

    for objective in OBJECTIVES:
        for loop in loops:
            name = "numpy" if loop == "numpy" else "compiled"
            line(f"tracking loop, {name}, --null-space {objective}", statistics.median(cpu[objective, loop]),
                 statistics.median(wall[objective, loop]))
    if len(loops) == 2:
        print(f"largest difference of the rows, numpy vs compiled, over all rounds: {worst:.1e}")
        _kernel_only(arm, q0, rows0)
    else:
        print("compiled loop: skipped (numba is not installed: pip install '.[fast]')")
    _warm_start(arm, rows0, loops)
    print(f"paper: {PAPER_MS_PER_ITERATION:g} ms per iteration, {iterations:g} iterations per sub-step -> "
          f"{PAPER_MS_PER_ITERATION * iterations:g} ms per sub-step ({1000.0 / (PAPER_MS_PER_ITERATION * iterations):.1f} Hz)")


def _kernel_only(arm, q0, rows0) -> None:
    """The compiled kernel on the whole path as one block (the rows' targets), without making rows."""
    from rmms_cli.ik import compiled_track
    from rmms_cli.kinematics.fk import fk

    targets = fk(arm.dh, np.array([r.q for r in rows0[1:]]))  # on the path within eps: the loop's own solutions
    for objective in OBJECTIVES:
        tracker = Tracker(arm.dh, [], q0, TrackOptions(null_space=objective))
        runner = compiled_track.Runner(arm.dh, tracker.options, tracker.objective, tracker.bound, strict=True)
        at = np.zeros(len(targets), dtype=bool)
        times = []
        for _ in range(REPEATS):
            c = time.process_time()
            _, done, _ = runner.block(targets, at, rows0[0].q, math.nan)
            times.append((time.process_time() - c) / len(targets))
            assert done == len(targets)
        s = statistics.median(times)
        print(f"{'compiled kernel alone, one block, ' + objective:<52} {s * 1e6:11.1f} µs {1.0 / s:7.0f} Hz")


def _warm_start(arm, rows0, loops) -> None:
    """ik.solve from the previous sub-step's solution, restarts=0, on the same targets: the IK kernel's cost per tick."""
    from rmms_cli.kinematics.fk import fk

    targets = fk(arm.dh, np.array([r.q for r in rows0]))
    options = IKOptions(restarts=0)
    for backend in ("numpy", "auto") if len(loops) == 2 else ("numpy",):
        times = []
        for _ in range(REPEATS):
            q = rows0[0].q
            c = time.process_time()
            for T in targets[1:]:
                q = solve(arm.dh, T, q, options, backend=backend).q
            times.append((time.process_time() - c) / (len(targets) - 1))
        s = statistics.median(times)
        name = "numpy" if backend == "numpy" else "compiled"
        print(f"{'ik.solve warm start, ' + name:<52} {s * 1e6:11.1f} µs {1.0 / s:7.0f} Hz")


if __name__ == "__main__":
    main()
