"""``rmms track``: follow a Cartesian path with the closed-loop inverse kinematics (the paper's IK control loop).

The loop is :class:`rmms_cli.ik.tracking.Tracker`; this module reads the path
(``--path FILE`` or ``--line START END``), writes one row per sub-step as it is
computed (CSV with ``-o x.csv``, else JSON Lines), prints a one-line summary on
stderr and sets the exit status: 0 the whole path was followed, 3 the run
stopped (a configuration jump, a waypoint not reached, a joint limit of
velocity or acceleration with --strict-limits, an effort limit with --payload,
a collision with --collision or --obstacles, a bad path row: every row before it is written), 2 invalid input, 130 interrupted (every row written
so far is kept).

With ``--follow -`` it reads target poses from standard input instead, one a
line (the formats of ``--path``), and answers each with one flushed JSON line
(joint values and status) before it reads the next
(:mod:`rmms_cli.cli.track_stream`, :class:`rmms_cli.ik.follow.Follower`).
"""

from __future__ import annotations

import math
import signal
import threading
from collections.abc import Iterable, Iterator
from typing import TYPE_CHECKING, Any

import click
import numpy as np

from rmms_cli.cli.common import (
    EXIT_NOT_CONVERGED,
    PLOT_INSTALL_HINT,
    Arm,
    UserError,
    config_options,
    load_arm,
    note,
    parse_numbers,
    report_written,
    start_option,
    stdout_is_broken,
    user_errors,
)
from rmms_cli.cli.outputs import (
    STDOUT_DASH_HELP,
    check_output,
    check_picture_output,
    stdout_dash,
    write_picture,
)
from rmms_cli.cli.track_stream import collision_options
from rmms_cli.errors import EXIT_INTERRUPTED, RmmsInputError

_TIME_COLUMN = "t"
#: Bounds of --dt (s).
DT_RANGE = (1e-6, 1e6)

if TYPE_CHECKING:
    from rmms_cli.ik.tracking import Tracker, TrackOptions, TrackRow, Waypoint


# ----------------------------------------------------------------------------------------------- the path


def _pose_from_text(text: str, option: str, rad: bool) -> np.ndarray:
    from rmms_cli.spatial import se3

    v = parse_numbers(text, option, 6, "numbers: x y z (m) roll pitch yaw (deg, or rad with --rad)")
    return se3.pose_from_xyz_rpy(v[:3], v[3:] if rad else np.radians(v[3:]))


def read_path(path: str) -> tuple[bool, Iterator[Waypoint]]:
    """(whether the file has a ``t`` column, the waypoints read lazily) of a ``--path`` CSV.

    The columns are those of ``rmms ik --targets`` (with their unit suffixes,
    e.g. ``x_mm``, ``roll_rad``), plus an optional ``t`` (s). The header is read
    at once (a bad header is an input error, exit 2); a bad row raises
    :class:`RmmsInputError` when the loop reaches it (the run stops there,
    exit 3, with every earlier row written).
    """
    from rmms_cli.batch.inputs import Column
    from rmms_cli.batch.jobs import read_targets
    from rmms_cli.ik.tracking import Waypoint

    present, rows = read_targets(path, optional=(Column(_TIME_COLUMN, "number", "s"),))
    timed = bool(present)

    def waypoints() -> Iterator:
        for lineno, T, extra in rows:
            yield Waypoint(T, extra[0] if timed else None, f"{path} line {lineno}")

    return timed, waypoints()


# ----------------------------------------------------------------------------------------------- the command


def _warm_up(ctx: click.Context, _param: click.Parameter, value: bool) -> None:
    """``--warm-up``: compile the tracking loop with numba now (or load it from numba's cache) and exit."""
    if not value or ctx.resilient_parsing:
        return
    from rmms_cli.cli.common import FAST_INSTALL_HINT

    try:
        from rmms_cli.ik import compiled_track
    except ImportError:
        raise UserError(f"--warm-up: numba is not installed ({FAST_INSTALL_HINT}); the numpy loop needs no compiling") from None
    from rmms_cli.ik.tracking import TrackOptions

    seconds = compiled_track.warm_up(TrackOptions())
    click.echo(f"rmms: the tracking loop is compiled and cached ({seconds:.1f} s)", err=True)
    ctx.exit(0)


