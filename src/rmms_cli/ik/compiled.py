"""The compiled build of the IK kernel (the ``fast`` extra): :mod:`rmms_cli.ik.kernel` under ``numba.njit``.

This module imports numba; :mod:`rmms_cli.ik` imports it lazily, on the first
solve that uses it (see :func:`rmms_cli.ik.backend`). There is no algorithm
here: every function of the kernel (:data:`rmms_cli.ik.builds.KERNEL`) is
copied with the code object of its source and compiled by numba
(:func:`rmms_cli.ik.builds.build`), with numpy arrays for the work buffers.
The kernel's own linear algebra (Cholesky, the one-sided Jacobi SVD of
:mod:`rmms_cli.ik.kernel_linalg`) is compiled too, so the extra needs no
SciPy/LAPACK for numba.

Several targets are solved in compiled code (:func:`solve_many`); batches of
:data:`PARALLEL_MIN_TARGETS` or more are cut into pieces that the calling
thread and ``numba.get_num_threads() - 1`` worker threads take one at a time
(the compiled code releases the GIL); each target gets exactly what it gets
alone (the targets are independent).

numba's on-disk cache keys a function on its own source file; the kernel
spans several files (and the constants of :mod:`rmms_cli.ik.options` are
frozen into the machine code), so the cache index of every function also
holds :data:`FINGERPRINT`, a hash of all of them: editing any of them
recompiles.
"""

from __future__ import annotations

import concurrent.futures
import hashlib
import inspect
import itertools
import os
import sys
import threading
import time
import warnings
from collections.abc import Callable

import numba
import numpy as np

from rmms_cli.dh.table import DHTable
from rmms_cli.ik import builds, kernel, kernel_linalg
from rmms_cli.ik import options as options_module
from rmms_cli.ik.options import IKOptions, IKResult, failure_message, seed_of
from rmms_cli.kinematics import fk


def _fingerprint() -> str:
    digest = hashlib.sha256()
    for module in (kernel, kernel_linalg, fk, options_module, builds, sys.modules[__name__]):  # this one: the flags
        digest.update(inspect.getsource(module).encode())
    digest.update(numba.__version__.encode())
    return digest.hexdigest()[:16]


#: Hash of every source the compiled code depends on (part of numba's cache key).
FINGERPRINT = _fingerprint()


def _enable_cache(dispatcher: object) -> object:
    """numba's on-disk cache for a dispatcher, keyed also on :data:`FINGERPRINT` (see the module docstring)."""
    try:
        from numba.core.caching import FunctionCache

        class _KernelCache(FunctionCache):
            def _index_key(self, sig, codegen):  # noqa: ANN001, ANN202
                return (*super()._index_key(sig, codegen), FINGERPRINT)

        dispatcher._cache = _KernelCache(dispatcher.py_func)  # type: ignore[attr-defined]
    except Exception:  # noqa: BLE001 - another numba layout, or no writable cache directory: compile every run
        pass
    return dispatcher


#: The kernel functions that own arrays: they allocate work buffers or return arrays to their callers, and are
#: compiled with numba's reference counting (NRT). The others only borrow the arrays that their callers own and
#: are compiled without it: with it, every call increfs and decrefs each array argument (an atomic operation,
#: contended when threads share the arm's tables), which was a third of the kernel's time.
OWNERS = frozenset({"new_floats", "new_matrix", "svd_of", "svd_direction", "manipulability", "run_attempt", "solve_target",
                    "solve_targets"})


def _njit(name: str, fn: object) -> object:
    # Every flag explicit: numba gives a callee the flags its first caller had for those it leaves unset.
    owner = name in OWNERS
    return _enable_cache(numba.njit(nogil=True, _nrt=owner, forceinline=not owner)(fn))


def _new_floats(n):  # noqa: ANN001, ANN202
    return np.zeros(n)


def _new_matrix(rows, cols):  # noqa: ANN001, ANN202
    return np.zeros((rows, cols))


#: The kernel compiled: every function of builds.KERNEL by name, as numba dispatchers.
COMPILED = builds.build(
    decorate=_njit,
    extra={"new_floats": _njit("new_floats", _new_floats), "new_matrix": _njit("new_matrix", _new_matrix)},
)

