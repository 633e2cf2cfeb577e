"""Modules with several joints (issue 25): every joint is a joint, the module is one unit.

The oracle is written here, independently of rmms: a random catalog is drawn as lists of primitives
(``Trans``, ``Rot``), written to YAML text for rmms to read, and multiplied out by this file's own
matrices, following the frames of docs/catalog.md:

    world_T_tool(q) = base · Π_k [ Rot(z, σ_k) · G_k ] · tool,
    G = Jo_1 · Z(q_1) · Jo_2 · Z(q_2) ⋯ Jo_n · Z(q_n) · Ju   (a module of n joints; n = 1 a one-joint module).

Gravity's oracle is the potential energy of the same bodies placed by the same product, differentiated
by central differences: τ_g = ∂U/∂q, U = Σ m g_z c_z (what each joint must apply to hold the arm).
"""

from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from rmms_cli.arm.model import load_arm
from rmms_cli.dh.generation import generate_dh
from rmms_cli.formats.load import load_assembly
from rmms_cli.kinematics.fk import fk
from rmms_cli.modular.assembly import modular_fk
from rmms_cli.modular.multijoint import module_sequence
from tests.dh.test_generation import in_ill_conditioned_band

G = 9.81

# ------------------------------------------------------------------------------------------------
# The independent model: primitives, matrices, the catalog as this test sees it


