"""The README is a user's guide of at most 400 lines whose stated test time is a measurement (issue 21).

The time must say what was run, for how many tests, on which machine and when (the measurement rule of
the project): a bare "a few minutes" is not one.
"""

from __future__ import annotations

import re
from pathlib import Path

README = Path(__file__).resolve().parents[2] / "README.md"


def test_the_readme_is_at_most_400_lines() -> None:
    lines = README.read_text(encoding="utf-8").splitlines()
    assert len(lines) <= 400, f"README.md has {len(lines)} lines; developer material belongs in CONTRIBUTING.md"


def test_the_stated_test_time_is_a_dated_measurement_on_a_named_machine() -> None:
    text = " ".join(README.read_text(encoding="utf-8").split())
    m = re.search(r"`pytest` step took (\d+) s, ([\d.]+) min, for ([\d,]+) tests: `\.ci/run` on a fresh clone, "
                  r"(\d{4}-\d{2}-\d{2}) \d{2}:\d{2} UTC, ([^;)]*core[^;)]*)", text)
    assert m, "README.md does not state the measured time of its test command (seconds, minutes, tests, date, machine)"
    seconds, minutes = int(m.group(1)), float(m.group(2))
    assert abs(minutes * 60 - seconds) < 60, (minutes, seconds)
