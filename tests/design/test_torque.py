"""The torque checks of rmms search (design/torque.py) against independent oracles.

* :func:`gravity_load` (the modular chain and the mass each joint moves) equals the library's RNEA
  (:func:`rmms_cli.dynamics.rnea.gravity_torque` over :func:`rmms_cli.dynamics.links.link_inertials`,
  the DH frames; itself checked against Pinocchio in tests/dynamics), with and without a payload.
* :func:`torque_bound` is a lower bound: never above |τ_g| at any configuration whose tool point is
  within the slack of the target, the configuration drawn at random, inside or outside the limits.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from rmms_cli.design.torque import arm_physics, gravity_load, load_ratio, torque_bound
from rmms_cli.dh.generation import generate_dh
from rmms_cli.dynamics.inertial import point_mass
from rmms_cli.dynamics.links import link_inertials, module_inertials
from rmms_cli.dynamics.rnea import gravity_torque
from rmms_cli.formats.yaml_schema import load_catalog
from rmms_cli.modular.assembly import Assembly, JointModule, ParametricModule, Stage, modular_fk
from rmms_cli.spatial import se3
from tests.conftest import CATALOG, REPO

HEBI = REPO / "modules_db" / "hebi.yaml"


def _modules(path):
    out = []
    for entry in load_catalog(path).values():
        module = entry.instantiate() if isinstance(entry, ParametricModule) else entry
        if module.mass is not None:
            out.append(module)
    return out


RMMS_MODULES = _modules(CATALOG)
HEBI_MODULES = _modules(HEBI)


def random_arm(rng: np.random.Generator, modules, n_stages: int) -> Assembly:
    """A random sequence of modules with masses (at least one joint), random twists and a random base."""
    joints = [m for m in modules if isinstance(m, JointModule)]
    stages = [Stage(module=modules[rng.integers(len(modules))], sigma=float(rng.uniform(-np.pi, np.pi))) for _ in range(n_stages)]
    if not any(isinstance(s.module, JointModule) for s in stages):
        stages[int(rng.integers(n_stages))] = Stage(module=joints[rng.integers(len(joints))])
    base = se3.pose_from_xyz_rpy(rng.uniform(-0.3, 0.3, 3), rng.uniform(-np.pi, np.pi, 3))
    tool = se3.trans(*rng.uniform(-0.1, 0.1, 3))
    return Assembly(name="random", stages=tuple(stages), base=base, tool=tool)


def random_payload(rng: np.random.Generator):
    return float(rng.uniform(0.0, 3.0)), tuple(float(v) for v in rng.uniform(-0.1, 0.1, 3))


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), hebi=st.booleans(), n_stages=st.integers(1, 7), with_payload=st.booleans())
def test_gravity_load_equals_the_rnea_over_the_link_inertials(seed, hebi, n_stages, with_payload):
    rng = np.random.default_rng(seed)
    asm = random_arm(rng, HEBI_MODULES if hebi else RMMS_MODULES, n_stages)
    payload = random_payload(rng) if with_payload else (0.0, (0.0, 0.0, 0.0))
    chain = asm.chain()
    dh = generate_dh(chain)
    pay = point_mass(payload[0], payload[1]) if payload[0] > 0 else None
    links = link_inertials(asm, module_inertials(asm), dh, pay)
    q = rng.uniform(-4.0, 4.0, size=(5, chain.n_joints))
    q[:, chain.prismatic] = rng.uniform(-0.2, 0.2, size=(5, int(np.sum(chain.prismatic))))
    expected = gravity_torque(dh, links, q)
    got = gravity_load(chain, arm_physics(asm, payload), q)
    scale = 9.81 * (sum(s.module.mass for s in asm.stages) + payload[0]) * chain.length_scale()
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-9 * scale)


def test_load_ratio_is_the_largest_share_of_the_effort():
    rng = np.random.default_rng(3)
    asm = random_arm(rng, RMMS_MODULES, 6)
    chain = asm.chain()
    physics = arm_physics(asm, (1.0, (0.0, 0.0, 0.05)))
    q = rng.uniform(-1, 1, size=(4, chain.n_joints))
    tau = gravity_load(chain, physics, q)
    effort = np.array([m.effort for m in asm.joints], dtype=float)
    np.testing.assert_allclose(load_ratio(chain, physics, q), np.max(np.abs(tau) / effort, axis=1), rtol=1e-12)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), hebi=st.booleans(), n_stages=st.integers(1, 7), slack=st.sampled_from([0.0, 1e-3, 0.02]))
def test_torque_bound_is_never_above_the_torque_at_a_configuration_that_meets_the_target(seed, hebi, n_stages, slack):
    rng = np.random.default_rng(seed)
    asm = random_arm(rng, HEBI_MODULES if hebi else RMMS_MODULES, n_stages)
    payload = random_payload(rng)
    chain = asm.chain()
    q = rng.uniform(-4.0, 4.0, size=(20, chain.n_joints))
    q[:, chain.prismatic] = rng.uniform(-0.2, 0.2, size=(20, int(np.sum(chain.prismatic))))
    tool = modular_fk(chain, q)
    targets = tool.copy()
    shift = rng.normal(size=(20, 3))
    targets[:, :3, 3] += slack * rng.uniform(0, 1, (20, 1)) * shift / np.linalg.norm(shift, axis=1, keepdims=True)
    physics = arm_physics(asm, payload)
    tau = np.abs(gravity_load(chain, physics, q))
    for j, bound in torque_bound(asm, chain, payload, targets, [0, 1, 2], slack):
        assert np.all(bound <= tau[:, j] * (1 + 1e-9) + 1e-9), (j, bound, tau[:, j])
    # the whole pose (the last joint's bound too), each target also turned by up to rot_slack about each world axis
    rot_slack = slack / 2.0
    turn = np.array([se3.rpy_to_matrix(*rng.uniform(-rot_slack / 2, rot_slack / 2, 3)) for _ in range(20)])
    targets[:, :3, :3] = turn @ targets[:, :3, :3]
    bounds = torque_bound(asm, chain, payload, targets, [0, 1, 2, 3, 4, 5], slack, physics, rot_slack)
    assert bounds and bounds[0][0] == chain.n_joints - 1
    for j, bound in bounds:
        assert np.all(bound <= tau[:, j] * (1 + 1e-9) + 1e-9), (j, bound, tau[:, j])
    if slack == 0.0:  # exact at the target's own orientation
        np.testing.assert_allclose(bounds[0][1], tau[:, -1], rtol=1e-9, atol=1e-9)


def test_torque_bound_is_tight_for_a_horizontal_first_axis_holding_a_payload():
    """A horizontal first axis and a massless stick held level: the bound is the payload's weight times its lever."""
    stick = next(m for m in load_catalog(CATALOG).values() if getattr(m, "name", "") == "link_400")
    massless = type(stick)(name="stick", L=stick.L, mass=0.0)
    pivot = next(m for m in RMMS_MODULES if isinstance(m, JointModule) and m.name == "pivot_c")  # axis across the module
    joint = type(pivot)(name="j", joint="revolute", Jo=pivot.Jo, Ju=pivot.Ju, mass=0.0, effort=1.0)
    asm = Assembly(name="h", stages=(Stage(joint), Stage(massless)))
    chain = asm.chain()
    q = np.array([[np.pi / 2]])  # the stick level
    targets = modular_fk(chain, q)
    (j, bound), = torque_bound(asm, chain, (2.0, (0.0, 0.0, 0.0)), targets, [0, 1, 2], 0.0)
    lever = float(np.linalg.norm(pivot.Ju[:3, 3])) + 0.4  # the tool point this far from the axis, level with it
    assert j == 0
    np.testing.assert_allclose(bound, 2.0 * 9.81 * lever, rtol=1e-12)
    np.testing.assert_allclose(np.abs(gravity_load(chain, arm_physics(asm, (2.0, (0, 0, 0))), q)[:, 0]), bound, rtol=1e-12)


