"""Interreflected glossy transfer (issue 40): a shiny ball reflects the red floor it stands over."""

import numpy as np
import pytest
from meshes import grid_plane, merge, uv_sphere
from quadrature import fine_hemisphere, jittered_hemisphere, project_sky, sky

from prt_addon import glossy, glossy_bounce, ray_budgets, sh, shading, transport, view_lobes
from prt_addon.bake_input import BakeInput

FLOOR = np.array([0.8, 0.15, 0.1])  # a red floor's albedo


def _ball_over_red_floor(floor_cells=40):
    """A black (metallic: no diffuse base) ball of radius 1 at height 1.3 over an 8 m red floor:
    the floor's bounced light is its direct light only (flat, nothing black reflects), so one
    diffuse bounce is the whole answer and a brute force can compute it independently."""
    ball = uv_sphere(12, 24, radius=1.0, center=(0, 0, 1.3))
    v, t = merge(ball, grid_plane(8.0, floor_cells))
    albedo = np.zeros((v.shape[0], 3))
    albedo[ball[0].shape[0]:] = FLOOR
    return v, t, albedo, ball[0].shape[0], ball[1].shape[0]


def _bake(inp, albedo, rows, glossy_rows, L, S, **kw):
    return transport.drain(ray_budgets.bake_steps(inp, rows, None, samples=S, mode="GLOSSY", degree=L, albedo=albedo,
                                                  bounces=1, glossy_rows=glossy_rows, **kw))


def _floor_radiance(tracer, x, rng, n=32):
    """The red floor's exitant radiance at ``x`` (H, 3) under the analytic sky: albedo × the mean
    of ``sky · V`` over ``n`` cosine-distributed directions (the ball shadows it)."""
    u1, u2 = rng.random((2, x.shape[0], n))
    r, phi = np.sqrt(u1), 2 * np.pi * u2
    d = np.stack([r * np.cos(phi), r * np.sin(phi), np.sqrt(1 - u1)], -1).reshape(-1, 3)
    o = np.repeat(x, n, axis=0) + [0.0, 0.0, 1e-4]
    blocked = tracer.occluded_here(o.astype(np.float32), d.astype(np.float32))
    return (sky(d) * ~blocked[:, None]).reshape(x.shape[0], n, 3).mean(1) * FLOOR


def _brute_force(inp, ball_tris, i, view, rough, rng, n_side=128):
    """∫ L_in(ω) g(ω; v) dω at ball vertex ``i``: ``L_in`` the sky where the ray is open and the
    floor's own exitant radiance (:func:`_floor_radiance`, traced here) where it hits the floor —
    no SH, no bounce operator, no interpolation between floor vertices."""
    local = jittered_hemisphere(n_side, rng)
    n = inp.normals[i]
    d = local @ view_lobes.local_frame(n, view)
    o = np.repeat(inp.origins[i:i + 1], d.shape[0], 0).astype(np.float32)
    prim, _, _, t = inp.tracer().intersect_here(o, d.astype(np.float32))
    incident = np.where((prim >= 0)[:, None], 0.0, sky(d))
    floor = prim >= ball_tris
    incident[floor] = _floor_radiance(inp.tracer(), o[floor] + d[floor] * t[floor, None], rng)
    w = view_lobes.reflectance(local, n @ view, rough) * (2 * np.pi / d.shape[0])
    return (w[:, None] * incident).sum(0)


def _exact_lobe(incident, n, view, rough, L, dirs, w):
    """The GGX lobe's own degree-L projection applied to ``M·L``: what any lobe fit can reach."""
    g = view_lobes.reflectance(dirs, n @ view, rough) * w
    return (g / g.sum()) @ sh.eval_sh(dirs @ view_lobes.local_frame(n, view), L) @ incident


