"""Hard cases from scenes built the way artists build them (through bpy and the operators).

Numbers continue the numeric cases (H27…); each asserts the right number against the same
geometry built the plain way, baked with the same rays (same seed, same vertex order).
"""

import math

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
from bpy_scenes import add_mesh, image_world, new_world, select_only, uniform_world  # noqa: E402

SQRT_4PI = 2.0 * math.sqrt(math.pi)  # a unit white sky's L00: white-sky shading = T00 · 2√π


@pytest.fixture
def read(addon):
    return addon.sub("operators").read_transport


def white(T):
    """Shading under a uniform white sky of radiance 1 (mono, or the mean of RGB)."""
    s = T[:, 0] * SQRT_4PI
    return s.mean(axis=1) if s.ndim == 2 else s


def bake(obj, **kwargs):
    select_only(obj)
    kwargs.setdefault("samples", 64)
    assert bpy.ops.prt.bake(**kwargs) == {"FINISHED"}


def test_h27_mirrored_by_scale_parent_or_instance(scene, read):
    """H27: a mirrored object — by its own scale, by a parent's — bakes the same transport as the
    geometry with the transform applied (≤ 1e-5, same rays; at 512 samples, so through the
    adaptive sampler, whose pilot decides which rays follow), and a mirrored sphere under a white
    sky shades 1 (it baked black before); a mirrored collection instance shadows like the real,
    applied geometry (≤ 1e-5)."""
    uniform_world(scene)
    monkey = add_mesh("monkey", location=(0.3, -0.2, 1.0))
    bpy.ops.object.shade_smooth()
    monkey.scale = (-1.0, 1.0, 1.0)
    bake(monkey, mode="SHADOWED", seed=3, samples=512)
    mirrored, _ = read(monkey)
    assert white(mirrored).mean() > 0.5
    bpy.ops.object.transform_apply(location=False, rotation=False, scale=True)
    bake(monkey, mode="SHADOWED", seed=3, samples=512)
    applied, _ = read(monkey)
    np.testing.assert_allclose(mirrored, applied, atol=1e-5)

    sphere = add_mesh("uv_sphere", location=(4, 0, 1))
    bpy.ops.object.shade_smooth()
    parent = bpy.data.objects.new("Mirror parent", None)
    scene.collection.objects.link(parent)
    parent.scale = (1.0, -1.0, 1.0)
    sphere.parent = parent
    bake(sphere, mode="SHADOWED", occluders="NONE")
    np.testing.assert_allclose(white(read(sphere)[0]), 1.0, atol=1e-5)  # convex: nothing blocks it


def _plane_under(scene, read, cube_factory):
    uniform_world(scene)
    plane = add_mesh("grid", x_subdivisions=8, y_subdivisions=8, size=4)
    cube_factory()
    bpy.context.view_layer.update()
    bake(plane, mode="SHADOWED", seed=1, samples=128)
    return white(read(plane)[0])


def _instance_cube(mirror: bool):
    def make():
        coll = bpy.data.collections.new("Props")
        bpy.ops.mesh.primitive_cube_add(size=1.0, location=(0, 0, 0))
        cube = bpy.context.active_object
        for c in cube.users_collection:
            c.objects.unlink(cube)
        coll.objects.link(cube)
        empty = bpy.data.objects.new("Props instance", None)
        empty.instance_type = "COLLECTION"
        empty.instance_collection = coll
        empty.location = (0.2, 0.1, 0.8)
        empty.scale = (-1.0, 1.0, 1.0) if mirror else (1.0, 1.0, 1.0)
        bpy.context.scene.collection.objects.link(empty)
    return make


def _real_cube():
    bpy.ops.mesh.primitive_cube_add(size=1.0, location=(0.2, 0.1, 0.8))


