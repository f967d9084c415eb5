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
        lobes = addon.sub("prt_addon.lobes")
        ops = addon.sub("operators")
    return Core


def _band_limited_world(scene, core, bundled_hdri, tmp_path, light_degree=2, hdri="forest", degree=2):
    """The World of the module doc; returns its image's projection at ``light_degree``."""
    px = core.envmap.load_image(bundled_hdri(hdri)).pixels
    coeffs = core.envmap.project_equirect(px, degree)  # plain: no window
    img = core.envmap.render_equirect(coeffs, 128, 256)
    assert img.min() < 0  # the band limit rings below zero …
    img = np.maximum(img, 0.0).astype(np.float32)  # … where Cycles emits nothing (PLATFORM-NOTES)
    path = tmp_path / f"{hdri}_L{degree}.exr"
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


def _tori(finishes, segments=(64, 24)):
    """A row of smooth tori (one Principled material each: roughness, metallic, base colour) of
    ``segments`` (major, minor), tilted toward the camera, over a floor that shadows them and is
    hidden from the camera."""
    from bpy_scenes import new_material

    floor = add_mesh("plane", size=30)
    floor.visible_camera = False
    tori = []
    for i, (rough, metallic, base) in enumerate(finishes):
        bpy.ops.mesh.primitive_torus_add(major_segments=segments[0], minor_segments=segments[1],
                                         major_radius=0.8, minor_radius=0.32,
                                         location=(2.1 * (i - (len(finishes) - 1) / 2), 0.0, 0.9),
                                         rotation=(1.1, 0.0, 0.3))
        torus = bpy.context.active_object
        bpy.ops.object.shade_smooth()
        mat = new_material(f"Finish {i}")
        p = mat.node_tree.nodes["Principled BSDF"]
        p.inputs["Roughness"].default_value, p.inputs["Metallic"].default_value = rough, metallic
        p.inputs["Base Color"].default_value = (*base, 1.0)
        torus.data.materials.append(mat)
        tori.append(torus)
    return floor, tori


def _row_camera(scene, width, height):
    from mathutils import Vector

    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(cam)
    cam.data.type, cam.data.ortho_scale = "ORTHO", 8.6
    cam.location = (0.0, -9.0, 3.2)
    cam.rotation_euler = (Vector((0.0, 0.0, 0.9)) - cam.location).to_track_quat("-Z", "Y").to_euler()
    scene.camera = cam
    r = scene.render
    r.resolution_x, r.resolution_y, r.resolution_percentage = width, height, 100
    r.film_transparent = True
    r.image_settings.file_format, r.image_settings.color_depth = "OPEN_EXR", "32"
    scene.view_settings.view_transform = "Standard"


def _render_exr(scene, path):
    import OpenImageIO as oiio

    scene.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)
    inp = oiio.ImageInput.open(str(path))
    px = np.asarray(inp.read_image(0, 0, 0, 4, oiio.FLOAT), np.float64)
    inp.close()
    return px


def _blocks(img, mask, size=4):
    """Means over size × size pixel blocks wholly inside ``mask`` (Cycles' noise averages down)."""
    H, W = mask.shape
    h, w = H // size, W // size
    full = mask[:h * size, :w * size].reshape(h, size, w, size).all(axis=(1, 3))
    means = img[:h * size, :w * size].reshape(h, size, w, size, -1).mean(axis=(1, 3))
    return means[full]


METALS = ((0.5, 1.0, (0.95, 0.64, 0.54)), (0.7, 1.0, (0.95, 0.64, 0.54)), (0.9, 1.0, (0.95, 0.64, 0.54)),
          (0.5, 0.0, (0.6, 0.3, 0.2)))


