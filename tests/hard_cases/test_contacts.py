"""Contacts and visibility, built as artists build scenes, against Cycles (issue 33).

Objects rest exactly on floors, walls stand on grid lines, boxes touch, decals lie on walls: the
bake points then lie *on* other surfaces (``prt_addon.contacts`` decides those hits exactly,
``prt_addon.raytrace`` states where rays start). Each case is compared with a Cycles DIFFUSE
bake of the same scene (no COLOR pass: irradiance/π, the quantity a white-sky PRT bake shades
to), under a uniform white World. Values compared are means over the named vertices, so the
tolerance is the two estimators' noise on such a mean (Cycles at 256 spp, ours at 1024 rays:
≈ 0.01 each on a half-lit vertex, the mean of ≥ 4 vertices within 0.02) unless a case says more.
"""

import bpy
import numpy as np
import pytest
from bpy_scenes import add_mesh, cycles_image_bake, cycles_vertex_bake, in_new_collection, select_only, uniform_world

pytestmark = pytest.mark.slow

WHITE_00 = 2.0 * np.sqrt(np.pi)  # a unit white sky's first coefficient
NOISE = 0.02  # the module's tolerance on a mean over the compared vertices


def white(T) -> np.ndarray:
    """Shading of transport rows under a unit white sky (mono; RGB: mean over colour)."""
    T = np.asarray(T)
    return T[:, 0] * WHITE_00 if T.ndim == 2 else (T[:, 0, :] * WHITE_00).mean(axis=1)


@pytest.fixture
def lit(scene, addon):
    uniform_world(scene)
    bpy.ops.prt.project_world()
    return scene


@pytest.fixture
def read(addon):
    return addon.sub("operators").read_transport


def _white_material(*objs, albedo=0.8):
    mat = bpy.data.materials.new("White")
    bsdf = mat.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = (albedo, albedo, albedo, 1.0)
    bsdf.inputs["Roughness"].default_value = 1.0
    bsdf.inputs["Specular IOR Level"].default_value = 0.0
    for o in objs:
        o.data.materials.append(mat)


def _world_verts(obj) -> np.ndarray:
    m = np.array(obj.matrix_world)
    v = np.array([tuple(x.co) for x in obj.data.vertices])
    return v @ m[:3, :3].T + m[:3, 3]


def _compare(name, ours, ref, rows, tol=NOISE):
    a, b = float(np.mean(ours[rows])), float(np.mean(ref[rows]))
    print(f"{name}: PRT {a:.4f}, Cycles {b:.4f} over {int(np.count_nonzero(rows))} vertices")
    assert np.count_nonzero(rows) >= 1
    assert abs(a - b) <= tol, (name, a, b)
    return a, b


def _resting_sphere():
    floor = add_mesh("plane", size=8)
    sphere = add_mesh("uv_sphere", radius=1.0, location=(0, 0, 1.0), segments=32, ring_count=16)
    bpy.ops.object.shade_smooth()
    _white_material(floor, sphere)
    return floor, sphere


@pytest.mark.parametrize("mode, bounced", [("SHADOWED", False), ("GLOSSY", False), ("GLOSSY", True)])
def test_c01_a_sphere_resting_on_a_floor_is_dark_where_it_touches(lit, read, mode, bounced):
    """C01: the lowest vertex of a smooth sphere resting on a floor (normal straight down, on the
    floor) bakes 0 as in Cycles — it baked 1.000 (its ray origins went through the floor) — and
    its lower cap agrees with Cycles; GLOSSY: its diffuse part, from the same rays — with the
    floor's bounced light (issue 40) against Cycles' direct and indirect light (3 bounces each):
    the white floor fills the cap (0.46 where direct light gives 0.085), the contact stays dark."""
    floor, sphere = _resting_sphere()
    ref = cycles_vertex_bake(lit, sphere, {"DIRECT", "INDIRECT"} if bounced else {"DIRECT"}, 256)[:, 0]
    select_only(sphere)
    bpy.ops.prt.bake(mode=mode, samples=1024, glossy_bounces=bounced, bounces=3)  # as many as Cycles'
    ours = white(read(sphere, part="diffuse")[0] if mode == "GLOSSY" else read(sphere)[0])
    z = _world_verts(sphere)[:, 2]
    bottom = int(np.argmin(z))
    # Cycles' indirect light at the contact vertex: its faces' corners see a sliver of lit floor
    # (measured 0.0125 at 256 spp; direct light < 0.01)
    assert abs(z[bottom]) < 1e-6 and ours[bottom] == 0.0 and ref[bottom] < (0.02 if bounced else 0.01)
    # the cap's rings: Cycles shades a 32×16 sphere per face corner (its terminator), up to 0.03
    # off the smooth surface's value on these coarse faces — the tolerance adds that
    _compare(f"{mode}{' bounced' if bounced else ''} sphere cap", ours, ref, (z > 1e-6) & (z < 0.3), tol=NOISE + 0.03)


