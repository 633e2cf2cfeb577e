"""Hypothesis strategies for random primitives (metres, within a 0.6 m cube, so that pairs overlap or not)."""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st

from rmms_cli.collision.primitives import Box, Capsule, Cylinder, Primitive, Sphere

coordinate = st.floats(-0.3, 0.3, allow_nan=False)
point = st.tuples(coordinate, coordinate, coordinate).map(np.array)
size = st.floats(0.02, 0.3, allow_nan=False)
quaternion = st.tuples(*[st.floats(-1, 1, allow_nan=False)] * 4).filter(lambda q: sum(x * x for x in q) > 0.01)


def rotation(q: tuple[float, float, float, float]) -> np.ndarray:
    w, x, y, z = np.array(q) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def _axis(centre: np.ndarray, q: tuple, length: float) -> tuple[np.ndarray, np.ndarray]:
    d = rotation(q)[:, 2] * length / 2
    return centre - d, centre + d


def _box(c: np.ndarray, q: tuple, s: tuple) -> Box:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = rotation(q), c
    return Box(T, np.array(s))


PRIMITIVES = {
    "sphere": st.builds(Sphere, point, size),
    "capsule": st.builds(lambda c, q, L, r: Capsule(*_axis(c, q, L), r), point, quaternion, st.floats(0.0, 0.4), size),
    "cylinder": st.builds(lambda c, q, L, r: Cylinder(*_axis(c, q, L), r), point, quaternion, st.floats(0.02, 0.4), size),
    "box": st.builds(_box, point, quaternion, st.tuples(size, size, size)),
}


def primitive(kind: str) -> st.SearchStrategy[Primitive]:
    """Random primitives of one kind."""
    return PRIMITIVES[kind]
