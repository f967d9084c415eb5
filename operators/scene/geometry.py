"""Scene → arrays: evaluated world-space meshes and their shading nodes, occluder triangles, and the
checks a receiver passes before anything is baked (what would refuse it, and the way forward)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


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
    corner_normals: np.ndarray | None = None  # (L, 3) unit world-space normal of each face corner
    loop_vertex: np.ndarray | None = None  # (L,) vertex of each face corner (Blender's loop order)
    texel_uv: np.ndarray | None = None  # (T, 3, 2) the texel bake's UV map at each triangle corner


@dataclass
class ShadingNodes:
    """The distinct (vertex, shading normal) pairs of a mesh with split normals (hard edges, flat
    faces, custom normals): each is baked once and stored on every face corner that has it."""

    node_vertex: np.ndarray  # (N,) vertex of each node
    node_normal: np.ndarray  # (N, 3) its unit normal
    loop_node: np.ndarray  # (L,) node of each face corner

    def node_arrays(self, arrays: "MeshArrays") -> "MeshArrays":
        """``arrays`` with the nodes as its vertices: positions repeated, triangles through the
        corners' nodes (same surface; a ray hitting a face gathers from that face's corners)."""
        return MeshArrays(arrays.obj, arrays.verts[self.node_vertex], self.loop_node[arrays.tri_loops],
                          self.node_normal, arrays.tri_material, arrays.corner_uv, arrays.tri_loops,
                          arrays.corner_colors, arrays.corner_normals, arrays.loop_vertex, arrays.texel_uv)


NORMAL_SPLIT = 1e-5  # corner normals closer than this to their vertex normal are the same normal


def shading_nodes(arrays: MeshArrays) -> ShadingNodes | None:
    """The mesh's shading nodes, or None when every corner has its vertex's normal (point domain)."""
    if arrays.corner_normals is None or arrays.loop_vertex is None or arrays.loop_vertex.size == 0:
        return None
    vn = arrays.normals[arrays.loop_vertex]
    if np.abs(arrays.corner_normals - vn).max() <= NORMAL_SPLIT:
        return None
    key = np.column_stack([arrays.loop_vertex.astype(np.float64), np.round(arrays.corner_normals, 6)])
    _, first, loop_node = np.unique(key, axis=0, return_index=True, return_inverse=True)
    loop_node = loop_node.reshape(-1)
    return ShadingNodes(arrays.loop_vertex[first], arrays.corner_normals[first], loop_node)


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


def world_transform(matrix) -> tuple:
    """``(M (3, 3), t (3,), normal matrix (3, 3), mirrored)`` of a 4×4 world matrix.

    A mirroring transform (det < 0, from the object, a parent or an instance) keeps outward
    normals under the inverse transpose; what it flips is the triangle winding, so callers
    reverse the winding of mirrored geometry (the bounce pass's front-face test needs it).
    """
    M = np.array(matrix, dtype=np.float64)
    A = M[:3, :3]
    return A, M[:3, 3], np.linalg.inv(A).T, bool(np.linalg.det(A) < 0)


def _unit(v: np.ndarray) -> np.ndarray:
    length = np.linalg.norm(v, axis=1, keepdims=True)
    return np.divide(v, length, out=np.zeros_like(v), where=length > 0)


def _corner_normals(me):
    """Blender's face-corner normals (flat faces, sharp edges, Smooth by Angle, custom normals)
    and each corner's vertex; (None, None) where this Blender has no ``corner_normals``."""
    if not hasattr(me, "corner_normals") or len(me.loops) == 0:
        return None, None
    normals = _foreach(me.corner_normals, "vector", np.float32, 3).astype(np.float64)
    return normals, _foreach(me.loops, "vertex_index", np.int32, 1).astype(np.int64)


def read_local(me, *, with_uv: bool = False, colors=(), texel_uv: str = "") -> MeshArrays:
    """A mesh datablock's arrays in object space (``obj`` None); ``texel_uv``: a UV map to read
    for a texel bake."""
    me.calc_loop_triangles()
    verts = _foreach(me.vertices, "co", np.float32, 3).astype(np.float64)
    normals = _foreach(me.vertex_normals, "vector", np.float32, 3).astype(np.float64)
    tris = _foreach(me.loop_triangles, "vertices", np.int32, 3).astype(np.int64)
    tri_material = _foreach(me.loop_triangles, "material_index", np.int32, 1).astype(np.int64)
    tri_loops = _foreach(me.loop_triangles, "loops", np.int32, 3).astype(np.int64)
    corner_uv = None
    if with_uv and me.uv_layers.active is not None:
        corner_uv = _foreach(me.uv_layers.active.uv, "vector", np.float32, 2)[tri_loops]
    corner_colors = {}
    for name in colors:
        values = _corner_colors(me, name, tris, tri_loops)
        if values is not None:
            corner_colors[name] = values
    corner_normals, loop_vertex = _corner_normals(me)
    loose = np.ones(verts.shape[0], bool)
    loose[tris.ravel()] = False
    normals[loose] = 0.0  # Blender gives a loose vertex its position as normal: it has no surface to bake
    layer = me.uv_layers.get(texel_uv) if texel_uv else None
    texel = None if layer is None else _foreach(layer.uv, "vector", np.float32, 2).astype(np.float64)[tri_loops]
    return MeshArrays(None, verts, tris, normals, tri_material, corner_uv, tri_loops, corner_colors,
                      corner_normals, loop_vertex, texel)


def to_world(local: MeshArrays, matrix, obj=None) -> MeshArrays:
    """Object-space arrays placed by a 4×4 world matrix (winding reversed where it mirrors)."""
    A, t, N, mirrored = world_transform(matrix)
    corner_normals = None if local.corner_normals is None else _unit(local.corner_normals @ N.T)
    arrays = MeshArrays(obj, local.verts @ A.T + t, local.tris.copy(), _unit(local.normals @ N.T),
                        local.tri_material, local.corner_uv, local.tri_loops.copy(), dict(local.corner_colors or {}),
                        corner_normals, local.loop_vertex, local.texel_uv)
    return reverse_winding(arrays) if mirrored else arrays


def evaluated_mesh(obj, depsgraph, *, with_uv: bool = False, colors=(), texel_uv: str = "") -> MeshArrays:
    """The object's evaluated (modifiers applied) mesh as world-space arrays.

    ``colors``: names of colour attributes to read per triangle corner (for albedo); ``texel_uv``:
    the UV map of a texel bake.
    """
    obj_eval = obj.evaluated_get(depsgraph)
    me = obj_eval.to_mesh()
    try:
        local = read_local(me, with_uv=with_uv, colors=colors, texel_uv=texel_uv)
    finally:
        obj_eval.to_mesh_clear()
    return to_world(local, obj_eval.matrix_world, obj)


def reverse_winding(arrays: MeshArrays) -> MeshArrays:
    """The same surface with every triangle's corners 0, 2, 1 (and its per-corner data alike)."""
    order = [0, 2, 1]
    arrays.tris = arrays.tris[:, order]
    arrays.tri_loops = arrays.tri_loops[:, order]
    if arrays.corner_uv is not None:
        arrays.corner_uv = arrays.corner_uv[:, order]
    if arrays.texel_uv is not None:
        arrays.texel_uv = arrays.texel_uv[:, order]
    arrays.corner_colors = {k: v[:, order] for k, v in (arrays.corner_colors or {}).items()}
    return arrays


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
    if len(obj.data.vertices) == 0:
        raise SceneDataError(f"'{obj.name}' has no vertices: nothing to bake (add geometry, or deselect it)")


# Modifiers that move vertices but keep the topology: baking through them is fine.
DEFORM_ONLY = {
    "ARMATURE", "CAST", "CURVE", "DISPLACE", "HOOK", "LAPLACIANDEFORM", "LATTICE", "MESH_DEFORM",
    "SHRINKWRAP", "SIMPLE_DEFORM", "SMOOTH", "CORRECTIVE_SMOOTH", "LAPLACIANSMOOTH", "SURFACE_DEFORM",
    "WARP", "WAVE", "DATA_TRANSFER", "NORMAL_EDIT", "WEIGHTED_NORMAL", "UV_PROJECT", "UV_WARP",
    "VERTEX_WEIGHT_EDIT", "VERTEX_WEIGHT_MIX", "VERTEX_WEIGHT_PROXIMITY", "MESH_CACHE",
    "MESH_SEQUENCE_CACHE", "SOFT_BODY", "CLOTH", "COLLISION", "DYNAMIC_PAINT", "SMOOTH_BY_ANGLE",
}


def topology_modifiers(obj) -> list:
    """The enabled viewport modifiers of ``obj`` that may change its vertex count."""
    return [m for m in obj.modifiers if m.show_viewport and m.type not in DEFORM_ONLY]


def check_topology(obj, evaluated_vertices: int) -> None:
    """Refuse an object whose modifiers change the vertex count, naming them and the way forward."""
    base = len(obj.data.vertices)
    if evaluated_vertices != base:
        names = ", ".join(f"'{m.name}' ({m.type.replace('_', ' ').title()})" for m in topology_modifiers(obj))
        raise SceneDataError(
            f"'{obj.name}': modifier {names or '(a geometry-changing modifier)'} changes the vertex count "
            f"({base} → {evaluated_vertices}); attributes live on the base mesh. Enable 'Apply "
            "Modifiers' (bake option, or --apply-modifiers) to apply them and bake the result, "
            "or disable them in the viewport")


def subdivision_notes(obj, texels: bool = False) -> list:
    """Warnings for subdivision modifiers whose viewport and render levels differ (a vertex bake
    follows the viewport level; a texel bake the render level, whose UVs renders read)."""
    notes = []
    for m in obj.modifiers:
        if m.type in {"SUBSURF", "MULTIRES"} and m.show_viewport:
            view = m.levels
            render = m.render_levels
            if view != render and texels:
                notes.append(f"'{obj.name}': '{m.name}' is level {view} in the viewport and {render} in "
                             f"renders; the texels follow level {render}, as renders show it (the viewport "
                             f"shows them on level {view}, slightly shifted)")
            elif view != render:
                notes.append(f"'{obj.name}': '{m.name}' is level {view} in the viewport and {render} in "
                             f"renders; the bake uses the viewport level {view}, renders show level {render}")
    return notes


def mesh_users(objects) -> dict:
    """Mesh pointer → every object in the file that uses it (for linked duplicates)."""
    users = {}
    for o in objects:
        if o.type == "MESH" and o.data is not None:
            users.setdefault(o.data.as_pointer(), []).append(o)
    return users


def shared_mesh_message(obj, users, receivers) -> str | None:
    """Why ``obj``'s mesh cannot be baked as it is (other objects share it), or None."""
    sharing = users.get(obj.data.as_pointer(), [obj])
    if len(sharing) < 2:
        return None
    names = ", ".join(f"'{o.name}'" for o in [obj] + [o for o in sharing if o != obj])
    return (f"mesh '{obj.data.name}' is shared by {names} (linked duplicates): one bake in world space "
            "cannot be right for all of them. Enable 'Make Single User' (bake option, or --single-user) "
            "to give each selected object its own copy, or bake a copy")
