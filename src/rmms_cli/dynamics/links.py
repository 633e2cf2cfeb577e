"""Per-link inertials of a modular arm, expressed in its DH frames.

Link i of a DH table (i = 1..N) is the body moved by joint i; link 0 is the
base, which does not move. DH frame i is rigidly attached to link i, in both
conventions (standard: frame i sits on the axis of joint i+1; modified: on the
axis of joint i), and frame 0 is the table's ``base`` (world_T_dh0).

Which module rides on which link
    A module belongs to the link moved by the last joint module *before* it in
    the sequence (link 0 before the first joint). A joint module's own inertial
    is on its input side, the body its housing is bolted to, as HEBI models an
    actuator (the rotating output flange is part of the housing's mass), so a
    joint module j belongs to link j - 1. Each module's inertial is given in the
    module's input frame: its lower connector, turned by the stage's twist σ
    (the frame its catalog transforms ``L`` or ``Jo`` start from).
    A module of several joints (:mod:`rmms_cli.modular.multijoint`) is held by the
    assembly as its parts, one stage per joint: each joint's body rides on the link
    before that joint, in the frame its ``Jo`` starts from, and the distal body on
    the link of the last joint, so each joint is a link boundary like any other.

How it is placed
    Every frame involved is rigid with its link, so the pose of a module's input
    frame in DH frame i is one constant transform, and q = 0 gives it exactly:
    the module's input frame in the world at q = 0 is the modular FK
    (:func:`rmms_cli.modular.assembly.modular_fk`) of the assembly cut just
    after the module's twist, and DH frame i in the world at q = 0 is the DH FK
    (:func:`rmms_cli.kinematics.fk.dh_frames`). No other placement algorithm is
    written here: the modular FK and the DH generation are the ones every other
    command uses, and ``base · A_1 ⋯ A_N · tool`` equals the modular FK (the
    generator's guarantee).

This takes the :class:`~rmms_cli.modular.assembly.Assembly`, not its
:class:`~rmms_cli.modular.assembly.ModularChain`: the chain folds the link
modules between two joints into one segment and no longer knows where each
module starts.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from rmms_cli.dh.generation import generate_dh
from rmms_cli.dh.table import DHTable
from rmms_cli.dynamics.inertial import Inertial, combine, point_mass
from rmms_cli.errors import RmmsInputError
from rmms_cli.kinematics.fk import dh_frames
from rmms_cli.modular.assembly import Assembly, JointModule, modular_fk
from rmms_cli.modular.multijoint import module_numbers
from rmms_cli.spatial import se3
from rmms_cli.typing import FloatArray

#: Largest disagreement, as a fraction of the arm's size, between the modular FK and the DH FK of the tool at
#: q = 0 for a table to count as the table of the assembly (the generator agrees to about 1e-12).
CONSISTENCY_TOL = 1e-8


def module_frames_home(assembly: Assembly) -> FloatArray:
    """world_T_input of every module at q = 0, by the modular FK.

    Parameters
    ----------
    assembly
        The arm.

    Returns
    -------
    (K, 4, 4)
        For stage k (K stages, from the base outwards), the pose in the world of the module's input
        frame (its lower connector turned by the stage's twist σ_k), metres. Computed as the modular
        FK at q = 0 of the assembly cut before stage k, with ``Rot(z, σ_k)`` as its tool.
    """
    frames = np.empty((len(assembly.stages), 4, 4))
    for k, stage in enumerate(assembly.stages):
        prefix = Assembly(name=assembly.name, stages=assembly.stages[:k], base=assembly.base, tool=se3.rot("z", stage.sigma))
        chain = prefix.chain()
        frames[k] = modular_fk(chain, np.zeros(chain.n_joints))
    return frames


def link_of_stage(assembly: Assembly) -> list[int]:
    """The DH link each module rides on: the number of joint modules before it (0 = the base), per stage."""
    out, joints = [], 0
    for stage in assembly.stages:
        out.append(joints)
        joints += isinstance(stage.module, JointModule)
    return out


def module_inertials(assembly: Assembly) -> list[Inertial | None]:
    """Each module's rigid body in its input frame, from what the module carries, per stage.

    Parameters
    ----------
    assembly
        The arm.

    Returns
    -------
    list of Inertial or None, one per stage
        The module's ``inertial``; a point mass at the origin of its input frame for a module with a
        ``mass`` only; the zero body for a module without a mass before the first joint (it rides on
        the fixed base and moves no joint); ``None`` for any other module without a mass.
    """
    out: list[Inertial | None] = []
    for stage, link in zip(assembly.stages, link_of_stage(assembly)):
        m = stage.module
        if m.inertial is not None:
            out.append(m.inertial)
        elif m.mass is not None:
            out.append(point_mass(m.mass))
        else:
            out.append(Inertial(0.0) if link == 0 else None)
    return out


def _check_table(assembly: Assembly, dh: DHTable, home: FloatArray) -> None:
    chain = assembly.chain()
    if dh.n_joints != chain.n_joints:
        raise ValueError(f"the DH table has {dh.n_joints} joints, the assembly {chain.n_joints}")
    modular_tool = modular_fk(chain, np.zeros(chain.n_joints))
    gap = float(np.max(np.abs(home[-1] - modular_tool)))
    if gap > CONSISTENCY_TOL * chain.length_scale():
        raise ValueError(f"the DH table is not the table of this assembly: the tool poses at q = 0 differ by {gap:.3g}")


def link_inertials(
    assembly: Assembly,
    inertials: Sequence[Inertial | None],
    dh: DHTable | None = None,
    payload: Inertial | None = None,
) -> tuple[Inertial, ...]:
    """The inertial of every DH link (base and the N moving links), each in its own DH frame.

    Parameters
    ----------
    assembly
        The arm: its stages, base and tool.
    inertials
        One per stage (module), from the base outwards, each in that module's input frame (kg, m,
        kg·m² about the module's CoM). ``None`` for a module without one is an input error.
    dh
        The DH table of the assembly (standard or modified), whose frames the result is expressed in;
        default :func:`rmms_cli.dh.generation.generate_dh` of the assembly's chain.
    payload
        An extra body in the tool frame (a mass with its CoM offset from the tool point, see
        :func:`rmms_cli.dynamics.inertial.point_mass`), carried by link N; ``None``: no payload.

    Returns
    -------
    tuple of N + 1 Inertial
        Entry i is link i in DH frame i: entry 0 the base in frame 0 (``dh.base``), entry i ≥ 1 the
        modules that joint i moves before joint i+1 (and the joint module i+1's housing), combined
        (:func:`rmms_cli.dynamics.inertial.combine`). A link with no module is the zero body.

    Raises
    ------
    RmmsInputError
        A module without an inertial (names the module and its stage), or a link heavier than
        :data:`~rmms_cli.modular.assembly.MAX_MASS`.
    ValueError
        ``inertials`` does not have one entry per stage, or ``dh`` is not a table of this assembly.
    """
    stages = assembly.stages
    if len(inertials) != len(stages):
        raise ValueError(f"link_inertials: {len(inertials)} inertials for {len(stages)} modules")
    bodies: list[Inertial] = []
    numbers = module_numbers(assembly)  # a module of several joints is one stage of its sequence
    for k, (stage, body) in enumerate(zip(stages, inertials)):
        if body is None:
            name = stage.module.name if stage.unit is None else stage.unit.name
            raise RmmsInputError(f"module {name!r} (stage {numbers[k]}) has no mass: its inertial is needed for dynamics")
        bodies.append(body)
    if dh is None:
        dh = generate_dh(assembly.chain(), assembly.name)
    n = dh.n_joints
    home = dh_frames(dh, np.zeros(n))  # (N + 2, 4, 4): world_T_dh_i at q = 0, i = 0..N, then world_T_tool
    _check_table(assembly, dh, home)
    dh_T_world = se3.inv(home[: n + 1])
    world_T_input = module_frames_home(assembly)
    per_link: list[list[Inertial]] = [[] for _ in range(n + 1)]
    for k, link in enumerate(link_of_stage(assembly)):
        per_link[link].append(bodies[k].transformed(dh_T_world[link] @ world_T_input[k]))
    if payload is not None:
        per_link[n].append(payload.transformed(dh_T_world[n] @ home[n + 1]))
    return tuple(combine(bodies) for bodies in per_link)
