"""Contacts: surfaces of other objects that pass through a bake point, decided exactly.

An object resting on a floor, a wall standing on a grid line, two boxes side by side: a bake
point then lies *on* another surface, where float32 ray tracing cannot tell which side of it a
ray starts on. So no ray decides hits that close (:mod:`.raytrace` starts every ray just past
the float32 rounding of its point); this module decides them, in float64, with one rule:

    A point on a surface is on its front side (the side its normal, by winding, points to). A
    ray from the point is blocked by the surface when it crosses to the back side inside the
    face: ``d · n_c < 0`` and the point a little along ``d``, projected onto the face, lies in it.

A sphere resting on a floor: the floor passes through its lowest point and every ray down
crosses it (blocked, as Cycles renders it). A floor vertex on the foot of a wall: rays toward
the wall enter it, rays away from it leave freely — the value on the outside of the wall.
Touching faces of two boxes block each other. A decal on a wall, facing the same way, is not
blocked by it. Only *other* objects' triangles are contacts (an object's own triangles through
its point are its own surface; the rays handle its own geometry).

:func:`find` lists, per bake point, the triangles of other parts within its radius (a uniform
grid over the points; large triangles are tested against every point directly);
:meth:`Contacts.blocks` applies the rule to a batch of rays.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

GRID_POINTS = 8  # bake points per grid cell, on average
LEAD = 4.0  # the point a little along the ray, in contact radii (well past the float64 rounding)
FRONT = 0.5  # how far in front of a contact surface a ray leaving it starts, in contact radii


@dataclass
class Contacts:
    """Per bake row, up to ``kmax`` contact triangles (padded with NaN normals)."""

    has: np.ndarray  # (V,) bool: the row has a contact
    slot: np.ndarray  # (V,) int: its index into the per-contact-row arrays (−1: none)
    points: np.ndarray  # (C, 3) float64 the contact rows' points
    radius: np.ndarray  # (C,)
    normal: np.ndarray  # (C, k, 3) unit normals of its contact triangles (NaN: no triangle)
    corners: np.ndarray  # (C, k, 3, 3) their corners

    @property
    def count(self) -> int:
        return int(self.points.shape[0])

    def resolve(self, rows: np.ndarray, dirs: np.ndarray, starts: np.ndarray | None = None) -> np.ndarray:
        """Bool per ray: a contact triangle of its row blocks it (the module's rule). ``starts``
        (the rays' start points, float32, changed in place): each ray that leaves a contact
        surface through its front starts ``FRONT·radius`` in front of it, so the tracer never
        meets that surface again — a ray grazing it would start on it after float32 rounding."""
        out = np.zeros(rows.shape[0], bool)
        if not self.count:
            return out
        at = np.flatnonzero(self.has[rows])
        if at.size == 0:
            return out
        s = self.slot[rows[at]]
        d = np.asarray(dirs[at], np.float64)
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        q = self.points[s] + (LEAD * self.radius[s])[:, None] * d  # a little along each ray
        blocked = np.zeros(at.size, bool)
        shift = np.zeros((at.size, 3))
        for j in range(self.normal.shape[1]):
            n = self.normal[s, j]
            along = np.einsum("ij,ij->i", d, n)  # NaN (no triangle) compares False both ways
            crosses = along < 0
            if crosses.any():
                c = np.flatnonzero(crosses)
                blocked[c] |= _inside(q[c], self.corners[s[c], j], n[c])
            leaves = along >= 0
            shift[leaves] += FRONT * self.radius[s[leaves], None] * n[leaves]
        if starts is not None:
            starts[at] += shift.astype(np.float32)
        out[at] = blocked
        return out


def none(V: int) -> Contacts:
    return Contacts(np.zeros(V, bool), np.full(V, -1), np.zeros((0, 3)), np.zeros(0), np.zeros((0, 1, 3)),
                    np.zeros((0, 1, 3, 3)))


def _inside(q, corners, n) -> np.ndarray:
    """Does each point ``q`` (N, 3), projected along ``n`` onto its triangle's plane, lie in it?"""
    a, b, c = corners[:, 0], corners[:, 1], corners[:, 2]
    inside = np.ones(q.shape[0], bool)
    for p0, p1 in ((a, b), (b, c), (c, a)):
        inside &= np.einsum("ij,ij->i", np.cross(p1 - p0, q - p0), n) >= 0
    return inside


def _near(points, radius, corners) -> np.ndarray:
    """Bool per (point, triangle) pair: within ``radius`` of the triangle (its plane, and within
    ``radius`` of its inside in the plane — a slight over-count at the corners, which the ray
    rule decides)."""
    a, b, c = corners[:, 0], corners[:, 1], corners[:, 2]
    n = np.cross(b - a, c - a)
    length = np.linalg.norm(n, axis=1)
    ok = length > 0
    n = np.divide(n, length[:, None], out=np.zeros_like(n), where=ok[:, None])
    dist = np.einsum("ij,ij->i", points - a, n)
    near = ok & (np.abs(dist) <= radius)
    q = points - dist[:, None] * n
    for p0, p1 in ((a, b), (b, c), (c, a)):
        edge = p1 - p0
        e_len = np.linalg.norm(edge, axis=1)
        side = np.einsum("ij,ij->i", np.cross(edge, q - p0), n) / np.maximum(e_len, 1e-300)
        near &= side >= -radius
    return near


def _pairs_by_grid(points, reach, corners):
    """Candidate (point, triangle) index pairs whose boxes overlap: points hashed into a grid,
    each triangle's box (grown by ``reach``) visits its cells; triangles larger than a quarter of
    the grid are paired with every point."""
    lo = points.min(axis=0) - reach
    extent = np.maximum(points.max(axis=0) + reach - lo, 1e-300)
    cell = max(float(np.prod(extent) * GRID_POINTS / max(points.shape[0], 1)) ** (1 / 3), float(extent.max()) / 256)
    dims = np.maximum(1, np.ceil(extent / cell).astype(np.int64))
    key = lambda ijk: (ijk[..., 0] * dims[1] + ijk[..., 1]) * dims[2] + ijk[..., 2]  # noqa: E731
    p_cell = key(np.clip(((points - lo) / cell).astype(np.int64), 0, dims - 1))
    order = np.argsort(p_cell, kind="stable")
    sorted_cells = p_cell[order]
    t_lo = np.clip(((corners.min(axis=1) - reach - lo) / cell).astype(np.int64), 0, dims - 1)
    t_hi = np.clip(((corners.max(axis=1) + reach - lo) / cell).astype(np.int64), 0, dims - 1)
    span = t_hi - t_lo + 1
    visits = np.prod(span, axis=1)
    big = visits > max(64, points.shape[0] // 4)
    pairs_p = [np.repeat(np.arange(points.shape[0]), big.sum()), ]
    pairs_t = [np.tile(np.flatnonzero(big), points.shape[0])]
    small = np.flatnonzero(~big)
    if small.size:
        tri = np.repeat(small, visits[small])
        first = np.cumsum(visits[small]) - visits[small]
        local = np.arange(tri.size) - np.repeat(first, visits[small])
        sp = span[tri]
        ijk = t_lo[tri] + np.stack([local // (sp[:, 1] * sp[:, 2]), (local // sp[:, 2]) % sp[:, 1],
                                    local % sp[:, 2]], axis=1)
        cells = key(ijk)
        start = np.searchsorted(sorted_cells, cells, "left")
        count = np.searchsorted(sorted_cells, cells, "right") - start
        pairs_t.append(np.repeat(tri, count))
        offset = np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count)
        pairs_p.append(order[np.repeat(start, count) + offset])
    return np.concatenate(pairs_p), np.concatenate(pairs_t)


def find(points, radius, point_part, corners, tri_part, rows=None, kmax: int = 8) -> Contacts:
    """The contacts of the bake points: for each point (V, 3) with ``radius`` (V,) and part label
    ``point_part`` (V,), the triangles ``corners`` (T, 3, 3) of other parts (``tri_part`` (T,))
    within its radius. ``rows``: only these points can have contacts (default all). Frame: any,
    the same for points and corners (float64)."""
    points = np.asarray(points, np.float64)
    V = points.shape[0]
    radius = np.asarray(radius, np.float64)
    corners = np.asarray(corners, np.float64).reshape(-1, 3, 3)
    if V == 0 or corners.shape[0] == 0:
        return none(V)
    rows = np.arange(V) if rows is None else np.asarray(rows, np.int64)
    point_part, tri_part = np.asarray(point_part, np.int64), np.asarray(tri_part, np.int64)
    t_lo, t_hi = corners.min(axis=1), corners.max(axis=1)
    found_p, found_t = [], []
    for part in np.unique(point_part[rows]):  # a part's own triangles are never its contacts
        mine = rows[point_part[rows] == part]
        reach = float(np.max(radius[mine]))
        lo, hi = points[mine].min(axis=0) - reach, points[mine].max(axis=0) + reach
        tris = np.flatnonzero((tri_part != part) & np.all((t_hi >= lo) & (t_lo <= hi), axis=1))
        if tris.size == 0:
            continue
        p_idx, t_idx = _pairs_by_grid(points[mine], reach, corners[tris])
        p_idx, t_idx = mine[p_idx], tris[t_idx]
        keep = _near(points[p_idx], radius[p_idx], corners[t_idx])
        found_p.append(p_idx[keep])
        found_t.append(t_idx[keep])
    if not found_p:
        return none(V)
    return _pack(V, points, radius, corners, np.concatenate(found_p), np.concatenate(found_t), kmax)


def _pack(V, points, radius, corners, p_idx, t_idx, kmax) -> Contacts:
    if p_idx.size == 0:
        return none(V)
    order = np.lexsort((t_idx, p_idx))
    p_idx, t_idx = p_idx[order], t_idx[order]
    rows, first, count = np.unique(p_idx, return_index=True, return_counts=True)
    k = int(min(kmax, count.max()))
    normal = np.full((rows.size, k, 3), np.nan)
    tri_corners = np.zeros((rows.size, k, 3, 3))
    for j in range(k):
        has = count > j
        t = t_idx[first[has] + j]
        n = np.cross(corners[t, 1] - corners[t, 0], corners[t, 2] - corners[t, 0])
        normal[has, j] = n / np.linalg.norm(n, axis=1, keepdims=True)
        tri_corners[has, j] = corners[t]
    has_row = np.zeros(V, bool)
    has_row[rows] = True
    slot = np.full(V, -1)
    slot[rows] = np.arange(rows.size)
    return Contacts(has_row, slot, points[rows], radius[rows], normal, tri_corners)
