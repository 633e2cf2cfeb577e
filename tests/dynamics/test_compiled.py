"""The compiled gravity torque (numba) against the numpy one it is derived from (skipped without numba).

Both run the same operations in the same order except cos and sin (the C library's against numpy's):
they agree to a few units in the last place, on every shipped arm, both conventions, random bodies,
twists, payloads and gravity vectors, for batches and single vectors.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rmms_cli.dh.generation import generate_dh
from rmms_cli.dh.table import to_modified
from rmms_cli.dynamics.links import link_inertials
from rmms_cli.dynamics.rnea import gravity_torque
from tests.dynamics.arms import ARM_FILES, arm_id, inertials, load, random_state, twisted

compiled = pytest.importorskip("rmms_cli.dynamics.compiled", reason="numba (the fast extra) is not installed")


@pytest.fixture(scope="module", params=ARM_FILES, ids=arm_id)
def assembly(request):
    return load(request.param)


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=st.data())
def test_compiled_equals_numpy(assembly, data):
    n = len(assembly.stages)
    arm = twisted(assembly, data.draw(st.lists(st.floats(-math.pi, math.pi), min_size=n, max_size=n)))
    bodies = data.draw(st.lists(inertials(), min_size=n, max_size=n))
    dh = generate_dh(arm.chain(), arm.name)
    if data.draw(st.booleans()):
        dh = to_modified(dh)
    links = link_inertials(arm, bodies, dh, data.draw(st.none() | inertials(max_mass=5.0)))
    gravity = data.draw(st.sampled_from([(0.0, 0.0, -9.81), (0.3, -1.2, -9.7)]))
    q = random_state(np.random.default_rng(data.draw(st.integers(0, 2**32 - 1))), dh.prismatic, 40)[0]
    reference = gravity_torque(dh, links, q, gravity)
    ours = compiled.gravity_torque_compiled(dh, links, q, gravity)
    assert ours.shape == reference.shape
    np.testing.assert_allclose(ours, reference, rtol=0, atol=1e-13 * np.max(np.abs(reference)))
    np.testing.assert_allclose(compiled.gravity_torque_compiled(dh, links, q[3], gravity), reference[3], rtol=0, atol=1e-13 * np.max(np.abs(reference)))
