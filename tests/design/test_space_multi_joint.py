"""Search spaces with modules of several joints (issue 25): such a module is one module of a sequence, its joints count as DOF.

The oracle is brute force: every sequence of every length over (module, twist), kept when it obeys the
rules written out here (first, last, mates, the number of joints, each module counting its own). The
space's counts, enumeration, samples, structure values and assemblies must agree with it. A search end
to end then finds a planted arm of PowerBall-like modules and writes it as one word per module.
"""

from __future__ import annotations

import itertools
import random

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from rmms_cli.design.executors import InlineExecutor
from rmms_cli.design.records import assembly_yaml
from rmms_cli.design.scoring import SCORED, _digest
from rmms_cli.design.search import Search
from rmms_cli.design.space import ModuleOption, SearchSpace, load_search, order_key
from rmms_cli.design.torque import arm_physics, code_physics
from rmms_cli.formats.load import load_assembly
from rmms_cli.formats.yaml_schema import load_catalog
from rmms_cli.modular.assembly import JointModule, LinkModule, modular_fk
from rmms_cli.modular.multijoint import MultiJointModule, module_sequence
from rmms_cli.spatial import se3
from tests.conftest import REPO
from tests.design.tiny import write_targets

EXAMPLE_CATALOG = REPO / "examples" / "powerball.yaml"


def _joint(name: str, z: float) -> JointModule:
    return JointModule(name=name, joint="revolute", Jo=se3.trans(0, 0, z) @ se3.rot("x", -np.pi / 2), Ju=np.eye(4), mass=0.5)


def _module(name: str, dof: int) -> LinkModule | JointModule | MultiJointModule:
    if dof == 0:
        return LinkModule(name=name, L=se3.trans(0, 0, 0.2), mass=0.3)
    if dof == 1:
        return JointModule(name=name, joint="revolute", Jo=se3.trans(0, 0, 0.05), Ju=se3.trans(0, 0, 0.05), mass=0.7)
    return MultiJointModule(name=name, joints=tuple(_joint(f"{name}.{k + 1}", 0.05) for k in range(dof)), Ju=se3.trans(0, 0, 0.06))


@st.composite
def spaces(draw: st.DrawFn) -> SearchSpace:
    dofs = draw(st.lists(st.sampled_from([0, 1, 2, 3]), min_size=2, max_size=4).filter(lambda d: any(d) and 2 in d or 3 in d))
    options = tuple(ModuleOption(name=f"m{k}_{d}", module=_module(f"m{k}_{d}", d), length=0.2, mass=1.0) for k, d in enumerate(dofs))
    n = len(options)
    jmin = draw(st.integers(1, 5))
    jmax = draw(st.integers(jmin, 6))
    first = draw(st.sets(st.integers(0, n - 1), min_size=1))
    last = draw(st.sets(st.integers(0, n - 1), min_size=1))
    mates = draw(st.none() | st.lists(st.lists(st.booleans(), min_size=n, max_size=n), min_size=n, max_size=n).map(np.array))
    return SearchSpace(options=options, sigmas=tuple(draw(st.sampled_from([(0.0,), (0.0, np.pi / 2)]))), joints=(jmin, jmax),
                       max_modules=draw(st.integers(1, 4)), first=frozenset(first), last=frozenset(last), mates=mates)


