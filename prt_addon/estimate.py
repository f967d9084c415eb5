"""What a bake will cost and how accurate it is: predicted time and noise, measured error.

Error metric (used everywhere): the relative RMS of the per-vertex shading,
``sqrt(mean |s − s_ref|²) / sqrt(mean |s_ref|²)``, under a given light (default: a uniform
white sky, i.e. the error of the cosine-weighted visibility).

* **Noise from two randomisations.** Two bakes of the same vertices with different seeds
  are independent randomised-QMC estimates, so ``RMS(a − b)/√2`` estimates the error of
  one of them — no reference needed. Done on a pilot subset of vertices.
* **Convergence law.** Pilot errors at two sample counts give the slope α of
  ``error ∝ S^−α`` (clipped to [0.5, 1]: ½ for i.i.d. Monte Carlo, ~¾ for QMC with
  visibility edges), extrapolated to the requested S — or inverted for a target error.
* **Time.** Pilot bakes on the full scene (so BVH build and per-vertex set-up are included)
  give a linear model ``t = a + b·rays``; closest-hit rays (interreflection) are scaled by
  a measured closest-hit/occlusion cost ratio, plus the bounce operator's cost.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from . import adaptive, envmap, glossy, glossy_bounce, raytrace, sampling, sh, shading, transport
from .bake_input import BakeInput
from .settings import DEFAULTS
from .transport import DenseBounce


@dataclass
class Prediction:
    seconds: float
    rel_error: float
    rays: int
    slope: float
    pilot_vertices: int
    pilot_seconds: float
    pilot_errors: dict
    bounces: int = 0
    pilot_rays: int = 0  # rays the prediction itself traced (pilots and the throughput probe)

    def samples_for(self, target: float, samples: int) -> int:
        """Samples per vertex for a target relative error, from the fitted law."""
        if self.rel_error <= 0 or target <= 0:
            return 1
        return max(1, int(math.ceil(samples * (self.rel_error / target) ** (1.0 / self.slope))))

    def describe(self) -> str:
        err = "exact (no occlusion found)" if self.rel_error == 0 else f"±{100 * self.rel_error:.2g}%"
        text = f"predicted {self.seconds:.2g} s, {self.rays:,} rays, noise {err}"
        if self.bounces:
            text += f", ~{self.bounces} bounce(s)"
        return text


def pilot_indices(V: int, n: int, seed: int = 0) -> np.ndarray:
    """``n`` distinct vertex indices spread over the mesh (deterministic)."""
    if V <= n:
        return np.arange(V)
    return np.sort(np.random.default_rng(seed + 7919).choice(V, size=n, replace=False))


def _shade(T, light, rows):
    return shading.shade(T[rows], light)


def relative_rms(a, b) -> float:
    den = math.sqrt(float(np.mean(np.asarray(b, np.float64) ** 2)))
    return math.sqrt(float(np.mean((np.asarray(a) - np.asarray(b)) ** 2))) / den if den > 0 else 0.0


def _light_or_white(light, degree):
    K = sh.sh_count(degree)
    if light is None:
        return envmap.project_constant([1.0, 1.0, 1.0], degree)
    return sh.fit_coeffs(light, K)


def _inputs(verts, tris, normals, occluders, workers, inputs) -> BakeInput:
    return inputs if inputs is not None else BakeInput.build(verts, tris, normals, occluders, workers)


def two_seed_error(verts, tris, normals, rows, *, samples, degree, light=None, occluders=None,
                   seeds=(0, 1), sampler="qmc", workers=None, inputs=None, mode="SHADOWED"):
    """Noise of a shadowed (or glossy: its diffuse part, same rays) bake at ``samples`` on vertex
    ``rows`` from two seeds (:class:`PilotRun`)."""
    inp = _inputs(verts, tris, normals, occluders, workers, inputs)
    L = _light_or_white(light, degree)
    shaded, seconds, rays = [], [], 0
    for seed in seeds:
        t = time.perf_counter()
        res = transport.bake(inputs=inp, mode=mode, degree=degree, samples=samples, seed=seed,
                             vertices=rows, sampler=sampler, rays_per_chunk=max(samples, 8192))
        seconds.append(time.perf_counter() - t)
        rays = res.rays
        shaded.append(_shade(res.transport, L, rows))
    # RMS(a − b)/√2 relative to the level: a − mean(a, b) = (a − b)/2, hence the ×√2.
    err = relative_rms(shaded[0], 0.5 * (shaded[0] + shaded[1])) * math.sqrt(2.0)
    return PilotRun(err, seconds, rays, _blocked_share(res.transport, inp.valid, rows))


def _blocked_share(T, valid, rows) -> float:
    """The cosine-weighted share of the hemisphere that hits the scene, from the transport's
    constant term (``T_00`` over its unoccluded value): whatever rays the sampler chose."""
    usable = rows[valid[rows]]  # loose vertices: no normal, no transport
    open_00 = transport.unshadowed(np.array([[0.0, 0.0, 1.0]]), 0)[0, 0]
    return float(np.clip(1.0 - np.sum(T[usable, 0]) / max(usable.size * open_00, 1e-12), 0.0, 1.0))


@dataclass
class PilotRun:
    error: float  # relative RMS noise of one bake
    seconds: list  # wall time of each seeded run
    rays: int  # rays of one run
    blocked_fraction: float  # cosine-weighted share of the rows' hemispheres that the scene blocks


@dataclass
class Throughput:
    setup: float  # normals, edge scales, origins: everything before the first ray
    build: float  # embree BVH build
    occluded_rate: float  # rays/s
    closest_hit_rate: float  # rays/s
    rays: int = 0  # rays the probe traced


def measure_throughput(verts, tris, normals, occluders, rows, workers=None, rays: int | None = None,
                       inputs=None) -> Throughput:
    """The bake's fixed set-up (derived inputs, BVH build) and probed ray rates with ``rays``
    rays from ``rows``. The default probe is two batches per worker, so every worker traces
    as in a bake."""
    inp = _inputs(verts, tris, normals, occluders, workers, inputs)
    rays = rays or 2 * raytrace.worker_count(inp.workers) * raytrace.BATCH
    tracer = inp.tracer()
    per_vertex = max(1, rays // max(1, rows.size))
    local = sampling.cosine_fibonacci(per_vertex)
    frames = sampling.random_frames(inp.normals[rows], 0)
    dirs = (local @ frames.transpose(0, 2, 1)).reshape(-1, 3)
    origins = np.repeat(inp.origins[rows], per_vertex, axis=0)
    try:
        occ = hit = 0.0
        for _ in range(2):  # the better of two probes: the first can pay for warming up threads
            t = time.perf_counter()
            tracer.occluded(origins, dirs)
            occ = max(occ, len(dirs) / max(time.perf_counter() - t, 1e-9))
            t = time.perf_counter()
            tracer.intersect(origins, dirs)
            hit = max(hit, len(dirs) / max(time.perf_counter() - t, 1e-9))
    finally:
        inp.close()
    return Throughput(inp.seconds, inp.bvh_seconds or 0.0, occ, hit, 4 * len(dirs))


def pilot_budgets(samples: int) -> tuple:
    """The two budgets the prediction's pilots bake at: uniform QMC at (32, 128); for an adaptive
    bake, adaptive at ``samples/4`` and a quarter of that, both at least its minimum (its error
    law, slope ~1, holds from there)."""
    if not adaptive.uses_adaptive(samples):
        return (32, 128)
    high = max(2 * adaptive.MIN_SAMPLES, samples // 4)
    return (adaptive.MIN_SAMPLES, high) if high < 4 * adaptive.MIN_SAMPLES else (high // 4, high)


_GEMM_FLOPS = []


def _gemm_flops() -> float:
    """This machine's float32 matrix-product rate (FLOP/s), probed once (~10 ms)."""
    if not _GEMM_FLOPS:
        a = np.ones((1024, 1024), np.float32)
        b = np.ones((1024, 27), np.float32)
        a @ b
        t = time.perf_counter()
        for _ in range(5):
            a @ b
        _GEMM_FLOPS.append(5 * 2.0 * 1024 * 1024 * 27 / max(time.perf_counter() - t, 1e-9))
    return _GEMM_FLOPS[0]


