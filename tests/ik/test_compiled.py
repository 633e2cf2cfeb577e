"""The compiled IK backend (rmms_cli.ik.compiled): success with an independent FK check, agreement with the numpy path.

Skipped when numba is not installed. The first solve compiles the kernel (or
loads it from numba's cache); the shared ``compiled`` fixture does it once.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("numba")

from rmms_cli import ik
from rmms_cli.arm import load_arm
from rmms_cli.dh.table import to_modified
from rmms_cli.ik import IKOptions, result_to_json, solve, solve_batch
from rmms_cli.kinematics.fk import fk
from rmms_cli.kinematics.jacobian import geometric_jacobian
from rmms_cli.modular.assembly import modular_fk
from rmms_cli.spatial import se3
from tests.support import random_q

REPO = Path(__file__).resolve().parents[2]
ARM_PATHS = {
    "rmms_6dof": REPO / "configs" / "rmms_6dof.yaml",
    "rmms_7dof": REPO / "configs" / "rmms_7dof.yaml",
    "panda": REPO / "benchmarks" / "arms" / "panda.yaml",
    "ur5": REPO / "benchmarks" / "arms" / "ur5.yaml",
    "puma560": REPO / "benchmarks" / "arms" / "puma560.yaml",
    "planar_3dof": REPO / "configs" / "planar_3dof.yaml",
    "cylindrical_rppr": REPO / "configs" / "cylindrical_rppr.yaml",
}


@pytest.fixture(scope="module")
def arms():
    return {name: load_arm(str(path)) for name, path in ARM_PATHS.items()}


@pytest.fixture(scope="module")
def compiled(arms, monkeypatch_module):
    """The compiled backend, compiled (or loaded from the cache) once for the module."""
    monkeypatch_module.delenv(ik.NO_NUMBA_ENV, raising=False)
    monkeypatch_module.delenv(ik.BACKEND_ENV, raising=False)
    assert ik.backend() == "numba"
    module = ik._compiled_module()
    module.warm_up()
    return module


@pytest.fixture(scope="module")
def monkeypatch_module():
    mp = pytest.MonkeyPatch()
    yield mp
    mp.undo()


def _verified(arm, Q, targets, rows=(0, 1, 2, 3, 4, 5)):
    """Modular FK (not the DH FK the solver uses) of Q within 1e-6·s m / 1e-6 rad of the targets (task rows), inside the limits."""
    Q = np.asarray(Q, dtype=float)
    T = modular_fk(arm.chain, Q)
    s = arm.dh.length_scale()
    err = ik.pose_error(T, targets, 1.0)[:, list(rows)]
    rows = np.asarray(rows)
    pos = np.linalg.norm(err[:, rows < 3], axis=-1)
    ang = np.linalg.norm(err[:, rows >= 3], axis=-1)
    lo, hi = arm.chain.limits[:, 0], arm.chain.limits[:, 1]
    inside = np.all((Q >= lo) & (Q <= hi), axis=-1)
    return (pos <= 1e-6 * s) & (ang <= 1e-6) & inside


def _numpy_path(monkeypatch, fn, *args):
    with monkeypatch.context() as mp:
        mp.setenv(ik.BACKEND_ENV, "numpy")
        assert ik.backend() == "numpy"
        return fn(*args)


def _finite(results):
    for r in results:
        obj = result_to_json(r)  # raises on NaN / inf
        json.dumps(obj, allow_nan=False)


@pytest.mark.parametrize(("name", "restarts", "required"), [
    ("rmms_6dof", None, 0.998), ("rmms_7dof", None, 0.998), ("panda", None, 0.998), ("ur5", None, 0.998),
    ("puma560", None, 0.998), ("rmms_6dof", 10, 0.995), ("rmms_7dof", 10, 0.995),
])
def test_thousand_random_reachable_targets(compiled, arms, name, restarts, required):
    """solve_batch and solve (compiled) on 1000 random reachable targets from random starts, checked by modular FK."""
    arm = arms[name]
    rng = np.random.default_rng(2024)
    targets = modular_fk(arm.chain, random_q(arm, 1000, rng))
    starts = random_q(arm, 1000, rng)
    options = IKOptions(seed=7) if restarts is None else IKOptions(seed=7, restarts=restarts)
    batch = solve_batch(arm.dh, targets, starts, options)
    single = [solve(arm.dh, targets[k], starts[k], options) for k in range(1000)]
    for results in (batch, single):
        Q = np.array([r.q for r in results])
        assert np.all(np.isfinite(Q))
        _finite(results)
        ok = _verified(arm, Q, targets)
        assert ok.mean() >= required, f"{name}: only {ok.mean():.1%} verified"
        flags = np.array([r.converged for r in results])
        assert not np.any(flags & ~ok)  # the flag never claims a solution the independent check rejects
    # the batch entry point gives every target what solve gives it alone
    assert all(np.array_equal(a.q, b.q) and a.iterations == b.iterations for a, b in zip(batch, single))


def _agree(monkeypatch, arm, dh, targets, q0, options, rows):
    fast = solve_batch(dh, targets, q0, options)
    fast_single = [solve(dh, targets[b], None if q0 is None else q0[b], options) for b in range(len(targets))]
    slow = _numpy_path(monkeypatch, solve_batch, dh, targets, q0, options)
    slow_single = [_numpy_path(monkeypatch, solve, dh, targets[b], None if q0 is None else q0[b], options)
                   for b in range(len(targets))]
    conv = np.array([r.converged for r in slow])
    for results in (fast, fast_single, slow_single):
        assert np.array_equal([r.converged for r in results], conv)
        _finite(results)
        assert np.array_equal(_verified(arm, [r.q for r in results], targets, rows), conv)
    assert np.array_equal(_verified(arm, [r.q for r in slow], targets, rows), conv)
    for f, s in zip(fast, slow):
        if not f.converged:
            assert f.restarts_used == s.restarts_used == options.restarts
            assert f.message.startswith("did not converge")
    return conv


@pytest.mark.parametrize("method", ["sr", "pinv"])
def test_compiled_and_numpy_agree_in_meaning(compiled, arms, monkeypatch, method):
    """Same convergence flags (reachable and unreachable targets), both answers verified; q0 given or not."""
    arm = arms["rmms_7dof"]
    rng = np.random.default_rng(11)
    targets = modular_fk(arm.chain, random_q(arm, 12, rng))
    far = np.stack([se3.trans(3.0, 0.0, 0.0), se3.trans(0.0, -2.5, 1.0)])  # unreachable: every restart runs
    targets = np.concatenate([targets, far])
    q0 = random_q(arm, len(targets), rng)
    for start in (q0, None):
        conv = _agree(monkeypatch, arm, arm.dh, targets, start, IKOptions(method=method, restarts=3, seed=5, max_iter=40), ik.task_rows("full"))
        assert conv[:-2].all() and not conv[-2:].any()


def test_modified_table_fixed_damping_and_max_step(compiled, arms, monkeypatch):
    arm = arms["rmms_6dof"]
    dh = to_modified(arm.dh)
    rng = np.random.default_rng(3)
    targets = modular_fk(arm.chain, random_q(arm, 10, rng))
    targets = np.concatenate([targets, se3.trans(0.0, 0.0, 4.0)[None]])
    for options in (IKOptions(seed=1, restarts=5), IKOptions(seed=1, restarts=5, damping=1e-4), IKOptions(seed=1, restarts=5, max_step=0.5)):
        conv = _agree(monkeypatch, arm, dh, targets, None, options, ik.task_rows("full"))
        assert conv[:-1].mean() >= 0.9 and not conv[-1]


@pytest.mark.parametrize("method", ["sr", "pinv"])
def test_prismatic_position_task_and_planar_task(compiled, arms, monkeypatch, method):
    arm = arms["cylindrical_rppr"]
    rng = np.random.default_rng(4)
    targets = modular_fk(arm.chain, random_q(arm, 20, rng))
    targets = np.concatenate([targets, se3.trans(2.0, 2.0, 2.0)[None]])
    conv = _agree(monkeypatch, arm, arm.dh, targets, None, IKOptions(method=method, task="position", seed=1, restarts=10),
                  ik.task_rows("position"))
    assert conv[:-1].all() and not conv[-1]
    # 4 joints, 6 rows: the least-squares (N < M) step
    _agree(monkeypatch, arm, arm.dh, targets[:8], None, IKOptions(method=method, seed=1, restarts=5), ik.task_rows("full"))
    arm = arms["planar_3dof"]
    targets = modular_fk(arm.chain, random_q(arm, 20, rng))
    conv = _agree(monkeypatch, arm, arm.dh, targets, None, IKOptions(method=method, task="planar", seed=0), ik.task_rows("planar"))
    assert conv.all()


@pytest.mark.parametrize("method", ["sr", "pinv"])
def test_exactly_singular_start_gives_no_nan(compiled, arms, monkeypatch, method):
    arm = arms["rmms_6dof"]
    home = np.zeros(arm.n)
    sv = np.linalg.svd(geometric_jacobian(arm.dh, home), compute_uv=False)
    assert sv[-1] < 1e-12 * sv[0], "home of rmms_6dof is expected to be exactly singular (stretched)"
    inward = modular_fk(arm.chain, home)
    inward[2, 3] -= 0.05
    rng = np.random.default_rng(1)
    near = modular_fk(arm.chain, home + np.radians(rng.uniform(-30, 30, (12, arm.n))))
    targets = np.concatenate([inward[None], near])
    res = solve_batch(arm.dh, targets, home, IKOptions(method=method, restarts=0))
    _finite(res)
    assert all(np.all(np.isfinite(r.q)) for r in res)
    if method == "sr":
        assert _verified(arm, [r.q for r in res], targets)[0]
    _agree(monkeypatch, arm, arm.dh, targets, np.zeros((len(targets), arm.n)), IKOptions(method=method, seed=0),
           ik.task_rows("full"))


def _count_compiled_calls(monkeypatch, compiled):
    from rmms_cli.ik import builds

    calls = []
    monkeypatch.setattr(compiled, "solve_one", lambda *a: calls.append(a) or builds.solve_one_plain(*a))
    return calls


def test_backend_environment_variable(compiled, arms, monkeypatch):
    """RMMS_IK_BACKEND=auto|numpy|numba chooses; RMMS_NO_NUMBA still works (deprecated): "0" does not disable numba."""
    from rmms_cli.errors import RmmsInputError

    arm = arms["rmms_6dof"]
    target = modular_fk(arm.chain, np.full(arm.n, 0.2))
    calls = _count_compiled_calls(monkeypatch, compiled)
    monkeypatch.delenv(ik.NO_NUMBA_ENV, raising=False)
    for value, want in (("", "numba"), ("auto", "numba"), ("numpy", "numpy"), ("NumPy", "numpy"), ("numba", "numba")):
        monkeypatch.setenv(ik.BACKEND_ENV, value)
        before = len(calls)
        assert ik.backend() == want
        assert solve(arm.dh, target, None, IKOptions()).converged
        assert len(calls) - before == (want == "numba")
    monkeypatch.setenv(ik.BACKEND_ENV, "fortran")
    with pytest.raises(RmmsInputError, match=r"^RMMS_IK_BACKEND: expected auto, numpy or numba, got 'fortran'"):
        solve(arm.dh, target, None, IKOptions())
    monkeypatch.delenv(ik.BACKEND_ENV)
    monkeypatch.setattr(ik, "_WARNED", set())
    for value, want in (("1", "numpy"), ("yes", "numpy"), ("0", "numba")):
        monkeypatch.setenv(ik.NO_NUMBA_ENV, value)
        ik._WARNED.clear()
        with pytest.warns(DeprecationWarning, match="RMMS_IK_BACKEND"):
            assert ik.backend() == want
        before = len(calls)
        solve(arm.dh, target, None, IKOptions())
        assert len(calls) - before == (want == "numba")
    monkeypatch.setenv(ik.BACKEND_ENV, "numpy")  # the new name wins over the old one
    monkeypatch.setenv(ik.NO_NUMBA_ENV, "0")
    assert ik.backend() == "numpy"


def test_cli_import_does_not_import_numba():
    code = (
        "import sys; import rmms_cli.cli, rmms_cli.ik, rmms_cli.kinematics.fk, rmms_cli.batch.jobs; "
        "print('numba' in sys.modules, 'rmms_cli.ik.compiled' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=REPO)
    assert out.stdout.split() == ["False", "False"], out
    # rmms dh and rmms fk run without importing it either
    code = (
        "import sys; from rmms_cli.cli import main\n"
        "for args in (['dh', 'configs/rmms_6dof.yaml', '--json'], ['fk', 'configs/rmms_6dof.yaml', '--json']):\n"
        "    try:\n        main(args)\n    except SystemExit as e:\n        assert not e.code, e.code\n"
        "print('numba' in sys.modules, file=sys.stderr)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=REPO)
    assert out.stderr.split()[-1:] == ["False"], out


def test_cli_ik_json_stdout_is_clean(compiled):
    """``rmms ik --json`` on the compiled path (asked for with RMMS_IK_BACKEND=numba): stdout is exactly one JSON object."""
    code = (
        "import sys; from rmms_cli.cli import main\n"
        "try:\n    main(['ik', 'configs/rmms_6dof.yaml', '--target', '0.3 0.1 0.4 180 0 0', '--method', 'sr', '--json'])\n"
        "except SystemExit:\n    pass\n"
        "print('rmms_cli.ik.compiled' in sys.modules, file=sys.stderr)"
    )
    env = {**os.environ, "RMMS_IK_BACKEND": "numba"}
    out = subprocess.run([sys.executable, "-W", "always", "-c", code], capture_output=True, text=True, cwd=REPO, env=env)
    obj = json.loads(out.stdout)
    assert set(obj) >= {"converged", "q"}
    assert out.stderr.split()[-1:] == ["True"], out


def test_cli_single_target_stays_on_numpy_by_default(compiled):
    """One ``rmms ik`` target is solved faster by numpy than numba's code loads: numba is not even imported."""
    code = (
        "import sys; from rmms_cli.cli import main\n"
        "try:\n    main(['ik', 'configs/rmms_6dof.yaml', '--target', '0.3 0.1 0.4 180 0 0', '--method', 'sr', '--json'])\n"
        "except SystemExit:\n    pass\n"
        "print('numba' in sys.modules, file=sys.stderr)"
    )
    env = {k: v for k, v in os.environ.items() if k not in ("RMMS_NO_NUMBA", "RMMS_IK_BACKEND")}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, env=env)
    assert json.loads(out.stdout)["converged"] is True
    assert out.stderr.split()[-1:] == ["False"], out