@pytest.mark.parametrize("mirror", [False, True])
def test_h28_collection_instances_cast_shadows(scene, read, mirror):
    """H28: a plane under a collection-instanced cube (also mirrored) shades like under a real
    cube at the same place (≤ 1e-5, same rays); it shaded 1.0 (no shadow) before."""
    instanced = _plane_under(scene, read, _instance_cube(mirror))
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    real = _plane_under(bpy.context.scene, read, _real_cube)
    assert real.min() < 0.5  # the cube really shadows the plane
    np.testing.assert_allclose(instanced, real, atol=1e-5)


def test_h29_geometry_nodes_and_vertex_instances_cast_shadows(scene, read):
    """H29: geometry-nodes *Instance on Points* and vertex instancing shadow like the same cubes
    as real meshes (≤ 1e-5, same rays)."""
    def gn_instances():
        bpy.ops.mesh.primitive_cube_add(size=0.5, location=(0, 0, -5))
        cube = bpy.context.active_object
        holder = add_mesh("plane", size=1.0, location=(0, 0, 1.0))
        holder.name = "Instancer"
        tree = bpy.data.node_groups.new("Instancer", "GeometryNodeTree")
        tree.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
        tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
        g_in, g_out = tree.nodes.new("NodeGroupInput"), tree.nodes.new("NodeGroupOutput")
        inst = tree.nodes.new("GeometryNodeInstanceOnPoints")
        info = tree.nodes.new("GeometryNodeObjectInfo")
        info.inputs["Object"].default_value = cube
        tree.links.new(g_in.outputs[0], inst.inputs["Points"])
        tree.links.new(info.outputs["Geometry"], inst.inputs["Instance"])
        tree.links.new(inst.outputs["Instances"], g_out.inputs[0])
        holder.modifiers.new("Instances", "NODES").node_group = tree
        cube.location = (0, 0, 0)  # Object Info (original space) places the instance at each point
        cube.hide_render = True  # the source is disabled in renders: only the instances shadow

    def real_cubes():
        for x, y in ((-0.5, -0.5), (0.5, -0.5), (-0.5, 0.5), (0.5, 0.5)):
            bpy.ops.mesh.primitive_cube_add(size=0.5, location=(x, y, 1.0))

    instanced = _plane_under(scene, read, gn_instances)
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    real = _plane_under(bpy.context.scene, read, real_cubes)
    assert real.min() < 0.8  # the four cubes really shadow the plane
    np.testing.assert_allclose(instanced, real, atol=1e-5)

    def vertex_instances():
        bpy.ops.mesh.primitive_cube_add(size=0.5, location=(0, 0, 0))
        cube = bpy.context.active_object
        holder = add_mesh("plane", size=1.0, location=(0, 0, 1.0))
        holder.instance_type = "VERTS"
        holder.show_instancer_for_viewport = holder.show_instancer_for_render = False
        cube.parent = holder

    def real_cubes_and_child():  # the depsgraph (what renders) also shows the child at its own place
        real_cubes()
        bpy.ops.mesh.primitive_cube_add(size=0.5, location=(0, 0, 1.0))

    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    instanced = _plane_under(bpy.context.scene, read, vertex_instances)
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    real = _plane_under(bpy.context.scene, read, real_cubes_and_child)
    np.testing.assert_allclose(instanced, real, atol=1e-5)


def test_h30_small_object_far_from_the_origin(scene, read):
    """H30: a 1 mm Suzanne at (400 m, 400 m) shades like the same object at the origin (mean
    |Δ| ≤ 1e-3 under a white sky; it was 0.63 vs 0.34 before the trace frame was centred)."""
    uniform_world(scene)
    monkey = add_mesh("monkey", size=0.001)
    bpy.ops.object.shade_smooth()
    bake(monkey, mode="SHADOWED", seed=2, samples=256, occluders="NONE")
    at_origin = white(read(monkey)[0])
    monkey.location = (400.0, 400.0, 0.0)
    bake(monkey, mode="SHADOWED", seed=2, samples=256, occluders="NONE")
    far = white(read(monkey)[0])
    assert at_origin.min() < 0.7  # it does shadow itself
    assert np.abs(far - at_origin).mean() <= 1e-3