def test_sequences_fold_into_one_arm_only_when_they_weigh_the_same(tmp_path):
    """With task.torque, sequences with one digest have one gravity torque at matching configurations (the library's
    RNEA over the link inertials, at q_B = q_A + offsets_A - offsets_B, where their FK agree), and an arm of X5-1s
    does not fold with the same arm of X5-9s."""
    import dataclasses

    from rmms_cli.design.canonical import canonical_form
    from rmms_cli.design.executors import InlineExecutor
    from rmms_cli.design.search import Search
    from rmms_cli.design.space import load_search
    from tests.design.tiny import write_search

    problem = load_search(write_search(tmp_path, np.eye(4)[None], torque=True))
    problem = dataclasses.replace(problem, payload=(0.7, (0.0, 0.02, 0.03)))
    search = Search(problem, InlineExecutor())
    search.executor.start(problem)
    try:
        search.canonicalize(list(problem.space.enumerate()))
    finally:
        search.executor.close()
    groups: dict = {}
    for code, digest in search.digest_of.items():
        if digest is not None:
            groups.setdefault(digest, []).append(code)
    rng = np.random.default_rng(5)
    pay = point_mass(0.7, (0.0, 0.02, 0.03))
    folded = 0
    for codes in groups.values():
        ref = None
        for code in codes[:3]:
            asm = problem.space.assembly(code, problem.base, problem.tool)
            chain = asm.chain()
            dh = generate_dh(chain)
            offsets = canonical_form(dh, problem.length_unit).offsets
            if ref is None:
                u = rng.uniform(-np.pi, np.pi, size=(4, chain.n_joints))
                ref = (u, None)
            q = ref[0] - offsets
            fk = modular_fk(chain, q)
            tau = gravity_torque(dh, link_inertials(asm, module_inertials(asm), dh, pay), q)
            if ref[1] is None:
                ref = (ref[0], (fk, tau))
            else:
                folded += 1
                np.testing.assert_allclose(fk, ref[1][0], atol=1e-9)
                np.testing.assert_allclose(tau, ref[1][1], atol=1e-7)
    assert folded > 0  # the space has folds with the masses counted


