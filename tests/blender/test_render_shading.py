"""The PRT Shading node group in final renders: Eevee and Cycles against the CPU reconstruction."""

import bpy
import numpy as np
import pytest
from bpy_scenes import add_mesh, glossy_light, image_world, select_only, top_view_reference, world_triangles

pytestmark = pytest.mark.slow


@pytest.fixture
def mods(addon):
    class M:
        shading = addon.sub("prt_addon.shading")
        envmap = addon.sub("prt_addon.envmap")
        ops = addon.sub("operators")
        light = addon.sub("operators.show.light_state")
        nodes = addon.sub("shaders.nodes")
        texels = addon.sub("prt_addon.texels")
        sh = addon.sub("prt_addon.sh")
        lobes = addon.sub("prt_addon.lobes")
        bake_meta = addon.sub("prt_addon.bake_meta")
    M.addon = addon
    return M


def _top_camera(scene, s, res):
    cam_data = bpy.data.cameras.new("Top")
    cam_data.type = "ORTHO"
    cam_data.ortho_scale = 2 * s
    cam_data.clip_start, cam_data.clip_end = 0.1, 100
    cam = bpy.data.objects.new("Top", cam_data)
    cam.location = (0, 0, 10)
    scene.collection.objects.link(cam)
    scene.camera = cam
    scene.render.resolution_x = scene.render.resolution_y = res
    scene.render.resolution_percentage = 100
    scene.render.film_transparent = True
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_depth = "32"
    scene.view_settings.view_transform = "Standard"


def _use_cycles(scene):
    """Cycles at one sample per pixel centre, no bounces: the node group's value itself."""
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 1
    scene.cycles.use_denoising = False
    scene.cycles.filter_width = 0.01  # sample at pixel centres
    scene.cycles.max_bounces = 0


def _render(scene, path):
    scene.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)
    import OpenImageIO as oiio

    inp = oiio.ImageInput.open(str(path))
    px = inp.read_image(0, 0, 0, 4, oiio.FLOAT)
    inp.close()
    return np.asarray(px, np.float64)


def _baked_scene(scene, mods, hdri, mode, degree=2):
    image_world(scene, hdri)
    scene.prt.degree = degree
    bpy.ops.prt.project_world()
    sphere = add_mesh("uv_sphere", segments=32, ring_count=16, radius=0.8, location=(0, 0, 0.9))
    bpy.ops.object.shade_smooth()
    plane = add_mesh("grid", x_subdivisions=8, y_subdivisions=8, size=3)
    select_only(sphere, plane)
    bpy.ops.prt.bake(mode=mode, degree=degree, samples=64)
    assert bpy.ops.prt.assign_shading() == {"FINISHED"}
    scene.prt.env_rotation = (0.0, 0.0, 0.7)
    scene.prt.exposure = 0.8
    objs = [sphere, plane]
    verts, tris, _ = world_triangles(objs)
    light = mods.light.current_light(scene, (degree + 1) ** 2)
    albedo = (0.8, 0.8, 0.8)  # the default Principled base colour the group copies for mono bakes
    cols = []
    for o in objs:
        T, meta = mods.ops.read_transport(o)
        cols.append(mods.shading.shade(T, light, None if meta["rgb"] else albedo) * 0.8)
    return verts, tris, np.vstack(cols)


@pytest.mark.parametrize("mode, degree", [("SHADOWED", 2), ("INTERREFLECTED", 2), ("SHADOWED", 8),
                                          ("INTERREFLECTED", 6), ("INTERREFLECTED", 8)])
def test_eevee_render_matches_cpu(scene, mods, bundled_hdri, tmp_path, mode, degree):
    """Every degree in renders (issue 37): within Eevee's attribute budget through the layout
    group, beyond it (degree 8 mono, 6 and 8 RGB) through the radiance the light handler writes."""
    verts, tris, colours = _baked_scene(scene, mods, bundled_hdri("forest"), mode, degree)
    _top_camera(scene, 1.6, 64)
    scene.render.engine = "BLENDER_EEVEE"
    scene.eevee.taa_render_samples = 1
    scene.render.filter_size = 0.0
    px = _render(scene, tmp_path / "eevee.exr")
    ref, inner = top_view_reference(verts, tris, colours, 1.6, 64, 64)
    err = np.abs(px[..., :3] - ref)[inner] / np.abs(ref[inner]).max()
    print(f"Eevee {mode} degree {degree}: {inner.sum()} pixels, max relative error {err.max():.2e}, "
          f"mean {err.mean():.2e}")
    # Eevee writes half floats: 2⁻¹¹ ≈ 4.9e-4 relative rounding of each channel, plus the rounding
    # of its interpolated attributes; measured 7.1e-4 (docs/performance.md)
    assert err.max() < 1.5e-3


