"""``rmms experiment singularity`` and ``roundtrip``: the paper's pseudoinverse vs singularity-robust comparisons (Table 1, Figures 6-7)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import click
import numpy as np

from rmms_cli.cli.common import (
    UserError,
    config_options,
    console,
    echo_json,
    load_arm,
    new_table,
    report_written,
    text_block,
    user_errors,
)
from rmms_cli.cli.outputs import (
    check_picture_output,
    write_picture,
)


@click.group("experiment")
def experiment() -> None:
    """Reproductions of the paper's experiments."""


def _check_common(lambda0: float | None, mu: float | None, plot_path: str | None) -> None:
    from rmms_cli.ik.options import lambda0_problem, mu_problem

    for flag, problem in (("--lambda0", None if lambda0 is None else lambda0_problem(lambda0)), ("--mu", None if mu is None else mu_problem(mu))):
        if problem is not None:
            raise UserError(f"{flag}: {problem}")
    check_picture_output(plot_path, "--plot")  # the name, before any work
    if plot_path is not None:
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            raise UserError("--plot needs matplotlib, which is not installed: pip install matplotlib (or, from a clone of rmms: pip install '.[plot]')") from None


_FLAGS = {"points": "--points", "max_iter": "--max-iter", "fractions": "--fraction", "mu": "--mu", "past_reach": "--past-reach"}


def _load(config: str, urdf_base: str | None, urdf_tip: str | None, plot_path: str | None, **protocol: Any):  # noqa: ANN202
    """The arm and its experiment, with the protocol options (:func:`rmms_cli.experiments.protocols.with_protocol`) applied."""
    from rmms_cli.errors import RmmsInputError
    from rmms_cli.experiments.protocols import with_protocol
    from rmms_cli.experiments.singularity import parse_experiment

    arm = load_arm(config, urdf_base, urdf_tip)
    check_picture_output(plot_path, "--plot")  # again, now that the config and its catalog are known: not one of them
    spec = parse_experiment(arm.assembly.metadata.get("experiment"), arm.dh, config)
    try:
        spec = with_protocol(spec, arm.dh, **protocol)
    except RmmsInputError as exc:
        raise UserError(f"{_FLAGS.get(exc.source or '', str(exc.source))}: {exc.message}") from None
    return arm, spec


def _method_json(r: dict) -> dict:
    return {k: v for k, v in r.items() if k not in ("omega", "q", "lambda")} | {"omega_path": r["omega"], "lambda_path": r["lambda"]}


def _method_options(fn: Callable) -> Callable:
    """The options both experiments take after --plot: --lambda0, --mu, --max-iter, --json and the config's."""
    fn = config_options(fn)
    fn = click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")(fn)
    fn = click.option("--max-iter", type=int, default=None, help="Newton steps per path point instead of the config's max_iter (1: one step per control tick).")(fn)
    fn = click.option("--mu", type=float, default=None, help="μ of eq. 10 instead of the config's (default 1/√10, the paper's choice).")(fn)
    return click.option("--lambda0", type=float, default=None, help="λ0 for sr instead of the config's (default 0.1·eps, the paper's choice).")(fn)


@experiment.command("singularity")
@click.argument("config", type=click.Path(dir_okay=False))
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False), help="Draw ω along the path for both methods into this image (needs matplotlib: pip install '.[plot]').")
@click.option("--points", type=int, default=None, help="Path points per path instead of the config's (1: one point-to-point solve to the goal).")
@click.option("--fraction", "fractions", type=float, multiple=True,
              help="A path length, as a fraction of the way to the singular pose, instead of the config's fractions (repeatable; up to 2, beyond 1 the goal is past the reach).")
@click.option("--past-reach", type=float, default=None, metavar="M",
              help="End the way M metres past the reach (the singular pose moved out along the direction it cannot move in) instead of at the singular pose.")
