"""Self-collision, floor and obstacle checks on the shipped arms (issue 25).

The oracle places each module's primitives by the modular FK (the assembly cut before the module, the
ground truth of rmms_cli.modular), not by the DH frames the checks use, and decides overlap by sampling
surfaces (tests/collision/sampling.py).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import rmms_cli
from rmms_cli.collision.checks import arm_bodies, arm_collides, distances, min_distance, self_distances
from rmms_cli.collision.primitives import Box, Capsule, Cylinder, Sphere
from rmms_cli.modular.assembly import Assembly, JointModule, joint_motion, modular_fk
from rmms_cli.spatial import se3
from tests.collision.sampling import sampled_overlap, surface_points
from tests.support import random_q

REPO = Path(__file__).resolve().parents[2]
SIX, SEVEN = REPO / "configs" / "rmms_6dof.yaml", REPO / "configs" / "rmms_7dof.yaml"
ARMS = {"6dof": SIX, "7dof": SEVEN}
#: Hand-built configurations (degrees): free, colliding with itself, reaching through the floor.
FREE = {"6dof": [[0] * 6, [30, 45, -60, 0, 30, 0], [0, 0, 170, 90, 90, 0]], "7dof": [[0] * 7, [20, 30, 0, -45, 0, 30, 0]]}
SELF = {"6dof": [[0, 0, 170, 0, 90, 0], [0, 0, -170, 0, -90, 0]], "7dof": [[0, 0, 0, 150, 0, 0, 0], [0, 0, 0, 0, 0, 150, 0]]}
FLOOR = {"6dof": [[0, 120, 30, 0, 0, 0]], "7dof": [[0, -120, 0, 0, 0, 0, 0], [0, 100, 0, 90, 0, 0, 0]]}


def _arm(name):
    return rmms_cli.load(str(ARMS[name]))


def oracle_world(assembly: Assembly, q: np.ndarray) -> list:
    """Every primitive in the world at q, by the modular FK of the assembly cut before its module."""
    out, j = [], 0
    for k, stage in enumerate(assembly.stages):
        prefix = Assembly(name="cut", stages=assembly.stages[:k], base=assembly.base, tool=se3.rot("z", stage.sigma))
        T = modular_fk(prefix.chain(), q[:j])
        m = stage.module
        for p in m.collision:
            if p.body == "output":  # turned (or slid) by its joint about the joint axis
                assert isinstance(m, JointModule)
                out.append(p.transformed(T @ m.Jo @ joint_motion([m.joint == "prismatic"], [q[j]])[0] @ se3.inv(m.Jo)))
            else:
                out.append(p.transformed(T))
        j += isinstance(m, JointModule)
    return out


def _same(p, r) -> bool:
    if isinstance(p, Sphere):
        return np.allclose(p.center, r.center, atol=1e-12)
    if isinstance(p, (Capsule, Cylinder)):
        return np.allclose(p.a, r.a, atol=1e-12) and np.allclose(p.b, r.b, atol=1e-12)
    assert isinstance(p, Box)
    return np.allclose(p.pose, r.pose, atol=1e-12)


@pytest.mark.parametrize("name", ARMS)
@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_primitives_ride_on_their_links_as_the_modular_fk_says(name, seed):
    arm = _arm(name)
    bodies = arm_bodies(arm.assembly, arm.dh)
    q = random_q(arm, seed=seed)
    from rmms_cli.kinematics.fk import dh_frames

    frames = dh_frames(arm.dh, q)
    oracle = oracle_world(arm.assembly, q)
    assert len(oracle) == len(bodies.primitives) > 0
    for placed, truth in zip(bodies.primitives, oracle):
        assert _same(placed.primitive.transformed(frames[placed.link]), truth), placed.label()


def _oracle_self_overlap(arm, bodies, q) -> bool:
    world = oracle_world(arm.assembly, q)
    return any(sampled_overlap(world[i], world[j], 0.004) for i, j in bodies.pairs)


def _oracle_below_floor(arm, bodies, q) -> bool:
    world = oracle_world(arm.assembly, q)
    return any(surface_points(world[k], 0.01)[:, 2].min() < 0 for k, p in enumerate(bodies.primitives) if p.link > 0)


@pytest.mark.parametrize("name", ARMS)
def test_free_configurations(name):
    arm = _arm(name)
    bodies = arm_bodies(arm.assembly, arm.dh)
    for q_deg in FREE[name]:
        q = np.radians(q_deg)
        assert not arm_collides(bodies, q), q_deg
        assert float(min_distance(bodies, q)[0]) > 0
        assert not _oracle_self_overlap(arm, bodies, q) and not _oracle_below_floor(arm, bodies, q), q_deg


@pytest.mark.parametrize("name", ARMS)
def test_self_collisions(name):
    arm = _arm(name)
    bodies = arm_bodies(arm.assembly, arm.dh, floor=None)
    for q_deg in SELF[name]:
        q = np.radians(q_deg)
        assert arm_collides(bodies, q), q_deg
        d, which = min_distance(bodies, q)
        i, j = bodies.pairs[int(which)]
        world = oracle_world(arm.assembly, q)
        assert float(d) < 0 and sampled_overlap(world[i], world[j], 0.004), (q_deg, bodies.labels()[int(which)])
        # ignoring that pair of modules leaves the configuration free of it
        stages = (bodies.primitives[i].stage, bodies.primitives[j].stage)
        ignored = arm_bodies(arm.assembly, arm.dh, ignore=[stages], floor=None)
        assert not any({p.stage for p in (ignored.primitives[a], ignored.primitives[b])} == set(stages) for a, b in ignored.pairs)


@pytest.mark.parametrize("name", ARMS)
def test_floor_collisions(name):
    arm = _arm(name)
    bodies = arm_bodies(arm.assembly, arm.dh)
    for q_deg in FLOOR[name]:
        q = np.radians(q_deg)
        assert _oracle_below_floor(arm, bodies, q) and not _oracle_self_overlap(arm, bodies, q), q_deg
        assert arm_collides(bodies, q), q_deg
        assert bodies.labels()[int(min_distance(bodies, q)[1])].endswith("and the floor")
        assert not arm_collides(arm_bodies(arm.assembly, arm.dh, floor=None), q)
        assert not arm_collides(arm_bodies(arm.assembly, arm.dh, floor=-2.0), q)


@pytest.mark.parametrize("name", ARMS)
def test_a_batch_is_its_configurations(name):
    arm = _arm(name)
    bodies = arm_bodies(arm.assembly, arm.dh)
    Q = np.vstack([np.radians(FREE[name] + SELF[name] + FLOOR[name]), random_q(arm, 20, seed=3)])
    together = distances(bodies, Q)
    assert np.array_equal(arm_collides(bodies, Q), np.array([arm_collides(bodies, q) for q in Q]))
    assert np.allclose(together, np.array([distances(bodies, q) for q in Q]), atol=1e-12)
    assert np.array_equal(self_distances(bodies, Q), together[:, : len(bodies.pairs)])
    assert together.shape[1] == len(bodies.labels())


def test_only_non_adjacent_links_are_checked():
    arm = _arm("7dof")
    bodies = arm_bodies(arm.assembly, arm.dh)
    links = [p.link for p in bodies.primitives]
    expected = {(i, j) for i in range(len(links)) for j in range(i + 1, len(links)) if abs(links[i] - links[j]) >= 2}
    assert {tuple(p) for p in bodies.pairs.tolist()} == expected


def test_an_obstacle_at_the_tool():
    arm = _arm("6dof")
    bodies = arm_bodies(arm.assembly, arm.dh)
    q = np.radians([30, 45, -60, 0, 30, 0])
    tool = arm.fk(q)[:3, 3]  # the DH FK of the tool, not the collision code
    block = Box(se3.trans(*tool), [0.3, 0.3, 0.3])  # the last sphere is 0.1 m behind the tool point
    assert arm_collides(bodies, q, [block])
    d, which = min_distance(bodies, q, [block])
    assert float(d) < 0 and bodies.labels(1)[int(which)].endswith("and obstacle 1")
    far = Sphere(tool + [0, 0, 0.5], 0.1)
    assert not arm_collides(bodies, q, [far])
    assert float(min_distance(bodies, q, [far])[0]) > 0


def test_ignore_must_name_modules_of_the_sequence():
    arm = _arm("6dof")
    with pytest.raises(ValueError, match="outside the sequence"):
        arm_bodies(arm.assembly, arm.dh, ignore=[(0, 99)])


@pytest.mark.parametrize("name", ARMS)
def test_culling_by_bounding_balls_changes_no_answer(name):
    """arm_collides skips the pairs whose bounding balls are apart: the same answers as every exact distance."""
    arm = _arm(name)
    bodies = arm_bodies(arm.assembly, arm.dh)
    Q = np.vstack([np.radians(FREE[name] + SELF[name] + FLOOR[name]), random_q(arm, 300, seed=11)])
    exact = distances(bodies, Q)
    assert np.array_equal(arm_collides(bodies, Q), np.any(exact < -1e-9, axis=1))
    from rmms_cli.kinematics.fk import dh_frames

    bound = bodies.lower_bounds(dh_frames(arm.dh, Q))
    assert np.all(bound <= exact[:, : len(bodies.pairs)] + 1e-12)  # a lower bound
    culled = distances(bodies, Q, cull=0.01)
    near = exact < 0.01
    assert np.allclose(culled[near], exact[near], atol=1e-9) and np.all(culled[~near] >= 0.01 - 1e-9)  # the searches differ ~1e-10
    d, which = min_distance(bodies, Q)  # culled by the smallest upper bound: the same minimum and pair
    assert np.allclose(d, exact.min(axis=1), atol=1e-9)
    assert np.allclose(exact[np.arange(len(Q)), which], d, atol=1e-9)


def test_the_model_pickles():
    """A model goes to other processes (a search's workers) and gives the same answers there."""
    import pickle

    arm = _arm("7dof")
    bodies = arm_bodies(arm.assembly, arm.dh)
    Q = random_q(arm, 10, seed=2)
    again = pickle.loads(pickle.dumps(bodies))
    assert np.array_equal(distances(again, Q), distances(bodies, Q))
