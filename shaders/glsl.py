"""GLSL for the viewport PRT shader, generated from :mod:`prt_addon.packing`.

Vertex inputs: ``pos`` (vec3, object space) and ``t0 … t{n−1}`` (vec4), the packed transport
float stream. The light lives in a uniform buffer ``PRTLight``: ``coeffs[K]`` (vec4, rgb in
xyz) and ``albedo_exposure`` (albedo rgb, exposure in w). The vertex shader computes exactly
:func:`prt_addon.shading.shade` per vertex; the rasteriser interpolates the colour.
"""

from __future__ import annotations

from ..prt_addon import packing

MAX_VERTEX_INPUTS = 16  # the gpu module's limit; one is the position


def attribute_budget_message(K: int, rgb: bool) -> str | None:
    """Why this layout cannot be drawn in the viewport, or None if it can."""
    n = packing.attribute_count(K, rgb)
    if n + 1 > MAX_VERTEX_INPUTS:
        return (f"the viewport shader takes at most {MAX_VERTEX_INPUTS - 1} transport attributes; "
                f"this bake has {n} (degree too high for {'RGB' if rgb else 'mono'} display)")
    return None


def typedef_source(K: int) -> str:
    return f"struct PRTLight {{ vec4 coeffs[{K}]; vec4 albedo_exposure; }};\n"


def vertex_source(K: int, rgb: bool) -> str:
    n = packing.attribute_count(K, rgb)
    fill = "\n".join(f"  s[{4 * i}] = t{i}.x; s[{4 * i + 1}] = t{i}.y; s[{4 * i + 2}] = t{i}.z; "
                     f"s[{4 * i + 3}] = t{i}.w;" for i in range(n))
    if rgb:
        body = (f"  for (int k = 0; k < {K}; k++) {{\n"
                "    c += vec3(s[3 * k], s[3 * k + 1], s[3 * k + 2]) * light.coeffs[k].xyz;\n  }\n")
    else:
        body = (f"  for (int k = 0; k < {K}; k++) {{\n    c += s[k] * light.coeffs[k].xyz;\n  }}\n"
                "  c *= light.albedo_exposure.xyz;\n")
    return (
        "void main()\n{\n"
        f"  float s[{4 * n}];\n{fill}\n"
        "  vec3 c = vec3(0.0);\n"
        f"{body}"
        "  shade = c * light.albedo_exposure.w;\n"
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
    for i in range(n):
        info.vertex_in(i + 1, "VEC4", f"t{i}")
    info.vertex_out(iface)
    info.fragment_out(0, "VEC4", "fragColor")
    info.vertex_source(vertex_source(K, rgb))
    info.fragment_source(FRAGMENT_SOURCE)
    return gpu.shader.create_from_info(info)


def light_buffer_data(light, albedo=(1.0, 1.0, 1.0), exposure: float = 1.0):
    """The std140 float block for ``PRTLight``: K vec4 coefficients, then albedo+exposure."""
    import numpy as np

    light = np.asarray(light, dtype=np.float32)
    block = np.zeros((light.shape[0] + 1, 4), np.float32)
    block[:-1, :3] = light
    block[-1, :3] = albedo
    block[-1, 3] = exposure
    return block