#: Batches of at least this many targets run on several threads (when numba.get_num_threads() > 1).
PARALLEL_MIN_TARGETS = 64
#: A parallel batch is cut into pieces of at most this many targets, which the threads take one at a time (the
#: pieces balance targets of unequal cost; Ctrl-C is seen between two pieces of the calling thread).
PIECE_MAX = 64
#: A batch on one thread runs in pieces of this many targets, so that Ctrl-C is seen between two of them.
SERIAL_PIECE = 4096
_POOL: concurrent.futures.ThreadPoolExecutor | None = None
_POOL_KEY: tuple[int, int] | None = None  # (process id, workers): a forked child makes its own pool
_POOL_LOCK = threading.Lock()
_LOADED: set[str] = set()
_LOAD_LOCK = threading.Lock()
#: Said on stderr before the first compile of a process (once); None keeps quiet.
NOTICE = "compiling the IK kernel with numba (once per installation, about a minute; `rmms ik --warm-up` does it ahead)"


def _cached(dispatcher: object) -> bool:
    """Whether numba's cache holds compiled code of this dispatcher (a load, not a compile)."""
    try:
        cache = dispatcher._cache  # type: ignore[attr-defined]
        index = cache._cache_file._load_index()
        return any(isinstance(key, tuple) and key and key[-1] == FINGERPRINT for key in index)
    except Exception:  # noqa: BLE001
        return False


def is_cached() -> bool:
    """Whether numba's on-disk cache holds the compiled entry point (the next solve loads it, in about a second)."""
    return _cached(COMPILED.solve_targets)


def _call(fn: object, args: tuple, quiet: bool = False) -> None:
    """fn(*args); the first call of each function (compile or cache load) keeps numba's warnings quiet."""
    name = fn.__name__  # type: ignore[attr-defined]
    if name in _LOADED:
        fn(*args)  # type: ignore[operator]
        return
    with _LOAD_LOCK:
        if not quiet and NOTICE and not _cached(fn):
            print(f"rmms: {NOTICE}", file=sys.stderr, flush=True)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            fn(*args)  # type: ignore[operator]
        _LOADED.add(name)


def _buffers(options: IKOptions, n: int, B: int) -> tuple[np.ndarray, np.ndarray]:
    width = builds.trace_width(n)
    traces = np.zeros((B, builds.trace_capacity(options) * width if options.trace else 0))
    return traces, np.zeros((B, n + kernel.N_OUT))


def _pool(workers: int) -> concurrent.futures.ThreadPoolExecutor:
    """The process's worker threads (made on first use, and again in a forked child)."""
    global _POOL, _POOL_KEY
    key = (os.getpid(), workers)
    with _POOL_LOCK:
        if _POOL is None or _POOL_KEY != key:
            if _POOL is not None and _POOL_KEY is not None and _POOL_KEY[0] == key[0]:
                _POOL.shutdown(wait=False)  # another thread count in this process
            _POOL = concurrent.futures.ThreadPoolExecutor(workers, thread_name_prefix="rmms-ik")
            _POOL_KEY = key
        return _POOL


