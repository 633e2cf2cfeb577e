"""DH generation: DH FK must equal the modular FK (the ground truth) in every geometric case."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from rmms_cli.dh.generation import REL_TOL, generate_dh
from rmms_cli.dh.table import DHTable, dh_matrices, to_modified
from rmms_cli.errors import RmmsInputError
from rmms_cli.kinematics.fk import fk
from rmms_cli.modular.assembly import Assembly, JointModule, LinkModule, Stage, modular_fk
from rmms_cli.spatial import se3
from rmms_cli.spatial.notation import parse_transform

deg = math.radians


def T(text: str) -> np.ndarray:
    return parse_transform(text)


def revolute(name: str, Jo: str, Ju: str) -> JointModule:
    return JointModule(name=name, joint="revolute", Jo=T(Jo), Ju=T(Ju))


def prismatic(name: str, Jo: str, Ju: str, limits=(0.0, 0.5)) -> JointModule:
    return JointModule(name=name, joint="prismatic", Jo=T(Jo), Ju=T(Ju), limits=limits)


ROLL = revolute("roll", "Trans(0,0,0.04)", "Trans(0,0,0.04)")
PIVOT = revolute("pivot", "Trans(0,0,0.05) Rot(x,-90)", "Rot(x,90) Trans(0,0,0.05)")
PIVOT_Y = revolute("pivot_y", "Trans(0,0,0.05) Rot(x,-90)", "Trans(0,-0.04,0.08) Rot(x,90)")  # paper Fig. 2
LINK = LinkModule(name="link", L=T("Trans(0,0,0.2)"))


def arm(*stages, base="I", tool="Trans(0,0,0.05)") -> Assembly:
    return Assembly(
        name="t",
        stages=tuple(s if isinstance(s, Stage) else Stage(s) for s in stages),
        base=T(base),
        tool=T(tool),
    )


def pose_error(T1: np.ndarray, T2: np.ndarray, scale: float) -> float:
    """Largest error, positions relative to the arm's size, rotations absolute."""
    dp = np.max(np.abs(T1[..., :3, 3] - T2[..., :3, 3])) / scale
    dR = np.max(np.abs(T1[..., :3, :3] - T2[..., :3, :3]))
    return float(max(dp, dR))


def assert_dh_matches_modular(asm: Assembly, rng: np.random.Generator, n_q: int = 20, tol: float = 1e-9) -> DHTable:
    chain = asm.chain()
    dh = generate_dh(chain)
    scale = chain.length_scale()
    Q = rng.uniform(-math.pi, math.pi, (n_q, chain.n_joints))
    Q[:, chain.prismatic] = rng.uniform(-scale, scale, (n_q, int(chain.prismatic.sum())))
    Q[0] = 0.0
    assert pose_error(fk(dh, Q), modular_fk(chain, Q), scale) < tol
    assert pose_error(fk(to_modified(dh), Q), modular_fk(chain, Q), scale) < tol
    # every DH row is a real DH transform: |x_i . z_{i-1}| = 0 is built in, so check the form instead
    A = dh_matrices(dh.theta, dh.d, dh.a, dh.alpha)
    assert np.all(np.isfinite(A))
    # a is the lines' distance: positive for skew and parallel lines; for lines that meet (to the
    # tolerance) the signed distance left, below the tolerance (0 when they meet to rounding)
    meet = np.isin(dh.cases, ("intersecting", "coincident"))
    assert np.all(dh.a[~meet] >= 0)
    assert np.all(np.abs(dh.a[meet]) < REL_TOL * scale)
    return dh


# ---------------------------------------------------------------- property test over random chains

