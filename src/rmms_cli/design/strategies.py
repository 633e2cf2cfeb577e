"""Which candidates a search evaluates: all of them, or those a seeded evolutionary search proposes.

* :func:`exhaustive` — every sequence of the space, in the enumeration order
  (shortest first). Used when the space holds at most ``--max-candidates``
  sequences (default 100,000).
* :func:`evolutionary` — a (μ + λ) evolutionary search over sequences, seeded by
  ``--seed``, that evaluates at most ``--budget`` distinct arms. Each generation:
  tournament selection (2) on the lexicographic key, one-point crossover of two
  parents (probability 0.6), then one or two mutations (change a module, change a
  twist, insert, delete or swap neighbouring modules; a new module is one that mates
  with its neighbours), with random newcomers (10 %, drawn among the mating
  sequences); children that break the rules of the space (the interfaces included)
  or were seen before are drawn again, never evaluated nor counted. The next population is the best μ of parents and children.
  Generations overlap by one: generation g + 1 is drawn from the population after
  generation g − 1 and handed out while generation g is evaluated, so that the workers
  do not wait for a round trip through the coordinator between generations.
  Everything random comes from one ``random.Random(seed)`` and the scores are
  deterministic, so a run is reproducible, locally or on a cluster.

  It stops at the first of: ``--budget`` distinct arms evaluated (``"budget"``),
  ``--stall`` generations in a row without a new distinct arm (``"stall"``: the
  sequences drawn all fold into arms seen before; default :data:`DEFAULT_STALL`), or no
  new sequence that obeys the rules could be drawn (``"exhausted"``). The reason is
  ``search.stats.stop_reason``.

The exhaustive search is refused (:func:`check_strategy`) on a space of more than
``--max-candidates`` sequences: enumerating it costs time and memory in proportion.
"""

from __future__ import annotations

import collections
import random
from collections.abc import Iterator
from typing import TYPE_CHECKING

from rmms_cli.design.scoring import SCORED
from rmms_cli.design.space import SearchSpace, order_key
from rmms_cli.errors import RmmsInputError

if TYPE_CHECKING:
    from rmms_cli.design.search import Arm, Search

#: Default of ``--max-candidates`` (the largest space searched exhaustively) and ``--budget`` (arms evaluated at most).
DEFAULT_MAX_CANDIDATES = 100_000
DEFAULT_BUDGET = 2000
#: Largest values accepted for them.
MAX_MAX_CANDIDATES = 10_000_000
MAX_BUDGET = 10_000_000
#: Population size (μ, and λ children per generation), at most the budget.
POPULATION = 48
CROSSOVER = 0.6
NEWCOMERS = 0.1
#: Attempts at drawing a new child per child wanted, before the space counts as exhausted.
TRIES_PER_CHILD = 30
#: Generations evaluated while the next one is drawn (see :func:`evolutionary`); fixed, so that every executor
#: gives the same search.
OVERLAP = 1
#: Default of ``--stall``: generations in a row without a new distinct arm before the evolutionary search stops.
DEFAULT_STALL = 20
MAX_STALL = 100_000
#: Why a search stopped (``SearchStats.stop_reason``), and the summary's words for it.
STOP_TEXT = {
    "enumerated": "every sequence of the space was enumerated",
    "budget": "the budget of {budget:,} arms was evaluated",
    "stall": "{stall} generations in a row without a new distinct arm (--stall)",
    "exhausted": "no new sequence obeying the rules of the space could be drawn",
}


def check_strategy(space_size: int, strategy: str, max_candidates: int) -> None:
    """Refuse ``--strategy exhaustive`` on a space of more than ``max_candidates`` sequences (RmmsInputError)."""
    if strategy == "exhaustive" and space_size > max_candidates:
        hint = (f"raise --max-candidates (at most {MAX_MAX_CANDIDATES:,}) or use --strategy evolutionary"
                if space_size <= MAX_MAX_CANDIDATES else "use --strategy evolutionary (it is above the largest --max-candidates)")
        raise RmmsInputError(
            f"the space holds {space_size:,} sequences, more than --max-candidates {max_candidates:,}: {hint}",
            source="--strategy exhaustive",
        )


def exhaustive(search: Search) -> Iterator[list]:
    """Evaluate every sequence of the space; yields the ``[(arm, result), ...]`` of each evaluation chunk."""
    space = search.problem.space
    check_strategy(search.stats.space_size, "exhaustive", min(search.max_candidates, MAX_MAX_CANDIDATES))
    arms = search.canonicalize(list(space.enumerate()))
    search.check_done()
    yield from search.evaluate(capable_first(search, arms), fixed_bar=False)
    search.stats.stop_reason = "enumerated"


def capable_first(search: Search, arms: list[Arm]) -> list[Arm]:
    """The order in which arms are evaluated: most joints first, then the longest (then the enumeration order).

    Arms with more joints and longer modules tend to reach more targets, so the top K
    fills with good arms early and the bar that drops hopeless arms rises soon. The order
    changes which arms are dropped and when, never the ranking.
    """
    space = search.problem.space

    def key(arm: Arm) -> tuple:
        s = space.structure(arm.code)
        joints, length = s["joints"], s["length"]
        assert joints is not None and length is not None  # every sequence has them
        return (-joints, -round(length, 9), arm.index)

    return sorted(arms, key=key)


def _selection_key(search: Search, arm: Arm) -> tuple:
    res = arm.result
    return (0 if res is not None and res.status == SCORED else 1, search.key(arm), order_key(arm.code))


