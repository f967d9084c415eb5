"""Glossy PRT costs, side by side in one run (issue 15).

[1] Bake: the same rays per vertex as a diffuse shadowed bake (uniform QMC) against a glossy bake
    (matrix and diffuse vector from one ray set), Suzanne (subdivision 2) over a plane, degrees
    2–4: time ratio, and the stored floats per vertex.
[2] Relight, the core: ``M·L`` per vertex (the glossy light change) beside ``T·L`` (a diffuse
    one) at 10k and 100k vertices, degrees 2 and 3 (what the displays show) and 4.
[4] Bounced light (issue 40): Suzanne (level 2) over a red 20 × 20 plane, both receivers, 1,024
    rays: the bake with the plane's bounced light (the diffuse interreflected solution, then the
    glossy rows' closest hits) against the shadowed glossy bake, per pass; the floats per vertex;
    and the relight ``M_c·L_c`` per channel against ``M·L`` at 10k vertices.
[5] Compressed matrices (clustered PCA, :mod:`prt_addon.cpca`), Suzanne level 2, 1,024 rays,
    degrees 2–4, 64 clusters × 8 basis matrices: the fit's time and stated error, the floats per
    vertex, and the light change (``M·L`` of every row) raw and compressed at 8k and 100k rows (the
    bake's compressed rows repeated: the relight's cost does not depend on the values).
[6] Glossy texel bakes (issue 40): a copper plane under a sphere baked per texel at 256², 256
    rays, degrees 2–4: the bake's time, the atlas's floats per texel compressed (64 × 8) against
    the raw matrices', the stated error, and a light change (the texels' ``M·L`` and ``T·L``).
[3] Relight, in Blender: a glossy object with *Use PRT in Renders* at 10k and 100k vertices —
    ``apply_light`` after an environment rotation (the per-vertex M·L and T·L written for
    Eevee/Cycles), and the offscreen viewport draw after a rotation (its batch rebuilt).

    PYTHONPATH=.:tests:scripts .venv/bin/python bench/bench_glossy.py
"""

from __future__ import annotations

import math
from functools import partial

import numpy as np
from common import suzanne_on_plane, timed

from prt_addon import cpca, glossy, glossy_bounce, ray_budgets, sh, transport
from prt_addon.bake_input import BakeInput


def bake_costs():
    (mv, mt), (pv, pt) = suzanne_on_plane(2)
    print(f"[1] bake, Suzanne {mv.shape[0]:,} vertices over a plane, 1,024 rays per vertex")
    print("    degree | shadowed s | glossy s | ratio | floats/vertex diffuse → glossy")
    for degree in (2, 3, 4):
        kw = dict(occluders=pv[pt], degree=degree, samples=1024, seed=0)
        t_d, _ = timed(partial(transport.bake, mv, mt, mode="SHADOWED", sampler="qmc", **kw), 3)
        t_g, res = timed(partial(transport.bake, mv, mt, mode="GLOSSY", **kw), 3)
        K = sh.sh_count(degree)
        print(f"    {degree:6d} | {t_d:10.2f} | {t_g:8.2f} | {t_g / t_d:5.2f} | {K} → {K + res.glossy.shape[1]}")


def relight_core():
    print("[2] relight in the core (median of 7): M·L (glossy, one product over all rows; from the packed "
          "triangle) vs T·L (diffuse)")
    rng = np.random.default_rng(0)
    for V in (10_000, 100_000):
        for degree in (2, 3, 4):
            K = sh.sh_count(degree)
            packed = rng.normal(size=(V, glossy.pair_count(K))).astype(np.float32)
            T = rng.normal(size=(V, K)).astype(np.float32)
            light = rng.normal(size=(K, 3)).astype(np.float32)
            M = glossy.unpack_symmetric(packed, K)
            t_packed, _ = timed(partial(glossy.transferred, packed, light), 7)
            t_full, _ = timed(partial(glossy.apply, M, light), 7)
            t_diffuse, _ = timed(partial(np.matmul, T, light), 7)
            print(f"    {V:>7,} vertices, degree {degree}: M·L {1e3 * t_full:7.2f} ms (from packed "
                  f"{1e3 * t_packed:7.2f} ms), T·L {1e3 * t_diffuse:6.2f} ms — {t_full / t_diffuse:5.1f}×")


