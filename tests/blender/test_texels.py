"""Per-texel bakes: analytic truths, no leaks, the image's ownership and layout."""

import bpy
import numpy as np
import pytest
from bpy_scenes import add_mesh, select_only, uniform_world

WHITE_L00 = 2.0 * np.sqrt(np.pi)  # a uniform sky of radiance 1: L_00 = ∫ Y_00 = 2√π, other L = 0


@pytest.fixture
def ops(addon):
    return addon.sub("operators")


@pytest.fixture
def texels(addon):
    return addon.sub("prt_addon.texels")


def _white(T):
    """Shading under a uniform white sky: L_00 T_00."""
    return WHITE_L00 * T[..., 0]


def test_open_plane_under_a_uniform_sky_shades_to_one_in_every_covered_texel(scene, ops):
    uniform_world(scene)
    plane = add_mesh("plane", size=2.0)
    select_only(plane)
    assert bpy.ops.prt.bake(mode="SHADOWED", degree=2, samples=64, target="TEXELS", resolution=32) == {"FINISHED"}
    T, valid, meta = ops.read_texel_transport(plane)
    assert T.shape == (32, 32, 9) and valid.shape == (32, 32)
    assert meta["domain"] == "TEXEL" and meta["uv_map"] == "UVMap" and meta["resolution"] == 32
    assert valid.all()  # the plane's UVs fill the whole square
    assert np.abs(_white(T) - 1.0).max() <= 1e-4  # nothing above the plane: exact up to float32
    assert "_prt_0" not in plane.data.attributes  # the vertex attributes are not touched


def _plane_xy(R: int, size: float, offset=(0.0, 0.0)):
    """World x, y of the texel centres of a primitive plane of ``size`` (UV square = the plane)."""
    c = (np.arange(R) + 0.5) / R
    x, y = np.meshgrid((c - 0.5) * size + offset[0], (c - 0.5) * size + offset[1], indexing="xy")
    return x, y  # (R, R), row 0 at v = 0 (the image's bottom)


def test_sphere_over_a_plane_matches_the_closed_form_per_texel(scene, ops):
    """A sphere of radius r at height d over a plane, uniform sky: a texel at horizontal distance
    x sees the sphere as a cap of sin α = r/D (D = √(x² + d²)) at cos β = d/D from its normal,
    whose projected solid angle is π sin²α cos β, so it shades to 1 − (r/D)² · d/D."""
    uniform_world(scene)
    r, d, R, size = 0.5, 1.5, 48, 4.0
    plane = add_mesh("plane", size=size)
    add_mesh("uv_sphere", radius=r, location=(0.0, 0.0, d), segments=96, ring_count=48)
    bpy.ops.object.shade_smooth()
    select_only(plane)
    assert bpy.ops.prt.bake(mode="SHADOWED", degree=2, samples=1024, target="TEXELS",
                            resolution=R) == {"FINISHED"}
    T, valid, _ = ops.read_texel_transport(plane)
    x, y = _plane_xy(R, size)
    D2 = x ** 2 + y ** 2 + d ** 2
    expected = 1.0 - r ** 2 / D2 * d / np.sqrt(D2)
    err = _white(T) - expected
    print(f"sphere over plane per texel: max |error| {np.abs(err).max():.4f}, mean {err.mean():+.5f}")
    assert valid.all()
    # 1024 QMC rays per point (≈ 0.3% noise), the 96×48 sphere's facets (≈ 0.1% of its solid
    # angle) and the shading's curvature across a texel (value at the centre vs its mean, < 0.1%)
    assert np.abs(err).max() <= 0.01
    assert abs(err.mean()) <= 0.002  # no bias: the facets and curvature terms are this small


