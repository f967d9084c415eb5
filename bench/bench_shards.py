"""A sharded bake simulated on n machines (issues 16, 39): n shard tasks (default 8) run one at a
time — each alone on this machine, as each would be alone on its farm machine — then the merge;
the farm's wall time is the slowest task plus the merge. Printed side by side in one run: the
one-process bake, the simulated farm time and speed-up, the merge's share of the one-process
bake, the part files' bytes per traced vertex (interreflected parts carry their rows of the
bounce operator as canonical 8-bit rows: :mod:`prt_addon.bounce`) and how evenly the shards
split the work: each shard's predicted share and its measured tracing time, the slowest over
the mean (shards are cut by predicted cost, not vertex count). Goals (issue 39): slowest / mean
≤ 1.2, merge ≤ 20% of the one-process bake at n = 8, ≤ 1 KB per vertex.

Each process is a full ``python operators/batch.py …`` (bpy module), as a farm worker runs it,
so Blender's start-up and the plan are paid per task, as they are on a farm.

    PYTHONPATH=.:tests:scripts .venv/bin/python bench/bench_shards.py [--samples 2048] [--shards 8]
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from common import ROOT

BATCH = ROOT / "operators" / "batch.py"


def scene(folder: Path) -> Path:
    import devext

    devext.isolate_user_resources()
    import bpy
    from bpy_scenes import smooth_suzanne, uniform_world

    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    uniform_world(bpy.context.scene)
    smooth_suzanne(2).name = "Monkey"
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=60, y_subdivisions=60, size=6)
    bpy.context.active_object.name = "Ground"
    path = folder / "scene.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    return path


def batch(*args, log=None) -> float:
    env = {k: v for k, v in os.environ.items() if k != "BLENDER_USER_RESOURCES"}
    start = time.perf_counter()
    run = subprocess.run([sys.executable, str(BATCH), *map(str, args)], capture_output=True, text=True, env=env)
    if run.returncode != 0:
        raise SystemExit(run.stderr[-2000:])
    if log is not None:
        log.append(run.stderr)
    return time.perf_counter() - start


SHARD_LINE = re.compile(r"predicted ([\d.]+)% of the work, traced in ([\d.]+) s")


def balance(logs: list) -> str:
    """Per shard: its predicted share of the work and its measured tracing time; the slowest
    shard over the mean (the goal: ≤ 1.2)."""
    found = [SHARD_LINE.search(text) for text in logs]
    shares = [float(m.group(1)) for m in found]
    seconds = [float(m.group(2)) for m in found]
    mean = sum(seconds) / len(seconds)
    rows = ", ".join(f"{p:.1f}% / {t:.2f} s" for p, t in zip(shares, seconds))
    return f"shards (predicted share / traced): {rows}; slowest / mean {max(seconds) / mean:.2f}"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", type=int, default=2048)
    ap.add_argument("--modes", nargs="+", default=["shadowed", "interreflected"])
    ap.add_argument("--shards", type=int, default=8)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        blend = scene(Path(tmp))
        for mode in args.modes:
            run_mode(Path(tmp), blend, mode, str(args.samples), args.shards)


TRACED = re.compile(r"of ([\d,]+) traced vertices")


def run_mode(folder: Path, blend: Path, mode: str, samples: str, n: int):
    """One mode's one-process bake, its n shards one at a time and the merge (see module doc)."""
    common = ["--mode", mode, "--samples", samples, "--objects", "Monkey,Ground"]
    one = batch(blend, *common, "--output", folder / "one.blend")
    parts = [folder / f"part_{i}.npz" for i in range(n)]
    logs = [[] for _ in range(n)]
    tasks = [batch(blend, *common, "--shard", f"{i}/{n}", "--output", parts[i], log=logs[i]) for i in range(n)]
    merge = batch(blend, "--merge", *parts, "--output", folder / "merged.blend")
    size = sum(p.stat().st_size for p in parts)
    traced = int(TRACED.search(logs[0][0]).group(1).replace(",", ""))
    farm = max(tasks) + merge
    print(f"{mode}, {samples} samples — one process: {one:.1f} s; {n} machines: slowest task {max(tasks):.1f} s "
          f"(tasks {', '.join(f'{t:.1f}' for t in tasks)} s) + merge {merge:.1f} s = {farm:.1f} s, speed-up "
          f"{one / farm:.2f}×; merge {100 * merge / one:.0f}% of one process; part files {size / 2**20:.1f} MB = "
          f"{size / traced:,.0f} B per traced vertex")
    for p in parts:
        p.unlink()
    print("  " + balance([log[0] for log in logs]))


if __name__ == "__main__":
    main()
