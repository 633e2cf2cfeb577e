"""``rmms search --scheduler`` when the Dask side fails (issue 20): one line and a documented exit status, never a
traceback nor "Exception ignored in Client.__del__".

* an address whose scheme cannot work here (no backend, TLS without certificates, unknown, no host): exit 2
  before any work, the ``-o`` file not created;
* the scheduler of a real ``LocalCluster`` closed mid-search: exit 130 with one line, the finished candidates
  kept in ``-o``, and ``--resume`` on a new cluster finishes with the ranking of an undisturbed inline run;
* a worker process killed mid-search (of two, or the only one): its task runs again and the search ends with that
  same ranking.

Every run is ``python -m rmms_cli`` in a subprocess (what a user runs), with a timeout.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from tests.conftest import CONFIGS, REPO

distributed = pytest.importorskip("distributed", reason="the Dask tests need the 'distributed' extra (pip install '.[distributed]')")

SEARCH = CONFIGS / "search_tiny.yaml"
#: More than the arms of the tiny search: the whole ranking is compared.
TOP = "100"
#: Seconds a search subprocess may take (the tiny search takes a few seconds).
RUN_TIMEOUT = 120


def _env() -> dict:
    env = {k: v for k, v in os.environ.items() if not k.startswith("DASK_")}  # no TLS settings from outside
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _cmd(*args: object) -> list[str]:
    return [sys.executable, "-m", "rmms_cli", "search", str(SEARCH), "--top", TOP, "--json", *map(str, args)]


def _run(*args: object) -> subprocess.CompletedProcess:
    return subprocess.run(_cmd(*args), env=_env(), capture_output=True, text=True, timeout=RUN_TIMEOUT)


def _lines(path: Path) -> int:
    try:
        return path.read_bytes().count(b"\n")
    except FileNotFoundError:
        return 0


def _clean(stderr: str) -> None:
    assert "Traceback" not in stderr, stderr
    assert "Exception ignored" not in stderr, stderr


def _ranking(stdout: str) -> list[tuple]:
    """(sequence, reach, manipulability) of each rank, best first."""
    out = []
    for line in stdout.splitlines():
        rec = json.loads(line)
        out.append((json.dumps(rec["sequence"]), rec["reach"], rec["manipulability"]))
    return out


@pytest.fixture(scope="module")
def inline() -> list[tuple]:
    """The ranking of an undisturbed run in one process (the oracle: no Dask at all)."""
    r = _run("--workers", "1")
    assert r.returncode == 0, r.stderr
    ranking = _ranking(r.stdout)
    assert len(ranking) > 10
    return ranking


@contextlib.contextmanager
def _cluster(n_workers: int = 2):
    """A LocalCluster of worker processes on loopback (the scheduler in this process)."""
    cluster = distributed.LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                                       dashboard_address=":0")
    try:
        yield cluster
    finally:
        with contextlib.suppress(Exception):
            for w in list(cluster.workers.values()):
                if getattr(w, "pid", None):
                    with contextlib.suppress(ProcessLookupError):
                        os.kill(w.pid, signal.SIGKILL)
            cluster.close(timeout=5)


def _start(out: Path, address: str, *more: object) -> subprocess.Popen:
    return subprocess.Popen(_cmd("--scheduler", address, "-o", out, *more), env=_env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _wait_for_lines(p: subprocess.Popen, out: Path, n: int = 1, timeout: float = 60.0) -> int:
    deadline = time.monotonic() + timeout
    while _lines(out) < n:
        assert p.poll() is None, f"the search ended before writing {n} line(s): {p.communicate()}"
        assert time.monotonic() < deadline, "no output line in time"
        time.sleep(0.005)
    return _lines(out)


@pytest.mark.parametrize(
    "address, words",
    [
        ("ucx://127.0.0.1:8786", "ucx://"),  # no UCX backend installed
        ("tls://127.0.0.1:8786", "TLS certificates"),  # no certificates in the Dask configuration
        ("wss://127.0.0.1:8786", "TLS certificates"),
        ("foo://127.0.0.1:8786", "unknown address scheme"),
        ("tcp://", "scheme://host:port"),
        ("tcp://127.0.0.1:9", "cannot connect"),  # nothing listens: after --connect-timeout
    ],
)
def test_an_address_that_cannot_work_is_one_line_and_exit_2_before_any_work(tmp_path, address, words):
    out = tmp_path / "out.jsonl"
    t0 = time.monotonic()
    r = _run("--scheduler", address, "--connect-timeout", "1", "-o", out)
    elapsed = time.monotonic() - t0
    assert r.returncode == 2, r.stderr
    assert r.stdout == ""
    assert r.stderr.count("\n") == 1 and r.stderr.startswith("Error: --scheduler"), r.stderr
    assert words in r.stderr, r.stderr
    _clean(r.stderr)
    assert not out.exists()  # refused before the output was opened
    assert elapsed < 30, elapsed  # no reconnect wait (the search itself takes longer than the start-up)


def test_a_scheduler_without_workers_is_one_line_and_exit_2_after_the_connect_timeout(tmp_path):
    out = tmp_path / "out.jsonl"
    with _cluster(n_workers=0) as cluster:
        t0 = time.monotonic()
        r = _run("--scheduler", cluster.scheduler_address, "--connect-timeout", "2", "-o", out)
        elapsed = time.monotonic() - t0
    assert r.returncode == 2, r.stderr
    assert r.stderr.count("\n") == 1 and "--scheduler" in r.stderr and "no workers" in r.stderr, r.stderr
    _clean(r.stderr)
    assert not out.exists()
    assert elapsed < 30, elapsed  # not a wait for ever


def _close_scheduler_with_workers_frozen(cluster, pids: list[int]) -> None:
    """Close the scheduler (the workers and the client lose it) with the workers frozen meanwhile, so that the search
    cannot finish first (on a quiet machine the tiny search ends a few hundred ms after its first line)."""
    for pid in pids:
        os.kill(pid, signal.SIGSTOP)
    try:
        cluster.sync(cluster.scheduler.close)
    finally:
        for pid in pids:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGCONT)


def test_scheduler_closed_mid_search_stops_cleanly_and_resume_finishes_it(tmp_path, inline):
    out = tmp_path / "out.jsonl"
    with _cluster() as cluster:
        p = _start(out, cluster.scheduler_address)
        pids = [w.pid for w in cluster.workers.values() if getattr(w, "pid", None)]
        try:
            _wait_for_lines(p, out)
            _close_scheduler_with_workers_frozen(cluster, pids)
            t0 = time.monotonic()
            stdout, stderr = p.communicate(timeout=RUN_TIMEOUT)
            stopped_in = time.monotonic() - t0
        finally:
            if p.poll() is None:
                p.kill()
                p.communicate()
    assert p.returncode == 130, stderr
    assert stderr.count("\n") == 1, stderr
    assert "--scheduler" in stderr and "lost" in stderr and "--resume" in stderr and str(out) in stderr, stderr
    _clean(stderr)
    assert stdout == ""  # no ranking of a partial search
    assert stopped_in < 15, stopped_in  # no wait for distributed's reconnection timeout (30 s)
    kept = out.read_bytes()
    assert kept.endswith(b"\n") and 0 < kept.count(b"\n") < len(inline)  # whole lines, and the search was cut
    for line in kept.splitlines():
        json.loads(line)

    with _cluster() as cluster:
        r = subprocess.run(_cmd("--scheduler", cluster.scheduler_address, "-o", out, "--resume"), env=_env(),
                           capture_output=True, text=True, timeout=RUN_TIMEOUT)
    assert r.returncode == 0, r.stderr
    _clean(r.stderr)
    assert _ranking(r.stdout) == inline
    assert out.read_bytes().startswith(kept)  # the kept lines stay; the rest is added
    codes = [json.dumps(json.loads(line)["sequence"]) for line in out.read_text().splitlines()]
    assert len(codes) == len(set(codes)) == len(inline)  # every arm once


def test_scheduler_closed_mid_search_to_stdout_says_where_the_candidates_are(inline):
    """``-o -``: the candidates finished before the loss are whole lines on stdout, and the one line says so."""
    with _cluster() as cluster:
        p = subprocess.Popen([sys.executable, "-m", "rmms_cli", "search", str(SEARCH), "--scheduler", cluster.scheduler_address,
                              "-o", "-"], env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        guard = threading.Timer(RUN_TIMEOUT, p.kill)  # the readline below never waits for ever
        guard.start()
        try:
            assert p.stdout is not None  # (stdout=PIPE)
            pids = [w.pid for w in cluster.workers.values() if getattr(w, "pid", None)]
            first = p.stdout.readline()
            _close_scheduler_with_workers_frozen(cluster, pids)
            rest, stderr = p.communicate(timeout=RUN_TIMEOUT)
        finally:
            guard.cancel()
            if p.poll() is None:
                p.kill()
                p.communicate()
    assert p.returncode == 130, stderr
    assert stderr.count("\n") == 1 and "lost" in stderr and "stdout" in stderr, stderr
    _clean(stderr)
    lines = (first + rest).splitlines()
    assert 0 < len(lines) < len(inline)
    for line in lines:
        json.loads(line)


def _busy_worker_pid(cluster, timeout: float = 30.0) -> int:
    """The pid of a worker process that is running a task now."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for ws in list(cluster.scheduler.workers.values()):
            if ws.processing and ws.pid:
                return int(ws.pid)
        time.sleep(0.01)
    raise AssertionError("no worker was busy")


@pytest.mark.parametrize("n_workers", [2, 1])
def test_worker_killed_mid_search_gives_the_undisturbed_ranking(tmp_path, inline, n_workers):
    """Two workers: the other one holds the problem too, Dask runs the task again. One worker: the problem is
    lost with it; the executor scatters it again to the restarted worker and sends the tasks still out again."""
    out = tmp_path / "out.jsonl"
    with _cluster(n_workers) as cluster:
        p = _start(out, cluster.scheduler_address)
        try:
            # The first worker seen running a task (not after the first output line: on a loaded CI machine the
            # tiny search once had no task left running by then, and no worker was ever seen busy).
            pid = _busy_worker_pid(cluster)
            os.kill(pid, signal.SIGKILL)
            stdout, stderr = p.communicate(timeout=RUN_TIMEOUT)
        finally:
            if p.poll() is None:
                p.kill()
                p.communicate()
    assert p.returncode == 0, stderr
    _clean(stderr)
    assert _ranking(stdout) == inline
    codes = [json.dumps(json.loads(line)["sequence"]) for line in out.read_text().splitlines()]
    assert len(codes) == len(set(codes)) == len(inline)  # the re-run task counted once
