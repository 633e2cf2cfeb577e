"""The batch runner: input chunks in, whole result lines out, safe against signals, resumable.

One :class:`BatchSpec` describes a run: where the items come from (an iterator
of :class:`Chunk`: the rows of a file, or generated candidates), how a chunk
is computed, how results become lines (an
:class:`~rmms_cli.batch.outputs.OutputLayout`), the output file, and the words
and exit status of the summary. :func:`run_batch` does the rest, the same way
for every batch command (``rmms fk --q-file``, ``rmms ik --targets``, the
design search's ``-o FILE.jsonl``):

* Items are computed and written chunk by chunk; each chunk is written as whole
  lines and flushed as soon as it is done, so memory does not grow with the
  input and every finished result is on disk.
* SIGINT and SIGTERM stop the run cleanly: the chunk being written is finished
  (a line is never cut), the chunk being computed is dropped, a one-line
  summary goes to stderr and the exit status is 130.
* ``resume``: the complete lines already in the output are kept; each must be a
  result line of this layout, and each kept item is checked against the input
  (its key, and its digest when the layout can tell it); those items are
  skipped without recomputing and the rest is appended. With ``ordered`` (file
  rows) the kept items are the first items of the input, in order; otherwise
  (generated candidates, results that come back in any order) they may be any
  subset, and an item is never written twice.

Exit status: 0 done, 2 invalid input (with ``on_error="fail"`` the first bad
item; with ``"skip"`` only when no item at all was valid), 130 interrupted, or
what :attr:`BatchSpec.status` says for a finished run (``rmms ik``: 3 when a
target was not reached), 141 when the reader of stdout went away.
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Callable, Hashable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from operator import itemgetter
from types import TracebackType
from typing import Any, Protocol

import numpy as np

from rmms_cli.batch.outputs import (
    DoneLine,
    ExistingOutput,
    OutputFile,
    OutputLayout,
    done_lines,
    io_error_text,
    scan_output,
)
from rmms_cli.errors import EXIT_INTERRUPTED, EXIT_INVALID, EXIT_OK, RmmsInputError
from rmms_cli.process import signals, streams
from rmms_cli.process.signals import Interrupted

#: Items computed (and written) together.
DEFAULT_CHUNK_SIZE = 256
#: Largest accepted ``chunk_size``.
MAX_CHUNK_SIZE = 100_000
#: Bad items listed one by one in the final report of ``on_error="skip"`` (the rest are counted).
MAX_REPORTED_BAD_ROWS = 20


#: Raised inside a batch run by SIGINT/SIGTERM (the name of rmms 0.1; see :class:`rmms_cli.process.signals.Interrupted`).
BatchInterrupted = Interrupted


class _SignalGuard:
    """SIGINT/SIGTERM raise :class:`Interrupted` inside the block, except in :meth:`protect` (for loops that are
    not a :func:`run_batch`, such as ``rmms search``); the same mechanism, :mod:`rmms_cli.process.signals`."""

    def __enter__(self) -> _SignalGuard:
        self._block = signals.handled()
        self._block.__enter__()
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> bool | None:
        return self._block.__exit__(exc_type, exc, tb)

    @staticmethod
    def protect() -> contextlib.AbstractContextManager[None]:
        """A block that a signal must not cut (writing lines): the signal is raised when it ends."""
        return signals.protect()


# ----------------------------------------------------------------------------------------------
# What a run is made of


def _take(values: Any, index: Sequence[int]) -> Any:
    if isinstance(values, np.ndarray):
        return values[np.asarray(index, dtype=np.intp)]
    return [values[i] for i in index]


@dataclass
class Chunk:
    """A stretch of input items, ready to compute.

    keys
        The stable identity of each item (file rows: the input line number; a
        design candidate: its canonical form). Written into every output line.
    digests
        A fingerprint of each item's input (:func:`rmms_cli.batch.inputs.row_digests`),
        compared with the kept lines on ``--resume``; None entries are not checked.
    values
        What :attr:`BatchSpec.compute` gets for these items: an array whose first
        axis is the item, or a list.
    bad
        ``(key, error)`` of the items of this stretch that could not be read
        (reported or skipped according to ``on_error``).
    position
        How far into the input this stretch ends (file rows: the bytes read, or
        the last line number when the input's size is unknown), for the progress bar.
    """

    keys: list[Any]  # hashable, of one ordered kind (list: invariant, so list[int] of a file and list[str] of a search both fit)
    digests: Sequence[str | None]
    values: Any
    bad: Sequence[tuple[Hashable, RmmsInputError]] = field(default_factory=list)
    position: int = 0

    def __len__(self) -> int:
        return len(self.keys)

    def take(self, index: Sequence[int]) -> Chunk:
        """The chunk of the items at ``index`` (without the bad ones)."""
        return Chunk([self.keys[i] for i in index], [self.digests[i] for i in index], _take(self.values, index), [], self.position)


def chunks_of(items: Iterable[tuple[Hashable, str | None, Any]], size: int, stack: bool = False) -> Iterator[Chunk]:
    """Chunks of ``size`` items from a stream of ``(key, digest, value)`` (for generated inputs).

    ``stack``: the values of a chunk become one numpy array (``np.stack``), else a list.
    """
    keys: list[Hashable] = []
    digests: list[str | None] = []
    values: list[Any] = []
    position = 0
    for key, digest, value in items:
        keys.append(key)
        digests.append(digest)
        values.append(value)
        position += 1
        if len(keys) == size:
            yield Chunk(keys, digests, np.stack(values) if stack else values, [], position)
            keys, digests, values = [], [], []
    if keys:
        yield Chunk(keys, digests, np.stack(values) if stack else values, [], position)


@dataclass
class RunStats:
    """The tallies of one run, for the summary line and the exit status."""

    written: int = 0
    kept: int = 0
    bad: int = 0
    bad_messages: list[str] = field(default_factory=list)
    #: Named counts over every written and kept item (see :attr:`BatchSpec.tally`).
    counts: dict[str, int] = field(default_factory=dict)
    interrupted: int | None = None

    @property
    def total(self) -> int:
        """Items in the output at the end: written now and kept from before."""
        return self.written + self.kept

    def add(self, counts: dict[str, int]) -> None:
        for name, count in counts.items():
            self.counts[name] = self.counts.get(name, 0) + int(count)


class ProgressDisplay(Protocol):
    """A progress display of a batch run (see :attr:`BatchSpec.progress`)."""

    def advance(self, position: int) -> None:
        """The run is at ``position`` (the :attr:`Chunk.position` of the chunk just done)."""

    def close(self) -> None:
        """The run ended (finished, failed or interrupted); called once."""


#: ``(total, label) -> display``: a progress display for a run expected to end at position ``total`` (None: unknown).
StartProgress = Callable[[int | None, str], ProgressDisplay]


@dataclass
class BatchSpec:
    """Everything one batch run needs (see the module docstring).

    Attributes
    ----------
    source
        The input, chunk by chunk (:class:`Chunk`). File rows: read and parsed
        lazily, so a run starts at once and memory stays flat.
    compute
        ``chunk -> results``: one result per item of the chunk, in a form
        ``layout.format`` takes (a list of dicts, a dict of arrays, ...).
    layout
        How results become lines and how existing lines are read back.
    output
        Output file name; None writes to stdout.
    input_name
        What to call the input in messages (the input file's name).
    resume
        Keep and check the complete lines already in ``output``, skip their items.
    on_error
        ``"fail"``: the first bad item is an error (exit 2); ``"skip"``: bad items
        are left out and listed on stderr at the end.
    ordered
        The items come in increasing key order and results are written in that
        order (file rows): kept lines must be the first items of the input.
        False: kept items may be any of the input's items (generated candidates).
    noun
        Singular and plural of an item in the summary (``("row", "rows")``).
    tally
        ``results -> {name: count}``, summed over the run into
        :attr:`RunStats.counts` (kept lines add what their layout's ``scan`` says).
    summary
        ``stats -> [parts]``: what the summary line says besides the counts of
        written, kept and bad items (``"390 of 400 converged"``).
    status
        ``stats -> exit status`` of a run that finished (default 0).
    mismatch
        What differs when a kept line's digest is not the input's (``"this row's q"``).
    progress
        ``(total, label) -> display``: starts a progress display (:class:`ProgressDisplay`)
        when the run starts; None (the default): no display. The command line passes a rich
        bar on stderr (:func:`rmms_cli.cli.progress.progress_bar`); the library draws nothing.
    progress_total
        ``() -> int | None``: the expected final :attr:`Chunk.position`, asked only
        when there is a display.
    progress_label
        The display's label.
    key_label
        What the keys are called in internal-error messages (``"lines"``).
    resumable
        Whether the command has ``--resume`` (the interrupted summary then says to use it).
    """

    source: Iterable[Chunk]
    compute: Callable[[Chunk], Any]
    layout: OutputLayout
    output: str | None = None
    input_name: str = "the input"
    resume: bool = False
    on_error: str = "fail"
    ordered: bool = True
    noun: tuple[str, str] = ("row", "rows")
    tally: Callable[[Any], dict[str, int]] | None = None
    summary: Callable[[RunStats], list[str]] | None = None
    status: Callable[[RunStats], int] | None = None
    mismatch: str = "this item's input"
    progress: StartProgress | None = None
    progress_total: Callable[[], int | None] | None = None
    progress_label: str = "rows"
    key_label: str = "lines"
    resumable: bool = True


def check_options(on_error: str, chunk_size: int, resume: bool, output: str | None, inp: str | None) -> None:
    """The options every batch command shares; raises RmmsInputError naming the option."""
    if on_error not in ("fail", "skip"):
        raise RmmsInputError(f"expected 'fail' or 'skip', got {on_error!r}", source="--on-error")
    if isinstance(chunk_size, bool) or not isinstance(chunk_size, int) or not 1 <= chunk_size <= MAX_CHUNK_SIZE:
        raise RmmsInputError(f"expected an integer from 1 to {MAX_CHUNK_SIZE}, got {chunk_size!r}", source="--chunk-size")
    if resume and output is None:
        raise RmmsInputError("needs -o/--output FILE (the output file of the run to continue)", source="--resume")
    if output is not None:
        # The one output check (rmms_cli.process.files): not the input file, the config, its catalog or another
        # output of the run (hard links and symlinks included), not a directory, not written through a link.
        from rmms_cli.process.files import RunFiles

        run = RunFiles.current() or RunFiles()
        run.input(inp, "a file of rows")
        run.output(output, "-o/--output")


# ----------------------------------------------------------------------------------------------
# Progress and summary


class _NoProgress:
    def advance(self, position: int) -> None:
        pass

    def close(self) -> None:
        pass


def _start_progress(spec: BatchSpec) -> ProgressDisplay:
    if spec.progress is None:
        return _NoProgress()
    return spec.progress(spec.progress_total() if spec.progress_total is not None else None, spec.progress_label)


def summary_parts(spec: BatchSpec, stats: RunStats) -> list[str]:
    """The parts of the summary line: written (to where), kept, the job's own counts, bad skipped."""
    where = f" to {spec.output}" if spec.output else ""
    parts = [f"{stats.written} {spec.noun[stats.written != 1]} written{where}"]
    if stats.kept:
        parts.append(f"{stats.kept} kept from before (--resume)")
    if spec.summary is not None:
        parts.extend(spec.summary(stats))
    if stats.bad:
        parts.append(f"{stats.bad} bad skipped")
    return parts


def interrupted_line(spec: BatchSpec, stats: RunStats, signum: int) -> str:
    """``Interrupted by SIGINT: 47616 rows written to many.jsonl; run again with --resume to continue``."""
    again = " run again with --resume to continue" if spec.output and spec.resumable else ""
    return f"Interrupted by {signals.signal_name(signum)}: {'; '.join(summary_parts(spec, stats))};{again}".rstrip(";")


def interrupt_reporter(spec: BatchSpec) -> signals.Reporter:
    """What a batch command prints when a signal stops it before its run started (nothing written yet)."""

    def report(signum: int) -> int:
        print(interrupted_line(spec, RunStats(), signum), file=sys.stderr)
        return EXIT_INTERRUPTED

    return report


def _report(spec: BatchSpec, stats: RunStats) -> int:
    err = sys.stderr
    if stats.bad:
        print(f"Skipped {stats.bad} bad {spec.noun[stats.bad != 1]}:", file=err)
        for msg in stats.bad_messages:
            print(f"  {msg}", file=err)
        if stats.bad > len(stats.bad_messages):
            print(f"  ... and {stats.bad - len(stats.bad_messages)} more", file=err)
    if stats.interrupted is not None:
        print(interrupted_line(spec, stats, stats.interrupted), file=err)
        return EXIT_INTERRUPTED
    print(f"Done: {'; '.join(summary_parts(spec, stats))}", file=err)
    if stats.bad and stats.total == 0:
        return EXIT_INVALID
    return spec.status(stats) if spec.status is not None else EXIT_OK


# ----------------------------------------------------------------------------------------------
# The engine


class _ResumeCheck:
    """Matches the input's items against the kept lines of the output (``--resume``)."""

    def __init__(self, spec: BatchSpec, done: ExistingOutput):
        self.spec = spec
        self.done = done
        output = spec.output
        self.lines: Iterator[tuple[int, DoneLine]] = (done_lines(output, spec.layout, done.keep_bytes) if done.rows and output is not None
                                                      else iter(()))
        self.expected = next(self.lines, None)  # ordered: the next kept line to meet in the input
        self.kept: dict[Hashable, tuple[int, str | None]] = {}
        if not spec.ordered:
            if self.expected is not None:
                self.kept[self.expected[1].key] = (self.expected[0], self.expected[1].digest)
            for lineno, line in self.lines:
                self.kept[line.key] = (lineno, line.digest)
            self.expected = None

    def _error(self, message: str, lineno: int | None = None) -> RmmsInputError:
        return RmmsInputError(f"cannot resume: {message}", source=self.spec.output, key_path=f"line {lineno}" if lineno else None)

    def _check_digest(self, lineno: int, kept: str | None, digest: str | None) -> None:
        if kept is not None and digest is not None and kept != digest:
            raise self._error(f"{self.spec.mismatch} differs from the input (the output was written for another input?)", lineno)

    def in_done(self, key: Hashable) -> bool:
        """Whether ``key`` is an item the output already holds (ordered: up to its last kept key)."""
        if self.spec.ordered:
            return bool(self.done.rows) and key <= self.done.last_key
        return key in self.kept

    def bad(self, key: Hashable) -> None:
        """A bad input item: an error when the output holds a result for it."""
        noun = self.spec.noun[0]
        if self.spec.ordered:
            if self.expected is not None and self.expected[1].key == key:
                raise self._error(f"the output holds {noun} {key}, which is not a valid {noun} of the input", self.expected[0])
        elif key in self.kept:
            raise self._error(f"the output holds {noun} {key}, which is not a valid {noun} of the input", self.kept[key][0])

    def skip(self, key: Hashable, digest: str | None) -> None:
        """A good input item that the output already holds: check that it is the same."""
        if self.spec.ordered:
            if self.expected is None or self.expected[1].key != key:
                raise self._error(
                    f"input {self.spec.input_name} {self.spec.key_label[:-1]} {key} is not in the output file "
                    "(the output was written for another input?)"
                )
            self._check_digest(self.expected[0], self.expected[1].digest, digest)
            self.expected = next(self.lines, None)
        else:
            lineno, kept = self.kept.pop(key)
            self._check_digest(lineno, kept, digest)

    def past_done(self) -> None:
        """The input goes on beyond the kept items, or ends: every kept line must have been met."""
        if self.spec.ordered and self.expected is not None:
            lineno, line = self.expected
            noun = self.spec.noun[0]
            raise self._error(f"the output holds {noun} {line.key}, which is not a {noun} of the input {self.spec.input_name}", lineno)


class _WriteFailed(Exception):
    def __init__(self, error: OSError):
        super().__init__(error)
        self.error = error


def _write_failed(spec: BatchSpec, stats: RunStats, error: OSError) -> int:
    """One line for a write error of the output, and the exit status (2; 141 for a reader of stdout that went away)."""
    rows = f"{stats.written} {spec.noun[stats.written != 1]} written"
    if spec.output is None:
        if not hasattr(error, "rmms_stream"):
            error.rmms_stream = "stdout"  # type: ignore[attr-defined]
        code = streams.write_failed(error, what=rows)
        return code if code is not None else EXIT_INVALID
    print(f"Error: {spec.output}: cannot write: {io_error_text(error)} ({rows}; run again with --resume to continue)", file=sys.stderr)
    return EXIT_INVALID


def _events(chunk: Chunk) -> list[tuple[Hashable, int, RmmsInputError | None]]:
    """The good and bad items of a chunk in key order: (key, index of a good item or -1, error of a bad one)."""
    events: list[tuple[Hashable, int, RmmsInputError | None]] = [(k, i, None) for i, k in enumerate(chunk.keys)]
    if chunk.bad:
        events += [(k, -1, e) for k, e in chunk.bad]
        events.sort(key=itemgetter(0))  # the keys of one input are of one ordered kind (line numbers, candidate codes)
    return events


def run_batch(spec: BatchSpec) -> int:
    """Run a batch (see the module docstring); returns the exit status.

    Raises
    ------
    RmmsInputError
        A bad item with ``on_error="fail"``, an output file that another run
        holds, or one that does not belong to this input with ``resume``
        (refused before anything in it changes).
    """
    if spec.on_error not in ("fail", "skip"):
        raise RmmsInputError(f"expected 'fail' or 'skip', got {spec.on_error!r}", source="--on-error")
    if spec.resume and spec.output is None:
        raise RmmsInputError("needs -o/--output FILE (the output file of the run to continue)", source="--resume")
    layout = spec.layout
    stats = RunStats()
    out: OutputFile | None = None
    bar: ProgressDisplay | None = None
    try:
        with signals.handled():
            try:
                out = OutputFile.open(spec.output, spec.resume)
                done = ExistingOutput()
                if spec.resume and spec.output is not None:  # (run_batch refused a --resume without -o above)
                    done = scan_output(spec.output, layout, ordered=spec.ordered)
                else:
                    out.begin(0)
                stats.kept = done.rows
                stats.add(done.counts)
                check = _ResumeCheck(spec, done)
                bar = _start_progress(spec)
                written_keys: set[Hashable] | None = None if spec.ordered else set()

                def start() -> None:
                    if not out.begun:
                        out.begin(done.keep_bytes)
                    header = layout.header()
                    if layout.csv and header is not None and not done.has_header:
                        done.has_header = True
                        _write(out, header, stats, 0, None)

                if not spec.resume:
                    start()

                def bad_item(key: Hashable, exc: RmmsInputError) -> None:
                    check.bad(key)
                    if spec.on_error == "fail":
                        raise exc
                    stats.bad += 1
                    if len(stats.bad_messages) < MAX_REPORTED_BAD_ROWS:
                        stats.bad_messages.append(str(exc))

                for chunk in spec.source:
                    keep: list[int] = []
                    for key, i, err in _events(chunk):
                        if err is not None:
                            bad_item(key, err)
                        elif check.in_done(key):
                            check.skip(key, chunk.digests[i])
                        elif written_keys is not None and key in written_keys:
                            continue  # never write an item twice
                        else:
                            if not keep:
                                check.past_done()
                            keep.append(i)
                    if keep:
                        todo = chunk if len(keep) == len(chunk) else chunk.take(keep)
                        results = spec.compute(todo)
                        if len(results) != len(todo) and not isinstance(results, dict):
                            raise RuntimeError(f"internal error: {len(results)} results for {len(todo)} items")
                        try:
                            text = layout.format(todo, results)
                        except (ValueError, TypeError) as exc:
                            raise RuntimeError(
                                f"internal error: a result in {spec.key_label} {todo.keys[0]}-{todo.keys[-1]} is not finite or not JSON ({exc})"
                            ) from None
                        counts = spec.tally(results) if spec.tally is not None else {}
                        start()
                        _write(out, text, stats, len(todo), counts)
                        if written_keys is not None:
                            written_keys.update(todo.keys)
                    bar.advance(chunk.position)
                check.past_done()
                start()  # a finished --resume drops a partial last line even when nothing was left to do
            except Interrupted as exc:
                stats.interrupted = exc.signum
            except _WriteFailed as exc:
                return _write_failed(spec, stats, exc.error)
            finally:
                if bar is not None:
                    bar.close()
                if out is not None:
                    out.close()
        return _report(spec, stats)
    finally:
        signals.set_reporter(None)


def _write(out: OutputFile, text: str, stats: RunStats, items: int, counts: dict[str, int] | None) -> None:
    """Write whole lines; a signal meanwhile is raised after the counts are updated (see signals.protect)."""
    with signals.protect():
        try:
            out.write(text)
        except OSError as exc:
            raise _WriteFailed(exc) from None
        stats.written += items
        if counts:
            stats.add(counts)
