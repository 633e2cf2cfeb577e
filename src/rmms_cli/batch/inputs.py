"""Input files of batch runs: lines, CSV headers with units, rows parsed a chunk at a time, JSON Lines, digests.

* :func:`data_lines`: 1-based line numbers, blank lines and ``#`` comments
  skipped, a length limit, UTF-8 with an optional byte-order mark.
* :func:`read_csv_header`: matches a header against the allowed column sets.
  Names are compared after Unicode normalization (NFKC), without invisible
  format characters (byte-order marks, zero-width spaces), surrounding
  whitespace and quotes, and case. A name may carry its unit (``q1_rad``,
  ``roll_deg``, ``x_m``, ``x_mm``, ``z_cm``: angles in deg or rad, lengths in
  m, cm or mm); the columns that rmms itself writes but the reader does not
  need (``row``, ``converged``, ...) are ignored, so that rmms's CSV output can
  be read back.
* :func:`parse_csv_rows`: the rows of a chunk, in SI, in one vectorized pass;
  a chunk with a bad row is read again row by row to name the line and column.
* :func:`json_q`: one JSON Lines joint vector (duplicate keys refused).
* :func:`row_digests`: a 64-bit fingerprint of each input row, written into
  every output line and compared by ``--resume``.

The output side (layouts, the locked output file, resume scanning) is
:mod:`rmms_cli.batch.outputs`; the runner is :mod:`rmms_cli.batch.runner`.
"""

from __future__ import annotations

import json
import math
import os
import re
import unicodedata
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import IO

import numpy as np

from rmms_cli.errors import RmmsInputError, suggest
from rmms_cli.spatial.notation import MAX_ABS_VALUE
from rmms_cli.typing import FloatArray

#: Longest accepted input line, in bytes.
MAX_LINE_BYTES = 64 * 1024
#: Columns of a pose: position (m) and URDF roll-pitch-yaw.
POSE_COLUMNS = ("x", "y", "z", "roll", "pitch", "yaw")
#: Columns of a row-major 4x4 transform.
MATRIX_COLUMNS = tuple(f"m{i}{j}" for i in range(4) for j in range(4))


# ----------------------------------------------------------------------------------------------
# Input lines


#: The input file name that means standard input.
STDIN = "-"


def open_input(path: str, stream: bool = True) -> IO[bytes]:
    """Open a batch input file for reading (bytes), ``-`` standard input; raises RmmsInputError naming the file.

    Through :func:`rmms_cli.process.files.open_input`: with ``stream`` (``--q-file``,
    ``--targets``) ``-`` and a pipe are read as they come; without (``rmms search``'s
    targets, ``rmms track --path``) only a regular file is read, a FIFO is refused at once.
    A device or a directory is always refused. Lines are numbered the same way whatever
    the file is (see :func:`data_lines`): the same text gives the same line numbers from a
    file, a pipe or standard input.
    """
    from rmms_cli.process.files import open_input as open_file

    return open_file(path, "a file of rows", stream=stream)


def data_lines(path: str, fh: IO[bytes]) -> Iterator[tuple[int, str]]:
    """(line number, text) of every line that is not blank and not a ``#`` comment.

    Raises
    ------
    RmmsInputError
        For a line longer than :data:`MAX_LINE_BYTES` or not UTF-8.
    """
    lineno = 0
    while True:
        try:
            raw = fh.readline(MAX_LINE_BYTES + 1)
        except OSError as exc:
            raise RmmsInputError(f"cannot read file: {exc.strerror}", source=path, key_path=f"line {lineno + 1}") from None
        if not raw:
            return
        lineno += 1
        if len(raw) > MAX_LINE_BYTES and not raw.endswith(b"\n"):
            raise RmmsInputError(f"line is longer than the limit of {MAX_LINE_BYTES} bytes", source=path, key_path=f"line {lineno}")
        if lineno == 1 and raw.startswith(b"\xef\xbb\xbf"):
            raw = raw[3:]
        try:
            text = raw.decode("utf-8").strip()
        except UnicodeDecodeError as exc:
            raise RmmsInputError(f"not UTF-8 text (byte {exc.start} of the line)", source=path, key_path=f"line {lineno}") from None
        if text and not text.startswith("#"):
            yield lineno, text