def _box_scene(scene, sunk: float, R: int = 64, size: float = 4.0):
    uniform_world(scene)
    plane = add_mesh("plane", size=size)
    shift = 0.03  # the box's sides cut texels (not on texel edges)
    box = add_mesh("cube", size=1.0, location=(shift, shift, 0.5 - sunk))
    select_only(plane)
    assert bpy.ops.prt.bake(mode="SHADOWED", degree=2, samples=256, target="TEXELS",
                            resolution=R) == {"FINISHED"}
    x, y = _plane_xy(R, size)
    under = (np.abs(x - shift) < 0.5) & (np.abs(y - shift) < 0.5)
    return plane, box, under


@pytest.mark.parametrize("sunk", [0.0, 0.05])
def test_no_leaks_under_a_box_on_the_plane(scene, ops, sunk):
    """A box standing on the plane (touching it, or sunk into it as artists place objects):
    points under it sit inside the box (their rays see its back faces) and are dropped, their
    texels filled from the valid ones around — no sky light leaks in (nothing brighter than the
    texels around the box). Texels whose centre lies outside keep the value of their outside
    part: at the foot of a wall a point sees half the sky (0.5 for an infinite wall, more at a
    box of finite size); averaging in the dark inside points would pull straddling texels
    towards 0.25."""
    plane, _, under = _box_scene(scene, sunk=sunk)
    T, valid, _ = ops.read_texel_transport(plane)
    white = _white(T)
    inner = under & np.roll(under, 1, 0) & np.roll(under, -1, 0) & np.roll(under, 1, 1) & np.roll(under, -1, 1)
    assert not valid[inner].any()  # texels cut by the box's outline keep their outside part
    ring = ~under & (np.roll(under, 1, 0) | np.roll(under, -1, 0) | np.roll(under, 1, 1) | np.roll(under, -1, 1))
    print(f"sunk {sunk}: under the box ≤ {white[under].max():.3f}, ring {white[ring].min():.3f}…"
          f"{white[ring].max():.3f}")
    assert white[under].max() <= white[ring].max()
    assert white[~under].min() >= 0.45


def test_texel_bake_owns_its_image_survives_save_and_clears_cleanly(scene, ops, tmp_path):
    uniform_world(scene)
    plane = add_mesh("plane", size=2.0)
    add_mesh("cube", size=0.5, location=(0.0, 0.0, 0.6))
    bpy.data.images.new("My Texture", 4, 4).use_fake_user = True  # the user's: kept by everything below
    select_only(plane)
    assert bpy.ops.prt.bake(mode="SHADOWED", degree=2, samples=32, target="TEXELS", resolution=16) == {"FINISHED"}
    T, valid, meta = ops.read_texel_transport(plane)
    image = bpy.data.images["PRT Plane"]
    assert image.packed_file is not None and image.colorspace_settings.is_data
    path = tmp_path / "texels.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.open_mainfile(filepath=str(path))
    plane = bpy.data.objects["Plane"]
    T2, valid2, meta2 = ops.read_texel_transport(plane)
    assert np.array_equal(T, T2) and np.array_equal(valid, valid2) and meta2["bake_id"] == meta["bake_id"]
    # a re-bake at another resolution replaces the image; renders follow it
    select_only(plane)
    assert bpy.ops.prt.bake(mode="SHADOWED", degree=1, samples=32, target="TEXELS", resolution=24) == {"FINISHED"}
    assert bpy.ops.prt.assign_shading() == {"FINISHED"}
    assert ops.read_texel_transport(plane)[0].shape == (24, 24, 4)
    assert bpy.ops.prt.clear_bake() == {"FINISHED"}
    assert "PRT Plane" not in bpy.data.images and "PRT Texels Plane" not in bpy.data.node_groups
    assert "My Texture" in bpy.data.images
    with pytest.raises(KeyError):
        ops.read_texel_transport(plane)


def test_a_users_image_of_the_same_name_refuses_the_bake_and_is_untouched(scene, ops):
    plane = add_mesh("plane", size=2.0)
    theirs = bpy.data.images.new("PRT Plane", 8, 8)
    select_only(plane)
    with pytest.raises(RuntimeError, match="did not write"):
        bpy.ops.prt.bake(mode="UNSHADOWED", target="TEXELS", resolution=16)
    assert tuple(theirs.size) == (8, 8) and "prt_texel_bake" not in plane.data


