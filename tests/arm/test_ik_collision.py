"""``Arm.ik(collision=True, obstacles=..., floor=...)`` (issue 25): a colliding solution is not valid; the closed form
takes another branch, the numeric solver another restart, and a target reached only in collision is not
converged, its message naming the pair.

The plants are configurations of ``rmms_6dof`` checked by two oracles, neither the code under test's
placement: the primitives placed by the modular FK (:func:`tests.collision.test_arms.oracle_world`) and
judged by coal's distance (where coal is installed, else by sampling their surfaces,
:mod:`tests.collision.sampling`), the floor by the lowest sampled surface point. The checks of
:mod:`rmms_cli.collision.checks` on the DH links are asserted as well.
"""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import rmms_cli
from rmms_cli.arm.collision import CollisionCheck
from rmms_cli.collision.checks import arm_bodies, arm_collides
from rmms_cli.collision.primitives import Sphere
from rmms_cli.modular.assembly import modular_fk
from tests.collision.sampling import sampled_overlap, surface_points
from tests.collision.test_arms import oracle_world
from tests.conftest import CONFIGS
from tests.support import random_q

if importlib.util.find_spec("coal") is not None:
    from tests.collision.test_coal import coal_distance
else:  # coal is optional: the sampling oracle instead
    coal_distance = None

SIX = CONFIGS / "rmms_6dof.yaml"
#: A target whose closed-form solution nearest to home drives pivot_a (module 4) through the floor; this
#: configuration reaches it too, free (4 of the 8 solutions inside the limits are).
THROUGH_THE_FLOOR = [-31, 63, -58, 36, 55, -126]
#: A target reached only with the wrist through the floor (both solutions inside the limits), the tool above it.
ONLY_IN_THE_FLOOR = [0, 100, -10, 0, 80, 0]
#: A target whose two solutions inside the limits are both free.
FREE = [0, 90, 20, 0, 70, 0]


def six():
    return rmms_cli.load(str(SIX))


def target(arm, q_deg) -> np.ndarray:
    """The pose of the modular FK at q (degrees): an independent target."""
    return modular_fk(arm.chain, np.radians(q_deg))


def _apart(a, b) -> float:
    """Signed distance by coal where installed, else +1 / -1 from sampling (overlap or not)."""
    if coal_distance is not None:
        return coal_distance(a, b)
    return -1.0 if sampled_overlap(a, b, 0.004) else 1.0


def oracle_collisions(arm, q, obstacles=(), floor: float | None = 0.0) -> list[str]:
    """What collides at q, by the oracles: ``"i-j"`` self pairs, ``"floor k"``, ``"obstacle m k"`` (primitive indices)."""
    bodies = arm_bodies(arm.assembly, arm.dh, floor=None)  # only for the list of non-adjacent pairs and the moving links
    world = oracle_world(arm.assembly, np.asarray(q, dtype=float))
    hits = [f"{i}-{j}" for i, j in bodies.pairs if _apart(world[i], world[j]) < -1e-6]
    moving = [k for k, p in enumerate(bodies.primitives) if p.link > 0]
    if floor is not None:
        hits += [f"floor {k}" for k in moving if surface_points(world[k], 0.005)[:, 2].min() < floor - 1e-3]
    hits += [f"obstacle {m} {k}" for m, o in enumerate(obstacles) for k in range(len(world)) if _apart(o, world[k]) < -1e-6]
    return hits


def test_the_plants():
    arm = six()
    every = arm.ik_all(target(arm, THROUGH_THE_FLOOR))
    assert len(every) == 8
    first = oracle_collisions(arm, every[0].q)
    assert first and all(h.startswith("floor") for h in first)  # the nearest to home goes through the floor
    assert sum(not oracle_collisions(arm, s.q) for s in every) >= 1
    assert not oracle_collisions(arm, np.radians(THROUGH_THE_FLOOR))
    only = arm.ik_all(target(arm, ONLY_IN_THE_FLOOR))
    assert only and all(oracle_collisions(arm, s.q) for s in only)
    assert modular_fk(arm.chain, np.radians(ONLY_IN_THE_FLOOR))[2, 3] > 0.05  # the tool is above the floor
    assert all(not oracle_collisions(arm, s.q) for s in arm.ik_all(target(arm, FREE)))


def test_the_closed_form_takes_the_nearest_free_branch():
    arm = six()
    T = target(arm, THROUGH_THE_FLOOR)
    plain = arm.ik(T)
    assert plain.converged and plain.collision_free is None and oracle_collisions(arm, plain.q)
    r = arm.ik(T, collision=True)
    assert r.converged and r.collision_free is True and r.method == "analytic"
    np.testing.assert_allclose(modular_fk(arm.chain, r.q), T, atol=1e-9)
    assert not oracle_collisions(arm, r.q)
    assert not arm_collides(arm_bodies(arm.assembly, arm.dh), r.q)  # rmms_cli.collision.checks directly
    free = [s.q for s in arm.ik_all(T) if not oracle_collisions(arm, s.q)]
    np.testing.assert_allclose(r.q, free[0], atol=1e-12)  # the nearest to home of the free ones


