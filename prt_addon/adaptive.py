"""Boundary-adaptive visibility sampling: trace a fine direction set only where visibility changes.

The shadowed transport integrates the visibility ``V(ω)`` (0 or 1) against smooth functions
(cosine × SH). With uniform QMC the error comes almost entirely from the visibility's edges:
the hemisphere's open sky and solid walls are integrated nearly exactly by the Fibonacci set
(:mod:`.sampling`), the cells an edge crosses are not. So, per vertex and in its own frame:

1. **Pilot**: trace the cosine Fibonacci set of ``N0 = ⌈PILOT_SHARE · samples⌉`` directions.
2. **Fine set**: a cosine Fibonacci set of ``N1 = N0 · 2^j`` directions (``j`` from
   :data:`LEVELS`). Each fine direction has its ``NEIGHBOURS`` nearest pilot directions (on the
   hemisphere). Where those all agree, the fine
   direction's visibility is *inferred* from its nearest pilot ray — it lies inside a region the
   pilot saw open (or closed) all round it. Where they disagree it lies near an edge and is
   *traced*. So are the fine directions below :data:`HORIZON` (``cos θ``) wherever the pilot saw
   an edge: a curved surface's own horizon and the walls and floors seen edge-on lie there, where
   the cosine-weighted pilot is sparsest (on Suzanne over a plane 86% of the pilot's wrong
   inferences were below it, 1% of the directions).
3. **Level per vertex**: the finest ``N1`` whose traced directions fit the vertex's budget
   ``samples − N0`` (a vertex whose hemisphere is all edges keeps its pilot estimate). So
   every vertex traces at most ``samples`` rays; :attr:`~.transport.BakeResult.rays` counts
   the rays actually traced (their mean per vertex is at most ``samples``).
4. **Estimate**: the fine set's QMC estimate ``(1/N1) Σ_j V_j Y(ω_j)`` with inferred and traced
   visibilities. The inferred part is one product with the pilot (``Y`` summed over each pilot
   direction's nearest fine directions, tabulated once), the traced part a correction on the
   traced directions only.

Every vertex depends only on its own rays (its frame is turned by its own hashed angle, as
for uniform QMC), so bakes are deterministic and independent of chunking, subsets and shards.
What inference can miss — an occluder smaller than the pilot's spacing that no pilot ray
hits — makes the estimate depend on the vertex's random turn, so it shows up in the two-seed
error estimate like noise (:mod:`.estimate`); and a vertex whose pilot saw only sky takes the
open hemisphere's estimate, so a wall all round it lower than the pilot's lowest direction
(``cos θ ≈ √(0.5/N0)``: 2.0° at 410 pilot rays) goes unseen. Interreflection gathers bounce
light with the pilot rays (weight ``1/N0`` each, scaled per vertex by :func:`gather_scale` so
that the gather covers exactly the hemisphere the direct light misses): indirect light is
smooth, its gather needs fewer rays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from . import rotation, sampling, sh

PILOT_SHARE = 0.4  # of the per-vertex budget spent on the pilot (tuned: scripts/study.py)
LEVELS = (1, 2, 3, 4, 5)  # fine set = pilot × 2^j
NEIGHBOURS = 6  # pilot directions that must agree before a fine direction is inferred
MIN_SAMPLES = 512  # below, uniform QMC: its fewer rays do not pay for the bookkeeping in time (make study:
#                   Suzanne at 256 samples 0.64% in 0.23 s adaptive, 0.70% in 0.18 s uniform)
MAX_FINE = 1 << 18  # directions of the finest set …
MAX_TABLE = 1 << 22  # … and N1 × K of its SH table (32 MB float64: degree 2 up to 2^18, degree 8 up to 51k)
RAY_COST = 2.5  # time of an adaptive bake's edge ray over a uniform occlusion ray (bench_transport.py [4]: 2.6)
BLOCK = 256  # fine directions per tile of the neighbour search
HORIZON = 0.1  # fine directions below this height (cos θ), traced at every edged vertex (0.07–0.14: alike)


@dataclass(frozen=True)
class Level:
    """One fine set ``N1`` and its tables (all in the shared local frame)."""

    size: int  # N1
    dirs: np.ndarray  # (N1, 3) float32 local directions
    Y: np.ndarray  # (N1, K) float64
    nearest: np.ndarray  # (N1,) the nearest pilot direction
    groups: np.ndarray  # (G, NEIGHBOURS) distinct neighbour sets of the fine directions
    forced: np.ndarray  # (G,) bool: sets below HORIZON (their directions traced wherever the vertex has an edge)
    group_size: np.ndarray  # (G,) fine directions per neighbour set
    members: np.ndarray  # (N1,) fine directions ordered by neighbour set …
    offsets: np.ndarray  # (G + 1,) … set g holding members[offsets[g]:offsets[g + 1]]
    Y_inferred: np.ndarray  # (N0, K): Σ Y over the fine directions nearest each pilot direction


@dataclass(frozen=True)
class Tables:
    pilot: int  # N0
    pilot_dirs: np.ndarray  # (N0, 3) float32
    pilot_Y: np.ndarray  # (N0, K) float64
    levels: tuple  # of Level, coarse to fine
    open_sky: np.ndarray  # (K,) the finest set's estimate of an open hemisphere


def pilot_size(samples: int) -> int:
    return max(1, math.ceil(PILOT_SHARE * samples))


def uses_adaptive(samples: int) -> bool:
    return samples >= MIN_SAMPLES


def _neighbours(fine: np.ndarray, pilot: np.ndarray, k: int) -> np.ndarray:
    """(N1, k) indices of the k nearest pilot directions to each fine direction (chord
    distance on the hemisphere, which keeps neighbours across the horizon's tilt), nearest first.

    Fine directions are taken in square tiles of the disk (about :data:`BLOCK` each). A chord is
    never shorter than its projection on the disk, so a tile only needs the pilot directions
    within its square grown by more than its k-th neighbour distance (grown until it is).
    """
    h = math.sqrt(math.pi * BLOCK / fine.shape[0])  # tile side: ~BLOCK fine directions per tile
    cell = np.floor((fine[:, :2] + 1.0) / h).astype(np.int64)
    key = cell[:, 0] * (int(2.0 / h) + 2) + cell[:, 1]
    order = np.argsort(key, kind="stable")
    bounds = np.flatnonzero(np.diff(key[order])) + 1
    out = np.empty((fine.shape[0], k), np.int64)
    for rows in np.split(order, bounds):
        f = fine[rows]
        lo_xy, hi_xy = f[:, :2].min(axis=0), f[:, :2].max(axis=0)
        band = 1.5 * math.sqrt(k / pilot.shape[0])  # ~1.5 × the k-th neighbour distance
        while True:
            near_box = np.all((pilot[:, :2] >= lo_xy - band) & (pilot[:, :2] <= hi_xy + band), axis=1)
            cand = np.flatnonzero(near_box)
            if cand.size >= k:
                d2 = 2.0 - 2.0 * (f @ pilot[cand].T)  # squared chords of unit vectors
                nearest = _k_smallest(d2, k)
                if d2[np.arange(rows.size), nearest[:, -1]].max() <= band * band or cand.size == pilot.shape[0]:
                    break
            band *= 2.0
        out[rows] = cand[nearest]
    return out


def _k_smallest(d2: np.ndarray, k: int) -> np.ndarray:
    """Column indices of each row's k smallest entries, smallest first (k argmin passes: for
    small k faster than a row-wise partition)."""
    work, rows = d2.copy(), np.arange(d2.shape[0])
    out = np.empty((d2.shape[0], k), np.int64)
    for j in range(k):
        out[:, j] = np.argmin(work, axis=1)
        work[rows, out[:, j]] = np.inf
    return out


def _level(n1: int, pilot: np.ndarray, degree: int, N0: int) -> Level:
    fine = sampling.cosine_fibonacci(n1)
    Y = sh.eval_sh(fine, degree)
    nn = _neighbours(fine, pilot, min(NEIGHBOURS, N0))
    low = (fine[:, 2] < HORIZON).astype(np.int64)
    keys, group_of = np.unique(np.column_stack([np.sort(nn, axis=1), low]), axis=0, return_inverse=True)
    groups, forced, group_of = keys[:, :-1], keys[:, -1].astype(bool), group_of.reshape(-1)
    size = np.bincount(group_of, minlength=groups.shape[0])
    Y_inferred = np.zeros((N0, Y.shape[1]))
    np.add.at(Y_inferred, nn[:, 0], Y)
    return Level(n1, fine.astype(np.float32), Y, nn[:, 0], groups, forced, size,
                 np.argsort(group_of, kind="stable"), np.concatenate([[0], np.cumsum(size)]), Y_inferred)


@lru_cache(maxsize=4)
def tables(samples: int, degree: int) -> Tables:
    """The pilot and fine sets for a budget of ``samples`` rays per vertex (cached)."""
    N0 = pilot_size(samples)
    pilot = sampling.cosine_fibonacci(N0)
    limit = max(min(MAX_FINE, MAX_TABLE // sh.sh_count(degree)), 2 * N0)
    levels = tuple(_level(N0 << j, pilot, degree, N0) for j in LEVELS if (N0 << j) <= limit)
    return Tables(N0, pilot.astype(np.float32), sh.eval_sh(pilot, degree), levels, levels[-1].Y.mean(axis=0))


def mixed_sets(lvl: Level, vis_t: np.ndarray) -> np.ndarray:
    """(G, C): the neighbour sets whose pilot rays disagree — their fine directions are traced.
    ``vis_t`` (N0, C) int8: the pilot's visibility, one column per vertex (row gathers are cheap)."""
    open_count = vis_t[lvl.groups[:, 0]].copy()
    for j in range(1, lvl.groups.shape[1]):
        open_count += vis_t[lvl.groups[:, j]]
    return ((open_count > 0) & (open_count < lvl.groups.shape[1])) | lvl.forced[:, None]