def test_backend_argument(compiled, monkeypatch):
    arm = load_arm(str(REPO / "configs" / "rmms_6dof.yaml"))
    target = fk(arm.dh, np.full(arm.n, 0.3))
    monkeypatch.delenv(ik.NO_NUMBA_ENV, raising=False)
    monkeypatch.delenv(ik.BACKEND_ENV, raising=False)
    calls = _count_compiled_calls(monkeypatch, compiled)
    assert solve(arm.dh, target, None, IKOptions(), backend="numpy").converged and not calls
    assert solve(arm.dh, target, None, IKOptions(), backend="auto").converged and len(calls) == 1
    with pytest.raises(ValueError, match="backend must be one of auto, numpy"):
        solve(arm.dh, target, None, IKOptions(), backend="fortran")


@pytest.mark.skipif(sys.platform != "linux", reason="fork start method")
def test_forked_child_after_a_threaded_batch_still_solves(compiled):
    """A child forked after a multi-threaded compiled batch solves too (the threads are Python threads, joined
    before solve_batch returns; no OpenMP region survives into the child)."""
    code = (
        "import multiprocessing as mp\n"
        "from rmms_cli.ik import compiled\n"
        "compiled.warm_up()\n"
        "def child(_):\n"
        "    compiled.warm_up()\n"
        "    return True\n"
        "with mp.get_context('fork').Pool(2) as pool:\n"
        "    print(pool.map(child, range(2)))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, timeout=300)
    assert out.returncode == 0 and out.stdout.strip() == "[True, True]", out


def test_first_compile_is_announced_once_on_stderr(compiled, arms, monkeypatch, capsys):
    """Before numba compiles (no cached code), one line on stderr says so and names ``rmms ik --warm-up``."""
    answers = iter([False])  # not cached before the first call, cached after it
    monkeypatch.setattr(compiled, "is_cached", lambda: next(answers, True))
    monkeypatch.setattr(compiled, "_LOADED", threading.Event())
    arm = arms["rmms_6dof"]
    target = fk(arm.dh, np.full(arm.n, 0.3))
    solve(arm.dh, target, None, IKOptions(), backend="numba")
    solve(arm.dh, target, None, IKOptions(), backend="numba")
    err = capsys.readouterr().err
    assert err.count("compiling the IK kernel with numba") == 1 and "rmms ik --warm-up" in err
    assert "could not keep" not in err


def test_warm_up_flag_compiles_and_exits_0(compiled):
    out = subprocess.run([sys.executable, "-m", "rmms_cli", "ik", "--warm-up"], capture_output=True, text=True, cwd=REPO,
                         timeout=600)
    assert out.returncode == 0 and out.stdout == "", out
    assert "the IK kernel is compiled and cached" in out.stderr


def test_the_entry_point_unpacks_the_arm_tuple_in_the_kernels_order(compiled):
    """compiled._entry unpacks ``arm`` by position (to borrow its tables): its names are kernel.ARM_FIELDS, in order."""
    from rmms_cli.ik import kernel

    code = compiled._entry.__code__
    assert code.co_varnames[: code.co_argcount] == ("targets", "q0s", "arm", "opts", "shift", "traces", "outs")
    names = code.co_varnames[code.co_argcount: code.co_argcount + len(kernel.ARM_FIELDS)]
    assert names == kernel.ARM_FIELDS


def test_the_functions_kept_out_of_line_are_kernel_functions(compiled):
    from rmms_cli.ik import builds

    names = {name for _, functions in builds.KERNEL for name in functions}
    assert compiled.NOT_INLINED <= names


LEAK_SCRIPT = r"""
import numpy as np
from numba.core.runtime import rtsys
from rmms_cli import ik
from rmms_cli.arm import load_arm
from rmms_cli.modular.assembly import modular_fk
from rmms_cli.ik import IKOptions, solve, solve_batch
arm = load_arm({path!r})
rng = np.random.default_rng(3)
lo, hi = arm.chain.limits[:, 0], arm.chain.limits[:, 1]
targets = modular_fk(arm.chain, lo + (hi - lo) * rng.random((80, arm.n)))
home = np.zeros(arm.n)  # exactly singular (stretched): the SVD path
runs = [(IKOptions(seed=0), None), (IKOptions(seed=0, trace=True), home), (IKOptions(method="pinv", restarts=3), home),
        (IKOptions(damping=0.01, max_step=0.2), lo + 1e-9)]  # starts at the limits: the active set
def once():
    for options, q0 in runs:
        solve_batch(arm.dh, targets, q0, options, backend="numba")
        for k in range(5):
            solve(arm.dh, targets[k], q0, options, backend="numba")
once()  # compile or load, and numba's own first-call allocations
before = rtsys.get_allocation_stats()
once()
after = rtsys.get_allocation_stats()
print(after.alloc - before.alloc, after.free - before.free, after.mi_alloc - before.mi_alloc, after.mi_free - before.mi_free)
"""


def test_compiled_kernel_releases_every_array_it_allocates(compiled, tmp_path):
    """numba's allocation counters (NUMBA_NRT_STATS) balance over solves that take every path of the kernel: every
    work buffer it allocates is freed, and the borrowed views of the caller's arrays (compiled.borrow) allocate
    nothing and free nothing."""
    script = tmp_path / "leak.py"
    script.write_text(LEAK_SCRIPT.format(path=str(ARM_PATHS["rmms_6dof"])))
    env = dict(os.environ, NUMBA_NRT_STATS="1")
    env.pop(ik.BACKEND_ENV, None)
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, env=env, timeout=600, check=True)
    alloc, free, mi_alloc, mi_free = (int(v) for v in out.stdout.split())
    assert alloc > 1000, "the solves should allocate their work buffers"
    assert (alloc, mi_alloc) == (free, mi_free)


