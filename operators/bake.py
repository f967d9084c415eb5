"""``prt.bake`` and ``prt.predict``: the operators around :mod:`.bake_job`.

Both take every setting of :mod:`prt_addon.settings` (generated from the one table), check
them, and report every problem through ``self.report`` — nothing is written on refusal,
failure or cancel. The modal bake (UI) steps the core generator from a timer; ESC or the
panel's Cancel button (``prt.cancel_bake``) cancels, and the panel shows its progress
(:func:`running_bake`). The *Adjust Last Operation* panel offers no settings (re-running a
whole bake synchronously on every tweak, without progress or cancel, is not a redo): the
settings live in the sidebar, which forwards them.
"""

from __future__ import annotations

import time

import bpy
import numpy as np

from ..prt_addon import ray_budgets, sh
from ..prt_addon import settings as bake_settings
from . import guard, kinds
from .job import bake_job, commit, gather
from .project import light_for_bake
from .properties import add_settings, preferences, settings_from_scene, settings_of
from .reporting import PlanNote, note_level
from .show import render_materials
from .show.light_state import current_light, light_degree_warning

REPORTED_OBJECTS = 10  # plan lines in the operator's report; the rest are summed up
_RUNNING: dict = {}  # the modal bake in progress: fraction, phase, cancel (empty: none)


def running_bake() -> dict:
    """``{"fraction", "phase", "cancel"}`` of the modal bake in progress, or {} (for the panel)."""
    return {k: v for k, v in _RUNNING.items() if k != "change"}


def worker_threads() -> int | None:
    prefs = preferences()
    return prefs.worker_threads if prefs is not None and prefs.worker_threads > 0 else None


def bake_params(op) -> dict:
    """The core bake arguments for an operator's settings (checked), with the preferences' threads."""
    return bake_job.core_params(bake_settings.check(settings_of(op)), worker_threads())


def full_world_light(scene, degree: int = bake_settings.MAX_BAKE_DEGREE):
    """The World projected at the highest bake degree — to judge which bands matter (auto
    degree) — else the active environment's light. (What shading uses is ``current_light``.)"""
    from .scene.world_light import WorldError, world_light

    try:
        return world_light(scene, degree).coeffs
    except (WorldError, ValueError):
        return current_light(scene)


def ray_budget_notes(job, params) -> list:
    """The plan says which rows trace fewer rays than the bake's samples, and why they may."""
    samples = params["samples"]
    if params["mode"] == "UNSHADOWED":  # no rays at all
        return []
    budget, bounce, reduced = job.ray_budget(samples), job.bounce_rows(), ray_budgets.bounce_samples(samples)
    notes = []
    if bounce.size and reduced < samples:
        notes.append(PlanNote(f"{bounce.size:,} bounce-only points trace {reduced:,} rays each, the baked ones "
                              f"{samples:,}: their light reaches the baked objects averaged over many rays"))
    shared = budget < samples
    shared[bounce] = False
    if shared.any():
        notes.append(PlanNote(f"{np.count_nonzero(shared):,} texel points that share their texel trace their "
                              f"share of its rays (down to {int(budget[shared].min()):,}): the texel's noise is "
                              "one full point's"))
    return notes


def prepare(context, objects, cfg, *, dry_run=False):
    """Check, gather and plan → ``(job, params, notes)``; raises ``ValueError`` on bad input.

    With ``active_only`` only the active object is baked; the other selected objects stay in
    the scene as occluders (and bounce surfaces), as Cycles' *Selected to Active*."""
    active = context.view_layer.objects.active
    if cfg.active_only:
        if active is None or active.type != "MESH":
            raise ValueError("Bake Active Only needs an active mesh object: click the one to bake last")
        objects = [active]
    job = gather.check_and_gather(context, objects, cfg, dry_run=dry_run)
    job.workers = worker_threads()
    params = bake_job.core_params(cfg, job.workers)
    if cfg.plan or cfg.auto_degree or cfg.auto_samples:
        light = full_world_light(context.scene) if cfg.auto_degree else None
        params = bake_job.plan_job(job, cfg, params, light=light)
    notes = list(job.notes) + ray_budget_notes(job, params)
    note = light_degree_warning(context.scene, params["degree"])
    if note:
        notes.append(note)
    return job, params, notes


