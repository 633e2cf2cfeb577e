"""Physics of :func:`gravity_torque` and :func:`inverse_dynamics`, without a reference library.

* Two arms whose torques are known by hand (the sign: what the joint must apply).
* τ_g is the gradient of the potential energy U(q) = -Σ m_i gᵀ c_i(q) (central differences of the CoMs).
* τ_g is linear in the mass distribution; the RNEA with q̇ = q̈ = 0 (given as arrays) is τ_g.
* M(q) (columns τ(q, 0, e_j) without gravity) is symmetric positive definite and τ is affine in q̈.
* The power identity q̇ᵀ τ(q, q̇, 0) = ½ q̇ᵀ Ṁ(q) q̇ without gravity (Ṁ by central differences along q̇).
* Turning the whole world (base and gravity together) changes no torque; a batch is its rows.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rmms_cli.dh.generation import generate_dh
from rmms_cli.dh.table import DHTable, to_modified
from rmms_cli.dynamics.inertial import Inertial
from rmms_cli.dynamics.links import link_inertials
from rmms_cli.dynamics.rnea import GRAVITY, gravity_torque, inverse_dynamics
from rmms_cli.kinematics.fk import dh_frames
from rmms_cli.spatial import se3
from tests.dynamics.arms import ARM_FILES, arm_id, inertials, load, random_state, rotation, twisted

SETTINGS = settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


def table(n: int, prismatic=None, base=None, **rows) -> DHTable:
    """A standard DH table of n rows from given columns (zeros elsewhere)."""
    cols = {k: np.asarray(rows.get(k, np.zeros(n)), dtype=float) for k in ("theta", "d", "a", "alpha")}
    return DHTable(
        name="t",
        prismatic=np.zeros(n, bool) if prismatic is None else np.asarray(prismatic, bool),
        base=np.eye(4) if base is None else base,
        tool=np.eye(4),
        limits=np.tile([-np.inf, np.inf], (n, 1)),
        **cols,
    )


@pytest.fixture(scope="module", params=ARM_FILES, ids=arm_id)
def assembly(request):
    return load(request.param)


@st.composite
def arms(draw: st.DrawFn, assembly):
    """A random arm from a config: twists, module bodies, payload, convention; its (dh, links)."""
    n = len(assembly.stages)
    sigmas = draw(st.lists(st.floats(-math.pi, math.pi), min_size=n, max_size=n))
    bodies = draw(st.lists(inertials(), min_size=n, max_size=n))
    payload = draw(st.none() | inertials(max_mass=5.0))
    arm = twisted(assembly, sigmas)
    dh = generate_dh(arm.chain(), arm.name)
    if draw(st.booleans()):
        dh = to_modified(dh)
    return dh, link_inertials(arm, bodies, dh, payload), draw(st.integers(0, 2**32 - 1))


def test_a_horizontal_link_on_a_horizontal_axis():
    """Joint axis along world y (base Rot(x, -90°)); a mass m at distance l along the link: U = -m g l sin q,
    so τ = -m g l cos q (at q = 0 the link points along +x and gravity pulls it down: the joint must turn it back, about -y)."""
    m, length, g0 = 2.0, 0.5, 9.81
    dh = table(1, base=se3.rot("x", -0.5 * math.pi), a=[length])
    links = (Inertial(0.0), Inertial(m, np.zeros(3)))  # the CoM at the origin of frame 1: the end of the link
    q = np.linspace(-math.pi, math.pi, 13)[:, None]
    np.testing.assert_allclose(gravity_torque(dh, links, q)[:, 0], -m * g0 * length * np.cos(q[:, 0]), rtol=0, atol=1e-12)


def test_a_vertical_slide_carries_everything_above_it():
    """A prismatic joint along world z under two revolute joints' masses: it must push up with (Σ m) g."""
    dh = table(3, prismatic=[True, False, False], a=[0.0, 0.3, 0.2])
    links = (Inertial(5.0), Inertial(1.0, np.array([0.1, 0.0, 0.0])), Inertial(2.0, np.array([0.0, 0.2, 0.0])), Inertial(0.5))
    q = np.array([[0.1, 0.3, -1.0], [0.7, -2.0, 2.5]])
    np.testing.assert_allclose(gravity_torque(dh, links, q)[:, 0], 3.5 * 9.81, rtol=1e-14)


