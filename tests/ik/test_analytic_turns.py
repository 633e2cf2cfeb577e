"""Each branch once, at the 2π copy nearest the start; every copy on request; no refusal for wide limits (issue 23).

The oracle is written here, independently of :mod:`rmms_cli.ik.analytic.turns`: every
combination of 2π multiples of each branch (itertools over k ∈ [-3, 3] per joint, which covers
the UR5's ±2π windows), kept when inside the limits, the nearest to q0 by brute force. The
branches themselves come from EAIK where it is installed, and each solution is checked by the
independent modular FK.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmms_cli.ik.analytic import AnalyticSolver
from rmms_cli.ik.analytic.model import ScrewChain
from rmms_cli.kinematics.fk import fk
from rmms_cli.modular.assembly import modular_fk
from tests.ik.test_analytic_solver import check_solutions, load
from tests.support import random_q

TWO_PI = 2.0 * math.pi
#: Every 2π multiple of six joints that the test enumerates (7^6 combinations).
MULTIPLES = np.array(list(itertools.product(range(-3, 4), repeat=6)), dtype=float) * TWO_PI


def wrap(x):
    return np.remainder(np.asarray(x) + math.pi, TWO_PI) - math.pi


def distinct_mod_2pi(Q, tol=1e-7):
    out = []
    for q in Q:
        if not any(np.all(np.abs(wrap(q - d)) <= tol) for d in out):
            out.append(np.asarray(q, dtype=float))
    return out


def every_copy(branch, limits):
    """All copies of a branch inside the limits (brute force)."""
    C = wrap(branch)[None, :] + MULTIPLES
    inside = np.all((C >= limits[:, 0] - 1e-12) & (C <= limits[:, 1] + 1e-12), axis=1)
    return C[inside]


def nearest_copy(branch, limits, q0):
    C = every_copy(branch, limits)
    return C[np.argmin(np.sum((C - q0) ** 2, axis=1))]


def same_rows(A, B, tol=1e-9):
    """A and B hold the same rows (exactly, not modulo 2π), each once."""
    A, B = np.atleast_2d(A), np.atleast_2d(B)
    if A.shape != B.shape:
        return False
    D = np.abs(A[:, None, :] - B[None, :, :]).max(axis=-1) <= tol
    return bool(np.all(D.sum(axis=1) == 1) and np.all(D.sum(axis=0) == 1))


def eaik_branches(a, T):
    """EAIK's exact solutions of T (non-least-squares, checked by the modular FK), distinct modulo 2π."""
    from eaik.IK_HP import HPRobot

    c = ScrewChain.from_dh(a.dh)
    P = np.vstack([c.o[0], np.diff(c.o, axis=0), c.home[:3, 3] - c.o[-1]])
    Te = T.copy()
    Te[:3, :3] = T[:3, :3] @ c.home[:3, :3].T  # EAIK's tool frame at q = 0 is the world's
    res = HPRobot(c.h, P).IK(Te)
    Q = [np.asarray(q, dtype=float) for q, ls in zip(res.Q, res.is_LS) if not ls]
    Q = [q for q in Q if np.abs(modular_fk(a.chain, q) - T).max() < 1e-9]
    return distinct_mod_2pi(Q)


