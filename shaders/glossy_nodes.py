"""The "PRT Glossy" shader node group for Eevee and Cycles: glossy PRT in final renders.

One group per shown degree, ``PRT Glossy L{degree}``. It reads the per-vertex stream the light
handler writes (:mod:`operators.glossy_light`): Attribute nodes (Geometry) ``_prt_l0 …`` holding
the incident radiance ``M·L`` (K × 3, RGB layout of :mod:`prt_addon.packing`) followed by the
diffuse ``T·L`` (3 floats). Its inputs are the material's: ``Albedo``, ``Specular`` (the glossy
weight), ``Diffuse Weight`` and ``Lobe 0 … Lobe L`` (the lobe's factor per band, :mod:`prt_addon.lobes`).

Output ``Color`` = ``(Diffuse Weight · Albedo · T·L + Specular · Σ_k λ_l(k) (M·L)_k Y_k(r) / E(n·v))
· exposure`` with ``r`` the Texture Coordinate node's *Reflection* (world space), ``E`` the lobe's
horizon share (inputs ``Horizon 0 … 4``, a quartic in the Geometry node's Normal · Incoming), ``Y`` built
from Math nodes by the same normalised Legendre recurrence as :mod:`prt_addon.sh` (its
constants written out) — :func:`prt_addon.shading.shade_glossy` per shading point. Budget:
degree 3 needs 13 Attribute nodes (Eevee takes 14).
"""

from __future__ import annotations

import math

import bpy

from ..prt_addon import lobes, packing, sh
from . import budgets
from .nodes import EXPOSURE_PROPERTY, _scene_value, _separate, _vmath

GROUP_PREFIX = "PRT Glossy"
GROUP_VERSION = 2  # 2: the horizon share


def group_name(degree: int) -> str:
    return f"{GROUP_PREFIX} L{degree}"


def stream_floats(K: int) -> int:
    """Floats per vertex of the glossy display stream: M·L (K × 3), then T·L (3)."""
    return 3 * K + 3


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


def _interface(tree, L: int) -> None:
    iface = tree.interface
    iface.clear()
    for name, kind, default in (("Albedo", "NodeSocketColor", (0.8, 0.8, 0.8, 1.0)),
                                ("Specular", "NodeSocketColor", (0.04, 0.04, 0.04, 1.0)),
                                ("Diffuse Weight", "NodeSocketFloat", 1.0)):
        sock = iface.new_socket(name, in_out="INPUT", socket_type=kind)
        sock.default_value = default
    for l in range(L + 1):
        iface.new_socket(f"Lobe {l}", in_out="INPUT", socket_type="NodeSocketFloat").default_value = 1.0
    for i in range(lobes.HORIZON_TERMS):
        iface.new_socket(f"Horizon {i}", in_out="INPUT", socket_type="NodeSocketFloat").default_value = float(i == 0)
    iface.new_socket("Color", in_out="OUTPUT", socket_type="NodeSocketColor")


def build_group(degree: int):
    """Create (or return) the glossy group of a shown degree (≤ the glossy display limit)."""
    degree = budgets.glossy_display_degree(degree)
    name = group_name(degree)
    existing = bpy.data.node_groups.get(name)
    if existing is not None and existing.get("prt_group_version") == GROUP_VERSION:
        return existing
    tree = existing if existing is not None else bpy.data.node_groups.new(name, "ShaderNodeTree")
    _interface(tree, degree)
    tree.nodes.clear()
    _fill(tree, degree)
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


def _horizon_share(tree, m: _Math, g_in):
    """``Σ h_i x^i`` (Horner) at ``x = clamp(n·v, 0, 1)`` from the Geometry node's Normal and Incoming."""
    geometry = tree.nodes.new("ShaderNodeNewGeometry")
    geometry.location = (-1000, 700)
    dot = _vmath(tree.nodes, "DOT_PRODUCT", -800, 700)
    tree.links.new(geometry.outputs["Normal"], dot.inputs[0])
    tree.links.new(geometry.outputs["Incoming"], dot.inputs[1])
    x = m.node("MAXIMUM", dot.outputs["Value"], 0.0, -600)
    x = m.node("MINIMUM", x, 1.0, -600)
    total = g_in.outputs[f"Horizon {lobes.HORIZON_TERMS - 1}"]
    for i in reversed(range(lobes.HORIZON_TERMS - 1)):
        total = m.add(m.mul(total, x, -500), g_in.outputs[f"Horizon {i}"], -450)
    return total


def _fill(tree, L: int) -> None:
    K = sh.sh_count(L)
    nodes, links = tree.nodes, tree.links
    g_in, g_out = nodes.new("NodeGroupInput"), nodes.new("NodeGroupOutput")
    g_in.location, g_out.location = (-2400, 400), (900, 0)
    stream = _stream(tree, K)
    coords = nodes.new("ShaderNodeTexCoord")
    coords.location = (-2000, 400)
    sep = nodes.new("ShaderNodeSeparateXYZ")
    sep.location = (-1800, 400)
    links.new(coords.outputs["Reflection"], sep.inputs["Vector"])
    m = _Math(tree)
    Y = _sh_sockets(m, (sep.outputs["X"], sep.outputs["Y"], sep.outputs["Z"]), L)
    total = None
    for k in range(K):
        weight = m.mul(g_in.outputs[f"Lobe {math.isqrt(k)}"], Y[k], -700)  # λ_l Y_k(r); band l = ⌊√k⌋
        term = _vmath(nodes, "SCALE", -500, -160 * k)
        links.new(_rgb(tree, [stream[packing.float_index(k, c, True)] for c in range(3)], -600, -160 * k),
                  term.inputs[0])
        links.new(weight, term.inputs["Scale"])
        if total is None:
            total = term
        else:
            add = _vmath(nodes, "ADD", -300, -160 * k)
            links.new(total.outputs["Vector"], add.inputs[0])
            links.new(term.outputs["Vector"], add.inputs[1])
            total = add
    share = _horizon_share(tree, m, g_in)  # the lobe's share above the horizon, E(n·v)
    unclipped = _vmath(nodes, "SCALE", -150, 100)
    links.new(total.outputs["Vector"], unclipped.inputs[0])
    links.new(m.node("DIVIDE", 1.0, share, -300), unclipped.inputs["Scale"])
    glossy = _vmath(nodes, "MULTIPLY", 0, 100)
    links.new(unclipped.outputs["Vector"], glossy.inputs[0])
    links.new(g_in.outputs["Specular"], glossy.inputs[1])
    diffuse = _vmath(nodes, "MULTIPLY", 0, 300)
    links.new(_rgb(tree, stream[3 * K:3 * K + 3], -200, 300), diffuse.inputs[0])
    links.new(g_in.outputs["Albedo"], diffuse.inputs[1])
    weighted = _vmath(nodes, "SCALE", 200, 300)
    links.new(diffuse.outputs["Vector"], weighted.inputs[0])
    links.new(g_in.outputs["Diffuse Weight"], weighted.inputs["Scale"])
    both = _vmath(nodes, "ADD", 400, 200)
    links.new(weighted.outputs["Vector"], both.inputs[0])
    links.new(glossy.outputs["Vector"], both.inputs[1])
    exposure = _scene_value(nodes, "PRT Exposure", EXPOSURE_PROPERTY, (400, 400))
    scaled = _vmath(nodes, "SCALE", 600, 0)
    links.new(both.outputs["Vector"], scaled.inputs[0])
    links.new(exposure.outputs["Fac"], scaled.inputs["Scale"])
    links.new(scaled.outputs["Vector"], g_out.inputs["Color"])
