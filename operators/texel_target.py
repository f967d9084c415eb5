"""Per-texel bakes in Blender: the UV map and image of an object's texel bake, its bake points
(:mod:`prt_addon.texels`) and the atlas image written after a finished bake.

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

import contextlib
import dataclasses
from dataclasses import dataclass

import numpy as np

from ..prt_addon import seams, sh, texels
from ..prt_addon.bake_meta import BakeMeta
from .attributes import META_KEY as VERTEX_META_KEY
from .attributes import OWNER_MARK
from .attributes import read_meta as read_any_meta
from .scene_data import MeshArrays, SceneDataError

META_KEY = "prt_texel_bake"
IMAGE_KEY = "prt_texel_image"
IMAGE_OWNER = "prt_owner"
IMAGE_META = "prt_bake"
OVERLAP_NOTE = 0.01  # report UV overlaps above this fraction of the covered texels


@dataclass
class TexelTarget:
    """One receiver baked per texel: its points follow its vertices in the receiver's rows."""

    uv_map: str
    points: texels.TexelPoints
    first: int  # row of the first point within the receiver's part (= its vertex count)
    scale: np.ndarray  # (P,) a texel's side in world units at each point
    seam: tuple = ()  # (uv_one, uv_two): points of the UV seams seen from each side (prt_addon.seams)

    @property
    def rows(self) -> slice:
        return slice(self.first, self.first + self.points.P)


def image_name(obj) -> str:
    return f"PRT {obj.name}"


def is_ours(image) -> bool:
    return image.get(IMAGE_OWNER) == OWNER_MARK


def uv_map_name(obj, wanted: str) -> str:
    """The UV map a texel bake of ``obj`` follows: ``wanted``, or the one used for rendering."""
    layers = obj.data.uv_layers
    if wanted:
        if wanted not in layers:
            names = ", ".join(f"'{u.name}'" for u in layers) or "none"
            raise SceneDataError(f"'{obj.name}' has no UV map '{wanted}' (it has {names}): pick one in "
                                 "Bake › Storage, leave UV Map empty for the render UV map, or Add Lightmap UV")
        return wanted
    render = next((u for u in layers if u.active_render), None) or layers.active
    if render is None:
        raise SceneDataError(f"'{obj.name}' has no UV map, which a texel bake needs: Add Lightmap UV (PRT › "
                             "Bake › Storage) makes one, or store the bake in Vertices")
    return render.name


def check_target(obj, cfg, degree: int) -> None:
    """Refuse what would stop a texel bake of ``obj`` at ``degree`` before anything is done."""
    import bpy

    uv_map_name(obj, cfg.uv_map)
    floats = texels.stream_floats(sh.sh_count(degree), cfg.mode == "INTERREFLECTED")
    atlas = texels.Atlas(cfg.resolution, cfg.resolution, floats)
    problem = atlas.problem()
    if problem:
        raise SceneDataError(f"'{obj.name}': {problem}")
    image = bpy.data.images.get(image_name(obj))
    if image is not None and not is_ours(image):
        raise SceneDataError(f"an image named '{image.name}' exists that PRT Bake did not write: rename it to "
                             f"bake '{obj.name}' per texel (it is left untouched)")


@contextlib.contextmanager
def render_levels(obj, depsgraph):
    """Evaluate ``obj`` with its subdivision modifiers at their render levels (renders read the
    texels through the render level's UVs), then put its viewport levels back."""
    changed = [(m, m.levels) for m in obj.modifiers
               if m.type in {"SUBSURF", "MULTIRES"} and m.show_viewport and m.levels != m.render_levels]
    try:
        for m, _ in changed:
            m.levels = m.render_levels
        if changed:
            depsgraph.update()
        yield
    finally:
        for m, level in changed:
            m.levels = level
        if changed:
            depsgraph.update()


def texel_part(arrays: MeshArrays, uv_map: str, resolution: int) -> tuple:
    """``(arrays with the bake points appended as extra vertices, TexelTarget)``: the points are
    vertices of no triangle; the ray scene keeps the mesh's triangles."""
    if arrays.texel_uv is None:
        raise SceneDataError(f"'{arrays.obj.name}': UV map '{uv_map}' has no data on the evaluated mesh (a "
                             "modifier removed it): pick another UV map")
    points = texels.rasterize(arrays.texel_uv, resolution, resolution)
    corner = None
    if arrays.corner_normals is not None and arrays.tri_loops is not None:
        corner = arrays.corner_normals[arrays.tri_loops]
    if corner is None:
        corner = arrays.normals[arrays.tris]
    pos, normals = texels.surface(points, arrays.verts, arrays.tris, corner)
    scale = texels.texel_size(points, arrays.verts, arrays.tris, arrays.texel_uv)
    seam = seams.find(arrays.tris, arrays.texel_uv, corner, resolution, resolution)
    target = TexelTarget(uv_map, points, arrays.verts.shape[0], scale, seam)
    part = dataclasses.replace(arrays, verts=np.concatenate([arrays.verts, pos]),
                               normals=np.concatenate([arrays.normals, normals]))
    return part, target


