"""`make demo`: build the demo scene in bpy, project its World, bake, render, report.

Writes into ``--out`` (default ``out/``):
  * ``env_L{2,4}.txt`` — the coefficients, one RGB row per coefficient (GAMES202 light.txt
    layout, Blender's Z-up frame), and ``environment.json`` with all of them;
  * ``environment.png`` — the bundled HDRI (top) and its degree-2 and degree-4 SH
    reconstructions below, tone-mapped the same way, each row labelled;
  * ``prt_unshadowed.png``, ``prt_shadowed.png``, ``prt_interreflected.png`` — Eevee renders of
    Suzanne resting on a plane, shaded by the PRT node group, one per bake mode, and
    ``modes.png``: the three labelled side by side with the shadowed − unshadowed difference;
  * ``floor_vertex_vs_texel.png`` — a 4-vertex floor baked per vertex (four values: no contact
    shadow) beside the same floor baked per texel (512²), labelled; ``prt_texel_floor.png``;
  * ``turntable.gif`` — the environment turning (no re-bake: only the SH light rotates);
  * ``glossy_vs_cycles.png`` — glossy PRT in Eevee beside Cycles' Glossy BSDF of the same
    roughness under the same band-limited World (:mod:`glossy_compare`), and their difference;

Eevee renders with its own shadows off: PRT carries the shadows (and Eevee's shadow maps cost
most of a frame on a software GL). About 2 minutes on an idle 2-core machine.
  * ``demo.blend`` — the baked scene; ``report.md`` — what was done and how long it took.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import devext

USER_DIR = devext.isolate_user_resources()

import bpy
import figures
import glossy_compare
import numpy as np
from mathutils import Vector
from pngio import box_downsample


def build_scene(hdri: str = "forest"):
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    scene = bpy.context.scene
    world = bpy.data.worlds.new("Demo World")
    scene.world = world
    nt = world.node_tree
    env = nt.nodes.new("ShaderNodeTexEnvironment")
    folder = Path(bpy.utils.system_resource("DATAFILES", path="studiolights/world"))
    env.image = bpy.data.images.load(str(folder / f"{hdri}.exr"))
    nt.links.new(env.outputs["Color"], nt.nodes["Background"].inputs["Color"])
    return scene, env.image


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    parser.add_argument("--out", default="out")
    parser.add_argument("--hdri", default="forest")
    parser.add_argument("--frames", type=int, default=24, help="turntable frames")
    parser.add_argument("--size", type=int, default=360, help="render width in pixels")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    name, _ = devext.enable_checkout(USER_DIR)
    world = devext.submodule(name, "operators.scene.world_light")
    envmap = devext.submodule(name, "prt_addon.envmap")

    report = ["# PRT Bake demo", "", f"Blender {bpy.app.version_string}, World: bundled `{args.hdri}.exr`", ""]
    scene, image = build_scene(args.hdri)
    original = world.image_pixels(image)
    h, w = original.shape[:2]
    rows = [box_downsample(original, max(1, w // 512))]
    titles = [f"{args.hdri}.exr (the World)"]
    summary = {}
    for L in (2, 4):
        t = time.perf_counter()
        light = world.world_light(scene, L)
        dt = time.perf_counter() - t
        np.savetxt(out / f"env_L{L}.txt", light.coeffs, fmt="%.9g")
        summary[f"L{L}"] = light.coeffs.tolist()
        rh, rw = rows[0].shape[:2]
        recon = envmap.render_equirect(light.coeffs, rh, rw)
        rows.append(np.clip(recon, 0, None))
        titles.append(f"its degree-{L} reconstruction: {light.coeffs.shape[0]} coefficients per channel")
        report.append(f"- degree {L}: {light.coeffs.shape[0]} coefficients from {light.detail}, "
                      f"{dt * 1e3:.1f} ms; L00 = {np.round(light.coeffs[0], 4).tolist()}")
    (out / "environment.json").write_text(json.dumps(
        {"frame": "Blender world, Z up", "ordering": "k = l(l+1)+m", "basis": "real SH, Condon-Shortley",
         "hdri": args.hdri, **summary}, indent=1))
    # One exposure for all rows: the reconstruction's mean brightness maps to mid-grey.
    exposure = 0.18 / max(float(rows[1].mean()), 1e-6)
    figures.sheet(out / "environment.png", [(t, figures.srgb8(r, exposure)) for t, r in zip(titles, rows)],
                  columns=1, caption="black: the band-limited light rings below zero (a window removes it)")
    report += ["", "![environment: the HDRI, degree 2, degree 4](environment.png)", ""]
    report += render_modes(scene, out, args)
    report += glossy_compare.report(glossy_compare.compare(out, envmap, devext.submodule(name, "prt_addon.sh")))
    (out / "report.md").write_text("\n".join(report) + "\n")
    print("\n".join(report))
    print(f"wrote {out}/environment.png, env_L2.txt, env_L4.txt, environment.json, report.md")


def add_objects():
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=24, y_subdivisions=24, size=5)
    plane = bpy.context.active_object
    plane.name = "Ground"
    bpy.ops.mesh.primitive_monkey_add(location=(0, 0, 0.95), rotation=(-0.35, 0, 0))
    monkey = bpy.context.active_object
    mod = monkey.modifiers.new("Subdivision", "SUBSURF")
    mod.levels = 2
    bpy.ops.object.modifier_apply(modifier=mod.name)
    bpy.ops.object.shade_smooth()
    bpy.context.view_layer.update()  # resting on the ground, as an artist snaps it: contact shadows show
    monkey.location.z -= min((monkey.matrix_world @ v.co).z for v in monkey.data.vertices)
    for obj, colour in ((plane, (0.8, 0.8, 0.8)), (monkey, (0.85, 0.45, 0.2))):
        mat = bpy.data.materials.new(f"{obj.name} paint")
        mat.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (*colour, 1)
        obj.data.materials.append(mat)
    return plane, monkey


def setup_render(scene, width):
    cam_data = bpy.data.cameras.new("Camera")
    cam_data.lens = 40
    cam = bpy.data.objects.new("Camera", cam_data)
    scene.collection.objects.link(cam)
    cam.location = (3.4, -4.4, 2.5)
    cam.rotation_euler = (Vector((0, 0, 0.55)) - cam.location).to_track_quat("-Z", "Y").to_euler()
    scene.camera = cam
    r = scene.render
    r.engine = "BLENDER_EEVEE"
    r.resolution_x, r.resolution_y, r.resolution_percentage = width, width * 3 // 4, 100
    r.image_settings.file_format = "PNG"
    scene.eevee.taa_render_samples = 8
    if hasattr(scene.eevee, "use_shadows"):  # PRT carries the shadows; Eevee's cost most of a frame
        scene.eevee.use_shadows = False
    scene.view_settings.view_transform = "Standard"


def render_still(scene, path):
    scene.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)


def select(*objs):
    for o in bpy.context.view_layer.objects:
        o.select_set(o in objs)
    bpy.context.view_layer.objects.active = objs[0]


def render_modes(scene, out, args):
    plane, monkey = add_objects()
    setup_render(scene, args.size)
    scene.prt.degree = 2
    bpy.ops.prt.project_world()
    scene.prt.exposure = 0.6
    lines = ["", "## Bakes (Suzanne level 2 on a plane, degree 2, 256 samples)", "",
             "| mode | vertices | rays | bake time | bounces |", "|---|---|---|---|---|"]
    for mode in ("UNSHADOWED", "SHADOWED", "INTERREFLECTED"):
        select(monkey, plane)
        bpy.ops.prt.remove_shading()
        bpy.ops.prt.bake(mode=mode, degree=2, samples=256, bounces=0)
        meta = monkey.data["prt_bake"]
        lines.append(f"| {mode.lower()} | {len(monkey.data.vertices) + len(plane.data.vertices)} | "
                     f"{meta['rays']:,} | {meta['seconds']:.2f} s | {meta['bounces']} |")
        bpy.ops.prt.assign_shading()
        t = time.perf_counter()
        render_still(scene, out / f"prt_{mode.lower()}.png")
        print(f"rendered {mode.lower()} in {time.perf_counter() - t:.1f} s")
    lines += modes_sheet(out)
    lines += texel_floor(scene, out, plane, monkey)
    lines += turntable(scene, out, args.frames)
    bpy.ops.wm.save_as_mainfile(filepath=str((out / "demo.blend").resolve()))
    return lines


def modes_sheet(out):
    """The three modes labelled side by side, and where shadowing changes them (false colour)."""
    shots = {m: figures.read_png(out / f"prt_{m}.png").astype(np.float64) for m in
             ("unshadowed", "shadowed", "interreflected")}
    change = figures.heat(shots["unshadowed"] - shots["shadowed"], 64.0)
    mean = float(np.mean(np.abs(shots["unshadowed"] - shots["shadowed"])))
    figures.sheet(out / "modes.png", [
        ("unshadowed: the cosine only", shots["unshadowed"].astype(np.uint8)),
        ("shadowed: the sky each point sees", shots["shadowed"].astype(np.uint8)),
        ("interreflected: + light bounced in color", shots["interreflected"].astype(np.uint8)),
        ("unshadowed - shadowed (white: 64/255)", change)], columns=2)
    return ["", f"Shadowing changes the picture by {mean:.1f}/255 on average, most under the chin where "
            "Suzanne rests on the plane. ![the three modes, labelled](modes.png)", ""]


def texel_floor(scene, out, ground, monkey):
    """The ground replaced by a 4-vertex floor, baked per vertex (four values: it cannot show
    Suzanne's contact shadow) and then per texel (its 512² texels do), rendered side by side."""
    bpy.ops.mesh.primitive_plane_add(size=5)
    floor = bpy.context.active_object
    floor.name = "Floor"
    floor.data.materials.append(bpy.data.materials["Ground paint"])  # the original, not its PRT copy
    ground.hide_render = True
    ground.hide_set(True)
    shots = []
    for target, kw in (("VERTICES", {}), ("TEXELS", dict(resolution=512))):
        select(floor)
        if shots:  # the vertex bake's material and attributes go before the texel bake
            bpy.ops.prt.remove_shading()
            bpy.ops.prt.clear_bake()
        bpy.ops.prt.bake(mode="SHADOWED", degree=2, samples=256, target=target, **kw)
        bpy.ops.prt.assign_shading()
        path = out / ("prt_texel_floor.png" if target == "TEXELS" else "prt_vertex_floor.png")
        render_still(scene, path)
        shots.append(figures.read_png(path))
    meta = floor.data["prt_texel_bake"]
    figures.sheet(out / "floor_vertex_vs_texel.png", [
        ("4-vertex floor, per vertex: four values, no shadow", shots[0]),
        ("the same floor, per texel (512 x 512)", shots[1])])
    return ["## A 4-vertex floor: per vertex, then per texel", "",
            f"512×512 texels, shadowed, {meta['rays']:,} rays in {meta['seconds']:.2f} s; Suzanne keeps its "
            "interreflected vertex bake. ![4-vertex floor per vertex and per texel](floor_vertex_vs_texel.png)", ""]


def turntable(scene, out, frames):
    from PIL import Image

    scene.prt.sync_world = True
    scene.render.resolution_percentage = 60
    scene.eevee.taa_render_samples = 4
    paths, t = [], time.perf_counter()
    for i in range(frames):
        scene.prt.env_rotation = (0.0, 0.0, 2 * math.pi * i / frames)
        path = out / "turntable" / f"frame_{i:03d}.png"
        path.parent.mkdir(exist_ok=True)
        render_still(scene, path)
        paths.append(path)
    dt = time.perf_counter() - t
    images = [Image.open(p).convert("P", palette=Image.Palette.ADAPTIVE) for p in paths]
    images[0].save(out / "turntable.gif", save_all=True, append_images=images[1:], duration=80, loop=0)
    # keyframe the rotation in the saved file so a user can render the animation themselves
    scene.prt.env_rotation = (0, 0, 0)
    scene.prt.keyframe_insert("env_rotation", index=2, frame=1)
    scene.prt.env_rotation = (0, 0, 2 * math.pi)
    scene.prt.keyframe_insert("env_rotation", index=2, frame=frames + 1)
    scene.frame_start, scene.frame_end = 1, frames
    scene.render.resolution_percentage = 100
    return [f"Turntable: {frames} frames, the SH light rotated exactly per frame, no re-bake; "
            f"{dt:.1f} s rendering (Eevee). ![turntable](turntable.gif)"]


if __name__ == "__main__":
    main()
