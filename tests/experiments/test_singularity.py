"""The pinv vs sr experiment (paper Table 1): step properties by construction, and the command."""

from __future__ import annotations

import dataclasses
import json
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmms_cli.arm import load_arm
from rmms_cli.errors import RmmsInputError
from rmms_cli.experiments.singularity import closed_loop, parse_experiment, singularity_experiment
from rmms_cli.ik import pose_error, step
from rmms_cli.kinematics.jacobian import geometric_jacobian, manipulability, parse_task, scaled_jacobian
from rmms_cli.modular.assembly import modular_fk
from tests.conftest import CONFIGS, run_cli

ARMS = {n: load_arm(str(CONFIGS / f"{n}.yaml")) for n in ("planar_3dof", "rmms_6dof", "rmms_7dof", "cylindrical_rppr")}
EXPERIMENTS = ["experiment_planar_3dof", "experiment_6dof", "experiment_7dof"]
PAPER_OMEGA_I = {"experiment_planar_3dof": 4.0e-2, "experiment_6dof": 1.6e-3, "experiment_7dof": 2.5e-3}


def _state(name, u, task):
    arm = ARMS[name]
    lo = np.where(np.isfinite(arm.dh.limits[:, 0]), arm.dh.limits[:, 0], -np.pi)
    hi = np.where(np.isfinite(arm.dh.limits[:, 1]), arm.dh.limits[:, 1], np.pi)
    q = lo + (hi - lo) * np.asarray(u[: arm.n])
    J = scaled_jacobian(geometric_jacobian(arm.dh, q), arm.dh.prismatic, arm.dh.length_scale())
    return J[list(parse_task(task)), :]


@settings(max_examples=80, deadline=None)
@given(
    name=st.sampled_from(sorted(ARMS)),
    task=st.sampled_from(["full", "position", "planar"]),
    u=st.lists(st.floats(0.0, 1.0), min_size=7, max_size=7),
    dx=st.lists(st.floats(-1.0, 1.0), min_size=6, max_size=6),
    lam=st.floats(0.0, 10.0),
)
def test_sr_step_never_longer_than_pinv_and_equal_at_lambda_zero(name, task, u, dx, lam):
    J = _state(name, u, task)
    e = np.array(dx[: J.shape[0]])
    pinv = step(J, e, 0.0)
    sr = step(J, e, lam)
    assert np.linalg.norm(sr) <= np.linalg.norm(pinv) * (1 + 1e-12) + 1e-15
    np.testing.assert_array_equal(step(J, e, 0.0), pinv)
    # against independent formulas (numpy's pseudoinverse; J^T (J J^T + λI)^-1 when J J^T is invertible)
    sv = np.linalg.svd(J, compute_uv=False)
    if sv[-1] > 1e-6 * sv[0]:
        np.testing.assert_allclose(pinv, np.linalg.pinv(J) @ e, rtol=1e-7, atol=1e-9 * np.linalg.norm(pinv))
        if J.shape[0] <= J.shape[1]:
            explicit = J.T @ np.linalg.solve(J @ J.T + lam * np.eye(J.shape[0]), e)
            np.testing.assert_allclose(sr, explicit, rtol=1e-7, atol=1e-9 * max(1.0, np.linalg.norm(sr)))
            np.testing.assert_allclose(step(J, e, 0.0), J.T @ np.linalg.solve(J @ J.T, e), rtol=1e-7, atol=1e-9 * np.linalg.norm(pinv))


def test_square_pinv_is_the_inverse():
    J = _state("rmms_6dof", [0.3, 0.6, 0.2, 0.7, 0.4, 0.55, 0.0], "full")
    e = np.linspace(-1, 1, 6)
    np.testing.assert_allclose(step(J, e, 0.0), np.linalg.solve(J, e), rtol=1e-9)


def test_pinv_at_an_exact_singularity_is_finite():
    J = scaled_jacobian(geometric_jacobian(ARMS["rmms_6dof"].dh, np.zeros(6)), ARMS["rmms_6dof"].dh.prismatic, 0.49)
    dq = step(J, np.ones(6), 0.0)
    assert np.all(np.isfinite(dq))


