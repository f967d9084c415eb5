"""``prt.bake``: bake PRT transport for the selected meshes into their attributes.

Flow: check every receiver and gather arrays (nothing written) → run the core bake as a
generator (drained in ``execute``; stepped by a timer in ``invoke`` with ESC to cancel) →
only when it finished, write all attributes and metadata. Failure or cancel writes nothing.
"""

from __future__ import annotations

import time
import uuid
from dataclasses import dataclass, field

import bpy
import numpy as np
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty

from ..prt_addon import estimate, packing, planning, sh, transport
from . import albedo as albedo_mod
from .attributes import AttributeConflict, check_writable, write_transport
from .properties import MODE_ITEMS, OCCLUDER_ITEMS
from .scene_data import (
    SceneDataError,
    check_receiver,
    check_topology,
    evaluated_mesh,
    occluder_objects,
    occluder_triangles,
)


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
    occluder_parts: list  # planning.Occluder per occluder-only object
    notes: list = field(default_factory=list)
    plan: planning.Plan | None = None

    @property
    def kept_occluders(self) -> list:
        if self.plan is None:
            return self.occluder_parts
        return [o for o in self.occluder_parts if o.name in self.plan.occluders]

    @property
    def occluders(self) -> np.ndarray:
        tris = [o.triangles for o in self.kept_occluders if len(o.triangles)]
        return np.concatenate(tris) if tris else np.zeros((0, 3, 3))

    @property
    def occluder_names(self) -> list:
        return [o.name for o in self.kept_occluders]

    @property
    def traced(self):
        return None if self.plan is None else self.plan.traced


def bake_params(op) -> dict:
    from .properties import preferences

    prefs = preferences()
    workers = prefs.worker_threads if prefs is not None and prefs.worker_threads > 0 else None
    return dict(mode=op.mode, degree=op.degree, samples=op.samples, seed=op.seed,
                bounces=op.bounces, tolerance=op.tolerance, workers=workers)


def prepare_job(context, objects, occluders: str, mode: str, degree: int) -> BakeJob:
    """Validate the receivers and read their evaluated geometry; raises on bad input."""
    receivers = [o for o in objects]
    if not receivers:
        raise SceneDataError("nothing selected: select the mesh objects to bake")
    notes = []
    meshes = [o for o in receivers if o.type == "MESH"]
    for o in receivers:
        if o.type != "MESH":
            notes.append(f"skipped '{o.name}' ({o.type.lower()}): only meshes hold baked attributes")
    if not meshes:
        raise SceneDataError("no mesh among the selected objects: " + "; ".join(notes))
    seen = {}
    for o in meshes:
        check_receiver(o)
        if o.data.name in seen:
            raise SceneDataError(f"'{o.name}' and '{seen[o.data.name]}' share mesh '{o.data.name}': "
                                 "make it single-user (Object › Relations) to bake both")
        seen[o.data.name] = o.name
        check_writable(o.data, packing.attribute_names(sh.sh_count(degree), mode == "INTERREFLECTED"))
    depsgraph = context.evaluated_depsgraph_get()
    parts, offsets, albedos, count = [], [], [], 0
    for o in meshes:
        sources = albedo_mod.sources_for(o) if mode == "INTERREFLECTED" else []
        arrays = evaluated_mesh(o, depsgraph, with_uv=any(s.kind == "image" for s in sources),
                                colors=albedo_mod.needed_attributes(sources))
        check_topology(o, arrays)
        parts.append(arrays)
        offsets.append(count)
        count += arrays.verts.shape[0]
        if mode == "INTERREFLECTED":
            albedos.append(albedo_mod.vertex_albedo(o, arrays, sources, notes))
    occ_objects = occluder_objects(context, meshes, occluders) if mode != "UNSHADOWED" else []
    verts = np.concatenate([p.verts for p in parts])
    tris = np.concatenate([p.tris + off for p, off in zip(parts, offsets)])
    normals = np.concatenate([p.normals for p in parts])
    alb = np.concatenate(albedos) if albedos else np.zeros((0, 3))
    receivers_arrays = [planning.Receiver(o.name, p.verts, p.tris, p.normals, albedos[i] if albedos else None)
                        for i, (o, p) in enumerate(zip(meshes, parts))]
    occluder_arrays = [planning.Occluder(o.name, occluder_triangles([o], depsgraph)) for o in occ_objects]
    return BakeJob(meshes, offsets, verts, tris, normals, alb, receivers_arrays, occluder_arrays, notes)


