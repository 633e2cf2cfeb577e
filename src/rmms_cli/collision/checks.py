"""Self-collision, floor and obstacle checks of an arm over a batch of configurations.

:func:`arm_bodies` builds the collision model of an arm once (its primitives in the DH link frames, the
pairs to check); :func:`arm_collides` and :func:`min_distance` evaluate it at a batch of joint values, with
one DH FK for every link and one vectorized kernel call for every pair of primitive kinds.

What is checked
    Self-collision between primitives of *non-adjacent* links (links i and j with ``|i - j| ≥ 2``:
    primitives of one link, or of two links joined by a joint, are not checked), except the pairs of
    modules given in ``ignore``; the floor, the half-space z < ``floor`` of the world frame, against the
    primitives of the moving links (link 0, the base, stands on it); obstacles, primitives in the world
    frame, against every primitive of the arm. A signed distance below ``-tol`` (an overlap) is a collision.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from rmms_cli.collision.distance import Arrays, floor_distance, kernel_distance, local_arrays, world_arrays
from rmms_cli.collision.placement import LinkPrimitive, link_primitives
from rmms_cli.collision.primitives import KINDS, Primitive
from rmms_cli.dh.generation import generate_dh
from rmms_cli.dh.table import DHTable
from rmms_cli.kinematics.fk import dh_frames
from rmms_cli.modular.assembly import Assembly
from rmms_cli.typing import BoolArray, FloatArray

#: Overlap (m) up to which two solids count as touching, not colliding.
TOLERANCE = 1e-9


@dataclass(frozen=True)
class KindGroup:
    """The primitives of one kind: their indices in :attr:`ArmBodies.primitives`, their links and local arrays."""

    members: np.ndarray
    links: np.ndarray
    local: Arrays


@dataclass(frozen=True)
class PairGroup:
    """The self-collision pairs of one pair of kinds: their columns in the result, their positions in each kind."""

    kinds: tuple[str, str]
    columns: np.ndarray
    a: np.ndarray
    b: np.ndarray


@dataclass(frozen=True)
class ArmBodies:
    """The collision model of an arm (build it with :func:`arm_bodies`).

    Attributes
    ----------
    dh
        The DH table whose frames carry the primitives.
    primitives
        Every primitive, in its link's DH frame.
    pairs
        (P, 2) indices into ``primitives``: the pairs checked for self-collision.
    floor
        Height (m) of the floor plane in the world frame; ``None``: no floor.
    kinds, groups
        The primitives grouped by kind and the pairs by kinds (derived, for the vectorized checks).
    bounds
        (M, 4): a ball containing each primitive, centre in its link's DH frame and radius, m (a cheap
        lower bound of each pair's distance, to skip the pairs that are far apart).
    """

    dh: DHTable
    primitives: tuple[LinkPrimitive, ...]
    pairs: np.ndarray
    floor: float | None
    kinds: dict[str, KindGroup]
    groups: tuple[PairGroup, ...]
    bounds: np.ndarray

    def centre_gaps(self, frames: FloatArray) -> FloatArray:
        """The distance between the bounding balls' centres of every self pair (B, P), m: an upper bound of its
        signed distance (each centre is a point of its solid)."""
        links = np.array([p.link for p in self.primitives], dtype=int)
        T = frames[:, links]
        centres = (T[..., :3, :3] @ self.bounds[:, :3, None])[..., 0] + T[..., :3, 3]
        gap = centres[:, self.pairs[:, 0]] - centres[:, self.pairs[:, 1]]
        return np.sqrt(np.sum(gap * gap, axis=-1))

    def lower_bounds(self, frames: FloatArray) -> FloatArray:
        """A lower bound of every self pair's signed distance, from the bounding balls: (B, P), m."""
        return self.centre_gaps(frames) - self.bounds[self.pairs[:, 0], 3] - self.bounds[self.pairs[:, 1], 3]

    def world(self, frames: FloatArray) -> dict[str, Arrays]:
        """Every primitive in the world for DH frames (B, N + 2, 4, 4): kind -> arrays (B, P_kind, ...)."""
        return {kind: world_arrays(kind, g.local, frames[:, g.links]) for kind, g in self.kinds.items()}

    def labels(self, n_obstacles: int = 0) -> list[str]:
        """What each column of :func:`distances` is: the self pairs, the floor per primitive, each primitive per obstacle."""
        out = [f"{self.primitives[i].label()} and {self.primitives[j].label()}" for i, j in self.pairs]
        order = [i for kind in KINDS if kind in self.kinds for i in self.kinds[kind].members]
        out += [f"{self.primitives[i].label()} and the floor" for i in order if self.floor is not None]
        out += [f"{self.primitives[i].label()} and obstacle {o + 1}" for o in range(n_obstacles) for i in order]
        return out


