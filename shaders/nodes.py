"""The "PRT Shading" shader node group for Eevee and Cycles, and its light values.

One group per attribute layout, named ``PRT Shading L{degree} {Mono|RGB}``. Inside:
Attribute nodes (Geometry) read ``_prt_0 …`` (the :mod:`prt_addon.packing` float stream:
``Vector`` = components 0–2, ``Alpha`` = component 3). The light is not in the groups: the
Attribute nodes ``PRT L{k}`` and ``PRT Exposure`` (type View Layer) read the rendering scene's
custom properties ``prt_light_{k}`` (3 floats) and ``prt_exposure`` — one place per scene, written
once per light change by :func:`update_light_values` whatever the number of materials (a socket
write in a group re-tags every material using it: 13.9 ms per write at 300 materials). Eevee and
Cycles read them at every render and frame; the scene is tagged through one registered property
so the viewport's evaluated copy follows.

Output ``Color`` = ``albedo · Σ_k L_k T_k`` (mono, with the group's ``Albedo`` input) or
``Σ_k L_k T_k`` (RGB), times the exposure — the same as :func:`prt_addon.shading.shade`.
Intended wiring (what ``prt.assign_shading`` builds): ``Color`` → Emission (Strength 1) →
Material Output, so Eevee and Cycles render the PRT result itself. Eevee allows at most 14
Attribute nodes per material: a bake needing more renders through the "PRT Radiance" group
(:func:`build_radiance_group`), one attribute the light handler writes — any degree.
"""

from __future__ import annotations

import bpy
import numpy as np

from ..prt_addon import packing, sh
from ..prt_addon.settings import MAX_BAKE_DEGREE
from . import budgets

GROUP_PREFIX = "PRT Shading"


def group_name(degree: int, rgb: bool) -> str:
    return f"{GROUP_PREFIX} L{degree} {'RGB' if rgb else 'Mono'}"


def _vmath(nodes, op, x, y):
    node = nodes.new("ShaderNodeVectorMath")
    node.operation = op
    node.location = (x, y)
    return node


GROUP_VERSION = 2  # 2: light read from scene properties (1: Combine XYZ nodes in the group)
LIGHT_PROPERTY = "prt_light_{k}"
EXPOSURE_PROPERTY = "prt_exposure"


def light_property(k: int) -> str:
    return LIGHT_PROPERTY.format(k=k)


def build_group(degree: int, rgb: bool):
    """Create (or return) the group for this layout; a group of an older version is rebuilt in
    place (the materials using it keep their links)."""
    name = group_name(degree, rgb)
    existing = bpy.data.node_groups.get(name)
    if existing is not None and existing.get("prt_group_version") == GROUP_VERSION:
        return existing
    K = sh.sh_count(degree)
    n_attr = packing.attribute_count(K, rgb)
    if n_attr > budgets.EEVEE_ATTRIBUTE_LIMIT:
        raise ValueError(f"degree {degree} {'RGB' if rgb else 'mono'} needs {n_attr} attributes; "
                         f"Eevee allows {budgets.EEVEE_ATTRIBUTE_LIMIT} per material")
    tree = existing if existing is not None else bpy.data.node_groups.new(name, "ShaderNodeTree")
    _interface(tree)
    tree.nodes.clear()
    _fill(tree, degree, rgb)
    tree["prt_degree"] = degree
    tree["prt_rgb"] = rgb
    tree["prt_group_version"] = GROUP_VERSION
    return tree


def upgrade_groups() -> int:
    """Rebuild every PRT group of an older version (files saved before the light moved to the
    scene); returns how many."""
    old = [g for g in prt_groups() if g.get("prt_group_version") != GROUP_VERSION]
    for group in old:
        build_group(int(group["prt_degree"]), bool(group["prt_rgb"]))
    return len(old)


def _interface(tree) -> None:
    iface = tree.interface
    names = {(item.name, item.in_out) for item in iface.items_tree if item.item_type == "SOCKET"}
    if ("Albedo", "INPUT") not in names:
        albedo = iface.new_socket("Albedo", in_out="INPUT", socket_type="NodeSocketColor")
        albedo.default_value = (1.0, 1.0, 1.0, 1.0)
    if ("Color", "OUTPUT") not in names:
        iface.new_socket("Color", in_out="OUTPUT", socket_type="NodeSocketColor")


def _scene_value(nodes, name: str, prop: str, location):
    node = nodes.new("ShaderNodeAttribute")
    node.attribute_type = "VIEW_LAYER"
    node.attribute_name = prop
    node.name = node.label = name
    node.location = location
    return node


def _attribute_stream(tree, n_groups: int) -> list:
    """The packed float stream read from the geometry's ``_prt_<i>`` attributes."""
    nodes, stream = tree.nodes, []
    for i in range(n_groups):
        attr = nodes.new("ShaderNodeAttribute")
        attr.attribute_type = "GEOMETRY"
        attr.attribute_name = f"{packing.PREFIX}{i}"
        attr.name = attr.label = f"PRT T{i}"
        attr.location = (-1400, -200 * i)
        stream += _separate(tree, attr.outputs["Vector"], attr.outputs["Alpha"], -200 * i)
    return stream


def _separate(tree, vector, alpha, y) -> list:
    sep = tree.nodes.new("ShaderNodeSeparateXYZ")
    sep.location = (-1200, y)
    tree.links.new(vector, sep.inputs["Vector"])
    return [sep.outputs["X"], sep.outputs["Y"], sep.outputs["Z"], alpha]


