"""The joint limits of the tracking loop's rows (``rmms track``): velocity and acceleration by timing, and effort.

A timed path gives each sub-step a duration (its share of its segment's time). The rows' joint motion is that of
the path without limits (the loop's geometry does not depend on time); only the durations change. With the rows'
actual times t_k and joint values q_k (SI), the joint velocity of sub-step k is

    v_k = (q_k − q_{k−1}) / (t_k − t_{k−1})          (k ≥ 1; v_0 = 0: the arm is at rest on the first row)

and the limits ask, for every joint j and every row k ≥ 1,

    |v_kj| ≤ V_j                                      (velocity)
    |v_kj − v_{k−1,j}| ≤ A_j (t_k − t_{k−1})          (acceleration)

:class:`Timing` gives each sub-step the shortest duration, at least the path's, that meets both given the row
before (:func:`acceleration_duration`): a causal rule, as a controller's loop has no look-ahead. It does not
plan the braking before a corner; it slows the corner's sub-steps down until the change of velocity is within
the limit. ``strict`` instead reports the first sub-step whose path duration breaks a limit, and ``check``
keeps the path's times and records the velocity violations.

The joint torques of a row (with a payload, :class:`rmms_cli.ik.tracking.Tracker`'s ``torque``) are checked
against the effort limits by :func:`over_effort`; the words of each stop are here too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rmms_cli.errors import RmmsInputError
from rmms_cli.typing import FloatArray

#: A sub-step slowed to a limit takes this much longer than the limit allows (a rounding margin of the times
#: written; the run is slower than the limits require by this factor at most).
VELOCITY_MARGIN = 1.0 + 1e-9
#: What a limit does (:class:`Timing`): slow the sub-step down, stop the loop, or only record it.
VELOCITY_POLICIES = ("scale", "strict", "check")


@dataclass
class VelocityViolation:
    """A joint faster than its velocity limit between two rows (SI: rad/s or m/s)."""

    index: int
    joint: int
    speed: float
    limit: float


def _bad_interval(a: float, b: float, c: float) -> tuple[float, float] | None:
    """The open interval (r1, r2) of x where a x² + b x + c < 0 (a > 0), or None when there is none."""
    disc = b * b - 4.0 * a * c
    if not disc > 0.0:
        return None
    q = -0.5 * (b + math.copysign(math.sqrt(disc), b))  # the roots without cancellation: q / a and c / q
    r1, r2 = q / a, (c / q if q != 0.0 else 0.0)
    return (min(r1, r2), max(r1, r2))


def acceleration_duration(dq: FloatArray, v_prev: FloatArray, acceleration: FloatArray, dt_min: float) -> float:
    """The shortest duration dt ≥ ``dt_min`` (s) of a sub-step moving the joints by ``dq`` (N,) after the velocity
    ``v_prev`` (N,), with every joint's change of velocity within its limit: ``|dq/dt − v_prev| ≤ A dt``.

    Per joint the condition is ``A dt² + v dt − d ≥ 0`` and ``A dt² − v dt + d ≥ 0``, two quadratics in dt that
    are negative between their roots: the durations ruled out are a union of open intervals, and dt is the
    first duration from ``dt_min`` outside them (times :data:`VELOCITY_MARGIN` where it is an interval's end).
    A joint with an infinite limit is not constrained; a long enough dt always meets every limit.
    """
    bad: list[tuple[float, float]] = []
    for d, v, a in zip(dq.tolist(), v_prev.tolist(), acceleration.tolist()):
        if math.isinf(a):
            continue
        for interval in (_bad_interval(a, v, -d), _bad_interval(a, -v, d)):
            if interval is not None and interval[1] > 0.0:
                bad.append(interval)
    dt = dt_min
    moved = True
    while moved:  # at most one move per interval: each move goes to an interval's end, past the interval
        moved = False
        for lo, hi in bad:
            if lo < dt < hi:
                dt = hi * VELOCITY_MARGIN
                moved = True
    return dt


def _limits(values: FloatArray | None, n: int, source: str, what: str) -> FloatArray | None:
    if values is None:
        return None
    out = np.asarray(values, dtype=float).copy()
    if out.shape != (n,) or not np.all(out > 0.0):
        raise RmmsInputError(f"expected {n} positive joint {what} limits (inf: none)", source=source)
    return out


class Timing:
    """The actual times of the rows of a tracking loop under joint velocity and acceleration limits.

    Parameters
    ----------
    n
        Joints.
    velocity, acceleration
        (N,) limits (rad/s, m/s; rad/s², m/s²; inf: none), positive; None: none.
    policy
        One of :data:`VELOCITY_POLICIES`: ``"scale"`` (:meth:`duration` slows the sub-step down to the limits),
        ``"strict"`` (:meth:`duration` says which limit the path's duration breaks) or ``"check"`` (the path's
        durations; the velocity violations are recorded in :attr:`violations`).

    Notes
    -----
    :attr:`time_added` is the time (s) the limits added so far, :attr:`v_prev` (N,) the joint velocity of the
    last row (0 before the first timed sub-step: the arm starts at rest).
    """

    def __init__(self, n: int, velocity: FloatArray | None = None, acceleration: FloatArray | None = None,
                 policy: str = "scale"):
        self.velocity = _limits(velocity, n, "velocity", "velocity")
        self.acceleration = _limits(acceleration, n, "acceleration", "acceleration")
        if policy not in VELOCITY_POLICIES:
            raise RmmsInputError(f"expected one of {', '.join(VELOCITY_POLICIES)}, got {policy!r}", source="velocity_policy")
        self.policy = policy
        self.time_added = 0.0
        self.violations: list[VelocityViolation] = []
        self.v_prev = np.zeros(n)

    @property
    def limited(self) -> str:
        """What limits there are, in words: ``"velocity"``, ``"acceleration"``, ``"velocity and acceleration"`` or ``""``."""
        return " and ".join(w for w, v in (("velocity", self.velocity), ("acceleration", self.acceleration)) if v is not None)

    def duration(self, index: int, dq: FloatArray, dt_path: float) -> tuple[float, str]:
        """(the duration (s), ``""``) of the sub-step ``index`` moving the joints by ``dq`` (N, signed) where the path
        gives ``dt_path``; under ``"strict"``, ``(dt_path, "velocity" | "acceleration")`` when the path's duration
        breaks that limit (the velocity first).

        ``"scale"``: the shortest duration from ``dt_path`` within the limits (the time added goes to
        :attr:`time_added`); ``"check"``: ``dt_path``, each joint over its velocity limit recorded.
        """
        need = dt_path
        speed_dt = 0.0
        if self.velocity is not None and dq.size:
            speed_dt = float(np.max(np.abs(dq) / self.velocity))
            need = max(need, speed_dt * VELOCITY_MARGIN if speed_dt > dt_path else dt_path)
        if self.acceleration is not None and self.policy != "check":
            need = acceleration_duration(dq, self.v_prev, self.acceleration, need)
        if need <= dt_path:
            return dt_path, ""
        if self.policy == "strict":
            return dt_path, "velocity" if speed_dt > dt_path else "acceleration"
        if self.policy == "check":
            self._check_velocity(index, np.abs(dq), dt_path)
            return dt_path, ""
        self.time_added += need - dt_path
        return need, ""

    def rates(self, dq: FloatArray, dt: float) -> tuple[FloatArray, FloatArray]:
        """(q̇, q̈) (N,) of the row that ends a sub-step moving the joints by ``dq`` in ``dt`` s: its velocity
        ``dq / dt`` and the change from the row before, ``(dq / dt − v_prev) / dt``."""
        v = dq / dt
        return v, (v - self.v_prev) / dt

    def advance(self, v: FloatArray | None) -> None:
        """The row is handed out: its velocity ``v`` (N,) is the next sub-step's ``v_prev`` (None: an untimed row, at rest)."""
        self.v_prev = np.zeros_like(self.v_prev) if v is None else v

    def _check_velocity(self, index: int, dq: FloatArray, dt: float) -> None:
        velocity = self.velocity
        assert velocity is not None  # called only when the arm has velocity limits
        speed = dq / dt
        for j in np.flatnonzero(speed > velocity * (1.0 + 1e-12)):
            self.violations.append(VelocityViolation(index, int(j), float(speed[j]), float(velocity[j])))


def over_effort(tau: FloatArray, effort: FloatArray | None) -> list[int]:
    """The joints (0-based) whose |τ| (N,) is over their effort limit (N,) (inf: none); [] without limits."""
    if effort is None:
        return []
    return [int(j) for j in np.flatnonzero(np.abs(tau) > effort)]


def _fmt_rate(prismatic: bool, value: float, per: str) -> str:
    return f"{value:.4g} m/{per}" if prismatic else f"{math.degrees(value):.4g}°/{per}"


def limit_words(kind: str, timing: Timing, dq: FloatArray, dt: float, names: tuple[str, ...], prismatic: NDArray[np.bool_]) -> tuple[str, tuple[int, ...]]:
    """(the words, the joints) of a sub-step moving the joints by ``dq`` (N, signed) in the path's ``dt`` s that breaks
    the ``kind`` (``"velocity"`` or ``"acceleration"``) limit of ``timing``: e.g. ``in the path's 0.05 s the sub-step
    would move joint 4 (pivot_c) at 20.41°/s, over its limit of 20°/s``."""
    if kind == "velocity":
        assert timing.velocity is not None  # a velocity stop has velocity limits
        speed = np.abs(dq) / dt
        over = [int(j) for j in np.flatnonzero(speed > timing.velocity)]
        words = "; ".join(f"joint {j + 1} ({names[j]}) at {_fmt_rate(prismatic[j], speed[j], 's')}, over its limit of "
                          f"{_fmt_rate(prismatic[j], timing.velocity[j], 's')}" for j in over)
        return f"in the path's {dt:.4g} s the sub-step would move {words}", tuple(over)
    assert timing.acceleration is not None  # an acceleration stop has acceleration limits
    change = np.abs(dq / dt - timing.v_prev) / dt
    over = [int(j) for j in np.flatnonzero(change > timing.acceleration)]
    words = "; ".join(f"joint {j + 1} ({names[j]}) at {_fmt_rate(prismatic[j], change[j], 's²')}, over its limit of "
                      f"{_fmt_rate(prismatic[j], timing.acceleration[j], 's²')}" for j in over)
    return f"in the path's {dt:.4g} s the sub-step would accelerate {words}", tuple(over)


def effort_words(tau: FloatArray, effort: FloatArray, over: list[int], names: tuple[str, ...], prismatic: NDArray[np.bool_]) -> str:
    """The words of a row whose torques τ (N,) are over the effort limits of the joints ``over``: e.g. ``joint 2
    (pivot_c) needs 41.2 N·m, over its limit of 35 N·m``."""
    unit = ["N" if p else "N·m" for p in prismatic]
    return "; ".join(f"joint {j + 1} ({names[j]}) needs {abs(float(tau[j])):.4g} {unit[j]}, over its limit of "
                     f"{float(effort[j]):.4g} {unit[j]}" for j in over)
