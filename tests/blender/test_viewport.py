"""The viewport shader: an offscreen GPU draw against the CPU reconstruction of the same vertices."""

import bpy
import numpy as np
import pytest
from bpy_scenes import add_mesh, glossy_light, image_world, select_only, top_view_reference, world_triangles


@pytest.fixture(scope="module")
def gpu_mod():
    import gpu

    if bpy.app.version < (5, 2, 0) or not hasattr(gpu, "init"):
        pytest.skip("the gpu module cannot draw in background before Blender 5.2 (no gpu.init)")
    try:
        gpu.init()
    except Exception as exc:  # no EGL / no GPU here
        pytest.skip(f"gpu.init() failed: {exc}")
    return gpu


@pytest.fixture
def mods(addon):
    class M:
        viewport = addon.sub("shaders.viewport")
        overlay = addon.sub("operators.show.viewport_draw")
        glsl = addon.sub("shaders.glsl")
        shading = addon.sub("prt_addon.shading")
        ops = addon.sub("operators")
        light = addon.sub("operators.show.light_state")
        lobes = addon.sub("prt_addon.lobes")
        sh = addon.sub("prt_addon.sh")
        bake_meta = addon.sub("prt_addon.bake_meta")
    return M


def _ortho(s, depth=20.0):
    return np.array([[1 / s, 0, 0, 0], [0, 1 / s, 0, 0], [0, 0, -1 / depth, 0], [0, 0, 0, 1]])


def _draw(gpu, mods, scene, objects, s, W=96, H=96, eye=(0.0, 0.0, 1.0, 0.0)):
    off = gpu.types.GPUOffScreen(W, H, format="RGBA32F")
    with off.bind():
        fb = gpu.state.active_framebuffer_get()
        fb.clear(color=(0.0, 0.0, 0.0, 0.0), depth=1.0)
        deps = bpy.context.evaluated_depsgraph_get()
        n = mods.overlay.draw_objects([o.evaluated_get(deps) for o in objects], scene, _ortho(s), eye)
        px = np.array(fb.read_color(0, 0, W, H, 4, 0, "FLOAT").to_list(), dtype=np.float64).reshape(H, W, 4)
    off.free()
    return n, px[::-1]  # row 0 at the top


@pytest.mark.parametrize("mode, degree", [("SHADOWED", 2), ("INTERREFLECTED", 2), ("INTERREFLECTED", 4),
                                          ("SHADOWED", 8), ("INTERREFLECTED", 8)])
def test_offscreen_draw_matches_cpu_reconstruction(scene, gpu_mod, mods, bundled_hdri, mode, degree):
    """Every degree in the viewport (issue 37): within the vertex inputs (degree ≤ 3 RGB) and
    beyond them through the stream texture (degree 4 and 8 RGB: 19 and 61 groups), equal to the
    CPU sum."""
    image_world(scene, bundled_hdri("forest"))
    scene.prt.degree = degree
    bpy.ops.prt.project_world()
    sphere = add_mesh("uv_sphere", segments=32, ring_count=16, radius=1.0, location=(0.3, 0, 1.0))
    bpy.ops.object.shade_smooth()
    sphere.rotation_euler = (0.4, 0.2, 0.9)  # the draw must follow the object transform
    plane = add_mesh("grid", x_subdivisions=12, y_subdivisions=12, size=3)
    select_only(sphere, plane)
    bpy.ops.prt.bake(mode=mode, degree=degree, samples=64)
    scene.prt.exposure = 0.5
    scene.prt.env_rotation = (0.0, 0.0, 1.0)  # a rotated light reaches the shader too
    n, px = _draw(gpu_mod, mods, scene, [sphere, plane], s=1.6)
    assert n == 2
    verts, tris, offsets = world_triangles([sphere, plane])
    light = mods.light.current_light(scene, (degree + 1) ** 2)
    # mono bakes are shown times the material's albedo (no material: Blender's default grey 0.8)
    albedo = 1.0 if mode == "INTERREFLECTED" else 0.8
    colours = np.vstack([mods.shading.shade(mods.ops.read_transport(o)[0], light) for o in (sphere, plane)]) * albedo
    ref, inner = top_view_reference(verts, tris, colours * 0.5, 1.6, 96, 96)
    assert inner.sum() > 2000
    err = np.abs(px[..., :3] - ref)[inner]
    print(f"{mode} degree {degree}: {inner.sum()} pixels, max |gpu - cpu| {err.max():.2e} "
          f"of max {np.abs(ref[inner]).max():.3f}")
    # float32 GPU arithmetic vs the float64 CPU sum, colours interpolated by the rasteriser at
    # pixel centres; measured ≤ 1.2e-5 of the brightest pixel (docs/performance.md)
    assert err.max() <= 5e-5 * np.abs(ref[inner]).max(), err.max()
    assert np.all(px[..., 3][inner] == 1.0)


