"""The paper's pseudoinverse-vs-singularity-robust experiments (section 4.3, Table 1, Figures 6-7).

Both run on the tracking loop of :mod:`rmms_cli.ik.tracking` (one
implementation of the paper's closed loop): at every path point at most
``max_iter`` Newton-Raphson steps from the previous joint values, until the
scaled error is within ε, once with the pseudoinverse and once with the
singularity-robust inverse; the ω history of equation (10) runs on across path
points (one continuous control loop). No restarts, no null-space motion, and
the loop follows through (a configuration jump or a point not reached is
measured, not a stop). Joint limits are applied after every step.

**Table 1** (``rmms experiment singularity``): "the manipulator begins in a
configuration which is nearly singular and then moves in the direction of the
singularity". The ``experiment:`` section gives the start and the singular
configuration ``toward``; the tool moves along the straight line (position) and
the shortest rotation (orientation) from its start pose to the pose of the
singular configuration, which is inside the workspace (the arm can be there),
for each of the ``fractions`` of that way (the path lengths), in ``points``
equal path points. We report ω (scaled arm, task rows) at the start and at the
end, and the largest joint motion from one path point to the next. An explicit
``path`` of relative segments is still accepted instead of ``toward``.

**Figures 6-7** (``rmms experiment roundtrip``): the arm "starts in a nearly
singular configuration, moves to a distant point, and then returns to its start
point". ``roundtrip: {via: [joint values], points: K}`` gives the distant point
(as the joint values that reach it) and the path points per leg; we report ω
along the way and on return.

The section (values in m and degrees, whatever the file's ``units``)::

    experiment:
      start: [0, 2.3, 0]        # joint values: deg (revolute) / m (prismatic)
      toward: [0, 0, 0]         # the singular configuration the path heads for
      fractions: [0.5, 0.9, 1]  # path lengths, as fractions of the way there (up to 2: past the reach)
      points: 10                # path points per path
      task: planar              # rows of the task (see rmms_cli.kinematics.jacobian.parse_task)
      eps: 1.0e-4               # convergence tolerance (scaled); λ0 = 0.1·eps unless lambda0 is given
      max_iter: 10              # Newton steps per path point
      mu: 0.316                 # optional, default 1/sqrt(10)
      lambda0: 1.0e-5           # optional
      roundtrip: {via: [60, -40, 30], points: 40, task: xy}   # optional: Figures 6-7
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from rmms_cli.dh.table import DHTable
from rmms_cli.errors import RmmsInputError, quote
from rmms_cli.ik import DEFAULT_MU, pose_error
from rmms_cli.ik.options import lambda0_problem, mu_problem
from rmms_cli.kinematics.fk import fk
from rmms_cli.kinematics.jacobian import parse_task
from rmms_cli.limits import EPS_RANGE, MAX_ABS_VALUE, MAX_EXPERIMENT_STEPS, MAX_ITER, MAX_PATH_POINTS
from rmms_cli.typing import FloatArray

_KEYS = {"description", "start", "task", "eps", "max_iter", "mu", "lambda0", "path", "toward", "fractions", "points", "roundtrip"}
_ROUNDTRIP_KEYS = {"via", "points", "task"}
#: Default path lengths of the Table 1 protocol, as fractions of the way to the singular configuration.
DEFAULT_FRACTIONS = (0.25, 0.5, 0.9, 0.99, 1.0)
#: Largest path length, as a fraction of the way to the pose of the singular configuration: beyond 1 the
#: path goes on along the same line (and rotation) past that pose, out of the reach of the stretched arm.
MAX_FRACTION = 2.0
_SEGMENT_KEYS = {"translate", "rotate", "steps"}
#: Largest number of path points (:data:`rmms_cli.limits.MAX_PATH_POINTS`).
MAX_POINTS = MAX_PATH_POINTS


@dataclass(frozen=True)
class ExperimentSpec:
    """A validated ``experiment:`` section (SI units).

    Attributes
    ----------
    start
        (N,) start joint values (rad / m).
    targets
        (K, 4, 4) the path points, world frame (m).
    task
        Task rows (indices into [x y z roll pitch yaw]).
    task_name
        The task as written.
    eps, max_iter, mu, lambda0
        Newton-Raphson settings; ``lambda0`` None means 0.1·eps.
    description
        Free text.
    toward
        (N,) the singular configuration the paths head for (rad / m), or None (explicit ``path``).
    fractions
        Path lengths as fractions of the way to the pose of ``toward`` (the first is ``targets``).
    points
        Path points per path (``toward`` protocol).
    roundtrip
        ``{"via": (N,) joint values, "points": K, "task": rows, "task_name": str}`` or None.
    goal
        (4, 4) the end of the way (fraction 1) when it is not the pose of ``toward``: a goal past
        the reach (``past_reach`` of :func:`rmms_cli.experiments.protocols.with_protocol`), or None.
    """

    start: FloatArray
    targets: FloatArray
    task: tuple[int, ...]
    task_name: str
    eps: float
    max_iter: int
    mu: float
    lambda0: float | None
    description: str = ""
    toward: FloatArray | None = None
    fractions: tuple[float, ...] = ()
    points: int = 0
    roundtrip: dict | None = None
    goal: FloatArray | None = None

    def path_to(self, dh: DHTable, fraction: float) -> FloatArray:
        """(points, 4, 4) the path points toward the singular configuration (or ``goal``), ``fraction`` of the way there."""
        from rmms_cli.spatial.interpolation import interpolate

        if self.toward is None:
            raise ValueError("path_to needs a singular configuration `toward`")
        T0 = fk(dh, self.start)
        T1 = interpolate(T0, fk(dh, self.toward) if self.goal is None else self.goal, [fraction])[0]
        return interpolate(T0, T1, np.arange(1, self.points + 1) / self.points)


def _err(source: str | None, path: str, message: str) -> RmmsInputError:
    return RmmsInputError(message, source=source, key_path=path)


def _number(value: Any, source: str | None, path: str, positive: bool = False, low: float = -MAX_ABS_VALUE, high: float = MAX_ABS_VALUE) -> float:
    """A number of the section, within [low, high] (by default the magnitude bound of every number in a file)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _err(source, path, f"expected a number, got {quote(value)}")
    try:
        x = float(value)
    except OverflowError:
        x = math.inf
    if not math.isfinite(x):
        raise _err(source, path, f"expected a finite number, got {quote(value)}")
    if positive and not x > 0:
        raise _err(source, path, f"expected a number > 0, got {quote(value)}")
    if not low <= x <= high:
        raise _err(source, path, f"expected a number from {low:g} to {high:g}, got {quote(value)}")
    return x


