"""Small differences between Blender 4.2 LTS and 5.x, in one place."""

import bpy


def ensure_node_tree(idblock):
    """A World or Material with its node tree (4.x creates them with ``use_nodes`` off)."""
    if idblock.node_tree is None or (bpy.app.version < (5, 0, 0) and not idblock.use_nodes):
        idblock.use_nodes = True
    return idblock.node_tree


EEVEE = "BLENDER_EEVEE" if bpy.app.version >= (5, 0, 0) else "BLENDER_EEVEE_NEXT"
