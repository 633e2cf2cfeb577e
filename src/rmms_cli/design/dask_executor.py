"""The Dask executor of ``rmms search --scheduler ADDRESS``: the chunks of a search as tasks on a Dask cluster.

The interface is that of the local executors (:mod:`rmms_cli.design.executors`): ``start`` scatters the
problem to every worker once, ``submit`` queues a chunk, ``next_done`` returns any finished one,
``close`` ends the client. Several chunks go into one Dask task, so that a task holds about
:data:`TASK_SECONDS` of work (:func:`task_groups`, from the work per candidate measured on the tasks
done so far). Dask reschedules the task of a worker that is lost; the coordinator counts each chunk
once. A scheduler address whose scheme cannot work here (no backend, ``tls://`` without certificates)
is an :class:`~rmms_cli.errors.RmmsInputError` before any work (:func:`check_scheduler_address`); a
scheduler (or every worker holding the problem) lost mid-run raises :class:`ClusterLost`. Needs the
``distributed`` extra, imported only here and only when used.
"""

from __future__ import annotations

import collections
import itertools
import logging
import time
from collections.abc import Callable, Sequence
from typing import Any

from rmms_cli.errors import RmmsInputError, exception_line, quote

#: Seconds of work a Dask task aims at. Dask puts the overhead of every task at 200 µs to 1 ms
#: (https://docs.dask.org/en/stable/best-practices.html, "Avoid Very Large Graphs"): at 100 ms of work a
#: task, that is at most 1 %; tasks of a few milliseconds would spend as much time in the scheduler as working.
TASK_SECONDS = 0.1
#: Dask priority of a chunk sent by ``submit_first`` (the others have 0; higher runs first).
URGENT = 1
#: Most chunks in one Dask task.
MAX_GROUP = 64
#: Weight of the newest task in the running estimate of the work per candidate (the work of a candidate
#: falls as a search goes on: more of them are dropped before or during their IK).
NEWEST_WEIGHT = 0.5


def task_groups(
    estimates: Sequence[float | None],
    *,
    target: float = TASK_SECONDS,
    most: int = MAX_GROUP,
    keep_all: bool = True,
) -> list[int]:
    """Cut a queue of chunks into Dask tasks of about ``target`` seconds of work each.

    Parameters
    ----------
    estimates
        The estimated work of each queued chunk (s), in queue order; None where nothing has been
        measured yet (such a chunk is a task of its own, so that its time gets measured).
    target
        Seconds of work a task aims at (s).
    most
        Most chunks in one task (at least 1).
    keep_all
        True: every chunk goes into a task (the last one may hold less work than ``target``).
        False: a last group short of ``target`` and of ``most`` chunks stays queued (left out).

    Returns
    -------
    list of int
        The number of chunks of each task, in queue order; their sum is ``len(estimates)`` when
        ``keep_all``, else at most that. Each is at least 1 and at most ``most``. A group is
        closed as soon as its work reaches ``target``, so only its last chunk takes it over.
    """
    most = max(1, int(most))
    sizes: list[int] = []
    n, work = 0, 0.0
    for e in estimates:
        if e is None:  # nothing measured: a task of its own
            if n:
                sizes.append(n)
            sizes.append(1)
            n, work = 0, 0.0
            continue
        n += 1
        work += max(0.0, float(e))
        if work >= target or n >= most:
            sizes.append(n)
            n, work = 0, 0.0
    if n and keep_all:
        sizes.append(n)
    return sizes


def _items(args: tuple) -> int:
    """Candidates in a chunk (its first argument: the sequences, or the arms, of the chunk)."""
    try:
        return max(1, len(args[0]))
    except (IndexError, TypeError):
        return 1


def _one_numba_thread() -> None:
    """One numba thread for this (Dask worker) thread: the workers already share the cores (like
    the local workers' initializer). numba's thread count is per calling thread, so nothing else changes."""
    try:
        import numba
    except ImportError:  # the numpy backend
        return
    numba.set_num_threads(1)


