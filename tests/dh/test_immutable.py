"""The value types are immutable in fact, and nothing computed from a table outlives it or goes stale.

* Writing into any array of a DHTable, ModularChain, Assembly, LinkModule or
  JointModule raises ValueError (they were frozen dataclasses holding writeable
  arrays: after ``dh.a[1] += 0.5`` the FK returned the old pose from a cache).
* A caller's writeable array, or a read-only view of one, is copied: writing it
  afterwards does not change the table.
* ``dataclasses.replace`` makes a new table with its own derived state: FK,
  Jacobian and IK of the replaced table agree with an independent evaluation
  (plain 4x4 products of the A matrices, the modular FK, finite differences)
  and with a table built from scratch, after the old table was used first.
* The derived state lives on the table: a used table is freed as soon as it is
  unreferenced (no reference cycle, no process-wide cache holding it).
"""

from __future__ import annotations

import dataclasses
import gc
import pickle
import weakref
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmms_cli import ik
from rmms_cli.arm import load_arm
from rmms_cli.dh.table import DHTable, to_modified
from rmms_cli.ik import IKOptions
from rmms_cli.kinematics.fk import dh_frames, fk, link_matrices
from rmms_cli.kinematics.jacobian import geometric_jacobian
from rmms_cli.modular.assembly import JointModule, LinkModule, ModularChain, modular_fk
from rmms_cli.spatial import se3
from tests.support import random_q

REPO = Path(__file__).resolve().parents[2]
ARMS = ("rmms_6dof", "cylindrical_rppr")
DH_ARRAYS = ("prismatic", "theta", "d", "a", "alpha", "base", "tool", "limits")
BACKENDS = ("numpy", "numba")


@pytest.fixture(scope="module", params=ARMS)
def arm(request):
    return load_arm(str(REPO / "configs" / f"{request.param}.yaml"))


def fresh(dh: DHTable, **changes: object) -> DHTable:
    """A table built from scratch (new arrays, never evaluated) with the values of ``dh`` and ``changes``."""
    values = {f.name: getattr(dh, f.name) for f in dataclasses.fields(dh)} | changes
    return DHTable(**{k: np.array(v) if isinstance(v, np.ndarray) else v for k, v in values.items()})


def definition_fk(dh: DHTable, q: np.ndarray) -> np.ndarray:
    """base · A_1 ⋯ A_N · tool by plain 4x4 products (no FK constants of the table), (N,) -> (4, 4)."""
    T = dh.base
    for A in link_matrices(dh, q):
        T = T @ A
    return T @ dh.tool


def use(dh: DHTable) -> None:
    """Everything that keeps state derived from a table: FK (one pose, batch), the IK packings of both builds."""
    q = np.zeros(dh.n_joints)
    fk(dh, q)
    fk(dh, np.zeros((3, dh.n_joints)))
    dh_frames(dh, q)
    T = fk(dh, q)
    ik.solve(dh, T, q, IKOptions(restarts=0), backend="numpy")
    ik.task_singularity(dh, "position")


def backend_or_skip(backend: str) -> str:
    if backend == "numba":
        pytest.importorskip("numba")
    return backend


# --------------------------------------------------------------------------- writing is refused


@pytest.mark.parametrize("name", DH_ARRAYS)
def test_writing_into_any_array_of_a_dh_table_raises(arm, name):
    dh = arm.dh
    array = getattr(dh, name)
    before = array.copy()
    with pytest.raises(ValueError, match="read-only"):
        array[...] = array  # the smallest write: every element to itself
    with pytest.raises(ValueError, match="read-only"):
        array.reshape(-1)[:1] = before.reshape(-1)[:1]  # through a view
    np.testing.assert_array_equal(getattr(dh, name), before)


def test_the_write_of_the_issue_is_refused_and_the_pose_is_that_of_the_table(arm):
    dh = arm.dh
    q = random_q(dh, seed=np.random.default_rng(1))
    T = fk(dh, q)
    with pytest.raises(ValueError):
        dh.a[1] += 0.5
    np.testing.assert_array_equal(fk(dh, q), T)
    np.testing.assert_allclose(T, definition_fk(dh, q), atol=1e-12)


def test_writing_into_the_arrays_of_a_chain_an_assembly_and_its_modules_raises(arm):
    chain = dataclasses.replace(arm.chain, velocity=np.ones(arm.chain.n_joints))
    arrays = [chain.segments, chain.prismatic, chain.limits, chain.velocity, arm.assembly.base, arm.assembly.tool]
    for stage in arm.assembly.stages:
        m = stage.module
        arrays += [m.L] if isinstance(m, LinkModule) else [m.Jo, m.Ju]
    assert any(isinstance(s.module, LinkModule) for s in arm.assembly.stages)
    for array in arrays:
        with pytest.raises(ValueError, match="read-only"):
            array.reshape(-1)[0] = 0.0


