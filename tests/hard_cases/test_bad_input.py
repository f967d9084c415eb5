"""Bad input through the operators and the batch script: one clear message, and nothing lost.

Each case asserts the message *and* that attributes, materials, slots and Worlds are identical
before and after (``blend_state``).
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

bpy = pytest.importorskip("bpy")
import numpy as np  # noqa: E402
from bpy_scenes import add_mesh, blend_state, select_only, uniform_world  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


def refused(op, match, **kwargs):
    """Run ``op`` expecting a refusal whose message matches; assert the .blend state is unchanged."""
    before = blend_state()
    with pytest.raises(RuntimeError, match=match):
        op(**kwargs)
    assert blend_state() == before


@pytest.fixture
def baked_world_scene(scene):
    uniform_world(scene)
    plane = add_mesh("grid", x_subdivisions=4, y_subdivisions=4, size=2)
    mat = bpy.data.materials.new("User material")
    plane.data.materials.append(mat)
    select_only(plane)
    return scene, plane


def test_b01_no_world(scene):
    """B01: projecting with no World is refused (poll says why)."""
    scene.world = None
    refused(bpy.ops.prt.project_world, "poll|no World")


def test_b02_world_without_output_node(scene):
    """B02: a World whose node tree has no output node: 'has no World Output node'."""
    world = uniform_world(scene)
    for n in list(world.node_tree.nodes):
        world.node_tree.nodes.remove(n)
    refused(bpy.ops.prt.project_world, "no World Output node")


def test_b03_missing_image(scene, tmp_path):
    """B03: an Environment Texture whose file is missing: 'cannot be loaded' with the path."""
    world = uniform_world(scene)
    env = world.node_tree.nodes.new("ShaderNodeTexEnvironment")
    env.image = bpy.data.images.new("missing", 4, 4)
    env.image.source = "FILE"
    env.image.filepath = str(tmp_path / "nowhere.exr")
    world.node_tree.links.new(env.outputs[0], world.node_tree.nodes["Background"].inputs["Color"])
    refused(bpy.ops.prt.project_world, "cannot be loaded")


def test_b04_unreadable_image(scene, tmp_path):
    """B04: an Environment Texture whose file is garbage: refused, nothing stored."""
    bad = tmp_path / "garbage.exr"
    bad.write_bytes(b"\x00not an exr" * 100)
    world = uniform_world(scene)
    env = world.node_tree.nodes.new("ShaderNodeTexEnvironment")
    env.image = bpy.data.images.load(str(bad))
    world.node_tree.links.new(env.outputs[0], world.node_tree.nodes["Background"].inputs["Color"])
    refused(bpy.ops.prt.project_world, "cannot be loaded")


def test_b05_nothing_selected(baked_world_scene):
    """B05: nothing selected: the bake refuses (poll: 'Select at least one mesh object')."""
    select_only()
    refused(bpy.ops.prt.bake, "poll")


def test_b06_curve_and_text_are_skipped_with_a_message(baked_world_scene, capsys):
    """B06: a text object selected with a mesh: the text is skipped with a warning, the mesh baked;
    the text alone is refused."""
    scene, plane = baked_world_scene
    bpy.ops.object.text_add(location=(0, 0, 3))
    text = bpy.context.active_object
    select_only(text, plane)
    assert bpy.ops.prt.bake(mode="SHADOWED", samples=16) == {"FINISHED"}
    assert "skipped 'Text'" in capsys.readouterr().out
    assert "prt_bake" in plane.data
    select_only(text)
    refused(bpy.ops.prt.bake, "poll")


def test_b07_edit_mode(baked_world_scene):
    """B07: edit mode: refused, and leaving edit mode shows nothing changed."""
    scene, plane = baked_world_scene
    bpy.ops.object.mode_set(mode="EDIT")
    try:
        with pytest.raises(RuntimeError, match="poll"):
            bpy.ops.prt.bake()
    finally:
        bpy.ops.object.mode_set(mode="OBJECT")
    assert "prt_bake" not in plane.data


def test_b08_linked_library_data(scene, tmp_path):
    """B08: an object linked from another .blend is read-only: 'linked library data'."""
    add_mesh("grid", size=2).name = "Lib plane"
    lib = tmp_path / "library.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(lib))
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    uniform_world(bpy.context.scene)
    with bpy.data.libraries.load(str(lib), link=True) as (src, dst):
        dst.objects = ["Lib plane"]
    obj = dst.objects[0]
    bpy.context.scene.collection.objects.link(obj)
    select_only(obj)
    refused(bpy.ops.prt.bake, "linked library data", mode="SHADOWED", samples=8)


def test_b09_topology_changing_modifier(baked_world_scene):
    """B09: a Subdivision modifier changes the vertex count: refused with the counts."""
    scene, plane = baked_world_scene
    plane.modifiers.new("Subsurf", "SUBSURF")
    refused(bpy.ops.prt.bake, r"vertex count \(25 → \d+\)", mode="SHADOWED", samples=8)


def test_b10_user_attribute_with_our_name(baked_world_scene):
    """B10: a user's attribute named like ours is never overwritten: refused, naming it."""
    scene, plane = baked_world_scene
    a = plane.data.attributes.new("_prt_2", "FLOAT_VECTOR", "POINT")
    a.data.foreach_set("vector", np.arange(len(a.data) * 3, dtype=np.float32))
    refused(bpy.ops.prt.bake, "_prt_2", mode="SHADOWED", samples=8)


