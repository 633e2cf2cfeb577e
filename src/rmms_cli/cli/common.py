"""Helpers shared by the click commands: loading a config, parsing vectors, printing.

Everything here is at the edge: it turns :class:`RmmsInputError` into a click
error with exit status 2 and keeps rich out of the math.

Printing user text safely
    Every string that comes from a user's file or option (names, paths,
    values) is printed as plain text: never as rich markup (``[bold]``,
    ``[/x]``) or emoji codes, and never with raw control characters (terminal
    escape sequences are shown as ``\\x1b``). The mechanism is in one place:
    :func:`console` returns a console on which *every* string is plain, escaped
    text (markup and emoji are off, and its ``render_str``, which rich uses for
    every string it prints, in tables, titles and cells alike, escapes control
    characters). Styling is done with :func:`styled` (rich ``Text``, the parts
    escaped); free text on several lines with :func:`text_block`; one line on
    stderr with :func:`note` or :func:`report_written`; errors with
    :class:`UserError`, whose message is escaped and cut like every
    :class:`RmmsInputError`. A command prints nothing user-supplied any other way.
"""

from __future__ import annotations

import contextlib
import errno
import functools
import json
import math
import os
import re
import sys
from collections.abc import Callable, Iterable, Iterator, Sequence
from functools import wraps
from typing import TYPE_CHECKING, Any, cast

import click
import numpy as np

from rmms_cli.arm import Arm, joint_values_from_user, joint_values_to_user, limit_violations, load_arm  # noqa: F401 - the commands import them from here
from rmms_cli.cli.tables import print_table  # noqa: F401 - the commands import it from here
from rmms_cli.errors import (  # noqa: F401 - the commands import them from here
    EXIT_INTERRUPTED,
    EXIT_INVALID,
    EXIT_NOT_CONVERGED,
    MAX_SHOWN_CHARS,
    RmmsInputError,
    printable,
    shorten,
)
from rmms_cli.process import streams
from rmms_cli.spatial.notation import MAX_ABS_VALUE

if TYPE_CHECKING:
    from rich.console import Console, JustifyMethod, RenderableType
    from rich.segment import Segment
    from rich.table import Table
    from rich.text import Text


class UserError(click.ClickException):
    """A user's mistake: printed as one line ``Error: ...`` and exit status 2.

    The message is made safe here, whatever it quotes: control characters are
    escaped and a huge value is cut (as in :class:`RmmsInputError`).
    """

    exit_code = EXIT_INVALID

    def __init__(self, message: str):
        super().__init__(shorten(printable(message), 4 * MAX_SHOWN_CHARS))


def user_errors(func: Callable) -> Callable:
    """Decorator: turn :class:`RmmsInputError` raised by a command into :class:`UserError`.

    The command runs inside a :class:`rmms_cli.process.files.RunFiles`: every input it
    opens is recorded, and :func:`check_output` refuses an output that is one of them.
    """

    @wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        from rmms_cli.process.files import RunFiles

        try:
            with RunFiles():  # every input the command opens is recorded, for check_output
                return func(*args, **kwargs)
        except RmmsInputError as exc:
            raise UserError(str(exc)) from None

    return wrapper


def config_options(func: Callable) -> Callable:
    """The options every command that reads a config takes (``--base``/``--tip`` for URDF files)."""
    func = click.option("--tip", "urdf_tip", metavar="LINK", help="URDF only: last link of the chain.")(func)
    func = click.option("--base", "urdf_base", metavar="LINK", help="URDF only: first link of the chain.")(func)
    return func


_SPLIT = re.compile(r"[\s,;]+")

#: How to install an optional extra, in words that work from the package index and from a clone of rmms
#: (the distribution rmms_cli is not on the package index: an extra of it installs only from a clone).
PLOT_INSTALL_HINT = "pip install matplotlib (or, from a clone of rmms: pip install '.[plot]')"
FAST_INSTALL_HINT = "pip install numba (or, from a clone of rmms: pip install '.[fast]')"


