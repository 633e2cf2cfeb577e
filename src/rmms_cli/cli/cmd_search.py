"""``rmms search``: choose the arm for a task from a module catalog, on one machine or a Dask cluster.

The search itself is in :mod:`rmms_cli.design`; this module reads the options,
streams every evaluated candidate to ``-o FILE.jsonl`` (whole lines, flushed per
chunk, kept on Ctrl-C / SIGTERM, continued with ``--resume``), prints the ranking
and sets the exit status: 0 when a candidate reaches every target, 3 when none
does (the ranking still shows the best), 2 on invalid input, 130 interrupted.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import sys
from collections.abc import Iterator
from typing import TYPE_CHECKING, Any, cast

import click

from rmms_cli.batch.outputs import DoneLine, done_lines, scan_output
from rmms_cli.batch.runner import BatchInterrupted, BatchSpec, Chunk, _SignalGuard, run_batch
from rmms_cli.cli.common import UserError, console, note, note_numpy_backend, print_table, styled, user_errors
from rmms_cli.errors import EXIT_INTERRUPTED, EXIT_INVALID, EXIT_NOT_CONVERGED, RmmsInputError

if TYPE_CHECKING:
    from rich.progress import Progress, TaskID
    from rich.table import Table

    from rmms_cli.design.dask_executor import DaskExecutor
    from rmms_cli.design.executors import InlineExecutor, ProcessExecutor
    from rmms_cli.design.search import Search
    from rmms_cli.design.space import SearchProblem

#: Bounds of the numeric options.
MAX_TOP = 1000
#: --workers is at most this many times the cores (workers beyond the cores only queue for them, and each costs
#: memory: 64 workers on 2 cores meant 133 processes and 2.2 GB).
WORKERS_PER_CORE = 4
MAX_SEED = 2**32 - 1
MAX_CONNECT_TIMEOUT = 3600.0


def max_workers() -> int:
    """The largest ``--workers``: :data:`WORKERS_PER_CORE` x the cores of this machine."""
    return WORKERS_PER_CORE * (os.cpu_count() or 1)


def _check_range(option: str, value: int | None, lo: int, hi: int) -> None:
    if value is not None and not lo <= value <= hi:
        raise RmmsInputError(f"expected an integer from {lo:,} to {hi:,}, got {value}", source=option)


class _Stopped(UserError):
    """A run that stopped before its end for a reason other than a signal (a lost Dask cluster): one line, exit 130."""

    exit_code = EXIT_INTERRUPTED


class CandidateLine(DoneLine):
    """One kept line of a search's output file: its arm (the key), result and duplicates."""

    def __init__(self, key: Any, result: Any, duplicates: int):
        super().__init__(key)
        self.result = result
        self.duplicates = duplicates


class CandidateLayout:
    """The ``-o FILE.jsonl`` lines of a search, as an :class:`~rmms_cli.batch.outputs.OutputLayout` of the batch runner.

    One JSON object per evaluated candidate (:func:`rmms_cli.design.records.to_record`);
    the key of a line is the candidate's code, so ``--resume`` skips it and a candidate
    is never written twice.
    """

    csv = False

    def __init__(self, problem: Any):
        from rmms_cli.design.records import problem_digest

        self.problem = problem
        self.digest = problem_digest(problem)

    def header(self) -> None:
        return None

    def format(self, chunk: Any, results: Any) -> str:
        from rmms_cli.design.records import dumps, to_record

        return "".join(dumps({**to_record(self.problem, arm.code, res, arm.duplicates), "problem": self.digest}) + "\n"
                       for arm, res in results)

    def scan(self, text: str) -> CandidateLine:
        """The candidate of a line; ValueError when it is not one, or was written for another problem (its digest)."""
        from rmms_cli.design.records import check_problem, from_record

        record = json.loads(text)
        if not isinstance(record, dict):
            raise ValueError("expected a JSON object")
        check_problem(self.digest, record.pop("problem", None))
        code, result, dup = from_record(self.problem, record)
        return CandidateLine(code, result, dup)

    def partial_ok(self, text: str) -> bool:
        """A last line without its line end may be the beginning of a candidate line (then --resume drops it)."""
        return text.startswith("{")


