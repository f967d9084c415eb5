"""Is anything above a tangent plane? The planner's exact proof, in ~V log V.

Question, for each query ``q`` (a point ``p_q``, unit normal ``n_q``, margin ``ε_q`` and an
owner id): does any point ``x`` of a fixed set (with owner ids) that is not the query's own
(``owner(x) ≠ owner_q``; owner −1 never matches) reach ``(x − p_q)·n_q ≥ ε_q``? A ray leaving
``p_q + ε n_q`` into the upper hemisphere can only hit geometry above that height, so a query
with nothing above is provably unoccluded.

The set is sorted in Z-order and cut into a tree of axis-aligned boxes (leaves of
:data:`LEAF` consecutive points, :data:`BRANCH` children per node). Queries descend it level by
level, all at once: a (query, node) pair is dropped when the box's highest point over the plane,
``c·n + Σ|n_i| h_i − p·n``, is below ``ε`` (nothing inside can reach it), and a query is
settled as *reached* as soon as one node's first point (not its own) reaches ``ε`` — the
witness. Leaves still open are tested point by point. Exact; the work (pairs and points
tested, :class:`Work`) grows ~V log V on surfaces whose tangent planes touch them only nearby,
and the queries go in chunks so memory stays bounded.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

LEAF = 16
BRANCH = 8
TOP_NODES = 64  # the level the descent starts from has at most this many nodes
CHUNK = 2048  # queries per descent (bounds the frontier's memory)


@dataclass
class Work:
    pairs: int = 0  # (query, node) box tests
    points: int = 0  # (query, point) exact tests at the leaves

    @property
    def total(self) -> int:
        return self.pairs + self.points


def _morton(cell: np.ndarray) -> np.ndarray:
    """Interleave the bits of three 10-bit cell coordinates (N, 3) → Z-order keys (N,)."""
    key = np.zeros(cell.shape[0], np.int64)
    for bit in range(10):
        for axis in range(3):
            key |= ((cell[:, axis] >> bit) & 1) << (3 * bit + axis)
    return key


@dataclass
class Tree:
    points: np.ndarray  # (P, 3) float64, Z-ordered
    owner: np.ndarray  # (P,) int64 owner ids of the sorted points
    levels: list  # per level, leaves first: (starts (N,), centres (N, 3), halves (N, 3), owner (N,))

    @classmethod
    def build(cls, points, owner=None) -> Tree:
        x = np.asarray(points, np.float64).reshape(-1, 3)
        own = np.full(x.shape[0], -1, np.int64) if owner is None else np.asarray(owner, np.int64)
        lo, hi = x.min(axis=0), x.max(axis=0)
        cell = np.minimum(((x - lo) / np.maximum(hi - lo, 1e-300) * 1024).astype(np.int64), 1023)
        order = np.argsort(_morton(cell), kind="stable")  # consecutive points are close
        x, own = x[order], own[order]
        starts = np.arange(0, x.shape[0], LEAF)
        mins, maxs = np.minimum.reduceat(x, starts), np.maximum.reduceat(x, starts)
        omin, omax = np.minimum.reduceat(own, starts), np.maximum.reduceat(own, starts)
        levels = []
        while True:
            pure = np.where(omin == omax, omin, -2)  # −2: mixed owners (never skipped as own)
            levels.append((starts, 0.5 * (mins + maxs), 0.5 * (maxs - mins), pure))
            if starts.size <= TOP_NODES:
                return cls(x, own, levels)
            group = np.arange(0, starts.size, BRANCH)
            starts = starts[group]
            mins, maxs = np.minimum.reduceat(mins, group), np.maximum.reduceat(maxs, group)
            omin, omax = np.minimum.reduceat(omin, group), np.maximum.reduceat(omax, group)


def _children(level_below, node):
    """Child indices in the level below of each ``node`` (repeated per child) and the parent row."""
    first = node * BRANCH
    count = np.minimum(BRANCH, level_below[0].size - first)
    parent = np.repeat(np.arange(node.size), count)
    offset = np.arange(parent.size) - np.repeat(np.cumsum(count) - count, count)
    return first[parent] + offset, parent


def _descend(tree: Tree, p, n, eps, q_owner, work: Work) -> np.ndarray:
    """One chunk of queries → witness owner per query (int64; −3: nothing reaches ε)."""
    Q = p.shape[0]
    base = np.einsum("ij,ij->i", p, n)
    reached = np.full(Q, -3, np.int64)
    top = len(tree.levels) - 1
    q = np.repeat(np.arange(Q), tree.levels[top][0].size)
    node = np.tile(np.arange(tree.levels[top][0].size), Q)
    for depth in range(top, -1, -1):
        starts, centres, halves, pure = tree.levels[depth]
        work.pairs += q.size
        nq = n[q]
        bound = np.einsum("ij,ij->i", centres[node], nq) + np.einsum("ij,ij->i", halves[node], np.abs(nq))
        keep = (bound - base[q] >= eps[q]) & (pure[node] != q_owner[q])
        rep = starts[node]
        rep_h = np.einsum("ij,ij->i", tree.points[rep], nq) - base[q]
        hit = keep & (rep_h >= eps[q]) & (tree.owner[rep] != q_owner[q])
        reached[q[hit]] = tree.owner[rep[hit]]
        keep &= reached[q] == -3
        q, node = q[keep], node[keep]
        if depth:
            node, parent = _children(tree.levels[depth - 1], node)
            q = q[parent]
    return _leaves(tree, p, n, eps, q_owner, base, q, node, reached, work)


def _leaves(tree, p, n, eps, q_owner, base, q, node, reached, work) -> np.ndarray:
    """The exact point tests of the leaves still open."""
    P = tree.points.shape[0]
    idx = tree.levels[0][0][node][:, None] + np.arange(LEAF)[None, :]
    inside = idx < P
    idx = np.minimum(idx, P - 1)
    work.points += int(inside.sum())
    h = np.einsum("pgj,pj->pg", tree.points[idx], n[q]) - base[q][:, None]
    hit = inside & (h >= eps[q][:, None]) & (tree.owner[idx] != q_owner[q][:, None])
    rows = hit.any(axis=1)
    reached[q[rows]] = tree.owner[idx[rows, hit[rows].argmax(axis=1)]]
    return reached


def witnesses(tree: Tree, points, normals, eps, owner=-1, work: Work | None = None) -> np.ndarray:
    """Per query, the owner of a point of ``tree`` (not the query's own) that reaches ``eps``
    above the query's tangent plane, −1 for a point without owner, −3 when none does (proven).
    ``owner``: the queries' owner id(s) (−1: none, every point counts)."""
    points = np.asarray(points, np.float64).reshape(-1, 3)
    normals = np.asarray(normals, np.float64).reshape(-1, 3)
    eps = np.broadcast_to(np.asarray(eps, np.float64), points.shape[:1])
    q_owner = np.broadcast_to(np.asarray(owner, np.int64), points.shape[:1])
    q_owner = np.where(q_owner < 0, -3, q_owner)  # no owner: equal to no point's (−1) or node's (−2)
    work = Work() if work is None else work
    out = np.full(points.shape[0], -3, np.int64)
    for a in range(0, points.shape[0], CHUNK):
        s = slice(a, a + CHUNK)
        out[s] = _descend(tree, points[s], normals[s], eps[s], q_owner[s], work)
    return out


def reaches(tree: Tree, points, normals, eps, owner=-1, work: Work | None = None) -> np.ndarray:
    """Bool per query: something reaches ``eps`` above its tangent plane (see :func:`witnesses`)."""
    return witnesses(tree, points, normals, eps, owner, work) != -3


def closed_convex(verts, tris, flat: float = 2e-6) -> bool:
    """Is the mesh the boundary of a convex body? Then every vertex normal (a weighted mean of
    its faces' normals, so inside their normal cone) spans a supporting plane, and nothing of
    the mesh is above any vertex's tangent plane. O(T log T), exact up to ``flat``: a fold of
    less than that fraction of the mesh size counts as flat (Blender's float32 coordinates
    leave the planar quads of its UV sphere 3e-7 of its size out of plane; the rays' smallest
    offset is 5e-5 of an edge).

    Test (a closed, connected surface that is locally convex everywhere bounds a convex body —
    Hadamard, van Heijenoort): every edge shared by exactly two faces in opposite directions;
    at every edge the opposite face's far vertex on or below the face's plane; at every vertex
    the face angles summing to at most 2π (a star wrapped twice is not convex); one component.
    """
    v = np.asarray(verts, np.float64)
    t = np.asarray(tris, np.int64).reshape(-1, 3)
    if t.shape[0] < 4:
        return False
    a, b = t.reshape(-1), t[:, [1, 2, 0]].reshape(-1)  # directed edge a→b of face e // 3
    key = np.minimum(a, b) * v.shape[0] + np.maximum(a, b)
    order = np.argsort(key, kind="stable")
    k = key[order]
    if k.size % 2 or not (np.all(k[0::2] == k[1::2]) and np.all(k[1:-1:2] != k[2::2])):
        return False  # an edge with one face, or three or more: not a closed manifold
    e1, e2 = order[0::2], order[1::2]
    if not np.all(a[e1] == b[e2]):
        return False  # two faces on one edge in the same direction: inconsistent winding
    normal = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
    size = float(np.ptp(v, axis=0).max()) or 1.0
    far = t[e2 // 3, (e2 % 3 + 2) % 3]  # the vertex of face e2 opposite the shared edge
    lengths = np.linalg.norm(normal[e1 // 3], axis=1)
    heights = np.einsum("ij,ij->i", v[far] - v[a[e1]], normal[e1 // 3]) / np.maximum(lengths, 1e-300)
    if np.any(heights > flat * size):
        return False  # a concave edge
    return _angle_sums_ok(v, t) and _connected(v.shape[0], a, b, np.unique(t))


def _angle_sums_ok(v, t) -> bool:
    sums = np.zeros(v.shape[0])
    for i in range(3):
        p, q, r = v[t[:, i]], v[t[:, (i + 1) % 3]], v[t[:, (i + 2) % 3]]
        u, w = q - p, r - p
        angle = np.arctan2(np.linalg.norm(np.cross(u, w), axis=1), np.einsum("ij,ij->i", u, w))
        np.add.at(sums, t[:, i], angle)
    return bool(np.all(sums <= 2 * np.pi * (1 + 1e-9)))


def _connected(n: int, a, b, used) -> bool:
    """One component over the edges (label propagation with pointer jumping)."""
    label = np.arange(n)
    while True:
        low = np.minimum(label[a], label[b])
        new = label.copy()
        np.minimum.at(new, label[a], low)
        np.minimum.at(new, label[b], low)
        new = new[new]
        if np.array_equal(new, label):
            return np.unique(label[used]).size == 1
        label = new
