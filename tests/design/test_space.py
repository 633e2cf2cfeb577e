"""The candidate space and the canonical-form deduplication (property tests).

* counting and enumerating the space agree with a brute-force listing of every sequence;
* sequences with one canonical digest are one arm: the independent modular FK of each
  equals the other's at the shifted joint values, and their joint ranges match;
* the equivalences the DH table is meant to see through are folded.
"""

from __future__ import annotations

import itertools
import math
import random
from functools import lru_cache
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rmms_cli.design.canonical import canonical_form
from rmms_cli.design.scoring import canonical_chunk
from rmms_cli.design.space import ModuleOption, SearchProblem, SearchSpace, _module_length, load_search, order_key
from rmms_cli.dh.generation import generate_dh
from rmms_cli.formats.yaml_schema import load_catalog
from rmms_cli.modular.assembly import JointModule, modular_fk
from tests.conftest import CATALOG

CAT = load_catalog(CATALOG)
NAMES = sorted(CAT)
EYE = np.eye(4)


def option(name: str) -> ModuleOption:
    return ModuleOption(name=name, module=CAT[name], length=_module_length(CAT[name]))


def make_space(names, sigmas_deg, joints, max_modules, first=None, last=None) -> SearchSpace:
    options = tuple(option(n) for n in names)
    idx = range(len(options))
    return SearchSpace(
        options=options,
        sigmas=tuple(math.radians(s) for s in sigmas_deg),
        joints=joints,
        max_modules=max_modules,
        first=frozenset(idx if first is None else first),
        last=frozenset(idx if last is None else last),
    )


@st.composite
def spaces(draw) -> SearchSpace:
    names = draw(st.lists(st.sampled_from(NAMES), min_size=1, max_size=4, unique=True))
    sigmas = draw(st.lists(st.sampled_from([0, 45, 90, 180, 270]), min_size=1, max_size=3, unique=True))
    jmin = draw(st.integers(0, 3))
    jmax = draw(st.integers(jmin, 4))
    max_modules = draw(st.integers(1, 4))
    n = len(names)
    first = draw(st.sets(st.integers(0, n - 1), min_size=1)) if draw(st.booleans()) else None
    last = draw(st.sets(st.integers(0, n - 1), min_size=1)) if draw(st.booleans()) else None
    return make_space(names, sigmas, (jmin, jmax), max_modules, first, last)


