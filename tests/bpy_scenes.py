"""Small bpy scene builders shared by the Blender tests."""

import bpy


def uniform_world(scene, rgb=(1.0, 1.0, 1.0), strength=1.0):
    world = bpy.data.worlds.new("Uniform")
    bg = world.node_tree.nodes["Background"]
    bg.inputs["Color"].default_value = (*rgb, 1.0)
    bg.inputs["Strength"].default_value = strength
    scene.world = world
    return world


def add_mesh(kind: str, **kwargs):
    """Add a primitive (``'plane'``, ``'uv_sphere'``, ``'monkey'``, ``'cube'``) and return it."""
    getattr(bpy.ops.mesh, f"primitive_{kind}_add")(**kwargs)
    return bpy.context.active_object


def select_only(*objs):
    for o in bpy.context.view_layer.objects:
        o.select_set(False)
    for o in objs:
        o.select_set(True)
    bpy.context.view_layer.objects.active = objs[0] if objs else None
