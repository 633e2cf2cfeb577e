"""The arm: one loaded configuration (assembly, modular chain, DH table) and what is computed on it.

:class:`Arm` is the library's front door: :func:`load_arm` reads any configuration file rmms
accepts (assembly YAML, URDF, HRDF), and :mod:`rmms_cli.arm.solve` chooses between the closed
form and the numeric solver for it, for the command line, the search, the tracker and the
experiments alike.
"""

import importlib as _importlib

from rmms_cli.arm.joints import joint_values_from_user, joint_values_to_user, limit_violations
from rmms_cli.arm.model import Arm, load, load_arm

#: The submodules, imported on first use where they are not already (PEP 562).
_SUBMODULES = ("collision", "joints", "model", "solve", "validity")

__all__ = ["Arm", "joint_values_from_user", "joint_values_to_user", "limit_violations", "load", "load_arm", "collision", "joints", "model", "solve", "validity"]


def __getattr__(name: str) -> object:
    """The submodule ``name`` (``solve``), imported on first access."""
    if name in _SUBMODULES:
        return _importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    """``__all__``: ``dir()`` shows the API and nothing else."""
    return sorted(__all__)
