"""*Store In: Auto* — vertices or texels for one receiver, from the shadow detail the scene casts on it.

An object at distance ``d`` above a surface casts on it, under environment light, a shadow whose
light changes over lengths of about ``d`` (the contact shadow of something resting on a floor
is as wide as the gap under it). Vertices resolve it where the faces there are smaller than
``d``; texels are needed where they are larger. So: take :data:`SURFACE_SAMPLES` points spread
over the receiver by area, find the one closest to any other shadow-casting geometry (distance
``d``), and bake per texel when the face under that point is larger than
:data:`RESOLVE_FACTOR` · ``d`` (its longest edge). The receiver's own shadows on itself are what
its vertices describe, and are not considered.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SURFACE_SAMPLES = 4096  # points spread over the receiver
OTHER_POINTS = 20_000  # points of the other geometry (its vertices and face centres, thinned)
RESOLVE_FACTOR = 2.0  # texels when the face near the closest object is longer than this × its distance
_BLOCK = 512


@dataclass(frozen=True)
class Choice:
    texels: bool
    face: float  # longest edge of the receiver's face nearest the other geometry
    distance: float  # from that face to the nearest other geometry (inf: none)

    def reason(self, name: str, other: str = "the nearest object") -> str:
        if not np.isfinite(self.distance):
            return f"{name}: nothing else casts shadows on it: vertices"
        verdict = ("texels (its vertices are too far apart for that shadow)" if self.texels
                   else "vertices (they are close enough for that shadow)")
        return (f"{name}: faces {self.face:.3g} long where {other} is {self.distance:.3g} away, the size of the "
                f"shadow detail cast on it: {verdict}")


def surface_samples(verts, tris, n: int = SURFACE_SAMPLES):
    """``n`` points spread over the triangles by area (stratified, deterministic) and the
    triangle of each → ``(points (n, 3), tri (n,))``."""
    v = np.asarray(verts, np.float64)[np.asarray(tris)]
    area = 0.5 * np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), axis=1)
    if area.sum() <= 0:
        return np.zeros((0, 3)), np.zeros(0, np.int64)
    cdf = np.cumsum(area) / area.sum()
    u = (np.arange(n) + 0.5) / n
    tri = np.minimum(np.searchsorted(cdf, u), len(area) - 1)
    golden = 0.6180339887498949  # a second, well-spread coordinate for the point inside its triangle
    a, b = (np.arange(n) * golden) % 1.0, (np.arange(n) * golden * golden + 0.5) % 1.0
    flip = a + b > 1.0
    a, b = np.where(flip, 1.0 - a, a), np.where(flip, 1.0 - b, b)
    p = v[tri, 0] + a[:, None] * (v[tri, 1] - v[tri, 0]) + b[:, None] * (v[tri, 2] - v[tri, 0])
    return p, tri


def thinned(points, limit: int = OTHER_POINTS) -> np.ndarray:
    points = np.asarray(points, np.float64).reshape(-1, 3)
    step = max(1, -(-points.shape[0] // limit))
    return points[::step]


def choose(verts, tris, others) -> Choice:
    """The choice for a receiver (``verts`` (V, 3), ``tris`` (T, 3), world space) among ``others``
    (M, 3): points of the other shadow-casting geometry (e.g. :func:`thinned` vertices and face
    centres)."""
    others = np.asarray(others, np.float64).reshape(-1, 3)
    points, tri = surface_samples(verts, tris)
    if points.shape[0] == 0 or others.shape[0] == 0:
        return Choice(False, 0.0, float("inf"))
    best, where = np.inf, 0
    for a in range(0, points.shape[0], _BLOCK):
        block = points[a:a + _BLOCK]
        d2 = ((block[:, None, :] - others[None, :, :]) ** 2).sum(axis=2).min(axis=1)
        i = int(np.argmin(d2))
        if d2[i] < best:
            best, where = float(d2[i]), a + i
    v = np.asarray(verts, np.float64)[np.asarray(tris)[tri[where]]]
    face = float(max(np.linalg.norm(v[1] - v[0]), np.linalg.norm(v[2] - v[1]), np.linalg.norm(v[0] - v[2])))
    distance = float(np.sqrt(best))
    return Choice(face > RESOLVE_FACTOR * distance, face, distance)
