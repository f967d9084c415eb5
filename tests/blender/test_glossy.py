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
    assert bpy.ops.prt.bake(mode="GLOSSY", degree=2, samples=256, occluders="VISIBLE", plan=False,
                            glossy_bounces=False) == {"FINISHED"}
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


def test_a_glossy_texel_bake_stores_compressed_matrices_per_texel_and_reads_them_back(scene, core, addon):
    """Issue 40: *Store In: Texels* for a glossy ball over a red floor (bounced light on): the atlas
    holds per texel the incident diffuse transport and the compressed matrices (64 × 8 when Glossy
    Clusters is 0, said in the log), read back as the stated error; shown in renders, its light per
    texel is an image of ours; a damaged cluster table is reported and Clear removes everything;
    a mesh without UVs is refused with the way forward, nothing written."""
    texel_images = addon.sub("operators.store.texel_images")
    uniform_world(scene)
    floor = add_mesh("grid", x_subdivisions=8, y_subdivisions=8, size=8)
    _matte(floor, (0.8, 0.1, 0.1))
    ball = _shiny_ball()
    select_only(ball)
    assert bpy.ops.prt.bake(mode="GLOSSY", degree=2, samples=128, target="TEXELS", resolution=32) == {"FINISHED"}
    T, comp, valid, meta = texel_images.read_texel_glossy(ball)
    assert T.shape == (32, 32, 9, 3) and meta.rgb and meta.clusters == 64 and meta.basis == 8
    assert comp.cluster.shape == (32 * 32,) and valid.mean() > 0.5 and 0 < meta.compression_error < 0.1
    assert "texel bakes are always compressed" in meta.plan and "compressed into 64 clusters" in meta.plan
    assert len(ball.data[texel_images.CLUSTERS_KEY]) == meta.cluster_table_size()
    assert texel_images.texel_problem(ball.data) is None
    bpy.ops.prt.project_world()
    assert bpy.ops.prt.assign_shading() == {"FINISHED"}  # the renders' light per texel: written
    assert bpy.data.images.get("PRT Glossy Sphere") is not None
    ball.data[texel_images.CLUSTERS_KEY] = [0.0] * 5
    assert "cluster table" in texel_images.texel_problem(ball.data)
    assert bpy.ops.prt.clear_bake() == {"FINISHED"}  # a damaged table does not stop Clear
    assert texel_images.CLUSTERS_KEY not in ball.data and "prt_texel_bake" not in ball.data
    assert bpy.data.images.get("PRT Glossy Sphere") is None and bpy.data.images.get("PRT Sphere") is None
    cube = add_mesh("cube", location=(4, 0, 1))
    while cube.data.uv_layers:
        cube.data.uv_layers.remove(cube.data.uv_layers[0])
    select_only(cube)
    with pytest.raises(RuntimeError, match="UV"):
        bpy.ops.prt.bake(mode="GLOSSY", degree=2, samples=64, target="TEXELS")
    assert "prt_texel_bake" not in cube.data and not any(a.name.startswith("_prt") for a in cube.data.attributes)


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


def _matte(obj, base):
    mat = new_material(f"Matte {base}")
    p = mat.node_tree.nodes["Principled BSDF"]
    p.inputs["Base Color"].default_value = (*base, 1.0)
    p.inputs["Roughness"].default_value, p.inputs["Specular IOR Level"].default_value = 1.0, 0.0
    obj.data.materials.append(mat)
    return p


def _shiny_ball(location=(0.0, 0.0, 1.3)):
    ball = add_mesh("uv_sphere", segments=24, ring_count=12, location=location)
    bpy.ops.object.shade_smooth()
    _principled(ball, 0.5, metallic=1.0, base=(0.9, 0.9, 0.9))
    return ball


