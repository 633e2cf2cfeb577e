"""``rmms plot``: a 3-D picture of the arm (drawing in :mod:`rmms_cli.plotting`)."""

from __future__ import annotations

import io
import re
import sys
from typing import TYPE_CHECKING

import click

from rmms_cli.cli.common import (
    UserError,
    config_options,
    joint_values_option,
    limit_violations,
    load_arm,
    parse_numbers,
    report_written,
    user_errors,
    warn,
)
from rmms_cli.cli.outputs import (
    check_picture_output,
    write_picture,
)

if TYPE_CHECKING:
    from rmms_cli.collision.primitives import Primitive

#: Largest --workspace cloud (points).
MAX_WORKSPACE = 200_000
#: Largest |--floor| height, metres.
MAX_FLOOR = 100.0
_SIZE = re.compile(r"\s*(\d+)\s*[xX]\s*(\d+)\s*\Z")


def _parse_size(text: str) -> tuple[int, int]:
    m = _SIZE.match(text)
    if not m:
        raise UserError(f"--size: expected WIDTHxHEIGHT in pixels such as 1000x900, got {text!r}")
    w, h = int(m.group(1)), int(m.group(2))
    if not (200 <= w <= 6000 and 200 <= h <= 6000):
        raise UserError(f"--size: width and height must be between 200 and 6000 pixels, got {w}x{h}")
    return w, h


def _obstacles(path: str | None) -> tuple[Primitive, ...]:
    """The primitives of an --obstacles file (read before the output is checked: the file is an input)."""
    if path is None:
        return ()
    from rmms_cli.formats.yaml_obstacles import load_obstacles

    return load_obstacles(path)


@click.command("plot")
@click.argument("config", type=click.Path(dir_okay=False))
@click.option("--q", "q_text", metavar='"q1 q2 ..."', help="Joint values: degrees (revolute) and metres (prismatic). Default: home (all 0).")
@click.option("--rad", is_flag=True, help="Revolute values in --q are radians.")
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), help="Picture file (.png, .svg or .pdf); - writes a PNG to stdout.")
@click.option(
    "--frames",
    type=click.Choice(["dh", "modules", "both", "none"]),
    default="both",
    show_default=True,
    help="Which frames to draw: DH frames {i=n}, modular frames [j=n], both or none.",
)
@click.option("--workspace", type=click.IntRange(0, MAX_WORKSPACE), default=0, metavar="N", help="Add a cloud of N tool points at random q inside the limits.")
@click.option("--size", "size_text", default="1000x900", show_default=True, metavar="WxH", help="Picture size in pixels.")
@click.option("--view", "view_text", metavar='"ELEV AZIM"', help="Camera elevation and azimuth in degrees (default 22 -58).")
@click.option("--seed", type=click.IntRange(0, 2**63 - 1), default=0, show_default=True, help="Random seed of the --workspace cloud.")
@click.option("--obstacles", "obstacles_file", type=click.Path(dir_okay=False), metavar="FILE.yaml",
              help="Obstacles (primitives in the world frame) to draw and check the arm against.")
@click.option("--floor", type=click.FloatRange(-MAX_FLOOR, MAX_FLOOR), default=None, metavar="HEIGHT",
              help="Height of the floor plane in the world frame, metres (drawn and checked). Default 0.")
@click.option("--no-floor", is_flag=True, help="No floor plane.")
@click.option("--bodies/--no-bodies", default=True, show_default=True, help="Draw the modules' collision primitives (the colliding ones red).")
@config_options
@user_errors
def plot(
    config: str,
    q_text: str | None,
    rad: bool,
    output: str,
    frames: str,
    workspace: int,
    size_text: str,
    view_text: str | None,
    seed: int,
    obstacles_file: str | None,
    floor: float | None,
    no_floor: bool,
    bodies: bool,
    urdf_base: str | None,
    urdf_tip: str | None,
) -> None:
    """Draw CONFIG at joint values --q: modules, joint axes, DH and modular frames (paper, Figure 3),
    the modules' collision primitives, the floor and --obstacles (what collides in red)."""
    from rmms_cli.plotting.figures import MatplotlibMissing, render_arm

    to_stdout = output == "-"
    if to_stdout and sys.stdout.isatty():
        raise UserError("-o -: stdout is a terminal, not a place for a PNG; redirect it (> arm.png) or give a file name")
    if not to_stdout:
        check_picture_output(output, "-o/--output")  # the format and the directory, before the arm is loaded
    size = _parse_size(size_text)
    view = (22.0, -58.0)
    if view_text is not None:
        elev, azim = parse_numbers(view_text, "--view", 2, "angles (elevation azimuth)")
        view = (float(elev), float(azim))
    if no_floor and floor is not None:
        raise UserError("--floor and --no-floor: give one of them")
    arm = load_arm(config, urdf_base, urdf_tip)
    q = joint_values_option(arm, q_text, "--q", rad)
    for line in limit_violations(arm, q):
        warn(line)
    obstacles = _obstacles(obstacles_file)
    draw = {"frames": frames, "workspace": workspace, "size_px": size, "view": view, "seed": seed, "bodies": bodies,
            "floor": None if no_floor else (floor or 0.0), "obstacles": obstacles}
    if not to_stdout:
        check_picture_output(output, "-o/--output")  # again, now that the config and its catalog are known: not one of them
    try:
        if to_stdout:
            target = io.BytesIO()
            render_arm(arm.assembly, arm.dh, q, target, **draw)  # type: ignore[arg-type]  # matplotlib writes a PNG to a file object
        else:
            write_picture(output, "-o/--output", lambda name: render_arm(arm.assembly, arm.dh, q, name, **draw))  # type: ignore[arg-type]
    except MatplotlibMissing as exc:
        raise UserError(str(exc)) from None
    except OSError as exc:
        raise UserError(f"-o/--output {output}: cannot write the picture: {exc.strerror or exc}") from None
    if to_stdout:
        sys.stdout.buffer.write(target.getvalue())
        sys.stdout.buffer.flush()
        return
    report_written(output, f"{arm.assembly.name}, {size[0]}x{size[1]} px")
