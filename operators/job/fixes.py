"""The one-click fixes a bake may make to the user's data when its settings ask (off: it refuses):
*Make Single User* and *Apply Modifiers*. Each keeps what it changes (:mod:`..guard`), so a bake
that fails or is cancelled puts them back."""

from __future__ import annotations

from .. import guard
from ..scene.geometry import topology_modifiers


def make_single_user(obj) -> None:
    """Give ``obj`` its own copy of its mesh (what Object › Relations › Make Single User does);
    the last object still using the mesh keeps it."""
    if obj.data.users > 1:
        guard.keep(obj)
        obj.data = obj.data.copy()


def apply_topology_modifiers(obj, depsgraph) -> list:
    """Apply ``obj``'s modifiers up to its last topology-changing one (as Apply does, in stack
    order) into a new mesh of the same name; later modifiers stay live. Returns their names."""
    import bpy

    stack = list(obj.modifiers)
    topo = topology_modifiers(obj)
    if not topo:
        return []
    guard.keep(obj)
    last = max(stack.index(m) for m in topo)
    applied = [m.name for m in stack[:last + 1] if m.show_viewport]
    later = {m.name: m.show_viewport for m in stack[last + 1:]}
    for m in stack[last + 1:]:
        m.show_viewport = False
    depsgraph.update()
    old = obj.data
    new = bpy.data.meshes.new_from_object(obj.evaluated_get(depsgraph), preserve_all_data_layers=True,
                                          depsgraph=depsgraph)
    obj.data = new
    new.name = old.name
    for m in stack[:last + 1]:
        obj.modifiers.remove(m)
    for name, shown in later.items():
        obj.modifiers[name].show_viewport = shown
    if old.users == 0:
        guard.remove(old)
    depsgraph.update()
    return applied
