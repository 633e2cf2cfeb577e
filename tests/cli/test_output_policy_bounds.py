"""Every resource has a bound (issue 20): ``rmms track --plot`` keeps a bounded series, not every row."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmms_cli.cli import cmd_track
from rmms_cli.cli.cmd_track import PlotSeries
from tests.conftest import CONFIGS, REPO, run_cli

finite = st.floats(min_value=0.0, max_value=1e3, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(values=st.lists(st.tuples(finite, finite, finite), max_size=300), limit=st.sampled_from([2, 4, 8, 16, 64]))
def test_the_plot_series_is_bounded_and_keeps_each_buckets_extremes(values, limit) -> None:
    series = PlotSeries(limit)
    for v in values:
        series.add_values(*v)
    n = len(values)
    assert series.count == n
    assert len(series.first) <= limit
    # the stride is the smallest power of two that fits the sub-steps into the points
    stride = 1
    while math.ceil(n / stride) > limit:
        stride *= 2
    assert series.stride == stride
    assert series.first == list(range(0, n, stride))
    V = np.array(values, dtype=float).reshape(-1, 3)
    for k, start in enumerate(series.first):  # each point: the extremes of its bucket of sub-steps (numpy over the bucket)
        bucket = V[start:start + stride]
        assert series.omega[k] == bucket[:, 0].min()
        assert series.lam[k] == bucket[:, 1].max()
        assert series.step[k] == bucket[:, 2].max()


@pytest.mark.parametrize("limit", [0, 3, -2])
def test_a_bad_limit_is_refused(limit) -> None:
    with pytest.raises(ValueError):
        PlotSeries(limit)


def test_track_plot_draws_a_bounded_series_with_the_extremes_of_the_rows(tmp_path, monkeypatch) -> None:
    pytest.importorskip("matplotlib")
    import rmms_cli.plotting.figures as figures

    drawn = {}

    def render_track(runs, output, *, title, size_px=(900, 800)):
        drawn.update(runs)
        with open(output, "wb") as fh:
            fh.write(b"\x89PNG\r\n\x1a\n")

    monkeypatch.setattr(cmd_track, "MAX_PLOT_POINTS", 16)
    monkeypatch.setattr(figures, "render_track", render_track)
    out, plot = tmp_path / "rows.jsonl", tmp_path / "track.png"
    res = run_cli("track", CONFIGS / "rmms_7dof.yaml", "--path", REPO / "examples" / "path.csv", "--q0", "0 30 0 60 0 45 0",
                  "-o", out, "--plot", plot)
    assert res.exit_code == 0, res
    rows = [json.loads(line) for line in out.read_text().splitlines()]
    assert len(rows) > 16
    s = drawn["sr"]
    assert len(s["omega"]) <= 16 and s["substep"][0] == 0 and np.all(np.diff(s["substep"]) > 0)
    # the extremes of the written rows survive the decimation
    assert s["omega"].min() == min(r["manipulability"] for r in rows)
    assert s["lambda"].max() == max(r["lambda"] for r in rows)
    assert s["step"].max() == max(r["max_joint_step"] for r in rows)
