"""Fuzzing the CLI with random and mutated catalogs/assemblies, and numerical edge cases.

Every run must end with exit status 0 or 2 (3 allowed for ``ik``), an error is
exactly one ``Error: ...`` line, and no NaN or infinity ever reaches the
output. ``run_cli`` fails the test on any escaping exception (a traceback).
"""

from __future__ import annotations

import copy
import json
import math
import tempfile
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st

from rmms_cli.arm import load_arm
from rmms_cli.modular.assembly import modular_fk
from tests.conftest import CATALOG, CONFIGS, run_cli

IK_FAST = ("--restarts", "0", "--max-iter", "15")

BASE_DOC = {
    "name": "fuzz",
    "units": {"length": "m", "angle": "deg"},
    "modules": {
        "roll": {"kind": "joint", "joint": "revolute", "Jo": "Trans(0,0,0.05)", "Ju": "Trans(0,0,0.05)", "limits": [-170, 170]},
        "pivot": {
            "kind": "joint",
            "joint": "revolute",
            "Jo": "Trans(0, 0, 0.05) Rot(x, -90)",
            "Ju": "Trans(0, -0.04, 0.08) * Rot(x, 90)",
            "limits": [-150, 150],
        },
        "slide": {
            "kind": "joint",
            "joint": "prismatic",
            "Jo": {"xyz": [0, 0, 0.05]},
            "Ju": {"matrix": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0.05], [0, 0, 0, 1]]},
            "limits": [0, 0.3],
        },
        "link": {"kind": "link", "L": "Trans(0, 0, 0.2)"},
    },
    "sequence": [{"module": "roll"}, {"module": "pivot", "sigma": 90}, "link", {"module": "slide"}, {"module": "pivot", "sigma": -90}],
    "base": "Rot(z, 30)",
    "tool": {"xyz": [0, 0, 0.1], "rpy": [0, 90, 0]},
}
CATALOG_DOC = {"name": "fuzz_cat", "catalog": str(CATALOG), "sequence": ["roll_base", "pivot_a", {"module": "link_200", "sigma": 90}, "pivot_a", "wrist_roll"]}

KEYS = st.sampled_from(
    ["name", "catalog", "modules", "sequence", "units", "base", "tool", "kind", "joint", "Jo", "Ju", "L", "limits",
     "module", "sigma", "matrix", "xyz", "rpy", "length", "angle", "link", "joint", "revolute", "prismatic"]
)
SCALARS = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(10**30), max_value=10**30),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12),
    st.sampled_from(["roll", "pivot", "link", "slide", "m", "mm", "rad", "deg", "joint", "link", "revolute", "prismatic", ""]),
)
TREES = st.recursive(
    SCALARS,
    lambda children: st.one_of(st.lists(children, max_size=4), st.dictionaries(st.one_of(KEYS, st.text(max_size=6)), children, max_size=4)),
    max_leaves=16,
)
_NUM = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.floats(min_value=-1e4, max_value=1e4).map(lambda x: f"{x:g}"),
    st.integers(min_value=-(10**12), max_value=10**12).map(str),
    st.text("0123456789.-+eE", max_size=6),
)
_PRIMITIVE = st.one_of(
    st.builds(lambda a, b, c: f"Trans({a},{b},{c})", _NUM, _NUM, _NUM),
    st.builds(lambda ax, a: f"Rot({ax}, {a})", st.sampled_from(list("xyzXYZw") + ["", "xy"]), _NUM),
    st.sampled_from(["I", "Trans(", "Rot(x)", ")", "*", "Trans(1,2)", "rot(x,1)"]),
    st.text(max_size=6),
)
TRANSFORM_STRINGS = st.builds(
    lambda parts, sep: sep.join(parts), st.lists(_PRIMITIVE, max_size=4), st.sampled_from([" ", "*", " * ", "", "\t"])
)
_LEN = st.one_of(st.sampled_from([0.0, 0.0, 0.05, -0.04, 1e-9]), st.floats(min_value=-1, max_value=1))
_ANG = st.one_of(st.sampled_from([0.0, 90.0, -90.0, 180.0, 45.0, 1e-9]), st.floats(min_value=-360, max_value=360))
VALID_TRANSFORMS = st.builds(
    " ".join,
    st.lists(
        st.one_of(
            st.builds(lambda a, b, c: f"Trans({a!r}, {b!r}, {c!r})", _LEN, _LEN, _LEN),
            st.builds(lambda ax, a: f"Rot({ax}, {a!r})", st.sampled_from("xyz"), _ANG),
        ),
        max_size=4,
    ),
)
NUMBERS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=-1e9, max_value=1e9),
    st.integers(min_value=-(10**400), max_value=10**400),
    st.booleans(),
    st.text(max_size=5),
)


