"""The coordinator of ``rmms search``: deduplication, bounds, chunks, ranking.

A search runs in two kinds of steps, both as chunks on an executor
(:mod:`rmms_cli.design.executors`):

1. **canonical forms** of sequences (:func:`rmms_cli.design.scoring.canonical_chunk`);
   the coordinator folds sequences with one digest into one arm, kept with its
   first sequence in the enumeration order (the shortest), and counts the
   duplicates;
2. **evaluation** of the distinct arms (:func:`rmms_cli.design.scoring.score_chunk`),
   each chunk handed out with the K best sort keys known at that point, so that
   arms that cannot enter the top K are dropped early.

Which arms are evaluated is decided by the strategy (:mod:`rmms_cli.design.strategies`):
every one (exhaustive) or the ones a seeded evolutionary search proposes.

Reproducibility. A chunk's result depends only on its arguments. The bar a
chunk gets is a fixed function of its position: in the exhaustive search, chunk
i gets the top K over chunks 0 .. i − W (W = :func:`window` chunks may be in
flight at once); in the evolutionary search, every chunk of generation g gets
the top K of generations 0 .. g − 2 (generation g − 1 may still be out: the
generations overlap by one). Results are taken into account (and
written) in chunk order. So the ranking, the statistics and the output file are
the same whatever the executor, the number of workers (up to 8, the fixed
window) and the order in which chunks finish. Dropping is safe: an arm is
dropped only when the best key it could still get is strictly worse than a
K-th best key that already exists, and the K-th best only improves, so the top
K is the one a search without bounds finds (tested).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

from rmms_cli.design import strategies
from rmms_cli.design.bounds import TopK
from rmms_cli.design.scoring import PRUNED, REJECTED, SCORED, ArmResult, canonical_chunk, score_chunk
from rmms_cli.design.space import SearchProblem, order_key
from rmms_cli.design.strategies import DEFAULT_BUDGET, DEFAULT_MAX_CANDIDATES, DEFAULT_STALL

#: Sequences per canonical-form chunk, and arms per evaluation chunk (fixed: results must not depend on the workers).
CANONICAL_CHUNK = 256
SCORE_CHUNK = 16
#: Chunks in flight at most: max(MIN_WINDOW, 2 x workers).
MIN_WINDOW = 16


def window(workers: int) -> int:
    return max(MIN_WINDOW, 2 * int(workers))


def score_chunks(arms: Sequence, fixed_bar: bool) -> list[list]:
    """Evaluation chunks: 16 arms each; with a moving bar the first ones are small (1, 2, 4, 8 arms, four of each).

    A chunk gets the top K of the chunks a window before it, so the first window of
    chunks is evaluated before any bar exists; small first chunks keep that short.
    """
    sizes: list[int] = [] if fixed_bar else [1] * 4 + [2] * 4 + [4] * 4 + [8] * 4
    out = []
    i = 0
    k = 0
    while i < len(arms):
        n = sizes[k] if k < len(sizes) else SCORE_CHUNK
        out.append(list(arms[i : i + n]))
        i += n
        k += 1
    return out


@dataclass
class Arm:
    """One distinct arm (a class of sequences with one canonical form)."""

    digest: bytes
    code: tuple[int, ...]
    index: int
    duplicates: int = 0
    result: ArmResult | None = None
    kept: bool = False  # read back from the output file (--resume)


@dataclass
class SearchStats:
    strategy: str = ""
    space_size: int = 0
    sequences: int = 0
    distinct: int = 0
    duplicates: int = 0
    invalid: int = 0
    invalid_example: str = ""
    evaluated: int = 0
    scored: int = 0
    pruned: int = 0
    rejected: int = 0
    kept: int = 0
    excluded_targets: int = 0
    torque_excluded: int = 0
    torque_rejected: int = 0
    over_effort: int = 0
    torque_seconds: float = 0.0
    ik_targets: int = 0
    ik_solved: int = 0
    failed_check: int = 0
    analytic: int = 0
    generations: int = 0
    budget: int = 0
    stall: int = 0
    #: Why the search stopped: a key of :data:`rmms_cli.design.strategies.STOP_TEXT` ("" while it runs or when interrupted).
    stop_reason: str = ""
    dh_seconds: float = 0.0
    ik_seconds: float = 0.0
    canonical_seconds: float = 0.0
    score_seconds: float = 0.0
    wall_seconds: float = 0.0
    workers: int = 1
    executor: str = "inline"


ProgressFn = Callable[[str, int, int, str], None]


class Search:
    """The state of one search; :meth:`run` does it.

    Parameters
    ----------
    problem
        The search (with its seed).
    executor
        Where chunks run (not started yet).
    k
        The number of arms ranked (the bar for dropping arms is the K-th best).
    strategy
        ``"auto"``, ``"exhaustive"`` or ``"evolutionary"``.
    max_candidates
        ``auto`` enumerates the space when it holds at most this many sequences.
    budget
        The evolutionary search evaluates at most this many distinct arms.
    stall
        The evolutionary search stops after this many generations in a row without a new distinct arm.
    prune
        False: evaluate every arm fully (the ranking is the same; for tests and measurements).
    done
        ``code -> (result, duplicates, where)`` read back from the output file ``done_source``
        (``--resume``): those arms are not evaluated again; ``where`` locates the line.
    on_records
        Called with ``[(arm, result), ...]`` for every evaluation chunk, in order (the output file).
    progress
        Called with (phase, done, total, best-so-far text).
    """

    def __init__(
        self,
        problem: SearchProblem,
        executor: Any,
        *,
        k: int = 10,
        strategy: str = "auto",
        max_candidates: int = DEFAULT_MAX_CANDIDATES,
        budget: int = DEFAULT_BUDGET,
        stall: int = DEFAULT_STALL,
        prune: bool = True,
        done: dict | None = None,
        done_source: str | None = None,
        on_records: Callable[[list[tuple[Arm, ArmResult]]], None] | None = None,
        progress: ProgressFn | None = None,
    ):
        if strategy not in ("auto", "exhaustive", "evolutionary"):
            raise ValueError(f"unknown strategy {strategy!r}")
        self.problem = problem
        self.executor = executor
        self.k = int(k)
        self.strategy = strategy
        self.max_candidates = int(max_candidates)
        self.budget = int(budget)
        self.stall = int(stall)
        if self.stall < 1:
            raise ValueError(f"stall must be at least 1, got {stall}")
        self.prune = prune
        self.done = dict(done or {})
        self.done_source = done_source
        self.on_records = on_records
        self.progress = progress
        self.arms: dict[bytes, Arm] = {}
        self.digest_of: dict[tuple[int, ...], bytes | None] = {}
        self.top = TopK(self.k)
        self.stats = SearchStats(budget=self.budget, stall=self.stall)
        self._t0 = 0.0
        self._score_t0 = 0.0
        self._best: Arm | None = None
        self._stash: dict[Any, Any] = {}  # results of chunks that finished while another step waited

    # ------------------------------------------------------------------ running

    def run(self) -> list[Arm]:
        """Run the search (each evaluation chunk to ``on_records``); returns the ranking (see :meth:`ranking`)."""
        for pairs in self.records():
            if self.on_records is not None:
                self.on_records(pairs)
        return self.ranking()

    def records(self) -> Iterator[list[tuple[Arm, ArmResult]]]:
        """Run the search, yielding ``[(arm, result), ...]`` per evaluation chunk, in chunk order.

        The executor is started here and left running (the caller closes it), so a
        consumer can stop the search between chunks (Ctrl-C in ``rmms search -o``).
        """
        self._t0 = time.perf_counter()
        space_size = self.problem.space.count()
        self.stats.space_size = space_size
        self.stats.workers = self.executor.workers
        self.stats.executor = self.executor.name
        strategies.check_strategy(space_size, self.strategy, self.max_candidates)
        exhaustive = self.strategy == "exhaustive" or (self.strategy == "auto" and space_size <= self.max_candidates)
        self.stats.strategy = "exhaustive" if exhaustive else "evolutionary"
        self.executor.start(self.problem)
        try:
            if exhaustive:
                yield from strategies.exhaustive(self)
            else:
                yield from strategies.evolutionary(self, self.budget, self.stall)
        finally:
            self.stats.wall_seconds = time.perf_counter() - self._t0

    def stop_text(self) -> str:
        """Why the search stopped, in words ("" while it runs or when it was interrupted)."""
        reason = self.stats.stop_reason
        if not reason:
            return ""
        return strategies.STOP_TEXT[reason].format(budget=self.budget, stall=self.stall)

    def ranking(self, k: int | None = None) -> list[Arm]:
        """The K best scored arms, best first (ties: the earlier sequence in the enumeration order)."""
        scored = [a for a in self.arms.values() if a.result is not None and a.result.status == SCORED]
        scored.sort(key=lambda a: (self.key(a), order_key(a.code)))
        return scored[: self.k if k is None else k]

    def key(self, arm: Arm) -> tuple:
        assert arm.result is not None
        return arm.result.key(self.problem, self.problem.space.structure(arm.code))

    def any_reaches_all(self) -> bool:
        return any(a.result is not None and a.result.status == SCORED and a.result.reach == 1.0 for a in self.arms.values())

    def check_done(self) -> None:
        """Refuse records read back (``--resume``) that are not distinct arms of this search (before anything is written)."""
        reps = {a.code for a in self.arms.values()}
        for code, (_, _, where) in self.done.items():
            if code not in reps:
                from rmms_cli.errors import RmmsInputError

                shown = self.problem.compact(code)
                raise RmmsInputError(
                    f"cannot resume: the candidate {shown!r} is not one of the distinct arms of this search "
                    "(the file was written for another search file?)",
                    source=self.done_source,
                    key_path=where,
                )

    # ------------------------------------------------------------------ chunks in order

    def _run_ordered(self, n: int, make: Callable[[int], tuple], width: int, first: bool = False) -> Iterator[tuple[int, Any]]:
        """Hand out chunks 0..n-1 (at most ``width`` in flight); yields ``(i, result)`` in chunk order.

        ``first``: chunks the coordinator waits for before it can hand out more (``submit_first``, where the
        executor has it)."""
        results: dict[int, Any] = {}
        handles: dict[Any, int] = {}
        next_i = 0
        frontier = 0
        submit = getattr(self.executor, "submit_first", self.executor.submit) if first else self.executor.submit
        while frontier < n:
            while next_i < n and next_i < frontier + width:
                fn, args = make(next_i)
                handles[submit(fn, *args)] = next_i
                next_i += 1
            handle, res = self._next_done(handles)
            results[handles.pop(handle)] = res
            while frontier in results:
                yield frontier, results.pop(frontier)
                frontier += 1

    def _next_done(self, wanted: dict) -> tuple[Any, Any]:
        """``(handle, result)`` of a finished chunk among ``wanted``; the chunks of others (a generation
        still in flight while the next one is folded) are kept until their owner asks for them."""
        for handle in wanted:
            if handle in self._stash:
                return handle, self._stash.pop(handle)
        while True:
            handle, res = self.executor.next_done()
            if handle in wanted:
                return handle, res
            self._stash[handle] = res

    # ------------------------------------------------------------------ step 1: canonical forms

    def canonicalize(self, codes: Sequence[tuple[int, ...]]) -> list[Arm]:
        """Fold sequences into arms; returns the arms first seen among ``codes``, in order."""
        todo = [c for c in dict.fromkeys(codes) if c not in self.digest_of]
        chunks = [todo[i : i + CANONICAL_CHUNK] for i in range(0, len(todo), CANONICAL_CHUNK)]
        new: list[Arm] = []
        t0 = time.perf_counter()
        done_codes = 0

        def make(i: int) -> tuple:
            return canonical_chunk, (chunks[i],)

        def emit(i: int, res: Any) -> None:
            nonlocal done_codes
            self.stats.dh_seconds += res.dh_seconds
            for code, digest, err in zip(chunks[i], res.digests, res.errors):
                self.digest_of[code] = digest
                self.stats.sequences += 1
                if digest is None:
                    self.stats.invalid += 1
                    if not self.stats.invalid_example:
                        self.stats.invalid_example = f"{self.problem.compact(code)}: {err}"
                    continue
                arm = self.arms.get(digest)
                if arm is None:
                    arm = self.arms[digest] = Arm(digest=digest, code=code, index=len(self.arms))
                    self.stats.distinct += 1
                    new.append(arm)
                else:
                    arm.duplicates += 1
                    self.stats.duplicates += 1
            done_codes += len(chunks[i])
            self._report("canonical forms", done_codes, len(todo))

        for i, res in self._run_ordered(len(chunks), make, 4 * window(self.executor.workers), first=True):
            emit(i, res)
        self.stats.canonical_seconds += time.perf_counter() - t0
        return new

    # ------------------------------------------------------------------ step 2: evaluation

    def evaluate(self, arms: Sequence[Arm], *, fixed_bar: bool) -> Iterator[list[tuple[Arm, ArmResult]]]:
        """Evaluate arms (in order) that have no result yet; arms read back with ``--resume`` are taken as they are.

        Returns an iterator of the ``[(arm, result), ...]`` of each evaluation chunk, in chunk order.

        ``fixed_bar``: every chunk gets the top K as it is now and is handed out at once, by this call
        (a generation of the evolutionary search: the next generation can be folded and handed out
        before this one's results are taken); the bar rises by these arms when the iterator ends.
        Else chunk i gets the top K after chunk i − W, and chunks are handed out as the iterator is
        consumed.
        """
        if self._score_t0 == 0.0:
            self._score_t0 = time.perf_counter()
        todo: list[Arm] = []
        kept: list[Arm] = []
        for arm in arms:
            if arm.result is not None:
                continue
            if arm.code in self.done:
                arm.result = self.done.pop(arm.code)[0]
                arm.kept = True
                kept.append(arm)
            else:
                todo.append(arm)
        for arm in kept:
            self._count(arm, self._result(arm))
            self.stats.kept += 1
        if fixed_bar:
            return self._generation(todo, kept)
        for arm in kept:
            self._take(arm)
        return self._moving_bar(todo)

    def _generation(self, todo: list[Arm], kept: list[Arm]) -> Iterator[list[tuple[Arm, ArmResult]]]:
        """Hand out every chunk of ``todo`` now, with the bar as it is; an iterator that takes their results in order."""
        chunks = score_chunks(todo, True)
        bar = self.top.snapshot()
        handles = [self.executor.submit(score_chunk, [(a.index, a.code) for a in chunk], bar, self.k, self.prune)
                   for chunk in chunks]
        t0 = time.perf_counter()

        def results() -> Iterator[list[tuple[Arm, ArmResult]]]:
            done = 0
            for chunk, handle in zip(chunks, handles):
                _, res = self._next_done({handle: None})
                done += len(chunk)
                yield self._apply(chunk, res, take=False, done=done, total=len(todo))
            for arm in kept + todo:
                self._take(arm)
            self.stats.score_seconds += time.perf_counter() - t0

        return results()

    def _moving_bar(self, todo: list[Arm]) -> Iterator[list[tuple[Arm, ArmResult]]]:
        """Chunk i gets the top K after chunk i − W (W = :func:`window`); yields their results in order."""
        chunks = score_chunks(todo, False)
        width = window(self.executor.workers)
        snapshots = {0: self.top.snapshot()}
        t0 = time.perf_counter()
        done = 0

        def make(i: int) -> tuple:
            items = [(a.index, a.code) for a in chunks[i]]
            return score_chunk, (items, snapshots[max(0, i - width + 1)], self.k, self.prune)

        for i, res in self._run_ordered(len(chunks), make, width):
            done += len(chunks[i])
            pairs = self._apply(chunks[i], res, take=True, done=done, total=len(todo))
            snapshots[i + 1] = self.top.snapshot()
            snapshots.pop(i + 1 - width, None)
            yield pairs
        self.stats.score_seconds += time.perf_counter() - t0

    def _apply(self, chunk: list[Arm], results: list[ArmResult], *, take: bool, done: int, total: int) -> list[tuple[Arm, ArmResult]]:
        """Record the results of one evaluation chunk (``take``: let them raise the bar at once)."""
        pairs = []
        for arm, res in zip(chunk, results):
            arm.result = res
            self._count(arm, res)
            self.stats.dh_seconds += res.dh_seconds
            self.stats.ik_seconds += res.ik_seconds
            if take:
                self._take(arm)
            pairs.append((arm, res))
        self._report("evaluation", done, total)
        return pairs

    def _take(self, arm: Arm) -> None:
        """Let an evaluated arm raise the bar, and keep the best so far for the progress display."""
        res = arm.result
        if res is None or res.status != SCORED:
            return
        key = self.key(arm)
        if self.prune:
            self.top.add(key)
        if self._best is None or (key, order_key(arm.code)) < (self.key(self._best), order_key(self._best.code)):
            self._best = arm

    @staticmethod
    def _result(arm: Arm) -> ArmResult:
        """The result of an arm that has been evaluated (or read back)."""
        if arm.result is None:
            raise AssertionError(f"arm {arm.code} has no result yet")
        return arm.result

    def _count(self, arm: Arm, res: ArmResult) -> None:
        s = self.stats
        s.evaluated += 1
        if res.status == SCORED:
            s.scored += 1
        elif res.status == PRUNED:
            s.pruned += 1
        elif res.status == REJECTED and res.reason == "torque":
            s.torque_rejected += 1
        elif res.status == REJECTED:
            s.rejected += 1
        s.excluded_targets += res.excluded
        s.torque_excluded += res.torque_excluded
        s.over_effort += res.over_effort - res.torque_excluded
        s.torque_seconds += res.torque_seconds
        s.ik_targets += res.tried
        s.ik_solved += res.solved
        s.failed_check += res.failed_check
        s.analytic += res.ik == "analytic"

    # ------------------------------------------------------------------ progress

    def best_text(self) -> str:
        arm = self._best
        if arm is None:
            return "-"
        from rmms_cli.design.objectives import format_value

        vals = self._result(arm).values(self.problem.space.structure(arm.code))
        parts = [f"{k} {format_value(k, vals.get(k))}" for k in self.problem.objective]
        return f"{self.problem.compact(arm.code)} ({', '.join(parts)})"

    def scored_per_second(self) -> float:
        if self._score_t0 == 0.0:
            return 0.0
        dt = time.perf_counter() - self._score_t0
        n = self.stats.evaluated - self.stats.kept
        return n / dt if dt > 0 else 0.0

    def _report(self, phase: str, done: int, total: int) -> None:
        if self.progress is not None:
            self.progress(phase, done, total, self.best_text())


def objective_values(search: Search, arm: Arm) -> dict:
    """Every objective value of an arm (for the table)."""
    assert arm.result is not None
    return arm.result.values(search.problem.space.structure(arm.code))