# Building blocks: axis-aligned primitives that create every special case when combined
# (roll after roll = coincident, pivot after pivot = parallel, roll after pivot = intersecting,
# offsets = skew / footnote-4 cases), plus general rotations and near-special perturbations.
_PRIMITIVES = [
    "I",
    "Trans(0,0,{h})",
    "Trans(0,{h},0)",
    "Trans({h},0,0)",
    "Trans({h},{h2},{h3})",
    "Rot(x,90)",
    "Rot(x,-90)",
    "Rot(y,90)",
    "Rot(y,-90)",
    "Rot(z,90)",
    "Rot(x,180)",
    "Rot(x,{ang})",
    "Rot(y,{ang})",
    "Rot(z,{ang})",
    "Rot(x,{tiny})",  # nearly parallel / nearly intersecting (snapped)
    "Trans({tinyl},0,0)",
    "Rot(y,{small})",  # clearly skew, but close to parallel (in radians): the common normal is far away
]


def _value(draw, key: str, scale: float) -> float:
    if key in ("h", "h2", "h3"):
        # zero or at least 1e-6 of the scale: tiny offsets are drawn on purpose by {tinyl}, and an arm
        # made only of sub-normal lengths is outside the supported size range (tested below)
        return draw(st.one_of(st.just(0.0), st.floats(1e-6, 0.3), st.floats(-0.3, -1e-6))) * scale
    if key == "ang":
        # general angles stay out of (0, 1e-3) deg: near-parallel axes are drawn on purpose by
        # {tiny} (snapped to parallel) and {small} (exact skew) on both sides of the
        # ill-conditioned band documented in dh_generation
        return draw(st.one_of(st.just(0.0), st.floats(1e-3, 180), st.floats(-180, -1e-3)))
    if key == "tiny":
        return draw(st.sampled_from([1e-12, -1e-13, 3e-14]))
    if key == "tinyl":
        return draw(st.sampled_from([1e-13, -1e-12])) * scale
    return math.degrees(draw(st.sampled_from([1e-4, -2e-4, 0.02])))  # small


_KEYS = [[k for k in ("h", "h2", "h3", "ang", "tiny", "tinyl", "small") if "{" + k + "}" in t] for t in _PRIMITIVES]


@st.composite
def transforms(draw, scale: float) -> np.ndarray:
    parts = []
    for _ in range(draw(st.integers(0, 4))):
        k = draw(st.integers(0, len(_PRIMITIVES) - 1))
        parts.append(_PRIMITIVES[k].format(**{key: _value(draw, key, scale) for key in _KEYS[k]}))
    return parse_transform(" ".join(parts))


@st.composite
def assemblies(draw) -> Assembly:
    scale = draw(st.sampled_from([2e-3, 1.0, 20.0]))
    n_joints = draw(st.integers(1, 10))
    stages = []
    for j in range(n_joints):
        if draw(st.booleans()):  # a link before the joint, or joints back to back
            stages.append(Stage(LinkModule(name=f"l{j}", L=draw(transforms(scale))), sigma=draw(_sigmas)))
        kind = draw(st.sampled_from(["revolute", "revolute", "prismatic"]))
        module = JointModule(
            name=f"j{j}",
            joint=kind,
            Jo=draw(transforms(scale)),
            Ju=draw(transforms(scale)),
            limits=(-scale, scale) if kind == "prismatic" else None,
        )
        stages.append(Stage(module, sigma=draw(_sigmas)))
    return Assembly(name="random", stages=tuple(stages), base=draw(transforms(scale)), tool=draw(transforms(scale)))


# general twists stay out of the ill-conditioned near-parallel band (see dh_generation's docstring)
_sigmas = st.one_of(
    st.sampled_from([0.0, deg(90), deg(-90), deg(180), deg(30), 1e-13]),
    st.floats(1e-5, math.pi),
    st.floats(-math.pi, -1e-5),
)


def in_ill_conditioned_band(asm: Assembly) -> bool:
    """True when two consecutive axes are between 1e-11 and 1e-5 rad from parallel.

    There no standard DH table is exact to 1e-9 (see the dh_generation docstring; the bound that
    holds there is tested separately below). Random compositions of tilts land there only rarely.
    """
    W = asm.chain().joint_frames_home()
    s = np.linalg.norm(np.cross(W[:-1, :3, 2], W[1:, :3, 2]), axis=-1)
    return bool(np.any((s > 1e-11) & (s < 1e-5)))


