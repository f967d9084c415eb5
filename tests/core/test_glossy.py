"""Glossy PRT: the lobe, the transfer matrices and their reconstruction against independent references."""

from pathlib import Path

import numpy as np
import pytest
from meshes import grid_plane, merge, uv_sphere
from quadrature import fine_hemisphere, jittered_hemisphere, project_sky, random_dirs, sky

from prt_addon import envmap, games202, glossy, layers, lobes, rotation, sh, shading, transport, view_lobes
from prt_addon.bake_input import BakeInput

FIXTURES = Path(__file__).resolve().parents[3] / "shared" / "fixtures" / "games202"
def test_lobe_normalisation_and_zonal_factors_match_monte_carlo():
    """The GGX kernel's albedo and its Funk–Hecke factors, by the segmented quadrature, equal a
    plain Monte Carlo over 2M uniform directions (tolerance: 4 standard errors of the MC)."""
    d = random_dirs(2_000_000, seed=3)
    t = d[:, 2]
    P = [np.ones_like(t), t, 0.5 * (3 * t * t - 1), 0.5 * (5 * t ** 3 - 3 * t)]
    for r in (0.9, 0.6, 0.45):
        k = np.where(t > 0, lobes.ggx_kernel(np.arccos(np.clip(t, -1, 1)), r * r), 0.0)
        def mc(f):
            return f.mean() * 4 * np.pi, 4 * f.std() * 4 * np.pi / np.sqrt(f.size)
        value, tol = mc(k)
        assert abs(value - lobes.albedo(r)) < tol
        lam = lobes.zonal(r, 3)
        g = lobes.profile(t, r)
        assert lam[0] == pytest.approx(1.0, abs=1e-12)
        for l in range(4):
            value, tol = mc(g * P[l])
            assert value == pytest.approx(lam[l], abs=tol)


def test_sharper_lobes_need_higher_degrees_and_are_shown_band_limited_with_a_message():
    """A lobe sharper than its degree shows is shown as it is (its bands ≤ L exactly), with a
    warning; only below the roughness a degree cannot tell from a mirror is it floored."""
    floors = [lobes.min_roughness(L) for L in range(1, 9)]
    assert all(a > b for a, b in zip(floors, floors[1:]))  # each degree carries a sharper lobe
    used, warning = lobes.clamp(0.5, 3)
    assert used == 0.5 and "needs degree" in warning and "degree 3" in warning
    assert lobes.clamp(0.05, 3)[0] == pytest.approx(lobes.resolved_roughness(3))
    assert lobes.zonal(lobes.resolved_roughness(3), 3)[3] == pytest.approx(lobes.RESOLVED, abs=1e-5)  # 6 digits cached
    assert lobes.clamp(0.9, 3) == (0.9, None)
    for L in (2, 4, 8):  # at the floor, the first dropped band is attenuated to CUT
        assert lobes.zonal(lobes.min_roughness(L), L + 1)[L + 1] == pytest.approx(lobes.CUT, abs=2e-3)


def test_view_lobe_reproduces_the_ggx_lobe_within_its_stated_residual():
    """M = I (a point seeing the whole band-limited environment): the view lobe's radiance against
    the GGX lobe itself integrated with the environment by an independent quadrature (a fine
    midpoint grid, no SH in the lobe). The fit states its worst relative residual ρ over the
    lobe's SH coefficients F; by Cauchy–Schwarz the radiance error is ≤ ρ‖F‖‖L‖ per channel,
    which holds here at every view; and ρ itself stays small (≤ 10%: degree 3, roughness ≥ 0.6,
    two axes; degree 6, roughness 0.5, three axes — 13% with two; the axes are chosen for the
    views a screen shows most, so the worst, grazing, view is not the smallest it could be)."""
    dirs, w = fine_hemisphere()
    for L, rough in ((3, 0.6), (3, 0.9), (6, 0.5)):
        lobe = view_lobes.fit(rough, L)
        light = project_sky(sky, L)
        n = random_dirs(8, seed=1)
        v = random_dirs(8, seed=2)
        v = np.where(np.einsum("vi,vi->v", n, v)[:, None] > 0, v, -v)
        out = shading.shade_glossy(np.broadcast_to(np.eye(light.shape[0]), (8,) + (light.shape[0],) * 2),
                                   light, n, v, rough)
        for i in range(8):
            frame = view_lobes.local_frame(n[i], v[i])
            g = view_lobes.reflectance(dirs, n[i] @ v[i], rough) * w
            g /= g.sum()  # the quadrature's own normalisation of the lobe
            world = dirs @ frame
            ref = g @ envmap.reconstruct(light, world)
            F_norm = np.linalg.norm(g @ sh.eval_sh(world, L))
            bound = lobe.residual * F_norm * np.linalg.norm(light, axis=0) + 1e-4 * np.abs(ref)
            assert np.all(np.abs(out[i] - ref) <= bound), (L, rough, out[i], ref, bound)
        assert len(lobe.fractions) == view_lobes.axis_count(L) and lobe.residual <= 0.10, lobe.residual


