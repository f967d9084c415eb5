"""Generated scenes: random artist-style scenes × random operation sequences, invariants after
every step (issue 34) — the cases no test names.

Scenes: a floor and up to three props (grid, cube, sphere, Suzanne) resting on it or floating,
with random rotations and (negative, non-uniform) scales, parents, a Limit Location constraint,
a Subdivision (enabled or not), shape keys, one or two materials, a second UV map,
render-disabled props; a posed armature deforming a prop; a collection instance (its collection
excluded), vertex instances, geometry-nodes instances (Instance on Points), a bevelled curve,
extruded text or a Mesh to Points object above the floor; a prop hidden through its
collection (excluded, or off in renders) or without shadow rays. Operations: bake (each mode;
vertices or texels, with Add Lightmap UV; with Apply Modifiers; linked meshes made single-user;
glossy with its matrices compressed, glossy per texel),
Use PRT in Renders, Restore, Clear, duplicate and duplicate linked, join, separate, rename, an
edit, apply transforms, save and reopen, add-on disable and enable. Invariants after each step:

(a) what the user made — every material's node tree, custom properties, non-PRT attributes
    (bytes), UV maps, shape keys, modifiers and names — is as it was, but for what the operation
    documents (PRT's own attributes, properties, copies and images; Add Lightmap UV's map; the
    modifiers Apply Modifiers applies, where B28 and B29 test what stays — its refusals are
    checked here too; the single-user copies a bake makes of shared meshes);
(b) a bake equals the bake of the same scene frozen by hand (rig, parents and transforms applied
    into the meshes, instances made real) — :func:`test_generated_bakes_equal_the_same_geometry_built_by_hand`;
(c) a refusal is one line naming an object and leaves the file unchanged;
(d) every baked value is finite, and a bake that cannot be read says why in one line;
(e) save and reopen, and the add-on disabled and enabled, read back the same bits;
(f) what cannot change the light (rename, save and reopen, disable and enable, shading, restore)
    makes no bake out of date, and no out-of-date bake up to date (its reasons the same, the
    objects they name aside: a rename renames them).

A fixed, derandomised corpus runs in ``make test`` (bounded, clock-free, small meshes and sample
counts); ``make fuzz`` runs many more examples (``PRT_FUZZ_EXAMPLES``), and with ``PRT_FUZZ_SEED``
new scenes drawn from that seed. What it found is named in H71–H76 (a renamed caster made bakes
stale; faceless meshes in the selection stopped bakes and Add Lightmap UV; a caster duplicated in
place, both renamed, made the bake up to date; an older texel bake's light image made outside a
guarded change; a join with a corner bake called "damage"; a renamed edited bake shadowed by
itself).
"""

import os
import re

import bpy
import hypothesis
import numpy as np
from bpy_scenes import add_mesh, file_state, in_new_collection, new_material, select_only, uniform_world
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

EXAMPLES = int(os.environ.get("PRT_FUZZ_EXAMPLES", "12"))
# the fixed corpus, unless PRT_FUZZ_SEED asks for new scenes (``PRT_FUZZ_SEED=7 make fuzz``: what found H73–H76)
SEED = os.environ.get("PRT_FUZZ_SEED")
DERANDOMIZE = SEED is None
SEEDED = hypothesis.seed(int(SEED)) if SEED else (lambda test: test)
PROP = st.fixed_dictionaries({
    "kind": st.sampled_from(["grid", "cube", "uv_sphere", "monkey"]),
    "x": st.floats(-2, 2), "rest": st.booleans(), "turn": st.floats(-3.2, 3.2),
    "scale": st.tuples(st.sampled_from([-1.0, 1.0]), st.floats(0.5, 1.5), st.floats(0.5, 1.5)),
    "subsurf": st.sampled_from([None, "on", "off"]), "shape_key": st.booleans(), "materials": st.integers(0, 2),
    "second_uv": st.booleans(), "hide_render": st.booleans(), "parented": st.booleans(),
    "constrained": st.booleans(),
})
EXTRAS = st.fixed_dictionaries({
    "rig": st.booleans(),  # the first prop deformed by a posed armature (a deform modifier every fix keeps)
    "occluder": st.sampled_from([None, "collection instance", "vertex instances", "geometry nodes instances",
                                 "curve", "text", "points"]),
    "hidden": st.sampled_from([None, "collection hidden in renders", "collection excluded", "no shadow rays"]),
})
OPS = st.lists(st.sampled_from(["bake shadowed", "bake interreflected", "bake glossy", "bake glossy compressed",
                                "bake texels", "bake glossy texels",
                                "bake applying modifiers", "shade", "restore", "clear", "duplicate",
                                "duplicate linked", "join", "separate", "rename", "edit", "apply transforms",
                                "save and reopen", "disable and enable"]),
               min_size=2, max_size=6)


