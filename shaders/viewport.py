"""Viewport PRT drawing: GPU batches of baked meshes drawn with :mod:`.glsl`'s shader.

Takes everything as values — the light, the exposure, and for each object a :class:`DrawItem`
(its identity, a content key, its world matrix and a function building its arrays) — and
knows nothing of operators or bake metadata. Batches are cached per object identity
(``as_pointer`` of the original object, never its name: a linked "A" and a local "A" are two
objects) and rebuilt when the item's key changes. Each object is drawn on its own: one that
fails is reported in :func:`problems` and never hides the others.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..prt_addon import sh
from . import glsl

_batches: dict = {}  # object identity → (key, batch)
_shaders: dict = {}  # (K, rgb) → GPUShader
_problems: dict = {}  # object name → why it is not drawn (in full)


@dataclass
class DrawItem:
    """One object to draw. ``build()`` → ``(positions (N, 3), groups (n, N, 4), albedo (N, 3),
    indices (M, 3) or None)`` in object space, float32; ``degree``/``rgb`` the drawn layout.
    A texel bake has a ``texture()`` (its atlas as a GPUTexture) and ``resolution``, and its
    ``build()`` gives the UVs of the bake (N, 2) in place of the groups."""

    identity: int
    name: str
    key: tuple
    matrix_world: object
    degree: int
    rgb: bool
    build: Callable
    note: str = ""  # shown in the panel although the object is drawn (e.g. a lower degree)
    texture: Callable | None = None
    resolution: int = 0
    glossy: GlossyLook | None = None  # a glossy bake: ``build()`` gives the incident stream (see GlossyLook)

    @property
    def layout(self) -> tuple:
        return self.degree, self.rgb, self.texture is not None, self.glossy is not None


@dataclass
class GlossyLook:
    """What a glossy item draws with besides its arrays, per material slot: its lobe's factor per
    coefficient (S, K), glossy weight (S, 3) and horizon share's quartic in n·v (S, 5,
    :func:`prt_addon.lobes.horizon_fit`). Its ``build()`` gives ``(positions, incident groups (RGB
    stream of M·L), diffuse radiance (N, 3), indices or None, normals (N, 3), slot of each drawn
    triangle (T,))``, object space; each slot's triangles are drawn with its own lobe."""

    lobe: np.ndarray
    specular: np.ndarray
    horizon: np.ndarray

    def slot(self, i: int) -> tuple:
        i = min(max(i, 0), self.lobe.shape[0] - 1)  # a slot added after the bake: the last one's
        return self.lobe[i], self.specular[i], self.horizon[i]


def clear_cache() -> None:
    _batches.clear()
    _problems.clear()


def forget(identity: int) -> None:
    _batches.pop(identity, None)


def problems() -> dict:
    """Objects the display skips or shows reduced, with the reason (shown in the panel)."""
    return dict(_problems)


def set_problem(name: str, why: str | None) -> None:
    if why:
        _problems[name] = why
    else:
        _problems.pop(name, None)


def _shader(K: int, rgb: bool, texels: bool = False, glossy: bool = False):
    key = (K, rgb, texels, glossy)
    if key not in _shaders:
        _shaders[key] = (glsl.create_glossy_shader(K) if glossy else
                         glsl.create_texel_shader(K, rgb) if texels else glsl.create_shader(K, rgb))
    return _shaders[key]


def _batch(item: DrawItem):
    from gpu_extras.batch import batch_for_shader

    cached = _batches.get(item.identity)
    if cached is not None and cached[0] == item.key:
        return cached[1]
    positions, groups, albedo, indices, *extra = item.build()
    if positions.shape[0] == 0:
        raise ValueError("its evaluated mesh is empty (a modifier or deletion removed every face)")
    content = {"pos": positions, "albedo": albedo}
    if item.glossy is not None:
        batches = _glossy_batches(item, positions, groups, albedo, indices, *extra)
        _batches[item.identity] = (item.key, batches)
        return batches
    if item.texture is not None:
        content["uv"] = groups
    else:
        for i, group in enumerate(groups):
            content[f"t{i}"] = group
    shader = _shader(sh.sh_count(item.degree), item.rgb, item.texture is not None, item.glossy is not None)
    batch = batch_for_shader(shader, "TRIS", content, indices=indices)
    _batches[item.identity] = (item.key, batch)
    return batch


