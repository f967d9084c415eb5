"""Texel bakes in the file: the atlas image of an object's texel bake, written after a finished
bake and read back (its bake points are :mod:`..scene.texel_points`).

Storage: one float image per object, named ``PRT <object>`` (:func:`image_name`), scene linear
data (Non-Color), packed into the .blend as OpenEXR. Its pixels are the
:class:`prt_addon.texels.Atlas` of the float stream of :mod:`prt_addon.packing` followed by one
validity float (1: baked from a point of the surface; 0: gutter or filled), so the layout for
K coefficients holds ``K + 1`` floats per texel mono and ``3K + 1`` RGB.

Ownership and metadata: the image carries the mark ``prt_owner`` (:data:`OWNER_MARK`) and the
bake's :class:`prt_addon.bake_meta.BakeMeta` (``domain="TEXEL"``) under ``prt_bake``; the mesh
keeps the same metadata under ``prt_texel_bake`` and the image itself (an ID reference, which
also keeps the image alive in the file) under ``prt_texel_image``. An image of that name
without the mark is the user's and is never overwritten. A vertex bake and a texel bake of one
mesh live side by side.
"""

from __future__ import annotations

import numpy as np

from ...prt_addon import cpca, packing, seams, texels
from ...prt_addon.bake_meta import BakeMeta, BakeMetaError
from .. import guard
from ..scene.geometry import SceneDataError
from .vertex_attributes import META_KEY as VERTEX_META_KEY
from .vertex_attributes import OWNER_MARK, cluster_problem, read_clusters
from .vertex_attributes import read_meta as read_any_meta

META_KEY = "prt_texel_bake"
IMAGE_KEY = "prt_texel_image"
RADIANCE_KEY = "prt_texel_radiance"  # the radiance image renders read beyond the layout groups
CLUSTERS_KEY = "prt_texel_glossy_clusters"  # a glossy texel bake's cluster table (:mod:`prt_addon.cpca`)
IMAGE_OWNER = "prt_owner"
IMAGE_META = "prt_bake"


def image_name(obj) -> str:
    return f"PRT {obj.name}"


def is_ours(image) -> bool:
    return image.get(IMAGE_OWNER) == OWNER_MARK


def complete_image(values: np.ndarray, target, usable=None):
    """Point values (P, F) of a :class:`..scene.texel_points.TexelTarget` → the filled,
    seam-stitched texel image (H, W, F + 1) with the validity float last, and the validity (H, W)."""
    pts = target.points
    flat, known = texels.resolve(values.reshape(pts.P, -1), pts, usable)
    H, W = pts.H, pts.W
    fallback = None
    if usable is not None:
        every, covered = texels.resolve(values.reshape(pts.P, -1), pts)
        fallback = (every.reshape(H, W, -1), covered.reshape(H, W))
    filled = texels.fill(flat.reshape(H, W, -1), known.reshape(H, W), fallback=fallback)
    if target.seam:
        filled = seams.stitch(filled, known.reshape(H, W), *target.seam)
    return np.concatenate([filled, known.reshape(H, W, 1).astype(np.float64)], axis=2), known.reshape(H, W)


def write_image(obj, image_values: np.ndarray, meta: BakeMeta, table=None):
    """Write the atlas of ``image_values`` (H, W, F) into the object's image (made or reused) and
    record it on the mesh (``table``: a glossy bake's cluster table, kept as :data:`CLUSTERS_KEY`);
    returns the image."""
    import bpy

    H, W, F = image_values.shape
    atlas = texels.Atlas(H, W, F)
    pixels = atlas.pack(image_values)
    h, w = atlas.size
    name = image_name(obj)
    image = bpy.data.images.get(name)
    if image is not None and not is_ours(image):
        raise SceneDataError(f"an image named '{name}' exists that PRT Bake did not write: nothing written")
    if image is not None and tuple(image.size) != (w, h):
        guard.remove(image)
        image = None
    guard.keep(obj.data, image)
    if image is None:
        image = bpy.data.images.new(name, w, h, alpha=True, float_buffer=True)
    image.colorspace_settings.is_data = True  # transport, not colour: no view transform
    image.alpha_mode = "CHANNEL_PACKED"
    # float32 on the GPU too (Blender's default for Eevee is half floats, which add up to 3e-4 of
    # the brightest pixel here: forest, degree 2, the SH sum partly cancelling their rounding)
    image.use_half_precision = False
    image.pixels.foreach_set(np.ascontiguousarray(pixels, np.float32).ravel())
    image.file_format = "OPEN_EXR"
    image.pack()
    image[IMAGE_OWNER] = OWNER_MARK
    image[IMAGE_META] = meta.to_dict()
    obj.data[IMAGE_KEY] = image
    obj.data[META_KEY] = meta.to_dict()
    if table is not None:
        obj.data[CLUSTERS_KEY] = np.asarray(table, np.float32)
    elif CLUSTERS_KEY in obj.data:
        del obj.data[CLUSTERS_KEY]
    return image


