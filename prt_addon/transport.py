"""Diffuse PRT transport per vertex: unshadowed, shadowed, interreflected.

For a vertex with unit normal ``n`` and SH degree ``L`` (``K = (L+1)²`` coefficients):

* unshadowed  ``T = (1/π) ∫ max(n·ω, 0) Y(ω) dω = A_l Y_lm(n)`` (Funk–Hecke; no rays);
* shadowed    ``T = (1/π) ∫ V(ω) max(n·ω, 0) Y(ω) dω`` (embreex occlusion);
* interreflected: ``T_0 = ρ ⊙ T_shadowed`` and ``T_k = ρ ⊙ (B · T_{k−1})``, where the sparse
  bounce operator ``B`` (V×V) holds, for each vertex, the cosine-weighted fraction of its
  hemisphere that sees each other vertex (through the barycentrics of the closest hit).
  The stored RGB transport is ``Σ_k T_k`` (V, K, 3).

Shading (:mod:`.shading`): ``albedo · Σ_k L_k T_k`` for mono transport, ``Σ_k L_k T_k^rgb``
for RGB, so a uniform sky of radiance 1 over an unoccluded vertex shades to ``albedo``.

Estimator (:mod:`.sampling`): one cosine-distributed Fibonacci set of S local directions,
shared by all vertices, each vertex's frame turned by its own random angle about ``n``.
``Y`` is evaluated once on the local set (S×K); a chunk's local coefficients are one matrix
product ``vis (C×S) · Y / S``, and an exact batched SH rotation (:mod:`.rotation`) takes them
to world space — so ray casting dominates the cost.

Only triangles of the receivers pass light on between bounces; hits on occluder-only
geometry and on back faces block light and add nothing (they are not baked).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from . import raytrace, rotation, sampling, sh
from .settings import DEFAULTS

MODES = ("UNSHADOWED", "SHADOWED", "INTERREFLECTED")
SPARSE_BYTES_LIMIT = 6 << 30  # refuse interreflection bakes whose operator could exceed this


@dataclass
class BakeResult:
    """Transport (V, K) float32 mono, or (V, K, 3) float32 RGB for INTERREFLECTED."""

    transport: np.ndarray
    mode: str
    degree: int
    samples: int
    seed: int
    bounces: int = 0
    bounce_energy: list = field(default_factory=list)
    rays: int = 0
    seconds: float = 0.0
    warnings: list = field(default_factory=list)
    invalid_vertices: int = 0
    blocked_rays: int = 0
    bounce_operator: object = None  # kept only with keep_operator=True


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


def unshadowed(normals: np.ndarray, L: int) -> np.ndarray:
    """Analytic unshadowed transport (V, K) float64 for unit ``normals``."""
    A = sh.diffuse_transfer_zonal(L)[sh.band_of(L)]
    return sh.eval_sh(normals, L) * A[None, :]


class SparseBounce:
    """The bounce operator B as coalesced COO with sorted rows (any mesh size, numpy only)."""

    def __init__(self, V: int):
        self.V = V
        self._parts = []

    has_entries = False

    @staticmethod
    def coalesce(V: int, rows, cols, vals):
        """Sum duplicate (row, col) entries → sorted flat keys ``row·V + col`` and their values.

        Called on the worker threads (each work item owns its rows), so only the cheap merge
        runs on the main thread.
        """
        uniq, inv = np.unique(rows.astype(np.int64) * V + cols, return_inverse=True)
        return uniq, np.bincount(inv, vals, minlength=uniq.size)

    def add(self, keys, sums):
        """Merge one work item's coalesced entries (its rows appear in no other item)."""
        if keys.size:
            self.has_entries = True
        self._parts.append((keys, sums))

    def finish(self):
        keys = np.concatenate([k for k, _ in self._parts]) if self._parts else np.zeros(0, np.int64)
        self.vals = (np.concatenate([v for _, v in self._parts]) if self._parts
                     else np.zeros(0)).astype(np.float32)
        self.rows, self.cols = keys // self.V, keys % self.V
        self._parts = []

    @property
    def nnz(self) -> int:
        return int(self.rows.size)

    def apply(self, X: np.ndarray, block: int = 1 << 18) -> np.ndarray:
        """``B @ X`` for X (V, ...) in bounded blocks of non-zeros."""
        flat = np.ascontiguousarray(X.reshape(self.V, -1), dtype=np.float32)
        out = np.zeros(flat.shape, np.float64)
        for a in range(0, self.nnz, block):
            r, c, w = self.rows[a:a + block], self.cols[a:a + block], self.vals[a:a + block]
            starts = np.flatnonzero(np.r_[True, r[1:] != r[:-1]])
            out[r[starts]] += np.add.reduceat(flat[c] * w[:, None], starts, axis=0)
        return out.reshape(X.shape)


