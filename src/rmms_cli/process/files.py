"""The files of one run: one way to open an input, one way to write an output, and the check between them.

Every command goes through this module for the files it names (docs/security.md, "Outputs"):

* :func:`open_input` opens every input. A file read whole (a YAML config or
  catalog, a URDF, an HRDF and its ``<include>``, a search file) must be a
  regular file: a FIFO, a device, a socket or a directory is refused at once
  (the file is opened without blocking and checked with ``fstat`` before a
  byte is read). A streamed input (``--q-file``, ``--targets``) may also be
  ``-`` (standard input) or a pipe, read as it comes.
* :class:`RunFiles` collects, for one run, every input it reads (each
  :func:`open_input` while a :class:`RunFiles` is active is recorded, so a
  catalog or an ``<include>`` found inside a config counts) and every output it
  will write. :meth:`RunFiles.output` checks an output name before any work: it
  is refused (:class:`~rmms_cli.errors.RmmsInputError`, exit status 2, one line)
  when it is the same file as an input or another output of the run
  (``os.path.samefile`` after resolution: symlinks and hard links included),
  a directory, a symbolic link to a regular file (or a dangling one: rmms does
  not write through links), or in a directory that does not exist.
* :func:`write_file` and :func:`atomic_output` write a whole file: into a
  temporary file in the same directory, then ``os.replace`` onto the name, so
  the name never points at a half-written file and, when writing fails (a full
  disk, ``ulimit -f``), the earlier file is left as it was.
* :class:`rmms_cli.process.locked.LockedOutput`, in a module of its own, is a
  streamed, appendable output (``-o`` of the batch commands, ``rmms search``,
  ``rmms track``): held under an exclusive lock for the whole run (a second run
  on the same file is refused at once), written in whole lines, and cut back to
  its last whole line when a write fails, so a resumable file holds only whole
  lines whatever happens.

Pure standard library (layer 0).
"""

from __future__ import annotations

import contextlib
import contextvars
import errno
import os
import stat
import sys
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import IO

from rmms_cli.errors import RmmsInputError, printable

#: The file name that means standard input (a streamed input) or standard output.
STDIO = "-"

