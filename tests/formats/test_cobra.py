"""CoBRA module files (issue 25): the IMPROV database of timor-python as an rmms catalog, with timor's FK.

Oracles, both independent of rmms's reader:

* ``tests/data/cobra/timor_fk.json``: poses captured from timor-python 1.1.1 itself (pinocchio 2.7.0) by
  ``tests/data/cobra/capture_timor_fk.py``, run in a throwaway venv (see its docstring) on the JSON files
  shipped beside it (same SHA-256 as timor's copies, recorded in the capture);
* :func:`timor_chain_fk`: the chain product straight from the JSON dicts, walking the module graph as
  timor's ``ModuleAssembly.to_pin_robot`` does (connector to connector ``Rot(x, π)``, body -> connector
  ``pose``, body -> joint ``poseParent``, joint -> body ``poseChild``, the inverses backwards, ``Z(q)`` at each
  joint), for any mating sequence (hypothesis).

The JSON files are timor-python's (MIT licence, ``tests/data/cobra/LICENSE.timor-python``).
"""

from __future__ import annotations

import copy
import json
import re
import struct
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmms_cli.collision.primitives import Box, Capsule, Cylinder
from rmms_cli.errors import RmmsInputError
from rmms_cli.formats.cobra import parse_cobra
from rmms_cli.formats.cobra_catalog import catalog_from_cobra, load_cobra_catalog, resolve_module
from rmms_cli.formats.cobra_mesh import bounding_capsule, bounding_primitive, mesh_vertices
from rmms_cli.formats.cobra_yaml import catalog_yaml
from rmms_cli.formats.load import load_assembly
from rmms_cli.formats.yaml_schema import read_catalog
from rmms_cli.modular.assembly import Assembly, JointModule, LinkModule, Stage, modular_fk
from rmms_cli.modular.interfaces import find_mismatch, modules_mate
from rmms_cli.modular.multijoint import MultiJointModule

DATA = Path(__file__).resolve().parents[1] / "data" / "cobra"
IMPROV = DATA / "improv_modules.json"
GEOMETRIC = DATA / "geometric_primitive_modules.json"
CAPTURED = json.loads((DATA / "timor_fk.json").read_text())
RX = np.diag([1.0, -1.0, -1.0, 1.0])


# ------------------------------------------------------------------------------------------------
# The independent oracle: timor's graph walk on the raw JSON


def _inv(T: np.ndarray) -> np.ndarray:
    return np.linalg.inv(T)


def _z(kind: str, q: float) -> np.ndarray:
    Z = np.eye(4)
    if kind == "prismatic":
        Z[2, 3] = q
    else:
        Z[:2, :2] = [[np.cos(q), -np.sin(q)], [np.sin(q), np.cos(q)]]
    return Z


def _ends(module: dict) -> tuple[dict, dict]:
    """(input connector, output connector) of a raw module: female in, male out."""
    cons = [c for b in module["bodies"] for c in b["connectors"]]
    f = next(c for c in cons if c["gender"] in ("f", "female"))
    m = next(c for c in cons if c["gender"] in ("m", "male"))
    return f, m


def _through(module: dict, T_in: np.ndarray, q: list[float]) -> np.ndarray:
    """World pose of the output connector, given the world pose of the input connector; consumes q."""
    body_of = {c["ID"]: b for b in module["bodies"] for c in b["connectors"]}
    c_in, c_out = _ends(module)
    body = body_of[c_in["ID"]]
    T = T_in @ _inv(np.array(c_in["pose"]))
    seen = {body["ID"]}
    frames = {body["ID"]: T}
    todo = [body["ID"]]
    while todo:  # breadth first, as timor's nx.bfs_successors
        b = todo.pop(0)
        for j in module["joints"]:
            for near, far, pre, post in ((j["parent"], j["child"], np.array(j["poseParent"]), np.array(j["poseChild"])),
                                          (j["child"], j["parent"], _inv(np.array(j["poseChild"])), _inv(np.array(j["poseParent"])))):
                if near == b and far not in seen:
                    seen.add(far)
                    frames[far] = frames[b] @ pre @ _z(j["type"], q.pop(0)) @ post
                    todo.append(far)
    return frames[body_of[c_out["ID"]]["ID"]] @ np.array(c_out["pose"])


