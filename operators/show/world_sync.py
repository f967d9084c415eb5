"""*Rotate World*: turn the World's Mapping node with the lighting — and give the World back.

Rotation convention (see :mod:`.light`): the Mapping (POINT) rotation becomes ``M0 · Rᵀ``,
``M0`` the Mapping rotation the environment was projected with. Before the first change the
World records in its ID property ``prt_world_backup`` what it was: the nodes PRT Bake adds (a
Mapping and a Texture Coordinate, when the Environment Texture had none) or the user's own
Mapping's rotation and type. :func:`restore_world` puts exactly that back (links and values
included); switching *Rotate World* off, *Restore Materials* and *Restore Everything* call it.

A user's Mapping that is not a pure rotation (a location, a scale, a mirror, linked inputs)
is never rewritten: the sync refuses and says why (:func:`sync_problem`).
"""

from __future__ import annotations

import numpy as np
from mathutils import Euler, Matrix

from .. import guard

BACKUP_KEY = "prt_world_backup"
ADDED = ("PRT Mapping", "PRT Texture Coordinate")


def _environment_texture(tree):
    return next((n for n in tree.nodes if n.bl_idname == "ShaderNodeTexEnvironment"), None)


def _user_mapping(tex):
    if not tex.inputs["Vector"].is_linked:
        return None
    node = tex.inputs["Vector"].links[0].from_node
    return node if node.bl_idname == "ShaderNodeMapping" else False  # False: a custom vector set-up


def _pure_rotation(mapping) -> bool:
    inputs = {s.name: s for s in mapping.inputs}
    if any(inputs[n].is_linked for n in ("Location", "Rotation", "Scale") if n in inputs):
        return False
    if mapping.vector_type not in {"POINT", "TEXTURE", "VECTOR"}:
        return False
    if mapping.vector_type != "VECTOR" and any(abs(v) > 1e-9 for v in inputs["Location"].default_value):
        return False
    return all(abs(v - 1.0) <= 1e-9 for v in inputs["Scale"].default_value)


def sync_problem(world) -> str | None:
    """Why *Rotate World* cannot turn this World's background, or None."""
    if world is None or world.node_tree is None:
        return "the scene has no World node tree"
    tex = _environment_texture(world.node_tree)
    if tex is None:
        return f"World '{world.name}' has no Environment Texture to turn"
    mapping = _user_mapping(tex)
    if mapping is False:
        return f"World '{world.name}': the Environment Texture's vector comes from a custom set-up"
    if mapping is not None and mapping.name not in ADDED and not _pure_rotation(mapping):
        return (f"World '{world.name}': Mapping '{mapping.name}' is not a pure rotation (location, scale or "
                "linked inputs); PRT Bake leaves it as it is — remove those to let the background turn")
    return None


def _mapping_for(world, tex):
    """The Mapping to turn: the user's (its values recorded once) or ours (added once)."""
    tree = world.node_tree
    mapping = _user_mapping(tex)
    if BACKUP_KEY not in world:
        guard.keep(world)  # the first turn records the World and may add nodes
        if mapping is None:
            world[BACKUP_KEY] = {"added": list(ADDED)}
        else:
            world[BACKUP_KEY] = {"mapping": mapping.name, "vector_type": mapping.vector_type,
                                 "rotation": list(mapping.inputs["Rotation"].default_value)}
    if mapping is None:
        mapping = tree.nodes.new("ShaderNodeMapping")
        mapping.name = mapping.label = ADDED[0]
        coord = tree.nodes.new("ShaderNodeTexCoord")
        coord.name = coord.label = ADDED[1]
        tree.links.new(coord.outputs["Generated"], mapping.inputs["Vector"])
        tree.links.new(mapping.outputs["Vector"], tex.inputs["Vector"])
        mapping.location = tex.location.x - 200, tex.location.y
        coord.location = tex.location.x - 400, tex.location.y
    return mapping


def sync_world_mapping(scene, env, rotation: np.ndarray) -> str | None:
    """Turn ``scene.world``'s background by ``rotation`` (R) for environment ``env``; returns the
    reason when it cannot (nothing is changed then)."""
    problem = sync_problem(scene.world)
    if problem:
        return problem
    guard.change(lambda: _turn(scene.world, env, rotation))
    return None


def _turn(world, env, rotation: np.ndarray) -> None:
    mapping = _mapping_for(world, _environment_texture(world.node_tree))
    guard.keep_value(mapping, "vector_type")
    guard.keep_value(mapping.inputs["Rotation"], "default_value")
    M0 = np.array(env.get("mapping_rotation", np.eye(3).ravel().tolist()), dtype=np.float64).reshape(3, 3)
    M = M0 @ rotation.T
    if mapping.vector_type == "TEXTURE":  # TEXTURE looks up at Rᵀ d
        M = M.T
    elif mapping.vector_type == "VECTOR":
        pass  # a rotation-only VECTOR mapping turns like POINT
    else:
        mapping.vector_type = "POINT"
    mapping.inputs["Rotation"].default_value = Matrix(M.tolist()).to_euler("XYZ")


def restore_world(world) -> bool:
    """Give ``world`` back exactly as it was before *Rotate World*; False if nothing to do."""
    if world is None or BACKUP_KEY not in world:
        return False
    guard.change(lambda: _restore(world))
    return True


def _restore(world) -> None:
    guard.keep(world)
    backup = world[BACKUP_KEY].to_dict()
    tree = world.node_tree
    if tree is not None:
        for name in backup.get("added", []):
            node = tree.nodes.get(name)
            if node is not None:
                tree.nodes.remove(node)  # its links go with it: the texture's vector is unlinked again
        mapping = tree.nodes.get(backup.get("mapping", ""))
        if mapping is not None:
            mapping.vector_type = backup["vector_type"]
            mapping.inputs["Rotation"].default_value = Euler(backup["rotation"], "XYZ")
    del world[BACKUP_KEY]
