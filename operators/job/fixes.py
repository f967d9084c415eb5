"""The one-click fixes a bake may make to the user's data when its settings ask (off: it refuses):
*Make Single User* and *Apply Modifiers*. Each keeps what it changes (:mod:`..guard`), so a bake
that fails or is cancelled puts them back."""

from __future__ import annotations

from .. import guard
from ..scene.geometry import DEFORM_ONLY, SceneDataError, topology_modifiers


def make_single_user(obj) -> None:
    """Give ``obj`` its own copy of its mesh (what Object › Relations › Make Single User does);
    the last object still using the mesh keeps it."""
    if obj.data.users > 1:
        guard.keep(obj)
        obj.data = obj.data.copy()


def apply_problem(obj) -> str | None:
    """Why *Apply Modifiers* would lose something of ``obj`` — and the way that loses nothing —
    or None. Blender itself refuses to apply a topology modifier to a mesh with shape keys."""
    if getattr(obj.data, "shape_keys", None) is not None and topology_modifiers(obj):
        names = ", ".join(f"'{m.name}'" for m in topology_modifiers(obj))
        return (f"'{obj.name}' has shape keys, which applying {names} would delete (Blender's own Apply "
                "refuses too): bake it per texel instead (Store In: Texels, or --target texels) — a texel "
                "bake reads the evaluated mesh and leaves its modifiers and shape keys as they are")
    return None


def applied_in_order(obj) -> list:
    """The modifiers *Apply Modifiers* applies, in stack order: every enabled one up to the last
    that changes the topology, except deform-only ones (an Armature keeps deforming the applied
    mesh: the rig still works); disabled ones and everything after stay in the stack."""
    topo = topology_modifiers(obj)
    if not topo:
        return []
    stack = list(obj.modifiers)
    last = max(stack.index(m) for m in topo)
    return [m for m in stack[:last + 1] if m.show_viewport and m.type not in DEFORM_ONLY]


def apply_topology_modifiers(obj, depsgraph) -> list:
    """Apply ``obj``'s topology modifiers as the user would click *Apply* on each, top to bottom
    (:func:`applied_in_order`): the mesh keeps its name, custom properties, attributes and UV maps,
    later and disabled modifiers stay live. Returns the applied names. Refuses first what
    :func:`apply_problem` says."""
    import bpy

    problem = apply_problem(obj)
    if problem:
        raise SceneDataError(problem)
    applied = [m.name for m in applied_in_order(obj)]
    if not applied:
        return []
    guard.keep(obj)
    with bpy.context.temp_override(object=obj, active_object=obj, selected_objects=[obj],
                                   selected_editable_objects=[obj]):
        for name in applied:
            bpy.ops.object.modifier_apply(modifier=name, report=False)
    depsgraph.update()
    return applied
