"""Bounce nodes: refine coarse triangles so the light a surface passes on is sampled finely enough.

A surface's bounced light is interpolated between its nodes. A 4-vertex floor would carry one
value per corner, missing the contact shadow under an object standing on it; so triangles whose
longest edge exceeds a target length are cut into ``n²`` sub-triangles (``n`` = ⌈edge / target⌉,
the same ``n`` over the whole triangle). The original vertices stay the first rows, in order
(their transport is what gets stored); new nodes follow, with normals and albedo interpolated
barycentrically from the triangle's corners. Adjacent triangles do not share their new edge
nodes: the surface is unchanged (the sub-triangles tile each triangle exactly), only sampled
more densely.

Spacing grows with the distance from the receivers (:func:`spacing`): what the receivers change
in a surface's light (their shadow on it, their own bounce) varies over lengths about as long as
the distance to them — the rule irradiance caching uses (Ward's spacing ∝ distance) — so a large
floor is fine under the object standing on it and coarse far away.
"""

from __future__ import annotations

import math

import numpy as np

TEXEL_FACTOR = 2.0  # bounce-node spacing near a texel receiver, in texels


def target_edge(edge_lengths: np.ndarray, factor: float = 2.0) -> float:
    """The bounce-node spacing: ``factor`` × the median edge of the receivers (their own detail)."""
    lengths = np.asarray(edge_lengths, np.float64)
    lengths = lengths[lengths > 0]
    return float(factor * np.median(lengths)) if lengths.size else math.inf


def edge_lengths(verts: np.ndarray, tris: np.ndarray) -> np.ndarray:
    p = np.asarray(verts, np.float64)[np.asarray(tris, np.int64)]
    return np.linalg.norm(p - np.roll(p, -1, axis=1), axis=2)  # (T, 3): edges 01, 12, 20


def spacing(verts, tris, target: float, near=None) -> np.ndarray:
    """Per triangle, the node spacing: ``target`` within the receivers' box ``near = (lo, hi)``
    and ``target · d / r`` at a distance ``d`` beyond its half-diagonal ``r`` (no ``near``: the
    same ``target`` everywhere)."""
    T = len(tris)
    if near is None or T == 0:
        return np.full(T, target)
    lo, hi = (np.asarray(b, np.float64) for b in near)
    centre = np.asarray(verts, np.float64)[np.asarray(tris, np.int64)].mean(axis=1)
    distance = np.linalg.norm(centre - np.clip(centre, lo, hi), axis=1)
    radius = max(0.5 * float(np.linalg.norm(hi - lo)), 1e-12)
    return target * np.maximum(1.0, distance / radius)


def subdivisions(verts, tris, target: float, budget: int, near=None) -> np.ndarray:
    """Per triangle, ``n`` ≥ 1 so its edges are ≤ its :func:`spacing` — scaled up together until
    the new nodes fit ``budget``."""
    longest = edge_lengths(verts, tris).max(axis=1) if len(tris) else np.zeros(0)
    if not math.isfinite(target) or target <= 0:
        return np.ones(len(tris), np.int64)
    target = spacing(verts, tris, target, near)
    scale = 1.0
    while True:
        n = np.maximum(1, np.ceil(longest / (target * scale))).astype(np.int64)
        if new_nodes(n) <= budget or n.max() == 1:
            return n
        scale *= math.sqrt(new_nodes(n) / max(budget, 1)) * 1.05


def new_nodes(n: np.ndarray) -> int:
    """Nodes that cutting triangles ``n`` times each adds (a triangle's lattice less its corners)."""
    return int(((n + 1) * (n + 2) // 2 - 3).sum())


def _lattice(n: int):
    """Barycentric nodes (M, 3) of an n-subdivided triangle (corners first) and its n² triangles."""
    ij = [(i, j) for i in range(n + 1) for j in range(n + 1 - i)]
    corners = [(0, 0), (n, 0), (0, n)]
    order = corners + [p for p in ij if p not in corners]
    index = {p: k for k, p in enumerate(order)}
    bary = np.array([[(n - i - j) / n, i / n, j / n] for i, j in order])
    tris = []
    for i in range(n):
        for j in range(n - i):
            tris.append((index[(i, j)], index[(i + 1, j)], index[(i, j + 1)]))
            if i + j < n - 1:
                tris.append((index[(i + 1, j)], index[(i + 1, j + 1)], index[(i, j + 1)]))
    return bary, np.array(tris, np.int64)


def refine(verts, tris, normals, albedo, n_per_triangle):
    """``(verts, tris, normals, albedo)`` with each triangle cut ``n`` times; rows ``0 … V−1``
    are the original vertices, unchanged. ``albedo`` may be None."""
    verts = np.asarray(verts, np.float64)
    tris = np.asarray(tris, np.int64)
    out_v, out_n, out_a, out_t = [verts], [np.asarray(normals, np.float64)], [], []
    if albedo is not None:
        out_a.append(np.asarray(albedo, np.float64))
    count = verts.shape[0]
    lattices = {}
    for n in np.unique(n_per_triangle):
        sel = np.flatnonzero(n_per_triangle == n)
        if n == 1:
            out_t.append(tris[sel])
            continue
        bary, sub = lattices.setdefault(int(n), _lattice(int(n)))
        inner = bary[3:]  # (m, 3): the lattice nodes that are not corners
        corner_ids = tris[sel]  # (S, 3)
        m = inner.shape[0]
        for values, out in ((verts, out_v), (normals, out_n)) + (((albedo, out_a),) if albedo is not None else ()):
            out.append(np.einsum("mc,scd->smd", inner, np.asarray(values, np.float64)[corner_ids]).reshape(-1, 3))
        new_ids = count + np.arange(sel.size * m).reshape(sel.size, m)
        ids = np.concatenate([corner_ids, new_ids], axis=1)  # lattice index → node
        out_t.append(np.take_along_axis(ids, np.broadcast_to(sub.reshape(1, -1), (sel.size, sub.size)),
                                        axis=1).reshape(-1, 3))
        count += sel.size * m
    normals_out = np.concatenate(out_n)
    length = np.linalg.norm(normals_out, axis=1, keepdims=True)
    normals_out = np.divide(normals_out, length, out=np.zeros_like(normals_out), where=length > 0)
    return (np.concatenate(out_v), np.concatenate(out_t) if out_t else np.zeros((0, 3), np.int64),
            normals_out, np.concatenate(out_a) if albedo is not None else None)
