"""Interop through the operators: GAMES202 export/import, cubemap folder as World, glTF attributes."""

import json
from pathlib import Path

import bpy
import numpy as np
import pytest
from bpy_scenes import add_mesh, select_only, uniform_world


@pytest.fixture
def mods(addon):
    class M:
        envmap = addon.sub("prt_addon.envmap")
        games202 = addon.sub("prt_addon.games202")
        shading = addon.sub("prt_addon.shading")
        ops = addon.sub("operators")
        light = addon.sub("operators.show.light_state")
    return M


def _write_faces(envmap, folder, faces):
    folder.mkdir(exist_ok=True)
    for name, img in faces.items():
        envmap.save_image(folder / f"{name}.exr", img)


@pytest.mark.parametrize("smooth", [True, False])
def test_export_games202_then_import_the_light(scene, mods, tmp_path, smooth):
    """The exported transport is ours at every triangle corner: through the vertices of a smooth
    (point-domain) bake, through the face corners of a flat-shaded (corner-domain) one."""
    uniform_world(scene, (0.3, 0.5, 0.9))
    bpy.ops.prt.project_world()
    plane = add_mesh("grid", x_subdivisions=3, y_subdivisions=3, size=2)
    monkey = add_mesh("monkey", location=(0, 0, 1))
    if smooth:
        bpy.ops.object.shade_smooth()
    select_only(plane, monkey)
    bpy.ops.prt.bake(mode="SHADOWED", samples=32)
    select_only(monkey)
    assert bpy.ops.prt.export_games202(directory=str(tmp_path)) == {"FINISHED"}
    T = mods.games202.read_transport(tmp_path / "transport.txt")
    assert T.shape == (3 * len(monkey.data.loop_triangles), 9)
    ours, meta = mods.ops.read_transport(monkey)
    assert meta["domain"] == ("POINT" if smooth else "CORNER")
    index = [tri.vertices[:] if smooth else tri.loops[:] for tri in monkey.data.loop_triangles]
    np.testing.assert_allclose(T, ours[np.array(index).reshape(-1)], atol=1e-6)
    assert bpy.ops.prt.import_games202_light(filepath=str(tmp_path / "light.txt")) == {"FINISHED"}
    imported = scene.prt.environments[scene.prt.active_environment].get_coeffs()
    np.testing.assert_allclose(imported, scene.prt.environments[0].get_coeffs(), atol=1e-7)


def test_import_corrupt_light_reports_the_line(scene, tmp_path):
    (tmp_path / "light.txt").write_text("1 2 3\n1 2\n1 2 3\n1 2 3\n")
    with pytest.raises(RuntimeError, match="line 2"):
        bpy.ops.prt.import_games202_light(filepath=str(tmp_path / "light.txt"))
    assert len(scene.prt.environments) == 0


def test_cubemap_folder_as_world_renders_the_same_light(scene, mods, tmp_path):
    rng = np.random.default_rng(3)
    c = rng.normal(size=(9, 3)) * 0.3
    c[0] += 3
    faces = {f: mods.envmap.reconstruct(c, mods.envmap.cubemap_directions(f, 32).reshape(-1, 3)).reshape(32, 32, 3)
             for f in mods.envmap.FACE_NAMES}
    _write_faces(mods.envmap, tmp_path / "sky", faces)
    assert bpy.ops.prt.import_cubemap_world(directory=str(tmp_path / "sky")) == {"FINISHED"}
    assert scene.world.name.startswith("sky")
    image = next(n.image for n in scene.world.node_tree.nodes if n.bl_idname == "ShaderNodeTexEnvironment")
    assert image.packed_file is not None  # survives save/load without the temp file
    projected_cubemap = scene.prt.environments[0].get_coeffs()
    np.testing.assert_allclose(projected_cubemap, c, atol=2e-3 * np.abs(c).max())
    bpy.ops.prt.project_world()  # the World (equirect) projects to the same light
    via_world = scene.prt.environments[scene.prt.active_environment].get_coeffs()
    np.testing.assert_allclose(via_world, c, atol=2e-2 * np.abs(c).max())


def test_baked_attributes_survive_gltf_export(scene, tmp_path):
    uniform_world(scene)
    plane = add_mesh("grid", x_subdivisions=3, y_subdivisions=3, size=2)
    select_only(plane)
    bpy.ops.prt.bake(mode="UNSHADOWED", degree=2)
    path = tmp_path / "baked.gltf"
    bpy.ops.export_scene.gltf(filepath=str(path), export_format="GLTF_SEPARATE", export_attributes=True,
                              use_selection=True)
    doc = json.loads(path.read_text())
    attributes = doc["meshes"][0]["primitives"][0]["attributes"]
    ours = [k for k in attributes if k.lower().startswith("_prt_")]
    assert sorted(k.lower() for k in ours) == ["_prt_0", "_prt_1", "_prt_2"], list(attributes)
    accessor = doc["accessors"][attributes[ours[0]]]
    assert accessor["type"] == "VEC4" and accessor["componentType"] == 5126  # float


