"""Batched, multi-threaded ray queries with embreex.

One :class:`Tracer` per bake holds all triangles (receivers and occluders) in the trace frame.
Each embreex call runs on one thread and releases the GIL, so rays are cut into batches
spread over a pool of ``os.cpu_count()`` workers.

Frame: rays are traced in a frame centred on the receivers (:func:`trace_centre`), so a small
object far from the world origin keeps its float32 precision: the tracer's triangles and ray
origins are world positions minus that centre (directions and results do not change).

Where rays start (one rule for vertices, face-corner nodes, texel points, bounce nodes and
glossy bakes): embreex has no ``tnear``, and a fixed fraction of the object's size would carry
origins through a floor the object rests on. So every offset follows the float32 rounding of
the point instead: with ``u = ulp_f32(max(|p − c|∞, h, e))`` (:func:`rounding_unit`; ``h`` the
local feature size and ``e`` the size of the point's object — Blender stores its coordinates in
float32, so its faces are that far from flat — keep it from vanishing at the frame's centre;
it is scale-free), a ray of direction ``d`` from point ``p`` with unit normal ``n`` starts at

    ``p + ORIGIN_ULPS·u·n + LEAD_ULPS·u·d``

— just past its own surface, and a little along the ray, so that a surface through ``p``
parallel to the normal (a wall on a grid line) is not hit at t ≈ 0. Hits closer than
``CONTACT_ULPS·u`` to the point are not the tracer's to decide: surfaces of other objects
passing that close are contacts (:mod:`.contacts`), decided exactly by one rule, and a ray that
leaves a contact surface starts in front of it. Back faces block like front faces: a ray leaving
through the back of an open floor is under it.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

BATCH = 1 << 17  # rays per embreex call (≥ 10⁵)


def edge_scale(verts: np.ndarray, tris: np.ndarray) -> np.ndarray:
    """Mean length of the edges incident to each vertex (V,); 0 for loose vertices."""
    V = verts.shape[0]
    total = np.zeros(V)
    count = np.zeros(V)
    for a, b in ((0, 1), (1, 2), (2, 0)):
        length = np.linalg.norm(verts[tris[:, a]] - verts[tris[:, b]], axis=1)
        for end in (a, b):
            total += np.bincount(tris[:, end], length, minlength=V)
            count += np.bincount(tris[:, end], minlength=V)
    return np.divide(total, count, out=np.zeros(V), where=count > 0)


ORIGIN_ULPS = 16.0  # the origin's offset along the normal, in float32 rounding units at the point
LEAD_ULPS = 8.0  # … and along the ray
CONTACT_ULPS = 32.0  # surfaces of other objects this close to a point are contacts (:mod:`.contacts`)


def trace_centre(points: np.ndarray) -> np.ndarray:
    """The centre of the trace frame: the middle of the bounding box of ``points`` (float64)."""
    points = np.asarray(points, np.float64).reshape(-1, 3)
    if points.shape[0] == 0:
        return np.zeros(3)
    return 0.5 * (points.min(axis=0) + points.max(axis=0))


def rounding_unit(points: np.ndarray, scale: np.ndarray, extent=0.0) -> np.ndarray:
    """Per point (in the trace frame): the float32 spacing at its largest coordinate, its local
    feature size ``scale`` or its object's size ``extent``, whichever is largest (V,) float64."""
    mag = np.maximum(np.abs(np.asarray(points, np.float64)).max(axis=1), np.asarray(scale, np.float64))
    mag = np.maximum(mag, np.asarray(extent, np.float64))
    return np.spacing(mag.astype(np.float32)).astype(np.float64)


def part_extents(points: np.ndarray, parts: np.ndarray) -> np.ndarray:
    """Per point, the largest side of the bounding box of its part (object) (V,)."""
    points = np.asarray(points, np.float64)
    if points.shape[0] == 0:
        return np.zeros(0)
    parts = np.asarray(parts)
    if parts.min() == parts.max():  # one object: one size
        return np.full(points.shape[0], float((points.max(axis=0) - points.min(axis=0)).max()))
    labels, inverse = np.unique(parts, return_inverse=True)
    lo = np.full((labels.size, 3), np.inf)
    hi = np.full((labels.size, 3), -np.inf)
    np.minimum.at(lo, inverse, points)
    np.maximum.at(hi, inverse, points)
    return (hi - lo).max(axis=1)[inverse]


def min_offset(scale: np.ndarray) -> np.ndarray:
    """A lower bound, in any trace frame, of the height above its tangent plane at which every ray
    of a point with feature size ``scale`` starts (the planner's exact proofs rely on it)."""
    return ORIGIN_ULPS * np.spacing(np.asarray(scale, np.float32)).astype(np.float64)


def offset_origins(points: np.ndarray, normals: np.ndarray, unit: np.ndarray) -> np.ndarray:
    """Points (in the trace frame) moved by ``ORIGIN_ULPS·unit`` along their unit normals (float64 in)."""
    return points + normals * (ORIGIN_ULPS * unit)[:, None]