def test_cycles_render_matches_cpu(scene, mods, bundled_hdri, tmp_path):
    verts, tris, colours = _baked_scene(scene, mods, bundled_hdri("forest"), "SHADOWED")
    _top_camera(scene, 1.6, 64)
    _use_cycles(scene)
    px = _render(scene, tmp_path / "cycles.exr")
    ref, inner = top_view_reference(verts, tris, colours, 1.6, 64, 64)
    err = np.abs(px[..., :3] - ref)[inner] / np.abs(ref[inner]).max()
    print(f"Cycles: {inner.sum()} pixels, max relative error {err.max():.2e}")
    assert err.max() < 1e-5  # float32 evaluation of the same sum; measured 2.0e-6 (docs/performance.md)


@pytest.mark.parametrize("mode, degree", [("UNSHADOWED", 2), ("UNSHADOWED", 8), ("INTERREFLECTED", 8)])
def test_eevee_render_of_a_flat_cube_shows_its_corner_bake(scene, mods, bundled_hdri, tmp_path, mode, degree):
    """H53 (hard edges): the Eevee render of a flat-shaded cube seen from above shows the top face's
    own per-corner shading, flat, equal to the CPU reconstruction (≤ 1.5e-3, half floats) — at
    degree 2, and at 8 mono and RGB through the radiance attribute per corner (issue 37)."""
    image_world(scene, bundled_hdri("forest"))
    scene.prt.degree = degree
    bpy.ops.prt.project_world()
    cube = add_mesh("cube", size=1.0, location=(0, 0, 0.5))
    select_only(cube)
    bpy.ops.prt.bake(mode=mode, degree=degree)
    assert bpy.ops.prt.assign_shading() == {"FINISHED"}
    T, meta = mods.ops.read_transport(cube)
    assert meta["domain"] == "CORNER"
    n = np.empty(len(cube.data.loops) * 3, np.float32)
    cube.data.corner_normals.foreach_get("vector", n)
    top = n.reshape(-1, 3)[:, 2] > 0.99
    albedo = None if mode == "INTERREFLECTED" else (0.8, 0.8, 0.8)  # RGB transport holds its albedo
    expected = mods.shading.shade(T[top], mods.light.current_light(scene, (degree + 1) ** 2), albedo)
    _top_camera(scene, 1.0, 32)
    scene.render.engine = "BLENDER_EEVEE" if bpy.app.version >= (5, 0, 0) else "BLENDER_EEVEE_NEXT"
    scene.eevee.taa_render_samples = 1
    scene.render.filter_size = 0.0
    px = _render(scene, tmp_path / "cube.exr")
    inner = px[10:22, 10:22, :3].reshape(-1, 3)
    err = np.abs(inner - expected[0]).max() / np.abs(expected).max()
    print(f"Eevee flat cube {mode} degree {degree}: max relative error {err:.2e}")
    assert err < 1.5e-3


def _texel_scene(scene, mods, hdri, degree=2, resolution=32, nearest=False, mode="SHADOWED"):
    """A plane baked per texel (shadowed by a sphere), PRT shading assigned, the light turned; →
    the plane, its CPU reference colour at world (x, y), and a mask off the sphere's footprint."""
    image_world(scene, hdri)
    scene.prt.degree = degree
    bpy.ops.prt.project_world()
    add_mesh("uv_sphere", segments=32, ring_count=16, radius=0.4, location=(0.3, -0.2, 0.6))
    bpy.ops.object.shade_smooth()
    plane = add_mesh("plane", size=3)
    select_only(plane)
    assert bpy.ops.prt.bake(mode=mode, degree=degree, samples=64, target="TEXELS",
                            resolution=resolution) == {"FINISHED"}
    assert bpy.ops.prt.assign_shading() == {"FINISHED"}
    if nearest:
        for node in bpy.data.node_groups[f"PRT Texels {plane.name}"].nodes:
            if node.bl_idname == "ShaderNodeTexImage":
                node.interpolation = "Closest"
    scene.prt.env_rotation = (0.0, 0.0, 0.7)
    scene.prt.exposure = 0.8
    T, _, meta = mods.ops.read_texel_transport(plane)
    light = mods.light.current_light(scene, mods.sh.sh_count(degree))
    texels = mods.texels

    def reference(x, y):
        uv = np.column_stack([x / 3 + 0.5, y / 3 + 0.5])
        t = texels.sample(T.reshape(resolution, resolution, -1), uv, nearest).reshape(-1, *T.shape[2:])
        return mods.shading.shade(t, light, None if meta["rgb"] else (0.8, 0.8, 0.8)) * 0.8

    return plane, reference