@_method_options
@user_errors
def singularity(config: str, plot_path: str | None, points: int | None, fractions: tuple[float, ...], past_reach: float | None, lambda0: float | None,
                mu: float | None, max_iter: int | None, as_json: bool, urdf_base: str | None, urdf_tip: str | None) -> None:
    """The paper's Table 1: from a nearly singular start toward the singularity, with pinv and with sr.

    The start, the singular configuration (toward) and the path lengths
    (fractions) are in the config's top-level 'experiment:' key (see
    configs/experiment_*.yaml). Each path point is one closed-loop solve of the
    tracking loop (rmms track). Reports ω at start and end and the largest joint
    motion from one path point to the next.
    """
    from rmms_cli.experiments.singularity import table1_runs

    _check_common(lambda0, mu, plot_path)
    arm, spec = _load(config, urdf_base, urdf_tip, plot_path, points=points, max_iter=max_iter, fractions=fractions or None, mu=mu,
                      past_reach=past_reach)
    runs = table1_runs(arm.dh, spec, lambda0)
    if plot_path is not None:
        _plot({f"{m}, {_fraction_label(run)}": r for run in runs for m, r in run["methods"].items()}, plot_path, arm.assembly.name, "path point")
    if as_json:
        echo_json(
            {
                "name": arm.assembly.name,
                "task": spec.task_name,
                "eps": spec.eps,
                "mu": spec.mu,
                "max_iter": spec.max_iter,
                "points": int(runs[-1]["methods"]["sr"]["points"]),
                "omega_singular": runs[-1]["omega_target"],
                "methods": {m: _method_json(r) for m, r in runs[-1]["methods"].items()},
                "runs": [
                    {"fraction": run["fraction"], "path_length": run["path_length"], "methods": {m: _method_json(r) for m, r in run["methods"].items()}}
                    for run in runs
                ],
            }
        )
        return
    sr_lambda0 = runs[-1]["methods"]["sr"]["lambda0"]
    table = new_table(
        f"{arm.assembly.name}: pinv vs sr (λ0 = {sr_lambda0:.1e}, μ = {spec.mu:.3g}), ω on the scaled arm, task {spec.task_name}",
        ["fraction", "path (mm)", "method", "ω_i", "ω_f", "max |Δq| (rad | m)", "largest λ", "reached"],
    )
    for run in runs:
        for m, r in run["methods"].items():
            table.add_row(
                "-" if run["fraction"] is None else f"{run['fraction']:g}",
                f"{run['path_length'] * 1e3:.3g}",
                m,
                f"{r['omega_start']:.2e}",
                f"{r['omega_end']:.2e}",
                f"{r['max_dq']:.3g}",
                f"{r['max_lambda']:.1e}",
                f"{r['converged_points']}/{r['points']}",
            )
    out = console()
    out.print(table)
    if spec.description:
        out.print(text_block(spec.description))
    if past_reach is not None:  # the config's description speaks of the singular pose: say where the path ends instead
        out.print(text_block(f"--past-reach {past_reach:g}: the way ends {past_reach * 1e3:g} mm past the reach (the singular pose moved out, "
                             "its orientation kept), not at the singular pose."))
    if plot_path is not None:
        report_written(plot_path, f"ω along the path of {arm.assembly.name}, pinv and sr")


def _fraction_label(run: dict) -> str:
    if run["fraction"] is None:
        return f"{run['path_length'] * 1e3:.3g} mm"
    return f"{run['fraction']:g} of the way ({run['path_length'] * 1e3:.3g} mm)"


@experiment.command("roundtrip")
@click.argument("config", type=click.Path(dir_okay=False))
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False), help="Draw ω along the round trip for both methods into this image (needs matplotlib).")
@_method_options
@user_errors
def roundtrip(config: str, plot_path: str | None, lambda0: float | None, mu: float | None, max_iter: int | None, as_json: bool,
              urdf_base: str | None, urdf_tip: str | None) -> None:
    """The paper's Figures 6-7: from a nearly singular start to a distant point and back, with pinv and with sr.

    The distant point is the config's 'experiment: roundtrip: via' (joint
    values); the paper reports ω on return 8.82e-2 (pinv) and 2.91e-1 (sr).
    """
    from rmms_cli.experiments.singularity import roundtrip_experiment

    _check_common(lambda0, mu, plot_path)
    arm, spec = _load(config, urdf_base, urdf_tip, plot_path, max_iter=max_iter, mu=mu)
    result = roundtrip_experiment(arm.dh, spec, lambda0)
    if plot_path is not None:
        _plot(result["methods"], plot_path, arm.assembly.name, "path point (out and back)")
    if as_json:
        echo_json({"name": arm.assembly.name, "task": result["task_name"], "eps": spec.eps, "mu": spec.mu, "max_iter": spec.max_iter, "points": result["points"],
                   "via_position": result["via_position"], "methods": {m: _method_json(r) for m, r in result["methods"].items()}})
        return
    table = new_table(
        f"{arm.assembly.name}: to ({', '.join(f'{v:.3g}' for v in result['via_position'])}) m and back, ω on the scaled arm, task {result['task_name']}",
        ["method", "λ0", "ω start", "ω far point", "smallest ω", "ω on return", "paper", "largest λ", "reached"],
    )
    paper = {"pinv": "8.82e-02", "sr": "2.91e-01"}
    for m, r in result["methods"].items():
        table.add_row(m, f"{r['lambda0']:.1e}", f"{r['omega_start']:.2e}", f"{r['omega_via']:.2e}", f"{r['omega_min']:.2e}", f"{r['omega_end']:.2e}",
                      paper[m], f"{r['max_lambda']:.1e}", f"{r['converged_points']}/{r['points']}")
    console().print(table)
    if plot_path is not None:
        report_written(plot_path, f"ω along the round trip of {arm.assembly.name}, pinv and sr")


def _plot(results: dict, path: str, name: str, xlabel: str) -> None:
    """ω along the path for every run (the paper's Figures 6-7 idea), as a PNG at ``path``."""
    from rmms_cli.plotting.figures import plain_text, render_series

    series = {f"{m} (ω_f = {r['omega_end']:.2e})": np.maximum(r["omega"], 1e-300) for m, r in results.items()}
    write_picture(path, "--plot", lambda tmp: render_series(series, tmp, title=f"{plain_text(name)}: manipulability along the path",
                                                            ylabel="ω (scaled arm)", xlabel=xlabel))