def test_reflections_of_a_red_floor_match_a_brute_force_with_one_diffuse_bounce():
    """Degree 4, roughness 0.5, 2,048 rays: the glossy radiance of the ball toward two eyes low over
    the floor against the brute force (128² directions per vertex, the floor's light traced at each
    hit). The degree-4 truncation of the incident light bounds what any lobe can do: the GGX lobe's
    exact projection applied to the same ``M·L`` is measured beside it; the bake must stay within
    10% of it and ≤ 3.5% (measured 2.1% / 2.0%). Without the bounced light — the shadowed glossy
    bake, which sees the floor as black — the same rows are 32% / 21% off: the test can fail."""
    v, t, albedo, ball_v, ball_t = _ball_over_red_floor()
    L, S, rough = 4, 2048, 0.5
    inp = BakeInput.build(v, t)
    res = _bake(inp, albedo, np.arange(v.shape[0]), np.arange(ball_v), L, S)
    K = sh.sh_count(L)
    light = project_sky(sky, L)
    bounced = glossy_bounce.apply(glossy_bounce.unpack_rgb(res.glossy[:ball_v], K, np.float64), light)
    shadowed = glossy.apply(glossy.unpack_symmetric(res.glossy_direct[:ball_v], K, np.float64), light)
    rng = np.random.default_rng(5)
    dirs, w = fine_hemisphere(300, 600)
    n = inp.normals
    for eye in (np.array([5.0, -6.0, 0.6]), np.array([-6.0, 2.0, 2.5])):
        view = sh.normalize_dirs(eye - v)
        rows = np.flatnonzero((np.arange(v.shape[0]) < ball_v) & inp.valid & (np.einsum("vi,vi->v", n, view) > 0.2))
        rows = rng.choice(rows, 40, replace=False)
        ref = np.stack([_brute_force(inp, ball_t, i, view[i], rough, rng) for i in rows])
        exact = np.stack([_exact_lobe(bounced[i], n[i], view[i], rough, L, dirs, w) for i in rows])
        ours, without = (shading.lobe_radiance(x[rows], n[rows], view[rows], rough) for x in (bounced, shadowed))
        rel = {name: np.sqrt(np.mean((x - ref) ** 2)) / np.sqrt(np.mean(ref ** 2))
               for name, x in (("bounced", ours), ("exact lobe", exact), ("shadowed", without))}
        print(f"eye {eye}: " + ", ".join(f"{k} {100 * e:.2f}%" for k, e in rel.items()))
        assert rel["bounced"] <= 0.035 and rel["bounced"] <= 1.1 * rel["exact lobe"], rel
        assert rel["shadowed"] > 5 * rel["bounced"], rel
    inp.close()


def test_the_shadowed_part_is_the_glossy_bake_and_bounced_light_is_deterministic_and_chunk_invariant():
    """The bounced bake's own shadowed part (``direct``, ``glossy_direct``) is the plain glossy bake
    bit for bit (the same rays); the whole bake is the same in other work items and thread counts
    and for a subset of its rows; a black floor bounces nothing (share 0, the shadowed matrices in
    every channel), a red one tints the lower rows red."""
    v, t, albedo, ball_v, _ = _ball_over_red_floor(12)
    inp = BakeInput.build(v, t)
    rows, ball = np.arange(v.shape[0]), np.arange(ball_v)
    res = _bake(inp, albedo, rows, ball, 2, 256)
    plain = transport.bake(inputs=inp, mode="GLOSSY", degree=2, samples=256, vertices=ball)
    np.testing.assert_array_equal(res.glossy_direct[ball], plain.glossy[ball])
    np.testing.assert_array_equal(res.direct[ball], plain.transport[ball])
    again = _bake(inp, albedo, rows, ball, 2, 256, rays_per_chunk=700, workers=1)
    part = _bake(inp, albedo, rows, ball[::3], 2, 256)
    for name in ("transport", "glossy"):
        np.testing.assert_array_equal(getattr(res, name), getattr(again, name))
        np.testing.assert_array_equal(getattr(res, name)[ball[::3]], getattr(part, name)[ball[::3]])
    assert res.rgb_matrices and res.glossy.shape == (v.shape[0], 3 * 81) and res.transport.shape == (v.shape[0], 9, 3)
    low, high = ball[v[ball, 2] < 0.6], ball[v[ball, 2] > 2.25]  # the top (normals within 18° of up) sees no floor
    white = np.zeros((9, 3))
    white[0] = 2 * np.sqrt(np.pi)
    seen = glossy_bounce.apply(glossy_bounce.unpack_rgb(res.glossy, 9), white)[:, 0]  # incident L00 per channel
    bounce = seen - glossy.apply(glossy.unpack_symmetric(res.glossy_direct, 9), white)[:, 0]
    assert np.all(bounce[low, 0] > 2 * bounce[low, 1]) and np.abs(bounce[high]).max() < 1e-6
    assert glossy_bounce.bounce_share(res.transport[ball], res.glossy[ball], res.direct[ball],
                                      res.glossy_direct[ball]) > 0.05
    black = _bake(inp, np.zeros_like(albedo), rows, ball, 2, 256)
    assert glossy_bounce.bounce_share(black.transport[ball], black.glossy[ball], black.direct[ball],
                                      black.glossy_direct[ball]) == 0.0
    M = glossy_bounce.unpack_rgb(black.glossy[ball], 9)
    np.testing.assert_array_equal(M, np.repeat(glossy.unpack_symmetric(plain.glossy[ball], 9)[..., None], 3, -1))
    inp.close()