def test_texel_bake_of_degree_4_rgb_renders_its_radiance_image_in_cycles(scene, mods, bundled_hdri, tmp_path):
    """Degree 4 RGB (interreflected) is 75 floats + validity per texel: 19 atlas tiles summed in the
    material compiled for minutes in Eevee, so it renders through one radiance image (one Image
    Texture, float32) in both engines — the Cycles render equals the CPU reference to float
    precision (Eevee: test_a_texel_bake_beyond_the_layout_groups_renders_its_radiance_image)."""
    _, reference = _texel_scene(scene, mods, bundled_hdri("forest"), degree=4, mode="INTERREFLECTED")
    source = bpy.data.node_groups["PRT Texels Plane"]
    tiles = [n for n in source.nodes if n.bl_idname == "ShaderNodeTexImage"]
    assert len(tiles) == 1 and tiles[0].image.name == "PRT Radiance Plane"
    s, res = 1.4, 48
    _top_camera(scene, s, res)
    _use_cycles(scene)
    px = _render(scene, tmp_path / "rgb4.exr")
    x, y = _pixel_world(s, res)
    off_sphere = np.hypot(x - 0.3, y + 0.2) > 0.5
    ref = reference(x[off_sphere], y[off_sphere])
    err = np.abs(px[..., :3][off_sphere] - ref) / np.abs(ref).max()
    print(f"Cycles degree 4 RGB texels: max relative error {err.max():.2e}")
    assert err.max() < 1e-5  # float32 image and arithmetic, as the degree 2 Cycles render


def _top_view_engine(scene, engine: str) -> None:
    """Eevee at one sample, no pixel filter (each pixel its centre's value), or Cycles as :func:`_use_cycles`."""
    if engine == "EEVEE":
        scene.render.engine = "BLENDER_EEVEE" if bpy.app.version >= (5, 0, 0) else "BLENDER_EEVEE_NEXT"
        scene.eevee.taa_render_samples = 1
        scene.render.filter_size = 0.0
    else:
        _use_cycles(scene)


def _pixel_world(s, res):
    """World x, y of the pixel centres of the top camera, rows top → bottom (OIIO's order)."""
    c = (np.arange(res) + 0.5) / res * 2 * s - s
    return np.meshgrid(c, -c, indexing="xy")


@pytest.mark.parametrize("engine", ["EEVEE", "CYCLES"])
def test_texel_bake_renders_match_the_cpu_texel_reference(scene, mods, bundled_hdri, tmp_path, engine):
    """The texel node groups (atlas tiles, UV transform, the layout's sum) in final renders. Cycles
    filters bilinearly as the CPU reference does. Eevee is compared with the tiles set to Closest:
    the GPU's own Linear filter here (llvmpipe) departs from exact bilinear weights by up to 1.8%
    of the brightest pixel near texel centres (mean 0.13%; measured, docs/texels.md), which would hide
    a wrong tile or offset no better than this test does."""
    _, reference = _texel_scene(scene, mods, bundled_hdri("forest"), nearest=engine == "EEVEE")
    s, res = 1.4, 64
    _top_camera(scene, s, res)
    _top_view_engine(scene, engine)
    px = _render(scene, tmp_path / f"{engine}.exr")
    x, y = _pixel_world(s, res)
    off_sphere = np.hypot(x - 0.3, y + 0.2) > 0.5
    ref = reference(x[off_sphere], y[off_sphere])
    err = np.abs(px[..., :3][off_sphere] - ref) / np.abs(ref).max()
    print(f"{engine} texel render: {off_sphere.sum()} pixels, max relative error {err.max():.2e}, "
          f"mean {err.mean():.2e}")
    # Eevee writes half floats (2⁻¹¹ of each channel; as the vertex test), Cycles float32
    assert err.max() < (1.5e-3 if engine == "EEVEE" else 1e-5)


