"""The ``rmms`` command line: ``rmms dh``, ``rmms fk`` and the commands registered in ``_LAZY``.

Commands other than ``dh`` and ``fk`` live in their own ``cmd_*.py`` files and
are imported only when used, so that ``rmms dh`` starts fast.
"""

from __future__ import annotations

import importlib
import importlib.util
import math

import click
import numpy as np

from . import __version__
from .cli_common import (
    Arm,
    UserError,
    clean,
    config_options,
    console,
    echo_json,
    fmt_number,
    joint_values_option,
    limit_violations,
    load_arm,
    matrix_table,
    user_errors,
    warn,
)

#: command name -> "module:attribute" of its click command, imported on first use.
_LAZY: dict[str, str] = {
    "ik": "rmms_cli.cmd_ik:ik",
    "experiment": "rmms_cli.cmd_experiment:experiment",
    "import-urdf": "rmms_cli.cmd_urdf:import_urdf",
    "urdf": "rmms_cli.cmd_urdf:export_urdf",
    "plot": "rmms_cli.cmd_plot:plot",
}


class _LazyGroup(click.Group):
    def list_commands(self, ctx: click.Context) -> list[str]:
        available = [name for name, target in _LAZY.items() if importlib.util.find_spec(target.split(":")[0])]
        return sorted(set(super().list_commands(ctx)) | set(available))

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        if name in _LAZY:
            module, attr = _LAZY[name].split(":")
            if importlib.util.find_spec(module) is None:
                return None
            return getattr(importlib.import_module(module), attr)
        return super().get_command(ctx, name)


@click.group(cls=_LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="rmms")
def main() -> None:
    """Kinematics of reconfigurable modular manipulators (Kelmar & Khosla).

    CONFIG is an assembly YAML file (or a URDF file). Exit status: 0 success,
    2 invalid input, 3 inverse kinematics did not reach the target, 130 a
    batch run (--targets, --q-file) was interrupted.
    """


def _fmt(x: float, digits: int = 6) -> str:
    return fmt_number(x, digits)


def _dh_rows(arm: Arm, dh) -> list[list[str]]:
    rows = []
    for i in range(dh.n_joints):
        prismatic = bool(dh.prismatic[i])
        theta = math.degrees(dh.theta[i])
        if prismatic:
            theta_s = _fmt(theta, 4)
            d_s = f"q{i + 1}" + (f" {'+' if dh.d[i] >= 0 else '-'} {_fmt(abs(dh.d[i]))}" if dh.d[i] != 0 else "")
        else:
            theta_s = f"q{i + 1}" + (f" {'+' if theta >= 0 else '-'} {_fmt(abs(theta), 4)}" if theta != 0 else "")
            d_s = _fmt(dh.d[i])
        lo, hi = dh.limits[i]
        if np.isfinite(lo) or np.isfinite(hi):
            conv = (lambda v: v) if prismatic else math.degrees
            limits = f"[{conv(lo):.6g}, {conv(hi):.6g}]"
        else:
            limits = "none"
        rows.append(
            [
                str(i + 1),
                arm.chain.joint_names[i],
                "P" if prismatic else "R",
                theta_s,
                d_s,
                _fmt(dh.a[i]),
                _fmt(math.degrees(dh.alpha[i]), 4),
                dh.cases[i] if dh.cases else "",
                limits,
            ]
        )
    return rows


def _print_dh(arm: Arm, dh) -> None:
    from rich.table import Table

    modified = dh.convention == "modified"
    title = f"{arm.assembly.name}: {'modified (Craig)' if modified else 'standard'} DH parameters"
    table = Table(title=title)
    for col, just in [
        ("i", "right"),
        ("joint", "left"),
        ("type", "center"),
        ("θ (deg)", "right"),
        ("d (m)", "right"),
        ("a_{i-1} (m)" if modified else "a (m)", "right"),
        ("α_{i-1} (deg)" if modified else "α (deg)", "right"),
        ("axes i, i+1" if not modified else "case", "left"),
        ("limits (deg | m)", "right"),
    ]:
        table.add_column(col, justify=just)
    for row in _dh_rows(arm, dh):
        table.add_row(*row)
    out = console()
    out.print(table)
    out.print(matrix_table(dh.base, "base: world -> DH frame 0"))
    out.print(matrix_table(dh.tool, f"tool: DH frame {dh.n_joints} -> tool point"))


def dh_json(arm: Arm, dh) -> dict:
    """The ``rmms dh --json`` object (SI units)."""
    return {
        "name": arm.assembly.name,
        "convention": dh.convention,
        "base": dh.base,
        "tool": dh.tool,
        "joints": [
            {"type": t, "theta": dh.theta[i], "d": dh.d[i], "a": dh.a[i], "alpha": dh.alpha[i]}
            for i, t in enumerate(dh.joint_types())
        ],
    }


@main.command("dh")
@click.argument("config", type=click.Path(dir_okay=False))
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object (SI units) instead of tables.")
@click.option(
    "--convention",
    type=click.Choice(["standard", "modified"]),
    default="standard",
    show_default=True,
    help="'modified' also prints the equivalent modified (Craig) table; with --json, prints only it.",
)
@config_options
@user_errors
def dh_command(config: str, as_json: bool, convention: str, urdf_base: str | None, urdf_tip: str | None) -> None:
    """Print the DH table generated from the modules of CONFIG."""
    from .dh_table import to_modified

    arm = load_arm(config, urdf_base, urdf_tip)
    table = to_modified(arm.dh) if convention == "modified" else arm.dh
    if as_json:
        echo_json(dh_json(arm, table))
        return
    _print_dh(arm, arm.dh)
    if convention == "modified":
        _print_dh(arm, table)