def _trans(x: float, y: float, z: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def _rot(axis: str, rad: float) -> np.ndarray:
    c, s = math.cos(rad), math.sin(rad)
    i, j = {"x": (1, 2), "y": (2, 0), "z": (0, 1)}[axis]
    T = np.eye(4)
    T[i, i], T[i, j], T[j, i], T[j, j] = c, -s, s, c
    return T


def matrix(prims: list[tuple]) -> np.ndarray:
    T = np.eye(4)
    for p in prims:
        T = T @ (_trans(*p[1:]) if p[0] == "T" else _rot(p[1], math.radians(p[2])))
    return T


def text(prims: list[tuple]) -> str:
    words = [f"Trans({p[1]!r}, {p[2]!r}, {p[3]!r})" if p[0] == "T" else f"Rot({p[1]}, {p[2]!r})" for p in prims]
    return " ".join(words) or "I"


def motion(kind: str, q: float) -> np.ndarray:
    return _trans(0.0, 0.0, q) if kind == "prismatic" else _rot("z", q)


@dataclass
class Joint:
    kind: str
    Jo: list[tuple]
    mass: float = 1.0
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def spec(self) -> dict:
        out = {"joint": self.kind, "Jo": text(self.Jo), "mass": self.mass, "com": list(self.com)}
        if self.kind == "prismatic":
            out["limits"] = [-1.0, 1.0]
        return out


@dataclass
class Module:
    """A link (``L``), a one-joint module (one joint, ``Ju``, the plain form) or a module of several joints."""

    name: str
    L: list[tuple] | None = None
    joints: list[Joint] = field(default_factory=list)
    Ju: list[tuple] = field(default_factory=list)
    plain: bool = False  # a one-joint module in the one-joint form
    distal: tuple[float, tuple[float, float, float]] | None = None
    body: tuple[float, tuple[float, float, float]] = (0.5, (0.0, 0.0, 0.0))  # a link's

    @property
    def dof(self) -> int:
        return len(self.joints)

    def spec(self) -> dict:
        if self.L is not None:
            return {"kind": "link", "L": text(self.L), "mass": self.body[0], "com": list(self.body[1])}
        if self.plain:
            return {"kind": "joint", **self.joints[0].spec(), "Ju": text(self.Ju)}
        out = {"kind": "joint", "joints": [j.spec() for j in self.joints], "Ju": text(self.Ju)}
        if self.distal is not None:
            out["distal"] = {"mass": self.distal[0], "com": list(self.distal[1])}
        return out

    def walk(self, T: np.ndarray, q: list[float], bodies: list) -> np.ndarray:
        """T (the input frame in the world) -> the upper connector, consuming this module's q; bodies get (mass, world CoM)."""
        if self.L is not None:
            bodies.append((self.body[0], T @ np.append(self.body[1], 1.0)))
            return T @ matrix(self.L)
        for j in self.joints:
            bodies.append((j.mass, T @ np.append(j.com, 1.0)))
            T = T @ matrix(j.Jo) @ motion(j.kind, q.pop(0))
        if self.distal is not None:
            bodies.append((self.distal[0], T @ np.append(self.distal[1], 1.0)))
        return T @ matrix(self.Ju)


@dataclass
class Arm:
    modules: dict[str, Module]
    sequence: list[tuple[str, float]]  # (module, sigma in degrees)
    base: list[tuple]
    tool: list[tuple]

    @property
    def dof(self) -> int:
        return sum(self.modules[name].dof for name, _ in self.sequence)

    def walk(self, q: np.ndarray) -> tuple[np.ndarray, list]:
        bodies: list = []
        values = [float(v) for v in q]
        T = matrix(self.base)
        for name, sigma in self.sequence:
            T = self.modules[name].walk(T @ _rot("z", math.radians(sigma)), values, bodies)
        assert not values
        return T @ matrix(self.tool), bodies

    def fk(self, q: np.ndarray) -> np.ndarray:
        return self.walk(q)[0]

    def gravity(self, q: np.ndarray, h: float = 1e-6) -> np.ndarray:
        """∂U/∂q by central differences, U = Σ m G c_z."""
        def U(x: np.ndarray) -> float:
            return sum(m * G * c[2] for m, c in self.walk(x)[1])

        out = np.empty(len(q))
        for i in range(len(q)):
            e = np.zeros(len(q))
            e[i] = h
            out[i] = (U(q + e) - U(q - e)) / (2 * h)
        return out

    def write(self, directory: Path) -> Path:
        catalog = {"units": {"length": "m", "angle": "deg"}, "modules": {n: m.spec() for n, m in self.modules.items()}}
        (directory / "catalog.yaml").write_text(yaml.safe_dump(catalog, sort_keys=False), encoding="utf-8")
        arm = {"name": "random", "catalog": "catalog.yaml", "base": text(self.base), "tool": text(self.tool),
               "sequence": [{"module": n, "sigma": s} for n, s in self.sequence]}
        path = directory / "arm.yaml"
        path.write_text(yaml.safe_dump(arm, sort_keys=False), encoding="utf-8")
        return path

    def q(self, rng: np.random.Generator) -> np.ndarray:
        kinds = [j.kind for name, _ in self.sequence for j in self.modules[name].joints]
        return np.array([rng.uniform(-0.9, 0.9) if k == "prismatic" else rng.uniform(-math.pi, math.pi) for k in kinds])


# ------------------------------------------------------------------------------------------------
# Random catalogs: a link, a one-joint module, a module of one joint in the list form, of 2 and of 3 joints

_length = st.one_of(st.just(0.0), st.floats(-0.3, 0.3, allow_subnormal=False).map(lambda x: round(x, 6)))
_angle = st.one_of(st.sampled_from([0.0, 90.0, -90.0, 180.0, 45.0]), st.floats(-180, 180).map(lambda x: round(x, 6)))
_prim = st.one_of(st.tuples(st.just("T"), _length, _length, _length), st.tuples(st.just("R"), st.sampled_from("xyz"), _angle))
_prims = st.lists(_prim, max_size=3)
_com = st.tuples(*[st.floats(-0.1, 0.1).map(lambda x: round(x, 6))] * 3)
_mass = st.floats(0.05, 3.0).map(lambda x: round(x, 6))


@st.composite
def joints(draw: st.DrawFn) -> Joint:
    return Joint(kind=draw(st.sampled_from(["revolute", "revolute", "revolute", "prismatic"])), Jo=draw(_prims), mass=draw(_mass), com=draw(_com))


@st.composite
def arms(draw: st.DrawFn) -> Arm:
    def module(name: str, n: int) -> Module:
        distal = draw(st.none() | st.tuples(_mass, _com))
        return Module(name=name, joints=[draw(joints()) for _ in range(n)], Ju=draw(_prims), distal=distal)

    modules = {
        "link": Module(name="link", L=draw(_prims), body=(draw(_mass), draw(_com))),
        "one": Module(name="one", joints=[draw(joints())], Ju=draw(_prims), plain=True),
        "one_listed": module("one_listed", 1),
        "two": module("two", 2),
        "three": module("three", 3),
    }
    names = list(modules)
    sequence = draw(st.lists(st.tuples(st.sampled_from(names), _angle), min_size=1, max_size=5))
    multi = draw(st.tuples(st.sampled_from(["two", "three"]), _angle))
    sequence.insert(draw(st.integers(0, len(sequence))), multi)  # a module of several joints in every arm
    return Arm(modules=modules, sequence=sequence, base=draw(_prims), tool=draw(_prims))


_SETTINGS = {"deadline": None, "suppress_health_check": [HealthCheck.too_slow, HealthCheck.filter_too_much]}


def _load(arm: Arm):
    with tempfile.TemporaryDirectory() as tmp:
        return load_assembly(arm.write(Path(tmp)))


def _pose_error(A: np.ndarray, B: np.ndarray, scale: float) -> float:
    return float(max(np.max(np.abs(A[..., :3, 3] - B[..., :3, 3])) / scale, np.max(np.abs(A[..., :3, :3] - B[..., :3, :3]))))


@settings(max_examples=150, **_SETTINGS)
@given(arm=arms(), seed=st.integers(0, 2**32 - 1))
def test_dh_fk_equals_the_modular_fk_of_modules_with_several_joints(arm: Arm, seed: int) -> None:
    assembly = _load(arm)
    chain = assembly.chain()
    assert chain.n_joints == arm.dof
    assert [m.name for m, _ in module_sequence(assembly)] == [n for n, _ in arm.sequence]  # the module is one unit
    assume(not in_ill_conditioned_band(assembly))
    dh = generate_dh(chain)
    rng = np.random.default_rng(seed)
    Q = np.array([arm.q(rng) for _ in range(6)])
    expected = np.array([arm.fk(q) for q in Q])
    scale = chain.length_scale()
    assert _pose_error(modular_fk(chain, Q), expected, scale) < 1e-10  # rounding of the products, relative to a size down to ~1e-5 m
    assert _pose_error(fk(dh, Q), expected, scale) < 1e-9


@settings(max_examples=60, **_SETTINGS)
@given(arm=arms(), seed=st.integers(0, 2**32 - 1))
def test_gravity_torque_of_modules_with_several_joints_is_the_gradient_of_the_potential(arm: Arm, seed: int) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        rmms_arm = load_arm(str(arm.write(Path(tmp))))
    assume(not in_ill_conditioned_band(rmms_arm.assembly))
    rng = np.random.default_rng(seed)
    for _ in range(3):
        q = arm.q(rng)
        expected = arm.gravity(q)
        tau = rmms_arm.torque(q)
        scale = max(1.0, float(np.max(np.abs(expected))))
        np.testing.assert_allclose(tau, expected, atol=1e-6 * scale)


# ------------------------------------------------------------------------------------------------
# The same arm with the module split in one-joint modules has the same gravity torques


def _split(arm: Arm, name: str) -> Arm:
    """The arm with module ``name`` replaced by one-joint modules (and a link carrying its distal body)."""
    m = arm.modules[name]
    modules = {k: v for k, v in arm.modules.items() if k != name}
    parts: list[str] = []
    for k, j in enumerate(m.joints):
        last = k == len(m.joints) - 1 and m.distal is None
        part = Module(name=f"{name}_{k}", joints=[j], Ju=m.Ju if last else [], plain=True)
        modules[part.name] = part
        parts.append(part.name)
    if m.distal is not None:
        modules[f"{name}_flange"] = Module(name=f"{name}_flange", L=m.Ju, body=m.distal)
        parts.append(f"{name}_flange")
    sequence: list[tuple[str, float]] = []
    for n, sigma in arm.sequence:
        sequence.extend([(parts[0], sigma), *[(p, 0.0) for p in parts[1:]]] if n == name else [(n, sigma)])
    return Arm(modules=modules, sequence=sequence, base=arm.base, tool=arm.tool)


POWERBALL = Module(
    name="pb",
    joints=[Joint("revolute", [("T", 0.0, 0.0, 0.09)], 1.1, (0.0, 0.01, 0.05)),
            Joint("revolute", [("R", "x", -90.0)], 0.7, (0.02, 0.0, 0.03))],
    Ju=[("R", "x", 90.0), ("T", 0.0, 0.0, 0.07)],
    distal=(0.25, (0.0, -0.05, 0.01)),
)
TUBE = Module(name="tube", L=[("T", 0.0, 0.0, 0.3)], body=(0.6, (0.0, 0.0, 0.15)))


@pytest.mark.parametrize("distal", [True, False])
def test_a_module_of_two_joints_weighs_as_the_same_module_split_in_two(tmp_path, distal):
    pb = POWERBALL if distal else Module(name="pb", joints=POWERBALL.joints, Ju=POWERBALL.Ju)
    arm = Arm(modules={"pb": pb, "tube": TUBE}, sequence=[("pb", 0.0), ("tube", 0.0), ("pb", 90.0), ("tube", 30.0), ("pb", 0.0)],
              base=[("R", "x", 20.0)], tool=[("T", 0.0, 0.0, 0.05)])
    split = _split(arm, "pb")
    assert len(split.sequence) == len(arm.sequence) + 3 * (2 if distal else 1)  # three modules, each in 2 or 3 parts
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    whole = load_arm(str(arm.write(tmp_path / "a")))
    parts = load_arm(str(split.write(tmp_path / "b")))
    assert len(module_sequence(whole.assembly)) == 5 and whole.dh.n_joints == parts.dh.n_joints == 6
    Q = np.array([arm.q(np.random.default_rng(k)) for k in range(20)])
    np.testing.assert_allclose(whole.torque(Q), parts.torque(Q), rtol=0, atol=1e-12)
    np.testing.assert_allclose(whole.torque(Q[0]), arm.gravity(Q[0]), atol=1e-6)
    np.testing.assert_allclose(fk(whole.dh, Q), fk(parts.dh, Q), atol=1e-12)
    assert whole.assembly.mass() == pytest.approx(parts.assembly.mass())


@pytest.mark.parametrize("method", ["analytic", "sr"])
def test_ik_of_an_arm_of_modules_with_two_joints_meets_targets_of_the_modular_fk(tmp_path, method):
    """Targets from the test's own FK; every answer of rmms's IK (closed form or numeric) put back through it."""
    arm = Arm(modules={"pb": POWERBALL, "tube": TUBE}, sequence=[("pb", 0.0), ("tube", 0.0), ("pb", 0.0), ("tube", 0.0), ("pb", 0.0)],
              base=[], tool=[("T", 0.0, 0.0, 0.05)])
    rmms_arm = load_arm(str(arm.write(tmp_path)))
    rng = np.random.default_rng(3)
    for _ in range(5):
        target = arm.fk(np.clip(arm.q(rng), -1.5, 1.5))
        answers = rmms_arm.ik(target, method=method) if method == "analytic" else rmms_arm.ik(target, method=method, restarts=50, seed=1)
        answers = answers if isinstance(answers, list) else [answers]
        assert answers and all(a.converged for a in answers)
        for a in answers:
            np.testing.assert_allclose(arm.fk(np.asarray(a.q)), target, atol=1e-6)


@pytest.mark.slow
@settings(max_examples=800, **_SETTINGS)
@given(arm=arms(), seed=st.integers(0, 2**32 - 1))
def test_dh_fk_equals_the_modular_fk_of_modules_with_several_joints_sweep(arm: Arm, seed: int) -> None:
    """The same property over ten times as many arms (``pytest -m slow``)."""
    test_dh_fk_equals_the_modular_fk_of_modules_with_several_joints.hypothesis.inner_test(arm, seed)
