"""The bounding primitive of a CoBRA collision mesh: the vertices of an STL or VRML file, and a solid around them.

A CoBRA geometry of type ``mesh`` names a file relative to the module file's folder (timor-python's
package directory; a ``package://`` prefix is dropped). rmms checks collisions on primitives only, so a
mesh becomes, part by part (each convex piece of a decomposition; an STL is one part), the smallest (by
volume) of three solids that contain all of the part's vertices, each on the vertices' principal axes (:func:`bounding_primitive`): a capsule (:func:`bounding_capsule`), a cylinder
(radius the largest distance of a vertex from the principal axis, the vertices' extent along it) and a
box (their extents along the three principal axes). A link tube with flat flanges gets its cylinder,
whose ends are the flanges (a capsule would bulge one radius beyond each). Files read: binary or ASCII
STL, and VRML 2.0 ``Coordinate { point [ ... ] }`` lists (the convex decompositions IMPROV names,
``*.stl.wrl``).

The name comes from an untrusted file: it must be relative, stay inside the module file's folder, and
name a regular file of at most :data:`~rmms_cli.limits.MAX_FILE_BYTES` with at most
:data:`MAX_MESH_VERTICES` vertices. A mesh that cannot be read has no primitive, and the reason is
returned for the import's notes: never an error, since timor reads such a file as it is.
"""

from __future__ import annotations

import os
import re
import struct
from pathlib import Path

import numpy as np

from rmms_cli.errors import RmmsInputError, quote
from rmms_cli.limits import read_input_file
from rmms_cli.typing import FloatArray

__all__ = ["MAX_MESH_PARTS", "MAX_MESH_VERTICES", "Bound", "bounding_capsule", "bounding_primitive", "mesh_parts", "mesh_path",
           "mesh_vertices"]

#: Most vertices read from one mesh file.
MAX_MESH_VERTICES = 200_000

_NUMBER = rb"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_VRML_POINTS = re.compile(rb"\bpoint\s*\[([^\]]*)\]")
_ASCII_VERTEX = re.compile(rb"\bvertex\s+(" + _NUMBER + rb")\s+(" + _NUMBER + rb")\s+(" + _NUMBER + rb")")


def mesh_path(base: Path, name: str) -> Path:
    """The file a geometry names, inside the module file's folder ``base``.

    Raises
    ------
    RmmsInputError
        For an absolute name, or one that leads out of ``base`` (``..``, a symbolic link).
    """
    rel = name.removeprefix("package://")
    if os.path.isabs(rel) or rel.startswith("~"):
        raise RmmsInputError(f"mesh {quote(name)}: an absolute path; a mesh is named relative to the module file's folder")
    root = base.resolve()
    path = (root / rel).resolve()
    if root != path and root not in path.parents:
        raise RmmsInputError(f"mesh {quote(name)}: leads out of the module file's folder {root}")
    return path


