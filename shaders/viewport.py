"""The viewport PRT display: a POST_VIEW draw handler on ``SpaceView3D``.

Every visible object with a PRT bake is drawn with :mod:`.glsl`'s shader over its normal
display (depth test LESS_EQUAL, pulled a hair towards the camera), following its transform.
Batches are cached per object name and rebuilt when the bake or the geometry changes; the
cache holds names, never ID pointers, and is emptied on file load and undo. The handler is
added lazily (first time the display is switched on), never twice, and removed on
unregister and before a file loads.
"""

from __future__ import annotations

import bpy
import numpy as np
from bpy.app.handlers import persistent

from ..operators.attributes import META_KEY, is_baked
from ..prt_addon import sh
from . import glsl

_handle = None
_batches: dict = {}  # object name → (key, batch, K, rgb)
_shaders: dict = {}  # (K, rgb) → GPUShader
_problems: dict = {}  # object name → why it is not drawn


def ensure_handler() -> None:
    global _handle
    if _handle is None:
        _handle = bpy.types.SpaceView3D.draw_handler_add(_draw, (), "WINDOW", "POST_VIEW")


def remove_handler() -> None:
    global _handle
    if _handle is not None:
        bpy.types.SpaceView3D.draw_handler_remove(_handle, "WINDOW")
        _handle = None


def clear_cache() -> None:
    _batches.clear()
    _problems.clear()


def has_handler() -> bool:
    return _handle is not None


def problems() -> dict:
    """Objects the display skips, with the reason (shown in the panel)."""
    return dict(_problems)


def tag_redraw() -> None:
    wm = getattr(bpy.context, "window_manager", None)
    if wm is None:
        return
    for window in wm.windows:
        for area in window.screen.areas:
            if area.type == "VIEW_3D":
                area.tag_redraw()


def _bake_key(obj_eval, meta) -> tuple:
    me = obj_eval.data
    return (me.name, len(me.vertices), meta.get("bake_id"), meta.get("degree"), tuple(meta.get("attributes", [])))


def _build_batch(obj_eval, meta):
    from gpu_extras.batch import batch_for_shader

    me = obj_eval.data
    K = sh.sh_count(int(meta["degree"]))
    rgb = bool(meta["rgb"])
    shader = _shader(K, rgb)
    me.calc_loop_triangles()
    V = len(me.vertices)
    pos = np.empty(V * 3, np.float32)
    me.vertices.foreach_get("co", pos)
    tris = np.empty(len(me.loop_triangles) * 3, np.int32)
    me.loop_triangles.foreach_get("vertices", tris)
    content = {"pos": pos.reshape(V, 3)}
    for i, name in enumerate(meta["attributes"]):
        buf = np.empty(V * 4, np.float32)
        me.attributes[name].data.foreach_get("color", buf)
        content[f"t{i}"] = buf.reshape(V, 4)
    return batch_for_shader(shader, "TRIS", content, indices=tris.reshape(-1, 3)), K, rgb


def _shader(K: int, rgb: bool):
    key = (K, rgb)
    if key not in _shaders:
        _shaders[key] = glsl.create_shader(K, rgb)
    return _shaders[key]


def baked_objects(view_layer_objects, depsgraph):
    for obj in view_layer_objects:
        if is_baked(obj) and obj.visible_get():
            yield obj.evaluated_get(depsgraph)


def draw_objects(objects, scene, view_projection, albedo_of=None) -> int:
    """Draw evaluated ``objects`` with the scene's current light; returns how many were drawn.

    ``view_projection``: the 4×4 projection·view matrix. Used by the draw handler and by tests
    drawing into a ``GPUOffScreen``.
    """
    import gpu
    from mathutils import Matrix

    from ..operators.light import current_light

    drawn = 0
    gpu.state.depth_test_set("LESS_EQUAL")
    gpu.state.depth_mask_set(True)  # our own triangles must hide each other
    try:
        for obj in objects:
            meta_prop = obj.original.data.get(META_KEY)
            if meta_prop is None:
                continue
            meta = meta_prop.to_dict()
            K = sh.sh_count(int(meta["degree"]))
            rgb = bool(meta["rgb"])
            problem = glsl.attribute_budget_message(K, rgb)
            if problem is None and any(n not in obj.data.attributes for n in meta["attributes"]):
                problem = "its baked attributes are missing (re-bake)"
            if problem:
                _problems[obj.name] = problem
                continue
            _problems.pop(obj.name, None)
            light = current_light(scene, K)
            if light is None:
                _problems[obj.name] = "no environment projected yet"
                continue
            key = _bake_key(obj, meta)
            cached = _batches.get(obj.name)
            if cached is None or cached[0] != key:
                batch, _, _ = _build_batch(obj, meta)
                cached = (key, batch)
                _batches[obj.name] = cached
            batch = cached[1]
            albedo = albedo_of(obj) if albedo_of else (1.0, 1.0, 1.0)
            shader = _shader(K, rgb)
            block = glsl.light_buffer_data(light, albedo, scene.prt.exposure)
            ubo = gpu.types.GPUUniformBuf(gpu.types.Buffer("FLOAT", block.size, block.ravel().tolist()))
            shader.bind()
            shader.uniform_block("light", ubo)
            mvp = Matrix(view_projection) @ obj.matrix_world
            shader.uniform_float("ModelViewProjectionMatrix", mvp)
            batch.draw(shader)
            drawn += 1
    finally:
        gpu.state.depth_mask_set(False)
        gpu.state.depth_test_set("NONE")
    return drawn


def _display_albedo(obj):
    """Mono bakes are shown times the first material's constant base colour."""
    from ..operators.albedo import material_source

    mat = obj.material_slots[0].material if obj.material_slots else None
    return tuple(material_source(mat).color)[:3] if mat is not None else (0.8, 0.8, 0.8)


def _draw():
    context = bpy.context
    scene = context.scene
    if scene is None or not hasattr(scene, "prt") or not scene.prt.display:
        return
    region = context.region_data
    if region is None:
        return
    depsgraph = context.evaluated_depsgraph_get()
    objs = list(baked_objects(context.view_layer.objects, depsgraph))
    draw_objects(objs, scene, region.perspective_matrix, _display_albedo)


@persistent
def _on_load_pre(*_args):
    remove_handler()
    clear_cache()


@persistent
def _on_load_post(*_args):
    scene = bpy.context.scene
    if scene is not None and hasattr(scene, "prt") and scene.prt.display:
        ensure_handler()


@persistent
def _on_undo(*_args):
    clear_cache()


@persistent
def _on_depsgraph(scene, depsgraph):
    for update in depsgraph.updates:
        if update.is_updated_geometry and isinstance(update.id, bpy.types.Object):
            _batches.pop(update.id.name, None)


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


def unregister():
    for handlers, fn in _HANDLERS:
        if fn in handlers:
            handlers.remove(fn)
    remove_handler()
    clear_cache()
    _shaders.clear()