#: The arguments of rmms_cli.ik (IKOptions fields, ``q0``) and the flags of ``rmms ik`` that set them: the library's
#: errors name the argument, the command line's the flag (:func:`flag_errors`).
IK_FLAGS = {
    "method": "--method", "eps": "--eps", "max_iter": "--max-iter", "mu": "--mu", "lambda0": "--lambda0",
    "damping": "--damping", "task": "--task", "restarts": "--restarts", "seed": "--seed", "max_step": "--max-step",
    "q0": "--q0",
}
_FLAG_PHRASES = (("applies to method sr only", "applies to --method sr only"),)


def as_flag_error(exc: RmmsInputError, flags: dict[str, str] = IK_FLAGS) -> RmmsInputError:
    """The error of a library call as the command line says it: its source (an argument name) as the flag."""
    if exc.source not in flags:
        return exc
    message = exc.message
    for phrase, flagged in _FLAG_PHRASES:
        message = message.replace(phrase, flagged)
    return RmmsInputError(message, source=flags[exc.source], key_path=exc.key_path)


@contextlib.contextmanager
def flag_errors(flags: dict[str, str] = IK_FLAGS) -> Iterator[None]:
    """Context: an RmmsInputError raised inside that names a library argument is re-raised naming its flag."""
    try:
        yield
    except RmmsInputError as exc:
        raise as_flag_error(exc, flags) from None


def parse_numbers(text: str, option: str, count: int | None = None, what: str = "numbers") -> np.ndarray:
    """Parse ``"1 2, 3"`` into floats; ``count`` is the required length.

    Raises
    ------
    RmmsInputError
        Naming the option, for a value that is not a number, not finite or
        larger than :data:`rmms_cli.limits.MAX_ABS_VALUE` in magnitude,
        or for the wrong number of values.
    """
    items = [t for t in _SPLIT.split(text.strip()) if t]
    values = []
    for k, item in enumerate(items):
        try:
            x = float(item)
        except ValueError:
            raise RmmsInputError(f"value {k + 1} ({item!r}) is not a number", source=option) from None
        if not math.isfinite(x):
            raise RmmsInputError(f"value {k + 1} ({item!r}) is not finite", source=option) from None
        if abs(x) > MAX_ABS_VALUE:
            raise RmmsInputError(f"value {k + 1} ({item!r}) is larger than the limit of {MAX_ABS_VALUE:g} in magnitude", source=option)
        values.append(x)
    if count is not None and len(values) != count:
        raise RmmsInputError(f"expected {count} {what}, got {len(values)}", source=option)
    return np.array(values, dtype=float)


def joint_values_option(arm: Arm, text: str | None, option: str = "--q", radians: bool = False) -> np.ndarray:
    """A ``--q``-style option -> SI joint values (N,); the home position (zeros) when ``text`` is None.

    Revolute values are degrees unless ``radians``; prismatic values are metres. Raises
    RmmsInputError naming the option when the count or a value is wrong.
    """
    if text is None:
        return np.zeros(arm.n)
    values = parse_numbers(text, option, arm.n, "joint values")
    return joint_values_from_user(arm, values, radians)


def start_option(arm: Arm, text: str | None, radians: bool) -> np.ndarray | None:
    """``--q0`` of ``rmms ik`` and ``rmms track``: SI joint values (N,), or None when not given. A value outside
    its joint's limits is a warning (the solver brings the start inside them)."""
    if text is None:
        return None
    q0 = joint_values_from_user(arm, parse_numbers(text, "--q0", arm.n, "joint values (deg | m)"), radians)
    for line in limit_violations(arm, q0):
        warn(f"--q0: {line}; the start is brought inside the limits")
    return q0


def clean(x: Any) -> Any:
    """Arrays and numpy scalars -> plain lists/floats for JSON; -0.0 becomes 0.0."""
    if isinstance(x, np.ndarray):
        return clean(x.tolist())
    if isinstance(x, (list, tuple)):
        return [clean(v) for v in x]
    if isinstance(x, dict):
        return {k: clean(v) for k, v in x.items()}
    if isinstance(x, (np.bool_, bool)):
        return bool(x)
    if isinstance(x, (np.integer, int)):
        return int(x)
    if isinstance(x, (np.floating, float)):
        return float(x) + 0.0
    return x


