"""``rmms import-hrdf`` and ``rmms hrdf``: HEBI's HRDF in and out (the format is in :mod:`rmms_cli.formats.hrdf`)."""

from __future__ import annotations

import os
from pathlib import Path

import click

from rmms_cli.cli.common import (
    config_options,
    load_arm,
    report_written,
    user_errors,
    warn,
)
from rmms_cli.cli.outputs import (
    STDOUT_DASH_HELP,
    check_text_output,
    stdout_dash,
    write_text_output,
)


def _catalog_reference(output: str | None) -> str:
    """The path to write as ``catalog:``, relative to the folder of the written file (the current folder for stdout).

    The nearest ``modules_db/hebi.yaml`` in that folder or above it (a checkout of rmms) when it is the
    catalog the reader used (same content), else the installed catalog.
    """
    from rmms_cli.formats.hrdf import HEBI_CATALOG

    folder = Path(os.path.dirname(os.path.abspath(output)) if output else os.getcwd()).resolve()
    installed = Path(os.path.realpath(HEBI_CATALOG))
    target = installed
    for parent in (folder, *folder.parents):
        candidate = parent / "modules_db" / "hebi.yaml"
        try:
            if candidate.is_file() and candidate.read_bytes() == installed.read_bytes():
                target = candidate
                break
        except OSError:
            continue
    return os.path.relpath(target, folder).replace(os.sep, "/")


@click.command("import-hrdf")
@click.argument("hrdf_file", metavar="KIT.hrdf", type=click.Path(dir_okay=False))
@click.option("-o", "--output", type=click.Path(dir_okay=False), callback=stdout_dash,
              help=f"Write the assembly YAML here (default: stdout; {STDOUT_DASH_HELP}).")
@user_errors
def import_hrdf(hrdf_file: str, output: str | None) -> None:
    """Turn a HEBI HRDF kit into an assembly YAML on modules_db/hebi.yaml.

    Every actuator, bracket, link and gripper becomes the module of the same
    name (links with their extension and twist as params); rigid bodies and
    joints become modules of the written file, and the end effector its tool.
    The catalog path is written relative to the output file. The modular FK of
    the written assembly equals the kit's.
    """
    from rmms_cli.dh.generation import generate_dh
    from rmms_cli.formats.hrdf import assembly_to_yaml_on_catalog, load_hrdf_assembly

    assembly = load_hrdf_assembly(hrdf_file)
    check_text_output(output, "assembly YAML")
    generate_dh(assembly.chain(), assembly.name)  # an arm we cannot tabulate is refused here, not later
    text = assembly_to_yaml_on_catalog(assembly, _catalog_reference(output))
    write_text_output(text, output, "assembly YAML")
    info = assembly.metadata["hrdf"]
    for warning in info["warnings"]:
        warn(warning)
    if not info["end_effector"]:
        warn("the kit has no <end-effector>: the tool point is the output of the last element")
    if output is not None:
        chain = assembly.chain()
        report_written(output, f"{assembly.name}, {len(assembly.stages)} modules, {chain.n_joints} joints (HRDF {info['version']})")


@click.command("hrdf")
@click.argument("config", type=click.Path(dir_okay=False))
@click.option("-o", "--output", type=click.Path(dir_okay=False), callback=stdout_dash,
              help=f"Write the HRDF here (default: stdout; {STDOUT_DASH_HELP}).")
@config_options
@user_errors
def export_hrdf(config: str, output: str | None, urdf_base: str | None, urdf_tip: str | None) -> None:
    """Write the assembly CONFIG as a HEBI HRDF 1.6.0 kit.

    Modules of modules_db/hebi.yaml become their HRDF elements, other link
    modules rigid bodies, other joint modules a <joint> between rigid bodies,
    twists (sigma) rigid bodies, the tool point a Custom end effector. An
    assembly whose neighbouring HEBI elements do not mate is refused (HEBI's
    tools would refuse the file).
    """
    from rmms_cli.formats.hrdf import assembly_elements, assembly_to_hrdf

    arm = load_arm(config, urdf_base, urdf_tip)
    check_text_output(output, "HRDF")
    text = assembly_to_hrdf(arm.assembly)
    write_text_output(text, output, "HRDF")
    if output is not None:
        elements = assembly_elements(arm.assembly)
        report_written(output, f"{arm.assembly.name}, {len(elements)} elements, {arm.n} joints")