@pytest.mark.parametrize("config", EXPERIMENTS)
def test_experiment_runs_and_reports_both_methods(config):
    res = run_cli("experiment", "singularity", CONFIGS / f"{config}.yaml", "--json")
    assert res.exit_code == 0, res
    obj = json.loads(res.stdout)
    assert set(obj["methods"]) == {"pinv", "sr"}
    arm = load_arm(str(CONFIGS / f"{config}.yaml"))
    spec = parse_experiment(arm.assembly.metadata["experiment"], arm.dh)
    w0 = manipulability(arm.dh, spec.start, spec.task)
    for r in obj["methods"].values():
        assert r["omega_start"] == pytest.approx(w0)
        assert r["omega_start"] == pytest.approx(PAPER_OMEGA_I[config], rel=0.05)  # the chosen start states
        assert len(r["omega_path"]) == obj["points"] + 1
        assert r["max_dq"] > 0 and np.isfinite(r["max_dq"]) and r["steps"] > 0
        assert r["omega_end"] == pytest.approx(manipulability(arm.dh, np.array(r["q_end"]), spec.task))
    assert obj["methods"]["pinv"]["lambda0"] == 0.0
    assert obj["methods"]["sr"]["lambda0"] == pytest.approx(0.1 * obj["eps"])
    human = run_cli("experiment", "singularity", CONFIGS / f"{config}.yaml")
    assert human.exit_code == 0 and "pinv" in human.stdout and "sr" in human.stdout and "ω_f" in human.stdout


def test_lambda0_option_changes_sr_only():
    path = CONFIGS / "experiment_planar_3dof.yaml"
    a = json.loads(run_cli("experiment", "singularity", path, "--json", "--mu", "1").stdout)["methods"]
    b = json.loads(run_cli("experiment", "singularity", path, "--json", "--mu", "1", "--lambda0", "0.01").stdout)["methods"]
    assert a["pinv"] == b["pinv"]
    assert b["sr"]["lambda0"] == 0.01 and b["sr"]["max_lambda"] > a["sr"]["max_lambda"] > 0


