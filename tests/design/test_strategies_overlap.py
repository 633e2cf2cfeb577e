"""Overlapping generations of the evolutionary search (issue 22, scale-out): generation g + 1 is handed out
while generation g is still out, and the search stays the same on every executor and in every order of
finishing: inline, an executor that finishes the newest chunk first, local processes and a real Dask
LocalCluster give the same records, in the same order, the same ranking and the same statistics."""

from __future__ import annotations

import collections
import dataclasses
from typing import Any

import pytest

from rmms_cli.design import strategies
from rmms_cli.design.executors import InlineExecutor, ProcessExecutor
from rmms_cli.design.scoring import canonical_chunk, score_chunk
from rmms_cli.design.search import Search
from tests.design.test_search import planted_problem

#: A small population, so that a short search has many generations (the strategy runs in the coordinator only).
POPULATION = 12
BUDGET = 84
TIMING = {"dh_seconds", "ik_seconds", "canonical_seconds", "score_seconds", "wall_seconds", "torque_seconds",
          "workers", "executor"}


class NewestFirst(InlineExecutor):
    """Runs a chunk only when the coordinator asks for a finished one, and then the newest submitted: the
    opposite of the order in which they were handed out. Records which generations had chunks out at once."""

    name = "newest-first"

    def __init__(self) -> None:
        super().__init__()
        self._queue: list[tuple[int, Any, tuple]] = []
        self.generation = -1  # canonical-form chunks handed out so far, less one: the generation being folded
        self.out: collections.Counter = collections.Counter()  # generation -> its evaluation chunks out
        self.together: set[tuple[int, ...]] = set()  # the generations with evaluation chunks out at one time
        self._gen_of: dict[int, int] = {}

    def submit(self, fn, *args):
        handle = self._next
        self._next += 1
        if fn is canonical_chunk:
            self.generation += 1
        elif fn is score_chunk:
            self._gen_of[handle] = self.generation
            self.out[self.generation] += 1
            self.together.add(tuple(sorted(g for g, n in self.out.items() if n)))
        self._queue.append((handle, fn, args))
        return handle

    def next_done(self):
        handle, fn, args = self._queue.pop()
        if handle in self._gen_of:
            self.out[self._gen_of.pop(handle)] -= 1
        return handle, fn(self._problem, *args)


def _run(problem, executor, monkeypatch) -> tuple[Search, list]:
    monkeypatch.setattr(strategies, "POPULATION", POPULATION)
    records: list = []
    s = Search(problem, executor, k=4, strategy="evolutionary", budget=BUDGET,
               on_records=lambda pairs: records.extend((a.code, r.status, r.reach, r.manipulability, r.bound) for a, r in pairs))
    try:
        s.run()
    finally:
        executor.close()
    return s, records


def _summary(s: Search, records: list) -> tuple:
    stats = {k: v for k, v in dataclasses.asdict(s.stats).items() if k not in TIMING}
    ranking = [(a.code, a.result.reach, a.result.manipulability, a.result.margin) for a in s.ranking()]
    return stats, ranking, records


@pytest.fixture(scope="module")
def problem(tmp_path_factory):
    return planted_problem(tmp_path_factory.mktemp("overlap"), 5)[0]


@pytest.fixture(scope="module")
def inline(problem):
    with pytest.MonkeyPatch.context() as mp:
        return _summary(*_run(problem, InlineExecutor(), mp))


def test_the_next_generation_is_handed_out_before_this_one_is_back(problem, monkeypatch, inline):
    ex = NewestFirst()
    s, records = _run(problem, ex, monkeypatch)
    assert s.stats.generations >= 5 and s.stats.stop_reason == "budget"
    # two generations out at once, never three (they overlap by one) ...
    assert any(len(gens) == 2 for gens in ex.together)
    assert max(len(gens) for gens in ex.together) == 2
    assert all(b == a + 1 for a, b in (gens for gens in ex.together if len(gens) == 2))
    # ... and finishing the newest first changes nothing
    assert _summary(s, records) == inline


def test_the_population_and_the_bar_of_a_generation_skip_the_one_still_out(problem, monkeypatch):
    """Generation g + 1's chunks get the top K after generation g - 1: a bar fixed by the generation's number."""
    bars: list[tuple] = []

    class Bars(InlineExecutor):
        def submit(self, fn, *args):
            if fn is score_chunk:
                bars.append(tuple(args[1]))
            return super().submit(fn, *args)

    s, _ = _run(problem, Bars(), monkeypatch)
    assert s.stats.generations >= 5
    # chunks of generations 0 and 1 both get the empty bar (generation 0 is still out when 1 is handed out)
    per_gen = max(1, -(-POPULATION // 16))
    assert bars[0] == () and bars[per_gen] == ()
    assert any(bar for bar in bars[2 * per_gen :])


def test_local_processes_rank_and_write_like_inline(problem, monkeypatch, inline):
    assert _summary(*_run(problem, ProcessExecutor(2), monkeypatch)) == inline


def test_a_dask_local_cluster_ranks_and_writes_like_inline(problem, monkeypatch, inline):
    """A real distributed.LocalCluster (two worker processes on loopback), not a mock."""
    distributed = pytest.importorskip("distributed", reason="the Dask tests need the 'distributed' extra (pip install '.[distributed]')")
    from rmms_cli.design.dask_executor import DaskExecutor

    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=":0") as cluster:
        s, records = _run(problem, DaskExecutor(cluster.scheduler_address), monkeypatch)
    assert s.stats.executor == "dask"
    assert _summary(s, records) == inline