def test_import_games202_transport_roundtrips_our_export(scene, mods, tmp_path, capsys):
    """Export (the assignment's normalisation and layout) → import onto the same mesh gives back
    our transport within float precision; the plan text of a fixed bounce count says 'exactly'."""
    uniform_world(scene, (0.3, 0.5, 0.9))
    bpy.ops.prt.project_world()
    monkey = add_mesh("monkey")
    bpy.ops.object.shade_smooth()
    bpy.ops.object.modifier_add(type="TRIANGULATE")
    bpy.ops.object.modifier_apply(modifier="Triangulate")
    select_only(monkey)
    bpy.ops.prt.bake(mode="INTERREFLECTED", samples=16, bounces=1)
    assert "exactly 1 bounce(s)" in monkey.data["prt_bake"]["plan"]
    bpy.ops.prt.bake(mode="SHADOWED", samples=16)
    ours, _ = mods.ops.read_transport(monkey)
    assert bpy.ops.prt.export_games202(directory=str(tmp_path)) == {"FINISHED"}
    header = (tmp_path / "transport.txt").read_text().splitlines()[0]
    assert int(header) == len(monkey.data.vertices)
    bpy.ops.prt.clear_bake()
    capsys.readouterr()
    path = tmp_path / "transport_interreflection.txt"
    path.write_text((tmp_path / "transport.txt").read_text())
    assert bpy.ops.prt.import_games202_transport(filepath=str(path)) == {"FINISHED"}
    assert "not physical" in capsys.readouterr().out  # guessed from the file name
    back, meta = mods.ops.read_transport(monkey)
    assert meta["mode"] == "INTERREFLECTED" and "GAMES202" in meta["plan"]
    np.testing.assert_allclose(back, ours, atol=1e-6)


def test_import_the_assignments_real_transport(scene, mods):
    """The assignment's own shadowed transport of Suzanne, imported onto its mesh.obj (Blender's
    OBJ importer keeps the order): one transport per vertex, the file's rows / π."""
    folder = Path(__file__).resolve().parents[3] / "shared" / "fixtures" / "games202"
    if not (folder / "mesh.obj").exists():
        pytest.skip("the shared GAMES202 fixtures are not beside this checkout")
    bpy.ops.wm.obj_import(filepath=str(folder / "mesh.obj"))
    obj = bpy.context.selected_objects[0]
    bpy.context.view_layer.objects.active = obj
    assert bpy.ops.prt.import_games202_transport(filepath=str(folder / "transport_shadowed.txt")) == {"FINISHED"}
    T, meta = mods.ops.read_transport(obj)
    rows, header = mods.games202.read_transport_file(folder / "transport_shadowed.txt")
    faces = np.array([p.vertices[:] for p in obj.data.polygons])
    np.testing.assert_allclose(T, mods.games202.to_vertices(rows, faces, 507)[0], atol=1e-6)
    assert T.shape == (507, 9) and meta["mode"] == "SHADOWED"
    # in our normalisation: the white-sky shading T00·2√π is a visible fraction of the sky — up to
    # its 64 jittered samples' noise (a per-vertex spread of ±~20%), so the mean is the check
    white = T[:, 0] * 2 * np.sqrt(np.pi)
    assert 0.5 < white.mean() < 1.0 and white.min() >= 0.0


def test_import_light_reprojects_the_cubemap_next_to_it(scene, mods, tmp_path, capsys):
    """A light.txt next to its cubemap faces: the faces are projected correctly instead (the
    assignment's own projection is off), and the user is told."""
    envmap = mods.envmap
    for name in envmap.FACE_NAMES:
        envmap.save_image(tmp_path / f"{name}.exr", np.full((8, 8, 3), 0.5, np.float32))
    mods.games202.write_light(tmp_path / "light.txt", np.ones((9, 3)))
    capsys.readouterr()
    assert bpy.ops.prt.import_games202_light(filepath=str(tmp_path / "light.txt")) == {"FINISHED"}
    assert "re-projected the cubemap folder" in capsys.readouterr().out
    imported = scene.prt.environments[scene.prt.active_environment].get_coeffs()
    np.testing.assert_allclose(imported, envmap.project_constant([0.5, 0.5, 0.5], 2), atol=1e-6)
