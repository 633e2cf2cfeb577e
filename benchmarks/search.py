"""Throughput of ``rmms search``: local processes against a Dask ``LocalCluster`` at equal workers, and a projection.

For each search file:

1. one inline run (``--workers 1``, in this process), timed chunk by chunk: the work of the chunks and
   the coordinator's own time (deduplication, bounds, ranking: the part that does not spread);
2. ``--rounds`` rounds that alternate local processes and Dask, both with ``--workers`` workers (the
   Dask cluster is started once, before the first round: a cluster is already running when a user
   passes ``--scheduler``; the process pool is started by each run, as ``--workers N`` does). Medians
   are compared: "Dask behind" is ``1 - processes median / Dask median``;
3. Dask's cost per task on the same cluster: ``--noop-tasks`` tasks that do nothing, through
   :class:`~rmms_cli.design.dask_executor.DaskExecutor` (client, scheduler and worker round trip, with
   ``4 x workers`` tasks out at once);
4. the projection for 1, 10, 100 and 1000 workers (see :func:`projection`).

Every executor must give the ranking of the inline run (checked: the script stops otherwise).
Assemblies/s per core is the distinct arms evaluated per second of wall time, divided by the workers.

    python benchmarks/search.py                                   # configs/search_shelf.yaml, 2 workers, 3 rounds
    python benchmarks/search.py --search configs/search_hebi.yaml --budget 400 --torque

``--torque`` runs a copy of the search file with ``task.torque: true`` (and ``--payload KG``).
Needs the ``distributed`` extra.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from machine import cpu_model, load  # benchmarks/machine.py

from rmms_cli.design.dask_executor import TASK_SECONDS, DaskExecutor
from rmms_cli.design.executors import InlineExecutor, ProcessExecutor
from rmms_cli.design.search import SCORE_CHUNK, Search
from rmms_cli.design.space import load_search
from rmms_cli.design.strategies import OVERLAP

REPO = Path(__file__).resolve().parent.parent
PROJECTED = (1, 10, 100, 1000)


class TimedInline(InlineExecutor):
    """The inline executor, with the time of each chunk added up (the work a worker would do)."""

    def __init__(self) -> None:
        super().__init__()
        self.work_seconds = 0.0
        self.chunks = 0

    def submit(self, fn: Callable, *args: Any) -> int:
        t0 = time.perf_counter()
        handle = super().submit(fn, *args)
        self.work_seconds += time.perf_counter() - t0
        self.chunks += 1
        return handle


def one_run(problem, executor, k: int, budget: int | None) -> tuple[float, Search]:
    t0 = time.perf_counter()
    kw = {"budget": budget} if budget else {}
    s = Search(problem, executor, k=k, **kw)
    try:
        s.run()
    finally:
        executor.close()
    return time.perf_counter() - t0, s


def noop(problem: Any, items: Any) -> None:
    """A chunk that does nothing (Dask's own cost per task)."""
    return None


def task_cost(make: Callable[[], Any], n_tasks: int, out: int) -> float:
    """Seconds per task of no-op tasks through the executor ``make()`` (one chunk a task), ``out`` at once; the best of 3.

    With ``out`` = 1 this is the round trip of one task (what a generation of the evolutionary search waits
    for); with several out, the cost per task when tasks flow.
    """
    best = float("inf")
    for _ in range(3):
        ex = make()
        ex.start(None)
        try:
            ex.submit(noop, [-1])  # the pool's processes start here, not in the timing
            ex.next_done()
            t0 = time.perf_counter()
            sent = done = 0
            while done < n_tasks:
                while sent < n_tasks and sent - done < out:
                    ex.submit(noop, [sent])
                    sent += 1
                ex.next_done()
                done += 1
            best = min(best, (time.perf_counter() - t0) / n_tasks)
        finally:
            ex.close()
    return best


@dataclass
class Measured:
    name: str
    workers: int
    inline: tuple[float, Search] | None = None
    inline_work: float = 0.0
    proc: list[tuple[float, Search]] = field(default_factory=list)
    dask: list[tuple[float, Search]] = field(default_factory=list)
    dask_work: float = 0.0  # seconds of task work (as timed on the workers), over the Dask runs
    dask_tasks: int = 0
    dask_chunks: int = 0
    loads: list[str] = field(default_factory=list)  # the 1-minute load after each round
    task_cost: float = 0.0
    round_trip: float = 0.0  # one no-op task at a time, Dask
    pool_round_trip: float = 0.0  # the same, local processes

    def median(self, runs: list[tuple[float, Search]]) -> float:
        return statistics.median(t for t, _ in runs)


def projection(m: Measured) -> tuple[list[tuple[int, float, str]], dict[str, float]]:
    """Candidates/s for 1, 10, 100 and 1000 Dask workers, from this machine's measurements.

    * ``r``: candidates per second of task work on a Dask worker (candidates / task work, over the Dask runs);
    * ``eta``: the share of that ideal reached here (Dask rate at ``workers`` / (workers x r)): the idle
      time and the coordinator's cost in the measured run, kept for every N;
    * ``e``: candidates per task (candidates / tasks); ``c``: Dask's seconds per task (no-op tasks).
      The scheduler hands out at most 1 / c tasks a second: e / c candidates a second;
    * ``k``: the coordinator's own seconds per candidate (inline wall minus its chunks' work): at most 1 / k.

    * ``p``: the chunks that can run at once: every evaluation chunk of an exhaustive search, but only
      those of ``OVERLAP + 1`` generations in the evolutionary search (generation g + 1 is handed out while
      g is out, and waits for g - 1).

    rate(N) = min(min(N, p) x r x eta, e / c, 1 / k); the limit named is the one that binds.
    """
    assert m.inline is not None
    candidates = m.dask[0][1].stats.evaluated
    runs = len(m.dask)
    r = candidates * runs / m.dask_work
    measured = candidates / m.median(m.dask)
    eta = measured / (m.workers * r)
    e = candidates * runs / m.dask_tasks
    c = m.task_cost
    k = max(1e-12, m.inline[0] - m.inline_work) / m.inline[1].stats.evaluated
    st = m.inline[1].stats
    if st.strategy == "evolutionary" and st.generations:
        per = math.ceil(round(candidates / st.generations) / SCORE_CHUNK)  # evaluation chunks of a generation
        p = (OVERLAP + 1) * per
        cap = f"the generations ({OVERLAP + 1} out at once, {per} chunks of {SCORE_CHUNK} each)"
    else:
        p = math.ceil(candidates / SCORE_CHUNK)
        cap = f"the search ({p} evaluation chunks)"
    rows = []
    for n in PROJECTED:
        bounds = {"workers" if n <= p else cap: min(n, p) * r * eta, "scheduler": e / c, "coordinator": 1 / k}
        limit = min(bounds, key=lambda b: bounds[b])
        rows.append((n, bounds[limit], limit))
    info = {"r": r, "eta": eta, "e": e, "c": c, "k": k, "task_work": m.dask_work / m.dask_tasks,
            "n_scheduler": (e / c) / (r * eta), "n_coordinator": (1 / k) / (r * eta), "p": p}
    return rows, info


def torque_copy(path: Path, payload: float | None, tmp: Path) -> Path:
    """The search file with ``task.torque: true`` (and a payload), its relative paths made absolute."""
    import yaml

    doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    base = path.resolve().parent
    doc["catalog"] = str((base / doc["catalog"]).resolve())
    task = doc.setdefault("task", {})
    if isinstance(task.get("targets"), str):
        task["targets"] = str((base / task["targets"]).resolve())
    task["torque"] = True
    if payload is not None:
        task["payload"] = {"mass": payload, "com": [0, 0, 0]}
    out = tmp / f"{path.stem}_torque.yaml"
    out.write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
    return out


def measure(path: Path, args: argparse.Namespace, distributed: Any) -> Measured:
    problem = load_search(path).with_seed(0)
    label = f"{problem.name}" + (" (task.torque)" if getattr(problem, "torque", False) else "")
    m = Measured(label, args.workers)
    say = lambda text: print(text, file=sys.stderr, flush=True)  # noqa: E731
    say(f"{label}: {problem.space.count():,} sequences, {problem.targets.shape[0]} targets")
    inline = TimedInline()
    m.inline = one_run(problem, inline, args.top, args.budget)
    m.inline_work = inline.work_seconds
    say(f"  inline: {m.inline[0]:.1f} s, of which chunks {inline.work_seconds:.1f} s ({inline.chunks} chunks)")
    with distributed.LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=":0") as cluster:
        for rnd in range(args.rounds):
            t, s = one_run(problem, ProcessExecutor(args.workers), args.top, args.budget)
            m.proc.append((t, s))
            ex = DaskExecutor(cluster.scheduler_address)
            t, s = one_run(problem, ex, args.top, args.budget)
            m.dask.append((t, s))
            m.dask_work += ex.work_seconds
            m.dask_tasks += ex.tasks_sent
            m.dask_chunks += ex.chunks_sent
            m.loads.append(load().split()[0])
            say(f"  round {rnd + 1}: processes {m.proc[-1][0]:.1f} s, Dask {t:.1f} s ({ex.tasks_sent} tasks for {ex.chunks_sent} chunks), "
                f"load {m.loads[-1]}")
        dask = lambda a=cluster.scheduler_address: DaskExecutor(a, task_seconds=0.0)  # noqa: E731
        m.task_cost = task_cost(dask, args.noop_tasks, 4 * args.workers)
        m.round_trip = task_cost(dask, args.noop_tasks // 10, 1)
    m.pool_round_trip = task_cost(lambda: ProcessExecutor(args.workers), args.noop_tasks // 10, 1)
    say(f"  Dask cost per no-op task: {m.task_cost * 1e3:.2f} ms; round trip of one task: Dask {m.round_trip * 1e3:.2f} ms, "
        f"local processes {m.pool_round_trip * 1e3:.2f} ms")
    ref = [a.code for a in m.inline[1].ranking()]
    for kind, runs in (("processes", m.proc), ("Dask", m.dask)):
        for _, s in runs:
            if [a.code for a in s.ranking()] != ref:
                raise SystemExit(f"{label}: a {kind} run ranks differently from the inline run")
    return m


def report(m: Measured) -> None:
    assert m.inline is not None
    cand = m.inline[1].stats.evaluated
    tp, td = m.median(m.proc), m.median(m.dask)
    ti = m.inline[0]
    print(f"\n**{m.name}**: {m.inline[1].stats.strategy}, {cand:,} assemblies evaluated "
          f"({m.inline[1].stats.sequences:,} sequences)\n")
    print("| executor | workers | wall (s): median of runs | assemblies/s | assemblies/s per core |")
    print("|---|---:|---|---:|---:|")
    print(f"| inline | 1 | {ti:.1f} | {cand / ti:.1f} | {cand / ti:.1f} |")
    for kind, runs in (("local processes", m.proc), ("Dask LocalCluster", m.dask)):
        t = m.median(runs)
        print(f"| {kind} | {m.workers} | {t:.1f}: {', '.join(f'{x:.1f}' for x, _ in runs)} | {cand / t:.1f} | {cand / t / m.workers:.1f} |")
    print(f"\nDask behind local processes at {m.workers} workers: {1 - tp / td:+.0%} (processes median / Dask median = {tp / td:.2f}; "
          f"target: at most 20 % behind). Dask tasks: {m.dask_tasks} for {m.dask_chunks} chunks over {len(m.dask)} runs, "
          f"aimed at {TASK_SECONDS * 1e3:.0f} ms of work. Round trip of one no-op task: Dask {m.round_trip * 1e3:.2f} ms, "
          f"local processes {m.pool_round_trip * 1e3:.2f} ms. Load (1 min) after each round: {', '.join(m.loads)}.")
    rows, info = projection(m)
    print(f"\nProjection (Dask): task work {info['task_work'] * 1e3:.0f} ms a task on average, {info['e']:.1f} assemblies a task, "
          f"{info['r']:.1f} assemblies per worker-second, efficiency here {info['eta']:.0%}; "
          f"Dask's cost {info['c'] * 1e3:.2f} ms a task (no-op tasks); the coordinator's own {info['k'] * 1e3:.2f} ms an assembly.\n")
    print("| Dask workers | assemblies/s (projected) | limited by |")
    print("|---:|---:|---|")
    for n, rate, limit in rows:
        print(f"| {n} | {rate:,.0f} | {limit} |")
    print(f"\nThe scheduler becomes the limit beyond about {info['n_scheduler']:,.0f} workers, "
          f"the coordinator beyond about {info['n_coordinator']:,.0f}; at most {info['p']:,} chunks can run at once.")


def machine() -> str:
    """The machine line of the tables: system, CPU, cores, Python and the load now (``benchmarks/machine.py``)."""
    return (f"{platform.system()} {platform.machine()} ({cpu_model()}), nproc {os.cpu_count()}, Python {platform.python_version()}, "
            f"load {load()}")


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--search", nargs="+", default=[str(REPO / "configs" / "search_shelf.yaml")], help="search files")
    ap.add_argument("--rounds", "--repeat", type=int, default=3, help="alternating rounds of processes and Dask (medians compared)")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="workers of both (default: the cores)")
    ap.add_argument("--budget", type=int, default=None, help="--budget of an evolutionary search")
    ap.add_argument("--torque", action="store_true", help="run the search files with task.torque: true")
    ap.add_argument("--payload", type=float, default=None, help="with --torque: task.payload.mass (kg)")
    ap.add_argument("--noop-tasks", type=int, default=2000, help="no-op tasks for Dask's cost per task")
    ap.add_argument("--top", type=int, default=5)
    args = ap.parse_args()
    try:
        import distributed
    except ImportError:
        raise SystemExit("needs the distributed extra: pip install '.[distributed]'") from None
    try:  # numba compiles the IK kernel into its cache here, not in a timed run (a timed process then loads it)
        from rmms_cli.ik import compiled

        print(f"numba IK kernel ready in {compiled.warm_up():.1f} s", file=sys.stderr, flush=True)
    except Exception as exc:  # noqa: BLE001 - numba missing or failing: the numpy backend is measured
        print(f"no compiled IK ({exc})", file=sys.stderr)
    start = f"{datetime.now(timezone.utc):%Y-%m-%d %H:%M} UTC, {machine()} at start"
    with tempfile.TemporaryDirectory() as tmp:
        paths = [Path(p) for p in args.search]
        if args.torque:
            paths = [torque_copy(p, args.payload, Path(tmp)) for p in paths]
        results = [measure(p, args, distributed) for p in paths]
    print(f"{start}; load {load()} at the end")
    print(f"python benchmarks/search.py {' '.join(sys.argv[1:])}")
    for m in results:
        report(m)


if __name__ == "__main__":
    main()
