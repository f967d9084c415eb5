"""Which objects block and bounce light in a bake: what renders see, not what the viewport shows.

A bake is for renders, so the viewport's switches do not count — an object hidden with the eye
icon, disabled in viewports, or in a collection hidden in the viewport still casts its shadow —
and the render's switches do: an object is in the bake's world when its view layer renders it
(its collection is not excluded from the view layer, no collection on the way is disabled in
renders, the object itself is not).

Ray visibility (Object › Visibility › Ray Visibility): an object blocks and bounces environment
light only when it is visible to **both diffuse and shadow rays**. Cycles' diffuse bake of a
point behind an object invisible to diffuse rays sees the sky through it (its shadow rays alone
do not darken the bake); with shadow rays off, Cycles itself disagrees between a uniform World
(blocked, its diffuse rays find the object) and an HDRI (open, light is sampled by shadow rays),
so PRT Bake takes the HDRI's answer: such an object leaves the environment light alone.
"""

from __future__ import annotations


def rendered_objects(view_layer) -> set:
    """``name_full`` of every object ``view_layer`` renders (its collections not excluded, none
    on the way disabled in renders, the object not disabled in renders)."""
    found = set()

    def walk(layer_collection):
        if layer_collection.exclude or layer_collection.collection.hide_render:
            return
        found.update(o.name_full for o in layer_collection.collection.objects if not o.hide_render)
        for child in layer_collection.children:
            walk(child)

    walk(view_layer.layer_collection)
    return found


def blocks_light(obj, instanced: bool = False) -> bool:
    """Does ``obj`` block and bounce environment light (the module's ray rule)? An ``instanced``
    object renders wherever its instancer does, whether or not it renders itself (an instance
    source disabled in renders, as artists keep them)."""
    rays = getattr(obj, "visible_diffuse", True) and getattr(obj, "visible_shadow", True)
    return rays and (instanced or not obj.hide_render)


def shows_itself(obj) -> bool:
    """Does an object render its own geometry (an instancer may render only its instances)?"""
    return not getattr(obj, "is_instancer", False) or getattr(obj, "show_instancer_for_render", True)
