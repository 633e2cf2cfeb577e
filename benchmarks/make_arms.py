"""Write the benchmark arms (benchmarks/arms/*.yaml) from Robotics Toolbox's DH models.

    pip install 'roboticstoolbox-python==1.5.0'     # or: pip install '.[bench]'
    python benchmarks/make_arms.py                  # rewrites benchmarks/arms/{panda,ur5,puma560}.yaml

Each DH row of ``rtb.models.DH.Panda()``, ``UR5()`` and ``Puma560()`` becomes one
rmms joint module whose ``Jo``/``Ju`` reproduce the row exactly:

* standard row ``Rz(q + offset) Tz(d) Tx(a) Rx(alpha)``:
  ``Jo = I``, ``Ju = Rot(z, offset) Trans(0, 0, d) Trans(a, 0, 0) Rot(x, alpha)``;
* modified row ``Rx(alpha) Tx(a) Rz(q + offset) Tz(d)`` (the Panda):
  ``Jo = Rot(x, alpha) Trans(a, 0, 0)``, ``Ju = Rot(z, offset) Trans(0, 0, d)``,

so that rmms' modular FK (``Jo · Rz(q) · Ju`` per module) is the same product
as the toolbox's. Joint limits are the models' ``qlim``; base and tool are the
models' ``base`` and ``tool``. Values are written with ``repr`` (exact round
trip) in metres and radians.

One deliberate correction: the toolbox's UR5 has ``d1 = 0.089459`` where
Universal Robots publishes ``d1 = 0.089159`` m (the value used by every other
UR5 source); :data:`CORRECTIONS` fixes it. :func:`rtb_robot` builds the
toolbox arm from the same corrected rows, so the benchmark compares the same
arm in both libraries. The script checks, before writing anything, that the
rmms FK of every written file equals the toolbox FK at random joint values.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ARMS_DIR = Path(__file__).resolve().parent / "arms"

#: file stem -> name of the class in ``roboticstoolbox.models.DH``.
MODELS = {"panda": "Panda", "ur5": "UR5", "puma560": "Puma560"}

#: file stem -> {(row index, field): value}; see the module docstring.
CORRECTIONS: dict[str, dict[tuple[int, str], float]] = {
    "ur5": {(0, "d"): 0.089159},
}

NOTES = {
    "panda": "Franka Emika Panda, modified (Craig) DH as in Franka's documentation; tool = the toolbox's hand offset.",
    "ur5": "Universal Robots UR5, standard DH. d1 = 0.089159 m as published by Universal Robots "
    "(Robotics Toolbox 1.5.0 has 0.089459); limits are the toolbox's default qlim of +-pi.",
    "puma560": "Unimation Puma 560, standard DH per Corke (Robotics Toolbox), shoulder 26.45 in above the mounting surface.",
}


@dataclass(frozen=True)
class DHRow:
    """One DH row in SI units: joint q enters as theta = q + offset (all revolute here)."""

    d: float
    a: float
    alpha: float
    offset: float
    qlim: tuple[float, float]


@dataclass(frozen=True)
class DHModel:
    """A toolbox DH model as plain numbers."""

    stem: str
    name: str
    modified: bool
    rows: tuple[DHRow, ...]
    base: np.ndarray
    tool: np.ndarray


def model_rows(stem: str) -> DHModel:
    """The (corrected) DH rows, base and tool of the toolbox model ``MODELS[stem]``."""
    import roboticstoolbox as rtb

    robot = getattr(rtb.models.DH, MODELS[stem])()
    qlim = np.asarray(robot.qlim, dtype=float)  # (2, N); the toolbox's default is +-pi where a link has none
    rows = []
    for j, link in enumerate(robot.links):
        if not link.isrevolute or link.isflip:
            raise SystemExit(f"{stem}: link {j} is not a plain revolute joint; extend make_arms.py")
        rows.append(DHRow(d=float(link.d), a=float(link.a), alpha=float(link.alpha), offset=float(link.offset), qlim=(float(qlim[0, j]), float(qlim[1, j]))))
    for (j, field), value in CORRECTIONS.get(stem, {}).items():
        row = rows[j]
        rows[j] = DHRow(**{**row.__dict__, field: value})
    return DHModel(
        stem=stem,
        name=robot.name,
        modified=bool(robot.mdh),
        rows=tuple(rows),
        base=np.array(robot.base.A, dtype=float),
        tool=np.array(robot.tool.A, dtype=float),
    )


def rtb_robot(stem: str):
    """A toolbox ``DHRobot`` built from :func:`model_rows` (so corrections apply to both libraries)."""
    import roboticstoolbox as rtb
    from spatialmath import SE3

    model = model_rows(stem)
    cls = rtb.RevoluteMDH if model.modified else rtb.RevoluteDH
    links = [cls(d=r.d, a=r.a, alpha=r.alpha, offset=r.offset, qlim=list(r.qlim)) for r in model.rows]
    return rtb.DHRobot(links, name=model.name, base=SE3(model.base, check=False), tool=SE3(model.tool, check=False))


def _num(x: float) -> str:
    x = float(x) + 0.0
    return "0" if x == 0.0 else repr(x)


def _prims(*items: tuple[str, float]) -> str:
    """A transform string from (kind, value) items, skipping zeros: ('rz', t), ('tz', d), ('tx', a), ('rx', alpha)."""
    out = []
    for kind, value in items:
        if value == 0.0:
            continue
        if kind[0] == "r":
            out.append(f"Rot({kind[1]}, {_num(value)})")
        else:
            xyz = {"x": (value, 0.0, 0.0), "y": (0.0, value, 0.0), "z": (0.0, 0.0, value)}[kind[1]]
            out.append("Trans(" + ", ".join(_num(v) for v in xyz) + ")")
    return " ".join(out) if out else "I"


def transform_text(T: np.ndarray) -> str:
    """YAML text of a constant transform: ``Trans(...) Rot(z, ...)`` when it is one, else a ``matrix``."""
    T = np.asarray(T, dtype=float)
    if np.array_equal(T, np.eye(4)):
        return '"I"'
    R = T[:3, :3]
    gamma = math.atan2(R[1, 0], R[0, 0])
    c, s = math.cos(gamma), math.sin(gamma)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    if np.abs(R - Rz).max() <= 1e-15:
        p = T[:3, 3]
        parts = []
        if p.any():
            parts.append("Trans(" + ", ".join(_num(v) for v in p) + ")")
        if gamma != 0.0:
            parts.append(f"Rot(z, {_num(gamma)})")
        return '"' + " ".join(parts) + '"'
    rows = ", ".join("[" + ", ".join(_num(v) for v in row) + "]" for row in T)
    return "{matrix: [" + rows + "]}"


def assembly_yaml(model: DHModel) -> str:
    """The rmms assembly file of a DH model, one joint module per row."""
    lines = [
        f"# {NOTES[model.stem]}",
        "# Written by benchmarks/make_arms.py from Robotics Toolbox 1.5.0 (rtb.models.DH."
        f"{MODELS[model.stem]}); do not edit by hand.",
        f"# One joint module per {'modified' if model.modified else 'standard'} DH row; lengths in m, angles in rad.",
        f"name: {model.stem}",
        "units: {length: m, angle: rad}",
        "modules:",
    ]
    for j, r in enumerate(model.rows, start=1):
        if model.modified:
            Jo = _prims(("rx", r.alpha), ("tx", r.a))
            Ju = _prims(("rz", r.offset), ("tz", r.d))
        else:
            Jo = "I"
            Ju = _prims(("rz", r.offset), ("tz", r.d), ("tx", r.a), ("rx", r.alpha))
        lines += [
            f"  j{j}:",
            "    kind: joint",
            "    joint: revolute",
            f'    Jo: "{Jo}"',
            f'    Ju: "{Ju}"',
            f"    limits: [{_num(r.qlim[0])}, {_num(r.qlim[1])}]",
        ]
    lines.append("sequence: [" + ", ".join(f"j{j}" for j in range(1, len(model.rows) + 1)) + "]")
    lines.append(f"base: {transform_text(model.base)}")
    lines.append(f"tool: {transform_text(model.tool)}")
    return "\n".join(lines) + "\n"


def check_against_rtb(path: Path, stem: str, samples: int = 200, seed: int = 0) -> float:
    """Largest |rmms FK - toolbox FK| (modular and DH FK) over random q inside the limits; metres/unitless."""
    from rmms_cli.dh.generation import generate_dh
    from rmms_cli.formats.load import load_assembly
    from rmms_cli.kinematics.fk import fk
    from rmms_cli.modular.assembly import modular_fk

    asm = load_assembly(path)
    chain = asm.chain()
    dh = generate_dh(chain, asm.name)
    robot = rtb_robot(stem)
    ets = robot.ets()
    rng = np.random.default_rng(seed)
    lo, hi = chain.limits[:, 0], chain.limits[:, 1]
    Q = rng.uniform(lo, hi, size=(samples, chain.n_joints))
    ref = np.array([ets.eval(q) for q in Q])
    ref_fkine = np.array([robot.fkine(q).A for q in Q[:20]])
    return float(
        max(
            np.abs(modular_fk(chain, Q) - ref).max(),
            np.abs(fk(dh, Q) - ref).max(),
            np.abs(ref_fkine - ref[:20]).max(),
        )
    )


def main(argv: list[str] | None = None) -> int:
    ARMS_DIR.mkdir(parents=True, exist_ok=True)
    for stem in MODELS:
        text = assembly_yaml(model_rows(stem))
        path = ARMS_DIR / f"{stem}.yaml"
        tmp = path.with_suffix(".yaml.tmp")
        tmp.write_text(text)
        err = check_against_rtb(tmp, stem)
        if err > 1e-12:
            tmp.unlink()
            print(f"{stem}: rmms FK differs from Robotics Toolbox by {err:.3g}; not written", file=sys.stderr)
            return 1
        tmp.replace(path)
        print(f"wrote {path.relative_to(Path.cwd()) if path.is_relative_to(Path.cwd()) else path}: max |FK rmms - FK RTB| = {err:.2g}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
