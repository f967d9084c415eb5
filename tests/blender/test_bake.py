"""The bake operator: attributes written right, bad input refused with nothing changed."""

import bpy
import numpy as np
import pytest
from bpy_scenes import add_mesh, select_only, sphere_grid, uniform_world


@pytest.fixture
def core(addon):
    class Core:
        envmap = addon.sub("prt_addon.envmap")
        shading = addon.sub("prt_addon.shading")
        ops = addon.sub("operators")
    return Core


def _shade_white(core, obj, albedo=None):
    T, meta = core.ops.read_transport(obj)
    light = core.envmap.project_constant([1, 1, 1], meta["degree"])
    return core.shading.shade(T, light, albedo), meta


def _attribute_snapshot(mesh):
    out = {}
    for a in mesh.attributes:
        if a.name.startswith("."):
            continue
        width = {"FLOAT_COLOR": 4, "BYTE_COLOR": 4, "FLOAT_VECTOR": 3, "FLOAT": 1, "INT": 1,
                 "FLOAT2": 2, "BOOLEAN": 1}.get(a.data_type)
        if width is None:
            continue
        key = {"FLOAT_COLOR": "color", "BYTE_COLOR": "color", "FLOAT_VECTOR": "vector",
               "FLOAT2": "vector"}.get(a.data_type, "value")
        buf = np.empty(len(a.data) * width, np.float64 if a.data_type != "BOOLEAN" else bool)
        a.data.foreach_get(key, buf)
        out[a.name] = (a.domain, a.data_type, buf.tobytes())
    return out


def test_unshadowed_plane_under_white_sky_is_albedo(scene, core):
    uniform_world(scene)
    plane = add_mesh("grid", x_subdivisions=4, y_subdivisions=4, size=2)
    select_only(plane)
    assert bpy.ops.prt.bake(mode="UNSHADOWED", degree=2) == {"FINISHED"}
    shaded, meta = _shade_white(core, plane, albedo=(0.25, 0.5, 1.0))
    np.testing.assert_allclose(shaded, np.tile([0.25, 0.5, 1.0], (len(plane.data.vertices), 1)), atol=1e-6)
    assert meta["mode"] == "UNSHADOWED" and meta["rays"] == 0
    assert meta["attributes"] == ["_prt_0", "_prt_1", "_prt_2"]
    assert all(plane.data.attributes[n].data_type == "FLOAT_COLOR" and plane.data.attributes[n].domain == "POINT"
               for n in meta["attributes"])


def test_sphere_over_plane_through_the_operator(scene, core):
    uniform_world(scene)
    plane = add_mesh("grid", x_subdivisions=40, y_subdivisions=40, size=40)
    sphere = add_mesh("uv_sphere", segments=64, ring_count=32, radius=1.0, location=(0, 0, 2.5))
    select_only(plane)
    assert bpy.ops.prt.bake(mode="SHADOWED", degree=2, samples=4096, occluders="VISIBLE") == {"FINISHED"}
    shaded, meta = _shade_white(core, plane)
    co = np.array([v.co for v in plane.data.vertices])
    below = int(np.argmin(np.linalg.norm(co, axis=1)))
    assert shaded[below, 0] == pytest.approx(1 - (1 / 2.5) ** 2, rel=1e-2)
    assert meta["occluders"] == [sphere.name]
    assert "prt_bake" not in sphere.data  # occluders are not written to


def test_object_transform_is_honoured(scene, core):
    uniform_world(scene)
    plane = add_mesh("grid", x_subdivisions=2, y_subdivisions=2, size=2, rotation=(np.pi, 0, 0))
    select_only(plane)
    bpy.ops.prt.bake(mode="UNSHADOWED", degree=1)
    T, _ = core.ops.read_transport(plane)
    # the plane faces −Z in the world: T_10 = A_1 Y_10(−Z) = −(2/3)·√(3/4π)
    np.testing.assert_allclose(T[:, 2], -(2 / 3) * np.sqrt(3 / (4 * np.pi)), rtol=1e-6)
    np.testing.assert_allclose(T[:, [1, 3]], 0, atol=1e-6)


