"""Baked transport ↔ mesh attributes, with metadata, following :mod:`prt_addon.packing`.

Metadata lives in the mesh ID property ``prt_bake``: a :class:`prt_addon.bake_meta.BakeMeta`
as a dict (the one schema; :func:`read_meta` checks it).

Ownership does not depend on the metadata surviving (a join keeps only the active object's
ID properties): every bake also writes the internal point attribute ``.prt_owner`` (INT, the value
:data:`OWNER_MARK` on every vertex). Where it exists, every ``_prt_<n>`` colour attribute is
ours, and the vertices that do not carry the mark came from somewhere else (a join). Any other
attribute with one of our names is the user's and is never overwritten.
"""

from __future__ import annotations

import re

import numpy as np

from ...prt_addon import packing
from ...prt_addon.bake_meta import DOMAINS, BakeMeta, BakeMetaError
from .. import guard

META_KEY = "prt_bake"
OWNER = ".prt_owner"  # internal (dot) name: hidden in the UI, not exported, kept by join and save
OWNER_MARK = 0x50525442  # "PRTB"
# ours: transport, matrices, glossy display streams and the radiance of bakes beyond the render budget
_OUR_NAME = re.compile(re.escape(packing.PREFIX) + r"(?:[ml]?\d+|radiance)$")


class AttributeConflict(ValueError):
    pass


def is_baked(obj) -> bool:
    """Does ``obj`` hold a PRT bake (a mesh with our metadata)?"""
    return obj.type == "MESH" and META_KEY in obj.data


def has_ours(obj) -> bool:
    """Does ``obj`` hold anything PRT Bake wrote (a bake, or attributes left by a join)?"""
    return obj.type == "MESH" and (META_KEY in obj.data or OWNER in obj.data.attributes)


def owner_marks(mesh) -> np.ndarray | None:
    """Per vertex: does it carry our ownership mark? None if the mesh has no ``.prt_owner``."""
    attr = mesh.attributes.get(OWNER)
    if attr is None or attr.data_type != "INT" or attr.domain != "POINT":
        return None
    values = np.empty(len(attr.data), np.int32)
    attr.data.foreach_get("value", values)
    return values == OWNER_MARK


def _listed(meta) -> list:
    """The attribute names a stored metadata record lists — read as untrusted data: only names of
    our pattern, whatever else the (perhaps damaged) record holds."""
    if not hasattr(meta, "get"):
        return []
    names = []
    for key in ("attributes", "matrix_attributes"):
        value = meta.get(key, [])
        if hasattr(value, "__iter__") and not isinstance(value, str):
            names += [n for n in value if isinstance(n, str) and _OUR_NAME.match(n)]
    return names


def owned_names(mesh) -> list:
    """Every attribute of ours on ``mesh``: those the metadata lists (of our naming pattern: a
    damaged record never names the user's) and, where the ownership attribute exists, every
    ``_prt_<n>`` colour attribute and the ownership attribute itself — so Clear works from the
    ownership marks alone when the metadata is unreadable."""
    names = _listed(mesh.get(META_KEY))
    if owner_marks(mesh) is not None:
        names += [a.name for a in mesh.attributes if _OUR_NAME.match(a.name) and a.data_type == "FLOAT_COLOR"]
        names.append(OWNER)
    return list(dict.fromkeys(names))


def check_writable(mesh, names) -> None:
    """Raise if an attribute we would write exists and is not ours."""
    ours = set(owned_names(mesh))
    clash = [n for n in names if n in mesh.attributes and n not in ours]
    if clash:
        raise AttributeConflict(
            f"mesh '{mesh.name}' already has attribute(s) {', '.join(clash)} that PRT Bake did not "
            "write; rename them to bake (they are left untouched)")


def remove_ours(mesh) -> None:
    guard.keep(mesh)
    roles = color_roles(mesh)
    for name in owned_names(mesh):
        attr = mesh.attributes.get(name)
        if attr is not None:
            mesh.attributes.remove(attr)
    for key in (META_KEY, CLUSTERS_KEY):
        if key in mesh:
            del mesh[key]
    set_color_roles(mesh, tuple(r if r in mesh.color_attributes else "" for r in roles))


