"""Renders of texel bakes beyond the layout groups: the radiance ``Σ_k L_k T_k`` per texel (RGB)
written into one float image on each light change, read by one Image Texture (any degree).

A texel layout group sums the SH in the material — quick to compile in Eevee up to degree 3 mono
/ 2 RGB (:data:`shaders.budgets.LAYOUT_GROUP_MAX_DEGREE`), minutes beyond (a degree-4 RGB texel
material did not compile in 8 minutes). A texel bake of a higher degree shown in renders gets
the "PRT Radiance Texels" group (:func:`shaders.texel_nodes.build_radiance_layout_group`) over
its object's image ``PRT Radiance <object>`` (R × R, RGBA float, the bake's UV map), which
:func:`update` rewrites from :func:`..show.light_state.apply_light` — a light edit, an
environment switch, every frame change — when PRT shading is assigned, and when a file is
opened (the image is generated, not packed: a light change would rewrite it anyway, so the file
does not carry it). The transport is read from the atlas once per bake and kept (:data:`_cache`).
"""

from __future__ import annotations

import numpy as np

from ...shaders import budgets
from ..store import texel_images
from ..store.originals import is_prt_copy
from . import radiance_streams

_cache: dict = {}  # (mesh pointer, bake id) → T (R, R, K) or (R, R, K, 3) float32


def image_name(obj) -> str:
    return f"PRT Radiance {obj.name}"


def beyond_budget(meta) -> bool:
    """Is this texel bake beyond the texel layout groups (rendered through its radiance image)?"""
    return budgets.layout_group_degree(meta.degree, meta.rgb) < meta.degree


def _transport(obj, meta):
    key = (obj.data.as_pointer(), meta.bake_id)
    if key not in _cache:
        if len(_cache) > 16:
            _cache.clear()
        _cache[key] = np.ascontiguousarray(texel_images.read_texel_transport(obj)[0], np.float32)
    return _cache[key]


def radiance_image(obj, meta):
    """``obj``'s radiance image (made, or remade at the bake's resolution), recorded on its mesh."""
    return texel_images.light_image(obj, image_name(obj), meta.resolution, meta.resolution)


def write(obj, light) -> bool:
    """Write ``obj``'s radiance image under ``light``; False when it has no texel bake beyond the budget."""
    meta = texel_images.shown_texel_meta(obj.data)
    if meta is None or meta.mode == "GLOSSY" or not beyond_budget(meta):
        return False  # a glossy texel bake's light: texel_glossy
    T = _transport(obj, meta)
    R = meta.resolution
    flat = T.reshape(R * R, *T.shape[2:])
    pixels = np.ones((R * R, 4), np.float32)
    pixels[:, :3] = radiance_streams.radiance(flat, light)
    image = radiance_image(obj, meta)
    image.pixels.foreach_set(pixels.ravel())
    image.update()
    return True


def update(scene, light) -> int:
    """Write the radiance image of every texel bake beyond the budget that ``scene`` shows in
    renders (a scene without the radiance flag: one property lookup)."""
    if not scene.get(radiance_streams.FLAG):
        return 0
    return sum(write(obj, light) for obj in scene.objects
               if obj.type == "MESH" and obj.data.library is None and texel_images.META_KEY in obj.data
               and any(is_prt_copy(s.material) for s in obj.material_slots))