def test_b11_cancel_mid_bake_writes_nothing(baked_world_scene, addon):
    """B11: cancelling (closing the bake generator, as ESC does) writes nothing."""
    scene, plane = baked_world_scene
    bake_job = addon.sub("operators.job.bake_job")
    cfg = addon.sub("prt_addon.settings").check(dict(mode="SHADOWED", samples=4096))
    before = blend_state()
    job = addon.sub("operators.job.gather").check_and_gather(bpy.context, [plane], cfg)
    steps = bake_job.job_steps(job, dict(bake_job.core_params(cfg), rays_per_chunk=4096))
    progress = [next(steps) for _ in range(3)]
    assert progress[-1][1] == "rays" and progress[-1][0] < 0.9  # cancelled while tracing, not after it
    steps.close()
    assert blend_state() == before


def test_b12_rebake_at_another_degree_replaces_ours_cleanly(baked_world_scene, addon):
    """B12: re-baking at another degree leaves exactly the new attribute set (none left over)."""
    scene, plane = baked_world_scene
    bpy.ops.prt.bake(mode="INTERREFLECTED", degree=3, samples=8)  # 48 floats: 12 attributes
    bpy.ops.prt.bake(mode="SHADOWED", degree=1, samples=8)  # 4 floats: 1 attribute
    ours = sorted(a.name for a in plane.data.attributes if a.name.startswith("_prt_"))
    assert ours == ["_prt_0"]
    T, meta = addon.sub("operators").read_transport(plane)
    assert T.shape == (25, 4) and meta["degree"] == 1 and not meta["rgb"]


def test_b13_corrupt_cubemap_folder(scene, tmp_path):
    """B13: a cubemap folder with a missing face, then a corrupt face: each refused, naming it."""
    folder = tmp_path / "cube"
    folder.mkdir()
    for name in ("posx", "negx", "posy", "negy", "posz"):
        (folder / f"{name}.hdr").write_bytes(b"garbage")
    refused(bpy.ops.prt.project_cubemap, "missing face.*negz", directory=str(folder))
    (folder / "negz.hdr").write_bytes(b"garbage")
    refused(bpy.ops.prt.project_cubemap, "cannot read image", directory=str(folder))


def test_b14_batch_conflicting_attribute_exits_nonzero_and_keeps_the_file(scene, tmp_path):
    """B14: the batch script on a file with a conflicting attribute: exit 1, one line, file unchanged."""
    uniform_world(scene)
    plane = add_mesh("grid", size=2)
    plane.data.attributes.new("_prt_0", "FLOAT", "POINT")
    path = tmp_path / "conflict.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    before = path.read_bytes()
    env = {k: v for k, v in os.environ.items() if k != "BLENDER_USER_RESOURCES"}
    run = subprocess.run([sys.executable, str(ROOT / "operators" / "batch.py"), str(path), "--samples", "8"],
                         capture_output=True, text=True, env=env, timeout=300)
    assert run.returncode == 1
    assert run.stderr.strip().splitlines()[-1].startswith("prt-bake: error:") and "_prt_0" in run.stderr
    assert path.read_bytes() == before


