"""`rmms dh` and `rmms fk` on every shipped config: output contract and agreement with the modular FK."""

from __future__ import annotations

import json
import math
import subprocess

import numpy as np
import pytest

from rmms_cli.dh.table import dh_matrices
from rmms_cli.formats.load import load_assembly
from rmms_cli.modular.assembly import modular_fk
from rmms_cli.spatial import se3
from tests.conftest import CONFIGS, assembly_files, run_cli
from tests.support import random_q

SHIPPED = assembly_files(CONFIGS)


def test_all_required_configs_are_shipped():
    names = {p.stem for p in SHIPPED}
    assert {"fig3_3dof", "planar_3dof", "rmms_7dof"} <= names
    kinds = []
    for p in SHIPPED:
        asm = load_assembly(p)
        kinds.append((len(asm.joints), {j.joint for j in asm.joints}))
    assert any(n == 6 for n, _ in kinds), "a 6-DOF arm is shipped"
    assert any("prismatic" in types for _, types in kinds), "an arm with a prismatic joint is shipped"


@pytest.mark.parametrize("config", SHIPPED, ids=lambda p: p.stem)
def test_dh_json_contract_and_reconstruction(config):
    res = run_cli("dh", config, "--json")
    assert res.exit_code == 0, res
    obj = json.loads(res.stdout)
    assert set(obj) == {"name", "convention", "base", "tool", "joints", "analytic", "ik"}
    assert obj["analytic"] is None or isinstance(obj["analytic"], str)
    assert obj["convention"] == "standard"
    asm = load_assembly(config)
    assert obj["name"] == asm.name
    chain = asm.chain()
    assert len(obj["joints"]) == chain.n_joints
    for row, prismatic in zip(obj["joints"], chain.prismatic):
        assert set(row) == {"name", "type", "theta", "d", "a", "alpha", "limits"}
        assert row["type"] == ("prismatic" if prismatic else "revolute")
    # Rebuild the FK from the printed JSON alone and compare with the modular chain.
    base, tool = np.array(obj["base"]), np.array(obj["tool"])
    rng = np.random.default_rng(0)
    for _ in range(10):
        q = rng.uniform(-2, 2, chain.n_joints)
        T = base.copy()
        for qi, row in zip(q, obj["joints"]):
            if row["type"] == "revolute":
                T = T @ dh_matrices(row["theta"] + qi, row["d"], row["a"], row["alpha"])
            else:
                T = T @ dh_matrices(row["theta"], row["d"] + qi, row["a"], row["alpha"])
        np.testing.assert_allclose(T @ tool, modular_fk(chain, q), atol=1e-12)


@pytest.mark.parametrize("config", SHIPPED, ids=lambda p: p.stem)
def test_dh_human_output_lists_every_joint(config):
    res = run_cli("dh", config)
    assert res.exit_code == 0, res
    asm = load_assembly(config)
    for i, joint in enumerate(asm.chain().joint_names, start=1):
        assert f"│ {i} " in res.stdout and joint in res.stdout
    assert "base: world -> DH frame 0" in res.stdout
    assert "tool: DH frame" in res.stdout


def test_dh_modified_convention_prints_both_and_json_is_modified():
    res = run_cli("dh", CONFIGS / "rmms_6dof.yaml", "--convention", "modified")
    assert res.exit_code == 0, res
    assert "standard DH parameters" in res.stdout and "modified (Craig) DH parameters" in res.stdout
    std = json.loads(run_cli("dh", CONFIGS / "rmms_6dof.yaml", "--json").stdout)
    mod = json.loads(run_cli("dh", CONFIGS / "rmms_6dof.yaml", "--json", "--convention", "modified").stdout)
    assert mod["convention"] == "modified"
    # row i of the modified table carries a_{i-1} and alpha_{i-1} of the standard one
    assert [r["a"] for r in mod["joints"]] == [0.0] + [r["a"] for r in std["joints"][:-1]]
    assert [r["alpha"] for r in mod["joints"]] == [0.0] + [r["alpha"] for r in std["joints"][:-1]]


@pytest.mark.parametrize("config", SHIPPED, ids=lambda p: p.stem)
def test_fk_json_equals_modular_fk(config):
    asm = load_assembly(config)
    chain = asm.chain()
    rng = np.random.default_rng(1)
    q = random_q(chain, seed=rng)
    user = np.where(chain.prismatic, q, np.degrees(q))
    res = run_cli("fk", config, "--q", " ".join(repr(float(v)) for v in user), "--json")
    assert res.exit_code == 0, res
    obj = json.loads(res.stdout)
    assert {"q", "T", "position", "rpy", "quaternion"} <= set(obj)
    np.testing.assert_allclose(obj["q"], q, atol=1e-12)
    T = modular_fk(chain, q)
    np.testing.assert_allclose(obj["T"], T, atol=1e-12)
    np.testing.assert_allclose(obj["position"], T[:3, 3], atol=1e-12)
    np.testing.assert_allclose(se3.rpy_to_matrix(*obj["rpy"]), T[:3, :3], atol=1e-12)
    np.testing.assert_allclose(se3.quaternion_to_matrix(obj["quaternion"]), T[:3, :3], atol=1e-12)
    assert obj["quaternion"][0] >= 0


