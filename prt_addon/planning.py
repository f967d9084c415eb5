"""The bake planner: compute, per object and per vertex, only what the scene can show.

Proofs, not guesses — everything skipped is exactly what a full bake would give:

* **Unoccludable vertices.** A ray leaves vertex ``p`` (normal ``n``) from ``p + ε n`` into the
  upper hemisphere, so its height ``(x − p)·n`` only grows from ``ε``. Geometry whose height
  above the tangent plane is below ``ε/2`` everywhere can never be hit. Other objects are
  bounded by their box corners, tested first; the vertex's own geometry point by point
  (:mod:`.tangent_proof`: a closed convex mesh at once, otherwise a tree descent tried on a
  sample first and skipped, saying so, when it would cost more rays than it saves). A vertex
  below all of them is *proven unoccluded*: its shadowed transport is the analytic unshadowed
  one, 0 rays. A convex object alone is proven everywhere.
* **Occluders.** An object that lies below the tangent plane of every receiver vertex it
  could shadow is left out of the ray-tracing scene.
* **Interreflection** needs albedo > 0 and occlusion to bounce from; otherwise 0 bounces. A
  glossy bake with bounced light (:mod:`.glossy_bounce`) the same: without both it runs no
  bounce pass (:attr:`Plan.bounce_possible`).
  With occlusion, the bake bounces until a bounce adds less than a tolerance tied to the
  target error (``target/4``, or the caller's tolerance if smaller) and reports how many it took.
* **Degree.** The shading of an unoccluded vertex has band energies ``A_l² Σ_m |L_lm|²``
  (Funk–Hecke); shadows add energy to every band, so for shadowed bakes the fall-off envelope
  ``max(A_l, A_{l−1})`` is used. The smallest degree whose discarded relative energy (RMS
  over all normals) is below the target is chosen: a constant world needs L = 0.
* **Samples** from the target error and the pilot noise (:mod:`.estimate`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import raytrace, sh, tangent_proof, transport
from .bake_input import BakeInput
from .settings import DEFAULTS

# proof work units (box or point tests of :mod:`.tangent_proof`) that cost as much time as one
# traced ray: bench/bench_planner.py prints the measured ratio (0.6–1.3 here)
WORK_PER_RAY = 1.0
PROOF_SAMPLE = 256  # vertices the proof is tried on first, to predict its cost and savings
NAMED_SHADOWERS = 8  # names per object in the plan (the rest are counted)


@dataclass
class Receiver:
    name: str
    verts: np.ndarray  # (V, 3) world space
    tris: np.ndarray  # (T, 3)
    normals: np.ndarray | None = None
    albedo: np.ndarray | None = None  # (V, 3) for interreflection
    bounce_only: bool = False  # a surface that only passes light on (not stored)


@dataclass
class Occluder:
    name: str
    triangles: np.ndarray  # (M, 3, 3) world space


@dataclass
class ObjectPlan:
    name: str
    vertices: int
    proven: int  # vertices proven unoccluded (0 rays)
    occluders: list  # names of other objects that can shadow it
    reasons: list = field(default_factory=list)


@dataclass
class Plan:
    mode: str
    degree: int
    samples: int
    tolerance: float
    objects: list
    traced: np.ndarray  # global vertex indices that need rays
    occluders: list  # names of occluder-only objects kept in the ray scene
    dropped_occluders: list
    bounce_possible: bool
    notes: list = field(default_factory=list)

    @property
    def rays(self) -> int:
        return 0 if self.mode == "UNSHADOWED" else int(self.traced.size) * self.samples

    def explain(self, limit: int | None = None) -> str:
        """The plan in words: one line per object — or, past ``limit`` objects, the first
        ``limit`` lines and a summary of the rest (each object keeps its own lines in its log)."""
        lines = [f"Plan: {self.mode.lower()}, degree {self.degree}, {self.samples} samples, "
                 f"{self.rays:,} rays"]
        shown = self.objects if limit is None else self.objects[:limit]
        lines += [f"{o.name}: " + "; ".join(o.reasons) for o in shown]
        rest = self.objects[len(shown):]
        if rest:
            exact = sum(o.proven == o.vertices for o in rest)
            none = sum(o.proven == 0 for o in rest)
            lines.append(f"… and {len(rest):,} more objects: {exact:,} exact with 0 rays, {len(rest) - exact - none:,} "
                         f"partly and {none:,} fully traced (each object's own lines: Last Bake › Copy Log to Text)")
        if self.dropped_occluders:
            dropped = self.dropped_occluders if limit is None else self.dropped_occluders[:limit]
            more = len(self.dropped_occluders) - len(dropped)
            lines.append("left out as occluders (cannot shadow any receiver): " + ", ".join(dropped)
                         + (f" and {more:,} more" if more else ""))
        lines += self.notes
        return "\n".join(lines)


def _box_corners(points):
    lo, hi = points.min(axis=0), points.max(axis=0)
    return np.array([[(lo, hi)[i >> k & 1][k] for k in range(3)] for i in range(8)])


def _needed_occluders(corners, points, normals, eps, chunk: int = 4096) -> np.ndarray:
    """Bool per occluder-only object (corners (M, 8, 3)): is a box corner ≥ ``eps`` above the
    tangent plane of some vertex? (Exact for the box; the ray scene keeps those.)"""
    M = corners.shape[0]
    needed = np.zeros(M, bool)
    flat = corners.reshape(-1, 3).T
    for a in range(0, points.shape[0], chunk):
        n, p, e = normals[a:a + chunk], points[a:a + chunk], eps[a:a + chunk]
        h = n @ flat - np.einsum("ij,ij->i", p, n)[:, None]
        needed |= (h >= e[:, None]).reshape(-1, M, 8).any(axis=(0, 2))
    return needed


def choose_degree(light, target: float, shadowed: bool, max_degree: int = 8) -> tuple[int, list]:
    """Smallest degree whose truncated shading energy is ≤ target² of the total; also the curve."""
    light = np.asarray(light, np.float64)
    L_light = sh.degree_of_count(light.shape[0])
    A = np.abs(sh.diffuse_transfer_zonal(L_light))
    if shadowed:
        A = np.maximum(A, np.r_[A[0], A[:-1]])
    band = sh.band_of(L_light)
    energy = np.array([A[l] ** 2 * np.sum(light[band == l] ** 2) for l in range(L_light + 1)])
    total = energy.sum()
    if total <= 0:
        return 0, [0.0] * (L_light + 1)
    tail = [math.sqrt(max(energy[l + 1:].sum(), 0.0) / total) for l in range(L_light + 1)]
    for L in range(min(max_degree, L_light) + 1):
        if tail[L] <= target:
            return L, tail
    return min(max_degree, L_light), tail


@dataclass
class _Prepared:
    r: Receiver
    verts: np.ndarray
    tris: np.ndarray
    n: np.ndarray
    valid: np.ndarray
    eps: np.ndarray  # own geometry lower than this above a vertex's tangent plane cannot be hit
    reach: np.ndarray  # other objects' geometry higher than this (< 0: touching counts) may block
    used: np.ndarray
    offset: int


def _contact_inputs(receivers, occluders, inputs):
    """The bake's derived inputs, for their contacts (:mod:`.contacts`): the bake's own, or built
    from the receivers (one part each) and occluders when the plan is made without them."""
    if inputs is not None:
        return inputs
    verts = [np.asarray(r.verts, np.float64).reshape(-1, 3) for r in receivers]
    offsets = np.cumsum([0] + [v.shape[0] for v in verts])
    tris = [np.asarray(r.tris, np.int64).reshape(-1, 3) + o for r, o in zip(receivers, offsets)]
    occ = [np.asarray(o.triangles, np.float64).reshape(-1, 3, 3) for o in occluders]
    parts = np.repeat(np.arange(len(verts)), np.diff(offsets))
    return BakeInput.build(np.concatenate(verts) if verts else np.zeros((0, 3)),
                           np.concatenate(tris) if tris else np.zeros((0, 3), np.int64),
                           occluders=np.concatenate(occ) if occ else None, parts=parts)


def _prepare(r: Receiver, offset: int, inputs=None, contact_inputs=None) -> _Prepared:
    verts = np.asarray(r.verts, np.float64)
    tris = np.asarray(r.tris, np.int64).reshape(-1, 3)
    rows = slice(offset, offset + verts.shape[0])
    if inputs is not None:  # the bake's derived inputs: this receiver's rows of them
        n, valid, scale = inputs.normals[rows], inputs.valid[rows], inputs.scale[rows]
    else:
        n, valid = transport.vertex_normals(verts, tris, r.normals)
        scale = raytrace.edge_scale(verts, tris)
    # half the smallest origin offset the tracer ever uses: its own geometry lower than that
    # cannot be hit by a ray leaving the vertex (so the proofs stay exact if it changes)
    eps = 0.5 * raytrace.min_offset(scale)
    # another object touching a vertex blocks rays at t = 0 (prt_addon.contacts): anything of it
    # not below the tangent plane by more than the contact radius reaches
    if contact_inputs is None:
        reach = eps
    else:
        touching = contact_inputs.contacts().has[rows]
        reach = np.where(touching, -2.0 * contact_inputs.radius[rows], eps)
    used = np.unique(tris) if tris.size else np.zeros(0, np.int64)
    return _Prepared(r, verts, tris, n, valid, eps, reach, used, offset)


def _own_proof(p: _Prepared, idx, samples: int):
    """Which valid vertices (``idx``) no part of their own object can occlude → (bool mask, or
    None when the proof was not run, and why). A closed convex mesh is proven at once (O(T log T));
    otherwise the proof is tried on :data:`PROOF_SAMPLE` vertices first and run in full only if
    its predicted work (in ray units) is below the rays it is predicted to save."""
    if idx.size == 0 or p.used.size == 0 or tangent_proof.closed_convex(p.verts, p.tris):
        return np.ones(idx.size, bool), None  # nothing to prove, or a convex body: nothing of it above
    tree = tangent_proof.Tree.build(p.verts[p.used])

    def free_of(rows, work=None):
        v = idx[rows]
        return ~tangent_proof.reaches(tree, p.verts[v], p.n[v], p.eps[v], work=work)

    tried = np.zeros(idx.size, bool)
    tried[::max(1, idx.size // PROOF_SAMPLE)] = True
    work = tangent_proof.Work()
    free = np.zeros(idx.size, bool)
    free[tried] = free_of(tried, work)
    cost = work.total / tried.sum() * idx.size / WORK_PER_RAY  # in rays
    saved = float(free[tried].mean()) * idx.size * samples
    if cost > saved:
        rays = idx.size * samples
        return None, (f"where it cannot shadow itself was not checked (checking would cost about "
                      f"{cost / rays:.0%} of the rays and save about {saved / rays:.0%})")
    free[~tried] = free_of(~tried)  # the sample's answers are kept, not proven again
    return free, None


def _shadowers(p: _Prepared, idx, others, owner: int):
    """Bool per valid vertex: another object's box reaches above its plane; and the names of the
    objects found doing so (a witness per vertex: the nearby ones, not necessarily all)."""
    tree, names = others
    if tree is None:
        return np.zeros(idx.size, bool), []
    found = tangent_proof.witnesses(tree, p.verts[idx], p.n[idx], p.reach[idx], owner=owner)
    ids = np.unique(found[found >= 0])
    return found != -3, [names[i] for i in ids]


def _plan_object(p: _Prepared, others, owner, occ, mode, bounce_tolerance, samples, bounces=0, reflecting=True):
    """One receiver's proofs → ``(ObjectPlan, local indices still traced, occluders needed)``."""
    idx = np.flatnonzero(p.valid)
    shadowed, shadowers = _shadowers(p, idx, others, owner)  # cheap: a few corners per object
    own = np.zeros(idx.size, bool)
    free, skipped = _own_proof(p, idx[~shadowed], samples)  # only where no other object reaches
    if free is not None:
        own[~shadowed] = free
    needed = set()
    if occ[0].size and idx.size:
        mask = _needed_occluders(occ[0], p.verts[idx], p.n[idx], p.reach[idx])
        needed = {name for name, m in zip(occ[1], mask) if m}
    proven = own & ~shadowed
    n_proven = int(proven.sum())
    reasons = [_proof_reason(idx.size, shadowed, free, skipped, shadowers)]
    if mode == "INTERREFLECTED":
        reasons.append(_bounce_reason(p, n_proven == idx.size, bounce_tolerance, bounces))
    elif mode == "GLOSSY" and reflecting and p.r.albedo is not None and not p.r.bounce_only:
        reasons.append("sees nothing: no bounced light to reflect" if n_proven == idx.size else
                       "reflects the light its surroundings bounce (kept where it adds more than "
                       f"{100 * bounce_tolerance:.2g}%)")
    return ObjectPlan(p.r.name, p.verts.shape[0], n_proven, shadowers, reasons), idx[~proven], needed


