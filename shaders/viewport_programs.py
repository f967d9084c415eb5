"""How each kind of viewport item is drawn: one :class:`Program` per kind of bake.

* :data:`ATTRIBUTES` — per-vertex (or per-corner) SH groups as vertex inputs, the light in a
  uniform block (:func:`.glsl.create_shader`);
* :data:`STREAM` — the same beyond the vertex inputs (degree 4 and up in RGB): the SH groups
  in a float texture read by vertex index (:func:`.glsl.create_stream_shader`), any degree;
* :data:`TEXELS` — the bake's UVs as a vertex input, the atlas as a sampler
  (:func:`.glsl.create_texel_shader`);
* :data:`GLOSSY` — the incident radiance ``M·L`` per vertex in a stream texture (any degree),
  interpolated per fragment from its triangle's vertices; the lobe, weights and eye per material
  slot (:func:`.glsl.create_glossy_shader`); one corner buffer, an index buffer per slot;
* :data:`TEXEL_GLOSSY` — a glossy texel bake: its UVs per corner, the texels' ``M·L`` and ``T·L``
  in an atlas sampler, the lobe per slot as :data:`GLOSSY` (:func:`.glsl.create_texel_glossy_shader`).

A program compiles its shader per layout ``(K, rgb)`` once, builds an item's batch from the
arrays its ``build()`` gives, and draws it; :mod:`.viewport` groups items by program and layout
and never asks which kind an item is.
"""

from __future__ import annotations

import numpy as np

from ..prt_addon import sh
from . import glsl


def _uniform_block(block):
    import gpu

    return gpu.types.GPUUniformBuf(gpu.types.Buffer("FLOAT", block.size, block.ravel().tolist()))


def _slot_batches(vbo, slots) -> list:
    """``[(batch, slot)]``: the corner buffer ``vbo`` (three corners a triangle) drawn per material
    slot of each triangle ``slots`` (T,), one index buffer each."""
    import gpu

    out = []
    for slot in np.unique(slots):
        seq = (np.flatnonzero(slots == slot)[:, None] * 3 + np.arange(3)).astype(np.int32)
        ibo = gpu.types.GPUIndexBuf(type="TRIS", seq=np.ascontiguousarray(seq))
        out.append((gpu.types.GPUBatch(type="TRIS", buf=vbo, elem=ibo), int(slot)))
    return out


class Program:
    """The attribute program; the others change what differs."""

    def __init__(self):
        self._shaders: dict = {}

    def create(self, K: int, rgb: bool):
        return glsl.create_shader(K, rgb)

    def shader(self, K: int, rgb: bool):
        if (K, rgb) not in self._shaders:
            self._shaders[(K, rgb)] = self.create(K, rgb)
        return self._shaders[(K, rgb)]

    def clear(self) -> None:
        self._shaders.clear()

    def content(self, groups) -> dict:
        return {f"t{i}": group for i, group in enumerate(groups)}

    def batch(self, item, K: int, arrays):
        from gpu_extras.batch import batch_for_shader

        positions, groups, albedo, indices, *_ = arrays
        content = {"pos": positions, "albedo": albedo, **self.content(groups)}
        return batch_for_shader(self.shader(K, item.rgb), "TRIS", content, indices=indices)

    def bind(self, shader, light, exposure: float, K: int):
        """Bind ``shader`` with what every item of a layout shares; returns what must stay alive."""
        ubo = _uniform_block(glsl.light_buffer_data(sh.fit_coeffs(light, K), exposure))
        shader.bind()
        shader.uniform_block("light", ubo)
        return ubo

    def draw(self, shader, item, batch, view_projection, eye, exposure: float, keep: list) -> None:
        shader.uniform_float("ModelViewProjectionMatrix", view_projection @ item.matrix_world)
        batch.draw(shader)


class StreamProgram(Program):
    """Per-vertex (or per-corner) transport beyond the vertex inputs: the packed stream in a
    float texture the vertex shader reads by vertex index — any degree."""

    def create(self, K: int, rgb: bool):
        return glsl.create_stream_shader(K, rgb)

    def batch(self, item, K: int, arrays):
        from gpu_extras.batch import batch_for_shader

        positions, groups, albedo, indices, *_ = arrays
        batch = batch_for_shader(self.shader(K, item.rgb), "TRIS", {"pos": positions, "albedo": albedo},
                                 indices=indices)
        return batch, glsl.stream_texture(groups)

    def draw(self, shader, item, batch, view_projection, eye, exposure: float, keep: list) -> None:
        tris, stream = batch
        shader.uniform_sampler("stream", stream)
        super().draw(shader, item, tris, view_projection, eye, exposure, keep)


class TexelProgram(Program):
    def create(self, K: int, rgb: bool):
        return glsl.create_texel_shader(K, rgb)

    def content(self, uvs) -> dict:
        return {"uv": uvs}

    def draw(self, shader, item, batch, view_projection, eye, exposure: float, keep: list) -> None:
        shader.uniform_sampler("atlas", item.texture())
        shader.uniform_float("resolution", float(item.resolution))
        super().draw(shader, item, batch, view_projection, eye, exposure, keep)


