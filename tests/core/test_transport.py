"""Transport bake against analytic truths: uniform sky, convex sphere, sphere over plane, cavity."""

import numpy as np
import pytest
from meshes import grid_plane, merge, uv_sphere

from prt_addon import bounce, envmap, packing, sampling, sh, shading, transport

WHITE_SKY = envmap.project_constant([1.0, 1.0, 1.0], 2)


def test_uniform_sky_over_a_plane_shades_to_albedo():
    v, t = grid_plane(4.0, 8)
    albedo = np.array([0.3, 0.6, 0.9])
    un = transport.bake(v, t, mode="UNSHADOWED", degree=2)
    np.testing.assert_allclose(shading.shade(un.transport, WHITE_SKY, albedo), np.tile(albedo, (len(v), 1)),
                               atol=1e-6)
    assert un.rays == 0
    sh_ = transport.bake(v, t, mode="SHADOWED", degree=2, samples=64)
    np.testing.assert_allclose(shading.shade(sh_.transport, WHITE_SKY, albedo),
                               np.tile(albedo, (len(v), 1)), rtol=1e-2)
    assert sh_.blocked_rays == 0


def test_convex_sphere_shadowed_equals_unshadowed():
    v, t = uv_sphere(24, 48)
    shadowed = transport.bake(v, t, mode="SHADOWED", degree=3, samples=256, seed=1)
    un = transport.bake(v, t, mode="UNSHADOWED", degree=3)
    assert shadowed.blocked_rays == 0  # the offset keeps every ray clear of a convex body
    assert np.abs(shadowed.transport - un.transport).max() < 5e-3  # QMC noise of 256 samples


def test_sphere_over_plane_loses_r2_over_d2():
    r, d = 1.0, 2.5
    plane = grid_plane(40.0, 40)
    sphere = uv_sphere(32, 64, radius=r, center=(0, 0, d))
    v, t = merge(plane, sphere)
    res = transport.bake(v, t, mode="SHADOWED", degree=2, samples=4096, seed=3)
    below = int(np.argmin(np.linalg.norm(plane[0], axis=1)))  # plane vertex at the origin
    got = shading.shade(res.transport, WHITE_SKY)[below, 0]
    assert got == pytest.approx(1.0 - (r / d) ** 2, rel=1e-2)


def test_sphere_as_occluder_only_gives_the_same_shadow():
    r, d = 1.0, 2.5
    pv, pt = grid_plane(40.0, 40)
    sv, st = uv_sphere(32, 64, radius=r, center=(0, 0, d))
    res = transport.bake(pv, pt, mode="SHADOWED", degree=2, samples=4096, seed=3, occluders=sv[st])
    below = int(np.argmin(np.linalg.norm(pv, axis=1)))
    assert shading.shade(res.transport, WHITE_SKY)[below, 0] == pytest.approx(1 - (r / d) ** 2, rel=1e-2)


def test_cavity_interreflection_matches_the_closed_form():
    rho = 0.8
    v, t = uv_sphere(48, 96, inward=True, z_max=0.8)  # a cap removed above z ≈ 0.8
    f = (1 - v[np.unique(t), 2].max()) / 2  # area fraction of the hole, from its rim ring
    assert 0.09 < f < 0.11
    res = transport.bake(v, t, mode="INTERREFLECTED", degree=2, samples=512, albedo=rho, seed=5)
    radiance = shading.shade(res.transport, WHITE_SKY)[:, 0]
    interior = np.zeros(len(v), bool)
    interior[np.unique(t)] = True
    interior &= v[:, 2] < 0.2  # used vertices away from the rim
    expect = rho * f / (1 - rho * (1 - f))
    assert radiance[interior].mean() == pytest.approx(expect, rel=2e-2)
    assert res.bounces > 3
    energy = np.array(res.bounce_energy)
    assert energy[-1] < 1e-3 <= energy[-2]  # stopped exactly when below the tolerance
    np.testing.assert_allclose(energy[1:] / energy[:-1], rho * (1 - f), rtol=0.05)


