"""Each module's collision primitives in the DH link frames: the placement of the inertials, reused.

A module's primitives are given in its input frame (at q = 0 for a joint module). The ``input`` ones ride
on the link its inertial rides on (:func:`rmms_cli.dynamics.links.link_of_stage`: the link moved by the last
joint before the module; for a joint module, its housing side); a joint module's ``output`` primitives ride
on the next link, the one its joint moves. As for the inertials, every frame involved is rigid with its link,
so one constant transform places a primitive: ``dh_T_world(q = 0) · world_T_input(q = 0)``, from
:func:`rmms_cli.dynamics.links.module_frames_home` (the modular FK) and
:func:`rmms_cli.kinematics.fk.dh_frames` (the DH FK). No other placement is written here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rmms_cli.collision.primitives import Primitive
from rmms_cli.dh.generation import generate_dh
from rmms_cli.dh.table import DHTable
from rmms_cli.dynamics.links import link_of_stage, module_frames_home
from rmms_cli.kinematics.fk import dh_frames
from rmms_cli.modular.assembly import Assembly, JointModule
from rmms_cli.spatial import se3


@dataclass(frozen=True)
class LinkPrimitive:
    """One primitive of an arm, in the frame of the DH link that carries it.

    Attributes
    ----------
    primitive
        The solid, in DH frame ``link`` (metres).
    link
        The DH link (0 = the base, i = moved by joint i).
    stage
        The module's position in the assembly's sequence (0-based).
    module
        The module's name.
    index
        The primitive's position in the module's ``collision`` list.
    """

    primitive: Primitive
    link: int
    stage: int
    module: str
    index: int

    def label(self) -> str:
        """``'link_400 (module 3) capsule 0'``: how a message names it."""
        return f"{self.module} (module {self.stage + 1}) {self.primitive.kind} {self.index}"


def link_primitives(assembly: Assembly, dh: DHTable | None = None) -> tuple[LinkPrimitive, ...]:
    """Every module's primitives, each in the DH frame of its link.

    Parameters
    ----------
    assembly
        The arm; its modules' ``collision`` primitives (input frame, SI).
    dh
        The DH table whose frames the result is in (standard or modified); default
        :func:`rmms_cli.dh.generation.generate_dh` of the assembly's chain.

    Returns
    -------
    tuple of LinkPrimitive
        In the order of the sequence, then of each module's list.

    Raises
    ------
    ValueError
        ``dh`` has another number of joints than the assembly.
    """
    if dh is None:
        dh = generate_dh(assembly.chain(), assembly.name)
    n = dh.n_joints
    if n != len(assembly.joints):
        raise ValueError(f"the DH table has {n} joints, the assembly {len(assembly.joints)}")
    home = dh_frames(dh, np.zeros(n))
    dh_T_world = se3.inv(home[: n + 1])
    world_T_input = module_frames_home(assembly)
    out = []
    for k, (stage, link) in enumerate(zip(assembly.stages, link_of_stage(assembly))):
        joint = isinstance(stage.module, JointModule)
        for i, p in enumerate(stage.module.collision):
            carrier = link + 1 if joint and p.body == "output" else link
            out.append(LinkPrimitive(p.transformed(dh_T_world[carrier] @ world_T_input[k]), carrier, k, stage.module.name, i))
    return tuple(out)