def bounced_costs():
    (mv, mt), (pv, pt) = suzanne_on_plane(2)
    verts, tris = np.vstack([mv, pv]), np.vstack([mt, pt + mv.shape[0]])
    albedo = np.zeros((verts.shape[0], 3))
    albedo[mv.shape[0]:] = (0.8, 0.15, 0.1)
    inp, rows, mine = BakeInput.build(verts, tris), np.arange(verts.shape[0]), np.arange(mv.shape[0])
    print(f"[4] bounced light, Suzanne {mv.shape[0]:,} vertices over a red plane, 1,024 rays (median of 3)")
    print("    degree | shadowed glossy s | diffuse pass s | bounced glossy pass s | pass ratio | floats/vertex | "
          "relight 10k ms (symmetric → per channel)")
    rng = np.random.default_rng(0)
    for degree in (2, 3, 4):
        kw = dict(inputs=inp, degree=degree, samples=1024, seed=0)
        t_plain, _ = timed(partial(transport.bake, mode="GLOSSY", vertices=mine, **kw), 3)
        t_diffuse, diffuse = timed(partial(transport.drain, ray_budgets.bake_steps(
            inp, rows, None, mode="INTERREFLECTED", albedo=albedo, bounces=2, samples=1024, degree=degree)), 1)
        t_bounced, res = timed(partial(transport.bake, mode="GLOSSY", vertices=mine, radiance=diffuse.transport,
                                       **kw), 3)
        K = sh.sh_count(degree)
        M = glossy.unpack_symmetric(rng.normal(size=(10_000, glossy.pair_count(K))).astype(np.float32), K)
        M_rgb = np.repeat(M[..., None], 3, -1)
        light = rng.normal(size=(K, 3)).astype(np.float32)
        t_sym, _ = timed(partial(glossy.apply, M, light), 7)
        t_rgb, _ = timed(partial(glossy_bounce.apply, M_rgb, light), 7)
        print(f"    {degree:6d} | {t_plain:17.2f} | {t_diffuse:14.2f} | {t_bounced:21.2f} | "
              f"{t_bounced / t_plain:10.2f} | {K + glossy.pair_count(K)} → {3 * K + res.glossy.shape[1]} | "
              f"{1e3 * t_sym:.2f} → {1e3 * t_rgb:.2f}")
    inp.close()


def compressed_costs(clusters: int = 64, basis: int = 8):
    (mv, mt), (pv, pt) = suzanne_on_plane(2)
    print(f"[5] compressed matrices, Suzanne {mv.shape[0]:,} vertices, {clusters} clusters × {basis} (median of 5)")
    print("    degree | fit s | stated error | floats/vertex raw → compressed | light change ms raw → compressed "
          "(8k rows; 100k rows)")
    rng = np.random.default_rng(0)
    for degree in (2, 3, 4):
        K = sh.sh_count(degree)
        res = transport.bake(mv, mt, occluders=pv[pt], mode="GLOSSY", degree=degree, samples=1024)
        t_fit, comp = timed(partial(cpca.compress, res.glossy, K, False, clusters, basis), 1)
        light = rng.normal(size=(K, 3)).astype(np.float32)
        times = []
        for rows in (mv.shape[0], 100_000):
            pick = np.arange(rows) % mv.shape[0]
            packed = np.ascontiguousarray(res.glossy[pick])
            big = cpca.Compressed(comp.cluster[pick], comp.weights[pick], comp.means, comp.bases, comp.error)
            t_raw, _ = timed(partial(glossy.transferred, packed, light), 5)
            big.groups  # noqa: B018 — made once per bake, as the display keeps it
            t_cpca, _ = timed(partial(cpca.incident, big, K, False, light), 5)
            times.append(f"{1e3 * t_raw:.2f} → {1e3 * t_cpca:.2f}")
        print(f"    {degree:6d} | {t_fit:5.2f} | {100 * comp.error:11.2f}% | {res.glossy.shape[1]} → "
              f"{comp.floats() / mv.shape[0]:.1f} | {'; '.join(times)}")


