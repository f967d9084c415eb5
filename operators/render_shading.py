"""Operators that show bakes in renders and give the user's materials back: *Use PRT in Renders*,
*Restore Materials*, *Restore Everything*, *Copy Log to Text*. The wiring is :mod:`.show.render_materials`."""

from __future__ import annotations

import bpy

from . import guard
from .kinds import shown_meta
from .show.light_state import apply_light
from .show.render_materials import assign, has_prt_shading, remove, restore_everything  # noqa: F401
from .store.texel_images import is_baked_any


class PRT_OT_assign_shading(bpy.types.Operator):
    """Show the PRT result in Eevee/Cycles renders: give the selected baked objects copies of their \
materials wired through the PRT Shading node group (the originals are kept)"""

    bl_idname = "prt.assign_shading"
    bl_label = "Use PRT in Renders"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        if not any(is_baked_any(o) for o in context.selected_objects):
            cls.poll_message_set("Select a baked object")
            return False
        return True

    def execute(self, context):
        reports: list = []
        objects = [o for o in context.selected_objects if o.type == "MESH"]
        try:
            done = guard.change(lambda: [o.name for o in objects if assign(o, reports)])
        except Exception as exc:  # noqa: BLE001 — reported, never a traceback; nothing was changed
            self.report({"ERROR"}, f"PRT shading failed: {exc}")
            return {"CANCELLED"}
        for r in reports:
            self.report({"WARNING"}, r)
        if not done:
            self.report({"ERROR"}, "no selected object could get PRT shading" + (f": {reports[-1]}" if reports else ""))
            return {"CANCELLED"}
        apply_light(context.scene)
        self.report({"INFO"}, f"PRT shading on {len(done)} object(s)")
        return {"FINISHED"}


class PRT_OT_remove_shading(bpy.types.Operator):
    """Put the selected objects' original materials back and delete the PRT copies"""

    bl_idname = "prt.remove_shading"
    bl_label = "Restore Materials"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        objects = [o for o in context.selected_objects if o.type == "MESH"]
        reports: list = []
        n = sum(guard.change(lambda: [remove(o, reports) for o in objects]))
        for r in reports:
            self.report({"WARNING"}, r)
        self.report({"INFO"}, f"Restored the materials of {n} object(s)")
        return {"FINISHED"}


class PRT_OT_restore_all(bpy.types.Operator):
    """Give back every object's original materials and every World turned by Rotate World (bakes stay)"""

    bl_idname = "prt.restore_all"
    bl_label = "Restore Everything"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        reports: list = []
        n_obj, n_world = guard.change(lambda: restore_everything(reports))
        for r in reports:
            self.report({"WARNING"}, r)
        self.report({"INFO"}, f"Restored the materials of {n_obj} object(s) and {n_world} World(s)")
        return {"FINISHED"}


class PRT_OT_copy_bake_log(bpy.types.Operator):
    """Copy the active object's bake report (settings, figures and the plan) into a Text block"""

    bl_idname = "prt.copy_bake_log"
    bl_label = "Copy Log to Text"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return context.active_object is not None and is_baked_any(context.active_object)

    def execute(self, context):
        obj = context.active_object
        meta = shown_meta(obj)
        log = "\n".join([
            f"{obj.name}: {meta.mode.lower()} bake, degree {meta.degree}, {meta.samples} samples, {meta.bounces} "
            f"bounce(s), stored {meta.stored_where()}",
            f"{meta.rays:,} rays in {meta.seconds:.2f} s on {meta.baked_at[:19]}; measured noise "
            + (f"{100 * meta.error_estimate:.2g}%" if meta.error_estimate >= 0 else "not measured"),
            "", meta.plan or "(no plan stored)"]) + "\n"
        text = guard.change(lambda: _write_text(f"PRT Bake log {obj.name}", log))
        self.report({"INFO"}, f"Bake log in the Text block '{text.name}'")
        return {"FINISHED"}


def _write_text(name: str, body: str):
    """The Text block ``name`` (made, or kept and rewritten) holding ``body``."""
    text = bpy.data.texts.get(name)
    guard.keep(text)
    text = text or bpy.data.texts.new(name)
    text.from_string(body)
    return text


classes = (PRT_OT_assign_shading, PRT_OT_remove_shading, PRT_OT_restore_all, PRT_OT_copy_bake_log)

register, unregister = bpy.utils.register_classes_factory(classes)