def test_c02_interreflection_does_not_pour_light_into_contact_shadows(lit, read):
    """C02: a torus resting on a gridded floor, both baked INTERREFLECTED: the floor's
    contact-ring vertices agree with Cycles direct + indirect (they read 0.65 where Cycles gives
    0.05: the torus's lowest ring saw the sky through the floor and passed it on)."""
    floor = add_mesh("grid", x_subdivisions=40, y_subdivisions=40, size=4)
    torus = add_mesh("torus", major_radius=1.0, minor_radius=0.25, location=(0, 0, 0.25))
    bpy.ops.object.shade_smooth()
    _white_material(floor, torus)
    ref = cycles_vertex_bake(lit, floor, {"DIRECT", "INDIRECT"}, 256)[:, 0]
    select_only(floor, torus)
    bpy.ops.prt.bake(mode="INTERREFLECTED", samples=1024, bounces=3)
    ours = white(read(floor)[0]) / 0.8  # our RGB transport carries the floor's albedo
    r = np.hypot(*_world_verts(floor)[:, :2].T)
    # the torus's bounce light rides on its vertices, linear across its faces: in this 6 cm band,
    # where its radiance rises from 0 at the contact ring to its value one ring (30°) up, that
    # adds up to 0.03 to the floor (measured 0.020) on top of the noise
    _compare("contact ring (|r − 1| < 0.06)", ours, ref, np.abs(r - 1.0) < 0.06, tol=0.03)
    _compare("under the tube (|r − 1| < 0.2)", ours, ref, np.abs(r - 1.0) < 0.2)


def test_c03_a_texel_floor_keeps_the_contact_shadow_of_a_resting_torus(lit, addon):
    """C03: a torus resting on a 4-vertex floor baked per texel, INTERREFLECTED (the floor alone):
    the contact ring's texels agree with Cycles' image bake (they read 0.77, Cycles 0.04)."""
    floor = add_mesh("plane", size=4)
    torus = add_mesh("torus", major_radius=1.0, minor_radius=0.25, location=(0, 0, 0.25))
    bpy.ops.object.shade_smooth()
    _white_material(floor, torus)
    R = 128
    ref, _ = cycles_image_bake(lit, floor, {"DIRECT", "INDIRECT"}, 256, R)
    select_only(floor)
    bpy.ops.prt.bake(mode="INTERREFLECTED", samples=512, bounces=3, target="TEXELS", resolution=R)
    T, valid, _ = addon.sub("operators").read_texel_transport(floor)
    ours = (T[..., 0, :] * WHITE_00).mean(axis=-1) / 0.8
    uv = (np.arange(R) + 0.5) / R
    x, y = np.meshgrid(4 * uv - 2, 4 * uv - 2)  # the plane's UVs span it
    ring = valid & (np.abs(np.hypot(x, y) - 1.0) < 0.08)
    _compare("texel contact ring", ours.ravel(), ref.mean(axis=2).ravel(), ring.ravel())


