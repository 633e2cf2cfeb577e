"""A signal at any moment of start-up ends ``rmms`` cleanly (issue 20): a sweep of SIGINT and SIGTERM over 0-300 ms.

The console entry point (``rmms_cli.__main__``) installs its handlers with the C signal module before it
imports anything else of the package; ``rmms_cli/__init__.py`` imports nothing heavy. So a signal sent at
any time after the process starts either kills the interpreter before the handlers exist (death by the
signal, nothing printed), or ends the command with one line and status 130; never a traceback through
rmms's code. Before that, a SIGINT can land while Python itself is starting (importing ``site``, or
``runpy`` finding the package): Python then ends with its own report ("Fatal Python error:
init_import_site", or a KeyboardInterrupt through ``runpy``), which names none of rmms's files and which no code of a package can prevent; the sweep counts those apart.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / "configs" / "rmms_6dof.yaml"
#: 0 to 300 ms after the process starts, in steps of 5 ms (the issue's sweep).
DELAYS_MS = range(0, 301, 5)


def _env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO / "src") + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _interrupted(sig: signal.Signals, delay: float) -> tuple[int, str]:
    proc = subprocess.Popen([sys.executable, "-m", "rmms_cli", "dh", str(CONFIG)], env=_env(),
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    time.sleep(delay)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    return proc.returncode, err


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_anywhere_in_start_up_is_130_or_death_by_it_never_a_traceback(sig: signal.Signals) -> None:
    outcomes: dict[str, int] = {}
    for ms in DELAYS_MS:
        code, err = _interrupted(sig, ms / 1000)
        assert "rmms_cli" not in err and "Exception ignored" not in err, (ms, err)
        lines = err.strip().splitlines()
        if lines and (lines[0].startswith("Fatal Python error: init_import_site") or lines[-1] == "KeyboardInterrupt"):
            # Python's own start-up (site, .pth files of installed packages, runpy), before the package: no frame
            # in rmms_cli's files (checked above)
            assert sig == signal.SIGINT and code != 0, (ms, code, err)
            outcomes["python"] = outcomes.get("python", 0) + 1
        elif code == -sig:  # before the handlers: the interpreter dies by the signal, silently
            assert not lines, (ms, err)
            outcomes["killed"] = outcomes.get("killed", 0) + 1
        elif code == 130:
            assert "Traceback" not in err and len(lines) == 1 and lines[0].startswith(f"Interrupted by {sig.name}"), (ms, err)
            outcomes["130"] = outcomes.get("130", 0) + 1
        else:
            assert code == 0, (ms, code, err)  # finished before the signal (a fast machine)
            outcomes["done"] = outcomes.get("done", 0) + 1
    assert outcomes.get("130", 0) > 0, outcomes  # the sweep reaches the handlers


#: A search that outlasts the delays (about 14 s with 2 workers on a quiet machine with numba's cache warm;
#: the tiny search, 2.8 s then, ended before most of the signals, and the test failed on a fast machine).
SEARCH = REPO / "configs" / "search_shelf.yaml"
#: Seconds after the start of a ``--workers 2`` search: imports, pool start-up, the run.
SEARCH_DELAYS = [0.25 + 0.75 * k for k in range(9)]


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # pragma: no cover - a process of the group we may not signal still exists
        return True
    return True


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_at_any_phase_of_a_parallel_search_is_130_within_10_s_and_leaves_no_process(tmp_path, sig) -> None:
    """The search runs in a session of its own, so that every worker it starts is in its process group."""
    codes = []
    for delay in SEARCH_DELAYS:
        out = tmp_path / f"out-{delay}.jsonl"
        proc = subprocess.Popen([sys.executable, "-m", "rmms_cli", "search", str(SEARCH), "--workers", "2", "-o", str(out)],
                                env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True)
        time.sleep(delay)
        sent = time.monotonic()
        proc.send_signal(sig)
        try:
            _, err = proc.communicate(timeout=10)
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
        took = time.monotonic() - sent
        deadline = time.monotonic() + 5  # a worker may take a moment to see its parent gone
        while _group_alive(proc.pid) and time.monotonic() < deadline:
            time.sleep(0.05)
        alive = _group_alive(proc.pid)
        if alive:
            os.killpg(proc.pid, signal.SIGKILL)
        assert not alive, f"a process of the search survived a {sig.name} at {delay} s"
        assert "rmms_cli" not in err and "Traceback" not in err and "Exception ignored" not in err, (delay, err)
        assert proc.returncode in (130, 0), (delay, proc.returncode, err)  # 0: the search had ended
        assert took < 10, (delay, took)
        codes.append(proc.returncode)
    assert codes.count(130) >= len(codes) // 2, codes  # most signals land while it runs


def test_after_the_command_a_signal_takes_its_default_action() -> None:
    """Once ``run`` has its status, SIGINT/SIGTERM are back to their defaults: a signal during Python's shutdown kills the
    process (as the batch start-up test allows) instead of raising where nothing catches it ("Exception ignored",
    a traceback through process/signals, seen in CI when a SIGTERM came just after a run had finished)."""
    code = (
        "import signal, rmms_cli.__main__ as m\n"
        "try:\n    m.run(['--version'])\nexcept SystemExit:\n    pass\n"
        "print(signal.getsignal(signal.SIGINT) is signal.SIG_DFL, signal.getsignal(signal.SIGTERM) is signal.SIG_DFL)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], env=_env(), capture_output=True, text=True, timeout=60, check=True)
    assert out.stdout.strip().splitlines()[-1] == "True True", out.stdout
