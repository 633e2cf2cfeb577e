"""The progress bar of the batch commands (``rmms fk --q-file``, ``rmms ik --targets``): rich, on stderr.

The batch runner (:mod:`rmms_cli.batch.runner`) draws nothing itself: a command passes
:func:`progress_bar` as :attr:`~rmms_cli.batch.runner.BatchSpec.progress`.
"""

from __future__ import annotations

import sys

from rich.console import Console
from rich.progress import Progress, TaskID


class _Bar:
    def __init__(self, total: int | None, label: str) -> None:
        self.bar: Progress | None = Progress(console=Console(stderr=True), transient=True)
        self.bar.start()
        self.task: TaskID = self.bar.add_task(label, total=total)

    def advance(self, position: int) -> None:
        if self.bar is not None:
            self.bar.update(self.task, completed=position)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.stop()
            self.bar = None


class _Nothing:
    def advance(self, position: int) -> None:
        pass

    def close(self) -> None:
        pass


def progress_bar(total: int | None, label: str) -> _Bar | _Nothing:
    """A transient rich progress bar on stderr when stderr is a terminal, else a display that shows nothing.

    Parameters
    ----------
    total
        The position at which the run ends (bytes or rows of the input), None when unknown.
    label
        The bar's label (``"rows"``).
    """
    if not sys.stderr.isatty():
        return _Nothing()
    return _Bar(total, label)
