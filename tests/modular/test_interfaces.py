"""The mating rule of :mod:`rmms_cli.modular.interfaces` (issue 22) against a brute-force reading of its definition.

The oracle, written here from the rule's four sentences: no module follows one without output; an
untyped end (or no declared rule) mates with anything; otherwise the upper input type must be listed
for the lower output type. Random rules and random modules: every function agrees with it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmms_cli.errors import RmmsInputError
from rmms_cli.modular.interfaces import (
    ANY_TO_ANY,
    UNTYPED,
    Interfaces,
    MatingRules,
    check_sequence,
    find_mismatch,
    interfaces_of,
    mate_matrix,
    modules_mate,
    pair_mismatch,
    undeclared_type,
)

TYPES = ["A", "B", "C", "D"]


@dataclass(frozen=True)
class _Module:
    name: str
    interfaces: Interfaces | None


def _oracle(mates: dict[str, set[str]] | None, lo: Interfaces | None, up: Interfaces | None) -> bool:
    lo = lo or Interfaces()
    up = up or Interfaces()
    if lo.end:
        return False
    if mates is None or lo.output is None or up.input is None:
        return True
    return up.input in mates.get(lo.output, set())


_type = st.one_of(st.none(), st.sampled_from(TYPES))
interfaces = st.one_of(
    st.none(),
    st.builds(lambda i, o: Interfaces(input=i, output=o), _type, _type),
    st.builds(lambda i: Interfaces(input=i, end=True), _type),
)
rules = st.one_of(st.none(), st.dictionaries(st.sampled_from(TYPES), st.sets(st.sampled_from(TYPES)), max_size=4))
modules = st.lists(st.builds(_Module, st.sampled_from(["m1", "m2", "m3"]), interfaces), min_size=0, max_size=8)


@settings(max_examples=300, deadline=None)
@given(mates=rules, mods=modules)
def test_every_function_agrees_with_the_rule(mates, mods):
    r = ANY_TO_ANY if mates is None else MatingRules(mates)
    ok = [[_oracle(mates, a.interfaces, b.interfaces) for b in mods] for a in mods]
    M = mate_matrix(r, mods)
    assert M.shape == (len(mods), len(mods)) and M.dtype == bool
    assert M.tolist() == ok
    assert all(modules_mate(r, a, b) == ok[i][j] for i, a in enumerate(mods) for j, b in enumerate(mods))
    first = next((k for k in range(len(mods) - 1) if not ok[k][k + 1]), None)
    bad = find_mismatch(r, mods)
    if first is None:
        assert bad is None
        check_sequence(r, mods)
    else:
        assert bad is not None and bad.index == first
        assert (bad.lower, bad.upper) == (mods[first].name, mods[first + 1].name)
        assert (bad.lower_interfaces, bad.upper_interfaces) == (interfaces_of(mods[first]), interfaces_of(mods[first + 1]))
        with pytest.raises(RmmsInputError) as info:
            check_sequence(r, mods, source="f.yaml", key_path="sequence")
        assert info.value.message == bad.message()
        assert f"module {first + 2} ({mods[first + 1].name}, " in bad.message()
        assert f"cannot follow module {first + 1} ({mods[first].name}, " in bad.message()


@given(mates=rules, a=interfaces, b=interfaces)
def test_pair_mismatch_is_none_exactly_when_they_mate(mates, a, b):
    r = ANY_TO_ANY if mates is None else MatingRules(mates)
    bad = pair_mismatch(r, _Module("lo", a), _Module("up", b), index=4)
    assert (bad is None) == _oracle(mates, a, b)
    if bad is not None:
        assert bad.index == 4 and bad.message().startswith("module 6 (up, ")


def test_any_to_any_mates_everything_but_after_an_end():
    mods = [_Module("a", Interfaces("X", "Y")), _Module("b", None), _Module("c", Interfaces("Q", "Z"))]
    assert mate_matrix(ANY_TO_ANY, mods).all()
    end = _Module("tip", Interfaces(input="X", end=True))
    assert not mate_matrix(ANY_TO_ANY, [end, *mods])[0].any()
    assert not ANY_TO_ANY.declared and MatingRules({}).declared


def test_messages_name_both_stages_and_types():
    r = MatingRules({"Y": {"Z"}})
    bad = find_mismatch(r, [_Module("a", Interfaces("X", "Y")), _Module("b", Interfaces("W", "Y"))])
    assert bad is not None
    assert bad.message() == ("module 2 (b, input W) cannot follow module 1 (a, output Y): "
                             "the catalog's mates do not list input W for output Y")
    bad = find_mismatch(r, [_Module("g", Interfaces(end=True)), _Module("b", None)])
    assert bad is not None
    assert bad.message() == ("module 2 (b, untyped input) cannot follow module 1 (g, no output): "
                             "g has no output connector (out: none), nothing can be mounted after it")


def test_undeclared_types_are_found_only_under_a_rule():
    mods = [_Module("a", Interfaces("X", "Y")), _Module("b", Interfaces("Z", "Y"))]
    assert undeclared_type(ANY_TO_ANY, mods) is None
    assert undeclared_type(MatingRules({"Y": {"X", "Z"}}), mods) is None
    assert undeclared_type(MatingRules({"Y": {"X"}}), mods) == ("b", "in", "Z")
    assert undeclared_type(MatingRules({"W": {"X", "Z"}}), mods) == ("a", "out", "Y")


def test_an_end_has_no_output_type_and_untyped_is_the_default():
    with pytest.raises(ValueError, match="no output type"):
        Interfaces(output="X", end=True)
    assert interfaces_of(object()) == UNTYPED == Interfaces()
    assert mate_matrix(ANY_TO_ANY, []).shape == (0, 0)
    assert np.array_equal(mate_matrix(MatingRules({"Y": set()}), [_Module("a", Interfaces("X", "Y"))] * 2), np.zeros((2, 2), bool))
