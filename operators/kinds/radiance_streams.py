"""Renders of diffuse bakes beyond the layout groups: the radiance ``Σ_k L_k T_k`` (RGB) written
per vertex (or corner) on each light change, read by one attribute (any degree).

Eevee takes 14 attributes per material (degree 3 RGB, 6 mono) and compiles a layout group slowly
beyond degree 2 RGB / 3 mono (:data:`shaders.budgets.LAYOUT_GROUP_MAX_DEGREE`, measured). A bake
of a higher degree shown in renders gets the "PRT Radiance" group
(:func:`shaders.nodes.build_radiance_group`) and, from :func:`..show.light_state.apply_light` — a
light edit, an environment switch, every frame change (animated rotations render right) — and
when PRT shading is assigned, its radiance under the
current light in ``_prt_radiance`` (FLOAT_COLOR, the bake's domain). Only objects that show PRT in
renders are written, and a scene without such a bake costs one property lookup per light change.
The transport is read from the mesh once per bake and kept (:data:`_cache`).
"""

from __future__ import annotations

import numpy as np

from ...prt_addon import sh, shading
from ...shaders import budgets, nodes
from .. import guard
from ..store.originals import is_prt_copy
from ..store.vertex_attributes import (
    META_KEY,
    AttributeConflict,
    check_writable,
    meta_problem,
    owned_names,
    read_meta,
)
from . import glossy_streams

FLAG = "prt_radiance_bakes"  # scene ID property: the file may show bakes beyond the budget in renders
CACHE_BYTES = 512 << 20  # transport kept between light changes (then read again from the meshes)
_cache: dict = {}  # (mesh pointer, bake id, vertex count) → (domain, T (N, K) or (N, K, 3) float32) or None


def beyond_budget(meta) -> bool:
    """Is this diffuse bake beyond the layout groups (rendered through its radiance)?"""
    return budgets.layout_group_degree(meta.degree, meta.rgb) < meta.degree


def radiance(T, light) -> np.ndarray:
    """``Σ_k L_k T_k`` (N, 3) float32 under ``light`` (missing bands: 0), as the layout groups sum it."""
    return shading.shade(T, sh.fit_coeffs(light, T.shape[1], np.float32), dtype=np.float32)


def _read(mesh):
    """``(domain, T)`` of the mesh's diffuse bake beyond the budget, else None (fits, glossy,
    damaged — shown as damaged elsewhere —, or the user owns an attribute of our name)."""
    if meta_problem(mesh) or len(mesh.vertices) == 0:
        return None
    meta = read_meta(mesh)
    if meta is None or meta.mode == "GLOSSY" or not beyond_budget(meta):
        return None
    try:
        check_writable(mesh, [nodes.RADIANCE_ATTRIBUTE])
    except AttributeConflict:
        return None  # the user's own attribute of that name stays untouched (the bake reports it)
    return meta.domain, np.ascontiguousarray(glossy_streams.read_diffuse(mesh, meta), np.float32)


def _entry(mesh):
    """:func:`_read`, once per bake (a light change then costs one lookup, the product and the write)."""
    raw = mesh.get(META_KEY)
    if not hasattr(raw, "get"):
        return None
    key = (mesh.as_pointer(), raw.get("bake_id"), len(mesh.vertices))
    if key not in _cache:
        if sum(e[1].nbytes for e in _cache.values() if e) > CACHE_BYTES:
            _cache.clear()
        _cache[key] = _read(mesh)
    return _cache[key]


def write(obj, light) -> bool:
    """Write ``obj``'s radiance under ``light``; False when its bake fits the layout groups."""
    entry = _entry(obj.data)
    if entry is None:
        return False
    domain, T = entry
    glossy_streams.write_colors(obj.data, [nodes.RADIANCE_ATTRIBUTE], [radiance(T, light)], domain)
    return True


def drop(mesh) -> None:
    """Remove the radiance of an earlier bake beyond the budget (ours: written by :func:`write`)."""
    attr = mesh.attributes.get(nodes.RADIANCE_ATTRIBUTE)
    if attr is not None and attr.data_type == "FLOAT_COLOR" and nodes.RADIANCE_ATTRIBUTE in owned_names(mesh):
        guard.keep(mesh)
        mesh.attributes.remove(attr)


def scene_flag_on(obj) -> None:
    """``obj`` shows a bake beyond the budget in renders: its scenes' light changes write radiance
    (set inside the guarded change that wires its materials)."""
    for scene in obj.users_scene:
        if scene.library is None and not scene.get(FLAG):
            guard.keep_property(scene, FLAG)
            scene[FLAG] = True


def update(scene, light) -> int:
    """Write the radiance of every object of ``scene`` that shows a bake beyond the budget in
    renders (a scene without the :data:`FLAG`: one property lookup)."""
    if not scene.get(FLAG):
        return 0
    return sum(write(obj, light) for obj in scene.objects
               if obj.type == "MESH" and obj.data.library is None
               and any(is_prt_copy(s.material) for s in obj.material_slots))
