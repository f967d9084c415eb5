"""Baked objects survive what artists do to them (H54…): join, link, empty, deform, duplicate,
scenes, add-on reloads — each asserting the right number or message and that nothing of the
user's changed."""

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
import addon_utils  # noqa: E402  (importable only after bpy)
from bpy_scenes import add_mesh, blend_state, copper_plane_under_sphere, new_material, select_only, uniform_world  # noqa: E402


@pytest.fixture
def m(addon):
    class M:
        attributes = addon.sub("operators.store.vertex_attributes")
        overlay = addon.sub("operators.show.viewport_draw")
        viewport = addon.sub("shaders.viewport")
        read = addon.sub("operators").read_transport
        panels = addon.sub("panels")
        nodes = addon.sub("shaders.nodes")
        light = addon.sub("operators.show.light_state")
    return M


def bake(*objs, **kw):
    select_only(*objs)
    kw.setdefault("samples", 8)
    assert bpy.ops.prt.bake(**kw) == {"FINISHED"}


def ours(obj):
    return sorted(a.name for a in obj.data.attributes if a.name.startswith("_prt_"))


def test_h54_join_never_mixes_bakes_and_everything_of_ours_stays_removable(scene, m):
    """H54: joining a shadowed mono bake (active) with an interreflected RGB one and an unbaked
    object gives 'joined or edited after the bake' (nothing drawn or read as a bake), Clear removes
    every attribute of ours, and the joined object bakes again; joining into an unbaked active
    object leaves attributes Clear can still remove (they were stuck before)."""
    uniform_world(scene)
    a, b = add_mesh("uv_sphere", location=(0, 0, 1)), add_mesh("cube", location=(3, 0, 1))
    c = add_mesh("cone", location=(-3, 0, 1))
    bake(b, mode="INTERREFLECTED", degree=2)
    bake(a, mode="SHADOWED", degree=2)
    select_only(a, b, c)
    bpy.ops.object.join()
    joined = bpy.context.active_object
    assert "joined or edited" in m.attributes.meta_problem(joined.data)
    with pytest.raises(KeyError, match="joined or edited"):
        m.read(joined)
    select_only(joined)
    assert bpy.ops.prt.clear_bake() == {"FINISHED"}
    assert ours(joined) == [] and "prt_bake" not in joined.data
    bake(joined, mode="SHADOWED")
    assert m.read(joined)[0].shape[0] in (len(joined.data.vertices), len(joined.data.loops))

    d, e = add_mesh("cube", location=(0, 5, 1)), add_mesh("cube", location=(3, 5, 1))
    bake(e, mode="INTERREFLECTED", degree=1)
    select_only(d, e)
    bpy.context.view_layer.objects.active = d  # the unbaked one is active
    bpy.ops.object.join()
    assert "prt_bake" not in d.data and ours(d)
    assert "without a bake" in m.attributes.meta_problem(d.data)
    select_only(d)
    assert bpy.ops.prt.clear_bake() == {"FINISHED"}
    assert ours(d) == []


def test_h55_linked_object_with_a_material_is_refused_cleanly(scene, tmp_path):
    """H55: *Use PRT in Renders* on a linked object with a material: refused with a message (it
    raised an AttributeError and left an orphan copy before); nothing changes."""
    uniform_world(scene)
    plane = add_mesh("grid", size=2)
    plane.name = "Lib plane"
    plane.data.materials.append(new_material("Lib paint"))
    bake(plane, mode="SHADOWED")
    lib = tmp_path / "lib.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(lib))
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    with bpy.data.libraries.load(str(lib), link=True) as (src, dst):
        dst.objects = ["Lib plane"]
    bpy.context.scene.collection.objects.link(dst.objects[0])
    select_only(dst.objects[0])
    before = blend_state()
    with pytest.raises(RuntimeError, match="linked library data"):
        bpy.ops.prt.assign_shading()
    assert blend_state() == before and len(bpy.data.materials) == 1


def _draw(m, scene, objs):
    import gpu

    if bpy.app.version < (5, 2, 0) or not hasattr(gpu, "init"):
        pytest.skip("the gpu module cannot draw in background before Blender 5.2")
    gpu.init()
    off = gpu.types.GPUOffScreen(16, 16, format="RGBA32F")
    with off.bind():
        deps = bpy.context.evaluated_depsgraph_get()
        proj = np.diag([0.2, 0.2, -0.05, 1.0])
        n = m.overlay.draw_objects([o.evaluated_get(deps) for o in objs], scene, proj)
    off.free()
    return n


