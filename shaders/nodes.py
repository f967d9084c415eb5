"""The "PRT Shading" shader node group for Eevee and Cycles, and its light values.

One group per attribute layout, named ``PRT Shading L{degree} {Mono|RGB}``. Inside:
Attribute nodes (Geometry) read ``_prt_0 …`` (the :mod:`prt_addon.packing` float stream:
``Vector`` = components 0–2, ``Alpha`` = component 3); the light coefficients are Combine XYZ
nodes named ``PRT L{k}`` and the exposure a Value node ``PRT Exposure`` — the one place the
light lives: :func:`update_light_values` sets them in every group, no tree is rebuilt.

Output ``Color`` = ``albedo · Σ_k L_k T_k`` (mono, with the group's ``Albedo`` input) or
``Σ_k L_k T_k`` (RGB), times the exposure — the same as :func:`prt_addon.shading.shade`.
Intended wiring (what ``prt.assign_shading`` builds): ``Color`` → Emission (Strength 1) →
Material Output, so Eevee and Cycles render the PRT result itself. Eevee allows at most 14
Attribute nodes per material: a bake needing more is drawn at the highest degree that fits,
with a warning.
"""

from __future__ import annotations

import bpy

from ..prt_addon import packing, sh
from . import budgets

GROUP_PREFIX = "PRT Shading"


def group_name(degree: int, rgb: bool) -> str:
    return f"{GROUP_PREFIX} L{degree} {'RGB' if rgb else 'Mono'}"


def fitting_degree(degree: int, rgb: bool) -> int:
    """The highest degree ≤ ``degree`` whose layout fits Eevee's attribute budget."""
    return budgets.render_degree(degree, rgb)


def _vmath(nodes, op, x, y):
    node = nodes.new("ShaderNodeVectorMath")
    node.operation = op
    node.location = (x, y)
    return node


def build_group(degree: int, rgb: bool):
    """Create (or return) the group for this layout."""
    name = group_name(degree, rgb)
    existing = bpy.data.node_groups.get(name)
    if existing is not None:
        return existing
    K = sh.sh_count(degree)
    n_attr = packing.attribute_count(K, rgb)
    if n_attr > budgets.EEVEE_ATTRIBUTE_LIMIT:
        raise ValueError(f"degree {degree} {'RGB' if rgb else 'mono'} needs {n_attr} attributes; "
                         f"Eevee allows {budgets.EEVEE_ATTRIBUTE_LIMIT} per material")
    tree = bpy.data.node_groups.new(name, "ShaderNodeTree")
    iface = tree.interface
    albedo = iface.new_socket("Albedo", in_out="INPUT", socket_type="NodeSocketColor")
    albedo.default_value = (1.0, 1.0, 1.0, 1.0)
    iface.new_socket("Color", in_out="OUTPUT", socket_type="NodeSocketColor")
    nodes, links = tree.nodes, tree.links
    g_in = nodes.new("NodeGroupInput")
    g_in.location = (-1400, 300)
    g_out = nodes.new("NodeGroupOutput")
    g_out.location = (900, 0)

    stream = []  # (socket, component) for each float of the packed stream
    for i in range(n_attr):
        attr = nodes.new("ShaderNodeAttribute")
        attr.attribute_type = "GEOMETRY"
        attr.attribute_name = f"{packing.PREFIX}{i}"
        attr.name = attr.label = f"PRT T{i}"
        attr.location = (-1400, -200 * i)
        sep = nodes.new("ShaderNodeSeparateXYZ")
        sep.location = (-1200, -200 * i)
        links.new(attr.outputs["Vector"], sep.inputs["Vector"])
        stream += [sep.outputs["X"], sep.outputs["Y"], sep.outputs["Z"], attr.outputs["Alpha"]]

    total = None
    for k in range(K):
        light = nodes.new("ShaderNodeCombineXYZ")
        light.name = light.label = f"PRT L{k}"
        light.location = (-900, -160 * k)
        if rgb:
            t = nodes.new("ShaderNodeCombineXYZ")
            t.location = (-700, -160 * k)
            for c, axis in enumerate("XYZ"):
                links.new(stream[packing.float_index(k, c, rgb)], t.inputs[axis])
            term = _vmath(nodes, "MULTIPLY", -500, -160 * k)
            links.new(t.outputs["Vector"], term.inputs[0])
            links.new(light.outputs["Vector"], term.inputs[1])
        else:
            term = _vmath(nodes, "SCALE", -500, -160 * k)
            links.new(light.outputs["Vector"], term.inputs[0])
            links.new(stream[packing.float_index(k, 0, rgb)], term.inputs["Scale"])
        if total is None:
            total = term
        else:
            add = _vmath(nodes, "ADD", -300 + 20 * k, -160 * k)
            links.new(total.outputs["Vector"], add.inputs[0])
            links.new(term.outputs["Vector"], add.inputs[1])
            total = add
    exposure = nodes.new("ShaderNodeValue")
    exposure.name = exposure.label = "PRT Exposure"
    exposure.outputs[0].default_value = 1.0
    exposure.location = (300, 200)
    scaled = _vmath(nodes, "SCALE", 500, 0)
    links.new(total.outputs["Vector"], scaled.inputs[0])
    links.new(exposure.outputs[0], scaled.inputs["Scale"])
    if rgb:
        links.new(scaled.outputs["Vector"], g_out.inputs["Color"])
    else:
        tinted = _vmath(nodes, "MULTIPLY", 700, 0)
        links.new(scaled.outputs["Vector"], tinted.inputs[0])
        links.new(g_in.outputs["Albedo"], tinted.inputs[1])
        links.new(tinted.outputs["Vector"], g_out.inputs["Color"])
    tree["prt_degree"] = degree
    tree["prt_rgb"] = rgb
    return tree


def prt_groups():
    return [g for g in bpy.data.node_groups if g.name.startswith(GROUP_PREFIX) and "prt_degree" in g]


def update_light_values(light, exposure: float = 1.0) -> None:
    """Write the light (K, 3) and exposure into every PRT group (missing bands → 0)."""
    for group in prt_groups():
        K = sh.sh_count(int(group["prt_degree"]))
        for k in range(K):
            node = group.nodes.get(f"PRT L{k}")
            if node is None:
                continue
            value = light[k] if k < len(light) else (0.0, 0.0, 0.0)
            for c, axis in enumerate("XYZ"):
                node.inputs[axis].default_value = float(value[c])
        node = group.nodes.get("PRT Exposure")
        if node is not None:
            node.outputs[0].default_value = float(exposure)


def read_light_values(group):
    """The light (K, 3) stored in a group (for tests and the panel)."""
    import numpy as np

    K = sh.sh_count(int(group["prt_degree"]))
    return np.array([[group.nodes[f"PRT L{k}"].inputs[a].default_value for a in "XYZ"] for k in range(K)])