def timor_chain_fk(db: dict, sequence: list[str], q: np.ndarray) -> np.ndarray:
    """The world pose of the last module's output connector (base at the identity), from the raw JSON."""
    by_id = {m["header"]["ID"]: m for m in db["modules"]}
    values = list(map(float, q))
    T = RX.copy()  # the world's base connector
    for k, mid in enumerate(sequence):
        T = _through(by_id[mid], T if k == 0 else T @ RX, values)
    assert not values
    return T


def _assembly(catalog, sequence: list[str]) -> Assembly:
    return Assembly(name="x", stages=tuple(Stage(catalog.modules[m]) for m in sequence))


# ------------------------------------------------------------------------------------------------
# Done when: the IMPROV JSON loads as a catalog, and its assemblies have timor's FK within 1e-12


def test_improv_loads_as_a_catalog_of_ids_with_two_joint_powerballs() -> None:
    catalog = load_cobra_catalog(IMPROV)
    raw = json.loads(IMPROV.read_text())
    assert list(catalog.modules) == [m["header"]["ID"] for m in raw["modules"]]
    for m in raw["modules"]:
        module = catalog.modules[m["header"]["ID"]]
        n = len(m["joints"])
        if n == 0:
            assert isinstance(module, LinkModule)
        else:
            assert isinstance(module, MultiJointModule) and module.dof == n == 2
            limits = [(j["limits"]["positionLower"], j["limits"]["positionUpper"]) for j in m["joints"]]
            assert [j.limits for j in module.joints] == limits
            assert [j.effort for j in module.joints] == [j["limits"]["peakTorque"] for j in m["joints"]]
            assert [j.velocity for j in module.joints] == [j["limits"]["velocity"] for j in m["joints"]]
            assert [j.acceleration for j in module.joints] == [j["limits"]["acceleration"] for j in m["joints"]]
        assert module.mass == pytest.approx(sum(b["mass"] for b in m["bodies"]), abs=1e-15)
    assert resolve_module(catalog, "PB21") == "21" and resolve_module(catalog, "21") == "21"
    assert resolve_module(catalog, "PB99") is None


@pytest.mark.parametrize("case", CAPTURED["assemblies"], ids=lambda c: "-".join(c["modules"]))
def test_assemblies_have_timors_captured_fk(case: dict) -> None:
    assert CAPTURED["timor_version"] == "1.1.1"
    catalog = load_cobra_catalog(DATA / case["file"])
    chain = _assembly(catalog, case["modules"]).chain()
    for q, T in zip(case["q"], case["tcp"]):
        assert np.abs(modular_fk(chain, q) - np.array(T)).max() < 1e-12


def test_an_assembly_file_names_the_json_as_its_catalog_by_id_or_name(tmp_path: Path) -> None:
    case = CAPTURED["assemblies"][0]
    names = {m["header"]["ID"]: m["header"]["name"] for m in json.loads(IMPROV.read_text())["modules"]}
    sequence = [names[m] if k % 2 else m for k, m in enumerate(case["modules"])]  # IDs and names mixed
    path = tmp_path / "arm.yaml"
    path.write_text(f"catalog: {IMPROV}\nsequence: {json.dumps(sequence)}\n")
    chain = load_assembly(path).chain()
    for q, T in zip(case["q"], case["tcp"]):
        assert np.abs(modular_fk(chain, q) - np.array(T)).max() < 1e-12


def _mating_sequences(catalog, db: dict) -> st.SearchStrategy[list[str]]:
    """Sequences from the base that mate under the catalog's rule, ending at an end link or anywhere."""
    ids = [m["header"]["ID"] for m in db["modules"]]
    base = next(i for i in ids if "base" in catalog.modules[i].interfaces.input)

    @st.composite
    def build(draw: st.DrawFn) -> list[str]:
        seq = [base]
        for _ in range(draw(st.integers(1, 7))):
            options = [i for i in ids if i != base and modules_mate(catalog.rules, catalog.modules[seq[-1]], catalog.modules[i])]
            if not options:
                break
            seq.append(draw(st.sampled_from(options)))
        return seq

    return build()


