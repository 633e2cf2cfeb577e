"""``rmms catalog import``: a CoBRA module file (JSON) as a YAML catalog (the format is :mod:`rmms_cli.formats.cobra`)."""

from __future__ import annotations

import click

from rmms_cli.cli.common import report_written, user_errors, warn
from rmms_cli.cli.outputs import STDOUT_DASH_HELP, check_text_output, stdout_dash, write_text_output
from rmms_cli.errors import printable


@click.group("catalog")
def catalog() -> None:
    """Module catalogs: import one from another format."""


@catalog.command("import")
@click.argument("json_file", metavar="FILE.json", type=click.Path(dir_okay=False))
@click.option("-o", "--output", type=click.Path(dir_okay=False), callback=stdout_dash,
              help=f"Write the catalog YAML here (default: stdout; {STDOUT_DASH_HELP}).")
@user_errors
def import_catalog(json_file: str, output: str | None) -> None:
    """Turn a CoBRA module database (timor-python's modules.json) into a YAML catalog.

    Every module becomes the catalog module named by its CoBRA ID (its name is
    the description), with its joints, bodies, connectors (interface types and
    mates) and collision primitives; the catalog read back has the JSON's
    forward kinematics. An assembly or search may also name the JSON file
    itself as its catalog.
    """
    from pathlib import Path

    from rmms_cli.formats.cobra_catalog import load_cobra_catalog
    from rmms_cli.formats.cobra_yaml import catalog_yaml

    cobra = load_cobra_catalog(json_file)  # first: the JSON is then an input of the run, which -o may not name
    check_text_output(output, "catalog YAML")
    write_text_output(catalog_yaml(cobra, Path(json_file).name), output, "catalog YAML")
    for key, notes in cobra.notes.items():
        for line in notes:
            warn(printable(f"module {key!r}: {line}"))
    for key, meshes in cobra.meshes.items():
        warn(printable(f"module {key!r}: collision mesh without a primitive, kept as a comment: {'; '.join(meshes)}"))
    if output is not None:
        joints = sum(getattr(m, "dof", 1) if m.kind == "joint" else 0 for m in cobra.modules.values())
        capsules = sum(map(len, cobra.capsules.values()))
        report_written(output, f"{len(cobra.modules)} modules ({joints} joints), {len(cobra.rules.mates or ())} connector types in mates, "
                               f"{capsules} meshes as bounding primitives")
