"""``prt.clear_bake``: remove PRT Bake's attributes and metadata (and nothing else)."""

import bpy

from .attributes import is_baked, remove_ours


class PRT_OT_clear_bake(bpy.types.Operator):
    """Remove the baked PRT attributes from the selected meshes (other attributes are kept)"""

    bl_idname = "prt.clear_bake"
    bl_label = "Clear PRT Bake"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        if not any(is_baked(o) for o in context.selected_objects):
            cls.poll_message_set("No selected mesh holds a PRT bake")
            return False
        return context.mode == "OBJECT"

    def execute(self, context):
        done = 0
        for obj in context.selected_objects:
            if is_baked(obj) and obj.data.library is None:
                remove_ours(obj.data)
                obj.data.update()
                done += 1
        self.report({"INFO"}, f"Cleared the PRT bake of {done} mesh(es)")
        return {"FINISHED"}


classes = (PRT_OT_clear_bake,)

register, unregister = bpy.utils.register_classes_factory(classes)
