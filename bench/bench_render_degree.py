"""Eevee's shader compile and first render against the bake's degree (issue 37), side by side in
one run: for each degree, mono and RGB, a sphere over a plane baked per vertex, *Use PRT in
Renders*, then two 64×64 Eevee renders — the first pays the material's compile, the second is
the render alone. Within Eevee's 14 attributes the layout group sums the SH in the material
(its node count grows with the degree); beyond, the material reads one radiance attribute the
light handler writes (its compile does not grow). Glossy bakes: up to degree 3 the per-pixel
group (the view lobe from Math nodes), beyond it the camera group (two attributes the handler
shades toward the camera).

    PYTHONPATH=.:tests:scripts .venv/bin/python bench/bench_render_degree.py [--degrees 2 3 4 6 8]
        [--modes mono RGB glossy]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def run(bpy, degree: int, mode: str, folder: Path) -> tuple:
    from bpy_scenes import add_mesh, select_only, uniform_world

    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    scene = bpy.context.scene
    uniform_world(scene)
    scene.prt.degree = degree
    bpy.ops.prt.project_world()
    sphere = add_mesh("uv_sphere", segments=32, ring_count=16, radius=0.8, location=(0, 0, 0.9))
    plane = add_mesh("grid", x_subdivisions=8, y_subdivisions=8, size=3)
    select_only(sphere, plane)
    bpy.ops.prt.bake(mode=mode, degree=degree, samples=16)
    bpy.ops.prt.assign_shading()
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(cam)
    cam.location, cam.rotation_euler = (0, -4, 2), (1.1, 0, 0)
    scene.camera = cam
    scene.render.engine = "BLENDER_EEVEE" if bpy.app.version >= (5, 0, 0) else "BLENDER_EEVEE_NEXT"
    scene.render.resolution_x = scene.render.resolution_y = 64
    scene.eevee.taa_render_samples = 1
    if hasattr(scene.eevee, "use_shadows"):
        scene.eevee.use_shadows = False
    times = []
    for i in range(2):
        scene.render.filepath = str(folder / f"d{degree}_{mode}_{i}.png")
        t = time.perf_counter()
        bpy.ops.render.render(write_still=True)
        times.append(time.perf_counter() - t)
    group = next(n.node_tree for n in sphere.material_slots[0].material.node_tree.nodes if n.type == "GROUP")
    return times[0], times[1], group.name, len(group.nodes)


def one(degree: int, mode: str) -> None:
    """One configuration in this process (a child of :func:`main`): prints its row."""
    import devext

    user = devext.isolate_user_resources()
    import bpy

    devext.enable_checkout(user, "prt_bench")
    with tempfile.TemporaryDirectory() as tmp:
        first, second, group, nodes = run(bpy, degree, mode, Path(tmp))
    print(f"ROW {first:.2f} {second:.2f} {group} ({nodes} nodes)")


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--degrees", type=int, nargs="+", default=[2, 3, 4, 6, 8])
    parser.add_argument("--timeout", type=float, default=150.0, help="seconds a configuration may take")
    parser.add_argument("--modes", nargs="+", default=["mono", "RGB", "glossy"])
    parser.add_argument("--one", nargs=2, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        return one(int(args.one[0]), args.one[1])
    print(f"{'degree':>6} {'layout':>6} {'first render':>13} {'second':>8}  group")
    for mode, label in (("SHADOWED", "mono"), ("INTERREFLECTED", "RGB"), ("GLOSSY", "glossy")):
        if label not in args.modes:
            continue
        for degree in args.degrees:  # each in its own process: a compile that never ends is cut off
            try:
                out = subprocess.run([sys.executable, __file__, "--one", str(degree), mode], capture_output=True,
                                     text=True, timeout=args.timeout).stdout
                first, second, group = next(ln for ln in out.splitlines() if ln.startswith("ROW")).split(" ", 3)[1:]
                print(f"{degree:>6} {label:>6} {float(first):>11.2f} s {float(second):>6.2f} s  {group}")
            except subprocess.TimeoutExpired:
                print(f"{degree:>6} {label:>6} {'> ' + str(int(args.timeout)) + ' s':>13} {'':>8}  (not finished)")


if __name__ == "__main__":
    main()
