"""`rmms track --loop` (issue 24): numba's compiled loop by default, numpy's on request, the same rows; the cold start.

The compiled loop is compared with the numpy reference row by row on the example path through the command line
(the library's loops are compared step by step in tests/ik/test_track_compiled.py); a cache numba cannot keep
makes the default loop numpy's, said once; ``--warm-up`` compiles the loop ahead.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from tests.conftest import CONFIGS, REPO, run_cli

SEVEN = CONFIGS / "rmms_7dof.yaml"
PATH = REPO / "examples" / "path.csv"
Q0 = "0 30 0 60 0 45 0"
NUMBERS = ("t", "position_error", "orientation_error", "manipulability", "lambda", "max_joint_step")


def _rows(*extra: str, env: dict | None = None) -> tuple[list[dict], str]:
    res = subprocess.run([sys.executable, "-m", "rmms_cli", "track", str(SEVEN), "--path", str(PATH), "--q0", Q0, *extra],
                         capture_output=True, text=True, timeout=600, env={**os.environ, **(env or {})}, cwd=REPO)
    assert res.returncode == 0, res.stderr
    return [json.loads(line) for line in res.stdout.splitlines()], res.stderr


def _assert_same(a: list[dict], b: list[dict]) -> None:
    assert len(a) == len(b) and [r["index"] for r in a] == [r["index"] for r in b]
    for ra, rb in zip(a, b):
        assert (ra["waypoint"], ra["converged"], ra["iterations"]) == (rb["waypoint"], rb["converged"], rb["iterations"])
        np.testing.assert_allclose(ra["q"], rb["q"], rtol=0, atol=1e-12)
        for key in NUMBERS:
            assert abs(ra[key] - rb[key]) <= 1e-12, (key, ra[key], rb[key])


@pytest.mark.parametrize("null_space", ["none", "limits", "manipulability"])
def test_the_default_loop_gives_the_rows_of_the_numpy_loop(null_space, warm_track_loop):
    pytest.importorskip("numba")
    env = {"RMMS_IK_BACKEND": "auto"}
    default, err = _rows("--null-space", null_space, env=env)
    numba, _ = _rows("--null-space", null_space, "--loop", "numba", env=env)
    numpy_rows, _ = _rows("--null-space", null_space, "--loop", "numpy", env=env)
    assert "compiling" not in err  # warmed: loaded from numba's cache
    _assert_same(default, numpy_rows)
    _assert_same(numba, numpy_rows)


def test_a_cache_numba_cannot_keep_makes_the_default_loop_numpy_said_once(tmp_path):
    pytest.importorskip("numba")
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    env = {"RMMS_IK_BACKEND": "auto", "NUMBA_CACHE_DIR": str(blocker / "cache")}  # under a file: no directory there
    rows, err = _rows(env=env)
    notes = [line for line in err.splitlines() if "tracking loop" in line]
    assert len(notes) == 1 and "the numpy loop runs" in notes[0] and "compiling" not in err, err
    reference, _ = _rows("--loop", "numpy")
    _assert_same(rows, reference)


def test_rmms_ik_backend_numpy_keeps_the_default_loop_on_numpy_without_a_word():
    rows, err = _rows(env={"RMMS_IK_BACKEND": "numpy"})
    assert "numba" not in err and "compil" not in err, err
    assert len(rows) == 181


def test_warm_up_compiles_or_loads_the_loop_and_exits(warm_track_loop):
    pytest.importorskip("numba")
    res = run_cli("track", "--warm-up")
    assert res.exit_code == 0 and "the tracking loop is compiled and cached" in res.stderr, res
    from rmms_cli.ik import compiled_track

    assert compiled_track.is_cached()


def test_loop_numba_without_numba_is_exit_2_one_line():
    """numba blocked from importing in a subprocess: --loop numba refuses in one line, --loop auto runs numpy."""
    block = ("import sys, runpy; sys.modules['numba'] = None; sys.argv = ['rmms'] + sys.argv[1:]; "
             "runpy.run_module('rmms_cli', run_name='__main__')")
    base = [sys.executable, "-c", block, "track", str(SEVEN), "--line", "0.5 0 0.4 180 0 0", "0.5 0.01 0.4 180 0 0"]
    env = {k: v for k, v in os.environ.items() if k != "RMMS_IK_BACKEND"}
    strict = subprocess.run([*base, "--loop", "numba"], capture_output=True, text=True, timeout=300, env=env)
    assert strict.returncode == 2 and "Traceback" not in strict.stderr, strict.stderr
    assert len(strict.stderr.strip().splitlines()) == 1 and "numba" in strict.stderr, strict.stderr
    auto = subprocess.run(base, capture_output=True, text=True, timeout=300, env=env)
    assert auto.returncode == 0 and "numba" not in auto.stderr, auto.stderr