def test_constant_environment_gives_the_sky_for_every_view():
    """A constant sky c: an open surface vertex (M = H(n), the hemisphere) reflects the sky's own
    radiance c — the white furnace — for every view: the fit is scaled for exactly this at its
    nodes in n·v, so what is left is its quintics between them (degree 3, roughness 0.8:
    measured ≤ 1e-4 over 50 views; 4.1% before that scaling)."""
    c = np.array([0.7, 0.5, 0.2])
    light = envmap.project_constant(c, 3)
    n = random_dirs(50, seed=4)
    v = random_dirs(50, seed=5)
    v = np.where(np.einsum("vi,vi->v", n, v)[:, None] > 0, v, -v)
    H = glossy.unpack_symmetric(glossy.unoccluded(n, 3), 16, np.float64)
    furnace = shading.shade_glossy(H, light, n, v, 0.8)
    print(f"white furnace: worst {np.abs(furnace / c - 1).max():.4f}")
    assert np.abs(furnace / c - 1).max() < 1e-3


def test_layers_keep_energy_where_nothing_absorbs_and_match_their_integrals():
    """A conductor of F0 = 1 reflects everything at every view (multiscatter compensation: W = 1
    exactly, to the polynomial fit); a dielectric of F0 = 0 reflects nothing and leaves the
    diffuse base whole; Principled's dielectric coat reflects more toward grazing views (Fresnel)
    and takes it from the base; the single-scattering Fresnel integral by the fit's quadrature
    equals a plain Monte Carlo (4 standard errors)."""
    x = np.linspace(0, 1, 41)
    white = layers.polynomials(layers.glossy_bsdf(0.7, (0.3, 0.6, 0.9)))
    np.testing.assert_allclose(layers.evaluate(white[0], x), np.tile([0.3, 0.6, 0.9], (41, 1)), atol=2e-4)
    np.testing.assert_allclose(layers.evaluate(white[1], x), 1.0, atol=2e-4)
    coat = layers.principled(0.5, 0.0, (0.8, 0.8, 0.8), 0.04)
    W, D = (layers.evaluate(p, x) for p in layers.polynomials(coat))
    assert W[0, 0] > 3 * W[-1, 0] and np.allclose(W[:, 0] + D, 1.0, atol=2e-3) and W[-1, 0] < 0.04
    d = random_dirs(1_000_000, seed=3)
    d = d[d[:, 2] > 0]
    for node in (3, 12):  # two of the fit's nodes in x = n·v
        v = view_lobes.local_view(view_lobes.fit_nodes()[node])
        f = view_lobes.ggx_reflectance(d, v, 0.5 ** 2) * 2 * np.pi
        h = d + v
        cos_h = (h / np.linalg.norm(h, axis=1, keepdims=True)) @ v
        values = f * layers.dielectric_fresnel(cos_h, 0.04)
        stored = layers._moments(0.5, 0.04)[2][node]  # noqa: SLF001
        assert abs(values.mean() - stored) < 4 * values.std() / np.sqrt(values.size)


def test_rotating_the_environment_equals_rotating_its_coefficients():
    """Project the rotated environment ``sky(Rᵀω)`` from scratch, or rotate the coefficients of
    ``sky`` exactly: the glossy radiance of baked transfers agrees to float precision."""
    v, t = merge(grid_plane(6.0, 6), uv_sphere(12, 24, radius=1.0, center=(0, 0, 1.5)))
    res = transport.bake(v, t, mode="GLOSSY", degree=3, samples=256)
    M = glossy.unpack_symmetric(res.glossy, 16, np.float64)
    n = transport.vertex_normals(v, t)[0]
    views = random_dirs(v.shape[0], seed=6)
    Q = np.linalg.qr(np.random.default_rng(7).normal(size=(3, 3)))[0]
    R = rotation.orthonormalize(Q * np.sign(np.linalg.det(Q)))  # a proper random rotation
    rotated = project_sky(lambda d: sky(d @ R), 3)  # sky(Rᵀω): row d times R = (Rᵀ d)ᵀ
    by_coeffs = rotation.rotate_coeffs(project_sky(sky, 3), R)
    a = shading.shade_glossy(M, rotated, n, views, 0.7)
    b = shading.shade_glossy(M, by_coeffs, n, views, 0.7)
    np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)  # float64 precision: measured 6e-14