def _proof_reason(count, shadowed, free, skipped, shadowers) -> str:
    """The plan's line for one object's proofs, saying only what was tested."""
    n_proven = count - int(shadowed.sum()) - (0 if free is None else int((~free).sum()))
    n_proven = 0 if free is None else n_proven
    by = ""
    if shadowers:
        extra = len(shadowers) - NAMED_SHADOWERS
        by = "; shadowed by " + ", ".join(shadowers[:NAMED_SHADOWERS]) + (f" and {extra} more" if extra > 0 else "")
    if skipped:
        return f"{skipped}; every vertex traced{by}"
    if count == 0:
        return "no vertex with faces: nothing to trace"
    if n_proven == count:
        return ("nothing can shadow it (convex, no other object near): exact without rays" if not shadowers else
                "no vertex can be shadowed (nothing rises above any of its surfaces): exact without rays")
    parts = [f"{int(shadowed.sum()):,} within reach of other objects"] if shadowed.any() else []
    if free is not None and free.size:
        parts.append(f"{int((~free).sum()):,} of the rest within reach of its own geometry" if (~free).any()
                     else "no self-occlusion elsewhere")
    return (f"{n_proven:,} of {count:,} vertices cannot be shadowed (exact, no rays), {count - n_proven:,} "
            "traced ("
            + ", ".join(parts) + ")" + by)


