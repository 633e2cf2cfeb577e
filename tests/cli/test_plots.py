"""rmms plot: geometry of the picture (pure numpy) and the rendered files."""

from __future__ import annotations

import math
import struct
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmms_cli.dh.generation import generate_dh
from rmms_cli.formats.load import load_assembly
from rmms_cli.kinematics.fk import dh_frames
from rmms_cli.modular.assembly import modular_fk
from rmms_cli.plotting.figures import (
    MATPLOTLIB_HINT,
    arm_geometry,
    cube_limits,
    format_q,
    place_labels,
    sample_joint_values,
    workspace_points,
)
from tests.conftest import CONFIGS, DATA, run_cli
from tests.support import random_q

ARMS = ["fig3_3dof.yaml", "rmms_7dof.yaml", "cylindrical_rppr.yaml", "planar_3dof.yaml"]


def _png_size(path) -> tuple[int, int]:
    raw = path.read_bytes()
    assert raw[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG file"
    assert raw[12:16] == b"IHDR"
    return struct.unpack(">II", raw[16:24])


@pytest.mark.parametrize("name", ARMS)
def test_geometry_ends_at_the_modular_fk_tool_point_and_axes_match_dh(name):
    asm = load_assembly(CONFIGS / name)
    chain = asm.chain()
    dh = generate_dh(chain, asm.name)
    rng = np.random.default_rng(7)
    for _ in range(20):
        q = random_q(chain, seed=rng)
        geo = arm_geometry(asm, q)
        T = modular_fk(chain, q)
        np.testing.assert_allclose(geo.points[-1], T[:3, 3], atol=1e-12)
        np.testing.assert_allclose(geo.tool_frame, T, atol=1e-12)
        assert len(geo.segment_kind) == len(geo.points) - 1
        # joint j's drawn axis is the z axis of DH frame j-1 (same line: parallel, and the origin lies on it)
        F = dh_frames(dh, q)
        for j, O in enumerate(geo.joint_frames):
            z_dh, o_dh = F[j, :3, 2], F[j, :3, 3]
            assert abs(abs(O[:3, 2] @ z_dh) - 1.0) < 1e-9
            r = O[:3, 3] - o_dh
            assert np.linalg.norm(r - (r @ z_dh) * z_dh) < 1e-9


def test_workspace_points_are_tool_points_inside_the_limits():
    asm = load_assembly(CONFIGS / "cylindrical_rppr.yaml")
    chain = asm.chain()
    Q = sample_joint_values(chain, 500, np.random.default_rng(0))
    assert np.all(Q >= chain.limits[:, 0]) and np.all(Q <= chain.limits[:, 1])
    pts = workspace_points(chain, 500, seed=0)
    np.testing.assert_allclose(pts, modular_fk(chain, Q)[:, :3, 3], atol=1e-12)
    assert workspace_points(chain, 0).shape == (0, 3)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(*[st.floats(-5, 5)] * 3), min_size=1, max_size=30))
def test_cube_limits_are_equal_and_contain_the_points(pts):
    P = np.array(pts)
    L = cube_limits(P)
    widths = L[:, 1] - L[:, 0]
    assert np.allclose(widths, widths[0]) and widths[0] > 0
    assert np.all(P >= L[:, 0] - 1e-12) and np.all(P <= L[:, 1] + 1e-12)


@settings(max_examples=30, deadline=None)
@given(st.integers(2, 14), st.floats(0, 60))
def test_labels_on_crowded_anchors_do_not_overlap(k, spread):
    rng = np.random.default_rng(k)
    anchors = 500 + spread * rng.standard_normal((k, 2))
    sizes = np.tile([44.0, 15.0], (k, 1))
    off = place_labels(anchors, sizes)
    centres = anchors + off
    for a in range(k):
        for b in range(a + 1, k):
            dx = abs(centres[a, 0] - centres[b, 0])
            dy = abs(centres[a, 1] - centres[b, 1])
            assert dx >= sizes[a, 0] or dy >= sizes[a, 1], (a, b, centres[a], centres[b])


def test_format_q_uses_degrees_and_metres():
    assert format_q([math.pi / 2, 0.25], [False, True]) == "[90°, 0.25 m]"


# ------------------------------------------------------------------------------------------------
# Rendering through the CLI (needs matplotlib, the 'plot' extra)


@pytest.fixture
def mpl():
    return pytest.importorskip("matplotlib")


def test_plot_writes_png_of_the_requested_size(tmp_path, mpl):
    out = tmp_path / "arm.png"
    res = run_cli("plot", CONFIGS / "fig3_3dof.yaml", "--q", "0 30 -45", "-o", out, "--size", "640x480")
    assert res.exit_code == 0, res
    assert _png_size(out) == (640, 480)
    assert out.stat().st_size > 10_000  # a drawing, not an empty canvas
    assert "wrote" in res.stderr


