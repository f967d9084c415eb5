"""Diffuse PRT transport per vertex: unshadowed, shadowed, interreflected.

For a vertex with unit normal ``n`` and SH degree ``L`` (``K = (L+1)²`` coefficients):

* unshadowed  ``T = (1/π) ∫ max(n·ω, 0) Y(ω) dω = A_l Y_lm(n)`` (Funk–Hecke; no rays);
* shadowed    ``T = (1/π) ∫ V(ω) max(n·ω, 0) Y(ω) dω`` (embreex occlusion);
* glossy: the shadowed ``T`` and, from the same rays, a transfer matrix per vertex
  (:mod:`.glossy`, stored in :attr:`BakeResult.glossy`);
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
from dataclasses import dataclass, field, replace

import numpy as np

from . import adaptive, baselines, bounce, glossy, glossy_bounce, raytrace, rotation, sampling, sh
from .bake_input import BakeInput, face_normals, vertex_normals  # noqa: F401 (vertex_normals: public)
from .bounce import DenseBounce, SparseBounce, bounce_operator, bounce_rays  # noqa: F401 (public here too)
from .settings import DEFAULTS
from .tracing import TraceSetup, scale_rows, trace_rays

MODES = ("UNSHADOWED", "SHADOWED", "INTERREFLECTED", "GLOSSY")
SAMPLERS = ("adaptive", "qmc", "iid", "grid")  # the product's samplers, then the accuracy study's baselines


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
    sampler: str = "adaptive"  # the direction sampler used (``"qmc"`` where adaptive fell back: see :func:`bake_steps`)
    glossy: np.ndarray | None = None  # GLOSSY: packed transfer matrices (V, K(K+1)/2) float32 (:mod:`.glossy`);
    #                                    bounced (``rgb_matrices``): (V, 3K²) per channel (:mod:`.glossy_bounce`)
    noise_pilot: object = None  # a merged sharded bake: its parts' traced noise pilot (estimate.NoisePilot)
    direct: np.ndarray | None = None  # INTERREFLECTED: the direct transport (V, K) float32 the bounces started
    #                                  from; a bounced GLOSSY bake: the glossy rows' shadowed T
    glossy_direct: np.ndarray | None = None  # a bounced GLOSSY bake: the shadowed matrices (V, P) packed
    reuse: object = None  # what spatial reuse predicted instead of tracing (:class:`.reuse.Reuse`), if it ran

    @property
    def rgb_matrices(self) -> bool:
        """A bounced glossy bake: its matrices are per channel (:mod:`.glossy_bounce`)."""
        return self.glossy is not None and self.transport.ndim == 3

    def glossy_rows(self, rows) -> np.ndarray | None:
        """The packed transfer matrices of ``rows`` (an index or a slice); None for a diffuse bake."""
        return None if self.glossy is None else self.glossy[rows]


def unshadowed(normals: np.ndarray, L: int) -> np.ndarray:
    """Analytic unshadowed transport (V, K) float64 for unit ``normals``."""
    A = sh.diffuse_transfer_zonal(L)[sh.band_of(L)]
    return sh.eval_sh(normals, L) * A[None, :]


def _check_settings(mode, samples, sampler) -> str:
    mode = mode.upper()
    if mode not in MODES:
        raise ValueError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
    if samples < 1:
        raise ValueError("samples must be >= 1")
    if sampler not in SAMPLERS:
        raise ValueError(f"sampler must be {', '.join(SAMPLERS)}, got {sampler!r}")
    return mode


def checked_albedo(albedo, V: int, warnings: list) -> np.ndarray:
    """``albedo`` (V, 3) or (3,) (None: 1) as (V, 3) in [0, 1]: values outside clamped, said in ``warnings``."""
    rho = np.broadcast_to(np.asarray(1.0 if albedo is None else albedo, np.float64), (V, 3))
    if np.any(~np.isfinite(rho)):
        raise ValueError("albedo contains NaN/Inf")
    if rho.max() > 1.0 or rho.min() < 0.0:
        warnings.append("albedo outside [0, 1] clamped (energy would not converge)")
    return np.clip(rho, 0.0, 1.0)


def qmc_work(setup: TraceSetup):
    """The production trace strategy (module doc): one shared cosine Fibonacci set, rotated per
    vertex; returns the work function ``vid → (vid, T_world, blocked, hits, rays)``."""
    S = setup.samples
    local = sampling.cosine_fibonacci(S).astype(np.float32)
    Y_local = sh.eval_sh(local.astype(np.float64), setup.degree)  # (S, K) float64, once

    def trace(vid):
        frames = sampling.random_frames(setup.normals[vid], setup.seed, indices=vid)
        # Frame columns are (t, b, n): world direction = F · local.
        dirs = (local @ frames.transpose(0, 2, 1).astype(np.float32)).reshape(-1, 3)
        blocked, hits = trace_rays(setup, vid, None, dirs, 1.0 / bounce_rays(S, setup.stride))
        vis = (~blocked).reshape(vid.size, S).astype(np.float64)  # float64 accumulation
        # einsum, not `@`: a BLAS call here would start BLAS threads that fight the ray workers
        t_local = np.einsum("cs,sk->ck", vis, Y_local) / S
        return vid, rotation.rotate_batch(t_local, frames), int(np.count_nonzero(blocked)), hits, dirs.shape[0]

    return trace


def adaptive_work(setup: TraceSetup):
    """The product's trace strategy (:mod:`.adaptive`); its pilot rays gather the bounce light."""
    N0 = adaptive.pilot_size(setup.samples)
    pilot_setup = replace(setup, samples=N0)

    def trace_pilot(vid, dirs):
        return trace_rays(pilot_setup, vid, None, dirs, 1.0 / bounce_rays(N0, setup.stride))

    return adaptive.work(setup, trace_pilot, lambda hits, vid, factor: scale_rows(hits, setup.inputs.V, vid, factor),
                         unshadowed(np.array([[0.0, 0.0, 1.0]]), 0)[0, 0])