@pytest.mark.parametrize("degree", [3, 6])
def test_glossy_metals_match_cycles_by_view(scene, core, bundled_hdri, tmp_path, degree):
    """Issue 37: copper tori (Principled metallic, roughness 0.5 / 0.7 / 0.9) and a dielectric one
    under *sunrise*'s plain degree-L SH World (L = the bake's), PRT glossy (Eevee) against Cycles
    (direct light, the same World), relative RMS over 4 × 4-pixel blocks of each torus. A lobe about the
    reflected view direction with constant weights was 20.7 / 10.0 / 24.8% (dielectric 2.6%) off
    here at degree 3; the view lobe (leaning toward the normal, stretching), Fresnel and
    multiscatter energy by n·v: 9.8 / 2.8 / 3.0% (1.7%) at degree 3 — roughness 0.5 needs degree
    6 — and 3.9 / 1.4 / 2.2% (0.8%) at degree 6 (three axes), rendered toward the camera beyond the attribute
    budget. Cycles' own noise (two seeds, 0.1–0.3%) is measured and bounded."""
    _band_limited_world(scene, core, bundled_hdri, tmp_path, light_degree=degree, hdri="sunrise", degree=degree)
    # degree 6 renders through the camera group: the view lobe per face corner, interpolated —
    # finer tori keep that interpolation below the lobe's own error (64 × 24: 7.9% at roughness 0.5)
    _, tori = _tori(METALS, (64, 24) if degree == 3 else (128, 48))
    _row_camera(scene, 344, 96)
    select_only(*tori)
    samples = 1024 if degree == 3 else 512
    assert bpy.ops.prt.bake(mode="GLOSSY", degree=degree, samples=samples, occluders="VISIBLE",
                            glossy_bounces=False) == {"FINISHED"}  # direct light, as Cycles below
    assert bpy.ops.prt.assign_shading() == {"FINISHED"}
    scene.render.engine = "BLENDER_EEVEE" if bpy.app.version >= (5, 0, 0) else "BLENDER_EEVEE_NEXT"
    scene.eevee.taa_render_samples = 16
    if hasattr(scene.eevee, "use_shadows"):
        scene.eevee.use_shadows = False  # PRT carries the shadows
    prt = _render_exr(scene, tmp_path / "prt.exr")
    bpy.ops.prt.remove_shading()
    scene.render.engine = "CYCLES"
    scene.cycles.device, scene.cycles.samples, scene.cycles.use_denoising = "CPU", 256, False
    scene.cycles.max_bounces = 0  # the environment through the lobe, shadowed: what the bake carries
    cycles = []
    for seed in (1, 2):
        scene.cycles.seed = seed
        cycles.append(_render_exr(scene, tmp_path / f"cycles{seed}.exr"))
    columns = np.arange(prt.shape[1]) * len(METALS) // prt.shape[1]  # one torus per quarter of the row
    covered = (prt[..., 3] > 0.999) & (cycles[0][..., 3] > 0.999)
    found = []
    for i, (rough, metallic, _) in enumerate(METALS):
        mask = covered & (columns == i)[None]
        ours, a, b = (_blocks(img[..., :3], mask) for img in (prt, *cycles))
        err, noise = _rel_rms(ours, 0.5 * (a + b)), _rel_rms(a, b) / 2  # the mean's noise: half the seeds' gap
        print(f"degree {degree} roughness {rough} metallic {metallic}: {len(ours)} blocks, "
              f"PRT vs Cycles {100 * err:.1f}%, Cycles noise {100 * noise:.1f}%, "
              f"mean ratio {ours.mean() / a.mean():.3f}")
        found.append((len(ours), noise, err))
    for (rough, _, _), (blocks, noise, err) in zip(METALS, found):
        assert blocks > 60
        assert noise < 0.01  # the reference is converged enough to judge a 6% bound
        # roughness 0.5 needs degree 6 (lobes.degree_needed): degree 3 shows it band-limited, the
        # rest of its gap; bounded so that it cannot grow unnoticed (measured 9.8%; 20.7% before)
        assert err <= (0.06 if rough >= core.lobes.min_roughness(degree) else 0.11), found


