"""Hostile input (issue 10, points 1-5, 10-12, 14; issue 11, points 2 and 8): each test reproduces an attack.

Every test here failed on the code before the fix it guards (see the issue text
quoted in each docstring). The output properties are checked on every command
that prints user text, and for a space of names (hypothesis), so that a new
command printing a name some other way fails here too.
"""

from __future__ import annotations

import codecs
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rmms_cli import limits
from rmms_cli.errors import printable
from tests.conftest import CATALOG, CONFIGS, REPO, run_cli

C6 = CONFIGS / "rmms_6dof.yaml"
TARGET = "0.3 0.1 0.5 0 90 0"
FAST_IK = ("--restarts", "0", "--max-iter", "20")

#: Names an attacker would try: rich markup (a closing tag alone raised MarkupError), styles, links,
#: emoji codes, terminal escape sequences (OSC title, CSI colour, C1 CSI), bidirectional override.
NASTY = [
    "[/x]",
    "[bold red]RED[/bold red]",
    "[link=http://example.com]click[/link]",
    ":smile:",
    "\x1b]0;pwned\x07\x1b[31mRED",
    "\x9b31mC1",
    "a\u202egnp.exe",
    "back\\slash[/]",
]
_ALPHABET = list("[]/\\:=@ab ") + ["bold", "red", "/x", "\x1b", "\x07", "\x9b", "\u202e", "\x00", "\r", "\t", "\x7f", "\u2028", "\n"]
HOSTILE_NAMES = st.one_of(
    st.sampled_from(NASTY),
    st.lists(st.sampled_from(_ALPHABET), min_size=1, max_size=6).map("".join).filter(lambda s: s.strip() == s and s.strip()),
)
#: XML 1.0 has no C0 control characters (not even as &#27;): markup, C1 and bidi characters only.
XML_NAMES = st.one_of(
    st.sampled_from([n for n in NASTY if not any(ord(c) < 32 for c in n)]),
    st.lists(st.sampled_from([c for c in _ALPHABET if len(c) > 1 or ord(c) >= 32]), min_size=1, max_size=6)
    .map("".join)
    .filter(lambda s: s.strip() == s and s.strip()),
)
HYPOTHESIS = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


def _assert_terminal_safe(result) -> None:
    """Nothing but printable characters and line breaks reaches the terminal, on either stream."""
    for stream in (result.stdout, result.stderr):
        bad = sorted({c for c in stream if not (c.isprintable() or c == "\n")})
        assert not bad, f"raw {bad!r} in {stream[:400]!r}"


def _assert_one_error_line(result) -> str:
    assert result.exit_code == 2, result
    lines = result.stderr.strip("\n").split("\n")
    assert len(lines) == 1 and lines[0].startswith("Error: "), result
    _assert_terminal_safe(result)
    return lines[0]


def _catalog_modules() -> dict:
    return yaml.safe_load(CATALOG.read_text())["modules"]


def _arm6(tmp_path: Path, name: str, module_name: str) -> Path:
    """configs/rmms_6dof.yaml with the assembly named ``name`` and its shoulder pivot named ``module_name`` (inline)."""
    doc = yaml.safe_load(C6.read_text())
    doc["catalog"] = str(CATALOG)
    doc["name"] = name
    doc["modules"] = {module_name: _catalog_modules()["pivot_a"]}
    doc["sequence"][1] = {"module": module_name}
    path = tmp_path / "hostile.yaml"
    path.write_text(yaml.safe_dump(doc, allow_unicode=False))
    return path


# ------------------------------------------------------------------------------------------------
# Issue 10 point 1 (markup) and point 2 (control characters), in every command that prints user text


@HYPOTHESIS
@given(name=HOSTILE_NAMES, module=HOSTILE_NAMES)
def test_names_are_printed_as_text_with_control_characters_escaped(tmp_path: Path, name: str, module: str) -> None:
    """10.1/10.2: ``name: "[/x]"`` gave a MarkupError traceback, ``[bold red]`` styled the output and
    ``"\\e]0;pwned\\a"`` reached the terminal raw. Now every name is shown literally, escaped."""
    path = _arm6(tmp_path, name, module)
    shown_name, shown_module = printable(name), printable(module)
    runs = {
        "dh": run_cli("dh", path),
        "dh modified": run_cli("dh", path, "--convention", "modified"),
        "fk": run_cli("fk", path, "--frames"),
        "ik sr": run_cli("ik", path, "--target", TARGET, "--method", "sr", *FAST_IK),
        "ik analytic": run_cli("ik", path, "--target", TARGET, "--method", "analytic"),
        "ik analytic --all": run_cli("ik", path, "--target", TARGET, "--all"),
        "ik analytic unreachable": run_cli("ik", path, "--target", "3 0 0.5 0 90 0", "--method", "analytic"),
    }
    for what, result in runs.items():
        assert result.exit_code in (0, 3), (what, result)
        _assert_terminal_safe(result)
        assert shown_name in result.stdout, (what, shown_name, result.stdout[:300])
        rest = result.stdout
        for shown in sorted((shown_name, shown_module), key=len, reverse=True):  # one may hold the other (']')
            rest = rest.replace(shown, "")
        assert "[bold" not in rest, (what, result.stdout[:300])
    for what in ("dh", "dh modified", "ik sr", "ik analytic"):
        assert shown_module in runs[what].stdout, (what, shown_module)


