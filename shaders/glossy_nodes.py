"""The "PRT Glossy" shader node group for Eevee and Cycles: glossy PRT in final renders.

One group per shown degree, ``PRT Glossy L{degree}``. It reads the per-vertex stream the light
handler writes (:mod:`operators.glossy_light`): Attribute nodes (Geometry) ``_prt_l0 …`` holding
the incident radiance ``M·L`` (K × 3, RGB layout of :mod:`prt_addon.packing`) followed by the
diffuse ``T·L`` (3 floats). Its inputs are the material slot's :class:`prt_addon.layers.Terms`:
``Albedo``, ``Diffuse Weight``, the lobe axes' fractions ``Axis j``, the band weights'
polynomials ``Band j l t``, the glossy weight's ``Gloss t`` (RGB) and the diffuse layer's
``Layer t`` (power basis in ``x = n·v``, the Geometry node's Normal · Incoming).

Output ``Color`` = ``(D(x) · Diffuse Weight · Albedo · T·L + W(x) · Σ_j Σ_k w_jl(x) (M·L)_k
Y_k(a_j)) · exposure`` with the axes ``a_j`` between the normal and the reflected view
direction (:mod:`prt_addon.view_lobes`), ``Y`` built from Math nodes by the same normalised
Legendre recurrence as :mod:`prt_addon.sh` (its constants written out) —
:func:`prt_addon.shading.glossy_radiance` per shading point. Budget: degree 3 needs 13
Attribute nodes (Eevee takes 14).
"""

from __future__ import annotations

import math

import bpy
import numpy as np

from ..prt_addon import packing, sh, view_lobes
from . import budgets
from .nodes import EXPOSURE_PROPERTY, _scene_value, _separate, _vmath

GROUP_PREFIX = "PRT Glossy"
GROUP_VERSION = 3  # 2: the horizon share; 3: the view lobe (two axes, Fresnel and layering by n·v)


def group_name(degree: int) -> str:
    return f"{GROUP_PREFIX} L{degree}"


CAMERA_GROUP = f"{GROUP_PREFIX} Camera"
CAMERA_ATTRIBUTES = [f"{packing.INCIDENT_PREFIX}0", f"{packing.INCIDENT_PREFIX}1"]  # diffuse light, glossy


def build_camera_group():
    """The group of a glossy bake beyond the renders' attribute budget (any degree): per face
    corner the light handler writes, toward the scene camera, the diffuse light and the glossy
    radiance (:func:`operators.kinds.glossy_streams.toward_camera`); ``Color`` = ``(Albedo ·
    diffuse light + glossy) · exposure``."""
    existing = bpy.data.node_groups.get(CAMERA_GROUP)
    if existing is not None and existing.get("prt_group_version") == GROUP_VERSION:
        return existing
    tree = existing if existing is not None else bpy.data.node_groups.new(CAMERA_GROUP, "ShaderNodeTree")
    tree.interface.clear()
    albedo = tree.interface.new_socket("Albedo", in_out="INPUT", socket_type="NodeSocketColor")
    albedo.default_value = (0.8, 0.8, 0.8, 1.0)
    tree.interface.new_socket("Color", in_out="OUTPUT", socket_type="NodeSocketColor")
    tree.nodes.clear()
    nodes, links = tree.nodes, tree.links
    g_in, g_out = nodes.new("NodeGroupInput"), nodes.new("NodeGroupOutput")
    g_in.location, g_out.location = (-600, 200), (600, 0)
    read = []
    for i, name in enumerate(CAMERA_ATTRIBUTES):
        attr = nodes.new("ShaderNodeAttribute")
        attr.attribute_type, attr.attribute_name = "GEOMETRY", name
        attr.name = attr.label = ("PRT diffuse light", "PRT glossy")[i]
        attr.location = (-600, -200 * i)
        read.append(attr.outputs["Vector"])
    tinted = _vmath(nodes, "MULTIPLY", -300, 100)
    links.new(read[0], tinted.inputs[0])
    links.new(g_in.outputs["Albedo"], tinted.inputs[1])
    both = _vmath(nodes, "ADD", 0, 0)
    links.new(tinted.outputs["Vector"], both.inputs[0])
    links.new(read[1], both.inputs[1])
    exposure = _scene_value(nodes, "PRT Exposure", EXPOSURE_PROPERTY, (0, -250))
    scaled = _vmath(nodes, "SCALE", 300, 0)
    links.new(both.outputs["Vector"], scaled.inputs[0])
    links.new(exposure.outputs["Fac"], scaled.inputs["Scale"])
    links.new(scaled.outputs["Vector"], g_out.inputs["Color"])
    tree["prt_glossy_camera"] = True
    tree["prt_group_version"] = GROUP_VERSION
    return tree


