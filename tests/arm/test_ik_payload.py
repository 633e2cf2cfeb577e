"""``Arm.ik(payload=...)`` (issue 22): a solution over an effort limit is not converged, the solver goes on.

Each planted case is checked by oracles that are not the program's: the pose by the modular chain product
(:func:`rmms_cli.modular.assembly.modular_fk`), the torques by Pinocchio (the 6-joint arm, modelled from its
modules by :func:`tests.dynamics.arms.modular_model`) or by hand statics (the planar arm below).

The planar arm turns about the world y axis twice (``Jo = Rot(x, -90)``), bar 1 (length A) then bar 2
(length B). A point at distance r along bar 1 is at height ``-r sin q1``, along bar 2 at
``-(A sin q1 + r sin(q1 + q2))``; the torque that holds it is ∂U/∂q, U = m g z (g = 9.81 along -z):

    τ1 = -g [M1 R1 cos q1 + (H2 + M2 + P) A cos q1 + (M2 R2 + P B) cos(q1 + q2)],
    τ2 = -g (M2 R2 + P B) cos(q1 + q2).

The target (0.5, 0, -0.4) m has two solutions: bar 1 level and bar 2 hanging straight down (q = (0°, 90°),
τ2 = 0), and its mirror image about the line to the target (q ≈ (77.3°, -90°), bar 2 12.7° off level, τ2 ≈
-9.6 N·m with 2 kg). With joint 2's limit of 6 N·m only the first holds the payload; a start near the second
makes the solver's first attempt converge there.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import rmms_cli
from rmms_cli.arm.solve import EffortCheck, analytic_with_effort, batch_chunk
from rmms_cli.dynamics.inertial import Inertial
from rmms_cli.dynamics.links import module_inertials
from rmms_cli.errors import RmmsInputError
from rmms_cli.ik import IKOptions, result_to_json
from rmms_cli.modular.assembly import modular_fk

REPO = Path(__file__).resolve().parents[2]

G = 9.81
M1, R1, A = 2.0, 0.25, 0.5
M2, R2, B = 1.0, 0.2, 0.4
H2 = 0.5
EFFORT1, EFFORT2 = 30.0, 6.0
PLANAR = f"""\
units: {{length: m, angle: deg}}
modules:
  pitch1: {{kind: joint, joint: revolute, Jo: "Rot(x, -90)", Ju: "Rot(x, 90)", limits: [-180, 180], effort: {EFFORT1}, mass: 0}}
  pitch2: {{kind: joint, joint: revolute, Jo: "Rot(x, -90)", Ju: "Rot(x, 90)", limits: [-180, 180], effort: {EFFORT2}, mass: {H2}}}
  bar1: {{kind: link, L: "Trans({A}, 0, 0)", mass: {M1}, com: [{R1}, 0, 0]}}
  bar2: {{kind: link, L: "Trans({B}, 0, 0)", mass: {M2}, com: [{R2}, 0, 0]}}
  bare: {{kind: link, L: "Trans({B}, 0, 0)"}}
sequence: [pitch1, bar1, pitch2, bar2]
"""
PAYLOAD = 2.0
TARGET = np.array([[1.0, 0, 0, 0.5], [0, 1, 0, 0], [0, 0, 1, -0.4], [0, 0, 0, 1]])
NEAR_THE_OTHER = np.radians([70.0, -80.0])  # a start in the basin of the branch over joint 2's limit
#: Both branches of this target keep bar 2 within 25° of level: with 2 kg joint 2 needs > 8 N·m either way.
FAR_TARGET = np.array([[1.0, 0, 0, 0.85], [0, 1, 0, 0], [0, 0, 1, -0.1], [0, 0, 0, 1]])


def hand_torque(q: np.ndarray, payload: float = PAYLOAD) -> np.ndarray:
    """The module docstring's statics."""
    q1, q2 = float(q[0]), float(q[1])
    outer = (M2 * R2 + payload * B) * math.cos(q1 + q2)
    return -G * np.array([M1 * R1 * math.cos(q1) + (H2 + M2 + payload) * A * math.cos(q1) + outer, outer])


@pytest.fixture(scope="module")
def planar(tmp_path_factory) -> rmms_cli.Arm:
    path = tmp_path_factory.mktemp("arm") / "planar.yaml"
    path.write_text(PLANAR)
    return rmms_cli.load(str(path))


