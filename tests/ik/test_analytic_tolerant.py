"""Arms near a family (issue 23): solved on the nearest exact arm, each solution polished on the real one.

The arms are those of :func:`tests.ik.analytic_arms.skew_arm`: every line of an arm built in a
family turned and moved by 1e-5 to 1e-7 (rad, and rad · 1 m), so the modular chain of the skewed
lines is the independent oracle of the pose. The numeric solver, from 200 random starts, finds
nothing the closed form misses; every returned solution reaches the target by the modular FK; a
candidate that the polish cannot bring to the solver's tolerance is counted, never returned.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from rmms_cli.ik import IKOptions, solve_batch
from rmms_cli.ik.analytic import AnalyticSolver, classify
from rmms_cli.ik.analytic import solver as solver_module
from rmms_cli.ik.analytic.tolerant import FAMILY_TOL, MAX_FAMILY_TOL, snap
from rmms_cli.modular.assembly import modular_fk
from tests.ik.analytic_arms import FAMILIES, arm, skew_arm
from tests.ik.test_analytic_solver import contains, pose_errors

STARTS = 200


def tolerance_for(skew: float) -> float:
    """A family tolerance that takes in an arm skewed by ``skew`` (two lines turned apart: 2 skew; 20 skew is safe)."""
    return min(MAX_FAMILY_TOL, max(FAMILY_TOL, 20.0 * skew))


def random_q(chain, rng, count=None):
    lo = np.where(np.isfinite(chain.limits[:, 0]), chain.limits[:, 0], -math.pi)
    hi = np.where(np.isfinite(chain.limits[:, 1]), chain.limits[:, 1], math.pi)
    return rng.uniform(lo, hi, None if count is None else (count, len(lo)))


def dh_fk(dh, q):
    """world_T_tool by the product of DH matrices, written here (standard or modified; θ + q or d + q)."""
    T = np.array(dh.base, dtype=float)
    for i in range(dh.n_joints):
        th = dh.theta[i] + (0.0 if dh.prismatic[i] else q[i])
        d = dh.d[i] + (q[i] if dh.prismatic[i] else 0.0)
        ct, st, ca, sa = math.cos(th), math.sin(th), math.cos(dh.alpha[i]), math.sin(dh.alpha[i])
        if dh.convention == "standard":
            A = np.array([[ct, -st * ca, st * sa, dh.a[i] * ct], [st, ct * ca, -ct * sa, dh.a[i] * st], [0, sa, ca, d], [0, 0, 0, 1.0]])
        else:
            A = np.array([[ct, -st, 0, dh.a[i]], [st * ca, ct * ca, -sa, -sa * d], [st * sa, ct * sa, ca, ca * d], [0, 0, 0, 1.0]])
        T = T @ A
    return T @ dh.tool


def perturbed(name, seed, delta):
    """The DH table of an arm of the family with every α and θ moved by up to δ rad and every a, d by δ times its size."""
    dh, chain = arm(name, seed)
    rng = np.random.default_rng(seed + 1)
    size = dh.length_scale()
    n = dh.n_joints
    return dataclasses.replace(
        dh, alpha=dh.alpha + delta * rng.uniform(-1, 1, n), theta=dh.theta + delta * rng.uniform(-1, 1, n),
        a=dh.a + delta * size * rng.uniform(-1, 1, n), d=dh.d + delta * size * rng.uniform(-1, 1, n),
    ), chain


def pose_error(dh, q, T):
    F = dh_fk(dh, q)
    R = F[:3, :3].T @ T[:3, :3]
    vee = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    angle = math.atan2(0.5 * float(np.linalg.norm(vee)), 0.5 * (float(np.trace(R)) - 1.0))  # accurate near 0
    return float(np.linalg.norm(F[:3, 3] - T[:3, 3])) / dh.length_scale(), angle


def smallest_singular_value(dh, q):
    from rmms_cli.kinematics.jacobian import geometric_jacobian

    J = geometric_jacobian(dh, q)
    J[:3] /= dh.length_scale()
    return float(np.linalg.svd(J, compute_uv=False).min())


@pytest.mark.parametrize("name", FAMILIES)
@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**16), exponent=st.sampled_from([-5, -6, -7]))
def test_every_numeric_solution_is_among_the_polished_ones(name, seed, exponent):
    """A DH table of the family moved by 1e-5..1e-7: what the numeric solver finds from 200 starts, the closed form returns."""
    delta = 10.0**exponent
    dh, chain = perturbed(name, seed, delta)
    solver = AnalyticSolver(dh, family_tol=tolerance_for(delta))
    c = solver.classification
    assert c.name == name and (c.tolerant or classify(dh, family_tol=0.0).name == name)
    rng = np.random.default_rng(seed)
    q = random_q(chain, rng)
    # Near a singularity two branches of the real arm are closer than the arms are apart, and the exact arm's
    # candidates (one double root) cannot tell them apart: such targets are left out (docs/analytic-ik.md).
    assume(smallest_singular_value(dh, q) > 1e-2)
    T = dh_fk(dh, q)
    sol = solver.solve_one(T)
    ours = np.concatenate([sol.q, sol.outside_q])
    assert len(ours) <= 8
    for qs in ours:  # every returned solution reaches the target by the DH product written here
        pos, rot = pose_error(dh, qs, T)
        assert pos <= 1e-9 and rot <= 1e-9
    assert contains(ours, q, dh.prismatic, tol=1e-6)  # the generating joint vector is found
    if c.tolerant:
        assert np.all(sol.polished >= 1)  # none was exact as the nearest exact arm gave it
    starts = random_q(chain, rng, STARTS)
    options = IKOptions(method="sr", restarts=0, eps=1e-12, max_iter=100)
    found = [r.q for r in solve_batch(dh, np.repeat(T[None], STARTS, axis=0), starts, options, backend="numpy") if r.converged]
    assert found  # (the test must see numeric solutions to say something)
    for qn in found:
        assert contains(ours, qn, dh.prismatic, tol=1e-6), (name, seed, delta, qn)


@pytest.mark.parametrize("name", ["spherical_456+parallel_23", "parallel_234+intersecting_56", "spherical_456+intersecting_12"])
@pytest.mark.parametrize("skew", [1e-5, 1e-7])
def test_skewed_modules_by_the_modular_fk(name, skew):
    """Lines skewed in the modules themselves (the DH table of nearly parallel axes has offsets of 1e4 m and more):
    the family is found on the arm's own size, and every returned solution reaches the target by the modular FK."""
    dh, chain = skew_arm(name, 2, skew)
    assert classify(dh, family_tol=0.0).decomposition is None
    solver = AnalyticSolver(dh, family_tol=tolerance_for(skew))
    assert solver.classification.name == name and solver.classification.tolerant
    rng = np.random.default_rng(2)
    for _ in range(5):
        q = random_q(chain, rng)
        T = modular_fk(chain, q)
        sol = solver.solve_one(T)
        ours = np.concatenate([sol.q, sol.outside_q])
        assert contains(ours, q, dh.prismatic, tol=1e-6)
        pos, rot = pose_errors(chain, ours, T)
        assert pos.max() <= 1e-8 and rot.max() <= 1e-8  # m (an arm of about 1 m), rad


