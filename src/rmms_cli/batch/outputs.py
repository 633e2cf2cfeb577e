"""Output files of batch runs: result lines written a chunk at a time, a locked output file, resume scanning.

* :class:`ColumnLayout`: how a chunk of results (one array or list per field)
  becomes whole JSON Lines or CSV lines, in one pass per field, and how an
  existing line is read back cheaply for ``--resume`` (its key, its input
  digest and the counts of the summary, without parsing every number).
  Any object with the same methods (the :class:`OutputLayout` protocol) can
  replace it, for outputs whose lines are pinned to other keys.
* :class:`OutputFile`: the ``-o`` file, held under an exclusive lock for the
  whole run (a second run on the same file is refused at once), truncated or
  resumed, written in whole chunks and flushed; or stdout.
* :func:`scan_output` and :func:`done_lines`: what an existing output holds,
  checked line by line before anything is written.

Opening, locking and writing the file are :class:`rmms_cli.process.locked.LockedOutput`'s
(``fcntl.flock`` or ``msvcrt.locking``: the lock belongs to the open file and goes
away with the process, however it ends, so there is no stale lock file to clean up).
"""

from __future__ import annotations

import csv
import json
import re
import sys
from collections.abc import Hashable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import IO, Any, Protocol

import numpy as np

from rmms_cli.errors import RmmsInputError
from rmms_cli.process.files import io_reason
from rmms_cli.process.locked import LockedOutput

#: Longest line of an existing output file that ``--resume`` reads (a longer one is not a result line).
MAX_OUTPUT_LINE_BYTES = 1 << 20


# ----------------------------------------------------------------------------------------------
# Layouts


@dataclass
class DoneLine:
    """What one complete line of an existing output file says (for ``--resume``).

    key
        The item it is the result of (file rows: the input line number).
    digest
        The fingerprint of that item's input (:func:`rmms_cli.batch.inputs.row_digests`),
        or None when the line does not tell (then only the key is checked).
    counts
        Named counts this line adds to the run's summary (e.g. ``{"not_converged": 1}``).
    """

    key: Hashable
    digest: str | None = None
    counts: dict[str, int] = field(default_factory=dict)


class OutputLayout(Protocol):
    """How results become output lines, and how an existing output line is read back.

    ``csv``: whether the output starts with a header line (:meth:`header`).
    :meth:`format` gets a chunk (:class:`rmms_cli.batch.runner.Chunk`)
    and its results and returns whole lines, each ending in ``"\\n"``; it
    raises ValueError or TypeError for a result it cannot write (a non-finite
    number: a bug of the computation). :meth:`scan` raises ValueError, with the
    reason, for a complete line that is not a result line of this layout;
    :meth:`partial_ok` says whether a last line without its line end may be the
    beginning of one (then ``--resume`` drops it; otherwise it refuses the file).
    """

    csv: bool

    def header(self) -> str | None: ...

    def format(self, chunk: Any, results: Any) -> str: ...

    def scan(self, text: str) -> DoneLine: ...

    def partial_ok(self, text: str) -> bool: ...


#: Kinds of :class:`Field` and what a chunk's results hold for them.
FIELD_KINDS = {
    "int": "(B,) integers",
    "float": "(B,) finite floats",
    "bool": "(B,) booleans",
    "str": "B strings",
    "vector": "(B, n) finite floats, or B lists/None",
    "nullable": "(B, n) floats, NaN for a missing value (JSON null, an empty CSV cell)",
    "matrix": "(B, 4, 4) finite floats",
    "json": "B JSON values",
}


@dataclass(frozen=True)
class Field:
    """One value of every output line.

    key
        Its JSON key.
    kind
        One of :data:`FIELD_KINDS`.
    csv
        Its CSV header cells (a vector or matrix has one per element); default ``(key,)``.
    count
        For a ``bool`` field: the name under which the summary counts the lines where it is false.
    """

    key: str
    kind: str
    csv: tuple[str, ...] = ()
    count: str | None = None

    def __post_init__(self) -> None:
        if self.kind not in FIELD_KINDS:
            raise ValueError(f"unknown field kind {self.kind!r}")
        if not self.csv:
            object.__setattr__(self, "csv", (self.key,))


def _finite(a: np.ndarray) -> np.ndarray:
    if not np.all(np.isfinite(a)):
        raise ValueError("non-finite number in a result")
    return a + 0.0  # -0.0 -> 0.0