def finish(context, job, params, result) -> tuple:
    """Measure, write and re-wire → ``(warnings, summary)`` (only after a finished bake; raises
    ``ValueError`` and writes nothing when a receiver changed while the bake ran)."""
    problem = bake_job.changed_during_bake(job, context.evaluated_depsgraph_get())
    if problem:
        raise ValueError(problem)
    shown = light_for_bake(context.scene, result.degree)  # the first bake: light to see it in, the display on
    # noise measured under the light the bake will be seen in (None: a white sky)
    error = bake_job.measure_error(job, result, current_light(context.scene, sh.sh_count(result.degree)))
    commit.commit(job, result, params, error)
    kinds.after_bake(result.mode, bpy.data.scenes)  # a glossy bake: light changes now write its display stream
    reports: list = []
    for obj in job.receivers:
        render_materials.rewire(obj, reports)  # PRT material copies follow the new layout
    return bake_job.result_warnings(job, result) + reports, bake_job.summary(job, result, error) + shown


class PRT_OT_bake(bpy.types.Operator):
    """Bake precomputed radiance transfer for the selected meshes into their attributes"""

    bl_idname = "prt.bake"
    bl_label = "Bake PRT"
    bl_options = {"REGISTER", "UNDO"}

    _timer = None
    _params = None
    _steps = None
    _job = None
    _change = None  # the guarded change: the fixes before the bake, its writes after (guard.Change)

    @classmethod
    def poll(cls, context):
        if context.mode != "OBJECT":
            cls.poll_message_set("Switch to Object Mode to bake")
            return False
        if not any(o.type == "MESH" for o in context.selected_objects):
            cls.poll_message_set("Select at least one mesh object")
            return False
        return True

    def _prepare(self, context) -> bool:
        settings_from_scene(self, context.scene)
        self._change = guard.Change()
        try:
            cfg = bake_settings.check(settings_of(self))
            with self._change.step():  # the fixes the settings ask for (put back if the bake stops)
                self._job, self._params, notes = prepare(context, context.selected_objects, cfg)
        except ValueError as exc:
            self.report({"ERROR"}, str(exc))
            return False
        except Exception as exc:  # noqa: BLE001 — any failure is reported, never a traceback
            self.report({"ERROR"}, f"PRT bake failed: {type(exc).__name__}: {exc}")
            return False
        for note in notes:
            self.report({note_level(note)}, note)
        if self._job.plan is not None:
            self.report({"INFO"}, self._job.plan.explain(limit=REPORTED_OBJECTS))
        return True

    def _finish(self, context, result):
        try:
            warnings, text = self._change.finish(lambda: finish(context, self._job, self._params, result))
        except ValueError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        except Exception as exc:  # noqa: BLE001
            self.report({"ERROR"}, f"PRT bake could not be written: {type(exc).__name__}: {exc}")
            return {"CANCELLED"}
        for w in warnings:
            self.report({"WARNING"}, w)
        self.report({"INFO"}, text)
        return {"FINISHED"}

    def execute(self, context):
        if not self._prepare(context):
            return {"CANCELLED"}
        try:
            result = bake_job.transport.drain(bake_job.job_steps(self._job, self._params))
        except Exception as exc:  # noqa: BLE001
            self._change.abandon()
            self.report({"ERROR"}, str(exc) if isinstance(exc, ValueError) else f"PRT bake failed: {exc!r}")
            return {"CANCELLED"}
        return self._finish(context, result)

    def draw(self, context):
        self.layout.label(text="Change the settings in the sidebar (PRT › Bake) and bake again", icon="INFO")

    def invoke(self, context, event):
        if bpy.app.background:
            return self.execute(context)
        if _RUNNING:
            self.report({"WARNING"}, "A PRT bake is already running: wait for it or cancel it")
            return {"CANCELLED"}
        if not self._prepare(context):
            return {"CANCELLED"}
        _RUNNING.update(fraction=0.0, phase="starting", cancel=False, change=self._change)
        self._steps = bake_job.job_steps(self._job, self._params)
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.05, window=context.window)
        wm.progress_begin(0, 100)
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def _end(self, context):
        from .show.redraw import tag_redraw

        wm = context.window_manager
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        context.workspace.status_text_set(None)
        _RUNNING.clear()
        tag_redraw()

    def modal(self, context, event):
        if not hasattr(context.scene, "prt") or not _RUNNING:  # the add-on was disabled: cancelled
            self._steps.close()
            return {"CANCELLED"}
        if event.type == "ESC" or _RUNNING.get("cancel"):
            self._steps.close()
            self._end(context)
            self._change.abandon()
            self.report({"WARNING"}, "PRT bake cancelled: nothing was written")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        deadline = time.perf_counter() + 0.1
        try:
            while time.perf_counter() < deadline:
                fraction, phase = next(self._steps)
                context.window_manager.progress_update(int(100 * fraction))
                context.workspace.status_text_set(f"PRT bake: {phase} {100 * fraction:.0f}%  (Esc to cancel)")
                _RUNNING.update(fraction=float(fraction), phase=str(phase))
        except StopIteration as stop:
            self._end(context)
            return self._finish(context, stop.value)
        except Exception as exc:  # noqa: BLE001 — the timer and progress bar always end
            self._end(context)
            self._change.abandon()
            self.report({"ERROR"}, str(exc) if isinstance(exc, ValueError) else f"PRT bake failed: {exc!r}")
            return {"CANCELLED"}
        from .show.redraw import tag_redraw

        tag_redraw()  # the panel's progress bar
        return {"RUNNING_MODAL"}


