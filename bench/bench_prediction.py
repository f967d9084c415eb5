"""How close the predicted bake time is to the measured one (the ratio tests may not read).

Prints predicted / measured (the faster of two bakes: the steady state the model predicts)
side by side in one run, for two scenes × two modes. Goal: every ratio within [0.5, 2].
"""

from __future__ import annotations

import time

from meshes import grid_plane, merge, uv_sphere

from prt_addon import estimate, transport

SCENES = {
    "sphere over plane": lambda: merge(grid_plane(10.0, 60), uv_sphere(48, 96, radius=1.0, center=(0, 0, 2.5))),
    "cavity": lambda: uv_sphere(64, 128, inward=True, z_max=0.6),
}


def main():
    print(f"{'scene':<18} {'mode':<15} {'predicted s':>11} {'measured s':>10} {'ratio':>6}")
    worst = 1.0
    for name, make in SCENES.items():
        v, t = make()
        for mode, samples in (("SHADOWED", 1024), ("INTERREFLECTED", 256)):
            pred = estimate.predict(v, t, mode=mode, degree=2, samples=samples, albedo=0.8)
            times = []
            for _ in range(2):
                start = time.perf_counter()
                transport.bake(v, t, mode=mode, degree=2, samples=samples, albedo=0.8, seed=0)
                times.append(time.perf_counter() - start)
            ratio = pred.seconds / min(times)
            worst = max(worst, ratio, 1 / ratio)
            print(f"{name:<18} {mode:<15} {pred.seconds:>11.3f} {min(times):>10.3f} {ratio:>6.2f}")
    print(f"worst factor {worst:.2f} ({'within' if worst <= 2 else 'OUTSIDE'} the goal of 2)")


if __name__ == "__main__":
    main()
