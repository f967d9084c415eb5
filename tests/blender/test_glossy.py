"""Glossy bakes through the operator: the matrices and the material's lobe land on the mesh, read back."""

import bpy
import numpy as np
import pytest
from bpy_scenes import add_mesh, new_material, select_only, smooth_suzanne, uniform_world, world_triangles


@pytest.fixture
def core(addon):
    class Core:
        envmap = addon.sub("prt_addon.envmap")
        glossy = addon.sub("prt_addon.glossy")
        shading = addon.sub("prt_addon.shading")
        transport = addon.sub("prt_addon.transport")
        ops = addon.sub("operators")
    return Core


def _principled(obj, roughness, metallic=0.0, base=(0.8, 0.2, 0.1)):
    mat = new_material("Shiny")
    p = mat.node_tree.nodes["Principled BSDF"]
    p.inputs["Roughness"].default_value = roughness
    p.inputs["Metallic"].default_value = metallic
    p.inputs["Base Color"].default_value = (*base, 1.0)
    obj.data.materials.append(mat)
    return mat


def test_glossy_bake_writes_matrices_the_core_reproduces(scene, core):
    """Suzanne over a plane: the operator's matrices equal the core's bake of the same world-space
    arrays (same seed, bit for bit up to float32), its diffuse part is a shadowed transport, and
    the metadata carries the material's lobe and weights."""
    uniform_world(scene)
    plane = add_mesh("grid", x_subdivisions=4, y_subdivisions=4, size=8)
    monkey = smooth_suzanne(0, location=(0, 0, 1.2))
    _principled(monkey, 0.7, metallic=1.0)
    select_only(monkey)
    assert bpy.ops.prt.bake(mode="GLOSSY", degree=2, samples=256, occluders="VISIBLE", plan=False) == {"FINISHED"}
    M, meta = core.ops.read_transport(monkey)
    T, _ = core.ops.read_transport(monkey, part="diffuse")
    V = len(monkey.data.vertices)
    assert M.shape == (V, 9, 9) and T.shape == (V, 9) and M.dtype == np.float32
    assert meta["mode"] == "GLOSSY" and meta["matrix_attributes"] == [f"_prt_m{i}" for i in range(12)]
    assert meta["roughness"] == [pytest.approx(0.7)] and meta["diffuse_weight"] == [pytest.approx(0.0)]
    np.testing.assert_allclose(meta["specular"], [[0.8, 0.2, 0.1]], rtol=1e-6)
    np.testing.assert_array_equal(M, M.transpose(0, 2, 1))
    verts, tris, _ = world_triangles([monkey])
    pv, pt, _ = world_triangles([plane])
    normals = np.empty(V * 3, np.float32)
    monkey.data.vertex_normals.foreach_get("vector", normals)  # placed without rotation: world = local
    ref = core.transport.bake(verts, tris, normals.reshape(-1, 3), occluders=pv[pt], mode="GLOSSY", degree=2,
                              samples=256)
    np.testing.assert_allclose(M, core.glossy.unpack_symmetric(ref.glossy, 9), atol=2e-6)
    np.testing.assert_allclose(T, ref.transport, atol=2e-6)


def test_glossy_bake_to_texels_is_refused_with_the_way_forward(scene):
    uniform_world(scene)
    cube = add_mesh("cube")
    select_only(cube)
    with pytest.raises(RuntimeError, match="Store In to Vertices"):
        bpy.ops.prt.bake(mode="GLOSSY", degree=2, samples=64, target="TEXELS")
    assert "prt_bake" not in cube.data and not any(a.name.startswith("_prt") for a in cube.data.attributes)


def test_a_sharp_material_is_shown_band_limited_and_the_plan_says_so(scene, core):
    uniform_world(scene)
    sphere = add_mesh("uv_sphere", segments=16, ring_count=8)
    _principled(sphere, 0.2)
    select_only(sphere)
    assert bpy.ops.prt.bake(mode="GLOSSY", degree=2, samples=64) == {"FINISHED"}
    _, meta = core.ops.read_transport(sphere)
    assert "roughness 0.20 needs degree" in meta["plan"] and "degree 2 shows it band-limited" in meta["plan"]


def test_light_changes_look_for_glossy_objects_only_where_a_glossy_bake_was_made(scene, core, addon):
    """A scene of diffuse bakes never walks its objects on a light change (the flag is unset);
    a glossy bake sets it in every scene; once Clear removed the last glossy bake, the next
    light change finds none and unsets it."""
    gl = addon.sub("operators.kinds.glossy_streams")
    uniform_world(scene)
    bpy.ops.prt.project_world()
    cube = add_mesh("cube")
    select_only(cube)
    bpy.ops.prt.bake(mode="SHADOWED", samples=16)
    assert not scene.get(gl.FLAG)
    sphere = add_mesh("uv_sphere", segments=16, ring_count=8, location=(3, 0, 0))
    select_only(sphere)
    bpy.ops.prt.bake(mode="GLOSSY", degree=2, samples=16)
    bpy.ops.prt.assign_shading()
    assert scene.get(gl.FLAG)
    assert gl.update(scene, addon.sub("operators.show.light_state").current_light(scene)) == 1
    bpy.ops.prt.clear_bake()
    scene.prt.env_rotation = (0.0, 0.0, 0.5)  # a light change: nothing glossy is left
    assert not scene.get(gl.FLAG)
