"""Baked transport ↔ mesh attributes, with metadata, following :mod:`prt_addon.packing`.

Metadata lives in the mesh ID property ``prt_bake`` (a dict): version, mode, degree,
samples, seed, bounces, rgb, layout, the attribute names written, time and error figures.
Only attributes listed there are ours: any other attribute with one of our names is the
user's and is never overwritten.
"""

from __future__ import annotations

import numpy as np

from ..prt_addon import packing, sh

META_KEY = "prt_bake"
VERSION = 1


class AttributeConflict(ValueError):
    pass


def is_baked(obj) -> bool:
    """Does ``obj`` hold a PRT bake (a mesh with our metadata)?"""
    return obj.type == "MESH" and META_KEY in obj.data


def owned_names(mesh) -> list:
    meta = mesh.get(META_KEY)
    return list(meta.get("attributes", [])) if meta is not None else []


def check_writable(mesh, names) -> None:
    """Raise if an attribute we would write exists and is not ours."""
    ours = set(owned_names(mesh))
    clash = [n for n in names if n in mesh.attributes and n not in ours]
    if clash:
        raise AttributeConflict(
            f"mesh '{mesh.name}' already has attribute(s) {', '.join(clash)} that PRT Bake did not "
            "write; rename them to bake (they are left untouched)")


def remove_ours(mesh) -> None:
    for name in owned_names(mesh):
        attr = mesh.attributes.get(name)
        if attr is not None:
            mesh.attributes.remove(attr)
    if META_KEY in mesh:
        del mesh[META_KEY]


def write_transport(mesh, transport: np.ndarray, meta: dict) -> list:
    """Replace our attributes on ``mesh`` by ``transport`` (V, K) or (V, K, 3); returns names."""
    rgb = transport.ndim == 3
    K = transport.shape[1]
    names = packing.attribute_names(K, rgb)
    check_writable(mesh, names)
    if transport.shape[0] != len(mesh.vertices):
        raise ValueError(f"transport has {transport.shape[0]} rows, mesh '{mesh.name}' has "
                         f"{len(mesh.vertices)} vertices")
    colors = mesh.color_attributes
    active, render = colors.active_color_name, colors.render_color_index
    remove_ours(mesh)
    groups = packing.pack(transport)
    for name, group in zip(names, groups):
        attr = mesh.attributes.new(name, "FLOAT_COLOR", "POINT")
        attr.data.foreach_set("color", np.ascontiguousarray(group, np.float32).ravel())
    # adding colour attributes must not change which one the user renders or paints
    if active:
        colors.active_color_name = active
    if render >= 0 and render < len(colors):
        colors.render_color_index = render
    mesh[META_KEY] = {**meta, "version": VERSION, "layout": packing.LAYOUT, "rgb": rgb,
                      "degree": sh.degree_of_count(K), "attributes": names}
    mesh.update()
    return names


def read_transport(obj):
    """Decode an object's baked attributes: ``(T, meta)`` with T (V, K) or (V, K, 3) float32.

    Raises ``KeyError`` if the mesh holds no PRT bake.
    """
    mesh = obj.data if hasattr(obj, "data") else obj
    meta_prop = mesh.get(META_KEY)
    if meta_prop is None:
        raise KeyError(f"'{mesh.name}' has no PRT bake")
    meta = meta_prop.to_dict()
    K = sh.sh_count(int(meta["degree"]))
    rgb = bool(meta["rgb"])
    V = len(mesh.vertices)
    groups = np.empty((len(meta["attributes"]), V * 4), np.float32)
    for i, name in enumerate(meta["attributes"]):
        attr = mesh.attributes.get(name)
        if attr is None:
            raise KeyError(f"'{mesh.name}': baked attribute '{name}' is missing")
        attr.data.foreach_get("color", groups[i])
    return packing.unpack(groups.reshape(-1, V, 4), K, rgb), meta