@pytest.mark.parametrize("mode, degree", [("SHADOWED", 6), ("INTERREFLECTED", 8)])
def test_a_texel_bake_beyond_the_layout_groups_renders_its_radiance_image(scene, mods, bundled_hdri, tmp_path,
                                                                        mode, degree):
    """Issue 37: texel bakes of any degree in Eevee — beyond the texel layout groups (degree 6
    mono, 8 RGB: a degree-4 RGB texel material did not compile in 8 minutes) the material reads
    one radiance image the light handler writes per texel; the render equals the CPU texel
    reference (Closest, as above), again after save and reopen (the image is not saved: the
    file's opening writes it), and Clear leaves no image behind."""
    plane, reference = _texel_scene(scene, mods, bundled_hdri("forest"), degree=degree, mode=mode, nearest=True)
    radiance = plane.data["prt_texel_radiance"]
    assert radiance.name == f"PRT Radiance {plane.name}" and tuple(radiance.size) == (32, 32)
    s, res = 1.4, 64  # no pixel centre on a texel edge (Closest would pick either side)
    _top_camera(scene, s, res)
    scene.render.engine = "BLENDER_EEVEE" if bpy.app.version >= (5, 0, 0) else "BLENDER_EEVEE_NEXT"
    scene.eevee.taa_render_samples = 1
    scene.render.filter_size = 0.0
    x, y = _pixel_world(s, res)
    off_sphere = np.hypot(x - 0.3, y + 0.2) > 0.5
    ref = reference(x[off_sphere], y[off_sphere])
    path = tmp_path / "texels.blend"
    for shot in ("baked", "reopened"):
        px = _render(scene, tmp_path / f"{shot}.exr")
        err = np.abs(px[..., :3][off_sphere] - ref) / np.abs(ref).max()
        print(f"Eevee {mode} degree {degree} texels ({shot}): max relative error {err.max():.2e}")
        assert err.max() < 1.5e-3, (shot, err.max())  # half floats, as above
        if shot == "baked":
            bpy.ops.wm.save_as_mainfile(filepath=str(path))
            bpy.ops.wm.open_mainfile(filepath=str(path))
            scene = bpy.context.scene
    plane = bpy.data.objects["Plane"]
    select_only(plane)
    assert bpy.ops.prt.clear_bake() == {"FINISHED"}
    assert not [i.name for i in bpy.data.images if i.name.startswith("PRT ")]


def test_eevee_render_of_a_subdivided_texel_bake_matches_the_cpu_reference(scene, mods, bundled_hdri, tmp_path):
    """A 4-vertex plane with a Subdivision Surface modifier (not applied: Catmull–Clark rounds it
    and smooths its UVs), baked per texel: the Eevee render (tiles set to Closest) shows at every
    pixel the texel of the evaluated mesh's interpolated UV there."""
    from bpy_scenes import top_view_reference

    image_world(scene, bundled_hdri("forest"))
    bpy.ops.prt.project_world()
    add_mesh("uv_sphere", segments=32, ring_count=16, radius=0.4, location=(0.3, -0.2, 0.6))
    plane = add_mesh("plane", size=3)
    mod = plane.modifiers.new("Subdivision", "SUBSURF")
    mod.levels, mod.render_levels = 1, 3  # texels follow the render level (the UVs move with it)
    select_only(plane)
    R = 32
    assert bpy.ops.prt.bake(mode="SHADOWED", degree=2, samples=64, target="TEXELS", resolution=R) == {"FINISHED"}
    assert len(plane.data.vertices) == 4 and len(plane.modifiers) == 1 and mod.levels == 1
    mod.levels = 3  # the reference below reads the evaluated mesh as the render sees it
    assert bpy.ops.prt.assign_shading() == {"FINISHED"}
    for node in bpy.data.node_groups["PRT Texels Plane"].nodes:
        if node.bl_idname == "ShaderNodeTexImage":
            node.interpolation = "Closest"
    T, _, _ = mods.ops.read_texel_transport(plane)
    evaluated = plane.evaluated_get(bpy.context.evaluated_depsgraph_get())
    me = evaluated.to_mesh()
    me.calc_loop_triangles()
    co = np.empty(len(me.vertices) * 3, np.float32)
    me.vertices.foreach_get("co", co)
    loops = np.empty(len(me.loop_triangles) * 3, np.int32)
    me.loop_triangles.foreach_get("loops", loops)
    corner_vertex = np.empty(len(me.loops), np.int32)
    me.loops.foreach_get("vertex_index", corner_vertex)
    uv = np.empty(len(me.loops) * 2, np.float32)
    me.uv_layers.active.uv.foreach_get("vector", uv)
    evaluated.to_mesh_clear()
    verts = co.reshape(-1, 3).astype(np.float64)[corner_vertex[loops]]  # one vertex per triangle corner
    uv3 = np.column_stack([uv.reshape(-1, 2)[loops], np.zeros(loops.size)])
    s, res = 1.2, 64
    uv_at, inner = top_view_reference(verts, np.arange(loops.size).reshape(-1, 3), uv3, s, res, res)
    x, y = _pixel_world(s, res)
    inner &= np.hypot(x - 0.3, y + 0.2) > 0.5
    t = mods.texels.sample(T.reshape(R, R, -1), uv_at[..., :2][inner], nearest=True)
    ref = mods.shading.shade(t, mods.light.current_light(scene, 9), (0.8, 0.8, 0.8))
    _top_camera(scene, s, res)
    scene.render.engine = "BLENDER_EEVEE" if bpy.app.version >= (5, 0, 0) else "BLENDER_EEVEE_NEXT"
    scene.eevee.taa_render_samples = 1
    scene.render.filter_size = 0.0
    px = _render(scene, tmp_path / "subdivided.exr")
    err = np.abs(px[..., :3][inner] - ref) / np.abs(ref).max()
    print(f"Eevee subdivided texel plane: {inner.sum()} pixels, max relative error {err.max():.2e}")
    assert err.max() < 1.5e-3  # half-float output, as above


