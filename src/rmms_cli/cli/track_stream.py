"""``rmms track --follow`` and the joint-limit options of ``rmms track``: a stream of poses answered one at a time.

The loop is :class:`rmms_cli.ik.follow.Follower`; this module reads the
poses (:func:`rmms_cli.batch.jobs.read_targets`, streamed: a pose is read only
after the answer to the one before is written), writes one flushed JSON line
per pose on stdout (:func:`follow_answer`), and sets the exit status (0 every
pose reached, 3 one was not or a line could not be read, 130 interrupted).

:func:`loop_limits` reads the options of the joints' limits (``--max-velocity``, ``--max-acceleration``) and
of the torque rows (``--payload``, ``--payload-com``, ``--gravity``: :func:`rmms_cli.cli.ik_effort.payload_check`,
as for ``rmms ik``) into the keyword arguments of :class:`rmms_cli.ik.tracking.Tracker`, and
:func:`collision_options` / :func:`collision_check` those of the collision check (``--obstacles``,
``--collision``, ``--floor``: :class:`rmms_cli.arm.collision.CollisionCheck`).
"""

from __future__ import annotations

import json
import math
import signal
import sys
import threading
from collections.abc import Callable, Generator, Iterable, Iterator
from typing import TYPE_CHECKING, Any

import click
import numpy as np

from rmms_cli.cli.common import (
    EXIT_NOT_CONVERGED,
    Arm,
    UserError,
    joint_values_from_user,
    note,
    parse_numbers,
    stdout_is_broken,
)
from rmms_cli.errors import EXIT_INTERRUPTED, RmmsInputError

if TYPE_CHECKING:
    from rmms_cli.arm.collision import CollisionCheck
    from rmms_cli.ik.follow import FollowResult
    from rmms_cli.ik.tracking import TrackOptions, Waypoint

#: Bounds of --max-velocity (rad/s | m/s).
MAX_VELOCITY_RANGE = (1e-9, 1e6)
#: Bounds of --max-acceleration (rad/s² | m/s²).
MAX_ACCELERATION_RANGE = (1e-9, 1e8)
_TIME_COLUMN = "t"


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def velocity_limits(arm: Arm, text: str | None, rad: bool) -> np.ndarray | None:
    """(N,) the joint velocity limits (rad/s | m/s; inf: none): the arm's and --max-velocity's, the smaller; None: none."""
    return _per_joint(arm, arm.chain.velocity, text, rad, "--max-velocity", "velocities", "/s", MAX_VELOCITY_RANGE)


def acceleration_limits(arm: Arm, text: str | None, rad: bool) -> np.ndarray | None:
    """(N,) the joint acceleration limits (rad/s² | m/s²; inf: none): the arm's (a catalog's ``acceleration``) and
    --max-acceleration's, the smaller; None: none."""
    return _per_joint(arm, getattr(arm.chain, "acceleration", None), text, rad, "--max-acceleration", "accelerations", "/s^2",
                      MAX_ACCELERATION_RANGE)


def _per_joint(arm: Arm, limits: np.ndarray | None, text: str | None, rad: bool, option: str, what: str, per: str,
               bounds: tuple[float, float]) -> np.ndarray | None:
    """The arm's limits and the option's (one value for every joint, or one each; deg or rad, m), the smaller."""
    if text is None:
        return limits
    values = parse_numbers(text, option, None, what)
    if values.shape[0] not in (1, arm.n):
        raise UserError(f"{option}: expected 1 or {arm.n} {what} (deg{per} | m{per}), got {values.shape[0]}")
    given = joint_values_from_user(arm, np.broadcast_to(values, (arm.n,)).copy(), rad)
    lo, hi = bounds
    if not np.all((given >= lo) & (given <= hi)):
        raise UserError(f"{option}: expected {what} from {lo:g} to {hi:g} rad{per} | m{per}, got {text!r}")
    return given if limits is None else np.minimum(limits, given)


def loop_limits(arm: Arm, max_velocity: str | None, max_acceleration: str | None, rad: bool, payload: float | None,
                payload_com: str | None, gravity: str | None) -> dict[str, Any]:
    """The keyword arguments ``velocity``, ``acceleration``, ``torque`` and ``effort`` of
    :class:`rmms_cli.ik.tracking.Tracker` from the options (every one checked here: exit 2 naming it).

    With ``--payload``, ``torque(Q, QD, QDD)`` is :meth:`rmms_cli.arm.Arm.torque` with the payload and gravity
    (the RNEA of a batch of rows; gravity only where the rates are None) and ``effort`` the arm's effort limits.
    """
    from rmms_cli.cli.ik_effort import payload_check

    check = payload_check(arm, payload, payload_com, gravity)
    torque = None
    if check is not None:
        def torque(Q: np.ndarray, QD: np.ndarray | None, QDD: np.ndarray | None) -> np.ndarray:
            return check.arm.torque(Q, QD, QDD, check.payload, check.gravity)
    return {"velocity": velocity_limits(arm, max_velocity, rad), "acceleration": acceleration_limits(arm, max_acceleration, rad),
            "torque": torque, "effort": None if check is None else arm.effort}


