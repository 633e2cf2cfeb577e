"""Real URDFs as shipped (issue 21): the serial arms of the example-robot-data package, read unmodified.

The package (PyPI ``example-robot-data``, in the ``test`` extra) installs the URDFs of the Gepetto
robot collection under ``cmeel.prefix/share/example-robot-data/robots``: UR3/5/10, Panda, Kinova
Jaco, xArm7, Talos, Baxter, TIAGo, PR2, iCub, ... expanded from xacro, most with ``xmlns:xacro``
still on ``<robot>``. For every arm in them, ``load_arm`` is checked against two independent URDF
readers at random q within the joint limits: yourdfpy (in the ``test`` extra) and Pinocchio (when
installed). Joints are matched by name. Meshes are never loaded.

Every URDF file of the package is either an arm below (:data:`ARMS`) or skipped for a stated reason
(:data:`SKIPPED`); a test checks that the two lists cover the package, so a new version of the
package cannot add a robot unseen.
"""

from __future__ import annotations

import functools
import importlib.metadata
import math
from pathlib import Path

import numpy as np
import pytest

from rmms_cli.arm import load_arm
from rmms_cli.errors import RmmsInputError
from rmms_cli.formats.urdf import parse_urdf
from rmms_cli.ik.analytic.classify import classify, lockable_joints
from rmms_cli.kinematics.fk import fk
from rmms_cli.modular.assembly import modular_fk
from tests.conftest import run_cli
from tests.support import random_q

yourdfpy = pytest.importorskip("yourdfpy")

#: Where the package keeps its robots, below its install prefix.
_ROBOTS_SUFFIX = "share/example-robot-data/robots"


def _robots_dir() -> Path | None:
    """The installed ``robots/`` folder of example-robot-data, or None when the package is not installed."""
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        return None
    for f in dist.files or ():
        posix = f.as_posix()
        if posix.endswith(".urdf") and _ROBOTS_SUFFIX in posix:
            path = Path(str(dist.locate_file(f)))
            while not path.as_posix().endswith(_ROBOTS_SUFFIX):
                path = path.parent
            return path
    return None


ROBOTS = _robots_dir()
pytestmark = pytest.mark.skipif(ROBOTS is None, reason="example-robot-data is not installed (it is in the test extra: pip install '.[test]')")

_UR = "ur_description/urdf/"