def predict(verts=None, tris=None, normals=None, *, mode=DEFAULTS.mode, degree=DEFAULTS.degree,
            samples=DEFAULTS.samples, light=None, occluders=None, albedo=None, bounces=DEFAULTS.bounces,
            tolerance=DEFAULTS.tolerance, pilot_vertices=256,
            pilot_samples=None, workers=None, traced=None, throughput: Throughput | None = None,
            gemm_flops: float | None = None, inputs: BakeInput | None = None,
            budget_share: float = 1.0) -> Prediction:
    """Predicted time and noise of ``transport.bake`` with these arguments (see module doc).

    ``traced``: the vertices a plan traces (others are exact); the noise is then the RMS over
    all vertices, ``noise(traced) · √(traced / all)``. ``throughput`` / ``gemm_flops``: use
    these machine rates instead of probing them (tests of the cost model's arithmetic).
    ``inputs``: the bake's :class:`BakeInput` (with its occluders), shared instead of rebuilt.
    ``pilot_samples``: the two pilot budgets (default :func:`pilot_budgets`). ``budget_share``: the
    traced rows' mean rays over ``samples`` (:mod:`.ray_budgets`: bounce-only rows and texel points
    that share a texel trace fewer); it scales the rays and their time.
    """
    inp = _inputs(verts, tris, normals, occluders, workers, inputs)
    V, valid = inp.V, inp.valid
    glossy_bake = mode.upper() == "GLOSSY"  # its own uniform estimator (transport.effective_sampler)
    adaptive_bake = adaptive.uses_adaptive(samples) and not glossy_bake
    pilot_samples = pilot_samples or (pilot_budgets(samples) if not glossy_bake else (32, 128))
    n_all = int(valid.sum())
    candidates = np.flatnonzero(valid) if traced is None else np.asarray(traced, np.int64)
    n_valid = int(candidates.size)
    if mode.upper() == "UNSHADOWED" or n_valid == 0:
        return Prediction(1e-6 * V, 0.0, 0, 1.0, 0, 0.0, {})
    t0 = time.perf_counter()
    n_rows, probe = _prediction_work(n_valid, samples, pilot_samples, pilot_vertices, inp.workers)
    rows = candidates[pilot_indices(n_valid, n_rows)]
    errors, blocked, ray_share, pilot_rays = {}, 0.0, 1.0, 0
    for S in pilot_samples:
        run = two_seed_error(None, None, None, rows, samples=S, degree=degree, light=light, inputs=inp,
                             sampler="adaptive",  # uniform QMC where the bake is (below its minimum, glossy)
                             mode="GLOSSY" if glossy_bake else "SHADOWED")
        errors[S] = run.error
        pilot_rays += 2 * run.rays  # two seeds
        blocked = run.blocked_fraction
        ray_share = run.rays / max(rows.size * S, 1)  # adaptive bakes trace up to their budget
    s1, s2 = pilot_samples[0], pilot_samples[-1]
    e1, e2 = errors[s1], errors[s2]
    if e1 > 0 and e2 > 0 and s2 > s1:
        slope = float(np.clip(math.log(e1 / e2) / math.log(s2 / s1), 0.5, 1.5 if adaptive_bake else 1.0))
    else:
        slope = 0.75
    predicted_error = e2 * (samples / s2) ** (-slope) if e2 > 0 else 0.0
    predicted_error *= math.sqrt(n_valid / max(n_all, 1))
    tp = throughput or measure_throughput(None, None, None, None, rows, inputs=inp, rays=probe)
    interreflected = mode.upper() == "INTERREFLECTED"
    rate = tp.closest_hit_rate if interreflected else tp.occluded_rate
    if adaptive_bake:  # the bake's pilot rays at the mode's rate, its edge rays at the adaptive cost
        rays = int(round(n_valid * samples * min(1.0, ray_share) * budget_share))
        bake_pilot = int(round(n_valid * adaptive.pilot_size(samples) * budget_share))
        seconds = tp.setup + tp.build + bake_pilot / rate
        seconds += max(rays - bake_pilot, 0) * adaptive.RAY_COST / tp.occluded_rate
    else:
        rays = int(round(n_valid * samples * budget_share))
        seconds = tp.setup + tp.build + rays / rate * (glossy.ray_cost(degree) if glossy_bake else 1.0)
    n_bounces = 0
    if interreflected:
        n_bounces, bounce_seconds = _bounce_cost(V, rays, blocked, albedo=albedo, bounces=bounces,
                                                 tolerance=tolerance, degree=degree, samples=samples,
                                                 adaptive_bake=adaptive_bake, gemm_flops=gemm_flops)
        seconds += bounce_seconds
    prediction = Prediction(seconds, predicted_error, rays, slope, int(rows.size), time.perf_counter() - t0,
                            errors, n_bounces, pilot_rays + tp.rays)
    if glossy_bake and albedo is not None:  # bounced: the diffuse solution first (:mod:`.glossy_bounce`)
        diffuse = predict(mode="INTERREFLECTED", degree=degree, samples=samples, albedo=albedo,
                          bounces=max(bounces - 1, 1) if bounces else 0,  # the last bounce: the glossy rows' gather
                          tolerance=tolerance, pilot_vertices=pilot_vertices, traced=traced, throughput=tp,
                          gemm_flops=gemm_flops, inputs=inp, budget_share=budget_share)
        _add_bounced_glossy(prediction, diffuse, tp, degree)
        prediction.bounces = bounces or diffuse.bounces + 1
    return prediction