def collision_options(command: Callable) -> Callable:
    """The options ``--obstacles FILE``, ``--collision``, ``--floor Z`` and ``--no-floor`` of a command (read by
    :func:`collision_check`; those of ``rmms ik``)."""
    command = click.option("--no-floor", "no_floor", is_flag=True,
                           help="With --collision or --obstacles: no floor (self-collision and obstacles only).")(command)
    command = click.option("--floor", "floor", type=float, default=None, metavar="Z",
                           help="With --collision or --obstacles: the floor's height in the world frame, m (below it is inside). Default: 0.")(command)
    command = click.option("--collision", "collision", is_flag=True,
                           help="Check self-collision (non-adjacent modules) and the floor with the catalog's collision primitives.")(command)
    return click.option("--obstacles", "obstacles", type=click.Path(dir_okay=False), metavar="FILE.yaml",
                        help="Obstacles file (primitives in the world frame; docs/collision.md): implies --collision and checks them too.")(command)


def collision_check(arm: Arm, obstacles: str | None, collision: bool, floor: float | None,
                    no_floor: bool = False) -> CollisionCheck | None:
    """The collision check of ``--obstacles FILE`` / ``--collision`` / ``--floor Z`` / ``--no-floor`` (None: neither
    check option), read as ``rmms ik`` reads them (:func:`rmms_cli.cli.ik_checks.solution_checks`); every mistake
    exit 2 naming the option (a bad obstacles file: its key path), and an arm without collision primitives too."""
    from rmms_cli.cli.ik_checks import solution_checks

    checks = solution_checks(arm, None, collision, obstacles, floor, no_floor)
    check = None if checks is None else checks.collision
    if check is not None and check.empty:
        option = "--collision" if obstacles is None else "--obstacles"
        raise UserError(f"{option}: the arm's modules have no collision primitives (a catalog's 'collision' key), so nothing can be checked")
    return check


def every(waypoints: Iterable[Waypoint], dt: float) -> Iterator[Waypoint]:
    """The waypoints with the times 0, dt, 2 dt, ... (--dt)."""
    from dataclasses import replace

    for k, wp in enumerate(waypoints):
        yield replace(wp, t=k * dt)


def follow_stream(arm: Arm, path: str, q0: np.ndarray | None, options: TrackOptions, limits: dict[str, Any],
                   policy: str, dt: float | None, loop: str = "auto") -> None:
    """``rmms track --follow``: each pose of the stream answered with one flushed JSON line (:func:`follow_answer`) before the next is
    read; a bad row is answered (status ``bad_target``) and ends the run (exit 3); exit 3 when a pose was not reached."""
    from rmms_cli.batch.inputs import Column
    from rmms_cli.batch.jobs import read_targets
    from rmms_cli.ik.follow import Follower

    present, rows = read_targets(path, optional=(Column(_TIME_COLUMN, "number", "s"),), stream=True)
    if present and dt is not None:
        raise UserError(f"--dt: {path} has a t column already")
    follower = Follower(arm.dh, q0, options, joint_names=arm.chain.joint_names, velocity_policy=policy, loop=loop, **limits)
    count = reached = 0
    stopped = False
    signals: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: signals.append(signum)) if _main_thread() else None
    try:
        while not signals:
            try:
                item = next(rows, None)
            except RmmsInputError as exc:
                _answer({"line": None, "status": "bad_target", "message": str(exc)})
                note(f"Stopped: {exc}")
                stopped = True
                break
            if item is None:
                break
            lineno, T, extra = item
            t = extra[0] if present else (count * dt if dt is not None else None)
            result = follower.step(T, t, f"{'stdin' if path == '-' else path} line {lineno}")
            _answer(follow_answer(result, lineno, t is not None))
            count += 1
            reached += result.converged
    except KeyboardInterrupt:
        signals.append(signal.SIGINT)
    except BrokenPipeError:
        stdout_is_broken()
        raise SystemExit(141) from None
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)
        if isinstance(rows, Generator):
            rows.close()  # the stream's file
    added = f"; {follower.time_added:.4g} s added by the {follower.tracker.timing.limited} limits" if follower.time_added > 0.0 else ""
    head = "Interrupted by SIGINT" if signals else ("Before the stop" if stopped else "Done")
    note(f"{head}: {count} poses, {reached} reached ({follower.engine} loop){added}")
    if signals:
        click.get_current_context().exit(EXIT_INTERRUPTED)
    if stopped or reached < count:
        click.get_current_context().exit(EXIT_NOT_CONVERGED)


def follow_answer(result: FollowResult, lineno: int, timed: bool) -> dict:
    """The answer line of --follow to one pose (SI units): its line, q, status, errors, ω, sub-steps, t, the joint torques of
    its last row (``tau``, with --payload), message."""
    out: dict[str, Any] = {
        "line": lineno,
        "q": [float(v) for v in result.q],
        "status": result.status,
        "position_error": result.position_error,
        "orientation_error": result.orientation_error,
        "manipulability": result.manipulability,
        "substeps": len(result.rows),
    }
    if timed:
        out["t"] = result.t
    if result.rows and result.rows[-1].tau is not None:
        out["tau"] = [float(v) for v in result.rows[-1].tau]
    if result.stop is not None:
        out["message"] = result.stop.message
    return out


def _answer(d: dict) -> None:
    """One answer line on stdout, flushed (NaN as null)."""
    clean = {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in d.items()}
    sys.stdout.write(json.dumps(clean, allow_nan=False) + "\n")
    sys.stdout.flush()
