"""The viewport PRT display: a POST_VIEW draw handler that hands baked objects to :mod:`shaders.viewport`.

Reads each visible baked object's metadata, the scene's current light and the material's
albedo, and passes them to the drawing code as values. A bake beyond the viewport's
attribute budget is drawn at the highest degree that fits (said in the panel). Mono bakes are
shown times the albedo of each face corner's material (a constant, colour attribute or
texture sampled at the corner), like Eevee; RGB bakes carry their albedo.

Handler state follows the scenes: the handler exists while any scene has *PRT Display* on —
checked on register, on file load and on every depsgraph update (a scene switch included) —
and is added once, removed once. Batches of deforming objects (armatures, shape keys,
deform modifiers) are rebuilt when the frame changes, so the overlay follows the pose.
"""

from __future__ import annotations

import bpy
import numpy as np
from bpy.app.handlers import persistent

from ...prt_addon import lobes, packing, sh
from ...shaders import budgets, viewport
from ..scene import albedo as albedo_mod
from ..scene.geometry import read_local
from ..store.texel_images import IMAGE_KEY, is_baked_any, shows_texels
from ..store.texel_images import META_KEY as TEXEL_META_KEY
from ..store.texel_images import read_meta as read_texel_meta
from ..store.vertex_attributes import META_KEY, meta_problem, read_meta, renew_copied_bake_ids
from . import glossy_streams
from .redraw import tag_redraw  # noqa: F401  (part of this module's interface)

_handle = None
_items: dict = {}  # object identity → (fingerprint, description or problem): see draw_item
_generation = 0  # bumped when any material, node tree or image changes (material keys re-read)
_glossy_rows: dict = {}  # object identity → (key, the light-independent arrays of a glossy item)


def ensure_handler() -> None:
    global _handle
    if _handle is None:
        _handle = bpy.types.SpaceView3D.draw_handler_add(_draw, (), "WINDOW", "POST_VIEW")


def remove_handler() -> None:
    global _handle
    if _handle is not None:
        bpy.types.SpaceView3D.draw_handler_remove(_handle, "WINDOW")
        _handle = None


def has_handler() -> bool:
    return _handle is not None


def sync_handler() -> None:
    """Add the handler if any scene shows PRT, remove it if none does."""
    if any(getattr(s, "prt", None) is not None and s.prt.display for s in bpy.data.scenes):
        ensure_handler()
    else:
        remove_handler()


def _deforms(obj, scene) -> bool:
    return bool(obj.is_deform_modified(scene, "PREVIEW") or getattr(obj.data, "shape_keys", None))


def _builder(obj_eval, names, rgb, domain):
    """The item's array builder: indexed per vertex, or per corner where albedo varies at a vertex
    or the bake is stored per face corner (hard edges)."""
    def build():
        return _rows(obj_eval, names, rgb, domain)[:4]
    return build


def _rows(obj_eval, names, rgb, domain, slot_weight=None) -> tuple:
    """``(positions, groups, albedo, indices or None, normals, material slot of each drawn
    triangle, the stored row of each drawn vertex or None when they are the same)`` of an object's
    drawn vertices; ``slot_weight`` (per material slot) scales the albedo of each slot's corners
    (a glossy bake's diffuse weight) before vertices are shared."""
    original = obj_eval.original
    sources = [] if rgb else albedo_mod.sources_for(original)
    arrays = read_local(obj_eval.data, with_uv=any(s.kind == "image" for s in sources),
                        colors=albedo_mod.needed_attributes(sources))
    arrays.verts = arrays.verts.astype(np.float32)  # object space, as the shader takes it
    V, tris, slots = arrays.verts.shape[0], arrays.tris, arrays.tri_material
    normals = arrays.normals.astype(np.float32)
    rows = len(obj_eval.data.loops) if domain == "CORNER" else V
    groups = np.empty((len(names), rows, 4), np.float32)
    for i, name in enumerate(names):
        obj_eval.data.attributes[name].data.foreach_get("color", groups[i].reshape(-1))
    corner = (np.ones((tris.shape[0], 3, 3), np.float32) if rgb else
              albedo_mod.corner_albedo(original, arrays, sources, []).astype(np.float32))
    if slot_weight is not None:
        corner = corner * np.asarray(slot_weight, np.float32)[np.clip(slots, 0, len(slot_weight) - 1)][:, None, None]
    if domain == "CORNER":
        flat = arrays.tri_loops.ravel()
        return (arrays.verts[tris.ravel()], np.ascontiguousarray(groups[:, flat]), corner.reshape(-1, 3), None,
                arrays.corner_normals[flat].astype(np.float32), slots, flat)
    per_vertex = np.zeros((V, 3), np.float32)
    per_vertex[tris.ravel()] = corner.reshape(-1, 3)
    if np.array_equal(per_vertex[tris], corner):  # one albedo per vertex: share vertices
        return arrays.verts, groups, per_vertex, tris.astype(np.int32), normals, slots, None
    flat = tris.ravel()
    return (arrays.verts[flat], np.ascontiguousarray(groups[:, flat]), corner.reshape(-1, 3), None, normals[flat],
            slots, flat)


