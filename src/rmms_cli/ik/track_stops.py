"""Why the tracking loop stopped, in words: :class:`TrackStop` and the messages of :class:`rmms_cli.ik.tracking.Tracker`.

:class:`StopWords` holds the tracker's message makers (a configuration jump and what is in the way, a
point not reached, a row over an effort limit, a row that collides): they read the tracker's arm, names, options and the ω
and σ of the start, and return a :class:`TrackStop` whose ``message`` is one sentence saying where and why.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import NDArray

from rmms_cli.ik.track_limits import effort_words, over_effort
from rmms_cli.typing import BoolArray, FloatArray

if TYPE_CHECKING:  # the tracker's attributes the messages read (tracking imports this module)
    from rmms_cli.dh.table import DHTable
    from rmms_cli.ik.tracking import TrackOptions

#: A jump at least this much (cosine) along the least-moving joint direction is blamed on a singular configuration.
SINGULAR_ALIGNMENT = 1.0 / math.sqrt(2.0)
#: A joint within this of a limit (rad / m) counts as held by it in the messages.
AT_LIMIT_TOL = 1e-6


@dataclass
class TrackStop:
    """Why the loop stopped before the end of the path.

    Attributes
    ----------
    kind
        ``"jump"`` (a configuration jump), ``"not_converged"`` (a sub-step was
        not reached), ``"velocity"`` or ``"acceleration"`` (a sub-step faster than a joint's
        limit, ``velocity_policy="strict"``), ``"effort"`` (a row's torque over a joint's effort
        limit), ``"collision"`` (a row where the arm hits itself, the floor or an obstacle) or ``"bad_path"`` (a
        waypoint could not be read, or its time does not increase).
    index, waypoint
        The sub-step (its would-be row index) and the waypoint before it.
    message
        One sentence: where and why.
    joints
        The joints concerned (0-based): those that jumped, or those held at a limit.
    cause
        ``"singularity"``, ``"limit"``, ``"reach"``, ``"velocity"``, ``"acceleration"``, ``"effort"``, ``"collision"``
        or ``"input"``.
    """

    kind: str
    index: int
    waypoint: int
    message: str
    joints: tuple[int, ...] = ()
    cause: str = ""


class Collisions(Protocol):
    """What the tracker asks of a collision check (:class:`rmms_cli.arm.collision.CollisionCheck`)."""

    def collides(self, Q: FloatArray) -> BoolArray:
        """Whether each configuration of Q (B, N) (rad / m) collides: (B,) bool."""
        ...

    def distances(self, Q: FloatArray) -> FloatArray:
        """The smallest signed distance of each configuration of Q (B, N): (B,), m."""
        ...

    def closest(self, q: FloatArray) -> tuple[float, str]:
        """The smallest signed distance at q (N,) (m; negative: overlap) and the pair giving it, in words."""
        ...


def first_collision(check: Collisions, Q: FloatArray) -> int:
    """The first row of Q (B, N) (rad / m) that collides by ``check`` (one batch call), -1 when none does."""
    hit = np.flatnonzero(np.asarray(check.collides(Q), dtype=bool))
    return int(hit[0]) if hit.size else -1


class StopWords:
    """The messages of the tracking loop's stops (a base of :class:`rmms_cli.ik.tracking.Tracker`, whose attributes
    they read: ``dh``, ``names``, ``options``, ``col``, ``effort``, ``first_omega``, ``first_sigma``)."""

    dh: DHTable
    names: tuple[str, ...]
    options: TrackOptions
    col: FloatArray
    effort: FloatArray | None
    first_omega: float | None
    first_sigma: float

    def _over_effort(self, index: int, waypoint: int, label: str, tau: FloatArray) -> TrackStop:
        """The stop of a row whose torques τ (N,) are over an effort limit (the row is not handed out)."""
        assert self.effort is not None  # over_effort found a joint over its limit
        over = over_effort(tau, self.effort)
        where = ("the first waypoint" if index == 0 else f"sub-step {index}") + (f" ({label})" if index == 0 else f" (toward {label})")
        words = effort_words(tau, self.effort, over, self.names, self.dh.prismatic)
        return TrackStop("effort", index, waypoint, f"effort limit at {where.replace(' ()', '').replace(' (toward )', '')}: {words}",
                         tuple(over), "effort")

    def _collided(self, check: Collisions, index: int, waypoint: int, label: str, q: FloatArray) -> TrackStop:
        """The stop of a row whose configuration q (N,) collides (the row is not handed out): the pair closest there."""
        d, pair = check.closest(q)
        where = ("the first waypoint" if index == 0 else f"sub-step {index}") + (f" ({label})" if index == 0 else f" (toward {label})")
        what = f"{pair} {'overlap' if d < 0 else 'touch'} ({d:.3g} m)" if pair else "the arm collides"
        return TrackStop("collision", index, waypoint, f"collision at {where.replace(' ()', '').replace(' (toward )', '')}: {what}",
                         (), "collision")

    def _fmt_joint_value(self, j: int, v: float) -> str:
        return f"{v:.4g} m" if self.dh.prismatic[j] else f"{math.degrees(v):.4g}°"

    def _held(self, q: FloatArray) -> list[tuple[int, str]]:
        """Joints (index, 'lower'|'upper') within AT_LIMIT_TOL of a limit at q."""
        lo, hi = self.dh.limits[:, 0], self.dh.limits[:, 1]
        out = []
        for j in range(q.shape[0]):
            if q[j] - lo[j] <= AT_LIMIT_TOL:
                out.append((j, "lower"))
            elif hi[j] - q[j] <= AT_LIMIT_TOL:
                out.append((j, "upper"))
        return out

    def _limit_words(self, held: list[tuple[int, str]]) -> str:
        parts = [f"joint {j + 1} ({self.names[j]}) at its {side} limit {self._fmt_joint_value(j, self.dh.limits[j, 0 if side == 'lower' else 1])}" for j, side in held]
        return "; ".join(parts)

    def _omega_words(self, omega_prev: float, omega_now: float, sigma_prev: float, alignment: float) -> tuple[str, bool]:
        """(text, singular): ω before and after, and whether a singular configuration is in the way.

        In the way: ω fell to a tenth of its value at the start, or the jump is
        mostly (``alignment`` > 1/√2 of its length) along the right singular
        vector of the smallest singular value at the sub-step before: the
        joints move in the direction that moves the tool least (a wrist
        singularity hardly changes ω, a product of six values).
        """
        start = self.first_omega if self.first_omega is not None else omega_prev
        singular = math.isfinite(omega_prev) and start is not None and (omega_prev < 0.1 * start or omega_now < 0.1 * start)
        singular = singular or alignment > SINGULAR_ALIGNMENT
        return (f"ω = {omega_prev:.3g} at the sub-step before, {omega_now:.3g} after, ω = {start:.3g} at the start; "
                f"smallest singular value {sigma_prev:.3g}, {self.first_sigma:.3g} at the start"), singular

    def _jump(self, index: int, waypoint: int, where: str, q_prev: FloatArray, q: FloatArray, dq: FloatArray, over: NDArray[np.intp],
              omega_prev: float, sigma_prev: float, v_prev: FloatArray | None, result: Any) -> TrackStop:
        moves = ", ".join(f"joint {j + 1} ({self.names[j]}) by {self._fmt_joint_value(j, dq[j])}" for j in over)
        bound = "; ".join(
            sorted({(f"{self.options.max_joint_step_prismatic:g} m" if self.dh.prismatic[j] else f"{math.degrees(self.options.max_joint_step):g}°") for j in over})
        )
        held = self._held(q) + [h for h in self._held(q_prev) if h[0] not in {j for j, _ in self._held(q)}]
        d = (q - q_prev) / self.col
        alignment = abs(float(v_prev @ d)) / max(float(np.linalg.norm(d)), 1e-300) if v_prev is not None else 0.0
        omega_text, singular = self._omega_words(omega_prev, float(result.omega), sigma_prev, alignment)
        if held:
            why = f"a joint limit is in the way ({self._limit_words(held)}); {omega_text}"
            cause = "limit"
            joints = tuple(sorted({int(j) for j in over} | {j for j, _ in held}))
        else:
            why = f"{'a singular configuration is in the way' if singular else 'the solution jumped to another configuration'} ({omega_text})"
            cause = "singularity" if singular else "jump"
            joints = tuple(int(j) for j in over)
        message = f"configuration jump at {where}: the solution would move {moves} in one sub-step, more than --max-joint-step {bound}; {why}"
        return TrackStop("jump", index, waypoint, message, joints, cause)

    def _not_reached(self, index: int, waypoint: int, where: str, q: FloatArray, result: Any, first: bool,
                     at_waypoint: bool = True) -> TrackStop:
        held = self._held(q)
        errors = f"position error {result.position_error:.3g} m, orientation error {result.orientation_error:.3g} rad, ω = {result.omega:.3g}"
        if held:
            why, cause = f"a joint limit is in the way ({self._limit_words(held)})", "limit"
        elif self.first_omega is not None and result.omega < 0.1 * self.first_omega:
            why, cause = "a singular configuration is in the way, or the path leaves the workspace", "singularity"
        else:
            why, cause = "the path leaves the workspace here", "reach"
        tries = f" with {self.options.ik.restarts} restart(s)" if first else ""
        if first:
            what = where
        elif at_waypoint:
            what = f"waypoint {waypoint} ({where})".replace(" ()", "")
        else:
            what = f"sub-step {index} toward waypoint {waypoint + 1} ({where})".replace(" ()", "")
            errors += f"; more than one sub-step (--step {self.options.step:g} m, --angle-step {math.degrees(self.options.angle_step):g}°) behind the path"
        message = f"{what} was not reached{tries} ({errors}): {why}"
        return TrackStop("not_converged", index, waypoint, message, tuple(j for j, _ in held), cause)
