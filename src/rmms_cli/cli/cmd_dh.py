"""``rmms dh``: the DH table generated from the modules of an assembly."""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import TYPE_CHECKING

import click
import numpy as np

from rmms_cli.cli.common import (
    Arm,
    config_options,
    console,
    echo_json,
    fmt_number,
    load_arm,
    matrix_table,
    natural_width,
    new_table,
    print_table,
    styled,
    user_errors,
)

if TYPE_CHECKING:
    from rich.console import Console
    from rich.table import Table

    from rmms_cli.dh.table import DHTable


def _fmt(x: float, digits: int = 6) -> str:
    return fmt_number(x, digits)


def _joint_variable(i: int, offset: float, digits: int) -> str:
    """The cell of joint ``i``'s variable: ``q3``, ``q3 + 90.0000``, ``q3 - 0.0500``; an offset that prints as zero
    at ``digits`` decimals is left out (``q3``, never ``q3 - 0.0000``)."""
    shown = _fmt(abs(offset), digits)
    if float(shown) == 0.0:
        return f"q{i + 1}"
    return f"q{i + 1} {'+' if offset >= 0 else '-'} {shown}"


def _dh_rows(arm: Arm, dh: DHTable) -> list[list[str]]:
    rows = []
    for i in range(dh.n_joints):
        prismatic = bool(dh.prismatic[i])
        theta = math.degrees(dh.theta[i])
        if prismatic:
            theta_s = _fmt(theta, 4)
            d_s = _joint_variable(i, dh.d[i], 6)
        else:
            theta_s = _joint_variable(i, theta, 4)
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


def _headers(modified: bool) -> list[tuple[str, str]]:
    return [
        ("i", "right"),
        ("joint", "left"),
        ("type", "center"),
        ("θ (deg)", "right"),
        ("d (m)", "right"),
        ("a_{i-1} (m)" if modified else "a (m)", "right"),
        ("α_{i-1} (deg)" if modified else "α (deg)", "right"),
        ("axes i, i+1" if not modified else "case", "left"),
        ("limits (deg | m)", "right"),
    ]


def _wide_table(title: str, rows: list[list[str]], modified: bool) -> Table:
    """The table as printed on a wide terminal or into a pipe (unchanged since 0.1)."""
    table = new_table(title, _headers(modified))
    for row in rows:
        table.add_row(*row)
    return table


#: Columns of the compact table: the type column is left out (a joint is revolute when q is in the θ
#: column, prismatic when it is in the d column), the headers are short, and columns are one space apart.
_COMPACT = (0, 1, 3, 4, 5, 6, 7, 8)


def _compact_table(title: str, rows: list[list[str]], modified: bool) -> Table:
    from rich import box

    headers = _headers(modified)
    headers[7] = ("axes" if not modified else "case", "left")
    headers[8] = ("limits", "right")
    table = new_table(title, [headers[k] for k in _COMPACT], box=box.SIMPLE_HEAD, padding=(0, 0), pad_edge=False, show_edge=False)
    for row in rows:
        table.add_row(*(row[k] for k in _COMPACT))
    return table


_COMPACT_NOTE = "q in θ: revolute, q in d: prismatic; limits: deg (revolute), m (prismatic)"


def _print_stacked(out: Console, title: str, rows: list[list[str]], modified: bool) -> None:
    """One short block per joint, for a terminal too narrow for any table: every value on a labelled line."""
    from rich.text import Text

    a, alpha = ("a_{i-1}", "α_{i-1}") if modified else ("a", "α")
    out.print(styled((title, "italic")))
    for i, name, jtype, theta, d, a_s, alpha_s, case, limits in rows:
        unit = "m" if jtype == "P" else "deg"
        kind = "prismatic" if jtype == "P" else "revolute"
        relation = f"case {case}" if modified else f"axes {i}, {int(i) + 1}: {case}"
        out.print(styled((f"{i} ", "bold"), (name, "bold"), f" ({kind}; {relation})"))
        out.print(Text(f"  θ = {theta} deg, d = {d} m"))
        out.print(Text(f"  {a} = {a_s} m, {alpha} = {alpha_s} deg"))
        out.print(Text(f"  limits: {limits}" + (f" {unit}" if limits != "none" else "")))


def _print_dh(arm: Arm, dh: DHTable) -> None:
    """The DH table, laid out for the width of the terminal; no value is ever cut.

    A wide terminal or a pipe (120 columns) gets the full table, byte for byte
    as always; a narrower terminal gets a compact table (no type column, short
    headers) when that fits, else one block per joint.
    """
    modified = dh.convention == "modified"
    title = f"{arm.assembly.name}: {'modified (Craig)' if modified else 'standard'} DH parameters"
    rows = _dh_rows(arm, dh)
    out = console()
    wide = _wide_table(title, rows, modified)
    if natural_width(out, wide) <= out.width:
        out.print(wide)
    else:
        compact = _compact_table(title, rows, modified)
        if natural_width(out, compact) <= out.width:
            out.print(compact)
            out.print(_COMPACT_NOTE)
        else:
            _print_stacked(out, title, rows, modified)
    if not modified:
        from rich.text import Text

        from rmms_cli.ik.analytic.classify import summary_line

        out.print(Text(summary_line(dh)))
    print_table(out, matrix_table(dh.base, "base: world -> DH frame 0"))
    print_table(out, matrix_table(dh.tool, f"tool: DH frame {dh.n_joints} -> tool point"))


def dh_json(arm: Arm, dh: DHTable) -> dict:
    """The ``rmms dh --json`` object (SI units); ``analytic`` is the closed-form family of the arm or None, ``ik``
    the IK method that ``rmms ik`` uses on it (:func:`rmms_cli.ik.analytic.classify.ik_method`).

    Each joint: its ``name``, ``type`` (``"revolute"`` or ``"prismatic"``), the DH
    parameters ``theta``, ``d``, ``a``, ``alpha`` (rad, m) and ``limits``: ``[lower,
    upper]`` in rad or m, a side without a bound null, or null when neither has one.
    """
    from rmms_cli.ik.analytic.classify import ik_method

    method = ik_method(arm.dh)
    return {
        "name": arm.assembly.name,
        "convention": dh.convention,
        "base": dh.base,
        "tool": dh.tool,
        "joints": [
            {"name": arm.chain.joint_names[i], "type": t, "theta": dh.theta[i], "d": dh.d[i], "a": dh.a[i],
             "alpha": dh.alpha[i], "limits": _json_limits(dh.limits[i])}
            for i, t in enumerate(dh.joint_types())
        ],
        "analytic": method["family"],
        "ik": method,
    }


def _json_limits(limits: Iterable[float]) -> list[float | None] | None:
    """``[lower, upper]`` (SI) of one joint for JSON, an infinite bound as null; null when both are infinite."""
    bounds = [float(v) if math.isfinite(v) else None for v in limits]
    return None if bounds == [None, None] else bounds


@click.command("dh")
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
    from rmms_cli.dh.table import to_modified

    arm = load_arm(config, urdf_base, urdf_tip)
    table = to_modified(arm.dh) if convention == "modified" else arm.dh
    if as_json:
        echo_json(dh_json(arm, table))
        return
    _print_dh(arm, arm.dh)
    if convention == "modified":
        _print_dh(arm, table)