@pytest.mark.parametrize(
    "args",
    [
        ["--frames", "dh"],
        ["--frames", "modules", "--workspace", "300"],
        ["--frames", "none", "--rad", "--q", "0.1 0.2 0.3 0.4 0.5 0.6 0.7", "--view", "30 45"],
    ],
)
def test_plot_options(tmp_path, mpl, args):
    out = tmp_path / "arm.png"
    res = run_cli("plot", CONFIGS / "rmms_7dof.yaml", "-o", out, "--size", "400x400", *args)
    assert res.exit_code == 0, res
    assert _png_size(out) == (400, 400)


def test_plot_frames_option_changes_the_picture(tmp_path, mpl):
    outs = {}
    for frames in ("dh", "none"):
        outs[frames] = tmp_path / f"{frames}.png"
        assert run_cli("plot", CONFIGS / "fig3_3dof.yaml", "-o", outs[frames], "--size", "400x400", "--frames", frames).exit_code == 0
    assert outs["dh"].read_bytes() != outs["none"].read_bytes()


def test_plot_urdf_arm_and_svg(tmp_path, mpl):
    out = tmp_path / "ur5.svg"
    res = run_cli("plot", DATA / "ur5.urdf", "--base", "base_link", "--tip", "tool0", "--q", "0 -60 90 -120 -90 0", "-o", out, "--size", "400x400")
    assert res.exit_code == 0, res
    text = out.read_text()
    assert text.lstrip().startswith("<?xml") and "<svg" in text


def test_plot_limit_warning(tmp_path, mpl):
    res = run_cli("plot", CONFIGS / "fig3_3dof.yaml", "--q", "0 175 0", "-o", tmp_path / "a.png", "--size", "300x300")
    assert res.exit_code == 0
    assert "Warning: joint 2 (pivot_a) = 175 deg is outside its limits" in res.stderr


@pytest.mark.parametrize(
    "args,message",
    [
        (["--q", "1 2"], "--q: expected 3 joint values, got 2"),
        (["--size", "big"], "--size: expected WIDTHxHEIGHT"),
        (["--size", "10x10"], "--size: width and height must be between 200 and 6000"),
        (["--view", "30"], "--view: expected 2 angles"),
    ],
)
def test_plot_bad_options_exit_2(tmp_path, args, message):
    res = run_cli("plot", CONFIGS / "fig3_3dof.yaml", "-o", tmp_path / "a.png", *args)
    assert res.exit_code == 2, res
    assert message in res.stderr


def test_plot_bad_output_exit_2(tmp_path):
    res = run_cli("plot", CONFIGS / "fig3_3dof.yaml", "-o", tmp_path / "a.jpeg")
    assert res.exit_code == 2 and "unknown picture format '.jpeg'" in res.stderr
    res = run_cli("plot", CONFIGS / "fig3_3dof.yaml", "-o", tmp_path / "nodir" / "a.png")
    assert res.exit_code == 2 and "does not exist" in res.stderr


def test_missing_matplotlib_is_a_clear_exit_2(tmp_path, monkeypatch):
    for mod in list(sys.modules):
        if mod == "matplotlib" or mod.startswith(("matplotlib.", "mpl_toolkits")):
            monkeypatch.delitem(sys.modules, mod)
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # makes `import matplotlib` raise ImportError
    out = tmp_path / "a.png"
    res = run_cli("plot", CONFIGS / "fig3_3dof.yaml", "-o", out)
    assert res.exit_code == 2, res
    assert res.stderr.strip() == f"Error: {MATPLOTLIB_HINT}"
    assert "pip install matplotlib" in res.stderr and "pip install '.[plot]'" in res.stderr
    assert not out.exists()


def test_core_commands_do_not_import_matplotlib():
    import subprocess

    code = (
        "import sys; from click.testing import CliRunner; from rmms_cli.cli import main; "
        "r = CliRunner().invoke(main, ['dh', sys.argv[1]]); assert r.exit_code == 0, r.output; "
        "import rmms_cli.plotting.figures, rmms_cli.cli.cmd_plot; "
        "print(any(m.startswith('matplotlib') for m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code, str(CONFIGS / "fig3_3dof.yaml")], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_render_series_writes_png(tmp_path, mpl):
    from rmms_cli.plotting.figures import render_series

    out = tmp_path / "omega.png"
    render_series({"pinv": np.geomspace(1e-1, 1e-3, 50), "sr": np.geomspace(1e-1, 1e-2, 50)}, str(out), title="ω over the path")
    assert _png_size(out) == (900, 500)
