"""The batch job of ``rmms torque --q-file FILE``: the gravity torque of every joint vector of a file, streamed.

The input is a joint file (:mod:`rmms_cli.batch.qfile`: CSV ``q1..qN`` or JSON Lines, as for
``rmms fk --q-file``); each output line holds ``row`` (the input line number), ``input_digest`` and
the keys of ``rmms torque --json`` (:data:`TORQUE_KEYS`, SI). Output, interrupts, ``--resume``,
locking and the summary are :func:`rmms_cli.batch.runner.run_batch`'s.

Exit status: 0 every configuration within every effort limit, 3 some configuration over one
(its line has ``"ok": false``), 2 invalid input, 130 interrupted.

The torques of a chunk are one call of :meth:`rmms_cli.arm.Arm.torque` over the chunk (B, N): the
compiled (numba) gravity torque for a long file or a pipe, numpy's for a file of at most
:data:`NUMBA_MIN_BYTES` (compiling the kernel costs a few seconds in each process, more than numpy
needs for the rows of such a file).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from rmms_cli.batch.inputs import open_input
from rmms_cli.batch.outputs import ColumnLayout, Field
from rmms_cli.batch.qfile import OutsideLimits, open_joint_file
from rmms_cli.batch.runner import (
    DEFAULT_CHUNK_SIZE,
    BatchSpec,
    Chunk,
    RunStats,
    StartProgress,
    check_options,
    interrupt_reporter,
    run_batch,
)
from rmms_cli.errors import EXIT_NOT_CONVERGED, EXIT_OK
from rmms_cli.typing import FloatArray

if TYPE_CHECKING:
    from rmms_cli.process.signals import Reporter

#: Keys of one result line after ``row`` and ``input_digest``: those of ``rmms torque --json``.
TORQUE_KEYS = ("q", "tau", "effort", "load", "ok")
#: A regular joint file of at most this many bytes (~200 000 rows of 6 joints) is computed with numpy: compiling
#: the numba kernel (2-5 s per process) costs more than it saves on it (numpy ~10 µs per 6-joint row, numba ~0.5 µs).
NUMBA_MIN_BYTES = 16 << 20
#: The default gravity, m/s² in the world frame.
GRAVITY = (0.0, 0.0, -9.81)


def _units(arm: Any) -> list[str]:
    return ["N" if p else "Nm" for p in np.asarray(arm.chain.prismatic, dtype=bool)]


def torque_layout(arm: Any, csv: bool) -> ColumnLayout:
    """The output lines: row, input_digest, then :data:`TORQUE_KEYS` (SI; CSV ``q1_rad``, ``tau1_Nm``, ``effort1_Nm``, ``load1``, ok)."""
    from rmms_cli.batch.jobs import q_csv_names

    units = _units(arm)
    return ColumnLayout(
        [
            Field("q", "vector", q_csv_names(arm)),
            Field("tau", "vector", tuple(f"tau{j + 1}_{u}" for j, u in enumerate(units))),
            Field("effort", "nullable", tuple(f"effort{j + 1}_{u}" for j, u in enumerate(units))),
            Field("load", "nullable", tuple(f"load{j + 1}" for j in range(len(units)))),
            Field("ok", "bool", count="over_effort"),
        ],
        csv,
    )


def torque_columns(arm: Any, Q: FloatArray, tau: FloatArray) -> dict[str, Any]:
    """The result arrays of a chunk: q (B, N), τ (B, N), the effort limits and loads (B, N; NaN: no limit), ok (B,)."""
    effort = np.asarray(arm.effort, dtype=float)
    B = Q.shape[0]
    return {
        "q": Q,
        "tau": tau,
        "effort": np.broadcast_to(np.where(np.isfinite(effort), effort, np.nan), (B, effort.size)),
        "load": arm.load(tau),
        "ok": arm.within_effort(tau),
    }


def torque_backend(size: int | None) -> str:
    """The gravity backend of a run (:meth:`rmms_cli.arm.Arm.torque`) for an input of ``size`` bytes (None: a pipe):
    numpy up to :data:`NUMBA_MIN_BYTES`, else ``"auto"`` (numba when it is installed)."""
    return "numpy" if size is not None and size <= NUMBA_MIN_BYTES else "auto"


def _summary(stats: RunStats) -> list[str]:
    return [f"{stats.total - stats.counts.get('over_effort', 0)} of {stats.total} within every effort limit"]


def _status(stats: RunStats) -> int:
    return EXIT_NOT_CONVERGED if stats.counts.get("over_effort", 0) else EXIT_OK


def _kind(payload: Any, gravity: FloatArray) -> str:
    """The seed of the rows' digests: the payload and the gravity too, so that --resume refuses a run with others."""
    body = "none" if payload is None else repr((payload.mass, payload.com.tolist(), payload.inertia.tolist()))
    return f"torque:q:{body}:{gravity.tolist()}"


