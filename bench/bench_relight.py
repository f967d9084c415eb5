"""Relighting cost against the number of PRT-shaded objects (issue 24), side by side in one run.

N small baked spheres, each with its own material using *Use PRT in Renders*, degree 2 (``--degree``,
``--mode``: at degree 8 renders read the radiance the light handler writes per object).
Per light change (median): ``apply_light`` after a rotation, the rotation property's update
with a depsgraph evaluation, ``frame_set`` with a keyframed rotation, an offscreen viewport draw
of all objects, and rotate + draw; beside them Blender's own floor (a scene property changed
and the depsgraph updated, no PRT work). ``--compare REV`` runs the same measurements on an
earlier commit (exported to a temporary folder) right after, for a side-by-side table.
``--interactive`` measures as an interactive session with no view in Material Preview or
Rendered shading does: the renders' streams written once the light settles
(:mod:`operators.show.render_streams`), that settled write timed on its own ("settled write").
Prints the fitted exponent of cost vs N (1 = linear, 0 = flat).

    PYTHONPATH=.:tests:scripts .venv/bin/python bench/bench_relight.py [--counts 1 10 100 300 1000] [--compare 42cd927]
"""

from __future__ import annotations

import argparse
import math
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from common import ROOT, timed


def build(bpy, n, degree=2, mode="UNSHADOWED"):
    from bpy_scenes import select_only, uniform_world

    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    scene = bpy.context.scene
    uniform_world(scene)
    scene.prt.degree = degree
    bpy.ops.prt.project_world()
    env = scene.prt.environments[0]
    c = env.get_coeffs()
    c[1:4] = [[0.3, 0.2, 0.1], [0.5, 0.4, 0.3], [0.9, 0.6, 0.2]]
    env.set_coeffs(c)
    side = math.ceil(math.sqrt(n))
    spheres = []
    for i in range(n):
        bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=1, radius=0.4, location=(i % side, i // side, 0))
        obj = bpy.context.active_object
        obj.data.materials.append(bpy.data.materials.new(f"Paint {i}"))
        spheres.append(obj)
    select_only(*spheres)
    assert bpy.ops.prt.bake(mode=mode, degree=degree, samples=64) == {"FINISHED"}
    assert bpy.ops.prt.assign_shading() == {"FINISHED"}
    scene.prt.env_rotation = (0, 0, 0)
    scene.prt.keyframe_insert("env_rotation", index=2, frame=1)
    scene.prt.env_rotation = (0, 0, math.pi)
    scene.prt.keyframe_insert("env_rotation", index=2, frame=100)
    return scene, spheres


def measure(bpy, gpu, mods, n, repeats=7, degree=2, mode="UNSHADOWED"):
    scene, spheres = build(bpy, n, degree, mode)
    streams = getattr(mods, "streams", None)
    deps = bpy.context.evaluated_depsgraph_get()
    angle = iter(np.linspace(0.1, 6.0, 1000))

    def apply():
        scene.prt["env_rotation"] = (0.0, 0.0, next(angle))
        mods.light.apply_light(scene)

    def rotate():
        scene.prt.env_rotation = (0.0, 0.0, next(angle))
        deps.update()
    frames = iter(range(2, 1000))

    def frame():
        scene.frame_set(next(frames))
    off = gpu.types.GPUOffScreen(128, 128, format="RGBA32F")
    vp = np.diag([0.1, 0.1, -0.05, 1.0])

    def draw():
        with off.bind():
            evaluated = [o.evaluated_get(deps) for o in spheres]
            assert mods.overlay.draw_objects(evaluated, scene, vp) == n

    def rotate_draw():
        rotate()
        draw()

    def floor():
        scene.render.fps_base = 1.0 + next(angle) * 1e-3  # any scene setting: Blender's own cost
        deps.update()
    def settled():
        streams._dirty[scene.name] = mods.light.current_light(scene)  # noqa: SLF001 — as a light change left it
        streams.flush(scene)
    draw()  # batches built once, as in a viewport
    cases = [("apply_light", apply), ("rotate+depsgraph", rotate), ("frame_set", frame), ("draw", draw),
             ("rotate+draw", rotate_draw), ("blender floor", floor)]
    if streams is not None and streams.DEFER_IN_BACKGROUND:
        cases.append(("settled write", settled))
    row = {name: timed(fn, repeats)[0] for name, fn in cases}
    off.free()
    return row


def compare(rev: str, counts) -> None:
    """The same measurements on commit ``rev`` (its tree exported to a temporary folder)."""
    with tempfile.TemporaryDirectory() as tmp:
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev], check=True, capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", tmp], input=archive, check=True)
        out = subprocess.run([sys.executable, __file__, "--root", tmp, "--counts", *map(str, counts)],
                             capture_output=True, text=True)
        print(f"\n--- the same on {rev} ---")
        print("\n".join(line for line in out.stdout.splitlines() if line.startswith((" ", "exp", "  "))))


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--counts", type=int, nargs="+", default=[1, 10, 100, 300, 1000])
    parser.add_argument("--repeats", type=int, default=25)
    parser.add_argument("--compare", help="an earlier commit to measure the same way afterwards")
    parser.add_argument("--root", help="the add-on checkout to measure (default: this one)")
    parser.add_argument("--degree", type=int, default=2, help="beyond Eevee's budget (mono 7+, RGB 4+) renders "
                                                               "read the radiance written per light change")
    parser.add_argument("--mode", default="UNSHADOWED", help="INTERREFLECTED for an RGB bake")
    parser.add_argument("--interactive", action="store_true", help="as a session with no view in Material "
                                                                   "Preview or Rendered shading")
    args = parser.parse_args()
    import devext

    user = devext.isolate_user_resources()
    import bpy
    import gpu

    gpu.init()
    name, _ = devext.enable_checkout(user, "prt_bench", root=Path(args.root) if args.root else ROOT)

    class Mods:
        light = devext.submodule(name, "operators.show.light_state")
        overlay = devext.submodule(name, "operators.show.viewport_draw")
        streams = devext.submodule(name, "operators.show.render_streams") if args.interactive else None
    if args.interactive:
        Mods.streams.DEFER_IN_BACKGROUND = True
    rows = {n: measure(bpy, gpu, Mods, n, args.repeats, args.degree, args.mode) for n in args.counts}
    cols = list(next(iter(rows.values())))
    print(f"{'objects':>8} " + " ".join(f"{c:>22}" for c in cols) + "   (ms, median)")
    for n, row in rows.items():
        print(f"{n:>8} " + " ".join(f"{1000 * row[c]:>22.2f}" for c in cols))
    ns = np.array(args.counts, float)
    if len(ns) > 1:
        fits = {c: np.polyfit(np.log(ns), np.log([rows[n][c] for n in args.counts]), 1)[0] for c in cols}
        print("exponent of cost vs objects: " + ", ".join(f"{c} {e:.2f}" for c, e in fits.items()))
        for c in cols:
            if 100 in rows and 1 in rows:
                print(f"  {c}: 100 objects / 1 object = {rows[100][c] / rows[1][c]:.2f}×")
    if args.compare:
        compare(args.compare, args.counts)


if __name__ == "__main__":
    main()