def _world_normals(objects):
    deps = bpy.context.evaluated_depsgraph_get()
    out = []
    for obj in objects:
        ev = obj.evaluated_get(deps)
        n = np.empty(len(ev.data.vertices) * 3, np.float32)
        ev.data.vertex_normals.foreach_get("vector", n)
        N = np.linalg.inv(np.array(ev.matrix_world)[:3, :3]).T
        w = n.reshape(-1, 3).astype(np.float64) @ N.T
        out.append(w / np.linalg.norm(w, axis=1, keepdims=True))
    return np.vstack(out)


@pytest.mark.parametrize("eye, degree", [((0.0, 0.0, 1.0, 0.0), 2), ((2.5, -1.5, 4.0, 1.0), 2),
                                         ((2.5, -1.5, 4.0, 1.0), 6), ((0.0, 0.0, 1.0, 0.0), 8)])
def test_offscreen_glossy_draw_matches_the_cpu_per_pixel(scene, gpu_mod, mods, bundled_hdri, eye, degree):
    """A glossy metal sphere over a glossy plane, drawn offscreen (orthographic raster) with the
    viewer straight above or at a camera position, at degree 2, 6 and 8 (issue 37: every degree,
    M·L from a stream texture): each pixel equals ``glossy_radiance`` of the pixel's interpolated
    incident radiance M·L and normal, with the view vector of that pixel (the view lobe, glossy
    weight and diffuse layer by n·v)."""
    from bpy_scenes import new_material

    image_world(scene, bundled_hdri("sunset"))
    scene.prt.degree = degree
    bpy.ops.prt.project_world()
    sphere = add_mesh("uv_sphere", segments=32, ring_count=16, radius=1.0, location=(0.3, 0, 1.0))
    bpy.ops.object.shade_smooth()
    sphere.rotation_euler = (0.4, 0.2, 0.9)
    plane = add_mesh("grid", x_subdivisions=12, y_subdivisions=12, size=3)
    mat = new_material("Metal")
    p = mat.node_tree.nodes["Principled BSDF"]
    p.inputs["Metallic"].default_value, p.inputs["Roughness"].default_value = 1.0, 0.75
    p.inputs["Base Color"].default_value = (0.9, 0.6, 0.3, 1.0)
    sphere.data.materials.append(mat)
    select_only(sphere, plane)
    bpy.ops.prt.bake(mode="GLOSSY", degree=degree, samples=64)
    scene.prt.exposure = 0.5
    n, px = _draw(gpu_mod, mods, scene, [sphere, plane], s=1.6, eye=eye)
    assert n == 2, mods.viewport.problems()
    verts, tris, _ = world_triangles([sphere, plane])
    K = (degree + 1) ** 2
    light = mods.light.current_light(scene, K)
    glossy = mods.ops.read_transport
    incident, diffuse, slot, finishes = [], [], [], []
    for i, o in enumerate((sphere, plane)):
        M, meta = glossy(o)
        T, _ = glossy(o, part="diffuse")
        shown, lit = glossy_light(M, T, light)  # with the light they bounce onto each other
        incident.append(shown)
        diffuse.append(meta["diffuse_weight"][0] * 0.8 * lit)  # the plane: no material, grey 0.8
        finishes += mods.bake_meta.BakeMeta.from_dict(meta).finishes()
        slot.append(np.full((M.shape[0], 1), float(i)))  # one slot each: the object's finish
    values = np.hstack([np.vstack(incident), _world_normals([sphere, plane]), verts, np.vstack(diffuse),
                        np.vstack(slot)])
    ref_values, inner = top_view_reference(verts, tris, values, 1.6, 96, 96)
    flat = ref_values[inner]
    c = 3 * K  # columns after M·L: normal, position, diffuse, slot
    normal, pos = flat[:, c:c + 3], flat[:, c + 3:c + 6]
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    view = np.broadcast_to(eye[:3], pos.shape) - pos if eye[3] else np.broadcast_to(eye[:3], pos.shape)
    ref = mods.shading.glossy_radiance(flat[:, :c].reshape(-1, K, 3), normal, view, finishes,
                                       flat[:, c + 9].round().astype(int), flat[:, c + 6:c + 9]) * 0.5
    err = np.abs(px[..., :3][inner] - ref)
    print(f"glossy degree {degree} eye {eye}: {inner.sum()} pixels, max |gpu - cpu| {err.max():.2e} "
          f"of max {ref.max():.3f}")
    assert inner.sum() > 2000 and ref.max() > 0.05
    # float32 GPU arithmetic (Y at two axes, 27-term sums) vs float64, the fragment's own barycentric
    # interpolation of M·L; the largest at a few silhouette pixels (n·v → 0, where the lobe's
    # polynomials are steepest): measured 3.7e-5 of the brightest pixel, 99.9% of pixels ≤ 1e-5
    assert err.max() <= 6e-5 * ref.max(), err.max()


