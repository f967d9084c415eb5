"""UV seams of texel bakes: where one surface edge appears twice in the UV map, and a texel
image made to read the same from both sides.

A seam edge is a mesh edge shared by two triangles whose UVs differ at its ends and whose
corner normals agree there (a hard edge is not a seam: its sides differ on purpose). Points
along it (:data:`DENSITY` per texel of its length) are read bilinearly from both sides.

Stitching (:func:`stitch`), after Sylvan's least-squares seam erasure: find the image ``x``
closest to the baked ``x₀`` whose bilinear reads agree at every seam point,

    minimise  w² Σ_s (a_s · x − b_s · x)²  +  Σ_j λ_j (x_j − x₀_j)²,

with ``λ = 1`` for texels baked from the surface and :data:`FREE` for gutter/filled texels
(they exist to be read across edges), solved per channel by conjugate gradients on
``(w² AᵀA + Λ) x = Λ x₀`` over the texels the seams touch (the others keep their values).
"""

from __future__ import annotations

import numpy as np

DENSITY = 3.0  # seam points per texel of edge length (in the longer of the two sides)
WEIGHT = 30.0  # w: how much more a seam mismatch costs than changing a baked texel
FREE = 1e-3  # λ of gutter and filled texels
NORMAL_MATCH = 0.999  # corner normals closer than this (cosine) make one smooth surface


def find(tris, tri_uv, corner_normals, H: int, W: int):
    """Seam points seen from each side: ``(uv_one (S, 2), uv_two (S, 2))`` float64.

    ``tris`` (T, 3) vertex indices, ``tri_uv`` (T, 3, 2), ``corner_normals`` (T, 3, 3) unit."""
    tris = np.asarray(tris, np.int64)
    uv = np.asarray(tri_uv, np.float64)
    nrm = np.asarray(corner_normals, np.float64)
    T = tris.shape[0]
    tri = np.repeat(np.arange(T), 3)
    a, b = np.tile([0, 1, 2], T), np.tile([1, 2, 0], T)
    va, vb = tris[tri, a], tris[tri, b]
    flip = va > vb  # both sides list the edge from its lower vertex to its higher
    lo, hi = np.where(flip, b, a), np.where(flip, a, b)
    key = np.minimum(va, vb) * (tris.max(initial=0) + 1) + np.maximum(va, vb)
    order = np.argsort(key, kind="stable")
    key, tri, lo, hi = key[order], tri[order], lo[order], hi[order]
    _, start, count = np.unique(key, return_index=True, return_counts=True)
    p = start[count == 2]  # manifold edges: exactly two triangles
    q = p + 1
    uv_p = np.stack([uv[tri[p], lo[p]], uv[tri[p], hi[p]]], axis=1)
    uv_q = np.stack([uv[tri[q], lo[q]], uv[tri[q], hi[q]]], axis=1)
    same_uv = np.abs(uv_p - uv_q).max(axis=(1, 2)) < 1e-7
    smooth = ((np.einsum("ij,ij->i", nrm[tri[p], lo[p]], nrm[tri[q], lo[q]]) > NORMAL_MATCH)
              & (np.einsum("ij,ij->i", nrm[tri[p], hi[p]], nrm[tri[q], hi[q]]) > NORMAL_MATCH))
    keep = ~same_uv & smooth
    uv_p, uv_q = uv_p[keep], uv_q[keep]
    size = np.array([W, H], np.float64)
    length = np.maximum(np.linalg.norm((uv_p[:, 1] - uv_p[:, 0]) * size, axis=1),
                        np.linalg.norm((uv_q[:, 1] - uv_q[:, 0]) * size, axis=1))
    count = np.maximum(2, np.ceil(length * DENSITY).astype(np.int64))
    edge = np.repeat(np.arange(count.size), count)
    t = ((np.arange(edge.size) - np.repeat(np.cumsum(count) - count, count) + 0.5) / count[edge])[:, None]
    return ((1 - t) * uv_p[edge, 0] + t * uv_p[edge, 1], (1 - t) * uv_q[edge, 0] + t * uv_q[edge, 1])


def _taps(uv, H, W):
    """Flat texel indices (S, 4) and bilinear weights (S, 4) of a clamped lookup at ``uv``."""
    x, y = uv[:, 0] * W - 0.5, uv[:, 1] * H - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = x - x0, y - y0
    cols = [np.clip(x0 + d, 0, W - 1).astype(np.int64) for d in (0, 1)]
    rows = [np.clip(y0 + d, 0, H - 1).astype(np.int64) for d in (0, 1)]
    idx = np.stack([rows[0] * W + cols[0], rows[0] * W + cols[1], rows[1] * W + cols[0], rows[1] * W + cols[1]], 1)
    w = np.stack([(1 - fx) * (1 - fy), fx * (1 - fy), (1 - fx) * fy, fx * fy], axis=1)
    return idx, w


def stitch(image, baked, uv_one, uv_two, iterations: int = 400):
    """``image`` (H, W, F) with its seams erased (module doc); ``baked`` (H, W) bool: texels baked
    from the surface (the others are free to change)."""
    img = np.asarray(image, np.float64)
    H, W, F = img.shape
    if len(uv_one) == 0:
        return img.copy()
    i1, w1 = _taps(np.asarray(uv_one, np.float64), H, W)
    i2, w2 = _taps(np.asarray(uv_two, np.float64), H, W)
    cols = np.concatenate([i1, i2], axis=1)  # (S, 8): the seam residual a·x − b·x
    vals = np.concatenate([w1, -w2], axis=1) * WEIGHT
    touched, local = np.unique(cols, return_inverse=True)
    local = local.reshape(cols.shape)
    x0 = img.reshape(-1, F)[touched]
    lam = np.where(np.asarray(baked, bool).reshape(-1)[touched], 1.0, FREE)[:, None]

    def apply(x):  # (w² AᵀA + Λ) x
        r = np.einsum("sk,skf->sf", vals, x[local])
        out = lam * x
        for f in range(F):
            out[:, f] += np.bincount(local.ravel(), (vals * r[:, f:f + 1]).ravel(), minlength=touched.size)
        return out

    x = x0.copy()
    rhs = lam * x0
    res = rhs - apply(x)
    direction = res.copy()
    rs = np.einsum("nf,nf->f", res, res)
    stop = 1e-24 * np.maximum(np.einsum("nf,nf->f", rhs, rhs), 1e-300)
    for _ in range(iterations):
        if np.all(rs <= stop):
            break
        ad = apply(direction)
        alpha = rs / np.maximum(np.einsum("nf,nf->f", direction, ad), 1e-300)
        x += alpha * direction
        res -= alpha * ad
        rs_new = np.einsum("nf,nf->f", res, res)
        direction = res + (rs_new / np.maximum(rs, 1e-300)) * direction
        rs = rs_new
    out = img.reshape(-1, F).copy()
    out[touched] = x
    return out.reshape(H, W, F)