def read_meta(mesh) -> BakeMeta | None:
    """The checked metadata of ``mesh``'s texel bake, or None."""
    return read_any_meta(mesh, META_KEY)


def texel_shown(texel: BakeMeta | None, vertex: BakeMeta | None) -> bool:
    """Of the two bakes a mesh may hold, is the texel one (its metadata ``texel``, or None) the one
    it shows? The newer is (their stamps are to the microsecond; a tie, from older files: texel)."""
    return texel is not None and (vertex is None or texel.baked_at >= vertex.baked_at)


def shown_texel_meta(mesh) -> BakeMeta | None:
    """The metadata of ``mesh``'s texel bake where it is whole and the bake the mesh shows
    (:func:`texel_shown`), else None: what the light writers read (an older texel bake under a
    newer vertex bake has no light images to write)."""
    if META_KEY not in mesh or texel_problem(mesh):
        return None  # a damaged bake is shown as damaged elsewhere, never stops the others
    meta = read_meta(mesh)
    try:
        vertex = read_any_meta(mesh)
    except BakeMetaError:
        vertex = None  # shown as damaged elsewhere
    return meta if texel_shown(meta, vertex) else None


def is_baked_any(obj) -> bool:
    """Does ``obj`` hold a vertex or a texel bake?"""
    return obj.type == "MESH" and (obj.data.get(VERTEX_META_KEY) is not None or obj.data.get(META_KEY) is not None)


def texel_problem(mesh) -> str | None:
    """Why ``mesh``'s texel bake cannot be used (damaged metadata, its image or UV map gone or of
    another size), or None — checked before anything reads it."""
    import bpy

    try:
        meta = read_meta(mesh)
    except BakeMetaError as exc:
        return str(exc)
    if meta is None:
        return "not baked per texel"
    image = mesh.get(IMAGE_KEY)
    if not isinstance(image, bpy.types.Image) or image.name not in bpy.data.images:
        return "the image of its texel bake is missing: bake again"
    h, w = texels.Atlas(meta.resolution, meta.resolution, meta.texel_floats()).size
    if tuple(image.size) != (w, h):
        return f"image '{image.name}' is {image.size[0]}×{image.size[1]}, its bake needs {w}×{h}: bake again"
    problem = cluster_problem(mesh, meta, CLUSTERS_KEY)
    if problem:
        return problem
    if meta.uv_map not in mesh.uv_layers:
        return f"its UV map '{meta.uv_map}' is gone: bake again (or bring the UV map back)"
    return None


def read_texel_transport(obj):
    """An object's texel bake: ``(T, valid, meta)`` — T (H, W, K) float32 mono or (H, W, K, 3) RGB,
    row 0 at the image's bottom (texel ``(r, c)`` at UV ``((c + 0.5)/W, (r + 0.5)/H)``); ``valid``
    (H, W) bool: texels baked from the surface (not gutter or filled); ``meta`` the bake's
    metadata as a dict. The shading of a texel is ``Σ_k L_k T_k``, as for vertices.

    Raises ``KeyError`` if the object holds no texel bake or its image is missing."""
    T, valid, _, meta = _read_atlas(obj.data if hasattr(obj, "data") else obj)
    return T, valid, meta.to_dict()


def _read_atlas(mesh) -> tuple:
    """``(T, valid, the atlas's floats after the transport (R, R, extra), meta)`` of a texel bake,
    checked first (KeyError: no texel bake, or one that cannot be read — its UV map aside: the
    values stand without it)."""
    meta = read_meta(mesh)
    if meta is None:
        raise KeyError(f"'{mesh.name}' has no PRT texel bake")
    problem = texel_problem(mesh)
    if problem and "UV map" not in problem:
        raise KeyError(f"'{mesh.name}': {problem}")
    values = _atlas_values(mesh, meta)
    R, F = meta.resolution, packing.float_count(meta.K, meta.rgb)
    T = values[..., :F].reshape(R, R, meta.K, 3) if meta.rgb else values[..., :F].reshape(R, R, meta.K)
    return np.ascontiguousarray(T), values[..., -1] > 0.5, values[..., F:-1], meta


