"""``prt.clear_bake``: remove PRT Bake's attributes and metadata (and nothing else)."""

import bpy
from bpy.props import BoolProperty

from .attributes import has_ours, remove_ours
from .display import has_prt_shading
from .display import remove as restore_materials


class PRT_OT_clear_bake(bpy.types.Operator):
    """Remove the baked PRT attributes from the selected meshes (other attributes are kept)"""

    bl_idname = "prt.clear_bake"
    bl_label = "Clear PRT Bake"
    bl_options = {"REGISTER", "UNDO"}

    restore_materials: BoolProperty(
        name="Restore Materials", default=True,
        description="Also put back the original materials of objects that use PRT shading (without a "
                    "bake they would render black)")

    @classmethod
    def poll(cls, context):
        if not any(has_ours(o) for o in context.selected_objects):
            cls.poll_message_set("No selected mesh holds a PRT bake")
            return False
        return context.mode == "OBJECT"

    def execute(self, context):
        done, shaded, restored = 0, [], 0
        for obj in context.selected_objects:
            if has_ours(obj) and obj.data.library is None:
                remove_ours(obj.data)
                obj.data.update()
                done += 1
                if has_prt_shading(obj):
                    shaded.append(obj.name)
                    restored += bool(self.restore_materials and restore_materials(obj))
        self.report({"INFO"}, f"Cleared the PRT bake of {done} mesh(es)"
                              + (f"; restored the materials of {restored}" if restored else ""))
        if shaded and not self.restore_materials:
            self.report({"WARNING"}, f"{', '.join(shaded)} still use PRT shading and now render black: "
                                     "Restore Materials to put the originals back")
        return {"FINISHED"}


classes = (PRT_OT_clear_bake,)

register, unregister = bpy.utils.register_classes_factory(classes)