def test_missing_or_unknown_uv_maps_are_refused_with_the_way_forward(scene, ops):
    plane = add_mesh("plane", size=2.0)
    select_only(plane)
    with pytest.raises(RuntimeError, match="no UV map 'Lightmap'.*'UVMap'"):
        bpy.ops.prt.bake(mode="UNSHADOWED", target="TEXELS", uv_map="Lightmap")
    plane.data.uv_layers.remove(plane.data.uv_layers[0])
    with pytest.raises(RuntimeError, match="Add Lightmap UV"):
        bpy.ops.prt.bake(mode="UNSHADOWED", target="TEXELS")
    assert "prt_texel_bake" not in plane.data
    # the way forward: a packed lightmap UV map, the user's own maps left as they were
    monkey = add_mesh("monkey")
    select_only(monkey, plane)
    before = [(u.name, u.active, u.active_render) for u in monkey.data.uv_layers]
    assert bpy.ops.prt.add_lightmap_uv() == {"FINISHED"}
    assert [(u.name, u.active, u.active_render) for u in monkey.data.uv_layers][:1] == before
    assert scene.prt.bake.uv_map == "PRT Lightmap"
    assert bpy.ops.prt.bake(mode="UNSHADOWED", target="TEXELS", uv_map="PRT Lightmap", resolution=64) == {"FINISHED"}
    for obj in (monkey, plane):
        T, valid, meta = ops.read_texel_transport(obj)
        assert meta["uv_map"] == "PRT Lightmap" and valid.any()


def test_an_overlapping_uv_map_is_named_with_the_way_forward(scene, addon):
    """Two faces mapped onto the same UV square: the bake says so (they would share texels)."""
    grid = add_mesh("grid", x_subdivisions=2, y_subdivisions=1, size=2.0)  # two quads
    me = grid.data
    uv = np.empty(len(me.loops) * 2, np.float32)
    me.uv_layers.active.uv.foreach_get("vector", uv)
    uv = uv.reshape(-1, 2)
    for poly in me.polygons:  # each face onto the whole square
        idx = list(poly.loop_indices)
        lo, hi = uv[idx].min(axis=0), uv[idx].max(axis=0)
        uv[idx] = (uv[idx] - lo) / (hi - lo)
    me.uv_layers.active.uv.foreach_set("vector", uv.ravel())
    cfg = addon.sub("prt_addon.settings").check({"mode": "UNSHADOWED", "target": "TEXELS", "resolution": 32})
    job = addon.sub("operators.job.gather").check_and_gather(bpy.context, [grid], cfg, dry_run=True)
    note = " ".join(job.notes)
    assert "overlaps itself (100% of the covered texels" in note and "Add Lightmap UV" in note
    select_only(grid)
    assert bpy.ops.prt.add_lightmap_uv() == {"FINISHED"}
    cfg = addon.sub("prt_addon.settings").check({"mode": "UNSHADOWED", "target": "TEXELS", "resolution": 32,
                                                  "uv_map": "PRT Lightmap"})
    assert not addon.sub("operators.job.gather").check_and_gather(bpy.context, [grid], cfg, dry_run=True).notes


