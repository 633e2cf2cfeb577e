"""``DaskExecutor.submit_first``: a chunk the coordinator waits for (the canonical forms of the next generation)
runs before the chunks already queued on the workers, on a real distributed.LocalCluster; the local executors
run it in order. Its result is the inline one, handed back once."""

from __future__ import annotations

import time

import pytest

from rmms_cli.design.executors import InlineExecutor
from tests.design.test_executors import work

SLOW = 0.3  # s a queued chunk sleeps


@pytest.fixture(scope="module")
def one_worker():
    distributed = pytest.importorskip("distributed", reason="the Dask tests need the 'distributed' extra (pip install '.[distributed]')")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=":0") as c:
        yield c


def test_a_chunk_submitted_first_overtakes_the_queued_ones(one_worker):
    from rmms_cli.design.dask_executor import DaskExecutor

    ex = DaskExecutor(one_worker.scheduler_address, task_seconds=0.0)
    ex.start(3)
    try:
        queued = [ex.submit(work, [i], SLOW) for i in range(4)]
        time.sleep(0.1)  # the four are on the worker: one running, three waiting
        urgent = ex.submit_first(work, [9], 0.0)
        order = []
        results = {}
        for _ in range(5):
            h, r = ex.next_done()
            order.append(h)
            results[h] = r
    finally:
        ex.close()
    assert sorted(order) == sorted([*queued, urgent])  # each chunk once
    assert results[urgent] == [3081] and results[queued[2]] == [3004]
    # before it come back at most the chunk running and the one the scheduler had already given the worker
    # (distributed.scheduler.worker-saturation 1.1 keeps ceil(1.1) = 2 tasks on a one-thread worker); without the
    # priority it would be last
    assert order.index(urgent) <= 2


def test_the_local_executors_run_a_first_chunk_in_order():
    ex = InlineExecutor()
    ex.start(2)
    a = ex.submit(work, [1], 0.0)
    b = ex.submit_first(work, [2], 0.0)
    assert [ex.next_done(), ex.next_done()] == [(a, [2001]), (b, [2004])]
