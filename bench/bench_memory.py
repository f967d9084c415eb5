"""Peak memory and time of 1 M-vertex bakes at 256 samples: shadowed, and interreflected with the
bounce gather's own ray budget (bounded memory), side by side in one run, each in its own process.

    python bench/bench_memory.py [grid size n (n² vertices)]
The working set is measured from a peak reset after the mesh is built (:mod:`memwatch`), so
the mesh's own building peak is not counted and does not hide the bake's. Interreflection is
bounded by ``transport.SPARSE_BYTES_LIMIT`` (6 GB) at any size.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import numpy as np


def one(mode: str, n: int) -> dict:
    import memwatch
    from meshes import grid_plane, merge, uv_sphere

    from prt_addon import transport

    v, t = merge(grid_plane(20.0, n), uv_sphere(64, 128, radius=2.0, center=(0, 0, 3)))
    base = memwatch.start()  # the peak of building the mesh is not the bake's
    start = time.perf_counter()
    res = transport.bake(v, t, mode=mode, degree=2, samples=256, albedo=0.7, bounces=2)
    dt = time.perf_counter() - start
    assert np.all(np.isfinite(res.transport))
    return {"mode": mode, "vertices": int(v.shape[0]), "rays": res.rays, "seconds": dt, "base": base,
            "grew": memwatch.peak_above(base), "out": res.transport.nbytes / 2**20, "warnings": res.warnings}


def main():
    n = int(sys.argv[1]) if len(sys.argv) > 1 and sys.argv[1] != "--one" else 999
    if len(sys.argv) > 2 and sys.argv[1] == "--one":
        print(json.dumps(one(sys.argv[2], int(sys.argv[3]))))
        return
    runs = []
    for mode in ("SHADOWED", "INTERREFLECTED"):
        out = subprocess.run([sys.executable, __file__, "--one", mode, str(n)], capture_output=True, text=True,
                             env=os.environ, check=True)
        runs.append(json.loads(out.stdout.strip().splitlines()[-1]))
    for r in runs:
        print(f"{r['mode']:<15} {r['vertices']:,} vertices, {r['rays']:,} rays: {r['seconds']:.1f} s; working set "
              f"(peak since the inputs were built) {r['grew']:.0f} MB, of it output {r['out']:.0f} MB")
        for w in r["warnings"]:
            print(f"{'':<15} {w}")
    print(f"interreflected / shadowed: time {runs[1]['seconds'] / runs[0]['seconds']:.2f}×, "
          f"working set {runs[1]['grew'] / runs[0]['grew']:.2f}×")


if __name__ == "__main__":
    main()
