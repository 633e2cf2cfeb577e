"""The solids of an arm's picture as pure functions: surface meshes of the collision primitives, in the world (metres).

Only numpy is needed here; :mod:`rmms_cli.plotting.figures` draws these with matplotlib. A :class:`Mesh`
is a list of quadrilaterals (a triangle repeats a vertex) over vertices on the solid's surface:
:func:`primitive_mesh` builds one for a sphere, capsule, cylinder or box
(:mod:`rmms_cli.collision.primitives`), :func:`world_primitives` poses the arm's primitives at q (their DH
links, as the collision checks place them), and :func:`contacts` says which of them collide
(:func:`rmms_cli.collision.checks.distances`, column by column) so that a picture can highlight them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rmms_cli.collision.checks import TOLERANCE, ArmBodies, distances
from rmms_cli.collision.kernels import orthonormal_frame
from rmms_cli.collision.primitives import KINDS, Box, Capsule, Cylinder, Primitive, Sphere
from rmms_cli.kinematics.fk import dh_frames
from rmms_cli.typing import BoolArray, FloatArray

#: Default number of latitude steps of a round mesh (a sphere has this many rows, twice as many columns).
RESOLUTION = 10


@dataclass(frozen=True)
class Mesh:
    """A surface of quadrilaterals.

    Attributes
    ----------
    vertices
        (V, 3) points on the surface, metres, in the frame of the primitive it was built from.
    faces
        (F, 4) indices into ``vertices``, each face's corners in order around it.
    """

    vertices: FloatArray
    faces: NDArray[np.int64]

    def polygons(self) -> FloatArray:
        """(F, 4, 3): each face's corners (what ``Poly3DCollection`` takes)."""
        return self.vertices[self.faces]


def _grid_mesh(P: FloatArray) -> Mesh:
    """A mesh of a grid of points (R, C, 3) closed around its columns (the last column joins the first)."""
    rows, cols = P.shape[:2]
    i, j = np.meshgrid(np.arange(rows - 1), np.arange(cols), indexing="ij")
    k = i * cols + j
    right = i * cols + (j + 1) % cols
    faces = np.stack([k, right, right + cols, k + cols], axis=-1).reshape(-1, 4)
    return Mesh(P.reshape(-1, 3), faces.astype(np.int64))


def _ring(n: int) -> tuple[FloatArray, FloatArray]:
    phi = np.arange(2 * n) * (np.pi / n)
    return np.cos(phi), np.sin(phi)


def _frame(a: FloatArray, b: FloatArray) -> FloatArray:
    """Columns e1, e2, axis: a right-handed frame whose axis runs from a to b (z when a = b)."""
    d = b - a
    return orthonormal_frame(d if np.linalg.norm(d) > 0 else np.array([0.0, 0.0, 1.0]))


def _round_rows(centres: FloatArray, radii: FloatArray, heights: FloatArray, R: FloatArray, n: int) -> Mesh:
    """Rows of circles: row k centred at ``centres[k]`` + ``heights[k]`` along R's axis, radius ``radii[k]``."""
    c, s = _ring(n)
    circle = c[:, None] * R[:, 0] + s[:, None] * R[:, 1]  # (C, 3)
    P = centres[:, None, :] + heights[:, None, None] * R[:, 2] + radii[:, None, None] * circle[None]
    return _grid_mesh(P)


def sphere_mesh(center: ArrayLike, radius: float, n: int = RESOLUTION) -> Mesh:
    """A sphere's surface: n + 1 rows of latitude (poles included) by 2n meridians; every vertex at ``radius``."""
    c = np.asarray(center, dtype=float)
    theta = np.linspace(-0.5 * np.pi, 0.5 * np.pi, n + 1)
    return _round_rows(np.tile(c, (n + 1, 1)), radius * np.cos(theta), radius * np.sin(theta), np.eye(3), n)


def capsule_mesh(a: ArrayLike, b: ArrayLike, radius: float, n: int = RESOLUTION) -> Mesh:
    """A capsule's surface: the half sphere around ``a``, the wall, the half sphere around ``b`` (radius, m)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    half = max(n // 2, 1)
    theta = np.concatenate([np.linspace(-0.5 * np.pi, 0.0, half + 1), np.linspace(0.0, 0.5 * np.pi, half + 1)])
    centres = np.concatenate([np.tile(a, (half + 1, 1)), np.tile(b, (half + 1, 1))])
    return _round_rows(centres, radius * np.cos(theta), radius * np.sin(theta), _frame(a, b), n)


def cylinder_mesh(a: ArrayLike, b: ArrayLike, radius: float, n: int = RESOLUTION) -> Mesh:
    """A solid cylinder's surface: the end disc at ``a``, the wall, the end disc at ``b`` (radius, m)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    centres = np.stack([a, a, b, b])
    return _round_rows(centres, np.array([0.0, radius, radius, 0.0]), np.zeros(4), _frame(a, b), n)


#: The six faces of a box over the corners of :func:`box_mesh` (corner k has the signs of the bits of k: x 4, y 2, z 1).
BOX_FACES = np.array([[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]], dtype=np.int64)


def box_mesh(pose: ArrayLike, size: ArrayLike) -> Mesh:
    """A box's surface: its 8 corners (``pose`` (4, 4) maps the box frame, ``size`` (3,) the edge lengths, m) and 6 faces."""
    T = np.asarray(pose, dtype=float)
    h = 0.5 * np.asarray(size, dtype=float)
    bits = (np.arange(8)[:, None] >> np.array([2, 1, 0])) & 1
    local = (2 * bits - 1) * h
    return Mesh(local @ T[:3, :3].T + T[:3, 3], BOX_FACES.copy())