def _prop(spec, floor, i):
    obj = add_mesh(spec["kind"], location=(spec["x"], 1.2 * i, 0.6))
    obj.name = f"Prop {i}"
    obj.rotation_euler = (0.0, 0.0, spec["turn"])
    obj.scale = spec["scale"]
    bpy.context.view_layer.update()
    if spec["rest"]:  # snapped onto the floor, as artists place things
        lowest = min((obj.matrix_world @ v.co).z for v in obj.data.vertices)
        obj.location.z -= lowest
    if spec["subsurf"]:
        obj.modifiers.new("Subdivision", "SUBSURF").show_viewport = spec["subsurf"] == "on"
    if spec["shape_key"]:
        obj.shape_key_add(name="Basis")
        obj.shape_key_add(name="Key").value = 0.3
    for k in range(spec["materials"]):
        obj.data.materials.append(new_material(f"Prop {i} material {k}"))
    if spec["second_uv"]:
        obj.data.uv_layers.new(name="Second")
    obj.hide_render = spec["hide_render"]
    obj["artist_note"] = f"prop {i}"
    if spec["parented"]:
        obj.parent = floor
    if spec.get("constrained"):  # a constraint moves it: the bake reads where it is, not its location
        limit = obj.constraints.new("LIMIT_LOCATION")
        limit.use_min_z, limit.min_z = True, 0.9
    return obj


def _rig(obj):
    """A one-bone armature deforming ``obj`` (every vertex weighted to it), posed a little."""
    arm = bpy.data.objects.new("Rig", bpy.data.armatures.new("Rig"))
    bpy.context.collection.objects.link(arm)
    arm.location = obj.location
    bpy.context.view_layer.objects.active = arm
    bpy.ops.object.mode_set(mode="EDIT")
    bone = arm.data.edit_bones.new("Bone")
    bone.head, bone.tail = (0.0, 0.0, 0.0), (0.0, 0.0, 1.0)
    bpy.ops.object.mode_set(mode="OBJECT")
    group = obj.vertex_groups.new(name="Bone")
    group.add(list(range(len(obj.data.vertices))), 1.0, "REPLACE")
    obj.modifiers.new("Armature", "ARMATURE").object = arm
    arm.pose.bones["Bone"].rotation_mode = "XYZ"
    arm.pose.bones["Bone"].rotation_euler = (0.0, 0.0, 0.3)


def _points(location):
    grid = add_mesh("grid", x_subdivisions=3, y_subdivisions=3, size=0.6, location=location)
    tree = bpy.data.node_groups.new("To Points", "GeometryNodeTree")
    tree.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    g_in, g_out = tree.nodes.new("NodeGroupInput"), tree.nodes.new("NodeGroupOutput")
    to_points = tree.nodes.new("GeometryNodeMeshToPoints")
    tree.links.new(g_in.outputs[0], to_points.inputs["Mesh"])
    tree.links.new(to_points.outputs[0], g_out.inputs[0])
    grid.modifiers.new("Points", "NODES").node_group = tree
    return grid


def _instances_on_points(location):
    """A grid whose points instance a small cube through geometry nodes (Instance on Points)."""
    bpy.ops.mesh.primitive_cube_add(size=0.2, location=(0, 0, -20))
    cube = bpy.context.active_object
    cube.name = "Instanced by nodes"
    grid = add_mesh("grid", x_subdivisions=2, y_subdivisions=2, size=0.8, location=location)
    tree = bpy.data.node_groups.new("On Points", "GeometryNodeTree")
    tree.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    g_in, g_out = tree.nodes.new("NodeGroupInput"), tree.nodes.new("NodeGroupOutput")
    info, on_points = tree.nodes.new("GeometryNodeObjectInfo"), tree.nodes.new("GeometryNodeInstanceOnPoints")
    info.inputs["Object"].default_value = cube
    tree.links.new(g_in.outputs[0], on_points.inputs["Points"])
    tree.links.new(info.outputs["Geometry"], on_points.inputs["Instance"])
    tree.links.new(on_points.outputs[0], g_out.inputs[0])
    grid.modifiers.new("On Points", "NODES").node_group = tree
    return grid