@pytest.mark.parametrize("sink", [0.0, 1e-3])
def test_c04_a_box_resting_on_or_sunk_into_a_floor(lit, read, sink):
    """C04: a box resting on a gridded floor, or sunk 1 mm into it: the floor around its foot
    agrees with Cycles (the vertices under it are hidden; rays from inside the box see its back
    faces, which block)."""
    floor = add_mesh("grid", x_subdivisions=21, y_subdivisions=21, size=4)
    box = add_mesh("cube", size=1.0, location=(0.05, 0.05, 0.5 - sink))
    _white_material(floor, box)
    ref = cycles_vertex_bake(lit, floor, {"DIRECT"}, 256)[:, 0]
    select_only(floor)
    bpy.ops.prt.bake(mode="SHADOWED", samples=1024)
    ours = white(read(floor)[0])
    v = _world_verts(floor)
    reach = np.maximum(np.abs(v[:, 0] - 0.05), np.abs(v[:, 1] - 0.05))  # from the box's axis
    _compare(f"floor around the box's foot (sunk {sink})", ours, ref, (reach > 0.5) & (reach < 0.8))


def test_c05_a_wall_standing_on_a_grid_line_draws_no_black_line(lit, read):
    """C05: a box wall whose face lies exactly in the plane of a floor grid's vertex row: those
    vertices bake the value just outside the wall (0.000 before: a black line). Cycles itself,
    at an exact coincidence, starts half of its rays inside the box (0.25); so the reference is
    the same scene with the wall 0.1 mm back — the limit from outside, where the row is seen."""
    floor = add_mesh("grid", x_subdivisions=8, y_subdivisions=8, size=8)  # a vertex row at x = 0
    wall = add_mesh("cube", size=1.0, location=(-0.5, 0.0, 0.5))
    row = (np.abs(_world_verts(floor)[:, 0]) < 1e-9) & (np.abs(_world_verts(floor)[:, 1]) < 0.45)
    select_only(floor)
    bpy.ops.prt.bake(mode="SHADOWED", samples=1024)
    ours = white(read(floor)[0])
    wall.location.x = -0.5 - 1e-4
    ref = cycles_vertex_bake(lit, floor, {"DIRECT"}, 256)[:, 0]
    _compare("floor row on the wall's plane", ours, ref, row, tol=0.03)  # one vertex: its own noise
    assert ours[row].min() > 0.4


def test_c06_touching_boxes_darken_each_others_faces_and_a_decal_stays_lit(lit, read):
    """C06: two boxes side by side share a face plane: each corner of the shared face sees the
    other box over exactly a quarter of its hemisphere (by symmetry: 0.75 under a white sky; the
    face would be 0 inside); a decal plane lying exactly on a wall, facing out, is lit as it is
    just in front of the wall. (Cycles bakes an exactly coplanar decal black: its rays start on
    the wall; the reference is the decal 0.1 mm in front, the value it renders there.)"""
    a = add_mesh("cube", size=1.0, location=(0, 0, 0.5))
    add_mesh("cube", size=1.0, location=(1.0, 0, 0.5))
    decal = add_mesh("plane", size=0.5, location=(1.5, 0, 0.5), rotation=(0, np.pi / 2, 0))
    _white_material(*bpy.data.objects)
    decal.location.x += 1e-4
    bpy.context.view_layer.update()
    ref_decal = cycles_vertex_bake(lit, decal, {"DIRECT"}, 256)[:, 0]
    decal.location.x -= 1e-4
    bpy.context.view_layer.update()
    select_only(a, decal)
    bpy.ops.prt.bake(mode="SHADOWED", samples=1024)
    T, meta = read(a)
    assert meta["domain"] == "CORNER"  # a flat cube: per face corner
    corner_face = np.repeat(np.arange(len(a.data.polygons)), [len(p.vertices) for p in a.data.polygons])
    shared = np.array([tuple(p.normal) for p in a.data.polygons])[corner_face][:, 0] > 0.9  # the +X face
    assert abs(white(T)[shared].mean() - 0.75) <= 0.01  # 1024 QMC rays per node
    _compare("decal on the wall", white(read(decal)[0]), ref_decal, np.ones(len(decal.data.vertices), bool))


