"""The compiled tracking loop (the ``fast`` extra): :mod:`rmms_cli.ik.kernel_track` and the IK kernel under ``numba.njit``.

This module imports numba; :class:`rmms_cli.ik.tracking.Tracker` imports it
when its loop is ``"auto"`` or ``"numba"`` and numba can be used (its default,
``"numpy"``, does not; ``rmms track`` asks for ``"auto"``). There is no algorithm here: the functions of
:data:`rmms_cli.ik.builds.TRACK_KERNEL` (the IK kernel and the tracking loop
written in its subset) are copied with their code objects and compiled as the
IK kernel is (:mod:`rmms_cli.ik.compiled`: every function inlined but the rare
paths, the arrays from Python borrowed as views numba does not count
references of), under one entry point of their own, :data:`ENTRY`: a block
of sub-steps per call.

Its on-disk cache is a directory of its own (:data:`CACHE_DIR`), named by
:data:`FINGERPRINT`: the IK kernel's fingerprint and the sources of the loop,
so that editing either compiles again, and a new loop leaves the cache of the
IK kernel alone.
"""

from __future__ import annotations

import hashlib
import inspect
import sys
import threading
import warnings
from collections.abc import Callable
from typing import TYPE_CHECKING

import numba
import numpy as np

from rmms_cli.dh.table import DHTable
from rmms_cli.errors import RmmsInputError
from rmms_cli.errors import exception_line as _why
from rmms_cli.ik import builds, compiled, kernel_track
from rmms_cli.ik.kernel_track import N_ROW

if TYPE_CHECKING:  # tracking imports this module (when it runs the compiled loop), not the other way round
    from rmms_cli.ik.tracking import TrackOptions


def _fingerprint() -> str:
    digest = hashlib.sha256(compiled.FINGERPRINT.encode())
    for module in (kernel_track, sys.modules[__name__]):
        digest.update(inspect.getsource(module).encode())
    return digest.hexdigest()[:16]


#: The IK kernel's fingerprint and the sources of the loop (names :data:`CACHE_DIR`).
FINGERPRINT = _fingerprint()
#: Where numba keeps the compiled loop.
CACHE_DIR = compiled.cache_dir(FINGERPRINT, compiled._numba_config.CACHE_DIR)
_CACHE_PROBLEM = compiled._cache_problem(CACHE_DIR)

#: The kernel and the loop compiled: every function of builds.TRACK_KERNEL by name, as numba dispatchers.
TRACK = builds.build(
    decorate=compiled._kernel_njit,
    extra={"new_floats": compiled._kernel_njit("new_floats", compiled._new_floats),
           "new_matrix": compiled._kernel_njit("new_matrix", compiled._new_matrix)},
    modules=builds.TRACK_KERNEL,
)
_track_block = TRACK.track_block
_borrow = compiled.borrow


def _entry(targets, at_waypoint, q_prev, omega_prev, arm, topts, bound, rows):  # noqa: ANN001, ANN202 - compiled by numba
    """:func:`rmms_cli.ik.kernel_track.track_block` on borrowed views of the arrays from Python, ``euler`` False."""
    n, m, modified, _, scale, joints, limits, starts, base, tool, task, nudge = arm  # kernel.ARM_FIELDS
    view = (n, m, modified, False, scale, _borrow(joints), _borrow(limits), _borrow(starts), base, tool, _borrow(task),
            nudge)
    return _track_block(_borrow(targets), _borrow(at_waypoint), _borrow(q_prev), omega_prev, view, topts,
                        _borrow(bound), _borrow(rows))


def _entry_point() -> Callable:
    """:func:`_entry` compiled, with numba's cache in :data:`CACHE_DIR` (without a cache if it cannot be written)."""
    if _CACHE_PROBLEM is not None:
        return numba.njit(nogil=True, forceinline=False, cache=False)(_entry)
    users = compiled._numba_config.CACHE_DIR
    compiled._numba_config.CACHE_DIR = str(CACHE_DIR)  # read when the dispatcher is made (its cache locator)
    try:
        return numba.njit(nogil=True, forceinline=False, cache=True)(_entry)
    finally:
        compiled._numba_config.CACHE_DIR = users