def _occluder(kind):
    """Something above the floor that is not a plain selected mesh: an instance, a curve, text, points."""
    where = (0.5, -1.5, 1.5)
    if kind in ("collection instance", "vertex instances"):
        holder = bpy.data.collections.new("Instanced")
        bpy.context.scene.collection.children.link(holder)
        cube = bpy.data.objects.new("Instanced cube", bpy.data.meshes.new("Instanced cube"))
        cube.data.from_pydata([(x, y, z) for x in (-.2, .2) for y in (-.2, .2) for z in (-.2, .2)], [],
                              [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)])
        holder.objects.link(cube)
        if kind == "collection instance":
            bpy.context.view_layer.layer_collection.children["Instanced"].exclude = True
            empty = bpy.data.objects.new("Instancer", None)
            empty.instance_type, empty.instance_collection = "COLLECTION", holder
            empty.location = where
            bpy.context.scene.collection.objects.link(empty)
        else:
            cube.location = where
            verts = bpy.data.objects.new("Instancer", bpy.data.meshes.new("Instancer"))
            verts.data.from_pydata([(0, 0, 0), (1.0, 0, 0)], [], [])
            verts.location, verts.instance_type = (0.0, 0.0, 1.5), "VERTS"
            bpy.context.scene.collection.objects.link(verts)
            cube.parent = verts
    elif kind == "curve":
        bpy.ops.curve.primitive_bezier_curve_add(location=where)
        bpy.context.active_object.data.bevel_depth = 0.1
    elif kind == "text":
        bpy.ops.object.text_add(location=where)
        bpy.context.active_object.data.extrude = 0.05
    elif kind == "points":
        _points(where)
    elif kind == "geometry nodes instances":
        _instances_on_points(where)


def _hide(obj, how):
    """Hide ``obj`` as artists do: its collection off in renders or excluded, or no shadow rays."""
    if how == "no shadow rays":
        obj.visible_shadow = False
        return
    holder = in_new_collection(obj, "Hidden")
    if how == "collection excluded":
        bpy.context.view_layer.layer_collection.children["Hidden"].exclude = True
    else:
        holder.hide_render = True


def _build(props, extras):
    scene = bpy.context.scene
    uniform_world(scene)
    bpy.ops.prt.project_world()
    floor = add_mesh("grid", x_subdivisions=6, y_subdivisions=6, size=8)
    floor.name = "Floor"
    made = [_prop(spec, floor, i) for i, spec in enumerate(props)]
    if extras["rig"]:
        _rig(made[0])
    if extras["occluder"]:
        _occluder(extras["occluder"])
    if extras["hidden"] and len(made) > 1:
        _hide(made[-1], extras["hidden"])


_PRT_COPY = re.compile(r"( PRT(\.\d+)?$)|(^PRT Display )")  # the names PRT material copies get


def _user_view(state) -> dict:
    """The parts of :func:`file_state` that are the user's: PRT's own data left out."""
    def user_attrs(attrs):
        return tuple(a for a in attrs if not a[0].startswith(("_prt_", ".prt")))

    def user_props(props):
        return tuple(p for p in props if not (p[0] == "prt" or p[0].startswith("prt_")))

    return {
        "meshes": {n: (user_attrs(a), user_props(tuple((k,) for k in p))) for n, (a, p, _) in state["meshes"].items()},
        "materials": {n: t for n, t in state["materials"].items() if not _PRT_COPY.search(n)},
        "mesh_props": {n: (user_props(v[0]),) + v[1:3] + (tuple(u for u in v[3] if u != "PRT Lightmap"),) + v[5:]
                       for n, v in state["mesh_props"].items()},
        "objects": {n: (v[0], user_props(v[1]), v[2]) for n, v in state["objects"].items()},
        "images": {n: v for n, v in state["images"].items() if not n.startswith("PRT ")},
        "worlds": state["worlds"],
    }


def _baked_values(read):
    """Every readable bake's bytes; a bake that cannot be read must say why in one line (a join)."""
    for obj in bpy.data.objects:
        if obj.type == "MESH" and "prt_bake" in obj.data:
            try:
                T, _ = read(obj)
            except KeyError as exc:  # e.g. 'joined or edited after the bake'
                assert "\n" not in str(exc).strip() and "after the bake" in str(exc), str(exc)
                continue
            assert np.all(np.isfinite(T)), obj.name
            yield obj.name, np.asarray(T).tobytes()


