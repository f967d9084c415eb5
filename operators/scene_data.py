"""Scene → arrays: evaluated world-space meshes, occluder triangles and per-vertex albedo."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MESH_LIKE = {"MESH", "CURVE", "SURFACE", "FONT", "META", "CURVES"}


class SceneDataError(ValueError):
    """The selection cannot be baked; the message says why."""


@dataclass
class MeshArrays:
    """One object's evaluated geometry in world space."""

    obj: object
    verts: np.ndarray  # (V, 3) float64
    tris: np.ndarray  # (T, 3) int64
    normals: np.ndarray  # (V, 3) float64, unit (or zero where Blender had none)
    tri_material: np.ndarray  # (T,) material slot of each triangle
    corner_uv: np.ndarray | None = None  # (T, 3, 2) active UV of each triangle corner
    tri_loops: np.ndarray | None = None  # (T, 3) loop index of each triangle corner
    corner_colors: dict | None = None  # attribute name → (T, 3, 3) linear RGB per corner


def _foreach(seq, attr, dtype, width):
    buf = np.empty(len(seq) * width, dtype=dtype)
    seq.foreach_get(attr, buf)
    return buf.reshape(-1, width) if width > 1 else buf


def _corner_colors(me, name, tris, tri_loops):
    attr = me.attributes.get(name)
    if attr is None or attr.domain not in {"POINT", "CORNER"} or attr.data_type not in {
            "FLOAT_COLOR", "BYTE_COLOR", "FLOAT_VECTOR"}:
        return None
    key = "vector" if attr.data_type == "FLOAT_VECTOR" else "color"
    width = 3 if key == "vector" else 4
    values = _foreach(attr.data, key, np.float32, width)[:, :3].astype(np.float64)
    return values[tris] if attr.domain == "POINT" else values[tri_loops]


def evaluated_mesh(obj, depsgraph, *, with_uv: bool = False, colors=()) -> MeshArrays:
    """The object's evaluated (modifiers applied) mesh as world-space arrays.

    ``colors``: names of colour attributes to read per triangle corner (for albedo).
    """
    obj_eval = obj.evaluated_get(depsgraph)
    me = obj_eval.to_mesh()
    try:
        me.calc_loop_triangles()
        verts = _foreach(me.vertices, "co", np.float32, 3).astype(np.float64)
        normals = _foreach(me.vertex_normals, "vector", np.float32, 3).astype(np.float64)
        tris = _foreach(me.loop_triangles, "vertices", np.int32, 3).astype(np.int64)
        tri_material = _foreach(me.loop_triangles, "material_index", np.int32, 1).astype(np.int64)
        tri_loops = _foreach(me.loop_triangles, "loops", np.int32, 3).astype(np.int64)
        corner_uv = None
        if with_uv and me.uv_layers.active is not None:
            uv = _foreach(me.uv_layers.active.uv, "vector", np.float32, 2)
            corner_uv = uv[tri_loops]
        corner_colors = {}
        for name in colors:
            values = _corner_colors(me, name, tris, tri_loops)
            if values is not None:
                corner_colors[name] = values
    finally:
        obj_eval.to_mesh_clear()
    M = np.array(obj_eval.matrix_world, dtype=np.float64)
    verts = verts @ M[:3, :3].T + M[:3, 3]
    N = np.linalg.inv(M[:3, :3]).T
    if np.linalg.det(M[:3, :3]) < 0:
        N = -N  # a mirroring transform flips the winding, keep normals outward
    normals = normals @ N.T
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.divide(normals, length, out=np.zeros_like(normals), where=length > 0)
    return MeshArrays(obj, verts, tris, normals, tri_material, corner_uv, tri_loops, corner_colors)


def check_receiver(obj) -> None:
    """Raise :class:`SceneDataError` if ``obj`` cannot hold baked attributes."""
    if obj.type != "MESH":
        raise SceneDataError(f"'{obj.name}' is a {obj.type.lower()}, not a mesh: convert it to a mesh "
                             "to bake it (it still casts shadows as an occluder)")
    if obj.mode == "EDIT" or obj.data.is_editmode:
        raise SceneDataError(f"'{obj.name}' is in Edit Mode: switch to Object Mode to bake")
    if obj.data.library is not None or obj.library is not None:
        raise SceneDataError(f"'{obj.name}' uses linked library data, which is read-only: "
                             "make it local to bake it")


def check_topology(obj, arrays: MeshArrays) -> None:
    base = len(obj.data.vertices)
    if arrays.verts.shape[0] != base:
        raise SceneDataError(
            f"'{obj.name}': its modifiers change the vertex count ({base} → {arrays.verts.shape[0]}); "
            "attributes live on the base mesh, so apply or disable those modifiers before baking")


def casts_shadow(obj) -> bool:
    return getattr(obj, "visible_shadow", True) and not obj.hide_render


def occluder_objects(context, receivers, which: str):
    """Objects whose triangles block light: 'SELECTED', 'VISIBLE' or 'NONE' (receivers only)."""
    if which == "NONE":
        return []
    if which == "SELECTED":
        pool = context.selected_objects
    else:
        pool = [o for o in context.view_layer.objects if o.visible_get()]
    names = {o.name for o in receivers}
    return [o for o in pool if o.type in MESH_LIKE and o.name not in names and casts_shadow(o)]


def occluder_triangles(objects, depsgraph) -> np.ndarray:
    """World-space triangles (M, 3, 3) of the evaluated occluder objects."""
    parts = []
    for obj in objects:
        try:
            arrays = evaluated_mesh(obj, depsgraph)
        except RuntimeError:
            continue  # an object without geometry (empty text, a curve with no extrusion)
        if arrays.tris.size:
            parts.append(arrays.verts[arrays.tris])
    return np.concatenate(parts) if parts else np.zeros((0, 3, 3))