class PRT_OT_cancel_bake(bpy.types.Operator):
    """Stop the running PRT bake; nothing is written"""

    bl_idname = "prt.cancel_bake"
    bl_label = "Cancel Bake"

    @classmethod
    def poll(cls, context):
        return bool(_RUNNING)

    def execute(self, context):
        _RUNNING["cancel"] = True  # the bake's next timer step stops it and says so
        return {"FINISHED"}


class PRT_OT_predict(bpy.types.Operator):
    """Predict the time and noise of a bake with the panel's settings (a quick pilot run; changes nothing)"""

    bl_idname = "prt.predict"
    bl_label = "Predict Cost"

    poll = PRT_OT_bake.poll

    def execute(self, context):
        settings_from_scene(self, context.scene)
        try:
            cfg = bake_settings.check(settings_of(self))
            job, params, notes = prepare(context, context.selected_objects, cfg, dry_run=True)
            pred = bake_job.predict_job(job, params, current_light(context.scene, sh.sh_count(params["degree"])))
        except ValueError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        except Exception as exc:  # noqa: BLE001
            self.report({"ERROR"}, f"PRT prediction failed: {type(exc).__name__}: {exc}")
            return {"CANCELLED"}
        text = pred.describe()
        if pred.rel_error > 0:
            need = pred.samples_for(cfg.target_error, params["samples"])
            text += f"; {100 * cfg.target_error:.2g}% needs ~{need:,} samples"
        context.scene.prt.prediction = text
        for note in notes:
            self.report({note_level(note)}, note)
        self.report({"INFO"}, f"PRT {cfg.mode.lower()}, {params['samples']} samples: {text}")
        return {"FINISHED"}


class PRT_OT_bake_preset(bpy.types.Operator):
    """Set the scene's bake settings to a preset (Preview, Production, Interreflected)"""

    bl_idname = "prt.bake_preset"
    bl_label = "Bake Preset"
    bl_options = {"REGISTER", "UNDO"}

    preset: bpy.props.EnumProperty(
        name="Preset", description="Which preset to apply",
        items=[(k, k, v[0]) for k, v in bake_settings.PRESETS.items()])

    def execute(self, context):
        for name, value in bake_settings.PRESETS[self.preset][1].items():
            setattr(context.scene.prt.bake, name, value)
        self.report({"INFO"}, f"Bake settings: {self.preset}")
        return {"FINISHED"}


add_settings(PRT_OT_bake)
add_settings(PRT_OT_predict)
classes = (PRT_OT_bake, PRT_OT_cancel_bake, PRT_OT_predict, PRT_OT_bake_preset)

_register, _unregister = bpy.utils.register_classes_factory(classes)


def register():
    _register()


def unregister():
    """Disabling the add-on during a modal bake cancels it: Blender drops the operator's modal
    handler with its class, so what the bake changed so far (its fixes) is put back here."""
    change = _RUNNING.get("change")
    if change is not None:
        change.abandon()
    _RUNNING.clear()
    _unregister()