def plan_job(job: BakeJob, params: dict, *, light=None, target_error=0.01, auto_degree=False,
             auto_samples=False) -> dict:
    """Decide what to compute (:mod:`prt_addon.planning`); returns the updated parameters."""
    def pilot(degree, traced):
        return estimate.predict(job.verts, job.tris, job.normals, mode="SHADOWED", degree=degree,
                                samples=params["samples"], occluders=job.occluders, traced=traced)

    job.plan = planning.make_plan(job.parts, job.occluder_parts, mode=params["mode"], degree=params["degree"],
                                  samples=params["samples"], target_error=target_error, light=light,
                                  auto_degree=auto_degree, auto_samples=auto_samples, pilot=pilot,
                                  tolerance=params["tolerance"])
    # the bounce tolerance is the one the plan states (target/4 unless the caller's is smaller)
    updated = dict(params, degree=job.plan.degree, samples=job.plan.samples, tolerance=job.plan.tolerance)
    for obj in job.receivers:
        check_writable(obj.data, packing.attribute_names(sh.sh_count(updated["degree"]),
                                                         params["mode"] == "INTERREFLECTED"))
    return updated


def job_steps(job: BakeJob, params: dict):
    kwargs = dict(params)
    if kwargs["mode"] == "INTERREFLECTED":
        kwargs["albedo"] = job.albedo
    return transport.bake_steps(job.verts, job.tris, job.normals, occluders=job.occluders,
                                vertices=job.traced, **kwargs)


def job_light(scene, degree: int):
    """The light the error figures are measured under: the current one, else a white sky."""
    from .light import current_light

    return current_light(scene, sh.sh_count(degree)) if scene is not None else None


def planning_light(scene, degree: int = 8):
    """The World projected at a high degree (to judge which bands matter), else the active light."""
    from .light import current_light
    from .world import WorldError, world_light

    try:
        return world_light(scene, degree).coeffs
    except (WorldError, ValueError):
        return current_light(scene)


def predict_job(job: BakeJob, params: dict, light=None) -> estimate.Prediction:
    albedo = job.albedo if params["mode"] == "INTERREFLECTED" and len(job.albedo) else None
    return estimate.predict(job.verts, job.tris, job.normals, mode=params["mode"], degree=params["degree"],
                            samples=params["samples"], light=light, occluders=job.occluders, albedo=albedo,
                            bounces=params["bounces"], tolerance=params["tolerance"], traced=job.traced,
                            workers=params.get("workers"))


def measure_error(job: BakeJob, result: transport.BakeResult, light=None) -> float:
    return estimate.estimate_error(result, job.verts, job.tris, job.normals, light=light, occluders=job.occluders,
                                   traced=job.traced)


def commit(job: BakeJob, result: transport.BakeResult, params: dict, error: float | None = None) -> None:
    """Write every receiver's slice of the result (called only after a finished bake)."""
    for obj, start in zip(job.receivers, job.offsets):
        V = len(obj.data.vertices)
        meta = {"mode": result.mode, "samples": result.samples, "seed": result.seed,
                "bounces": result.bounces, "bounce_energy": list(result.bounce_energy),
                "tolerance": params["tolerance"], "seconds": round(result.seconds, 4),
                "rays": result.rays, "occluders": job.occluder_names,
                "error_estimate": -1.0 if error is None else float(error),
                "plan": job.plan.explain() if job.plan is not None else "",
                "baked_at": time.strftime("%Y-%m-%d %H:%M:%S"), "bake_id": uuid.uuid4().hex}
        write_transport(obj.data, result.transport[start:start + V], meta)


def summary(job: BakeJob, result: transport.BakeResult, error: float | None = None) -> str:
    text = (f"PRT {result.mode.lower()} bake of {len(job.receivers)} object(s), "
            f"{job.verts.shape[0]} vertices, degree {result.degree}: {result.rays:,} rays in "
            f"{result.seconds:.2f} s")
    if result.mode == "INTERREFLECTED":
        text += f", {result.bounces} bounce(s)"
    if error is not None and result.mode != "UNSHADOWED":
        text += f", noise ≈ {100 * error:.2g}% RMS"
    return text


