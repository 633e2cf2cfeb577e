"""Reading an assembly file whatever its format: the dispatch over YAML, URDF and HRDF.

It sits above the three readers (:mod:`rmms_cli.formats.yaml_schema`, :mod:`rmms_cli.formats.urdf`,
:mod:`rmms_cli.formats.hrdf`), which do not import it: the HRDF reader uses the YAML module's
catalog reader, so the dispatch cannot live in the YAML module without an import cycle.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from rmms_cli.formats.yaml_reader import load_yaml_document
from rmms_cli.formats.yaml_schema import parse_assembly
from rmms_cli.limits import check_arm_size
from rmms_cli.modular.assembly import Assembly


def load_assembly(path: str | os.PathLike, **urdf_options: Any) -> Assembly:
    """Read an assembly file: YAML, or a ``.urdf`` or ``.hrdf`` file (imported, see
    :mod:`rmms_cli.formats.urdf` and :mod:`rmms_cli.formats.hrdf`).

    This is the one place every input format passes through: whatever the
    format, the assembly returned is within :func:`rmms_cli.limits.check_arm_size`.

    Parameters
    ----------
    path
        The file; its suffix chooses the format (``.hrdf``, ``.urdf``, anything else is YAML).
    **urdf_options
        Passed to :func:`rmms_cli.formats.urdf.load_urdf_assembly` (``base_link``, ``tip_link``)
        for a URDF file.

    Returns
    -------
    Assembly
        The modules in order, lengths in metres and angles in radians.

    Raises
    ------
    RmmsInputError
        The file is missing or not a valid assembly of its format, or the arm is over the size limits.
    """
    if str(path).lower().endswith(".hrdf"):
        from rmms_cli.formats.hrdf import load_hrdf_assembly

        assembly = load_hrdf_assembly(path)
        check_arm_size(len(assembly.stages), len(assembly.joints), str(path))
        return assembly
    if str(path).lower().endswith(".urdf"):
        from rmms_cli.formats.urdf import load_urdf_assembly

        assembly = load_urdf_assembly(path, **urdf_options)
    else:
        doc = load_yaml_document(path)
        assembly = parse_assembly(doc.data, str(path), Path(path).parent, doc)
    check_arm_size(len(assembly.stages), len(assembly.joints), str(path))
    return assembly