def _light_path_world(scene, hdri):
    """Black to the camera, the HDRI to lighting: Mix Shader(Is Camera Ray, HDRI, black)."""
    world = new_world("Camera trick")
    nt = world.node_tree
    env = nt.nodes.new("ShaderNodeTexEnvironment")
    env.image = bpy.data.images.load(str(hdri), check_existing=True)
    lit = nt.nodes["Background"]
    nt.links.new(env.outputs["Color"], lit.inputs["Color"])
    black = nt.nodes.new("ShaderNodeBackground")
    black.inputs["Color"].default_value = (0, 0, 0, 1)
    mix = nt.nodes.new("ShaderNodeMixShader")
    path = nt.nodes.new("ShaderNodeLightPath")
    nt.links.new(path.outputs["Is Camera Ray"], mix.inputs["Fac"])
    nt.links.new(lit.outputs[0], mix.inputs[1])
    nt.links.new(black.outputs[0], mix.inputs[2])
    nt.links.new(mix.outputs[0], nt.nodes["World Output"].inputs["Surface"])
    scene.world = world
    return world


def test_h31_world_read_as_diffuse_rays_see_it(scene, bundled_hdri, addon):
    """H31: a World black to the camera and an HDRI to lighting (Light Path › Is Camera Ray mix)
    projects like the plain HDRI World (≤ 1e-6, exactly: no render), and the user's World is
    unchanged; a rotation-only VECTOR Mapping reads exactly like POINT (no render); a black World
    warns."""
    from bpy_scenes import blend_state

    world_mod = addon.sub("operators.scene.world_light")
    _light_path_world(scene, bundled_hdri("forest"))
    before = blend_state()
    trick = world_mod.world_light(scene, 2)
    assert blend_state() == before and len(bpy.data.worlds) == 1
    assert trick.source == "image" and "diffuse ray" in trick.detail
    image_world(scene, bundled_hdri("forest"))
    plain = world_mod.world_light(scene, 2)
    assert np.abs(trick.coeffs - plain.coeffs).max() <= 1e-6 * np.abs(plain.coeffs).max()

    world, env = image_world(scene, bundled_hdri("forest"), name="Mapped")
    nt = world.node_tree
    mapping, coord = nt.nodes.new("ShaderNodeMapping"), nt.nodes.new("ShaderNodeTexCoord")
    nt.links.new(coord.outputs["Generated"], mapping.inputs["Vector"])
    nt.links.new(mapping.outputs["Vector"], env.inputs["Vector"])
    mapping.inputs["Rotation"].default_value = (0.0, 0.0, 0.7)
    point = world_mod.world_light(scene, 3)
    mapping.vector_type = "VECTOR"
    vector = world_mod.world_light(scene, 3)
    assert vector.source == "image" and np.abs(vector.coeffs - point.coeffs).max() <= 1e-12

    uniform_world(scene, rgb=(0.0, 0.0, 0.0))
    assert any("black" in w for w in world_mod.world_light(scene, 2).warnings)


