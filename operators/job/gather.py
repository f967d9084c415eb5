"""The receivers of a bake checked, fixed and read into one :class:`.bake_job.BakeJob`.

:func:`check_and_gather` refuses what cannot be baked as it is before anything changes, applies
the fixes the settings ask for (:mod:`.fixes`), picks each receiver's kind (per vertex, per face
corner, per texel: :mod:`..kinds`) and reads the evaluated scene — receivers, occluders, bounce
surfaces, albedo, glossy lobes, the freshness record — into arrays.
"""

from __future__ import annotations

import itertools

import numpy as np

from ...prt_addon import packing, planning, sh, target_choice
from ...prt_addon.settings import BakeSettings, gathers_bounces
from .. import kinds
from ..reporting import PlanNote
from ..scene import albedo as albedo_mod
from ..scene import bounce_surfaces, texel_points
from ..scene.geometry import (
    SceneDataError,
    check_receiver,
    check_topology,
    evaluated_mesh,
    mesh_users,
    shading_nodes,
    shared_mesh_message,
    subdivision_notes,
)
from ..scene.occluders import occluder_sources
from ..store import freshness
from ..store.vertex_attributes import check_writable
from .bake_job import BakeJob
from .fixes import apply_problem, apply_topology_modifiers, make_single_user


def _receivers(objects, notes, depsgraph) -> list:
    """The selected meshes with faces to bake; the rest skipped with a note (they still cast
    shadows, and an instancer's instances too). A mesh without vertices is refused later
    (:func:`check_receiver`: a mistake, not an instancer)."""
    receivers = list(dict.fromkeys(objects))  # the same object named twice is one receiver
    if not receivers:
        raise SceneDataError("nothing selected: select the mesh objects to bake")
    meshes = []
    for o in receivers:
        if o.type != "MESH":
            notes.append(f"skipped '{o.name}' ({o.type.lower()}): only meshes hold baked attributes")
        elif o.data.vertices and (not o.data.polygons or not o.evaluated_get(depsgraph).data.polygons):
            notes.append(f"skipped '{o.name}': its {'evaluated ' if o.data.polygons else ''}mesh has no faces "
                         "(an instancer, points or loose vertices): nothing to bake on it")
        else:
            meshes.append(o)
    if not meshes:
        raise SceneDataError("nothing to bake among the selected objects: " + "; ".join(notes))
    return meshes


def check_receivers(context, meshes, cfg: BakeSettings, texel_names=None) -> list:
    """Refuse what cannot be baked as it is (nothing changed); returns the fixes to apply.
    ``texel_names``: the receivers stored per texel (default: all when Store In is Texels)."""
    import bpy

    users = mesh_users(bpy.data.objects)
    depsgraph = context.evaluated_depsgraph_get()
    fixes = []
    names = packing.attribute_names(sh.sh_count(cfg.degree), gathers_bounces(cfg))
    if texel_names is None:
        texel_names = kinds.fixed_texel_receivers(cfg, meshes, []) or set()
    transfer = kinds.transfer(cfg.mode)
    for o in meshes:
        check_receiver(o)
        evaluated = len(o.evaluated_get(depsgraph).data.vertices)
        transfer.check_compression(o.name, evaluated, (cfg.glossy_clusters, cfg.glossy_basis))
        shared = shared_mesh_message(o, users, meshes)
        if shared and not cfg.single_user:
            raise SceneDataError(f"'{o.name}': {shared}")
        if shared:
            fixes.append((make_single_user, o))
        if o.name in texel_names:  # the image follows the evaluated mesh: modifiers stay, attributes untouched
            texel_points.check_target(o, cfg, cfg.degree, transfer.texel_extra_floats(cfg))
            continue
        if evaluated != len(o.data.vertices):
            if not cfg.apply_modifiers:
                check_topology(o, evaluated)
            problem = apply_problem(o)
            if problem:
                raise SceneDataError(problem)
            fixes.append((_applier(depsgraph), o))
        check_writable(o.data, names)
    return fixes


def _applier(depsgraph):
    def apply_modifiers(obj):
        apply_topology_modifiers(obj, depsgraph)
    return apply_modifiers


