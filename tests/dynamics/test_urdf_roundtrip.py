"""The physics through URDF: ``rmms urdf`` -> Pinocchio, and ``rmms urdf`` -> rmms's URDF import (issue 22).

* The URDF that ``rmms urdf`` writes, loaded by ``pinocchio.buildModelFromUrdf``, has the gravity torques
  (``computeGeneralizedGravity``) and the inverse dynamics (``rnea``) of :meth:`rmms_cli.arm.Arm.torque`
  within 1e-9 relative at random q, q̇, q̈, and its effort and velocity limits are the modules'. The arms
  are the shipped configs with the illustrative physics of ``modules_db/rmms.yaml``, and every shipped
  arm (both catalogs) with random twists and a random body per module.
* Reading that URDF back (``load_arm`` of the ``.urdf``) keeps the total mass, the mass of every DH link,
  the effort and velocity limits, and the torques at random q.
* A URDF as shipped (example-robot-data's UR5 and Panda, with its hand and fingers off the chain):
  rmms's torques of the imported chain are Pinocchio's for the whole robot with the joints off the chain
  at zero, gravity turned into the frame of the chain's base link.
"""

from __future__ import annotations

import dataclasses
import importlib.metadata
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rmms_cli.arm import Arm, load_arm
from rmms_cli.dh.generation import generate_dh
from rmms_cli.formats.urdf import assembly_to_urdf
from rmms_cli.modular.assembly import Assembly
from tests.conftest import CONFIGS, run_cli
from tests.dynamics.arms import ARM_FILES, arm_id, inertials, load, random_state, twisted

pin = pytest.importorskip("pinocchio", reason="pinocchio is not importable; install the test extra's `pin`")

REL = 1e-9
#: The shipped configs of the RMMS catalog, whose modules all have the catalog's (illustrative) physics.
RMMS_CONFIGS = [CONFIGS / f for f in ("rmms_6dof.yaml", "rmms_7dof.yaml", "cylindrical_rppr.yaml", "fig3_3dof.yaml", "planar_3dof.yaml")]


def assert_close(ours: np.ndarray, reference: np.ndarray, scale: float | None = None) -> None:
    """max |ours - reference| ≤ 1e-9 · max |reference| (with a floor of 1e-3 N·m for an all-zero reference)."""
    err = float(np.max(np.abs(np.asarray(ours) - reference)))
    floor = max(float(np.max(np.abs(reference))), 1e-3) if scale is None else scale
    assert err <= REL * floor, (err, ours, reference)


def arm_of(assembly: Assembly) -> Arm:
    chain = assembly.chain()
    return Arm(assembly=assembly, chain=chain, dh=generate_dh(chain, assembly.name))


def pin_q(model, q: np.ndarray) -> np.ndarray:
    """Pinocchio's configuration vector for joint values q (a continuous joint is (cos, sin))."""
    out = []
    for j, joint in enumerate(model.joints[1:]):
        out.extend([math.cos(q[j]), math.sin(q[j])] if joint.nq == 2 else [q[j]])
    return np.array(out)


def pin_model(tmp_path: Path, arm: Arm):
    path = tmp_path / f"{arm.name}.urdf"
    path.write_text(assembly_to_urdf(arm.assembly), encoding="utf-8")
    model = pin.buildModelFromUrdf(str(path))
    assert model.nv == arm.n and [model.names[i] for i in range(1, model.njoints)] == [
        j.get("name") for j in _moving_joints(path)
    ]
    return path, model


def _moving_joints(path: Path):
    import xml.etree.ElementTree as ET

    return [j for j in ET.parse(path).getroot().findall("joint") if j.get("type") != "fixed"]


def check_against_pinocchio(tmp_path: Path, arm: Arm, seed: int) -> Path:
    path, model = pin_model(tmp_path, arm)
    data = model.createData()
    Q, Qd, Qdd = random_state(np.random.default_rng(seed), arm.chain.prismatic, 6)
    ours_g, ours = arm.torque(Q), arm.torque(Q, Qd, Qdd)
    for b in range(Q.shape[0]):
        q = pin_q(model, Q[b])
        assert_close(ours_g[b], pin.computeGeneralizedGravity(model, data, q))
        assert_close(ours[b], pin.rnea(model, data, q, Qd[b], Qdd[b]))
    return path


@pytest.mark.parametrize("config", RMMS_CONFIGS, ids=arm_id)
def test_rmms_urdf_of_the_catalog_arms_has_the_torques_of_arm_torque(tmp_path, config):
    out = tmp_path / "arm.urdf"
    r = run_cli("urdf", config, "-o", out)
    assert r.exit_code == 0, r
    arm = load_arm(str(config))
    model = pin.buildModelFromUrdf(str(out))
    data = model.createData()
    np.testing.assert_array_equal(model.effortLimit, arm.effort)
    np.testing.assert_allclose(model.velocityLimit, [m.velocity for m in arm.assembly.joints], rtol=1e-15)
    Q, Qd, Qdd = random_state(np.random.default_rng(7), arm.chain.prismatic, 8)
    for b in range(Q.shape[0]):
        assert_close(arm.torque(Q[b]), pin.computeGeneralizedGravity(model, data, pin_q(model, Q[b])))
        assert_close(arm.torque(Q[b], Qd[b], Qdd[b]), pin.rnea(model, data, pin_q(model, Q[b]), Qd[b], Qdd[b]))