def dumps(obj: Any) -> str:
    """One-line JSON, never with NaN or inf (raising instead is a bug, not a user error)."""
    return json.dumps(clean(obj), allow_nan=False)


def echo_json(obj: Any) -> None:
    click.echo(dumps(obj))


@functools.cache
def _safe_console_class() -> type:
    from rich.console import Console
    from rich.segment import Segment
    from rich.text import Text

    def safe(text: str) -> bool:
        return text.isprintable() or text.replace("\n", "").isprintable()

    class SafeConsole(Console):
        """A console on which every string is plain text: no markup, no emoji codes, control characters escaped.

        Strings are escaped before layout (:meth:`render_str`), and so is a ``Text`` built
        elsewhere (``Text(name)`` keeps control characters); whatever else reaches the output
        (a segment of a third-party renderable) is escaped as it is rendered.
        """

        def render_str(self, text: str, **kwargs: Any) -> Text:
            kwargs["markup"] = False
            kwargs["emoji"] = False
            text = printable(text)
            if not streams.is_utf(self.encoding):
                text = streams.ascii_text(text)  # before rich measures it: tables stay aligned
            return super().render_str(text, **kwargs)

        def on_broken_pipe(self) -> None:
            # rich exits with status 1 here; rmms ends every command alike (see rmms_cli.process.streams): 141.
            exc = BrokenPipeError(errno.EPIPE, "Broken pipe")
            exc.rmms_stream = "stderr" if self.stderr else "stdout"  # type: ignore[attr-defined]  # the stream's name, carried by the error
            raise exc

        def render(self, renderable: Any, options: Any = None) -> Iterable[Segment]:
            if isinstance(renderable, Text) and not safe(renderable.plain):
                renderable = Text(
                    printable(renderable.plain, keep_newlines=True),
                    style=renderable.style,
                    justify=renderable.justify,
                    overflow=renderable.overflow,
                    no_wrap=renderable.no_wrap,
                    end=renderable.end,
                )
            for segment in super().render(renderable, options):
                if segment.control is None and not safe(segment.text):
                    segment = Segment(printable(segment.text, keep_newlines=True), segment.style)
                yield segment

    return SafeConsole


def console(stderr: bool = False) -> Console:
    """The rich console of the commands (imported lazily: rich is only needed for human output).

    Every string printed on it, in any table, title or cell, is shown as text
    (see the module docstring). Piped output (files, CI logs) is 120 columns wide.
    """
    cls = _safe_console_class()
    options = dict(stderr=stderr, highlight=False, soft_wrap=False, markup=False, emoji=False)
    con = cls(**options)
    if not con.is_terminal:
        # Piped output (files, CI logs) is not limited to 80 columns: keep tables on one line each.
        con = cls(width=120, **options)
    elif con.is_dumb_terminal:
        # rich takes a dumb terminal (TERM=dumb) to be 80x25, whatever COLUMNS or the terminal says.
        width, height = _terminal_size(sys.stderr if stderr else sys.stdout)
        con = cls(width=width, height=height, **options)
    return con


def _terminal_size(stream: Any) -> tuple[int, int]:
    """Columns and lines of a terminal: COLUMNS and LINES when they are numbers, else what the terminal reports,
    else 80 x 25."""

    try:
        columns, lines = os.get_terminal_size(stream.fileno())
    except (AttributeError, ValueError, OSError):
        columns, lines = 0, 0
    env = [os.environ.get(name, "") for name in ("COLUMNS", "LINES")]
    columns = int(env[0]) if env[0].isdigit() and int(env[0]) > 0 else columns or 80
    lines = int(env[1]) if env[1].isdigit() and int(env[1]) > 0 else lines or 25
    return columns, lines


def styled(*parts: str | tuple[str, str]) -> Text:
    """A line of rich ``Text`` from plain parts and ``(text, style)`` pairs; every text is escaped, never markup.

    ``styled((name, "bold"), ": tool pose")`` is the safe form of ``f"[bold]{name}[/bold]: tool pose"``.
    """
    from rich.text import Text

    text = Text()
    for part in parts:
        if isinstance(part, tuple):
            text.append(printable(part[0]), style=part[1])
        else:
            text.append(printable(part))
    return text