def test_per_channel_matrices_pack_and_apply_like_plain_products():
    rng = np.random.default_rng(3)
    for K in (1, 9, 16):
        M = rng.normal(size=(20, K, K, 3)).astype(np.float32)
        light = rng.normal(size=(K, 3)).astype(np.float32)
        packed = glossy_bounce.pack_rgb(M)
        assert packed.shape == (20, glossy_bounce.rgb_count(K))
        np.testing.assert_array_equal(glossy_bounce.unpack_rgb(packed, K), M)
        plain = np.stack([np.stack([M[v, :, :, c] @ light[:, c] for c in range(3)], -1) for v in range(20)])
        np.testing.assert_allclose(glossy_bounce.apply(M, light), plain, atol=1e-5 * K)


@pytest.mark.parametrize("degree", [2, 3])
def test_the_packing_layout_names_the_attributes_a_bounced_bake_stores(degree):
    from prt_addon import packing

    K = sh.sh_count(degree)
    assert len(packing.matrix_attribute_names(K, True)) == -(-3 * K * K // 4)
    assert packing.matrix_float_count(K, True) == glossy_bounce.rgb_count(K)
    assert len(packing.matrix_attribute_names(K)) == -(-glossy.pair_count(K) // 4)


def test_a_bounced_glossy_prediction_adds_its_diffuse_solution_and_the_gathering_rays():
    """Predict Cost of a bounced glossy bake: the interreflected bake of the same rows (its rays,
    time and bounces) plus the glossy rays at the closest-hit rate and the gathering's cost, in
    place of the shadowed glossy rays (fixed machine rates: the arithmetic, no clock)."""
    from prt_addon import estimate

    v, t, albedo, _, _ = _ball_over_red_floor(12)
    rates = estimate.Throughput(setup=0.25, build=0.125, occluded_rate=4e6, closest_hit_rate=2e6)
    kw = dict(degree=2, samples=512, throughput=rates, gemm_flops=1e10)
    plain = estimate.predict(v, t, mode="GLOSSY", **kw)
    diffuse = estimate.predict(v, t, mode="INTERREFLECTED", albedo=albedo, **kw)
    bounced = estimate.predict(v, t, mode="GLOSSY", albedo=albedo, **kw)
    assert bounced.rays == plain.rays + diffuse.rays and bounced.bounces == diffuse.bounces + 1
    gathering = plain.rays / 2e6 * glossy_bounce.ray_cost(2)
    assert bounced.seconds == pytest.approx(diffuse.seconds + gathering, rel=1e-9)
    assert glossy_bounce.ray_cost(2) > glossy.ray_cost(2) and bounced.rel_error == plain.rel_error


def test_the_plan_skips_the_bounce_pass_where_nothing_can_bounce_and_says_so():
    """A glossy plan with albedo gathered: a black floor — no bounce pass, said once and not
    contradicted per object; the red floor — bounced, the ball's line says so; a ball alone (convex:
    it sees nothing) — no bounce pass, its line says why."""
    from prt_addon import planning

    v, t, albedo, ball_v, ball_t = _ball_over_red_floor(12)
    ball = planning.Receiver("Ball", v[:ball_v], t[:ball_t], albedo=albedo[:ball_v])

    def floor(rho):
        return planning.Receiver("Floor", v[ball_v:], t[ball_t:] - ball_v, albedo=rho[ball_v:], bounce_only=True)

    black = planning.make_plan([ball, floor(np.zeros_like(albedo))], mode="GLOSSY", degree=2, samples=64)
    assert not black.bounce_possible and "every albedo is 0" in black.explain()
    assert "reflects the light" not in black.explain()
    red = planning.make_plan([ball, floor(albedo)], mode="GLOSSY", degree=2, samples=64)
    assert red.bounce_possible and "Ball: " in red.explain() and "reflects the light its surroundings" in red.explain()
    assert "Floor: " in red.explain() and red.explain().count("reflects the light") == 1  # not the bounce surface
    alone = planning.make_plan([planning.Receiver("Ball", v[:ball_v], t[:ball_t], albedo=np.ones((ball_v, 3)))],
                               mode="GLOSSY", degree=2, samples=64)
    assert not alone.bounce_possible and "sees nothing: no bounced light to reflect" in alone.explain()