#: (file below robots/, base link, tip link, number of joints) of every arm, as rmms is asked for it.
#: The base is the link the arm is mounted on (a torso for a humanoid or a mobile robot), the tip
#: the flange, tool or hand frame before any gripper finger.
ARMS: list[tuple[str, str, str, int]] = [
    *[(f"{_UR}{name}.urdf", "base_link", "tool0", 6) for name in ("ur3_robot", "ur3_joint_limited_robot", "ur3_gripper")],
    *[(f"{_UR}{name}.urdf", "base_link", "tool0", 6) for name in ("ur5_robot", "ur5_joint_limited_robot", "ur5_gripper")],
    *[(f"{_UR}{name}.urdf", "base_link", "tool0", 6) for name in ("ur10_robot", "ur10_joint_limited_robot")],
    (f"{_UR}ur10_robot.urdf", "world", "ee_link", 6),
    ("panda_description/urdf/panda.urdf", "panda_link0", "panda_hand_tcp", 7),
    ("panda_description/urdf/panda_collision.urdf", "panda_link0", "panda_link8", 7),
    ("kinova_description/robots/kinova.urdf", "base", "j2s6s200_end_effector", 6),  # three continuous joints
    ("anymal_b_simple_description/robots/anymal-kinova.urdf", "j2s6s200_link_base", "j2s6s200_end_effector", 6),
    ("xarm_description/urdf/xarm7.urdf", "link_base", "link_eef", 7),
    ("z1_description/urdf/z1.urdf", "link00", "gripperStator", 6),
    ("b1_description/urdf/b1-z1.urdf", "link00", "gripperStator", 6),
    ("so_arm_description/urdf/so100.urdf", "base", "gripper", 5),
    ("so_arm_description/urdf/so101.urdf", "base_link", "gripper_frame_link", 5),
    ("talos_data/robots/talos_left_arm.urdf", "arm_left_1_link", "gripper_left_base_link", 6),  # the file starts at link 1
    ("talos_data/robots/talos_reduced.urdf", "torso_2_link", "gripper_left_base_link", 7),
    ("talos_data/robots/talos_reduced_box.urdf", "torso_2_link", "gripper_right_base_link", 7),
    ("talos_data/robots/talos_reduced_corrected.urdf", "torso_2_link", "gripper_right_base_link", 7),
    ("talos_data/robots/talos_full_v2.urdf", "torso_2_link", "gripper_left_base_link", 7),
    ("talos_data/robots/talos_full_v2_box.urdf", "torso_2_link", "gripper_right_base_link", 7),
    ("baxter_description/urdf/baxter.urdf", "left_arm_mount", "left_gripper", 7),
    ("baxter_description/urdf/baxter.urdf", "right_arm_mount", "right_gripper", 7),
    ("tiago_description/robots/tiago.urdf", "torso_lift_link", "hand_tool_link", 7),
    ("tiago_description/robots/tiago_no_hand.urdf", "torso_lift_link", "wrist_ft_tool_link", 7),
    ("tiago_description/robots/tiago_dual.urdf", "torso_lift_link", "hand_left_tool_link", 7),
    ("tiago_description/robots/tiago_dual.urdf", "torso_lift_link", "hand_right_tool_link", 7),
    ("tiago_pro_description/robots/tiago_pro.urdf", "torso_lift_link", "gripper_left_base_link", 7),
    ("tiago_pro_description/robots/tiago_pro.urdf", "torso_lift_link", "gripper_right_base_link", 7),
    ("pr2_description/urdf/pr2.urdf", "torso_lift_link", "r_gripper_tool_frame", 7),  # continuous forearm and wrist rolls
    ("pr2_description/urdf/pr2.urdf", "torso_lift_link", "l_gripper_tool_frame", 7),
    ("centauro_description/urdf/centauro.urdf", "torso_2", "arm1_8", 6),
    ("icub_description/robots/icub.urdf", "chest", "l_hand_dh_frame", 7),
    ("icub_description/robots/icub_reduced.urdf", "chest", "r_hand_dh_frame", 7),
    ("romeo_description/urdf/romeo.urdf", "torso", "l_gripper", 7),
    ("romeo_description/urdf/romeo_small.urdf", "torso", "l_gripper", 7),
    ("romeo_description/urdf/romeo_laas_small.urdf", "torso", "l_wrist", 7),
    ("g1_description/urdf/g1_29dof_rev_1_0.urdf", "torso_link", "left_rubber_hand", 7),
    ("g1_description/urdf/g1_29dof_with_hand_rev_1_0.urdf", "torso_link", "right_wrist_yaw_link", 7),
    ("alex_description/urdf/alex_nub_hands.urdf", "Torso", "leftNub", 7),
    ("alex_description/urdf/alex_psyonic_hands.urdf", "Torso", "LeftGripperYawLink", 7),
    ("alex_description/urdf/alex_sake_hands.urdf", "Torso", "LeftGripperYawLink", 7),
    ("simple_humanoid_description/urdf/simple_humanoid.urdf", "torso", "l_wrist", 7),
    ("simple_humanoid_description/urdf/simple_humanoid_classical.urdf", "torso", "r_wrist", 7),
    ("human_description/robots/human.urdf", "middle_thorax", "left_hand", 8),
    ("hextilt_description/urdf/hextilt_flying_arm_5.urdf", "hextilt__base_link", "flying_arm_5__gripper", 5),
    ("borinot_description/urdf/borinot_flying_arm_2.urdf", "borinot__base_link", "flying_arm_2__ee", 2),
    ("finger_edu_description/robots/finger_edu.urdf", "base_link", "finger_tip_link", 3),
    ("asr_twodof_description/urdf/TwoDofs.urdf", "world", "Tip", 2),
    ("double_pendulum_description/urdf/double_pendulum_continuous.urdf", "base_link", "link2", 2),
]

