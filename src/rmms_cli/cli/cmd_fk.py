"""``rmms fk``: the tool pose at given joint values, one vector or a file of them."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import click
import numpy as np

from rmms_cli.cli.common import (
    Arm,
    UserError,
    config_options,
    console,
    echo_json,
    fmt_number,
    joint_values_option,
    limit_violations,
    load_arm,
    matrix_table,
    new_table,
    print_table,
    styled,
    user_errors,
    warn,
)
from rmms_cli.cli.outputs import (
    STDOUT_DASH_HELP,
    stdout_dash,
)

if TYPE_CHECKING:
    from rmms_cli.process.signals import Reporter


def _fmt(x: float, digits: int = 6) -> str:
    return fmt_number(x, digits)


def pose_summary(T: np.ndarray) -> dict:
    """position, rpy (URDF convention) and quaternion [w, x, y, z] of a pose (SI)."""
    from rmms_cli.spatial.se3 import matrix_to_quaternion, matrix_to_rpy

    return {
        "T": T,
        "position": T[:3, 3],
        "rpy": matrix_to_rpy(T[:3, :3]),
        "quaternion": matrix_to_quaternion(T[:3, :3]),
    }


@click.command("fk")
@click.argument("config", type=click.Path(dir_okay=False))
@click.option("--q", "q_text", metavar='"q1 q2 ..."', help="Joint values: degrees (revolute) and metres (prismatic). Default: home (all 0).")
@click.option("--rad", is_flag=True, help="Revolute values in --q are radians.")
@click.option("--frames", is_flag=True, help="Also list every DH frame.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object (SI units).")
@click.option("--q-file", type=click.Path(dir_okay=False), help="CSV or JSON Lines file of joint vectors: batch FK, one result per row.")
@click.option("-o", "--output", type=click.Path(dir_okay=False), callback=stdout_dash,
              help=f"With --q-file: write results here (CSV if it ends in .csv, else JSON Lines; {STDOUT_DASH_HELP}).")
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
    from rmms_cli.kinematics.fk import dh_frames, fk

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
        from rmms_cli.batch.jobs import DEFAULT_CHUNK_SIZE, batch_fk
        from rmms_cli.cli.progress import progress_bar

        code = batch_fk(
            arm,
            q_file,
            output,
            rad=rad,
            on_error=on_error or "fail",
            resume=resume,
            chunk_size=DEFAULT_CHUNK_SIZE if chunk_size is None else chunk_size,
            progress=progress_bar,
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
    out.print(styled((arm.assembly.name, "bold"), f": tool pose at q = {_fmt_q(arm, q)}"))
    print_table(out, matrix_table(T, "T (world -> tool, m)"))
    p, rpy, quat = summary["position"], np.degrees(summary["rpy"]), summary["quaternion"]
    out.print(f"position (m):         {'  '.join(_fmt(v) for v in p)}")
    out.print(f"roll pitch yaw (deg): {'  '.join(_fmt(v, 4) for v in rpy)}")
    out.print(f"quaternion (w x y z): {'  '.join(_fmt(v) for v in quat)}")
    if frames:
        from rmms_cli.spatial.se3 import matrix_to_rpy

        table = new_table("DH frames (world)", ["frame", "x (m)", "y (m)", "z (m)", "roll", "pitch", "yaw (deg)"])
        F = dh_frames(arm.dh, q)
        for i, Fi in enumerate(F):
            label = "tool" if i == len(F) - 1 else f"{{i={i}}}"
            r = np.degrees(matrix_to_rpy(Fi[:3, :3]))
            table.add_row(label, *(_fmt(v) for v in Fi[:3, 3]), *(_fmt(v, 3) for v in r))
        print_table(out, table)


def _fmt_q(arm: Arm, q: np.ndarray) -> str:
    parts = []
    for j, v in enumerate(q):
        parts.append(f"{v:.6g} m" if arm.chain.prismatic[j] else f"{math.degrees(v):.6g}°")
    return "[" + ", ".join(parts) + "]"


def _interrupt_report(params: dict) -> Reporter | None:
    """The words of an interruption before the run starts: a batch run's summary line, else the plain line."""
    if params.get("q_file") is None:
        return None
    from rmms_cli.batch.jobs import fk_interrupt_reporter

    return fk_interrupt_reporter(params.get("output"))


fk_command.interrupt_report = _interrupt_report  # type: ignore[attr-defined]  # read by cli/main's wrapper