@click.command("track")
@click.argument("config", type=click.Path(dir_okay=False))
@click.option("--warm-up", is_flag=True, is_eager=True, expose_value=False, callback=_warm_up,
              help="Compile the numba tracking loop now (fast extra; once per installation, e.g. in a Docker build) and exit.")
@click.option("--path", "path_file", type=click.Path(dir_okay=False), help="CSV of waypoints: x,y,z,roll,pitch,yaw (m, deg) or m00..m33, and optionally t (s, increasing).")
@click.option("--line", "line", nargs=2, metavar='"START" "END"', help='A straight segment between two poses "x y z roll pitch yaw" (m, deg).')
@click.option("-o", "--output", type=click.Path(dir_okay=False), callback=stdout_dash,
              help=f"Write the rows here: CSV if it ends in .csv, else JSON Lines ({STDOUT_DASH_HELP}).")
@click.option("--json", "as_json", is_flag=True, help="JSON Lines on stdout (the default without -o).")
@click.option("--q0", "q0_text", metavar='"q1 q2 ..."', help="Start joint values (deg | m). Default: home (all 0).")
@click.option("--rad", is_flag=True, help="Angles of --line and revolute values of --q0 are radians.")
@click.option("--step", type=float, default=0.005, show_default=True, help="Longest sub-step of the tool (m).")
@click.option("--angle-step", type=float, default=1.0, show_default=True, help="Largest turn of the tool per sub-step (deg).")
@click.option("--max-joint-step", type=float, default=10.0, show_default=True, help="A sub-step moving a joint further (deg | m) is a configuration jump: the run stops (exit 3).")
@click.option("--null-space", type=click.Choice(["none", "limits", "manipulability"]), default=None, help="What the extra joints of a redundant arm do. Default: limits when N > M, else none.")
@click.option("--null-gain", type=float, default=1.0, show_default=True, help="Gain k of the null-space motion (I − J⁺J)·k·∇H.")
@click.option("--method", type=click.Choice(["sr", "pinv"]), default="sr", show_default=True, help="sr: singularity-robust inverse (paper eq. 8-10); pinv: pseudoinverse.")
@click.option("--eps", type=float, default=None, help="Tolerance on every element of the scaled pose error. Default 5e-7.")
@click.option("--max-iter", type=int, default=None, help="Newton steps per sub-step. Default 50.")
@click.option("--mu", type=float, default=None, help="Threshold μ on ω_{k+1}/ω_k (paper eq. 10). Default 1/√10.")
@click.option("--lambda0", type=float, default=None, help="λ0 of eq. 10. Default 0.1·eps.")
@click.option("--damping", type=float, default=None, help="Fixed λ instead of eq. 10 (sr only).")
@click.option("--task", default="full", show_default=True, help="Rows to follow: full, position, planar (x y yaw), or a mask like xyz+yaw.")
@click.option("--restarts", type=int, default=None, help="Random restarts for the first waypoint only. Default 50.")
@click.option("--seed", type=int, default=None, help="Seed of the first waypoint's restarts.")
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False), help="Draw ω, λ and the largest joint step along the path into this PNG (needs matplotlib).")
@click.option("--compare", is_flag=True, help="With --plot: run the path with pinv and with sr and draw both.")
@click.option("--dt", type=float, default=None, help="The waypoints are this far apart in time (s): t = 0, DT, 2·DT, ... (a path without a t column).")
@click.option("--max-velocity", "max_velocity_text", metavar='"V" | "v1 v2 ..."', help="Joint velocity limits (deg/s, rad/s with --rad | m/s), one for every joint or one each; with the catalog's or URDF's, the smaller counts.")
@click.option("--max-acceleration", "max_acceleration_text", metavar='"A" | "a1 a2 ..."', help="Joint acceleration limits (deg/s^2, rad/s^2 with --rad | m/s^2), one for every joint or one each; with the catalog's, the smaller counts.")
@click.option("--strict-limits", is_flag=True, help="A timed sub-step faster than a velocity or acceleration limit stops the run (exit 3) instead of being slowed down.")
@click.option("--payload", type=float, default=None, metavar="KG", help="A payload of this mass held at the tool: every row carries the joint torques (tau, RNEA); a torque over an effort limit stops the run (exit 3).")
@click.option("--payload-com", metavar='"x y z"', help="The payload's centre of mass in the tool frame, m. Default: the tool point.")
@click.option("--gravity", "gravity_text", metavar='"gx gy gz"', default=None, help="With --payload: gravity in the world frame, m/s^2. Default: 0 0 -9.81.")
@click.option("--loop", type=click.Choice(["auto", "numpy", "numba"]), default="auto", show_default=True,
              help="The loop after the first waypoint: numba's compiled loop (the same rows, ~30 times faster), numpy's, or auto: "
                   "numba when it is installed, RMMS_IK_BACKEND allows it and its cache can be kept.")
