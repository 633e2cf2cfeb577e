"""The general 6R solver (issue 23): every solution, none false, at most 16.

Arms of random geometry (six random joint lines, so no special structure), turned into DH tables by
the generator as a user's assembly would be. The oracles are independent of the solver: the modular
FK of the chain (not the DH table the solver reads), the numeric solver from 200 random starts
(every solution it reaches must be among the returned ones), and ssik, another implementation of
the general 6R, where it is installed.
"""

from __future__ import annotations

import dataclasses
import importlib.util

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rmms_cli.dh.table import DHTable
from rmms_cli.errors import RmmsInputError
from rmms_cli.ik import IKOptions, solve_batch
from rmms_cli.ik.analytic import family
from rmms_cli.ik.analytic import general6r_pencil as rr
from rmms_cli.ik.analytic.general6r import MAX_SOLUTIONS, solve_general_6r
from rmms_cli.kinematics.fk import fk
from rmms_cli.modular.assembly import modular_fk
from tests.ik.analytic_arms import arm, chain_from_lines

TOL = 1e-9  # of the arm's scale (position) and rad (orientation): what the independent check accepts
STARTS = 200
MATCH = 1e-6  # rad: a numeric solution (converged to 1e-11) is one of the returned ones


def random_arm(seed: int):
    """(DH table, modular chain) of six random joint lines (no two parallel or meeting)."""
    rng = np.random.default_rng(seed)
    h = [v / np.linalg.norm(v) for v in rng.normal(size=(6, 3))]
    o = list(rng.uniform(-0.4, 0.4, (6, 3)))
    chain = chain_from_lines(h, o, [False] * 6, rng)
    from rmms_cli.dh.generation import generate_dh

    return generate_dh(chain, "random 6R"), chain


def wrapped_distance(Q: np.ndarray, q: np.ndarray) -> np.ndarray:
    """max |q_i − Q_ki| modulo 2π, per row of Q (rad)."""
    return np.abs(np.remainder(Q - q + np.pi, 2.0 * np.pi) - np.pi).max(axis=1)


def contains(Q: np.ndarray, q: np.ndarray, tol: float = MATCH) -> bool:
    return len(Q) > 0 and bool(wrapped_distance(Q, q).min() <= tol)


def check_by_modular_fk(chain, Q: np.ndarray, T: np.ndarray, scale: float) -> None:
    """Every row of Q puts the tool of the modular chain on T."""
    if not len(Q):
        return
    F = modular_fk(chain, Q)
    assert np.abs(F[:, :3, 3] - T[:3, 3]).max() / scale <= TOL
    assert np.abs(F[:, :3, :3] - T[:3, :3]).max() <= TOL


def numeric_solutions(dh: DHTable, T: np.ndarray, seed: int) -> np.ndarray:
    """The converged answers of the numeric solver from ``STARTS`` random starts (rad)."""
    rng = np.random.default_rng(seed)
    starts = rng.uniform(-np.pi, np.pi, (STARTS, 6))
    results = solve_batch(dh, np.broadcast_to(T, (STARTS, 4, 4)).copy(), starts, IKOptions(restarts=0, eps=1e-11),
                          backend="numpy")
    return np.array([r.q for r in results if r.converged]).reshape(-1, 6)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1))
def test_every_numeric_solution_from_200_starts_is_returned(seed):
    dh, chain = random_arm(seed)
    rng = np.random.default_rng(seed)
    q = rng.uniform(-np.pi, np.pi, 6)
    T = modular_fk(chain, q[None])[0]
    Q = solve_general_6r(dh, T)
    assert len(Q) <= MAX_SOLUTIONS
    assert contains(Q, q, 1e-8)
    check_by_modular_fk(chain, Q, T, dh.length_scale())
    numeric = numeric_solutions(dh, T, seed)
    assert len(numeric) > 0
    missed = [n for n in numeric if not contains(Q, n)]
    assert not missed, f"the numeric solver found {len(missed)} solutions not returned, e.g. {missed[0]}"


#: Special geometry that no closed form covers (parallel "p" or meeting "i" axes, 1-based joints).
STRUCTURES = (("p12",), ("p23",), ("i12",), ("i12", "i34", "i56"), ("p23", "i12"), ("p23", "p45"), ("i45", "i56"))