def _traced_count(lvl: Level, mixed: np.ndarray) -> np.ndarray:
    return (mixed * lvl.group_size[:, None]).sum(axis=0)


def choose_levels(tab: Tables, vis_t: np.ndarray, budget: int):
    """Yield ``(level, rows, mixed (G, rows))``: each vertex on the finest level whose traced
    directions fit ``budget`` (vertices that fit none are not yielded: they keep the pilot).

    The mixed region is the pilot's, so level ``i`` traces about ``2^i`` times the directions
    of the coarsest; that guess picks the level, an exact count steps down where it overshoots.
    """
    mixed0 = mixed_sets(tab.levels[0], vis_t)
    traced0 = _traced_count(tab.levels[0], mixed0)
    with np.errstate(divide="ignore"):
        guess = np.floor(np.log2(budget / np.maximum(traced0, 1e-9)))
    guess = np.where(traced0 > budget, -1, np.minimum(guess, len(tab.levels) - 1)).astype(np.int64)
    carry = np.zeros(0, np.int64)
    for i in range(len(tab.levels) - 1, -1, -1):
        rows = np.union1d(np.flatnonzero(guess == i), carry)
        if rows.size == 0:
            continue
        mixed = mixed0[:, rows] if i == 0 else mixed_sets(tab.levels[i], vis_t[:, rows])
        fits = _traced_count(tab.levels[i], mixed) <= budget
        carry = rows[~fits]
        if fits.any():
            yield tab.levels[i], rows[fits], mixed[:, fits]