_RANDOM_CHAINS = {"deadline": None, "suppress_health_check": [HealthCheck.too_slow, HealthCheck.filter_too_much]}


@settings(max_examples=200, **_RANDOM_CHAINS)
@given(asm=assemblies(), seed=st.integers(0, 2**32 - 1))
def test_dh_fk_equals_modular_fk_for_random_chains(asm: Assembly, seed: int) -> None:
    assume(not in_ill_conditioned_band(asm))
    assert_dh_matches_modular(asm, np.random.default_rng(seed), n_q=8)


@pytest.mark.slow
@settings(max_examples=2000, **_RANDOM_CHAINS)
@given(asm=assemblies(), seed=st.integers(0, 2**32 - 1))
def test_dh_fk_equals_modular_fk_for_random_chains_sweep(asm: Assembly, seed: int) -> None:
    """The same property over ten times as many chains (``pytest -m slow``, the second step of .ci/run)."""
    assume(not in_ill_conditioned_band(asm))
    assert_dh_matches_modular(asm, np.random.default_rng(seed), n_q=8)


@pytest.mark.parametrize("tilt", np.logspace(-11, -5, 13))
@pytest.mark.parametrize("offset", [1e-6, 0.05, 0.3])
def test_nearly_parallel_band_meets_its_documented_bound(tilt, offset):
    """Inside the band the error stays below 5e-8 of the arm's size (the docstring says ~3e-8)."""
    a = revolute("a", "Trans(0,0,0.05) Rot(x,-90)", "Rot(x,90)")
    b = revolute("b", f"Trans({offset},0,0.05) Rot(x,-90) Rot(y,{math.degrees(tilt)})", "Rot(x,90) Trans(0,0,0.1)")
    assert_dh_matches_modular(arm(a, LINK, b), np.random.default_rng(14), tol=5e-8)


# ---------------------------------------------------------------- one test per geometric case


def test_intersecting_axes_give_a_zero():
    dh = assert_dh_matches_modular(arm(ROLL, PIVOT), np.random.default_rng(1))
    assert dh.cases[0] == "intersecting"
    assert dh.a[0] == 0.0
    # roll axis z through the origin; pivot axis meets it at height 0.04 + 0.04 + 0.05
    assert dh.d[0] == pytest.approx(0.13, abs=1e-15)
    assert abs(dh.alpha[0]) == pytest.approx(math.pi / 2)


def test_parallel_axes_take_d_zero_and_a_the_distance():
    dh = assert_dh_matches_modular(arm(PIVOT, LINK, PIVOT), np.random.default_rng(2))
    assert dh.cases[0] == "parallel"
    assert dh.d[0] == 0.0  # the paper's choice: common normal through the previous origin
    assert dh.a[0] == pytest.approx(0.05 + 0.2 + 0.05)
    assert dh.alpha[0] == 0.0


def test_antiparallel_axes_give_alpha_pi():
    flipped = Stage(PIVOT, sigma=math.pi)  # twist 180 deg: the second axis points the other way
    dh = assert_dh_matches_modular(arm(PIVOT, LINK, flipped), np.random.default_rng(3))
    assert dh.cases[0] == "parallel"
    assert dh.alpha[0] == pytest.approx(math.pi)


def test_coincident_axes_give_zero_a_d_and_alpha():
    dh = assert_dh_matches_modular(arm(ROLL, LINK, ROLL), np.random.default_rng(4))
    assert dh.cases[0] == "coincident"
    assert (dh.a[0], dh.d[0], dh.theta[0], dh.alpha[0]) == (0.0, 0.0, 0.0, 0.0)
    # the whole axial distance between the two roll joints moves to the last row's d
    assert dh.d[1] == pytest.approx(0.04 + 0.04 + 0.2 + 0.04 + 0.04 + 0.05)


