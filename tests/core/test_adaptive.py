"""The boundary-adaptive sampler (prt_addon/adaptive.py): exact where nothing changes, the same
bake however it is cut up, within its ray budget, and fewer rays than uniform QMC for the same error."""

import numpy as np
import pytest
from meshes import grid_plane, merge, uv_sphere

from prt_addon import adaptive, envmap, estimate, sampling, sh, shading, transport

WHITE = envmap.project_constant([1.0, 1.0, 1.0], 2)


def sphere_over_plane():
    return merge(grid_plane(10.0, 40), uv_sphere(24, 48, radius=1.0, center=(0, 0, 1.5)))


def test_neighbour_tables_match_brute_force():
    """The tiled search returns the exact k nearest pilot directions (chord distance), nearest first."""
    pilot, fine = sampling.cosine_fibonacci(300), sampling.cosine_fibonacci(2400)
    got = adaptive._neighbours(fine, pilot, 6)
    d2 = ((fine[:, None, :] - pilot[None]) ** 2).sum(-1)
    want = np.argsort(d2, axis=1, kind="stable")[:, :6]
    # ties aside (none in these sets), the same indices in the same order
    np.testing.assert_array_equal(np.take_along_axis(d2, got, 1), np.take_along_axis(d2, want, 1))


def test_open_hemispheres_trace_only_the_pilot_and_match_the_analytic_transport():
    """A convex sphere: no pilot ray is blocked, so no edge ray is traced and each vertex gets the
    fine Fibonacci set's estimate of the open hemisphere — the analytic transport to its QMC error."""
    v, t = uv_sphere(24, 48)
    res = transport.bake(v, t, mode="SHADOWED", degree=3, samples=1024, seed=1)
    valid = transport.vertex_normals(v, t)[1]
    assert res.rays == valid.sum() * adaptive.pilot_size(1024) and res.blocked_rays == 0
    un = transport.bake(v, t, mode="UNSHADOWED", degree=3)
    assert np.abs(res.transport - un.transport).max() < 2e-4  # finest set: 13,120 directions


def ring_wall(radius: float, elevation_deg: float, segments: int = 256) -> np.ndarray:
    """Occluder triangles (M, 3, 3): a wall of ``segments`` quads round the origin, as high as
    seen from the origin at ``elevation_deg`` above the horizon."""
    a = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    b, h = np.roll(a, -1), radius * np.tan(np.radians(elevation_deg))

    def p(angle, z):
        return np.stack([radius * np.cos(angle), radius * np.sin(angle), np.full(angle.shape, z)], -1)

    return np.concatenate([np.stack([p(a, 0), p(b, 0), p(b, h)], 1), np.stack([p(a, 0), p(b, h), p(a, h)], 1)])


def ring_transport(elevation_deg: float, degree: int = 2) -> np.ndarray:
    """Exact transport of an upward normal that sees the sky above ``elevation_deg`` all round:
    zonal, ``T_l0 = 2 ∫_{z0}^1 z Y_l0(z) dz`` (midpoint rule on 200,000 steps: exact to 1e-10)."""
    z = np.linspace(np.sin(np.radians(elevation_deg)), 1.0, 200_001)
    mid = 0.5 * (z[1:] + z[:-1])
    Y = sh.eval_sh(np.stack([np.sqrt(1.0 - mid ** 2), 0.0 * mid, mid], 1), degree)
    return 2.0 * (mid[:, None] * Y).sum(axis=0) * (z[1] - z[0])


def test_a_low_wall_all_round_is_traced_at_the_horizon(monkeypatch):
    """A floor patch inside a wall 4° high, 20 m away: the blocked band (0.5% of the cosine-weighted
    hemisphere) is a long edge where the pilot's directions are sparsest. The fine directions below
    HORIZON are traced at every vertex with an edge, so the bake converges on the exact transport
    (measured 1.2e-5 – 3.0e-5 of it at 512 – 2,048 samples); inferred from the pilot's nearest
    direction as everywhere else it does not (3e-3 – 4e-3 at any budget — the same bake with
    HORIZON = 0 below, so this test fails if the band stops being traced)."""
    v, t = grid_plane(0.2, 10)  # 20 cm: the wall's height seen from it varies by < 0.03°
    wall, exact = ring_wall(20.0, 4.0), ring_transport(4.0)

    def error(samples):
        res = transport.bake(v, t, mode="SHADOWED", degree=2, samples=samples, seed=1, occluders=wall)
        return float(np.sqrt(((res.transport[:, 0] - exact[0]) ** 2).mean()) / exact[0])

    assert max(error(512), error(2048)) < 1e-4
    monkeypatch.setattr(adaptive, "HORIZON", 0.0)
    adaptive.tables.cache_clear()
    try:
        assert min(error(512), error(2048)) > 2e-3
    finally:
        adaptive.tables.cache_clear()


