"""Gravity torques and inverse dynamics against Pinocchio (skipped, with the reason, without it).

For the arms of the shipped configs (the paper's catalog and the HEBI HRDF files), with their twists σ
drawn at random and a random body (mass, CoM, inertia) per module, ``computeGeneralizedGravity`` and
``rnea`` agree with :func:`rmms_cli.dynamics.rnea.gravity_torque` and
:func:`~rmms_cli.dynamics.rnea.inverse_dynamics` within 1e-9 relative (max-norm) at random q, q̇, q̈, in
both DH conventions, with and without a payload. Two Pinocchio models are built (see
:mod:`tests.dynamics.arms`): one placed by the DH link transforms (it checks the Newton-Euler
recursion), and one placed by the modules alone (it checks also rmms's placement of each module's
inertial in the DH frames).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rmms_cli.dh.generation import generate_dh
from rmms_cli.dh.table import to_modified
from rmms_cli.dynamics.inertial import Inertial
from rmms_cli.dynamics.links import link_inertials
from rmms_cli.dynamics.rnea import gravity_torque, inverse_dynamics
from tests.dynamics.arms import ARM_FILES, arm_id, dh_model, inertials, load, modular_model, random_state, twisted

try:
    import pinocchio as pin
except ImportError as exc:  # pragma: no cover - depends on the environment
    pytest.skip(f"pinocchio is not importable ({exc}); install the test extra's `pin`", allow_module_level=True)

REL = 1e-9


def assert_close(ours: np.ndarray, reference: np.ndarray) -> None:
    """max |ours - reference| ≤ 1e-9 · max |reference| (with a floor of 1e-12 for an all-zero reference)."""
    err = float(np.max(np.abs(ours - reference)))
    assert err <= REL * max(float(np.max(np.abs(reference))), 1e-3), (err, ours, reference)


@pytest.fixture(scope="module", params=ARM_FILES, ids=arm_id)
def assembly(request):
    return load(request.param)


@st.composite
def cases(draw: st.DrawFn, n_stages: int):
    sigmas = draw(st.lists(st.sampled_from([0.0, 0.5 * math.pi, math.pi, -0.5 * math.pi]) | st.floats(-math.pi, math.pi), min_size=n_stages, max_size=n_stages))
    bodies = draw(st.lists(inertials(), min_size=n_stages, max_size=n_stages))
    payload = draw(st.none() | inertials(max_mass=5.0))
    modified = draw(st.booleans())
    gravity = draw(st.sampled_from([(0.0, 0.0, -9.81), (1.5, -2.0, -9.0)]))
    seed = draw(st.integers(0, 2**32 - 1))
    return sigmas, bodies, payload, modified, gravity, seed


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=st.data())
def test_gravity_and_rnea_agree_with_pinocchio(assembly, data):
    sigmas, bodies, payload, modified, gravity, seed = data.draw(cases(len(assembly.stages)))
    arm = twisted(assembly, sigmas)
    dh = generate_dh(arm.chain(), arm.name)
    if modified:
        dh = to_modified(dh)
    links = link_inertials(arm, bodies, dh, payload)
    Q, Qd, Qdd = random_state(np.random.default_rng(seed), dh.prismatic, 4)
    g_ours = gravity_torque(dh, links, Q, gravity)
    tau_ours = inverse_dynamics(dh, links, Q, Qd, Qdd, gravity)
    for model in (dh_model(pin, dh, links, gravity), modular_model(pin, arm, bodies, payload, gravity)):
        pdata = model.createData()
        for b in range(Q.shape[0]):
            assert_close(g_ours[b], pin.computeGeneralizedGravity(model, pdata, Q[b]))
            assert_close(tau_ours[b], pin.rnea(model, pdata, Q[b], Qd[b], Qdd[b]))
            assert_close(gravity_torque(dh, links, Q[b], gravity), pin.computeGeneralizedGravity(model, pdata, Q[b]))


def test_a_payload_changes_the_torques_as_pinocchio_says(assembly):
    """The payload alone: the torques with it minus those without it are those of a model holding only the payload."""
    rng = np.random.default_rng(3)
    bodies = [Inertial(1.0, rng.uniform(-0.05, 0.05, 3)) for _ in assembly.stages]
    payload = Inertial(2.5, np.array([0.02, -0.01, 0.07]))
    dh = generate_dh(assembly.chain(), assembly.name)
    with_payload = link_inertials(assembly, bodies, dh, payload)
    without = link_inertials(assembly, bodies, dh)
    only = modular_model(pin, assembly, [Inertial(0.0) for _ in bodies], payload)
    pdata = only.createData()
    Q, Qd, Qdd = random_state(rng, dh.prismatic, 5)
    extra = inverse_dynamics(dh, with_payload, Q, Qd, Qdd) - inverse_dynamics(dh, without, Q, Qd, Qdd)
    for b in range(Q.shape[0]):
        reference = pin.rnea(only, pdata, Q[b], Qd[b], Qdd[b])
        assert np.max(np.abs(extra[b] - reference)) <= 1e-9 * np.max(np.abs(inverse_dynamics(dh, with_payload, Q[b], Qd[b], Qdd[b])))
