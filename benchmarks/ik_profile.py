"""IK reliability and speed of rmms_cli.ik, next to Robotics Toolbox's C++ ``ets.ik_LM`` in the same process.

    python benchmarks/ik_profile.py                       # every arm, 1000 targets, 200 one at a time
    python benchmarks/ik_profile.py --arms panda,ur5 --targets 200 --single 100
    python benchmarks/ik_profile.py --no-rtb              # rmms alone
    python benchmarks/ik_profile.py --backend numpy       # only the numpy solver (default: both backends)

For every arm (Panda, UR5, Puma 560 from benchmarks/arms/, configs/rmms_6dof.yaml,
configs/rmms_7dof.yaml): ``--targets`` random reachable targets (modular FK of random
q inside the limits, fixed seed) and random starts inside the limits. Success is
checked independently of the solver: the modular FK of the rmms assembly (not the
DH FK the solver uses) within 1e-6·s m (s: the arm's length scale, ≤ 1 m for all
of them, so also within 1e-6 m) and 1e-6 rad of the target, every joint inside its
limits. Reported: success of ``solve_batch`` over all targets (default options,
seed 0) and its amortized time per target; median / p90 time of ``solve`` one
target at a time (the first ``--single`` targets), with its success; the same for
the toolbox's ``ets.ik_LM`` (tol 1e-14, default restarts, joint limits on) on the
same targets and starts, interleaved with the rmms single solves so that both see
the same machine load; the mean number of attempts (rmms: 1 + restarts used) and of
searches (RTB) per target. ``--profile`` also prints a cProfile of the single solves.

``--backend`` picks the solver backend of rmms_cli.ik (``numpy``: the pure-numpy
build of the kernel and the vectorized solver, via ``RMMS_IK_BACKEND=numpy``; ``numba``: the compiled
build of rmms_cli/ik/kernel.py, needs numba; ``both``, the default when numba is
installed: one line per backend and arm). The time of the first compiled solve
of the process (compile, or load of numba's on-disk cache) is printed once.

This is the IK engineer's measuring script; the side-by-side benchmark of the
whole package is benchmarks/compare.py.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(HERE))
if importlib.util.find_spec("rmms_cli") is None:
    sys.path.insert(0, str(REPO))

from rmms_cli import ik  # noqa: E402 - after the sys.path set-up above
from rmms_cli.arm import load_arm  # noqa: E402 - after the sys.path set-up above
from rmms_cli.ik import IKOptions, solve, solve_batch  # noqa: E402 - after the sys.path set-up above
from rmms_cli.modular.assembly import modular_fk  # noqa: E402 - after the sys.path set-up above
from rmms_cli.spatial import se3  # noqa: E402 - after the sys.path set-up above

ARMS = {
    "panda": HERE / "arms" / "panda.yaml",
    "ur5": HERE / "arms" / "ur5.yaml",
    "puma560": HERE / "arms" / "puma560.yaml",
    "rmms_6dof": REPO / "configs" / "rmms_6dof.yaml",
    "rmms_7dof": REPO / "configs" / "rmms_7dof.yaml",
}
RTB_TOL = 1e-14


def rtb_ets(name, arm):
    """The toolbox ETS of the arm, or None (not installed, or a DH table the C++ solver cannot take)."""
    try:
        import roboticstoolbox as rtb
        from spatialmath import SE3
    except Exception:  # noqa: BLE001 - any failure means "no toolbox row"
        return None
    if name in ("panda", "ur5", "puma560"):
        import make_arms

        return make_arms.rtb_robot(name).ets()
    dh = arm.dh
    if dh.convention != "standard" or dh.prismatic.any() or np.any(dh.theta != 0.0):
        return None
    lo, hi = dh.limits[:, 0], dh.limits[:, 1]
    links = [
        rtb.RevoluteDH(d=float(dh.d[i]), a=float(dh.a[i]), alpha=float(dh.alpha[i]), qlim=[float(lo[i]), float(hi[i])])
        for i in range(arm.n)
    ]
    robot = rtb.DHRobot(links, name=name, base=SE3(dh.base, check=False), tool=SE3(dh.tool, check=False))
    return robot.ets()


def random_q(arm, count, rng):
    lo, hi = arm.chain.limits[:, 0], arm.chain.limits[:, 1]
    lo = np.where(np.isfinite(lo), lo, -np.pi)
    hi = np.where(np.isfinite(hi), hi, np.pi)
    return lo + (hi - lo) * rng.random((count, arm.n))


def verify(arm, Q, targets):
    """(M,) independent check: modular FK within 1e-6·s m and 1e-6 rad, inside the limits."""
    Q = np.asarray(Q, dtype=float)
    T = modular_fk(arm.chain, Q)
    s = arm.dh.length_scale()
    pos = np.linalg.norm(T[:, :3, 3] - targets[:, :3, 3], axis=-1)
    ang = np.array([se3.rotation_angle(Rd @ R.T) for Rd, R in zip(targets[:, :3, :3], T[:, :3, :3])])
    lo, hi = arm.chain.limits[:, 0], arm.chain.limits[:, 1]
    inside = np.all((Q >= lo) & (Q <= hi), axis=-1)
    return (pos <= 1e-6 * min(s, 1.0)) & (ang <= 1e-6) & inside


def set_backend(backend):
    """Make rmms_cli.ik use the backend ``numpy`` or ``numba`` (checked with ik.backend())."""
    os.environ.pop(ik.NO_NUMBA_ENV, None)
    if backend == "numpy":
        os.environ[ik.BACKEND_ENV] = "numpy"
    else:
        os.environ.pop(ik.BACKEND_ENV, None)
    if ik.backend() != backend:
        raise SystemExit(f"backend {backend} is not available (is numba installed?)")


def first_compiled_call():
    """Seconds of the first compiled solve of the process (compile, or load of numba's cache)."""
    arm = load_arm(str(ARMS["rmms_6dof"]))
    t0 = time.perf_counter()
    solve(arm.dh, modular_fk(arm.chain, np.full(arm.n, 0.3)), None, IKOptions(restarts=1))
    return time.perf_counter() - t0


def run_arm(name, args, use_rtb, backend):
    set_backend(backend)
    arm = load_arm(str(ARMS[name]))
    rng = np.random.default_rng([args.seed, list(ARMS).index(name)])
    targets = modular_fk(arm.chain, random_q(arm, args.targets, rng))
    starts = random_q(arm, args.targets, rng)
    opts = IKOptions(seed=0)
    ets = rtb_ets(name, arm) if use_rtb else None

    solve_batch(arm.dh, targets[:64], starts[:64], opts)  # warm-up (64: also loads the compiled parallel kernel)
    t0 = time.perf_counter()
    res = solve_batch(arm.dh, targets, starts, opts)
    batch_s = time.perf_counter() - t0
    Qb = np.array([r.q for r in res])
    ok_b = verify(arm, Qb, targets)
    flags = np.array([r.converged for r in res])
    restarts = np.array([r.restarts_used for r in res])

    S = min(args.single, args.targets)
    t_rmms, t_rtb, q_rmms, q_rtb, a_rmms, a_rtb = [], [], [], [], [], []
    for k in range(S):
        t0 = time.perf_counter()
        r = solve(arm.dh, targets[k], starts[k], opts)
        t_rmms.append(time.perf_counter() - t0)
        q_rmms.append(r.q)
        a_rmms.append(r.restarts_used + 1)
        if ets is not None:
            t0 = time.perf_counter()
            sol = ets.ik_LM(targets[k], q0=starts[k], tol=RTB_TOL)
            t_rtb.append(time.perf_counter() - t0)
            q_rtb.append(sol.q)
            a_rtb.append(sol.searches)
    ok_s = verify(arm, np.array(q_rmms), targets[:S])
    us = np.array(t_rmms) * 1e6
    line = (
        f"{name:<10} {backend:<5} batch: {ok_b.mean():7.2%} verified ({(~ok_b).sum()} fail, flag lies {int(np.sum(flags & ~ok_b))}, "
        f"restarts>0 {int(np.sum(restarts > 0))}), {batch_s / args.targets * 1e6:6.1f} µs/target | "
        f"single ({S}): {ok_s.mean():7.2%}, median {np.median(us):6.0f} µs, p90 {np.percentile(us, 90):6.0f} µs, "
        f"{np.mean(a_rmms):4.2f} attempts"
    )
    out = {"name": name, "backend": backend, "batch_success": ok_b.mean(), "batch_us": batch_s / args.targets * 1e6,
           "single_success": ok_s.mean(), "single_median": np.median(us), "single_p90": np.percentile(us, 90)}
    if t_rtb:
        ok_r = verify(arm, np.array(q_rtb), targets[:S])
        ur = np.array(t_rtb) * 1e6
        med = np.median(ur)
        line += (
            f" | RTB: {ok_r.mean():7.2%}, median {med:5.0f} µs, p90 {np.percentile(ur, 90):5.0f} µs, {np.mean(a_rtb):4.2f} searches"
            f" | ratios single {np.median(us) / med:4.2f}, batch {batch_s / args.targets * 1e6 / med:4.2f}"
        )
        out.update(rtb_success=ok_r.mean(), rtb_median=med, rtb_p90=np.percentile(ur, 90))
    print(line, flush=True)
    if args.failures and (~ok_b).any():
        for b in np.flatnonzero(~ok_b):
            r = res[b]
            print(f"    fail target {b}: converged={r.converged} restarts={r.restarts_used} pos={r.position_error:.2e} "
                  f"rot={r.orientation_error:.2e} omega={r.manipulability:.2e}")
    return out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--arms", default=",".join(ARMS))
    p.add_argument("--targets", type=int, default=1000)
    p.add_argument("--single", type=int, default=200)
    p.add_argument("--seed", type=int, default=2024)
    p.add_argument("--no-rtb", action="store_true")
    p.add_argument("--failures", action="store_true", help="list the failed targets")
    p.add_argument("--profile", action="store_true", help="cProfile of the single solves of the first arm")
    p.add_argument("--backend", choices=("numpy", "numba", "both"), default=None,
                   help="solver backend(s) of rmms_cli.ik (default: both when numba is installed, else numpy)")
    args = p.parse_args(argv)
    names = [a.strip() for a in args.arms.split(",") if a.strip()]
    numba_ok = importlib.util.find_spec("numba") is not None
    backend = args.backend or ("both" if numba_ok else "numpy")
    backends = ["numpy", "numba"] if backend == "both" else [backend]
    if "numba" in backends:
        set_backend("numba")
        print(f"numba first compiled solve: {first_compiled_call():.2f} s (compile, or load of the cache)", flush=True)
    if args.profile:
        import cProfile
        import pstats

        set_backend(backends[-1])
        arm = load_arm(str(ARMS[names[0]]))
        rng = np.random.default_rng([args.seed, list(ARMS).index(names[0])])
        targets = modular_fk(arm.chain, random_q(arm, args.single, rng))
        starts = random_q(arm, args.single, rng)
        opts = IKOptions(seed=0)
        prof = cProfile.Profile()
        prof.enable()
        its = 0
        for k in range(args.single):
            its += solve(arm.dh, targets[k], starts[k], opts).iterations
        prof.disable()
        pstats.Stats(prof).sort_stats("tottime").print_stats(25)
        return 0
    for name in names:
        for b in backends:
            run_arm(name, args, not args.no_rtb, b)
    return 0


if __name__ == "__main__":
    sys.exit(main())
