"""Evaluating candidates: the two kinds of work a search sends to its workers.

* :func:`canonical_chunk` — for a chunk of sequences, the canonical form of each
  (modular chain -> generated DH table -> :func:`rmms_cli.design.canonical.canonical_form`).
* :func:`score_chunk` — for a chunk of distinct arms, the distance bound, then the
  targets solved by rmms's IK with the method choice of ``rmms ik``
  (:func:`rmms_cli.arm.solve.closed_form_choice`: the closed form where the arm has one,
  else the batch Newton solver :func:`rmms_cli.ik.solve_batch`, the compiled backend
  when installed) in growing batches, every answer verified by the modular FK and the
  joint limits, stopping as soon as the arm can no longer enter the top K
  (:mod:`rmms_cli.design.bounds`).

Both are pure functions of their arguments (the problem, the chunk, the top-K
keys known when the chunk was handed out), so a chunk gives the same result on
any worker, in any process, however often it is run: this is what makes the
local and the distributed search give the same ranking, and a chunk lost with a
worker safe to run again.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rmms_cli.design.bounds import TopK, reachable_mask
from rmms_cli.design.canonical import FULL_TURN, canonical_form, line_key
from rmms_cli.design.objectives import bound_key, cannot_enter, sort_key
from rmms_cli.design.space import SearchProblem
from rmms_cli.errors import RmmsInputError
from rmms_cli.modular.assembly import ModularChain, modular_fk

#: Sizes of the successive batches of targets given to the IK: 1, 2, 4, ... up to MAX_BATCH, so that a
#: hopeless arm is dropped after its first unsolved target once the top K is full.
FIRST_BATCH = 1
MAX_BATCH = 256
#: Entries of the worker's cache of chain key -> canonical digest.
CACHE_ENTRIES = 200_000

#: Status of an evaluated arm.
SCORED = "scored"  # every target was tried
PRUNED = "pruned"  # stopped between batches of targets: it cannot enter the top K
REJECTED = "rejected"  # dropped before any IK: it cannot enter the top K

_CACHE: dict[tuple[float, bytes], tuple[bytes | None, str | None, np.ndarray | None]] = {}
#: The worker's cache of (line key, the masses each joint moves) -> the torque signature of :func:`_torque_signature`.
_SIGNATURES: dict[bytes, bytes] = {}


@dataclass
class CanonicalChunk:
    """Result of :func:`canonical_chunk`: one digest (or an error) per sequence, and timings."""

    digests: list[bytes | None]
    errors: list[str | None]
    dh_seconds: float = 0.0
    generated: int = 0  # DH tables generated (the rest came from the chain cache)


def _digest(problem: SearchProblem, code: Sequence[int]) -> tuple[bytes | None, str | None, bool]:
    """The canonical digest of a sequence (None and the message when it has no DH table), and whether a DH table
    was generated for it (False: the chain's line key was seen before)."""
    from rmms_cli.dh.generation import generate_dh

    assembly = problem.space.assembly(code, problem.base, problem.tool)
    chain = assembly.chain()
    key = (problem.length_unit, line_key(chain, problem.length_unit))
    hit = _CACHE.get(key)
    generated = hit is None
    if hit is None:
        try:
            form = canonical_form(generate_dh(chain), problem.length_unit)
            hit = (form.digest, None, form.offsets)
        except RmmsInputError as exc:
            hit = (None, exc.message, None)
        if len(_CACHE) >= CACHE_ENTRIES:
            _CACHE.clear()
        _CACHE[key] = hit
    digest, err, offsets = hit
    if digest is None or offsets is None or not _physics_matter(problem):
        return digest, err, generated
    from rmms_cli.design.torque import code_physics

    physics = code_physics(problem.space, code, problem.tool, problem.payload)  # the same geometry may weigh otherwise
    total = assembly.mass()
    weighed = key[1] + b"".join(np.ascontiguousarray(a).tobytes() for a in (physics.mass, physics.moment, physics.effort))
    weighed += repr(total).encode()
    signature = _SIGNATURES.get(weighed)
    if signature is None:
        signature = _torque_signature(problem, chain, physics, total, offsets)
        if len(_SIGNATURES) >= CACHE_ENTRIES:
            _SIGNATURES.clear()
        _SIGNATURES[weighed] = signature
    return digest + signature, None, generated


def _physics_matter(problem: SearchProblem) -> bool:
    """Whether the ranking depends on the masses: ``task.torque``, or the ``mass`` or ``torque`` objective."""
    return problem.torque or "mass" in problem.objective or "torque" in problem.objective


#: Configurations (in the canonical joint variables, rad or m) at which two arms' gravity torques are compared.
_SIGNATURE_CONFIGURATIONS = 3
#: Length of the physics part of a digest (:func:`_torque_signature`), bytes.
_PHYSICS_BYTES = 16


def _torque_signature(problem: SearchProblem, chain: ModularChain, physics: Any, total: float | None, offsets: np.ndarray) -> bytes:
    """What folds two sequences with one canonical DH form into one arm only when they also weigh the same.

    When the ranking depends on the masses (:func:`_physics_matter`), two sequences are one arm only when
    their gravity torques (the payload included) are one function of the canonical joint variables
    ``u = q + offsets`` (:attr:`rmms_cli.design.canonical.CanonicalArm.offsets`), their effort limits are
    equal joint by joint, and so are their total masses: an X5-1 and an X5-9 have one geometry but are two
    arms, and a twist that turns a module's CoM about its axis makes another arm. The torques are
    compared at :data:`_SIGNATURE_CONFIGURATIONS` fixed configurations u (a trigonometric polynomial in
    u that agrees there agrees everywhere, but for a coincidence of measure zero), rounded to 1e-9 of
    G × mass × the catalog's length.
    """
    import hashlib

    from rmms_cli.design.torque import G, gravity_load

    n = chain.n_joints
    u = np.random.default_rng(20261222 + n).uniform(-math.pi, math.pi, size=(_SIGNATURE_CONFIGURATIONS, n))
    u[:, chain.prismatic] *= problem.length_unit / math.pi
    tau = gravity_load(chain, physics, u - offsets[None, :])
    unit = 1e-9 * G * max(float(np.sum(physics.mass)), 1e-3) * problem.length_unit
    values = np.concatenate([np.round(tau.ravel() / unit), np.where(np.isfinite(physics.effort), physics.effort, -1.0),
                             np.array([-1.0 if total is None else round(total / 1e-9)])]) + 0.0  # -0.0 -> 0.0
    return hashlib.blake2b(values.astype(float).tobytes(), digest_size=_PHYSICS_BYTES).digest()


def canonical_chunk(problem: SearchProblem, codes: Sequence[Sequence[int]]) -> CanonicalChunk:
    """The canonical digest of every sequence of a chunk (None with a message when its DH table cannot be made)."""
    t0 = time.perf_counter()
    digests: list[bytes | None] = []
    errors: list[str | None] = []
    generated = 0
    for code in codes:
        d, err, new = _digest(problem, code)
        digests.append(d)
        errors.append(err)
        generated += new
    return CanonicalChunk(digests, errors, time.perf_counter() - t0, generated)


@dataclass
class ArmResult:
    """What the evaluation of one arm found.

    Attributes
    ----------
    index
        The id the coordinator gave the arm.
    code
        The sequence that was evaluated.
    status
        :data:`SCORED`, :data:`PRUNED` or :data:`REJECTED`.
    reach, manipulability, margin
        The IK objective values (scored arms; None otherwise).
    bound
        For pruned and rejected arms: the upper bounds of reach, manipulability and
        margin when the arm was dropped.
    solved
        Targets solved and verified.
    tried
        Targets given to the IK.
    excluded
        Targets the distance bound excluded (never given to the IK).
    failed_check
        IK answers marked converged that failed the FK or limit check (not counted as solved).
    ik
        ``"numeric"`` (Newton-Raphson) or ``"analytic"``.
    dh_seconds, ik_seconds
        Time spent generating the DH table and solving.
    torque
        The largest load ratio over the solved targets (the ``torque`` objective; None when the
        search checks no torque or nothing was solved).
    over_effort
        Targets lost to the effort limits: excluded by the torque bound before any IK, or met by
        the IK only at solutions beyond an effort limit (``task.torque``).
    torque_excluded
        Of them, the ones the torque bound excluded.
    torque_seconds
        Time spent on the torque checks (the bound, the link inertials, the torques at solutions).
    reason
        ``"torque"`` for an arm rejected because the torque bound excludes every target it could reach.
    """

    index: int
    code: tuple[int, ...]
    status: str
    reach: float | None = None
    manipulability: float | None = None
    margin: float | None = None
    bound: dict | None = None
    solved: int = 0
    tried: int = 0
    excluded: int = 0
    failed_check: int = 0
    ik: str = "numeric"
    dh_seconds: float = 0.0
    ik_seconds: float = 0.0
    torque: float | None = None
    over_effort: int = 0
    torque_excluded: int = 0
    torque_seconds: float = 0.0
    reason: str | None = None
    extra: dict = field(default_factory=dict)

    @property
    def why(self) -> str | None:
        """Why the arm fell short: ``"torque"`` (targets lost to the effort limits), ``"top-k"`` (dropped by the
        bar), or None."""
        if self.over_effort:
            return "torque"
        return "top-k" if self.status in (PRUNED, REJECTED) else None

    def values(self, structure: dict) -> dict:
        """Objective values (the structural ones from ``structure``)."""
        return {**structure, "reach": self.reach, "manipulability": self.manipulability, "margin": self.margin,
                "torque": self.torque}

    def key(self, problem: SearchProblem, structure: dict) -> tuple:
        """The arm's sort key: exact when scored, the bound it was dropped with otherwise."""
        if self.status == SCORED:
            return sort_key(self.values(structure), problem.objective)
        return bound_key({**structure, **(self.bound or {})}, problem.objective)


def position_tolerance(problem: SearchProblem, dh_scale: float) -> float:
    """Largest accepted error of one position row (m): twice the IK's ε on the scaled arm."""
    return 2.0 * _eps(problem) * dh_scale


def _eps(problem: SearchProblem) -> float:
    from rmms_cli.ik import DEFAULT_EPS

    return DEFAULT_EPS if problem.ik["eps"] is None else float(problem.ik["eps"])


def verify(chain: ModularChain, targets: np.ndarray, q: np.ndarray, rows: Sequence[int], pos_tol: float, rot_tol: float) -> np.ndarray:
    """Which IK answers are solutions: the independent modular FK meets every task row, and q is inside the limits.

    Parameters
    ----------
    chain
        The arm's modular chain (the ground truth).
    targets
        (B, 4, 4) target poses.
    q
        (B, N) joint values.
    rows
        Task rows (0-2 position in m, 3-5 rotation about world x, y, z in rad).
    pos_tol, rot_tol
        Largest error of one position row (m) and one rotation row (rad).

    Returns
    -------
    (B,) bool
    """
    from rmms_cli.ik import LIMIT_TOL, rotation_log

    T = modular_fk(chain, q)
    err = np.concatenate(
        [targets[:, :3, 3] - T[:, :3, 3], rotation_log(targets[:, :3, :3] @ np.swapaxes(T[:, :3, :3], -1, -2))], axis=1
    )
    tol = np.array([pos_tol] * 3 + [rot_tol] * 3)
    rows = list(rows)
    ok = np.all(np.abs(err[:, rows]) <= tol[rows], axis=1)
    lo, hi = chain.limits[:, 0], chain.limits[:, 1]
    inside = np.all((q >= lo - LIMIT_TOL) & (q <= hi + LIMIT_TOL), axis=1)
    return ok & inside & np.all(np.isfinite(q), axis=1)


def joint_margin(chain: ModularChain, q: np.ndarray) -> np.ndarray:
    """Smallest normalized distance to a limit, ``min_j min(q − lo, hi − q) / ((hi − lo) / 2)``: (B, N) -> (B,) in [0, 1].

    Revolute joints whose range is a full turn or more (or unlimited) do not count; 1 when no joint counts.
    """
    lo, hi = chain.limits[:, 0], chain.limits[:, 1]
    width = hi - lo
    counts = np.isfinite(width) & (chain.prismatic | (width < FULL_TURN))
    if not np.any(counts):
        return np.ones(q.shape[0])
    half = 0.5 * width[counts]
    m = np.minimum(q[:, counts] - lo[counts], hi[counts] - q[:, counts]) / half
    return np.clip(np.min(m, axis=1), 0.0, 1.0)


def score_arm(problem: SearchProblem, index: int, code: Sequence[int], top: TopK | None) -> ArmResult:
    """Evaluate one arm against the targets (see the module docstring).

    ``top`` holds the best sort keys known; None disables the bounds that depend
    on other arms (the distance and torque bounds still keep hopeless targets from
    the IK).
    """
    from rmms_cli.arm.solve import closed_form_choice
    from rmms_cli.dh.generation import generate_dh

    t0 = time.perf_counter()
    assembly = problem.space.assembly(code, problem.base, problem.tool)
    chain = assembly.chain()
    dh = generate_dh(chain, problem.name)
    t1 = time.perf_counter()
    structure = problem.space.structure(code)
    rows = _task_rows(problem.task)
    n_targets = problem.targets.shape[0]
    pos_tol = position_tolerance(problem, dh.length_scale())
    rot_tol = 2.0 * _eps(problem)
    mask = reachable_mask(chain, problem.targets, rows, slack=2.0 * pos_tol)
    result = ArmResult(index=index, code=tuple(code), status=SCORED, excluded=int(n_targets - np.sum(mask)), dh_seconds=t1 - t0)
    physics = None
    if problem.torque or "torque" in problem.objective:
        from rmms_cli.design.torque import code_physics

        physics = code_physics(problem.space, code, problem.tool, problem.payload)
    if problem.torque:
        held = _torque_mask(assembly, chain, problem, rows, 2.0 * pos_tol, physics, rot_tol)
        result.torque_excluded = result.over_effort = int(np.sum(mask & ~held))
        if result.torque_excluded and not np.any(mask & held):  # it can hold no target it reaches: it could never pass
            result.status, result.reason = REJECTED, "torque"
            result.bound = {"reach": 0.0, "manipulability": 0.0, "margin": 0.0, "torque": math.inf}
            result.torque_seconds = time.perf_counter() - t1
            return result
        mask &= held
    result.torque_seconds = time.perf_counter() - t1
    candidates = np.flatnonzero(mask)
    kth = top.kth() if top is not None else None

    def upper(solved: int, remaining: int, omegas: list[float], margins: list[float], ratios: list[float]) -> dict:
        return {
            "reach": (solved + remaining) / n_targets,
            "manipulability": min(omegas) if omegas else math.inf,
            "margin": min(margins) if margins else 1.0,
            "torque": max(ratios) if ratios else 0.0,
        }

    ub = upper(0, candidates.size, [], [], [])
    if cannot_enter(bound_key(_known(structure, ub), problem.objective), kth):
        result.status, result.bound = REJECTED, ub
        return result

    options = problem.ik_options()
    # the method choice of rmms ik: the closed form where the arm has one (a full-pose task), else numeric
    _, analytic = closed_form_choice(dh, "auto" if problem.ik.get("analytic", True) else options.method, problem.task)
    if analytic is not None:
        result.ik = "analytic"
    solver = _Solver(problem, dh, chain, analytic, options, rows, pos_tol, rot_tol, physics, code)
    omegas: list[float] = []
    margins: list[float] = []
    ratios: list[float] = []
    solved = 0
    done = 0
    size = FIRST_BATCH
    while done < candidates.size:
        idx = candidates[done : done + size]
        done += idx.size
        q, ok, omega, ratio = solver.solve(problem.targets[idx], result)
        solved += int(np.sum(ok))
        if np.any(ok):
            omegas.extend(float(w) for w in omega[ok])
            margins.extend(joint_margin(chain, q[ok]).tolist())
            if ratio is not None:
                ratios.extend(float(r) for r in ratio[ok])
        result.tried = done
        size = min(2 * size, MAX_BATCH)
        if done < candidates.size:
            ub = upper(solved, candidates.size - done, omegas, margins, ratios)
            if cannot_enter(bound_key(_known(structure, ub), problem.objective), kth):
                result.status, result.bound = PRUNED, ub
                break
    result.solved = solved
    result.ik_seconds = time.perf_counter() - t1 - result.torque_seconds
    if result.status == SCORED:
        result.reach = solved / n_targets
        result.manipulability = min(omegas) if omegas else 0.0
        result.margin = min(margins) if margins else 0.0
        result.torque = max(ratios) if ratios else None
    return result


def _known(structure: dict[str, float | None], upper: dict[str, float]) -> dict[str, float]:
    """The values :func:`bound_key` reads: the structural ones (every key of the objective is known: the reader checks
    that ``mass`` has every module's mass) and the bounds of the IK keys."""
    return {**{k: v for k, v in structure.items() if v is not None}, **upper}


def _torque_mask(assembly: Any, chain: ModularChain, problem: SearchProblem, rows: Sequence[int], slack: float, physics: Any,
                 rot_slack: float) -> np.ndarray:
    """Which targets the torque bound does not exclude (:func:`rmms_cli.design.torque.torque_bound`): (T,) bool."""
    from rmms_cli.design.torque import LOAD_TOL, torque_bound

    held = np.ones(problem.targets.shape[0], dtype=bool)
    joints = assembly.joints
    for j, tau in torque_bound(assembly, chain, problem.payload, problem.targets, rows, slack, physics, rot_slack):
        effort = joints[j].effort
        if effort is not None:
            held &= tau <= float(effort) * (1.0 + LOAD_TOL)
    return held


#: With ``task.torque``: further numeric solves (from random starts) of a target met only beyond an effort limit.
TORQUE_RETRIES = 3


class _Solver:
    """The IK of one arm, batch by batch: solve, verify by the modular FK and the limits, and with
    ``task.torque`` keep only solutions within the effort limits (another closed-form branch, or another
    numeric solve from a random start, for a target met only beyond them)."""

    def __init__(self, problem: SearchProblem, dh: Any, chain: ModularChain, analytic: Any, options: Any, rows: Sequence[int],
                 pos_tol: float, rot_tol: float, physics: Any, code: Sequence[int]):
        self.problem, self.dh, self.chain, self.analytic, self.options = problem, dh, chain, analytic, options
        self.rows, self.pos_tol, self.rot_tol, self.physics, self.code = rows, pos_tol, rot_tol, physics, tuple(code)

    def _ratio(self, q: np.ndarray, ok: np.ndarray) -> np.ndarray:
        from rmms_cli.design.torque import load_ratio

        ratio = np.full(q.shape[0], np.inf)
        if np.any(ok):
            ratio[ok] = load_ratio(self.chain, self.physics, q[ok])
        return ratio

    def solve(self, targets: np.ndarray, result: ArmResult) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
        """(q, ok, omega, ratio) of a batch of targets; ``ratio`` None when no torque is computed."""
        from rmms_cli.arm.solve import nearest_solutions
        from rmms_cli.design.torque import within
        from rmms_cli.ik import solve_batch

        dh = self.dh
        if self.analytic is not None:  # the targets were screened when the file was read: not again
            sol = self.analytic.solve(targets, screened=True)
            q, converged, omega = nearest_solutions(dh, sol)
        else:
            answers = solve_batch(dh, targets, options=self.options, screened=True)
            q, converged, omega = _numeric(answers, dh.n_joints)
        ok = verify(self.chain, targets, q, self.rows, self.pos_tol, self.rot_tol) & converged
        result.failed_check += int(np.sum(converged & ~ok))
        if self.physics is None:
            return q, ok, omega, None
        ratio = self._ratio(q, ok)
        if not self.problem.torque:
            return q, ok, omega, ratio
        over = ok & ~within(ratio)
        if np.any(over):
            if self.analytic is not None:
                self._other_branches(sol, targets, over, q, omega, ratio)
            else:
                self._other_starts(targets, over, q, omega, ratio)
        held = ok & within(ratio)
        result.over_effort += int(np.sum(ok & ~held))
        return q, held, omega, ratio

    def _other_branches(self, sol: Any, targets: np.ndarray, over: np.ndarray, q: np.ndarray, omega: np.ndarray,
                        ratio: np.ndarray) -> None:
        """For each target over the limits, the closed-form solution inside the limits with the lowest load (in place)."""
        from rmms_cli.kinematics.jacobian import manipulability

        for b in np.flatnonzero(over):
            lo, hi = int(sol.offsets[b]), int(sol.offsets[b + 1])
            Q = np.asarray(sol.q[lo:hi], dtype=float)
            good = verify(self.chain, np.broadcast_to(targets[b], (Q.shape[0], 4, 4)), Q, self.rows, self.pos_tol, self.rot_tol)
            if not np.any(good):
                continue
            r = self._ratio(Q, good)
            k = int(np.argmin(r))
            if r[k] < ratio[b]:
                q[b], ratio[b], omega[b] = Q[k], r[k], float(manipulability(self.dh, Q[k]))

    def _other_starts(self, targets: np.ndarray, over: np.ndarray, q: np.ndarray, omega: np.ndarray, ratio: np.ndarray) -> None:
        """Solve the targets over the limits again from random starts (seeded by the search's seed and the sequence),
        keeping a verified solution within the limits (in place)."""
        import dataclasses

        from rmms_cli.design.torque import within
        from rmms_cli.ik import solve_batch

        rng = np.random.default_rng([self.problem.seed, *self.code])
        lo, hi = self.chain.limits[:, 0], self.chain.limits[:, 1]
        lo = np.where(np.isfinite(lo), lo, -math.pi)
        hi = np.where(np.isfinite(hi), hi, math.pi)
        todo = np.flatnonzero(over)
        for attempt in range(TORQUE_RETRIES):
            if todo.size == 0:
                return
            start = rng.uniform(lo, hi, size=(todo.size, lo.size))
            options = dataclasses.replace(self.options, seed=self.options.seed + 7919 * (attempt + 1))
            answers = solve_batch(self.dh, targets[todo], start, options=options, screened=True)
            q2, conv2, omega2 = _numeric(answers, self.dh.n_joints)
            ok2 = verify(self.chain, targets[todo], q2, self.rows, self.pos_tol, self.rot_tol) & conv2
            r2 = self._ratio(q2, ok2)
            better = ok2 & within(r2)
            for t, b in enumerate(todo):
                if better[t]:
                    q[b], omega[b], ratio[b] = q2[t], omega2[t], r2[t]
            todo = todo[~better]


def _numeric(answers: Sequence[Any], n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    q = np.array([a.q for a in answers], dtype=float).reshape(len(answers), n)
    converged = np.array([a.converged for a in answers], dtype=bool)
    omega = np.array([a.manipulability for a in answers], dtype=float)
    return q, converged, omega


def _task_rows(task: str) -> list[int]:
    from rmms_cli.kinematics.jacobian import parse_task

    return list(parse_task(task))


def score_chunk(problem: SearchProblem, items: Sequence[tuple[int, Sequence[int]]], top_keys: Sequence[tuple], k: int, prune: bool = True) -> list[ArmResult]:
    """Evaluate a chunk of arms in order; each scored arm raises the bar for the next ones of the chunk.

    Parameters
    ----------
    problem
        The search.
    items
        ``(index, code)`` of every arm of the chunk.
    top_keys
        The best sort keys known when the chunk was handed out (at most ``k``).
    k
        The number of arms ranked (K of the top K).
    prune
        False: score every arm fully (for tests and measurements; the ranking is the same).
    """
    top = TopK(k, top_keys) if prune else None
    out = []
    for index, code in items:
        res = score_arm(problem, index, code, top)
        if top is not None and res.status == SCORED:
            top.add(res.key(problem, problem.space.structure(code)))
        out.append(res)
    return out
