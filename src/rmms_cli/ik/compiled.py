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

Speed, with numba's public options only
---------------------------------------
numba counts references to every array a compiled function is given (an
atomic increment on entry and a decrement on exit); the kernel passes its
arrays down a deep tree of small functions, and those counts cost 20-40 % of a
solve. Two things remove most of them:

* every kernel function is compiled with ``forceinline=True`` (but the rare
  paths of :data:`NOT_INLINED`), so that the kernel is one function under
  :data:`ENTRY`, where numba's reference-count pruning sees an increment and its
  decrement together and drops the pair;
* the arrays that come from Python (targets, starts, the arm's tables, the
  shift, the result rows and traces) reach the kernel as views made by
  ``numba.carray`` over their memory (:func:`borrow`), which numba does not
  count references of. They are the caller's: :func:`run` holds them for the
  whole call, and the kernel writes into the outputs and returns nothing.

The work buffers that the kernel allocates (``new_floats``, ``new_matrix``)
are numba arrays as usual, freed when a target is done (numba's allocation
counters, ``NUMBA_NRT_STATS``, balance: tests/ik/test_compiled.py).

The on-disk cache
-----------------
numba keys its cache of a function on that function's own source file; the
kernel spans several files, and the constants of :mod:`rmms_cli.ik.options`
are frozen into the machine code. So the cache lives in a directory of its
own, :data:`CACHE_DIR`, named by :data:`FINGERPRINT` (a hash of all those
sources, of numba's version and of Python's): editing any of them names
another directory, and the next solve compiles. The directory is inside the
one a user gave numba (``NUMBA_CACHE_DIR``, i.e. ``numba.config.CACHE_DIR``),
else inside the user's cache directory (``~/.cache/rmms_cli`` on Linux);
``numba.config.CACHE_DIR`` points at it while :data:`ENTRY` is made (numba
reads it then) and is set back afterwards.
"""

from __future__ import annotations

import concurrent.futures
import hashlib
import inspect
import itertools
import os
import sys
import tempfile
import threading
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numba
import numpy as np
from numba import types
from numba.extending import intrinsic

from rmms_cli.dh.table import DHTable
from rmms_cli.errors import exception_line as _why
from rmms_cli.ik import builds, kernel, kernel_linalg
from rmms_cli.ik import options as options_module
from rmms_cli.ik.options import IKOptions, IKResult, failure_message, seed_of
from rmms_cli.kinematics import fk


class Unavailable(RuntimeError):
    """The compiled kernel could not be compiled or loaded from numba's cache; the message says why, in one line."""


def _fingerprint() -> str:
    digest = hashlib.sha256()
    for module in (kernel, kernel_linalg, fk, options_module, builds, sys.modules[__name__]):  # this one: the flags
        digest.update(inspect.getsource(module).encode())
    digest.update(f"numba {numba.__version__} {sys.implementation.cache_tag}{getattr(sys, 'abiflags', '')}".encode())
    return digest.hexdigest()[:16]


#: Hash of every source the compiled code depends on, of numba's version and of Python's (names :data:`CACHE_DIR`).
FINGERPRINT = _fingerprint()


def _user_cache_home() -> Path:
    """The platform's cache directory of the user: %LOCALAPPDATA%, ~/Library/Caches, $XDG_CACHE_HOME or ~/.cache."""
    if sys.platform == "win32":
        local = os.environ.get("LOCALAPPDATA")
        return Path(local) if local else Path.home() / "AppData" / "Local"
    if sys.platform == "darwin":
        return Path.home() / "Library" / "Caches"
    xdg = os.environ.get("XDG_CACHE_HOME", "")
    return Path(xdg) if os.path.isabs(xdg) else Path.home() / ".cache"


def cache_dir(fingerprint: str, parent: str = "") -> Path:
    """The directory of numba's cache of the kernel of a fingerprint.

    Parameters
    ----------
    fingerprint
        :data:`FINGERPRINT` (or another, to ask where it would be).
    parent
        The user's ``NUMBA_CACHE_DIR`` (``numba.config.CACHE_DIR``); empty: the user's cache directory + ``rmms_cli``.

    Returns
    -------
    Path
        ``<parent>/rmms-ik-<fingerprint>``.
    """
    root = Path(parent) if parent else _user_cache_home() / "rmms_cli"
    return root / f"rmms-ik-{fingerprint}"


_numba_config: Any = numba.config  # its settings are made at run time, from the environment (no static types)
#: Where numba keeps the compiled kernel (see the module docstring).
CACHE_DIR = cache_dir(FINGERPRINT, _numba_config.CACHE_DIR)


def _cache_problem(path: Path) -> str | None:
    """None if numba can keep its cache in path (made if missing), else why not (one line)."""
    try:
        path.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()  # numba's own test of a cache directory
    except OSError as exc:
        return _why(exc)
    return None