def test_h56_one_broken_object_never_hides_the_others(scene, m):
    """H56: of N baked objects, one whose evaluated mesh is empty (a Mask modifier on an empty
    vertex group) is reported in the panel and the other N − 1 are still drawn."""
    uniform_world(scene)
    bpy.ops.prt.project_world()
    objs = [add_mesh("uv_sphere", location=(3 * i, 0, 0)) for i in range(4)]
    bake(*objs, mode="UNSHADOWED")
    broken = objs[1]
    broken.vertex_groups.new(name="Nothing")
    mask = broken.modifiers.new("Mask", "MASK")
    mask.vertex_group = "Nothing"
    assert _draw(m, scene, objs) == len(objs) - 1
    assert broken.name in m.viewport.problems()


def test_h57_deformation_follows_the_pose_and_makes_the_bake_stale(scene, m):
    """H57: a keyframed shape key moves the mesh: the viewport batch is rebuilt on frame change
    (it stayed in the first pose before) and the bake reports its geometry changed."""
    uniform_world(scene)
    bpy.ops.prt.project_world()
    cube = add_mesh("cube")
    cube.shape_key_add(name="Basis")
    key = cube.shape_key_add(name="Lift")
    for v in key.data:
        v.co.z += 1.0
    key.value = 0.0
    key.keyframe_insert("value", frame=1)
    key.value = 1.0
    key.keyframe_insert("value", frame=10)
    scene.frame_set(1)
    bake(cube, mode="UNSHADOWED")  # in the rest pose
    assert m.panels.stale(cube, m.attributes.read_meta(cube.data), bpy.context) == []
    _draw(m, scene, [cube])
    first = m.viewport._batches[cube.as_pointer()][0]
    scene.frame_set(10)
    _draw(m, scene, [cube])
    assert m.viewport._batches[cube.as_pointer()][0] != first
    meta = m.attributes.read_meta(cube.data)
    assert "its geometry changed (edit, modifier or deformation)" in m.panels.stale(cube, meta, bpy.context)


def test_h58_viewport_cache_is_keyed_by_identity_not_name(scene, m, tmp_path):
    """H58: a linked 'A' next to a local 'A' are two cache entries (the same name drew the wrong
    geometry before)."""
    uniform_world(scene)
    small = add_mesh("uv_sphere", radius=0.5)
    small.name = "A"
    bake(small, mode="UNSHADOWED")
    lib = tmp_path / "lib.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(lib))
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    scene = bpy.context.scene
    uniform_world(scene)
    bpy.ops.prt.project_world()
    big = add_mesh("cube", size=3)
    big.name = "A"
    bake(big, mode="UNSHADOWED")
    with bpy.data.libraries.load(str(lib), link=True) as (src, dst):
        dst.objects = ["A"]
    scene.collection.objects.link(dst.objects[0])
    m.viewport.clear_cache()
    assert _draw(m, scene, [big, dst.objects[0]]) == 2
    assert {big.as_pointer(), dst.objects[0].as_pointer()} <= set(m.viewport._batches)


def test_h59_baking_never_changes_the_active_or_render_colour_attribute(scene):
    """H59: a mesh with no colour attribute still has none active and none for rendering after a
    bake (``_prt_0`` became both before, so Color Attribute nodes rendered PRT data)."""
    uniform_world(scene)
    plane = add_mesh("grid", size=2)
    bake(plane, mode="SHADOWED")
    assert plane.data.color_attributes.active_color_name == ""
    assert getattr(plane.data.attributes, "default_color_name", "") == ""
    col = plane.data.color_attributes.new("Paint", "BYTE_COLOR", "CORNER")
    plane.data.color_attributes.active_color = col
    plane.data.attributes.default_color_name = "Paint"
    bake(plane, mode="SHADOWED")
    assert plane.data.color_attributes.active_color_name == "Paint"
    assert plane.data.attributes.default_color_name == "Paint"


