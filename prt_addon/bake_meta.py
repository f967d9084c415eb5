"""The bake metadata: one versioned schema, written with every bake and checked on every read.

Stored by the glue as the mesh ID property ``prt_bake`` (a plain dict, :meth:`BakeMeta.to_dict`)
and read back with :meth:`BakeMeta.from_dict`, which refuses a layout it cannot decode with a
message saying what to do (an old or foreign bake never becomes a wrong picture).

``domain``: ``"POINT"`` (one row per vertex), ``"CORNER"`` (one per face corner, for meshes
with split normals) or ``"TEXEL"`` (an image over ``uv_map``, ``resolution`` texels per side, in
layout :data:`prt_addon.texels.TEXEL_LAYOUT`; ``attributes`` is empty). ``depends`` records
what the bake depended on, for the stale-bake check: the receiver's world
matrix (16 floats, row-major) and geometry digest, and one digest of the occluders' state.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields

from . import packing, sh
from .texels import TEXEL_LAYOUT

VERSION = 5  # 2: domain, depends, per-object plan text; 3: texel bakes (uv_map, resolution); 4: sampler;
#             5: glossy bakes (matrix_attributes, roughness, specular)
READABLE_VERSIONS = (1, 2, 3, 4, 5)  # same attribute layout; v1 lacks the stale-bake record


@dataclass(frozen=True)
class Domain:
    """Where a bake's rows live, in words: ``rows`` names them ("vertices"), ``where`` says how
    the bake is stored (a template over the metadata's fields: "in {resolution}² texels")."""

    name: str
    rows: str
    where: str


DOMAINS = {d.name: d for d in (Domain("POINT", "vertices", "per vertex"),
                               Domain("CORNER", "corners", "per face corner"),
                               Domain("TEXEL", "texel points", "in {resolution}² texels (UV map '{uv_map}')"))}


class BakeMetaError(ValueError):
    """Stored metadata this version cannot read; the message says what to do."""


@dataclass
class BakeMeta:
    mode: str
    degree: int
    rgb: bool
    attributes: list
    samples: int = 0  # the ray budget per vertex (``rays`` counts the rays traced)
    sampler: str = "qmc"  # "adaptive" or "qmc" (uniform; every bake before v4)
    seed: int = 0
    bounces: int = 0
    bounce_energy: list = field(default_factory=list)
    tolerance: float = 0.0
    seconds: float = 0.0
    rays: int = 0
    occluders: list = field(default_factory=list)
    error_estimate: float = -1.0  # −1 = not measured
    plan: str = ""  # this object's lines of the plan
    baked_at: str = ""
    bake_id: str = ""
    domain: str = "POINT"
    rows: int = 0  # vertices (POINT) or face corners (CORNER) baked; 0: not recorded (v1)
    depends: dict = field(default_factory=dict)
    uv_map: str = ""  # TEXEL only
    resolution: int = 0  # TEXEL only: texels per side
    matrix_attributes: list = field(default_factory=list)  # GLOSSY: the transfer matrices' attributes
    # GLOSSY, one entry per material slot: the GGX roughness (the lobe; :mod:`.lobes` clamps it per
    # degree), the glossy part's RGB weight and the diffuse part's weight (1 − metallic; 0: Glossy BSDF)
    roughness: list = field(default_factory=list)
    specular: list = field(default_factory=list)
    diffuse_weight: list = field(default_factory=list)
    layout: str = packing.LAYOUT
    version: int = VERSION

    @property
    def K(self) -> int:
        return sh.sh_count(self.degree)

    def to_dict(self) -> dict:
        return asdict(self)

    def stored_where(self) -> str:
        """Where the bake is stored, in words: "per vertex", "in 256² texels (UV map 'UVMap')"."""
        return DOMAINS[self.domain].where.format(resolution=self.resolution, uv_map=self.uv_map)

    @classmethod
    def from_dict(cls, data: dict, owner: str = "") -> BakeMeta:
        where = f"'{owner}': " if owner else ""
        version = data.get("version")
        layout = TEXEL_LAYOUT if data.get("domain") == "TEXEL" else packing.LAYOUT
        if version not in READABLE_VERSIONS or data.get("layout") != layout:
            raise BakeMetaError(f"{where}the PRT bake was written by another version of PRT Bake (metadata "
                                f"v{version}, layout {data.get('layout')!r}; this one reads layout "
                                f"{layout!r}): clear it and bake again")
        known = {f.name for f in fields(cls)}
        values = {k: v for k, v in data.items() if k in known}
        try:
            meta = cls(**values)
        except TypeError as exc:
            raise BakeMetaError(f"{where}the PRT bake metadata is incomplete ({exc}): clear it and bake "
                                "again") from None
        if meta.domain == "TEXEL":
            meta.version = VERSION
            return meta
        if meta.domain not in ("POINT", "CORNER"):
            raise BakeMetaError(f"{where}the PRT bake is stored in an unknown domain {meta.domain!r}: clear it "
                                "and bake again")
        expected = packing.attribute_names(meta.K, meta.rgb)
        matrices = packing.matrix_attribute_names(meta.K) if meta.mode == "GLOSSY" else []
        if list(meta.attributes) != expected or list(meta.matrix_attributes) != matrices:
            raise BakeMetaError(f"{where}the PRT bake lists attributes {list(meta.attributes)} "
                                f"{list(meta.matrix_attributes)}, its layout needs {expected} {matrices}: "
                                "clear it and bake again")
        meta.version = VERSION
        return meta