def structured_arm(structure: tuple[str, ...], seed: int):
    """(DH table, chain) of random joint lines with the parallel or meeting pairs of ``structure``."""
    rng = np.random.default_rng(seed)
    h = [v / np.linalg.norm(v) for v in rng.normal(size=(6, 3))]
    o = list(rng.uniform(-0.4, 0.4, (6, 3)))
    for rel in structure:
        i, j = int(rel[1]) - 1, int(rel[2]) - 1
        if rel[0] == "p":
            h[j] = h[i].copy()
        else:
            c = rng.uniform(-0.4, 0.4, 3)
            o[i], o[j] = c + rng.uniform(-0.3, 0.3) * h[i], c + rng.uniform(-0.3, 0.3) * h[j]
    chain = chain_from_lines(h, o, [False] * 6, rng)
    from rmms_cli.dh.generation import generate_dh

    return generate_dh(chain, "+".join(structure)), chain


@pytest.mark.parametrize("structure", STRUCTURES, ids="+".join)
@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1))
def test_arms_with_special_geometry_but_no_closed_form(structure, seed):
    """Parallel or meeting axes make some readings of the loop degenerate: the others find every solution."""
    dh, chain = structured_arm(structure, seed)
    assert family(dh) is None
    q = np.random.default_rng(seed).uniform(-np.pi, np.pi, 6)
    T = modular_fk(chain, q[None])[0]
    Q = solve_general_6r(dh, T)
    assert len(Q) <= MAX_SOLUTIONS and contains(Q, q, 1e-8)
    check_by_modular_fk(chain, Q, T, dh.length_scale())
    missed = [n for n in numeric_solutions(dh, T, seed) if not contains(Q, n)]
    assert not missed, f"the numeric solver found {len(missed)} solutions not returned, e.g. {missed[0]}"


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), convention=st.sampled_from(["standard", "modified"]))
def test_random_dh_tables_solutions_are_exact_distinct_and_at_most_16(seed, convention):
    """Random a, α, d, θ offsets, base and tool, both conventions: q is found, every answer is exact."""
    rng = np.random.default_rng(seed)
    base, tool = _rigid(rng), _rigid(rng)
    dh = DHTable("r", np.zeros(6, bool), rng.uniform(-np.pi, np.pi, 6), rng.uniform(-0.5, 0.5, 6),
                 rng.uniform(-0.5, 0.5, 6), rng.uniform(-np.pi, np.pi, 6), base, tool,
                 np.tile([-np.inf, np.inf], (6, 1)), convention)
    q = rng.uniform(-np.pi, np.pi, 6)
    T = fk(dh, q)
    Q = solve_general_6r(dh, T)
    assert 1 <= len(Q) <= MAX_SOLUTIONS
    assert contains(Q, q, 1e-8)
    F = np.array([_dh_product(dh, x) for x in Q])  # the matrices multiplied out, not the solver's FK
    assert np.abs(F[:, :3, 3] - T[:3, 3]).max() / dh.length_scale() <= TOL
    assert np.abs(F[:, :3, :3] - T[:3, :3]).max() <= TOL
    assert np.all((Q >= -np.pi) & (Q < np.pi))
    for i in range(len(Q)):  # distinct modulo 2π
        assert wrapped_distance(np.delete(Q, i, axis=0), Q[i]).min(initial=np.inf) > 1e-6


