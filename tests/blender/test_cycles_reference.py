"""Cycles as ground truth: Suzanne on a plane under the plain degree-2 SH reconstruction of
Blender's bundled forest.exr (issue 37: not the non-negative window, which changes the light
itself by 52% RMS over the sphere here).

The World is that reconstruction written as an equirect EXR; Cycles clamps its negative
radiance (a third of the sphere) to 0, so Cycles sees ``max(L₂(ω), 0)`` and we light our bake
with that image's own degree-2 projection: what is left is sampling noise, geometry handling and
the clamped light's degree ≥ 3 part (the band limit, small for diffuse light). Cycles' DIFFUSE
bake without the COLOR pass is irradiance/π per vertex — the same quantity as our shading.
"""

import bpy
import numpy as np
import pytest
from bpy_scenes import add_mesh, cycles_image_bake, cycles_vertex_bake, select_only, smooth_suzanne

pytestmark = pytest.mark.slow


@pytest.fixture
def core(addon):
    class Core:
        envmap = addon.sub("prt_addon.envmap")
        sh = addon.sub("prt_addon.sh")
        shading = addon.sub("prt_addon.shading")
        ops = addon.sub("operators")
    return Core


def _band_limited_world(scene, core, bundled_hdri, tmp_path, light_degree=2):
    """The World of the module doc; returns its image's projection at ``light_degree``."""
    px = core.envmap.load_image(bundled_hdri("forest")).pixels
    coeffs = core.envmap.project_equirect(px, 2)  # plain: no window
    img = core.envmap.render_equirect(coeffs, 128, 256)
    assert img.min() < 0  # the band limit rings below zero …
    img = np.maximum(img, 0.0).astype(np.float32)  # … where Cycles emits nothing (PLATFORM-NOTES)
    path = tmp_path / "forest_L2.exr"
    core.envmap.save_image(path, img)
    world = bpy.data.worlds.new("Band-limited forest")
    nt = world.node_tree
    env = nt.nodes.new("ShaderNodeTexEnvironment")
    env.image = bpy.data.images.load(str(path))
    env.interpolation = "Linear"
    nt.links.new(env.outputs["Color"], nt.nodes["Background"].inputs["Color"])
    scene.world = world
    return core.envmap.project_equirect(img, light_degree)


def _scene(scene, albedo):
    plane = add_mesh("grid", x_subdivisions=16, y_subdivisions=16, size=6)
    # Subdivided and applied: at 507 vertices Cycles' per-face-corner evaluation (rays below
    # each incident face's plane count as blocked: the shading terminator) differs from the
    # smooth surface's value at the vertex by ~8%; at level 2 the facets are small enough.
    monkey = smooth_suzanne(2)
    mat = bpy.data.materials.new("Diffuse")
    bsdf = mat.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = (*albedo, 1.0)
    bsdf.inputs["Roughness"].default_value = 1.0
    bsdf.inputs["Specular IOR Level"].default_value = 0.0
    for o in (plane, monkey):
        o.data.materials.append(mat)
    return plane, monkey


def _suzanne_over_a_four_vertex_floor(scene, albedo):
    _, monkey = _scene(scene, albedo)
    bpy.data.objects.remove(bpy.data.objects["Grid"])
    floor = add_mesh("plane", size=6)
    floor.data.materials.append(monkey.data.materials[0])
    return monkey, floor


def _rel_rms(a, b):
    return float(np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean(b ** 2)))


def test_shadowed_matches_cycles_direct(scene, core, bundled_hdri, tmp_path):
    """Shadowed transport against Cycles' DIRECT bake under the plain SH World: at degree 6 the
    clamped light's band limit is small, so what is left is the transport's error; at degree 2
    it is what users see of the same World, band limit included."""
    light = _band_limited_world(scene, core, bundled_hdri, tmp_path, light_degree=6)
    plane, monkey = _scene(scene, (0.8, 0.8, 0.8))
    reference = cycles_vertex_bake(scene, monkey, {"DIRECT"}, 512)
    select_only(monkey)
    errors = {}
    for degree in (6, 2):
        assert bpy.ops.prt.bake(mode="SHADOWED", degree=degree, samples=2048, occluders="VISIBLE") == {"FINISHED"}
        T, _ = core.ops.read_transport(monkey)
        errors[degree] = _rel_rms(core.shading.shade(T, core.sh.fit_coeffs(light, T.shape[1])), reference)
    print(f"shadowed vs Cycles DIRECT: relative RMS {errors[6]:.4f} at degree 6, {errors[2]:.4f} at degree 2")
    # both estimators' noise (512 spp Cycles, 2048 rays ours: ≈ 0.2% each), Cycles' shading
    # terminator at subdivision 2 (≈ 0.4%, PLATFORM-NOTES) and what is left of the band limit at
    # degree 6; measured 0.37% under the windowed World before (docs/performance.md)
    assert errors[6] <= 0.008
    # degree 2 adds the clamped light's degree 3–6 part, which a degree-2 bake cannot see: a
    # real error users see, bounded here so that it cannot grow unnoticed
    assert errors[6] < errors[2] <= 0.02


