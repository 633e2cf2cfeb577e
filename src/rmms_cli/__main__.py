"""The console entry point ``rmms`` (and ``python -m rmms_cli``): signal handlers and stream guards first, then the click group.

Importing this module catches SIGINT and SIGTERM at once, with the C signal
module and before anything else is loaded (numpy, click, even the ``signal``
module's enums take tens of milliseconds), so that a Ctrl-C or SIGTERM during
start-up ends the command like any other: one line, status 130 (see
:mod:`rmms_cli.process.signals`). Only the console script and ``python -m rmms_cli`` run it; the library never imports it.
"""

from __future__ import annotations

try:
    import _signal as _early_signal  # type: ignore[import-not-found]  # typeshed has no stub for the C module
except ImportError:  # pragma: no cover - an interpreter without the C module
    import signal as _early_signal

_EARLY: list[int] = []


def _remember(signum: int, frame: object) -> None:
    _EARLY.append(signum)


for _sig in (_early_signal.SIGINT, _early_signal.SIGTERM):
    _early_signal.signal(_sig, _remember)

import sys  # noqa: E402 - the signal handlers above come first, before any import

from rmms_cli.process import signals, streams  # noqa: E402 - after the signal handlers, as sys

signals.install(pending=_EARLY)


def run(args: list[str] | None = None) -> None:
    """Run ``rmms`` with ``args`` (default: ``sys.argv[1:]``) and exit with its status."""
    signals.install()
    streams.setup()
    code: int | None = 0
    try:
        from rmms_cli.cli.main import main

        main.main(args=args, prog_name="rmms")
    except SystemExit as exc:
        if exc.code is None or isinstance(exc.code, int):
            code = exc.code or 0
        else:  # sys.exit("message"): Python prints it and exits 1
            print(exc.code, file=sys.stderr)
            code = 1
    except BaseException as exc:  # what ends a command cleanly, or a bug (re-raised)
        code = streams.exit_status(exc)
        if code is None:
            raise
    with signals.protect():
        late = streams.finish()
    signals.finished()  # a signal during Python's shutdown is death by the signal, not a traceback
    sys.exit(late if late is not None else code)


if __name__ == "__main__":
    run()
