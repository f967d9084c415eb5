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

from dataclasses import asdict, dataclass, field

from . import layers, packing, sh
from .settings import BY_NAME, MAX_BAKE_DEGREE
from .texels import TEXEL_LAYOUT, stream_floats

VERSION = 7  # 2: domain, depends, per-object plan text; 3: texel bakes (uv_map, resolution); 4: sampler;
#             5: glossy bakes (matrix_attributes, roughness, specular); 6: glossy finishes (conductor_*,
#             dielectric_f0: Fresnel and multiscatter energy by view); 7: glossy bakes with bounced light
#             (``rgb``: the diffuse stream and the matrices per channel, :mod:`.glossy_bounce`) and compressed
#             ones (clusters, basis, compression_error: :mod:`.cpca`)
READABLE_VERSIONS = (1, 2, 3, 4, 5, 6, 7)  # same attribute layout; v1 lacks the stale-bake record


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
    # GLOSSY v6, per slot: the layers of :class:`.layers.Finish` (a v5 bake has none: its constant
    # weights are read as a Glossy BSDF of colour ``specular`` over ``diffuse_weight`` of diffuse)
    conductor_tint: list = field(default_factory=list)
    conductor_f0: list = field(default_factory=list)
    dielectric_f0: list = field(default_factory=list)
    # GLOSSY v7, compressed (:mod:`.cpca`): clusters (0: the matrices whole), basis matrices per cluster
    # and the stated error; the clusters' means and bases are the mesh property ``prt_glossy_clusters``
    clusters: int = 0
    basis: int = 0
    compression_error: float = -1.0
    layout: str = packing.LAYOUT
    version: int = VERSION

    @property
    def K(self) -> int:
        return sh.sh_count(self.degree)

    def to_dict(self) -> dict:
        return asdict(self)

    def cluster_table_size(self) -> int:
        """Floats of a compressed glossy bake's cluster table (means and bases: ``C (n+1) D``), 0 if whole."""
        D = packing.matrix_float_count(self.K, self.rgb)
        return self.clusters * (self.basis + 1) * D

    def texel_floats(self) -> int:
        """Floats per texel of a texel bake's atlas (:func:`.texels.stream_floats`)."""
        return stream_floats(self.K, self.rgb, self.basis + 1 if self.clusters else 0)

    def finishes(self) -> list:
        """The :class:`.layers.Finish` of each material slot of a glossy bake."""
        if len(self.conductor_tint) == len(self.roughness):
            return [layers.Finish(r, tuple(t), tuple(f), w, d) for r, t, f, w, d in zip(
                self.roughness, self.conductor_tint, self.conductor_f0, self.diffuse_weight, self.dielectric_f0)]
        return [layers.Finish(r, tuple(s), (1.0, 1.0, 1.0), w, 0.0)
                for r, s, w in zip(self.roughness, self.specular, self.diffuse_weight)]

    def stored_where(self) -> str:
        """Where the bake is stored, in words: "per vertex", "in 256² texels (UV map 'UVMap')"."""
        return DOMAINS[self.domain].where.format(resolution=self.resolution, uv_map=self.uv_map)

    @classmethod
    def from_dict(cls, data, owner: str = "") -> BakeMeta:
        """The checked metadata of a stored dict — its every field's type and range, then its
        layout — or :class:`BakeMetaError` with one message saying what to do. Stored data is
        untrusted input (a user may have edited or damaged it): nothing is computed from a field
        before it is checked (a degree of 100000 never builds 10¹⁰ attribute names)."""
        where = f"'{owner}': " if owner else ""
        if not isinstance(data, dict):
            raise BakeMetaError(f"{where}bake data damaged (its metadata is {type(data).__name__!r} data, not "
                                "a record): Clear PRT Bake and bake again")
        version = data.get("version")
        layout = TEXEL_LAYOUT if data.get("domain") == "TEXEL" else packing.LAYOUT
        if version not in READABLE_VERSIONS or data.get("layout") != layout:
            raise BakeMetaError(f"{where}the PRT bake was written by another version of PRT Bake (metadata "
                                f"v{version!r:.40}, layout {data.get('layout')!r:.40}; this one reads layout "
                                f"{layout!r}): clear it and bake again")
        values = {k: v for k, v in data.items() if k in FIELD_CHECKS}
        for name, value in values.items():
            problem = FIELD_CHECKS[name](value)
            if problem:
                raise BakeMetaError(f"{where}bake data damaged ({name} {problem}): Clear PRT Bake and bake again")
        try:
            meta = cls(**values)
        except TypeError as exc:
            raise BakeMetaError(f"{where}the PRT bake metadata is incomplete ({exc}): clear it and bake "
                                "again") from None
        meta._check_layout(where)
        meta.version = VERSION
        return meta

    def _check_finishes(self, where: str) -> None:
        slots = [len(self.roughness), len(self.specular), len(self.diffuse_weight)]
        finish = [len(self.conductor_tint), len(self.conductor_f0), len(self.dielectric_f0)]
        if self.mode == "GLOSSY" and (min(slots) < 1 or len(set(slots)) > 1 or finish not in ([0] * 3, slots)):
            raise BakeMetaError(f"{where}bake data damaged (glossy material lists of lengths {slots + finish}): "
                                "Clear PRT Bake and bake again")

    def _check_layout(self, where: str) -> None:
        if self.domain == "TEXEL":
            if not (TEXEL_RESOLUTION[0] <= self.resolution <= TEXEL_RESOLUTION[1]) or not self.uv_map \
                    or (self.mode == "GLOSSY") != (self.clusters > 0):
                raise BakeMetaError(f"{where}bake data damaged (a texel bake of resolution {self.resolution} on UV "
                                    f"map {self.uv_map!r:.40}, {self.clusters} glossy clusters): Clear PRT Bake and "
                                    "bake again")
            self._check_finishes(where)
            return
        self._check_finishes(where)
        if self.clusters and self.mode != "GLOSSY":
            raise BakeMetaError(f"{where}bake data damaged (a {self.mode.lower()} bake with {self.clusters} "
                                "glossy clusters): Clear PRT Bake and bake again")
        expected = packing.attribute_names(self.K, self.rgb)
        matrices = [] if self.mode != "GLOSSY" else packing.compressed_attribute_names(self.basis) \
            if self.clusters else packing.matrix_attribute_names(self.K, self.rgb)
        if list(self.attributes) != expected or list(self.matrix_attributes) != matrices:
            raise BakeMetaError(f"{where}the PRT bake lists attributes {list(self.attributes)[:8]} "
                                f"{list(self.matrix_attributes)[:8]}, its layout needs {expected[:8]} {matrices[:8]}: "
                                "clear it and bake again")