@HYPOTHESIS
@given(name=HOSTILE_NAMES)
def test_names_in_error_messages_are_escaped(tmp_path: Path, name: str) -> None:
    """10.2: control characters in a name quoted by an error message are shown escaped, on one line."""
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump({"name": "x", "catalog": str(CATALOG), "sequence": [name]}, allow_unicode=False))
    line = _assert_one_error_line(run_cli("dh", path))
    assert "unknown module" in line
    for option, args in (("--fix", ("--fix", f"{name}=3")), ("--task", ("--task", name)), ("--q", ("--q", name))):
        result = run_cli("ik" if option != "--q" else "fk", CONFIGS / "rmms_7dof.yaml", *(("--target", TARGET) if option != "--q" else ()), *args)
        _assert_one_error_line(result)


@pytest.mark.parametrize("name", NASTY)
def test_file_names_are_printed_as_text(tmp_path: Path, name: str) -> None:
    """10.1/10.2: a file name is user text too (the HRDF kit's name is its file name)."""
    if "/" in name or "\x00" in name:
        name = name.replace("/", "_").replace("\x00", "_")
    kit = tmp_path / f"{name}.hrdf"
    kit.write_bytes((CONFIGS / "hebi" / "x_series_6dof.hrdf").read_bytes())
    result = run_cli("dh", kit)
    assert result.exit_code == 0, result
    _assert_terminal_safe(result)
    assert printable(name) in result.stdout
    missing = run_cli("dh", tmp_path / f"{name}.yaml")
    assert printable(name) in _assert_one_error_line(missing)
    out = tmp_path / f"{name}.out.yaml"
    result = run_cli("import-hrdf", kit, "-o", out)
    assert result.exit_code == 0, result
    _assert_terminal_safe(result)


def _urdf(names: list[str], robot: str = "r") -> bytes:
    import xml.etree.ElementTree as ET

    root = ET.Element("robot", name=robot)
    links = [f"link{k}" for k in range(len(names) + 1)]
    for link in links:
        ET.SubElement(root, "link", name=link)
    for k, joint in enumerate(names):
        j = ET.SubElement(root, "joint", name=joint, type="revolute")
        ET.SubElement(j, "parent", link=links[k])
        ET.SubElement(j, "child", link=links[k + 1])
        ET.SubElement(j, "origin", xyz="0 0 0.1", rpy="0 0 0")
        ET.SubElement(j, "axis", xyz="0 1 0" if k % 2 else "0 0 1")
        ET.SubElement(j, "limit", lower="-1", upper="1")
    return ET.tostring(root, encoding="utf-8", xml_declaration=True)


@HYPOTHESIS
@given(joint=XML_NAMES, robot=XML_NAMES)
def test_urdf_names_are_printed_as_text(tmp_path: Path, joint: str, robot: str) -> None:
    """10.1: a URDF joint named ``[/bad]`` gave a MarkupError traceback."""
    path = tmp_path / "r.urdf"
    path.write_bytes(_urdf([joint, "j2"], robot))
    for result in (run_cli("dh", path), run_cli("fk", path), run_cli("ik", path, "--target", "0 0 0.3 0 0 0", "--task", "position", *FAST_IK)):
        assert result.exit_code in (0, 3), result
        _assert_terminal_safe(result)
        assert printable(robot) in result.stdout
    assert printable(joint) in run_cli("dh", path).stdout
    bad_tip = run_cli("dh", path, "--tip", joint + "x")
    _assert_one_error_line(bad_tip)