def worker_count(workers: int | None = None) -> int:
    """The ray-tracing threads a :class:`Tracer` uses for ``workers`` (None: one per core)."""
    return max(1, workers or os.cpu_count() or 1)


class Tracer:
    """Occlusion and closest-hit queries against a fixed set of triangles (T, 3, 3)."""

    def __init__(self, triangles: np.ndarray, workers: int | None = None):
        from embreex import rtcore_scene
        from embreex.mesh_construction import TriangleMesh

        tri = np.ascontiguousarray(triangles, dtype=np.float32)
        if tri.ndim != 3 or tri.shape[1:] != (3, 3):
            raise ValueError(f"triangles must be (T, 3, 3), got {tri.shape}")
        self.n_triangles = tri.shape[0]
        self.workers = worker_count(workers)
        self._scene = rtcore_scene.EmbreeScene()
        if self.n_triangles:
            TriangleMesh(self._scene, tri)
        self._pool_ = None

    @property
    def _pool(self):
        """The worker pool, started on first use (again after :meth:`close`); None single-threaded."""
        if self._pool_ is None and self.workers > 1:
            self._pool_ = ThreadPoolExecutor(self.workers)
        return self._pool_

    def close(self):
        """Stop the worker threads (the triangles stay: the tracer can be used again)."""
        if self._pool_ is not None:
            self._pool_.shutdown()
            self._pool_ = None

    def map_ordered(self, fn, items, inflight: int | None = None):
        """Yield ``fn(item)`` in order, running up to ``inflight`` items at once on the pool.

        Whole work items (ray generation, tracing, reduction) run on the workers, so the
        numpy work around the rays overlaps with tracing instead of idling the other cores.
        """
        items = list(items)
        if self._pool is None:
            for item in items:
                yield fn(item)
            return
        inflight = inflight or 2 * self.workers
        pending = []
        for item in items:
            pending.append(self._pool.submit(fn, item))
            if len(pending) >= inflight:
                yield pending.pop(0).result()
        for fut in pending:
            yield fut.result()

    def occluded_here(self, origins: np.ndarray, dirs: np.ndarray) -> np.ndarray:
        """Like :meth:`occluded` but in the calling thread (for work already on the pool)."""
        if self.n_triangles == 0 or origins.shape[0] == 0:
            return np.zeros(origins.shape[0], dtype=bool)
        return self._scene.run(np.ascontiguousarray(origins, np.float32),
                               np.ascontiguousarray(dirs, np.float32), query="OCCLUDED") != -1

    def intersect_here(self, origins: np.ndarray, dirs: np.ndarray):
        """Like :meth:`intersect` but in the calling thread."""
        n = origins.shape[0]
        if self.n_triangles == 0 or n == 0:
            return (np.full(n, -1, np.int32), np.zeros(n, np.float32), np.zeros(n, np.float32),
                    np.full(n, np.inf, np.float32))
        r = self._scene.run(np.ascontiguousarray(origins, np.float32),
                            np.ascontiguousarray(dirs, np.float32), output=1)
        return r["primID"], r["u"], r["v"], r["tfar"]

    def _map(self, fn, n: int):
        spans = [(a, min(a + BATCH, n)) for a in range(0, n, BATCH)]
        if self._pool is None or len(spans) == 1:
            return [fn(a, b) for a, b in spans]
        return list(self._pool.map(lambda ab: fn(*ab), spans))

    def occluded(self, origins: np.ndarray, dirs: np.ndarray) -> np.ndarray:
        """Bool (N,): does the ray hit anything? (directions need not be unit; spread over the pool)."""
        o = np.ascontiguousarray(origins, dtype=np.float32)
        d = np.ascontiguousarray(dirs, dtype=np.float32)
        if self.n_triangles == 0 or o.shape[0] == 0:
            return np.zeros(o.shape[0], dtype=bool)
        parts = self._map(lambda a, b: self._scene.run(o[a:b], d[a:b], query="OCCLUDED") != -1,
                          o.shape[0])
        return np.concatenate(parts)

    def intersect(self, origins: np.ndarray, dirs: np.ndarray):
        """Closest hit: ``(prim (N,) int32 with −1 = miss, u (N,), v (N,), t (N,))``."""
        o = np.ascontiguousarray(origins, dtype=np.float32)
        d = np.ascontiguousarray(dirs, dtype=np.float32)
        n = o.shape[0]
        if self.n_triangles == 0 or n == 0:
            return (np.full(n, -1, np.int32), np.zeros(n, np.float32), np.zeros(n, np.float32),
                    np.full(n, np.inf, np.float32))

        def run(a, b):
            r = self._scene.run(o[a:b], d[a:b], output=1)
            return r["primID"], r["u"], r["v"], r["tfar"]

        parts = self._map(run, n)
        return tuple(np.concatenate([p[i] for p in parts]) for i in range(4))