def test_skew_axes_use_the_common_normal():
    # A pivot whose axis is shifted 0.07 sideways (along connector x) from the roll axis: skew lines.
    shifted = revolute("shifted", "Trans(0.07,0,0.05) Rot(x,-90)", "Rot(x,90)")
    dh = assert_dh_matches_modular(arm(ROLL, shifted), np.random.default_rng(5))
    assert dh.cases[0] == "skew"
    assert dh.a[0] == pytest.approx(0.07)
    assert dh.d[0] == pytest.approx(0.04 + 0.04 + 0.05)
    assert abs(dh.alpha[0]) == pytest.approx(math.pi / 2)


def test_footnote4_offset_along_y_is_absorbed():
    # The paper's pivot shifts its upper connector along its own axis (frame y of the joint origin):
    # no DH transform reaches that modular frame, but the DH table still reproduces the chain.
    dh = assert_dh_matches_modular(arm(PIVOT_Y, LINK, PIVOT_Y, LINK), np.random.default_rng(6))
    assert dh.cases[0] == "parallel"
    assert dh.d[0] == 0.0
    # the 0.08 m offsets of both pivots along the (parallel) axes add up in the last row's d
    assert dh.d[1] == pytest.approx(0.16)


def test_non_right_twist_angle_sigma_becomes_alpha():
    # Both pivot axes are horizontal and cross the module centre line, 0.05 + 0.2 + 0.05 = 0.3 apart in
    # height, the second turned 30 deg about the centre line: skew, with the centre line as common normal.
    twisted = Stage(PIVOT, sigma=deg(30))
    dh = assert_dh_matches_modular(arm(PIVOT, LINK, twisted), np.random.default_rng(7))
    assert dh.cases[0] == "skew"
    assert dh.a[0] == pytest.approx(0.3)
    assert abs(dh.alpha[0]) == pytest.approx(deg(30))


def test_joints_with_no_link_between_them():
    dh = assert_dh_matches_modular(arm(PIVOT, PIVOT, ROLL, ROLL), np.random.default_rng(8))
    assert dh.cases == ("parallel", "intersecting", "coincident", "tool")


def test_prismatic_joints_put_the_variable_in_d():
    slide = prismatic("slide", "Trans(0,0,0.05)", "Trans(0,0,0.05)")
    dh = assert_dh_matches_modular(arm(ROLL, slide, PIVOT, slide), np.random.default_rng(9))
    assert list(dh.prismatic) == [False, True, False, True]
    chain = arm(ROLL, slide, PIVOT, slide).chain()
    q = np.array([0.3, 0.1, -0.4, 0.2])
    q2 = q.copy()
    q2[1] += 0.05  # moving a prismatic joint by 5 cm moves the tool by 5 cm
    moved = modular_fk(chain, q2)[:3, 3] - modular_fk(chain, q)[:3, 3]
    assert np.linalg.norm(moved) == pytest.approx(0.05)
    assert np.linalg.norm(fk(dh, q2)[:3, 3] - fk(dh, q)[:3, 3]) == pytest.approx(0.05)


@pytest.mark.parametrize("scale", [2e-3, 1.0, 20.0])
def test_tolerances_are_scale_aware(scale):
    """The same arm at 2 mm, 1 m and 20 m gives the same cases and angles and scaled lengths,
    including a nearly-parallel and a nearly-intersecting pair (perturbed by 1e-12 relative)."""

    def build(s: float) -> Assembly:
        near_parallel = revolute("np", f"Trans(0,0,{0.05 * s}) Rot(x,-90) Rot(y,1e-11)", "Rot(x,90)")
        # a roll axis (the module centre line, shifted 1e-12 of the size) crossing the pivot axis
        near_meeting = revolute("nm", f"Trans({1e-12 * s},0,{0.05 * s})", "I")
        link = LinkModule(name="l", L=T(f"Trans(0,0,{0.2 * s})"))
        return Assembly(
            name="s",
            stages=(Stage(PIVOT_SCALED(s)), Stage(link), Stage(near_parallel), Stage(near_meeting)),
            tool=T(f"Trans(0,0,{0.05 * s})"),
        )

    ref = generate_dh(build(1.0).chain())
    dh = assert_dh_matches_modular(build(scale), np.random.default_rng(10))
    assert dh.cases == ref.cases == ("parallel", "intersecting", "tool")
    np.testing.assert_allclose(dh.alpha, ref.alpha, atol=1e-12)
    np.testing.assert_allclose(dh.theta, ref.theta, atol=1e-12)
    np.testing.assert_allclose(dh.a, ref.a * scale, atol=1e-12 * scale)
    np.testing.assert_allclose(dh.d, ref.d * scale, atol=1e-12 * scale)


