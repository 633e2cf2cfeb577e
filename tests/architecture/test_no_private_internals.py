"""No compatibility layer and no private numba internals anywhere outside the tests (issue 19).

The unreleased-layout import hook (a ``_compat`` module) is gone, and the compiled backend uses only numba's
public options and cache API: the private reference-counting switch and the cache-index internals are named
nowhere in the package, the docs, the benchmarks or the project files.
"""

from __future__ import annotations

from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
#: Spelled in pieces so that this file does not name them itself.
FORBIDDEN = ["_" + "compat", "_" + "nrt", "_" + "index_key", "_" + "load_index"]
SUFFIXES = {".py", ".md", ".toml", ".yml", ".yaml", ".txt", ".cfg"}


def scanned_files() -> list[Path]:
    roots = [REPO / "src", REPO / "docs", REPO / "benchmarks", REPO / "examples"]
    files = [p for root in roots if root.is_dir() for p in root.rglob("*") if p.suffix in SUFFIXES and p.is_file()]
    files += [p for p in REPO.iterdir() if p.is_file() and p.suffix in SUFFIXES]
    return sorted(files)


def test_no_private_internals_are_named() -> None:
    files = scanned_files()
    assert any(p.name == "compiled.py" for p in files)  # the scan sees the compiled backend
    found = [
        f"{p.relative_to(REPO)}:{n}: {word}"
        for p in files
        for n, line in enumerate(p.read_text(encoding="utf-8", errors="replace").splitlines(), 1)
        for word in FORBIDDEN
        if word in line
    ]
    assert not found, "\n".join(found)