def _texel_builder(obj_eval, uv_map, rgb):
    """A texel bake's arrays: one vertex per face corner (UV seams split vertices), its UV and
    albedo (mono: the material's at the corner)."""
    def build():
        original = obj_eval.original
        sources = [] if rgb else albedo_mod.sources_for(original)
        arrays = read_local(obj_eval.data, with_uv=any(s.kind == "image" for s in sources),
                            colors=albedo_mod.needed_attributes(sources), texel_uv=uv_map)
        if arrays.texel_uv is None:
            raise ValueError(f"its UV map '{uv_map}' is missing from the evaluated mesh")
        corner = (np.ones((arrays.tris.shape[0], 3, 3)) if rgb else
                  albedo_mod.corner_albedo(original, arrays, sources, []))
        return (arrays.verts[arrays.tris.ravel()].astype(np.float32),
                arrays.texel_uv.reshape(-1, 2).astype(np.float32), corner.reshape(-1, 3).astype(np.float32), None)
    return build


def _describe_texels(obj_eval, scene):
    """:func:`_describe` for an object whose shown bake is its texel bake."""
    original = obj_eval.original
    meta = read_texel_meta(original.data)
    image = original.data.get(IMAGE_KEY)
    key = (meta.bake_id, image.name, len(obj_eval.data.polygons), _material_key(original))
    return meta.degree, meta.rgb, (meta.uv_map, image, meta.resolution), "TEXEL", "", key, _deforms(original, scene)


def _material_key(obj) -> tuple:
    from ..store.originals import original_of

    key = []
    for slot in obj.material_slots:
        src = albedo_mod.material_source(original_of(slot.material))
        key.append((src.kind, tuple(src.color), src.attribute, src.image.name if src.image else ""))
    return tuple(key)


def _fingerprint(original, obj_eval) -> tuple:
    """What the cached description of an object depends on, read in a few property lookups:
    its mesh and bake, evaluated sizes and the material generation (material slot changes and
    edits reach :func:`_on_depsgraph`, which forgets the object or bumps the generation)."""
    mesh = original.data
    ids = []
    for key in (META_KEY, TEXEL_META_KEY):
        meta = mesh.get(key)
        ids.append(meta.get("bake_id") if hasattr(meta, "get") else meta)
    return mesh.as_pointer(), tuple(ids), len(obj_eval.data.vertices), _generation


def _describe(obj_eval, scene):
    """The per-object part of a draw item that only a bake, an edit or a material change alters:
    ``(degree, rgb, names, domain, note, key base, deforms)``, or why it cannot be drawn."""
    original = obj_eval.original
    try:
        if shows_texels(original):
            return _describe_texels(obj_eval, scene)
    except ValueError as exc:  # metadata of another version
        return str(exc)
    problem = meta_problem(original.data)
    meta = read_meta(original.data) if problem is None else None
    if meta is not None and any(n not in obj_eval.data.attributes for n in meta.attributes):
        problem = "its baked attributes are missing from the evaluated mesh (a modifier removed them)"
    if problem:
        return problem
    if meta.mode == "GLOSSY":
        return _describe_glossy(obj_eval, scene, meta)
    degree = budgets.viewport_degree(meta.degree, meta.rgb)
    names = meta.attributes[:packing.attribute_count(sh.sh_count(degree), meta.rgb)]
    note = (f"shown at degree {degree} of {meta.degree} (viewport attribute limit)" if degree < meta.degree
            else "")
    key = (meta.bake_id, degree, meta.domain, len(obj_eval.data.vertices), len(obj_eval.data.polygons),
           _material_key(original))
    return degree, meta.rgb, names, meta.domain, note, key, _deforms(original, scene)


