"""The validity checks of IK solutions: a solution must pass every one (effort limits, collision).

A converged IK solution may still be unusable: over a joint's effort limit with a payload
(:class:`EffortCheck`, issue 22) or in collision with the arm itself, the floor or an obstacle
(:class:`rmms_cli.arm.collision.CollisionCheck`, issue 25). :class:`SolutionChecks` holds the checks
of one solve and judges a batch of configurations at once (:meth:`SolutionChecks.verdict`); the
solvers treat a solution that fails any of them as not valid and go on with their other restarts
(:func:`with_checks`, numeric) or branches (:func:`rmms_cli.arm.solve.analytic_with_checks`, closed
form). When every solution a target reached fails, the result is the least bad of them (collision-free
before colliding, then the shallowest overlap, then the least loaded), not converged, with a message saying why (which pair collides,
or which joints are over their limits).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from rmms_cli.typing import BoolArray, FloatArray

if TYPE_CHECKING:
    from rmms_cli.arm.collision import CollisionCheck
    from rmms_cli.arm.model import Arm


class EffortCheck:
    """The torques of IK solutions against the joints' effort limits: the arm holding a payload (issue 22).

    A solution is *within effort* when every joint's |τ| is at most its effort limit (a joint without a
    limit always is), τ being the gravity torque of :meth:`rmms_cli.arm.Arm.torque` with the payload.

    Parameters
    ----------
    arm
        The arm; every module after the first joint needs a mass.
    payload
        As for :meth:`rmms_cli.arm.Arm.torque`: a mass in kg at the tool point, ``(mass, com)`` with the
        CoM (3,) m in the tool frame, or an :class:`~rmms_cli.dynamics.inertial.Inertial`.
    gravity
        (3,) m/s² in the world frame.

    Raises
    ------
    RmmsInputError
        A module without a mass (naming it), a payload or gravity that is not one.
    """

    def __init__(self, arm: Arm, payload: Any = 0.0, gravity: Any = (0.0, 0.0, -9.81)):
        arm.torque(np.zeros(arm.n), payload=payload, gravity=gravity)  # every input checked once, here
        self.arm = arm
        self.payload = payload
        self.gravity = np.asarray(gravity, dtype=float)

    def torques(self, Q: FloatArray) -> tuple[FloatArray, FloatArray, np.ndarray]:
        """τ (B, N) N·m or N, load (B, N) (NaN: no limit) and within effort (B,) at the configurations Q (B, N)."""
        tau = self.arm.torque(Q, payload=self.payload, gravity=self.gravity)
        return tau, self.arm.load(tau), np.atleast_1d(self.arm.within_effort(tau))


def peak(load: FloatArray) -> FloatArray:
    """The largest load of each row (B, N) -> (B,), a joint without a limit counting as 0."""
    return np.max(np.where(np.isnan(load), 0.0, load), axis=-1, initial=0.0)


#: The start of the message of a target reached only over an effort limit (:func:`over_effort_message`).
OVER_EFFORT = "the target is reached only over an effort limit"
#: The start of the message of a target reached only in collision (:meth:`SolutionChecks.failure`).
IN_COLLISION = "the target is reached only in collision"
#: The largest |height| of the floor, m (as for `rmms plot --floor`).
MAX_FLOOR = 100.0


def over_effort_message(arm: Arm, load: FloatArray, reached: int, noun: str, where: str = "", every: str = "every one over") -> str:
    """Why a reached target is not converged: ``reached`` of ``noun`` (an s added for several) ``where`` reach it, every one over a limit; ``load`` (N,)
    is the least loaded one's (|τ| / effort, NaN for no limit), e.g. ``... the least loaded needs 146 % of joint 2 (elbow))``."""
    over = [k for k in range(arm.n) if load[k] > 1.0]
    needs = ", ".join(f"{100.0 * load[k]:.1f} % of joint {k + 1} ({arm.joint_names[k]})" for k in over)
    return (f"{OVER_EFFORT} ({reached} {noun}{'s' if reached != 1 else ''}{where}, {every}; "
            f"the least loaded needs {needs})")


