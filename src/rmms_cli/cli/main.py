"""The ``rmms`` command group. Every command lives in its own ``cmd_*.py`` file of this folder and is
imported only when it runs (``_LAZY``), so that ``rmms dh`` starts fast.

Every command ends the same way whatever goes wrong around it (see
:mod:`rmms_cli.process.signals` and :mod:`rmms_cli.process.streams`): Ctrl-C or
SIGTERM is one line and status 130, a write error on stdout one line and
status 2, a reader that went away status 141 without a word.
"""

from __future__ import annotations

import functools
import importlib
import importlib.util
from typing import Any

import click

from rmms_cli import __version__
from rmms_cli.process import signals, streams

#: command name -> "module:attribute" of its click command, imported on first use.
_LAZY: dict[str, str] = {
    "dh": "rmms_cli.cli.cmd_dh:dh_command",
    "fk": "rmms_cli.cli.cmd_fk:fk_command",
    "ik": "rmms_cli.cli.cmd_ik:ik",
    "experiment": "rmms_cli.cli.cmd_experiment:experiment",
    "import-urdf": "rmms_cli.cli.cmd_urdf:import_urdf",
    "urdf": "rmms_cli.cli.cmd_urdf:export_urdf",
    "plot": "rmms_cli.cli.cmd_plot:plot",
    "import-hrdf": "rmms_cli.cli.cmd_hrdf:import_hrdf",
    "hrdf": "rmms_cli.cli.cmd_hrdf:export_hrdf",
    "search": "rmms_cli.cli.cmd_search:search",
    "track": "rmms_cli.cli.cmd_track:track",
    "torque": "rmms_cli.cli.cmd_torque:torque",
    "catalog": "rmms_cli.cli.cmd_catalog:catalog",
}


def _starting(command: click.Command) -> click.Command:
    """Wrap a command's callback: when it begins, a signal received during start-up stops it (see signals.command_started).

    A command may have an attribute ``interrupt_report``: ``params -> reporter or None``,
    the words of an interruption for these parameters (a batch run: its summary line).
    """
    if getattr(command, "_rmms_starting", False) or command.callback is None:
        return command
    callback = command.callback
    make_report = getattr(command, "interrupt_report", None)

    @functools.wraps(callback)
    def run(*args: Any, **kwargs: Any) -> Any:
        signals.command_started(make_report(kwargs) if make_report is not None else None)
        return callback(*args, **kwargs)

    command.callback = run
    command._rmms_starting = True  # type: ignore[attr-defined]  # marks a command wrapped once
    return command


class _LazyGroup(click.Group):
    def list_commands(self, ctx: click.Context) -> list[str]:
        available = [name for name, target in _LAZY.items() if importlib.util.find_spec(target.split(":")[0])]
        return sorted(set(super().list_commands(ctx)) | set(available))

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        if name in _LAZY:
            module, attr = _LAZY[name].split(":")
            if importlib.util.find_spec(module) is None:
                return None
            return _starting(getattr(importlib.import_module(module), attr))
        command = super().get_command(ctx, name)
        return _starting(command) if command is not None else None

    def invoke(self, ctx: click.Context) -> Any:
        try:
            return super().invoke(ctx)
        except (signals.Interrupted, KeyboardInterrupt, OSError) as exc:
            code = streams.exit_status(exc)
            if code is None:
                raise
        raise click.exceptions.Exit(code)


def _ik_backend() -> str:
    """The IK backend that solves use (``rmms_cli.ik.backend``), for ``--version``: numba is imported, nothing compiled."""
    from rmms_cli import ik
    from rmms_cli.errors import RmmsInputError

    try:
        name = ik.backend()
    except RmmsInputError as exc:
        return f"IK backend: none, {exc}"
    if name == "numba":
        import numba

        return f"IK backend: numba {numba.__version__}"
    if ik.requested_backend()[0] == "numpy":
        return f"IK backend: numpy, as {ik.BACKEND_ENV} asks"
    if importlib.util.find_spec("numba") is not None:
        return "IK backend: numpy; numba is installed but cannot be used"
    return "IK backend: numpy; pip install numba for the compiled one"


def _version(ctx: click.Context, _param: click.Parameter, value: bool) -> None:
    """``--version``: the version of rmms and its IK backend."""
    if not value or ctx.resilient_parsing:
        return
    click.echo(f"rmms, version {__version__} ({_ik_backend()})")
    ctx.exit()


@click.group(cls=_LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--version", is_flag=True, expose_value=False, is_eager=True, callback=_version,
              help="Show the version and exit.")
def main() -> None:
    """Kinematics of reconfigurable modular manipulators (Kelmar & Khosla).

    CONFIG is an assembly YAML file (or a URDF or HEBI HRDF file). Exit status:
    0 success, 2 invalid input (or output that cannot be written), 3 inverse
    kinematics did not reach the target (search: no arm reaches every target;
    track: the run stopped at a jump or a point not reached), 130 interrupted
    (Ctrl-C, SIGTERM; a batch run, a search or a track keeps every finished
    row), 141 the reader of stdout went away.
    """

