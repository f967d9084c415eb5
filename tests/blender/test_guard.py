"""Every operator that changes user data goes through one guarded path (``operators.guard``).

For each one, on a scene where it succeeds, a failure is injected once all of its writes are
done (``guard.fail_after_write``): the operator reports it and the file is exactly as before —
every datablock, attribute, property, material slot, image pixel, modifier, selection (:func:`file_state`).
Then the same call without the failure changes the file (the check is not vacuous), and leaves no
copy of the journal behind.
"""

import bpy
import pytest
from bpy_scenes import add_mesh, file_state, select_only, uniform_world


@pytest.fixture
def guard(addon):
    module = addon.sub("operators.guard")
    yield module
    module.fail_after_write = False


def _baked_plane(scene, name="Grid", location=(0.0, 0.0, 0.0)):
    plane = add_mesh("grid", x_subdivisions=6, y_subdivisions=6, size=2, location=location)
    plane.name = name
    plane.data.materials.append(bpy.data.materials.new(f"{name} material"))
    plane["user_note"] = "keep me"
    return plane


@pytest.fixture
def lit_scene(scene):
    uniform_world(scene)
    bpy.ops.prt.project_world()
    return scene


def _shaded(lit_scene, texels=False):
    """Two baked, PRT-shaded planes (one per texel when asked), both selected."""
    a, b = _baked_plane(lit_scene, "A"), _baked_plane(lit_scene, "B", (3.0, 0.0, 0.0))
    select_only(a, b)
    bpy.ops.prt.bake(mode="SHADOWED", samples=16)
    if texels:
        bpy.ops.prt.add_lightmap_uv()
        bpy.ops.prt.bake(mode="SHADOWED", samples=16, target="TEXELS", resolution=32)
    bpy.ops.prt.assign_shading()
    return a, b


def _rebake(scene):
    bpy.ops.prt.bake(mode="SHADOWED", samples=32, seed=3)


def _rebake_texels(scene):
    bpy.ops.prt.bake(mode="SHADOWED", samples=32, target="TEXELS", resolution=48, seed=3)


def _bake_with_fixes(scene):
    """A linked duplicate with a Subdivision modifier: both one-click fixes, then the bake."""
    a = bpy.data.objects["A"]
    a.modifiers.new("Subdivision", "SUBSURF").levels = 1
    twin = a.copy()
    scene.collection.objects.link(twin)
    select_only(a)
    return lambda scene: bpy.ops.prt.bake(mode="SHADOWED", samples=16, single_user=True, apply_modifiers=True)


def _glossy(scene):
    bpy.ops.prt.bake(mode="GLOSSY", samples=32)


def _restored(scene):
    bpy.ops.prt.remove_shading()


CASES = {  # name: (texel bakes too, set-up after the shaded bakes, the call)
    "bake over a shaded bake": (False, None, _rebake),
    "texel bake over a texel bake": (True, None, _rebake_texels),
    "glossy bake": (False, None, _glossy),
    "clear": (True, None, lambda scene: bpy.ops.prt.clear_bake()),
    "use in renders": (False, _restored, lambda scene: bpy.ops.prt.assign_shading()),
    "restore materials": (False, None, lambda scene: bpy.ops.prt.remove_shading()),
    "add lightmap uv": (False, None, lambda scene: bpy.ops.prt.add_lightmap_uv()),
    "copy log": (False, None, lambda scene: bpy.ops.prt.copy_bake_log()),
}


@pytest.mark.parametrize("name", list(CASES))
def test_an_operator_that_fails_after_its_writes_leaves_the_file_as_it_was(lit_scene, guard, name):
    texels, setup, run = CASES[name]
    _shaded(lit_scene, texels)
    if setup is not None:
        setup(lit_scene)
    _assert_guarded(lit_scene, guard, run)


def test_the_one_click_fixes_are_put_back_with_the_bake(lit_scene, guard):
    _shaded(lit_scene)
    _assert_guarded(lit_scene, guard, _bake_with_fixes(lit_scene))


def test_restore_everything_and_rotate_world_are_guarded(lit_scene, guard, bundled_hdri):
    from bpy_scenes import image_world

    image_world(lit_scene, bundled_hdri("forest"))
    bpy.ops.prt.project_world()
    _shaded(lit_scene)
    lit_scene.prt.sync_world = True
    lit_scene.prt.env_rotation = (0.0, 0.0, 0.7)
    _assert_guarded(lit_scene, guard, lambda scene: bpy.ops.prt.restore_all())
    bpy.ops.prt.restore_all()
    before = file_state()
    guard.fail_after_write = True
    lit_scene.prt.sync_world = True  # an update callback: the failure is printed, the World put back
    guard.fail_after_write = False
    assert file_state()["worlds"] == before["worlds"]
    lit_scene.prt.sync_world = False
    lit_scene.prt.sync_world = True
    assert file_state()["worlds"] != before["worlds"]  # the same toggle does turn the World


def _assert_guarded(scene, guard, run):
    before = file_state()
    guard.fail_after_write = True
    with pytest.raises(RuntimeError, match="injected failure"):
        run(scene)
    guard.fail_after_write = False
    after = file_state()
    assert after == before, _difference(before, after)
    run(scene)
    changed = file_state()
    assert changed != before
    assert not [i.name for c in guard.CREATED for i in getattr(bpy.data, c) if i.name.startswith(".prt ")]


def _difference(before, after) -> str:
    return "; ".join(f"{k}: {before[k]!r:.300} → {after[k]!r:.300}" for k in before if before[k] != after[k])


def test_a_write_outside_a_guarded_change_is_refused(lit_scene, addon):
    """There is no other path: a write helper called with no change running raises."""
    plane = _baked_plane(lit_scene)
    with pytest.raises(RuntimeError, match="outside a guarded change"):
        addon.sub("operators.lightmap_uv").add_lightmap_uv(plane)
    assert "PRT Lightmap" not in plane.data.uv_layers
