"""The batch jobs of ``rmms ik --targets FILE`` and ``rmms fk --q-file FILE``.

Each job reads its input file chunk by chunk (:mod:`rmms_cli.batch.inputs`),
computes a chunk at a time and hands the rest (output, interrupts, resume,
summary, exit status) to :func:`rmms_cli.batch.runner.run_batch`.

Input files
-----------
* IK targets: CSV with the columns ``x,y,z,roll,pitch,yaw`` (metres, degrees;
  URDF convention ``R = Rz(yaw) Ry(pitch) Rx(roll)``) or the 16 columns
  ``m00..m33`` (a row-major 4x4 rigid transform, metres).
* FK joint vectors: CSV with the columns ``q1..qN`` (degrees for revolute joints
  unless ``rad``, metres for prismatic) or JSON Lines of ``[q1, ..., qN]`` or
  ``{"q": [...]}`` -- JSON is SI (radians, metres) like every JSON rmms writes,
  so the output of ``rmms ik --targets`` can be fed back directly.
* A column name may say its unit (``roll_rad``, ``q2_deg``, ``x_m``), and the
  other columns of rmms's own CSV output (``row``, ``converged``, ...) are
  ignored: every CSV that rmms writes is read back by the command that takes
  it (``fk`` output as ``ik --targets``, ``ik`` output as ``fk --q-file``).

Blank lines and lines starting with ``#`` are skipped; row numbers are 1-based
line numbers in the file.

Exit status of a run: 0 every row done (and, for IK, every target converged),
3 some IK target did not converge, 2 invalid input (with ``on_error="fail"``
the first bad row; with ``on_error="skip"`` only when no row at all was
valid), 130 interrupted.
"""

from __future__ import annotations

import itertools
import os
import re
import stat
import sys
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import numpy as np

from rmms_cli.batch.inputs import (  # noqa: F401  (MAX_LINE_BYTES: a name of rmms 0.1's batch module)
    MATRIX_COLUMNS,
    MAX_LINE_BYTES,
    POSE_COLUMNS,
    Column,
    CsvHeader,
    csv_row,
    data_lines,
    json_q,
    open_input,
    parse_csv_rows,
    read_csv_header,
    row_digests,
    take_lines,
)
from rmms_cli.batch.outputs import ColumnLayout, Field
from rmms_cli.batch.runner import (  # noqa: F401
    DEFAULT_CHUNK_SIZE,
    MAX_CHUNK_SIZE,
    MAX_REPORTED_BAD_ROWS,
    BatchInterrupted,
    BatchSpec,
    Chunk,
    RunStats,
    StartProgress,
    _SignalGuard,
    check_options,
    interrupt_reporter,
    run_batch,
)
from rmms_cli.errors import EXIT_NOT_CONVERGED, EXIT_OK, RmmsInputError
from rmms_cli.spatial import se3
from rmms_cli.typing import FloatArray

#: Keys of one IK result (the contract of ``solve_chunk``), in output order after ``row`` and ``input_digest``.
IK_KEYS = ("converged", "q", "iterations", "restarts_used", "position_error", "orientation_error", "manipulability", "method")
#: Keys of one ``rmms ik --targets --all`` result (every closed-form solution of a target), after ``row`` and ``input_digest``.
IK_ALL_KEYS = ("converged", "solutions", "method", "family")
#: Keys a result line of ``rmms ik --targets --payload`` adds after :data:`IK_KEYS`.
IK_EFFORT_KEYS = ("tau", "load", "within_effort")
#: Keys a result line of ``rmms ik --targets --collision`` / ``--obstacles`` adds (after :data:`IK_EFFORT_KEYS`).
IK_COLLISION_KEYS = ("collision_free",)
#: Keys a closed-form result line adds after :data:`IK_KEYS`: its branch (-1: none reached) and the Newton steps of its polish.
IK_BRANCH_KEYS = ("branch", "polished")
#: Keys of one FK result, in output order after ``row`` and ``input_digest``.
FK_KEYS = ("q", "T", "position", "rpy", "quaternion")
#: Keys of rmms's own output lines that a JSON Lines joint file may carry besides "q" (ignored).
JSONL_INPUT_EXTRA_KEYS = frozenset({"row", "input_digest", *IK_KEYS, *IK_EFFORT_KEYS, *IK_COLLISION_KEYS, *IK_BRANCH_KEYS, *FK_KEYS} - {"q"})