def _groups(prims: Sequence[LinkPrimitive], pairs: np.ndarray) -> tuple[dict[str, KindGroup], tuple[PairGroup, ...]]:
    kinds, position = {}, {}
    for kind in KINDS:
        members = np.array([i for i, p in enumerate(prims) if p.primitive.kind == kind], dtype=int)
        if members.size:
            kinds[kind] = KindGroup(members, np.array([prims[i].link for i in members]), local_arrays(kind, [prims[i].primitive for i in members]))
            position.update({int(i): (kind, k) for k, i in enumerate(members)})
    groups = []
    for ka in KINDS:
        for kb in KINDS:
            cols = [c for c, (i, j) in enumerate(pairs) if (position[i][0], position[j][0]) == (ka, kb)]
            if cols:
                groups.append(PairGroup((ka, kb), np.array(cols), np.array([position[pairs[c][0]][1] for c in cols]),
                                        np.array([position[pairs[c][1]][1] for c in cols])))
    return kinds, tuple(groups)


def arm_bodies(assembly: Assembly, dh: DHTable | None = None, ignore: Iterable[tuple[int, int]] = (),
               floor: float | None = 0.0) -> ArmBodies:
    """The collision model of an arm: its modules' primitives on the DH links and the pairs to check.

    Parameters
    ----------
    assembly
        The arm (its modules' ``collision`` primitives).
    dh
        The DH table used for the poses (default: generated from the assembly).
    ignore
        Pairs of modules (positions in the sequence, 0-based) whose primitives are not checked against each other.
    floor
        Height of the floor in the world frame, m; ``None``: no floor check.

    Raises
    ------
    ValueError
        A pair of ``ignore`` names a position outside the sequence.
    """
    dh = dh if dh is not None else generate_dh(assembly.chain(), assembly.name)
    prims = link_primitives(assembly, dh)
    skip = set()
    for pair in ignore:
        a, b = (int(x) for x in pair)
        if not (0 <= a < len(assembly.stages) and 0 <= b < len(assembly.stages)):
            raise ValueError(f"ignore: {pair!r} names a module outside the sequence of {len(assembly.stages)} (0-based)")
        skip.add(frozenset((a, b)))
    pairs = np.array([(i, j) for i in range(len(prims)) for j in range(i + 1, len(prims))
                      if abs(prims[i].link - prims[j].link) >= 2 and frozenset((prims[i].stage, prims[j].stage)) not in skip],
                     dtype=int).reshape(-1, 2)
    kinds, groups = _groups(prims, pairs)
    bounds = np.array([[*c, r] for c, r in (p.primitive.bounding_sphere() for p in prims)]).reshape(-1, 4)
    return ArmBodies(dh, prims, pairs, floor, kinds, groups, bounds)


def _obstacle_arrays(obstacles: Sequence[Primitive]) -> list[tuple[str, Arrays]]:
    return [(o.kind, world_arrays(o.kind, local_arrays(o.kind, [o]), np.eye(4)[None])) for o in obstacles]