def _fill(tree, degree: int, rgb: bool, stream=None) -> None:
    """The group's body: ``Σ_k L_k T_k`` (× albedo for mono) × exposure, the T's read from
    ``stream`` (a function of the tree and the number of float groups returning one socket per
    float of the :mod:`prt_addon.packing` stream; default: the geometry's attributes)."""
    K = sh.sh_count(degree)
    n_attr = packing.attribute_count(K, rgb)
    nodes, links = tree.nodes, tree.links
    g_in = nodes.new("NodeGroupInput")
    g_in.location = (-1400, 300)
    g_out = nodes.new("NodeGroupOutput")
    g_out.location = (900, 0)
    stream = (stream or _attribute_stream)(tree, n_attr)
    total = None
    for k in range(K):
        light = _scene_value(nodes, f"PRT L{k}", light_property(k), (-900, -160 * k))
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
    exposure = _scene_value(nodes, "PRT Exposure", EXPOSURE_PROPERTY, (300, 200))
    scaled = _vmath(nodes, "SCALE", 500, 0)
    links.new(total.outputs["Vector"], scaled.inputs[0])
    links.new(exposure.outputs["Fac"], scaled.inputs["Scale"])
    if rgb:
        links.new(scaled.outputs["Vector"], g_out.inputs["Color"])
    else:
        tinted = _vmath(nodes, "MULTIPLY", 700, 0)
        links.new(scaled.outputs["Vector"], tinted.inputs[0])
        links.new(g_in.outputs["Albedo"], tinted.inputs[1])
        links.new(tinted.outputs["Vector"], g_out.inputs["Color"])


RADIANCE_ATTRIBUTE = "_prt_radiance"  # Σ_k L_k T_k per vertex or corner (RGB), written on light changes
RADIANCE_PREFIX = "PRT Radiance"


def build_radiance_group(rgb: bool):
    """The group of a bake beyond Eevee's attribute budget (any degree): it reads the radiance
    the light handler writes (:mod:`operators.kinds.radiance_streams`) from one attribute, and
    multiplies by the exposure (and the albedo for mono) as the layout groups do."""
    name = f"{RADIANCE_PREFIX} {'RGB' if rgb else 'Mono'}"
    existing = bpy.data.node_groups.get(name)
    if existing is not None and existing.get("prt_group_version") == GROUP_VERSION:
        return existing
    tree = existing if existing is not None else bpy.data.node_groups.new(name, "ShaderNodeTree")
    _interface(tree)
    tree.nodes.clear()
    nodes, links = tree.nodes, tree.links
    g_in, g_out = nodes.new("NodeGroupInput"), nodes.new("NodeGroupOutput")
    g_in.location, g_out.location = (-600, 200), (600, 0)
    attr = nodes.new("ShaderNodeAttribute")
    attr.attribute_type, attr.attribute_name = "GEOMETRY", RADIANCE_ATTRIBUTE
    attr.name = attr.label = "PRT Radiance"
    attr.location = (-600, 0)
    exposure = _scene_value(nodes, "PRT Exposure", EXPOSURE_PROPERTY, (-600, -250))
    scaled = _vmath(nodes, "SCALE", 0, 0)
    links.new(attr.outputs["Vector"], scaled.inputs[0])
    links.new(exposure.outputs["Fac"], scaled.inputs["Scale"])
    out = scaled
    if not rgb:
        out = _vmath(nodes, "MULTIPLY", 300, 0)
        links.new(scaled.outputs["Vector"], out.inputs[0])
        links.new(g_in.outputs["Albedo"], out.inputs[1])
    links.new(out.outputs["Vector"], g_out.inputs["Color"])
    tree["prt_rgb"] = rgb
    tree["prt_group_version"] = GROUP_VERSION
    return tree


def prt_groups():
    return [g for g in bpy.data.node_groups if g.name.startswith(GROUP_PREFIX) and "prt_degree" in g]


def update_light_values(scene, light, exposure: float = 1.0) -> int:
    """Write the light (K, 3) and exposure into ``scene``'s properties that every group reads:
    all ``sh_count(MAX_BAKE_DEGREE)`` coefficients (missing bands → 0), each value only when it
    changed; returns how many values were written (0: nothing changed, nothing tagged)."""
    if getattr(scene, "library", None) is not None:
        return 0  # a linked scene is its own file's: its light is written there
    K = sh.sh_count(MAX_BAKE_DEGREE)
    values = sh.fit_coeffs(np.asarray(light, np.float64), K)
    wanted = {light_property(k): values[k].tolist() for k in range(K)}
    wanted[EXPOSURE_PROPERTY] = float(exposure)
    written = 0
    for name, value in wanted.items():
        if _stored(scene, name) != value:
            scene[name] = value
            written += 1
    if written:
        scene.prt.light_serial += 1  # an RNA write tags the scene once (its evaluated copy follows)
    return written


def _stored(scene, name: str):
    value = scene.get(name)
    return value.to_list() if hasattr(value, "to_list") else value


def read_light_values(scene, K: int) -> np.ndarray:
    """The light (K, 3) the groups read in ``scene`` (times nothing: exposure is separate)."""
    return np.array([_stored(scene, light_property(k)) or (0.0, 0.0, 0.0) for k in range(K)], np.float64)
