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
from dataclasses import dataclass, field
from typing import Sequence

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

_CACHE: dict[tuple[float, bytes], tuple[bytes | None, str | None]] = {}


@dataclass
class CanonicalChunk:
    """Result of :func:`canonical_chunk`: one digest (or an error) per sequence, and timings."""

    digests: list[bytes | None]
    errors: list[str | None]
    dh_seconds: float = 0.0
    generated: int = 0  # DH tables generated (the rest came from the chain cache)


def _digest(problem: SearchProblem, code: Sequence[int]) -> tuple[bytes | None, str | None, bool]:
    from rmms_cli.dh.generation import generate_dh

    chain = problem.space.assembly(code, problem.base, problem.tool).chain()
    key = (problem.length_unit, line_key(chain, problem.length_unit))
    hit = _CACHE.get(key)
    if hit is not None:
        return hit[0], hit[1], False
    try:
        out = (canonical_form(generate_dh(chain), problem.length_unit).digest, None)
    except RmmsInputError as exc:
        out = (None, exc.message)
    if len(_CACHE) >= CACHE_ENTRIES:
        _CACHE.clear()
    _CACHE[key] = out
    return out[0], out[1], True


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
    extra: dict = field(default_factory=dict)

    def values(self, structure: dict) -> dict:
        """Objective values (the structural ones from ``structure``)."""
        return {**structure, "reach": self.reach, "manipulability": self.manipulability, "margin": self.margin}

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
    on other arms (the distance bound still keeps hopeless targets from the IK).
    """
    from rmms_cli.arm.solve import closed_form_choice, nearest_solutions
    from rmms_cli.dh.generation import generate_dh
    from rmms_cli.ik import solve_batch

    t0 = time.perf_counter()
    chain = problem.space.assembly(code, problem.base, problem.tool).chain()
    dh = generate_dh(chain, problem.name)
    t1 = time.perf_counter()
    structure = problem.space.structure(code)
    rows = _task_rows(problem.task)
    n_targets = problem.targets.shape[0]
    pos_tol = position_tolerance(problem, dh.length_scale())
    rot_tol = 2.0 * _eps(problem)
    mask = reachable_mask(chain, problem.targets, rows, slack=2.0 * pos_tol)
    candidates = np.flatnonzero(mask)
    result = ArmResult(index=index, code=tuple(code), status=SCORED, excluded=int(n_targets - candidates.size), dh_seconds=t1 - t0)
    kth = top.kth() if top is not None else None

    def upper(solved: int, remaining: int, omegas: list[float], margins: list[float]) -> dict:
        return {
            "reach": (solved + remaining) / n_targets,
            "manipulability": min(omegas) if omegas else math.inf,
            "margin": min(margins) if margins else 1.0,
        }

    ub = upper(0, candidates.size, [], [])
    if cannot_enter(bound_key({**structure, **ub}, problem.objective), kth):
        result.status, result.bound = REJECTED, ub
        return result

    options = problem.ik_options()
    # the method choice of rmms ik: the closed form where the arm has one (a full-pose task), else numeric
    _, analytic = closed_form_choice(dh, "auto" if problem.ik.get("analytic", True) else options.method, problem.task)
    if analytic is not None:
        result.ik = "analytic"
    omegas: list[float] = []
    margins: list[float] = []
    solved = 0
    done = 0
    size = FIRST_BATCH
    while done < candidates.size:
        idx = candidates[done : done + size]
        done += idx.size
        targets = problem.targets[idx]
        if analytic is not None:  # the targets were screened when the file was read: not again
            q, converged, omega = nearest_solutions(dh, analytic.solve(targets, screened=True))
        else:
            answers = solve_batch(dh, targets, options=options, screened=True)
            q = np.array([a.q for a in answers], dtype=float).reshape(len(answers), dh.n_joints)
            converged = np.array([a.converged for a in answers], dtype=bool)
            omega = np.array([a.manipulability for a in answers], dtype=float)
        ok = verify(chain, targets, q, rows, pos_tol, rot_tol) & converged
        result.failed_check += int(np.sum(converged & ~ok))
        solved += int(np.sum(ok))
        if np.any(ok):
            omegas.extend(float(w) for w in omega[ok])
            margins.extend(joint_margin(chain, q[ok]).tolist())
        result.tried = done
        size = min(2 * size, MAX_BATCH)
        if done < candidates.size:
            ub = upper(solved, candidates.size - done, omegas, margins)
            if cannot_enter(bound_key({**structure, **ub}, problem.objective), kth):
                result.status, result.bound = PRUNED, ub
                break
    result.solved = solved
    result.ik_seconds = time.perf_counter() - t1
    if result.status == SCORED:
        result.reach = solved / n_targets
        result.manipulability = min(omegas) if omegas else 0.0
        result.margin = min(margins) if margins else 0.0
    return result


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
