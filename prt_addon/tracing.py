"""What the ray work items of one bake share: the tracer in its frame, the ray origins, and
the recording of receiver hits for the bounce operator (used by :mod:`.transport`'s QMC
strategy and by :mod:`.baselines`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import raytrace


def face_normals(verts: np.ndarray, tris: np.ndarray) -> np.ndarray:
    """Area-weighted (unnormalised) face normals (T, 3): ``cross(b − a, c − a)``."""
    v = np.asarray(verts, dtype=np.float64)
    a, b, c = v[tris[:, 0]], v[tris[:, 1]], v[tris[:, 2]]
    return np.cross(b - a, c - a)


def coalesce(V: int, rows, cols, vals):
    """Sum duplicate (row, col) entries → sorted flat keys ``row·V + col`` and their values.

    Called on the worker threads (each work item owns its rows), so only the cheap merge
    runs on the main thread.
    """
    uniq, inv = np.unique(rows.astype(np.int64) * V + cols, return_inverse=True)
    return uniq, np.bincount(inv, vals, minlength=uniq.size)


@dataclass
class TraceSetup:
    """Everything the ray work items share, built once per bake (see :func:`bake_steps`)."""

    tris: np.ndarray  # (T, 3) receiver triangles
    normals: np.ndarray  # (V, 3) unit vertex normals
    face_normals: np.ndarray  # (T, 3) receiver face normals (winding → front side)
    origins: np.ndarray  # (V, 3) float32 offset ray origins in the trace frame
    tracer: raytrace.Tracer
    degree: int
    samples: int
    seed: int
    bounce: object = None  # a bounce operator when hits are recorded (INTERREFLECTED)


def setup_trace(verts, tris, normals, occluders, *, degree, samples, seed, workers, bounce=None) -> TraceSetup:
    """The tracer in a frame centred on the receivers, and the offset ray origins."""
    centre = raytrace.trace_centre(verts)
    local_verts = verts - centre
    all_tris = local_verts[tris].astype(np.float32)
    if occluders is not None and len(occluders):
        occ = np.asarray(occluders, np.float64).reshape(-1, 3, 3) - centre
        all_tris = np.concatenate([all_tris, occ.astype(np.float32)])
    scale = raytrace.edge_scale(verts, tris)
    origins = raytrace.offset_origins(local_verts, normals, scale).astype(np.float32)
    return TraceSetup(tris, normals, face_normals(verts, tris), origins, raytrace.Tracer(all_tris, workers),
                      degree, samples, seed, bounce)


def record_hits(setup: TraceSetup, vid, owner, dirs, prim, u, v, weight):
    """Coalesced bounce-operator entries of one work item: each front-facing receiver hit spreads
    ``weight`` over the hit triangle's corners by its barycentrics. Back faces and occluder-only
    geometry record nothing (they block light). ``owner``: the index in ``vid`` of each ray's
    vertex, or None for ``ray // samples`` (the QMC layout)."""
    T = setup.tris.shape[0]
    rows = np.flatnonzero((prim >= 0) & (prim < T))
    p = prim[rows]
    front = np.einsum("ij,ij->i", setup.face_normals[p], dirs[rows]) < 0
    rows, p = rows[front], p[front]
    bu, bv = u[rows].astype(np.float64), v[rows].astype(np.float64)
    w = weight if np.isscalar(weight) else weight[rows][:, None]
    bary = np.stack([1.0 - bu - bv, bu, bv], axis=1) * w
    V = setup.normals.shape[0]
    ray_vertex = rows // setup.samples if owner is None else owner[rows]
    return coalesce(V, np.repeat(vid[ray_vertex], 3), setup.tris[p].reshape(-1), bary.reshape(-1))