def _json_cells(f: Field, data: Any, csv_out: bool) -> list[str]:
    """The text of one field for every line of a chunk (JSON values, or the field's CSV cells joined by commas)."""
    kind = f.kind
    if kind == "int":
        return [str(int(v)) for v in np.asarray(data).tolist()]
    if kind == "float":
        return list(map(repr, _finite(np.asarray(data, dtype=float)).tolist()))
    if kind == "bool":
        return ["true" if v else "false" for v in np.asarray(data, dtype=bool).tolist()]
    if kind == "str":
        if csv_out:
            return [_csv_text(str(v)) for v in data]
        cache: dict[str, str] = {}
        return [cache.get(v) or cache.setdefault(v, json.dumps(str(v))) for v in data]
    if kind == "json":
        encode = _JSON.encode
        return [_csv_text(encode(v)) if csv_out else encode(v) for v in data]
    sep, left, right = (",", "", "") if csv_out else (", ", "[", "]")
    if kind == "nullable":
        A = np.asarray(data, dtype=float)
        if np.any(np.isinf(A)):
            raise ValueError("non-finite number in a result")
        null = "" if csv_out else "null"
        return [left + sep.join(null if v != v else repr(v + 0.0) for v in r) + right for r in A.tolist()]
    if kind == "matrix":
        rows = _finite(np.asarray(data, dtype=float)).reshape(-1, 4, 4).tolist()
        if csv_out:
            return [",".join(map(repr, m[0] + m[1] + m[2] + m[3])) for m in rows]
        return ["[[" + "], [".join(", ".join(map(repr, r)) for r in m) + "]]" for m in rows]
    # vector
    if isinstance(data, np.ndarray):
        return [left + sep.join(map(repr, r)) + right for r in _finite(data.astype(float)).tolist()]
    out = []
    empty = "," * (len(f.csv) - 1) if csv_out else "null"
    for v in data:
        if v is None:
            out.append(empty)
        else:
            out.append(left + sep.join(map(repr, _finite(np.asarray(v, dtype=float)).tolist())) + right)
    return out


def _csv_text(text: str) -> str:
    if any(c in text for c in ',"\n\r'):
        return '"' + text.replace('"', '""') + '"'
    return text


_JSON = json.JSONEncoder(allow_nan=False)
_HEX16 = re.compile(r"[0-9a-f]{16}\Z")


