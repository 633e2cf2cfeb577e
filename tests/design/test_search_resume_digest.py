"""``rmms search --resume`` and the digest of the problem carried by every ``-o`` line (issue 20).

A file written for another problem is refused (exit 2, one line naming the part that differs, the
file untouched), one test per part of the digest. The digest is of values, not names: the same
problem in another directory (the catalog a copy with the same bytes) resumes, and finishes with
the ranking of an undisturbed run.
"""

from __future__ import annotations

import csv
import json
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest
import yaml

from rmms_cli.design.records import DIGEST_PARTS
from tests.conftest import CATALOG, run_cli
from tests.design.test_search import planted_problem


def _edit_search(directory: Path, change: Callable[[dict], None]) -> None:
    path = directory / "search.yaml"
    doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    change(doc)
    path.write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")


@pytest.fixture(scope="module")
def ref(tmp_path_factory):
    """A planted search over a local copy of the catalog, and its undisturbed run: (directory, output, --json stdout)."""
    tmp = tmp_path_factory.mktemp("digest")
    planted_problem(tmp, 5)
    shutil.copyfile(CATALOG, tmp / "cat.yaml")
    _edit_search(tmp, lambda d: d.update(catalog="cat.yaml"))
    out = tmp / "ref.jsonl"
    r = run_cli("search", tmp / "search.yaml", "--json", "-o", out, "--workers", "1")
    assert r.exit_code == 0, r
    return tmp, out, r.stdout


def _shift_first_target(directory: Path) -> None:
    path = directory / "targets.csv"
    rows = list(csv.reader(path.read_text(encoding="utf-8").splitlines()))
    col = rows[0].index("m03")  # the x of the position
    rows[1][col] = repr(float(rows[1][col]) + 1e-3)
    path.write_text("\n".join(",".join(r) for r in rows) + "\n", encoding="utf-8")


def _set_task(key: str, value) -> Callable[[Path], None]:
    return lambda d: _edit_search(d, lambda doc: doc["task"].__setitem__(key, value))


#: One change of each part of the problem, the rest left as it was.
CHANGES: dict[str, Callable[[Path], None]] = {
    "catalog": lambda d: (d / "cat.yaml").write_text((d / "cat.yaml").read_text(encoding="utf-8") + "\n# edited\n", encoding="utf-8"),
    "space": lambda d: _edit_search(d, lambda doc: doc["space"].__setitem__("sigmas", [0, 90, 180])),
    "targets": _shift_first_target,
    "task": _set_task("task", "full"),
    "task-payload": _set_task("payload", {"mass": 0.25}),
    "tool": lambda d: _edit_search(d, lambda doc: doc.__setitem__("tool", "Trans(0, 0, 0.05)")),
    "base": lambda d: _edit_search(d, lambda doc: doc.__setitem__("base", "Trans(0, 0, 0.1)")),
    "ik": lambda d: _edit_search(d, lambda doc: doc["ik"].__setitem__("restarts", 11)),
    "objective": lambda d: _edit_search(d, lambda doc: doc.__setitem__("objective", ["reach", "modules", "manipulability"])),
}


def test_every_part_of_the_digest_has_a_change_below():
    assert {name.split("-")[0] for name in CHANGES} == set(DIGEST_PARTS)


@pytest.mark.parametrize("name", list(CHANGES))
def test_resume_of_a_file_of_a_changed_problem_exits_2_naming_the_part(ref, tmp_path, name):
    directory, out, _ = ref
    copy = tmp_path / "job"
    shutil.copytree(directory, copy)
    CHANGES[name](copy)
    target = copy / "out.jsonl"
    before = out.read_bytes()
    target.write_bytes(before)
    r = run_cli("search", copy / "search.yaml", "-o", target, "--resume", "--workers", "1")
    assert r.exit_code == 2, r
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr, r.stderr
    part = name.split("-")[0]
    assert f"its part '{part}' (" in r.stderr and "differs" in r.stderr and "line 1" in r.stderr, r.stderr
    assert target.read_bytes() == before  # untouched


def test_every_line_carries_the_digest_and_the_json_ranking_does_not(ref):
    _, out, stdout = ref
    lines = [json.loads(x) for x in out.read_text(encoding="utf-8").splitlines()]
    assert lines and all(set(x["problem"]) == set(DIGEST_PARTS) for x in lines)
    assert len({json.dumps(x["problem"], sort_keys=True) for x in lines}) == 1
    assert all("problem" not in json.loads(x) for x in stdout.splitlines())


def test_a_file_without_the_digest_is_refused(ref, tmp_path):
    directory, out, _ = ref
    first = json.loads(out.read_text(encoding="utf-8").splitlines()[0])
    del first["problem"]
    target = tmp_path / "old.jsonl"
    target.write_text(json.dumps(first) + "\n", encoding="utf-8")
    r = run_cli("search", directory / "search.yaml", "-o", target, "--resume", "--workers", "1")
    assert r.exit_code == 2 and r.stderr.count("\n") == 1 and "no problem digest" in r.stderr, r


def test_the_same_problem_elsewhere_resumes_to_the_undisturbed_ranking(ref, tmp_path):
    """Moved to another directory (the catalog a copy: same bytes, another path), half the lines kept."""
    directory, out, stdout = ref
    copy = tmp_path / "moved"
    shutil.copytree(directory, copy)
    lines = out.read_text(encoding="utf-8").splitlines(keepends=True)
    half = len(lines) // 2
    assert half >= 3
    target = copy / "out.jsonl"
    target.write_text("".join(lines[:half]), encoding="utf-8")
    r = run_cli("search", copy / "search.yaml", "--json", "-o", target, "--resume", "--workers", "1")
    assert r.exit_code == 0, r
    assert f"{half} kept from before (--resume)" in r.stderr
    assert r.stdout == stdout  # the ranking of the undisturbed run
    done = [json.loads(x)["sequence"] for x in target.read_text(encoding="utf-8").splitlines()]
    assert sorted(map(json.dumps, done)) == sorted(json.dumps(json.loads(x)["sequence"]) for x in lines)
