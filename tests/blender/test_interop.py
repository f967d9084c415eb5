"""Interop through the operators: GAMES202 export/import, cubemap folder as World, glTF attributes."""

import json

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
        light = addon.sub("operators.light")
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