def test_h32_rebake_after_use_in_renders_reads_the_original_material(scene, read):
    """H32: after *Use PRT in Renders*, an interreflected re-bake still reads the user's red albedo
    (not the PRT copy's emission: grey 0.8 before), and re-bakes re-wire the copies to the group
    of the new layout (shadowed L2 mono → interreflected L2 RGB → shadowed L3 mono)."""
    uniform_world(scene)
    sphere = add_mesh("uv_sphere", location=(0, 0, 1.2))
    mat = bpy.data.materials.new("Red paint")
    if bpy.app.version < (5, 0, 0):
        mat.use_nodes = True
    mat.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (0.8, 0.05, 0.05, 1)
    sphere.data.materials.append(mat)
    plane = add_mesh("grid", size=6)
    bake(sphere, mode="SHADOWED", degree=2)
    select_only(sphere)
    assert bpy.ops.prt.assign_shading() == {"FINISHED"}
    copy = sphere.material_slots[0].material
    assert copy is not mat and copy.node_tree.nodes["PRT Shading"].node_tree.name == "PRT Shading L2 Mono"
    select_only(sphere, plane)
    assert bpy.ops.prt.bake(mode="INTERREFLECTED", degree=2, samples=64) == {"FINISHED"}
    T, _ = read(sphere)
    red, green = T[:, 0, 0].mean(), T[:, 0, 1].mean()
    assert red / green > 10  # red albedo 0.8 vs 0.05 (the bounces mix in some grey plane light); 1.0 before
    assert copy.node_tree.nodes["PRT Shading"].node_tree.name == "PRT Shading L2 RGB"
    bake(sphere, mode="SHADOWED", degree=3)
    assert copy.node_tree.nodes["PRT Shading"].node_tree.name == "PRT Shading L3 Mono"


def test_h33_textured_material_feeds_the_render_albedo(scene):
    """H33: *Use PRT in Renders* on an image-textured material links the node group's Albedo to
    the material's own texture (it was a constant grey)."""
    uniform_world(scene)
    plane = add_mesh("grid", size=2)
    mat = bpy.data.materials.new("Checker")
    if bpy.app.version < (5, 0, 0):
        mat.use_nodes = True
    tex = mat.node_tree.nodes.new("ShaderNodeTexImage")
    tex.image = bpy.data.images.new("checker", 8, 8)
    mat.node_tree.links.new(tex.outputs["Color"], mat.node_tree.nodes["Principled BSDF"].inputs["Base Color"])
    plane.data.materials.append(mat)
    bake(plane, mode="SHADOWED", degree=1)
    select_only(plane)
    bpy.ops.prt.assign_shading()
    node = plane.material_slots[0].material.node_tree.nodes["PRT Shading"]
    link = node.inputs["Albedo"].links[0]
    assert link.from_node.bl_idname == "ShaderNodeTexImage" and link.from_node.image == tex.image


def test_h34_material_seams_weighted_by_corner_angle(addon):
    """H34: at a material seam the per-vertex albedo weights each face by its corner angle, not
    by how many triangles it was cut into: a vertex between a red quad (two 45° corners) and a
    blue quad (one 90° corner) is exactly half red, half blue (≤ 1e-12; 2:1 before)."""
    albedo = addon.sub("operators.scene.albedo")
    scene_data = addon.sub("operators.scene.geometry")
    verts = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [-1, 0, 0], [-1, 1, 0.0]])
    # red quad 0-1-2-3 fanned at vertex 0 (45° + 45°); blue quad 0-3-5-4 cut along 3-4 (90° in one corner)
    tris = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 4], [3, 5, 4]])
    arrays = scene_data.MeshArrays(None, verts, tris, np.tile([0, 0, 1.0], (6, 1)), np.array([0, 0, 1, 1]))
    red, blue = albedo.AlbedoSource("constant", (1, 0, 0)), albedo.AlbedoSource("constant", (0, 0, 1))
    angles = albedo.corner_angles(verts, tris)
    at0 = [angles[i][list(tris[i]).index(0)] for i in range(3)]
    assert at0[0] + at0[1] == pytest.approx(at0[2], abs=1e-12) == pytest.approx(math.pi / 2)  # 90° each
    result = albedo.vertex_albedo(None, arrays, [red, blue], [])
    np.testing.assert_allclose(result[0], [0.5, 0.0, 0.5], atol=1e-12)