#: Files with no arm that rmms takes, and why. Legged robots' chains are legs; a gripper or a hand
#: past the flange is left off the arms above (their finger joints are mimic joints or a branch).
SKIPPED: dict[str, str] = {
    **{
        f: "legged robot: its serial chains are legs"
        for f in (
            "a1_description/urdf/a1.urdf",
            "anymal_b_simple_description/robots/anymal.urdf",
            "anymal_c_simple_description/urdf/anymal.urdf",
            "b1_description/urdf/b1.urdf",
            "bolt_description/robots/bolt.urdf",
            "go1_description/urdf/go1.urdf",
            "go2_description/urdf/go2.urdf",
            "hyq_description/robots/hyq_no_sensors.urdf",
            "laikago_description/urdf/laikago.urdf",
            "quadruped_description/urdf/quadruped.urdf",
            "solo_description/robots/solo.urdf",
            "solo_description/robots/solo12.urdf",
            "alexander_description/urdf/alexander_v1.lowerBodyOnly.urdf",
        )
    },
    "allegro_hand_description/urdf/allegro_left_hand.urdf": "a hand: four 4-joint fingers, no arm",
    "allegro_hand_description/urdf/allegro_right_hand.urdf": "a hand: four 4-joint fingers, no arm",
    "hector_description/robots/quadrotor_base.urdf": "a quadrotor: no joint",
    "iris_description/robots/iris.urdf": "a quadrotor: rotor joints only, refused (limits of ±1e16, above rmms's 1e9)",
    "iris_description/robots/iris_simple.urdf": "a quadrotor: rotor joints only, refused (limits of ±1e16)",
    f"{_UR}ur3.urdf": "refused: no <link> (the xacro macro file expanded without calling the macro)",
    "double_pendulum_description/urdf/double_pendulum.urdf": "refused: revolute joints with lower = upper = 0 (rmms needs lower < upper)",
    "double_pendulum_description/urdf/double_pendulum_simple.urdf": "refused: revolute joints with lower = upper = 0",
}

#: Files that rmms refuses to read at all, with a fragment of the message (a stated reason, never xacro).
REFUSED_TO_PARSE = {
    f"{_UR}ur3.urdf": "the robot has no <link>",
    "iris_description/robots/iris.urdf": "expected finite numbers",
    "iris_description/robots/iris_simple.urdf": "expected finite numbers",
}

#: Both FKs (modular and DH) agree with the readers to 1e-12, Baxter's included: its URDF writes π/2 as
#: 1.57079632679, which leaves axes that pass ~1e-12 m apart; the DH rows carry that offset
#: (:mod:`rmms_cli.dh.generation`) instead of rounding it to 0.
TOL = 1e-12
N_CONFIGS = 64

_IDS = [f"{Path(f).stem}:{base}->{tip}" for f, base, tip, _ in ARMS]
#: The arms the README's `pytest` checks against the readers (one per family of the issue, Baxter's π/2
#: rounding, PR2's continuous joints); the other arms are the slow sweep (`pytest -m slow`, in .ci/run).
QUICK = {
    (f"{_UR}ur5_robot.urdf", "tool0"),
    ("panda_description/urdf/panda.urdf", "panda_hand_tcp"),
    ("kinova_description/robots/kinova.urdf", "j2s6s200_end_effector"),
    ("baxter_description/urdf/baxter.urdf", "left_gripper"),
    ("pr2_description/urdf/pr2.urdf", "r_gripper_tool_frame"),
}
_ARM_PARAMS = [
    pytest.param(*arm, id=name, marks=() if (arm[0], arm[2]) in QUICK else pytest.mark.slow) for arm, name in zip(ARMS, _IDS)
]


@functools.cache
def _reference(path: Path):
    return yourdfpy.URDF.load(str(path), load_meshes=False, build_collision_scene_graph=False, load_collision_meshes=False)


@functools.cache
def _arm(file: str, base: str, tip: str):
    return load_arm(str(ROBOTS / file), base, tip)


def _reference_pose(robot, joint_names, q, base: str, tip: str) -> np.ndarray:
    """base_T_tip from yourdfpy, the joints matched by name (every other joint at 0)."""
    cfg = dict.fromkeys(robot.actuated_joint_names, 0.0)
    cfg.update(zip(joint_names, map(float, q)))
    robot.update_cfg(cfg)
    return robot.get_transform(tip, base)


def _path_joints(robot, base: str, tip: str) -> list[str]:
    """The moving joints from base to tip in yourdfpy's tree, base first (its own parse of the file)."""
    parent = {j.child: j for j in robot.robot.joints}
    names, link = [], tip
    while link != base:
        j = parent[link]
        if j.type != "fixed":
            names.append(j.name)
        link = j.parent
    return names[::-1]


