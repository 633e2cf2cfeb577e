"""An arm's joint values: in the user's units (degrees for revolute joints, metres for prismatic) and
against its joint limits. Every function takes the :class:`~rmms_cli.arm.model.Arm` and reads only its chain.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from rmms_cli.arm.model import Arm


def joint_values_from_user(arm: Arm, values: np.ndarray, radians: bool) -> np.ndarray:
    """User joint values (deg, or rad when ``radians``, for revolute; m for prismatic), shape (N,) or (B, N) -> SI."""
    if radians:
        return values.astype(float)
    return np.where(arm.chain.prismatic, values, np.radians(values))


def joint_values_to_user(arm: Arm, q: np.ndarray) -> np.ndarray:
    """SI joint values -> degrees (revolute) and metres (prismatic), same shape."""
    return np.where(arm.chain.prismatic, q, np.degrees(q))


def limit_violations(arm: Arm, q: np.ndarray, tol: float = 1e-12) -> list[str]:
    """Human sentences for every joint of q (N,), SI, outside its limits."""
    out = []
    lo, hi = arm.chain.limits[:, 0], arm.chain.limits[:, 1]
    for j in np.flatnonzero((q < lo - tol) | (q > hi + tol)):
        unit = "m" if arm.chain.prismatic[j] else "deg"
        conv = (lambda x: x) if arm.chain.prismatic[j] else math.degrees
        out.append(
            f"joint {j + 1} ({arm.chain.joint_names[j]}) = {conv(q[j]):.6g} {unit} is outside its limits "
            f"[{conv(lo[j]):.6g}, {conv(hi[j]):.6g}] {unit}"
        )
    return out
