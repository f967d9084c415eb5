"""Scenes of many objects through ``prt.bake`` (issue 23): N ico spheres (~42 vertices) on a
grid, all selected, shadowed, 256 samples. Prints per N the whole operator, its time outside
the bake core (rays and transport, as the metadata records it), the rest per object (scene
reading, planning, writing), the largest per-object record and the saved .blend's growth per
object, and the fitted exponents of both times vs N.

    PYTHONPATH=.:tests:scripts .venv/bin/python bench/bench_many_objects.py [--counts 10 100 300 1000 3000]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np


def measure(bpy, n, folder: Path):
    from bpy_scenes import sphere_grid

    spheres = sphere_grid(n)
    empty = folder / f"empty_{n}.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(empty), copy=True)
    start = time.perf_counter()
    assert bpy.ops.prt.bake(mode="SHADOWED", degree=2, samples=256) == {"FINISHED"}
    whole = time.perf_counter() - start
    baked = folder / f"baked_{n}.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(baked), copy=True)
    record = max(len(repr(o.data["prt_bake"].to_dict())) for o in spheres)
    growth = (baked.stat().st_size - empty.stat().st_size) / n
    return whole, float(spheres[0].data["prt_bake"]["seconds"]), record, growth


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--counts", type=int, nargs="+", default=[10, 100, 300, 1000, 3000])
    args = parser.parse_args()
    import devext

    user = devext.isolate_user_resources()
    import bpy

    devext.enable_checkout(user, "prt_bench")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        print(f"{'objects':>8} {'operator s':>11} {'core s':>8} {'rest ms/object':>15} {'largest record B':>17} "
              f"{'.blend B/object':>16}")
        for n in args.counts:
            whole, core, record, growth = measure(bpy, n, Path(tmp))
            rows.append((n, whole, whole - core))
            print(f"{n:>8} {whole:>11.2f} {core:>8.2f} {1000 * (whole - core) / n:>15.2f} {record:>17,} "
                  f"{growth:>16,.0f}", flush=True)
    if len(rows) > 1:
        ns, ts, rest = np.array(rows, float).T
        fit = [np.polyfit(np.log(ns), np.log(y), 1)[0] for y in (ts, rest)]
        print(f"operator time ∝ N^{fit[0]:.2f}, time outside the bake core ∝ N^{fit[1]:.2f} (rays are ∝ N)")


if __name__ == "__main__":
    main()
