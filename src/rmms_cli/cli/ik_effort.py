"""``rmms ik --payload KG [--payload-com "x y z"] [--gravity "gx gy gz"]``: the options and the printing of the
payload check (issue 22). The check itself is :class:`rmms_cli.arm.validity.EffortCheck` (``Arm.ik(payload=)``):
a solution over an effort limit is not converged, and the solver goes on with its other restarts or branches."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from rmms_cli.cli.common import UserError, flag_errors, fmt_number, parse_numbers, styled

if TYPE_CHECKING:
    from rich.console import Console

    from rmms_cli.arm.model import Arm
    from rmms_cli.arm.solve import EffortCheck

#: The arguments of the payload check and the options that set them (errors name the option).
FLAGS = {"payload": "--payload", "gravity": "--gravity"}
#: The columns the payload check adds to the joint table.
COLUMNS = [("torque", "right"), ("effort limit", "right"), ("load %", "right")]


def payload_check(arm: Arm, payload: float | None, payload_com: str | None, gravity_text: str | None) -> EffortCheck | None:
    """The check of the options (None without ``--payload``), every input checked here: exit 2 naming the option.

    Raises
    ------
    UserError
        ``--payload-com`` or ``--gravity`` without ``--payload``.
    RmmsInputError
        A payload or gravity that is not one, or a module without a mass (naming it and the file).
    """
    if payload is None:
        for name, given in (("--payload-com", payload_com), ("--gravity", gravity_text)):
            if given is not None:
                raise UserError(f"{name} goes with --payload")
        return None
    from rmms_cli.arm.solve import EffortCheck

    com = np.zeros(3) if payload_com is None else parse_numbers(payload_com, "--payload-com", 3, "numbers (m, tool frame)")
    gravity = (0.0, 0.0, -9.81) if gravity_text is None else parse_numbers(gravity_text, "--gravity", 3, "numbers (m/s^2)")
    with flag_errors(FLAGS):
        return EffortCheck(arm, (payload, com), gravity)


def json_keys(arm: Arm, obj: dict) -> dict:
    """``obj`` (a :func:`rmms_cli.ik.result_to_json` object with ``tau``) with the joints' ``effort`` (null: no limit)
    after ``tau``: the keys of ``rmms torque --json`` (``tau``, ``effort``, ``load``) and ``within_effort``."""
    out: dict = {}
    for key, value in obj.items():
        out[key] = value
        if key == "tau":
            out["effort"] = [float(e) if math.isfinite(e) else None for e in arm.effort]
    return out


def cells(arm: Arm, tau: Any, load: Any, j: int) -> list[str]:
    """The joint table's torque, effort limit and load cells of joint j."""
    unit = "N" if arm.chain.prismatic[j] else "N·m"
    effort = float(arm.effort[j])
    limit = f"{effort + 0.0:.6g} {unit}" if math.isfinite(effort) else "-"
    share = f"{100.0 * float(load[j]):.1f}" if math.isfinite(float(load[j])) else "-"
    return [f"{fmt_number(float(tau[j]), 4)} {unit}", limit, share]


def print_summary(out: Console, arm: Arm, result: Any, payload: float) -> None:
    """The line under the joint table: the payload and the largest load (or the joints over their limits)."""
    load = np.asarray(result.load, dtype=float)
    known = np.isfinite(load)
    held = f"holding {payload:g} kg: "
    over = [j for j in range(arm.n) if load[j] > 1.0]
    if over:
        names = ", ".join(f"{j + 1} ({arm.chain.joint_names[j]}, {100.0 * load[j]:.1f} %)" for j in over)
        out.print(styled(held, ("over the effort limit", "bold red"), f": joint{'s' if len(over) > 1 else ''} {names}"))
    elif known.any():
        j = int(np.nanargmax(load))
        out.print(styled(held, f"within every effort limit (largest load {100.0 * load[j]:.1f} %, joint {j + 1})"))
    else:
        out.print(styled(held, "no joint has an effort limit: nothing to check against"))
    if known.any() and not known.all():
        out.print(f"joints without an effort limit (not checked): {', '.join(str(j + 1) for j in np.flatnonzero(~known))}")


def over_effort(result: Any) -> bool:
    """Whether a result is not converged because each solution it reached is over an effort limit."""
    from rmms_cli.arm.solve import OVER_EFFORT

    return not result.converged and result.within_effort is False and result.message.startswith(OVER_EFFORT)
