"""What each kind of bake hands the viewport: an :class:`Entry` per object (degree, note, cache
key) whose ``make`` builds its :class:`shaders.viewport.DrawItem` under a light.

* attribute bakes (per vertex, per face corner): the stored groups per drawn vertex, times the
  albedo of each face corner's material (mono), at the highest degree the viewport's vertex
  inputs hold;
* texel bakes: one vertex per face corner with its UV, the atlas as a texture (any degree);
* glossy bakes: per drawn vertex the incident radiance ``M·L`` and the diffuse ``T·L`` — the
  display stream the renders get (:mod:`.glossy_streams`, on the matrices it keeps) — and each
  material slot's lobe.

Only :mod:`.storage` and :mod:`.transfer` call this module: it is the kinds' viewport part.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ...prt_addon import layers, lobes, packing, sh
from ...shaders import budgets, viewport, viewport_programs
from ..scene import albedo as albedo_mod
from ..scene.geometry import read_local
from ..store.originals import original_of
from . import glossy_streams, texel_glossy

_glossy_rows: dict = {}  # object identity → (key, the light-independent arrays of a glossy item)


@dataclass
class Entry:
    """The per-object part of a draw item that only a bake, an edit or a material change alters;
    ``make(obj_eval, key, light)`` → the DrawItem (``key``: this entry's key and the frame)."""

    degree: int
    note: str
    key: tuple
    deforms: bool
    make: Callable


def forget(identity: int) -> None:
    _glossy_rows.pop(identity, None)


def clear_cache() -> None:
    _glossy_rows.clear()


def deforms(obj, scene) -> bool:
    return bool(obj.is_deform_modified(scene, "PREVIEW") or getattr(obj.data, "shape_keys", None))


def material_key(obj) -> tuple:
    key = []
    for slot in obj.material_slots:
        src = albedo_mod.material_source(original_of(slot.material))
        key.append((src.kind, tuple(src.color), src.attribute, src.image.name if src.image else ""))
    return tuple(key)


def _corner_albedo(obj_eval, arrays, sources, rgb: bool, slot_weight=None) -> np.ndarray:
    """(T, 3, 3) float32: each triangle corner's material albedo (ones for RGB diffuse bakes, which
    carry theirs), scaled per material slot by ``slot_weight`` (a glossy bake's diffuse weight)."""
    if rgb:
        return np.ones((arrays.tris.shape[0], 3, 3), np.float32)
    return albedo_mod.corner_albedo(obj_eval.original, arrays, sources, [], slot_weight).astype(np.float32)


def drawn_rows(obj_eval, storage, names, rgb, slot_weight=None) -> tuple:
    """``(positions, groups, albedo, indices or None, normals, material slot of each drawn
    triangle, the stored row of each drawn vertex or None when they are the same)`` of an object's
    drawn vertices: per face corner where the bake is (``storage.drawn_corners``) or the albedo
    varies at a vertex, else shared vertices."""
    sources = [] if rgb else albedo_mod.sources_for(obj_eval.original)
    arrays = read_local(obj_eval.data, with_uv=any(s.kind == "image" for s in sources),
                        colors=albedo_mod.needed_attributes(sources))
    arrays.verts = arrays.verts.astype(np.float32)  # object space, as the shader takes it
    V, tris, slots = arrays.verts.shape[0], arrays.tris, arrays.tri_material
    groups = np.empty((len(names), storage.rows(obj_eval.data), 4), np.float32)
    for i, name in enumerate(names):
        obj_eval.data.attributes[name].data.foreach_get("color", groups[i].reshape(-1))
    corner = _corner_albedo(obj_eval, arrays, sources, rgb, slot_weight)
    stored = storage.drawn_corners(arrays)
    if stored is not None:
        flat, normals = stored
        return (arrays.verts[tris.ravel()], np.ascontiguousarray(groups[:, flat]), corner.reshape(-1, 3), None,
                normals.astype(np.float32), slots, flat)
    normals = arrays.normals.astype(np.float32)
    per_vertex = np.zeros((V, 3), np.float32)
    per_vertex[tris.ravel()] = corner.reshape(-1, 3)
    if np.array_equal(per_vertex[tris], corner):  # one albedo per vertex: share vertices
        return arrays.verts, groups, per_vertex, tris.astype(np.int32), normals, slots, None
    flat = tris.ravel()
    return (arrays.verts[flat], np.ascontiguousarray(groups[:, flat]), corner.reshape(-1, 3), None, normals[flat],
            slots, flat)


def attribute_entry(obj_eval, scene, meta, storage) -> Entry:
    """A diffuse bake stored per vertex or per face corner."""
    original = obj_eval.original
    degree = meta.degree  # every degree: beyond the vertex inputs through a stream texture
    names = meta.attributes[:packing.attribute_count(sh.sh_count(degree), meta.rgb)]
    fits = budgets.fits_viewport_inputs(degree, meta.rgb)
    program = viewport_programs.ATTRIBUTES if fits else viewport_programs.STREAM
    note = ""
    key = (meta.bake_id, degree, meta.domain, len(obj_eval.data.vertices), len(obj_eval.data.polygons),
           material_key(original))

    def make(obj_eval, key, light):
        def build():
            return drawn_rows(obj_eval, storage, names, meta.rgb)[:4]
        return viewport.DrawItem(original.as_pointer(), original.name, key, obj_eval.matrix_world, degree, meta.rgb,
                                 build, note, program=program)
    return Entry(degree, note, key, deforms(original, scene), make)


def texel_entry(obj_eval, scene, meta, image) -> Entry:
    """A texel bake: one vertex per face corner (UV seams split vertices), its UV and albedo
    (mono: the material's at the corner); the atlas is the item's texture."""
    import gpu

    original = obj_eval.original
    key = (meta.bake_id, image.name, len(obj_eval.data.polygons), material_key(original))

    def build():
        sources = [] if meta.rgb else albedo_mod.sources_for(original)
        arrays = read_local(obj_eval.data, with_uv=any(s.kind == "image" for s in sources),
                            colors=albedo_mod.needed_attributes(sources), texel_uv=meta.uv_map)
        if arrays.texel_uv is None:
            raise ValueError(f"its UV map '{meta.uv_map}' is missing from the evaluated mesh")
        corner = _corner_albedo(obj_eval, arrays, sources, meta.rgb)
        return (arrays.verts[arrays.tris.ravel()].astype(np.float32),
                arrays.texel_uv.reshape(-1, 2).astype(np.float32), corner.reshape(-1, 3), None)

    def make(obj_eval, key, light):
        return viewport.DrawItem(original.as_pointer(), original.name, key, obj_eval.matrix_world, meta.degree,
                                 meta.rgb, build, "", texture=lambda: gpu.texture.from_image(image),
                                 resolution=int(meta.resolution), program=viewport_programs.TEXELS)
    return Entry(meta.degree, "", key, deforms(original, scene), make)


def _glossy_look(meta) -> tuple:
    """``(finishes — one per material slot, part of a batch's key —, the panel's note on lobes
    sharper than the degree, the item's GlossyLook)`` of a glossy bake, at its degree."""
    look = tuple(meta.finishes())
    note = "; ".join(dict.fromkeys(w for r in meta.roughness if (w := lobes.clamp(r, meta.degree)[1])))
    return look, note, viewport.GlossyLook([layers.terms(f, meta.degree) for f in look])


def texel_glossy_entry(obj_eval, scene, meta) -> Entry:
    """A glossy texel bake: per drawn corner its UV, normal and weighted albedo; the texels' ``M·L``
    and ``T·L`` under the light in the item's atlas texture (:func:`.texel_glossy.values`, every
    degree), so the light keys the batch."""
    original = obj_eval.original
    look, note, gloss = _glossy_look(meta)
    key = (meta.bake_id, meta.degree, meta.domain, len(obj_eval.data.polygons), material_key(original), look)

    def build():
        sources = albedo_mod.sources_for(original)
        arrays = read_local(obj_eval.data, with_uv=any(s.kind == "image" for s in sources),
                            colors=albedo_mod.needed_attributes(sources), texel_uv=meta.uv_map)
        if arrays.texel_uv is None:
            raise ValueError(f"its UV map '{meta.uv_map}' is missing from the evaluated mesh")
        corner = _corner_albedo(obj_eval, arrays, sources, False, meta.diffuse_weight)
        flat = arrays.tris.ravel()
        normals = arrays.corner_normals[arrays.tri_loops.ravel()] if arrays.corner_normals is not None \
            else arrays.normals[flat]
        return (arrays.verts[flat].astype(np.float32), arrays.texel_uv.reshape(-1, 2).astype(np.float32),
                corner.reshape(-1, 3), normals.astype(np.float32), arrays.tri_material)

    def make(obj_eval, key, light):
        fitted = sh.fit_coeffs(light, meta.K, np.float32)
        return viewport.DrawItem(original.as_pointer(), original.name, key + (fitted.tobytes(),),
                                 obj_eval.matrix_world, meta.degree, False, build, note,
                                 texture=lambda: texel_glossy.atlas_texture(original, meta, fitted),
                                 resolution=int(meta.resolution), glossy=gloss,
                                 program=viewport_programs.TEXEL_GLOSSY)
    return Entry(meta.degree, note, key, deforms(original, scene), make)


def glossy_entry(obj_eval, scene, meta, storage) -> Entry:
    """A glossy bake: its matrices are read once, by :mod:`.glossy_streams`, for the renders and
    here; the light is inside the arrays (``M·L``), so it keys the batch."""
    original = obj_eval.original
    degree = meta.degree  # every degree: M·L is read from a stream texture
    look, note, gloss = _glossy_look(meta)
    key = (meta.bake_id, degree, meta.domain, len(obj_eval.data.vertices), len(obj_eval.data.polygons),
           material_key(original), look)
    K = sh.sh_count(degree)

    def make(obj_eval, key, light):
        fitted = sh.fit_coeffs(light, K, np.float32)
        build = _glossy_builder(obj_eval, storage, meta, K, fitted, key)
        return viewport.DrawItem(original.as_pointer(), original.name, key + (fitted.tobytes(),),
                                 obj_eval.matrix_world, degree, False, build, note, glossy=gloss,
                                 program=viewport_programs.GLOSSY)
    return Entry(degree, note, key, deforms(original, scene), make)


def _glossy_builder(obj_eval, storage, meta, K: int, light, base_key):
    """A glossy item's builder under ``light``: per drawn vertex ``M·L`` and ``diffuse weight ·
    albedo · T·L``. The drawn arrays do not depend on the light: read once per ``base_key``."""
    identity = obj_eval.original.as_pointer()

    def build():
        cached = _glossy_rows.get(identity)
        if cached is None or cached[0] != base_key:
            rows = drawn_rows(obj_eval, storage, [], False, meta.diffuse_weight)
            cached = _glossy_rows[identity] = (base_key, rows)
        positions, _, weighted_albedo, indices, normals, slots, stored = cached[1]
        values = glossy_streams.stream(*glossy_streams.arrays(obj_eval.original, meta, meta.degree), light)
        values = values if stored is None else values[stored]
        incident = values[:, :3 * K].reshape(-1, K, 3)
        diffuse = (weighted_albedo * values[:, 3 * K:]).astype(np.float32)
        return positions, packing.pack(incident), diffuse, indices, normals, slots
    return build