def test_h35_stale_bakes_are_reported(scene, addon):
    """H35: moving the baked object, editing its mesh, or moving an object that shadows it makes
    the panel say 'Bake is out of date' with the reason; a fresh bake is up to date."""
    panels = addon.sub("panels")
    meta_of = addon.sub("operators.store.vertex_attributes").read_meta
    uniform_world(scene)
    plane = add_mesh("grid", size=4)
    cube = add_mesh("cube", location=(0, 0, 1.5))
    bake(plane, mode="SHADOWED", samples=16)

    def reasons():
        bpy.context.view_layer.update()
        return panels.stale(plane, meta_of(plane.data), bpy.context)

    assert reasons() == []
    cube.location.z = 2.0
    assert reasons() == ["an object that shadows it moved or changed"]
    cube.location.z = 1.5
    assert reasons() == []
    plane.location.x = 0.5
    assert reasons() == ["moved, rotated or scaled"]
    plane.location.x = 0.0
    plane.data.vertices[0].co.z += 0.1
    plane.data.update()
    assert reasons() == ["its geometry changed (edit, modifier or deformation)"]
    bake(plane, mode="SHADOWED", samples=16)
    assert reasons() == []


def test_h36_degrees_that_do_not_meet_are_said(scene, capsys, addon, tmp_path):
    """H36: a bake above the degree of an environment projected from the World projects the World
    again at the bake's degree (it warned "has degree 2, the bake 4" and left the bands dark);
    above one it cannot project again (a cubemap folder) it warns, with the way forward; a bake
    beyond the renderers' attribute budgets is shown whole (it said "the viewport shows degree 3
    and Eevee/Cycles renders degree 3"): nothing to warn about."""
    uniform_world(scene)
    scene.prt.degree = 2
    bpy.ops.prt.project_world()
    plane = add_mesh("grid", size=2)
    capsys.readouterr()
    bake(plane, mode="SHADOWED", degree=4, samples=8)
    assert "World 'Uniform' projected at degree 4 to light it" in capsys.readouterr().out
    assert scene.prt.environments[scene.prt.active_environment].degree == 4
    envmap = addon.sub("prt_addon.envmap")
    (tmp_path / "sky").mkdir()
    for face in envmap.FACE_NAMES:
        envmap.save_image(tmp_path / "sky" / f"{face}.exr", np.ones((4, 4, 3), np.float32))
    scene.prt.degree = 2
    assert bpy.ops.prt.project_cubemap(directory=str(tmp_path / "sky")) == {"FINISHED"}
    capsys.readouterr()
    bake(plane, mode="SHADOWED", degree=4, samples=8)
    out = capsys.readouterr().out
    assert "environment 'sky' has lighting detail 2, the bake 4" in out and "project it again" in out
    bake(plane, mode="INTERREFLECTED", degree=4, samples=8)
    out = capsys.readouterr().out
    assert "attributes" not in out and "renders degree" not in out


def test_h37_subdivision_levels_that_differ_are_said(scene, capsys, read):
    """H37: a Subdivision modifier at viewport level 0 and render level 2 bakes the cage and says
    so (renders would show the subdivided surface)."""
    uniform_world(scene)
    cube = add_mesh("cube")
    mod = cube.modifiers.new("Subdivision", "SUBSURF")
    mod.levels, mod.render_levels = 0, 2
    capsys.readouterr()
    bake(cube, mode="SHADOWED", samples=8)
    assert "'Subdivision' is level 0 in the viewport and 2 in renders" in capsys.readouterr().out
    T, meta = read(cube)
    assert meta["domain"] == "CORNER" and T.shape[0] == len(cube.data.loops) == 24  # the cage's corners


def test_h38_black_bake_is_warned(scene, capsys):
    """H38: a mesh whose normals point inward (every ray blocked by itself) is warned about as
    'baked black under a white sky' instead of passing as converged."""
    uniform_world(scene)
    sphere = add_mesh("uv_sphere")
    bpy.ops.object.mode_set(mode="EDIT")
    bpy.ops.mesh.select_all(action="SELECT")
    bpy.ops.mesh.flip_normals()
    bpy.ops.object.mode_set(mode="OBJECT")
    capsys.readouterr()
    bake(sphere, mode="SHADOWED", samples=16)
    assert "'Sphere' baked black under a white sky" in capsys.readouterr().out