def take_lines(lines: Iterator[tuple[int, str]], count: int) -> list[tuple[int, str]]:
    """The next ``count`` items of ``lines`` (fewer at the end)."""
    out = []
    for item in lines:
        out.append(item)
        if len(out) == count:
            break
    return out


def number(text: str, path: str, where: str) -> float:
    """One bounded, finite number of an input file; raises RmmsInputError at ``where``."""
    item = _unquote(text.strip())
    try:
        x = float(item)
    except ValueError:
        raise RmmsInputError(f"{item!r} is not a number" if item else "empty value, expected a number", source=path, key_path=where) from None
    if not math.isfinite(x) or abs(x) > MAX_ABS_VALUE:
        raise RmmsInputError(f"{item!r} is not a finite number of magnitude at most {MAX_ABS_VALUE:g}", source=path, key_path=where)
    return x


def _unquote(text: str) -> str:
    while len(text) >= 2 and text[0] == text[-1] and text[0] in "\"'":
        text = text[1:-1].strip()
    return text


# ----------------------------------------------------------------------------------------------
# CSV headers

#: Unit suffixes of column names and their factor to SI.
UNIT_FACTORS = {"deg": math.pi / 180.0, "rad": 1.0, "m": 1.0, "cm": 1e-2, "mm": 1e-3}
#: The units each kind of quantity may be given in.
QUANTITY_UNITS = {"angle": ("deg", "rad"), "length": ("m", "cm", "mm"), "number": ()}
_UNIT_SUFFIX = re.compile(r"^(.+)_(deg|rad|mm|cm|m)$")


def clean_column_name(cell: str) -> str:
    """A header cell as compared: NFKC, no invisible format characters, no surrounding blanks or quotes, lower case."""
    text = unicodedata.normalize("NFKC", cell)
    text = "".join(c for c in text if unicodedata.category(c) != "Cf")
    return _unquote(text.strip()).casefold()


@dataclass(frozen=True)
class Column:
    """An input column: its name, what it measures (``angle``, ``length``, ``number``) and its unit when the name has none."""

    name: str
    quantity: str = "number"
    default_unit: str = ""


@dataclass(frozen=True)
class CsvHeader:
    """A matched header: the columns read (in the order of the chosen set), where they are, and their factor to SI."""

    columns: tuple[str, ...]
    index: tuple[int, ...]
    scale: tuple[float, ...]
    ncols: int
    choice: int
    units: tuple[str, ...]


def read_csv_header(
    path: str,
    lineno: int,
    text: str,
    choices: Sequence[Sequence[Column]],
    what: str,
    ignore: Callable[[str], object] = lambda name: False,
    prefer: Sequence[int] | None = None,
) -> CsvHeader:
    """Match a CSV header against the allowed column sets (any order, units in the names, known extras ignored).

    Parameters
    ----------
    choices
        The column sets the reader accepts, in order of preference: when the
        header holds several complete sets (``rmms fk`` output holds both
        ``m00..m33`` and ``x..yaw``), the first complete one is read.
    what
        The expected columns, for messages.
    ignore
        Names of other columns that may be present and are not read (the
        columns of rmms's own output files).
    prefer
        The order in which complete sets are taken (indices into ``choices``);
        default: the order of ``choices``.

    Raises
    ------
    RmmsInputError
        At ``line N``: numbers instead of a header, an empty or duplicated name,
        a unit that does not fit the column, an unknown or a missing column.
    """
    where = f"line {lineno}"
    raw_cells = text.split(",")
    names = [clean_column_name(c) for c in raw_cells]

    def fail(message: str) -> RmmsInputError:
        return RmmsInputError(message, source=path, key_path=where)

    def _numeric(word: str) -> bool:
        try:
            float(word)
            return True
        except ValueError:
            return False

    if all(_numeric(name) for name in names):
        raise fail(f"the first line must be a header naming the columns {what}, got numbers")
    known = {col.name: col for cols in choices for col in cols}
    bases: list[str] = []
    units: list[str | None] = []
    for k, name in enumerate(names):
        if not name:
            raise fail(f"column {k + 1} has no name" + (" (a comma at the end of the line?)" if k == len(names) - 1 else ""))
        base, unit = name, None
        m = _UNIT_SUFFIX.match(name)
        if m and name not in known and m.group(1) in known:
            base, unit = m.group(1), m.group(2)
            allowed = QUANTITY_UNITS[known[base].quantity]
            if unit not in allowed:
                if allowed:
                    spelled = " or ".join(f"{base}_{u}" for u in allowed)
                    raise fail(f"column {name!r}: {base} is in {' or '.join(allowed)} ({base}, {spelled}), not {unit}")
                raise fail(f"column {name!r}: {base} takes no unit")
        if base in bases:
            first = names[bases.index(base)]
            also = f" (as {first!r} and {name!r})" if first != name else ""
            raise fail(f"column {base!r} appears twice in the header{also}")
        bases.append(base)
        units.append(unit)
    present = set(bases)
    for c in prefer if prefer is not None else range(len(choices)):
        columns = choices[c]
        wanted = [col.name for col in columns]
        if not set(wanted) <= present:
            continue
        others = {col.name for k, cols in enumerate(choices) if k != c for col in cols}
        unknown = [n for n in bases if n not in wanted and n not in others and not ignore(n)]
        if unknown:
            break
        index = tuple(bases.index(name) for name in wanted)
        chosen = tuple(units[i] or col.default_unit for i, col in zip(index, columns))
        scale = tuple(UNIT_FACTORS.get(u, 1.0) for u in chosen)
        return CsvHeader(tuple(wanted), index, scale, len(names), c, chosen)
    relevant = [n for n in bases if not ignore(n)]
    everything = [col.name for cols in choices for col in cols]
    best = max(choices, key=lambda cols: len({col.name for col in cols} & set(relevant)))
    best_names = [col.name for col in best]
    others = set(everything) - set(best_names)
    unknown = [n for n in relevant if n not in best_names and n not in others]
    missing = [c for c in best_names if c not in present]
    if unknown:
        if len(unknown) == 1 and len(missing) == 1:
            hint = f" (did you mean {missing[0]!r}?)"
        else:
            hint = suggest(unknown[0], missing or everything)
        detail = f"unknown column {unknown[0]!r}{hint}"
    else:
        detail = f"missing column {missing[0]!r}"
    raise fail(f"header: {detail}; expected the columns {what}")


