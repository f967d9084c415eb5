"""The planner's exact proofs (:mod:`prt_addon.tangent_proof`): right against brute force, and
their work grows sub-quadratically with object size (issue 25: it grew as V^2.1 and stopped
at a 60,000-vertex cliff)."""

import math

import numpy as np
import pytest
from meshes import grid_plane, merge, uv_sphere

from prt_addon import planning, raytrace, tangent_proof, transport


def _brute(x, own, p, n, eps, q_owner):
    h = x @ n.T - np.einsum("ij,ij->i", p, n)[None, :]  # (P, Q)
    counts = (own[:, None] != q_owner[None, :]) | (q_owner[None, :] < 0)
    return ((h >= eps[None, :]) & counts).any(axis=0)


@pytest.mark.parametrize("P, Q", [(40, 30), (3000, 700)])
def test_reaches_matches_brute_force_with_owners(P, Q):
    rng = np.random.default_rng(P)
    x = rng.normal(size=(P, 3)) * [1.0, 1.0, 0.3]
    own = rng.integers(-1, 4, P)  # −1: a point of nobody, counted for every query
    p = rng.normal(size=(Q, 3))
    n = rng.normal(size=(Q, 3))
    n /= np.linalg.norm(n, axis=1)[:, None]
    eps = rng.uniform(0.1, 1.5, Q)
    q_owner = rng.integers(-1, 4, Q)
    tree = tangent_proof.Tree.build(x, own)
    got = tangent_proof.witnesses(tree, p, n, eps, q_owner)
    want = _brute(x, own, p, n, eps, q_owner)
    assert np.array_equal(got != -3, want) and 0.05 < want.mean() < 0.95  # both answers occur
    found = got[got != -3]  # each witness is a real one: not the query's own
    assert np.all((found != q_owner[got != -3]) | (q_owner[got != -3] < 0))


def _sphere_work(n_lat):
    v, t = uv_sphere(n_lat, 2 * n_lat)
    n, _ = transport.vertex_normals(v, t, None)
    eps = 0.5 * raytrace.min_offset(raytrace.edge_scale(v, t))
    work = tangent_proof.Work()
    reached = tangent_proof.reaches(tangent_proof.Tree.build(v), v, n, eps, work=work)
    return v.shape[0], work.total, int(reached.sum())


def test_proof_work_grows_sub_quadratically():
    """A convex sphere is the tree's worst ordinary case (every tangent plane grazes the surface
    near its point): counted box and point tests for 4× the vertices grow ≤ 4^1.7 (measured
    4^1.5; the grouped proof before grew 4^2.1)."""
    (V1, w1, r1), (V2, w2, r2) = _sphere_work(32), _sphere_work(64)
    assert r1 == r2 == 0  # nothing of a convex sphere is above any of its tangent planes
    exponent = math.log(w2 / w1) / math.log(V2 / V1)
    assert exponent <= 1.7, exponent


def test_closed_convex_meshes_are_recognised_and_others_are_not():
    sphere = uv_sphere(12, 24)
    assert tangent_proof.closed_convex(*sphere)
    v, t = sphere
    dented = v.copy()
    dented[len(v) // 2] *= 0.8  # one vertex pushed in: a concave spot
    assert not tangent_proof.closed_convex(dented, t)
    assert not tangent_proof.closed_convex(*merge(sphere, uv_sphere(12, 24, center=(3, 0, 0))))  # two bodies
    assert not tangent_proof.closed_convex(*uv_sphere(12, 24, z_max=0.5))  # open
    assert not tangent_proof.closed_convex(v, t[:, ::-1])  # inside out: every edge concave
    assert not tangent_proof.closed_convex(*grid_plane())


def test_a_skipped_proof_says_not_tested_and_traces_everything():
    """Issue 25: with the proof skipped, the plan called a plane or a sphere "self-occluding"."""
    bowl = uv_sphere(40, 80, z_max=0.2)  # open: no convex shortcut; most vertices see the rim
    plan = planning.make_plan([planning.Receiver("Bowl", *bowl)], mode="SHADOWED", samples=1)
    text = plan.explain()
    assert "was not checked (checking would cost" in text and "self-occluding" not in text
    used = np.unique(bowl[1]).size  # the cut-away cap's vertices belong to no face (not baked)
    assert plan.objects[0].proven == 0 and plan.traced.size == used
    full = planning.make_plan([planning.Receiver("Bowl", *bowl)], mode="SHADOWED", samples=4096)
    assert "was not checked (checking would cost" not in full.explain()  # worth it at 4,096 rays per vertex


def test_plan_text_per_object_does_not_grow_with_the_number_of_shadowers():
    """Issue 23: every object's plan line named every object that may shadow it."""
    def first_line(count):
        side = math.ceil(math.sqrt(count))
        spheres = [planning.Receiver(f"Sphere {i}", *uv_sphere(6, 12, 0.4, center=(i % side, i // side, 0.4)))
                   for i in range(count)]
        plan = planning.make_plan(spheres + [planning.Receiver("Floor", *grid_plane(size=side + 2, n=8))],
                                  mode="SHADOWED", samples=64)
        return next(o for o in plan.objects if o.name == "Sphere 0").reasons
    small, large = first_line(10), first_line(200)
    assert "shadowed by" in small[0] and "shadowed by" in large[0]
    assert len("; ".join(large)) <= len("; ".join(small)) + 40  # a count, not 190 more names


def test_the_report_of_a_thousand_object_plan_is_a_summary():
    """Issue 23: the report stays readable with many objects (it printed a line per object)."""
    spheres = [planning.Receiver(f"Rock {i}", *uv_sphere(4, 8, 0.3, center=(i % 30, i // 30, 0.3)))
               for i in range(300)]
    plan = planning.make_plan(spheres, mode="SHADOWED", samples=64)
    text = plan.explain(limit=10)
    assert len(text.splitlines()) == 1 + 10 + 1  # header, 10 objects, one summary line
    assert "… and 290 more objects" in text
    assert len(plan.explain().splitlines()) == 301  # the full plan is still there for the batch log


def test_a_receiver_without_faces_does_not_break_the_plan():
    """A mesh of loose vertices (no faces: nothing to bake, nothing to prove) beside a sphere."""
    points = planning.Receiver("Points", np.random.default_rng(0).random((5, 3)), np.zeros((0, 3), int))
    plan = planning.make_plan([points, planning.Receiver("Sphere", *uv_sphere(8, 16))], mode="SHADOWED",
                              samples=64)
    assert [o.name for o in plan.objects] == ["Points", "Sphere"]
    assert plan.objects[0].proven == 0 and plan.traced.size == 0  # nothing traced: the sphere is convex
    assert "nothing to trace" in plan.objects[0].reasons[0]
