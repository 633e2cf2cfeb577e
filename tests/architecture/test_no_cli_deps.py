"""The library runs without click and rich; the command line (``cli/``) is what needs them.

In a fresh interpreter where ``import click`` and ``import rich`` fail, every module of the package
outside ``cli/`` imports and the library's everyday paths run: load an arm, FK, Jacobian, IK, a
batch FK file (with a progress display passed in), the plot geometry. And every module in ``cli/``
imports click or rich, itself or through another module of ``cli/``: a module of ``cli/`` that needs
neither is library code in the wrong place.
"""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
from pathlib import Path

import rmms_cli
from tests.architecture.test_layers import _statements, _targets, modules

PACKAGE = Path(rmms_cli.__file__).resolve().parent  # the package under test (the installed one in CI)
CONFIG = Path(__file__).resolve().parents[2] / "configs" / "rmms_7dof.yaml"
BLOCKED = ("click", "rich")

#: Run in the subprocess, after ``sys.modules['click'] = sys.modules['rich'] = None``.
_LIBRARY_USE = r"""
import importlib, json, sys
from pathlib import Path

names, config, work = json.loads(sys.argv[1]), sys.argv[2], Path(sys.argv[3])
for name in names:
    importlib.import_module(name)

import numpy as np

import rmms_cli
from rmms_cli import ik
from rmms_cli.arm import load_arm
from rmms_cli.batch.jobs import batch_fk
from rmms_cli.kinematics.fk import fk
from rmms_cli.kinematics.jacobian import geometric_jacobian
from rmms_cli.modular.assembly import modular_fk
from rmms_cli.plotting.geometry import arm_geometry, workspace_points

arm = load_arm(config)
lo, hi = arm.chain.limits[:, 0], arm.chain.limits[:, 1]
rng = np.random.default_rng(7)
Q = rng.uniform(0.8 * lo + 0.2 * hi, 0.2 * lo + 0.8 * hi, size=(40, arm.n))
q = Q[0]

T = fk(arm.dh, q)
assert np.abs(T - modular_fk(arm.chain, q)).max() < 1e-9

J = geometric_jacobian(arm.dh, q)
h = 1e-7
for j in range(arm.n):  # the linear rows are the derivative of the tool position
    dq = np.zeros(arm.n)
    dq[j] = h
    assert np.abs((fk(arm.dh, q + dq)[:3, 3] - fk(arm.dh, q - dq)[:3, 3]) / (2 * h) - J[:3, j]).max() < 1e-5

target = fk(arm.dh, Q[1])
result = ik.solve(arm.dh, target, q0=Q[2], backend="numpy")
assert result.converged, result
assert np.abs(modular_fk(arm.chain, result.q) - target).max() < 1e-6

q_file, out = work / "q.jsonl", work / "fk.jsonl"
q_file.write_text("".join(json.dumps(list(row)) + "\n" for row in Q))
seen = []

class Recorder:
    def __init__(self, total, label):
        seen.append(("start", total, label))

    def advance(self, position):
        seen.append(("advance", position))

    def close(self):
        seen.append(("close",))

assert batch_fk(arm, str(q_file), str(out), chunk_size=16, progress=Recorder) == 0
lines = [json.loads(line) for line in out.read_text().splitlines()]
assert len(lines) == len(Q)
for line, row in zip(lines, Q):
    assert np.abs(np.array(line["T"]) - modular_fk(arm.chain, row)).max() < 1e-9
assert seen[0][0] == "start" and seen[-1] == ("close",), seen
positions = [s[1] for s in seen if s[0] == "advance"]
assert len(positions) == 3 and positions == sorted(positions), seen

geometry = arm_geometry(arm.assembly, q)
assert np.abs(geometry.tool_frame - T).max() < 1e-9
points = workspace_points(arm.chain, 5, seed=1)
assert points.shape == (5, 3) and np.all(np.isfinite(points))

loaded = sorted(m for m in sys.modules if m.split(".")[0] in ("click", "rich") and sys.modules[m] is not None)
print(json.dumps({"package": rmms_cli.__file__, "loaded": loaded}))
"""


def _library_modules() -> list[str]:
    return sorted(name for name in modules(PACKAGE) if not name.startswith("rmms_cli.cli"))