def _paths(doc, prefix=()):
    """Every (path, value) in a nested document."""
    out = [(prefix, doc)]
    if isinstance(doc, dict):
        for k, v in doc.items():
            out += _paths(v, prefix + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            out += _paths(v, prefix + (i,))
    return out


def _set(doc, path, value):
    if not path:
        return value
    parent = doc
    for p in path[:-1]:
        parent = parent[p]
    parent[path[-1]] = value
    return doc


def _delete(doc, path):
    if not path:
        return None
    parent = doc
    for p in path[:-1]:
        parent = parent[p]
    del parent[path[-1]]
    return doc


@st.composite
def mutated_documents(draw):
    doc = copy.deepcopy(draw(st.sampled_from([BASE_DOC, CATALOG_DOC])))
    for _ in range(draw(st.integers(min_value=1, max_value=3))):
        paths = _paths(doc)
        path, value = draw(st.sampled_from(paths))
        op = draw(st.sampled_from(["delete", "retype", "string", "number", "transform", "plausible", "plausible", "plausible"]))
        if op == "plausible":  # keeps the file valid more often, so that DH generation, FK and IK see odd arms
            if path and path[-1] in ("Jo", "Ju", "L", "base", "tool"):
                doc = _set(doc, path, draw(VALID_TRANSFORMS))
            elif isinstance(value, (int, float)) and not isinstance(value, bool):
                doc = _set(doc, path, draw(_ANG))
        elif op == "delete":
            doc = _delete(doc, path)
        elif op == "retype":
            doc = _set(doc, path, draw(TREES))
        elif op == "transform" or (op == "string" and isinstance(value, str)):
            doc = _set(doc, path, draw(TRANSFORM_STRINGS))
        elif op == "number" or isinstance(value, (int, float)):
            doc = _set(doc, path, draw(NUMBERS))
        else:
            doc = _set(doc, path, draw(st.text(max_size=10)))
        if not isinstance(doc, (dict, list)):
            break
    return doc


_WORKDIR = Path(tempfile.mkdtemp(prefix="rmms-fuzz-"))


def _check_run(result, allowed=(0, 2)) -> None:
    assert result.exit_code in allowed, result
    event(f"exit {result.exit_code}")
    if result.exit_code == 2:
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("Error: "), result
    for bad in ("NaN", "Infinity", "nan", "inf "):
        assert bad not in result.stdout, result


def _run_all(text: str) -> None:
    path = _WORKDIR / "fuzz.yaml"
    path.write_text(text, encoding="utf-8", errors="surrogatepass") if isinstance(text, str) else path.write_bytes(text)
    _check_run(run_cli("dh", path, "--json"))
    _check_run(run_cli("dh", path))
    _check_run(run_cli("fk", path, "--json"))
    _check_run(run_cli("ik", path, "--target", "0.2 0.1 0.3 0 90 0", "--json", *IK_FAST), allowed=(0, 2, 3))


def _dump(doc) -> str:
    try:
        return yaml.safe_dump(doc, allow_unicode=True, sort_keys=False)
    except yaml.YAMLError:
        return yaml.safe_dump(doc, allow_unicode=False, sort_keys=False)


FUZZ = settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


@FUZZ
@given(TREES)
def test_random_yaml_trees_never_crash(doc) -> None:
    _run_all(_dump(doc))


@FUZZ
@given(mutated_documents())
def test_mutated_assemblies_never_crash(doc) -> None:
    _run_all(_dump(doc))


@settings(max_examples=100, deadline=None)
@given(
    st.lists(
        st.tuples(st.integers(min_value=0, max_value=10_000), st.integers(min_value=0, max_value=3), st.sampled_from(list(":-[]{}\t&*!#|>'\"%@`\n ,?0123456789.eEx\\") + ["\u00e9", "\ufeff", "\x00"])),
        min_size=1,
        max_size=4,
    ),
    st.sampled_from([BASE_DOC, CATALOG_DOC]),
)
def test_mutated_yaml_text_never_crashes(edits, doc) -> None:
    text = _dump(doc)
    for pos, delete, char in edits:
        pos %= len(text) + 1
        text = text[:pos] + char + text[pos + delete :]
    _run_all(text)


def test_unmutated_fuzz_bases_are_valid() -> None:
    # The mutation tests start from working files: otherwise they would only ever test one error.
    for doc in (BASE_DOC, CATALOG_DOC):
        path = _WORKDIR / "base.yaml"
        path.write_text(_dump(doc))
        result = run_cli("fk", path, "--json")
        assert result.exit_code == 0, result
        T = np.array(json.loads(result.stdout)["T"])
        arm = load_arm(str(path))
        np.testing.assert_allclose(T, modular_fk(arm.chain, np.zeros(arm.n)), atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(
    sigma=st.lists(st.floats(min_value=-1e9, max_value=1e9) | st.sampled_from([0.0, 90.0, 180.0, -90.0, 1e-12]), min_size=5, max_size=5),
    lo=st.floats(min_value=-1e9, max_value=1e9),
    width=st.floats(min_value=1e-9, max_value=1e9),
    q=st.lists(st.floats(min_value=-1e6, max_value=1e6), min_size=4, max_size=4),
)
def test_valid_random_sigma_and_limits_give_finite_fk_equal_to_modular_fk(sigma, lo, width, q) -> None:
    doc = copy.deepcopy(BASE_DOC)
    for item, s in zip(doc["sequence"], sigma):
        if isinstance(item, dict):
            item["sigma"] = s
    hi = lo + width
    assume(lo < hi <= 1e9)  # limits up to the stated magnitude limit are valid
    doc["modules"]["roll"]["limits"] = [lo, hi]
    path = _WORKDIR / "valid.yaml"
    path.write_text(_dump(doc))
    result = run_cli("fk", path, "--q", " ".join(map(repr, q)), "--json")
    _check_run(result)
    assert result.exit_code == 0, result
    arm = load_arm(str(path))
    qs = np.where(arm.chain.prismatic, q, np.radians(q))
    T = np.array(json.loads(result.stdout)["T"])
    scale = 1.0 + np.max(np.abs(qs[arm.chain.prismatic])) if np.any(arm.chain.prismatic) else 1.0
    np.testing.assert_allclose(T, modular_fk(arm.chain, qs), atol=1e-9 * scale)


# --- numerical edge cases through the CLI --------------------------------------------------------


def _strict_json(text: str) -> dict:
    def reject(const):
        raise AssertionError(f"non-finite JSON constant {const}")

    return json.loads(text, parse_constant=reject)


def _inline_arm(path: Path, length: float, extra: str = "") -> Path:
    """A 6-joint arm (roll, pivot, pivot, roll-pitch-roll wrist) with link lengths ``length`` metres."""
    L = repr(length)
    path.write_text(
        f"""name: scaled
modules:
  roll: {{kind: joint, joint: revolute, Jo: "Trans(0, 0, {L})", Ju: "Trans(0, 0, {L})"}}
  pivot: {{kind: joint, joint: revolute, Jo: "Trans(0, 0, {L}) Rot(x, -90)", Ju: "Trans(0, -{L}, {L}) Rot(x, 90)"}}
  wpitch: {{kind: joint, joint: revolute, Jo: "Trans(0, 0, {L}) Rot(x, -90)", Ju: "Rot(x, 90) Trans(0, 0, {L})"}}
  link: {{kind: link, L: "Trans(0, 0, {repr(4 * length)})"}}
sequence: [roll, pivot, link, pivot, link, roll, wpitch, roll]
tool: "Trans(0, 0, {L})"
{extra}"""
    )
    return path


def _fk_case(path: Path, q_deg: list[float]) -> np.ndarray:
    result = run_cli("fk", path, "--q", " ".join(map(str, q_deg)), "--json", "--frames")
    assert result.exit_code == 0, result
    obj = _strict_json(result.stdout)
    arm = load_arm(str(path))
    q = np.where(arm.chain.prismatic, q_deg, np.radians(q_deg))
    T_true = modular_fk(arm.chain, q)
    size = arm.chain.length_scale()
    np.testing.assert_allclose(np.array(obj["T"])[:3, 3], T_true[:3, 3], atol=1e-9 * size)
    np.testing.assert_allclose(np.array(obj["T"])[:3, :3], T_true[:3, :3], atol=1e-9)
    return T_true


def _ik_case(path: Path, T: np.ndarray, *extra: str, reachable: bool = False) -> dict:
    """``rmms ik`` for the pose T; an answer said to converge is checked with the modular FK (the ground truth,
    not the DH FK the solver uses) on the rows of its task, and lies within the limits. ``reachable``: T is
    reachable by construction (the FK of joint values inside the limits), so the solver must converge."""
    from rmms_cli.spatial.se3 import matrix_to_rpy

    rpy = np.degrees(matrix_to_rpy(T[:3, :3]))
    target = " ".join(repr(float(v)) for v in (*T[:3, 3], *rpy))
    result = run_cli("ik", path, "--target", target, "--json", "--seed", "1", *extra)
    assert result.exit_code in (0, 3), result
    obj = _strict_json(result.stdout)
    assert (result.exit_code == 0) == obj["converged"], result
    if reachable:
        assert obj["converged"], (path.name, extra, obj)
    if obj["converged"]:
        arm = load_arm(str(path))
        q = np.array(obj["q"])
        lo, hi = arm.chain.limits.T
        assert np.all(q >= lo - 1e-9) and np.all(q <= hi + 1e-9), obj
        got = modular_fk(arm.chain, q)
        task = extra[extra.index("--task") + 1] if "--task" in extra else "full"
        xyz = [0, 1] if task == "planar" else [0, 1, 2]
        np.testing.assert_allclose(got[xyz, 3], T[xyz, 3], atol=1e-5 * arm.chain.length_scale())
        if task == "full":
            np.testing.assert_allclose(got[:3, :3], T[:3, :3], atol=1e-5)
        elif task == "planar":  # yaw: the angle of the x axis in the world's xy plane
            yaw = [math.atan2(M[1, 0], M[0, 0]) for M in (got, T)]
            assert abs(math.remainder(yaw[0] - yaw[1], 2 * math.pi)) < 1e-5, (yaw, obj)
    return obj


@pytest.mark.parametrize("length", [1e-4, 1.0, 100.0])
def test_tiny_and_huge_arms(tmp_path: Path, length: float) -> None:
    path = _inline_arm(tmp_path / "arm.yaml", length)
    dh = run_cli("dh", path, "--json")
    assert dh.exit_code == 0, dh
    _strict_json(dh.stdout)
    assert run_cli("dh", path).exit_code == 0
    T = _fk_case(path, [10, 20, 30, 40, 50, 60])
    obj = _ik_case(path, T)
    assert obj["converged"], obj  # a reachable target of a well-conditioned pose, at any scale


def test_singular_configurations(tmp_path: Path) -> None:
    path = CONFIGS / "rmms_6dof.yaml"
    for q in ([0, 0, 0, 0, 0, 0], [0, 0, 90, 0, 0, 0], [30, -90, 0, 45, 0, -45]):  # wrist q5 = 0 and stretched elbow
        start = " ".join(map(str, q))
        T = _fk_case(path, q)  # a singular pose, reachable by construction
        _ik_case(path, T, reachable=True)
        _ik_case(path, T, "--q0", start, reachable=True)
        _ik_case(path, T, "--method", "pinv", "--q0", start, reachable=True)
        # starting exactly at the singularity, towards a pose away from it (the start is not the answer)
        near = _fk_case(path, list(np.array(q) + [10, -15, 20, -10, 15, 10]))
        _ik_case(path, near, "--q0", start, reachable=True)
        _ik_case(path, near, "--method", "pinv", "--q0", start, reachable=True)


def test_target_at_the_workspace_boundary(tmp_path: Path) -> None:
    path = CONFIGS / "planar_3dof.yaml"
    T = _fk_case(path, [0, 0, 0])  # fully stretched: the boundary of the reachable disc
    _ik_case(path, T, "--task", "planar", reachable=True)
    beyond = T.copy()
    beyond[:3, 3] *= 1.0 + 1e-9
    # 1e-9 of the reach outside: the nearest pose is far within the tolerance, so the solver converges; and no
    # joint values come closer than that distance (the reported error is not below it)
    obj = _ik_case(path, beyond, "--task", "planar", reachable=True)
    assert obj["position_error"] >= 0.99e-9 * np.linalg.norm(T[:2, 3]), obj


def test_coincident_axes(tmp_path: Path) -> None:
    path = tmp_path / "coincident.yaml"
    path.write_text(
        f"name: coincident\ncatalog: {CATALOG}\nsequence: [roll_a, roll_a, pivot_c, link_200, pivot_c, roll_a, roll_a]\ntool: 'Trans(0, 0, 0.1)'\n"
    )
    dh = run_cli("dh", path, "--json")
    assert dh.exit_code == 0, dh
    assert "coincident" in run_cli("dh", path).stdout
    T = _fk_case(path, [10, -20, 30, 40, 50, 60])
    _ik_case(path, T, reachable=True)


def test_prismatic_joints_at_their_limits(tmp_path: Path) -> None:
    path = CONFIGS / "cylindrical_rppr.yaml"
    for q in ([0, 0, 0, 0], [45, 0.3, 0.3, 90], [-180, 0, 0.3, 180]):
        T = _fk_case(path, q)
        _ik_case(path, T, "--task", "position", reachable=True)  # the answer within the limits: checked there


def test_batch_fk_edge_cases_are_finite(tmp_path: Path) -> None:
    path = _inline_arm(tmp_path / "big.yaml", 100.0)
    q_file = tmp_path / "q.csv"
    q_file.write_text("q1,q2,q3,q4,q5,q6\n0,0,0,0,0,0\n0,90,0,0,0,0\n1e-12,-1e-12,180,-180,1e6,-1e6\n")
    result = run_cli("fk", path, "--q-file", q_file)
    assert result.exit_code == 0, result
    for line in result.stdout.splitlines():
        obj = _strict_json(line)
        assert math.isclose(np.linalg.norm(obj["quaternion"]), 1.0, rel_tol=1e-12)


# --- the HRDF reader and the design-search file (issue 10: the fuzz tests cover every input format) --------

_HRDF_KITS = sorted((CONFIGS / "hebi").glob("*.hrdf"))
_HRDF_VALUES = st.one_of(
    st.sampled_from(["", "0", "-1", "1e400", "1e9", "nan", "inf", "pi", "pi/0", "((1)", "1 2", "X8-9", "x5-1", "Inline", "[/x]", "tz", "rx", "1.6.0", "9.9.9"]),
    st.text(alphabet=st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00"), max_size=8),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(kit=st.sampled_from(_HRDF_KITS), data=st.data())
def test_mutated_hrdf_kits_never_crash(kit: Path, data) -> None:
    """Attributes of a shipped kit set to odd values, elements dropped or renamed: exit 0 or 2 with one line."""
    import xml.etree.ElementTree as ET

    root = ET.fromstring(kit.read_bytes())
    elements = [root, *root.iter()]
    for _ in range(data.draw(st.integers(min_value=1, max_value=3))):
        el = data.draw(st.sampled_from(elements))
        op = data.draw(st.sampled_from(["set", "set", "new", "drop", "tag"]))
        if op == "set" and el.attrib:
            el.set(data.draw(st.sampled_from(sorted(el.attrib))), data.draw(_HRDF_VALUES))
        elif op == "new":
            el.set(data.draw(st.sampled_from(["type", "mass", "extension", "twist", "trans", "rot", "output_trans", "axis", "input", "output", "path", "bogus"])), data.draw(_HRDF_VALUES))
        elif op == "drop" and el is not root:
            for parent in elements:
                if el in list(parent):
                    parent.remove(el)
                    break
        elif op == "tag":
            el.tag = data.draw(st.sampled_from(["actuator", "link", "bracket", "joint", "rigid-body", "end-effector", "include", "robot", "output", "x"]))
    path = _WORKDIR / "fuzz.hrdf"
    try:
        path.write_bytes(ET.tostring(root, encoding="utf-8", xml_declaration=True))
    except ValueError:  # a character XML cannot hold
        return
    _check_run(run_cli("dh", path, "--json"))
    _check_run(run_cli("import-hrdf", path))


_SEARCH_BASE = {
    "name": "fuzz_search",
    "catalog": str(CATALOG),
    "task": {"targets": "fuzz_targets.csv", "task": "position"},
    "space": {"joints": [2, 3], "max_modules": 4, "modules": ["roll_base", "pivot_a", "link_200"], "first": ["roll_base"], "sigmas": [0, 90]},
    "objective": ["reach", "modules"],
    "ik": {"restarts": 0, "max_iter": 10, "eps": 1e-4, "method": "sr"},
}


@FUZZ
@given(mutated=st.data())
def test_mutated_search_files_are_read_or_refused_in_one_line(mutated) -> None:
    """The search file reader (rmms search's input): a valid problem or one RmmsInputError line, never a traceback."""
    from rmms_cli.design.space import load_search
    from rmms_cli.errors import RmmsInputError

    (_WORKDIR / "fuzz_targets.csv").write_text("x,y,z,roll,pitch,yaw\n0.2,0,0.3,0,0,0\n")
    doc = copy.deepcopy(_SEARCH_BASE)
    for _ in range(mutated.draw(st.integers(min_value=1, max_value=3))):
        path, value = mutated.draw(st.sampled_from(_paths(doc)))
        op = mutated.draw(st.sampled_from(["delete", "retype", "number", "number"]))
        if op == "delete":
            doc = _delete(doc, path)
        elif op == "retype":
            doc = _set(doc, path, mutated.draw(TREES))
        else:
            doc = _set(doc, path, mutated.draw(NUMBERS))
        if not isinstance(doc, (dict, list)):
            break
    path = _WORKDIR / "fuzz_search.yaml"
    path.write_text(_dump(doc))
    try:
        problem = load_search(path)
    except RmmsInputError as exc:
        text = str(exc)
        assert "\n" not in text and text.isprintable(), text
        return
    assert problem.space.count() > 0
    assert 1 <= problem.ik["max_iter"] <= 10_000 and 0 <= problem.ik["restarts"] <= 1000
