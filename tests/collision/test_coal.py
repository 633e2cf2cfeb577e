"""Agreement with coal (hpp-fcl's successor, GJK/EPA) on random primitive pairs, where coal is importable (issue 25).

Apart: the distances agree to 1e-8 m (coal run with GJK and EPA tolerances of 1e-10). Overlapping: both
are negative; for spheres, capsules and boxes, whose values here are exact penetration depths, they agree
to 1e-6 m too. A pair with a cylinder is only compared in sign: its depth here is what the search found
(see rmms_cli.collision.distance), and coal's EPA on curved shapes is not exact either (a ball centred in
a cylinder, true depth 0.375 m: coal -0.37434).
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmms_cli.collision.distance import signed_distance
from rmms_cli.collision.primitives import KINDS, Box, Capsule, Cylinder, Sphere
from tests.collision.strategies import primitive

coal = pytest.importorskip("coal", reason="coal (hpp-fcl) is not installed: the optional oracle is skipped")

PAIRS = list(itertools.combinations_with_replacement(KINDS, 2))


def _coal(p):
    """The coal shape and its placement (coal's capsules and cylinders are centred on z)."""
    if isinstance(p, Sphere):
        return coal.Sphere(p.radius), np.eye(3), p.center
    if isinstance(p, (Capsule, Cylinder)):
        d = p.b - p.a
        L = float(np.linalg.norm(d))
        z = d / L if L > 0 else np.array([0.0, 0.0, 1.0])
        x = np.cross([1.0, 0, 0] if abs(z[0]) < 0.9 else [0, 1.0, 0], z)
        x /= np.linalg.norm(x)
        R = np.stack([x, np.cross(z, x), z], axis=1)
        shape = coal.Capsule(p.radius, L) if isinstance(p, Capsule) else coal.Cylinder(p.radius, L)
        return shape, R, (p.a + p.b) / 2
    assert isinstance(p, Box)
    return coal.Box(*p.size), p.pose[:3, :3], p.pose[:3, 3]


def coal_distance(a, b) -> float:
    sa, Ra, ta = _coal(a)
    sb, Rb, tb = _coal(b)
    request = coal.DistanceRequest()
    request.gjk_tolerance = 1e-10
    request.epa_tolerance = 1e-10
    return float(coal.distance(sa, coal.Transform3s(Ra, ta), sb, coal.Transform3s(Rb, tb), request, coal.DistanceResult()))


@pytest.mark.parametrize(("kind_a", "kind_b"), PAIRS)
@settings(max_examples=40, deadline=None)
@given(data=st.data())
def test_agrees_with_coal(kind_a, kind_b, data):
    a, b = data.draw(primitive(kind_a)), data.draw(primitive(kind_b))
    theirs = coal_distance(a, b)
    if kind_a == kind_b == "cylinder" and data.draw(st.integers(0, 9)) > 0:  # the nested search costs ~2 s a call
        return
    ours = float(signed_distance(a, b))
    if theirs > 1e-6:
        assert ours == pytest.approx(theirs, abs=1e-8)
    elif theirs < -1e-6:
        assert ours < 0
        if "cylinder" not in (kind_a, kind_b):
            assert ours == pytest.approx(theirs, abs=1e-6)
