"""Predicted cost and noise: within a factor of 2 of what the bake then measures."""

import numpy as np
import pytest
from meshes import grid_plane, merge, uv_sphere

from prt_addon import adaptive, envmap, estimate, shading, transport

WHITE = envmap.project_constant([1.0, 1.0, 1.0], 2)

SCENES = {
    "sphere over plane": lambda: merge(grid_plane(10.0, 60), uv_sphere(48, 96, radius=1.0, center=(0, 0, 2.5))),
    "cavity": lambda: uv_sphere(64, 128, inward=True, z_max=0.6),
}


@pytest.fixture(scope="module", params=list(SCENES))
def scene(request):
    return request.param, SCENES[request.param]()


RATES = estimate.Throughput(setup=0.25, build=0.125, occluded_rate=4e6, closest_hit_rate=2e6)  # injected


@pytest.mark.parametrize("mode, samples", [("SHADOWED", 1024), ("INTERREFLECTED", 256)])
def test_predicted_noise_within_a_factor_of_two_and_cost_arithmetic(scene, mode, samples):
    """The noise prediction and the post-bake estimate of the adaptive bake (the default sampler)
    are within 2× of its true error (against a 16,384-sample uniform-QMC reference); the time
    model is checked with injected machine rates (its accuracy against the clock is
    bench/bench_prediction.py's: tests never read the clock)."""
    name, (v, t) = scene
    pred = estimate.predict(v, t, mode=mode, degree=2, samples=samples, albedo=0.8, throughput=RATES,
                            gemm_flops=1e10)
    valid = np.flatnonzero(transport.vertex_normals(v, t)[1])
    rows = valid[estimate.pilot_indices(valid.size, 256)]  # the rows the estimators look at: bake only those
    res = transport.bake(v, t, mode=mode, degree=2, samples=samples, albedo=0.8, seed=0,
                         vertices=None if mode == "INTERREFLECTED" else rows)
    rate = RATES.closest_hit_rate if mode == "INTERREFLECTED" else RATES.occluded_rate
    if adaptive.uses_adaptive(samples):  # the pilot, then edge rays within the budget
        pilot_rays = valid.size * adaptive.pilot_size(samples)  # loose vertices cast no rays
        assert pilot_rays < pred.rays <= valid.size * samples
        fixed = RATES.setup + RATES.build + pilot_rays / rate + (pred.rays - pilot_rays) * adaptive.RAY_COST / 4e6
    else:
        assert pred.rays == valid.size * samples
        fixed = RATES.setup + RATES.build + pred.rays / rate
    if mode == "SHADOWED":
        assert pred.seconds == pytest.approx(fixed, rel=1e-12)
    else:
        V, K3 = len(v), 27  # dense V×V bounce operator: zeroing, BLAS products, scattered hits
        assert V <= transport.DenseBounce.MAX_VERTICES
        assert pred.seconds > fixed + V * V * 4 / 4e9 + pred.bounces * 2.0 * V * V * K3 / 1e10
        assert res.rays == pred.rays
        assert abs(pred.bounces - res.bounces) <= max(2, res.bounces // 3)
        return
    ref = transport.bake(v, t, mode="SHADOWED", degree=2, samples=16384, seed=1234, vertices=rows)
    true = estimate.relative_rms(shading.shade(res.transport[rows], WHITE), shading.shade(ref.transport[rows], WHITE))
    assert true > 1e-4  # these scenes have real occlusion noise
    assert true / 2 <= pred.rel_error <= true * 2, (name, pred.rel_error, true)
    measured_estimate = estimate.estimate_error(res, v, t)
    assert true / 2 <= measured_estimate <= true * 2, (name, measured_estimate, true)


def test_convex_object_predicts_exact_and_inverse_law():
    v, t = uv_sphere(32, 64)
    pred = estimate.predict(v, t, mode="SHADOWED", degree=2, samples=256)
    assert pred.rel_error == 0.0 and "exact" in pred.describe()
    v, t = SCENES["cavity"]()
    pred = estimate.predict(v, t, mode="SHADOWED", degree=2, samples=256)
    need = pred.samples_for(pred.rel_error / 2, 256)
    assert 256 * 2 ** (1 / 1.0) <= need <= 256 * 2 ** (1 / 0.5)  # halving the error: 2× to 4× samples
    assert 0.5 <= pred.slope <= 1.0


def test_unshadowed_costs_nothing():
    v, t = uv_sphere(16, 32)
    pred = estimate.predict(v, t, mode="UNSHADOWED")
    assert pred.rays == 0 and pred.rel_error == 0.0
    res = transport.bake(v, t, mode="UNSHADOWED")
    assert estimate.estimate_error(res, v, t) == 0.0


def test_two_seed_noise_shrinks_with_samples():
    v, t = SCENES["cavity"]()
    rows = estimate.pilot_indices(len(v), 128)
    small = estimate.two_seed_error(v, t, None, rows, samples=32, degree=2)
    large = estimate.two_seed_error(v, t, None, rows, samples=512, degree=2)
    assert large.error < small.error / 4  # 16× samples: at least S^-0.5
    assert np.isclose(large.blocked_fraction, small.blocked_fraction, atol=0.05)


def test_vertex_costs_follow_the_adaptive_samplers_edges():
    """The cost model that balances shards (issue 39): below 512 samples (uniform QMC) every vertex
    costs the same; adaptive, a floor's vertices under a sphere (their sky part blocked: edges)
    cost more than its far corners (most see open sky: the pilot only; a few see the sphere low
    on their horizon), and the estimate is deterministic."""
    from prt_addon.bake_input import BakeInput

    verts, tris = merge(grid_plane(size=8.0, n=24), uv_sphere(12, 24, radius=1.0, center=(0, 0, 1.2)))
    inputs = BakeInput.build(verts, tris)
    floor = np.arange(25 * 25)
    assert np.array_equal(estimate.vertex_costs(inputs, floor, samples=256, mode="SHADOWED"), np.ones(floor.size))
    cost = estimate.vertex_costs(inputs, floor, samples=2048, mode="SHADOWED")
    xy = verts[floor, :2]
    under, corner = np.linalg.norm(xy, axis=1) < 1.0, np.abs(xy).min(axis=1) > 3.5
    n0 = adaptive.pilot_size(2048)
    assert cost.min() >= n0 and np.median(cost[corner]) == n0  # (nearly) open sky: the pilot only
    assert cost[under].mean() > 2 * cost[corner].mean()
    assert np.array_equal(cost, estimate.vertex_costs(inputs, floor, samples=2048, mode="SHADOWED"))
    inputs.close()


def test_a_noise_pilot_traced_elsewhere_is_used_as_it_is():
    """A merge's noise estimate comes from the pilot rows its parts traced (no ray here): given the
    pilot, the estimate is the formula on those numbers — identical seeds give zero, which no
    traced estimate would — and a pilot of other rows is traced again."""
    v, t = uv_sphere(12, 24, inward=True, z_max=0.5)
    res = transport.bake(v, t, mode="SHADOWED", degree=2, samples=64, seed=3)
    inputs = transport.BakeInput.build(v, t)
    rows = estimate.noise_rows(estimate.noise_candidates(inputs))
    pilot = estimate.trace_noise_pilot(res, inputs, rows)
    traced = estimate.estimate_error(res, inputs=inputs)
    assert estimate.estimate_error(res, inputs=inputs, pilot=pilot) == traced > 0
    same = estimate.NoisePilot(rows, pilot.first, pilot.first)
    assert estimate.estimate_error(res, inputs=inputs, pilot=same) == 0.0
    other = estimate.NoisePilot(rows[:-1], pilot.first[:-1], pilot.first[:-1])
    assert estimate.estimate_error(res, inputs=inputs, pilot=other) == traced


def test_the_prediction_traces_at_most_a_twentieth_of_the_bake():
    """Issue 38: Predict Cost sized by the work it predicts, not by the vertex count — counted rays
    (its error pilots at two seeds and budgets, and the rate probe) ≤ 5% of the predicted bake's
    rays, adaptive and uniform, for bakes of ≥ 25 M rays (below, one batch per worker for the rate
    probe — 1 M rays on 2 workers, a fraction of a second — is the floor); the probe alone took
    8% before."""
    v, t = merge(grid_plane(size=8.0, n=300), uv_sphere(24, 48, radius=1.0, center=(0, 0, 1.1)))
    for samples in (384, 2048):  # uniform QMC, adaptive
        pred = estimate.predict(v, t, mode="SHADOWED", degree=2, samples=samples)
        assert 0 < pred.pilot_rays <= 0.05 * pred.rays, (samples, pred.pilot_rays, pred.rays)
        assert pred.pilot_vertices >= estimate.MIN_PILOT_ROWS


def test_the_noise_estimate_of_an_interreflected_bake_re_bakes_one_seed_only():
    """Issue 38: the noise estimate costs ≤ 5% of the bake — one re-bake of ≤ 5% of the traced rows
    (never fewer than 128): an interreflected bake's own seed comes from the direct transport its
    bounces started from, the very numbers a re-bake gives (it re-baked both seeds before)."""
    v, t = merge(grid_plane(size=4.0, n=60), uv_sphere(12, 24, radius=0.5, center=(0, 0, 0.6)))
    kw = dict(degree=2, samples=64, seed=5)
    res = transport.bake(v, t, mode="INTERREFLECTED", albedo=0.8, bounces=2, **kw)
    inputs = transport.BakeInput.build(v, t)
    rows = estimate.noise_rows(estimate.noise_candidates(inputs))
    assert rows.size == max(estimate.MIN_NOISE_ROWS, int(0.05 * inputs.valid.sum())) <= 0.05 * len(v)
    again = transport.bake(inputs=inputs, mode="SHADOWED", vertices=rows, **kw)
    assert np.array_equal(res.direct[rows], again.transport[rows])
    pilot = estimate.trace_noise_pilot(res, inputs, rows)
    assert np.array_equal(pilot.first, again.transport[rows])


def test_the_prediction_counts_rows_that_trace_fewer_rays():
    """Rows at a reduced budget (bounce-only rows, texel points sharing a texel) count at their
    share: half the rays per traced row, half the rays and half their time predicted."""
    v, t = merge(grid_plane(size=4.0, n=30), uv_sphere(12, 24, radius=0.5, center=(0, 0, 0.7)))
    kw = dict(mode="SHADOWED", degree=2, samples=256, throughput=RATES)
    full, half = estimate.predict(v, t, **kw), estimate.predict(v, t, budget_share=0.5, **kw)
    assert half.rays == full.rays // 2
    ray_time = full.seconds - RATES.setup - RATES.build
    assert half.seconds == pytest.approx(RATES.setup + RATES.build + ray_time / 2, rel=1e-9)
