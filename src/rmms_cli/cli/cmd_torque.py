"""``rmms torque``: the joint torques that hold the arm at q (or move it), against each joint's effort limit."""

from __future__ import annotations

import math

import click
import numpy as np

from rmms_cli.cli.common import (
    EXIT_NOT_CONVERGED,
    Arm,
    UserError,
    config_options,
    console,
    echo_json,
    flag_errors,
    fmt_number,
    joint_values_option,
    limit_violations,
    load_arm,
    new_table,
    parse_numbers,
    print_table,
    styled,
    user_errors,
    warn,
)
from rmms_cli.cli.outputs import (
    STDOUT_DASH_HELP,
    stdout_dash,
)

#: The arguments of Arm.torque and the options that set them (errors name the option).
_FLAGS = {"q": "--q", "qd": "--qd", "qdd": "--qdd", "payload": "--payload", "gravity": "--gravity"}


def _unit(arm: Arm, j: int) -> str:
    return "N" if arm.chain.prismatic[j] else "N·m"


def _fmt(x: float) -> str:
    return f"{x + 0.0:.6g}"


@click.command("torque")
@click.argument("config", type=click.Path(dir_okay=False))
@click.option("--q", "q_text", metavar='"q1 q2 ..."', help="Joint values: degrees (revolute) and metres (prismatic). Default: home (all 0).")
@click.option("--qd", "qd_text", metavar='"..."', help="Joint velocities, deg/s and m/s (rad/s with --rad): inverse dynamics.")
@click.option("--qdd", "qdd_text", metavar='"..."', help="Joint accelerations, deg/s^2 and m/s^2 (rad/s^2 with --rad): inverse dynamics.")
@click.option("--rad", is_flag=True, help="Revolute values of --q, --qd and --qdd are radians.")
@click.option("--payload", type=float, default=None, metavar="KG", help="A payload of this mass held at the tool.")
@click.option("--payload-com", metavar='"x y z"', help="The payload's centre of mass in the tool frame, m. Default: the tool point.")
@click.option("--gravity", "gravity_text", metavar='"gx gy gz"', default=None, help="Gravity in the world frame, m/s^2. Default: 0 0 -9.81.")
@click.option("--json", "as_json", is_flag=True, help='Print one JSON object: {"q", "tau", "effort", "load", "ok"} (SI units).')
@click.option("--q-file", type=click.Path(dir_okay=False), help="CSV or JSON Lines file of joint vectors (as for rmms fk): one result per row.")
@click.option("-o", "--output", type=click.Path(dir_okay=False), callback=stdout_dash,
              help=f"With --q-file: write results here (CSV if it ends in .csv, else JSON Lines; {STDOUT_DASH_HELP}).")
@click.option("--on-error", type=click.Choice(["fail", "skip"]), default=None,
              help="With --q-file: stop at the first bad row (fail, default) or skip bad rows and list them at the end.")
@click.option("--resume", is_flag=True, help="With --q-file -o FILE: continue an interrupted run from the rows already in FILE.")
@click.option("--chunk-size", type=int, default=None, metavar="N", help="With --q-file: rows computed and written together (default 256).")
@config_options
@user_errors
def torque(
    config: str,
    q_text: str | None,
    qd_text: str | None,
    qdd_text: str | None,
    rad: bool,
    payload: float | None,
    payload_com: str | None,
    gravity_text: str | None,
    as_json: bool,
    q_file: str | None,
    output: str | None,
    on_error: str | None,
    resume: bool,
    chunk_size: int | None,
    urdf_base: str | None,
    urdf_tip: str | None,
) -> None:
    """The torque (N·m) or force (N) each joint of CONFIG must apply to hold it at --q against gravity,
    or, with --qd/--qdd, to move it (inverse dynamics), with its effort limit and the load in %.

    Every module after the first joint needs a mass (a catalog's `mass`, `com`, `inertia`; a URDF's
    <inertial>). Exit status 0 when every joint is within its effort limit, 3 when one is over it.

    With --q-file, a batch: one result per row (the keys of --json), streamed to stdout or -o FILE;
    exit status 3 when a row is over an effort limit, 130 when interrupted.
    """
    if payload_com is not None and payload is None:
        raise UserError("--payload-com goes with --payload")
    _check_batch_options(q_text, qd_text, qdd_text, as_json, q_file, output, on_error, resume, chunk_size)
    arm = load_arm(config, urdf_base, urdf_tip)
    q = joint_values_option(arm, q_text, "--q", rad)
    qd = None if qd_text is None else joint_values_option(arm, qd_text, "--qd", rad)
    qdd = None if qdd_text is None else joint_values_option(arm, qdd_text, "--qdd", rad)
    gravity = (0.0, 0.0, -9.81) if gravity_text is None else parse_numbers(gravity_text, "--gravity", 3, "numbers (m/s^2)")
    body = None
    if payload is not None:
        com = np.zeros(3) if payload_com is None else parse_numbers(payload_com, "--payload-com", 3, "numbers (m)")
        body = (payload, com)
    if q_file is not None:
        from rmms_cli.batch.runner import DEFAULT_CHUNK_SIZE
        from rmms_cli.batch.torque import batch_torque
        from rmms_cli.cli.progress import progress_bar

        with flag_errors(_FLAGS):
            code = batch_torque(arm, q_file, output, rad, payload=body, gravity=gravity, on_error=on_error or "fail", resume=resume,
                                chunk_size=DEFAULT_CHUNK_SIZE if chunk_size is None else chunk_size, progress=progress_bar, warn=warn)
        if code:
            raise SystemExit(code)
        return
    for line in limit_violations(arm, q):
        warn(line)
    with flag_errors(_FLAGS):
        tau = arm.torque(q, qd, qdd, body, gravity)
    effort = arm.effort
    load = arm.load(tau)
    over = [j for j in range(arm.n) if load[j] > 1.0]
    if as_json:
        echo_json({
            "q": q,
            "tau": tau,
            "effort": [float(e) if math.isfinite(e) else None for e in effort],
            "load": [float(x) if math.isfinite(x) else None for x in load],
            "ok": not over,
        })
    else:
        _print(arm, q, tau, effort, load, over, dynamic=qd is not None or qdd is not None, payload=payload)
    if over:
        raise SystemExit(EXIT_NOT_CONVERGED)


