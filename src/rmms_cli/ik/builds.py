"""Builds of the kernel (its functions bound to one another) and the packing of its inputs and outputs.

The kernel (:mod:`rmms_cli.ik.kernel`, :mod:`rmms_cli.ik.kernel_linalg` and the
DH column step :func:`rmms_cli.kinematics.fk.column_step`) is a set of plain
functions that call each other by name. A *build* copies every one of them
into one namespace, where those names resolve to the build's own versions:

* :data:`PLAIN` (the default install): the copies run in CPython on lists and
  floats, with :data:`rmms_cli.ik.lapack.TWINS` in place of the kernel's
  direction, free-column direction and ω (one LAPACK call each);
* :data:`REFERENCE`: the kernel exactly as written, its own linear algebra
  included, in plain Python (slow; for the tests, which need no numba for it);
* the compiled build of :mod:`rmms_cli.ik.compiled`: every copy decorated with
  ``numba.njit(cache=True)``, arrays instead of lists.

The copies share the code objects of the originals (``types.FunctionType``),
so there is one source: a build changes only what the names refer to.
"""

from __future__ import annotations

import builtins
import math
import types
import weakref
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, cast

import numpy as np

from rmms_cli.dh.table import MAX_DERIVED, DHTable
from rmms_cli.ik import kernel, kernel_linalg, kernel_track, lapack
from rmms_cli.ik.options import (
    TRACE_MAX_ROWS,
    IKOptions,
    IKResult,
    failure_message,
    seed_of,
)
from rmms_cli.ik.starts import task_singularity
from rmms_cli.ik.steps import halton_layout, restart_shift, restart_window, singular_nudge
from rmms_cli.kinematics import fk
from rmms_cli.kinematics.jacobian import euler_task, task_rows

if TYPE_CHECKING:  # tracking imports this module
    from rmms_cli.ik.tracking import TrackOptions

#: (module, function names) of the kernel, callees first.
KERNEL = ((fk, ("column_step",)), (kernel_linalg, kernel_linalg.FUNCTIONS), (kernel, kernel.FUNCTIONS))


def _copy(fn: types.FunctionType, namespace: dict) -> types.FunctionType:
    """fn with ``namespace`` as its globals (same code object, defaults and docstring)."""
    new = types.FunctionType(fn.__code__, namespace, fn.__name__, fn.__defaults__, fn.__closure__)
    new.__qualname__ = fn.__qualname__
    new.__doc__ = fn.__doc__
    new.__module__ = fn.__module__
    new.__kwdefaults__ = fn.__kwdefaults__
    return new


def build(replace: Mapping[str, Callable] | None = None, decorate: Callable[[str, Callable], Callable] | None = None,
          extra: Mapping[str, object] | None = None, modules: tuple = KERNEL) -> types.SimpleNamespace:
    """A build of the kernel.

    Parameters
    ----------
    replace
        Functions that take the place of kernel functions of the same name (not copied, not decorated).
    decorate
        ``decorate(name, copy)`` -> what the name refers to (e.g. ``numba.njit``); None keeps the copies.
    extra
        More globals (e.g. ``prange``, ``new_floats`` of the compiled build).
    modules
        (module, function names) pairs, callees first: :data:`KERNEL`, or KERNEL and more functions written in the
        kernel's subset that call its functions (the tracking loop, :mod:`rmms_cli.ik.kernel_track`).

    Returns
    -------
    SimpleNamespace
        Every kernel function by name, as the build binds it.
    """
    namespace: dict = {"__builtins__": builtins, "__name__": kernel.__name__}
    for module, _ in modules[1:]:
        namespace.update({k: v for k, v in vars(module).items() if not k.startswith("__")})
    replace = dict(replace or {})
    namespace.update(extra or {})
    functions = {}
    for module, names in modules:
        for name in names:
            if name in replace or name in (extra or {}):
                continue
            fn = _copy(getattr(module, name), namespace)
            functions[name] = decorate(name, fn) if decorate is not None else fn
    namespace.update(functions)
    namespace.update(replace)
    return types.SimpleNamespace(**{name: namespace[name] for _, names in modules for name in names})


#: The plain-Python build: lists and floats, the LAPACK twins for the small linear algebra.
PLAIN = build(replace=lapack.TWINS)
#: The kernel as written, its own linear algebra included, in plain Python (for the tests).
REFERENCE = build()
#: The kernel and the tracking loop written in its subset (:mod:`rmms_cli.ik.kernel_track`), callees first.
TRACK_KERNEL = KERNEL + ((kernel_track, kernel_track.FUNCTIONS),)
#: The tracking loop on the kernel as written, in plain Python (for the tests; compiled: :mod:`rmms_cli.ik.compiled_track`).
TRACK_REFERENCE = build(modules=TRACK_KERNEL)


# --------------------------------------------------------------------------- the kernel's inputs


