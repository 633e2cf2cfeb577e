"""Text from a user's file is written as text by every writer (issue 20): no raw control character in any output file.

A name with an escape sequence and a bell (``arm\\e[31mred\\x07``) goes through the URDF, the HRDF, the assembly
YAML of ``import-urdf`` and ``import-hrdf``, and a search's ``--write-top`` file (name and comment): each file
holds the name spelled with escapes (``\\x1b``), never the raw bytes, and is read back by rmms.
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest

from tests.conftest import CONFIGS, REPO, run_cli

HOSTILE = "arm\\e[31mred\\x07"  # YAML double-quoted escapes: ESC [ 3 1 m ... BEL
RAW = re.compile(rb"[\x00-\x08\x0b-\x1f\x7f]")


def _renamed(src: Path, dst: Path, catalog: str) -> Path:
    lines = []
    for line in src.read_text().splitlines():
        if line.startswith("name:"):
            line = f'name: "{HOSTILE}"'
        elif line.startswith("catalog:"):
            line = f"catalog: {catalog}"
        lines.append(line)
    dst.write_text("\n".join(lines) + "\n")
    return dst


def _clean_text(path: Path) -> bytes:
    data = path.read_bytes()
    assert not RAW.search(data), (path.name, RAW.search(data))
    assert b"\\x1b" in data or b"\\\\x1b" in data, path.name  # the name is there, spelled as text
    return data


@pytest.fixture
def ws(tmp_path: Path) -> Path:
    shutil.copy(REPO / "modules_db" / "rmms.yaml", tmp_path / "cat.yaml")
    shutil.copy(REPO / "modules_db" / "hebi.yaml", tmp_path / "hebicat.yaml")
    _renamed(CONFIGS / "rmms_6dof.yaml", tmp_path / "arm.yaml", "cat.yaml")
    _renamed(CONFIGS / "hebi_x5_4dof.yaml", tmp_path / "hebi.yaml", "hebicat.yaml")
    return tmp_path


def test_urdf_and_its_import_write_the_name_as_text(ws: Path) -> None:
    assert run_cli("urdf", ws / "arm.yaml", "-o", ws / "a.urdf").exit_code == 0
    _clean_text(ws / "a.urdf")
    assert run_cli("import-urdf", ws / "a.urdf", "-o", ws / "b.yaml").exit_code == 0
    _clean_text(ws / "b.yaml")
    assert run_cli("dh", ws / "b.yaml").exit_code == 0  # what was written reads back


def test_hrdf_and_its_import_write_the_name_as_text(ws: Path) -> None:
    res = run_cli("hrdf", ws / "hebi.yaml", "-o", ws / "kit.hrdf")
    assert res.exit_code == 0, res
    assert not RAW.search((ws / "kit.hrdf").read_bytes())  # (HRDF has no robot name; its comment may hold it)
    assert run_cli("import-hrdf", ws / "kit.hrdf", "-o", ws / "kit.yaml").exit_code == 0
    assert not RAW.search((ws / "kit.yaml").read_bytes())
    assert run_cli("dh", ws / "kit.yaml").exit_code == 0


def test_a_search_name_is_written_as_text_in_write_top_files(ws: Path) -> None:
    shutil.copy(CONFIGS / "search_tiny_targets.csv", ws / "t.csv")
    text = (CONFIGS / "search_tiny.yaml").read_text()
    text = text.replace("name: tiny", f'name: "{HOSTILE}"').replace("catalog: ../modules_db/rmms.yaml", "catalog: cat.yaml")
    (ws / "s.yaml").write_text(text.replace("targets: search_tiny_targets.csv", "targets: t.csv"))
    res = run_cli("search", ws / "s.yaml", "--workers", "1", "--top", "2", "--write-top", "2", ws / "top")
    assert res.exit_code == 0, res
    files = sorted((ws / "top").iterdir())
    assert len(files) == 2 and all("/" not in f.name and not RAW.search(f.name.encode()) for f in files)
    for f in files:
        _clean_text(f)
        assert run_cli("dh", f).exit_code == 0  # rmms reads the file it said it wrote