def test_a_callers_writeable_array_is_copied_and_a_read_only_one_shared(arm):
    dh = arm.dh
    q = random_q(dh, seed=np.random.default_rng(2))
    a = dh.a.copy()
    base = dh.base.copy()
    view = base.view()
    view.setflags(write=False)  # read-only, but its memory is writeable through `base`
    table = dataclasses.replace(dh, a=a, base=view)
    T = fk(table, q)
    a[0] += 1.0
    base[:3, 3] += 1.0
    np.testing.assert_array_equal(fk(table, q), T)
    np.testing.assert_array_equal(fk(dataclasses.replace(table), q), T)
    np.testing.assert_allclose(T, definition_fk(dh, q), atol=1e-12)
    # Arrays that nobody can write are shared, not copied again.
    assert dataclasses.replace(dh, name="other").a is dh.a
    assert arm.dh.prismatic is arm.chain.prismatic


def test_a_joint_module_copies_its_transforms():
    Jo = se3.trans(0.0, 0.0, 0.1)
    m = JointModule(name="j", joint="revolute", Jo=Jo, Ju=np.eye(4))
    Jo[2, 3] = 5.0
    assert m.Jo[2, 3] == 0.1
    chain = ModularChain(segments=np.stack([m.Jo, m.Ju]), prismatic=[False], limits=[[-1.0, 1.0]], joint_names=("j",))
    assert chain.prismatic.dtype == bool and chain.limits.shape == (1, 2)
    np.testing.assert_allclose(modular_fk(chain, [0.0])[2, 3], 0.1)


def test_a_pickled_table_is_read_only_and_evaluates_the_same(arm):
    dh = arm.dh
    use(dh)
    copy = pickle.loads(pickle.dumps(dh))
    for name in DH_ARRAYS:
        assert not getattr(copy, name).flags.writeable
    assert copy.derived == {}  # what was computed from the original is not carried along
    Q = random_q(dh, 5, np.random.default_rng(3))
    np.testing.assert_array_equal(fk(copy, Q), fk(dh, Q))


# --------------------------------------------------------------------------- a replaced table is a new table


def test_fk_and_jacobian_of_a_replaced_table_are_those_of_the_new_values(arm):
    dh = arm.dh
    use(dh)
    rng = np.random.default_rng(4)
    a = dh.a + rng.uniform(-0.2, 0.2, dh.n_joints)
    alpha = dh.alpha + rng.uniform(-0.5, 0.5, dh.n_joints)
    new = dataclasses.replace(dh, a=a, alpha=alpha)
    built = fresh(dh, a=a, alpha=alpha)
    q = random_q(dh, seed=rng)
    Q = random_q(dh, 7, rng)
    T = fk(new, q)
    np.testing.assert_allclose(T, definition_fk(built, q), atol=1e-12)
    assert np.abs(T - fk(dh, q)).max() > 1e-3  # the edit moves the tool: the old answer would be caught
    np.testing.assert_array_equal(T, fk(built, q))
    np.testing.assert_array_equal(fk(new, Q), fk(built, Q))
    np.testing.assert_array_equal(dh_frames(new, Q), dh_frames(built, Q))
    J = geometric_jacobian(new, q)
    np.testing.assert_array_equal(J, geometric_jacobian(built, q))
    h = 1e-6  # the linear rows are the derivative of the tool position
    for j in range(dh.n_joints):
        e = np.zeros(dh.n_joints)
        e[j] = h
        dp = (definition_fk(built, q + e)[:3, 3] - definition_fk(built, q - e)[:3, 3]) / (2 * h)
        np.testing.assert_allclose(J[:3, j], dp, atol=1e-7)


def test_a_replaced_base_and_tool_agree_with_the_modular_fk(arm):
    dh = arm.dh
    use(dh)
    W = se3.pose_from_xyz_rpy([0.1, -0.2, 0.3], [0.2, -0.1, 0.4])
    X = se3.pose_from_xyz_rpy([0.0, 0.05, 0.1], [0.3, 0.2, -0.5])
    new = dataclasses.replace(dh, base=W @ dh.base, tool=dh.tool @ X)
    Q = random_q(dh, 6, np.random.default_rng(5))
    np.testing.assert_allclose(fk(new, Q), W @ modular_fk(arm.chain, Q) @ X, atol=1e-12)
    np.testing.assert_allclose(fk(new, Q[0]), W @ modular_fk(arm.chain, Q[0]) @ X, atol=1e-12)


