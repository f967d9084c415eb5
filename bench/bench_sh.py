"""SH evaluation throughput and SH rotation cost (printed figures, not a test).

Targets: eval_sh ≥ 3 M directions/s at L = 2; build + apply a rotation for L ≤ 4 ≤ 1 ms.
"""

import time

import numpy as np

from prt_addon import rotation, sh


def best_of(fn, repeats=5):
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def main():
    d = np.random.default_rng(0).normal(size=(2_000_000, 3))
    sh.eval_sh(d[:10], 2)
    for L in (2, 4, 8):
        t = best_of(lambda L=L: sh.eval_sh(d, L), 3)
        print(f"eval_sh L={L}: {d.shape[0] / t / 1e6:6.2f} M directions/s")
    R = np.linalg.qr(np.random.default_rng(1).normal(size=(3, 3)))[0]
    R *= np.sign(np.linalg.det(R))
    for L in (2, 4, 8):
        c = np.ones((sh.sh_count(L), 3))
        rotation.rotate_coeffs(c, R)
        t = best_of(lambda c=c: [rotation.rotate_coeffs(c, R) for _ in range(100)]) / 100
        print(f"rotate (build + apply) L={L}: {t * 1e3:.3f} ms  (target ≤ 1 ms for L ≤ 4)")


if __name__ == "__main__":
    main()