def _add_bounced_glossy(glossy_part: Prediction, diffuse: Prediction, tp: Throughput, degree: int) -> None:
    """A bounced glossy bake's cost: its diffuse interreflected pass, and glossy rays that find the
    closest hit and gather the light there (:func:`.glossy_bounce.ray_cost`) instead of occlusion."""
    glossy_rays = glossy_part.rays / tp.occluded_rate * glossy.ray_cost(degree)
    gathering = glossy_part.rays / tp.closest_hit_rate * glossy_bounce.ray_cost(degree)
    glossy_part.seconds += diffuse.seconds - tp.setup - tp.build + gathering - glossy_rays
    glossy_part.rays += diffuse.rays
    glossy_part.pilot_rays += diffuse.pilot_rays


def _bounce_cost(V: int, rays: int, blocked: float, *, albedo, bounces, tolerance, degree, samples,
                 adaptive_bake, gemm_flops) -> tuple:
    """``(bounces, seconds)`` an interreflected bake's bounce operator and series take."""
    rho = float(np.mean(np.clip(1.0 if albedo is None else albedo, 0, 1)))
    # each bounce adds about ρ × (the fraction of rays that hit the scene) of the last
    per_bounce = min(rho * blocked, 0.999)
    if bounces:
        n_bounces = bounces
    elif per_bounce <= tolerance:
        n_bounces = 1  # nothing to bounce from: the first bounce adds (almost) nothing
    else:
        n_bounces = int(min(32, math.ceil(math.log(tolerance) / math.log(per_bounce))))
    K3 = 3 * sh.sh_count(degree)
    if V <= DenseBounce.MAX_VERTICES:  # filling a V×V float32 matrix, then BLAS products
        flops = gemm_flops or _gemm_flops()
        seconds = V * V * 4 / 4e9 + n_bounces * 2.0 * V * V * K3 / flops  # zeroing + products
        return n_bounces, seconds + rays * blocked * 3 * 5e-8  # scattering the hits (cache-missing)
    # the block product of prt_addon.bounce: building its blocks, then a product per bounce
    gather = transport.gather_rays(samples, "adaptive" if adaptive_bake else "qmc")
    # ~1.5 entries per blocked gather ray: a hit's 3 corners, half shared with other hits
    # (measured 405 per row on Suzanne + floor at 2,048 samples, predicted 390)
    entries = V * min(1.5 * gather * blocked, V)
    return n_bounces, entries * (4e-8 + n_bounces * K3 * 4e-10)