class ColumnLayout:
    """Result lines made of a key, an input digest and fields: JSON Lines objects or CSV rows.

    A JSON line is ``{"<key_name>": K, "<digest_name>": "D", "<field>": ..., ...}``
    (keys in this order, ``", "`` and ``": "`` separators, floats in their
    shortest round-trip form); a CSV file has the header
    ``<key_name>,<digest_name>,<field cells>...``.

    Parameters
    ----------
    fields
        The fields after the key and the digest, in output order.
    csv
        CSV instead of JSON Lines.
    key_name, digest_name
        Names of the first two values (the item's key must be an int).
    """

    def __init__(self, fields: Sequence[Field], csv: bool, key_name: str = "row", digest_name: str = "input_digest"):
        self.fields = tuple(fields)
        self.csv = bool(csv)
        self.key_name = key_name
        self.digest_name = digest_name
        self.columns = (key_name, digest_name, *(c for f in self.fields for c in f.csv))
        self.keys = (key_name, digest_name, *(f.key for f in self.fields))
        if self.csv:
            self._template = ",".join(["%s"] * (2 + len(self.fields))) + "\n"
        else:
            if "%" in "".join(self.keys):
                raise ValueError("a key name must not contain '%'")
            parts = [f'{{"{key_name}": %s, "{digest_name}": "%s"'] + [f'"{f.key}": %s' for f in self.fields]
            self._template = ", ".join(parts) + "}\n"
        self._prefix = re.compile(rf'\{{"{re.escape(key_name)}": (\d+), "{re.escape(digest_name)}": "([0-9a-f]{{16}})"')
        self._tokens = [f', "{f.key}": ' for f in self.fields]
        self._counted = [(k, f.key, f.count) for k, f in enumerate(self.fields) if f.count]
        offset = 2
        self._csv_pos = []
        for f in self.fields:
            self._csv_pos.append(offset)
            offset += len(f.csv)

    def header(self) -> str | None:
        return ",".join(self.columns) + "\n" if self.csv else None

    def format(self, chunk: Any, results: dict[str, Any]) -> str:
        """The lines of a chunk: ``results`` maps every field's key to its values for the chunk's items."""
        columns = [[str(int(k)) for k in chunk.keys], list(chunk.digests)]
        for f in self.fields:
            cells = _json_cells(f, results[f.key], self.csv)
            if len(cells) != len(chunk.keys):
                raise ValueError(f"{len(cells)} values of {f.key!r} for {len(chunk.keys)} items")
            columns.append(cells)
        template = self._template
        return "".join([template % t for t in zip(*columns)])

    def _expected(self) -> str:
        return f"expected the keys {', '.join(self.keys)}"

    def scan(self, text: str) -> DoneLine:
        """The key, digest and counts of one complete existing line; ValueError if it is not a line of this layout."""
        if self.csv:
            return self._scan_csv(text)
        m = self._prefix.match(text)
        if m is None or not text.endswith("}"):
            if text.startswith(f'{{"{self.key_name}": ') and f'"{self.digest_name}": ' not in text:
                raise ValueError(f"{self._expected()}; a line without {self.digest_name!r} was written by an older rmms, which --resume cannot check")
            raise ValueError(self._expected())
        pos = m.end()
        counts: dict[str, int] = {}
        for k, f in enumerate(self.fields):
            token = self._tokens[k]
            if text.startswith(token, pos):
                pos += len(token)
            else:
                j = text.find(token, pos)
                if j < 0:
                    raise ValueError(self._expected())
                pos = j + len(token)
            if f.count:
                if text.startswith("false", pos):
                    counts[f.count] = 1
                elif not text.startswith("true", pos):
                    raise ValueError(f"{f.key!r} is not true or false")
        return DoneLine(int(m.group(1)), m.group(2), counts)

    def _scan_csv(self, text: str) -> DoneLine:
        cells = next(csv.reader([text])) if '"' in text else text.split(",")
        if len(cells) != len(self.columns):
            raise ValueError(f"expected {len(self.columns)} values, got {len(cells)}")
        if not cells[0].isdigit():
            raise ValueError(f"{self.key_name!r} is not a line number")
        if not _HEX16.match(cells[1]):
            raise ValueError(f"{self.digest_name!r} is not 16 hexadecimal digits")
        counts: dict[str, int] = {}
        for k, key, count in self._counted:
            cell = cells[self._csv_pos[k]]
            if cell not in ("true", "false"):
                raise ValueError(f"{key!r} is {cell!r}")
            if cell == "false":
                counts[count] = 1
        return DoneLine(int(cells[0]), cells[1], counts)

    def partial_ok(self, text: str) -> bool:
        if self.csv:
            return bool(re.fullmatch(r"\d+(,.*)?", text)) or (self.header() or "").startswith(text)
        start = f'{{"{self.key_name}": '
        return start.startswith(text) or bool(re.match(re.escape(start) + r"\d", text))


# ----------------------------------------------------------------------------------------------
# The output file


class OutputFile:
    """Where a batch run writes: a file held under an exclusive lock for the whole run, or stdout.

    Use :meth:`open`, then :meth:`begin` once (it truncates the file to what
    ``--resume`` keeps), then :meth:`write` whole chunks, then :meth:`close`.
    Nothing in the file changes before :meth:`begin`. The file itself is a
    :class:`rmms_cli.process.locked.LockedOutput`: a write that fails (a full
    disk) leaves the file cut back to its last whole line.
    """

    def __init__(self, path: str | None, file: LockedOutput | None = None):
        self.path = path
        self._file = file
        self.regular = file is not None and file.regular
        self.begun = False

    @property
    def name(self) -> str:
        return self.path if self.path is not None else "stdout"

    @classmethod
    def open(cls, path: str | None, resume: bool = False) -> OutputFile:
        """Open (create) and lock ``path``; None: stdout.

        Raises
        ------
        RmmsInputError
            When the file cannot be opened for writing, is locked by another run,
            is a symbolic link to a regular file, or is not a regular file but
            ``resume`` asks to continue it.
        """
        if path is None:
            return cls(None)
        return cls(path, LockedOutput.open(path, resume))

    def begin(self, keep_bytes: int = 0) -> None:
        """Truncate the file to its first ``keep_bytes`` (0: a fresh file) and get ready to append."""
        if self.begun:
            return
        self.begun = True
        if self._file is not None:
            self._file.begin(keep_bytes)

    def write(self, text: str) -> None:
        """Write whole lines (OSError on a write error; the file then keeps only the lines before)."""
        if self._file is None:
            sys.stdout.write(text)
            sys.stdout.flush()
        else:
            self._file.write(text)

    def close(self) -> None:
        """Close the file (releasing the lock)."""
        if self._file is not None:
            self._file.close()