def _check_batch_options(q_text: str | None, qd_text: str | None, qdd_text: str | None, as_json: bool, q_file: str | None,
                         output: str | None, on_error: str | None, resume: bool, chunk_size: int | None) -> None:
    """The batch options only with --q-file, and --q-file without the options of one configuration."""
    if q_file is None:
        for name, given in (("-o/--output", output is not None), ("--on-error", on_error is not None),
                            ("--resume", resume), ("--chunk-size", chunk_size is not None)):
            if given:
                raise UserError(f"{name} goes with --q-file")
        return
    if q_text is not None:
        raise UserError("give either --q or --q-file, not both")
    for name, given in (("--qd", qd_text is not None), ("--qdd", qdd_text is not None)):
        if given:
            raise UserError(f"{name} goes with --q: --q-file computes gravity torques")
    if as_json:
        raise UserError("--json is for a single --q; --q-file always writes JSON Lines or CSV")


def _print(arm: Arm, q: np.ndarray, tau: np.ndarray, effort: np.ndarray, load: np.ndarray, over: list[int], *, dynamic: bool,
           payload: float | None) -> None:
    out = console()
    what = "joint torques to move it" if dynamic else "joint torques to hold it"
    held = f", payload {payload:g} kg" if payload else ""
    out.print(styled((arm.assembly.name, "bold"), f": {what} at q = {_fmt_q(arm, q)}{held}"))
    table = new_table(None, [("joint", "right"), ("module", "left"), ("torque", "right"), ("effort limit", "right"), ("load %", "right")])
    for j in range(arm.n):
        unit = _unit(arm, j)
        limit = f"{_fmt(effort[j])} {unit}" if math.isfinite(effort[j]) else "-"
        share = f"{100.0 * load[j]:.1f}" if math.isfinite(load[j]) else "-"
        table.add_row(str(j + 1), arm.chain.joint_names[j], f"{fmt_number(tau[j], 4)} {unit}", limit, share)
    print_table(out, table)
    known = np.isfinite(load)
    if over:
        names = ", ".join(f"{j + 1} ({arm.chain.joint_names[j]}, {100.0 * load[j]:.1f} %)" for j in over)
        out.print(f"over the effort limit: joint{'s' if len(over) > 1 else ''} {names}")
    elif known.any():
        j = int(np.nanargmax(load))
        out.print(f"within every effort limit (largest load {100.0 * load[j]:.1f} %, joint {j + 1})")
    else:
        out.print("no joint has an effort limit: nothing to check against")
    if known.any() and not known.all():
        out.print(f"joints without an effort limit (not checked): {', '.join(str(j + 1) for j in np.flatnonzero(~known))}")


def _fmt_q(arm: Arm, q: np.ndarray) -> str:
    parts = [f"{v:.6g} m" if arm.chain.prismatic[j] else f"{math.degrees(v):.6g}°" for j, v in enumerate(q)]
    return "[" + ", ".join(parts) + "]"


def _interrupt_report(params: dict):  # noqa: ANN202
    """The words of an interruption before the run starts: a batch run's summary line, else the plain line."""
    if params.get("q_file") is None:
        return None
    from rmms_cli.batch.torque import torque_interrupt_reporter

    return torque_interrupt_reporter(params.get("output"))


torque.interrupt_report = _interrupt_report  # type: ignore[attr-defined]  # read by cli/main's wrapper
