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

import math

from ..prt_addon import packing, view_lobes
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


def _vertex_main(K: int, rgb: bool, group, head: str = "") -> str:
    """The per-vertex sum: group ``i`` of the stream is the GLSL vec4 expression ``group(i)``."""
    n = packing.attribute_count(K, rgb)
    g = packing.GROUP  # float 4·i + j of the stream is component j of group i
    fill = "\n".join(f"  {{ vec4 t = {group(i)}; s[{g * i}] = t.x; s[{g * i + 1}] = t.y; s[{g * i + 2}] = t.z; "
                     f"s[{g * i + 3}] = t.w; }}" for i in range(n))
    return (
        "void main()\n{\n"
        f"{head}  float s[{g * n}];\n{fill}\n"
        "  vec3 c = vec3(0.0);\n"
        f"{_sum_source(K, rgb, 'albedo')}"
        "  shade = c * light.exposure.x;\n"
        "  gl_Position = ModelViewProjectionMatrix * vec4(pos, 1.0);\n"
        "  gl_Position.z -= 2e-5 * gl_Position.w;  /* win the depth tie with the object's own draw */\n"
        "}\n"
    )


def vertex_source(K: int, rgb: bool) -> str:
    """The stream from the vertex inputs ``t0 … t{n−1}``."""
    return _vertex_main(K, rgb, lambda i: f"t{i}")


FRAGMENT_SOURCE = "void main()\n{\n  fragColor = vec4(shade, 1.0);\n}\n"

STREAM_WIDTH = 4096  # texels per row of a stream texture (RGBA32F; ≤ every GPU's texture size limit)


def stream_vertex_source(K: int, rgb: bool) -> str:
    """The stream read from a float texture: vertex ``gl_VertexID``'s ``n`` vec4 at texels
    ``n·id … n·id + n − 1`` (row-major, ``STREAM_WIDTH`` wide) — any degree, no input budget."""
    n = packing.attribute_count(K, rgb)
    w = STREAM_WIDTH
    fetch = f"vec4 fetch(int i)\n{{\n  return texelFetch(stream, ivec2(i % {w}, i / {w}), 0);\n}}\n"
    return fetch + _vertex_main(K, rgb, lambda i: f"fetch(first + {i})", f"  int first = gl_VertexID * {n};\n")


def _info(K: int, tag: str, smooth=(("VEC3", "shade"),)):
    """A PRT shader's create-info: the light block, the matrix, the interface, the colour out."""
    import gpu

    iface = gpu.types.GPUStageInterfaceInfo(f"prt_{tag}_iface_{K}")
    for kind, name in smooth:
        iface.smooth(kind, name)
    info = gpu.types.GPUShaderCreateInfo()
    info.typedef_source(typedef_source(K))
    info.uniform_buf(0, "PRTLight", "light")
    info.push_constant("MAT4", "ModelViewProjectionMatrix")
    info.vertex_out(iface)
    info.fragment_out(0, "VEC4", "fragColor")
    return info, iface  # the interface must outlive the compile


def create_stream_shader(K: int, rgb: bool):
    """Compile the PRT shader that reads the transport from a stream texture (any degree)."""
    import gpu

    info, _iface = _info(K, f"stream_{int(rgb)}")
    info.sampler(0, "FLOAT_2D", "stream")
    info.vertex_in(0, "VEC3", "pos")
    info.vertex_in(1, "VEC3", "albedo")
    info.vertex_source(stream_vertex_source(K, rgb))
    info.fragment_source(FRAGMENT_SOURCE)
    return gpu.shader.create_from_info(info)