#: Columns of rmms's own CSV output that a reader ignores when it does not need them.
_OUTPUT_COLUMNS = r"row|input_digest|converged|iterations|restarts_used|position_error(_m)?|orientation_error(_rad)?|manipulability|method|qw|qx|qy|qz|tau\d+_(Nm|N)|load\d+|within_effort|collision_free|branch|polished"
IK_IGNORED = _IK_IGNORED = re.compile(rf"(?:{_OUTPUT_COLUMNS}|q\d+(_rad|_deg|_m)?)\Z").match
_FK_IGNORED = re.compile(rf"(?:{_OUTPUT_COLUMNS}|m[0-3][0-3]|[xyz](_m)?|(roll|pitch|yaw)(_rad|_deg)?)\Z").match

SolveChunk = Callable[[FloatArray], Sequence[Any]]


def q_csv_names(arm: Any) -> tuple[str, ...]:
    """CSV header cells of a joint vector, with units: ``q1_rad`` (revolute), ``q3_m`` (prismatic)."""
    return tuple(f"q{j + 1}_{'m' if p else 'rad'}" for j, p in enumerate(np.asarray(arm.chain.prismatic, dtype=bool)))


def tau_csv_names(arm: Any) -> tuple[str, ...]:
    """CSV header cells of the joint torques, with units: ``tau1_Nm`` (revolute), ``tau3_N`` (prismatic)."""
    return tuple(f"tau{j + 1}_{'N' if p else 'Nm'}" for j, p in enumerate(np.asarray(arm.chain.prismatic, dtype=bool)))


def ik_layout(arm: Any, csv: bool, effort: bool = False, branches: bool = False, collision: bool = False) -> ColumnLayout:
    """The output lines of ``rmms ik --targets``: row, input_digest, then :data:`IK_KEYS` (SI).

    With ``effort`` (``--payload``) also :data:`IK_EFFORT_KEYS`: ``tau`` (N·m or N, what each joint
    applies to hold the arm and its payload at q), ``load`` (|τ| / effort limit; null, or an empty CSV
    cell, for a joint without a limit) and ``within_effort`` (counted as ``over_effort`` when false).
    With ``collision`` (``--collision``, ``--obstacles``) also ``collision_free`` at the reported q (counted
    as ``in_collision`` when false).
    """
    fields = [
        Field("converged", "bool", count="not_converged"),
        Field("q", "vector", q_csv_names(arm)),
        Field("iterations", "int"),
        Field("restarts_used", "int"),
        Field("position_error", "float", ("position_error_m",)),
        Field("orientation_error", "float", ("orientation_error_rad",)),
        Field("manipulability", "float"),
        Field("method", "str"),
    ]
    if effort:
        fields += [
            Field("tau", "vector", tau_csv_names(arm)),
            Field("load", "nullable", tuple(f"load{j + 1}" for j in range(arm.n))),
            Field("within_effort", "bool", count="over_effort"),
        ]
    if collision:
        fields.append(Field("collision_free", "bool", count="in_collision"))
    if branches:  # the closed form: IK_BRANCH_KEYS
        fields += [Field("branch", "int"), Field("polished", "int")]
    return ColumnLayout(fields, csv)


def ik_all_layout() -> ColumnLayout:
    """The output lines of ``rmms ik --targets --all`` (JSON Lines only): row, input_digest, then :data:`IK_ALL_KEYS`.

    ``solutions`` is a list of ``{"q", "position_error", "orientation_error", "in_limits"}`` (SI),
    closest to ``--q0`` first; ``family`` the closed form's family name.
    """
    return ColumnLayout(
        [
            Field("converged", "bool", count="not_converged"),
            Field("solutions", "json"),
            Field("method", "str"),
            Field("family", "json"),
        ],
        False,
    )