def _kept(path: str, layout: CandidateLayout) -> dict:
    """``code -> (result, duplicates, where)`` of the complete lines of an output file (``--resume``).

    Every line is checked by the batch runner's scan; a candidate appearing twice is refused here.
    """
    existing = scan_output(path, layout, ordered=False)
    done: dict = {}
    lines: dict = {}
    for lineno, done_line in done_lines(path, layout, existing.keep_bytes):
        line = cast(CandidateLine, done_line)  # what layout.scan makes
        if line.key in done:
            raise RmmsInputError(f"cannot resume: the candidate of line {lines[line.key]} appears again", source=path, key_path=f"line {lineno}")
        done[line.key] = (line.result, line.duplicates, f"line {lineno}")
        lines[line.key] = lineno
    return done


class _Progress:
    """Progress on stderr (rich, when stderr is a terminal): the phase, arms per second, the best so far."""

    def __init__(self, enabled: bool):
        self.bar: Progress | None = None
        self.task: TaskID | None = None
        self.phase: str | None = None
        self.search: Search | None = None
        if not (enabled and sys.stderr.isatty()):
            return
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

        self.bar = Progress(
            TextColumn("{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[rate]}"),
            TimeElapsedColumn(),
            TextColumn("best: {task.fields[best]}", markup=False),
            console=console(stderr=True),
            transient=True,
        )
        self.bar.start()

    def __call__(self, phase: str, done: int, total: int, best: str) -> None:
        if self.bar is None:
            return
        rate = ""
        if phase == "evaluation" and self.search is not None:
            rate = f"{self.search.scored_per_second():.0f} arms/s"
        task = self.task
        if phase != self.phase or task is None:
            if task is not None:
                self.bar.remove_task(task)
            task = self.task = self.bar.add_task(phase, total=total, rate=rate, best=best)
            self.phase = phase
        self.bar.update(task, completed=done, total=total, rate=rate, best=best)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.stop()
            self.bar = None


def _executor(workers: int | None, scheduler: str | None, timeout: float = 30.0) -> InlineExecutor | ProcessExecutor | DaskExecutor:
    from rmms_cli.design.dask_executor import DaskExecutor
    from rmms_cli.design.executors import InlineExecutor, ProcessExecutor, default_workers

    if scheduler is not None:
        return DaskExecutor(scheduler, timeout=timeout, quiet=True)
    n = default_workers() if workers is None else workers
    return InlineExecutor() if n == 1 else ProcessExecutor(n)


def _table(search: Any, ranking: list, title: str) -> Table:
    from rich.table import Table

    from rmms_cli.design.objectives import format_value
    from rmms_cli.design.search import objective_values

    problem = search.problem
    keys = list(problem.objective)
    # torque: the largest load ratio at a solution (known with task.torque); mass: when every module has one
    shown = ["reach"] + (["torque"] if problem.torque else []) + (["mass"] if problem.physics else [])
    keys += [k for k in shown if k not in keys]
    table = Table(title=styled(title))
    table.add_column("#", justify="right")
    table.add_column("sequence", justify="left")
    for key in keys:
        table.add_column(key, justify="right")
    table.add_column("dup.", justify="right")
    for rank, arm in enumerate(ranking, 1):
        vals = objective_values(search, arm)
        table.add_row(
            str(rank),
            styled(problem.compact(arm.code)),
            *(format_value(k, vals.get(k)) for k in keys),
            str(arm.duplicates),
        )
    return table


