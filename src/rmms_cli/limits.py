"""The bounds on input shared by every format: sizes, nesting, module and joint counts, magnitudes, IK settings.

The readers of every file format (YAML catalogs and assemblies, URDF, HRDF, the
design-search file) and the command-line options take these bounds from here,
so that one limit means the same thing whatever the input came in. Bounds that
belong to one feature (the search file and ``rmms search``, ``rmms track``, the
formula language, HRDF includes) live next to its code; docs/security.md lists
every bound with the constant that holds it. A value
over a bound is a user's mistake (:class:`rmms_cli.errors.RmmsInputError`,
exit status 2), never a long run or a crash.
"""

from __future__ import annotations

import os

from rmms_cli import errors as _errors
from rmms_cli.errors import RmmsInputError

#: Largest input file read whole (YAML, URDF, HRDF), in bytes. Batch input files are streamed and have no size limit.
MAX_FILE_BYTES = 4 * 1024 * 1024
#: Largest document: YAML nodes (an alias counted at every use) or XML elements. Counted while the
#: document is read, so a runaway file stops there, in time and memory proportional to the limit.
MAX_DOCUMENT_NODES = 200_000
#: Deepest nesting of YAML collections or XML elements.
MAX_NESTING_DEPTH = 100

#: Largest number of modules in an assembly (YAML sequence, or links on the URDF/HRDF path).
MAX_MODULES = 2000
#: Largest number of joints in an arm, whatever format it was read from.
MAX_JOINTS = 500

#: Largest magnitude of any number in a file, an option or a batch row (in the file's units).
MAX_ABS_VALUE = 1e9

#: Newton steps per attempt or per path point: ``--max-iter`` and ``experiment.max_iter``.
MAX_ITER = 10_000
#: Path points of an ``experiment:`` section.
MAX_PATH_POINTS = 100_000
#: Newton steps an experiment may take per method (path points x max_iter), so that it ends in minutes.
MAX_EXPERIMENT_STEPS = 1_000_000
#: Convergence tolerance ``eps`` (``--eps``, ``experiment.eps``): below the lower bound double precision cannot meet it.
EPS_RANGE = (1e-15, 1.0)
#: Damping λ0 and fixed damping λ (``--lambda0``, ``--damping``, ``experiment.lambda0``).
MAX_LAMBDA = 1e6

#: Largest joint velocity limit (a joint module's ``velocity``), in SI: rad/s or m/s.
MAX_VELOCITY = 1e6

#: Longest text of one user value (a key, a name, a path) shown in a message; longer values are cut in the middle.
MAX_SHOWN_CHARS = _errors.MAX_SHOWN_CHARS


def check_arm_size(n_modules: int, n_joints: int, source: str | None = None, key_path: str | None = None) -> None:
    """Refuse an arm over :data:`MAX_MODULES` modules or :data:`MAX_JOINTS` joints.

    Every reader calls this on what it is about to build (YAML ``sequence``,
    the URDF path, HRDF), and :func:`rmms_cli.formats.load.load_assembly`
    calls it again on every assembly it returns, whatever its format.

    Raises
    ------
    RmmsInputError
        Naming the file and where the chain is described.
    """
    if n_modules > MAX_MODULES:
        raise RmmsInputError(f"{n_modules} modules is more than the limit of {MAX_MODULES}", source=source, key_path=key_path)
    if n_joints > MAX_JOINTS:
        raise RmmsInputError(f"{n_joints} joints is more than the limit of {MAX_JOINTS}", source=source, key_path=key_path)


def read_input_file(path: str | os.PathLike, what: str, limit: int = MAX_FILE_BYTES) -> bytes:
    """The bytes of an input file read whole, at most ``limit`` bytes (every reader of YAML, URDF and HRDF uses it).

    Read through :func:`rmms_cli.process.files.read_input`: a FIFO, a device or a
    directory is refused at once, and the file counts as an input of the run.

    Raises
    ------
    RmmsInputError
        For a missing file, one that is not a regular file, an unreadable file or one over the limit.
    """
    from rmms_cli.process.files import read_input

    return read_input(path, what, limit)
