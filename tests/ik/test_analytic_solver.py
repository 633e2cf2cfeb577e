"""The closed-form solver: every solution, each one checked by the independent modular FK.

For every family (arms of random geometry built in it) and every shipped or test arm that
decomposes: random q -> modular FK -> the solutions contain q (mod 2π), and every solution
reaches the target and lies inside the limits. Near-singular targets give correct solutions or
none, never wrong ones; the numeric and the closed-form solvers agree; EAIK (when installed)
finds the same solution sets.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from rmms_cli.arm import load_arm
from rmms_cli.errors import RmmsInputError
from rmms_cli.ik import IKOptions, solve, solve_all
from rmms_cli.ik.analytic import AnalyticSolver
from rmms_cli.ik.analytic.decompose import Target
from rmms_cli.kinematics.fk import fk
from rmms_cli.modular.assembly import modular_fk
from rmms_cli.spatial import se3
from tests.conftest import CONFIGS, DATA, REPO
from tests.ik.analytic_arms import FAMILIES, arm
from tests.support import random_q

TOL = 1e-9  # of the arm's scale (position) and rad: what the independent check accepts

ARMS = {
    "rmms_6dof": (CONFIGS / "rmms_6dof.yaml", {}),
    "ur5": (CONFIGS / "ur5.urdf", {"urdf_base": "base_link", "urdf_tip": "tool0"}),
    "puma560": (REPO / "benchmarks" / "arms" / "puma560.yaml", {}),
    "kr16": (DATA / "kuka_kr16_2.urdf", {"urdf_tip": "tool0"}),
    "stanford": (DATA / "stanford_arm.yaml", {}),
}


def load(name):
    path, options = ARMS[name]
    return load_arm(str(path), **options)


def pose_errors(chain, Q, T):
    F = modular_fk(chain, np.atleast_2d(Q))
    pos = np.linalg.norm(F[:, :3, 3] - T[:3, 3], axis=-1)
    R = np.einsum("bji,jk->bik", F[:, :3, :3], T[:3, :3])
    vee = np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]], axis=-1)
    rot = np.arctan2(0.5 * np.linalg.norm(vee, axis=-1), 0.5 * (np.trace(R, axis1=1, axis2=2) - 1.0))
    return pos, rot


def check_solutions(chain, dh, Q, T):
    """Every row of Q reaches T by the modular FK and lies inside the limits."""
    if len(Q) == 0:
        return
    pos, rot = pose_errors(chain, Q, T)
    s = dh.length_scale()
    assert pos.max() <= TOL * s, pos.max()
    assert rot.max() <= TOL, rot.max()
    lo, hi = chain.limits[:, 0], chain.limits[:, 1]
    assert np.all((Q >= lo - 1e-12) & (Q <= hi + 1e-12))


def contains(Q, q, prismatic, tol=1e-7):
    if len(Q) == 0:
        return False
    d = Q - q
    d = np.where(prismatic, d, np.remainder(d + math.pi, 2 * math.pi) - math.pi)
    return bool(np.any(np.all(np.abs(d) <= tol, axis=1)))


def same_sets(A, B, prismatic, tol=1e-9):
    return len(A) == len(B) and all(contains(B, a, prismatic, tol) for a in A)


@pytest.mark.parametrize("name", FAMILIES)
@pytest.mark.parametrize("seed", range(3))
def test_every_family_finds_the_joint_vector(name, seed):
    dh, chain = arm(name, seed)
    solver = AnalyticSolver(dh)
    assert solver.family == name
    rng = np.random.default_rng(100 + seed)
    Q = random_q(chain.limits, 12, rng)
    T = modular_fk(chain, Q)
    batch = solver.solve(T)
    for b in range(len(T)):
        sols = batch.of(b)
        check_solutions(chain, dh, sols, T[b])
        assert contains(sols, Q[b], dh.prismatic), (b, Q[b], sols)
        one = solver.solve_one(T[b]).q
        assert same_sets(one, sols, dh.prismatic)


@pytest.mark.parametrize("name", list(ARMS))
def test_shipped_and_test_arms_every_solution_and_the_start(name):
    a = load(name)
    solver = AnalyticSolver(a.dh)
    rng = np.random.default_rng(7)
    Q = random_q(a.chain.limits, 300, rng)
    T = modular_fk(a.chain, Q)
    sol = solver.solve(T)
    assert np.all(sol.counts >= 1)
    for b in range(len(T)):
        check_solutions(a.chain, a.dh, sol.of(b), T[b])
        assert contains(sol.of(b), Q[b], a.dh.prismatic), (b, Q[b])
    for b in range(25):  # one target at a time: the same sets
        assert same_sets(solver.solve_one(T[b]).q, sol.of(b), a.dh.prismatic)
    assert sol.q.shape[1] == a.n and np.all(np.isfinite(sol.q))


#: Design-search files (``search_*.yaml``) are not arms.
SHIPPED = sorted([*(c for c in CONFIGS.glob("*.yaml") if not c.name.startswith("search_")), *CONFIGS.glob("*.urdf"), *CONFIGS.glob("hebi/*.hrdf"), *(REPO / "benchmarks" / "arms").glob("*.yaml")])


@pytest.mark.parametrize("config", SHIPPED, ids=lambda p: p.stem)
def test_every_shipped_arm_with_a_family_solve_all_finds_q(config):
    """Every config that ships (and every benchmark arm) whose DH table decomposes: the library call finds
    the joint vector that made each target, and every solution it returns reaches the target."""
    options = {"urdf_base": "base_link", "urdf_tip": "tool0"} if config.name == "ur5.urdf" else {}
    a = load_arm(str(config), **options)
    from rmms_cli.ik import family

    if family(a.dh) is None:
        assert a.n != 6 or config.stem not in ("rmms_6dof", "experiment_6dof", "ur5", "puma560", "x_series_6dof")
        return
    rng = np.random.default_rng(21)
    Q = random_q(a.chain.limits, 40, rng)
    T = modular_fk(a.chain, Q)
    batch = solve_all(a.dh, T)
    for b in range(len(T)):
        check_solutions(a.chain, a.dh, batch[b], T[b])
        assert contains(batch[b], Q[b], a.dh.prismatic), (config.stem, b)
    for b in range(5):
        one = solve_all(a.dh, T[b])
        assert same_sets(one, batch[b], a.dh.prismatic)


def test_solve_all_api():
    a = load("rmms_6dof")
    q = np.radians([10, 20, -30, 40, 50, 60])
    T = fk(a.dh, q)
    one = solve_all(a.dh, T)
    assert one.ndim == 2 and one.shape[1] == 6 and contains(one, q, a.dh.prismatic)
    # sorted by distance from q0 (home by default): the first is the closest
    d = np.linalg.norm(one, axis=1)
    assert np.all(np.diff(d) >= -1e-12)
    near = solve_all(a.dh, T, q0=one[-1])
    assert np.allclose(near[0], one[-1])
    many = solve_all(a.dh, np.stack([T, T, fk(a.dh, np.zeros(6))]))
    assert isinstance(many, list) and len(many) == 3
    assert same_sets(many[0], one, a.dh.prismatic) and same_sets(many[1], one, a.dh.prismatic)
    assert solve_all(a.dh, np.zeros((0, 4, 4))) == []
    with pytest.raises(RmmsInputError, match="no three axes|7 joints|closed forms"):
        solve_all(load_arm(str(CONFIGS / "rmms_7dof.yaml")).dh, T)
    with pytest.raises(RmmsInputError, match="rigid"):
        solve_all(a.dh, np.ones((4, 4)))


def test_wide_limits_give_each_branch_once_and_every_copy_on_request():
    a = load("ur5")  # five joints with ±360°, the elbow ±180°
    q = np.radians([30.0, -60.0, 70.0, -100.0, 40.0, 10.0])
    sols = solve_all(a.dh, modular_fk(a.chain, q))
    check_solutions(a.chain, a.dh, sols, modular_fk(a.chain, q))
    base = np.remainder(sols + math.pi, 2 * math.pi) - math.pi
    assert len(sols) == 4  # this pose of the UR5 has 4 solutions modulo 2π, each given once
    assert len({tuple(np.round(r, 9)) for r in base}) == 4
    every = solve_all(a.dh, modular_fk(a.chain, q), all_turns=True)
    check_solutions(a.chain, a.dh, every, modular_fk(a.chain, q))
    assert len(every) == 4 * 2**5  # each joint with ±360° holds two copies of every angle (none is on a limit)
    assert len({tuple(np.round(r, 9)) for r in every}) == len(every)


def test_solutions_outside_the_limits_are_kept_apart():
    a = load("rmms_6dof")
    q = np.radians([20, 30, -40, 50, 60, 70])
    solver = AnalyticSolver(a.dh)
    sol = solver.solve_one(fk(a.dh, q))
    assert sol.counts[0] + len(sol.outside_q) == 8
    lo, hi = a.chain.limits[:, 0], a.chain.limits[:, 1]
    for row in sol.outside_q:
        assert np.any((row < lo - 1e-12) | (row > hi + 1e-12))
    check_solutions(a.chain, a.dh, sol.q, fk(a.dh, q))


def test_unreachable_target_has_no_solution_and_an_honest_best_attempt():
    a = load("rmms_6dof")
    T = fk(a.dh, np.zeros(6))
    T[:3, 3] = [3.0, 0.0, 0.5]
    solver = AnalyticSolver(a.dh)
    for sol in (solver.solve_one(T), solver.solve(T[None])):
        assert sol.counts[0] == 0 and len(sol.outside_q) == 0
        assert sol.best_position_error[0] > 1.0  # the least-squares candidate is reported as such
        pos, _ = pose_errors(a.chain, sol.best_q[0], T)
        assert abs(pos[0] - sol.best_position_error[0]) < 1e-9


def stretched_elbow(a):
    """The q3 (rad) at which joints 2-3 stretch the arm: the point they carry (the wrist centre, or axis 4 for
    the UR) farthest from axis 2 (golden-section search after a grid)."""
    from rmms_cli.ik.analytic.model import axis_rotation

    solver = AnalyticSolver(a.dh)
    d = solver.decomposition
    c = d.chain
    point = np.asarray(d.w) * d.length if d.kind == "spherical_wrist" else c.o[3]
    h2, o2, h3, o3 = c.h[1], c.o[1], c.h[2], c.o[2]

    def reach(t):
        r = o3 + axis_rotation(h3, t) @ (point - o3) - o2
        return np.linalg.norm(r - (r @ h2) * h2)

    grid = np.linspace(-math.pi, math.pi, 3601)
    t0 = grid[int(np.argmax([reach(t) for t in grid]))]
    lo, hi = t0 - 0.002, t0 + 0.002
    g = (math.sqrt(5) - 1) / 2
    for _ in range(80):
        m1, m2 = hi - g * (hi - lo), lo + g * (hi - lo)
        if reach(m1) > reach(m2):
            hi = m2
        else:
            lo = m1
    return 0.5 * (lo + hi)


@pytest.mark.parametrize("name", ["rmms_6dof", "puma560", "kr16", "ur5"])
def test_near_singular_targets_give_correct_solutions_or_none(name):
    """The wrist at (and near) its singularity, the arm stretched (and nearly): no wrong solution, ever."""
    a = load(name)
    solver = AnalyticSolver(a.dh)
    rng = np.random.default_rng(11)
    Q = random_q(a.chain.limits, 30, rng)
    cases = []
    for eps in (0.0, 1e-12, 1e-9, 1e-6):
        wrist = Q.copy()
        wrist[:, 4] = eps  # q5 = 0: axes 4 and 6 line up (for the UR: axis 6 parallel to axes 2-4)
        cases.append(wrist)
    q3 = stretched_elbow(a)
    for eps in (0.0, 1e-12, -1e-12, 1e-9, -1e-9, 1e-6, -1e-6):
        stretched = Q.copy()
        stretched[:, 2] = math.remainder(q3 + eps, 2 * math.pi)
        cases.append(stretched)
    Qall = np.concatenate(cases)
    inside = np.all((Qall >= a.chain.limits[:, 0]) & (Qall <= a.chain.limits[:, 1]), axis=1)
    Qall = Qall[inside]
    T = modular_fk(a.chain, Qall)
    sol = solver.solve(T)
    for b in range(len(T)):
        check_solutions(a.chain, a.dh, sol.of(b), T[b])  # every reported solution is right
    # and (nearly) every one of these reachable targets got at least one; a target within rounding of the
    # boundary may honestly get none
    assert np.mean(sol.counts > 0) >= 0.98, np.mean(sol.counts > 0)


def test_exact_wrist_singularity_one_representative():
    a = load("rmms_6dof")
    q = np.radians([10, 20, -30, 40, 0, 60])
    T = fk(a.dh, q)
    sols = solve_all(a.dh, T)
    check_solutions(a.chain, a.dh, sols, T)
    assert len(sols) >= 1
    # on the singular branch q4 and q6 are not unique; their sum is
    sing = sols[np.abs(sols[:, 4]) < 1e-6]
    assert len(sing) >= 1


def test_numeric_and_analytic_agree_on_the_solution_reached_from_the_same_start():
    for name in ("rmms_6dof", "ur5", "puma560", "kr16", "stanford"):
        a = load(name)
        solver = AnalyticSolver(a.dh)
        rng = np.random.default_rng(5)
        Q = random_q(a.chain.limits, 8, rng)
        starts = np.clip(Q + rng.normal(0.0, 0.2, Q.shape), a.chain.limits[:, 0], a.chain.limits[:, 1])
        for q, q0 in zip(Q, starts):
            T = fk(a.dh, q)
            num = solve(a.dh, T, q0, IKOptions(restarts=0), backend="numpy")
            if not num.converged:
                continue
            sols = solver.solve_one(T, q0).q
            assert contains(sols, num.q, a.dh.prismatic, tol=1e-5), (name, num.q)


def test_seven_joint_arm_with_a_locked_joint():
    a = load_arm(str(CONFIGS / "rmms_7dof.yaml"))
    rng = np.random.default_rng(2)
    Q = random_q(a.chain.limits, 30, rng)
    T = modular_fk(a.chain, Q)
    for j in (0, 2, 4, 6):
        for b in range(0, 30, 3):
            sols = solve_all(a.dh, T[b], fix=(j, Q[b, j]))
            check_solutions(a.chain, a.dh, sols, T[b])
            assert np.all(sols[:, j] == Q[b, j])
            assert contains(sols, Q[b], a.dh.prismatic)
        solver = AnalyticSolver(a.dh, (j, Q[0, j]))
        assert contains(solver.solve(T[:1]).of(0), Q[0], a.dh.prismatic)


def test_target_rotation_read_with_few_digits_is_projected():
    a = load("puma560")
    q = np.array([0.3, 0.5, -0.4, 0.2, 0.7, -0.1])
    T = fk(a.dh, q)
    T_rounded = np.round(T, 6)
    sols = solve_all(a.dh, T_rounded)
    assert contains(sols, q, a.dh.prismatic, tol=1e-5)


def _verification_arm(name):
    if name == "panda":
        return load_arm(str(REPO / "benchmarks" / "arms" / "panda.yaml"))  # modified DH, a tool
    if name == "rmms_7dof":
        return load_arm(str(CONFIGS / "rmms_7dof.yaml"))
    return load(name)


@pytest.mark.parametrize("name", ["rmms_6dof", "ur5", "stanford", "panda", "rmms_7dof"])
def test_verification_is_the_dh_fk(name):
    """The solver checks a candidate by kinematics.fk: the batch path calls fk, the one-target path runs
    fk's recurrence on (cos q, sin q). Against targets moved a known distance from fk(q) (a shift of
    the position, a turn θ of the tool frame) both give |shift|² and |R - R Rz(θ)|²_F = 8 sin²(θ/2)."""
    a = _verification_arm(name)
    solver = AnalyticSolver(a.dh)
    rng = np.random.default_rng(1)
    Q = random_q(a.chain.limits, 50, rng)
    shift = rng.normal(size=(50, 3)) * 1e-3
    theta = rng.uniform(-0.3, 0.3, 50)
    T = fk(a.dh, Q)
    T[:, :3, 3] += shift
    T[:, :3, :3] = T[:, :3, :3] @ se3.rot_z_batch(theta)[:, :3, :3]
    want_pos2, want_fro2 = np.sum(shift**2, axis=1), 8.0 * np.sin(0.5 * theta) ** 2
    pos2, fro2 = solver._errors(Q, T)
    np.testing.assert_allclose(pos2, want_pos2, rtol=1e-9, atol=1e-28)
    np.testing.assert_allclose(fro2, want_fro2, rtol=1e-9, atol=1e-28)
    for b in range(10):  # one target: Python floats
        joint = [float(Q[b, j]) if a.dh.prismatic[j] else (math.cos(Q[b, j]), math.sin(Q[b, j])) for j in range(a.n)]
        (p, f), = solver._pose_errors([joint], Target.from_matrix(T[b]))
        assert p == pytest.approx(want_pos2[b], rel=1e-9) and f == pytest.approx(want_fro2[b], rel=1e-9)
    # vectors that share their first values (the same objects, as a decomposition's branches do) share
    # that part of the product: the same numbers as each vector alone
    pairs = [[float(Q[b, j]) if a.dh.prismatic[j] else (math.cos(Q[b, j]), math.sin(Q[b, j])) for j in range(a.n)] for b in range(4)]
    shared = [pairs[0], pairs[0][:2] + pairs[1][2:], pairs[0][:2] + pairs[2][2:], pairs[0][:4] + pairs[3][4:], pairs[3]]
    target = Target.from_matrix(T[0])
    assert solver._pose_errors(shared, target) == [solver._pose_errors([v], target)[0] for v in shared]
    # the batch form (arrays over targets) gives the numbers of the one-target form (floats), bit for bit
    cs = [[Q[:10, j] if a.dh.prismatic[j] else (np.cos(Q[:10, j]), np.sin(Q[:10, j])) for j in range(a.n)]]
    (P2, F2), = solver._pose_errors(cs, Target.from_matrix(T[:10]))
    for b in range(10):
        joint = [float(cs[0][j][b]) if a.dh.prismatic[j] else (float(cs[0][j][0][b]), float(cs[0][j][1][b])) for j in range(a.n)]
        assert solver._pose_errors([joint], Target.from_matrix(T[b]))[0] == (P2[b], F2[b])
    # at fk(q) itself: zero to rounding
    F = fk(a.dh, Q)
    assert max(e.max() for e in solver._errors(Q, F)) < 1e-28
    joint = [float(Q[0, j]) if a.dh.prismatic[j] else (math.cos(Q[0, j]), math.sin(Q[0, j])) for j in range(a.n)]
    assert max(solver._pose_errors([joint], Target.from_matrix(F[0]))[0]) < 1e-28


@pytest.mark.parametrize("name", ["rmms_6dof", "ur5", "puma560"])
def test_reported_errors_are_those_of_fk(name):
    """What the solver reports of an answer is fk's: targets out of reach (the tool's pose at q moved
    away by several arm lengths) have no solution; the best candidate's errors are |p - p_d| and the
    angle of R_dᵀ R of fk at the q reported, in the batch and on the one-target path alike."""
    a = load(name)
    solver = AnalyticSolver(a.dh)
    rng = np.random.default_rng(5)
    T = fk(a.dh, random_q(a.chain.limits, 20, rng))
    T[:, :3, 3] += 10.0 * a.dh.length_scale()
    batch = solver.solve(T)
    answers = [(batch.best_q[b], batch.best_position_error[b], batch.best_orientation_error[b], T[b]) for b in range(len(T))]
    for b in range(5):
        one = solver.solve_one(T[b])
        answers.append((one.best_q[0], one.best_position_error[0], one.best_orientation_error[0], T[b]))
    assert batch.counts.sum() == 0
    for q, pos, rot, target in answers:
        F = fk(a.dh, q)
        assert pos > a.dh.length_scale()
        assert pos == pytest.approx(np.linalg.norm(F[:3, 3] - target[:3, 3]), rel=1e-12)
        assert rot == pytest.approx(se3.rotation_angle(target[:3, :3].T @ F[:3, :3]), abs=1e-9)


@pytest.mark.parametrize("name", ["rmms_6dof", "ur5", "puma560", "kr16", "stanford"])
def test_same_solution_sets_as_eaik(name):
    pytest.importorskip("eaik", reason="EAIK is an optional comparison (pip install eaik==1.2.2); not a dependency")
    if name == "stanford":
        pytest.skip("EAIK 1.2.2 takes revolute joints only (HPRobot(H, P)); the Stanford arm's joint 3 is prismatic")
    from eaik.IK_HP import HPRobot

    from rmms_cli.ik.analytic.model import ScrewChain

    a = load(name)
    c = ScrewChain.from_dh(a.dh)
    P = np.vstack([c.o[0], np.diff(c.o, axis=0), c.home[:3, 3] - c.o[-1]])
    bot = HPRobot(c.h, P)
    assert bot.hasKnownDecomposition()
    solver = AnalyticSolver(a.dh)
    rng = np.random.default_rng(3)
    Q = random_q(a.chain.limits, 100, rng)
    T = fk(a.dh, Q)
    sol = solver.solve(T)
    for b in range(len(T)):
        Te = T[b].copy()
        Te[:3, :3] = T[b][:3, :3] @ c.home[:3, :3].T  # EAIK's tool frame at q = 0 is the world's
        res = bot.IK(Te)
        exact = [q for q, ls in zip(res.Q, res.is_LS) if not ls and np.abs(fk(a.dh, q) - T[b]).max() < 1e-9]
        ours = np.concatenate([sol.of(b), sol.outside_q[sol.outside_offsets[b] : sol.outside_offsets[b + 1]]])
        for q in exact:
            assert contains(ours, np.asarray(q), a.dh.prismatic, tol=1e-9), (name, b, q)
        for q in ours:
            assert contains(np.array(exact), q, a.dh.prismatic, tol=1e-9), (name, b, q)


# ----------------------------------------------------------------------------- 2π copies: the scalar and the vectorized form

from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from rmms_cli.ik.analytic.turns import copy_offsets as _copy_offsets  # noqa: E402
from rmms_cli.ik.analytic.turns import expand as _expand  # noqa: E402


def _naive_copies(base, count):
    """Every copy by itertools.product, the first joint varying fastest (what _expand documents)."""
    import itertools

    rows, src = [], []
    for m in range(base.shape[0]):
        for digits in itertools.product(*[range(c) for c in count[m][::-1]]):
            rows.append(base[m] + 2 * math.pi * np.array(digits[::-1]))
            src.append(m)
    return np.array(rows).reshape(-1, base.shape[1]), np.array(src, dtype=np.int64)


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 6), st.integers(1, 7), st.integers(0, 2**32 - 1))
def test_vectorized_copies_are_the_product_of_every_joint_copies(m, n, seed):
    rng = np.random.default_rng(seed)
    base = rng.uniform(-7.0, 7.0, (m, n))
    count = rng.integers(1, 4, (m, n))
    count[rng.random((m, n)) < 0.5] = 1  # a few patterns repeat, as on a real arm
    Q, src = _expand(base, count)
    Qn, srcn = _naive_copies(base, count)
    assert Q.shape == Qn.shape and np.array_equal(src, srcn)
    assert np.allclose(Q, Qn, rtol=0.0, atol=1e-12)
    for row in range(m):
        assert np.array_equal(Q[src == row], base[row] + _copy_offsets(tuple(count[row].tolist())))


limit_windows = st.lists(st.tuples(st.floats(0.3, 7.5), st.floats(0.3, 7.5)), min_size=6, max_size=6)


@pytest.mark.parametrize("name", ["ur5", "rmms_6dof"])
@settings(max_examples=25, deadline=None)
@given(windows=limit_windows, seed=st.integers(0, 2**32 - 1))
def test_one_target_copies_equal_the_batch_copies(name, windows, seed):
    """Random joint windows (from a fraction of a turn to more than two turns each): the one-target
    path (Python floats, and numpy once there are more than 16 copies) gives the batch's solutions,
    in the batch's order, every one inside the limits and reaching the target."""
    import dataclasses

    a = load(name)
    limits = np.array([[-lo, hi] for lo, hi in windows])
    dh = dataclasses.replace(a.dh, limits=limits)
    solver = AnalyticSolver(dh)
    rng = np.random.default_rng(seed)
    q = rng.uniform(limits[:, 0], limits[:, 1])
    T = fk(dh, q)
    one, batch = solver.solve_one(T), solver.solve(T[None])
    assert one.q.shape == batch.q.shape
    assert np.array_equal(one.branch, batch.branch) and np.array_equal(one.turns, batch.turns)
    every_one, every = solver.solve_one(T, all_turns=True), solver.solve(T[None], all_turns=True)
    assert np.array_equal(every_one.q, every.q) and sum(one.copies()) == len(every.q)
    assert np.allclose(one.q, batch.q, rtol=0.0, atol=1e-12)
    assert np.allclose(one.position_error, batch.position_error) and np.allclose(one.orientation_error, batch.orientation_error)
    assert same_sets(one.outside_q, batch.outside_q, dh.prismatic)
    assert contains(one.q, q, dh.prismatic)
    assert np.all((one.q >= limits[:, 0] - 1e-12) & (one.q <= limits[:, 1] + 1e-12))
    if len(one.q):
        F = fk(dh, one.q)
        assert np.abs(F[:, :3, 3] - T[:3, 3]).max() <= TOL * dh.length_scale()
    assert np.allclose(solve_all(dh, T), one.q, rtol=0.0, atol=0.0)
