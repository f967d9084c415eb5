"""Peak memory of a 1 M-vertex shadowed bake at 256 samples (target: output + ~0.5 GB)."""

from __future__ import annotations

import resource
import sys
import time

import numpy as np
from meshes import grid_plane, merge, uv_sphere

from prt_addon import transport


def rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def main():
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 999
    v, t = merge(grid_plane(20.0, n), uv_sphere(64, 128, radius=2.0, center=(0, 0, 3)))
    before = rss_mb()
    start = time.perf_counter()
    res = transport.bake(v, t, mode="SHADOWED", degree=2, samples=256)
    dt = time.perf_counter() - start
    out_mb = res.transport.nbytes / 2**20
    input_mb = (v.nbytes + t.nbytes) / 2**20
    print(f"{v.shape[0]:,} vertices, {t.shape[0]:,} triangles, {res.rays:,} rays in {dt:.1f} s "
          f"({res.rays / dt / 1e6:.1f} M rays/s)")
    print(f"peak RSS {rss_mb():.0f} MB (before the bake {before:.0f} MB, input {input_mb:.0f} MB); output "
          f"{out_mb:.0f} MB; bake working set above input + output: {rss_mb() - before - out_mb:.0f} MB "
          "(target ≤ ~500 MB)")
    assert np.all(np.isfinite(res.transport))


if __name__ == "__main__":
    main()