def stream_floats(K: int) -> int:
    """Floats per vertex of the glossy display stream: M·L (K × 3), then T·L (3)."""
    return packing.display_float_count(K)


def attribute_names(K: int) -> list:
    return [f"{packing.INCIDENT_PREFIX}{i}" for i in range(math.ceil(stream_floats(K) / packing.GROUP))]


class _Math:
    """Scalar expressions as Math nodes laid out in columns; constants (floats) fold away, so the
    recurrence below reads like :func:`prt_addon.sh.legendre_q` and builds only the nodes it needs."""

    def __init__(self, tree):
        self.tree, self.column = tree, {}

    def node(self, op, a, b, x):
        node = self.tree.nodes.new("ShaderNodeMath")
        node.operation = op
        y = self.column.get(x, 0)
        self.column[x] = y - 60
        node.location = (x, y)
        for socket, value in zip(node.inputs, (a, b)):
            if isinstance(value, float):
                socket.default_value = value
            else:
                self.tree.links.new(value, socket)
        return node.outputs[0]

    def mul(self, a, b, x):
        if isinstance(a, float) and isinstance(b, float):
            return a * b
        if isinstance(a, float):
            a, b = b, a
        if isinstance(b, float) and b in (0.0, 1.0):
            return 0.0 if b == 0.0 else a
        return self.node("MULTIPLY", a, b, x)

    def add(self, a, b, x, op="ADD"):
        if isinstance(a, float) and isinstance(b, float):
            return a + b if op == "ADD" else a - b
        if isinstance(b, float) and b == 0.0:
            return a
        if isinstance(a, float) and a == 0.0 and op == "ADD":
            return b
        return self.node(op, a, b, x)

    def sub(self, a, b, x):
        return self.add(a, b, x, op="SUBTRACT")


def _sh_sockets(m: _Math, xyz, L: int) -> list:
    """Y_k(r) for k = l(l+1)+m (sockets, or floats where constant) from the reflection's x, y, z."""
    x, y, z = xyz
    a, b = sh._legendre_coeffs(L)  # noqa: SLF001 — the one home of the recurrence's constants
    c, s = [1.0], [0.0]
    for _ in range(L):
        c_prev, s_prev = c[-1], s[-1]
        c.append(m.sub(m.mul(c_prev, x, -1700), m.mul(s_prev, y, -1700), -1600))
        s.append(m.add(m.mul(c_prev, y, -1700), m.mul(s_prev, x, -1700), -1600))
    q, qmm = {}, 1.0 / math.sqrt(4.0 * math.pi)
    for mm in range(L + 1):
        if mm > 0:
            qmm *= -math.sqrt((2.0 * mm + 1.0) / (2.0 * mm))
        q[(mm, mm)] = qmm
        if mm + 1 <= L:
            q[(mm + 1, mm)] = m.mul(z, math.sqrt(2.0 * mm + 3.0) * qmm, -1500)
        for l in range(mm + 2, L + 1):
            inner = m.sub(m.mul(z, q[(l - 1, mm)], -1400), m.mul(q[(l - 2, mm)], float(b[l, mm]), -1400), -1300)
            q[(l, mm)] = m.mul(inner, float(a[l, mm]), -1200)
    Y = [0.0] * sh.sh_count(L)
    for l in range(L + 1):
        base = l * (l + 1)
        Y[base] = q[(l, 0)]
        for mm in range(1, l + 1):
            f = m.mul(q[(l, mm)], math.sqrt(2.0), -1100)
            Y[base + mm], Y[base - mm] = m.mul(f, c[mm], -1000), m.mul(f, s[mm], -1000)
    return Y