def test_an_arm_of_x5_1_is_not_folded_with_the_same_arm_of_x5_9(tmp_path):
    import yaml as _yaml

    from rmms_cli.design.scoring import _digest
    from rmms_cli.design.space import load_search
    from tests.design.tiny import write_targets

    write_targets(tmp_path / "t.csv", np.eye(4)[None])
    doc = {"catalog": str(HEBI), "task": {"targets": "t.csv", "task": "position"},
           "space": {"joints": [2, 2], "max_modules": 3, "modules": ["X5-1", "X5-9", "X5LightRight"]}}
    for torque, distinct in ((False, 1), (True, 2)):
        doc["task"]["torque"] = torque
        (tmp_path / "s.yaml").write_text(_yaml.safe_dump(doc), encoding="utf-8")
        problem = load_search(tmp_path / "s.yaml")
        names = [o.name for o in problem.space.options]
        S = problem.space.n_sigmas
        codes = [(names.index(a) * S, names.index("X5LightRight") * S, names.index(b) * S) for a, b in (("X5-1", "X5-1"), ("X5-9", "X5-9"))]
        assert len({_digest(problem, c)[0] for c in codes}) == distinct


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_code_physics_equals_arm_physics_of_the_assembly(seed, tmp_path_factory):
    import random

    from rmms_cli.design.space import load_search
    from rmms_cli.design.torque import code_physics
    from tests.design.tiny import write_search

    problem = load_search(write_search(tmp_path_factory.mktemp("phys"), np.eye(4)[None], tool="Trans(0.01, 0.02, 0.05)"))
    code = problem.space.sample(random.Random(seed))
    payload = random_payload(np.random.default_rng(seed))
    a = arm_physics(problem.space.assembly(code, problem.base, problem.tool), payload)
    b = code_physics(problem.space, code, problem.tool, payload)
    np.testing.assert_allclose(b.mass, a.mass, rtol=1e-12)
    np.testing.assert_allclose(b.moment, a.moment, rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(b.effort, a.effort)