PREDICTION_SHARE = 0.02  # of the bake's full budget (vertices × samples): ≤ 5% of any bake that traces
#                          at least its adaptive pilot (40% of the budget); half probe, half error pilots
MIN_PILOT_ROWS = 32  # the error pilots' fewest rows (small meshes: the prediction is cheap anyway)


def _prediction_work(n_valid: int, samples: int, pilot_samples, pilot_vertices: int, workers) -> tuple:
    """``(error pilot rows, rays per rate probe)`` within :data:`PREDICTION_SHARE` of the bake's
    budget: half for the error pilots (two seeds at each pilot budget), half for the rate probe
    (it traces 4 × its rays) — but one batch per worker at least: fewer leave workers idle and
    measure one thread's rate, not the pool's."""
    budget = PREDICTION_SHARE * n_valid * samples
    rows = int(np.clip(budget / 2 / (2 * sum(pilot_samples)), MIN_PILOT_ROWS, pilot_vertices))
    least = raytrace.worker_count(workers) * raytrace.BATCH
    return rows, int(np.clip(budget / 8, least, 2 * least))


COST_PILOT = 64  # directions per sampled vertex of the cost pilot
COST_VERTICES = 4096  # vertices it samples at most (the others take their nearest sample's cost)
EDGE_FILL = 0.6  # share of its edge budget a vertex with edges traces (measured 0.63–0.72: Suzanne on a floor)
DENSE_RAY_COST = 0.6  # a ray among the scene's geometry over one that escapes (shard times, bench_shards.py)
GATHER_HIT_COST = 6.0  # interreflected: a pilot ray's recorded hit (closest hit, 3 entries, coalescing)


