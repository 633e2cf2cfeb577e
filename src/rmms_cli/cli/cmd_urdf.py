"""``rmms import-urdf`` and ``rmms urdf``: URDF in and out (the math is in :mod:`rmms_cli.formats.urdf`)."""

from __future__ import annotations

import click

from rmms_cli.cli.common import (
    config_options,
    load_arm,
    report_written,
    user_errors,
)
from rmms_cli.cli.outputs import (
    STDOUT_DASH_HELP,
    check_text_output,
    stdout_dash,
    write_text_output,
)


@click.command("import-urdf")
@click.argument("urdf_file", metavar="FILE.urdf", type=click.Path(dir_okay=False))
@click.option("--base", "base_link", metavar="LINK", help="First link of the chain (default: the root link).")
@click.option("--tip", "tip_link", metavar="LINK", help="Last link of the chain (default: the only leaf).")
@click.option("-o", "--output", type=click.Path(dir_okay=False), callback=stdout_dash,
              help=f"Write the assembly YAML here (default: stdout; {STDOUT_DASH_HELP}).")
@user_errors
def import_urdf(urdf_file: str, base_link: str | None, tip_link: str | None, output: str | None) -> None:
    """Turn the serial chain BASE -> TIP of a URDF into a self-contained assembly YAML.

    Every joint on the path becomes a module: revolute and continuous joints
    become revolute joint modules, prismatic joints prismatic ones, and fixed
    joints link modules. The modular FK of the written assembly equals the URDF's FK.
    """
    from rmms_cli.dh.generation import generate_dh
    from rmms_cli.formats.urdf import assembly_to_yaml, load_urdf_assembly

    assembly = load_urdf_assembly(urdf_file, base_link=base_link, tip_link=tip_link)
    check_text_output(output, "assembly YAML")
    generate_dh(assembly.chain(), assembly.name)  # an arm we cannot tabulate is refused here, not later
    text = assembly_to_yaml(assembly)
    write_text_output(text, output, "assembly YAML")
    if output is not None:
        chain = assembly.chain()
        info = assembly.metadata["urdf"]
        report_written(
            output,
            f"{assembly.name}, {len(assembly.stages)} modules, {chain.n_joints} joints ({info['base_link']} -> {info['tip_link']})",
        )


@click.command("urdf")
@click.argument("config", type=click.Path(dir_okay=False))
@click.option("-o", "--output", type=click.Path(dir_okay=False), callback=stdout_dash,
              help=f"Write the URDF here (default: stdout; {STDOUT_DASH_HELP}).")
@config_options
@user_errors
def export_urdf(config: str, output: str | None, urdf_base: str | None, urdf_tip: str | None) -> None:
    """Write a URDF of the assembly CONFIG: one link per module, its joints, base and tool links."""
    from rmms_cli.formats.urdf import assembly_to_urdf

    arm = load_arm(config, urdf_base, urdf_tip)
    check_text_output(output, "URDF")
    text = assembly_to_urdf(arm.assembly)
    write_text_output(text, output, "URDF")
    if output is not None:
        report_written(output, f"{arm.assembly.name}, {arm.n} joints (links world -> base_link -> ... -> tool0)")