def effective_sampler(sampler: str, samples: int, mode: str = "SHADOWED") -> str:
    """The sampler a bake of ``samples`` per vertex really runs: ``"adaptive"`` falls back to
    uniform ``"qmc"`` below :data:`.adaptive.MIN_SAMPLES`, and for GLOSSY bakes (a uniform QMC
    set over the hemisphere: :mod:`.glossy`)."""
    if sampler == "adaptive" and (mode == "GLOSSY" or not adaptive.uses_adaptive(samples)):
        return "qmc"
    return sampler


def _work(setup: TraceSetup, sampler: str, mode: str, radiance=None):
    """The work function of a mode and an effective sampler (:func:`effective_sampler`); a GLOSSY
    bake's with the receivers' diffuse ``radiance`` gathers it too (:mod:`.glossy_bounce`)."""
    if mode == "GLOSSY":
        return glossy.work(setup) if radiance is None else glossy_bounce.work(setup, radiance)
    if sampler == "adaptive":
        return adaptive_work(setup)
    return qmc_work(setup) if sampler == "qmc" else baselines.work(setup, sampler)


def gather_rays(samples: int, sampler: str) -> int:
    """Rays per vertex that may gather bounce light: the adaptive sampler's pilot, else all."""
    return adaptive.pilot_size(samples) if effective_sampler(sampler, samples) == "adaptive" else samples


def _gather_operator(V: int, samples: int, sampler: str, bounce_stride: int, warnings: list):
    """The bounce operator of an interreflected bake and its gather stride (said when > 1)."""
    gather = gather_rays(samples, sampler)
    bounce_op, stride = bounce_operator(V, gather, bounce_stride)
    if stride > 1:
        which = "pilot rays" if gather < samples else "rays per vertex"
        warnings.append(f"bounce light gathered with {bounce_rays(gather, stride)} of the {gather} "
                        f"{which} (memory bound {bounce.SPARSE_BYTES_LIMIT / 2**30:.0f} GB); the direct "
                        "light uses all of them")
    return bounce_op, stride


def _untraced(normals, valid, degree: int, mode: str, bounced: bool = False) -> np.ndarray:
    """The transport of rows no ray reaches (a subset bake keeps it): unshadowed, and for GLOSSY
    the hemisphere's transfer matrix after it (V, K [+ P]) — ``bounced``: then zero bounce
    columns (:func:`.glossy_bounce.columns`); invalid rows zero. Float32: every column is stored
    so, and each traced row is written once from its work item's float64 sums — the bits of
    rounding at the end, at half the memory (a bounced glossy bake's block: 968 columns a row at
    degree 3)."""
    K = sh.sh_count(degree)
    glossy_columns = glossy.pair_count(K) + (glossy_bounce.columns(K) if bounced else 0)
    T = np.zeros((normals.shape[0], K + (glossy_columns if mode == "GLOSSY" else 0)), np.float32)
    T[valid, :K] = unshadowed(normals[valid], degree)
    if mode == "GLOSSY":
        T[valid, K:K + glossy.pair_count(K)] = glossy.unoccluded(normals[valid], degree)
    return T


