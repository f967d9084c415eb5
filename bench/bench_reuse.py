"""Spatial reuse (issue 38 item 1), printed side by side in one run (a benchmark, not a test).

The same shadowed bake (degree 2, adaptive) with and without predictions between vertices
(:mod:`prt_addon.reuse`): rays, seconds (the hierarchy's build included) and the shading error
against an 8,192-sample reference under courtyard.exr, on

* a unit box resting on a 4 m floor of 300 × 300 quads (91k vertices: a fine mesh, sharp contacts),
* Suzanne level 2 (7,958 vertices) over a plane — the seed comparison's scene — and level 3;
* the box on its floor interreflected (albedo 0.7, three bounces).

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


def compare(name, scene, light, samples, mode="SHADOWED"):
    from prt_addon import estimate, ray_budgets, shading, transport
    from prt_addon.bake_input import BakeInput

    verts, tris, occluders, parts = scene
    inputs = BakeInput.build(verts, tris, occluders=occluders, parts=parts)
    rows = np.flatnonzero(inputs.valid)
    kw = dict(mode=mode, degree=2) if mode == "SHADOWED" else dict(mode=mode, degree=2, bounces=3,
                                                                       albedo=np.full((inputs.V, 3), 0.7))
    reference = transport.drain(ray_budgets.bake_steps(inputs, rows, None, samples=8192, seed=101, **kw))
    ref = shading.shade(reference.transport[rows], light)
    print(f"{name}, {mode.lower()}: {rows.size:,} vertices")
    curves = {False: [], True: []}
    for S in samples:
        out = {}
        for on in (False, True):
            def run(on=on, S=S):
                inputs._hierarchies.clear()  # each run pays for its hierarchy
                return ray_budgets.bake_steps(inputs, rows, None, samples=S, spatial_reuse=on, seed=0, **kw)

            secs, res = timed(lambda run=run: transport.drain(run()), 2)
            out[on] = (secs, res.rays, estimate.relative_rms(shading.shade(res.transport[rows], light), ref), res)
        (t0, r0, e0, _), (t1, r1, e1, res) = out[False], out[True]
        curves[False].append((t0, e0))
        curves[True].append((t1, e1))
        print(f"  {S:5,} samples: traced {t0:6.2f} s {r0 / 1e6:7.1f} M rays {100 * e0:.3f}% | reuse {t1:6.2f} s "
              f"{r1 / 1e6:7.1f} M rays {100 * e1:.3f}% | time {t0 / t1:.2f}×, rays {r0 / max(r1, 1):.2f}×, error "
              f"{e1 / e0:.2f}× — {res.reuse.describe() if res.reuse else 'not applied'}")
    if len(samples) > 1:
        equal_error(curves, (2e-3, 1e-3, 5e-4, 3e-4))


def equal_error(curves, targets):
    """Time to each target error, traced and with reuse: each curve's two points joined in log-log
    (targets outside either curve's measured errors are left out: no extrapolation)."""
    for target in targets:
        if not all(min(e for _, e in c) <= target <= max(e for _, e in c) for c in curves.values()):
            continue
        times = []
        for on in (False, True):
            (ta, ea), (tb, eb) = curves[on][0], curves[on][-1]
            slope = np.log(tb / ta) / np.log(eb / ea)
            times.append(ta * (target / ea) ** slope)
        print(f"  to {100 * target:.2g}%: traced {times[0]:.2f} s, reuse {times[1]:.2f} s — {times[0] / times[1]:.2f}× "
              "sooner at equal error")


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
    compare("box on a floor", scenes[0][1], light, (512,), "INTERREFLECTED")


if __name__ == "__main__":
    main()