def test_parallel_pieces_cover_every_target_once_and_stop_on_an_error(compiled):
    """The pieces of a parallel batch cover range(B) exactly once; an exception in one piece (Ctrl-C in the calling
    thread) reaches the caller, and the other threads take no new piece after it."""
    import threading

    for B, threads in ((1, 2), (7, 2), (300, 2), (1000, 3), (4097, 4)):
        seen = np.zeros(B, dtype=int)
        lock = threading.Lock()

        def solve(a, b, seen=seen, lock=lock, B=B):
            assert 0 <= a < b <= B and b - a <= compiled.PIECE_MAX
            with lock:
                seen[a:b] += 1

        compiled._parallel(solve, B, threads)
        assert np.all(seen == 1), (B, threads)

    calls = []
    main = threading.get_ident()

    def failing(a, b):
        calls.append(a)
        if threading.get_ident() == main:
            raise KeyboardInterrupt
        import time
        time.sleep(0.001)

    with pytest.raises(KeyboardInterrupt):
        compiled._parallel(failing, 10_000, 2)
    assert len(calls) < 50, "the worker went on after the calling thread stopped"


# --------------------------------------------------------------------------- numba's cache, by public means


def test_a_changed_kernel_source_names_another_cache_directory(compiled, monkeypatch):
    """The fingerprint covers every file of the kernel (not only the file of the compiled entry point): a change of
    any of them gives another fingerprint, hence another cache directory, where numba finds nothing and compiles."""
    import inspect

    from rmms_cli.ik import builds, kernel, kernel_linalg, options
    from rmms_cli.kinematics import fk as fk_module

    assert compiled._fingerprint() == compiled.FINGERPRINT  # the same sources: the same directory
    real = inspect.getsource
    for module in (kernel, kernel_linalg, fk_module, options, builds, compiled):
        with monkeypatch.context() as mp:
            mp.setattr(inspect, "getsource", lambda m, module=module: real(m) + ("\n# edited" if m is module else ""))
            changed = compiled._fingerprint()
        assert changed != compiled.FINGERPRINT, module.__name__
        assert compiled.cache_dir(changed, "/c") != compiled.cache_dir(compiled.FINGERPRINT, "/c")
    assert compiled.cache_dir("abc", "/c").parent == Path("/c")