def _traced_pairs(lvl: Level, mixed: np.ndarray):
    """(vertex, fine direction) pairs to trace, vertex-major — the members of each mixed set —
    and the pairs per vertex."""
    cv, g = np.nonzero(np.ascontiguousarray(mixed.T))
    lens = lvl.group_size[g]
    ends = np.cumsum(lens)
    at = np.repeat(lvl.offsets[g] - (ends - lens), lens) + np.arange(int(ends[-1]) if ends.size else 0)
    return np.repeat(cv, lens), lvl.members[at], np.bincount(cv, lens, minlength=mixed.shape[1]).astype(np.int64)


def _level_transport(lvl: Level, frames, rows, pilot_vis, mixed, inputs):
    """Local transport (C, K) of vertices (bake rows ``rows``) on one level, and the rays traced."""
    t_local = np.einsum("cs,sk->ck", pilot_vis.astype(np.float64), lvl.Y_inferred)  # einsum: no BLAS threads
    cv, cj, per_vertex = _traced_pairs(lvl, mixed)
    if cv.size:  # np.repeat, not gathers, for the per-vertex frames: faster here
        dirs = np.einsum("fij,fj->fi", np.repeat(frames.astype(np.float32), per_vertex, axis=0), lvl.dirs[cj])
        traced = ~inputs.occluded(np.repeat(rows, per_vertex), dirs)
        change = traced.astype(np.int8) - pilot_vis[cv, lvl.nearest[cj]]
        hit = np.flatnonzero(change)
        if hit.size:
            u = cv[hit]
            starts = np.flatnonzero(np.r_[True, u[1:] != u[:-1]])
            t_local[u[starts]] += np.add.reduceat(change[hit, None] * lvl.Y[cj[hit]], starts, axis=0)
    return t_local / lvl.size, int(cv.size)


