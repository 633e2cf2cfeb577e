"""The arm as joint lines at q = 0 (product of exponentials): what the closed forms work on.

At q = 0 joint i is a line in the world frame, through the point ``o_i`` along the unit vector
``h_i`` (z of DH frame i-1 for a standard table, of frame i for a modified one). Moving joint i
by ``q_i`` moves everything after it by the rigid motion ``G_i(q_i)``: a rotation by q_i about
that line (revolute) or a translation by ``q_i h_i`` (prismatic). The tool pose is

    world_T_tool(q) = G_1(q_1) ⋯ G_N(q_N) · M,        M = world_T_tool(0),

the same function as the DH product ``base · A_1 ⋯ A_N · tool`` (tested). Two operations on
this form give the closed forms more arms to work on:

* **reversal** (:meth:`ScrewChain.reversed`): ``T⁻¹ = (M⁻¹ G_N⁻¹ M) ⋯ (M⁻¹ G_1⁻¹ M) M⁻¹`` is an arm
  with the joints in the opposite order, lines ``M⁻¹(o_i, −h_i)`` and home ``M⁻¹``; a spherical
  wrist at the base becomes one at the tip;
* **locking a joint** (:meth:`ScrewChain.locked`): with q_j fixed, the lines after j are moved by
  ``G_j(q_j)`` and the home pose becomes ``G_j(q_j) M`` (a 7-joint arm becomes a 6-joint one).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rmms_cli.dh.table import DHTable
from rmms_cli.typing import FloatArray


def axis_rotation(h: FloatArray, angle: float) -> FloatArray:
    """(3, 3) rotation by ``angle`` (rad) about the unit vector h."""
    K = np.array([[0.0, -h[2], h[1]], [h[2], 0.0, -h[0]], [-h[1], h[0], 0.0]])
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * (K @ K)


@dataclass(frozen=True)
class ScrewChain:
    """Joint lines at q = 0 and the home pose (world frame, SI).

    Attributes
    ----------
    h
        (N, 3) unit direction of each joint axis.
    o
        (N, 3) a point of each joint axis (m).
    prismatic
        (N,) True for prismatic joints.
    home
        (4, 4) world_T_tool at q = 0.
    scale
        Length (m) that the tolerances of the classification are relative to.
    joints
        (N,) which joint of the original arm each line is (0-based); reversal and locking keep track.
    """

    h: FloatArray
    o: FloatArray
    prismatic: NDArray[np.bool_]
    home: FloatArray
    scale: float
    joints: tuple[int, ...]

    @property
    def n(self) -> int:
        return int(self.h.shape[0])

    @classmethod
    def from_dh(cls, dh: DHTable) -> ScrewChain:
        """The lines of a DH table (standard or modified) at q = 0."""
        from rmms_cli.kinematics.fk import dh_frames

        n = dh.n_joints
        frames = dh_frames(dh, np.zeros(n))
        axis_frames = frames[0:n] if dh.convention == "standard" else frames[1 : n + 1]
        h = axis_frames[:, :3, 2].copy()
        h /= np.linalg.norm(h, axis=1, keepdims=True)
        o = axis_frames[:, :3, 3].copy()
        size = float(np.sum(np.abs(dh.a)) + np.sum(np.abs(dh.d)) + np.linalg.norm(dh.tool[:3, 3]))
        return cls(h, o, dh.prismatic.copy(), frames[-1].copy(), size if size > 0 else 1.0, tuple(range(n)))

    def reversed(self) -> ScrewChain:
        """The arm seen from the tool: joints in the opposite order, ``T_rev(q) = T(q)⁻¹``."""
        R, p = self.home[:3, :3], self.home[:3, 3]
        inv = np.eye(4)
        inv[:3, :3] = R.T
        inv[:3, 3] = -R.T @ p
        h = -(self.h @ R)[::-1]  # rows: -Rᵀ h_i
        o = ((self.o - p) @ R)[::-1]  # rows: Rᵀ (o_i - p)
        return ScrewChain(h.copy(), o.copy(), self.prismatic[::-1].copy(), inv, self.scale, self.joints[::-1])

    def anchored(self) -> ScrewChain:
        """The same lines, each by its point nearest to the previous line's point, and the size of the arm they span.

        A DH table of nearly parallel axes puts the origin of a frame far away along their common
        normal (1e4 m and more), and the table's size with it; the tolerances of the classification
        and the rank test need the size of the arm itself. Line 1 is taken at its point nearest to
        the world origin; the size is the largest distance of a point, or of the tool, from the first.
        """
        points, prev = [], np.zeros(3)
        for h_i, o_i in zip(self.h, self.o):
            prev = o_i + float((prev - o_i) @ h_i) * h_i
            points.append(prev)
        o = np.array(points).reshape(-1, 3)
        ends = np.vstack([o, self.home[:3, 3]]) - (o[0] if len(o) else 0.0)
        size = float(np.max(np.linalg.norm(ends, axis=1), initial=0.0))
        return ScrewChain(self.h.copy(), o, self.prismatic.copy(), self.home.copy(), size if size > 0 else 1.0, self.joints)

    def motion(self, i: int, q: float) -> FloatArray:
        """(4, 4) the rigid motion ``G_i(q)`` of line i (0-based) in the world frame."""
        G = np.eye(4)
        if self.prismatic[i]:
            G[:3, 3] = q * self.h[i]
        else:
            Rq = axis_rotation(self.h[i], q)
            G[:3, :3] = Rq
            G[:3, 3] = self.o[i] - Rq @ self.o[i]
        return G

    def locked(self, i: int, q: float) -> ScrewChain:
        """The arm with line i (0-based) fixed at q: N-1 lines."""
        G = self.motion(i, q)
        h = self.h.copy()
        o = self.o.copy()
        h[i + 1 :] = h[i + 1 :] @ G[:3, :3].T
        o[i + 1 :] = o[i + 1 :] @ G[:3, :3].T + G[:3, 3]
        keep = [k for k in range(self.n) if k != i]
        return ScrewChain(
            h[keep], o[keep], self.prismatic[keep].copy(), G @ self.home, self.scale, tuple(self.joints[k] for k in keep)
        )

    def fk(self, q: FloatArray) -> FloatArray:
        """world_T_tool at one q (N,) by the product of exponentials (for tests; SI)."""
        T = np.eye(4)
        for i in range(self.n):
            T = T @ self.motion(i, float(q[i]))
        return T @ self.home