def test_rebake_at_another_degree_replaces_ours_only(scene, core):
    uniform_world(scene)
    plane = add_mesh("grid", x_subdivisions=3, y_subdivisions=3, size=2)
    plane.data.attributes.new("user_paint", "FLOAT_COLOR", "POINT")
    plane.data.color_attributes.active_color_name = "user_paint"
    select_only(plane)
    bpy.ops.prt.bake(mode="UNSHADOWED", degree=4)  # 25 floats → 7 attributes
    assert len([a for a in plane.data.attributes if a.name.startswith("_prt_")]) == 7
    bpy.ops.prt.bake(mode="UNSHADOWED", degree=1)  # 4 floats → 1 attribute
    names = sorted(a.name for a in plane.data.attributes if a.name.startswith("_prt_"))
    assert names == ["_prt_0"]
    assert "user_paint" in plane.data.attributes
    assert plane.data.color_attributes.active_color_name == "user_paint"
    bpy.ops.prt.clear_bake()
    assert not [a for a in plane.data.attributes if a.name.startswith("_prt_")]
    assert "prt_bake" not in plane.data and "user_paint" in plane.data.attributes


def test_user_attribute_with_our_name_is_never_overwritten(scene):
    uniform_world(scene)
    plane = add_mesh("grid", x_subdivisions=3, y_subdivisions=3, size=2)
    attr = plane.data.attributes.new("_prt_1", "FLOAT", "POINT")
    attr.data.foreach_set("value", np.arange(len(attr.data), dtype=np.float32))
    before = _attribute_snapshot(plane.data)
    select_only(plane)
    with pytest.raises(RuntimeError, match="_prt_1"):
        bpy.ops.prt.bake(mode="UNSHADOWED", degree=2)
    assert _attribute_snapshot(plane.data) == before
    assert "prt_bake" not in plane.data


def test_topology_changing_modifier_is_refused(scene):
    uniform_world(scene)
    cube = add_mesh("cube")
    cube.modifiers.new("Subdivision", "SUBSURF")
    select_only(cube)
    before = _attribute_snapshot(cube.data)
    message = r"modifier .Subdivision. \(Subsurf\) changes the vertex count \(8 → 26\).*Apply Modifiers"
    with pytest.raises(RuntimeError, match=message):
        bpy.ops.prt.bake(mode="SHADOWED", samples=16)
    assert _attribute_snapshot(cube.data) == before


def test_deforming_modifier_bakes_the_evaluated_shape(scene, core):
    uniform_world(scene)
    plane = add_mesh("grid", x_subdivisions=4, y_subdivisions=4, size=2)
    mod = plane.modifiers.new("Flip", "SIMPLE_DEFORM")
    mod.deform_method, mod.angle, mod.deform_axis = "BEND", np.pi, "X"
    select_only(plane)
    assert bpy.ops.prt.bake(mode="UNSHADOWED", degree=1) == {"FINISHED"}
    T, _ = core.ops.read_transport(plane)
    assert T[:, 1:].std() > 0.05  # normals of the bent shape differ, the flat base mesh's would not


def test_non_mesh_selection(scene):
    uniform_world(scene)
    bpy.ops.object.text_add()
    text = bpy.context.active_object
    select_only(text)
    with pytest.raises(RuntimeError, match="poll"):
        bpy.ops.prt.bake()  # poll refuses: "Select at least one mesh object"
    plane = add_mesh("grid", size=2)
    select_only(plane, text)
    assert bpy.ops.prt.bake(mode="SHADOWED", samples=16) == {"FINISHED"}
    assert "prt_bake" in plane.data


def test_nothing_selected_and_edit_mode_are_refused(scene):
    uniform_world(scene)
    plane = add_mesh("grid", size=2)
    select_only()
    with pytest.raises(RuntimeError):
        bpy.ops.prt.bake()
    select_only(plane)
    bpy.ops.object.mode_set(mode="EDIT")
    try:
        with pytest.raises(RuntimeError):
            bpy.ops.prt.bake()
    finally:
        bpy.ops.object.mode_set(mode="OBJECT")
    assert "prt_bake" not in plane.data