def test_bounce_gather_with_its_own_ray_budget_matches_the_full_budget(monkeypatch):
    """When every ray's hits could outgrow the memory bound, only every k-th ray of a vertex
    gathers bounce light (weight 1/its count) while all rays shade the direct light: in a cavity
    (3 bounces) the result matches the full-budget bake — mean within 1%, each vertex within the
    gather's extra noise (3% RMS) — and the bake says what it did."""
    v, t = uv_sphere(32, 64, inward=True, z_max=0.8)
    kw = dict(mode="INTERREFLECTED", degree=2, samples=256, albedo=0.8, seed=5, bounces=3, sampler="qmc")
    full = transport.bake(v, t, **kw)
    monkeypatch.setattr(transport.DenseBounce, "MAX_VERTICES", 0)  # the sparse operator at any size
    monkeypatch.setattr(bounce, "SPARSE_BYTES_LIMIT", transport.SparseBounce.worst_bytes(len(v), 64))
    op, stride = transport.bounce_operator(len(v), 256)
    assert stride == 4 and transport.bounce_rays(256, stride) == 64
    res = transport.bake(v, t, **kw)
    assert any("64 of the 256 rays" in w for w in res.warnings)
    used = np.unique(t)
    a = shading.shade(res.transport, WHITE_SKY)[used, 0]
    b = shading.shade(full.transport, WHITE_SKY)[used, 0]
    assert a.mean() == pytest.approx(b.mean(), rel=1e-2)
    assert np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean(b ** 2)) <= 0.03


def test_closed_enclosure_bounce_operator_gives_rho_to_the_k():
    v, t = uv_sphere(16, 32, inward=True)
    rho = 0.7
    res = transport.bake(v, t, mode="INTERREFLECTED", degree=1, samples=128, albedo=rho, bounces=3,
                         keep_operator=True)
    assert res.blocked_rays == res.rays  # a closed enclosure sees only itself
    B = res.bounce_operator
    ones = np.ones((len(v), 1))
    np.testing.assert_allclose(B.apply(ones), ones, atol=1e-5)  # rows sum to one
    x = ones
    for k in range(1, 4):
        x = rho * B.apply(x)
        np.testing.assert_allclose(x, rho ** k, rtol=1e-4)
    assert np.abs(res.transport).max() == 0.0  # no light gets in


def test_sparse_and_dense_bounce_operators_agree():
    v, t = uv_sphere(12, 24, inward=True, z_max=0.6)
    dense = transport.bake(v, t, mode="INTERREFLECTED", degree=2, samples=64, albedo=0.9, bounces=4)
    saved = transport.DenseBounce.MAX_VERTICES
    transport.DenseBounce.MAX_VERTICES = 0
    try:
        sparse = transport.bake(v, t, mode="INTERREFLECTED", degree=2, samples=64, albedo=0.9, bounces=4)
    finally:
        transport.DenseBounce.MAX_VERTICES = saved
    np.testing.assert_allclose(sparse.transport, dense.transport, atol=1e-6)


def test_black_albedo_adds_nothing_and_albedo_one_stops():
    v, t = uv_sphere(12, 24, inward=True, z_max=0.5)
    black = transport.bake(v, t, mode="INTERREFLECTED", degree=1, samples=64, albedo=0.0)
    assert np.abs(black.transport).max() == 0 and black.bounces == 0
    white = transport.bake(v, t, mode="INTERREFLECTED", degree=1, samples=64, albedo=1.0, max_bounces=200)
    assert np.all(np.isfinite(white.transport)) and white.bounces <= 200
    over = transport.bake(v, t, mode="INTERREFLECTED", degree=1, samples=16, albedo=1.5, bounces=2)
    assert any("clamped" in w for w in over.warnings)


def test_determinism_and_chunking_invariance():
    v, t = merge(grid_plane(6.0, 10), uv_sphere(10, 20, radius=1.0, center=(0, 0, 1.2)))
    a = transport.bake(v, t, mode="SHADOWED", degree=2, samples=100, seed=7)
    b = transport.bake(v, t, mode="SHADOWED", degree=2, samples=100, seed=7, rays_per_chunk=300)
    c = transport.bake(v, t, mode="SHADOWED", degree=2, samples=100, seed=8)
    np.testing.assert_array_equal(a.transport, transport.bake(v, t, mode="SHADOWED", degree=2, samples=100,
                                                               seed=7).transport)
    np.testing.assert_allclose(a.transport, b.transport, atol=1e-6)
    assert np.abs(a.transport - c.transport).max() > 1e-4