ELEMENTS = {"POINT": "vertices", "CORNER": "loops"}  # the mesh elements of an attribute domain, one row each


def domain_size(mesh, domain: str) -> int:
    """Rows of a bake stored in attribute ``domain``: one per vertex (POINT) or per face corner (CORNER)."""
    return len(getattr(mesh, ELEMENTS[domain]))


def color_roles(mesh) -> tuple:
    """Which colour attribute the user paints (active) and renders (default), "" for none."""
    return mesh.color_attributes.active_color_name, getattr(mesh.attributes, "default_color_name", "")


def set_color_roles(mesh, roles) -> None:
    active, default = roles
    mesh.color_attributes.active_color_name = active  # "" leaves none active, as before
    if hasattr(mesh.attributes, "default_color_name"):
        mesh.attributes.default_color_name = default


def read_meta(mesh, key: str = META_KEY) -> BakeMeta | None:
    """The checked metadata of ``mesh``'s bake (its vertex bake; ``key``: another ID property of
    the same schema, e.g. the texel bake's), None if it has none; raises :class:`BakeMetaError`
    for metadata this version cannot read."""
    prop = mesh.get(key)
    if prop is None:
        return None
    return BakeMeta.from_dict(prop.to_dict() if hasattr(prop, "to_dict") else prop, mesh.name)


def meta_problem(mesh) -> str | None:
    """Why ``mesh``'s bake cannot be used (unreadable metadata, a join, missing attributes), or None."""
    try:
        meta = read_meta(mesh)
    except BakeMetaError as exc:
        return str(exc)
    marks = owner_marks(mesh)
    if meta is None:
        return ("holds PRT attributes without a bake (joined into an object that was not baked): "
                "Clear PRT Bake removes them" if marks is not None else "not baked")
    separated = marks is not None and marks.all() and domain_size(mesh, meta.domain) < meta.rows
    if (meta.rows and domain_size(mesh, meta.domain) != meta.rows and not separated) or (
            marks is not None and not marks.all()):  # a separated part keeps its rows: each still carries its mark
        return ("its geometry was joined or edited after the bake (the bake covers "
                f"{meta.rows:,} {DOMAINS[meta.domain].rows}, the mesh has "
                f"{domain_size(mesh, meta.domain):,}): Clear PRT Bake and bake again")
    missing = [n for n in meta.attributes + meta.matrix_attributes if n not in mesh.attributes]
    if missing:
        return f"its baked attribute(s) {', '.join(missing)} are missing: bake again"
    baked = list(map(mesh.attributes.get, meta.attributes + meta.matrix_attributes))
    changed = [f"{a.name} ({a.data_type}, {a.domain.lower()})" for a in baked
               if a.data_type != "FLOAT_COLOR" or a.domain != meta.domain]
    moved = {a.domain for a in baked}
    if changed and len(moved) == 1 and all(a.data_type == "FLOAT_COLOR" for a in baked) and moved <= set(DOMAINS):
        where = DOMAINS[moved.pop()].where  # every one moved to one other domain: what a join does
        return (f"its baked attributes were made {where} after the bake — a join with an object baked {where} "
                "does that, and a separate keeps it: Clear PRT Bake and bake again")
    if changed:
        return (f"bake data damaged: its attribute(s) {', '.join(changed)} were changed (they must be FLOAT_COLOR "
                f"in the {meta.domain.lower()} domain): Clear PRT Bake and bake again")
    return cluster_problem(mesh, meta)


CLUSTERS_KEY = "prt_glossy_clusters"  # a compressed glossy bake's cluster table (means and bases, float32)


def cluster_problem(mesh, meta, key: str = CLUSTERS_KEY) -> str | None:
    """Why a compressed glossy bake's cluster table (the mesh property ``key``: a vertex bake's, or
    a texel bake's) cannot be read, or None (a whole bake needs none)."""
    if not meta.clusters:
        return None
    table = mesh.get(key)
    if not hasattr(table, "__len__") or isinstance(table, str) or len(table) != meta.cluster_table_size():
        return ("bake data damaged: its glossy cluster table is missing or of the wrong size: Clear PRT Bake "
                "and bake again")
    return None


