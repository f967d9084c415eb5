"""Planned vs brute-force bakes on the reference scenes: same result, time saved (printed)."""

from __future__ import annotations

import time

import numpy as np
from meshes import grid_plane, uv_sphere

from prt_addon import envmap, planning, shading, transport

WHITE = envmap.project_constant([1, 1, 1], 2)


def run(name, receivers, occluders, samples=1024):
    verts = np.vstack([r.verts for r in receivers])
    offs = np.cumsum([0] + [len(r.verts) for r in receivers])[:-1]
    tris = np.vstack([r.tris + o for r, o in zip(receivers, offs)])
    occ_all = np.concatenate([o.triangles for o in occluders]) if occluders else None
    t = time.perf_counter()
    full = transport.bake(verts, tris, mode="SHADOWED", degree=2, samples=samples, occluders=occ_all)
    t_full = time.perf_counter() - t
    t = time.perf_counter()
    plan = planning.make_plan(receivers, occluders, mode="SHADOWED", degree=2, samples=samples)
    kept = [o.triangles for o in occluders if o.name in plan.occluders]
    res = transport.bake(verts, tris, mode="SHADOWED", degree=2, samples=samples, vertices=plan.traced,
                         occluders=np.concatenate(kept) if kept else None)
    t_plan = time.perf_counter() - t
    err = np.abs(shading.shade(res.transport, WHITE) - shading.shade(full.transport, WHITE)).max()
    print(f"{name:28s} brute force {t_full:6.2f} s {full.rays:>12,} rays | planned {t_plan:6.2f} s "
          f"{res.rays:>12,} rays | saved {100 * (1 - t_plan / t_full):5.1f}% | max |Δ| {err:.1e}")


def main():
    R = planning.Receiver
    run("convex sphere", [R("Sphere", *uv_sphere(96, 192))], [])
    pv, pt = grid_plane(10.0, 80)
    run("sphere over plane", [R("Plane", pv, pt), R("Sphere", *uv_sphere(64, 128, center=(0, 0, 2)))], [])
    far = uv_sphere(64, 128, radius=1.0, center=(40, 0, -20))
    run("plane + distant occluder", [R("Plane", pv, pt)], [planning.Occluder("Far", far[0][far[1]])])
    run("bowl", [R("Bowl", *uv_sphere(96, 192, inward=True, z_max=0.3))], [])


if __name__ == "__main__":
    main()