def check_against_branches(a, solver, branches, T, q0):
    limits = a.chain.limits
    sol = solver.solve_one(T, q0)
    check_solutions(a.chain, a.dh, sol.q, T)
    expected = np.array([nearest_copy(b, limits, q0) for b in branches])
    assert same_rows(sol.q, expected), (sol.q, expected)
    assert len(set(sol.branch.tolist())) == len(sol.q)  # every row its own branch
    for q, copies in zip(sol.q, sol.copies()):
        owner = [b for b in branches if np.all(np.abs(wrap(q - b)) <= 1e-9)]
        assert len(owner) == 1 and copies == len(every_copy(owner[0], limits))
    every = solver.solve_one(T, q0, all_turns=True)
    check_solutions(a.chain, a.dh, every.q, T)
    assert same_rows(every.q, np.concatenate([every_copy(b, limits) for b in branches]))
    for k in set(every.branch.tolist()):  # each branch's copies say how many they are
        rows = np.flatnonzero(every.branch == k)
        assert set(every.copies(slice(int(rows[0]), int(rows[-1]) + 1))) == {rows.size}
    assert np.array_equal(np.sort(every.branch), np.sort(np.repeat(sol.branch, sol.copies())))


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_ur5_each_branch_once_at_the_copy_nearest_the_start(seed):
    """The branches are the solver's own reduced modulo 2π, and must hold the generating q."""
    a = load("ur5")
    solver = AnalyticSolver(a.dh)
    rng = np.random.default_rng(seed)
    q, q0 = random_q(a.chain, None, rng), random_q(a.chain, None, rng)
    T = modular_fk(a.chain, q)
    branches = distinct_mod_2pi(solver.solve_one(T).q, tol=1e-9)
    assert any(np.all(np.abs(wrap(q - b)) <= 1e-7) for b in branches)
    check_against_branches(a, solver, branches, T, q0)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_ur5_gives_exactly_eaiks_distinct_solutions(seed):
    pytest.importorskip("eaik", reason="EAIK is an optional comparison (pip install eaik==1.2.2); not a dependency")
    a = load("ur5")
    solver = AnalyticSolver(a.dh)
    rng = np.random.default_rng(seed)
    q, q0 = random_q(a.chain, None, rng), random_q(a.chain, None, rng)
    T = modular_fk(a.chain, q)
    branches = eaik_branches(a, T)
    assert branches and any(np.all(np.abs(wrap(q - b)) <= 1e-7) for b in branches)
    check_against_branches(a, solver, branches, T, q0)


def test_a_batch_gives_the_one_target_answers_with_a_start_per_target():
    a = load("ur5")
    solver = AnalyticSolver(a.dh)
    rng = np.random.default_rng(7)
    Q, Q0 = random_q(a.chain, 20, rng), random_q(a.chain, 20, rng)
    T = fk(a.dh, Q)
    batch = solver.solve(T, Q0)
    for b in range(len(T)):
        one = solver.solve_one(T[b], Q0[b])
        assert np.allclose(batch.of(b), one.q, rtol=0.0, atol=1e-12)
        k0, k1 = batch.offsets[b], batch.offsets[b + 1]
        assert np.array_equal(batch.branch[k0:k1], one.branch) and batch.copies(slice(k0, k1)) == one.copies()


def test_two_candidates_equal_modulo_2pi_are_one_branch():
    """At a wrist singularity (q5 = 0 on the UR5) the branches that differ only in q4 + q6 meet; none is listed twice."""
    a = load("ur5")
    solver = AnalyticSolver(a.dh)
    for q in np.radians([[10.0, -50.0, 60.0, -80.0, 90.0, 20.0], [0.0, -90.0, 0.0, -90.0, 0.0, 0.0]]):
        T = modular_fk(a.chain, q)
        sol = solver.solve_one(T)
        check_solutions(a.chain, a.dh, sol.q, T)
        for i in range(len(sol.q)):
            for j in range(i):
                assert np.abs(wrap(sol.q[i] - sol.q[j])).max() > 1e-9


def wide(a, turns):
    """The arm with every joint's window ±turns full turns."""
    limits = np.tile([-turns * TWO_PI, turns * TWO_PI], (a.dh.n_joints, 1))
    return dataclasses.replace(a.dh, limits=limits)


