"""Gravity torque per configuration: rmms over a batch against Pinocchio called from Python, in one process.

    python benchmarks/dynamics.py              # 10,000 configurations, 7 rounds
    python benchmarks/dynamics.py --quick      # 1,000 configurations, 3 rounds

The arm is ``configs/rmms_7dof.yaml`` (7 revolute joints) with an illustrative body per module (a
box of 1 to 3 kg, seeded) and a 1 kg payload 5 cm beyond the tool point. The same configurations go
through:

* ``rmms numpy batch``: :func:`rmms_cli.dynamics.rnea.gravity_torque` on the whole (B, 7) batch;
* ``rmms numba batch``: :func:`rmms_cli.dynamics.compiled.gravity_torque_compiled` (skipped without
  numba; compiled before the timing, the compile time is printed apart);
* ``pinocchio per configuration``: ``pinocchio.computeGeneralizedGravity`` in a Python loop over the
  rows, on a ``pinocchio.Model`` of the same arm (joints placed by the DH link transforms, the rmms
  link inertials), which is how a Python program calls it one configuration at a time. Timed: the
  calls alone, without keeping the results.

Each figure is the median over the rounds of the CPU time of this process (``time.process_time``:
other load on the machine does not stretch it) divided by the batch size; the methods take turns in
each round. All three run on one thread. The torques are compared first: the run stops unless rmms
agrees with Pinocchio within 1e-9 relative.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from rmms_cli.dh.generation import generate_dh
from rmms_cli.dynamics.inertial import Inertial
from rmms_cli.dynamics.links import link_inertials
from rmms_cli.dynamics.rnea import gravity_torque
from rmms_cli.formats.load import load_assembly
from rmms_cli.kinematics.fk import link_matrices

REPO = Path(__file__).resolve().parent.parent
ARM = REPO / "configs" / "rmms_7dof.yaml"


def module_bodies(count: int, seed: int = 7) -> list[Inertial]:
    """Illustrative bodies: boxes of 1 to 3 kg, 5 to 15 cm sides, CoM within 5 cm of the module's input frame."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        mass = float(rng.uniform(1.0, 3.0))
        s2 = rng.uniform(0.05, 0.15, 3) ** 2
        out.append(Inertial(mass, rng.uniform(-0.05, 0.05, 3), mass / 12 * np.diag([s2[1] + s2[2], s2[0] + s2[2], s2[0] + s2[1]])))
    return out


def pinocchio_model(pin, dh, links):
    """The arm for Pinocchio: standard DH, joint i at frame i-1 (``A_i(q) = Rz(q) A_i(0)``), link i at ``A_i(0)`` in it."""
    model = pin.Model()
    A0 = link_matrices(dh, np.zeros(dh.n_joints))
    parent = 0
    for i in range(dh.n_joints):
        placement = dh.base if i == 0 else A0[i - 1]
        joint = pin.JointModelPZ() if dh.prismatic[i] else pin.JointModelRZ()
        parent = model.addJoint(parent, joint, pin.SE3(np.array(placement)), f"joint{i + 1}")
        body = links[i + 1]
        model.appendBodyToJoint(parent, pin.Inertia(body.mass, np.array(body.com), np.array(body.inertia)), pin.SE3(np.array(A0[i])))
    return model


def cpu_per_config(fn, batch: int) -> float:
    start = time.process_time()
    fn()
    return (time.process_time() - start) / batch


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=10_000, help="configurations per round (default 10000)")
    parser.add_argument("--rounds", type=int, default=7, help="rounds; the median is reported (default 7)")
    parser.add_argument("--quick", action="store_true", help="1000 configurations, 3 rounds")
    args = parser.parse_args(argv)
    batch, rounds = (1000, 3) if args.quick else (args.batch, args.rounds)

    try:
        import pinocchio as pin
    except ImportError as exc:
        print(f"pinocchio is not importable ({exc}): install `pin` (the test extra)", file=sys.stderr)
        return 1
    try:
        from rmms_cli.dynamics.compiled import gravity_torque_compiled
    except ImportError:
        gravity_torque_compiled = None

    assembly = load_assembly(ARM)
    dh = generate_dh(assembly.chain(), assembly.name)
    links = link_inertials(assembly, module_bodies(len(assembly.stages)), dh, Inertial(1.0, np.array([0.0, 0.0, 0.05])))
    model = pinocchio_model(pin, dh, links)
    data = model.createData()
    Q = np.random.default_rng(1).uniform(dh.limits[:, 0], dh.limits[:, 1], (batch, dh.n_joints))
    rows = list(Q)  # what a Python caller holds: one (7,) array per configuration

    def pinocchio_results() -> np.ndarray:
        return np.array([pin.computeGeneralizedGravity(model, data, q) for q in rows])

    def pinocchio_loop() -> None:  # timed: the calls alone (the results are not even kept)
        for q in rows:
            pin.computeGeneralizedGravity(model, data, q)

    methods = {"rmms numpy batch": lambda: gravity_torque(dh, links, Q)}
    compile_s = None
    if gravity_torque_compiled is not None:
        start = time.perf_counter()
        gravity_torque_compiled(dh, links, Q[:2])
        compile_s = time.perf_counter() - start
        methods["rmms numba batch"] = lambda: gravity_torque_compiled(dh, links, Q)
    methods["pinocchio per configuration"] = pinocchio_loop

    reference = pinocchio_results()
    scale = float(np.max(np.abs(reference)))
    for name, fn in methods.items():
        if fn is pinocchio_loop:
            continue
        gap = float(np.max(np.abs(fn() - reference))) / scale
        if gap > 1e-9:
            print(f"{name} disagrees with Pinocchio: max |dtau| / max |tau| = {gap:.2e}", file=sys.stderr)
            return 1

    times: dict[str, list[float]] = {name: [] for name in methods}
    for _ in range(rounds):
        for name, fn in methods.items():
            times[name].append(cpu_per_config(fn, batch))
    medians = {name: statistics.median(t) for name, t in times.items()}

    print(f"gravity torque, {assembly.name} ({dh.n_joints} joints), {batch} configurations, median of {rounds} rounds")
    print(f"python {platform.python_version()}, numpy {np.__version__}, pinocchio {pin.__version__}, {platform.machine()} {platform.processor() or ''}".rstrip())
    print("CPU time per configuration (one thread):")
    for name, value in medians.items():
        extra = f"   (compiled once before: {compile_s:.2f} s)" if name == "rmms numba batch" else ""
        print(f"  {name:<30} {value * 1e6:8.3f} us{extra}")
    if gravity_torque_compiled is None:
        print("  rmms numba batch               skipped: numba is not installed (the fast extra)")
    pin_time = medians["pinocchio per configuration"]
    for name, value in medians.items():
        if name.startswith("rmms"):
            print(f"  ratio {name} / pinocchio: {value / pin_time:.2f}x")
    print(f"agreement with pinocchio: max |dtau| / max |tau| <= 1e-9 (checked), max |tau| = {scale:.3f} N*m")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
