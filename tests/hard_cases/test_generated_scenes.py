"""Generated scenes: random artist-style scenes × random operation sequences, invariants after
every step (issue 34) — the cases no test names.

Scenes: a floor and up to three props (grid, cube, sphere, Suzanne) resting on it or floating,
with random rotations and (negative, non-uniform) scales, parents, a Subdivision (enabled or
not), shape keys, one or two materials, a second UV map, render-disabled props. Operations: bake
(each mode; vertices or texels, with Add Lightmap UV; with Apply Modifiers), Use PRT in Renders, Restore, Clear,
duplicate, apply transforms, save and reopen. Invariants after each step:

(a) what the user made — every material's node tree, custom properties, non-PRT attributes
    (bytes), UV maps, shape keys, modifiers and names — is as it was, but for what the operation
    documents (PRT's own attributes, properties, copies and images; Add Lightmap UV's map; the
    modifiers Apply Modifiers applies, where B28 and B29 test what stays — its refusals are
    checked here too);
(c) a refusal is one line naming an object and leaves the file unchanged;
(d) every baked value is finite;
(e) save and reopen read back the same bits.

A fixed, derandomised corpus runs in ``make test`` (bounded, clock-free, small meshes and sample
counts); ``make fuzz`` runs many more examples (``PRT_FUZZ_EXAMPLES``).
"""

import os
import re

import bpy
import numpy as np
from bpy_scenes import add_mesh, file_state, new_material, select_only, uniform_world
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

EXAMPLES = int(os.environ.get("PRT_FUZZ_EXAMPLES", "12"))
PROP = st.fixed_dictionaries({
    "kind": st.sampled_from(["grid", "cube", "uv_sphere", "monkey"]),
    "x": st.floats(-2, 2), "rest": st.booleans(), "turn": st.floats(-3.2, 3.2),
    "scale": st.tuples(st.sampled_from([-1.0, 1.0]), st.floats(0.5, 1.5), st.floats(0.5, 1.5)),
    "subsurf": st.sampled_from([None, "on", "off"]), "shape_key": st.booleans(), "materials": st.integers(0, 2),
    "second_uv": st.booleans(), "hide_render": st.booleans(), "parented": st.booleans(),
})
OPS = st.lists(st.sampled_from(["bake shadowed", "bake interreflected", "bake glossy", "bake texels",
                                "bake applying modifiers", "shade",
                                "restore", "clear", "duplicate", "apply transforms", "save and reopen"]),
               min_size=2, max_size=5)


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
    return obj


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
    for obj in bpy.data.objects:
        if obj.type == "MESH" and "prt_bake" in obj.data:
            T, _ = read(obj)
            assert np.all(np.isfinite(T)), obj.name
            yield obj.name, np.asarray(T).tobytes()


def _run(op, read, tmp_path):
    if op.startswith("bake"):
        mode = {"shadowed": "SHADOWED", "interreflected": "INTERREFLECTED", "glossy": "GLOSSY",
                "texels": "SHADOWED", "applying": "SHADOWED"}[op.split()[1]]
        bpy.ops.prt.bake(mode=mode, samples=16, target="TEXELS" if op == "bake texels" else "VERTICES",
                         resolution=16, single_user=True, apply_modifiers=op == "bake applying modifiers")
    elif op == "shade":
        bpy.ops.prt.assign_shading()
    elif op == "restore":
        bpy.ops.prt.remove_shading()
    elif op == "clear":
        bpy.ops.prt.clear_bake()
    elif op == "duplicate":
        bpy.ops.object.duplicate()
    elif op == "apply transforms":
        bpy.ops.object.transform_apply(location=False, rotation=True, scale=True)
    else:
        before = dict(_baked_values(read))
        path = tmp_path / "scene.blend"
        bpy.ops.wm.save_as_mainfile(filepath=str(path))
        bpy.ops.wm.open_mainfile(filepath=str(path))
        assert dict(_baked_values(read)) == before  # (e) the same bits after reopening


DOCUMENTED = {"bake texels": {"mesh_props"}, "duplicate": None, "apply transforms": None, "clear": set(),
              "bake applying modifiers": None,  # applies the topology modifiers by design (B28, B29 test what stays)
              "save and reopen": set()}  # None: the operation changes the user's data by design


@settings(max_examples=EXAMPLES, derandomize=True, deadline=None, suppress_health_check=list(HealthCheck))
@given(props=st.lists(PROP, min_size=1, max_size=3), ops=OPS)
def test_generated_scenes_keep_every_invariant(addon, tmp_path_factory, props, ops):
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    scene = bpy.context.scene
    uniform_world(scene)
    bpy.ops.prt.project_world()
    floor = add_mesh("grid", x_subdivisions=6, y_subdivisions=6, size=8)
    floor.name = "Floor"
    for i, spec in enumerate(props):
        _prop(spec, floor, i)
    read = addon.sub("operators").read_transport
    tmp_path = tmp_path_factory.mktemp("generated")
    for op in ops:
        select_only(*[o for o in bpy.context.view_layer.objects if o.type == "MESH"])
        if op == "bake texels":  # its way forward first: a UV map for the texels (documented)
            bpy.ops.prt.add_lightmap_uv()
        before = file_state()
        try:
            _run(op, read, tmp_path)
        except RuntimeError as exc:  # (c) a refusal: one line, naming an object, nothing changed
            message = str(exc)
            if "poll()" not in message:  # an operator with nothing to act on is not a refusal
                assert "\n" not in message.strip() and "'" in message, message
            assert _user_view(file_state()) == _user_view(before), (op, message)
            continue
        changed = DOCUMENTED.get(op, set())
        if changed is not None:  # (a) the user's own data as it was
            after, was = _user_view(file_state()), _user_view(before)
            for key in was:
                if key not in changed and not (op == "bake texels" and key == "meshes"):
                    assert after[key] == was[key], (op, key)
        dict(_baked_values(read))  # (d) finite