@pytest.mark.parametrize("dx,dy", [(1e-13, 0.0), (-3e-12, 0.0), (0.0, 2e-12), (-7e-12, 5e-12), (2e-11, -1e-11)])
def test_axes_a_hair_apart_keep_their_offset_exactly(dx, dy):
    """Axes closer than the tolerance are named meeting (intersecting or coincident), but the row
    keeps their distance: DH FK equals the modular FK to rounding (1e-15 m on a 0.5 m arm), far
    below the offset, where the tolerance (REL_TOL · size, 5e-11 m) as a length would cost 1e-11."""
    e = math.hypot(dx, dy)
    # a roll axis parallel to the previous roll axis, shifted (dx, dy): coincident to the tolerance
    shifted_roll = revolute("sr", f"Trans({dx},{dy},0.04)", "Trans(0,0,0.04)")
    # a pivot axis crossing the roll axis, shifted sideways (along the roll's x and y) by (dx, dy)
    shifted_pivot = revolute("sp", f"Trans({dx},{dy},0.05) Rot(x,-90)", "Rot(x,90) Trans(0,0,0.05)")
    rng = np.random.default_rng(15)
    for asm, case in ((arm(ROLL, LINK, shifted_roll), "coincident"), (arm(ROLL, shifted_pivot), "intersecting")):
        chain = asm.chain()
        dh = assert_dh_matches_modular(asm, rng, tol=1e-15)
        assert e < REL_TOL * chain.length_scale()
        assert dh.cases[0] == case
        if case == "coincident":
            assert abs(dh.a[0]) == pytest.approx(e, rel=1e-3)  # the whole offset, along x_1
        else:
            assert abs(dh.a[0]) == pytest.approx(abs(dx), rel=1e-3, abs=1e-16)  # the offset off the pivot axis
        Q = random_q_uniform(rng, chain.n_joints)
        np.testing.assert_allclose(fk(dh, Q), modular_fk(chain, Q), rtol=0, atol=1e-15)


def test_axes_just_outside_the_tolerance_are_skew_and_parallel():
    """The tolerance is a case boundary, not a snap: at 2 · REL_TOL · size the same arms are skew and parallel."""
    for first, make, case in (
        (ROLL, lambda e: revolute("sp", f"Trans({e},0,0.05) Rot(x,-90)", "Rot(x,90) Trans(0,0,0.05)"), "skew"),
        (ROLL, lambda e: revolute("sr", f"Trans({e},0,0.04)", "Trans(0,0,0.04)"), "parallel"),
    ):
        stages = (first, make(0.0)) if case == "skew" else (first, LINK, make(0.0))
        scale = arm(*stages).chain().length_scale()
        e = 2 * REL_TOL * scale
        asm = arm(*stages[:-1], make(e))
        dh = assert_dh_matches_modular(asm, np.random.default_rng(16), tol=1e-15)
        assert dh.cases[0] == case
        assert dh.a[0] == pytest.approx(e, rel=1e-3)


def random_q_uniform(rng: np.random.Generator, n: int, k: int = 16) -> np.ndarray:
    return rng.uniform(-math.pi, math.pi, (k, n))