def test_numba_keeps_the_compiled_kernel_in_the_fingerprint_directory(compiled):
    """After the first solve, numba's index file of the entry point is in compiled.CACHE_DIR (and is_cached says so)."""
    assert compiled.FINGERPRINT in compiled.CACHE_DIR.name
    assert list(compiled.CACHE_DIR.rglob("compiled._entry-*.nbi"))
    assert compiled.is_cached()


CACHE_SCRIPT = (
    "import numba, sys\n"
    "from rmms_cli.ik import compiled\n"
    "print(compiled.CACHE_DIR, numba.config.CACHE_DIR or '-', compiled.is_cached(), compiled._LOADED.is_set())\n"
)


def test_a_users_numba_cache_dir_is_the_parent_and_stays_numbas_setting(tmp_path):
    """NUMBA_CACHE_DIR set: the kernel's directory is inside it, and numba.config.CACHE_DIR is the user's again after
    the import; not set: the directory is in the user's cache directory and numba's setting stays empty. Importing
    compiles nothing, and a new directory holds no cached kernel."""
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    users = tmp_path / "numba-cache"
    out = subprocess.run([sys.executable, "-c", CACHE_SCRIPT], capture_output=True, text=True, check=True, cwd=REPO,
                         env={**env, "NUMBA_CACHE_DIR": str(users)})
    where, setting, cached, loaded = out.stdout.split()
    assert Path(where).parent == users and Path(where).name.startswith("rmms-ik-")
    assert (setting, cached, loaded) == (str(users), "False", "False")
    if sys.platform.startswith("linux"):
        xdg = tmp_path / "xdg"
        out = subprocess.run([sys.executable, "-c", CACHE_SCRIPT], capture_output=True, text=True, check=True, cwd=REPO,
                             env={**env, "XDG_CACHE_HOME": str(xdg)})
        where, setting, cached, loaded = out.stdout.split()
        assert Path(where).parent == xdg / "rmms_cli"
        assert (setting, cached, loaded) == ("-", "False", "False")


