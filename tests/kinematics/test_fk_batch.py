"""Batch and single-pose kinematics agree (not timed).

* ``fk(dh, Q)`` for a (B, N) batch equals ``fk(dh, q)`` row by row, and both
  equal the definition ``base · A_1 ⋯ A_N · tool`` built here from
  :func:`rmms_cli.fk.link_matrices` with plain matrix products; the same for
  :func:`rmms_cli.fk.dh_frames`. Every shipped config and benchmark arm, in
  the standard and the modified convention.
* ``solve_batch`` and ``solve`` agree in meaning: the same convergence flag for
  every target, and both solutions pass the independent modular FK check.
"""

from __future__ import annotations

import importlib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmms_cli.dh.generation import generate_dh
from rmms_cli.dh.table import to_modified
from rmms_cli.formats.load import load_assembly
from rmms_cli.kinematics.fk import dh_frames, fk, link_matrices
from rmms_cli.modular.assembly import modular_fk
from tests.conftest import assembly_files
from tests.support import random_q

fk_module = importlib.import_module("rmms_cli.kinematics.fk")

REPO = Path(__file__).resolve().parents[2]
ARM_FILES = assembly_files(REPO / "configs") + sorted((REPO / "benchmarks" / "arms").glob("*.yaml"))
TOL = 1e-12


def _id(path: Path) -> str:
    return f"{path.parent.name}/{path.stem}"


@pytest.fixture(scope="module", params=ARM_FILES, ids=_id)
def arm(request):
    asm = load_assembly(request.param)
    chain = asm.chain()
    return chain, generate_dh(chain, asm.name)


def definition_frames(dh, Q: np.ndarray) -> np.ndarray:
    """world_T_dh_i for i = 0..N and world_T_tool by 4x4 matrix products: (B, N + 2, 4, 4)."""
    A = link_matrices(dh, Q)
    out = np.empty((Q.shape[0], dh.n_joints + 2, 4, 4))
    T = np.broadcast_to(dh.base, (Q.shape[0], 4, 4))
    out[:, 0] = T
    for i in range(dh.n_joints):
        T = T @ A[:, i]
        out[:, i + 1] = T
    out[:, -1] = T @ dh.tool
    return out


@pytest.mark.parametrize("convention", ["standard", "modified"])
def test_batch_fk_equals_single_fk_and_the_definition(arm, convention, monkeypatch):
    chain, dh = arm
    if convention == "modified":
        dh = to_modified(dh)
    monkeypatch.setattr(fk_module, "BLOCK", 64)  # several blocks and a short last one
    Q = random_q(chain, 64 * 3 + 5, seed=11)
    batch = fk(dh, Q)
    single = np.array([fk(dh, q) for q in Q])
    assert batch.shape == (Q.shape[0], 4, 4)
    # The two paths do the same IEEE operations in the same order: equal, not just close
    # (rmms_cli.ik relies on it for "solve_batch gives each target what solve gives it").
    np.testing.assert_array_equal(batch, single)
    ref = definition_frames(dh, Q)
    assert np.abs(batch - ref[:, -1]).max() <= TOL
    # and the DH FK is the arm's modular FK (the ground truth)
    assert np.abs(batch - modular_fk(chain, Q)).max() <= 1e-9 * max(1.0, chain.length_scale())


@pytest.mark.parametrize("convention", ["standard", "modified"])
def test_batch_frames_equal_single_frames_and_the_definition(arm, convention, monkeypatch):
    chain, dh = arm
    if convention == "modified":
        dh = to_modified(dh)
    monkeypatch.setattr(fk_module, "BLOCK", 32)
    Q = random_q(chain, 70, seed=12)
    batch = dh_frames(dh, Q)
    single = np.array([dh_frames(dh, q) for q in Q])
    assert batch.shape == (Q.shape[0], dh.n_joints + 2, 4, 4)
    np.testing.assert_array_equal(batch, single)
    assert np.abs(batch - definition_frames(dh, Q)).max() <= TOL
    assert np.abs(batch[:, -1] - fk(dh, Q)).max() <= TOL


def test_batch_shapes_and_fresh_arrays(arm):
    chain, dh = arm
    n = chain.n_joints
    assert fk(dh, np.zeros((0, n))).shape == (0, 4, 4)
    assert dh_frames(dh, np.zeros((0, n))).shape == (0, n + 2, 4, 4)
    q = random_q(chain, 1, seed=13)
    one = fk(dh, q)
    assert one.shape == (1, 4, 4)
    T = fk(dh, q[0])
    assert np.abs(one[0] - T).max() <= TOL
    T[0, 0] = 99.0  # the result is the caller's array, not a view of a cache
    assert fk(dh, q[0])[0, 0] != 99.0
    with pytest.raises(ValueError, match=rf"q must have shape \({n},\) or \(B, {n}\)"):
        fk(dh, np.zeros(n + 1))


@settings(max_examples=40, deadline=None)
@given(
    rows=st.lists(
        st.lists(st.floats(-10.0, 10.0, allow_nan=False), min_size=7, max_size=7),
        min_size=1,
        max_size=20,
    )
)
def test_batch_equals_single_for_any_joint_values(rows):
    asm = load_assembly(REPO / "configs" / "rmms_7dof.yaml")
    dh = generate_dh(asm.chain(), asm.name)
    Q = np.array(rows)
    batch = fk(dh, Q)
    for k, q in enumerate(Q):
        np.testing.assert_array_equal(batch[k], fk(dh, q))
    assert np.abs(batch - definition_frames(dh, Q)[:, -1]).max() <= TOL


# ----------------------------------------------------------------------------- IK

IK_ARMS = [REPO / "configs" / "rmms_7dof.yaml", REPO / "configs" / "rmms_6dof.yaml"] + sorted(
    (REPO / "benchmarks" / "arms").glob("*.yaml")
)


@pytest.mark.parametrize("path", IK_ARMS, ids=_id)
def test_batch_ik_equals_single_ik(path):
    ik = pytest.importorskip("rmms_cli.ik")
    asm = load_assembly(path)
    chain = asm.chain()
    dh = generate_dh(chain, asm.name)
    targets = modular_fk(chain, random_q(chain, 3, seed=21))
    starts = random_q(chain, 3, seed=22)
    options = ik.IKOptions(seed=5)
    batch = ik.solve_batch(dh, targets, starts, options)
    assert len(batch) == len(targets)
    for k, res in enumerate(batch):
        alone = ik.solve(dh, targets[k], starts[k], options)
        # solve runs a Python-float path, solve_batch a numpy path: not bit-identical, but the same in
        # meaning: the same convergence flag, and both solutions verified by the independent modular FK
        assert res.converged == alone.converged
        assert res.converged
        for q in (res.q, alone.q):
            T = modular_fk(chain, q)
            assert np.linalg.norm(T[:3, 3] - targets[k][:3, 3]) < 1e-6
            assert np.abs(T[:3, :3] - targets[k][:3, :3]).max() < 1e-6
            assert np.all(q >= chain.limits[:, 0]) and np.all(q <= chain.limits[:, 1])