def _summary(search: Any, interrupted: int | None) -> list[str]:
    s = search.stats
    lines = []
    if s.strategy == "exhaustive":
        lines.append(
            f"exhaustive search: {s.sequences:,} sequences (the whole space), {s.distinct:,} distinct arms, "
            f"{s.duplicates:,} duplicates folded (same DH table)"
        )
    else:
        why = ", more than --max-candidates" if s.space_size > search.max_candidates else ""
        lines.append(
            f"evolutionary search (seed {search.problem.seed}, budget {s.budget:,} arms): the space holds {s.space_size:,} sequences"
            f"{why}; {s.generations} generations, {s.sequences:,} sequences, {s.distinct:,} distinct arms, "
            f"{s.duplicates:,} duplicates folded (same DH table)"
        )
        if interrupted is None and search.stop_text():
            lines.append(f"stopped: {search.stop_text()}")
    if s.invalid:
        lines.append(f"{s.invalid:,} sequences have no DH table and were skipped (first: {s.invalid_example})")
    kept = f", {s.kept:,} of them read back from the output file (--resume)" if s.kept else ""
    lines.append(
        f"evaluated {s.evaluated:,} arms{kept}: {s.scored:,} scored, {s.pruned:,} stopped early and {s.rejected:,} rejected before IK "
        f"(they could not enter the top {search.k}); {s.excluded_targets:,} targets excluded by the distance bound"
    )
    if search.problem.torque:
        mass, _ = search.problem.payload
        lines.append(
            f"torque (payload {mass:g} kg): {s.torque_rejected:,} arms rejected before IK (the torque bound: they cannot hold "
            f"any target they reach within their effort limits), {s.torque_excluded:,} targets excluded by it, "
            f"{s.over_effort:,} targets met by the IK only beyond an effort limit"
        )
    lines.append(
        f"IK: {s.ik_solved:,} of {s.ik_targets:,} target solves verified by the modular FK; "
        f"{s.evaluated - s.analytic:,} arms numeric ({_backend()}), {s.analytic:,} analytic"
        + (f"; {s.failed_check} converged answers failed the FK check" if s.failed_check else "")
    )
    if interrupted is not None:
        if interrupted:  # else the batch runner's summary line named the signal
            lines.append(f"Interrupted by {signal.Signals(interrupted).name}")
    elif search.any_reaches_all():
        lines.append("at least one arm reaches every target")
    else:
        lines.append("no arm reaches every target")
    where = f"{s.workers} worker{'s' if s.workers != 1 else ''}, {s.executor}"
    rate = s.evaluated / s.wall_seconds if s.wall_seconds > 0 else 0.0
    lines.append(f"time: {s.wall_seconds:.1f} s ({rate:.0f} arms/s, {where})")
    return lines


def _backend() -> str:
    from rmms_cli.ik import backend

    return backend()


def _top_paths(problem: SearchProblem, count: int, directory: str) -> list[str]:
    """The ``--write-top`` file of each rank: ``DIR/<name>_<rank>.yaml``, the name made a safe stem first (never a
    path; a long name is cut before the rank is added, so no two ranks share a file)."""
    from rmms_cli.cli.common import file_stem

    stem = file_stem(problem.name)
    return [os.path.join(directory, f"{stem}_{rank}.yaml") for rank in range(1, count + 1)]


def _check_outputs(problem: SearchProblem, output: str | None, write_top: tuple[int, str] | None) -> None:
    """Every output name before any work (rmms_cli.process.files): -o and each --write-top file are not the search
    file, its catalog or targets, nor each other, nor written through a symbolic link."""
    from rmms_cli.cli.outputs import check_output

    check_output(output)
    if write_top is not None:
        if os.path.lexists(write_top[1]) and not os.path.isdir(write_top[1]):
            raise RmmsInputError("expected a directory (or a name for a new one)", source=write_top[1])
        for path in _top_paths(problem, write_top[0], write_top[1]):
            check_output(path, "--write-top", new_directory=True)


