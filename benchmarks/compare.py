"""rmms against Robotics Toolbox for Python, side by side in one process.

    pip install '.[bench]'                 # roboticstoolbox-python==1.5.0 (works with numpy 2)
    python benchmarks/compare.py           # full run, prints the tables
    python benchmarks/compare.py --output benchmarks/results.json   # ... and writes the results (the tracked copy)
    python benchmarks/compare.py --quick --output /tmp/rmms-bench-quick.json

Arms: the Panda, UR5 and Puma 560 of ``benchmarks/arms`` (written from the
toolbox's DH models by ``benchmarks/make_arms.py``) and ``configs/rmms_7dof.yaml``
(turned into a toolbox ``DHRobot`` from rmms' generated DH table). Before
timing anything the script checks that both libraries give the same FK for
every arm.

For every arm, with fixed seeds and the same inputs for both libraries:

* FK: median time of one ``fk(dh, q)`` against ``ets.eval(q)``, and batched
  throughput of ``fk(dh, Q)`` against ``ets.eval(Q)`` for Q of shape (M, n).
* IK (when ``rmms_cli.ik`` exists): random reachable targets (FK of random q
  inside the limits) and random starts inside the limits; rmms ``solve`` one
  target at a time and ``solve_batch`` over all of them (default options,
  seed 0) against the toolbox's C++ ``ets.ik_LM`` (default restarts, joint
  limits on, ``tol`` = :data:`RTB_TOL`). Success is verified independently of
  both solvers: the modular FK of the rmms assembly (not the DH FK either
  solver uses) must be within 1e-6 m and 1e-6 rad of the target, with every
  joint inside its limits.
* Start-up: wall time of a fresh ``rmms dh configs/rmms_7dof.yaml`` process
  against ``python -c "import roboticstoolbox"`` (median of several runs).

Every figure is reported with its ratio rmms ÷ toolbox from the same run.
Without Robotics Toolbox the script measures rmms alone and says so; without
``rmms_cli.ik`` it measures FK and start-up only and says so.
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
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(HERE))
if importlib.util.find_spec("rmms_cli") is None:  # running from a checkout without installing
    sys.path.insert(0, str(REPO))

from rmms_cli.dh.generation import generate_dh  # noqa: E402 - after the sys.path set-up above
from rmms_cli.dh.table import DHTable  # noqa: E402 - after the sys.path set-up above
from rmms_cli.formats.load import load_assembly  # noqa: E402 - after the sys.path set-up above
from rmms_cli.kinematics.fk import fk  # noqa: E402 - after the sys.path set-up above
from rmms_cli.modular.assembly import ModularChain, modular_fk  # noqa: E402 - after the sys.path set-up above

ARMS = {
    "panda": HERE / "arms" / "panda.yaml",
    "ur5": HERE / "arms" / "ur5.yaml",
    "puma560": HERE / "arms" / "puma560.yaml",
    "rmms_7dof": REPO / "configs" / "rmms_7dof.yaml",
}
#: The toolbox's ``tol`` bounds E = ½ eᵀe (e: position m, rotation rad). Its default, 1e-6, allows
#: |e| up to 1.4e-3, so we ask for 1e-14 (|e| ≤ 1.4e-7), which passes the 1e-6 m / 1e-6 rad check.
RTB_TOL = 1e-14
#: Success thresholds of the independent check (m, rad) and the slack on joint limits (rad or m).
POS_TOL, ROT_TOL, LIMIT_SLACK = 1e-6, 1e-6, 1e-12
SEED = 2024

MODES = {
    #        single FK calls, batch FK poses, batch repeats, IK targets (batch), batch IK repeats, IK targets (single), start-up runs
    "full": dict(fk_single=20000, fk_batch=100_000, fk_repeats=15, ik_batch=1000, ik_batch_repeats=5, ik_single=200, startup_runs=10),
    "quick": dict(fk_single=2000, fk_batch=10_000, fk_repeats=5, ik_batch=20, ik_batch_repeats=1, ik_single=5, startup_runs=3),
}


# ----------------------------------------------------------------------------- environment


def machine_info() -> dict[str, Any]:
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    info: dict[str, Any] = {
        "date": _dt.datetime.now().astimezone().isoformat(timespec="seconds"),
        "nproc": os.cpu_count(),
        "cpu": cpu,
        "platform": platform.platform(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "load_average_start": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
        "env": {k: os.environ.get(k) for k in ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS")},
    }
    try:
        from threadpoolctl import threadpool_info

        info["blas"] = [
            {k: d.get(k) for k in ("internal_api", "version", "architecture", "num_threads")} for d in threadpool_info()
        ]
    except ImportError:
        info["blas"] = "threadpoolctl not installed"
    return info


def import_rtb():
    """The toolbox module, or None when it is not installed (or does not import)."""
    try:
        import roboticstoolbox as rtb
    except Exception as exc:  # noqa: BLE001 - any failure means "measure rmms alone"
        return None, f"{type(exc).__name__}: {exc}"
    return rtb, None


# ----------------------------------------------------------------------------- arms


class Arm:
    """One arm in both libraries: rmms chain and DH table, and the toolbox ETS (or None)."""

    def __init__(self, name: str, path: Path, rtb: Any):
        asm = load_assembly(path)
        self.name = name
        self.chain: ModularChain = asm.chain()
        self.dh: DHTable = generate_dh(self.chain, asm.name)
        self.n = self.chain.n_joints
        self.lo, self.hi = self.chain.limits[:, 0], self.chain.limits[:, 1]
        self.robot = None
        self.ets = None
        if rtb is not None:
            self.robot = self._rtb_robot(rtb)
            self.ets = self.robot.ets()

    def _rtb_robot(self, rtb: Any):
        if self.name in ("panda", "ur5", "puma560"):
            import make_arms

            return make_arms.rtb_robot(self.name)
        # rmms_7dof: a toolbox DHRobot from rmms' standard DH table.
        from spatialmath import SE3

        dh = self.dh
        if dh.convention != "standard" or dh.prismatic.any():
            raise SystemExit(f"{self.name}: only revolute standard DH tables can be turned into a toolbox robot")
        if np.any(dh.theta != 0.0):
            # The toolbox's C++ ik_LM cannot use joint offsets (ETS docs); keep the comparison honest.
            raise SystemExit(f"{self.name}: DH table has joint offsets, which the toolbox's C++ solver cannot use")
        links = [
            rtb.RevoluteDH(d=float(dh.d[i]), a=float(dh.a[i]), alpha=float(dh.alpha[i]), qlim=[float(self.lo[i]), float(self.hi[i])])
            for i in range(self.n)
        ]
        return rtb.DHRobot(links, name=self.name, base=SE3(dh.base, check=False), tool=SE3(dh.tool, check=False))

    def random_q(self, count: int, rng: np.random.Generator) -> np.ndarray:
        lo = np.where(np.isfinite(self.lo), self.lo, -math.pi)
        hi = np.where(np.isfinite(self.hi), self.hi, math.pi)
        return rng.uniform(lo, hi, size=(count, self.n))


def fk_agreement(arm: Arm, rng: np.random.Generator) -> dict[str, float]:
    """Largest |FK| differences: rmms DH FK vs modular FK, and toolbox ETS vs modular FK (unitless / m)."""
    Q = arm.random_q(500, rng)
    truth = modular_fk(arm.chain, Q)
    out = {"rmms_dh_vs_modular": float(np.abs(fk(arm.dh, Q) - truth).max())}
    if arm.ets is not None:
        out["rtb_vs_modular"] = float(np.abs(arm.ets.eval(Q) - truth).max())
    return out


# ----------------------------------------------------------------------------- timing helpers


def per_call_seconds(func: Callable[[np.ndarray], Any], inputs: np.ndarray, rounds: int = 5) -> float:
    """Median over ``rounds`` of (time to call func on every row of inputs) / rows, seconds."""
    per = []
    rows = list(inputs)
    for _ in range(rounds):
        t0 = time.perf_counter()
        for q in rows:
            func(q)
        per.append((time.perf_counter() - t0) / len(rows))
    return statistics.median(per)


def median_seconds(func: Callable[[], Any], repeats: int) -> float:
    func()  # warm-up (allocations, caches)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        func()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def ratio(a: float | None, b: float | None) -> float | None:
    return None if a is None or b is None or b == 0 else a / b


# ----------------------------------------------------------------------------- FK


def bench_fk(arm: Arm, cfg: dict, rng: np.random.Generator) -> dict[str, Any]:
    Qs = arm.random_q(cfg["fk_single"] // 5, rng)
    Qb = arm.random_q(cfg["fk_batch"], rng)
    single_rmms = per_call_seconds(lambda q: fk(arm.dh, q), Qs)
    batch_rmms = median_seconds(lambda: fk(arm.dh, Qb), cfg["fk_repeats"])
    out: dict[str, Any] = {
        "single_us": {"rmms": single_rmms * 1e6},
        "batch": {"poses": int(Qb.shape[0]), "rmms_poses_per_s": Qb.shape[0] / batch_rmms},
    }
    if arm.ets is not None:
        ets = arm.ets
        single_rtb = per_call_seconds(lambda q: ets.eval(q), Qs)
        batch_rtb = median_seconds(lambda: ets.eval(Qb), cfg["fk_repeats"])
        out["single_us"]["rtb"] = single_rtb * 1e6
        out["single_us"]["ratio"] = ratio(single_rmms, single_rtb)
        out["batch"]["rtb_poses_per_s"] = Qb.shape[0] / batch_rtb
        out["batch"]["ratio"] = ratio(batch_rtb, batch_rmms)  # throughput rmms ÷ toolbox
        # the two libraries computed the same poses
        out["batch"]["max_abs_difference"] = float(np.abs(fk(arm.dh, Qb[:1000]) - ets.eval(Qb[:1000])).max())
    return out


# ----------------------------------------------------------------------------- IK


def verify(arm: Arm, q: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """(M,) True where modular FK of q is within POS_TOL / ROT_TOL of the target and q is inside the limits."""
    q = np.asarray(q, dtype=float)
    finite = np.all(np.isfinite(q), axis=-1)
    q = np.where(np.isfinite(q), q, 0.0)
    F = modular_fk(arm.chain, q)
    dp = np.linalg.norm(F[:, :3, 3] - targets[:, :3, 3], axis=-1)
    R = np.einsum("bji,bjk->bik", F[:, :3, :3], targets[:, :3, :3])  # F^T T
    vee = np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]], axis=-1)
    angle = np.arctan2(0.5 * np.linalg.norm(vee, axis=-1), 0.5 * (np.trace(R, axis1=1, axis2=2) - 1.0))
    inside = np.all((q >= arm.lo - LIMIT_SLACK) & (q <= arm.hi + LIMIT_SLACK), axis=-1)
    return finite & (dp <= POS_TOL) & (np.abs(angle) <= ROT_TOL) & inside


def summary(times: list[float], ok: np.ndarray) -> dict[str, Any]:
    t = np.asarray(times) * 1e6
    return {
        "targets": int(ok.size),
        "success": float(ok.mean()) if ok.size else None,
        "median_us": float(np.median(t)) if t.size else None,
        "p90_us": float(np.percentile(t, 90)) if t.size else None,
    }


def bench_ik(arm: Arm, ik: Any, cfg: dict, rng: np.random.Generator) -> dict[str, Any]:
    M = cfg["ik_batch"]
    targets = modular_fk(arm.chain, arm.random_q(M, rng))
    starts = arm.random_q(M, rng)
    options = ik.IKOptions(seed=0)
    out: dict[str, Any] = {"options_rmms": "IKOptions(seed=0) (defaults otherwise)", "backend": ik_backend(ik)}
    ik.solve(arm.dh, targets[0], starts[0], options)  # warm-up: loads (or compiles) the numba kernels
    ik.solve_batch(arm.dh, targets[:64], starts[:64], options)  # 64+ targets: the parallel kernel too

    # rmms, one target at a time (the first ik_single targets).
    S = min(cfg["ik_single"], M)
    times, qs = [], []
    for k in range(S):
        t0 = time.perf_counter()
        res = ik.solve(arm.dh, targets[k], starts[k], options)
        times.append(time.perf_counter() - t0)
        qs.append(res.q)
    out["rmms_single"] = summary(times, verify(arm, np.array(qs), targets[:S]))

    # rmms, all targets in one batch (median of a few runs: the same answers every time).
    runs = []
    for _ in range(cfg.get("ik_batch_repeats", 1)):
        t0 = time.perf_counter()
        results = ik.solve_batch(arm.dh, targets, starts, options)
        runs.append(time.perf_counter() - t0)
    elapsed = statistics.median(runs)
    ok = verify(arm, np.array([r.q for r in results]), targets)
    out["rmms_batch"] = {
        "targets": M,
        "success": float(ok.mean()),
        "reported_converged": float(np.mean([r.converged for r in results])),
        "amortized_us": elapsed / M * 1e6,
    }

    if arm.ets is not None:
        times, qs, reported = [], [], []
        for k in range(M):
            t0 = time.perf_counter()
            sol = arm.ets.ik_LM(targets[k], q0=starts[k], tol=RTB_TOL)
            times.append(time.perf_counter() - t0)
            qs.append(sol.q)
            reported.append(bool(sol.success))
        rtb_ok = verify(arm, np.array(qs), targets)
        out["rtb"] = summary(times, rtb_ok)
        out["rtb"]["reported_success"] = float(np.mean(reported))
        out["rtb"]["options"] = f"ets.ik_LM(tol={RTB_TOL:g}), defaults otherwise (ilimit=30, slimit=100, joint_limits=True)"
        rtb_med = out["rtb"]["median_us"]
        # one target at a time: against the toolbox on the same S targets
        out["rtb_first"] = summary(times[:S], rtb_ok[:S])
        out["ratios"] = {
            "single_median": ratio(out["rmms_single"]["median_us"], out["rtb_first"]["median_us"]),
            "single_p90": ratio(out["rmms_single"]["p90_us"], out["rtb_first"]["p90_us"]),
            "batch_amortized_vs_rtb_median": ratio(out["rmms_batch"]["amortized_us"], rtb_med),
        }
    return out


def ik_backend(ik: Any) -> str:
    """The backend rmms_cli.ik runs now: "numba" (the optional ``fast`` extra) or "numpy"."""
    return ik.backend() if hasattr(ik, "backend") else "numpy"


def ik_backends(ik: Any) -> list[str]:
    """Every backend to measure: the compiled one (when numba is installed) and always the numpy one."""
    return ["numba", "numpy"] if ik_backend(ik) == "numba" else ["numpy"]


class use_backend:
    """Context manager: run rmms_cli.ik on the given backend (through its RMMS_IK_BACKEND switch)."""

    def __init__(self, name: str) -> None:
        self.name = name

    def __enter__(self) -> None:
        self.saved = os.environ.get("RMMS_IK_BACKEND")
        os.environ["RMMS_IK_BACKEND"] = self.name

    def __exit__(self, *exc: object) -> None:
        if self.saved is None:
            os.environ.pop("RMMS_IK_BACKEND", None)
        else:
            os.environ["RMMS_IK_BACKEND"] = self.saved


# ----------------------------------------------------------------------------- start-up


def startup(cfg: dict, have_rtb: bool) -> dict[str, Any]:
    """Wall time of fresh processes (seconds, median of cfg['startup_runs'] after one warm-up).

    The processes cache bytecode in a temporary PYTHONPYCACHEPREFIX even where the
    environment sets PYTHONDONTWRITEBYTECODE (as this sandbox does), as an ordinary
    installation would; the toolbox's bytecode is treated the same way.
    """
    py = sys.executable
    script = Path(py).with_name("rmms")
    rmms = [str(script)] if script.exists() else [py, "-m", "rmms_cli.cli"]
    commands = {
        "python -c pass": [py, "-c", "pass"],
        "rmms dh configs/rmms_7dof.yaml": rmms + ["dh", "configs/rmms_7dof.yaml"],
        "rmms fk configs/rmms_7dof.yaml --q ...": rmms + ["fk", "configs/rmms_7dof.yaml", "--q", "10 20 30 40 50 60 70"],
        "rmms dh configs/rmms_7dof.yaml --json": rmms + ["dh", "configs/rmms_7dof.yaml", "--json"],
    }
    if have_rtb:
        commands['python -c "import roboticstoolbox"'] = [py, "-c", "import roboticstoolbox"]
    out: dict[str, Any] = {"runs": cfg["startup_runs"], "command_prefix": " ".join(rmms), "seconds": {}}
    with tempfile.TemporaryDirectory(prefix="rmms-bench-pyc-") as cache:
        env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
        env["PYTHONPYCACHEPREFIX"] = cache
        for label, cmd in commands.items():
            subprocess.run(cmd, cwd=REPO, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)
            times = []
            for _ in range(cfg["startup_runs"]):
                t0 = time.perf_counter()
                subprocess.run(cmd, cwd=REPO, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)
                times.append(time.perf_counter() - t0)
            out["seconds"][label] = statistics.median(times)
    s = out["seconds"]
    if have_rtb:
        out["ratio_dh_vs_import_rtb"] = ratio(s["rmms dh configs/rmms_7dof.yaml"], s['python -c "import roboticstoolbox"'])
    return out


# ----------------------------------------------------------------------------- report


def targets_check(results: dict[str, Any]) -> list[dict[str, Any]]:
    """Issue 6's targets, each with the measured value and whether it is met (None: not measured)."""
    rows = []
    for name, arm in results["arms"].items():
        fkb = arm["fk"]["batch"]
        if name in ("panda", "rmms_7dof") and "ratio" in fkb:
            rows.append({"target": f"{name}: batch FK >= 2x toolbox ets.eval", "value": fkb["ratio"], "met": fkb["ratio"] >= 2.0})
        for backend, ikr in arm.get("ik", {}).items():
            tag = f"{name} [{backend}]"
            succ = ikr["rmms_batch"]["success"]
            rows.append({"target": f"{tag}: IK success 100% ({ikr['rmms_batch']['targets']} targets, batch)", "value": succ, "met": succ == 1.0})
            succ1 = ikr["rmms_single"]["success"]
            rows.append({"target": f"{tag}: IK success 100% ({ikr['rmms_single']['targets']} targets, one at a time)", "value": succ1, "met": succ1 == 1.0})
            if "ratios" in ikr:
                r = ikr["ratios"]
                rows.append({"target": f"{tag}: batch IK amortized <= 1/5 toolbox median", "value": r["batch_amortized_vs_rtb_median"], "met": r["batch_amortized_vs_rtb_median"] <= 0.2})
                rows.append({"target": f"{tag}: single IK median <= 2x toolbox median", "value": r["single_median"], "met": r["single_median"] <= 2.0})
    st = results.get("startup", {})
    if st.get("ratio_dh_vs_import_rtb") is not None:
        rows.append({"target": "rmms dh start-up <= 1/4 of import roboticstoolbox", "value": st["ratio_dh_vs_import_rtb"], "met": st["ratio_dh_vs_import_rtb"] <= 0.25})
    for label in ("rmms dh configs/rmms_7dof.yaml", "rmms fk configs/rmms_7dof.yaml --q ..."):
        if label in st.get("seconds", {}):
            v = st["seconds"][label]
            rows.append({"target": f"{label.split(' configs')[0]} well under 0.5 s", "value": v, "met": v < 0.5})
    return rows