def primitive_mesh(p: Primitive, n: int = RESOLUTION) -> Mesh:
    """The surface mesh of a primitive, in the primitive's frame (metres)."""
    if isinstance(p, Sphere):
        return sphere_mesh(p.center, p.radius, n)
    if isinstance(p, Capsule):
        return capsule_mesh(p.a, p.b, p.radius, n)
    if isinstance(p, Cylinder):
        return cylinder_mesh(p.a, p.b, p.radius, n)
    if isinstance(p, Box):
        return box_mesh(p.pose, p.size)
    raise TypeError(f"not a collision primitive: {type(p).__name__}")


def world_primitives(bodies: ArmBodies, q: ArrayLike) -> tuple[Primitive, ...]:
    """The arm's primitives (:attr:`ArmBodies.primitives`, same order) in the world at joint values ``q`` (N,), rad | m."""
    frames = dh_frames(bodies.dh, np.asarray(q, dtype=float))
    return tuple(p.primitive.transformed(frames[p.link]) for p in bodies.primitives)


def floor_below(points: ArrayLike, floor: float) -> BoolArray:
    """Which points (K, 3) (world, m) lie below the floor plane z = ``floor``: (K,) bool."""
    return np.asarray(points, dtype=float).reshape(-1, 3)[:, 2] < floor


@dataclass(frozen=True)
class Contacts:
    """What collides at one configuration (signed distance below ``-tol``).

    Attributes
    ----------
    arm
        (M,) for each primitive of :attr:`ArmBodies.primitives`: it overlaps another body, the floor or an obstacle.
    obstacles
        (O,) for each obstacle: a primitive of the arm overlaps it.
    floor
        A primitive of the arm is below the floor.
    distance, closest
        The smallest signed distance (m; ``inf`` when nothing is checked) and the pair giving it
        (:meth:`ArmBodies.labels`; ``""`` when nothing is checked).
    """

    arm: BoolArray
    obstacles: BoolArray
    floor: bool
    distance: float
    closest: str

    @property
    def any(self) -> bool:
        """The configuration collides."""
        return bool(self.arm.any())


def column_pairs(bodies: ArmBodies, n_obstacles: int = 0) -> NDArray[np.int64]:
    """What each column of :func:`rmms_cli.collision.checks.distances` compares: (C, 2) int.

    Column c is primitive ``[c, 0]`` (an index of :attr:`ArmBodies.primitives`) against ``[c, 1]``: another
    primitive (≥ 0), the floor (-1) or obstacle o (``-2 - o``), in the order of :meth:`ArmBodies.labels`.
    """
    order = [int(i) for kind in KINDS if kind in bodies.kinds for i in bodies.kinds[kind].members]
    rows = [(int(i), int(j)) for i, j in bodies.pairs]
    rows += [(i, -1) for i in order if bodies.floor is not None]
    rows += [(i, -2 - o) for o in range(n_obstacles) for i in order]
    return np.array(rows, dtype=np.int64).reshape(-1, 2)


def contacts(bodies: ArmBodies, q: ArrayLike, obstacles: Sequence[Primitive] = (), tol: float = TOLERANCE) -> Contacts:
    """Which primitives collide at joint values ``q`` (N,): every signed distance of the checks, exact, by column."""
    d = distances(bodies, np.asarray(q, dtype=float), obstacles)
    cols = column_pairs(bodies, len(obstacles))
    hit = d < -tol
    arm = np.zeros(len(bodies.primitives), dtype=bool)
    obs = np.zeros(len(obstacles), dtype=bool)
    arm[cols[hit, 0]] = True
    other = cols[hit, 1]
    arm[other[other >= 0]] = True
    obs[-2 - other[other <= -2]] = True
    if d.size == 0:
        return Contacts(arm, obs, False, float("inf"), "")
    k = int(np.argmin(d))
    return Contacts(arm, obs, bool(np.any(other == -1)), float(d[k]), bodies.labels(len(obstacles))[k])


@dataclass(frozen=True)
class Solids:
    """The solids of a picture at one configuration, in the world (metres).

    Attributes
    ----------
    arm
        One mesh per primitive of the arm (:attr:`ArmBodies.primitives` order); empty when not drawn.
    obstacles
        One mesh per obstacle.
    floor
        Height of the floor plane (m), or None.
    contacts
        What collides (None when the arm's primitives are not drawn or it has none).
    """

    arm: tuple[Mesh, ...]
    obstacles: tuple[Mesh, ...]
    floor: float | None
    contacts: Contacts | None

    def vertices(self) -> FloatArray:
        """(K, 3) every vertex of every mesh (for the axis limits)."""
        return np.concatenate([np.zeros((0, 3))] + [m.vertices for m in (*self.arm, *self.obstacles)])


def scene_solids(bodies: ArmBodies | None, q: ArrayLike, obstacles: Sequence[Primitive] = (), floor: float | None = 0.0,
                 n: int = RESOLUTION) -> Solids:
    """The meshes of an arm's primitives at ``q`` (N,) and of the obstacles (world), and what collides.

    ``bodies`` is the arm's collision model (:func:`rmms_cli.collision.checks.arm_bodies`, built with this
    ``floor``); None: the arm's primitives are not drawn and nothing is checked.
    """
    obstacle_meshes = tuple(primitive_mesh(o, n) for o in obstacles)
    if bodies is None or not bodies.primitives:
        return Solids((), obstacle_meshes, floor, None)
    posed = world_primitives(bodies, q)
    return Solids(tuple(primitive_mesh(p, n) for p in posed), obstacle_meshes, floor, contacts(bodies, q, obstacles))
