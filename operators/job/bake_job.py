"""One bake from settings to a result, shared by ``prt.bake``, ``prt.predict`` and the batch script.

Flow: :func:`.gather.check_and_gather` checks every receiver before anything changes (nothing
written on refusal), applies the one-click fixes the settings ask for (:mod:`.fixes`) and reads
the evaluated scene into a :class:`BakeJob` of arrays → :func:`plan_job` → :func:`job_steps`
(the core generator; no bpy access while it runs) → :func:`.commit.commit`, only after a
finished bake. Failure or cancel writes nothing (the operators run it all in one
:mod:`..guard` change).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ...prt_addon import estimate, packing, planning, ray_budgets, sh, transport
from ...prt_addon.bake_input import BakeInput
from ...prt_addon.settings import BakeSettings
from .. import kinds
from ..scene import texel_points
from ..store import freshness
from ..store.vertex_attributes import check_writable

WHITE_SKY_L00 = 2.0 * math.sqrt(math.pi)  # ∫ Y00 over the sphere: a unit sky's first coefficient
BLACK = 1e-3  # mean shading under a white sky below which a bake is reported as black


@dataclass
class BakeJob:
    """Everything a bake needs, gathered up front as arrays (no bpy access while baking)."""

    receivers: list
    offsets: list  # first global vertex index of each receiver
    verts: np.ndarray
    tris: np.ndarray
    normals: np.ndarray
    albedo: np.ndarray
    parts: list  # planning.Receiver per receiver
    sources: list  # scene.occluders.OccluderSource per shadow-casting source
    depends: list  # freshness record per receiver
    notes: list = field(default_factory=list)
    nodes: list = field(default_factory=list)  # scene_data.ShadingNodes per receiver (None: per vertex)
    stored: list = field(default_factory=list)  # rows written per receiver (the parts after them only bounce)
    targets: list = field(default_factory=list)  # texel_points.TexelTarget per receiver (None: per vertex)
    gloss: list = field(default_factory=list)  # gloss_materials.Gloss per receiver (GLOSSY bakes)
    kinds: list = field(default_factory=list)  # operators.kinds.Kind per receiver: its storage and transfer
    compression: tuple = (0, 0)  # glossy (clusters, basis matrices): 0 clusters keeps the matrices whole
    scale: np.ndarray | None = None  # (rows,) feature size where given (texel points), else 0
    usable: dict = field(default_factory=dict)  # receiver index → its texel points not inside geometry
    plan: planning.Plan | None = None
    workers: int | None = None  # ray-tracing threads (the preferences'; None: one per core)
    _inputs: dict = field(default_factory=dict)

    def inputs(self) -> BakeInput:
        """The derived inputs (normals, offsets, the ray scene) with the current occluders, built
        once: the plan, its pilot, the prediction, the bake and the estimate all share them."""
        key = tuple(s.name for s in self.kept_sources)
        if key not in self._inputs:
            base = next(iter(self._inputs.values()), None)
            self._inputs[key] = (BakeInput.build(self.verts, self.tris, self.normals, self.occluders, self.workers,
                                                 self.scale, self.row_parts())
                                 if base is None else base.with_occluders(self.occluders))
        return self._inputs[key]

    def row_parts(self) -> np.ndarray:
        """The part (receiver or bounce surface) of every row: other parts' surfaces are contacts."""
        sizes = np.diff(np.r_[self.offsets, self.verts.shape[0]]).astype(np.int64)
        return np.repeat(np.arange(len(self.offsets)), sizes)

    @property
    def occluder_parts(self) -> list:
        return [planning.Occluder(s.name, np.concatenate(s.triangles)) for s in self.sources]

    @property
    def kept_sources(self) -> list:
        if self.plan is None:
            return self.sources
        return [s for s in self.sources if s.name in self.plan.occluders]

    @property
    def occluders(self) -> np.ndarray:
        tris = [t for s in self.kept_sources for t in s.triangles if len(t)]
        return np.concatenate(tris) if tris else np.zeros((0, 3, 3))

    @property
    def traced(self):
        """The rows to trace: the plan's (None: all) — of a texel receiver, only its points (and
        its vertices too when interreflected: they carry the bounce solution the points gather)."""
        planned = None if self.plan is None else self.plan.traced
        if not any(self.targets) or len(self.albedo):
            return planned
        skip = [np.arange(start, start + t.first) for start, t in zip(self.offsets, self.targets) if t is not None]
        rows = np.arange(self.verts.shape[0]) if planned is None else np.asarray(planned, np.int64)
        return np.setdiff1d(rows, np.concatenate(skip))

    def rows_text(self) -> str:
        """What the bake's rows are, for reports: "8,583 vertices", "4 vertices and 65,536 texel points"."""
        points = sum(t.points.P for t in self.targets if t is not None)
        text = f"{self.verts.shape[0] - points:,} vertices"
        return text + (f" and {points:,} texel points" if points else "")

    def bounce_rows(self) -> np.ndarray:
        """The rows that only pass light on (never stored): every row of a bounce surface, and a
        receiver's refined bounce nodes after its stored rows."""
        sizes = np.diff(np.r_[self.offsets, self.verts.shape[0]]).astype(np.int64)
        own = list(self.stored) + [0] * (len(self.offsets) - len(self.stored))
        rows = [np.arange(first + kept, first + size) for first, kept, size in zip(self.offsets, own, sizes)]
        return np.concatenate(rows).astype(np.int64) if rows else np.zeros(0, np.int64)

    def bounce_albedo(self, mode: str):
        """The albedo of every row when the bake bounces light (the transfer decides: interreflected,
        or glossy with Reflect Bounced Light where the plan finds light to bounce), else None."""
        return kinds.transfer(mode).bounce_albedo(mode, self.albedo, self.plan) if len(self.albedo) else None

    def stored_rows(self) -> np.ndarray:
        """The rows written to the receivers: not the bounce-only ones, nor a texel receiver's
        vertices (they carry the bounce solution its points gather; its points are what is stored)."""
        texel_vertices = [np.arange(start, start + t.first) for start, t in zip(self.offsets, self.targets)
                          if t is not None]
        return np.setdiff1d(np.arange(self.verts.shape[0]), np.concatenate([self.bounce_rows(), *texel_vertices]))

    def ray_budget(self, samples: int) -> np.ndarray:
        """Rays per row (:mod:`prt_addon.ray_budgets`): ``samples``, a bounce-only row's own budget,
        a texel point's share of its texel's."""
        budget = np.full(self.verts.shape[0], samples, np.int64)
        budget[self.bounce_rows()] = ray_budgets.bounce_samples(samples)
        for i, target in enumerate(self.targets):
            if target is not None:
                points = target.points
                coverage = np.bincount(points.texel, points.weight, minlength=points.H * points.W)
                share = points.weight / np.maximum(coverage[points.texel], 1e-12)
                budget[self.texel_rows(i)] = ray_budgets.point_samples(samples, share)
        return budget

    def noise_rows(self, samples: int) -> tuple:
        """``(candidates, traced, shown)``: the traced rows the noise estimate draws from — the
        stored rows at the full budget (a bounce-only row is never shown; a texel point of part of
        its texel is noisier alone, not in its texel; a texel receiver's vertices only carry its
        bounce solution) —, how many stored rows are traced at all (their noise is the texel's: the
        same) and how many valid rows are stored."""
        shown = np.zeros(self.verts.shape[0], bool)
        shown[self.stored_rows()] = True
        shown &= self.inputs().valid
        rows = np.flatnonzero(shown) if self.traced is None else np.asarray(self.traced, np.int64)
        rows = rows[shown[rows]]
        full = self.ray_budget(samples)[rows] == samples
        return rows[full], int(rows.size), int(shown.sum())

    def texel_rows(self, i: int) -> np.ndarray:
        """The global rows of receiver ``i``'s texel points."""
        rows = self.targets[i].rows
        return np.arange(self.offsets[i] + rows.start, self.offsets[i] + rows.stop)


