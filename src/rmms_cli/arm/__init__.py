"""The arm: one loaded configuration (assembly, modular chain, DH table) and what is computed on it.

:class:`Arm` is the library's front door: :func:`load_arm` reads any configuration file rmms
accepts (assembly YAML, URDF, HRDF), and :mod:`rmms_cli.arm.solve` chooses between the closed
form and the numeric solver for it, for the command line, the search, the tracker and the
experiments alike.
"""

from __future__ import annotations

from rmms_cli.arm.joints import joint_values_from_user, joint_values_to_user, limit_violations
from rmms_cli.arm.model import Arm, load, load_arm

__all__ = ["Arm", "joint_values_from_user", "joint_values_to_user", "limit_violations", "load", "load_arm"]