def test_offscreen_glossy_draw_gives_each_material_its_own_lobe(scene, gpu_mod, mods, bundled_hdri):
    """A multi-material mesh (two islands: a sharp-ish metal and a rough painted one) under a
    sphere: each material's triangles are drawn with its own lobe, glossy and diffuse weights —
    each pixel equals the CPU with that material's roughness."""
    from bpy_scenes import two_material_islands

    image_world(scene, bundled_hdri("sunset"))
    scene.prt.degree = 2
    bpy.ops.prt.project_world()
    islands, slot = two_material_islands([(0.7, 1.0, (0.9, 0.6, 0.3)), (1.0, 0.3, (0.2, 0.5, 0.9))])
    add_mesh("uv_sphere", segments=24, ring_count=12, radius=0.5, location=(0.2, 0.1, 0.9))
    select_only(islands)
    bpy.ops.prt.bake(mode="GLOSSY", degree=2, samples=64)
    n, px = _draw(gpu_mod, mods, scene, [islands], s=1.6, eye=(1.5, -2.0, 3.0, 1.0))
    assert n == 1, mods.viewport.problems()
    verts, tris, _ = world_triangles([islands])
    light = mods.light.current_light(scene, 9)
    M, meta = mods.ops.read_transport(islands)
    T, _ = mods.ops.read_transport(islands, part="diffuse")
    base = np.array([[0.9, 0.6, 0.3], [0.2, 0.5, 0.9]])
    assert meta["roughness"] == [pytest.approx(0.7), pytest.approx(1.0)]
    shown, lit = glossy_light(M, T, light)
    diffuse = np.asarray(meta["diffuse_weight"])[slot, None] * base[slot] * lit
    values = np.hstack([shown, _world_normals([islands]), verts, diffuse,
                        slot[:, None].astype(np.float64)])
    ref_values, inner = top_view_reference(verts, tris, values, 1.6, 96, 96)
    flat = ref_values[inner]
    normal = flat[:, 27:30] / np.linalg.norm(flat[:, 27:30], axis=1, keepdims=True)
    view = np.array([1.5, -2.0, 3.0]) - flat[:, 30:33]
    drawn_slot = flat[:, 36].round().astype(int)
    ref = mods.shading.glossy_radiance(flat[:, :27].reshape(-1, 9, 3), normal, view,
                                       mods.bake_meta.BakeMeta.from_dict(meta).finishes(), drawn_slot, flat[:, 33:36])
    err = np.abs(px[..., :3][inner] - ref)
    print(f"two materials: {inner.sum()} pixels, max |gpu - cpu| {err.max():.2e} of max {ref.max():.3f}")
    assert set(np.unique(drawn_slot)) == {0, 1}  # both materials are in view
    assert err.max() <= 2e-5 * ref.max(), err.max()


