"""One bake from settings to written attributes, shared by ``prt.bake``, ``prt.predict`` and the batch script.

Flow: :func:`check_and_gather` checks every receiver before anything changes (nothing written
on refusal), applies the one-click fixes the settings ask for (single-user meshes, applied
topology modifiers) and reads the evaluated scene into arrays → :func:`plan_job` →
:func:`job_steps` (the core generator; no bpy access while it runs) → :func:`commit`, only
after a finished bake. Failure or cancel writes nothing.
"""

from __future__ import annotations

import itertools
import math
import time
import uuid
from dataclasses import dataclass, field

import numpy as np

from ...prt_addon import estimate, packing, planning, sh, target_choice, transport
from ...prt_addon.bake_input import BakeInput
from ...prt_addon.bake_meta import BakeMeta
from ...prt_addon.settings import BakeSettings
from .. import kinds
from ..reporting import PlanNote
from ..scene import albedo as albedo_mod
from ..scene import bounce_surfaces, texel_points
from ..scene.geometry import (
    SceneDataError,
    apply_topology_modifiers,
    check_receiver,
    check_topology,
    evaluated_mesh,
    make_single_user,
    mesh_users,
    occluder_sources,
    shading_nodes,
    shared_mesh_message,
    subdivision_notes,
)
from ..store import freshness
from ..store.vertex_attributes import check_writable

WHITE_SKY_L00 = 2.0 * math.sqrt(math.pi)  # ∫ Y00 over the sphere: a unit sky's first coefficient
BLACK = 1e-3  # mean shading under a white sky below which a bake is reported as black
FULL_RECORD = 64  # stale-bake record: every shadow-casting object up to this many, else the plan's neighbours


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
    sources: list  # scene_data.OccluderSource per shadow-casting source
    depends: list  # freshness record per receiver
    notes: list = field(default_factory=list)
    nodes: list = field(default_factory=list)  # scene_data.ShadingNodes per receiver (None: per vertex)
    stored: list = field(default_factory=list)  # rows written per receiver (the parts after them only bounce)
    targets: list = field(default_factory=list)  # texel_points.TexelTarget per receiver (None: per vertex)
    gloss: list = field(default_factory=list)  # gloss_materials.Gloss per receiver (GLOSSY bakes)
    kinds: list = field(default_factory=list)  # operators.kinds.Kind per receiver: its storage and transfer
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
                                                 self.scale)
                                 if base is None else base.with_occluders(self.occluders))
        return self._inputs[key]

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

    def texel_rows(self, i: int) -> np.ndarray:
        """The global rows of receiver ``i``'s texel points."""
        rows = self.targets[i].rows
        return np.arange(self.offsets[i] + rows.start, self.offsets[i] + rows.stop)


def core_params(cfg: BakeSettings, workers=None) -> dict:
    """The arguments of :func:`prt_addon.transport.bake_steps` for these settings."""
    return dict(mode=cfg.mode, degree=cfg.degree, samples=cfg.samples, seed=cfg.seed, bounces=cfg.bounces,
                tolerance=cfg.tolerance, workers=workers)


def _receivers(objects, notes) -> list:
    receivers = list(dict.fromkeys(objects))  # the same object named twice is one receiver
    if not receivers:
        raise SceneDataError("nothing selected: select the mesh objects to bake")
    meshes = [o for o in receivers if o.type == "MESH"]
    for o in receivers:
        if o.type != "MESH":
            notes.append(f"skipped '{o.name}' ({o.type.lower()}): only meshes hold baked attributes")
    if not meshes:
        raise SceneDataError("no mesh among the selected objects: " + "; ".join(notes))
    return meshes


def check_receivers(context, meshes, cfg: BakeSettings, texel_names=None) -> list:
    """Refuse what cannot be baked as it is (nothing changed); returns the fixes to apply.
    ``texel_names``: the receivers stored per texel (default: all when Store In is Texels)."""
    import bpy

    users = mesh_users(bpy.data.objects)
    depsgraph = context.evaluated_depsgraph_get()
    fixes = []
    names = packing.attribute_names(sh.sh_count(cfg.degree), cfg.mode == "INTERREFLECTED")
    if texel_names is None:
        texel_names = kinds.fixed_texel_receivers(cfg, meshes, []) or set()
    for o in meshes:
        check_receiver(o)
        shared = shared_mesh_message(o, users, meshes)
        if shared and not cfg.single_user:
            raise SceneDataError(f"'{o.name}': {shared}")
        if shared:
            fixes.append((make_single_user, o))
        if o.name in texel_names:  # the image follows the evaluated mesh: modifiers stay, attributes untouched
            texel_points.check_target(o, cfg, cfg.degree)
            continue
        evaluated = len(o.evaluated_get(depsgraph).data.vertices)
        if evaluated != len(o.data.vertices):
            if not cfg.apply_modifiers:
                check_topology(o, evaluated)
            fixes.append((_applier(depsgraph), o))
        check_writable(o.data, names)
    return fixes


