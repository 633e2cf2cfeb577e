"""The search end to end (library level): a planted arm is found, the bounds drop only arms that cannot win,
the executors (inline, local processes, a Dask LocalCluster) give one ranking, and the written assemblies
reach the targets when read back as assembly files.
"""

from __future__ import annotations

import random

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmms_cli.design.bounds import reachable_mask
from rmms_cli.design.executors import InlineExecutor, ProcessExecutor
from rmms_cli.design.records import assembly_yaml
from rmms_cli.design.scoring import PRUNED, REJECTED, SCORED, _digest
from rmms_cli.design.search import Search
from rmms_cli.design.space import load_search
from rmms_cli.dh.generation import generate_dh
from rmms_cli.formats.load import load_assembly
from rmms_cli.ik import IKOptions, solve
from rmms_cli.kinematics.jacobian import manipulability
from rmms_cli.modular.assembly import modular_fk
from tests.design.tiny import write_search
from tests.support import random_q

N_TARGETS = 6


def planted_problem(tmp_path, seed: int, **kw):
    """A tiny search whose targets are FK poses of an arm drawn from its own space; (problem, planted code).

    The drawn arm is a true positioning arm: its position Jacobian has full rank at every planted q
    (an arm whose last joint turns the tool point about itself has two useful joints, not three).
    """
    path = write_search(tmp_path, np.eye(4)[None], **kw)
    problem = load_search(path)
    rnd = random.Random(seed)
    rng = np.random.default_rng(seed)
    while True:
        code = problem.space.sample(rnd)
        digest, err, _ = _digest(problem, code)
        if digest is None:
            continue
        chain = problem.space.assembly(code, problem.base, problem.tool).chain()
        dh = generate_dh(chain)
        q = random_q(chain, N_TARGETS, rng, inner=0.8)
        if np.min(manipulability(dh, q, "position")) > 1e-3:
            break
    targets = modular_fk(chain, q)
    path = write_search(tmp_path, targets, **kw)
    return load_search(path).with_seed(seed), code


def run(problem, executor=None, **kw) -> Search:
    executor = executor or InlineExecutor()
    s = Search(problem, executor, **kw)
    try:
        s.run()
    finally:
        executor.close()
    return s


def check_reaches(assembly_path, problem) -> None:
    """Read a written assembly file; solve every target with rmms's IK and check it by the modular FK."""
    asm = load_assembly(assembly_path)
    chain = asm.chain()
    dh = generate_dh(chain)
    opts = IKOptions(task=problem.task, restarts=50, seed=1)
    for T in problem.targets:
        r = solve(dh, T, options=opts)
        assert r.converged
        q = np.asarray(r.q)
        lo, hi = chain.limits[:, 0], chain.limits[:, 1]
        assert np.all(q >= lo - 1e-9) and np.all(q <= hi + 1e-9)
        np.testing.assert_allclose(modular_fk(chain, q)[:3, 3], T[:3, 3], atol=1e-5)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_planted_arm_is_found_and_the_best_reaches_every_target(tmp_path, seed):
    problem, planted = planted_problem(tmp_path, seed)
    s = run(problem, k=5, prune=False)
    ranking = s.ranking()
    best = ranking[0]
    assert best.result.reach == 1.0
    # the drawn arm (or the one with its DH table) reaches every target too
    digest = _digest(problem, planted)[0]
    arm = s.arms[digest]
    assert arm.result.status == SCORED and arm.result.reach == 1.0
    # the best, written as an assembly file and read back, reaches the targets (independent FK)
    out = tmp_path / "best"
    out.mkdir()
    path = out / "best.yaml"
    path.write_text(assembly_yaml(problem, best.code, "best", out, "best"), encoding="utf-8")
    check_reaches(path, problem)


def test_bounds_drop_only_arms_that_cannot_enter_the_top_k(tmp_path):
    """With pruning, every rejected or pruned arm really is outside the top K of the full evaluation,
    its real values are within the bounds it was dropped with, and the ranking is the one without pruning."""
    problem, _ = planted_problem(tmp_path, 3)
    k = 3
    full = run(problem, k=k, prune=False)
    pruned = run(problem, k=k, prune=True)
    assert [a.code for a in pruned.ranking()] == [a.code for a in full.ranking()]
    assert [a.result.reach for a in pruned.ranking()] == [a.result.reach for a in full.ranking()]
    top = {a.digest for a in full.ranking()}
    dropped = [a for a in pruned.arms.values() if a.result.status in (REJECTED, PRUNED)]
    assert dropped, "the test space should drop some arms"
    assert any(a.result.status == REJECTED for a in dropped)
    for a in dropped:
        real = full.arms[a.digest].result
        assert a.digest not in top
        assert real.reach <= a.result.bound["reach"] + 1e-12
        assert real.manipulability <= a.result.bound["manipulability"] + 1e-12
        assert full.key(full.arms[a.digest]) > full.key(full.ranking()[-1])


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_distance_bound_never_excludes_a_reachable_pose(tmp_path_factory, seed):
    """Every pose an arm reaches (FK of q inside its limits) passes the distance bound, with no slack."""
    tmp = tmp_path_factory.mktemp("bound")
    problem = load_search(write_search(tmp, np.eye(4)[None]))
    rnd = random.Random(seed)
    code = problem.space.sample(rnd)
    chain = problem.space.assembly(code, problem.base, problem.tool).chain()
    rng = np.random.default_rng(seed)
    T = modular_fk(chain, random_q(chain, 50, rng))
    assert np.all(reachable_mask(chain, T, [0, 1, 2], slack=0.0))