# ----------------------------------------------------------------------------------------------
# CSV rows


def csv_row(path: str, lineno: int, text: str, header: CsvHeader) -> list[float]:
    """The values of one CSV row in the order of ``header.columns``, in the file's units; errors name line and column."""
    fields = text.split(",")
    if len(fields) != header.ncols:
        listed = ",".join(header.columns) if header.ncols == len(header.columns) else f"{header.ncols} columns of the header"
        raise RmmsInputError(f"expected {header.ncols} comma-separated values ({listed}), got {len(fields)}", source=path, key_path=f"line {lineno}")
    return [number(fields[i], path, f"line {lineno}, column {name}") for name, i in zip(header.columns, header.index)]


def parse_csv_rows(
    path: str, items: Sequence[tuple[int, str]], header: CsvHeader
) -> tuple[list[int], FloatArray, list[tuple[int, RmmsInputError]]]:
    """The rows of a chunk of CSV lines: (line numbers, values (B, W) in SI, bad rows).

    One vectorized pass (numpy's C parser) when every row is good; otherwise
    row by row, so that each bad row is named by line and column.
    """
    width = len(header.columns)
    texts = [text for _, text in items]
    commas = header.ncols - 1
    if texts and all(t.count(",") == commas for t in texts) and not any('"' in t or "'" in t for t in texts):
        try:
            V = np.loadtxt(texts, delimiter=",", usecols=header.index, comments=None, dtype=np.float64, ndmin=2)
        except ValueError:
            V = None
        if V is not None and V.shape == (len(texts), width) and bool(np.all(np.abs(V) <= MAX_ABS_VALUE)):
            return [lineno for lineno, _ in items], V * np.asarray(header.scale), []
    rows: list[int] = []
    values: list[list[float]] = []
    bad: list[tuple[int, RmmsInputError]] = []
    for lineno, text in items:
        try:
            values.append(csv_row(path, lineno, text, header))
            rows.append(lineno)
        except RmmsInputError as exc:
            bad.append((lineno, exc))
    V = np.array(values, dtype=np.float64).reshape(len(rows), width) * np.asarray(header.scale)
    return rows, V, bad


# ----------------------------------------------------------------------------------------------
# JSON Lines input


def _unique_keys(pairs: list[tuple[str, object]]) -> dict:
    obj = {}
    for key, value in pairs:
        if key in obj:
            raise _DuplicateKey(key)
        obj[key] = value
    return obj