def _camera(scene, s, res, location, target=(0.0, 0.0, 0.5)):
    """An orthographic camera at ``location`` looking at ``target``; returns its world matrix."""
    from mathutils import Vector

    _top_camera(scene, s, res)
    cam = scene.camera
    cam.location = location
    cam.rotation_euler = (Vector(target) - Vector(location)).to_track_quat("-Z", "Y").to_euler()
    bpy.context.view_layer.update()
    return np.array(cam.matrix_world)


def _ortho_reference(verts, tris, values, cam, s, res):
    """Per pixel centre of an orthographic camera (world matrix ``cam``, half-size ``s``): the
    barycentric interpolation of per-vertex ``values`` at the first hit, rows top-down; and the
    mask of pixels whose 8 neighbours hit too."""
    from embreex import rtcore_scene
    from embreex.mesh_construction import TriangleMesh

    xs = ((np.arange(res) + 0.5) / res * 2 - 1) * s
    X, Y = np.meshgrid(xs, xs[::-1])
    right, up, back, at = cam[:3, 0], cam[:3, 1], cam[:3, 2], cam[:3, 3]
    origins = (at + X.reshape(-1, 1) * right + Y.reshape(-1, 1) * up).astype(np.float32)
    dirs = np.tile(-back, (origins.shape[0], 1)).astype(np.float32)
    rt = rtcore_scene.EmbreeScene()
    TriangleMesh(rt, verts[tris].astype(np.float32))
    hit = rt.run(origins, dirs, output=1)
    ok = hit["primID"] >= 0
    t = tris[np.where(ok, hit["primID"], 0)]
    u, v = hit["u"].astype(np.float64)[:, None], hit["v"].astype(np.float64)[:, None]
    out = (1 - u - v) * values[t[:, 0]] + u * values[t[:, 1]] + v * values[t[:, 2]]
    ok = ok.reshape(res, res)
    inner = np.zeros_like(ok)
    inner[1:-1, 1:-1] = np.all([np.roll(np.roll(ok, dy, 0), dx, 1) for dy in (-1, 0, 1) for dx in (-1, 0, 1)],
                               axis=0)[1:-1, 1:-1]
    return out.reshape(res, res, -1), inner, back