@pytest.mark.parametrize("path", [IMPROV, GEOMETRIC], ids=lambda p: p.stem)
@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_fk_equals_the_chain_product_of_the_json(path: Path, data: st.DataObject) -> None:
    db = json.loads(path.read_text())
    catalog = load_cobra_catalog(path)
    sequence = data.draw(_mating_sequences(catalog, db))
    assembly = _assembly(catalog, sequence)
    assert find_mismatch(catalog.rules, [catalog.modules[m] for m in sequence]) is None
    chain = assembly.chain()
    q = data.draw(st.lists(st.floats(-3.0, 3.0), min_size=chain.n_joints, max_size=chain.n_joints))
    q = np.clip(q, chain.limits[:, 0], chain.limits[:, 1])
    assert np.abs(modular_fk(chain, q) - timor_chain_fk(db, sequence, q)).max() < 1e-12


def test_a_joint_met_from_its_child_body_follows_timors_walk() -> None:
    """A module whose input connector is on a joint's child body: timor places the joint there and turns it by +q."""
    db = json.loads(GEOMETRIC.read_text())
    j2 = next(m for m in db["modules"] if m["header"]["ID"] == "J2")
    joint = j2["joints"][0]
    joint["parent"], joint["child"] = joint["child"], joint["parent"]  # now the input body is the child
    joint["poseParent"], joint["poseChild"] = (np.linalg.inv(np.array(joint["poseChild"])).tolist(),
                                               np.linalg.inv(np.array(joint["poseParent"])).tolist())
    catalog = catalog_from_cobra(parse_cobra(json.dumps(db), "flipped.json"))
    sequence = ["base", "J2", "i_30", "J2", "eef"]
    chain = _assembly(catalog, sequence).chain()
    for q in np.random.default_rng(1).uniform(-3, 3, (20, chain.n_joints)):
        assert np.abs(modular_fk(chain, q) - timor_chain_fk(db, sequence, q)).max() < 1e-12


# ------------------------------------------------------------------------------------------------
# The YAML form: rmms catalog import writes what read_catalog reads back, with the same FK and bodies


@pytest.mark.parametrize("path", [IMPROV, GEOMETRIC], ids=lambda p: p.stem)
def test_the_yaml_catalog_reads_back_with_the_same_modules(path: Path, tmp_path: Path) -> None:
    cobra = load_cobra_catalog(path)
    out = tmp_path / "catalog.yaml"
    out.write_text(catalog_yaml(cobra))
    back = read_catalog(out)
    assert list(back.modules) == list(cobra.modules)
    assert back.rules == cobra.rules
    rng = np.random.default_rng(5)
    for key, module in cobra.modules.items():
        other = back.modules[key]
        assert type(other) is type(module) and other.interfaces == module.interfaces
        for ja, jb in zip(getattr(module, "joints", (module,)) if module.kind == "joint" else (), getattr(other, "joints", (other,))):
            for limit in ("velocity", "acceleration", "effort"):
                a, b = getattr(ja, limit), getattr(jb, limit)
                assert (a is None and b is None) or a == pytest.approx(b, rel=1e-15), (key, limit)
        a, b = (_assembly_of(m) for m in (module, other))
        ca, cb = a.chain(), b.chain()
        for q in rng.uniform(-1.5, 1.5, (5, ca.n_joints)):
            assert np.abs(modular_fk(ca, q) - modular_fk(cb, q)).max() < 1e-12
        for sa, sb in zip(a.stages, b.stages):
            ia, ib = sa.module.inertial, sb.module.inertial
            assert (ia is None) == (ib is None)
            if ia is not None:
                assert ia.mass == pytest.approx(ib.mass, rel=1e-15)
                assert np.allclose(ia.com, ib.com, atol=1e-15) and np.allclose(ia.inertia, ib.inertia, atol=1e-15)
            assert len(sa.module.collision) == len(sb.module.collision)
            for pa, pb in zip(sa.module.collision, sb.module.collision):
                assert type(pa) is type(pb) and pa.body == pb.body
                for name in ("center", "a", "b", "pose", "size"):
                    if hasattr(pa, name):
                        assert np.allclose(getattr(pa, name), getattr(pb, name), atol=1e-12)