@click.option("--follow", "follow", type=click.Path(dir_okay=False, allow_dash=True), help="Read target poses one a line from this stream (- for stdin; a header line first, the --path columns) and answer each with one JSON line before reading the next.")
@collision_options
@config_options
@user_errors
def track(config: str, path_file: str | None, line: tuple[str, str] | None, output: str | None, as_json: bool, q0_text: str | None,
          rad: bool, step: float, angle_step: float, max_joint_step: float, null_space: str | None, null_gain: float, method: str,
          eps: float | None, max_iter: int | None, mu: float | None, lambda0: float | None, damping: float | None, task: str, restarts: int | None,
          seed: int | None, plot_path: str | None, compare: bool, dt: float | None, max_velocity_text: str | None,
          max_acceleration_text: str | None, strict_limits: bool, payload: float | None, payload_com: str | None,
          gravity_text: str | None, loop: str, follow: str | None, obstacles: str | None, collision: bool, floor: float | None,
          no_floor: bool, urdf_base: str | None, urdf_tip: str | None) -> None:
    """Follow a path with the tool of CONFIG: one closed-loop IK solve per sub-step, warm-started from the last.

    Exit status: 0 the path was followed, 3 the run stopped (configuration jump,
    waypoint not reached, a velocity or acceleration limit with --strict-limits,
    an effort limit with --payload, a collision with --collision or --obstacles,
    bad path row; every earlier row is written), 2 invalid input, 130 interrupted (every row written so far is kept).

    A joint's velocity limit (catalog ``velocity``, URDF ``<limit velocity>``,
    --max-velocity) and acceleration limit (catalog ``acceleration``,
    --max-acceleration) apply to a timed path (a t column, or --dt): a sub-step
    that would be faster is slowed down to the limits, every later row's t is
    the actual time and the summary says how much time was added;
    --strict-limits stops there instead (exit 3).

    With --payload every row carries the joint torques (tau, by the RNEA with
    the rows' velocities and accelerations on a timed path, else gravity only);
    a row over a joint's effort limit stops the run (exit 3).

    With --collision (self-collision and the floor, z < --floor) or --obstacles
    FILE (those and the file's primitives; --no-floor: without the floor), a row
    where the arm collides stops the run (exit 3, naming the pair); every row
    written is collision-free.

    The loop after the first waypoint is numba's compiled one when numba is
    installed (--loop auto; the first run compiles it, about a minute, once per
    installation: --warm-up does it ahead), else numpy's: the same rows.

    --follow - reads the poses from stdin, one a line, and answers each with one
    JSON line on stdout: q (SI), status, errors, ω; exit 0 when every pose was
    reached, else 3.
    """
    from rmms_cli.cli.track_stream import collision_check, every, follow_stream, loop_limits
    from rmms_cli.ik.tracking import Tracker, Waypoint

    if follow is not None and (path_file is not None or line is not None or output is not None or plot_path is not None):
        raise UserError("--follow reads the poses from a stream and answers on stdout: it does not go with --path, --line, -o or --plot")
    if follow is not None:
        line = ("", "")  # _track_options: a path is given
    options = _track_options(path_file, line, output, as_json, compare, plot_path, step, angle_step, max_joint_step,
                             null_space, null_gain, method, eps, max_iter, mu, lambda0, damping, task, restarts, seed)
    if dt is not None and not (math.isfinite(dt) and DT_RANGE[0] <= dt <= DT_RANGE[1]):
        raise UserError(f"--dt: expected a time in s from {DT_RANGE[0]:g} to {DT_RANGE[1]:g}, got {dt!r}")
    arm = load_arm(config, urdf_base, urdf_tip)
    q0 = start_option(arm, q0_text, rad)
    limits = loop_limits(arm, max_velocity_text, max_acceleration_text, rad, payload, payload_com, gravity_text)
    limits["collision"] = collision_check(arm, obstacles, collision, floor, no_floor)
    policy = "strict" if strict_limits else "scale"
    if follow is not None:
        follow_stream(arm, follow, q0, options, limits, policy, dt, loop)
        return
    waypoints: Iterable[Waypoint]
    if line is not None:
        timed = dt is not None
        waypoints = [Waypoint(_pose_from_text(line[0], "--line START", rad), 0.0 if timed else None, "--line START"),
                     Waypoint(_pose_from_text(line[1], "--line END", rad), dt, "--line END")]
    else:
        assert path_file is not None  # _track_options: exactly one of --path and --line
        timed, waypoints = read_path(path_file)
        if dt is not None:
            if timed:
                raise UserError(f"--dt: {path_file} has a t column already")
            timed, waypoints = True, every(waypoints, dt)
    check_output(output)  # every output name, before any work: not the config, its catalog or the path file
    check_picture_output(plot_path, "--plot")
    tracker = Tracker(arm.dh, waypoints, q0, options, joint_names=arm.chain.joint_names, velocity_policy=policy, loop=loop, **limits)
    history, stats, interrupted = _follow(tracker, arm, output, timed, keep_rows=plot_path is not None, torques=payload is not None)
    if plot_path is not None and not interrupted:
        runs = {method: history}
        if compare:
            other = "pinv" if method == "sr" else "sr"
            again = Tracker(arm.dh, _replay(line, path_file, rad), q0, _with_method(options, other), joint_names=arm.chain.joint_names,
                            loop=loop)
            runs[other] = PlotSeries.of(again.rows())
        _plot(runs, plot_path, arm)
    if output is not None:
        report_written(output, f"{stats.count} rows")
    if tracker.stop is not None and not interrupted:
        note(f"Stopped: {tracker.stop.message}")
    note(_summary(arm, tracker, stats, interrupted))
    if interrupted:
        click.get_current_context().exit(EXIT_INTERRUPTED)
    if tracker.stop is not None:
        click.get_current_context().exit(EXIT_NOT_CONVERGED)