def _applier(depsgraph):
    def apply_modifiers(obj):
        apply_topology_modifiers(obj, depsgraph)
    return apply_modifiers


def check_and_gather(context, objects, cfg: BakeSettings, *, dry_run: bool = False) -> BakeJob:
    """Validate the receivers, apply the fixes the settings ask for (not in a ``dry_run``,
    which changes nothing and reads what would be baked), read the evaluated scene."""
    notes: list = []
    meshes = _receivers(objects, notes)
    texel_names = _texel_receivers(context, meshes, cfg, notes)
    for fix, obj in check_receivers(context, meshes, cfg, texel_names):
        if not dry_run:
            fix(obj)
        done = "made single-user" if fix is make_single_user else "modifiers applied"
        notes.append(f"'{obj.name}': {'would be ' if dry_run else ''}{done}")
    depsgraph = context.evaluated_depsgraph_get()
    interreflected = cfg.mode == "INTERREFLECTED"
    parts, albedos, nodes, targets = [], [], [], []
    for o in meshes:
        notes += subdivision_notes(o, texels=o.name in texel_names)
        if o.name in texel_names:
            part, target, rho = _texel_receiver(o, depsgraph, cfg, notes)
            parts.append(part)
            nodes.append(None)
            targets.append(target)
            if interreflected:
                albedos.append(rho)
            continue
        targets.append(None)
        sources = albedo_mod.sources_for(o) if interreflected else []
        arrays = evaluated_mesh(o, depsgraph, with_uv=any(s.kind == "image" for s in sources),
                                colors=albedo_mod.needed_attributes(sources))
        if not (dry_run and cfg.apply_modifiers):
            check_topology(o, arrays.verts.shape[0])
        split = shading_nodes(arrays)  # hard edges: one bake node per (vertex, corner normal)
        if split is not None and split.loop_node.size != len(o.data.loops) and not dry_run:
            raise SceneDataError(f"'{o.name}': its modifiers change the face corners ({len(o.data.loops)} → "
                                 f"{split.loop_node.size}), where its hard edges are stored; apply or disable "
                                 "them (e.g. Triangulate) to bake it")
        nodes.append(split)
        arrays = split.node_arrays(arrays) if split is not None else arrays
        parts.append(arrays)
        if interreflected:
            albedos.append(albedo_mod.vertex_albedo(o, arrays, sources, notes))
    occ = occluder_sources(context, depsgraph, meshes, cfg.occluders) if cfg.mode != "UNSHADOWED" else []
    depends = _depends(meshes, occ, depsgraph)
    names = [o.name for o in meshes]
    stored = [p.verts.shape[0] for p in parts]
    if interreflected:  # every visible surface reflects: the others join as bounce-only nodes
        surfaces, occ = bounce_surfaces.gather(context, depsgraph, parts, occ, cfg.tolerance, notes)
        for name, arrays, rho in surfaces:
            names.append(name)
            parts.append(arrays)
            albedos.append(rho)
        parts, albedos = bounce_surfaces.refine_parts(parts, albedos, stored, names, notes)
    offsets = list(np.cumsum([0] + [p.verts.shape[0] for p in parts])[:-1])
    receivers = [planning.Receiver(n, p.verts, p.tris, p.normals, albedos[i] if albedos else None)
                 for i, (n, p) in enumerate(zip(names, parts))]
    scale = None  # texel points: a texel's side; vertices: their edges (0 here); bounce parts have none
    if any(targets):
        scale = np.concatenate([np.zeros(p.verts.shape[0]) if t is None else np.r_[np.zeros(t.first), t.scale]
                                for p, t in itertools.zip_longest(parts, targets)])
    return BakeJob(meshes, offsets, np.concatenate([p.verts for p in parts]),
                   np.concatenate([p.tris + off for p, off in zip(parts, offsets)]),
                   np.concatenate([p.normals for p in parts]),
                   np.concatenate(albedos) if albedos else np.zeros((0, 3)), receivers, occ,
                   depends, notes, nodes=nodes, stored=stored, targets=targets, scale=scale,
                   gloss=kinds.transfer(cfg.mode).material_lobes(meshes, cfg, notes),
                   kinds=[kinds.for_receiver(cfg.mode, n, t) for n, t in zip(nodes, targets)])


