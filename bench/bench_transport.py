"""Transport bake speed, printed side by side in one run (a benchmark, not a test).

1. Shadowed bake rays/s vs raw embreex occlusion rays/s on the same mesh and the same rays
   (same thread pool for both): target ratio ≥ 0.85.
2. ~8k-vertex Suzanne at 10,000 samples per vertex (GAMES202's nori precompute: ~78 s
   single-threaded here): target ≤ 8 s.
3. Interreflection, 3 bounces at 1,000 samples (the reference: 511 s for 2 bounces): ≤ 5 s.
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
    t_bake, res = timed(lambda: transport.bake(mv, mt, mode="SHADOWED", degree=2, samples=1000,
                                               occluders=occluders), 3)
    raw_rate, bake_rate = len(dirs) / t_raw, res.rays / t_bake
    print(f"[1] {len(dirs):,} rays: raw embreex {raw_rate / 1e6:.2f} M rays/s, shadowed bake "
          f"{bake_rate / 1e6:.2f} M rays/s, ratio {bake_rate / raw_rate:.3f} (target ≥ 0.85)")

    # 2. the GAMES202 precompute's workload
    t, res = timed(lambda: transport.bake(mv, mt, mode="SHADOWED", degree=2, samples=S, occluders=occluders))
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


if __name__ == "__main__":
    main()
