"""The :class:`Arm` aggregate (assembly, modular chain, generated DH table) and :func:`load_arm`."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rmms_cli.dh.table import DHTable
from rmms_cli.errors import RmmsInputError
from rmms_cli.modular.assembly import Assembly, ModularChain


@dataclass
class Arm:
    """A loaded config: the assembly, its modular chain and its generated DH table (SI units)."""

    assembly: Assembly
    chain: ModularChain
    dh: DHTable

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.chain.n_joints


def load_arm(path: str, urdf_base: str | None = None, urdf_tip: str | None = None) -> Arm:
    """Load an assembly (YAML, URDF or HRDF) and generate its DH table.

    Parameters
    ----------
    path
        The configuration file.
    urdf_base, urdf_tip
        URDF only: the first and last link of the chain.

    Raises
    ------
    RmmsInputError
        A file that cannot be read or is not what it should be, naming the file.
    """
    from rmms_cli.dh.generation import generate_dh
    from rmms_cli.formats.yaml_schema import load_assembly

    if (urdf_base or urdf_tip) and not path.lower().endswith(".urdf"):
        raise RmmsInputError("--base and --tip apply to URDF files only", source=path)
    options = {}
    if path.lower().endswith(".urdf"):
        options = {"base_link": urdf_base, "tip_link": urdf_tip}
    assembly = load_assembly(path, **options)
    chain = assembly.chain()
    try:
        dh = generate_dh(chain, assembly.name)
    except RmmsInputError as exc:
        raise exc.with_context(source=path) from None
    return Arm(assembly=assembly, chain=chain, dh=dh)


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