def _describe_glossy(obj_eval, scene, meta):
    """:func:`_describe` of a glossy bake; its lobes, weights and metadata ride in ``names`` (see
    :func:`draw_item`): its matrices are read once, by :mod:`.glossy_light`, for the renders and here."""
    original = obj_eval.original
    degree = budgets.glossy_display_degree(meta.degree)
    look = (tuple(meta.roughness), tuple(map(tuple, meta.specular)), tuple(meta.diffuse_weight), meta)
    notes = [f"shown at degree {degree} of {meta.degree} (glossy display limit)" if degree < meta.degree else ""]
    notes += list(dict.fromkeys(w for r in meta.roughness if (w := lobes.clamp(r, degree)[1])))
    key = (meta.bake_id, degree, meta.domain, len(obj_eval.data.vertices), len(obj_eval.data.polygons),
           _material_key(original), look[:3])
    return degree, False, ([], look), meta.domain, "; ".join(n for n in notes if n), key, _deforms(original, scene)


def _glossy_builder(obj_eval, domain, look, K: int, light, base_key):
    """A glossy item's builder under ``light``: per drawn vertex the incident radiance ``M·L`` and the
    diffuse radiance ``diffuse weight · albedo · T·L`` — the display stream the renders get
    (:func:`.glossy_light.stream`, on the matrices it keeps), taken to the drawn vertices. The drawn
    arrays do not depend on the light: read once per ``base_key`` (:data:`_glossy_rows`)."""
    identity = obj_eval.original.as_pointer()

    def build():
        cached = _glossy_rows.get(identity)
        if cached is None or cached[0] != base_key:
            cached = _glossy_rows[identity] = (base_key, _rows(obj_eval, [], False, domain, look[2]))
        positions, _, weighted_albedo, indices, normals, slots, stored = cached[1]
        values = glossy_streams.stream(*glossy_streams.arrays(obj_eval.original, look[3]), light)
        values = values if stored is None else values[stored]
        incident = values[:, :3 * K].reshape(-1, K, 3)
        diffuse = (weighted_albedo * values[:, 3 * K:]).astype(np.float32)
        return positions, packing.pack(incident), diffuse, indices, normals, slots
    return build


def draw_item(obj_eval, scene, light=None):
    """The :class:`shaders.viewport.DrawItem` of a baked evaluated object, or None (with the
    reason recorded for the panel). Per frame only the fingerprint is read; the rest is cached."""
    original = obj_eval.original
    identity = original.as_pointer()
    fingerprint = _fingerprint(original, obj_eval)
    cached = _items.get(identity)
    if cached is None or cached[0] != fingerprint:
        cached = _items[identity] = (fingerprint, _describe(obj_eval, scene))
    described = cached[1]
    if isinstance(described, str):
        viewport.set_problem(original.name, described)
        return None
    degree, rgb, names, domain, note, key, deforms = described
    key = key + (scene.frame_current if deforms else None,)
    if domain == "TEXEL":
        import gpu

        uv_map, image, resolution = names
        return viewport.DrawItem(identity, original.name, key, obj_eval.matrix_world, degree, rgb,
                                 _texel_builder(obj_eval, uv_map, rgb), note,
                                 texture=lambda: gpu.texture.from_image(image), resolution=int(resolution))
    if isinstance(names, tuple):  # glossy: the light is baked into the arrays (M·L), so it keys the batch
        names, look = names
        fitted = np.zeros((sh.sh_count(degree), 3), np.float32)
        fitted[:min(len(light), fitted.shape[0])] = np.asarray(light)[:fitted.shape[0]]
        build = _glossy_builder(obj_eval, domain, look, sh.sh_count(degree), fitted, key)
        gloss = viewport.GlossyLook(np.array([lobes.band_factors(r, degree) for r in look[0]]), np.array(look[1]),
                                    np.array([lobes.horizon_fit(lobes.clamp(r, degree)[0]) for r in look[0]]))
        return viewport.DrawItem(identity, original.name, key + (fitted.tobytes(),), obj_eval.matrix_world, degree,
                                 False, build, note, glossy=gloss)
    return viewport.DrawItem(identity, original.name, key, obj_eval.matrix_world, degree, rgb,
                             _builder(obj_eval, names, rgb, domain), note)


