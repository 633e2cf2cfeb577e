"""The tracking loop one pose at a time: :class:`Follower`, for a program's own control loop (``rmms track --follow``).

:class:`Follower` keeps one :class:`rmms_cli.ik.tracking.Tracker` and feeds it the poses as they come:
``step(T)`` runs the tracker's sub-steps (the same numpy or compiled loop, the same null space, limits,
velocity policy and stop rules) from where the loop is toward T, and answers a :class:`FollowResult`. A
pose sequence fed one at a time gives the rows the tracker gives on the whole path (the tests check it).
SI units; poses are (4, 4) in the world frame of the DH table.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from rmms_cli.dh.table import DHTable
from rmms_cli.errors import RmmsInputError
from rmms_cli.ik.track_stops import Collisions
from rmms_cli.ik.tracking import Tracker, TrackOptions, TrackRow, TrackStop, Waypoint, _BadPath, first_block
from rmms_cli.kinematics.fk import fk
from rmms_cli.spatial.se3 import rotation_angle
from rmms_cli.typing import FloatArray

#: The statuses of :class:`FollowResult`: the pose reached; a pose not reached within ``max_iter`` but the loop went on
#: (``follow_through``); then the stops of :class:`TrackStop` (``not_reached`` is its ``not_converged``).
FOLLOW_STATUSES = ("ok", "not_converged", "not_reached", "jump", "velocity", "acceleration", "effort", "collision", "bad_target")


@dataclass
class FollowResult:
    """The answer of :meth:`Follower.step` to one target pose (SI units).

    Attributes
    ----------
    q
        (N,) the joint values after the step (rad / m): those of the last row, or, when the step stopped before
        its first row, where the loop was.
    status
        One of :data:`FOLLOW_STATUSES`: ``"ok"`` (the pose is reached within ε), ``"not_converged"`` (not reached, and
        the loop goes on: ``follow_through``), ``"not_reached"``, ``"jump"``, ``"velocity"``, ``"acceleration"``,
        ``"effort"``, ``"collision"`` or ``"bad_target"``
        (:attr:`stop` says where and why).
    position_error, orientation_error
        How far the tool at ``q`` is from the target pose (m, rad): those of the pose's row when it is reached
        (``ok``, ``not_converged``), else the distance of the tool (FK of ``q``) from the target.
    manipulability
        ω at ``q`` (scaled arm): that of the last row; NaN without a row.
    t
        The actual time of the last row (s; None without times).
    rows
        Every sub-step toward the pose, the last one the pose's (the rows :meth:`rmms_cli.ik.tracking.Tracker.rows` gives for it).
    stop
        Why the step stopped before the pose (None: it did not).
    """

    q: FloatArray
    status: str
    position_error: float
    orientation_error: float
    manipulability: float
    t: float | None
    rows: tuple[TrackRow, ...]
    stop: TrackStop | None = None

    @property
    def converged(self) -> bool:
        """Whether the pose was reached (``status == "ok"``)."""
        return self.status == "ok"


class Follower:
    """The tracking loop of :class:`Tracker` one target pose at a time, for a caller's own control loop.

    ``step(T)`` runs the loop's sub-steps from where the arm is toward the pose T: the first pose is solved with
    the restarts (getting onto the path), every later one is the segment from the pose before, cut into
    sub-steps and followed as :meth:`Tracker.rows` follows a segment of a path. A sequence of poses given one at
    a time gives the rows :class:`Tracker` gives on the path of those poses (the tests check it, for the numpy and
    the compiled loops).

    Where the loop stops (a configuration jump, a pose not reached, a velocity limit with
    ``velocity_policy="strict"``, an effort limit, a collision), the step says so (:attr:`FollowResult.status`, :attr:`FollowResult.stop`) and
    the follower stays usable: the next pose is approached from where the tool is (the FK of the last row's q),
    and before any pose is reached every pose is solved as a first one.

    Parameters
    ----------
    dh, q0, options, joint_names, velocity, velocity_policy, backend, loop, acceleration, torque, effort, collision
        As for :class:`Tracker`.
    """

    def __init__(
        self,
        dh: DHTable,
        q0: FloatArray | None = None,
        options: TrackOptions = TrackOptions(),
        *,
        joint_names: tuple[str, ...] | None = None,
        velocity: FloatArray | None = None,
        velocity_policy: str = "scale",
        backend: str = "numpy",
        loop: str = "numpy",
        acceleration: FloatArray | None = None,
        torque: Callable[[FloatArray, FloatArray | None, FloatArray | None], FloatArray] | None = None,
        effort: FloatArray | None = None,
        collision: Collisions | None = None,
    ):
        self.tracker = Tracker(dh, (), q0, options, joint_names=joint_names, velocity=velocity,
                               velocity_policy=velocity_policy, backend=backend, loop=loop, acceleration=acceleration,
                               torque=torque, effort=effort, collision=collision)
        self.tracker.start()
        self._prev: Waypoint | None = None
        self._k = 0

    @property
    def engine(self) -> str:
        """The loop that runs the sub-steps: ``"numpy"`` or ``"numba"`` (:attr:`Tracker.engine`)."""
        return self.tracker.engine

    @property
    def q(self) -> FloatArray:
        """(N,) where the loop is (rad / m): the last row's q, or q0 before any."""
        return self.tracker._q_prev.copy()

    @property
    def time_added(self) -> float:
        """The time (s) the velocity and acceleration limits added to the poses' times so far (:attr:`Tracker.time_added`)."""
        return self.tracker.time_added

    def step(self, target: FloatArray, t: float | None = None, label: str = "") -> FollowResult:
        """Follow the loop from where it is to the pose ``target`` (4, 4) (world_T_tool, m), due at time ``t`` (s).

        Parameters
        ----------
        target
            (4, 4) the pose (a rigid transform).
        t
            The pose's time (s), increasing from one pose to the next; None for every pose, or for none. With
            velocity limits, the sub-steps toward it are timed from it (see :class:`Tracker`).
        label
            Where the pose comes from, for the messages (default ``pose K``, K from 0).

        Raises
        ------
        RmmsInputError
            ``target`` is not a (4, 4) array of finite numbers, or ``t`` is not a finite number.
        """
        pose = np.asarray(target, dtype=float)
        if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
            raise RmmsInputError("expected a (4, 4) pose of finite numbers", source="target")
        if t is not None and (isinstance(t, bool) or not math.isfinite(t)):
            raise RmmsInputError(f"expected a finite time in s, got {t!r}", source="t")
        tr = self.tracker
        k = self._k
        wp = Waypoint(pose, None if t is None else float(t), label or f"pose {k}")
        tr.stop = None
        rows: list[TrackRow] = []
        try:
            blocks = iter([first_block(wp, k)]) if self._prev is None or tr._index == 0 else tr._segment(self._prev, wp, k)
            for item in blocks:
                rows.extend(tr.advance(item))
                if tr.stop is not None:
                    break
        except _BadPath as exc:
            return FollowResult(self.q, "bad_target", math.nan, math.nan, math.nan, tr._t_prev, (), tr._bad_path(exc))
        self._k += 1
        stop = tr.stop
        last = rows[-1] if rows else None
        if stop is None:
            self._prev = wp
            status = "ok" if last is not None and last.converged else "not_converged"
        else:
            status = "not_reached" if stop.kind == "not_converged" else stop.kind
            # the next pose is approached from where the tool is, at the time of the last row
            self._prev = Waypoint(fk(tr.dh, tr._q_prev), tr._t_path_prev if wp.t is not None else None, wp.label)
        q = last.q.copy() if last is not None else self.q
        if stop is None and last is not None:
            pos, rot = last.position_error, last.orientation_error
        else:  # the tool is elsewhere on the way: how far it is from the target
            T = fk(tr.dh, q)
            pos = float(np.linalg.norm(T[:3, 3] - pose[:3, 3]))
            rot = rotation_angle(pose[:3, :3].T @ T[:3, :3])
        omega = last.manipulability if last is not None else math.nan
        return FollowResult(q, status, pos, rot, omega, last.t if last is not None else tr._t_prev, tuple(rows), stop)
