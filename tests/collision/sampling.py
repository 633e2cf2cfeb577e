"""Independent oracles for the collision tests: surface points of each primitive on a grid of known spacing,
and point membership by the primitive's defining inequalities (no code of rmms_cli.collision)."""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from rmms_cli.collision.primitives import Box, Capsule, Cylinder, Primitive, Sphere


def _frame(d: np.ndarray) -> np.ndarray:
    z = d / np.linalg.norm(d)
    x = np.cross([1.0, 0.0, 0.0] if abs(z[0]) < 0.9 else [0.0, 1.0, 0.0], z)
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], axis=1)


def _n(length: float, spacing: float) -> int:
    return max(2, math.ceil(length / spacing) + 1)


def _sphere_cap(r: float, spacing: float, lo: float = 0.0, hi: float = math.pi) -> np.ndarray:
    """Points of the unit-frame sphere of radius r with polar angle in [lo, hi], spacing ≤ spacing."""
    out = []
    for phi in np.linspace(lo, hi, _n(r * (hi - lo), spacing)):
        k = _n(2 * math.pi * r * math.sin(phi), spacing)
        th = np.linspace(0, 2 * math.pi, k, endpoint=False)
        out.append(np.stack([r * math.sin(phi) * np.cos(th), r * math.sin(phi) * np.sin(th), np.full(k, r * math.cos(phi))], axis=1))
    return np.concatenate(out)


def _disc(r: float, spacing: float, z: float) -> np.ndarray:
    out = []
    for rho in np.linspace(0, r, _n(r, spacing)):
        k = _n(2 * math.pi * rho, spacing)
        th = np.linspace(0, 2 * math.pi, k, endpoint=False)
        out.append(np.stack([rho * np.cos(th), rho * np.sin(th), np.full(k, z)], axis=1))
    return np.concatenate(out)


def surface_points(p: Primitive, spacing: float) -> np.ndarray:
    """Points on the surface of ``p`` such that every surface point is within ``spacing`` of one (M, 3)."""
    if isinstance(p, Sphere):
        return p.center + _sphere_cap(p.radius, spacing)
    if isinstance(p, (Capsule, Cylinder)):
        d = p.b - p.a
        L = float(np.linalg.norm(d))
        R = _frame(d) if L > 0 else np.eye(3)
        r = p.radius
        k = _n(2 * math.pi * r, spacing)
        th = np.linspace(0, 2 * math.pi, k, endpoint=False)
        zs = np.linspace(0, L, _n(L, spacing))
        side = np.stack([np.repeat(r * np.cos(th)[None], len(zs), 0), np.repeat(r * np.sin(th)[None], len(zs), 0),
                         np.repeat(zs[:, None], k, 1)], axis=-1).reshape(-1, 3)
        if isinstance(p, Capsule):
            ends = [_sphere_cap(r, spacing, math.pi / 2, math.pi), _sphere_cap(r, spacing, 0, math.pi / 2) + [0, 0, L]]
        else:
            ends = [_disc(r, spacing, 0.0), _disc(r, spacing, L)]
        local = np.concatenate([side, *ends])
        return p.a + local @ R.T
    assert isinstance(p, Box)
    h = p.size / 2
    pts = []
    for axis in range(3):
        u, v = [i for i in range(3) if i != axis]
        gu = np.linspace(-h[u], h[u], _n(2 * h[u], spacing))
        gv = np.linspace(-h[v], h[v], _n(2 * h[v], spacing))
        U, V = np.meshgrid(gu, gv)
        for sign in (-1, 1):
            face = np.zeros(U.shape + (3,))
            face[..., u], face[..., v], face[..., axis] = U, V, sign * h[axis]
            pts.append(face.reshape(-1, 3))
    local = np.concatenate(pts)
    return local @ p.pose[:3, :3].T + p.pose[:3, 3]


def inside(p: Primitive, x: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """Whether points ``x`` (M, 3) are in the solid ``p`` shrunk by ``margin`` (its defining inequalities)."""
    if isinstance(p, Sphere):
        return np.linalg.norm(x - p.center, axis=1) <= p.radius - margin
    if isinstance(p, (Capsule, Cylinder)):
        d = p.b - p.a
        L2 = float(d @ d)
        t = (x - p.a) @ d / L2 if L2 > 0 else np.zeros(len(x))
        if isinstance(p, Capsule):
            closest = p.a + np.clip(t, 0, 1)[:, None] * d
            return np.linalg.norm(x - closest, axis=1) <= p.radius - margin
        radial = np.linalg.norm(x - p.a - t[:, None] * d, axis=1)
        L = math.sqrt(L2)
        return (radial <= p.radius - margin) & (t * L >= margin) & (t * L <= L - margin)
    local = (x - p.pose[:3, 3]) @ p.pose[:3, :3]
    return np.all(np.abs(local) <= p.size / 2 - margin, axis=1)


def sampled_distance(a: Primitive, b: Primitive, spacing: float) -> float:
    """The smallest distance between surface samples of ``a`` and ``b`` at this spacing."""
    pa, pb = surface_points(a, spacing), surface_points(b, spacing)
    return float(cKDTree(pb).query(pa)[0].min())


def sampled_overlap(a: Primitive, b: Primitive, spacing: float, margin: float = 0.0) -> bool:
    """Whether a surface sample of one lies in the other (shrunk by ``margin``)."""
    return bool(inside(b, surface_points(a, spacing), margin).any() or inside(a, surface_points(b, spacing), margin).any())
