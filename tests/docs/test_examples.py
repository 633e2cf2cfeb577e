"""Every console example of README.md and docs/*.md runs as shown (see tests/docs/transcripts.py for the rules)."""

from __future__ import annotations

import subprocess

import pytest
from sybil.example import SybilFailure

from tests.docs.transcripts import REPO, SYBIL, documents, lines_match, output_matches, parse_console


def _tracked_files() -> list[str]:
    """The files git tracks in this checkout (empty outside a git checkout)."""
    try:
        out = subprocess.run(["git", "ls-files", "-z"], cwd=REPO, capture_output=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return []
    return [name for name in out.decode().split("\0") if name]


def changed_tracked_files(scratch) -> list[str]:
    """Tracked files whose copy in the scratch directory differs from the checkout (or is gone)."""
    changed = []
    for name in _tracked_files():
        src, dst = REPO / name, scratch / name
        if src.is_file() and (not dst.is_file() or dst.read_bytes() != src.read_bytes()):
            changed.append(name)
    return changed


@pytest.mark.parametrize("path", documents(), ids=lambda p: p.name)
def test_document_examples_run_as_shown(path):
    document = SYBIL.parse(path)
    failures = []
    for example in document:
        try:
            example.evaluate()
        except SybilFailure as exc:
            failures.append(str(exc.result) if exc.result else str(exc))
    assert not failures, "\n\n".join(failures)
    scratch = getattr(document, "namespace", {}).get("_scratch")
    if scratch is not None:
        # the examples write to new names: running a page as a user would must not change the repository
        assert not changed_tracked_files(scratch), f"the examples of {path.name} change tracked files: {changed_tracked_files(scratch)}"


def test_a_changed_tracked_file_is_seen(tmp_path):
    """The check above itself: a tracked file changed in a scratch copy is reported."""
    names = [n for n in _tracked_files() if n.endswith(".md")][:1]
    if not names:
        pytest.skip("not in a git checkout: no tracked files to compare")
    (tmp_path / names[0]).parent.mkdir(parents=True, exist_ok=True)
    (tmp_path / names[0]).write_bytes((REPO / names[0]).read_bytes() + b"x")
    assert names[0] in changed_tracked_files(tmp_path)


def test_numbers_may_differ_in_the_last_digit_only():
    assert lines_match("position (m):  0.434632  0.441421", "position (m):  0.434633  0.441421")
    assert not lines_match("position (m):  0.434632", "position (m):  0.434642")
    assert lines_match('{"q": [-2.6158030132915338]}', '{"q": [-2.6158030132915342]}')
    assert not lines_match('{"q": [-2.6158030132915338]}', '{"q": [-2.6158031132915338]}')
    assert lines_match('"position_error": 3.455007418962379e-08', '"position_error": 3.4550074226698494e-08')
    assert not lines_match('"position_error": 3.455007418962379e-08', '"position_error": 3.455007418962379e-06')
    assert not lines_match("iterations:  10", "iterations:  12")
    assert lines_match("Done: 3 rows in 1.25 s (2400 rows/s)", "Done: 3 rows in 0.91 s (3300 rows/s)")
    assert not lines_match("Done: 3 rows", "Done: 4 rows")


def test_ellipsis_lines_and_trailing_spaces():
    assert output_matches(["a", "...", "d"], ["a", "b", "c", "d"])
    assert output_matches(["a", "...", "b"], ["a", "b"])
    assert not output_matches(["a", "...", "d"], ["a", "b", "c"])
    assert output_matches(["title   "], ["title"])
    assert not output_matches(["a", "b"], ["a", "b", "c"])


def test_transcripts_parse_commands_and_their_output():
    t = parse_console("$ rmms dh x.yaml\nline 1\nline 2\n$ echo $?\n2\n")
    assert [c.command for c in t] == ["rmms dh x.yaml", "echo $?"]
    assert t[0].expected == ["line 1", "line 2"] and t[1].expected == ["2"]
    with pytest.raises(ValueError):
        parse_console("output first\n$ rmms dh\n")
