"""Hard edges: flat faces, sharp edges and custom normals bake per face corner (H47…).

The transport of a face corner is that of its own shading normal (Blender's corner normals);
meshes whose corners all share their vertex's normal keep point-domain storage.
"""

import math

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
from bpy_scenes import add_mesh, select_only, uniform_world  # noqa: E402

SQRT_4PI = 2.0 * math.sqrt(math.pi)


@pytest.fixture
def m(addon):
    class M:
        read = addon.sub("operators").read_transport
        transport = addon.sub("prt_addon.transport")
        shading = addon.sub("prt_addon.shading")
        envmap = addon.sub("prt_addon.envmap")
    return M


def corner_normals(obj):
    me = obj.data
    n = np.empty(len(me.loops) * 3, np.float32)
    me.corner_normals.foreach_get("vector", n)
    return n.reshape(-1, 3).astype(np.float64)


def bake(obj, **kw):
    select_only(obj)
    kw.setdefault("samples", 64)
    assert bpy.ops.prt.bake(**kw) == {"FINISHED"}


def test_h47_flat_cube_unshadowed_is_the_face_normals_transport(scene, m):
    """H47: Blender's default (flat) cube, unshadowed: every face corner's transport is the analytic
    transport of its face normal (≤ 1e-6) — the top face's corners are not the sides' any more — and
    it is stored per corner."""
    uniform_world(scene)
    cube = add_mesh("cube", rotation=(0.3, 0.2, 0.1))
    bake(cube, mode="UNSHADOWED", degree=2)
    T, meta = m.read(cube)
    assert meta["domain"] == "CORNER" and T.shape == (len(cube.data.loops), 9)
    world_normals = corner_normals(cube) @ np.array(cube.matrix_world)[:3, :3].T  # rotation only
    np.testing.assert_allclose(T, m.transport.unshadowed(world_normals, 2), atol=1e-6)


def test_h48_flat_cube_shadowed_under_a_white_sky_shades_one(scene, m):
    """H48: the flat cube alone, shadowed, under a white sky: every corner shades to 1 (≤ 1e-4):
    each corner's rays leave along its own face normal, so its own faces never block them."""
    uniform_world(scene)
    cube = add_mesh("cube")
    bake(cube, mode="SHADOWED", degree=2, samples=256)
    T, _ = m.read(cube)
    np.testing.assert_allclose(T[:, 0] * SQRT_4PI, 1.0, atol=1e-4)
    bake(cube, mode="INTERREFLECTED", degree=1, samples=64)  # nothing to bounce from: albedo only
    T, _ = m.read(cube)
    np.testing.assert_allclose(T[:, 0, :] * SQRT_4PI, 0.8, atol=1e-4)


def test_h49_smooth_sphere_stays_point_domain_and_unchanged(scene, m):
    """H49: a smooth UV sphere keeps point-domain storage, bit-identical to baking its vertex
    normals directly through the core (same rays)."""
    uniform_world(scene)
    sphere = add_mesh("uv_sphere", location=(0, 0, 1))
    bpy.ops.object.shade_smooth()
    plane = add_mesh("grid", size=4)
    bake(sphere, mode="SHADOWED", degree=2, samples=64, seed=5, plan=False, occluders="NONE")
    T, meta = m.read(sphere)
    assert meta["domain"] == "POINT" and T.shape[0] == len(sphere.data.vertices)
    me = sphere.data
    v = np.empty(len(me.vertices) * 3, np.float32)
    me.vertices.foreach_get("co", v)
    n = np.empty(len(me.vertices) * 3, np.float32)
    me.vertex_normals.foreach_get("vector", n)
    me.calc_loop_triangles()
    t = np.empty(len(me.loop_triangles) * 3, np.int32)
    me.loop_triangles.foreach_get("vertices", t)
    ref = m.transport.bake(v.reshape(-1, 3).astype(np.float64) + (0, 0, 1), t.reshape(-1, 3),
                           n.reshape(-1, 3).astype(np.float64), mode="SHADOWED", degree=2, samples=64, seed=5)
    assert np.array_equal(T, ref.transport)
    assert plane is not None