def test_hrdf_attribute_values_in_warnings_and_errors_are_escaped(tmp_path: Path) -> None:
    """10.2 on the HRDF reader: attribute values quoted by a warning or an error are escaped."""
    kit = tmp_path / "kit.hrdf"
    kit.write_text('<?xml version="1.0"?><robot version="1.6.0"><actuator type="X8-9[/x]\u009b31m"/></robot>', encoding="utf-8")
    line = _assert_one_error_line(run_cli("import-hrdf", kit))
    assert "X8-9[/x]" in line
    kit.write_text('<?xml version="1.0"?><robot version="1.6.0"><actuator type="x8-9"/><link type="x5" extension="0.3[/x]" twist="0"/></robot>')
    _assert_one_error_line(run_cli("import-hrdf", kit))


def test_search_names_are_printed_as_text_and_never_a_path(tmp_path: Path) -> None:
    """10.1/10.2 on ``rmms search``: the search's name (a title, and the names of --write-top files) and
    module names (the ranking's cells) are text; ``name: ../../x`` writes no file outside DIR."""
    (tmp_path / "t.csv").write_text("x,y,z,roll,pitch,yaw\n0.2,0.0,0.35,0,0,0\n")
    module = "roll[/x]\x1b[31m"
    doc = {
        "name": "../../[bold]\x1b]0;pwned\x07",
        "catalog": str(CATALOG),
        "modules": {module: _catalog_modules()["roll_base"]},
        "task": {"targets": "t.csv", "task": "position"},
        "space": {"joints": [1, 1], "max_modules": 2, "modules": [module, "link_200"]},
        "ik": {"restarts": 0, "max_iter": 5},
    }
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(doc, allow_unicode=False))
    top = tmp_path / "a" / "b" / "top"
    result = run_cli("search", path, "--workers", "1", "--top", "2", "--write-top", "1", top)
    assert result.exit_code in (0, 3), result
    _assert_terminal_safe(result)
    assert printable(doc["name"]) in result.stdout
    assert printable(module) in result.stdout
    written = sorted(p for p in tmp_path.rglob("*.yaml") if p != path)
    assert len(written) == 1 and written[0].parent == top, written


# ------------------------------------------------------------------------------------------------
# Issue 10 points 3 and 4: XML refusals on the parsed document, whatever the encoding


_DTD_DOCS = {
    "internal entity": '<?xml version="1.0" encoding="{enc}"?>\n<!DOCTYPE robot [<!ENTITY e "EXPANDED_BY_PARSER">]>\n<robot name="&e;"><link name="a"/></robot>\n',
    "SYSTEM DTD": '<?xml version="1.0" encoding="{enc}"?>\n<!DOCTYPE robot SYSTEM "http://127.0.0.1:9/robot.dtd">\n<robot name="x"><link name="a"/></robot>\n',
    "external entity": '<?xml version="1.0" encoding="{enc}"?>\n<!DOCTYPE robot [<!ENTITY e SYSTEM "file:///etc/hostname">]>\n<robot name="&e;"><link name="a"/></robot>\n',
}
#: (codec, the encoding= of the declaration, byte-order mark written)
_ENCODINGS = [
    ("utf-8", "UTF-8", b""),
    ("utf-8", "UTF-8", codecs.BOM_UTF8),
    ("utf-16-le", "UTF-16", codecs.BOM_UTF16_LE),
    ("utf-16-be", "UTF-16", codecs.BOM_UTF16_BE),
    ("utf-16-le", "UTF-16", b""),
    ("utf-16-be", "UTF-16", b""),
    ("utf-32-le", "UTF-32", codecs.BOM_UTF32_LE),
    ("utf-32-be", "UTF-32", codecs.BOM_UTF32_BE),
    ("utf-32-le", "UTF-32", b""),
    ("utf-32-be", "UTF-32", b""),
]


@pytest.mark.parametrize("doc", list(_DTD_DOCS), ids=list(_DTD_DOCS))
@pytest.mark.parametrize("codec,declared,bom", _ENCODINGS, ids=[f"{c}{'+bom' if b else ''}" for c, _, b in _ENCODINGS])
@pytest.mark.parametrize("command,suffix", [("dh", ".urdf"), ("import-urdf", ".urdf"), ("import-hrdf", ".hrdf"), ("dh", ".hrdf")])
def test_dtd_and_entities_are_refused_in_every_encoding(tmp_path: Path, doc: str, codec: str, declared: str, bom: bytes, command: str, suffix: str) -> None:
    """10.3: in UTF-16 (with or without a BOM) the DOCTYPE refusal was bypassed and ``&e;`` came out expanded."""
    text = _DTD_DOCS[doc].format(enc=declared)
    if suffix == ".hrdf":
        text = text.replace("<robot name=\"&e;\">", '<robot version="1.6.0" description="&e;">').replace('<robot name="x">', '<robot version="1.6.0">')
        text = text.replace('<link name="a"/>', '<actuator type="X5-1"/>')
    path = tmp_path / f"kit{suffix}"
    path.write_bytes(bom + text.encode(codec))
    result = run_cli(command, path)
    line = _assert_one_error_line(result)
    assert "EXPANDED_BY_PARSER" not in result.stdout + result.stderr
    assert "document type declaration" in line and "refused" in line, line