def PIVOT_SCALED(s: float) -> JointModule:
    return revolute("p", f"Trans(0,0,{0.05 * s}) Rot(x,-90)", f"Rot(x,90) Trans(0,0,{0.05 * s})")


def test_nearly_parallel_but_skew_axes_stay_exact():
    # 1e-3 rad apart: genuinely skew, with the common normal about 300 m away. Still exact.
    tilted = revolute("tilt", "Trans(0,0,0.05) Rot(x,-90) Rot(x,0.057)", "Rot(x,90)")
    twisted = revolute("tw", "Trans(0.1,0,0.05) Rot(x,-90) Rot(y,0.057)", "Rot(x,90)")
    dh = assert_dh_matches_modular(arm(PIVOT, LINK, twisted, tilted), np.random.default_rng(11))
    assert dh.cases[0] == "skew"


def test_first_axis_not_through_world_origin_goes_into_base():
    dh = assert_dh_matches_modular(arm(PIVOT, LINK, ROLL, base="Trans(1,2,3) Rot(z,40) Rot(x,20)"), np.random.default_rng(12))
    # frame 0 lies on the first axis, at its point closest to the world origin
    z0, o0 = dh.base[:3, 2], dh.base[:3, 3]
    assert abs(np.dot(o0, z0)) < 1e-12
    assert se3.rigid_defect(dh.base) is None and se3.rigid_defect(dh.tool) is None


# ---------------------------------------------------------------- hand-derived tables of shipped configs


def test_fig3_table_derived_by_hand(tmp_path):
    """configs/fig3_3dof.yaml, derived on paper from modules_db/rmms.yaml:

    roll_base: axis world z, origin at z = 0.06, upper connector at z = 0.12.
    pivot_a: origin at z = 0.17 with axis world +y (Rot(x,-90) turns z into y): joint 2's axis meets
      axis 1 at z = 0.17 -> row 1: intersecting, d1 = 0.17, a1 = 0, x1 = world x (beta1 = 0),
      alpha1 = angle from z to y about x = -90 deg.
      Ju = Trans(0,-0.04,0.08) in the origin frame (y_o = -z, z_o = +y) is (0, +0.08, +0.04) in the world:
      upper connector at (0, 0.08, 0.21).
    link_200 (sigma 90) and pivot_a (sigma -90): the second pivot's origin at (0, 0.08, 0.46), axis +y.
      Axes 2 and 3 are parallel, 0.29 apart in z -> row 2: d2 = 0, a2 = 0.29, alpha2 = 0; x2 = world +z,
      which is -y1 (y1 = z1 x x1 = -z): beta2 = -90 deg.
    Tool point: (0, 0.08 + 0.08, 0.46 + 0.04 + 0.2 + 0.05) = (0, 0.16, 0.75); from frame 2 (origin
      (0,0,0.46), x2 = +z, z2 = +y) it is 0.29 along x2 and 0.16 along z2 -> row 3: beta3 = 0, d3 = 0.16,
      a3 = 0.29, alpha3 = 0. Base is the identity (axis 1 is world z through the origin).
    """
    from rmms_cli.formats.load import load_assembly
    from tests.conftest import CONFIGS

    asm = load_assembly(CONFIGS / "fig3_3dof.yaml")
    dh = generate_dh(asm.chain())
    np.testing.assert_allclose(dh.theta, [0, -math.pi / 2, 0], atol=1e-12)
    np.testing.assert_allclose(dh.d, [0.17, 0.0, 0.16], atol=1e-12)
    np.testing.assert_allclose(dh.a, [0.0, 0.29, 0.29], atol=1e-12)
    np.testing.assert_allclose(dh.alpha, [-math.pi / 2, 0, 0], atol=1e-12)
    np.testing.assert_allclose(dh.base, np.eye(4), atol=1e-12)
    # tool orientation: world axes expressed in frame 3 (x3 = world z, y3 = world x, z3 = world y)
    np.testing.assert_allclose(dh.tool[:3, :3], [[0, 0, 1], [1, 0, 0], [0, 1, 0]], atol=1e-12)
    np.testing.assert_allclose(dh.tool[:3, 3], 0, atol=1e-12)


