"""Every encoding an XML declaration can name is read or refused with one line (issue 20: no traceback).

A codec may fail in ways other than ``UnicodeDecodeError``: punycode and idna raise a plain
``UnicodeError`` without a position. Whatever Python's codec registry holds, a declared encoding
gives text or an :class:`~rmms_cli.errors.RmmsInputError` naming the file, and through the command
line exit 2 with one line.
"""

from __future__ import annotations

import encodings.aliases

import pytest

from rmms_cli.errors import RmmsInputError
from rmms_cli.formats.xml_reader import decode_xml
from tests.conftest import run_cli

BODY = '<robot name="r"><link name="a"/><link name="b"/><joint name="j" type="revolute"><parent link="a"/>' \
       '<child link="b"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>\n'
CODECS = sorted(set(encodings.aliases.aliases.values()) | {"punycode", "idna", "unicode_escape", "raw_unicode_escape"})


@pytest.mark.parametrize("codec", CODECS)
def test_every_declared_codec_decodes_or_is_one_input_error(codec: str) -> None:
    raw = f'<?xml version="1.0" encoding="{codec}"?>\n{BODY}'.encode("ascii")
    try:
        text = decode_xml(raw, "arm.urdf")
    except RmmsInputError as exc:
        assert exc.source == "arm.urdf" and "\n" not in str(exc)
    else:
        assert isinstance(text, str)


def test_punycode_declared_is_exit_2_with_one_line(tmp_path) -> None:
    """punycode cannot decode '<': before, a plain UnicodeError escaped as a traceback."""
    path = tmp_path / "arm.urdf"
    path.write_bytes(f'<?xml version="1.0" encoding="punycode"?>\n{BODY}'.encode("ascii"))
    result = run_cli("dh", path)
    assert result.exit_code == 2, result
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0] and "PUNYCODE" in lines[0], lines