# ----------------------------------------------------------------------------------- visibility
def _floor_under(occluder_factory, lit, read, world=None):
    """A gridded floor under a cube made by ``occluder_factory``: (PRT, Cycles) under it."""
    floor = add_mesh("grid", x_subdivisions=9, y_subdivisions=9, size=4)
    occluder_factory()
    bpy.context.view_layer.update()
    ref = cycles_vertex_bake(lit, floor, {"DIRECT"}, 256)[:, 0]
    select_only(floor)
    bpy.ops.prt.bake(mode="SHADOWED", samples=1024)
    v = _world_verts(floor)
    under = (np.abs(v[:, 0]) < 0.3) & (np.abs(v[:, 1]) < 0.3)
    return white(read(floor)[0]), ref, under


def _cube_over(**settings):
    def make():
        cube = add_mesh("cube", size=1.0, location=(0, 0, 0.7))
        cube.name = "Occ"
        for key, value in settings.items():
            setattr(cube, key, value)
        return cube
    return make


@pytest.mark.parametrize("case", ["eye", "viewport", "collection hidden", "collection disabled in renders",
                                  "diffuse rays off"])
def test_v01_visibility_is_what_renders_see(lit, read, case):
    """V01: objects hidden only in the viewport still shadow (as renders show them: it baked
    1.000 under a hidden cube, Cycles 0.33); a collection disabled in renders does not; an object
    invisible to diffuse rays does not (Cycles: the sky through it)."""
    def make():
        if case.startswith("collection"):
            coll = in_new_collection(_cube_over()(), "Props")
            if case == "collection hidden":
                bpy.context.view_layer.layer_collection.children["Props"].hide_viewport = True
            else:
                coll.hide_render = True
        elif case == "eye":
            _cube_over()().hide_set(True)
        elif case == "viewport":
            _cube_over(hide_viewport=True)()
        else:
            _cube_over(visible_diffuse=False)()
    ours, ref, under = _floor_under(make, lit, read)
    _compare(f"under a cube ({case})", ours, ref, under)


def test_v02_shadow_rays_off_leaves_the_environment_light(lit, read, bundled_hdri):
    """V02: with an occluder's Shadow ray visibility off, Cycles has no single answer: under a
    uniform World it finds the object with its diffuse rays (as dark as a visible cube), under an
    HDRI its shadow rays pass and its diffuse rays do not, and the result lies between the blocked
    and the open value. The rule (an object blocks environment light only when visible to diffuse
    *and* shadow rays) gives the open transport, exactly; the test shows Cycles both ways."""
    from bpy_scenes import image_world

    floor = add_mesh("grid", x_subdivisions=9, y_subdivisions=9, size=4)
    v = _world_verts(floor)
    under = (np.abs(v[:, 0]) < 0.3) & (np.abs(v[:, 1]) < 0.3)

    def cycles(**cube):
        if "Occ" in bpy.data.objects:
            bpy.data.objects.remove(bpy.data.objects["Occ"])
        if cube.pop("present", True):
            _cube_over(**cube)()
        bpy.context.view_layer.update()
        return float(cycles_vertex_bake(lit, floor, {"DIRECT"}, 256)[under, 0].mean())

    uniform = cycles(visible_shadow=False), cycles()
    image_world(lit, bundled_hdri("forest"))
    hdri = cycles(visible_shadow=False), cycles(), cycles(present=False)
    print(f"Cycles, shadow rays off / visible / no cube: uniform {uniform[0]:.3f} / {uniform[1]:.3f}; "
          f"forest {hdri[0]:.3f} / {hdri[1]:.3f} / {hdri[2]:.3f}")
    assert abs(uniform[0] - uniform[1]) <= NOISE  # uniform World: as if the cube were visible
    assert hdri[1] + 0.05 < hdri[0] < hdri[2] - 0.05  # HDRI: neither blocked nor open
    _cube_over(visible_shadow=False)()
    select_only(floor)
    bpy.ops.prt.bake(mode="SHADOWED", samples=256)
    assert np.allclose(white(read(floor)[0]), 1.0, atol=1e-6)  # nothing blocks: the open transport