def test_layout_beyond_vertex_inputs_goes_through_the_stream_texture(mods, addon):
    assert mods.glsl.attribute_budget_message(16, True) is None  # degree 3 RGB: 12 inputs
    msg = mods.glsl.attribute_budget_message(25, True)  # degree 4 RGB: 19 inputs
    assert msg and "at most 14" in msg  # 16 vertex inputs: position, albedo and 14 transport
    with pytest.raises(ValueError, match="at most"):
        mods.glsl.create_shader(25, True)
    budgets = addon.sub("shaders.budgets")
    # beyond them drawn whole through the stream texture: test_offscreen_draw_matches_cpu_reconstruction
    assert budgets.fits_viewport_inputs(3, True) and not budgets.fits_viewport_inputs(4, True)


def test_handler_lifecycle(scene, mods):
    vp = mods.overlay
    vp.remove_handler()
    assert not vp.has_handler()
    scene.prt.display = True
    assert vp.has_handler()
    first = vp._handle
    vp.ensure_handler()
    assert vp._handle is first  # never duplicated
    scene.prt.display = False
    assert not vp.has_handler()  # no scene shows PRT: no handler
    scene.prt.display = True
    assert vp.has_handler()
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)  # a file load removes it
    assert not vp.has_handler() and mods.viewport._batches == {}
    vp.remove_handler()  # removing twice is harmless


def test_rebake_invalidates_the_cached_batch(scene, gpu_mod, mods):
    from bpy_scenes import uniform_world

    uniform_world(scene)
    bpy.ops.prt.project_world()
    plane = add_mesh("grid", x_subdivisions=4, y_subdivisions=4, size=2)
    select_only(plane)
    bpy.ops.prt.bake(mode="UNSHADOWED", degree=1)
    _draw(gpu_mod, mods, scene, [plane], s=1.5, W=16, H=16)
    first = mods.viewport._batches[plane.as_pointer()][0]
    bpy.ops.prt.bake(mode="UNSHADOWED", degree=1)  # same settings, same second: still a new bake
    _draw(gpu_mod, mods, scene, [plane], s=1.5, W=16, H=16)
    assert mods.viewport._batches[plane.as_pointer()][0] != first


