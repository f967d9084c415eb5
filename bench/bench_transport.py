"""Transport bake speed, printed side by side in one run (a benchmark, not a test).

1. Shadowed bake (uniform QMC) rays/s vs raw embreex occlusion rays/s on the same mesh and the
   same rays (same thread pool for both): target ratio ≥ 0.95; and the same rays traced raw in
   direction-major order (coherent) vs the bake's vertex-major order.
2. ~8k-vertex Suzanne at 10,000 samples per vertex (GAMES202's nori precompute: ~78 s
   single-threaded here): target ≤ 8 s.
3. Interreflection, 3 bounces at 1,000 samples (the reference: 511 s for 2 bounces): ≤ 5 s.
4. Equal error: rays per vertex and seconds to 0.1% shading error, adaptive vs uniform QMC
   (the study's Suzanne level 1 on a plane under courtyard.exr, degree 2, against a 65,536-sample
   reference on 512 vertices), and the adaptive bake's cost per traced ray over uniform QMC's
   (:data:`prt_addon.adaptive.RAY_COST` models it).
5. The seed's C++ (GAMES202 nori precompute; its single-threaded figures measured on this
   machine on another day, issue 38: :data:`SEED_CPP`) beside ours at its error levels, as ratios
   of CPU time at equal error, one thread and all threads: ours re-measured on the same 7,958-vertex
   Suzanne, under courtyard.exr (its cubemap is not here). Goal (issue 38): ≥ 100× on one thread.
"""

from __future__ import annotations