def test_open_vertices_get_the_hemisphere_matrix_and_every_matrix_is_a_visibility_gram():
    """A plane under an open sky: each vertex's M is the exact hemisphere matrix H(n) (to the QMC
    error of 1,024 directions); over a sphere, every M is symmetric with eigenvalues in [0, 1]
    (∫ V Y Yᵀ with 0 ≤ V ≤ 1) and its trace the visible solid angle / 4π·K."""
    v, t = grid_plane(4.0, 4)
    res = transport.bake(v, t, mode="GLOSSY", degree=2, samples=1024)
    H = glossy.unoccluded(transport.vertex_normals(v, t)[0], 2)
    assert np.abs(res.glossy - H).max() < 5e-3
    np.testing.assert_allclose(res.transport, transport.unshadowed(transport.vertex_normals(v, t)[0], 2), atol=5e-3)
    v, t = merge(grid_plane(6.0, 12), uv_sphere(16, 32, radius=1.0, center=(0, 0, 1.3)))
    res = transport.bake(v, t, mode="GLOSSY", degree=2, samples=512)
    eig = np.linalg.eigvalsh(glossy.unpack_symmetric(res.glossy, 9, np.float64))
    assert eig.min() > -1e-3 and eig.max() < 1 + 1e-3
    assert res.sampler == "qmc" and res.rays == 512 * v.shape[0]


def test_glossy_bakes_are_deterministic_and_chunk_invariant():
    v, t = merge(grid_plane(6.0, 8), uv_sphere(10, 20, radius=1.0, center=(0, 0, 1.5)))
    a = transport.bake(v, t, mode="GLOSSY", degree=2, samples=300)
    b = transport.bake(v, t, mode="GLOSSY", degree=2, samples=300, rays_per_chunk=900, workers=1)
    c = transport.bake(v, t, mode="GLOSSY", degree=2, samples=300, vertices=np.arange(0, v.shape[0], 3))
    np.testing.assert_array_equal(a.glossy, b.glossy)
    np.testing.assert_array_equal(a.glossy[::3], c.glossy[::3])


def _suzanne_over_plane():
    if not (FIXTURES / "mesh.obj").exists():
        pytest.skip("the shared fixtures (Suzanne) are not beside this checkout")
    verts, faces = games202.read_obj(FIXTURES / "mesh.obj")
    verts = verts + [0.0, 0.0, 1.2 - verts[:, 2].min()]
    plane_v, plane_t = grid_plane(12.0, 2, z=0.0)
    return verts.astype(np.float64), faces, plane_v[plane_t]


def test_glossy_prt_matches_brute_force_lobe_visibility_environment_on_suzanne_over_a_plane():
    """Degree 4, roughness 0.6: PRT glossy radiance toward two fixed eyes against a brute-force
    integral of the GGX lobe × visibility × environment (the analytic sky, no SH anywhere; 256 ×
    256 stratified directions per vertex over its hemisphere, same rays tracer). The degree-4
    truncation of visibility × sky bounds what any lobe can do: the GGX lobe's exact projection
    applied to the same ``M·L`` is measured 2.8% / 2.0% here; the view lobe (three axes at degree
    4) must stay within 10% of that (measured 2.94% / 2.06%; two axes 2.97% / 2.10%) and ≤ 3.5%."""
    verts, faces, plane = _suzanne_over_plane()
    L, rough = 4, 0.6
    res = transport.bake(verts, faces, occluders=plane, mode="GLOSSY", degree=L, samples=4096)
    light = project_sky(sky, L)
    inp = BakeInput.build(verts, faces, occluders=plane)
    n = inp.normals
    rng = np.random.default_rng(11)
    dirs, w = fine_hemisphere(300, 600)
    for eye in (np.array([6.0, -8.0, 4.0]), np.array([-7.0, 3.0, 6.0])):
        view = eye - verts
        view /= np.linalg.norm(view, axis=1, keepdims=True)
        rows = np.flatnonzero(inp.valid & (np.einsum("vi,vi->v", n, view) > 0.2))
        rows = rng.choice(rows, 60, replace=False)
        incident = glossy.apply(glossy.unpack_symmetric(res.glossy[rows], 25, np.float64), light)
        prt = shading.lobe_radiance(incident, n[rows], view[rows], rough)
        exact = []
        for k, i in enumerate(rows):
            g = view_lobes.reflectance(dirs, n[i] @ view[i], rough) * w
            exact.append((g / g.sum()) @ sh.eval_sh(dirs @ view_lobes.local_frame(n[i], view[i]), L) @ incident[k])
        ref = np.stack([_brute_force(inp, i, view[i], rough, rng) for i in rows])
        rel, limit = (np.sqrt(np.mean((x - ref) ** 2)) / np.sqrt(np.mean(ref ** 2)) for x in (prt, np.array(exact)))
        print(f"eye {eye}: relative RMS {rel:.4f}, the exact lobe's {limit:.4f}")
        assert rel < 0.035 and rel <= 1.1 * limit, (rel, limit)
    inp.close()