def _same(a: Search, b: Search) -> None:
    ra, rb = a.ranking(), b.ranking()
    assert [x.code for x in ra] == [x.code for x in rb]
    assert [(x.result.reach, x.result.manipulability, x.result.margin) for x in ra] == [
        (x.result.reach, x.result.manipulability, x.result.margin) for x in rb
    ]
    for key in ("distinct", "duplicates", "evaluated", "scored", "pruned", "rejected"):
        assert getattr(a.stats, key) == getattr(b.stats, key), key


@pytest.fixture(scope="module")
def planted(tmp_path_factory):
    return planted_problem(tmp_path_factory.mktemp("exec"), 4)[0]


_RUNS: dict = {}


def cached_run(problem, kind: str, strategy: str) -> Search:
    """One run per (executor kind, strategy) for this module's tests: inline and processes are compared with Dask."""
    if (kind, strategy) not in _RUNS:
        executor = InlineExecutor() if kind == "inline" else ProcessExecutor(2)
        _RUNS[kind, strategy] = run(problem, executor, k=5, strategy=strategy, budget=60)
    return _RUNS[kind, strategy]


@pytest.mark.parametrize("strategy", ["exhaustive", "evolutionary"])
def test_local_processes_rank_like_inline(planted, strategy):
    _same(cached_run(planted, "inline", strategy), cached_run(planted, "processes", strategy))


@pytest.mark.parametrize("strategy", ["exhaustive", "evolutionary"])
def test_dask_local_cluster_ranks_like_inline_and_processes(planted, strategy):
    """A real distributed.LocalCluster (two worker processes on loopback), not a mock."""
    distributed = pytest.importorskip("distributed", reason="the Dask tests need the 'distributed' extra (pip install '.[distributed]')")
    from rmms_cli.design.dask_executor import DaskExecutor

    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=":0") as cluster:
        dask_run = run(planted, DaskExecutor(cluster.scheduler_address), k=5, strategy=strategy, budget=60)
    assert dask_run.stats.executor == "dask" and dask_run.stats.workers == 2
    _same(cached_run(planted, "inline", strategy), dask_run)
    _same(cached_run(planted, "processes", strategy), dask_run)


def test_arms_with_a_closed_form_are_scored_by_the_analytic_ik(tmp_path):
    """rmms_6dof (spherical wrist) has a closed form: its candidate is solved analytically, every answer
    checked by the modular FK, and reaches its own FK poses; with ik.analytic false the numeric IK does too."""
    from rmms_cli.design.scoring import score_arm

    space = {
        "joints": [6, 6], "max_modules": 8, "modules": ["roll_base", "pivot_a", "link_400", "link_300", "wrist_roll", "wrist_pitch"],
        "sigmas": [0, 180],
    }
    words = [("roll_base", 0), ("pivot_a", 0), ("link_400", 0), ("pivot_a", 180), ("link_300", 0), ("wrist_roll", 0), ("wrist_pitch", 0), ("wrist_roll", 0)]
    results = {}
    for analytic in (True, False):
        d = tmp_path / str(analytic)
        d.mkdir()
        problem = load_search(write_search(d, np.eye(4)[None], space=space, task="full", tool="Trans(0, 0, 0.08)", ik={"restarts": 20}))
        names = [o.name for o in problem.space.options]
        code = tuple(problem.space.element(names.index(n), [0, 180].index(s)) for n, s in words)
        chain = problem.space.assembly(code, problem.base, problem.tool).chain()
        targets = modular_fk(chain, random_q(chain, 10, np.random.default_rng(8), inner=0.8))
        problem = load_search(write_search(d, targets, space=space, task="full", tool="Trans(0, 0, 0.08)", ik={"restarts": 20, "analytic": analytic}))
        results[analytic] = score_arm(problem, 0, code, None)
    assert results[True].ik == "analytic" and results[False].ik == "numeric"
    for r in results.values():
        assert r.status == SCORED and r.reach == 1.0 and r.failed_check == 0 and r.manipulability > 0