@pytest.mark.parametrize("backend", BACKENDS)
def test_ik_on_a_replaced_table_solves_the_new_arm(arm, backend):
    backend = backend_or_skip(backend)
    dh = arm.dh
    rng = np.random.default_rng(6)
    options = IKOptions(restarts=20)
    q_true = random_q(dh, 3, rng)
    ik.solve(dh, fk(dh, q_true[0]), None, options, backend=backend)  # the old table is packed for the kernel first
    ik.solve_batch(dh, fk(dh, q_true), None, options, backend=backend)
    d = dh.d + np.where(dh.prismatic, 0.0, rng.uniform(-0.1, 0.1, dh.n_joints))
    new = dataclasses.replace(dh, d=d, a=dh.a + 0.05)
    built = fresh(dh, d=d, a=dh.a + 0.05)
    targets = np.array([definition_fk(built, q) for q in q_true])
    results = [ik.solve(new, T, None, options, backend=backend) for T in targets]
    results += ik.solve_batch(new, targets, None, options, backend=backend)
    scale = dh.length_scale()
    for result, T in zip(results, np.concatenate([targets, targets])):
        assert result.converged, result.message
        reached = definition_fk(built, result.q)
        assert np.abs(reached[:3, 3] - T[:3, 3]).max() < 1e-6 * scale
        assert np.abs(reached[:3, :3] - T[:3, :3]).max() < 1e-6


_ARM_TABLES = [load_arm(str(REPO / "configs" / f"{name}.yaml")).dh for name in ARMS]


@settings(max_examples=40, deadline=None)
@given(
    arm_index=st.sampled_from(range(len(ARMS))),
    modified=st.booleans(),
    edits=st.lists(
        st.tuples(st.sampled_from(("theta", "d", "a", "alpha")), st.integers(0, 63), st.floats(-1.0, 1.0)),
        min_size=1, max_size=6,
    ),
    seed=st.integers(0, 2**32 - 1),
)
def test_fk_after_any_edits_equals_fk_of_a_table_built_from_scratch(arm_index, modified, edits, seed):
    dh = _ARM_TABLES[arm_index]
    dh = to_modified(dh) if modified else dh
    rng = np.random.default_rng(seed)
    q, Q = random_q(dh, seed=rng), random_q(dh, 4, rng)
    tables = [dh]
    for column, index, delta in edits:
        previous = tables[-1]
        fk(previous, q), fk(previous, Q)  # the table is used (its derived state made) before it is replaced
        values = getattr(previous, column).copy()
        values[index % dh.n_joints] += delta
        tables.append(dataclasses.replace(previous, **{column: values}))
        built = fresh(previous, **{column: values})
        np.testing.assert_array_equal(fk(tables[-1], q), fk(built, q))
        np.testing.assert_array_equal(fk(tables[-1], Q), fk(built, Q))
        np.testing.assert_allclose(fk(tables[-1], q), definition_fk(built, q), atol=1e-11)
    for table in tables:  # and every earlier table still evaluates its own values
        np.testing.assert_array_equal(fk(table, Q), fk(fresh(table), Q))


# --------------------------------------------------------------------------- the state lives and dies with the table


def test_a_used_table_is_freed_when_unreferenced(arm):
    table = dataclasses.replace(arm.dh, a=arm.dh.a + 0.01)
    options = IKOptions(restarts=2)
    gc.collect()
    gc.disable()  # freed by reference counting alone: nothing (no cycle, no global cache) keeps it
    try:
        use(table)
        T = fk(table, np.zeros(table.n_joints))
        ik.solve_batch(table, np.stack([T, T]), None, options, backend="numpy")
        assert table.derived  # it holds what was computed from it
        ref = weakref.ref(table)
        del table
        assert ref() is None
    finally:
        gc.enable()


def test_replaced_options_are_packed_again():
    from rmms_cli.ik.builds import pack_options

    options = IKOptions(eps=1e-6)
    first = pack_options(options)
    assert pack_options(options) is first
    assert pack_options(dataclasses.replace(options, eps=1e-5))[0] == 1e-5
    assert pack_options(dataclasses.replace(options, restarts=7))[-1] == 7
    assert options == IKOptions(eps=1e-6)  # the kept packing is not part of the value