def _texel_receivers(context, meshes, cfg: BakeSettings, notes: list) -> set:
    """The names of the receivers stored per texel: all, none, or (Store In: Auto) those whose
    faces are too large for the shadow detail the other objects cast on them
    (:mod:`prt_addon.target_choice`; each choice is said in the plan)."""
    fixed = kinds.fixed_texel_receivers(cfg, meshes, notes)
    if fixed is not None:
        return fixed
    if cfg.mode == "UNSHADOWED":
        notes.append(PlanNote("Store In Auto: an unshadowed bake has no shadows to resolve: vertices"))
        return set()
    depsgraph = context.evaluated_depsgraph_get()
    arrays = {o.name: evaluated_mesh(o, depsgraph) for o in meshes}
    sources = occluder_sources(context, depsgraph, meshes, cfg.occluders)
    chosen = set()
    for o in meshes:
        mine = arrays[o.name]
        others = [t.reshape(-1, 3) for s in sources for t in s.triangles if len(t)]
        others += [a.verts for n, a in arrays.items() if n != o.name]
        points = target_choice.thinned(np.concatenate(others)) if others else np.zeros((0, 3))
        choice = target_choice.choose(mine.verts, mine.tris, points)
        note = choice.reason(f"'{o.name}'")
        if choice.texels and not o.data.uv_layers:
            note += "; it has no UV map, so vertices (Add Lightmap UV makes one)"
        elif choice.texels:
            chosen.add(o.name)
        notes.append(PlanNote(note))
    return chosen


def _texel_receiver(obj, depsgraph, cfg: BakeSettings, notes: list) -> tuple:
    """A receiver baked per texel: ``(its part — vertices, then the texel points —, its
    TexelTarget, the albedo of every row or None)``. Interreflected, the vertices carry the
    bounce solution and each point gathers from it; a point's albedo is its triangle's corner
    albedo interpolated."""
    uv_map = texel_points.uv_map_name(obj, cfg.uv_map)
    sources = albedo_mod.sources_for(obj) if cfg.mode == "INTERREFLECTED" else []
    with texel_points.render_levels(obj, depsgraph):
        arrays = evaluated_mesh(obj, depsgraph, with_uv=any(s.kind == "image" for s in sources),
                                colors=albedo_mod.needed_attributes(sources), texel_uv=uv_map)
    part, target = texel_points.texel_part(arrays, uv_map, cfg.resolution)
    notes += texel_points.notes_for(obj, target)
    if cfg.mode != "INTERREFLECTED":
        return part, target, None
    corner = albedo_mod.corner_albedo(obj, arrays, sources, notes)
    pts = target.points
    at_points = np.clip(np.einsum("pk,pkc->pc", pts.bary, corner[pts.tri]), 0.0, 1.0)
    return part, target, np.concatenate([albedo_mod.vertex_albedo(obj, arrays, sources, notes), at_points])


def _depends(meshes, sources, depsgraph) -> list:
    """Each receiver's stale-bake record, taken before baking; the shadow-casting state is
    every source's objects and every receiver (one digest for the whole bake)."""
    casting = {o.name_full: o for s in sources for o in s.objects}
    casting.update({o.name_full: o for o in meshes})
    names = sorted(casting)  # parallel lists: ID-property keys could not hold every object name
    shared = {"casting_names": names,
              "casting_digests": [freshness.object_digest(casting[n], depsgraph) for n in names]}
    return [{"matrix": freshness.matrix_list(o), "geometry": freshness.geometry_digest(o.evaluated_get(depsgraph)),
             **shared} for o in meshes]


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
                                                             params["mode"] == "INTERREFLECTED"))
        else:
            texel_points.check_target(obj, cfg, updated["degree"])
    return updated