def gather_scale(t_local, pilot_vis, open_00: float) -> np.ndarray:
    """Per vertex, the adaptive blocked share over the pilot's: the pilot rays' bounce gather
    scaled by it sees exactly the share of the hemisphere the direct light misses, so direct
    and bounced light still add up to at most the sky (energy is conserved vertex by vertex).
    ``open_00``: the constant coefficient of an open hemisphere's transport."""
    blocked_fine = np.clip(1.0 - t_local[:, 0] / open_00, 0.0, 1.0)
    blocked_pilot = 1.0 - pilot_vis.mean(axis=1)
    return np.divide(blocked_fine, blocked_pilot, out=np.ones_like(blocked_fine), where=blocked_pilot > 0)


def work(setup, trace_pilot, scale_hits, open_00: float):
    """The adaptive work function ``vid → (vid, T_world, blocked, hits, rays)``.

    ``trace_pilot(vid, dirs)`` traces the pilot rays (vertex-major, ``N0`` per vertex)
    and returns ``(blocked, bounce hits or None)``; ``scale_hits(hits, vid, factor)`` scales the
    hits of each vertex by :func:`gather_scale` (with ``open_00``).
    """
    tab = tables(setup.samples, setup.degree)
    N0, budget = tab.pilot, setup.samples - tab.pilot

    def trace(vid):
        frames = sampling.random_frames(setup.normals[vid], setup.seed, indices=vid)
        dirs = (tab.pilot_dirs @ frames.transpose(0, 2, 1).astype(np.float32)).reshape(-1, 3)
        blocked, hits = trace_pilot(vid, dirs)
        pilot_vis = ~blocked.reshape(vid.size, N0)
        t_local = np.zeros((vid.size, tab.pilot_Y.shape[1]))
        seen = pilot_vis.sum(axis=1)
        t_local[seen == N0] = tab.open_sky  # no edge anywhere: the finest set, inferred throughout
        edged = np.flatnonzero((seen > 0) & (seen < N0))
        rays, alone = blocked.size, np.ones(edged.size, bool)
        vis_t = np.ascontiguousarray(pilot_vis[edged].T).view(np.int8)
        for lvl, rows, mixed in choose_levels(tab, vis_t, budget):
            at = edged[rows]
            t_local[at], n = _level_transport(lvl, frames[at], vid[at], pilot_vis[at], mixed, setup.inputs)
            rays += n
            alone[rows] = False
        if alone.any():  # hemispheres all edges: the pilot's own estimate
            at = edged[alone]
            t_local[at] = np.einsum("cs,sk->ck", pilot_vis[at].astype(np.float64), tab.pilot_Y) / N0
        if hits is not None:
            hits = scale_hits(hits, vid, gather_scale(t_local, pilot_vis, open_00))
        return vid, rotation.rotate_batch(t_local, frames), int(np.count_nonzero(blocked)), hits, rays

    return trace