def _track_options(path_file: str | None, line: tuple[str, str] | None, output: str | None, as_json: bool,
                   compare: bool, plot_path: str | None, step: float, angle_step: float, max_joint_step: float,
                   null_space: str | None, null_gain: float, method: str, eps: float | None, max_iter: int | None,
                   mu: float | None, lambda0: float | None, damping: float | None, task: str, restarts: int | None,
                   seed: int | None) -> TrackOptions:
    """The checked TrackOptions of the flags (an error names the flag), after the checks of their combinations."""
    from rmms_cli.ik import IKOptions
    from rmms_cli.ik.tracking import TrackOptions, check_track_options

    if (path_file is None) == (line is None):
        raise UserError("give exactly one of --path FILE or --line START END")
    if output is not None and as_json:
        raise UserError("--json prints the rows on stdout; it does not go with -o")
    if compare and plot_path is None:
        raise UserError("--compare goes with --plot")
    if plot_path == "-":
        raise UserError("--plot -: the picture needs a file name (stdout carries the rows)")
    if plot_path is not None:
        try:
            import matplotlib  # noqa: F401 - only whether it imports
        except ImportError:
            raise UserError(f"--plot needs matplotlib, which is not installed: {PLOT_INSTALL_HINT}") from None
    for name, value in (("--step", step), ("--angle-step", angle_step), ("--max-joint-step", max_joint_step), ("--null-gain", null_gain)):
        if not math.isfinite(value):
            raise UserError(f"{name}: expected a finite number, got {value!r}")
    if damping is not None and method != "sr":
        raise UserError("--damping goes with --method sr")
    kwargs: dict[str, Any] = {"method": method, "eps": eps, "task": task, "seed": seed, "lambda0": lambda0, "damping": damping}
    optional: dict[str, Any] = {"max_iter": max_iter, "mu": mu, "restarts": restarts}
    kwargs.update({key: value for key, value in optional.items() if value is not None})
    options = TrackOptions(
        ik=IKOptions(**kwargs),
        step=step,
        angle_step=math.radians(angle_step),
        max_joint_step=math.radians(max_joint_step),
        max_joint_step_prismatic=max_joint_step,
        null_space=null_space,
        null_gain=null_gain,
    )
    names = {"step": "--step", "angle_step": "--angle-step", "max_joint_step": "--max-joint-step", "max_joint_step_prismatic": "--max-joint-step",
             "null_gain": "--null-gain", "null_space": "--null-space"}
    try:
        check_track_options(options)
    except RmmsInputError as exc:
        raise UserError(f"{names.get(exc.source or '', '--' + str(exc.source).replace('_', '-'))}: {exc.message}") from None
    return options


