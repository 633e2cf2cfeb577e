"""Readings of the Table 1 protocol (experiments/protocols, issue 24): the options, their bounds, and the table of docs/experiments.md."""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmms_cli.arm import load_arm
from rmms_cli.errors import RmmsInputError
from rmms_cli.experiments.protocols import (
    MAX_PAST_REACH,
    READINGS,
    paper_ordering,
    past_reach_goal,
    run_reading,
    with_protocol,
)
from rmms_cli.experiments.singularity import closed_loop, parse_experiment
from rmms_cli.ik import pose_error
from rmms_cli.kinematics.jacobian import manipulability
from rmms_cli.limits import MAX_EXPERIMENT_STEPS
from rmms_cli.modular.assembly import modular_fk
from tests.conftest import CONFIGS, run_cli

EXPERIMENTS = ["experiment_planar_3dof", "experiment_6dof", "experiment_7dof"]
REPO = CONFIGS.parent


def _load(config):
    arm = load_arm(str(CONFIGS / f"{config}.yaml"))
    return arm, parse_experiment(arm.assembly.metadata["experiment"], arm.dh)


ARM_6DOF = _load("experiment_6dof")


# --------------------------------------------------------------------------- (a) point-to-point, (b) one step per point


@pytest.mark.parametrize("config", EXPERIMENTS)
def test_one_point_is_one_solve_from_the_start_to_the_singular_pose(config):
    arm, spec = _load(config)
    p2p = with_protocol(spec, arm.dh, points=1, fractions=[1.0])
    assert p2p.targets.shape == (1, 4, 4)
    np.testing.assert_allclose(p2p.targets[0], modular_fk(arm.chain, spec.toward), atol=1e-12)
    runs = {method: closed_loop(arm.dh, p2p, method) for method in ("pinv", "sr")}
    for r in runs.values():
        assert r["points"] == 1 and r["q"].shape == (2, arm.n) and 1 <= r["steps"] <= spec.max_iter
        e = pose_error(modular_fk(arm.chain, r["q_end"]), p2p.targets[0], arm.dh.length_scale())[list(spec.task)]
        assert np.max(np.abs(e)) <= spec.eps * (1 + 1e-6)  # the solve reached the goal: its ω_f is that of a reached pose
        assert r["omega_end"] == pytest.approx(float(manipulability(arm.dh, r["q_end"], spec.task)))
    # with the paper's μ the switch of equation (10) never fires on the one solve: sr is pinv
    assert runs["sr"]["max_lambda"] == 0.0
    np.testing.assert_array_equal(runs["sr"]["q"], runs["pinv"]["q"])


@pytest.mark.parametrize("config", EXPERIMENTS)
def test_one_newton_step_per_point_is_the_shipped_run_here_since_every_point_converges_in_one_step(config):
    arm, spec = _load(config)
    one = with_protocol(spec, arm.dh, max_iter=1, fractions=[1.0])
    ten = with_protocol(spec, arm.dh, fractions=[1.0])
    assert one.max_iter == 1 and ten.max_iter == spec.max_iter
    for method in ("pinv", "sr"):
        a, b = closed_loop(arm.dh, one, method), closed_loop(arm.dh, ten, method)
        assert a["steps"] == a["points"] == spec.points  # one Newton step per path point
        assert b["steps"] == spec.points  # the shipped run takes one step per point as well ...
        np.testing.assert_array_equal(a["q"], b["q"])  # ... so the two are the same run
        for q, T in zip(a["q"][1:], one.targets):
            e = pose_error(modular_fk(arm.chain, q), T, arm.dh.length_scale())[list(spec.task)]
            assert np.max(np.abs(e)) <= spec.eps * (1 + 1e-6)


# --------------------------------------------------------------------------- (c) goals past the reach


@pytest.mark.parametrize("config", EXPERIMENTS)
@pytest.mark.parametrize("distance", [1e-4, 1e-3])
def test_the_goal_past_the_reach_is_that_far_from_every_pose_the_arm_can_take(config, distance):
    """Independent oracle: scipy's least squares on the modular FK, from several starts.

    With the orientation held (its rows weighted 1e4), no pose comes nearer to the goal than the
    distance; with position and orientation weighted alike (1 m as 1 rad), none nearer than 0.99 of
    it (turning the tool moves the tool point, so a little of the distance can be traded).
    """
    optimize = pytest.importorskip("scipy.optimize")
    arm, spec = _load(config)
    goal = past_reach_goal(arm.dh, spec, distance)
    T1 = modular_fk(arm.chain, spec.toward)
    np.testing.assert_allclose(goal[:3, :3], T1[:3, :3], atol=1e-15)  # orientation kept
    assert np.linalg.norm(goal[:3, 3] - T1[:3, 3]) == pytest.approx(distance, rel=1e-9)
    rows = np.asarray(spec.task)
    rng = np.random.default_rng(0)
    for weight, low in ((1e4, 1 - 1e-4), (1.0, 0.99)):
        w = np.where(rows < 3, 1.0, weight)

        def residual(q, w=w):
            return w * pose_error(modular_fk(arm.chain, q), goal, 1.0)[rows]

        best = math.inf
        for k in range(6):
            q0 = spec.toward + (0 if k == 0 else rng.normal(0, 0.05, arm.n))
            fit = optimize.least_squares(residual, q0, xtol=1e-15, ftol=1e-15, gtol=1e-15)
            best = min(best, float(np.linalg.norm(residual(fit.x))))
        assert low * distance <= best <= distance * (1 + 1e-6)  # past the reach by about the distance (the stretched arm is that far)