def band_input(j: int, l: int, t: int) -> str:
    return f"Band {j} {l} {t}"


def _interface(tree, L: int, tiles: int = 0) -> None:
    iface = tree.interface
    iface.clear()
    for i in range(tiles):  # the texel group's stream, from its source group (shaders.texel_nodes)
        iface.new_socket(f"T{i}", in_out="INPUT", socket_type="NodeSocketVector")
        iface.new_socket(f"T{i} Alpha", in_out="INPUT", socket_type="NodeSocketFloat")
    iface.new_socket("Albedo", in_out="INPUT", socket_type="NodeSocketColor").default_value = (0.8, 0.8, 0.8, 1.0)
    iface.new_socket("Diffuse Weight", in_out="INPUT", socket_type="NodeSocketFloat").default_value = 1.0
    axes = view_lobes.axis_count(L)
    for j in range(axes):
        iface.new_socket(f"Axis {j}", in_out="INPUT", socket_type="NodeSocketFloat")
    names = [band_input(j, l, t) for j in range(axes) for l in range(L + 1) for t in range(view_lobes.TERMS)]
    for name in names + [f"Layer {t}" for t in range(view_lobes.TERMS)]:
        iface.new_socket(name, in_out="INPUT", socket_type="NodeSocketFloat")
    for t in range(view_lobes.TERMS):
        iface.new_socket(f"Gloss {t}", in_out="INPUT", socket_type="NodeSocketVector")
    iface.new_socket("Color", in_out="OUTPUT", socket_type="NodeSocketColor")


def set_inputs(node, terms) -> None:
    """A group node's inputs from a slot's :class:`prt_addon.layers.Terms`."""
    for j, fraction in enumerate(terms.fractions):
        node.inputs[f"Axis {j}"].default_value = float(fraction)
    for (j, l, t), value in np.ndenumerate(terms.bands):
        node.inputs[band_input(j, l, t)].default_value = float(value)
    for t in range(view_lobes.TERMS):
        node.inputs[f"Layer {t}"].default_value = float(terms.layer[t])
        node.inputs[f"Gloss {t}"].default_value = [float(c) for c in terms.weight[:, t]]


def build_group(degree: int, texels: bool = False):
    """Create (or return) the per-pixel glossy group of a degree ≤ the renders' budget — reading
    the stream from Attribute nodes, or (``texels``) from its tile inputs ``T0 …`` (a glossy texel
    bake's incident image, :mod:`operators.kinds.texel_glossy`, through its source group)."""
    degree = budgets.glossy_render_degree(degree)
    name = group_name(degree) + (" Texels" if texels else "")
    existing = bpy.data.node_groups.get(name)
    if existing is not None and existing.get("prt_group_version") == GROUP_VERSION:
        return existing
    tree = existing if existing is not None else bpy.data.node_groups.new(name, "ShaderNodeTree")
    K = sh.sh_count(degree)
    _interface(tree, degree, math.ceil(stream_floats(K) / packing.GROUP) if texels else 0)
    tree.nodes.clear()
    _fill(tree, degree, texels)
    tree["prt_glossy_degree"] = degree
    tree["prt_group_version"] = GROUP_VERSION
    return tree


def _stream(tree, K: int) -> list:
    out = []
    for i, name in enumerate(attribute_names(K)):
        attr = tree.nodes.new("ShaderNodeAttribute")
        attr.attribute_type = "GEOMETRY"
        attr.attribute_name = name
        attr.name = attr.label = f"PRT M·L {i}"
        attr.location = (-2200, -200 * i)
        out += _separate(tree, attr.outputs["Vector"], attr.outputs["Alpha"], -200 * i)
    return out