def _columns(T: np.ndarray) -> tuple[float, ...]:
    """Rows 0-2 of a 4x4 pose, column-major (x0 x1 x2 y0 y1 y2 z0 z1 z2 p0 p1 p2)."""
    return tuple(float(v) for v in np.asarray(T, dtype=float)[:3, :4].T.ravel())


def pack_arm(dh: DHTable, rows: np.ndarray, arrays: bool) -> tuple:
    """The kernel's ``arm`` tuple (:data:`rmms_cli.ik.kernel.ARM_FIELDS`) of a table and task rows.

    ``arrays``: numpy arrays (the compiled build), else lists of tuples of Python numbers (the plain ones).
    """
    n = dh.n_joints
    rows = np.asarray(rows, dtype=np.int64)
    scale = float(dh.length_scale())
    col = np.where(dh.prismatic, scale, 1.0)
    lo, hi = dh.limits[:, 0], dh.limits[:, 1]
    rlo, rhi = restart_window(dh.limits)
    hbase, hoff = halton_layout(n)
    prism = dh.prismatic.astype(float)
    joints = np.stack([dh.theta, dh.d, dh.a, np.cos(dh.alpha), np.sin(dh.alpha), prism], axis=1)
    limits = np.stack([lo, hi, prism, (np.isfinite(lo) & np.isfinite(hi)).astype(float), col, singular_nudge(n) * col],
                      axis=1)
    starts = np.stack([rlo, rhi, np.asarray(hbase, dtype=float), np.asarray(hoff, dtype=float)], axis=1)
    base = _columns(dh.base)
    tool = tuple(float(v) for v in np.asarray(dh.tool, dtype=float)[:3, :4].ravel())
    head = (n, int(rows.size), dh.convention == "modified", euler_task(rows), scale)
    nudge = task_singularity(dh, tuple(int(r) for r in rows)) is None
    if arrays:
        tables = tuple(np.ascontiguousarray(t, dtype=float).reshape(n, -1) for t in (joints, limits, starts))
        return head + tables + (base, tool, np.ascontiguousarray(rows), nudge)
    as_lists = (
        [(th, d, a, ca, sa, bool(p)) for th, d, a, ca, sa, p in joints.tolist()],
        [(lo_, hi_, bool(p), bool(b), c, u) for lo_, hi_, p, b, c, u in limits.tolist()],
        [(a, b, int(base_), int(off)) for a, b, base_, off in starts.tolist()],
    )
    return head + as_lists + (base, tool, [int(r) for r in rows], nudge)


#: Where :func:`pack_options` keeps the packing on the options object (as ``functools.cached_property`` would).
_OPTS_KEY = "_rmms_kernel_opts"


def pack_options(options: IKOptions) -> tuple:
    """The kernel's ``opts`` tuple: (eps, max_iter, mode, fixed λ, λ0, μ, max_step, restarts).

    Made once per options object and kept in its instance ``__dict__`` (IKOptions is frozen, its fields are
    numbers and strings; :func:`dataclasses.replace` makes a new object, which packs its own).
    """
    state = getattr(options, "__dict__", None)
    if state is None:  # an options type without an instance dict: packed every time
        return _pack_options(options)
    packed = state.get(_OPTS_KEY)
    if packed is None:
        packed = state[_OPTS_KEY] = _pack_options(options)
    return packed


def _pack_options(options: IKOptions) -> tuple:
    if options.method == "pinv":
        mode, fixed = kernel_linalg.MODE_PINV, 0.0
    elif options.damping is not None:
        mode, fixed = kernel_linalg.MODE_FIXED, float(options.damping)
    else:
        mode, fixed = kernel_linalg.MODE_SR, 0.0
    max_step = math.inf if options.max_step is None else float(options.max_step)
    return (float(options.tolerance), int(options.max_iter), mode, fixed, float(options.lambda_0), float(options.mu),
            max_step, int(options.restarts))


def pack_track_options(options: TrackOptions, objective: str) -> tuple:
    """The tracking loop's ``topts`` (:data:`rmms_cli.ik.kernel_track.TOPTS_FIELDS`) of its settings and objective.

    ``objective`` is :func:`rmms_cli.ik.tracking.null_space_objective`; ``none`` or a zero gain: no null-space term.
    The null-space motion is capped at ``angle_step`` (rad | scaled length), as in the numpy loop.
    """
    eps, max_iter, mode, fixed, lambda0, mu, _, _ = pack_options(options.ik)
    if objective == "none" or options.null_gain == 0.0:
        code = kernel_track.OBJ_NONE
    else:
        code = kernel_track.OBJ_LIMITS if objective == "limits" else kernel_track.OBJ_MANIPULABILITY
    return (float(eps), int(max_iter), int(mode), float(fixed), float(lambda0), float(mu), int(code),
            float(options.null_gain), float(options.angle_step), float(options.step), float(options.angle_step),
            bool(options.follow_through))


def trace_capacity(options: IKOptions) -> int:
    """Rows of a trace buffer: every iteration of every attempt, at most :data:`TRACE_MAX_ROWS`."""
    return min(TRACE_MAX_ROWS, (int(options.restarts) + 1) * (int(options.max_iter) + 1))