def fk_layout(arm: Any, csv: bool) -> ColumnLayout:
    """The output lines of ``rmms fk --q-file``: row, input_digest, then :data:`FK_KEYS` (SI)."""
    return ColumnLayout(
        [
            Field("q", "vector", q_csv_names(arm)),
            Field("T", "matrix", MATRIX_COLUMNS),
            Field("position", "vector", ("x_m", "y_m", "z_m")),
            Field("rpy", "vector", ("roll_rad", "pitch_rad", "yaw_rad")),
            Field("quaternion", "vector", ("qw", "qx", "qy", "qz")),
        ],
        csv,
    )


def is_csv_name(output: str | None) -> bool:
    """Whether ``-o output`` is a CSV file (by its name); stdout and other names are JSON Lines."""
    return output is not None and output.lower().endswith(".csv")


# ----------------------------------------------------------------------------------------------
# Reading a file chunk by chunk


def file_chunks(
    lines: Iterator[tuple[int, str]],
    chunk_size: int,
    on_error: str,
    parse: Callable[[list[tuple[int, str]]], tuple[list[int], FloatArray, list[tuple[int, RmmsInputError]]]],
    finish: Callable[[FloatArray, list[int]], tuple[FloatArray, list[str], list[tuple[int, RmmsInputError]]]],
    where: Callable[[], int] | None = None,
) -> Iterator[Chunk]:
    """Chunks of the rows of a file.

    ``parse(items) -> (rows, values, bad)`` reads a chunk of lines (SI values);
    ``finish(values, rows) -> (values, digests, bad)`` checks them (it may drop
    rows, returned as bad) and computes their digests. With ``on_error="fail"``
    a chunk ends at its first bad row (the run stops there). ``where()``: how far
    the reading is (bytes, :func:`progress_of`), each chunk's :attr:`Chunk.position`;
    None: the chunk's last line number.
    """
    while True:
        items = take_lines(lines, chunk_size)
        if not items:
            return
        rows, V, bad = parse(items)
        if bad and on_error == "fail":
            first = bad[0][0]
            keep = [k for k, r in enumerate(rows) if r < first]
            rows, V, bad = [rows[k] for k in keep], V[keep], bad[:1]
        V, digests, more_bad = finish(V, rows)
        if more_bad:
            dropped = {r for r, _ in more_bad}
            rows = [r for r in rows if r not in dropped]
            bad = sorted(bad + more_bad, key=lambda t: t[0])
        yield Chunk(rows, digests, V, bad, where() if where is not None else items[-1][0])


def progress_of(fh: Any) -> tuple[Callable[[], int] | None, Callable[[], int | None]]:
    """How far the reading of an open input is, and where it ends, for the progress bar (no second read).

    A regular file: ``(fh.tell, its size in bytes)``; a pipe or a device: ``(None, unknown)``
    (the bar then counts line numbers, without a total).
    """
    try:
        info = os.fstat(fh.fileno())
    except (OSError, AttributeError, ValueError):
        return None, lambda: None
    if not stat.S_ISREG(info.st_mode):
        return None, lambda: None
    return fh.tell, lambda: info.st_size


def peek_rows(lines: Iterator[tuple[int, str]], limit: int) -> tuple[int | None, Iterator[tuple[int, str]]]:
    """The number of rows (data lines) when there are at most ``limit``, else None, and the rows, none consumed.

    At most ``limit + 1`` lines are read ahead (they are kept and come first in the returned iterator).
    """
    head = take_lines(lines, limit + 1)
    return (len(head) if len(head) <= limit else None), itertools.chain(head, lines)


def _csv_parser(path: str, header: CsvHeader):  # noqa: ANN202
    return lambda items: parse_csv_rows(path, items, header)


def _json_parser(path: str, n: int):  # noqa: ANN202
    def parse(items: list[tuple[int, str]]) -> tuple[list[int], FloatArray, list[tuple[int, RmmsInputError]]]:
        rows, values, bad = [], [], []
        for lineno, text in items:
            try:
                values.append(json_q(path, lineno, text, n, JSONL_INPUT_EXTRA_KEYS))
                rows.append(lineno)
            except RmmsInputError as exc:
                bad.append((lineno, exc))
        return rows, np.array(values, dtype=float).reshape(len(rows), n), bad

    return parse


# ----------------------------------------------------------------------------------------------
# rmms ik --targets