def test_a_cache_directory_that_cannot_be_made_is_reported(compiled, tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    problem = compiled._cache_problem(blocker / "cache")
    assert problem is not None and re.match(r"^\w+Error: ", problem)
    assert compiled._cache_problem(tmp_path / "fine" / "cache") is None


# --------------------------------------------------------------------------- when the compiled backend cannot be used

IK_ONE = ["ik", "configs/rmms_6dof.yaml", "--target", "0.3 0.1 0.4 180 0 0", "--method", "sr", "--json"]


def _run_blocked(code: str, env_backend: str | None, path: Path | None = None) -> subprocess.CompletedProcess:
    """Python code run with numba blocked (sys.modules['numba'] = None, as if not installed) or, with ``path``, with
    a broken numba package first on sys.path (installed, but its import fails)."""
    env = {k: v for k, v in os.environ.items() if k not in ("RMMS_IK_BACKEND", "RMMS_NO_NUMBA")}
    if env_backend is not None:
        env["RMMS_IK_BACKEND"] = env_backend
    head = f"import sys; sys.path.insert(0, {str(path)!r})\n" if path else "import sys; sys.modules['numba'] = None\n"
    return subprocess.run([sys.executable, "-c", head + code], capture_output=True, text=True, cwd=REPO, env=env,
                          timeout=300)


def test_numba_asked_for_but_blocked_is_one_line_with_the_reason():
    """RMMS_IK_BACKEND=numba without a usable numba: exit status 2 and one line that says why (the import error)."""
    code = f"from rmms_cli.cli.main import main\nmain({IK_ONE!r})\n"
    out = _run_blocked(code, "numba")
    assert out.returncode == 2, out
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1, out.stderr
    assert lines[0].startswith("Error: ") and "numba backend was asked for" in lines[0]
    assert "(ModuleNotFoundError: import of numba halted" in lines[0]
    assert out.stdout == ""


def test_a_plain_install_without_numba_says_nothing_of_it():
    """numba not installed (blocked) and RMMS_IK_BACKEND unset: the numpy backend, not a word about compiled code."""
    code = ("from rmms_cli import ik\nfrom rmms_cli.arm import load_arm\nfrom rmms_cli.kinematics.fk import fk\n"
            "import numpy as np\narm = load_arm('configs/rmms_6dof.yaml')\n"
            "T = fk(arm.dh, np.full(arm.n, 0.3))\n"
            "print(ik.backend(), ik.solve_batch(arm.dh, np.repeat(T[None], 80, axis=0)), file=sys.stdout)\n")
    out = _run_blocked(code, None)
    assert out.returncode == 0, out
    assert out.stdout.startswith("numpy ") and out.stderr == "", out


def test_a_broken_numba_is_said_once_and_numpy_solves(tmp_path):
    """numba installed but its import fails, RMMS_IK_BACKEND unset (auto): one note on stderr with the reason, however
    often the backend is asked for; the solves run on numpy."""
    (tmp_path / "numba").mkdir()
    (tmp_path / "numba" / "__init__.py").write_text("raise ImportError('a broken numba, for the test')\n")
    code = ("from rmms_cli import ik\nfrom rmms_cli.arm import load_arm\nfrom rmms_cli.kinematics.fk import fk\n"
            "import numpy as np\narm = load_arm('configs/rmms_6dof.yaml')\n"
            "T = fk(arm.dh, np.full(arm.n, 0.3))\n"
            "rs = [ik.backend(), ik.backend(), ik.solve(arm.dh, T).converged, ik.solve_batch(arm.dh, T[None])[0].converged]\n"
            "print(*rs)\n")
    out = _run_blocked(code, None, tmp_path)
    assert out.returncode == 0, out
    assert out.stdout.split() == ["numpy", "numpy", "True", "True"]
    assert out.stderr.splitlines() == [
        "note: the compiled IK backend is not available (ImportError: a broken numba, for the test); using numpy"]


def test_a_compile_error_is_said_once_and_numpy_takes_over(compiled, arms, monkeypatch, capsys):
    """A failure of numba on the first compiled solve of the process (compile, or load of its cache): one note with
    the reason, then the numpy backend for this solve and the next ones; asked for numba, an error that says why."""
    from numba.core.errors import TypingError

    from rmms_cli.errors import RmmsInputError

    def failing(*args):
        raise TypingError("Failed in nopython mode pipeline (for the test)\nmore lines")

    arm = arms["rmms_6dof"]
    target = fk(arm.dh, np.full(arm.n, 0.3))
    monkeypatch.delenv(ik.BACKEND_ENV, raising=False)
    monkeypatch.setattr(compiled, "ENTRY", failing)
    monkeypatch.setattr(compiled, "_LOADED", threading.Event())
    monkeypatch.setattr(ik, "_COMPILED", compiled)
    monkeypatch.setattr(ik, "_WARNED", set())
    capsys.readouterr()
    assert solve(arm.dh, target, None, IKOptions()).converged
    assert all(r.converged for r in solve_batch(arm.dh, np.repeat(target[None], 80, axis=0)))
    assert ik.backend() == "numpy"
    err = capsys.readouterr().err
    assert err.splitlines() == ["note: the compiled IK backend is not available (TypingError: Failed in nopython mode "
                                "pipeline (for the test)); using numpy"], err
    monkeypatch.setattr(ik, "_COMPILED", compiled)
    with pytest.raises(RmmsInputError, match=r"not available \(TypingError: Failed in nopython mode pipeline"):
        solve(arm.dh, target, None, IKOptions(), backend="numba")


# --------------------------------------------------------------------------- rmms --version


VERSION_SCRIPT = (
    "from rmms_cli.cli.main import main\n"
    "try:\n    main(['--version'])\nexcept SystemExit as e:\n    assert not e.code, e.code\n"
    "m = sys.modules.get('rmms_cli.ik.compiled')\n"
    "print('compiled:', bool(m and m._LOADED.is_set()), file=sys.stderr)\n"
)


def test_version_names_the_ik_backend_without_compiling(compiled):
    env = {k: v for k, v in os.environ.items() if k not in ("RMMS_IK_BACKEND", "RMMS_NO_NUMBA")}
    runs = {}
    for name, extra in (("auto", {}), ("numpy", {"RMMS_IK_BACKEND": "numpy"})):
        runs[name] = subprocess.run([sys.executable, "-c", "import sys\n" + VERSION_SCRIPT], capture_output=True,
                                    text=True, cwd=REPO, env={**env, **extra}, timeout=300)
    runs["blocked"] = _run_blocked(VERSION_SCRIPT, None)
    for out in runs.values():
        assert out.returncode == 0 and out.stderr == "compiled: False\n", out
    import numba

    from rmms_cli import __version__

    head = re.escape(f"rmms, version {__version__} (IK backend: ")
    assert re.fullmatch(head + re.escape(f"numba {numba.__version__})") + "\n", runs["auto"].stdout)
    assert re.fullmatch(head + r"numpy, as RMMS_IK_BACKEND asks\)\n", runs["numpy"].stdout)
    assert re.fullmatch(head + r"numpy; pip install numba for the compiled one\)\n", runs["blocked"].stdout)
