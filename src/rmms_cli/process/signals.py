"""SIGINT and SIGTERM in the ``rmms`` process: one clean line and exit status 130, never a traceback or a cut line.

The console entry point (:mod:`rmms_cli.__main__`) calls :func:`install`
before it imports anything else, so a signal that comes while Python is still
importing numpy is not lost and does not print a traceback: during start-up
it is only remembered, and it stops the command as soon as the command begins
(:func:`command_started`), which then reports it in its own words (a batch
run: its summary line). From then on a signal raises :class:`Interrupted` at
once, except inside :func:`protect` (writing a chunk of output), where it is
raised at the end of the block. A second signal during start-up stops at once.

Library code that wants the same behaviour without the entry point (the batch
runner, when called from Python) uses :func:`handled`, which installs the
handlers for the duration of a block when nobody else did.

Python itself ignores SIGPIPE (a closed pipe is a ``BrokenPipeError``, see
:mod:`rmms_cli.process.streams`) and SIGXFSZ (a write beyond ``ulimit -f`` fails with
EFBIG instead of killing the process); :func:`install` keeps it that way.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from typing import Any

#: Exit status of an interrupted command (128 + SIGINT), the same for SIGTERM.
EXIT_INTERRUPTED = 130
#: The signals that stop a command.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)

Reporter = Callable[[int], int]


class Interrupted(BaseException):
    """Raised by SIGINT or SIGTERM (a BaseException, so that no ``except Exception`` swallows it)."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


class _State:
    def __init__(self) -> None:
        self.installed = False  # our handler is the process's handler
        self.deferring = False  # start-up: remember, do not raise
        self.critical = 0  # depth of protect() blocks
        self.pending: int | None = None
        self.reporter: Reporter | None = None
        self.done = False  # reported: further signals are ignored


_state = _State()


def _handler(signum: int, frame: Any) -> None:
    s = _state
    if s.done:
        return
    if s.critical or s.deferring:
        if s.pending is not None and s.deferring and not s.critical:
            raise Interrupted(s.pending)  # a second signal during start-up: stop now
        if s.pending is None:
            s.pending = signum
        return
    raise Interrupted(signum)


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def install(pending: list[int] | None = None) -> None:
    """Handle SIGINT and SIGTERM from now on, deferred until :func:`command_started` (for the entry point).

    ``pending``: signals already caught by an earlier handler (the first one counts).
    """
    if not _main_thread():
        return
    if not _state.installed:
        _state.deferring = True
    for sig in STOP_SIGNALS:
        signal.signal(sig, _handler)
    if hasattr(signal, "SIGXFSZ"):
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    _state.installed = True
    if pending and _state.pending is None:
        _state.pending = pending[0]


def command_started(reporter: Reporter | None = None) -> None:
    """A command's own code begins: from now on a signal stops it at once; one that came during start-up does now.

    ``reporter(signum) -> exit status`` prints the line of an interrupted
    command (a batch run: its summary); None: ``Interrupted by SIGINT``.
    """
    _state.reporter = reporter
    _state.deferring = False
    if _state.pending is not None and not _state.critical:
        signum, _state.pending = _state.pending, None
        raise Interrupted(signum)


def set_reporter(reporter: Reporter | None) -> None:
    """Change what :func:`report` prints (a batch run that has started reports its own counts)."""
    _state.reporter = reporter


@contextlib.contextmanager
def handled() -> Iterator[None]:
    """Inside the block SIGINT/SIGTERM raise :class:`Interrupted` (installing the handlers for the block if needed)."""
    if _state.installed or not _main_thread():
        command_started(_state.reporter)
        yield
        return
    old = {sig: signal.signal(sig, _handler) for sig in STOP_SIGNALS}
    _state.installed = True
    try:
        yield
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)
        _state.installed = False
        _state.pending = None


def finished() -> None:
    """The command is over (its status known, its output flushed): a signal from now on takes its default action.

    Python's shutdown (joining threads, flushing streams) runs after the entry point returns; a
    signal there must end the process as it would any finished program (death by the signal),
    not raise :class:`Interrupted` where nothing catches it ("Exception ignored" and a traceback).
    """
    if not _main_thread():
        return
    _state.done = True
    for sig in STOP_SIGNALS:
        signal.signal(sig, signal.SIG_DFL)
    _state.installed = False


@contextlib.contextmanager
def protect() -> Iterator[None]:
    """A block that a signal must not cut (writing lines): the signal is raised when the block ends."""
    _state.critical += 1
    try:
        yield
    finally:
        _state.critical -= 1
    if not _state.critical and not _state.deferring and _state.pending is not None:
        signum, _state.pending = _state.pending, None
        raise Interrupted(signum)


def signal_name(signum: int) -> str:
    """``SIGINT`` for 2."""
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


def report(signum: int) -> int:
    """Print the one line of an interrupted command (once) and return its exit status; later signals are ignored."""
    _state.done = True
    reporter, _state.reporter = _state.reporter, None
    if reporter is not None:
        return reporter(signum)
    try:
        print(f"Interrupted by {signal_name(signum)}", file=sys.stderr)
        sys.stderr.flush()
    except (OSError, ValueError):
        pass
    return EXIT_INTERRUPTED
