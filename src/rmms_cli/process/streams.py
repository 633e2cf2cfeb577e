"""The standard streams of the ``rmms`` process: write errors, closed streams, broken pipes, non-UTF-8 terminals.

One mechanism for every command's output:

* A write error on stdout (a full disk, ``ulimit -f``, ``> /dev/full``) is one
  line, ``Error: cannot write to stdout: No space left on device``, and exit
  status 2 (:func:`write_failed`); the streams are wrapped so that an error
  raised while writing stdout is known to come from stdout.
* A closed stdout (``rmms dh C >&-``) is such an error as soon as a command
  writes to it; closed descriptors 0-2 are reopened on the null device first,
  so that no file opened later lands on descriptor 1.
* A reader that goes away (``rmms dh C | head -c 10``) ends the command
  quietly with status 141 (128 + SIGPIPE), like other Unix tools.
* An output encoding that is not UTF-8 (``PYTHONIOENCODING=ascii``, an old
  terminal) gets ASCII spellings (``deg``, ``theta``, ``omega``) instead of
  a UnicodeEncodeError.

:func:`setup` is called by the console entry point (a real process); commands
run in-process (click's test runner) keep the streams they are given.
"""

from __future__ import annotations

import codecs
import contextlib
import errno
import io
import os
import sys
import unicodedata
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from typing_extensions import Buffer

#: Exit status of a command whose output could not be written.
EXIT_WRITE_ERROR = 2
#: Exit status when the reader of stdout went away (128 + SIGPIPE).
EXIT_BROKEN_PIPE = 141
#: Errors of writing that are the machine's, not a bug (``EPIPE`` is handled apart).
WRITE_ERRNOS = {errno.ENOSPC, errno.EFBIG, errno.EIO, errno.EBADF, errno.EROFS, errno.EDQUOT, errno.EACCES, errno.EPERM}

#: ASCII spellings of the characters rmms prints, for an output encoding that lacks them.
ASCII_SPELLINGS = {
    "°": " deg",
    "θ": "theta",
    "α": "alpha",
    "β": "beta",
    "σ": "sigma",
    "ω": "omega",
    "λ": "lambda",
    "μ": "mu",
    "π": "pi",
    "φ": "phi",
    "ψ": "psi",
    "ε": "eps",
    "τ": "tau",
    "Δ": "Delta",
    "…": "...",
    "→": "->",
    "←": "<-",
    "↔": "<->",
    "×": "x",
    "·": "*",
    "≤": "<=",
    "≥": ">=",
    "≈": "~",
    "±": "+-",
    "√": "sqrt",
    "∞": "inf",
    "²": "^2",
    "³": "^3",
    "ᵀ": "^T",
    "⁻": "^-",
    "¹": "1",
    "−": "-",
    "–": "-",
    "—": "--",
    "‘": "'",
    "’": "'",
    "“": '"',
    "”": '"',
    "•": "*",
}
ERROR_HANDLER = "rmms-ascii"


def _spell(ch: str) -> str:
    spelled = ASCII_SPELLINGS.get(ch)
    if spelled is not None:
        return spelled
    name = unicodedata.name(ch, "")
    if name.startswith("BOX DRAWINGS"):
        horizontal, vertical = "HORIZONTAL" in name, "VERTICAL" in name
        return "-" if horizontal and not vertical else "|" if vertical and not horizontal else "+"
    if "BLOCK" in name:
        return "#"
    return ch.encode("ascii", "backslashreplace").decode("ascii")


def _ascii_fallback(exc: UnicodeError) -> tuple[str, int]:
    if not isinstance(exc, UnicodeEncodeError):
        raise exc
    return "".join(_spell(ch) for ch in exc.object[exc.start : exc.end]), exc.end


codecs.register_error(ERROR_HANDLER, _ascii_fallback)

#: The codec of an ASCII output: ASCII with the spellings above, whatever ``errors`` a writer asks for.
#: (Under its own name, because click replaces a stream whose encoding is "ascii" by a UTF-8 one.)
ASCII_CODEC = "rmms-ascii"


class _AsciiEncoder(codecs.IncrementalEncoder):
    def encode(self, text: str, final: bool = False) -> bytes:
        return text.encode("ascii", ERROR_HANDLER)


class _AsciiDecoder(codecs.IncrementalDecoder):
    def decode(self, data: Buffer, final: bool = False) -> str:
        return bytes(data).decode("ascii", "replace")


def _find_codec(name: str) -> codecs.CodecInfo | None:
    if name.replace("_", "-") != ASCII_CODEC:
        return None
    return codecs.CodecInfo(
        name=ASCII_CODEC,
        encode=lambda text, errors="strict": (text.encode("ascii", ERROR_HANDLER), len(text)),
        decode=lambda data, errors="strict": (bytes(data).decode("ascii", "replace"), len(data)),
        incrementalencoder=_AsciiEncoder,
        incrementaldecoder=_AsciiDecoder,
    )


codecs.register(_find_codec)


def ascii_text(text: str) -> str:
    """``text`` with every character outside ASCII spelled as :data:`ASCII_SPELLINGS` says (``°`` -> `` deg``)."""
    return text.encode("ascii", ERROR_HANDLER).decode("ascii")


def is_utf(encoding: str | None) -> bool:
    """Whether an encoding name is one of the UTF encodings (which can write every character)."""
    try:
        return codecs.lookup(encoding or "ascii").name.startswith("utf")
    except LookupError:
        return False


