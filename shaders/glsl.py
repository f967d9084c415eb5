"""GLSL for the viewport PRT shaders, generated from :mod:`prt_addon.packing` (and, for texel
bakes, :mod:`prt_addon.texels`' atlas layout).

Vertex inputs: ``pos`` (vec3, object space), ``albedo`` (vec3: the material's colour at the
corner for mono bakes, 1 for RGB ones, whose transport holds the albedo) and ``t0 … t{n−1}``
(vec4), the packed transport float stream (:mod:`prt_addon.packing`). The light lives in a
uniform buffer ``PRTLight``: ``coeffs[K]`` (vec4, rgb in xyz) and ``exposure`` (in x). The
vertex shader computes exactly :func:`prt_addon.shading.shade` per vertex; the rasteriser
interpolates the colour.
"""

from __future__ import annotations

from ..prt_addon import packing
from .budgets import VIEWPORT_ATTRIBUTE_LIMIT


def attribute_budget_message(K: int, rgb: bool) -> str | None:
    """Why this layout cannot be drawn in the viewport, or None if it can."""
    n = packing.attribute_count(K, rgb)
    if n > VIEWPORT_ATTRIBUTE_LIMIT:
        return (f"the viewport shader takes at most {VIEWPORT_ATTRIBUTE_LIMIT} transport attributes; "
                f"this bake has {n} (degree too high for {'RGB' if rgb else 'mono'} display)")
    return None


def typedef_source(K: int) -> str:
    return f"struct PRTLight {{ vec4 coeffs[{K}]; vec4 exposure; }};\n"


def _sum_source(K: int, rgb: bool, albedo: str) -> str:
    """``c += Σ_k L_k T_k`` over the float stream ``s`` (the layout), times ``albedo`` for mono."""
    def at(k, c):
        return f"s[{packing.float_index(k, c, rgb)}]"
    if rgb:
        return "".join(f"  c += vec3({at(k, 0)}, {at(k, 1)}, {at(k, 2)}) * light.coeffs[{k}].xyz;\n"
                       for k in range(K))
    return "".join(f"  c += {at(k, 0)} * light.coeffs[{k}].xyz;\n" for k in range(K)) + f"  c *= {albedo};\n"


def vertex_source(K: int, rgb: bool) -> str:
    n = packing.attribute_count(K, rgb)
    g = packing.GROUP  # float 4·i + j of the stream is component j of attribute i
    fill = "\n".join(f"  s[{g * i}] = t{i}.x; s[{g * i + 1}] = t{i}.y; s[{g * i + 2}] = t{i}.z; "
                     f"s[{g * i + 3}] = t{i}.w;" for i in range(n))
    body = _sum_source(K, rgb, "albedo")
    return (
        "void main()\n{\n"
        f"  float s[{g * n}];\n{fill}\n"
        "  vec3 c = vec3(0.0);\n"
        f"{body}"
        "  shade = c * light.exposure.x;\n"
        "  gl_Position = ModelViewProjectionMatrix * vec4(pos, 1.0);\n"
        "  gl_Position.z -= 2e-5 * gl_Position.w;  /* win the depth tie with the object's own draw */\n"
        "}\n"
    )


FRAGMENT_SOURCE = "void main()\n{\n  fragColor = vec4(shade, 1.0);\n}\n"


def create_shader(K: int, rgb: bool):
    """Compile the PRT shader for a layout (raises ``ValueError`` beyond the input budget)."""
    import gpu

    problem = attribute_budget_message(K, rgb)
    if problem:
        raise ValueError(problem)
    n = packing.attribute_count(K, rgb)
    iface = gpu.types.GPUStageInterfaceInfo(f"prt_iface_{K}_{int(rgb)}")
    iface.smooth("VEC3", "shade")
    info = gpu.types.GPUShaderCreateInfo()
    info.typedef_source(typedef_source(K))
    info.uniform_buf(0, "PRTLight", "light")
    info.push_constant("MAT4", "ModelViewProjectionMatrix")
    info.vertex_in(0, "VEC3", "pos")
    info.vertex_in(1, "VEC3", "albedo")
    for i in range(n):
        info.vertex_in(i + 2, "VEC4", f"t{i}")
    info.vertex_out(iface)
    info.fragment_out(0, "VEC4", "fragColor")
    info.vertex_source(vertex_source(K, rgb))
    info.fragment_source(FRAGMENT_SOURCE)
    return gpu.shader.create_from_info(info)