def _follow(tracker: Tracker, arm: Arm, output: str | None, timed: bool, keep_rows: bool, torques: bool = False,
            ) -> tuple[PlotSeries, _Stats, bool]:
    """Run the tracker, writing each row whole (to -o FILE or stdout); the plot's series (bounded, :class:`PlotSeries`),
    the statistics and whether Ctrl-C ended the run (the loop ends after the row it is computing)."""
    from rmms_cli.cli.track_rows import RowWriter
    from rmms_cli.process.locked import LockedOutput

    out = None
    if output is not None:
        out = LockedOutput.open(output)  # locked for the whole run: a second run on the same file is refused at once
        out.begin(0)
    history = PlotSeries()
    stats = _Stats()
    interrupted = False
    signals: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: signals.append(signum)) if _main_thread() else None
    try:
        writer = RowWriter(out, output is not None and output.lower().endswith(".csv"), arm, timed, torques)
        for row in tracker.rows():
            writer.write(row)
            stats.add(row)
            if keep_rows:
                history.add(row)
            if signals:
                interrupted = True
                break
    except KeyboardInterrupt:  # a SIGINT handler of the caller's (not the main thread)
        interrupted = True
    except BrokenPipeError:
        stdout_is_broken()
        raise SystemExit(141) from None
    except OSError as exc:
        if out is None:
            raise  # stdout: the command line's write-error line
        from rmms_cli.process.files import io_reason

        rows = f"{stats.count} row{'s' if stats.count != 1 else ''}"
        raise UserError(f"{output}: cannot write: {io_reason(exc)} ({rows} written, every one whole)") from None
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)
        if out is not None:
            out.close()
    return history, stats, interrupted


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _with_method(options: TrackOptions, method: str) -> TrackOptions:
    from dataclasses import replace

    return replace(options, ik=replace(options.ik, method=method, damping=options.ik.damping if method == "sr" else None))


def _replay(line: tuple[str, str] | None, path_file: str | None, rad: bool) -> Iterator[Waypoint]:
    from rmms_cli.ik.tracking import Waypoint

    if line is not None:
        return iter([Waypoint(_pose_from_text(line[0], "--line START", rad)), Waypoint(_pose_from_text(line[1], "--line END", rad))])
    assert path_file is not None  # _track_options: exactly one of --path and --line
    return read_path(path_file)[1]


class _Stats:
    """The summary's numbers over the rows written: count, converged, smallest ω, largest joint step (row 0 excluded)."""

    def __init__(self) -> None:
        self.count = 0
        self.converged = 0
        self.smallest_omega = math.inf
        self.largest_step = 0.0

    def add(self, row: TrackRow) -> None:
        self.count += 1
        self.converged += bool(row.converged)
        self.smallest_omega = min(self.smallest_omega, row.manipulability)
        if row.index > 0:
            self.largest_step = max(self.largest_step, row.max_joint_step)


