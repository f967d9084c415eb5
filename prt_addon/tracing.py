"""What the ray work items of one bake share: the bake's :class:`~.bake_input.BakeInput` (its
tracer, ray origins and normals) with the run's degree, samples and seed, and the recording of
receiver hits for the bounce operator (used by :mod:`.transport`'s QMC strategy and by
:mod:`.baselines`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .bake_input import BakeInput


def coalesce(V: int, rows, cols, vals):
    """Sum duplicate (row, col) entries → sorted flat keys ``row·V + col`` and their values.

    Called on the worker threads (each work item owns its rows), so only the cheap merge
    runs on the main thread.
    """
    uniq, inv = np.unique(rows.astype(np.int64) * V + cols, return_inverse=True)
    return uniq, np.bincount(inv, vals, minlength=uniq.size)


@dataclass
class TraceSetup:
    """Everything the ray work items share (see :func:`prt_addon.transport.bake_steps`)."""

    inputs: BakeInput
    degree: int
    samples: int
    seed: int
    bounce: object = None  # a bounce operator when hits are recorded (INTERREFLECTED)
    stride: int = 1  # only every stride-th ray of a vertex records bounce hits (QMC layout)

    @property
    def tracer(self):
        return self.inputs.tracer()

    @property
    def normals(self) -> np.ndarray:
        return self.inputs.normals

    def ray_rows(self, vid, owner) -> np.ndarray:
        """The bake row of each ray of a work item: ``samples`` per vertex of ``vid`` in order
        (``owner`` None), else ``vid[owner]``."""
        return np.repeat(vid, self.samples) if owner is None else vid[owner]


def receiver_hits(inputs: BakeInput, prim, u, v, dirs, gathers=None):
    """``(rays, triangles, barycentrics (H, 3) float64)`` of the rays that hit a receiver's front
    face (``gathers``: of those rays only). Back faces and occluder-only geometry give nothing:
    they block light and pass none on (:mod:`.transport`)."""
    hits = (prim >= 0) & (prim < inputs.tris.shape[0])
    rays = np.flatnonzero(hits if gathers is None else hits & gathers)
    p = prim[rays]
    front = np.einsum("ij,ij->i", inputs.face_normals[p], dirs[rays]) < 0
    rays, p = rays[front], p[front]
    bu, bv = u[rays].astype(np.float64), v[rays].astype(np.float64)
    return rays, p, np.stack([1.0 - bu - bv, bu, bv], axis=1)


def record_hits(setup: TraceSetup, vid, owner, dirs, prim, u, v, weight):
    """Coalesced bounce-operator entries of one work item: each front-facing receiver hit spreads
    ``weight`` over the hit triangle's corners by its barycentrics (:func:`receiver_hits`).
    ``owner``: the index in ``vid`` of each ray's vertex, or None for ``ray // samples`` (the QMC
    layout)."""
    inp = setup.inputs
    gathers = None
    if owner is None and setup.stride > 1:
        gathers = (np.arange(prim.size) % setup.samples) % setup.stride == 0
    rows, p, bary = receiver_hits(inp, prim, u, v, dirs, gathers)
    bary *= weight if np.isscalar(weight) else weight[rows][:, None]
    ray_vertex = rows // setup.samples if owner is None else owner[rows]
    return coalesce(inp.V, np.repeat(vid[ray_vertex], 3), inp.tris[p].reshape(-1), bary.reshape(-1))


def trace_rays(setup: TraceSetup, vid, owner, dirs, weight):
    """One work item's rays (:meth:`TraceSetup.ray_rows` of ``vid``, ``owner``): ``(blocked (N,)
    bool, coalesced bounce hits or None)`` — occlusion only, or the closest hits when a bounce
    operator records them (see :func:`record_hits`; a ray a contact blocks records nothing)."""
    rows = setup.ray_rows(vid, owner)
    if setup.bounce is None:
        return setup.inputs.occluded(rows, dirs), None
    prim, u, v, _, touching = setup.inputs.intersect(rows, dirs)
    return (prim >= 0) | touching, record_hits(setup, vid, owner, dirs, prim, u, v, weight)


def scale_rows(hits, V: int, vid, factor):
    """Coalesced bounce entries ``(keys, sums)`` with the row of ``vid[i]`` scaled by ``factor[i]``."""
    keys, sums = hits
    return keys, sums * factor[np.searchsorted(vid, keys // V)]