class _TaggedFileIO(io.FileIO):
    """A standard stream's descriptor: an OSError of writing is marked with the stream's name."""

    def __init__(self, fd: int, label: str):
        super().__init__(fd, "w", closefd=False)
        self.label = label

    def write(self, data: Buffer) -> int:
        try:
            return super().write(data)
        except OSError as exc:
            exc.rmms_stream = self.label  # type: ignore[attr-defined]  # the stream's name, carried by the error
            raise


class ClosedStream(io.TextIOBase):
    """Stands for a standard stream whose descriptor was closed: writing to it is an error that says so."""

    encoding = "utf-8"
    errors = "strict"

    def __init__(self, label: str):
        super().__init__()
        self.label = label

    def writable(self) -> bool:
        return True

    def isatty(self) -> bool:
        return False

    def write(self, text: str) -> int:
        exc = OSError(errno.EBADF, f"{self.label} is closed")
        exc.rmms_stream = self.label  # type: ignore[attr-defined]  # the stream's name, carried by the error
        raise exc

    def flush(self) -> None:
        pass


def _fd_is_open(fd: int) -> bool:
    try:
        os.fstat(fd)
        return True
    except OSError:
        return False


def setup() -> None:
    """Make stdout and stderr report write errors, closed descriptors and foreign encodings as described above."""
    closed = [fd for fd in (0, 1, 2) if not _fd_is_open(fd)]
    for fd in closed:
        with contextlib.suppress(OSError):
            null = os.open(os.devnull, os.O_RDWR)
            if null != fd:
                os.dup2(null, fd)
                os.close(null)
    for label, fd in (("stdout", 1), ("stderr", 2)):
        stream = getattr(sys, label)
        if fd in closed or stream is None:
            setattr(sys, label, ClosedStream(label))
            continue
        try:
            if stream.fileno() != fd:
                continue
            stream.flush()
        except (OSError, ValueError, AttributeError, io.UnsupportedOperation):
            continue
        encoding = getattr(stream, "encoding", None) or "utf-8"
        errors = getattr(stream, "errors", None) or "strict"
        if not is_utf(encoding):
            errors = ERROR_HANDLER
            if codecs.lookup(encoding).name == "ascii":
                encoding = ASCII_CODEC
        raw = _TaggedFileIO(fd, label)
        unbuffered = not isinstance(getattr(stream, "buffer", None), io.BufferedWriter)  # python -u, PYTHONUNBUFFERED
        wrapped = io.TextIOWrapper(
            raw if unbuffered else io.BufferedWriter(raw),
            encoding=encoding,
            errors=errors,
            # stderr goes out line by line (as Python's own does), so that it keeps its place among stdout's lines
            line_buffering=getattr(stream, "line_buffering", False) or label == "stderr",
            write_through=unbuffered or getattr(stream, "write_through", False),
        )
        setattr(sys, label, wrapped)


def silence_stdout() -> None:
    """Point descriptor 1 at the null device, so that what is still buffered for stdout goes nowhere at exit instead of failing again."""
    with contextlib.suppress(OSError, ValueError):
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, 1)
        os.close(null)


def _print_error(line: str) -> None:
    with contextlib.suppress(Exception):
        print(line, file=sys.stderr)
        sys.stderr.flush()


def write_failed(exc: BaseException, what: str | None = None) -> int | None:
    """The exit status for an error of writing the output, after printing its one line; None if ``exc`` is not one.

    ``what``: a line to append the reason to (a batch run names its rows and the ``--resume`` hint).
    """
    if not isinstance(exc, OSError):
        return None
    label = getattr(exc, "rmms_stream", None)
    if isinstance(exc, BrokenPipeError) or exc.errno == errno.EPIPE:
        if label in (None, "stdout"):
            silence_stdout()
            return EXIT_BROKEN_PIPE
        return EXIT_WRITE_ERROR
    if label is None and exc.errno not in WRITE_ERRNOS:
        return None
    reason = exc.strerror or os.strerror(exc.errno or 0) or type(exc).__name__
    if label == "stdout":
        silence_stdout()
        _print_error(f"Error: cannot write to stdout: {reason}" + (f"; {what}" if what else ""))
    elif label == "stderr":
        pass  # nowhere to say it
    else:
        target = f"{exc.filename}: " if exc.filename else ""
        _print_error(f"Error: {target}cannot write: {reason}" + (f"; {what}" if what else ""))
    return EXIT_WRITE_ERROR


def exit_status(exc: BaseException) -> int | None:
    """The exit status of an exception that ends a command cleanly (after printing its one line), or None for a bug.

    Interrupted (SIGINT, SIGTERM) and KeyboardInterrupt: 130 (see :mod:`rmms_cli.process.signals`); an error of
    writing the output: 2, or 141 for a broken pipe.
    """
    from rmms_cli.process import signals

    if isinstance(exc, signals.Interrupted):
        return signals.report(exc.signum)
    if isinstance(exc, KeyboardInterrupt):
        import signal

        return signals.report(signal.SIGINT)
    return write_failed(exc)


def finish() -> int | None:
    """Flush stdout and stderr at the end of a command; the exit status of a write error, or None when all went out."""
    code = None
    for label in ("stdout", "stderr"):
        stream = getattr(sys, label)
        try:
            stream.flush()
        except OSError as exc:
            if not hasattr(exc, "rmms_stream"):
                exc.rmms_stream = label  # type: ignore[attr-defined]  # the stream's name, carried by the error
            got = write_failed(exc)
            code = code or got
            if label == "stderr":
                with contextlib.suppress(OSError, ValueError):
                    null = os.open(os.devnull, os.O_WRONLY)
                    os.dup2(null, 2)
                    os.close(null)
        except ValueError:
            pass
    return code