class GlossyProgram(Program):
    """Glossy bakes, any degree: triangles drawn corner by corner (each corner knows its triangle's
    vertices and its own barycentric one-hot), the incident radiance ``M·L`` in a stream texture
    the fragment shader reads and interpolates itself; an index buffer per material slot."""

    def create(self, K: int, rgb: bool):
        return glsl.create_glossy_shader(K)

    def batch(self, item, K: int, arrays):
        """``([(batch, slot)], stream texture)``."""
        import gpu

        positions, groups, diffuse, indices, normals, slots = arrays
        if positions.shape[0] >= 1 << 24:
            raise ValueError("more than 16.7 million vertices: too many to index in the glossy viewport shader")
        tris = indices if indices is not None else np.arange(positions.shape[0], dtype=np.int32).reshape(-1, 3)
        corners = tris.ravel()
        content = {"pos": positions[corners], "nor": normals[corners], "diffuse": diffuse[corners],
                   "corner": np.tile(np.eye(3, dtype=np.float32), (tris.shape[0], 1)),
                   "tri": np.repeat(np.asarray(tris, np.float32), 3, axis=0)}  # exact below 2²⁴ vertices
        # the format from the shader's own inputs, as gpu_extras.batch builds it: a format made
        # without asking the shader drew the inputs after the third unbound on a batch's first
        # draw (measured: every first frame of a glossy object dark)
        fmt = gpu.types.GPUVertFormat()
        for name, _kind in self.shader(K, False).attrs_info_get():
            fmt.attr_add(id=name, comp_type="F32", len=3, fetch_mode="FLOAT")
        vbo = gpu.types.GPUVertBuf(fmt, corners.size)
        for name, data in content.items():
            vbo.attr_fill(name, np.ascontiguousarray(data, np.float32))
        return _slot_batches(vbo, slots), glsl.stream_texture(groups)

    def bind(self, shader, light, exposure: float, K: int):
        shader.bind()  # the light is inside the stream (M·L)
        return None

    def draw(self, shader, item, batch, view_projection, eye, exposure: float, keep: list) -> None:
        """The stream, then per material slot its terms and the eye."""
        slot_batches, stream = batch
        blocks = [_uniform_block(glsl.gloss_buffer_data(item.glossy.slot(slot), eye, exposure))
                  for _, slot in slot_batches]
        keep += blocks  # kept alive until the layout is drawn
        shader.uniform_float("ModelViewProjectionMatrix", view_projection @ item.matrix_world)
        shader.uniform_float("ModelMatrix", item.matrix_world)
        for (slot_batch, _), block in zip(slot_batches, blocks):
            shader.uniform_sampler("stream", stream)
            shader.uniform_block("gloss", block)
            slot_batch.draw(shader)


class TexelGlossyProgram(Program):
    """Glossy texel bakes: per corner its position, normal, weighted albedo and UV; the incident
    atlas (``M·L`` and ``T·L`` per texel under the item's light) as a sampler; per material slot
    its terms and the eye, as :class:`GlossyProgram` (:func:`.glsl.create_texel_glossy_shader`)."""

    def create(self, K: int, rgb: bool):
        return glsl.create_texel_glossy_shader(K)

    def batch(self, item, K: int, arrays):
        """``[(batch, slot)]``: one corner buffer, an index buffer per material slot."""
        import gpu

        positions, uvs, albedo, normals, slots = arrays
        content = {"pos": positions, "nor": normals, "albedo": albedo, "uv": uvs}
        fmt = gpu.types.GPUVertFormat()  # the format from the shader's own inputs (GlossyProgram.batch)
        for name, kind in self.shader(K, False).attrs_info_get():
            fmt.attr_add(id=name, comp_type="F32", len=2 if kind == "VEC2" else 3, fetch_mode="FLOAT")
        vbo = gpu.types.GPUVertBuf(fmt, positions.shape[0])
        for name, data in content.items():
            vbo.attr_fill(name, np.ascontiguousarray(data, np.float32))
        return _slot_batches(vbo, slots)

    def bind(self, shader, light, exposure: float, K: int):
        shader.bind()  # the light is inside the atlas (M·L, T·L)
        return None

    def draw(self, shader, item, batch, view_projection, eye, exposure: float, keep: list) -> None:
        blocks = [_uniform_block(glsl.gloss_buffer_data(item.glossy.slot(slot), eye, exposure)) for _, slot in batch]
        keep += blocks
        shader.uniform_float("ModelViewProjectionMatrix", view_projection @ item.matrix_world)
        shader.uniform_float("ModelMatrix", item.matrix_world)
        shader.uniform_float("resolution", float(item.resolution))
        atlas = item.texture()
        keep.append(atlas)
        for (slot_batch, _), block in zip(batch, blocks):
            shader.uniform_sampler("atlas", atlas)
            shader.uniform_block("gloss", block)
            slot_batch.draw(shader)


ATTRIBUTES = Program()
STREAM = StreamProgram()
TEXELS = TexelProgram()
GLOSSY = GlossyProgram()
TEXEL_GLOSSY = TexelGlossyProgram()
PROGRAMS = (ATTRIBUTES, STREAM, TEXELS, GLOSSY, TEXEL_GLOSSY)