def test_a_subdivision_surface_mesh_bakes_per_texel_without_applying_it(scene, ops, texels):
    """Texels follow the evaluated mesh: the modifier stays, the base mesh keeps its vertices and
    gets no attributes, and the texels interpolated at the evaluated vertices' UVs agree with a
    per-vertex bake of the same mesh applied (a copy) within the noise and the texel size."""
    uniform_world(scene)
    monkey = add_mesh("monkey", location=(0.0, 0.0, 0.0))
    mod = monkey.modifiers.new("Subdivision", "SUBSURF")
    mod.levels = 2
    bpy.ops.object.shade_smooth()
    base = len(monkey.data.vertices)
    select_only(monkey)
    assert bpy.ops.prt.bake(mode="SHADOWED", degree=2, samples=128, target="TEXELS", resolution=512) == {"FINISHED"}
    assert len(monkey.modifiers) == 1 and len(monkey.data.vertices) == base
    assert not any(a.name.startswith("_prt_") for a in monkey.data.attributes)
    T, valid, _ = ops.read_texel_transport(monkey)
    applied = monkey.copy()
    applied.data = bpy.data.meshes.new_from_object(monkey.evaluated_get(bpy.context.evaluated_depsgraph_get()))
    applied.modifiers.clear()
    scene.collection.objects.link(applied)
    monkey.hide_render = True  # the copy alone (the same surface) shadows itself
    monkey.hide_set(True)
    select_only(applied)
    assert bpy.ops.prt.bake(mode="SHADOWED", degree=2, samples=512) == {"FINISHED"}
    Tv, meta = ops.read_transport(applied)
    me = applied.data
    uv = np.empty(len(me.loops) * 2, np.float32)
    me.uv_layers.active.uv.foreach_get("vector", uv)
    loop_vertex = np.empty(len(me.loops), np.int32)
    me.loops.foreach_get("vertex_index", loop_vertex)
    uv = uv.reshape(-1, 2)
    texel = _white(texels.sample(T.reshape(512, 512, -1), uv))
    rows = loop_vertex if meta["domain"] == "POINT" else np.arange(len(me.loops))
    vertex = _white(Tv[rows])
    # where both are fine: corners whose bilinear taps are all texels baked from the surface (not
    # points found inside geometry — the backs of the eyes see the head's inside — nor gutter)
    fine = texels.sample(valid[..., None].astype(float), uv)[:, 0] > 1 - 1e-9
    assert fine.mean() > 0.9
    texel, vertex = texel[fine], vertex[fine]
    err = np.sqrt(np.mean((texel - vertex) ** 2)) / np.sqrt(np.mean(vertex ** 2))
    print(f"texels at the vertices vs the per-vertex bake: relative RMS {err:.4f}")
    # noise of both bakes (128 and 512 rays: ≈ 0.9% and 0.5%) and the texel size (≈ 4 mm: creases and the
    # eyes' contact shadows change across a few texels)
    assert err <= 0.03


def _seam_sides(me, smooth=0.9):
    """For every UV seam edge on a smooth surface (two faces whose normals agree to ``smooth``,
    different UVs at its ends): the UVs along it seen from each side → two (E·9, 2) arrays (9
    points inside each edge). Creases (a cylinder's rim) are left out: their sides differ."""
    uv = np.empty(len(me.loops) * 2, np.float32)
    me.uv_layers.active.uv.foreach_get("vector", uv)
    uv = uv.reshape(-1, 2).astype(np.float64)
    sides = {}
    for poly in me.polygons:
        loops = list(poly.loop_indices)
        for a, b in zip(loops, loops[1:] + loops[:1]):
            va, vb = me.loops[a].vertex_index, me.loops[b].vertex_index
            key, ends = ((va, vb), (uv[a], uv[b])) if va < vb else ((vb, va), (uv[b], uv[a]))
            sides.setdefault(key, []).append((ends, np.array(poly.normal)))
    t = np.linspace(0.1, 0.9, 9)[:, None]
    one, two = [], []
    for pair in sides.values():
        if len(pair) != 2 or np.allclose(pair[0][0], pair[1][0], atol=1e-6) or pair[0][1] @ pair[1][1] < smooth:
            continue
        (a0, b0), (a1, b1) = pair[0][0], pair[1][0]
        one.append((1 - t) * a0 + t * b0)
        two.append((1 - t) * a1 + t * b1)
    return np.concatenate(one), np.concatenate(two)