def bounce_series(bounce_op, direct, rho, *, bounces, tolerance, max_bounces, result, fill=()):
    """Generator of ``(fraction, "bounces")`` adding ``T_k = ρ ⊙ (B · T_{k−1})`` to ``ρ ⊙ T_direct``;
    returns the total (V, K, 3) float64 and records the bounce count and energies in ``result``.
    ``fill``: the stencils of rows a spatial-reuse bake predicted (they gather nothing): each bounce
    gives them their anchors' bounced light (:func:`.reuse.fill`)."""
    current = direct[:, :, None] * rho[:, None, :]
    total = current.copy()
    base = float(np.linalg.norm(total)) or 1.0
    limit = bounces if bounces > 0 else max_bounces
    if not bounce_op.has_entries or rho.max() == 0:
        limit = 0  # no ray hit a receiver, or nothing reflects: nothing can bounce
    for k in range(limit):
        current = bounce_op.apply(current)
        for st in fill:  # coarsest first: each level's anchors are known before it
            current[st.rows] = st.mean(current)
        current *= rho[:, None, :]
        energy = float(np.linalg.norm(current)) / base
        total += current
        result.bounce_energy.append(energy)
        result.bounces = k + 1
        yield 0.9 + 0.1 * (k + 1) / limit, "bounces"
        if bounces == 0 and energy < tolerance:
            break
    return total