def test_h60_display_follows_the_settings_of_every_scene(scene, m, addon):
    """H60: with *PRT Display* on, disabling and re-enabling the add-on, or switching to another
    scene whose display is on, leaves a draw handler in place (the toggle read ON with nothing
    drawn before)."""
    scene.prt.display = True
    assert m.overlay.has_handler()
    addon_utils.disable(addon.module_name, default_set=True)
    addon_utils.enable(addon.module_name, default_set=True)
    overlay = addon.sub("operators.show.viewport_draw")
    assert bpy.context.scene.prt.display and overlay.has_handler()
    other = bpy.data.scenes.new("Other")
    other.prt.display = True
    scene.prt.display = False
    assert overlay.has_handler()  # the other scene still shows PRT
    other.prt.display = False
    assert not overlay.has_handler()


def test_h61_property_updates_act_on_the_scene_that_owns_them(scene, m):
    """H61: turning scene 1's environment while scene 2 is active relights with scene 1's light
    (it updated neither before)."""
    uniform_world(scene, (1.0, 0.2, 0.1))
    scene.prt.degree = 1
    bpy.ops.prt.project_world()
    scene.prt.environments[0]["coeffs"] = (np.arange(12, dtype=float) + 1).tolist()  # a directional light
    plane = add_mesh("grid", size=2)
    bake(plane, mode="UNSHADOWED", degree=1)
    select_only(plane)
    bpy.ops.prt.assign_shading()
    other = bpy.data.scenes.new("Other")
    bpy.context.window.scene = other
    scene.prt.env_rotation = (0.0, 0.0, 1.2)
    assert m.nodes.prt_groups()
    np.testing.assert_allclose(m.nodes.read_light_values(scene, 4), m.light.current_light(scene, 4), atol=1e-6)
    assert not np.allclose(m.nodes.read_light_values(other, 4), m.light.current_light(scene, 4))  # its own


def test_h62_clear_while_shading_is_assigned_restores_the_materials(scene, capsys):
    """H62: clearing a bake whose object uses PRT shading puts the original materials back (it
    rendered black with no word before); with Restore Materials off it says so."""
    uniform_world(scene)
    plane = add_mesh("grid", size=2)
    paint = new_material("Paint")
    plane.data.materials.append(paint)
    bake(plane, mode="SHADOWED")
    select_only(plane)
    bpy.ops.prt.assign_shading()
    assert bpy.ops.prt.clear_bake() == {"FINISHED"}
    assert plane.material_slots[0].material == paint
    bake(plane, mode="SHADOWED")
    select_only(plane)
    bpy.ops.prt.assign_shading()
    capsys.readouterr()
    assert bpy.ops.prt.clear_bake(restore_materials=False) == {"FINISHED"}
    assert "now render black" in capsys.readouterr().out


def test_h63_duplicates_get_their_own_bake_and_are_stale_where_they_moved(scene, m):
    """H63: a duplicate carries its own bake id, and an upside-down copy is reported out of date
    (it silently shaded 0.079 where 1.27 was right before)."""
    uniform_world(scene)
    monkey = add_mesh("monkey", location=(0, 0, 1))
    bake(monkey, mode="SHADOWED")
    copy = monkey.copy()
    copy.data = monkey.data.copy()
    scene.collection.objects.link(copy)
    copy.rotation_euler = (3.14159, 0.0, 0.0)
    copy.location = (3, 0, 1)
    bpy.context.view_layer.update()
    ids = {m.attributes.read_meta(o.data).bake_id for o in (monkey, copy)}
    assert len(ids) == 2
    meta = m.attributes.read_meta(copy.data)
    assert "moved, rotated or scaled" in m.panels.stale(copy, meta, bpy.context)
    # the original did not move; the copy beside it is new, and it does shadow it a little (H69)
    assert m.panels.stale(monkey, m.attributes.read_meta(monkey.data), bpy.context) == [
        "an object that may shadow it appeared (Suzanne.001)"]


