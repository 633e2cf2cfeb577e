"""HEBI's mating rule (issue 22): what ``modules_db/hebi.yaml`` declares is what HEBI's own library builds.

The oracle is libhebi (hebi-py's ``robot_model.import_from_hrdf``), fed HRDF written here from the
element names alone, independent of rmms's HRDF writer. The pair test shows the catalog's ``mates``
accept exactly the ordered pairs of elements libhebi accepts; the property tests show that every
sequence rmms accepts from the catalog (random walks over the mate rule) is written by ``rmms hrdf``
and loaded by libhebi with the same FK, and that a sequence with one non-mating pair is refused by both.
The tests that need libhebi are skipped, with the reason, where hebi-py is not installed.
"""

from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from rmms_cli.errors import RmmsInputError
from rmms_cli.formats.hrdf import load_hrdf_assembly
from rmms_cli.formats.load import load_assembly
from rmms_cli.formats.yaml_schema import read_catalog
from rmms_cli.modular.assembly import JointModule, ParametricModule, modular_fk
from rmms_cli.modular.interfaces import interfaces_of, mate_matrix
from tests.conftest import REPO, run_cli

try:
    from hebi import robot_model as _hebi_rm
except Exception:  # noqa: BLE001 - any failure means no oracle  # pragma: no cover - depends on the machine
    _hebi_rm = None

needs_hebi = pytest.mark.skipif(_hebi_rm is None, reason="hebi-py (HEBI's proprietary library, an optional oracle) is not installed")

HEBI = REPO / "modules_db" / "hebi.yaml"
CATALOG = read_catalog(HEBI)
NAMES = list(CATALOG.modules)
MATES = mate_matrix(CATALOG.rules, [CATALOG.modules[n] for n in NAMES])
PI = math.pi

_LINK_ENDS = {"": ("RightAngle", "RightAngle"), "_to_inline": ("RightAngle", "Inline"),
              "_from_inline": ("Inline", "RightAngle"), "_inline": ("Inline", "Inline")}
_GRIPPERS = {"X5Parallel", "R8Parallel", "Custom"}


def _element(name: str) -> str:
    """The HRDF element of a catalog module, from its name alone (HEBI's HRDF format), with a 0.3 m tube."""
    if "_link" in name:
        kind, _, suffix = name.partition("_link")
        i, o = _LINK_ENDS[suffix]
        return f'<link type="{kind}" extension="0.3" twist="0" input="{i}" output="{o}"/>'
    if name in _GRIPPERS:
        return f'<end-effector type="{name}"/>'
    if "Light" in name or "Heavy" in name:
        return f'<bracket type="{name}"/>'
    return f'<actuator type="{name}"/>'


def _hebi_loads(names: list[str]) -> bool:
    """Whether libhebi builds a robot model of these elements, base first."""
    assert _hebi_rm is not None
    body = "\n".join(_element(n) for n in names)
    fd, path = tempfile.mkstemp(suffix=".hrdf")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(f'<?xml version="1.0" encoding="UTF-8"?>\n<robot version="1.6.0">\n{body}\n</robot>\n')
        try:
            _hebi_rm.import_from_hrdf(path)
        except RuntimeError:  # "Failed to import HRDF file ...: Unable to add actuator at position 1 ..."
            return False
        return True
    finally:
        os.unlink(path)


def test_the_catalog_covers_every_hebi_element_with_an_interface():
    assert len(NAMES) == 56
    for name, module in CATALOG.modules.items():
        face = interfaces_of(module)
        assert face.output is not None or face.end, name  # every module says what its output takes
        assert face.input is not None or name == "Custom", name  # Custom fits any output, as in HEBI


def test_the_rule_refuses_what_cannot_be_bolted():
    """An actuator on an actuator, a bracket on a bracket, a family on another, anything after a gripper."""
    ix = {n: k for k, n in enumerate(NAMES)}
    actuators = [n for n in NAMES if isinstance(CATALOG.modules[n], JointModule)]
    assert len(actuators) == 21
    assert not any(MATES[ix[a], ix[b]] for a in actuators for b in actuators)
    assert not MATES[ix["X5LightLeft"], ix["X5LightRight"]] and not MATES[ix["X5_link"], ix["X5_link"]]
    assert not MATES[ix["X5-9"], ix["R8LightLeft"]] and not MATES[ix["R8_link"], ix["X5-9"]]
    assert not MATES[[ix[g] for g in _GRIPPERS]].any()
    assert MATES[ix["R25-40"], ix["R25-R8_link"]] and MATES[ix["R25-R8_link"], ix["T8-16"]]  # the adapter
    assert MATES[ix["X5-9"], ix["X5Parallel"]] and not MATES[ix["R8-9"], ix["X5Parallel"]]