def test_plot_writes_png(tmp_path):
    pytest.importorskip("matplotlib")
    out = tmp_path / "omega.png"
    res = run_cli("experiment", "singularity", CONFIGS / "experiment_6dof.yaml", "--plot", out)
    assert res.exit_code == 0, res
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_plot_without_matplotlib_is_a_clear_error(monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    res = run_cli("experiment", "singularity", CONFIGS / "experiment_6dof.yaml", "--plot", tmp_path / "x.png")
    assert res.exit_code == 2
    assert "--plot needs matplotlib" in res.stderr and "pip install" in res.stderr


def test_config_without_experiment_is_exit_2():
    res = run_cli("experiment", "singularity", CONFIGS / "rmms_6dof.yaml")
    assert res.exit_code == 2 and "no 'experiment:' section" in res.stderr


@pytest.mark.parametrize(
    "raw, match",
    [
        ({"start": [0, 1], "path": [{"translate": [0, 0, 0.01], "steps": 2}]}, r"experiment.start: expected a list of 6 numbers"),
        ({"start": [0] * 6, "path": [{"translate": [0, 0, 0.01], "steps": 0}]}, r"experiment.path\[0\].steps: expected an integer from 1 to 100000"),
        ({"start": [0] * 6, "path": [{"move": [0, 0, 0.01], "steps": 2}]}, r"experiment.path\[0\].move: unknown key"),
        ({"start": [0] * 6, "path": []}, r"experiment.path: expected a non-empty list"),
        ({"start": [0] * 6, "path": [{"steps": 2}], "eps": -1}, r"experiment.eps: expected a number from 1e-15 to 1, got -1"),
        ({"start": [0] * 6, "path": [{"steps": 2}], "task": "abc"}, r"experiment.task: unknown task part"),
        ({"start": [0, 0, 0, 0, 500, 0], "path": [{"steps": 2}]}, r"experiment.start\[4\]: .*outside the joint limits"),
        ({"start": [0] * 6, "path": [{"steps": 2}], "speed": 1}, r"experiment.speed: unknown key"),
        ({"path": [{"steps": 2}]}, r"experiment.start: missing required field"),
        ({"start": [0] * 6}, r"experiment.path: give exactly one of path \(segments\) or toward"),
        ({"start": [0] * 6, "toward": [0] * 5}, r"experiment.toward: expected a list of 6 numbers"),
        ({"start": [0] * 6, "toward": [0] * 6, "fractions": [0.5, 2.5]}, r"experiment.fractions\[1\]: expected a number from 1e-06 to 2,"),
        ({"start": [0] * 6, "toward": [0] * 6, "points": 0}, r"experiment.points: expected an integer from 1"),
        ({"start": [0] * 6, "toward": [0] * 6, "roundtrip": {"via": [0] * 6, "legs": 2}}, r"experiment.roundtrip.legs: unknown key"),
        ({"start": [0] * 6, "toward": [0] * 6, "roundtrip": {"points": 3}}, r"experiment.roundtrip.via: missing required field"),
    ],
)
def test_experiment_validation(raw, match):
    with pytest.raises(RmmsInputError, match=match):
        parse_experiment(raw, ARMS["rmms_6dof"].dh, "cfg.yaml")


def test_experiment_validation_via_cli(tmp_path):
    text = (CONFIGS / "experiment_6dof.yaml").read_text().replace("  toward: [0, 20, 0, 0, 30, 0]\n", "  path:\n    - {translate: [0.0003, 0, 0.0009], steps: -3}\n")
    text = text.replace("../modules_db/rmms.yaml", str(CONFIGS.parent / "modules_db" / "rmms.yaml"))
    cfg = tmp_path / "bad.yaml"
    cfg.write_text(text)
    res = run_cli("experiment", "singularity", cfg)
    assert res.exit_code == 2
    assert "experiment.path[0].steps: expected an integer from 1 to 100000 (path points on this segment), got -3" in res.stderr


# --------------------------------------------------------------------------- the protocol on the tracking loop


@pytest.mark.parametrize("config", EXPERIMENTS)
def test_table1_paths_head_for_the_singular_configuration_inside_the_workspace(config):
    arm = load_arm(str(CONFIGS / f"{config}.yaml"))
    spec = parse_experiment(arm.assembly.metadata["experiment"], arm.dh)
    assert manipulability(arm.dh, spec.toward, spec.task) < 1e-12  # toward is singular
    full = spec.path_to(arm.dh, 1.0)
    # the last point of the full path is the pose of the singular configuration: the arm can be there
    np.testing.assert_allclose(full[-1], modular_fk(arm.chain, spec.toward), atol=1e-12)
    for f in spec.fractions:
        path = spec.path_to(arm.dh, f)
        assert path.shape[0] == spec.points
        start = modular_fk(arm.chain, spec.start)[:3, 3]
        # a straight line: every point on the segment from the start to the last point, in order
        d = np.linalg.norm(path[:, :3, 3] - start, axis=1)
        assert np.all(np.diff(d) > 0)
        np.testing.assert_allclose(d[-1], f * np.linalg.norm(full[-1][:3, 3] - start), rtol=1e-9)


@pytest.mark.parametrize("config", EXPERIMENTS)
def test_table1_every_reached_point_is_on_the_path_by_modular_fk(config):
    arm = load_arm(str(CONFIGS / f"{config}.yaml"))
    spec = parse_experiment(arm.assembly.metadata["experiment"], arm.dh)
    targets = spec.path_to(arm.dh, 1.0)
    for method in ("pinv", "sr"):
        r = closed_loop(arm.dh, spec, method, targets=targets)
        assert r["q"].shape == (spec.points + 1, arm.n)
        np.testing.assert_allclose(r["omega"], manipulability(arm.dh, r["q"], spec.task), rtol=1e-9)
        rows = np.asarray(spec.task)
        for q, T in zip(r["q"][1:], targets):
            e = pose_error(modular_fk(arm.chain, q), T, arm.dh.length_scale())[rows]
            assert np.max(np.abs(e)) <= spec.eps * (1 + 1e-6)  # reached within eps (the json says 10/10)
        assert r["converged_points"] == spec.points


@pytest.mark.parametrize("config", EXPERIMENTS)
def test_paper_mu_never_switches_lambda_on_here_so_sr_equals_pinv(config):
    """With μ = 1/√10, λ > 0 needs ω to fall by 3.16x in one Newton step; along these paths it never does."""
    arm = load_arm(str(CONFIGS / f"{config}.yaml"))
    spec = parse_experiment(arm.assembly.metadata["experiment"], arm.dh)
    targets = spec.path_to(arm.dh, 1.0)
    pinv, sr = closed_loop(arm.dh, spec, "pinv", targets=targets), closed_loop(arm.dh, spec, "sr", targets=targets)
    assert sr["max_lambda"] == 0.0
    np.testing.assert_array_equal(sr["q"], pinv["q"])
    assert np.min(pinv["omega"][1:] / pinv["omega"][:-1]) > spec.mu


@pytest.mark.parametrize("config", EXPERIMENTS)
def test_with_mu_one_sr_ends_less_singular_than_pinv(config):
    """The paper's ordering (sr's ω_f above pinv's) appears once λ switches on whenever ω falls (μ = 1)."""
    arm = load_arm(str(CONFIGS / f"{config}.yaml"))
    spec = dataclasses.replace(parse_experiment(arm.assembly.metadata["experiment"], arm.dh), mu=1.0)
    targets = spec.path_to(arm.dh, 1.0)
    pinv, sr = closed_loop(arm.dh, spec, "pinv", targets=targets), closed_loop(arm.dh, spec, "sr", targets=targets)
    assert sr["max_lambda"] > 0
    assert sr["omega_end"] > pinv["omega_end"]


def test_roundtrip_returns_to_the_start_pose_and_reports_omega_on_return():
    config = CONFIGS / "experiment_planar_3dof.yaml"
    res = run_cli("experiment", "roundtrip", config, "--json")
    assert res.exit_code == 0, res
    obj = json.loads(res.stdout)
    arm = load_arm(str(config))
    spec = parse_experiment(arm.assembly.metadata["experiment"], arm.dh)
    start = modular_fk(arm.chain, spec.start)[:2, 3]
    far = modular_fk(arm.chain, spec.roundtrip["via"])[:2, 3]
    assert np.linalg.norm(far - start) > 0.3  # a distant point
    for r in obj["methods"].values():
        q_end = np.array(r["q_end"])
        np.testing.assert_allclose(modular_fk(arm.chain, q_end)[:2, 3], start, atol=spec.eps * arm.dh.length_scale() * 2)
        assert r["omega_end"] == pytest.approx(manipulability(arm.dh, q_end, "xy"))
        assert r["omega_via"] == pytest.approx(r["omega_path"][obj["points"] // 2])
        assert len(r["omega_path"]) == obj["points"] + 1
    human = run_cli("experiment", "roundtrip", config)
    assert human.exit_code == 0 and "ω on return" in human.stdout and "8.82e-02" in human.stdout


def test_roundtrip_without_section_is_exit_2():
    res = run_cli("experiment", "roundtrip", CONFIGS / "experiment_6dof.yaml")
    assert res.exit_code == 2 and "roundtrip" in res.stderr


def test_explicit_path_segments_still_run():
    arm = ARMS["rmms_6dof"]
    raw = {"start": [0, 20, 0.35, 0, 30, 0], "path": [{"translate": [0.0003, 0, 0.0009], "steps": 5}], "max_iter": 10}
    spec = parse_experiment(raw, arm.dh)
    r = singularity_experiment(arm.dh, spec)
    assert r["pinv"]["points"] == 5 and len(r["pinv"]["omega"]) == 6