def test_shared_mesh_is_refused(scene):
    uniform_world(scene)
    a = add_mesh("grid", size=2)
    b = bpy.data.objects.new("Linked copy", a.data)
    scene.collection.objects.link(b)
    select_only(a, b)
    with pytest.raises(RuntimeError, match="mesh 'Grid' is shared by 'Grid', 'Linked copy'.*Make Single User"):
        bpy.ops.prt.bake(samples=8)


def test_same_seed_same_attributes_and_save_load(scene, core, tmp_path):
    uniform_world(scene)
    monkey = add_mesh("monkey")
    select_only(monkey)
    bpy.ops.prt.bake(mode="SHADOWED", degree=2, samples=64, seed=4)
    first, _ = core.ops.read_transport(monkey)
    bpy.ops.prt.bake(mode="SHADOWED", degree=2, samples=64, seed=4)
    second, _ = core.ops.read_transport(monkey)
    np.testing.assert_array_equal(first, second)
    path = tmp_path / "baked.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.open_mainfile(filepath=str(path))
    loaded, meta = core.ops.read_transport(bpy.data.objects["Suzanne"])
    np.testing.assert_array_equal(loaded, first)
    assert meta["samples"] == 64 and meta["degree"] == 2 and meta["layout"] == "float4-stream-v2"


def test_interreflected_reads_material_albedo(scene, core):
    uniform_world(scene)
    plane = add_mesh("grid", x_subdivisions=3, y_subdivisions=3, size=2)
    mat = bpy.data.materials.new("Paint")
    mat.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (0.2, 0.4, 0.6, 1)
    plane.data.materials.append(mat)
    select_only(plane)
    bpy.ops.prt.bake(mode="INTERREFLECTED", degree=2, samples=32)
    shaded, meta = _shade_white(core, plane)
    assert meta["rgb"]
    np.testing.assert_allclose(shaded, np.tile([0.2, 0.4, 0.6], (len(plane.data.vertices), 1)), rtol=2e-2)
    plane.prt.use_albedo_override = True
    plane.prt.albedo_override = (1.0, 0.0, 0.5)
    bpy.ops.prt.bake(mode="INTERREFLECTED", degree=2, samples=32)
    shaded, _ = _shade_white(core, plane)
    np.testing.assert_allclose(shaded[0], [1.0, 0.0, 0.5], atol=2e-2)


def test_albedo_from_colour_attribute(scene, core):
    uniform_world(scene)
    plane = add_mesh("grid", x_subdivisions=3, y_subdivisions=3, size=2)
    col = plane.data.color_attributes.new("Col", "FLOAT_COLOR", "POINT")
    values = np.tile([0.1, 0.7, 0.3, 1.0], len(col.data)).astype(np.float32)
    col.data.foreach_set("color", values)
    mat = bpy.data.materials.new("Painted")
    nodes = mat.node_tree.nodes
    attr = nodes.new("ShaderNodeVertexColor")
    attr.layer_name = "Col"
    mat.node_tree.links.new(attr.outputs["Color"], nodes["Principled BSDF"].inputs["Base Color"])
    plane.data.materials.append(mat)
    select_only(plane)
    bpy.ops.prt.bake(mode="INTERREFLECTED", degree=1, samples=16)
    shaded, _ = _shade_white(core, plane)
    np.testing.assert_allclose(shaded, np.tile([0.1, 0.7, 0.3], (len(plane.data.vertices), 1)), rtol=2e-2)


def test_predict_then_bake_reports_time_and_noise(scene):
    uniform_world(scene)
    plane = add_mesh("grid", x_subdivisions=20, y_subdivisions=20, size=6)
    monkey = add_mesh("monkey", location=(0, 0, 1))
    select_only(plane, monkey)
    assert bpy.ops.prt.predict(mode="SHADOWED", samples=128, target_error=0.005) == {"FINISHED"}
    text = scene.prt.prediction
    assert text.startswith("predicted") and "noise ±" in text and "needs ~" in text
    bpy.ops.prt.bake(mode="SHADOWED", samples=128)
    meta = plane.data["prt_bake"]
    assert 0 < meta["error_estimate"] < 0.2 and meta["seconds"] > 0