def trace_width(n: int) -> int:
    return kernel.TRACE_FIXED + 2 * n


class Packed:
    """The kernel's inputs of one table and task, built once per table object (:func:`packed_for`)."""

    def __init__(self, dh: DHTable, task: str | tuple[int, ...]):
        self.n = dh.n_joints
        self.rows = task_rows(task)
        self._dh = weakref.ref(dh)  # it lives in dh.derived: no reference cycle (the table is freed when unused)
        self._lists: tuple | None = None
        self._arrays: tuple | None = None
        self._shifts: dict[int, np.ndarray] = {}

    @property
    def lists(self) -> tuple:
        if self._lists is None:
            self._lists = pack_arm(self._table(), self.rows, arrays=False)
        return self._lists

    @property
    def arrays(self) -> tuple:
        if self._arrays is None:
            self._arrays = pack_arm(self._table(), self.rows, arrays=True)
        return self._arrays

    def _table(self) -> DHTable:
        dh = self._dh()
        assert dh is not None, "a Packed outlived its table"  # it is reached through the table only
        return dh

    def shift(self, seed: int) -> np.ndarray:
        """The restart shift (N,) of a seed (:func:`rmms_cli.ik.steps.restart_shift`)."""
        hit = self._shifts.get(seed)
        if hit is None:
            if len(self._shifts) > 16:
                self._shifts.clear()
            hit = self._shifts[seed] = restart_shift(self.n, seed)
        return hit


def packed_for(dh: DHTable, task: str | Sequence[int]) -> Packed:
    """:class:`Packed` of a table and a task (name, mask or row indices), made once and kept in ``dh.derived``."""
    rows = task if isinstance(task, str) else tuple(int(r) for r in task)
    key = (Packed, rows)
    derived = dh.derived
    packed = derived.get(key)
    if packed is None:
        packed = Packed(dh, rows)
        if len(derived) < MAX_DERIVED:
            derived[key] = packed
    return cast(Packed, packed)


# --------------------------------------------------------------------------- the kernel's outputs


def trace_dicts(trace: object, rows: int, n: int) -> list[dict]:
    """The first ``rows`` rows of a flat trace buffer as dicts: the columns of
    :data:`rmms_cli.ik.kernel.TRACE_COLUMNS` (``step`` in rad / m), ``blocked``
    (the joints held at a limit, 0-based) and ``q`` (the iterate, rad / m)."""
    width = trace_width(n)
    flat = np.asarray(trace, dtype=float)[: min(rows, TRACE_MAX_ROWS) * width].reshape(-1, width)
    out = []
    kinds = ("step", "rejected", "converged")
    for row in flat.tolist():
        fixed = row[: kernel.TRACE_FIXED]
        out.append({
            "attempt": int(fixed[0]), "iteration": int(fixed[1]), "kind": kinds[int(fixed[2])], "max_error": fixed[3],
            "error_norm2": fixed[4], "manipulability": fixed[5], "lambda": fixed[6], "step": fixed[7], "alpha": fixed[8],
            "trials": int(fixed[9]), "singular": bool(fixed[10]),
            "blocked": [j for j in range(n) if row[kernel.TRACE_FIXED + j]],
            "q": row[kernel.TRACE_FIXED + n:],
        })
    return out


def result_from_row(row: object, n: int, options: IKOptions, trace: object = None) -> IKResult:
    """One :class:`IKResult` from the kernel's result row (q, then :data:`rmms_cli.ik.kernel.OUT_COLUMNS`)."""
    vals = np.asarray(row, dtype=float)
    it, att, conv, pos, rot, omega, lam, n_trace = vals[n:].tolist()
    converged = conv != 0.0
    restarts_used = int(att)
    return IKResult(
        converged=converged, q=vals[:n].copy(), iterations=int(it), restarts_used=restarts_used, position_error=pos,
        orientation_error=rot, manipulability=omega, method=options.method,
        trace=trace_dicts(trace, int(n_trace), n) if options.trace else None,
        message="" if converged else failure_message(options, restarts_used, pos, rot), last_lambda=lam,
    )


def solve_one_plain(dh: DHTable, target: np.ndarray, start: np.ndarray, options: IKOptions,
                    kernel_build: types.SimpleNamespace = PLAIN) -> IKResult:
    """One target (4, 4) from start (N,) with a plain-Python build (checked inputs)."""
    packed = packed_for(dh, options.task)
    n = packed.n
    trace = [0.0] * (trace_capacity(options) * trace_width(n)) if options.trace else []
    out = [0.0] * (n + kernel.N_OUT)
    kernel_build.solve_target(np.asarray(target, dtype=float).ravel().tolist(), np.asarray(start, dtype=float).tolist(),
                              packed.lists, pack_options(options), packed.shift(seed_of(options)).tolist(), trace, out)
    return result_from_row(out, n, options, trace)