def _write_top(search: Any, count: int, directory: str) -> list[str]:
    from rmms_cli.design.records import assembly_yaml
    from rmms_cli.process.files import file_text, write_file

    try:
        os.makedirs(directory, exist_ok=True)
    except OSError as exc:
        raise RmmsInputError(f"cannot create the directory: {exc.strerror}", source=directory) from None
    problem = search.problem
    written = []
    paths = _top_paths(problem, count, directory)  # checked before the search (_check_outputs)
    for rank, arm in enumerate(search.ranking(count), 1):
        name = f"{problem.name}_{rank}"
        path = paths[rank - 1]
        r = arm.result
        comment = (
            f"{name}: rank {rank} of rmms search {os.path.basename(problem.source)} (objective {', '.join(problem.objective)})\n"
            f"reach {r.reach:.4f}, manipulability {r.manipulability:.6g}, margin {r.margin:.4f}"
            + (f", torque {r.torque:.4f} (largest load ratio)" if r.torque is not None else "")
        )
        write_file(path, assembly_yaml(problem, arm.code, name, directory, file_text(comment, keep_newlines=True)))
        written.append(path)  # the count printed is of files that exist
    return written


@click.command("search")
@click.argument("search_file", type=click.Path(dir_okay=False))
@click.option("--top", "top", type=int, default=10, show_default=True, help="Rank this many arms.")
@click.option("--json", "as_json", is_flag=True, help="Print the ranking as JSON Lines (SI units), best first.")
@click.option("-o", "--output", type=click.Path(dir_okay=False),
              help="Stream every evaluated candidate to this JSON Lines file (- is stdout; the ranking then goes to stderr).")
@click.option("--resume", is_flag=True, help="With -o: continue an interrupted search; candidates in the file are not evaluated again.")
@click.option("--write-top", nargs=2, type=(int, click.Path(file_okay=False)), default=None, metavar="K DIR", help="Write the K best as assembly YAML files into DIR.")
@click.option("--workers", type=int, default=None, help="Local worker processes. Default: all cores.")
@click.option("--scheduler", metavar="ADDRESS", help="Run the chunks on a Dask distributed cluster (tcp://host:8786); needs the 'distributed' extra.")
@click.option("--connect-timeout", type=float, default=30.0, show_default=True, help="With --scheduler: seconds to wait for the scheduler.")
@click.option("--max-candidates", type=int, default=100_000, show_default=True, help="Enumerate the space when it holds at most this many sequences; else search it.")
@click.option("--budget", type=int, default=None, help="Evolutionary search: evaluate at most this many distinct arms. Default 2000.")
@click.option("--stall", type=int, default=None, metavar="G",
              help="Evolutionary search: stop after G generations in a row without a new distinct arm. Default 20.")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the evolutionary search and of the IK restarts.")
