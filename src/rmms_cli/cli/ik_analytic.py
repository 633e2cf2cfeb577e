"""``rmms ik`` with the closed form (``--method auto|analytic``, ``--all``, ``--all-turns``, ``--fix``, ``--family-tol``):
parsing ``--fix``, running, printing. The method choice is :mod:`rmms_cli.arm.solve`; the mathematics
:mod:`rmms_cli.ik.analytic`.

Each branch of the closed form is printed once, at its 2π copy inside the joint limits nearest to
``--q0`` (home when not given), with its branch id and how many copies of it fit the limits;
``--all-turns`` lists every copy.

Method choice
-------------
``--method analytic`` needs an arm with a closed form (a 7-joint arm with ``--fix``), the full
pose as the task and none of the numeric solver's options; otherwise it is an input error that
says why. ``--method auto`` (the default) takes the closed form under the same conditions and
the singularity-robust Newton iteration (``sr``) otherwise; ``--all`` and ``--fix`` need the
closed form.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from rmms_cli.arm.solve import (  # noqa: F401 - batch_chunk, choose_method: cmd_ik takes them from here
    all_json,
    analytic_result,
    analytic_with_effort,
    batch_chunk,
    branch_keys,
    choose_method,
)
from rmms_cli.cli.common import (
    Arm,
    console,
    echo_json,
    fmt_number,
    joint_values_to_user,
    new_table,
    print_table,
    styled,
)
from rmms_cli.errors import RmmsInputError
from rmms_cli.typing import FloatArray

if TYPE_CHECKING:
    from rich.text import Text



def parse_fix(arm: Arm, text: str | None, rad: bool) -> tuple[int, float] | None:
    """``--fix JOINT=VALUE`` (joint number from 1 or joint name; deg | m, rad with --rad) -> (0-based joint, SI value)."""
    if text is None:
        return None
    if arm.n != 7:
        raise RmmsInputError(f"locks one joint of a 7-joint arm, and {arm.assembly.name} has {arm.n} joints", source="--fix")
    if text.count("=") != 1:
        raise RmmsInputError(f"expected JOINT=VALUE (e.g. 3=45), got {text!r}", source="--fix")
    name, value_text = (part.strip() for part in text.split("="))
    names = list(arm.chain.joint_names)
    if name.isascii() and name.isdigit():  # int() also reads '²' and other digits, and no more than 4300 of them
        j = int(name[-6:]) - 1 if len(name.lstrip("0")) <= 6 else arm.n
        if not 0 <= j < arm.n:
            raise RmmsInputError(f"joint {name} does not exist: expected 1 to {arm.n} or a joint name", source="--fix")
    elif names.count(name) == 1:
        j = names.index(name)
    elif name in names:
        raise RmmsInputError(f"joint name {name!r} is used by several joints; give the joint number (1 to {arm.n})", source="--fix")
    else:
        from rmms_cli.errors import suggest

        raise RmmsInputError(f"unknown joint {name!r}{suggest(name, names)}; expected 1 to {arm.n} or a joint name", source="--fix")
    try:
        value = float(value_text)
    except ValueError:
        raise RmmsInputError(f"{value_text!r} is not a number", source="--fix") from None
    from rmms_cli.spatial.notation import MAX_ABS_VALUE

    if not math.isfinite(value) or abs(value) > MAX_ABS_VALUE:
        raise RmmsInputError(f"{value_text!r} is not a finite number of magnitude at most {MAX_ABS_VALUE:g}", source="--fix")
    prismatic = bool(arm.chain.prismatic[j])
    si = value if (prismatic or rad) else math.radians(value)
    lo, hi = (float(v) for v in arm.chain.limits[j])
    if not lo - 1e-12 <= si <= hi + 1e-12:
        unit, conv = ("m", float) if prismatic else (("rad", float) if rad else ("deg", math.degrees))
        raise RmmsInputError(
            f"joint {j + 1} ({names[j]}) = {value_text} {unit} is outside its limits [{conv(lo):.6g}, {conv(hi):.6g}] {unit}",
            source="--fix",
        )
    return j, min(max(si, lo), hi)


def check_family_tol(family_tol: float | None, method: str) -> float | None:
    """``--family-tol``: a number in [0, 1e-3] that goes with the closed form, else an input error."""
    from rmms_cli.ik.analytic.tolerant import MAX_FAMILY_TOL

    if family_tol is None:
        return None
    if method in ("sr", "pinv"):
        raise RmmsInputError(f"goes with the closed form (--method auto or analytic), not --method {method}", source="--family-tol")
    if not 0.0 <= family_tol <= MAX_FAMILY_TOL:
        raise RmmsInputError(f"expected a tolerance from 0 to {MAX_FAMILY_TOL:g} (rad, and of the arm's size), got {family_tol:g}",
                             source="--family-tol")
    return float(family_tol)


def _chosen_row(sol: Any, q: FloatArray) -> int | None:
    """The row of target 0 of a Solutions that is the joint vector q (the answer of the one-target path), or None."""
    k0, k1 = int(sol.offsets[0]), int(sol.offsets[1])
    rows = np.flatnonzero(np.all(sol.q[k0:k1] == np.asarray(q), axis=1))
    return k0 + int(rows[0]) if rows.size else None


def run_one(arm: Arm, solver: Any, world_T_target: FloatArray, q0: FloatArray | None, as_json: bool, want_all: bool,
            check: Any = None, payload: float | None = None, all_turns: bool = False) -> int:
    """Solve one target with the closed form, print, and return the exit status (0, or 3 not converged).

    With a payload check (``--payload``, of mass ``payload`` kg) the answer is the solution nearest to q0 among
    those within effort, and with ``want_all`` every solution has its torques (:mod:`rmms_cli.cli.ik_effort`).
    """
    import click

    from rmms_cli.cli import ik_checks, ik_effort
    from rmms_cli.errors import EXIT_NOT_CONVERGED
    from rmms_cli.ik import result_to_json

    sol = solver.solve_one(world_T_target, q0, all_turns=all_turns)
    scale = solver.col_scale
    result = analytic_result(arm, solver, sol, 0, q0) if check is None else analytic_with_effort(arm, solver, sol, q0, check)[0]
    if want_all:
        obj = all_json(sol, 0, q0, scale, check)
        if payload is not None:
            obj["effort"] = [float(e) if math.isfinite(e) else None for e in arm.effort]
        if as_json:
            if not obj["converged"]:
                obj["message"] = result.message
            echo_json(obj)
        else:
            _print_all(arm, solver, obj, result, q0 is not None)
        if not obj["converged"]:
            if as_json:
                click.echo(f"Not converged: {result.message}", err=True)
            return EXIT_NOT_CONVERGED
        return 0
    row = _chosen_row(sol, result.q) if result.converged or check is not None else None
    if as_json:
        obj = result_to_json(result)
        if row is not None:
            obj.update(branch_keys(sol, row))
        if int(sol.dropped[0]):
            obj["dropped"] = int(sol.dropped[0])
        echo_json(obj if check is None else ik_effort.json_keys(arm, obj))
    else:
        within = None
        if check is not None and sol.counts[0]:
            within = ik_checks.within_count(check, np.asarray(sol.q[sol.offsets[0]:sol.offsets[1]], dtype=float))
        _print_one(arm, solver, result, sol, row, q0 is not None, within, payload, check)
    if not result.converged:
        if as_json:
            click.echo(f"Not converged: {result.message}", err=True)
        return EXIT_NOT_CONVERGED
    return 0


def _header(arm: Arm, solver: Any, converged: bool) -> Text:
    status = ("converged", "bold green") if converged else ("NOT converged", "bold red")
    c = solver.classification
    return styled((arm.assembly.name, "bold"), f": inverse kinematics (analytic: {c.description}): ", status)


def _joint_cell(arm: Arm, j: int, v: float) -> str:
    user = joint_values_to_user(arm, np.array([v if k == j else 0.0 for k in range(arm.n)]))[j]
    return f"{fmt_number(user, 6)} m" if arm.chain.prismatic[j] else f"{fmt_number(user, 4)}°"


def _print_one(arm: Arm, solver: Any, result: Any, sol: Any, row: int | None, q0_given: bool, within: int | None = None,
               payload: float | None = None, check: Any = None) -> None:
    from rmms_cli.arm.validity import as_checks
    from rmms_cli.cli import ik_checks, ik_effort

    count = int(sol.counts[0])

    out = console()
    out.print(_header(arm, solver, result.converged))
    checks = as_checks(check)
    over = ik_checks.failed_check(result)
    title = "joint solution" if result.converged else (ik_checks.failed_title(checks) if over else "best attempt (NOT a solution)")
    columns = [("joint", "right"), ("name", "left"), ("type", "center"), ("q (deg | m)", "right")]
    table = new_table(title, columns + (ik_effort.COLUMNS if result.tau is not None else []))
    for j in range(arm.n):
        table.add_row(str(j + 1), arm.chain.joint_names[j], "P" if arm.chain.prismatic[j] else "R", _joint_cell(arm, j, float(result.q[j])),
                      *(ik_effort.cells(arm, result.tau, result.load, j) if result.tau is not None else []))
    print_table(out, table)
    ref = "--q0" if q0_given else "home"
    each = ", each branch once" if count > 1 else ""
    if within is None:
        closest = f"; this one is the closest to {ref}" if count > 1 else ""
        out.print(f"solutions:         {count} inside the joint limits{each}{closest} (--all lists them)")
    else:
        closest = f"; this one is the closest to {ref}" if result.converged and within > 1 else ""
        words = "within effort" if checks is None else checks.words
        out.print(f"solutions:         {count} inside the joint limits{each}, {within} {words}{closest} (--all lists them)")
    copies = sum(sol.copies())
    if copies > count:
        out.print(f"2π copies:         {copies} inside the joint limits in all (--all-turns lists them)")
    if row is not None:
        steps = int(sol.polished[row])
        polished = f"; polished on this arm in {steps} Newton step{'s' if steps != 1 else ''}" if steps else ""
        out.print(f"branch:            {int(sol.branch[row])}{polished}")
    if int(sol.dropped[0]):
        out.print(f"dropped:           {int(sol.dropped[0])} polished candidate(s) that did not converge on this arm")
    out.print(f"position error:    {result.position_error:.3e} m")
    out.print(f"orientation error: {result.orientation_error:.3e} rad ({math.degrees(result.orientation_error):.3e}°)")
    out.print(f"manipulability ω:  {result.manipulability:.4e} (scaled arm)")
    if result.tau is not None and payload is not None:
        ik_effort.print_summary(out, arm, result, payload)
    ik_checks.print_collision(out, checks, result)
    if over:
        out.print(styled(("No solution:", "bold red"), f" {result.message}. The values above reach the target."))
    elif not result.converged:
        out.print(styled(("No solution:", "bold red"), f" {result.message}. The values above are the best attempt."))


def _print_all(arm: Arm, solver: Any, obj: dict, result: Any, q0_given: bool) -> None:
    out = console()
    sols = obj["solutions"]
    inside = sum(s["in_limits"] for s in sols)
    out.print(_header(arm, solver, obj["converged"]))
    ref = "--q0" if q0_given else "home"
    columns = [("#", "right")] + [(f"q{j + 1} ({'m' if arm.chain.prismatic[j] else 'deg'})", "right") for j in range(arm.n)]
    columns += [("position error (m)", "right"), ("orientation error (rad)", "right"), ("in limits", "center")]
    checked = bool(sols) and "load" in sols[0]
    if checked:
        columns += [("largest load %", "right"), ("within effort", "center")]
    free = bool(sols) and "collision_free" in sols[0]  # --collision / --obstacles (rmms_cli.cli.ik_checks)
    if free:
        columns += [("collision-free", "center")]
    if not checked:  # the rows are sorted: their branch says more than a number (with the load columns it would not fit)
        columns[0] = ("branch", "right")
    what = "every 2π copy" if obj["all_turns"] else "every solution"
    branches = len({s["branch"] for s in sols if s["in_limits"]})
    each = f" ({branches} branches)" if obj["all_turns"] else (" (each branch once)" if inside > 1 else "")
    table = new_table(f"{what}: {inside} inside the joint limits{each}, {len(sols) - inside} outside (closest to {ref} first)", columns)
    for k, s in enumerate(sols):
        cells = [_joint_cell(arm, j, s["q"][j]).rstrip("°").removesuffix(" m") for j in range(arm.n)]
        if checked:
            known = [v for v in s["load"] if v is not None]
            cells += [f"{100.0 * max(known):.1f}" if known else "-", "yes" if s["within_effort"] else "no"]
        if free:
            cells.append("yes" if s["collision_free"] else "no")
        table.add_row(str(k + 1) if checked else str(s["branch"]), *cells[:arm.n], f"{s['position_error']:.1e}", f"{s['orientation_error']:.1e}",
                      "yes" if s["in_limits"] else "no", *cells[arm.n:])
    print_table(out, table)
    line = _copies_line(sols, obj["all_turns"])
    if line:
        out.print(line)
    if obj["dropped"]:
        out.print(f"dropped: {obj['dropped']} polished candidate(s) that did not converge on this arm")
    if not obj["converged"]:
        out.print(styled(("No solution:", "bold red"), f" {result.message}."))


def _copies_line(sols: list[dict], all_turns: bool) -> str:
    """How many 2π copies of each branch fit the joint limits ("" when every branch has one)."""
    per_branch = {s["branch"]: s["copies"] for s in sols if s["in_limits"]}
    if all(c == 1 for c in per_branch.values()):
        return ""
    counts = set(per_branch.values())
    each = f"{counts.pop()} of each branch" if len(counts) == 1 else ", ".join(f"branch {b}: {c}" for b, c in sorted(per_branch.items()))
    more = "" if all_turns else " (--all-turns lists them)"
    return f"2π copies inside the joint limits: {each}, {sum(per_branch.values())} in all{more}"
