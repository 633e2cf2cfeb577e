"""Readings of the paper's Table 1 protocol: the settings it leaves open, and what each gives.

The paper (section 4.3) says of Table 1 only that "the manipulator begins in a
configuration which is nearly singular and then moves in the direction of the
singularity". It gives neither the path, nor the Newton steps per path point,
nor ε. :func:`with_protocol` changes those settings of a Table 1 experiment
(:class:`rmms_cli.experiments.singularity.ExperimentSpec`): the options
``--points``, ``--max-iter``, ``--fraction``, ``--past-reach`` and ``--mu`` of
``rmms experiment singularity``. :data:`READINGS` are the readings that were
tried; :func:`run_reading` runs one with pinv and with sr and
:func:`paper_ordering` says whether Table 1's ordering appears.

Table 1's ordering, on all three of its arms: both methods end more singular
than they start, and pinv ends deeper, ``ω_f(pinv) < ω_f(sr) < ω_i``.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from rmms_cli.dh.table import DHTable
from rmms_cli.errors import RmmsInputError
from rmms_cli.experiments.singularity import MAX_FRACTION, MAX_POINTS, ExperimentSpec, table1_runs
from rmms_cli.ik.options import mu_problem
from rmms_cli.kinematics.fk import fk
from rmms_cli.limits import MAX_EXPERIMENT_STEPS, MAX_ITER
from rmms_cli.typing import FloatArray

#: Smallest path length, as a fraction of the way to the singular configuration's pose.
MIN_FRACTION = 1e-6
#: Most path lengths one run takes.
MAX_FRACTIONS = 100
#: Farthest goal past the reach (m, ``past_reach`` of :func:`with_protocol`).
MAX_PAST_REACH = 0.1
#: ``toward`` is singular when the smallest singular value of its scaled task Jacobian is at most this times the largest.
SINGULAR_TOLERANCE = 1e-9
#: The verdicts of :func:`paper_ordering`.
ORDERINGS = ("yes", "sr = pinv", "sr deeper", "above ω_i")


def _number(value: object, name: str, low: float, high: float, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not low <= float(value) <= high:
        raise RmmsInputError(f"expected {what} from {low:g} to {high:g}, got {value!r}", source=name)
    return float(value)


def with_protocol(
    spec: ExperimentSpec,
    dh: DHTable,
    *,
    points: int | None = None,
    max_iter: int | None = None,
    fractions: Sequence[float] | None = None,
    mu: float | None = None,
    past_reach: float | None = None,
) -> ExperimentSpec:
    """The experiment with some settings of its protocol replaced (None keeps the spec's).

    Parameters
    ----------
    spec
        A parsed experiment (:func:`rmms_cli.experiments.singularity.parse_experiment`).
    dh
        Its arm's DH table (SI), to rebuild the path.
    points
        Path points per path; 1 is one point-to-point solve from the start to
        the goal (at most ``max_iter`` Newton steps). Needs ``toward``.
    max_iter
        Newton-Raphson steps per path point; 1 is one step per control tick.
    fractions
        Path lengths as fractions of the way to the pose of ``toward``, each
        in [:data:`MIN_FRACTION`, :data:`rmms_cli.experiments.singularity.MAX_FRACTION`];
        above 1 the goal is past that pose, out of the stretched arm's reach.
        Needs ``toward``.
    mu
        μ of the paper's equation (10), in (0, 1].
    past_reach
        m, in (0, :data:`MAX_PAST_REACH`]: the way ends not at the pose of
        ``toward`` but at :func:`past_reach_goal`, that far past the reach.
        Needs ``toward``.

    Raises
    ------
    RmmsInputError
        With ``source`` the name of the setting (``points``, ``max_iter``,
        ``fractions``, ``mu``, ``past_reach``) and what was expected; also when the Newton
        steps (fractions × points × max_iter) would exceed
        :data:`rmms_cli.limits.MAX_EXPERIMENT_STEPS`.
    """
    changes: dict = {}
    needs_toward = [name for name, value in (("points", points), ("fractions", fractions), ("past_reach", past_reach)) if value is not None]
    if needs_toward and spec.toward is None:
        raise RmmsInputError("needs an experiment with a singular configuration `toward`, not an explicit `path`", source=needs_toward[0])
    if points is not None:
        changes["points"] = int(_number(points, "points", 1, MAX_POINTS, "an integer number of path points"))
        if changes["points"] != points:
            raise RmmsInputError(f"expected an integer number of path points, got {points!r}", source="points")
    if max_iter is not None:
        changes["max_iter"] = int(_number(max_iter, "max_iter", 1, MAX_ITER, "an integer number of Newton steps per path point"))
        if changes["max_iter"] != max_iter:
            raise RmmsInputError(f"expected an integer number of Newton steps per path point, got {max_iter!r}", source="max_iter")
    if fractions is not None:
        if not 1 <= len(fractions) <= MAX_FRACTIONS:
            raise RmmsInputError(f"expected 1 to {MAX_FRACTIONS} path lengths, got {len(fractions)}", source="fractions")
        changes["fractions"] = tuple(_number(f, "fractions", MIN_FRACTION, MAX_FRACTION, "a fraction of the way") for f in fractions)
    if mu is not None:
        problem = mu_problem(mu)
        if problem is not None:
            raise RmmsInputError(problem, source="mu")
        changes["mu"] = float(mu)
    if past_reach is not None:
        distance = _number(past_reach, "past_reach", 0.0, MAX_PAST_REACH, "a distance in m")
        if not distance > 0:
            raise RmmsInputError(f"expected a distance in m above 0, got {past_reach!r}", source="past_reach")
        changes["goal"] = past_reach_goal(dh, spec, distance)
    out = dataclasses.replace(spec, **changes)
    runs = len(out.fractions) * out.points if out.toward is not None else out.targets.shape[0]
    if runs * out.max_iter > MAX_EXPERIMENT_STEPS:
        raise RmmsInputError(f"fractions x points x max_iter is more than the limit of {MAX_EXPERIMENT_STEPS} Newton steps per method",
                             source="max_iter" if max_iter is not None else "points" if points is not None else "fractions")
    if out.roundtrip is not None and 2 * out.roundtrip["points"] * out.max_iter > MAX_EXPERIMENT_STEPS:
        raise RmmsInputError(f"roundtrip points x max_iter is more than the limit of {MAX_EXPERIMENT_STEPS} Newton steps per method", source="max_iter")
    if out.toward is not None:
        out = dataclasses.replace(out, targets=out.path_to(dh, out.fractions[0]))
    return out


def past_reach_goal(dh: DHTable, spec: ExperimentSpec, distance: float) -> FloatArray:
    """(4, 4) the pose of ``spec.toward`` moved ``distance`` m out of the reach, its orientation kept.

    At the singular configuration the arm cannot move its tool along one
    direction of the task: the left singular vector ``u`` of the task Jacobian
    for its zero singular value. For an arm stretched at its elbow, the
    translation part of ``u`` is the line from the shoulder to the wrist
    centre, so the tool moved along it with its orientation kept puts the
    wrist centre ``distance`` m past the stretched arm's reach. The sign is the
    one that leads away from the start (the start is inside the reach).

    Raises
    ------
    RmmsInputError
        (source ``past_reach``) when ``toward`` is not singular for the task
        (the smallest singular value of the scaled task Jacobian above
        :data:`SINGULAR_TOLERANCE` times the largest), when it loses no
        direction of translation (``u`` is a rotation), or when the start does
        not tell inside from outside.
    """
    from rmms_cli.ik import pose_error
    from rmms_cli.kinematics.jacobian import geometric_jacobian, scaled_jacobian, task_jacobian

    if spec.toward is None:
        raise ValueError("past_reach_goal needs a singular configuration `toward`")
    rows = np.asarray(spec.task, dtype=np.intp)
    T1 = fk(dh, spec.toward)
    Jg = geometric_jacobian(dh, spec.toward)
    J = task_jacobian(Jg, T1[:3, :3], rows)
    U = np.linalg.svd(J)[0]
    scaled = np.linalg.svd(task_jacobian(scaled_jacobian(Jg, dh.prismatic, dh.length_scale()), T1[:3, :3], rows), compute_uv=False)  # dimensionless
    if scaled.size < len(rows) or scaled[-1] > SINGULAR_TOLERANCE * scaled[0]:
        raise RmmsInputError(f"the configuration `toward` is not singular for the task (smallest singular value {scaled[-1]:.3g} of the scaled "
                             "Jacobian): no direction is out of reach there", source="past_reach")
    u = U[:, -1]
    u_t = np.zeros(3)
    u_t[rows[rows < 3]] = u[rows < 3]
    if np.linalg.norm(u_t) < 1e-6:
        raise RmmsInputError("the singular configuration `toward` loses no direction of translation: no goal past the reach", source="past_reach")
    outward = float(u @ pose_error(fk(dh, spec.start), T1, 1.0)[rows])  # from the start (inside) to the boundary, along u
    if abs(outward) < 1e-15:
        raise RmmsInputError("the start lies on the boundary's tangent at the singular pose: which way is out is not known", source="past_reach")
    goal = T1.copy()
    goal[:3, 3] += distance * math.copysign(1.0, outward) * u_t / np.linalg.norm(u_t)
    return goal


@dataclass(frozen=True)
class Reading:
    """One reading of the Table 1 protocol: the settings it changes (None keeps the config's).

    Attributes
    ----------
    key
        Its label in ``docs/experiments.md`` (``"a"``, ``"d+e"``; ``""`` for the shipped protocol).
    name
        What it reads the paper as saying.
    options
        The options of ``rmms experiment singularity`` that give it.
    points, max_iter, mu, lambda0
        As :func:`with_protocol` (and ``lambda0`` for sr, as ``--lambda0``).
    fraction
        The one path length (fraction of the way to the singular pose).
    past_reach
        m past the reach (:func:`past_reach_goal`), or None.
    """

    key: str
    name: str
    options: str
    points: int | None = None
    max_iter: int | None = None
    fraction: float = 1.0
    mu: float | None = None
    lambda0: float | None = None
    past_reach: float | None = None


#: Every reading tried, in the order of the table in ``docs/experiments.md``.
READINGS = (
    Reading("", "the shipped protocol: 10 path points, up to 10 Newton steps each", ""),
    Reading("a", "point-to-point: one solve from the start to the goal", "--points 1", points=1),
    Reading("b", "one Newton step per path point", "--max-iter 1", max_iter=1),
    Reading("c", "goal 0.1 mm past the reach", "--past-reach 1e-4", past_reach=1e-4),
    Reading("c", "goal 1 mm past the reach", "--past-reach 1e-3", past_reach=1e-3),
    Reading("c'", "path on past the singular pose, 1.25 of the way", "--fraction 1.25", fraction=1.25),
    Reading("c'", "path on past the singular pose, 1.5 of the way", "--fraction 1.5", fraction=1.5),
    Reading("c'", "path on past the singular pose, 2 of the way", "--fraction 2", fraction=2.0),
    Reading("d", "μ = 1 (λ on whenever ω falls)", "--mu 1", mu=1.0),
    Reading("e", "λ0 = 1e-2 (1000 × 0.1·ε)", "--lambda0 1e-2", lambda0=1e-2),
    Reading("d+e", "μ = 1 and λ0 = 1e-2", "--mu 1 --lambda0 1e-2", mu=1.0, lambda0=1e-2),
    Reading("c+e", "1 mm past the reach and λ0 = 1e-2", "--past-reach 1e-3 --lambda0 1e-2", past_reach=1e-3, lambda0=1e-2),
)


def paper_ordering(omega_i: float, pinv_f: float, sr_f: float) -> str:
    """Whether final ω values are in Table 1's order (one of :data:`ORDERINGS`).

    ``"yes"``: ``pinv_f < sr_f < omega_i`` (both end more singular than they
    start, pinv deeper); ``"sr = pinv"``: equal to 1e-12 relative;
    ``"sr deeper"``: ``sr_f < pinv_f``; ``"above ω_i"``: sr above pinv but not
    below ω_i (the arm did not end more singular than it started).
    """
    if abs(sr_f - pinv_f) <= 1e-12 * max(abs(sr_f), abs(pinv_f)):
        return "sr = pinv"
    if sr_f < pinv_f:
        return "sr deeper"
    return "yes" if sr_f < omega_i else "above ω_i"


def run_reading(dh: DHTable, spec: ExperimentSpec, reading: Reading) -> dict:
    """Run one reading of the protocol with pinv and with sr (:func:`rmms_cli.experiments.singularity.table1_runs`).

    Returns
    -------
    dict
        ``omega_i``; ``omega_f`` ``{"pinv", "sr"}`` (ω of the scaled arm after
        the last path point); ``reached`` ``{"pinv", "sr"}`` path points reached
        within ε; ``points``; ``max_lambda`` (sr's largest λ); ``ordering``
        (:func:`paper_ordering`).
    """
    spec = with_protocol(spec, dh, points=reading.points, max_iter=reading.max_iter, fractions=[reading.fraction], mu=reading.mu,
                         past_reach=reading.past_reach)
    methods = table1_runs(dh, spec, reading.lambda0)[0]["methods"]
    pinv, sr = methods["pinv"], methods["sr"]
    return {
        "omega_i": pinv["omega_start"],
        "omega_f": {"pinv": pinv["omega_end"], "sr": sr["omega_end"]},
        "reached": {"pinv": pinv["converged_points"], "sr": sr["converged_points"]},
        "points": pinv["points"],
        "max_lambda": sr["max_lambda"],
        "ordering": paper_ordering(pinv["omega_start"], pinv["omega_end"], sr["omega_end"]),
    }
