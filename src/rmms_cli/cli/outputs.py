"""The output files of the commands: ``-o -``, and every output name checked before any work, then written whole.

A skin over :mod:`rmms_cli.process.files` (the policy: docs/security.md, "Output files"): the names
are checked against the run's inputs and other outputs (:func:`check_output`), text files and pictures
are written through a temporary file and ``os.replace``, and every refusal or write error becomes one
:class:`~rmms_cli.cli.common.UserError` line (exit 2).
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Iterator

import click

from rmms_cli.cli.common import UserError
from rmms_cli.errors import RmmsInputError

#: What ``-o -`` means, said in the help of every ``-o/--output`` that takes it.
STDOUT_DASH_HELP = "- is stdout"


def stdout_dash(_ctx: click.Context | None, _param: click.Parameter | None, value: str | None) -> str | None:
    """Click callback of an ``-o/--output`` whose default is stdout: ``-o -`` is the same as no ``-o`` (None).

    Every command that writes a file to ``-o`` or else to stdout takes its ``-o`` through
    this one function, so ``-`` never becomes a file named ``-``.
    """
    return None if value == "-" else value


def check_output(path: str | None, what: str = "-o/--output", *, stream_ok: bool = True, new_directory: bool = False) -> str | None:
    """Check an output name before any work starts (:meth:`rmms_cli.process.files.RunFiles.output`).

    Against every input the command has opened so far and every output it has
    checked: the same file (symlinks and hard links included), a directory, a
    symbolic link, a missing directory are refused with one line (exit 2).
    Returns the name (None for stdout).
    """
    from rmms_cli.process.files import RunFiles

    run = RunFiles.current() or RunFiles()
    return run.output(path, what, stream_ok=stream_ok, new_directory=new_directory)


@contextlib.contextmanager
def _output_errors(output: str, what: str) -> Iterator[None]:
    from rmms_cli.process.files import OutputError

    try:
        yield
    except OutputError as exc:
        raise UserError(f"-o/--output {output}: cannot write the {what}: {exc.reason}") from None
    except RmmsInputError as exc:
        raise UserError(f"-o/--output {exc}") from None


def check_text_output(output: str | None, what: str) -> None:
    """:func:`check_output` for the ``-o`` of :func:`write_text_output`, before the text is made (the same messages)."""
    if output is not None:
        with _output_errors(output, what):
            check_output(output)


def write_text_output(text: str, output: str | None, what: str) -> None:
    """Write a whole text file to ``output`` (or stdout when None); an unwritable path is a user error.

    ``what`` names the content for the message ("URDF", "HRDF", "assembly YAML"). The
    name is checked (:func:`check_output`), then the file is written through a temporary
    file and ``os.replace`` (:func:`rmms_cli.process.files.write_file`): on a full disk
    the earlier file is left as it was.
    """
    from rmms_cli.process.files import write_file

    if output is None:
        click.echo(text, nl=False)
        return
    with _output_errors(output, what):
        check_output(output)
        write_file(output, text)


#: Picture formats every ``--plot`` and ``rmms plot -o`` write (matplotlib reads the format from the suffix).
PICTURE_FORMATS = (".png", ".svg", ".pdf")


def check_picture_output(path: str | None, option: str) -> str | None:
    """Check a picture's file name before any work: a known suffix (:data:`PICTURE_FORMATS`), then :func:`check_output`.

    A name without a suffix is refused (matplotlib would write ``NAME.png`` beside it).
    """
    if path is None:
        return None
    suffix = os.path.splitext(path)[1].lower()
    if suffix not in PICTURE_FORMATS:
        raise UserError(f"{option} {path}: unknown picture format {suffix or '(none)'!r}; use {', '.join(PICTURE_FORMATS[:-1])} or {PICTURE_FORMATS[-1]}")
    try:
        return check_output(path, option)
    except RmmsInputError as exc:
        raise UserError(f"{option} {exc}") from None


def write_picture(path: str, option: str, render: Callable[[str], None]) -> None:
    """Draw a picture into ``path`` through a temporary file and ``os.replace``: ``render(name)`` saves it to ``name``.

    A write error (a full disk) is one line naming ``option``; the earlier file is left as it was.
    """
    from rmms_cli.process.files import OutputError, atomic_path

    check_picture_output(path, option)
    try:
        with atomic_path(path) as name:
            render(name)
    except OutputError as exc:
        raise UserError(f"{option} {path}: cannot write the picture: {exc.reason}") from None
