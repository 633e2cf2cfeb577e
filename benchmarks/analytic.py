"""Closed-form IK: rmms against EAIK and Robotics Toolbox, side by side in one process.

    pip install '.[bench]'                       # eaik==1.2.2 and roboticstoolbox-python==1.5.0
    python benchmarks/analytic.py                # full run (2,000 targets per arm), prints the table
    python benchmarks/analytic.py --quick        # 200 targets, a few seconds
    python benchmarks/analytic.py --output /tmp/analytic.json   # ... and writes the results

Arms: the DH tables ``rmms dh`` generates for ``configs/rmms_6dof.yaml`` and ``configs/ur5.urdf``
(``--base base_link --tip tool0``; five joints with ±360°), and in the full run also
``benchmarks/arms/puma560.yaml``. Every library gets the same arm and the same targets:

* targets: FK of random q inside the joint limits (fixed seed), so every target is reachable;
* **rmms**: ``AnalyticSolver(dh)`` (classified once, like EAIK's robot object):
  ``solve(T)`` on the whole batch (vectorized numpy) and ``solve_one(T[k])`` one target at a time
  (Python floats); also the library call ``rmms_cli.ik.solve_all`` (one target and the batch);
* **EAIK** 1.2.2: ``HPRobot(H, P)`` with the joint axes H and offsets P of the same DH table (its
  tool frame at q = 0 is the world's, so its targets are ``T · R_home⁻¹``; converted before timing).
  ``IK(T)`` one at a time and ``IK_batched(T)`` with 1 worker thread and with its default 4;
* **Robotics Toolbox** 1.5.0: C++ ``ets.ik_LM`` (one solution, from a random start inside the
  limits; ``tol`` 1e-14, joint limits on), the ETS written from the same DH table.

Times are medians: of single calls (each call timed), and of batch runs (``repeats`` runs, time /
target), in CPU time of the process (every thread counts; what a loaded machine does not
distort) and in wall time (in parentheses, and in the JSON under "wall"). Every solution of every library is checked by the independent modular FK of the rmms
chain (not the DH FK any solver uses): within 1e-9 m and 1e-9 rad (1e-6 for the toolbox's
iterative answer), joints inside the limits. Solution sets are compared modulo 2π: rmms's exact
solutions (inside and outside the limits) against EAIK's non-least-squares solutions that pass
the check, each matched to 1e-9 rad.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import importlib
import importlib.util
import json
import math
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
if importlib.util.find_spec("rmms_cli") is None:  # running from a checkout without installing
    sys.path.insert(0, str(REPO))

from rmms_cli.arm import load_arm  # noqa: E402 - after the sys.path set-up above
from rmms_cli.ik import solve_all  # noqa: E402 - after the sys.path set-up above
from rmms_cli.ik.analytic import AnalyticSolver  # noqa: E402 - after the sys.path set-up above
from rmms_cli.ik.analytic.model import ScrewChain  # noqa: E402 - after the sys.path set-up above
from rmms_cli.modular.assembly import modular_fk  # noqa: E402 - after the sys.path set-up above

ARMS = {
    "rmms_6dof": (REPO / "configs" / "rmms_6dof.yaml", {}),
    "ur5": (REPO / "configs" / "ur5.urdf", {"urdf_base": "base_link", "urdf_tip": "tool0"}),
    "puma560": (HERE / "arms" / "puma560.yaml", {}),
}
MODES = {
    "full": dict(arms=("rmms_6dof", "ur5", "puma560"), targets=2000, single=500, repeats=7, rtb=300),
    "quick": dict(arms=("rmms_6dof", "ur5"), targets=200, single=100, repeats=3, rtb=30),
}
SEED = 2026
EXACT, RTB_CHECK, LIMIT_SLACK, MATCH = 1e-9, 1e-6, 1e-12, 1e-9
RTB_TOL = 1e-14


def machine_info() -> dict[str, Any]:
    cpu = "unknown"
    try:
        cpu = next(line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines() if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return {
        "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "cpu": cpu,
        "nproc": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "load_average_start": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
    }


def optional(name: str):
    try:
        return importlib.import_module(name), None
    except Exception as exc:  # noqa: BLE001 - any failure means "measure without it"
        return None, f"{type(exc).__name__}: {exc}"



# ----------------------------------------------------------------------------- timing


def each_call(func: Callable[[Any], Any], inputs: list) -> tuple[float, float, list]:
    """Median wall and CPU time (s) of func(x) over the inputs (every call timed), and the results (after one warm-up).

    The CPU time (of the whole process, so every thread a library starts counts) is the figure to
    read on a loaded machine: a call preempted by another process costs wall time, not CPU time.
    """
    func(inputs[0])
    wall, cpu, out = [], [], []
    for x in inputs:
        c0, t0 = time.process_time_ns(), time.perf_counter_ns()
        r = func(x)
        t1, c1 = time.perf_counter_ns(), time.process_time_ns()
        wall.append(t1 - t0)
        cpu.append(c1 - c0)
        out.append(r)
    return statistics.median(wall) * 1e-9, statistics.median(cpu) * 1e-9, out


def batch_run(func: Callable[[], Any], repeats: int) -> tuple[float, float, Any]:
    """Median wall and CPU time (s) of func() over ``repeats`` runs (after one warm-up), and the last result."""
    r = func()
    wall, cpu = [], []
    for _ in range(repeats):
        c0, t0 = time.process_time_ns(), time.perf_counter_ns()
        r = func()
        t1, c1 = time.perf_counter_ns(), time.process_time_ns()
        wall.append(t1 - t0)
        cpu.append(c1 - c0)
    return statistics.median(wall) * 1e-9, statistics.median(cpu) * 1e-9, r


# ----------------------------------------------------------------------------- checks


def pose_errors(chain, Q: np.ndarray, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position (m) and rotation (rad) errors of the modular FK of joint vectors Q (M, N) against T (M, 4, 4)."""
    F = modular_fk(chain, Q)
    pos = np.linalg.norm(F[:, :3, 3] - T[:, :3, 3], axis=-1)
    R = np.einsum("bji,bjk->bik", F[:, :3, :3], T[:, :3, :3])
    vee = np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]], axis=-1)
    rot = np.arctan2(0.5 * np.linalg.norm(vee, axis=-1), 0.5 * (np.trace(R, axis1=1, axis2=2) - 1.0))
    return pos, rot