def brute_force(space: SearchSpace) -> list[tuple[int, ...]]:
    """Every code obeying the rules, by listing all sequences and checking the rules one by one."""
    S = len(space.sigmas)
    out = []
    for length in range(1, space.max_modules + 1):
        for code in itertools.product(range(len(space.options) * S), repeat=length):
            opts = [space.options[e // S] for e in code]
            joints = sum(isinstance(o.module, JointModule) for o in opts)
            if code[0] // S in space.first and code[-1] // S in space.last and space.joints[0] <= joints <= space.joints[1]:
                out.append(code)
    return out


@settings(max_examples=60, deadline=None)
@given(spaces())
def test_count_enumerate_and_sample_agree_with_brute_force(space):
    expected = brute_force(space)
    listed = list(space.enumerate())
    assert space.count() == len(expected)
    assert sorted(listed, key=order_key) == listed  # the enumeration order: shorter first, then lexicographic
    assert set(listed) == set(expected) and len(listed) == len(expected)
    rnd = random.Random(1)
    if expected:
        for _ in range(20):
            assert space.sample(rnd) in set(expected)


# ----------------------------------------------------------------------------------------------
# Canonical form

#: A space with many folds: roll joints (one with a full-turn range), pivots, a link, four twists.
DEDUP_SPACE = make_space(["roll_base", "pivot_c", "link_200", "wrist_roll"], [0, 90, 180, 270], (2, 3), 4)


def problem_of(space: SearchSpace) -> SearchProblem:
    return SearchProblem(
        name="t", source="t", space=space, base=EYE, tool=EYE, targets=np.zeros((1, 4, 4)), target_lines=(1,),
        targets_path="t", task="position", ik={}, objective=("reach",), length_unit=max(o.length for o in space.options),
        angle_unit=math.pi / 180, raw={},
    )


@lru_cache(maxsize=1)
def groups() -> tuple[list, dict]:
    problem = problem_of(DEDUP_SPACE)
    codes = list(DEDUP_SPACE.enumerate())
    res = canonical_chunk(problem, codes)
    by_digest: dict = {}
    for code, d in zip(codes, res.digests):
        assert d is not None
        by_digest.setdefault(d, []).append(code)
    return codes, by_digest


def chain_of(space: SearchSpace, code):
    return space.assembly(code, EYE, EYE).chain()


def test_the_dedup_space_folds_a_lot():
    codes, by_digest = groups()
    assert len(by_digest) < len(codes) / 4


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_one_digest_is_one_arm(data):
    """Soundness: equal digests -> FK_A(q) = FK_B(q + off_A - off_B) (modular FK of both) and the same joint ranges."""
    codes, by_digest = groups()
    multi = [g for g in by_digest.values() if len(g) > 1]
    group = data.draw(st.sampled_from(multi))
    a, b = data.draw(st.sampled_from(group)), data.draw(st.sampled_from(group))
    ca, cb = chain_of(DEDUP_SPACE, a), chain_of(DEDUP_SPACE, b)
    L = max(o.length for o in DEDUP_SPACE.options)
    fa, fb = canonical_form(generate_dh(ca), L), canonical_form(generate_dh(cb), L)
    assert fa.digest == fb.digest
    seed = data.draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    lo, hi = ca.limits[:, 0], ca.limits[:, 1]
    q = lo + (hi - lo) * rng.random((8, ca.n_joints))
    shift = fa.offsets - fb.offsets
    qb = q + shift
    np.testing.assert_allclose(modular_fk(ca, q), modular_fk(cb, qb), atol=1e-9)
    # The same range: B's window, moved by the shift, is A's (mod 2π for revolute joints).
    for j in range(ca.n_joints):
        wa = ca.limits[j, 1] - ca.limits[j, 0]
        wb = cb.limits[j, 1] - cb.limits[j, 0]
        if wa >= 2 * math.pi - 1e-9:
            assert wb >= 2 * math.pi - 1e-9
            continue
        assert math.isclose(wa, wb, abs_tol=1e-9)
        assert abs(math.remainder(ca.limits[j, 0] + shift[j] - cb.limits[j, 0], 2 * math.pi)) < 1e-9


def _code(space: SearchSpace, words) -> tuple[int, ...]:
    names = [o.name for o in space.options]
    sig = [round(math.degrees(s)) for s in space.sigmas]
    return tuple(space.element(names.index(n), sig.index(s)) for n, s in words)


@settings(max_examples=60, deadline=None)
@given(
    st.sampled_from(["pivot_c", "wrist_roll"]),
    st.sampled_from([0, 90, 180, 270]),
    st.sampled_from([0, 90, 180, 270]),
)
def test_a_link_moved_across_a_roll_joint_is_folded(joint, s1, s2):
    codes, by_digest = groups()
    digest = {c: d for d, g in by_digest.items() for c in g}
    a = _code(DEDUP_SPACE, [("roll_base", 0), ("link_200", 0), ("wrist_roll", s1), (joint, s2)])
    b = _code(DEDUP_SPACE, [("link_200", 0), ("roll_base", 0), ("wrist_roll", s1), (joint, s2)])
    assert digest[a] == digest[b]


@settings(max_examples=60, deadline=None)
@given(st.sampled_from(["pivot_c", "link_200"]), st.sampled_from([90, 180, 270]), st.sampled_from([0, 90, 180, 270]))
def test_a_twist_after_a_full_turn_roll_joint_is_folded(module, s, s_last):
    """roll_base turns a full circle: a twist of the module mounted on it only moves the zero of that joint.

    (Not wrist_roll on roll_base: two joints on one axis line are a degenerate arm, not folded; see canonical.py.)
    """
    codes, by_digest = groups()
    digest = {c: d for d, g in by_digest.items() for c in g}
    a = _code(DEDUP_SPACE, [("roll_base", 0), (module, 0), ("pivot_c", s_last)])
    b = _code(DEDUP_SPACE, [("roll_base", 0), (module, s), ("pivot_c", s_last)])
    assert digest[a] == digest[b]


def test_a_twist_after_a_limited_roll_joint_is_not_folded():
    """wrist_roll stops at ±170°: turning what follows by 90° moves the unreachable gap, another arm."""
    codes, by_digest = groups()
    digest = {c: d for d, g in by_digest.items() for c in g}
    a = _code(DEDUP_SPACE, [("wrist_roll", 0), ("pivot_c", 0), ("pivot_c", 0)])
    b = _code(DEDUP_SPACE, [("wrist_roll", 0), ("pivot_c", 90), ("pivot_c", 0)])
    assert digest[a] != digest[b]


# ----------------------------------------------------------------------------------------------
# Parametric modules (space.params)

HEBI_SEARCH = Path(__file__).resolve().parents[2] / "configs" / "search_hebi.yaml"


def test_parametric_options_are_the_catalog_formula_at_each_listed_value():
    """X5_link: L = Trans(0, 0, 0.02) Trans(e, 0, 0) Rot(x, twist) Trans(0, 0, 0.02), mass 0.4 e + 0.199 (hebi.yaml: HEBI's library, issue 22)."""
    from rmms_cli.spatial import se3

    problem = load_search(HEBI_SEARCH)
    links = [o for o in problem.space.options if o.name == "X5_link"]
    combos = {tuple(v for _, v in o.file_params) for o in links}
    assert combos == {(e, t) for e in (0.2, 0.325, 0.45) for t in (0.0, 90.0, 180.0)}
    for o in links:
        e, t = dict(o.file_params)["extension"], dict(o.file_params)["twist"]
        L = se3.trans(0, 0, 0.02) @ se3.trans(e, 0, 0) @ se3.rot("x", math.radians(t)) @ se3.trans(0, 0, 0.02)
        np.testing.assert_allclose(o.module.L, L, atol=1e-12)
        assert math.isclose(o.mass, 0.4 * e + 0.199)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_parametric_candidates_round_trip_through_records_and_assembly_files(tmp_path_factory, seed):
    from rmms_cli.design.records import assembly_yaml, code_of, sequence_json
    from rmms_cli.formats.load import load_assembly

    problem = load_search(HEBI_SEARCH)
    code = problem.space.sample(random.Random(seed))
    assert code_of(problem, sequence_json(problem, code)) == code
    out = tmp_path_factory.mktemp("asm")
    path = out / "a.yaml"
    path.write_text(assembly_yaml(problem, code, "a", out, "a"), encoding="utf-8")
    a = load_assembly(path).chain()
    b = problem.space.assembly(code, problem.base, problem.tool).chain()
    np.testing.assert_allclose(a.segments, b.segments, atol=1e-12)