def _stl_binary(raw: bytes) -> FloatArray | None:
    if len(raw) < 84:
        return None
    (n,) = struct.unpack_from("<I", raw, 80)
    if len(raw) != 84 + 50 * n:
        return None
    if 3 * n > MAX_MESH_VERTICES:
        raise RmmsInputError(f"{3 * n} vertices, more than the limit of {MAX_MESH_VERTICES}")
    records = np.frombuffer(raw, dtype=np.dtype([("normal", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")]), count=n, offset=84)
    return records["v"].reshape(-1, 3).astype(float)


#: Most parts (VRML point lists: the convex pieces of a decomposition) of one mesh, each its own primitive.
MAX_MESH_PARTS = 32


def mesh_parts(path: Path) -> list[FloatArray]:
    """The vertices of a mesh file by part, each (n, 3) in the file's units: one part for an STL (binary or
    ASCII), one per ``point [ ... ]`` list of a VRML file (a convex decomposition: one per convex piece).

    Raises
    ------
    RmmsInputError
        For a file that cannot be read (missing, not a regular file, over the size limit), that has no
        vertices, more than :data:`MAX_MESH_VERTICES` or :data:`MAX_MESH_PARTS`, or a value that is not a
        finite number of magnitude at most 1e6.
    """
    raw = read_input_file(path, "a mesh file")
    points = _stl_binary(raw)
    if points is not None:
        parts = [points]
    else:
        blocks = _VRML_POINTS.findall(raw) or [b" ".join(b" ".join(m.groups()) for m in _ASCII_VERTEX.finditer(raw))]
        if len(blocks) > MAX_MESH_PARTS:
            raise RmmsInputError(f"{len(blocks)} point lists, more than the limit of {MAX_MESH_PARTS}", source=str(path))
        numbers = [[float(x) for x in re.findall(_NUMBER, block)] for block in blocks]
        if any(len(n) % 3 for n in numbers):
            raise RmmsInputError("a point list whose length is not a multiple of 3", source=str(path))
        parts = [np.array(n, dtype=float).reshape(-1, 3) for n in numbers if n]
    count = sum(len(p) for p in parts)
    if count > MAX_MESH_VERTICES:
        raise RmmsInputError(f"{count} vertices, more than the limit of {MAX_MESH_VERTICES}", source=str(path))
    if count == 0:
        raise RmmsInputError("no vertices found (expected a binary or ASCII STL, or VRML 'point [ ... ]')", source=str(path))
    if not all(np.isfinite(p).all() and np.abs(p).max() <= 1e6 for p in parts):
        raise RmmsInputError("a vertex that is not a finite number of magnitude at most 1e6", source=str(path))
    return parts


def mesh_vertices(path: Path) -> FloatArray:
    """All vertices (n, 3) of a mesh file, its parts together (:func:`mesh_parts`)."""
    return np.concatenate(mesh_parts(path))


def bounding_capsule(points: FloatArray) -> tuple[FloatArray, FloatArray, float]:
    """A capsule ``(a, b, radius)`` that contains every point (n, 3), its axis along their principal direction.

    The radius is the largest distance of a point from the axis line through the centroid; the end points
    are then the closest along the axis for which every point is within the radius of the segment (a = b,
    a ball, when the points are no longer than wide). Every point is inside, up to rounding (1e-12 of the
    size); the radius is at least 1e-9 m.
    """
    p = np.asarray(points, dtype=float)
    centre = p.mean(axis=0)
    d = p - centre
    axis = np.linalg.svd(d, full_matrices=False)[2][0] if len(p) > 1 else np.array([0.0, 0.0, 1.0])
    t = d @ axis
    radial = np.linalg.norm(d - t[:, None] * axis, axis=1)
    r = max(float(radial.max()), 1e-9)
    reach = np.sqrt(np.maximum(r * r - radial * radial, 0.0))
    lo, hi = float(np.max(t - reach)), float(np.min(t + reach))  # the segment must cover [lo', hi'] = these
    t0, t1 = hi, lo  # the smallest segment [t0, t1] with every point within r: t0 <= t_p + reach_p, t1 >= t_p - reach_p
    if t0 > t1:  # no longer than wide: a ball at the middle, large enough
        mid = 0.5 * (t0 + t1)
        t0 = t1 = mid
        r = max(r, float(np.linalg.norm(d - mid * axis, axis=1).max()))
    r *= 1.0 + 1e-12
    return centre + t0 * axis, centre + t1 * axis, r


#: A bounding solid in the mesh's frame: ``("capsule" | "cylinder", a, b, radius)`` or ``("box", pose, size, 0.0)`` (m).
Bound = tuple[str, FloatArray, FloatArray, float]


def _axes(d: FloatArray) -> FloatArray:
    """Principal axes (rows, a right-handed frame) of centred points (n, 3)."""
    if len(d) < 2:
        return np.eye(3)
    V = np.linalg.svd(d, full_matrices=True)[2]
    if np.linalg.det(V) < 0:
        V[2] = -V[2]
    return V


def bounding_primitive(points: FloatArray) -> Bound:
    """The smallest by volume of a bounding capsule, cylinder and box of the points (n, 3); see the module docstring.

    Every point is inside (the solids are padded by 1e-12 of their size for rounding); no size is below 1e-9 m.
    """
    p = np.asarray(points, dtype=float)
    centre = p.mean(axis=0)
    V = _axes(p - centre)
    local = (p - centre) @ V.T  # coordinates along the principal axes
    lo, hi = local.min(axis=0), local.max(axis=0)
    pad = 1e-12 * (1.0 + float(np.max(hi - lo)))  # rounding of the projections, m
    size = np.maximum(hi - lo + 2.0 * pad, 1e-9)
    pose = np.eye(4)
    pose[:3, :3] = V.T
    pose[:3, 3] = centre + V.T @ (0.5 * (lo + hi))
    axis = V[0]
    radial = float(np.linalg.norm(local[:, 1:], axis=1).max())
    r_cyl = max(radial + pad, 1e-9)
    a_cyl, b_cyl = centre + (lo[0] - pad) * axis, centre + (hi[0] + pad) * axis
    if not np.linalg.norm(b_cyl - a_cyl) > 1e-9:
        b_cyl = a_cyl + 1e-9 * axis
    a_cap, b_cap, r_cap = bounding_capsule(p)
    volumes = {
        "capsule": np.pi * r_cap**2 * float(np.linalg.norm(b_cap - a_cap)) + 4.0 / 3.0 * np.pi * r_cap**3,
        "cylinder": np.pi * r_cyl**2 * float(np.linalg.norm(b_cyl - a_cyl)),
        "box": float(np.prod(size)),
    }
    best = min(volumes, key=lambda k: volumes[k])
    if best == "capsule":
        return "capsule", a_cap, b_cap, r_cap
    if best == "cylinder":
        return "cylinder", a_cyl, b_cyl, r_cyl
    return "box", pose, size, 0.0
