"""`make demo`: build the demo scene in bpy, project its World and write pictures + a report.

Writes into ``--out`` (default ``out/``):
  * ``env_L{2,4}.txt`` — the coefficients, one RGB row per coefficient (GAMES202 light.txt
    layout, Blender's Z-up frame), and ``environment.json`` with all of them;
  * ``environment.png`` — the bundled forest.exr (top) and its degree-2 and degree-4 SH
    reconstructions below, tone-mapped the same way;
  * ``report.md`` — what was done and how long it took.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import devext

USER_DIR = devext.isolate_user_resources()

import bpy
import numpy as np
from imageio import box_downsample, write_png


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
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    name, _ = devext.enable_checkout(USER_DIR)
    world = devext.submodule(name, "operators.world")
    envmap = devext.submodule(name, "prt_addon.envmap")

    report = ["# PRT Bake demo", "", f"Blender {bpy.app.version_string}, World: bundled `{args.hdri}.exr`", ""]
    scene, image = build_scene(args.hdri)
    original = world.image_pixels(image)
    h, w = original.shape[:2]
    rows = [box_downsample(original, max(1, w // 512))]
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
        report.append(f"- degree {L}: {light.coeffs.shape[0]} coefficients from {light.detail}, "
                      f"{dt * 1e3:.1f} ms; L00 = {np.round(light.coeffs[0], 4).tolist()}")
    (out / "environment.json").write_text(json.dumps(
        {"frame": "Blender world, Z up", "ordering": "k = l(l+1)+m", "basis": "real SH, Condon-Shortley",
         "hdri": args.hdri, **summary}, indent=1))
    # One exposure for all rows: the reconstruction's mean brightness maps to mid-grey.
    exposure = 0.18 / max(float(rows[1].mean()), 1e-6)
    write_png(out / "environment.png", np.concatenate(rows, axis=0), exposure)
    report += ["", "![environment: original, L=2, L=4](environment.png)", ""]
    (out / "report.md").write_text("\n".join(report) + "\n")
    print("\n".join(report))
    print(f"wrote {out}/environment.png, env_L2.txt, env_L4.txt, environment.json, report.md")


if __name__ == "__main__":
    main()