def _outdoor(scene, bundled_hdri):
    """A torus and a box resting on a ground grid, one white diffuse material, the *sunset* HDRI
    itself as the World (no SH anywhere in Cycles)."""
    from bpy_scenes import image_world

    image_world(scene, bundled_hdri("sunset"), "Sunset")
    scene.world.cycles.sampling_method = "MANUAL"  # importance-sample the map (Cycles' noise, not a bias)
    ground = add_mesh("grid", x_subdivisions=64, y_subdivisions=64, size=8)
    bpy.ops.mesh.primitive_torus_add(major_segments=96, minor_segments=32, major_radius=0.9, minor_radius=0.35,
                                     location=(-0.9, 0.3, 0.75), rotation=(1.0, 0.2, 0.0))
    torus = bpy.context.active_object
    bpy.ops.object.shade_smooth()
    box = add_mesh("cube", size=1.0, location=(1.2, -0.2, 0.5))  # resting on the ground: a contact
    box.modifiers.new("Subdivide", "SUBSURF").subdivision_type = "SIMPLE"
    box.modifiers["Subdivide"].levels = 3
    bpy.context.view_layer.objects.active = box
    bpy.ops.object.modifier_apply(modifier="Subdivide")
    mat = bpy.data.materials.new("White")
    bsdf = mat.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = (0.8, 0.8, 0.8, 1.0)
    bsdf.inputs["Roughness"].default_value = 1.0
    bsdf.inputs["Specular IOR Level"].default_value = 0.0
    for o in (ground, torus, box):
        o.data.materials.append(mat)
    return ground, [torus, box]


def test_degree_6_prt_matches_cycles_under_the_full_hdri(scene, core, bundled_hdri, tmp_path):
    """Issue 37, what users see: a torus and a box resting on a ground grid under the *sunset* HDRI
    itself — Cycles lit by the image (direct light, no SH), PRT shadowed at degree 6 in Eevee (the
    World projected as diffuse rays see it; degree 6 renders through the radiance attribute).
    Relative RMS over 4 × 4-pixel blocks of the objects and of everything (objects and ground);
    Cycles' noise measured from two seeds (0.4–0.6%). Measured 2.9% over the objects and 1.7% over
    everything (the issue's aim: ≤ 3%); what is left is the band limit of a sunny sky at degree 6
    and the per-vertex interpolation of the contact shadows — bounded with a margin for the noise."""
    ground, objects = _outdoor(scene, bundled_hdri)
    _row_camera(scene, 240, 144)
    scene.camera.data.ortho_scale = 6.5
    scene.prt.degree = 6
    assert bpy.ops.prt.project_world() == {"FINISHED"}
    select_only(ground, *objects)
    assert bpy.ops.prt.bake(mode="SHADOWED", degree=6, samples=1024) == {"FINISHED"}
    assert bpy.ops.prt.assign_shading() == {"FINISHED"}
    scene.render.engine = "BLENDER_EEVEE" if bpy.app.version >= (5, 0, 0) else "BLENDER_EEVEE_NEXT"
    scene.eevee.taa_render_samples = 16
    if hasattr(scene.eevee, "use_shadows"):
        scene.eevee.use_shadows = False
    prt = _render_exr(scene, tmp_path / "prt.exr")
    bpy.ops.prt.remove_shading()
    scene.render.engine = "CYCLES"
    scene.cycles.device, scene.cycles.samples, scene.cycles.use_denoising = "CPU", 256, False
    scene.cycles.max_bounces = 0  # direct light: what a shadowed bake carries
    cycles = []
    for seed in (1, 2):
        scene.cycles.seed = seed
        cycles.append(_render_exr(scene, tmp_path / f"cycles{seed}.exr"))
    ground.visible_camera, scene.cycles.samples = False, 1
    objects_only = _render_exr(scene, tmp_path / "objects.exr")[..., 3] > 0.999  # the objects' pixels
    covered = (prt[..., 3] > 0.999) & (cycles[0][..., 3] > 0.999)
    errors = {}
    for name, mask in (("objects", covered & objects_only), ("objects and ground", covered)):
        ours, a, b = (_blocks(img[..., :3], mask) for img in (prt, *cycles))
        errors[name] = (_rel_rms(ours, 0.5 * (a + b)), _rel_rms(a, b) / 2, len(ours))
        print(f"degree 6 vs Cycles, full HDRI, {name}: {len(ours)} blocks, {100 * errors[name][0]:.1f}% "
              f"(Cycles noise {100 * errors[name][1]:.1f}%)")
    assert all(blocks > 150 and noise < 0.01 for _, noise, blocks in errors.values())
    assert errors["objects"][0] <= 0.04 and errors["objects and ground"][0] <= 0.025, errors


