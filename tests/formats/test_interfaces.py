"""Catalog interfaces (issue 22): a module's ``interfaces: {in, out}``, a catalog's ``mates``, and the assemblies they refuse.

The rule is :mod:`rmms_cli.modular.interfaces` (its own tests: ``tests/modular``); here, what a user
writes: the keys, their errors (each naming the key path), the paper's catalogs staying valid (any to
any), and an assembly file whose neighbours do not mate giving exit 2 with both stages and both types.
HEBI's rule against HEBI's own library: ``test_interfaces_hebi.py``.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys

import pytest

from rmms_cli.errors import RmmsInputError
from rmms_cli.formats.load import load_assembly
from rmms_cli.formats.yaml_schema import load_catalog, read_catalog
from rmms_cli.modular.interfaces import ANY_TO_ANY, Interfaces, mate_matrix
from tests.conftest import CATALOG, CONFIGS, REPO, assembly_files, run_cli

HEBI = REPO / "modules_db" / "hebi.yaml"
JOINT = "{kind: joint, joint: revolute, Jo: I, Ju: I"


def _rmms(*args: object) -> subprocess.CompletedProcess[str]:
    """``python -m rmms_cli ARGS`` as a user runs it (a separate process: its exit status and stderr)."""
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    return subprocess.run([sys.executable, "-m", "rmms_cli", *map(str, args)], capture_output=True, text=True,
                          timeout=300, env=env, check=False)


def _error_lines(stderr: str) -> list[str]:
    """The lines of stderr that are rmms's (hebi-py's import may print a notice of its own)."""
    return [line for line in stderr.splitlines() if "pynput" not in line]


# ------------------------------------------------------------------------------------------------
# The paper's catalogs declare no rule: any to any


@pytest.mark.parametrize("path", [CATALOG], ids=lambda p: p.name)
def test_the_papers_catalog_mates_any_to_any(path):
    cat = read_catalog(path)
    assert cat.rules == ANY_TO_ANY and not cat.rules.declared
    assert all(m.interfaces is None for m in cat.modules.values())
    assert mate_matrix(cat.rules, list(cat.modules.values())).all()  # every module may follow every module
    assert list(load_catalog(path)) == list(cat.modules)


@pytest.mark.parametrize("config", assembly_files(CONFIGS), ids=lambda p: p.name)
def test_every_shipped_assembly_still_loads(config):
    assert load_assembly(config).chain().n_joints >= 1


def test_a_catalog_without_mates_mates_typed_modules_with_anything(tmp_path):
    """Types without a rule are documentation: any to any, only an end effector ends the arm."""
    cat = tmp_path / "c.yaml"
    cat.write_text(f"modules:\n  a: {JOINT}, interfaces: {{in: P, out: Q}}}}\n  b: {JOINT}, interfaces: {{in: R, out: S}}}}\n"
                   "  tip: {kind: link, L: 'Trans(0, 0, 0.1)', interfaces: {out: none}}\n")
    asm = tmp_path / "a.yaml"
    asm.write_text("catalog: c.yaml\nsequence: [a, a, b, a, tip]\n")
    assert load_assembly(asm).chain().n_joints == 4
    asm.write_text("catalog: c.yaml\nsequence: [a, tip, b]\n")
    with pytest.raises(RmmsInputError, match=re.escape("module 3 (b, input R) cannot follow module 2 (tip, no output)")):
        load_assembly(asm)


def test_interfaces_are_read_as_declared():
    cat = read_catalog(HEBI)
    assert cat.modules["X5-9"].interfaces == Interfaces(input="X-AH-A", output="X-AO-A")
    assert cat.modules["X5Parallel"].interfaces == Interfaces(input="X-AO-B", end=True)
    assert cat.modules["Custom"].interfaces == Interfaces(end=True)  # untyped input: it fits any output
    link = cat.modules["R25-R8_link"]
    assert link.interfaces == Interfaces(input="R25-AO-B", output="R8-AH-B")
    assert link.instantiate({"extension": 0.1}).interfaces == link.interfaces  # an instance keeps them
    assert cat.rules.mates == {"X-AO-A": {"X-AO-B"}, "X-AH-B": {"X-AH-A"}, "R8-AO-A": {"R8-AO-B"},
                               "R8-AH-B": {"R8-AH-A"}, "R25-AO-A": {"R25-AO-B"}, "R25-AH-B": {"R25-AH-A"}}


def test_the_two_hebi_catalogs_are_the_same_file():
    assert HEBI.read_bytes() == (REPO / "src" / "rmms_cli" / "catalogs" / "hebi.yaml").read_bytes()


# ------------------------------------------------------------------------------------------------
# An assembly whose neighbours do not mate: exit 2, both stages and both types


def test_cli_refuses_an_actuator_on_an_actuator_with_both_stages_and_types(tmp_path):
    asm = tmp_path / "bad.yaml"
    asm.write_text(f"catalog: {HEBI}\nsequence:\n  - X5-9\n  - X5LightLeft\n  - X5-4\n  - X8-16\n  - X5Parallel\n")
    p = _rmms("dh", asm)
    assert p.returncode == 2, p
    assert p.stdout == ""
    lines = _error_lines(p.stderr)
    assert len(lines) == 1, p.stderr  # one line, no traceback
    assert lines[0] == (f"Error: {asm}: sequence[3] (module 4, line 6): module 4 (X8-16, input X-AH-A) cannot follow "
                        "module 3 (X5-4, output X-AO-A): the catalog's mates do not list input X-AH-A for output X-AO-A")


def test_cli_refuses_a_module_after_a_gripper(tmp_path):
    asm = tmp_path / "bad.yaml"
    asm.write_text(f"catalog: {HEBI}\nsequence: [R8-9, R8Parallel, R8-3]\n")
    p = _rmms("dh", asm)
    assert p.returncode == 2, p
    (line,) = _error_lines(p.stderr)
    assert "module 3 (R8-3, input R8-AH-A) cannot follow module 2 (R8Parallel, no output)" in line
    assert "R8Parallel has no output connector (out: none)" in line


@pytest.mark.parametrize(("sequence", "stages"), [
    ("[X5LightLeft, X5LightRight, X5-1]", "module 2 (X5LightRight, input X-AO-B) cannot follow module 1 (X5LightLeft, output X-AH-B)"),
    ("[R8-3, X5_link, X5-1]", "module 2 (X5_link, input X-AO-B) cannot follow module 1 (R8-3, output R8-AO-A)"),
    ("[R25-8, R25-R8_link, R25-8]", "module 3 (R25-8, input R25-AH-A) cannot follow module 2 (R25-R8_link, output R8-AH-B)"),
    ("[X5-1, {module: X5_link, params: {extension: 0.2}}, T5-4]", "module 3 (T5-4, input R8-AH-A) cannot follow module 2 (X5_link, output X-AH-B)"),
])
def test_every_command_that_reads_the_assembly_refuses_it(tmp_path, sequence, stages):
    asm = tmp_path / "bad.yaml"
    asm.write_text(f"catalog: {HEBI}\nsequence: {sequence}\n")
    for command in (("dh",), ("fk", "--q", "0 0"), ("hrdf", "-o", tmp_path / "x.hrdf"), ("urdf", "-o", tmp_path / "x.urdf")):
        r = run_cli(command[0], asm, *command[1:])
        assert r.exit_code == 2, (command, r)
        assert stages in r.stderr, (command, r)
        assert len(r.stderr.strip().splitlines()) == 1, r
    assert not (tmp_path / "x.hrdf").exists() and not (tmp_path / "x.urdf").exists()


def test_inline_modules_obey_the_catalogs_rule(tmp_path):
    asm = tmp_path / "a.yaml"
    asm.write_text(f"catalog: {HEBI}\nmodules:\n  mine: {{kind: link, L: 'Trans(0, 0, 0.1)', interfaces: {{in: X-AO-B, out: X-AH-B}}}}\n"
                   "sequence: [X5-1, mine, X5-9]\n")
    assert load_assembly(asm).chain().n_joints == 2
    asm.write_text(f"catalog: {HEBI}\nmodules:\n  mine: {{kind: link, L: I, interfaces: {{in: X-A0-B}}}}\nsequence: [X5-1, mine]\n")
    with pytest.raises(RmmsInputError, match=re.escape("modules.mine.interfaces.in (line 3): input type 'X-A0-B' is not listed "
                                                       "for any output in the catalog's mates (did you mean 'X-AO-B'?)")):
        load_assembly(asm)


# ------------------------------------------------------------------------------------------------
# Mistakes in the keys: one line naming the key path


_BAD_CATALOGS = [
    ("mates: [A, B]", "", r"mates \(line 1\): expected a mapping of output types to lists of input types, got list \['A', 'B'\]"),
    ("mates: {A: B}", "", r"mates\.A \(line 1\): expected the list of input types that output A mates with \(\[\] for none\), got str 'B'"),
    ("mates: {A: [B, B]}", "", r"mates\.A\[1\] \(line 1\): input type 'B' is listed twice"),
    ("mates: {A: [B, 7]}", "", r"mates\.A\[1\] \(line 1\): expected an interface type \(a string\), got int 7"),
    ("mates: {7: [B]}", "", r"mates\.7 \(line 1\): expected an interface type \(a string\), got int 7"),
    ("mates: {None: [B]}", "", r"mates\.None \(line 1\): 'None' is not an interface type here \('out: none' declares a module with no output\)"),
    ("mates: {A: ['B ']}", "", r"mates\.A\[0\] \(line 1\): an interface type is printable text without surrounding spaces, got 'B '"),
    ("mates: {A: [\"B\\u202e\"]}", "", r"mates\.A\[0\] \(line 1\): an interface type is printable text .*got 'B\\u202e'"),
    (f"mates: {{{'A' * 65}: [B]}}", "", r"mates\.A+ \(line 1\): an interface type has at most 64 characters, got 65"),
    ("mates: {A: [B]}", ", interfaces: {in: B, out: AA}",
     r"modules\.j\.interfaces\.out \(line 3\): output type 'AA' is not a key of the catalog's mates \(did you mean 'A'\?\); known: A"),
    ("mates: {A: [B]}", ", interfaces: {in: C, out: A}",
     r"modules\.j\.interfaces\.in \(line 3\): input type 'C' is not listed for any output in the catalog's mates; known: B"),
    ("", ", interfaces: {in: none}", r"modules\.j\.interfaces\.in \(line 3\): 'none' is not an interface type here \('out: none' declares a module with no output\)"),
    ("", ", interfaces: {input: B}", r"modules\.j\.interfaces\.input \(line 3\): unknown key 'input'; allowed: in, out"),
    ("", ", interfaces: {in: 3}", r"modules\.j\.interfaces\.in \(line 3\): expected an interface type \(a string\), got int 3"),
    ("", ", interfaces: [A, B]", r"modules\.j\.interfaces \(line 3\): expected a mapping \(the types of the two connectors, .*\), got list \['A', 'B'\]"),
    ("", ", interfaces: {in: '', out: A}", r"modules\.j\.interfaces\.in \(line 3\): expected an interface type \(a string\), got str ''"),
]


@pytest.mark.parametrize(("mates", "module", "message"), _BAD_CATALOGS)
def test_key_mistakes_name_the_key_path(tmp_path, mates, module, message):
    cat = tmp_path / "c.yaml"
    cat.write_text(f"{mates}\nmodules:\n  j: {JOINT}{module}}}\n")
    with pytest.raises(RmmsInputError) as info:
        read_catalog(cat)
    assert re.fullmatch(message, str(info.value).removeprefix(f"{cat}: ")), str(info.value)
    asm = tmp_path / "a.yaml"
    asm.write_text("catalog: c.yaml\nsequence: [j]\n")
    r = run_cli("dh", asm)  # through the command: exit 2, the same one line
    assert r.exit_code == 2, r
    assert r.stderr.strip() == f"Error: {info.value}", r


def test_the_number_of_types_is_bounded(tmp_path):
    cat = tmp_path / "c.yaml"
    many = ", ".join(f"T{k}" for k in range(1001))
    cat.write_text(f"mates: {{A: [{many}]}}\nmodules:\n  j: {JOINT}}}\n")
    with pytest.raises(RmmsInputError, match=r"mates\.A \(line 1\): 1001 input types is more than the limit of 1000"):
        read_catalog(cat)
    cat.write_text("mates:\n" + "".join(f"  T{k}: []\n" for k in range(1001)) + f"modules:\n  j: {JOINT}}}\n")
    with pytest.raises(RmmsInputError, match=r"mates \(line 1\): 1001 output types is more than the limit of 1000"):
        read_catalog(cat)


def test_an_output_that_mates_with_nothing_is_allowed(tmp_path):
    """``A: []`` declares a type that takes no input (a closed end), written out rather than misspelt."""
    cat = tmp_path / "c.yaml"
    cat.write_text(f"mates: {{A: [], B: [C]}}\nmodules:\n  j: {JOINT}, interfaces: {{in: C, out: A}}}}\n"
                   f"  k: {JOINT}, interfaces: {{in: C, out: B}}}}\n")
    asm = tmp_path / "a.yaml"
    asm.write_text("catalog: c.yaml\nsequence: [k, k, j]\n")
    assert load_assembly(asm).chain().n_joints == 3
    asm.write_text("catalog: c.yaml\nsequence: [j, k]\n")
    with pytest.raises(RmmsInputError, match=re.escape("module 2 (k, input C) cannot follow module 1 (j, output A)")):
        load_assembly(asm)



def test_module_names_in_a_mismatch_are_escaped(tmp_path):
    """A module name with a terminal escape is shown escaped, never sent to the terminal."""
    cat = tmp_path / "c.yaml"
    cat.write_text(f'mates: {{A: [B]}}\nmodules:\n  "j\\e[31m": {JOINT}, interfaces: {{in: B, out: A}}}}\n'
                   f"  k: {JOINT}, interfaces: {{in: B, out: A}}}}\n  tip: {{kind: link, L: I, interfaces: {{in: B, out: none}}}}\n")
    asm = tmp_path / "a.yaml"
    asm.write_text('catalog: c.yaml\nsequence: ["j\\e[31m", tip, k]\n')
    r = run_cli("dh", asm)
    assert r.exit_code == 2, r
    assert "\x1b" not in r.stderr and "module 3 (k, input B) cannot follow module 2 (tip, no output)" in r.stderr, r
    asm.write_text('catalog: c.yaml\nsequence: [k, tip, "j\\e[31m"]\n')
    r = run_cli("dh", asm)
    assert r.exit_code == 2 and "\x1b" not in r.stderr and "module 3 (j\\x1b[31m, input B)" in r.stderr, r