def passes(chain, Q: np.ndarray, T: np.ndarray, tol: float, limits: bool = True) -> np.ndarray:
    if len(Q) == 0:
        return np.zeros(0, dtype=bool)
    Q = np.asarray(Q, dtype=float)
    pos, rot = pose_errors(chain, np.where(np.isfinite(Q), Q, 0.0), T)
    ok = np.all(np.isfinite(Q), axis=1) & (pos <= tol) & (rot <= tol)
    if limits:
        lo, hi = chain.limits[:, 0], chain.limits[:, 1]
        ok &= np.all((Q >= lo - LIMIT_SLACK) & (Q <= hi + LIMIT_SLACK), axis=1)
    return ok


def wrap(Q: np.ndarray, prismatic: np.ndarray) -> np.ndarray:
    return np.where(prismatic, Q, np.remainder(np.asarray(Q) + math.pi, 2 * math.pi) - math.pi)


def distinct(Q: np.ndarray, prismatic: np.ndarray) -> np.ndarray:
    """The rows of Q that differ modulo 2π (to :data:`MATCH`)."""
    out: list = []
    for q in wrap(np.asarray(Q).reshape(-1, len(prismatic)), prismatic):
        if not any(np.all(np.abs(wrap(q - p, prismatic)) <= MATCH) for p in out):
            out.append(q)
    return np.array(out).reshape(-1, len(prismatic))


def same_set(A: np.ndarray, B: np.ndarray, prismatic: np.ndarray) -> bool:
    def inside(q, S):
        return len(S) > 0 and bool(np.any(np.all(np.abs(wrap(S - q, prismatic)) <= MATCH, axis=1)))

    return len(A) == len(B) and all(inside(a, B) for a in A) and all(inside(b, A) for b in B)


# ----------------------------------------------------------------------------- the arms


