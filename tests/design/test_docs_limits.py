"""docs/search.md states the limits of ``space.params`` that the search-file reader applies (issue 20: docs that
promised other limits than the code: 64 values and 4096 options against 32 and 1024)."""

from __future__ import annotations

import re

from rmms_cli.design.space import MAX_PARAM_COMBINATIONS, MAX_PARAM_VALUES, MAX_SPACE_OPTIONS
from tests.conftest import REPO


def test_docs_state_the_params_limits_of_the_code() -> None:
    text = " ".join((REPO / "docs" / "search.md").read_text(encoding="utf-8").split())
    m = re.search(r"A parameter may take at most (\d+) values, a module at most (\d+) combinations of them, "
                  r"and a space at most (\d+) module options", text)
    assert m, "docs/search.md no longer states the limits of space.params"
    assert tuple(int(g) for g in m.groups()) == (MAX_PARAM_VALUES, MAX_PARAM_COMBINATIONS, MAX_SPACE_OPTIONS)