def _bounce_reason(p: _Prepared, all_proven: bool, bounce_tolerance, bounces) -> str:
    rho = 0.0 if p.r.albedo is None else float(np.max(p.r.albedo)) if np.size(p.r.albedo) else 0.0
    if rho <= 0:
        return "albedo 0 → no bounces"
    if all_proven:
        return "nothing to bounce from → 0 bounces"
    until = f"bounces until a bounce adds < {100 * bounce_tolerance:.2g}%"
    return f"albedo up to {rho:.2g} → " + (f"exactly {bounces} bounce(s)" if bounces else until)


def _object_boxes(prepared, occluders):
    """One tree of every object's box corners (owner = the object's index) for the shadowing
    proofs, and the occluder-only objects' corners (M, 8, 3) with their names."""
    names, corners = [], []
    for p in prepared:
        if p.used.size:
            names.append(p.r.name)
            corners.append(_box_corners(p.verts[p.used]))
    occ_names, occ_corners = [], []
    for o in occluders:
        if len(o.triangles):
            occ_names.append(o.name)
            occ_corners.append(_box_corners(np.asarray(o.triangles).reshape(-1, 3)))
    every = corners + occ_corners
    tree = (tangent_proof.Tree.build(np.concatenate(every), np.repeat(np.arange(len(every)), 8))
            if every else None)
    occ = (np.array(occ_corners).reshape(-1, 8, 3), occ_names)
    return (tree, names + occ_names), occ