def test_b15_albedo_above_one_in_the_material_is_clamped_with_a_warning(baked_world_scene, capsys, addon):
    """B15: a base colour above 1 is clamped for the bake (warned); the material itself is untouched."""
    scene, plane = baked_world_scene
    mat = plane.material_slots[0].material
    mat.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (1.5, 0.5, 0.5, 1)
    materials_before = blend_state()["materials"]
    bpy.ops.prt.bake(mode="INTERREFLECTED", samples=8)
    assert "clamped" in capsys.readouterr().out
    assert blend_state()["materials"] == materials_before
    T, _ = addon.sub("operators").read_transport(plane)
    assert T[..., 0].max() <= T[..., 1].max() * 2 + 1e-6  # red clamped to 1 = 2× green's 0.5


def test_b16_linked_duplicate_refused_naming_every_user_then_made_single_user(scene, addon):
    """B16: two objects share one mesh, one selected: refused, naming both users (nothing written);
    the one-click way forward (Make Single User) bakes the selected one only and the other keeps
    its mesh untouched."""
    uniform_world(scene)
    a = add_mesh("uv_sphere", location=(0, 0, 1))
    b = bpy.data.objects.new("Copy", a.data)
    scene.collection.objects.link(b)
    b.location = (3, 0, 1)
    select_only(a)
    refused(bpy.ops.prt.bake, r"mesh 'Sphere' is shared by 'Sphere', 'Copy'.*Make Single User", samples=8)
    shared = a.data
    assert bpy.ops.prt.bake(samples=8, single_user=True) == {"FINISHED"}
    assert a.data is not shared and b.data is shared
    assert "prt_bake" in a.data and "prt_bake" not in b.data
    assert not any(n.startswith("_prt_") for n in b.data.attributes.keys())


def test_b17_subdivision_refused_naming_it_then_applied(baked_world_scene, addon):
    """B17: a Subdivision modifier: refused naming it and the way forward; Apply Modifiers applies
    it (the mesh gets the subdivided vertices, the modifier is gone) and bakes that surface."""
    scene, plane = baked_world_scene
    plane.modifiers.new("Smooth it", "SUBSURF")
    refused(bpy.ops.prt.bake, r"modifier 'Smooth it' \(Subsurf\).*Apply Modifiers", samples=8)
    assert bpy.ops.prt.bake(samples=8, apply_modifiers=True) == {"FINISHED"}
    assert len(plane.modifiers) == 0 and len(plane.data.vertices) == 81
    T, _ = addon.sub("operators").read_transport(plane)
    assert T.shape[0] == 81
    assert plane.material_slots[0].material.name == "User material"  # the materials came along


def _own_temp_folder(tmp_path):
    """The batch run's environment with a temporary folder of its own (parallel test workers run
    other batches at the same time), and that folder."""
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "BLENDER_USER_RESOURCES"}
    return dict(env, TMPDIR=str(tmp)), tmp


