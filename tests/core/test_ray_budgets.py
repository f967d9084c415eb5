"""Rays per row (:mod:`prt_addon.ray_budgets`): bounce-only rows and texel points at their own budgets."""

import numpy as np
from meshes import grid_plane, merge, uv_sphere

from prt_addon import envmap, estimate, ray_budgets, shading, transport
from prt_addon.bake_input import BakeInput

WHITE = envmap.project_constant([1.0, 1.0, 1.0], 2)


def grid_plane_rows():
    return grid_plane(2.0, 40)


def _interior():
    """A ball inside a bowl-shaped room open at the top (the room: bounce-only rows)."""
    ball_v, ball_t = uv_sphere(16, 32, radius=0.4, center=(0, 0, -0.5))
    room_v, room_t = uv_sphere(24, 48, radius=1.5, inward=True, z_max=0.5)  # open above z = 0.75
    v, t = merge((ball_v, ball_t), (room_v, room_t))
    return v, t, np.arange(len(ball_v)), np.arange(len(ball_v), len(v))


def test_bounce_rows_at_a_quarter_budget_add_less_than_the_bakes_own_noise():
    """Issue 38: in an interior the room's rows only pass light on; tracing them at a quarter of the
    samples (the default from 1,024 up) changes the ball's shading by less than the noise the
    full-budget bake states (its shown rows trace the very same rays in both bakes, so the
    difference is the budget's own error), and ≤ 256 rays per room row."""
    v, t, ball, room = _interior()
    kw = dict(mode="INTERREFLECTED", degree=2, samples=1024, seed=3, bounces=3, tolerance=1e-3)
    inputs = BakeInput.build(v, t)
    rows, albedo = np.arange(len(v)), np.full((len(v), 3), 0.8)
    budget = np.full(len(v), 1024)
    full = transport.drain(ray_budgets.bake_steps(inputs, rows, budget, albedo=albedo, **kw))
    budget[room] = ray_budgets.bounce_samples(1024)
    assert budget[room[0]] == 256
    cheap = transport.drain(ray_budgets.bake_steps(inputs, rows, budget, albedo=albedo, **kw))
    ball_rays = transport.bake(inputs=inputs, vertices=ball, **{k: kw[k] for k in ('degree', 'samples', 'seed')},
                               mode='SHADOWED').rays  # the ball's rays: the same in both bakes
    assert cheap.rays <= ball_rays + 256 * room.size < full.rays
    a, b = shading.shade(cheap.transport[ball], WHITE), shading.shade(full.transport[ball], WHITE)
    noise = estimate.estimate_error(full, inputs=inputs, traced=ball, shown=ball.size)
    change = estimate.relative_rms(a, b)
    assert 0 < change < noise, (change, noise)


def test_shards_of_a_two_budget_bake_merge_to_the_same_bits():
    """Each shard traces its shown rows at the samples and its bounce-only rows at their budget:
    the joined direct passes bounce to the one-process bake bit for bit."""
    v, t, ball, room = _interior()
    kw = dict(mode="INTERREFLECTED", degree=2, samples=1024, seed=3, bounces=0, tolerance=1e-3)
    inputs = BakeInput.build(v, t)
    rows, albedo = np.arange(len(v)), np.full((len(v), 3), 0.7)
    budget = np.full(len(v), 1024)
    budget[room] = ray_budgets.bounce_samples(1024)
    whole = transport.drain(ray_budgets.bake_steps(inputs, rows, budget, albedo=albedo, **kw))
    parts = [transport.drain(ray_budgets.traced_steps(inputs, r, budget, albedo=albedo, **kw))
             for r in np.array_split(rows, 3)]
    direct = parts[0][0]
    for (res, _), r in zip(parts[1:], np.array_split(rows, 3)[1:]):
        direct.transport[r] = res.transport[r]
    from prt_addon.bounce import Rows8
    merged = transport.bounce_result(direct, Rows8.join(c for _, c in parts[::-1]), albedo, bounces=0,
                                     tolerance=1e-3)
    assert np.array_equal(merged.transport, whole.transport)


def test_a_texel_point_traces_its_share_of_its_texel_rounded_up():
    """A point covering ŵ of its texel traces ⌈4ŵ^⅔⌉/4 of the samples ≥ samples · ŵ^⅔ (so its
    texel is never noisier than one full point, uniform or adaptive), at least MIN_POINT_SAMPLES,
    at most the samples."""
    share = np.array([1.0, 0.7, 0.5, 0.3, 0.1, 0.01])
    got = ray_budgets.point_samples(2048, share)
    assert got.tolist() == [2048, 2048, 1536, 1024, 512, 512]
    assert np.all(got >= 2048 * share ** (2 / 3))
    assert ray_budgets.point_samples(100, np.array([0.01, 0.3])).tolist() == [64, 64]


def test_texel_points_sharing_a_texel_keep_its_noise_with_fewer_rays():
    """Issue 38: a texel cut in half by a triangle edge has two points of ŵ = ½; tracing each
    ⌈4ŵ^⅔⌉/4 = ¾ of the rays keeps the texel's value (their coverage-weighted mean) as exact as one
    full point — measured over 400 such pairs of neighbouring floor rows under a sphere against a
    converged reference: the split texels' RMS error within 1.25× of a full-budget row's (the
    error of an RMS over 400 noisy rows, and two rows' different shadows; measured 1.09×), with
    a quarter fewer rays than tracing both points in full."""
    v, t = merge(uv_sphere(16, 32, radius=0.4, center=(0, 0, 0.45)), grid_plane_rows())
    inputs = BakeInput.build(v, t)
    floor = np.arange(len(v) - 41 * 41, len(v))
    first, second = floor[0:-1:2][:400], floor[1::2][:400]  # neighbours: two points of one "texel"
    share = 0.5
    kw = dict(mode="SHADOWED", degree=2, samples=1024, seed=4)
    ref = transport.bake(inputs=inputs, vertices=floor, **dict(kw, samples=16384, seed=9)).transport
    budget = np.full(len(v), 1024)
    budget[first], budget[second] = ray_budgets.point_samples(1024, np.array([share, 1 - share]))
    pairs = np.sort(np.r_[first, second])
    split = transport.drain(ray_budgets.bake_steps(inputs, pairs, budget, **kw))
    full = transport.bake(inputs=inputs, vertices=pairs, **kw)

    def texel(T):
        return share * shading.shade(T[first], WHITE) + (1 - share) * shading.shade(T[second], WHITE)

    err_split = estimate.relative_rms(texel(split.transport), texel(ref))
    err_one = estimate.relative_rms(shading.shade(full.transport[first], WHITE), shading.shade(ref[first], WHITE))
    assert split.rays < 0.8 * full.rays  # ¾ of the rays each
    assert err_split < 1.25 * err_one, (err_split, err_one)