def potential(dh, links, q, gravity=GRAVITY) -> np.ndarray:
    """U(q) = -Σ m_i gᵀ c_i(q), J, from the DH frames: (B, N) -> (B,)."""
    frames = dh_frames(dh, q)[:, 1 : dh.n_joints + 1]
    c = np.einsum("bkij,kj->bki", frames[..., :3, :3], np.array([b.com for b in links[1:]])) + frames[..., :3, 3]
    m = np.array([b.mass for b in links[1:]])
    return -np.einsum("k,bki,i->b", m, c, np.asarray(gravity))


@SETTINGS
@given(data=st.data())
def test_gravity_torque_is_the_gradient_of_the_potential(assembly, data):
    dh, links, seed = data.draw(arms(assembly))
    q = random_state(np.random.default_rng(seed), dh.prismatic, 3)[0]
    h = 1e-6
    tau = gravity_torque(dh, links, q)
    for j in range(dh.n_joints):
        e = np.zeros(dh.n_joints)
        e[j] = h
        numeric = (potential(dh, links, q + e) - potential(dh, links, q - e)) / (2 * h)
        scale = 9.81 * sum(b.mass for b in links) * (dh.length_scale() + 1.0)
        np.testing.assert_allclose(tau[:, j], numeric, rtol=0, atol=1e-7 * scale)


@SETTINGS
@given(data=st.data())
def test_static_torque_is_linear_in_the_masses(assembly, data):
    """Two bodies on every module: the torques of the joined bodies are the sums; doubling every mass doubles them."""
    n = len(assembly.stages)
    first = data.draw(st.lists(inertials(), min_size=n, max_size=n))
    second = data.draw(st.lists(inertials(), min_size=n, max_size=n))
    dh = generate_dh(assembly.chain(), assembly.name)
    q = random_state(np.random.default_rng(data.draw(st.integers(0, 2**32 - 1))), dh.prismatic, 4)[0]
    joined = [a.combined(b) for a, b in zip(first, second)]
    tau_a = gravity_torque(dh, link_inertials(assembly, first, dh), q)
    tau_b = gravity_torque(dh, link_inertials(assembly, second, dh), q)
    tau_ab = gravity_torque(dh, link_inertials(assembly, joined, dh), q)
    scale = np.max(np.abs(tau_a)) + np.max(np.abs(tau_b))
    np.testing.assert_allclose(tau_ab, tau_a + tau_b, rtol=0, atol=1e-12 * scale)
    doubled = [Inertial(2 * b.mass, b.com, 2 * b.inertia) for b in first]
    np.testing.assert_allclose(gravity_torque(dh, link_inertials(assembly, doubled, dh), q), 2 * tau_a, rtol=0, atol=1e-12 * scale)


@SETTINGS
@given(data=st.data())
def test_newton_euler_at_rest_is_the_gravity_torque_and_zero_without_gravity(assembly, data):
    dh, links, seed = data.draw(arms(assembly))
    q = random_state(np.random.default_rng(seed), dh.prismatic, 5)[0]
    zero = np.zeros_like(q)
    tau_g = gravity_torque(dh, links, q)
    np.testing.assert_allclose(inverse_dynamics(dh, links, q, zero, zero), tau_g, rtol=0, atol=1e-12 * np.max(np.abs(tau_g)))
    assert np.all(inverse_dynamics(dh, links, q, zero, zero, gravity=(0.0, 0.0, 0.0)) == 0.0)
    assert np.all(gravity_torque(dh, links, q, gravity=(0.0, 0.0, 0.0)) == 0.0)


def mass_matrix(dh, links, q: np.ndarray) -> np.ndarray:
    """M(q) (N, N): column j is τ(q, 0, e_j) without gravity."""
    n = dh.n_joints
    eye = np.eye(n)
    return inverse_dynamics(dh, links, np.tile(q, (n, 1)), np.zeros((n, n)), eye, gravity=(0.0, 0.0, 0.0)).T