def _assembly_of(module) -> Assembly:
    """A module alone (a link gets a joint before it, so that the chain has one)."""
    if isinstance(module, LinkModule):
        pivot = JointModule(name="pivot", joint="revolute", Jo=np.eye(4), Ju=np.eye(4))
        return Assembly(name="x", stages=(Stage(pivot), Stage(module)))
    return Assembly(name="x", stages=(Stage(module),))


# ------------------------------------------------------------------------------------------------
# Bodies and collision primitives: where the JSON puts them


@pytest.mark.parametrize("massless", [False, True], ids=["distal-body", "massless-output-body"])
def test_collision_primitives_sit_where_the_json_puts_them_at_q0(massless: bool) -> None:
    """At q = 0 every primitive's centre, from the module frames, equals the body frame (oracle walk) times its pose.

    With a massless body after the joint a one-joint module is a JointModule whose primitives of that body are on its output.
    """
    db = json.loads(GEOMETRIC.read_text())
    if massless:
        for m in db["modules"]:
            for j in m["joints"]:
                child = next(b for b in m["bodies"] if b["ID"] == j["child"])
                child.update(mass=0.0, inertia=[[0.0] * 3] * 3)
    catalog = catalog_from_cobra(parse_cobra(json.dumps(db), str(GEOMETRIC)))
    assert all(isinstance(catalog.modules[k], JointModule if massless else MultiJointModule) for k in ("J1", "J2"))
    assert {p.body for k in ("J1", "J2") for p in (catalog.modules[k].collision if massless else catalog.modules[k].joints[0].collision)} == {"input", "output"}
    for m in db["modules"]:
        module = catalog.modules[m["header"]["ID"]]
        c_in, _ = _ends(m) if m["header"]["ID"] != "base" else (m["bodies"][0]["connectors"][0], None)
        body_of = {c["ID"]: b for b in m["bodies"] for c in b["connectors"]}
        frames = {}  # body frames in the module's input frame at q = 0 (input connector turned by Rot(x, pi))
        start = body_of[c_in["ID"]]
        frames[start["ID"]] = RX @ _inv(np.array(c_in["pose"]))
        for j in m["joints"]:  # the geometric modules: one joint, from the input body outwards
            frames[j["child"]] = frames[j["parent"]] @ np.array(j["poseParent"]) @ np.array(j["poseChild"])
        expected = sorted(tuple(np.round((frames[b["ID"]] @ np.array(g["pose"]))[:3, 3], 12)) for b in m["bodies"] for g in b.get("collision", []))
        parts = module.parts if isinstance(module, MultiJointModule) else (module,)
        got = sorted(tuple(np.round(_centre(p), 12)) for p in parts for p in p.collision)  # all parts' input frames are the module's at q = 0 here
        assert got == expected, m["header"]["ID"]


def _centre(p) -> np.ndarray:
    if hasattr(p, "center"):
        return p.center
    if hasattr(p, "pose"):
        return p.pose[:3, 3]
    return 0.5 * (p.a + p.b)