@pytest.mark.parametrize("mode, degree", [("SHADOWED", 2), ("SHADOWED", 6), ("INTERREFLECTED", 8)])
def test_offscreen_draw_of_a_texel_bake_matches_the_cpu_texel_reference(scene, gpu_mod, mods, addon, bundled_hdri,
                                                                       mode, degree):
    """The texel shader (atlas read with exact bilinear weights) against the CPU reference: the
    same texels, the same sum, the material's albedo (mono) — degree 2, 6 mono and 8 RGB (issue 37:
    every degree; the atlas holds any)."""
    image_world(scene, bundled_hdri("forest"))
    scene.prt.degree = degree
    bpy.ops.prt.project_world()
    add_mesh("uv_sphere", segments=32, ring_count=16, radius=0.4, location=(0.3, -0.2, 0.6))
    plane = add_mesh("plane", size=3)
    select_only(plane)
    assert bpy.ops.prt.bake(mode=mode, degree=degree, samples=64, target="TEXELS", resolution=32) == {"FINISHED"}
    scene.prt.exposure = 0.5
    scene.prt.env_rotation = (0.0, 0.0, 1.0)
    W = 96
    n, px = _draw(gpu_mod, mods, scene, [plane], s=1.4, W=W, H=W)
    assert n == 1
    T, _, _ = mods.ops.read_texel_transport(plane)
    c = (np.arange(W) + 0.5) / W * 2.8 - 1.4
    x, y = np.meshgrid(c, -c, indexing="xy")  # row 0 at the top, as _draw returns
    uv = np.column_stack([x.ravel() / 3 + 0.5, y.ravel() / 3 + 0.5])
    t = addon.sub("prt_addon.texels").sample(T.reshape(32, 32, -1), uv).reshape(-1, *T.shape[2:])
    albedo = 1.0 if mode == "INTERREFLECTED" else 0.8  # RGB transport holds its albedo
    ref = (mods.shading.shade(t, mods.light.current_light(scene, (degree + 1) ** 2)) * albedo * 0.5).reshape(W, W, 3)
    err = np.abs(px[..., :3] - ref)
    print(f"texel viewport {mode} degree {degree}: max |gpu - cpu| {err.max():.2e} of max {np.abs(ref).max():.3f}")
    # float32 GPU arithmetic and the rasteriser's UV interpolation at pixel centres
    assert err.max() <= 5e-5 * np.abs(ref).max()


@pytest.mark.parametrize("degree", [2, 4])
def test_offscreen_draw_of_a_glossy_texel_bake_matches_the_cpu(scene, gpu_mod, mods, addon, bundled_hdri, degree):
    """Issue 40: a copper plane baked per texel, glossy (its compressed matrices, the sphere above
    bouncing light onto it), drawn toward an eye straight above: each pixel equals the CPU's glossy
    radiance of the texels' kept matrices (read back, reconstructed, the light applied), sampled
    bilinearly at the pixel's UV — degree 2 and 4 (the viewport shows every degree)."""
    from bpy_scenes import copper_plane_under_sphere, texel_glossy_from_above

    image_world(scene, bundled_hdri("sunset"))
    scene.prt.degree = degree
    bpy.ops.prt.project_world()
    plane = copper_plane_under_sphere()
    assert bpy.ops.prt.bake(mode="GLOSSY", degree=degree, samples=64, target="TEXELS", resolution=32) == {"FINISHED"}
    scene.prt.exposure = 0.5
    scene.prt.env_rotation = (0.0, 0.0, 1.0)
    W = 96
    n, px = _draw(gpu_mod, mods, scene, [plane], s=1.4, W=W, H=W)
    assert n == 1, mods.viewport.problems()
    c = (np.arange(W) + 0.5) / W * 2.8 - 1.4
    x, y = np.meshgrid(c, -c, indexing="xy")  # row 0 at the top, as _draw returns
    uv = np.column_stack([x.ravel() / 3 + 0.5, y.ravel() / 3 + 0.5])
    light = mods.light.current_light(scene, (degree + 1) ** 2)
    ref = texel_glossy_from_above(addon, plane, light, uv).reshape(W, W, 3) * 0.5
    err = np.abs(px[..., :3] - ref)
    print(f"glossy texel viewport degree {degree}: max |gpu - cpu| {err.max():.2e} of max {np.abs(ref).max():.3f}")
    assert np.abs(ref).max() > 0.05
    # float32 GPU arithmetic (Y at the lobe axes, the sums) and the rasteriser's UV at pixel centres
    assert err.max() <= 6e-5 * np.abs(ref).max(), err.max()