def text_block(text: str) -> Text:
    """Free text from a file (a description) as rich ``Text``: its line breaks kept, other control characters escaped."""
    from rich.text import Text

    return Text(printable(text, keep_newlines=True))


def new_table(title: str | None = None, columns: Sequence[tuple[str, str] | str] = (), **kwargs: Any) -> Table:
    """A rich table whose cells never lose data to the terminal width: a cell too wide folds onto more lines.

    ``columns`` are ``(header, justify)`` pairs or headers (right-justified).
    """
    from rich.table import Table

    table = Table(title=title, **kwargs)
    for col in columns:
        header, justify = (col, "right") if isinstance(col, str) else col
        table.add_column(header, justify=cast("JustifyMethod", justify), overflow="fold")
    return table


def natural_width(out: Console, renderable: RenderableType) -> int:
    """The width ``renderable`` takes when nothing has to wrap (rich's own measure is capped at the console width)."""
    return out.measure(renderable, options=out.options.update_width(1 << 20)).maximum


_UNSAFE_IN_FILE_NAME = re.compile(r"[^A-Za-z0-9._-]+")


def file_stem(name: str, limit: int = 100) -> str:
    """A name from a user's file made safe as a file name: no separator, no '..', no control character.

    Characters other than letters, digits, ``.``, ``_`` and ``-`` become ``_``; leading dots are
    dropped and the result is cut to ``limit`` characters (``"../../etc/x"`` -> ``"_.._etc_x"``).
    """
    stem = _UNSAFE_IN_FILE_NAME.sub("_", str(name)).lstrip(".")[:limit]
    return stem or "_"


#: The line said once when a batch or a search solves IK on the numpy backend because numba is missing. The
#: speed-up is that of ``rmms ik --targets`` per target, numba over numpy (measured: see docs/batch.md).
NUMPY_BACKEND_NOTE = (
    "note: IK runs on the numpy backend; pip install numba (or '.[fast]' from a clone of rmms) for the compiled "
    "one, about 20-40x faster per target in a batch"
)
_NOTED: set[str] = set()


def numba_missing() -> bool:
    """Whether IK with ``backend="auto"`` runs on numpy because numba cannot be used (not because RMMS_IK_BACKEND
    asks for numpy)."""
    from rmms_cli.ik import backend, requested_backend

    return requested_backend()[0] != "numpy" and backend() == "numpy"


def note_numpy_backend() -> None:
    """Say :data:`NUMPY_BACKEND_NOTE` on stderr, once per run, when :func:`numba_missing`."""
    if "numpy-backend" not in _NOTED and numba_missing():
        _NOTED.add("numpy-backend")
        note(NUMPY_BACKEND_NOTE)


def note(message: str) -> None:
    """One line on stderr, made safe (control characters escaped, long values cut)."""
    click.echo(shorten(printable(message), 4 * MAX_SHOWN_CHARS), err=True)


def report_written(path: str, what: str) -> None:
    """The line every command prints on stderr after writing a file: ``wrote PATH: WHAT``."""
    note(f"wrote {path}: {what}")


def warn(message: str) -> None:
    """A warning line on stderr."""
    note(f"Warning: {message}")


def matrix_table(M: np.ndarray, title: str, digits: int = 6) -> Table:
    """A rich table showing a matrix (the title is printed as text)."""
    from rich.table import Table

    table = Table(title=title, show_header=False, box=None, pad_edge=False)
    for _ in range(M.shape[1]):
        table.add_column(justify="right", overflow="fold")
    for row in M:
        table.add_row(*(fmt_number(v, digits) for v in row))
    return table


def fmt_number(x: float, digits: int = 6) -> str:
    """Fixed-point text of x without a '-0.000' for tiny negatives."""
    return f"{round(float(x), digits) + 0.0:.{digits}f}"


def stdout_is_broken() -> bool:
    try:
        sys.stdout.flush()
        return False
    except BrokenPipeError:
        return True
