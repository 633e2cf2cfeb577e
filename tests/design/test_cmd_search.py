"""``rmms search`` on the command line: output keys, exit statuses, dedup in the report, --write-top files,
interrupt + --resume, the Dask scheduler option, and bad search files (exit 2, one line, the key path)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from rmms_cli.design.space import load_search
from tests.conftest import REPO, run_cli
from tests.design.test_search import check_reaches, planted_problem
from tests.design.tiny import write_search, write_targets

PINNED = {"sequence", "joints", "modules", "reach", "manipulability", "margin", "length"}


@pytest.fixture(scope="module")
def job(tmp_path_factory):
    """A planted search file (its targets are FK poses of an arm of its space)."""
    tmp = tmp_path_factory.mktemp("job")
    planted_problem(tmp, 5)
    return tmp / "search.yaml"


def lines_of(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines()]


def key_of(record: dict) -> tuple:
    return tuple((s["module"], round(s["sigma"], 9)) for s in record["sequence"])


def test_json_ranking_keys_and_exit_0(job):
    r = run_cli("search", job, "--top", "3", "--json", "--workers", "1")
    assert r.exit_code == 0, r
    ranked = [json.loads(line) for line in r.stdout.splitlines()]
    assert [x["rank"] for x in ranked] == [1, 2, 3]
    for x in ranked:
        assert PINNED | {"rank"} <= set(x)
        assert all(set(s) >= {"module", "sigma"} and abs(s["sigma"]) <= 2 * np.pi for s in x["sequence"])
        assert 0.0 <= x["reach"] <= 1.0 and x["joints"] == 3 and x["modules"] == len(x["sequence"])
    assert ranked[0]["reach"] == 1.0
    assert "exhaustive search" in r.stderr and "duplicates folded" in r.stderr


def test_table_and_exit_3_when_no_arm_reaches_every_target(tmp_path):
    far = np.eye(4)[None].repeat(2, axis=0)
    far[1, :3, 3] = [5.0, 0.0, 0.0]  # 5 m away: no arm of the space is that long
    path = write_search(tmp_path, far)
    r = run_cli("search", path, "--top", "2", "--workers", "1")
    assert r.exit_code == 3, r
    assert "tiny: best 2 of" in r.stdout and "no arm reaches every target" in r.stderr


def test_two_sequences_one_dh_table_one_result(tmp_path):
    """roll_base + link_200 and link_200 + roll_base are one arm (the link slides along the roll axis), with the
    masses counted too (task.torque): the roll axis is vertical, so gravity loads the joint in neither, and the two
    weigh the same (an arm of other masses is another arm: tests/design/test_torque.py)."""
    T = np.eye(4)
    T[2, 3] = 0.06 + 0.06 + 0.2
    space = {"joints": [1, 1], "max_modules": 2, "modules": ["roll_base", "link_200"], "first": ["roll_base", "link_200"]}
    heavy = write_search(tmp_path, T[None], space=space, objective=["reach", "modules"])
    r = run_cli("search", heavy, "--json", "--workers", "1")
    assert r.exit_code == 0, r
    assert "torque (payload 0 kg)" in r.stderr and "3 sequences (the whole space), 2 distinct arms, 1 duplicates folded" in r.stderr
    path = write_search(tmp_path, T[None], space=space, objective=["reach", "modules"], torque=False)
    out = tmp_path / "out.jsonl"
    r = run_cli("search", path, "--json", "-o", out, "--workers", "1")
    assert r.exit_code == 0, r
    ranked = [json.loads(line) for line in r.stdout.splitlines()]
    written = lines_of(out)
    # three sequences ([roll_base] and the two orders of the pair), two arms: one result for the pair
    assert "3 sequences (the whole space), 2 distinct arms, 1 duplicates folded" in r.stderr
    assert len(written) == 2 and len(ranked) == 2
    pair = [x for x in ranked if x["modules"] == 2]
    assert len(pair) == 1 and pair[0]["duplicates"] == 1 and pair[0]["reach"] == 1.0
    assert [s["module"] for s in pair[0]["sequence"]] == ["roll_base", "link_200"]  # the first in enumeration order


def test_write_top_files_are_assemblies_that_reach_the_targets(job, tmp_path):
    out_dir = tmp_path / "best"
    r = run_cli("search", job, "--top", "3", "--write-top", "2", out_dir, "--workers", "1")
    assert r.exit_code == 0, r
    files = sorted(out_dir.glob("*.yaml"))
    assert [f.name for f in files] == ["tiny_1.yaml", "tiny_2.yaml"]
    problem = load_search(job)
    first = files[0]
    assert run_cli("dh", first).exit_code == 0  # rmms dh reads it as it is
    assert yaml.safe_load(first.read_text())["catalog"] == os.path.relpath(REPO / "modules_db" / "rmms.yaml", out_dir)
    check_reaches(first, problem)


def _cli(*args) -> list[str]:
    return [sys.executable, "-m", "rmms_cli", *map(str, args)]


def _env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _count(path: Path) -> int:
    try:
        return path.read_bytes().count(b"\n")
    except FileNotFoundError:
        return 0


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_interrupt_then_resume_loses_nothing_and_writes_nothing_twice(job, tmp_path, sig):
    ref_out = tmp_path / "ref.jsonl"
    ref = run_cli("search", job, "--json", "-o", ref_out, "--workers", "1")
    assert ref.exit_code == 0, ref
    out = tmp_path / "out.jsonl"
    proc = subprocess.Popen(_cli("search", job, "-o", out, "--workers", "1"), env=_env(), stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while _count(out) < 5:
        assert proc.poll() is None, proc.stderr.read()
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.01)
    proc.send_signal(sig)
    assert proc.wait(timeout=60) == 130
    err = proc.stderr.read()
    assert f"Interrupted by {sig.name}: " in err and "run again with --resume to continue" in err
    raw = out.read_bytes()
    assert raw.endswith(b"\n")  # whole lines only
    done = lines_of(out)
    assert 5 <= len(done) < len(lines_of(ref_out))

    resumed = run_cli("search", job, "--json", "-o", out, "--resume", "--workers", "1")
    assert resumed.exit_code == 0, resumed
    assert f"{len(done)} kept from before (--resume)" in resumed.stderr
    final = lines_of(out)
    keys = [key_of(x) for x in final]
    assert len(keys) == len(set(keys))  # no candidate twice
    assert set(keys) == {key_of(x) for x in lines_of(ref_out)}  # none lost
    assert final[: len(done)] == done  # the kept lines are kept as they were
    assert resumed.stdout == ref.stdout  # the same ranking


def test_resume_refuses_a_file_of_another_search(job, tmp_path):
    out = tmp_path / "out.jsonl"
    out.write_text('{"row": 1, "q": [0, 0, 0]}\n', encoding="utf-8")
    r = run_cli("search", job, "-o", out, "--resume", "--workers", "1")
    assert r.exit_code == 2, r
    assert r.stderr.count("\n") == 1 and "line 1" in r.stderr and "cannot resume" in r.stderr
    assert out.read_text() == '{"row": 1, "q": [0, 0, 0]}\n'  # untouched


def test_scheduler_runs_the_same_search_on_a_dask_cluster(job):
    distributed = pytest.importorskip("distributed", reason="the Dask tests need the 'distributed' extra (pip install '.[distributed]')")
    local = run_cli("search", job, "--json", "--top", "5", "--workers", "1")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=":0") as cluster:
        remote = run_cli("search", job, "--json", "--top", "5", "--scheduler", cluster.scheduler_address)
    assert remote.exit_code == local.exit_code == 0, remote
    assert remote.stdout == local.stdout
    assert "dask" in remote.stderr


def test_scheduler_that_is_not_there_exits_2(job):
    pytest.importorskip("distributed", reason="needs the 'distributed' extra")
    r = run_cli("search", job, "--scheduler", "tcp://127.0.0.1:9", "--connect-timeout", "1", "--top", "1")
    assert r.exit_code == 2, r
    assert r.stderr.count("\n") == 1 and "--scheduler" in r.stderr


# ----------------------------------------------------------------------------------------------
# Bad search files: exit 2, one line, file and key path


def _bad(tmp_path, mutate) -> tuple[Path, str]:
    write_targets(tmp_path / "targets.csv", np.eye(4)[None])
    doc = {
        "catalog": str(REPO / "modules_db" / "rmms.yaml"),
        "task": {"targets": "targets.csv", "task": "position"},
        "space": {"joints": [1, 2], "max_modules": 3, "modules": ["roll_base", "pivot_a", "link_200"], "sigmas": [0, 90]},
        "objective": ["reach", "modules"],
    }
    mutate(doc)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
    return path, run_cli("search", path, "--workers", "1")


@pytest.mark.parametrize(
    "mutate, key_path, words",
    [
        (lambda d: d["space"]["modules"].append("roll_bse"), "space.modules[3]", "roll_bse"),
        (lambda d: d["space"].update(joints=[3, 2]), "space.joints", "greater than max"),
        (lambda d: d["task"].update(targets="nowhere.csv"), "task.targets", "not found"),
        (lambda d: d["space"]["sigmas"].append("ninety"), "space.sigmas[2]", "ninety"),
        (lambda d: d.update(objective=["reach", "speed"]), "objective[1]", "speed"),
        (lambda d: d["space"].update(extra=1), "space", "extra"),
        (lambda d: d.update(objective=["mass"], modules={"link_200": {"kind": "link", "L": "Trans(0, 0, 0.2)"}}), "objective[0]", "mass"),
        (lambda d: d["space"].update(first=["link_400"]), "space.first[0]", "link_400"),
        (lambda d: d["space"].update(max_modules=10**9), "space.max_modules", "max_modules"),
        (lambda d: d["space"].update(params={"pivot_a.extension": [0.1]}), "space.params.pivot_a.extension", "not a parametric module"),
    ],
)
def test_bad_search_file_exits_2_with_the_key_path(tmp_path, mutate, key_path, words):
    path, r = _bad(tmp_path, mutate)
    assert r.exit_code == 2, r
    assert r.stdout == ""
    assert r.stderr.count("\n") == 1, r.stderr
    assert str(path) in r.stderr and key_path in r.stderr and words in r.stderr, r.stderr
    assert "Traceback" not in r.stderr


def test_a_local_search_never_imports_dask(job):
    code = (
        "import sys\n"
        "from rmms_cli.cli import main\n"
        "try:\n"
        f"    main(['search', {str(job)!r}, '--top', '1', '--workers', '1'])\n"
        "except SystemExit as exc:\n"
        "    print('exit', exc.code, file=sys.stderr)\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('dask', 'distributed')), file=sys.stderr)\n"
    )
    p = subprocess.run([sys.executable, "-c", code], env=_env(), capture_output=True, text=True, timeout=300)
    assert p.stderr.strip().splitlines()[-2:] == ["exit 0", "[]"], p.stderr


def test_scheduler_without_the_extra_exits_2_naming_it(job, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # `import distributed` raises ImportError
    r = run_cli("search", job, "--scheduler", "tcp://127.0.0.1:8786", "--top", "1")
    assert r.exit_code == 2, r
    assert r.stderr.count("\n") == 1 and "[distributed]" in r.stderr