@pytest.mark.parametrize(
    "declared,message",
    [
        ("x-no-such", r"unknown encoding 'x-no-such' in the XML declaration; save the file as UTF-8"),
        ("rot13", r"'rot13' in the XML declaration is not a text encoding; save the file as UTF-8"),
        ("base64", r"'base64' in the XML declaration is not a text encoding; save the file as UTF-8"),
        ("UTF-16", r"the XML declaration says 'UTF-16' but the file does not start like it; save the file as UTF-8"),
        ("ascii", r"line 1: the bytes are not valid ASCII \(byte \d+\); save the file as UTF-8"),
    ],
)
@pytest.mark.parametrize("suffix", [".urdf", ".hrdf"])
def test_unknown_or_wrong_xml_encoding_is_one_line(tmp_path: Path, declared: str, message: str, suffix: str) -> None:
    """10.4: ``encoding="x-no-such"`` gave a LookupError traceback."""
    path = tmp_path / f"r{suffix}"
    path.write_bytes(f'<?xml version="1.0" encoding="{declared}"?><robot name="\u00e9"><link name="a"/></robot>'.encode())
    line = _assert_one_error_line(run_cli("dh", path))
    assert re.fullmatch(rf"Error: {re.escape(str(path))}: {message}", line), line


@settings(max_examples=200, deadline=None)
@given(raw=st.binary(max_size=200), prefix=st.sampled_from([b"", b'<?xml version="1.0" encoding="utf-16"?>', codecs.BOM_UTF16_LE, codecs.BOM_UTF32_BE, b"<robot>"]))
def test_any_bytes_as_xml_are_a_clean_error_or_a_document(raw: bytes, prefix: bytes) -> None:
    """10.3/10.4: the XML reader never raises anything but an input error, for any bytes."""
    from rmms_cli.errors import RmmsInputError
    from rmms_cli.formats.xml_reader import parse_untrusted_xml

    try:
        parse_untrusted_xml(prefix + raw, "x.urdf")
    except RmmsInputError as exc:
        assert "\n" not in str(exc) and printable(str(exc)) == str(exc)


# ------------------------------------------------------------------------------------------------
# Issue 10 point 5: a catalog that is not YAML is named, never quoted


@pytest.mark.parametrize(
    "content",
    [
        b"root:x:0:0:root:/root:/bin/bash\ndaemon:x:1:1:daemon:/usr/sbin:/usr/sbin/nologin\nSECRET_LINE_1234\n",
        b"SECRET_LINE_1234 password=hunter2\n",
        b"- SECRET_LINE_1234\n- hunter2\n",
        b"\x7fELF\x02\x01\x01\x00SECRET_LINE_1234\x00\x00",
        b"SECRET_LINE_1234: [unclosed\n",
    ],
    ids=["passwd", "one line", "a list", "binary", "broken yaml"],
)
def test_catalog_that_is_not_yaml_is_named_not_quoted(tmp_path: Path, content: bytes) -> None:
    """10.5: ``catalog: ../../etc/passwd`` quoted the first 36 characters of that file in the error."""
    secret = tmp_path / "etc" / "passwd"
    secret.parent.mkdir()
    secret.write_bytes(content)
    (tmp_path / "a").mkdir()
    path = tmp_path / "a" / "arm.yaml"
    path.write_text("name: x\ncatalog: ../etc/passwd\nsequence: [roll_base]\n")
    line = _assert_one_error_line(run_cli("dh", path))
    assert "SECRET_LINE_1234" not in line and "hunter2" not in line and "root:x" not in line, line
    assert str(secret) in line or "etc/passwd" in line, line


@pytest.mark.parametrize(
    "content",
    [b"root:x:0:0:SECRET_LINE_1234:/root:/bin/bash\n", b"- SECRET_LINE_1234\n", b"\x7fELF\x02SECRET_LINE_1234\x00", b"<?xml version='1.0'?><SECRET_LINE_1234/>"],
    ids=["text", "list", "binary", "xml"],
)
@pytest.mark.parametrize("suffix,command", [(".yaml", "dh"), (".yaml", "search"), (".urdf", "dh"), (".hrdf", "dh"), (".hrdf", "import-hrdf")])
def test_any_input_file_that_is_not_what_it_should_be_is_not_quoted(tmp_path: Path, content: bytes, suffix: str, command: str) -> None:
    """10.5 for every reader: an assembly, search file, URDF or HRDF that is something else is named, not quoted."""
    if suffix != ".yaml" and content.startswith(b"<?xml"):
        pytest.skip("an XML file of another kind: its root element's name is shown, and that is structure, not content")
    path = tmp_path / f"input{suffix}"
    path.write_bytes(content)
    line = _assert_one_error_line(run_cli(command, path))
    assert "SECRET_LINE_1234" not in line and "root:x" not in line, line