def check_and_gather(context, objects, cfg: BakeSettings, *, dry_run: bool = False) -> BakeJob:
    """Validate the receivers, apply the fixes the settings ask for (not in a ``dry_run``,
    which changes nothing and reads what would be baked), read the evaluated scene."""
    notes: list = []
    meshes = _receivers(objects, notes, context.evaluated_depsgraph_get())
    texel_names = _texel_receivers(context, meshes, cfg, notes)
    for fix, obj in check_receivers(context, meshes, cfg, texel_names):
        if not dry_run:
            fix(obj)
        done = "made single-user" if fix is make_single_user else "modifiers applied"
        notes.append(f"'{obj.name}': {'would be ' if dry_run else ''}{done}")
    depsgraph = context.evaluated_depsgraph_get()
    interreflected = gathers_bounces(cfg)
    gloss = kinds.transfer(cfg.mode).material_lobes(meshes, cfg, notes)
    parts, albedos, nodes, targets = [], [], [], []
    for i, o in enumerate(meshes):
        notes += subdivision_notes(o, texels=o.name in texel_names)
        weights = [g.diffuse_weight for g in gloss[i]] if gloss else None  # a glossy material's diffuse share
        if o.name in texel_names:
            part, target, rho = _texel_receiver(o, depsgraph, cfg, notes, weights)
            parts.append(part)
            nodes.append(None)
            targets.append(target)
            if interreflected:
                albedos.append(rho)
            continue
        targets.append(None)
        sources = albedo_mod.sources_for(o) if interreflected else []
        arrays = evaluated_mesh(o, depsgraph, with_uv=any(s.kind == "image" for s in sources),
                                colors=albedo_mod.needed_attributes(sources))
        if not (dry_run and cfg.apply_modifiers):
            check_topology(o, arrays.verts.shape[0])
        split = shading_nodes(arrays)  # hard edges: one bake node per (vertex, corner normal)
        if split is not None and split.loop_node.size != len(o.data.loops) and not dry_run:
            raise SceneDataError(f"'{o.name}': its modifiers change the face corners ({len(o.data.loops)} → "
                                 f"{split.loop_node.size}), where its hard edges are stored; apply or disable "
                                 "them (e.g. Triangulate) to bake it")
        nodes.append(split)
        arrays = split.node_arrays(arrays) if split is not None else arrays
        parts.append(arrays)
        if interreflected:  # a glossy object reflects diffusely its base colour's dielectric share
            albedos.append(albedo_mod.vertex_albedo(o, arrays, sources, notes, weights))
    occ = occluder_sources(context, depsgraph, meshes, cfg.occluders) if cfg.mode != "UNSHADOWED" else []
    depends = _depends(meshes, occ, depsgraph, cfg.occluders == "VISIBLE" and cfg.mode != "UNSHADOWED")
    names = [o.name for o in meshes]
    stored = [p.verts.shape[0] for p in parts]
    if interreflected:  # every visible surface reflects: the others join as bounce-only nodes
        surfaces, occ = bounce_surfaces.gather(context, depsgraph, parts, occ, cfg.tolerance, notes)
        for name, arrays, rho in surfaces:
            names.append(name)
            parts.append(arrays)
            albedos.append(rho)
        sides = [float(np.median(t.scale)) for t in targets if t is not None and t.scale.size]
        parts, albedos = bounce_surfaces.refine_parts(parts, albedos, stored, names, notes,
                                                      min(sides, default=np.inf))
    offsets = list(np.cumsum([0] + [p.verts.shape[0] for p in parts])[:-1])
    receivers = [planning.Receiver(n, p.verts, p.tris, p.normals, albedos[i] if albedos else None,
                                   bounce_only=i >= len(meshes)) for i, (n, p) in enumerate(zip(names, parts))]
    scale = None  # texel points: a texel's side; vertices: their edges (0 here); bounce parts have none
    if any(targets):
        scale = np.concatenate([np.zeros(p.verts.shape[0]) if t is None else  # bounce nodes after the points
                                np.r_[np.zeros(t.first), t.scale, np.zeros(p.verts.shape[0] - t.first - t.points.P)]
                                for p, t in itertools.zip_longest(parts, targets)])
    return BakeJob(meshes, offsets, np.concatenate([p.verts for p in parts]),
                   np.concatenate([p.tris + off for p, off in zip(parts, offsets)]),
                   np.concatenate([p.normals for p in parts]),
                   np.concatenate(albedos) if albedos else np.zeros((0, 3)), receivers, occ,
                   depends, notes, nodes=nodes, stored=stored, targets=targets, scale=scale,
                   gloss=gloss, compression=(cfg.glossy_clusters, cfg.glossy_basis),
                   kinds=[kinds.for_receiver(cfg.mode, n, t) for n, t in zip(nodes, targets)])