def test_h67_a_glossy_bake_through_mirroring_save_reopen_reload_and_clear(scene, m, addon, tmp_path):
    """H67: a mirrored glossy Suzanne (scale −1) bakes the matrices of the geometry with the scale
    applied (≤ 1e-5, same rays); shown in renders, it keeps its bake through save and reopen and
    an add-on disable/enable — a turned environment still rewrites its display stream (M·L and
    T·L as the light handler computes them) — and Clear removes every attribute of ours
    (transport, matrices, display stream) and gives its material back."""
    uniform_world(scene)
    monkey = add_mesh("monkey", location=(0.3, -0.2, 1.0))
    bpy.ops.object.shade_smooth()
    paint = new_material("Lacquer")
    paint.node_tree.nodes["Principled BSDF"].inputs["Roughness"].default_value = 0.7
    monkey.data.materials.append(paint)
    add_mesh("grid", size=6)
    monkey.scale = (-1.0, 1.0, 1.0)
    # without the grid's bounced light: its bounce nodes on the mirrored mesh are other rows (other rays)
    bake(monkey, mode="GLOSSY", seed=3, samples=128, glossy_bounces=False)
    mirrored, _ = m.read(monkey)
    bpy.ops.object.transform_apply(location=False, rotation=False, scale=True)
    bake(monkey, mode="GLOSSY", seed=3, samples=128, glossy_bounces=False)
    applied, meta = m.read(monkey)
    np.testing.assert_allclose(mirrored, applied, atol=1e-5)
    bpy.ops.prt.project_world()
    select_only(monkey)
    assert bpy.ops.prt.assign_shading() == {"FINISHED"}
    path = tmp_path / "glossy.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.open_mainfile(filepath=str(path))
    addon_utils.disable(addon.module_name, default_set=True)
    addon_utils.enable(addon.module_name, default_set=True)
    scene, monkey = bpy.context.scene, bpy.data.objects["Suzanne"]
    np.testing.assert_array_equal(m.read(monkey)[0], applied)
    env = scene.prt.environments[0]
    c = env.get_coeffs()
    c[1:4] = [[0.3, 0.2, 0.1], [0.5, 0.4, 0.3], [0.9, 0.6, 0.2]]  # a sky with a direction to turn
    env.set_coeffs(c)
    scene.prt.env_rotation = (0.0, 0.0, 1.2)
    glossy_light = addon.sub("operators.kinds.glossy_streams")
    M, T = glossy_light._cache[(monkey.data.as_pointer(), meta["bake_id"], meta["degree"])]
    want = glossy_light.stream(M, T, m.light.current_light(scene))
    names = [a.name for a in monkey.data.attributes if a.name.startswith("_prt_l")]
    got = np.empty((len(names), len(monkey.data.vertices) * 4), np.float32)
    for i, name in enumerate(sorted(names, key=lambda n: int(n[6:]))):
        monkey.data.attributes[name].data.foreach_get("color", got[i])
    stream = got.reshape(len(names), -1, 4).transpose(1, 0, 2).reshape(len(monkey.data.vertices), -1)
    np.testing.assert_allclose(stream[:, :want.shape[1]], want, rtol=1e-6, atol=1e-7)
    select_only(monkey)
    assert bpy.ops.prt.clear_bake() == {"FINISHED"}
    assert ours(monkey) == [] and monkey.material_slots[0].material.name == "Lacquer"


def test_h68_separated_parts_keep_their_bake_and_applied_transforms_are_not_stale(scene, m):
    """H68: *Separate › By Loose Parts* of a baked mesh: each part still reads its own rows (both
    failed: "joined or edited after the bake (covers 124 vertices, the mesh has 62)") and says it
    is out of date where its geometry changed; *Apply All Transforms* of a baked, moved object is
    not reported out of date (the world-space surface the bake saw is the same)."""
    uniform_world(scene)
    a = add_mesh("cube", size=1.0, location=(0, 0, 0.5))
    b = add_mesh("cube", size=1.0, location=(3, 0, 0.5))
    select_only(a, b)
    bpy.context.view_layer.objects.active = a
    bpy.ops.object.join()
    joined = bpy.context.active_object
    bpy.ops.object.shade_smooth()
    bake(joined, mode="SHADOWED")
    T, _ = m.read(joined)
    bpy.ops.object.mode_set(mode="EDIT")
    bpy.ops.mesh.select_all(action="SELECT")
    bpy.ops.mesh.separate(type="LOOSE")
    bpy.ops.object.mode_set(mode="OBJECT")
    parts = [o for o in bpy.data.objects if o.type == "MESH"]
    assert len(parts) == 2
    for part in parts:
        rows, _ = m.read(part)
        assert rows.shape[0] == len(part.data.vertices) == 8
        assert m.attributes.meta_problem(part.data) is None
        assert "its geometry changed (edit, modifier or deformation)" in m.panels.stale(
            part, m.attributes.read_meta(part.data), bpy.context)
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    uniform_world(bpy.context.scene)
    monkey = add_mesh("monkey", location=(1, 2, 1), rotation=(0.3, 0, 0.5))
    monkey.scale = (1.5, 1.5, 1.5)
    bake(monkey, mode="SHADOWED")
    select_only(monkey)
    bpy.ops.object.transform_apply(location=True, rotation=True, scale=True)
    meta = m.attributes.read_meta(monkey.data)
    assert m.panels.stale(monkey, meta, bpy.context) == []
    monkey.location.z += 0.01  # a real move still is one
    bpy.context.view_layer.update()
    assert "moved, rotated or scaled" in m.panels.stale(monkey, meta, bpy.context)


