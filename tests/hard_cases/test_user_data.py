"""Nothing the user made is lost: materials and Worlds survive PRT shading, save, reload, rename,
restore — and the add-on being disabled (numbers continue the hard cases)."""

import pytest

bpy = pytest.importorskip("bpy")
import addon_utils  # noqa: E402  (importable only after bpy)
from bpy_scenes import add_mesh, blend_state, image_world, new_material, select_only, uniform_world  # noqa: E402


def _paint(name, rgb):
    mat = new_material(name)
    mat.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (*rgb, 1)
    return mat


def _baked_scene(scene):
    """Three objects as users have them: one material; a material shared by two objects; a
    two-slot object whose second slot is empty."""
    uniform_world(scene)
    red, shared = _paint("Red paint", (0.8, 0.1, 0.1)), _paint("Shared paint", (0.2, 0.6, 0.2))
    a = add_mesh("uv_sphere", location=(0, 0, 1))
    a.data.materials.append(red)
    b = add_mesh("cube", location=(3, 0, 1))
    b.data.materials.append(shared)
    b.data.materials.append(None)
    c = add_mesh("cone", location=(-3, 0, 1))
    c.data.materials.append(shared)
    select_only(a, b, c)
    assert bpy.ops.prt.bake(mode="SHADOWED", samples=8) == {"FINISHED"}
    return a, b, c


def _save_reopen(path):
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.open_mainfile(filepath=str(path))


def test_h41_materials_survive_save_reopen_rename_and_restore(scene, tmp_path):
    """H41: *Use PRT in Renders* → save → reopen → *Restore* gives back the very materials (same
    names, node trees and slots, empty slots included) for one object, a shared material and an
    empty slot — also when an original was renamed while PRT shading was on (it was lost before:
    the copy held its name only, with 0 users)."""
    _baked_scene(scene)
    before = blend_state()
    assert bpy.ops.prt.assign_shading() == {"FINISHED"}
    assert bpy.data.materials["Red paint"].users >= 1  # the copy's reference keeps it alive
    bpy.data.materials["Red paint"].name = "Crimson"
    _save_reopen(tmp_path / "shaded.blend")
    assert "Crimson" in bpy.data.materials and "Shared paint" in bpy.data.materials
    select_only(*[bpy.data.objects[n] for n in ("Sphere", "Cube", "Cone")])
    assert bpy.ops.prt.remove_shading() == {"FINISHED"}
    after = blend_state()
    expected = dict(before)
    expected["materials"] = {("Crimson" if k == "Red paint" else k): v for k, v in before["materials"].items()}
    expected["slots"] = {o: tuple("Crimson" if m == "Red paint" else m for m in s) for o, s in before["slots"].items()}
    expected["meshes"] = {k: (v[0], v[1], tuple("Crimson" if m == "Red paint" else m for m in v[2]))
                          for k, v in before["meshes"].items()}
    assert after == expected


def test_h42_the_demo_sequence_restores_after_reopening(scene, tmp_path):
    """H42: the demo's sequence (bake → Use PRT in Renders → Restore → re-bake → Use PRT in
    Renders, then save) reopens and restores both objects to their own materials (they came
    back as no material before)."""
    uniform_world(scene)
    plane = add_mesh("grid", x_subdivisions=8, y_subdivisions=8, size=5)
    plane.name = "Ground"
    monkey = add_mesh("monkey", location=(0, 0, 0.95))
    for obj, rgb in ((plane, (0.8, 0.8, 0.8)), (monkey, (0.85, 0.45, 0.2))):
        obj.data.materials.append(_paint(f"{obj.name} paint", rgb))
    before = blend_state()
    for mode in ("UNSHADOWED", "SHADOWED"):
        select_only(monkey, plane)
        bpy.ops.prt.remove_shading()
        bpy.ops.prt.bake(mode=mode, samples=8)
        bpy.ops.prt.assign_shading()
    _save_reopen(tmp_path / "demo.blend")
    select_only(bpy.data.objects["Ground"], bpy.data.objects["Suzanne"])
    bpy.ops.prt.remove_shading()
    after = blend_state()
    assert after["slots"] == before["slots"] and after["materials"] == before["materials"]