def make_plan(receivers, occluders=(), *, mode=DEFAULTS.mode, degree=DEFAULTS.degree, samples=DEFAULTS.samples,
              target_error=DEFAULTS.target_error,
              light=None, auto_degree=False, auto_samples=False, pilot=None, tolerance=None,
              inputs=None, bounces=0) -> Plan:
    """Analyse the scene and decide what to compute (see module doc).

    ``light``: coefficients (K, 3) at a high degree (for ``auto_degree``); ``pilot``: an
    optional callable ``(degree, traced) -> estimate.Prediction`` for ``auto_samples``;
    ``inputs``: the bake's :class:`~.bake_input.BakeInput` of all receivers in order (their
    normals and edge scales are read from it, not recomputed); ``bounces``: a fixed bounce
    count (0: until converged), as the bake will run it.
    """
    mode = mode.upper()
    notes = []
    bounce_tolerance = target_error / 4 if tolerance is None else min(tolerance, target_error / 4)
    if auto_degree and light is not None:
        degree, tail = choose_degree(light, target_error, mode != "UNSHADOWED")
        notes.append(f"degree {degree}: the lighting's energy beyond it is {100 * tail[degree]:.2g}% of the shading "
                     f"(target {100 * target_error:.2g}%)")
    prepared, offset = [], 0
    contact_inputs = _contact_inputs(receivers, occluders, inputs)
    for r in receivers:
        prepared.append(_prepare(r, offset, inputs, contact_inputs))
        offset += prepared[-1].verts.shape[0]
    others, occ = _object_boxes(prepared, occluders)
    reflecting = any(r.albedo is not None and np.size(r.albedo) and np.max(r.albedo) > 0 for r in receivers)
    owners = {name: i for i, name in enumerate(others[1])}
    traced, plans, needed_occluders = [], [], set()
    any_occlusion = False
    for p in prepared:
        if mode == "UNSHADOWED":
            plans.append(ObjectPlan(p.r.name, p.verts.shape[0], 0, [], ["unshadowed: analytic, 0 rays"]))
            continue
        owner = owners.get(p.r.name, -1) if p.used.size else -1
        obj_plan, unproven, needed = _plan_object(p, others, owner, occ, mode, bounce_tolerance, samples, bounces,
                                                  reflecting)
        plans.append(obj_plan)
        traced.append(unproven + p.offset)
        needed_occluders |= needed
        any_occlusion |= unproven.size > 0
    traced = np.concatenate(traced) if traced else np.zeros(0, np.int64)
    dropped = [o.name for o in occluders if o.name not in needed_occluders]
    bounce_possible = mode in ("INTERREFLECTED", "GLOSSY") and any_occlusion and reflecting
    if mode == "GLOSSY" and any(r.albedo is not None for r in receivers) and not bounce_possible:
        notes.append("glossy: no bounced light can reach a reflection (" + ("every albedo is 0" if not reflecting
                     else "nothing is seen from any surface") + "): the environment's only, no bounce pass")
    plan = Plan(mode, degree, samples, bounce_tolerance, plans, traced,
                [o.name for o in occluders if o.name in needed_occluders], dropped, bounce_possible, notes)
    if auto_samples and pilot is not None and traced.size and mode != "UNSHADOWED":
        pred = pilot(degree, traced)
        if pred.rel_error > 0:
            plan.samples = int(2 ** math.ceil(math.log2(max(16, pred.samples_for(target_error, samples)))))
            notes.append(f"{plan.samples} samples: pilot noise {100 * pred.rel_error:.2g}% at {samples}, "
                         f"error ∝ S^-{pred.slope:.2f} → {100 * target_error:.2g}% target")
    return plan


def bounce_bound(receiver_points: np.ndarray, surface_points: np.ndarray, rho_max: float) -> float:
    """An upper bound on the share of a unit sky's light a surface can bounce onto the receivers:
    ``ρ_max · sin²θ``, θ the half-angle of the surface's bounding sphere seen from the nearest point
    of the receivers' bounding box (the cosine-weighted share of a cone is at most sin²θ; the
    surface's outgoing radiance is at most ρ_max times the sky's)."""
    lo, hi = receiver_points.min(axis=0), receiver_points.max(axis=0)
    s_lo, s_hi = surface_points.min(axis=0), surface_points.max(axis=0)
    centre, radius = 0.5 * (s_lo + s_hi), 0.5 * float(np.linalg.norm(s_hi - s_lo))
    distance = float(np.linalg.norm(centre - np.clip(centre, lo, hi)))
    if distance <= radius:
        return float(rho_max)
    return float(rho_max) * (radius / distance) ** 2