def test_h69_an_occluder_added_or_switched_back_on_makes_the_bake_stale(scene, m):
    """H69: a cube added over a baked floor, or a render-disabled cube switched back on, is
    reported ("an object that may shadow it appeared (Cube)"; it said nothing); deleting one
    already was."""
    uniform_world(scene)
    floor = add_mesh("grid", x_subdivisions=4, y_subdivisions=4, size=4)
    hidden = add_mesh("cube", size=0.5, location=(1, 0, 1))
    hidden.name = "Off"
    hidden.hide_render = True
    bake(floor, mode="SHADOWED")
    meta = m.attributes.read_meta(floor.data)
    assert m.panels.stale(floor, meta, bpy.context) == []
    add_mesh("cube", size=0.5, location=(0, 0, 1))
    assert m.panels.stale(floor, meta, bpy.context) == ["an object that may shadow it appeared (Cube)"]
    bpy.data.objects.remove(bpy.data.objects["Cube"])
    hidden.hide_render = False
    bpy.context.view_layer.update()
    assert m.panels.stale(floor, meta, bpy.context) == ["an object that may shadow it appeared (Off)"]


def test_h70_restore_says_which_original_material_was_deleted(scene, capfd):
    """H70: a PRT copy whose original material was deleted since: *Restore Materials* leaves that
    slot empty and says so, naming the object and slot (it said nothing); the other slot gets its
    original back."""
    uniform_world(scene)
    grid = add_mesh("grid", x_subdivisions=4, y_subdivisions=4, size=2)
    keep, gone = new_material("Keep"), new_material("Gone")
    grid.data.materials.append(keep)
    grid.data.materials.append(gone)
    bake(grid, mode="SHADOWED")
    assert bpy.ops.prt.assign_shading() == {"FINISHED"}
    bpy.data.materials.remove(gone)
    assert bpy.ops.prt.remove_shading() == {"FINISHED"}
    out = capfd.readouterr().out
    assert "'Grid': slot 2 held 'Gone PRT', whose original material was deleted: the slot is left empty" in out
    assert [s.material.name if s.material else None for s in grid.material_slots] == ["Keep", None]


def test_h71_renaming_an_occluder_or_the_baked_object_keeps_the_bake_up_to_date(scene, m):
    """H71 (found by the generated-scene suite): renaming a floor under a baked prop (or the prop)
    reported "an object that shadows it moved or changed" and "2 objects that may shadow it
    appeared (Floor renamed, …)"; a renamed object is the same object — a moved and renamed one is
    said once, as moved (the generated suite found it also "appeared"). Deleting one still counts."""
    uniform_world(scene)
    floor = add_mesh("grid", x_subdivisions=4, y_subdivisions=4, size=4)
    prop = add_mesh("cube", size=0.5, location=(0, 0, 0.25))
    bake(prop, mode="SHADOWED")
    meta = m.attributes.read_meta(prop.data)
    for obj in (floor, prop):
        obj.name, obj.data.name = obj.name + " renamed", obj.data.name + " renamed"
    assert m.panels.stale(prop, meta, bpy.context) == []
    floor.location.x += 0.5  # moved, then renamed again: one reason, not also "appeared"
    floor.name = "Ground"
    bpy.context.view_layer.update()
    assert m.panels.stale(prop, meta, bpy.context) == ["an object that shadows it moved or changed"]
    bpy.data.objects.remove(floor)
    assert m.panels.stale(prop, meta, bpy.context) == ["an object that shadows it moved or changed"]