def _glossy_scene(scene, mods, hdri, degree=2):
    from bpy_scenes import new_material

    image_world(scene, hdri)
    scene.prt.degree = degree
    bpy.ops.prt.project_world()
    sphere = add_mesh("uv_sphere", segments=32, ring_count=16, radius=0.8, location=(0, 0, 0.9))
    bpy.ops.object.shade_smooth()
    mat = new_material("Painted metal")
    p = mat.node_tree.nodes["Principled BSDF"]
    p.inputs["Metallic"].default_value, p.inputs["Roughness"].default_value = 0.6, 0.8
    p.inputs["Base Color"].default_value = (0.8, 0.5, 0.3, 1.0)
    sphere.data.materials.append(mat)
    plane = add_mesh("grid", x_subdivisions=8, y_subdivisions=8, size=3)
    select_only(sphere, plane)
    bpy.ops.prt.bake(mode="GLOSSY", degree=degree, samples=64)
    assert bpy.ops.prt.assign_shading() == {"FINISHED"}
    scene.prt.env_rotation = (0.0, 0.0, 0.7)  # the handler rewrites M·L for the turned light
    scene.prt.exposure = 0.8
    objs = [sphere, plane]
    verts, tris, _ = world_triangles(objs)
    K = (degree + 1) ** 2
    light = mods.light.current_light(scene, K)
    rows, finishes = [], []
    for i, (o, albedo) in enumerate(zip(objs, ((0.8, 0.5, 0.3), (0.8, 0.8, 0.8)))):
        M, meta = mods.ops.read_transport(o)
        T, _ = mods.ops.read_transport(o, part="diffuse")
        n = np.empty(len(o.data.vertices) * 3, np.float32)
        o.data.vertex_normals.foreach_get("vector", n)  # placed without rotation: world normals
        finishes += mods.bake_meta.BakeMeta.from_dict(meta).finishes()
        shown, lit = glossy_light(M, T, light)  # with the light they bounce onto each other
        rows.append(np.hstack([shown, n.reshape(-1, 3), meta["diffuse_weight"][0] * np.asarray(albedo) * lit,
                               np.full((M.shape[0], 1), float(i))]))  # one slot each: the object's finish
    return verts, tris, np.vstack(rows), finishes