def brute_force(space: SearchSpace) -> list[tuple[int, ...]]:
    """Every valid code, by the rules of the space written out: a module of d joints adds d to the count."""
    S = len(space.sigmas)
    dof = [0 if isinstance(o.module, LinkModule) else 1 if isinstance(o.module, JointModule) else len(o.module.joints) for o in space.options]
    out = []
    for length in range(1, space.max_modules + 1):
        for code in itertools.product(range(len(space.options) * S), repeat=length):
            modules = [e // S for e in code]
            if modules[0] not in space.first or modules[-1] not in space.last:
                continue
            if space.mates is not None and not all(space.mates[a, b] for a, b in zip(modules, modules[1:])):
                continue
            if space.joints[0] <= sum(dof[m] for m in modules) <= space.joints[1]:
                out.append(code)
    return out


@settings(max_examples=120, deadline=None)
@given(space=spaces(), seed=st.integers(0, 2**32 - 1))
def test_counts_enumeration_and_samples_count_a_module_once_and_its_joints_each(space: SearchSpace, seed: int) -> None:
    expected = brute_force(space)
    assert space.count() == len(expected)
    for n in range(1, space.max_modules + 1):
        assert space.count(n) == sum(len(c) == n for c in expected)
    assert list(space.enumerate()) == sorted(expected, key=order_key)
    assert all(space.is_valid(c) for c in expected)
    S = len(space.sigmas)
    for code in expected[:20]:
        dof = sum(space.options[e // S].dof for e in code)
        structure = space.structure(code)
        assert structure["modules"] == len(code) and structure["joints"] == dof
        assembly = space.assembly(code, np.eye(4), np.eye(4))
        assert assembly.chain().n_joints == dof == space.n_joints(code)
        assert [m.name for m, _ in module_sequence(assembly)] == [space.options[e // S].name for e in code]
    if expected:
        rnd = random.Random(seed)
        valid = set(expected)
        assert all(space.sample(rnd) in valid for _ in range(20))


def test_the_weights_of_a_code_are_those_of_its_assembly():
    cat = load_catalog(EXAMPLE_CATALOG)
    options = tuple(ModuleOption(name=n, module=m, mass=m.mass) for n, m in cat.items())
    space = SearchSpace(options=options, sigmas=(0.0, np.pi / 2), joints=(2, 6), max_modules=4, first=frozenset({0, 1}), last=frozenset({0, 1}))
    tool = se3.trans(0.01, 0, 0.05)
    for code in list(space.enumerate())[:40]:
        a, b = code_physics(space, code, tool, (0.5, (0, 0, 0.02))), arm_physics(space.assembly(code, np.eye(4), tool), (0.5, (0, 0, 0.02)))
        np.testing.assert_array_equal(a.mass, b.mass)
        assert len(a.effort) == space.n_joints(code)


def test_space_joints_counts_degrees_of_freedom_in_a_search_file(tmp_path):
    write_targets(tmp_path / "targets.csv", np.eye(4)[None])
    doc = {"catalog": str(EXAMPLE_CATALOG), "task": {"targets": "targets.csv", "task": "position"},
           "space": {"joints": [4, 4], "max_modules": 3, "first": ["powerball"]}}
    (tmp_path / "search.yaml").write_text(yaml.safe_dump(doc), encoding="utf-8")
    space = load_search(tmp_path / "search.yaml").space
    names = [[space.options[e].name for e in code] for code in space.enumerate()]
    # two PowerBalls make 4 joints: with or without one tube, before, between or after
    assert sorted(names) == [["powerball", "powerball"], ["powerball", "powerball", "tube_300"], ["powerball", "tube_300", "powerball"]]


@pytest.mark.parametrize("seed", [0])
def test_a_search_finds_a_planted_arm_of_modules_with_two_joints(tmp_path, seed):
    """Targets planted by the modular FK of powerball tube_300 powerball: a search over the catalog reaches them all
    with an arm of four joints and writes it as three modules."""
    rng = np.random.default_rng(seed)
    cat = load_catalog(EXAMPLE_CATALOG)
    planted = load_assembly_from(tmp_path, ["powerball", "tube_300", "powerball"])
    chain = planted.chain()
    q = rng.uniform(-1.0, 1.0, (4, chain.n_joints))
    write_targets(tmp_path / "targets.csv", modular_fk(chain, q))
    doc = {"name": "pb", "catalog": str(EXAMPLE_CATALOG), "task": {"targets": "targets.csv", "task": "position"},
           "space": {"joints": [4, 4], "max_modules": 3, "sigmas": [0, 90]}, "ik": {"restarts": 20}}
    (tmp_path / "search.yaml").write_text(yaml.safe_dump(doc), encoding="utf-8")
    problem = load_search(tmp_path / "search.yaml").with_seed(seed)
    assert set(cat) == {o.name for o in problem.space.options}
    executor = InlineExecutor()
    search = Search(problem, executor, k=3, prune=False)
    try:
        search.run()
    finally:
        executor.close()
    best = search.ranking()[0]
    assert best.result.status == SCORED and best.result.reach == 1.0
    code = next(c for c in problem.space.enumerate() if problem.compact(c) == "powerball tube_300 powerball")
    assert search.arms[_digest(problem, code)[0]].result.reach == 1.0
    assert problem.compact(best.code).split().count("powerball") == 2  # one word per module
    out = tmp_path / "best"
    out.mkdir()
    path = out / "best.yaml"
    path.write_text(assembly_yaml(problem, best.code, "best", out, "best"), encoding="utf-8")
    written = load_assembly(path)
    assert [m.name for m, _ in module_sequence(written)] == problem.compact(best.code).replace("@90", "").split()
    assert written.chain().n_joints == 4


def load_assembly_from(tmp_path, names):
    path = tmp_path / "planted.yaml"
    path.write_text(yaml.safe_dump({"catalog": str(EXAMPLE_CATALOG), "sequence": names}), encoding="utf-8")
    return load_assembly(path)