def test_the_arms_and_the_skipped_files_cover_the_package():
    assert QUICK <= {(f, tip) for f, _, tip, _ in ARMS}
    shipped = {p.relative_to(ROBOTS).as_posix() for p in ROBOTS.rglob("*.urdf")}
    listed = {f for f, *_ in ARMS} | set(SKIPPED)
    assert shipped == listed, f"not listed: {sorted(shipped - listed)}; not shipped: {sorted(listed - shipped)}"
    assert not {f for f, *_ in ARMS} & set(SKIPPED)


def test_every_shipped_urdf_is_read_none_is_taken_for_xacro():
    """The issue: expanded files keep xmlns:xacro on <robot> and were all refused as xacro."""
    with_namespace = 0
    for path in sorted(ROBOTS.rglob("*.urdf")):
        name = path.relative_to(ROBOTS).as_posix()
        raw = path.read_bytes()
        with_namespace += b"xmlns:xacro" in raw
        if name in REFUSED_TO_PARSE:
            with pytest.raises(RmmsInputError, match=REFUSED_TO_PARSE[name]) as err:
                parse_urdf(raw, name)
            assert "xacro" not in str(err.value)
        else:
            robot = parse_urdf(raw, name)
            assert robot.links and robot.name
    assert with_namespace >= 30  # most of the package: the case of the issue is really exercised


@pytest.mark.parametrize("file,base,tip,n", _ARM_PARAMS)
def test_arm_fk_equals_yourdfpy(file, base, tip, n):
    path = ROBOTS / file
    arm = _arm(file, base, tip)
    robot = _reference(path)
    assert arm.n == n
    assert list(arm.joint_names) == _path_joints(robot, base, tip)
    Q = random_q(arm, N_CONFIGS, seed=sum(map(ord, file + tip)))
    T_modular = modular_fk(arm.chain, Q)
    T_dh = fk(arm.dh, Q)
    for k, q in enumerate(Q):
        T_ref = _reference_pose(robot, arm.joint_names, q, base, tip)
        np.testing.assert_allclose(T_modular[k], T_ref, rtol=0, atol=TOL)
        np.testing.assert_allclose(T_dh[k], T_ref, rtol=0, atol=TOL)


@pytest.mark.parametrize("file,base,tip,n", _ARM_PARAMS)
def test_arm_fk_equals_pinocchio(file, base, tip, n):
    pin = pytest.importorskip("pinocchio")
    path = ROBOTS / file
    arm = _arm(file, base, tip)
    model = pin.buildModelFromUrdf(str(path))
    data = model.createData()
    base_id, tip_id = model.getFrameId(base, pin.BODY), model.getFrameId(tip, pin.BODY)
    assert base_id < model.nframes and tip_id < model.nframes
    Q = random_q(arm, N_CONFIGS, seed=1 + sum(map(ord, file + tip)))
    T_modular = modular_fk(arm.chain, Q)
    T_dh = fk(arm.dh, Q)
    for k, q in enumerate(Q):
        config = pin.neutral(model)
        for name, value in zip(arm.joint_names, q):
            joint = model.joints[model.getJointId(name)]
            if joint.nq == 2:  # a continuous joint: (cos, sin)
                config[joint.idx_q : joint.idx_q + 2] = (math.cos(value), math.sin(value))
            else:
                config[joint.idx_q] = value
        pin.framesForwardKinematics(model, data, config)
        T_ref = (data.oMf[base_id].inverse() * data.oMf[tip_id]).homogeneous
        np.testing.assert_allclose(T_modular[k], T_ref, rtol=0, atol=TOL)
        np.testing.assert_allclose(T_dh[k], T_ref, rtol=0, atol=TOL)


# ------------------------------------------------------------------------------------------------
# The analytic IK family of the DH table, checked against the geometry of the joint axes


def _axis_lines(robot, joint_names, q, base: str) -> list[tuple[np.ndarray, np.ndarray]]:
    """(point, unit direction) of every joint axis in the base frame at q, from yourdfpy."""
    cfg = dict.fromkeys(robot.actuated_joint_names, 0.0)
    cfg.update(zip(joint_names, map(float, q)))
    robot.update_cfg(cfg)
    lines = []
    for name in joint_names:
        joint = robot.joint_map[name]
        T = robot.get_transform(joint.child, base)  # the joint frame moves with the child: its axis is fixed in it
        u = T[:3, :3] @ np.asarray(joint.axis, dtype=float)
        lines.append((T[:3, 3], u / np.linalg.norm(u)))
    return lines