def test_h73_a_copy_of_a_caster_stays_new_when_both_are_renamed(scene, m):
    """H73 (found by the generated-scene suite): a floor duplicated in place under a baked prop made
    the prop "out of date: an object that may shadow it appeared (Grid.001)"; renaming both then
    made it up to date — both copies carry the floor's digest and each was taken for the renamed
    floor. One object now stands for each missing caster (the first by name); the other still
    appeared. Renaming the prop too, or only the copy, changes nothing either."""
    uniform_world(scene)
    floor = add_mesh("grid", x_subdivisions=4, y_subdivisions=4, size=4)
    prop = add_mesh("cube", size=0.5, location=(0, 0, 0.25))
    bake(prop, mode="SHADOWED")
    meta = m.attributes.read_meta(prop.data)
    select_only(floor)
    bpy.ops.object.duplicate()
    copy = bpy.context.active_object
    assert m.panels.stale(prop, meta, bpy.context) == ["an object that may shadow it appeared (Grid.001)"]
    for obj in (floor, copy, prop):
        obj.name, obj.data.name = obj.name + " renamed", obj.data.name + " renamed"
    assert m.panels.stale(prop, meta, bpy.context) == ["an object that may shadow it appeared (Grid.001 renamed)"]
    bpy.data.objects.remove(copy)
    assert m.panels.stale(prop, meta, bpy.context) == []


def test_h74_light_images_are_written_for_the_bake_shown_and_made_again_when_deleted(scene, m, addon):
    """H74 (found by the generated-scene suite): a glossy texel bake under a newer vertex bake of the
    same mesh (baked per texel, joined, baked per vertex) made *Use PRT in Renders* fail — "tried to
    change user data outside a guarded change": the light writers made the older texel bake's
    incident image after the change. Now they write only the bake a mesh shows (no image for the
    older one; which is newer was a tie within a second, the texel bake shown: the stamps are now to
    the microsecond); and a shown bake's image the user deleted is made again in a guarded change
    of its own on the next light change (from a property's update, outside any operator)."""
    texel_images = addon.sub("operators.store.texel_images")
    uniform_world(scene)
    bpy.ops.prt.project_world()
    plane = copper_plane_under_sphere()
    assert bpy.ops.prt.add_lightmap_uv() == {"FINISHED"}
    bake(plane, mode="GLOSSY", target="TEXELS", resolution=16)
    bake(plane, mode="SHADOWED")  # newer, per vertex: the one shown
    assert bpy.ops.prt.assign_shading() == {"FINISHED"}
    scene.prt.env_rotation = (0.0, 0.0, 0.4)  # a light change
    assert texel_images.RADIANCE_KEY not in plane.data and not [i for i in bpy.data.images if "PRT Glossy" in i.name]
    assert bpy.ops.prt.remove_shading() == {"FINISHED"}
    bake(plane, mode="GLOSSY", target="TEXELS", resolution=16)  # newer again: shown
    assert bpy.ops.prt.assign_shading() == {"FINISHED"}
    image = plane.data[texel_images.RADIANCE_KEY]
    bpy.data.images.remove(image)
    scene.prt.env_rotation = (0.0, 0.0, 0.8)  # the writer makes it again, guarded
    again = plane.data.get(texel_images.RADIANCE_KEY)
    assert again is not None and again.name in bpy.data.images and max(again.pixels[:]) > 0


def test_h75_a_vertex_bake_joined_with_a_corner_bake_and_separated_says_what_happened(scene, m):
    """H75 (found by the generated-scene suite): a floor baked per vertex joined with a cube baked per
    face corner (flat shading), then separated again, said "bake data damaged: its attribute(s)
    _prt_0 (FLOAT_COLOR, corner), … were changed" — the join makes every PRT attribute per corner
    and the separate keeps them so, even for the part with the floor's own vertices. It now says a
    join did it; Clear removes every attribute of ours from both parts, and they bake again."""
    uniform_world(scene)
    floor = add_mesh("grid", x_subdivisions=4, y_subdivisions=4, size=4)
    cube = add_mesh("cube", size=0.5, location=(0, 0, 0.25))  # flat: baked per face corner
    bake(floor, cube, mode="SHADOWED")
    assert floor.data.attributes["_prt_0"].domain == "POINT" and cube.data.attributes["_prt_0"].domain == "CORNER"
    select_only(floor, cube)
    bpy.context.view_layer.objects.active = floor
    assert bpy.ops.object.join() == {"FINISHED"}
    bpy.ops.object.mode_set(mode="EDIT")
    bpy.ops.mesh.select_all(action="SELECT")
    bpy.ops.mesh.separate(type="LOOSE")
    bpy.ops.object.mode_set(mode="OBJECT")
    parts = [o for o in bpy.data.objects if o.type == "MESH"]
    assert sorted(len(o.data.vertices) for o in parts) == [8, 25]
    for part in parts:
        problem = m.attributes.meta_problem(part.data)
        assert "a join with an object baked per face corner" in problem and "Clear PRT Bake" in problem, problem
        with pytest.raises(KeyError, match="after the bake"):
            m.read(part)
    select_only(*parts)
    assert bpy.ops.prt.clear_bake() == {"FINISHED"}
    assert not any(ours(p) for p in parts) and not any("prt_bake" in p.data for p in parts)
    bake(*parts, mode="SHADOWED")
    assert all(np.all(np.isfinite(m.read(p)[0])) for p in parts)


