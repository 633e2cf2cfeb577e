"""General 6R IK, one target: rmms's ``solve_general_6r`` against ssik, side by side in one process.

    pip install ssik                         # the other general 6R solver (optional: without it rmms alone)
    python benchmarks/general6r.py           # 2 random arms x 20 targets
    python benchmarks/general6r.py --arms 1 --targets 10 --output /tmp/general6r.json

Arms: random standard DH tables (a, d uniform in [-0.5, 0.5] m, α uniform in [-π, π], no offsets,
base and tool the identity; fixed seeds), the form ``ssik.Manipulator.from_dh(alpha, a, d)`` takes.
Targets: FK of random q (fixed seed), so each has at least one solution.

* **rmms**: ``rmms_cli.ik.analytic.general6r.solve_general_6r(dh, T)`` (the arm's own part, computed on
  the first call and kept on the table, is timed apart as "first call");
* **ssik**: ``Manipulator.from_dh(...).solve(T, respect_limits=False)`` after ``prepare()`` (its
  per-arm symbolic derivation, seconds to many minutes, kept in its disk cache; timed apart).

The two are called alternately on each target (the load of a shared machine hits both alike). Times
are medians of single calls, in CPU time of the process and in wall time. Every solution of both
is checked by the product of the DH matrices (1e-9 of the arm's scale and rad), and the two sets
are compared modulo 2π (1e-6 rad).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import importlib.util
import json
import time

import numpy as np
from machine import load, machine

from rmms_cli.dh.table import DHTable
from rmms_cli.ik.analytic.general6r import solve_general_6r
from rmms_cli.kinematics.fk import fk

CHECK = 1e-9
MATCH = 1e-6


def random_arm(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return rng.uniform(-np.pi, np.pi, 6), rng.uniform(-0.5, 0.5, 6), rng.uniform(-0.5, 0.5, 6)


def table(alpha: np.ndarray, a: np.ndarray, d: np.ndarray) -> DHTable:
    return DHTable("random 6R", np.zeros(6, bool), np.zeros(6), d, a, alpha, np.eye(4), np.eye(4),
                   np.tile([-np.inf, np.inf], (6, 1)))


def timed(func, *args):
    c0, t0 = time.process_time_ns(), time.perf_counter_ns()
    out = func(*args)
    t1, c1 = time.perf_counter_ns(), time.process_time_ns()
    return out, (c1 - c0) * 1e-3, (t1 - t0) * 1e-3  # µs


def exact(dh: DHTable, Q: np.ndarray, T: np.ndarray) -> np.ndarray:
    if not len(Q):
        return Q
    F = fk(dh, Q)
    ok = (np.abs(F[:, :3, 3] - T[:3, 3]).max(axis=1) / dh.length_scale() <= CHECK) & (
        np.abs(F[:, :3, :3] - T[:3, :3]).max(axis=(1, 2)) <= CHECK)
    return Q[ok]


def contains(Q: np.ndarray, q: np.ndarray) -> bool:
    return len(Q) > 0 and bool(np.abs(np.remainder(Q - q + np.pi, 2 * np.pi) - np.pi).max(axis=1).min() <= MATCH)


def run_arm(seed: int, targets: int, ssik) -> dict:
    alpha, a, d = random_arm(seed)
    dh = table(alpha, a, d)
    rng = np.random.default_rng(1000 + seed)
    T_all = fk(dh, rng.uniform(-np.pi, np.pi, (targets, 6)))
    row: dict = {"seed": seed, "targets": targets}
    _, row["rmms_first_call_us"], _ = timed(solve_general_6r, dh, T_all[0])
    other = None
    if ssik is not None:
        other, _, wall = timed(ssik.Manipulator.from_dh, alpha, a, d)
        _, _, prep = timed(other.prepare)
        row["ssik_prepare_s"] = (wall + prep) * 1e-6
    times: dict[str, list] = {"rmms": [], "rmms_wall": [], "ssik": [], "ssik_wall": []}
    counts, agree, false_ssik = [], 0, 0
    for T in T_all:
        Q, cpu, wall = timed(solve_general_6r, dh, T)
        times["rmms"].append(cpu)
        times["rmms_wall"].append(wall)
        assert len(exact(dh, Q, T)) == len(Q), "an rmms solution failed the DH check"
        counts.append(len(Q))
        if other is not None:
            sols, cpu, wall = timed(lambda t: other.solve(t, respect_limits=False), T)
            times["ssik"].append(cpu)
            times["ssik_wall"].append(wall)
            theirs = np.array([s.q for s in sols]).reshape(-1, 6)
            good = exact(dh, theirs, T)
            false_ssik += len(theirs) - len(good)
            agree += len(good) == len(Q) and all(contains(Q, x) for x in good) and all(contains(good, x) for x in Q)
    row["solutions"] = counts
    row.update({f"{k}_median_us": float(np.median(v)) for k, v in times.items() if v})
    if other is not None:
        row["same_sets"] = f"{agree}/{targets}"
        row["ssik_failing_check"] = false_ssik
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--arms", type=int, default=2, help="random arms (seeds 1..N)")
    parser.add_argument("--targets", type=int, default=20, help="targets per arm")
    parser.add_argument("--output", help="write the results as JSON")
    args = parser.parse_args()
    ssik = None
    if importlib.util.find_spec("ssik") is not None:
        import ssik  # type: ignore[no-redef]
    result = {
        "date": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "machine": machine(), "load_before": load(), "ssik": getattr(ssik, "__version__", None),
        "arms": [run_arm(seed, args.targets, ssik) for seed in range(1, args.arms + 1)],
        "load_after": load(),
    }
    print(f"{result['date']}, {result['machine']}, load {result['load_before']} -> {result['load_after']}")
    print(f"{'arm':>4} {'solutions':>14} {'rmms µs (wall)':>18} {'ssik µs (wall)':>18} {'ratio':>6} {'same sets':>9}")
    for r in result["arms"]:
        sizes = f"{min(r['solutions'])}-{max(r['solutions'])}"
        rm = f"{r['rmms_median_us']:.0f} ({r['rmms_wall_median_us']:.0f})"
        ss = f"{r['ssik_median_us']:.0f} ({r['ssik_wall_median_us']:.0f})" if "ssik_median_us" in r else "-"
        ratio = f"{r['rmms_median_us'] / r['ssik_median_us']:.2f}" if "ssik_median_us" in r else "-"
        print(f"{r['seed']:>4} {sizes:>14} {rm:>18} {ss:>18} {ratio:>6} {r.get('same_sets', '-'):>9}")
    if args.output:
        with open(args.output, "w", encoding="utf-8") as f:
            json.dump(result, f, indent=1)


if __name__ == "__main__":
    main()
