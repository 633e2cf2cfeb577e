"""``rmms ik``: inverse kinematics of one target (or a file of targets) with pinv or sr.

The math is in :mod:`rmms_cli.ik`; this module parses options, prints and
sets the exit status: 0 converged, 3 not converged (the best attempt is still
printed, marked as such), 2 invalid input. With ``--payload`` a solution over an
effort limit is not converged (:mod:`rmms_cli.cli.ik_effort`), with ``--collision`` or
``--obstacles`` a colliding one (:mod:`rmms_cli.cli.ik_checks`).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import click
import numpy as np

from rmms_cli.batch.jobs import DEFAULT_CHUNK_SIZE
from rmms_cli.cli.common import (
    EXIT_NOT_CONVERGED,
    FAST_INSTALL_HINT,
    IK_FLAGS,
    Arm,
    UserError,
    config_options,
    console,
    echo_json,
    flag_errors,
    fmt_number,
    joint_values_to_user,
    load_arm,
    new_table,
    note,
    note_numpy_backend,
    parse_numbers,
    print_table,
    start_option,
    styled,
    user_errors,
)
from rmms_cli.cli.outputs import (
    STDOUT_DASH_HELP,
    stdout_dash,
)
from rmms_cli.errors import RmmsInputError

if TYPE_CHECKING:
    from rmms_cli.arm.validity import SolutionChecks
    from rmms_cli.ik import IKOptions, IKResult


def _target_from_options(target: str | None, target_matrix: str | None, rad: bool) -> np.ndarray:
    """The (4, 4) target pose from --target (x y z m, roll pitch yaw deg/rad) or --target-matrix."""
    from rmms_cli.spatial import se3

    if target is not None:
        v = parse_numbers(target, "--target", 6, "numbers: x y z (m) roll pitch yaw (deg, or rad with --rad)")
        rpy = v[3:] if rad else np.radians(v[3:])
        return se3.pose_from_xyz_rpy(v[:3], rpy)
    assert target_matrix is not None
    M = parse_numbers(target_matrix, "--target-matrix", 16, "numbers (a 4x4 matrix, row-major)").reshape(4, 4)
    defect = se3.rigid_defect(M)
    if defect is not None:
        raise RmmsInputError(f"not a rigid transform: {defect}", source="--target-matrix")
    return M


def _cannot_meet_sentence(arm: Arm, n_rows: int) -> str:
    return (
        f"{arm.assembly.name} has {arm.n} joint{'s' if arm.n != 1 else ''} and cannot meet a {n_rows}-row task "
        f"(a full 6-D pose needs at least 6 joints) except at special poses; choose the rows that matter with "
        f"--task position, --task planar or a mask like --task xyz+yaw."
    )


def _print_result(arm: Arm, result: IKResult, options: IKOptions, rows: np.ndarray, payload: float | None = None,
                  check: SolutionChecks | None = None) -> None:
    from rmms_cli.cli import ik_checks, ik_effort

    out = console()
    status = ("converged", "bold green") if result.converged else ("NOT converged", "bold red")
    out.print(styled((arm.assembly.name, "bold"), f": inverse kinematics ({result.method}, task {options.task}): ", status))
    over = ik_checks.failed_check(result)
    title = "joint solution" if result.converged else (ik_checks.failed_title(check) if over else "best attempt (NOT a solution)")
    columns = [("joint", "right"), ("name", "left"), ("type", "center"), ("q (deg | m)", "right")]
    table = new_table(title, columns + (ik_effort.COLUMNS if result.tau is not None else []))
    user_q = joint_values_to_user(arm, result.q)
    for j in range(arm.n):
        prismatic = bool(arm.chain.prismatic[j])
        table.add_row(
            str(j + 1),
            arm.chain.joint_names[j],
            "P" if prismatic else "R",
            f"{fmt_number(user_q[j], 6)} m" if prismatic else f"{fmt_number(user_q[j], 4)}°",
            *(ik_effort.cells(arm, result.tau, result.load, j) if result.tau is not None else []),
        )
    print_table(out, table)
    out.print(f"iterations:        {result.iterations}")
    out.print(f"restarts used:     {result.restarts_used}")
    out.print(f"position error:    {result.position_error:.3e} m")
    out.print(f"orientation error: {result.orientation_error:.3e} rad ({math.degrees(result.orientation_error):.3e}°)")
    out.print(f"manipulability ω:  {result.manipulability:.4e} (scaled arm, task rows)")
    if result.tau is not None and payload is not None:
        ik_effort.print_summary(out, arm, result, payload)
    ik_checks.print_collision(out, check, result)
    if result.trace:
        _print_trace(result.trace)
    if over:
        out.print(styled(("No solution:", "bold red"), f" {result.message}. The values above reach the target."))
    elif not result.converged:
        out.print(
            styled(
                ("No solution:", "bold red"),
                f" the target was not reached within eps = {options.tolerance:g} "
                f"after {options.max_iter} iterations per attempt and {result.restarts_used} restart(s); "
                "it may lie outside the workspace or the joint limits. The values above are the best attempt.",
            )
        )
        if len(rows) > arm.n:
            out.print(_cannot_meet_sentence(arm, len(rows)))


def _print_trace(trace: list[dict]) -> None:
    table = new_table("iterations (errors on the scaled arm)", ["attempt", "k", "max |error|", "ω", "λ", "max |dq| (rad | m)"])
    for t in trace:
        table.add_row(
            str(t["attempt"]),
            str(t["iteration"]),
            f"{t['max_error']:.3e}",
            f"{t['manipulability']:.3e}",
            f"{t['lambda']:.3e}",
            f"{t['step']:.3e}",
        )
    print_table(console(), table)


def _warm_up(ctx: click.Context, _param: click.Parameter, value: bool) -> None:
    """``--warm-up``: compile the IK kernel with numba now (or load it from numba's cache) and exit."""
    if not value or ctx.resilient_parsing:
        return
    try:
        from rmms_cli.ik import compiled
    except ImportError:
        raise UserError(f"--warm-up: numba is not installed ({FAST_INSTALL_HINT}); the numpy backend needs no "
                        "compiling") from None
    if not compiled.is_cached():
        click.echo(f"rmms: {compiled.NOTICE}", err=True)
    seconds = compiled.warm_up()
    click.echo(f"rmms: the IK kernel is compiled and cached ({seconds:.1f} s)", err=True)
    ctx.exit(0)


def _interrupt_report(params: dict):  # noqa: ANN202
    """The words of an interruption before the run starts: a batch run's summary line, else the plain line."""
    if params.get("targets_path") is None:
        return None
    from rmms_cli.batch.jobs import ik_interrupt_reporter

    return ik_interrupt_reporter(params.get("output"))


@click.command("ik")
@click.argument("config", type=click.Path(dir_okay=False))
@click.option("--warm-up", is_flag=True, is_eager=True, expose_value=False, callback=_warm_up,
              help="Compile the numba kernel now (fast extra; once per installation, e.g. in a Docker build) and exit.")
@click.option("--target", metavar='"x y z roll pitch yaw"', help="Target pose: position (m) and URDF roll-pitch-yaw (deg; rad with --rad).")
@click.option("--target-matrix", metavar='"16 numbers"', help="Target pose as a 4x4 matrix, row-major (m).")
@click.option("--targets", "targets_path", type=click.Path(dir_okay=False), help="CSV of targets (header x,y,z,roll,pitch,yaw in m/deg, or m00..m33): one result per row.")
@click.option("-o", "--output", type=click.Path(dir_okay=False), callback=stdout_dash,
              help=f"With --targets: write results here (CSV if it ends in .csv, else JSON Lines; {STDOUT_DASH_HELP}).")
@click.option("--on-error", type=click.Choice(["fail", "skip"]), default="fail", show_default=True, help="With --targets: stop at a bad row, or skip it.")
@click.option("--resume", is_flag=True, help="With --targets and -o: continue an interrupted run.")
@click.option("--chunk-size", type=int, default=None, metavar="N", help=f"With --targets: targets solved and written together (default {DEFAULT_CHUNK_SIZE}).")
@click.option("--rad", is_flag=True, help="Angles in --target and revolute values in --q0 are radians.")
@click.option("--q0", "q0_text", metavar='"q1 q2 ..."', help="Start joint values (deg | m). Default: home (all 0).")
@click.option(
    "--method",
    type=click.Choice(["auto", "analytic", "sr", "pinv"]),
    default="auto",
    show_default=True,
    help="analytic: every solution in closed form (arms whose DH table allows it); sr: singularity-robust Newton "
    "(paper eq. 8-10); pinv: pseudoinverse Newton; auto: analytic when the arm has a closed form, else sr.",
)
@click.option("--all", "want_all", is_flag=True, help="Closed form: list every solution (each branch once, inside the limits and outside), closest to --q0 first.")
@click.option("--all-turns", is_flag=True, help="Closed form, with --all implied: list every 2π copy of each branch inside the joint limits.")
@click.option("--family-tol", type=float, default=None, metavar="TOL",
              help="Closed form for an arm within TOL of a family (rad, and of the arm's size for distances): solved on the "
              "nearest exact arm, each solution polished on this one. Default 1e-6; 0: exact families only.")
@click.option("--fix", "fix_text", metavar="JOINT=VALUE", help="7-joint arm: lock a joint (number or name; deg | m) and solve the other 6 in closed form.")
@click.option("--eps", type=float, default=None, help="Tolerance on every element of the scaled pose error. Default 5e-7.")
@click.option("--max-iter", type=int, default=None, help="Newton steps per attempt (an attempt also ends early when it stalls). Default 50.")
@click.option("--mu", type=float, default=None, help="Threshold μ on ω_{k+1}/ω_k (paper eq. 10). Default 1/√10.")
@click.option("--lambda0", type=float, default=None, help="λ0 of eq. 10. Default 0.1·eps.")
@click.option("--damping", type=float, default=None, help="Fixed λ instead of eq. 10 (sr only).")
@click.option("--task", default="full", show_default=True, help="Rows to meet: full, position, planar (x y yaw), or a mask like xyz+yaw.")
@click.option("--restarts", type=int, default=None, help="Random restarts after a failed attempt. Default 50; 0 = one attempt.")
@click.option("--seed", type=int, default=None, help="Seed of the random restarts. Default 0: every run, and every row of --targets, gets the same restarts.")
@click.option("--trace", is_flag=True, help="Show every iteration's error, ω and λ.")
@click.option("--payload", type=float, default=None, metavar="KG",
              help="A payload of this mass held at the tool: a solution over an effort limit does not count, the solver "
              "tries its other restarts or branches; torques and loads are printed.")
@click.option("--payload-com", metavar='"x y z"', help="The payload's centre of mass in the tool frame, m. Default: the tool point.")
@click.option("--gravity", "gravity_text", metavar='"gx gy gz"', default=None,
              help="With --payload: gravity in the world frame, m/s^2. Default: 0 0 -9.81.")
@click.option("--collision", is_flag=True,
              help="Check each solution for self-collision and the floor: a colliding one does not count, the solver tries "
              "its other restarts or branches (the modules' collision primitives).")
@click.option("--obstacles", "obstacles_path", type=click.Path(dir_okay=False), metavar="FILE.yaml",
              help="Obstacles (primitives in the world frame) a solution must not touch; implies --collision.")
@click.option("--floor", type=float, default=None, metavar="Z", help="With --collision: the floor's height in the world frame, m. Default 0.")
@click.option("--no-floor", is_flag=True, help="With --collision: no floor (self-collision and obstacles only).")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object (SI units).")
@config_options
@user_errors
def ik(
    config: str,
    target: str | None,
    target_matrix: str | None,
    targets_path: str | None,
    output: str | None,
    on_error: str,
    resume: bool,
    chunk_size: int | None,
    rad: bool,
    q0_text: str | None,
    method: str,
    eps: float | None,
    max_iter: int | None,
    mu: float | None,
    lambda0: float | None,
    damping: float | None,
    task: str,
    restarts: int | None,
    seed: int | None,
    trace: bool,
    as_json: bool,
    urdf_base: str | None,
    urdf_tip: str | None,
    want_all: bool = False,
    all_turns: bool = False,
    family_tol: float | None = None,
    fix_text: str | None = None,
    payload: float | None = None,
    payload_com: str | None = None,
    gravity_text: str | None = None,
    collision: bool = False,
    obstacles_path: str | None = None,
    floor: float | None = None,
    no_floor: bool = False,
) -> None:
    """Joint values that put the tool of CONFIG at a target pose (Newton-Raphson, paper section 4).

    With --payload every solution has its joint torques, and one over an effort limit does not count
    (every module after the first joint needs a mass). With --collision or --obstacles a
    solution that collides (itself, the floor, an obstacle) does not count.

    Exit status: 0 converged, 3 not converged (best attempt printed), 2 invalid input.
    """
    from rmms_cli.kinematics.jacobian import task_rows

    _check_target_sources(target, target_matrix, targets_path, output, on_error, resume, chunk_size, trace)
    options, numeric_given = _ik_options(method, eps, max_iter, mu, lambda0, damping, task, restarts, seed, trace)
    rows = task_rows(options.task)
    arm = load_arm(config, urdf_base, urdf_tip)
    q0 = start_option(arm, q0_text, rad)
    from rmms_cli.cli import ik_checks, ik_effort

    check = ik_checks.solution_checks(arm, ik_effort.payload_check(arm, payload, payload_com, gravity_text), collision,
                                      obstacles_path, floor, no_floor)

    from rmms_cli.cli import ik_analytic

    fix = ik_analytic.parse_fix(arm, fix_text, rad)
    family_tol = ik_analytic.check_family_tol(family_tol, method)
    want_all = want_all or all_turns
    _, analytic = ik_analytic.choose_method(arm, method, task, numeric_given, fix, want_all, family_tol)
    if targets_path is not None:
        code = _solve_targets_file(arm, targets_path, output, on_error, resume, chunk_size, q0, options, analytic,
                                   want_all, check, all_turns)
    elif analytic is not None:
        code = ik_analytic.run_one(arm, analytic, _target_from_options(target, target_matrix, rad), q0, as_json,
                                   want_all, check, payload, all_turns)
    else:
        code = _solve_one_target(arm, _target_from_options(target, target_matrix, rad), target is not None, q0,
                                 options, rows, as_json, trace, check, payload)
    if code:
        click.get_current_context().exit(code)


def _check_target_sources(target: str | None, target_matrix: str | None, targets_path: str | None,
                          output: str | None, on_error: str, resume: bool, chunk_size: int | None, trace: bool) -> None:
    """Exactly one of --target, --target-matrix, --targets; the batch options only with --targets."""
    given = [name for name, v in (("--target", target), ("--target-matrix", target_matrix), ("--targets", targets_path)) if v is not None]
    if len(given) != 1:
        raise UserError(
            "give exactly one of --target, --target-matrix or --targets"
            + (f" (got {', '.join(given)})" if given else "")
        )
    if targets_path is None:
        for opt, val in (("-o/--output", output), ("--resume", resume or None), ("--chunk-size", chunk_size)):
            if val is not None:
                raise UserError(f"{opt} goes with --targets")
        if on_error != "fail":
            raise UserError("--on-error goes with --targets")
    elif trace:
        raise UserError("--trace shows one target; it does not go with --targets")


def _ik_options(method: str, eps: float | None, max_iter: int | None, mu: float | None, lambda0: float | None,
                damping: float | None, task: str, restarts: int | None, seed: int | None, trace: bool,
                ) -> tuple[IKOptions, list[str]]:
    """The checked IKOptions of the flags (those of sr for the analytic methods) and the numeric flags given."""
    from rmms_cli.ik import IKOptions, check_options

    numeric_given = [
        name
        for name, v in (("--eps", eps), ("--max-iter", max_iter), ("--mu", mu), ("--lambda0", lambda0), ("--damping", damping),
                        ("--restarts", restarts), ("--seed", seed), ("--trace", trace or None))
        if v is not None
    ]
    method = method if method in ("sr", "pinv") else "sr"  # the numeric options are checked as for sr
    kwargs: dict[str, Any] = {"method": method, "eps": eps, "task": task, "seed": seed, "trace": trace, "lambda0": lambda0, "damping": damping}
    if max_iter is not None:
        kwargs["max_iter"] = max_iter
    if mu is not None:
        kwargs["mu"] = mu
    if restarts is not None:
        kwargs["restarts"] = restarts
    options = IKOptions(**kwargs)
    with flag_errors():
        check_options(options)
    return options, numeric_given


def _solve_targets_file(arm: object, targets_path: str, output: str | None, on_error: str, resume: bool,
                        chunk_size: int | None, q0: np.ndarray | None, options: object, analytic: object,
                        want_all: bool, check: SolutionChecks | None = None, all_turns: bool = False) -> int:
    """--targets: the batch run (numeric or analytic); its exit status.

    The file is read once, by the batch job, which counts the rows of a short file as it starts
    (the IK backend: numpy for at most :data:`rmms_cli.arm.solve.NUMBA_MIN_TARGETS` targets).
    """
    from rmms_cli.arm.solve import NUMBA_MIN_TARGETS, batch_backend, batch_chunk
    from rmms_cli.batch.jobs import run_ik_targets
    from rmms_cli.cli.progress import progress_bar

    def make_solve_chunk(rows: int | None):  # noqa: ANN202 - rows: the file's targets when few, else None
        if analytic is None and batch_backend(rows) == "auto":  # a batch large enough for the compiled backend, or a pipe
            note_numpy_backend()
        return batch_chunk(arm, analytic, q0, want_all, options, rows, check, all_turns)  # type: ignore[arg-type]

    extra: dict[str, Any] = {"all_solutions": True} if want_all else {}
    return run_ik_targets(
        arm,
        targets_path,
        output,
        make_solve_chunk=make_solve_chunk,
        few=NUMBA_MIN_TARGETS,
        on_error=on_error,
        resume=resume,
        chunk_size=DEFAULT_CHUNK_SIZE if chunk_size is None else chunk_size,
        progress=progress_bar,
        effort=check is not None and check.effort is not None and not want_all,
        collision=check is not None and check.collision is not None and not want_all,
        branches=analytic is not None and check is None and not want_all,  # the closed form's branch per line
        **extra,
    )


def _solve_one_target(arm: Any, world_T_target: np.ndarray, from_target: bool, q0: np.ndarray | None,
                      options: Any, rows: np.ndarray, as_json: bool, trace: bool, check: SolutionChecks | None = None,
                      payload: float | None = None) -> int:
    """One target, numeric: the result printed (a table, or --json); its exit status.

    With validity checks (a payload, collision) a converged attempt that fails one does not count: the next
    restarts are tried (:func:`rmms_cli.arm.validity.with_checks`).
    """
    from rmms_cli.arm.validity import with_checks
    from rmms_cli.cli import ik_checks, ik_effort
    from rmms_cli.ik import requested_backend, result_to_json, solve

    # One target: the plain build takes about a millisecond, less than loading numba's compiled code
    # (~0.5-1 s), so the compiled backend is used only when asked for (RMMS_IK_BACKEND=numba).
    choice, strict = requested_backend()
    backend = ("numba" if strict else "auto") if choice == "numba" else "numpy"
    with flag_errors({**IK_FLAGS, "target": "--target" if from_target else "--target-matrix"}):
        result = solve(arm.dh, world_T_target, q0, options, backend=backend)
        if check is not None:
            result = with_checks(arm, world_T_target[None], q0, options, [result], check, backend)[0]
    if as_json:
        obj = result_to_json(result)
        if check is not None and check.effort is not None:
            obj = ik_effort.json_keys(arm, obj)
        if not result.converged and not ik_checks.failed_check(result) and len(rows) > arm.n:
            obj["message"] = f"{obj.get('message', '')}; {_cannot_meet_sentence(arm, len(rows))}".lstrip("; ")
        if trace:
            obj["trace"] = result.trace
        echo_json(obj)
    else:
        _print_result(arm, result, options, rows, payload, check)
    if result.converged:
        return 0
    if as_json:
        note(f"Not converged: {result.message}")
    return EXIT_NOT_CONVERGED


ik.interrupt_report = _interrupt_report  # type: ignore[attr-defined]  # read by cli/main's wrapper
