"""The glossy display stream: per-vertex ``M·L`` and ``T·L`` written for the renders on each light change.

Eevee and Cycles cannot multiply a per-vertex matrix by the light, so for every glossy-baked object
that shows PRT in renders, :func:`update` writes the stream the "PRT Glossy" group reads
(:mod:`shaders.glossy_nodes`): the incident radiance ``M·L`` (K × 3) then the diffuse ``T·L``,
as ``_prt_l0 …`` colour attributes in the bake's domain. A bake beyond the renders' attribute
budget (degree > 3) is shaded here instead, per face corner toward the scene's camera
(:func:`toward_camera`: ``_prt_l0`` the diffuse light, ``_prt_l1`` the glossy radiance, read by
the "PRT Glossy Camera" group) — every degree, the view lobe evaluated per corner and
interpolated across faces; rewritten on every light change, frame change and render. It runs from
:func:`..show.light_state.apply_light` — a light edit, an environment switch, every frame change (animated
rotation renders right) — and when PRT shading is assigned. The matrices are read from the
mesh once per bake and kept (:data:`_cache`; the viewport draws from the same, :func:`arrays`);
a light change costs one batched product and the attribute writes.
"""

from __future__ import annotations

import numpy as np

from ...prt_addon import cpca, glossy, glossy_bounce, packing, sh, shading
from ...shaders import budgets, glossy_nodes
from .. import guard
from ..scene.geometry import read_local, to_world
from ..store.originals import is_prt_copy
from ..store.texel_images import META_KEY as TEXEL_META_KEY
from ..store.vertex_attributes import (
    META_KEY,
    AttributeConflict,
    check_writable,
    domain_size,
    meta_problem,
    read_clusters,
    read_meta,
    read_stream,
)

_cache: dict = {}  # (mesh pointer, bake id, degree) → (M (N, K, K[, 3]) float32 or cpca.Compressed, T)


def read_compressed(mesh, meta) -> cpca.Compressed:
    """A compressed glossy bake's rows (:mod:`prt_addon.cpca`), read as untrusted data."""
    stream = packing.unpack(read_stream(mesh, meta.matrix_attributes, domain_size(mesh, meta.domain)),
                            meta.basis + 1, False)
    return cpca.from_stored(stream, read_clusters(mesh, meta), meta.clusters, meta.basis, meta.compression_error)


def read_matrices(mesh, meta) -> np.ndarray:
    """A glossy bake's transfer matrices M (N, K, K) float32 per stored row — with bounced light
    (``meta.rgb``) per channel, (N, K, K, 3) (:mod:`prt_addon.glossy_bounce`); a compressed bake's
    as its clusters keep them."""
    if meta.clusters:
        packed = cpca.vector_matrices(read_compressed(mesh, meta).reconstruct(), meta.K, meta.rgb).astype(np.float32)
    else:
        floats = packing.matrix_float_count(meta.K, meta.rgb)
        packed = packing.unpack(read_stream(mesh, meta.matrix_attributes, domain_size(mesh, meta.domain)), floats,
                                False)
    return glossy_bounce.unpack_rgb(packed, meta.K) if meta.rgb else glossy.unpack_symmetric(packed, meta.K)


def read_diffuse(mesh, meta) -> np.ndarray:
    """The diffuse transport (N, K) or (N, K, 3) float32 of a bake stored per vertex or face corner."""
    return packing.unpack(read_stream(mesh, meta.attributes, domain_size(mesh, meta.domain)), meta.K, meta.rgb)


def arrays(obj, meta, degree: int):
    """``(M, T)`` of a glossy bake cut to ``degree`` (the viewport's: the bake's; the renders':
    :func:`shaders.budgets.glossy_render_degree`), per stored row: read once per bake and kept."""
    key = (obj.data.as_pointer(), meta.bake_id, degree)
    if key not in _cache:
        K = sh.sh_count(degree)
        T = read_diffuse(obj.data, meta)
        if meta.clusters and degree == meta.degree:  # relit per cluster (:func:`prt_addon.cpca.incident`)
            M = read_compressed(obj.data, meta)
        else:
            M = np.ascontiguousarray(read_matrices(obj.data, meta)[:, :K, :K])
        if len(_cache) > 64:  # bakes replaced many times over: start again
            _cache.clear()
        _cache[key] = (M, np.ascontiguousarray(T[:, :K]))
    return _cache[key]


def stream(M, T, light) -> np.ndarray:
    """The display stream (N, 3K + 3) float32 under ``light``: ``M·L`` (k-major, RGB), then ``T·L``
    — ``M`` (N, K, K), per channel (N, K, K, 3) or compressed (:class:`prt_addon.cpca.Compressed`),
    ``T`` (N, K) or (N, K, 3) (bounced light)."""
    K, rgb = T.shape[1], T.ndim == 3
    L = sh.fit_coeffs(light, K, np.float32)
    if isinstance(M, cpca.Compressed):
        incident = cpca.incident(M, K, rgb, L)
    else:
        incident = glossy_bounce.apply(M, L) if M.ndim == 4 else glossy.apply(M, L)
    diffuse = np.einsum("nkc,kc->nc", T, L) if rgb else T @ L
    return np.hstack([incident.reshape(T.shape[0], 3 * K), diffuse]).astype(np.float32)


FLAG = "prt_glossy_bakes"  # scene ID property: the file may hold glossy bakes (saved, undone with the data)


def mark_glossy(scenes) -> None:
    """A glossy bake was written: every scene's light changes look for glossy objects again."""
    for scene in scenes:
        if scene.library is None:
            guard.keep_property(scene, FLAG)
            scene[FLAG] = True


