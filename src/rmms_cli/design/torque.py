"""The torque checks of ``rmms search`` (``task.torque``): a bound before any IK, the load at a solution.

Two checks, cheapest first:

* :func:`torque_bound` — before any IK, lower bounds on the gravity torque of some joints at each
  target, from the sequence and the target positions alone (the argument is in its docstring). A
  target whose bound already exceeds that joint's effort cannot be held at any configuration, so it
  is never given to the IK; an arm that can hold none of its targets is rejected.
* :func:`load_ratio` — at an IK solution, the gravity torque of every joint with the payload
  (:func:`gravity_load`, from the modular chain and the mass each joint moves, :class:`ArmPhysics`;
  equal to the library's :func:`rmms_cli.dynamics.rnea.gravity_torque` over the link inertials of
  :func:`rmms_cli.dynamics.links.link_inertials`, as ``rmms torque`` computes it, without building
  either per candidate), as a fraction of its effort. With ``task.torque`` a target counts as
  reached only where that fraction is at most 1 at every joint; the largest fraction over the
  solved targets is the ``torque`` objective.

Gravity is (0, 0, −9.81) m/s² in the world frame of the search (``base`` maps it to the first
module), as for ``rmms torque``.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from rmms_cli.modular.assembly import Assembly, JointModule, LinkModule, ModularChain

if TYPE_CHECKING:
    from rmms_cli.design.space import SearchSpace
from rmms_cli.typing import BoolArray, FloatArray

#: |g| (m/s²) of the default gravity (0, 0, −9.81), the gravity of the search.
G = 9.81
#: A load ratio at most this is within the effort (rounding of the torque; the bound uses the same margin).
LOAD_TOL = 1e-9
#: An axis whose direction is within this (sin of the angle) of the vertical counts as vertical.
VERTICAL_TOL = 1e-9


@dataclass(frozen=True)
class ArmPhysics:
    """What the torque checks of one candidate need: the mass each joint moves, and the efforts.

    Link j (j = 1..N) is the body moved by joint j and by no later joint: the modules after joint
    module j up to and including the housing of joint module j + 1 (the placement of
    :mod:`rmms_cli.dynamics.links`), and the payload on link N.

    Attributes
    ----------
    mass
        (N,) kg of link j.
    moment
        (N, 3) its first moment ``Σ m_k c_k`` (kg·m) in the moving frame of joint j: the frame at the
        joint's origin after its motion (``C_0 Z_1 C_1 ⋯ Z_j`` of the modular chain), z along the axis.
    effort
        (N,) effort limit of each joint (N·m or N); ``inf`` where the module gives none.
    """

    mass: FloatArray
    moment: FloatArray
    effort: FloatArray


@functools.lru_cache(maxsize=4096)
def _twist(sigma: float) -> FloatArray:
    """``Rot(z, sigma)``, shared between calls (read-only): a search weighs millions of stages with a few twists."""
    from rmms_cli.spatial import se3

    R = se3.rot("z", sigma)
    R.flags.writeable = False
    return R


def arm_physics(assembly: Assembly, payload: tuple[float, tuple[float, float, float]] = (0.0, (0.0, 0.0, 0.0))) -> ArmPhysics:
    """The :class:`ArmPhysics` of a candidate with a payload (kg, (3,) CoM in the tool frame, m).

    A module without a mass counts as massless (a search checks torques only when every module has one).

    A module's mass sits at the CoM of its ``inertial`` (its input frame, the stage's twist
    applied), or at the origin of its input frame when it gives a mass only, as
    :func:`rmms_cli.dynamics.links.module_inertials` places it.
    """
    n = len(assembly.joints)
    mass = np.zeros(n)
    moment = np.zeros((n, 3))
    link = -1  # the base: its modules move with no joint and load none
    T = np.eye(4)  # the input frame of the current module, in the moving frame of joint ``link``
    for stage in assembly.stages:
        T = T @ _twist(stage.sigma)
        m = stage.module
        if link >= 0:
            mk = 0.0 if m.mass is None else float(m.mass)
            c = T[:3, 3] if m.inertial is None else T[:3, :3] @ m.inertial.com + T[:3, 3]
            mass[link] += mk
            moment[link] += mk * c
        if isinstance(m, JointModule):
            link += 1
            T = m.Ju  # read-only: every step below makes a new array
        else:
            T = T @ m.L
    m_p, com_p = payload
    if m_p > 0.0:
        tool = T @ assembly.tool
        mass[n - 1] += m_p
        moment[n - 1] += m_p * (tool[:3, :3] @ np.asarray(com_p) + tool[:3, 3])
    effort = np.array([np.inf if m.effort is None else float(m.effort) for m in assembly.joints], dtype=float)
    return ArmPhysics(mass=mass, moment=moment, effort=effort)


def code_physics(space: SearchSpace, code: Sequence[int], tool: FloatArray,
                 payload: tuple[float, tuple[float, float, float]] = (0.0, (0.0, 0.0, 0.0))) -> ArmPhysics:
    """:func:`arm_physics` of a candidate given by its code (the search's hot path: one matrix product a stage).

    Each element (module, twist) of the space gets, once, ``Rot(z, σ) · L`` (a link) and its CoM in the
    frame before the twist, ``Rot(z, σ) · [c, 1]`` (kept in ``space._tables``); a stage is then one
    matrix-vector and one matrix product. Equal to :func:`arm_physics` of ``space.assembly(code, base, tool)``
    (tested).
    """
    if space.multi_joint:  # an element is several stages: weigh the assembly (issue 25)
        return arm_physics(space.assembly(code, np.eye(4), tool), payload)
    table = space._tables.get("physics")
    if table is None:
        table = space._tables["physics"] = _element_table(space)
    steps, masses, coms, is_joint, efforts = table
    n = sum(is_joint[e] for e in code)
    mass = np.zeros(n)
    moment = np.zeros((n, 3))
    link = -1
    T = np.eye(4)
    for e in code:
        if link >= 0:
            mass[link] += masses[e]
            moment[link] += masses[e] * (T @ coms[e])[:3]
        if is_joint[e]:
            link += 1
            T = steps[e]
        else:
            T = T @ steps[e]
    m_p, com_p = payload
    if m_p > 0.0:
        at = T @ tool
        mass[n - 1] += m_p
        moment[n - 1] += m_p * (at[:3, :3] @ np.asarray(com_p) + at[:3, 3])
    effort = np.array([efforts[e] for e in code if is_joint[e]], dtype=float)
    return ArmPhysics(mass=mass, moment=moment, effort=effort)


def _element_table(space: SearchSpace) -> tuple[list[FloatArray], list[float], list[FloatArray], list[bool], list[float]]:
    """Per element of a code: the step (``Rot(z, σ) L`` for a link, ``Ju`` for a joint), the mass, the CoM in
    the frame before the twist (homogeneous), whether it is a joint, its effort (``inf``: none)."""
    steps, masses, coms, is_joint, efforts = [], [], [], [], []
    for option in space.options:
        m = option.module
        assert isinstance(m, (LinkModule, JointModule))  # code_physics weighs a space with modules of several joints by arm_physics
        for sigma in space.sigmas:
            R = _twist(sigma)
            c = np.zeros(3) if m.inertial is None else np.asarray(m.inertial.com, dtype=float)
            coms.append(R @ np.append(c, 1.0))
            masses.append(0.0 if m.mass is None else float(m.mass))
            if isinstance(m, JointModule):
                steps.append(np.asarray(m.Ju, dtype=float))
                is_joint.append(True)
                efforts.append(np.inf if m.effort is None else float(m.effort))
            else:
                steps.append(R @ m.L)
                is_joint.append(False)
                efforts.append(np.inf)
    return steps, masses, coms, is_joint, efforts


def gravity_load(chain: ModularChain, physics: ArmPhysics, q: FloatArray) -> FloatArray:
    """Gravity torques τ_g(q) with the payload: what each joint must apply to hold the arm still, (B, N) -> (B, N).

    N·m (revolute) or N (prismatic), the sign of :func:`rmms_cli.dynamics.rnea.gravity_torque`
    (τ_g = ∂U/∂q, U = −Σ m_i gᵀ c_i), gravity (0, 0, −:data:`G`) in the world. With p_j, z_j the
    origin and axis of joint j and h_i = m_i c_i of link i in the world,
    ``τ_j = −z_j · (Σ_{i≥j} h_i − (Σ_{i≥j} m_i) p_j) × g`` (revolute), ``τ_j = −(Σ_{i≥j} m_i) gᵀ z_j``
    (prismatic). The frames are the modular chain's, so no DH table nor link inertial is needed:
    the search computes this for every solution it checks (tested against the library's RNEA).
    """
    from rmms_cli.modular.assembly import joint_motion

    q = np.asarray(q, dtype=float).reshape(-1, chain.n_joints)
    B, n = q.shape
    Z = joint_motion(chain.prismatic, q)
    seg = chain.segments
    F = np.broadcast_to(seg[0], (B, 4, 4))
    R = np.empty((B, n, 3, 3))
    p = np.empty((B, n, 3))
    for j in range(n):
        F = F @ Z[:, j]
        R[:, j], p[:, j] = F[:, :3, :3], F[:, :3, 3]
        F = F @ seg[j + 1]
    h = np.einsum("bjkl,jl->bjk", R, physics.moment) + physics.mass[None, :, None] * p
    hs = np.cumsum(h[:, ::-1], axis=1)[:, ::-1]  # Σ_{i≥j}
    ms = np.cumsum(physics.mass[::-1])[::-1]
    z = R[:, :, :, 2]
    g = np.array([0.0, 0.0, -G])
    lever = hs - ms[None, :, None] * p
    revolute = -np.einsum("bjk,bjk->bj", z, np.cross(lever, g))
    prismatic = -ms[None, :] * (z @ g)
    return np.where(chain.prismatic[None, :], prismatic, revolute)


def load_ratio(chain: ModularChain, physics: ArmPhysics, q: FloatArray) -> FloatArray:
    """The largest ``|τ_g,j| / effort_j`` over the joints at each configuration: (B, N) -> (B,).

    τ_g is :func:`gravity_load` (the payload included); joints without an effort limit do not
    count (0 when none has one).
    """
    q = np.asarray(q, dtype=float).reshape(-1, chain.n_joints)
    limited = np.isfinite(physics.effort)
    if q.shape[0] == 0 or not np.any(limited):
        return np.zeros(q.shape[0])
    tau = gravity_load(chain, physics, q)
    return np.max(np.abs(tau[:, limited]) / physics.effort[limited], axis=1)


def within(ratio: FloatArray) -> BoolArray:
    """Which load ratios are within the effort limits (≤ 1, to :data:`LOAD_TOL`)."""
    return np.asarray(ratio) <= 1.0 + LOAD_TOL


def _module_offsets(assembly: Assembly) -> tuple[FloatArray, FloatArray, FloatArray, list[int]]:
    """Per stage: the longest its module can be (m: |L|, or |Jo| + |Ju| plus the largest extension |q| of a
    prismatic joint), its mass (kg) and CoM offset |c| (m); and the stage of every joint module."""
    lengths, masses, coms, joints = [], [], [], []
    for k, stage in enumerate(assembly.stages):
        m = stage.module
        if isinstance(m, JointModule):
            travel = max(abs(m.limits[0]), abs(m.limits[1])) if m.joint == "prismatic" and m.limits is not None else 0.0
            lengths.append(float(np.linalg.norm(m.Jo[:3, 3]) + np.linalg.norm(m.Ju[:3, 3])) + travel)
            joints.append(k)
        else:
            lengths.append(float(np.linalg.norm(m.L[:3, 3])))
        masses.append(0.0 if m.mass is None else float(m.mass))
        coms.append(0.0 if m.inertial is None else float(np.linalg.norm(m.inertial.com)))
    return np.array(lengths), np.array(masses), np.array(coms), joints


def torque_bound(
    assembly: Assembly,
    chain: ModularChain,
    payload: tuple[float, tuple[float, float, float]],
    targets: FloatArray,
    rows: Sequence[int],
    slack: float,
    physics: ArmPhysics | None = None,
    rot_slack: float = 0.0,
) -> list[tuple[int, FloatArray]]:
    """Lower bounds on the gravity torque of some joints when the tool point is at each target.

    Parameters
    ----------
    assembly
        The candidate (its modules carry their masses and CoMs, in their input frames).
    chain
        Its modular chain.
    payload
        (kg, (3,) CoM in the tool frame, m).
    targets
        (T, 4, 4) target poses (m, world frame).
    rows
        The task rows; the lever bound needs the horizontal position rows x and y (0 and 1).
    slack
        How far (m) the tool point may be from a target's position and still meet it.
    physics
        The candidate's :class:`ArmPhysics` (with the payload), for the bound of the last joint when the
        task meets the whole orientation (rows 3, 4 and 5); None: no such bound.
    rot_slack
        How far (rad) the tool's orientation may be from a target's and still meet it.

    Returns
    -------
    list of (j, tau)
        A joint j (0-based) and (T,) a lower bound of ``|τ_g,j|`` (N·m or N) at every configuration,
        inside or outside the limits, that puts the tool point within ``slack`` of each target;
        empty when no joint has a bound.

    Notes
    -----
    Gravity is ``g = −G e_z``. Let joints 1..i−1 be revolute with vertical axes at q = 0, or
    prismatic. A rotation about a vertical axis keeps vertical lines vertical and every angle with
    e_z, a translation keeps every direction: for every q those revolute axes stay vertical and the
    axis z_i of joint i keeps its angle φ_i from the vertical, its value at q = 0.

    *A prismatic joint i* of this kind must hold everything after it at every configuration:
    ``τ_i = −M gᵀ z_i``, so ``|τ_i| = G M |cos φ_i|`` with M the mass after it (the payload included),
    at every target alike.

    *The first joint, revolute and not vertical* (i = 1): its axis is fixed in the world. Its torque
    is ``τ_1 = z_1 · Σ_k (c_k − p_1) × m_k g``, which is ``±G sin φ_1 Σ_k m_k s(c_k)``, summed over the
    bodies it carries (the modules after it, the payload), with ``s(x) = (x − p_1) · u`` and
    ``u = z_1 × e_z / sin φ_1``: the horizontal distance of x from the vertical plane through the axis,
    with a sign. s is linear with a unit gradient, so ``|s(x) − s(y)| ≤ |x − y|``. For the tool point
    within ``slack`` of the target, ``|s(t)| ≥ λ``, the distance from the target to that plane less the
    slack (and at least 0); orient u so that s(t) ≥ 0. Module k's CoM c_k is reached from p_1 through
    the modules between them, and reaches the tool point through the modules after it, so with A_k
    (B_k) the longest path from joint 1's origin to the module's input frame (from there to the tool
    point, the tool transform included), plus ``|com_k|``: ``|c_k − p_1| ≤ A_k`` and ``|t − c_k| ≤ B_k``,
    hence ``s(c_k) ≥ max(−A_k, s(t) − B_k)``; the payload's CoM is ``|com|`` from t. Every term grows
    with s(t), so ``|τ_1| ≥ G sin φ_1 · max(0, m_p (λ − |com|) + Σ_k m_k max(−A_k, λ − B_k))``.

    *The last joint, when the task meets the orientation* (rows 3, 4, 5): its moving frame is rigid
    with the tool, ``F_N = T_tool C_N⁻¹``, so at a target its torque is known before any IK:
    ``τ_N = −z_N · (R_N h_N) × g`` (revolute: the origin's terms cancel) or ``−M_N gᵀ z_N`` (prismatic),
    with h_N the first moment of link N in that frame (the payload included). The tool may be turned by
    an angle θ ≤ √3 ``rot_slack`` from the target; that changes z_N and R_N h_N by at most θ times their
    lengths, so the bound is ``|τ_N| − 2 G θ |h_N|`` (``|τ_N| − G M_N θ`` for a slide).

    A later revolute joint gets no bound: the vertical joints before it turn its axis, and an arm
    stretched along that axis holds its tool point with no lever at all. Nothing here depends on q,
    the limits or the joints after i, so a target whose bound exceeds the joint's effort cannot be
    held by the arm at all (tested against the gravity torque at random configurations).
    """
    out: list[tuple[int, FloatArray]] = []
    n = chain.n_joints
    T = targets.shape[0]
    if physics is not None and {3, 4, 5} <= set(rows):
        out.append((n - 1, _last_joint_bound(chain, physics, targets, rot_slack)))
    W = chain.joint_frames_home()
    z = W[:, :3, 2]
    p = W[:, :3, 3]
    if not np.any(chain.prismatic) and (math.hypot(z[0, 0], z[0, 1]) <= VERTICAL_TOL or 0 not in rows or 1 not in rows):
        return out  # the commonest case (a vertical first axis, no slide): nothing to bound
    lengths, masses, coms, joint_stage = _module_offsets(assembly)
    m_p, com_p = payload
    for i in range(n):
        sin_phi = math.hypot(z[i, 0], z[i, 1])
        if chain.prismatic[i]:
            carried = m_p + float(np.sum(masses[joint_stage[i] + 1 :]))
            out.append((i, np.full(T, G * carried * abs(float(z[i, 2])))))
        elif i == 0 and sin_phi > VERTICAL_TOL and 0 in rows and 1 in rows:
            out.append((i, _lever_bound(assembly, p[i], z[i], sin_phi, lengths, masses, coms, joint_stage[i], payload, targets, slack)))
        if not chain.prismatic[i] and sin_phi > VERTICAL_TOL:
            break  # the axes after a tilted revolute joint turn with it
    return out


def _last_joint_bound(chain: ModularChain, physics: ArmPhysics, targets: FloatArray, rot_slack: float) -> FloatArray:
    """The bound of the last joint at targets of known orientation (see :func:`torque_bound`): (T,) N·m or N."""
    n = chain.n_joints
    R = targets[:, :3, :3] @ np.linalg.inv(chain.segments[n])[:3, :3]  # F_N = T_tool C_N^-1
    z = R[:, :, 2]
    theta = math.sqrt(3.0) * rot_slack
    g = np.array([0.0, 0.0, -G])
    if chain.prismatic[n - 1]:
        m = float(physics.mass[n - 1])
        return np.maximum(np.abs(m * (z @ g)) - G * m * theta, 0.0)
    h = physics.moment[n - 1]
    tau = -np.einsum("tk,tk->t", z, np.cross(R @ h, g))
    return np.maximum(np.abs(tau) - 2.0 * G * theta * float(np.linalg.norm(h)), 0.0)


def _lever_bound(assembly: Assembly, p: FloatArray, z: FloatArray, sin_phi: float, lengths: FloatArray, masses: FloatArray,
                 coms: FloatArray, k0: int, payload: tuple[float, tuple[float, float, float]], targets: FloatArray,
                 slack: float) -> FloatArray:
    """The bound of the first joint, revolute with a fixed tilted axis (see :func:`torque_bound`): (T,) N·m."""
    direction = z[:2] / sin_phi  # the trace of the axis in the horizontal plane, through p[:2]
    normal = np.array([-direction[1], direction[0]])
    lam = np.maximum(np.abs((targets[:, :2, 3] - p[:2]) @ normal) - slack, 0.0)
    joint = assembly.stages[k0].module
    assert isinstance(joint, JointModule)  # k0 is the stage of a joint module
    Ju = joint.Ju
    tool = float(np.linalg.norm(assembly.tool[:3, 3]))
    after = np.arange(k0 + 1, len(lengths))
    m_p, com_p = payload
    total = m_p * (lam - math.hypot(*com_p))
    if after.size:
        # A_k: joint i's origin -> the input frame of stage k (through Ju of joint i and the modules between), + |com_k|.
        between = np.concatenate([[0.0], np.cumsum(lengths[after])[:-1]])
        A = float(np.linalg.norm(Ju[:3, 3])) + between + coms[after]
        # B_k: the input frame of stage k -> the tool point (its module and every one after it, the tool), + |com_k|.
        B = np.cumsum(lengths[after][::-1])[::-1] + tool + coms[after]
        total = total + np.sum(masses[after][None, :] * np.maximum(-A[None, :], lam[:, None] - B[None, :]), axis=1)
    return G * sin_phi * np.maximum(total, 0.0)