_KINDS = (
    (stat.S_ISDIR, "a directory"),
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def file_kind(mode: int) -> str:
    """What a file of this ``st_mode`` is, in words (``"a regular file"``, ``"a FIFO (named pipe)"``, ...)."""
    for test, name in _KINDS:
        if test(mode):
            return name
    return "a regular file" if stat.S_ISREG(mode) else "not a regular file"


class OutputError(RmmsInputError):
    """An output that cannot be written: ``path: cannot write: <reason>`` (exit status 2); ``reason`` alone for a caller's own line."""

    def __init__(self, path: str, reason: str, after: str = ""):
        super().__init__(f"cannot write: {reason}{after}", source=path)
        self.reason = reason


def io_reason(exc: OSError) -> str:
    """The reason of an OSError, in words (``No space left on device``)."""
    return exc.strerror or (os.strerror(exc.errno) if exc.errno else str(exc)) or type(exc).__name__


# ----------------------------------------------------------------------------------------------
# Inputs


@dataclass(frozen=True)
class _Known:
    """One file of a run: its name as given, what it is for, and its identity (None: it does not exist yet)."""

    path: str
    what: str
    ident: tuple[int, int] | None
    resolved: str


def _resolved(path: str) -> str:
    return os.path.normcase(os.path.realpath(path))


def _ident(st: os.stat_result) -> tuple[int, int]:
    return (st.st_dev, st.st_ino)


_current: contextvars.ContextVar[RunFiles | None] = contextvars.ContextVar("rmms_run_files", default=None)


def open_input(path: str | os.PathLike[str], what: str, *, stream: bool = False) -> IO[bytes]:
    """Open an input file for reading (bytes), refusing at once what is not a regular file.

    The file is opened with ``O_NONBLOCK`` (so a FIFO without a writer does not
    block the open) and checked with ``fstat`` before anything is read; the
    descriptor is then made blocking again. While a :class:`RunFiles` is active
    the file is recorded as one of the run's inputs.

    Parameters
    ----------
    path
        The file; with ``stream``, ``-`` is standard input.
    what
        What the file should be, for the message (``"a YAML config"``).
    stream
        A streamed input (batch rows): standard input and pipes are read as
        they come (a FIFO is opened blocking, waiting for its writer); only a
        directory, a device or a socket is refused.

    Returns
    -------
    IO[bytes]
        An open binary file (``sys.stdin.buffer`` for ``-``: not to be closed).

    Raises
    ------
    RmmsInputError
        For a missing or unreadable file, or one that is not a regular file
        (a FIFO, a device, a socket, a directory), naming the file and its kind.
    """
    source = os.fspath(path)
    if stream and source == STDIO:
        return sys.stdin.buffer
    try:
        if stream:
            st = os.stat(source)
            if stat.S_ISFIFO(st.st_mode):
                fh = open(source, "rb")  # noqa: SIM115 - returned to the caller; a pipe: wait for its writer
                _record(source, what, os.fstat(fh.fileno()))
                return fh
        flags = os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_BINARY", 0) | getattr(os, "O_CLOEXEC", 0)
        fd = os.open(source, flags)
    except FileNotFoundError:
        raise RmmsInputError("file not found", source=source) from None
    except IsADirectoryError:
        raise RmmsInputError(f"is a directory, expected {what}", source=source) from None
    except OSError as exc:
        raise RmmsInputError(f"cannot read file: {io_reason(exc)}", source=source) from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise RmmsInputError(f"is {file_kind(st.st_mode)}, expected {what} (a regular file)", source=source)
        os.set_blocking(fd, True)
    except BaseException:
        os.close(fd)
        raise
    _record(source, what, st)
    return os.fdopen(fd, "rb")


def read_input(path: str | os.PathLike[str], what: str, limit: int) -> bytes:
    """The bytes of an input file read whole through :func:`open_input`, at most ``limit`` bytes.

    Raises
    ------
    RmmsInputError
        As :func:`open_input`, and for a file over ``limit`` bytes.
    """
    source = os.fspath(path)
    with open_input(source, what) as fh:
        size = os.fstat(fh.fileno()).st_size
        if size > limit:
            raise RmmsInputError(f"file is {size} bytes, more than the limit of {limit} bytes", source=source)
        try:
            raw = fh.read(limit + 1)
        except OSError as exc:
            raise RmmsInputError(f"cannot read file: {io_reason(exc)}", source=source) from None
    if len(raw) > limit:
        raise RmmsInputError(f"file is more than the limit of {limit} bytes", source=source)
    return raw


def _record(path: str, what: str, st: os.stat_result) -> None:
    run = _current.get()
    if run is not None:
        run._add_input(path, what, st)


# ----------------------------------------------------------------------------------------------
# The files of a run


@dataclass
class RunFiles:
    """The inputs and outputs of one run, checked against each other before any work starts.

    Use it as a context manager around everything the command reads and
    writes; every :func:`open_input` inside it records its file. Inputs that
    are read later (a streamed path file) are named with :meth:`input`;
    every output is named with :meth:`output`, which refuses it at once (see
    the module docstring). Outputs that do not exist yet are compared by
    their resolved names.

    Examples
    --------
    >>> with RunFiles() as run:                      # doctest: +SKIP
    ...     arm = load_arm(config)                   # config, catalog, includes recorded
    ...     out = run.output(output, "-o/--output")  # refused here if it is one of them
    ...     write_file(out, text)
    """

    inputs: list[_Known] = field(default_factory=list)
    outputs: list[_Known] = field(default_factory=list)
    _token: contextvars.Token[RunFiles | None] | None = field(default=None, repr=False)

    def __enter__(self) -> RunFiles:
        self._token = _current.set(self)
        return self

    def __exit__(self, *exc: object) -> None:
        if self._token is not None:
            _current.reset(self._token)
            self._token = None

    @staticmethod
    def current() -> RunFiles | None:
        """The active run's files, or None outside a :class:`RunFiles` block."""
        return _current.get()

    def _add_input(self, path: str, what: str, st: os.stat_result) -> None:
        self.inputs.append(_Known(path, what, _ident(st), _resolved(path)))

    def input(self, path: str | os.PathLike[str] | None, what: str) -> None:
        """Record an input the run will read later (None and ``-``: standard input, nothing to record)."""
        if path is None or os.fspath(path) == STDIO:
            return
        source = os.fspath(path)
        try:
            st = os.stat(source)
        except OSError:
            return  # its reader says what is wrong with it
        self._add_input(source, what, st)

    def output(self, path: str | os.PathLike[str] | None, what: str, *, stream_ok: bool = True,
               new_directory: bool = False) -> str | None:
        """Check an output name before any work; returns it (None for stdout: None or ``-``).

        Parameters
        ----------
        path
            The file to be written.
        what
            The option or role that names it, for the messages (``"-o/--output"``, ``"--plot"``).
        stream_ok
            Whether an existing FIFO or character device (``/dev/null``, a pipe
            through ``/dev/fd/N``) may be written as a stream.
        new_directory
            The writer creates the file's directory when it is missing (``--write-top K DIR``).

        Raises
        ------
        RmmsInputError
            When it is the same file as an input or another output of the run,
            a directory, a symbolic link to a regular file or a dangling one,
            a socket or block device, or its directory does not exist.
        """
        if path is None or os.fspath(path) == STDIO:
            return None
        source = os.fspath(path)
        if not source:
            raise RmmsInputError("expected a file name, got an empty one", source=what)
        try:
            lst = os.lstat(source)
        except FileNotFoundError:
            lst = None
        except OSError as exc:
            raise RmmsInputError(f"cannot write: {io_reason(exc)}", source=source) from None
        st = None
        if lst is not None:
            try:
                st = os.stat(source)
            except OSError:
                st = None
            if stat.S_ISLNK(lst.st_mode) and (st is None or stat.S_ISREG(st.st_mode)):
                raise RmmsInputError("is a symbolic link; rmms does not write through links (name the file it points to)", source=source)
            if st is not None and not stat.S_ISREG(st.st_mode):
                streamable = stat.S_ISFIFO(st.st_mode) or stat.S_ISCHR(st.st_mode)
                if not (stream_ok and streamable):
                    raise RmmsInputError(f"is {file_kind(st.st_mode)}, expected an output file name", source=source)
        else:
            parent = os.path.dirname(source) or "."
            if not new_directory and not os.path.isdir(parent):
                raise OutputError(source, "No such file or directory (the directory does not exist)")
        resolved = _resolved(source)
        ident = _ident(st) if st is not None and stat.S_ISREG(st.st_mode) else None
        again = [o for o in self.outputs if o.path == source and o.what == what]  # a command checks first, its writer again
        for other in (*self.inputs, *self.outputs):
            if other in again:
                continue
            same = ident is not None and other.ident == ident
            if not same and st is None:
                same = other.resolved == resolved
            if not same and ident is None and st is not None:
                continue  # a stream (/dev/null) may be named twice
            if same:
                if other in self.outputs:
                    told = f"named twice ({other.what} and {what})" if other.path == source else f"the same file as the output {other.path} ({other.what})"
                    raise RmmsInputError(f"the output file is {told}; choose another output file", source=source)
                told = "an input" if other.path == source else f"the same file as the input {other.path}"
                raise RmmsInputError(f"the output file is {told} of this run ({other.what}); choose another output file", source=source)
        if not again:
            self.outputs.append(_Known(source, what, ident, resolved))
        return source


# ----------------------------------------------------------------------------------------------
# Text written to files


def file_text(text: object, keep_newlines: bool = False) -> str:
    """Text that came from a user's file, made safe to write into a file rmms writes (YAML, HRDF, URDF, CSV, comments).

    The one escaping of every writer: control characters (C0 but also tab and
    newline, DEL, C1: terminal escape sequences), line and paragraph separators
    and format characters (bidirectional overrides) become Python escapes
    (``\\x1b``, ``\\n``, ``\\u202e``), the same as :func:`rmms_cli.errors.printable`
    does for the terminal. What is left is printable text; each format's own
    quoting (YAML, XML, CSV) is the writer's. ``keep_newlines``: text meant to
    be several lines (a comment block) keeps its ``\\n``.
    """
    return printable(text, keep_newlines=keep_newlines)


# ----------------------------------------------------------------------------------------------
# Whole files


def _is_stream(path: str) -> bool:
    try:
        st = os.stat(path)
    except OSError:
        return False
    return stat.S_ISFIFO(st.st_mode) or stat.S_ISCHR(st.st_mode)


def _check_writable(path: str) -> None:
    """An existing file that this process may not write is not replaced either (``os.replace`` would not ask)."""
    if os.path.lexists(path) and not os.access(path, os.W_OK, follow_symlinks=False):
        raise OutputError(path, os.strerror(errno.EACCES))


def _new_mode(path: str) -> int:
    try:
        return stat.S_IMODE(os.stat(path).st_mode)
    except OSError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


@contextlib.contextmanager
def atomic_output(path: str) -> Iterator[IO[bytes]]:
    """A binary file to write ``path`` whole: a temporary file in its directory, put in place when the block ends.

    When the block raises (a write error, an interrupt), the temporary file is
    removed and ``path`` is left as it was. An existing file this process may not
    write is refused (as opening it for writing would be), not replaced. An existing FIFO or character
    device (``/dev/null``) is written directly. A symbolic link at ``path`` is
    replaced, never followed (:meth:`RunFiles.output` refuses one first).

    Raises
    ------
    OutputError
        When the file cannot be written (a full disk, ``ulimit -f``, no
        permission): ``path: cannot write: <reason>``.
    """
    with atomic_path(path) as name, open(name, "wb") as fh:  # atomic_path: the temporary name and its errors
        yield fh
        fh.flush()
        if name != path:  # a temporary file (not a FIFO or a device): on the disk before it replaces the name
            os.fsync(fh.fileno())


@contextlib.contextmanager
def atomic_path(path: str) -> Iterator[str]:
    """:func:`atomic_output` for a writer that wants a file name (matplotlib's ``savefig``): a temporary name to write.

    The temporary file is in the directory of ``path`` and has its extension
    (so a writer that reads the format from the name sees the same one); it is
    put in place with ``os.replace`` when the block ends, removed when the block
    raises. An existing FIFO or character device is given as it is.

    Raises
    ------
    OutputError
        When the file cannot be written (a full disk, ``ulimit -f``, no permission).
    """
    if _is_stream(path):
        try:
            yield path
        except OSError as exc:
            raise OutputError(path, io_reason(exc)) from None
        return
    _check_writable(path)
    directory, name = os.path.split(path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{name[:100]}.", suffix=f".tmp{os.path.splitext(name)[1][:16]}", dir=directory or ".")
        os.close(fd)
    except OSError as exc:
        raise OutputError(path, io_reason(exc)) from None
    try:
        yield tmp
        if hasattr(os, "chmod"):
            os.chmod(tmp, _new_mode(path))
        os.replace(tmp, path)
    except OSError as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise OutputError(path, io_reason(exc), " (the earlier file, if any, is left as it was)") from None
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def write_file(path: str, data: str | bytes) -> None:
    """Write a whole file (text as UTF-8 with ``\\n`` line ends) through :func:`atomic_output`.

    Raises
    ------
    RmmsInputError
        When it cannot be written; the earlier file is then left as it was.
    """
    raw = data.encode("utf-8") if isinstance(data, str) else data
    with atomic_output(path) as fh:
        fh.write(raw)


__all__ = [
    "STDIO",
    "OutputError",
    "RunFiles",
    "atomic_output",
    "atomic_path",
    "file_kind",
    "file_text",
    "io_reason",
    "open_input",
    "read_input",
    "write_file",
]