def pose_summary(T: np.ndarray) -> dict:
    """position, rpy (URDF convention) and quaternion [w, x, y, z] of a pose (SI)."""
    from .se3 import matrix_to_quaternion, matrix_to_rpy

    return {
        "T": T,
        "position": T[:3, 3],
        "rpy": matrix_to_rpy(T[:3, :3]),
        "quaternion": matrix_to_quaternion(T[:3, :3]),
    }


@main.command("fk")
@click.argument("config", type=click.Path(dir_okay=False))
@click.option("--q", "q_text", metavar='"q1 q2 ..."', help="Joint values: degrees (revolute) and metres (prismatic). Default: home (all 0).")
@click.option("--rad", is_flag=True, help="Revolute values in --q are radians.")
@click.option("--frames", is_flag=True, help="Also list every DH frame.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object (SI units).")
@click.option("--q-file", type=click.Path(dir_okay=False), help="CSV or JSON Lines file of joint vectors: batch FK, one result per row.")
@click.option("-o", "--output", type=click.Path(dir_okay=False), help="With --q-file: write results here (CSV if it ends in .csv, else JSON Lines).")
@click.option(
    "--on-error",
    type=click.Choice(["fail", "skip"]),
    default=None,
    help="With --q-file: stop at the first bad row (fail, default) or skip bad rows and list them at the end.",
)
@click.option("--resume", is_flag=True, help="With --q-file -o FILE: continue an interrupted run from the rows already in FILE.")
@click.option("--chunk-size", type=int, default=None, metavar="N", help="With --q-file: rows computed and written together (default 256).")
@config_options
@user_errors
def fk_command(
    config: str,
    q_text: str | None,
    rad: bool,
    frames: bool,
    as_json: bool,
    q_file: str | None,
    output: str | None,
    on_error: str | None,
    resume: bool,
    chunk_size: int | None,
    urdf_base: str | None,
    urdf_tip: str | None,
) -> None:
    """Pose of the tool of CONFIG at joint values --q, computed from the DH table.

    With --q-file, a batch: one result per row, streamed to stdout or -o FILE;
    exit status 130 when interrupted (the output keeps every finished row).
    """
    from .fk import dh_frames, fk

    if q_file is None:
        for name, given in (("-o/--output", output is not None), ("--on-error", on_error is not None),
                            ("--resume", resume), ("--chunk-size", chunk_size is not None)):
            if given:
                raise UserError(f"{name} goes with --q-file")
    elif q_text is not None:
        raise UserError("give either --q or --q-file, not both")
    elif frames or as_json:
        raise UserError("--frames and --json are for a single --q; --q-file always writes JSON Lines or CSV")
    arm = load_arm(config, urdf_base, urdf_tip)
    if q_file is not None:
        from .batch import DEFAULT_CHUNK_SIZE, batch_fk

        code = batch_fk(
            arm,
            q_file,
            output,
            rad=rad,
            on_error=on_error or "fail",
            resume=resume,
            chunk_size=DEFAULT_CHUNK_SIZE if chunk_size is None else chunk_size,
        )
        if code:
            raise SystemExit(code)
        return
    q = joint_values_option(arm, q_text, "--q", rad)
    for line in limit_violations(arm, q):
        warn(line)
    T = fk(arm.dh, q)
    summary = pose_summary(T)
    if as_json:
        obj = {"q": q, **summary}
        if frames:
            obj["frames"] = dh_frames(arm.dh, q)[:-1]
        echo_json(obj)
        return
    out = console()
    out.print(f"[bold]{arm.assembly.name}[/bold]: tool pose at q = {_fmt_q(arm, q)}")
    out.print(matrix_table(T, "T (world -> tool, m)"))
    p, rpy, quat = summary["position"], np.degrees(summary["rpy"]), summary["quaternion"]
    out.print(f"position (m):         {'  '.join(_fmt(v) for v in p)}")
    out.print(f"roll pitch yaw (deg): {'  '.join(_fmt(v, 4) for v in rpy)}")
    out.print(f"quaternion (w x y z): {'  '.join(_fmt(v) for v in quat)}")
    if frames:
        from rich.table import Table

        from .se3 import matrix_to_rpy

        table = Table(title="DH frames (world)")
        for col in ["frame", "x (m)", "y (m)", "z (m)", "roll", "pitch", "yaw (deg)"]:
            table.add_column(col, justify="right")
        F = dh_frames(arm.dh, q)
        for i, Fi in enumerate(F):
            label = "tool" if i == len(F) - 1 else f"{{i={i}}}"
            r = np.degrees(matrix_to_rpy(Fi[:3, :3]))
            table.add_row(label, *(_fmt(v) for v in Fi[:3, 3]), *(_fmt(v, 3) for v in r))
        out.print(table)


def _fmt_q(arm: Arm, q: np.ndarray) -> str:
    parts = []
    for j, v in enumerate(q):
        parts.append(f"{v:.6g} m" if arm.chain.prismatic[j] else f"{math.degrees(v):.6g}°")
    return "[" + ", ".join(parts) + "]"


__all__ = ["main", "dh_json", "pose_summary", "clean"]


if __name__ == "__main__":
    main()
