"""Gravity torques against HEBI's own library (issue 22): rmms's τ_g(q) and hebi-py's gravity-compensation efforts.

hebi-py (HEBI's proprietary Python API, an optional oracle: these tests are skipped with their reason
without it) computes ``RobotModel.get_grav_comp_efforts(q, g)`` from the masses and centres of mass of its
own element library, for a kit it reads from HRDF. rmms computes τ_g from ``modules_db/hebi.yaml`` by
recursive Newton-Euler on the generated DH table. The two share no code and no numbers at run time: they
agree only if the catalog holds HEBI's figures, the HRDF reader and writer carry the bodies (overrides,
``mass_offset``, rigid bodies) as HRDF 1.6.0 says, and rmms's dynamics places each body where HEBI does.

Sign: both are what each joint must apply to hold the arm (HEBI's gravity vector is the direction gravity
pulls, (0, 0, −9.81) for a base on the floor, as rmms's ``gravity``). HEBI keeps its library constants in
single precision (e.g. a bracket's 0.1 kg is 0.10000000149 kg): the differences measured are about 1e-8 N·m,
inside the issue's 1e-6 N·m.
"""

from __future__ import annotations

import dataclasses
import math
import zlib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rmms_cli.arm.model import Arm, load_arm
from rmms_cli.dh.generation import generate_dh
from rmms_cli.formats.hrdf import assembly_to_hrdf, hebi_catalog, link_module_name
from rmms_cli.formats.load import load_assembly
from rmms_cli.modular.assembly import Assembly, ParametricModule, Stage
from rmms_cli.spatial import se3
from tests.conftest import CONFIGS
from tests.dynamics.arms import inertials

hebi_rm = pytest.importorskip("hebi.robot_model", reason="hebi-py (HEBI's proprietary library, an optional oracle) is not installed")

PI = math.pi
TOL = 1e-6  # N·m, the bound
#: The shipped arms on the HEBI catalog: HEBI kits (HRDF) and assemblies on modules_db/hebi.yaml.
SHIPPED = [*sorted((CONFIGS / "hebi").glob("*.hrdf")), CONFIGS / "hebi_x5_4dof.yaml"]


def _gravities(rng: np.random.Generator) -> list[np.ndarray]:
    """The floor's gravity, and two random directions of 9.81 m/s² (an arm on a wall or a ceiling)."""
    out = [np.array([0.0, 0.0, -9.81])]
    for _ in range(2):
        v = rng.normal(size=3)
        out.append(9.81 * v / np.linalg.norm(v))
    return out


def _hebi_gravity(model, Q: np.ndarray, gravity: np.ndarray) -> np.ndarray:
    return np.array([model.get_grav_comp_efforts(np.ascontiguousarray(q, dtype=np.float64), np.ascontiguousarray(gravity, dtype=np.float64))
                     for q in Q])


def _arm(assembly: Assembly) -> Arm:
    chain = assembly.chain()
    return Arm(assembly=assembly, chain=chain, dh=generate_dh(chain, assembly.name))


def _max_difference(arm: Arm | Path, model, n_q: int = 50, seed: int = 0) -> tuple[float, float]:
    """(largest |τ_rmms − τ_hebi| in N·m, largest |τ|) over random q in [−π, π] and three gravity directions.

    ``arm`` is an rmms arm, or a file rmms loads (:func:`rmms_cli.arm.model.load_arm`); ``model`` HEBI's.
    """
    arm = arm if isinstance(arm, Arm) else load_arm(str(arm))
    assert model.dof_count == arm.n  # HEBI orders the joints base to tip, as rmms does
    rng = np.random.default_rng(seed)
    Q = rng.uniform(-PI, PI, (n_q, arm.n))
    worst = scale = 0.0
    for gravity in _gravities(rng):
        ours = arm.torque(Q, gravity=gravity)
        theirs = _hebi_gravity(model, Q, gravity)
        worst = max(worst, float(np.abs(ours - theirs).max()))
        scale = max(scale, float(np.abs(theirs).max()))
    return worst, scale


_CATALOG = hebi_catalog()


