"""The :class:`Inertial` value type against the definitions, on clouds of point masses.

For K point masses, mass, CoM and inertia about the CoM follow from their definitions (the inertia
through its quadratic form, the rotational kinetic energy: ωᵀ I ω = Σ w |ω × r|²). ``transformed``
is the cloud moved rigidly; ``combined`` is the union of two clouds. Every cloud's inertia is valid;
matrices that no mass distribution has are refused with a one-line input error.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from rmms_cli.dynamics.inertial import INERTIA_REL_TOL, Inertial, combine, inertia_defect, point_mass
from rmms_cli.errors import RmmsInputError
from rmms_cli.modular.assembly import MAX_MASS
from tests.dynamics.arms import cloud_inertial, rotation

points = hnp.arrays(float, st.tuples(st.integers(1, 8), st.just(3)), elements=st.floats(-2.0, 2.0))
rpys = st.tuples(*[st.floats(-math.pi, math.pi)] * 3)
translations = st.tuples(*[st.floats(-5.0, 5.0)] * 3)


def weights_for(draw_list: list[float], k: int) -> np.ndarray:
    return np.array((draw_list * k)[:k]) if draw_list else np.ones(k)


def quadratic_form(points: np.ndarray, weights: np.ndarray, com: np.ndarray, omega: np.ndarray) -> float:
    """Σ w |ω × (p - c)|²: twice the kinetic energy of the cloud turning at ω about c."""
    r = points - com
    return float(np.sum(weights * np.sum(np.cross(omega, r) ** 2, axis=1)))


def cloud(pts: np.ndarray, ws: list[float]) -> tuple[Inertial, np.ndarray]:
    w = weights_for(ws, pts.shape[0])
    return Inertial(*cloud_inertial(pts, w)), w


weight_lists = st.lists(st.floats(0.01, 10.0), min_size=1, max_size=8)


@settings(max_examples=60, deadline=None)
@given(pts=points, ws=weight_lists, omega=st.tuples(*[st.floats(-3, 3)] * 3))
def test_a_cloud_is_valid_and_its_inertia_is_the_kinetic_energy(pts, ws, omega):
    body, w = cloud(pts, ws)
    omega = np.array(omega)
    assert inertia_defect(body.mass, body.inertia) is None
    expected = quadratic_form(pts, w, body.com, omega)
    assert omega @ body.inertia @ omega == pytest.approx(expected, rel=1e-9, abs=1e-9)
    ixx, iyy, izz, ixy, ixz, iyz = body.six
    np.testing.assert_array_equal(body.inertia, [[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    np.testing.assert_array_equal(Inertial(body.mass, body.com, body.six).inertia, body.inertia)


@settings(max_examples=60, deadline=None)
@given(pts=points, ws=weight_lists, rpy=rpys, t=translations)
def test_transformed_is_the_cloud_moved(pts, ws, rpy, t):
    body, w = cloud(pts, ws)
    T = np.eye(4)
    T[:3, :3] = rotation(rpy)
    T[:3, 3] = t
    moved = body.transformed(T)
    direct = Inertial(*cloud_inertial(pts @ T[:3, :3].T + T[:3, 3], w))
    assert moved.mass == direct.mass
    np.testing.assert_allclose(moved.com, direct.com, rtol=0, atol=1e-12 * (1 + np.abs(direct.com).max()))
    np.testing.assert_allclose(moved.inertia, direct.inertia, rtol=0, atol=1e-12 * (1 + np.abs(direct.inertia).max()))
    back = moved.transformed(np.linalg.inv(T))
    np.testing.assert_allclose(back.inertia, body.inertia, rtol=0, atol=1e-12 * (1 + np.abs(body.inertia).max()))


@settings(max_examples=60, deadline=None)
@given(a=points, b=points, wa=weight_lists, wb=weight_lists)
def test_combined_is_the_union_of_the_clouds(a, b, wa, wb):
    first, w1 = cloud(a, wa)
    second, w2 = cloud(b, wb)
    joined = first.combined(second)
    direct = Inertial(*cloud_inertial(np.vstack([a, b]), np.concatenate([w1, w2])))
    assert joined.mass == pytest.approx(direct.mass, rel=1e-15)
    np.testing.assert_allclose(joined.com, direct.com, rtol=0, atol=1e-12)
    np.testing.assert_allclose(joined.inertia, direct.inertia, rtol=0, atol=1e-11 * (1 + np.abs(direct.inertia).max()))
    np.testing.assert_allclose(combine([first, second, Inertial(0.0)]).inertia, joined.inertia, rtol=0, atol=1e-12 * (1 + np.abs(joined.inertia).max()))


def test_zero_bodies_and_point_masses():
    nothing = combine([])
    assert nothing.mass == 0.0 and not nothing.com.any() and not nothing.inertia.any()
    two = point_mass(1.0, (1.0, 0.0, 0.0)).combined(point_mass(1.0, (-1.0, 0.0, 0.0)))
    np.testing.assert_allclose(two.com, 0.0)
    np.testing.assert_allclose(two.inertia, np.diag([0.0, 2.0, 2.0]))  # two 1 kg masses 1 m from the y and z axes
    ghost = Inertial(0.0, np.array([1.0, 1.0, 1.0])).combined(Inertial(0.0, np.array([3.0, 1.0, 1.0])))
    assert ghost.mass == 0.0 and ghost.com.tolist() == [2.0, 1.0, 1.0]


def test_arrays_are_read_only_and_the_callers_array_is_not_shared():
    com = np.array([0.1, 0.2, 0.3])
    body = Inertial(1.0, com, np.diag([1.0, 1.0, 1.0]))
    com[0] = 9.0
    assert body.com[0] == 0.1
    with pytest.raises(ValueError):
        body.com[1] = 0.0
    with pytest.raises(ValueError):
        body.inertia[0, 0] = 0.0
    with pytest.raises(AttributeError):
        body.mass = 2.0  # type: ignore[misc]  # writing a frozen field is the point


def test_a_thin_rod_printed_to_six_digits_is_accepted():
    """λ1 + λ2 = λ3 exactly for a rod of no thickness; rounding may break it by a part in a million."""
    rod = 1.0 / 12.0
    Inertial(1.0, inertia=(0.0, round(rod, 6), round(rod, 6), 0.0, 0.0, 0.0))
    Inertial(1.0, inertia=(1e-7, 0.0833333, 0.0833335, 0.0, 0.0, 0.0))


@pytest.mark.parametrize(
    ("mass", "inertia", "message"),
    [
        (-1.0, (0.1, 0.1, 0.1, 0, 0, 0), r"mass -1 kg is outside 0 to"),
        (2 * MAX_MASS, (0.1, 0.1, 0.1, 0, 0, 0), r"outside 0 to 10000 kg"),
        (math.nan, (0.1, 0.1, 0.1, 0, 0, 0), r"mass must be a finite number"),
        (True, (0.1, 0.1, 0.1, 0, 0, 0), r"mass must be a finite number"),
        (1.0, (0.1, 0.1, math.inf, 0, 0, 0), r"inertia must be finite"),
        (1.0, (0.1, 0.1, -0.01, 0, 0, 0), r"negative principal moment"),
        (1.0, (0.1, 0.1, 0.3, 0, 0, 0), r"triangle inequality"),
        (1.0, (0.1, 0.1, 0.1, 0.2, 0, 0), r"negative principal moment"),
        (1.0, [[0.1, 0.01, 0], [0.0, 0.1, 0], [0, 0, 0.1]], r"not symmetric"),
        (1.0, (0.1, 0.1), r"6 numbers"),
        (0.0, (0.1, 0.1, 0.1, 0, 0, 0), r"zero mass"),
    ],
)
def test_impossible_bodies_are_refused(mass, inertia, message):
    with pytest.raises(RmmsInputError, match=message) as info:
        Inertial(mass, np.zeros(3), inertia)
    assert "\n" not in str(info.value)


def test_the_triangle_tolerance_is_relative():
    good = 1.0 + 0.5 * INERTIA_REL_TOL
    Inertial(1.0, inertia=(0.5, 0.5, good, 0.0, 0.0, 0.0))  # λ1 + λ2 = 1 < λ3 by less than the tolerance of the trace (2)
    with pytest.raises(RmmsInputError, match="triangle"):
        Inertial(1.0, inertia=(0.5, 0.5, 1.0 + 4 * INERTIA_REL_TOL, 0.0, 0.0, 0.0))


def test_combined_refuses_an_overweight_body_and_transformed_a_non_rigid_matrix():
    heavy = Inertial(0.6 * MAX_MASS)
    with pytest.raises(RmmsInputError, match="over 10000 kg"):
        heavy.combined(heavy)
    with pytest.raises(ValueError, match="rigid"):
        heavy.transformed(np.diag([2.0, 1.0, 1.0, 1.0]))
    with pytest.raises(RmmsInputError, match="3 numbers"):
        Inertial(1.0, np.zeros(2))