def texel_costs():
    import os
    import time
    from pathlib import Path

    import bpy
    import devext
    from bpy_scenes import add_mesh, new_material, select_only, uniform_world

    name, _ = devext.enable_checkout(Path(os.environ["BLENDER_USER_RESOURCES"]).parent, "prt_bench")
    tg = devext.submodule(name, "operators.kinds.texel_glossy")
    images = devext.submodule(name, "operators.store.texel_images")
    light_mod = devext.submodule(name, "operators.show.light_state")
    print("[6] glossy texel bakes, a copper plane under a sphere, 256² texels, 256 rays (light change: median of 5)")
    print("    degree | bake s | floats/texel raw → stored | stated error | light change ms")
    for degree in (2, 3, 4):
        bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
        scene = bpy.context.scene
        uniform_world(scene)
        bpy.ops.prt.project_world()
        add_mesh("uv_sphere", segments=32, ring_count=16, radius=0.4, location=(0.3, -0.2, 0.6))
        plane = add_mesh("plane", size=3)
        copper = new_material("Copper")
        p = copper.node_tree.nodes["Principled BSDF"]
        p.inputs["Metallic"].default_value, p.inputs["Roughness"].default_value = 1.0, 0.7
        plane.data.materials.append(copper)
        select_only(plane)
        t = time.perf_counter()
        bpy.ops.prt.bake(mode="GLOSSY", degree=degree, samples=256, target="TEXELS", resolution=256)
        bake_s = time.perf_counter() - t
        meta = images.read_meta(plane.data)
        light = light_mod.current_light(scene)
        t_relight, _ = timed(partial(tg.values, plane, meta, light, degree), 5)
        K = sh.sh_count(degree)
        raw = K * (3 if meta.rgb else 1) + (3 * K * K if meta.rgb else glossy.pair_count(K))
        stored = meta.texel_floats() + meta.cluster_table_size() / 256 ** 2
        print(f"    {degree:6d} | {bake_s:6.2f} | {raw} → {stored:.1f} | {100 * meta.compression_error:11.2f}% | "
              f"{1e3 * t_relight:.1f}")


def relight_blender():
    import os
    from pathlib import Path

    import bpy
    import devext
    import gpu
    from bpy_scenes import image_world, new_material, select_only

    name, _ = devext.enable_checkout(Path(os.environ["BLENDER_USER_RESOURCES"]).parent, "prt_bench")
    overlay = devext.submodule(name, "operators.show.viewport_draw")
    light_mod = devext.submodule(name, "operators.show.light_state")
    try:
        gpu.init()
        can_draw = True
    except Exception:  # noqa: BLE001 — no EGL here: skip the draw
        can_draw = False
    print("[3] relight in Blender (median of 5): a glossy object shown in renders")
    for V in (10_000, 100_000):
        bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
        scene = bpy.context.scene
        image_world(scene, Path(bpy.utils.system_resource("DATAFILES", path="studiolights/world")) / "sunset.exr")
        scene.prt.degree = 3
        bpy.ops.prt.project_world()
        side = int(math.sqrt(V)) - 1
        bpy.ops.mesh.primitive_grid_add(x_subdivisions=side, y_subdivisions=side, size=4)
        obj = bpy.context.active_object
        obj.data.materials.append(new_material("Gloss"))
        select_only(obj)
        assert bpy.ops.prt.bake(mode="GLOSSY", degree=3, samples=16, plan=False) == {"FINISHED"}
        assert bpy.ops.prt.assign_shading() == {"FINISHED"}
        angle = iter(np.linspace(0.1, 6.0, 100))
        t_apply, _ = timed(partial(_rotate, scene, angle, light_mod.apply_light), 5)
        line = f"    {len(obj.data.vertices):>7,} vertices, degree 3: apply_light {1e3 * t_apply:7.1f} ms"
        if can_draw:
            off = gpu.types.GPUOffScreen(256, 256, format="RGBA32F")
            deps = bpy.context.evaluated_depsgraph_get()
            draw = partial(_draw_into, off, overlay, [obj.evaluated_get(deps)], np.diag([0.5, 0.5, -0.05, 1.0]))
            t_draw, _ = timed(partial(_rotate, scene, angle, draw), 5)
            off.free()
            line += f", viewport draw after a rotation {1e3 * t_draw:7.1f} ms"
        print(line)


def _rotate(scene, angles, then):
    """Turn the environment to the next angle (no update callback), then run ``then(scene)``."""
    scene.prt["env_rotation"] = (0.0, 0.0, float(next(angles)))
    return then(scene)


def _draw_into(off, overlay, objects, projection, scene):
    with off.bind():
        return overlay.draw_objects(objects, scene, projection)


if __name__ == "__main__":
    bake_costs()
    relight_core()
    bounced_costs()
    compressed_costs()
    texel_costs()
    relight_blender()
