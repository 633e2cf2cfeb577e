"""Pictures of an arm (paper, Figure 3), drawn with matplotlib from :mod:`rmms_cli.plotting.geometry`.

:func:`render_arm` draws the geometry with matplotlib, which is an
optional extra (``pip install matplotlib``, or ``pip install '.[plot]'`` in a clone) imported only when drawing;
it uses the Agg canvas directly, so no GUI backend or global pyplot state is
involved.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from rmms_cli.modular.assembly import Assembly
from rmms_cli.plotting.bodies import Solids, floor_below, scene_solids
from rmms_cli.plotting.geometry import (  # noqa: F401 - re-exported: the drawing's inputs
    ArmGeometry,
    arm_geometry,
    cube_limits,
    format_q,
    plain_text,
    sample_joint_values,
    workspace_points,
)
from rmms_cli.typing import FloatArray

if TYPE_CHECKING:
    from rmms_cli.collision.primitives import Primitive
    from rmms_cli.dh.table import DHTable

#: What ``--frames`` accepts.
FRAME_CHOICES = ("dh", "modules", "both", "none")

#: Message shown when matplotlib is missing.
MATPLOTLIB_HINT = "drawing needs matplotlib, an optional extra: pip install matplotlib (or, from a clone of rmms: pip install '.[plot]')"


class MatplotlibMissing(ImportError):
    """matplotlib cannot be imported (the ``plot`` extra is not installed)."""


def _import_matplotlib() -> tuple[Any, Any, Any]:
    try:
        import matplotlib
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        from mpl_toolkits.mplot3d import Axes3D  # noqa: F401 - registers the 3d projection
    except ImportError as exc:
        raise MatplotlibMissing(MATPLOTLIB_HINT) from exc
    return matplotlib, Figure, FigureCanvasAgg


_AXIS_COLOURS = ("#d62728", "#2ca02c", "#1f77b4")  # x red, y green, z blue
_KIND_STYLE = {
    "link": {"color": "#8a929b", "lw": 6.0, "alpha": 0.8},
    "joint": {"color": "#2a6bb3", "lw": 6.0, "alpha": 0.8},
    "tool": {"color": "#404040", "lw": 2.5, "alpha": 0.9},
    "base": {"color": "#b0b0b0", "lw": 1.5, "ls": ":", "alpha": 0.9},
}
_LABEL_FONT_PT = 8.5



#: Dots per inch of every figure: a size in pixels is size / DPI inches.
DPI = 100


def _figure(size_px: tuple[int, int]) -> tuple[Any, Any]:
    """A matplotlib figure of size_px (width, height) pixels at :data:`DPI`, and its Agg canvas."""
    _, Figure, FigureCanvasAgg = _import_matplotlib()
    fig = Figure(figsize=(size_px[0] / DPI, size_px[1] / DPI), dpi=DPI)
    return fig, FigureCanvasAgg(fig)


def place_labels(
    anchors: ArrayLike,
    sizes: ArrayLike,
    obstacles: ArrayLike | None = None,
    radii: Sequence[float] = (14.0, 24.0, 36.0, 50.0, 66.0, 84.0),
    preferred: ArrayLike | None = None,
    pad: float = 2.0,
) -> FloatArray:
    """Greedy placement of text labels in screen space so that they do not overlap.

    Parameters
    ----------
    anchors
        (K, 2) pixel positions the labels belong to.
    sizes
        (K, 2) width and height of each label in pixels.
    obstacles
        (M, 2) pixel positions a label should not cover (the anchors themselves are always included).
    radii
        Distances (pixels) of the candidate label centres from the anchor, tried in order.
    preferred
        (K,) preferred direction of each label in radians (0 = right, pi/2 = up); default up-right.
    pad
        Extra margin around each label, pixels.

    Returns
    -------
    FloatArray
        (K, 2) the offsets (pixels) of the label centres from their anchors. A label
        that finds no free place takes the candidate with the least overlap.
    """
    anchors = np.asarray(anchors, dtype=float).reshape(-1, 2)
    sizes = np.asarray(sizes, dtype=float).reshape(-1, 2)
    obs = anchors if obstacles is None else np.concatenate([anchors, np.asarray(obstacles, dtype=float).reshape(-1, 2)])
    pref = np.full(len(anchors), math.pi / 4) if preferred is None else np.asarray(preferred, dtype=float)
    steps = np.radians([0, 45, -45, 90, -90, 135, -135, 180])
    placed: list[FloatArray] = []  # (4,) x0 y0 x1 y1
    out = np.zeros_like(anchors)
    for k, (a, (w, h)) in enumerate(zip(anchors, sizes)):
        best: tuple[FloatArray, FloatArray] | None = None
        best_cost = math.inf
        for r in radii:
            for dphi in steps:
                phi = pref[k] + dphi
                # push the centre out far enough that the box clears the anchor in that direction
                c = a + np.array([math.cos(phi) * (r + 0.5 * w), math.sin(phi) * (r + 0.5 * h)])
                box = np.array([c[0] - w / 2 - pad, c[1] - h / 2 - pad, c[0] + w / 2 + pad, c[1] + h / 2 + pad])
                cost = 0.0
                for b in placed:
                    ox = min(box[2], b[2]) - max(box[0], b[0])
                    oy = min(box[3], b[3]) - max(box[1], b[1])
                    if ox > 0 and oy > 0:
                        cost += ox * oy
                inside = (obs[:, 0] > box[0]) & (obs[:, 0] < box[2]) & (obs[:, 1] > box[1]) & (obs[:, 1] < box[3])
                cost += 25.0 * float(np.count_nonzero(inside))
                cost += 0.01 * r  # prefer close candidates among free ones
                if cost < best_cost - 1e-9:
                    best, best_cost = (c, box), cost
            if best_cost < 1.0:  # a free place at this radius
                break
        assert best is not None  # every candidate costs less than inf
        c, box = best
        placed.append(box)
        out[k] = c - a
    return out


def _triad(ax: Any, T: FloatArray, size: float, lw: float, ls: str | tuple[float, tuple[float, ...]], alpha: float) -> None:
    o = T[:3, 3]
    for k in range(3):
        e = o + size * T[:3, k]
        ax.plot(*np.stack([o, e], axis=1), color=_AXIS_COLOURS[k], lw=lw, ls=ls, alpha=alpha, solid_capstyle="round", zorder=4)


_BODY_COLOUR = ("#8fb3d9", 0.16)  # a primitive of the arm: light, translucent
_HIT_COLOUR = ("#e0302a", 0.45)  # a colliding primitive, obstacle or floor
_OBSTACLE_COLOUR = ("#c8a165", 0.28)
_FLOOR_COLOUR = ("#6f8f6f", 0.12)


def _draw_solids(ax: Any, solids: Solids) -> list[Any]:
    """The primitives and obstacles as one translucent collection (depth-sorted together); legend proxies."""
    from matplotlib.colors import to_rgba
    from matplotlib.patches import Patch
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    hit = solids.contacts
    polys, faces = [], []
    for k, mesh in enumerate(solids.arm):
        polys.append(mesh.polygons())
        faces += [to_rgba(*(_HIT_COLOUR if hit is not None and hit.arm[k] else _BODY_COLOUR))] * len(mesh.faces)
    for k, mesh in enumerate(solids.obstacles):
        polys.append(mesh.polygons())
        faces += [to_rgba(*(_HIT_COLOUR if hit is not None and hit.obstacles[k] else _OBSTACLE_COLOUR))] * len(mesh.faces)
    handles: list[Any] = []
    if not polys:
        return handles
    edges = [(r, g, b, min(1.0, 1.6 * a)) for r, g, b, a in faces]
    ax.add_collection3d(Poly3DCollection(np.concatenate(polys), facecolors=faces, edgecolors=edges, linewidths=0.25, zorder=1))
    if solids.arm:
        handles.append(Patch(facecolor=to_rgba(*_BODY_COLOUR), edgecolor=_BODY_COLOUR[0], label="collision primitive"))
    if solids.obstacles:
        handles.append(Patch(facecolor=to_rgba(*_OBSTACLE_COLOUR), edgecolor=_OBSTACLE_COLOUR[0], label="obstacle"))
    if hit is not None and hit.any:
        handles.append(Patch(facecolor=to_rgba(*_HIT_COLOUR), edgecolor=_HIT_COLOUR[0], label="colliding"))
    return handles


def _draw_floor(ax: Any, lims: FloatArray, solids: Solids) -> list[Any]:
    """The floor plane z = ``solids.floor`` over the picture's x, y range (red when the arm is in it)."""
    from matplotlib.colors import to_rgba
    from matplotlib.patches import Patch
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    if solids.floor is None:
        return []
    (x0, x1), (y0, y1) = lims[0], lims[1]
    z = solids.floor
    colour = _HIT_COLOUR if solids.contacts is not None and solids.contacts.floor else _FLOOR_COLOUR
    square = np.array([[[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]]])
    ax.add_collection3d(Poly3DCollection(square, facecolors=[to_rgba(*colour)], edgecolors=[to_rgba(colour[0], 0.5)], linewidths=0.8, zorder=0.2))
    return [Patch(facecolor=to_rgba(*colour), edgecolor=colour[0], label=f"floor z = {z:.4g} m")]


