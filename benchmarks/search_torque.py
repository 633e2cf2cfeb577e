"""What the torque checks of ``rmms search`` cost: the shelf search with and without ``task.torque``.

The search file (default ``configs/search_shelf.yaml``, the RMMS catalog: every module has a mass and
every joint an effort, so ``task.torque`` is on by default) is run inline (one worker, in this
process), alternately without the torque checks (``task.torque: false``: geometry only) and with them
(``task.torque: true`` and the payload of ``--payload``: the torque bound before any IK, the load
ratio of every verified solution, further solves for a target met only beyond an effort limit, and
folding sequences into one arm only when they also weigh the same). Alternating keeps a slow
moment of a shared machine from landing on one side only. The medians of ``--rounds`` runs a
side are compared: the overhead is ``median(with) / median(without) - 1`` (issue 22's target: at
most 15 %), of the wall time and of the CPU time of this process (the steadier one on a machine
that other jobs share).

    python benchmarks/search_torque.py                      # configs/search_shelf.yaml, 5 rounds, 1 kg
    python benchmarks/search_torque.py --rounds 3 --json benchmarks/search_torque-results.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from dataclasses import replace
from datetime import datetime, timezone
from pathlib import Path

from rmms_cli.design.executors import InlineExecutor
from rmms_cli.design.search import Search
from rmms_cli.design.space import SearchProblem, load_search

REPO = Path(__file__).resolve().parent.parent


def run_once(problem: SearchProblem) -> tuple[float, float, Search]:
    """One inline search: (wall seconds, CPU seconds of this process, the search)."""
    search = Search(problem, InlineExecutor(), k=5)
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        search.run()
    finally:
        search.executor.close()
    return time.perf_counter() - t0, time.process_time() - c0, search


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--search", default=str(REPO / "configs" / "search_shelf.yaml"))
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--payload", type=float, default=1.0, help="kg at the tool point, with the torque checks")
    ap.add_argument("--json", help="write the numbers to this file")
    args = ap.parse_args(argv)
    if not 1 <= args.rounds <= 100 or not 0.0 <= args.payload <= 100.0:
        ap.error("--rounds is 1 to 100, --payload 0 to 100 kg")

    base = load_search(args.search)
    if not base.physics:
        ap.error(f"{args.search}: a module has no mass, the torque checks cannot run")
    without = replace(base, torque=False)
    with_torque = replace(base, torque=True, payload=(args.payload, (0.0, 0.0, 0.0)))
    run_once(without)  # warm-up: numba compiles, caches fill (not timed)
    times: dict[str, list[float]] = {"without": [], "with": []}
    cpu: dict[str, list[float]] = {"without": [], "with": []}
    stats: dict[str, dict] = {}
    for r in range(args.rounds):
        for side, problem in (("without", without), ("with", with_torque)) if r % 2 == 0 else (("with", with_torque), ("without", without)):
            seconds, cpu_seconds, search = run_once(problem)
            times[side].append(seconds)
            cpu[side].append(cpu_seconds)
            s = search.stats
            stats[side] = {"evaluated": s.evaluated, "distinct": s.distinct, "scored": s.scored, "ik_targets": s.ik_targets,
                           "torque_rejected": s.torque_rejected, "torque_excluded": s.torque_excluded,
                           "over_effort": s.over_effort, "torque_seconds": round(s.torque_seconds, 4)}
            print(f"round {r + 1} {side:>7}: {seconds:7.3f} s wall, {cpu_seconds:7.3f} s CPU ({s.distinct} arms, "
                  f"{s.ik_targets} IK targets)", file=sys.stderr)
    med = {side: statistics.median(v) for side, v in times.items()}
    med_cpu = {side: statistics.median(v) for side, v in cpu.items()}
    overhead = med["with"] / med["without"] - 1.0
    overhead_cpu = med_cpu["with"] / med_cpu["without"] - 1.0
    result = {
        "search": os.path.relpath(args.search, REPO),
        "payload_kg": args.payload,
        "rounds": args.rounds,
        "seconds": {side: [round(t, 4) for t in v] for side, v in times.items()},
        "median_seconds": {side: round(v, 4) for side, v in med.items()},
        "overhead": round(overhead, 4),
        "cpu_seconds": {side: [round(t, 4) for t in v] for side, v in cpu.items()},
        "median_cpu_seconds": {side: round(v, 4) for side, v in med_cpu.items()},
        "overhead_cpu": round(overhead_cpu, 4),
        "target": 0.15,
        "stats": stats,
        "machine": {"python": platform.python_version(), "cpus": os.cpu_count(), "platform": platform.platform()},
        "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    }
    print(f"median without torque checks {med['without']:.3f} s, with {med['with']:.3f} s: overhead {100 * overhead:+.1f} % wall; "
          f"CPU {med_cpu['without']:.3f} s against {med_cpu['with']:.3f} s: {100 * overhead_cpu:+.1f} % (target <= 15 %)")
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