def bake_steps(verts=None, tris=None, normals=None, *, mode=DEFAULTS.mode, degree=DEFAULTS.degree,
               samples=DEFAULTS.samples, seed=DEFAULTS.seed, bounces=DEFAULTS.bounces, albedo=None,
               occluders=None, tolerance=DEFAULTS.tolerance, max_bounces=32,
               rays_per_chunk=raytrace.BATCH, workers=None, keep_operator=False, sampler="adaptive",
               vertices=None, inputs: BakeInput | None = None, bounce_stride: int = 1, bounce_pass: bool = True,
               radiance=None):
    """Generator of ``(fraction, phase)`` progress; its return value is a :class:`BakeResult`.

    ``verts`` (V,3) and ``tris`` (T,3) are the receivers in world space; ``normals``
    optional (V,3); ``occluders`` extra world-space triangles (M,3,3) that cast shadows —
    or, instead of these four, ``inputs``: a :class:`BakeInput` already built (shared with the
    plan and the estimates; its tracer is reused). ``albedo`` (V,3) or (3,) in [0,1]
    (INTERREFLECTED only; values > 1 are clamped with a warning); ``bounces`` = 0 means
    "until the added energy < ``tolerance``" (capped at ``max_bounces``). Stop iterating (or
    ``close()`` it) to cancel: nothing is returned.

    ``sampler``: ``"adaptive"`` (default: :mod:`.adaptive`, uniform QMC below its minimum
    budget), ``"qmc"`` (uniform QMC, see module doc) or the accuracy-study baselines
    ``"iid"`` / ``"grid"`` (:mod:`.baselines`). ``vertices``: trace only these vertex indices
    (pilot estimates); the other rows keep the unshadowed transport. ``rays_per_chunk`` bounds
    the rays of one work item. ``bounce_stride``: gather bounce light with every k-th ray only
    (at least; the memory bound may raise it). ``bounce_pass=False`` (INTERREFLECTED): stop after
    the rays — ``transport`` is the direct (mono) transport and ``bounce_operator`` the finished
    operator, for a sharded bake's part (:func:`bounce_result` runs the bounces after the merge).
    ``radiance`` (GLOSSY): the receivers' diffuse interreflected transport (V, K, 3): the glossy
    rows gather the light it bounces too (:mod:`.glossy_bounce`; what is stored: :func:`_store`)."""
    t_start = time.perf_counter()
    mode = _check_settings(mode, samples, sampler)
    if inputs is None:
        inputs = BakeInput.build(verts, tris, normals, occluders, workers)
    V, K, n, valid = inputs.V, sh.sh_count(degree), inputs.normals, inputs.valid
    sampler = effective_sampler(sampler, samples, mode)
    result = BakeResult(np.zeros((V, K), np.float32), mode, degree, samples, seed,
                        invalid_vertices=int((~valid).sum()), sampler=sampler)
    if result.invalid_vertices:
        result.warnings.append(f"{result.invalid_vertices} vertex/vertices without faces or a "
                               "usable normal get zero transport")
    yield 0.0, "normals"
    bounced = mode == "GLOSSY" and radiance is not None
    T = _untraced(n, valid, degree, mode, bounced)
    if mode == "UNSHADOWED":
        result.transport = T.astype(np.float32)
        result.seconds = time.perf_counter() - t_start
        yield 1.0, "done"
        return result
    rho = checked_albedo(albedo, V, result.warnings) if mode == "INTERREFLECTED" else None
    bounce_op, stride = _gather_operator(V, samples, sampler, bounce_stride, result.warnings) \
        if mode == "INTERREFLECTED" else (None, 1)
    setup = TraceSetup(inputs, degree, samples, seed, bounce_op, stride)
    idx = np.flatnonzero(valid)
    if vertices is not None:
        idx = np.intersect1d(idx, np.asarray(vertices, dtype=np.int64))
    per_task = max(1, min(rays_per_chunk, raytrace.BATCH) // samples)  # vertices per work item
    tasks = [idx[a:a + per_task] for a in range(0, idx.size, per_task)]
    work = _work(setup, sampler, mode, radiance) if tasks else None  # no tables to build for a merge's untraced rows
    try:
        done = 0
        for vid, t_world, n_blocked, hits, n_rays in (setup.tracer.map_ordered(work, tasks) if tasks else ()):
            T[vid] = t_world
            result.rays += n_rays
            result.blocked_rays += n_blocked
            if hits is not None:
                bounce_op.add(*hits)
            done += vid.size
            yield 0.9 * done / max(1, idx.size), "rays"
    finally:
        inputs.close()  # the worker threads stop; the tracer stays for the estimates
    if bounce_op is not None:
        bounce_op.finish()
        result.bounce_operator = bounce_op if keep_operator or not bounce_pass else None
        if bounce_pass:
            yield 0.9, "bounces"
            # the bounces start from the float32 direct transport a shard's part carries
            result.direct = T[:, :K].astype(np.float32)
            T = yield from bounce_series(bounce_op, result.direct.astype(np.float64), rho, bounces=bounces,
                                         tolerance=tolerance, max_bounces=max_bounces, result=result)
    _store(result, T, K, bounced)
    result.seconds = time.perf_counter() - t_start
    yield 1.0, "done"
    return result


def _store(result: BakeResult, T: np.ndarray, K: int, bounced: bool) -> None:
    """The traced columns ``T`` into ``result``: the transport, and a glossy bake's matrices — with
    bounced light ``transport`` the incident diffuse transport (V, K, 3), ``glossy`` the matrices per
    channel (V, 3K²), ``direct`` and ``glossy_direct`` the same without the bounced light."""
    result.transport = T[:, :K].astype(np.float32)
    if bounced:
        result.transport, result.glossy, result.direct, result.glossy_direct = glossy_bounce.combine(T, K)
    elif result.mode == "GLOSSY":
        result.glossy = T[:, K:].astype(np.float32)


def bounce_result(direct: BakeResult, coded, albedo, *, bounces=DEFAULTS.bounces, tolerance=DEFAULTS.tolerance,
                  max_bounces=32, bounce_stride: int = 1, fill=()) -> BakeResult:
    """The interreflected result of a direct pass (``bounce_pass=False``) and its bounce operator's
    canonical rows ``coded`` (:class:`.bounce.Rows8`) — gathered from shards, joined in row order:
    the same operator and the same bounce series as one process, so the same transport bit for bit."""
    started = time.perf_counter()
    V = direct.transport.shape[0]
    op, _ = bounce_operator(V, gather_rays(direct.samples, direct.sampler), bounce_stride)
    op.set_rows(coded)
    result = replace(direct, bounce_energy=[], bounces=0, bounce_operator=None,
                     direct=np.asarray(direct.transport, np.float32), warnings=[])
    rho = checked_albedo(albedo, V, result.warnings)
    result.warnings = list(dict.fromkeys(direct.warnings + result.warnings))  # the direct pass said it too
    result.transport = drain(bounce_series(op, direct.transport.astype(np.float64), rho, bounces=bounces,
                                           tolerance=tolerance, max_bounces=max_bounces,
                                           result=result, fill=fill)).astype(np.float32)
    result.seconds = direct.seconds + time.perf_counter() - started
    return result


def scaled(steps, low: float, high: float):
    """``yield from`` a bake generator with its fractions mapped onto ``[low, high]``; its return
    value is the generator's. Closing this one (a cancel) closes it."""
    try:
        while True:
            fraction, phase = next(steps)
            yield low + (high - low) * min(fraction, 1.0), phase
    except StopIteration as stop:
        return stop.value
    finally:
        steps.close()


def drain(steps):
    """Run a :func:`bake_steps` generator to the end and return its :class:`BakeResult`."""
    while True:
        try:
            next(steps)
        except StopIteration as stop:
            return stop.value


def bake(verts=None, tris=None, normals=None, **kwargs) -> BakeResult:
    """:func:`bake_steps` run to completion (same arguments)."""
    return drain(bake_steps(verts, tris, normals, **kwargs))