@pytest.mark.parametrize("kind", ["cylinder", "cube"])
def test_both_sides_of_every_uv_seam_agree(scene, ops, texels, addon, bundled_hdri, kind):
    """Shading read from the two sides of each UV seam (smooth shading: one normal along the
    edge) agrees to ≤ 1% of the mean, under the forest light and the shadow of a floor."""
    from bpy_scenes import image_world

    image_world(scene, bundled_hdri("forest"))
    bpy.ops.prt.project_world()
    add_mesh("plane", size=8.0)
    if kind == "cube":  # a rounded cube: the default cube's seams, on a smooth surface
        obj = add_mesh("cube", location=(0.0, 0.0, 1.2))
        obj.modifiers.new("Subdivision", "SUBSURF").levels = 3
    else:
        obj = add_mesh("cylinder", vertices=48, location=(0.0, 0.0, 1.0))
    bpy.ops.object.shade_smooth()
    select_only(obj)
    R = 128
    assert bpy.ops.prt.bake(mode="SHADOWED", degree=2, samples=256, target="TEXELS", resolution=R) == {"FINISHED"}
    T, valid, _ = ops.read_texel_transport(obj)
    light = addon.sub("operators.show.light_state").current_light(scene, 9)
    evaluated = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
    one, two = _seam_sides(evaluated.to_mesh())
    evaluated.to_mesh_clear()
    shade = [texels.sample(T.reshape(R, R, -1), uv) @ light[:, 1] for uv in (one, two)]
    mean = float(np.mean(texels.sample(T.reshape(R, R, -1), np.argwhere(valid)[:, ::-1] / R + 0.5 / R)
                         @ light[:, 1]))
    gap = np.abs(shade[0] - shade[1]) / mean
    print(f"{kind}: {one.shape[0]} seam points, largest gap {gap.max():.2e} of the mean, median {np.median(gap):.2e}")
    assert gap.max() <= 0.01


def test_an_interreflected_texel_floor_gathers_light_bounced_by_the_object_on_it(scene, ops):
    """Interreflected per texel: each texel point gathers from the bounce solution at the
    vertices. A red box on a white floor under a uniform white sky: the floor next to the box
    gets red light (its red channel exceeds blue there), far from it the floor is grey, and a
    point of the open floor stays within its albedo."""
    uniform_world(scene)
    plane = add_mesh("plane", size=6.0)
    box = add_mesh("cube", size=1.0, location=(0.0, 0.0, 0.5))
    for obj, colour in ((plane, (0.8, 0.8, 0.8)), (box, (0.9, 0.1, 0.1))):
        mat = bpy.data.materials.new(obj.name)
        mat.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (*colour, 1.0)
        obj.data.materials.append(mat)
    select_only(plane)
    R = 48
    assert bpy.ops.prt.bake(mode="INTERREFLECTED", degree=2, samples=256, bounces=2, target="TEXELS",
                            resolution=R) == {"FINISHED"}
    T, valid, meta = ops.read_texel_transport(plane)
    assert T.shape == (R, R, 9, 3) and meta["rgb"]
    white = WHITE_L00 * T[..., 0, :]  # (R, R, 3) shading under the white sky
    x, y = _plane_xy(R, 6.0)
    near = valid & (np.maximum(np.abs(x), np.abs(y)) > 0.55) & (np.maximum(np.abs(x), np.abs(y)) < 0.8)
    far = valid & (np.maximum(np.abs(x), np.abs(y)) > 2.5)
    red_excess = white[..., 0] - white[..., 2]
    print(f"red - blue next to the box {red_excess[near].mean():.4f}, far {red_excess[far].mean():.4f}")
    assert red_excess[near].mean() > 0.01
    assert abs(red_excess[far].mean()) < 0.3 * red_excess[near].mean()
    assert white.max() <= 0.8 + 1e-3  # nothing above the sky's albedo-weighted light