def _draw_cloud(ax: Any, cloud: FloatArray, floor: float | None) -> None:
    """The workspace cloud; with a floor, the tool points below it marked apart (grey crosses: out of reach)."""
    if not len(cloud):
        return
    below = floor_below(cloud, floor) if floor is not None else np.zeros(len(cloud), dtype=bool)
    above = cloud[~below]
    if len(above):
        ax.scatter(*above.T, s=3, c="#d62d9a", alpha=0.22, depthshade=False, linewidths=0, zorder=0.5, label=f"workspace: {len(above)} tool points")
    if below.any():
        ax.scatter(*cloud[below].T, s=5, c="#707070", marker="x", alpha=0.35, depthshade=False, linewidths=0.6, zorder=0.4,
                   label=f"{int(below.sum())} tool points below the floor (out of reach)")


def _collision_line(solids: Solids) -> str:
    """The title's line on collision: what collides, or the closest pair."""
    c = solids.contacts
    if c is None or not np.isfinite(c.distance):
        return ""
    if c.any:
        return f"\nCOLLIDES: {plain_text(c.closest)} (overlap {-c.distance:.3g} m)"
    return f"\ncollision-free: closest {plain_text(c.closest)}, {c.distance:.3g} m"


def render_arm(
    assembly: Assembly,
    dh: DHTable,
    q: ArrayLike,
    output: str,
    *,
    frames: str = "both",
    workspace: int = 0,
    size_px: tuple[int, int] = (1000, 900),
    view: tuple[float, float] = (22.0, -58.0),
    seed: int = 0,
    bodies: bool = True,
    floor: float | None = 0.0,
    obstacles: Sequence[Primitive] = (),
) -> None:
    """Draw the arm at q and save the picture (format from the file suffix: png, svg, pdf).

    Parameters
    ----------
    assembly, dh
        The arm and its generated DH table (same joints).
    q
        (N,) joint values, radians / metres.
    output
        Path of the picture.
    frames
        ``"dh"`` (DH frames ``{i=n}``), ``"modules"`` (modular frames ``[j=n]``),
        ``"both"`` or ``"none"``.
    workspace
        Number of random tool points inside the joint limits to show (0: none).
    size_px
        Width and height in pixels (100 dpi).
    view
        Elevation and azimuth of the camera, degrees.
    bodies
        Draw the modules' collision primitives (translucent; the colliding ones red, and the title says
        what collides or which pair is closest, :func:`rmms_cli.plotting.bodies.contacts`).
    floor
        Height (m, world frame) of the floor plane drawn and checked; None: none. Workspace tool
        points below it are drawn apart (grey crosses), not dropped.
    obstacles
        Primitives in the world frame (e.g. :func:`rmms_cli.formats.yaml_obstacles.load_obstacles`), drawn
        and checked against the arm.

    Raises
    ------
    MatplotlibMissing
        When matplotlib is not installed.
    ValueError
        For an unknown ``frames`` value or picture format.
    """
    from rmms_cli.collision.checks import arm_bodies
    from rmms_cli.kinematics.fk import dh_frames

    if frames not in FRAME_CHOICES:
        raise ValueError(f"frames must be one of {FRAME_CHOICES}, got {frames!r}")
    _import_matplotlib()  # MatplotlibMissing before the 3-D toolkit is imported
    from mpl_toolkits.mplot3d import proj3d

    q = np.asarray(q, dtype=float)
    geo = arm_geometry(assembly, q)
    chain = assembly.chain()
    F_dh = dh_frames(dh, q)
    cloud = workspace_points(chain, workspace, seed)
    solids = scene_solids(arm_bodies(assembly, dh, floor=floor) if bodies else None, q, obstacles, floor)

    arm_pts = np.concatenate([geo.points, F_dh[:, :3, 3]], axis=0)
    floor_pts = np.zeros((0, 3)) if floor is None else np.array([[*geo.points[0, :2], floor]])
    lims = cube_limits(np.concatenate([arm_pts, cloud, solids.vertices(), floor_pts], axis=0))
    span = float(lims[0, 1] - lims[0, 0])
    arm_span = float(np.max(np.ptp(arm_pts, axis=0))) or span
    triad = max(0.09 * arm_span, 0.035 * span)
    axis_half = 1.3 * triad

    fig, canvas = _figure(size_px)
    ax = fig.add_subplot(projection="3d")
    ax.computed_zorder = False  # draw in the order below: cloud, modules, axes, frames, labels
    ax.view_init(elev=view[0], azim=view[1])

    handles = _draw_floor(ax, lims, solids)
    _draw_cloud(ax, cloud, floor)
    handles += _draw_solids(ax, solids)

    # modules: solid segments coloured by module type
    P = geo.points
    labelled = set()
    for k, kind in enumerate(geo.segment_kind):
        a, b = P[k], P[k + 1]
        if np.linalg.norm(b - a) < 1e-12:
            continue
        label: str | None = {"link": "link module", "joint": "joint module", "tool": "tool transform", "base": "base transform"}[kind]
        if label in labelled:
            label = None
        labelled.add(label)
        ax.plot(*np.stack([a, b], axis=1), solid_capstyle="round", label=label, zorder=2, **_KIND_STYLE[kind])
    ax.scatter(*P[1:-1].T, s=16, c="white", edgecolors="#303030", linewidths=0.8, depthshade=False, zorder=3, label="connector / joint origin")

    # joint axes: lines through the joint origins
    for j, O in enumerate(geo.joint_frames):
        o, z = O[:3, 3], O[:3, 2]
        seg = np.stack([o - axis_half * z, o + axis_half * z], axis=1)
        ax.plot(*seg, color="#ff7f0e", lw=2.0, ls=(0, (5, 2)) if not geo.prismatic[j] else (0, (1, 1.5)), zorder=3.5, label="joint axis" if j == 0 else None)

    labels: list[tuple[FloatArray, str, str, float]] = []  # (point, text, colour, preferred direction)
    if frames in ("modules", "both"):
        mod_frames = np.concatenate([geo.base_frame[None], geo.joint_frames], axis=0)
        for n, T in enumerate(mod_frames):
            _triad(ax, T, 0.75 * triad, lw=1.5, ls=(0, (3, 1.5)), alpha=0.95)
            labels.append((T[:3, 3], f"[j={n}]", "#6a1b9a", math.radians(200)))
    if frames in ("dh", "both"):
        for n, T in enumerate(F_dh[:-1]):
            _triad(ax, T, triad, lw=2.4, ls="-", alpha=1.0)
            labels.append((T[:3, 3], f"{{i={n}}}", "black", math.radians(20)))
    _triad(ax, geo.tool_frame, 0.75 * triad, lw=2.0, ls="-", alpha=1.0)
    labels.append((geo.tool_frame[:3, 3], "tool", "#404040", math.radians(90)))

    ax.set_xlim(*lims[0])
    ax.set_ylim(*lims[1])
    ax.set_zlim(*lims[2])
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.tick_params(labelsize=7)
    what = {
        "dh": "DH frames {i=n}",
        "modules": "modular frames [j=n] (dashed)",
        "both": "DH frames {i=n} (solid), modular frames [j=n] (dashed)",
        "none": "",
    }[frames]
    ax.set_title(f"{plain_text(assembly.name)}   q = {format_q(q, chain.prismatic)}\n{what}    frame axes: x red, y green, z blue"
                 f"{_collision_line(solids)}", fontsize=10)
    drawn, _ = ax.get_legend_handles_labels()
    ax.legend(handles=drawn + handles, loc="upper left", fontsize=8, framealpha=0.85)
    lines = 2 + bool(_collision_line(solids))
    fig.subplots_adjust(left=0.0, right=1.0, bottom=0.02, top=min(0.93, 1.0 - 21.0 * (lines + 1) / size_px[1]))  # room for the title

    # labels: project to the screen once the view is fixed, then place them without overlaps
    canvas.draw()
    M = ax.get_proj()

    def to_px(p: FloatArray) -> FloatArray:
        x, y, _ = proj3d.proj_transform(p[..., 0], p[..., 1], p[..., 2], M)
        return ax.transData.transform(np.column_stack([np.atleast_1d(x), np.atleast_1d(y)]))

    if labels:
        anchors_3d = np.array([lab[0] for lab in labels])
        font_px = _LABEL_FONT_PT * DPI / 72.0
        sizes = np.array([[0.62 * font_px * len(lab[1]) + 2, 1.25 * font_px] for lab in labels])
        anchors = to_px(anchors_3d)
        avoid = to_px(geo.points)
        offsets = place_labels(anchors, sizes, avoid, preferred=[lab[3] for lab in labels])
        xy2d = ax.transData.inverted().transform(anchors)
        for (_, text, colour, _), xy, off in zip(labels, xy2d, offsets):
            ax.annotate(
                text,
                xy=xy,
                xytext=off,
                textcoords="offset pixels",
                ha="center",
                va="center",
                fontsize=_LABEL_FONT_PT,
                color=colour,
                zorder=20,
                bbox={"boxstyle": "round,pad=0.12", "fc": "white", "ec": "none", "alpha": 0.7},
                arrowprops={"arrowstyle": "-", "lw": 0.6, "color": colour, "alpha": 0.7, "shrinkA": 0, "shrinkB": 1},
            )
    fig.savefig(output, dpi=DPI)