@pytest.mark.parametrize("args, message", [
    (["--degree", "99"], "degree must be between 0 and 8, got 99"),
    (["--bounces", "-3"], "bounces must be between 0 and 64, got -3"),
    (["--tolerance", "0"], "tolerance must be between 1e-06 and 0.5, got 0"),
    (["--tolerance", "-1"], "tolerance must be between 1e-06 and 0.5, got -1"),
    (["--target-error", "0"], "target-error must be between 0.0001 and 0.5, got 0"),
    (["--samples", "0"], "samples must be between 1 and 1048576, got 0"),
    (["--frobnicate"], "unrecognized arguments: --frobnicate"),
    (["--output", "/nonexistent-folder/out.blend"], "the folder '/nonexistent-folder' does not exist"),
    (["--output", "/tmp"], "--output '/tmp' is a folder"),
    (["--shard", "0/99999999999", "--output", "/tmp/p.npz"], "at most 65,536 shards"),
])
def test_b18_batch_checks_every_setting_before_any_work(scene, tmp_path, args, message):
    """B18: the batch script refuses out-of-range settings, unknown options, an output folder
    that does not exist, an output that is a folder and a shard count past 65,536 (a MemoryError
    before) with one line and exit 1, before opening the file — and leaves no temporary folder
    behind."""
    path = tmp_path / "scene.blend"
    path.write_bytes(b"not opened: the settings are checked first")
    env, tmp = _own_temp_folder(tmp_path)
    run = subprocess.run([sys.executable, str(ROOT / "operators" / "batch.py"), str(path), *args],
                         capture_output=True, text=True, env=env, timeout=300)
    assert run.returncode == 1
    lines = run.stderr.strip().splitlines()
    assert lines == [lines[-1]] and lines[-1].startswith("prt-bake: error:"), run.stderr
    assert message in lines[-1]
    assert not [p.name for p in tmp.iterdir() if p.name.startswith("prt_batch_")]


def test_b19_duplicate_object_names_and_no_temporary_folders(scene, tmp_path, addon):
    """B19: --objects Ground,Ground bakes Ground once (it does not share a mesh with itself); a
    successful run leaves no temporary folder behind (Blender's own blender_* was left by every run)."""
    uniform_world(scene)
    add_mesh("grid", size=2).name = "Ground"
    path = tmp_path / "dup.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    env, tmp = _own_temp_folder(tmp_path)
    run = subprocess.run([sys.executable, str(ROOT / "operators" / "batch.py"), str(path), "--objects",
                          "Ground,Ground", "--samples", "8"], capture_output=True, text=True, env=env, timeout=300)
    assert run.returncode == 0, run.stderr
    assert "1 object(s) (Ground)" in run.stderr
    assert not list(tmp.iterdir())  # neither prt_batch_* nor Blender's own blender_* (os._exit skipped it)


def test_b20_use_in_renders_refuses_linked_data(scene, tmp_path):
    """B20: *Use PRT in Renders* on an object linked from a library is refused with a message (no
    local material is appended to the linked mesh, no orphan copy is left)."""
    uniform_world(scene)
    plane = add_mesh("grid", size=2)
    plane.name = "Lib plane"
    select_only(plane)
    bpy.ops.prt.bake(mode="SHADOWED", samples=8)
    lib = tmp_path / "library.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(lib))
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    with bpy.data.libraries.load(str(lib), link=True) as (src, dst):
        dst.objects = ["Lib plane"]
    obj = dst.objects[0]
    bpy.context.scene.collection.objects.link(obj)
    select_only(obj)
    refused(bpy.ops.prt.assign_shading, "linked library data")
    assert len(bpy.data.materials) == 0


def test_b21_receiver_edited_during_a_modal_bake_writes_nothing(baked_world_scene, addon):
    """B21: a receiver edited while the bake runs (its vertex count changes between steps, as the
    live UI allows): the finish writes nothing and says which object changed."""
    scene, plane = baked_world_scene
    bake, bake_job = addon.sub("operators.bake"), addon.sub("operators.job.bake_job")
    cfg = addon.sub("prt_addon.settings").check(dict(mode="SHADOWED", samples=64))
    job, params, _ = bake.prepare(bpy.context, [plane], cfg)
    steps = bake_job.job_steps(job, params)
    next(steps)
    plane.data.vertices.add(1)  # the user edits the mesh mid-bake
    plane.data.update()
    before = blend_state()
    result = bake_job.transport.drain(steps)
    with pytest.raises(ValueError, match="'Grid' changed during the bake; nothing was written"):
        addon.sub("operators.guard").change(lambda: bake.finish(bpy.context, job, params, result))
    assert blend_state() == before