def _parallel(solve: Callable[[int, int], None], B: int, threads: int) -> None:
    """solve(a, b) over pieces [a, b) of range(B), taken one at a time by the calling thread and threads - 1 workers."""
    size = max(1, min(PIECE_MAX, B // (8 * threads)))
    starts = range(0, B, size)
    taken = itertools.count()  # its next() is atomic under the GIL
    stop = threading.Event()

    def work() -> None:
        for i in iter(taken.__next__, None):
            if i >= len(starts) or stop.is_set():
                return
            solve(starts[i], min(starts[i] + size, B))

    jobs = [_pool(threads - 1).submit(work) for _ in range(threads - 1)]
    try:
        work()
    finally:
        stop.set()  # after Ctrl-C in this thread, the workers finish their current piece and stop
        for job in jobs:
            job.result()


def run(dh: DHTable, targets: np.ndarray, q_starts: np.ndarray, options: IKOptions, quiet: bool = False,
        ) -> tuple[np.ndarray, np.ndarray]:
    """The compiled kernel on targets (B, 4, 4) from q_starts (B, N): the result rows (B, N + N_OUT) and the traces.

    On several threads when the batch is worth it and numba has them (:func:`_parallel`); every target gets what it
    gets alone.
    """
    packed = builds.packed_for(dh, options.task)
    arm = packed.arrays
    opts = builds.pack_options(options)
    shift = packed.shift(seed_of(options))
    B, n = q_starts.shape
    flat = np.ascontiguousarray(np.asarray(targets, dtype=float).reshape(B, 16))
    q_starts = np.ascontiguousarray(q_starts, dtype=float)
    traces, outs = _buffers(options, n, B)
    fn = COMPILED.solve_targets

    def solve(a: int, b: int) -> None:
        _call(fn, (flat[a:b], q_starts[a:b], arm, opts, shift, traces[a:b], outs[a:b]), quiet)

    threads = min(numba.get_num_threads(), B // (PARALLEL_MIN_TARGETS // 2)) if B >= PARALLEL_MIN_TARGETS else 1
    if threads < 2:
        for a in range(0, B, SERIAL_PIECE):
            solve(a, min(a + SERIAL_PIECE, B))
        return outs, traces
    first = 0 if fn.__name__ in _LOADED else 1  # the first call compiles or loads, once, in this thread
    if first:
        solve(0, 1)
    _parallel(lambda a, b: solve(first + a, first + b), B - first, threads)
    return outs, traces


def solve_one(dh: DHTable, target: np.ndarray, start: np.ndarray, options: IKOptions) -> IKResult:
    """One target (4, 4) from start (N,) (checked inputs), compiled: :func:`run` of one target, without its slicing."""
    packed = builds.packed_for(dh, options.task)
    n = packed.n
    traces, outs = _buffers(options, n, 1)
    _call(COMPILED.solve_targets, (np.ascontiguousarray(target, dtype=float).reshape(1, 16),
                                   np.ascontiguousarray(start, dtype=float).reshape(1, n), packed.arrays,
                                   builds.pack_options(options), packed.shift(seed_of(options)), traces, outs))
    return builds.result_from_row(outs[0], n, options, traces[0])


def solve_many(dh: DHTable, targets: np.ndarray, starts: np.ndarray, options: IKOptions) -> list[IKResult]:
    """Targets (B, 4, 4) from starts (B, N) (checked inputs), compiled; every target gets what it gets alone."""
    outs, traces = run(dh, targets, starts, options)
    n = dh.n_joints
    if options.trace:
        return [builds.result_from_row(outs[b], n, options, traces[b]) for b in range(outs.shape[0])]
    Q = outs[:, :n].copy()  # each result's q is a row of it
    # Whole columns to Python objects at once (the per-target Python work was ~15 % of a batch on a 6-joint arm).
    its = outs[:, n].astype(np.int64).tolist()
    atts = outs[:, n + 1].astype(np.int64).tolist()
    convs = (outs[:, n + 2] != 0.0).tolist()
    pos, rot, omega, lam = (outs[:, n + k].tolist() for k in (3, 4, 5, 6))
    method = options.method
    return [IKResult(c, q, it, att, p, r, w, method, None, "" if c else failure_message(options, att, p, r), la)
            for c, q, it, att, p, r, w, la in zip(convs, Q, its, atts, pos, rot, omega, lam)]


def warm_up(quiet: bool = True) -> float:
    """Compile (or load from numba's cache) both entry points now, on a tiny 2-joint arm; returns the seconds it took."""
    t0 = time.perf_counter()
    eye = np.eye(4)
    dh = DHTable(name="warm-up", prismatic=np.array([False, True]), theta=np.zeros(2), d=np.array([0.1, 0.0]),
                 a=np.array([0.2, 0.0]), alpha=np.array([0.0, 0.5]), base=eye, tool=eye,
                 limits=np.array([[-np.inf, np.inf], [-0.5, 0.5]]))
    small = IKOptions(restarts=1, max_iter=2)
    run(dh, np.repeat(eye[None], PARALLEL_MIN_TARGETS, axis=0), np.zeros((PARALLEL_MIN_TARGETS, 2)), small, quiet)
    run(dh, eye[None], np.zeros((1, 2)), small, quiet)
    return time.perf_counter() - t0