def _texel_receivers(context, meshes, cfg: BakeSettings, notes: list) -> set:
    """The names of the receivers stored per texel: all, none, or (Store In: Auto) those whose
    faces are too large for the shadow detail the other objects cast on them
    (:mod:`prt_addon.target_choice`; each choice is said in the plan)."""
    fixed = kinds.fixed_texel_receivers(cfg, meshes, notes)
    if fixed is not None:
        return fixed
    if cfg.mode == "UNSHADOWED":
        notes.append(PlanNote("Store In Auto: an unshadowed bake has no shadows to resolve: vertices"))
        return set()
    depsgraph = context.evaluated_depsgraph_get()
    arrays = {o.name: evaluated_mesh(o, depsgraph) for o in meshes}
    sources = occluder_sources(context, depsgraph, meshes, cfg.occluders)
    chosen = set()
    for o in meshes:
        mine = arrays[o.name]
        others = [t.reshape(-1, 3) for s in sources for t in s.triangles if len(t)]
        others += [a.verts for n, a in arrays.items() if n != o.name]
        points = target_choice.thinned(np.concatenate(others)) if others else np.zeros((0, 3))
        choice = target_choice.choose(mine.verts, mine.tris, points)
        note = choice.reason(f"'{o.name}'")
        if choice.texels and not o.data.uv_layers:
            note += "; it has no UV map, so vertices (Add Lightmap UV makes one)"
        elif choice.texels:
            chosen.add(o.name)
        notes.append(PlanNote(note))
    return chosen


def _texel_receiver(obj, depsgraph, cfg: BakeSettings, notes: list, slot_weights=None) -> tuple:
    """A receiver baked per texel: ``(its part — vertices, then the texel points —, its
    TexelTarget, the albedo of every row or None)``. Interreflected, the vertices carry the
    bounce solution and each point gathers from it; a point's albedo is its triangle's corner
    albedo interpolated (``slot_weights``: a glossy material's diffuse share per slot)."""
    uv_map = texel_points.uv_map_name(obj, cfg.uv_map)
    sources = albedo_mod.sources_for(obj) if gathers_bounces(cfg) else []
    with texel_points.render_levels(obj, depsgraph):
        arrays = evaluated_mesh(obj, depsgraph, with_uv=any(s.kind == "image" for s in sources),
                                colors=albedo_mod.needed_attributes(sources), texel_uv=uv_map)
    part, target = texel_points.texel_part(arrays, uv_map, cfg.resolution)
    notes += texel_points.notes_for(obj, target)
    if not gathers_bounces(cfg):
        return part, target, None
    corner = albedo_mod.corner_albedo(obj, arrays, sources, notes, slot_weights)
    pts = target.points
    at_points = np.clip(np.einsum("pk,pkc->pc", pts.bary, corner[pts.tri]), 0.0, 1.0)
    return part, target, np.concatenate([albedo_mod.vertex_albedo(obj, arrays, sources, notes, slot_weights),
                                         at_points])


def _depends(meshes, sources, depsgraph, every_caster: bool) -> list:
    """Each receiver's stale-bake record, taken before baking; the shadow-casting state is
    every source's objects and every receiver (one digest for the whole bake), and the receiver's
    own name in it (``own``: its entry is not a caster of its own, whatever it is renamed to).
    ``every_caster``: the sources are every object that blocks light (so one appearing later is news)."""
    casting = {o.name_full: o for s in sources for o in s.objects}
    casting.update({o.name_full: o for o in meshes})
    names = sorted(casting)  # parallel lists: ID-property keys could not hold every object name
    shared = {"casting_names": names, "casting_complete": every_caster,
              "casting_digests": [freshness.object_digest(casting[n], depsgraph) for n in names]}
    return [{"matrix": freshness.matrix_list(o), "geometry": freshness.geometry_digest(o.evaluated_get(depsgraph)),
             "world": freshness.world_moments(o, depsgraph), "own": o.name_full, **shared} for o in meshes]


