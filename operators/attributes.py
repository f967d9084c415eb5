"""Baked transport ↔ mesh attributes, with metadata, following :mod:`prt_addon.packing`.

Metadata lives in the mesh ID property ``prt_bake``: a :class:`prt_addon.bake_meta.BakeMeta`
as a dict (the one schema; :func:`read_meta` checks it). Only attributes listed there are
ours: any other attribute with one of our names is the user's and is never overwritten.
"""

from __future__ import annotations

import numpy as np

from ..prt_addon import packing
from ..prt_addon.bake_meta import BakeMeta, BakeMetaError

META_KEY = "prt_bake"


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
    roles = color_roles(mesh)
    for name in owned_names(mesh):
        attr = mesh.attributes.get(name)
        if attr is not None:
            mesh.attributes.remove(attr)
    if META_KEY in mesh:
        del mesh[META_KEY]
    set_color_roles(mesh, tuple(r if r in mesh.color_attributes else "" for r in roles))


def domain_size(mesh, domain: str) -> int:
    """Rows of a bake stored in ``domain``: one per vertex (POINT) or per face corner (CORNER)."""
    return len(mesh.loops) if domain == "CORNER" else len(mesh.vertices)


def color_roles(mesh) -> tuple:
    """Which colour attribute the user paints (active) and renders (default), "" for none."""
    return mesh.color_attributes.active_color_name, getattr(mesh.attributes, "default_color_name", "")


def set_color_roles(mesh, roles) -> None:
    active, default = roles
    mesh.color_attributes.active_color_name = active  # "" leaves none active, as before
    if hasattr(mesh.attributes, "default_color_name"):
        mesh.attributes.default_color_name = default


def read_meta(mesh) -> BakeMeta | None:
    """The checked metadata of ``mesh``'s bake, None if it has none; raises
    :class:`BakeMetaError` for metadata this version cannot read."""
    prop = mesh.get(META_KEY)
    if prop is None:
        return None
    data = prop.to_dict() if hasattr(prop, "to_dict") else dict(prop)
    return BakeMeta.from_dict(data, mesh.name)


def meta_problem(mesh) -> str | None:
    """Why ``mesh``'s bake cannot be used (unreadable metadata, missing attributes), or None."""
    try:
        meta = read_meta(mesh)
    except BakeMetaError as exc:
        return str(exc)
    if meta is None:
        return "not baked"
    missing = [n for n in meta.attributes if n not in mesh.attributes]
    if missing:
        return f"its baked attribute(s) {', '.join(missing)} are missing: bake again"
    return None


def write_transport(mesh, transport: np.ndarray, meta: BakeMeta) -> list:
    """Replace our attributes on ``mesh`` by ``transport`` (V, K) or (V, K, 3); returns names."""
    rgb = transport.ndim == 3
    K = transport.shape[1]
    names = packing.attribute_names(K, rgb)
    check_writable(mesh, names)
    if transport.shape[0] != domain_size(mesh, meta.domain):
        raise ValueError(f"transport has {transport.shape[0]} rows, mesh '{mesh.name}' has "
                         f"{domain_size(mesh, meta.domain)} in the {meta.domain.lower()} domain")
    if meta.attributes != names or meta.rgb != rgb or meta.K != K:
        raise ValueError(f"metadata of '{mesh.name}' does not describe the transport written")
    roles = color_roles(mesh)
    remove_ours(mesh)
    groups = packing.pack(transport)
    for name, group in zip(names, groups):
        attr = mesh.attributes.new(name, "FLOAT_COLOR", meta.domain)
        attr.data.foreach_set("color", np.ascontiguousarray(group, np.float32).ravel())
    set_color_roles(mesh, roles)  # adding colour attributes must not change what is painted or rendered
    mesh[META_KEY] = meta.to_dict()
    mesh.update()
    return names


def read_transport(obj):
    """Decode an object's baked attributes: ``(T, meta)`` with T (N, K) or (N, K, 3) float32
    and ``meta`` the bake's metadata as a dict (:class:`prt_addon.bake_meta.BakeMeta` fields).
    N is the vertex count when ``meta["domain"] == "POINT"``, and the face-corner count, in
    Blender's loop order, when it is ``"CORNER"`` (meshes with split normals).

    Raises ``KeyError`` if the mesh holds no PRT bake or its attributes are missing, and
    :class:`BakeMetaError` (a ``ValueError``) for metadata this version cannot read.
    """
    mesh = obj.data if hasattr(obj, "data") else obj
    meta = read_meta(mesh)
    if meta is None:
        raise KeyError(f"'{mesh.name}' has no PRT bake")
    V = domain_size(mesh, meta.domain)
    groups = np.empty((len(meta.attributes), V * 4), np.float32)
    for i, name in enumerate(meta.attributes):
        attr = mesh.attributes.get(name)
        if attr is None:
            raise KeyError(f"'{mesh.name}': baked attribute '{name}' is missing")
        attr.data.foreach_get("color", groups[i])
    return packing.unpack(groups.reshape(-1, V, 4), meta.K, meta.rgb), meta.to_dict()
