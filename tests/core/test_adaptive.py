"""The boundary-adaptive sampler (prt_addon/adaptive.py): exact where nothing changes, the same
bake however it is cut up, within its ray budget, and fewer rays than uniform QMC for the same error."""

import numpy as np
import pytest
from meshes import grid_plane, merge, uv_sphere

from prt_addon import adaptive, envmap, estimate, sampling, shading, transport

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
