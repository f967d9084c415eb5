"""An interior (issue 38): a closed room with a window, the room unselected, two objects baked
interreflected — what the room's bounce nodes cost at their own ray budget, and what it does to
the baked objects' shading.

For each budget (rays per bounce-only point: the bake's samples, then ½, ¼, ⅛ of them): the bake
time (the faster of two runs), its rays, and the error of the baked objects' shading under a white sky against a
reference (the full budget at 4× the samples), beside the full-budget bake's own error against
it — the budget may cost only a small part of the noise the bake already has. And baking the
room itself (selected) for comparison. Side by side in one run.

    PYTHONPATH=.:tests:scripts .venv/bin/python bench/bench_interior.py [--samples 1024]
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def room(bpy, size=4.0, height=3.0):
    """A box room seen from inside (faces inward) with one side wall open as a window."""
    import bmesh

    mesh = bpy.data.meshes.new("Room")
    bm = bmesh.new()
    bmesh.ops.create_cube(bm, size=1.0)
    bmesh.ops.scale(bm, vec=(size, size, height), verts=bm.verts)
    bmesh.ops.translate(bm, vec=(0, 0, height / 2), verts=bm.verts)
    window = [f for f in bm.faces if f.normal.x > 0.9]
    bmesh.ops.delete(bm, geom=window, context="FACES_ONLY")
    bmesh.ops.reverse_faces(bm, faces=bm.faces[:])
    bmesh.ops.subdivide_edges(bm, edges=bm.edges[:], cuts=24, use_grid_fill=True)
    bm.to_mesh(mesh)
    bm.free()
    obj = bpy.data.objects.new("Room", mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def scene(bpy):
    from bpy_scenes import add_mesh, smooth_suzanne, uniform_world

    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    uniform_world(bpy.context.scene)
    walls = room(bpy)
    monkey = smooth_suzanne(1, location=(-0.8, 0.0, 0.6))
    ball = add_mesh("uv_sphere", radius=0.5, location=(0.8, 0.3, 0.5), segments=48, ring_count=24)
    return walls, [monkey, ball]


def bake(bpy, addon, objects, samples: int, budget: int | None):
    """``(shading of the baked objects' rows under a white sky, seconds, rays, bounce-only rows)``."""
    cfg = addon.settings.check(dict(mode="INTERREFLECTED", samples=samples, bounces=3))
    job, params, _ = addon.bake.prepare(bpy.context, objects, cfg)
    if budget is not None:  # every bounce-only row at this budget
        rays = job.ray_budget(samples)
        rays[job.bounce_rows()] = budget
        job.ray_budget = lambda _samples: rays
    seconds = []
    for _ in range(2):  # the faster of two: the first may build the sampler's tables for these budgets
        start = time.perf_counter()
        result = addon.transport.drain(addon.bake_job.job_steps(job, params))
        seconds.append(time.perf_counter() - start)
    seconds = min(seconds)
    rows = np.concatenate([np.arange(first, first + count) for first, count in zip(job.offsets, job.stored)])
    white = addon.shading.shade(result.transport[rows], addon.envmap.project_constant([1.0, 1.0, 1.0], 2))
    return white, seconds, result.rays, int(job.bounce_rows().size)


class Addon:
    def __init__(self, name):
        import devext

        for attr, path in (("settings", "prt_addon.settings"), ("bake", "operators.bake"), ("transport",
                           "prt_addon.transport"), ("bake_job", "operators.job.bake_job"),
                           ("shading", "prt_addon.shading"), ("envmap", "prt_addon.envmap"),
                           ("estimate", "prt_addon.estimate")):
            setattr(self, attr, devext.submodule(name, path))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", type=int, default=1024)
    args = ap.parse_args()
    import devext

    user = devext.isolate_user_resources()
    import bpy

    name, _ = devext.enable_checkout(user, "prt_bench")
    addon = Addon(name)
    walls, objects = scene(bpy)
    S = args.samples
    reference, *_ = bake(bpy, addon, objects, 4 * S, 4 * S)
    full, t_full, rays_full, nodes = bake(bpy, addon, objects, S, S)
    own = addon.estimate.relative_rms(full, reference)
    print(f"interior: the room unselected ({nodes:,} bounce-only points), Suzanne and a ball baked, {S:,} samples, "
          f"3 bounces; errors against the full budget at {4 * S:,} samples")
    print(f"  budget {S:>6,} (full): {t_full:6.2f} s, {rays_full / 1e6:7.1f} M rays, error {100 * own:.3f}%")
    for share in (2, 4, 8):
        budget = max(1, S // share)
        got, secs, rays, _ = bake(bpy, addon, objects, S, budget)
        err = addon.estimate.relative_rms(got, reference)
        print(f"  budget {budget:>6,} (1/{share}): {secs:6.2f} s ({t_full / secs:.2f}× faster), {rays / 1e6:7.1f} M "
              f"rays, error {100 * err:.3f}% ({err / own:.2f}× the full budget's)")
    both, t_room, rays_room, _ = bake(bpy, addon, objects + [walls], S, None)
    print(f"  the room baked too (its rows stored): {t_room:.2f} s, {rays_room / 1e6:.1f} M rays")


if __name__ == "__main__":
    main()