def _user_mapping(world, env, vector_type, rotation, scale=(1.0, 1.0, 1.0)):
    """A user's own Mapping ← Texture Coordinate › Generated in front of the Environment Texture."""
    nt = world.node_tree
    node, coord = nt.nodes.new("ShaderNodeMapping"), nt.nodes.new("ShaderNodeTexCoord")
    node.vector_type = vector_type
    node.inputs["Rotation"].default_value = rotation
    node.inputs["Scale"].default_value = scale
    nt.links.new(coord.outputs["Generated"], node.inputs["Vector"])
    nt.links.new(node.outputs["Vector"], env.inputs["Vector"])


@pytest.mark.parametrize("mapping", [None, "TEXTURE"])
def test_h43_rotate_world_then_restore_gives_the_world_back(scene, bundled_hdri, mapping):
    """H43: *Rotate World* on a World without a Mapping (PRT adds one) or with the user's own
    rotation Mapping (of type TEXTURE), then switching it off: the World's node tree is identical
    to before — nodes, links and values."""
    world, env = image_world(scene, bundled_hdri("sunrise"))
    if mapping:
        _user_mapping(world, env, mapping, rotation=(0.1, 0.2, 0.3))
    bpy.ops.prt.project_world()
    before = blend_state()["worlds"]
    scene.prt.sync_world = True
    scene.prt.env_rotation = (0.0, 0.0, 0.9)
    assert blend_state()["worlds"] != before  # the background really turned
    scene.prt.sync_world = False
    assert blend_state()["worlds"] == before


def test_h44_rotate_world_never_rewrites_a_mapping_that_is_not_a_rotation(scene, bundled_hdri, addon):
    """H44: a user's Mapping with a mirror scale (−1, 1, 1) and rotation z = 1.0 is left exactly as
    it is (it was reset before), and the reason is shown in the Display panel."""
    world, env = image_world(scene, bundled_hdri("sunrise"))
    _user_mapping(world, env, "POINT", rotation=(0.0, 0.0, 1.0), scale=(-1.0, 1.0, 1.0))
    bpy.ops.prt.project_world()
    before = blend_state()["worlds"]
    scene.prt.sync_world = True
    scene.prt.env_rotation = (0.0, 0.0, 0.9)
    assert blend_state()["worlds"] == before
    assert "is not a pure rotation" in scene.prt["sync_problem"]


def test_h45_file_opened_without_the_addon_still_holds_the_originals(scene, tmp_path, addon):
    """H45: a file saved with PRT shading, opened with the add-on disabled, still contains the
    user's materials (held by the copies' ID references); *Restore Everything* (offered in the
    panel and the preferences) gives every object and World back in one step."""
    _baked_scene(scene)
    bpy.ops.prt.assign_shading()
    scene.prt.sync_world = True  # (a colour World: nothing to turn, nothing changed)
    path = tmp_path / "with_prt.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    addon_utils.disable(addon.module_name, default_set=True)
    try:
        bpy.ops.wm.open_mainfile(filepath=str(path))
        assert {"Red paint", "Shared paint"} <= set(bpy.data.materials.keys())
        assert bpy.data.materials["Red paint"].users >= 1
    finally:
        addon_utils.enable(addon.module_name, default_set=True)
    bpy.ops.wm.open_mainfile(filepath=str(path))
    assert bpy.ops.prt.restore_all() == {"FINISHED"}
    slots = {o.name: [s.material.name if s.material else None for s in o.material_slots] for o in bpy.data.objects}
    assert slots == {"Sphere": ["Red paint"], "Cube": ["Shared paint", None], "Cone": ["Shared paint"]}
    assert not any(m.name.endswith(" PRT") or m.name.startswith("PRT Display") for m in bpy.data.materials)


def test_h46_every_operator_that_changes_user_data_is_undoable(addon):
    """H46: every PRT operator that changes the user's data registers an undo step (``'UNDO'``);
    the ones that do not change it (prediction, GAMES202 and texel exports, cancelling a running bake, which
    only asks the bake to stop, saving a bake preset, which writes a preset file) need none.
    (Undo itself cannot be driven headless here: ``ed.undo`` has no undo stack in background.)"""
    read_only = {"PRT_OT_predict", "PRT_OT_export_games202", "PRT_OT_export_texels", "PRT_OT_cancel_bake",
                 "PRT_OT_bake_preset_add"}
    ops = [c for name in dir(bpy.types) if name.startswith("PRT_OT_") for c in [getattr(bpy.types, name)]]
    assert len(ops) >= 11  # bake, predict, clear, assign, restore ×2, project ×2, interop ×3
    for cls in ops:
        flags = set(getattr(cls, "bl_options", ()))
        if cls.__name__ not in read_only:
            assert "UNDO" in flags, cls.__name__