def _get(result: Any, key: str) -> Any:
    return result[key] if isinstance(result, dict) else getattr(result, key)


def ik_columns(results: Sequence[Any], n: int, effort: bool = False, branches: bool = False, collision: bool = False) -> dict[str, Any]:
    """The results of a chunk (IKResult objects or dicts with :data:`IK_KEYS`) as one array or list per key.

    With ``effort`` the results are IKResult objects of a payload check (``tau`` and ``load`` set), and the
    columns of :data:`IK_EFFORT_KEYS` are added; with ``collision`` IKResult objects of a collision check
    (``collision_free`` set), and :data:`IK_COLLISION_KEYS` is added.
    """
    columns = _ik_columns(results, n)
    if effort:
        try:
            columns["tau"] = np.array([r.tau for r in results], dtype=float).reshape(len(results), n)
            columns["load"] = np.array([r.load for r in results], dtype=float).reshape(len(results), n)
            columns["within_effort"] = np.array([bool(r.within_effort) for r in results], dtype=bool)
        except (AttributeError, TypeError, ValueError) as exc:
            raise RuntimeError(f"internal error: a payload-checked IK result must have tau and load ({exc})") from None
    if collision:
        free = [r.collision_free for r in results]
        if any(f is None for f in free):
            raise RuntimeError("internal error: a collision-checked IK result must have collision_free")
        columns["collision_free"] = np.array(free, dtype=bool)
    for key in IK_BRANCH_KEYS if branches else ():
        columns[key] = np.array([_get(r, key) for r in results], dtype=np.int64)
    return columns


def _ik_columns(results: Sequence[Any], n: int) -> dict[str, Any]:
    try:
        q = [_get(r, "q") for r in results]
        try:
            Q: Any = np.array(q, dtype=float).reshape(len(results), n)
        except (TypeError, ValueError):
            Q = [None if v is None else np.asarray(v, dtype=float).reshape(n) for v in q]
        return {
            "converged": np.array([bool(_get(r, "converged")) for r in results], dtype=bool),
            "q": Q,
            "iterations": np.array([_get(r, "iterations") for r in results], dtype=np.int64),
            "restarts_used": np.array([_get(r, "restarts_used") for r in results], dtype=np.int64),
            "position_error": np.array([_get(r, "position_error") for r in results], dtype=float),
            "orientation_error": np.array([_get(r, "orientation_error") for r in results], dtype=float),
            "manipulability": np.array([_get(r, "manipulability") for r in results], dtype=float),
            "method": [str(_get(r, "method")) for r in results],
        }
    except (KeyError, AttributeError, TypeError, ValueError) as exc:
        raise RuntimeError(f"internal error: an IK result must have the keys {IK_KEYS} ({exc})") from None


def ik_all_columns(results: Sequence[Any]) -> dict[str, Any]:
    """The results of a chunk of ``--all`` dicts (:data:`IK_ALL_KEYS`) as one array or list per key."""
    try:
        return {
            "converged": np.array([bool(r["converged"]) for r in results], dtype=bool),
            "solutions": [r["solutions"] for r in results],
            "method": [str(r["method"]) for r in results],
            "family": [r["family"] for r in results],
        }
    except (KeyError, TypeError) as exc:
        raise RuntimeError(f"internal error: an IK --all result must have the keys {IK_ALL_KEYS} ({exc})") from None


def _ik_summary(stats: RunStats) -> list[str]:
    line = f"{stats.total - stats.counts.get('not_converged', 0)} of {stats.total} converged"
    over = stats.counts.get("over_effort", 0)
    hit = stats.counts.get("in_collision", 0)
    return [line + (f"; {over} over an effort limit at the reported q" if over else "")
            + (f"; {hit} in collision at the reported q" if hit else "")]


def _ik_status(stats: RunStats) -> int:
    return EXIT_NOT_CONVERGED if stats.counts.get("not_converged", 0) else EXIT_OK


_ANGLE, _LENGTH = "angle", "length"
POSE_INPUT = tuple(Column(name, _LENGTH, "m") for name in POSE_COLUMNS[:3]) + tuple(Column(name, _ANGLE, "deg") for name in POSE_COLUMNS[3:])
MATRIX_INPUT = tuple(Column(name) for name in MATRIX_COLUMNS)
IK_TARGETS_WHAT = "x,y,z,roll,pitch,yaw (m, deg) or m00,m01,...,m33"