MODES = ("UNSHADOWED", "SHADOWED", "INTERREFLECTED", "GLOSSY")
MAX_DEGREE = MAX_BAKE_DEGREE  # no bake is made at a higher degree
TEXEL_RESOLUTION = (int(BY_NAME["resolution"].min), int(BY_NAME["resolution"].max))
MAX_ITEMS = 1 << 20  # a stored list longer than this is damage, not a bake


def _whole(lo, hi=None):
    def check(v):
        if isinstance(v, bool) or not isinstance(v, int):
            return f"is {type(v).__name__} {v!r:.40}, not a whole number"
        if v < lo or (hi is not None and v > hi):
            return f"is {v}, outside {lo}…{hi if hi is not None else '∞'}"
        return None
    return check


def _number(v):
    if isinstance(v, bool) or not isinstance(v, (int, float)) or v != v or v in (float("inf"), float("-inf")):
        return f"is {v!r:.40}, not a finite number"
    return None


def _text(v):
    return None if isinstance(v, str) else f"is {type(v).__name__}, not text"


def _one_of(options):
    return lambda v: None if v in options else f"is {v!r:.40}, not one of {', '.join(options)}"


def _list_of(item, length=None):
    def check(v):
        if not isinstance(v, (list, tuple)) or len(v) > MAX_ITEMS:
            return f"is {type(v).__name__}, not a list"
        if length is not None and len(v) != length:
            return f"has {len(v)} items, not {length}"
        bad = next((p for p in map(item, v) if p), None)
        return f"holds an item that {bad}" if bad else None
    return check


FIELD_CHECKS = {  # every stored field's type and range (the schema's one statement of them)
    "mode": _one_of(MODES), "degree": _whole(0, MAX_DEGREE), "rgb": lambda v: None if isinstance(v, bool) else
    f"is {v!r:.40}, not true or false", "attributes": _list_of(_text), "samples": _whole(0),
    "sampler": _text, "seed": _whole(-(1 << 63)), "bounces": _whole(0), "bounce_energy": _list_of(_number),
    "tolerance": _number, "seconds": _number, "rays": _whole(0), "occluders": _list_of(_text),
    "error_estimate": _number, "plan": _text, "baked_at": _text, "bake_id": _text,
    "domain": _one_of(tuple(DOMAINS)), "rows": _whole(0), "depends": lambda v: None if isinstance(v, dict) else
    f"is {type(v).__name__}, not a record", "uv_map": _text, "resolution": _whole(0),
    "matrix_attributes": _list_of(_text), "roughness": _list_of(_number), "specular": _list_of(_list_of(_number, 3)),
    "diffuse_weight": _list_of(_number), "conductor_tint": _list_of(_list_of(_number, 3)),
    "conductor_f0": _list_of(_list_of(_number, 3)), "dielectric_f0": _list_of(_number),
    "clusters": _whole(0, 1 << 16), "basis": _whole(0, 64), "compression_error": _number,
    "layout": _text, "version": _whole(0),
}