def _glossy_reference(values, toward_viewer, mods, finishes, exposure=0.8):
    """``glossy_radiance`` of rows [M·L (3K), normal, diffuse part, slot] toward the viewer."""
    c = values.shape[1] - 7
    normal = values[:, c:c + 3] / np.linalg.norm(values[:, c:c + 3], axis=1, keepdims=True)
    return mods.shading.glossy_radiance(values[:, :c].reshape(-1, c // 3, 3), normal,
                                        np.broadcast_to(toward_viewer, normal.shape), finishes,
                                        values[:, c + 6].round().astype(int), values[:, c + 3:c + 6]) * exposure


@pytest.mark.parametrize("engine", ["BLENDER_EEVEE", "CYCLES"])
def test_glossy_render_matches_cpu_from_two_cameras(scene, mods, bundled_hdri, tmp_path, engine):
    """The PRT Glossy group in Eevee and Cycles, seen by a camera straight above and one from the
    side: each pixel equals the CPU's shade_glossy of the interpolated M·L, T·L and normal with
    the camera's view vector (the Reflection the node group reads)."""
    if engine == "BLENDER_EEVEE" and bpy.app.version < (5, 0, 0):
        engine = "BLENDER_EEVEE_NEXT"
    verts, tris, values, finishes = _glossy_scene(scene, mods, bundled_hdri("sunset"))
    for i, location in enumerate(((0.0, 0.0, 10.0), (6.0, -5.0, 4.5))):
        cam = _camera(scene, 1.7, 64, location)
        if engine == "CYCLES":
            _use_cycles(scene)
        else:
            scene.render.engine = engine
            scene.eevee.taa_render_samples = 1
            scene.render.filter_size = 0.0
        px = _render(scene, tmp_path / f"glossy{i}.exr")
        interp, inner, back = _ortho_reference(verts, tris, values, cam, 1.7, 64)
        ref = _glossy_reference(interp[inner], back, mods, finishes)
        err = np.abs(px[..., :3][inner] - ref) / np.abs(ref).max()
        print(f"{engine} glossy camera {location}: {inner.sum()} pixels, max relative error {err.max():.2e}")
        assert inner.sum() > 1000
        # Eevee: half-float output (2⁻¹¹ relative) and interpolated attributes, measured 1.0e-3;
        # Cycles: float32 through ~100 Math nodes, measured 2.8e-5
        assert err.max() < (1.5e-3 if engine != "CYCLES" else 1e-4), err.max()


def test_glossy_render_beyond_the_budget_is_shaded_toward_the_camera(scene, mods, bundled_hdri, tmp_path):
    """Issue 37: a degree-6 glossy bake (49 × 3 floats of M·L: beyond Eevee's attributes) renders
    through the camera group — the handler shades every face corner toward the scene camera, again
    before each render (the camera moved since the last light change) — so each pixel equals the
    CPU's glossy radiance per vertex toward the camera, interpolated across the triangle."""
    verts, tris, values, finishes = _glossy_scene(scene, mods, bundled_hdri("sunset"), degree=6)
    scene.render.engine = "BLENDER_EEVEE" if bpy.app.version >= (5, 0, 0) else "BLENDER_EEVEE_NEXT"
    scene.eevee.taa_render_samples = 1
    scene.render.filter_size = 0.0
    for i, location in enumerate(((0.0, 0.0, 10.0), (6.0, -5.0, 4.5))):
        cam = _camera(scene, 1.7, 64, location)
        px = _render(scene, tmp_path / f"camera{i}.exr")
        per_vertex = _glossy_reference(values, cam[:3, 2], mods, finishes)  # ortho: one view direction
        interp, inner, _ = _ortho_reference(verts, tris, per_vertex, cam, 1.7, 64)
        err = np.abs(px[..., :3][inner] - interp[inner]) / np.abs(interp[inner]).max()
        print(f"Eevee glossy degree 6 toward camera {location}: {inner.sum()} pixels, "
              f"max relative error {err.max():.2e}")
        assert inner.sum() > 1000
        assert err.max() < 1.5e-3, err.max()  # half-float output and interpolated attributes, as above
    sphere = bpy.data.objects["Sphere"]
    assert sphere.data.attributes["_prt_l1"].domain == "CORNER"  # the glossy radiance, per face corner
    select_only(sphere, bpy.data.objects["Grid"])
    assert bpy.ops.prt.clear_bake() == {"FINISHED"}
    assert not [a.name for a in sphere.data.attributes if a.name.startswith("_prt_")]  # Clear leaves none


def test_eevee_glossy_render_gives_each_material_its_own_lobe(scene, mods, bundled_hdri, tmp_path):
    """Two materials on one mesh (two islands): the PRT copies of each slot carry that material's
    lobe and weights, so the Eevee render equals the CPU with each material's roughness."""
    from bpy_scenes import two_material_islands

    image_world(scene, bundled_hdri("sunset"))
    scene.prt.degree = 2
    bpy.ops.prt.project_world()
    islands, slot = two_material_islands([(0.7, 1.0, (0.9, 0.6, 0.3)), (1.0, 0.3, (0.2, 0.5, 0.9))])
    add_mesh("uv_sphere", segments=24, ring_count=12, radius=0.5, location=(0.2, 0.1, 0.9)).hide_render = True
    select_only(islands)
    bpy.ops.prt.bake(mode="GLOSSY", degree=2, samples=64)
    assert bpy.ops.prt.assign_shading() == {"FINISHED"}
    light = mods.light.current_light(scene, 9)
    M, meta = mods.ops.read_transport(islands)
    T, _ = mods.ops.read_transport(islands, part="diffuse")
    n = np.empty(len(islands.data.vertices) * 3, np.float32)
    islands.data.vertex_normals.foreach_get("vector", n)
    base = np.array([[0.9, 0.6, 0.3], [0.2, 0.5, 0.9]])
    shown, lit = glossy_light(M, T, light)
    values = np.hstack([shown, n.reshape(-1, 3).astype(np.float64),
                        np.asarray(meta["diffuse_weight"])[slot, None] * base[slot] * lit,
                        slot[:, None].astype(np.float64)])
    verts, tris, _ = world_triangles([islands])
    cam = _camera(scene, 1.7, 64, (0.0, 0.0, 10.0), target=(0.0, 0.0, 0.0))
    scene.render.engine = "BLENDER_EEVEE" if bpy.app.version >= (5, 0, 0) else "BLENDER_EEVEE_NEXT"
    scene.eevee.taa_render_samples = 1
    scene.render.filter_size = 0.0
    px = _render(scene, tmp_path / "islands.exr")
    interp, inner, back = _ortho_reference(verts, tris, values, cam, 1.7, 64)
    ref = _glossy_reference(interp[inner], back, mods, mods.bake_meta.BakeMeta.from_dict(meta).finishes(), exposure=1.0)
    err = np.abs(px[..., :3][inner] - ref) / np.abs(ref).max()
    print(f"Eevee two materials: {inner.sum()} pixels, max relative error {err.max():.2e}")
    assert set(np.unique(interp[inner][:, 33].round())) == {0.0, 1.0}  # both materials are in view
    assert err.max() < 1.5e-3  # half-float output, as above


def test_an_animated_rotation_renders_right_frame_by_frame_beyond_the_budget(scene, mods, bundled_hdri, tmp_path):
    """Issue 37: a degree-8 RGB bake (beyond Eevee's attributes: rendered through the radiance the
    light handler writes) under a keyframed rotation — each frame's render equals the CPU sum under
    that frame's light (the radiance is rewritten on every frame change), and the frames differ."""
    verts, tris, _ = _baked_scene(scene, mods, bundled_hdri("forest"), "INTERREFLECTED", 8)
    objs = [bpy.data.objects["Sphere"], bpy.data.objects["Grid"]]
    scene.prt.env_rotation = (0.0, 0.0, 0.0)
    scene.prt.keyframe_insert("env_rotation", index=2, frame=1)
    scene.prt.env_rotation = (0.0, 0.0, 2.0)
    scene.prt.keyframe_insert("env_rotation", index=2, frame=3)
    _top_camera(scene, 1.6, 48)
    scene.render.engine = "BLENDER_EEVEE"
    scene.eevee.taa_render_samples = 1
    scene.render.filter_size = 0.0
    shots = []
    for frame in (1, 2, 3):
        scene.frame_set(frame)
        light = mods.light.current_light(scene, 81)
        colours = np.vstack([mods.shading.shade(mods.ops.read_transport(o)[0], light) * 0.8 for o in objs])
        px = _render(scene, tmp_path / f"frame_{frame}.exr")
        ref, inner = top_view_reference(verts, tris, colours, 1.6, 48, 48)
        err = np.abs(px[..., :3] - ref)[inner] / np.abs(ref[inner]).max()
        assert err.max() < 1.5e-3, (frame, err.max())  # half floats, as test_eevee_render_matches_cpu
        shots.append(px[..., :3][inner])
    assert np.abs(shots[0] - shots[2]).mean() > 0.01  # the light turned: the picture changed
    assert all("_prt_radiance" in o.data.attributes for o in objs)
    select_only(*objs)
    assert bpy.ops.prt.clear_bake() == {"FINISHED"}  # the radiance is ours: Clear removes it
    assert not any(a.name.startswith("_prt") for o in objs for a in o.data.attributes)


@pytest.mark.parametrize("engine", ["EEVEE", "CYCLES"])
def test_a_glossy_texel_bake_renders_its_texels_lobe_like_the_cpu(scene, mods, bundled_hdri, tmp_path, engine):
    """Issue 40: a copper plane baked per texel (glossy, its compressed matrices; a sphere above
    shadows it and bounces light), seen from straight above: each pixel equals the CPU's glossy
    radiance of the texels' matrices as kept (read back, reconstructed, the light applied — not the
    light handler's code), sampled at the pixel's UV, toward the camera. Eevee with the tiles set
    to Closest (its Linear filter is not exact bilinear: test_texel_bake_renders_match_…)."""
    from bpy_scenes import copper_plane_under_sphere, texel_glossy_from_above

    image_world(scene, bundled_hdri("sunset"))
    scene.prt.degree = 2
    bpy.ops.prt.project_world()
    plane = copper_plane_under_sphere()
    assert bpy.ops.prt.bake(mode="GLOSSY", degree=2, samples=64, target="TEXELS", resolution=32) == {"FINISHED"}
    assert bpy.ops.prt.assign_shading() == {"FINISHED"}
    nearest = engine == "EEVEE"
    if nearest:
        for node in bpy.data.node_groups[f"PRT Texels {plane.name}"].nodes:
            if node.bl_idname == "ShaderNodeTexImage":
                node.interpolation = "Closest"
    scene.prt.env_rotation = (0.0, 0.0, 0.7)  # the handler rewrites the texels' M·L for the turned light
    scene.prt.exposure = 0.8
    s, res = 1.4, 64  # pixel centres away from texel edges (Closest in Eevee)
    _top_camera(scene, s, res)
    _top_view_engine(scene, engine)
    px = _render(scene, tmp_path / f"glossy_texels_{engine}.exr")
    x, y = _pixel_world(s, res)
    off_sphere = np.hypot(x - 0.3, y + 0.2) > 0.5
    uv = np.column_stack([x[off_sphere] / 3 + 0.5, y[off_sphere] / 3 + 0.5])
    ref = texel_glossy_from_above(mods.addon, plane, mods.light.current_light(scene, 9), uv, nearest) * 0.8
    err = np.abs(px[..., :3][off_sphere] - ref) / np.abs(ref).max()
    print(f"{engine} glossy texels: {off_sphere.sum()} pixels, max relative error {err.max():.2e}, "
          f"99th percentile {np.percentile(err, 99):.2e}")
    assert off_sphere.sum() > 1000
    # Eevee: half-float output (2⁻¹¹) as the vertex glossy render; Cycles: float32 through the Math nodes
    assert err.max() < (1.5e-3 if engine == "EEVEE" else 1e-4), err.max()