@click.option("--strategy", type=click.Choice(["auto", "exhaustive", "evolutionary"]), default="auto", show_default=True, help="auto: exhaustive when the space holds at most --max-candidates sequences.")
@user_errors
def search(
    search_file: str,
    top: int,
    as_json: bool,
    output: str | None,
    resume: bool,
    write_top: tuple[int, str] | None,
    workers: int | None,
    scheduler: str | None,
    connect_timeout: float,
    max_candidates: int,
    budget: int | None,
    stall: int | None,
    seed: int,
    strategy: str,
) -> None:
    """Choose the arm for a task: rank module sequences of a catalog by how they meet the targets of SEARCH_FILE.

    Exit status: 0 an arm reaches every target, 3 none does (the ranking still
    shows the best), 2 invalid input, 130 interrupted or the Dask cluster lost (the
    output file keeps every finished candidate; continue with --resume).
    """
    from rmms_cli.design.search import Search
    from rmms_cli.design.space import load_search
    from rmms_cli.design.strategies import DEFAULT_BUDGET, DEFAULT_STALL, MAX_STALL, check_strategy

    _check_search_options(search_file, top, as_json, output, resume, write_top, workers, scheduler, connect_timeout,
                          max_candidates, budget, seed)
    _check_range("--stall", stall, 1, MAX_STALL)
    problem = load_search(search_file).with_seed(seed)
    check_strategy(problem.space.count(), strategy, max_candidates)  # before any output is opened
    _check_outputs(problem, output, write_top)
    k = max(top, write_top[0] if write_top else 0)
    layout = CandidateLayout(problem)
    to_stdout = output == "-"
    if to_stdout:
        output = None
    done = _kept(output, layout) if output is not None and resume and os.path.exists(output) else None
    progress = _Progress(enabled=True)
    executor = _executor(workers, scheduler, connect_timeout)
    run = Search(
        problem,
        executor,
        k=k,
        strategy=strategy,
        max_candidates=max_candidates,
        budget=DEFAULT_BUDGET if budget is None else budget,
        stall=DEFAULT_STALL if stall is None else stall,
        done=done,
        done_source=output,
        progress=progress,
    )
    progress.search = run
    interrupted = _run_search_on(run, executor, progress, layout, search_file, output, resume, to_stdout)
    _report(run, problem, top, as_json, output, write_top, interrupted, to_stdout)
    if interrupted is not None:
        click.get_current_context().exit(EXIT_INTERRUPTED)
    if not run.any_reaches_all():
        click.get_current_context().exit(EXIT_NOT_CONVERGED)


def _check_search_options(search_file: str, top: int, as_json: bool, output: str | None, resume: bool,
                          write_top: tuple[int, str] | None, workers: int | None, scheduler: str | None,
                          connect_timeout: float, max_candidates: int, budget: int | None, seed: int) -> None:
    """Every option within its bounds, and the combinations that make sense (in the order of the help text)."""
    from rmms_cli.design.strategies import MAX_BUDGET, MAX_MAX_CANDIDATES

    _check_range("--top", top, 1, MAX_TOP)
    if workers is not None and not 1 <= workers <= max_workers():
        raise RmmsInputError(f"expected an integer from 1 to {max_workers()} ({WORKERS_PER_CORE} x the {os.cpu_count() or 1} cores "
                             f"of this machine), got {workers}", source="--workers")
    _check_range("--max-candidates", max_candidates, 1, MAX_MAX_CANDIDATES)
    _check_range("--budget", budget, 1, MAX_BUDGET)
    _check_range("--seed", seed, 0, MAX_SEED)
    if not 0.1 <= connect_timeout <= MAX_CONNECT_TIMEOUT:
        raise RmmsInputError(f"expected seconds from 0.1 to {MAX_CONNECT_TIMEOUT:g}, got {connect_timeout:g}", source="--connect-timeout")
    if write_top is not None:
        _check_range("--write-top", write_top[0], 1, MAX_TOP)
    if resume and output in (None, "-"):
        raise UserError("--resume needs -o/--output FILE (the output file of the search to continue)")
    if output == "-" and as_json:
        raise UserError("-o - writes the candidates on stdout, where --json would print the ranking; give -o a file name")
    if write_top is not None and write_top[1] == "-":
        raise UserError("--write-top K DIR writes assembly files into the directory DIR; - (stdout) is not one")
    if workers is not None and scheduler is not None:
        raise UserError("--workers and --scheduler do not go together (a cluster has its own workers)")
    if output not in (None, "-") and os.path.isdir(output):
        raise RmmsInputError("is a directory, expected an output file name", source=output)
    if output not in (None, "-") and os.path.exists(output) and os.path.exists(search_file) and os.path.samefile(output, search_file):
        raise UserError(f"{output}: the output file is the search file")