def test_wide_limits_are_solved_and_copies_counted_without_overflow():
    """±2000 turns: 4001 or 4000 copies a joint, about 4e21 a branch (the int64 product wrapped around)."""
    a = load("ur5")
    dh = wide(a, 2000)
    solver = AnalyticSolver(dh)
    rng = np.random.default_rng(11)
    Q, Q0 = random_q(a.chain, 50, rng), random_q(a.chain, 50, rng)
    T = fk(a.dh, Q)
    sol = solver.solve(T, Q0)
    assert np.all(sol.counts > 0)  # every target reached (before, the wrapped product said "no copy")
    lo, hi = dh.limits[:, 0], dh.limits[:, 1]
    for b in range(len(T)):
        rows = sol.of(b)
        F = modular_fk(a.chain, rows)
        assert np.abs(F - T[b]).max() < 1e-9
        assert np.all((rows >= lo) & (rows <= hi))
        assert np.all(np.abs(rows - Q0[b]) <= math.pi + 1e-9)  # the nearest copy is within half a turn of the start
    k = int(sol.offsets[1])
    for row, copies in zip(sol.q[:k], sol.copies(slice(0, k))):
        v = wrap(row)
        expected = math.prod(math.floor((hi[j] - v[j]) / TWO_PI) - math.ceil((lo[j] - v[j]) / TWO_PI) + 1 for j in range(6))
        assert copies == expected and copies > 2**63
    one = solver.solve_one(T[0], Q0[0])
    assert np.allclose(one.q, sol.of(0), rtol=0.0, atol=1e-12) and one.copies() == sol.copies(slice(0, k))


def test_all_turns_beyond_the_bound_is_refused_before_any_copy_is_made():
    from rmms_cli.errors import RmmsInputError
    from rmms_cli.ik.analytic.solver import MAX_ALL_TURNS

    a = load("ur5")
    solver = AnalyticSolver(wide(a, 10))
    T = fk(a.dh, random_q(a.chain, None, 3))
    assert len(solver.solve_one(T).q) >= 1  # each branch once: fine
    with pytest.raises(RmmsInputError, match=f"at most {MAX_ALL_TURNS}") as err:
        solver.solve_one(T, all_turns=True)
    assert "--all-turns" in str(err.value)


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 12), st.integers(1, 7))
def test_distinct_is_the_pairwise_rule(seed, K, N):
    """turns.distinct (fingerprints first) against the rule itself, pair by pair: copies moved by 2π multiples and
    by less or more than 1e-9 in one joint."""
    from rmms_cli.ik.analytic.turns import distinct

    rng = np.random.default_rng(seed)
    B = 20
    prismatic = rng.random(N) < 0.3
    Q = rng.uniform(-4.0, 4.0, (B, K, N))
    for b in range(B):  # make some candidates repeat an earlier one
        for k in range(1, K):
            if rng.random() < 0.4:
                j = int(rng.integers(0, k))
                shift = np.where(prismatic, 0.0, TWO_PI * rng.integers(-2, 3, N))
                Q[b, k] = Q[b, j] + shift
                Q[b, k, rng.integers(0, N)] += rng.choice([0.0, 0.5e-9, 2e-9, 1e-6])
    keep = rng.random((B, K)) < 0.9
    scale = 0.7
    expected = keep.copy()
    for b in range(B):
        for k in range(K):
            for j in range(k):
                d = Q[b, k] - Q[b, j]
                d = np.where(prismatic, d / scale, wrap(d))
                if expected[b, k] and expected[b, j] and np.all(np.abs(d) <= 1e-9):
                    expected[b, k] = False
    assert np.array_equal(distinct(Q, keep, prismatic, scale), expected)


def test_arm_ik_all_gives_each_branch_once_or_every_copy():
    a = load("ur5")
    q = np.radians([30.0, -60.0, 70.0, -100.0, 40.0, 10.0])
    T = modular_fk(a.chain, q)
    once, every = a.ik_all(T), a.ik_all(T, all_turns=True)
    Q1, Qa = np.array([r.q for r in once]), np.array([r.q for r in every])
    check_solutions(a.chain, a.dh, Q1, T)
    check_solutions(a.chain, a.dh, Qa, T)
    branches = distinct_mod_2pi(Qa, tol=1e-9)
    assert len(once) == len(branches) == 4 and len(every) == sum(len(every_copy(b, a.chain.limits)) for b in branches)
    assert all(r.converged and r.method == "analytic" for r in once + every)