class PRT_OT_bake(bpy.types.Operator):
    """Bake precomputed radiance transfer for the selected meshes into their attributes"""

    bl_idname = "prt.bake"
    bl_label = "Bake PRT"
    bl_options = {"REGISTER", "UNDO"}

    mode: EnumProperty(name="Mode", items=MODE_ITEMS, default="SHADOWED")
    degree: IntProperty(name="Degree", default=2, min=0, max=8,
                        description="SH degree L: (L+1)² coefficients per vertex (and per channel in RGB)")
    samples: IntProperty(name="Samples", default=256, min=1, max=1 << 20,
                         description="Rays per vertex (cosine-weighted quasi-Monte-Carlo)")
    bounces: IntProperty(name="Bounces", default=0, min=0, max=64,
                         description="Interreflection bounces; 0 = until the added energy is below the tolerance")
    tolerance: FloatProperty(name="Tolerance", default=1e-3, min=1e-6, max=0.5,
                             description="Stop bouncing when a bounce adds less than this fraction")
    seed: IntProperty(name="Seed", default=0, min=0)
    occluders: EnumProperty(name="Occluders", items=OCCLUDER_ITEMS, default="VISIBLE")
    plan: BoolProperty(name="Plan", default=True,
                       description="Skip what cannot matter (exactly): unoccludable vertices get the analytic "
                                   "transport with no rays, objects that cannot shadow are left out")
    auto_degree: BoolProperty(name="Auto Degree", default=False,
                              description="Pick the smallest degree the lighting needs for the target error")
    auto_samples: BoolProperty(name="Auto Samples", default=False,
                               description="Pick the samples the target error needs (pilot estimate)")
    target_error: FloatProperty(name="Target Error", default=0.01, min=1e-4, max=0.5,
                                description="Relative RMS error the automatic choices aim for")

    _timer = None
    _params = None
    _steps = None
    _job = None

    @classmethod
    def poll(cls, context):
        if context.mode != "OBJECT":
            cls.poll_message_set("Switch to Object Mode to bake")
            return False
        if not any(o.type == "MESH" for o in context.selected_objects):
            cls.poll_message_set("Select at least one mesh object")
            return False
        return True

    def _prepare(self, context):
        try:
            self._job = prepare_job(context, context.selected_objects, self.occluders, self.mode,
                                    self.degree)
            self._params = bake_params(self)
            if self.plan or self.auto_degree or self.auto_samples:
                light = planning_light(context.scene) if self.auto_degree else None
                self._params = plan_job(self._job, self._params, light=light, target_error=self.target_error,
                                        auto_degree=self.auto_degree, auto_samples=self.auto_samples)
        except (SceneDataError, AttributeConflict, ValueError) as exc:
            self.report({"ERROR"}, str(exc))
            return False
        for note in self._job.notes:
            self.report({"WARNING"}, note)
        if self._job.plan is not None:
            self.report({"INFO"}, self._job.plan.explain())
        return True

    def _finish(self, context, result):
        error = measure_error(self._job, result, job_light(context.scene, result.degree))
        commit(self._job, result, self._params, error)
        for w in result.warnings:
            self.report({"WARNING"}, w)
        self.report({"INFO"}, summary(self._job, result, error))
        return {"FINISHED"}

    def execute(self, context):
        if not self._prepare(context):
            return {"CANCELLED"}
        try:
            result = transport.drain(job_steps(self._job, self._params))
        except ValueError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        return self._finish(context, result)

    def invoke(self, context, event):
        if bpy.app.background:
            return self.execute(context)
        if not self._prepare(context):
            return {"CANCELLED"}
        self._steps = job_steps(self._job, self._params)
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.05, window=context.window)
        wm.progress_begin(0, 100)
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def _end(self, context):
        wm = context.window_manager
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        context.workspace.status_text_set(None)

    def modal(self, context, event):
        if event.type == "ESC":
            self._steps.close()
            self._end(context)
            self.report({"WARNING"}, "PRT bake cancelled: nothing was written")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        deadline = time.perf_counter() + 0.1
        try:
            while time.perf_counter() < deadline:
                fraction, phase = next(self._steps)
                context.window_manager.progress_update(int(100 * fraction))
                context.workspace.status_text_set(
                    f"PRT bake: {phase} {100 * fraction:.0f}%  (Esc to cancel)")
        except StopIteration as stop:
            self._end(context)
            return self._finish(context, stop.value)
        except ValueError as exc:
            self._end(context)
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        return {"RUNNING_MODAL"}


class PRT_OT_predict(bpy.types.Operator):
    """Predict the time and noise of a bake with the panel's settings (a quick pilot run)"""

    bl_idname = "prt.predict"
    bl_label = "Predict Cost"

    mode: EnumProperty(name="Mode", items=MODE_ITEMS, default="SHADOWED")
    degree: IntProperty(name="Degree", default=2, min=0, max=8)
    samples: IntProperty(name="Samples", default=256, min=1, max=1 << 20)
    bounces: IntProperty(name="Bounces", default=0, min=0, max=64)
    tolerance: FloatProperty(name="Tolerance", default=1e-3, min=1e-6, max=0.5)
    seed: IntProperty(name="Seed", default=0, min=0)
    occluders: EnumProperty(name="Occluders", items=OCCLUDER_ITEMS, default="VISIBLE")
    target_error: FloatProperty(name="Target Error", default=0.0, min=0.0, max=1.0, subtype="FACTOR",
                                description="If set, also say how many samples reach this relative error")
    plan: BoolProperty(name="Plan", default=True, description="Predict the planned bake (as Bake PRT does)")

    poll = PRT_OT_bake.poll

    def execute(self, context):
        try:
            job = prepare_job(context, context.selected_objects, self.occluders, self.mode, self.degree)
            params = bake_params(self)
            if self.plan:
                params = plan_job(job, params)
            pred = predict_job(job, params, job_light(context.scene, self.degree))
        except (SceneDataError, AttributeConflict, ValueError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        text = pred.describe()
        if self.target_error > 0 and pred.rel_error > 0:
            need = pred.samples_for(self.target_error, self.samples)
            text += f"; {100 * self.target_error:.2g}% needs ~{need:,} samples"
        context.scene.prt.prediction = text
        self.report({"INFO"}, f"PRT {self.mode.lower()}, {self.samples} samples: {text}")
        return {"FINISHED"}


classes = (PRT_OT_bake, PRT_OT_predict)

register, unregister = bpy.utils.register_classes_factory(classes)
