"""Glossy PRT (Eevee) beside Cycles' Glossy BSDF of the same roughness, under the same band-limited World.

The World is the courtyard HDRI's plain degree-3 SH reconstruction (no window: the window would
change the light itself) written as an equirect image, clamped at 0 where it rings below zero —
Cycles emits nothing there anyway — so both renderers see that image, PRT its degree-3 projection
(the World projected as diffuse rays see it). Suzanne (subdivision 2) has a
white Glossy BSDF (multiscatter GGX); a floor below shadows it (hidden from the camera in both
renders). PRT: a GLOSSY bake at degree 3, shown through *Use PRT in Renders* in Eevee. Cycles: the
original material, direct light only (no bounces: lobe × visibility × environment, what the PRT
bake carries), no denoising. The relative RMS is over the pixels both renders cover.

Used by `make demo` (``compare(out)``) and runnable alone:
``PYTHONPATH=.:tests:scripts .venv/bin/python scripts/glossy_compare.py --out out``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import bpy
import numpy as np
from bpy_scenes import new_material, new_world, smooth_suzanne
from mathutils import Vector

ROUGHNESS = 0.65  # sharper than degree 3 carries (0.60) would be clamped: a fair match
DEGREE = 3


def _read_exr(path):
    import OpenImageIO as oiio

    inp = oiio.ImageInput.open(str(path))
    px = np.asarray(inp.read_image(0, 0, 0, 4, oiio.FLOAT), np.float64)
    inp.close()
    return px


def _band_limited_world(scene, envmap, sh, out):
    folder = Path(bpy.utils.system_resource("DATAFILES", path="studiolights/world"))
    pixels = envmap.load_image(str(folder / "courtyard.exr")).pixels
    coeffs = envmap.project_equirect(pixels, DEGREE)  # plain: no window
    path = out / "courtyard_L3.exr"
    envmap.save_image(path, np.maximum(envmap.render_equirect(coeffs, 256, 512), 0.0).astype(np.float32))
    world = new_world("Band-limited courtyard")
    tex = world.node_tree.nodes.new("ShaderNodeTexEnvironment")
    tex.image = bpy.data.images.load(str(path))
    world.node_tree.links.new(tex.outputs["Color"], world.node_tree.nodes["Background"].inputs["Color"])
    world.cycles.sampling_method = "MANUAL"  # importance-sample the map (Cycles' noise, not a bias)
    scene.world = world


def _objects():
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=20, y_subdivisions=20, size=6)
    floor = bpy.context.active_object
    floor.visible_camera = False  # it shadows, it is not compared
    monkey = smooth_suzanne(2, location=(0, 0, 1.0))
    monkey.rotation_euler = (-0.35, 0, 0)
    mat = new_material("Glossy white")
    nt = mat.node_tree
    glossy = nt.nodes.new("ShaderNodeBsdfAnisotropic")
    glossy.inputs["Roughness"].default_value = ROUGHNESS
    glossy.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
    out = nt.nodes["Material Output"]
    nt.links.new(glossy.outputs[0], out.inputs["Surface"])
    monkey.data.materials.append(mat)
    return floor, monkey


def _camera(scene, size):
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    cam.data.lens = 50
    scene.collection.objects.link(cam)
    cam.location = (3.0, -4.0, 2.4)
    cam.rotation_euler = (Vector((0, 0, 0.95)) - cam.location).to_track_quat("-Z", "Y").to_euler()
    scene.camera = cam
    r = scene.render
    r.resolution_x = r.resolution_y = size
    r.resolution_percentage = 100
    r.film_transparent = True
    r.image_settings.file_format = "OPEN_EXR"
    r.image_settings.color_depth = "32"
    scene.view_settings.view_transform = "Standard"


def _render(scene, path):
    scene.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)
    return _read_exr(path)


def compare(out: Path, envmap, sh, size: int = 256, samples: int = 512) -> dict:
    """Render both and write ``glossy_vs_cycles.png`` (labelled, with their difference); returns the figures."""
    import figures

    out.mkdir(parents=True, exist_ok=True)
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    scene = bpy.context.scene
    _band_limited_world(scene, envmap, sh, out)
    floor, monkey = _objects()
    _camera(scene, size)
    scene.prt.degree = DEGREE
    bpy.ops.prt.project_world()
    for o in bpy.context.view_layer.objects:
        o.select_set(o is monkey)
    bpy.context.view_layer.objects.active = monkey
    # direct light, as Cycles below (the floor's bounced light: tests/blender/test_cycles_reference.py)
    assert bpy.ops.prt.bake(mode="GLOSSY", degree=DEGREE, samples=1024, occluders="VISIBLE",
                            glossy_bounces=False) == {"FINISHED"}
    meta = monkey.data["prt_bake"]
    bpy.ops.prt.assign_shading()
    scene.render.engine = "BLENDER_EEVEE" if bpy.app.version >= (5, 0, 0) else "BLENDER_EEVEE_NEXT"
    scene.eevee.taa_render_samples = 16
    if hasattr(scene.eevee, "use_shadows"):  # PRT carries the shadows
        scene.eevee.use_shadows = False
    prt = _render(scene, out / "glossy_prt.exr")
    bpy.ops.prt.remove_shading()
    scene.render.engine = "CYCLES"
    scene.cycles.device, scene.cycles.samples, scene.cycles.use_denoising = "CPU", samples, False
    scene.cycles.max_bounces = 0  # direct light only: the environment through the lobe, shadowed
    cyc = _render(scene, out / "glossy_cycles.exr")
    both = (prt[..., 3] > 0.999) & (cyc[..., 3] > 0.999)
    diff = prt[..., :3][both] - cyc[..., :3][both]
    rel = float(np.sqrt(np.mean(diff ** 2) / np.mean(cyc[..., :3][both] ** 2)))
    exposure = 0.5 / float(np.mean(cyc[..., :3][both]))
    level = float(np.mean(cyc[..., :3][both]))
    gap = np.where(both[..., None], prt[..., :3] - cyc[..., :3], 0.0)
    figures.sheet(out / "glossy_vs_cycles.png", [
        ("PRT glossy, degree 3 (Eevee)", figures.srgb8(prt, exposure)),
        ("Cycles Glossy BSDF, direct light", figures.srgb8(cyc, exposure)),
        ("difference (white: 50% of the mean)", figures.heat(gap, 0.5 * level))],
        caption=f"relative RMS {100 * rel:.1f}% over {int(both.sum()):,} pixels")
    return dict(relative_rms=rel, pixels=int(both.sum()), bake_seconds=float(meta["seconds"]),
                vertices=len(monkey.data.vertices), samples=samples, roughness=ROUGHNESS, degree=DEGREE)


def report(figures: dict) -> list:
    return ["## Glossy PRT beside Cycles", "",
            f"Suzanne ({figures['vertices']:,} vertices), white Glossy BSDF, roughness {figures['roughness']}, "
            f"under the courtyard's degree-{figures['degree']} World; left PRT glossy in Eevee (bake "
            f"{figures['bake_seconds']:.2f} s), right Cycles ({figures['samples']} samples, direct light). "
            f"Relative RMS over {figures['pixels']:,} pixels: **{100 * figures['relative_rms']:.1f}%**.", "",
            "![glossy PRT (Eevee) | Cycles Glossy BSDF](glossy_vs_cycles.png)", ""]


if __name__ == "__main__":
    import devext

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    parser.add_argument("--out", default="out")
    args = parser.parse_args()
    user = devext.isolate_user_resources()
    name, _ = devext.enable_checkout(user)
    envmap, sh = (devext.submodule(name, f"prt_addon.{m}") for m in ("envmap", "sh"))
    figures = compare(Path(args.out), envmap, sh)
    print("\n".join(report(figures)))