def _glossy_batches(item, positions, groups, diffuse, indices, normals, slots) -> list:
    """One vertex buffer, and per material slot present an index buffer and a batch: ``[(batch, slot)]``."""
    import gpu

    shader = _shader(sh.sh_count(item.degree), False, False, True)
    content = {"pos": positions, "nor": normals, "diffuse": diffuse}
    content.update({f"t{i}": group for i, group in enumerate(groups)})
    fmt = gpu.types.GPUVertFormat()  # as gpu_extras.batch builds it (all inputs are float vectors here)
    for name, kind in shader.attrs_info_get():
        fmt.attr_add(id=name, comp_type="F32", len={"FLOAT": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}[kind],
                     fetch_mode="FLOAT")
    vbo = gpu.types.GPUVertBuf(fmt, positions.shape[0])
    for name, data in content.items():
        vbo.attr_fill(name, np.ascontiguousarray(data, np.float32))
    tris = indices if indices is not None else np.arange(positions.shape[0], dtype=np.int32).reshape(-1, 3)
    out = []
    for slot in np.unique(slots):
        ibo = gpu.types.GPUIndexBuf(type="TRIS", seq=np.ascontiguousarray(tris[slots == slot], np.int32))
        out.append((gpu.types.GPUBatch(type="TRIS", buf=vbo, elem=ibo), int(slot)))
    return out


def _uniform_block(block):
    import gpu

    return gpu.types.GPUUniformBuf(gpu.types.Buffer("FLOAT", block.size, block.ravel().tolist()))


def _light_block(light, exposure: float, K: int):
    return _uniform_block(glsl.light_buffer_data(_fit(light, K), exposure))


def _fit(light, K: int) -> np.ndarray:
    out = np.zeros((K, 3))
    n = min(K, len(light))
    out[:n] = np.asarray(light)[:n]
    return out


def _draw_layout(items, light, exposure: float, view_projection, eye) -> int:
    """All ``items`` of one layout: one shader bind and one light buffer, then per object only
    its batch and matrix. One that fails is reported and never hides the others."""
    from mathutils import Matrix

    degree, rgb, texels, glossy = items[0].layout
    K = sh.sh_count(degree)
    shader = _shader(K, rgb, texels, glossy)
    ubo = None if glossy else _light_block(light, exposure, K)  # kept alive until the draws below are done
    shader.bind()
    if ubo is not None:
        shader.uniform_block("light", ubo)
    vp = Matrix(view_projection)
    drawn, blocks = 0, []
    for item in items:
        try:
            batch = _batch(item)
            if glossy:  # the light is inside the batch (M·L); the lobe, weight and eye per material slot
                shader.uniform_float("ModelViewProjectionMatrix", vp @ item.matrix_world)
                shader.uniform_float("ModelMatrix", item.matrix_world)
                for slot_batch, slot in batch:
                    lobe, specular, horizon = item.glossy.slot(slot)
                    blocks.append(_uniform_block(glsl.gloss_buffer_data(lobe, specular, eye, exposure, horizon)))
                    shader.uniform_block("gloss", blocks[-1])  # kept alive until the layout is drawn
                    slot_batch.draw(shader)
                set_problem(item.name, item.note or None)
                drawn += 1
                continue
            if texels:
                shader.uniform_sampler("atlas", item.texture())
                shader.uniform_float("resolution", float(item.resolution))
            shader.uniform_float("ModelViewProjectionMatrix", vp @ item.matrix_world)
            batch.draw(shader)
        except Exception as exc:  # noqa: BLE001 — one broken object never hides the others
            _batches.pop(item.identity, None)
            set_problem(item.name, f"not drawn: {exc}")
            continue
        set_problem(item.name, item.note or None)
        drawn += 1
    return drawn


def layouts(items) -> dict:
    """``items`` grouped by drawn layout ``(degree, rgb, texels)``, in first-seen order."""
    groups: dict = {}
    for item in items:
        groups.setdefault(item.layout, []).append(item)
    return groups


def draw_items(items, light, exposure: float, view_projection, eye=(0.0, 0.0, 1.0, 0.0)) -> int:
    """Draw ``items`` under ``light`` (K, 3, any degree: cut or zero-padded per layout); returns
    how many were drawn. ``view_projection``: the 4×4 projection·view matrix; ``eye``: the
    viewer for glossy items, world space — ``(x, y, z, 1)`` a camera position, ``(x, y, z, 0)``
    the direction toward an orthographic viewer."""
    import gpu

    drawn = 0
    gpu.state.depth_test_set("LESS_EQUAL")
    gpu.state.depth_mask_set(True)  # our own triangles must hide each other
    try:
        for group in layouts(items).values():
            drawn += _draw_layout(group, light, exposure, view_projection, eye)
    finally:
        gpu.state.depth_mask_set(False)
        gpu.state.depth_test_set("NONE")
    return drawn


def unregister() -> None:
    clear_cache()
    _shaders.clear()
