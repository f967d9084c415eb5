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
from bpy.app.handlers import persistent

from ...shaders import viewport
from .. import kinds
from ..kinds import glossy_streams, viewport_items
from ..store.texel_images import META_KEY as TEXEL_META_KEY
from ..store.texel_images import is_baked_any
from ..store.vertex_attributes import META_KEY, renew_copied_bake_ids
from .redraw import tag_redraw  # noqa: F401  (part of this module's interface)

_handle = None
_items: dict = {}  # object identity → (fingerprint, description or problem): see draw_item
_generation = 0  # bumped when any material, node tree or image changes (material keys re-read)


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
    """The object's :class:`..kinds.viewport_items.Entry` (its kind's), or why it cannot be drawn."""
    original = obj_eval.original
    try:
        kind, meta = kinds.shown(original)
    except ValueError as exc:  # metadata of another version
        return str(exc)
    if kind is None:
        return "not baked"
    return kind.storage.problem(original.data) or kind.storage.viewport_entry(obj_eval, scene, meta, kind.transfer)


def draw_item(obj_eval, scene, light=None):
    """The :class:`shaders.viewport.DrawItem` of a baked evaluated object, or None (with the
    reason recorded for the panel). Per frame only the fingerprint is read; the rest is cached."""
    original = obj_eval.original
    identity = original.as_pointer()
    fingerprint = _fingerprint(original, obj_eval)
    cached = _items.get(identity)
    if cached is None or cached[0] != fingerprint:
        cached = _items[identity] = (fingerprint, _describe(obj_eval, scene))
    entry = cached[1]
    if isinstance(entry, str):
        viewport.set_problem(original.name, entry)
        return None
    return entry.make(obj_eval, entry.key + (scene.frame_current if entry.deforms else None,), light)


def forget(identity: int) -> None:
    """Drop an object's cached batch and description (its geometry or bake changed)."""
    viewport.forget(identity)
    _items.pop(identity, None)
    viewport_items.forget(identity)


def clear_cache() -> None:
    viewport.clear_cache()
    _items.clear()
    viewport_items.clear_cache()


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
    own = glossy_streams.OWN_WRITES
    for update in depsgraph.updates:
        if not isinstance(update.id, bpy.types.Object):
            continue
        data = update.id.original.data
        if update.is_updated_geometry and data is not None and data.as_pointer() in own:
            own.discard(data.as_pointer())  # a display stream written on a light change: the batch stays
        elif update.is_updated_geometry:
            forget(update.id.original.as_pointer())
        elif update.is_updated_shading:  # a material slot or edit: re-read it (the batch stays if equal)
            _items.pop(update.id.original.as_pointer(), None)
    own.clear()  # every write so far is in this update: the next geometry change is an edit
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