def test_degenerate_geometry_stays_finite():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 2, 2], [3, 0, 0], [3, 0, 0], [5, 5, 5.0]])
    t = np.array([[0, 1, 2], [3, 4, 5], [4, 4, 4]])  # a good triangle, a sliver, a point
    normals = np.array([[0, 0, 0], [np.nan, 0, 0], [0, 0, 1], [0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0.0]])
    res = transport.bake(v, t, normals, mode="INTERREFLECTED", degree=2, samples=16, albedo=0.5, bounces=2)
    assert np.all(np.isfinite(res.transport))
    # vertex 0/1 fell back to the face normal (+Z): unit sky gives ≈ albedo
    assert shading.shade(res.transport, WHITE_SKY)[0, 0] == pytest.approx(0.5, rel=2e-2)
    assert res.invalid_vertices >= 1  # the loose vertex 6
    assert np.all(res.transport[6] == 0)


def test_cancel_writes_nothing():
    """Closing the generator mid-trace (ESC) returns no result, leaves the inputs as they were
    and shuts the tracer's worker threads down."""
    import threading

    v, t = uv_sphere(16, 32)
    v0, t0 = v.copy(), t.copy()
    threads = threading.active_count()
    steps = transport.bake_steps(v, t, mode="SHADOWED", degree=2, samples=64, rays_per_chunk=2048, workers=2)
    progress = [next(steps) for _ in range(3)]
    assert progress[-1][1] == "rays" and progress[-1][0] < 0.9  # really in the middle of tracing
    steps.close()  # cancelling
    with pytest.raises(StopIteration) as stop:
        next(steps)
    assert stop.value.value is None  # no result
    np.testing.assert_array_equal(v, v0)
    np.testing.assert_array_equal(t, t0)
    assert threading.active_count() == threads  # the pool is gone


def test_bad_arguments():
    v, t = grid_plane(1.0, 1)
    with pytest.raises(ValueError, match="mode"):
        transport.bake(v, t, mode="MIRROR")
    with pytest.raises(ValueError, match="samples"):
        transport.bake(v, t, mode="SHADOWED", samples=0)
    with pytest.raises(ValueError, match="out of range"):
        transport.bake(v, t + 10, mode="SHADOWED")


def test_one_sample_and_non_power_of_two_samples():
    v, t = grid_plane(2.0, 2)
    for S in (1, 3, 1000):
        res = transport.bake(v, t, mode="SHADOWED", degree=1, samples=S)
        assert np.all(np.isfinite(res.transport))
        assert shading.shade(res.transport, WHITE_SKY)[:, 0].mean() == pytest.approx(1.0, rel=1e-6)  # float32


def test_cosine_fibonacci_integrates_the_clamped_cosine_transfer():
    d = sampling.cosine_fibonacci(4096)
    assert np.allclose(np.linalg.norm(d, axis=1), 1) and d[:, 2].min() >= 0
    est = sh.eval_sh(d, 4).mean(axis=0)  # (1/π)∫ cos⁺ Y = A_l Y_l0(+Z)
    exact = transport.unshadowed(np.array([[0, 0, 1.0]]), 4)[0]
    assert np.abs(est - exact).max() < 1e-3


