"""Shared by the dynamics tests: the arms, random inertials (hypothesis), and independent references.

The references here do not use :mod:`rmms_cli.dynamics`:

* :func:`modular_bodies` places every module's inertial in the world at any q by folding the stages
  itself (twist, then ``L`` or ``Jo · Z(q) · Ju``), the paper's modular FK written out again;
* :func:`cloud_inertial` is the definition of mass, CoM and inertia of a cloud of point masses;
* :func:`dh_model` and :func:`modular_model` build the arm as a ``pinocchio.Model``: joints placed by
  the DH link transforms (inertials given in the DH frames), or by the modules themselves (inertials
  given in the modules' input frames, so that rmms's placement in the DH frames is checked too).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
from hypothesis import strategies as st

from rmms_cli.dynamics.inertial import Inertial
from rmms_cli.formats.load import load_assembly
from rmms_cli.modular.assembly import Assembly, LinkModule
from rmms_cli.spatial import se3

REPO = Path(__file__).resolve().parents[2]
ARM_FILES = [
    REPO / "configs" / "rmms_6dof.yaml",
    REPO / "configs" / "rmms_7dof.yaml",
    REPO / "configs" / "cylindrical_rppr.yaml",
    *sorted((REPO / "configs" / "hebi").glob("*.hrdf")),
]


def arm_id(path: Path) -> str:
    return path.name


def load(path: Path) -> Assembly:
    return load_assembly(path)


def twisted(assembly: Assembly, sigmas: list[float]) -> Assembly:
    """The assembly with each stage's twist σ replaced (radians): another arm with the same modules."""
    stages = tuple(dataclasses.replace(s, sigma=x) for s, x in zip(assembly.stages, sigmas))
    return dataclasses.replace(assembly, stages=stages)


def rotation(rpy: tuple[float, float, float]) -> np.ndarray:
    return se3.rpy_to_matrix(*rpy)


@st.composite
def inertials(draw: st.DrawFn, max_mass: float = 20.0) -> Inertial:
    """A rigid body: a uniform box of random sides (m), turned at random, with its CoM anywhere near the origin."""
    mass = draw(st.floats(0.01, max_mass))
    com = draw(st.tuples(*[st.floats(-0.3, 0.3)] * 3))
    sides = np.array(draw(st.tuples(*[st.floats(0.0, 0.4)] * 3)))
    rpy = draw(st.tuples(*[st.floats(-math.pi, math.pi)] * 3))
    x2 = sides**2
    box = mass / 12.0 * np.diag([x2[1] + x2[2], x2[0] + x2[2], x2[0] + x2[1]])
    R = rotation(rpy)
    return Inertial(mass, np.array(com), R @ box @ R.T)


def joint_motion(prismatic: bool, q: float) -> np.ndarray:
    return se3.trans(0.0, 0.0, q) if prismatic else se3.rot("z", q)


def modular_bodies(assembly: Assembly, bodies: list[Inertial], q: np.ndarray, payload: Inertial | None = None) -> list[Inertial]:
    """Every module's inertial (and the payload's) in the world at q, from the stages themselves."""
    T = np.array(assembly.base)
    out = []
    j = 0
    for stage, body in zip(assembly.stages, bodies):
        T = T @ se3.rot("z", stage.sigma)
        out.append(body.transformed(T))
        m = stage.module
        if isinstance(m, LinkModule):
            T = T @ m.L
        else:
            T = T @ m.Jo @ joint_motion(m.joint == "prismatic", float(q[j])) @ m.Ju
            j += 1
    if payload is not None:
        out.append(payload.transformed(T @ assembly.tool))
    return out


def cloud_inertial(points: np.ndarray, weights: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, CoM and inertia about the CoM of point masses ``weights`` (K,) kg at ``points`` (K, 3) m, by definition."""
    mass = float(weights.sum())
    com = weights @ points / mass
    d = points - com
    inertia = np.zeros((3, 3))
    for w, r in zip(weights, d):
        inertia += w * (r @ r * np.eye(3) - np.outer(r, r))
    return mass, com, inertia


def random_state(rng: np.random.Generator, prismatic: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """q (rad or m), q̇ and q̈, each (count, N): revolute angles in ±π, prismatic offsets in ±0.3 m."""
    scale = np.where(prismatic, 0.3, math.pi)
    n = prismatic.shape[0]
    return (
        rng.uniform(-1, 1, (count, n)) * scale,
        rng.uniform(-2, 2, (count, n)) * scale / math.pi,
        rng.uniform(-5, 5, (count, n)) * scale / math.pi,
    )


# --- Pinocchio models (imported by the tests that have pinocchio) -------------------------------------


def pin_inertia(pin, body: Inertial):
    return pin.Inertia(body.mass, np.array(body.com), np.array(body.inertia))


def _joint(pin, prismatic: bool):
    return pin.JointModelPZ() if prismatic else pin.JointModelRZ()


def dh_model(pin, dh, links: tuple[Inertial, ...], gravity=(0.0, 0.0, -9.81)):
    """The arm with joint i placed by the DH link transforms, link i's inertial given in DH frame i.

    Standard DH: ``A_i(q) = Z_i(q) · A_i(0)`` (Rz and Tz commute with Rz(θ) Tz(d)), so joint i sits at
    frame i-1 (placement ``A_{i-1}(0)``, ``base`` for the first) and frame i is ``A_i(0)`` in the joint's
    frame. Modified DH: ``A_i(q) = A_i(0) · Z_i(q)``, so joint i's frame is DH frame i.
    """
    from rmms_cli.kinematics.fk import link_matrices

    model = pin.Model()
    model.gravity.linear = np.array(gravity, dtype=float)
    A0 = link_matrices(dh, np.zeros(dh.n_joints))
    parent = 0
    for i in range(dh.n_joints):
        if dh.convention == "modified":
            placement, body_frame = (dh.base if i == 0 else np.eye(4)) @ A0[i], np.eye(4)
        else:
            placement, body_frame = (dh.base if i == 0 else A0[i - 1]), A0[i]
        parent = model.addJoint(parent, _joint(pin, bool(dh.prismatic[i])), pin.SE3(np.array(placement)), f"joint{i + 1}")
        model.appendBodyToJoint(parent, pin_inertia(pin, links[i + 1]), pin.SE3(np.array(body_frame)))
    return model


def modular_model(pin, assembly: Assembly, bodies: list[Inertial], payload: Inertial | None = None, gravity=(0.0, 0.0, -9.81)):
    """The arm with its joints placed by the modules (``Jo`` before, ``Ju`` after each joint) and each
    module's inertial in its input frame: nothing of rmms's DH tables or of its placement of the inertials."""
    model = pin.Model()
    model.gravity.linear = np.array(gravity, dtype=float)
    parent = 0
    T = np.array(assembly.base)  # the current frame in the frame of joint `parent` (the world for 0)
    for k, (stage, body) in enumerate(zip(assembly.stages, bodies)):
        T = T @ se3.rot("z", stage.sigma)
        if parent:  # a body on the fixed base does not move: leave it out
            model.appendBodyToJoint(parent, pin_inertia(pin, body), pin.SE3(T))
        m = stage.module
        if isinstance(m, LinkModule):
            T = T @ m.L
        else:
            parent = model.addJoint(parent, _joint(pin, m.joint == "prismatic"), pin.SE3(T @ m.Jo), f"stage{k}")
            T = np.array(m.Ju)
    if payload is not None:
        model.appendBodyToJoint(parent, pin_inertia(pin, payload), pin.SE3(T @ assembly.tool))
    return model