def test_the_library_imports_and_runs_without_click_and_rich(tmp_path):
    block = "".join(f"sys.modules[{name!r}] = None\n" for name in BLOCKED)
    script = "import sys\n" + block + _LIBRARY_USE
    env = {**os.environ, "RMMS_IK_BACKEND": "numpy"}
    proc = subprocess.run(
        [sys.executable, "-c", script, json.dumps(_library_modules()), str(CONFIG), str(tmp_path)],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    assert Path(report["package"]).resolve() == Path(rmms_cli.__file__).resolve()
    assert report["loaded"] == []


def imports_of_click_or_rich(root: Path) -> list[str]:
    """Every import of click or rich (at module level or inside a function) by a module outside ``cli/``, as ``file:line``."""
    found = []
    for name, path in modules(root).items():
        if name == "rmms_cli.cli" or name.startswith("rmms_cli.cli."):
            continue
        for node, _ in _statements(ast.parse(path.read_text(encoding="utf-8"))):
            heads = [a.name for a in node.names] if isinstance(node, ast.Import) else [] if node.level else [node.module or ""]
            found += [f"{path.relative_to(root.parent).as_posix()}:{node.lineno}: {h}" for h in heads if h.split(".")[0] in BLOCKED]
    return found


def test_no_library_module_imports_click_or_rich_even_lazily():
    """A lazy import on a path the subprocess above does not take (a progress bar on a terminal) counts too."""
    found = imports_of_click_or_rich(PACKAGE)
    assert not found, "click or rich imported outside cli/:\n" + "\n".join(found)


def test_blocking_click_is_seen(tmp_path):
    """The check itself: with click blocked, a module that imports click does fail to import."""
    script = "import sys\nsys.modules['click'] = None\nimport rmms_cli.cli.main\n"
    proc = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert proc.returncode != 0 and "ModuleNotFoundError" in proc.stderr and "click" in proc.stderr


def _needs_click_or_rich(root: Path) -> dict[str, bool]:
    """Module of ``cli/`` -> whether it imports click or rich, itself or through another module of ``cli/``."""
    known = modules(root)
    cli = {name: path for name, path in known.items() if name == "rmms_cli.cli" or name.startswith("rmms_cli.cli.")}
    direct: dict[str, bool] = {}
    uses: dict[str, set[str]] = {}
    for name, path in cli.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        direct[name], uses[name] = False, set()
        for node, _ in _statements(tree):
            if isinstance(node, ast.Import):
                heads = [a.name.split(".")[0] for a in node.names]
            else:
                heads = [(node.module or "").split(".")[0]] if not node.level else []
            direct[name] |= any(h in BLOCKED for h in heads)
            uses[name] |= set(_targets(node, name, path.name == "__init__.py", known, {}, root.name)) & set(cli)
    needs = dict(direct)
    changed = True
    while changed:
        changed = False
        for name in cli:
            if not needs[name] and any(needs[u] for u in uses[name]):
                needs[name] = changed = True
    return needs


def test_every_cli_module_imports_click_or_rich():
    needs = _needs_click_or_rich(PACKAGE)
    assert "rmms_cli.cli" in needs and len(needs) > 10
    free = sorted(name for name, yes in needs.items() if not yes)
    assert not free, "modules of cli/ that need neither click nor rich (library code: move it below cli/): " + ", ".join(free)


def test_the_cli_check_sees_a_module_without_click_or_rich(tmp_path):
    package = tmp_path / "rmms_cli"
    (package / "cli").mkdir(parents=True)
    (package / "__init__.py").write_text("")
    (package / "cli" / "__init__.py").write_text("from rmms_cli.cli.main import main\n")
    (package / "cli" / "main.py").write_text("import click\n")
    (package / "cli" / "table.py").write_text("def f():\n    from rich.table import Table\n    return Table\n")
    (package / "cli" / "render.py").write_text("from rmms_cli.cli import table\n")
    (package / "cli" / "maths.py").write_text("import numpy\nfrom rmms_cli import errors\n")
    (package / "errors.py").write_text("")
    needs = _needs_click_or_rich(package)
    assert sorted(name for name, yes in needs.items() if not yes) == ["rmms_cli.cli.maths"]


def test_the_library_check_sees_a_lazy_rich_import(tmp_path):
    package = tmp_path / "rmms_cli"
    (package / "batch").mkdir(parents=True)
    (package / "__init__.py").write_text("")
    (package / "batch" / "__init__.py").write_text("")
    (package / "batch" / "runner.py").write_text("import sys\n\n\ndef bar():\n    from rich.progress import Progress\n    return Progress\n")
    assert imports_of_click_or_rich(package) == ["rmms_cli/batch/runner.py:5: rich.progress"]