def _stale(addon, by_name_only=False) -> dict:
    """Each baked object's 'out of date' reasons, as the panel shows them (keyed by the object
    (its mesh's session id, which survives a rename; by name across a reopen)."""
    attributes = addon.sub("operators.store.vertex_attributes")
    freshness = addon.sub("operators.store.freshness")
    depsgraph, by_name = bpy.context.evaluated_depsgraph_get(), {o.name_full: o for o in bpy.data.objects}
    out = {}
    for obj in bpy.data.objects:
        if obj.type == "MESH" and "prt_bake" in obj.data and not attributes.meta_problem(obj.data):
            depends = attributes.read_meta(obj.data).depends
            key = obj.name if by_name_only else obj.data.session_uid
            out[key] = tuple(freshness.stale_reasons(obj, depends, depsgraph, by_name))
    return out


def _unnamed(reasons) -> tuple:
    """Out-of-date reasons without the objects they name (a rename renames them in the message)."""
    return tuple(re.sub(r" \(.*\)$", "", r) for r in reasons)


def _blender_op(op):
    """The artist's own edits (Blender operators); False where one does not apply to the selection."""
    active = bpy.context.view_layer.objects.active
    try:
        if op == "duplicate":
            bpy.ops.object.duplicate()
        elif op == "duplicate linked":
            bpy.ops.object.duplicate(linked=True)
        elif op == "join":
            bpy.ops.object.join()
        elif op == "separate":
            bpy.ops.object.mode_set(mode="EDIT")
            bpy.ops.mesh.select_all(action="SELECT")
            bpy.ops.mesh.separate(type="LOOSE")
            bpy.ops.object.mode_set(mode="OBJECT")
        elif op == "apply transforms":
            bpy.ops.object.transform_apply(location=False, rotation=True, scale=True)
        elif op == "rename":
            for obj in bpy.context.selected_objects:
                obj.name, obj.data.name = obj.name + " renamed", obj.data.name + " renamed"
        elif op == "edit":  # one vertex of the active mesh moved (in every shape key, if it has them)
            blocks = active.data.shape_keys.key_blocks if active.data.shape_keys else [active.data]
            for block in blocks:
                (block.data if hasattr(block, "data") else block.vertices)[0].co.z += 0.05
            active.data.update()
    except RuntimeError:  # Blender refused (e.g. join with one mesh): not ours to check
        if bpy.context.mode != "OBJECT":
            bpy.ops.object.mode_set(mode="OBJECT")
        return False
    return True


def _run(op, addon, tmp_path):
    read = addon.sub("operators").read_transport
    if op.startswith("bake"):
        mode = {"shadowed": "SHADOWED", "interreflected": "INTERREFLECTED", "glossy": "GLOSSY",
                "texels": "SHADOWED", "applying": "SHADOWED"}[op.split()[1]]
        bpy.ops.prt.bake(mode=mode, samples=16, target="TEXELS" if op.endswith("texels") else "VERTICES",
                         resolution=16, single_user=True, apply_modifiers=op == "bake applying modifiers",
                         glossy_clusters=4 if op == "bake glossy compressed" else 0, glossy_basis=2)
    elif op == "shade":
        bpy.ops.prt.assign_shading()
    elif op == "restore":
        bpy.ops.prt.remove_shading()
    elif op == "clear":
        bpy.ops.prt.clear_bake()
    elif op == "save and reopen":
        before = dict(_baked_values(read))
        path = tmp_path / "scene.blend"
        bpy.ops.wm.save_as_mainfile(filepath=str(path))
        bpy.ops.wm.open_mainfile(filepath=str(path))
        assert dict(_baked_values(read)) == before  # (e) the same bits after reopening
    elif op == "disable and enable":
        import addon_utils

        before = dict(_baked_values(read))
        addon_utils.disable(addon.module_name, default_set=True)
        addon_utils.enable(addon.module_name, default_set=True)
        assert dict(_baked_values(addon.sub("operators").read_transport)) == before
    else:
        _blender_op(op)


# what an operation may change of the user's data: None, anything (by design: Blender's own edits,
# Apply Modifiers, where B28 and B29 test what stays); a set, the parts of the file it documents
DOCUMENTED = {"bake texels": {"mesh_props", "meshes"}, "bake glossy texels": {"mesh_props", "meshes"}, "clear": set(),
              "save and reopen": set(), "disable and enable": set(), "bake applying modifiers": None,
              **dict.fromkeys(["duplicate", "duplicate linked", "join", "separate", "apply transforms",
                               "rename", "edit"])}
