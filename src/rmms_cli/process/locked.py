"""A streamed, appendable output: locked for the whole run, written in whole lines, cut back when a write fails.

The ``-o`` of the batch commands, ``rmms search`` and ``rmms track`` (docs/security.md, "Outputs"; the
name itself is checked first, by :meth:`rmms_cli.process.files.RunFiles.output`). Locking uses
``fcntl.flock`` (Linux, macOS, BSD) or ``msvcrt.locking`` (Windows): the lock belongs to the open file
and goes away with the process, however it ends, so there is no stale lock file to clean up. Pure
standard library (layer 0).
"""

from __future__ import annotations

import contextlib
import errno
import os
import stat
import sys

from rmms_cli.errors import RmmsInputError
from rmms_cli.process.files import io_reason

#: Where ``msvcrt.locking`` puts its one-byte lock (far past any data, so reading and writing are unaffected).
_WINDOWS_LOCK_OFFSET = 0x7FFFFFFE


def lock_file(fd: int) -> str | None:
    """Take an exclusive, non-blocking lock on an open file: None when taken, ``"busy"``, or why locking is not possible."""
    if sys.platform == "win32":
        import msvcrt

        here = os.lseek(fd, 0, os.SEEK_CUR)
        try:
            os.lseek(fd, _WINDOWS_LOCK_OFFSET, os.SEEK_SET)
            msvcrt.locking(fd, msvcrt.LK_NBLCK, 1)  # type: ignore[attr-defined]  # Windows only
            return None
        except OSError as exc:
            return "busy" if exc.errno in (errno.EACCES, errno.EDEADLK) else io_reason(exc)
        finally:
            os.lseek(fd, here, os.SEEK_SET)
    import fcntl

    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        return None
    except OSError as exc:
        if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
            return "busy"
        return io_reason(exc)


#: The message of an output that another run holds.
LOCKED_MESSAGE = "another rmms run is writing to this file (it is locked); wait for it to finish or choose another output file"


class LockedOutput:
    """A streamed output file held under an exclusive lock for the whole run, written in whole lines.

    Use :meth:`open`, then :meth:`begin` once (it truncates the file to what
    ``--resume`` keeps; nothing in the file changes before), then
    :meth:`write` whole lines, then :meth:`close`. A write that fails (a full
    disk, ``ulimit -f``) is cut back: the file keeps only the lines written
    whole before it, and the OSError is raised. An existing FIFO or character
    device is written as a stream (no lock, no truncation).
    """

    def __init__(self, path: str, fd: int, regular: bool):
        self.path = path
        self.regular = regular
        self._fd: int | None = fd
        self.begun = False
        self.size = 0  #: bytes of whole lines in the file (after begin)

    @classmethod
    def open(cls, path: str, resume: bool = False) -> LockedOutput:
        """Open (create) and lock ``path``, without following a symbolic link to a regular file.

        Raises
        ------
        RmmsInputError
            When the file cannot be opened for writing, is locked by another
            run, or is not a regular file but ``resume`` asks to continue it.
        """
        try:
            st = os.stat(path)
            regular = stat.S_ISREG(st.st_mode)
        except FileNotFoundError:
            regular = True
        except OSError as exc:
            raise RmmsInputError(f"cannot write: {io_reason(exc)}", source=path) from None
        if resume and not regular:
            raise RmmsInputError("cannot resume: not a regular file", source=path)
        flags = os.O_WRONLY | getattr(os, "O_BINARY", 0) | getattr(os, "O_CLOEXEC", 0)
        if regular:
            flags |= os.O_CREAT | getattr(os, "O_NOFOLLOW", 0)
        try:
            fd = os.open(path, flags, 0o666)
        except OSError as exc:
            if exc.errno == errno.ELOOP:
                raise RmmsInputError("is a symbolic link; rmms does not write through links (name the file it points to)", source=path) from None
            raise RmmsInputError(f"cannot write: {io_reason(exc)}", source=path) from None
        if regular:
            why = lock_file(fd)
            if why == "busy":
                os.close(fd)
                raise RmmsInputError(LOCKED_MESSAGE, source=path)
            if why is not None:
                print(f"Warning: {path}: cannot lock the file ({why}); do not let two runs write to it at once", file=sys.stderr)
        return cls(path, fd, regular)

    def begin(self, keep_bytes: int = 0) -> None:
        """Truncate the file to its first ``keep_bytes`` (0: a fresh file) and get ready to append.

        Raises
        ------
        RmmsInputError
            When the file cannot be truncated.
        """
        if self.begun:
            return
        self.begun = True
        if self._fd is None or not self.regular:
            return
        try:
            os.ftruncate(self._fd, keep_bytes)
            os.lseek(self._fd, keep_bytes, os.SEEK_SET)
        except OSError as exc:
            raise RmmsInputError(f"cannot write: {io_reason(exc)}", source=self.path) from None
        self.size = keep_bytes

    def write(self, text: str) -> None:
        """Write whole lines, all of them or none (OSError on a write error, after cutting the file back)."""
        if self._fd is None:
            raise ValueError("write to a closed output")
        data = memoryview(text.encode("utf-8"))
        done = 0
        try:
            while done < len(data):
                done += os.write(self._fd, data[done:])
        except OSError as exc:
            if self.regular:
                with contextlib.suppress(OSError):
                    os.ftruncate(self._fd, self.size)
                    os.lseek(self._fd, self.size, os.SEEK_SET)
            if exc.filename is None:
                exc.filename = self.path
            raise
        self.size += done

    def close(self) -> None:
        """Close the file (releasing the lock)."""
        fd, self._fd = self._fd, None
        if fd is not None:
            with contextlib.suppress(OSError):
                os.close(fd)


__all__ = ["LOCKED_MESSAGE", "LockedOutput", "lock_file"]