def notes_for(obj, target: TexelTarget) -> list:
    covered = int(target.points.covered.sum())
    if covered and target.points.overlapping > OVERLAP_NOTE * covered:
        share = 100.0 * target.points.overlapping / covered
        return [f"'{obj.name}': UV map '{target.uv_map}' overlaps itself ({share:.0f}% of the covered texels are "
                "shared by several faces, which then get one averaged value): Add Lightmap UV (PRT › Bake › "
                "Storage) makes a UV map without overlaps"]
    if not covered:
        return [f"'{obj.name}': UV map '{target.uv_map}' covers no texel inside the 0–1 UV square"]
    return []


def usable_points(inputs, rows: np.ndarray, seed: int) -> np.ndarray:
    """Per point of ``rows`` (global rows of the bake input): False where its probes see mostly
    back faces (it sits inside a wall or under an object sunk into the surface)."""
    fraction = texels.backfacing(inputs.tracer(), inputs.scene_face_normals(), inputs.origins[rows],
                                 inputs.normals[rows], seed)
    return fraction <= texels.BACKFACE_LIMIT


def complete_image(values: np.ndarray, target: TexelTarget, usable=None):
    """Point values (P, F) → the filled, seam-stitched texel image (H, W, F + 1) with the validity
    float last, and the validity (H, W)."""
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


def write_image(obj, image_values: np.ndarray, meta: BakeMeta):
    """Write the atlas of ``image_values`` (H, W, F) into the object's image (made or reused) and
    record it on the mesh; returns the image."""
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
        bpy.data.images.remove(image)
        image = None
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
    return image


def read_meta(mesh) -> BakeMeta | None:
    """The checked metadata of ``mesh``'s texel bake, or None."""
    return read_any_meta(mesh, META_KEY)


def is_baked_any(obj) -> bool:
    """Does ``obj`` hold a vertex or a texel bake?"""
    return obj.type == "MESH" and (obj.data.get(VERTEX_META_KEY) is not None or obj.data.get(META_KEY) is not None)


def shows_texels(obj) -> bool:
    """Is the bake shown (renders, viewport) the texel one? (The newer, when a mesh holds both.)"""
    texel = read_meta(obj.data)
    if texel is None or obj.data.get(IMAGE_KEY) is None:
        return False
    vertex = read_any_meta(obj.data)
    return vertex is None or texel.baked_at >= vertex.baked_at


def shown_meta(obj):
    """The metadata of the bake ``obj`` shows (its texel bake when that is the newer), or None."""
    if obj is None or obj.type != "MESH":
        return None
    return read_meta(obj.data) if shows_texels(obj) else read_any_meta(obj.data)


def storage_text(meta) -> str:
    """Where a bake is stored, in words: "per vertex", "in 256² texels (UV map 'UVMap')"."""
    return {"CORNER": "per face corner", "POINT": "per vertex"}.get(
        meta.domain, f"in {meta.resolution}² texels (UV map '{meta.uv_map}')")


def read_texel_transport(obj):
    """An object's texel bake: ``(T, valid, meta)`` — T (H, W, K) float32 mono or (H, W, K, 3) RGB,
    row 0 at the image's bottom (texel ``(r, c)`` at UV ``((c + 0.5)/W, (r + 0.5)/H)``); ``valid``
    (H, W) bool: texels baked from the surface (not gutter or filled); ``meta`` the bake's
    metadata as a dict. The shading of a texel is ``Σ_k L_k T_k``, as for vertices.

    Raises ``KeyError`` if the object holds no texel bake or its image is missing."""
    mesh = obj.data if hasattr(obj, "data") else obj
    meta = read_meta(mesh)
    image = mesh.get(IMAGE_KEY)
    if meta is None:
        raise KeyError(f"'{mesh.name}' has no PRT texel bake")
    if image is None or not hasattr(image, "pixels"):
        raise KeyError(f"'{mesh.name}': the image of its texel bake is missing: bake again")
    R, floats = meta.resolution, texels.stream_floats(meta.K, meta.rgb)
    atlas = texels.Atlas(R, R, floats)
    h, w = atlas.size
    if tuple(image.size) != (w, h):
        raise KeyError(f"'{mesh.name}': image '{image.name}' is {image.size[0]}×{image.size[1]}, its bake "
                       f"needs {w}×{h}: bake again")
    pixels = np.empty(w * h * 4, np.float32)
    image.pixels.foreach_get(pixels)
    values = atlas.unpack(pixels.reshape(h, w, 4))
    T = values[..., :-1].reshape(R, R, meta.K, 3) if meta.rgb else values[..., :-1].reshape(R, R, meta.K)
    return np.ascontiguousarray(T), values[..., -1] > 0.5, meta.to_dict()


def has_texel_bake(obj) -> bool:
    return obj.type == "MESH" and (META_KEY in obj.data or IMAGE_KEY in obj.data)


def remove_texel_bake(obj) -> bool:
    """Remove ``obj``'s texel bake, its source node group and its image (each if ours and used by
    nothing else)."""
    import bpy

    from ..shaders.texel_nodes import source_group_name

    mesh = obj.data
    group = bpy.data.node_groups.get(source_group_name(obj))
    if group is not None and group.get("prt_texel_source") and group.users == 0:
        bpy.data.node_groups.remove(group)
    image = mesh.get(IMAGE_KEY)
    found = META_KEY in mesh or image is not None
    for key in (META_KEY, IMAGE_KEY):
        if key in mesh:
            del mesh[key]
    image = image if image is not None and image.name in bpy.data.images else None
    if image is not None and hasattr(image, "pixels") and is_ours(image) and image.users == 0:
        bpy.data.images.remove(image)
    return found