def test_b22_a_first_bake_shows_itself_or_says_what_is_missing(baked_world_scene, capsys):
    """B22: a first bake with no environment projects the World at the bake's degree and turns
    PRT Display on (it left the display off and said to project the World; nothing visible
    changed); a later bake turns a display the user turned off on again (a bake is made to be seen)."""
    scene, plane = baked_world_scene
    bpy.ops.prt.bake(mode="SHADOWED", samples=8)
    out = capsys.readouterr().out
    assert "projected at degree 2 to light it; PRT Display turned on" in out and scene.prt.display
    assert len(scene.prt.environments) == 1
    scene.prt.display = False
    bpy.ops.prt.bake(mode="SHADOWED", samples=8)
    assert "PRT Display turned on" in capsys.readouterr().out and scene.prt.display


def test_b23_bake_active_only_keeps_the_other_selected_as_shadow_casters(scene, addon):
    """B23: *Bake Active Only* (Cycles' Selected to Active habit) bakes the active object; the
    other selected object is not baked but still shadows it; with no active mesh it says what to do."""
    uniform_world(scene)
    plane = add_mesh("grid", x_subdivisions=6, y_subdivisions=6, size=4)
    cube = add_mesh("cube", location=(0, 0, 1.5))
    select_only(plane, cube)  # the plane is active
    assert bpy.ops.prt.bake(mode="SHADOWED", samples=32, active_only=True, occluders="SELECTED") == {"FINISHED"}
    assert "prt_bake" in plane.data and "prt_bake" not in cube.data
    T, _ = addon.sub("operators").read_transport(plane)
    assert (T[:, 0] * 2 * np.sqrt(np.pi)).min() < 0.9  # the cube's shadow
    bpy.context.view_layer.objects.active = None
    refused(bpy.ops.prt.bake, "needs an active mesh object", mode="SHADOWED", samples=8, active_only=True)


# ------------------------------------------------------------------- stored data is untrusted
def _baked(scene, mode="SHADOWED", name="Grid", location=(0.0, 0.0, 0.0)):
    plane = add_mesh("grid", x_subdivisions=4, y_subdivisions=4, size=2, location=location)
    plane.name = name
    plane.data.attributes.new("user_weight", "FLOAT", "POINT")
    select_only(plane)
    bpy.ops.prt.bake(mode=mode, samples=8)
    return plane


def _damage(mesh, **changes):
    data = mesh["prt_bake"].to_dict()
    data.update(changes)
    mesh["prt_bake"] = data


DAMAGE = {  # what a user's edit or a damaged file can leave in the metadata, and the message
    "not a record": ("{not json", "metadata is 'str' data, not a record"),
    "a number": (42, "metadata is 'int' data, not a record"),
    "attribute list of numbers": (dict(attributes=[1, 2, 3]), "attributes holds an item that is int"),
    "huge degree": (dict(degree=100000), "degree is 100000, outside 0…8"),
    "degree as text": (dict(degree="2"), "degree is str '2', not a whole number"),
    "rows as text": (dict(rows="abc"), "rows is str 'abc', not a whole number"),
}


@pytest.mark.parametrize("case", list(DAMAGE))
def test_b24_a_damaged_bake_is_shown_as_damaged_and_clear_always_removes_it(scene, addon, case):
    """B24: damaged metadata (not a record, a number, wrong field types, a degree of 100000) is
    one message — 'bake data damaged (…): Clear PRT Bake and bake again' — where the panel, the
    viewport, Use PRT in Renders and read_transport look; Clear removes every PRT attribute from
    the ownership marks alone (the user's attribute stays), and the object bakes again."""
    uniform_world(scene)
    plane = _baked(scene)
    damage, message = DAMAGE[case]
    if isinstance(damage, dict):
        _damage(plane.data, **damage)
    else:
        plane.data["prt_bake"] = damage
    problem = addon.sub("operators.show.render_materials").shown_problem(plane)
    assert "bake data damaged" in problem and message in problem and "Clear PRT Bake and bake again" in problem
    with pytest.raises(ValueError, match="bake data damaged"):
        addon.sub("operators").read_transport(plane)
    refused(bpy.ops.prt.assign_shading, "bake data damaged")
    assert bpy.ops.prt.clear_bake() == {"FINISHED"}
    assert "prt_bake" not in plane.data
    assert not [a.name for a in plane.data.attributes if a.name.startswith(("_prt_", ".prt"))]
    assert "user_weight" in plane.data.attributes
    assert bpy.ops.prt.bake(mode="SHADOWED", samples=8) == {"FINISHED"}