def _atlas_values(mesh, meta) -> np.ndarray:
    """The texel bake's atlas unpacked: (R, R, floats) float32."""
    R = meta.resolution
    atlas = texels.Atlas(R, R, meta.texel_floats())
    h, w = atlas.size
    pixels = np.empty(w * h * 4, np.float32)
    mesh.get(IMAGE_KEY).pixels.foreach_get(pixels)
    return atlas.unpack(pixels.reshape(h, w, 4))


def read_texel_glossy(obj):
    """A glossy texel bake: ``(T (R, R, K) or (R, R, K, 3), its texels' compressed matrices
    (:class:`prt_addon.cpca.Compressed` over the R² texels, row ``r·R + c``), valid (R, R), meta)``,
    read as untrusted data (KeyError where it cannot be read)."""
    mesh = obj.data if hasattr(obj, "data") else obj
    T, valid, stream, meta = _read_atlas(mesh)
    if not meta.clusters:
        raise KeyError(f"'{mesh.name}' holds no glossy texel bake")
    table = read_clusters(mesh, meta, CLUSTERS_KEY)
    return T, cpca.from_stored(stream.reshape(meta.resolution ** 2, -1), table, meta.clusters, meta.basis,
                               meta.compression_error), valid, meta


def has_texel_bake(obj) -> bool:
    return obj.type == "MESH" and (META_KEY in obj.data or IMAGE_KEY in obj.data)


def remove_texel_bake(obj) -> bool:
    """Remove ``obj``'s texel bake, its source node group and its image (each if ours and used by
    nothing else)."""
    import bpy

    from ...shaders.texel_nodes import source_group_name

    mesh = obj.data
    group = bpy.data.node_groups.get(source_group_name(obj))
    guard.keep(mesh)
    if group is not None and group.get("prt_texel_source") and guard.users(group) == 0:
        guard.remove(group)
    image = mesh.get(IMAGE_KEY)
    found = META_KEY in mesh or image is not None
    for key in (META_KEY, IMAGE_KEY, CLUSTERS_KEY):
        if key in mesh:
            del mesh[key]
    _remove_if_unused(image)
    remove_radiance(mesh)
    return found


def light_image(obj, name: str, width: int, height: int):
    """``obj``'s image of the light renders read per texel (:data:`RADIANCE_KEY`: a texel bake's
    radiance, or a glossy texel bake's incident light): the one recorded on its mesh, or made (or
    remade at another size) as ``name`` — float32, data, ours."""
    import bpy

    image = obj.data.get(RADIANCE_KEY)
    image = image if isinstance(image, bpy.types.Image) and image.name in bpy.data.images else None
    if image is not None and tuple(image.size) == (width, height):
        return image
    # a change to the file: guarded (its own change where a light handler asks, e.g. after the image was deleted)
    return guard.change(lambda: _made_light_image(obj, name, width, height, image))


def _made_light_image(obj, name, width, height, old):
    import bpy

    if old is not None:
        guard.remove(old)
    guard.keep(obj.data)
    image = bpy.data.images.new(name, width, height, alpha=True, float_buffer=True)
    image.colorspace_settings.is_data = True  # light, not colour: no view transform
    image.use_half_precision = False
    image[IMAGE_OWNER] = OWNER_MARK
    obj.data[RADIANCE_KEY] = image
    return image


def remove_radiance(mesh) -> None:
    """Remove the radiance image renders read of ``mesh``'s texel bake (ours, used by nothing else)."""
    image = mesh.get(RADIANCE_KEY)
    if RADIANCE_KEY in mesh:
        guard.keep(mesh)
        del mesh[RADIANCE_KEY]
    _remove_if_unused(image)


def _remove_if_unused(image) -> None:
    import bpy

    image = image if isinstance(image, bpy.types.Image) and image.name in bpy.data.images else None
    if image is not None and hasattr(image, "pixels") and is_ours(image) and guard.unused(image):
        guard.remove(image)