def _rgb(tree, sockets, x, y):
    node = tree.nodes.new("ShaderNodeCombineXYZ")
    node.location = (x, y)
    for socket, axis in zip(sockets, "XYZ"):
        tree.links.new(socket, node.inputs[axis])
    return node.outputs["Vector"]


def _horner(m: _Math, inputs, x, column: int):
    """``Σ_t c_t x^t`` of scalar sockets ``inputs`` (power basis) by Horner's rule."""
    total = inputs[-1]
    for c in reversed(inputs[:-1]):
        total = m.add(m.mul(total, x, column), c, column + 50)
    return total


def _view(tree, m: _Math):
    """Normal, x = clamp(n·v, 0, 1), the reflected view direction r = 2xn − v and θ = arccos x."""
    geometry = tree.nodes.new("ShaderNodeNewGeometry")
    geometry.location = (-2600, 700)
    dot = _vmath(tree.nodes, "DOT_PRODUCT", -2400, 700)
    tree.links.new(geometry.outputs["Normal"], dot.inputs[0])
    tree.links.new(geometry.outputs["Incoming"], dot.inputs[1])
    x = m.node("MINIMUM", m.node("MAXIMUM", dot.outputs["Value"], 0.0, -2300), 1.0, -2250)
    twice = _vmath(tree.nodes, "SCALE", -2200, 800)
    tree.links.new(geometry.outputs["Normal"], twice.inputs[0])
    tree.links.new(m.mul(x, 2.0, -2250), twice.inputs["Scale"])
    r = _vmath(tree.nodes, "SUBTRACT", -2100, 800)
    tree.links.new(twice.outputs["Vector"], r.inputs[0])
    tree.links.new(geometry.outputs["Incoming"], r.inputs[1])
    return geometry.outputs["Normal"], x, r.outputs["Vector"], m.node("ARCCOSINE", x, 0.0, -2200)


def _axis(tree, m: _Math, normal, r, theta, fraction, y: int):
    """``normalize(sin((1 − f)θ) n + sin(fθ) r + 1e-9 n)`` (n itself where θ = 0), as X, Y, Z sockets."""
    near = m.node("SINE", m.mul(m.sub(1.0, fraction, -2100), theta, -2050), 0.0, -2000)
    far = m.node("SINE", m.mul(fraction, theta, -2050), 0.0, -2000)
    a = _vmath(tree.nodes, "SCALE", -1950, y)
    tree.links.new(normal, a.inputs[0])
    tree.links.new(m.add(near, 1e-9, -1980), a.inputs["Scale"])
    b = _vmath(tree.nodes, "SCALE", -1950, y - 150)
    tree.links.new(r, b.inputs[0])
    tree.links.new(far, b.inputs["Scale"])
    total = _vmath(tree.nodes, "ADD", -1900, y)
    tree.links.new(a.outputs["Vector"], total.inputs[0])
    tree.links.new(b.outputs["Vector"], total.inputs[1])
    unit = _vmath(tree.nodes, "NORMALIZE", -1850, y)
    tree.links.new(total.outputs["Vector"], unit.inputs[0])
    sep = tree.nodes.new("ShaderNodeSeparateXYZ")
    sep.location = (-1800, y)
    tree.links.new(unit.outputs["Vector"], sep.inputs["Vector"])
    return sep.outputs["X"], sep.outputs["Y"], sep.outputs["Z"]