@dataclass
class Verdict:
    """The checks' answers at B configurations (see :meth:`SolutionChecks.verdict`).

    Attributes
    ----------
    ok
        (B,) bool: passes every check.
    tau, load
        (B, N) torques (N·m or N) and |τ| / effort limit (NaN: no limit) with an effort check, else None.
    free
        (B,) bool: collision-free, with a collision check, else None.
    depth
        (B,) m: how deep the deepest overlap of a colliding row is (0 where free), with a collision check, else None.
    pair
        (B,) the pair of that overlap (``""`` where free), with a collision check, else None.
    """

    ok: BoolArray
    tau: FloatArray | None = None
    load: FloatArray | None = None
    free: BoolArray | None = None
    depth: FloatArray | None = None
    pair: list[str] | None = None

    def rank(self, i: int) -> tuple[bool, float, float]:
        """How bad row i is, for choosing among failing solutions (smaller is better): colliding, then how deep, then
        the peak load."""
        collides = self.free is not None and not bool(self.free[i])
        depth = 0.0 if self.depth is None else float(self.depth[i])
        return collides, depth, (0.0 if self.load is None else float(peak(self.load[i:i + 1])[0]))

    def annotate(self, result: Any, i: int) -> Any:
        """Set row i's answers on an IKResult (``tau``, ``load``, ``collision_free``); returns it."""
        if self.tau is not None and self.load is not None:
            result.tau, result.load = self.tau[i], self.load[i]
        if self.free is not None:
            result.collision_free = bool(self.free[i])
        return result

    def overlap(self, i: int) -> tuple[float, str] | None:
        """Row i's deepest overlap (m) and its pair, with a collision check, else None."""
        return None if self.depth is None or self.pair is None else (float(self.depth[i]), self.pair[i])

    def row_keys(self, i: int) -> dict:
        """Row i's keys in an ``--all`` solution: ``tau``, ``load``, ``within_effort``, ``collision_free``."""
        out: dict = {}
        if self.tau is not None and self.load is not None:
            out["tau"] = [float(v) + 0.0 for v in self.tau[i]]
            out["load"] = [float(v) + 0.0 if np.isfinite(v) else None for v in self.load[i]]
            out["within_effort"] = not bool(np.any(self.load[i] > 1.0))
        if self.free is not None:
            out["collision_free"] = bool(self.free[i])
        return out


class SolutionChecks:
    """Every validity check of one solve: a solution is valid when it passes each of them.

    Parameters
    ----------
    effort
        The payload check, or None.
    collision
        The collision check (self-collision, floor, obstacles), or None.
    """

    def __init__(self, effort: EffortCheck | None = None, collision: CollisionCheck | None = None):
        self.effort = effort
        self.collision = collision

    @property
    def words(self) -> str:
        """What a valid solution is, in words (``"within effort"``, ``"collision-free"``, or both)."""
        parts = [w for w, c in (("collision-free", self.collision), ("within effort", self.effort)) if c is not None]
        return " and ".join(parts)

    def verdict(self, Q: FloatArray) -> Verdict:
        """The checks at the configurations Q (B, N) (rad / m)."""
        Q = np.atleast_2d(np.asarray(Q, dtype=float))
        v = Verdict(ok=np.ones(Q.shape[0], dtype=bool))
        if self.effort is not None:
            v.tau, v.load, within = self.effort.torques(Q)
            v.ok &= within
        if self.collision is not None:
            v.free = ~self.collision.collides(Q)
            v.ok &= v.free
            v.depth = np.zeros(Q.shape[0])
            hit = np.flatnonzero(~v.free)
            if not hasattr(self.collision, "bodies"):  # a check with only collides(Q) and closest(q): the pair comes later
                return v
            v.pair = [""] * Q.shape[0]
            if hit.size:  # the exact smallest distance of the colliding rows only, and its pair
                from rmms_cli.collision.checks import min_distance

                d, which = min_distance(self.collision.bodies, Q[hit], self.collision.obstacles)
                labels = self.collision.bodies.labels(len(self.collision.obstacles))
                v.depth[hit] = np.maximum(-np.atleast_1d(d), 0.0)
                for k, w in zip(hit, np.atleast_1d(which)):
                    v.pair[k] = labels[int(w)] if w >= 0 else ""
        return v

    def failure(self, arm: Arm, result: Any, reached: int, noun: str, where: str = "",
                overlap: tuple[float, str] | None = None) -> str:
        """The message of a target whose ``reached`` solutions (``noun``, ``where``) all fail; ``result`` is the least bad.

        With it in collision: ``the target is reached only in collision (3 solutions inside the joint limits,
        every one collides; the shallowest of them: link_300 (module 3) capsule 0 and the floor, 12.0 mm deep)``;
        collision-free but over a limit: :func:`over_effort_message`. ``overlap``: the result's
        (depth m, pair) when known (:meth:`Verdict.overlap`), else computed here.
        """
        plural = "s" if reached != 1 else ""
        if result.collision_free is False and self.collision is not None:
            if overlap is not None:
                depth, pair = overlap
            else:
                d, pair = self.collision.closest(result.q)
                depth = max(-d, 0.0)
            every = "every one collides" if self.effort is None else "every one collides or is over an effort limit"
            every = "it collides" if reached == 1 and self.effort is None else every
            return (f"{IN_COLLISION} ({reached} {noun}{plural}{where}, {every}; the shallowest of them: {pair}, "
                    f"{1000.0 * depth:.1f} mm deep)")
        every = "every one over" if self.collision is None else "every one over an effort limit or colliding"
        return over_effort_message(arm, result.load, reached, noun, where, every)


def as_checks(check: Any) -> SolutionChecks | None:
    """A :class:`SolutionChecks` of an EffortCheck, a CollisionCheck, a SolutionChecks or None (None)."""
    from rmms_cli.arm.collision import CollisionCheck

    if check is None or isinstance(check, SolutionChecks):
        return check
    if isinstance(check, CollisionCheck):
        return SolutionChecks(collision=check)
    return SolutionChecks(effort=check)