def test_interreflected_matches_cycles_direct_indirect(scene, core, bundled_hdri, tmp_path):
    light = _band_limited_world(scene, core, bundled_hdri, tmp_path)
    albedo = (0.7, 0.5, 0.3)
    plane, monkey = _scene(scene, albedo)
    reference = cycles_vertex_bake(scene, monkey, {"DIRECT", "INDIRECT"}, 512)
    select_only(monkey, plane)
    assert bpy.ops.prt.bake(mode="INTERREFLECTED", degree=2, samples=2048, bounces=3) == {"FINISHED"}
    T, meta = core.ops.read_transport(monkey)
    assert meta["bounces"] == 3
    # our RGB transport includes the receiving surface's albedo; Cycles without COLOR does not
    ours = core.shading.shade(T, light) / np.asarray(albedo)
    err = _rel_rms(ours, reference)
    print(f"interreflected (3 bounces) vs Cycles DIRECT+INDIRECT: relative RMS {err:.4f}")
    # the above, plus bounce nodes interpolated linearly across triangles where Cycles shades
    # every point, plus the degree-2 band limit; measured 1.31% (1.05% under the windowed World
    # before; docs/performance.md; 1.86% before the plane got bounce nodes)
    assert err <= 0.03


def test_unselected_floor_bounces_light_like_cycles(scene, core, bundled_hdri, tmp_path):
    """Light from every surface: Suzanne alone selected over a plane that is not selected,
    interreflected — the plane bounces light with its own albedo (it only blocked before: 30%
    too dark) — agrees with Cycles' DIFFUSE direct+indirect bake to ≤ 3% relative RMS."""
    light = _band_limited_world(scene, core, bundled_hdri, tmp_path)
    albedo = (0.8, 0.8, 0.8)
    plane, monkey = _scene(scene, albedo)
    reference = cycles_vertex_bake(scene, monkey, {"DIRECT", "INDIRECT"}, 512)
    select_only(monkey)
    assert bpy.ops.prt.bake(mode="INTERREFLECTED", degree=2, samples=1024, bounces=3) == {"FINISHED"}
    T, _ = core.ops.read_transport(monkey)
    err = _rel_rms(core.shading.shade(T, light) / np.asarray(albedo), reference)
    print(f"Suzanne over an unselected plane vs Cycles: relative RMS {err:.4f}")
    assert err <= 0.03  # noise, bounce-node interpolation and the band limit, as above; measured 1.60%


def test_coarse_four_vertex_floor_gets_bounce_nodes(scene, core, bundled_hdri, tmp_path):
    """A 4-vertex floor baked with Suzanne: its bounce nodes (refined to the receivers' detail)
    carry the contact shadow, so Suzanne agrees with Cycles to ≤ 3% (5.6% with one value per
    floor corner before)."""
    light = _band_limited_world(scene, core, bundled_hdri, tmp_path)
    albedo = (0.8, 0.8, 0.8)
    monkey, floor = _suzanne_over_a_four_vertex_floor(scene, albedo)
    reference = cycles_vertex_bake(scene, monkey, {"DIRECT", "INDIRECT"}, 512)
    select_only(monkey, floor)
    assert bpy.ops.prt.bake(mode="INTERREFLECTED", degree=2, samples=1024, bounces=3) == {"FINISHED"}
    T, _ = core.ops.read_transport(monkey)
    assert core.ops.read_transport(floor)[0].shape[0] == 4  # the floor stores its own 4 vertices
    err = _rel_rms(core.shading.shade(T, light) / np.asarray(albedo), reference)
    print(f"Suzanne with a 4-vertex floor vs Cycles: relative RMS {err:.4f}")
    assert err <= 0.03  # as above; measured 1.59% (docs/performance.md)


@pytest.mark.parametrize("mode, R, samples, spp", [("SHADOWED", 256, 512, 256), ("INTERREFLECTED", 128, 512, 512)])
def test_texel_contact_shadow_on_a_four_vertex_plane_matches_cycles(scene, core, bundled_hdri, tmp_path, mode, R,
                                                                     samples, spp):
    """Per texel, a 4-vertex plane shows Suzanne's shadow (per vertex it cannot): its texels agree
    with Cycles' DIFFUSE bake of the plane to an image of the same resolution — direct light, or
    direct and indirect (the plane's texels gather the light Suzanne bounces, 3 bounces)."""
    light = _band_limited_world(scene, core, bundled_hdri, tmp_path)
    albedo = (0.8, 0.8, 0.8)
    monkey, floor = _suzanne_over_a_four_vertex_floor(scene, albedo)
    passes = {"DIRECT"} if mode == "SHADOWED" else {"DIRECT", "INDIRECT"}
    reference, baked = cycles_image_bake(scene, floor, passes, spp, R)
    select_only(floor)
    assert bpy.ops.prt.bake(mode=mode, degree=2, samples=samples, bounces=3, target="TEXELS",
                            resolution=R) == {"FINISHED"}
    T, valid, _ = core.ops.read_texel_transport(floor)
    ours = core.shading.shade(T.reshape(R * R, *T.shape[2:]), light).reshape(R, R, 3)
    if mode == "INTERREFLECTED":
        ours = ours / np.asarray(albedo)  # our RGB transport includes the albedo; Cycles without COLOR not
    both = valid & baked
    assert both.mean() > 0.95
    err = _rel_rms(ours[both], reference[both])
    shadow = reference[both].mean(axis=1).min()
    print(f"texel plane ({mode.lower()}) vs Cycles image bake: relative RMS {err:.4f} "
          f"(darkest Cycles texel {shadow:.3f})")
    assert shadow < 0.8 * reference[both].mean()  # the contact shadow is there to be compared
    # both estimators' noise (Cycles at 256–512 spp, ≈ 1–2% per texel; ours ≈ 0.4%) and,
    # interreflected, Suzanne's bounce light interpolated across her bounce nodes (docs/performance.md)
    assert err <= 0.03