def test_catalog_that_is_yaml_but_not_a_catalog_says_so(tmp_path: Path) -> None:
    (tmp_path / "other.yaml").write_text("API_KEY_SECRET_LINE_1234: x\n")
    path = tmp_path / "arm.yaml"
    path.write_text("name: x\ncatalog: other.yaml\nsequence: [roll_base]\n")
    line = _assert_one_error_line(run_cli("dh", path))
    assert "not a YAML catalog" in line and "SECRET_LINE_1234" not in line, line


# ------------------------------------------------------------------------------------------------
# Issue 10 point 10: the YAML node limit holds while composing (memory measured in a subprocess)

_PEAK_RSS = r"""
import resource, sys
from rmms_cli.errors import RmmsInputError
from rmms_cli.formats.yaml_reader import load_yaml
path = sys.argv[1]
if sys.argv[2] == "load":
    try:
        load_yaml(path)
        print("loaded")
    except RmmsInputError as exc:
        print("refused", str(exc)[-120:])
else:
    data = open(path, "rb").read()  # the baseline: the same interpreter and modules, and the file's bytes in memory
    print("read")
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
"""


def _peak_rss_kib(path: Path, mode: str) -> tuple[str, int]:
    proc = subprocess.run([sys.executable, "-c", _PEAK_RSS, str(path), mode], capture_output=True, text=True, timeout=300, cwd=REPO)
    assert proc.returncode == 0, proc.stderr
    *head, rss = proc.stdout.strip().splitlines()
    return " ".join(head), int(rss)


