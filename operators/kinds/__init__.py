"""The kinds of bake, and the one place that tells them apart.

A bake has a **storage** — where its rows live: per vertex (``POINT``), per face corner
(``CORNER``, meshes with hard edges) or per texel of an image over a UV map (``TEXEL``) — and a
**transfer** — what each row holds: the diffuse transport vector (unshadowed, shadowed,
interreflected) or the glossy transfer matrix (``GLOSSY``). The kind is chosen once: from the
settings and the receiver when a bake is gathered (:func:`for_receiver`), from the metadata when
one is read (:func:`of_meta`, :func:`shown`). The glue then asks the kind's :class:`.storage.Storage`
and :class:`.transfer.Transfer` for whatever differs — how it is written and read back, validated,
described, drawn in the viewport, wired into render materials, updated on a light change — and
never asks which kind it has. Adding a kind is adding one implementation here.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..store import texel_images
from .storage import CORNERS, TEXELS, VERTICES, Storage
from .transfer import DIFFUSE, GLOSSY, Transfer

STORAGES = {s.domain: s for s in (VERTICES, CORNERS, TEXELS)}
TRANSFERS = (DIFFUSE, GLOSSY)


@dataclass(frozen=True)
class Kind:
    storage: Storage
    transfer: Transfer


def storage(domain: str) -> Storage:
    """The storage of a metadata ``domain`` (``KeyError`` for one this version does not know)."""
    return STORAGES[domain]


def transfer(mode: str) -> Transfer:
    """The transfer of a bake mode: the glossy matrix for ``GLOSSY``, else the diffuse vector."""
    return next((t for t in TRANSFERS if mode in t.modes), DIFFUSE)


def of_meta(meta) -> Kind:
    return Kind(storage(meta.domain), transfer(meta.mode))


def for_receiver(mode: str, split, target) -> Kind:
    """The kind a receiver is baked as: per texel with a texel ``target``, per face corner with
    ``split`` shading nodes (hard edges), else per vertex."""
    where = TEXELS if target is not None else CORNERS if split is not None else VERTICES
    return Kind(where, transfer(mode))


def shown(obj):
    """``(kind, meta)`` of the bake ``obj`` shows — its texel bake where that is the newer of the
    two a mesh may hold — or ``(None, None)``; raises ``BakeMetaError`` for unreadable metadata."""
    if obj is None or obj.type != "MESH":
        return None, None
    texel = TEXELS.read_meta(obj.data) if TEXELS.holds(obj.data) else None
    vertex = VERTICES.read_meta(obj.data)
    meta = texel if texel_images.texel_shown(texel, vertex) else vertex
    return (None, None) if meta is None else (of_meta(meta), meta)


def shown_meta(obj):
    """The metadata of the bake ``obj`` shows, or None."""
    return shown(obj)[1]


def fixed_texel_receivers(cfg, meshes, notes: list):
    """The names of ``meshes`` stored per texel as the settings fix it, or None when Store In is
    Auto (the job chooses per receiver); the transfer refuses a storage it cannot have."""
    chosen = transfer(cfg.mode).storage_choice(cfg.target, notes)
    return None if chosen is None else {o.name for o in meshes} if chosen is TEXELS else set()


def read_transport(obj, part: str = "auto"):
    """Decode an object's baked attributes: ``(T, meta)`` with T (N, K) or (N, K, 3) float32
    and ``meta`` the bake's metadata as a dict (:class:`prt_addon.bake_meta.BakeMeta` fields).
    N is the vertex count when ``meta["domain"] == "POINT"``, and the face-corner count, in
    Blender's loop order, when it is ``"CORNER"`` (meshes with split normals).

    A GLOSSY bake gives its transfer matrices M (N, K, K) float32 (rows: transferred-radiance
    coefficients, columns: light coefficients, world frame: :mod:`prt_addon.glossy`) — with bounced
    light per channel, (N, K, K, 3) (:mod:`prt_addon.glossy_bounce`); ``part="diffuse"`` gives its
    diffuse transport instead: shadowed (N, K), or with bounced light incident (N, K, 3).

    Raises ``KeyError`` if the mesh holds no PRT bake or its attributes are missing, and
    :class:`BakeMetaError` (a ``ValueError``) for metadata this version cannot read.
    """
    mesh = obj.data if hasattr(obj, "data") else obj
    meta = VERTICES.read_meta(mesh)
    if meta is None:
        raise KeyError(f"'{mesh.name}' has no PRT bake")
    problem = VERTICES.problem(mesh)
    if problem and "missing" not in problem:
        raise KeyError(f"'{mesh.name}': {problem}")
    return transfer(meta.mode).read_rows(mesh, meta, part), meta.to_dict()


def after_bake(mode: str, scenes) -> None:
    """What a finished bake of ``mode`` tells the file (a glossy bake: light changes write streams)."""
    transfer(mode).after_bake(scenes)


def on_light_change(scene, light) -> int:
    """Every transfer's part of a light change (what the node groups cannot compute); returns the
    objects updated."""
    return sum(t.on_light_change(scene, light) for t in TRANSFERS)
