"""Bounds of ``rmms search`` (issue 20): every loop ends, every resource has a bound.

* The evolutionary search stops after ``--stall`` generations without a new distinct arm (default
  20), as well as at ``--budget``, and says why: a space of some 3e10 sequences that all fold into
  one arm (one joint and two links that are the identity) ends in seconds, exit 0.
* ``--strategy exhaustive`` on a space larger than ``--max-candidates`` is refused (exit 2, one
  line with the size and how to raise the bound) before any work; raising the bound runs it.
* ``--workers`` is at most 4 x the cores (exit 2, one line, above it).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rmms_cli.cli.cmd_search import WORKERS_PER_CORE, max_workers
from rmms_cli.design.space import load_search
from rmms_cli.design.strategies import DEFAULT_STALL
from rmms_cli.modular.assembly import modular_fk
from tests.conftest import REPO, run_cli
from tests.design.tiny import write_targets

SEARCH = """\
name: one_arm
units: {{length: m, angle: deg}}
modules:
  j: {{kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.05) Rot(x, -90)", Ju: "Rot(x, 90) Trans(0, 0, 0.05)", limits: [-150, 150]}}
  s1: {{kind: link, L: "Trans(0, 0, 0)"}}
  s2: {{kind: link, L: "Rot(z, 0)"}}
task: {{targets: targets.csv, task: position}}
space: {{joints: [1, 1], max_modules: {max_modules}}}
objective: [reach, manipulability, modules]
"""


def one_arm_search(directory: Path, max_modules: int = 30) -> Path:
    """A search whose every sequence (the joint among identity links) is one arm; its target is a pose of that arm."""
    path = directory / "search.yaml"
    path.write_text(SEARCH.format(max_modules=max_modules), encoding="utf-8")
    write_targets(directory / "targets.csv", np.eye(4)[None])
    problem = load_search(path)
    chain = problem.space.assembly((problem.space.element(0, 0),), problem.base, problem.tool).chain()
    write_targets(directory / "targets.csv", modular_fk(chain, np.array([[0.3]])))
    return path


def _rmms(*args) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    return subprocess.run([sys.executable, "-m", "rmms_cli", *map(str, args)], env=env, capture_output=True, text=True, timeout=120)


def _generations(stderr: str) -> int:
    line = next(x for x in stderr.splitlines() if x.startswith("evolutionary search"))
    return int(line.split(" generations")[0].rsplit(" ", 1)[1])


def test_a_space_that_folds_into_one_arm_ends_in_seconds_with_the_reason(tmp_path):
    path = one_arm_search(tmp_path)
    assert load_search(path).space.count() > 10**10  # far beyond any budget of sequences
    r = _rmms("search", path, "--workers", "1")  # the timeout of _rmms fails the test if it hangs
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr
    assert f"stopped: {DEFAULT_STALL} generations in a row without a new distinct arm (--stall)" in r.stderr
    assert "1 distinct arms" in r.stderr
    assert _generations(r.stderr) == DEFAULT_STALL + 1  # the first brought the arm, the next 20 nothing


def test_stall_option_and_budget_reason(tmp_path):
    path = one_arm_search(tmp_path)
    r = run_cli("search", path, "--workers", "1", "--stall", "3")
    assert r.exit_code == 0, r
    assert "stopped: 3 generations in a row without a new distinct arm (--stall)" in r.stderr
    assert _generations(r.stderr) == 4
    r = run_cli("search", path, "--workers", "1", "--budget", "1")
    assert r.exit_code == 0, r
    assert "stopped: the budget of 1 arms was evaluated" in r.stderr and _generations(r.stderr) == 1


@pytest.mark.parametrize("stall", ["0", "100001"])
def test_stall_out_of_bounds_is_one_line(tmp_path, stall):
    r = run_cli("search", one_arm_search(tmp_path), "--stall", stall)
    assert r.exit_code == 2 and r.stderr.count("\n") == 1 and "--stall" in r.stderr, r


def test_exhaustive_beyond_max_candidates_is_refused_until_the_bound_is_raised(tmp_path):
    path = one_arm_search(tmp_path, max_modules=3)
    size = load_search(path).space.count()  # 1 + 2 x 2 + 3 x 4 = 17 sequences with the joint among links
    assert size == 1 + 2 * 2 + 3 * 4
    out = tmp_path / "out.jsonl"
    r = run_cli("search", path, "--strategy", "exhaustive", "--max-candidates", str(size - 1), "-o", out, "--workers", "1")
    assert r.exit_code == 2, r
    assert r.stderr.count("\n") == 1 and f"holds {size} sequences" in r.stderr and "raise --max-candidates" in r.stderr, r.stderr
    assert not out.exists()  # refused before any output is opened
    r = run_cli("search", path, "--strategy", "exhaustive", "--max-candidates", str(size), "--workers", "1")
    assert r.exit_code == 0, r
    assert f"exhaustive search: {size} sequences (the whole space), 1 distinct arms" in r.stderr


def test_workers_are_bounded_by_a_multiple_of_the_cores(tmp_path):
    path = one_arm_search(tmp_path, max_modules=3)
    assert max_workers() == WORKERS_PER_CORE * (os.cpu_count() or 1)
    for n in (0, max_workers() + 1, 1024):
        r = run_cli("search", path, "--workers", str(n))
        assert r.exit_code == 2, r
        assert r.stderr.count("\n") == 1 and f"from 1 to {max_workers()}" in r.stderr and "cores" in r.stderr, r.stderr
    # the bound itself passes the check: the next refusal is the strategy's (before any worker is started)
    r = run_cli("search", path, "--workers", str(max_workers()), "--strategy", "exhaustive", "--max-candidates", "1")
    assert r.exit_code == 2 and "--max-candidates" in r.stderr and "--workers" not in r.stderr, r