def core_params(cfg: BakeSettings, workers=None) -> dict:
    """The arguments of :func:`prt_addon.transport.bake_steps` for these settings."""
    return dict(mode=cfg.mode, degree=cfg.degree, samples=cfg.samples, seed=cfg.seed, bounces=cfg.bounces,
                tolerance=cfg.tolerance, spatial_reuse=cfg.spatial_reuse, workers=workers)


def plan_job(job: BakeJob, cfg: BakeSettings, params: dict, light=None) -> dict:
    """Decide what to compute (:mod:`prt_addon.planning`); returns the updated core parameters."""
    inputs = job.inputs()  # every occluder: the plan has not dropped any yet

    def pilot(degree, traced):
        return estimate.predict(mode="SHADOWED", degree=degree, samples=params["samples"], traced=traced,
                                inputs=inputs)

    job.plan = planning.make_plan(job.parts, job.occluder_parts, mode=params["mode"], degree=params["degree"],
                                  samples=params["samples"], target_error=cfg.target_error, light=light,
                                  auto_degree=cfg.auto_degree, auto_samples=cfg.auto_samples, pilot=pilot,
                                  tolerance=params["tolerance"], inputs=inputs, bounces=params["bounces"])
    # the bounce tolerance is the one the plan states (target/4 unless the caller's is smaller)
    updated = dict(params, degree=job.plan.degree, samples=job.plan.samples, tolerance=job.plan.tolerance)
    for obj, target in zip(job.receivers, job.targets):
        if target is None:
            check_writable(obj.data, packing.attribute_names(sh.sh_count(updated["degree"]),
                                                             job.bounce_albedo(params["mode"]) is not None))
        else:
            texel_points.check_target(obj, cfg, updated["degree"], kinds.transfer(cfg.mode).texel_extra_floats(cfg))
    return updated