def test_improv_meshes_become_solids_that_hold_every_vertex_and_l5s_bad_inertia_is_said() -> None:
    catalog = load_cobra_catalog(IMPROV)
    raw = json.loads(IMPROV.read_text())
    meshes = {m["header"]["ID"]: tuple(g["parameters"]["file"] for b in m["bodies"] for g in b.get("collision", []) if g["type"] == "mesh")
              for m in raw["modules"]}
    assert dict(catalog.capsules) == {k: v for k, v in meshes.items() if v} and not catalog.meshes
    for m in raw["modules"]:
        for b in m["bodies"]:
            for g in b.get("collision", []):
                if g["type"] != "mesh":
                    continue
                text = (DATA / g["parameters"]["file"]).read_text()  # VRML: every "point [ x y z, ... ]" of its shapes
                blocks = [chunk.split("]", 1)[0] for chunk in text.split("point [")[1:]]
                assert blocks
                c_in = _ends(m)[0]
                T = RX @ _inv(np.array(c_in["pose"])) @ np.array(g["pose"])  # mesh frame -> the link's input frame
                solids = catalog.modules[m["header"]["ID"]].collision
                assert len(solids) == len(blocks)  # one solid per convex piece
                for block, solid in zip(blocks, solids):
                    pts = np.array([float(x) for x in block.replace(",", " ").split()]).reshape(-1, 3) * g["parameters"]["scale"]
                    assert _inside(solid, pts @ T[:3, :3].T + T[:3, 3]).all()
    assert list(catalog.notes) == ["7"] and "triangle inequality" in catalog.notes["7"][0]
    body = next(b for m in raw["modules"] if m["header"]["ID"] == "7" for b in m["bodies"])
    l5 = catalog.modules["7"].inertial
    assert l5.mass == body["mass"] and not l5.inertia.any()  # mass and CoM kept, the impossible inertia left out
    assert l5.com[2] == pytest.approx(body["r_com"][2], abs=1e-15)


def _inside(solid, p: np.ndarray, tol: float = 1e-12) -> np.ndarray:
    """Which points (n, 3) are inside a capsule, cylinder or box (up to ``tol`` m of rounding)."""
    if isinstance(solid, Box):
        local = (p - solid.pose[:3, 3]) @ solid.pose[:3, :3]
        return (np.abs(local) <= 0.5 * solid.size + tol).all(axis=1)
    if isinstance(solid, Capsule):
        return _segment_distance(p, solid.a, solid.b) <= solid.radius + tol
    axis = (solid.b - solid.a) / np.linalg.norm(solid.b - solid.a)
    t = (p - solid.a) @ axis
    radial = np.linalg.norm(p - solid.a - t[:, None] * axis, axis=1)
    length = np.linalg.norm(solid.b - solid.a)
    return (t >= -tol) & (t <= length + tol) & (radial <= solid.radius + tol)


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    t = np.zeros(len(p)) if not ab.any() else np.clip((p - a) @ ab / (ab @ ab), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * ab), axis=1)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(*[st.floats(-1.0, 1.0)] * 3), min_size=1, max_size=40), st.tuples(*[st.floats(0.01, 3.0)] * 3))
def test_the_bounding_capsule_holds_every_point_and_is_no_fatter_than_the_points(points, stretch) -> None:
    p = np.array(points) * np.array(stretch)
    a, b, r = bounding_capsule(p)
    assert max(_segment_distance(p, a, b)) <= r * (1 + 1e-9) + 1e-12
    assert r <= max(np.linalg.norm(p - p.mean(axis=0), axis=1).max(), 1e-9) * (1 + 1e-9) + 1e-12
    assert np.linalg.norm(b - a) <= 2 * np.linalg.norm(p - p.mean(axis=0), axis=1).max() + 1e-12


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(*[st.floats(-1.0, 1.0)] * 3), min_size=1, max_size=40), st.tuples(*[st.floats(0.01, 3.0)] * 3))
def test_the_bounding_primitive_holds_every_point_and_is_the_smallest_of_the_three(points, stretch) -> None:
    p = np.array(points) * np.array(stretch)
    kind, a, b, r = bounding_primitive(p)
    solid = Box(a, b) if kind == "box" else (Capsule if kind == "capsule" else Cylinder)(a, b, r)
    assert _inside(solid, p).all()
    ca, cb, cr = bounding_capsule(p)
    capsule = np.pi * cr**2 * np.linalg.norm(cb - ca) + 4 / 3 * np.pi * cr**3
    volume = float(np.prod(b)) if kind == "box" else (np.pi * r**2 * np.linalg.norm(b - a) + (4 / 3 * np.pi * r**3 if kind == "capsule" else 0.0))
    assert volume <= capsule * (1 + 1e-9) + 1e-24