def test_fk_rad_flag_and_degrees_agree():
    deg = json.loads(run_cli("fk", CONFIGS / "rmms_7dof.yaml", "--q", "10 20 30 40 50 60 70", "--json").stdout)
    rad_q = " ".join(str(math.radians(v)) for v in (10, 20, 30, 40, 50, 60, 70))
    rad = json.loads(run_cli("fk", CONFIGS / "rmms_7dof.yaml", "--q", rad_q, "--rad", "--json").stdout)
    np.testing.assert_allclose(deg["T"], rad["T"], atol=1e-12)


def test_fk_prismatic_values_are_metres():
    config = CONFIGS / "cylindrical_rppr.yaml"
    a = json.loads(run_cli("fk", config, "--q", "0 0.1 0 0", "--json").stdout)
    b = json.loads(run_cli("fk", config, "--q", "0 0.25 0 0", "--json").stdout)
    # the vertical slide moves the tool 0.15 m straight up
    np.testing.assert_allclose(np.subtract(b["position"], a["position"]), [0, 0, 0.15], atol=1e-12)


def test_fk_frames_lists_every_dh_frame():
    config = CONFIGS / "fig3_3dof.yaml"
    res = run_cli("fk", config, "--q", "0 30 -45", "--frames")
    assert res.exit_code == 0, res
    for label in ("{i=0}", "{i=1}", "{i=2}", "{i=3}", "tool"):
        assert label in res.stdout
    obj = json.loads(run_cli("fk", config, "--q", "0 30 -45", "--frames", "--json").stdout)
    frames = np.array(obj["frames"])
    assert frames.shape == (4, 4, 4)
    np.testing.assert_allclose(frames[0], np.eye(4), atol=1e-12)  # fig3's frame 0 is the world frame


def test_fk_default_is_home_and_human_output_has_all_parts():
    res = run_cli("fk", CONFIGS / "planar_3dof.yaml")
    assert res.exit_code == 0, res
    for part in ("T (world -> tool, m)", "position (m):", "roll pitch yaw (deg):", "quaternion (w x y z):"):
        assert part in res.stdout
    # stretched along world x: 0.05 (base) + 0.4 + 0.4 + 0.2
    assert "position (m):         1.050000  0.000000  0.000000" in res.stdout


def test_fk_out_of_limits_warns_but_computes():
    res = run_cli("fk", CONFIGS / "fig3_3dof.yaml", "--q", "0 175 0")
    assert res.exit_code == 0, res
    assert "Warning: joint 2 (pivot_a) = 175 deg is outside its limits [-170, 170] deg" in res.stderr


def test_fk_wrong_q_length_is_exit_2_one_line():
    res = run_cli("fk", CONFIGS / "rmms_7dof.yaml", "--q", "10 20 30")
    assert res.exit_code == 2
    assert res.stderr.strip().splitlines() == ["Error: --q: expected 7 joint values, got 3"]


def _bare_interpreter_run(args: list[str]) -> subprocess.CompletedProcess[str]:
    """``rmms ARGS`` as the console script runs it: a fresh interpreter that has imported nothing else.

    Site ``.pth`` files are not processed (``-S``), so no editable-install finder or test plugin
    imports modules (such as ``importlib.util``) that the package must import itself.
    """
    import site
    import subprocess
    import sys
    from pathlib import Path

    repo = Path(__file__).resolve().parents[2]
    paths = [*site.getsitepackages(), str(repo / "src")]  # the installed package first (CI), else the source (an editable install)
    code = f"import sys; sys.path[:0] = {paths!r}; from rmms_cli.cli import main; main({args!r}, prog_name='rmms')"
    return subprocess.run([sys.executable, "-S", "-c", code], capture_output=True, text=True, cwd=repo, timeout=120)


@pytest.mark.parametrize("command", ["dh", "fk", "ik", "experiment", "import-urdf", "urdf", "plot"])
def test_every_command_loads_in_a_bare_interpreter(command):
    result = _bare_interpreter_run([command, "--help"])
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith(f"Usage: rmms {command}"), result.stdout
    assert "Traceback" not in result.stderr


def test_ik_runs_in_a_bare_interpreter():
    result = _bare_interpreter_run(["ik", "configs/rmms_6dof.yaml", "--target", "0.3 0.1 0.4 180 0 0", "--json"])
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["converged"] is True