@pytest.mark.parametrize("name", sorted(_CATALOG), ids=str)
def test_every_catalog_body_and_limit_is_hebis(tmp_path, name):
    """Each element of hebi.yaml, alone in a kit: HEBI's library gives its mass, CoM, effort and velocity limits.

    A link is checked at three random extensions and twists (its mass and CoM are formulas of them).
    Within 1e-7: HEBI's library keeps these constants in single precision.
    """
    entry = _CATALOG[name]
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    params = [{"extension": e, "twist": t} for e, t in zip(rng.uniform(0, 1.5, 3), rng.uniform(-PI, PI, 3))] if name.endswith(("_link", "inline")) else [{}]
    for p in params:
        module = entry.instantiate(p) if isinstance(entry, ParametricModule) else entry
        model = hebi_rm.import_from_hrdf_string(assembly_to_hrdf(Assembly(name=name, stages=(Stage(module=module),))))
        body = module.inertial
        assert body is not None, f"{name} has no body"
        assert abs(model.masses[0] - body.mass) <= 1e-7
        com = np.asarray(model.get_forward_kinematics("com", np.zeros(model.dof_count))[0])
        assert np.abs(com[:3, 3] - body.com).max() <= 1e-7 and np.abs(com[:3, :3] - np.eye(3)).max() == 0.0  # CoM frame ∥ input
        if getattr(module, "joint", None) is not None:
            assert model.max_efforts[0] == module.effort and abs(model.max_speeds[0] - module.velocity) <= 1e-12


@pytest.mark.parametrize("config", SHIPPED, ids=lambda p: p.name)
def test_gravity_torques_agree_with_hebi_on_the_hrdf_rmms_writes(tmp_path, config):
    """Every shipped HEBI arm: rmms's τ_g from the catalog, HEBI's from the HRDF rmms writes of it."""
    out = tmp_path / f"{config.stem}.hrdf"
    out.write_text(assembly_to_hrdf(load_assembly(config)))
    model = hebi_rm.import_from_hrdf(str(out))
    worst, scale = _max_difference(config, model)
    assert scale > 1.0  # the arms load their joints: the comparison is not of zeros
    assert worst <= TOL, f"{config.name}: {worst:.3g} N·m"


@pytest.mark.parametrize("kit", [p for p in SHIPPED if p.suffix == ".hrdf"], ids=lambda p: p.name)
def test_gravity_torques_agree_with_hebi_on_the_kit_file_itself(kit):
    """HEBI reads the kit file as shipped (its rigid bodies, massless joints and Custom end effectors), rmms too."""
    worst, scale = _max_difference(kit, hebi_rm.import_from_hrdf(str(kit)))
    assert scale > 1.0 and worst <= TOL, f"{kit.name}: {worst:.3g} N·m"


def _random_hebi_arm(data: st.DataObject) -> Assembly:
    """A random X- or R-series arm of catalog elements (actuator, then a bracket or a link, ...), some with a body of their own."""
    cat = hebi_catalog()
    series = data.draw(st.sampled_from(["X", "R"]))
    actuators = ["X5-1", "X5-9", "X8-16"] if series == "X" else ["R8-3", "R8-16", "T5-4", "T8-9"]
    brackets = ["X5LightLeft", "X5HeavyRightOutside"] if series == "X" else ["R8LightRight", "R8HeavyLeftInside"]
    tube = "X5" if series == "X" else "R8"

    def maybe_body(module):
        if data.draw(st.integers(0, 3)):  # mostly the catalog's body
            return module
        body = data.draw(inertials(max_mass=2.0))
        return dataclasses.replace(module, inertial=body, mass=body.mass)

    stages = []
    n = data.draw(st.integers(1, 5))
    for j in range(n):
        stages.append(Stage(module=maybe_body(cat[data.draw(st.sampled_from(actuators))]), sigma=data.draw(st.floats(-PI, PI))))
        if j < n - 1:
            if data.draw(st.booleans()):
                stages.append(Stage(module=maybe_body(cat[data.draw(st.sampled_from(brackets))])))
            else:
                ends = data.draw(st.tuples(st.sampled_from(["RightAngle", "Inline"]), st.sampled_from(["RightAngle", "Inline"])))
                link = cat[link_module_name(tube, *ends)].instantiate({"extension": data.draw(st.floats(0.0, 0.8)),
                                                                       "twist": data.draw(st.floats(-PI, PI))})
                stages.append(Stage(module=maybe_body(link)))
    if data.draw(st.booleans()):
        stages.append(Stage(module=maybe_body(cat[f"{tube}Parallel"])))
    base = se3.pose_from_xyz_rpy(data.draw(st.tuples(*[st.floats(-0.5, 0.5)] * 3)), data.draw(st.tuples(*[st.floats(-PI, PI)] * 3)))
    return Assembly(name="random", stages=tuple(stages), base=base)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.data())
def test_random_arms_with_their_own_bodies_agree_with_hebi(tmp_path, data):
    """Random arms, some elements with a body of their own (written as HRDF overrides), on a random base: HEBI agrees."""
    asm = _random_hebi_arm(data)
    path = tmp_path / "random.hrdf"
    path.write_text(assembly_to_hrdf(asm))
    model = hebi_rm.import_from_hrdf(str(path))
    worst, _ = _max_difference(_arm(asm), model, n_q=10, seed=data.draw(st.integers(0, 2**16)))
    assert worst <= TOL, f"{worst:.3g} N·m"