@SETTINGS
@given(data=st.data())
def test_the_mass_matrix_is_symmetric_positive_semidefinite_and_tau_affine_in_qdd(assembly, data):
    dh, links, seed = data.draw(arms(assembly))
    q, qd, qdd = (x[0] for x in random_state(np.random.default_rng(seed), dh.prismatic, 1))
    M = mass_matrix(dh, links, q)
    scale = np.max(np.abs(M))
    np.testing.assert_allclose(M, M.T, rtol=0, atol=1e-12 * scale)
    # Positive semi-definite (the kinetic energy ½ q̇ᵀ M q̇ is never negative); definite unless a joint
    # moves only point masses on its own axis, which the draws allow (boxes of zero size).
    assert np.linalg.eigvalsh(0.5 * (M + M.T))[0] > -1e-12 * scale
    bias = inverse_dynamics(dh, links, q, qd, None)
    tau = inverse_dynamics(dh, links, q, qd, qdd)
    np.testing.assert_allclose(tau - bias, M @ qdd, rtol=0, atol=1e-9 * (np.max(np.abs(tau)) + scale))


@SETTINGS
@given(data=st.data())
def test_the_power_identity(assembly, data):
    """Without gravity, q̇ᵀ τ(q, q̇, 0) = d/dt(½ q̇ᵀ M q̇) at q̈ = 0 = ½ q̇ᵀ Ṁ q̇."""
    dh, links, seed = data.draw(arms(assembly))
    q, qd, _ = (x[0] for x in random_state(np.random.default_rng(seed), dh.prismatic, 1))
    power = qd @ inverse_dynamics(dh, links, q, qd, None, gravity=(0.0, 0.0, 0.0))
    h = 1e-6
    M_dot = (mass_matrix(dh, links, q + h * qd) - mass_matrix(dh, links, q - h * qd)) / (2 * h)
    expected = 0.5 * qd @ M_dot @ qd
    scale = np.max(np.abs(mass_matrix(dh, links, q))) * (qd @ qd) * (1.0 + np.max(np.abs(qd)))
    assert abs(power - expected) <= 1e-6 * scale, (power, expected)


@SETTINGS
@given(data=st.data(), rpy=st.tuples(*[st.floats(-math.pi, math.pi)] * 3))
def test_turning_the_world_changes_no_torque(assembly, data, rpy):
    dh, links, seed = data.draw(arms(assembly))
    q, qd, qdd = random_state(np.random.default_rng(seed), dh.prismatic, 3)
    turn = np.eye(4)
    turn[:3, :3] = rotation(rpy)
    turn[:3, 3] = (0.3, -1.0, 2.0)
    turned = dataclasses.replace(dh, base=turn @ dh.base)
    g = np.array([0.5, -1.0, -9.7])
    tau = inverse_dynamics(dh, links, q, qd, qdd, g)
    np.testing.assert_allclose(inverse_dynamics(turned, links, q, qd, qdd, turn[:3, :3] @ g), tau, rtol=0, atol=1e-10 * np.max(np.abs(tau)))


def test_a_batch_is_its_rows_and_shapes_are_checked():
    assembly = load(ARM_FILES[2])  # cylindrical_rppr: revolute and prismatic joints
    rng = np.random.default_rng(5)
    bodies = [Inertial(1.0 + k, rng.uniform(-0.1, 0.1, 3), np.diag([0.01, 0.02, 0.025])) for k in range(len(assembly.stages))]
    dh = generate_dh(assembly.chain())
    links = link_inertials(assembly, bodies, dh)
    q, qd, qdd = random_state(rng, dh.prismatic, 6)
    batch = inverse_dynamics(dh, links, q, qd, qdd)
    gravity = gravity_torque(dh, links, q)
    assert batch.shape == gravity.shape == q.shape
    for b in range(q.shape[0]):
        np.testing.assert_allclose(inverse_dynamics(dh, links, q[b], qd[b], qdd[b]), batch[b], rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(gravity_torque(dh, links, q[b]), gravity[b], rtol=1e-13, atol=1e-13)
    assert gravity_torque(dh, links, q[:0]).shape == (0, dh.n_joints)
    with pytest.raises(ValueError, match="shape"):
        gravity_torque(dh, links, q[:, :2])
    with pytest.raises(ValueError, match="qd must have the shape of q"):
        inverse_dynamics(dh, links, q, qd[:2], qdd)
    with pytest.raises(ValueError, match="link inertials"):
        gravity_torque(dh, links[1:], q)
    with pytest.raises(ValueError, match="gravity"):
        gravity_torque(dh, links, q, gravity=(0.0, math.nan, -9.81))
