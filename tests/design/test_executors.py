"""The executors move work and never change it: chunks grouped into Dask tasks (task_groups) give the
results of the inline executor, each chunk handed back exactly once, on a real distributed.LocalCluster
(threads in this process, so the tests stay short; test_search runs one with worker processes)."""

from __future__ import annotations

import time

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmms_cli.design.dask_executor import run_group, task_groups
from rmms_cli.design.executors import InlineExecutor

estimates = st.lists(st.one_of(st.none(), st.floats(0.0, 0.3)), max_size=60)


@settings(max_examples=300, deadline=None)
@given(estimates, st.floats(0.001, 0.5), st.integers(1, 70), st.booleans())
def test_task_groups_cut_the_queue_in_order_into_tasks_of_about_target(es, target, most, keep_all):
    sizes = task_groups(es, target=target, most=most, keep_all=keep_all)
    assert all(1 <= s <= most for s in sizes)
    total = sum(sizes)
    if keep_all:
        assert total == len(es)
    else:
        assert total <= len(es)
    i = 0
    for k, s in enumerate(sizes):
        group, i = es[i : i + s], i + s
        if None in group:  # a chunk not measured yet is a task of its own
            assert group == [None]
            continue
        work = [float(e) for e in group]
        assert sum(work[:-1]) < target  # closed as soon as it reaches target: only its last chunk takes it over
        last = k == len(sizes) - 1
        if not (last and keep_all):  # every group but a kept rest is full: target reached, most chunks, or a None next
            nxt = es[i] if i < len(es) else None
            assert sum(work) >= target or s == most or (i < len(es) and nxt is None)
    if not keep_all:  # what stays queued holds no None and less than a full task
        rest = es[total:]
        assert None not in rest
        assert len(rest) < most and sum(float(e) for e in rest if e is not None) < target


def test_task_groups_target_zero_or_nothing_measured():
    assert task_groups([None] * 5) == [1] * 5
    assert task_groups([0.01] * 5, target=0.0) == [1] * 5
    assert task_groups([0.01] * 10, target=0.035) == [4, 4, 2]
    assert task_groups([0.01] * 10, target=0.035, keep_all=False) == [4, 4]
    assert task_groups([], target=0.1) == []


def work(problem: int, items: list[int], pause: float) -> list[int]:
    """A chunk: sleeps ``pause`` s per item and returns a value that depends on the problem and each item."""
    time.sleep(pause * len(items))
    return [problem * 1000 + x * x for x in items]


def test_run_group_calls_each_chunk_in_order_and_times_them():
    out, seconds = run_group(7, [(work, ([1, 2], 0.01)), (work, ([3], 0.0))])
    assert out == [[7001, 7004], [7009]]
    assert seconds >= 0.02


def drain(executor, chunks: list[list[int]], pause: float, width: int) -> dict[int, list[int]]:
    """The coordinator's loop (design.search._run_ordered): at most ``width`` chunks out; returns result by chunk.

    Fails when a handle comes back twice or for a chunk never handed out.
    """
    handles: dict = {}
    results: dict[int, list[int]] = {}
    next_i = 0
    while len(results) < len(chunks):
        while next_i < len(chunks) and len(handles) < width:
            handles[executor.submit(work, chunks[next_i], pause)] = next_i
            next_i += 1
        handle, res = executor.next_done()
        i = handles.pop(handle)  # KeyError: a chunk counted twice, or one never handed out
        assert i not in results
        results[i] = res
    return results


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("distributed", reason="the Dask tests need the 'distributed' extra (pip install '.[distributed]')")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=":0") as c:
        yield c


def inline(chunks: list[list[int]]) -> dict[int, list[int]]:
    ex = InlineExecutor()
    ex.start(3)
    try:
        return drain(ex, chunks, 0.0, 16)
    finally:
        ex.close()


@pytest.mark.parametrize("task_seconds", [0.0, 0.05])
def test_dask_groups_chunks_into_tasks_and_gives_the_inline_results_once_each(cluster, task_seconds):
    from rmms_cli.design.dask_executor import DaskExecutor

    chunks = [list(range(i, i + 1 + i % 3)) for i in range(60)]  # 1-3 items a chunk, 120 items
    ex = DaskExecutor(cluster.scheduler_address, task_seconds=task_seconds)
    ex.start(3)
    try:
        assert ex.workers == 2
        got = drain(ex, chunks, 0.002, 16)
    finally:
        ex.close()
    assert got == inline(chunks)
    assert ex.chunks_sent == len(chunks)  # every chunk sent once
    if task_seconds == 0:
        assert ex.tasks_sent == len(chunks)
    else:
        per = ex.per_candidate["work"]
        assert per > 0.001  # at least the 2 ms an item sleeps (a loaded machine measures more, never less)
        # at about 2 ms an item, a task of 50 ms would take up to 8 chunks; the window of 16 chunks out and 2 workers
        # cap a task at 16 // 4 = 4 chunks: many tasks carry more than one chunk. Under heavy load the measured work
        # an item grows (48 ms seen in CI) and the tasks rightly shrink to one chunk each; the grouping is asserted
        # where the measured work leaves room for it.
        if per * 8 < task_seconds:
            assert ex.tasks_sent < 0.6 * len(chunks)
        else:
            assert ex.tasks_sent <= len(chunks)


def test_dask_waits_for_a_short_queue_rest_and_sends_it(cluster):
    """Chunks far short of a task are queued, yet none is forgotten: next_done sends the rest (the coordinator waits on it)."""
    from rmms_cli.design.dask_executor import DaskExecutor

    ex = DaskExecutor(cluster.scheduler_address, task_seconds=10.0)
    ex.start(5)
    try:
        ex.per_candidate["work"] = 0.001  # measured: every chunk is far short of 10 s, so submit mostly queues
        handles = [ex.submit(work, [i], 0.0) for i in range(40)]
        assert ex.tasks_sent < 40 and ex._queue
        got = {}
        for _ in handles:
            h, r = ex.next_done()
            assert h not in got
            got[h] = r
    finally:
        ex.close()
    assert got == {h: [5000 + i * i] for i, h in enumerate(handles)}
    assert ex.chunks_sent == 40 and ex.tasks_sent < 40


def test_dask_search_on_threads_ranks_like_inline(tmp_path, cluster):
    """A whole search through grouped Dask tasks: the ranking and the counts of the inline run."""
    from rmms_cli.design.dask_executor import DaskExecutor
    from tests.design.test_search import planted_problem, run

    problem, _ = planted_problem(tmp_path, 3)
    ref = run(problem, InlineExecutor(), k=5)
    ex = DaskExecutor(cluster.scheduler_address)
    dask_run = run(problem, ex, k=5)
    assert [a.code for a in dask_run.ranking()] == [a.code for a in ref.ranking()]
    for key in ("sequences", "distinct", "duplicates", "evaluated", "scored", "pruned", "rejected", "ik_targets", "ik_solved"):
        assert getattr(dask_run.stats, key) == getattr(ref.stats, key), key
    assert ex.chunks_sent >= ex.tasks_sent