@pytest.mark.parametrize("config", EXPERIMENTS)
def test_past_reach_path_heads_from_the_start_to_the_goal(config):
    arm, spec = _load(config)
    s = with_protocol(spec, arm.dh, past_reach=1e-3, fractions=[1.0])
    goal = past_reach_goal(arm.dh, spec, 1e-3)
    np.testing.assert_allclose(s.targets[-1], goal, atol=1e-12)
    start = modular_fk(arm.chain, spec.start)[:3, 3]
    d = s.targets[:, :3, 3] - start
    np.testing.assert_allclose(np.cross(d, goal[:3, 3] - start), 0.0, atol=1e-15)  # on the straight line
    assert np.all(np.diff(np.linalg.norm(d, axis=1)) > 0)


@pytest.mark.parametrize("config", EXPERIMENTS)
def test_fractions_beyond_one_continue_the_line_past_the_singular_pose(config):
    arm, spec = _load(config)
    start = modular_fk(arm.chain, spec.start)[:3, 3]
    end = modular_fk(arm.chain, spec.toward)[:3, 3]
    s = with_protocol(spec, arm.dh, fractions=[2.0])
    np.testing.assert_allclose(s.targets[-1][:3, 3], start + 2.0 * (end - start), atol=1e-12)
    np.testing.assert_allclose(s.targets[spec.points // 2 - 1][:3, 3], end, atol=1e-12)  # halfway is the singular pose


# --------------------------------------------------------------------------- (d) μ, and the ordering


def test_paper_ordering_of_the_papers_own_table_1_is_yes():
    paper = {"planar": (4.0e-2, 6.2e-3, 8.4e-3), "6-DOF": (1.6e-3, 1.1e-7, 1.9e-6), "7-DOF": (2.5e-3, 3.5e-5, 1.1e-4)}
    assert {paper_ordering(*v) for v in paper.values()} == {"yes"}
    assert paper_ordering(1e-2, 3e-3, 3e-3) == "sr = pinv"
    assert paper_ordering(1e-2, 3e-3, 2e-3) == "sr deeper"
    assert paper_ordering(1e-2, 3e-3, 2e-2) == "above ω_i"


@pytest.mark.parametrize("config", EXPERIMENTS)
def test_mu_one_is_the_reading_where_the_ordering_appears_on_every_arm(config):
    arm, spec = _load(config)
    by_name = {r.options: r for r in READINGS}
    shipped, mu1 = run_reading(arm.dh, spec, by_name[""]), run_reading(arm.dh, spec, by_name["--mu 1"])
    assert shipped["ordering"] == "sr = pinv" and shipped["max_lambda"] == 0.0
    assert mu1["ordering"] == "yes" and mu1["max_lambda"] > 0
    assert mu1["omega_f"]["pinv"] == shipped["omega_f"]["pinv"]  # μ only changes sr
    for res in (shipped, mu1):
        assert res["omega_i"] == pytest.approx(float(manipulability(arm.dh, spec.start, spec.task)))


# --------------------------------------------------------------------------- bounds


@pytest.mark.parametrize(
    "kwargs, source",
    [
        ({"points": 0}, "points"),
        ({"points": 2.5}, "points"),
        ({"points": True}, "points"),
        ({"max_iter": 0}, "max_iter"),
        ({"max_iter": 10**9}, "max_iter"),
        ({"fractions": []}, "fractions"),
        ({"fractions": [0.5, 2.5]}, "fractions"),
        ({"fractions": [float("nan")]}, "fractions"),
        ({"mu": 0.0}, "mu"),
        ({"mu": 1.5}, "mu"),
        ({"past_reach": 0.0}, "past_reach"),
        ({"past_reach": -1e-3}, "past_reach"),
        ({"past_reach": MAX_PAST_REACH * 2}, "past_reach"),
        ({"past_reach": float("inf")}, "past_reach"),
        ({"points": 100_000, "max_iter": 100}, "max_iter"),
    ],
)
def test_every_setting_has_a_bound(kwargs, source):
    arm, spec = _load("experiment_6dof")
    with pytest.raises(RmmsInputError) as info:
        with_protocol(spec, arm.dh, **kwargs)
    assert info.value.source == source


def test_the_total_of_newton_steps_is_bounded():
    arm, spec = _load("experiment_6dof")
    with pytest.raises(RmmsInputError, match=f"limit of {MAX_EXPERIMENT_STEPS}"):
        with_protocol(spec, arm.dh, points=MAX_EXPERIMENT_STEPS // spec.max_iter // len(spec.fractions) + 1)


def test_an_explicit_path_takes_no_path_options():
    arm = load_arm(str(CONFIGS / "rmms_6dof.yaml"))
    spec = parse_experiment({"start": [0, 20, 0.35, 0, 30, 0], "path": [{"translate": [0.0003, 0, 0.0009], "steps": 5}]}, arm.dh)
    for kwargs in ({"points": 3}, {"fractions": [0.5]}, {"past_reach": 1e-3}):
        with pytest.raises(RmmsInputError, match="explicit `path`"):
            with_protocol(spec, arm.dh, **kwargs)
    assert with_protocol(spec, arm.dh, max_iter=1).max_iter == 1  # the Newton steps per point apply to any path


# --------------------------------------------------------------------------- the command line


def test_the_options_reach_the_run():
    path = CONFIGS / "experiment_6dof.yaml"
    res = run_cli("experiment", "singularity", path, "--json", "--points", "3", "--max-iter", "2", "--fraction", "0.5", "--fraction", "1.5")
    assert res.exit_code == 0, res
    obj = json.loads(res.stdout)
    assert obj["max_iter"] == 2 and [run["fraction"] for run in obj["runs"]] == [0.5, 1.5]
    for run in obj["runs"]:
        for r in run["methods"].values():
            assert r["points"] == 3 and len(r["omega_path"]) == 4 and r["steps"] <= 3 * 2
    far = json.loads(run_cli("experiment", "singularity", path, "--json", "--past-reach", "1e-3", "--fraction", "1").stdout)
    arm, spec = _load("experiment_6dof")
    goal = past_reach_goal(arm.dh, spec, 1e-3)
    assert far["runs"][0]["path_length"] == pytest.approx(float(np.linalg.norm(goal[:3, 3] - modular_fk(arm.chain, spec.start)[:3, 3])))
    rt = json.loads(run_cli("experiment", "roundtrip", CONFIGS / "experiment_planar_3dof.yaml", "--json", "--max-iter", "3").stdout)
    assert rt["max_iter"] == 3 and all(r["steps"] <= 3 * rt["points"] for r in rt["methods"].values())


@pytest.mark.parametrize(
    "args, flag",
    [
        (["--points", "0"], "--points"),
        (["--max-iter", "0"], "--max-iter"),
        (["--fraction", "3"], "--fraction"),
        (["--fraction", "nan"], "--fraction"),
        (["--past-reach", "0"], "--past-reach"),
        (["--past-reach", "1"], "--past-reach"),
    ],
)
def test_a_bad_option_is_exit_2_and_one_line_naming_it(args, flag):
    res = run_cli("experiment", "singularity", CONFIGS / "experiment_6dof.yaml", *args)
    assert res.exit_code == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"Error: {flag}: expected"), res.stderr


# --------------------------------------------------------------------------- docs/experiments.md


def test_the_table_of_readings_in_the_docs_is_what_the_script_measures():
    """benchmarks/experiment_protocols.py runs every reading on the three arms (a few seconds); docs/experiments.md shows its table."""
    out = subprocess.run([sys.executable, str(REPO / "benchmarks" / "experiment_protocols.py")], capture_output=True, text=True, timeout=120, check=True)
    table = [line for line in out.stdout.splitlines() if line.startswith("|")]
    assert len(table) == 3 + len(READINGS)
    docs = (REPO / "docs" / "experiments.md").read_text(encoding="utf-8")
    assert "\n".join(table) in docs


def test_past_reach_needs_a_singular_toward():
    arm, spec = _load("experiment_6dof")
    bent = dataclasses.replace(spec, toward=spec.start)  # the start: nearly singular (ω 1.6e-3), not singular
    with pytest.raises(RmmsInputError, match="not singular") as info:
        with_protocol(bent, arm.dh, past_reach=1e-3)
    assert info.value.source == "past_reach"


@settings(max_examples=60, deadline=None)
@given(f=st.floats(allow_nan=True, allow_infinity=True), points=st.integers(-3, 40), max_iter=st.integers(-3, 40))
def test_any_settings_give_the_path_asked_for_or_a_bounded_refusal(f, points, max_iter):
    arm, spec = ARM_6DOF
    try:
        s = with_protocol(spec, arm.dh, points=points, max_iter=max_iter, fractions=[f])
    except RmmsInputError as exc:
        assert exc.source in {"points", "max_iter", "fractions"}
        assert not (1e-6 <= f <= 2.0 and 1 <= points and 1 <= max_iter)
        return
    assert 1e-6 <= f <= 2.0 and points >= 1 and max_iter >= 1
    assert s.points == points and s.max_iter == max_iter and s.targets.shape == (points, 4, 4)
    start, end = modular_fk(arm.chain, spec.start)[:3, 3], modular_fk(arm.chain, spec.toward)[:3, 3]
    np.testing.assert_allclose(s.targets[-1][:3, 3], start + f * (end - start), atol=1e-12)
