"""Bounce-only rows at their own ray budget (:mod:`prt_addon.bounce_budget`)."""

import numpy as np
from meshes import merge, uv_sphere

from prt_addon import bounce_budget, envmap, estimate, shading, transport
from prt_addon.bake_input import BakeInput

WHITE = envmap.project_constant([1.0, 1.0, 1.0], 2)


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
    full = transport.drain(bounce_budget.bake_steps(inputs, rows, room, albedo, bounce_budget=1024, **kw))
    cheap = transport.drain(bounce_budget.bake_steps(inputs, rows, room, albedo, **kw))
    assert cheap.bounce_budget == bounce_budget.bounce_samples(1024) == 256 and cheap.bounce_rows == room.size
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
    whole = transport.drain(bounce_budget.bake_steps(inputs, rows, room, albedo, **kw))
    parts = [transport.drain(bounce_budget.direct_steps(inputs, r, room, albedo=albedo, **kw))
             for r in np.array_split(rows, 3)]
    direct = parts[0][0]
    for (res, _), r in zip(parts[1:], np.array_split(rows, 3)[1:]):
        direct.transport[r] = res.transport[r]
    from prt_addon.bounce import Rows8
    merged = transport.bounce_result(direct, Rows8.join(c for _, c in parts[::-1]), albedo, bounces=0,
                                     tolerance=1e-3)
    assert np.array_equal(merged.transport, whole.transport)