@pytest.mark.parametrize("how", ["FLOAT", "FACE", "BYTE_COLOR"])
def test_b25_a_retyped_baked_attribute_is_detected_not_read_wrong(scene, addon, how):
    """B25: a baked attribute turned into a FLOAT, moved to the face domain or converted to
    BYTE_COLOR (which clamps and quantises: read back it gave wrong coefficients, silently) is
    reported as damaged, never read."""
    uniform_world(scene)
    plane = _baked(scene)
    attrs = plane.data.attributes
    attrs.remove(attrs["_prt_1"])
    data_type, domain = {"FLOAT": ("FLOAT", "POINT"), "FACE": ("FLOAT_COLOR", "FACE"),
                         "BYTE_COLOR": ("BYTE_COLOR", "POINT")}[how]
    attrs.new("_prt_1", data_type, domain)
    problem = addon.sub("operators.store.vertex_attributes").meta_problem(plane.data)
    assert problem.startswith("bake data damaged: its attribute(s) _prt_1") and "were changed" in problem
    with pytest.raises(KeyError, match="were changed"):
        addon.sub("operators").read_transport(plane)
    assert bpy.ops.prt.clear_bake() == {"FINISHED"}


def test_b26_one_damaged_object_never_stops_the_others(scene, addon):
    """B26: one mesh with damaged metadata beside good ones: duplicates still get their own bake
    id on a depsgraph update, the other glossy object's display stream still follows the light,
    and the viewport draws the others (the damaged one is listed with its message)."""
    uniform_world(scene)
    bpy.ops.prt.project_world()
    bad = _baked(scene, "GLOSSY", "Bad")
    good = _baked(scene, "GLOSSY", "Good", location=(3.0, 0.0, 0.0))
    select_only(bad, good)
    assert bpy.ops.prt.assign_shading() == {"FINISHED"}
    _damage(bad.data, degree=100000)
    twin = good.data.copy()
    attributes = addon.sub("operators.store.vertex_attributes")
    assert attributes.renew_copied_bake_ids(bpy.data.meshes) == 1
    assert twin["prt_bake"]["bake_id"] != good.data["prt_bake"]["bake_id"]
    light = addon.sub("operators.show.light_state")
    assert addon.sub("operators.kinds.glossy_streams").update(scene, light.current_light(scene)) == 1
    scene.prt.env_rotation = (0.0, 0.0, 1.0)  # the light handler runs over both: no exception
    problem = addon.sub("operators.show.render_materials").shown_problem(bad)
    assert "degree is 100000" in problem


@pytest.mark.parametrize("damage, message", [
    (dict(resolution="32"), "resolution is str '32', not a whole number"),
    (dict(resolution=-4), "resolution is -4, outside 0…∞"),
    (dict(resolution=0), "a texel bake of resolution 0"),
    (dict(resolution=10 ** 6), "a texel bake of resolution 1000000"),
    (dict(uv_map="Gone"), "its UV map 'Gone' is gone"),
])
def test_b27_damaged_texel_metadata_is_refused_where_it_is_used(scene, addon, damage, message):
    """B27: a texel bake's resolution as text, negative, 0 or a million, or its UV map gone: Use
    PRT in Renders refuses with the reason (it divided by zero, or wired a bake that reading
    called broken) and nothing is written; Clear still removes the bake and its image."""
    uniform_world(scene)
    plane = add_mesh("grid", x_subdivisions=4, y_subdivisions=4, size=2)
    select_only(plane)
    assert bpy.ops.prt.bake(mode="SHADOWED", samples=8, target="TEXELS", resolution=16) == {"FINISHED"}
    data = plane.data["prt_texel_bake"].to_dict()
    data.update(damage)
    plane.data["prt_texel_bake"] = data
    refused(bpy.ops.prt.assign_shading, message)
    assert bpy.ops.prt.clear_bake() == {"FINISHED"}
    assert "PRT Grid" not in bpy.data.images and "prt_texel_bake" not in plane.data


# ------------------------------------------------------------- the fixes never destroy work
def _modifier_state(obj) -> list:
    return [(m.name, m.type, m.show_viewport) for m in obj.modifiers]


