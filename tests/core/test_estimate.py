"""Predicted cost and noise: within a factor of 2 of what the bake then measures."""

import time

import numpy as np
import pytest
from meshes import grid_plane, merge, uv_sphere

from prt_addon import envmap, estimate, shading, transport

WHITE = envmap.project_constant([1.0, 1.0, 1.0], 2)

SCENES = {
    "sphere over plane": lambda: merge(grid_plane(10.0, 60), uv_sphere(48, 96, radius=1.0, center=(0, 0, 2.5))),
    "cavity": lambda: uv_sphere(64, 128, inward=True, z_max=0.6),
}


@pytest.fixture(scope="module", params=list(SCENES))
def scene(request):
    return request.param, SCENES[request.param]()


@pytest.mark.parametrize("mode, samples", [("SHADOWED", 1024), ("INTERREFLECTED", 256)])
def test_predicted_time_and_noise_within_a_factor_of_two(scene, mode, samples):
    name, (v, t) = scene
    pred = estimate.predict(v, t, mode=mode, degree=2, samples=samples, albedo=0.8)
    times = []
    for _ in range(2):  # the faster of two runs: the steady-state time the model predicts
        start = time.perf_counter()
        res = transport.bake(v, t, mode=mode, degree=2, samples=samples, albedo=0.8, seed=0)
        times.append(time.perf_counter() - start)
    measured = min(times)
    assert measured / 2 <= pred.seconds <= measured * 2, (name, pred.seconds, measured)
    assert pred.rays == res.rays
    if mode == "INTERREFLECTED":
        assert abs(pred.bounces - res.bounces) <= max(2, res.bounces // 3)
        return
    # the true error on the pilot vertices, against a 16,384-sample reference of them
    rows = estimate.pilot_indices(len(v), 256)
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