def _run_search_on(run: Search, executor: InlineExecutor | ProcessExecutor | DaskExecutor, progress: _Progress,
                   layout: CandidateLayout, search_file: str, output: str | None, resume: bool, to_stdout: bool) -> int | None:
    """:func:`_run_search`; a Dask cluster lost mid-run is a stop like an interrupt (exit 130), told in one line."""
    from rmms_cli.design.dask_executor import ClusterLost

    try:
        return _run_search(run, executor, progress, layout, search_file, output, resume, to_stdout)
    except ClusterLost as exc:
        if output:
            kept = f"every finished candidate is kept in {output}: continue with --resume"
        else:
            kept = "the finished candidates are on stdout" if to_stdout else "nothing was kept (no -o FILE)"
        raise _Stopped(f"--scheduler: {exc}; {kept}") from None


def _run_search(run: Search, executor: InlineExecutor | ProcessExecutor | DaskExecutor, progress: _Progress, layout: CandidateLayout, search_file: str,
                output: str | None, resume: bool, to_stdout: bool = False) -> int | None:
    """Evaluate the candidates (into the output file, or stdout with ``to_stdout``, through the batch runner); the
    signal number that interrupted the run (0: named by the runner's summary), or None."""
    interrupted: int | None = None

    def chunks() -> Iterator[Chunk]:
        position = 0
        for pairs in run.records():
            position += len(pairs)
            yield Chunk([arm.code for arm, _ in pairs], [None] * len(pairs), pairs, [], position)

    cancel = True
    try:
        if output is not None or to_stdout:
            spec = BatchSpec(
                source=chunks(),
                compute=lambda chunk: chunk.values,
                layout=layout,
                output=output,
                input_name=search_file,
                resume=resume,
                ordered=False,
                noun=("candidate", "candidates"),
                key_label="candidates",
            )
            code = run_batch(spec)
            if code == EXIT_INTERRUPTED:
                interrupted = 0  # the runner's summary line names the signal
            elif code == EXIT_INVALID:  # the output could not be written: the runner said so; no ranking of a partial search
                click.get_current_context().exit(EXIT_INVALID)
        else:
            with _SignalGuard():
                try:
                    for _ in chunks():
                        pass
                except BatchInterrupted as exc:
                    interrupted = exc.signum
        cancel = interrupted is not None
    finally:
        progress.close()
        with contextlib.suppress(BatchInterrupted):
            executor.close(cancel=cancel)
    return interrupted


def _report(run: Search, problem: SearchProblem, top: int, as_json: bool, output: str | None,
            write_top: tuple[int, str] | None, interrupted: int | None, to_stdout: bool = False) -> None:
    """The ranking (a table, or JSON Lines; on stderr when stdout carries the candidates), the --write-top files and
    the summary lines on stderr."""
    from rmms_cli.design.records import dumps, to_record

    if output is not None and run.done and interrupted is None:
        note(
            f"Warning: {len(run.done)} candidate(s) of {output} were not proposed by this search (another --seed or "
            "--budget?); they stay in the file and are left out of the ranking"
        )
    ranking = run.ranking(top)
    if as_json:
        for rank, arm in enumerate(ranking, 1):
            assert arm.result is not None  # the ranking holds scored arms
            record = to_record(problem, arm.code, arm.result, arm.duplicates)
            click.echo(dumps({"rank": rank, **record}))
    else:
        exhaustive = run.stats.strategy == "exhaustive"  # an evolutionary search folds arms it may not evaluate
        what, count = ("arms", run.stats.distinct) if exhaustive else ("arms evaluated", run.stats.evaluated)
        title = (f"{problem.name}: best {len(ranking)} of {count:,} {what} "
                 f"(objective: {', '.join(problem.objective)})")
        out = console(stderr=to_stdout)
        print_table(out, _table(run, ranking, title))
    if write_top is not None and interrupted is None:
        paths = _write_top(run, write_top[0], write_top[1])
        note(f"wrote {len(paths)} assembly file{'s' if len(paths) != 1 else ''} to {write_top[1]}")
    for line in _summary(run, interrupted):
        note(line)
    if run.stats.evaluated > run.stats.analytic:  # some arms were solved numerically
        note_numpy_backend()
