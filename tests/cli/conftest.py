"""Fixtures of the command-line tests: the compiled tracking loop warmed before a subprocess runs ``rmms track``.

``rmms track`` runs numba's compiled loop by default (``--loop auto``). Its first run on an installation compiles it
(tens of seconds of CPU, once: numba's cache keeps it); a subprocess test with a timeout of its own would meet that
compile cold in a fresh CI environment. :func:`warm_track_loop` compiles it once per test session, under a file lock
so that two pytest workers do not compile it at the same time; after it a process loads the loop from numba's cache.
"""

from __future__ import annotations

import fcntl
import tempfile
from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def warm_track_loop() -> None:
    """The compiled tracking loop in numba's cache (nothing to do without numba: the numpy loop needs no compiling)."""
    try:
        from rmms_cli.ik import compiled_track
        from rmms_cli.ik.tracking import TrackOptions
    except ImportError:
        return
    if compiled_track.cache_problem() is not None:  # --loop auto runs numpy then: nothing to warm
        return
    lock = Path(tempfile.gettempdir()) / f"rmms-track-warm-{compiled_track.FINGERPRINT}.lock"
    with open(lock, "w") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)  # another worker compiling: wait, then load what it wrote
        compiled_track.warm_up(TrackOptions())