def read_targets(path: str, optional: Sequence[Column] = (), stream: bool = False) -> tuple[tuple[str, ...], Iterator[tuple[int, FloatArray, tuple[float, ...]]]]:
    """The target poses of a file in the formats of ``rmms ik --targets``, read lazily (``rmms search``, ``rmms track``).

    Parameters
    ----------
    path
        CSV with the columns ``x,y,z,roll,pitch,yaw`` (m, deg, or units in the names)
        or ``m00..m33``, the columns of rmms's own output ignored.
    optional
        Further columns the file may have (``rmms track``'s ``t``), all or none.
    stream
        Whether ``-`` and a pipe may be read (:func:`rmms_cli.batch.inputs.open_input`);
        without, a FIFO is refused at once.

    Returns
    -------
    tuple
        The optional columns present, and an iterator of ``(line number, world_T_target
        (4, 4) SI, values of the optional columns SI)``. The header is checked at once;
        a bad row raises :class:`RmmsInputError` (file, line, column) when the iterator
        reaches it. The file is closed when the iterator ends or is closed.
    """
    fh = open_input(path, stream=stream)
    try:
        lines = data_lines(path, fh)
        first = next(lines, None)
        extra = tuple(optional)
        what = IK_TARGETS_WHAT + (f", and optionally {','.join(c.name for c in extra)}" if extra else "")
        if first is None:
            raise RmmsInputError(f"no header: expected the columns {what}", source=path)
        choices = [POSE_INPUT, MATRIX_INPUT] + ([POSE_INPUT + extra, MATRIX_INPUT + extra] if extra else [])
        prefer = (3, 2, 1, 0) if extra else (1, 0)
        header = read_csv_header(path, first[0], first[1], choices, what, _IK_IGNORED, prefer=prefer)
    except BaseException:
        fh.close()
        raise
    matrix = header.choice % 2 == 1
    has_extra = header.choice >= 2
    scale = np.array(header.scale)
    width = 16 if matrix else 6

    def rows() -> Iterator[tuple[int, FloatArray, tuple[float, ...]]]:
        with fh:
            for lineno, text in lines:
                v = np.array(csv_row(path, lineno, text, header), dtype=float) * scale
                if matrix:
                    M = v[:16].reshape(1, 4, 4)
                    if np.any(se3.rigid_defects(M)):  # the one matrix of M
                        raise RmmsInputError(f"columns m00..m33: not a rigid transform: {se3.rigid_defect(M[0])}", source=path, key_path=f"line {lineno}")
                    T = se3.project_rigid(M)[0]
                else:
                    T = se3.poses_from_xyz_rpy(v[None, :6])[0]
                yield lineno, T, tuple(float(x) for x in v[width:])

    return (tuple(c.name for c in extra) if has_extra else ()), rows()