def forget(identity: int) -> None:
    """Drop an object's cached batch and description (its geometry or bake changed)."""
    viewport.forget(identity)
    _items.pop(identity, None)
    _glossy_rows.pop(identity, None)


def clear_cache() -> None:
    viewport.clear_cache()
    _items.clear()
    _glossy_rows.clear()


def draw_objects(objects, scene, view_projection, eye=(0.0, 0.0, 1.0, 0.0)) -> int:
    """Draw evaluated ``objects`` with ``scene``'s light; returns how many were drawn (tests use
    this with a ``GPUOffScreen``). ``eye``: the viewer of glossy bakes (:func:`shaders.viewport.draw_items`)."""
    from .light_state import current_light

    light = current_light(scene)
    if light is None:
        for obj in objects:
            viewport.set_problem(obj.original.name, "no environment projected yet")
        return 0
    items = [item for obj in objects if (item := draw_item(obj, scene, light)) is not None]
    return viewport.draw_items(items, light, scene.prt.exposure, view_projection, eye)


def viewer(region_data) -> tuple:
    """The eye of a 3D view for glossy shading: its camera position, or (orthographic) the
    direction toward the viewer, as :func:`shaders.viewport.draw_items` takes it."""
    inverse = region_data.view_matrix.inverted()
    if region_data.is_perspective:
        return (*inverse.translation, 1.0)
    return (*inverse.col[2][:3], 0.0)


def baked_objects(view_layer_objects, depsgraph):
    for obj in view_layer_objects:
        if is_baked_any(obj) and obj.visible_get():
            yield obj.evaluated_get(depsgraph)


def _draw():
    context = bpy.context
    scene = context.scene
    if scene is None or not hasattr(scene, "prt") or not scene.prt.display:
        return
    region = context.region_data
    if region is None:
        return
    depsgraph = context.evaluated_depsgraph_get()
    draw_objects(list(baked_objects(context.view_layer.objects, depsgraph)), scene, region.perspective_matrix,
                 viewer(region))


@persistent
def _on_load_pre(*_args):
    remove_handler()
    clear_cache()


@persistent
def _on_load_post(*_args):
    sync_handler()


@persistent
def _on_undo(*_args):
    clear_cache()


@persistent
def _on_depsgraph(scene, depsgraph):
    global _generation
    for update in depsgraph.updates:
        if not isinstance(update.id, bpy.types.Object):
            continue
        if update.is_updated_geometry:
            forget(update.id.original.as_pointer())
        elif update.is_updated_shading:  # a material slot or edit: re-read it (the batch stays if equal)
            _items.pop(update.id.original.as_pointer(), None)
    if any(depsgraph.id_type_updated(kind) for kind in ("MATERIAL", "NODETREE", "IMAGE")):
        _generation += 1
    if depsgraph.id_type_updated("MESH"):
        renew_copied_bake_ids(bpy.data.meshes)  # a duplicate is its own bake (stale where it moved)
    sync_handler()


_HANDLERS = (
    (bpy.app.handlers.load_pre, _on_load_pre),
    (bpy.app.handlers.load_post, _on_load_post),
    (bpy.app.handlers.undo_post, _on_undo),
    (bpy.app.handlers.redo_post, _on_undo),
    (bpy.app.handlers.depsgraph_update_post, _on_depsgraph),
)


def register():
    for handlers, fn in _HANDLERS:
        if fn not in handlers:
            handlers.append(fn)
    try:
        sync_handler()  # enabled in a running session: the scenes' settings are readable now
    except AttributeError:  # at start-up bpy.data is not readable yet: check once it is
        bpy.app.timers.register(sync_handler, first_interval=0.0)


def unregister():
    for handlers, fn in _HANDLERS:
        if fn in handlers:
            handlers.remove(fn)
    if bpy.app.timers.is_registered(sync_handler):
        bpy.app.timers.unregister(sync_handler)
    remove_handler()
    _items.clear()
    viewport.unregister()
