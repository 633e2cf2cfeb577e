"""Shared test helpers: paths and a CLI runner that reports exit status and both streams (random joint values:
:mod:`tests.support`). Under CI, the tests run against the installed package."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from click.testing import CliRunner

import rmms_cli
from rmms_cli.cli import main

REPO = Path(__file__).resolve().parent.parent
CONFIGS = REPO / "configs"
CATALOG = REPO / "modules_db" / "rmms.yaml"
DATA = Path(__file__).resolve().parent / "data"

# CI installs the package (``pip install '.[test]'``, not editable) and must test that copy: what users get,
# with its package data. The src layout keeps the repository from shadowing it; this says so if it ever does.
if os.environ.get("CI"):
    assert "site-packages" in rmms_cli.__file__, f"CI must test the installed rmms_cli, not {rmms_cli.__file__}"


def assembly_files(directory: Path) -> list[Path]:
    """The assembly YAML files of a folder: every ``*.yaml`` but the search files of ``rmms search`` (``search_*.yaml``)."""
    return sorted(p for p in directory.glob("*.yaml") if not p.name.startswith("search_"))


class CliResult:
    def __init__(self, result):
        self.exit_code = result.exit_code
        self.stdout = result.stdout
        self.stderr = result.stderr
        self.exception = result.exception

    def __repr__(self) -> str:
        return f"CliResult(exit={self.exit_code}, stdout={self.stdout[-500:]!r}, stderr={self.stderr[-500:]!r})"


def run_cli(*args: str, input: str | None = None) -> CliResult:
    """Run ``rmms ARGS`` in-process; a Python exception escaping the command fails the test's assertions."""
    runner = CliRunner()
    result = runner.invoke(main, [str(a) for a in args], input=input, catch_exceptions=True)
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        import traceback

        tb = "".join(traceback.format_exception(result.exception))
        raise AssertionError(f"rmms {' '.join(map(str, args))} raised instead of exiting cleanly:\n{tb}")
    return CliResult(result)


@pytest.fixture
def cli():
    return run_cli
