"""Wire the "PRT Shading" node group into baked objects' materials — on copies — and back."""

from __future__ import annotations

import bpy

from ..shaders import nodes
from .albedo import material_source
from .attributes import META_KEY, is_baked
from .compat import ensure_node_tree
from .light import apply_light

ORIGINAL_KEY = "prt_original"  # on a PRT copy: the name of the material it replaced ("" = none)


def _wire(material, group, albedo) -> None:
    tree = ensure_node_tree(material)
    outs = [n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial"]
    out = next((n for n in outs if n.is_active_output), outs[0] if outs else None)
    if out is None:
        out = tree.nodes.new("ShaderNodeOutputMaterial")
    node = tree.nodes.new("ShaderNodeGroup")
    node.node_tree = group
    node.name = node.label = "PRT Shading"
    node.inputs["Albedo"].default_value = (*albedo, 1.0)
    node.location = (out.location.x - 400, out.location.y - 300)
    emission = tree.nodes.new("ShaderNodeEmission")
    emission.name = emission.label = "PRT Emission"
    emission.inputs["Strength"].default_value = 1.0
    emission.location = (out.location.x - 200, out.location.y - 300)
    tree.links.new(node.outputs["Color"], emission.inputs["Color"])
    tree.links.new(emission.outputs["Emission"], out.inputs["Surface"])


def assign(obj, reports: list) -> bool:
    """Give ``obj`` PRT copies of its materials (or a new PRT material); False if not baked."""
    meta = obj.data.get(META_KEY)
    if meta is None:
        return False
    degree, rgb = int(meta["degree"]), bool(meta["rgb"])
    fit = nodes.fitting_degree(degree, rgb)
    if fit < degree:
        reports.append(f"'{obj.name}': degree {degree} {'RGB' if rgb else 'mono'} exceeds Eevee's "
                       f"attribute budget; the node group shades degree {fit}")
    group = nodes.build_group(fit, rgb)
    if not obj.material_slots:
        mat = bpy.data.materials.new(f"PRT Display {obj.name}")
        mat[ORIGINAL_KEY] = ""
        _wire(mat, group, (0.8, 0.8, 0.8))
        obj.data.materials.append(mat)
        return True
    for slot in obj.material_slots:
        original = slot.material
        if original is not None and ORIGINAL_KEY in original:
            continue  # already a PRT copy
        if original is None:
            copy = bpy.data.materials.new(f"PRT Display {obj.name}")
            copy[ORIGINAL_KEY] = ""
        else:
            copy = original.copy()
            copy.name = f"{original.name} PRT"
            copy[ORIGINAL_KEY] = original.name
        _wire(copy, group, tuple(material_source(original).color)[:3])
        slot.material = copy
    return True


def remove(obj) -> bool:
    """Restore the original materials of ``obj`` and delete unused PRT copies."""
    changed = False
    for index in reversed(range(len(obj.material_slots))):
        slot = obj.material_slots[index]
        mat = slot.material
        if mat is None or ORIGINAL_KEY not in mat:
            continue
        original = mat[ORIGINAL_KEY]
        if original:
            slot.material = bpy.data.materials.get(original)
        elif slot.link == "DATA":
            obj.data.materials.pop(index=index)
        else:
            slot.material = None
        if mat.users == 0:
            bpy.data.materials.remove(mat)
        changed = True
    return changed


class PRT_OT_assign_shading(bpy.types.Operator):
    """Show the PRT result in Eevee/Cycles renders: give the selected baked objects copies of their \
materials wired through the PRT Shading node group (the originals are kept)"""

    bl_idname = "prt.assign_shading"
    bl_label = "Use PRT in Renders"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        if not any(is_baked(o) for o in context.selected_objects):
            cls.poll_message_set("Select a baked object")
            return False
        return True

    def execute(self, context):
        reports: list = []
        try:
            done = [o.name for o in context.selected_objects if o.type == "MESH" and assign(o, reports)]
        except ValueError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        for r in reports:
            self.report({"WARNING"}, r)
        apply_light(context.scene)
        self.report({"INFO"}, f"PRT shading on {len(done)} object(s)")
        return {"FINISHED"}


class PRT_OT_remove_shading(bpy.types.Operator):
    """Put the selected objects' original materials back and delete the PRT copies"""

    bl_idname = "prt.remove_shading"
    bl_label = "Restore Materials"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        n = sum(1 for o in context.selected_objects if o.type == "MESH" and remove(o))
        self.report({"INFO"}, f"Restored the materials of {n} object(s)")
        return {"FINISHED"}


classes = (PRT_OT_assign_shading, PRT_OT_remove_shading)

register, unregister = bpy.utils.register_classes_factory(classes)
