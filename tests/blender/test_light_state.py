"""Light state: switching environments, rotation (exact), keyframes, World sync, material wiring."""

import math

import bpy
import numpy as np
import pytest
from bpy_scenes import add_mesh, image_world, select_only, uniform_world


@pytest.fixture
def mods(addon):
    class M:
        light = addon.sub("operators.show.light_state")
        nodes = addon.sub("shaders.nodes")
        rotation = addon.sub("prt_addon.rotation")
        world = addon.sub("operators.scene.world_light")
        shading = addon.sub("prt_addon.shading")
        ops = addon.sub("operators")
    return M


def _baked_sphere(scene):
    sphere = add_mesh("uv_sphere", segments=16, ring_count=8)
    select_only(sphere)
    bpy.ops.prt.bake(mode="UNSHADOWED", degree=2)
    return sphere


def _group(mods):
    groups = mods.nodes.prt_groups()
    assert len(groups) == 1
    return groups[0]


def _light(mods):
    """The light the group reads (the active scene's light properties, up to its degree)."""
    degree = int(_group(mods)["prt_degree"])
    return mods.nodes.read_light_values(bpy.context.scene, (degree + 1) ** 2)


def test_switching_environments_uses_the_new_coefficients(scene, mods):
    uniform_world(scene, (1.0, 0.0, 0.0))
    bpy.ops.prt.project_world()
    scene.world.name = "Red"
    uniform_world(scene, (0.0, 0.0, 1.0))
    scene.world.name = "Blue"
    bpy.ops.prt.project_world()
    assert [e.name for e in scene.prt.environments] == ["Uniform", "Blue"]
    sphere = _baked_sphere(scene)
    select_only(sphere)
    bpy.ops.prt.assign_shading()
    L00 = 2 * math.sqrt(math.pi)
    np.testing.assert_allclose(_light(mods)[0], [0, 0, L00], rtol=1e-6)
    scene.prt.active_environment = 0  # switch: no re-bake, values follow at once
    np.testing.assert_allclose(_light(mods)[0], [L00, 0, 0], rtol=1e-6)
    np.testing.assert_allclose(mods.light.current_light(scene)[0], [L00, 0, 0], rtol=1e-12)


def test_rotation_property_rotates_the_light_exactly(scene, mods, bundled_hdri):
    image_world(scene, bundled_hdri("city"))
    bpy.ops.prt.project_world()
    _baked_sphere(scene)
    bpy.ops.prt.assign_shading()
    base = scene.prt.environments[0].get_coeffs()
    scene.prt.env_rotation = (0.3, -0.2, 1.2)
    R = mods.light.rotation_matrix(scene)
    expect = mods.rotation.rotate_coeffs(base, R)
    np.testing.assert_allclose(mods.light.current_light(scene), expect, atol=1e-12)
    np.testing.assert_allclose(_light(mods), expect, rtol=1e-6, atol=1e-6)


def test_keyframed_rotation_relights_on_frame_change(scene, mods):
    uniform_world(scene)
    bpy.ops.prt.project_world()
    env = scene.prt.environments[0]
    c = env.get_coeffs()
    c[3] = [1.0, 0.5, 0.25]  # light from −X (Y_1^1 ∝ −x): make the rotation visible
    env.set_coeffs(c)
    _baked_sphere(scene)
    bpy.ops.prt.assign_shading()
    scene.prt.env_rotation = (0, 0, 0)
    scene.prt.keyframe_insert("env_rotation", index=2, frame=1)
    scene.prt.env_rotation = (0, 0, math.pi)
    scene.prt.keyframe_insert("env_rotation", index=2, frame=11)
    for fc in scene.animation_data.action.fcurves if hasattr(scene.animation_data.action, "fcurves") else []:
        for kp in fc.keyframe_points:
            kp.interpolation = "LINEAR"
    scene.frame_set(11)
    np.testing.assert_allclose(_light(mods)[3], -c[3], atol=1e-5)
    scene.frame_set(1)
    np.testing.assert_allclose(_light(mods)[3], c[3], atol=1e-5)