def test_a_mass_offset_is_carried_to_hebi(tmp_path):
    """HEBI's kits put a gripper's actuator on a link as ``mass_offset``: rmms reads it and HEBI agrees on the torques."""
    kit = tmp_path / "offset.hrdf"
    kit.write_text('<robot version="1.6.0">\n<actuator type="X8-9"/>\n<bracket type="X5HeavyRightOutside"/>\n<actuator type="X8-16"/>\n'
                   '<link type="X5" extension="0.325" twist="pi" mass_offset="0.5" com_trans_offset="0.02 0 0"/>\n'
                   '<actuator type="X5-4"/>\n<end-effector type="X5Parallel" mass_offset="0.1"/>\n</robot>\n')
    plain = tmp_path / "plain.hrdf"
    plain.write_text(kit.read_text().replace(' mass_offset="0.5" com_trans_offset="0.02 0 0"', "").replace(' mass_offset="0.1"', ""))
    worst, _ = _max_difference(kit, hebi_rm.import_from_hrdf(str(kit)))
    assert worst <= TOL
    q = np.array([0.0, 0.4, -0.3])
    heavier = load_arm(str(kit)).torque(q) - load_arm(str(plain)).torque(q)
    assert abs(heavier[1]) > 0.5  # the offsets load the shoulder: they were read, not dropped
    written = tmp_path / "written.hrdf"  # and rmms writes them back: HEBI reads the same torques from rmms's file
    written.write_text(assembly_to_hrdf(load_assembly(kit)))
    worst, _ = _max_difference(kit, hebi_rm.import_from_hrdf(str(written)))
    assert worst <= TOL


def test_rigid_bodies_joints_and_a_heavy_custom_end_effector_are_carried_to_hebi(tmp_path):
    """Bodies of their own (a rigid body with a CoM and inertia, a Custom end effector with a mass) through a massless joint."""
    kit = tmp_path / "bodies.hrdf"
    kit.write_text('<robot version="1.6.0" rot="Rx(0.3)" trans="0.1 0 0.2">\n<actuator type="R8-9"/>\n<bracket type="R8LightLeft" mass="0.3"/>\n'
                   '<actuator type="T8-16" com_trans_offset="0 0.01 0"/>\n'
                   '<rigid-body mass="0.4" com_trans="0.05 0.01 0.02" ixx="1e-3" iyy="2e-3" izz="2.5e-3" output_trans="0.1 0 0"/>\n'
                   '<joint axis="ry"/>\n<link type="R8" input="Inline" extension="0.2" twist="0.4"/>\n<actuator type="T5-4"/>\n'
                   '<end-effector type="Custom" mass="0.7" com_trans="0 0.02 0.06" output_trans="0 0 0.1"/>\n</robot>\n')
    worst, scale = _max_difference(kit, hebi_rm.import_from_hrdf(str(kit)))
    assert scale > 1.0 and worst <= TOL, f"{worst:.3g} N·m"
    written = tmp_path / "written.hrdf"
    written.write_text(assembly_to_hrdf(load_assembly(kit)))
    worst, _ = _max_difference(kit, hebi_rm.import_from_hrdf(str(written)))
    assert worst <= TOL, f"{worst:.3g} N·m"


def test_a_catalog_without_physics_would_fail_this_oracle(tmp_path):
    """The oracle can fail: an X5-9 made 10 g heavier in rmms's HRDF moves HEBI's torques by more than the bound."""
    config = CONFIGS / "hebi_x5_4dof.yaml"
    asm = load_assembly(config)
    stages = [dataclasses.replace(s, module=dataclasses.replace(s.module, inertial=dataclasses.replace(s.module.inertial, mass=0.37), mass=0.37))
              if s.module.name == "X5-9" else s for s in asm.stages]
    out = tmp_path / "heavier.hrdf"
    out.write_text(assembly_to_hrdf(dataclasses.replace(asm, stages=tuple(stages))))
    worst, _ = _max_difference(config, hebi_rm.import_from_hrdf(str(out)))
    assert worst > 100 * TOL


def _measure() -> None:  # pragma: no cover - run by hand: python -m tests.formats.test_hebi_oracle
    for config in SHIPPED:
        model = hebi_rm.import_from_hrdf_string(assembly_to_hrdf(load_assembly(config)))
        worst, scale = _max_difference(config, model, n_q=1000)
        print(f"{Path(config).name}: max |Δτ| = {worst:.2e} N·m (max |τ| = {scale:.2f} N·m)")


if __name__ == "__main__":  # pragma: no cover
    _measure()