def light_buffer_data(light, exposure: float = 1.0):
    """The std140 float block for ``PRTLight``: K vec4 coefficients, then the exposure."""
    import numpy as np

    light = np.asarray(light, dtype=np.float32)
    block = np.zeros((light.shape[0] + 1, 4), np.float32)
    block[:-1, :3] = light
    block[-1, 0] = exposure
    return block


def texel_fragment_source(K: int, rgb: bool) -> str:
    """The fragment shader of texel bakes: the stream read from the atlas (``prt_addon.texels``'s
    tile layout; the push constant ``resolution`` = texels per side) with exact bilinear weights
    (four ``texelFetch`` per tile, as :func:`prt_addon.texels.sample`), then the same sum."""
    from ..prt_addon import texels

    n = packing.attribute_count(K, rgb)
    _, cols = texels.Atlas(1, 1, texels.stream_floats(K, rgb)).grid
    g = packing.GROUP
    pad = texels.PAD
    fetch = "\n".join(
        f"  {{ vec4 t = tap(ivec2({i % cols} * side + {pad}, {i // cols} * side + {pad}), p);"
        f" s[{g * i}] = t.x; s[{g * i + 1}] = t.y; s[{g * i + 2}] = t.z; s[{g * i + 3}] = t.w; }}"
        for i in range(n))
    body = _sum_source(K, rgb, "shade")
    return (
        "vec4 tap(ivec2 origin, vec2 p)\n{\n"
        "  int last = int(resolution) - 1;\n"
        "  vec2 f = p - floor(p);\n"
        "  ivec2 a = clamp(ivec2(floor(p)), ivec2(0), ivec2(last));\n"
        "  ivec2 b = clamp(ivec2(floor(p)) + 1, ivec2(0), ivec2(last));\n"
        "  vec4 t00 = texelFetch(atlas, origin + a, 0), t10 = texelFetch(atlas, origin + ivec2(b.x, a.y), 0);\n"
        "  vec4 t01 = texelFetch(atlas, origin + ivec2(a.x, b.y), 0), t11 = texelFetch(atlas, origin + b, 0);\n"
        "  return mix(mix(t00, t10, f.x), mix(t01, t11, f.x), f.y);\n"
        "}\n"
        "void main()\n{\n"
        f"  int side = int(resolution) + {2 * pad};\n"
        "  vec2 p = texel_uv * resolution - 0.5;\n"
        f"  float s[{g * n}];\n{fetch}\n"
        "  vec3 c = vec3(0.0);\n"
        f"{body}"
        "  fragColor = vec4(c * light.exposure.x, 1.0);\n"
        "}\n"
    )


TEXEL_VERTEX_SOURCE = (
    "void main()\n{\n"
    "  shade = albedo;\n"
    "  texel_uv = uv;\n"
    "  gl_Position = ModelViewProjectionMatrix * vec4(pos, 1.0);\n"
    "  gl_Position.z -= 2e-5 * gl_Position.w;  /* win the depth tie with the object's own draw */\n"
    "}\n"
)


def create_texel_shader(K: int, rgb: bool):
    """Compile the PRT shader of texel bakes for a layout (one sampler: the object's atlas)."""
    import gpu

    iface = gpu.types.GPUStageInterfaceInfo(f"prt_texel_iface_{K}_{int(rgb)}")
    iface.smooth("VEC3", "shade")
    iface.smooth("VEC2", "texel_uv")
    info = gpu.types.GPUShaderCreateInfo()
    info.typedef_source(typedef_source(K))
    info.uniform_buf(0, "PRTLight", "light")
    info.push_constant("MAT4", "ModelViewProjectionMatrix")
    info.push_constant("FLOAT", "resolution")
    info.sampler(0, "FLOAT_2D", "atlas")
    info.vertex_in(0, "VEC3", "pos")
    info.vertex_in(1, "VEC3", "albedo")
    info.vertex_in(2, "VEC2", "uv")
    info.vertex_out(iface)
    info.fragment_out(0, "VEC4", "fragColor")
    info.vertex_source(TEXEL_VERTEX_SOURCE)
    info.fragment_source(texel_fragment_source(K, rgb))
    return gpu.shader.create_from_info(info)