def test_a_shiny_ball_reflects_the_red_floor_it_stands_over_and_its_display_shows_it(scene, core, addon):
    """Issue 40: a metallic ball over an unselected red floor (a bounce surface), Reflect Bounced
    Light on (the default): the ball stores its matrices per channel (3K² floats), its lower half
    reflects red under a white sky, the plan and the log say so, and the display stream the renders
    read is ``M_c · L_c`` of those matrices."""
    glossy_bounce = addon.sub("prt_addon.glossy_bounce")
    streams = addon.sub("operators.kinds.glossy_streams")
    uniform_world(scene)
    bpy.ops.prt.project_world()
    floor = add_mesh("grid", x_subdivisions=12, y_subdivisions=12, size=8)
    _matte(floor, (0.8, 0.1, 0.1))
    ball = _shiny_ball()
    select_only(ball)
    assert bpy.ops.prt.bake(mode="GLOSSY", degree=2, samples=256) == {"FINISHED"}
    M, meta = core.ops.read_transport(ball)
    E, _ = core.ops.read_transport(ball, part="diffuse")
    V = len(ball.data.vertices)
    assert M.shape == (V, 9, 9, 3) and E.shape == (V, 9, 3) and meta["rgb"] and meta["bounces"] >= 1
    assert meta["matrix_attributes"] == [f"_prt_m{i}" for i in range(61)]
    assert "reflects the light its surroundings bounce" in meta["plan"] and "kept, in color" in meta["plan"]
    z = np.array([(ball.matrix_world @ v.co).z for v in ball.data.vertices])
    white = np.zeros((9, 3))
    white[0] = 2 * np.sqrt(np.pi)
    seen = glossy_bounce.apply(M.astype(np.float64), white)[:, 0]  # incident light's mean, per channel
    assert np.all(seen[z < 0.6, 0] > 1.5 * seen[z < 0.6, 1]) and np.allclose(seen[z > 2.25, 0], seen[z > 2.25, 1])
    assert floor.data.get("prt_bake") is None  # a bounce surface is not baked
    assert bpy.ops.prt.assign_shading() == {"FINISHED"}
    light = addon.sub("operators.show.light_state").current_light(scene)
    assert streams.update(scene, light) == 1
    names = addon.sub("shaders.glossy_nodes").attribute_names(9)
    written = np.empty((len(names), V * 4), np.float32)
    for i, name in enumerate(names):
        ball.data.attributes[name].data.foreach_get("color", written[i])
    expected = addon.sub("prt_addon.packing").pack(streams.stream(M, E, light))
    np.testing.assert_allclose(written.reshape(expected.shape), expected, rtol=1e-5, atol=1e-6)


def test_glossy_bakes_keep_bounced_light_only_where_it_can_matter_and_say_why(scene, core):
    """A black floor: the plan finds nothing to bounce (every albedo 0) and runs no bounce pass; a
    small grey one 40 m away, baked beside the ball, bounces a hundredth of a percent onto it — both
    are stored without it (the shadowed layout), the log says how much it was; off (Reflect Bounced
    Light unchecked), none is gathered."""
    uniform_world(scene)
    floor = add_mesh("grid", x_subdivisions=4, y_subdivisions=4, size=8)
    colour = _matte(floor, (0.0, 0.0, 0.0))
    ball = _shiny_ball()
    select_only(ball)
    assert bpy.ops.prt.bake(mode="GLOSSY", degree=2, samples=64) == {"FINISHED"}
    M, meta = core.ops.read_transport(ball)
    assert M.shape[1:] == (9, 9) and not meta["rgb"] and meta["bounces"] == 0
    assert "no bounced light can reach a reflection (every albedo is 0)" in meta["plan"]
    colour.inputs["Base Color"].default_value = (0.5, 0.5, 0.5, 1.0)
    floor.location, floor.scale = (40.0, 0.0, 0.0), (0.1, 0.1, 0.1)
    select_only(ball, floor)  # baked too (an unselected one is left out: too small and far to bounce)
    assert bpy.ops.prt.bake(mode="GLOSSY", degree=2, samples=64) == {"FINISHED"}
    for obj in (ball, floor):
        M, meta = core.ops.read_transport(obj)
        assert M.shape[1:] == (9, 9) and not meta["rgb"] and "stored without it" in meta["plan"]
    floor.location, floor.scale = (0.0, 0.0, 0.0), (1.0, 1.0, 1.0)
    select_only(ball)
    assert bpy.ops.prt.bake(mode="GLOSSY", degree=2, samples=64, glossy_bounces=False) == {"FINISHED"}
    M, meta = core.ops.read_transport(ball)
    assert M.shape[1:] == (9, 9) and not meta["rgb"] and "bounce" not in meta["plan"]