def test_the_numeric_solver_keeps_trying_restarts():
    arm = six()
    T = target(arm, THROUGH_THE_FLOOR)
    start = arm.ik_all(T)[0].q  # the branch through the floor: sr converges there first
    plain = arm.ik(T, start, method="sr")
    assert plain.converged and plain.restarts_used == 0 and oracle_collisions(arm, plain.q)
    r = arm.ik(T, start, method="sr", collision=True)
    assert r.converged and r.collision_free is True and r.restarts_used > 0
    np.testing.assert_allclose(modular_fk(arm.chain, r.q), T, atol=1e-6)
    assert not oracle_collisions(arm, r.q)


def test_an_obstacle_on_the_nearest_solution_moves_it():
    arm = six()
    T = target(arm, FREE)
    a, b = arm.ik_all(T)[:2]
    world_a = oracle_world(arm.assembly, a.q)
    # a ball on the middle of a capsule of the nearest solution's upper arm, where the other solution is not
    ball = Sphere((world_a[5].a + world_a[5].b) / 2, 0.03)
    assert oracle_collisions(arm, a.q, [ball]) and not oracle_collisions(arm, b.q, [ball])
    r = arm.ik(T, collision=True, obstacles=[ball])
    assert r.converged and r.collision_free is True
    np.testing.assert_allclose(r.q, b.q, atol=1e-12)
    assert not arm_collides(arm_bodies(arm.assembly, arm.dh), r.q, [ball])
    assert arm.ik(T, obstacles=[]).collision_free is True  # obstacles alone turn the check on


def test_reached_only_in_collision_is_not_converged_and_names_the_pair():
    arm = six()
    T = target(arm, ONLY_IN_THE_FLOOR)
    r = arm.ik(T, collision=True)
    assert not r.converged and r.collision_free is False
    np.testing.assert_allclose(modular_fk(arm.chain, r.q), T, atol=1e-9)  # it does reach the target
    d, pair = CollisionCheck(arm).closest(r.q)
    assert d < 0 and pair.endswith("and the floor")
    assert r.message.startswith("the target is reached only in collision (2 solutions inside the joint limits, every one collides")
    assert pair in r.message
    floor_hits = [h for h in oracle_collisions(arm, r.q) if h.startswith("floor")]
    prims = arm_bodies(arm.assembly, arm.dh, floor=None).primitives
    assert pair.removesuffix(" and the floor") in {prims[int(h.split()[1])].label() for h in floor_hits}  # the oracle agrees
    n = arm.ik(T, method="sr", collision=True, restarts=4)
    assert not n.converged and "converged attempt" in n.message and "and the floor" in n.message
    # without the floor, or with it lower, the same solution is valid
    assert arm.ik(T, collision=True, floor=None).converged
    assert arm.ik(T, collision=True, floor=-0.5).converged


def test_a_batch_is_its_targets():
    arm = six()
    T = np.stack([target(arm, q) for q in (THROUGH_THE_FLOOR, ONLY_IN_THE_FLOOR, FREE)])
    together = arm.ik(T, collision=True)
    for k, r in enumerate(together):
        one = arm.ik(T[k], collision=True)
        assert (r.converged, r.collision_free, r.message) == (one.converged, one.collision_free, one.message)
        np.testing.assert_allclose(r.q, one.q, atol=1e-12)
    assert [r.converged for r in together] == [True, False, True]


def test_effort_and_collision_together_need_both():
    arm = six()
    T = target(arm, THROUGH_THE_FLOOR)
    free = arm.ik(T, collision=True)
    both = arm.ik(T, collision=True, payload=0.0)
    assert both.collision_free is True and both.tau is not None
    if both.within_effort:
        np.testing.assert_allclose(both.q, free.q, atol=1e-12)
    else:
        assert not both.converged


@pytest.mark.parametrize("floor", [float("nan"), 1e9, "0"])
def test_a_bad_floor_is_an_input_error(floor):
    from rmms_cli.errors import RmmsInputError

    with pytest.raises(RmmsInputError, match="floor"):
        six().ik(target(six(), FREE), collision=True, floor=floor)


def test_a_check_with_only_collides_and_closest_serves_too():
    """rmms track hands with_checks an object of the CollisionCheck protocol (collides(Q), closest(q)) only."""
    from rmms_cli.arm.validity import SolutionChecks, with_checks
    from rmms_cli.ik import IKOptions

    arm = six()
    full = CollisionCheck(arm)

    class Minimal:
        def collides(self, Q):
            return full.collides(Q)

        def closest(self, q):
            return full.closest(q)

    T = target(arm, ONLY_IN_THE_FLOOR)
    options = IKOptions(method="sr", restarts=3)
    first = arm.ik(T, method="sr", restarts=3)
    r = with_checks(arm, T[None], None, options, [first], SolutionChecks(None, Minimal()))[0]
    assert not r.converged and r.collision_free is False and "and the floor" in r.message
    assert r.message.split("the shallowest of them: ")[1].split(",")[0] == full.closest(r.q)[1]


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_converged_exactly_when_a_branch_is_free_and_then_the_nearest_free_one(seed):
    """Random reachable targets of rmms_6dof: the closed form with the check converges iff some solution inside the
    limits is free by the oracle, and then at the nearest such one to home; otherwise every solution collides."""
    arm = six()
    T = modular_fk(arm.chain, random_q(arm, seed=seed))
    r = arm.ik(T, collision=True)
    free = [s.q for s in arm.ik_all(T) if not oracle_collisions(arm, s.q)]
    assert r.converged == bool(free)
    if free:
        np.testing.assert_allclose(r.q, free[0], atol=1e-9)
        assert r.collision_free is True
    else:
        assert r.collision_free is False and r.message.startswith("the target is reached only in collision")