def ik_spec(arm: Any, targets_path: str, output: str | None, solve_chunk: SolveChunk | None = None, *, on_error: str = "fail",
            resume: bool = False, chunk_size: int = DEFAULT_CHUNK_SIZE, progress: StartProgress | None = None,
            all_solutions: bool = False, make_solve_chunk: Callable[[int | None], SolveChunk] | None = None,
            few: int = 0, effort: bool = False, branches: bool = False, collision: bool = False) -> tuple[BatchSpec, Any]:
    """The batch spec of ``rmms ik --targets`` (and the open input file, to close after the run).

    The file is read once, as the run goes (a regular file's first ``few + 1`` rows ahead, to
    count them). Each target's rigidity is screened once, here (matrix rows, by
    :func:`rmms_cli.spatial.se3.rigid_defects`; a bad row is reported with its line); the chunk
    solver gets rigid targets only: matrix rows projected onto SO(3), pose rows made from their
    angles. See :func:`run_ik_targets` for the arguments.
    """
    check_options(on_error, chunk_size, resume, output, targets_path)
    if all_solutions and is_csv_name(output):
        raise RmmsInputError(
            "with --all every target gets one JSON line holding all its solutions; a CSV cannot: choose a name not ending in .csv",
            source=output,
        )
    if (solve_chunk is None) == (make_solve_chunk is None):
        raise TypeError("give one of solve_chunk and make_solve_chunk")
    fh = open_input(targets_path)
    try:
        lines = data_lines(targets_path, fh)
        first = next(lines, None)
        if first is None:
            raise RmmsInputError("no header: expected the columns x,y,z,roll,pitch,yaw or m00..m33", source=targets_path)
        header = read_csv_header(targets_path, first[0], first[1], [POSE_INPUT, MATRIX_INPUT], IK_TARGETS_WHAT, _IK_IGNORED, prefer=(1, 0))
        where, size = progress_of(fh)
        if make_solve_chunk is not None:
            rows_count = None
            if few > 0 and where is not None:  # a regular file: count its first rows (a pipe is taken to be long)
                rows_count, lines = peek_rows(lines, few)
            solve_chunk = make_solve_chunk(rows_count)
    except BaseException:
        fh.close()
        raise
    matrix = header.choice == 1
    kind = "ik:matrix" if matrix else "ik:pose"
    if solve_chunk is None:  # (make_solve_chunk made one above)
        raise TypeError("no chunk solver")
    solve = solve_chunk

    def finish(V: FloatArray, rows: list[int]):  # noqa: ANN202
        bad = []
        if matrix and len(rows):
            defects = se3.rigid_defects(V.reshape(-1, 4, 4))
            if np.any(defects):
                for k in np.flatnonzero(defects):
                    message = f"columns m00..m33: not a rigid transform: {se3.rigid_defect(V[k].reshape(4, 4))}"
                    bad.append((rows[k], RmmsInputError(message, source=targets_path, key_path=f"line {rows[k]}")))
                V = V[~defects]
        return V, row_digests(V, kind), bad

    def compute(chunk: Chunk) -> dict[str, Any]:
        V = chunk.values
        T = se3.project_rigid(V.reshape(-1, 4, 4)) if matrix else se3.poses_from_xyz_rpy(V)
        results = solve(T)
        return ik_all_columns(results) if all_solutions else ik_columns(results, arm.n, effort, branches, collision)

    def tally(results: dict[str, Any]) -> dict[str, int]:
        counts = {"not_converged": int(np.count_nonzero(~results["converged"]))}
        if "within_effort" in results:
            counts["over_effort"] = int(np.count_nonzero(~results["within_effort"]))
        if "collision_free" in results:
            counts["in_collision"] = int(np.count_nonzero(~results["collision_free"]))
        return counts

    spec = BatchSpec(
        source=file_chunks(lines, chunk_size, on_error, _csv_parser(targets_path, header), finish, where),
        compute=compute,
        layout=ik_all_layout() if all_solutions else ik_layout(arm, is_csv_name(output), effort, branches, collision),
        output=output,
        input_name=targets_path,
        resume=resume,
        on_error=on_error,
        tally=tally,
        summary=_ik_summary,
        status=_ik_status,
        mismatch="this row's target",
        progress=progress,
        progress_total=size,
    )
    return spec, fh


def ik_interrupt_reporter(output: str | None):  # noqa: ANN201
    """What ``rmms ik --targets`` prints when a signal stops it before its run started."""
    return interrupt_reporter(BatchSpec(source=(), compute=None, layout=None, output=output, summary=_ik_summary))  # type: ignore[arg-type]