def test_compressed_glossy_matrices_keep_the_stated_error_and_show_what_they_keep(scene, core, addon):
    """Glossy Clusters (issue 40): the same degree-3 bake kept whole and compressed (16 clusters × 8
    basis matrices, the same rays): the matrices read back differ from the whole ones by exactly the
    error the log states, the rows store 9 floats (3 attributes) and the clusters' table beside;
    the display stream the renders read is the compressed relight of what is kept; Clear removes
    the table too; a damaged table is reported and Clear still works; more clusters than vertices
    are refused with the way forward, nothing written."""
    streams = addon.sub("operators.kinds.glossy_streams")
    attrs = addon.sub("operators.store.vertex_attributes")
    uniform_world(scene)
    bpy.ops.prt.project_world()
    add_mesh("grid", x_subdivisions=4, y_subdivisions=4, size=8)
    ball = _shiny_ball()
    select_only(ball)
    common = dict(mode="GLOSSY", degree=3, samples=128, glossy_bounces=False)
    assert bpy.ops.prt.bake(**common) == {"FINISHED"}
    whole, _ = core.ops.read_transport(ball)
    assert bpy.ops.prt.bake(**common, glossy_clusters=16, glossy_basis=8) == {"FINISHED"}
    kept, meta = core.ops.read_transport(ball)
    error = np.linalg.norm(kept - whole) / np.linalg.norm(whole)
    assert meta["clusters"] == 16 and meta["basis"] == 8 and error == pytest.approx(meta["compression_error"], rel=1e-3)
    assert "compressed into 16 clusters × 8 basis matrices" in meta["plan"] and 0 < error < 0.1
    assert meta["matrix_attributes"] == ["_prt_m0", "_prt_m1", "_prt_m2"] and "_prt_m3" not in ball.data.attributes
    assert len(ball.data[attrs.CLUSTERS_KEY]) == 16 * 9 * 136
    assert bpy.ops.prt.assign_shading() == {"FINISHED"}
    light = addon.sub("operators.show.light_state").current_light(scene)
    assert streams.update(scene, light) == 1
    names = addon.sub("shaders.glossy_nodes").attribute_names(16)
    written = np.empty((len(names), len(ball.data.vertices) * 4), np.float32)
    for i, name in enumerate(names):
        ball.data.attributes[name].data.foreach_get("color", written[i])
    T, _ = core.ops.read_transport(ball, part="diffuse")
    expected = addon.sub("prt_addon.packing").pack(streams.stream(kept, T, light))
    np.testing.assert_allclose(written.reshape(expected.shape), expected, atol=2e-5 * np.abs(expected).max())
    ball.data[attrs.CLUSTERS_KEY] = [1.0, 2.0]
    assert "cluster table" in attrs.meta_problem(ball.data)
    assert bpy.ops.prt.clear_bake() == {"FINISHED"}
    assert attrs.CLUSTERS_KEY not in ball.data and not any(a.name.startswith("_prt") for a in ball.data.attributes)
    with pytest.raises(RuntimeError, match="set Glossy Clusters to 266 or fewer"):
        bpy.ops.prt.bake(**common, glossy_clusters=4000)
    assert "prt_bake" not in ball.data
