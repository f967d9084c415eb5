"""Everything that blocks light besides the receivers, read from the evaluated depsgraph as
renders see it (:mod:`.visibility`): shadow-casting objects and every instance — collection
instances, geometry-nodes instances, particles, vertex/face instancing — each with its own
matrix (mirrored ones included), and point clouds as spheres of their points' radius."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .geometry import MeshArrays, read_local, world_transform
from .visibility import blocks_light, rendered_objects, shows_itself

MESH_LIKE = {"MESH", "CURVE", "SURFACE", "FONT", "META", "CURVES", "POINTCLOUD"}
SELF_EVALUATED = {"CURVE", "SURFACE", "FONT", "META", "CURVES"}  # their geometry is their own instance
# a point renders as a sphere: an icosahedron of the same mean silhouette (Cauchy: area / 4)
ICOSAHEDRON_SCALE = float(np.sqrt(np.pi / (5.0 * np.sqrt(3.0) / np.sin(2 * np.pi / 5) ** 2 / 4.0)))


@dataclass
class OccluderSource:
    """One shadow-casting source: an object, or every instance of one object by one instancer."""

    name: str
    triangles: list  # world-space (M, 3, 3) arrays, one per instance
    objects: list  # the original objects it depends on (for the stale-bake record)
    placed: list = field(default_factory=list)  # (object-space MeshArrays, 4×4 matrix, is_instance) each


def _chosen(obj, which: str, selected: set) -> bool:
    return which != "SELECTED" or obj.name_full in selected


def _icosahedron():
    t = (1.0 + np.sqrt(5.0)) / 2.0
    v = np.array([(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t), (0, -1, -t), (0, 1, -t),
                  (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)], np.float64)
    f = np.array([(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2),
                  (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5),
                  (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)], np.int64)
    return v / np.linalg.norm(v, axis=1, keepdims=True), f


def _point_spheres(cloud) -> MeshArrays | None:
    """A point cloud's points as icosahedra of their radius (object space)."""
    n = len(cloud.points)
    if n == 0:
        return None
    pos = np.empty(n * 3, np.float32)
    cloud.points.foreach_get("co", pos)
    radius = np.full(n, 0.01, np.float32)
    attr = cloud.attributes.get("radius")
    if attr is not None and len(attr.data) == n:
        attr.data.foreach_get("value", radius)
    unit, faces = _icosahedron()
    verts = (pos.reshape(-1, 1, 3) + unit[None] * (ICOSAHEDRON_SCALE * radius.reshape(-1, 1, 1))).reshape(-1, 3)
    tris = (faces[None] + 12 * np.arange(n)[:, None, None]).reshape(-1, 3)
    normals = np.tile(unit, (n, 1))
    return MeshArrays(None, verts.astype(np.float64), tris, normals, np.zeros(tris.shape[0], np.int64))


def _local_mesh(obj_eval, cache: dict) -> MeshArrays | None:
    """Evaluated object-space arrays, cached per evaluated geometry (None: no geometry)."""
    key = obj_eval.data.as_pointer() if obj_eval.data is not None else obj_eval.as_pointer()
    if key not in cache:
        if obj_eval.type == "POINTCLOUD":
            cache[key] = _point_spheres(obj_eval.data)
            return cache[key]
        try:
            me = obj_eval.to_mesh()
        except RuntimeError:
            me = None  # an object without geometry (empty text, a curve with no extrusion)
        if me is None:
            cache[key] = None
        else:
            local = read_local(me)
            cache[key] = local if local.tris.size else None
            obj_eval.to_mesh_clear()
    return cache[key]


def _instance_source(inst, rendered, which, selected):
    """``(name, objects it depends on)`` of one depsgraph instance, or None when it casts nothing."""
    obj = inst.object.original
    if obj.type not in MESH_LIKE or not blocks_light(obj, instanced=inst.is_instance):
        return None
    if inst.is_instance:  # the instancer (an empty, a mesh, a particle system's object) decides
        owner = inst.parent.original if inst.parent is not None else obj
        if owner.name_full not in rendered or not blocks_light(owner) or not _chosen(owner, which, selected):
            return None
        if owner == obj:  # the object's own evaluated geometry (a curve's mesh, a mesh's points)
            return obj.name, [obj]
        return f"{owner.name} › {obj.name}", [owner, obj]
    if obj.name_full not in rendered or not shows_itself(obj) or not _chosen(obj, which, selected):
        return None
    if obj.type in SELF_EVALUATED:
        return None  # its geometry comes as its own instance (counted there, once)
    return obj.name, [obj]


def occluder_sources(context, depsgraph, receivers, which: str) -> list:
    """Everything that blocks light besides the receivers (module doc). Instances of a receiver
    are occluders too; objects hidden only in the viewport are read as the viewport holds them
    (an object disabled in viewports, which the viewport does not evaluate, without its modifiers)."""
    if which == "NONE":
        return []
    receiver_names = {o.name_full for o in receivers}
    rendered = rendered_objects(context.view_layer)
    selected = {o.name_full for o in context.selected_objects}
    sources, cache, seen = {}, {}, set()
    for inst in depsgraph.object_instances:
        seen.add(inst.object.original.name_full)
        found = _instance_source(inst, rendered, which, selected)
        if found is None or (not inst.is_instance and inst.object.original.name_full in receiver_names):
            continue
        _add(sources, found, _local_mesh(inst.object, cache), np.array(inst.matrix_world, np.float64),
             inst.is_instance)
    for obj in _hidden_in_viewport(context, rendered, seen | receiver_names, which, selected):
        _add(sources, (obj.name, [obj]), _local_mesh(obj.evaluated_get(depsgraph), cache),
             np.array(obj.matrix_world, np.float64), False)
    return list(sources.values())


def _hidden_in_viewport(context, rendered, seen, which, selected) -> list:
    """Rendered, light-blocking objects the viewport's depsgraph does not list (hidden there)."""
    return [o for o in context.view_layer.objects if o.name_full in rendered and o.name_full not in seen
            and o.type in MESH_LIKE and blocks_light(o) and shows_itself(o) and _chosen(o, which, selected)]


def _add(sources, found, local, matrix, is_instance) -> None:
    if local is None:
        return
    name, depends = found
    A, t, _, _ = world_transform(matrix)
    src = sources.setdefault(name, OccluderSource(name, [], depends))
    src.triangles.append(local.verts[local.tris] @ A.T + t)
    src.placed.append((local, matrix, is_instance))