def _f(x: float | None, fmt: str) -> str:
    return "–" if x is None else format(x, fmt)


def table(results: dict[str, Any]) -> str:
    """Markdown table of the results."""
    lines = [
        "| arm | measure | rmms | Robotics Toolbox | rmms ÷ RTB |",
        "|---|---|---:|---:|---:|",
    ]
    for name, arm in results["arms"].items():
        f = arm["fk"]
        lines.append(f"| {name} | FK, one pose (µs) | {_f(f['single_us']['rmms'], '.1f')} | {_f(f['single_us'].get('rtb'), '.1f')} | {_f(f['single_us'].get('ratio'), '.2f')} |")
        b = f["batch"]
        lines.append(
            f"| {name} | FK, batch of {b['poses']:,} (M poses/s) | {_f(b['rmms_poses_per_s'] / 1e6, '.2f')} | "
            f"{_f(b.get('rtb_poses_per_s', None) and b['rtb_poses_per_s'] / 1e6, '.2f')} | {_f(b.get('ratio'), '.2f')} |"
        )
        for backend, ikr in arm.get("ik", {}).items():
            s, bt, r = ikr["rmms_single"], ikr["rmms_batch"], ikr.get("rtb", {})
            ra = ikr.get("ratios", {})
            lines.append(
                f"| {name} | IK [{backend}] success, verified ({bt['targets']} targets; rmms batch / RTB) | {bt['success'] * 100:.1f}% | "
                f"{_f(r.get('success') and r['success'] * 100, '.1f')}{'%' if r else ''} | |"
            )
            lines.append(
                f"| {name} | IK [{backend}] success, verified (rmms one at a time, first {s['targets']}) | {s['success'] * 100:.1f}% | | |"
            )
            r1 = ikr.get("rtb_first", {})  # the toolbox on the same targets as rmms' one-at-a-time run
            lines.append(f"| {name} | IK [{backend}] one target, median (µs) | {_f(s['median_us'], '.0f')} | {_f(r1.get('median_us'), '.0f')} | {_f(ra.get('single_median'), '.1f')} |")
            lines.append(f"| {name} | IK [{backend}] one target, p90 (µs) | {_f(s['p90_us'], '.0f')} | {_f(r1.get('p90_us'), '.0f')} | {_f(ra.get('single_p90'), '.1f')} |")
            lines.append(
                f"| {name} | IK [{backend}] batch, amortized per target (µs; RTB: its one-target median) | {_f(bt['amortized_us'], '.0f')} | "
                f"{_f(r.get('median_us'), '.0f')} | {_f(ra.get('batch_amortized_vs_rtb_median'), '.1f')} |"
            )
    st = results.get("startup")
    if st:
        s = st["seconds"]
        rtb_import = s.get('python -c "import roboticstoolbox"')
        for label, v in s.items():
            if label.startswith("rmms"):
                rtb_cell = "–" if rtb_import is None else f"{rtb_import:.3f} (`import roboticstoolbox`)"
                lines.append(f"| – | start-up: `{label}` (s) | {v:.3f} | {rtb_cell} | {_f(ratio(v, rtb_import), '.2f')} |")
        lines.append(f"| – | start-up: `python -c pass` (s) | {s['python -c pass']:.3f} | | |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="few poses and targets (CI smoke run, well under a minute)")
    parser.add_argument("--output", type=Path, default=None, help="also write the results as JSON here (default: none; the tracked copy is benchmarks/results.json)")
    parser.add_argument("--arms", default=",".join(ARMS), help=f"comma-separated subset of {', '.join(ARMS)}")
    parser.add_argument("--targets", type=int, default=None, help="IK targets (batch and toolbox)")
    parser.add_argument("--single-targets", type=int, default=None, help="IK targets solved one at a time by rmms")
    parser.add_argument("--no-rtb", action="store_true", help="measure rmms alone even if Robotics Toolbox is installed")
    args = parser.parse_args(argv)

    mode = "quick" if args.quick else "full"
    cfg = dict(MODES[mode])
    if args.targets is not None:
        cfg["ik_batch"] = args.targets
    if args.single_targets is not None:
        cfg["ik_single"] = args.single_targets
    output = args.output
    names = [a.strip() for a in args.arms.split(",") if a.strip()]
    unknown = [a for a in names if a not in ARMS]
    if unknown:
        parser.error(f"unknown arm(s) {', '.join(unknown)}; choose from {', '.join(ARMS)}")

    t_start = time.perf_counter()
    notes: list[str] = []
    rtb, why = (None, "--no-rtb given") if args.no_rtb else import_rtb()
    if rtb is None:
        notes.append(f"Robotics Toolbox not available ({why}): rmms figures only, no ratios.")
    try:
        ik = importlib.import_module("rmms_cli.ik")
        if not all(hasattr(ik, a) for a in ("solve", "solve_batch", "IKOptions")):
            raise ImportError("rmms_cli.ik lacks solve/solve_batch/IKOptions")
    except ImportError as exc:
        ik = None
        notes.append(f"rmms_cli.ik not available ({exc}): FK and start-up only.")

    results: dict[str, Any] = {
        "mode": mode,
        "config": cfg,
        "seed": SEED,
        "machine": machine_info(),
        "versions": {"roboticstoolbox": getattr(rtb, "__version__", None) if rtb else None},
        "success_check": f"modular FK within {POS_TOL:g} m and {ROT_TOL:g} rad of the target, joints inside limits (+{LIMIT_SLACK:g})",
        "notes": notes,
        "arms": {},
    }
    for note in notes:
        print(f"note: {note}")
    for name in names:
        rng = np.random.default_rng([SEED, list(ARMS).index(name)])
        arm = Arm(name, ARMS[name], rtb)
        entry: dict[str, Any] = {"n_joints": arm.n, "fk_agreement": fk_agreement(arm, rng)}
        worst = max(entry["fk_agreement"].values())
        if worst > 1e-9:
            raise SystemExit(f"{name}: the libraries' FK differ by {worst:.3g}; the arms are not the same")
        print(f"{name}: {arm.n} joints, FK agreement {worst:.1e}; timing FK ...", flush=True)
        entry["fk"] = bench_fk(arm, cfg, rng)
        if ik is not None:
            print(f"{name}: IK ({cfg['ik_batch']} targets, {min(cfg['ik_single'], cfg['ik_batch'])} one at a time) ...", flush=True)
            entry["ik"] = {}
            for backend in ik_backends(ik):
                with use_backend(backend):
                    # the same targets and starts for every backend
                    entry["ik"][backend] = bench_ik(arm, ik, cfg, np.random.default_rng([SEED, list(ARMS).index(name), 1]))
        results["arms"][name] = entry
    print("start-up ...", flush=True)
    results["startup"] = startup(cfg, rtb is not None)
    results["targets_issue6"] = targets_check(results)
    results["machine"]["load_average_end"] = list(os.getloadavg()) if hasattr(os, "getloadavg") else None
    results["elapsed_s"] = time.perf_counter() - t_start

    m = results["machine"]
    print()
    print(f"{m['date']}, {m['cpu']}, nproc {m['nproc']}, Python {m['python']}, numpy {m['numpy']}, "
          f"Robotics Toolbox {results['versions']['roboticstoolbox'] or 'not installed'} ({mode} mode)")
    for note in notes:
        print(f"note: {note}")
    print(table(results))
    print()
    for row in results["targets_issue6"]:
        print(f"{'met    ' if row['met'] else 'NOT met'}  {row['target']}: {row['value']:.3g}")
    if output is not None:
        output.parent.mkdir(parents=True, exist_ok=True)
        output.write_text(json.dumps(results, indent=2, allow_nan=False) + "\n")
        print(f"\nwrote {output} ({results['elapsed_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