def test_sync_world_rotates_the_background_with_the_light(scene, mods, bundled_hdri):
    world, env = image_world(scene, bundled_hdri("sunrise"))
    bpy.ops.prt.project_world()
    scene.prt.sync_world = True
    scene.prt.env_rotation = (0.0, 0.0, 0.9)
    # the World now has a Mapping node; re-projecting it gives the rotated light
    reprojected = mods.world.world_light(scene, 2).coeffs
    np.testing.assert_allclose(reprojected, mods.light.current_light(scene), atol=1e-5 * np.abs(reprojected).max())


@pytest.mark.slow
def test_rendered_rotated_world_agrees_with_rotated_coefficients(scene, mods, bundled_hdri):
    """Not circular: Cycles renders the mapped World; we rotate the unmapped projection."""
    world, env = image_world(scene, bundled_hdri("sunset"))
    base = mods.world.world_light(scene, 2).coeffs
    nt = world.node_tree
    mapping = nt.nodes.new("ShaderNodeMapping")
    mapping.inputs["Rotation"].default_value = (0.5, -0.3, 2.0)
    coord = nt.nodes.new("ShaderNodeTexCoord")
    nt.links.new(coord.outputs["Generated"], mapping.inputs["Vector"])
    nt.links.new(mapping.outputs["Vector"], env.inputs["Vector"])
    mix = nt.nodes.new("ShaderNodeMixRGB")  # forces the render path
    mix.inputs["Fac"].default_value = 0.0
    nt.links.new(env.outputs["Color"], mix.inputs["Color1"])
    nt.links.new(mix.outputs["Color"], nt.nodes["Background"].inputs["Color"])
    rendered = mods.world.world_light(scene, 2, render_size=128, render_samples=16)
    assert rendered.source == "render"
    M = np.array(mapping.inputs["Rotation"].default_value.to_matrix())
    rotated = mods.rotation.rotate_coeffs(base, M.T)
    assert np.abs(rendered.coeffs - rotated).max() < 0.03 * np.abs(base[0]).max()


def test_assign_and_remove_shading_keep_the_user_material(scene, mods):
    uniform_world(scene)
    sphere = _baked_sphere(scene)
    mat = bpy.data.materials.new("User paint")
    mat.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (0.2, 0.3, 0.4, 1)
    sphere.data.materials.append(mat)
    before = (len(mat.node_tree.nodes), len(mat.node_tree.links))
    select_only(sphere)
    bpy.ops.prt.assign_shading()
    copy = sphere.material_slots[0].material
    assert copy.name == "User paint PRT" and copy.node_tree.nodes.get("PRT Shading") is not None
    assert tuple(copy.node_tree.nodes["PRT Shading"].inputs["Albedo"].default_value)[:3] == pytest.approx(
        (0.2, 0.3, 0.4))
    assert (len(mat.node_tree.nodes), len(mat.node_tree.links)) == before
    bpy.ops.prt.assign_shading()  # idempotent
    assert sphere.material_slots[0].material == copy
    bpy.ops.prt.remove_shading()
    assert sphere.material_slots[0].material == mat
    assert "User paint PRT" not in bpy.data.materials


def test_object_without_material_gets_a_removable_one(scene):
    uniform_world(scene)
    sphere = _baked_sphere(scene)
    bpy.ops.prt.assign_shading()
    assert len(sphere.material_slots) == 1 and sphere.material_slots[0].material.name.startswith("PRT Display")
    bpy.ops.prt.remove_shading()
    assert len(sphere.data.materials) == 0
    assert not [m for m in bpy.data.materials if m.name.startswith("PRT Display")]


