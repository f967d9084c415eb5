"""The planner skips only what cannot matter, and says why."""

import numpy as np
import pytest
from meshes import grid_plane, uv_sphere

from prt_addon import envmap, planning, shading, transport

WHITE = envmap.project_constant([1.0, 1.0, 1.0], 2)


def R(name, mesh, albedo=None):
    v, t = mesh
    return planning.Receiver(name, v, t, None, None if albedo is None else np.full((len(v), 3), albedo))


def planned_bake(receivers, occluders=(), **kw):
    plan = planning.make_plan(receivers, occluders, **{k: v for k, v in kw.items() if k in (
        "mode", "degree", "samples", "target_error")})
    verts, tris, albedo, off = [], [], [], 0
    for r in receivers:
        verts.append(r.verts)
        tris.append(r.tris + off)
        albedo.append(r.albedo if r.albedo is not None else np.zeros((len(r.verts), 3)))
        off += len(r.verts)
    kept = [o.triangles for o in occluders if o.name in plan.occluders]
    occ = np.concatenate(kept) if kept else None
    bake_kw = {k: v for k, v in kw.items() if k != "target_error"}
    res = transport.bake(np.vstack(verts), np.vstack(tris), occluders=occ, vertices=plan.traced,
                         albedo=np.vstack(albedo), **bake_kw)
    full = transport.bake(np.vstack(verts), np.vstack(tris), albedo=np.vstack(albedo),
                          occluders=np.concatenate([o.triangles for o in occluders]) if occluders else None,
                          **bake_kw)
    return plan, res, full


def test_convex_sphere_alone_casts_no_rays():
    plan, res, full = planned_bake([R("Sphere", uv_sphere(24, 48))], mode="SHADOWED", degree=2, samples=128)
    assert plan.rays == 0 and res.rays == 0
    un = transport.bake(*uv_sphere(24, 48), mode="UNSHADOWED", degree=2)
    np.testing.assert_array_equal(res.transport, un.transport)
    assert "nothing can shadow it (convex" in plan.explain() and "without rays" in plan.explain()
    assert full.blocked_rays == 0  # the brute-force bake agrees nothing was in the way


def test_object_below_every_tangent_plane_is_dropped_as_occluder():
    plane = grid_plane(4.0, 8)
    sv, st = uv_sphere(12, 24, radius=1.0, center=(0, 0, -3))
    occ = planning.Occluder("Sphere below", sv[st])
    plan, res, _ = planned_bake([R("Plane", plane)], [occ], mode="SHADOWED", degree=2, samples=64)
    assert plan.dropped_occluders == ["Sphere below"] and plan.occluders == []
    assert res.rays == 0  # and the flat plane cannot shadow itself
    assert "Sphere below" in plan.explain()


def test_sphere_over_plane_traces_only_what_can_be_shadowed():
    plane = grid_plane(8.0, 16)
    sphere = uv_sphere(16, 32, radius=1.0, center=(0, 0, 2))
    plan, res, full = planned_bake([R("Plane", plane), R("Sphere", sphere)], mode="SHADOWED", degree=2,
                                   samples=256)
    by = {o.name: o for o in plan.objects}
    assert by["Plane"].proven == 0  # every plane vertex sees the sphere's box above it
    assert 0 < by["Sphere"].proven < by["Sphere"].vertices  # the upper half looks at open sky
    assert res.rays < full.rays
    s_plan, s_full = shading.shade(res.transport, WHITE), shading.shade(full.transport, WHITE)
    np.testing.assert_array_equal(s_plan, s_full)  # identical: same seed, same rays where traced


def test_bowl_gets_shadows_and_bounces_until_the_tolerance():
    bowl = uv_sphere(24, 48, inward=True, z_max=0.3)
    plan, res, full = planned_bake([R("Bowl", bowl, albedo=0.8)], mode="INTERREFLECTED", degree=2, samples=128,
                                   target_error=0.01)
    assert plan.bounce_possible and "bounces until" in plan.explain()
    res = transport.bake(*bowl, mode="INTERREFLECTED", degree=2, samples=128, albedo=0.8,
                         tolerance=plan.tolerance, vertices=plan.traced)
    e = res.bounce_energy
    assert e[-1] < plan.tolerance <= e[-2]  # the reported count is exactly where it fell below