def run_ik_targets(
    arm: Any,
    targets_path: str,
    output: str | None,
    solve_chunk: SolveChunk | None = None,
    *,
    on_error: str = "fail",
    resume: bool = False,
    chunk_size: int = DEFAULT_CHUNK_SIZE,
    progress: StartProgress | None = None,
    all_solutions: bool = False,
    make_solve_chunk: Callable[[int | None], SolveChunk] | None = None,
    few: int = 0,
    effort: bool = False,
    branches: bool = False,
    collision: bool = False,
) -> int:
    """Solve every target of a CSV file, streaming the results (``rmms ik --targets``).

    Parameters
    ----------
    arm
        The loaded config (:class:`rmms_cli.arm.Arm`).
    targets_path
        CSV with the columns ``x,y,z,roll,pitch,yaw`` (m, deg; ``roll_rad`` etc. for
        radians) or ``m00..m33``; the other columns of rmms's own output are ignored.
        Read once, as the run goes.
    output
        ``None``: JSON Lines on stdout; a name ending in ``.csv``: CSV (header,
        ``q1_rad..``, SI); any other name: JSON Lines. Every line carries ``row``
        (the input line number), ``input_digest`` (of the target) and the result keys :data:`IK_KEYS`.
    solve_chunk
        ``world_T_targets (B, 4, 4) SI -> B results``: IKResult objects or dicts with the keys
        :data:`IK_KEYS`. The targets are rigid transforms already (screened once, by this job):
        the solver need not screen them again.
    on_error
        ``"fail"``: the first bad row is an error (exit 2, file, line and column
        named). ``"skip"``: bad rows are left out and listed on stderr at the end.
    resume
        Continue an interrupted run into ``output`` (see :mod:`rmms_cli.batch.runner`).
    chunk_size
        Targets per call of ``solve_chunk`` (and per write).
    progress
        Start a progress display (see :attr:`rmms_cli.batch.runner.BatchSpec.progress`; of the bytes read,
        for a regular file); None: none.
    all_solutions
        ``rmms ik --all``: ``solve_chunk`` returns dicts with the keys :data:`IK_ALL_KEYS` (every
        closed-form solution of a target), written as one JSON line per target (no CSV).
    make_solve_chunk
        Instead of ``solve_chunk``: ``rows -> solve_chunk``, called once before the first chunk with
        the number of targets of the file when it is a regular file of at most ``few`` of them
        (counted from the rows read ahead), else None (``rmms ik`` chooses the IK backend so).
    few
        See ``make_solve_chunk`` (0: the rows are not counted).
    effort
        ``rmms ik --payload``: the results are IKResult objects of a payload check
        (:func:`rmms_cli.arm.solve.batch_chunk` ``check=``) and each line also carries
        :data:`IK_EFFORT_KEYS` (see :func:`ik_layout`).
    branches
        Closed-form results (dicts of :func:`rmms_cli.arm.solve.batch_chunk`): each line also carries
        :data:`IK_BRANCH_KEYS`.
    collision
        ``rmms ik --collision`` / ``--obstacles``: the results are IKResult objects of a collision check and
        each line also carries :data:`IK_COLLISION_KEYS` (see :func:`ik_layout`).

    Returns
    -------
    int
        Exit status: 0 all converged, 3 some did not, 2 no valid row, 130 interrupted.

    Raises
    ------
    RmmsInputError
        Bad options, an unreadable or malformed file, a bad row with ``on_error="fail"``,
        or an output file that does not match the input with ``resume``.
    """
    spec, fh = ik_spec(arm, targets_path, output, solve_chunk, on_error=on_error, resume=resume, chunk_size=chunk_size,
                       progress=progress, all_solutions=all_solutions, make_solve_chunk=make_solve_chunk, few=few,
                       effort=effort, branches=branches, collision=collision)
    with fh:
        return run_batch(spec)


# ----------------------------------------------------------------------------------------------
# rmms fk --q-file


def fk_columns(arm: Any, Q: FloatArray) -> dict[str, Any]:
    """FK of a chunk of joint vectors (B, N) SI: the arrays of :data:`FK_KEYS`."""
    from rmms_cli.kinematics.fk import fk

    T = fk(arm.dh, Q)
    R = T[:, :3, :3]
    return {"q": Q, "T": T, "position": T[:, :3, 3], "rpy": se3.matrix_to_rpy(R), "quaternion": se3.matrix_to_quaternion(R)}


def q_input_columns(arm: Any, rad: bool) -> tuple[Column, ...]:
    """The columns of a CSV joint file: revolute joints in deg (rad with ``rad``) unless named ``qJ_rad``, prismatic in m."""
    prismatic = np.asarray(arm.chain.prismatic, dtype=bool)
    return tuple(Column(f"q{j + 1}", "length", "m") if p else Column(f"q{j + 1}", "angle", "rad" if rad else "deg") for j, p in enumerate(prismatic))