def test_v03_point_clouds_shadow_and_curves_are_traced_once(lit, read, addon):
    """V03: a Mesh to Points object shadows like Cycles' spheres (it cast nothing: 1.000 where
    Cycles gives 0.80); a curve with a bevel is one occluder, not two (its rays were traced twice)."""
    def points():
        grid = add_mesh("grid", x_subdivisions=6, y_subdivisions=6, size=0.8, location=(0, 0, 0.6))
        tree = bpy.data.node_groups.new("To Points", "GeometryNodeTree")
        tree.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
        tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
        g_in, g_out = tree.nodes.new("NodeGroupInput"), tree.nodes.new("NodeGroupOutput")
        to_points = tree.nodes.new("GeometryNodeMeshToPoints")
        to_points.inputs["Radius"].default_value = 0.08
        tree.links.new(g_in.outputs[0], to_points.inputs["Mesh"])
        tree.links.new(to_points.outputs[0], g_out.inputs[0])
        grid.modifiers.new("Points", "NODES").node_group = tree
    ours, ref, under = _floor_under(points, lit, read)
    # Cycles renders exact spheres, PRT an icosahedron of the same mean silhouette per point
    _compare("under a point cloud", ours, ref, under, tol=0.04)
    assert ours[under].mean() < 0.95
    bpy.ops.curve.primitive_bezier_curve_add(location=(0, 0, 2))
    curve = bpy.context.active_object
    curve.name = "Occ curve"
    curve.data.bevel_depth = 0.1
    floor = bpy.data.objects["Grid"]
    cfg = addon.sub("prt_addon.settings").check(dict(mode="SHADOWED"))
    job = addon.sub("operators.job.gather").check_and_gather(bpy.context, [floor], cfg, dry_run=True)
    names = sorted(s.name for s in job.sources)
    assert names.count("Occ curve") == 1 and not [n for n in names if n.startswith("Occ curve ›")], names


def test_c07_reuse_on_a_fine_floor_under_a_mirrored_bevelled_box(lit, read, capsys):
    """C07: *Reuse Between Vertices* as artists build the scene: a box with a Bevel modifier,
    mirrored (scale x −1), resting on a finely gridded floor (6,561 vertices: reuse runs), the
    floor baked at 512 samples, the box casting its bevelled shadow. The bake predicts floor
    vertices and says so; at the box's foot (the contact shadow, traced) and over the whole floor
    it agrees with the same bake traced in full within the module's noise; the box's modifier
    stays, unapplied."""
    floor = add_mesh("grid", x_subdivisions=80, y_subdivisions=80, size=4)
    box = add_mesh("cube", size=1.0, location=(0.05, 0.05, 0.5))
    box.scale.x = -1.0
    bevel = box.modifiers.new("Bevel", "BEVEL")
    bevel.width = 0.05
    _white_material(floor, box)
    select_only(floor)
    capsys.readouterr()
    bpy.ops.prt.bake(mode="SHADOWED", samples=512, spatial_reuse=True)
    reused = white(read(floor)[0])
    assert "predicted from their neighbours" in capsys.readouterr().out
    bpy.ops.prt.bake(mode="SHADOWED", samples=512, spatial_reuse=False)
    traced = white(read(floor)[0])
    v = _world_verts(floor)
    reach = np.maximum(np.abs(v[:, 0] - 0.05), np.abs(v[:, 1] - 0.05))
    _compare("floor at the box's foot, reuse against traced", reused, traced, (reach > 0.5) & (reach < 0.6))
    assert np.sqrt(np.mean((reused - traced) ** 2)) < NOISE
    assert [m.name for m in box.modifiers] == ["Bevel"] and len(box.data.vertices) == 8

