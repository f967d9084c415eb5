"""GLSL sources, the viewport draw handler, the node-group builder and the gizmo.

Nothing is registered here yet: the live-shading work fills it in.
"""


def register():
    pass


def unregister():
    pass