def _ball_over_red_floor(scene):
    """A copper ball (Principled metallic, roughness 0.7: whole at degree 3) hanging 0.2 above a red floor that is not
    selected (it bounces light as a bounce surface) and hidden from the camera (Cycles still sees it
    in reflections), framed low from the side: its lower half reflects the floor."""
    from bpy_scenes import new_material

    floor = add_mesh("grid", x_subdivisions=24, y_subdivisions=24, size=12)
    floor.visible_camera = False
    red = new_material("Red floor")
    p = red.node_tree.nodes["Principled BSDF"]
    p.inputs["Base Color"].default_value = (0.8, 0.12, 0.08, 1.0)
    p.inputs["Roughness"].default_value, p.inputs["Specular IOR Level"].default_value = 1.0, 0.0
    floor.data.materials.append(red)
    bpy.ops.mesh.primitive_uv_sphere_add(segments=96, ring_count=48, radius=1.0, location=(0.0, 0.0, 1.2))
    ball = bpy.context.active_object
    bpy.ops.object.shade_smooth()
    copper = new_material("Copper")
    p = copper.node_tree.nodes["Principled BSDF"]
    p.inputs["Roughness"].default_value, p.inputs["Metallic"].default_value = 0.7, 1.0
    p.inputs["Base Color"].default_value = (0.95, 0.64, 0.54, 1.0)
    ball.data.materials.append(copper)
    _row_camera(scene, 112, 112)
    cam = scene.camera
    cam.data.ortho_scale = 2.3
    cam.location = (0.0, -9.0, 1.5)
    from mathutils import Vector

    cam.rotation_euler = (Vector((0.0, 0.0, 1.2)) - cam.location).to_track_quat("-Z", "Y").to_euler()
    return floor, ball


def _eevee_prt(scene, path):
    assert bpy.ops.prt.assign_shading() == {"FINISHED"}
    scene.render.engine = "BLENDER_EEVEE" if bpy.app.version >= (5, 0, 0) else "BLENDER_EEVEE_NEXT"
    scene.eevee.taa_render_samples = 16
    if hasattr(scene.eevee, "use_shadows"):
        scene.eevee.use_shadows = False  # PRT carries the shadows
    image = _render_exr(scene, path)
    bpy.ops.prt.remove_shading()
    return image


def _black_to_diffuse_rays(material):
    """``material`` as diffuse rays see it turned black (a black diffuse BSDF: it still blocks):
    light a glossy surface reflects onto diffuse ones — the path PRT's glossy bounce leaves out —
    is taken out of Cycles' image too."""
    nt = material.node_tree
    out = nt.nodes["Material Output"]
    glossy_shader = out.inputs["Surface"].links[0].from_socket
    path, mix = nt.nodes.new("ShaderNodeLightPath"), nt.nodes.new("ShaderNodeMixShader")
    black = nt.nodes.new("ShaderNodeBsdfDiffuse")
    black.inputs["Color"].default_value = (0.0, 0.0, 0.0, 1.0)
    nt.links.new(path.outputs["Is Diffuse Ray"], mix.inputs["Fac"])
    nt.links.new(glossy_shader, mix.inputs[1])
    nt.links.new(black.outputs["BSDF"], mix.inputs[2])
    nt.links.new(mix.outputs["Shader"], out.inputs["Surface"])


