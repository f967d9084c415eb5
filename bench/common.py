"""Shared helpers for the benchmarks: test meshes from bpy, timing."""

from __future__ import annotations

import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def suzanne_on_plane(subdivisions: int = 2):
    """Subdivided Suzanne (level 2 ≈ 8k vertices) 1 above a 4×4 plane, as world-space arrays."""
    import devext

    devext.isolate_user_resources()
    import bpy
    from bpy_scenes import smooth_suzanne, world_triangles

    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    monkey = smooth_suzanne(subdivisions)
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=20, y_subdivisions=20, size=4)

    parts = []
    for obj in (monkey, bpy.context.active_object):
        verts, tris, _ = world_triangles([obj])
        parts.append((verts, tris))
    return parts


def timed(fn, repeats: int = 1):
    """Median wall time of ``repeats`` runs and the last result."""
    times, out = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    times.sort()
    return times[len(times) // 2], out