def test_random_frames_are_orthonormal_and_chunk_independent():
    n = np.random.default_rng(0).normal(size=(100, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    n[0] = [0, 0, -1]
    F = sampling.random_frames(n, seed=3)
    np.testing.assert_allclose(np.einsum("vij,vik->vjk", F, F), np.broadcast_to(np.eye(3), F.shape), atol=1e-12)
    np.testing.assert_allclose(F[:, :, 2], n, atol=1e-12)
    assert np.allclose(np.linalg.det(F), 1)
    np.testing.assert_array_equal(F[50:], sampling.random_frames(n[50:], seed=3, first_index=50))


def test_packing_roundtrip_and_layout():
    rng = np.random.default_rng(1)
    for K, rgb in [(9, False), (9, True), (16, True), (1, False)]:
        T = rng.normal(size=(5, K, 3) if rgb else (5, K)).astype(np.float32)
        groups = packing.pack(T)
        assert groups.shape == (packing.attribute_count(K, rgb), 5, 4)
        np.testing.assert_array_equal(packing.unpack(groups, K, rgb), T)
        a, c = packing.stream_index(K - 1, 2 if rgb else 0, rgb)
        assert groups[a, 3, c] == (T[3, K - 1, 2] if rgb else T[3, K - 1])
    assert packing.attribute_count(9, True) == 7 and packing.attribute_count(16, True) == 12


@pytest.mark.parametrize("sampler", ["iid", "grid"])
def test_study_baselines_converge_to_the_same_answer(sampler):
    r, d = 1.0, 2.5
    plane = grid_plane(40.0, 40)
    v, t = merge(plane, uv_sphere(32, 64, radius=r, center=(0, 0, d)))
    below = int(np.argmin(np.linalg.norm(plane[0], axis=1)))
    res = transport.bake(v, t, mode="SHADOWED", degree=2, samples=16384, seed=2, sampler=sampler,
                         vertices=[below])
    # i.i.d. sphere sampling: σ ≈ 1.2% at 16k samples here (4 cos θ weights); 4σ
    assert shading.shade(res.transport, WHITE_SKY)[below, 0] == pytest.approx(1 - (r / d) ** 2, rel=5e-2)
    assert res.rays < 16384 * 0.6  # only rays above the horizon are traced
    with pytest.raises(ValueError, match="sampler"):
        transport.bake(v, t, mode="SHADOWED", sampler="sobol?")


def test_interreflection_with_a_baseline_sampler_matches_qmc():
    v, t = uv_sphere(16, 32, inward=True, z_max=0.6)
    qmc = transport.bake(v, t, mode="INTERREFLECTED", degree=1, samples=2048, albedo=0.7, bounces=3)
    iid = transport.bake(v, t, mode="INTERREFLECTED", degree=1, samples=4096, albedo=0.7, bounces=3,
                         sampler="iid")
    a, b = shading.shade(qmc.transport, WHITE_SKY), shading.shade(iid.transport, WHITE_SKY)
    used = np.unique(t)
    assert abs(a[used].mean() - b[used].mean()) < 1e-2 * a[used].mean()  # same answer on average (i.i.d. noise ~0.2%)
    assert np.abs(a[used] - b[used]).mean() < 0.05 * a[used].mean()  # within i.i.d. noise per vertex


def test_sparse_bounce_operator_peaks_where_the_size_check_says():
    """Issue 25: the size check assumed 20 bytes per operator entry while ``finish`` peaked at
    ~46. Now the parts (12 B per entry) are quantised part by part into 9-byte canonical rows
    (int32 row and column, uint8 code): measured from a peak reset with the parts built,
    ``finish`` adds ≤ 12 B per entry (+ 32 MB for one quantisation pass's temporaries, ≈ 80 B per
    entry of ≤ 2^17 entries of whole rows; here rows of ~140,000), so parts + result stay within
    PEAK_BYTES_PER_ENTRY; the dense blocks of the product then take at most 15 B per entry."""
    import memwatch

    V, parts, per_part = 1_000_000, 40, 250_000
    op = transport.SparseBounce(V)
    rng = np.random.default_rng(0)
    for i in range(parts):
        keys = i * (V // parts) * V + 7 * np.arange(per_part, dtype=np.int64)  # this part's rows only
        op.add(keys, rng.random(per_part))
    base = memwatch.start()
    op.finish()
    grew_mb = memwatch.peak_above(base)
    n = parts * per_part
    assert op.nnz == n and op.rows.dtype == np.int32 and op.coded.codes.dtype == np.uint8
    assert grew_mb * 2**20 <= 12 * n + (32 << 20), grew_mb
    assert transport.SparseBounce.PEAK_BYTES_PER_ENTRY == 24  # 12 B of parts + 9 B of rows (+ blocks ≤ 15 B later)
    base = memwatch.start()
    op.blocks()
    assert memwatch.peak_above(base) * 2**20 <= max(bounce.BLOCK_BYTES_FLOOR, 15 * n) + (32 << 20)


def test_a_smaller_bounce_gather_budget_stays_close_and_says_so():
    """bounce_stride k: every k-th ray of a vertex gathers bounce light (the study's budget curve;
    the memory bound picks it for large meshes). In a cavity of albedo 0.9 at 1,024 samples,
    k = 4 stays within 1% RMS of k = 1 (measured 0.38%: the gather's own noise) but is not the
    same bake, and the result says how many rays gathered."""
    from prt_addon import estimate

    v, t = uv_sphere(40, 80, inward=True, z_max=0.6)
    white = envmap.project_constant([1, 1, 1], 2)
    full, quarter = (transport.bake(v, t, mode="INTERREFLECTED", degree=2, samples=1024, seed=1, bounces=3,
                                    albedo=0.9, bounce_stride=k, sampler="qmc") for k in (1, 4))
    err = estimate.relative_rms(shading.shade(quarter.transport, white), shading.shade(full.transport, white))
    assert 1e-4 < err < 0.01, err
    assert any("256 of the 1024" in w for w in quarter.warnings)