def solution_checks(arm: Arm, payload: Any = None, gravity: Any = (0.0, 0.0, -9.81), collision: bool = False,
                    obstacles: Any = None, floor: float | None = 0.0) -> SolutionChecks | None:
    """The checks of :meth:`rmms_cli.arm.Arm.ik`'s arguments: effort with a payload, collision with ``collision``
    or ``obstacles`` (the floor at height ``floor`` m, None: none); None when there is no check.

    Raises
    ------
    RmmsInputError
        A payload, gravity or floor height that is not one, a module without a mass (with a payload).
    """
    import math

    from rmms_cli.errors import RmmsInputError

    effort = None if payload is None else EffortCheck(arm, payload, gravity)
    hits = None
    if collision or obstacles is not None:
        from rmms_cli.arm.collision import CollisionCheck

        if floor is not None and not (isinstance(floor, (int, float)) and math.isfinite(floor) and abs(floor) <= MAX_FLOOR):
            raise RmmsInputError(f"expected a height in m from {-MAX_FLOOR:g} to {MAX_FLOOR:g}, or None, got {floor!r}", source="floor")
        hits = CollisionCheck(arm, () if obstacles is None else tuple(obstacles), None if floor is None else float(floor))
    return None if effort is None and hits is None else SolutionChecks(effort, hits)


def with_checks(arm: Arm, world_T_targets: FloatArray, q0: Any, options: Any, results: list, check: Any,
                backend: str = "auto") -> list:
    """Numeric IK results with the validity checks: a converged solution that fails one does not count.

    For each such target the solver goes on with its next restarts (the same seeded starts that
    :func:`rmms_cli.ik.solve` would have tried next, one attempt each, the pending targets of a batch
    together) until an attempt converges and passes every check or the restarts run out. Every result
    gets the checks' answers (``tau`` and ``load``, ``collision_free``) at its q (the best attempt's when
    not converged).

    Parameters
    ----------
    arm
        The arm.
    world_T_targets
        (B, 4, 4) the targets (m), screened already (rigid).
    q0
        Unused (the first attempt was the solver's); kept for the symmetry with the solve functions.
    options
        The :class:`~rmms_cli.ik.IKOptions` of the solve (its ``restarts`` and ``seed``).
    results
        The B :class:`~rmms_cli.ik.IKResult` of ``solve``/``solve_batch`` with these options.
    check
        A :class:`SolutionChecks` (or one :class:`EffortCheck` / :class:`~rmms_cli.arm.collision.CollisionCheck`).
    backend
        The IK backend of the further attempts.

    Returns
    -------
    list of IKResult
        Converged only where valid; a target whose every converged attempt fails a check is not
        converged, with the least bad attempt (:meth:`Verdict.rank`) and a message that says why.
    """
    import dataclasses

    from rmms_cli.ik import DEFAULT_SEED, solve_batch
    from rmms_cli.ik.steps import limits, restart_starts

    del q0
    checks = as_checks(check)
    out = list(results)
    if not out or checks is None:
        return out
    verdict = checks.verdict(np.array([r.q for r in out], dtype=float))
    best: dict[int, tuple[Any, tuple, Any]] = {}
    reached: dict[int, int] = {}
    for b, r in enumerate(out):
        verdict.annotate(r, b)
        if r.converged and not verdict.ok[b]:
            best[b], reached[b] = (r, verdict.rank(b), verdict.overlap(b)), 1
    attempt = {b: out[b].restarts_used + 1 for b in best}
    single = dataclasses.replace(options, restarts=0, trace=False)
    seed = DEFAULT_SEED if options.seed is None else int(options.seed)
    pending = [b for b in best if attempt[b] <= options.restarts]
    while pending:
        raw = restart_starts(arm.dh.limits, np.array([attempt[b] for b in pending]), seed)
        starts = limits(raw, arm.dh.limits, arm.dh.prismatic)  # as the solver brings its restarts inside the limits
        tries = solve_batch(arm.dh, world_T_targets[pending], starts, single, backend=backend, screened=True)
        hit = [k for k, t in enumerate(tries) if t.converged]
        done = set()
        if hit:
            v = checks.verdict(np.array([tries[k].q for k in hit], dtype=float))
            for i, k in enumerate(hit):
                b, t = pending[k], v.annotate(tries[k], i)
                t.restarts_used = attempt[b]
                if v.ok[i]:
                    out[b] = t
                    done.add(b)
                else:
                    reached[b] += 1
                    if v.rank(i) < best[b][1]:
                        best[b] = (t, v.rank(i), v.overlap(i))
        for b in pending:
            attempt[b] += 1
        pending = [b for b in pending if b not in done and attempt[b] <= options.restarts]
        for b in done:
            del best[b]
    for b, (r, _, overlap) in best.items():
        r.converged = False
        r.message = checks.failure(arm, r, reached[b], "converged attempt", overlap=overlap)
        out[b] = r
    return out