def _is_glossy(mesh, key: str = META_KEY) -> bool:
    meta = mesh.get(key)  # the raw property: no schema parse for the (many) other bakes
    return hasattr(meta, "get") and meta.get("mode") == "GLOSSY"


def write(obj, light, camera_only: bool = False) -> bool:
    """Write ``obj``'s display stream under ``light``; False when it has no current glossy bake
    (``camera_only``: or when its renders do not depend on the camera)."""
    mesh = obj.data
    if not _is_glossy(mesh) or meta_problem(mesh) or len(mesh.vertices) == 0:
        return False  # a damaged bake is shown as damaged (meta_problem), never stops the others
    meta = read_meta(mesh)
    if meta is None or meta.mode != "GLOSSY":
        return False
    camera = budgets.glossy_render_degree(meta.degree) < meta.degree
    if camera_only and not camera:
        return False
    names = glossy_nodes.CAMERA_ATTRIBUTES if camera else glossy_nodes.attribute_names(sh.sh_count(meta.degree))
    try:
        check_writable(mesh, names)
    except AttributeConflict:
        return False  # the user's own attribute of that name stays untouched (the bake reports it)
    if camera:
        scene = next(iter(obj.users_scene), None)
        if scene is None or scene.camera is None:
            return False  # no camera to shade toward: a render would have none either
        write_colors(mesh, names, toward_camera(obj, meta, light, scene.camera), "CORNER")
        return True
    M, T = arrays(obj, meta, meta.degree)
    write_colors(mesh, names, packing.pack(stream(M, T, light)), meta.domain)
    return True


def _eye(camera, points) -> np.ndarray:
    """Unit directions (N, 3) from ``points`` toward ``camera`` (an orthographic one: its axis)."""
    m = np.array(camera.matrix_world)
    if camera.type == "CAMERA" and camera.data.type == "ORTHO":
        return np.broadcast_to(m[:3, 2] / np.linalg.norm(m[:3, 2]), points.shape)
    return sh.normalize_dirs(m[:3, 3] - points)


def _per_corner(items, name: str) -> np.ndarray:
    out = np.empty(len(items), np.int32)
    items.foreach_get(name, out)
    return out.astype(np.int64)


def toward_camera(obj, meta, light, camera) -> list:
    """Per face corner of ``obj``'s mesh, toward ``camera``: ``[D(x) · diffuse weight · T·L (the
    diffuse light, times the material's albedo in the group), W(x) · lobe radiance]`` (C, 3)
    float32 each (:func:`prt_addon.shading.glossy_parts`, the corner's own normal and slot)."""
    mesh = obj.data
    world = to_world(read_local(mesh), obj.matrix_world)
    M, T = arrays(obj, meta, meta.degree)
    K = T.shape[1]
    values = stream(M, T, light)
    corners = _per_corner(mesh.loops, "vertex_index")
    rows = corners if meta.domain == "POINT" else np.arange(corners.shape[0])
    slots = np.repeat(_per_corner(mesh.polygons, "material_index"), _per_corner(mesh.polygons, "loop_total"))
    finishes = meta.finishes()
    slots = np.minimum(slots, len(finishes) - 1)  # a slot added after the bake: the last one's
    normals = world.corner_normals if world.corner_normals is not None else world.normals[corners]
    layer, glossy_part = shading.glossy_parts(values[rows, :3 * K].reshape(-1, K, 3), normals,
                                              _eye(camera, world.verts[corners]), finishes, slots)
    weight = np.array([f.dielectric_weight for f in finishes])[slots]
    diffuse_light = (layer * weight)[:, None] * values[rows, 3 * K:]
    return [diffuse_light.astype(np.float32), glossy_part.astype(np.float32)]


OWN_WRITES: set = set()  # meshes whose next geometry update is a display stream written here, not an edit


def write_colors(mesh, names, values, domain: str) -> None:
    """Write ``values`` (one (N, 3) or (N, 4) array per name) into PRT's FLOAT_COLOR attributes of
    ``domain`` (made, or remade when of another type or domain); the mesh is tagged once, and
    marked in :data:`OWN_WRITES` so the viewport keeps its batches (the light changed, not the mesh)."""
    OWN_WRITES.add(mesh.as_pointer())
    for name, group in zip(names, values):
        attr = mesh.attributes.get(name)
        if attr is None or attr.domain != domain or attr.data_type != "FLOAT_COLOR":
            if attr is not None:
                mesh.attributes.remove(attr)
            attr = mesh.attributes.new(name, "FLOAT_COLOR", domain)
        group = np.asarray(group, np.float32)
        if group.shape[1] == 3:
            group = np.hstack([group, np.ones((group.shape[0], 1), np.float32)])
        attr.data.foreach_set("color", group.ravel())
    mesh.update()


def update(scene, light, camera_only: bool = False) -> int:
    """Write the display stream of every glossy object of ``scene`` that shows PRT in renders
    (``camera_only``: of those shaded toward the camera — before a render, the camera may have
    moved). A scene without the :data:`FLAG` costs one property lookup (light changes stay flat
    in the object count); a flagged scene found holding no glossy bake any more loses the flag."""
    if not scene.get(FLAG):
        return 0
    written, glossy_meshes = 0, 0
    for obj in scene.objects:
        if obj.type != "MESH" or not _is_glossy(obj.data):
            glossy_meshes += obj.type == "MESH" and _is_glossy(obj.data, TEXEL_META_KEY)  # texel_glossy's
            continue
        glossy_meshes += 1
        if obj.data.library is None and any(is_prt_copy(s.material) for s in obj.material_slots):
            written += write(obj, light, camera_only)
    if not glossy_meshes and scene.library is None:
        scene[FLAG] = False
    return written