def _summary(arm: Arm, tracker: Tracker, stats: _Stats, interrupted: bool) -> str:
    head = "Interrupted by SIGINT" if interrupted else ("Before the stop" if tracker.stop is not None else "Done")
    if stats.count == 0:
        return f"{head}: 0 sub-steps"
    revolute = ~arm.chain.prismatic
    step = f"{math.degrees(stats.largest_step):.3g}°" if revolute.all() else f"{stats.largest_step:.3g} (rad | m)"
    added = f"; {tracker.time_added:.4g} s added by the {tracker.timing.limited} limits" if tracker.time_added > 0.0 else ""
    return (f"{head}: {stats.count} sub-steps, {stats.converged} converged; smallest ω {stats.smallest_omega:.3g}; "
            f"largest joint step {step}{added}")


#: Most points of one ``--plot`` series (even); a longer track is drawn from buckets of consecutive sub-steps.
MAX_PLOT_POINTS = 8192


class PlotSeries:
    """ω, λ and the largest joint step along a track, for ``--plot``, in bounded memory.

    Each point stands for ``stride`` consecutive sub-steps, starting at sub-step
    ``first[k]``: the smallest ω, the largest λ and the largest joint step
    (rad | m) of those sub-steps, the extremes a plot must not lose. Sub-steps are
    added one at a time; when ``limit`` points are full, neighbouring pairs merge and
    ``stride`` doubles, so a track of any length keeps at most ``limit`` points
    (four floats each; :data:`MAX_PLOT_POINTS` by default) instead of its rows.
    """

    def __init__(self, limit: int | None = None):
        limit = MAX_PLOT_POINTS if limit is None else limit
        if limit < 2 or limit % 2:
            raise ValueError(f"limit must be an even number of at least 2, got {limit}")
        self.limit = limit
        self.stride = 1
        self.count = 0  #: sub-steps added
        self.first: list[int] = []
        self.omega: list[float] = []
        self.lam: list[float] = []
        self.step: list[float] = []

    @classmethod
    def of(cls, rows: Iterable[TrackRow], limit: int | None = None) -> PlotSeries:
        """The series of ``rows`` (each added as it comes)."""
        series = cls(limit)
        for row in rows:
            series.add(row)
        return series

    def add(self, row: TrackRow) -> None:
        """One sub-step: its ω (``manipulability``), λ (``lam``) and largest joint step (``max_joint_step``)."""
        self.add_values(row.manipulability, row.lam, row.max_joint_step)

    def add_values(self, omega: float, lam: float, step: float) -> None:
        """One sub-step's ω, λ and largest joint step (rad | m)."""
        if self.count % self.stride == 0:  # the last point is full: a new one
            if len(self.first) == self.limit:
                self._merge()
            self.first.append(self.count)
            self.omega.append(omega)
            self.lam.append(lam)
            self.step.append(step)
        else:
            self.omega[-1] = min(self.omega[-1], omega)
            self.lam[-1] = max(self.lam[-1], lam)
            self.step[-1] = max(self.step[-1], step)
        self.count += 1

    def _merge(self) -> None:
        self.first = self.first[::2]
        self.omega = [min(a, b) for a, b in zip(self.omega[::2], self.omega[1::2])]
        self.lam = [max(a, b) for a, b in zip(self.lam[::2], self.lam[1::2])]
        self.step = [max(a, b) for a, b in zip(self.step[::2], self.step[1::2])]
        self.stride *= 2

    def arrays(self) -> dict[str, np.ndarray]:
        """The series for :func:`rmms_cli.plotting.figures.render_track`: ``substep`` (first sub-step of each point), ``omega``, ``lambda``, ``step``."""
        return {"substep": np.array(self.first, dtype=float), "omega": np.array(self.omega), "lambda": np.array(self.lam),
                "step": np.array(self.step)}


def _plot(runs: dict[str, PlotSeries], path: str, arm: Arm) -> None:
    from rmms_cli.plotting.figures import plain_text, render_track

    series = {m: rows.arrays() for m, rows in runs.items()}
    write_picture(path, "--plot", lambda name: render_track(series, name, title=f"{plain_text(arm.assembly.name)}: tracking the path"))
    report_written(path, "ω, λ and the largest joint step along the path")