def rtb_ets(rtb, dh, limits: np.ndarray):
    """A toolbox ETS of the DH table: base · Π [Rz(q_i) Rz(θ_i) tz(d_i) tx(a_i) Rx(α_i)] · tool (standard DH)."""
    from spatialmath import SE3

    ET = rtb.ET
    if dh.convention != "standard" or dh.prismatic.any():
        raise SystemExit(f"{dh.name}: only revolute standard DH tables are written as a toolbox ETS here")
    e = ET.SE3(SE3(dh.base, check=False))
    for i in range(dh.n_joints):
        e = e * ET.Rz()
        if dh.theta[i] != 0.0:
            e = e * ET.Rz(float(dh.theta[i]))
        for et, v in ((ET.tz, dh.d[i]), (ET.tx, dh.a[i]), (ET.Rx, dh.alpha[i])):
            if v != 0.0:
                e = e * et(float(v))
    e = e * ET.SE3(SE3(dh.tool, check=False))
    ets = rtb.ETS(e)
    ets.qlim = limits.T.copy()
    return ets


def bench_arm(name: str, cfg: dict, eaik_hp, rtb) -> dict[str, Any]:
    path, options = ARMS[name]
    arm = load_arm(str(path), **options)
    dh, chain, pr = arm.dh, arm.chain, arm.dh.prismatic
    rng = np.random.default_rng(SEED)
    lo = np.where(np.isfinite(chain.limits[:, 0]), chain.limits[:, 0], -math.pi)
    hi = np.where(np.isfinite(chain.limits[:, 1]), chain.limits[:, 1], math.pi)
    M, S = cfg["targets"], min(cfg["single"], cfg["targets"])
    Qtrue = rng.uniform(lo, hi, (M, dh.n_joints))
    T = modular_fk(chain, Qtrue)
    solver = AnalyticSolver(dh)
    out: dict[str, Any] = {"family": solver.family, "targets": M, "single_targets": S, "results": {}}
    res = out["results"]

    # rmms: the batch (vectorized) and one target at a time (Python floats)
    w_batch, t_batch, sol = batch_run(lambda: solver.solve(T), cfg["repeats"])
    w_api, t_api, _ = batch_run(lambda: solve_all(dh, T), cfg["repeats"])
    w_one, t_one, ones = each_call(solver.solve_one, list(T[:S]))
    w_api_one, t_api_one, _ = each_call(lambda x: solve_all(dh, x), list(T[:S]))
    ok = passes(chain, sol.q, np.repeat(T, sol.counts, axis=0), EXACT)
    with_outside = [np.concatenate([sol.of(b), sol.outside_q[sol.outside_offsets[b] : sol.outside_offsets[b + 1]]]) for b in range(M)]
    rmms_sets = [distinct(Q, pr) for Q in with_outside]
    found_true = np.mean([len(s) > 0 and bool(np.any(np.all(np.abs(wrap(s - q, pr)) <= 1e-7, axis=1))) for s, q in zip(rmms_sets, Qtrue)])
    same_one = np.mean([
        len(o.q) == sol.counts[b] and (len(o.q) == 0 or bool(np.allclose(o.q, sol.of(b), atol=1e-9)))
        for b, o in enumerate(ones)
    ])
    res["rmms"] = {
        "single_us": t_one * 1e6, "batch_us": t_batch / M * 1e6,
        "solve_all_single_us": t_api_one * 1e6, "solve_all_batch_us": t_api / M * 1e6,
        "wall": {"single_us": w_one * 1e6, "batch_us": w_batch / M * 1e6, "solve_all_single_us": w_api_one * 1e6, "solve_all_batch_us": w_api / M * 1e6},
        "solutions_in_limits_per_target": float(sol.counts.mean()),  # each branch once (issue 23)
        "copies_in_limits_per_target": float(sum(sol.copies()) / max(M, 1)),  # with their 2π copies (--all-turns)
        "distinct_mod_2pi_per_target": float(np.mean([len(s) for s in rmms_sets])),
        "all_verified": bool(ok.all()), "targets_solved": float(np.mean(sol.counts > 0)),
        "generating_q_found": float(found_true), "one_at_a_time_equals_batch": float(same_one),
    }

    if eaik_hp is not None:
        c = ScrewChain.from_dh(dh)
        P = np.vstack([c.o[0], np.diff(c.o, axis=0), c.home[:3, 3] - c.o[-1]])
        bot = eaik_hp.HPRobot(c.h, P)
        Te = T.copy()
        Te[:, :3, :3] = T[:, :3, :3] @ c.home[:3, :3].T
        Te_list = list(Te)
        w_e1, t_e1, eres = each_call(bot.IK, Te_list[:S])
        w_loop, t_loop, _ = batch_run(lambda: [bot.IK(x) for x in Te_list], cfg["repeats"])
        w_eb1, t_eb1, _ = batch_run(lambda: bot.IK_batched(Te_list, 1), cfg["repeats"])
        w_eb4, t_eb4, eres_b = batch_run(lambda: bot.IK_batched(Te_list), cfg["repeats"])
        exact_sets, n_ls, verified = [], 0, True
        for b, r in enumerate(eres_b):
            Qe = np.asarray(r.Q, dtype=float).reshape(-1, dh.n_joints)
            ls = np.asarray(r.is_LS, dtype=bool).reshape(-1)
            good = passes(chain, Qe, np.repeat(T[b : b + 1], len(Qe), axis=0), EXACT, limits=False) if len(Qe) else np.zeros(0, bool)
            n_ls += int(np.sum(~ls & ~good))  # claimed exact, fails the check
            verified &= bool(np.all(good[~ls])) if len(Qe) else True
            exact_sets.append(distinct(Qe[good & ~ls], pr))
        agree = np.mean([same_set(a, e, pr) for a, e in zip(rmms_sets, exact_sets)])
        res["eaik"] = {
            "single_us": t_e1 * 1e6, "loop_us": t_loop / M * 1e6,
            "batch_1_thread_us": t_eb1 / M * 1e6, "batch_4_threads_us": t_eb4 / M * 1e6,
            "wall": {"single_us": w_e1 * 1e6, "loop_us": w_loop / M * 1e6, "batch_1_thread_us": w_eb1 / M * 1e6, "batch_4_threads_us": w_eb4 / M * 1e6},
            "kinematic_family": bot.getKinematicFamily(),
            "distinct_mod_2pi_per_target": float(np.mean([len(s) for s in exact_sets])),
            "claimed_exact_but_failing_check": n_ls, "all_exact_verified": verified,
            "same_solution_sets_as_rmms": float(agree),
        }
        e = res["eaik"]
        best = min(e["loop_us"], e["batch_1_thread_us"], e["batch_4_threads_us"])
        res["ratios"] = {  # CPU time; EAIK's batch figure is its fastest way through all targets
            "rmms_batch_over_eaik_best_batch": res["rmms"]["batch_us"] / best,
            "rmms_single_over_eaik_single": res["rmms"]["single_us"] / e["single_us"],
        }

    if rtb is not None:
        ets = rtb_ets(rtb, dh, chain.limits)
        R = min(cfg["rtb"], M)
        assert np.abs(ets.eval(Qtrue[:50]) - T[:50]).max() < 1e-12, "the toolbox ETS is not the same arm"
        starts = rng.uniform(lo, hi, (R, dh.n_joints))
        w_r, t_r, sols = each_call(lambda k: ets.ik_LM(T[k], q0=starts[k], tol=RTB_TOL), list(range(R)))
        q = np.array([s.q for s in sols])
        res["rtb_ik_LM"] = {
            "single_us": t_r * 1e6, "wall": {"single_us": w_r * 1e6}, "targets": R, "solutions_per_call": 1,
            "verified_success": float(passes(chain, q, T[:R], RTB_CHECK).mean()),
        }
    return out