def job_steps(job: BakeJob, params: dict):
    """The core bake, then (texel targets, with rays) the probes that find points inside geometry."""
    rows = np.arange(job.verts.shape[0]) if job.traced is None else job.traced
    result = yield from ray_budgets.bake_steps(job.inputs(), rows, job.ray_budget(params["samples"]),
                                               albedo=job.bounce_albedo(params["mode"]),
                                               glossy_rows=job.stored_rows(), **params)
    if params["mode"] != "UNSHADOWED" and any(job.targets):
        yield 0.99, "texels"
        probe_texels(job, params["seed"])
    return result


def probe_texels(job: BakeJob, seed: int) -> None:
    """Mark each texel receiver's points that sit inside geometry (see :func:`texel_points.usable_points`)."""
    inputs = job.inputs()
    try:
        for i, target in enumerate(job.targets):
            if target is not None and i not in job.usable:
                job.usable[i] = texel_points.usable_points(inputs, job.texel_rows(i), seed)
    finally:
        inputs.close()


def predict_job(job: BakeJob, params: dict, light=None) -> estimate.Prediction:
    albedo = job.bounce_albedo(params["mode"])
    rows = np.arange(job.verts.shape[0]) if job.traced is None else np.asarray(job.traced, np.int64)
    budget = job.ray_budget(params["samples"])[rows]
    share = float(budget.mean() / params["samples"]) if rows.size else 1.0
    return estimate.predict(mode=params["mode"], degree=params["degree"], samples=params["samples"], light=light,
                            albedo=albedo, bounces=params["bounces"], tolerance=params["tolerance"],
                            traced=job.traced, inputs=job.inputs(), budget_share=share)


def measure_error(job: BakeJob, result: transport.BakeResult, light=None) -> float:
    candidates, traced, shown = job.noise_rows(result.samples)
    return estimate.estimate_error(result, light=light, traced=candidates, inputs=job.inputs(),
                                   pilot=result.noise_pilot, shown=shown, traced_count=traced)


def black_receivers(job: BakeJob, result: transport.BakeResult) -> list:
    """Receivers whose shading under a white sky is ≈ 0 although they have faces."""
    white = result.transport[:, 0] * WHITE_SKY_L00
    if white.ndim == 2:
        white = white.mean(axis=1)
    black = []
    for obj, start, part, count in zip(job.receivers, job.offsets, job.parts, job.stored):
        rows = slice(start, start + count)
        if part.tris.size and result.mode != "UNSHADOWED" and float(np.mean(white[rows])) < BLACK:
            black.append(obj.name)
    return black


def result_warnings(job: BakeJob, result: transport.BakeResult) -> list:
    warnings = list(result.warnings)
    for name in black_receivers(job, result):
        warnings.append(f"'{name}' baked black under a white sky (every ray blocked): its normals may point "
                        "inward (Mesh › Normals › Recalculate Outside) or another object encloses it; "
                        "its noise estimate means nothing")
    return warnings


def changed_during_bake(job: BakeJob, depsgraph) -> str | None:
    """Why the receivers no longer match what was baked (deleted, edited, swapped meshes while a
    modal bake ran), or None: checked before anything is written."""
    for obj, depends, count, split, kind in zip(job.receivers, job.depends, job.stored, job.nodes, job.kinds):
        try:
            name, mesh = obj.name, obj.data
        except ReferenceError:
            return "a baked object was deleted during the bake; nothing was written — bake again"
        if (not kind.storage.unchanged(mesh, count, split)
                or freshness.geometry_digest(obj.evaluated_get(depsgraph)) != depends["geometry"]):
            return f"'{name}' changed during the bake; nothing was written — bake again"
    return None


def summary(job: BakeJob, result: transport.BakeResult, error: float | None = None) -> str:
    text = (f"PRT {result.mode.lower()} bake of {len(job.receivers)} object(s), "
            f"{job.rows_text()}, degree {result.degree}: {result.rays:,} rays in "
            f"{result.seconds:.2f} s")
    if result.mode == "INTERREFLECTED" or result.rgb_matrices:
        text += f", {result.bounces} bounce(s)"
    if error is not None and result.mode != "UNSHADOWED":
        text += f", noise ≈ {100 * error:.2g}% of the brightness"
    if result.reuse is not None:
        text += f"; {result.reuse.describe()}"
    return text