def test_beyond_eevees_budget_renders_read_one_radiance_attribute(scene, mods):
    """A degree-4 RGB bake needs 19 attributes (Eevee takes 14): it was rendered at degree 3 with a
    warning; now its material reads one attribute, the radiance the light handler writes, equal
    to the CPU sum under the current light and rewritten when the light turns."""
    uniform_world(scene)
    scene.prt.degree = 4
    bpy.ops.prt.project_world()
    plane = add_mesh("grid", x_subdivisions=2, y_subdivisions=2)
    select_only(plane)
    bpy.ops.prt.bake(mode="INTERREFLECTED", degree=4, samples=8)  # 75 floats = 19 attributes
    assert bpy.ops.prt.assign_shading() == {"FINISHED"}
    group = next(n.node_tree for n in plane.material_slots[0].material.node_tree.nodes if n.type == "GROUP")
    assert group.name == "PRT Radiance RGB"
    attrs = [n for n in group.nodes if n.bl_idname == "ShaderNodeAttribute" and n.attribute_type == "GEOMETRY"]
    assert [a.attribute_name for a in attrs] == ["_prt_radiance"]

    def written():
        buf = np.empty(len(plane.data.vertices) * 4, np.float32)
        plane.data.attributes["_prt_radiance"].data.foreach_get("color", buf)
        return buf.reshape(-1, 4)[:, :3]
    for turn in (0.0, 1.3):
        scene.prt.env_rotation = (0.4, 0.0, turn)
        want = mods.shading.shade(mods.ops.read_transport(plane)[0], mods.light.current_light(scene, 25))
        np.testing.assert_allclose(written(), want, rtol=1e-5, atol=1e-6)
    bpy.ops.prt.bake(mode="INTERREFLECTED", degree=2, samples=8)  # back within the layout groups
    assert "_prt_radiance" not in plane.data.attributes  # nothing of the earlier bake left behind
    group = next(n.node_tree for n in plane.material_slots[0].material.node_tree.nodes if n.type == "GROUP")
    assert group.name == "PRT Shading L2 RGB"


def test_rotation_gizmo_is_bound_to_the_environment_rotation(scene, addon):
    gizmo = bpy.types.GizmoGroup.bl_rna_get_subclass_py("PRT_GGT_environment_rotation")
    assert gizmo is addon.sub("shaders.gizmo").PRT_GGT_environment_rotation  # registered
    scene.prt.display = False
    assert not gizmo.poll(bpy.context)
    scene.prt.display = True
    scene.prt.show_gizmo = True
    assert gizmo.poll(bpy.context)
    scene.prt.show_gizmo = False
    assert not gizmo.poll(bpy.context)
    scene.prt.display = False


def _shaded_spheres(scene, n):
    spheres = []
    for i in range(n):
        sphere = add_mesh("ico_sphere", subdivisions=1, location=(3.0 * i, 0.0, 0.0))
        mat = bpy.data.materials.new(f"Paint {i}")  # one material per object: the costly case
        sphere.data.materials.append(mat)
        spheres.append(sphere)
    select_only(*spheres)
    bpy.ops.prt.bake(mode="UNSHADOWED", degree=2)
    assert bpy.ops.prt.assign_shading() == {"FINISHED"}
    return spheres


def _group_sockets(mods) -> dict:
    def value(socket):
        v = socket.default_value
        return tuple(v) if hasattr(v, "__len__") else v
    return {g.name: [(node.name, value(i)) for node in g.nodes for i in node.inputs if hasattr(i, "default_value")]
            for g in mods.nodes.prt_groups()}


@pytest.mark.parametrize("n", [1, 12])
def test_a_light_change_writes_each_value_once_whatever_the_object_count(scene, mods, n):
    """Issue 24: the light lives in the scene, not in the groups' sockets (a socket write
    re-tagged every material using the group). A rotation writes each of the 81 coefficients
    that changed and nothing else; the same light again writes nothing."""
    uniform_world(scene)
    bpy.ops.prt.project_world()
    env = scene.prt.environments[0]
    c = env.get_coeffs()
    c[1:4] = [[0.3, 0.2, 0.1], [0.5, 0.4, 0.3], [0.9, 0.6, 0.2]]  # a directional part to rotate
    env.set_coeffs(c)
    _shaded_spheres(scene, n)
    assert len({slot.material.name for o in scene.objects for slot in o.material_slots}) == n
    before = _group_sockets(mods)
    scene.prt["env_rotation"] = (0.0, 0.0, 0.7)  # set without the update: apply by hand, count
    written = mods.light.apply_light(scene)
    assert written == 2  # about Z only the y and x coefficients (k = 1, 3) turn; z, the constant, zeros stay
    assert mods.light.apply_light(scene) == 0  # nothing changed: nothing written, nothing tagged
    assert _group_sockets(mods) == before  # no group (and so no material) was touched
    np.testing.assert_allclose(_light(mods), mods.light.current_light(scene, 9), atol=1e-6)


