"""Light from every surface: what bounce nodes cost, and what the bounce ray budget costs in accuracy.

1. Suzanne (level 2) over a 4×4 m floor, interreflected, 512 samples, 3 bounces: the floor as a
   blocker only (before) vs as refined bounce-only nodes (now) — time and nodes, side by side.
2. The bounce gather's own ray budget (every k-th ray of a vertex gathers): error of Suzanne's
   shading against the full budget (k = 1), and the time, for k = 1, 2, 4, 8 — the
   accuracy-vs-time curve of the budget that bounds memory at any mesh size.
"""

from __future__ import annotations

import time

import numpy as np
from common import suzanne_on_plane

from prt_addon import envmap, estimate, refine, shading, transport

WHITE = envmap.project_constant([1.0, 1.0, 1.0], 2)


def bake(verts, tris, albedo, occluders=None, **kw):
    t = time.perf_counter()
    res = transport.bake(verts, tris, mode="INTERREFLECTED", degree=2, samples=512, bounces=3, albedo=albedo,
                         occluders=occluders, seed=3, **kw)
    return res, time.perf_counter() - t


def main():
    (mv, mt), (pv, pt) = suzanne_on_plane(2)
    Vm = len(mv)
    rho = np.full((Vm, 3), 0.8)
    blocker, t_block = bake(mv, mt, rho, occluders=pv[pt])
    target = refine.target_edge(refine.edge_lengths(mv, mt).ravel())
    n = refine.subdivisions(pv, pt, target, max(20_000, 2 * Vm))
    fv, ft, fn, fa = refine.refine(pv, pt, transport.vertex_normals(pv, pt)[0], np.full((len(pv), 3), 0.8), n)
    verts = np.vstack([mv, fv])
    tris = np.vstack([mt, ft + Vm])
    normals = np.vstack([transport.vertex_normals(mv, mt)[0], fn])
    both, t_both = bake(verts, tris, np.vstack([rho, fa]), normals=normals)
    s_block = shading.shade(blocker.transport, WHITE)[:, 0]
    s_both = shading.shade(both.transport[:Vm], WHITE)[:, 0]
    print(f"[1] Suzanne {Vm} nodes; floor {len(pv)} vertices → {len(fv)} bounce nodes (edges ≤ {target:.3g})")
    gain = 100 * (s_both.mean() / s_block.mean() - 1)
    print(f"    floor as blocker: {t_block:.2f} s; floor bouncing: {t_both:.2f} s ({t_both / t_block:.2f}×); "
          f"Suzanne's mean shading {s_block.mean():.4f} → {s_both.mean():.4f} (+{gain:.1f}%)")
    print("[2] bounce ray budget (every k-th ray gathers):")
    ref = None
    for k, res, secs in budget_curve(verts, tris, np.vstack([rho, fa]), normals):
        s = shading.shade(res.transport[:Vm], WHITE)[:, 0]
        ref = s if ref is None else ref
        print(f"    k = {k}: {transport.bounce_rays(512, k):3d} gather rays/vertex, {secs:.2f} s, "
              f"error vs k = 1: {100 * estimate.relative_rms(s, ref):.3f}% RMS")


def budget_curve(verts, tris, albedo, normals, strides=(1, 2, 4, 8), samples=512):
    """``(k, result, seconds)`` of the same interreflected bake gathering with every k-th ray."""
    for k in strides:
        t = time.perf_counter()
        res = transport.bake(verts, tris, mode="INTERREFLECTED", degree=2, samples=samples, bounces=3,
                             albedo=albedo, normals=normals, seed=3, bounce_stride=k)
        yield k, res, time.perf_counter() - t

if __name__ == "__main__":
    main()