def _integer(value: Any, source: str | None, path: str, low: int, high: int, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise _err(source, path, f"expected an integer from {low} to {high} ({what}), got {quote(value)}")
    return int(value)


def _vector(value: Any, n: int, source: str | None, path: str, what: str) -> FloatArray:
    if not isinstance(value, list) or len(value) != n:
        raise _err(source, path, f"expected a list of {n} numbers ({what}), got {quote(value, 60)}")
    return np.array([_number(v, source, f"{path}[{k}]") for k, v in enumerate(value)])


def _rotvec_matrix(r: FloatArray) -> FloatArray:
    """exp of a rotation vector (3,) in radians -> (3, 3) (Rodrigues)."""
    theta = float(np.linalg.norm(r))
    if theta < 1e-15:
        return np.eye(3)
    k = r / theta
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(theta) * K + (1.0 - math.cos(theta)) * (K @ K)


def parse_experiment(raw: Any, dh: DHTable, source: str | None = None) -> ExperimentSpec:
    """Validate the raw ``experiment:`` mapping of a config and build the path.

    Parameters
    ----------
    raw
        ``Assembly.metadata["experiment"]`` (None if the file has none).
    dh
        The arm's DH table (for the number of joints, the limits and the start pose).
    source
        File name for error messages.

    Raises
    ------
    RmmsInputError
        Naming the key path (``experiment.path[1].steps``) and what was expected.
    """
    if raw is None:
        raise RmmsInputError(
            "no 'experiment:' section: add one with start, task, eps, max_iter and path "
            "(see configs/experiment_planar_3dof.yaml)",
            source=source,
        )
    if not isinstance(raw, dict):
        raise _err(source, "experiment", f"expected a mapping, got {quote(raw, 60)}")
    for key in raw:
        if key not in _KEYS:
            raise _err(source, f"experiment.{key}", f"unknown key {quote(key)}; allowed: {', '.join(sorted(_KEYS))}")
    if raw.get("start") is None:
        raise _err(source, "experiment.start", "missing required field")
    if (raw.get("path") is None) == (raw.get("toward") is None):
        raise _err(source, "experiment.path", "give exactly one of path (segments) or toward (the singular configuration)")
    n = dh.n_joints
    start_user = _vector(raw["start"], n, source, "experiment.start", "joint values: deg for revolute, m for prismatic")
    start = np.where(dh.prismatic, start_user, np.radians(start_user))
    lo, hi = dh.limits[:, 0], dh.limits[:, 1]
    outside = np.flatnonzero((start < lo - 1e-12) | (start > hi + 1e-12))
    if outside.size:
        raise _err(source, f"experiment.start[{outside[0]}]", "start joint value is outside the joint limits")
    task_name = raw.get("task", "full")
    if not isinstance(task_name, str):
        raise _err(source, "experiment.task", f"expected a task name such as full or planar, got {quote(task_name, 60)}")
    try:
        task = parse_task(task_name)
    except RmmsInputError as exc:
        raise _err(source, "experiment.task", exc.message) from None
    eps = _number(raw.get("eps", 1e-4), source, "experiment.eps", low=EPS_RANGE[0], high=EPS_RANGE[1])
    max_iter = _integer(raw.get("max_iter", 10), source, "experiment.max_iter", 1, MAX_ITER, "Newton steps per path point")
    mu = _number(raw.get("mu", DEFAULT_MU), source, "experiment.mu", low=-math.inf, high=math.inf)
    problem = mu_problem(mu)  # the solver's own test of μ (and of λ0 below)
    if problem is not None:
        raise _err(source, "experiment.mu", problem)
    lambda0 = raw.get("lambda0")
    if lambda0 is not None:
        lambda0 = _number(lambda0, source, "experiment.lambda0", low=-math.inf, high=math.inf)
        problem = lambda0_problem(lambda0, "a number")
        if problem is not None:
            raise _err(source, "experiment.lambda0", problem)
    toward = None
    fractions: tuple[float, ...] = ()
    points = 0
    if raw.get("toward") is not None:
        toward_user = _vector(raw["toward"], n, source, "experiment.toward", "joint values of the singular configuration: deg | m")
        toward = np.where(dh.prismatic, toward_user, np.radians(toward_user))
        points = _integer(raw.get("points", 10), source, "experiment.points", 1, MAX_POINTS, "path points per path")
        fr = raw.get("fractions", list(DEFAULT_FRACTIONS))
        if not isinstance(fr, list) or not fr or len(fr) > 100:
            raise _err(source, "experiment.fractions", f"expected a list of 1 to 100 fractions of the way, got {quote(fr, 60)}")
        fractions = tuple(_number(v, source, f"experiment.fractions[{k}]", low=1e-6, high=MAX_FRACTION) for k, v in enumerate(fr))
        if len(fractions) * points * max_iter > MAX_EXPERIMENT_STEPS:
            raise _err(source, "experiment.points", f"fractions x points x max_iter is more than the limit of {MAX_EXPERIMENT_STEPS} Newton steps per method")
        T0 = fk(dh, start)
        from rmms_cli.spatial.interpolation import interpolate

        T1 = interpolate(T0, fk(dh, toward), [fractions[0]])[0]
        targets = interpolate(T0, T1, np.arange(1, points + 1) / points)
    else:
        targets = _segments(raw["path"], start, dh, max_iter, source)
    roundtrip = None
    if raw.get("roundtrip") is not None:
        rt = raw["roundtrip"]
        if not isinstance(rt, dict):
            raise _err(source, "experiment.roundtrip", f"expected a mapping {{via, points, task}}, got {quote(rt, 60)}")
        for key in rt:
            if key not in _ROUNDTRIP_KEYS:
                raise _err(source, f"experiment.roundtrip.{key}", f"unknown key {quote(key)}; allowed: {', '.join(sorted(_ROUNDTRIP_KEYS))}")
        if rt.get("via") is None:
            raise _err(source, "experiment.roundtrip.via", "missing required field")
        via_user = _vector(rt["via"], n, source, "experiment.roundtrip.via", "joint values of the distant point: deg | m")
        rt_points = _integer(rt.get("points", 20), source, "experiment.roundtrip.points", 1, MAX_POINTS // 2, "path points per leg")
        if 2 * rt_points * max_iter > MAX_EXPERIMENT_STEPS:
            raise _err(source, "experiment.roundtrip.points", f"points x max_iter is more than the limit of {MAX_EXPERIMENT_STEPS} Newton steps per method")
        rt_task_name = rt.get("task", task_name)
        if not isinstance(rt_task_name, str):
            raise _err(source, "experiment.roundtrip.task", f"expected a task name such as full or planar, got {quote(rt_task_name, 60)}")
        try:
            rt_task = parse_task(rt_task_name)
        except RmmsInputError as exc:
            raise _err(source, "experiment.roundtrip.task", exc.message) from None
        roundtrip = {"via": np.where(dh.prismatic, via_user, np.radians(via_user)), "points": rt_points, "task": rt_task, "task_name": rt_task_name}
    return ExperimentSpec(
        start=start,
        targets=np.array(targets),
        task=task,
        task_name=task_name,
        eps=eps,
        max_iter=int(max_iter),
        mu=mu,
        lambda0=lambda0,
        description=str(raw.get("description", "")),
        toward=toward,
        fractions=fractions,
        points=points,
        roundtrip=roundtrip,
    )


def _segments(path: Any, start: FloatArray, dh: DHTable, max_iter: int, source: str | None) -> FloatArray:
    """(K, 4, 4) the path points of an explicit ``path`` of segments relative to the previous point."""
    if not isinstance(path, list) or not path:
        raise _err(source, "experiment.path", f"expected a non-empty list of segments {{translate, rotate, steps}}, got {quote(path, 60)}")
    if len(path) > MAX_POINTS:
        raise _err(source, "experiment.path", f"{len(path)} segments is more than the limit of {MAX_POINTS} path points")
    T = fk(dh, start)
    targets: list[FloatArray] = []
    for k, seg in enumerate(path):
        where = f"experiment.path[{k}]"
        if not isinstance(seg, dict):
            raise _err(source, where, f"expected a mapping {{translate: [dx, dy, dz], rotate: [rx, ry, rz], steps: K}}, got {quote(seg, 60)}")
        for key in seg:
            if key not in _SEGMENT_KEYS:
                raise _err(source, f"{where}.{key}", f"unknown key {quote(key)}; allowed: {', '.join(sorted(_SEGMENT_KEYS))}")
        steps = _integer(seg.get("steps"), source, f"{where}.steps", 1, MAX_POINTS, "path points on this segment")
        dp = _vector(seg.get("translate", [0, 0, 0]), 3, source, f"{where}.translate", "m, world frame")
        rv = np.radians(_vector(seg.get("rotate", [0, 0, 0]), 3, source, f"{where}.rotate", "rotation vector in deg, world frame"))
        if len(targets) + steps > MAX_POINTS:
            raise _err(source, f"{where}.steps", f"the path has more than {MAX_POINTS} points")
        if (len(targets) + steps) * max_iter > MAX_EXPERIMENT_STEPS:
            raise _err(
                source,
                f"{where}.steps",
                f"path points x max_iter is more than the limit of {MAX_EXPERIMENT_STEPS} Newton steps per method "
                f"({len(targets) + steps} points x {max_iter})",
            )
        for i in range(1, steps + 1):
            t = i / steps
            Ti = np.eye(4)
            Ti[:3, :3] = _rotvec_matrix(t * rv) @ T[:3, :3]
            Ti[:3, 3] = T[:3, 3] + t * dp
            targets.append(Ti)
        T = targets[-1]
    return np.array(targets)


def closed_loop(
    dh: DHTable,
    spec: ExperimentSpec,
    method: str,
    lambda0: float | None = None,
    targets: FloatArray | None = None,
    task: tuple[int, ...] | None = None,
) -> dict:
    """Drive the arm along the path with one method, on the tracking loop (:class:`rmms_cli.ik.tracking.Tracker`).

    Parameters
    ----------
    dh
        DH table (SI).
    spec
        The experiment.
    method
        ``"pinv"`` or ``"sr"``.
    lambda0
        Overrides the spec's λ0 (sr only); None -> spec.lambda0, else 0.1·eps.
    targets
        (K, 4, 4) path points instead of ``spec.targets``.
    task
        Task rows instead of ``spec.task``.

    Returns
    -------
    dict
        ``omega`` (K + 1,) ω of the scaled arm at the start and after every
        path point; ``omega_start``, ``omega_end``; ``max_dq`` the largest
        joint motion from one path point to the next (rad or m); ``lambda``
        (K + 1,) the largest λ per path point; ``max_lambda``; ``steps`` total
        Newton steps; ``q_end`` (N,); ``q`` (K + 1, N); ``position_error`` (m)
        and ``orientation_error`` (rad) at the end, over the task rows;
        ``converged_points`` path points reached within ε; ``points``.
    """
    from rmms_cli.ik import IKOptions
    from rmms_cli.ik.tracking import ANGLE_STEP_RANGE, STEP_RANGE, Tracker, TrackOptions, Waypoint

    targets = spec.targets if targets is None else targets
    rows_task = spec.task if task is None else task
    lam0 = lambda0 if lambda0 is not None else (spec.lambda0 if spec.lambda0 is not None else 0.1 * spec.eps)
    options = TrackOptions(
        ik=IKOptions(method=method, eps=spec.eps, max_iter=spec.max_iter, mu=spec.mu, lambda0=lam0, task="+".join(_ROW_NAMES[r] for r in rows_task), restarts=0),
        step=STEP_RANGE[1],
        angle_step=ANGLE_STEP_RANGE[1],  # one sub-step per path point: the path points are the control ticks
        null_space="none",
        follow_through=True,
    )
    waypoints = [Waypoint(fk(dh, spec.start))] + [Waypoint(T) for T in targets]
    # the numpy loop, the reference form: past the reach the Newton steps do not converge, and there the
    # compiled loop's last-bit differences grow from step to step (docs/experiments.md quotes these numbers)
    tracker = Tracker(dh, waypoints, spec.start, options, loop="numpy")
    rows = list(tracker.rows())
    assert len(rows) == targets.shape[0] + 1, "one row per path point"
    q = np.array([r.q for r in rows])
    rows_task_arr = np.asarray(rows_task, dtype=np.intp)
    err = pose_error(fk(dh, q[-1]), targets[-1], 1.0)
    pos = rows_task_arr[rows_task_arr < 3]
    rot = rows_task_arr[rows_task_arr >= 3]
    omegas = np.array([r.manipulability for r in rows])
    lams = np.array([r.lam for r in rows])
    return {
        "method": method,
        "lambda0": 0.0 if method == "pinv" else lam0,
        "omega": omegas,
        "omega_start": float(omegas[0]),
        "omega_end": float(omegas[-1]),
        "max_dq": max((r.max_joint_step for r in rows[1:]), default=0.0),
        "lambda": lams,
        "max_lambda": float(lams.max()),
        "steps": int(sum(r.iterations for r in rows[1:])),
        "converged_points": int(sum(r.converged for r in rows[1:])),
        "points": int(targets.shape[0]),
        "q_end": q[-1],
        "q": q,
        "position_error": float(np.linalg.norm(err[pos])),
        "orientation_error": float(np.linalg.norm(err[rot])),
    }


_ROW_NAMES = ("x", "y", "z", "roll", "pitch", "yaw")


def singularity_experiment(dh: DHTable, spec: ExperimentSpec, lambda0: float | None = None) -> dict[str, dict]:
    """Run :func:`closed_loop` with ``pinv`` and with ``sr`` on the spec's path: ``{"pinv": {...}, "sr": {...}}``."""
    return {"pinv": closed_loop(dh, spec, "pinv"), "sr": closed_loop(dh, spec, "sr", lambda0)}


def table1_runs(dh: DHTable, spec: ExperimentSpec, lambda0: float | None = None) -> list[dict]:
    """The Table 1 protocol: for every path length (``spec.fractions``) both methods toward the singular configuration.

    Returns
    -------
    list of dict
        ``{"fraction", "path_length" (m, tool point), "omega_target" (ω at the
        singular configuration), "methods": {"pinv": ..., "sr": ...}}``; for an
        explicit ``path`` one entry with ``fraction`` None.
    """
    if spec.toward is None:
        length = float(np.linalg.norm(spec.targets[-1][:3, 3] - fk(dh, spec.start)[:3, 3]))
        return [{"fraction": None, "path_length": length, "omega_target": None, "methods": singularity_experiment(dh, spec, lambda0)}]
    out = []
    for f in spec.fractions:
        targets = spec.path_to(dh, f)
        length = float(np.linalg.norm(targets[-1][:3, 3] - fk(dh, spec.start)[:3, 3]))
        methods = {"pinv": closed_loop(dh, spec, "pinv", targets=targets), "sr": closed_loop(dh, spec, "sr", lambda0, targets=targets)}
        out.append({"fraction": f, "path_length": length, "methods": methods})
    from rmms_cli.kinematics.jacobian import manipulability

    w = float(manipulability(dh, spec.toward, spec.task))
    for run in out:
        run["omega_target"] = w
    return out


def roundtrip_experiment(dh: DHTable, spec: ExperimentSpec, lambda0: float | None = None) -> dict:
    """Figures 6-7: from the start to the pose of ``roundtrip.via`` and back, straight lines of ``points`` points each.

    Returns
    -------
    dict
        ``{"task_name", "points", "via_position" (3,), "methods": {"pinv": ..., "sr": ...}}``
        with :func:`closed_loop` results (``omega_end`` is ω on return) plus
        ``omega_min`` (the smallest ω on the way) and ``omega_via`` (ω at the distant point).
    """
    from rmms_cli.spatial.interpolation import interpolate

    if spec.roundtrip is None:
        raise RmmsInputError("no 'experiment.roundtrip' section: add roundtrip: {via: [joint values], points: K} (see configs/experiment_planar_3dof.yaml)")
    rt = spec.roundtrip
    K = rt["points"]
    T0, T1 = fk(dh, spec.start), fk(dh, rt["via"])
    s = np.arange(1, K + 1) / K
    targets = np.concatenate([interpolate(T0, T1, s), interpolate(T1, T0, s)])
    methods = {
        "pinv": closed_loop(dh, spec, "pinv", targets=targets, task=rt["task"]),
        "sr": closed_loop(dh, spec, "sr", lambda0, targets=targets, task=rt["task"]),
    }
    for r in methods.values():
        r["omega_min"] = float(r["omega"].min())
        r["omega_via"] = float(r["omega"][K])
    return {"task_name": rt["task_name"], "points": 2 * K, "via_position": T1[:3, 3], "methods": methods}