@pytest.fixture(scope="module", params=ARM_FILES, ids=arm_id)
def assembly(request):
    return load(request.param)


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=st.data())
def test_random_bodies_through_urdf_to_pinocchio_and_back(tmp_path, assembly, data):
    """Any shipped arm, twisted at random, a random body per module: Pinocchio agrees, and the import keeps it."""
    n = len(assembly.stages)
    sigmas = data.draw(st.lists(st.floats(-math.pi, math.pi), min_size=n, max_size=n))
    bodies = data.draw(st.lists(inertials(), min_size=n, max_size=n))
    effort = data.draw(st.floats(0.5, 500.0))
    twisted_arm = twisted(assembly, sigmas)
    stages = []
    for s, body in zip(twisted_arm.stages, bodies):
        m = dataclasses.replace(s.module, inertial=body, mass=None)
        if m.kind == "joint":
            m = dataclasses.replace(m, effort=effort, velocity=2.0 * effort)
        stages.append(dataclasses.replace(s, module=m))
    arm = arm_of(dataclasses.replace(twisted_arm, stages=tuple(stages)))
    seed = data.draw(st.integers(0, 2**32 - 1))
    path = check_against_pinocchio(tmp_path, arm, seed)

    back = load_arm(str(path))
    assert back.n == arm.n
    assert back.assembly.mass() == pytest.approx(arm.assembly.mass(), rel=1e-12)
    np.testing.assert_allclose([b.mass for b in back.link_inertials()[1:]], [b.mass for b in arm.link_inertials()[1:]], rtol=1e-12, atol=1e-12)
    # numbers are written to the shortest text that reads back within 2 ulp (fmt_float)
    np.testing.assert_allclose(back.effort, arm.effort, rtol=1e-15)
    np.testing.assert_allclose([m.velocity for m in back.assembly.joints], [m.velocity for m in arm.assembly.joints], rtol=1e-15)
    Q, Qd, Qdd = random_state(np.random.default_rng(seed + 1), arm.chain.prismatic, 4)
    assert_close(back.torque(Q), arm.torque(Q), float(np.max(np.abs(arm.torque(Q)))) + 1e-3)
    assert_close(back.torque(Q, Qd, Qdd), arm.torque(Q, Qd, Qdd), float(np.max(np.abs(arm.torque(Q, Qd, Qdd)))) + 1e-3)


def test_without_masses_the_urdf_has_no_inertial_and_reads_back_without_masses(tmp_path):
    arm = load_arm(str(CONFIGS / "rmms_7dof.yaml"))
    plain = dataclasses.replace(arm.assembly, stages=tuple(
        dataclasses.replace(s, module=dataclasses.replace(s.module, inertial=None, mass=None)) for s in arm.assembly.stages))
    path = tmp_path / "plain.urdf"
    path.write_text(assembly_to_urdf(plain), encoding="utf-8")
    assert "<inertial>" not in path.read_text()
    back = load_arm(str(path))
    assert all(s.module.mass is None for s in back.assembly.stages)
    r = run_cli("torque", path)
    assert r.exit_code == 2 and "has no mass" in r.stderr, r


# --- URDFs as shipped -----------------------------------------------------------------------------


def _robots() -> Path | None:
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        return None
    for f in dist.files or ():
        if f.as_posix().endswith("ur_description/urdf/ur5_robot.urdf"):
            return Path(str(dist.locate_file(f))).parents[2]
    return None


ROBOTS = _robots()


@pytest.mark.skipif(ROBOTS is None, reason="example-robot-data is not installed (it is in the test extra)")
@pytest.mark.parametrize(
    "file, base, tip",
    [
        ("ur_description/urdf/ur5_robot.urdf", "base_link", "tool0"),
        ("panda_description/urdf/panda.urdf", "panda_link0", "panda_hand_tcp"),  # the hand and its fingers off the chain
        ("kinova_description/robots/kinova.urdf", "base", "j2s6s200_end_effector"),  # continuous joints, fingers off the chain
    ],
)
def test_a_shipped_urdf_has_pinocchios_torques_with_the_other_joints_at_zero(file, base, tip):
    path = ROBOTS / file  # type: ignore[operator]  # not None: the test is skipped without the robots
    arm = load_arm(str(path), base, tip)
    model = pin.buildModelFromUrdf(str(path))
    data = model.createData()
    names = [m.name for m in arm.assembly.joints]
    index = [model.joints[model.getJointId(n)] for n in names]
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.uniform(-math.pi, math.pi, arm.n)
        full = pin.neutral(model)
        for j, joint in zip(q, index):
            full[joint.idx_q: joint.idx_q + joint.nq] = [math.cos(j), math.sin(j)] if joint.nq == 2 else [j]
        pin.framesForwardKinematics(model, data, full)
        R = data.oMf[model.getFrameId(base)].rotation  # world_R_base: rmms's world is the base link's frame
        tau = pin.computeGeneralizedGravity(model, data, full)
        reference = np.array([tau[joint.idx_v] for joint in index])
        assert_close(arm.torque(q, gravity=R.T @ model.gravity.linear), reference)
    np.testing.assert_array_equal(arm.effort, [model.effortLimit[joint.idx_v] for joint in index])
