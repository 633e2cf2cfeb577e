"""The signed distance of every pair of primitive kinds against brute force (issue 25).

The oracle samples each solid's surface on a grid of known spacing s (tests/collision/sampling.py) and
tests membership by each solid's defining inequalities. For every pair: the sampled minimum distance is
never below the exact distance (every sample is a point of the solid), and, when the solids are apart,
it is within 2 s of it at two spacings (it converges to it as s -> 0); the solids overlap (a sample of
one lies inside the other) iff the value is negative.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rmms_cli.collision.distance import kernel_distance, local_arrays, signed_distance, world_arrays
from rmms_cli.collision.primitives import KINDS, Box, Capsule, Cylinder, Sphere
from tests.collision.sampling import inside, sampled_distance, sampled_overlap, surface_points
from tests.collision.strategies import primitive

PAIRS = list(itertools.combinations_with_replacement(KINDS, 2))
SPACING = 0.02


def batch(kind_a, As, kind_b, Bs):
    """One vectorized call for a list of pairs of the same kinds (the form the arm checks use)."""
    eye = np.broadcast_to(np.eye(4), (len(As), 4, 4))
    wa = world_arrays(kind_a, local_arrays(kind_a, As), eye)
    wb = world_arrays(kind_b, local_arrays(kind_b, Bs), eye)
    return kernel_distance(kind_a, wa, kind_b, wb)


def _check_pair(a, b, d):
    far = sampled_distance(a, b, SPACING)
    assert far >= d - 1e-9, (a, b, d, far)
    if d > 1e-9:
        assert not sampled_overlap(a, b, SPACING), (a, b, d)
        assert far <= d + 2 * SPACING + 1e-9, (a, b, d, far)
        finer = sampled_distance(a, b, SPACING / 3)
        assert d - 1e-9 <= finer <= d + 2 * SPACING / 3 + 1e-9, (a, b, d, finer)
    elif d < -3 * SPACING:
        assert sampled_overlap(a, b, SPACING), (a, b, d)


def _pairs(kind_a, kind_b, n):
    return st.lists(st.tuples(primitive(kind_a), primitive(kind_b)), min_size=n, max_size=n)


@pytest.mark.parametrize(("kind_a", "kind_b"), [p for p in PAIRS if p != ("cylinder", "cylinder")])
@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_every_pair_agrees_with_sampled_surfaces(kind_a, kind_b, data):
    pairs = data.draw(_pairs(kind_a, kind_b, 4))
    d = batch(kind_a, [a for a, _ in pairs], kind_b, [b for _, b in pairs])
    for (a, b), value in zip(pairs, d):
        _check_pair(a, b, float(value))


@settings(max_examples=3, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(pairs=_pairs("cylinder", "cylinder", 6))
def test_cylinder_pairs_agree_with_sampled_surfaces(pairs):
    d = batch("cylinder", [a for a, _ in pairs], "cylinder", [b for _, b in pairs])
    for (a, b), value in zip(pairs, d):
        _check_pair(a, b, float(value))


@pytest.mark.parametrize(("kind_a", "kind_b"), [p for p in PAIRS if "cylinder" not in p or "sphere" in p])
@settings(max_examples=25, deadline=None)
@given(data=st.data())
def test_single_batch_and_swapped_agree(kind_a, kind_b, data):
    a, b = data.draw(primitive(kind_a)), data.draw(primitive(kind_b))
    d = float(signed_distance(a, b))
    assert abs(float(signed_distance(b, a)) - d) <= 1e-12
    assert abs(float(batch(kind_a, [a], kind_b, [b])[0]) - d) <= 1e-12


@given(a=primitive("capsule"), b=primitive("box"), q=st.tuples(*[st.floats(-np.pi, np.pi)] * 3))
@settings(max_examples=25, deadline=None)
def test_a_common_rigid_motion_keeps_the_distance(a, b, q):
    from tests.collision.strategies import rotation

    T = np.eye(4)
    T[:3, :3], T[:3, 3] = rotation((1.0, *q)), [0.4, -0.2, 0.1]
    assert abs(float(signed_distance(a, b, T, T)) - float(signed_distance(a, b))) <= 1e-12


def test_exact_values_on_hand_built_pairs():
    s = Sphere([0, 0, 0], 0.1)
    assert float(signed_distance(s, Sphere([0.5, 0, 0], 0.2))) == pytest.approx(0.2)
    assert float(signed_distance(s, Capsule([0.3, -1, 0], [0.3, 1, 0], 0.05))) == pytest.approx(0.15)
    box = Box(np.eye(4), [0.2, 0.2, 0.2])
    assert float(signed_distance(box, Sphere([0.3, 0.3, 0], 0.1))) == pytest.approx(np.hypot(0.2, 0.2) - 0.1)
    assert float(signed_distance(box, Sphere([0.05, 0, 0], 0.01))) == pytest.approx(-0.06)  # depth 0.05 to the face, + r
    T = np.eye(4)
    T[0, 3] = 0.35
    assert float(signed_distance(box, box, None, T)) == pytest.approx(0.15)
    T[0, 3] = 0.15
    assert float(signed_distance(box, box, None, T)) == pytest.approx(-0.05)
    cyl = Cylinder([0, 0, -0.1], [0, 0, 0.1], 0.1)
    assert float(signed_distance(cyl, Capsule([0.3, 0, -1], [0.3, 0, 1], 0.05))) == pytest.approx(0.15, abs=1e-9)
    assert float(signed_distance(cyl, Cylinder([0, 0, 0.3], [0, 0, 0.5], 0.05))) == pytest.approx(0.2, abs=1e-9)
    assert float(signed_distance(cyl, box, None, T)) < 0


def test_the_oracle_is_sound():
    """The samples lie on the surfaces and the membership tests say so at the boundary."""
    for p in (Sphere([0, 0, 0], 0.1), Capsule([0, 0, 0], [0, 0, 0.2], 0.05), Cylinder([0, 0, 0], [0.1, 0, 0], 0.05),
              Box(np.eye(4), [0.1, 0.2, 0.3])):
        pts = surface_points(p, 0.01)
        assert inside(p, pts, -1e-9).all() and not inside(p, pts, 1e-6).any()


@pytest.mark.parametrize("offset", [0.0, 0.1, 0.3, 0.45])
def test_overlapping_parallel_cylinders_overlap(offset):
    """Parallel cylinders' slices lie in parallel planes, which overlap by 0 at most: the overlap must still show.

    Two cylinders of radius 0.25 with axes ``offset`` apart overlap by 0.5 - offset (radially); the signed
    distance must be negative (a collision), whatever the search over slices found.
    """
    from rmms_cli.collision.primitives import Cylinder

    a = Cylinder(np.array([0.0, 0.0, 0.0]), np.array([0.0, 0.0, 0.5]), 0.25)
    for direction in (np.array([1.0, 0.0, 0.0]), np.array([0.6, 0.8, 0.0])):
        b = Cylinder(offset * direction, offset * direction + np.array([0.0, 0.0, 0.5]), 0.25)
        d = float(signed_distance(a, b))
        assert d < -1e-3, (offset, direction, d)
        assert d >= -(0.5 - offset) - 0.5 - 1e-9  # no deeper than the radial overlap plus the length