def batch_fk(
    arm: Any,
    q_file: str,
    output: str | None,
    rad: bool = False,
    *,
    on_error: str = "fail",
    resume: bool = False,
    chunk_size: int = DEFAULT_CHUNK_SIZE,
    progress: StartProgress | None = None,
) -> int:
    """Forward kinematics of every joint vector of a file, streaming (``rmms fk --q-file``).

    Parameters
    ----------
    arm
        The loaded config (:class:`rmms_cli.arm.Arm`).
    q_file
        CSV with the columns ``q1..qN`` (degrees for revolute joints unless
        ``rad`` or the name says ``qJ_rad``, metres for prismatic; the other
        columns of rmms's output are ignored) or JSON Lines of ``[q1..qN]`` or
        ``{"q": [...]}`` in SI (radians, metres).
    output
        ``None``: JSON Lines on stdout; ``*.csv``: CSV; anything else: JSON
        Lines ``{"row", "input_digest", "q", "T", "position", "rpy", "quaternion"}`` (SI).
    rad, on_error, resume, chunk_size, progress
        As for :func:`run_ik_targets`.

    Returns
    -------
    int
        Exit status: 0 done, 2 no valid row, 130 interrupted. Joint values
        outside the limits are computed and counted in one warning on stderr.
    """
    check_options(on_error, chunk_size, resume, output, q_file)
    n = arm.n
    names = tuple(f"q{j + 1}" for j in range(n))
    lo, hi = arm.chain.limits[:, 0], arm.chain.limits[:, 1]
    fh = open_input(q_file)
    with fh:
        lines = data_lines(q_file, fh)
        first = next(lines, None)
        if first is None:
            raise RmmsInputError(f"no data: expected a CSV header {','.join(names)} or JSON Lines of joint vectors", source=q_file)
        if first[1][:1] in ("[", "{"):
            lines = itertools.chain([first], lines)
            parse = _json_parser(q_file, n)
        else:
            header = read_csv_header(q_file, first[0], first[1], [q_input_columns(arm, rad)], ",".join(names), _FK_IGNORED)
            parse = _csv_parser(q_file, header)

        def finish(Q: FloatArray, rows: list[int]):  # noqa: ANN202
            return Q, row_digests(Q, "fk:q"), []

        outside_rows: dict[str, Any] = {"count": 0, "first": None}

        def compute(chunk: Chunk) -> dict[str, Any]:
            Q, rows = chunk.values, chunk.keys
            out = fk_columns(arm, Q)
            if not np.all(np.isfinite(out["T"])):
                k = int(np.flatnonzero(~np.all(np.isfinite(out["T"]), axis=(1, 2)))[0])
                raise RuntimeError(f"internal error: non-finite pose for line {rows[k]}")
            outside = (Q < lo - 1e-12) | (Q > hi + 1e-12)
            rows_outside = np.any(outside, axis=1)
            if np.any(rows_outside):
                outside_rows["count"] += int(np.sum(rows_outside))
                if outside_rows["first"] is None:
                    k = int(np.flatnonzero(rows_outside)[0])
                    j = int(np.flatnonzero(outside[k])[0])
                    outside_rows["first"] = f"line {rows[k]}, q{j + 1}"
            return out

        where, size = progress_of(fh)
        spec = BatchSpec(
            source=file_chunks(lines, chunk_size, on_error, parse, finish, where),
            compute=compute,
            layout=fk_layout(arm, is_csv_name(output)),
            output=output,
            input_name=q_file,
            resume=resume,
            on_error=on_error,
            mismatch="this row's q",
            progress=progress,
            progress_total=size,
        )
        code = run_batch(spec)
        if outside_rows["count"]:
            print(
                f"Warning: {outside_rows['count']} row(s) have joint values outside the joint limits "
                f"(first: {outside_rows['first']}); their poses were computed anyway",
                file=sys.stderr,
            )
        return code


def fk_interrupt_reporter(output: str | None):  # noqa: ANN201
    """What ``rmms fk --q-file`` prints when a signal stops it before its run started."""
    return interrupt_reporter(BatchSpec(source=(), compute=None, layout=None, output=output))  # type: ignore[arg-type]
