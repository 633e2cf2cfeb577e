"""A search proposes only sequences whose neighbours mate (issue 22, "Interfaces").

* The space (counting, enumeration, sampling) against brute force: every code of every length,
  kept when it obeys the rules and every neighbouring pair is accepted by the mating table.
* End to end, over small random catalogs with ``interfaces`` and a ``mates`` rule: every sequence
  the exhaustive and the evolutionary search propose (each one folded into an arm, scored or
  not, and each line of the output) passes :func:`rmms_cli.modular.interfaces.find_mismatch` under
  the rule read back from the catalog file by :func:`rmms_cli.formats.yaml_schema.read_catalog`.
"""

from __future__ import annotations

import itertools
import json
import random

import numpy as np
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from rmms_cli.design.executors import InlineExecutor
from rmms_cli.design.records import to_record
from rmms_cli.design.search import Search
from rmms_cli.design.space import ModuleOption, SearchSpace, load_search
from rmms_cli.design.strategies import mutate
from rmms_cli.errors import RmmsInputError
from rmms_cli.formats.yaml_schema import read_catalog
from rmms_cli.modular.assembly import JointModule, LinkModule
from rmms_cli.modular.interfaces import find_mismatch
from tests.design.tiny import write_targets

TYPES = ["A", "B", "C"]