def test_black_albedo_means_no_bounces():
    bowl = uv_sphere(16, 32, inward=True, z_max=0.3)
    plan, res, _ = planned_bake([R("Bowl", bowl, albedo=0.0)], mode="INTERREFLECTED", degree=2, samples=32)
    assert not plan.bounce_possible and "no bounces" in plan.explain()
    assert res.bounces == 0


def test_planned_bake_matches_brute_force_on_reference_scenes():
    scenes = {
        "sphere": [R("Sphere", uv_sphere(24, 48))],
        "sphere over plane": [R("Plane", grid_plane(8.0, 16)), R("Ball", uv_sphere(16, 32, center=(0, 0, 2)))],
        "bowl": [R("Bowl", uv_sphere(24, 48, inward=True, z_max=0.3))],
    }
    for name, receivers in scenes.items():
        plan, res, full = planned_bake(receivers, mode="SHADOWED", degree=2, samples=256, target_error=0.01)
        err = np.sqrt(np.mean((shading.shade(res.transport, WHITE) - shading.shade(full.transport, WHITE)) ** 2))
        assert err <= 0.01, name
        assert res.rays <= full.rays, name


@pytest.mark.parametrize("scale", [1e-4, 1.0, 1e4])
def test_proofs_are_scale_free(scale):
    v, t = uv_sphere(16, 32)
    plan = planning.make_plan([planning.Receiver("S", v * scale, t)], mode="SHADOWED")
    assert plan.rays == 0
    pv, pt = grid_plane(8.0, 16)
    sv, st = uv_sphere(16, 32, center=(0, 0, 2))
    plan = planning.make_plan([planning.Receiver("P", pv * scale, pt),
                               planning.Receiver("S", sv * scale, st)], mode="SHADOWED")
    assert plan.objects[1].proven == planning.make_plan(
        [planning.Receiver("P", pv, pt), planning.Receiver("S", sv, st)], mode="SHADOWED").objects[1].proven


def test_degree_from_the_lighting_spectrum():
    constant = envmap.project_constant([1.0, 0.8, 0.5], 8)
    L, tail = planning.choose_degree(constant, 0.01, shadowed=True)
    assert L == 0 and tail[0] == 0
    # a sun: a sharp lobe on a dim sky needs more bands
    H, W = 64, 128
    d = envmap.equirect_directions(H, W).reshape(-1, 3)
    sun = np.array([0.3, 0.2, 0.93])
    sun /= np.linalg.norm(sun)
    img = (0.1 + 50 * np.exp(200 * (d @ sun - 1)))[:, None] * np.ones(3)
    light = envmap.project_equirect(img.reshape(H, W, 3), 8)
    L_sun, tail = planning.choose_degree(light, 0.01, shadowed=True)
    assert L_sun >= 3 and tail[L_sun] <= 0.01 < tail[L_sun - 1]
    plan = planning.make_plan([R("Sphere", uv_sphere(8, 16))], mode="SHADOWED", light=light, auto_degree=True,
                              target_error=0.01)
    assert plan.degree == L_sun and f"degree {L_sun}" in plan.explain()


def test_auto_degree_of_a_sun_exceeds_what_eevee_shows():
    """A sharp sun needs degree ≥ 4 (RGB: beyond Eevee's 14 attributes). The renderer budget is
    not the core's business: the bake's display note says it (tests/blender/test_bake.py)."""
    H, W = 64, 128
    d = envmap.equirect_directions(H, W).reshape(-1, 3)
    img = (1e-3 + np.exp(800 * (d @ np.array([0, 0, 1.0]) - 1)))[:, None] * np.ones(3)
    light = envmap.project_equirect(img.reshape(H, W, 3), 8)
    plan = planning.make_plan([R("Bowl", uv_sphere(8, 16, inward=True, z_max=0.3), 0.5)], mode="INTERREFLECTED",
                              light=light, auto_degree=True, target_error=1e-3)
    assert plan.degree >= 4 and f"degree {plan.degree}" in plan.explain()