_CACHE_PROBLEM = _cache_problem(CACHE_DIR)


#: Kernel functions that stay functions of their own: the rare paths (the SVD fallback of an ill-conditioned J, the
#: trace writer). Inlined at each of their call sites they made the compile ~40 % longer, for no speed.
NOT_INLINED = frozenset({"svd_of", "jacobi_svd", "record"})


def _kernel_njit(name: str, fn: Callable) -> Callable:
    """A kernel function, compiled to be inlined into its callers unless it is in :data:`NOT_INLINED` (every flag
    explicit: numba gives a callee the flags of its first caller for those it leaves unset)."""
    return numba.njit(nogil=True, forceinline=name not in NOT_INLINED, cache=False)(fn)


def _new_floats(n):  # noqa: ANN001, ANN202 - compiled by numba, typed by its arguments
    return np.zeros(n)


def _new_matrix(rows, cols):  # noqa: ANN001, ANN202 - compiled by numba, typed by its arguments
    return np.zeros((rows, cols))


#: The kernel compiled: every function of builds.KERNEL by name, as numba dispatchers.
COMPILED = builds.build(
    decorate=_kernel_njit,
    extra={"new_floats": _kernel_njit("new_floats", _new_floats), "new_matrix": _kernel_njit("new_matrix", _new_matrix)},
)
_solve_targets = COMPILED.solve_targets


@intrinsic
def _pointer(typingctx, address, like):  # noqa: ANN001, ANN202 - numba's signature of an intrinsic
    """The integer ``address`` as a pointer to elements of the array type of ``like`` (numba.extending.intrinsic,
    as in numba's own example of one)."""
    if not (isinstance(address, types.Integer) and isinstance(like, types.Array) and like.layout == "C"):
        return None  # numba: no implementation for these types (a borrowed view is of a C-contiguous array only)
    signature = types.CPointer(like.dtype)(address, like)

    def codegen(context, builder, sig, args):  # noqa: ANN001, ANN202 - numba's codegen hook
        return builder.inttoptr(args[0], context.get_value_type(sig.return_type))

    return signature, codegen


@numba.njit(nogil=True, forceinline=True, cache=False)
def borrow(a):  # noqa: ANN001, ANN201 - compiled by numba, typed by its arguments
    """A view of the C-contiguous array ``a`` that numba does not count references of: ``numba.carray`` over its
    memory. ``a`` must outlive the view (the kernel's inputs and outputs: the caller holds them)."""
    return numba.carray(_pointer(a.ctypes.data, a), a.shape)


def _entry(targets, q0s, arm, opts, shift, traces, outs):  # noqa: ANN001, ANN202 - compiled by numba, typed by its arguments
    """:func:`rmms_cli.ik.kernel.solve_targets` on borrowed views (:func:`borrow`) of the arrays from Python."""
    n, m, modified, euler, scale, joints, limits, starts, base, tool, rows, nudge = arm  # kernel.ARM_FIELDS
    view = (n, m, modified, euler, scale, borrow(joints), borrow(limits), borrow(starts), base, tool, borrow(rows),
            nudge)
    _solve_targets(borrow(targets), borrow(q0s), view, opts, borrow(shift), borrow(traces), borrow(outs))


def _entry_point() -> Callable:
    """:func:`_entry` compiled, with numba's cache in :data:`CACHE_DIR` (without a cache if it cannot be written)."""
    if _CACHE_PROBLEM is not None:
        return numba.njit(nogil=True, forceinline=False, cache=False)(_entry)
    users = _numba_config.CACHE_DIR
    _numba_config.CACHE_DIR = str(CACHE_DIR)  # read when the dispatcher is made (its cache locator)
    try:
        return numba.njit(nogil=True, forceinline=False, cache=True)(_entry)
    finally:
        _numba_config.CACHE_DIR = users


#: The compiled entry point: ``ENTRY(targets (B, 16), q0s (B, N), arm, opts, shift (N,), traces, outs)``.
ENTRY = _entry_point()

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
_LOADED = threading.Event()  # ENTRY compiled or loaded in this process
_LOAD_LOCK = threading.Lock()
#: Said on stderr before the first compile of a process (once); None keeps quiet.
NOTICE = "compiling the IK kernel with numba (once per installation, about a minute; `rmms ik --warm-up` does it ahead)"


def is_cached() -> bool:
    """Whether numba's cache holds the compiled entry point (the next solve loads it, in about a second): whether
    :data:`CACHE_DIR` holds an index file of numba's (``*.nbi``)."""
    return _CACHE_PROBLEM is None and any(CACHE_DIR.rglob("*.nbi"))


