"""``prt.clear_bake``: remove PRT Bake's attributes and metadata (and nothing else)."""

import bpy
from bpy.props import BoolProperty

from . import guard
from .show.render_materials import has_prt_shading
from .show.render_materials import remove as restore_materials
from .store.texel_images import has_texel_bake, remove_texel_bake
from .store.vertex_attributes import has_ours, remove_ours


def _holds_bake(obj) -> bool:
    return has_ours(obj) or has_texel_bake(obj)


class PRT_OT_clear_bake(bpy.types.Operator):
    """Remove the baked PRT attributes and texel images from the selected meshes (other attributes and \
images are kept)"""

    bl_idname = "prt.clear_bake"
    bl_label = "Clear PRT Bake"
    bl_options = {"REGISTER", "UNDO"}

    restore_materials: BoolProperty(
        name="Restore Materials", default=True,
        description="Also put back the original materials of objects that use PRT shading (without a "
                    "bake they would render black)")

    @classmethod
    def poll(cls, context):
        if not any(_holds_bake(o) for o in context.selected_objects):
            cls.poll_message_set("No selected mesh holds a PRT bake")
            return False
        return context.mode == "OBJECT"

    def execute(self, context):
        objects = [o for o in context.selected_objects if _holds_bake(o) and o.data.library is None]
        shaded = [o.name for o in objects if has_prt_shading(o)]
        self._lost = []  # slots whose original material was deleted meanwhile
        restored = sum(guard.change(lambda: [self._clear(o) for o in objects]))
        for lost in self._lost:
            self.report({"WARNING"}, lost)
        done = len(objects)
        self.report({"INFO"}, f"Cleared the PRT bake of {done} mesh(es)"
                              + (f"; restored the materials of {restored}" if restored else ""))
        if shaded and not self.restore_materials:
            self.report({"WARNING"}, f"{', '.join(shaded)} still use PRT shading and now render black: "
                                     "Restore Materials to put the originals back")
        return {"FINISHED"}


    def _clear(self, obj) -> bool:
        """Clear ``obj``'s bakes; True if its materials were restored."""
        restored = bool(self.restore_materials and has_prt_shading(obj) and restore_materials(obj, self._lost))
        if has_ours(obj):
            remove_ours(obj.data)
        remove_texel_bake(obj)  # after the materials: their copies used its image
        obj.data.update()
        return restored


classes = (PRT_OT_clear_bake,)

register, unregister = bpy.utils.register_classes_factory(classes)