# ----------------------------------------------------------------------------------------------
# Resume scanning


@dataclass
class ExistingOutput:
    """What an existing output file holds (for ``--resume``): the part to keep and its tallies."""

    rows: int = 0
    last_key: Any = None
    counts: dict[str, int] = field(default_factory=dict)
    keep_bytes: int = 0
    has_header: bool = False


def _lines(fh: IO[bytes], stop_at: int | None = None) -> Iterator[tuple[int, int, bytes]]:
    """(line number, end offset, raw line) of every line, the last one possibly without its line end."""
    offset = 0
    lineno = 0
    while stop_at is None or offset < stop_at:
        raw = fh.readline(MAX_OUTPUT_LINE_BYTES + 1)
        if not raw:
            return
        lineno += 1
        offset += len(raw)
        yield lineno, offset, raw


def scan_output(output: str, layout: OutputLayout, *, ordered: bool = True) -> ExistingOutput:
    """Check an existing output file against ``layout`` and say what to keep; the file is only read.

    A last line without its line end (a run stopped in the middle of a write)
    is dropped, but only when the lines before it are result lines of this
    layout and it may be the beginning of one. ``ordered``: keys must increase
    from line to line (file rows).

    Raises
    ------
    RmmsInputError
        When a line is not a result line of this layout (another header, other
        keys, rows out of order), or when the file holds no result line at all
        (then it is not rmms's output, and is left alone).
    """
    done = ExistingOutput()
    header = layout.header() if layout.csv else None
    size = 0
    with open(output, "rb") as fh:
        for lineno, offset, raw in _lines(fh):
            size = offset
            where = f"line {lineno}"
            complete = raw.endswith(b"\n")
            text = raw.decode("utf-8", errors="replace").strip()
            if not complete:
                if not (done.rows or done.has_header):
                    break  # refused below: nothing of this run before it
                if not layout.partial_ok(text):
                    raise RmmsInputError(
                        "cannot resume: the last line (it has no line end) is not the beginning of a result line of this run",
                        source=output,
                        key_path=where,
                    )
                return done  # the partial line is dropped
            if header is not None and lineno == 1:
                if text != header.strip():
                    expected = ",".join(header.strip().split(",")[:4])
                    raise RmmsInputError(f"cannot resume: the header does not match this run (expected {expected},...)", source=output, key_path=where)
                done.has_header = True
            elif text:
                try:
                    line = layout.scan(text)
                except (ValueError, TypeError, KeyError) as exc:
                    raise RmmsInputError(f"cannot resume: not a result line of this run ({exc})", source=output, key_path=where) from None
                if ordered and done.rows and not line.key > done.last_key:
                    raise RmmsInputError(f"cannot resume: row {line.key} does not follow row {done.last_key}", source=output, key_path=where)
                done.rows += 1
                done.last_key = line.key
                for name, count in line.counts.items():
                    done.counts[name] = done.counts.get(name, 0) + count
            done.keep_bytes = offset
    if size > done.keep_bytes and not (done.rows or done.has_header):
        raise RmmsInputError(
            f"cannot resume: the file holds no result line of this run ({size} bytes, left as it is); choose another output file",
            source=output,
        )
    return done


def done_lines(output: str, layout: OutputLayout, keep_bytes: int) -> Iterator[tuple[int, DoneLine]]:
    """(output line number, what it says) of the kept result lines, streamed."""
    with open(output, "rb") as fh:
        for lineno, _, raw in _lines(fh, stop_at=keep_bytes):
            text = raw.decode("utf-8", errors="replace").strip()
            if (layout.csv and lineno == 1) or not text:
                continue
            yield lineno, layout.scan(text)


def io_error_text(exc: OSError) -> str:
    """The reason of a write error, in words (``No space left on device``): :func:`rmms_cli.process.files.io_reason`."""
    return io_reason(exc)


__all__ = [
    "ColumnLayout",
    "DoneLine",
    "ExistingOutput",
    "Field",
    "OutputFile",
    "OutputLayout",
    "done_lines",
    "io_error_text",
    "scan_output",
]