def _parallel(lines, tol=1e-9) -> bool:
    u0 = lines[0][1]
    return all(np.linalg.norm(np.cross(u0, u)) < tol for _, u in lines[1:])


def _meet_in_a_point(lines, tol=1e-9) -> bool:
    """The lines are not all parallel and pass through one point (least squares)."""
    if _parallel(lines):
        return False
    A = sum(np.eye(3) - np.outer(u, u) for _, u in lines)
    b = sum((np.eye(3) - np.outer(u, u)) @ p for p, u in lines)
    x = np.linalg.solve(A, b)
    return all(np.linalg.norm((np.eye(3) - np.outer(u, u)) @ (x - p)) < tol for p, u in lines)


def _analytic_line(file: str, base: str, tip: str) -> str:
    res = run_cli("dh", ROBOTS / file, "--base", base, "--tip", tip)
    assert res.exit_code == 0, res
    (line,) = [ln for ln in res.stdout.splitlines() if ln.startswith("analytic IK:")]
    return line


_UR_ARMS = [a for a in ARMS if a[0].startswith(_UR) and a[2] == "tool0"]


@pytest.mark.parametrize("file,base,tip,n", _UR_ARMS, ids=[Path(a[0]).stem for a in _UR_ARMS])
def test_ur_family_is_three_parallel_axes_and_a_wrist_pair(file, base, tip, n):
    """UR3/5/10: axes 2, 3, 4 parallel and axes 5, 6 meeting (in the URDF's geometry, at any q)."""
    arm = _arm(file, base, tip)
    robot = _reference(ROBOTS / file)
    for q in random_q(arm, 5, seed=3):
        lines = _axis_lines(robot, arm.joint_names, q, base)
        assert _parallel(lines[1:4]) and not _parallel(lines[0:2])
        assert _meet_in_a_point(lines[4:6])
    assert classify(arm.dh).name == "parallel_234+intersecting_56"
    assert _analytic_line(file, base, tip) == "analytic IK: axes 2-4 parallel, axes 5 and 6 meet; up to 8 solutions"


def test_panda_is_seven_joints_solved_with_joint_4_locked():
    """Panda: 7 joints, no closed form as it is; axes 1-3 meet (the shoulder) and axes 5, 6 meet, so
    locking joint 4 leaves a 6-joint arm with a closed form."""
    file, base, tip, n = ARMS[[a[0] for a in ARMS].index("panda_description/urdf/panda.urdf")]
    arm = _arm(file, base, tip)
    robot = _reference(ROBOTS / file)
    assert arm.n == n == 7
    for q in random_q(arm, 5, seed=4):
        lines = _axis_lines(robot, arm.joint_names, q, base)
        assert _meet_in_a_point(lines[0:3]) and _meet_in_a_point(lines[4:6])
        assert not _meet_in_a_point(lines[2:4])  # the elbow offset: the arm is not one spherical chain
    assert classify(arm.dh).decomposition is None
    assert 3 in lockable_joints(arm.dh)
    for value in random_q(arm, 3, seed=5)[:, 3]:
        assert classify(arm.dh, (3, value)).name == "spherical_123+intersecting_56"
    line = _analytic_line(file, base, tip)
    assert line.startswith("analytic IK: with one joint locked (rmms ik --fix J=VALUE, J = ")
    assert "4" in line.split("J = ")[1]


def test_kinova_jaco_has_a_spherical_wrist_and_two_parallel_axes():
    """Kinova j2s6s200 (the Jaco 2 with a spherical wrist): axes 4-6 meet, axes 2 and 3 are parallel."""
    file, base, tip, _ = ARMS[[a[0] for a in ARMS].index("kinova_description/robots/kinova.urdf")]
    arm = _arm(file, base, tip)
    robot = _reference(ROBOTS / file)
    for q in random_q(arm, 5, seed=6):
        lines = _axis_lines(robot, arm.joint_names, q, base)
        assert _meet_in_a_point(lines[3:6]) and _parallel(lines[1:3])
    assert classify(arm.dh).name == "spherical_456+parallel_23"