def test_h76_an_edited_bake_renamed_is_not_shadowed_by_itself(scene, m):
    """H76 (found by the generated-scene suite, seed 31337): a prop edited after its bake said "its
    geometry changed"; renaming it then added "an object that shadows it moved or changed" — the
    record lists every receiver among the casters, the prop too, and under its new name its own
    (edited) entry looked like a caster gone. The record now names the receiver's own entry, so a
    rename changes nothing; an object that takes its old name is another one, and appeared."""
    uniform_world(scene)
    floor = add_mesh("grid", x_subdivisions=4, y_subdivisions=4, size=4)
    prop = add_mesh("cube", size=0.5, location=(0, 0, 0.25))
    bake(floor, prop, mode="SHADOWED")
    meta = m.attributes.read_meta(prop.data)
    prop.data.vertices[0].co.z += 0.05
    prop.data.update()
    edited = ["its geometry changed (edit, modifier or deformation)"]
    assert m.panels.stale(prop, meta, bpy.context) == edited
    prop.name = "Prop renamed"
    assert m.panels.stale(prop, meta, bpy.context) == edited
    newcomer = add_mesh("cube", size=0.3, location=(1.0, 0.0, 0.15))
    newcomer.name = "Cube"  # the prop's name at the bake: another object
    assert m.panels.stale(prop, meta, bpy.context) == edited + ["an object that may shadow it appeared (Cube)"]


def test_h72_faceless_meshes_in_the_selection_are_skipped_not_fatal(scene, capfd, m):
    """H72 (found by the generated-scene suite): a vertex instancer (loose vertices) or a Mesh to
    Points object selected with the floor stopped an interreflected bake with "zero-size array to
    reduction operation maximum which has no identity", a texel bake with "'Instancer' has no UV
    map", and *Add Lightmap UV* with "No mesh object". Each is now skipped with a note; the floor
    bakes and gets its UV map; the instancer's cube still shadows it."""
    uniform_world(scene)
    floor = add_mesh("grid", x_subdivisions=4, y_subdivisions=4, size=4)
    holder = bpy.data.objects.new("Instancer", bpy.data.meshes.new("Instancer"))
    holder.data.from_pydata([(0, 0, 0), (0.5, 0, 0)], [], [])
    holder.location, holder.instance_type = (0, 0, 1), "VERTS"
    scene.collection.objects.link(holder)
    cube = add_mesh("cube", size=0.4)
    cube.parent = holder
    select_only(floor, holder)
    assert bpy.ops.prt.add_lightmap_uv() == {"FINISHED"}
    assert "PRT Lightmap" in floor.data.uv_layers and not holder.data.uv_layers
    for kw in (dict(mode="INTERREFLECTED"), dict(mode="SHADOWED", target="TEXELS", resolution=16)):
        bake(floor, holder, **kw)
        assert "skipped 'Instancer': its mesh has no faces" in capfd.readouterr().out
        assert "prt_bake" in floor.data and "prt_bake" not in holder.data
        if kw["mode"] == "INTERREFLECTED":
            T, _ = m.read(floor)
            # the cubes block ~4% of the sky below them (without them: all equal)
            assert T[:, 0].min() < 0.98 * T[:, 0].max()
    select_only(holder)
    with pytest.raises(RuntimeError, match="nothing to bake among the selected objects: skipped 'Instancer'"):
        bpy.ops.prt.bake(mode="SHADOWED")