NEUTRAL = {"rename", "save and reopen", "disable and enable", "shade", "restore"}


def _shared_meshes() -> set:
    return {o.data.name for o in bpy.context.selected_objects if o.type == "MESH" and o.data.users > 1}


def _check_kept(op, was, after, shared):
    """(a): the user's own data as it was, but for what ``op`` documents; a bake's Make Single
    User gives objects that shared a mesh their own copy (the shared mesh itself kept)."""
    changed = DOCUMENTED.get(op, set())
    if changed is None:
        return
    for key in was:
        if key in changed:
            continue
        if shared and key in ("meshes", "mesh_props"):
            assert {n: v for n, v in after[key].items() if n in was[key]} == was[key], (op, key)
        elif shared and key == "objects":
            strip = {n: v[1:] for n, v in was[key].items()}
            assert {n: v[1:] for n, v in after[key].items()} == strip, (op, key)
        else:
            assert after[key] == was[key], (op, key)


# shrinking a failure re-runs whole scenes for minutes: only where asked (PRT_FUZZ_SHRINK=1)
PHASES = [p for p in Phase if p != Phase.shrink or os.environ.get("PRT_FUZZ_SHRINK")]


@settings(max_examples=EXAMPLES, derandomize=DERANDOMIZE, deadline=None, suppress_health_check=list(HealthCheck),
          phases=PHASES)
@SEEDED
@given(props=st.lists(PROP, min_size=1, max_size=3), extras=EXTRAS, ops=OPS)
def test_generated_scenes_keep_every_invariant(addon, tmp_path_factory, props, extras, ops):
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    _build(props, extras)
    tmp_path = tmp_path_factory.mktemp("generated")
    for op in ops:
        select_only(*[o for o in bpy.context.view_layer.objects if o.type == "MESH" and o.visible_get()])
        if op.endswith("texels"):  # its way forward first: a UV map for the texels (documented)
            bpy.ops.prt.add_lightmap_uv()
        reopen = op == "save and reopen"
        if reopen:  # a save keeps no datablock without users (Blender's: a join leaves its meshes so)
            bpy.data.orphans_purge(do_local_ids=True, do_linked_ids=False, do_recursive=True)
        before, stale, shared = file_state(), _stale(addon, reopen), _shared_meshes()
        try:
            _run(op, addon, tmp_path)
        except RuntimeError as exc:  # (c) a refusal: one line, naming an object, nothing changed
            message = str(exc)
            if "poll()" not in message:  # an operator with nothing to act on is not a refusal
                assert "\n" not in message.strip() and "'" in message, message
            assert _user_view(file_state()) == _user_view(before), (op, message)
            continue
        _check_kept(op, _user_view(before), _user_view(file_state()), shared if op.startswith("bake") else set())
        dict(_baked_values(addon.sub("operators").read_transport))  # (d) finite
        if op in NEUTRAL:  # (f) nothing that cannot change the light makes a bake out of date (or up to date)
            now = _stale(addon, reopen)
            kept = {n: _unnamed(r) for n, r in now.items() if n in stale}
            assert kept == {n: _unnamed(r) for n, r in stale.items()}, (op, stale, now)


def _by_corner_key(obj, T):
    """A bake's rows in an order that survives a frozen copy: vertex rows as they are, corner rows
    sorted by where they are in the world (their face's centre, then their vertex) — a flipped
    face lists its corners in the other order."""
    me = obj.evaluated_get(bpy.context.evaluated_depsgraph_get()).data  # deformed by its rig, as baked
    if T.shape[0] != len(me.loops) or T.shape[0] == len(me.vertices):
        return T
    m = np.array(obj.matrix_world)
    co = np.empty(len(me.vertices) * 3)
    me.vertices.foreach_get("co", co)
    world = co.reshape(-1, 3) @ m[:3, :3].T + m[:3, 3]
    vertex, face = np.empty(len(me.loops), np.int64), np.empty(len(me.loops), np.int64)
    me.loops.foreach_get("vertex_index", vertex)
    for poly in me.polygons:
        face[poly.loop_start:poly.loop_start + poly.loop_total] = poly.index
    centre = np.zeros((len(me.polygons), 3))
    np.add.at(centre, face, world[vertex])
    centre /= np.bincount(face, minlength=len(me.polygons))[:, None]
    keys = np.round(np.hstack([centre[face], world[vertex]]), 4)
    return T[np.lexsort(keys.T[::-1])]