def test_h50_smooth_by_angle_and_custom_normals_follow_the_corner_normals(scene, m):
    """H50: *Smooth by Angle* (sharp edges between the cylinder's caps and side) and custom
    normals set through the API bake each corner with its own corner normal (unshadowed,
    ≤ 1e-6 against the analytic transport of Blender's corner normals)."""
    uniform_world(scene)
    cyl = add_mesh("cylinder", vertices=16)
    bpy.ops.object.shade_smooth_by_angle()
    bake(cyl, mode="UNSHADOWED", degree=2)
    T, meta = m.read(cyl)
    assert meta["domain"] == "CORNER"
    np.testing.assert_allclose(T, m.transport.unshadowed(corner_normals(cyl), 2), atol=1e-6)

    plane = add_mesh("grid", x_subdivisions=3, y_subdivisions=3, size=2, location=(5, 0, 0))
    tilted = np.tile([0.3, 0.0, 0.9539392], (len(plane.data.loops), 1))  # unit, tilted towards +X
    plane.data.normals_split_custom_set(tilted.tolist())
    bake(plane, mode="UNSHADOWED", degree=2)
    T, meta = m.read(plane)
    normals = corner_normals(plane)
    assert np.abs(normals - tilted).max() < 1e-3  # Blender kept the custom normals
    np.testing.assert_allclose(T, m.transport.unshadowed(normals, 2), atol=1e-6)


def test_h51_flat_cube_in_the_viewport_matches_the_cpu(scene, addon, m):
    """H51: the offscreen viewport draw of a flat cube seen from above shows the top face's own
    shading — flat, no gradient — equal to the CPU reconstruction of its corners (≤ 5e-5)."""
    import gpu

    if bpy.app.version < (5, 2, 0) or not hasattr(gpu, "init"):
        pytest.skip("the gpu module cannot draw in background before Blender 5.2")
    gpu.init()
    overlay = addon.sub("operators.show.viewport_draw")
    world = uniform_world(scene)
    world.node_tree.nodes["Background"].inputs["Color"].default_value = (1, 1, 1, 1)
    bpy.ops.prt.project_world()
    cube = add_mesh("cube")
    bake(cube, mode="UNSHADOWED", degree=2)
    light = addon.sub("operators.show.light_state").current_light(scene, 9)
    T, _ = m.read(cube)
    top = [i for i, loop in enumerate(cube.data.loops) if corner_normals(cube)[i][2] > 0.99]
    expected = 0.8 * m.shading.shade(T[top], light)  # mono × the default grey
    off = gpu.types.GPUOffScreen(32, 32, format="RGBA32F")
    with off.bind():
        fb = gpu.state.active_framebuffer_get()
        fb.clear(color=(0.0, 0.0, 0.0, 0.0), depth=1.0)
        proj = np.array([[0.5, 0, 0, 0], [0, 0.5, 0, 0], [0, 0, -0.05, 0], [0, 0, 0, 1.0]])
        overlay.draw_objects([cube.evaluated_get(bpy.context.evaluated_depsgraph_get())], scene, proj)
        px = np.array(fb.read_color(0, 0, 32, 32, 4, 0, "FLOAT").to_list()).reshape(32, 32, 4)
    off.free()
    inner = px[10:22, 10:22, :3].reshape(-1, 3)
    np.testing.assert_allclose(inner, np.broadcast_to(expected[0], inner.shape), atol=5e-5)
    np.testing.assert_allclose(expected, np.broadcast_to(expected[0], expected.shape), atol=1e-6)  # flat top


@pytest.mark.slow
def test_h52_low_poly_flat_object_matches_cycles(scene, addon, m):
    """H52: Cycles' DIFFUSE vertex bake (direct) of a flat-shaded low-poly object agrees with the
    per-corner bake within 2% RMS (Cycles evaluates each face corner with its face normal, so
    its shading terminator matches flat faces)."""
    world = uniform_world(scene)
    world.node_tree.nodes["Background"].inputs["Color"].default_value = (1, 1, 1, 1)
    ico = add_mesh("ico_sphere", subdivisions=1, location=(0, 0, 1.2))
    plane = add_mesh("grid", size=6)
    bake(ico, mode="SHADOWED", degree=2, samples=1024)
    T, meta = m.read(ico)
    assert meta["domain"] == "CORNER"
    ours = T[:, 0] * SQRT_4PI
    # Cycles bakes colour attributes per corner too: read them in the corner domain
    ico.data.color_attributes.new("cycles_ref", "FLOAT_COLOR", "CORNER")
    ico.data.color_attributes.active_color = ico.data.color_attributes["cycles_ref"]
    scene.render.engine = "CYCLES"
    scene.cycles.samples = 256
    scene.cycles.use_denoising = False
    select_only(ico)
    bpy.ops.object.bake(type="DIFFUSE", pass_filter={"DIRECT"}, target="VERTEX_COLORS")
    buf = np.empty(len(ico.data.loops) * 4, np.float32)
    ico.data.color_attributes["cycles_ref"].data.foreach_get("color", buf)
    ref = buf.reshape(-1, 4)[:, 0].astype(np.float64)
    err = float(np.sqrt(np.mean((ours - ref) ** 2)) / np.sqrt(np.mean(ref ** 2)))
    print(f"flat ico sphere vs Cycles DIRECT per corner: relative RMS {err:.4f}")
    assert err <= 0.02
    assert plane is not None
