"""Modules with several joints: one catalog unit holding a chain of joints (a Schunk PowerBall: two revolute joints in one housing).

Geometry
    A module of ``n`` joints is the chain

        G = Jo_1 · Z_1(q_1) · Jo_2 · Z_2(q_2) ⋯ Jo_n · Z_n(q_n) · Ju,

    ``Z_i`` being ``Rot(z, q_i)`` (revolute) or ``Trans(0, 0, q_i)`` (prismatic), as for a
    one-joint module (the paper's ``Jo · Z(q) · Ju`` is the case ``n = 1``). Frames:

    * ``Jo_1``: the module's input frame (its lower connector, turned by the stage's twist σ)
      -> the origin of joint 1;
    * ``Jo_i`` (i ≥ 2): the frame of joint i-1 (its origin frame, moved by q_{i-1}: z is its
      axis) -> the origin of joint i;
    * ``Ju``: the frame of joint n (moved by q_n) -> the upper connector.

Bodies
    Joint i's body is the body *before* it (its input side), in the frame its ``Jo_i``
    starts from: for joint 1 the housing, in the module's input frame (as a one-joint
    module's body); for i ≥ 2 the body between joints i-1 and i, in the frame of joint i-1.
    ``distal`` is the body after the last joint (the output flange), in the frame of joint n.
    These are the frames of URDF's child links: each body is in the frame of the joint that
    moves it.

How the rest of rmms sees it
    The module is one unit of a sequence (an assembly's ``sequence``, a search space's
    codes and counts). An :class:`~rmms_cli.modular.assembly.Assembly` holds it expanded
    into its *parts* (:meth:`MultiJointModule.stages`): one
    :class:`~rmms_cli.modular.assembly.JointModule` per joint (``Jo_i``, ``Ju`` the identity,
    body i), the last one with ``Ju`` itself, or, with a ``distal`` body, followed by a
    :class:`~rmms_cli.modular.assembly.LinkModule` ``L = Ju`` carrying it. Every consumer of
    stages (the modular chain, DH generation, IK, dynamics, URDF and HRDF export, plots) so
    treats each joint as a joint, with no code of its own; the stages remember the unit they
    come from (``Stage.unit``, ``Stage.part``), and :func:`module_sequence` gives the modules
    as sequenced.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import NDArray

from rmms_cli.modular.assembly import Assembly, JointModule, LinkModule, Module, Stage
from rmms_cli.modular.frozen import FrozenArrays

if TYPE_CHECKING:
    from rmms_cli.dynamics.inertial import Inertial
    from rmms_cli.modular.interfaces import Interfaces

#: Most joints in one module.
MAX_MODULE_JOINTS = 8


def part_name(module: str, k: int) -> str:
    """The name of joint ``k`` (0-based) of module ``module`` when the catalog gives none: ``powerball.1``."""
    return f"{module}.{k + 1}"


@dataclass(frozen=True)
class MultiJointModule(FrozenArrays):
    """A module holding a chain of joints (see the module docstring for the frames).

    Attributes
    ----------
    name
        The catalog name.
    joints
        Joint i as a :class:`~rmms_cli.modular.assembly.JointModule`: its ``Jo`` (the frame
        before it -> its origin, (4, 4), m), ``joint``, ``limits``, ``velocity``, ``effort``
        and the body before it (``inertial``, in the frame ``Jo`` starts from); its ``Ju``
        must be the identity. 1 to :data:`MAX_MODULE_JOINTS` of them.
    Ju
        The frame of the last joint -> the upper connector, (4, 4), m (read-only).
    distal
        The body after the last joint, in the frame of the last joint, or ``None``.
    interfaces
        The types of the module's two connectors, ``None`` for untyped.

    Raises
    ------
    ValueError
        No joint or more than :data:`MAX_MODULE_JOINTS`, a joint whose ``Ju`` is not the identity.
    """

    name: str
    joints: tuple[JointModule, ...]
    Ju: NDArray[np.float64]
    distal: Inertial | None = None
    interfaces: Interfaces | None = None
    kind: Literal["joint"] = field(default="joint", init=False)

    _ARRAYS = (("Ju", float),)

    def __post_init__(self) -> None:
        super().__post_init__()
        if not 1 <= len(self.joints) <= MAX_MODULE_JOINTS:
            raise ValueError(f"module {self.name!r}: {len(self.joints)} joints, expected 1 to {MAX_MODULE_JOINTS}")
        for j in self.joints:
            if not np.array_equal(j.Ju, np.eye(4)):
                raise ValueError(f"module {self.name!r}: joint {j.name!r} has a Ju; the module's Ju follows its last joint")

    @property
    def dof(self) -> int:
        """The number of joints."""
        return len(self.joints)

    @property
    def mass(self) -> float | None:
        """kg: the summed bodies (the joints' and the distal one), or ``None`` when a joint gives none."""
        masses = [j.mass for j in self.joints]
        if any(m is None for m in masses):
            return None
        return float(sum(m for m in masses if m is not None)) + (0.0 if self.distal is None else float(self.distal.mass))

    @property
    def effort(self) -> float | None:
        """The smallest effort limit of its joints (N·m or N), or ``None`` when a joint has none."""
        efforts = [j.effort for j in self.joints]
        return None if any(e is None for e in efforts) else min(e for e in efforts if e is not None)

    @functools.cached_property
    def parts(self) -> tuple[Module, ...]:
        """The modules the module expands into, in order (see the module docstring)."""
        *first, last = self.joints
        if self.distal is None:
            return (*first, dataclasses.replace(last, Ju=self.Ju))
        return (*self.joints, LinkModule(name=f"{self.name}.distal", L=self.Ju, inertial=self.distal))

    def stages(self, sigma: float = 0.0) -> tuple[Stage, ...]:
        """The stages of the module mounted with twist ``sigma`` (radians): its parts, the twist on the first."""
        return tuple(Stage(module=p, sigma=sigma if k == 0 else 0.0, unit=self, part=k) for k, p in enumerate(self.parts))

    def transform(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """lower connector -> upper connector at joint values ``q`` (n,), radians or metres: the product of the module docstring."""
        T = np.eye(4)
        for j, value in zip(self.joints, np.asarray(q, dtype=float)):
            Z = np.eye(4)
            if j.joint == "prismatic":
                Z[2, 3] = value
            else:
                c, s = np.cos(value), np.sin(value)
                Z[:2, :2] = [[c, -s], [s, c]]
            T = T @ j.Jo @ Z
        return T @ self.Ju


def module_sequence(assembly: Assembly) -> list[tuple[Module | MultiJointModule, float]]:
    """The modules of an assembly as sequenced, with their twists (radians): a module of several joints once, not its parts."""
    return [(s.module if s.unit is None else s.unit, s.sigma) for s in assembly.stages if s.unit is None or s.part == 0]


def module_numbers(assembly: Assembly) -> list[int]:
    """The number (from 1) of the module each stage belongs to, as sequenced: the parts of a module of several joints share one."""
    return list(itertools.accumulate(int(s.unit is None or s.part == 0) for s in assembly.stages))


__all__ = ["MAX_MODULE_JOINTS", "MultiJointModule", "module_numbers", "module_sequence", "part_name"]
