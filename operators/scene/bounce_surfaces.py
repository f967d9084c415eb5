"""Light from every surface: the other objects of an interreflected bake pass light on too.

:func:`gather` turns each visible shadow-casting mesh object that is not baked into a
*bounce-only* part: its evaluated geometry and material albedo join the bake as extra nodes —
traced, bounced, never written — unless the planner's bound
(:func:`prt_addon.planning.bounce_bound`) shows it cannot send the receivers a share of light
above the bake's tolerance; then it stays a blocker and the plan says so. Instances — collection,
geometry-nodes, particle, vertex — reflect too, each where it is placed (with its object's
material colors), up to :data:`MAX_INSTANCE_PARTS`; non-mesh objects only block light.

:func:`refine_parts` adds bounce nodes where a surface is coarser than the receivers' own
detail (:mod:`prt_addon.refine`), within a node budget, so a 4-vertex floor passes on the
contact shadow under the object standing on it.
"""

from __future__ import annotations

import numpy as np

from ...prt_addon import planning, refine
from ..reporting import PlanNote
from . import albedo as albedo_mod
from .geometry import MeshArrays, evaluated_mesh, shading_nodes, to_world

BUDGET_FACTOR = 2  # bounce nodes added by refinement: at most this × the receivers' nodes …
MIN_BUDGET = 20_000  # … or this many, whichever is more


def _surface(obj, depsgraph, notes) -> tuple | None:
    try:
        sources = albedo_mod.sources_for(obj)
        arrays = evaluated_mesh(obj, depsgraph, with_uv=any(s.kind == "image" for s in sources),
                                colors=albedo_mod.needed_attributes(sources))
    except RuntimeError:
        return None  # no geometry (an empty text, a curve with no extrusion)
    if not arrays.tris.size:
        return None
    split = shading_nodes(arrays)
    if split is not None:
        arrays = split.node_arrays(arrays)
    return arrays, albedo_mod.vertex_albedo(obj, arrays, sources, notes)


MAX_INSTANCE_PARTS = 512  # instances beyond this many only block light (said in the plan)


def _instance_surfaces(source, notes):
    """One bounce part per placed instance of ``source``: its geometry where the instance is, its
    object's material colors (textures and color attributes are read for objects, not instances)."""
    material_obj = source.objects[-1]
    sources = [s if s.kind == "constant" else albedo_mod.AlbedoSource("constant", s.color)
               for s in albedo_mod.sources_for(material_obj)]
    for i, (local, matrix, _) in enumerate(source.placed):
        arrays = to_world(local, matrix)
        split = shading_nodes(arrays)
        if split is not None:
            arrays = split.node_arrays(arrays)
        yield f"{source.name} #{i + 1}", arrays, albedo_mod.vertex_albedo(material_obj, arrays, sources, notes)


def _candidates(source, depsgraph, notes):
    """The bounce parts a shadow-casting source could become: the object itself, or its instances."""
    obj = source.objects[0]
    if len(source.objects) == 1 and source.name == obj.name:
        if obj.type != "MESH":
            return []
        found = _surface(obj, depsgraph, notes)
        return [] if found is None else [(obj.name, *found)]
    return list(_instance_surfaces(source, notes))


def gather(context, depsgraph, receiver_parts, sources, tolerance: float, notes: list):
    """→ ``(bounce parts [(name, MeshArrays, albedo)], the sources that stay blockers only)``."""
    points = np.concatenate([p.verts for p in receiver_parts])
    surfaces, blockers = [], []
    for source in sources:
        candidates = _candidates(source, depsgraph, notes)
        if len(candidates) > 1 and len(surfaces) + len(candidates) > MAX_INSTANCE_PARTS:
            notes.append(f"{source.name}: {len(candidates)} instances, more than the bake follows "
                         f"({MAX_INSTANCE_PARTS}): blockers only")
            candidates = []
        kept = []
        for name, arrays, rho in candidates:
            bound = planning.bounce_bound(points, arrays.verts, float(rho.max()) if rho.size else 0.0)
            if bound >= tolerance:
                kept.append((name, arrays, rho, bound))
        if not kept:
            if candidates:
                notes.append(PlanNote(f"{source.name}: too small, far or dark to bounce light onto the baked "
                                      "objects, blocker only"))
            blockers.append(source)
            continue
        if len(kept) < len(candidates):  # the rest of its instances keep blocking light
            blockers.append(_without(source, {n for n, *_ in kept}))
        top = max(b for *_, b in kept)
        count = f" ({len(kept)} instances)" if len(candidates) > 1 else ""
        notes.append(PlanNote(f"{source.name}: bounces light onto the baked objects (≤ {100 * top:.2g}% of the "
                              f"sky's), not baked itself{count}"))
        surfaces += [(n, a, r) for n, a, r, _ in kept]
    return surfaces, blockers


def _without(source, kept_names):
    """``source`` with only the instances that were not kept as bounce parts (they still block)."""
    from .occluders import OccluderSource

    rest = [(t, p) for i, (t, p) in enumerate(zip(source.triangles, source.placed))
            if f"{source.name} #{i + 1}" not in kept_names]
    return OccluderSource(source.name, [t for t, _ in rest], source.objects, [p for _, p in rest])


def refine_parts(parts, albedos, stored, names, notes: list, texel_side: float = np.inf):
    """Every part with bounce nodes where it is coarser than the receivers' detail — their edges,
    or the texels of a texel receiver (``texel_side``: its texels gather the bounce light its own
    vertices carry, so a 4-vertex floor baked per texel needs nodes at its texels' spacing too);
    the first rows of each part stay its own nodes."""
    receivers = parts[:len(stored)]
    target = refine.target_edge(np.concatenate([refine.edge_lengths(p.verts, p.tris).ravel() for p in receivers]))
    target = min(target, refine.TEXEL_FACTOR * texel_side)
    budget = max(MIN_BUDGET, BUDGET_FACTOR * sum(stored))
    every = np.concatenate([p.verts for p in receivers])
    near = (every.min(axis=0), every.max(axis=0))  # spacing grows with the distance from them
    counts = [refine.subdivisions(p.verts, p.tris, target, budget, near) for p in parts]
    total = sum(refine.new_nodes(n) for n in counts)
    if total > budget:  # share the budget in proportion
        counts = [refine.subdivisions(p.verts, p.tris, target, budget * 0.9 * refine.new_nodes(n) / total, near)
                  for p, n in zip(parts, counts)]
    out_parts, out_albedo = [], []
    for i, (part, n) in enumerate(zip(parts, counts)):
        rho = albedos[i] if albedos else None
        if n.size and n.max() > 1:  # (a part of loose vertices has no triangles to refine)
            v, t, nrm, rho = refine.refine(part.verts, part.tris, part.normals, rho, n)
            added = v.shape[0] - part.verts.shape[0]
            notes.append(PlanNote(f"{names[i]}: {added:,} bounce nodes added (its triangles refined to edges ≤ "
                                  f"{target:.3g} near the baked objects, their detail; coarser with distance)"))
            part = MeshArrays(part.obj, v, t, nrm, np.zeros(len(t), np.int64))
        out_parts.append(part)
        if rho is not None:
            out_albedo.append(rho)
    return out_parts, out_albedo