def batch_torque(
    arm: Any,
    q_file: str,
    output: str | None,
    rad: bool = False,
    *,
    payload: Any = None,
    gravity: ArrayLike = GRAVITY,
    on_error: str = "fail",
    resume: bool = False,
    chunk_size: int = DEFAULT_CHUNK_SIZE,
    progress: StartProgress | None = None,
    backend: str | None = None,
    warn: Any = None,
) -> int:
    """The gravity torque of every joint vector of a file, streaming (``rmms torque --q-file``).

    Parameters
    ----------
    arm
        The :class:`rmms_cli.arm.Arm`; every module after the first joint needs a mass.
    q_file
        A joint file (:mod:`rmms_cli.batch.qfile`): CSV ``q1..qN`` (deg, or rad with ``rad``; m) or
        JSON Lines in SI; ``-`` is standard input.
    output
        ``None``: JSON Lines on stdout; a name ending in ``.csv``: CSV; any other name: JSON Lines
        ``{"row", "input_digest", "q", "tau", "effort", "load", "ok"}`` (SI; ``null`` effort and load
        for a joint without an effort limit).
    rad, on_error, resume, chunk_size, progress
        As for :func:`rmms_cli.batch.jobs.run_ik_targets`.
    payload
        As for :meth:`rmms_cli.arm.Arm.torque` (held at the tool).
    gravity
        (3,) m/s² in the world frame.
    backend
        The gravity torque's (:meth:`rmms_cli.arm.Arm.torque`); None: numpy for a regular file of at
        most :data:`NUMBA_MIN_BYTES`, else numba when it is installed.
    warn
        ``text -> None``: where the warning about joint values outside the limits goes (default: a
        ``Warning:`` line on stderr).

    Returns
    -------
    int
        Exit status: 0 every row within every effort limit, 3 some row over one, 2 no valid row, 130 interrupted.

    Raises
    ------
    RmmsInputError
        Bad options, a module without a mass, an unreadable or malformed file, a bad row with
        ``on_error="fail"``, an output file another run holds, or one that does not match the input
        (its rows, the payload or the gravity) with ``resume``.
    """
    import sys

    from rmms_cli.arm.model import _payload_body
    from rmms_cli.batch.jobs import is_csv_name

    check_options(on_error, chunk_size, resume, output, q_file)
    body = _payload_body(payload)
    arm.torque(np.zeros(arm.n), payload=body, gravity=gravity)  # the masses, the payload and the gravity checked before the run
    g = np.asarray(gravity, dtype=float)
    outside = OutsideLimits(arm)
    with open_input(q_file) as fh:
        joints = open_joint_file(arm, q_file, fh, rad)
        chosen = backend if backend is not None else torque_backend(joints.size() if joints.where is not None else None)

        def compute(chunk: Chunk) -> dict[str, Any]:
            Q = chunk.values
            outside.check(Q, chunk.keys)
            return torque_columns(arm, Q, arm.torque(Q, payload=body, gravity=g, backend=chosen))

        spec = BatchSpec(
            source=joints.chunks(chunk_size, on_error, _kind(body, g)),
            compute=compute,
            layout=torque_layout(arm, is_csv_name(output)),
            output=output,
            input_name=q_file,
            resume=resume,
            on_error=on_error,
            tally=lambda results: {"over_effort": int(np.count_nonzero(~results["ok"]))},
            summary=_summary,
            status=_status,
            mismatch="this row's q (or the payload, or the gravity)",
            progress=progress,
            progress_total=joints.size,
        )
        code = run_batch(spec)
    line = outside.warning("torques were")
    if line is not None:
        (warn or (lambda text: print(f"Warning: {text}", file=sys.stderr)))(line)
    return code


def torque_interrupt_reporter(output: str | None) -> Reporter:
    """What ``rmms torque --q-file`` prints when a signal stops it before its run started."""
    return interrupt_reporter(BatchSpec(source=(), compute=None, layout=None, output=output, summary=_summary))  # type: ignore[arg-type]


__all__: Sequence[str] = ["NUMBA_MIN_BYTES", "TORQUE_KEYS", "batch_torque", "torque_backend", "torque_columns", "torque_interrupt_reporter",
                      "torque_layout"]