def test_b28_apply_modifiers_refuses_a_mesh_with_shape_keys_and_offers_texels(scene):
    """B28: *Apply Modifiers* on a mesh with shape keys (Basis and one at 0.5) and a Subdivision:
    refused before any work, as Blender's own Apply refuses — it deleted both keys and froze the
    mix — with the way that loses nothing (a texel bake, which then works and leaves the keys)."""
    uniform_world(scene)
    grid = add_mesh("grid", x_subdivisions=4, y_subdivisions=4, size=2)
    grid.shape_key_add(name="Basis")
    key = grid.shape_key_add(name="Lift")
    key.data[0].co.z = 0.3
    key.value = 0.5
    grid.modifiers.new("Subdivision", "SUBSURF").levels = 1
    select_only(grid)
    refused(bpy.ops.prt.bake, "has shape keys, which applying 'Subdivision' would delete.*Store In: Texels",
            samples=8, apply_modifiers=True)
    assert [k.name for k in grid.data.shape_keys.key_blocks] == ["Basis", "Lift"]
    bpy.ops.prt.add_lightmap_uv()
    assert bpy.ops.prt.bake(samples=8, target="TEXELS", resolution=16) == {"FINISHED"}
    assert [k.name for k in grid.data.shape_keys.key_blocks] == ["Basis", "Lift"] and key.value == 0.5
    assert _modifier_state(grid) == [("Subdivision", "SUBSURF", True)]


def test_b29_apply_modifiers_keeps_disabled_modifiers_the_rig_the_name_and_properties(scene):
    """B29: a Bevel disabled in the viewport before an Array stays (it was deleted unapplied); a
    Mirror → Armature → Subdivision stack keeps its Armature deforming the applied mesh (the stack
    became empty, the pose frozen); the mesh keeps its name, custom properties, UV maps and
    attributes (it became 'Grid.001' without them) — as clicking Apply on each would."""
    uniform_world(scene)
    grid = add_mesh("grid", x_subdivisions=4, y_subdivisions=4, size=2)
    grid.data["user_note"] = "keep me"
    grid.data.attributes.new("user_weight", "FLOAT", "POINT")
    bpy.ops.object.armature_add(location=(0, 0, 0))
    rig = bpy.context.active_object
    bevel = grid.modifiers.new("Bevel", "BEVEL")
    bevel.show_viewport = False
    grid.modifiers.new("Mirror", "MIRROR")
    grid.modifiers.new("Armature", "ARMATURE").object = rig
    grid.modifiers.new("Array", "ARRAY").count = 2
    grid.modifiers.new("Subdivision", "SUBSURF").levels = 1
    grid.modifiers.new("Displace", "DISPLACE")
    name = grid.data.name
    select_only(grid)
    assert bpy.ops.prt.bake(samples=8, apply_modifiers=True) == {"FINISHED"}
    assert _modifier_state(grid) == [("Bevel", "BEVEL", False), ("Armature", "ARMATURE", True),
                                     ("Displace", "DISPLACE", True)]
    assert grid.modifiers["Armature"].object == rig
    assert grid.data.name == name and grid.data["user_note"] == "keep me"
    assert "user_weight" in grid.data.attributes and "UVMap" in grid.data.uv_layers
    assert name + ".001" not in bpy.data.meshes


def test_b30_the_batch_help_prints_every_setting(tmp_path):
    """B30: ``operators/batch.py --help`` prints every setting's option and exits 0 (it crashed
    with "unsupported format character ')'" on the '%' of a setting's description)."""
    run = subprocess.run([sys.executable, str(ROOT / "operators" / "batch.py"), "--help"], capture_output=True,
                         text=True, timeout=120, env=_own_temp_folder(tmp_path)[0])
    assert run.returncode == 0, run.stderr
    assert "--target-error" in run.stdout and "1%" in run.stdout.replace("\n", " ")