# ----------------------------------------------------------------------------- report


def _f(x, fmt: str = ".1f") -> str:
    return "—" if x is None else format(x, fmt)


def table(results: dict[str, Any]) -> str:
    """Markdown table: CPU-time medians (µs), wall-time medians in parentheses."""
    lines = [
        "| arm | solver | one target: µs CPU (wall) | many targets: µs CPU / target (wall) | solutions / target, distinct mod 2π | checked by modular FK |",
        "|---|---|---:|---:|---:|---|",
    ]
    for name, a in results["arms"].items():
        r = a["results"]
        m, mw = r["rmms"], r["rmms"]["wall"]
        lines.append(
            f"| {name} | rmms `AnalyticSolver` (numpy) | {_f(m['single_us'])} ({_f(mw['single_us'])}) | "
            f"{_f(m['batch_us'])} ({_f(mw['batch_us'])}) batched | "
            f"{_f(m['distinct_mod_2pi_per_target'], '.2f')} ({_f(m['solutions_in_limits_per_target'], '.2f')} in the limits, "
            f"{_f(m.get('copies_in_limits_per_target'), '.1f')} with their 2π copies) | "
            f"{'every solution' if m['all_verified'] else 'NOT ALL'}; {m['targets_solved']:.1%} of targets solved |"
        )
        lines.append(
            f"| {name} | rmms `solve_all` | {_f(m['solve_all_single_us'])} ({_f(mw['solve_all_single_us'])}) | "
            f"{_f(m['solve_all_batch_us'])} ({_f(mw['solve_all_batch_us'])}) batched | | |"
        )
        if "eaik" in r:
            e, ew = r["eaik"], r["eaik"]["wall"]
            lines.append(
                f"| {name} | EAIK {results['versions']['eaik']} (C++) | {_f(e['single_us'])} ({_f(ew['single_us'])}) | "
                f"{_f(e['loop_us'])} ({_f(ew['loop_us'])}) loop of `IK`; {_f(e['batch_1_thread_us'])} ({_f(ew['batch_1_thread_us'])}) "
                f"`IK_batched` 1 thread; {_f(e['batch_4_threads_us'])} ({_f(ew['batch_4_threads_us'])}) 4 threads | "
                f"{_f(e['distinct_mod_2pi_per_target'], '.2f')} | "
                f"{'every exact one' if e['all_exact_verified'] else 'NOT ALL'}; same sets as rmms: {e['same_solution_sets_as_rmms']:.1%} |"
            )
        if "rtb_ik_LM" in r:
            t = r["rtb_ik_LM"]
            lines.append(
                f"| {name} | Robotics Toolbox {results['versions']['roboticstoolbox']} `ik_LM` (C++) | {_f(t['single_us'])} "
                f"({_f(t['wall']['single_us'])}) | — | 1 | {t['verified_success']:.1%} of {t['targets']} succeed |"
            )
        if "ratios" in r:
            q = r["ratios"]
            lines.append(
                f"| {name} | **rmms ÷ EAIK** (CPU) | {_f(q['rmms_single_over_eaik_single'], '.1f')}× | "
                f"{_f(q['rmms_batch_over_eaik_best_batch'], '.2f')}× (vs EAIK's fastest) | | |"
            )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="200 targets on rmms_6dof and ur5 (seconds)")
    p.add_argument("--output", type=Path, help="write the results as JSON")
    args = p.parse_args(argv)
    cfg = MODES["quick" if args.quick else "full"]
    eaik_hp, eaik_why = optional("eaik.IK_HP")
    rtb, rtb_why = optional("roboticstoolbox")
    results: dict[str, Any] = {
        "script": "benchmarks/analytic.py" + (" --quick" if args.quick else ""),
        "machine": machine_info(),
        "versions": {
            "eaik": _version("eaik") if eaik_hp else f"not measured ({eaik_why})",
            "roboticstoolbox": _version("roboticstoolbox-python") if rtb else f"not measured ({rtb_why})",
        },
        "arms": {},
    }
    for name in cfg["arms"]:
        results["arms"][name] = bench_arm(name, cfg, eaik_hp, rtb)
        print(f"{name}: done", file=sys.stderr)
    results["machine"]["load_average_end"] = list(os.getloadavg()) if hasattr(os, "getloadavg") else None
    print(f"{results['script']}, {results['machine']['date']}, {results['machine']['cpu']} ({results['machine']['nproc']} CPUs, "
          f"load average {results['machine']['load_average_start'][0]:.1f} at the start), "
          f"numpy {np.__version__}; EAIK {results['versions']['eaik']}; Robotics Toolbox {results['versions']['roboticstoolbox']}")
    print()
    print(table(results))
    if args.output:
        args.output.write_text(json.dumps(results, indent=2) + "\n")
    return 0


def _version(dist: str) -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(dist)
    except PackageNotFoundError:
        return "installed (version unknown)"


if __name__ == "__main__":
    raise SystemExit(main())
