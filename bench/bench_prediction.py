"""How close the predicted bake time is to the measured one (the ratio tests may not read), and
what the prediction itself costs.

Prints predicted / measured (the faster of two bakes: the steady state the model predicts)
side by side in one run, for three scenes × two modes (one of them the issue-38 grid of 202,500
vertices), with the prediction's own time and rays as a share of the bake's. Goals: every ratio
within [0.5, 2]; the prediction ≤ 5% of the bake's time (or ≤ 2 s for small bakes).
"""

from __future__ import annotations

import time

from meshes import grid_plane, merge, uv_sphere

from prt_addon import estimate, transport

SCENES = {
    "sphere over plane": lambda: merge(grid_plane(10.0, 60), uv_sphere(48, 96, radius=1.0, center=(0, 0, 2.5))),
    "cavity": lambda: uv_sphere(64, 128, inward=True, z_max=0.6),
    "202,500-vertex grid": lambda: merge(grid_plane(10.0, 449), uv_sphere(24, 48, radius=1.0, center=(0, 0, 1.2))),
}


def main():
    print(f"{'scene':<20} {'mode':<15} {'predicted s':>11} {'measured s':>10} {'ratio':>6} "
          f"{'prediction s':>12} {'its share':>9} {'its rays':>8}")
    worst, over = 1.0, []
    for name, make in SCENES.items():
        v, t = make()
        inputs = transport.BakeInput.build(v, t)  # shared by the prediction and the bake, as in the operator
        for mode, samples in (("SHADOWED", 1024), ("INTERREFLECTED", 256)):
            estimate.predict(mode=mode, degree=2, samples=samples, albedo=0.8, inputs=inputs)  # the sampler's
            start = time.perf_counter()  # tables, cached for the bake too: not the prediction's own cost
            pred = estimate.predict(mode=mode, degree=2, samples=samples, albedo=0.8, inputs=inputs)
            cost = time.perf_counter() - start
            times, rays = [], 0
            for _ in range(2):
                start = time.perf_counter()
                rays = transport.bake(inputs=inputs, mode=mode, degree=2, samples=samples, albedo=0.8, seed=0).rays
                times.append(time.perf_counter() - start)
            ratio = pred.seconds / min(times)
            worst = max(worst, ratio, 1 / ratio)
            if cost > 2.0 and cost > 0.05 * min(times):
                over.append(name)
            print(f"{name:<20} {mode:<15} {pred.seconds:>11.3f} {min(times):>10.3f} {ratio:>6.2f} "
                  f"{cost:>12.3f} {100 * cost / min(times):>8.1f}% {100 * pred.pilot_rays / max(rays, 1):>7.1f}%")
    print(f"worst factor {worst:.2f} ({'within' if worst <= 2 else 'OUTSIDE'} the goal of 2); predictions "
          f"{'all ≤ 2 s or ≤ 5% of their bake' if not over else 'over their budget: ' + ', '.join(over)}")


if __name__ == "__main__":
    main()