class _DuplicateKey(ValueError):
    def __init__(self, key: str):
        super().__init__(key)
        self.key = key


def json_line(path: str, lineno: int, text: str) -> object:
    """One JSON Lines value; RmmsInputError for invalid JSON or a key that appears twice in an object."""
    try:
        return json.loads(text, object_pairs_hook=_unique_keys)
    except _DuplicateKey as exc:
        raise RmmsInputError(f"duplicate key {exc.key!r}", source=path, key_path=f"line {lineno}") from None
    except (ValueError, RecursionError) as exc:
        raise RmmsInputError(f"not valid JSON ({str(exc).split(':')[0]})", source=path, key_path=f"line {lineno}") from None


def json_q(path: str, lineno: int, text: str, n: int, extra_keys: frozenset[str] = frozenset()) -> list[float]:
    """Joint vector (SI) of one JSON Lines row: ``[q1, ..., qN]`` or ``{"q": [...], ...}``.

    ``extra_keys``: other keys an object may have (those of rmms's own output lines); they are ignored.
    """
    where = f"line {lineno}"
    obj = json_line(path, lineno, text)
    if isinstance(obj, dict):
        if "q" not in obj:
            raise RmmsInputError('expected an object with the key "q" (joint values in SI)', source=path, key_path=where)
        for key in obj:
            if key != "q" and key not in extra_keys:
                raise RmmsInputError(f"unknown key {key!r}{suggest(str(key), ['q'])}", source=path, key_path=where)
        obj = obj["q"]
        where += ", q"
    if not isinstance(obj, list) or len(obj) != n:
        got = f"{len(obj)} values" if isinstance(obj, list) else type(obj).__name__
        raise RmmsInputError(f"expected a list of {n} joint values, got {got}", source=path, key_path=where)
    out = []
    for k, v in enumerate(obj):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise RmmsInputError(f"value {k + 1} is not a number: {json.dumps(v)[:30]}", source=path, key_path=where)
        try:
            x = float(v)
        except OverflowError:
            x = math.inf
        if not math.isfinite(x) or abs(x) > MAX_ABS_VALUE:
            raise RmmsInputError(f"value {k + 1} is not a finite number of magnitude at most {MAX_ABS_VALUE:g}", source=path, key_path=where)
        out.append(x)
    return out


# ----------------------------------------------------------------------------------------------
# Row digests

_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)


def _mix(h: np.ndarray) -> np.ndarray:
    """The splitmix64 finalizer, elementwise on uint64 (a bijection that spreads every input bit)."""
    h = (h ^ (h >> np.uint64(30))) * _M1
    h = (h ^ (h >> np.uint64(27))) * _M2
    return h ^ (h >> np.uint64(31))


def _tag(text: str) -> int:
    import hashlib

    return int.from_bytes(hashlib.blake2b(text.encode("utf-8"), digest_size=8).digest(), "little")


def row_digests(values: FloatArray, kind: str) -> list[str]:
    """A 16-hex-digit fingerprint of each row of ``values`` (B, W), seeded by ``kind``.

    Two rows get the same digest when they hold the same float64 values (``-0.0``
    counts as ``0.0``) in the same order for the same ``kind``; any other
    difference changes it (with probability 1 - 2**-64). Not a cryptographic hash:
    it guards ``--resume`` against an edited or exchanged input file, not against
    an adversary.
    """
    V = np.ascontiguousarray(np.asarray(values, dtype=np.float64) + 0.0)
    if V.ndim != 2:
        raise ValueError(f"expected a (B, W) array, got shape {V.shape}")
    bits = V.view(np.uint64)
    h = np.full(V.shape[0], _tag(kind) ^ V.shape[1], dtype=np.uint64)
    with np.errstate(over="ignore"):
        for j in range(V.shape[1]):
            h = _mix(h ^ bits[:, j])
    return [f"{x:016x}" for x in h.tolist()]


def count_lines(path: str, limit: int) -> int | None:
    """The number of lines of a regular file, counting at most ``limit`` (None for a pipe, a device or ``-``: unknown)."""
    try:
        if path == STDIN or not os.path.isfile(path):
            return None
        count = 0
        with open(path, "rb") as fh:
            for block in iter(lambda: fh.read(1 << 16), b""):
                count += block.count(b"\n")
                if count >= limit:
                    return limit
        return count
    except OSError:
        return None