@needs_hebi
def test_hebi_library_accepts_exactly_the_pairs_the_rule_accepts():
    """All 56 x 56 ordered pairs: libhebi builds [a, b] if and only if the catalog's mates accept b after a."""
    disagree = [(a, b, bool(MATES[i, j])) for i, a in enumerate(NAMES) for j, b in enumerate(NAMES)
                if _hebi_loads([a, b]) != bool(MATES[i, j])]
    assert disagree == []
    assert all(_hebi_loads([n]) for n in NAMES)  # and any element may start a kit
    assert MATES.sum() > 300  # the rule is not trivially empty (so the agreement is about something)


# ------------------------------------------------------------------------------------------------
# Random sequences built from the mate rule


@st.composite
def mating_sequences(draw, max_modules: int = 10) -> list[str]:
    """A random walk over the catalog's mate rule: each module one the previous one's output takes."""
    k = draw(st.integers(0, len(NAMES) - 1))
    seq = [k]
    for _ in range(draw(st.integers(0, max_modules - 1))):
        nxt = np.flatnonzero(MATES[seq[-1]])
        if nxt.size == 0:  # a gripper: nothing follows
            break
        seq.append(int(nxt[draw(st.integers(0, nxt.size - 1))]))
    names = [NAMES[k] for k in seq]
    assume(any(isinstance(CATALOG.modules[n], JointModule) for n in names))  # an arm has a joint
    return names


def _stage(draw, name: str) -> str:
    """The assembly file's stage of ``name``, with random parameters for a parametric module (m, deg)."""
    if not isinstance(CATALOG.modules[name], ParametricModule):
        return f"  - {name}\n"
    if name == "Custom":
        x, y, z = (draw(st.floats(-0.2, 0.2)) for _ in range(3))
        r, p, w = (draw(st.floats(-180, 180)) for _ in range(3))
        params = f"x: {x!r}, y: {y!r}, z: {z!r}, roll: {r!r}, pitch: {p!r}, yaw: {w!r}"
    else:
        params = f"extension: {draw(st.floats(0.0, 0.6))!r}, twist: {draw(st.floats(-180, 180))!r}"
    return f"  - {{module: {name}, params: {{{params}}}}}\n"


def _write_assembly(path: Path, data, names: list[str]) -> Path:
    path.write_text(f"catalog: {HEBI}\nunits: {{length: m, angle: deg}}\nsequence:\n"
                    + "".join(_stage(data.draw, n) for n in names), encoding="utf-8")
    return path


_SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.filter_too_much])


@_SETTINGS
@given(names=mating_sequences(), data=st.data())
def test_every_accepted_sequence_is_written_by_rmms_hrdf(tmp_path, names, data):
    """rmms accepts the sequence, ``rmms hrdf`` writes it, and rmms reads the kit back with the same FK."""
    asm = _write_assembly(tmp_path / "a.yaml", data, names)
    chain = load_assembly(asm).chain()
    out = tmp_path / "a.hrdf"
    r = run_cli("hrdf", asm, "-o", out)
    assert r.exit_code == 0, (names, r)
    back = load_hrdf_assembly(out).chain()
    Q = np.random.default_rng(0).uniform(-PI, PI, (5, chain.n_joints))
    assert np.abs(modular_fk(back, Q) - modular_fk(chain, Q)).max() < 1e-12


@needs_hebi
@_SETTINGS
@given(names=mating_sequences(), data=st.data())
def test_every_accepted_sequence_loads_in_hebis_library(tmp_path, names, data):
    """The ``rmms hrdf`` file of any sequence rmms accepts is built by libhebi: same joints, same FK (1e-6, float32)."""
    assert _hebi_rm is not None
    asm = _write_assembly(tmp_path / "a.yaml", data, names)
    chain = load_assembly(asm).chain()
    out = tmp_path / "a.hrdf"
    assert run_cli("hrdf", asm, "-o", out).exit_code == 0
    model = _hebi_rm.import_from_hrdf(str(out))
    assert model.dof_count == chain.n_joints
    for q in np.random.default_rng(1).uniform(-PI, PI, (3, chain.n_joints)):
        assert np.abs(modular_fk(chain, q) - np.asarray(model.get_end_effector(q))).max() < 1e-6


@needs_hebi
@_SETTINGS
@given(head=mating_sequences(max_modules=5), tail=mating_sequences(max_modules=5), data=st.data())
def test_a_sequence_with_one_bad_pair_is_refused_by_rmms_and_by_hebi(tmp_path, head, tail, data):
    """Two mating sequences joined where they do not mate: rmms names that pair, and libhebi refuses the kit too."""
    i, j = NAMES.index(head[-1]), NAMES.index(tail[0])
    assume(not MATES[i, j])
    names = head + tail
    asm = _write_assembly(tmp_path / "a.yaml", data, names)
    with pytest.raises(RmmsInputError) as info:
        load_assembly(asm)
    n = len(head)
    assert f"module {n + 1} ({tail[0]}, " in info.value.message and f"cannot follow module {n} ({head[-1]}, " in info.value.message
    assert not _hebi_loads(names)