def _dh_product(dh: DHTable, q: np.ndarray) -> np.ndarray:
    """base · A_1 ⋯ A_6 · tool, each A written out from its definition."""
    def rz(t):
        return np.array([[np.cos(t), -np.sin(t), 0, 0], [np.sin(t), np.cos(t), 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])

    def rx(t):
        return np.array([[1.0, 0, 0, 0], [0, np.cos(t), -np.sin(t), 0], [0, np.sin(t), np.cos(t), 0], [0, 0, 0, 1]])

    def tr(x, z):
        M = np.eye(4)
        M[0, 3], M[2, 3] = x, z
        return M

    T = dh.base.copy()
    for i in range(6):
        theta = dh.theta[i] + q[i]
        if dh.convention == "standard":
            T = T @ rz(theta) @ tr(0, dh.d[i]) @ tr(dh.a[i], 0) @ rx(dh.alpha[i])
        else:
            T = T @ rx(dh.alpha[i]) @ tr(dh.a[i], 0) @ rz(theta) @ tr(0, dh.d[i])
    return T @ dh.tool


def test_the_fourteen_line_functions_are_in_the_span_of_the_sampled_basis():
    """The sampled coefficients reproduce both sides at angles off the grid (what the elimination rests on)."""
    rng = np.random.default_rng(3)
    loop = np.array([_rigid(rng) for _ in range(6)])
    left, right = rr.left_coefficients(loop), rr.right_coefficients(loop)
    for _ in range(5):
        q = rng.uniform(-np.pi, np.pi, 6)
        M = rr.z_rotations(q[2]) @ loop[2] @ rr.z_rotations(q[3]) @ loop[3] @ rr.z_rotations(q[4]) @ loop[4]
        b = [np.array([1.0, np.cos(t), np.sin(t)]) for t in q - np.array([0.0, 0.0, *rr.SHIFTS, 0.0])]
        assert np.allclose(np.einsum("abcr,a,b,c->r", left, b[2], b[3], b[4]), rr.line_functions(M), atol=1e-12)
        inv = rr.rigid_inverse(loop)
        N = inv[1] @ rr.z_rotations(-q[1]) @ inv[0] @ rr.z_rotations(-q[0]) @ inv[5]
        assert np.allclose(np.einsum("abr,a,b->r", right, b[0], b[1]), rr.line_functions(N), atol=1e-12)


def _rigid(rng) -> np.ndarray:
    M = np.eye(4)
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    M[:3, :3] = Q * np.sign(np.linalg.det(Q))
    M[:3, 3] = rng.uniform(-1, 1, 3)
    return M


def test_unreachable_target_has_no_solution():
    dh, chain = random_arm(7)
    T = np.eye(4)
    T[:3, 3] = [5.0, 0.0, 0.0]  # farther than the sum of every link
    assert solve_general_6r(dh, T).shape == (0, 6)


def test_an_arm_that_is_not_6r_or_a_bad_target_is_refused():
    dh, _ = random_arm(1)
    with pytest.raises(RmmsInputError, match="six revolute joints"):
        solve_general_6r(dataclasses.replace(dh, prismatic=np.array([True] + [False] * 5)), np.eye(4))
    seven, _ = arm("spherical_456+parallel_23", 0)
    with pytest.raises(RmmsInputError, match="six revolute joints"):
        solve_general_6r(dataclasses.replace(seven, prismatic=seven.prismatic[:5], theta=seven.theta[:5], d=seven.d[:5],
                                             a=seven.a[:5], alpha=seven.alpha[:5], limits=seven.limits[:5]), np.eye(4))
    rng = np.random.default_rng(4)
    h, o = list(rng.normal(size=(6, 3))), list(rng.uniform(-0.4, 0.4, (6, 3)))
    h = [v / np.linalg.norm(v) for v in h]
    h[2], o[2] = -h[1], o[1] + 0.2 * h[1]  # joints 2 and 3 on one line: a continuum of solutions
    from rmms_cli.dh.generation import generate_dh

    one_line = generate_dh(chain_from_lines(h, o, [False] * 6, rng), "coincident")
    with pytest.raises(RmmsInputError, match="joints 2 and 3 turn about the same line"):
        solve_general_6r(one_line, np.eye(4))
    bad = np.eye(4)
    bad[0, 0] = 2.0
    with pytest.raises(RmmsInputError, match="rigid"):
        solve_general_6r(dh, bad)
    with pytest.raises(RmmsInputError, match="shape"):
        solve_general_6r(dh, np.eye(3))


SSIK = importlib.util.find_spec("ssik") is not None
#: The seeds of the arms compared with ssik: its per-arm preparation (a symbolic derivation, then
#: kept in its disk cache) took 11 and 22 minutes for these two on a loaded 2-core machine, and loading it
#: from the cache takes ~15 s: a fixed few, not hypothesis, and among the slow tests.
SSIK_ARMS = (1, 2)


@pytest.mark.slow
@pytest.mark.skipif(not SSIK, reason="ssik is not installed (pip install ssik): the comparison needs it")
@pytest.mark.parametrize("seed", SSIK_ARMS)
def test_same_solution_sets_as_ssik(seed):
    import ssik

    rng = np.random.default_rng(seed)
    alpha, a, d = rng.uniform(-np.pi, np.pi, 6), rng.uniform(-0.5, 0.5, 6), rng.uniform(-0.5, 0.5, 6)
    other = ssik.Manipulator.from_dh(alpha, a, d)
    dh = DHTable("r", np.zeros(6, bool), np.zeros(6), d, a, alpha, np.eye(4), np.eye(4),
                 np.tile([-np.inf, np.inf], (6, 1)))
    for _ in range(8):
        q = rng.uniform(-np.pi, np.pi, 6)
        T = _dh_product(dh, q)
        Q = solve_general_6r(dh, T)
        theirs = np.array([s.q for s in other.solve(T, respect_limits=False)]).reshape(-1, 6)
        theirs = theirs[[np.abs(_dh_product(dh, x) - T).max() <= TOL for x in theirs]]  # what passes the same check
        assert len(Q) == len(theirs) and all(contains(Q, x) for x in theirs) and all(contains(theirs, x) for x in Q)