def test_planar_table_derived_by_hand():
    """configs/planar_3dof.yaml: the base turns connector y into world z and connector z into world x,
    so all three pivot_c axes are world z and the links run along world x.

    Axis 1 passes through (0.05, 0, 0) (pivot_c's Jo = Trans(0,0,0.05)), so frame 0 sits there with x0 = world x.
    Between consecutive pivots: 0.05 (Ju) + 0.3 (link_300) + 0.05 (Jo) = 0.4 along world x -> parallel rows
    with a = 0.4, d = 0, alpha = 0, beta = 0. Last: 0.05 + 0.1 (link_100) + 0.05 (tool) = 0.2 -> a3 = 0.2.
    """
    from rmms_cli.formats.load import load_assembly
    from tests.conftest import CONFIGS

    dh = generate_dh(load_assembly(CONFIGS / "planar_3dof.yaml").chain())
    np.testing.assert_allclose(dh.a, [0.4, 0.4, 0.2], atol=1e-12)
    np.testing.assert_allclose(dh.d, 0, atol=1e-12)
    np.testing.assert_allclose(dh.alpha, 0, atol=1e-12)
    np.testing.assert_allclose(dh.theta, 0, atol=1e-12)
    np.testing.assert_allclose(dh.base, se3.trans(0.05, 0, 0), atol=1e-12)
    assert dh.cases == ("parallel", "parallel", "tool")


def test_modified_convention_is_equivalent_and_shifts_a_alpha():
    asm = arm(ROLL, PIVOT, LINK, PIVOT, ROLL)
    dh = generate_dh(asm.chain())
    mdh = to_modified(dh)
    assert mdh.convention == "modified"
    np.testing.assert_array_equal(mdh.a[1:], dh.a[:-1])
    np.testing.assert_array_equal(mdh.alpha[1:], dh.alpha[:-1])
    assert mdh.a[0] == 0.0 and mdh.alpha[0] == 0.0
    assert_dh_matches_modular(asm, np.random.default_rng(13))


def test_chain_without_joints_is_rejected():
    from rmms_cli.errors import RmmsInputError

    with pytest.raises(RmmsInputError, match="no joints"):
        generate_dh(Assembly(name="x", stages=(Stage(LINK),)).chain())


@pytest.mark.parametrize("length", [3.8e-162, 1e-120, 1e120])
def test_arm_size_outside_the_supported_range_is_an_input_error(length):
    asm = arm(JointModule(name="j", joint="revolute", Jo=se3.trans(0, 0, length), Ju=T("I"), limits=None), tool="I")
    with pytest.raises(RmmsInputError, match=r"the arm's size \(sum of its module lengths\) is .* outside the supported range \[1e-100, 1e\+100\] m"):
        generate_dh(asm.chain())


@pytest.mark.parametrize("length", [2e-100, 2e-16, 1e-3, 1e99])
def test_arm_sizes_inside_the_range_are_exact(length):
    """Skew, intersecting and footnote-4 offsets at the extremes of the supported size range."""
    L = length
    asm = Assembly(
        name="t",
        stages=(
            Stage(JointModule(name="j", joint="revolute", Jo=se3.trans(0, 0, L) @ T("Rot(x,90)"), Ju=se3.trans(L, 0, 0), limits=None)),
            Stage(JointModule(name="k", joint="revolute", Jo=T("Rot(y,30)"), Ju=se3.trans(0, L, 0), limits=None)),
            Stage(JointModule(name="p", joint="prismatic", Jo=se3.trans(0, 0.5 * L, L), Ju=T("Rot(x,-90)"), limits=(-L, L))),
        ),
        base=T("I"),
        tool=se3.trans(0, 0, L),
    )
    assert_dh_matches_modular(asm, np.random.default_rng(0))