def run_group(problem: Any, calls: Sequence[tuple[Callable, tuple]]) -> tuple[list, float]:
    """One Dask task: ``fn(problem, *args)`` for each ``(fn, args)`` of ``calls``, in order.

    Returns
    -------
    results : list
        One result per call.
    seconds : float
        The wall time of the calls on the worker (s), the measure the next tasks are sized from.
    """
    _one_numba_thread()
    t0 = time.perf_counter()
    out = [fn(problem, *args) for fn, args in calls]
    return out, time.perf_counter() - t0


class ClusterLost(RuntimeError):
    """The Dask cluster went away mid-run: the scheduler, or every worker that held the problem.

    The chunks handed back before it are whole (the output file keeps them); the rest is lost with the
    cluster's state, so the run cannot go on, only start again (``--resume``).
    """


#: Most times :class:`DaskExecutor` scatters the problem again after the workers holding it were all lost.
MAX_RESCATTERS = 3
#: Seconds :meth:`DaskExecutor.close` waits for a client whose scheduler may be gone.
CLOSE_SECONDS = 5.0
#: Address schemes that need the TLS certificates of the Dask configuration.
_TLS_SCHEMES = ("tls", "wss")


def check_scheduler_address(address: str) -> tuple[str, Any]:
    """Refuse a scheduler address that cannot work here, before any connection is tried.

    Parameters
    ----------
    address
        ``scheme://host:port`` (no scheme: Dask's default, ``tcp``).

    Returns
    -------
    scheme : str
        The address's scheme.
    security : distributed.Security or None
        The TLS settings of the Dask configuration for ``tls://`` and ``wss://`` (certificates present);
        None for the other schemes.

    Raises
    ------
    RmmsInputError
        (source ``--scheduler``) a malformed address, a scheme Dask does not know, a scheme whose
        backend is not installed (``ucx://`` without UCX), or ``tls://`` / ``wss://`` without the
        certificates (``distributed.comm.tls.*`` in the Dask configuration).
    """
    from distributed.comm.addressing import parse_address
    from distributed.comm.registry import get_backend

    shown = quote(address)
    try:
        scheme, location = parse_address(address)
        backend = get_backend(scheme)
    except (ValueError, TypeError) as exc:
        raise RmmsInputError(f"not a Dask scheduler address: {shown} ({exception_line(exc)})", source="--scheduler") from None
    if not location:
        raise RmmsInputError(f"not a Dask scheduler address: {shown} (expected scheme://host:port, e.g. tcp://10.0.0.5:8786)",
                             source="--scheduler")
    try:
        backend.get_connector()
    except Exception as exc:  # noqa: BLE001 - e.g. the UCX connector is abstract without its package
        raise RmmsInputError(f"the {scheme}:// scheme of {shown} needs a Dask comm backend that is not installed here "
                             f"({exception_line(exc)}); use tcp://", source="--scheduler") from None
    if scheme not in _TLS_SCHEMES:
        return scheme, None
    from distributed.security import Security

    try:
        security = Security()
        context = security.get_connection_args("client").get("ssl_context")
    except Exception as exc:  # noqa: BLE001 - unreadable certificate files, a bad cipher list
        raise RmmsInputError(f"the TLS settings of the Dask configuration do not load ({exception_line(exc)})",
                             source="--scheduler") from None
    if context is None:
        raise RmmsInputError(
            f"{scheme}:// needs TLS certificates, and the Dask configuration has none: set distributed.comm.tls.ca-file, "
            "distributed.comm.tls.client.cert and distributed.comm.tls.client.key (or DASK_DISTRIBUTED__COMM__TLS__CA_FILE ...)",
            source="--scheduler",
        )
    return scheme, security


def _quiet_logs() -> None:
    """Only critical messages from the loggers of distributed (its configuration gives several their own level)."""
    for name in ["distributed", *logging.root.manager.loggerDict]:
        if name == "distributed" or name.startswith("distributed."):
            logging.getLogger(name).setLevel(logging.CRITICAL)


def _disarm(client: Any) -> None:
    """Mark a client that failed or whose scheduler is gone as closed, so that its ``__del__`` does not wait for it
    again (and print "Exception ignored in Client.__del__"), and stop its event loop thread."""
    try:
        client.status = "closed"
        client._loop_runner.stop()
    except Exception:  # noqa: BLE001 - a client that failed early has no loop runner
        pass


