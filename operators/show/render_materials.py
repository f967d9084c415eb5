"""Wire the "PRT Shading" node group into baked objects' materials — on copies — and back.

The copies keep the user's material whole (its node tree is copied) and add the group and an
Emission shader in front of the Material Output. The group's Albedo input is linked to
whatever feeds the material's base colour (an image texture, a colour attribute, a node
chain), so textures show in mono renders. See :mod:`.originals` for how the originals are kept.
"""

from __future__ import annotations

import bpy

from .. import guard, kinds
from ..compat import ensure_node_tree
from ..scene.albedo import surface_color_socket
from ..store.originals import ORIGINAL_KEY, is_prt_copy, mark_copy, original_of
from ..store.texel_images import is_baked_any

NODE_NAME = "PRT Shading"
SOURCE_NODE_NAME = "PRT Texels"
APPENDED_KEY = "prt_appended"
DEFAULT_ALBEDO = (0.8, 0.8, 0.8, 1.0)


def _link_albedo(tree, node) -> None:
    """Albedo ← the material's base-colour source (linked), or its constant colour."""
    socket = surface_color_socket(tree)
    if socket is None:
        node.inputs["Albedo"].default_value = DEFAULT_ALBEDO
    elif socket.is_linked:
        tree.links.new(socket.links[0].from_socket, node.inputs["Albedo"])
    else:
        node.inputs["Albedo"].default_value = tuple(socket.default_value)


def _link_source(tree, node, source) -> None:
    """The texel source group's node in front of ``node`` (made once), every tile linked."""
    src = tree.nodes.get(SOURCE_NODE_NAME)
    if src is None:
        src = tree.nodes.new("ShaderNodeGroup")
        src.name = src.label = SOURCE_NODE_NAME
        src.location = (node.location.x - 250, node.location.y - 200)
    src.node_tree = source
    for out in src.outputs:
        if out.name in node.inputs:
            tree.links.new(out, node.inputs[out.name])