def _self(bodies: ArmBodies, frames: FloatArray, world: dict[str, Arrays], cull: float | str | None) -> FloatArray:
    """The self pairs' signed distances (B, P); with ``cull``, a pair whose lower bound is ≥ ``cull`` keeps that bound.

    ``cull="min"``: the smallest upper bound of the configuration (:meth:`ArmBodies.centre_gaps`), so that
    the smallest value is exact.
    """
    out = np.empty((frames.shape[0], len(bodies.pairs)))
    bound = None
    if cull is not None and len(bodies.pairs):
        gaps = bodies.centre_gaps(frames)
        bound = gaps - bodies.bounds[bodies.pairs[:, 0], 3] - bodies.bounds[bodies.pairs[:, 1], 3]
        cull = np.min(gaps, axis=1, keepdims=True) if cull == "min" else cull
    for g in bodies.groups:
        ka, kb = g.kinds
        if bound is None or cull is None:
            out[:, g.columns] = kernel_distance(ka, tuple(w[:, g.a] for w in world[ka]), kb, tuple(w[:, g.b] for w in world[kb]))
            continue
        block = bound[:, g.columns]
        near = block < cull
        if near.any():  # only those, flattened: one kernel call on the pairs that may be closer than cull
            rows, cols = np.nonzero(near)
            ia, ib = g.a[cols], g.b[cols]
            block[near] = kernel_distance(ka, tuple(w[rows, ia] for w in world[ka]), kb, tuple(w[rows, ib] for w in world[kb]))
        out[:, g.columns] = block
    return out


def distances(bodies: ArmBodies, q: ArrayLike, obstacles: Sequence[Primitive] = (), cull: float | str | None = None) -> FloatArray:
    """Every signed distance the checks look at, at joint values ``q`` (B, N) or (N,).

    Parameters
    ----------
    bodies
        The arm's model.
    q
        Joint values (rad or m), one configuration or a batch.
    obstacles
        Primitives in the world frame.
    cull
        ``None``: every value exact. Else a self pair whose bounding balls are at least ``cull`` apart
        (m) is not evaluated and gets that lower bound (≥ ``cull``) instead: exact where it matters for
        "is anything below ``cull``" (what :func:`arm_collides` asks), cheaper. ``"min"``: the cull is the
        smallest upper bound of each configuration, so that the smallest self value is exact (what
        :func:`min_distance` asks).

    Returns
    -------
    (B, M) or (M,)
        Metres, one column per :meth:`ArmBodies.labels` entry: the self-collision pairs, then the floor
        (each primitive, when the floor is on; the base's primitives get ``+inf``), then each obstacle
        against each primitive.
    """
    q = np.asarray(q, dtype=float)
    frames = dh_frames(bodies.dh, np.atleast_2d(q))
    world = bodies.world(frames)
    out = [_self(bodies, frames, world, cull)]
    present = [kind for kind in KINDS if kind in bodies.kinds]
    if bodies.floor is not None:
        for kind in present:
            d = floor_distance(kind, world[kind], bodies.floor)
            out.append(np.where(bodies.kinds[kind].links == 0, np.inf, d))
    for okind, oworld in _obstacle_arrays(obstacles):
        for kind in present:
            out.append(kernel_distance(kind, world[kind], okind, oworld))
    result = np.concatenate(out, axis=1)
    return result if q.ndim == 2 else result[0]


def self_distances(bodies: ArmBodies, q: ArrayLike) -> FloatArray:
    """Signed distance of every self-collision pair (:attr:`ArmBodies.pairs`): (B, N) -> (B, P), (N,) -> (P,), m."""
    d = distances(bodies, q)
    return d[..., : len(bodies.pairs)]


def arm_collides(bodies: ArmBodies, q: ArrayLike, obstacles: Sequence[Primitive] = (), tol: float = TOLERANCE) -> BoolArray:
    """Whether the arm collides (itself, the floor, an obstacle) at each configuration: (B, N) -> (B,) bool, (N,) -> ()."""
    d = distances(bodies, q, obstacles, cull=-tol)
    return np.any(d < -tol, axis=-1)


def min_distance(bodies: ArmBodies, q: ArrayLike, obstacles: Sequence[Primitive] = ()) -> tuple[FloatArray, np.ndarray]:
    """The smallest signed distance at each configuration and which pair gives it.

    Returns
    -------
    distance : (B,) or ()
        Metres (negative: the deepest overlap found).
    which : (B,) or () int
        Column of :meth:`ArmBodies.labels` (``bodies.labels(len(obstacles))[which]`` names the pair); -1 when
        nothing is checked (``distance`` is then ``+inf``).
    """
    d = distances(bodies, q, obstacles, cull="min")
    if d.shape[-1] == 0:
        return np.full(d.shape[:-1], np.inf), np.full(d.shape[:-1], -1)
    which = np.argmin(d, axis=-1)
    return np.take_along_axis(d, which[..., None], axis=-1)[..., 0], which
