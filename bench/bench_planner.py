"""Planned vs brute-force bakes on the reference scenes: same result, time saved (printed).

Also: scenes where little is provable (issue 25: the planner must cost ≤ 5% there), bowls of
10k–100k vertices (no cliff at any size), and the measured time of one proof work unit against
one traced ray (:data:`prt_addon.planning.WORK_PER_RAY` assumes 1).

    PYTHONPATH=.:tests:scripts .venv/bin/python bench/bench_planner.py [--samples 256]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from meshes import grid_plane, uv_sphere

from prt_addon import envmap, planning, raytrace, shading, tangent_proof, transport
from prt_addon.bake_input import BakeInput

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
    inputs = BakeInput.build(verts, tris)  # as the operator does: the plan and the bake share them
    t_inputs = time.perf_counter() - t
    plan = planning.make_plan(receivers, occluders, mode="SHADOWED", degree=2, samples=samples, inputs=inputs)
    t_planner = time.perf_counter() - t - t_inputs
    kept = [o.triangles for o in occluders if o.name in plan.occluders]
    res = transport.bake(mode="SHADOWED", degree=2, samples=samples, vertices=plan.traced,
                         inputs=inputs.with_occluders(np.concatenate(kept) if kept else None))
    t_plan = time.perf_counter() - t
    err = np.abs(shading.shade(res.transport, WHITE) - shading.shade(full.transport, WHITE)).max()
    print(f"{name:28s} brute force {t_full:6.2f} s {full.rays:>12,} rays | planned {t_plan:6.2f} s "
          f"{res.rays:>12,} rays (planner {t_planner:5.2f} s = {100 * t_planner / t_full:4.1f}%) | saved "
          f"{100 * (1 - t_plan / t_full):5.1f}% | max |Δ| {err:.1e}", flush=True)


def work_per_ray(samples):
    """Seconds per proof work unit (an open sphere cap, the proof run in full) over seconds per
    traced ray (the same vertices, shadowed): the ratio WORK_PER_RAY stands for."""
    v, t = uv_sphere(64, 128, z_max=0.9)
    n, _ = transport.vertex_normals(v, t, None)
    eps = 0.5 * raytrace.OFFSET_FRACTION * raytrace.edge_scale(v, t)
    work = tangent_proof.Work()
    start = time.perf_counter()
    tangent_proof.reaches(tangent_proof.Tree.build(v), v, n, eps, work=work)
    per_work = (time.perf_counter() - start) / work.total
    start = time.perf_counter()
    res = transport.bake(v, t, mode="SHADOWED", degree=2, samples=samples)
    per_ray = (time.perf_counter() - start) / res.rays
    print(f"one proof work unit = {per_work / per_ray:.2f} rays ({1e9 * per_work:.0f} ns vs {1e9 * per_ray:.0f} ns)")


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--samples", type=int, default=1024)
    samples = parser.parse_args().samples
    R = planning.Receiver
    run("convex sphere", [R("Sphere", *uv_sphere(96, 192))], [], samples)
    pv, pt = grid_plane(10.0, 80)
    run("sphere over plane", [R("Plane", pv, pt), R("Sphere", *uv_sphere(64, 128, center=(0, 0, 2)))], [], samples)
    far = uv_sphere(64, 128, radius=1.0, center=(40, 0, -20))
    run("plane + distant occluder", [R("Plane", pv, pt)], [planning.Occluder("Far", far[0][far[1]])], samples)
    run("bowl", [R("Bowl", *uv_sphere(96, 192, inward=True, z_max=0.3))], [], samples)
    big_v, big_t = grid_plane(10.0, 223)
    run("sphere + plane, 2 × 50k", [R("Plane", big_v, big_t), R("Sphere", *uv_sphere(158, 316, center=(0, 0, 2)))],
        [], samples)
    run("2 bowls of 50k", [R(f"Bowl {i}", *uv_sphere(158, 316, inward=True, z_max=0.3, center=(3 * i, 0, 0)))
                           for i in range(2)], [], samples)
    for lat in (71, 122, 172, 175, 225):  # ≈ 10k, 30k, 59k, 61k, 100k vertices
        bowl = uv_sphere(lat, 2 * lat, inward=True, z_max=0.3)
        run(f"bowl of {len(bowl[0]):,}", [R("Bowl", *bowl)], [], samples)
    work_per_ray(samples)


if __name__ == "__main__":
    main()
