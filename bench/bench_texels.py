"""Texel bake speed, printed side by side in one run (a benchmark, not a test).

A 4-vertex floor (two triangles, UV = the square) baked per texel under Suzanne level 2:
1. the texel bake's rays/s vs raw embreex occlusion on the same rays (same thread pool):
   target ratio ≥ 0.85;
2. what the texel steps around the rays cost: placement (rasterise, positions, normals), the
   back-face probes, and completion (resolve, fill, seams), beside the ray time.
"""

from __future__ import annotations

import argparse
import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from common import suzanne_on_plane, timed


def floor_points(R: int):
    from prt_addon import texels

    verts = np.array([[-2.0, -2.0, 0.0], [2.0, -2.0, 0.0], [2.0, 2.0, 0.0], [-2.0, 2.0, 0.0]])
    tris = np.array([[0, 1, 2], [0, 2, 3]])
    tri_uv = (verts[tris][..., :2] + 2.0) / 4.0
    pts = texels.rasterize(tri_uv, R, R)
    pos, normals = texels.surface(pts, verts, tris, np.tile([0.0, 0.0, 1.0], (2, 3, 1)))
    scale = texels.texel_size(pts, verts, tris, tri_uv)
    return verts, tris, tri_uv, pts, pos, normals, scale


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--resolution", type=int, default=256)
    ap.add_argument("--samples", type=int, default=512)
    args = ap.parse_args()
    (mv, mt), _ = suzanne_on_plane(2)
    from embreex import rtcore_scene
    from embreex.mesh_construction import TriangleMesh

    from prt_addon import sampling, seams, texels, transport
    from prt_addon.bake_input import BakeInput

    R, S = args.resolution, args.samples
    t_place, (verts, tris, tri_uv, pts, pos, normals, scale) = timed(lambda: floor_points(R))
    V = verts.shape[0]
    allv = np.vstack([verts, pos])
    inputs = BakeInput.build(allv, tris, np.vstack([np.tile([0, 0, 1.0], (V, 1)), normals]), mv[mt],
                             scale=np.r_[np.zeros(V), scale])
    rows = np.arange(V, V + pts.P)
    print(f"floor {R}×{R} texels → {pts.P:,} points; Suzanne level 2 ({mt.shape[0]:,} triangles) above; "
          f"{S} samples; {os.cpu_count()} threads")
    t_bake, res = timed(lambda: transport.bake(inputs=inputs, mode="SHADOWED", degree=2, samples=S,
                                               vertices=rows), 3)
    # the same rays, built as the bake builds them, traced raw
    frames = sampling.random_frames(inputs.normals[rows], 0, indices=rows)
    local = sampling.cosine_fibonacci(S).astype(np.float32)
    dirs = (local @ frames.transpose(0, 2, 1).astype(np.float32)).reshape(-1, 3)
    origins = np.repeat(inputs.origins[rows], S, axis=0)
    scene = rtcore_scene.EmbreeScene()
    TriangleMesh(scene, np.concatenate([(allv - inputs.centre)[tris], mv[mt] - inputs.centre]).astype(np.float32))
    spans = [(a, min(a + (1 << 17), len(dirs))) for a in range(0, len(dirs), 1 << 17)]
    with ThreadPoolExecutor(os.cpu_count()) as pool:
        def raw():
            return list(pool.map(lambda ab: scene.run(origins[ab[0]:ab[1]], dirs[ab[0]:ab[1]], query="OCCLUDED"),
                                 spans))
        t_raw, _ = timed(raw, 3)
    raw_rate, bake_rate = len(dirs) / t_raw, res.rays / t_bake
    print(f"[1] {len(dirs):,} rays: raw embreex {raw_rate / 1e6:.2f} M rays/s, texel bake {bake_rate / 1e6:.2f} "
          f"M rays/s, ratio {bake_rate / raw_rate:.3f} (target ≥ 0.85)")
    t_probe, _ = timed(lambda: texels.backfacing(inputs.tracer(), inputs.scene_face_normals(), inputs.origins[rows],
                                                 inputs.normals[rows]))

    def complete():
        flat, known = texels.resolve(res.transport[rows], pts)
        img = texels.fill(flat.reshape(R, R, -1), known.reshape(R, R))
        one, two = seams.find(tris, tri_uv, np.tile([0.0, 0.0, 1.0], (2, 3, 1)), R, R)
        return seams.stitch(img, known.reshape(R, R), one, two)
    t_complete, _ = timed(complete)
    inputs.close()
    print(f"[2] placement {t_place:.2f} s, back-face probes ({texels.PROBES} rays/point) {t_probe:.2f} s, "
          f"completion {t_complete:.2f} s, beside the bake's {t_bake:.2f} s of rays")


if __name__ == "__main__":
    main()
