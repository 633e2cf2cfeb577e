"""Where the chunks of a search run: in this process, in local worker processes, or on a Dask cluster.

Every executor has the same small interface, used by :mod:`rmms_cli.design.search`:
:meth:`~InlineExecutor.submit` hands out one chunk (a function of :mod:`rmms_cli.design.scoring`
and its arguments; the problem is shipped to the workers once, in
:meth:`~InlineExecutor.start`), :meth:`~InlineExecutor.next_done` waits for any one chunk to finish and returns
it; :meth:`~InlineExecutor.submit_first` hands out a chunk the coordinator waits for before it can
hand out more (the canonical forms of a generation), to be run before chunks handed out earlier and
not started yet, where the executor can; :meth:`~InlineExecutor.close` ends the executor. The coordinator decides what to hand out and in which order results count,
so the executor only moves work; which executor ran a chunk never changes its
result.

* :class:`InlineExecutor` — ``--workers 1``: each chunk runs when it is submitted.
* :class:`ProcessExecutor` — ``--workers N``: a pool of N spawned processes
  (``concurrent.futures``); the problem is sent to each once, by the initializer.
* :class:`rmms_cli.design.dask_executor.DaskExecutor` (its own module) — ``--scheduler ADDRESS``: futures on a Dask distributed
  cluster (``client.submit``, ``distributed.as_completed``); the problem is
  scattered to every worker once. Several chunks go into one Dask task, so that a
  task holds about ``TASK_SECONDS`` of work (``task_groups``, from the work
  per candidate measured on the tasks done so far). Dask reschedules the task of a
  worker that is lost; the coordinator counts each chunk once. A scheduler address
  whose scheme cannot work here (no backend, ``tls://`` without certificates) is an
  :class:`~rmms_cli.errors.RmmsInputError` before any work; a scheduler (or every
  worker holding the problem) lost mid-run raises ``ClusterLost``. Needs the
  ``distributed`` extra, imported only there and only when used.
"""

from __future__ import annotations

import collections
import os
import signal
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import concurrent.futures

_PROBLEM: Any = None


def default_workers() -> int:
    """All cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


class InlineExecutor:
    """Runs every chunk in this process, at submission."""

    name = "inline"

    def __init__(self) -> None:
        self.workers = 1
        self._problem: Any = None
        self._done: collections.deque = collections.deque()
        self._next = 0

    def start(self, problem: Any) -> None:
        """Keep ``problem``, the first argument of every chunk (the other executors ship it to each worker once)."""
        self._problem = problem

    def submit(self, fn: Callable, *args: Any) -> int:
        """Run ``fn(problem, *args)``; returns the chunk's handle (here its number; a future elsewhere)."""
        handle = self._next
        self._next += 1
        self._done.append((handle, fn(self._problem, *args)))
        return handle

    def submit_first(self, fn: Callable, *args: Any) -> Any:
        """As :meth:`submit`, for a chunk the coordinator waits for (here and in the local pool, whose round trip
        is short, in the order handed out; the Dask executor runs it before the chunks queued)."""
        return self.submit(fn, *args)

    def next_done(self) -> tuple[Any, Any]:
        """``(handle, result)`` of a finished chunk (here the oldest; elsewhere whichever finishes first)."""
        return self._done.popleft()

    def close(self, cancel: bool = False) -> None:
        """Drop what is left (``cancel``: stop running chunks too, where there are any)."""
        self._done.clear()


def _init_worker(problem: Any) -> None:
    global _PROBLEM
    _PROBLEM = problem
    # One thread per process for the compiled IK's parallel kernel (read when numba is first imported,
    # at the first solve): the processes already share the cores.
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")
    # Ctrl-C in a terminal reaches the whole process group: the coordinator handles it and stops the pool.
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _call(fn: Callable, *args: Any) -> Any:
    return fn(_PROBLEM, *args)


class ProcessExecutor:
    """A pool of ``workers`` local processes (spawned, so nothing of this process's state is forked)."""

    name = "processes"

    def __init__(self, workers: int) -> None:
        self.workers = int(workers)
        self._pool: concurrent.futures.ProcessPoolExecutor | None = None
        self._pending: set = set()

    def start(self, problem: Any) -> None:
        import concurrent.futures
        import multiprocessing

        self._pool = concurrent.futures.ProcessPoolExecutor(
            max_workers=self.workers,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_init_worker,
            initargs=(problem,),
        )

    def submit(self, fn: Callable, *args: Any) -> Any:
        if self._pool is None:
            raise RuntimeError("submit before start")
        fut = self._pool.submit(_call, fn, *args)
        self._pending.add(fut)
        return fut

    submit_first = InlineExecutor.submit_first

    def next_done(self) -> tuple[Any, Any]:
        import concurrent.futures

        done, _ = concurrent.futures.wait(self._pending, return_when=concurrent.futures.FIRST_COMPLETED)
        fut = min(done, key=id)
        self._pending.discard(fut)
        return fut, fut.result()

    def close(self, cancel: bool = False) -> None:
        if self._pool is None:
            return
        pool, self._pool = self._pool, None
        if cancel:
            processes = list(getattr(pool, "_processes", {}).values())
            pool.shutdown(wait=False, cancel_futures=True)
            for p in processes:
                try:
                    p.terminate()
                except Exception:  # noqa: BLE001 - already gone
                    pass
        else:
            pool.shutdown(wait=True)
        self._pending.clear()
