"""Iteration counts of `rmms_cli.ik` on the shipped 6- and 7-DOF arms (paper: 3-4, and 4-5 near a singularity).

Random reachable targets: FK of random q inside the limits; the start is q plus a random
offset of 30-60 degrees in norm (random direction), brought inside the limits. Default settings
(sr, eps = 5e-7) and restarts=0, so that the counts are those of one Newton-Raphson run.
Also: the same with the paper's "four decimal places" (eps = 1e-4), and near-singular targets
(elbow within 2 degrees of stretched).

    python benchmarks/ik_iterations.py
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rmms_cli.arm import load_arm
from rmms_cli.ik import IKOptions, apply_limits, solve_batch
from rmms_cli.modular.assembly import modular_fk

REPO = Path(__file__).resolve().parent.parent
COUNT = 1000


def starts_away(arm, q, rng, lo_deg=30.0, hi_deg=60.0):
    d = rng.standard_normal(q.shape)
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    d *= np.radians(rng.uniform(lo_deg, hi_deg, (q.shape[0], 1)))
    return apply_limits(q + d, arm.dh.limits, arm.dh.prismatic)


def report(label, results):
    conv = np.array([r.converged for r in results])
    it = np.array([r.iterations for r in results])[conv]
    print(f"  {label:<34} converged {conv.mean():6.1%}   iterations median {np.median(it):4.0f}   90th pct {np.percentile(it, 90):4.0f}")


def main() -> None:
    for name, elbow in (("rmms_6dof", 2), ("rmms_7dof", 3)):
        arm = load_arm(str(REPO / "configs" / f"{name}.yaml"))
        rng = np.random.default_rng(0)
        lo, hi = arm.dh.limits[:, 0], arm.dh.limits[:, 1]
        q = lo + (hi - lo) * rng.random((COUNT, arm.n))
        T = modular_fk(arm.chain, q)
        q0 = starts_away(arm, q, rng)
        print(f"{name}: {COUNT} random reachable targets, start 30-60 deg away")
        report("default (eps 5e-7)", solve_batch(arm.dh, T, q0, IKOptions(restarts=0)))
        report("four decimals (eps 1e-4)", solve_batch(arm.dh, T, q0, IKOptions(restarts=0, eps=1e-4)))
        qs = q.copy()
        qs[:, elbow] = np.radians(rng.uniform(-2, 2, COUNT))  # elbow within 2 deg of stretched
        Ts = modular_fk(arm.chain, qs)
        q0s = starts_away(arm, qs, rng)
        report("near singular, default", solve_batch(arm.dh, Ts, q0s, IKOptions(restarts=0)))
        report("near singular, eps 1e-4", solve_batch(arm.dh, Ts, q0s, IKOptions(restarts=0, eps=1e-4)))


if __name__ == "__main__":
    main()
