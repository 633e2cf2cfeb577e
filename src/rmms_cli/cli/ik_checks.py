"""``rmms ik --collision``, ``--obstacles FILE.yaml``, ``--floor Z``, ``--no-floor``: the options and the printing of
the collision check (issue 25), and the validity checks of a solve put together (with ``--payload``'s effort check).

The checks themselves are :mod:`rmms_cli.arm.validity` (``Arm.ik(collision=, obstacles=, floor=)``): a colliding
solution is not converged, and the solver goes on with its other restarts or branches; when every one collides
the message names the pair of the least bad one (:meth:`rmms_cli.arm.collision.CollisionCheck.closest`).
``--obstacles`` implies the check; the floor is the plane z = ``--floor`` of the world frame (default 0 m),
``--no-floor`` leaves it out (an arm hanging from a ceiling, or a base below the table).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from rmms_cli.cli.common import UserError, styled

if TYPE_CHECKING:
    from rich.console import Console

    from rmms_cli.arm.model import Arm
    from rmms_cli.arm.validity import SolutionChecks


def solution_checks(arm: Arm, effort: Any, collision: bool, obstacles_path: str | None, floor: float | None,
                    no_floor: bool) -> SolutionChecks | None:
    """The checks of the options (None without any), every input checked here.

    Raises
    ------
    UserError
        ``--floor`` or ``--no-floor`` without a collision check, or both together.
    RmmsInputError
        A bad obstacles file (naming the file and key), a floor height out of bounds (naming ``--floor``).
    """
    from rmms_cli.arm.validity import MAX_FLOOR, SolutionChecks
    from rmms_cli.errors import RmmsInputError

    wanted = collision or obstacles_path is not None
    if not wanted:
        for name, given in (("--floor", floor is not None), ("--no-floor", no_floor)):
            if given:
                raise UserError(f"{name} goes with --collision or --obstacles")
        return None if effort is None else SolutionChecks(effort)
    if no_floor and floor is not None:
        raise UserError("give --floor Z or --no-floor, not both")
    height = None if no_floor else (0.0 if floor is None else float(floor))
    if height is not None and not abs(height) <= MAX_FLOOR:  # also NaN
        raise RmmsInputError(f"expected a height from {-MAX_FLOOR:g} to {MAX_FLOOR:g} m, got {floor!r}", source="--floor")
    obstacles: tuple = ()
    if obstacles_path is not None:
        from rmms_cli.formats.yaml_obstacles import load_obstacles

        obstacles = load_obstacles(obstacles_path)
    from rmms_cli.arm.collision import CollisionCheck

    return SolutionChecks(effort, CollisionCheck(arm, obstacles, height))


def print_collision(out: Console, checks: SolutionChecks | None, result: Any) -> None:
    """The collision line of a result: free, and the closest pair with its distance, or in collision (the pair)."""
    if checks is None or checks.collision is None or result.collision_free is None:
        return
    d, pair = checks.collision.closest(result.q)
    if not pair:
        out.print("collision:         nothing to check (no module of the arm has collision primitives)")
    elif result.collision_free:
        out.print(styled("collision:         ", ("free", "bold green"), f"; closest: {pair}, {1000.0 * d:.1f} mm apart"))
    else:
        out.print(styled("collision:         ", ("in collision", "bold red"), f": {pair}, {1000.0 * max(-d, 0.0):.1f} mm deep"))


def failed_check(result: Any) -> bool:
    """Whether a result is not converged because each solution it reached failed a validity check."""
    from rmms_cli.arm.validity import IN_COLLISION, OVER_EFFORT

    return not result.converged and result.message.startswith((OVER_EFFORT, IN_COLLISION))


def failed_title(check: SolutionChecks | None) -> str:
    """The title of the joint table of a result whose every solution failed a check."""
    if check is None or check.collision is None:
        return "least loaded solution (NOT within effort)"
    return f"least bad solution (NOT {check.words})"


def within_count(check: Any, Q: Any) -> int:
    """How many of the configurations Q (K, N) pass every check."""
    import numpy as np

    from rmms_cli.arm.validity import as_checks

    checks = as_checks(check)
    return int(np.count_nonzero(checks.verdict(Q).ok)) if checks is not None else len(Q)