def test_store_in_auto_gives_the_coarse_floor_texels_and_suzanne_vertices(scene, ops, addon):
    """Store In: Auto — Suzanne over a 4-vertex floor: the floor's faces (8.5 m) are far larger
    than Suzanne's distance to it, so it is baked per texel; Suzanne's own faces are small:
    vertices. The plan says why for each."""
    uniform_world(scene)
    plane = add_mesh("plane", size=6.0)
    monkey = add_mesh("monkey", location=(0.0, 0.0, 1.0))
    select_only(plane, monkey)
    cfg = addon.sub("prt_addon.settings").check({"mode": "SHADOWED", "target": "AUTO", "resolution": 32,
                                                  "samples": 32})
    job = addon.sub("operators.job.gather").check_and_gather(bpy.context, [plane, monkey], cfg, dry_run=True)
    said = "\n".join(job.notes)
    assert "'Plane': faces" in said and "texels (its vertices are too far apart" in said
    assert "'Suzanne': faces" in said and "vertices (they are close enough" in said
    assert bpy.ops.prt.bake(mode="SHADOWED", degree=2, samples=32, target="AUTO", resolution=32) == {"FINISHED"}
    T, valid, _ = ops.read_texel_transport(plane)
    assert _white(T).min() < 0.8  # Suzanne's shadow on the floor's texels
    assert ops.read_transport(monkey)[1]["domain"] == "CORNER"  # flat Suzanne: per face corner
    assert "prt_bake" not in plane.data and "prt_texel_bake" not in monkey.data


def test_texel_bakes_export_as_exr_with_their_layout(scene, ops, texels, tmp_path):
    import json

    import OpenImageIO as oiio

    uniform_world(scene)
    plane = add_mesh("plane", size=2.0)
    add_mesh("cube", size=0.5, location=(0, 0, 0.6))
    select_only(plane)
    assert bpy.ops.prt.bake(mode="SHADOWED", degree=3, samples=32, target="TEXELS", resolution=20) == {"FINISHED"}
    assert bpy.ops.prt.export_texels(directory=str(tmp_path)) == {"FINISHED"}
    inp = oiio.ImageInput.open(str(tmp_path / "Plane.exr"))
    spec = inp.spec()
    data = np.asarray(inp.read_image(0, 0, 0, 4, oiio.FLOAT))[::-1]  # back to Blender's bottom-up rows
    inp.close()
    meta = json.loads(spec.getattribute("prt:meta"))
    assert spec.getattribute("prt:layout") == "float4-atlas-v1" and spec.getattribute("prt:resolution") == 20
    atlas = texels.Atlas(20, 20, texels.stream_floats(16, False))
    assert spec.getattribute("prt:tiles") == "{}x{}".format(*atlas.grid) and meta["degree"] == 3
    values = atlas.unpack(data)  # a reader with the documented layout gets the bake back
    T, valid, _ = ops.read_texel_transport(plane)
    assert np.array_equal(values[..., :-1].reshape(20, 20, 16), T) and np.array_equal(values[..., -1] > 0.5, valid)


def test_the_active_object_panel_describes_a_texel_bake_and_when_it_is_out_of_date(scene, addon):
    class Layout:
        def __init__(self, log):
            self.log = log

        def box(self):
            return self

        def label(self, text="", icon="NONE"):
            self.log.append(text)

    uniform_world(scene)
    plane = add_mesh("plane", size=2.0)
    cube = add_mesh("cube", size=0.5, location=(0, 0, 0.6))
    select_only(plane)
    assert bpy.ops.prt.bake(mode="SHADOWED", degree=2, samples=16, target="TEXELS", resolution=16) == {"FINISHED"}
    panels = addon.sub("panels")
    log = []
    panels._bake_info(Layout(log), bpy.context, plane)
    assert any("stored in 16² texels (UV map 'UVMap')" in t for t in log)
    assert not any("out of date" in t for t in log)
    cube.location.z += 0.3  # what shadows it moved
    bpy.context.view_layer.update()
    log.clear()
    panels._bake_info(Layout(log), bpy.context, plane)
    assert any("out of date" in t for t in log)