def test_closed_enclosure_is_black_with_the_pilot_alone():
    v, t = uv_sphere(16, 32, inward=True)
    res = transport.bake(v, t, mode="SHADOWED", degree=2, samples=512, seed=0)
    assert res.rays == len(v) * adaptive.pilot_size(512) == res.blocked_rays
    assert np.abs(res.transport).max() == 0.0


def test_deterministic_and_independent_of_chunks_and_subsets():
    v, t = sphere_over_plane()
    kw = dict(mode="SHADOWED", degree=2, samples=512, seed=4)
    whole = transport.bake(v, t, **kw)
    again = transport.bake(v, t, rays_per_chunk=4 * 512, workers=1, **kw)
    np.testing.assert_array_equal(whole.transport, again.transport)
    rows = np.arange(1000, 1600)
    part = transport.bake(v, t, vertices=rows, **kw)
    np.testing.assert_array_equal(part.transport[rows], whole.transport[rows])


def test_fewer_rays_than_uniform_qmc_for_less_error():
    """Against a 32,768-sample reference on 256 vertices (white sky): the adaptive bake with a
    budget of 1,024 rays per vertex traces at most that and has less error than uniform QMC with
    2,048, and a quarter less than uniform QMC at its own budget (measured: 0.051% vs 0.096% and
    0.137% over the plane, 0.80% vs 1.09% and 1.17% in the bowl; the bound leaves room for
    other seeds)."""
    for v, t in (sphere_over_plane(), uv_sphere(32, 64, inward=True, z_max=0.6)):
        valid = np.flatnonzero(transport.vertex_normals(v, t)[1])
        rows = valid[estimate.pilot_indices(valid.size, 256)]
        ref = transport.bake(v, t, mode="SHADOWED", degree=2, samples=32768, seed=99, vertices=rows, sampler="qmc")

        def error(res, rows=rows, ref=ref):
            return estimate.relative_rms(shading.shade(res.transport[rows], WHITE),
                                         shading.shade(ref.transport[rows], WHITE))

        smart = transport.bake(v, t, mode="SHADOWED", degree=2, samples=1024, seed=1, vertices=rows)
        same = transport.bake(v, t, mode="SHADOWED", degree=2, samples=1024, seed=1, vertices=rows, sampler="qmc")
        twice = transport.bake(v, t, mode="SHADOWED", degree=2, samples=2048, seed=1, vertices=rows, sampler="qmc")
        assert smart.rays <= rows.size * 1024 and smart.sampler == "adaptive"
        assert error(smart) < error(twice)
        assert error(smart) < error(same) * 3 / 4


@pytest.mark.parametrize("samples", [adaptive.MIN_SAMPLES - 1, 16])
def test_small_budgets_fall_back_to_uniform_qmc(samples):
    v, t = sphere_over_plane()
    a = transport.bake(v, t, mode="SHADOWED", degree=2, samples=samples, seed=2)
    b = transport.bake(v, t, mode="SHADOWED", degree=2, samples=samples, seed=2, sampler="qmc")
    np.testing.assert_array_equal(a.transport, b.transport)
    assert a.rays == b.rays == len(v) * samples
    assert a.sampler == "qmc"  # the result (and the bake's metadata) says which sampler ran


def test_interreflection_gathers_with_the_pilot_and_conserves_energy():
    """Sphere over a plane, albedo 0.8, white sky: the pilot rays gather the bounce light, scaled
    so each vertex's direct and bounced light cover its hemisphere once — no vertex is brighter
    than its albedo — and the result agrees with uniform QMC's interreflection (mean within 0.5%,
    RMS within 2%: the two gathers' noise)."""
    v, t = sphere_over_plane()
    kw = dict(mode="INTERREFLECTED", degree=2, samples=512, albedo=0.8, bounces=3, seed=1)
    smart, uniform = transport.bake(v, t, **kw), transport.bake(v, t, sampler="qmc", **kw)
    a, b = (shading.shade(r.transport, WHITE) for r in (smart, uniform))
    valid = transport.vertex_normals(v, t)[1]
    assert a.max() <= 0.8 + 1e-4  # the fine set's open-sky estimate is exact to ~1e-4
    assert a[valid].mean() == pytest.approx(b[valid].mean(), rel=5e-3)
    assert estimate.relative_rms(a[valid], b[valid]) < 0.02


def test_fine_tables_stay_bounded_at_high_degree():
    """At degree 8 (81 coefficients) the finest set is cut so its SH table stays within
    MAX_TABLE entries (32 MB), where degree 2 keeps every level."""
    high = adaptive.tables(4096, 8)
    assert max(lvl.size for lvl in high.levels) * 81 <= adaptive.MAX_TABLE
    assert len(adaptive.tables(4096, 2).levels) == len(adaptive.LEVELS) > len(high.levels)