def vertex_costs(inputs: BakeInput, rows, *, samples: int, mode: str, seed: int = 0) -> np.ndarray:
    """Predicted relative time to trace each of ``rows`` (to balance shards). Uniform sampling
    costs every vertex the same. The adaptive sampler traces its pilot everywhere, and a vertex
    whose pilot sees an edge takes the finest level that fits its budget — so it traces about
    :data:`EDGE_FILL` of the rest whatever the edges' share: ``N0 + RAY_COST · EDGE_FILL ·
    (samples − N0)`` where a small pilot sees both sky and geometry, ``N0`` where it sees one of
    them only; and a ray costs ``1 + DENSE_RAY_COST · (1 − v)`` for a vertex that sees ``v`` of
    its sky (rays among geometry traverse more of it); an interreflected bake's pilot records
    each hit, :data:`GATHER_HIT_COST` more per blocked pilot ray. ``v`` comes from a small pilot at up to
    :data:`COST_VERTICES` vertices spread along ``rows`` (neighbouring rows are neighbours on the
    mesh), each standing for the rows around it. Deterministic."""
    rows = np.asarray(rows, np.int64)
    if mode.upper() == "GLOSSY" or not adaptive.uses_adaptive(samples) or rows.size == 0:
        return np.ones(rows.size)
    picks = np.unique(np.linspace(0, rows.size - 1, min(rows.size, COST_VERTICES)).round().astype(np.int64))
    res = transport.bake(inputs=inputs, mode="SHADOWED", degree=0, samples=COST_PILOT, seed=seed,
                         vertices=rows[picks], sampler="qmc")
    open_00 = transport.unshadowed(np.array([[0.0, 0.0, 1.0]]), 0)[0, 0]
    seen = np.clip(np.asarray(res.transport, np.float64)[rows[picks], 0] / open_00, 0.0, 1.0)
    n0 = adaptive.pilot_size(samples)
    edges = (seen > 0.5 / COST_PILOT) & (seen < 1.0 - 0.5 / COST_PILOT)
    sampled = (n0 + adaptive.RAY_COST * EDGE_FILL * (samples - n0) * edges) * (1.0 + DENSE_RAY_COST * (1.0 - seen))
    if mode.upper() == "INTERREFLECTED":  # its pilot gathers: each blocked pilot ray records a hit
        sampled += n0 * GATHER_HIT_COST * (1.0 - seen)
    nearest = np.clip(np.searchsorted((picks[1:] + picks[:-1]) / 2.0, np.arange(rows.size)), 0, picks.size - 1)
    return sampled[nearest]


