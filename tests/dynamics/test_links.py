"""The per-link inertials in the DH frames against the modules placed in the world by their own fold.

The whole arm seen from the world is the same rigid-body system whichever way it is put together:
at random q, the link inertials carried by the DH frames (``dh_frames``) and the module inertials
carried by the stages themselves (:func:`tests.dynamics.arms.modular_bodies`) have the same total
mass, CoM and inertia, and so do the parts beyond each joint. That holds at q ≠ 0 only if every
module rides on the right link and the placement computed at q = 0 is rigid with it.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rmms_cli.dh.generation import generate_dh
from rmms_cli.dh.table import to_modified
from rmms_cli.dynamics.inertial import Inertial, combine
from rmms_cli.dynamics.links import link_inertials, link_of_stage, module_frames_home
from rmms_cli.errors import RmmsInputError
from rmms_cli.kinematics.fk import dh_frames
from rmms_cli.modular.assembly import JointModule, LinkModule, modular_fk
from rmms_cli.spatial import se3
from tests.dynamics.arms import ARM_FILES, REPO, arm_id, inertials, load, modular_bodies, random_state, twisted


@pytest.fixture(scope="module", params=ARM_FILES, ids=arm_id)
def assembly(request):
    return load(request.param)


def assert_same_body(a: Inertial, b: Inertial, scale: float) -> None:
    assert a.mass == pytest.approx(b.mass, rel=1e-13)
    if b.mass == 0.0:  # nothing there (a last link without modules or payload): no CoM to compare
        assert a.mass == 0.0 and not a.inertia.any()
        return
    np.testing.assert_allclose(a.com, b.com, rtol=0, atol=1e-11 * scale)
    np.testing.assert_allclose(a.inertia, b.inertia, rtol=0, atol=1e-11 * max(1.0, np.abs(b.inertia).max()) * scale**2)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=st.data())
def test_the_links_in_the_dh_frames_are_the_modules_in_the_world_at_any_q(assembly, data):
    n_stages = len(assembly.stages)
    arm = twisted(assembly, data.draw(st.lists(st.floats(-math.pi, math.pi), min_size=n_stages, max_size=n_stages)))
    bodies = data.draw(st.lists(inertials(), min_size=n_stages, max_size=n_stages))
    payload = data.draw(st.none() | inertials(max_mass=5.0))
    dh = generate_dh(arm.chain(), arm.name)
    if data.draw(st.booleans()):
        dh = to_modified(dh)
    links = link_inertials(arm, bodies, dh, payload)
    assert len(links) == dh.n_joints + 1
    scale = 1.0 + arm.chain().length_scale()
    q = random_state(np.random.default_rng(data.draw(st.integers(0, 2**32 - 1))), dh.prismatic, 1)[0][0]
    frames = dh_frames(dh, q)
    placed = [body.transformed(frames[i]) for i, body in enumerate(links)]
    world = modular_bodies(arm, bodies, q, payload)
    assert_same_body(combine(placed), combine(world), scale)
    # Beyond each joint j: the links j..N, and the modules after the j-th joint module (with its payload).
    owner = link_of_stage(arm) + ([dh.n_joints] if payload is not None else [])
    for j in range(1, dh.n_joints + 1):
        assert_same_body(combine(placed[j:]), combine([b for b, link in zip(world, owner) if link >= j]), scale)


def test_each_module_rides_on_the_link_of_the_joint_before_it():
    arm = load(REPO / "configs" / "rmms_6dof.yaml")  # roll_base pivot_a link_400 pivot_a link_300 wrist_roll wrist_pitch wrist_roll
    assert link_of_stage(arm) == [0, 1, 2, 2, 3, 3, 4, 5]


def test_the_module_frames_meet_the_joints_and_the_tool(assembly):
    frames = module_frames_home(assembly)
    chain = assembly.chain()
    joints = chain.joint_frames_home()
    j = 0
    for k, stage in enumerate(assembly.stages):
        if isinstance(stage.module, JointModule):
            np.testing.assert_allclose(frames[k] @ stage.module.Jo, joints[j], atol=1e-12)
            j += 1
    last = assembly.stages[-1].module
    end = frames[-1] @ (last.L if isinstance(last, LinkModule) else last.Jo @ last.Ju) @ assembly.tool
    np.testing.assert_allclose(end, modular_fk(chain, np.zeros(chain.n_joints)), atol=1e-12)


def test_a_payload_is_on_the_last_link_at_the_tool_point(assembly):
    dh = generate_dh(assembly.chain(), assembly.name)
    zero = [Inertial(0.0) for _ in assembly.stages]
    offset = np.array([0.01, -0.02, 0.05])
    links = link_inertials(assembly, zero, dh, Inertial(3.0, offset))
    assert [b.mass for b in links] == [0.0] * dh.n_joints + [3.0]
    q = random_state(np.random.default_rng(1), dh.prismatic, 1)[0][0]
    frames = dh_frames(dh, q)
    np.testing.assert_allclose(frames[-2][:3, :3] @ links[-1].com + frames[-2][:3, 3], frames[-1][:3, :3] @ offset + frames[-1][:3, 3], atol=1e-12)


def test_mistakes_are_named():
    arm = load(REPO / "configs" / "rmms_7dof.yaml")
    bodies: list[Inertial | None] = [Inertial(1.0) for _ in arm.stages]
    bodies[2] = None
    with pytest.raises(RmmsInputError, match=r"module 'link_200' \(stage 3\) has no mass"):
        link_inertials(arm, bodies)
    with pytest.raises(ValueError, match="9 inertials for 10 modules"):
        link_inertials(arm, [Inertial(1.0)] * 9)
    other = load(REPO / "configs" / "rmms_6dof.yaml")
    with pytest.raises(ValueError, match="6 joints, the assembly 7"):
        link_inertials(arm, [Inertial(1.0)] * 10, generate_dh(other.chain()))
    shifted = generate_dh(arm.chain())
    shifted = dataclasses.replace(shifted, base=se3.trans(1.0, 0.0, 0.0) @ shifted.base)  # another arm's table
    with pytest.raises(ValueError, match="not the table of this assembly"):
        link_inertials(arm, [Inertial(1.0)] * 10, shifted)
    heavy = [Inertial(6000.0) for _ in arm.stages]
    with pytest.raises(RmmsInputError, match="over 10000 kg"):
        link_inertials(arm, heavy)  # pivot_c and link_200 ride on one link
