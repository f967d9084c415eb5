"""Every setting and operator speaks to artists: a description on each, in plain words (the
precise term may follow in parentheses), US English as Blender uses it."""

import bpy
from bpy_scenes import JARGON

HIDDEN = {"rna_type", "name", "filter_glob", "bl_idname"}  # Blender's own, not ours


def _holders(addon):
    prefs = bpy.context.preferences.addons[addon.module_name].preferences
    scene = bpy.context.scene
    yield "scene.prt", scene.prt.bl_rna
    yield "scene.prt.bake", scene.prt.bake.bl_rna
    yield "object.prt", bpy.types.Object.bl_rna.properties["prt"].fixed_type
    yield "environment", scene.prt.bl_rna.properties["environments"].fixed_type
    yield "preferences", prefs.bl_rna
    for name in dir(bpy.types):
        if name.startswith("PRT_OT_"):
            mod, op = getattr(bpy.types, name).bl_idname.split(".")
            yield name, getattr(getattr(bpy.ops, mod), op).get_rna_type()


def test_every_setting_and_operator_has_a_plain_description(scene, addon):
    problems = []
    for where, rna in _holders(addon):
        if where.startswith("PRT_OT_") and not rna.description:
            problems.append(f"{where}: no description")
        for prop in rna.properties:
            if prop.identifier in HIDDEN:
                continue
            text = " ".join([prop.description] + [i.description for i in getattr(prop, "enum_items", [])])
            if not prop.description:
                problems.append(f"{where}.{prop.identifier}: no description")
            elif JARGON.search(text):
                problems.append(f"{where}.{prop.identifier}: jargon {JARGON.search(text).group(0)!r}: {text[:80]}")
        if JARGON.search(rna.description or ""):
            problems.append(f"{where}: jargon in {rna.description[:80]!r}")
    assert not problems, "\n".join(problems)
