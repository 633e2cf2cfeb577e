"""Self-collision check of an arm per configuration: rmms over a batch (numpy) against coal called from Python.

    python benchmarks/collision.py             # 2,000 configurations, 5 rounds
    python benchmarks/collision.py --quick     # 200 configurations, 2 rounds

Arms: ``configs/rmms_7dof.yaml`` (10 modules, 7 joints) and a 7-module arm of the same catalog
(``roll_base pivot_c link_300 pivot_c link_200 wrist_pitch wrist_roll``), with the catalog's
illustrative primitives (``modules_db/rmms.yaml``); random joint values inside the limits (seeded).
Methods, taking turns in each round:

* ``rmms batch``: :func:`rmms_cli.collision.checks.arm_collides` on the whole (B, N) batch (self-collision
  and the floor; the pairs whose bounding balls are apart are not evaluated);
* ``rmms one``: the same on one configuration at a time (a Python loop: the cost of a call);
* ``coal one``: ``coal.collide`` on every pair the rmms model checks and the floor as a ``coal.Halfspace``,
  a Python loop over configurations and pairs, the poses from the same DH frames (skipped without coal).

Each figure is the median over the rounds of the CPU time of this process (``time.process_time``) divided
by the number of configurations. The answers are compared first: the run stops unless coal and rmms agree
on every configuration whose smallest |signed distance| is above 1e-6 m.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from machine import load, machine  # benchmarks/machine.py

from rmms_cli.collision.checks import ArmBodies, arm_bodies, arm_collides, distances
from rmms_cli.collision.primitives import Box, Capsule, Cylinder, Sphere
from rmms_cli.dh.generation import generate_dh
from rmms_cli.formats.load import load_assembly
from rmms_cli.formats.yaml_schema import parse_assembly
from rmms_cli.kinematics.fk import dh_frames

REPO = Path(__file__).resolve().parent.parent
SEVEN_MODULES = ["roll_base", "pivot_c", "link_300", "pivot_c", "link_200", "wrist_pitch", "wrist_roll"]


def arms() -> dict[str, ArmBodies]:
    """The two arms' collision models."""
    out = {}
    seven = load_assembly(str(REPO / "configs" / "rmms_7dof.yaml"))
    short = parse_assembly({"name": "seven_modules", "catalog": "modules_db/rmms.yaml", "sequence": SEVEN_MODULES},
                           "seven_modules.yaml", base_dir=REPO)
    for name, assembly in (("rmms_7dof (10 modules)", seven), ("7 modules", short)):
        out[name] = arm_bodies(assembly, generate_dh(assembly.chain(), assembly.name))
    return out


def configurations(bodies: ArmBodies, count: int, seed: int = 5) -> np.ndarray:
    """Random joint values inside the limits (±π where a joint has none)."""
    lim = np.clip(bodies.dh.limits, -np.pi, np.pi)
    return np.random.default_rng(seed).uniform(lim[:, 0], lim[:, 1], size=(count, len(lim)))


def coal_model(bodies: ArmBodies):
    """coal shapes of every primitive (each with its fixed placement in its link frame) and the floor."""
    import coal

    shapes = []
    for p in bodies.primitives:
        prim = p.primitive
        if isinstance(prim, Sphere):
            shape, T = coal.Sphere(prim.radius), np.eye(4)
            T[:3, 3] = prim.center
        elif isinstance(prim, (Capsule, Cylinder)):
            d = prim.b - prim.a
            L = float(np.linalg.norm(d))
            z = d / L if L > 0 else np.array([0.0, 0.0, 1.0])
            x = np.cross([1.0, 0, 0] if abs(z[0]) < 0.9 else [0, 1.0, 0], z)
            x /= np.linalg.norm(x)
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = np.stack([x, np.cross(z, x), z], axis=1), (prim.a + prim.b) / 2
            shape = coal.Capsule(prim.radius, L) if isinstance(prim, Capsule) else coal.Cylinder(prim.radius, L)
        else:
            assert isinstance(prim, Box)
            shape, T = coal.Box(*prim.size), prim.pose
        shapes.append((shape, np.array(T), p.link))
    return shapes, coal.Halfspace(np.array([0.0, 0.0, 1.0]), bodies.floor or 0.0)


def coal_collides(bodies: ArmBodies, model, Q: np.ndarray) -> np.ndarray:
    """The same check with coal, one configuration and one pair at a time."""
    import coal

    shapes, floor = model
    eye = coal.Transform3s()
    request = coal.CollisionRequest()
    out = np.zeros(len(Q), bool)
    for b, q in enumerate(Q):
        frames = dh_frames(bodies.dh, q)
        poses = [frames[link] @ T for _, T, link in shapes]
        tf = [coal.Transform3s(P[:3, :3], P[:3, 3]) for P in poses]
        hit = False
        for i, j in bodies.pairs:
            if coal.collide(shapes[i][0], tf[i], shapes[j][0], tf[j], request, coal.CollisionResult()):
                hit = True
                break
        if not hit:
            hit = any(coal.collide(s, tf[k], floor, eye, request, coal.CollisionResult()) for k, (s, _, link) in enumerate(shapes) if link > 0)
        out[b] = hit
    return out


def _cpu(f) -> float:
    t = time.process_time()
    f()
    return time.process_time() - t


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="200 configurations, 2 rounds")
    args = parser.parse_args(argv)
    count, rounds = (200, 2) if args.quick else (2000, 5)
    try:
        import coal
    except ImportError:
        coal = None
    print(f"{machine()}, load {load()}; Python {platform.python_version()}, numpy {np.__version__}"
          + (f", coal {coal.__version__}" if coal else ", coal not installed"))
    print(f"{count} configurations, {rounds} rounds, CPU µs per configuration (median)")
    print(f"{'arm':<24} {'primitives':>10} {'pairs':>6} {'rmms batch':>11} {'rmms one':>9} {'coal one':>9} {'colliding':>10}")
    for name, bodies in arms().items():
        Q = configurations(bodies, count)
        ours = arm_collides(bodies, Q)
        model = coal_model(bodies) if coal else None
        if model is not None:
            theirs = coal_collides(bodies, model, Q)
            clear = np.min(np.abs(distances(bodies, Q)), axis=1) > 1e-6
            bad = np.flatnonzero((ours != theirs) & clear)
            if bad.size:
                print(f"{name}: rmms and coal disagree at {bad.size} configurations, e.g. q = {Q[bad[0]].tolist()}")
                return 1
        single = Q[: max(20, count // 20)]
        times: dict[str, list[float]] = {"batch": [], "one": [], "coal": []}
        for _ in range(rounds):
            times["batch"].append(_cpu(lambda: arm_collides(bodies, Q)) / count)  # noqa: B023 - run at once
            times["one"].append(_cpu(lambda: [arm_collides(bodies, q) for q in single]) / len(single))  # noqa: B023
            if model is not None:
                times["coal"].append(_cpu(lambda: coal_collides(bodies, model, single)) / len(single))  # noqa: B023
        us = {k: f"{statistics.median(v) * 1e6:.0f}" if v else "-" for k, v in times.items()}
        print(f"{name:<24} {len(bodies.primitives):>10} {len(bodies.pairs):>6} {us['batch']:>11} {us['one']:>9} {us['coal']:>9} "
              f"{ours.mean():>9.0%}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