#: The compiled entry point: ``ENTRY(targets (B, 16), at_waypoint (B,), q_prev (N,), omega_prev, arm, topts,
#: bound (N,), rows (B, N + N_ROW)) -> (rows counted, stop)``.
ENTRY = _entry_point()
#: Said on stderr before the first compile of a process (once, when it is not in numba's cache); None keeps quiet.
NOTICE = "compiling the tracking loop with numba (once per installation, about a minute)"
_LOADED = threading.Event()
_LOAD_LOCK = threading.Lock()


def is_cached() -> bool:
    """Whether numba's cache holds the compiled loop (an index file of numba's, ``*.nbi``, in :data:`CACHE_DIR`)."""
    return _CACHE_PROBLEM is None and any(CACHE_DIR.rglob("*.nbi"))


def cache_problem() -> str | None:
    """None when numba can keep the compiled loop in :data:`CACHE_DIR`, else why not (one line): then every process
    would compile it again (about a minute of CPU), and ``loop="auto"`` runs the numpy loop instead."""
    return _CACHE_PROBLEM


def warm_up(options: TrackOptions) -> float:
    """Compile the loop now (or load it from numba's cache) on a 2-joint arm with ``options`` (any: the compiled code
    does not depend on them), as :meth:`Runner.usable` does on the first run of a process; the seconds it took.

    Raises
    ------
    RmmsInputError
        If numba cannot compile or load it (the message says why).
    """
    import time

    t0 = time.perf_counter()
    eye = np.eye(4)
    dh = DHTable(name="warm-up", prismatic=np.array([False, True]), theta=np.zeros(2), d=np.array([0.1, 0.0]),
                 a=np.array([0.2, 0.0]), alpha=np.array([0.0, 0.5]), base=eye, tool=eye,
                 limits=np.array([[-np.inf, np.inf], [-0.5, 0.5]]))
    Runner(dh, options, "none", np.full(2, 0.2), True).usable()
    return time.perf_counter() - t0


class Runner:
    """The compiled loop for one arm and its settings: :meth:`block` is the compiled
    :meth:`rmms_cli.ik.tracking.Tracker.numpy_block`."""

    def __init__(self, dh: DHTable, options: TrackOptions, objective: str, bound: np.ndarray, strict: bool):
        self.n = dh.n_joints
        self.arm = builds.packed_for(dh, options.ik.task).arrays
        self.topts = builds.pack_track_options(options, objective)
        self.bound = np.ascontiguousarray(bound, dtype=float)
        self.strict = strict

    def usable(self) -> bool:
        """Compile (or load) the loop now, on an empty block: False (said once on stderr) if numba cannot.

        Raises
        ------
        RmmsInputError
            If the caller insists on numba (``loop="numba"``, ``RMMS_IK_BACKEND=numba``) and it cannot be used.
        """
        if _LOADED.is_set():
            return True
        with _LOAD_LOCK:
            if _LOADED.is_set():
                return True
            if NOTICE and not is_cached():
                print(f"rmms: {NOTICE}", file=sys.stderr, flush=True)
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")  # numba's warnings while compiling (a cache it cannot write)
                    self.block(np.zeros((0, 4, 4)), np.zeros(0, dtype=bool), np.zeros(self.n), float("nan"))
            except Exception as exc:  # numba's compile or cache error, of any type: the numpy loop takes over
                if self.strict:
                    raise RmmsInputError(f"the compiled tracking loop is not available ({_why(exc)})", source="loop") from exc
                print(f"note: the compiled tracking loop is not available ({_why(exc)}); using numpy", file=sys.stderr, flush=True)
                return False
            _LOADED.set()
        return True

    def block(self, targets: np.ndarray, at_waypoint: np.ndarray, q_prev: np.ndarray, omega_prev: float,
              ) -> tuple[np.ndarray, int, int]:
        """The compiled :meth:`rmms_cli.ik.tracking.Tracker.numpy_block`: targets (B, 4, 4), whether each is a
        waypoint (B,), from q_prev (N,) with the ω history; returns (rows (B, N + N_ROW), rows counted, stop)."""
        B = targets.shape[0]
        rows = np.zeros((B, self.n + N_ROW))
        count, stop = ENTRY(np.ascontiguousarray(targets, dtype=float).reshape(B, 16),
                            np.ascontiguousarray(at_waypoint, dtype=float), np.ascontiguousarray(q_prev, dtype=float),
                            float(omega_prev), self.arm, self.topts, self.bound, rows)
        return rows, int(count), int(stop)