def _lobe_sum(tree, m: _Math, g_in, stream, L: int):
    """``Σ_k (Σ_j w_jl(x) Y_k(a_j)) (M·L)_k`` (RGB vector socket) and x."""
    normal, x, r, theta = _view(tree, m)
    Y, w = [], []
    for j in range(view_lobes.axis_count(L)):
        Y.append(_sh_sockets(m, _axis(tree, m, normal, r, theta, g_in.outputs[f"Axis {j}"], 900 + 300 * j), L))
        w.append([_horner(m, [g_in.outputs[band_input(j, l, t)] for t in range(view_lobes.TERMS)], x, -900)
                  for l in range(L + 1)])
    total = None
    for k in range(sh.sh_count(L)):
        l = math.isqrt(k)
        parts = [m.mul(w[j][l], Y[j][k], -700) for j in range(len(Y))]
        weight = parts[0]
        for part in parts[1:]:
            weight = m.add(weight, part, -650)
        term = _vmath(tree.nodes, "SCALE", -500, -160 * k)
        tree.links.new(_rgb(tree, [stream[packing.float_index(k, c, True)] for c in range(3)], -600, -160 * k),
                       term.inputs[0])
        tree.links.new(weight, term.inputs["Scale"])
        total = term if total is None else _add_vectors(tree, total, term, -300, -160 * k)
    return total, x


def _add_vectors(tree, a, b, x, y):
    add = _vmath(tree.nodes, "ADD", x, y)
    tree.links.new(a.outputs["Vector"], add.inputs[0])
    tree.links.new(b.outputs["Vector"], add.inputs[1])
    return add


def _glossy_weight(tree, g_in, x):
    """``W(x)`` (vector socket): Horner's rule on the ``Gloss t`` vectors."""
    total = g_in.outputs[f"Gloss {view_lobes.TERMS - 1}"]
    for t in reversed(range(view_lobes.TERMS - 1)):
        scaled = _vmath(tree.nodes, "SCALE", -200, 500 + 60 * t)
        tree.links.new(total, scaled.inputs[0])
        tree.links.new(x, scaled.inputs["Scale"])
        add = _vmath(tree.nodes, "ADD", -100, 500 + 60 * t)
        tree.links.new(scaled.outputs["Vector"], add.inputs[0])
        tree.links.new(g_in.outputs[f"Gloss {t}"], add.inputs[1])
        total = add.outputs["Vector"]
    return total


def _fill(tree, L: int, texels: bool = False) -> None:
    K = sh.sh_count(L)
    nodes, links = tree.nodes, tree.links
    g_in, g_out = nodes.new("NodeGroupInput"), nodes.new("NodeGroupOutput")
    g_in.location, g_out.location = (-2800, 400), (900, 0)
    if texels:
        n = math.ceil(stream_floats(K) / packing.GROUP)
        stream = [s for i in range(n) for s in _separate(tree, g_in.outputs[f"T{i}"], g_in.outputs[f"T{i} Alpha"],
                                                           -200 * i)]
    else:
        stream = _stream(tree, K)
    m = _Math(tree)
    total, x = _lobe_sum(tree, m, g_in, stream, L)
    glossy = _vmath(nodes, "MULTIPLY", 0, 100)
    links.new(total.outputs["Vector"], glossy.inputs[0])
    links.new(_glossy_weight(tree, g_in, x), glossy.inputs[1])
    diffuse = _vmath(nodes, "MULTIPLY", 0, 300)
    links.new(_rgb(tree, stream[3 * K:3 * K + 3], -200, 300), diffuse.inputs[0])
    links.new(g_in.outputs["Albedo"], diffuse.inputs[1])
    layer = _horner(m, [g_in.outputs[f"Layer {t}"] for t in range(view_lobes.TERMS)], x, -400)
    weighted = _vmath(nodes, "SCALE", 200, 300)
    links.new(diffuse.outputs["Vector"], weighted.inputs[0])
    links.new(m.mul(g_in.outputs["Diffuse Weight"], layer, 100), weighted.inputs["Scale"])
    both = _add_vectors(tree, weighted, glossy, 400, 200)
    exposure = _scene_value(nodes, "PRT Exposure", EXPOSURE_PROPERTY, (400, 400))
    scaled = _vmath(nodes, "SCALE", 600, 0)
    links.new(both.outputs["Vector"], scaled.inputs[0])
    links.new(exposure.outputs["Fac"], scaled.inputs["Scale"])
    links.new(scaled.outputs["Vector"], g_out.inputs["Color"])
