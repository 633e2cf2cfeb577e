"""The geometry of an arm's picture (paper, Figure 3) as pure functions: plain arrays in the world frame (metres).

Only numpy is needed here; :mod:`rmms_cli.plotting.figures` draws these with matplotlib.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rmms_cli.modular.assembly import (
    Assembly,
    LinkModule,
    ModularChain,
    joint_motion,
    modular_fk,
)
from rmms_cli.spatial import se3
from rmms_cli.typing import FloatArray


def plain_text(text: str) -> str:
    """User text (a name) for a matplotlib label: control characters escaped, ``$`` not read as mathtext."""
    from rmms_cli.errors import printable

    return printable(text).replace("$", r"\$")


@dataclass(frozen=True)
class ArmGeometry:
    """The modular chain of an assembly posed at q, in the world frame (metres).

    Attributes
    ----------
    points
        (M, 3) the polyline base origin -> connectors and joint origins -> tool point.
    segment_kind
        (M - 1,) ``"link"`` for a segment inside a link module, ``"joint"``
        inside a joint module (connector -> origin -> connector), ``"tool"``
        for the tool transform, ``"base"`` for the base transform.
    joint_frames
        (N, 4, 4) world_T_origin of every joint after its motion: the modular
        frames ``[j=1]`` ... ``[j=N]`` (``[j=0]`` is ``base_frame``).
    base_frame
        (4, 4) world_T_first lower connector.
    tool_frame
        (4, 4) world_T_tool.
    prismatic
        (N,) True for a prismatic joint.
    """

    points: FloatArray
    segment_kind: tuple[str, ...]
    joint_frames: FloatArray
    base_frame: FloatArray
    tool_frame: FloatArray
    prismatic: NDArray[np.bool_]


def arm_geometry(assembly: Assembly, q: ArrayLike) -> ArmGeometry:
    """Pose the modules of ``assembly`` at joint values q (N,) (rad / m).

    Uses the same products as :meth:`Assembly.chain` and
    :func:`rmms_cli.modular.assembly.modular_fk`: ``base · Π [Rot(z, σ) · G_k] · tool``,
    so the last point is the tool point of the modular FK.
    """
    q = np.asarray(q, dtype=float)
    chain = assembly.chain()
    Z = joint_motion(chain.prismatic, q)
    points = [np.zeros(3), assembly.base[:3, 3].copy()]
    kinds = ["base"]
    frames = []
    T = assembly.base.copy()
    j = 0
    for stage in assembly.stages:
        T = T @ se3.rot("z", stage.sigma)
        m = stage.module
        if isinstance(m, LinkModule):
            T = T @ m.L
            points.append(T[:3, 3].copy())
            kinds.append("link")
        else:
            O = T @ m.Jo @ Z[j]
            frames.append(O)
            T = O @ m.Ju
            points += [O[:3, 3].copy(), T[:3, 3].copy()]
            kinds += ["joint", "joint"]
            j += 1
    tool = T @ assembly.tool
    points.append(tool[:3, 3].copy())
    kinds.append("tool")
    return ArmGeometry(
        points=np.array(points),
        segment_kind=tuple(kinds),
        joint_frames=np.array(frames).reshape(-1, 4, 4),
        base_frame=assembly.base.copy(),
        tool_frame=tool,
        prismatic=chain.prismatic.copy(),
    )


def sample_joint_values(chain: ModularChain, n: int, rng: np.random.Generator) -> FloatArray:
    """n joint vectors (n, N) uniform inside the limits; ``[-π, π]`` for a revolute joint without limits."""
    lo = np.where(np.isfinite(chain.limits[:, 0]), chain.limits[:, 0], -math.pi)
    hi = np.where(np.isfinite(chain.limits[:, 1]), chain.limits[:, 1], math.pi)
    return rng.uniform(lo, hi, size=(n, chain.n_joints))


def workspace_points(chain: ModularChain, n: int, seed: int = 0) -> FloatArray:
    """Tool points (n, 3) in the world (metres) at n random joint vectors inside the limits (batch FK)."""
    if n <= 0:
        return np.zeros((0, 3))
    q = sample_joint_values(chain, n, np.random.default_rng(seed))
    return modular_fk(chain, q)[:, :3, 3]


def cube_limits(points: FloatArray, margin: float = 0.08) -> FloatArray:
    """Equal-length axis ranges (3, 2) that contain all points (K, 3) with a relative margin."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre = 0.5 * (lo + hi)
    half = 0.5 * float(np.max(hi - lo)) * (1.0 + 2.0 * margin)
    half = half if half > 0 else 0.1
    return np.stack([centre - half, centre + half], axis=1)


def format_q(q: ArrayLike, prismatic: ArrayLike) -> str:
    """Joint values for a title: degrees for revolute, metres for prismatic joints."""
    parts = []
    for v, p in zip(np.asarray(q, dtype=float), np.asarray(prismatic, dtype=bool)):
        parts.append(f"{v:.4g} m" if p else f"{math.degrees(v):.4g}°")
    return "[" + ", ".join(parts) + "]"