def job_steps(job: BakeJob, params: dict):
    """The core bake, then (texel targets, with rays) the probes that find points inside geometry."""
    kwargs = dict(params)
    if kwargs["mode"] == "INTERREFLECTED":
        kwargs["albedo"] = job.albedo
    result = yield from transport.bake_steps(inputs=job.inputs(), vertices=job.traced, **kwargs)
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
    albedo = job.albedo if params["mode"] == "INTERREFLECTED" and len(job.albedo) else None
    return estimate.predict(mode=params["mode"], degree=params["degree"], samples=params["samples"], light=light,
                            albedo=albedo, bounces=params["bounces"], tolerance=params["tolerance"],
                            traced=job.traced, inputs=job.inputs())


def measure_error(job: BakeJob, result: transport.BakeResult, light=None) -> float:
    return estimate.estimate_error(result, light=light, traced=job.traced, inputs=job.inputs())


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


def _object_plan(plan: planning.Plan | None, name: str) -> str:
    if plan is None:
        return ""
    lines = [f"{o.name}: " + "; ".join(o.reasons) for o in plan.objects if o.name == name]
    return "\n".join(lines + plan.notes)


def _own_depends(job: BakeJob, obj, depends: dict) -> dict:
    """``depends`` narrowed, in scenes of many objects, to what can shadow (or bounce onto) ``obj``
    as the plan proved — a few neighbours, not every object, so the record stays small per
    object. (An object then moved from far away into range is not noticed; up to
    :data:`FULL_RECORD` objects every one is recorded.)"""
    if job.plan is None or len(depends["casting_names"]) <= FULL_RECORD:
        return depends
    mine = next((p for p in job.plan.objects if p.name == obj.name), None)
    if mine is None:
        return depends
    sources = {s.name: s for s in job.sources}
    relevant = {obj.name_full}
    for name in mine.occluders:  # receivers, bounce surfaces and occluder sources that may shadow it
        relevant |= {o.name_full for o in sources[name].objects} if name in sources else {name}
    keep = [i for i, n in enumerate(depends["casting_names"]) if n in relevant]
    return dict(depends, casting_names=[depends["casting_names"][i] for i in keep],
                casting_digests=[depends["casting_digests"][i] for i in keep])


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


def commit(job: BakeJob, result: transport.BakeResult, params: dict, error: float | None = None):
    """Write every receiver's slice of the result (called only after a finished bake), each as its
    kind stores it."""
    kept = {s.name for s in job.kept_sources}
    stamp = time.strftime("%Y-%m-%d %H:%M:%S")
    if result.mode != "UNSHADOWED":
        probe_texels(job, result.seed)  # done by job_steps; a merged sharded bake does it here
    rgb = result.transport.ndim == 3
    for i, (obj, start, depends, count, split) in enumerate(zip(job.receivers, job.offsets, job.depends,
                                                                job.stored, job.nodes)):
        kind = job.kinds[i]
        lobes_of = job.gloss[i] if job.gloss else []
        rows = kind.storage.node_rows(result.transport[start:start + count], split)
        matrices = result.glossy_rows(slice(start, start + count))
        matrices = None if matrices is None else kind.storage.node_rows(matrices, split)
        meta = BakeMeta(
            mode=result.mode, degree=result.degree, rgb=rgb,
            attributes=packing.attribute_names(sh.sh_count(result.degree), rgb), samples=result.samples,
            sampler=result.sampler, seed=result.seed, bounces=result.bounces, bounce_energy=list(result.bounce_energy),
            tolerance=params["tolerance"], seconds=round(result.seconds, 4), rays=result.rays,
            occluders=sorted(kept), error_estimate=-1.0 if error is None else float(error),
            plan=_object_plan(job.plan, obj.name) + kind.transfer.log_note(lobes_of, result.degree),
            baked_at=stamp, bake_id=uuid.uuid4().hex, depends=_own_depends(job, obj, depends),
            domain=kind.storage.domain, rows=rows.shape[0], **kind.transfer.meta_fields(lobes_of, result))
        kind.storage.write(obj, rows, matrices, meta, job.targets[i] if job.targets else None, job.usable.get(i))


def summary(job: BakeJob, result: transport.BakeResult, error: float | None = None) -> str:
    text = (f"PRT {result.mode.lower()} bake of {len(job.receivers)} object(s), "
            f"{job.rows_text()}, degree {result.degree}: {result.rays:,} rays in "
            f"{result.seconds:.2f} s")
    if result.mode == "INTERREFLECTED":
        text += f", {result.bounces} bounce(s)"
    if error is not None and result.mode != "UNSHADOWED":
        text += f", noise ≈ {100 * error:.2g}% RMS"
    return text