def test_planner_in_the_operator_skips_a_convex_object_and_distant_occluders(scene, core):
    uniform_world(scene)
    sphere = add_mesh("uv_sphere", segments=32, ring_count=16, location=(0, 0, 5))
    bpy.ops.object.shade_smooth()  # one normal per vertex: baked per vertex
    below = add_mesh("cube", location=(0, 0, -5))  # can shadow the sphere's lower half
    select_only(sphere)
    assert bpy.ops.prt.bake(mode="SHADOWED", samples=64) == {"FINISHED"}
    meta = sphere.data["prt_bake"]
    # the cube below can shadow the sphere's lower half, so those vertices are traced
    assert 0 < meta["rays"] < len(sphere.data.vertices) * 64
    assert "Sphere" in meta["plan"] and below.name in meta["plan"]
    below.location = (0, 0, -50)
    below.scale = (0.1, 0.1, 0.1)
    bpy.ops.prt.bake(mode="SHADOWED", samples=256, plan=False)
    brute = core.ops.read_transport(sphere)[0]
    bpy.ops.prt.bake(mode="SHADOWED", samples=256)
    planned, meta = core.ops.read_transport(sphere)
    assert meta["rays"] < len(sphere.data.vertices) * 256
    # skipped vertices get the analytic transport; brute force gets it up to 256-sample QMC noise
    np.testing.assert_allclose(planned, brute, atol=5e-3)
    assert np.abs(planned - brute).max() > 0  # (so the planned one really took the analytic path)


def test_auto_degree_for_a_constant_world_is_zero(scene, core):
    uniform_world(scene, (0.5, 0.6, 0.7))
    plane = add_mesh("grid", x_subdivisions=3, y_subdivisions=3, size=2)
    select_only(plane)
    bpy.ops.prt.bake(mode="SHADOWED", samples=16, auto_degree=True)
    T, meta = core.ops.read_transport(plane)
    assert meta["degree"] == 0 and T.shape[1] == 1 and "degree 0" in meta["plan"]


def _spheres_metadata_size(count):
    """Bytes of the first sphere's stored bake record in a grid of ``count`` baked spheres."""
    spheres = sphere_grid(count)
    assert bpy.ops.prt.bake(mode="SHADOWED", degree=2, samples=16) == {"FINISHED"}
    return len(repr(spheres[0].data["prt_bake"].to_dict()))


def test_one_objects_metadata_does_not_grow_with_the_number_of_objects(addon):
    """Issue 23: each object stored the whole plan, naming every object that might shadow it
    (171 MB of metadata at 300 objects). The same sphere's record among 10 and among 200."""
    small, large = _spheres_metadata_size(10), _spheres_metadata_size(200)
    assert large <= small + 400, (small, large)  # a few more digits in counts, no list of names


def test_the_plan_says_which_rows_trace_fewer_rays(scene, addon):
    """Issue 38: an interreflected bake over an unselected floor traces the floor's bounce-only
    points at a quarter of the samples (≥ 256) and the plan says so; at 256 samples nothing is
    reduced and nothing is said; an unshadowed bake traces no rays and says nothing."""
    uniform_world(scene)
    sphere = add_mesh("uv_sphere", location=(0, 0, 1.2))
    add_mesh("grid", x_subdivisions=8, y_subdivisions=8, size=6)
    settings, bake = addon.sub("prt_addon.settings"), addon.sub("operators.bake")
    said = {}
    for mode, samples in (("INTERREFLECTED", 1024), ("INTERREFLECTED", 256), ("UNSHADOWED", 1024)):
        cfg = settings.check(dict(mode=mode, samples=samples))
        job, params, notes = bake.prepare(bpy.context, [sphere], cfg, dry_run=True)
        said[mode, samples] = [n for n in notes if "trace" in n and "rays each" in n]
        if mode == "INTERREFLECTED" and samples == 1024:
            budget = job.ray_budget(params["samples"])
            assert job.bounce_rows().size > 0 and set(budget[job.bounce_rows()].tolist()) == {256}
            assert set(np.delete(budget, job.bounce_rows()).tolist()) == {1024}
    assert len(said["INTERREFLECTED", 1024]) == 1 and "trace 256 rays each, the baked ones 1,024" in \
        said["INTERREFLECTED", 1024][0]
    assert said["INTERREFLECTED", 256] == [] and said["UNSHADOWED", 1024] == []
