"""Spatial reuse (issue 38 item 1), printed side by side in one run (a benchmark, not a test).

The same shadowed bake (degree 2, adaptive) with and without predictions between vertices
(:mod:`prt_addon.reuse`): rays, seconds (the hierarchy's build included) and the shading error
against an 8,192-sample reference under courtyard.exr, on

* a unit box resting on a 4 m floor of 300 × 300 quads (91k vertices: a fine mesh, sharp contacts),
* Suzanne level 2 (7,958 vertices) over a plane — the seed comparison's scene — and level 3.

``--quick``: the floor at 150 × 150 and Suzanne level 2 only.
"""

from __future__ import annotations

import argparse

import numpy as np
from common import suzanne_on_plane, timed


def box_on_floor(n: int):
    from meshes import grid_plane, merge

    v, t = grid_plane(size=1.0, n=16, z=0.5)
    turns = [np.eye(3), np.diag([1.0, -1.0, -1.0]), np.array([[0, 0, 1], [0, 1, 0], [-1, 0, 0]], float),
             np.array([[0, 0, -1], [0, 1, 0], [1, 0, 0]], float), np.array([[1, 0, 0], [0, 0, 1], [0, -1, 0]], float),
             np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], float)]
    floor = grid_plane(size=4.0, n=n)
    verts, tris = merge(floor, merge(*[(v @ r.T + [0.05, 0.05, 0.5], t) for r in turns]))
    parts = np.r_[np.zeros(floor[0].shape[0], np.int64), np.ones(verts.shape[0] - floor[0].shape[0], np.int64)]
    return verts, tris, None, parts


def suzanne(level: int):
    (mv, mt), (pv, pt) = suzanne_on_plane(level)
    return mv, mt, pv[pt], None


def compare(name, scene, light, samples):
    from prt_addon import estimate, ray_budgets, shading, transport
    from prt_addon.bake_input import BakeInput

    verts, tris, occluders, parts = scene
    inputs = BakeInput.build(verts, tris, occluders=occluders, parts=parts)
    rows = np.flatnonzero(inputs.valid)
    reference = transport.bake(inputs=inputs, mode="SHADOWED", degree=2, samples=8192, seed=101).transport
    ref = shading.shade(reference[rows], light)
    print(f"{name}: {rows.size:,} vertices")
    for S in samples:
        out = {}
        for on in (False, True):
            def run(on=on, S=S):
                inputs._hierarchies.clear()  # each run pays for its hierarchy
                return ray_budgets.traced_steps(inputs, rows, None, samples=S, mode="SHADOWED", spatial_reuse=on,
                                                degree=2, seed=0)

            secs, (res, _) = timed(lambda run=run: transport.drain(run()), 2)
            out[on] = (secs, res.rays, estimate.relative_rms(shading.shade(res.transport[rows], light), ref), res)
        (t0, r0, e0, _), (t1, r1, e1, res) = out[False], out[True]
        print(f"  {S:5,} samples: traced {t0:6.2f} s {r0 / 1e6:7.1f} M rays {100 * e0:.3f}% | reuse {t1:6.2f} s "
              f"{r1 / 1e6:7.1f} M rays {100 * e1:.3f}% | time {t0 / t1:.2f}×, rays {r0 / max(r1, 1):.2f}×, error "
              f"{e1 / e0:.2f}× — {res.reuse.describe() if res.reuse else 'not applied'}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    from bench_transport import courtyard

    scenes = [("box on a floor", box_on_floor(150 if args.quick else 300)), ("Suzanne level 2", suzanne(2))]
    if not args.quick:
        scenes.append(("Suzanne level 3", suzanne(3)))
    light = courtyard()
    for name, scene in scenes:
        compare(name, scene, light, (512, 2048))


if __name__ == "__main__":
    main()