def test_a_copper_ball_reflects_a_red_floor_like_cycles_direct_and_indirect(scene, core, bundled_hdri, tmp_path):
    """Issue 40: the ball of :func:`_ball_over_red_floor` under *sunrise*'s plain degree-3 SH World,
    PRT glossy with the floor's bounced light (Eevee, degree 3) against Cycles with indirect light
    (4 bounces: env → floor → ball → eye), relative RMS over 4 × 4-pixel blocks of the ball and of
    its lower half (where the floor fills the reflection) — against Cycles with the paths PRT models
    (the ball black to diffuse rays: :func:`_black_to_diffuse_rays`) and against all of Cycles'
    paths (the copper also lights the floor beneath it, in red: the rest of the gap). The same bake
    without bounced light (Reflect Bounced Light off) shows the floor black in the reflection.
    Measured: 3.5% over the ball and 3.4% over its lower half against the modelled paths (without
    bounced light 21% / 34%), 7.5% / 11.1% against all of them; Cycles' noise 0.3–0.6%."""
    _band_limited_world(scene, core, bundled_hdri, tmp_path, light_degree=3, hdri="sunrise", degree=3)
    floor, ball = _ball_over_red_floor(scene)
    assert bpy.ops.prt.project_world() == {"FINISHED"}
    select_only(ball)
    found = {}
    for bounced in (True, False):
        assert bpy.ops.prt.bake(mode="GLOSSY", degree=3, samples=1024, glossy_bounces=bounced) == {"FINISHED"}
        found[bounced] = _eevee_prt(scene, tmp_path / f"prt_{bounced}.exr")
    scene.render.engine = "CYCLES"
    scene.cycles.device, scene.cycles.samples, scene.cycles.use_denoising = "CPU", 128, False
    scene.cycles.max_bounces = 4
    cycles = {}
    for paths in ("all", "modelled"):
        if paths == "modelled":
            _black_to_diffuse_rays(ball.data.materials[0])
        for seed in (1, 2):
            scene.cycles.seed = seed
            cycles[paths, seed] = _render_exr(scene, tmp_path / f"cycles_{paths}{seed}.exr")
    covered = (found[True][..., 3] > 0.999) & (cycles["all", 1][..., 3] > 0.999)
    lower = covered & (np.arange(covered.shape[0])[:, None] >= covered.shape[0] // 2)  # rows top-down
    errors = {}
    for name, mask in (("ball", covered), ("lower half", lower)):
        for paths in ("all", "modelled"):
            a, b = (_blocks(cycles[paths, seed][..., :3], mask) for seed in (1, 2))
            errors[name, paths, "noise"] = _rel_rms(a, b) / 2
            for bounced in (True, False):
                errors[name, paths, bounced] = _rel_rms(_blocks(found[bounced][..., :3], mask), 0.5 * (a + b))
            print(f"copper ball over a red floor, {name} ({len(a)} blocks) vs Cycles' {paths} paths: bounced "
                  f"{100 * errors[name, paths, True]:.1f}%, without {100 * errors[name, paths, False]:.1f}%, "
                  f"Cycles noise {100 * errors[name, paths, 'noise']:.1f}%")
    for name in ("ball", "lower half"):
        assert errors[name, "all", "noise"] < 0.01 and errors[name, "modelled", "noise"] < 0.01
        # the view lobe at degree 3 (2.8% at this roughness without a floor, issue 37), the floor's
        # bounce nodes interpolated across its triangles and the band limit of the incident light
        assert errors[name, "modelled", True] <= 0.05, errors
        assert errors[name, "modelled", False] > 4 * errors[name, "modelled", True], errors  # the test can fail
        # the copper's own reflection onto the floor is not modelled (glossy → diffuse): a real
        # error users see, bounded here so that it cannot grow unnoticed
        assert errors[name, "all", True] <= 0.13, errors
