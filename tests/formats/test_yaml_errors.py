"""Bad input gives exit status 2 and one line naming the file, the key path and what was expected.

Issue 2 (bad catalog and assembly files) and issue 5 (bad input of every kind,
size limits, option values). Every test asserts the exit status AND the text.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from rmms_cli.errors import RmmsInputError
from rmms_cli.formats import yaml_schema as loader
from rmms_cli.formats.load import load_assembly
from tests.conftest import CATALOG, CONFIGS, DATA, run_cli

BAD = DATA / "bad"
ARM6 = CONFIGS / "rmms_6dof.yaml"
TARGET = "0.3 0.1 0.5 0 90 0"

# (file in tests/data/bad, regex of the message after "Error: <file>: ")
BAD_FILES = [
    # bad YAML syntax
    ("syntax.yaml", r"line 5, column 1: invalid YAML: a flow collection '\[' is not closed: expected ',' or '\]'"),
    ("tabs.yaml", r"line 5, column 1: invalid YAML: found character '\\t' that cannot start any token \(indent with spaces.*"),
    ("multiple_documents.yaml", r"line 4, column 1: invalid YAML: several documents in one file \('---'\); expected one"),
    ("python_tag.yaml", r"line 1, column 7: invalid YAML: the tag '!!python/object/apply:os.system' is refused \(rmms files use no YAML tags; nothing is constructed from them\)"),
    ("duplicate_key.yaml", r"line 4: duplicate key 'sequence'"),
    ("recursive_alias.yaml", r"line 5: recursive alias \(a node that contains itself\)"),
    ("alias_bomb.yaml", rf"line \d+: the YAML document expands to more than {loader.MAX_YAML_NODES} nodes \(an alias bomb.*"),
    ("top_level_list.yaml", r"not a YAML assembly: expected a mapping with 'sequence', got a list of 2 items"),
    ("empty_file.yaml", r"the file is empty: expected an assembly \(a mapping with 'sequence'\)"),
    # unknown module / key / unit
    ("unknown_module.yaml", r"sequence\[2\]\.module \(module 3, line 6\): unknown module 'pivot_z' \(did you mean 'pivot_c'\?\)"),
    ("unknown_key.yaml", r"sequense \(line 3\): unknown key 'sequense' \(did you mean 'sequence'\?\); allowed: base, catalog, .*"),
    ("unknown_module_key.yaml", r"modules\.j\.limit \(line 3\): unknown key 'limit' \(did you mean 'limits'\?\); allowed: Jo, Ju, .*"),
    ("bad_kind.yaml", r"modules\.j\.kind \(line 3\): expected 'link' or 'joint', got str 'jiont' \(did you mean 'joint'\?\)"),
    ("bad_joint_type.yaml", r"modules\.j\.joint \(line 3\): expected 'revolute' or 'prismatic', got str 'rotary'"),
    ("unknown_unit.yaml", r"units\.length \(line 2\): unknown length unit 'inch'; expected one of m, cm, mm"),
    ("unknown_angle_unit.yaml", r"units\.angle \(line 2\): unknown angle unit 'degree' \(did you mean 'deg'\?\); expected one of deg, rad"),
    # missing fields
    ("missing_field.yaml", r"modules\.elbow\.Ju \(line 3\): missing required field \(joint origin -> upper connector\)"),
    ("missing_sequence.yaml", r"sequence: missing required field \(the list of modules from base to tool\)"),
    ("prismatic_no_limits.yaml", r"modules\.s\.limits \(line \d+\): missing required field \(a prismatic joint needs \[lower, upper\] limits.*"),
    # wrong types
    ("wrong_type_sigma.yaml", r"sequence\[3\]\.sigma \(module 4, line 7\): expected a number, got str 'ninety'"),
    ("wrong_type_limits.yaml", r"modules\.j\.limits \(line 3\): expected \[lower, upper\], got str '-90\.\.90'"),
    ("wrong_type_sequence.yaml", r"sequence \(line 3\): expected a list of modules, got str 'roll_base'"),
    ("bad_transform_type.yaml", r"base \(line 3\): a transform must be a string like 'Trans\(0,0,0\.1\) Rot\(x,90\)', or a mapping .*; got int 42"),
    # transforms that do not parse / are not rigid
    ("bad_transform.yaml", r"modules\.j\.Jo \(line 6\): cannot parse transform 'Trans\(0, 0, 0\.05\) Rot\(w, 90\)' at character 19 \('Rot\(w, 90\)'\): expected Trans\(x,y,z\), Rot\(x\|y\|z,angle\) or I"),
    ("not_rigid_scale.yaml", r"modules\.j\.Jo \(line 6\): matrix is not a rigid transform: rotation block is not orthonormal \(\|R\^T R - I\| = 3 > 1e-06\).*"),
    ("not_rigid_reflection.yaml", r"tool \(line 3\): matrix is not a rigid transform: rotation block has determinant -1, expected \+1 \(a reflection is not a rigid motion\)"),
    ("not_rigid_last_row.yaml", r"base \(line 3\): matrix is not a rigid transform: last row must be \[0, 0, 0, 1\], got \[0\.0, 0\.0, 1\.0, 1\.0\]"),
    # zero or near-zero joint axis: the axis is z of Jo, which must be a unit vector
    ("zero_axis.yaml", r"modules\.j\.Jo \(line 7\): matrix is not a rigid transform: .*its z axis \(column 3\) has length 0, expected a unit vector \(the z axis of Jo is the joint axis\)"),
    ("near_zero_axis.yaml", r"modules\.j\.Jo \(line 7\): matrix is not a rigid transform: .*its z axis \(column 3\) has length 0\.001, expected a unit vector \(the z axis of Jo is the joint axis\)"),
    # non-finite and huge numbers
    ("nan_sigma.yaml", r"sequence\[0\]\.sigma \(module 1, line 4\): expected a finite number of magnitude at most 1e\+09, got float nan"),
    ("inf_transform.yaml", r"tool \(line 3\): xyz value 3 must be a finite number of magnitude at most 1e\+09, got inf"),
    ("inf_in_string.yaml", r"tool \(line 3\): a Trans\(\) component must be a finite number of magnitude at most 1e\+09, got inf"),
    ("huge_number.yaml", r"sequence\[0\]\.sigma \(module 1, line 4\): expected a finite number of magnitude at most 1e\+09, got float 1e\+300"),
    ("huge_integer.yaml", r"sequence\[0\]\.sigma \(module 1, line 4\): expected a finite number of magnitude at most 1e\+09, got int 1000000000.*\.\.\."),
    # limits, catalog, sequence
    ("inverted_limits.yaml", r"modules\.j\.limits \(line 3\): lower limit must be below the upper limit, got \[90, -90\]"),
    ("missing_catalog.yaml", r"catalog \(line 2\): catalog file not found: .*no_such_catalog\.yaml \(a relative path is resolved from the directory of the assembly file, .*tests/data/bad\)"),
    ("empty_sequence.yaml", r"sequence \(line 3\): the sequence is empty: list at least one joint module"),
    ("no_joints.yaml", r"sequence \(line 3\): the assembly has no joint modules: an arm needs at least one joint"),
]


def _one_error_line(result) -> str:
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result
    assert result.stdout == "", result
    return lines[0]


def _assert_error(result, source: str | Path, pattern: str) -> None:
    assert result.exit_code == 2, result
    line = _one_error_line(result)
    expected = rf"Error: {re.escape(str(source))}: {pattern}"
    assert re.fullmatch(expected, line), f"\n{line}\ndoes not match\n{expected}"


@pytest.mark.parametrize("name, pattern", BAD_FILES, ids=[n for n, _ in BAD_FILES])
def test_bad_file_is_one_clear_line_with_exit_2(name: str, pattern: str) -> None:
    path = BAD / name
    _assert_error(run_cli("dh", path), path, pattern)
    _assert_error(run_cli("fk", path, "--json"), path, pattern)
    _assert_error(run_cli("ik", path, "--target", TARGET), path, pattern)


@pytest.mark.parametrize("name, pattern", BAD_FILES[:12], ids=[n for n, _ in BAD_FILES[:12]])
def test_library_raises_the_same_message(name: str, pattern: str) -> None:
    path = BAD / name
    with pytest.raises(RmmsInputError, match=rf"^{re.escape(str(path))}: {pattern}$"):
        load_assembly(path)


def test_error_in_the_catalog_names_the_catalog_file() -> None:
    result = run_cli("dh", BAD / "uses_bad_catalog.yaml")
    _assert_error(
        result,
        BAD / "catalog_bad.yaml",
        r"modules\.broken\.L \(line 4\): cannot parse transform 'Trans\(0, 0, 0\.1\) Rot\(x\)' at character 18 \('Rot\(x\)'\): .*",
    )


def test_safe_loader_never_runs_tags(tmp_path: Path) -> None:
    marker = tmp_path / "pwned"
    path = tmp_path / "tag.yaml"
    path.write_text(f"name: !!python/object/apply:os.system ['touch {marker}']\ncatalog: {CATALOG}\nsequence: [roll_base]\n")
    _assert_error(run_cli("dh", path), path, r"line 1, column 7: invalid YAML: the tag '!!python/object/apply:os\.system' is refused .*")
    assert not marker.exists()


# --- encodings, hand-written quirks -------------------------------------------------------------


def _good_text() -> str:
    return f"name: good\ncatalog: {CATALOG}\nsequence:\n  - roll_base\n  - {{module: pivot_a, sigma: 1e1}}\n  - link_200\n  - pivot_a\n"


def test_bom_and_crlf_are_accepted_and_change_nothing(tmp_path: Path) -> None:
    plain = tmp_path / "plain.yaml"
    plain.write_text(_good_text())
    bom = tmp_path / "bom.yaml"
    bom.write_bytes(b"\xef\xbb\xbf" + _good_text().replace("\n", "\r\n").encode())
    a, b = run_cli("dh", plain, "--json"), run_cli("dh", bom, "--json")
    assert a.exit_code == 0 and b.exit_code == 0, (a, b)
    assert a.stdout.replace('"plain"', "") == b.stdout.replace('"bom"', "")


def test_exponent_without_decimal_point_is_a_number(tmp_path: Path) -> None:
    # YAML 1.1 reads "1e1" as a string; a hand-written file means the number 10.
    path = tmp_path / "exp.yaml"
    path.write_text(_good_text())
    ref = tmp_path / "ref.yaml"
    ref.write_text(_good_text().replace("sigma: 1e1", "sigma: 10.0"))
    a, b = run_cli("dh", path, "--json"), run_cli("dh", ref, "--json")
    assert a.exit_code == 0, a
    assert a.stdout == b.stdout


def test_non_utf8_file_names_the_line(tmp_path: Path) -> None:
    path = tmp_path / "latin1.yaml"
    path.write_bytes(f"name: good\ncatalog: {CATALOG}\n".encode() + "description: Gelenkarm für Tests\n".encode("latin-1"))
    _assert_error(run_cli("dh", path), path, r"line 3: not UTF-8 text \(byte \d+\); save the file as UTF-8")


def test_key_with_line_break_still_gives_one_line(tmp_path: Path) -> None:
    path = tmp_path / "newline_key.yaml"
    path.write_text(f'name: good\ncatalog: {CATALOG}\n"bad\\nkey": 1\nsequence: [roll_base]\n')
    _assert_error(run_cli("dh", path), path, r"bad\\nkey \(line 3\): unknown key 'bad\\nkey'; allowed: .*")


def test_non_string_unit_and_module_name(tmp_path: Path) -> None:
    unit = tmp_path / "unit_list.yaml"
    unit.write_text(f"name: x\nunits: {{length: [m]}}\ncatalog: {CATALOG}\nsequence: [roll_base]\n")
    _assert_error(run_cli("dh", unit), unit, r"units\.length \(line 2\): unknown length unit \['m'\]; expected one of m, cm, mm")
    name = tmp_path / "name_list.yaml"
    name.write_text(f"name: x\ncatalog: {CATALOG}\nsequence: [{{module: [roll_base]}}]\n")
    _assert_error(run_cli("dh", name), name, r"sequence\[0\]\.module \(module 1, line 3\): expected the name of a module \(a string\), got list \['roll_base'\]")


def test_config_that_does_not_exist_or_is_a_directory(tmp_path: Path) -> None:
    missing = tmp_path / "nope.yaml"
    _assert_error(run_cli("dh", missing), missing, "file not found")
    _assert_error(run_cli("fk", tmp_path / "nope.urdf"), tmp_path / "nope.urdf", "file not found")
    result = run_cli("dh", tmp_path)
    assert result.exit_code == 2
    assert re.search(r"Invalid value for 'CONFIG': File '.*' is a directory", result.stderr), result
    cat_dir = tmp_path / "catalog_dir.yaml"
    cat_dir.write_text(f"name: x\ncatalog: {tmp_path}\nsequence: [roll_base]\n")
    _assert_error(run_cli("dh", cat_dir), cat_dir, r"catalog \(line 2\): catalog file is not a file: .*")


# --- size limits ---------------------------------------------------------------------------------


def test_file_over_the_size_limit(tmp_path: Path) -> None:
    path = tmp_path / "big.yaml"
    with path.open("w") as fh:
        fh.write(f"name: big\ncatalog: {CATALOG}\nsequence: [roll_base]\n")
        fh.write("# " + "x" * 1000 + "\n" * 1)
        block = "# " + "padding " * 100 + "\n"
        while fh.tell() <= loader.MAX_FILE_BYTES:
            fh.write(block)
    size = path.stat().st_size
    _assert_error(run_cli("dh", path), path, rf"file is {size} bytes, more than the limit of {loader.MAX_FILE_BYTES} bytes")


def test_too_many_joints(tmp_path: Path) -> None:
    path = tmp_path / "many.yaml"
    n = loader.MAX_JOINTS + 1
    path.write_text(f"name: many\ncatalog: {CATALOG}\nsequence:\n" + "  - roll_a\n" * n)
    _assert_error(run_cli("dh", path), path, rf"sequence \(line 3\): {n} joints is more than the limit of {loader.MAX_JOINTS}")


def test_too_many_modules(tmp_path: Path) -> None:
    path = tmp_path / "long.yaml"
    n = loader.MAX_MODULES + 1
    path.write_text(f"name: long\ncatalog: {CATALOG}\nsequence: [roll_a{', link_100' * (n - 1)}]\n")
    _assert_error(run_cli("dh", path), path, rf"sequence \(line 3\): {n} modules is more than the limit of {loader.MAX_MODULES}")


def test_a_few_hundred_joints_are_fine(tmp_path: Path) -> None:
    path = tmp_path / "long_ok.yaml"
    path.write_text(f"name: ok\ncatalog: {CATALOG}\nsequence:\n" + "  - roll_a\n  - pivot_c\n" * (loader.MAX_JOINTS // 2))
    result = run_cli("fk", path, "--json")
    assert result.exit_code == 0, result
    assert "NaN" not in result.stdout and "Infinity" not in result.stdout


def test_deeply_nested_document(tmp_path: Path) -> None:
    path = tmp_path / "deep.yaml"
    path.write_text("name: " + "[" * 3000 + "]" * 3000 + "\n")
    _assert_error(run_cli("dh", path), path, r"line 1(, column \d+: invalid YAML)?: the YAML document is nested more than 100 levels deep")


# --- command line options ------------------------------------------------------------------------


def _assert_option_error(result, pattern: str) -> None:
    assert result.exit_code == 2, result
    line = _one_error_line(result)
    assert re.fullmatch(rf"Error: {pattern}", line), f"\n{line}\ndoes not match\n{pattern}"


@pytest.mark.parametrize(
    "args, pattern",
    [
        (["--q", "1 2 3"], r"--q: expected 6 joint values, got 3"),
        (["--q", "1 2 3 4 5 6 7"], r"--q: expected 6 joint values, got 7"),
        (["--q", "1 2 x 4 5 6"], r"--q: value 3 \('x'\) is not a number"),
        (["--q", "1 2 3 4 5 nan"], r"--q: value 6 \('nan'\) is not finite"),
        (["--q", "1 2 3 4 5 -inf"], r"--q: value 6 \('-inf'\) is not finite"),
        (["--q", "1e300 0 0 0 0 0"], r"--q: value 1 \('1e300'\) is larger than the limit of 1e\+09 in magnitude"),
        (["--q", "0 0 0 0 0 0", "--q-file", "x.csv"], r"give either --q or --q-file, not both"),
        (["-o", "out.jsonl"], r"-o/--output goes with --q-file"),
        (["--resume"], r"--resume goes with --q-file"),
        (["--base", "world"], rf"{re.escape(str(ARM6))}: --base and --tip apply to URDF files only"),
    ],
)
def test_fk_option_errors(args: list[str], pattern: str) -> None:
    _assert_option_error(run_cli("fk", ARM6, *args), pattern)


def test_fk_out_of_limits_is_a_warning_and_still_computes() -> None:
    result = run_cli("fk", ARM6, "--q", "0 0 0 0 500 0", "--json")
    assert result.exit_code == 0, result
    assert result.stderr.strip() == "Warning: joint 5 (wrist_pitch) = 500 deg is outside its limits [-120, 120] deg"
    import json

    from rmms_cli.modular.assembly import modular_fk

    q = np.radians([0, 0, 0, 0, 500, 0])
    T = np.array(json.loads(result.stdout)["T"])
    np.testing.assert_allclose(T, modular_fk(load_assembly(ARM6).chain(), q), atol=1e-12)


def test_prismatic_out_of_limits_warns_in_metres() -> None:
    result = run_cli("fk", CONFIGS / "cylindrical_rppr.yaml", "--q", "0 0.5 -0.1 0", "--json")
    assert result.exit_code == 0, result
    assert result.stderr.splitlines() == [
        "Warning: joint 2 (slide_300) = 0.5 m is outside its limits [0, 0.3] m",
        "Warning: joint 3 (slide_300) = -0.1 m is outside its limits [0, 0.3] m",
    ]


def test_dh_bad_convention() -> None:
    result = run_cli("dh", ARM6, "--convention", "craig")
    assert result.exit_code == 2
    assert "Invalid value for '--convention': 'craig' is not one of 'standard', 'modified'" in result.stderr


@pytest.mark.parametrize(
    "args, pattern",
    [
        (["--target", "1 2 3 4 5"], r"--target: expected 6 numbers: x y z \(m\) roll pitch yaw .*, got 5"),
        (["--target", "0.3 0 0.5 0 0 nan"], r"--target: value 6 \('nan'\) is not finite"),
        (["--target", "1e300 0 0.5 0 0 0"], r"--target: value 1 \('1e300'\) is larger than the limit of 1e\+09 in magnitude"),
        (["--target", TARGET, "--eps", "-1"], r"--eps: expected a tolerance > 0, got -1"),
        (["--target", TARGET, "--max-iter", "0"], r"--max-iter: expected an integer ≥ 1 and ≤ 10,000, got 0"),
        (["--target", TARGET, "--q0", "1 2"], r"--q0: expected 6 joint values \(deg \| m\), got 2"),
        (["--target-matrix", "1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 2"], r"--target-matrix: not a rigid transform: last row must be \[0, 0, 0, 1\].*"),
        (["--targets", str(DATA / "none.csv"), "--chunk-size", "0"], r"--chunk-size: expected an integer from 1 to 100000, got 0"),
        (["--targets", str(DATA / "none.csv"), "--resume"], r"--resume: needs -o/--output FILE .*"),
        (["--targets", str(DATA / "none.csv")], rf"{re.escape(str(DATA / 'none.csv'))}: file not found"),
    ],
)
def test_ik_option_errors(args: list[str], pattern: str) -> None:
    _assert_option_error(run_cli("ik", ARM6, *args), pattern)


def test_library_errors_have_source_and_key_path() -> None:
    err = RmmsInputError("unknown module 'pivot_z'", source="configs/a.yaml", key_path="sequence[2].module")
    assert str(err) == "configs/a.yaml: sequence[2].module: unknown module 'pivot_z'"
    assert str(err.with_context(source="other.yaml", key_path="x")) == str(err)
    assert str(RmmsInputError("m").with_context(source="f.yaml")) == "f.yaml: m"