class DenseBounce(SparseBounce):
    """B as a dense float32 V×V matrix: for small meshes a BLAS product beats any gather."""

    MAX_VERTICES = 10_000  # 400 MB at the limit

    def __init__(self, V: int):
        self.V = V
        self.matrix = np.zeros((V, V), np.float32)

    def add(self, keys, sums):
        if keys.size == 0:
            return
        self.has_entries = True
        self.matrix.reshape(-1)[keys] += sums.astype(np.float32)  # keys are unique: plain indexing

    def finish(self):
        pass

    @property
    def nnz(self) -> int:
        return int(np.count_nonzero(self.matrix))

    def apply(self, X: np.ndarray, block: int = 0) -> np.ndarray:
        flat = np.ascontiguousarray(X.reshape(self.V, -1), dtype=np.float32)
        return (self.matrix @ flat).astype(np.float64).reshape(X.shape)


def bounce_operator(V: int):
    """A fresh bounce operator for V vertices: dense when small, sparse otherwise."""
    return DenseBounce(V) if V <= DenseBounce.MAX_VERTICES else SparseBounce(V)


def bake_steps(verts, tris, normals=None, *, mode=DEFAULTS.mode, degree=DEFAULTS.degree,
               samples=DEFAULTS.samples, seed=DEFAULTS.seed, bounces=DEFAULTS.bounces, albedo=None,
               occluders=None, tolerance=DEFAULTS.tolerance, max_bounces=32,
               rays_per_chunk=raytrace.BATCH, workers=None, keep_operator=False, sampler="qmc",
               vertices=None):
    """Generator of ``(fraction, phase)`` progress; its return value is a :class:`BakeResult`.

    ``verts`` (V,3) and ``tris`` (T,3) are the receivers in world space; ``normals``
    optional (V,3); ``occluders`` extra world-space triangles (M,3,3) that cast shadows;
    ``albedo`` (V,3) or (3,) in [0,1] (INTERREFLECTED only; values > 1 are clamped with a
    warning); ``bounces`` = 0 means "until the added energy < ``tolerance``" (capped at
    ``max_bounces``). Stop iterating (or ``close()`` it) to cancel: nothing is returned.

    ``sampler``: ``"qmc"`` (default, see module doc) or the accuracy-study baselines
    ``"iid"`` / ``"grid"`` (per-vertex i.i.d. or jittered-grid sphere sets, SH evaluated per
    ray). ``vertices``: trace only these vertex indices (pilot estimates); the other rows keep
    the unshadowed transport. ``rays_per_chunk`` bounds the rays of one work item.
    """
    t_start = time.perf_counter()
    mode = mode.upper()
    if mode not in MODES:
        raise ValueError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
    if samples < 1:
        raise ValueError("samples must be >= 1")
    if sampler not in ("qmc", "iid", "grid"):
        raise ValueError(f"sampler must be qmc, iid or grid, got {sampler!r}")
    verts = np.asarray(verts, dtype=np.float64)
    tris = np.asarray(tris, dtype=np.int64).reshape(-1, 3)
    V = verts.shape[0]
    if tris.size and (tris.min() < 0 or tris.max() >= V):
        raise ValueError("triangle indices out of range")
    if not np.all(np.isfinite(verts)):
        raise ValueError("vertex positions contain NaN/Inf")
    K = sh.sh_count(degree)
    n, valid = vertex_normals(verts, tris, normals)
    result = BakeResult(np.zeros((V, K), np.float32), mode, degree, samples, seed,
                        invalid_vertices=int((~valid).sum()))
    if result.invalid_vertices:
        result.warnings.append(f"{result.invalid_vertices} vertex/vertices without faces or a "
                               "usable normal get zero transport")
    yield 0.0, "normals"
    T0 = np.zeros((V, K))
    T0[valid] = unshadowed(n[valid], degree)
    if mode == "UNSHADOWED":
        result.transport = T0.astype(np.float32)
        result.seconds = time.perf_counter() - t_start
        yield 1.0, "done"
        return result

    rho = None
    if mode == "INTERREFLECTED":
        rho = np.broadcast_to(np.asarray(1.0 if albedo is None else albedo, np.float64), (V, 3))
        if np.any(~np.isfinite(rho)):
            raise ValueError("albedo contains NaN/Inf")
        if rho.max() > 1.0 or rho.min() < 0.0:
            result.warnings.append("albedo outside [0, 1] clamped (energy would not converge)")
        rho = np.clip(rho, 0.0, 1.0)

    centre = raytrace.trace_centre(verts)  # trace in a frame centred on the receivers
    local_verts = verts - centre
    all_tris = local_verts[tris].astype(np.float32)
    if occluders is not None and len(occluders):
        occ = np.asarray(occluders, np.float64).reshape(-1, 3, 3) - centre
        all_tris = np.concatenate([all_tris, occ.astype(np.float32)])
    tracer = raytrace.Tracer(all_tris, workers)
    face_n = face_normals(verts, tris)
    local = sampling.cosine_fibonacci(samples).astype(np.float32)
    Y_local = sh.eval_sh(local.astype(np.float64), degree)  # (S, K) float64, once
    scale = raytrace.edge_scale(verts, tris)
    origins_all = raytrace.offset_origins(local_verts, n, scale).astype(np.float32)
    T = T0.copy()  # rows not traced (a pilot subset) keep the unshadowed transport
    bounce_op = bounce_operator(V) if mode == "INTERREFLECTED" else None
    if isinstance(bounce_op, SparseBounce) and not isinstance(bounce_op, DenseBounce):
        worst = V * min(3 * samples, V) * 20  # bytes of a fully populated operator
        if worst > SPARSE_BYTES_LIMIT:
            raise ValueError(f"interreflection of {V:,} vertices at {samples} samples could need "
                             f"{worst / 2**30:.1f} GB for the bounce operator; use fewer samples "
                             f"(≤ {SPARSE_BYTES_LIMIT // (20 * 3 * V)}) or bake the shadowed mode")
    idx = np.flatnonzero(valid)
    if vertices is not None:
        idx = np.intersect1d(idx, np.asarray(vertices, dtype=np.int64))
    per_task = max(1, min(rays_per_chunk, raytrace.BATCH) // samples)  # vertices per work item
    tasks = [idx[a:a + per_task] for a in range(0, idx.size, per_task)]

    def baseline_rays(vid, frames):
        """i.i.d./grid baselines: per-vertex sphere sets, upper hemisphere only, own weights."""
        rng = np.random.default_rng([seed, int(vid[0]), vid.size])
        pick = sampling.uniform_iid if sampler == "iid" else sampling.jittered_grid
        sets = [pick(samples, rng) for _ in vid]
        local_v = [d[w > 0] for d, w in sets]
        weights = np.concatenate([w[w > 0] for _, w in sets])
        counts = np.array([len(d) for d in local_v])
        owner = np.repeat(np.arange(vid.size), counts)
        local_all = np.concatenate(local_v)
        dirs = np.einsum("rij,rj->ri", frames[owner], local_all).astype(np.float32)
        return dirs, owner, weights, sh.eval_sh(local_all, degree)

    def trace(vid):
        """One work item, run on a pool thread: rays → local SH → world SH (+ hit records)."""
        frames = sampling.random_frames(n[vid], seed, indices=vid)
        if sampler == "qmc":
            # Frame columns are (t, b, n): world direction = F · local.
            dirs = (local @ frames.transpose(0, 2, 1).astype(np.float32)).reshape(-1, 3)
            owner = None  # ray r belongs to vertex r // samples
        else:
            dirs, owner, weights, Y_rays = baseline_rays(vid, frames)
        # np.repeat, not a gather through ``owner``: it is measurably faster on the hot path
        origins = (np.repeat(origins_all[vid], samples, axis=0) if sampler == "qmc"
                   else origins_all[vid][owner])
        hits = None
        if bounce_op is None:
            blocked = tracer.occluded_batch(origins, dirs)
        else:
            prim, u, v, _ = tracer.intersect_batch(origins, dirs)
            blocked = prim >= 0
            rows = np.flatnonzero((prim >= 0) & (prim < tris.shape[0]))
            p = prim[rows]
            front = np.einsum("ij,ij->i", face_n[p], dirs[rows]) < 0
            rows, p = rows[front], p[front]
            bu, bv = u[rows].astype(np.float64), v[rows].astype(np.float64)
            hit_weight = 1.0 / samples if sampler == "qmc" else weights[rows][:, None]
            bary = np.stack([1.0 - bu - bv, bu, bv], axis=1) * hit_weight
            ray_vertex = rows // samples if owner is None else owner[rows]
            hits = SparseBounce.coalesce(V, np.repeat(vid[ray_vertex], 3), tris[p].reshape(-1), bary.reshape(-1))
        if sampler == "qmc":
            vis = (~blocked).reshape(vid.size, samples).astype(np.float64)  # float64 accumulation
            # einsum, not `@`: a BLAS call here would start BLAS threads that fight the ray workers
            t_local = np.einsum("cs,sk->ck", vis, Y_local) / samples
        else:
            t_local = np.zeros((vid.size, K))
            np.add.at(t_local, owner, Y_rays * (weights * ~blocked)[:, None])
        return (vid, rotation.rotate_batch(t_local, frames), int(np.count_nonzero(blocked)), hits,
                dirs.shape[0])

    try:
        done = 0
        for vid, t_world, n_blocked, hits, n_rays in tracer.map_ordered(trace, tasks):
            T[vid] = t_world
            result.rays += n_rays
            result.blocked_rays += n_blocked
            if hits is not None:
                bounce_op.add(*hits)
            done += vid.size
            yield 0.9 * done / max(1, idx.size), "rays"
    finally:
        tracer.close()

    if bounce_op is None:
        result.transport = T.astype(np.float32)
    else:
        bounce_op.finish()
        if keep_operator:
            result.bounce_operator = bounce_op
        yield 0.9, "bounces"
        current = T[:, :, None] * rho[:, None, :]
        total = current.copy()
        base = float(np.linalg.norm(total)) or 1.0
        limit = bounces if bounces > 0 else max_bounces
        if not bounce_op.has_entries or rho.max() == 0:
            limit = 0  # no ray hit a receiver, or nothing reflects: nothing can bounce
        for k in range(limit):
            current = bounce_op.apply(current) * rho[:, None, :]
            energy = float(np.linalg.norm(current)) / base
            total += current
            result.bounce_energy.append(energy)
            result.bounces = k + 1
            yield 0.9 + 0.1 * (k + 1) / limit, "bounces"
            if bounces == 0 and energy < tolerance:
                break
        result.transport = total.astype(np.float32)
    result.seconds = time.perf_counter() - t_start
    yield 1.0, "done"
    return result


def drain(steps):
    """Run a :func:`bake_steps` generator to the end and return its :class:`BakeResult`."""
    while True:
        try:
            next(steps)
        except StopIteration as stop:
            return stop.value


def bake(verts, tris, normals=None, **kwargs) -> BakeResult:
    """:func:`bake_steps` run to completion (same arguments)."""
    return drain(bake_steps(verts, tris, normals, **kwargs))