def render_series(
    series: dict[str, Sequence[float]],
    output: str,
    *,
    title: str,
    ylabel: str = "manipulability ω",
    xlabel: str = "path step",
    log: bool = True,
    size_px: tuple[int, int] = (900, 500),
) -> None:
    """Line plot of named series over a common index (for ``experiment singularity --plot``: ω for pinv and sr).

    Raises
    ------
    MatplotlibMissing
        When matplotlib is not installed.
    """
    fig, _ = _figure(size_px)
    ax = fig.add_subplot()
    for name, values in series.items():
        v = np.asarray(values, dtype=float)
        ax.plot(np.arange(len(v)), v, lw=1.8, label=name)
    if log:
        ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(output, dpi=DPI)


def render_track(
    runs: Mapping[str, Mapping[str, ArrayLike]],
    output: str,
    *,
    title: str,
    size_px: tuple[int, int] = (900, 800),
) -> None:
    """Three stacked plots over the sub-steps of ``rmms track``: ω, λ and the largest joint step, one line per run.

    ``runs`` maps a name (``"sr"``, ``"pinv"``) to ``{"omega", "lambda", "step"}``
    series (ω dimensionless, λ dimensionless, joint step in rad | m, drawn in rad | m),
    and optionally ``"substep"``: the sub-step of each value (default 0, 1, 2, ...).

    Raises
    ------
    MatplotlibMissing
        When matplotlib is not installed.
    """
    fig, _ = _figure(size_px)
    axes = fig.subplots(3, 1, sharex=True)
    labels = {"omega": ("manipulability ω (scaled arm)", True), "lambda": ("λ (largest per sub-step)", False),
              "step": ("largest joint step (rad | m)", False)}
    for ax, (key, (ylabel, log)) in zip(axes, labels.items()):
        for name, series in runs.items():
            v = np.asarray(series[key], dtype=float)
            x = np.asarray(series["substep"], dtype=float) if "substep" in series else np.arange(len(v))
            ax.plot(x, np.maximum(v, 1e-300) if log else v, lw=1.6, label=name)
        if log:
            ax.set_yscale("log")
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
    axes[0].set_title(title)
    axes[0].legend()
    axes[-1].set_xlabel("sub-step")
    fig.tight_layout()
    fig.savefig(output, dpi=DPI)