def test_b31_an_empty_mesh_or_uvs_that_cover_nothing_are_refused_before_work(scene):
    """B31: a mesh without vertices, and a texel bake through a UV map collapsed to one point, are
    refused with the reason and the way forward before any work (both ended in numpy's "cannot
    reshape array of size 0 into shape (0,newaxis)" after the bake)."""
    uniform_world(scene)
    empty = bpy.data.objects.new("Empty mesh", bpy.data.meshes.new("Empty mesh"))
    scene.collection.objects.link(empty)
    select_only(empty)
    refused(bpy.ops.prt.bake, "'Empty mesh' has no vertices: nothing to bake", samples=8)
    grid = add_mesh("grid", x_subdivisions=4, y_subdivisions=4, size=2)
    for loop_uv in grid.data.uv_layers.active.uv:
        loop_uv.vector = (0.5, 0.5)
    select_only(grid)
    refused(bpy.ops.prt.bake, "UV map 'UVMap' covers no texel.*Add Lightmap UV", samples=8, target="TEXELS",
            resolution=16)


def test_b32_loose_vertices_get_zero_transport_and_are_counted(scene, addon, capfd):
    """B32: ten loose vertices beside a triangle: all ten get zero transport and the report says
    ten (it said one: nine had been baked from the normals Blender derives from their positions)."""
    uniform_world(scene)
    me = bpy.data.meshes.new("Loose")
    me.from_pydata([(0, 0, 0), (1, 0, 0), (0, 1, 0)] + [(2 + i, 2, 0.5) for i in range(10)], [], [(0, 1, 2)])
    obj = bpy.data.objects.new("Loose", me)
    scene.collection.objects.link(obj)
    select_only(obj)
    bpy.ops.prt.bake(samples=8)
    T, _ = addon.sub("operators").read_transport(obj)
    assert np.all(T[3:] == 0) and np.all(T[:3, 0] > 0)
    assert "10 vertex/vertices without faces or a usable normal get zero transport" in capfd.readouterr().out


def test_b33_disabling_the_add_on_during_a_bake_puts_its_fixes_back(scene, addon):
    """B33: disabling the add-on while a modal bake runs (it ended in "'Scene' object has no
    attribute 'prt'"): the bake's change — here its Make Single User fix — is put back and the
    running state cleared. (The modal operator itself cannot run headless; this is its hook.)"""
    uniform_world(scene)
    a = add_mesh("uv_sphere", location=(0, 0, 1))
    b = bpy.data.objects.new("Copy", a.data)
    scene.collection.objects.link(b)
    select_only(a)
    bake, guard = addon.sub("operators.bake"), addon.sub("operators.guard")
    cfg = addon.sub("prt_addon.settings").check(dict(samples=8, single_user=True))
    meshes = sorted(m.name for m in bpy.data.meshes)
    change = guard.Change()
    with change.step():
        bake.prepare(bpy.context, [a], cfg)
    assert bpy.data.objects["Sphere"].data is not bpy.data.objects["Copy"].data  # the fix is made
    bake._RUNNING.update(fraction=0.2, phase="rays", cancel=False, change=change)
    import addon_utils

    addon_utils.disable(addon.module_name, default_set=False)
    try:
        assert bpy.data.objects["Sphere"].data is bpy.data.objects["Copy"].data  # put back
        assert sorted(m.name for m in bpy.data.meshes) == meshes and not bake._RUNNING
    finally:
        addon_utils.enable(addon.module_name, default_set=False)


@pytest.mark.parametrize("shift", [0.5, 1.0])
def test_b34_uvs_outside_the_unit_square_are_refused_before_work(scene, shift):
    """B34: a texel bake through UVs reaching 1.5 (it finished silently, shading the wrong place
    beyond 1: 0.797 where the vertex bake gave 0.424) or on UDIM tile 1002 (a numpy error) is
    refused before any work with the way forward."""
    uniform_world(scene)
    grid = add_mesh("grid", x_subdivisions=4, y_subdivisions=4, size=2)
    for loop_uv in grid.data.uv_layers.active.uv:
        loop_uv.vector = (loop_uv.vector[0] + shift, loop_uv.vector[1])
    select_only(grid)
    refused(bpy.ops.prt.bake, r"reaches outside the 0–1 square .*wrapped UVs or UDIM tiles.*Add Lightmap UV",
            samples=8, target="TEXELS", resolution=16)