import argparse
import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from common import suzanne_on_plane, timed


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="fewer samples (smoke run)")
    args = ap.parse_args()
    (mv, mt), (pv, pt) = suzanne_on_plane(2)
    from embreex import rtcore_scene
    from embreex.mesh_construction import TriangleMesh

    from prt_addon import raytrace, sampling, transport

    print(f"mesh: Suzanne level 2, {mv.shape[0]} vertices, {mt.shape[0]} triangles; "
          f"plane {pv.shape[0]} vertices as occluder; {os.cpu_count()} threads")
    occluders = pv[pt]
    S = 1000 if args.quick else 10_000

    # 1. same rays: build them exactly as the bake does, then trace them raw.
    n, _ = transport.vertex_normals(mv, mt)
    frames = sampling.random_frames(n, 0)
    local = sampling.cosine_fibonacci(1000)
    dirs = (local @ frames.transpose(0, 2, 1)).reshape(-1, 3).astype(np.float32)
    origins = raytrace.offset_origins(mv, n, raytrace.edge_scale(mv, mt))
    origins = np.repeat(origins, 1000, axis=0).astype(np.float32)
    scene = rtcore_scene.EmbreeScene()
    TriangleMesh(scene, np.concatenate([mv[mt], occluders]).astype(np.float32))
    batch = raytrace.BATCH
    spans = [(a, min(a + batch, len(dirs))) for a in range(0, len(dirs), batch)]
    with ThreadPoolExecutor(os.cpu_count()) as pool:
        def raw():
            def occlude(ab):
                return scene.run(origins[ab[0]:ab[1]], dirs[ab[0]:ab[1]], query="OCCLUDED")
            return list(pool.map(occlude, spans))
        t_raw, _ = timed(raw, 3)
        per = 1000 * (batch // 1000)  # whole vertices per item, their rays direction-major
        coherent = [(o.reshape(-1, 1000, 3).transpose(1, 0, 2).reshape(-1, 3).copy(),
                     d.reshape(-1, 1000, 3).transpose(1, 0, 2).reshape(-1, 3).copy())
                    for o, d in ((origins[a:a + per], dirs[a:a + per]) for a in range(0, len(dirs), per))]
        t_coh, _ = timed(lambda: list(pool.map(lambda od: scene.run(*od, query="OCCLUDED"), coherent)), 3)
    t_bake, res = timed(lambda: transport.bake(mv, mt, mode="SHADOWED", degree=2, samples=1000,
                                               occluders=occluders, sampler="qmc"), 3)
    raw_rate, bake_rate = len(dirs) / t_raw, res.rays / t_bake
    print(f"[1] {len(dirs):,} rays: raw embreex {raw_rate / 1e6:.2f} M rays/s, shadowed bake "
          f"{bake_rate / 1e6:.2f} M rays/s, ratio {bake_rate / raw_rate:.3f} (target ≥ 0.95); the same rays "
          f"direction-major: {len(dirs) / t_coh / 1e6:.2f} M rays/s ({t_raw / t_coh:.2f}× the vertex-major rate)")

    # 2. the GAMES202 precompute's workload
    t, res = timed(lambda: transport.bake(mv, mt, mode="SHADOWED", degree=2, samples=S, occluders=occluders,
                                          sampler="qmc"))
    print(f"[2] shadowed, {S:,} samples/vertex, degree 2: {t:.2f} s ({res.rays / t / 1e6:.2f} M rays/s; "
          f"target ≤ 8 s at 10,000; the nori reference ~78 s)")

    # 3. interreflection, plane and Suzanne both receivers so light bounces between them
    allv = np.vstack([mv, pv])
    allt = np.vstack([mt, pt + len(mv)])
    t, res = timed(lambda: transport.bake(allv, allt, mode="INTERREFLECTED", degree=2, samples=1000,
                                          bounces=3, albedo=0.8))
    print(f"[3] interreflected, 3 bounces, 1,000 samples, {allv.shape[0]} vertices: {t:.2f} s "
          f"(target ≤ 5 s; the reference 511 s for 2 bounces); bounce energy "
          f"{', '.join(f'{e:.3f}' for e in res.bounce_energy)}")
    equal_error(args.quick)
    seed_comparison(args.quick)


SEED_CPP = ((1000, 0.00824, 17.8), (2000, 0.00454, 34.6), (10000, 0.00118, 160.0), (20000, 0.00066, 307.0))
"""The seed's C++ (the public GAMES202 homework-2 precompute, build-only patches, its algorithm
untouched): samples, error against a 65,536-sample bake it converges to, single-threaded seconds —
measured on this machine on another day (issue 38), on the same 7,958-vertex Suzanne under the
GraceCathedral cubemap, shadowed, degree 2."""


def courtyard(degree=2):
    from pathlib import Path

    import bpy

    from prt_addon import envmap

    folder = Path(bpy.utils.system_resource("DATAFILES", path="studiolights/world"))
    return envmap.project_equirect(envmap.load_image(folder / "courtyard.exr").pixels, degree)


def samples_for_errors(v, t, light, occluders, rows, targets, sampler, quick):
    """Per target error, (rays per vertex, samples) from a sweep on ``rows`` against a 65,536-sample
    reference: the nearest sweep point, then the fitted law."""
    from prt_addon import estimate, shading, transport

    ref = transport.bake(v, t, mode="SHADOWED", degree=2, samples=16384 if quick else 65536, seed=101,
                         vertices=rows, sampler="qmc", occluders=occluders)
    s_ref = shading.shade(ref.transport[rows], light)
    pts = []
    for S in (256, 1024, 4096, 16384):
        res = transport.bake(v, t, mode="SHADOWED", degree=2, samples=S, seed=1, vertices=rows, sampler=sampler,
                             occluders=occluders)
        pts.append((S, res.rays / rows.size, estimate.relative_rms(shading.shade(res.transport[rows], light), s_ref)))
    S_, rays, err = map(np.array, zip(*pts))
    slope = -np.polyfit(np.log(rays), np.log(err), 1)[0]
    out = []
    for target in targets:
        k = int(np.argmin(np.abs(np.log(err / target))))
        per_vertex = rays[k] * (err[k] / target) ** (1 / slope)
        out.append((per_vertex, max(1, int(round(S_[k] * per_vertex / rays[k])))))
    print(f"    {sampler:8s}: errors {', '.join(f'{e:.3%}' for e in err)} at "
          f"{', '.join(f'{r:,.0f}' for r in rays)} rays/vertex")
    return out


def equal_error(quick: bool):
    """[4] and [5]: see the module doc."""
    import bpy
    from bpy_scenes import add_mesh, smooth_suzanne, world_triangles

    from prt_addon import adaptive, estimate, transport

    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    plane = add_mesh("grid", x_subdivisions=24, y_subdivisions=24, size=5)  # the study's scene
    v, t, _ = world_triangles([smooth_suzanne(1), plane])
    light, rows = courtyard(), estimate.pilot_indices(len(v), 512)
    found = {}
    for sampler in ("adaptive", "qmc"):
        (per_vertex, samples), = samples_for_errors(v, t, light, None, rows, [1e-3], sampler, quick)
        secs, full = timed(lambda samples=samples, sampler=sampler: transport.bake(
            v, t, mode="SHADOWED", degree=2, samples=samples, seed=1, sampler=sampler), 3)
        found[sampler] = (per_vertex, secs, full.rays, samples)
    (ar, asec, arays, a_samples), (qr, qsec, qrays, _) = found["adaptive"], found["qmc"]
    pilot = len(v) * adaptive.pilot_size(a_samples)
    cost = ((asec * qrays / qsec) - pilot) / max(arays - pilot, 1)
    print(f"[4] 0.1% error, the study's Suzanne on a plane ({len(v)} vertices) under courtyard: adaptive "
          f"{ar:,.0f} rays/vertex in {asec:.2f} s, uniform QMC {qr:,.0f} in {qsec:.2f} s: rays ratio "
          f"{ar / qr:.2f} (target ≤ 0.33), time ratio {asec / qsec:.2f}; an edge ray costs {cost:.2f}× a "
          f"uniform ray (RAY_COST = {adaptive.RAY_COST})")


def seed_comparison(quick: bool):
    """[5]: the seed's C++ figures beside ours at its error levels (Suzanne level 2; ours under
    courtyard.exr: GraceCathedral is not here), as ratios of CPU time at equal error — ours on one
    thread, and on all threads (their CPU time summed, and the wall time); and ours before the
    adaptive sampler traced its horizon band (``HORIZON = 0``) beside it, in the same run."""
    from prt_addon import adaptive, estimate

    (mv, mt), (pv, pt) = suzanne_on_plane(2)
    light, rows, occluders = courtyard(), estimate.pilot_indices(len(mv), 512), pv[pt]
    targets = [e for _, e, _ in SEED_CPP]
    print(f"[5] equal error with the seed's C++ (its figures: one thread, under its cubemap, measured on another "
          f"day — this machine's speed varies up to 2× from day to day, so these ratios are ±2×; ours under "
          f"courtyard.exr, Suzanne level 2, {len(mv)} vertices, the plane as occluder):")
    ours = {}
    for label, horizon in (("before (no horizon band)", 0.0), ("now", adaptive.HORIZON)):
        with _horizon(adaptive, horizon):
            per = samples_for_errors(mv, mt, light, occluders, rows, targets, "adaptive", quick)
            ours[label] = [(rays, samples, _cpu_seconds(mv, mt, occluders, samples)) for rays, samples in per]
    for k, (seed_samples, err, seed_seconds) in enumerate(SEED_CPP):
        rays, _, (one, all_wall, all_cpu) = ours["now"][k]
        before = ours["before (no horizon band)"][k][2][0]
        print(f"    {err:.3%}: seed {seed_samples:,} samples {seed_seconds:.1f} s; ours {rays:,.0f} rays/vertex — one "
              f"thread {one:.2f} s ({seed_seconds / one:.0f}× less CPU time; before the horizon band {before:.2f} s, "
              f"{before / one:.2f}× as long), all threads {all_wall:.2f} s wall, {all_cpu:.2f} s CPU "
              f"({seed_seconds / all_cpu:.0f}× less CPU, {seed_seconds / all_wall:.0f}× sooner)")


class _horizon:
    """``with _horizon(adaptive, h)``: the adaptive sampler's horizon band at ``h`` (tables rebuilt), then back."""

    def __init__(self, module, value):
        self.module, self.value = module, value

    def __enter__(self):
        self.saved, self.module.HORIZON = self.module.HORIZON, self.value
        self.module.tables.cache_clear()

    def __exit__(self, *exc):
        self.module.HORIZON = self.saved
        self.module.tables.cache_clear()


def _cpu_seconds(mv, mt, occluders, samples):
    """(one thread's seconds, all threads' wall seconds, all threads' CPU seconds) of a shadowed bake."""
    import time

    from prt_addon import transport

    runs = {}
    for workers in (1, None):
        wall, cpu = time.perf_counter(), time.process_time()
        transport.bake(mv, mt, mode="SHADOWED", degree=2, samples=samples, seed=1, occluders=occluders,
                       workers=workers)
        runs[workers] = (time.perf_counter() - wall, time.process_time() - cpu)
    return runs[1][0], runs[None][0], runs[None][1]


if __name__ == "__main__":
    main()
