"""Glossy texel bakes on screen: per texel the incident radiance ``M·L`` and the diffuse ``T·L``
under the current light, from the texels' compressed matrices (:mod:`prt_addon.cpca`: the light
through each cluster's matrices once, then a short weighted sum a texel).

Renders: written on each light change into one float atlas image, ``PRT Glossy <object>`` (the
display stream of :mod:`.glossy_streams` per texel — ``M·L`` k-major RGB, then ``T·L`` — in the
tile layout of :class:`prt_addon.texels.Atlas`), recorded on the mesh where a texel bake's
radiance image is (``texel_images.RADIANCE_KEY``: re-bakes and Clear remove it), read by the
object's source group and the "PRT Glossy Texels" group, which evaluates the view lobe per pixel
(:mod:`shaders.glossy_nodes`) at the degree the renders' groups reach (3: a higher degree renders
band-limited, the viewport shows it whole). The viewport reads :func:`values` of the same texels.
The image is generated, not packed: a light change rewrites it. The texels' rows are read from
the atlas once per bake and kept (:data:`_cache`).
"""

from __future__ import annotations

import numpy as np

from ...prt_addon import packing, sh, texels
from ...shaders import budgets
from ..store import texel_images
from ..store.originals import is_prt_copy
from . import glossy_streams

_cache: dict = {}  # (mesh pointer, bake id) → (T (R², K) or (R², K, 3), the texels' cpca.Compressed)


def image_name(obj) -> str:
    return f"PRT Glossy {obj.name}"


def render_degree(meta) -> int:
    """The degree the renders' glossy groups show of this bake."""
    return budgets.glossy_render_degree(meta.degree)


def floats(degree: int) -> int:
    """Floats per texel of the incident image at ``degree``: ``M·L`` (3K) then ``T·L`` (3)."""
    return packing.display_float_count(sh.sh_count(degree))


def _rows(obj, meta):
    key = (obj.data.as_pointer(), meta.bake_id)
    if key not in _cache:
        if len(_cache) > 16:
            _cache.clear()
        T, comp, _, _ = texel_images.read_texel_glossy(obj)
        _cache[key] = (np.ascontiguousarray(T.reshape(comp.cluster.shape[0], *T.shape[2:]), np.float32), comp)
    return _cache[key]


def values(obj, meta, light, degree: int) -> np.ndarray:
    """Per texel (R², 3K_d + 3) float32 under ``light``: ``M·L`` cut to ``degree`` (k-major RGB), then
    ``T·L`` — the stream :func:`.glossy_streams.stream` gives, per texel."""
    T, comp = _rows(obj, meta)
    full = glossy_streams.stream(comp, T, light)
    K, Kd = meta.K, sh.sh_count(degree)
    incident = full[:, :3 * K].reshape(-1, K, 3)[:, :Kd].reshape(-1, 3 * Kd)
    return np.ascontiguousarray(np.hstack([incident, full[:, 3 * K:]]), np.float32)


def _atlas(meta, degree: int) -> texels.Atlas:
    return texels.Atlas(meta.resolution, meta.resolution, floats(degree))


def _pixels(obj, meta, light, degree: int) -> np.ndarray:
    """:func:`values` in the tile layout: the atlas pixels (height, width, 4) float32."""
    return _atlas(meta, degree).pack(values(obj, meta, light, degree).reshape(meta.resolution, meta.resolution, -1))


def atlas_texture(obj, meta, light):
    """The texels' values under ``light`` at the bake's degree as an RGBA32F GPU texture in the
    tile layout (the viewport's: every degree)."""
    import gpu

    pixels = _pixels(obj, meta, light, meta.degree)
    h, w = pixels.shape[:2]
    return gpu.types.GPUTexture((w, h), format="RGBA32F", data=gpu.types.Buffer("FLOAT", pixels.size,
                                                                                pixels.ravel()))


def incident_image(obj, meta):
    """``obj``'s incident image (made, or remade at the bake's size), recorded on its mesh."""
    h, w = _atlas(meta, render_degree(meta)).size
    return texel_images.light_image(obj, image_name(obj), w, h)


def _shown_meta(obj):
    meta = texel_images.shown_texel_meta(obj.data)
    return meta if meta is not None and meta.mode == "GLOSSY" else None


def write(obj, light) -> bool:
    """Write ``obj``'s incident image under ``light``; False when it has no glossy texel bake."""
    meta = _shown_meta(obj)
    if meta is None:
        return False
    image = incident_image(obj, meta)
    image.pixels.foreach_set(_pixels(obj, meta, light, render_degree(meta)).ravel())
    image.update()
    return True


def update(scene, light) -> int:
    """Write the incident image of every glossy texel bake ``scene`` shows in renders (a scene
    without glossy bakes: one property lookup)."""
    if not scene.get(glossy_streams.FLAG):
        return 0
    return sum(write(obj, light) for obj in scene.objects
               if obj.type == "MESH" and obj.data.library is None and texel_images.META_KEY in obj.data
               and any(is_prt_copy(s.material) for s in obj.material_slots))