def assert_on_target(arm, q: np.ndarray, target: np.ndarray, position_only: bool) -> None:
    T = modular_fk(arm.chain, q)
    assert np.allclose(T[:3, 3], target[:3, 3], atol=1e-6)
    if not position_only:
        assert np.allclose(T[:3, :3], target[:3, :3], atol=1e-6)


# ------------------------------------------------------------------ the numeric solver: the next restarts


def test_the_first_attempt_over_the_limit_sends_the_solver_to_its_restarts(planar):
    plain = planar.ik(TARGET, NEAR_THE_OTHER, method="sr", task="xz")
    assert plain.converged and plain.restarts_used == 0  # the plant: the first attempt converges ...
    assert abs(hand_torque(plain.q)[1]) > 1.2 * EFFORT2  # ... on the branch that cannot hold 2 kg
    assert plain.tau is None and plain.within_effort is None and "tau" not in result_to_json(plain)

    r = planar.ik(TARGET, NEAR_THE_OTHER, method="sr", task="xz", payload=PAYLOAD)
    assert r.converged and r.within_effort and r.message == ""
    assert r.restarts_used > 0
    assert_on_target(planar, r.q, TARGET, position_only=True)
    tau = hand_torque(r.q)
    np.testing.assert_allclose(r.tau, tau, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(r.load, np.abs(tau) / [EFFORT1, EFFORT2], rtol=1e-9, atol=1e-12)
    assert np.all(np.abs(tau) <= [EFFORT1, EFFORT2])
    obj = result_to_json(r)
    assert obj["converged"] is True and obj["within_effort"] is True
    np.testing.assert_allclose(obj["tau"], tau, rtol=1e-9, atol=1e-9)


def test_no_attempt_within_effort_is_not_converged_and_says_so(planar):
    assert planar.ik(FAR_TARGET, method="sr", task="xz", restarts=12).converged  # only the effort limit stands in the way
    r = planar.ik(FAR_TARGET, method="sr", task="xz", restarts=12, payload=PAYLOAD)
    assert not r.converged and r.within_effort is False
    assert "over an effort limit" in r.message and "joint 2" in r.message
    assert_on_target(planar, r.q, FAR_TARGET, position_only=True)  # the least loaded of the attempts that reached it
    tau = hand_torque(r.q)
    np.testing.assert_allclose(r.tau, tau, rtol=1e-9, atol=1e-9)
    assert abs(tau[1]) > EFFORT2
    obj = result_to_json(r)
    assert obj["converged"] is False and obj["within_effort"] is False and "over an effort limit" in obj["message"]


def test_without_restarts_an_answer_over_the_limit_is_not_converged(planar):
    r = planar.ik(TARGET, NEAR_THE_OTHER, method="sr", task="xz", restarts=0, payload=PAYLOAD)
    assert not r.converged and "1 converged attempt, every one over" in r.message


def test_a_batch_gives_each_target_the_answer_it_gets_alone(planar):
    targets = np.stack([TARGET, FAR_TARGET, TARGET])
    starts = np.stack([NEAR_THE_OTHER, np.zeros(2), np.zeros(2)])
    batch = planar.ik(targets, starts, method="sr", task="xz", restarts=12, payload=PAYLOAD)
    for k in range(3):
        alone = planar.ik(targets[k], starts[k], method="sr", task="xz", restarts=12, payload=PAYLOAD)
        assert batch[k].converged == alone.converged and batch[k].restarts_used == alone.restarts_used
        np.testing.assert_allclose(batch[k].q, alone.q, atol=1e-12)
        np.testing.assert_allclose(batch[k].tau, hand_torque(batch[k].q), rtol=1e-9, atol=1e-9)
    assert [r.converged for r in batch] == [True, False, True]


def test_the_batch_chunk_of_rmms_ik_targets_applies_the_check(planar):
    options = IKOptions(method="sr", task="xz", restarts=12)
    chunk = batch_chunk(planar, None, NEAR_THE_OTHER, False, options, rows=2, check=EffortCheck(planar, PAYLOAD))
    out = chunk(np.stack([TARGET, FAR_TARGET]))
    assert out[0].converged and out[0].within_effort and not out[1].converged
    for r in out:
        np.testing.assert_allclose(r.tau, hand_torque(r.q), rtol=1e-9, atol=1e-9)


def test_a_payload_com_and_gravity_are_those_of_arm_torque(planar):
    r = planar.ik(TARGET, method="sr", task="xz", payload=(1.0, [0.05, 0.0, 0.0]), gravity=(0.0, 0.0, -3.0))
    assert r.converged
    np.testing.assert_allclose(r.tau, planar.torque(r.q, payload=(1.0, [0.05, 0.0, 0.0]), gravity=(0.0, 0.0, -3.0)), rtol=1e-12)
    q1, q2 = r.q
    outer = (M2 * R2 + 1.0 * (B + 0.05)) * math.cos(q1 + q2)
    np.testing.assert_allclose(r.tau[1], -3.0 * outer, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize(("kwargs", "source"), [
    ({"payload": -1.0}, "payload"),
    ({"payload": "heavy"}, "payload"),
    ({"payload": 1.0, "gravity": (0.0, 9.81)}, "gravity"),
    ({"payload": 1.0, "gravity": "down"}, "gravity"),
])
def test_a_bad_payload_or_gravity_is_an_input_error(planar, kwargs, source):
    with pytest.raises(RmmsInputError) as info:
        planar.ik(TARGET, method="sr", task="xz", **kwargs)
    assert info.value.source == source


def test_a_module_without_a_mass_is_an_input_error_naming_it(tmp_path):
    path = tmp_path / "bare.yaml"
    path.write_text(PLANAR.replace("sequence: [pitch1, bar1, pitch2, bar2]", "sequence: [pitch1, bar1, pitch2, bare]"))
    arm = rmms_cli.load(str(path))
    assert arm.ik(TARGET, method="sr", task="xz").converged  # kinematics needs no masses
    with pytest.raises(RmmsInputError, match="bare"):
        arm.ik(TARGET, method="sr", task="xz", payload=1.0)


# ------------------------------------------------------------------ the closed form: the other branches

#: rmms_6dof at this q (deg) has 4 closed-form solutions inside the limits; with 7.5 kg the one nearest to home
#: needs 106 % of joint 2's 45 N·m (the shoulder), its elbow-flipped twin 85 %.
PLANT_Q = np.radians([-21.0, 1.0, -87.0, -1.0, 85.0, -39.0])
HEAVY, TOO_HEAVY = 7.5, 11.0


@pytest.fixture(scope="module")
def six():
    return rmms_cli.load(str(REPO / "configs" / "rmms_6dof.yaml"))


def pinocchio_gravity(arm, Q: np.ndarray, payload: float) -> np.ndarray:
    pin = pytest.importorskip("pinocchio")
    from tests.dynamics.arms import modular_model

    bodies = [Inertial(0.0) if b is None else b for b in module_inertials(arm.assembly)]
    model = modular_model(pin, arm.assembly, bodies, Inertial(payload))
    data = model.createData()
    return np.array([pin.computeGeneralizedGravity(model, data, np.asarray(q, dtype=float)) for q in np.atleast_2d(Q)])


def test_the_closed_form_takes_the_nearest_branch_within_effort(six):
    target = modular_fk(six.chain, PLANT_Q)
    every = six.ik_all(target)
    Q = np.array([s.q for s in every])
    peak = np.max(np.abs(pinocchio_gravity(six, Q, HEAVY)) / six.effort, axis=1)
    assert peak[0] > 1.03 and np.any(peak < 0.97)  # the plant: the nearest is over, another within

    r = six.ik(target, payload=HEAVY)
    assert r.method == "analytic" and r.converged and r.within_effort and r.message == ""
    first = int(np.flatnonzero(peak <= 1.0)[0])
    np.testing.assert_allclose(r.q, Q[first], atol=1e-12)  # the nearest to home of those within effort
    assert_on_target(six, r.q, target, position_only=False)
    tau = pinocchio_gravity(six, r.q, HEAVY)[0]
    np.testing.assert_allclose(r.tau, tau, rtol=1e-9, atol=1e-9 * np.max(np.abs(tau)))
    assert np.all(np.abs(tau) <= six.effort)
    assert six.ik(target).converged and np.allclose(six.ik(target).q, Q[0])  # without the payload: the nearest


def test_the_closed_form_with_every_branch_over_the_limit_is_not_converged(six):
    target = modular_fk(six.chain, PLANT_Q)
    every = six.ik_all(target)
    Q = np.array([s.q for s in every])
    peak = np.max(np.abs(pinocchio_gravity(six, Q, TOO_HEAVY)) / six.effort, axis=1)
    assert np.all(peak > 1.0)
    r = six.ik(target, payload=TOO_HEAVY)
    assert not r.converged and r.within_effort is False
    assert f"{len(every)} solutions inside the joint limits, every one over" in r.message
    np.testing.assert_allclose(r.q, Q[int(np.argmin(peak))], atol=1e-12)  # the least loaded
    assert_on_target(six, r.q, target, position_only=False)


def test_the_closed_form_batch_and_its_chunk_agree_with_single_targets(six):
    rng = np.random.default_rng(7)
    qs = np.vstack([PLANT_Q, rng.uniform(-1.2, 1.2, (5, 6))])
    targets = modular_fk(six.chain, qs)
    batch = six.ik(targets, payload=HEAVY)
    solver = six.analytic_solver()
    chunked = analytic_with_effort(six, solver, solver.solve(targets, None), None, EffortCheck(six, HEAVY))
    via_chunk = batch_chunk(six, solver, None, False, check=EffortCheck(six, HEAVY))(targets)
    for k in range(len(qs)):
        alone = six.ik(targets[k], payload=HEAVY)
        for other in (batch[k], chunked[k], via_chunk[k]):
            assert other.converged == alone.converged
            np.testing.assert_allclose(other.q, alone.q, atol=1e-12)
        tau = pinocchio_gravity(six, alone.q, HEAVY)[0]
        np.testing.assert_allclose(alone.tau, tau, rtol=1e-9, atol=1e-9 * np.max(np.abs(tau)))
        assert alone.converged == bool(np.all(np.abs(tau) <= six.effort)) or not six.ik(targets[k]).converged


def test_every_solution_json_of_all_marks_the_ones_within_effort(six):
    from rmms_cli.arm.solve import all_json

    target = modular_fk(six.chain, PLANT_Q)
    solver = six.analytic_solver()
    sol = solver.solve(target[None], None)
    obj = all_json(sol, 0, None, solver.col_scale, EffortCheck(six, HEAVY))
    assert obj["converged"]
    for s in obj["solutions"]:
        tau = pinocchio_gravity(six, np.array(s["q"]), HEAVY)[0]
        np.testing.assert_allclose(s["tau"], tau, rtol=1e-9, atol=1e-9 * np.max(np.abs(tau)))
        assert s["within_effort"] == bool(np.all(np.abs(tau) <= six.effort))
    assert not all_json(sol, 0, None, solver.col_scale, EffortCheck(six, TOO_HEAVY))["converged"]


# ------------------------------------------------------------------ properties over targets and payloads


@settings(max_examples=30, deadline=None)
@given(q=st.lists(st.floats(-1.4, 1.4), min_size=6, max_size=6), payload=st.floats(0.0, 12.0))
def test_the_closed_form_answer_is_the_nearest_solution_within_effort(six, q, payload):
    """Converged exactly when a solution inside the limits is within effort (Pinocchio), and then the nearest such."""
    target = modular_fk(six.chain, np.array(q))
    every = six.ik_all(target)
    r = six.ik(target, payload=payload)
    if not every:
        assert not r.converged
        return
    fine = [s.q for s in every if np.all(np.abs(pinocchio_gravity(six, s.q, payload)[0]) <= six.effort)]
    assert r.converged == bool(fine)
    assert_on_target(six, r.q, target, position_only=False)
    if fine:
        np.testing.assert_allclose(r.q, fine[0], atol=1e-12)
        assert r.within_effort
    else:
        assert r.within_effort is False and r.message.startswith("the target is reached only over an effort limit")


@settings(max_examples=30, deadline=None)
@given(x=st.floats(0.2, 0.85), z=st.floats(-0.6, 0.6), payload=st.floats(0.0, 4.0))
def test_a_numeric_answer_is_converged_only_within_effort(planar, x, z, payload):
    """By hand statics: a converged answer holds the payload; one not converged over the limits reaches the target."""
    target = np.eye(4)
    target[0, 3], target[2, 3] = x, z
    if math.hypot(x, z) > A + B - 1e-3 or math.hypot(x, z) < A - B + 1e-3:
        return
    r = planar.ik(target, method="sr", task="xz", restarts=8, payload=payload)
    tau = hand_torque(r.q, payload)
    np.testing.assert_allclose(r.tau, tau, rtol=1e-9, atol=1e-9)
    within = bool(np.all(np.abs(tau) <= [EFFORT1, EFFORT2]))
    if r.converged:
        assert within and r.within_effort
        assert_on_target(planar, r.q, target, position_only=True)
    elif r.message.startswith("the target is reached only over an effort limit"):
        assert not within
        assert_on_target(planar, r.q, target, position_only=True)