def test_a_prt_copy_assigned_to_another_object_is_repointed_at_that_objects_bake(scene):
    """The demo's bug: a floor given another object's PRT material copy stayed on that object's
    bake (black, or the wrong image). Now Use PRT in Renders gives it its own copy (the first
    object keeps its own), or re-points a copy only it uses."""
    uniform_world(scene)
    a = add_mesh("plane", size=2.0, location=(-3, 0, 0))
    b = add_mesh("plane", size=2.0, location=(3, 0, 0))
    paint = bpy.data.materials.new("Paint")
    a.data.materials.append(paint)
    for obj in (a, b):
        select_only(obj)
        assert bpy.ops.prt.bake(mode="UNSHADOWED", target="TEXELS", resolution=8) == {"FINISHED"}
    select_only(a)
    assert bpy.ops.prt.assign_shading() == {"FINISHED"}
    copy = a.material_slots[0].material
    b.data.materials.append(copy)  # the user drags A's PRT copy onto B
    select_only(b)
    assert bpy.ops.prt.assign_shading() == {"FINISHED"}
    mine = b.material_slots[0].material
    assert mine is not copy and mine.node_tree.nodes["PRT Texels"].node_tree.name == "PRT Texels Plane.001"
    assert copy.node_tree.nodes["PRT Texels"].node_tree.name == "PRT Texels Plane"  # A's is untouched
    b.material_slots[0].material = copy  # now only B uses A's old copy
    a.material_slots[0].material = paint
    assert bpy.ops.prt.assign_shading() == {"FINISHED"}
    assert b.material_slots[0].material is copy
    assert copy.node_tree.nodes["PRT Texels"].node_tree.name == "PRT Texels Plane.001"


def test_the_last_bake_log_shows_the_texel_bake_and_copies_it_to_text(scene):
    uniform_world(scene)
    plane = add_mesh("plane", size=2.0)
    add_mesh("cube", size=0.5, location=(0, 0, 0.6))
    select_only(plane)
    assert bpy.ops.prt.bake(mode="SHADOWED", degree=2, samples=16, target="TEXELS", resolution=16) == {"FINISHED"}
    assert bpy.ops.prt.copy_bake_log() == {"FINISHED"}
    text = bpy.data.texts["PRT Bake log Plane"].as_string()
    assert "stored in 16² texels (UV map 'UVMap')" in text and "Plane:" in text


def test_a_mirrored_texel_receiver_under_an_instanced_occluder_bakes_like_its_mirror_image(scene, ops):
    """Built as artists build scenes: the floor mirrored (scale −1 on x), the occluder a collection
    instance. Every texel stays valid and at most 1, the floor mostly open (a wrong winding or
    normal would turn texels black or invalid), the instance casts its shadow, and the texels equal those of the
    unmirrored floor under the mirrored occluder, within the sampling noise."""
    uniform_world(scene)
    box = add_mesh("cube", size=0.6, location=(0.0, 0.0, 0.0))
    holder = bpy.data.collections.new("Box")
    holder.objects.link(box)
    scene.collection.objects.unlink(box)
    floors = []
    for mirrored, x in ((True, 0.4), (False, -0.4)):
        plane = add_mesh("plane", size=3.0)
        plane.scale.x = -1.0 if mirrored else 1.0
        inst = bpy.data.objects.new("Box instance", None)
        inst.instance_type, inst.instance_collection = "COLLECTION", holder
        inst.location = (x, 0.2, 0.7)
        scene.collection.objects.link(inst)
        select_only(plane)
        assert bpy.ops.prt.bake(mode="SHADOWED", degree=2, samples=256, target="TEXELS", resolution=32,
                                occluders="VISIBLE") == {"FINISHED"}
        T, valid, _ = ops.read_texel_transport(plane)
        assert valid.all()  # no texel mistaken for one inside geometry
        floors.append(_white(T))
        bpy.data.objects.remove(inst)
        plane.hide_set(True)
        plane.hide_render = True
    mirrored, plain = floors
    assert mirrored.max() <= 1.0 + 1e-4 and mirrored.mean() > 0.9 and mirrored.min() < 0.8
    diff = np.sqrt(np.mean((mirrored - plain) ** 2)) / np.sqrt(np.mean(plain ** 2))
    print(f"mirrored vs plain floor: relative RMS {diff:.4f}")
    assert diff <= 0.02  # two independent 256-ray estimates of the same texels (≈ 0.5% each)