def estimate_error(result, verts=None, tris=None, normals=None, *, light=None, occluders=None,
                   pilot_vertices=256, workers=None, traced=None, inputs=None, pilot=None,
                   shown: int | None = None, traced_count: int | None = None) -> float:
    """Error estimate of a finished bake: re-bake a pilot subset with another seed, compare.

    For interreflected bakes this measures the direct (shadowed) part, whose rays are the
    same; the bounces average many rays per vertex and add less noise. ``inputs``: the bake's
    own :class:`BakeInput` (its tracer is reused). ``pilot``: the :class:`NoisePilot` of those
    rows traced already (a sharded bake's parts carry theirs): then no ray is traced here.
    ``shown``: the rows the RMS runs over (default: every valid row); untraced ones are exact.
    ``traced_count``: how many of them are traced (default: the candidates — a bake's reduced
    rows, whose shown noise is a full row's, are traced but not candidates).
    """
    if result.mode == "UNSHADOWED":
        return 0.0
    inp = _inputs(verts, tris, normals, occluders, workers, inputs)
    candidates = noise_candidates(inp, traced)
    if candidates.size == 0:
        return 0.0
    rows = noise_rows(candidates, pilot_vertices)
    if pilot is None or not np.array_equal(pilot.rows, rows):
        pilot = trace_noise_pilot(result, inp, rows)
    L = _light_or_white(light, result.degree)
    a, b = shading.shade(pilot.first, L), shading.shade(pilot.second, L)
    traced_rows = candidates.size if traced_count is None else traced_count
    share = math.sqrt(traced_rows / max(int(inp.valid.sum()) if shown is None else shown, 1))
    return relative_rms(a, 0.5 * (a + b)) * math.sqrt(2.0) * share


@dataclass
class NoisePilot:
    """The noise estimate's rows and their (direct, diffuse) transport at the bake's seed and the
    next: all :func:`estimate_error` needs besides the light."""

    rows: np.ndarray  # (P,) int64
    first: np.ndarray  # (P, K)
    second: np.ndarray  # (P, K)


def noise_candidates(inputs: BakeInput, traced=None) -> np.ndarray:
    """The vertices the noise estimate draws from: the plan's traced ones, else every valid one."""
    return np.flatnonzero(inputs.valid) if traced is None else np.asarray(traced, np.int64)


NOISE_SHARE = 0.05  # the noise estimate re-bakes ≤ this share of the traced rows (once: the seed's own
MIN_NOISE_ROWS = 128  # are the bake's, or its direct pass's) — but never fewer rows than this


def noise_rows(candidates, pilot_vertices: int = 256) -> np.ndarray:
    """The rows the noise estimate re-bakes: a deterministic spread over the traced ``candidates``,
    :data:`NOISE_SHARE` of them between :data:`MIN_NOISE_ROWS` and ``pilot_vertices``."""
    candidates = np.asarray(candidates, np.int64)
    count = int(np.clip(NOISE_SHARE * candidates.size, MIN_NOISE_ROWS, max(pilot_vertices, MIN_NOISE_ROWS)))
    return candidates[pilot_indices(candidates.size, count)]


def trace_noise_pilot(result, inputs: BakeInput, rows) -> NoisePilot:
    """Trace ``rows`` (all, or a shard's share of :func:`noise_rows`) at the bake's settings with the
    next seed — and at its own seed where the result holds no direct transport (interreflected)."""
    rows = np.asarray(rows, np.int64)
    kw = dict(inputs=inputs, mode="GLOSSY" if result.mode == "GLOSSY" else "SHADOWED", degree=result.degree,
              samples=result.samples, vertices=rows, rays_per_chunk=max(result.samples, 8192),
              sampler=result.sampler)
    if result.direct is not None:  # the direct transport the bounces started from (a bounced glossy bake:
        first = result.direct[rows]  # its shadowed diffuse part): the re-bake's very numbers
    elif result.mode in ("SHADOWED", "GLOSSY"):  # the bake's own rows (glossy: its diffuse part, same rays)
        first = np.asarray(result.transport, np.float64)[rows]
    elif result.transport.ndim == 2:  # an interreflected direct pass: the re-bake's very numbers
        first = result.transport[rows]
    else:
        first = transport.bake(seed=result.seed, **kw).transport[rows]
    second = transport.bake(seed=result.seed + 1, **kw).transport[rows]
    return NoisePilot(rows, first, second)