def test_stl_files_binary_and_ascii_give_their_vertices(tmp_path: Path) -> None:
    tri = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 2.0, 0.5]])
    binary = tmp_path / "t.stl"
    binary.write_bytes(b"\0" * 80 + struct.pack("<I", 1) + struct.pack("<12fH", 0, 0, 1, *tri.ravel(), 0))
    ascii_ = tmp_path / "a.stl"
    ascii_.write_text("solid t\nfacet normal 0 0 1\nouter loop\n" + "".join(f"vertex {x} {y} {z}\n" for x, y, z in tri) + "endloop\nendfacet\nendsolid t\n")
    for path in (binary, ascii_):
        assert np.array_equal(mesh_vertices(path), tri)


@pytest.mark.parametrize("name,why", [
    ("/etc/hostname", "absolute"), ("../../outside.stl", "leads out"), ("missing.stl", "missing.stl"), ("empty.wrl", "no vertices"),
])
def test_a_mesh_that_cannot_be_read_has_no_primitive_and_says_why(tmp_path: Path, name: str, why: str) -> None:
    db = json.loads(IMPROV.read_text())
    link = next(m for m in db["modules"] if m["header"]["ID"] == "4")
    link["bodies"][0]["collision"][0]["parameters"]["file"] = name
    (tmp_path / "empty.wrl").write_text("#VRML V2.0 utf8\n")
    src = tmp_path / "db.json"
    src.write_text(json.dumps(db))
    catalog = load_cobra_catalog(src)
    assert catalog.modules["4"].collision == () and why in catalog.meshes["4"][0]


# ------------------------------------------------------------------------------------------------
# Connectors -> interface types and mating rules (timor's Connector.connects)


def test_mates_follow_type_size_and_gender() -> None:
    catalog = load_cobra_catalog(IMPROV)
    m = catalog.modules
    assert modules_mate(catalog.rules, m["1"], m["21"])  # base -> PowerBall (schunk size 1, m -> f)
    assert modules_mate(catalog.rules, m["21"], m["4"])
    assert not modules_mate(catalog.rules, m["12"], m["21"])  # nothing after an end link (eef)
    assert not modules_mate(catalog.rules, m["21"], m["1"])  # the base sits on the world's base connector only
    db = json.loads(IMPROV.read_text())
    for mod in db["modules"]:
        mod["bodies"][0]["connectors"] = [dict(c, size=[2]) if c["type"] == "schunk" and c["gender"] == "m" else c
                                          for c in mod["bodies"][0]["connectors"]]
    resized = catalog_from_cobra(parse_cobra(json.dumps(db), "sizes.json"))
    assert not modules_mate(resized.rules, resized.modules["4"], resized.modules["5"])  # size 2 out, size 1 in


def test_an_assembly_after_an_end_link_is_refused_at_the_json_catalog(tmp_path: Path) -> None:
    path = tmp_path / "arm.yaml"
    path.write_text(f"catalog: {IMPROV}\nsequence: ['1', '21', L3, '22']\n")
    with pytest.raises(RmmsInputError, match=r"sequence\[3\].*cannot follow"):
        load_assembly(path)


# ------------------------------------------------------------------------------------------------
# Bad files: one line naming the JSON key path


def _mutated(edit) -> str:
    db = json.loads(IMPROV.read_text())
    edit(db)
    return json.dumps(db)


def _pb(db: dict) -> dict:
    return next(m for m in db["modules"] if m["header"]["ID"] == "21")