def _flipped_corners(me, per_corner):
    """Per-corner values re-listed for faces whose corners :meth:`Mesh.flip_normals` reversed
    (each face keeps its first corner and lists the rest backwards)."""
    out = per_corner.copy()
    for poly in me.polygons:
        s, n = poly.loop_start, poly.loop_total
        out[s:s + n] = per_corner[[s] + list(range(s + n - 1, s, -1))]
    return out


def _built_by_hand():
    """The scene again, as an artist would freeze it: every instance made real, every mesh's
    evaluated geometry (rig, shape keys, parents, negative scales) applied into world space, its
    shading normals kept (as custom normals: a non-uniform scale shades with the transformed
    normals, which recomputing them from the scaled faces would not give). The objects a vertex or
    face instancer instanced are not rendered themselves (only their instances are): once their
    instances are real, they go."""
    bpy.context.view_layer.update()  # objects linked since the last sync are not in view_layer.objects before it
    instancers = [o for o in bpy.context.view_layer.objects if o.instance_type != "NONE"]
    originals = [o for o in bpy.context.view_layer.objects
                 if o.parent in instancers and o.parent.instance_type in ("VERTS", "FACES")]
    select_only(*instancers)
    if bpy.context.selected_objects:
        bpy.ops.object.duplicates_make_real()
    for obj in originals:
        bpy.data.objects.remove(obj)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    frozen = {}
    for obj in [o for o in bpy.context.view_layer.objects if o.type == "MESH" and o.visible_get()]:
        me = bpy.data.meshes.new_from_object(obj.evaluated_get(depsgraph))
        inverse = np.linalg.inv(np.array(obj.matrix_world)[:3, :3])
        normals = np.array([n.vector[:] for n in me.corner_normals]).reshape(-1, 3) @ inverse
        me.transform(obj.matrix_world)
        if obj.matrix_world.determinant() < 0:
            me.flip_normals()  # the faces' winding back to outward (their corners listed the other way)
            normals = _flipped_corners(me, normals)
        me.normals_split_custom_set((normals / np.linalg.norm(normals, axis=1)[:, None]).tolist())
        frozen[obj.name] = me
    for name, me in frozen.items():
        obj = bpy.data.objects[name]
        obj.modifiers.clear()
        obj.constraints.clear()  # its matrix below has them applied
        obj.shape_key_clear()
        obj.parent = None
        obj.data, obj.matrix_world = me, ((1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), (0, 0, 0, 1))


@settings(max_examples=max(4, EXAMPLES // 2), derandomize=DERANDOMIZE, deadline=None,
          suppress_health_check=list(HealthCheck), phases=PHASES)
@SEEDED
@given(props=st.lists(PROP.filter(lambda p: p["subsurf"] != "on"), min_size=1, max_size=2),
       rig=st.booleans(), occluder=st.sampled_from([None, "collection instance", "vertex instances"]))
def test_generated_bakes_equal_the_same_geometry_built_by_hand(addon, props, rig, occluder):
    """(b) a bake reads what the scene shows: the same bake of the scene frozen by hand (rig and
    transforms applied, instances made real) agrees."""
    read = addon.sub("operators").read_transport
    baked = []
    for freeze in (False, True):
        bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
        _build(props, {"rig": rig, "occluder": occluder, "hidden": None})
        if freeze:
            _built_by_hand()
        targets = [o for o in bpy.context.view_layer.objects
                   if o.type == "MESH" and o.name.startswith(("Prop", "Floor"))]
        select_only(*sorted(targets, key=lambda o: o.name))
        bpy.ops.prt.bake(mode="SHADOWED", samples=64)
        meta = addon.sub("operators.store.vertex_attributes").read_meta
        baked.append({o.name: (_by_corner_key(o, read(o)[0]), meta(o.data).error_estimate)
                      for o in targets if not o.hide_render})
    # two bakes of one scene differ by (1) their sampling noise where the frozen copy numbers its
    # rows differently (two coincident corners merged in one and not the other: every later row gets
    # other directions), each bake stating its noise (relative RMS), and (2) grazing rays that hit in
    # one and miss in the other where coordinates round differently: a few rays' worth (2e-3 RMS)
    for name, (T, noise) in baked[0].items():
        diff = baked[1][name][0] - T
        noise = max(noise, baked[1][name][1])
        rms, bound = np.sqrt(np.mean(diff ** 2)), 2 * np.sqrt(2) * noise * np.sqrt(np.mean(T ** 2)) + 2e-3
        assert rms <= bound, (name, rms, bound)