@settings(max_examples=150, deadline=None)
@given(data=st.data())
def test_the_space_counts_enumerates_and_samples_exactly_the_mating_sequences(data):
    n = data.draw(st.integers(1, 4), label="options")
    joint = data.draw(st.lists(st.booleans(), min_size=n, max_size=n), label="is joint")
    opts = tuple(
        ModuleOption(name=f"m{k}", module=JointModule(name=f"m{k}", joint="revolute", Jo=np.eye(4), Ju=np.eye(4)))
        if joint[k] else ModuleOption(name=f"m{k}", module=LinkModule(name=f"m{k}", L=np.eye(4)))
        for k in range(n)
    )
    M = np.array(data.draw(st.lists(st.lists(st.booleans(), min_size=n, max_size=n), min_size=n, max_size=n), label="mates"))
    S = data.draw(st.integers(1, 2), label="twists")
    jmin = data.draw(st.integers(1, 2))
    jmax = jmin + data.draw(st.integers(0, 1))
    first = frozenset(data.draw(st.sets(st.integers(0, n - 1), min_size=1), label="first"))
    last = frozenset(data.draw(st.sets(st.integers(0, n - 1), min_size=1), label="last"))
    max_modules = data.draw(st.integers(1, 4))
    space = SearchSpace(options=opts, sigmas=tuple(float(s) for s in range(S)), joints=(jmin, jmax), max_modules=max_modules,
                        first=first, last=last, mates=M)

    def obeys(code):  # the rules written out again, independently of the space
        o = [e // S for e in code]
        return (len(o) <= max_modules and o[0] in first and o[-1] in last and jmin <= sum(joint[k] for k in o) <= jmax
                and all(M[a, b] for a, b in zip(o, o[1:])))

    brute = [c for length in range(1, max_modules + 1) for c in itertools.product(range(n * S), repeat=length) if obeys(c)]
    assert list(space.enumerate()) == brute
    assert space.count() == len(brute)
    assert all(space.is_valid(c) == obeys(c) for length in range(1, 3) for c in itertools.product(range(n * S), repeat=length))
    if brute:
        rnd = random.Random(data.draw(st.integers(0, 2**32 - 1), label="seed"))
        for _ in range(10):
            code = space.sample(rnd)
            assert obeys(code)
            child = mutate(space, code, rnd)
            assert space.is_valid(child) == obeys(child)


def _catalog(draw) -> dict:
    """A catalog of 2 to 5 modules with random interface types and a random (closed) mates rule."""
    mates = {t: sorted(draw(st.sets(st.sampled_from(TYPES), min_size=1))) for t in TYPES}
    listed = set().union(*map(set, mates.values()))
    for t in TYPES:  # every input type is listed for some output (the rule's types are closed)
        if t not in listed:
            mates[TYPES[0]].append(t)
    modules = {}
    n = draw(st.integers(2, 5))
    for k in range(n):
        faces = {"in": draw(st.sampled_from(TYPES)), "out": draw(st.sampled_from([*TYPES, "none"]))}
        if k == 0 or draw(st.booleans()):
            axis = draw(st.sampled_from(["", " Rot(x, -90)"]))
            modules[f"j{k}"] = {"kind": "joint", "joint": "revolute", "Jo": f"Trans(0, 0, 0.05){axis}", "Ju": "Trans(0, 0, 0.05)",
                                "limits": [-170, 170], "interfaces": faces}
        else:
            modules[f"l{k}"] = {"kind": "link", "L": "Trans(0, 0, 0.1)", "interfaces": faces}
    return {"units": {"length": "m", "angle": "deg"}, "mates": mates, "modules": modules}


@settings(max_examples=12, deadline=None)
@given(data=st.data(), strategy=st.sampled_from(["exhaustive", "evolutionary"]))
def test_every_sequence_the_search_emits_mates(tmp_path_factory, data, strategy):
    tmp = tmp_path_factory.mktemp("mates")
    catalog = _catalog(data.draw)
    (tmp / "catalog.yaml").write_text(yaml.safe_dump(catalog, sort_keys=False), encoding="utf-8")
    T = np.eye(4)[None].repeat(2, axis=0)
    T[0, :3, 3] = [0.0, 0.0, 0.2]
    T[1, :3, 3] = [0.1, 0.0, 0.15]
    write_targets(tmp / "targets.csv", T)
    doc = {"catalog": "catalog.yaml", "task": {"targets": "targets.csv", "task": "position"},
           "space": {"joints": [1, 2], "max_modules": 4, "sigmas": [0, 90]}, "ik": {"restarts": 1}}
    (tmp / "search.yaml").write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
    try:
        problem = load_search(tmp / "search.yaml")
    except RmmsInputError as exc:  # a random rule can leave no mating sequence: the reader says so (exit 2)
        assert "no sequence obeys the rules" in str(exc) and "interfaces" in str(exc)
        return
    rules = read_catalog(tmp / "catalog.yaml").rules
    lines = []
    search = Search(problem, InlineExecutor(), k=3, strategy=strategy, budget=15,
                    on_records=lambda pairs: lines.extend(to_record(problem, a.code, r, a.duplicates) for a, r in pairs))
    try:
        search.run()
    finally:
        search.executor.close()
    proposed = list(search.digest_of)
    assert proposed
    for code in proposed:
        modules = [s.module for s in problem.space.stages(code)]
        assert find_mismatch(rules, modules) is None, problem.compact(code)
    for line in lines:
        names = [s["module"] for s in line["sequence"]]
        modules = [problem.space.options[[o.name for o in problem.space.options].index(nm)].module for nm in names]
        assert find_mismatch(rules, modules) is None, names
    if strategy == "exhaustive":  # exactly the mating sequences were proposed: the brute-force count of them
        opts = problem.space.options
        S = problem.space.n_sigmas
        every = [c for length in range(1, 5) for c in itertools.product(range(len(opts) * S), repeat=length)
                 if 1 <= sum(opts[e // S].is_joint for e in c) <= 2 and find_mismatch(rules, [opts[e // S].module for e in c]) is None]
        assert sorted(proposed) == sorted(every)


def test_every_write_top_file_of_a_hebi_search_is_accepted_by_rmms_hrdf(tmp_path):
    """The shipped HEBI search (evolutionary, brackets and links between the actuators): every line of -o mates under
    HEBI's rule, and every --write-top file is written as HRDF by rmms hrdf."""
    from tests.conftest import REPO, run_cli

    out = tmp_path / "all.jsonl"
    r = run_cli("search", REPO / "configs" / "search_hebi.yaml", "--budget", "40", "--top", "3", "--workers", "1",
                "-o", out, "--write-top", "3", tmp_path / "top")
    assert r.exit_code in (0, 3), r
    rules = read_catalog(REPO / "modules_db" / "hebi.yaml").rules
    catalog = read_catalog(REPO / "modules_db" / "hebi.yaml").modules
    lines = [json.loads(line) for line in out.read_text(encoding="utf-8").splitlines()]
    assert len(lines) >= 40
    import re

    text = " ".join((r.stdout + r.stderr).split())
    titled = re.search(r"best 3 of (\d+) arms evaluated", text)
    summed = re.search(r"evaluated (\d+) arms:", text)
    assert titled and summed and titled.group(1) == summed.group(1), text  # the title counts the arms evaluated
    for line in lines:
        assert find_mismatch(rules, [catalog[s["module"]] for s in line["sequence"]]) is None, line["sequence"]
    written = sorted((tmp_path / "top").glob("*.yaml"))
    assert len(written) == 3
    for path in written:
        h = run_cli("hrdf", path, "-o", path.with_suffix(".hrdf"))
        assert h.exit_code == 0, h
        assert path.with_suffix(".hrdf").read_text(encoding="utf-8").lstrip().startswith("<")