def test_a_candidate_that_the_polish_cannot_bring_home_is_dropped_and_counted(monkeypatch):
    """Without Newton steps no candidate of a skewed arm reaches the tolerance: none is returned, each is counted."""
    dh, chain = skew_arm("spherical_456+parallel_23", 3, 1e-6)
    T = modular_fk(chain, random_q(chain, np.random.default_rng(3)))
    solver = AnalyticSolver(dh, family_tol=1e-4)
    assert solver.solve_one(T).counts[0] > 0 and solver.solve_one(T).dropped[0] == 0
    monkeypatch.setattr(solver_module, "POLISH_STEPS", 0)
    for sol in (solver.solve_one(T), solver.solve(T[None])):
        assert sol.counts[0] == 0 and len(sol.outside_q) == 0 and sol.dropped[0] >= 2


def test_the_default_tolerance_and_none():
    dh, _ = skew_arm("parallel_234+intersecting_56", 5, 1e-7)
    assert classify(dh).tolerant and classify(dh).name == "parallel_234+intersecting_56"
    assert "within" in classify(dh).description and "polished on this arm" in classify(dh).description
    assert classify(dh, family_tol=0.0).name is None
    assert classify(skew_arm("parallel_234+intersecting_56", 5, 1e-4)[0]).name is None  # 1e-4 is beyond the default 1e-6
    exact, _ = arm("parallel_234+intersecting_56", 5)
    assert not classify(exact).tolerant  # an exact arm stays exact


@pytest.mark.parametrize("name", FAMILIES)
def test_the_nearest_exact_arm_is_in_the_family_and_near(name):
    """The arm the closed form solves: its relations exact (snapping it again moves nothing), its poses near the real arm's."""
    dh, chain = skew_arm(name, 9, 1e-6)
    c = AnalyticSolver(dh, family_tol=1e-4).classification
    d = c.decomposition
    assert d is not None and c.deviation <= 1e-4
    again, moved = snap(d)
    assert moved <= 1e-15 and np.array_equal(again.h, d.chain.h)
    q = random_q(chain, np.random.default_rng(9), 20)
    for qk in q:
        lines = qk[list(d.chain.joints)]  # the decomposition's joint order (reversed arms: T⁻¹)
        F = d.chain.fk(lines)
        T = modular_fk(chain, qk)
        if d.inverse_target:
            T = np.linalg.inv(T)
        assert np.abs(F - T).max() <= 1e-4 * d.chain.scale