def _wire(material, group, source=None) -> None:
    tree = ensure_node_tree(material)
    outs = [n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial"]
    out = next((n for n in outs if n.is_active_output), outs[0] if outs else None)
    if out is None:
        out = tree.nodes.new("ShaderNodeOutputMaterial")
    node = tree.nodes.new("ShaderNodeGroup")
    node.node_tree = group
    node.name = node.label = NODE_NAME
    _link_albedo(tree, node)
    node.location = (out.location.x - 400, out.location.y - 300)
    emission = tree.nodes.new("ShaderNodeEmission")
    emission.name = emission.label = "PRT Emission"
    emission.inputs["Strength"].default_value = 1.0
    emission.location = (out.location.x - 200, out.location.y - 300)
    tree.links.new(node.outputs["Color"], emission.inputs["Color"])
    tree.links.new(emission.outputs["Emission"], out.inputs["Surface"])
    if source is not None:
        _link_source(tree, node, source)


def _shown(obj) -> tuple:
    """``(kind, meta, problem)`` of the bake ``obj`` shows, its metadata read once: ``problem`` is
    why it cannot be shown in renders (damaged, incomplete), or None."""
    try:
        kind, meta = kinds.shown(obj)
    except ValueError as exc:  # damaged or foreign metadata
        return None, None, str(exc)
    if kind is None:
        return None, None, "not baked"
    return kind, meta, kind.storage.problem(obj.data)


def shown_problem(obj) -> str | None:
    """Why the bake ``obj`` shows cannot be shown in renders (damaged, incomplete), or None."""
    return _shown(obj)[2]


def linked_problem(obj) -> str | None:
    if obj.library is not None or obj.data.library is not None or obj.override_library is not None:
        return (f"'{obj.name}' uses linked library data: PRT shading would change the library's "
                "materials. Make it local (Object › Library Override › Make, or Object › Relations › "
                "Make Local) first")
    return None


def assign(obj, reports: list) -> bool:
    """Give ``obj`` PRT copies of its materials (or a new PRT material); False if not baked."""
    if not is_baked_any(obj):
        return False
    problem = linked_problem(obj)
    kind, meta, shown = _shown(obj) if problem is None else (None, None, None)
    if shown is not None:
        problem = shown if shown.startswith("'") else f"'{obj.name}': {shown}"
    if problem:
        reports.append(problem)
        return False
    guard.keep(obj)
    group, source = kind.storage.render_groups(obj, meta, kind.transfer, reports)
    if not obj.material_slots:
        mat = bpy.data.materials.new(f"PRT Display {obj.name}")
        mark_copy(mat, None)
        mat[APPENDED_KEY] = True  # the object had no slot: restore removes the slot again
        _wire(mat, group, source)
        obj.data.materials.append(mat)
    for slot in obj.material_slots:
        original = slot.material
        if is_prt_copy(original):
            if not _shows(original, group, source):  # a copy of another object's bake, assigned here
                _repoint(obj, slot, group, source)
            continue
        slot.material = _wired_copy(obj, original, group, source)
    _apply_transfer(obj, kind, meta)
    return True


def _apply_transfer(obj, kind, meta) -> None:
    """The shown bake's per-material inputs on its PRT copies' group nodes (a glossy bake: lobe and
    weights) and what renders read under the current light besides the bake (its display stream)."""
    from .light_state import current_light

    for index, slot in enumerate(obj.material_slots):
        tree = slot.material.node_tree if is_prt_copy(slot.material) else None
        node = tree.nodes.get(NODE_NAME) if tree is not None else None
        if node is not None and node.node_tree is not None:
            kind.transfer.set_render_inputs(node, meta, index)
    light = current_light(bpy.context.scene)
    if light is not None:
        kind.transfer.write_render_stream(obj, light)


def _wired_copy(obj, original, group, source):
    """A PRT copy of the user's ``original`` (a new material for an empty slot), wired."""
    if original is None:
        copy = bpy.data.materials.new(f"PRT Display {obj.name}")
    else:
        copy = original.copy()
        copy.name = f"{original.name} PRT"
    mark_copy(copy, original)
    _wire(copy, group, source)
    return copy


def rewire(obj, reports: list) -> int:
    """Point ``obj``'s PRT copies at the group of its current bake (after a re-bake)."""
    copies = [s.material for s in obj.material_slots if is_prt_copy(s.material)]
    if not copies or not is_baked_any(obj):
        return 0
    guard.keep(*copies)
    kind, meta = kinds.shown(obj)
    group, source = kind.storage.render_groups(obj, meta, kind.transfer, reports)
    for mat in copies:
        _point(mat, group, source)
    _apply_transfer(obj, kind, meta)
    return len(copies)


def _shows(mat, group, source) -> bool:
    """Is PRT copy ``mat`` wired to this layout group and texel source (None: a vertex bake)?"""
    nodes = mat.node_tree.nodes if mat.node_tree else {}
    node, src = nodes.get(NODE_NAME), nodes.get(SOURCE_NODE_NAME)
    return (node is not None and node.node_tree is group
            and (src.node_tree is source if src is not None else source is None))


def _point(mat, group, source) -> None:
    """Re-point PRT copy ``mat`` at ``group`` and ``source`` in place."""
    node = mat.node_tree.nodes.get(NODE_NAME) if mat.node_tree else None
    if node is None:
        return
    if node.node_tree is not group:
        node.node_tree = group
        _link_albedo(mat.node_tree, node)
    if source is not None:
        _link_source(mat.node_tree, node, source)
    elif mat.node_tree.nodes.get(SOURCE_NODE_NAME) is not None:
        mat.node_tree.nodes.remove(mat.node_tree.nodes[SOURCE_NODE_NAME])  # now shows a vertex bake


def _repoint(obj, slot, group, source) -> None:
    """A PRT copy that shows another bake: re-pointed when only this slot uses it, else this slot
    gets its own copy of the user's original (the other objects keep theirs)."""
    mat = slot.material
    if guard.users(mat) <= 1:
        guard.keep(mat)
        _point(mat, group, source)
        return
    copy = _wired_copy(obj, original_of(mat), group, source)
    if APPENDED_KEY in mat:
        copy[APPENDED_KEY] = mat[APPENDED_KEY]
    slot.material = copy


def remove(obj, reports: list | None = None) -> bool:
    """Restore the original materials of ``obj`` and delete unused PRT copies; a slot whose
    original was deleted meanwhile is left empty, and ``reports`` says so."""
    changed = False
    if has_prt_shading(obj):
        guard.keep(obj)
    for index in reversed(range(len(obj.material_slots))):
        slot = obj.material_slots[index]
        mat = slot.material
        if not is_prt_copy(mat):
            continue
        original = original_of(mat)
        if original is None and ORIGINAL_KEY in mat and reports is not None:
            reports.append(f"'{obj.name}': slot {index + 1} held '{mat.name}', whose original material was "
                           "deleted: the slot is left empty (assign a material to it)")
        if mat.get(APPENDED_KEY) and slot.link == "DATA":
            obj.data.materials.pop(index=index)
        else:
            slot.material = original  # None for a slot that was empty
        if guard.users(mat) == 0:
            guard.remove(mat)
        changed = True
    return changed


def has_prt_shading(obj) -> bool:
    return any(is_prt_copy(s.material) for s in obj.material_slots)


def in_use() -> dict:
    """What PRT Bake has changed in this file and can give back: objects with PRT material
    copies, Worlds turned by *Rotate World*."""
    from .world_sync import BACKUP_KEY

    return {"objects": [o for o in bpy.data.objects if o.type == "MESH" and o.library is None
                        and has_prt_shading(o)],
            "worlds": [w for w in bpy.data.worlds if BACKUP_KEY in w]}


def restore_everything(reports: list | None = None) -> tuple:
    """Every object's original materials and every World as it was → (objects, worlds) restored."""
    from .world_sync import restore_world

    used = in_use()
    for scene in bpy.data.scenes:
        if getattr(scene, "prt", None) is not None and scene.prt.sync_world:
            guard.keep_property(scene.prt, "sync_world")
            scene.prt["sync_world"] = False  # no update callback: the World is restored below
    n_obj = sum(1 for o in used["objects"] if remove(o, reports))
    n_world = sum(1 for w in used["worlds"] if restore_world(w))
    return n_obj, n_world
