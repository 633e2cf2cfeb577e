"""The collision primitives: sphere, capsule, cylinder and box, each in a body frame (SI, immutable).

A primitive is a small value type over read-only numpy arrays, given in the frame of the body it belongs
to (a catalog module's input frame, a DH link frame, the world). :meth:`transformed` gives the same
solid in another frame (``T`` maps the primitive's frame to the new one).

On a joint module a primitive is on the ``input`` body (the housing, carried by the link before the joint,
as the module's inertial is) or on the ``output`` body (the flange side, moved by the joint); both are given
in the module's input frame at q = 0 (:attr:`body`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from rmms_cli.modular.frozen import FrozenArrays
from rmms_cli.typing import FloatArray

#: The kinds of primitive, in the order the pair functions of :mod:`rmms_cli.collision.distance` use.
KINDS = ("sphere", "capsule", "cylinder", "box")

Body = Literal["input", "output"]


def _vec3(value: ArrayLike, what: str) -> FloatArray:
    v = np.asarray(value, dtype=float)
    if v.shape != (3,) or not np.isfinite(v).all():
        raise ValueError(f"{what}: expected 3 finite numbers, got shape {v.shape}")
    return v


def _radius(r: float, what: str) -> float:
    r = float(r)
    if not (np.isfinite(r) and r > 0):
        raise ValueError(f"{what}: expected a radius > 0, got {r!r}")
    return r


def _apply(T: ArrayLike, p: FloatArray) -> FloatArray:
    T = np.asarray(T, dtype=float)
    return T[:3, :3] @ p + T[:3, 3]


@dataclass(frozen=True)
class Sphere(FrozenArrays):
    """A ball: ``center`` (3,), m, in the body frame, and ``radius`` > 0, m."""

    center: FloatArray
    radius: float
    body: Body = "input"

    _ARRAYS = (("center", float),)
    kind = "sphere"

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _vec3(self.center, "sphere center"))
        object.__setattr__(self, "radius", _radius(self.radius, "sphere"))
        super().__post_init__()

    def transformed(self, T: ArrayLike) -> Sphere:
        """The same ball in the frame that ``T`` (4, 4) maps this one into."""
        return Sphere(_apply(T, self.center), self.radius, self.body)

    def bounding_sphere(self) -> tuple[FloatArray, float]:
        """A ball that contains the solid: centre (3,) and radius, m."""
        return self.center, self.radius


@dataclass(frozen=True)
class Capsule(FrozenArrays):
    """The points within ``radius`` (m, > 0) of the segment from ``a`` to ``b`` ((3,) each, m; a = b is a ball)."""

    a: FloatArray
    b: FloatArray
    radius: float
    body: Body = "input"

    _ARRAYS = (("a", float), ("b", float))
    kind = "capsule"

    def __post_init__(self) -> None:
        object.__setattr__(self, "a", _vec3(self.a, "capsule a"))
        object.__setattr__(self, "b", _vec3(self.b, "capsule b"))
        object.__setattr__(self, "radius", _radius(self.radius, "capsule"))
        super().__post_init__()

    def transformed(self, T: ArrayLike) -> Capsule:
        """The same capsule in the frame that ``T`` (4, 4) maps this one into."""
        return Capsule(_apply(T, self.a), _apply(T, self.b), self.radius, self.body)

    def bounding_sphere(self) -> tuple[FloatArray, float]:
        """A ball that contains the solid: centre (3,) and radius, m."""
        return 0.5 * (self.a + self.b), 0.5 * float(np.linalg.norm(self.b - self.a)) + self.radius


@dataclass(frozen=True)
class Cylinder(FrozenArrays):
    """A solid right circular cylinder: the centres ``a``, ``b`` ((3,), m, a ≠ b) of its end discs and ``radius`` (m, > 0)."""

    a: FloatArray
    b: FloatArray
    radius: float
    body: Body = "input"

    _ARRAYS = (("a", float), ("b", float))
    kind = "cylinder"

    def __post_init__(self) -> None:
        object.__setattr__(self, "a", _vec3(self.a, "cylinder a"))
        object.__setattr__(self, "b", _vec3(self.b, "cylinder b"))
        object.__setattr__(self, "radius", _radius(self.radius, "cylinder"))
        if not np.linalg.norm(self.b - self.a) > 0:
            raise ValueError("cylinder: its end centres a and b must differ")
        super().__post_init__()

    def transformed(self, T: ArrayLike) -> Cylinder:
        """The same cylinder in the frame that ``T`` (4, 4) maps this one into."""
        return Cylinder(_apply(T, self.a), _apply(T, self.b), self.radius, self.body)

    def bounding_sphere(self) -> tuple[FloatArray, float]:
        """A ball that contains the solid: centre (3,) and radius, m."""
        return 0.5 * (self.a + self.b), float(np.hypot(0.5 * np.linalg.norm(self.b - self.a), self.radius))


@dataclass(frozen=True)
class Box(FrozenArrays):
    """A solid box: ``pose`` (4, 4), the box's centre and axes in the body frame, and ``size`` (3,), its edge lengths, m (> 0)."""

    pose: FloatArray
    size: FloatArray
    body: Body = "input"

    _ARRAYS = (("pose", float), ("size", float))
    kind = "box"

    def __post_init__(self) -> None:
        pose = np.asarray(self.pose, dtype=float)
        if pose.shape != (4, 4) or not np.isfinite(pose).all():
            raise ValueError(f"box pose: expected a finite (4, 4) transform, got shape {pose.shape}")
        R = pose[:3, :3]
        if not np.allclose(R.T @ R, np.eye(3), atol=1e-9) or np.linalg.det(R) < 0:
            raise ValueError("box pose: its rotation is not a rotation matrix")
        size = _vec3(self.size, "box size")
        if not (size > 0).all():
            raise ValueError(f"box size: expected three edge lengths > 0, got {size.tolist()}")
        object.__setattr__(self, "pose", pose)
        object.__setattr__(self, "size", size)
        super().__post_init__()

    def transformed(self, T: ArrayLike) -> Box:
        """The same box in the frame that ``T`` (4, 4) maps this one into."""
        return Box(np.asarray(T, dtype=float) @ self.pose, self.size, self.body)

    def bounding_sphere(self) -> tuple[FloatArray, float]:
        """A ball that contains the solid: centre (3,) and radius, m."""
        return self.pose[:3, 3], 0.5 * float(np.linalg.norm(self.size))


Primitive = Sphere | Capsule | Cylinder | Box