def test_groups_of_older_files_are_rebuilt_in_place_and_read_the_scene(scene, mods):
    """A file saved before the light moved to the scene has groups with Combine XYZ light nodes
    that nothing updates any more: on load they are rebuilt in place (materials keep them)."""
    uniform_world(scene)
    bpy.ops.prt.project_world()
    sphere = _shaded_spheres(scene, 1)[0]
    group = _group(mods)
    del group["prt_group_version"]  # as saved by version 1
    stale = group.nodes.new("ShaderNodeCombineXYZ")
    stale.name = "old light"
    mods.light.refresh_stored_light()
    assert group.get("prt_group_version") == mods.nodes.GROUP_VERSION
    assert group.nodes.get("old light") is None
    users = [n for n in sphere.material_slots[0].material.node_tree.nodes if n.bl_idname == "ShaderNodeGroup"]
    assert users and users[0].node_tree == group and users[0].outputs["Color"].is_linked
    reads = {n.attribute_name for n in group.nodes if n.bl_idname == "ShaderNodeAttribute"
             and n.attribute_type == "VIEW_LAYER"}
    assert reads == {mods.nodes.light_property(k) for k in range(9)} | {mods.nodes.EXPOSURE_PROPERTY}


def test_render_streams_wait_for_the_light_to_settle_where_nothing_shows_them(scene, mods, addon, tmp_path,
                                                                              bundled_hdri):
    """Where no view shows the renders' light (an interactive session in Solid shading, stood in
    for here), a light change leaves a degree-8 bake's radiance attribute as it was and marks the
    scene; a render writes it first (render_pre), so the render shows the current light.
    Background sessions write at once (every other test here), and so does a light change
    while a render job runs (an animation's frame changes)."""
    streams = addon.sub("operators.show.render_streams")
    image_world(scene, bundled_hdri("forest"))
    scene.prt.degree = 8
    bpy.ops.prt.project_world()
    sphere = add_mesh("uv_sphere", segments=16, ring_count=8)
    bpy.ops.object.shade_smooth()  # stored per vertex
    select_only(sphere)
    assert bpy.ops.prt.bake(mode="INTERREFLECTED", degree=8, samples=32) == {"FINISHED"}
    assert bpy.ops.prt.assign_shading() == {"FINISHED"}

    def radiance():
        values = np.empty(len(sphere.data.vertices) * 4, np.float32)
        sphere.data.attributes["_prt_radiance"].data.foreach_get("color", values)
        return values.reshape(-1, 4)[:, :3]
    T, _ = mods.ops.read_transport(sphere)
    before = radiance()
    streams.DEFER_IN_BACKGROUND = True
    try:
        scene.prt.env_rotation = (0.0, 0.0, 1.3)
        assert streams.pending() and np.array_equal(radiance(), before)
        cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
        scene.collection.objects.link(cam)
        scene.camera, cam.location, cam.rotation_euler = cam, (0.0, -4.0, 0.0), (math.pi / 2, 0.0, 0.0)
        scene.render.engine = "BLENDER_EEVEE" if bpy.app.version >= (5, 0, 0) else "BLENDER_EEVEE_NEXT"
        scene.render.resolution_x = scene.render.resolution_y = 16
        scene.render.filepath = str(tmp_path / "settled.png")
        bpy.ops.render.render(write_still=True)
    finally:
        streams.DEFER_IN_BACKGROUND = False
    want = mods.shading.shade(T, mods.light.current_light(scene, 81))
    np.testing.assert_allclose(radiance(), want, rtol=1e-5, atol=1e-6)
    assert np.abs(radiance() - before).max() > 1e-3  # the light did turn