def _big_yaml(kind: str, budget: int) -> str:
    if kind == "flow list":
        return "[" + "0," * (budget // 2 - 2) + "0]\n"
    if kind == "block list":
        return "- 0\n" * (budget // 4)
    if kind == "flow mapping":
        n = budget // 11
        return "{" + ",".join(f"k{i:06d}: 0" for i in range(n - 1)) + "}\n"
    raise ValueError(kind)


@pytest.mark.parametrize("kind", ["flow list", "block list", "flow mapping"])
def test_node_limit_stops_composing_with_memory_a_small_multiple_of_the_file(tmp_path: Path, kind: str) -> None:
    """10.10: a 4 MiB flow list of 2,097,000 items took 65 s and 1.47 GB RSS before exit 2: nodes were
    counted after the whole document was built. Now composing stops at the limit."""
    path = tmp_path / "big.yaml"
    path.write_text(_big_yaml(kind, limits.MAX_FILE_BYTES - 16))
    size = path.stat().st_size
    assert limits.MAX_FILE_BYTES // 2 < size <= limits.MAX_FILE_BYTES
    status, loaded = _peak_rss_kib(path, "load")
    assert status.startswith("refused") and f"more than {limits.MAX_DOCUMENT_NODES} nodes" in status, status
    _, baseline = _peak_rss_kib(path, "read")
    extra = (loaded - baseline) * 1024
    assert extra < 16 * size, f"{kind}: {extra / 2**20:.0f} MiB more than reading the {size / 2**20:.1f} MiB file"
    result = run_cli("dh", path)
    assert f"more than {limits.MAX_DOCUMENT_NODES} nodes" in _assert_one_error_line(result)


# ------------------------------------------------------------------------------------------------
# Issue 10 point 11: every URDF step is linear in the number of links


def _long_urdf(n_links: int) -> bytes:
    links = "".join(f'<link name="l{k}"/>' for k in range(n_links))
    joints = "".join(
        f'<joint name="j{k}" type="fixed"><parent link="l{k}"/><child link="l{k + 1}"/></joint>' for k in range(n_links - 1)
    )
    return f'<robot name="long">{links}{joints}</robot>'.encode()


def _urdf_steps_seconds(n_links: int, monkeypatch) -> float:
    """Parsing (every check: duplicate links, unknown links, two parents) and an unknown --tip among n links."""
    from functools import partial

    from rmms_cli.errors import RmmsInputError
    from rmms_cli.formats import urdf, xml_reader

    monkeypatch.setattr(urdf, "parse_untrusted_xml", partial(xml_reader.parse_untrusted_xml, element_limit=10 * n_links))
    raw = _long_urdf(n_links)
    best = float("inf")
    for _ in range(2):
        start = time.perf_counter()
        robot = urdf.parse_urdf(raw, "long.urdf")
        with pytest.raises(RmmsInputError, match="tip link 'l_nope'"):
            urdf.serial_path(robot, tip_link="l_nope")
        best = min(best, time.perf_counter() - start)
    return best


@pytest.mark.slow
def test_urdf_checks_are_linear_in_the_number_of_links(monkeypatch) -> None:
    """10.11: the duplicate-link check was O(n^2) (80k links 46 s, 200k 293 s; an unknown --tip 43 s).
    200k links against 20k: a linear reader takes about 10 times as long; quadratic would be 100."""
    small = _urdf_steps_seconds(20_000, monkeypatch)
    large = _urdf_steps_seconds(200_000, monkeypatch)
    assert large / small < 30, f"20k links {small:.3f} s, 200k links {large:.3f} s: ratio {large / small:.1f}"


def test_urdf_has_the_size_limits_of_yaml(tmp_path: Path) -> None:
    """10.11: URDF gets the file size and element limits of YAML."""
    path = tmp_path / "big.urdf"
    path.write_bytes(b"<robot name='r'>" + b"<link name='a'/>" * (limits.MAX_FILE_BYTES // 16) + b"</robot>")
    assert f"more than the limit of {limits.MAX_FILE_BYTES} bytes" in _assert_one_error_line(run_cli("dh", path))
    path.write_bytes(b"<robot name='r'>" + b"<a/>" * (limits.MAX_DOCUMENT_NODES + 1) + b"</robot>")
    assert f"more than {limits.MAX_DOCUMENT_NODES} elements" in _assert_one_error_line(run_cli("dh", path))


# ------------------------------------------------------------------------------------------------
# Issue 10 point 12: one joint limit for every input format


@pytest.mark.parametrize("command", [("dh",), ("fk",), ("ik", "--target", TARGET, *FAST_IK), ("import-urdf",)])
def test_urdf_over_the_joint_limit_is_refused_by_every_command(tmp_path: Path, command: tuple) -> None:
    """10.12: ``dh``, ``fk`` and ``ik`` ran on 1000- and 5000-joint URDFs while YAML was refused at 500."""
    path = tmp_path / "long.urdf"
    path.write_bytes(_urdf([f"j{k}" for k in range(limits.MAX_JOINTS + 1)]))
    line = _assert_one_error_line(run_cli(command[0], path, *command[1:]))
    assert f"{limits.MAX_JOINTS + 1} joints is more than the limit of {limits.MAX_JOINTS}" in line, line


def test_urdf_at_the_joint_limit_is_accepted(tmp_path: Path) -> None:
    path = tmp_path / "long.urdf"
    path.write_bytes(_urdf([f"j{k}" for k in range(limits.MAX_JOINTS)]))
    result = run_cli("dh", path, "--json")
    assert result.exit_code == 0, result
    assert len(json.loads(result.stdout)["joints"]) == limits.MAX_JOINTS


@pytest.mark.parametrize("command", ["dh", "import-hrdf"])
def test_hrdf_over_the_joint_limit_is_refused(tmp_path: Path, command: str) -> None:
    """10.12 for HRDF: the same joint limit as YAML and URDF."""
    path = tmp_path / "long.hrdf"
    path.write_text('<?xml version="1.0"?><robot version="1.6.0">' + '<actuator type="X5-1"/>' * (limits.MAX_JOINTS + 1) + "</robot>")
    line = _assert_one_error_line(run_cli(command, path))
    assert f"more than {limits.MAX_JOINTS} joints" in line, line


# ------------------------------------------------------------------------------------------------
# Issue 10 point 14: every number read from a file has the bound of the CLI option


@pytest.mark.parametrize(
    "key,value,message",
    [
        ("max_iter", 1_000_000_000, rf"experiment\.max_iter.*expected an integer from 1 to {limits.MAX_ITER}"),
        ("max_iter", 0, rf"experiment\.max_iter.*expected an integer from 1 to {limits.MAX_ITER}"),
        ("eps", 1.0e-300, r"experiment\.eps.*expected a number from 1e-15 to 1"),
        ("lambda0", 1.0e300, r"experiment\.lambda0.*expected a number from 0 to 1e\+06"),
    ],
)
def test_experiment_numbers_have_the_bounds_of_the_options(tmp_path: Path, key: str, value, message: str) -> None:
    """10.14: ``experiment.max_iter: 1000000000`` with ``eps: 1.0e-300`` ran forever."""
    doc = yaml.safe_load((CONFIGS / "experiment_planar_3dof.yaml").read_text())
    doc["catalog"] = str(CATALOG)
    doc["experiment"][key] = value
    path = tmp_path / "exp.yaml"
    path.write_text(yaml.safe_dump(doc))
    line = _assert_one_error_line(run_cli("experiment", "singularity", path))
    assert re.search(message, line), line


def test_experiment_total_steps_are_bounded(tmp_path: Path) -> None:
    doc = yaml.safe_load((CONFIGS / "experiment_planar_3dof.yaml").read_text())
    doc["catalog"] = str(CATALOG)
    doc["experiment"]["max_iter"] = limits.MAX_ITER
    toward = {k: doc["experiment"].pop(k) for k in ("toward", "fractions", "points")}
    doc["experiment"]["path"] = [{"translate": [0.0005, 0, 0], "steps": limits.MAX_PATH_POINTS}]
    path = tmp_path / "exp.yaml"
    path.write_text(yaml.safe_dump(doc))
    line = _assert_one_error_line(run_cli("experiment", "singularity", path))
    assert f"{limits.MAX_EXPERIMENT_STEPS:,}".replace(",", "") in line.replace(",", ""), line
    # the Table 1 protocol (toward the singular configuration): path lengths x points x max_iter
    del doc["experiment"]["path"]
    doc["experiment"].update(toward, points=limits.MAX_PATH_POINTS)
    path.write_text(yaml.safe_dump(doc))
    line = _assert_one_error_line(run_cli("experiment", "singularity", path))
    assert "experiment.points" in line and f"{limits.MAX_EXPERIMENT_STEPS:,}".replace(",", "") in line.replace(",", ""), line
    # the round trip: 2 legs x points x max_iter
    doc["experiment"]["points"] = 10
    doc["experiment"]["roundtrip"]["points"] = limits.MAX_PATH_POINTS // 2
    path.write_text(yaml.safe_dump(doc))
    line = _assert_one_error_line(run_cli("experiment", "roundtrip", path))
    assert "experiment.roundtrip.points" in line, line


# ------------------------------------------------------------------------------------------------
# Issue 11 point 2: the DH table in a narrow terminal loses no value


def _run_in_terminal(args: list[str], columns: int) -> str:
    """``rmms ARGS`` on a pseudo-terminal ``columns`` wide; the output with its styles removed."""
    import fcntl
    import pty
    import struct
    import termios

    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 50, columns, 0, 0))
    env = {k: v for k, v in os.environ.items() if k not in ("COLUMNS", "LINES", "NO_COLOR", "TERM")}
    env["TERM"] = "xterm-256color"
    proc = subprocess.Popen([sys.executable, "-m", "rmms_cli", *args], stdout=slave, stderr=slave, stdin=slave, env=env, cwd=REPO)
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 65536)
        except OSError:
            break
        if not data:
            break
        chunks.append(data)
    proc.wait(timeout=60)
    os.close(master)
    assert proc.returncode == 0, b"".join(chunks)
    text = b"".join(chunks).decode("utf-8").replace("\r\n", "\n")
    return re.sub(r"\x1b\[[0-9;?]*[A-Za-z]|\x1b\][^\x07]*\x07", "", text)


@pytest.mark.parametrize("columns", [80, 60, 40])
@pytest.mark.parametrize("config", ["rmms_6dof.yaml", "rmms_7dof.yaml", "cylindrical_rppr.yaml", "hebi/t_series_7dof.hrdf"])
def test_dh_in_a_narrow_terminal_cuts_no_value(config: str, columns: int) -> None:
    """11.2: ``rmms dh`` in an 80-column terminal printed ``0.1700…``, ``-90.0…``, ``roll_b…``."""
    path = CONFIGS / config
    text = _run_in_terminal(["dh", str(path)], columns)
    assert "…" not in text, text
    assert max(len(line) for line in text.splitlines()) <= columns, text
    data = json.loads(run_cli("dh", path, "--json").stdout)
    from rmms_cli.arm import load_arm

    names = load_arm(str(path)).chain.joint_names
    words = set(re.findall(r"[^\s│┃|]+", text))
    for name, joint in zip(names, data["joints"]):
        assert name in words, (name, text)
        for value, digits in ((joint["a"], 6), (np.degrees(joint["alpha"]), 4)):
            assert f"{round(value, digits) + 0.0:.{digits}f}" in words, (value, text)


# ------------------------------------------------------------------------------------------------
# Issue 11 point 8: the smaller rough edges


def test_sequence_items_are_counted_as_modules_with_their_line(tmp_path: Path) -> None:
    """11.8: ``sequence[3]`` counted from 0 and gave no line."""
    path = tmp_path / "arm.yaml"
    path.write_text(f"name: x\ncatalog: {CATALOG}\nsequence:\n  - roll_base\n  - pivot_a\n  - link_200\n  - {{module: pivot_a, sigma: ninety}}\n")
    line = _assert_one_error_line(run_cli("dh", path))
    assert "sequence[3].sigma (module 4, line 7): expected a number" in line, line


@pytest.mark.parametrize(
    "text,expected",
    [
        ("name: x\ncatalog: c.yaml\n sequence: [roll_base]\n", "line 3, column 2: invalid YAML: this line is indented more than the one before it"),
        ("name: x\nsequence:\n  - roll_base\n - pivot_a\n", "line 4, column 2: invalid YAML: this line is indented less than the block it belongs to"),
    ],
)
def test_yaml_indentation_mistakes_are_translated(tmp_path: Path, text: str, expected: str) -> None:
    """11.8: indentation mistakes showed PyYAML's raw ``expected <block end>, but found '?'``."""
    path = tmp_path / "arm.yaml"
    path.write_text(text)
    line = _assert_one_error_line(run_cli("dh", path))
    assert "<block end>" not in line and "found '?'" not in line, line
    assert "indent" in line, line


def test_missing_catalog_says_where_it_was_looked_for(tmp_path: Path) -> None:
    """11.8: "catalog file not found" did not say it is resolved relative to the assembly file."""
    (tmp_path / "sub").mkdir()
    path = tmp_path / "sub" / "arm.yaml"
    path.write_text("name: x\ncatalog: cat.yaml\nsequence: [roll_base]\n")
    line = _assert_one_error_line(run_cli("dh", path))
    assert str(tmp_path / "sub" / "cat.yaml") in line and "relative path is resolved from the directory of the assembly file" in line, line


def test_a_catalog_given_as_the_config_is_named_a_catalog() -> None:
    """11.8: ``rmms dh modules_db/rmms.yaml`` said "sequence: missing required field"."""
    line = _assert_one_error_line(run_cli("dh", CATALOG))
    assert "this is a module catalog, not an assembly" in line and "missing required field" not in line, line


def test_help_texts() -> None:
    """11.8: ``import-urdf -h`` missed a verb; ``ik -h`` showed no default for ``--chunk-size``."""
    text = " ".join(run_cli("import-urdf", "-h").stdout.split())
    assert "revolute and continuous joints become revolute joint modules" in text, text
    ik_help = " ".join(run_cli("ik", "-h").stdout.split())
    from rmms_cli.batch.jobs import DEFAULT_CHUNK_SIZE

    assert re.search(rf"--chunk-size N .*?\(default {DEFAULT_CHUNK_SIZE}\)", ik_help), ik_help


def test_written_files_are_reported_alike(tmp_path: Path) -> None:
    """11.8: ``plot`` said "wrote X", ``experiment`` "plot written to X": every command says ``wrote PATH: WHAT``."""
    pytest.importorskip("matplotlib", reason="needs matplotlib (the plot extra)")
    doc = yaml.safe_load((CONFIGS / "experiment_planar_3dof.yaml").read_text())
    doc["catalog"] = str(CATALOG)
    exp = tmp_path / "exp.yaml"
    exp.write_text(yaml.safe_dump(doc))
    runs = {
        "plot": (run_cli("plot", C6, "-o", tmp_path / "arm.png"), tmp_path / "arm.png"),
        "experiment": (run_cli("experiment", "singularity", exp, "--plot", tmp_path / "exp.png"), tmp_path / "exp.png"),
        "import-urdf": (run_cli("import-urdf", CONFIGS / "ur5.urdf", "--tip", "tool0", "-o", tmp_path / "ur5.yaml"), tmp_path / "ur5.yaml"),
        "urdf": (run_cli("urdf", C6, "-o", tmp_path / "a.urdf"), tmp_path / "a.urdf"),
        "hrdf": (run_cli("hrdf", CONFIGS / "hebi_x5_4dof.yaml", "-o", tmp_path / "a.hrdf"), tmp_path / "a.hrdf"),
        "import-hrdf": (run_cli("import-hrdf", CONFIGS / "hebi" / "x_series_6dof.hrdf", "-o", tmp_path / "x.yaml"), tmp_path / "x.yaml"),
    }
    for what, (result, out) in runs.items():
        assert result.exit_code == 0, (what, result)
        assert re.search(rf"^wrote {re.escape(str(out))}: \S", result.stderr, re.M), (what, result.stderr)
        assert "written to" not in result.stderr, (what, result.stderr)