def test_h39_batch_summary_says_which_bakes_are_out_of_date(scene, tmp_path):
    """H39: the batch script names the existing bakes of the file that no longer match their
    scene (here: a baked plane moved after its bake), and bakes what it was asked to."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    uniform_world(scene)
    plane = add_mesh("grid", size=2)
    plane.name = "Old bake"
    bake(plane, mode="SHADOWED", samples=8)
    plane.location.x = 1.0
    add_mesh("uv_sphere", location=(5, 0, 1)).name = "Ball"
    path = tmp_path / "stale.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    env = {k: v for k, v in os.environ.items() if k != "BLENDER_USER_RESOURCES"}
    batch = Path(__file__).resolve().parents[2] / "operators" / "batch.py"
    run = subprocess.run([sys.executable, str(batch), str(path), "--objects", "Ball", "--samples", "8"],
                         capture_output=True, text=True, env=env, timeout=300)
    assert run.returncode == 0, run.stderr
    assert "the existing bake of 'Old bake' is out of date: moved, rotated or scaled" in run.stderr


def test_h40_viewport_shows_each_material_and_every_degree(scene, addon):
    """H40: the viewport shows a red/blue two-material mesh red and blue, face by face (mono bake
    × each corner's material colour, exactly at face centres ≤ 1e-5), and draws a degree-4 RGB bake
    whole through the stream texture (it was refused, then drawn at degree 3), with no note."""
    import gpu

    if bpy.app.version < (5, 2, 0) or not hasattr(gpu, "init"):
        pytest.skip("the gpu module cannot draw in background before Blender 5.2")
    try:
        gpu.init()
    except Exception as exc:  # noqa: BLE001
        pytest.skip(f"gpu.init() failed: {exc}")
    overlay, viewport = addon.sub("operators.show.viewport_draw"), addon.sub("shaders.viewport")
    uniform_world(scene)
    bpy.ops.prt.project_world()
    plane = add_mesh("grid", x_subdivisions=3, y_subdivisions=2, size=2)  # 2 × 1 faces
    for name, rgb in (("Red", (1, 0, 0, 1)), ("Blue", (0, 0, 1, 1))):
        mat = bpy.data.materials.new(name)
        if bpy.app.version < (5, 0, 0):
            mat.use_nodes = True
        mat.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = rgb
        plane.data.materials.append(mat)
    for poly in plane.data.polygons:
        poly.material_index = 0 if poly.center.x < 0 else 1
    bake(plane, mode="UNSHADOWED", degree=2)  # unoccluded under white: transport × light = 1

    def draw(objs):
        off = gpu.types.GPUOffScreen(64, 64, format="RGBA32F")
        with off.bind():
            fb = gpu.state.active_framebuffer_get()
            fb.clear(color=(0.0, 0.0, 0.0, 0.0), depth=1.0)
            deps = bpy.context.evaluated_depsgraph_get()
            proj = np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, -0.05, 0], [0, 0, 0, 1.0]])
            n = overlay.draw_objects([o.evaluated_get(deps) for o in objs], scene, proj)
            px = np.array(fb.read_color(0, 0, 64, 64, 4, 0, "FLOAT").to_list()).reshape(64, 64, 4)
        off.free()
        return n, px

    n, px = draw([plane])
    assert n == 1
    np.testing.assert_allclose(px[32, 16, :3], [1, 0, 0], atol=1e-5)  # left face: red
    np.testing.assert_allclose(px[32, 48, :3], [0, 0, 1], atol=1e-5)  # right face: blue
    scene.prt.degree = 4
    bpy.ops.prt.project_world()
    bake(plane, mode="INTERREFLECTED", degree=4, samples=8)
    n, px = draw([plane])
    assert n == 1 and plane.name not in viewport.problems()
    # the RGB transport holds each vertex's albedo (the middle column's averaged across the two
    # materials): red on the left, blue on the right (equality with the CPU sum: test_viewport)
    assert px[32, 16, 0] > 1.5 * px[32, 16, 2] and px[32, 48, 2] > 1.5 * px[32, 48, 0]


def test_h64_unselected_wall_bounces_the_closed_form(scene, read):
    """H64: a small patch facing a large unselected floor of albedo ρ = 0.5 under a uniform white
    sky gets the closed-form light: sky over the rest of its view plus ρ × the floor's share,
    (1 − s) + ρ·s with s = R²/(R² + h²) the floor disc's cosine-weighted share (≤ 1%)."""
    uniform_world(scene)
    floor = add_mesh("circle", vertices=64, radius=50.0, fill_type="NGON")
    paint = bpy.data.materials.new("Grey")
    if bpy.app.version < (5, 0, 0):
        paint.use_nodes = True
    paint.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (0.5, 0.5, 0.5, 1)
    floor.data.materials.append(paint)
    patch = add_mesh("grid", x_subdivisions=2, y_subdivisions=2, size=0.02, location=(0, 0, 1.0),
                     rotation=(math.pi, 0, 0))  # facing down at the floor
    patch.prt.use_albedo_override = True
    patch.prt.albedo_override = (1.0, 1.0, 1.0)
    bake(patch, mode="INTERREFLECTED", degree=2, samples=512, bounces=1)
    s = 50.0 ** 2 / (50.0 ** 2 + 1.0)
    expected = (1 - s) + 0.5 * s
    np.testing.assert_allclose(white(read(patch)[0]), expected, rtol=0.01)


def test_h65_bounce_sources_are_kept_or_dropped_by_their_bound(scene, read, capsys):
    """H65: the planner keeps a near floor as a bounce source and drops a far tiny object,
    saying so (as information, not a warning); dropping it changes the result by less than the
    tolerance it states."""
    uniform_world(scene)
    sphere = add_mesh("uv_sphere", location=(0, 0, 1.2))
    bpy.ops.object.shade_smooth()
    add_mesh("grid", x_subdivisions=8, y_subdivisions=8, size=6).name = "Ground"
    speck = add_mesh("cube", size=0.05, location=(40, 0, 1))
    speck.name = "Speck"
    capsys.readouterr()
    bake(sphere, mode="INTERREFLECTED", degree=2, samples=128, seed=1)
    out = capsys.readouterr().out
    assert "Info: Ground: bounces light onto the baked objects" in out
    assert "Info: Speck: too small, far or dark to bounce light" in out
    with_speck, _ = read(sphere)
    bpy.data.objects.remove(speck)
    bake(sphere, mode="INTERREFLECTED", degree=2, samples=128, seed=1)
    without, _ = read(sphere)
    assert np.abs(white(with_speck) - white(without)).max() <= 1e-3  # the bake's tolerance


@pytest.mark.parametrize("mirror", [False, True])
def test_h66_instances_reflect_like_the_real_object(scene, read, mirror):
    """H66: interreflected, a plane under a collection-instanced cube (mirrored too) gets the same
    bounced light as under a real cube at the same place (≤ 1e-5, same rays): instances reflect
    with their object's material, not only block."""
    def plane_under(make):
        uniform_world(bpy.context.scene)
        plane = add_mesh("grid", x_subdivisions=8, y_subdivisions=8, size=4)
        make()
        bpy.context.view_layer.update()
        bake(plane, mode="INTERREFLECTED", degree=1, seed=1, samples=64, bounces=2)
        return read(plane)[0]

    def real_cube():  # the same cube as an object, mirrored the same way (same node order, same rays)
        _real_cube()
        bpy.context.active_object.scale = (-1.0, 1.0, 1.0) if mirror else (1.0, 1.0, 1.0)

    instanced = plane_under(_instance_cube(mirror))
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    real = plane_under(real_cube)
    np.testing.assert_allclose(instanced, real, atol=1e-5)