def stream_texture(groups):
    """The packed stream ``groups`` (n, N, 4) as an RGBA32F texture, vertex by vertex (see
    :func:`stream_vertex_source`)."""
    import gpu
    import numpy as np

    flat = np.ascontiguousarray(np.transpose(np.asarray(groups, np.float32), (1, 0, 2))).reshape(-1, 4)
    height = max(1, -(-flat.shape[0] // STREAM_WIDTH))
    data = np.zeros((height * STREAM_WIDTH, 4), np.float32)
    data[:flat.shape[0]] = flat
    buffer = gpu.types.Buffer("FLOAT", data.size, data.ravel())
    return gpu.types.GPUTexture((STREAM_WIDTH, height), format="RGBA32F", data=buffer)


def create_shader(K: int, rgb: bool):
    """Compile the PRT shader for a layout (raises ``ValueError`` beyond the input budget)."""
    import gpu

    problem = attribute_budget_message(K, rgb)
    if problem:
        raise ValueError(problem)
    info, _iface = _info(K, f"attr_{int(rgb)}")
    info.vertex_in(0, "VEC3", "pos")
    info.vertex_in(1, "VEC3", "albedo")
    for i in range(packing.attribute_count(K, rgb)):
        info.vertex_in(i + 2, "VEC4", f"t{i}")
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


TAP_SOURCE = (  # one atlas tile's exact bilinear value at texel position p (as prt_addon.texels.sample)
    "vec4 tap(ivec2 origin, vec2 p)\n{\n"
    "  int last = int(resolution) - 1;\n"
    "  vec2 f = p - floor(p);\n"
    "  ivec2 a = clamp(ivec2(floor(p)), ivec2(0), ivec2(last));\n"
    "  ivec2 b = clamp(ivec2(floor(p)) + 1, ivec2(0), ivec2(last));\n"
    "  vec4 t00 = texelFetch(atlas, origin + a, 0), t10 = texelFetch(atlas, origin + ivec2(b.x, a.y), 0);\n"
    "  vec4 t01 = texelFetch(atlas, origin + ivec2(a.x, b.y), 0), t11 = texelFetch(atlas, origin + b, 0);\n"
    "  return mix(mix(t00, t10, f.x), mix(t01, t11, f.x), f.y);\n"
    "}\n"
)


def _atlas_taps(floats: int, tiles: int, array: str) -> str:
    """GLSL that fills ``array`` (the caller's, ``4 · tiles`` floats) with the first ``tiles`` tiles
    of an atlas of ``floats`` values a texel at the fragment's ``texel_uv`` — exact bilinear weights
    (:data:`TAP_SOURCE`), the tile layout of :class:`prt_addon.texels.Atlas`."""
    from ..prt_addon import texels

    _, cols = texels.Atlas(1, 1, floats).grid
    g, pad = packing.GROUP, texels.PAD
    taps = "\n".join(
        f"  {{ vec4 t = tap(ivec2({i % cols} * side + {pad}, {i // cols} * side + {pad}), p);"
        f" {array}[{g * i}] = t.x; {array}[{g * i + 1}] = t.y; {array}[{g * i + 2}] = t.z;"
        f" {array}[{g * i + 3}] = t.w; }}" for i in range(tiles))
    return f"  int side = int(resolution) + {2 * pad};\n  vec2 p = texel_uv * resolution - 0.5;\n{taps}"


def texel_fragment_source(K: int, rgb: bool) -> str:
    """The fragment shader of texel bakes: the stream read from the atlas (``prt_addon.texels``'s
    tile layout; the push constant ``resolution`` = texels per side) with exact bilinear weights
    (four ``texelFetch`` per tile, as :func:`prt_addon.texels.sample`), then the same sum."""
    from ..prt_addon import texels

    n = packing.attribute_count(K, rgb)
    body = _sum_source(K, rgb, "shade")
    return (
        TAP_SOURCE +
        "void main()\n{\n"
        f"  float s[{packing.GROUP * n}];\n{_atlas_taps(texels.stream_floats(K, rgb), n, 's')}\n"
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

    info, _iface = _info(K, f"texel_{int(rgb)}", (("VEC3", "shade"), ("VEC2", "texel_uv")))
    info.push_constant("FLOAT", "resolution")
    info.sampler(0, "FLOAT_2D", "atlas")
    info.vertex_in(0, "VEC3", "pos")
    info.vertex_in(1, "VEC3", "albedo")
    info.vertex_in(2, "VEC2", "uv")
    info.vertex_source(TEXEL_VERTEX_SOURCE)
    info.fragment_source(texel_fragment_source(K, rgb))
    return gpu.shader.create_from_info(info)


def sh_function_source(L: int) -> str:
    """GLSL ``void prt_sh(vec3 d, out float Y[K])``: the real SH of :mod:`prt_addon.sh` (same basis,
    ordering and normalised Legendre recurrence, its constants written out), for unit ``d``."""
    import math

    from ..prt_addon import sh

    K = sh.sh_count(L)
    a, b = sh._legendre_coeffs(L)  # noqa: SLF001 — the one home of the recurrence's constants
    lines = [f"void prt_sh(vec3 d, out float Y[{K}])\n{{",
             "  float x = d.x, y = d.y, z = d.z;",
             "  float c0 = 1.0, s0 = 0.0;"]
    for m in range(1, L + 1):
        lines.append(f"  float c{m} = c{m - 1} * x - s{m - 1} * y, s{m} = c{m - 1} * y + s{m - 1} * x;")
    qmm = 1.0 / math.sqrt(4.0 * math.pi)
    for m in range(L + 1):
        if m > 0:
            qmm *= -math.sqrt((2.0 * m + 1.0) / (2.0 * m))
        lines.append(f"  float q{m}_{m} = {qmm!r};")
        if m + 1 <= L:
            lines.append(f"  float q{m + 1}_{m} = {math.sqrt(2.0 * m + 3.0)!r} * z * q{m}_{m};")
        for l in range(m + 2, L + 1):
            lines.append(f"  float q{l}_{m} = {float(a[l, m])!r} * (z * q{l - 1}_{m} - {float(b[l, m])!r} * "
                         f"q{l - 2}_{m});")
    root2 = math.sqrt(2.0)
    for l in range(L + 1):
        base = l * (l + 1)
        lines.append(f"  Y[{base}] = q{l}_0;")
        for m in range(1, l + 1):
            lines.append(f"  Y[{base + m}] = {root2!r} * q{l}_{m} * c{m}; Y[{base - m}] = {root2!r} * q{l}_{m} * s{m};")
    return "\n".join(lines) + "\n}\n"


def _gloss_vectors(L: int) -> int:
    """vec4s of the band weights: axes × (L+1) polynomials of TERMS (≤ 8) coefficients, two each."""
    return 2 * view_lobes.axis_count(L) * (L + 1)


def glossy_typedef_source(K: int) -> str:
    L = _degree(K)
    return (typedef_source(K) +
            f"struct PRTGloss {{ vec4 band[{_gloss_vectors(L)}]; vec4 weight[6]; vec4 layer[2]; vec4 axes; "
            "vec4 eye; vec4 exposure; };\n")


GLOSSY_VERTEX_SOURCE = (
    "void main()\n{\n"
    "  vec4 world = ModelMatrix * vec4(pos, 1.0);\n"
    "  wpos = world.xyz;\n"
    "  wnor = transpose(inverse(mat3(ModelMatrix))) * nor;\n"
    "  dif = diffuse;\n"
    "  weights = corner;\n"
    "  vertices = ivec3(tri + 0.5);\n"
    "  gl_Position = ModelViewProjectionMatrix * vec4(pos, 1.0);\n"
    "  gl_Position.z -= 2e-5 * gl_Position.w;  /* win the depth tie with the object's own draw */\n"
    "}\n"
)


def _glossy_fetch(K: int) -> str:
    """The interpolated ``M·L`` of a fragment: its triangle's three vertices' ``n`` vec4 (a
    stream texture, :func:`stream_texture`) weighted by the fragment's barycentric weights."""
    n = packing.attribute_count(K, True)
    w = STREAM_WIDTH
    return (f"vec4 fetch(int i)\n{{\n  return texelFetch(stream, ivec2(i % {w}, i / {w}), 0);\n}}\n"
            f"void prt_incident(out float f[{packing.GROUP * n}])\n{{\n"
            f"  ivec3 first = vertices * {n};\n"
            f"  for (int i = 0; i < {n}; i++) {{\n"
            "    vec4 q = weights.x * fetch(first.x + i) + weights.y * fetch(first.y + i)\n"
            "           + weights.z * fetch(first.z + i);\n"
            f"    f[{packing.GROUP} * i] = q.x; f[{packing.GROUP} * i + 1] = q.y; f[{packing.GROUP} * i + 2] = q.z; "
            f"f[{packing.GROUP} * i + 3] = q.w;\n"
            "  }\n}\n")


POLY = ("float prt_poly(vec4 a, vec4 b, float x)  /* a.x + a.y x + … + b.y x⁵ (Horner) */\n"
        "{\n  return a.x + x * (a.y + x * (a.z + x * (a.w + x * (b.x + x * b.y))));\n}\n")


def _axis_lines(j: int) -> str:
    """Axis j at fraction axes[j] of the angle from n toward r, and the SH there."""
    f = f"gloss.axes[{j}]"
    return (f"  vec3 a{j} = s > 1e-6 ? normalize(sin((1.0 - {f}) * theta) * nn + sin({f} * theta) * r) : nn;\n"
            f"  float Y{j}[K_];\n  prt_sh(a{j}, Y{j});\n")


def glossy_fragment_source(K: int, fetch: str | None = None, diffuse: str = "dif", groups: int | None = None) -> str:
    """Per fragment: ``x = n·v``, the two lobe axes between ``n`` and the reflected view direction
    ``r``, then ``Σ_j Σ_k w_jl(x) Y_k(a_j) (M·L)_k`` over the interpolated incident-radiance stream
    (RGB layout of :mod:`prt_addon.packing`, read by :func:`_glossy_fetch`: any degree), times the
    glossy weight ``W(x)``, plus the
    per-vertex diffuse radiance times ``D(x)``: :func:`prt_addon.shading.glossy_radiance`. A texel
    bake's shader passes its own ``fetch`` (``prt_incident`` from the incident atlas, filling
    ``groups`` vec4s), and ``diffuse`` expression (:func:`texel_glossy_fragment_source`)."""
    L = _degree(K)
    n = packing.attribute_count(K, True) if groups is None else groups
    g = packing.GROUP
    A = view_lobes.axis_count(L)
    weights = "".join(f"  float w{j}_{l} = prt_poly(gloss.band[{2 * (j * (L + 1) + l)}], "
                      f"gloss.band[{2 * (j * (L + 1) + l) + 1}], x);\n"
                      for j in range(A) for l in range(L + 1))
    terms = "".join(f"  c += ({' + '.join(f'w{j}_{math.isqrt(k)} * Y{j}[{k}]' for j in range(A))}) * "
                    f"vec3(f[{packing.float_index(k, 0, True)}], f[{packing.float_index(k, 1, True)}], "
                    f"f[{packing.float_index(k, 2, True)}]);\n" for k in range(K))
    axes = "".join(_axis_lines(j) for j in range(A)).replace("K_", str(K))
    return (
        POLY + (_glossy_fetch(K) if fetch is None else fetch) + "void main()\n{\n"
        "  vec3 nn = normalize(wnor);\n"
        "  vec3 v = gloss.eye.w > 0.5 ? normalize(gloss.eye.xyz - wpos) : normalize(gloss.eye.xyz);\n"
        "  float x = clamp(dot(nn, v), 0.0, 1.0);\n"
        "  vec3 r = 2.0 * x * nn - v;\n"
        "  float theta = acos(x);\n  float s = sin(theta);\n"
        f"{axes}{weights}"
        f"  float f[{g * n}];\n  prt_incident(f);\n"
        "  vec3 c = vec3(0.0);\n"
        f"{terms}"
        "  vec3 W = vec3(prt_poly(gloss.weight[0], gloss.weight[1], x), prt_poly(gloss.weight[2], gloss.weight[3], x),"
        " prt_poly(gloss.weight[4], gloss.weight[5], x));\n"
        "  float D = prt_poly(gloss.layer[0], gloss.layer[1], x);\n"
        f"  fragColor = vec4((D * {diffuse} + W * c) * gloss.exposure.x, 1.0);\n"
        "}\n"
    )


def _compile_glossy(K: int, tag: str, varyings, sampler: str, inputs, vertex: str, fragment: str,
                    resolution: bool = False):
    """A glossy shader of ``K`` coefficients: the slot's ``gloss`` block, ``sampler`` (FLOAT_2D), the
    model matrices (and ``resolution``), vertex ``inputs`` [(name, kind)], ``varyings`` [(kind, name,
    flat)] from the vertex stage, the SH functions before ``fragment``."""
    import gpu

    iface = gpu.types.GPUStageInterfaceInfo(f"prt_{tag}_iface_{K}")
    for kind, name, flat in varyings:
        (iface.flat if flat else iface.smooth)(kind, name)
    info = gpu.types.GPUShaderCreateInfo()
    info.typedef_source(glossy_typedef_source(K))
    info.uniform_buf(0, "PRTGloss", "gloss")
    info.sampler(0, "FLOAT_2D", sampler)
    info.push_constant("MAT4", "ModelViewProjectionMatrix")
    info.push_constant("MAT4", "ModelMatrix")
    if resolution:
        info.push_constant("FLOAT", "resolution")
    for i, (name, kind) in enumerate(inputs):
        info.vertex_in(i, kind, name)
    info.vertex_out(iface)
    info.fragment_out(0, "VEC4", "fragColor")
    info.vertex_source(vertex)
    info.fragment_source(sh_function_source(_degree(K)) + fragment)
    return gpu.shader.create_from_info(info)  # iface, alive until here, outlives the compile


def create_glossy_shader(K: int):
    """Compile the glossy PRT shader (any degree): per corner the position, normal, diffuse
    radiance, its triangle's vertex indices ``tri`` and its barycentric one-hot ``corner``; the
    incident radiance from the stream texture ``stream``."""
    varyings = [("VEC3", name, False) for name in ("wpos", "wnor", "dif", "weights")] + [("IVEC3", "vertices", True)]
    inputs = [(name, "VEC3") for name in ("pos", "nor", "diffuse", "corner", "tri")]
    return _compile_glossy(K, "glossy", varyings, "stream", inputs, GLOSSY_VERTEX_SOURCE, glossy_fragment_source(K))


TEXEL_GLOSSY_VERTEX_SOURCE = (
    "void main()\n{\n"
    "  vec4 world = ModelMatrix * vec4(pos, 1.0);\n"
    "  wpos = world.xyz;\n"
    "  wnor = transpose(inverse(mat3(ModelMatrix))) * nor;\n"
    "  shade = albedo;\n"
    "  texel_uv = uv;\n"
    "  gl_Position = ModelViewProjectionMatrix * vec4(pos, 1.0);\n"
    "  gl_Position.z -= 2e-5 * gl_Position.w;  /* win the depth tie with the object's own draw */\n"
    "}\n"
)


def texel_glossy_fragment_source(K: int) -> str:
    """A glossy texel bake's fragment shader: ``M·L`` (3K) and ``T·L`` (3) per texel from the
    incident atlas the light change writes (:mod:`operators.kinds.texel_glossy`, the tile layout
    of :class:`prt_addon.texels.Atlas`), bilinear as the CPU samples it, then the glossy lobe of
    :func:`glossy_fragment_source`; the diffuse part is the corner's weighted albedo × ``T·L``."""
    from ..prt_addon import texels

    floats = packing.display_float_count(K)
    tiles = texels.Atlas(1, 1, floats).tiles
    fetch = (TAP_SOURCE + f"void prt_incident(out float f[{packing.GROUP * tiles}])\n{{\n"
             f"{_atlas_taps(floats, tiles, 'f')}\n}}\n")
    return glossy_fragment_source(K, fetch, f"shade * vec3(f[{3 * K}], f[{3 * K + 1}], f[{3 * K + 2}])", tiles)


def create_texel_glossy_shader(K: int):
    """Compile a glossy texel bake's shader: per corner the position, normal, weighted albedo and
    UV; the incident atlas ``atlas`` (``resolution`` texels per side) and the slot's ``gloss``."""
    varyings = [("VEC3", name, False) for name in ("wpos", "wnor", "shade")] + [("VEC2", "texel_uv", False)]
    inputs = [("pos", "VEC3"), ("nor", "VEC3"), ("albedo", "VEC3"), ("uv", "VEC2")]
    return _compile_glossy(K, "texel_glossy", varyings, "atlas", inputs, TEXEL_GLOSSY_VERTEX_SOURCE,
                           texel_glossy_fragment_source(K), resolution=True)


def _degree(K: int) -> int:
    from ..prt_addon import sh

    return sh.degree_of_count(K)


def gloss_buffer_data(terms, eye, exposure: float):
    """The std140 float block for ``PRTGloss`` from a slot's :class:`prt_addon.layers.Terms`: the
    band weights' polynomials (two vec4 each), the glossy weight's per channel, the diffuse
    layer's, the axes' fractions, the eye (xyz; w = 1 a point, 0 a direction toward the viewer)
    and the exposure."""
    import numpy as np

    def polys(coeffs):  # (..., TERMS) → (2·…, 4): each polynomial in two vec4s
        flat = np.asarray(coeffs, np.float32).reshape(-1, view_lobes.TERMS)
        out = np.zeros((flat.shape[0], 8), np.float32)
        out[:, :view_lobes.TERMS] = flat
        return out.reshape(-1, 4)

    axes = np.zeros((1, 4), np.float32)
    axes[0, :len(terms.fractions)] = terms.fractions
    return np.vstack([polys(terms.bands), polys(terms.weight), polys(terms.layer), axes,
                      np.asarray(eye, np.float32)[None], np.array([[exposure, 0, 0, 0]], np.float32)])