def read_clusters(mesh, meta, key: str = CLUSTERS_KEY) -> np.ndarray:
    """A compressed glossy bake's cluster table (C (n+1) D,) float32 (KeyError where it is missing)."""
    if cluster_problem(mesh, meta, key):
        raise KeyError(f"'{mesh.name}': its glossy cluster table is missing or damaged")
    table = mesh[key]
    return np.asarray(table.to_list() if hasattr(table, "to_list") else table, np.float32)


def _write_stream(mesh, names, stream: np.ndarray, domain: str) -> None:
    for name, group in zip(names, packing.pack(stream)):
        attr = mesh.attributes.new(name, "FLOAT_COLOR", domain)
        attr.data.foreach_set("color", np.ascontiguousarray(group, np.float32).ravel())


def write_transport(mesh, transport: np.ndarray, meta: BakeMeta, matrices: np.ndarray | None = None,
                    table: np.ndarray | None = None) -> list:
    """Replace our attributes on ``mesh`` by ``transport`` (V, K) or (V, K, 3) and, for a glossy
    bake, its packed transfer ``matrices`` (V, K(K+1)/2; with bounced light, RGB: (V, 3K²); compressed:
    each row's cluster and weights, with the clusters' ``table`` kept as :data:`CLUSTERS_KEY`);
    returns the names written."""
    rgb = transport.ndim == 3
    K = transport.shape[1]
    names = packing.attribute_names(K, rgb)
    matrix_names = [] if matrices is None else packing.compressed_attribute_names(meta.basis) if meta.clusters \
        else packing.matrix_attribute_names(K, rgb)
    check_writable(mesh, names + matrix_names)
    if transport.shape[0] != domain_size(mesh, meta.domain):
        raise ValueError(f"transport has {transport.shape[0]} rows, mesh '{mesh.name}' has "
                         f"{domain_size(mesh, meta.domain)} in the {meta.domain.lower()} domain")
    table_size = 0 if table is None else np.asarray(table).size
    if meta.attributes != names or meta.rgb != rgb or meta.K != K or list(meta.matrix_attributes) != matrix_names \
            or table_size != meta.cluster_table_size():
        raise ValueError(f"metadata of '{mesh.name}' does not describe the transport written")
    guard.keep(mesh)
    roles = color_roles(mesh)
    remove_ours(mesh)
    _write_stream(mesh, names, transport, meta.domain)
    if matrices is not None:
        _write_stream(mesh, matrix_names, matrices, meta.domain)
    if table is not None:
        mesh[CLUSTERS_KEY] = np.asarray(table, np.float32)
    owner = mesh.attributes.new(OWNER, "INT", "POINT")
    owner.data.foreach_set("value", np.full(len(mesh.vertices), OWNER_MARK, np.int32))
    set_color_roles(mesh, roles)  # adding colour attributes must not change what is painted or rendered
    mesh[META_KEY] = meta.to_dict()
    mesh.update()
    return names + matrix_names


def read_stream(mesh, names, rows: int) -> np.ndarray:
    """The float groups (G, rows, 4) of the packing stream in attributes ``names`` (KeyError if one is missing)."""
    groups = np.empty((len(names), rows * 4), np.float32)
    for i, name in enumerate(names):
        attr = mesh.attributes.get(name)
        if attr is None:
            raise KeyError(f"'{mesh.name}': baked attribute '{name}' is missing")
        attr.data.foreach_get("color", groups[i])
    return groups.reshape(-1, rows, 4)


def renew_copied_bake_ids(meshes) -> int:
    """Give every copy of a baked mesh (Duplicate, copy-paste, append twice) its own bake id; the
    first mesh (by name) keeps the id; a running change's copies are not copies of a bake. Returns
    how many ids changed."""
    import uuid

    seen, changed = set(), 0
    originals = (m for m in meshes if META_KEY in m and m.library is None and not guard.is_kept_copy(m))
    for mesh in sorted(originals, key=lambda m: m.name):
        if not hasattr(mesh[META_KEY], "get"):
            continue  # damaged metadata: shown as such, never stops the others
        bake_id = mesh[META_KEY].get("bake_id", "")
        if bake_id in seen:
            mesh[META_KEY]["bake_id"] = uuid.uuid4().hex
            changed += 1
        seen.add(bake_id)
    return changed