def _first_call(args: tuple, quiet: bool) -> None:
    """ENTRY(*args) for the first time in this process: numba compiles it, or loads it from its cache.

    Raises
    ------
    Unavailable
        If numba fails to compile or load it (any exception of numba's, said in one line).
    """
    cached = is_cached()
    if not quiet and NOTICE and not cached:
        print(f"rmms: {NOTICE}", file=sys.stderr, flush=True)
    with warnings.catch_warnings(record=True) as seen:  # numba's warnings while compiling: one line below if it matters
        warnings.simplefilter("always")
        try:
            ENTRY(*args)
        except Exception as exc:  # numba's compile or cache error, of any type: rmms_cli.ik says it and uses numpy
            raise Unavailable(_why(exc)) from exc
    if cached:
        return
    if _CACHE_PROBLEM is not None:
        why = _CACHE_PROBLEM
    elif not is_cached():
        message = seen[0].message if seen else None
        why = _why(message) if isinstance(message, Warning) else "numba wrote no index file"
    else:
        return
    print(f"note: numba could not keep the compiled IK kernel in {CACHE_DIR} ({why}); it is compiled again in every "
          "process (NUMBA_CACHE_DIR names another place)", file=sys.stderr, flush=True)


def _call(args: tuple, quiet: bool = False) -> None:
    """ENTRY(*args); the first call of the process compiles or loads it (:func:`_first_call`), once."""
    if not _LOADED.is_set():
        with _LOAD_LOCK:
            if not _LOADED.is_set():
                _first_call(args, quiet)
                _LOADED.set()
                return
    ENTRY(*args)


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

    def solve(a: int, b: int) -> None:
        _call((flat[a:b], q_starts[a:b], arm, opts, shift, traces[a:b], outs[a:b]), quiet)

    threads = min(numba.get_num_threads(), B // (PARALLEL_MIN_TARGETS // 2)) if B >= PARALLEL_MIN_TARGETS else 1
    if threads < 2:
        for a in range(0, B, SERIAL_PIECE):
            solve(a, min(a + SERIAL_PIECE, B))
        return outs, traces
    first = 0 if _LOADED.is_set() else 1  # the first call compiles or loads, once, in this thread
    if first:
        solve(0, 1)
    _parallel(lambda a, b: solve(first + a, first + b), B - first, threads)
    return outs, traces


def solve_one(dh: DHTable, target: np.ndarray, start: np.ndarray, options: IKOptions) -> IKResult:
    """One target (4, 4) from start (N,) (checked inputs), compiled: :func:`run` of one target, without its slicing."""
    packed = builds.packed_for(dh, options.task)
    n = packed.n
    traces, outs = _buffers(options, n, 1) if options.trace else (_NO_TRACE, np.zeros((1, n + kernel.N_OUT)))
    _call((np.ascontiguousarray(target, dtype=float).reshape(1, 16), np.ascontiguousarray(start, dtype=float).reshape(1, n),
           packed.arrays, builds.pack_options(options), packed.shift(seed_of(options)), traces, outs))
    if options.trace:
        return builds.result_from_row(outs[0], n, options, traces[0])
    it, att, conv, pos, rot, omega, lam, _ = outs[0, n:].tolist()
    return _result(conv != 0.0, outs[0, :n].copy(), int(it), int(att), pos, rot, omega, lam, options)


_NO_TRACE = np.zeros((1, 0))  # the traces of one target without trace=True: no room (the kernel writes nothing)


def _result(converged: bool, q: np.ndarray, iterations: int, restarts_used: int, pos: float, rot: float, omega: float,
            lam: float, options: IKOptions) -> IKResult:
    """The IKResult of a result row without a trace (:data:`rmms_cli.ik.kernel.OUT_COLUMNS`; a few µs less than
    builds.result_from_row, which counts in a one-target solve)."""
    message = "" if converged else failure_message(options, restarts_used, pos, rot)
    return IKResult(converged, q, iterations, restarts_used, pos, rot, omega, options.method, None, message, lam)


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
    return [_result(c, q, it, att, p, r, w, la, options) for c, q, it, att, p, r, w, la in zip(convs, Q, its, atts, pos, rot, omega, lam)]


def warm_up(quiet: bool = True) -> float:
    """Compile (or load from numba's cache) the entry point now, and run a tiny 2-joint arm on one thread and on
    several; returns the seconds it took."""
    t0 = time.perf_counter()
    eye = np.eye(4)
    dh = DHTable(name="warm-up", prismatic=np.array([False, True]), theta=np.zeros(2), d=np.array([0.1, 0.0]),
                 a=np.array([0.2, 0.0]), alpha=np.array([0.0, 0.5]), base=eye, tool=eye,
                 limits=np.array([[-np.inf, np.inf], [-0.5, 0.5]]))
    small = IKOptions(restarts=1, max_iter=2)
    run(dh, np.repeat(eye[None], PARALLEL_MIN_TARGETS, axis=0), np.zeros((PARALLEL_MIN_TARGETS, 2)), small, quiet)
    run(dh, eye[None], np.zeros((1, 2)), small, quiet)
    return time.perf_counter() - t0