def _failed_client(exc: BaseException, cls: type) -> Any:
    """The half-made ``cls`` instance whose ``__init__`` raised ``exc`` (from the traceback's frames), or None."""
    tb = exc.__traceback__
    while tb is not None:
        obj = tb.tb_frame.f_locals.get("self")
        if isinstance(obj, cls):
            return obj
        tb = tb.tb_next
    return None


class DaskExecutor:
    """Chunks as futures on a Dask distributed cluster, several chunks to a task.

    A chunk whose function has not been timed yet is a task of its own; once a task of that
    function is done, the work per candidate (seconds / candidates, a running estimate that
    follows the newest tasks) sizes the next tasks to :data:`TASK_SECONDS` of work
    (:func:`task_groups`). Grouping never changes a result: each chunk is still one call, with its
    own arguments, and its result is handed back on its own.

    Parameters
    ----------
    address
        The scheduler's address (``tcp://host:8786``), or None when ``client`` is given.
    client
        An existing ``distributed.Client`` (left open by :meth:`close`).
    timeout
        Seconds to wait for the scheduler.
    task_seconds
        Seconds of work a task aims at (s); 0 gives one chunk a task.
    """

    name = "dask"

    def __init__(self, address: str | None = None, client: Any = None, timeout: float = 30.0,
                 task_seconds: float = TASK_SECONDS, quiet: bool = False) -> None:
        try:
            import distributed
        except ImportError:
            raise RmmsInputError(
                "a Dask cluster needs dask and distributed, an optional extra: pip install 'dask[distributed]' (or, from a clone of rmms: pip install '.[distributed]')",
                source="--scheduler",
            ) from None
        self._distributed = distributed
        self._own = client is None
        self.address = address
        if quiet:  # the command line: a lost cluster is one line of ours, not distributed's log
            _quiet_logs()
        if client is None:
            client = self._connect(address, timeout)
        self.client = client
        self.address = self.address or getattr(getattr(client, "scheduler", None), "address", None)
        try:
            info = client.scheduler_info()
        except Exception as exc:  # noqa: BLE001 - the scheduler went away right after the connection
            if self._own:
                _disarm(client)
            raise RmmsInputError(f"the Dask scheduler at {self.address} went away ({exception_line(exc)})", source="--scheduler") from None
        self._timeout = float(timeout)
        if not info.get("workers"):  # a scheduler whose workers are still starting, or that has none
            try:
                client.wait_for_workers(1, timeout=timeout)
                info = client.scheduler_info()
            except Exception as exc:  # noqa: BLE001 - TimeoutError, or the scheduler went away meanwhile
                if self._own:
                    _disarm(client)
                raise RmmsInputError(f"the Dask scheduler at {self.address} has no workers (none came within {timeout:g} s: "
                                     f"{exception_line(exc)})", source="--scheduler") from None
        self.workers = max(1, sum(int(w.get("nthreads", 1)) for w in info.get("workers", {}).values()))
        self.task_seconds = float(task_seconds)
        self._lost: str | None = None  # why the cluster was lost, once it is
        self._problem = None
        self._ac = distributed.as_completed(loop=client.loop)
        self._handles = itertools.count()
        self._queue: list[tuple[int, Callable, tuple, int]] = []  # (handle, fn, args, candidates), not sent yet
        self._tasks: dict[Any, list[tuple[int, Callable, int]]] = {}  # future -> its chunks (handle, fn, candidates)
        self._calls: dict[Any, list[tuple[Callable, tuple]]] = {}  # future -> its calls (fn, args), to send it again
        self._value: Any = None  # the problem itself, to scatter it again
        self.rescatters = 0  # times the problem was scattered again (the last workers holding it lost)
        self._ready: collections.deque = collections.deque()  # (handle, result) of chunks done, not handed back yet
        #: Seconds of work per candidate, by chunk function (a running estimate over the tasks done).
        self.per_candidate: dict[str, float] = {}
        #: Tasks and chunks sent, and the work the tasks reported (s): for the benchmark.
        self.tasks_sent = 0
        self.chunks_sent = 0
        self.work_seconds = 0.0

    def _connect(self, address: str | None, timeout: float) -> Any:
        """A client of the scheduler at ``address`` (checked first: :func:`check_scheduler_address`)."""
        if address is None:
            raise RmmsInputError("expected a scheduler address (tcp://host:8786) or a client", source="--scheduler")
        _, security = check_scheduler_address(address)
        Client = self._distributed.Client
        try:
            return Client(address, timeout=timeout, set_as_default=False, security=security)
        except Exception as exc:  # noqa: BLE001 - OSError, TimeoutError, a backend's own errors: all mean "not connected"
            half = _failed_client(exc, Client)
            if half is not None:
                _disarm(half)
            raise RmmsInputError(f"cannot connect to the Dask scheduler at {quote(address)}: {exception_line(exc)}",
                                 source="--scheduler") from None

    def _cluster_lost(self, exc: BaseException) -> ClusterLost:
        """The :class:`ClusterLost` to raise for ``exc`` (the executor is unusable from now on)."""
        if self.client.status != "running":
            reason = "the connection to the scheduler is lost"
        else:
            reason = getattr(exc, "reason", None) or exception_line(exc)
        self._lost = str(reason)
        return ClusterLost(f"the Dask cluster at {self.address} was lost mid-run ({reason})")

    def start(self, problem: Any) -> None:
        self._value = problem
        try:
            self._problem = self.client.scatter(problem, broadcast=True, hash=False)
        except (OSError, TimeoutError, self._distributed.CancelledError) as exc:
            raise self._cluster_lost(exc) from None

    def _again(self, exc: BaseException) -> None:
        """The scheduler dropped a task (``exc``) while it is still connected: the workers that held the scattered
        problem are all gone (one worker killed and restarted). Scatter the problem again and send every task
        still out again, with its calls; the old futures are forgotten, so each chunk still counts once.
        Raises :class:`ClusterLost` when the scheduler is gone too, or after :data:`MAX_RESCATTERS` times."""
        if self.client.status != "running" or self.rescatters >= MAX_RESCATTERS:
            raise self._cluster_lost(exc) from None
        self.rescatters += 1
        try:
            self.client.wait_for_workers(1, timeout=self._timeout)  # the lost worker's restart, if any
        except Exception as exc2:  # noqa: BLE001 - TimeoutError: no worker came back
            raise self._cluster_lost(exc2) from None
        self.start(self._value)
        for old in list(self._calls):
            calls, chunks = self._calls.pop(old), self._tasks.pop(old)
            try:
                fut = self.client.submit(run_group, self._problem, calls, pure=False)
            except (OSError, TimeoutError, self._distributed.CancelledError) as exc2:
                raise self._cluster_lost(exc2) from None
            self._tasks[fut], self._calls[fut] = chunks, calls
            self._ac.add(fut)

    def submit(self, fn: Callable, *args: Any) -> int:
        """Queue ``fn(problem, *args)``; a task is sent as soon as the queue holds :attr:`task_seconds` of work."""
        handle = next(self._handles)
        self._queue.append((handle, fn, args, _items(args)))
        self._send(keep_all=False)
        return handle

    def submit_first(self, fn: Callable, *args: Any) -> int:
        """Send ``fn(problem, *args)`` at once, as a task of its own that the workers run before the tasks
        waiting in their queues (Dask's ``priority``): the coordinator waits for it (the canonical forms of a
        generation) before it hands out the chunks that keep the workers busy."""
        handle = next(self._handles)
        self._post([(handle, fn, args, _items(args))], priority=URGENT)
        return handle

    def _post(self, group: list[tuple[int, Callable, tuple, int]], priority: int = 0) -> None:
        """Send one task: the chunks of ``group`` (handle, fn, args, candidates), in order."""
        calls = [(fn, args) for _, fn, args, _ in group]
        try:
            fut = self.client.submit(run_group, self._problem, calls, pure=False, priority=priority)
        except (OSError, TimeoutError, self._distributed.CancelledError) as exc:
            raise self._cluster_lost(exc) from None
        self._tasks[fut], self._calls[fut] = [(h, fn, n) for h, fn, _, n in group], calls
        self._ac.add(fut)
        self.tasks_sent += 1
        self.chunks_sent += len(group)

    def _estimate(self, fn: Callable, candidates: int) -> float | None:
        per = self.per_candidate.get(fn.__qualname__)
        return None if per is None else per * candidates

    def _send(self, keep_all: bool) -> None:
        """Send the queued chunks as tasks of about :attr:`task_seconds` (``keep_all``: the short rest too).

        A task holds at most a fraction of the chunks handed out and not yet back, so that every worker
        has about two tasks to work on (the coordinator limits how many chunks are out at once).
        """
        if not self._queue:
            return
        out = len(self._queue) + sum(len(c) for c in self._tasks.values())
        most = max(1, min(MAX_GROUP, out // (2 * self.workers)))
        if self.task_seconds <= 0:
            sizes = [1] * len(self._queue)
        else:
            sizes = task_groups([self._estimate(fn, n) for _, fn, _, n in self._queue],
                                target=self.task_seconds, most=most, keep_all=keep_all)
        i = 0
        for size in sizes:
            group, i = self._queue[i : i + size], i + size
            self._post(group)
        del self._queue[:i]

    def next_done(self) -> tuple[Any, Any]:
        """``(handle, result)`` of a finished chunk.

        The queued rest, short of a task, is sent only when fewer than two tasks a worker are out (or
        none): until then the workers have work, and the chunks the coordinator hands out meanwhile
        join the rest, so that tasks grow to :attr:`task_seconds` even when the coordinator keeps only
        a fixed number of chunks out at once.
        """
        if self._ready:
            return self._ready.popleft()
        if self._lost is not None:
            raise ClusterLost(f"the Dask cluster at {self.address} was lost mid-run ({self._lost})")
        if len(self._tasks) < 2 * self.workers:
            self._send(keep_all=True)
        while True:
            fut = next(self._ac)
            if fut not in self._tasks:  # a task already counted, or sent again (every chunk counts once)
                continue
            try:
                results, seconds = fut.result()
            except self._distributed.KilledWorker as exc:
                raise RmmsInputError(f"the Dask cluster lost the workers running a chunk too often ({exc})", source="--scheduler") from None
            except self._distributed.CancelledError as exc:
                # Only close() cancels tasks: a cancelled task is one the scheduler dropped (the connection to it
                # lost, or the scattered problem gone with the last worker holding it).
                self._again(exc)
                continue
            except (OSError, TimeoutError) as exc:
                raise self._cluster_lost(exc) from None
            chunks = self._tasks.pop(fut)
            del self._calls[fut]
            self._measured(chunks, float(seconds))
            self._ready.extend((h, r) for (h, _, _), r in zip(chunks, results))
            return self._ready.popleft()

    def _measured(self, chunks: list[tuple[int, Callable, int]], seconds: float) -> None:
        """Fold a task's work into the estimate per candidate of its chunk function."""
        self.work_seconds += seconds
        name = chunks[0][1].__qualname__
        if any(fn.__qualname__ != name for _, fn, _ in chunks):
            return  # a mixed task says nothing about one function (the coordinator does not mix them)
        per = seconds / max(1, sum(n for _, _, n in chunks))
        old = self.per_candidate.get(name)
        self.per_candidate[name] = per if old is None else (1 - NEWEST_WEIGHT) * old + NEWEST_WEIGHT * per

    def close(self, cancel: bool = False) -> None:
        """Drop what is left (``cancel``: cancel the tasks still out) and close the client, if this executor opened it.

        Waits at most :data:`CLOSE_SECONDS` for a scheduler that may be gone; a client that does not close in
        time is marked closed, so that nothing waits for it again when it is collected.
        """
        lost = self._lost is not None or self.client.status != "running"
        if cancel and self._tasks and not lost:
            try:
                self.client.cancel(list(self._tasks), force=True)
            except Exception:  # noqa: BLE001 - the cluster may be gone already
                pass
        self._tasks.clear()
        self._calls.clear()
        self._queue.clear()
        self._ready.clear()
        if self._own:
            try:
                self.client.close(timeout=CLOSE_SECONDS)
            except Exception:  # noqa: BLE001 - closing a client of a cluster that may be gone
                pass
            finally:
                _disarm(self.client)
