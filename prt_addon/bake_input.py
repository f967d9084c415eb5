"""The derived inputs of one bake, computed once and shared by plan, predict, bake and estimate.

:class:`BakeInput` holds, for the receivers in world space: unit vertex normals and their
validity (:func:`vertex_normals`), face normals (winding gives the front side), the local
edge scale, the trace frame's centre and the offset ray origins (:mod:`.raytrace`), the
occluders and the contacts between parts (:mod:`.contacts`); its tracer (the embree scene of
receivers + occluders in the trace frame) is built on first use and kept, so pilot runs, the
bake and the error estimate share one BVH. Every ray of a bake starts and is decided through it
(:meth:`BakeInput.occluded`, :meth:`BakeInput.intersect`): one rule for every kind of bake point.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np

from . import contacts, raytrace, spatial


def face_normals(verts: np.ndarray, tris: np.ndarray) -> np.ndarray:
    """Area-weighted (unnormalised) face normals (T, 3): ``cross(b − a, c − a)``."""
    v = np.asarray(verts, dtype=np.float64)
    a, b, c = v[tris[:, 0]], v[tris[:, 1]], v[tris[:, 2]]
    return np.cross(b - a, c - a)


def vertex_normals(verts, tris, normals=None):
    """Unit vertex normals (V, 3) and a validity mask (V,).

    Given ``normals`` are used where finite and non-zero; elsewhere the area-weighted
    average of the incident face normals, then the plain average of their unit normals
    (a vertex of only zero-area triangles). Vertices with none of these (loose vertices)
    are invalid and get zero transport.
    """
    verts = np.asarray(verts, dtype=np.float64)
    V = verts.shape[0]
    fn = face_normals(verts, tris)
    area_sum = np.zeros((V, 3))
    unit_sum = np.zeros((V, 3))
    length = np.linalg.norm(fn, axis=1, keepdims=True)
    unit = np.divide(fn, length, out=np.zeros_like(fn), where=length > 0)
    for corner in range(3):
        for axis in range(3):
            area_sum[:, axis] += np.bincount(tris[:, corner], fn[:, axis], minlength=V)
            unit_sum[:, axis] += np.bincount(tris[:, corner], unit[:, axis], minlength=V)
    out = np.zeros((V, 3))
    valid = np.zeros(V, dtype=bool)
    candidates = [area_sum, unit_sum]
    if normals is not None:
        candidates.insert(0, np.asarray(normals, dtype=np.float64))
    for cand in candidates:
        n = np.linalg.norm(cand, axis=1)
        ok = ~valid & np.isfinite(n) & (n > 1e-30)
        out[ok] = cand[ok] / n[ok, None]
        valid |= ok
    return out, valid


def check_geometry(verts, tris):
    """``(verts float64 (V, 3), tris int64 (T, 3))``; ``ValueError`` for bad indices or NaN/Inf."""
    verts = np.asarray(verts, dtype=np.float64).reshape(-1, 3)
    tris = np.asarray(tris, dtype=np.int64).reshape(-1, 3)
    if tris.size and (tris.min() < 0 or tris.max() >= verts.shape[0]):
        raise ValueError("triangle indices out of range")
    if not np.all(np.isfinite(verts)):
        raise ValueError("vertex positions contain NaN/Inf")
    return verts, tris


@dataclass(eq=False)
class BakeInput:
    verts: np.ndarray  # (V, 3) float64, world space
    tris: np.ndarray  # (T, 3) int64
    normals: np.ndarray  # (V, 3) unit (zero where invalid)
    valid: np.ndarray  # (V,) bool: has a usable normal
    face_normals: np.ndarray  # (T, 3)
    scale: np.ndarray  # (V,) mean incident edge length
    centre: np.ndarray  # (3,) the trace frame's origin
    origins: np.ndarray  # (V, 3) float32 offset ray origins in the trace frame
    occluders: np.ndarray  # (M, 3, 3) float64 world-space triangles that only block light
    lead: np.ndarray | None = None  # (V,) float32 how far along its rays each point's rays start
    radius: np.ndarray | None = None  # (V,) its contact radius (trace frame)
    parts: np.ndarray | None = None  # (V,) the part (object) of each row; occluders are part −1
    workers: int | None = None
    seconds: float = 0.0  # what building these cost (a prediction's set-up time)
    bvh_seconds: float | None = None  # what building the tracer cost, once built
    _tracer: object = None
    _scene_normals: np.ndarray | None = None
    _contacts: object = None
    _hierarchies: dict = dataclasses.field(default_factory=dict)

    @classmethod
    def build(cls, verts, tris, normals=None, occluders=None, workers=None, scale=None, parts=None) -> BakeInput:
        """``scale`` (V,): the local feature size where > 0 (texel points: a texel's side),
        else the mean incident edge length; ``parts`` (V,): the object of each row (default: one)."""
        t = time.perf_counter()
        verts, tris = check_geometry(verts, tris)
        n, valid = vertex_normals(verts, tris, normals)
        edges = raytrace.edge_scale(verts, tris)
        scale = edges if scale is None else np.where(np.asarray(scale, np.float64) > 0, scale, edges)
        centre = raytrace.trace_centre(verts)
        parts = np.zeros(verts.shape[0], np.int64) if parts is None else np.asarray(parts, np.int64)
        unit = raytrace.rounding_unit(verts - centre, scale, raytrace.part_extents(verts, parts))
        origins = raytrace.offset_origins(verts - centre, n, unit).astype(np.float32)
        occ = np.zeros((0, 3, 3)) if occluders is None else np.asarray(occluders, np.float64).reshape(-1, 3, 3)
        return cls(verts, tris, n, valid, face_normals(verts, tris), scale, centre, origins, occ,
                   (raytrace.LEAD_ULPS * unit).astype(np.float32), raytrace.CONTACT_ULPS * unit, parts, workers,
                   time.perf_counter() - t)

    @property
    def V(self) -> int:
        return self.verts.shape[0]

    def tracer(self) -> raytrace.Tracer:
        """Receivers and occluders in the trace frame (built once; first query builds the BVH)."""
        if self._tracer is None:
            t = time.perf_counter()
            tris = (self.verts - self.centre)[self.tris].astype(np.float32)
            if len(self.occluders):
                tris = np.concatenate([tris, (self.occluders - self.centre).astype(np.float32)])
            self._tracer = raytrace.Tracer(tris, self.workers)
            self._tracer.occluded_here(self.origins[:1], np.float32([[0, 0, 1]]))  # build the BVH now
            self.bvh_seconds = time.perf_counter() - t
        return self._tracer

    def scene_face_normals(self) -> np.ndarray:
        """Face normals (T + M, 3) of every triangle of the tracer, in its order (receivers, then
        occluders), computed once."""
        if self._scene_normals is None:
            occ = self.occluders
            self._scene_normals = np.concatenate([self.face_normals,
                                                  np.cross(occ[:, 1] - occ[:, 0], occ[:, 2] - occ[:, 0])])
        return self._scene_normals

    def with_occluders(self, occluders) -> BakeInput:
        """The same receivers with other occluders (a new tracer; every derived array shared)."""
        occ = np.zeros((0, 3, 3)) if occluders is None else np.asarray(occluders, np.float64).reshape(-1, 3, 3)
        if occ.shape == self.occluders.shape and np.array_equal(occ, self.occluders):
            return self
        return dataclasses.replace(self, occluders=occ, _tracer=None, bvh_seconds=None, _scene_normals=None,
                                   _contacts=None, _hierarchies={})

    def contacts(self) -> contacts.Contacts:
        """Every row's contacts with other parts' and occluders' triangles (found once)."""
        if self._contacts is None:
            if not len(self.occluders) and (self.parts.size == 0 or self.parts.min() == self.parts.max()):
                self._contacts = contacts.none(self.V)  # one part, nothing else: no contacts
                return self._contacts
            tri_part = self.parts[self.tris[:, 0]] if self.tris.size else np.zeros(0, np.int64)
            corners = (self.verts - self.centre)[self.tris]
            if len(self.occluders):
                corners = np.concatenate([corners, self.occluders - self.centre])
                tri_part = np.concatenate([tri_part, np.full(len(self.occluders), -1)])
            rows = np.flatnonzero(self.valid)
            self._contacts = contacts.find(self.verts - self.centre, self.radius, self.parts, corners, tri_part,
                                           rows)
        return self._contacts

    def first_round(self, rows: np.ndarray) -> spatial.FirstRound:
        """Spatial reuse's first round of anchors over ``rows`` (:mod:`.spatial`; contacts and open
        edges always traced, contacts never read by a prediction), built once per set of rows."""
        key = ("first", rows.size, hash(np.ascontiguousarray(rows, np.int64).tobytes()))
        if key not in self._hierarchies:
            touching = self.contacts().has
            forced = spatial.boundary_rows(self.tris, self.V) | touching
            self._hierarchies[key] = spatial.first_round(self.tris, self.V, rows, forced, touching)
        return self._hierarchies[key]

    def hierarchy(self, rows: np.ndarray, depth: int) -> spatial.Hierarchy:
        """The spatial-reuse hierarchy of ``rows`` from :meth:`first_round`, built once per set of rows."""
        key = (depth, rows.size, hash(np.ascontiguousarray(rows, np.int64).tobytes()))
        if key not in self._hierarchies:
            self._hierarchies[key] = spatial.hierarchy(self.verts, self.normals, self.first_round(rows), rows,
                                                       depth)
        return self._hierarchies[key]

    def starts(self, rows: np.ndarray, dirs: np.ndarray) -> np.ndarray:
        """Where rays of ``rows`` (N,) with directions ``dirs`` (N, 3) start (:mod:`.raytrace`)."""
        out = self.origins[rows]
        out += dirs * self.lead[rows][:, None]
        return out

    def occluded(self, rows: np.ndarray, dirs: np.ndarray) -> np.ndarray:
        """Bool (N,): is the ray of row ``rows[i]`` in direction ``dirs[i]`` blocked — by the
        tracer past its start, or by a contact (in the calling thread: work items run on the pool)."""
        dirs = np.ascontiguousarray(dirs, np.float32)
        starts = self.starts(rows, dirs)
        touching = self.contacts().resolve(rows, dirs, starts)
        return self.tracer().occluded_here(starts, dirs) | touching

    def intersect(self, rows: np.ndarray, dirs: np.ndarray):
        """Closest hits ``(prim, u, v, t, contact)`` of the rays of ``rows``: ``prim`` −1 where the
        tracer finds nothing or a contact blocks the ray first (``contact`` True: blocked, no surface
        seen from its front)."""
        dirs = np.ascontiguousarray(dirs, np.float32)
        starts = self.starts(rows, dirs)
        touching = self.contacts().resolve(rows, dirs, starts)
        prim, u, v, t = self.tracer().intersect_here(starts, dirs)
        return np.where(touching, -1, prim), u, v, t, touching

    def close(self) -> None:
        """Stop the tracer's worker threads (it can be used again)."""
        if self._tracer is not None:
            self._tracer.close()