def _fitting(space: SearchSpace, before: int | None, after: int | None) -> list[int]:
    """The options that mate with the module before them and the one after (None: no module there)."""
    fits = space.mates_after(before)
    if after is not None and space.mates is not None:
        fits = [o for o in fits if space.mates[o, after]]
    return fits


def mutate(space: SearchSpace, code: tuple[int, ...], rnd: random.Random) -> tuple[int, ...]:
    """One random edit of a sequence (it may break the rules; the caller checks).

    A changed or inserted module is drawn among those that mate with its neighbours
    (:meth:`SearchSpace.mates_after`), so that the edit does not waste a draw on a
    sequence that cannot be bolted together; a deletion or a swap may still break the
    mating, and the caller's :meth:`SearchSpace.is_valid` drops it.
    """
    c = list(code)
    S = space.n_sigmas
    op = rnd.randrange(5)
    p = rnd.randrange(len(c))

    def option_at(k: int) -> int | None:
        return c[k] // S if 0 <= k < len(c) else None

    if op == 0:
        fits = _fitting(space, option_at(p - 1), option_at(p + 1))
        if fits:
            c[p] = space.element(rnd.choice(fits), c[p] % S)
    elif op == 1:
        c[p] = space.element(c[p] // S, rnd.randrange(S))
    elif op == 2 and len(c) < space.max_modules:
        at = rnd.randrange(len(c) + 1)
        fits = _fitting(space, option_at(at - 1), option_at(at))
        if fits:
            c.insert(at, space.element(rnd.choice(fits), rnd.randrange(S)))
    elif op == 3 and len(c) > 1:
        del c[p]
    elif len(c) > 1:
        p = min(p, len(c) - 2)
        c[p], c[p + 1] = c[p + 1], c[p]
    return tuple(c)


def crossover(a: tuple[int, ...], b: tuple[int, ...], rnd: random.Random) -> tuple[int, ...]:
    """One-point crossover: a prefix of ``a`` and a suffix of ``b``."""
    i = rnd.randrange(len(a) + 1)
    j = rnd.randrange(len(b) + 1)
    child = a[:i] + b[j:]
    return child or a


def _children(search: Search, population: list[Arm], wanted: int, rnd: random.Random) -> list[tuple[int, ...]]:
    space = search.problem.space
    out: list[tuple[int, ...]] = []
    seen: set[tuple[int, ...]] = set()
    tries = 0
    while len(out) < wanted and tries < TRIES_PER_CHILD * wanted:
        tries += 1
        if not population or rnd.random() < NEWCOMERS:
            child = space.sample(rnd)
        else:
            def pick() -> Arm:
                x, y = rnd.choice(population), rnd.choice(population)
                return min(x, y, key=lambda arm: _selection_key(search, arm))

            a = pick()
            child = crossover(a.code, pick().code, rnd) if rnd.random() < CROSSOVER else a.code
            child = mutate(space, child, rnd)
            if rnd.random() < 0.5:
                child = mutate(space, child, rnd)
        if child in seen or child in search.digest_of or not space.is_valid(child):
            continue
        seen.add(child)
        out.append(child)
    return out


def evolutionary(search: Search, budget: int, stall: int = DEFAULT_STALL, overlap: int | None = None) -> Iterator[list]:
    """Evaluate at most ``budget`` distinct arms proposed by a seeded evolutionary search (yields as :func:`exhaustive`).

    Stops too after ``stall`` generations in a row that bring no new distinct arm, or when no
    new sequence can be drawn; ``search.stats.stop_reason`` says which.

    Generations overlap by ``overlap`` (default :data:`OVERLAP`; 0: none): generation g + 1 is drawn
    from the population after generation g − ``overlap``, folded and handed out while the
    generations after that one are still being evaluated, and its chunks get the top K after that
    generation. The workers do not wait for a round trip through the coordinator between two
    generations (on a Dask cluster it costs far more than through the local pool), and what a
    generation is drawn from, and the bar its chunks get, are fixed by the generation's number,
    never by when chunks finish: the same seed gives the same search on every executor.
    """
    overlap = OVERLAP if overlap is None else max(0, int(overlap))
    rnd = random.Random(search.problem.seed)
    size = max(2, min(POPULATION, budget))
    population: list[Arm] = []
    codes = _children(search, [], size, rnd)
    idle = 0
    handed_out = 0  # arms given to the evaluation (evaluated, or in flight)
    flights: collections.deque = collections.deque()  # generations being evaluated: (codes, results), oldest first
    reason = ""
    while not reason:
        if codes:
            new = search.canonicalize(codes)
            search.stats.generations += 1
            idle = 0 if new else idle + 1
            batch = new[: max(budget - handed_out, 0)]
            handed_out += len(batch)
            flights.append((codes, search.evaluate(batch, fixed_bar=True)))
        else:
            reason = "exhausted"  # no new sequence could be drawn
        while len(flights) > overlap:
            done, results = flights.popleft()
            yield from results
            population = _survivors(search, population, done, size)
        if not reason:
            reason = "budget" if handed_out >= budget else "stall" if idle >= stall else ""
        if not reason:
            codes = _children(search, population, size, rnd)
    for _, results in flights:
        yield from results
    search.stats.stop_reason = reason


def _survivors(search: Search, population: list[Arm], codes: list, size: int) -> list[Arm]:
    """The next population: the best ``size`` of ``population`` and the evaluated arms of ``codes``."""
    pool = {a.digest: a for a in population}
    for code in codes:
        d = search.digest_of.get(code)
        if d is not None and search.arms[d].result is not None:
            pool[d] = search.arms[d]
    return sorted(pool.values(), key=lambda arm: _selection_key(search, arm))[:size]