MISTAKES = [
    (lambda db: _pb(db)["joints"][0]["limits"].update(positionLower=1e12), r"modules\[7\]\.joints\[0\]\.limits\.positionLower \(module '21'\)"),
    (lambda db: _pb(db)["joints"][0].update(type="ball"), r"joints\[0\]\.type.*revolute or prismatic"),
    (lambda db: _pb(db)["joints"][0].update(parent="nowhere"), r"joints\[0\]\.parent.*no body 'nowhere'"),
    (lambda db: _pb(db)["joints"][0].update(poseParent=[[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]), r"poseParent.*not a rigid"),
    (lambda db: _pb(db)["joints"][1]["limits"].update(positionLower=3.0), r"joints\[1\]\.limits.*below positionUpper"),
    (lambda db: _pb(db)["joints"][1]["limits"].update(peakTorque=-1), r"peakTorque"),
    (lambda db: _pb(db)["joints"][1]["limits"].update(acceleration=1e9), r"joints\[1\]\.limits\.acceleration.*1e\+08"),
    (lambda db: _pb(db)["joints"][1]["limits"].update(positionUpper=float("inf")), r"one side only"),
    (lambda db: _pb(db)["bodies"][0]["connectors"][0].update(gender="x"), r"bodies\[0\]\.connectors\[0\]\.gender"),
    (lambda db: _pb(db)["bodies"][0]["connectors"][0].update(ID="21_distal_connector"), r"connector ID '21_distal_connector' is used twice"),
    (lambda db: _pb(db)["bodies"][1]["connectors"].append(copy.deepcopy(_pb(db)["bodies"][0]["connectors"][0]) | {"ID": "third"}),
     r"this one has 3"),
    (lambda db: _pb(db)["bodies"][0].update(mass=-1), r"bodies\[0\]\.mass"),
    (lambda db: _pb(db)["bodies"][0].update(colour="red"), r"bodies\[0\]\.colour.*unknown key"),
    (lambda db: _pb(db)["bodies"][0]["collision"][0]["parameters"].update(r=0), r"collision\[0\]\.parameters\.r"),
    (lambda db: _pb(db)["bodies"][0]["collision"][0].update(type="cone"), r"collision\[0\]\.type"),
    (lambda db: _pb(db)["joints"].pop(), r"3 bodies and 1 joints"),
    (lambda db: db["modules"][3]["header"].update(ID="21"), r"module ID '21' is used twice"),
    (lambda db: db["modules"].clear(), r"no modules"),
    (lambda db: db.update(ignore_collisions="never"), r"ignore_collisions"),
]


@pytest.mark.parametrize("edit,message", MISTAKES, ids=range(len(MISTAKES)))
def test_a_mistake_is_one_line_naming_its_key_path(edit, message: str) -> None:
    with pytest.raises(RmmsInputError) as info:
        catalog_from_cobra(parse_cobra(_mutated(edit), "db.json"))
    text = str(info.value)
    assert text.startswith("db.json: ") and "\n" not in text
    assert re.search(message, text), text


@pytest.mark.parametrize("text,message", [
    ('{"modules": [}', r"line 1, column 14: invalid JSON"),
    ('{"modules": [], "modules": []}', r"duplicate key 'modules'"),
    ('{"modules": [{"header": {"ID": "a"}, "bodies": [{"ID": "b", "mass": NaN}]}]}', r"NaN"),
    ("[" * 5000 + "]" * 5000, r"nested"),
    ("[1, 2]", r"not a CoBRA module file"),
])
def test_bad_json_is_one_line(text: str, message: str) -> None:
    with pytest.raises(RmmsInputError, match=message) as info:
        parse_cobra(text, "db.json")
    assert "\n" not in str(info.value)


# ------------------------------------------------------------------------------------------------
# Random CoBRA files: chains of bodies and joints, some joints written from the child, vs the oracle walk


def _pose(draw: st.DrawFn) -> list[list[float]]:
    q = np.array(draw(st.tuples(*[st.floats(-1.0, 1.0)] * 4)))
    q = q / np.linalg.norm(q) if np.linalg.norm(q) > 1e-3 else np.array([1.0, 0.0, 0.0, 0.0])
    w, x, y, z = q
    T = np.eye(4)
    T[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                 [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                 [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    T[:3, 3] = draw(st.tuples(*[st.floats(-0.3, 0.3)] * 3))
    return T.tolist()


_POSES = st.composite(_pose)()


@st.composite
def _random_module(draw: st.DrawFn, mid: str) -> dict:
    n_joints = draw(st.integers(0, 3))
    bodies = [{"ID": f"{mid}_b{k}", "mass": 1.0, "r_com": [0.0, 0.0, 0.01 * k], "inertia": [[0.01, 0, 0], [0, 0.01, 0], [0, 0, 0.01]],
               "connectors": []} for k in range(n_joints + 1)]
    bodies[0]["connectors"].append({"ID": f"{mid}_in", "pose": _pose(draw), "gender": "f", "type": "t", "size": [1]})
    bodies[-1]["connectors"].append({"ID": f"{mid}_out", "pose": _pose(draw), "gender": "m", "type": "t", "size": [1]})
    joints = []
    for k in range(n_joints):
        a, b = bodies[k]["ID"], bodies[k + 1]["ID"]
        backwards = draw(st.booleans())  # written from the far body: the walk meets it from its child
        kind = draw(st.sampled_from(["revolute", "prismatic"]))
        joints.append({"ID": f"{mid}_j{k}", "parent": b if backwards else a, "child": a if backwards else b, "type": kind,
                       "poseParent": _pose(draw), "poseChild": _pose(draw),
                       "limits": {"positionLower": -2.5 if kind == "revolute" else -0.2, "positionUpper": 2.5 if kind == "revolute" else 0.2}})
    draw(st.randoms()).shuffle(bodies)  # body order in the file means nothing
    return {"header": {"ID": mid, "name": f"module {mid}"}, "bodies": bodies, "joints": joints}


@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_random_cobra_files_have_the_fk_of_the_oracle_walk_and_read_back_from_yaml(data: st.DataObject, tmp_path_factory) -> None:
    base = {"header": {"ID": "base"}, "bodies": [{"ID": "base", "connectors": [
        {"ID": "world", "pose": RX.tolist(), "gender": "f", "type": "base", "size": []},
        {"ID": "flange", "pose": data.draw(_POSES), "gender": "m", "type": "t", "size": [1]}]}],
        "joints": []}
    modules = [data.draw(_random_module(f"m{k}")) for k in range(data.draw(st.integers(1, 3)))]
    db = {"modules": [base, *modules]}
    catalog = catalog_from_cobra(parse_cobra(json.dumps(db), "random.json"))
    sequence = ["base", *data.draw(st.lists(st.sampled_from([m["header"]["ID"] for m in modules]), min_size=1, max_size=4))]
    assembly = _assembly(catalog, sequence)
    chain = assembly.chain()
    if chain.n_joints == 0:
        return
    q = np.array(data.draw(st.lists(st.floats(-0.19, 0.19), min_size=chain.n_joints, max_size=chain.n_joints)))
    assert np.abs(modular_fk(chain, q) - timor_chain_fk(db, sequence, q)).max() < 1e-12
    out = tmp_path_factory.mktemp("yaml") / "random.yaml"
    out.write_text(catalog_yaml(catalog))
    back = read_catalog(out)
    assert np.abs(modular_fk(_assembly(back, sequence).chain(), q) - modular_fk(chain, q)).max() < 1e-12


# ------------------------------------------------------------------------------------------------
# Self-collision: the imported primitives against timor-python's verdicts (captured, timor_fk.json)


@pytest.mark.slow
@pytest.mark.parametrize("case", CAPTURED["self_collision"], ids=lambda c: "-".join(c["modules"]))
def test_self_collision_brackets_timors_verdicts(case: dict) -> None:
    """Without the meshes rmms's geometry is a part of timor's: every self-collision it finds, timor finds. With the
    meshes' bounding solids it holds timor's: every self-collision timor finds, rmms finds (no floor in either)."""
    from rmms_cli.collision.checks import arm_bodies, arm_collides

    timor = np.array(case["collides"])
    q = np.array(case["q"])
    for folder, subset in ((None, True), (DATA, False)):
        catalog = catalog_from_cobra(parse_cobra(IMPROV.read_text(), str(IMPROV)), folder)
        rmms = arm_collides(arm_bodies(_assembly(catalog, case["modules"]), floor=None), q)
        if subset:
            assert not (rmms & ~timor).any()
        else:
            assert not (timor & ~rmms).any()