def _brute_force(inp, i, view, rough, rng, n_side=256):
    """∫_{n·ω>0} sky(ω) V(ω) g(ω; v) dω for vertex ``i``, ``g`` the GGX lobe itself at this view
    (:func:`view_lobes.reflectance`), by a jittered 256² grid in (cos θ, φ)."""
    local = jittered_hemisphere(n_side, rng)
    n = inp.normals[i]
    d = local @ view_lobes.local_frame(n, view)
    blocked = inp.tracer().occluded_here(np.repeat(inp.origins[i:i + 1], d.shape[0], 0), d.astype(np.float32))
    w = view_lobes.reflectance(local, n @ view, rough) * (~blocked) * (2 * np.pi / d.shape[0])
    return (w[:, None] * sky(d)).sum(0)


def test_incident_radiance_from_packed_and_unpacked_matrices_agree():
    """``transferred`` (one product on the packed triangle) equals ``apply`` on the unpacked
    matrices and the plain per-vertex ``M @ L`` (float32 round-off)."""
    rng = np.random.default_rng(8)
    for K in (1, 9, 16, 25):
        packed = rng.normal(size=(70, glossy.pair_count(K))).astype(np.float32)
        light = rng.normal(size=(K + 3, 3)).astype(np.float32)  # extra bands are ignored
        M = glossy.unpack_symmetric(packed, K)
        plain = np.stack([m @ light[:K] for m in M])
        np.testing.assert_allclose(glossy.transferred(packed, light), plain, atol=1e-5 * K)
        np.testing.assert_allclose(glossy.apply(M, light[:K]), plain, atol=1e-5 * K)


def test_glossy_noise_prediction_and_estimate_within_a_factor_of_two():
    """A glossy bake's predicted and measured noise (its diffuse part: the same rays and estimator)
    are within 2× of its true error against a 16,384-ray glossy reference; its predicted rays
    are the budget and its time model charges the matrix (:func:`glossy.ray_cost`)."""
    from prt_addon import estimate

    v, t = merge(grid_plane(10.0, 40), uv_sphere(32, 64, radius=1.0, center=(0, 0, 2.5)))
    rates = estimate.Throughput(setup=0.25, build=0.125, occluded_rate=4e6, closest_hit_rate=2e6)
    pred = estimate.predict(v, t, mode="GLOSSY", degree=2, samples=512, throughput=rates)
    valid = np.flatnonzero(transport.vertex_normals(v, t)[1])
    rows = estimate.noise_rows(valid)  # the rows the estimate re-bakes: bake those (the others stay untraced)
    res = transport.bake(v, t, mode="GLOSSY", degree=2, samples=512, vertices=rows)
    ref = transport.bake(v, t, mode="GLOSSY", degree=2, samples=16384, vertices=rows, seed=7)
    light = envmap.project_constant([1, 1, 1], 2)
    truth = estimate.relative_rms(shading.shade(res.transport[rows], light), shading.shade(ref.transport[rows], light))
    measured = estimate.estimate_error(res, v, t, light=light)
    print(f"glossy noise: true {truth:.4f}, predicted {pred.rel_error:.4f}, estimated {measured:.4f}")
    assert truth / 2 < pred.rel_error < 2 * truth and truth / 2 < measured < 2 * truth
    assert pred.rays == valid.size * 512
    assert pred.seconds == pytest.approx(0.375 + pred.rays / 4e6 * glossy.ray_cost(2), rel=1e-9)
