"""Spatial reuse's geometry (issue 38): which rows of a mesh to trace, how to predict the rest.

Neighbouring vertices of a fine mesh have nearly the same transport. The rows of a bake on one
mesh graph (the edges of the receivers' triangles) form a :class:`Hierarchy`: a round of
**anchors** — a maximal independent set of the graph, by hashed priorities (deterministic, a
function of the mesh and the rows alone), every row on a contact or an open edge included —
and the other rows, **predicted** from the anchors within :data:`RINGS` edges; the next round
does the same on the graph of the anchors (:func:`coarsen`). Each round predicts about two
thirds of its rows.

A predicted row ``i`` reads the normal-corrected values of its anchors, ``R_j = T_j − U(n_j)``
with ``U`` the unshadowed (analytic) transport — an open vertex is exact whatever its normal,
only the occluded part is interpolated — through a weighted least-squares plane in its tangent
plane (weights ``1/d²``): ``P_i = U(n_i) + Σ_j c_ij R_j``, exact for values linear across the
surface (:class:`Stencil`). How far the values bend is the fit's **leave-one-out misfit**: the
RMS of each anchor's distance from the plane through the others, standardised by its leverage
(:meth:`Stencil.misfit`) — of the anchors' own noise where the transport is linear, larger at a
shadow's edge. :mod:`.reuse` keeps a prediction only where it is small and a check agrees.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import sampling

RINGS = 3  # a prediction reads the anchors within this many edges …
COARSE_RINGS = 2  # … of the coarser rounds' graphs this many (their edges span two or three of the mesh's)
MIN_ANCHORS = 6  # a plane (3 unknowns) through fewer anchors cannot tell a bend from noise
WORST_OVER_RMS = 2.0  # the misfit: the RMS of the residuals, or their largest over this if larger
MIN_FREEDOM = 0.05  # an anchor the others' fit predicts with less than this share of its own weight: unpredictable
MAX_GAP = np.radians(120.0)  # the widest gap between a row's anchors (seen from it) a fit may bridge
MAX_CONDITION = 1e3  # a plane fit worse conditioned than this (anchors on one side, in a line): traced


def edge_graph(tris: np.ndarray, V: int):
    """The mesh's vertex graph as CSR ``(indptr (V+1,), indices)``: each edge both ways, once."""
    tris = np.asarray(tris, np.int64).reshape(-1, 3)
    a = np.concatenate([tris[:, 0], tris[:, 1], tris[:, 2]])
    b = np.concatenate([tris[:, 1], tris[:, 2], tris[:, 0]])
    key = np.sort(np.concatenate([a * V + b, b * V + a]))
    key = key[np.r_[True, key[1:] != key[:-1]] & (key // V != key % V)] if key.size else key
    indptr = np.searchsorted(key // V, np.arange(V + 1))
    return indptr, key % V


def _row_max(indptr, values, default):
    """Per row the maximum of ``values`` (one per CSR entry); ``default`` for empty rows."""
    out = np.full(indptr.size - 1, default, values.dtype)
    full = np.flatnonzero(np.diff(indptr) > 0)
    if full.size:
        out[full] = np.maximum.reduceat(values, indptr[full])
    return out


def _neighbour_mask(graph, mask) -> np.ndarray:
    """Bool (V,): rows with a graph neighbour in ``mask``."""
    indptr, indices = graph
    owner = np.repeat(np.arange(indptr.size - 1), np.diff(indptr))
    out = np.zeros(indptr.size - 1, bool)
    out[indices[mask[owner]]] = True
    return out


def anchors(graph, rows, forced=None) -> np.ndarray:
    """Bool (V,): ``forced`` rows (bool (V,)) and a maximal independent set of the other ``rows``
    away from them (Luby's rounds with hashed priorities: deterministic, independent of the order
    of ``rows``)."""
    indptr, indices = graph
    V = indptr.size - 1
    priority = sampling.hash_uniform(np.arange(V, dtype=np.uint64), 0x5EED) + 1.0
    open_ = np.zeros(V, bool)
    open_[np.asarray(rows, np.int64)] = True
    chosen = open_ & (np.zeros(V, bool) if forced is None else forced)
    open_ &= ~(chosen | _neighbour_mask(graph, chosen))
    while open_.any():
        rival = _row_max(indptr, np.where(open_[indices], priority[indices], 0.0), 0.0)
        pick = open_ & (priority > rival)
        chosen |= pick
        open_ &= ~(pick | _neighbour_mask(graph, pick))
    return chosen


@dataclass(frozen=True)
class Stencil:
    """The anchors each predicted row reads: ``(row, anchor)`` entries, rows sorted, with the
    plane fit's terms."""

    rows: np.ndarray  # (P,) predicted rows
    row: np.ndarray  # (E,) index into ``rows`` of each entry
    anchor: np.ndarray  # (E,) anchor row
    design: np.ndarray  # (E, 3) the anchor's row of the local plane fit: (1, u, v)
    hat: np.ndarray  # (E, 3) the anchor's column of the fit's (value, gradient) operator

    @property
    def weight(self) -> np.ndarray:
        """(E,) each anchor's weight in the fit's value at its row (summing to 1 per row)."""
        return self.hat[:, 0]

    def restricted(self, keep: np.ndarray) -> Stencil:
        """The stencil of the predicted rows where ``keep`` (bool (V,)) holds."""
        mine = keep[self.rows]
        entry = mine[self.row]
        index = np.cumsum(mine) - 1
        return Stencil(self.rows[mine], index[self.row[entry]], self.anchor[entry], self.design[entry],
                       self.hat[entry])

    def _sum(self, entries: np.ndarray) -> np.ndarray:
        """(P, …): ``entries`` (E, …) summed per predicted row (entries are sorted by row)."""
        out = np.zeros((self.rows.size, int(np.prod(entries.shape[1:]))))
        if self.row.size:
            starts = np.flatnonzero(np.r_[True, self.row[1:] != self.row[:-1]])
            out[self.row[starts]] = np.add.reduceat(entries.reshape(entries.shape[0], -1), starts, axis=0)
        return out.reshape((self.rows.size,) + entries.shape[1:])

    def mean(self, values: np.ndarray) -> np.ndarray:
        """(P, …) the weighted mean of ``values[anchor]`` per predicted row."""
        return self._sum(values[self.anchor] * self.weight.reshape((-1,) + (1,) * (values.ndim - 1)))

    def misfit(self, values: np.ndarray) -> np.ndarray:
        """(P,) the RMS over each row's anchors of the standardised leave-one-out residuals
        ``‖values[anchor] − plane without it‖ · √(1 − h)`` (``h`` the anchor's leverage): of the
        size of the anchors' noise where the values are linear, larger where they bend (curvature,
        an edge) — or the largest of them over :data:`WORST_OVER_RMS` where that is more; ``inf``
        where an anchor cannot be predicted from the others (:data:`MIN_FREEDOM`)."""
        flat = values.reshape(values.shape[0], -1)[self.anchor]  # (E, C)
        coef = self._sum(self.hat[:, :, None] * flat[:, None, :])
        fitted = np.einsum("ej,ejc->ec", self.design, coef[self.row])
        free = 1.0 - np.einsum("ej,ej->e", self.design, self.hat)
        dev2 = np.sum((flat - fitted) ** 2, axis=1) / np.maximum(free, 1e-12)
        dev2[free < MIN_FREEDOM] = np.inf
        count = np.bincount(self.row, minlength=self.rows.size)
        rms = np.sqrt(np.bincount(self.row, dev2, minlength=self.rows.size) / np.maximum(count, 1))
        worst = np.zeros(self.rows.size)
        np.maximum.at(worst, self.row, dev2)
        return np.maximum(rms, np.sqrt(worst) / WORST_OVER_RMS)


def _ring(graph, rows):
    """CSR-style ``(owner, neighbour)`` pairs: every graph neighbour of each of ``rows``."""
    indptr, indices = graph
    counts = indptr[rows + 1] - indptr[rows]
    owner = np.repeat(np.arange(rows.size), counts)
    start = np.repeat(indptr[rows] - np.cumsum(counts) + counts, counts)
    return owner, indices[start + np.arange(owner.size)]


def boundary_rows(tris, V: int) -> np.ndarray:
    """Bool (V,): rows on an open edge of the mesh (an edge of one triangle): a fit there
    extrapolates."""
    tris = np.asarray(tris, np.int64).reshape(-1, 3)
    e = np.sort(np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]]), axis=1)
    key, count = np.unique(e[:, 0] * np.int64(V) + e[:, 1], return_counts=True)
    out = np.zeros(V, bool)
    out[key[count == 1] // V] = True
    out[key[count == 1] % V] = True
    return out


def _unique_pairs(owner, near, V: int):
    """``(owner, near)`` pairs, each once, sorted by owner (a sort: faster here than ``np.unique``)."""
    key = np.sort(owner * np.int64(V) + near)
    if key.size:
        key = key[np.r_[True, key[1:] != key[:-1]]]
    return key // V, key % V


def _candidates(graph, is_anchor, rows, rings: int):
    """``(owner, anchor)``: the anchors within ``rings`` rings of each of ``rows`` (an index into
    ``rows``), each pair once, by owner. Grown from whichever side has fewer seeds — the anchors
    (a third of a round's rows) or the rows (a sample) —: distance is symmetric."""
    V = graph[0].size - 1
    anchor_rows = np.flatnonzero(is_anchor)
    from_rows = rows.size < anchor_rows.size
    origin = rows if from_rows else anchor_rows
    source, near = np.arange(origin.size), origin
    for _ in range(rings):
        o, n = _ring(graph, near)
        source, near = _unique_pairs(np.concatenate([source, source[o]]), np.concatenate([near, n]), V)
    if from_rows:
        keep = is_anchor[near]
        return source[keep], near[keep]
    slot = np.full(V, -1)
    slot[rows] = np.arange(rows.size)
    hit = slot[near] >= 0
    return _unique_pairs(slot[near[hit]], origin[source[hit]], V)


def _surrounded(owner, uv, count: int) -> np.ndarray:
    """Bool per row: its anchors lie all round it — no gap wider than :data:`MAX_GAP` between their
    directions in its tangent plane (else its plane fit extrapolates: beside a contact, a border) —
    and are at least :data:`MIN_ANCHORS` (fewer leave the leave-one-out test blind to a bend)."""
    if owner.size == 0:
        return np.zeros(count, bool)
    angle = np.arctan2(uv[:, 1], uv[:, 0])
    order = np.lexsort((angle, owner))
    o, a = owner[order], angle[order]
    first = np.r_[True, o[1:] != o[:-1]]
    last = np.r_[o[1:] != o[:-1], True]
    gap = np.empty_like(a)
    gap[:-1] = a[1:] - a[:-1]
    gap[last] = a[first] + 2 * np.pi - a[last]  # the wrap-around gap of each row
    widest = np.zeros(count)
    np.maximum.at(widest, o, gap)
    return (widest < MAX_GAP) & (np.bincount(owner, minlength=count) >= MIN_ANCHORS)


def stencil(graph, verts, normals, is_anchor, rows, rings: int = RINGS) -> Stencil:
    """The prediction stencil of the non-anchor ``rows`` (module doc): a weighted least-squares
    plane through the anchors within ``rings`` edges, in each row's tangent plane, weights
    ``1/d²``; its value at the row is a linear combination of the anchors (exact for linear
    functions). Rows whose anchors do not surround them (:func:`_surrounded`) or whose fit is
    ill-conditioned are dropped: ``Stencil.rows`` lists the predicted ones."""
    rows = np.asarray(rows, np.int64)
    owner, near = _candidates(graph, is_anchor, rows, rings)
    counts = np.bincount(owner, minlength=rows.size)
    frames = sampling.orthonormal_frames(normals[rows])
    d = verts[near] - verts[rows[owner]]
    uv = np.einsum("ei,eij->ej", d, frames[owner][:, :, :2])
    scale = np.sqrt(np.bincount(owner, np.sum(uv * uv, 1), minlength=rows.size) / np.maximum(counts, 1))
    uv /= np.maximum(scale[owner], 1e-30)[:, None]
    design = np.column_stack([np.ones(owner.size), uv])  # (E, 3): the plane's (1, u, v)
    w = 1.0 / np.maximum(np.sum(uv * uv, 1), 1e-12)
    normal = np.empty((rows.size, 3, 3))
    for i in range(3):
        for j in range(i, 3):
            normal[:, i, j] = normal[:, j, i] = np.bincount(owner, w * design[:, i] * design[:, j], rows.size)
    eig = np.linalg.eigvalsh(normal)  # ascending
    conditioned = (eig[:, -1] < MAX_CONDITION * np.maximum(eig[:, 0], 1e-300)) & _surrounded(owner, uv, rows.size)
    inverse = np.zeros_like(normal)
    inverse[conditioned] = np.linalg.inv(normal[conditioned])
    hat = np.einsum("eij,ej->ei", inverse[owner], design) * w[:, None]  # (E, 3): its column of N⁻¹AᵀW
    ok = conditioned[owner]
    kept = np.flatnonzero(conditioned)
    index = np.full(rows.size, -1)
    index[kept] = np.arange(kept.size)
    return Stencil(rows[kept], index[owner[ok]], near[ok], design[ok], hat[ok])


def coarsen(graph, is_anchor):
    """The graph between anchors: two anchors are neighbours when at most two edges apart."""
    V = graph[0].size - 1
    rows = np.flatnonzero(is_anchor)
    owner, near = _candidates(graph, is_anchor, rows, 2)
    keep = rows[owner] != near
    return np.searchsorted(rows[owner[keep]], np.arange(V + 1)), near[keep]


@dataclass(frozen=True)
class Hierarchy:
    """Rows by level: ``levels[k]`` the stencils of the rows predicted at level ``k`` (0 finest)
    from rows of the levels above it; every other row is always traced. A function of the mesh
    and the rows alone (:func:`hierarchy`)."""

    V: int
    levels: tuple  # of Stencil, finest first

    def closure(self, rows) -> np.ndarray:
        """Bool (V,): ``rows`` and every row their predictions read, level by level."""
        need = np.zeros(self.V, bool)
        need[np.asarray(rows, np.int64)] = True
        for st in self.levels:
            need[st.anchor[need[st.rows][st.row]]] = True
        return need


@dataclass(frozen=True)
class FirstRound:
    """The first round's anchors of a set of rows (cheap: the gate of :mod:`.reuse` reads it before
    the rest of the :class:`Hierarchy` is built)."""

    graph: tuple  # the mesh's edge graph (CSR)
    is_anchor: np.ndarray  # (V,) bool
    forced: np.ndarray  # (V,) bool: anchors in every round (contacts, open edges)
    aside: np.ndarray  # (V,) bool: of them, never read by a prediction (contacts)

    @property
    def readers(self) -> np.ndarray:
        """The anchors a prediction may read."""
        return self.is_anchor & ~self.aside


def first_round(tris, V: int, rows, forced, aside) -> FirstRound:
    """``rows``' first round: a maximal independent set of the mesh's edge graph with ``forced``;
    ``aside`` (contacts, among ``forced``) are traced but never read by a prediction: their
    transport is singular (a contact's gather misses the surface it rests on, its shadow's slope
    breaks there), a plane through it would bend its neighbours' values."""
    graph = edge_graph(tris, V)
    forced, aside = np.asarray(forced, bool), np.asarray(aside, bool)
    return FirstRound(graph, anchors(graph, rows, forced), forced, aside)


def hierarchy(verts, normals, first: FirstRound, rows, depth: int) -> Hierarchy:
    """The rows' :class:`Hierarchy`: ``depth`` rounds of anchors from ``first``, each next one on
    the graph of the last round's anchors (:func:`coarsen`), the forced rows anchors in every round."""
    V = verts.shape[0]
    graph, is_anchor = first.graph, first.is_anchor
    current, levels = np.asarray(rows, np.int64), []
    for k in range(depth):
        if k:
            is_anchor = anchors(graph, current, first.forced)
        predicted = current[~is_anchor[current]]
        if predicted.size == 0:
            break
        st = stencil(graph, verts, normals, is_anchor & ~first.aside, predicted, RINGS if k == 0 else COARSE_RINGS)
        levels.append(st)
        current = np.setdiff1d(current, st.rows)  # rows no fit serves stay for the next round
        graph = coarsen(graph, is_anchor)
    return Hierarchy(V, tuple(levels))
