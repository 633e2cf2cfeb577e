"""Files of joint vectors, the input of ``rmms fk --q-file`` and ``rmms torque --q-file``: read chunk by chunk.

A file is CSV with the columns ``q1..qN`` (degrees for revolute joints unless ``rad`` or the name
says ``qJ_rad``, metres for prismatic; the other columns of rmms's own output are ignored) or JSON
Lines of ``[q1, ..., qN]`` or ``{"q": [...]}`` in SI (radians, metres). Row numbers are the line
numbers of the file (see :mod:`rmms_cli.batch.jobs`).
"""

from __future__ import annotations

import itertools
import re
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import IO, Any

import numpy as np

from rmms_cli.batch.inputs import Column, data_lines, json_q, parse_csv_rows, read_csv_header, row_digests
from rmms_cli.batch.runner import Chunk
from rmms_cli.errors import RmmsInputError
from rmms_cli.typing import FloatArray

#: Keys of the JSON Lines that rmms writes besides "q", ignored in a joint file (fk, ik and torque output).
OUTPUT_KEYS = frozenset({
    "row", "input_digest", "converged", "iterations", "restarts_used", "position_error", "orientation_error", "manipulability",
    "method", "message", "T", "position", "rpy", "quaternion", "tau", "effort", "load", "ok", "within_effort",
})
#: CSV columns of rmms's own output that a joint file may carry besides q1..qN (ignored; header cells are lower-cased).
_IGNORED = re.compile(
    r"(?:row|input_digest|converged|iterations|restarts_used|position_error(_m)?|orientation_error(_rad)?|manipulability|method"
    r"|qw|qx|qy|qz|m[0-3][0-3]|[xyz](_m)?|(roll|pitch|yaw)(_rad|_deg)?|(tau|effort)\d+(_nm|_n)?|load\d+|ok|within_effort)\Z"
).match


def q_input_columns(arm: Any, rad: bool) -> tuple[Column, ...]:
    """The columns of a CSV joint file: revolute joints in deg (rad with ``rad``) unless named ``qJ_rad``, prismatic in m."""
    prismatic = np.asarray(arm.chain.prismatic, dtype=bool)
    return tuple(Column(f"q{j + 1}", "length", "m") if p else Column(f"q{j + 1}", "angle", "rad" if rad else "deg") for j, p in enumerate(prismatic))


def _json_parser(path: str, n: int):  # noqa: ANN202
    def parse(items: list[tuple[int, str]]) -> tuple[list[int], FloatArray, list[tuple[int, RmmsInputError]]]:
        rows, values, bad = [], [], []
        for lineno, text in items:
            try:
                values.append(json_q(path, lineno, text, n, OUTPUT_KEYS))
                rows.append(lineno)
            except RmmsInputError as exc:
                bad.append((lineno, exc))
        return rows, np.array(values, dtype=float).reshape(len(rows), n), bad

    return parse


@dataclass
class JointFile:
    """An open joint file, its rows to be read (:meth:`chunks`), and how far the reading is (for the progress bar)."""

    path: str
    lines: Iterator[tuple[int, str]]
    parse: Callable[[list[tuple[int, str]]], tuple[list[int], FloatArray, list[tuple[int, RmmsInputError]]]]
    where: Callable[[], int] | None
    size: Callable[[], int | None]

    def chunks(self, chunk_size: int, on_error: str, kind: str) -> Iterator[Chunk]:
        """The rows as chunks of (B, N) SI joint vectors, each row's digest seeded by ``kind``."""
        from rmms_cli.batch.jobs import file_chunks

        def finish(Q: FloatArray, rows: list[int]):  # noqa: ANN202
            return Q, row_digests(Q, kind), []

        return file_chunks(self.lines, chunk_size, on_error, self.parse, finish, self.where)


def open_joint_file(arm: Any, path: str, fh: IO[bytes], rad: bool) -> JointFile:
    """Read the header (or the first JSON line) of an open joint file; raises RmmsInputError naming the file."""
    from rmms_cli.batch.jobs import progress_of

    n = arm.n
    names = tuple(f"q{j + 1}" for j in range(n))
    lines = data_lines(path, fh)
    first = next(lines, None)
    if first is None:
        raise RmmsInputError(f"no data: expected a CSV header {','.join(names)} or JSON Lines of joint vectors", source=path)
    if first[1][:1] in ("[", "{"):
        lines = itertools.chain([first], lines)
        parse = _json_parser(path, n)
    else:
        header = read_csv_header(path, first[0], first[1], [q_input_columns(arm, rad)], ",".join(names), _IGNORED)

        def parse(items: list[tuple[int, str]]):  # noqa: ANN202
            return parse_csv_rows(path, items, header)

    where, size = progress_of(fh)
    return JointFile(path, lines, parse, where, size)


class OutsideLimits:
    """Counts the rows with a joint value outside the limits, for one warning at the end of a run."""

    def __init__(self, arm: Any):
        self.lo, self.hi = arm.chain.limits[:, 0], arm.chain.limits[:, 1]
        self.count = 0
        self.first: str | None = None

    def check(self, Q: FloatArray, rows: list[Any]) -> None:
        outside = (Q < self.lo - 1e-12) | (Q > self.hi + 1e-12)
        rows_outside = np.any(outside, axis=1)
        if np.any(rows_outside):
            self.count += int(np.sum(rows_outside))
            if self.first is None:
                k = int(np.flatnonzero(rows_outside)[0])
                j = int(np.flatnonzero(outside[k])[0])
                self.first = f"line {rows[k]}, q{j + 1}"

    def warning(self, what: str) -> str | None:
        """``3 row(s) have joint values outside the joint limits (first: line 4, q2); their WHAT computed anyway``, or None."""
        if not self.count:
            return None
        return (f"{self.count} row(s) have joint values outside the joint limits (first: {self.first}); "
                f"their {what} computed anyway")
